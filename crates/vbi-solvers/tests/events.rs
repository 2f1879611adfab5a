//! Events on a problem with a closed form: a mass bouncing on a unilateral spring under gravity.
//!
//! x (downward, from the static equilibrium δ = g/ω² into the spring), the spring pushes only
//! while compressed: ẍ = g − max(0, g + ω² x). From x = 0, ẋ = −V (upward, V > ω δ) the mass
//! leaves the spring at t1 = asin(ω δ / V)/ω (x = −δ, speed V1 = V cos(ω t1)), flies a parabola
//! for 2 V1 / g and lands at x = −δ with the same speed: the motion is periodic,
//! T = π/ω + 2 t1 + 2 V1 / g. Event function: the unclamped spring force g + ω² x.

use vbi_solvers::newmark::{self, DenseSecondOrder};
use vbi_solvers::{dopri5, rk4, Event, Grid, OdeProblem};

use nalgebra::{DMatrix, DVector};

const W: f64 = 40.0;
const G: f64 = 9.81;
const V: f64 = 1.0;

/// The bouncing mass; `events` off gives the same right-hand side without events.
struct Bounce {
    events: bool,
    /// Newmark's side: in contact.
    contact: bool,
}

impl Bounce {
    fn new(events: bool) -> Self {
        Bounce {
            events,
            contact: true,
        }
    }
}

impl OdeProblem for Bounce {
    fn dim(&self) -> usize {
        2
    }
    fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) {
        dy[0] = y[1];
        dy[1] = G - (G + W * W * y[0]).max(0.0);
    }
    fn n_events(&self) -> usize {
        usize::from(self.events)
    }
    fn events(&self, _t: f64, y: &[f64], g: &mut [f64]) {
        if let Some(g) = g.first_mut() {
            *g = G + W * W * y[0];
        }
    }
}

impl DenseSecondOrder for Bounce {
    fn dim(&self) -> usize {
        1
    }
    fn assemble(
        &self,
        _t: f64,
        m: &mut DMatrix<f64>,
        _c: &mut DMatrix<f64>,
        k: &mut DMatrix<f64>,
        p: &mut DVector<f64>,
    ) {
        m[(0, 0)] = 1.0;
        if self.contact {
            k[(0, 0)] = W * W;
        } else {
            p[0] = G;
        }
    }
    fn n_events(&self) -> usize {
        usize::from(self.events)
    }
    fn events(&self, _t: f64, u: &[f64], _v: &[f64], g: &mut [f64]) {
        if let Some(g) = g.first_mut() {
            *g = G + W * W * u[0];
        }
    }
    fn handle_event(&mut self, e: &Event) {
        self.contact = e.rising;
    }
}

/// Closed form: (x, ẋ) at t and the event times up to `t_end`.
struct Exact {
    t1: f64,
    v1: f64,
    delta: f64,
    period: f64,
}

impl Exact {
    fn new() -> Self {
        let delta = G / (W * W);
        let t1 = (W * delta / V).asin() / W;
        let v1 = V * (W * t1).cos();
        Exact {
            t1,
            v1,
            delta,
            period: std::f64::consts::PI / W + 2.0 * t1 + 2.0 * v1 / G,
        }
    }
    fn flight(&self) -> f64 {
        2.0 * self.v1 / G
    }
    fn state(&self, t: f64) -> (f64, f64) {
        let tau = t.rem_euclid(self.period);
        let (t1, tf) = (self.t1, self.flight());
        if tau <= t1 {
            return (-(V / W) * (W * tau).sin(), -V * (W * tau).cos());
        }
        if tau <= t1 + tf {
            let s = tau - t1;
            return (
                -self.delta - self.v1 * s + 0.5 * G * s * s,
                -self.v1 + G * s,
            );
        }
        // Back in contact from x = −δ moving down: x = (V/W) sin(W (tau − (2 t1 + tf))).
        let s = tau - (2.0 * t1 + tf);
        ((V / W) * (W * s).sin(), V * (W * s).cos())
    }
    fn events(&self, t_end: f64) -> Vec<(f64, bool)> {
        let mut out = Vec::new();
        let mut k = 0.0;
        loop {
            let base = k * self.period;
            for (t, rising) in [
                (base + self.t1, false),
                (base + self.t1 + self.flight(), true),
            ] {
                if t > t_end {
                    return out;
                }
                out.push((t, rising));
            }
            k += 1.0;
        }
    }
}

fn grid(dt: f64) -> Grid {
    Grid::new(0.0, 1.0, dt).unwrap()
}

/// Max state error over the grid and the events found.
fn run_rk4(events: bool, dt: f64) -> (f64, Vec<Event>) {
    let ex = Exact::new();
    let mut err: f64 = 0.0;
    let mut evs = Vec::new();
    rk4::integrate_events(
        &Bounce::new(events),
        &[0.0, -V],
        &grid(dt),
        1,
        |t, y| {
            let (x, _) = ex.state(t);
            err = err.max((y[0] - x).abs());
        },
        |e| evs.push(*e),
    )
    .unwrap();
    (err, evs)
}

fn check_event_times(evs: &[Event], tol: f64) {
    let exact = Exact::new().events(1.0);
    assert_eq!(evs.len(), exact.len(), "{evs:?}");
    for (e, (t, rising)) in evs.iter().zip(exact) {
        assert_eq!(e.rising, rising);
        assert!((e.t - t).abs() < tol, "event at {} vs {t}", e.t);
    }
}

#[test]
fn rk4_lands_on_the_events_and_keeps_its_fourth_order() {
    // Measured (max error of x over 1 s, amplitude 25 mm): with events 4.5e-8, 4.2e-9,
    // 3.1e-10, 2.1e-11 at dt = 2, 1, 0.5, 0.25 ms (ratios 10.5, 13.4, 14.8: order 4 as the
    // step falls); across the kinks blindly 2.3e-5, 1.6e-5, 8.0e-6, 1.1e-6 (ratios 1.4–7:
    // first to second order, and 4 to 5 decades worse).
    let (e1, evs) = run_rk4(true, 1e-3);
    let (e2, _) = run_rk4(true, 5e-4);
    let order = (e1 / e2).log2();
    assert!(order > 3.5, "order with events {order} ({e1:e}, {e2:e})");
    check_event_times(&evs, 1e-8);
    let (b1, none) = run_rk4(false, 1e-3);
    let (b2, _) = run_rk4(false, 5e-4);
    assert!(none.is_empty());
    let blind = (b1 / b2).log2();
    assert!(blind < 3.0, "without events {blind} ({b1:e}, {b2:e})");
    assert!(e2 < 1e-3 * b2, "{e2:e} vs {b2:e}");
}

#[test]
fn dopri5_lands_on_the_events() {
    let ex = Exact::new();
    let opts = dopri5::Options {
        rtol: 1e-11,
        atol: 1e-14,
        ..Default::default()
    };
    let mut err: f64 = 0.0;
    let mut evs = Vec::new();
    dopri5::integrate_events(
        &Bounce::new(true),
        &[0.0, -V],
        &grid(1e-3),
        &opts,
        |t, y| err = err.max((y[0] - ex.state(t).0).abs()),
        |e| evs.push(*e),
    )
    .unwrap();
    check_event_times(&evs, 1e-11);
    // Amplitude V/W = 25 mm; error at the tolerance.
    assert!(err < 1e-11, "{err:e}");
}

#[test]
fn newmark_switches_sides_at_the_events_with_second_order() {
    let ex = Exact::new();
    let run = |dt: f64| {
        let mut p = newmark::Dense::new(Bounce::new(true));
        let mut err: f64 = 0.0;
        let mut evs = Vec::new();
        newmark::integrate_events(
            &mut p,
            newmark::Params::default(),
            &[0.0],
            &[-V],
            &grid(dt),
            1,
            |t, u, _, _| err = err.max((u[0] - ex.state(t).0).abs()),
            |e| evs.push(*e),
        )
        .unwrap();
        (err, evs)
    };
    let (e1, evs) = run(2e-4);
    let (e2, _) = run(1e-4);
    let order = (e1 / e2).log2();
    assert!(
        (1.8..2.3).contains(&order),
        "order {order} ({e1:e}, {e2:e})"
    );
    // Newmark's period error (ωh)²/12 = 5e-6 shifts the events by ~3e-6 s after 0.6 s.
    check_event_times(&evs, 1e-5);
}
