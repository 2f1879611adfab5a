//! Sprung-mass vehicle (seed Fig. 1): M ü + c_v (u̇ − ẇ_c) + k (u − w_c) = 0, x_c = x0 + v t.
//!
//! u is measured from the static equilibrium of the mass; the force on the beam is
//! F = M g + c_v (u̇ − ẇ_c) + k (u − w_c) = M g − M ü.
//!
//! With a wheel (`m_w`, `k_h` > 0, docs/design.md §1) the suspension acts between the body and the
//! wheel displacement z, and the wheel rests on the track through a linearised Hertz spring that
//! only pushes: F = max(0, (M + m_w) g + k_h (z − w_c)) (see [`crate::wheel`]).

use serde::{Deserialize, Serialize};

use super::sdof::{bounded_substeps, Oscillator, StepperCache, GAUSS4_NODES, NODES};
use vbi_core::{check_non_negative, check_positive, Error, Result};

/// Vehicle parameters (SI). JSON names: `M`, `k`, `c`, and for a vehicle with a wheel `m_w`,
/// `k_h` (both 0, the default, is the seed's sprung mass, bit for bit).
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
    /// Wheel (unsprung) mass m_w (kg); 0: no wheel.
    #[serde(rename = "m_w")]
    pub wheel_mass: f64,
    /// Linearised Hertz contact stiffness k_h (N/m); 0: no wheel.
    #[serde(rename = "k_h")]
    pub contact_stiffness: f64,
}

/// The `wheel` preset (`--vehicle wheel`): the RailCar's wheelset, m_w = 2200 kg (docs/design.md §1).
pub const PRESET_WHEEL_MASS: f64 = 2200.0;
/// The `wheel` preset's contact stiffness k_h = 2.29e9 N/m (linearised Hertz at the static wheel
/// load, docs/design.md §1).
pub const PRESET_CONTACT_STIFFNESS: f64 = 2.29e9;

impl Default for VehicleParams {
    /// The seed's Table 1: half of an EN57 carriage.
    fn default() -> Self {
        VehicleParams {
            mass: 17_000.0,
            stiffness: 2762.95e3,
            damping: 20.762e3,
            wheel_mass: 0.0,
            contact_stiffness: 0.0,
        }
    }
}

impl VehicleParams {
    /// Rejects non-physical values, naming the field: `k_h` without `m_w` (or the reverse) is
    /// an error.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        check_positive(&format!("{prefix}M"), self.mass)?;
        check_positive(&format!("{prefix}k"), self.stiffness)?;
        check_non_negative(&format!("{prefix}c"), self.damping)?;
        check_non_negative(&format!("{prefix}m_w"), self.wheel_mass)?;
        check_non_negative(&format!("{prefix}k_h"), self.contact_stiffness)?;
        match (self.wheel_mass > 0.0, self.contact_stiffness > 0.0) {
            (true, false) => Err(Error::param(
                format!("{prefix}k_h"),
                format!(
                    "a wheel of m_w = {} kg needs a contact stiffness k_h > 0 (N/m; the wheel \
                     preset has 2.29e9), or set m_w = 0 for the sprung mass alone",
                    self.wheel_mass
                ),
            )),
            (false, true) => Err(Error::param(
                format!("{prefix}m_w"),
                format!(
                    "a contact stiffness k_h = {} N/m needs a wheel mass m_w > 0 (kg; the wheel \
                     preset has 2200), or set k_h = 0 for the sprung mass alone",
                    self.contact_stiffness
                ),
            )),
            _ => Ok(()),
        }
    }

    /// A wheel (m_w and k_h > 0): the vehicle has two DOFs (u, z) and a unilateral contact.
    #[inline]
    pub fn has_wheel(&self) -> bool {
        self.wheel_mass > 0.0 && self.contact_stiffness > 0.0
    }

    /// These parameters with the `wheel` preset's m_w and k_h where neither is given.
    pub fn with_preset_wheel(&self) -> VehicleParams {
        if self.wheel_mass > 0.0 || self.contact_stiffness > 0.0 {
            return self.clone();
        }
        VehicleParams {
            wheel_mass: PRESET_WHEEL_MASS,
            contact_stiffness: PRESET_CONTACT_STIFFNESS,
            ..self.clone()
        }
    }

    /// Total mass M + m_w (kg): the static axle load is (M + m_w) g.
    #[inline]
    pub fn total_mass(&self) -> f64 {
        self.mass + self.wheel_mass
    }

    /// The wheel on the rigid track: √(k_h / m_w) (rad/s), the contact mode (0 without a wheel).
    pub fn contact_omega(&self) -> f64 {
        if self.has_wheel() {
            (self.contact_stiffness / self.wheel_mass).sqrt()
        } else {
            0.0
        }
    }

    /// The fastest natural frequency of the vehicle (rad/s): the body–wheel system on the rigid
    /// track with a wheel (the larger root of its undamped frequency equation), √(k/M) without.
    pub fn omega_max(&self) -> f64 {
        if !self.has_wheel() {
            return self.omega();
        }
        let (m, mw, k, kh) = (
            self.mass,
            self.wheel_mass,
            self.stiffness,
            self.contact_stiffness,
        );
        // det(K − ω² M) = 0: M m_w ω⁴ − (k m_w + (k + k_h) M) ω² + k k_h = 0.
        let b = k * mw + (k + kh) * m;
        let disc = (b * b - 4.0 * m * mw * k * kh).max(0.0).sqrt();
        ((b + disc) / (2.0 * m * mw)).sqrt()
    }

    /// Suspension force between body and wheel c_v (u̇ − ż) + k (u − z) (N).
    #[inline]
    pub fn spring_force(&self, u: f64, ud: f64, z: f64, zd: f64) -> f64 {
        self.damping * (ud - zd) + self.stiffness * (u - z)
    }

    /// The wheel–rail force F = max(0, (M + m_w) g + k_h (z − w_c)) (N, on the track) and whether
    /// the wheel is in contact (the unclamped value ≥ 0).
    #[inline]
    pub fn wheel_force(&self, g: f64, z: f64, w: f64) -> (f64, bool) {
        let f = self.unclamped_wheel_force(g, z, w);
        (f.max(0.0), f >= 0.0)
    }

    /// (M + m_w) g + k_h (z − w_c): the wheel–rail force if the contact could pull (N); its sign
    /// change is a lift-off or a touch-down.
    #[inline]
    pub fn unclamped_wheel_force(&self, g: f64, z: f64, w: f64) -> f64 {
        self.total_mass() * g + self.contact_stiffness * (z - w)
    }

    /// Body and wheel accelerations (ü, z̈) with the wheel–rail force `f` (0 in the air).
    #[inline]
    pub fn wheel_accelerations(&self, g: f64, [u, ud, z, zd]: [f64; 4], f: f64) -> (f64, f64) {
        let s = self.spring_force(u, ud, z, zd);
        (
            -s / self.mass,
            (s + self.total_mass() * g - f) / self.wheel_mass,
        )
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
    /// (with the frequency and the parameters that set it), nothing changed. (Inlined: the
    /// body of the Vehicle FMU's step.)
    #[inline]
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
