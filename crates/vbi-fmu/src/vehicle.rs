//! The Vehicle FMU: the sprung mass of [`vbi_physics::VehicleParams`] moving at constant speed,
//! driven by the bridge's contact deflection (`contact.w`, `contact.v`), exact body step.

use crate::model::{check_order, not_input, take, unknown_vr, InputPoly, Model, ModelSnapshot};
use crate::variables::{Table, Variable};
use vbi_core::{check_finite, check_non_negative, check_positive, Error, Result};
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
    Variable::param("M", VR_MASS, "kg", 17_000.0, "Sprung mass"),
    Variable::param("k", VR_K, "N/m", 2762.95e3, "Suspension stiffness"),
    Variable::param("c", VR_C, "N.s/m", 20.762e3, "Suspension damping"),
    Variable::param("v", VR_SPEED, "m/s", DEFAULT_SPEED, "Vehicle speed (>= 0)"),
    Variable::param("x0", VR_X0, "m", 0.0, "Contact position at t = 0"),
    Variable::param("g", VR_G, "m/s2", 9.81, "Gravity"),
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

/// The Vehicle FMU model.
pub struct VehicleFmu {
    params: VehicleParams,
    speed: f64,
    x0: f64,
    g: f64,
    stepper: VehicleStepper,
    u: f64,
    ud: f64,
    w: InputPoly,
    v: InputPoly,
    t: f64,
}

impl Default for VehicleFmu {
    fn default() -> Self {
        Self::new()
    }
}

impl VehicleFmu {
    pub fn new() -> Self {
        let params = VehicleParams::default();
        VehicleFmu {
            stepper: VehicleStepper::new(&params),
            params,
            speed: DEFAULT_SPEED,
            x0: 0.0,
            g: 9.81,
            u: 0.0,
            ud: 0.0,
            w: InputPoly::new(0.0),
            v: InputPoly::new(0.0),
            t: 0.0,
        }
    }

    /// Body acceleration and its next two time derivatives, with the inputs' own derivatives
    /// (zero when none were set: the FMU then holds them over the step).
    fn body_derivatives(&self) -> [f64; 3] {
        let p = &self.params;
        let (m, c, k) = (p.mass, p.damping, p.stiffness);
        let a = p.acceleration(self.u, self.ud, self.w.value, self.v.value);
        let j = -(c * (a - self.v.d1_or0()) + k * (self.ud - self.w.d1_or0())) / m;
        let s = -(c * (j - self.v.d2_or0()) + k * (a - self.w.d2_or0())) / m;
        [a, j, s]
    }
}

impl Model for VehicleFmu {
    fn table(&self) -> Table {
        Table(VARIABLES)
    }
    fn time(&self) -> f64 {
        self.t
    }
    fn set_time(&mut self, t: f64) {
        self.t = t;
    }

    #[inline]
    fn get_real(&self, vr: u32) -> Result<f64> {
        let p = &self.params;
        Ok(match vr {
            VR_MASS => p.mass,
            VR_K => p.stiffness,
            VR_C => p.damping,
            VR_SPEED => self.speed,
            VR_X0 => self.x0,
            VR_G => self.g,
            VR_W => self.w.value,
            VR_V => self.v.value,
            VR_F => p.contact_force(self.g, self.u, self.ud, self.w.value, self.v.value),
            VR_X => self.x0 + self.speed * self.t,
            VR_VX => self.speed,
            VR_U => self.u,
            VR_UD => self.ud,
            VR_A => p.acceleration(self.u, self.ud, self.w.value, self.v.value),
            _ => return Err(unknown_vr(vr)),
        })
    }

    #[inline]
    fn check_real(&self, vr: u32, v: f64) -> Result<()> {
        match vr {
            VR_MASS => check_positive("M", v),
            VR_K => check_positive("k", v),
            VR_C => check_non_negative("c", v),
            VR_SPEED => check_non_negative("v", v),
            VR_X0 => check_finite("x0", v),
            VR_G => check_non_negative("g", v),
            VR_W | VR_V => Ok(()),
            _ => Err(unknown_vr(vr)),
        }
    }

    #[inline]
    fn set_real(&mut self, vr: u32, v: f64) -> Result<()> {
        self.check_real(vr, v)?;
        match vr {
            VR_MASS => self.params.mass = v,
            VR_K => self.params.stiffness = v,
            VR_C => self.params.damping = v,
            VR_SPEED => self.speed = v,
            VR_X0 => self.x0 = v,
            VR_G => self.g = v,
            VR_W => self.w.set(v),
            VR_V => self.v.set(v),
            _ => return Err(unknown_vr(vr)),
        }
        if matches!(vr, VR_MASS | VR_K | VR_C) {
            self.stepper = VehicleStepper::new(&self.params);
        }
        Ok(())
    }

    #[inline]
    fn set_inputs(&mut self, vrs: &[u32], vals: &[f64]) -> Result<()> {
        for (&vr, &v) in vrs.iter().zip(vals) {
            match vr {
                VR_W => self.w.set(v),
                VR_V => self.v.set(v),
                _ => return Err(not_input(vr)),
            }
        }
        Ok(())
    }

    #[inline]
    fn set_input_derivative(&mut self, vr: u32, order: i32, v: f64) -> Result<()> {
        match vr {
            VR_W => self.w.set_derivative(order, v),
            VR_V => self.v.set_derivative(order, v),
            _ => Err(Error::Fmi(format!(
                "value reference {vr} is not a Real input"
            ))),
        }
    }

    fn output_derivative(&self, vr: u32, order: i32) -> Result<f64> {
        check_order(order)?;
        let k = order as usize;
        let [a, j, s] = self.body_derivatives();
        let m = self.params.mass;
        Ok(match (vr, k) {
            // F = M g − M ü.
            (VR_F, 1) => -m * j,
            (VR_F, _) => -m * s,
            (VR_X, 1) => self.speed,
            (VR_X, _) => 0.0,
            (VR_VX, _) => 0.0,
            (VR_U, 1) => self.ud,
            (VR_U, _) => a,
            (VR_UD, 1) => a,
            (VR_UD, _) => j,
            (VR_A, 1) => j,
            (VR_A, _) => s,
            _ => {
                return Err(Error::Fmi(format!(
                    "value reference {vr} is not a Real output"
                )))
            }
        })
    }

    fn do_step(&mut self, h: f64) -> Result<()> {
        let (w, v) = (self.w, self.v);
        self.stepper
            .advance(&mut self.u, &mut self.ud, h, |tau| (w.at(tau), v.at(tau)));
        self.w.advance(h);
        self.v.advance(h);
        self.t += h;
        if !(self.u.is_finite() && self.ud.is_finite()) {
            return Err(Error::Solver("vehicle state became non-finite".into()));
        }
        Ok(())
    }

    fn snapshot(&self) -> ModelSnapshot {
        let p = &self.params;
        let mut reals = vec![
            self.t,
            p.mass,
            p.stiffness,
            p.damping,
            self.speed,
            self.x0,
            self.g,
            self.u,
            self.ud,
        ];
        self.w.pack(&mut reals);
        self.v.pack(&mut reals);
        ModelSnapshot {
            reals,
            ints: vec![],
        }
    }

    fn restore(&mut self, s: &ModelSnapshot) -> Result<()> {
        let mut pos = 0;
        let h = take(&s.reals, &mut pos, 9)?;
        let w = InputPoly::unpack(take(&s.reals, &mut pos, InputPoly::PACKED)?)?;
        let v = InputPoly::unpack(take(&s.reals, &mut pos, InputPoly::PACKED)?)?;
        if pos != s.reals.len() || !s.ints.is_empty() || h.iter().any(|x| !x.is_finite()) {
            return Err(Error::Fmi("FMU state does not fit the Vehicle".into()));
        }
        let mut fresh = VehicleFmu::new();
        for (vr, val) in [
            (VR_MASS, h[1]),
            (VR_K, h[2]),
            (VR_C, h[3]),
            (VR_SPEED, h[4]),
            (VR_X0, h[5]),
            (VR_G, h[6]),
        ] {
            fresh.set_real(vr, val)?;
        }
        fresh.t = h[0];
        fresh.u = h[7];
        fresh.ud = h[8];
        fresh.w = w;
        fresh.v = v;
        *self = fresh;
        Ok(())
    }

    fn reset(&mut self) {
        *self = VehicleFmu::new();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
