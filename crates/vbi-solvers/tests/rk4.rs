//! Classic RK4 alone, against exact solutions: its stability polynomial on Dahlquist's equation,
//! observed order 4 (complex Dahlquist, the damped oscillator, a non-autonomous problem), exact
//! landing on breakpoints, the observer's grid, and its errors.

mod common;

use common::{order, ComplexDahlquist, CosGrowth, Dahlquist, Oscillator, Switch};
use vbi_solvers::{rk4, Grid, OdeProblem};

/// Max error over the grid of `p` integrated with `n` steps on [0, t_end] against `exact`.
fn max_error<P: OdeProblem>(
    p: &P,
    y0: &[f64],
    t_end: f64,
    n: usize,
    exact: impl Fn(f64) -> Vec<f64>,
) -> f64 {
    let grid = Grid::new(0.0, t_end, t_end / n as f64).unwrap();
    let mut err = 0.0_f64;
    rk4::integrate(p, y0, &grid, 1, |t, y| {
        for (a, b) in y.iter().zip(exact(t)) {
            err = err.max((a - b).abs());
        }
    })
    .unwrap();
    err
}

#[test]
fn one_step_is_the_stability_polynomial() {
    // Dahlquist: one RK4 step multiplies y by R(z) = 1 + z + z²/2 + z³/6 + z⁴/24, z = hλ.
    for z in [-2.4, -1.0, -0.1, 0.5] {
        let grid = Grid::new(0.0, 1.0, 1.0).unwrap();
        let y = rk4::integrate(&Dahlquist { lambda: z }, &[1.0], &grid, 1, |_, _| {}).unwrap();
        let r = 1.0 + z + z * z / 2.0 + z.powi(3) / 6.0 + z.powi(4) / 24.0;
        assert!(
            (y[0] - r).abs() <= 4.0 * f64::EPSILON * r.abs().max(1.0),
            "z = {z}: {} vs {r}",
            y[0]
        );
    }
    // Inside the real stability interval (it ends near z = −2.785) the solution decays; a step
    // beyond the checked limit (2.7 with a 10 % margin on the estimated |λ|) is refused.
    let grid = Grid::new(0.0, 200.0, 1.0).unwrap();
    let inside = rk4::integrate(&Dahlquist { lambda: -2.4 }, &[1.0], &grid, 1, |_, _| {}).unwrap();
    assert!(inside[0].abs() < 1e-3, "{inside:?}");
    let e = rk4::integrate(&Dahlquist { lambda: -2.9 }, &[1.0], &grid, 1, |_, _| {}).unwrap_err();
    assert!(e.to_string().contains("unstable"), "{e}");
}

#[test]
fn order_four_on_complex_dahlquist() {
    let p = ComplexDahlquist { a: -0.5, b: 8.0 };
    let e: Vec<f64> = [40, 80, 160]
        .iter()
        .map(|&n| max_error(&p, &[1.0, 0.0], 2.0, n, |t| p.exact(t).to_vec()))
        .collect();
    for w in e.windows(2) {
        let q = order(w[0], w[1]);
        assert!((q - 4.0).abs() < 0.1, "order {q} from {e:?}");
    }
}

#[test]
fn order_four_on_the_damped_oscillator() {
    for zeta in [0.0, 0.05, 0.5] {
        let p = Oscillator {
            omega: 2.0 * std::f64::consts::PI,
            zeta,
        };
        let e: Vec<f64> = [100, 200, 400]
            .iter()
            .map(|&n| max_error(&p, &[1.0, 0.0], 3.0, n, |t| p.exact(t).to_vec()))
            .collect();
        for w in e.windows(2) {
            let q = order(w[0], w[1]);
            assert!((q - 4.0).abs() < 0.1, "zeta {zeta}: order {q} from {e:?}");
        }
    }
}

#[test]
fn order_four_on_a_non_autonomous_problem() {
    // y' = y cos t has y = e^{sin t}: the stage times must be right for order 4.
    let e: Vec<f64> = [20, 40, 80]
        .iter()
        .map(|&n| max_error(&CosGrowth, &[1.0], 6.0, n, |t| vec![t.sin().exp()]))
        .collect();
    for w in e.windows(2) {
        let q = order(w[0], w[1]);
        assert!((q - 4.0).abs() < 0.15, "order {q} from {e:?}");
    }
}

#[test]
fn substeps_are_steps_of_the_output_interval_divided() {
    let p = Oscillator {
        omega: 5.0,
        zeta: 0.1,
    };
    let coarse = Grid::new(0.0, 2.0, 0.1).unwrap();
    let fine = Grid::new(0.0, 2.0, 0.025).unwrap();
    let a = rk4::integrate(&p, &[1.0, 0.0], &coarse, 4, |_, _| {}).unwrap();
    let b = rk4::integrate(&p, &[1.0, 0.0], &fine, 1, |_, _| {}).unwrap();
    assert!(
        (a[0] - b[0]).abs() < 1e-13 && (a[1] - b[1]).abs() < 1e-13,
        "{a:?} {b:?}"
    );
}

#[test]
fn a_declared_breakpoint_is_landed_on_exactly() {
    // The right-hand side jumps at tb, inside an output interval: with the breakpoint declared,
    // RK4 integrates the piecewise constant rate exactly; without, it errs by O(h).
    let tb = 0.314_159;
    let exact = |t: f64| vec![(t - tb).max(0.0)];
    let with = max_error(&Switch { tb, declared: true }, &[0.0], 1.0, 10, exact);
    let without = max_error(
        &Switch {
            tb,
            declared: false,
        },
        &[0.0],
        1.0,
        10,
        exact,
    );
    assert!(with < 1e-14, "with the breakpoint: {with}");
    assert!(without > 1e-3, "without: {without}");
}

#[test]
fn the_observer_sees_every_grid_point_once() {
    let grid = Grid::new(0.0, 1.0, 0.3).unwrap();
    let mut ts = Vec::new();
    rk4::integrate(&Dahlquist { lambda: -1.0 }, &[1.0], &grid, 3, |t, _| {
        ts.push(t)
    })
    .unwrap();
    let expect: Vec<f64> = (0..=grid.n).map(|i| grid.t(i)).collect();
    assert_eq!(ts, expect);
    assert_eq!(ts.last().copied(), Some(1.0));
}

/// y' = y², y(0) = 1: y = 1/(1 − t) blows up at t = 1 (a stable step at the start).
struct Blowup;

impl OdeProblem for Blowup {
    fn dim(&self) -> usize {
        1
    }
    fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) {
        dy[0] = y[0] * y[0];
    }
}

#[test]
fn bad_input_and_blow_up_are_errors() {
    let grid = Grid::new(0.0, 2.0, 0.1).unwrap();
    let p = Dahlquist { lambda: -1.0 };
    assert!(rk4::integrate(&p, &[1.0, 2.0], &grid, 1, |_, _| {}).is_err());
    let e = rk4::integrate(&Blowup, &[1.0], &grid, 1, |_, _| {}).unwrap_err();
    assert!(e.to_string().contains("non-finite"), "{e}");
}
