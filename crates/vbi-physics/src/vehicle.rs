//! Sprung-mass vehicle (seed Fig. 1): M ü + c_v (u̇ − ẇ_c) + k (u − w_c) = 0, x_c = x0 + v t.
//!
//! u is measured from the static equilibrium of the mass; the force on the beam is
//! F = M g + c_v (u̇ − ẇ_c) + k (u − w_c) = M g − M ü.

use serde::{Deserialize, Serialize};

use super::sdof::{bounded_substeps, Oscillator, StepperCache, GAUSS4_NODES, NODES};
use vbi_core::{check_non_negative, check_positive, Result};

/// Vehicle parameters (SI). JSON names: `M`, `k`, `c`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VehicleParams {
    /// Sprung mass M (kg).
    #[serde(rename = "M")]
    pub mass: f64,
    /// Suspension stiffness k (N/m).
    #[serde(rename = "k")]
    pub stiffness: f64,
    /// Suspension damping c_v (N·s/m).
    #[serde(rename = "c")]
    pub damping: f64,
}

impl Default for VehicleParams {
    /// The seed's Table 1: half of an EN57 carriage.
    fn default() -> Self {
        VehicleParams {
            mass: 17_000.0,
            stiffness: 2762.95e3,
            damping: 20.762e3,
        }
    }
}

impl VehicleParams {
    /// Rejects non-physical values, naming the field.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        check_positive(&format!("{prefix}M"), self.mass)?;
        check_positive(&format!("{prefix}k"), self.stiffness)?;
        check_non_negative(&format!("{prefix}c"), self.damping)?;
        Ok(())
    }

    /// Suspension natural frequency √(k/M) (rad/s).
    pub fn omega(&self) -> f64 {
        (self.stiffness / self.mass).sqrt()
    }

    /// The vehicle body as an oscillator ü + (c_v/M) u̇ + (k/M) u = (c_v ẇ_c + k w_c)/M.
    pub fn oscillator(&self) -> Oscillator {
        Oscillator {
            omega0_sq: self.stiffness / self.mass,
            a: 0.5 * self.damping / self.mass,
        }
    }

    /// Suspension force increment c_v (u̇ − ẇ_c) + k (u − w_c) (N), positive pushing the beam down.
    pub fn suspension_force(&self, u: f64, ud: f64, w: f64, wd: f64) -> f64 {
        self.damping * (ud - wd) + self.stiffness * (u - w)
    }

    /// Body acceleration ü.
    pub fn acceleration(&self, u: f64, ud: f64, w: f64, wd: f64) -> f64 {
        -self.suspension_force(u, ud, w, wd) / self.mass
    }

    /// Contact force on the beam F = M g + suspension force (N).
    pub fn contact_force(&self, g: f64, u: f64, ud: f64, w: f64, wd: f64) -> f64 {
        self.mass * g + self.suspension_force(u, ud, w, wd)
    }

    /// Body acceleration ü and its next two time derivatives (u⃛, u⁗) when the contact moves as
    /// `w` = [w_c, ẇ_c, ẅ_c] and `wd` = [ẇ_c, its first and second time derivatives] (two inputs,
    /// each with its own derivatives: what an FMU with inputs `contact.w`, `contact.v` knows).
    /// Differentiating M ü + c_v (u̇ − ẇ_c) + k (u − w_c) = 0 twice.
    pub fn body_derivatives(&self, u: f64, ud: f64, w: [f64; 3], wd: [f64; 3]) -> [f64; 3] {
        let (m, c, k) = (self.mass, self.damping, self.stiffness);
        let a = self.acceleration(u, ud, w[0], wd[0]);
        let j = -(c * (a - wd[1]) + k * (ud - w[1])) / m;
        let s = -(c * (j - wd[2]) + k * (a - w[2])) / m;
        [a, j, s]
    }
}

/// Exact stepping of the vehicle body under a prescribed contact motion, for the Vehicle FMU.
#[derive(Clone, Debug)]
pub struct VehicleStepper {
    params: VehicleParams,
    cache: StepperCache,
    /// Largest sub-step, ω h ≤ 0.1 (at most 1 ms).
    hmax: f64,
}

impl VehicleStepper {
    pub fn new(params: &VehicleParams) -> Self {
        let osc = params.oscillator();
        VehicleStepper {
            params: params.clone(),
            hmax: (0.1 / osc.omega0_sq.sqrt()).min(1.0e-3),
            cache: StepperCache::new(vec![osc]),
        }
    }

    /// Advances (u, u̇) over [0, h]; `contact(τ)` returns (w_c, ẇ_c) at τ ∈ [0, h].
    /// Sub-steps keep ω h ≤ 0.1 so the forcing interpolant is resolved to round-off level; a step
    /// that would need more than [`MAX_STEP_WORK`](super::sdof::MAX_STEP_WORK) of them is refused
    /// (with the frequency and the parameters that set it), nothing changed.
    pub fn advance(
        &mut self,
        u: &mut f64,
        ud: &mut f64,
        h: f64,
        mut contact: impl FnMut(f64) -> (f64, f64),
    ) -> Result<()> {
        let hmax = self.hmax;
        let nsub = bounded_substeps(h, hmax, 1, || {
            let p = &self.params;
            format!(
                "suspension frequency sqrt(k/M) = {:.3e} rad/s from k = {:e} N/m, M = {:e} kg",
                p.omega(),
                p.stiffness,
                p.mass
            )
        })?;
        let hs = h / nsub as f64;
        let st = &self.cache.get(hs)[0];
        let p = &self.params;
        for s in 0..nsub {
            let t0 = s as f64 * hs;
            let mut f = [0.0; NODES];
            for (i, c) in GAUSS4_NODES.iter().enumerate() {
                let (w, wd) = contact(t0 + c * hs);
                f[i] = (p.damping * wd + p.stiffness * w) / p.mass;
            }
            st.step(u, ud, &f);
        }
        Ok(())
    }
}
