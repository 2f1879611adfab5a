//! `vbi bench sweep`: the target sweep timed (best wall time of repeats), its ratio to 0.2 s, and its accuracy against a converged reference.
//!
//! The target: one bridge (L = 15 m, m = 20 000 kg/m, f1 = 6 Hz, ζ = 1.35 %, 3 modes, midspan)
//! × HSLM-A1..A10 × 140..420 km/h step 2.5 = 1130 passages, each to 1 s after the last axle
//! leaves. The reference is the same sweep sampled 8× finer (64 points per fastest period); the
//! study (`--study`) shows the peak error of plain sampling against the refined peaks.

use std::time::Instant;

use clap::Args;

use super::sprung::AxleVehicle;
use super::{run_all, BridgeCase, Method, Model, SweepOutcome, SweepPlan, TrainCase};
use crate::error::{Error, Result};
use crate::physics::{BridgeParams, ExactPassage, ModalBridge, PassageOptions, PassageWork, Train};

/// Flags of `vbi bench sweep`.
#[derive(Args, Debug, Clone)]
pub struct SweepBenchArgs {
    /// Timed repeats after one warm-up run (the minimum is reported).
    #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u32).range(1..=1000))]
    pub repeats: u32,
    /// Worker threads (0 = one per core).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Also print the peak-sampling study (samples per period 4..32 against 64).
    #[arg(long)]
    pub study: bool,
    /// The vehicle model: the moving-force target, or sprung axles (90 passages of it).
    #[arg(long, value_enum, default_value_t = BenchModel::MovingForce)]
    pub model: BenchModel,
    /// The axle template of --model sprung-axle (default oscillator).
    #[arg(long, value_enum)]
    pub vehicle: Option<AxleVehicle>,
}

/// The models `vbi bench sweep` times.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum BenchModel {
    /// The 1130 exact moving-force passages against 0.2 s.
    MovingForce,
    /// One sprung mass per axle (the default Newmark against RK45), on a 90-passage subset.
    SprungAxle,
    /// A train of 8 RailCars, 113 passages, against 1 ms per passage and car.
    Railcar,
}

/// The target wall time (s).
pub const TARGET_SECONDS: f64 = 0.2;

/// The plan of the target sweep at `samples_per_period`.
pub fn target_plan(samples_per_period: f64) -> Result<SweepPlan> {
    let params = BridgeParams {
        length: 15.0,
        mass_per_length: 20_000.0,
        f1: Some(6.0),
        zeta: Some(0.0135),
        n_modes: 3,
        ..Default::default()
    };
    let trains = (1..=10)
        .map(|i| Train::hslm_a(i).map(|t| TrainCase::from_train(&t)))
        .collect::<Result<Vec<_>>>()?;
    Ok(SweepPlan {
        bridges: vec![BridgeCase {
            name: "L15".into(),
            params,
            monitor: 7.5,
            modes_from: "3 modes (the issue's target)".into(),
        }],
        trains,
        speeds_kmh: super::input::parse_speeds("140:420:2.5")?,
        model: Model::MovingForce,
        method: Method::Exact { samples_per_period },
        a_limit: 3.5,
        limit_from: "ballasted".into(),
        free_vibration: 1.0,
        axle_vehicle: Default::default(),
        railcar: None,
    })
}

/// Largest relative differences (w_max, a_max) between two outcomes of the same plan shape.
pub fn max_rel_diff(a: &SweepOutcome, b: &SweepOutcome) -> (f64, f64) {
    a.records
        .iter()
        .zip(&b.records)
        .fold((0.0_f64, 0.0_f64), |(w, x), (r, s)| {
            (
                w.max((r.w_max / s.w_max - 1.0).abs()),
                x.max((r.a_max / s.a_max - 1.0).abs()),
            )
        })
}

pub fn run(a: &SweepBenchArgs) -> Result<()> {
    let vehicle = match (a.model, a.vehicle) {
        (BenchModel::SprungAxle, v) => v.unwrap_or_default(),
        (_, Some(_)) => return Err(Error::param("--vehicle", "is for --model sprung-axle")),
        (BenchModel::Railcar, None) if a.study => {
            return Err(Error::param("--study", "is for --model moving-force"))
        }
        (BenchModel::Railcar, None) => return super::railcar::bench(a.repeats, a.threads),
        (BenchModel::MovingForce, None) => return run_moving_force(a),
    };
    if a.study {
        return Err(Error::param("--study", "is for --model moving-force"));
    }
    run_sprung(a, vehicle)
}

/// The sprung-axle bench: the target's bridge and trains at 140..420 km/h step 35 (90 passages),
/// the default (Newmark, Fox–Goodwin at 48 steps per fastest period) against the converged
/// reference (RK45 at rtol 1e-10, refined peaks), timed with RK45 at rtol 1e-8 and the exact
/// moving force; the cost per passage and axle against the 1 ms target.
fn run_sprung(a: &SweepBenchArgs, vehicle: AxleVehicle) -> Result<()> {
    let sprung = |method: Method| -> Result<SweepPlan> {
        let mut p = target_plan(PassageOptions::midspan(15.0).samples_per_period)?;
        p.speeds_kmh = super::input::parse_speeds("140:420:35")?;
        p.model = Model::SprungAxle;
        p.method = method;
        p.axle_vehicle = vehicle;
        Ok(p)
    };
    let plan = sprung(Method::NewmarkPerMode {
        steps_per_period: super::sprung::STEPS_PER_PERIOD,
    })?;
    let nop = || {};
    let timed = |plan: &SweepPlan, repeats: u32| -> Result<(f64, SweepOutcome)> {
        let mut best = f64::INFINITY;
        let mut out = None;
        for _ in 0..repeats {
            let t0 = Instant::now();
            out = Some(run_all(plan, a.threads, &nop)?);
            best = best.min(t0.elapsed().as_secs_f64());
        }
        Ok((best, out.expect("at least one repeat")))
    };
    let (best, out) = timed(&plan, a.repeats)?;
    let (t_rk, rk) = timed(&sprung(Method::Rk45 { rtol: 1e-8 })?, 1)?;
    let mut mf = plan.clone();
    (mf.model, mf.method) = (
        Model::MovingForce,
        Method::Exact {
            samples_per_period: 6.0,
        },
    );
    let (t_mf, forces) = timed(&mf, 1)?;
    let reference = run_all(&sprung(Method::Rk45 { rtol: 1e-10 })?, a.threads, &nop)?;
    let (ew, ea) = max_rel_diff(&out, &reference);
    let (rw, ra) = max_rel_diff(&rk, &reference);
    let (dw, da) = max_rel_diff(&out, &forces);
    let n = plan.jobs() as f64;
    let axles: usize = plan
        .trains
        .iter()
        .map(|t| TrainCase::to_train(t).map(|t| t.axles.len()))
        .sum::<Result<usize>>()?;
    let per_axle = best * 1e3 / (n * axles as f64 / plan.trains.len() as f64);
    println!(
        "vbi bench sweep --model sprung-axle: L = 15 m, f1 = 6 Hz, 3 modes, midspan x HSLM-A1..A10 x 140..420 km/h step 35 = {} passages ({:.1} axles per train on average), {}, {}, best of {}",
        plan.jobs(),
        axles as f64 / plan.trains.len() as f64,
        plan.model_name(),
        plan.method.describe(),
        a.repeats
    );
    println!(
        "  wall time            : {best:>8.3} s   ({:.2} ms per passage, {per_axle:.3} ms per passage and axle: ratio to the 1 ms target {per_axle:.2})",
        best * 1e3 / n,
    );
    println!(
        "  rk45 rtol 1e-8       : {t_rk:>8.3} s   ({:.1} ms per passage, {:.1}x the default); exact moving force {:.2} ms per passage",
        t_rk * 1e3 / n,
        t_rk / best,
        t_mf * 1e3 / n
    );
    println!("  against rk45 rtol 1e-10: max |rel. diff| w_max {ew:.1e}, a_max {ea:.1e} (rk45 rtol 1e-8: {rw:.1e}, {ra:.1e})");
    println!("  against the moving force: max |rel. diff| w_max {dw:.2}, a_max {da:.2} (the interaction)");
    Ok(())
}

fn run_moving_force(a: &SweepBenchArgs) -> Result<()> {
    let plan = target_plan(PassageOptions::midspan(15.0).samples_per_period)?;
    let nop = || {};
    run_all(&plan, a.threads, &nop)?;
    let mut best = f64::INFINITY;
    let mut out = None;
    for _ in 0..a.repeats {
        let t0 = Instant::now();
        let o = run_all(&plan, a.threads, &nop)?;
        best = best.min(t0.elapsed().as_secs_f64());
        out = Some(o);
    }
    let out = out.expect("at least one repeat");
    let reference = run_all(&target_plan(64.0)?, a.threads, &nop)?;
    let (ew, ea) = max_rel_diff(&out, &reference);
    let threads = if a.threads == 0 {
        rayon::current_num_threads()
    } else {
        a.threads
    };
    let met = |ok: bool| if ok { "met" } else { "NOT met" };
    println!(
        "vbi bench sweep: L = 15 m, m = 20 t/m, f1 = 6 Hz, zeta = 1.35 %, 3 modes, midspan x HSLM-A1..A10 x 140..420 km/h step 2.5 = {} passages, {threads} thread(s), best of {} after a warm-up",
        plan.jobs(),
        a.repeats
    );
    println!(
        "  wall time            : {:>8.4} s   ({:.1} us per passage)",
        best,
        best * 1e6 / plan.jobs() as f64
    );
    println!(
        "  ratio to the 0.2 s target: {:>5.2}   (target <= 1: {})",
        best / TARGET_SECONDS,
        met(best <= TARGET_SECONDS)
    );
    println!(
        "  against the reference (64 samples per period): max |rel. diff| w_max {ew:.1e}, a_max {ea:.1e} (target <= 1e-3: {})",
        met(ew <= 1e-3 && ea <= 1e-3)
    );
    if a.study {
        study()?;
    }
    Ok(())
}

/// The peak-sampling study: refined and plain-sample maxima at 4..32 samples per period against
/// the refined maxima at 64, over the 1130 passages.
pub fn study() -> Result<()> {
    let plan = target_plan(64.0)?;
    let b = ModalBridge::new(plan.bridges[0].params.clone())?;
    let trains: Vec<Train> = plan
        .trains
        .iter()
        .map(TrainCase::to_train)
        .collect::<Result<_>>()?;
    let run = |spp: f64| -> Result<Vec<crate::physics::PassagePeaks>> {
        let ex = ExactPassage::new(
            &b,
            PassageOptions {
                samples_per_period: spp,
                ..PassageOptions::midspan(15.0)
            },
        )?;
        let mut w = PassageWork::default();
        let mut out = Vec::new();
        for t in &trains {
            for v in &plan.speeds_kmh {
                out.push(ex.run(t, v / 3.6, &mut w)?);
            }
        }
        Ok(out)
    };
    let reference = run(64.0)?;
    println!("  peak study: max |rel. error| against the refined peaks at 64 samples per period");
    println!("    samples/period   refined w_max   refined a_max   samples w_max   samples a_max");
    for spp in [4.0, 6.0, 8.0, 16.0, 32.0] {
        let r = run(spp)?;
        let e = |f: &dyn Fn(&crate::physics::PassagePeaks) -> f64,
                 g: &dyn Fn(&crate::physics::PassagePeaks) -> f64| {
            r.iter()
                .zip(&reference)
                .map(|(a, b)| (f(a) / g(b) - 1.0).abs())
                .fold(0.0, f64::max)
        };
        println!(
            "    {spp:>14}   {:>13.1e}   {:>13.1e}   {:>13.1e}   {:>13.1e}",
            e(&|p| p.w_max, &|p| p.w_max),
            e(&|p| p.a_max, &|p| p.a_max),
            e(&|p| p.w_grid, &|p| p.w_max),
            e(&|p| p.a_grid, &|p| p.a_max)
        );
    }
    Ok(())
}
