//! Monolithic solvers against closed forms, observed convergence orders, agreement between methods,
//! and the CLI's error handling (issue 2).

use std::f64::consts::PI;
use std::process::Command;

use vbi_cosim::physics::closed_form::{free_decay, fryba_deflection};
use vbi_cosim::physics::{
    BridgeParams, CoupledSystem, LoadModel, ModalBridge, Motion, VehicleParams,
};
use vbi_cosim::scenario::Scenario;
use vbi_cosim::simulate::{run, simulate, Method, SimOptions, Summary, TimeSeries, VehicleKind};
use vbi_cosim::solvers::{dopri5, newmark, rk4, Grid};

fn seed(speed_kmh: f64, modes: usize) -> Scenario {
    let mut sc = Scenario {
        speed_kmh,
        ..Default::default()
    };
    sc.bridge.n_modes = modes;
    sc
}

fn tight() -> SimOptions {
    SimOptions {
        rtol: 1e-12,
        atol: 1e-15,
        ..Default::default()
    }
}

#[test]
fn moving_force_matches_fryba_closed_form() {
    // docs/design.md §1: Frýba's undamped moving-force solution, valid while the force is on the span.
    for &modes in &[1usize, 5] {
        for &kmh in &[60.0, 160.0] {
            let mut sc = seed(kmh, modes);
            sc.bridge.damping = 0.0;
            let t_exit = sc.exit_time().unwrap();
            let opts = SimOptions {
                t_end: Some(t_exit),
                dt: 0.001,
                ..tight()
            };
            let (ts, s) = simulate(&sc, VehicleKind::Force, &opts).unwrap();
            let p = sc.force_amplitude();
            let mut worst: f64 = 0.0;
            for r in &ts.rows {
                let exact = fryba_deflection(
                    &sc.bridge,
                    p,
                    sc.speed(),
                    modes,
                    r.t,
                    sc.bridge.length / 2.0,
                );
                worst = worst.max((r.w_mid - exact).abs());
            }
            let rel = worst / s.peak_w_mid;
            assert!(
                rel <= 1e-8,
                "{modes} modes, {kmh} km/h: max error {rel:e} of the peak"
            );
        }
    }
}

#[test]
fn quasi_static_crossing_gives_static_deflection() {
    // 0.5 km/h: one Galerkin mode gives q = 2 P L³/(π⁴ E I) = (96/π⁴)·P L³/(48 E I) = 5.538 mm
    // (issue 2 wrote the factor as "48/π⁴" but gave this value, 5.538 mm: the value is right,
    // the factor is 96/π⁴, as docs/design.md §1 has it); 9 modes come within 0.1 % of the exact
    // static 5.62 mm (the series Σ 96/(π⁴ n⁴) over odd n converges to 1).
    let sc1 = seed(0.5, 1);
    let w_st = sc1.bridge.static_midspan(sc1.vehicle.mass * sc1.g);
    assert!((w_st - 5.62e-3).abs() < 5e-6);
    let opts = SimOptions {
        dt: 0.05,
        t_end: Some(sc1.exit_time().unwrap()),
        ..Default::default()
    };
    for kind in [VehicleKind::Force, VehicleKind::Oscillator] {
        let (_, s) = simulate(&sc1, kind, &opts).unwrap();
        let target = 96.0 / PI.powi(4) * w_st;
        assert!((target - 5.538e-3).abs() < 1e-6);
        assert!(
            (s.peak_w_mid / target - 1.0).abs() < 1e-3,
            "{kind:?}: {} vs {target}",
            s.peak_w_mid
        );
    }
    let (_, s9) = simulate(&seed(0.5, 9), VehicleKind::Force, &opts).unwrap();
    assert!(
        (s9.peak_w_mid / 5.62e-3 - 1.0).abs() < 1e-3,
        "9 modes: {}",
        s9.peak_w_mid
    );
}

/// The vehicle alone on rigid track (contact far off the span) from an initial offset.
fn off_span_system(vehicle: bool) -> CoupledSystem {
    let bridge = ModalBridge::new(BridgeParams::default()).unwrap();
    let load = if vehicle {
        LoadModel::Oscillator {
            vehicle: VehicleParams::default(),
            g: 9.81,
        }
    } else {
        LoadModel::Force { p: 0.0 }
    };
    CoupledSystem::new(
        bridge,
        load,
        Motion {
            speed: 0.0,
            x0: -100.0,
        },
    )
    .unwrap()
}

#[test]
fn free_damped_decay_matches_seed_eq_11() {
    // Seed eq. 11: both the vehicle body (η/M, k/M) and the beam's mode (c/m, EIπ⁴/(mL⁴)) decay as
    // damped SDOF systems once the vehicle has left.
    let vp = VehicleParams::default();
    let bp = BridgeParams::default();
    let grid = Grid::new(0.0, 3.0, 0.001).unwrap();
    let sys = off_span_system(true);
    // y = [q, u, q̇, u̇]
    let y0 = [4e-3, 0.01, 0.02, -0.05];
    let check = |t: f64, y: &[f64], tol: f64, what: &str| {
        let u = free_decay(
            vp.stiffness / vp.mass,
            vp.damping / (2.0 * vp.mass),
            0.01,
            -0.05,
            t,
        );
        let q = free_decay(
            bp.omega(1).powi(2),
            bp.damping / (2.0 * bp.mass_per_length),
            4e-3,
            0.02,
            t,
        );
        assert!(
            (y[1] - u).abs() < tol * 0.01,
            "{what} u at {t}: {} vs {u}",
            y[1]
        );
        assert!(
            (y[0] - q).abs() < tol * 4e-3,
            "{what} q at {t}: {} vs {q}",
            y[0]
        );
    };
    let o = dopri5::Options {
        rtol: 1e-11,
        atol: 1e-14,
        ..Default::default()
    };
    dopri5::integrate(&sys, &y0, &grid, &o, |t, y| check(t, y, 1e-8, "rk45")).unwrap();
    // RK4 phase error (ωh)⁵/120 per step: ~3e-7 rad over 3 s at h = 1 ms.
    rk4::integrate(&sys, &y0, &grid, 1, |t, y| check(t, y, 1e-6, "rk4")).unwrap();
    let mut structured = sys.clone();
    // Newmark's period error is (ωh)²/12 per radian: 2e-3 relative over 3 s at h = 0.1 ms.
    let fine = Grid::new(0.0, 3.0, 1e-4).unwrap();
    newmark::integrate(
        &mut structured,
        Default::default(),
        &y0[..2],
        &y0[2..],
        &fine,
        1,
        |t, u, _, _| check(t, u, 2e-3, "newmark"),
    )
    .unwrap();
}

fn oscillator_run(method: Method, dt: f64) -> TimeSeries {
    let sc = seed(160.0, 1);
    let sys = sc.coupled_system(false).unwrap();
    let grid = Grid::new(0.0, 1.2, dt).unwrap();
    run(
        sys,
        &grid,
        &SimOptions {
            method,
            dt,
            ..tight()
        },
    )
    .unwrap()
}

/// Max error in w_mid and u on the coarsest grid (every `stride`-th row).
fn error_vs(reference: &TimeSeries, ts: &TimeSeries, stride_ref: usize, stride: usize) -> f64 {
    let mut e: f64 = 0.0;
    let n = (ts.rows.len() - 1) / stride;
    for i in 0..=n {
        let a = &ts.rows[i * stride];
        let b = &reference.rows[i * stride_ref];
        assert!((a.t - b.t).abs() < 1e-12);
        e = e
            .max((a.w_mid - b.w_mid).abs() / 6.6e-3)
            .max((a.u - b.u).abs() / 8.6e-3);
    }
    e
}

#[test]
fn observed_convergence_orders_rk4_4_newmark_2() {
    // Coupled oscillator, 160 km/h, over the crossing and 0.5 s of free vibration (the exit at
    // 0.675 s, a jump in the contact velocity, is a breakpoint the steppers land on).
    let reference = oscillator_run(Method::Rk45, 0.5e-3 / 8.0);
    for (method, expected) in [(Method::Rk4, 4.0), (Method::Newmark, 2.0)] {
        let dts = [4e-3, 2e-3, 1e-3, 0.5e-3];
        let errs: Vec<f64> = dts
            .iter()
            .enumerate()
            .map(|(k, &dt)| {
                let ts = oscillator_run(method, dt);
                error_vs(&reference, &ts, 64, 1 << k)
            })
            .collect();
        eprintln!("{method:?}: errors {errs:?}");
        for w in errs.windows(2) {
            let order = (w[0] / w[1]).log2();
            assert!(
                (order - expected).abs() < 0.15,
                "{method:?}: errors {errs:?}, order {order}"
            );
        }
    }
}

#[test]
fn methods_agree_on_the_seed_cases_within_half_a_percent() {
    // The seed reports its R-K and Newmark solutions as "similar"; at dt = 0.002 they agree on peaks.
    for &kmh in &[5.0, 60.0, 160.0] {
        for kind in [VehicleKind::Oscillator, VehicleKind::Force] {
            let sc = seed(kmh, 1);
            let peaks: Vec<Summary> = [Method::Rk45, Method::Rk4, Method::Newmark]
                .iter()
                .map(|&method| {
                    simulate(
                        &sc,
                        kind,
                        &SimOptions {
                            method,
                            ..Default::default()
                        },
                    )
                    .unwrap()
                    .1
                })
                .collect();
            for s in &peaks[1..] {
                let r = &peaks[0];
                assert!(
                    (s.peak_w_mid / r.peak_w_mid - 1.0).abs() < 5e-3,
                    "{kmh} {kind:?} w: {s:?} vs {r:?}"
                );
                if kind == VehicleKind::Oscillator {
                    assert!(
                        (s.peak_u / r.peak_u - 1.0).abs() < 5e-3,
                        "{kmh} u: {s:?} vs {r:?}"
                    );
                }
            }
        }
    }
}

#[test]
fn seed_figures_are_in_the_papers_range() {
    // Seed §4: at 5 km/h the maximum deflection of beam and body equals the static one (5.62 mm with
    // the exact beam, 5.54 mm with one Galerkin mode); at higher speed both grow (Figs. 7, 9).
    let opts = SimOptions::default();
    let s5 = simulate(&seed(5.0, 1), VehicleKind::Oscillator, &opts)
        .unwrap()
        .1;
    let s60 = simulate(&seed(60.0, 1), VehicleKind::Oscillator, &opts)
        .unwrap()
        .1;
    let s160 = simulate(&seed(160.0, 1), VehicleKind::Oscillator, &opts)
        .unwrap()
        .1;
    assert!((s5.peak_w_mid - 5.538e-3).abs() < 0.01e-3, "{s5:?}");
    assert!((s5.peak_u - s5.peak_w_mid).abs() < 0.02e-3, "{s5:?}");
    assert!(s160.peak_w_mid > s60.peak_w_mid && s60.peak_w_mid > s5.peak_w_mid);
    assert!(s160.free_amplitude > s60.free_amplitude && s60.free_amplitude > s5.free_amplitude);
    assert!(
        s160.peak_u > s160.peak_w_mid,
        "the body overshoots the beam at 160 km/h: {s160:?}"
    );
}

fn vbi(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_vbi"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn assert_one_line_error(args: &[&str], needle: &str) {
    let (code, _, err) = vbi(args);
    assert_ne!(code, 0, "{args:?} should fail");
    assert!(code != 101, "{args:?} panicked: {err}");
    assert_eq!(
        err.trim_end().lines().count(),
        1,
        "{args:?}: not one line: {err:?}"
    );
    assert!(err.contains(needle), "{args:?}: {err:?} lacks {needle:?}");
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn cli_rejects_bad_input_with_one_line() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.json");
    std::fs::write(&bad, "{\"bridge\": {\"L\": 30,").unwrap();
    assert_one_line_error(
        &["simulate", "--scenario", bad.to_str().unwrap()],
        "bad.json",
    );
    let typo = dir.path().join("typo.json");
    std::fs::write(&typo, "{\"bridge\": {\"EI\": 30}}").unwrap();
    assert_one_line_error(&["simulate", "--scenario", typo.to_str().unwrap()], "EI");
    let neg = dir.path().join("neg.json");
    std::fs::write(&neg, "{\"vehicle\": {\"k\": -1}}").unwrap();
    assert_one_line_error(
        &["simulate", "--scenario", neg.to_str().unwrap()],
        "vehicle.k",
    );
    assert_one_line_error(&["simulate", "--scenario", "/nonexistent/x.json"], "x.json");
    assert_one_line_error(&["simulate", "--method", "euler"], "--method");
    assert_one_line_error(&["simulate", "--speed-kmh", "-5"], "--speed-kmh");
    assert_one_line_error(&["simulate", "--speed-kmh", "nan"], "--speed-kmh");
    assert_one_line_error(&["simulate", "--modes", "0"], "--modes");
    assert_one_line_error(&["simulate", "--modes", "100000"], "--modes");
    assert_one_line_error(&["simulate", "--dt", "0"], "--dt");
    assert_one_line_error(&["simulate", "--t-end", "-1"], "--t-end");
}

#[test]
fn cli_simulate_writes_csv_and_summary() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("out.csv");
    let (code, out, err) = vbi(&[
        "simulate",
        "--speed-kmh",
        "160",
        "--modes",
        "3",
        "--out",
        csv.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("peak midspan deflection"), "{out}");
    assert!(out.contains("dynamic amplification"), "{out}");
    let text = std::fs::read_to_string(&csv).unwrap();
    let header = text.lines().next().unwrap();
    assert!(header.starts_with("t,w_mid,u,F"), "{header}");
    assert!(header.ends_with("q1,q2,q3"), "{header}");
    // 0 .. 0.675 + 2 s at 2 ms = 1339 rows + header.
    assert_eq!(text.lines().count(), 1 + 1339);
}

#[test]
fn newmark_linear_acceleration_and_rk45_tolerance_scaling() {
    // β = 1/6 (linear acceleration) is also second order; RK45's error follows its tolerance.
    let sc = seed(160.0, 1);
    let reference = oscillator_run(Method::Rk45, 0.5e-3 / 8.0);
    let lin = newmark::Params {
        beta: 1.0 / 6.0,
        gamma: 0.5,
    };
    let errs: Vec<f64> = [2e-3, 1e-3]
        .iter()
        .enumerate()
        .map(|(k, &dt)| {
            let sys = sc.coupled_system(false).unwrap();
            let grid = Grid::new(0.0, 1.2, dt).unwrap();
            let ts = run(
                sys,
                &grid,
                &SimOptions {
                    method: Method::Newmark,
                    dt,
                    newmark: lin,
                    ..tight()
                },
            )
            .unwrap();
            error_vs(&reference, &ts, 32, 1 << k)
        })
        .collect();
    let order = (errs[0] / errs[1]).log2();
    assert!((order - 2.0).abs() < 0.15, "linear acceleration: {errs:?}");
    let mut last = f64::INFINITY;
    for rtol in [1e-6, 1e-8, 1e-10] {
        let sys = sc.coupled_system(false).unwrap();
        let grid = Grid::new(0.0, 1.2, 4e-3).unwrap();
        let ts = run(
            sys,
            &grid,
            &SimOptions {
                method: Method::Rk45,
                dt: 4e-3,
                rtol,
                atol: rtol * 1e-4,
                ..tight()
            },
        )
        .unwrap();
        let e = error_vs(&reference, &ts, 64, 1);
        assert!(e < last / 10.0 && e < rtol * 1e3, "rtol {rtol}: error {e}");
        last = e;
    }
}
