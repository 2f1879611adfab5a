//! The study of the sprung-axle sweep's default step: Newmark on the structured modal system at a
//! fixed number of steps per period of the bridge's fastest component, its peaks against a
//! converged RK45 reference (rtol 1e-10, refined peaks), for the two schemes (average
//! acceleration, Fox–Goodwin β = 1/12) and the step halved: the default meets 0.1 %.

use vbi_cosim::sweep::bench::{max_rel_diff as diff, target_plan};
use vbi_cosim::sweep::sprung::{AxleVehicle, STEPS_PER_PERIOD};
use vbi_cosim::sweep::{run_all, Method, Model, SweepOutcome, SweepPlan};

/// The bench's bridge (L = 15 m, f1 = 6 Hz, 3 modes: the fastest component is the 54 Hz third
/// mode) with HSLM-A1, A5 and A9, the sprung axles of `vehicle`.
fn plan(vehicle: AxleVehicle, speeds: &[f64], method: Method) -> SweepPlan {
    let mut p = target_plan(6.0).unwrap();
    p.trains = vec![
        p.trains[0].clone(),
        p.trains[4].clone(),
        p.trains[8].clone(),
    ];
    p.speeds_kmh = speeds.to_vec();
    p.model = Model::SprungAxle;
    p.axle_vehicle = vehicle;
    p.method = method;
    p
}

/// A Newmark run of the plan at `spp` steps per fastest period with average acceleration
/// (`fox_goodwin` false: the fixed step of `Method::Newmark`) or Fox–Goodwin (the default).
fn newmark(vehicle: AxleVehicle, speeds: &[f64], spp: f64, fox_goodwin: bool) -> SweepOutcome {
    let method = if fox_goodwin {
        Method::NewmarkPerMode {
            steps_per_period: spp,
        }
    } else {
        // The 54 Hz third mode is the fastest component at these speeds.
        Method::Newmark {
            dt: 1.0 / (54.0 * spp),
        }
    };
    run_all(&plan(vehicle, speeds, method), 1, &|| {}).unwrap()
}

#[test]
fn the_default_step_meets_a_tenth_of_a_percent_of_the_converged_peaks() {
    // HSLM-A1, A5, A9 at 140, 245, 315, 420 km/h (resonances of A9 at 315 and A5 near 245), the
    // seed's sprung mass per axle. Measured, max |rel. error| (w_max, a_max) against RK45 rtol
    // 1e-10 (refined peaks):
    //   average acceleration 64 steps/period: 8.3e-5, 3.4e-3
    //   Fox–Goodwin          24 steps/period: 5.6e-5, 1.6e-3
    //   Fox–Goodwin          48 steps/period: 1.4e-5, 4.1e-4 (the default)
    // Over the bench's 90 passages (`vbi bench sweep --model sprung-axle`): the default 2.1e-5,
    // 8.4e-4; average acceleration at 32 and 64 steps 7.9e-4, 2.9e-2 and 2.0e-4, 7.5e-3. The
    // order stays 2 (the damping and convective terms), Fox–Goodwin's constant is ~15x smaller.
    let speeds = [140.0, 245.0, 315.0, 420.0];
    let reference = run_all(
        &plan(
            AxleVehicle::Oscillator,
            &speeds,
            Method::Rk45 { rtol: 1e-10 },
        ),
        1,
        &|| {},
    )
    .unwrap();
    let aa = diff(
        &newmark(AxleVehicle::Oscillator, &speeds, 64.0, false),
        &reference,
    );
    let coarse = diff(
        &newmark(AxleVehicle::Oscillator, &speeds, 24.0, true),
        &reference,
    );
    let default = diff(
        &newmark(AxleVehicle::Oscillator, &speeds, STEPS_PER_PERIOD, true),
        &reference,
    );
    println!("average acceleration 64: w {:.1e} a {:.1e}", aa.0, aa.1);
    println!("Fox-Goodwin 24: w {:.1e} a {:.1e}", coarse.0, coarse.1);
    println!(
        "Fox-Goodwin {STEPS_PER_PERIOD}: w {:.1e} a {:.1e}",
        default.0, default.1
    );
    assert!(default.0 < 1e-3 && default.1 < 1e-3, "{default:?}");
    // Second order: halving the step (24 -> 48) divides the a_max error by about 4.
    assert!(coarse.1 > 2.5 * default.1, "{coarse:?} -> {default:?}");
    // Average acceleration at 64 steps is an order of magnitude further off in a_max.
    assert!(aa.1 > 3.0 * default.1, "{aa:?} vs {default:?}");
}

#[test]
fn the_default_step_meets_a_tenth_of_a_percent_with_wheels() {
    // The wheel template (contact mode 162 Hz: the step is 48 per its period, 0.13 ms) on
    // HSLM-A1, A5, A9 at 245 and 420 km/h against RK45 at rtol 1e-10 (sampled 64 per period of
    // the contact mode). Measured: w_max 2.4e-6, a_max 5.8e-4 (at 16 steps per contact period:
    // 4.9e-5, 4.9e-3).
    let speeds = [245.0, 420.0];
    let reference = run_all(
        &plan(AxleVehicle::Wheel, &speeds, Method::Rk45 { rtol: 1e-10 }),
        1,
        &|| {},
    )
    .unwrap();
    let default = diff(
        &newmark(AxleVehicle::Wheel, &speeds, STEPS_PER_PERIOD, true),
        &reference,
    );
    println!(
        "wheel, Fox-Goodwin {STEPS_PER_PERIOD}: w {:.1e} a {:.1e}",
        default.0, default.1
    );
    assert!(default.0 < 1e-3 && default.1 < 1e-3, "{default:?}");
}
