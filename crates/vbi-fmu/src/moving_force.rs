//! The MovingForce FMU: a constant force P moving at constant speed v from x0 (no inputs): its
//! variable table and the glue over [`vbi_physics::MovingForce`].

use crate::adapter::{Ctx, Glue, Mask, Params, TableModel};
use crate::variables::{Check, Table, Variable};
use vbi_core::{Error, Result};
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
    )
    .checked(Check::NonNegative),
    Variable::param("x0", VR_X0, "m", 0.0, "Position at t = 0"),
    Variable::output("contact.F", VR_F, "N", "Force on the track, P", &[]),
    Variable::output("contact.x", VR_X, "m", "Position x0 + v t", &[]),
    Variable::output("contact.vx", VR_VX, "m/s", "Speed v", &[]),
];

/// The MovingForce's glue: the force and its motion.
pub struct MovingForceGlue {
    force: MovingForce,
}

impl Glue for MovingForceGlue {
    /// No inputs: every directional derivative is zero (an empty `vKnown`).
    const DIRECTIONAL_DERIVATIVES: bool = true;

    fn directional_derivative(
        &mut self,
        _c: &Ctx,
        _last: Option<&crate::adapter::StepRecord>,
        _seed: &[f64],
        out: &mut [f64],
    ) -> Result<()> {
        out.fill(0.0);
        Ok(())
    }

    fn build(p: &Params) -> Result<Self> {
        Ok(MovingForceGlue {
            force: MovingForce {
                force: p.real(VR_P),
                motion: Motion {
                    speed: p.real(VR_SPEED),
                    x0: p.real(VR_X0),
                },
            },
        })
    }

    /// `contact.F`, `contact.x`, `contact.vx`.
    fn outputs(&self, c: &Ctx, _stale: &Mask, out: &mut [f64]) {
        let f = &self.force;
        out.copy_from_slice(&[f.force, f.motion.x(c.t), f.motion.speed]);
    }

    fn output_derivatives(&self, _c: &Ctx, out: &mut [[f64; 2]]) {
        out.copy_from_slice(&[[0.0; 2], [self.force.motion.speed, 0.0], [0.0; 2]]);
    }

    fn step(&mut self, _c: &Ctx, _h: f64) -> Result<()> {
        Ok(())
    }

    fn state(&self, _out: &mut Vec<f64>) {}

    fn set_state(&mut self, s: &[f64]) -> Result<()> {
        if s.is_empty() {
            Ok(())
        } else {
            Err(Error::Fmi("FMU state does not fit the MovingForce".into()))
        }
    }

    fn state_is_finite(&self) -> bool {
        true
    }
}

/// The MovingForce FMU model.
pub type MovingForceFmu = TableModel<MovingForceGlue>;

impl Default for TableModel<MovingForceGlue> {
    fn default() -> Self {
        Self::new()
    }
}

impl TableModel<MovingForceGlue> {
    /// A fresh MovingForce with the table's defaults (P = M g at 160 km/h).
    pub fn new() -> Self {
        TableModel::from_table(Table(VARIABLES)).expect("the default MovingForce is valid")
    }
}
