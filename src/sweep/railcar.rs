//! The sweep's `railcar` model: trains of N RailCars on the modal bridges, each passage by the condensed fixed-step Newmark of [`RailCarPassage`].
//!
//! A RailCar train is defined by its cars, not by an axle list: [`RailCarTrain`] (the car, the
//! distance between the front wheelsets of consecutive cars, g) and a car count N make the train
//! `railcar-xN`, whose [`TrainCase`] is its wheelset list (4 N axles of the static wheel load
//! P_k = g (M_c/4 + M_b/2 + M_w), coach length = the car length). That list gives the static
//! maximum for the DAF (the same modal influence line as the moving force) and the resonance
//! marks of the plot; the passage itself is the 10-DOF cars on their unilateral contacts
//! ([`RailCarSolver`]). The step is `--dt`, or [`RailCarPassage::auto_step`] of the stiffest
//! bridge of the plan (96 steps per period of the fastest of its top mode and the wheelsets'
//! contact mode), one step for the whole plan.

use serde::{Deserialize, Serialize};

use super::{name_bridge, BridgeCase, Method, SweepPlan, TrainCase};
use crate::error::{Error, Result};
use crate::physics::railcar_coupled::{check_train, MAX_CARS};
use crate::physics::{
    ExactPassage, ModalBridge, PassageOptions, PassagePeaks, PassageWork, RailCarParams,
    RailCarPassage, RailCarPassageOptions, RailCarWork, Train,
};

/// The cars of the plan's RailCar trains.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RailCarTrain {
    pub car: RailCarParams,
    /// Distance between the front wheelsets of consecutive cars (m).
    pub car_length: f64,
    /// Gravity (m/s²).
    pub g: f64,
}

impl RailCarTrain {
    /// The train of `cars` cars as the sweep's axle list (`railcar-xN`); errors name the flag.
    pub fn train_case(&self, cars: usize) -> Result<TrainCase> {
        check_train(&self.car, cars, self.car_length).map_err(|e| match e {
            Error::InvalidParameter { field, reason } if field == "cars" => {
                Error::param("--cars", reason)
            }
            Error::InvalidParameter { field, reason } if field == "car_length" => {
                Error::param("--car-length", reason)
            }
            other => other,
        })?;
        let p = self.car.static_load(self.g);
        let d: Vec<f64> = (0..cars)
            .flat_map(|c| {
                self.car
                    .wheel_offsets()
                    .map(|e| e + c as f64 * self.car_length)
            })
            .collect();
        Ok(TrainCase {
            name: format!("railcar-x{cars}"),
            p: vec![p; d.len()],
            d,
            coach_length: Some(self.car_length),
        })
    }

    /// The number of cars of `t`, checked against the train these cars make.
    pub fn cars_of(&self, t: &TrainCase) -> Result<usize> {
        let cars = t.d.len() / 4;
        if cars == 0 || self.train_case(cars)? != *t {
            return Err(Error::param(
                "--train",
                format!(
                    "`{}` is not a train of these RailCars (--model railcar sweeps trains given by --cars)",
                    t.name
                ),
            ));
        }
        Ok(cars)
    }
}

/// Parses `--cars`: N or N1,N2,... (1..=64 each, no repeats).
pub fn parse_cars(spec: &str) -> Result<Vec<usize>> {
    let mut out = Vec::new();
    for part in spec.split(',') {
        let n: usize = part.trim().parse().map_err(|_| {
            Error::param(
                "--cars",
                format!("expected N or N1,N2,... (whole numbers of cars), got `{spec}`"),
            )
        })?;
        if !(1..=MAX_CARS).contains(&n) {
            return Err(Error::param(
                "--cars",
                format!("must be in 1..={MAX_CARS}, got {n}"),
            ));
        }
        if out.contains(&n) {
            return Err(Error::param("--cars", format!("{n} appears twice")));
        }
        out.push(n);
    }
    Ok(out)
}

/// The plan's step: `dt`, or the default step of the stiffest bridge.
pub fn step(dt: Option<f64>, bridges: &[BridgeCase], car: &RailCarParams) -> Result<f64> {
    if let Some(dt) = dt {
        if !(dt.is_finite() && dt > 0.0 && dt <= 0.01) {
            return Err(Error::param(
                "--dt",
                format!("must be in (0, 0.01] s, got {dt}"),
            ));
        }
        return Ok(dt);
    }
    let mut h = f64::INFINITY;
    for b in bridges {
        let mb = ModalBridge::new(b.params.clone()).map_err(|e| name_bridge(e, &b.name))?;
        h = h.min(RailCarPassage::auto_step(&mb, car));
    }
    Ok(h)
}

fn refused(method: &str) -> Error {
    Error::param(
        "--method",
        format!("{method} is not a RailCar method: --model railcar steps Newmark (average acceleration) at --dt or its default step"),
    )
}

/// Trains of RailCars on the modal bridges of the plan.
pub struct RailCarSolver {
    passages: Vec<RailCarPassage>,
    exact: Vec<ExactPassage>,
    trains: Vec<Train>,
    cars: Vec<usize>,
    car_length: f64,
}

impl RailCarSolver {
    pub fn new(plan: &SweepPlan) -> Result<Self> {
        let spec = plan.railcar.as_ref().ok_or_else(|| {
            Error::param(
                "--model",
                "railcar: the plan has no RailCar (its `railcar` block)",
            )
        })?;
        let dt = match plan.method {
            Method::Newmark { dt } => dt,
            Method::Exact { .. } => return Err(refused("exact")),
            Method::Rk45 { .. } => return Err(refused("rk45")),
            Method::NewmarkPerMode { .. } => return Err(refused("newmark per mode")),
        };
        let mut s = RailCarSolver {
            passages: Vec::new(),
            exact: Vec::new(),
            trains: Vec::new(),
            cars: Vec::new(),
            car_length: spec.car_length,
        };
        for b in &plan.bridges {
            let mb = ModalBridge::new(b.params.clone()).map_err(|e| name_bridge(e, &b.name))?;
            let opts = RailCarPassageOptions {
                monitor: b.monitor,
                free_vibration: plan.free_vibration,
                dt,
                contact_correction: true,
            };
            let p = RailCarPassage::new(&mb, spec.car.clone(), spec.g, opts)
                .map_err(|e| name_bridge(e, &b.name))?;
            let po = PassageOptions {
                monitor: b.monitor,
                ..PassageOptions::midspan(b.params.length)
            };
            s.exact
                .push(ExactPassage::new(&mb, po).map_err(|e| name_bridge(e, &b.name))?);
            s.passages.push(p);
        }
        for t in &plan.trains {
            s.cars.push(spec.cars_of(t)?);
            s.trains.push(t.to_train()?);
        }
        Ok(s)
    }

    /// The full record of one passage (peaks, lift-offs, steps).
    pub fn passage(
        &self,
        bridge: usize,
        train: usize,
        v: f64,
    ) -> Result<crate::physics::RailCarPeaks> {
        let mut work = RailCarWork::default();
        self.passages[bridge].run(self.cars[train], self.car_length, v, &mut work)
    }
}

impl super::PassageSolver for RailCarSolver {
    fn peaks(
        &self,
        bridge: usize,
        train: usize,
        v: f64,
        _work: &mut PassageWork,
    ) -> Result<PassagePeaks> {
        Ok(self.passage(bridge, train, v)?.peaks)
    }

    fn static_max(&self, bridge: usize, train: usize, work: &mut PassageWork) -> Result<f64> {
        Ok(self.exact[bridge].static_peak(&self.trains[train], work)?.0)
    }
}

/// Cars of the bench's train.
pub const BENCH_CARS: usize = 8;

/// The target, ms per passage and car.
pub const TARGET_MS: f64 = 1.0;

/// The bench plan: the target bridge (L = 15 m, f1 = 6 Hz, ζ = 1.35 %, 3 modes, midspan)
/// × `railcar-x8` (the default coach, 25 m apart) × 140..420 km/h step 2.5, at `steps_per_period`.
pub fn bench_plan(steps_per_period: f64) -> Result<SweepPlan> {
    let mut plan = super::bench::target_plan(6.0)?;
    let spec = RailCarTrain {
        car: RailCarParams::default(),
        car_length: crate::scenario::DEFAULT_CAR_LENGTH,
        g: crate::scenario::Scenario::default().g,
    };
    let mb = ModalBridge::new(plan.bridges[0].params.clone())?;
    plan.trains = vec![spec.train_case(BENCH_CARS)?];
    plan.model = super::Model::Railcar;
    plan.method = Method::Newmark {
        dt: RailCarPassage::step_for(&mb, &spec.car, steps_per_period),
    };
    plan.railcar = Some(spec);
    Ok(plan)
}

/// `vbi bench sweep --model railcar`: the best wall time of `repeats` runs of [`bench_plan`] at
/// the default step, its ratio to 1 ms per passage and car, and the peaks against the same sweep
/// at a quarter of the step (the a_max error is second order in the step).
pub fn bench(repeats: u32, threads: usize) -> Result<()> {
    let plan = bench_plan(crate::physics::railcar_passage::STEPS_PER_PERIOD)?;
    let nop = || {};
    super::run_all(&plan, threads, &nop)?;
    let mut best = f64::INFINITY;
    let mut out = None;
    for _ in 0..repeats {
        let t0 = std::time::Instant::now();
        out = Some(super::run_all(&plan, threads, &nop)?);
        best = best.min(t0.elapsed().as_secs_f64());
    }
    let out = out.expect("at least one repeat");
    let fine = bench_plan(4.0 * crate::physics::railcar_passage::STEPS_PER_PERIOD)?;
    let reference = super::run_all(&fine, threads, &nop)?;
    let (ew, ea) = super::bench::max_rel_diff(&out, &reference);
    let threads = if threads == 0 {
        rayon::current_num_threads()
    } else {
        threads
    };
    let per = best * 1e3 / (plan.jobs() * BENCH_CARS) as f64;
    let met = |ok: bool| if ok { "met" } else { "NOT met" };
    println!(
        "vbi bench sweep --model railcar: L = 15 m, f1 = 6 Hz, zeta = 1.35 %, 3 modes, midspan x railcar-x{BENCH_CARS} (25 m cars) x 140..420 km/h step 2.5 = {} passages, {}, {threads} thread(s), best of {repeats} after a warm-up",
        plan.jobs(),
        plan.method.describe()
    );
    println!("  wall time            : {best:>8.3} s   ({per:.3} ms per passage and car)");
    println!(
        "  ratio to 1 ms per passage and car: {:>5.2}   (target <= 1: {})",
        per / TARGET_MS,
        met(per <= TARGET_MS)
    );
    println!(
        "  against a quarter of the step: max |rel. diff| w_max {ew:.1e}, a_max {ea:.1e} (the monolithic checks: tests of railcar_passage)"
    );
    Ok(())
}
