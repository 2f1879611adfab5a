//! In-process co-simulation slaves for testing and benchmarking the master without FMUs: two masses
//! coupled by a spring–damper, with a known monolithic solution ([`TwoMass`]).
//!
//! Mass A (`a`): m1 ẍ1 = −k1 x1 − c1 ẋ1 + f, input `f`, outputs `x`, `v`.
//! Mass B (`b`): m2 ẍ2 = −f + F0 sin(Ω t), inputs `x_in`, `v_in` (A's motion), outputs
//! `f` = P + kc (x2 − x_in) + cc (ẋ2 − v_in) (direct feedthrough, like the Vehicle's contact force)
//! and `x`; with `unilateral` the force is max(0, f) (a contact that can open, like a wheel).
//! Each slave integrates its own state with fine RK4 sub-steps over the input polynomial
//! u0 + u1 τ + u2 τ²/2 (set by `set_real` and `set_real_input_derivatives`), so that coupling errors
//! dominate. The slaves save and restore their state (`canGetAndSetFMUstate`) and give the
//! directional derivatives of their last step (forward mode through the same RK4 sub-steps, so
//! exact to round-off), as this project's FMUs do. Nothing here allocates after construction.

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
    /// Preload P of the coupling force.
    pub preload: f64,
    /// The coupling force cannot pull: f = max(0, P + kc (x2 − x_in) + cc (ẋ2 − v_in)).
    pub unilateral: bool,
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
            preload: 0.0,
            unilateral: false,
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

    /// The coupling force for the relative motion (dx, dv) = (x2 − x_in, ẋ2 − v_in).
    pub fn coupling_force(&self, dx: f64, dv: f64) -> f64 {
        let f = self.preload + self.kc * dx + self.cc * dv;
        if self.unilateral && f < 0.0 {
            0.0
        } else {
            f
        }
    }

    /// True when the coupling transmits force at (dx, dv) (always, unless unilateral and open).
    fn closed(&self, dx: f64, dv: f64) -> bool {
        !self.unilateral || self.preload + self.kc * dx + self.cc * dv >= 0.0
    }
}

/// Which mass a [`MockSlave`] is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    A,
    B,
}

/// Inputs: value, first and second derivative at the current communication point, per input.
type Polys = [[f64; 3]; 2];

/// Everything a saved state holds.
#[derive(Clone, Copy, Debug, PartialEq)]
struct State {
    t: f64,
    x: f64,
    v: f64,
    inp: Polys,
    /// The last step: start time, length, and the state and inputs at its start.
    last: Option<(f64, f64, f64, f64, Polys)>,
}

/// One mass as a co-simulation slave.
#[derive(Clone, Debug)]
pub struct MockSlave {
    name: &'static str,
    side: Side,
    p: TwoMass,
    h_int: f64,
    s: State,
    saved: Option<State>,
    /// Refuse input derivatives (canInterpolateInputs = false).
    pub no_interpolation: bool,
    /// Refuse fmi2Get/SetFMUstate (canGetAndSetFMUstate = false).
    pub no_state: bool,
    /// Refuse directional derivatives (providesDirectionalDerivative = false).
    pub no_derivatives: bool,
    /// Steps taken (fmi2DoStep calls), and all calls.
    pub steps: usize,
    pub calls: u64,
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
            s: State {
                t: 0.0,
                x: if side == Side::A { p.x1_0 } else { 0.0 },
                v: 0.0,
                inp: [[0.0; 3]; 2],
                last: None,
            },
            saved: None,
            no_interpolation: false,
            no_state: false,
            no_derivatives: false,
            steps: 0,
            calls: 0,
        }
    }

    /// Acceleration and (with a seed: constant input perturbations `d`) its tangent at the
    /// tangent state (dx, dv).
    fn accel(&self, inp: &Polys, t: f64, y: [f64; 4], tau: f64, d: &[f64; 2]) -> (f64, f64) {
        let p = &self.p;
        let [x, v, dx, dv] = y;
        match self.side {
            Side::A => (
                (-p.k1 * x - p.c1 * v + poly(&inp[0], tau)) / p.m1,
                (-p.k1 * dx - p.c1 * dv + d[0]) / p.m1,
            ),
            Side::B => {
                let (rx, rv) = (x - poly(&inp[0], tau), v - poly(&inp[1], tau));
                let f = p.coupling_force(rx, rv);
                let df = match p.closed(rx, rv) {
                    true => p.kc * (dx - d[0]) + p.cc * (dv - d[1]),
                    false => 0.0,
                };
                ((-f + p.f0 * (p.omega * (t + tau)).sin()) / p.m2, -df / p.m2)
            }
        }
    }

    /// RK4 sub-steps over [t, t + h] from (x, v), with the tangent (zero start) of the constant
    /// input perturbations `d`: returns (x, v, dx, dv) at the end.
    fn integrate(&self, t: f64, h: f64, x: f64, v: f64, inp: &Polys, d: &[f64; 2]) -> [f64; 4] {
        let n = (h / self.h_int).ceil().max(1.0) as usize;
        let hs = h / n as f64;
        let mut y = [x, v, 0.0, 0.0];
        let f = |y: [f64; 4], tau: f64| {
            let (a, da) = self.accel(inp, t, y, tau, d);
            [y[1], a, y[3], da]
        };
        let add = |y: [f64; 4], k: [f64; 4], s: f64| {
            [
                y[0] + s * k[0],
                y[1] + s * k[1],
                y[2] + s * k[2],
                y[3] + s * k[3],
            ]
        };
        for i in 0..n {
            let a = i as f64 * hs;
            let k1 = f(y, a);
            let k2 = f(add(y, k1, 0.5 * hs), a + 0.5 * hs);
            let k3 = f(add(y, k2, 0.5 * hs), a + 0.5 * hs);
            let k4 = f(add(y, k3, hs), a + hs);
            for j in 0..4 {
                y[j] += hs / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
            }
        }
        y
    }

    fn output(&self, vr: u32) -> Result<f64> {
        let (s, p) = (&self.s, &self.p);
        match (self.side, vr) {
            (Side::A, 1) => Ok(s.x),
            (Side::A, 2) => Ok(s.v),
            (Side::B, 2) => Ok(p.coupling_force(s.x - s.inp[0][0], s.v - s.inp[1][0])),
            (Side::B, 3) => Ok(s.x),
            (_, 0) => Ok(s.inp[0][0]),
            (Side::B, 1) => Ok(s.inp[1][0]),
            _ => Err(Error::Fmi(format!(
                "{}: unknown value reference {vr}",
                self.name
            ))),
        }
    }

    /// The derivative of output `vr` for the tangent (dx, dv) of the state and the input
    /// perturbations `d` at the current point.
    fn output_tangent(&self, vr: u32, dx: f64, dv: f64, d: &[f64; 2]) -> Result<f64> {
        let (s, p) = (&self.s, &self.p);
        match (self.side, vr) {
            (Side::A, 1) | (Side::B, 3) => Ok(dx),
            (Side::A, 2) => Ok(dv),
            (Side::B, 2) => Ok(match p.closed(s.x - s.inp[0][0], s.v - s.inp[1][0]) {
                true => p.kc * (dx - d[0]) + p.cc * (dv - d[1]),
                false => 0.0,
            }),
            _ => Err(Error::Fmi(format!("{}: {vr} is not an output", self.name))),
        }
    }

    fn input_slot(&self, vr: u32) -> Result<usize> {
        match (self.side, vr) {
            (_, 0) => Ok(0),
            (Side::B, 1) => Ok(1),
            _ => Err(Error::Fmi(format!("{}: {vr} is not an input", self.name))),
        }
    }

    /// The mock's time.
    pub fn time(&self) -> f64 {
        self.s.t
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
        self.calls += 1;
        for (&vr, &v) in vrs.iter().zip(values) {
            let s = self.input_slot(vr)?;
            self.s.inp[s] = [v, 0.0, 0.0];
        }
        Ok(())
    }
    fn get_real(&mut self, vrs: &[u32], values: &mut [f64]) -> Result<()> {
        self.calls += 1;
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
        self.calls += 1;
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
            self.s.inp[s][o as usize] = v;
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
        self.calls += 1;
        let s = self.s;
        if (t - s.t).abs() > 1e-9 * (1.0 + t.abs()) || h <= 0.0 {
            return Err(Error::Fmi(format!(
                "{}: do_step at t = {t}, h = {h}; slave time is {}",
                self.name, s.t
            )));
        }
        let y = self.integrate(t, h, s.x, s.v, &s.inp, &[0.0; 2]);
        let mut inp = s.inp;
        for c in inp.iter_mut() {
            *c = [poly(c, h), c[1] + c[2] * h, c[2]];
        }
        self.s = State {
            t: t + h,
            x: y[0],
            v: y[1],
            inp,
            last: Some((t, h, s.x, s.v, s.inp)),
        };
        self.steps += 1;
        Ok(())
    }
    fn can_save_state(&self) -> bool {
        !self.no_state
    }
    fn save_state(&mut self) -> Result<()> {
        self.calls += 1;
        if self.no_state {
            return Err(Error::Fmi(format!("{} cannot save its state", self.name)));
        }
        self.saved = Some(self.s);
        Ok(())
    }
    fn restore_state(&mut self) -> Result<()> {
        self.calls += 1;
        self.s = self
            .saved
            .ok_or_else(|| Error::Fmi(format!("{}: no saved state", self.name)))?;
        Ok(())
    }
    fn provides_directional_derivative(&self) -> bool {
        !self.no_derivatives
    }
    fn directional_derivative(
        &mut self,
        unknowns: &[u32],
        knowns: &[u32],
        dv_known: &[f64],
        dv_unknown: &mut [f64],
    ) -> Result<()> {
        self.calls += 1;
        if self.no_derivatives || knowns.len() != dv_known.len() {
            return Err(Error::Fmi(format!(
                "{}: bad directional derivative",
                self.name
            )));
        }
        let mut d = [0.0; 2];
        for (&vr, &dv) in knowns.iter().zip(dv_known) {
            d[self.input_slot(vr)?] += dv;
        }
        // Before any step: the direct feedthrough; after one: the step response.
        let (dx, dv) = match self.s.last {
            None => (0.0, 0.0),
            Some((t, h, x, v, inp)) => {
                let y = self.integrate(t, h, x, v, &inp, &d);
                (y[2], y[3])
            }
        };
        for (&vr, out) in unknowns.iter().zip(dv_unknown.iter_mut()) {
            *out = self.output_tangent(vr, dx, dv, &d)?;
        }
        Ok(())
    }
    fn call_counts(&self) -> (u64, u64) {
        (self.calls, self.steps as u64)
    }
}
