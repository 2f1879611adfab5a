//! Fast RailCar train passages on the modal bridge: fixed-step Newmark with each car condensed onto its four wheelset contacts.
//!
//! The equations are [`crate::railcar_coupled`]'s (modal beam in the symmetric form
//! M_b q̈ + C_b q̇ + K_b q = Σ φ(x_k) F_k, M_b = mL/2, cars M d̈ + C ḋ + K d = E (P − F)), advanced by
//! Newmark's average acceleration (γ = ½, β = ¼) at a fixed step h. At h the effective matrix of a
//! car, D = a0 M + a1 C + K + k_h Σ_pressing e eᵀ, is constant for each of the 16 contact patterns,
//! so [`RailCarPassage`] inverts it once per pattern and eliminates the car onto its wheelsets:
//! the bridge sees the constant 4×4 Schur block S = k_h (I − k_h G), G = Eᵀ D⁻¹ E, through the
//! mode shapes of the wheelsets, B = A + Σ Φ S Φᵀ (n × n, n modes). A step costs O(cars on the span
//! × modes): cars before the span rest in static equilibrium on the rigid track (their state is
//! exactly zero), cars that have left no longer act on the bridge and are dropped. A contact whose
//! force would turn negative at the end of a step lifts off for that step (the step is re-solved,
//! and counted); a lifted one whose gap closes touches down the same way.
//!
//! The step resolves the fastest component (the wheelsets on their contact springs for real
//! cars), whose period error is pre-warped away ([`corrected_contact`]).
//!
//! The peaks of |w| and |a| at the monitored point are the step maxima refined by the parabola
//! through the three samples around them ([`RailCarPeaks`]).

use nalgebra::{Matrix4, SMatrix};

use super::bridge::ModalBridge;
use super::passage::PassagePeaks;
use super::railcar::{CarMatrix, CarVector, RailCarParams, N_DOF, N_WHEELS, WHEEL_DOF};
use super::railcar_coupled::check_train;
use vbi_core::{check_positive, Error, Result};

/// Most steps of one passage (a bound checked before the loop starts).
pub const MAX_STEPS: usize = 50_000_000;

/// Default steps per period of the fastest component (the contact mode for the default coach):
/// with the contact correction, w_max and a_max within 1e-3 of the converged solve (the study in
/// `crates/vbi-physics/tests/railcar_passage.rs`, `vbi bench sweep --model railcar`).
pub const STEPS_PER_PERIOD: f64 = 96.0;

/// The condensed car of one contact pattern (bit k set: wheelset k presses).
#[derive(Clone, Debug)]
struct Pattern {
    dinv: CarMatrix,
    s: Matrix4<f64>,
}

/// The motion state of one car (displacement, velocity, acceleration) and its contact pattern.
#[derive(Clone, Copy, Debug)]
struct CarState {
    d: CarVector,
    v: CarVector,
    a: CarVector,
    mask: usize,
}

impl CarState {
    fn rest() -> Self {
        CarState {
            d: CarVector::zeros(),
            v: CarVector::zeros(),
            a: CarVector::zeros(),
            mask: (1 << N_WHEELS) - 1,
        }
    }
}

/// Peaks of a RailCar passage and what the stepping did.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct RailCarPeaks {
    pub peaks: PassagePeaks,
    /// Wheelset lift-offs (contact switched off for a step).
    pub lift_offs: usize,
    /// Newmark steps.
    pub steps: usize,
}

/// Buffers of a passage (reused across passages on one thread).
#[derive(Clone, Debug, Default)]
pub struct RailCarWork {
    cars: Vec<CarState>,
    trial: Vec<CarState>,
    /// Per car of the window: the trial contact pattern.
    mask: Vec<usize>,
    /// Per car of the window: the contacts switched in this step (bits).
    flipped: Vec<usize>,
    /// Per car of the window: its wheelsets on the span (bits).
    on: Vec<usize>,
    /// Offsets e_j of the train's wheelsets behind the first and sin, cos of k1 e_j.
    offsets: Vec<f64>,
    rot: Vec<(f64, f64)>,
    q: [Vec<f64>; 3],
    qn: Vec<f64>,
    b: Vec<f64>,
    rhs: Vec<f64>,
    /// Per car of the window: the mode shapes of its 4 wheelsets (4 × n) and D⁻¹ r.
    phi: Vec<f64>,
    dr: Vec<CarVector>,
}

/// Options of a RailCar passage.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RailCarPassageOptions {
    /// Monitored point x (m), on the span.
    pub monitor: f64,
    /// Free vibration after the last wheelset leaves (s).
    pub free_vibration: f64,
    /// Newmark step (s).
    pub dt: f64,
    /// Correct the contact stiffness for Newmark's period error of the contact mode
    /// ([`corrected_contact`]; on by default in the sweep).
    pub contact_correction: bool,
}

/// Passages of trains of identical RailCars over one modal bridge (see the module docs).
#[derive(Clone, Debug)]
pub struct RailCarPassage {
    bridge: ModalBridge,
    car: RailCarParams,
    opts: RailCarPassageOptions,
    p_k: f64,
    /// Modal mass mL/2, and per mode the damping in the same form.
    bm: f64,
    bc: Vec<f64>,
    /// a0 M_b + a1 C_b + K_b (diagonal).
    a_eff: Vec<f64>,
    monitor: Vec<f64>,
    car_m: CarVector,
    patterns: Vec<Pattern>,
}

impl RailCarPassage {
    /// The passage solver of `car` (under gravity `g`) on `bridge`; errors name the field.
    pub fn new(
        bridge: &ModalBridge,
        car: RailCarParams,
        g: f64,
        opts: RailCarPassageOptions,
    ) -> Result<Self> {
        car.validate("railcar.")?;
        check_positive("g", g)?;
        check_positive("dt", opts.dt)?;
        let l = bridge.params().length;
        if !(opts.monitor.is_finite() && opts.monitor > 0.0 && opts.monitor < l) {
            return Err(Error::param(
                "monitor",
                format!("must lie inside the span (0, {l}) m, got {}", opts.monitor),
            ));
        }
        if !(opts.free_vibration.is_finite() && opts.free_vibration >= 0.0) {
            return Err(Error::param("free_vibration", "must be >= 0 s"));
        }
        let h = opts.dt;
        let car = if opts.contact_correction {
            corrected_contact(car, h)
        } else {
            car
        };
        let (a0, a1) = (4.0 / (h * h), 2.0 / h);
        let bm = 0.5 * bridge.params().mass_per_length * l;
        let bc: Vec<f64> = bridge.damping_rates().iter().map(|r| bm * r).collect();
        let bk: Vec<f64> = bridge.omegas().iter().map(|w| bm * w * w).collect();
        let a_eff = bc
            .iter()
            .zip(&bk)
            .map(|(c, k)| a0 * bm + a1 * c + k)
            .collect();
        let monitor = (1..=bridge.n_modes())
            .map(|n| bridge.shape(n, opts.monitor).0)
            .collect();
        let car_m = CarVector::from_column_slice(&car.mass_diagonal());
        let (car_c, car_k) = (car.damping(), car.stiffness());
        let patterns = (0..1 << N_WHEELS)
            .map(|mask| pattern(&car, &car_m, &car_c, &car_k, (a0, a1), mask))
            .collect::<Result<Vec<_>>>()?;
        Ok(RailCarPassage {
            bridge: bridge.clone(),
            p_k: car.static_load(g),
            car,
            opts,
            bm,
            bc,
            a_eff,
            monitor,
            car_m,
            patterns,
        })
    }

    /// The default step (s): [`STEPS_PER_PERIOD`] steps per period of the fastest component
    /// the peaks see, the bridge's highest kept mode or the car's wheelsets bouncing on their
    /// contact springs (~168 Hz for the default coach; it dominates the a_max error).
    pub fn auto_step(bridge: &ModalBridge, car: &RailCarParams) -> f64 {
        Self::step_for(bridge, car, STEPS_PER_PERIOD)
    }

    /// The step of `steps_per_period` steps per period of the fastest component (s).
    pub fn step_for(bridge: &ModalBridge, car: &RailCarParams, steps_per_period: f64) -> f64 {
        let top = bridge
            .omegas()
            .iter()
            .fold(car.omega_max(), |a, b| a.max(*b));
        2.0 * std::f64::consts::PI / (top * steps_per_period)
    }

    pub fn options(&self) -> &RailCarPassageOptions {
        &self.opts
    }

    /// Offsets of the wheelsets behind the first one of a train of `cars` cars `car_length` apart.
    pub fn offsets(&self, cars: usize, car_length: f64) -> Vec<f64> {
        (0..cars)
            .flat_map(|c| self.car.wheel_offsets().map(|e| e + c as f64 * car_length))
            .collect()
    }

    /// The static wheel load P_k (N).
    pub fn wheel_load(&self) -> f64 {
        self.p_k
    }

    /// A passage of `cars` cars at speed `v` (m/s), the first wheelset entering at t = 0.
    pub fn run(
        &self,
        cars: usize,
        car_length: f64,
        v: f64,
        work: &mut RailCarWork,
    ) -> Result<RailCarPeaks> {
        check_train(&self.car, cars, car_length)?;
        if !(v.is_finite() && v > 0.0) {
            return Err(Error::param("speed", format!("must be > 0, got {v} m/s")));
        }
        let l = self.bridge.params().length;
        let spacing = if cars > 1 { car_length } else { 0.0 };
        let last = (cars - 1) as f64 * spacing + self.car.wheelbase();
        let t_end = (last + l) / v + self.opts.free_vibration;
        let steps = (t_end / self.opts.dt).ceil();
        if steps.is_nan() || steps > MAX_STEPS as f64 {
            return Err(Error::param(
                "dt",
                format!("{steps} steps for one passage, at most {MAX_STEPS}; use a larger step"),
            ));
        }
        // Stepped at dt exactly (the effective matrices are for dt), to t_end or just beyond.
        let steps = steps as usize;
        let n = self.bridge.n_modes();
        work.reset(cars, n);
        let k1 = self.bridge.wavenumbers()[0];
        for c in 0..cars {
            for e in self.car.wheel_offsets() {
                let e = e + c as f64 * spacing;
                work.offsets.push(e);
                work.rot.push((k1 * e).sin_cos());
            }
        }
        let mut out = RailCarPeaks {
            steps,
            ..Default::default()
        };
        let mut w = Tracker::default();
        let mut a = Tracker::default();
        let (mut first, mut end) = (0usize, 0usize);
        for i in 1..=steps {
            let t = i as f64 * self.opts.dt;
            let front = v * t;
            while end < cars && front - end as f64 * spacing >= 0.0 {
                work.cars[end] = CarState::rest();
                end += 1;
            }
            while first < end && front - first as f64 * spacing - self.car.wheelbase() > l {
                first += 1;
            }
            out.lift_offs += self.step(work, front, first..end)?;
            let q = &work.q;
            let wm: f64 = q[0].iter().zip(&self.monitor).map(|(x, p)| x * p).sum();
            let am: f64 = q[2].iter().zip(&self.monitor).map(|(x, p)| x * p).sum();
            w.push(t, wm);
            a.push(t, am);
        }
        let dt = self.opts.dt;
        out.peaks = PassagePeaks {
            w_max: w.refined(dt),
            t_w: w.t_best,
            a_max: a.refined(dt),
            t_a: a.t_best,
            w_grid: w.best,
            a_grid: a.best,
            points: steps,
            t_end: steps as f64 * dt,
        };
        Ok(out)
    }

    /// One Newmark step to the time where the first wheelset is at `front`, for the cars of
    /// `window`; re-solved while a contact switches. Returns the lift-offs.
    fn step(
        &self,
        work: &mut RailCarWork,
        front: f64,
        window: std::ops::Range<usize>,
    ) -> Result<usize> {
        let n = self.bridge.n_modes();
        let nc = window.len();
        work.on.clear();
        work.on.resize(nc, 0);
        self.shapes(work, front, window.clone());
        work.mask.clear();
        work.mask
            .extend(work.cars[window.clone()].iter().map(|c| c.mask));
        work.flipped.clear();
        work.flipped.resize(nc, 0);
        work.trial.resize(nc, CarState::rest());
        let mut lift_offs = 0;
        // Each contact switches at most once per step, so N_WHEELS * nc + 1 solves suffice.
        for _ in 0..=N_WHEELS * nc {
            self.solve_bridge(work, window.start, n, nc);
            if !self.update_cars(work, window.start, n, nc, &mut lift_offs) {
                work.cars[window].copy_from_slice(&work.trial[..nc]);
                self.commit_bridge(work);
                return Ok(lift_offs);
            }
        }
        Err(Error::Solver(
            "RailCar passage: the contact patterns did not settle in one step".into(),
        ))
    }

    /// Mode shapes of the wheelsets of the window's cars into `work.phi` (zero off the span):
    /// sin(k1 (x_f − e_j)) from sin, cos of k1 x_f and the precomputed ones of k1 e_j, then the
    /// higher modes by the Chebyshev recurrence sin((n+1)θ) = 2 cos θ sin(nθ) − sin((n−1)θ).
    fn shapes(&self, work: &mut RailCarWork, front: f64, window: std::ops::Range<usize>) {
        let n = self.bridge.n_modes();
        let l = self.bridge.params().length;
        let (sf, cf) = (self.bridge.wavenumbers()[0] * front).sin_cos();
        work.phi.clear();
        work.phi.resize(window.len() * N_WHEELS * n, 0.0);
        for (ci, c) in window.enumerate() {
            let mut on = 0;
            for k in 0..N_WHEELS {
                let j = c * N_WHEELS + k;
                let x = front - work.offsets[j];
                if !(0.0..=l).contains(&x) {
                    continue;
                }
                on |= 1 << k;
                let (se, ce) = work.rot[j];
                let (s1, c1) = (sf * ce - cf * se, cf * ce + sf * se);
                let row = &mut work.phi[(ci * N_WHEELS + k) * n..][..n];
                let (mut prev, mut cur) = (0.0, s1);
                for r in row.iter_mut() {
                    *r = cur;
                    (prev, cur) = (cur, 2.0 * c1 * cur - prev);
                }
            }
            work.on[ci] = on;
        }
    }

    /// Assembles B q = rhs for the trial contact patterns and solves it into `work.qn`; the
    /// cars' D⁻¹ r into `work.dr`.
    fn solve_bridge(&self, work: &mut RailCarWork, first: usize, n: usize, nc: usize) {
        let h = self.opts.dt;
        let (a0, a1, a2) = (4.0 / (h * h), 2.0 / h, 4.0 / h);
        let [q, qd, qdd] = &work.q;
        work.b.fill(0.0);
        for i in 0..n {
            work.b[i * n + i] = self.a_eff[i];
            work.rhs[i] =
                self.bm * (a0 * q[i] + a2 * qd[i] + qdd[i]) + self.bc[i] * (a1 * q[i] + qd[i]);
        }
        work.dr.clear();
        for ci in 0..nc {
            let st = &work.cars[first + ci];
            let mask = work.mask[ci];
            let pat = &self.patterns[mask];
            let mut r = self.car_m.component_mul(&(st.d * a0 + st.v * a2 + st.a))
                + damping_mul(&self.car, &(st.d * a1 + st.v));
            for k in 0..N_WHEELS {
                if mask & (1 << k) == 0 {
                    r[WHEEL_DOF + k] += self.p_k;
                }
            }
            let dr = pat.dinv * r;
            work.dr.push(dr);
            let live = mask & work.on[ci];
            let phi = &work.phi[ci * N_WHEELS * n..][..N_WHEELS * n];
            for k in 0..N_WHEELS {
                if live & (1 << k) == 0 {
                    continue;
                }
                let pk = &phi[k * n..][..n];
                let f = self.p_k + self.car.k_h * dr[WHEEL_DOF + k];
                for i in 0..n {
                    work.rhs[i] += pk[i] * f;
                }
                for j in 0..N_WHEELS {
                    if live & (1 << j) == 0 {
                        continue;
                    }
                    let s = pat.s[(k, j)];
                    let pj = &phi[j * n..][..n];
                    for (r, brow) in work.b.chunks_exact_mut(n).enumerate() {
                        let u = pk[r] * s;
                        for (bc, p) in brow.iter_mut().zip(pj) {
                            *bc += u * p;
                        }
                    }
                }
            }
        }
        work.qn.copy_from_slice(&work.rhs);
        if work.on.iter().zip(&work.mask).any(|(o, m)| o & m != 0) {
            cholesky_solve(&mut work.b, n, &mut work.qn);
        } else {
            // No contact on the span: the modes are uncoupled.
            for (x, a) in work.qn.iter_mut().zip(&self.a_eff) {
                *x /= a;
            }
        }
    }

    /// The cars' new states from the bridge's into `work.trial`; switches the contacts that
    /// contradict their new gaps (each at most once per step). True when one switched: the step
    /// is then re-solved from the start-of-step states with the new patterns.
    fn update_cars(
        &self,
        work: &mut RailCarWork,
        first: usize,
        n: usize,
        nc: usize,
        lift_offs: &mut usize,
    ) -> bool {
        let h = self.opts.dt;
        let (a0, a2) = (4.0 / (h * h), 4.0 / h);
        let kh = self.car.k_h;
        let mut switched = false;
        for ci in 0..nc {
            let phi = &work.phi[ci * N_WHEELS * n..][..N_WHEELS * n];
            let on = work.on[ci];
            let wk: [f64; N_WHEELS] = std::array::from_fn(|k| {
                if on & (1 << k) == 0 {
                    return 0.0;
                }
                phi[k * n..][..n]
                    .iter()
                    .zip(&work.qn)
                    .map(|(p, q)| p * q)
                    .sum()
            });
            let mask = work.mask[ci];
            let pat = &self.patterns[mask];
            let mut d = work.dr[ci];
            for k in 0..N_WHEELS {
                if mask & on & (1 << k) != 0 {
                    d += pat.dinv.column(WHEEL_DOF + k) * (kh * wk[k]);
                }
            }
            let mut new = mask;
            for k in 0..N_WHEELS {
                let bit = 1 << k;
                if work.flipped[ci] & bit != 0 {
                    continue;
                }
                let gap = self.p_k + kh * (d[WHEEL_DOF + k] - wk[k]);
                let pressing = new & bit != 0;
                if (pressing && gap < 0.0) || (!pressing && gap > 0.0) {
                    new ^= bit;
                    work.flipped[ci] |= bit;
                    *lift_offs += usize::from(pressing);
                }
            }
            if new != mask {
                work.mask[ci] = new;
                switched = true;
                continue;
            }
            let st = &work.cars[first + ci];
            let a = (d - st.d) * a0 - st.v * a2 - st.a;
            work.trial[ci] = CarState {
                v: st.v + (st.a + a) * (0.5 * h),
                a,
                d,
                mask,
            };
        }
        switched
    }

    /// Newmark update of the bridge to `work.qn`.
    fn commit_bridge(&self, work: &mut RailCarWork) {
        let h = self.opts.dt;
        let (a0, a2) = (4.0 / (h * h), 4.0 / h);
        let [q, qd, qdd] = &mut work.q;
        for i in 0..q.len() {
            let a = (work.qn[i] - q[i]) * a0 - qd[i] * a2 - qdd[i];
            qd[i] += (qdd[i] + a) * (0.5 * h);
            qdd[i] = a;
            q[i] = work.qn[i];
        }
    }
}

impl RailCarWork {
    fn reset(&mut self, cars: usize, n: usize) {
        self.cars.clear();
        self.cars.resize(cars, CarState::rest());
        for v in &mut self.q {
            v.clear();
            v.resize(n, 0.0);
        }
        self.qn.resize(n, 0.0);
        self.rhs.resize(n, 0.0);
        self.b.resize(n * n, 0.0);
        self.offsets.clear();
        self.rot.clear();
    }
}

/// The car with its contact stiffness corrected for Newmark's period error at step `h`.
///
/// The trapezoidal rule maps a mode of frequency ω to (2/h) atan(ωh/2): the wheelsets bouncing
/// on their contact springs (~168 Hz) ring lightly damped (ζ ≈ 0.9 %) for tens of periods after
/// each entry, and their phase error moves the peak bridge acceleration by ~1 % at 48 steps per
/// period. Pre-warping that mode, ω̃ = (2/h) tan(ωh/2), i.e. k̃_h + k1 = (k_h + k1)(tan x / x)²
/// with x = ωh/2, gives it its exact frequency on rigid track; the quasi-static coupling moves by
/// (k̃_h − k_h) k1 / k_h² ≈ 1e-6 (the contact spring is 1000× stiffer than the primary).
pub fn corrected_contact(car: RailCarParams, h: f64) -> RailCarParams {
    let x = 0.5 * car.omega_max() * h;
    let r = if x > 0.0 && x < 1.0 { x.tan() / x } else { 1.0 };
    let k_h = (car.k_h + car.k1) * r * r - car.k1;
    RailCarParams { k_h, ..car }
}

/// C y for the car's suspension damping C = Σ c a aᵀ, by its six connections (three nonzeros
/// each; the same C as [`RailCarParams::damping`]).
#[inline]
fn damping_mul(car: &RailCarParams, y: &CarVector) -> CarVector {
    let mut out = CarVector::zeros();
    for (i, s) in [(0, car.l_c), (1, -car.l_c)] {
        let b = 2 + 2 * i;
        let f = car.c2 * (y[0] + s * y[1] - y[b]);
        out[0] += f;
        out[1] += s * f;
        out[b] -= f;
    }
    for k in 0..N_WHEELS {
        let b = 2 + 2 * (k / 2);
        let r = if k % 2 == 0 { car.l_t } else { -car.l_t };
        let f = car.c1 * (y[b] + r * y[b + 1] - y[WHEEL_DOF + k]);
        out[b] += f;
        out[b + 1] += r * f;
        out[WHEEL_DOF + k] -= f;
    }
    out
}

/// The condensed car of contact pattern `mask` at Newmark constants (a0, a1).
fn pattern(
    car: &RailCarParams,
    m: &CarVector,
    c: &CarMatrix,
    k: &CarMatrix,
    (a0, a1): (f64, f64),
    mask: usize,
) -> Result<Pattern> {
    let mut d = c * a1 + k;
    for i in 0..N_DOF {
        d[(i, i)] += a0 * m[i];
    }
    for w in 0..N_WHEELS {
        if mask & (1 << w) != 0 {
            d[(WHEEL_DOF + w, WHEEL_DOF + w)] += car.k_h;
        }
    }
    let dinv = d
        .cholesky()
        .map(|f| f.inverse())
        .ok_or_else(|| Error::Solver("RailCar effective matrix is not positive definite".into()))?;
    let kh = car.k_h;
    let s = SMatrix::<f64, N_WHEELS, N_WHEELS>::from_fn(|i, j| {
        if mask & (1 << i) == 0 || mask & (1 << j) == 0 {
            return 0.0;
        }
        let delta = if i == j { 1.0 } else { 0.0 };
        kh * (delta - kh * dinv[(WHEEL_DOF + i, WHEEL_DOF + j)])
    });
    Ok(Pattern { dinv, s })
}

/// Solves the symmetric positive definite n × n system `b` x = `x` in place (b is overwritten by
/// its Cholesky factor, with the reciprocals of its diagonal on the diagonal).
fn cholesky_solve(b: &mut [f64], n: usize, x: &mut [f64]) {
    for j in 0..n {
        let (done, rest) = b.split_at_mut((j + 1) * n);
        let row_j = &mut done[j * n..];
        let d = row_j[j] - row_j[..j].iter().map(|v| v * v).sum::<f64>();
        let inv = 1.0 / d.sqrt();
        row_j[j] = inv;
        for row_i in rest.chunks_exact_mut(n) {
            let s = row_i[j]
                - row_i[..j]
                    .iter()
                    .zip(&row_j[..j])
                    .map(|(a, c)| a * c)
                    .sum::<f64>();
            row_i[j] = s * inv;
        }
    }
    for i in 0..n {
        let row = &b[i * n..][..n];
        let s = x[i]
            - row[..i]
                .iter()
                .zip(&x[..i])
                .map(|(a, c)| a * c)
                .sum::<f64>();
        x[i] = s * row[i];
    }
    for i in (0..n).rev() {
        let mut s = x[i];
        for k in i + 1..n {
            s -= b[k * n + i] * x[k];
        }
        x[i] = s * b[i * n + i];
    }
}

/// The running maximum of |y| on the steps and the parabola through the samples around it.
#[derive(Clone, Copy, Debug, Default)]
struct Tracker {
    prev: f64,
    best: f64,
    t_best: f64,
    before: f64,
    after: Option<f64>,
    pending: bool,
}

impl Tracker {
    #[inline]
    fn push(&mut self, t: f64, y: f64) {
        let y = y.abs();
        if y > self.best {
            (self.best, self.t_best, self.before) = (y, t, self.prev);
            (self.after, self.pending) = (None, true);
        } else if self.pending {
            (self.after, self.pending) = (Some(y), false);
        }
        self.prev = y;
    }

    /// The vertex of the parabola through the samples around the maximum (steps `dt` apart),
    /// or the maximum itself at the end of the record; moves `t_best` to the vertex.
    fn refined(&mut self, dt: f64) -> f64 {
        let (a, b) = (self.before, self.best);
        let Some(c) = self.after else { return b };
        let curv = a - 2.0 * b + c;
        if curv >= 0.0 {
            return b;
        }
        let p = 0.5 * (a - c) / curv;
        self.t_best += p * dt;
        b - 0.25 * (a - c) * p
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parabola_refines_a_sampled_sine_peak() {
        let dt = 0.01;
        let mut tr = Tracker::default();
        for i in 0..200 {
            let t = i as f64 * dt;
            tr.push(t, (2.0 * t + 0.3).sin());
        }
        let grid = tr.best;
        let r = tr.refined(dt);
        assert!((r - 1.0).abs() < 1e-7, "{r}");
        assert!(1.0 - grid > (r - 1.0).abs());
        assert!((tr.t_best - (std::f64::consts::FRAC_PI_2 - 0.3) / 2.0).abs() < 1e-4);
    }

    #[test]
    fn sparse_damping_is_the_car_matrix() {
        let car = RailCarParams::default();
        let y = CarVector::from_fn(|i, _| (i as f64 * 0.7).sin() + 0.1 * i as f64);
        let d = damping_mul(&car, &y) - car.damping() * y;
        assert!(d.amax() < 1e-9 * (car.damping() * y).amax(), "{d}");
    }

    #[test]
    fn cholesky_solves_a_small_spd_system() {
        let mut b = vec![4.0, 1.0, 0.5, 1.0, 3.0, 0.2, 0.5, 0.2, 2.0];
        let m = b.clone();
        let mut x = vec![1.0, 2.0, 3.0];
        cholesky_solve(&mut b, 3, &mut x);
        for i in 0..3 {
            let r: f64 = (0..3).map(|j| m[i * 3 + j] * x[j]).sum();
            assert!((r - [1.0, 2.0, 3.0][i]).abs() < 1e-12);
        }
    }
}
