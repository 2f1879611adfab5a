//! The sweep's RailCar model: a train of RailCars through the sweep (records, DAF), RK45 and the
//! Newmark default of the sprung axles agree, and a RailCar train is the moving force of its
//! wheelset loads where the cars' dynamics cannot matter (a crawl).

use vbi_cosim::sweep::bench::target_plan;
use vbi_cosim::sweep::railcar::railcar_train;
use vbi_cosim::sweep::sprung::STEPS_PER_PERIOD;
use vbi_cosim::sweep::{run_all, Method, Model, SweepOutcome, SweepPlan};

/// The bench's bridge (L = 15 m, f1 = 6 Hz, 3 modes) under 3 RailCars 25 m apart.
fn plan(speeds: &[f64], model: Model, method: Method) -> SweepPlan {
    let mut p = target_plan(6.0).unwrap();
    p.trains = vec![railcar_train(3, 25.0).unwrap()];
    p.speeds_kmh = speeds.to_vec();
    p.model = model;
    p.method = method;
    p
}

fn run(p: &SweepPlan) -> SweepOutcome {
    run_all(p, 1, &|| {}).unwrap()
}

fn diff(a: &SweepOutcome, b: &SweepOutcome) -> (f64, f64) {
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

#[test]
fn rk45_and_newmark_agree_on_a_railcar_train() {
    // 200 and 350 km/h, RK45 rtol 1e-9 against Fox-Goodwin at 48 steps per period of the
    // wheelsets' contact frequency. Measured: w_max 1.5e-6, a_max 2.2e-3 (8 cars at 245 and
    // 420 km/h: 1.4e-6, 3.4e-3).
    let speeds = [200.0, 350.0];
    let rk = run(&plan(&speeds, Model::Railcar, Method::Rk45 { rtol: 1e-9 }));
    let nm = run(&plan(
        &speeds,
        Model::Railcar,
        Method::NewmarkPerMode {
            steps_per_period: STEPS_PER_PERIOD,
        },
    ));
    let (dw, da) = diff(&nm, &rk);
    println!("newmark vs rk45: w {dw:.1e} a {da:.1e}");
    assert!(dw < 1e-3 && da < 1e-2, "{dw:e} {da:e}");
    for r in &rk.records {
        assert!(r.w_max > 0.0 && (r.daf - r.w_max / r.w_static).abs() < 1e-12);
    }
}

#[test]
fn a_railcar_train_at_a_crawl_is_the_moving_force_of_its_wheelsets() {
    // At 5 km/h the cars ride quasi-statically: the peaks of w are those of the wheelset loads
    // moving over the span (the same TrainCase as moving forces). Measured: 8.1e-4.
    let rk = run(&plan(&[5.0], Model::Railcar, Method::Rk45 { rtol: 1e-8 }));
    let mf = run(&plan(
        &[5.0],
        Model::MovingForce,
        Method::Exact {
            samples_per_period: 6.0,
        },
    ));
    let (dw, _) = diff(&rk, &mf);
    println!("railcar vs moving force at 5 km/h: w {dw:.1e}");
    assert!(dw < 2e-3, "{dw:e}");
}
