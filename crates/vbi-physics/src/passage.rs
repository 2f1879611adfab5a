//! Exact moving-force passages of a train over the modal bridge: peak deflection and acceleration at a point.
//!
//! Between two axle events (an axle entering or leaving the span) the load on mode n is a sum of
//! sines of the same frequency Ω_n = nπv/L, so it is one sine f_n(t) with a quadrature partner g_n
//! (ḟ = Ω g, ġ = −Ω f). The state (q, q̇, f, g) of each mode then obeys a constant linear system
//! whose transition matrix is known in closed form (`ModeKernel::propagate`); an axle event only
//! changes g (its sine is 0 at both ends of the span). Stepping with that matrix has no
//! time-discretisation error: the samples are the exact modal solution to round-off, for any step.
//!
//! The only sampling question is where the peak lies. The scan samples a regular grid (6 points
//! per period of the fastest component by default) merged with every event time (so kinks of the
//! acceleration at events are sampled exactly), estimates the extremum of each segment whose
//! derivative changes sign by cubic Hermite interpolation (derivatives are exact too), keeps the
//! segments within 1 % of the best estimate, and refines each by a safeguarded Newton iteration on
//! the exact solution. [`PassagePeaks`] reports the grid maxima too, so the peak error of plain
//! sampling can be shown.
//!
//! [`ExactPassage::static_peak`] is the quasi-static counterpart (the influence line of the same
//! modes), so the dynamic amplification max|w| / static tends to 1 at low speed.

use nalgebra::Complex;
use std::f64::consts::PI;

use super::bridge::ModalBridge;
use super::train::Train;
use vbi_core::{Error, Result};

type C64 = Complex<f64>;

/// Options of an exact passage.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PassageOptions {
    /// Monitored point x (m), on the span.
    pub monitor: f64,
    /// Free vibration after the last axle leaves the span (s).
    pub free_vibration: f64,
    /// Regular samples per period of the fastest component (≥ 4; default 6).
    pub samples_per_period: f64,
    /// Refine the peaks on the exact solution (true) or report the sample maxima only.
    pub refine: bool,
    /// Bound on the number of samples of one passage.
    pub max_points: usize,
}

impl PassageOptions {
    /// Midspan of `length`, 1 s of free vibration, 6 samples per period, refined peaks.
    pub fn midspan(length: f64) -> Self {
        PassageOptions {
            monitor: 0.5 * length,
            free_vibration: 1.0,
            samples_per_period: 6.0,
            refine: true,
            max_points: 50_000_000,
        }
    }
}

/// Peaks of one passage at the monitored point.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct PassagePeaks {
    /// max |w| (m) and the time it occurs (s; t = 0 when the first axle enters).
    pub w_max: f64,
    pub t_w: f64,
    /// max |a| (m/s²) and its time (s).
    pub a_max: f64,
    pub t_a: f64,
    /// The maxima over the samples alone (before refinement).
    pub w_grid: f64,
    pub a_grid: f64,
    /// Number of sample points (regular grid and events).
    pub points: usize,
    /// End of the passage: the last axle leaves plus the free vibration (s).
    pub t_end: f64,
}

/// Constants of mode n of the bridge.
#[derive(Clone, Copy, Debug)]
struct Mode {
    omega2: f64,
    /// Half the damping rate: a = ζ ω.
    a: f64,
    /// Damped frequency ω_d.
    wd: f64,
    /// Wavenumber nπ/L.
    k: f64,
    /// Mode shape at the monitored point.
    phi: f64,
    /// (−1)^n: the sign of an axle's quadrature load as it leaves the span.
    exit_sign: f64,
}

impl Mode {
    /// Rows (w, ẇ, a, ȧ) of the contribution of this mode's state (q, q̇, f, g) at speed v:
    /// q̈ = f − 2a q̇ − ω² q, q⃛ = Ω g − 2a q̈ − ω² q̇. For the static scan (F, G per unit head
    /// travel): w = φ F / ω², ẇ = φ k G / ω².
    fn outputs(&self, v: f64, statik: bool) -> [[f64; 4]; 4] {
        let (p, a, w2) = (self.phi, self.a, self.omega2);
        if statik {
            return [
                [0.0, 0.0, p / w2, 0.0],
                [0.0, 0.0, 0.0, p * self.k / w2],
                [0.0; 4],
                [0.0; 4],
            ];
        }
        let om = self.k * v;
        [
            [p, 0.0, 0.0, 0.0],
            [0.0, p, 0.0, 0.0],
            [-w2 * p, -2.0 * a * p, p, 0.0],
            [
                2.0 * a * w2 * p,
                (4.0 * a * a - w2) * p,
                -2.0 * a * p,
                om * p,
            ],
        ]
    }
}

/// The exact transition of one mode at one speed: (q, q̇, f, g) over a step τ.
#[derive(Clone, Copy, Debug)]
pub struct ModeKernel {
    big_omega: f64,
    a: f64,
    wd: f64,
    omega2: f64,
    lam: C64,
    mu: C64,
    r_lam: C64,
    r_mu: C64,
    /// Only the load phasor rotates (the quasi-static scan).
    rotation_only: bool,
}

/// A step matrix [[P, C], [0, R]]: P the free oscillator, C the response to the load phasor,
/// R the rotation (cos, sin) of the phasor.
#[derive(Clone, Copy, Debug, Default)]
struct Step {
    p: [f64; 4],
    c: [f64; 4],
    cs: [f64; 2],
}

impl Step {
    /// self · e⁻¹ for block-triangular steps [[P, C], [0, R]]:
    /// e⁻¹ = [[P⁻¹, −P⁻¹ C Rᵀ], [0, Rᵀ]].
    fn after_inverse(&self, e: &Step) -> Step {
        let det = e.p[0] * e.p[3] - e.p[1] * e.p[2];
        let pi = [e.p[3] / det, -e.p[1] / det, -e.p[2] / det, e.p[0] / det];
        let rt = [e.cs[0], -e.cs[1], e.cs[1], e.cs[0]];
        let mul = |a: &[f64; 4], b: &[f64; 4]| {
            [
                a[0] * b[0] + a[1] * b[2],
                a[0] * b[1] + a[1] * b[3],
                a[2] * b[0] + a[3] * b[2],
                a[2] * b[1] + a[3] * b[3],
            ]
        };
        let r = [self.cs[0], self.cs[1], -self.cs[1], self.cs[0]];
        // Upper-right of e⁻¹ and the product's blocks.
        let ur = mul(&mul(&pi, &e.c), &rt).map(|x| -x);
        let p = mul(&self.p, &pi);
        let c1 = mul(&self.p, &ur);
        let c2 = mul(&self.c, &rt);
        let rr = mul(&r, &rt);
        Step {
            p,
            c: [c1[0] + c2[0], c1[1] + c2[1], c1[2] + c2[2], c1[3] + c2[3]],
            cs: [rr[0], rr[1]],
        }
    }

    #[inline]
    fn apply(&self, z: &[f64; 4]) -> [f64; 4] {
        let [q, v, f, g] = *z;
        [
            self.p[0] * q + self.p[1] * v + self.c[0] * f + self.c[1] * g,
            self.p[2] * q + self.p[3] * v + self.c[2] * f + self.c[3] * g,
            self.cs[0] * f + self.cs[1] * g,
            self.cs[0] * g - self.cs[1] * f,
        ]
    }
}

impl ModeKernel {
    fn new(m: &Mode, big_omega: f64) -> Self {
        let lam = C64::new(-m.a, m.wd);
        let mu = lam.conj();
        let i_om = C64::new(0.0, big_omega);
        let inv = |z: C64| {
            if z.norm() > 0.0 {
                z.inv()
            } else {
                C64::new(0.0, 0.0)
            }
        };
        ModeKernel {
            big_omega,
            a: m.a,
            wd: m.wd,
            omega2: m.omega2,
            lam,
            mu,
            r_lam: inv(i_om - lam),
            r_mu: inv(i_om - mu),
            rotation_only: false,
        }
    }

    /// The phasor rotation alone at rate `k` (no oscillator).
    fn rotation(k: f64) -> Self {
        let zero = C64::new(0.0, 0.0);
        ModeKernel {
            big_omega: k,
            a: 0.0,
            wd: 1.0,
            omega2: 0.0,
            lam: zero,
            mu: zero,
            r_lam: zero,
            r_mu: zero,
            rotation_only: true,
        }
    }

    /// ∫_0^τ e^{ν(τ−s)} e^{iΩs} ds = (e^{iΩτ} − e^{ντ}) / (iΩ − ν), by its series near resonance.
    #[inline]
    fn j(&self, nu: C64, r: C64, e_nu: C64, e_om: C64, tau: f64) -> C64 {
        let z = (C64::new(0.0, self.big_omega) - nu) * tau;
        if z.norm_sqr() < 0.25 {
            // τ e^{ντ} (e^z − 1)/z with the series of (e^z − 1)/z.
            let mut term = C64::new(1.0, 0.0);
            let mut sum = term;
            for k in 2..=16 {
                term = term * z / k as f64;
                sum += term;
            }
            e_nu * sum * tau
        } else {
            (e_om - e_nu) * r
        }
    }

    /// The exact step over τ ≥ 0.
    fn propagate(&self, tau: f64) -> Step {
        if self.rotation_only {
            let (so, co) = (self.big_omega * tau).sin_cos();
            return Step {
                p: [1.0, 0.0, 0.0, 1.0],
                c: [0.0; 4],
                cs: [co, so],
            };
        }
        let e = (-self.a * tau).exp();
        let (s, c) = (self.wd * tau).sin_cos();
        let e_lam = C64::new(e * c, e * s);
        let h = e * s / self.wd;
        let hd = e * c - self.a * h;
        let (so, co) = (self.big_omega * tau).sin_cos();
        let e_om = C64::new(co, so);
        let jl = self.j(self.lam, self.r_lam, e_lam, e_om, tau);
        let jm = self.j(self.mu, self.r_mu, e_lam.conj(), e_om, tau);
        // h(t) = (e^{λt} − e^{μt}) / (2iω_d): Q = ∫ h(τ−s) e^{iΩs} ds, P its τ-derivative.
        let k = C64::new(0.0, -0.5 / self.wd);
        let q = (jl - jm) * k;
        let p = (self.lam * jl - self.mu * jm) * k;
        Step {
            p: [hd + 2.0 * self.a * h, h, -self.omega2 * h, hd],
            c: [q.re, q.im, p.re, p.im],
            cs: [co, so],
        }
    }
}

/// One axle event: at time `t` axle `axle` enters (`enter`) or leaves the span.
#[derive(Clone, Copy, Debug)]
struct Event {
    t: f64,
    load: f64,
    enter: bool,
}

/// A sample: value and one-sided derivatives (they differ at a kink).
#[derive(Clone, Copy, Debug, Default)]
struct Pt {
    t: f64,
    y: f64,
    dl: f64,
    dr: f64,
}

/// A segment (or point) that may hold the peak of |y|.
#[derive(Clone, Copy, Debug)]
struct Cand {
    est: f64,
    sign: f64,
    t0: f64,
    len: f64,
    theta: f64,
    /// Index of the stored segment-start state, or None for an exact point value.
    slot: Option<usize>,
}

/// Streams the samples of one quantity and keeps the candidate segments of its peak.
#[derive(Debug, Default)]
struct Tracker {
    cands: Vec<Cand>,
    pool: Vec<f64>,
    best: f64,
    grid: f64,
    grid_t: f64,
    prune_at: usize,
}

/// Relative margin below the best estimate within which a segment is refined too.
const CAND_TOL: f64 = 0.01;

impl Tracker {
    fn reset(&mut self) {
        self.cands.clear();
        self.pool.clear();
        self.best = 0.0;
        self.grid = 0.0;
        self.grid_t = 0.0;
        self.prune_at = 64;
    }

    fn sample(&mut self, p: &Pt) {
        if p.y.abs() > self.grid {
            self.grid = p.y.abs();
            self.grid_t = p.t;
        }
    }

    fn push(&mut self, c: Cand, z0: &[[f64; 4]]) {
        if c.est < (1.0 - CAND_TOL) * self.best {
            return;
        }
        let mut c = c;
        if c.slot.is_some() {
            c.slot = Some(self.pool.len());
            self.pool.extend(z0.iter().flatten());
        }
        self.best = self.best.max(c.est);
        self.cands.push(c);
        if self.cands.len() > self.prune_at {
            self.prune(4 * z0.len());
            // Amortised: many near-equal peaks (a long uniform train) stay; prune again only
            // when the list has doubled.
            self.prune_at = (2 * self.cands.len()).max(64);
        }
    }

    /// Drops the candidates below the margin and compacts their states.
    fn prune(&mut self, width: usize) {
        let keep = (1.0 - CAND_TOL) * self.best;
        let mut pool = Vec::with_capacity(self.pool.len());
        self.cands.retain(|c| c.est >= keep);
        for c in self.cands.iter_mut() {
            if let Some(s) = c.slot {
                c.slot = Some(pool.len());
                pool.extend_from_slice(&self.pool[s..s + width]);
            }
        }
        self.pool = pool;
    }

    /// The next sample p1 after p0, with the state `z0` just after p0: the grid maximum and, when
    /// the slope changes sign, the segment's candidate.
    #[inline(always)]
    fn track(&mut self, p0: &Pt, p1: &Pt, z0: &[[f64; 4]]) {
        if p1.y.abs() > self.grid {
            self.grid = p1.y.abs();
            self.grid_t = p1.t;
        }
        if (p0.dr >= 0.0 && p1.dl < 0.0) || (p0.dr <= 0.0 && p1.dl > 0.0) {
            self.segment(p0, p1, z0);
        }
    }

    /// The segment [p0, p1] (no event inside) with the state `z0` just after p0.
    #[inline(never)]
    fn segment(&mut self, p0: &Pt, p1: &Pt, z0: &[[f64; 4]]) {
        let len = p1.t - p0.t;
        if len <= 0.0 {
            return;
        }
        for sign in [1.0, -1.0] {
            let (d0, d1) = (sign * p0.dr, sign * p1.dl);
            if d0 >= 0.0 && d1 < 0.0 {
                let (theta, est) = hermite_max(sign * p0.y, sign * p1.y, d0 * len, d1 * len);
                let c = Cand {
                    est,
                    sign,
                    t0: p0.t,
                    len,
                    theta,
                    slot: Some(0),
                };
                self.push(c, z0);
            }
        }
    }

    /// A point whose value is a local maximum of |y| by its one-sided derivatives (a kink), or
    /// the end of the record while |y| still grows.
    #[inline]
    fn point(&mut self, p: &Pt, end: bool) {
        for sign in [1.0, -1.0] {
            let kink = sign * p.dl > 0.0 && sign * p.dr < 0.0;
            if kink || (end && sign * p.dl > 0.0) {
                let c = Cand {
                    est: sign * p.y,
                    sign,
                    t0: p.t,
                    len: 0.0,
                    theta: 0.0,
                    slot: None,
                };
                self.push(c, &[]);
            }
        }
    }
}

/// Maximum of the cubic Hermite interpolant on [0, 1] of values y0, y1 and scaled slopes
/// s0 = h ẏ0 ≥ 0 > s1 = h ẏ1: (θ, value).
fn hermite_max(y0: f64, y1: f64, s0: f64, s1: f64) -> (f64, f64) {
    let c2 = 3.0 * (y1 - y0) - 2.0 * s0 - s1;
    let c3 = 2.0 * (y0 - y1) + s0 + s1;
    let p = |t: f64| y0 + t * (s0 + t * (c2 + t * c3));
    // p'(θ) = s0 + 2 c2 θ + 3 c3 θ² falls from ≥ 0 to < 0 on [0, 1]: its root there, by the
    // stable quadratic formula (the root of the sign change is the one p'' < 0 picks).
    let (a, b, c) = (3.0 * c3, 2.0 * c2, s0);
    let t = if a.abs() <= 1e-12 * (b.abs() + c.abs()) {
        if b < 0.0 {
            -c / b
        } else {
            0.5
        }
    } else {
        let disc = (b * b - 4.0 * a * c).max(0.0).sqrt();
        let q = -0.5 * (b + b.signum() * disc);
        let r1 = if q != 0.0 { c / q } else { 0.5 };
        let r2 = q / a;
        // The root where p' goes from + to −: p''(θ) = b + 2 a θ < 0.
        if (0.0..=1.0).contains(&r1) && b + 2.0 * a * r1 <= 0.0 {
            r1
        } else {
            r2
        }
    };
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.5
    };
    (t, p(t))
}

/// The bridge side of exact passages: modes, load factor and options.
#[derive(Clone, Debug)]
pub struct ExactPassage {
    modes: Vec<Mode>,
    load_factor: f64,
    length: f64,
    opts: PassageOptions,
}

/// Reusable buffers of one thread.
#[derive(Debug, Default)]
pub struct PassageWork {
    events: Vec<Event>,
    kernels: Vec<ModeKernel>,
    regular: Vec<Step>,
    za: Vec<[f64; 4]>,
    zb: Vec<[f64; 4]>,
    coef: Vec<[[f64; 4]; 4]>,
    hop: Vec<Step>,
    w: Tracker,
    a: Tracker,
}

impl ExactPassage {
    /// Validates the options against `bridge` (monitor on the span, every mode under-damped).
    pub fn new(bridge: &ModalBridge, opts: PassageOptions) -> Result<Self> {
        let p = bridge.params();
        let length = p.length;
        if !(opts.monitor.is_finite() && opts.monitor > 0.0 && opts.monitor < length) {
            return Err(Error::param(
                "monitor",
                format!(
                    "must be a point inside the span, 0 < x < {length} m (the supports do not move), got {}",
                    opts.monitor
                ),
            ));
        }
        if !(opts.free_vibration.is_finite() && opts.free_vibration >= 0.0) {
            return Err(Error::param(
                "free_vibration",
                format!("must be >= 0 s, got {}", opts.free_vibration),
            ));
        }
        if !(opts.samples_per_period.is_finite() && opts.samples_per_period >= 4.0) {
            return Err(Error::param(
                "samples_per_period",
                format!("must be >= 4, got {}", opts.samples_per_period),
            ));
        }
        let mut modes = Vec::with_capacity(bridge.n_modes());
        for (i, (&w, &r)) in bridge
            .omegas()
            .iter()
            .zip(bridge.damping_rates())
            .enumerate()
        {
            let zeta = r / (2.0 * w);
            if zeta >= 1.0 {
                return Err(Error::param(
                    "bridge.c",
                    format!(
                        "gives mode {} a damping ratio of {zeta:.3} (>= 1, not a bridge)",
                        i + 1
                    ),
                ));
            }
            let n = (i + 1) as f64;
            let k = n * PI / length;
            modes.push(Mode {
                omega2: w * w,
                a: 0.5 * r,
                wd: w * (1.0 - zeta * zeta).sqrt(),
                k,
                phi: (k * opts.monitor).sin(),
                exit_sign: if (i + 1) % 2 == 0 { 1.0 } else { -1.0 },
            });
        }
        Ok(ExactPassage {
            modes,
            load_factor: bridge.load_factor(),
            length,
            opts,
        })
    }

    pub fn options(&self) -> &PassageOptions {
        &self.opts
    }

    pub fn n_modes(&self) -> usize {
        self.modes.len()
    }

    /// The fastest component at speed v: the highest natural or load frequency (rad/s).
    pub fn fastest(&self, v: f64) -> f64 {
        self.modes
            .iter()
            .map(|m| m.omega2.sqrt().max(m.k * v))
            .fold(0.0, f64::max)
    }

    /// End time of the passage of `train` at `v` (m/s): last exit plus the free vibration.
    pub fn end_time(&self, train: &Train, v: f64) -> f64 {
        (train.length() + self.length) / v + self.opts.free_vibration
    }

    /// The peaks of the passage of `train` at speed `v` (m/s > 0); the first axle enters at t = 0.
    pub fn run(&self, train: &Train, v: f64, work: &mut PassageWork) -> Result<PassagePeaks> {
        train.validate()?;
        if !(v.is_finite() && v > 0.0) {
            return Err(Error::param(
                "speed",
                format!("must be a finite speed > 0, got {v} m/s"),
            ));
        }
        let t_end = self.end_time(train, v);
        let grid = self.grid(t_end, self.fastest(v), Some(v))?;
        self.events(train, v, &mut work.events);
        work.kernels.clear();
        work.kernels
            .extend(self.modes.iter().map(|m| ModeKernel::new(m, m.k * v)));
        let points = self.scan(&grid, v, false, work);
        let (w_max, t_w) = self.peak(&work.w, &work.kernels, Quantity::Deflection);
        let (a_max, t_a) = self.peak(&work.a, &work.kernels, Quantity::Acceleration);
        Ok(PassagePeaks {
            w_max,
            t_w,
            a_max,
            t_a,
            w_grid: work.w.grid,
            a_grid: work.a.grid,
            points,
            t_end: grid.t_end,
        })
    }

    /// The exact deflection and acceleration [w, a] at the monitored point at the given times
    /// (s, non-decreasing, ≥ 0) of the passage of `train` at `v`: stepped event to event and time
    /// to time with the closed-form transition alone (no regular grid), for checks and plots.
    pub fn sample(&self, train: &Train, v: f64, times: &[f64]) -> Result<Vec<[f64; 2]>> {
        train.validate()?;
        let mut work = PassageWork::default();
        self.events(train, v, &mut work.events);
        let kernels: Vec<ModeKernel> = self
            .modes
            .iter()
            .map(|m| ModeKernel::new(m, m.k * v))
            .collect();
        let coef: Vec<_> = self.modes.iter().map(|m| m.outputs(v, false)).collect();
        let mut z = vec![[0.0; 4]; self.modes.len()];
        let step = |z: &mut [[f64; 4]], h: f64| {
            for (s, k) in z.iter_mut().zip(&kernels) {
                *s = k.propagate(h).apply(s);
            }
        };
        let (mut t, mut ev) = (0.0, 0);
        let mut out = Vec::with_capacity(times.len());
        for &ti in times {
            if !(ti.is_finite() && ti >= t) {
                return Err(Error::param(
                    "times",
                    format!("must be finite and non-decreasing from 0, got {ti} after {t}"),
                ));
            }
            while ev < work.events.len() && work.events[ev].t <= ti {
                step(&mut z, work.events[ev].t - t);
                t = work.events[ev].t;
                self.jump(&mut z, &work.events[ev..ev + 1]);
                ev += 1;
            }
            step(&mut z, ti - t);
            t = ti;
            let o = outputs(&coef, &z);
            out.push([o[0], o[2]]);
        }
        Ok(out)
    }

    /// The largest quasi-static deflection |w| at the monitored point as `train` rolls over the
    /// span (the influence line of the same modes, Σ_n φ_n(x) F_n / ω_n²), and the position of the
    /// first axle where it occurs: (w_static, s).
    pub fn static_peak(&self, train: &Train, work: &mut PassageWork) -> Result<(f64, f64)> {
        train.validate()?;
        let s_end = train.length() + self.length;
        let k_max = self.modes.iter().map(|m| m.k).fold(0.0, f64::max);
        let grid = self.grid(s_end, k_max, None)?;
        self.events(train, 1.0, &mut work.events);
        work.kernels.clear();
        work.kernels
            .extend(self.modes.iter().map(|m| ModeKernel::rotation(m.k)));
        self.scan(&grid, 1.0, true, work);
        Ok(self.peak(&work.w, &work.kernels, Quantity::Static))
    }

    /// The regular grid over [0, t_end] for a fastest component `rate` (rad per unit of time);
    /// `v` the speed of a passage (None: the static scan over the head position).
    fn grid(&self, t_end: f64, rate: f64, v: Option<f64>) -> Result<Grid> {
        let dt_max = 2.0 * PI / (rate * self.opts.samples_per_period);
        let n = (t_end / dt_max).ceil().max(1.0);
        if !n.is_finite() || n > self.opts.max_points as f64 {
            let (field, what) = match v {
                Some(_) => ("speed", format!("the passage of {t_end:.0} s")),
                None => ("train", format!("the static scan of {t_end:.0} m")),
            };
            return Err(Error::param(
                field,
                format!(
                    "{what} needs {n:.0} samples at {} modes (at most {}); use fewer modes{}",
                    self.modes.len(),
                    self.opts.max_points,
                    if v.is_some() {
                        " or a higher speed"
                    } else {
                        ""
                    }
                ),
            ));
        }
        let n = n as usize;
        Ok(Grid {
            n,
            dt: t_end / n as f64,
            t_end,
        })
    }

    /// Walks the merged grid with the exact steps, feeding the trackers (deflection and
    /// acceleration, or the static deflection alone); returns the number of points. Runs of
    /// regular steps between events take a lean loop; events and the ends take the general one.
    fn scan(&self, grid: &Grid, v: f64, statik: bool, work: &mut PassageWork) -> usize {
        let nm = self.modes.len();
        work.regular.clear();
        work.regular
            .extend(work.kernels.iter().map(|k| k.propagate(grid.dt)));
        work.coef.clear();
        work.coef
            .extend(self.modes.iter().map(|m| m.outputs(v, statik)));
        work.za.clear();
        work.za.resize(nm, [0.0; 4]);
        work.zb.clear();
        work.zb.resize(nm, [0.0; 4]);
        work.w.reset();
        work.a.reset();
        let mut cur = Cursor::default();
        let mut prev = [Pt::default(); 2];
        let mut points = 0usize;
        loop {
            if cur.regular && points > 0 {
                let te = work.events.get(cur.ev).map_or(f64::INFINITY, |e| e.t);
                while cur.k < grid.n && grid.t(cur.k) < te {
                    let t = grid.t(cur.k);
                    let o = step_regular(work, statik);
                    cur.t = t;
                    cur.k += 1;
                    points += 1;
                    let p = points_of(t, o);
                    work.w.track(&prev[0], &p[0], &work.zb);
                    if !statik {
                        work.a.track(&prev[1], &p[1], &work.zb);
                    }
                    prev = p;
                    std::mem::swap(&mut work.za, &mut work.zb);
                }
            }
            let Some((pt, jump)) = cur.advance(grid, work) else {
                break;
            };
            points += 1;
            let mut p = points_of(pt, outputs(&work.coef, &work.za));
            if jump.1 > jump.0 {
                let (da, ds) = self.jump(&mut work.za, &work.events[jump.0..jump.1]);
                if statik {
                    p[0].dr += ds;
                } else {
                    p[1].dr += da * v;
                }
            }
            let end = cur.done(grid, work);
            if points == 1 {
                work.w.sample(&p[0]);
                work.a.sample(&p[1]);
            } else {
                work.w.track(&prev[0], &p[0], &work.zb);
                work.a.track(&prev[1], &p[1], &work.zb);
            }
            work.w.point(&p[0], end);
            if !statik {
                work.a.point(&p[1], end);
            }
            prev = p;
            // The next step reads the post-jump state from zb and writes za.
            std::mem::swap(&mut work.za, &mut work.zb);
        }
        points
    }

    /// Entries at d_j / v and exits at (d_j + L) / v, in time order (entries first at a tie).
    fn events(&self, train: &Train, v: f64, out: &mut Vec<Event>) {
        out.clear();
        let (mut i, mut j) = (0, 0);
        let ax = &train.axles;
        while i < ax.len() || j < ax.len() {
            let te = ax.get(i).map_or(f64::INFINITY, |a| a.d / v);
            let tx = ax.get(j).map_or(f64::INFINITY, |a| (a.d + self.length) / v);
            if te <= tx {
                out.push(Event {
                    t: te,
                    load: ax[i].p * self.load_factor,
                    enter: true,
                });
                i += 1;
            } else {
                out.push(Event {
                    t: tx,
                    load: ax[j].p * self.load_factor,
                    enter: false,
                });
                j += 1;
            }
        }
    }

    /// Applies the events' jumps of g to `z`; returns the jumps of the slopes per unit speed:
    /// (Σ φ_n k_n Δg_n for the acceleration, Σ φ_n k_n Δg_n / ω_n² for the static deflection).
    fn jump(&self, z: &mut [[f64; 4]], events: &[Event]) -> (f64, f64) {
        let (mut da, mut ds) = (0.0, 0.0);
        for e in events {
            for (n, m) in self.modes.iter().enumerate() {
                let dg = if e.enter {
                    e.load
                } else {
                    -m.exit_sign * e.load
                };
                z[n][3] += dg;
                da += m.phi * m.k * dg;
                ds += m.phi * m.k * dg / m.omega2;
            }
        }
        (da, ds)
    }
}

/// The regular step of every mode from `work.zb` into `work.za`, with the outputs at the new
/// point: (w, ẇ, a, ȧ) (or the static (w, ẇ)).
#[inline(always)]
fn step_regular(work: &mut PassageWork, statik: bool) -> [f64; 4] {
    let mut o = [0.0; 4];
    let modes = work
        .za
        .iter_mut()
        .zip(&work.zb)
        .zip(work.regular.iter().zip(&work.coef));
    if statik {
        for ((a, b), (st, c)) in modes {
            *a = st.apply(b);
            accumulate(&mut o, c, a);
        }
        return o;
    }
    // The dynamic rows: w = φ q, ẇ = φ q̇ (c[0][2] = c[1][3] = 0).
    for ((a, b), (st, c)) in modes {
        let z = st.apply(b);
        *a = z;
        o[0] += c[0][0] * z[0];
        o[1] += c[1][1] * z[1];
        o[2] += c[2][0] * z[0] + c[2][1] * z[1] + c[2][2] * z[2];
        o[3] += c[3][0] * z[0] + c[3][1] * z[1] + c[3][2] * z[2] + c[3][3] * z[3];
    }
    o
}

/// o += the rows (w, ẇ, a, ȧ) of `c` times the state `z` (the zeros of `Mode::outputs` skipped).
#[inline(always)]
fn accumulate(o: &mut [f64; 4], c: &[[f64; 4]; 4], z: &[f64; 4]) {
    o[0] += c[0][0] * z[0] + c[0][2] * z[2];
    o[1] += c[1][1] * z[1] + c[1][3] * z[3];
    o[2] += c[2][0] * z[0] + c[2][1] * z[1] + c[2][2] * z[2];
    o[3] += c[3][0] * z[0] + c[3][1] * z[1] + c[3][2] * z[2] + c[3][3] * z[3];
}

/// The outputs (w, ẇ, a, ȧ) of the state `z`.
#[inline]
fn outputs(coef: &[[[f64; 4]; 4]], z: &[[f64; 4]]) -> [f64; 4] {
    let mut o = [0.0; 4];
    for (c, a) in coef.iter().zip(z) {
        accumulate(&mut o, c, a);
    }
    o
}

#[inline(always)]
fn points_of(t: f64, o: [f64; 4]) -> [Pt; 2] {
    [
        Pt {
            t,
            y: o[0],
            dl: o[1],
            dr: o[1],
        },
        Pt {
            t,
            y: o[2],
            dl: o[3],
            dr: o[3],
        },
    ]
}

/// The regular grid of a passage: n steps of dt up to t_end.
#[derive(Clone, Copy, Debug)]
struct Grid {
    n: usize,
    dt: f64,
    t_end: f64,
}

impl Grid {
    fn t(&self, k: usize) -> f64 {
        if k >= self.n {
            self.t_end
        } else {
            k as f64 * self.dt
        }
    }
}

/// Walks the merged grid of regular samples and events.
#[derive(Clone, Copy, Debug, Default)]
struct Cursor {
    k: usize,
    ev: usize,
    t: f64,
    regular: bool,
    /// The last step went from a regular time to an event in one closed form (in `work.hop`).
    hop: bool,
}

impl Cursor {
    /// Steps the state in `work.zb` (post-jump at the previous point) to the next point into
    /// `work.za`; returns the point's time and the range of its events (jumps not yet applied).
    fn advance(&mut self, grid: &Grid, work: &mut PassageWork) -> Option<(f64, (usize, usize))> {
        let tk = if self.k <= grid.n {
            grid.t(self.k)
        } else {
            f64::INFINITY
        };
        let te = work.events.get(self.ev).map_or(f64::INFINITY, |e| e.t);
        let target = tk.min(te);
        if !target.is_finite() {
            return None;
        }
        let h = target - self.t;
        let hop = self.hop;
        self.hop = false;
        if h > 0.0 && self.regular && target == tk {
            for ((a, b), st) in work.za.iter_mut().zip(&work.zb).zip(&work.regular) {
                *a = st.apply(b);
            }
        } else if h > 0.0 && hop && target == tk {
            // From the one event after t_(k−1) on to t_k: E(dt − τ) = E(dt) E(τ)⁻¹, no new
            // closed form needed.
            for (((a, b), st), e) in work
                .za
                .iter_mut()
                .zip(&work.zb)
                .zip(&work.regular)
                .zip(&work.hop)
            {
                *a = st.after_inverse(e).apply(b);
            }
        } else if h > 0.0 {
            let from_regular = self.regular && target == te;
            work.hop.clear();
            for ((a, b), k) in work.za.iter_mut().zip(&work.zb).zip(&work.kernels) {
                let st = k.propagate(h);
                *a = st.apply(b);
                if from_regular {
                    work.hop.push(st);
                }
            }
            self.hop = from_regular;
        } else {
            work.za.copy_from_slice(&work.zb);
        }
        self.t = target;
        self.regular = target == tk;
        if self.regular {
            self.k += 1;
        }
        let start = self.ev;
        while work.events.get(self.ev).is_some_and(|e| e.t == target) {
            self.ev += 1;
        }
        Some((target, (start, self.ev)))
    }

    fn done(&self, grid: &Grid, work: &PassageWork) -> bool {
        self.k > grid.n && self.ev >= work.events.len()
    }
}

/// Which signal a tracker follows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Quantity {
    Deflection,
    Acceleration,
    /// The quasi-static deflection against the head position (state (F, G) per mode).
    Static,
}

impl ExactPassage {
    /// The refined peak of a tracked quantity: (value, time).
    fn peak(&self, tr: &Tracker, kernels: &[ModeKernel], which: Quantity) -> (f64, f64) {
        let (mut best, mut best_t) = (tr.grid, tr.grid_t);
        if !self.opts.refine {
            return (best, best_t);
        }
        let keep = (1.0 - CAND_TOL) * tr.best;
        for c in tr.cands.iter().filter(|c| c.est >= keep) {
            let (val, t) = match c.slot {
                None => (c.est, c.t0),
                Some(s) => {
                    let z0 = &tr.pool[s..s + 4 * self.modes.len()];
                    refine(c, |tau| self.eval(z0, kernels, which, tau))
                }
            };
            if val > best {
                best = val;
                best_t = t;
            }
        }
        (best, best_t)
    }

    /// Value and derivatives (y, ẏ, ÿ) of a quantity at τ after the state `z0`.
    fn eval(&self, z0: &[f64], kernels: &[ModeKernel], which: Quantity, tau: f64) -> [f64; 3] {
        let mut out = [0.0; 3];
        for (n, (m, k)) in self.modes.iter().zip(kernels).enumerate() {
            let s = [z0[4 * n], z0[4 * n + 1], z0[4 * n + 2], z0[4 * n + 3]];
            let [q, qd, f, g] = k.propagate(tau).apply(&s);
            let om = k.big_omega;
            let qdd = f - 2.0 * m.a * qd - m.omega2 * q;
            let (d, wt) = match which {
                Quantity::Deflection => ([q, qd, qdd], m.phi),
                Quantity::Acceleration => {
                    let qddd = om * g - 2.0 * m.a * qdd - m.omega2 * qd;
                    let q4 = -om * om * f - 2.0 * m.a * qddd - m.omega2 * qdd;
                    ([qdd, qddd, q4], m.phi)
                }
                Quantity::Static => ([f, om * g, -om * om * f], m.phi / m.omega2),
            };
            for i in 0..3 {
                out[i] += wt * d[i];
            }
        }
        out
    }
}

/// Safeguarded Newton on the slope of sign·y inside the candidate's segment, where it falls
/// from ≥ 0 to < 0; `eval(τ)` gives (y, ẏ, ÿ) at τ into the segment. Returns (sign·y, time).
fn refine(c: &Cand, eval: impl Fn(f64) -> [f64; 3]) -> (f64, f64) {
    let (mut lo, mut hi) = (0.0, c.len);
    let mut tau = c.theta * c.len;
    let tol = 1e-12 * c.len;
    let mut best = (f64::NEG_INFINITY, c.t0);
    for _ in 0..80 {
        let [y, dy, ddy] = eval(tau).map(|x| c.sign * x);
        if y > best.0 {
            best = (y, c.t0 + tau);
        }
        if dy > 0.0 {
            lo = tau;
        } else {
            hi = tau;
        }
        let newton = tau - dy / ddy;
        let next = if ddy < 0.0 && newton > lo && newton < hi {
            newton
        } else {
            0.5 * (lo + hi)
        };
        if (next - tau).abs() <= tol || hi - lo <= tol {
            let y2 = c.sign * eval(next)[0];
            if y2 > best.0 {
                best = (y2, c.t0 + next);
            }
            break;
        }
        tau = next;
    }
    best
}
