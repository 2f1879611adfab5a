//! Trains of moving axle loads: validated axle lists, JSON train files and the built-in HSLM-A1…A10.
//!
//! A [`Train`] is a list of [`Axle`]s: axle j is `d` metres behind the first axle and carries the
//! load `P` (N); at speed v it is at x0 + v t − d_j (docs/design.md §1, "Trains of moving forces"). The
//! type is plain data (public fields) so that any model can consume it as (offset, load) pairs.
//!
//! Train files (JSON, SI units: d in m, P in N), one train per file in either form
//!
//! ```json
//! {"name": "ICE 3", "d": [0, 2.5, 17.375, 19.875], "P": [160e3, 160e3, 160e3, 160e3], "D": 24.775}
//! {"name": "ICE 3", "axles": [{"d": 0, "P": 160e3}, {"d": 2.5, "P": 160e3}]}
//! [{"d": 0, "P": 160e3}, {"d": 2.5, "P": 160e3}]
//! ```
//!
//! or several trains in one file, `{"trains": {"NAME": {"d": […], "P": […]}, …}}` (the layout of
//! `data/hslm_a.json`) or `{"trains": [{"name": …, …}, …]}`. `D` (optional, m) is the regular
//! coach length; it marks the resonance speeds v = f_n D / i in sweep plots. A bare list takes
//! its name from the caller (the file name).

use serde::Deserialize;
use vbi_core::{Error, Result};

/// Largest number of axles of one train (a bound on user input; the longest freight trains have
/// a few hundred).
pub const MAX_AXLES: usize = 10_000;

/// Largest distance of an axle behind the first one (m): 20 km.
pub const MAX_TRAIN_LENGTH: f64 = 20_000.0;

/// One axle: distance `d` behind the first axle (m, ≥ 0) and load `p` (N, > 0).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Axle {
    pub d: f64,
    pub p: f64,
}

/// A train of axle loads, first axle first (offsets non-decreasing).
#[derive(Clone, Debug, PartialEq)]
pub struct Train {
    pub name: String,
    pub axles: Vec<Axle>,
    /// Regular coach length D (m) when the train has one (HSLM-A: Table E.1); plots mark the
    /// resonance speeds f_n D / i with it.
    pub coach_length: Option<f64>,
}

/// EN 1991-2 Table E.1: (N intermediate coaches, coach length D (m), bogie axle spacing d (m),
/// axle load P (kN)) of HSLM-A1 … A10.
pub const HSLM_A_TABLE_E1: [(usize, f64, f64, f64); 10] = [
    (18, 18.0, 2.0, 170.0),
    (17, 19.0, 3.5, 200.0),
    (16, 20.0, 2.0, 180.0),
    (15, 21.0, 3.0, 190.0),
    (14, 22.0, 2.0, 170.0),
    (13, 23.0, 2.0, 180.0),
    (13, 24.0, 2.0, 190.0),
    (12, 25.0, 2.5, 190.0),
    (11, 26.0, 2.0, 210.0),
    (11, 27.0, 2.0, 210.0),
];

/// The axles of HSLM-A1 … A10, shipped with the crate (provenance in `data/README.md`).
const HSLM_A_JSON: &str = include_str!("../../../data/hslm_a.json");

impl Train {
    /// A validated train; errors name the field (`name.d[3]`, `name.P[0]`, …).
    pub fn new(name: impl Into<String>, axles: Vec<Axle>) -> Result<Self> {
        let t = Train {
            name: name.into(),
            axles,
            coach_length: None,
        };
        t.validate()?;
        Ok(t)
    }

    /// Checks: at least one axle (at most [`MAX_AXLES`]), offsets finite, ≥ 0, non-decreasing and
    /// at most [`MAX_TRAIN_LENGTH`], loads finite and > 0, D (if given) finite and > 0.
    pub fn validate(&self) -> Result<()> {
        let n = &self.name;
        if self.axles.is_empty() {
            return Err(Error::param(
                format!("train {n}"),
                "has no axles (give at least one {\"d\": 0, \"P\": …})",
            ));
        }
        if self.axles.len() > MAX_AXLES {
            return Err(Error::param(
                format!("train {n}"),
                format!("has {} axles, at most {MAX_AXLES}", self.axles.len()),
            ));
        }
        let mut prev = 0.0;
        for (j, a) in self.axles.iter().enumerate() {
            if !(a.d.is_finite() && a.d >= 0.0) {
                return Err(Error::param(
                    format!("{n}.d[{j}]"),
                    format!(
                        "must be a finite distance >= 0 behind the first axle, got {}",
                        a.d
                    ),
                ));
            }
            if a.d < prev {
                return Err(Error::param(
                    format!("{n}.d[{j}]"),
                    format!(
                        "offsets must be sorted (first axle first): {} after {prev}",
                        a.d
                    ),
                ));
            }
            if a.d > MAX_TRAIN_LENGTH {
                return Err(Error::param(
                    format!("{n}.d[{j}]"),
                    format!("must be at most {MAX_TRAIN_LENGTH} m, got {}", a.d),
                ));
            }
            if !(a.p.is_finite() && a.p > 0.0) {
                return Err(Error::param(
                    format!("{n}.P[{j}]"),
                    format!("must be a finite axle load > 0 (N), got {}", a.p),
                ));
            }
            prev = a.d;
        }
        if let Some(d) = self.coach_length {
            if !(d.is_finite() && d > 0.0) {
                return Err(Error::param(
                    format!("{n}.D"),
                    format!("must be a coach length > 0 (m), got {d}"),
                ));
            }
        }
        Ok(())
    }

    /// Distance from the first to the last axle (m).
    pub fn length(&self) -> f64 {
        self.axles.last().map_or(0.0, |a| a.d)
    }

    /// Sum of the axle loads (N).
    pub fn total_load(&self) -> f64 {
        self.axles.iter().map(|a| a.p).sum()
    }

    /// The axles as (offset d_j, load P_j) pairs, the form the multi-contact systems take.
    pub fn contacts(&self) -> Vec<(f64, f64)> {
        self.axles.iter().map(|a| (a.d, a.p)).collect()
    }

    /// HSLM-A`i` (i = 1..=10) of EN 1991-2 Annex E, from the shipped axle list.
    pub fn hslm_a(i: usize) -> Result<Train> {
        if !(1..=10).contains(&i) {
            return Err(Error::param(
                "train",
                format!("HSLM-A{i} does not exist (HSLM-A1 … HSLM-A10)"),
            ));
        }
        let name = format!("HSLM-A{i}");
        let mut all = Train::parse_json(HSLM_A_JSON, "hslm_a.json")?;
        let pos = all
            .iter()
            .position(|t| t.name == name)
            .ok_or_else(|| Error::Msg(format!("built-in HSLM data lacks {name}")))?;
        let mut t = all.swap_remove(pos);
        t.coach_length = Some(HSLM_A_TABLE_E1[i - 1].1);
        Ok(t)
    }

    /// A built-in train by name: `hslm-a1` … `hslm-a10` (any case); None for other names.
    pub fn builtin(name: &str) -> Option<Result<Train>> {
        let lower = name.trim().to_ascii_lowercase();
        let rest = lower.strip_prefix("hslm-a")?;
        Some(match rest.parse::<usize>() {
            Ok(i) => Train::hslm_a(i),
            Err(_) => Err(Error::param(
                "train",
                format!("unknown built-in train `{name}` (hslm-a1 … hslm-a10)"),
            )),
        })
    }

    /// Built-in trains from a list `hslm-a1,hslm-a4` with ranges `hslm-a1..a10` (or
    /// `hslm-a1..hslm-a10`); `hslm-a` alone is all ten. None when `spec` names no built-in train
    /// (then it is a file name).
    pub fn builtin_list(spec: &str) -> Option<Result<Vec<Train>>> {
        let lower = spec.trim().to_ascii_lowercase();
        if !lower.starts_with("hslm-a") {
            return None;
        }
        let mut out = Vec::new();
        for item in lower.split(',').map(str::trim) {
            let r = hslm_range(item)
                .and_then(|(a, b)| (a..=b).map(Train::hslm_a).collect::<Result<Vec<_>>>());
            match r {
                Ok(v) => out.extend(v),
                Err(e) => return Some(Err(e)),
            }
        }
        Some(Ok(out))
    }

    /// Parses train JSON (the forms of the module docs); `default_name` names unnamed trains.
    pub fn parse_json(text: &str, default_name: &str) -> Result<Vec<Train>> {
        let file: TrainFile = serde_json::from_str(text)
            .map_err(|e| Error::Msg(format!("malformed train file: {e}")))?;
        let trains = match file {
            TrainFile::Many { trains } => match trains {
                ManyTrains::Map(m) => m
                    .into_iter()
                    .map(|(k, t)| t.into_train(Some(k), default_name))
                    .collect::<Result<Vec<_>>>()?,
                ManyTrains::List(v) => v
                    .into_iter()
                    .map(|t| t.into_train(None, default_name))
                    .collect::<Result<Vec<_>>>()?,
            },
            TrainFile::One(t) => vec![t.into_train(None, default_name)?],
            TrainFile::Bare(axles) => vec![Train::new(
                default_name,
                axles.into_iter().map(|a| Axle { d: a.d, p: a.p }).collect(),
            )?],
        };
        if trains.is_empty() {
            return Err(Error::param(
                "trains",
                "the file holds no train (an empty \"trains\" list)",
            ));
        }
        Ok(trains)
    }
}

/// `hslm-aI` or `hslm-aI..aJ` / `hslm-aI..hslm-aJ` (lower case) → (I, J); `hslm-a` → (1, 10).
fn hslm_range(item: &str) -> Result<(usize, usize)> {
    let bad = || {
        Error::param(
            "--train",
            format!("`{item}`: expected hslm-aI, hslm-aI..aJ or hslm-a (I, J in 1..=10)"),
        )
    };
    let rest = item.strip_prefix("hslm-a").ok_or_else(bad)?;
    if rest.is_empty() {
        return Ok((1, 10));
    }
    let (a, b) = match rest.split_once("..") {
        Some((a, b)) => {
            let b = b
                .strip_prefix("hslm-a")
                .or(b.strip_prefix('a'))
                .unwrap_or(b);
            (a, b)
        }
        None => (rest, rest),
    };
    let a: usize = a.parse().map_err(|_| bad())?;
    let b: usize = b.parse().map_err(|_| bad())?;
    if !(1..=10).contains(&a) || !(1..=10).contains(&b) || a > b {
        return Err(bad());
    }
    Ok((a, b))
}

#[derive(Deserialize)]
#[serde(untagged)]
enum TrainFile {
    Many { trains: ManyTrains },
    One(TrainJson),
    Bare(Vec<AxleJson>),
}

#[derive(Deserialize)]
#[serde(untagged)]
enum ManyTrains {
    Map(std::collections::BTreeMap<String, TrainJson>),
    List(Vec<TrainJson>),
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct AxleJson {
    d: f64,
    #[serde(rename = "P")]
    p: f64,
}

#[derive(Deserialize)]
struct TrainJson {
    name: Option<String>,
    d: Option<Vec<f64>>,
    #[serde(rename = "P")]
    p: Option<Vec<f64>>,
    axles: Option<Vec<AxleJson>>,
    #[serde(rename = "D")]
    coach_length: Option<f64>,
}

impl TrainJson {
    fn into_train(self, key: Option<String>, default_name: &str) -> Result<Train> {
        let name = self.name.or(key).unwrap_or_else(|| default_name.into());
        let axles =
            match (self.d, self.p, self.axles) {
                (Some(d), Some(p), None) => {
                    if d.len() != p.len() {
                        return Err(Error::param(
                            format!("{name}.P"),
                            format!("has {} loads for {} offsets `d`", p.len(), d.len()),
                        ));
                    }
                    d.into_iter().zip(p).map(|(d, p)| Axle { d, p }).collect()
                }
                (None, None, Some(a)) => a.into_iter().map(|a| Axle { d: a.d, p: a.p }).collect(),
                (None, None, None) => Vec::new(),
                _ => return Err(Error::param(
                    format!("train {name}"),
                    "give either the lists \"d\" and \"P\" or \"axles\": [{\"d\": …, \"P\": …}]",
                )),
            };
        let t = Train {
            name,
            axles,
            coach_length: self.coach_length,
        };
        t.validate()?;
        Ok(t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// HSLM-A1 … A10 against EN 1991-2 Table E.1 and the geometry of Figure E.1: N intermediate
    /// coaches give 2N + 14 axles (two 4-axle power cars, N + 3 coach bogies: the end coaches'
    /// outer bogies and N + 1 shared Jacobs bogies); power-car axles at 0, 3, 14, 17 m; the first
    /// coach axle 3.525 m behind the last power-car axle; coach bogie axle spacing d; shared
    /// bogies D apart; every load P; the train symmetric end to end.
    #[test]
    fn hslm_a_matches_en1991_2_table_e1() {
        for (i, &(n, big_d, d, p_kn)) in HSLM_A_TABLE_E1.iter().enumerate() {
            let t = Train::hslm_a(i + 1).unwrap();
            let name = format!("HSLM-A{}", i + 1);
            assert_eq!(t.name, name);
            assert_eq!(t.coach_length, Some(big_d));
            let ax = &t.axles;
            assert_eq!(ax.len(), 2 * n + 14, "{name}: axle count");
            for a in ax {
                assert_eq!(a.p, p_kn * 1e3, "{name}: load");
            }
            for (k, want) in [0.0, 3.0, 14.0, 17.0, 20.525].iter().enumerate() {
                assert!((ax[k].d - want).abs() < 1e-9, "{name}: axle {k}");
            }
            // Coach bogies: axles 4,5 (end coach), then N + 1 shared bogies, then the other end
            // coach's bogie, each a pair d apart.
            let bogies = n + 3;
            for b in 0..bogies {
                let (a0, a1) = (ax[4 + 2 * b].d, ax[5 + 2 * b].d);
                assert!((a1 - a0 - d).abs() < 1e-9, "{name}: bogie {b} spacing");
            }
            for b in 1..=n {
                let c0 = 0.5 * (ax[4 + 2 * b].d + ax[5 + 2 * b].d);
                let c1 = 0.5 * (ax[6 + 2 * b].d + ax[7 + 2 * b].d);
                assert!((c1 - c0 - big_d).abs() < 1e-9, "{name}: coach {b} length");
            }
            let len = t.length();
            for (a, b) in ax.iter().zip(ax.iter().rev()) {
                assert!((a.d - (len - b.d)).abs() < 1e-9, "{name}: symmetry");
            }
        }
    }

    #[test]
    fn built_in_lists_and_ranges() {
        let all = Train::builtin_list("hslm-a1..a10").unwrap().unwrap();
        assert_eq!(all.len(), 10);
        assert_eq!(all[9].name, "HSLM-A10");
        let two = Train::builtin_list("HSLM-A1,hslm-a4").unwrap().unwrap();
        assert_eq!(
            two.iter().map(|t| t.name.as_str()).collect::<Vec<_>>(),
            ["HSLM-A1", "HSLM-A4"]
        );
        assert_eq!(
            Train::builtin_list("hslm-a2..hslm-a3")
                .unwrap()
                .unwrap()
                .len(),
            2
        );
        assert_eq!(Train::builtin_list("hslm-a").unwrap().unwrap().len(), 10);
        assert!(Train::builtin_list("my_train.json").is_none());
        for bad in ["hslm-a11", "hslm-a0", "hslm-a5..a2", "hslm-ax"] {
            let e = Train::builtin_list(bad).unwrap().unwrap_err().to_string();
            assert!(e.contains("hslm"), "{bad}: {e}");
        }
        assert!(Train::builtin("hslm-a3").unwrap().is_ok());
        assert!(Train::builtin("ice3").is_none());
    }

    #[test]
    fn json_forms_parse_to_the_same_train() {
        let forms = [
            r#"{"name": "T", "d": [0, 2.5, 20], "P": [1e5, 1e5, 2e5]}"#,
            r#"{"name": "T", "axles": [{"d": 0, "P": 1e5}, {"d": 2.5, "P": 1e5}, {"d": 20, "P": 2e5}]}"#,
            r#"[{"d": 0, "P": 1e5}, {"d": 2.5, "P": 1e5}, {"d": 20, "P": 2e5}]"#,
            r#"{"trains": {"T": {"d": [0, 2.5, 20], "P": [1e5, 1e5, 2e5]}}}"#,
            r#"{"trains": [{"name": "T", "d": [0, 2.5, 20], "P": [1e5, 1e5, 2e5]}]}"#,
        ];
        for f in forms {
            let t = Train::parse_json(f, "T").unwrap();
            assert_eq!(t.len(), 1, "{f}");
            assert_eq!(t[0].name, "T");
            assert_eq!(t[0].contacts(), vec![(0.0, 1e5), (2.5, 1e5), (20.0, 2e5)]);
            assert_eq!(t[0].total_load(), 4e5);
        }
    }

    #[test]
    fn bad_trains_give_one_line_errors_naming_the_field() {
        for (json, field) in [
            (r#"{"name": "T", "d": [], "P": []}"#, "train T"),
            (r#"{"name": "T"}"#, "train T"),
            (r#"[]"#, "train x"),
            (r#"{"name": "T", "d": [0, 5, 3], "P": [1, 1, 1]}"#, "T.d[2]"),
            (r#"{"name": "T", "d": [-1, 5], "P": [1, 1]}"#, "T.d[0]"),
            (r#"{"name": "T", "d": [0, 5], "P": [1, 0]}"#, "T.P[1]"),
            (r#"{"name": "T", "d": [0, 5], "P": [1, -3]}"#, "T.P[1]"),
            (r#"{"name": "T", "d": [0, 5], "P": [1]}"#, "T.P"),
            (r#"{"name": "T", "d": [0], "P": [1], "D": -2}"#, "T.D"),
            (r#"{"trains": []}"#, "trains"),
        ] {
            let e = Train::parse_json(json, "x").unwrap_err().to_string();
            assert!(e.contains(field), "{json}: {e}");
            assert!(!e.contains('\n'), "{e}");
        }
        let e = Train::parse_json("{not json", "x").unwrap_err().to_string();
        assert!(e.contains("malformed train file"), "{e}");
    }
}
