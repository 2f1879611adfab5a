//! Simply supported Euler–Bernoulli beam in modal (Bubnov–Galerkin) form with N sine modes.
//!
//! w(x,t) = Σ q_n(t) sin(nπx/L);  q̈_n + r_n q̇_n + ω_n² q_n = (2/(mL)) Σ_j F_j φ_n(x_j),
//! ω_n = (nπ/L)² √(EI/m), with the damping rate r_n = c/m (mass-proportional `c`, the seed's) or
//! r_n = 2 ζ ω_n (one damping ratio `zeta` for every mode, as EN 1991-2 uses it). `f1` may replace
//! E and I: EI = m (2 L² f1 / π)². A contact outside [0, L] is on rigid track: w = 0 and no load.

use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

use super::sdof::Oscillator;
use vbi_core::{check_non_negative, check_positive, Error, Result};

/// Largest number of modes accepted anywhere (FMU parameter `n_modes` included).
pub const MAX_MODES: usize = 1000;

/// Bridge parameters (SI). Field names in JSON follow the seed: `L`, `E`, `I`, `m`, `c`, `n_modes`,
/// plus `zeta` (replaces `c`) and `f1` (replaces `E` and `I`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BridgeParams {
    /// Span length L (m).
    #[serde(rename = "L")]
    pub length: f64,
    /// Young's modulus E (Pa).
    #[serde(rename = "E")]
    pub youngs_modulus: f64,
    /// Second moment of area I (m⁴).
    #[serde(rename = "I")]
    pub second_moment: f64,
    /// Mass per unit length m (kg/m).
    #[serde(rename = "m")]
    pub mass_per_length: f64,
    /// Viscous damping per unit length c (N·s/m²), mass proportional.
    #[serde(rename = "c")]
    pub damping: f64,
    /// Number of sine modes N (1 ..= [`MAX_MODES`]).
    pub n_modes: usize,
    /// Damping ratio ζ of every mode (0 ≤ ζ < 1); when given, `c` is not used.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub zeta: Option<f64>,
    /// First natural frequency f1 (Hz); when given, EI = m (2 L² f1 / π)² and `E`, `I` are not used.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub f1: Option<f64>,
}

impl Default for BridgeParams {
    /// The seed's Table 1 (30 m temporary steel span), one mode.
    fn default() -> Self {
        BridgeParams {
            length: 30.0,
            youngs_modulus: 205.0e9,
            second_moment: 0.08143,
            mass_per_length: 2971.0,
            damping: 1744.0,
            n_modes: 1,
            zeta: None,
            f1: None,
        }
    }
}

impl BridgeParams {
    /// Rejects non-physical values, naming the field (`prefix` + JSON name).
    pub fn validate(&self, prefix: &str) -> Result<()> {
        check_positive(&format!("{prefix}L"), self.length)?;
        check_positive(&format!("{prefix}E"), self.youngs_modulus)?;
        check_positive(&format!("{prefix}I"), self.second_moment)?;
        check_positive(&format!("{prefix}m"), self.mass_per_length)?;
        check_non_negative(&format!("{prefix}c"), self.damping)?;
        if let Some(z) = self.zeta {
            check_non_negative(&format!("{prefix}zeta"), z)?;
            if z >= 1.0 {
                return Err(Error::param(
                    format!("{prefix}zeta"),
                    format!("must be below 1 (a damping ratio; 0.01 is 1 %), got {z}"),
                ));
            }
        }
        if let Some(f) = self.f1 {
            check_positive(&format!("{prefix}f1"), f)?;
        }
        if self.n_modes < 1 || self.n_modes > MAX_MODES {
            return Err(Error::param(
                format!("{prefix}n_modes"),
                format!("must be in 1..={MAX_MODES}, got {}", self.n_modes),
            ));
        }
        Ok(())
    }

    /// Bending stiffness EI (N·m²): E I, or m (2 L² f1 / π)² when `f1` is given.
    pub fn ei(&self) -> f64 {
        match self.f1 {
            Some(f1) => {
                let s = 2.0 * self.length * self.length * f1 / PI;
                self.mass_per_length * s * s
            }
            None => self.youngs_modulus * self.second_moment,
        }
    }

    /// Damping rate r_n of mode n (1-based) in q̈_n + r_n q̇_n + ω_n² q_n = …: c/m, or 2 ζ ω_n.
    pub fn damping_rate(&self, n: usize) -> f64 {
        match self.zeta {
            Some(z) => 2.0 * z * self.omega(n),
            None => self.damping / self.mass_per_length,
        }
    }

    /// Damping ratio ζ_n of mode n (1-based): `zeta`, or c / (2 m ω_n).
    pub fn damping_ratio(&self, n: usize) -> f64 {
        self.damping_rate(n) / (2.0 * self.omega(n))
    }

    /// Natural circular frequency of mode n (1-based), rad/s.
    pub fn omega(&self, n: usize) -> f64 {
        let k = n as f64 * PI / self.length;
        k * k * (self.ei() / self.mass_per_length).sqrt()
    }

    /// Static midspan deflection of the exact beam under a midspan force P: P L³ / (48 E I).
    pub fn static_midspan(&self, p: f64) -> f64 {
        p * self.length.powi(3) / (48.0 * self.ei())
    }
}

/// A point load on the beam at position `x` (m) with downward force `force` (N).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct PointLoad {
    pub x: f64,
    pub force: f64,
}

/// The modal bridge: validated parameters and precomputed frequencies.
#[derive(Clone, Debug)]
pub struct ModalBridge {
    params: BridgeParams,
    omega: Vec<f64>,
    rate: Vec<f64>,
    /// Wave numbers nπ/L.
    k: Vec<f64>,
    load_factor: f64,
}

impl ModalBridge {
    /// Validates `params` and precomputes the modal frequencies.
    pub fn new(params: BridgeParams) -> Result<Self> {
        params.validate("bridge.")?;
        let omega = (1..=params.n_modes).map(|n| params.omega(n)).collect();
        let rate = (1..=params.n_modes)
            .map(|n| params.damping_rate(n))
            .collect();
        let load_factor = 2.0 / (params.mass_per_length * params.length);
        let k = (1..=params.n_modes)
            .map(|n| n as f64 * PI / params.length)
            .collect();
        Ok(ModalBridge {
            params,
            omega,
            rate,
            k,
            load_factor,
        })
    }

    pub fn params(&self) -> &BridgeParams {
        &self.params
    }
    pub fn n_modes(&self) -> usize {
        self.omega.len()
    }
    /// ω_n for n = 1..N (index 0 is mode 1).
    pub fn omegas(&self) -> &[f64] {
        &self.omega
    }
    /// Damping rates r_n = 2 ζ_n ω_n for n = 1..N (index 0 is mode 1): c/m for every mode, or
    /// 2 ζ ω_n.
    pub fn damping_rates(&self) -> &[f64] {
        &self.rate
    }
    /// 2/(mL): modal load per unit of force times mode shape.
    pub fn load_factor(&self) -> f64 {
        self.load_factor
    }
    /// True when `x` lies on the span [0, L].
    #[inline]
    pub fn on_span(&self, x: f64) -> bool {
        (0.0..=self.params.length).contains(&x)
    }

    /// Wave numbers k_n = nπ/L, n = 1..N (index 0 is mode 1).
    pub fn wavenumbers(&self) -> &[f64] {
        &self.k
    }

    /// x-derivatives 0..=3 of mode shape `n` (1-based) at `x`: sin(k x), k cos(k x), −k² sin(k x),
    /// −k³ cos(k x) with k = nπ/L; zero off the span.
    #[inline]
    pub fn shape_derivatives(&self, n: usize, x: f64) -> [f64; 4] {
        if !self.on_span(x) {
            return [0.0; 4];
        }
        let k = self.k[n - 1];
        let (s, c) = (k * x).sin_cos();
        [s, k * c, -k * k * s, -k * k * k * c]
    }

    /// Mode shape of mode `n` (1-based) and its first two x-derivatives at `x`; zero off the span.
    pub fn shape(&self, n: usize, x: f64) -> (f64, f64, f64) {
        if !self.on_span(x) {
            return (0.0, 0.0, 0.0);
        }
        let k = n as f64 * PI / self.params.length;
        let (s, c) = (k * x).sin_cos();
        (s, k * c, -k * k * s)
    }

    /// Deflection w(x) for modal coordinates `q`.
    pub fn deflection(&self, q: &[f64], x: f64) -> f64 {
        (1..=q.len()).map(|n| q[n - 1] * self.shape(n, x).0).sum()
    }

    /// Deflection and its total time derivative seen by a contact at `x` moving at `vx`:
    /// w = Σ q φ(x), ẇ = Σ (q̇ φ(x) + q φ'(x) vx) (the convective term included).
    pub fn contact_kinematics(&self, q: &[f64], qd: &[f64], x: f64, vx: f64) -> (f64, f64) {
        if !self.on_span(x) {
            return (0.0, 0.0);
        }
        let mut w = 0.0;
        let mut wd = 0.0;
        for n in 1..=q.len() {
            let (p, dp, _) = self.shape(n, x);
            w += q[n - 1] * p;
            wd += qd[n - 1] * p + q[n - 1] * dp * vx;
        }
        (w, wd)
    }

    /// Second total time derivative of w at a contact moving at constant `vx`:
    /// Σ (q̈ φ + 2 q̇ φ' vx + q φ'' vx²).
    pub fn contact_acceleration(&self, q: &[f64], qd: &[f64], qdd: &[f64], x: f64, vx: f64) -> f64 {
        if !self.on_span(x) {
            return 0.0;
        }
        (1..=q.len())
            .map(|n| {
                let (p, dp, ddp) = self.shape(n, x);
                qdd[n - 1] * p + 2.0 * qd[n - 1] * dp * vx + q[n - 1] * ddp * vx * vx
            })
            .sum()
    }

    /// Adds the modal forces (2/(mL)) F φ_n(x) of `load` into `out` (length N).
    pub fn add_modal_load(&self, load: PointLoad, out: &mut [f64]) {
        if !self.on_span(load.x) {
            return;
        }
        for (n, o) in out.iter_mut().enumerate() {
            *o += self.load_factor * load.force * self.shape(n + 1, load.x).0;
        }
    }

    /// Modal accelerations q̈ for state (q, q̇) under `loads`.
    pub fn modal_accelerations(&self, q: &[f64], qd: &[f64], loads: &[PointLoad], qdd: &mut [f64]) {
        for n in 0..q.len() {
            qdd[n] = -self.rate[n] * qd[n] - self.omega[n] * self.omega[n] * q[n];
        }
        for l in loads {
            self.add_modal_load(*l, qdd);
        }
    }

    /// The exact single-mode oscillators (one per mode).
    pub fn oscillators(&self) -> Vec<Oscillator> {
        self.omega
            .iter()
            .zip(&self.rate)
            .map(|(w, r)| Oscillator {
                omega0_sq: w * w,
                a: 0.5 * r,
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn f1_sets_the_first_frequency_and_zeta_the_ratio_of_every_mode() {
        // The EN 1991-2 sweep bridge of the sweep issue: L = 15 m, m = 20 t/m, f1 = 6 Hz, ζ = 1.35 %.
        let p = BridgeParams {
            length: 15.0,
            mass_per_length: 20_000.0,
            f1: Some(6.0),
            zeta: Some(0.0135),
            n_modes: 3,
            ..Default::default()
        };
        p.validate("").unwrap();
        for n in 1..=3 {
            let f = p.omega(n) / (2.0 * PI);
            assert!(
                (f - 6.0 * (n * n) as f64).abs() < 1e-12 * f,
                "mode {n}: {f} Hz"
            );
            assert!((p.damping_ratio(n) - 0.0135).abs() < 1e-15);
        }
        let b = ModalBridge::new(p.clone()).unwrap();
        assert!((b.damping_rates()[2] - 2.0 * 0.0135 * p.omega(3)).abs() < 1e-12);
        // Without zeta the seed's mass-proportional c: ζ_n = c / (2 m ω_n) falls with the mode
        // (seed Table 1: ζ_1 ≈ 1.13 % from c = 1744 N s/m², m = 2971 kg/m, f1 = 4.137 Hz).
        let seed = BridgeParams::default();
        let z1 = seed.damping_ratio(1);
        assert!((z1 - 1744.0 / (2.0 * 2971.0 * seed.omega(1))).abs() < 1e-15);
        assert!((0.0112..0.0114).contains(&z1), "{z1}");
        assert!((seed.damping_ratio(2) - z1 / 4.0).abs() < 1e-15);
    }

    #[test]
    fn a_damping_ratio_of_one_or_more_is_refused() {
        for z in [1.0, 1.5, -0.1, f64::NAN] {
            let p = BridgeParams {
                zeta: Some(z),
                ..Default::default()
            };
            let e = p.validate("bridge.").unwrap_err().to_string();
            assert!(e.contains("bridge.zeta"), "{z}: {e}");
        }
        let p = BridgeParams {
            f1: Some(0.0),
            ..Default::default()
        };
        assert!(p
            .validate("bridge.")
            .unwrap_err()
            .to_string()
            .contains("bridge.f1"));
    }

    #[test]
    fn seed_frequency_and_static_values() {
        let p = BridgeParams::default();
        // docs/design.md §1: f1 from E, I, m is 4.137 Hz; M g L³/(48 E I) = 5.62 mm.
        assert!((p.omega(1) / (2.0 * PI) - 4.137).abs() < 1e-3);
        assert!((p.static_midspan(17_000.0 * 9.81) - 5.62e-3).abs() < 5e-6);
    }

    #[test]
    fn validation_names_the_field() {
        let p = BridgeParams {
            second_moment: -1.0,
            ..Default::default()
        };
        let e = p.validate("bridge.").unwrap_err().to_string();
        assert!(e.contains("bridge.I"), "{e}");
        let p = BridgeParams {
            n_modes: 0,
            ..Default::default()
        };
        assert!(p.validate("").unwrap_err().to_string().contains("n_modes"));
        let p = BridgeParams {
            damping: f64::NAN,
            ..Default::default()
        };
        assert!(p.validate("").is_err());
    }

    #[test]
    fn off_span_contact_sees_rigid_track() {
        let b = ModalBridge::new(BridgeParams {
            n_modes: 3,
            ..Default::default()
        })
        .unwrap();
        let q = [1.0, 0.5, 0.2];
        assert_eq!(b.contact_kinematics(&q, &q, -0.1, 10.0), (0.0, 0.0));
        assert_eq!(b.contact_kinematics(&q, &q, 30.01, 10.0), (0.0, 0.0));
        let mut out = [0.0; 3];
        b.add_modal_load(
            PointLoad {
                x: 31.0,
                force: 1e5,
            },
            &mut out,
        );
        assert_eq!(out, [0.0; 3]);
    }
}
