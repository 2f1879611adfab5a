//! Moving contacts over one step: the path (position and force as Taylor polynomials in the time
//! into the step) and the time derivatives of a mode shape seen along it.
//!
//! A contact over a step of length h is x(τ) = x0 + ẋ τ + ẍ τ²/2 and F(τ) = F0 + Ḟ τ + F̈ τ²/2,
//! τ ∈ [0, h]: what an FMU sees between two communication points (inputs and their derivatives),
//! and, with ẍ = Ḟ = F̈ = 0, an axle of a train.

use super::bridge::PointLoad;

/// The motion and force of one contact over a step, as Taylor coefficients at the step start.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContactPath {
    /// x, ẋ, ẍ (m, m/s, m/s²).
    pub x: [f64; 3],
    /// F, Ḟ, F̈ (N, N/s, N/s²), positive downward.
    pub f: [f64; 3],
}

impl ContactPath {
    /// A force `force` moving at constant `speed` from `x`.
    pub fn constant(x: f64, speed: f64, force: f64) -> Self {
        ContactPath {
            x: [x, speed, 0.0],
            f: [force, 0.0, 0.0],
        }
    }

    /// Position and force at τ into the step.
    #[inline]
    pub fn load(&self, tau: f64) -> PointLoad {
        PointLoad {
            x: self.x[0] + self.x[1] * tau + 0.5 * self.x[2] * tau * tau,
            force: self.f[0] + self.f[1] * tau + 0.5 * self.f[2] * tau * tau,
        }
    }

    /// The speed when the contact moves at constant speed (ẍ = 0): then x(τ) = x0 + ẋ τ exactly,
    /// which lets steppers take the mode shapes at the nodes of a piece by angle addition.
    #[inline]
    pub fn constant_speed(&self) -> Option<f64> {
        (self.x[2] == 0.0).then_some(self.x[1])
    }
}

/// Time derivatives 0..=3 of φ(x(t)) along a path x with ẋ = `x[1]`, ẍ = `x[2]` and x⃛ = 0, from the
/// x-derivatives 0..=3 of φ at `x[0]` (chain rule).
#[inline]
pub fn along(p: [f64; 4], x: &[f64; 3]) -> [f64; 4] {
    let (v, a) = (x[1], x[2]);
    [
        p[0],
        p[1] * v,
        p[2] * v * v + p[1] * a,
        p[3] * v * v * v + 3.0 * p[2] * v * a,
    ]
}

/// Binomial coefficients for the Leibniz rule of (q φ)^(k), k ≤ 3.
const BINOM: [[f64; 4]; 4] = [
    [1.0, 0.0, 0.0, 0.0],
    [1.0, 1.0, 0.0, 0.0],
    [1.0, 2.0, 1.0, 0.0],
    [1.0, 3.0, 3.0, 1.0],
];

/// Adds one mode's share q_n φ_n(x(t)) to the time derivatives 0..=3 of the deflection seen by a
/// contact (Leibniz rule), with `q` the derivatives 0..=4 of q_n and `p` those of φ_n along the path.
#[inline]
pub fn add_leibniz(out: &mut [f64; 4], q: &[f64; 5], p: &[f64; 4]) {
    for (k, o) in out.iter_mut().enumerate() {
        for j in 0..=k {
            *o += BINOM[k][j] * q[k - j] * p[j];
        }
    }
}

/// Time derivatives 0..=4 of a modal coordinate from its equation q̈ + r q̇ + ω² q = g(t), with
/// q, q̇ now and g, ġ, g̈ the modal load and its derivatives.
#[inline]
pub fn modal_derivatives(q0: f64, q1: f64, r: f64, w2: f64, g: [f64; 3]) -> [f64; 5] {
    let q2 = g[0] - r * q1 - w2 * q0;
    let q3 = g[1] - r * q2 - w2 * q1;
    let q4 = g[2] - r * q3 - w2 * q2;
    [q0, q1, q2, q3, q4]
}

/// The modal load lf·F(t)·φ(x(t)) and its first two time derivatives along a path, with `p` the
/// time derivatives of φ along it (product rule).
#[inline]
pub fn modal_load(lf: f64, f: &[f64; 3], p: &[f64; 4]) -> [f64; 3] {
    [
        lf * f[0] * p[0],
        lf * (f[1] * p[0] + f[0] * p[1]),
        lf * (f[2] * p[0] + 2.0 * f[1] * p[1] + f[0] * p[2]),
    ]
}

/// The time in [a, b] where the position x(τ) crosses `edge` (bisection; x monotone on [a, b]).
pub fn find_crossing(x: &mut impl FnMut(f64) -> f64, mut a: f64, mut b: f64, edge: f64) -> f64 {
    let fa = x(a) - edge;
    for _ in 0..200 {
        let m = 0.5 * (a + b);
        if m <= a || m >= b {
            break;
        }
        if (x(m) - edge) * fa > 0.0 {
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
    fn derivatives_along_a_path_match_finite_differences() {
        // φ(x) = sin(k x) along x(t) = x0 + v t + a t²/2.
        let k = 0.37;
        let path = [3.0, 40.0, -2.5];
        let phi = |t: f64| (k * (path[0] + path[1] * t + 0.5 * path[2] * t * t)).sin();
        let (s, c) = (k * path[0]).sin_cos();
        let p = along([s, k * c, -k * k * s, -k * k * k * c], &path);
        let h = 2e-4;
        let fd1 = (phi(h) - phi(-h)) / (2.0 * h);
        let fd2 = (phi(h) - 2.0 * phi(0.0) + phi(-h)) / (h * h);
        let fd3 = (phi(2.0 * h) - 2.0 * phi(h) + 2.0 * phi(-h) - phi(-2.0 * h)) / (2.0 * h * h * h);
        assert!((p[1] - fd1).abs() < 1e-5 * p[1].abs());
        assert!((p[2] - fd2).abs() < 1e-4 * p[2].abs());
        // The third derivative has the cross term 3 φ'' ẋ ẍ of the accelerating path.
        assert!((p[3] - fd3).abs() < 1e-3 * p[3].abs(), "{} vs {fd3}", p[3]);
    }

    #[test]
    fn leibniz_rule_of_a_product() {
        // q(t) = e^t, φ(t) = t²: (q φ)''' at t = 1 is e (t² + 6 t + 6) = 13 e.
        let e = 1f64.exp();
        let mut out = [0.0; 4];
        add_leibniz(&mut out, &[e; 5], &[1.0, 2.0, 2.0, 0.0]);
        assert!((out[0] - e).abs() < 1e-15);
        assert!((out[1] - 3.0 * e).abs() < 1e-14);
        assert!((out[2] - 7.0 * e).abs() < 1e-14);
        assert!((out[3] - 13.0 * e).abs() < 1e-13);
    }

    #[test]
    fn path_load_and_crossing() {
        let p = ContactPath {
            x: [-1.0, 20.0, 4.0],
            f: [1e5, -10.0, 2.0],
        };
        let l = p.load(0.5);
        assert_eq!(l.x, -1.0 + 10.0 + 0.5);
        assert_eq!(l.force, 1e5 - 5.0 + 0.25);
        assert_eq!(p.constant_speed(), None);
        assert_eq!(
            ContactPath::constant(0.0, 3.0, 1.0).constant_speed(),
            Some(3.0)
        );
        let t = find_crossing(&mut |t| p.load(t).x, 0.0, 1.0, 0.0);
        assert!(p.load(t).x.abs() < 1e-12, "{t}");
    }
}
