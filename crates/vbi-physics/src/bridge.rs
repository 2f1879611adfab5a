//! Simply supported Euler–Bernoulli beam in modal (Bubnov–Galerkin) form with N sine modes.
//!
//! w(x,t) = Σ q_n(t) sin(nπx/L);  q̈_n + r_n q̇_n + ω_n² q_n = (2/(mL)) Σ_j F_j φ_n(x_j),
//! ω_n = (nπ/L)² √(EI/m), with the damping rate r_n = c/m (mass-proportional `c`, the seed's) or
//! r_n = 2 ζ ω_n (one damping ratio `zeta` for every mode, as EN 1991-2 uses it). `f1` may replace
//! E and I: EI = m (2 L² f1 / π)². A contact outside [0, L] is on rigid track: w = 0 and no load.

use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

use super::sdof::{substeps, Oscillator, StepperCache, GAUSS4_NODES, NODES};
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
        Ok(ModalBridge {
            params,
            omega,
            rate,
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
    pub fn on_span(&self, x: f64) -> bool {
        (0.0..=self.params.length).contains(&x)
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

/// Exact modal time stepping of the bridge under one moving contact, for the Bridge FMU.
///
/// Each mode is advanced by its exact [`Stepper`](super::sdof::Stepper); the contact load is sampled at the Gauss nodes of
/// each sub-step. Sub-steps are split where the contact enters or leaves the span, so the kink in the
/// load does not spoil the accuracy. Steppers are cached per sub-step length.
#[derive(Clone, Debug)]
pub struct ModalStepper {
    cache: StepperCache,
    fbuf: Vec<[f64; NODES]>,
    /// For a contact at constant speed v over a piece of length h: (cos, sin) of
    /// k_n v (c_i − c_0) h per mode n and Gauss node i, so the shapes at the four nodes follow from
    /// one sine and cosine per mode at the first node (angle addition). Key: bits of (v, h).
    rot: Vec<[[f64; 2]; NODES]>,
    rot_key: Option<[u64; 2]>,
    /// Wavenumbers k_n = n π / L of the bridge this stepper was made for.
    k: Vec<f64>,
}

impl ModalStepper {
    pub fn new(bridge: &ModalBridge) -> Self {
        ModalStepper {
            cache: StepperCache::new(bridge.oscillators()),
            fbuf: vec![[0.0; NODES]; bridge.n_modes()],
            rot: vec![[[1.0, 0.0]; NODES]; bridge.n_modes()],
            rot_key: None,
            k: (1..=bridge.n_modes())
                .map(|n| n as f64 * PI / bridge.params().length)
                .collect(),
        }
    }

    /// Largest sub-step that keeps the moving load's variation well resolved: the load on mode N
    /// oscillates at N π vx / L, and the forcing interpolant needs a fraction of a radian per sub-step.
    pub fn max_substep(bridge: &ModalBridge, vx: f64) -> f64 {
        let rate = bridge.n_modes() as f64 * PI * vx.abs() / bridge.params().length;
        if rate > 0.0 {
            (0.25 / rate).min(1.0e-3)
        } else {
            1.0e-3
        }
    }

    /// Advances (q, q̇) over [0, h] with the contact load `load(τ)` for τ in [0, h].
    /// The path x(τ) must be monotone over the step (constant-speed contacts are).
    pub fn advance(
        &mut self,
        bridge: &ModalBridge,
        q: &mut [f64],
        qd: &mut [f64],
        h: f64,
        load: impl FnMut(f64) -> PointLoad,
    ) {
        self.advance_at_speed(bridge, q, qd, h, None, load)
    }

    /// As [`ModalStepper::advance`]; `speed` = Some(v) promises x(τ) = x(0) + v τ, which lets the
    /// shapes at the Gauss nodes come from one sine and cosine per mode and piece (the node values
    /// then differ from direct evaluation by round-off only).
    pub fn advance_at_speed(
        &mut self,
        bridge: &ModalBridge,
        q: &mut [f64],
        qd: &mut [f64],
        h: f64,
        speed: Option<f64>,
        mut load: impl FnMut(f64) -> PointLoad,
    ) {
        let x0 = load(0.0).x;
        let vx_est = (load(h).x - x0) / h;
        let hmax = Self::max_substep(bridge, vx_est);
        let nsub = substeps(h, hmax);
        let hs = h / nsub as f64;
        let length = bridge.params().length;
        for s in 0..nsub {
            let t0 = s as f64 * hs;
            let xa = load(t0).x;
            let xb = load(t0 + hs).x;
            if xa * xb >= 0.0 && (xa - length) * (xb - length) >= 0.0 {
                // No crossing of an edge: one piece (the same arithmetic as the general case).
                let end = t0 + hs;
                if end > t0 {
                    self.advance_piece(bridge, q, qd, (t0, end - t0), speed, &mut load);
                }
                continue;
            }
            // Split the sub-step where the contact crosses x = 0 or x = L.
            let mut cuts: Vec<f64> = Vec::new();
            for edge in [0.0, length] {
                if (xa - edge) * (xb - edge) < 0.0 {
                    cuts.push(find_crossing(&mut load, t0, t0 + hs, edge));
                }
            }
            cuts.sort_by(f64::total_cmp);
            let mut start = t0;
            for end in cuts.into_iter().chain(std::iter::once(t0 + hs)) {
                if end > start {
                    self.advance_piece(bridge, q, qd, (start, end - start), speed, &mut load);
                }
                start = end;
            }
        }
    }

    fn advance_piece(
        &mut self,
        bridge: &ModalBridge,
        q: &mut [f64],
        qd: &mut [f64],
        (t0, h): (f64, f64),
        speed: Option<f64>,
        load: &mut impl FnMut(f64) -> PointLoad,
    ) {
        let nodes = GAUSS4_NODES.map(|c| load(t0 + c * h));
        if let Some(v) = speed {
            if nodes.iter().all(|l| bridge.on_span(l.x)) {
                self.fill_at_speed(bridge, v, h, &nodes);
                let st = self.cache.get(h);
                for n in 0..q.len() {
                    st[n].step(&mut q[n], &mut qd[n], &self.fbuf[n]);
                }
                return;
            }
        }
        for f in self.fbuf.iter_mut() {
            *f = [0.0; NODES];
        }
        for (i, l) in nodes.iter().enumerate() {
            if bridge.on_span(l.x) {
                for (n, f) in self.fbuf.iter_mut().enumerate() {
                    f[i] = bridge.load_factor() * l.force * bridge.shape(n + 1, l.x).0;
                }
            }
        }
        let st = self.cache.get(h);
        for n in 0..q.len() {
            st[n].step(&mut q[n], &mut qd[n], &self.fbuf[n]);
        }
    }
}

impl ModalStepper {
    /// The modal forces at the Gauss nodes of a piece of length `h` with every node on the span
    /// and the contact at speed `v`: φ_n(x_i) = sin(k_n x_0 + k_n v (c_i − c_0) h) by angle
    /// addition from sin and cos of k_n x_0, with the rotations cached per (v, h).
    fn fill_at_speed(&mut self, bridge: &ModalBridge, v: f64, h: f64, nodes: &[PointLoad; NODES]) {
        let key = [v.to_bits(), h.to_bits()];
        if self.rot_key != Some(key) {
            for (&k, r) in self.k.iter().zip(self.rot.iter_mut()) {
                for (i, ri) in r.iter_mut().enumerate() {
                    let (s, c) = (k * v * (GAUSS4_NODES[i] - GAUSS4_NODES[0]) * h).sin_cos();
                    *ri = [c, s];
                }
            }
            self.rot_key = Some(key);
        }
        let lf = bridge.load_factor();
        let x0 = nodes[0].x;
        for ((&k, f), r) in self.k.iter().zip(self.fbuf.iter_mut()).zip(&self.rot) {
            let (s0, c0) = (k * x0).sin_cos();
            for i in 0..NODES {
                let phi = if i == 0 {
                    s0
                } else {
                    s0 * r[i][0] + c0 * r[i][1]
                };
                f[i] = lf * nodes[i].force * phi;
            }
        }
    }
}

/// The time in [a, b] where the load path crosses `edge` (bisection; the path is monotone).
pub(crate) fn find_crossing(
    load: &mut impl FnMut(f64) -> PointLoad,
    mut a: f64,
    mut b: f64,
    edge: f64,
) -> f64 {
    let fa = load(a).x - edge;
    for _ in 0..200 {
        let m = 0.5 * (a + b);
        if m <= a || m >= b {
            break;
        }
        if (load(m).x - edge) * fa > 0.0 {
            a = m;
        } else {
            b = m;
        }
    }
    0.5 * (a + b)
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

    #[test]
    fn modal_stepper_reproduces_fryba_moving_force() {
        let params = BridgeParams {
            damping: 0.0,
            n_modes: 3,
            ..Default::default()
        };
        let b = ModalBridge::new(params.clone()).unwrap();
        let v = 160.0 / 3.6;
        let p = 17_000.0 * 9.81;
        let mut st = ModalStepper::new(&b);
        let mut q = vec![0.0; 3];
        let mut qd = vec![0.0; 3];
        let h = 0.004;
        let mut t = 0.0;
        while t + h <= params.length / v {
            st.advance(&b, &mut q, &mut qd, h, |s| PointLoad {
                x: v * (t + s),
                force: p,
            });
            t += h;
        }
        for n in 1..=3 {
            let exact = crate::closed_form::fryba_modal(&params, p, v, n, t);
            assert!(
                (q[n - 1] - exact).abs() < 1e-10 * 5.6e-3,
                "mode {n}: {} vs {exact}",
                q[n - 1]
            );
        }
    }

    #[test]
    fn constant_speed_path_matches_direct_shapes_to_round_off() {
        // The angle-addition shapes of advance_at_speed against the direct sines of advance, for
        // a contact that enters and leaves the span (pieces off the span and split at the edges
        // take the direct path) with a varying force and damping, 10 modes.
        let params = BridgeParams {
            n_modes: 10,
            ..Default::default()
        };
        let b = ModalBridge::new(params.clone()).unwrap();
        let v = 160.0 / 3.6;
        let x0 = -3.3;
        let (mut a, mut b_) = (ModalStepper::new(&b), ModalStepper::new(&b));
        let (mut qa, mut qda) = (vec![0.0; 10], vec![0.0; 10]);
        let (mut qb, mut qdb) = (vec![0.0; 10], vec![0.0; 10]);
        let h = 0.001;
        let mut peak = 0.0f64;
        let mut diff = 0.0f64;
        for k in 0..900 {
            let t = k as f64 * h;
            let load = |s: f64| PointLoad {
                x: x0 + v * (t + s),
                force: 1.6e5 * (1.0 + 0.1 * (3.0 * (t + s)).sin()),
            };
            a.advance(&b, &mut qa, &mut qda, h, load);
            b_.advance_at_speed(&b, &mut qb, &mut qdb, h, Some(v), load);
            for (x, y) in qa.iter().zip(&qb) {
                peak = peak.max(x.abs());
                diff = diff.max((x - y).abs());
            }
        }
        assert!(peak > 1e-4, "{peak}");
        assert!(diff <= 1e-12 * peak, "{diff} vs peak {peak}");
    }
}
