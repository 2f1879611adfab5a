//! Exact step of a damped single-degree-of-freedom oscillator ẍ + 2a ẋ + ω0² x = f(t).
//!
//! The homogeneous part is propagated exactly; the forcing is represented over the step by its
//! interpolant at [`NODES`] Gauss–Legendre points, and the Duhamel integral of that interpolant is
//! evaluated with precomputed weights (composite Gauss quadrature at set-up, so round-off accurate
//! even when ω0·h is large). Under-, critically and over-damped cases are all handled.
//!
//! Both the modal bridge (one oscillator per mode) and the sprung-mass vehicle use it inside their
//! FMUs, so that the FMUs' internal integration error stays far below any coupling error.

use vbi_core::{Error, Result};

/// Number of interpolation nodes of the forcing over one step.
pub const NODES: usize = 4;

/// Gauss–Legendre nodes on [0, 1] for four points.
pub const GAUSS4_NODES: [f64; NODES] = [
    0.069_431_844_202_973_71,
    0.330_009_478_207_571_87,
    0.669_990_521_792_428_1,
    0.930_568_155_797_026_3,
];

/// Eight-point Gauss–Legendre rule on [-1, 1] (nodes, weights); used to build the step weights.
const G8_X: [f64; 8] = [
    -0.960_289_856_497_536_3,
    -0.796_666_477_413_626_7,
    -0.525_532_409_916_329,
    -0.183_434_642_495_649_8,
    0.183_434_642_495_649_8,
    0.525_532_409_916_329,
    0.796_666_477_413_626_7,
    0.960_289_856_497_536_3,
];
const G8_W: [f64; 8] = [
    0.101_228_536_290_376_26,
    0.222_381_034_453_374_47,
    0.313_706_645_877_887_3,
    0.362_683_783_378_362,
    0.362_683_783_378_362,
    0.313_706_645_877_887_3,
    0.222_381_034_453_374_47,
    0.101_228_536_290_376_26,
];

/// A linear oscillator ẍ + 2a ẋ + ω0² x = f.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Oscillator {
    /// ω0², the stiffness over mass (rad²/s²), > 0.
    pub omega0_sq: f64,
    /// a = damping / (2 mass) (1/s), ≥ 0.
    pub a: f64,
}

impl Oscillator {
    /// Impulse response g(t) (g(0) = 0, ġ(0) = 1) and its derivative ġ(t).
    pub fn impulse(&self, t: f64) -> (f64, f64) {
        let d = self.omega0_sq - self.a * self.a;
        let e = (-self.a * t).exp();
        let z = d * t * t;
        // s(t) = sin(√d t)/√d (or sinh), c(t) = cos(√d t) (or cosh), with series near d t² = 0.
        let (s, c) = if z.abs() < 1e-6 {
            (
                t * (1.0 - z / 6.0 + z * z / 120.0),
                1.0 - z / 2.0 + z * z / 24.0,
            )
        } else if d > 0.0 {
            let w = d.sqrt();
            ((w * t).sin() / w, (w * t).cos())
        } else {
            // Over-damped: from the two decaying exponentials e^{λ1 t}, e^{λ2 t} (λ1 = −a + w
            // without cancellation), so that a large w t does not overflow sinh and cosh.
            let w = (-d).sqrt();
            let (l1, l2) = (-self.omega0_sq / (self.a + w), -(self.a + w));
            let (e1, e2) = ((l1 * t).exp(), (l2 * t).exp());
            return ((e1 - e2) / (2.0 * w), (l1 * e1 - l2 * e2) / (2.0 * w));
        };
        (e * s, e * (c - self.a * s))
    }

    /// Free response matrix Φ(t): [x(t), ẋ(t)] = Φ(t) [x0, v0].
    pub fn free(&self, t: f64) -> [[f64; 2]; 2] {
        let (g, gd) = self.impulse(t);
        [[gd + 2.0 * self.a * g, g], [-self.omega0_sq * g, gd]]
    }

    /// Builds the exact stepper for step length `h`.
    ///
    /// Under-damped oscillators with ω_d h ≥ 4 (stiff modes) take the closed-form weights, O(1)
    /// work; otherwise composite Gauss quadrature with O(ω h) panels (no cancellation for small ω h).
    pub fn stepper(&self, h: f64) -> Stepper {
        let d = self.omega0_sq - self.a * self.a;
        if d > 0.0 && d.sqrt() * h >= CLOSED_FORM_PHASE {
            return self.stepper_closed_form(h, d.sqrt());
        }
        // Heavily over-damped (the high modes of an FE beam under Rayleigh damping): the two real
        // decay rates in closed form, where quadrature would need thousands of panels.
        if d < 0.0 && 2.0 * self.a * h > OVERDAMPED_PANELS {
            let w = (-d).sqrt();
            if w >= 0.25 * self.a {
                return self.stepper_overdamped(h, w);
            }
        }
        self.stepper_quadrature(h)
    }

    /// The weights of an over-damped oscillator in closed form: g(t) = (e^{λ1 t} − e^{λ2 t})/(2w)
    /// with λ1,2 = −a ± w, and ∫_0^h e^{λ(h−s)} (s/h)^k ds = h F_k(λh) ([`exp_moments`]).
    fn stepper_overdamped(&self, h: f64, w: f64) -> Stepper {
        let phi = self.free(h);
        let (l1, l2) = (-self.omega0_sq / (self.a + w), -(self.a + w));
        let (f1, f2) = (exp_moments(l1 * h), exp_moments(l2 * h));
        let mut wx = [0.0; NODES];
        let mut wv = [0.0; NODES];
        for i in 0..NODES {
            let c = lagrange_monomials(i);
            for k in 0..NODES {
                wx[i] += c[k] * (f1[k] - f2[k]);
                wv[i] += c[k] * (l1 * f1[k] - l2 * f2[k]);
            }
            wx[i] *= h / (2.0 * w);
            wv[i] *= h / (2.0 * w);
        }
        Stepper { h, phi, wx, wv }
    }

    /// The weights in closed form: with λ = −a + iω_d, g(t) = Im(e^{λt})/ω_d, and
    /// ∫_0^h e^{λ(h−s)} (s/h)^k ds = h F_k(λh), F_0(μ) = (e^μ − 1)/μ, F_k = (k F_{k−1} − 1)/μ
    /// (stable upward for |μ| ≥ 4 > k).
    fn stepper_closed_form(&self, h: f64, wd: f64) -> Stepper {
        use nalgebra::Complex;
        let phi = self.free(h);
        let lambda = Complex::new(-self.a, wd);
        let mu = lambda * h;
        let mut f = [Complex::new(0.0, 0.0); NODES];
        f[0] = (mu.exp() - 1.0) / mu;
        for k in 1..NODES {
            f[k] = (f[k - 1] * k as f64 - 1.0) / mu;
        }
        let mut wx = [0.0; NODES];
        let mut wv = [0.0; NODES];
        for i in 0..NODES {
            let c = lagrange_monomials(i);
            let mut acc = Complex::new(0.0, 0.0);
            for k in 0..NODES {
                acc += f[k] * c[k];
            }
            wx[i] = h * acc.im / wd;
            wv[i] = h * (lambda * acc).im / wd;
        }
        Stepper { h, phi, wx, wv }
    }

    fn stepper_quadrature(&self, h: f64) -> Stepper {
        let phi = self.free(h);
        // Lagrange basis on the Gauss nodes (in τ = s/h).
        let mut wx = [0.0; NODES];
        let mut wv = [0.0; NODES];
        // Composite Gauss: enough panels that each spans < 0.5 rad of the kernel's phase.
        let rate = self.omega0_sq.sqrt().max(self.a);
        let panels = ((rate * h * 2.0).ceil() as usize).clamp(1, 200_000);
        let ph = h / panels as f64;
        for p in 0..panels {
            let s0 = p as f64 * ph;
            for k in 0..8 {
                let s = s0 + 0.5 * ph * (G8_X[k] + 1.0);
                let w = 0.5 * ph * G8_W[k];
                let (g, gd) = self.impulse(h - s);
                let tau = s / h;
                for i in 0..NODES {
                    let li = lagrange(i, tau);
                    wx[i] += w * g * li;
                    wv[i] += w * gd * li;
                }
            }
        }
        Stepper { h, phi, wx, wv }
    }
}

/// ω_d h from which [`Oscillator::stepper`] uses the closed-form weights.
const CLOSED_FORM_PHASE: f64 = 4.0;

/// Quadrature panels (2 a h) beyond which an over-damped oscillator takes the closed-form weights.
const OVERDAMPED_PANELS: f64 = 64.0;

/// F_k(μ) = ∫_0^1 e^{μ(1−τ)} τ^k dτ, k = 0..NODES−1, for real μ: F_0 = (e^μ − 1)/μ,
/// F_k = (k F_{k−1} − 1)/μ (stable upward for |μ| ≥ 4 > k), and the series
/// F_k = Σ_m μ^m k!/(m+k+1)! below.
fn exp_moments(mu: f64) -> [f64; NODES] {
    let mut f = [0.0; NODES];
    if mu.abs() >= 4.0 {
        f[0] = mu.exp_m1() / mu;
        for k in 1..NODES {
            f[k] = (k as f64 * f[k - 1] - 1.0) / mu;
        }
        return f;
    }
    for (k, fk) in f.iter_mut().enumerate() {
        let mut term = 1.0 / (k as f64 + 1.0);
        let mut sum = term;
        // |μ| < 4: the terms fall below 1e-17 of the sum within 40 of them.
        for m in 0..60 {
            term *= mu / (m + k + 2) as f64;
            sum += term;
            if term.abs() <= 1e-17 * sum.abs() {
                break;
            }
        }
        *fk = sum;
    }
    f
}

/// Monomial coefficients c_k of the Lagrange basis polynomial L_i(τ) = Σ c_k τ^k on the Gauss nodes.
fn lagrange_monomials(i: usize) -> [f64; NODES] {
    let mut c = [0.0; NODES];
    c[0] = 1.0;
    let mut deg = 0;
    for j in 0..NODES {
        if j == i {
            continue;
        }
        let den = GAUSS4_NODES[i] - GAUSS4_NODES[j];
        // c ← c · (τ − τ_j) / den.
        for k in (0..=deg + 1).rev() {
            let lower = if k > 0 { c[k - 1] } else { 0.0 };
            c[k] = (lower - GAUSS4_NODES[j] * c[k]) / den;
        }
        deg += 1;
    }
    c
}

fn lagrange(i: usize, tau: f64) -> f64 {
    let mut l = 1.0;
    for j in 0..NODES {
        if j != i {
            l *= (tau - GAUSS4_NODES[j]) / (GAUSS4_NODES[i] - GAUSS4_NODES[j]);
        }
    }
    l
}

/// Relative slack of [`substeps`]: a step longer than `hmax` by less than this fraction still
/// counts as one sub-step. Grid steps t(i+1) − t(i) scatter by a few ulps around the nominal step
/// (1 ms steps at t ≈ 3 s: ~1e-13 relative), and `hmax` is an accuracy heuristic, not a limit:
/// without the slack a 1 ms macro step against a 1 ms `hmax` became two sub-steps in more than
/// half of the steps (twice the work, and sub-step lengths that miss the stepper cache).
pub const SUBSTEP_SLACK: f64 = 1e-9;

/// Number of equal sub-steps of at most `hmax` (within [`SUBSTEP_SLACK`]) in a step of length
/// `h` (> 0): ⌈h / hmax − slack⌉, at least 1; a step that fits needs neither the division nor
/// the rounding call.
#[inline]
pub fn substeps(h: f64, hmax: f64) -> usize {
    if h <= hmax * (1.0 + SUBSTEP_SLACK) {
        1
    } else {
        (h / hmax - SUBSTEP_SLACK).ceil().max(1.0) as usize
    }
}

/// Most work one step may take, in oscillator updates (one mode advanced over one sub-step under
/// one contact; each sub-step also costs [`SUBSTEP_OVERHEAD`]). Every sub-step count derived
/// from a step size, a contact speed or a stiffness is checked against it before the loop starts
/// ([`bounded_substeps`]), so a step always returns: at 10–50 ns per update this is about a second
/// of work (one mode under one contact: 5.5e6 sub-steps, an hour and a half at 1 ms; 1000 modes:
/// 50 s at 1 ms).
pub const MAX_STEP_WORK: f64 = 5.0e7;

/// The cost of a sub-step beyond its oscillator updates, in the same units.
pub const SUBSTEP_OVERHEAD: usize = 8;

/// [`substeps`] of a step of length `h` with sub-steps of at most `hmax`, each costing `work`
/// oscillator updates; an error when the step would cost more than [`MAX_STEP_WORK`] (or `h` or
/// `hmax` is not a positive number), naming the step and `what` set the sub-step (a speed, a
/// frequency).
#[inline]
pub fn bounded_substeps(
    h: f64,
    hmax: f64,
    work: usize,
    what: impl FnOnce() -> String,
) -> Result<usize> {
    let cost = (work + SUBSTEP_OVERHEAD) as f64;
    // The common case first: a step that fits in one sub-step needs no division.
    if h > 0.0 && h <= hmax * (1.0 + SUBSTEP_SLACK) && cost <= MAX_STEP_WORK {
        return Ok(1);
    }
    if h > 0.0 && hmax > 0.0 && h / hmax * cost <= MAX_STEP_WORK {
        return Ok(substeps(h, hmax));
    }
    Err(too_much_work(h, hmax, work, &what()))
}

#[cold]
#[inline(never)]
fn too_much_work(h: f64, hmax: f64, work: usize, what: &str) -> Error {
    Error::Solver(format!(
        "a step of {h:e} s needs {:.3e} sub-steps of at most {hmax:.3e} s ({what}), {work} \
         oscillator update(s) each: more than the {MAX_STEP_WORK:e} allowed in one step (about a \
         second of work); take shorter steps",
        h / hmax
    ))
}

/// Precomputed exact step of one [`Oscillator`] over a fixed length `h`.
#[derive(Clone, Debug, PartialEq)]
pub struct Stepper {
    /// The step length this stepper was built for.
    pub h: f64,
    phi: [[f64; 2]; 2],
    wx: [f64; NODES],
    wv: [f64; NODES],
}

impl Stepper {
    /// Advances (x, v) by `h`, with `f[i]` the forcing at time `h * GAUSS4_NODES[i]` into the step.
    #[inline]
    pub fn step(&self, x: &mut f64, v: &mut f64, f: &[f64; NODES]) {
        let (x0, v0) = (*x, *v);
        let mut nx = self.phi[0][0] * x0 + self.phi[0][1] * v0;
        let mut nv = self.phi[1][0] * x0 + self.phi[1][1] * v0;
        for i in 0..NODES {
            nx += self.wx[i] * f[i];
            nv += self.wv[i] * f[i];
        }
        *x = nx;
        *v = nv;
    }
}

/// Exact steppers of a set of oscillators for the last few step lengths (least recently used
/// dropped first), so the regular sub-step stays cached while one-off lengths of pieces cut at
/// span or node crossings come and go.
#[derive(Clone, Debug)]
pub struct StepperCache {
    osc: Vec<Oscillator>,
    /// (bits of h, time of last use, one stepper per oscillator).
    entries: Vec<(u64, u64, Vec<Stepper>)>,
    /// Index of the entry used last.
    last: usize,
    /// Use counter (the time of [`StepperCache::entries`]).
    clock: u64,
}

impl StepperCache {
    /// Step lengths kept at once.
    pub const CAPACITY: usize = 8;

    pub fn new(osc: Vec<Oscillator>) -> Self {
        StepperCache {
            osc,
            entries: Vec::new(),
            last: 0,
            clock: 0,
        }
    }

    /// The oscillators this cache steps.
    pub fn oscillators(&self) -> &[Oscillator] {
        &self.osc
    }

    /// The steppers for step length `h` (built on first use).
    #[inline]
    pub fn get(&mut self, h: f64) -> &[Stepper] {
        let key = h.to_bits();
        // The common cases: the same step length as last time, or another cached one (the
        // lengths of a regular grid differ by a few ulps from step to step).
        if self.entries.get(self.last).is_some_and(|e| e.0 == key) {
            return &self.entries[self.last].2;
        }
        let i = match self.entries.iter().position(|e| e.0 == key) {
            Some(i) => i,
            None => self.build(key, h),
        };
        self.clock += 1;
        self.entries[i].1 = self.clock;
        self.last = i;
        &self.entries[i].2
    }

    /// A new step length, in place of the least recently used one when the cache is full;
    /// returns its index.
    #[inline(never)]
    fn build(&mut self, key: u64, h: f64) -> usize {
        let steppers = self.osc.iter().map(|o| o.stepper(h)).collect();
        if self.entries.len() < Self::CAPACITY {
            self.entries.push((key, 0, steppers));
            return self.entries.len() - 1;
        }
        let oldest = self.entries.iter().enumerate().min_by_key(|(_, e)| e.1);
        let i = oldest.map_or(0, |(i, _)| i);
        self.entries[i] = (key, 0, steppers);
        i
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_steps_a_few_ulps_over_hmax_are_one_substep() {
        // Steps of a 1 ms grid over 3 s, as the master computes them (differences of grid
        // times): some are above 1e-3 by a few ulps.
        let grid = vbi_solvers::Grid::new(0.0, 3.0, 1e-3).unwrap();
        let over = (0..3000)
            .map(|i| grid.t(i + 1) - grid.t(i))
            .filter(|&h| h > 1e-3)
            .count();
        assert!(over > 0, "the test needs steps just above 1 ms");
        for i in 0..3000 {
            assert_eq!(substeps(grid.t(i + 1) - grid.t(i), 1e-3), 1, "step {i}");
        }
        assert_eq!(substeps(1e-3, 1e-3), 1);
        assert_eq!(substeps(1.001e-3, 1e-3), 2);
        assert_eq!(substeps(2e-3 * (1.0 + 1e-12), 1e-3), 2);
        assert_eq!(substeps(2.0001e-3, 1e-3), 3);
        assert_eq!(substeps(0.25e-3, 1e-3), 1);
    }

    fn forced_check(osc: Oscillator, h: f64, steps: usize) {
        // Forcing f(t) = cos(t): compare with an RK4 reference of tiny step.
        let st = osc.stepper(h);
        let (mut x, mut v) = (0.1, -0.2);
        for n in 0..steps {
            let t0 = n as f64 * h;
            let f = GAUSS4_NODES.map(|c| (t0 + c * h).cos());
            st.step(&mut x, &mut v, &f);
        }
        let rhs = |t: f64, y: [f64; 2]| [y[1], t.cos() - 2.0 * osc.a * y[1] - osc.omega0_sq * y[0]];
        let mut y = [0.1, -0.2];
        let n = 200_000;
        let dt = h * steps as f64 / n as f64;
        for i in 0..n {
            let t = i as f64 * dt;
            let k1 = rhs(t, y);
            let k2 = rhs(
                t + dt / 2.0,
                [y[0] + dt / 2.0 * k1[0], y[1] + dt / 2.0 * k1[1]],
            );
            let k3 = rhs(
                t + dt / 2.0,
                [y[0] + dt / 2.0 * k2[0], y[1] + dt / 2.0 * k2[1]],
            );
            let k4 = rhs(t + dt, [y[0] + dt * k3[0], y[1] + dt * k3[1]]);
            for j in 0..2 {
                y[j] += dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
            }
        }
        assert!((x - y[0]).abs() < 1e-9, "x {x} vs {}", y[0]);
        assert!((v - y[1]).abs() < 1e-9, "v {v} vs {}", y[1]);
    }

    #[test]
    fn exact_step_matches_fine_rk4_all_damping_regimes() {
        forced_check(
            Oscillator {
                omega0_sq: 25.0,
                a: 0.3,
            },
            0.05,
            40,
        ); // under-damped
        forced_check(
            Oscillator {
                omega0_sq: 4.0,
                a: 2.0,
            },
            0.05,
            40,
        ); // critical
        forced_check(
            Oscillator {
                omega0_sq: 4.0,
                a: 5.0,
            },
            0.05,
            40,
        ); // over-damped
    }

    #[test]
    fn free_response_is_closed_form() {
        // Seed eq. 11: x(t) = e^{-a t}(A cos ωd t + B sin ωd t) with A = x0, B = (v0 + a x0)/ωd.
        let osc = Oscillator {
            omega0_sq: 162.5,
            a: 0.61,
        };
        let wd = (osc.omega0_sq - osc.a * osc.a).sqrt();
        let (x0, v0) = (0.01, 0.3);
        for &t in &[0.0, 0.1, 1.0, 3.7] {
            let p = osc.free(t);
            let x = p[0][0] * x0 + p[0][1] * v0;
            let e = (-osc.a * t).exp()
                * (x0 * (wd * t).cos() + (v0 + osc.a * x0) / wd * (wd * t).sin());
            assert!((x - e).abs() < 1e-14, "{x} {e}");
        }
    }

    #[test]
    fn closed_form_weights_match_the_quadrature_ones() {
        for (w0, a, h) in [
            (30.0, 0.3, 0.2),
            (1.0e3, 0.29, 0.005),
            (2.0e4, 0.29, 0.001),
            (5.0e5, 0.29, 0.001),
            (100.0, 20.0, 0.5),
        ] {
            let osc = Oscillator {
                omega0_sq: w0 * w0,
                a,
            };
            let wd = (w0 * w0 - a * a).sqrt();
            assert!(wd * h >= CLOSED_FORM_PHASE);
            let q = osc.stepper_quadrature(h);
            let c = osc.stepper_closed_form(h, wd);
            let sx = q.wx.iter().fold(0.0_f64, |m, w| m.max(w.abs()));
            let sv = q.wv.iter().fold(0.0_f64, |m, w| m.max(w.abs()));
            for i in 0..NODES {
                assert!(
                    (q.wx[i] - c.wx[i]).abs() < 1e-11 * sx,
                    "ω {w0} h {h} wx[{i}]"
                );
                assert!(
                    (q.wv[i] - c.wv[i]).abs() < 1e-11 * sv,
                    "ω {w0} h {h} wv[{i}]"
                );
            }
        }
        // The monomial form reproduces the Lagrange basis.
        for i in 0..NODES {
            let c = lagrange_monomials(i);
            for tau in [0.0_f64, 0.3, 0.77, 1.0] {
                let p: f64 = (0..NODES).map(|k| c[k] * tau.powi(k as i32)).sum();
                assert!((p - lagrange(i, tau)).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn overdamped_closed_form_weights_match_the_quadrature_ones() {
        for (w0, a, h) in [
            (100.0, 200.0, 0.5),
            (30.0, 500.0, 0.1),
            (1.0e3, 4.0e4, 0.002),
        ] {
            let osc = Oscillator {
                omega0_sq: w0 * w0,
                a,
            };
            assert!(2.0 * a * h > OVERDAMPED_PANELS);
            let w = (a * a - w0 * w0).sqrt();
            let q = osc.stepper_quadrature(h);
            let c = osc.stepper_overdamped(h, w);
            assert_eq!(osc.stepper(h), c);
            let sx = q.wx.iter().fold(0.0_f64, |m, w| m.max(w.abs()));
            let sv = q.wv.iter().fold(0.0_f64, |m, w| m.max(w.abs()));
            for i in 0..NODES {
                assert!((q.wx[i] - c.wx[i]).abs() < 1e-10 * sx, "a {a} wx[{i}]");
                assert!((q.wv[i] - c.wv[i]).abs() < 1e-10 * sv, "a {a} wv[{i}]");
            }
        }
        // The series and the recurrence of the moments agree where both hold.
        for mu in [-4.0, -3.9999, 4.0] {
            let direct = exp_moments(mu);
            let nudged = exp_moments(mu * (1.0 - 1e-12));
            for k in 0..NODES {
                assert!(
                    (direct[k] - nudged[k]).abs() < 1e-10 * direct[k].abs(),
                    "{mu} {k}"
                );
            }
        }
    }

    #[test]
    fn a_hugely_overdamped_mode_steps_finite_and_settles_at_the_static_value() {
        // ζ = 5000 at ω0 = 1e7 rad/s (a high FE mode under Rayleigh damping), h = 1 ms: e^{wh}
        // would overflow sinh; the quadrature would need 2e5 panels.
        let osc = Oscillator {
            omega0_sq: 1e14,
            a: 5e10,
        };
        let st = osc.stepper(1e-3);
        let (mut x, mut v) = (0.0, 0.0);
        for _ in 0..100 {
            st.step(&mut x, &mut v, &[1e7; NODES]);
            assert!(x.is_finite() && v.is_finite());
        }
        // The slow rate ω0²/(2a) = 1000/s: after 0.1 s the static value f/ω0² = 1e-7.
        assert!((x - 1e-7).abs() < 1e-12, "{x}");
    }

    #[test]
    fn stiff_mode_with_large_phase_per_step_is_exact_for_polynomial_forcing() {
        // ω h = 50: the weights must still integrate a cubic forcing exactly.
        let osc = Oscillator {
            omega0_sq: 1.0e6,
            a: 0.2,
        };
        let h = 0.05;
        let st = osc.stepper(h);
        let (mut x, mut v) = (0.0, 0.0);
        let f = GAUSS4_NODES.map(|c| 1.0 + 2.0 * c * h);
        st.step(&mut x, &mut v, &f);
        // Reference: fine composite integration of g(h - s) (1 + 2 s).
        let n = 2_000_000;
        let ds = h / n as f64;
        let mut rx = 0.0;
        for i in 0..n {
            let s = (i as f64 + 0.5) * ds;
            rx += osc.impulse(h - s).0 * (1.0 + 2.0 * s) * ds;
        }
        assert!((x - rx).abs() < 1e-10 * rx.abs().max(1e-6), "{x} {rx}");
    }
}
