//! The Vehicle FMU: the sprung mass of [`vbi_physics::VehicleParams`] moving at constant speed,
//! driven by the bridge's contact deflection (`contact.w`, `contact.v`), exact body step: its
//! variable table and the glue over [`vbi_physics::VehicleStepper`].

use crate::adapter::{Ctx, Glue, Mask, Params, StepRecord, TableModel};
use crate::model::InputPoly;
use crate::variables::{Check, Table, Variable};
use vbi_core::{Error, Result};
use vbi_physics::{VehicleParams, VehicleStepper};

pub const VR_MASS: u32 = 0;
pub const VR_K: u32 = 1;
pub const VR_C: u32 = 2;
pub const VR_SPEED: u32 = 3;
pub const VR_X0: u32 = 4;
pub const VR_G: u32 = 5;
pub const VR_W: u32 = 10;
pub const VR_V: u32 = 11;
pub const VR_F: u32 = 20;
pub const VR_X: u32 = 21;
pub const VR_VX: u32 = 22;
pub const VR_U: u32 = 23;
pub const VR_UD: u32 = 24;
pub const VR_A: u32 = 25;

/// The seed's speed, 160 km/h in m/s.
pub const DEFAULT_SPEED: f64 = 160.0 / 3.6;

/// The Vehicle's variables (docs/design.md §2, plus `ud`).
pub static VARIABLES: &[Variable] = &[
    Variable::param("M", VR_MASS, "kg", 17_000.0, "Sprung mass").checked(Check::Positive),
    Variable::param("k", VR_K, "N/m", 2762.95e3, "Suspension stiffness").checked(Check::Positive),
    Variable::param("c", VR_C, "N.s/m", 20.762e3, "Suspension damping").checked(Check::NonNegative),
    Variable::param("v", VR_SPEED, "m/s", DEFAULT_SPEED, "Vehicle speed (>= 0)")
        .checked(Check::NonNegative),
    Variable::param("x0", VR_X0, "m", 0.0, "Contact position at t = 0"),
    Variable::param("g", VR_G, "m/s2", 9.81, "Gravity").checked(Check::NonNegative),
    Variable::input(
        "contact.w",
        VR_W,
        "m",
        0.0,
        "Track deflection under the contact, positive downward",
    ),
    Variable::input(
        "contact.v",
        VR_V,
        "m/s",
        0.0,
        "Total time derivative of the track deflection under the contact",
    ),
    Variable::output(
        "contact.F",
        VR_F,
        "N",
        "Force on the track, positive downward: M g + c (ud - contact.v) + k (u - contact.w)",
        &["contact.w", "contact.v"],
    ),
    Variable::output("contact.x", VR_X, "m", "Contact position x0 + v t", &[]),
    Variable::output("contact.vx", VR_VX, "m/s", "Contact speed v", &[]),
    Variable::output(
        "u",
        VR_U,
        "m",
        "Body displacement from static equilibrium, positive downward",
        &[],
    ),
    Variable::output("ud", VR_UD, "m/s", "Body velocity", &[]),
    Variable::output(
        "a",
        VR_A,
        "m/s2",
        "Body acceleration",
        &["contact.w", "contact.v"],
    ),
];

/// The Vehicle's physics glue: the body and its exact stepper.
pub struct VehicleGlue {
    params: VehicleParams,
    speed: f64,
    x0: f64,
    g: f64,
    stepper: VehicleStepper,
    u: f64,
    ud: f64,
}

impl Glue for VehicleGlue {
    const DIRECTIONAL_DERIVATIVES: bool = true;

    fn build(p: &Params) -> Result<Self> {
        let params = VehicleParams {
            mass: p.real(VR_MASS),
            stiffness: p.real(VR_K),
            damping: p.real(VR_C),
        };
        Ok(VehicleGlue {
            stepper: VehicleStepper::new(&params),
            params,
            speed: p.real(VR_SPEED),
            x0: p.real(VR_X0),
            g: p.real(VR_G),
            u: 0.0,
            ud: 0.0,
        })
    }

    /// `contact.F`, `contact.x`, `contact.vx`, `u`, `ud`, `a`.
    #[inline]
    fn outputs(&self, c: &Ctx, _stale: &Mask, out: &mut [f64]) {
        let (w, v) = (c.inputs[0].value, c.inputs[1].value);
        let p = &self.params;
        out.copy_from_slice(&[
            p.contact_force(self.g, self.u, self.ud, w, v),
            self.x0 + self.speed * c.t,
            self.speed,
            self.u,
            self.ud,
            p.acceleration(self.u, self.ud, w, v),
        ]);
    }

    /// Along the inputs' polynomials (zero derivatives when none were set): F = M g − M ü.
    fn output_derivatives(&self, c: &Ctx, out: &mut [[f64; 2]]) {
        let poly = |i: &InputPoly| [i.value, i.d1_or0(), i.d2_or0()];
        let (w, v) = (poly(&c.inputs[0]), poly(&c.inputs[1]));
        let [a, j, s] = self.params.body_derivatives(self.u, self.ud, w, v);
        let m = self.params.mass;
        out.copy_from_slice(&[
            [-m * j, -m * s],
            [self.speed, 0.0],
            [0.0, 0.0],
            [self.ud, a],
            [a, j],
            [j, s],
        ]);
    }

    fn step(&mut self, c: &Ctx, h: f64) -> Result<()> {
        let (w, v) = (c.inputs[0], c.inputs[1]);
        self.stepper
            .advance(&mut self.u, &mut self.ud, h, |tau| (w.at(tau), v.at(tau)))
    }

    fn state(&self, out: &mut Vec<f64>) {
        out.extend([self.u, self.ud]);
    }

    fn set_state(&mut self, s: &[f64]) -> Result<()> {
        match s {
            [u, ud] if u.is_finite() && ud.is_finite() => {
                (self.u, self.ud) = (*u, *ud);
                Ok(())
            }
            _ => Err(Error::Fmi("FMU state does not fit the Vehicle".into())),
        }
    }

    fn state_is_finite(&self) -> bool {
        self.u.is_finite() && self.ud.is_finite()
    }

    /// The body is linear: the step response to `contact.w`, `contact.v` shifted by (δw, δv)
    /// is the body's own exact step from rest under (δw, δv) (gravity is a constant load and
    /// drops out), its outputs those of the perturbation: δF = c (δu̇ − δv) + k (δu − δw),
    /// δa = −δF / M; the position and speed do not depend on the inputs.
    fn directional_derivative(
        &mut self,
        _c: &Ctx,
        last: Option<&StepRecord>,
        seed: &[f64],
        out: &mut [f64],
    ) -> Result<()> {
        let (dw, dv) = (seed[0], seed[1]);
        let (mut du, mut dud) = (0.0, 0.0);
        if let Some(l) = last {
            self.stepper.advance(&mut du, &mut dud, l.h, |_| (dw, dv))?;
        }
        let p = &self.params;
        let df = p.suspension_force(du, dud, dw, dv);
        out.copy_from_slice(&[df, 0.0, 0.0, du, dud, -df / p.mass]);
        Ok(())
    }
}

/// The Vehicle FMU model.
pub type VehicleFmu = TableModel<VehicleGlue>;

impl Default for TableModel<VehicleGlue> {
    fn default() -> Self {
        Self::new()
    }
}

impl TableModel<VehicleGlue> {
    /// A fresh Vehicle with the table's defaults (the seed's vehicle at 160 km/h).
    pub fn new() -> Self {
        TableModel::from_table(Table(VARIABLES)).expect("the default Vehicle is valid")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Model;

    #[test]
    fn rigid_track_keeps_equilibrium_and_force_is_mg() {
        let mut v = VehicleFmu::new();
        for _ in 0..100 {
            v.do_step(0.01).unwrap();
        }
        assert_eq!(v.get_real(VR_U).unwrap(), 0.0);
        assert!((v.get_real(VR_F).unwrap() - 17_000.0 * 9.81).abs() < 1e-9);
        assert!((v.get_real(VR_X).unwrap() - DEFAULT_SPEED).abs() < 1e-12);
    }

    #[test]
    fn output_derivatives_match_finite_differences() {
        let mut v = VehicleFmu::new();
        v.set_real(VR_W, 2e-3).unwrap();
        v.set_real(VR_V, 1e-2).unwrap();
        for _ in 0..10 {
            v.do_step(0.01).unwrap();
        }
        v.set_input_derivative(VR_W, 1, 1e-2).unwrap();
        v.set_input_derivative(VR_W, 2, -0.3).unwrap();
        v.set_input_derivative(VR_V, 1, -0.3).unwrap();
        v.set_input_derivative(VR_V, 2, 2.0).unwrap();
        let vrs = [VR_F, VR_X, VR_U, VR_UD, VR_A];
        let y0: Vec<f64> = vrs.iter().map(|&r| v.get_real(r).unwrap()).collect();
        let eval = |h: f64| -> Vec<f64> {
            let mut c = VehicleFmu::new();
            c.restore(&v.snapshot()).unwrap();
            c.do_step(h).unwrap();
            vrs.iter().map(|&r| c.get_real(r).unwrap()).collect()
        };
        let h = 1e-5;
        let (y1, y2, y3) = (eval(h), eval(2.0 * h), eval(3.0 * h));
        for i in 0..vrs.len() {
            let d1 = v.output_derivative(vrs[i], 1).unwrap();
            let d2 = v.output_derivative(vrs[i], 2).unwrap();
            let fd1 = (-3.0 * y0[i] + 4.0 * y1[i] - y2[i]) / (2.0 * h);
            let fd2 = (2.0 * y0[i] - 5.0 * y1[i] + 4.0 * y2[i] - y3[i]) / (h * h);
            // Round-off floor of the differences: a few ulps of the output over h (h²).
            let ulp = 50.0 * f64::EPSILON * y0[i].abs().max(1e-12);
            assert!(
                (fd1 - d1).abs() <= 1e-4 * d1.abs() + ulp / h,
                "vr {} {fd1} vs {d1}",
                vrs[i]
            );
            assert!(
                (fd2 - d2).abs() <= 1e-3 * d2.abs() + ulp / (h * h),
                "vr {} {fd2} vs {d2}",
                vrs[i]
            );
        }
    }

    #[test]
    fn bad_parameters_are_refused() {
        let v = VehicleFmu::new();
        assert!(v.check_real(VR_MASS, 0.0).is_err());
        assert!(v.check_real(VR_SPEED, -1.0).is_err());
        assert!(v.check_real(99, 1.0).is_err());
    }
}
