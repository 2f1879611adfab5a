//! The step loop of the schemes that roll back (iterative, IQN-ILS, Jacobian, adaptive), and the
//! adaptive macro step: its clock and PI controller.
//!
//! A macro step saves every slave's state and the plan's values, then *attempts* the step
//! (explicit: one advance; iterative: iterations; Jacobian: predictor and Newton). On the fixed
//! grid an attempt that has not converged is an error. Adaptive: the attempt's local error
//! estimate ε (the largest defect of the step relative to its connection's tolerance) decides.
//! An explicit step's defect is that of its inputs at the step's ends
//! ([`super::history::History::defect`]). A converged step's is Milne's predictor–corrector
//! difference: the order-p extrapolation to t + H (the explicit step's predictor) against the
//! converged end value, for the connections whose source steps after their destination in the
//! order (the others a Gauss–Seidel pass interpolates through the new value, predicting
//! nothing), so that the Jacobi and Gauss–Seidel forms of the same converged step get the same
//! estimate. It is of the order of the interpolation error of the converged step, about 16
//! times that error in the middle of the step for p = 2 (the interpolation's own defect,
//! measured before, made the wheel's steps 3.6 ms and its true error 9× the tolerance, and
//! kept the steps small where a vehicle's force rings on a component that no longer takes
//! it). ε ≤ 1 accepts the step and the PI controller
//! (Gustafsson; Hairer & Wanner II, IV.2) sets the next one, H · 0.8 ε^(−0.7/k) ε_prev^(0.4/k)
//! within [H/5, 2H] (no growth right after a rejection), k = p + 1 the order of the estimate;
//! ε > 1, or no convergence, rejects it: the slaves are restored and the step is retried with
//! H · max(1/5, 0.8 ε^(−1/k)) (a half without convergence), down to `h_min`. Every step length
//! the controller sets is rounded to the nearest of h0 · 2^(j/8) (h0 the first step): FMUs that
//! cache what they compute per step length (the RailCar's matrix exponentials) find it again
//! (RailCar, IQN-ILS, `--tol 1e-4`: 25 ms instead of 122 ms at the same FMU calls).
//!
//! The clock lands exactly on each restart time: a point just before the event ends a regular
//! step, a step of a few ns crosses it (explicitly: no interpolation across a kink) and the
//! history restarts just after it. Steps are balanced so that no sliver is left before an event
//! or the end. Every accepted point but those just after an event is recorded.

use super::implicit::Attempt;
use super::{
    AdaptiveOptions, Algorithm, CoSimSlave, Coupling, Interval, Master, Relaxation, Source,
};
use vbi_core::{Error, Grid, Result};

#[derive(Clone, Debug)]
pub(super) struct Clock {
    opts: AdaptiveOptions,
    /// The order k of the error estimate (ε ∝ H^k).
    k: f64,
    t0: f64,
    t: f64,
    t_end: f64,
    h: f64,
    /// (just before, just after) each event inside the run, in time order; the next one.
    events: Vec<(f64, f64)>,
    ev: usize,
    row: usize,
    eps_prev: f64,
    rejected: bool,
    /// The first step: the rungs of the step lengths are h0 · 2^(j/RUNGS).
    h0: f64,
}

/// Step lengths per octave: the controller's step is rounded to the nearest of
/// h0 · 2^(j/RUNGS) (within 4.4 %; see the module docs).
const RUNGS: f64 = 8.0;

impl Clock {
    pub fn new(grid: &Grid, restart_times: &[f64], opts: AdaptiveOptions, p: usize) -> Self {
        let mut events: Vec<(f64, f64)> = (restart_times.iter().copied())
            .filter(|t| t.is_finite())
            .map(|t| {
                let d = 1e-9 * (1.0 + t.abs());
                (t - d, t + d)
            })
            .filter(|&(a, b)| a > grid.t0 && b < grid.t_end())
            .collect();
        events.sort_by(|a, b| a.0.total_cmp(&b.0));
        Clock {
            k: (p + 1) as f64,
            t0: grid.t0,
            t: grid.t0,
            t_end: grid.t_end(),
            h: grid.dt.clamp(opts.h_min, opts.h_max),
            events,
            ev: 0,
            row: 1,
            eps_prev: 1.0,
            rejected: false,
            h0: grid.dt.clamp(opts.h_min, opts.h_max),
            opts,
        }
    }

    /// Rows foreseen (the recorder grows past them if needed).
    pub fn expected_rows(&self) -> usize {
        (((self.t_end - self.t0) / self.h).ceil() as usize).saturating_add(2)
    }

    pub fn done(&self) -> bool {
        self.t >= self.t_end
    }

    /// The next attempt from the current point.
    pub fn interval(&self) -> Option<Interval> {
        if self.done() {
            return None;
        }
        let event = self.events.get(self.ev).copied();
        if let Some((pre, post)) = event {
            if self.t >= pre {
                return Some(Interval {
                    t: self.t,
                    tn: post,
                    restart: true,
                    row: None,
                });
            }
        }
        let stop = event.map_or(self.t_end, |(pre, _)| pre);
        let left = stop - self.t;
        // Land on `stop`; two equal steps rather than a sliver when it is just out of reach.
        let tn = match left {
            l if l <= self.h * (1.0 + 1e-12) => stop,
            l if l < 1.5 * self.h => self.t + 0.5 * l,
            _ => self.t + self.h,
        };
        Some(Interval {
            t: self.t,
            tn,
            restart: false,
            row: Some(self.row),
        })
    }

    /// The attempt `iv` with estimate `eps` (normalised: 1 = the tolerance) was accepted.
    pub fn accept(&mut self, iv: &Interval, eps: f64) {
        self.t = iv.tn;
        if iv.restart {
            self.ev += 1;
            return;
        }
        self.row += 1;
        let h = iv.tn - iv.t;
        let k = self.k;
        let e = eps.max(1e-10);
        let mut fac = self.opts.safety * e.powf(-0.7 / k) * self.eps_prev.powf(0.4 / k);
        fac = fac.clamp(0.2, if self.rejected { 1.0 } else { 2.0 });
        // A step shortened to land on an event or the end does not shrink the next one.
        let base = if h < self.h {
            self.h.max(h * fac)
        } else {
            h * fac
        };
        self.h = self.rung(base, f64::round);
        self.eps_prev = e;
        self.rejected = false;
    }

    /// The attempt `iv` was rejected (estimate `eps`, infinite when it did not converge);
    /// false when the next step would fall below `h_min`.
    pub fn reject(&mut self, iv: &Interval, eps: f64) -> bool {
        let h = iv.tn - iv.t;
        let fac = match eps.is_finite() {
            true => (self.opts.safety * eps.powf(-1.0 / self.k)).clamp(0.2, 0.9),
            false => 0.5,
        };
        self.rejected = true;
        self.h = self.rung(h * fac, f64::floor);
        h * fac >= self.opts.h_min
    }

    /// `h` rounded (by `round`: to the nearest, or down) to a step length of the ladder,
    /// within [h_min, h_max].
    fn rung(&self, h: f64, round: fn(f64) -> f64) -> f64 {
        let j = round(RUNGS * (h / self.h0).log2() + 1e-9);
        (self.h0 * (j / RUNGS).exp2()).clamp(self.opts.h_min, self.opts.h_max)
    }
}

impl<S: CoSimSlave> Master<S> {
    /// One macro step of a scheme that rolls back (see the module docs).
    pub(super) fn step_rolling(&mut self) -> Result<bool> {
        let next = match &self.clock {
            Some(c) => c.interval(),
            None => self.schedule.interval(),
        };
        let Some(mut iv) = next else {
            return Ok(false);
        };
        self.save()?;
        let a = loop {
            let a = self.attempt(&iv)?;
            let Some(tol) = self.clock.as_ref().map(|c| c.opts.tol) else {
                if !a.converged {
                    return Err(self.failed(&iv, &a));
                }
                break a;
            };
            let eps = match (a.converged, iv.restart) {
                (false, _) => f64::INFINITY,
                (true, true) => 0.0,
                (true, false) => self.estimate(&iv, tol),
            };
            if eps <= 1.0 {
                if let Some(c) = self.clock.as_mut() {
                    c.accept(&iv, eps);
                }
                break a;
            }
            self.reject(&iv, &a, eps)?;
            iv = self
                .clock
                .as_ref()
                .and_then(Clock::interval)
                .ok_or_else(|| {
                    Error::Msg("adaptive macro step: no interval after a rejection".into())
                })?;
        };
        if self.clock.is_none() {
            self.schedule.advance();
        }
        if iv.restart {
            if let Some(it) = self.iteration.as_mut() {
                it.clear();
            }
            if let Some(j) = self.jacobian.as_mut() {
                j.clear();
            }
        }
        self.accept(&iv, a.iters)?;
        Ok(!self.done())
    }

    /// Rejects the attempt `a` at `iv` (estimate `eps`): statistics, restore, a shorter step.
    fn reject(&mut self, iv: &Interval, a: &Attempt, eps: f64) -> Result<()> {
        self.stats.rejected += 1;
        self.stats.evaluations += a.iters;
        let Some(c) = self.clock.as_mut() else {
            return Err(self.failed(iv, a));
        };
        if !c.reject(iv, eps) {
            let h_min = c.opts.h_min;
            let why = match a.converged {
                true => format!("the local error estimate is {eps:.3e} times the tolerance"),
                false => self.failed(iv, a).to_string(),
            };
            return Err(Error::Solver(format!(
                "adaptive macro step: at t = {:.9} s the step would fall below the smallest, \
                 {h_min:.3e} s: {why}",
                iv.t
            )));
        }
        if let Some(it) = self.iteration.as_mut() {
            it.discard();
        }
        if let Some(j) = self.jacobian.as_mut() {
            j.discard();
        }
        self.restore()
    }

    /// The error for the attempt `a` at `iv` that did not converge; under Jacobi with Aitken
    /// relaxation and more than one unknown it says why that combination stalls.
    fn failed(&self, iv: &Interval, a: &Attempt) -> Error {
        let e = self.not_converged(iv, a);
        let aitken = matches!(self.opts.iteration.relaxation, Relaxation::Aitken(_));
        let jacobi = self.opts.algorithm == Algorithm::Jacobi && self.topo.conns.len() > 1;
        let Error::Solver(msg) = e else { return e };
        if !(self.opts.coupling == Coupling::Iterative && aitken && jacobi) {
            return Error::Solver(msg);
        }
        Error::Solver(format!(
            "{}; Aitken's relaxation suits the serial (Gauss-Seidel) form: under Jacobi its one \
             factor for every unknown is set by the interface's stiffest direction and swings \
             from iteration to iteration; take --algorithm gauss-seidel or --coupling iqn-ils",
            msg.trim_end_matches('.')
        ))
    }

    /// One attempt at `iv` by the configured scheme; a step across a restart time is explicit.
    fn attempt(&mut self, iv: &Interval) -> Result<Attempt> {
        let explicit = iv.restart || self.opts.coupling == Coupling::Explicit;
        if explicit {
            self.source = Source::Predicted;
            self.shift.fill(0.0);
            if self.opts.nepce {
                self.nepce_offsets(iv);
            }
            self.advance(iv)?;
            return Ok(Attempt::once());
        }
        match self.opts.coupling {
            Coupling::Jacobian => self.jacobian_step(iv),
            _ => self.iterate(iv),
        }
    }

    /// The local error estimate of connection `ci` for the converged step `iv` that ended on
    /// `yn` (Milne's device, see the module docs): how far the order-p extrapolation from the
    /// accepted points, the predictor of an explicit step, lies from the converged end value;
    /// 0 for a connection into a component that steps after its source in the order (a
    /// Gauss–Seidel pass interpolates it through the new value: nothing is predicted).
    pub(super) fn converged_defect(&self, ci: usize, iv: &Interval, yn: f64) -> f64 {
        let c = &self.topo.conns[ci];
        let at = |k: usize| self.topo.order.iter().position(|&o| o == k);
        if at(c.src) < at(c.dst) {
            return 0.0;
        }
        (self.history.extrapolation(ci).value(iv.tn - iv.t) - yn).abs()
    }

    /// NEPCE: each bond's effort offset for the step `iv`.
    pub(super) fn nepce_offsets(&mut self, iv: &Interval) {
        let h = iv.tn - iv.t;
        for ci in 0..self.shift.len() {
            if self.energy.corrects(ci) {
                let plan = &self.plan;
                let scale = self.scales.scale(ci);
                self.shift[ci] = self
                    .energy
                    .correction(ci, h, |f| plan.source_value(f), scale);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// j with h = h0 · 2^(j/8), if h is on the ladder.
    fn rung_of(h: f64, h0: f64) -> Option<f64> {
        let j = 8.0 * (h / h0).log2();
        ((j - j.round()).abs() < 1e-9).then_some(j.round())
    }

    #[test]
    fn the_controller_keeps_to_the_ladder_and_shortens_rejected_steps() {
        let grid = Grid::new(0.0, 1.0, 0.01).unwrap();
        let mut c = Clock::new(&grid, &[0.5], AdaptiveOptions::new(1e-4, 0.01), 2);
        let mut lengths = Vec::new();
        for (i, eps) in [0.05, 0.02, 0.08, 0.01].iter().cycle().enumerate() {
            let Some(iv) = c.interval() else { break };
            assert!(i < 10_000, "the clock does not finish");
            if i % 9 == 4 && !iv.restart {
                // A rejection: the retry is strictly shorter and on the ladder.
                let h = iv.tn - iv.t;
                assert!(c.reject(&iv, 8.0), "{iv:?} {c:?}");
                let next = c.interval().unwrap();
                assert!(next.tn - next.t < h, "{h} -> {}", next.tn - next.t);
                assert!(rung_of(c.h, 0.01).is_some(), "{}", c.h);
                continue;
            }
            c.accept(&iv, if iv.restart { 0.0 } else { *eps });
            assert!(rung_of(c.h, 0.01).is_some(), "{}", c.h);
            lengths.push(iv.tn - iv.t);
        }
        assert!(c.done());
        // Lengths repeat: the ladder's rungs, plus the few steps that land on the event and the end.
        let mut distinct: Vec<f64> = Vec::new();
        for h in &lengths {
            if !distinct.iter().any(|d| (d - h).abs() <= 1e-15) {
                distinct.push(*h);
            }
        }
        assert!(
            distinct.len() * 3 < lengths.len(),
            "{distinct:?} of {}",
            lengths.len()
        );
    }
}
