//! Saved FMU states: the in-memory snapshot behind an `fmi2FMUstate` and its self-contained byte
//! form (magic, format version, model GUID, payload length, serde payload, CRC32 of all before).
//!
//! Reals are stored as their IEEE-754 bit patterns, so a restored state continues bit-identically.
//! Corrupted, truncated or foreign bytes are refused with an error (then fmi2Error). In memory, an
//! instance keeps its snapshots in its [`crate::handles::StateTable`]; an `fmi2FMUstate` is a
//! token of that table.

use serde::{Deserialize, Serialize};

use crate::model::ModelSnapshot;
use crate::state_machine::State;
use vbi_core::{Error, Result};

/// First bytes of a serialized state.
pub const MAGIC: &[u8; 8] = b"VBIFMUS\0";
/// Format version of the serialized state.
pub const VERSION: u32 = 1;
/// Everything an instance needs to continue from a saved point.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Snapshot {
    pub guid: String,
    pub state: State,
    #[serde(with = "opt_f64_bits")]
    pub stop_time: Option<f64>,
    pub model: ModelSnapshot,
}

/// Serializes a snapshot into its self-contained byte form.
pub fn to_bytes(s: &Snapshot) -> Result<Vec<u8>> {
    let payload =
        serde_json::to_vec(s).map_err(|e| Error::Fmi(format!("cannot serialize state: {e}")))?;
    let mut out = Vec::with_capacity(payload.len() + 64);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&VERSION.to_le_bytes());
    out.extend_from_slice(&(s.guid.len() as u32).to_le_bytes());
    out.extend_from_slice(s.guid.as_bytes());
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(&payload);
    let crc = crc32fast::hash(&out);
    out.extend_from_slice(&crc.to_le_bytes());
    Ok(out)
}

/// Parses bytes written by [`to_bytes`] for the model `expected_guid`.
pub fn from_bytes(bytes: &[u8], expected_guid: &str) -> Result<Snapshot> {
    let bad = |why: &str| Error::Fmi(format!("serialized FMU state refused: {why}"));
    if bytes.len() < 8 + 4 + 4 + 8 + 4 || &bytes[..8] != MAGIC {
        return Err(bad("not a vbi-cosim FMU state (bad magic)"));
    }
    let (body, crc) = bytes.split_at(bytes.len() - 4);
    if crc32fast::hash(body).to_le_bytes() != crc {
        return Err(bad("checksum mismatch (corrupted bytes)"));
    }
    let u32_at = |i: usize| u32::from_le_bytes(body[i..i + 4].try_into().unwrap());
    let version = u32_at(8);
    if version != VERSION {
        return Err(bad(&format!(
            "format version {version}, expected {VERSION}"
        )));
    }
    let glen = u32_at(12) as usize;
    let gend = 16usize
        .checked_add(glen)
        .filter(|e| e + 8 <= body.len())
        .ok_or_else(|| bad("truncated"))?;
    let guid = std::str::from_utf8(&body[16..gend]).map_err(|_| bad("GUID is not UTF-8"))?;
    if guid != expected_guid {
        return Err(bad(&format!(
            "saved by model {guid}, this instance is {expected_guid}"
        )));
    }
    let plen = u64::from_le_bytes(body[gend..gend + 8].try_into().unwrap());
    let payload = &body[gend + 8..];
    if payload.len() as u64 != plen {
        return Err(bad("length mismatch"));
    }
    let s: Snapshot = serde_json::from_slice(payload).map_err(|e| bad(&e.to_string()))?;
    if s.guid != expected_guid {
        return Err(bad("GUID in payload differs"));
    }
    Ok(s)
}

/// Serde helper: `Vec<f64>` as bit patterns.
pub mod f64_bits {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer>(v: &[f64], s: S) -> Result<S::Ok, S::Error> {
        v.iter()
            .map(|x| x.to_bits())
            .collect::<Vec<u64>>()
            .serialize(s)
    }
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
        Ok(Vec::<u64>::deserialize(d)?
            .into_iter()
            .map(f64::from_bits)
            .collect())
    }
}

/// Serde helper: `Option<f64>` as a bit pattern.
pub mod opt_f64_bits {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer>(v: &Option<f64>, s: S) -> Result<S::Ok, S::Error> {
        v.map(f64::to_bits).serialize(s)
    }
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<f64>, D::Error> {
        Ok(Option::<u64>::deserialize(d)?.map(f64::from_bits))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Snapshot {
        Snapshot {
            guid: "{g}".into(),
            state: State::StepComplete,
            stop_time: Some(2.5),
            model: ModelSnapshot {
                reals: vec![0.1, -1e-300, f64::NAN, 1.0 / 3.0],
                ints: vec![3],
            },
        }
    }

    #[test]
    fn bytes_round_trip_bit_exactly() {
        let b = to_bytes(&sample()).unwrap();
        let s = from_bytes(&b, "{g}").unwrap();
        let bits =
            |s: &Snapshot| -> Vec<u64> { s.model.reals.iter().map(|x| x.to_bits()).collect() };
        assert_eq!(bits(&s), bits(&sample()));
        assert_eq!(s.stop_time, Some(2.5));
    }

    #[test]
    fn every_single_byte_corruption_is_refused() {
        let b = to_bytes(&sample()).unwrap();
        for i in 0..b.len() {
            let mut c = b.clone();
            c[i] ^= 0x40;
            assert!(from_bytes(&c, "{g}").is_err(), "byte {i}");
        }
        assert!(from_bytes(&b[..b.len() - 1], "{g}").is_err());
        assert!(from_bytes(&b, "{other}").is_err());
        assert!(from_bytes(b"", "{g}").is_err());
    }
}
