//! The FE bridge against the modal bridge and closed forms: moving force at 5 km/h, 160 km/h
//! agreement, Newmark's observed order, and element refinement.

use vbi_cosim::physics::closed_form::fryba_deflection;
use vbi_cosim::physics::{BridgeParams, FeDamping, FeModalStepper, FeModes, FeOptions, PointLoad};
use vbi_cosim::scenario::Scenario;
use vbi_cosim::simulate::{simulate, BridgeKind, Method, SimOptions, TimeSeries, VehicleKind};

fn fe(elements: usize) -> BridgeKind {
    BridgeKind::Fe(FeOptions {
        elements,
        ..Default::default()
    })
}

fn newmark(bridge: BridgeKind, dt: f64, substeps: usize, t_end: Option<f64>) -> SimOptions {
    SimOptions {
        method: Method::Newmark,
        bridge,
        dt,
        substeps,
        t_end,
        ..Default::default()
    }
}

fn modal_rk45(t_end: Option<f64>) -> SimOptions {
    SimOptions {
        method: Method::Rk45,
        rtol: 1e-10,
        atol: 1e-14,
        t_end,
        ..Default::default()
    }
}

fn seed(speed_kmh: f64, modes: usize) -> Scenario {
    let mut sc = Scenario {
        speed_kmh,
        ..Default::default()
    };
    sc.bridge.n_modes = modes;
    sc
}

fn sci(v: &[f64]) -> String {
    v.iter()
        .map(|x| format!("{x:.3e}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Largest |a − b| of w_mid over common rows (same grid).
fn max_diff(a: &TimeSeries, b: &TimeSeries) -> f64 {
    assert_eq!(a.rows.len(), b.rows.len());
    a.rows
        .iter()
        .zip(&b.rows)
        .map(|(x, y)| {
            assert!((x.t - y.t).abs() < 1e-12);
            (x.w_mid - y.w_mid).abs()
        })
        .fold(0.0, f64::max)
}

#[test]
fn moving_force_at_5_kmh_peaks_at_the_static_deflection() {
    let sc = seed(5.0, 1);
    let (_, s) = simulate(&sc, VehicleKind::Force, &newmark(fe(60), 0.002, 1, None)).unwrap();
    // docs/design.md §1: M g L³/(48 E I) = 5.62 mm (quasi-static crossing: α = 0.0056).
    assert!((s.static_deflection - 5.62e-3).abs() < 5e-6);
    let rel = (s.peak_w_mid - s.static_deflection).abs() / s.static_deflection;
    eprintln!(
        "5 km/h moving force, FE 60 el. Newmark dt 0.002: peak {:.4} mm, static {:.4} mm, rel {rel:.2e}",
        s.peak_w_mid * 1e3,
        s.static_deflection * 1e3
    );
    assert!(rel < 2e-3, "rel {rel}");
}

#[test]
fn fe_newmark_and_modal_rk45_agree_at_160_kmh() {
    for kind in [VehicleKind::Force, VehicleKind::Oscillator] {
        let (tf, sf) = simulate(&seed(160.0, 1), kind, &newmark(fe(60), 0.002, 1, None)).unwrap();
        for modes in [9, 15] {
            let (tm, sm) = simulate(&seed(160.0, modes), kind, &modal_rk45(None)).unwrap();
            let rel = (sf.peak_w_mid - sm.peak_w_mid).abs() / sm.peak_w_mid;
            let hist = max_diff(&tf, &tm) / sm.peak_w_mid;
            eprintln!(
                "160 km/h {}: FE {:.4} mm, modal({modes}) {:.4} mm, peak rel {rel:.2e}, history max rel {hist:.2e}",
                kind.name(),
                sf.peak_w_mid * 1e3,
                sm.peak_w_mid * 1e3
            );
            assert!(rel < 0.01, "{} peak rel {rel}", kind.name());
            assert!(hist < 0.01, "{} history rel {hist}", kind.name());
        }
    }
}

/// Observed orders log2(e_k / e_{k+1}) of successive differences e_k = max |y_{h_k} − y_{h_k/2}|
/// (a fine reference would sit on Newmark's round-off floor, which grows as 1/h²).
fn orders(runs: &[Vec<f64>]) -> (Vec<f64>, Vec<f64>) {
    let errs: Vec<f64> = runs
        .windows(2)
        .map(|w| {
            w[0].iter()
                .zip(&w[1])
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max)
        })
        .collect();
    let o = errs.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
    (errs, o)
}

#[test]
fn newmark_on_the_rayleigh_damped_fe_bridge_is_second_order() {
    // 20 elements, 160 km/h on the span (0.6 s), output grid 4 ms, Newmark sub-steps 2..128.
    // Rayleigh damping (1 % at 4 Hz, 5 % at 100 Hz) damps the stiff element modes, so every
    // excited mode is in Newmark's asymptotic range and w_mid itself shows order 2.
    let bridge = BridgeKind::Fe(FeOptions {
        elements: 20,
        damping: FeDamping::Rayleigh {
            zeta: [0.01, 0.05],
            freq_hz: [4.0, 100.0],
        },
    });
    for kind in [VehicleKind::Oscillator, VehicleKind::Force] {
        let sc = seed(160.0, 1);
        let runs: Vec<Vec<f64>> = [2, 4, 8, 16, 32, 64, 128]
            .iter()
            .map(|&sub| {
                let ts = simulate(&sc, kind, &newmark(bridge, 0.004, sub, Some(0.6)))
                    .unwrap()
                    .0;
                ts.rows.iter().map(|r| r.w_mid).collect()
            })
            .collect();
        let (errs, o) = orders(&runs);
        eprintln!(
            "Newmark, Rayleigh-damped FE ({}): differences {}, orders {o:.3?}",
            kind.name(),
            sci(&errs)
        );
        assert!(o.iter().all(|o| (1.9..2.1).contains(o)), "{o:?}");
    }
}

#[test]
fn newmark_on_the_seed_damped_fe_bridge_is_second_order_in_the_first_mode() {
    // With the seed's mass-proportional damping the element modes are almost undamped and, at
    // practical steps (ω_max h ≫ 1), outside Newmark's asymptotic range, so w_mid shows orders
    // between 1 and 2 (the modal bridge with 9 modes behaves alike). The first mode's coordinate
    // q_1 = φ_1ᵀ M w carries the response; it shows order 2.
    use vbi_cosim::solvers::{newmark as nm, Grid};
    let sc = seed(160.0, 1);
    let opts = FeOptions {
        elements: 20,
        ..Default::default()
    };
    for force in [false, true] {
        let sys = sc.fe_coupled_system(force, &opts).unwrap();
        let (_, phi) = sys.beam.eigen().unwrap();
        let nb = sys.beam.n_dof();
        let mut mphi1 = vec![0.0; nb];
        sys.beam.mass().mul(phi.column(0).as_slice(), &mut mphi1);
        let grid = Grid::new(0.0, 0.6, 0.004).unwrap();
        let nd = sys.n_dof();
        let runs: Vec<Vec<f64>> = [1, 2, 4, 8, 16, 32]
            .iter()
            .map(|&sub| {
                let mut q1 = Vec::new();
                let mut p = sys.clone();
                nm::integrate(
                    &mut p,
                    nm::Params::default(),
                    &vec![0.0; nd],
                    &vec![0.0; nd],
                    &grid,
                    sub,
                    |_, u, _, _| q1.push(mphi1.iter().zip(u).map(|(a, b)| a * b).sum()),
                )
                .unwrap();
                q1
            })
            .collect();
        let (errs, o) = orders(&runs);
        eprintln!(
            "Newmark, seed-damped FE, mode 1 (force = {force}): differences {}, orders {o:.3?}",
            sci(&errs)
        );
        assert!(o.iter().all(|o| (1.9..2.1).contains(o)), "{o:?}");
    }
}

#[test]
fn refining_elements_converges_to_the_modal_solution() {
    // Undamped moving force at 160 km/h on the span: Frýba's closed form with 400 modes is the
    // modal solution with negligible truncation; the FE runs use fine Newmark steps (0.125 ms)
    // so that time-discretisation error is below the element error being measured.
    let mut sc = seed(160.0, 1);
    sc.bridge.damping = 0.0;
    let p = sc.force_amplitude();
    let t_on = sc.bridge.length / sc.speed();
    let mut errs = Vec::new();
    for n in [2, 4, 8, 16] {
        let (ts, _) = simulate(
            &sc,
            VehicleKind::Force,
            &newmark(fe(n), 0.002, 16, Some(0.6)),
        )
        .unwrap();
        let e = ts
            .rows
            .iter()
            .filter(|r| r.t <= t_on)
            .map(|r| {
                let exact = fryba_deflection(&sc.bridge, p, sc.speed(), 400, r.t, 15.0);
                (r.w_mid - exact).abs()
            })
            .fold(0.0, f64::max);
        errs.push(e / 5.62e-3);
    }
    let orders: Vec<f64> = errs.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
    eprintln!(
        "element refinement 2,4,8,16: rel errors {}, orders {orders:.2?}",
        sci(&errs)
    );
    assert!(errs.windows(2).all(|w| w[1] < 0.5 * w[0]), "{errs:?}");
    assert!(errs[3] < 1e-3, "{errs:?}");
}

#[test]
fn oscillator_fe_converges_to_many_mode_modal_solution() {
    // The coupled oscillator: FE (Newmark, fine step) against the modal system with 30 modes (RK45,
    // tight tolerances), both on the same grid.
    let sc_fe = seed(160.0, 1);
    let (tm, _) = simulate(
        &seed(160.0, 30),
        VehicleKind::Oscillator,
        &modal_rk45(Some(0.6)),
    )
    .unwrap();
    let mut errs = Vec::new();
    for n in [2, 4, 8, 16] {
        let (tf, _) = simulate(
            &sc_fe,
            VehicleKind::Oscillator,
            &newmark(fe(n), 0.002, 16, Some(0.6)),
        )
        .unwrap();
        errs.push(max_diff(&tf, &tm) / 5.62e-3);
    }
    eprintln!(
        "oscillator, elements 2,4,8,16 vs modal(30): rel errors {}",
        sci(&errs)
    );
    assert!(errs[1] < errs[0] && errs[2] < errs[1], "{errs:?}");
    assert!(errs[3] < 1e-3, "{errs:?}");
}

/// The FE beam in all its eigenmodes (the Bridge FMU's `n_elements` backend).
fn modes(n: usize, damping: FeDamping) -> FeModes {
    FeModes::new(
        &BridgeParams::default(),
        &FeOptions {
            elements: n,
            damping,
        },
    )
    .unwrap()
}

/// Runs the moving force at 160 km/h over [0, t_end] in macro steps `h`; returns w_mid.
fn crossing(m: &FeModes, h: f64, steps: usize) -> Vec<f64> {
    let v = 160.0 / 3.6;
    let p = 17_000.0 * 9.81;
    let mut st = FeModalStepper::new(m);
    let (mut q, mut qd) = (vec![0.0; m.n_modes()], vec![0.0; m.n_modes()]);
    let mut out = vec![0.0];
    for i in 0..steps {
        let t = i as f64 * h;
        st.advance(m, &mut q, &mut qd, h, |s| PointLoad {
            x: v * (t + s),
            force: p,
        })
        .unwrap();
        out.push(m.deflection(&q, 15.0));
    }
    out
}

#[test]
fn exact_stepper_is_step_independent_and_matches_fe_newmark() {
    let m = modes(20, FeDamping::MassProportional);
    // Macro steps 10 ms and 1 ms land on the same times every 10 ms.
    let coarse = crossing(&m, 0.01, 60);
    let fine = crossing(&m, 0.001, 600);
    let peak = coarse.iter().fold(0.0_f64, |a, b| a.max(*b));
    let diff = coarse
        .iter()
        .enumerate()
        .map(|(i, w)| (w - fine[10 * i]).abs())
        .fold(0.0, f64::max);
    assert!(diff < 1e-9 * peak, "step dependence {diff:e} of {peak:e}");
    // The same FE model by Newmark (second order; Rayleigh damping keeps its stiff modes in
    // the asymptotic range): its error against the exact modal form falls 4× per halving.
    let ray = FeDamping::Rayleigh {
        zeta: [0.01, 0.05],
        freq_hz: [4.0, 100.0],
    };
    let exact = crossing(&modes(20, ray), 0.01, 60);
    let mut sc = Scenario::default();
    sc.bridge.n_modes = 1;
    let newmark_err = |substeps| {
        let opts = SimOptions {
            method: Method::Newmark,
            bridge: BridgeKind::Fe(FeOptions {
                elements: 20,
                damping: ray,
            }),
            dt: 0.01,
            substeps,
            t_end: Some(0.6),
            ..Default::default()
        };
        let (ts, _) = simulate(&sc, VehicleKind::Force, &opts).unwrap();
        ts.rows
            .iter()
            .zip(&exact)
            .map(|(r, w)| (r.w_mid - w).abs())
            .fold(0.0, f64::max)
    };
    let (e1, e2) = (newmark_err(20), newmark_err(40));
    let order = (e1 / e2).log2();
    assert!((1.9..2.1).contains(&order), "{e1:e} {e2:e}: order {order}");
    assert!(e2 < 1e-4 * peak, "{e2:e}");
}
