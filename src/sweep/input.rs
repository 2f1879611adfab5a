//! Sweep inputs: speed ranges, train lists and files, bridges (scenario, bridge file, inventories in JSON or CSV), mode counts.
//!
//! A bridge file or inventory row must state what the sweep needs (no silent seed values):
//! `L`, `m`, the stiffness (`E` and `I`, or `f1`) and the damping (`c`, `zeta`, or `type`, an
//! EN 1991-2 Table 6.6 bridge type, plus `delta_zeta: true` to add Δζ of eq. (6.13)). Optional:
//! `name`, `n_modes` (else the EN 1990 A2.4.4.2.1 frequency range, see [`ModeRule`]).
//!
//! ```json
//! [{"name": "Br 12.3", "L": 15, "m": 20000, "f1": 6, "zeta": 0.0135},
//!  {"name": "Br 14.1", "L": 21, "m": 14000, "E": 3.4e10, "I": 0.9, "type": "prestressed-concrete"}]
//! ```
//!
//! CSV: the same fields as columns (header row), an empty cell for an absent value.

use std::path::Path;

use serde::Deserialize;

use super::{BridgeCase, TrainCase};
use crate::en1991::{delta_zeta, table_6_6_zeta, BridgeType};
use crate::error::{Error, Result};
use crate::physics::bridge::MAX_MODES;
use crate::physics::{BridgeParams, Train};
use crate::scenario::Scenario;

/// Largest number of speeds of one sweep.
pub const MAX_SPEEDS: usize = 100_000;

/// Highest speed accepted (km/h).
pub const MAX_SPEED_KMH: f64 = 2000.0;

/// Parses `140:420:2.5` (start:stop:step, stop included when the step lands on it), `160,200`
/// and mixtures `140:200:10,250`; sorted, duplicates removed; km/h, each in (0, 2000].
pub fn parse_speeds(spec: &str) -> Result<Vec<f64>> {
    let bad = |why: String| Error::param("--speeds", why);
    let mut out = Vec::new();
    for item in spec.split(',').map(str::trim) {
        if item.is_empty() {
            return Err(bad(format!("empty item in `{spec}`")));
        }
        let parts: Vec<&str> = item.split(':').collect();
        let num = |s: &str| -> Result<f64> {
            s.trim()
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| bad(format!("`{s}` is not a number (in `{item}`)")))
        };
        match parts.as_slice() {
            [v] => out.push(num(v)?),
            [a, b, st] => {
                let (a, b, st) = (num(a)?, num(b)?, num(st)?);
                if st <= 0.0 {
                    return Err(bad(format!("the step of `{item}` must be > 0")));
                }
                if b < a {
                    return Err(bad(format!("`{item}` is empty (stop {b} below start {a})")));
                }
                let n = ((b - a) / st * (1.0 + 1e-12) + 1e-9).floor();
                if n + 1.0 > MAX_SPEEDS as f64 {
                    return Err(bad(format!(
                        "`{item}` has {} speeds, at most {MAX_SPEEDS}",
                        n + 1.0
                    )));
                }
                // Rounded to 1e-9 km/h so 140 + 3·0.1 prints as 140.3.
                out.extend((0..=n as usize).map(|i| ((a + i as f64 * st) * 1e9).round() / 1e9));
            }
            _ => return Err(bad(format!("`{item}`: expected V or START:STOP:STEP"))),
        }
        if out.len() > MAX_SPEEDS {
            return Err(bad(format!("more than {MAX_SPEEDS} speeds")));
        }
    }
    for &v in &out {
        if !(v > 0.0 && v <= MAX_SPEED_KMH) {
            return Err(bad(format!(
                "speeds must be in (0, {MAX_SPEED_KMH}] km/h, got {v}"
            )));
        }
    }
    out.sort_by(f64::total_cmp);
    out.dedup();
    Ok(out)
}

/// Trains from `--train` values: built-in `hslm-a1..a10`, `hslm-a1,hslm-a4`, or train files.
pub fn parse_trains(specs: &[String]) -> Result<Vec<TrainCase>> {
    let mut out = Vec::new();
    for spec in specs {
        for item in spec.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            match Train::builtin_list(item) {
                Some(t) => out.extend(t?.iter().map(TrainCase::from_train)),
                None => out.extend(
                    load_trains(Path::new(item))?
                        .iter()
                        .map(TrainCase::from_train),
                ),
            }
        }
    }
    if out.is_empty() {
        return Err(Error::param(
            "--train",
            "give at least one train (e.g. hslm-a1..a10)",
        ));
    }
    Ok(out)
}

/// Reads a train file (one or several trains, `vbi_physics::train` formats).
pub fn load_trains(path: &Path) -> Result<Vec<Train>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::File {
        path: path.into(),
        reason: format!("cannot read train file (not a built-in hslm-aN either): {e}"),
    })?;
    let stem = path
        .file_stem()
        .map_or("train".into(), |s| s.to_string_lossy().into_owned());
    Train::parse_json(&text, &stem).map_err(|e| match e {
        Error::Msg(reason) => Error::File {
            path: path.into(),
            reason,
        },
        Error::InvalidParameter { field, reason } => Error::File {
            path: path.into(),
            reason: format!("invalid parameter `{field}`: {reason}"),
        },
        other => other,
    })
}

/// How many modes a bridge gets.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ModeRule {
    /// `--modes N` for every bridge.
    Count(usize),
    /// `--max-frequency F`: the modes up to max(F, 1.5 f1, f3) (EN 1990 A2.4.4.2.1(4)P), for
    /// every bridge.
    MaxFrequency(f64),
    /// A bridge's own `n_modes` when it states one, else the EN range with 30 Hz.
    Default,
}

/// One bridge entry of a file (every field optional at parse time; [`BridgeEntry::resolve`]
/// says what is missing).
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BridgeEntry {
    pub name: Option<String>,
    #[serde(rename = "L")]
    pub length: Option<f64>,
    pub m: Option<f64>,
    #[serde(rename = "E")]
    pub e: Option<f64>,
    #[serde(rename = "I")]
    pub i: Option<f64>,
    pub f1: Option<f64>,
    pub c: Option<f64>,
    pub zeta: Option<f64>,
    pub n_modes: Option<usize>,
    #[serde(rename = "type")]
    pub kind: Option<String>,
    pub delta_zeta: Option<bool>,
}

impl BridgeEntry {
    /// The bridge parameters (n_modes None when the entry does not state it); `who` names the
    /// entry in errors.
    pub fn resolve(&self, who: &str) -> Result<(String, BridgeParams, Option<usize>)> {
        let need = |v: Option<f64>, f: &str| {
            v.ok_or_else(|| Error::param(format!("{who}.{f}"), "is required"))
        };
        let length = need(self.length, "L")?;
        let mut p = BridgeParams {
            length,
            mass_per_length: need(self.m, "m")?,
            n_modes: 1,
            ..Default::default()
        };
        match (self.e, self.i, self.f1) {
            (Some(e), Some(i), None) => (p.youngs_modulus, p.second_moment) = (e, i),
            (None, None, Some(f1)) => p.f1 = Some(f1),
            _ => {
                return Err(Error::param(
                    format!("{who}.f1"),
                    "give the stiffness as `E` and `I`, or as `f1` (Hz), one way",
                ))
            }
        }
        let dz = self.delta_zeta.unwrap_or(false);
        match (self.c, self.zeta, &self.kind) {
            (Some(c), None, None) if !dz => p.damping = c,
            (None, Some(z), None) if !dz => p.zeta = Some(z),
            (None, None, Some(k)) => {
                let k = BridgeType::parse(k).map_err(|e| retag(e, who))?;
                let extra = if dz { delta_zeta(length)? } else { 0.0 };
                p.zeta = Some(table_6_6_zeta(k, length)? + extra);
            }
            (_, _, None) if dz => return Err(Error::param(
                format!("{who}.delta_zeta"),
                "needs the EN damping of `type` (Table 6.6); with your own `zeta` add Δζ yourself",
            )),
            _ => return Err(Error::param(
                format!("{who}.zeta"),
                "give the damping one way: `c` (N s/m²), `zeta`, or `type` (EN 1991-2 Table 6.6)",
            )),
        }
        let name = self.name.clone().unwrap_or_else(|| who.to_string());
        p.validate(&format!("{who}."))?;
        if let Some(n) = self.n_modes {
            p.n_modes = n;
            p.validate(&format!("{who}."))?;
        }
        Ok((name, p, self.n_modes))
    }
}

fn retag(e: Error, who: &str) -> Error {
    match e {
        Error::InvalidParameter { field, reason } => Error::param(format!("{who}.{field}"), reason),
        other => other,
    }
}

fn read(path: &Path, what: &str) -> Result<String> {
    std::fs::read_to_string(path).map_err(|e| Error::File {
        path: path.into(),
        reason: format!("cannot read {what}: {e}"),
    })
}

fn file_err(path: &Path) -> impl Fn(Error) -> Error + '_ {
    move |e| match e {
        Error::Msg(reason) => Error::File {
            path: path.into(),
            reason,
        },
        other => other,
    }
}

/// A single-bridge file (`--bridge-file`).
pub fn load_bridge_file(path: &Path) -> Result<(String, BridgeParams, Option<usize>)> {
    let text = read(path, "bridge file")?;
    let e: BridgeEntry = serde_json::from_str(&text)
        .map_err(|e| Error::Msg(format!("malformed bridge file: {e}")))
        .map_err(file_err(path))?;
    let stem = path
        .file_stem()
        .map_or("bridge".into(), |s| s.to_string_lossy().into_owned());
    let (name, p, n) = e.resolve("bridge")?;
    let name = if e.name.is_some() { name } else { stem };
    Ok((name, p, n))
}

/// A bridge inventory (`--bridges FILE.json|csv`): JSON list (or `{"bridges": [...]}`) or CSV.
pub fn load_bridges(path: &Path) -> Result<Vec<(String, BridgeParams, Option<usize>)>> {
    let text = read(path, "bridge list")?;
    let is_csv = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("csv"));
    let entries: Vec<BridgeEntry> = if is_csv {
        let mut rdr = csv::ReaderBuilder::new()
            .trim(csv::Trim::All)
            .from_reader(text.as_bytes());
        rdr.deserialize()
            .enumerate()
            .map(|(i, r)| {
                r.map_err(|e| Error::Msg(format!("malformed bridge list, row {}: {e}", i + 2)))
            })
            .collect::<Result<Vec<_>>>()
            .map_err(file_err(path))?
    } else {
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum List {
            Plain(Vec<BridgeEntry>),
            Wrapped { bridges: Vec<BridgeEntry> },
        }
        match serde_json::from_str::<List>(&text)
            .map_err(|e| Error::Msg(format!("malformed bridge list: {e}")))
            .map_err(file_err(path))?
        {
            List::Plain(v) | List::Wrapped { bridges: v } => v,
        }
    };
    if entries.is_empty() {
        return Err(Error::File {
            path: path.into(),
            reason: "the bridge list is empty".into(),
        });
    }
    entries
        .iter()
        .enumerate()
        .map(|(i, e)| e.resolve(&format!("bridges[{i}]")))
        .collect()
}

/// The scenario's bridge (`--scenario`; its n_modes counts as stated only when the file has it).
pub fn scenario_bridge(path: Option<&Path>) -> Result<(String, BridgeParams, Option<usize>)> {
    let Some(path) = path else {
        let sc = Scenario::default();
        return Ok((sc.name.unwrap_or_default(), sc.bridge, None));
    };
    let sc = Scenario::load(path)?;
    let stated = read(path, "scenario")
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .is_some_and(|v| v["bridge"].get("n_modes").is_some());
    let stem = path
        .file_stem()
        .map_or("scenario".into(), |s| s.to_string_lossy().into_owned());
    let n = stated.then_some(sc.bridge.n_modes);
    Ok((sc.name.unwrap_or(stem), sc.bridge, n))
}

/// The monitored point of `--monitor`: metres, or a fraction of the span `0.25L`; None = midspan.
pub fn monitor_point(spec: Option<&str>, length: f64) -> Result<f64> {
    let Some(s) = spec else {
        return Ok(0.5 * length);
    };
    let s = s.trim();
    let bad = || {
        Error::param(
            "--monitor",
            format!("expected metres or a fraction like 0.25L, got `{s}`"),
        )
    };
    let x = if let Some(f) = s.strip_suffix(['L', 'l']) {
        f.trim().parse::<f64>().map_err(|_| bad())? * length
    } else {
        s.parse::<f64>().map_err(|_| bad())?
    };
    if !(x.is_finite() && x > 0.0 && x < length) {
        return Err(Error::param(
            "--monitor",
            format!(
                "x = {x} m is off the span: give 0 < x < {length} m (the supports do not move)"
            ),
        ));
    }
    Ok(x)
}

/// Applies the mode rule: returns the bridge with its n_modes and a note of how it was chosen.
pub fn with_modes(
    name: String,
    mut p: BridgeParams,
    stated: Option<usize>,
    rule: ModeRule,
    monitor: Option<&str>,
) -> Result<BridgeCase> {
    let f1 = p.omega(1) / (2.0 * std::f64::consts::PI);
    let en = |base: f64| -> Result<(usize, String)> {
        let fmax = crate::en1991::max_frequency(base, f1, 9.0 * f1);
        let n = ((fmax / f1).sqrt() + 1e-9).floor() as usize;
        if n > MAX_MODES {
            return Err(Error::param(
                "--max-frequency",
                format!("{fmax} Hz needs {n} modes of bridge {name} (f1 = {f1:.3} Hz), at most {MAX_MODES}"),
            ));
        }
        Ok((
            n,
            format!("modes up to max({base} Hz, 1.5 f1, f3) = {fmax:.1} Hz (EN 1990 A2.4.4.2.1)"),
        ))
    };
    let (n, from) = match (rule, stated) {
        (ModeRule::Count(n), _) => (n, "--modes".to_string()),
        (ModeRule::MaxFrequency(f), _) => {
            if !(f.is_finite() && f > 0.0) {
                return Err(Error::param(
                    "--max-frequency",
                    format!("must be > 0 Hz, got {f}"),
                ));
            }
            en(f)?
        }
        (ModeRule::Default, Some(n)) => (n, "the bridge's n_modes".to_string()),
        (ModeRule::Default, None) => en(30.0)?,
    };
    p.n_modes = n;
    p.validate("bridge.").map_err(|e| match e {
        Error::InvalidParameter { field, reason } if field == "bridge.n_modes" => {
            Error::param("--modes", reason)
        }
        other => other,
    })?;
    let monitor = monitor_point(monitor, p.length)?;
    Ok(BridgeCase {
        name,
        params: p,
        monitor,
        modes_from: from,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn speed_ranges() {
        let v = parse_speeds("140:420:2.5").unwrap();
        assert_eq!(v.len(), 113);
        assert_eq!((v[0], v[112]), (140.0, 420.0));
        assert_eq!(parse_speeds("300,160,160").unwrap(), vec![160.0, 300.0]);
        assert_eq!(
            parse_speeds("140:140.3:0.1").unwrap(),
            vec![140.0, 140.1, 140.2, 140.3]
        );
        for bad in [
            "420:140:2.5",
            "-10:100:5",
            "100:200:0",
            "0",
            "abc",
            "1:2",
            "",
            "100:200:-5",
        ] {
            let e = parse_speeds(bad).unwrap_err().to_string();
            assert!(e.contains("--speeds"), "{bad}: {e}");
        }
        assert!(parse_speeds("1:2000000:0.001").is_err());
    }

    #[test]
    fn bridge_entries_state_what_they_need() {
        let e: BridgeEntry = serde_json::from_str(
            r#"{"L": 15, "m": 20000, "f1": 6, "type": "prestressed-concrete", "delta_zeta": true}"#,
        )
        .unwrap();
        let (_, p, n) = e.resolve("b").unwrap();
        assert!((p.zeta.unwrap() - (0.0135 + 0.0065272)).abs() < 1e-6);
        assert_eq!(n, None);
        for (json, field) in [
            (r#"{"m": 1, "f1": 6, "zeta": 0.01}"#, "b.L"),
            (r#"{"L": 15, "m": 1, "zeta": 0.01}"#, "b.f1"),
            (
                r#"{"L": 15, "m": 1, "f1": 6, "E": 1, "zeta": 0.01}"#,
                "b.f1",
            ),
            (r#"{"L": 15, "m": 1, "f1": 6}"#, "b.zeta"),
            (
                r#"{"L": 15, "m": 1, "f1": 6, "zeta": 0.01, "c": 5}"#,
                "b.zeta",
            ),
            (r#"{"L": 15, "m": 1, "f1": 6, "zeta": 1.0}"#, "b.zeta"),
            (
                r#"{"L": 15, "m": 1, "f1": 6, "zeta": 0.01, "delta_zeta": true}"#,
                "b.delta_zeta",
            ),
            (r#"{"L": 15, "m": 1, "f1": 6, "type": "wood"}"#, "b.type"),
        ] {
            let e: BridgeEntry = serde_json::from_str(json).unwrap();
            let msg = e.resolve("b").unwrap_err().to_string();
            assert!(msg.contains(field), "{json}: {msg}");
        }
    }

    #[test]
    fn en_mode_rule_and_monitor() {
        let p = BridgeParams {
            length: 15.0,
            mass_per_length: 2e4,
            f1: Some(6.0),
            zeta: Some(0.0135),
            ..Default::default()
        };
        let b = with_modes("b".into(), p.clone(), None, ModeRule::Default, None).unwrap();
        // max(30, 9, 54) = 54 Hz = f3: three modes.
        assert_eq!(b.params.n_modes, 3);
        assert_eq!(b.monitor, 7.5);
        let b = with_modes(
            "b".into(),
            p.clone(),
            None,
            ModeRule::MaxFrequency(100.0),
            Some("0.25L"),
        )
        .unwrap();
        assert_eq!(b.params.n_modes, 4);
        assert_eq!(b.monitor, 3.75);
        let low = BridgeParams {
            f1: Some(2.0),
            ..p.clone()
        };
        assert_eq!(
            with_modes("b".into(), low, None, ModeRule::Default, None)
                .unwrap()
                .params
                .n_modes,
            3
        );
        let e = with_modes("b".into(), p.clone(), None, ModeRule::Default, Some("16")).unwrap_err();
        assert!(e.to_string().contains("--monitor"), "{e}");
        let e = with_modes("b".into(), p, None, ModeRule::Count(0), None).unwrap_err();
        assert!(e.to_string().contains("--modes"), "{e}");
    }
}
