//! Moving concentrated force: F = P at x_c = x0 + v t (the seed's "concentrated force" model).

use vbi_core::{check_finite, check_non_negative, Result};

/// Constant-speed motion of a contact point along the track.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Motion {
    /// Speed v (m/s), ≥ 0.
    pub speed: f64,
    /// Position at t = 0, x0 (m).
    pub x0: f64,
}

impl Motion {
    pub fn validate(&self) -> Result<()> {
        check_non_negative("v", self.speed)?;
        check_finite("x0", self.x0)
    }
    /// Position at time t.
    pub fn x(&self, t: f64) -> f64 {
        self.x0 + self.speed * t
    }
    /// Times t > 0 at which the contact enters (x = 0) or leaves (x = `length`) the span: there the
    /// contact velocity seen by a vehicle jumps, so integrators and masters treat them as events.
    pub fn span_events(&self, length: f64) -> Vec<f64> {
        [0.0, length]
            .iter()
            .filter_map(|&e| self.time_at(e))
            .filter(|t| *t > 0.0)
            .collect()
    }

    /// Time at which the contact reaches position `x` (None when it never does).
    pub fn time_at(&self, x: f64) -> Option<f64> {
        if self.speed > 0.0 {
            Some((x - self.x0) / self.speed)
        } else {
            None
        }
    }
}

/// The moving force: amplitude P (N) carried by a [`Motion`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MovingForce {
    pub force: f64,
    pub motion: Motion,
}

impl MovingForce {
    pub fn validate(&self) -> Result<()> {
        check_finite("P", self.force)?;
        self.motion.validate()
    }
}
