//! The RailCar (docs/design.md §1): a two-level-suspension rail vehicle in the vertical plane, 10 DOF.
//!
//! DOFs, all downward from the static equilibrium on rigid track (pitch positive when the front
//! goes down): `d = [z_c, θ_c, z_b1, θ_b1, z_b2, θ_b2, z_w1, z_w2, z_w3, z_w4]`. Bogie i is at
//! s_i = ±L_c from the body centre, wheelset k at s_k = +L_c+L_t, +L_c−L_t, −L_c+L_t, −L_c−L_t
//! (r_k = ±L_t from its bogie). With the secondary forces S_i = k2 δ_i + c2 δ̇_i,
//! δ_i = z_c + s_i θ_c − z_bi, the primary forces R_k = k1 ε_k + c1 ε̇_k, ε_k = z_bi + r_k θ_bi − z_wk,
//! and the contact forces F_k = max(0, P_k + k_h (z_wk − w_k)), P_k = g (M_c/4 + M_b/2 + M_w):
//!
//! ```text
//! M_c z̈_c = −Σ S_i      J_c θ̈_c = −Σ s_i S_i
//! M_b z̈_bi = S_i − Σ R_k  J_b θ̈_bi = −Σ r_k R_k
//! M_w z̈_wk = R_k + P_k − F_k      (= R_k − k_h (z_wk − w_k) in contact, R_k + P_k lifted)
//! ```
//!
//! so M d̈ + C ḋ + K d = E (P − F), with M diagonal, C and K the suspension's (symmetric), E the
//! wheelset rows. [`RailCarParams`] holds the parameters and builds these matrices; the exact
//! stepper for the FMU is [`crate::railcar_step`], the monolithic car–bridge system
//! [`crate::railcar_coupled`].

use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};

use vbi_core::{check_non_negative, check_positive, Error, Result};

/// DOFs of one car.
pub const N_DOF: usize = 10;
/// Wheelsets (contacts) of one car.
pub const N_WHEELS: usize = 4;
/// Index of wheelset 1's DOF (wheelset k is `WHEEL_DOF + k`).
pub const WHEEL_DOF: usize = 6;
/// Largest half wheelbase L_c + L_t (m): a car whose outer wheelsets are more than 100 m apart is
/// not a rail vehicle (the longest coaches are about 27 m over the buffers).
pub const MAX_HALF_WHEELBASE: f64 = 50.0;

/// A 10×10 matrix of one car.
pub type CarMatrix = SMatrix<f64, N_DOF, N_DOF>;
/// A vector of one car's DOFs.
pub type CarVector = SVector<f64, N_DOF>;

/// RailCar parameters (SI; all stiffness and damping values per bogie and per wheelset, both
/// sides of the car together). JSON names as in docs/design.md: `M_c`, `J_c`, `M_b`, `J_b`, `M_w`,
/// `k1`, `c1`, `k2`, `c2`, `L_c`, `L_t`, `k_h`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RailCarParams {
    /// Body mass M_c (kg).
    #[serde(rename = "M_c")]
    pub m_c: f64,
    /// Body pitch inertia J_c (kg m²).
    #[serde(rename = "J_c")]
    pub j_c: f64,
    /// Bogie mass M_b (kg).
    #[serde(rename = "M_b")]
    pub m_b: f64,
    /// Bogie pitch inertia J_b (kg m²).
    #[serde(rename = "J_b")]
    pub j_b: f64,
    /// Wheelset mass M_w (kg).
    #[serde(rename = "M_w")]
    pub m_w: f64,
    /// Primary stiffness k1 per wheelset (N/m).
    pub k1: f64,
    /// Primary damping c1 per wheelset (N s/m).
    pub c1: f64,
    /// Secondary stiffness k2 per bogie (N/m).
    pub k2: f64,
    /// Secondary damping c2 per bogie (N s/m).
    pub c2: f64,
    /// Half distance between the bogie centres L_c (m).
    #[serde(rename = "L_c")]
    pub l_c: f64,
    /// Half wheelbase of a bogie L_t (m).
    #[serde(rename = "L_t")]
    pub l_t: f64,
    /// Contact stiffness k_h per wheelset (N/m), a linearised Hertz spring.
    pub k_h: f64,
}

impl Default for RailCarParams {
    fn default() -> Self {
        RailCarParams::DEFAULT
    }
}

impl RailCarParams {
    /// docs/design.md §1: a passenger coach (Hindawi Shock and Vibration 2019, "Formulation of a
    /// linearized model for vehicle–track interactions", Table 1, per-side values doubled).
    pub const DEFAULT: RailCarParams = RailCarParams {
        m_c: 34_500.0,
        j_c: 1.5604e6,
        m_b: 3500.0,
        j_b: 1722.0,
        m_w: 2200.0,
        k1: 2.346e6,
        c1: 3.92e4,
        k2: 1.22e6,
        c2: 1.96e4,
        l_c: 8.75,
        l_t: 1.25,
        k_h: 2.29e9,
    };

    /// Rejects non-physical values, naming the field (`railcar.M_c`, `railcar.L_t`, …).
    pub fn validate(&self, prefix: &str) -> Result<()> {
        let f = |n: &str| format!("{prefix}{n}");
        for (n, v) in [
            ("M_c", self.m_c),
            ("J_c", self.j_c),
            ("M_b", self.m_b),
            ("J_b", self.j_b),
            ("M_w", self.m_w),
            ("k1", self.k1),
            ("k2", self.k2),
            ("k_h", self.k_h),
            ("L_c", self.l_c),
            ("L_t", self.l_t),
        ] {
            check_positive(&f(n), v)?;
        }
        check_non_negative(&f("c1"), self.c1)?;
        check_non_negative(&f("c2"), self.c2)?;
        if self.l_t >= self.l_c {
            return Err(Error::param(
                f("L_t"),
                format!(
                    "{} m is not below L_c = {} m: the wheelsets of the two bogies would meet or \
                     pass each other (L_t is half a bogie's wheelbase, L_c half the distance \
                     between the bogie centres)",
                    self.l_t, self.l_c
                ),
            ));
        }
        let half = self.l_c + self.l_t;
        if half > MAX_HALF_WHEELBASE {
            return Err(Error::param(
                f("L_c"),
                format!(
                    "L_c + L_t = {half} m puts the outer wheelsets {} m apart: a car longer than \
                     any rail vehicle (at most {MAX_HALF_WHEELBASE} m for L_c + L_t)",
                    2.0 * half
                ),
            ));
        }
        Ok(())
    }

    /// Distance s_k of wheelset k (0-based) ahead of the body centre.
    pub fn wheel_s(&self) -> [f64; N_WHEELS] {
        let (c, t) = (self.l_c, self.l_t);
        [c + t, c - t, -c + t, -c - t]
    }

    /// Distance of each wheelset behind the first one: [0, 2 L_t, 2 L_c, 2 L_c + 2 L_t].
    pub fn wheel_offsets(&self) -> [f64; N_WHEELS] {
        let s = self.wheel_s();
        s.map(|sk| s[0] - sk)
    }

    /// Distance from the first to the last wheelset, 2 (L_c + L_t) (m).
    pub fn wheelbase(&self) -> f64 {
        2.0 * (self.l_c + self.l_t)
    }

    /// Static wheel load P_k = g (M_c/4 + M_b/2 + M_w) (N), the same for every wheelset.
    pub fn static_load(&self, g: f64) -> f64 {
        g * (self.m_c / 4.0 + self.m_b / 2.0 + self.m_w)
    }

    /// Total mass M_c + 2 M_b + 4 M_w (kg).
    pub fn total_mass(&self) -> f64 {
        self.m_c + 2.0 * self.m_b + 4.0 * self.m_w
    }

    /// The diagonal of M.
    pub fn mass_diagonal(&self) -> [f64; N_DOF] {
        let (mb, jb, mw) = (self.m_b, self.j_b, self.m_w);
        [self.m_c, self.j_c, mb, jb, mb, jb, mw, mw, mw, mw]
    }

    /// The connection vectors of the suspension: secondary i = 0, 1 (δ_i = aᵀd), then primary
    /// k = 0..3 (ε_k = aᵀd), each with its stiffness and damping.
    fn connections(&self) -> [(CarVector, f64, f64); 6] {
        let mut out = [(CarVector::zeros(), 0.0, 0.0); 6];
        for i in 0..2 {
            let s = if i == 0 { self.l_c } else { -self.l_c };
            let mut a = CarVector::zeros();
            a[0] = 1.0;
            a[1] = s;
            a[2 + 2 * i] = -1.0;
            out[i] = (a, self.k2, self.c2);
        }
        for k in 0..N_WHEELS {
            let bogie = k / 2;
            let r = if k % 2 == 0 { self.l_t } else { -self.l_t };
            let mut a = CarVector::zeros();
            a[2 + 2 * bogie] = 1.0;
            a[3 + 2 * bogie] = r;
            a[WHEEL_DOF + k] = -1.0;
            out[2 + k] = (a, self.k1, self.c1);
        }
        out
    }

    /// The suspension stiffness K = Σ k a aᵀ (symmetric, singular: the free car has rigid modes).
    pub fn stiffness(&self) -> CarMatrix {
        self.connections()
            .iter()
            .fold(CarMatrix::zeros(), |m, (a, k, _)| {
                m + a * a.transpose() * *k
            })
    }

    /// The suspension damping C = Σ c a aᵀ.
    pub fn damping(&self) -> CarMatrix {
        self.connections()
            .iter()
            .fold(CarMatrix::zeros(), |m, (a, _, c)| {
                m + a * a.transpose() * *c
            })
    }

    /// Largest natural circular frequency of the car in contact with rigid track (rad/s): the
    /// wheelsets bouncing on their contact springs, about √((k_h + k1)/M_w) (1054 rad/s, 168 Hz
    /// for the defaults). Explicit steppers and event monitors are sized by it.
    pub fn omega_max(&self) -> f64 {
        let mut k = self.stiffness();
        for w in 0..N_WHEELS {
            k[(WHEEL_DOF + w, WHEEL_DOF + w)] += self.k_h;
        }
        let m = self.mass_diagonal();
        let s = CarMatrix::from_fn(|i, j| k[(i, j)] / (m[i] * m[j]).sqrt());
        s.symmetric_eigenvalues().max().max(0.0).sqrt()
    }

    /// Mechanical energy of the car over rigid track or a beam (J), in the equilibrium coordinates:
    /// ½ ḋᵀMḋ + ½ dᵀKd + Σ V(z_wk − w_k) with the contact potential V(δ) = ½ k_h δ² while
    /// P_k + k_h δ ≥ 0 and −P_k δ − P_k²/(2 k_h) beyond (gravity alone, the wheel lifted), so that
    /// the undamped car on rigid track conserves it through lift-off and touch-down.
    pub fn energy(&self, g: f64, d: &[f64], dd: &[f64], w: &[f64; N_WHEELS]) -> f64 {
        let m = self.mass_diagonal();
        let dv = CarVector::from_column_slice(&d[..N_DOF]);
        let kin: f64 = (0..N_DOF).map(|i| 0.5 * m[i] * dd[i] * dd[i]).sum();
        let pot = 0.5 * dv.dot(&(self.stiffness() * dv));
        let p = self.static_load(g);
        let contact: f64 = (0..N_WHEELS)
            .map(|k| {
                let delta = d[WHEEL_DOF + k] - w[k];
                if p + self.k_h * delta >= 0.0 {
                    0.5 * self.k_h * delta * delta
                } else {
                    -p * delta - p * p / (2.0 * self.k_h)
                }
            })
            .sum();
        kin + pot + contact
    }

    /// The contact force of wheelset k from its gap value g_k = P_k + k_h (z_wk − w_k):
    /// max(0, g_k) (unilateral).
    #[inline]
    pub fn contact_force(&self, gap: f64) -> f64 {
        gap.max(0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn geometry_and_static_loads() {
        let p = RailCarParams::default();
        p.validate("railcar.").unwrap();
        assert_eq!(p.wheel_s(), [10.0, 7.5, -7.5, -10.0]);
        assert_eq!(p.wheel_offsets(), [0.0, 2.5, 17.5, 20.0]);
        // Four wheel loads carry the whole car.
        let g = 9.81;
        assert!((4.0 * p.static_load(g) - p.total_mass() * g).abs() < 1e-9);
    }

    #[test]
    fn stiffness_is_symmetric_with_two_rigid_modes() {
        // The free car (no contact) moves without strain in the rigid bounce and pitch of the
        // whole car: every point moves by z + s θ.
        let p = RailCarParams::default();
        let k = p.stiffness();
        assert!((k - k.transpose()).amax() == 0.0);
        // Rigid bounce: everything moves by 1.
        let bounce =
            CarVector::from_column_slice(&[1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0, 1.0, 1.0, 1.0]);
        assert!((k * bounce).amax() < 1e-6);
        // Rigid pitch by θ: z_b = s_i θ, θ_b = θ, z_w = s_k θ.
        let s = p.wheel_s();
        let pitch = CarVector::from_column_slice(&[
            0.0, 1.0, p.l_c, 1.0, -p.l_c, 1.0, s[0], s[1], s[2], s[3],
        ]);
        assert!((k * pitch).amax() < 1e-6 * k.amax());
        // The equations of docs/design.md from the forces: with only z_c displaced, the bogies feel
        // +k2 each and the body −2 k2.
        let mut d = CarVector::zeros();
        d[0] = 1e-3;
        let f = -(k * d);
        assert!((f[0] + 2.0 * p.k2 * 1e-3).abs() < 1e-6);
        assert!((f[2] - p.k2 * 1e-3).abs() < 1e-6 && (f[4] - p.k2 * 1e-3).abs() < 1e-6);
    }

    #[test]
    fn highest_frequency_is_the_wheelset_on_its_contact_spring() {
        let p = RailCarParams::default();
        let w = p.omega_max();
        let wheel = ((p.k_h + p.k1) / p.m_w).sqrt();
        assert!((w / wheel - 1.0).abs() < 0.02, "{w} vs {wheel}");
        assert!(w / (2.0 * std::f64::consts::PI) > 150.0);
    }

    #[test]
    fn bad_parameters_name_their_field() {
        for (edit, field) in [
            (
                (|p: &mut RailCarParams| p.m_c = -1.0) as fn(&mut RailCarParams),
                "railcar.M_c",
            ),
            (|p| p.m_w = 0.0, "railcar.M_w"),
            (|p| p.j_b = f64::NAN, "railcar.J_b"),
            (|p| p.c1 = -3.0, "railcar.c1"),
            (|p| p.k_h = 0.0, "railcar.k_h"),
            (|p| p.l_t = 9.0, "railcar.L_t"),
            (|p| p.l_c = 60.0, "railcar.L_c"),
        ] {
            let mut p = RailCarParams::default();
            edit(&mut p);
            let e = p.validate("railcar.").unwrap_err().to_string();
            assert!(e.contains(&format!("`{field}`")), "{field}: {e}");
        }
        let p = RailCarParams {
            l_c: 60.0,
            l_t: 1.0,
            ..Default::default()
        };
        let e = p.validate("").unwrap_err().to_string();
        assert!(e.contains("longer than"), "{e}");
    }

    #[test]
    fn contact_potential_is_continuous_at_lift_off() {
        let p = RailCarParams::default();
        let g = 9.81;
        let pk = p.static_load(g);
        let at = |delta: f64| {
            let mut d = [0.0; N_DOF];
            d[WHEEL_DOF] = delta;
            p.energy(g, &d, &[0.0; N_DOF], &[0.0; N_WHEELS])
        };
        let e0 = -pk / p.k_h;
        let (a, b) = (at(e0 * (1.0 + 1e-12)), at(e0 * (1.0 - 1e-12)));
        // The primary spring is stretched too; the jump across the kink is at round-off level.
        assert!((a - b).abs() < 1e-9 * a.abs(), "{a} vs {b}");
    }
}
