//! # vbi-solvers
//!
//! Time integrators, independent of any bridge: problem traits ([`OdeProblem`],
//! [`SecondOrderProblem`]) apart from the steppers ([`rk4`], [`dopri5`], [`newmark`]).
//!
//! All integrators sample their solution on a uniform output [`Grid`] whatever their internal steps,
//! and land exactly on the problem's breakpoints (times where the right-hand side is discontinuous,
//! e.g. a contact leaving the span), evaluating each segment's right-hand side from inside it.

// Numerical kernels index several arrays in lock-step; range loops read best there.
#![allow(clippy::needless_range_loop)]

pub mod banded;
pub mod dopri5;
pub mod newmark;
pub mod rk4;

pub use vbi_core::{Error, Grid, Result};

/// A first-order system y' = f(t, y).
pub trait OdeProblem {
    /// Number of state components.
    fn dim(&self) -> usize;
    /// Writes f(t, y) into `dy`.
    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]);
    /// Times where f is not smooth in t; integrators step exactly onto them.
    fn breakpoints(&self) -> Vec<f64> {
        Vec::new()
    }
}

/// A second-order system M(t) ü + C(t) u̇ + K(t) u = P(t) (matrices may be non-symmetric).
pub trait SecondOrderProblem {
    /// Number of degrees of freedom.
    fn dim(&self) -> usize;
    /// out = M(t) x.
    fn mass_mul(&self, t: f64, x: &[f64], out: &mut [f64]);
    /// out = C(t) x.
    fn damping_mul(&self, t: f64, x: &[f64], out: &mut [f64]);
    /// out = K(t) x.
    fn stiffness_mul(&self, t: f64, x: &[f64], out: &mut [f64]);
    /// out = P(t).
    fn load(&self, t: f64, out: &mut [f64]);
    /// Solves (a M(t) + b C(t) + c K(t)) x = rhs. Implementations may cache factorizations.
    fn solve_combination(
        &mut self,
        t: f64,
        a: f64,
        b: f64,
        c: f64,
        rhs: &[f64],
        x: &mut [f64],
    ) -> Result<()>;
    /// Times where the coefficients jump; integrators step exactly onto them.
    fn breakpoints(&self) -> Vec<f64> {
        Vec::new()
    }
}

/// An integration segment between breakpoints; stage times are kept strictly inside at its ends
/// that are breakpoints, so a discontinuous right-hand side is evaluated on the correct side.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Segment {
    pub a: f64,
    pub b: f64,
    pub a_is_break: bool,
    pub b_is_break: bool,
}

impl Segment {
    pub fn clamp(&self, t: f64) -> f64 {
        // Beyond the snapping tolerance of `segments`, so a snapped breakpoint is still on the far side.
        let d = 3e-9 * (1.0 + self.a.abs().max(self.b.abs()));
        let mut t = t;
        if self.a_is_break && t < self.a + d {
            t = self.a + d;
        }
        if self.b_is_break && t > self.b - d {
            t = self.b - d;
        }
        t
    }
}

/// Splits [t0, t1] at the breakpoints that fall inside. A breakpoint within a relative 1e-9 of an
/// end is snapped to it (no sliver segments), and that end is then marked as a breakpoint.
pub(crate) fn segments(t0: f64, t1: f64, breaks: &[f64]) -> Vec<Segment> {
    let tol = 1e-9 * (1.0 + t0.abs().max(t1.abs()));
    let near = |a: f64, b: f64| (a - b).abs() <= tol;
    let mut cuts: Vec<f64> = breaks
        .iter()
        .copied()
        .filter(|b| b.is_finite() && *b > t0 + tol && *b < t1 - tol)
        .collect();
    cuts.sort_by(f64::total_cmp);
    cuts.dedup();
    let mut out = Vec::with_capacity(cuts.len() + 1);
    let mut a = t0;
    let mut a_is_break = breaks.iter().any(|b| near(*b, t0));
    for c in cuts {
        out.push(Segment {
            a,
            b: c,
            a_is_break,
            b_is_break: true,
        });
        a = c;
        a_is_break = true;
    }
    out.push(Segment {
        a,
        b: t1,
        a_is_break,
        b_is_break: breaks.iter().any(|b| near(*b, t1)),
    });
    out
}
