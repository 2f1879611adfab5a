//! Time integration of systems with unilateral contacts: the right-hand side follows a mode (which
//! contacts press), and the mode switches where a gap function changes sign, at a located event.
//!
//! A [`Switched`] problem evaluates its right-hand side in a frozen mode (a contact in the mode
//! acts with its linear law even where its gap has turned negative), so within a mode the problem
//! is smooth and every integrator keeps its order. [`integrate`] advances it with any integrator
//! of `vbi-solvers` (given as an [`Advance`] closure over a uniform grid, which knows nothing of
//! contacts), checks the gaps at monitor points (a few per grid interval: the caller sizes them by
//! the fastest contact frequency), and when a gap contradicts the mode it finds the time by the
//! Illinois method on re-integrations from the last consistent point, switches the mode there and
//! continues from the event: lift-off and touch-down are events, stepped onto to 1e-12 s.
//!
//! This lives in the physics layer (the solvers have no state events yet); it is generic over the
//! problem and the integrator.

use vbi_core::{Error, Grid, Result};
use vbi_solvers::OdeProblem;

/// A problem whose right-hand side depends on a contact mode.
pub trait Switched: OdeProblem {
    /// Number of contacts.
    fn n_contacts(&self) -> usize;
    /// The gaps g_k(t, y) into `out`: positive where contact k would press.
    fn gaps(&self, t: f64, y: &[f64], out: &mut [f64]);
    /// Is contact k in the mode (pressing)?
    fn pressing(&self, k: usize) -> bool;
    /// Puts contact k into or out of the mode.
    fn set_pressing(&mut self, k: usize, on: bool);
}

/// A change of contact: contact `contact` stopped (`lift_off`) or started pressing at `t`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SwitchEvent {
    pub t: f64,
    pub contact: usize,
    pub lift_off: bool,
}

/// Advances `p` (mode frozen) from the state given at `grid.t0` over `grid`, calling the observer
/// at every grid point (the start included) with the first-order state.
pub type Advance<'a, P> =
    dyn FnMut(&mut P, &[f64], &Grid, &mut dyn FnMut(f64, &[f64])) -> Result<()> + 'a;

/// A closure usable as an [`Advance`] (what the constructors below return).
pub trait AdvanceFn<P>:
    FnMut(&mut P, &[f64], &Grid, &mut dyn FnMut(f64, &[f64])) -> Result<()>
{
}

impl<P, F> AdvanceFn<P> for F where
    F: FnMut(&mut P, &[f64], &Grid, &mut dyn FnMut(f64, &[f64])) -> Result<()>
{
}

/// How [`integrate`] monitors the gaps.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Monitor {
    /// Gap checks per grid interval (the integrator's grid is this much finer).
    pub per_interval: usize,
    /// Grid intervals per call of the integrator (work after an event in one call is redone).
    pub chunk: usize,
    /// Most events of the whole run (a bound on the loop).
    pub max_events: usize,
}

impl Default for Monitor {
    fn default() -> Self {
        Monitor {
            per_interval: 1,
            chunk: 64,
            max_events: 100_000,
        }
    }
}

/// Most events inside one grid interval: more is a contact that chatters.
pub const MAX_EVENTS_PER_INTERVAL: usize = 64;

/// A point the observer saw: its time and state.
#[derive(Clone, Debug)]
struct Point {
    t: f64,
    y: Vec<f64>,
}

/// What one call of the integrator found: the last point consistent with the mode, and the first
/// one that is not (if any).
struct Scan {
    good: Point,
    bad: Option<Point>,
}

/// Integrates `p` from `y0` at `grid.t0` over `grid` with `advance`, switching the mode at every
/// located event; `observe(t, y)` sees every grid point. Returns the events in time order.
pub fn integrate<P: Switched>(
    p: &mut P,
    y0: &[f64],
    grid: &Grid,
    monitor: &Monitor,
    advance: &mut Advance<P>,
    observe: &mut dyn FnMut(f64, &[f64]),
) -> Result<Vec<SwitchEvent>> {
    let per = monitor.per_interval.max(1);
    let chunk = monitor.chunk.max(1);
    let mut gaps = vec![0.0; p.n_contacts()];
    p.gaps(grid.t0, y0, &mut gaps);
    for (k, g) in gaps.iter().enumerate() {
        p.set_pressing(k, *g > 0.0);
    }
    observe(grid.t0, y0);
    let mut events = Vec::new();
    // The state at time t; grid points 0..=i are observed; `on_grid`: t is grid point i.
    let (mut t, mut y, mut i, mut on_grid) = (grid.t0, y0.to_vec(), 0usize, true);
    let mut in_interval = 0;
    while i < grid.n {
        let j = if on_grid {
            (i + chunk).min(grid.n)
        } else {
            i + 1
        };
        let t_end = grid.t(j);
        let n_sub = if on_grid {
            (j - i) * per
        } else {
            (((t_end - t) / (grid.dt / per as f64)) - 1e-9)
                .ceil()
                .max(1.0) as usize
        };
        let sub = Grid {
            t0: t,
            dt: (t_end - t) / n_sub as f64,
            n: n_sub,
        };
        let scan = scan_chunk(p, &y, &sub, advance, &mut |m, pt| {
            let main = if on_grid {
                (m % per == 0).then(|| i + m / per)
            } else {
                (m == n_sub).then_some(j)
            };
            if let Some(k) = main {
                observe(grid.t(k), &pt.y);
            }
        })?;
        let Some(bad) = scan.bad else {
            (t, y, i, on_grid, in_interval) = (t_end, scan.good.y, j, true, 0);
            continue;
        };
        // Grid points before the bad one were observed: continue from the event.
        let last_seen = if on_grid {
            i + ((scan.good.t - t) / sub.dt + 0.5) as usize / per
        } else {
            i
        };
        let ev = locate(p, &scan.good, &bad, advance)?;
        p.set_pressing(ev.0.contact, !ev.0.lift_off);
        events.push(ev.0);
        in_interval += 1;
        if events.len() > monitor.max_events || in_interval > MAX_EVENTS_PER_INTERVAL {
            return Err(chatter(&ev.0, events.len(), monitor.max_events));
        }
        (t, y, i) = (ev.0.t, ev.1, last_seen);
        on_grid = false;
        let next = grid.t(i + 1);
        if t >= next - 1e-12 * (1.0 + next.abs()) {
            observe(next, &y);
            (t, i, on_grid, in_interval) = (next, i + 1, true, 0);
        }
    }
    Ok(events)
}

/// The error for too many events (chattering contact, or more than the run's bound).
fn chatter(e: &SwitchEvent, total: usize, max: usize) -> Error {
    Error::Solver(format!(
        "contact {} chatters near t = {} s: more than {MAX_EVENTS_PER_INTERVAL} lift-offs and \
         touch-downs in one output interval, or {total} events in the run (at most {max})",
        e.contact + 1,
        e.t
    ))
}

/// Runs `advance` over `sub` from `y` (the integrator holds `p` meanwhile, so the points are kept
/// and the gaps checked against the mode after it returns); `seen` gets (index, point) for every
/// point up to the last consistent one.
fn scan_chunk<P: Switched>(
    p: &mut P,
    y: &[f64],
    sub: &Grid,
    advance: &mut Advance<P>,
    seen: &mut dyn FnMut(usize, &Point),
) -> Result<Scan> {
    let pressing: Vec<bool> = (0..p.n_contacts()).map(|k| p.pressing(k)).collect();
    let mut points: Vec<Point> = Vec::with_capacity(sub.n + 1);
    advance(p, y, sub, &mut |t, ys| {
        points.push(Point { t, y: ys.to_vec() })
    })?;
    let mut gaps = vec![0.0; pressing.len()];
    let mut out = Scan {
        good: Point {
            t: sub.t0,
            y: y.to_vec(),
        },
        bad: None,
    };
    for (idx, pt) in points.into_iter().enumerate().skip(1) {
        p.gaps(pt.t, &pt.y, &mut gaps);
        if gaps.iter().zip(&pressing).all(|(g, on)| (*g > 0.0) == *on) {
            seen(idx, &pt);
            out.good = pt;
        } else {
            out.bad = Some(pt);
            break;
        }
    }
    Ok(out)
}

/// The earliest event between `good` and `bad` (over the contacts that contradict the mode at
/// `bad`) and the state just after it.
fn locate<P: Switched>(
    p: &mut P,
    good: &Point,
    bad: &Point,
    advance: &mut Advance<P>,
) -> Result<(SwitchEvent, Vec<f64>)> {
    let n = p.n_contacts();
    let mut gaps = vec![0.0; n];
    p.gaps(bad.t, &bad.y, &mut gaps);
    let mut best: Option<(SwitchEvent, Vec<f64>)> = None;
    for k in 0..n {
        let on = p.pressing(k);
        if (gaps[k] > 0.0) == on {
            continue;
        }
        let (t, y) = illinois(p, k, good, bad, advance)?;
        if best.as_ref().is_none_or(|b| t < b.0.t) {
            let e = SwitchEvent {
                t,
                contact: k,
                lift_off: on,
            };
            best = Some((e, y));
        }
    }
    best.ok_or_else(|| Error::Solver("a contact event without a contact".into()))
}

/// The first time in (good.t, bad.t] where contact k's gap contradicts the mode, by the Illinois
/// method (regula falsi with halving) on re-integrations from `good`; returns that time (on the
/// far side, within 1e-12 s) and the state there.
fn illinois<P: Switched>(
    p: &mut P,
    k: usize,
    good: &Point,
    bad: &Point,
    advance: &mut Advance<P>,
) -> Result<(f64, Vec<f64>)> {
    let sign = if p.pressing(k) { 1.0 } else { -1.0 };
    let mut gaps = vec![0.0; p.n_contacts()];
    let mut f = |p: &mut P, t: f64, y: &[f64]| {
        p.gaps(t, y, &mut gaps);
        sign * gaps[k]
    };
    let fa = f(p, good.t, &good.y);
    if fa <= 0.0 {
        return Ok((good.t, good.y.clone()));
    }
    let fb = f(p, bad.t, &bad.y);
    let eval = |c: f64| -> Result<(f64, Vec<f64>)> {
        let yc = integrate_to(p, good, c, advance)?;
        Ok((f(p, c, &yc), yc))
    };
    regula_falsi((good.t, fa), (bad.t, fb, bad.y.clone()), eval)
}

/// The Illinois method (regula falsi, halving the value kept twice in a row) for the first time
/// in (a, b] where f ≤ 0, given f(a) > 0 ≥ f(b) and b's state; `eval(t)` gives f and the state
/// at t. Returns the time found (on the far side, within 1e-12 of the crossing) and its state.
pub(crate) fn regula_falsi<S, E>(
    (mut a, mut fa): (f64, f64),
    (mut b, mut fb, mut sb): (f64, f64, S),
    mut eval: impl FnMut(f64) -> std::result::Result<(f64, S), E>,
) -> std::result::Result<(f64, S), E> {
    let mut side = 0;
    for _ in 0..100 {
        if b - a <= 1e-12 + 4.0 * f64::EPSILON * b.abs() {
            break;
        }
        let mut c = (a * fb - b * fa) / (fb - fa);
        if !(c > a && c < b) {
            c = 0.5 * (a + b);
        }
        let (fc, sc) = eval(c)?;
        if fc <= 0.0 {
            (b, fb, sb) = (c, fc, sc);
            if side == -1 {
                fa *= 0.5;
            }
            side = -1;
        } else {
            (a, fa) = (c, fc);
            if side == 1 {
                fb *= 0.5;
            }
            side = 1;
        }
    }
    Ok((b, sb))
}

/// Intervals shorter than this (relative to 1 + |t|) are taken by one midpoint step instead of
/// the integrator (an adaptive one refuses steps near the round-off of t; the midpoint step's
/// error, h³ times the third derivative, is far below round-off there).
const TINY_INTERVAL: f64 = 1e-9;

/// The state at `t` integrated from `from` in one interval.
fn integrate_to<P: Switched>(
    p: &mut P,
    from: &Point,
    t: f64,
    advance: &mut Advance<P>,
) -> Result<Vec<f64>> {
    let h = t - from.t;
    if h <= TINY_INTERVAL * (1.0 + t.abs()) {
        let n = from.y.len();
        let (mut f, mut mid) = (vec![0.0; n], vec![0.0; n]);
        p.rhs(from.t, &from.y, &mut f);
        for i in 0..n {
            mid[i] = from.y[i] + 0.5 * h * f[i];
        }
        p.rhs(from.t + 0.5 * h, &mid, &mut f);
        return Ok((0..n).map(|i| from.y[i] + h * f[i]).collect());
    }
    let g = Grid {
        t0: from.t,
        dt: t - from.t,
        n: 1,
    };
    let mut last = from.y.clone();
    advance(p, &from.y, &g, &mut |_, y| last.copy_from_slice(y))?;
    Ok(last)
}

/// An [`Advance`] by Dormand–Prince 5(4) with `opts` (dense output on the monitor grid).
pub fn dopri5_advance<P: Switched>(opts: vbi_solvers::dopri5::Options) -> impl AdvanceFn<P> {
    move |p, y, g, obs| {
        vbi_solvers::dopri5::integrate(&*p, y, g, &opts, |t, y| obs(t, y))?;
        Ok(())
    }
}

/// An [`Advance`] by classic RK4, one step per monitor interval.
pub fn rk4_advance<P: Switched>() -> impl AdvanceFn<P> {
    move |p, y, g, obs| {
        vbi_solvers::rk4::integrate(&*p, y, g, 1, |t, y| obs(t, y))?;
        Ok(())
    }
}

/// An [`Advance`] by Newmark-β with `params`, one step per monitor interval; the first-order
/// state is [u, u̇] (the acceleration is re-solved from equilibrium at the start of each call,
/// as at a breakpoint).
pub fn newmark_advance<P: Switched + vbi_solvers::SecondOrderProblem>(
    params: vbi_solvers::newmark::Params,
) -> impl AdvanceFn<P> {
    move |p, y, g, obs| {
        let n = y.len() / 2;
        let mut buf = vec![0.0; 2 * n];
        vbi_solvers::newmark::integrate(p, params, &y[..n], &y[n..], g, 1, |t, u, v, _| {
            buf[..n].copy_from_slice(u);
            buf[n..].copy_from_slice(v);
            obs(t, &buf)
        })?;
        Ok(())
    }
}
