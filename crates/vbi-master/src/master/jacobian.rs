//! Interface-Jacobian coupling (after Kübler & Schiehlen 2000; Sadjina et al. 2017; the
//! sequential form of Schweizer et al.): the slaves' step-response sensitivities, chained over
//! the stepping order, in the linear interface problem of a macro step.
//!
//! The unknowns x are the end values (at t_{k+1}) of the connections whose destination cannot
//! see the source's new value within the pass, as in the iterative schemes: every connection
//! under Jacobi; under Gauss–Seidel only the *cut* connections, whose source steps after the
//! destination (the others are interpolated through the source's new value, read right after
//! its step). The inputs are interpolated (order p) through the past accepted values and x, so
//! they stay continuous at t_k. A sweep steps every component in order from x⁰ = E(t_{k+1})
//! (the explicit extrapolation, order p) and gives the residual r = H(x) − x of the unknowns,
//! H the sources' outputs at t_{k+1}; the first sweep is accepted when r is within tolerance.
//!
//! Each slave reports, through fmi2GetDirectionalDerivative, J_c = ∂y_c(t_{k+1})/∂u_c: how its
//! outputs at the end of the step respond to each input's value shifted by a constant over the
//! step (the convention of this project's FMUs; it includes the direct feedthrough). The total
//! derivative of a component's outputs with respect to the unknowns follows the stepping order
//! (forward chain rule): D_c = Σ_i J_c[:, i] e_i, where the input i's row e_i is the unit row of
//! its unknown (a cut connection) or the row D_src of its source's output (interpolated, the
//! source stepped earlier). With G the rows of D at the unknowns' sources,
//!
//! ```text
//! (I − G) δ = r,   x ← x + δ,
//! ```
//!
//! one dense system over the unknowns, solved by LU with partial pivoting; the slaves are
//! restored and step again. Under Jacobi G = L J, the coupling conditions of every connection.
//! J is the exact derivative for p = 0; for p ≥ 1 the unknowns move only the end of the
//! interpolated input (the step sees a fraction of a constant shift), so the first correction
//! is inexact. The inverse (I − G)⁻¹ is kept over the steps of the same length and corrected by
//! the secant pairs (δ, Δr) of the last corrections ([`super::secant`]: a multi-secant update
//! with the sensitivities as its prior), which learn what the constant-shift sensitivities miss:
//! on the wheel's linear contact, after a few steps, one correction lands within tolerance.
//! Adaptive runs move between the rungs of the clock's ladder; the prior of each length (inverse
//! and pairs) is kept for the [`RUNGS_KEPT`] lengths used last, so the sensitivities are asked
//! for once per length visited. They are asked for again (and the pairs of earlier steps
//! forgotten) at a length none is kept for, when a correction made the residual grow (a contact
//! that switched) or when a secant-corrected one did not halve it. Where a slave is not linear (a contact that opens)
//! the same quasi-Newton iteration reduces the residual that remains: the pairs of the step
//! itself are kept across a refresh, since the newest sensitivities see one side of the switch
//! only (a wheel in the air responds to nothing) and Newton on them alone can drift away. A step across a restart time is explicit (the step loop's rule), so the unknowns
//! are always end values.
//!
//! Sensitivities are asked for one input at a time (one fmi2GetDirectionalDerivative call each),
//! skipping an input no unknown reaches (a zero row e_i: under Gauss–Seidel the Bridge's contact
//! position, whose source responds to nothing) and, for an unknown's own input, one whose
//! source responds to none of its own inputs (a zero row in its Jacobian, e.g. a prescribed
//! position) when that connection's residual is within tolerance: the column would multiply a
//! shift that is zero to tolerance.

use super::implicit::Attempt;
use super::modifier::Modifier;
use super::secant::Secant;
use super::topology::Topology;
use super::{Algorithm, CoSimSlave, Interval, Master, Source};
use vbi_core::{Error, Result};

/// A secant pair whose residual change is below this many tolerances, or this fraction of the
/// unknown's weight (its scale), everywhere is left out: near round-off it would teach the noise.
const PAIR_MIN: f64 = 10.0;
const PAIR_MIN_REL: f64 = 1e-9;

/// A correction by the secant-corrected inverse that leaves more than this fraction of the
/// residual asks for the sensitivities again.
const STALL: f64 = 0.5;

/// Step lengths whose prior (the inverse and its secant pairs) is kept besides the current
/// one: four octaves of the adaptive clock's ladder (8 rungs per octave). The RailCar's
/// adaptive run (`--tol 1e-4`) visits 52 lengths over 15 octaves; keeping 8 / 16 / 32 / 64
/// priors it asks for 2448 / 1212 / 864 / 708 directional derivatives (8772 asking at every
/// change of length); the wheel, 17 lengths, 72 from 16 on.
const RUNGS_KEPT: usize = 32;

/// The priors of the step lengths visited last, least recently used first out: the inverse of
/// I − G made for a step length and the secant pairs that correct it. Switching swaps the
/// current prior with a kept one, so nothing allocates after [`Rungs::new`].
#[derive(Clone, Debug)]
struct Rungs {
    /// Per slot: its step length (None: empty), when it was last used, its prior.
    h: Vec<Option<f64>>,
    used: Vec<u64>,
    inv: Vec<Vec<f64>>,
    secant: Vec<Secant>,
    clock: u64,
}

impl Rungs {
    fn new(n: usize) -> Self {
        Rungs {
            h: vec![None; RUNGS_KEPT],
            used: vec![0; RUNGS_KEPT],
            inv: vec![vec![0.0; n * n]; RUNGS_KEPT],
            secant: vec![Secant::new(n); RUNGS_KEPT],
            clock: 0,
        }
    }

    /// The slot of step length `h`, if kept.
    fn find(&self, h: f64) -> Option<usize> {
        (self.h.iter()).position(|&x| matches!(x, Some(h0) if same_length(h, h0)))
    }

    /// The slot to take a new prior: an empty one, else the least recently used.
    fn free(&self) -> usize {
        (self.h.iter().position(Option::is_none))
            .or_else(|| (0..RUNGS_KEPT).min_by_key(|&i| self.used[i]))
            .unwrap_or(0)
    }

    /// Exchanges slot `i` with the prior (`inv`, `secant`) of step length `h` (None: nothing
    /// worth keeping).
    fn swap(&mut self, i: usize, h: Option<f64>, inv: &mut Vec<f64>, secant: &mut Secant) {
        self.clock += 1;
        std::mem::swap(&mut self.inv[i], inv);
        std::mem::swap(&mut self.secant[i], secant);
        self.h[i] = h;
        self.used[i] = self.clock;
    }
}

/// True when the step lengths `h` and `h0` are the same (to round-off: a rung of the ladder).
fn same_length(h: f64, h0: f64) -> bool {
    (h - h0).abs() <= 1e-9 * h0
}

#[derive(Clone, Debug)]
pub(super) struct InterfaceJacobian {
    /// The connections that are unknowns (see the module docs), and each connection's index
    /// among them (None: interpolated through its source's new value).
    unknowns: Vec<usize>,
    index: Vec<Option<usize>>,
    n: usize,
    /// Per component: ∂ exchanged outputs / ∂ connected inputs, column-major (n_out × n_in).
    j: Vec<Vec<f64>>,
    /// Per component: ∂ exchanged outputs / ∂ unknowns along the stepping order, row-major
    /// (n_out × n).
    d: Vec<Vec<f64>>,
    seed: Vec<Vec<f64>>,
    col: Vec<Vec<f64>>,
    /// The row e_i of the input being differentiated (scratch).
    e: Vec<f64>,
    done: Vec<bool>,
    /// I − G (row-major), factored in place; row permutation.
    a: Vec<f64>,
    piv: Vec<usize>,
    /// The unknowns' residuals and tolerances.
    r: Vec<f64>,
    tol: Vec<f64>,
    /// The Newton correction.
    delta: Vec<f64>,
    /// Per connection: its residual is within tolerance (unknowns only).
    small: Vec<bool>,
    /// (I − G)⁻¹ (row-major) of the last factorisation, the secant pairs that correct it, the
    /// unknowns' weights, the residual before the last correction, and scratch.
    inv: Vec<f64>,
    secant: Secant,
    wt: Vec<f64>,
    r_prev: Vec<f64>,
    y: Vec<f64>,
    z: Vec<f64>,
    /// The step length `inv` was made for, while it may be reused by the next step.
    valid: Option<f64>,
    /// The priors of other step lengths, kept for when the adaptive clock comes back to them.
    rungs: Rungs,
    /// The predictor: this step's extrapolated end values, corrected (adaptive runs) by the
    /// last converged step's correction of them.
    e0: Vec<f64>,
    modifier: Modifier,
}

impl InterfaceJacobian {
    pub fn new(topo: &Topology, algorithm: Algorithm) -> Self {
        let gs = algorithm == Algorithm::GaussSeidel;
        let unknowns: Vec<usize> = (0..topo.conns.len())
            .filter(|&ci| !(gs && topo.conns[ci].interp))
            .collect();
        let mut index = vec![None; topo.conns.len()];
        for (k, &ci) in unknowns.iter().enumerate() {
            index[ci] = Some(k);
        }
        let n = unknowns.len();
        let per = |f: &dyn Fn(usize, usize) -> usize| -> Vec<Vec<f64>> {
            (topo.ports.iter())
                .map(|p| vec![0.0; f(p.out_vrs.len(), p.in_vrs.len())])
                .collect()
        };
        InterfaceJacobian {
            unknowns,
            index,
            n,
            j: per(&|o, i| o * i),
            d: per(&|o, _| o * n),
            seed: per(&|_, i| i),
            col: per(&|o, _| o),
            e: vec![0.0; n],
            done: vec![false; topo.ports.len()],
            a: vec![0.0; n * n],
            piv: vec![0; n],
            r: vec![0.0; n],
            tol: vec![0.0; n],
            delta: vec![0.0; n],
            inv: vec![0.0; n * n],
            secant: Secant::new(n),
            wt: vec![1.0; n],
            r_prev: vec![0.0; n],
            y: vec![0.0; n],
            z: vec![0.0; n],
            small: vec![false; topo.conns.len()],
            valid: None,
            rungs: Rungs::new(n),
            e0: vec![0.0; n],
            modifier: Modifier::new(n),
        }
    }

    /// A rejected step (adaptive): the predictor's correction before it comes back.
    pub fn discard(&mut self) {
        self.modifier.discard();
    }

    /// A restart: the predictor's correction is forgotten.
    pub fn clear(&mut self) {
        self.modifier.clear();
    }

    /// The first iterate of a step of length `h`, order `p`, into `y`: the extrapolated end
    /// values `e0`, with `correct` plus the last converged step's correction scaled as the
    /// predictor's error, (h/h')^(p+1) (Hamming's modifier, as the iterative schemes').
    fn predict(&mut self, h: f64, p: usize, correct: bool) {
        self.y.copy_from_slice(&self.e0);
        if correct {
            self.modifier.begin();
        }
        self.modifier.predict(&mut self.y, h, p, correct);
    }

    /// The step of length `h` converged with the end values `z + r` (= H(x)).
    fn end_step(&mut self, h: f64) {
        let (z, r) = (&self.z, &self.r);
        self.modifier.end_step(|k| z[k] + r[k], h);
    }

    /// Makes the prior of step length `h` the current one, if one is kept (the current one
    /// goes to the kept ones); true when there is one, false when the sensitivities must be
    /// asked for.
    fn select(&mut self, h: f64) -> bool {
        if matches!(self.valid, Some(h0) if same_length(h, h0)) {
            return true;
        }
        let found = self.rungs.find(h);
        let slot = found.unwrap_or_else(|| self.rungs.free());
        (self.rungs).swap(slot, self.valid, &mut self.inv, &mut self.secant);
        self.valid = found.map(|_| h);
        if found.is_none() {
            self.secant.keep_newest(0);
        }
        found.is_some()
    }

    /// The prior of step length `h` (current or kept) is of no use any more (a step that did
    /// not converge with it).
    fn forget(&mut self, h: f64) {
        self.valid = None;
        if let Some(i) = self.rungs.find(h) {
            self.rungs.h[i] = None;
        }
    }

    /// True when output slot `o` of component `c` responds to none of the inputs asked for.
    fn row_zero(&self, topo: &Topology, c: usize, o: usize) -> bool {
        let n_out = topo.ports[c].out_vrs.len();
        (0..topo.ports[c].in_vrs.len()).all(|i| self.j[c][i * n_out + o] == 0.0)
    }

    /// The next component to differentiate: in stepping order, one whose inputs' sources are all
    /// known, else the first left (whose interpolated inputs' sources, stepped earlier, are).
    fn next(&self, topo: &Topology) -> Option<usize> {
        let left = || topo.order.iter().copied().filter(|&c| !self.done[c]);
        let ready =
            |c: usize| (topo.ports[c].in_conn.iter()).all(|&ci| self.done[topo.conns[ci].src]);
        left().find(|&c| ready(c)).or_else(|| left().next())
    }

    /// Input `ci`'s row e (into `self.e`): ∂ input / ∂ unknowns; false when no unknown reaches
    /// it, or (an unknown's own input) it may be skipped (see the module docs).
    fn input_row(&mut self, topo: &Topology, ci: usize) -> bool {
        let cn = topo.conns[ci];
        match self.index[ci] {
            Some(k) => {
                self.e.fill(0.0);
                self.e[k] = 1.0;
                let skip =
                    self.small[ci] && self.done[cn.src] && self.row_zero(topo, cn.src, cn.src_slot);
                !skip
            }
            None => {
                let n = self.n;
                let row = &self.d[cn.src][cn.src_slot * n..(cn.src_slot + 1) * n];
                self.e.copy_from_slice(row);
                self.e.iter().any(|&v| v != 0.0)
            }
        }
    }

    /// Asks every coupled slave for its step-response sensitivities and chains them over the
    /// stepping order (see the module docs); returns the number of directional derivatives
    /// asked for.
    pub fn evaluate<S: CoSimSlave>(&mut self, slaves: &mut [S], topo: &Topology) -> Result<usize> {
        self.done.fill(false);
        let (n, mut asked) = (self.n, 0);
        while let Some(c) = self.next(topo) {
            let port = &topo.ports[c];
            let n_out = port.out_vrs.len();
            self.d[c].fill(0.0);
            for i in 0..port.in_vrs.len() {
                let needed = self.input_row(topo, port.in_conn[i]);
                let col = &mut self.j[c][i * n_out..(i + 1) * n_out];
                if !needed || n_out == 0 {
                    col.fill(0.0);
                    continue;
                }
                self.seed[c].fill(0.0);
                self.seed[c][i] = 1.0;
                let s = &mut slaves[c];
                s.directional_derivative(
                    &port.out_vrs,
                    &port.in_vrs,
                    &self.seed[c],
                    &mut self.col[c],
                )?;
                col.copy_from_slice(&self.col[c]);
                asked += 1;
                for (o, &jo) in self.col[c].iter().enumerate() {
                    let row = &mut self.d[c][o * n..(o + 1) * n];
                    for (dk, &ek) in row.iter_mut().zip(&self.e) {
                        *dk += jo * ek;
                    }
                }
            }
            self.done[c] = true;
        }
        Ok(asked)
    }

    /// Assembles and factors I − G, and forms its inverse.
    pub fn factor(&mut self, topo: &Topology, t: f64) -> Result<()> {
        let n = self.n;
        self.a.fill(0.0);
        for (k, &ci) in self.unknowns.iter().enumerate() {
            let cn = topo.conns[ci];
            let g = &self.d[cn.src][cn.src_slot * n..(cn.src_slot + 1) * n];
            for (m, &gm) in g.iter().enumerate() {
                self.a[k * n + m] = -gm;
            }
            self.a[k * n + k] += 1.0;
        }
        lu(&mut self.a, &mut self.piv, n).map_err(|k| {
            Error::Solver(format!(
                "the interface Jacobian is singular at t = {t:.9} s (connection {})",
                topo.names[self.unknowns[k]]
            ))
        })?;
        // The inverse, column by column (n is the number of unknowns: a few).
        for j in 0..n {
            self.y.fill(0.0);
            self.y[j] = 1.0;
            lu_solve(&self.a, &self.piv, n, &self.y, &mut self.z);
            for i in 0..n {
                self.inv[i * n + j] = self.z[i];
            }
        }
        Ok(())
    }
    /// The correction δ for the residuals in `self.r`, into `self.delta`: the inverse of
    /// the last factorisation corrected by the secant pairs (the residual kept for the next pair).
    fn solve_into_delta(&mut self) {
        (self.secant).correct(&self.inv, &self.wt, &self.r, &mut self.delta);
        self.r_prev.copy_from_slice(&self.r);
    }

    /// The last correction changed the residual from `r_prev` to `r`: a secant pair, kept
    /// when the change stands out of round-off somewhere (at least [`PAIR_MIN`] tolerances and
    /// [`PAIR_MIN_REL`] of the unknown's weight).
    fn learn(&mut self) -> bool {
        let mut informative = false;
        for i in 0..self.n {
            self.y[i] = self.r_prev[i] - self.r[i];
            let floor = (PAIR_MIN * self.tol[i]).max(PAIR_MIN_REL * self.wt[i]);
            informative |= self.y[i].abs() >= floor;
        }
        if informative {
            self.secant.push(&self.y, &self.delta);
        }
        informative
    }
}

/// LU with partial pivoting of the n × n row-major `a`, in place; Err(k) at a zero pivot.
fn lu(a: &mut [f64], piv: &mut [usize], n: usize) -> std::result::Result<(), usize> {
    for k in 0..n {
        let p = (k..n)
            .max_by(|&i, &j| a[i * n + k].abs().total_cmp(&a[j * n + k].abs()))
            .unwrap_or(k);
        piv[k] = p;
        if !(a[p * n + k].abs() > 1e-300 && a[p * n + k].is_finite()) {
            return Err(k);
        }
        if p != k {
            for j in 0..n {
                a.swap(k * n + j, p * n + j);
            }
        }
        for i in k + 1..n {
            let f = a[i * n + k] / a[k * n + k];
            a[i * n + k] = f;
            for j in k + 1..n {
                a[i * n + j] -= f * a[k * n + j];
            }
        }
    }
    Ok(())
}

fn lu_solve(a: &[f64], piv: &[usize], n: usize, b: &[f64], x: &mut [f64]) {
    x.copy_from_slice(b);
    for k in 0..n {
        x.swap(k, piv[k]);
    }
    for k in 0..n {
        for i in k + 1..n {
            x[i] -= a[i * n + k] * x[k];
        }
    }
    for k in (0..n).rev() {
        for j in k + 1..n {
            x[k] -= a[k * n + j] * x[j];
        }
        x[k] /= a[k * n + k];
    }
}

impl<S: CoSimSlave> Master<S> {
    /// One attempt at the step `iv` by the interface-Jacobian scheme (see the module docs).
    pub(super) fn jacobian_step(&mut self, iv: &Interval) -> Result<Attempt> {
        let mut jac = self
            .jacobian
            .take()
            .ok_or_else(|| Error::Msg("jacobian_step: no Jacobian state".into()))?;
        let r = self.jacobian_with(&mut jac, iv);
        self.jacobian = Some(jac);
        r
    }

    fn jacobian_with(&mut self, jac: &mut InterfaceJacobian, iv: &Interval) -> Result<Attempt> {
        let (max_iter, h) = (self.opts.iteration.max_iter, iv.tn - iv.t);
        if iv.restart {
            return Err(Error::Msg(
                "jacobian_step: a step across a restart time is explicit".into(),
            ));
        }
        let rtol = self.opts.iteration.rtol;
        for (k, &ci) in jac.unknowns.iter().enumerate() {
            jac.e0[k] = self.history.extrapolation(ci).value(h);
        }
        // Adaptive steps are sized so that the plain predictor is off by about the tolerance of
        // the error estimate, ten times the iterations': the corrected predictor makes most
        // first sweeps converge (wheel, --tol 1e-4: 1.62 evaluations per step instead of 1.88;
        // seed 1.01 instead of 1.76). On a fixed grid the first sweep on the span misses the
        // tolerance either way, and the smaller first residual teaches the secant pairs less
        // (wheel, 2 ms: 1.32 evaluations per step with it, 1.25 without).
        jac.predict(h, self.opts.extrapolation, self.clock.is_some());
        for (k, &ci) in jac.unknowns.iter().enumerate() {
            self.guess[ci] = jac.y[k];
            jac.wt[k] = self.scales.weight(ci, rtol, self.guess[ci]);
        }
        self.source = Source::Guess;
        self.advance_reading(iv)?;
        let mut a = self.interface_residual(jac, iv, 1);
        // The inverse of the last step, corrected by the secant pairs, while the step length
        // stays: the sensitivities move little from step to step.
        let mut refresh = !jac.select(h);
        let mut fresh_pairs = 0;
        while !a.converged && a.iters < max_iter {
            if refresh {
                self.stats.derivatives += jac.evaluate(&mut self.slaves, &self.topo)?;
                jac.factor(&self.topo, iv.t)?;
                // The pairs of this step are of the map where it now is (across a switch of
                // the contact the new sensitivities see one side only); older ones go.
                jac.secant.keep_newest(fresh_pairs);
                fresh_pairs = 0;
                jac.valid = Some(h);
            }
            jac.solve_into_delta();
            for (&ci, d) in jac.unknowns.iter().zip(&jac.delta) {
                self.guess[ci] += d;
            }
            self.restore()?;
            self.advance_reading(iv)?;
            let ratio = a.residual / a.tolerance;
            a = self.interface_residual(jac, iv, a.iters + 1);
            // Refresh the sensitivities when the last correction made things worse (a contact
            // that switched) or, corrected by secant pairs, did not halve the residual (pairs
            // of another regime, or nearly dependent ones); else learn from it.
            let now = a.residual / a.tolerance;
            refresh = now > ratio || (now > STALL * ratio && !jac.secant.is_empty());
            if jac.learn() {
                fresh_pairs += 1;
            }
        }
        if !a.converged {
            jac.forget(h);
        } else {
            for (k, &ci) in jac.unknowns.iter().enumerate() {
                jac.z[k] = self.guess[ci];
            }
            jac.end_step(h);
        }
        self.source = Source::Predicted;
        if a.converged {
            self.plan.run(&mut self.slaves, false)?;
        }
        Ok(a)
    }

    /// Steps every component in order from its inputs (interpolated through the unknowns or,
    /// Gauss–Seidel, through the new values of the components stepped before it) and reads its
    /// exchanged outputs right after its step (before any input is set again).
    fn advance_reading(&mut self, iv: &Interval) -> Result<()> {
        for i in 0..self.step_order.len() {
            let c = self.step_order[i];
            self.step_component(c, iv)?;
            if !self.read_after_step[c] && !self.topo.ports[c].out_vrs.is_empty() {
                self.plan.read_outputs(c, &mut self.slaves[c])?;
            }
        }
        Ok(())
    }

    /// The residuals r_k = y_src(t_{k+1}) − u(t_{k+1}) of the unknowns for the step just
    /// taken, into `jac.r`, and their check against the tolerances.
    fn interface_residual(
        &self,
        jac: &mut InterfaceJacobian,
        iv: &Interval,
        iters: usize,
    ) -> Attempt {
        let (rtol, h) = (self.opts.iteration.rtol, iv.tn - iv.t);
        let mut a = Attempt::start(iters);
        for (k, &ci) in jac.unknowns.iter().enumerate() {
            let y = self.plan.source_value(ci);
            jac.r[k] = y - self.inputs.poly[ci].value(h);
            jac.tol[k] = self.scales.threshold(ci, rtol, y);
            jac.small[ci] = a.check(ci, jac.r[k], jac.tol[k]);
        }
        a
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lu_solves_a_pivoting_system() {
        let n = 3;
        let a0 = [0.0, 2.0, 1.0, 1.0, 1.0, 1.0, 4.0, -1.0, 3.0];
        let mut a = a0;
        let mut piv = [0; 3];
        lu(&mut a, &mut piv, n).unwrap();
        let b = [1.0, 2.0, 3.0];
        let mut x = [0.0; 3];
        lu_solve(&a, &piv, n, &b, &mut x);
        for i in 0..n {
            let ax: f64 = (0..n).map(|j| a0[i * n + j] * x[j]).sum();
            assert!((ax - b[i]).abs() < 1e-14, "{x:?}");
        }
        let mut s = [1.0, 2.0, 2.0, 4.0];
        assert_eq!(lu(&mut s, &mut [0; 2], 2), Err(1));
    }
}
