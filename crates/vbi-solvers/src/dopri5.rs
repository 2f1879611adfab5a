//! Dormand–Prince 5(4) with adaptive step control and 4th-order dense output (as MATLAB's ode45).

use super::events::{locate, Event, Tracker};
use super::{segments, Grid, OdeProblem, Segment};
use vbi_core::{Error, Result};

/// Tolerances and limits of [`integrate`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Options {
    /// Relative tolerance.
    pub rtol: f64,
    /// Absolute tolerance.
    pub atol: f64,
    /// Largest step (0 = no limit other than the segment).
    pub h_max: f64,
    /// Step budget for the whole integration.
    pub max_steps: usize,
}

impl Default for Options {
    /// ode45's defaults: rtol = 1e-3, atol = 1e-6.
    fn default() -> Self {
        Options {
            rtol: 1e-3,
            atol: 1e-6,
            h_max: 0.0,
            max_steps: 10_000_000,
        }
    }
}

/// Dormand–Prince 5(4)'s stability interval on the negative real axis (|hλ| ≤ 3.3; about the same
/// along the imaginary axis): on a stiff problem the step cannot exceed 3.3/ρ whatever the tolerance.
pub const STABILITY_BOUND: f64 = 3.3;

/// The fewest steps Dormand–Prince can take over `span` seconds on a problem whose Jacobian has
/// spectral radius `rho` ([`crate::spectral_radius`]): span·ρ / [`STABILITY_BOUND`].
pub fn stability_limited_steps(rho: f64, span: f64) -> f64 {
    span * rho / STABILITY_BOUND
}

/// Work counters of a run.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Stats {
    pub accepted: usize,
    pub rejected: usize,
    pub rhs_evaluations: usize,
}

const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
const A71: f64 = 35.0 / 384.0;
const A73: f64 = 500.0 / 1113.0;
const A74: f64 = 125.0 / 192.0;
const A75: f64 = -2187.0 / 6784.0;
const A76: f64 = 11.0 / 84.0;
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;
const D1: f64 = -12715105075.0 / 11282082432.0;
const D3: f64 = 87487479700.0 / 32700410799.0;
const D4: f64 = -10690763975.0 / 1880347072.0;
const D5: f64 = 701980252875.0 / 199316789632.0;
const D6: f64 = -1453857185.0 / 822651844.0;
const D7: f64 = 69997945.0 / 29380423.0;

struct Work {
    k: [Vec<f64>; 7],
    ytmp: Vec<f64>,
    ynew: Vec<f64>,
    cont: [Vec<f64>; 5],
}

impl Work {
    fn new(n: usize) -> Self {
        let z = || vec![0.0; n];
        Work {
            k: [z(), z(), z(), z(), z(), z(), z()],
            ytmp: z(),
            ynew: z(),
            cont: [z(), z(), z(), z(), z()],
        }
    }

    /// Observes the grid points in (t, tn] of the step of length h just taken: the dense output
    /// (`build_dense` done), the step's end value itself at tn.
    fn emit(
        &mut self,
        grid: &Grid,
        next_out: &mut usize,
        (t, tn, h): (f64, f64, f64),
        observe: &mut impl FnMut(f64, &[f64]),
    ) {
        while *next_out <= grid.n && grid.t(*next_out) <= tn + 1e-12 * (1.0 + tn.abs()) {
            let to = grid.t(*next_out);
            if (to - tn).abs() <= 1e-12 * (1.0 + tn.abs()) {
                observe(to, &self.ynew);
            } else {
                let th = (to - t) / h;
                let th1 = 1.0 - th;
                let c = &self.cont;
                for (i, yi) in self.ytmp.iter_mut().enumerate() {
                    *yi =
                        c[0][i] + th * (c[1][i] + th1 * (c[2][i] + th * (c[3][i] + th1 * c[4][i])));
                }
                observe(to, &self.ytmp);
            }
            *next_out += 1;
        }
    }
}

/// Integrates from `y0` at `grid.t0`, calling `observe(t, y)` at every grid point (dense output).
pub fn integrate<P: OdeProblem + ?Sized>(
    p: &P,
    y0: &[f64],
    grid: &Grid,
    opts: &Options,
    observe: impl FnMut(f64, &[f64]),
) -> Result<(Vec<f64>, Stats)> {
    integrate_events(p, y0, grid, opts, observe, |_| ())
}

/// [`integrate`], ending a step on every sign change of the problem's event functions
/// ([`crate::events`]: an accepted step that flips one is cut back to the event, found by
/// bisection on trial steps) and calling `on_event` for each.
pub fn integrate_events<P: OdeProblem + ?Sized>(
    p: &P,
    y0: &[f64],
    grid: &Grid,
    opts: &Options,
    mut observe: impl FnMut(f64, &[f64]),
    mut on_event: impl FnMut(&Event),
) -> Result<(Vec<f64>, Stats)> {
    let n = p.dim();
    check(p, y0, grid, opts)?;
    let mut w = Work::new(n);
    let mut stats = Stats::default();
    let mut y = y0.to_vec();
    let mut g0 = vec![0.0; p.n_events()];
    p.events(grid.t0, &y, &mut g0);
    let mut tracker = Tracker::new(g0, n);
    observe(grid.t0, &y);
    let mut next_out = 1usize;
    let t_end = grid.t_end();
    let mut h_prev: Option<f64> = None;
    for seg in segments(grid.t0, t_end, &p.breakpoints()) {
        let mut t = seg.a;
        p.rhs(seg.clamp(t), &y, &mut w.k[0]);
        stats.rhs_evaluations += 1;
        let mut h = match h_prev {
            Some(h) => h.min(seg.b - seg.a),
            None => initial_step(p, &seg, t, &y, &mut w, opts),
        };
        while t < seg.b {
            let mut last;
            (h, last) = next_step(t, h, &seg, opts, &stats)?;
            let err = trial_step(p, &seg, t, h, &y, &mut w, opts);
            stats.rhs_evaluations += 6;
            if err <= 1.0 && err.is_finite() {
                stats.accepted += 1;
                // The step the controller accepted; a step cut back to an event keeps it for the
                // next proposal.
                let h_accepted = h;
                if !tracker.is_empty() {
                    let s = cut_at_event(p, &seg, t, h, &y, &mut w, opts, &mut tracker)?;
                    stats.rhs_evaluations += 6 * s.1;
                    if s.0 < h {
                        (h, last) = (s.0, false);
                    }
                }
                let tn = if last { seg.b } else { t + h };
                build_dense(h, &y, &mut w);
                w.emit(grid, &mut next_out, (t, tn, h), &mut observe);
                y.copy_from_slice(&w.ynew);
                let k6 = std::mem::take(&mut w.k[6]);
                w.k[0].copy_from_slice(&k6);
                w.k[6] = k6;
                if !tracker.is_empty() && tracker.flipped() {
                    tracker.commit(tn, &mut on_event)?;
                }
                t = tn;
                h_prev = Some(h_accepted);
                let fac = (0.9 * err.max(1e-10).powf(-0.2)).clamp(0.2, 5.0);
                h = h_accepted * fac;
            } else {
                stats.rejected += 1;
                let fac = if err.is_finite() {
                    (0.9 * err.powf(-0.2)).clamp(0.1, 0.9)
                } else {
                    0.1
                };
                h *= fac;
            }
        }
    }
    while next_out <= grid.n {
        observe(grid.t(next_out), &y);
        next_out += 1;
    }
    Ok((y, stats))
}

/// The length of the next trial step from t, proposed `h`: within `h_max`, landing on the
/// segment's end when it nearly reaches it (then `true`); an error when the step budget is spent
/// or the step underflows.
fn next_step(t: f64, h: f64, seg: &Segment, opts: &Options, stats: &Stats) -> Result<(f64, bool)> {
    if stats.accepted + stats.rejected >= opts.max_steps {
        return Err(Error::Solver(format!(
            "dopri5: step budget {} exhausted at t = {t}",
            opts.max_steps
        )));
    }
    let h = if opts.h_max > 0.0 {
        h.min(opts.h_max)
    } else {
        h
    };
    let last = t + h >= seg.b - 1e-12 * (1.0 + seg.b.abs());
    let h = if last { seg.b - t } else { h };
    if h <= 1e-14 * (1.0 + t.abs()) {
        return Err(Error::Solver(format!(
            "dopri5: step size underflow at t = {t}"
        )));
    }
    Ok((h, last))
}

/// Refuses a wrong initial state, tolerances that are not positive and finite, and a problem
/// too stiff for the step budget (before the first step).
fn check<P: OdeProblem + ?Sized>(p: &P, y0: &[f64], grid: &Grid, opts: &Options) -> Result<()> {
    let n = p.dim();
    if y0.len() != n {
        return Err(Error::Solver(format!(
            "initial state has {} components, problem has {n}",
            y0.len()
        )));
    }
    if !(opts.rtol > 0.0 && opts.rtol.is_finite()) {
        return Err(Error::param(
            "rtol",
            format!("must be > 0, got {}", opts.rtol),
        ));
    }
    if !(opts.atol > 0.0 && opts.atol.is_finite()) {
        return Err(Error::param(
            "atol",
            format!("must be > 0, got {}", opts.atol),
        ));
    }
    let rho = crate::spectral_radius_over(p, grid, y0);
    let least = stability_limited_steps(rho, grid.t_end() - grid.t0);
    if least > opts.max_steps as f64 {
        return Err(Error::Solver(format!(
            "dopri5: the problem is stiff (fastest mode |λ| ≈ {rho:.3e} 1/s keeps every step \
             below {:.3e} s): at least {least:.2e} steps, over the budget of {}; use an implicit \
             method (newmark)",
            STABILITY_BOUND / rho,
            opts.max_steps
        )));
    }
    Ok(())
}

/// After an accepted trial step of length `h` from (t, y) (its stages in `w`): when the step
/// flips an event function, the step length s that lands on the event (bisection on trial steps,
/// `w` then holds the stages of that step); else `h`. Also returns the trial steps taken. The
/// functions at the end of the returned step are left in `tr.g`.
#[allow(clippy::too_many_arguments)]
fn cut_at_event<P: OdeProblem + ?Sized>(
    p: &P,
    seg: &Segment,
    t: f64,
    h: f64,
    y: &[f64],
    w: &mut Work,
    opts: &Options,
    tr: &mut Tracker,
) -> Result<(f64, usize)> {
    p.events(t + h, &w.ynew, &mut tr.g);
    if !tr.flipped() {
        return Ok((h, 0));
    }
    let mut trials = 0;
    let s = locate(h, |s| {
        trials += 1;
        trial_step(p, seg, t, s, y, w, opts);
        p.events(t + s, &w.ynew, &mut tr.g);
        Ok(tr.flipped())
    })?;
    trial_step(p, seg, t, s, y, w, opts);
    p.events(t + s, &w.ynew, &mut tr.g);
    Ok((s, trials + 1))
}

fn norm(y: &[f64], yn: &[f64], e: &[f64], opts: &Options) -> f64 {
    let n = y.len().max(1);
    let s: f64 = (0..y.len())
        .map(|i| {
            let sc = opts.atol + opts.rtol * y[i].abs().max(yn[i].abs());
            (e[i] / sc).powi(2)
        })
        .sum();
    (s / n as f64).sqrt()
}

fn initial_step<P: OdeProblem + ?Sized>(
    p: &P,
    seg: &Segment,
    t: f64,
    y: &[f64],
    w: &mut Work,
    opts: &Options,
) -> f64 {
    // Hairer, Nørsett & Wanner, Solving ODEs I, II.4 (starting step size).
    let n = y.len();
    let sc = |i: usize| opts.atol + opts.rtol * y[i].abs();
    let d0 = (y
        .iter()
        .enumerate()
        .map(|(i, v)| (v / sc(i)).powi(2))
        .sum::<f64>()
        / n as f64)
        .sqrt();
    let d1 = (w.k[0]
        .iter()
        .enumerate()
        .map(|(i, v)| (v / sc(i)).powi(2))
        .sum::<f64>()
        / n as f64)
        .sqrt();
    let mut h0 = if d0 < 1e-5 || d1 < 1e-5 {
        1e-6
    } else {
        0.01 * d0 / d1
    };
    h0 = h0.min(seg.b - seg.a);
    for i in 0..n {
        w.ytmp[i] = y[i] + h0 * w.k[0][i];
    }
    p.rhs(seg.clamp(t + h0), &w.ytmp, &mut w.k[1]);
    let d2 = ((0..n)
        .map(|i| ((w.k[1][i] - w.k[0][i]) / sc(i)).powi(2))
        .sum::<f64>()
        / n as f64)
        .sqrt()
        / h0;
    let h1 = if d1.max(d2) <= 1e-15 {
        (h0 * 1e-3).max(1e-6)
    } else {
        (0.01 / d1.max(d2)).powf(0.2)
    };
    (100.0 * h0).min(h1).min(seg.b - seg.a)
}

fn trial_step<P: OdeProblem + ?Sized>(
    p: &P,
    seg: &Segment,
    t: f64,
    h: f64,
    y: &[f64],
    w: &mut Work,
    opts: &Options,
) -> f64 {
    let n = y.len();
    let Work { k, ytmp, ynew, .. } = w;
    let [k1, k2, k3, k4, k5, k6, k7] = k;
    for i in 0..n {
        ytmp[i] = y[i] + h * A21 * k1[i];
    }
    p.rhs(seg.clamp(t + C2 * h), ytmp, k2);
    for i in 0..n {
        ytmp[i] = y[i] + h * (A31 * k1[i] + A32 * k2[i]);
    }
    p.rhs(seg.clamp(t + C3 * h), ytmp, k3);
    for i in 0..n {
        ytmp[i] = y[i] + h * (A41 * k1[i] + A42 * k2[i] + A43 * k3[i]);
    }
    p.rhs(seg.clamp(t + C4 * h), ytmp, k4);
    for i in 0..n {
        ytmp[i] = y[i] + h * (A51 * k1[i] + A52 * k2[i] + A53 * k3[i] + A54 * k4[i]);
    }
    p.rhs(seg.clamp(t + C5 * h), ytmp, k5);
    for i in 0..n {
        ytmp[i] = y[i] + h * (A61 * k1[i] + A62 * k2[i] + A63 * k3[i] + A64 * k4[i] + A65 * k5[i]);
    }
    p.rhs(seg.clamp(t + h), ytmp, k6);
    for i in 0..n {
        ynew[i] = y[i] + h * (A71 * k1[i] + A73 * k3[i] + A74 * k4[i] + A75 * k5[i] + A76 * k6[i]);
    }
    p.rhs(seg.clamp(t + h), ynew, k7);
    for i in 0..n {
        ytmp[i] = h * (E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] + E6 * k6[i] + E7 * k7[i]);
    }
    norm(y, ynew, ytmp, opts)
}

fn build_dense(h: f64, y: &[f64], w: &mut Work) {
    let Work { k, ynew, cont, .. } = w;
    for i in 0..y.len() {
        let ydiff = ynew[i] - y[i];
        let bspl = h * k[0][i] - ydiff;
        cont[0][i] = y[i];
        cont[1][i] = ydiff;
        cont[2][i] = bspl;
        cont[3][i] = ydiff - h * k[6][i] - bspl;
        cont[4][i] = h
            * (D1 * k[0][i]
                + D3 * k[2][i]
                + D4 * k[3][i]
                + D5 * k[4][i]
                + D6 * k[5][i]
                + D7 * k[6][i]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ÿ = −ω² y.
    struct Oscillator(f64);

    impl OdeProblem for Oscillator {
        fn dim(&self) -> usize {
            2
        }
        fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) {
            dy[0] = y[1];
            dy[1] = -self.0 * self.0 * y[0];
        }
    }

    #[test]
    fn a_problem_too_stiff_for_the_step_budget_is_refused_up_front() {
        // ω = 1e7 rad/s over 10 s needs at least 10·1e7/3.3 = 3e7 steps: over the 1e7 budget,
        // refused before the first step (it ran for minutes to the budget before).
        let grid = Grid::new(0.0, 10.0, 0.01).unwrap();
        let mut calls = 0;
        let e = integrate(
            &Oscillator(1e7),
            &[1.0, 0.0],
            &grid,
            &Options::default(),
            |_, _| calls += 1,
        )
        .unwrap_err()
        .to_string();
        assert_eq!(calls, 0);
        assert!(e.contains("stiff") && e.contains("newmark"), "{e}");
        // ω = 1e3: 3e3 steps at least, runs.
        integrate(
            &Oscillator(1e3),
            &[1.0, 0.0],
            &grid,
            &Options::default(),
            |_, _| (),
        )
        .unwrap();
    }
}
