//! The vehicle with a wheel (docs/design.md §1): body u and wheel z on the suspension (k, c_v), the
//! wheel on the track through a unilateral linearised Hertz spring k_h, and its exact step under a
//! prescribed track motion (for the Vehicle FMU).
//!
//! ```text
//! M ü   = − k (u − z) − c_v (u̇ − ż)
//! m_w z̈ =   k (u − z) + c_v (u̇ − ż) + (M + m_w) g − F
//! F     = max(0, (M + m_w) g + k_h (z − w_c))        (the force on the track)
//! ```
//!
//! In contact the system is linear, x' = A_c x + e₄ k_h w_c(τ)/m_w (the preload cancels gravity);
//! in the air it is linear too, x' = A_a x + e₄ (M + m_w) g / m_w. Over a step the track moves as
//! a quadratic w_c(τ) = w₀ + w₁ τ + w₂ τ²/2 (what an FMU knows of its input), so each piece has the
//! exact solution x(h) = e^{hA} x₀ + Σ_k β_k h^{k+1} φ_{k+1}(hA) e₄, with the φ-functions read off
//! one exponential of a 7×7 augmented matrix ([`Propagator`]). [`WheelStepper`] steps that way
//! and switches sides where the unclamped force (M + m_w) g + k_h (z − w_c) changes sign: the
//! root is found by bisection on the exact solution, so the step has no time-discretisation error
//! at all, only round-off (1e-13 of the response in the tests) — far below any coupling error.

use nalgebra::{SMatrix, SVector};

use super::sdof::bounded_substeps;
use super::vehicle::VehicleParams;
use vbi_core::{Error, Result};

/// Body and wheel: u, u̇, z, ż (m, m/s; downward from the static equilibrium) and the side of the
/// contact.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WheelState {
    pub u: f64,
    pub ud: f64,
    pub z: f64,
    pub zd: f64,
    /// The wheel is on the track (the unclamped contact force is ≥ 0).
    pub in_contact: bool,
}

impl Default for WheelState {
    /// At rest in the static equilibrium, in contact.
    fn default() -> Self {
        WheelState {
            u: 0.0,
            ud: 0.0,
            z: 0.0,
            zd: 0.0,
            in_contact: true,
        }
    }
}

impl WheelState {
    fn vector(&self) -> SVector<f64, 4> {
        SVector::from([self.u, self.ud, self.z, self.zd])
    }
    fn set(&mut self, x: &SVector<f64, 4>) {
        (self.u, self.ud, self.z, self.zd) = (x[0], x[1], x[2], x[3]);
    }
    /// All values finite.
    pub fn is_finite(&self) -> bool {
        [self.u, self.ud, self.z, self.zd]
            .iter()
            .all(|v| v.is_finite())
    }
}

/// A loss or a return of contact inside a step: `tau` into the step, `lost` (lift-off) or not.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactChange {
    pub tau: f64,
    pub lost: bool,
}

/// The exact solution of one side over a step of length h: x(h) = e x₀ + Σ_k β_k c_k.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Propagator {
    e: SMatrix<f64, 4, 4>,
    /// h^{k+1} φ_{k+1}(hA) e₄, k = 0, 1, 2.
    c: [SVector<f64, 4>; 3],
}

impl Propagator {
    /// For x' = A x + e₄ (β₀ + β₁ τ + β₂ τ²/2) over `h`: the exponential of h [[A, e₄ 0 0],
    /// [0, N]] with N the 3×3 shift (its top-right block is [h φ₁ e₄, h² φ₂ e₄, h³ φ₃ e₄]).
    pub fn new(a: &SMatrix<f64, 4, 4>, h: f64) -> Self {
        let mut z = SMatrix::<f64, 7, 7>::zeros();
        z.fixed_view_mut::<4, 4>(0, 0).copy_from(a);
        z[(3, 4)] = 1.0;
        z[(4, 5)] = 1.0;
        z[(5, 6)] = 1.0;
        let ez = (z * h).exp();
        Propagator {
            e: ez.fixed_view::<4, 4>(0, 0).into(),
            c: [4, 5, 6].map(|j| ez.fixed_view::<4, 1>(0, j).into()),
        }
    }

    /// x(h) from x₀ under the forcing coefficients β (of e₄).
    #[inline]
    pub fn apply(&self, x: &SVector<f64, 4>, beta: [f64; 3]) -> SVector<f64, 4> {
        self.e * x + self.c[0] * beta[0] + self.c[1] * beta[1] + self.c[2] * beta[2]
    }
}

/// Most contact changes in one step (more: the contact chatters, and the step is refused).
pub const MAX_CHANGES_PER_STEP: usize = 1000;

/// Exact stepping of the body and wheel under a track motion that is a quadratic over the step,
/// switching between contact and flight at the roots of the unclamped contact force.
#[derive(Clone, Debug)]
pub struct WheelStepper {
    params: VehicleParams,
    g: f64,
    /// System matrices in contact and in the air.
    a: [SMatrix<f64, 4, 4>; 2],
    /// Largest piece: an eighth of the fastest period (sign changes are looked for at its ends).
    hmax: f64,
    /// (bits of h, side, propagator) of the last few lengths.
    cache: Vec<(u64, bool, Propagator)>,
}

impl WheelStepper {
    /// The stepper of a vehicle with a wheel (`params.has_wheel()`), gravity `g`.
    pub fn new(params: &VehicleParams, g: f64) -> Result<Self> {
        params.validate("")?;
        if !params.has_wheel() {
            return Err(Error::param(
                "m_w",
                "the wheel stepper needs a wheel (m_w > 0 and k_h > 0)",
            ));
        }
        let (m, mw) = (params.mass, params.wheel_mass);
        let (k, c, kh) = (params.stiffness, params.damping, params.contact_stiffness);
        let side = |kh: f64| {
            SMatrix::<f64, 4, 4>::from_row_slice(&[
                0.0,
                1.0,
                0.0,
                0.0,
                -k / m,
                -c / m,
                k / m,
                c / m,
                0.0,
                0.0,
                0.0,
                1.0,
                k / mw,
                c / mw,
                -(k + kh) / mw,
                -c / mw,
            ])
        };
        Ok(WheelStepper {
            params: params.clone(),
            g,
            a: [side(kh), side(0.0)],
            hmax: std::f64::consts::FRAC_PI_4 / params.omega_max(),
            cache: Vec::new(),
        })
    }

    pub fn params(&self) -> &VehicleParams {
        &self.params
    }

    /// The propagator of one side over `h` (cached for the last few lengths).
    fn propagator(&mut self, contact: bool, h: f64) -> Propagator {
        let key = h.to_bits();
        if let Some(e) = self.cache.iter().find(|e| e.0 == key && e.1 == contact) {
            return e.2;
        }
        let p = Propagator::new(&self.a[usize::from(!contact)], h);
        if self.cache.len() >= 8 {
            self.cache.remove(0);
        }
        self.cache.push((key, contact, p));
        p
    }

    /// Forcing coefficients of e₄ for a piece starting `t0` into the step of a track
    /// w(τ) = w₀ + w₁ τ + w₂ τ²/2 (re-expanded at t0).
    fn beta(&self, contact: bool, w: [f64; 3], t0: f64) -> [f64; 3] {
        let p = &self.params;
        if !contact {
            return [p.total_mass() * self.g / p.wheel_mass, 0.0, 0.0];
        }
        let r = p.contact_stiffness / p.wheel_mass;
        let (w0, w1) = (w[0] + w[1] * t0 + 0.5 * w[2] * t0 * t0, w[1] + w[2] * t0);
        [r * w0, r * w1, r * w[2]]
    }

    /// The unclamped contact force and its rate at `tau` into the step.
    fn contact_force(&self, x: &SVector<f64, 4>, w: [f64; 3], tau: f64) -> (f64, f64) {
        let p = &self.params;
        let wt = w[0] + w[1] * tau + 0.5 * w[2] * tau * tau;
        let wdt = w[1] + w[2] * tau;
        (
            p.unclamped_wheel_force(self.g, x[2], wt),
            p.contact_stiffness * (x[3] - wdt),
        )
    }

    /// Advances `s` over [0, h] under the track w(τ) = w₀ + w₁ τ + w₂ τ²/2 (`w` = [w₀, w₁, w₂]);
    /// every loss or return of contact is passed to `on_change`. On an error `s` is unchanged.
    pub fn advance(
        &mut self,
        s: &mut WheelState,
        h: f64,
        w: [f64; 3],
        on_change: &mut dyn FnMut(ContactChange),
    ) -> Result<()> {
        let pieces = bounded_substeps(h, self.hmax, 16, || {
            format!(
                "fastest vehicle frequency {:.3e} rad/s from k_h = {:e} N/m, m_w = {:e} kg",
                self.params.omega_max(),
                self.params.contact_stiffness,
                self.params.wheel_mass
            )
        })?;
        let hp = h / pieces as f64;
        let mut st = *s;
        let mut changes = Vec::new();
        for i in 0..pieces {
            let t0 = i as f64 * hp;
            let t1 = if i + 1 == pieces { h } else { t0 + hp };
            self.advance_piece(&mut st, (t0, t1), w, &mut changes)?;
        }
        if !st.is_finite() {
            return Err(Error::Solver(format!(
                "the wheel state became non-finite over a step of {h:e} s"
            )));
        }
        *s = st;
        changes.into_iter().for_each(on_change);
        Ok(())
    }

    /// One piece [t0, t1] of a step: exact on the current side; where the unclamped force
    /// changes sign at the end (or its cubic Hermite interpolant dips across zero inside), the
    /// root is found by bisection on the exact solution, the side switched, and the rest taken.
    fn advance_piece(
        &mut self,
        st: &mut WheelState,
        (mut t0, t1): (f64, f64),
        w: [f64; 3],
        changes: &mut Vec<ContactChange>,
    ) -> Result<()> {
        // Bounded by MAX_CHANGES_PER_STEP: every pass but the last records a change.
        loop {
            let x0 = st.vector();
            let len = t1 - t0;
            if len <= 0.0 {
                return Ok(());
            }
            let side = st.in_contact;
            let beta = self.beta(side, w, t0);
            let prop = self.propagator(side, len);
            let x1 = prop.apply(&x0, beta);
            let Some(s) = self.crossing(&x0, &x1, side, w, (t0, len)) else {
                st.set(&x1);
                return Ok(());
            };
            // Land on the far side of the root, then switch.
            let xs = Propagator::new(&self.a[usize::from(!side)], s).apply(&x0, beta);
            st.set(&xs);
            st.in_contact = !side;
            t0 += s;
            changes.push(ContactChange {
                tau: t0,
                lost: side,
            });
            if changes.len() > MAX_CHANGES_PER_STEP {
                return Err(Error::Solver(format!(
                    "the wheel changes contact more than {MAX_CHANGES_PER_STEP} times in one \
                     step (it chatters); take shorter steps"
                )));
            }
        }
    }

    /// The length s ∈ (0, len] after which the piece from `x0` at `t0` has left its side, if it
    /// does within the piece (sign at the end, or a dip of the Hermite interpolant of the force).
    fn crossing(
        &self,
        x0: &SVector<f64, 4>,
        x1: &SVector<f64, 4>,
        side: bool,
        w: [f64; 3],
        (t0, len): (f64, f64),
    ) -> Option<f64> {
        let (f0, df0) = self.contact_force(x0, w, t0);
        let (f1, df1) = self.contact_force(x1, w, t0 + len);
        let left = |f: f64| if side { f < 0.0 } else { f > 0.0 };
        let (hi, _) = if left(f1) {
            (len, ())
        } else {
            // A dip inside: the Hermite cubic of (f, ḟ) over the piece, sampled.
            let dip = (1..16).map(|k| k as f64 / 16.0).find(|&th| {
                let (h00, h10) = (
                    (1.0 + 2.0 * th) * (1.0 - th) * (1.0 - th),
                    th * (1.0 - th) * (1.0 - th),
                );
                let (h01, h11) = (th * th * (3.0 - 2.0 * th), th * th * (th - 1.0));
                left(h00 * f0 + h10 * len * df0 + h01 * f1 + h11 * len * df1)
            })?;
            // The exact solution must confirm it.
            let s = dip * len;
            let beta = self.beta(side, w, t0);
            let xs = Propagator::new(&self.a[usize::from(!side)], s).apply(x0, beta);
            if !left(self.contact_force(&xs, w, t0 + s).0) {
                return None;
            }
            (s, ())
        };
        let beta = self.beta(side, w, t0);
        let a = self.a[usize::from(!side)];
        let (mut lo, mut hi) = (0.0, hi);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if hi - lo <= 1e-13 * len || mid <= lo || mid >= hi {
                break;
            }
            let xm = Propagator::new(&a, mid).apply(x0, beta);
            if left(self.contact_force(&xm, w, t0 + mid).0) {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        Some(hi)
    }

    /// The response of a perturbation over `h` (for a step's directional derivatives): from
    /// rest, without gravity, on one side (`contact`), under the track shifted by the constant
    /// `dw`: (δu, δu̇, δz, δż) at h. The equations are linear on each side, so this is the
    /// derivative of the step's end state with respect to a shift of the track held over it.
    pub fn perturbation(&mut self, contact: bool, h: f64, dw: f64) -> [f64; 4] {
        let p = self.propagator(contact, h);
        let beta = match contact {
            true => self.params.contact_stiffness / self.params.wheel_mass * dw,
            false => 0.0,
        };
        let x = p.apply(&SVector::<f64, 4>::zeros(), [beta, 0.0, 0.0]);
        [x[0], x[1], x[2], x[3]]
    }

    /// Body and wheel accelerations now, with the track at `w` (in contact the force follows
    /// the state; in the air it is 0).
    pub fn accelerations(&self, s: &WheelState, w: f64) -> (f64, f64) {
        let f = self.force(s, w);
        self.params
            .wheel_accelerations(self.g, [s.u, s.ud, s.z, s.zd], f)
    }

    /// The force on the track now: the unclamped force in contact (≥ 0 but for round-off at a
    /// root), 0 in the air.
    pub fn force(&self, s: &WheelState, w: f64) -> f64 {
        if s.in_contact {
            self.params.unclamped_wheel_force(self.g, s.z, w).max(0.0)
        } else {
            0.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn wheel() -> VehicleParams {
        VehicleParams::default().with_preset_wheel()
    }

    /// RK4 with tiny steps on the same piecewise system (sides switched at the sign of the
    /// unclamped force, the max(0, ·) form).
    fn reference(p: &VehicleParams, x: [f64; 4], h: f64, w: [f64; 3], n: usize) -> [f64; 4] {
        let g = 9.81;
        let f = |tau: f64, y: [f64; 4]| {
            let wt = w[0] + w[1] * tau + 0.5 * w[2] * tau * tau;
            let force = p.unclamped_wheel_force(g, y[2], wt).max(0.0);
            let (a, b) = p.wheel_accelerations(g, y, force);
            [y[1], a, y[3], b]
        };
        let dt = h / n as f64;
        let mut y = x;
        for i in 0..n {
            let t = i as f64 * dt;
            let add = |y: [f64; 4], k: [f64; 4], s: f64| std::array::from_fn(|j| y[j] + s * k[j]);
            let k1 = f(t, y);
            let k2 = f(t + dt / 2.0, add(y, k1, dt / 2.0));
            let k3 = f(t + dt / 2.0, add(y, k2, dt / 2.0));
            let k4 = f(t + dt, add(y, k3, dt));
            y = std::array::from_fn(|j| {
                y[j] + dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
            });
        }
        y
    }

    #[test]
    fn at_rest_on_a_still_track_nothing_moves() {
        let mut st = WheelStepper::new(&wheel(), 9.81).unwrap();
        let mut s = WheelState::default();
        for _ in 0..100 {
            st.advance(&mut s, 1e-3, [0.0; 3], &mut |_| panic!("no change"))
                .unwrap();
        }
        assert_eq!(s, WheelState::default());
        assert!((st.force(&s, 0.0) - wheel().total_mass() * 9.81).abs() < 1e-9);
    }

    #[test]
    fn the_exact_step_matches_a_fine_reference_in_contact() {
        // A track rising and falling (quadratic over each 2 ms step, as an FMU input).
        let p = wheel();
        let mut st = WheelStepper::new(&p, 9.81).unwrap();
        let mut s = WheelState::default();
        let h = 2e-3;
        let w = [1e-5, 2e-3, -1.5];
        st.advance(&mut s, h, w, &mut |_| panic!("stays in contact"))
            .unwrap();
        let r = reference(&p, [0.0; 4], h, w, 20_000);
        for (a, b) in [s.u, s.ud, s.z, s.zd].iter().zip(r) {
            assert!((a - b).abs() < 1e-12 * (1.0 + b.abs() * 1e3), "{a} vs {b}");
        }
    }

    #[test]
    fn a_track_that_drops_faster_than_gravity_lifts_the_wheel_and_it_lands_again() {
        // The track falls away with 12 g for 5 ms: the wheel, pushed down by its weight and the
        // body's (about 8.7 g on 2200 kg), cannot follow and flies.
        let p = wheel();
        let mut st = WheelStepper::new(&p, 9.81).unwrap();
        let mut s = WheelState::default();
        let mut changes = Vec::new();
        let h = 1e-3;
        let mut x = [0.0; 4];
        for k in 0..40 {
            let t = k as f64 * h;
            // w = 6 g t² for t < 5 ms, then constant (the steps end on the change).
            let g12 = 12.0 * 9.81;
            let a = if t < 0.005 { g12 } else { 0.0 };
            let tt = t.min(0.005);
            let w = [0.5 * g12 * tt * tt, g12 * tt, a];
            st.advance(&mut s, h, w, &mut |c| {
                changes.push(ContactChange {
                    tau: t + c.tau,
                    ..c
                })
            })
            .unwrap();
            // The reference's own error: it steps across the kinks (4000 sub-steps per step gave
            // 3e-8 m/s at step 37 after three bounces, 40000 give 1e-9): the exact step is the
            // accurate one.
            x = reference(&p, x, h, w, 40000);
            for (a, b) in [s.u, s.ud, s.z, s.zd].iter().zip(x) {
                assert!(
                    (a - b).abs() < 1e-8 * (1.0 + b.abs()),
                    "step {k}: {a} vs {b}"
                );
            }
        }
        assert!(changes.len() >= 2, "{changes:?}");
        assert!(changes[0].lost && !changes[1].lost, "{changes:?}");
        // It lifts off within the first steps (the wheel's own contact mode is ~160 Hz).
        assert!(changes[0].tau < 5e-3, "{changes:?}");
    }
}
