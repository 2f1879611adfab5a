//! `vbi sweep`: trains × speeds × bridges, the envelopes of deck deflection and acceleration, EN checks.
//!
//! A [`SweepPlan`] (bridges with their modes and monitored point, trains, speeds, model, method,
//! acceleration limit) expands to jobs, one passage each, numbered bridge-major, then train, then
//! speed. [`run`] computes any slice of them across cores with rayon; every job is independent and
//! deterministic, so the results are the same for any thread count and any sharding. The
//! [`SweepOutcome`] (plan + one [`SweepRecord`] per job) feeds the CSV envelope, the JSON Lines
//! shards, the summary table and the plot ([`output`], [`plot`]).
//!
//! Models plug in through [`PassageSolver`]: the moving force (exact modal step, or Dormand–Prince
//! / Newmark-β on the same equations) and the sprung axles ([`sprung::SprungAxleSolver`]: one
//! sprung mass of mass P/g per axle, monolithic modal solve) and trains of RailCars
//! ([`railcar::RailCarSolver`]: the 10-DOF cars condensed onto their contacts, fixed-step Newmark).

pub mod bench;
pub mod input;
pub mod output;
pub mod plot;
pub mod railcar;
pub mod sprung;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::physics::passage_ode::{integrated_peaks, IntegratedMethod};
use crate::physics::{
    Axle, BridgeParams, ExactPassage, ModalBridge, PassageOptions, PassagePeaks, PassageWork, Train,
};

/// The vehicle model of the passages.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Model {
    /// A train of moving axle loads.
    MovingForce,
    /// A train of 10-DOF RailCars on unilateral contacts (`--cars N`).
    Railcar,
    /// One sprung mass per axle (mass P/g; the seed's oscillator or the wheel preset).
    SprungAxle,
}

impl Model {
    pub fn name(self) -> &'static str {
        match self {
            Model::MovingForce => "moving-force",
            Model::Railcar => "railcar",
            Model::SprungAxle => "sprung-axle",
        }
    }
}

/// How a moving-force passage is solved.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", tag = "method")]
pub enum Method {
    /// The exact modal step with refined peaks (default).
    Exact { samples_per_period: f64 },
    /// Dormand–Prince 5(4) at `rtol`, peaks over its dense output.
    Rk45 { rtol: f64 },
    /// Newmark-β average acceleration at step `dt`, peaks over the steps.
    Newmark { dt: f64 },
    /// Newmark-β at `steps_per_period` steps per period of each passage's fastest bridge
    /// component (its highest kept mode, or the passage of the modes' half-waves), peaks refined
    /// between the steps: the sprung-axle default, Fox–Goodwin β = 1/12 ([`sprung::FOX_GOODWIN`]);
    /// average acceleration for the moving force.
    NewmarkPerMode { steps_per_period: f64 },
}

impl Method {
    pub fn describe(&self) -> String {
        match self {
            Method::Exact { .. } => "exact modal step".into(),
            Method::Rk45 { rtol } => format!("rk45, rtol {rtol:e}"),
            Method::Newmark { dt } => format!("newmark, dt {dt} s"),
            Method::NewmarkPerMode { steps_per_period } => {
                format!("newmark, {steps_per_period} steps per fastest period")
            }
        }
    }
}

/// One bridge of the plan: its parameters, resolved mode count and monitored point.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BridgeCase {
    pub name: String,
    pub params: BridgeParams,
    /// Monitored point x (m).
    pub monitor: f64,
    /// How the mode count was chosen (for the summary).
    pub modes_from: String,
}

/// One train of the plan (serialisable axle list).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrainCase {
    pub name: String,
    pub d: Vec<f64>,
    #[serde(rename = "P")]
    pub p: Vec<f64>,
    #[serde(rename = "D")]
    pub coach_length: Option<f64>,
}

impl TrainCase {
    pub fn from_train(t: &Train) -> Self {
        TrainCase {
            name: t.name.clone(),
            d: t.axles.iter().map(|a| a.d).collect(),
            p: t.axles.iter().map(|a| a.p).collect(),
            coach_length: t.coach_length,
        }
    }
    pub fn to_train(&self) -> Result<Train> {
        let mut t = Train::new(
            self.name.clone(),
            self.d
                .iter()
                .zip(&self.p)
                .map(|(&d, &p)| Axle { d, p })
                .collect(),
        )?;
        t.coach_length = self.coach_length;
        t.validate()?;
        Ok(t)
    }
}

/// Everything a sweep computes, serialisable (it heads every shard, so a merge can check that
/// the shards belong together and rebuild the summary and plot).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SweepPlan {
    pub bridges: Vec<BridgeCase>,
    pub trains: Vec<TrainCase>,
    pub speeds_kmh: Vec<f64>,
    pub model: Model,
    pub method: Method,
    /// Peak deck acceleration limit (m/s²) and where it comes from.
    pub a_limit: f64,
    pub limit_from: String,
    /// Free vibration after the last axle leaves (s).
    pub free_vibration: f64,
    /// The template of every axle of the sprung-axle model (oscillator when absent).
    #[serde(default)]
    pub axle_vehicle: sprung::AxleVehicle,
    /// The cars of the railcar model's trains (absent for the other models).
    #[serde(default)]
    pub railcar: Option<railcar::RailCarTrain>,
}

/// Largest number of passages of one sweep.
pub const MAX_JOBS: usize = 50_000_000;

impl SweepPlan {
    /// The model's name, with the axle template for sprung axles (`sprung-axle (wheel)`).
    pub fn model_name(&self) -> String {
        match self.model {
            Model::SprungAxle => format!("sprung-axle ({})", self.axle_vehicle.name()),
            m => m.name().into(),
        }
    }

    /// Number of jobs (passages).
    pub fn jobs(&self) -> usize {
        self.bridges.len() * self.trains.len() * self.speeds_kmh.len()
    }

    /// (bridge, train, speed) indices of job `j`.
    pub fn job(&self, j: usize) -> (usize, usize, usize) {
        let s = self.speeds_kmh.len();
        let t = self.trains.len();
        (j / (s * t), (j / s) % t, j % s)
    }

    /// Checks sizes and names (unique bridge and train names: they key the CSV rows).
    pub fn validate(&self) -> Result<()> {
        if self.bridges.is_empty() {
            return Err(Error::param("--bridges", "no bridge to sweep"));
        }
        if self.trains.is_empty() {
            return Err(Error::param("--train", "no train to sweep"));
        }
        if self.speeds_kmh.is_empty() {
            return Err(Error::param("--speeds", "no speed to sweep"));
        }
        let jobs =
            self.bridges.len() as u128 * self.trains.len() as u128 * self.speeds_kmh.len() as u128;
        if jobs > MAX_JOBS as u128 {
            return Err(Error::param(
                "--speeds",
                format!("the sweep has {jobs} passages, at most {MAX_JOBS}; split it"),
            ));
        }
        unique(self.bridges.iter().map(|b| b.name.as_str()), "bridge")?;
        unique(self.trains.iter().map(|t| t.name.as_str()), "--train")?;
        if !(self.a_limit.is_finite() && self.a_limit > 0.0) {
            return Err(Error::param(
                "--a-limit",
                format!("must be > 0 m/s², got {}", self.a_limit),
            ));
        }
        Ok(())
    }
}

fn unique<'a>(names: impl Iterator<Item = &'a str>, field: &str) -> Result<()> {
    let mut seen = std::collections::BTreeSet::new();
    for n in names {
        if !seen.insert(n) {
            return Err(Error::param(
                field,
                format!("the name `{n}` appears twice (names must be unique)"),
            ));
        }
    }
    Ok(())
}

/// The figures of merit of one passage.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SweepRecord {
    pub job: usize,
    pub v_kmh: f64,
    /// max |w| (m), max |a| (m/s²), DAF = w_max / w_static, the static max (m).
    pub w_max: f64,
    pub a_max: f64,
    pub daf: f64,
    pub w_static: f64,
    /// Times of the peaks after the first axle enters (s).
    pub t_w_max: f64,
    pub t_a_max: f64,
}

/// A computed sweep (or the merge of its shards): the plan and its records in job order.
#[derive(Clone, Debug, PartialEq)]
pub struct SweepOutcome {
    pub plan: SweepPlan,
    pub records: Vec<SweepRecord>,
}

/// A shard `index` (1-based) of `count`: the jobs j with j mod count = index − 1.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl Shard {
    /// Parses `I/N` (1 ≤ I ≤ N ≤ 100 000).
    pub fn parse(s: &str) -> Result<Shard> {
        let bad = || {
            Error::param(
                "--shard",
                format!("expected I/N with 1 <= I <= N, got `{s}`"),
            )
        };
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let index: usize = i.trim().parse().map_err(|_| bad())?;
        let count: usize = n.trim().parse().map_err(|_| bad())?;
        if index < 1 || index > count || count > 100_000 {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
    pub fn all() -> Shard {
        Shard { index: 1, count: 1 }
    }
    pub fn contains(&self, job: usize) -> bool {
        job % self.count == self.index - 1
    }
}

/// The passage solver of a model: peaks of one passage and the static maximum of a train.
pub trait PassageSolver: Sync {
    fn peaks(
        &self,
        bridge: usize,
        train: usize,
        v: f64,
        work: &mut PassageWork,
    ) -> Result<PassagePeaks>;
    fn static_max(&self, bridge: usize, train: usize, work: &mut PassageWork) -> Result<f64>;
}

/// Moving forces on the modal bridges of the plan.
pub struct MovingForceSolver {
    bridges: Vec<ModalBridge>,
    exact: Vec<ExactPassage>,
    options: Vec<PassageOptions>,
    trains: Vec<Train>,
    method: Method,
}

impl MovingForceSolver {
    pub fn new(plan: &SweepPlan) -> Result<Self> {
        let mut bridges = Vec::new();
        let mut exact = Vec::new();
        let mut options = Vec::new();
        let spp = match plan.method {
            Method::Exact { samples_per_period } => samples_per_period,
            _ => PassageOptions::midspan(1.0).samples_per_period,
        };
        for b in &plan.bridges {
            let mb = ModalBridge::new(b.params.clone()).map_err(|e| name_bridge(e, &b.name))?;
            let opts = PassageOptions {
                monitor: b.monitor,
                free_vibration: plan.free_vibration,
                samples_per_period: spp,
                ..PassageOptions::midspan(b.params.length)
            };
            let ex = ExactPassage::new(&mb, opts).map_err(|e| match e {
                Error::InvalidParameter { field, reason } if field == "monitor" => {
                    Error::param("--monitor", format!("bridge {}: {reason}", b.name))
                }
                other => name_bridge(other, &b.name),
            })?;
            bridges.push(mb);
            exact.push(ex);
            options.push(opts);
        }
        let trains = plan
            .trains
            .iter()
            .map(TrainCase::to_train)
            .collect::<Result<Vec<_>>>()?;
        Ok(MovingForceSolver {
            bridges,
            exact,
            options,
            trains,
            method: plan.method,
        })
    }
}

pub(crate) fn name_bridge(e: Error, name: &str) -> Error {
    match e {
        Error::InvalidParameter { field, reason } => {
            Error::param(field, format!("{reason} (bridge {name})"))
        }
        other => other,
    }
}

impl PassageSolver for MovingForceSolver {
    fn peaks(
        &self,
        bridge: usize,
        train: usize,
        v: f64,
        work: &mut PassageWork,
    ) -> Result<PassagePeaks> {
        let t = &self.trains[train];
        match self.method {
            Method::Exact { .. } => self.exact[bridge].run(t, v, work),
            Method::Rk45 { rtol } => integrated_peaks(
                &self.bridges[bridge],
                t,
                v,
                &self.options[bridge],
                IntegratedMethod::Rk45 {
                    rtol,
                    samples: 64.0,
                },
            ),
            Method::Newmark { dt } => integrated_peaks(
                &self.bridges[bridge],
                t,
                v,
                &self.options[bridge],
                IntegratedMethod::Newmark { dt },
            ),
            Method::NewmarkPerMode { steps_per_period } => integrated_peaks(
                &self.bridges[bridge],
                t,
                v,
                &self.options[bridge],
                IntegratedMethod::Newmark {
                    dt: 2.0 * std::f64::consts::PI
                        / (self.exact[bridge].fastest(v) * steps_per_period),
                },
            ),
        }
    }

    fn static_max(&self, bridge: usize, train: usize, work: &mut PassageWork) -> Result<f64> {
        Ok(self.exact[bridge].static_peak(&self.trains[train], work)?.0)
    }
}

/// The solver of the plan's model.
pub fn solver(plan: &SweepPlan) -> Result<Box<dyn PassageSolver>> {
    match plan.model {
        Model::MovingForce => Ok(Box::new(MovingForceSolver::new(plan)?)),
        Model::SprungAxle => {
            let template = plan.axle_vehicle.params();
            Ok(Box::new(sprung::SprungAxleSolver::new(plan, &template)?))
        }
        Model::Railcar => Ok(Box::new(railcar::RailCarSolver::new(plan)?)),
    }
}

/// Computes the jobs of `shard`, calling `tick` after each passage; records in job order.
pub fn run(plan: &SweepPlan, shard: Shard, tick: &(dyn Fn() + Sync)) -> Result<Vec<SweepRecord>> {
    plan.validate()?;
    let solver = solver(plan)?;
    let nt = plan.trains.len();
    // The static maxima of the (bridge, train) pairs the shard needs.
    let pairs: Vec<usize> = (0..plan.bridges.len() * nt)
        .filter(|&p| {
            (0..plan.speeds_kmh.len()).any(|s| shard.contains(p * plan.speeds_kmh.len() + s))
        })
        .collect();
    let statics: Vec<(usize, f64)> = pairs
        .par_iter()
        .map_init(PassageWork::default, |w, &p| {
            solver.static_max(p / nt, p % nt, w).map(|s| (p, s))
        })
        .collect::<Result<Vec<_>>>()?;
    let static_of = |p: usize| statics[statics.partition_point(|x| x.0 < p)].1;
    let jobs: Vec<usize> = (0..plan.jobs()).filter(|&j| shard.contains(j)).collect();
    jobs.par_iter()
        .map_init(PassageWork::default, |w, &j| {
            let (b, t, s) = plan.job(j);
            let v_kmh = plan.speeds_kmh[s];
            let r = solver.peaks(b, t, v_kmh / 3.6, w);
            tick();
            let r = r.map_err(|e| {
                Error::Msg(format!(
                    "bridge {}, {} at {v_kmh} km/h: {e}",
                    plan.bridges[b].name, plan.trains[t].name
                ))
            })?;
            let w_static = static_of(b * nt + t);
            Ok(SweepRecord {
                job: j,
                v_kmh,
                w_max: r.w_max,
                a_max: r.a_max,
                daf: r.w_max / w_static,
                w_static,
                t_w_max: r.t_w,
                t_a_max: r.t_a,
            })
        })
        .collect()
}

/// Runs the whole plan on `threads` threads (0 = rayon's default) into an outcome.
pub fn run_all(plan: &SweepPlan, threads: usize, tick: &(dyn Fn() + Sync)) -> Result<SweepOutcome> {
    let records = with_threads(threads, || run(plan, Shard::all(), tick))?;
    Ok(SweepOutcome {
        plan: plan.clone(),
        records,
    })
}

/// Runs `f` in a rayon pool of `threads` threads (0 = the global pool).
pub fn with_threads<T: Send>(threads: usize, f: impl FnOnce() -> Result<T> + Send) -> Result<T> {
    if threads == 0 {
        return f();
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| Error::Msg(format!("cannot start {threads} threads: {e}")))?;
    pool.install(f)
}

/// Worst case of one (bridge, train): the largest a and w and their speeds, the largest DAF.
#[derive(Clone, Debug, PartialEq)]
pub struct Worst {
    pub bridge: usize,
    pub train: usize,
    pub a_max: f64,
    pub v_a: f64,
    pub w_max: f64,
    pub v_w: f64,
    pub daf: f64,
    pub v_daf: f64,
}

impl SweepOutcome {
    /// Worst cases per (bridge, train), bridge-major.
    pub fn worst(&self) -> Vec<Worst> {
        let nt = self.plan.trains.len();
        let mut out: Vec<Worst> = (0..self.plan.bridges.len() * nt)
            .map(|p| Worst {
                bridge: p / nt,
                train: p % nt,
                a_max: f64::NEG_INFINITY,
                v_a: 0.0,
                w_max: f64::NEG_INFINITY,
                v_w: 0.0,
                daf: f64::NEG_INFINITY,
                v_daf: 0.0,
            })
            .collect();
        for r in &self.records {
            let (b, t, _) = self.plan.job(r.job);
            let w = &mut out[b * nt + t];
            if r.a_max > w.a_max {
                (w.a_max, w.v_a) = (r.a_max, r.v_kmh);
            }
            if r.w_max > w.w_max {
                (w.w_max, w.v_w) = (r.w_max, r.v_kmh);
            }
            if r.daf > w.daf {
                (w.daf, w.v_daf) = (r.daf, r.v_kmh);
            }
        }
        out
    }
}
