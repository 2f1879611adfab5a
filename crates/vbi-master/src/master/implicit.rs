//! Iterative coupling with rollback: the fixed-point map on the end values of a macro step, its
//! convergence test per connection, and the attempt record the step loop decides on.
//!
//! The unknowns are the end values (at t_{k+1}) of the connections whose destination cannot see
//! the source's new value within the pass: every connection under Jacobi; under Gauss–Seidel, those
//! whose source steps after the destination (the others are interpolated through the new value,
//! as in the explicit scheme). One evaluation restores the slaves and the plan (after the first),
//! steps every component with inputs interpolated (order p) through the past accepted values and
//! the iterate, and runs the exchange at t_{k+1}; the exchanged values are H(x). Converged when
//! |H(x) − x| ≤ atol + rtol · scale for every unknown; the slaves then hold the step computed from
//! x, whose exchanged values H(x) are accepted.

use super::accel::{Accelerator, Method};
use super::topology::Topology;
use super::{Algorithm, CoSimSlave, Coupling, Interval, Master, MasterOptions, Relaxation, Source};
use vbi_core::{Error, Result};

/// State of the iterations (allocated once).
#[derive(Clone, Debug)]
pub(super) struct Iteration {
    unknowns: Vec<usize>,
    x: Vec<f64>,
    hx: Vec<f64>,
    w: Vec<f64>,
    accel: Accelerator,
}

impl Iteration {
    /// For the iterative schemes (None for the others).
    pub fn new(topo: &Topology, opts: &MasterOptions) -> Option<Self> {
        let it = &opts.iteration;
        let method = match (opts.coupling, it.relaxation) {
            (Coupling::Iterative, Relaxation::Constant(w)) => Method::Relax(w),
            (Coupling::Iterative, Relaxation::Aitken(w)) => Method::Aitken(w),
            (Coupling::IqnIls, _) => Method::Iqn {
                omega0: it.initial_relaxation,
                reuse: it.reuse,
                filter: it.filter,
            },
            _ => return None,
        };
        let gs = opts.algorithm == Algorithm::GaussSeidel;
        let unknowns: Vec<usize> = (0..topo.conns.len())
            .filter(|&ci| !(gs && topo.conns[ci].interp))
            .collect();
        let n = unknowns.len();
        Some(Iteration {
            unknowns,
            x: vec![0.0; n],
            hx: vec![0.0; n],
            w: vec![1.0; n],
            accel: Accelerator::new(method, n, it.max_iter),
        })
    }

    /// A rejected attempt: its iterations are not reused.
    pub fn discard(&mut self) {
        self.accel.discard_step();
    }

    /// A restart: the map changed, older iterations are not reused.
    pub fn clear(&mut self) {
        self.accel.clear();
    }
}

/// The outcome of one attempt at a macro step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(super) struct Attempt {
    pub converged: bool,
    /// Evaluations of the coupled step.
    pub iters: usize,
    /// The connection furthest from convergence at the last evaluation (the largest residual
    /// over tolerance), its residual and its tolerance.
    pub worst: usize,
    pub residual: f64,
    pub tolerance: f64,
    ratio: f64,
}

impl Attempt {
    /// A single evaluation that needs no convergence.
    pub fn once() -> Self {
        Attempt::start(1)
    }

    /// Evaluation `iters`, before its residuals are checked.
    pub fn start(iters: usize) -> Self {
        Attempt {
            converged: true,
            iters,
            ratio: -1.0,
            ..Default::default()
        }
    }

    /// Notes connection `ci`'s residual `r` against its tolerance `tol`; true when within.
    #[inline]
    pub fn check(&mut self, ci: usize, r: f64, tol: f64) -> bool {
        let ok = r.abs() <= tol; // false for NaN
        let ratio = match (ok, r.is_nan()) {
            (_, true) => f64::INFINITY,
            (true, _) if r == 0.0 => 0.0,
            _ => r.abs() / tol,
        };
        if ratio > self.ratio {
            (self.worst, self.residual, self.tolerance, self.ratio) = (ci, r.abs(), tol, ratio);
        }
        self.converged &= ok;
        ok
    }
}

impl<S: CoSimSlave> Master<S> {
    /// One attempt at the step `iv` by the iterative schemes.
    pub(super) fn iterate(&mut self, iv: &Interval) -> Result<Attempt> {
        let mut it = self
            .iteration
            .take()
            .ok_or_else(|| Error::Msg("iterate: no iteration state".into()))?;
        let r = self.iterate_with(&mut it, iv);
        self.source = Source::Predicted;
        self.iteration = Some(it);
        r
    }

    fn iterate_with(&mut self, it: &mut Iteration, iv: &Interval) -> Result<Attempt> {
        let (rtol, max_iter) = (self.opts.iteration.rtol, self.opts.iteration.max_iter);
        let h = iv.tn - iv.t;
        it.accel.begin_step();
        for (k, &ci) in it.unknowns.iter().enumerate() {
            it.x[k] = self.history.extrapolation(ci).value(h);
            it.w[k] = self.scales.weight(ci, rtol, it.x[k]);
        }
        it.accel.predict(&mut it.x, h, self.opts.extrapolation);
        self.source = Source::Guess;
        let mut last = Attempt::default();
        for n in 1..=max_iter {
            if n > 1 {
                self.restore()?;
            }
            for (k, &ci) in it.unknowns.iter().enumerate() {
                self.guess[ci] = it.x[k];
            }
            self.advance(iv)?;
            last = Attempt::start(n);
            for (k, &ci) in it.unknowns.iter().enumerate() {
                it.hx[k] = self.plan.source_value(ci);
                let tol = self.scales.threshold(ci, rtol, it.hx[k]);
                last.check(ci, it.hx[k] - it.x[k], tol);
            }
            if last.converged {
                it.accel.end_step(&it.hx, h);
                break;
            }
            if n < max_iter {
                it.accel.next(&mut it.x, &it.hx, &it.w);
            }
        }
        Ok(last)
    }

    /// The error for an attempt that did not converge.
    pub(super) fn not_converged(&self, iv: &Interval, a: &Attempt) -> Error {
        Error::Solver(format!(
            "{} coupling did not converge in {} iteration(s) on the macro step {:.9} -> {:.9} s: \
             connection {} is off by {:.3e} (tolerance {:.3e}); raise the maximum iterations, \
             loosen the tolerance or shorten the macro step",
            self.opts.coupling.name(),
            a.iters,
            iv.t,
            iv.tn,
            self.topo.names[a.worst],
            a.residual,
            a.tolerance
        ))
    }
}
