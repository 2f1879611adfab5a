//! The MovingForce FMU: a constant force P moving at constant speed v from x0 (no inputs).

use crate::model::{check_order, take, unknown_vr, Model, ModelSnapshot};
use crate::variables::{Table, Variable};
use vbi_core::{check_finite, check_non_negative, Error, Result};
use vbi_physics::{Motion, MovingForce};

pub const VR_P: u32 = 0;
pub const VR_SPEED: u32 = 1;
pub const VR_X0: u32 = 2;
pub const VR_F: u32 = 20;
pub const VR_X: u32 = 21;
pub const VR_VX: u32 = 22;

/// The seed's default force, P = M g = 17 000 kg × 9.81 m/s².
pub const DEFAULT_FORCE: f64 = 17_000.0 * 9.81;

/// The MovingForce's variables (docs/design.md §2).
pub static VARIABLES: &[Variable] = &[
    Variable::param(
        "P",
        VR_P,
        "N",
        DEFAULT_FORCE,
        "Force amplitude (default M g)",
    ),
    Variable::param(
        "v",
        VR_SPEED,
        "m/s",
        crate::vehicle::DEFAULT_SPEED,
        "Speed (>= 0)",
    ),
    Variable::param("x0", VR_X0, "m", 0.0, "Position at t = 0"),
    Variable::output("contact.F", VR_F, "N", "Force on the track, P", &[]),
    Variable::output("contact.x", VR_X, "m", "Position x0 + v t", &[]),
    Variable::output("contact.vx", VR_VX, "m/s", "Speed v", &[]),
];

/// The MovingForce FMU model.
pub struct MovingForceFmu {
    force: MovingForce,
    t: f64,
}

impl Default for MovingForceFmu {
    fn default() -> Self {
        Self::new()
    }
}

impl MovingForceFmu {
    pub fn new() -> Self {
        MovingForceFmu {
            force: MovingForce {
                force: DEFAULT_FORCE,
                motion: Motion {
                    speed: crate::vehicle::DEFAULT_SPEED,
                    x0: 0.0,
                },
            },
            t: 0.0,
        }
    }
}

impl Model for MovingForceFmu {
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
        let f = &self.force;
        Ok(match vr {
            VR_P | VR_F => f.force,
            VR_SPEED | VR_VX => f.motion.speed,
            VR_X0 => f.motion.x0,
            VR_X => f.motion.x(self.t),
            _ => return Err(unknown_vr(vr)),
        })
    }
    #[inline]
    fn check_real(&self, vr: u32, v: f64) -> Result<()> {
        match vr {
            VR_P => check_finite("P", v),
            VR_SPEED => check_non_negative("v", v),
            VR_X0 => check_finite("x0", v),
            _ => Err(unknown_vr(vr)),
        }
    }
    #[inline]
    fn set_real(&mut self, vr: u32, v: f64) -> Result<()> {
        self.check_real(vr, v)?;
        match vr {
            VR_P => self.force.force = v,
            VR_SPEED => self.force.motion.speed = v,
            _ => self.force.motion.x0 = v,
        }
        Ok(())
    }
    fn set_input_derivative(&mut self, vr: u32, _order: i32, _v: f64) -> Result<()> {
        Err(Error::Fmi(format!(
            "value reference {vr} is not a Real input (MovingForce has no inputs)"
        )))
    }
    fn output_derivative(&self, vr: u32, order: i32) -> Result<f64> {
        check_order(order)?;
        match (vr, order) {
            (VR_X, 1) => Ok(self.force.motion.speed),
            (VR_F | VR_X | VR_VX, _) => Ok(0.0),
            _ => Err(Error::Fmi(format!(
                "value reference {vr} is not a Real output"
            ))),
        }
    }
    fn do_step(&mut self, h: f64) -> Result<()> {
        self.t += h;
        Ok(())
    }
    fn snapshot(&self) -> ModelSnapshot {
        let f = &self.force;
        ModelSnapshot {
            reals: vec![self.t, f.force, f.motion.speed, f.motion.x0],
            ints: vec![],
        }
    }
    fn restore(&mut self, s: &ModelSnapshot) -> Result<()> {
        let mut pos = 0;
        let r = take(&s.reals, &mut pos, 4)?;
        if pos != s.reals.len() || !s.ints.is_empty() || !r[0].is_finite() {
            return Err(Error::Fmi("FMU state does not fit the MovingForce".into()));
        }
        let mut fresh = MovingForceFmu::new();
        fresh.set_real(VR_P, r[1])?;
        fresh.set_real(VR_SPEED, r[2])?;
        fresh.set_real(VR_X0, r[3])?;
        fresh.t = r[0];
        *self = fresh;
        Ok(())
    }
    fn reset(&mut self) {
        *self = MovingForceFmu::new();
    }
}
