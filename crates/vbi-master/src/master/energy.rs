//! The energy residual at each power bond (an effort connection and the flow connection back),
//! and the optional NEPCE-style correction.
//!
//! Over a macro step of length H, the effort's destination (a bridge taking a force) receives the
//! effort it was sent, e(τ), and moves with its own flow output f_out; the effort's source (a
//! vehicle) pushes with its own effort output e_out against the flow it was sent, f(τ). By the
//! trapezoidal rule on the step's end points,
//!
//! ```text
//! E_in  = H/2 (e(0) f_out(t_k) + e(H) f_out(t_k+1))     (taken by the effort's destination)
//! E_out = H/2 (e_out(t_k) f(0) + e_out(t_k+1) f(H))     (given by the effort's source)
//! ```
//!
//! and the residual E_in − E_out, summed over the run, is the energy the coupling created (> 0) or
//! destroyed. It vanishes for a monolithic solution and shrinks with the coupling error.
//!
//! NEPCE (nearly energy-preserving coupling element, Benedikt, Watzenig & Hofer 2013): the
//! residual ΔE accumulated so far is taken back in the next step by an effort offset
//! c = −ΔE / (H f̄) with f̄ the newest flow output, limited to a tenth of the effort's scale (what
//! the limit leaves stays in ΔE for later steps). The offset's own energy shows in the next
//! residual, so the correction corrects itself.

use super::PowerBond;

/// The energy balance of one power bond over a run.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BondEnergy {
    /// The links (effort, flow).
    pub bond: (usize, usize),
    /// Σ (E_in − E_out), J.
    pub residual: f64,
    /// Σ |E_out|: the energy moved through the bond, J (a scale for the residual).
    pub transferred: f64,
    /// Σ E_out: the net work of the effort's source on its destination, J.
    pub work: f64,
}

#[derive(Clone, Debug)]
pub(super) struct Energy {
    bonds: Vec<PowerBond>,
    sums: Vec<BondEnergy>,
    /// The residual still to be taken back (NEPCE): the sum so far.
    last: Vec<f64>,
    nepce: bool,
}

impl Energy {
    pub fn new(bonds: &[PowerBond], nepce: bool) -> Self {
        Energy {
            bonds: bonds.to_vec(),
            sums: bonds
                .iter()
                .map(|b| BondEnergy {
                    bond: (b.effort, b.flow),
                    ..Default::default()
                })
                .collect(),
            last: vec![0.0; bonds.len()],
            nepce,
        }
    }

    pub fn is_empty(&self) -> bool {
        self.bonds.is_empty()
    }

    pub fn report(&self) -> &[BondEnergy] {
        &self.sums
    }

    /// Accounts an accepted step of length `h`: `ends(ci)` is, for connection ci, its source's
    /// value at the two ends of the step and the value its input polynomial delivered at the
    /// two ends, `(before, after, sent(0), sent(h))`.
    #[inline]
    pub fn account(&mut self, h: f64, ends: impl Fn(usize) -> [f64; 4]) {
        for ((b, s), last) in self.bonds.iter().zip(&mut self.sums).zip(&mut self.last) {
            let ([eb, ea, e0, eh], [fb, fa, f0, fh]) = (ends(b.effort), ends(b.flow));
            let e_in = 0.5 * h * (e0 * fb + eh * fa);
            let e_out = 0.5 * h * (eb * f0 + ea * fh);
            s.residual += e_in - e_out;
            s.transferred += e_out.abs();
            s.work += e_out;
            *last = s.residual;
        }
    }

    /// NEPCE: the offset for the effort of connection `ci` over the next step of length `h`,
    /// given the newest flow output `flow(ci_flow)` and the effort's scale.
    #[inline]
    pub fn correction(&self, ci: usize, h: f64, flow: impl Fn(usize) -> f64, scale: f64) -> f64 {
        if !self.nepce {
            return 0.0;
        }
        let mut c = 0.0;
        for (k, b) in self.bonds.iter().enumerate() {
            if b.effort != ci {
                continue;
            }
            let v = flow(b.flow);
            let cap = 0.1 * scale;
            if v != 0.0 && h > 0.0 {
                c += (-self.last[k] / (h * v)).clamp(-cap, cap);
            }
        }
        c
    }

    /// True when connection `ci` is some bond's effort and the correction is on.
    pub fn corrects(&self, ci: usize) -> bool {
        self.nepce && self.bonds.iter().any(|b| b.effort == ci)
    }
}
