//! The sweep's sprung-axle model against the moving force in its two limits: a very soft
//! suspension isolates the body (the bridge carries its weight P_j unchanged: the moving force at
//! any speed), a very stiff one makes each axle a moving mass, which is the moving force where
//! inertia does not count (a crawl); and the sweep through its public API with both templates.

use vbi_cosim::physics::{PassageWork, VehicleParams};
use vbi_cosim::sweep::bench::target_plan;
use vbi_cosim::sweep::sprung::{AxleVehicle, SprungAxleSolver};
use vbi_cosim::sweep::{run_all, Method, Model, MovingForceSolver, PassageSolver, SweepPlan};

/// The bench's bridge (L = 15 m, f1 = 6 Hz, 3 modes) with HSLM-A1 and A5, solved by RK45.
fn plan(speeds: &[f64]) -> SweepPlan {
    let mut p = target_plan(6.0).unwrap();
    p.trains = vec![p.trains[0].clone(), p.trains[4].clone()];
    p.speeds_kmh = speeds.to_vec();
    p.method = Method::Rk45 { rtol: 1e-9 };
    p
}

/// The seed's sprung mass with its suspension frequency scaled by `f` (damping ratio kept).
fn suspension(f: f64) -> VehicleParams {
    let v = VehicleParams::default();
    VehicleParams {
        stiffness: v.stiffness * f * f,
        damping: v.damping * f,
        ..v
    }
}

/// Largest relative differences (w_max, a_max) of the sprung axles of `template` from the
/// moving forces over the plan's trains and speeds (the same RK45 and peak grid).
fn differences(p: &SweepPlan, template: &VehicleParams) -> (f64, f64) {
    let forces = MovingForceSolver::new(p).unwrap();
    let axles = SprungAxleSolver::new(p, template).unwrap();
    let mut w = PassageWork::default();
    let (mut dw, mut da) = (0.0_f64, 0.0_f64);
    for t in 0..p.trains.len() {
        for &v in &p.speeds_kmh {
            let f = forces.peaks(0, t, v / 3.6, &mut w).unwrap();
            let s = axles.peaks(0, t, v / 3.6, &mut w).unwrap();
            dw = dw.max((s.w_max / f.w_max - 1.0).abs());
            da = da.max((s.a_max / f.a_max - 1.0).abs());
        }
    }
    (dw, da)
}

#[test]
fn a_very_soft_suspension_is_the_moving_force_at_any_speed() {
    // Suspension 2.03 Hz / 100 and / 1000 (damping ratio kept): the body's force on the bridge
    // departs from P_j by k (u - w) + c (u' - w'), O(f) through the damper c ∝ f. Measured
    // (HSLM-A1 and A5 at 200, 300, 400 km/h): w_max 4.9e-4 then 5.0e-5, a_max 4.9e-4 then 5.0e-5.
    let p = plan(&[200.0, 300.0, 400.0]);
    let (w2, a2) = differences(&p, &suspension(1e-2));
    let (w3, a3) = differences(&p, &suspension(1e-3));
    println!("soft: f/100 w {w2:.2e} a {a2:.2e}; f/1000 w {w3:.2e} a {a3:.2e}");
    assert!(w2 < 1e-3 && a2 < 1e-3, "{w2:e} {a2:e}");
    assert!(w3 < 1e-4 && a3 < 1e-4, "{w3:e} {a3:e}");
    assert!(
        w3 < w2 / 8.0 && a3 < a2 / 8.0,
        "O(f): {w2:e} -> {w3:e}, {a2:e} -> {a3:e}"
    );
}

#[test]
fn a_very_stiff_suspension_is_a_moving_mass_the_moving_force_at_a_crawl() {
    // Suspension 2.03 Hz x 50 (100 Hz, far above the bridge's 54 Hz third mode): each axle
    // rides the deck as a moving mass. At 5 km/h the inertia is negligible and the peaks are the
    // moving force's (the quasi-static influence line): measured w_max 2.9e-4. At 300 km/h the
    // 17-21 t per axle on a 300 t span change the peak by 16 % (measured 1.57e-1): the
    // interaction the moving force omits.
    let crawl = plan(&[5.0]);
    let (w, _) = differences(&crawl, &suspension(50.0));
    println!("stiff at 5 km/h: w {w:.2e}");
    assert!(w < 1e-3, "{w:e}");
    let fast = plan(&[300.0]);
    let (w, _) = differences(&fast, &suspension(50.0));
    println!("stiff at 300 km/h: w {w:.2e}");
    assert!(
        w > 1e-2,
        "the moving mass should differ from the moving force at speed: {w:e}"
    );
}

#[test]
fn the_sprung_axle_sweep_runs_with_both_templates() {
    // Through the sweep itself (records, DAF on the train's static maximum), oscillator and
    // wheel at 160 km/h over the 15 m span: within a few percent of the moving force there
    // (measured: HSLM-A1 3.030 and 3.008 mm vs 2.997 mm; A5 3.827 and 3.749 vs 3.894 mm), and
    // the model named in the summary.
    for vehicle in [AxleVehicle::Oscillator, AxleVehicle::Wheel] {
        let mut p = plan(&[160.0]);
        p.model = Model::SprungAxle;
        p.axle_vehicle = vehicle;
        p.method = Method::Rk45 { rtol: 1e-8 };
        let o = run_all(&p, 1, &|| {}).unwrap();
        let mut mf = plan(&[160.0]);
        mf.method = Method::Exact {
            samples_per_period: 6.0,
        };
        let f = run_all(&mf, 1, &|| {}).unwrap();
        for (r, s) in o.records.iter().zip(&f.records) {
            assert_eq!(r.w_static, s.w_static);
            assert!((r.daf - r.w_max / r.w_static).abs() < 1e-12);
            let d = (r.w_max / s.w_max - 1.0).abs();
            println!(
                "{}: w_max {:.4} mm vs {:.4} mm",
                vehicle.name(),
                r.w_max * 1e3,
                s.w_max * 1e3
            );
            assert!(d < 0.05, "{d:e}");
        }
        assert_eq!(p.model_name(), format!("sprung-axle ({})", vehicle.name()));
    }
}

#[test]
fn exact_is_refused_for_sprung_axles() {
    let mut p = plan(&[160.0]);
    p.model = Model::SprungAxle;
    p.method = Method::Exact {
        samples_per_period: 6.0,
    };
    let e = run_all(&p, 1, &|| {}).unwrap_err().to_string();
    assert!(e.contains("--method"), "{e}");
}

#[test]
fn newmark_and_rk45_agree_on_the_sprung_axles() {
    // HSLM-A5 at 300 km/h with wheels: Newmark-β at 0.1 ms (60 steps per period of the 162 Hz
    // contact mode) against RK45 at rtol 1e-9. Measured: w_max 3.6e-6, a_max 1.6e-3 (Newmark's
    // period error on the 54 Hz third mode, sampled at 0.1 ms instead of 0.29 ms).
    let mut p = plan(&[300.0]);
    p.trains = vec![p.trains[1].clone()];
    p.model = Model::SprungAxle;
    p.axle_vehicle = AxleVehicle::Wheel;
    let r = run_all(&p, 1, &|| {}).unwrap().records[0];
    p.method = Method::Newmark { dt: 1e-4 };
    let n = run_all(&p, 1, &|| {}).unwrap().records[0];
    let (dw, da) = (
        (n.w_max / r.w_max - 1.0).abs(),
        (n.a_max / r.a_max - 1.0).abs(),
    );
    println!("newmark vs rk45: w {dw:.1e}, a {da:.1e}");
    assert!(dw < 1e-3 && da < 5e-3, "{dw:e} {da:e}");
}
