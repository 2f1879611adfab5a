//! Dormand–Prince 5(4) alone, against exact solutions: the global error is proportional to the
//! tolerance, one step has local error orders 6 (the solution) and 5 (the dense output, a
//! continuous extension of order 4), fixed steps converge with order 5, a non-autonomous problem
//! is solved to the tolerance, breakpoints are landed on exactly, and the options are checked.

mod common;

use common::{order, ComplexDahlquist, CosGrowth, Dahlquist, Oscillator, Switch};
use vbi_solvers::{dopri5, Grid, OdeProblem};

/// Max error over `grid` against `exact`, and the work counters.
fn run<P: OdeProblem>(
    p: &P,
    y0: &[f64],
    grid: &Grid,
    opts: &dopri5::Options,
    exact: impl Fn(f64) -> Vec<f64>,
) -> (f64, dopri5::Stats) {
    let mut err = 0.0_f64;
    let (_, stats) = dopri5::integrate(p, y0, grid, opts, |t, y| {
        for (a, b) in y.iter().zip(exact(t)) {
            err = err.max((a - b).abs());
        }
    })
    .unwrap();
    (err, stats)
}

fn tol(t: f64) -> dopri5::Options {
    dopri5::Options {
        rtol: t,
        atol: t,
        ..Default::default()
    }
}

#[test]
fn the_global_error_is_proportional_to_the_tolerance() {
    // Measured: error ≈ 18 tol from 1e-4 to 1e-11, one decade of error per decade of tolerance.
    let p = Oscillator {
        omega: 2.0 * std::f64::consts::PI,
        zeta: 0.05,
    };
    let grid = Grid::new(0.0, 10.0, 0.01).unwrap();
    let errs: Vec<f64> = (4..=11)
        .map(|k| {
            let t = 10f64.powi(-k);
            let (e, _) = run(&p, &[1.0, 0.0], &grid, &tol(t), |t| p.exact(t).to_vec());
            assert!(e < 100.0 * t && e > 0.1 * t, "tol {t:e}: error {e:e}");
            e
        })
        .collect();
    for w in errs.windows(2) {
        let decades = (w[0] / w[1]).log10();
        assert!((decades - 1.0).abs() < 0.15, "{errs:?}");
    }
}

#[test]
fn one_step_has_local_orders_six_and_five_for_its_dense_output() {
    // y' = −y from 1, a single accepted step of h (the tolerance is loose, h_max = h); outputs at
    // h/2 (dense output) and h (the step's end).
    let mut mid = Vec::new();
    let mut end = Vec::new();
    for h in [0.4, 0.2, 0.1, 0.05] {
        let grid = Grid::new(0.0, h, h / 4.0).unwrap();
        let opts = dopri5::Options {
            rtol: 1.0,
            atol: 1.0,
            h_max: h,
            ..Default::default()
        };
        let mut errs = Vec::new();
        let (_, s) =
            dopri5::integrate(&Dahlquist { lambda: -1.0 }, &[1.0], &grid, &opts, |t, y| {
                errs.push((y[0] - (-t).exp()).abs())
            })
            .unwrap();
        assert_eq!((s.accepted, s.rejected), (1, 0), "h = {h}");
        mid.push(errs[2]);
        end.push(errs[4]);
    }
    for k in 0..3 {
        let (qm, qe) = (order(mid[k], mid[k + 1]), order(end[k], end[k + 1]));
        assert!((qe - 6.0).abs() < 0.3, "step end: {end:?}");
        assert!((qm - 5.0).abs() < 0.4, "dense output: {mid:?}");
    }
}

#[test]
fn fixed_steps_converge_with_order_five() {
    // Loose tolerances accept every step; h_max fixes the step after the start-up ramp. The
    // output grid (97 intervals) falls mostly between steps, so this is the dense output too.
    let p = ComplexDahlquist { a: -0.3, b: 6.0 };
    let grid = Grid::new(0.0, 1.5, 1.5 / 97.0).unwrap();
    let e: Vec<f64> = [0.1, 0.05, 0.025, 0.0125]
        .iter()
        .map(|&h| {
            let opts = dopri5::Options {
                rtol: 1e6,
                atol: 1e6,
                h_max: h,
                ..Default::default()
            };
            let (e, s) = run(&p, &[1.0, 0.0], &grid, &opts, |t| p.exact(t).to_vec());
            assert_eq!(s.rejected, 0);
            e
        })
        .collect();
    for w in e.windows(2) {
        let q = order(w[0], w[1]);
        assert!((q - 5.0).abs() < 0.25, "order {q} from {e:?}");
    }
}

#[test]
fn a_non_autonomous_problem_to_the_tolerance() {
    let grid = Grid::new(0.0, 10.0, 0.05).unwrap();
    for t in [1e-6, 1e-10] {
        let (e, _) = run(&CosGrowth, &[1.0], &grid, &tol(t), |t| vec![t.sin().exp()]);
        assert!(e < 100.0 * t, "tol {t:e}: error {e:e}");
    }
}

#[test]
fn a_declared_breakpoint_is_landed_on_exactly() {
    // A jump of the rate at tb: with tb declared every step sees one constant rate (exact);
    // the default tolerances of ode45 would otherwise leave an error of their size.
    let tb = 0.314_159;
    let grid = Grid::new(0.0, 1.0, 0.1).unwrap();
    let (e, s) = run(
        &Switch { tb, declared: true },
        &[0.0],
        &grid,
        &dopri5::Options::default(),
        |t| vec![(t - tb).max(0.0)],
    );
    assert!(e < 1e-14, "error {e:e}");
    assert_eq!(s.rejected, 0);
}

#[test]
fn bad_options_and_an_exhausted_budget_are_errors() {
    let grid = Grid::new(0.0, 1.0, 0.1).unwrap();
    let p = Dahlquist { lambda: -1.0 };
    for (rtol, atol, field) in [
        (0.0, 1e-6, "rtol"),
        (1e-6, f64::NAN, "atol"),
        (-1.0, 1e-6, "rtol"),
    ] {
        let opts = dopri5::Options {
            rtol,
            atol,
            ..Default::default()
        };
        let e = dopri5::integrate(&p, &[1.0], &grid, &opts, |_, _| {}).unwrap_err();
        assert!(e.to_string().contains(field), "{e}");
    }
    assert!(dopri5::integrate(&p, &[1.0, 0.0], &grid, &tol(1e-6), |_, _| {}).is_err());
    let long = Grid::new(0.0, 100.0, 1.0).unwrap();
    let osc = Oscillator {
        omega: 10.0,
        zeta: 0.0,
    };
    let opts = dopri5::Options {
        max_steps: 10,
        ..tol(1e-8)
    };
    let e = dopri5::integrate(&osc, &[1.0, 0.0], &long, &opts, |_, _| {}).unwrap_err();
    assert!(e.to_string().contains("budget"), "{e}");
}
