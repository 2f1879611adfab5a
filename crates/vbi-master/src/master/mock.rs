//! In-process co-simulation slaves for testing and benchmarking the master without FMUs: two masses
//! coupled by a spring–damper, with a known monolithic solution ([`TwoMass`]).
//!
//! Mass A (`a`): m1 ẍ1 = −k1 x1 − c1 ẋ1 + f, input `f`, outputs `x`, `v`.
//! Mass B (`b`): m2 ẍ2 = −f + F0 sin(Ω t), inputs `x_in`, `v_in` (A's motion), outputs
//! `f` = kc (x2 − x_in) + cc (ẋ2 − v_in) (direct feedthrough, like the Vehicle's contact force) and `x`.
//! Each slave integrates its own state with fine RK4 sub-steps over the input polynomial
//! u0 + u1 τ + u2 τ²/2 (set by `set_real` and `set_real_input_derivatives`), so that coupling errors
//! dominate. Nothing here allocates after construction.

use crate::importer::Causality;
use crate::master::CoSimSlave;
use vbi_core::{Error, Result};

/// Parameters of the two-mass system.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TwoMass {
    pub m1: f64,
    pub k1: f64,
    pub c1: f64,
    pub m2: f64,
    pub kc: f64,
    pub cc: f64,
    pub f0: f64,
    pub omega: f64,
    /// Initial displacement of A.
    pub x1_0: f64,
}

impl Default for TwoMass {
    fn default() -> Self {
        TwoMass {
            m1: 1.0,
            k1: 40.0,
            c1: 0.4,
            m2: 0.5,
            kc: 20.0,
            cc: 0.2,
            f0: 10.0,
            omega: 3.0,
            x1_0: 0.0,
        }
    }
}

impl TwoMass {
    /// The two slaves, A then B, with internal RK4 step `h_int`.
    pub fn slaves(&self, h_int: f64) -> (MockSlave, MockSlave) {
        (
            MockSlave::new("a", Side::A, *self, h_int),
            MockSlave::new("b", Side::B, *self, h_int),
        )
    }
}

/// Which mass a [`MockSlave`] is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    A,
    B,
}

/// One mass as a co-simulation slave.
#[derive(Clone, Debug)]
pub struct MockSlave {
    name: &'static str,
    side: Side,
    p: TwoMass,
    h_int: f64,
    t: f64,
    x: f64,
    v: f64,
    /// Inputs: value, first and second derivative at the current communication point.
    inp: [[f64; 3]; 2],
    /// Refuse input derivatives (canInterpolateInputs = false).
    pub no_interpolation: bool,
    /// Steps taken.
    pub steps: usize,
}

fn poly(c: &[f64; 3], tau: f64) -> f64 {
    c[0] + c[1] * tau + 0.5 * c[2] * tau * tau
}

impl MockSlave {
    pub fn new(name: &'static str, side: Side, p: TwoMass, h_int: f64) -> Self {
        MockSlave {
            name,
            side,
            p,
            h_int,
            t: 0.0,
            x: if side == Side::A { p.x1_0 } else { 0.0 },
            v: 0.0,
            inp: [[0.0; 3]; 2],
            no_interpolation: false,
            steps: 0,
        }
    }

    fn accel(&self, t: f64, x: f64, v: f64, tau: f64) -> f64 {
        let p = &self.p;
        match self.side {
            Side::A => (-p.k1 * x - p.c1 * v + poly(&self.inp[0], tau)) / p.m1,
            Side::B => {
                let f = p.kc * (x - poly(&self.inp[0], tau)) + p.cc * (v - poly(&self.inp[1], tau));
                (-f + p.f0 * (p.omega * (t + tau)).sin()) / p.m2
            }
        }
    }

    fn output(&self, vr: u32) -> Result<f64> {
        let p = &self.p;
        match (self.side, vr) {
            (Side::A, 1) => Ok(self.x),
            (Side::A, 2) => Ok(self.v),
            (Side::B, 2) => Ok(p.kc * (self.x - self.inp[0][0]) + p.cc * (self.v - self.inp[1][0])),
            (Side::B, 3) => Ok(self.x),
            (_, 0) => Ok(self.inp[0][0]),
            (Side::B, 1) => Ok(self.inp[1][0]),
            _ => Err(Error::Fmi(format!(
                "{}: unknown value reference {vr}",
                self.name
            ))),
        }
    }

    fn input_slot(&self, vr: u32) -> Result<usize> {
        match (self.side, vr) {
            (_, 0) => Ok(0),
            (Side::B, 1) => Ok(1),
            _ => Err(Error::Fmi(format!("{}: {vr} is not an input", self.name))),
        }
    }
}

impl CoSimSlave for MockSlave {
    fn name(&self) -> &str {
        self.name
    }
    fn real_variable(&self, var: &str) -> Result<(u32, Causality)> {
        let r = match (self.side, var) {
            (Side::A, "f") => (0, Causality::Input),
            (Side::A, "x") => (1, Causality::Output),
            (Side::A, "v") => (2, Causality::Output),
            (Side::B, "x_in") => (0, Causality::Input),
            (Side::B, "v_in") => (1, Causality::Input),
            (Side::B, "f") => (2, Causality::Output),
            (Side::B, "x") => (3, Causality::Output),
            _ => return Err(Error::Fmi(format!("{} has no variable `{var}`", self.name))),
        };
        Ok(r)
    }
    fn can_interpolate_inputs(&self) -> bool {
        !self.no_interpolation
    }
    fn max_output_derivative_order(&self) -> u32 {
        0
    }
    fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Result<()> {
        for (&vr, &v) in vrs.iter().zip(values) {
            let s = self.input_slot(vr)?;
            self.inp[s] = [v, 0.0, 0.0];
        }
        Ok(())
    }
    fn get_real(&mut self, vrs: &[u32], values: &mut [f64]) -> Result<()> {
        for (&vr, out) in vrs.iter().zip(values.iter_mut()) {
            *out = self.output(vr)?;
        }
        Ok(())
    }
    fn set_real_input_derivatives(
        &mut self,
        vrs: &[u32],
        orders: &[i32],
        values: &[f64],
    ) -> Result<()> {
        if self.no_interpolation {
            return Err(Error::Fmi(format!(
                "{} cannot interpolate inputs",
                self.name
            )));
        }
        for ((&vr, &o), &v) in vrs.iter().zip(orders).zip(values) {
            let s = self.input_slot(vr)?;
            if !(1..=2).contains(&o) {
                return Err(Error::Fmi(format!("{}: derivative order {o}", self.name)));
            }
            self.inp[s][o as usize] = v;
        }
        Ok(())
    }
    fn get_real_output_derivatives(
        &mut self,
        _vrs: &[u32],
        _orders: &[i32],
        _values: &mut [f64],
    ) -> Result<()> {
        Err(Error::Fmi(format!(
            "{} has no output derivatives",
            self.name
        )))
    }
    fn output_dependencies(&self, vr: u32) -> Option<Vec<u32>> {
        match (self.side, vr) {
            (Side::B, 2) => Some(vec![0, 1]),
            _ => Some(vec![]),
        }
    }
    fn do_step(&mut self, t: f64, h: f64) -> Result<()> {
        if (t - self.t).abs() > 1e-9 * (1.0 + t.abs()) || h <= 0.0 {
            return Err(Error::Fmi(format!(
                "{}: do_step at t = {t}, h = {h}; slave time is {}",
                self.name, self.t
            )));
        }
        let n = (h / self.h_int).ceil().max(1.0) as usize;
        let hs = h / n as f64;
        let (mut x, mut v) = (self.x, self.v);
        for i in 0..n {
            let a = i as f64 * hs;
            let k1x = v;
            let k1v = self.accel(t, x, v, a);
            let k2x = v + 0.5 * hs * k1v;
            let k2v = self.accel(t, x + 0.5 * hs * k1x, v + 0.5 * hs * k1v, a + 0.5 * hs);
            let k3x = v + 0.5 * hs * k2v;
            let k3v = self.accel(t, x + 0.5 * hs * k2x, v + 0.5 * hs * k2v, a + 0.5 * hs);
            let k4x = v + hs * k3v;
            let k4v = self.accel(t, x + hs * k3x, v + hs * k3v, a + hs);
            x += hs / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x);
            v += hs / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
        }
        self.x = x;
        self.v = v;
        for c in self.inp.iter_mut() {
            *c = [poly(c, h), c[1] + c[2] * h, c[2]];
        }
        self.t = t + h;
        self.steps += 1;
        Ok(())
    }
}
