//! Test problems with exact solutions, shared by the solver tests.

#![allow(dead_code)]

use vbi_solvers::{Error, OdeProblem, Result, SecondOrderProblem};

/// Observed order from the errors at step h and h/2.
pub fn order(e_h: f64, e_h2: f64) -> f64 {
    (e_h / e_h2).log2()
}

/// Dahlquist's test equation y' = λ y, y(0) = 1: y = e^{λt}.
pub struct Dahlquist {
    pub lambda: f64,
}

impl OdeProblem for Dahlquist {
    fn dim(&self) -> usize {
        1
    }
    fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) {
        dy[0] = self.lambda * y[0];
    }
}

/// Dahlquist with complex λ = a + i b, as the real system (x, y)' = [[a, −b], [b, a]] (x, y):
/// from (1, 0), x + i y = e^{λt}.
pub struct ComplexDahlquist {
    pub a: f64,
    pub b: f64,
}

impl ComplexDahlquist {
    pub fn exact(&self, t: f64) -> [f64; 2] {
        let r = (self.a * t).exp();
        [r * (self.b * t).cos(), r * (self.b * t).sin()]
    }
}

impl OdeProblem for ComplexDahlquist {
    fn dim(&self) -> usize {
        2
    }
    fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) {
        dy[0] = self.a * y[0] - self.b * y[1];
        dy[1] = self.b * y[0] + self.a * y[1];
    }
}

/// The damped harmonic oscillator x'' + 2ζω x' + ω² x = 0 as y = (x, x'), from (1, 0), ζ < 1.
pub struct Oscillator {
    pub omega: f64,
    pub zeta: f64,
}

impl Oscillator {
    /// (x, x') at t.
    pub fn exact(&self, t: f64) -> [f64; 2] {
        let (w, z) = (self.omega, self.zeta);
        let wd = w * (1.0 - z * z).sqrt();
        let s = z * w / wd;
        let e = (-z * w * t).exp();
        let (sn, cs) = (wd * t).sin_cos();
        let x = e * (cs + s * sn);
        let v = -e * w * w / wd * sn;
        [x, v]
    }
}

impl OdeProblem for Oscillator {
    fn dim(&self) -> usize {
        2
    }
    fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) {
        dy[0] = y[1];
        dy[1] = -2.0 * self.zeta * self.omega * y[1] - self.omega * self.omega * y[0];
    }
}

/// A non-autonomous problem: y' = y cos t, y(0) = 1, so y = e^{sin t}.
pub struct CosGrowth;

impl OdeProblem for CosGrowth {
    fn dim(&self) -> usize {
        1
    }
    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) {
        dy[0] = y[0] * t.cos();
    }
}

/// y' = 0 before `tb`, 1 from `tb` on; y(0) = 0, so y = max(0, t − tb). Declares `tb` as a
/// breakpoint when `declared`.
pub struct Switch {
    pub tb: f64,
    pub declared: bool,
}

impl OdeProblem for Switch {
    fn dim(&self) -> usize {
        1
    }
    fn rhs(&self, t: f64, _y: &[f64], dy: &mut [f64]) {
        dy[0] = if t < self.tb { 0.0 } else { 1.0 };
    }
    fn breakpoints(&self) -> Vec<f64> {
        if self.declared {
            vec![self.tb]
        } else {
            Vec::new()
        }
    }
}

/// A one-DOF m ü + c u̇ + k u = p(t), with p(t) = `p0` from `tb` on (0 before), breakpoint `tb`
/// when `declared`.
pub struct Sdof {
    pub m: f64,
    pub c: f64,
    pub k: f64,
    pub p0: f64,
    pub tb: f64,
    pub declared: bool,
}

impl Sdof {
    /// The free oscillator m = 1, k = ω², c = 2ζω (no load).
    pub fn free(omega: f64, zeta: f64) -> Self {
        Sdof {
            m: 1.0,
            c: 2.0 * zeta * omega,
            k: omega * omega,
            p0: 0.0,
            tb: f64::INFINITY,
            declared: false,
        }
    }
}

impl SecondOrderProblem for Sdof {
    fn dim(&self) -> usize {
        1
    }
    fn mass_mul(&self, _t: f64, x: &[f64], out: &mut [f64]) {
        out[0] = self.m * x[0];
    }
    fn damping_mul(&self, _t: f64, x: &[f64], out: &mut [f64]) {
        out[0] = self.c * x[0];
    }
    fn stiffness_mul(&self, _t: f64, x: &[f64], out: &mut [f64]) {
        out[0] = self.k * x[0];
    }
    fn load(&self, t: f64, out: &mut [f64]) {
        out[0] = if t < self.tb { 0.0 } else { self.p0 };
    }
    fn solve_combination(
        &mut self,
        _t: f64,
        a: f64,
        b: f64,
        c: f64,
        rhs: &[f64],
        x: &mut [f64],
    ) -> Result<()> {
        let d = a * self.m + b * self.c + c * self.k;
        if d == 0.0 {
            return Err(Error::Solver("singular".into()));
        }
        x[0] = rhs[0] / d;
        Ok(())
    }
    fn breakpoints(&self) -> Vec<f64> {
        if self.declared {
            vec![self.tb]
        } else {
            Vec::new()
        }
    }
}

/// A small deterministic generator (SplitMix64) for random test matrices.
pub struct Rng(pub u64);

impl Rng {
    pub fn next_f64(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }
    /// Uniform in [−1, 1).
    pub fn sym(&mut self) -> f64 {
        2.0 * self.next_f64() - 1.0
    }
}
