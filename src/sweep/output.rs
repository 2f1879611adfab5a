//! Sweep outputs: the envelope CSV, JSON Lines shards and their merge, the summary table.
//!
//! A shard file's first line is its header `{"vbi_sweep": 1, "shard": [I, N], "jobs": J,
//! "plan": {…}}`; every further line is one [`SweepRecord`] (with the bridge and train names for
//! readers). Floats are written in their shortest round-trip form and read back exactly, so the
//! merge of all shards writes the same CSV, byte for byte, as the unsharded run.

use std::fmt::Write as _;
use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::{Shard, SweepOutcome, SweepPlan, SweepRecord};
use crate::error::{Error, Result};

/// The CSV header (SI: m, m/s², s).
pub const CSV_HEADER: &str = "bridge,train,v_kmh,w_max,a_max,daf,w_static,t_w_max,t_a_max";

/// The envelope as CSV text: one row per passage in job order.
pub fn csv_text(o: &SweepOutcome) -> String {
    let mut s = String::with_capacity(96 * (o.records.len() + 1));
    s.push_str(CSV_HEADER);
    s.push('\n');
    for r in &o.records {
        let (b, t, _) = o.plan.job(r.job);
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{}",
            csv_field(&o.plan.bridges[b].name),
            csv_field(&o.plan.trains[t].name),
            r.v_kmh,
            r.w_max,
            r.a_max,
            r.daf,
            r.w_static,
            r.t_w_max,
            r.t_a_max
        );
    }
    s
}

/// Quotes a name for CSV when it needs it.
fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// Creates (truncates) an output file up front, so a bad path fails before the work.
pub fn create(path: &Path, flag: &str) -> Result<std::fs::File> {
    std::fs::File::create(path)
        .map_err(|e| Error::param(flag, format!("cannot write {}: {e}", path.display())))
}

/// Writes `text` to an already created file.
pub fn write_all(mut f: std::fs::File, path: &Path, text: &str) -> Result<()> {
    f.write_all(text.as_bytes())
        .and_then(|_| f.flush())
        .map_err(|e| Error::io(format!("writing {}", path.display()), e))
}

#[derive(Serialize, Deserialize)]
struct Header {
    vbi_sweep: u32,
    shard: [usize; 2],
    jobs: usize,
    plan: SweepPlan,
}

#[derive(Serialize, Deserialize)]
struct Line {
    bridge: String,
    train: String,
    #[serde(flatten)]
    record: SweepRecord,
}

/// The JSON Lines text of a shard.
pub fn shard_text(plan: &SweepPlan, shard: Shard, records: &[SweepRecord]) -> Result<String> {
    let head = Header {
        vbi_sweep: 1,
        shard: [shard.index, shard.count],
        jobs: plan.jobs(),
        plan: plan.clone(),
    };
    let ser = |e: serde_json::Error| Error::Msg(format!("cannot serialise the shard: {e}"));
    let mut s = serde_json::to_string(&head).map_err(ser)?;
    s.push('\n');
    for r in records {
        let (b, t, _) = plan.job(r.job);
        let line = Line {
            bridge: plan.bridges[b].name.clone(),
            train: plan.trains[t].name.clone(),
            record: *r,
        };
        s.push_str(&serde_json::to_string(&line).map_err(ser)?);
        s.push('\n');
    }
    Ok(s)
}

/// Merges shard files into the outcome of the whole sweep; every shard 1..=N once, the same
/// plan in each, every job once.
pub fn merge(paths: &[PathBuf]) -> Result<SweepOutcome> {
    let mut plan: Option<(SweepPlan, usize)> = None;
    let mut seen = Vec::new();
    let mut records = Vec::new();
    for path in paths {
        let text = std::fs::read_to_string(path).map_err(|e| Error::File {
            path: path.clone(),
            reason: format!("cannot read shard: {e}"),
        })?;
        let bad = |line: usize, why: String| Error::File {
            path: path.clone(),
            reason: format!("line {line}: {why}"),
        };
        let mut lines = text.lines();
        let head: Header = serde_json::from_str(lines.next().unwrap_or(""))
            .map_err(|e| bad(1, format!("not a vbi sweep shard header: {e}")))?;
        let [i, n] = head.shard;
        match &plan {
            None => plan = Some((head.plan, n)),
            Some((p, count)) => {
                if *p != head.plan || *count != n {
                    return Err(bad(
                        1,
                        "the shard belongs to a different sweep (plan or shard count differs)"
                            .into(),
                    ));
                }
            }
        }
        if seen.contains(&i) {
            return Err(bad(1, format!("shard {i}/{n} given twice")));
        }
        seen.push(i);
        for (k, l) in lines.enumerate().filter(|(_, l)| !l.trim().is_empty()) {
            let line: Line = serde_json::from_str(l)
                .map_err(|e| bad(k + 2, format!("malformed record: {e}")))?;
            records.push(line.record);
        }
    }
    let Some((plan, n)) = plan else {
        return Err(Error::param("--merge", "no shard files given"));
    };
    seen.sort_unstable();
    if seen != (1..=n).collect::<Vec<_>>() {
        return Err(Error::param(
            "--merge",
            format!("needs all {n} shards once each, got shards {seen:?}"),
        ));
    }
    records.sort_by_key(|r| r.job);
    let jobs = plan.jobs();
    if records.len() != jobs || records.iter().enumerate().any(|(k, r)| r.job != k) {
        return Err(Error::param(
            "--merge",
            format!(
                "the shards hold {} records for {jobs} jobs (missing or repeated jobs)",
                records.len()
            ),
        ));
    }
    Ok(SweepOutcome { plan, records })
}

/// The printed summary: the plan, then one row per bridge × train with the worst cases and the
/// verdict against the acceleration limit.
pub fn summary(o: &SweepOutcome) -> String {
    let p = &o.plan;
    let mut s = String::new();
    let (v0, v1) = (p.speeds_kmh[0], p.speeds_kmh[p.speeds_kmh.len() - 1]);
    let _ = writeln!(
        s,
        "vbi sweep: {} bridge(s) x {} train(s) x {} speed(s) {v0}..{v1} km/h = {} passages; {}, {}; limit {} m/s² ({})",
        p.bridges.len(),
        p.trains.len(),
        p.speeds_kmh.len(),
        p.jobs(),
        p.model_name(),
        p.method.describe(),
        p.a_limit,
        p.limit_from
    );
    for b in &p.bridges {
        let bp = &b.params;
        let f1 = bp.omega(1) / (2.0 * std::f64::consts::PI);
        let fn_ = bp.omega(bp.n_modes) / (2.0 * std::f64::consts::PI);
        let _ = writeln!(
            s,
            "  bridge {}: L = {} m, m = {} kg/m, f1 = {f1:.3} Hz, zeta1 = {:.3} %, {} mode(s) up to {fn_:.1} Hz ({}), monitor x = {} m; {}",
            b.name,
            bp.length,
            bp.mass_per_length,
            100.0 * bp.damping_ratio(1),
            bp.n_modes,
            b.modes_from,
            b.monitor,
            en_check(v1, bp.length, f1)
        );
    }
    let multi = p.bridges.len() > 1;
    let bw = p
        .bridges
        .iter()
        .map(|b| b.name.len())
        .max()
        .unwrap_or(6)
        .max(6);
    let tw = p
        .trains
        .iter()
        .map(|t| t.name.len())
        .max()
        .unwrap_or(5)
        .max(5);
    if multi {
        let _ = write!(s, "{:<bw$}  ", "bridge");
    }
    let _ = writeln!(
        s,
        "{:<tw$}  {:>12} {:>9}  {:>10} {:>9}  {:>7} {:>9}  verdict",
        "train", "a_max m/s²", "at km/h", "w_max mm", "at km/h", "DAF", "at km/h"
    );
    for w in o.worst() {
        if multi {
            let _ = write!(s, "{:<bw$}  ", p.bridges[w.bridge].name);
        }
        let verdict = if w.a_max <= p.a_limit { "pass" } else { "FAIL" };
        let _ = writeln!(
            s,
            "{:<tw$}  {:>12.3} {:>9}  {:>10.3} {:>9}  {:>7.3} {:>9}  {verdict} ({:.2} x limit)",
            p.trains[w.train].name,
            w.a_max,
            w.v_a,
            1e3 * w.w_max,
            w.v_w,
            w.daf,
            w.v_daf,
            w.a_max / p.a_limit
        );
    }
    s
}

/// EN 1991-2 Figure 6.9/6.10 note for the summary.
fn en_check(v_max_kmh: f64, span: f64, f1: f64) -> String {
    match crate::en1991::dynamic_analysis(v_max_kmh, span, f1) {
        Ok(crate::en1991::DynamicAnalysis::Required(r)) => {
            format!("EN 1991-2: dynamic analysis required ({r})")
        }
        Ok(crate::en1991::DynamicAnalysis::NotRequired(r)) => {
            format!("EN 1991-2: no dynamic analysis required by speed and frequency ({r})")
        }
        Err(e) => format!("EN 1991-2 check not applicable: {e}"),
    }
}
