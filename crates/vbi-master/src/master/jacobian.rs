//! Interface-Jacobian coupling (after Kübler & Schiehlen 2000; Sadjina et al. 2017): the slaves'
//! step-response sensitivities assembled into the linear interface problem of a macro step.
//!
//! A predictor step from the explicit extrapolation E (order p) gives each output at t_{k+1}, y⁰.
//! Each slave then reports, through fmi2GetDirectionalDerivative, J = ∂y(t_{k+1})/∂u: how its
//! outputs at the end of the step respond to each input's value shifted by a constant over the
//! step (the convention of this project's FMUs; it includes the direct feedthrough). With the
//! inputs E + δ the coupling conditions u_ci(t_{k+1}) = y_src(ci)(t_{k+1}) read, to first order,
//!
//! ```text
//! δ_ci − Σ_j J_src[o(ci), j] δ_(input j of src) = y⁰_src(ci) − E_ci(t_{k+1})     for every ci,
//! ```
//!
//! one dense system (I − L J) δ = r⁰ over the connections, solved by LU with partial pivoting. The
//! slaves are restored and step again. Inside a stretch between restart times the unknowns are
//! the end values x the inputs are interpolated through (order p, as in the iterative schemes:
//! x⁰ = E(t_{k+1}), x ← x + δ), so the inputs stay continuous at t_k and the converged step is
//! the iterative schemes' fixed point; J is then the exact derivative for p = 0 and, for p ≥ 1,
//! that of a constant shift where the interpolation moves only the end (close for the stiff
//! contacts this scheme is for, whose end values follow the end inputs quasi-statically), so
//! a linear step takes one or two corrections. Across a restart time (no interpolation) the
//! extrapolation itself is shifted, E + δ, for which J is exact. Where a slave is not linear (a contact that opens) the residual that remains is
//! reduced by quasi-Newton iterations: the inverse of the matrix corrected by Broyden's rank-one
//! updates from each correction's effect, the sensitivities asked for again from the newest step
//! when a correction did not reduce the residual.
//!
//! Sensitivities are asked for one input at a time (one fmi2GetDirectionalDerivative call each),
//! skipping an input whose connection's source responds to none of its own inputs (a zero row in
//! its Jacobian, e.g. a prescribed position) when that connection's residual is within tolerance:
//! the column would multiply a shift that is zero to tolerance.

use super::implicit::Attempt;
use super::topology::Topology;
use super::{CoSimSlave, Interval, Master, Source};
use vbi_core::{Error, Result};

#[derive(Clone, Debug)]
pub(super) struct InterfaceJacobian {
    n: usize,
    /// Per component: ∂ exchanged outputs / ∂ connected inputs, column-major (n_out × n_in).
    j: Vec<Vec<f64>>,
    seed: Vec<Vec<f64>>,
    col: Vec<Vec<f64>>,
    done: Vec<bool>,
    /// I − L J (row-major), factored in place; row permutation.
    a: Vec<f64>,
    piv: Vec<usize>,
    r: Vec<f64>,
    /// The Newton correction.
    delta: Vec<f64>,
    small: Vec<bool>,
    /// (I − L J)⁻¹ (row-major), updated by Broyden's rank-one corrections between refreshes,
    /// the residual before the last correction, and scratch.
    inv: Vec<f64>,
    r_prev: Vec<f64>,
    y: Vec<f64>,
    z: Vec<f64>,
    /// The step length and kind of unknowns (end values or shifts) `inv` was made for, while
    /// it may be reused by the next step.
    valid: Option<(f64, bool)>,
}

/// A correction that reduced the residual by less than this factor, with an inverse carried
/// over from an earlier step, asks for the sensitivities again.
const REUSE_MIN_REDUCTION: f64 = 0.1;

impl InterfaceJacobian {
    pub fn new(topo: &Topology) -> Self {
        let n = topo.conns.len();
        let per = |f: &dyn Fn(usize, usize) -> usize| -> Vec<Vec<f64>> {
            (topo.ports.iter())
                .map(|p| vec![0.0; f(p.out_vrs.len(), p.in_vrs.len())])
                .collect()
        };
        InterfaceJacobian {
            n,
            j: per(&|o, i| o * i),
            seed: per(&|_, i| i),
            col: per(&|o, _| o),
            done: vec![false; topo.ports.len()],
            a: vec![0.0; n * n],
            piv: vec![0; n],
            r: vec![0.0; n],
            delta: vec![0.0; n],
            inv: vec![0.0; n * n],
            r_prev: vec![0.0; n],
            y: vec![0.0; n],
            z: vec![0.0; n],
            small: vec![false; n],
            valid: None,
        }
    }

    /// True when the inverse of an earlier step fits a step of length `h` with these unknowns.
    fn reusable(&self, h: f64, by_end_values: bool) -> bool {
        matches!(self.valid, Some((h0, e)) if e == by_end_values && (h - h0).abs() <= 1e-9 * h0)
    }

    /// True when output slot `o` of component `c` responds to none of the inputs asked for.
    fn row_zero(&self, topo: &Topology, c: usize, o: usize) -> bool {
        let n_out = topo.ports[c].out_vrs.len();
        (0..topo.ports[c].in_vrs.len()).all(|i| self.j[c][i * n_out + o] == 0.0)
    }

    /// The next component to differentiate: in stepping order, one whose inputs' sources are all
    /// known, else the first left.
    fn next(&self, topo: &Topology) -> Option<usize> {
        let left = || topo.order.iter().copied().filter(|&c| !self.done[c]);
        let ready =
            |c: usize| (topo.ports[c].in_conn.iter()).all(|&ci| self.done[topo.conns[ci].src]);
        left().find(|&c| ready(c)).or_else(|| left().next())
    }

    /// Asks every coupled slave for its step-response sensitivities (see the module docs);
    /// returns the number of directional derivatives asked for.
    pub fn evaluate<S: CoSimSlave>(&mut self, slaves: &mut [S], topo: &Topology) -> Result<usize> {
        self.done.fill(false);
        let mut asked = 0;
        while let Some(c) = self.next(topo) {
            let port = &topo.ports[c];
            let n_out = port.out_vrs.len();
            for i in 0..port.in_vrs.len() {
                let cn = topo.conns[port.in_conn[i]];
                let skip = self.small[port.in_conn[i]]
                    && self.done[cn.src]
                    && self.row_zero(topo, cn.src, cn.src_slot);
                let col = &mut self.j[c][i * n_out..(i + 1) * n_out];
                if skip || n_out == 0 {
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
            }
            self.done[c] = true;
        }
        Ok(asked)
    }

    /// Assembles and factors I − L J.
    pub fn factor(&mut self, topo: &Topology, t: f64) -> Result<()> {
        let n = self.n;
        self.a.fill(0.0);
        for (ci, cn) in topo.conns.iter().enumerate() {
            self.a[ci * n + ci] = 1.0;
            let src = &topo.ports[cn.src];
            let n_out = src.out_vrs.len();
            for (i, &cj) in src.in_conn.iter().enumerate() {
                self.a[ci * n + cj] -= self.j[cn.src][i * n_out + cn.src_slot];
            }
        }
        lu(&mut self.a, &mut self.piv, n).map_err(|k| {
            Error::Solver(format!(
                "the interface Jacobian is singular at t = {t:.9} s (connection {})",
                topo.names[k]
            ))
        })?;
        // The inverse, column by column (n is the number of connections: a few).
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

    /// Broyden's ("good") rank-one update of the inverse after the correction `delta` changed
    /// the residual from `r_prev` to `r`: the secant condition inv (r_prev − r) = delta, so the
    /// next corrections learn what the constant-shift sensitivities miss (the interpolation
    /// through the end values moves the inputs inside the step by less than a shift).
    fn broyden(&mut self) {
        let n = self.n;
        for i in 0..n {
            self.y[i] = self.r_prev[i] - self.r[i];
        }
        // z = inv y; u = delta − z; w = deltaᵀ inv.
        for i in 0..n {
            self.z[i] = (0..n).map(|j| self.inv[i * n + j] * self.y[j]).sum();
        }
        let denom: f64 = (0..n).map(|i| self.delta[i] * self.z[i]).sum();
        if !(denom.abs() > 1e-300 && denom.is_finite()) {
            return;
        }
        for i in 0..n {
            self.z[i] = (self.delta[i] - self.z[i]) / denom;
        }
        for j in 0..n {
            self.y[j] = (0..n).map(|i| self.delta[i] * self.inv[i * n + j]).sum();
        }
        for i in 0..n {
            for j in 0..n {
                self.inv[i * n + j] += self.z[i] * self.y[j];
            }
        }
    }

    /// The correction δ = inv r for the residuals in `self.r`, into `self.delta` (the residual
    /// kept for the next Broyden update).
    fn solve_into_delta(&mut self) {
        let n = self.n;
        for i in 0..n {
            self.delta[i] = (0..n).map(|j| self.inv[i * n + j] * self.r[j]).sum();
        }
        self.r_prev.copy_from_slice(&self.r);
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
        // Inside a stretch the unknowns are the end values the inputs are interpolated through
        // (as the iterative schemes'): no jump at t_k. Across a restart (no interpolation
        // there) the extrapolation is shifted.
        let by_end_values = !iv.restart;
        self.shift.fill(0.0);
        if by_end_values {
            for ci in 0..jac.n {
                self.guess[ci] = self.history.extrapolation(ci).value(h);
            }
            self.source = Source::Guess;
        } else {
            self.source = Source::Predicted;
        }
        self.advance_reading(iv)?;
        let mut a = self.interface_residual(jac, iv, 1);
        // The inverse of the last step, corrected by Broyden's updates, while the step length
        // and kind of unknowns stay: the sensitivities move little from step to step.
        let mut refresh = !jac.reusable(h, by_end_values);
        let mut fresh = false;
        while !a.converged && a.iters < max_iter {
            if refresh {
                self.stats.derivatives += jac.evaluate(&mut self.slaves, &self.topo)?;
                jac.factor(&self.topo, iv.t)?;
                jac.valid = Some((h, by_end_values));
                fresh = true;
            }
            jac.solve_into_delta();
            let unknowns = match by_end_values {
                true => &mut self.guess,
                false => &mut self.shift,
            };
            for (s, d) in unknowns.iter_mut().zip(&jac.delta) {
                *s += d;
            }
            self.restore()?;
            self.advance_reading(iv)?;
            let ratio = a.residual / a.tolerance;
            a = self.interface_residual(jac, iv, a.iters + 1);
            // Refresh the sensitivities when the last correction made things worse (a contact
            // that switched) or, with an inverse carried over, did not reduce the residual
            // tenfold; else learn from it (Broyden).
            let now = a.residual / a.tolerance;
            refresh = now > ratio || (!fresh && now > REUSE_MIN_REDUCTION * ratio);
            if !refresh && !a.converged {
                jac.broyden();
            }
        }
        if !a.converged {
            jac.valid = None;
        }
        self.source = Source::Predicted;
        if a.converged {
            self.plan.run(&mut self.slaves, false)?;
        }
        Ok(a)
    }

    /// Steps every component in order from its (shifted) predictions and reads its exchanged
    /// outputs right after its step (before any input is set again).
    fn advance_reading(&mut self, iv: &Interval) -> Result<()> {
        for i in 0..self.step_order.len() {
            let c = self.step_order[i];
            self.step_component(c, iv)?;
            if !self.topo.ports[c].out_vrs.is_empty() {
                self.plan.read_outputs(c, &mut self.slaves[c])?;
            }
        }
        Ok(())
    }

    /// The coupling residuals r_ci = y_src(t_{k+1}) − u_ci(t_{k+1}) of the step just taken, into
    /// `jac.r`, and their check against the tolerances.
    fn interface_residual(
        &self,
        jac: &mut InterfaceJacobian,
        iv: &Interval,
        iters: usize,
    ) -> Attempt {
        let (rtol, h) = (self.opts.iteration.rtol, iv.tn - iv.t);
        let mut a = Attempt::start(iters);
        for ci in 0..jac.n {
            let y = self.plan.source_value(ci);
            jac.r[ci] = y - self.inputs.poly[ci].value(h);
            jac.small[ci] = a.check(ci, jac.r[ci], self.scales.threshold(ci, rtol, y));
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
