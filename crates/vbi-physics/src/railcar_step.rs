//! Exact stepping of one RailCar under prescribed contact deflections (what the RailCar FMU does
//! between two communication points), with lift-off and touch-down located inside the step.
//!
//! In each contact mode (which wheelsets touch the rail) the car is linear, ẋ = A x + B u(τ) with
//! x = [d, ḋ] (20 states) and the channels u = [w_1, w_2, w_3, w_4, 1] (the rail deflections under
//! the wheelsets, and the constant that carries P_k to a lifted wheelset). Over a step the inputs
//! are polynomials u(τ) = u0 + u1 τ + u2 τ²/2, so the step is exact:
//! x(h) = Φ x0 + Γ0 u0 + Γ1 u1 + Γ2 u2, with Φ = e^{Ah} and the Γ_j read off the exponential of
//! Van Loan's augmented matrix [[A, B, 0, 0], [0, 0, I, 0], [0, 0, 0, I], 0] h (nalgebra's
//! scaling-and-squaring Padé `exp`), cached per (step length, mode).
//!
//! The step is cut into sub-steps shorter than an eighth of the car's shortest period, and at the
//! end of each the gaps g_k = P_k + k_h (z_wk − w_k) are checked against the mode: a wheelset in
//! contact whose gap turned negative has lifted off, a lifted one whose gap turned positive has
//! touched down. The time is found by the Illinois method on the exact trajectory (to 1e-12 s),
//! the mode switched there, and the rest of the sub-step taken in the new mode: the stepper has
//! no discretisation error beyond round-off, with or without contact changes.

use nalgebra::{DMatrix, SMatrix, SVector};

use super::railcar::{CarMatrix, RailCarParams, N_DOF, N_WHEELS, WHEEL_DOF};
use super::sdof::bounded_substeps;
use super::switching::regula_falsi;
use std::convert::Infallible;
use vbi_core::{Error, Result};

/// States of one car (positions and velocities).
pub const N_STATE: usize = 2 * N_DOF;
/// Input channels: the four rail deflections and the constant 1.
pub const CHANNELS: usize = N_WHEELS + 1;

/// The state [d, ḋ] of one car.
pub type CarState = SVector<f64, N_STATE>;
type Phi = SMatrix<f64, N_STATE, N_STATE>;
type Gamma = SMatrix<f64, N_STATE, CHANNELS>;
type Channels = SVector<f64, CHANNELS>;

/// Which wheelsets touch the rail.
pub type Mode = [bool; N_WHEELS];

/// Most contact changes (lift-offs and touch-downs) in one step: more is a contact that chatters.
pub const MAX_EVENTS_PER_STEP: usize = 64;

/// Sub-steps per shortest period of the car at which the gaps are checked.
const MONITOR_PER_PERIOD: f64 = 8.0;

/// Cached propagators (step lengths × modes).
const CACHE: usize = 32;

/// A change of contact at `t` (s, from the start of the step): wheelset `wheel` (0-based) lifted
/// off (`lift_off`) or touched down.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactEvent {
    pub t: f64,
    pub wheel: usize,
    pub lift_off: bool,
}

/// A rail deflection over the step: w(τ) = c[0] + c[1] τ + c[2] τ²/2.
pub type RailPoly = [f64; 3];

/// x(h) = Φ x0 + Σ Γ_j u_j for one step length and mode.
#[derive(Clone, Debug)]
struct Propagator {
    phi: Phi,
    gamma: [Gamma; 3],
}

/// One car advanced exactly under prescribed rail deflections.
#[derive(Clone, Debug)]
pub struct RailCarStepper {
    params: RailCarParams,
    p_k: f64,
    m_inv: [f64; N_DOF],
    k: CarMatrix,
    c: CarMatrix,
    x: CarState,
    mode: Mode,
    h_monitor: f64,
    /// (key, time of last use, propagator).
    cache: Vec<((u64, u8), u64, Propagator)>,
    clock: u64,
    built: std::cell::Cell<usize>,
    events: Vec<ContactEvent>,
}

impl RailCarStepper {
    /// The car at rest in static equilibrium on rigid track, every wheelset in contact.
    pub fn new(params: &RailCarParams, g: f64) -> Result<Self> {
        params.validate("")?;
        vbi_core::check_non_negative("g", g)?;
        let period = 2.0 * std::f64::consts::PI / params.omega_max();
        Ok(RailCarStepper {
            p_k: params.static_load(g),
            m_inv: params.mass_diagonal().map(|m| 1.0 / m),
            k: params.stiffness(),
            c: params.damping(),
            params: params.clone(),
            x: CarState::zeros(),
            mode: [true; N_WHEELS],
            h_monitor: period / MONITOR_PER_PERIOD,
            cache: Vec::new(),
            clock: 0,
            built: std::cell::Cell::new(0),
            events: Vec::new(),
        })
    }

    pub fn params(&self) -> &RailCarParams {
        &self.params
    }
    /// The static wheel load P_k (N).
    pub fn static_load(&self) -> f64 {
        self.p_k
    }
    /// The state [d, ḋ].
    pub fn x(&self) -> &CarState {
        &self.x
    }
    /// Sets the state [d, ḋ] (finite values); the mode follows the gaps at the next step.
    pub fn set_x(&mut self, x: &[f64]) -> Result<()> {
        if x.len() != N_STATE || x.iter().any(|v| !v.is_finite()) {
            return Err(Error::Msg(format!(
                "RailCar state has {} values, expected {N_STATE} finite ones",
                x.len()
            )));
        }
        self.x = CarState::from_column_slice(x);
        Ok(())
    }
    /// The contact mode after the last step.
    pub fn mode(&self) -> Mode {
        self.mode
    }
    /// Sets the contact mode (restoring a saved state).
    pub fn set_mode(&mut self, mode: Mode) {
        self.mode = mode;
    }
    /// The contact changes of the last step (times from its start).
    pub fn events(&self) -> &[ContactEvent] {
        &self.events
    }
    /// Longest sub-step at which the gaps are checked (s).
    pub fn monitor_step(&self) -> f64 {
        self.h_monitor
    }

    /// The gaps g_k = P_k + k_h (z_wk − w_k) of state `x` over rails at `w`.
    pub fn gaps(&self, x: &CarState, w: &[f64; N_WHEELS]) -> [f64; N_WHEELS] {
        std::array::from_fn(|k| self.p_k + self.params.k_h * (x[WHEEL_DOF + k] - w[k]))
    }

    /// The contact forces max(0, g_k) now, over rails at `w`.
    pub fn forces(&self, w: &[f64; N_WHEELS]) -> [f64; N_WHEELS] {
        self.gaps(&self.x, w).map(|g| self.params.contact_force(g))
    }

    /// The mode the gaps select: in contact where g_k > 0.
    pub fn mode_of(&self, x: &CarState, w: &[f64; N_WHEELS]) -> Mode {
        self.gaps(x, w).map(|g| g > 0.0)
    }

    /// A of ẋ = A x + B u in `mode`.
    fn a_matrix(&self, mode: Mode) -> Phi {
        let mut a = Phi::zeros();
        for i in 0..N_DOF {
            a[(i, N_DOF + i)] = 1.0;
            for j in 0..N_DOF {
                a[(N_DOF + i, j)] = -self.m_inv[i] * self.k[(i, j)];
                a[(N_DOF + i, N_DOF + j)] = -self.m_inv[i] * self.c[(i, j)];
            }
        }
        for (k, &on) in mode.iter().enumerate() {
            if on {
                let r = WHEEL_DOF + k;
                a[(N_DOF + r, r)] -= self.m_inv[r] * self.params.k_h;
            }
        }
        a
    }

    /// B of ẋ = A x + B u in `mode`: k_h w_k pulls a wheelset in contact, P_k pushes a lifted one.
    fn b_matrix(&self, mode: Mode) -> Gamma {
        let mut b = Gamma::zeros();
        for (k, &on) in mode.iter().enumerate() {
            let r = N_DOF + WHEEL_DOF + k;
            let mi = self.m_inv[WHEEL_DOF + k];
            if on {
                b[(r, k)] = self.params.k_h * mi;
            } else {
                b[(r, N_WHEELS)] = self.p_k * mi;
            }
        }
        b
    }

    /// The propagator of length `h` in `mode` from the exponential of Van Loan's matrix.
    fn propagator(&self, h: f64, mode: Mode) -> Propagator {
        const N: usize = N_STATE + 3 * CHANNELS;
        self.built.set(self.built.get() + 1);
        let (a, b) = (self.a_matrix(mode), self.b_matrix(mode));
        let mut m = DMatrix::<f64>::zeros(N, N);
        for i in 0..N_STATE {
            for j in 0..N_STATE {
                m[(i, j)] = a[(i, j)] * h;
            }
            for j in 0..CHANNELS {
                m[(i, N_STATE + j)] = b[(i, j)] * h;
            }
        }
        for j in 0..2 * CHANNELS {
            m[(N_STATE + j, N_STATE + CHANNELS + j)] = h;
        }
        let e = m.exp();
        let gamma = |j: usize| Gamma::from_fn(|r, c| e[(r, N_STATE + j * CHANNELS + c)]);
        Propagator {
            phi: Phi::from_fn(|r, c| e[(r, c)]),
            gamma: [gamma(0), gamma(1), gamma(2)],
        }
    }

    /// The cached propagator of length `h` in `mode` (least recently used dropped first: the
    /// step lengths of a master's regular grid differ in their last bits from step to step, a
    /// dozen distinct values over a run, and must stay cached while the one-off pieces cut at
    /// restart times come and go).
    fn cached(&mut self, h: f64, mode: Mode) -> usize {
        let key = (h.to_bits(), mode_bits(mode));
        self.clock += 1;
        if let Some(i) = self.cache.iter().position(|(k, _, _)| *k == key) {
            self.cache[i].1 = self.clock;
            return i;
        }
        let entry = (key, self.clock, self.propagator(h, mode));
        if self.cache.len() < CACHE {
            self.cache.push(entry);
            return self.cache.len() - 1;
        }
        let oldest = self.cache.iter().enumerate().min_by_key(|(_, e)| e.1);
        let i = oldest.map_or(0, |(i, _)| i);
        self.cache[i] = entry;
        i
    }

    /// Propagators computed so far (the cache's misses).
    pub fn propagators_built(&self) -> usize {
        self.built.get()
    }

    /// Advances the car over [0, h] under the rail deflections `w` (one polynomial per
    /// wheelset); refused, nothing changed, when the step needs too many sub-steps or the
    /// contact chatters. The contact changes are in [`RailCarStepper::events`] afterwards.
    pub fn advance(&mut self, h: f64, w: &[RailPoly; N_WHEELS]) -> Result<()> {
        self.events.clear();
        let nsub = self.substeps(h)?;
        let (x0, mode0) = (self.x, self.mode);
        let start = self.mode_of(&self.x, &at(w, 0.0));
        for k in 0..N_WHEELS {
            if start[k] != self.mode[k] {
                self.events.push(ContactEvent {
                    t: 0.0,
                    wheel: k,
                    lift_off: !start[k],
                });
            }
        }
        self.mode = start;
        let hs = h / nsub as f64;
        for s in 0..nsub {
            let (ta, tb) = (
                s as f64 * hs,
                if s + 1 == nsub {
                    h
                } else {
                    (s + 1) as f64 * hs
                },
            );
            if let Err(e) = self.substep(ta, tb, hs, w) {
                (self.x, self.mode) = (x0, mode0);
                return Err(e);
            }
        }
        Ok(())
    }

    /// The monitored sub-steps of a step of length `h` (refused when too many).
    fn substeps(&self, h: f64) -> Result<usize> {
        bounded_substeps(h, self.h_monitor, 4 * N_STATE * N_STATE, || {
            format!(
                "the car's shortest period {:.3e} s (contact k_h = {:e} N/m on M_w = {:e} kg), \
                 checked for lift-off every {:.3e} s",
                self.h_monitor * MONITOR_PER_PERIOD,
                self.params.k_h,
                self.params.m_w,
                self.h_monitor
            )
        })
    }

    /// The response of a perturbation over `h` (for a step's directional derivatives): from
    /// rest, without the wheel loads (the constant channel is 0), in the contact mode the last
    /// step ended in, under the rails shifted by the polynomials `dw`: the state at h and its
    /// rate there, δẋ = A δx + B δu(h). The car is linear in each mode, so this is the
    /// derivative of the step's end state (and rate) with respect to that shift of the rails
    /// held over the step. Taken over the same sub-steps as [`RailCarStepper::advance`], with
    /// the same cached propagators.
    pub fn perturbation(&mut self, h: f64, dw: &[RailPoly; N_WHEELS]) -> Result<[CarState; 2]> {
        let mode = self.mode;
        let mut x = CarState::zeros();
        if h > 0.0 {
            let nsub = self.substeps(h)?;
            let hs = h / nsub as f64;
            let i = self.cached(hs, mode);
            for s in 0..nsub {
                let mut u = channels(dw, s as f64 * hs);
                u[0][N_WHEELS] = 0.0;
                let p = &self.cache[i].2;
                x = p.phi * x + p.gamma[0] * u[0] + p.gamma[1] * u[1] + p.gamma[2] * u[2];
            }
        }
        let mut u = channels(dw, h)[0];
        u[N_WHEELS] = 0.0;
        let rate = self.a_matrix(mode) * x + self.b_matrix(mode) * u;
        Ok([x, rate])
    }

    /// One monitored sub-step [ta, tb] (nominal length `hs`, cached).
    fn substep(&mut self, ta: f64, tb: f64, hs: f64, w: &[RailPoly; N_WHEELS]) -> Result<()> {
        let mut t = ta;
        let mut cached = Some(hs);
        loop {
            let x_start = self.x;
            let x_end = match cached {
                Some(len) => {
                    let i = self.cached(len, self.mode);
                    apply(&self.cache[i].2, &x_start, w, t)
                }
                None => apply(&self.propagator(tb - t, self.mode), &x_start, w, t),
            };
            let gaps = self.gaps(&x_end, &at(w, tb));
            let bad: Vec<usize> = (0..N_WHEELS)
                .filter(|&k| (gaps[k] > 0.0) != self.mode[k])
                .collect();
            if bad.is_empty() {
                self.x = x_end;
                return Ok(());
            }
            if self.events.len() >= MAX_EVENTS_PER_STEP {
                return Err(Error::Solver(format!(
                    "the contact of wheelset {} chatters: more than {MAX_EVENTS_PER_STEP} \
                     lift-offs and touch-downs in one step (at {t:e} s into it)",
                    bad[0] + 1
                )));
            }
            let (te, k, xe) = bad
                .iter()
                .map(|&k| {
                    let (te, xe) = self.locate(k, t, tb, &x_start, w);
                    (te, k, xe)
                })
                .min_by(|a, b| a.0.total_cmp(&b.0))
                .expect("at least one contact changed");
            self.mode[k] = !self.mode[k];
            self.events.push(ContactEvent {
                t: te,
                wheel: k,
                lift_off: !self.mode[k],
            });
            self.x = xe;
            if tb - te <= 1e-15 * (1.0 + tb) {
                return Ok(());
            }
            t = te;
            cached = None;
        }
    }

    /// The first time in (ta, tb] where the gap of wheelset `k` takes the sign that contradicts
    /// the mode (Illinois method on the exact trajectory from `xa`), and the state there.
    fn locate(
        &self,
        k: usize,
        ta: f64,
        tb: f64,
        xa: &CarState,
        w: &[RailPoly; N_WHEELS],
    ) -> (f64, CarState) {
        let mode = self.mode;
        let state = |t: f64| {
            if t <= ta {
                *xa
            } else {
                apply(&self.propagator(t - ta, mode), xa, w, ta)
            }
        };
        let gap = |x: &CarState, t: f64| self.gaps(x, &at(w, t))[k];
        // f > 0 where the mode still holds (a gap that must stay positive, or negative).
        let sign = if mode[k] { 1.0 } else { -1.0 };
        let fa = sign * gap(xa, ta);
        if fa <= 0.0 {
            return (ta, *xa);
        }
        let xb = state(tb);
        let fb = sign * gap(&xb, tb);
        let eval = |c: f64| -> Result<(f64, CarState), Infallible> {
            let xc = state(c);
            Ok((sign * gap(&xc, c), xc))
        };
        regula_falsi((ta, fa), (tb, fb, xb), eval).unwrap_or_else(|e| match e {})
    }

    /// The state and its first three time derivatives now, under rails at `w` (the mode the
    /// gaps select now): ẋ = A x + B u, ẍ = A ẋ + B u̇, x⃛ = A ẍ + B ü.
    pub fn derivatives(&self, w: &[RailPoly; N_WHEELS]) -> [CarState; 4] {
        let mode = self.mode_of(&self.x, &at(w, 0.0));
        let (a, b) = (self.a_matrix(mode), self.b_matrix(mode));
        let u = channels(w, 0.0);
        let x1 = a * self.x + b * u[0];
        let x2 = a * x1 + b * u[1];
        let x3 = a * x2 + b * u[2];
        [self.x, x1, x2, x3]
    }
}

/// The bits of a mode (wheelset k in contact: bit k).
fn mode_bits(mode: Mode) -> u8 {
    mode.iter()
        .enumerate()
        .fold(0, |b, (k, &on)| b | ((on as u8) << k))
}

/// The rail deflections at τ.
fn at(w: &[RailPoly; N_WHEELS], tau: f64) -> [f64; N_WHEELS] {
    w.map(|c| c[0] + c[1] * tau + 0.5 * c[2] * tau * tau)
}

/// The channels' Taylor coefficients u0, u1, u2 at τ.
fn channels(w: &[RailPoly; N_WHEELS], tau: f64) -> [Channels; 3] {
    let mut u = [Channels::zeros(); 3];
    for (k, c) in w.iter().enumerate() {
        u[0][k] = c[0] + c[1] * tau + 0.5 * c[2] * tau * tau;
        u[1][k] = c[1] + c[2] * tau;
        u[2][k] = c[2];
    }
    u[0][N_WHEELS] = 1.0;
    u
}

/// x after the propagator `p` from `x` at τ = `t` under the rails `w`.
fn apply(p: &Propagator, x: &CarState, w: &[RailPoly; N_WHEELS], t: f64) -> CarState {
    let u = channels(w, t);
    p.phi * x + p.gamma[0] * u[0] + p.gamma[1] * u[1] + p.gamma[2] * u[2]
}

#[cfg(test)]
mod tests {
    use super::*;
    use vbi_solvers::{dopri5, Grid, OdeProblem};

    /// The same car as a first-order ODE with the unilateral law inside (for dopri5).
    struct Ode<'a> {
        s: &'a RailCarStepper,
        w: [RailPoly; N_WHEELS],
    }

    impl OdeProblem for Ode<'_> {
        fn dim(&self) -> usize {
            N_STATE
        }
        fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) {
            let x = CarState::from_column_slice(y);
            let gaps = self.s.gaps(&x, &at(&self.w, t));
            let d = x.fixed_rows::<N_DOF>(0);
            let v = x.fixed_rows::<N_DOF>(N_DOF);
            let f = -(self.s.k * d) - self.s.c * v;
            for i in 0..N_DOF {
                dy[i] = y[N_DOF + i];
                dy[N_DOF + i] = f[i] * self.s.m_inv[i];
            }
            for k in 0..N_WHEELS {
                let r = WHEEL_DOF + k;
                dy[N_DOF + r] += (self.s.p_k - gaps[k].max(0.0)) * self.s.m_inv[r];
            }
        }
    }

    fn rails() -> [RailPoly; N_WHEELS] {
        // Deflections of tens of micrometres (the static compression of the contact spring is
        // P/k_h = 54 µm: a rail that drops faster than the wheelset can follow lifts it off).
        [
            [1e-5, 2e-4, -4e-3],
            [5e-6, -1e-4, 3e-3],
            [0.0, 3e-5, 1e-3],
            [-2e-6, 0.0, -2e-3],
        ]
    }

    fn reference(s: &RailCarStepper, w: [RailPoly; N_WHEELS], h: f64) -> Vec<f64> {
        let grid = Grid::new(0.0, h, h).unwrap();
        let opts = dopri5::Options {
            rtol: 1e-12,
            atol: 1e-16,
            ..Default::default()
        };
        let (y, _) =
            dopri5::integrate(&Ode { s, w }, s.x().as_slice(), &grid, &opts, |_, _| ()).unwrap();
        y
    }

    #[test]
    fn one_step_is_exact_under_polynomial_rails() {
        // One step of 20 ms against 40 steps of 0.5 ms (both exact: they agree to round-off) and
        // against Dormand–Prince at rtol 1e-12. Measured: 1.2e-14 and 1.1e-11 of the largest state.
        let p = RailCarParams::default();
        let mut one = RailCarStepper::new(&p, 9.81).unwrap();
        let mut many = one.clone();
        let w = rails();
        let h = 0.02;
        one.advance(h, &w).unwrap();
        let n = 40;
        for i in 0..n {
            let tau = i as f64 * h / n as f64;
            let wi = w.map(|c| {
                [
                    c[0] + c[1] * tau + 0.5 * c[2] * tau * tau,
                    c[1] + c[2] * tau,
                    c[2],
                ]
            });
            many.advance(h / n as f64, &wi).unwrap();
        }
        let scale = one.x().amax();
        assert!(scale > 1e-4, "the car moved: {scale}");
        let d_many = (one.x() - many.x()).amax() / scale;
        let fresh = RailCarStepper::new(&p, 9.81).unwrap();
        let y = reference(&fresh, w, h);
        let d_ref = (one.x() - CarState::from_column_slice(&y)).amax() / scale;
        assert!(d_many < 1e-12, "sub-steps differ by {d_many:e}");
        assert!(d_ref < 1e-9, "dopri5 differs by {d_ref:e}");
        assert!(one.events().is_empty());
    }

    #[test]
    fn propagators_are_cached_per_step_length_and_contact_mode() {
        // A master's run alternates a few step lengths (its grid's last bits, the pieces cut at
        // restart times); each (sub-step length, mode) pair is built once and then reused.
        let p = RailCarParams::default();
        let mut s = RailCarStepper::new(&p, 9.81).unwrap();
        let hs = [0.001, 0.0005, 0.002];
        let mut first_round = 0;
        for i in 0..900 {
            let w = 1e-5 * (i as f64 * 0.01).sin();
            s.advance(hs[i % 3], &[[w, 0.0, 0.0]; N_WHEELS]).unwrap();
            if i == 2 {
                first_round = s.propagators_built();
            }
        }
        assert!(s.events().is_empty(), "the car stays on the rails");
        assert!(first_round >= 1);
        assert_eq!(
            s.propagators_built(),
            first_round,
            "no miss after the first round"
        );
        let before = s.propagators_built();
        s.advance(0.00075, &[[0.0; 3]; N_WHEELS]).unwrap();
        assert!(
            s.propagators_built() > before,
            "a new step length is a miss"
        );
    }

    #[test]
    fn lift_off_is_located_and_energy_is_conserved_through_it() {
        // The undamped car on rigid track thrown upward at 2 m/s: the wheelsets leave the rail,
        // fly and land again. The energy of DESIGN's equilibrium coordinates (contact potential
        // included) is conserved by the exact steps through every located event. Measured: 63
        // lift-offs and 59 touch-downs in 1 s, largest drift 6.3e-14 of the energy.
        let p = RailCarParams {
            c1: 0.0,
            c2: 0.0,
            ..Default::default()
        };
        let g = 9.81;
        let mut s = RailCarStepper::new(&p, g).unwrap();
        let mut x0 = [0.0; N_STATE];
        for i in 0..N_DOF {
            x0[N_DOF + i] = -2.0;
        }
        x0[N_DOF + 1] = 0.05;
        s.set_x(&x0).unwrap();
        let rail = [[0.0; 3]; N_WHEELS];
        let energy = |s: &RailCarStepper| {
            let x = s.x();
            p.energy(
                g,
                &x.as_slice()[..N_DOF],
                &x.as_slice()[N_DOF..],
                &[0.0; N_WHEELS],
            )
        };
        let e0 = energy(&s);
        let (mut lifts, mut lands, mut worst) = (0, 0, 0.0f64);
        for _ in 0..500 {
            s.advance(2e-3, &rail).unwrap();
            for e in s.events() {
                if e.lift_off {
                    lifts += 1
                } else {
                    lands += 1
                }
            }
            worst = worst.max((energy(&s) - e0).abs() / e0);
        }
        assert!(
            lifts >= 4 && lands >= 4,
            "{lifts} lift-offs, {lands} touch-downs"
        );
        assert!(worst < 1e-9, "energy drift {worst:e}");
    }

    #[test]
    fn a_lift_off_inside_a_step_matches_dopri5() {
        // The same throw, one step of 30 ms with events inside, against dopri5 with the max()
        // law (its error control resolves the kinks). Measured: 9.7e-11 of the largest state.
        let p = RailCarParams::default();
        let mut s = RailCarStepper::new(&p, 9.81).unwrap();
        let mut x0 = [0.0; N_STATE];
        for i in 0..N_DOF {
            x0[N_DOF + i] = -0.5;
        }
        s.set_x(&x0).unwrap();
        let y = reference(&s, [[0.0; 3]; N_WHEELS], 0.03);
        s.advance(0.03, &[[0.0; 3]; N_WHEELS]).unwrap();
        assert!(s.events().iter().any(|e| e.lift_off), "{:?}", s.events());
        let scale = s.x().amax();
        let d = (s.x() - CarState::from_column_slice(&y)).amax() / scale;
        assert!(d < 1e-8, "{d:e}");
    }

    #[test]
    fn derivatives_match_finite_differences() {
        let p = RailCarParams::default();
        let mut s = RailCarStepper::new(&p, 9.81).unwrap();
        s.advance(0.01, &rails()).unwrap();
        let w = rails();
        let d = s.derivatives(&w);
        // The wheelsets' 168 Hz mode makes the truncation error (h²/3) ω² ẍ: 3e-5 of ẋ at
        // h = 1e-5 s, 1e-8 at 2e-7 s.
        let h = 2e-7;
        let after = |k: f64| {
            let mut c = s.clone();
            c.advance(k * h, &w).unwrap();
            *c.x()
        };
        let (x1, x2, x3) = (after(1.0), after(2.0), after(3.0));
        let x0 = *s.x();
        let fd1 = (-3.0 * x0 + 4.0 * x1 - x2) / (2.0 * h);
        let fd2 = (2.0 * x0 - 5.0 * x1 + 4.0 * x2 - x3) / (h * h);
        assert!(
            (fd1 - d[1]).amax() < 1e-6 * d[1].amax(),
            "{:e}",
            (fd1 - d[1]).amax()
        );
        assert!(
            (fd2 - d[2]).amax() < 1e-3 * d[2].amax(),
            "{:e}",
            (fd2 - d[2]).amax()
        );
        assert_eq!(d[0], x0);
    }

    #[test]
    fn a_step_beyond_the_work_bound_is_refused_unchanged() {
        let mut s = RailCarStepper::new(&RailCarParams::default(), 9.81).unwrap();
        let before = *s.x();
        let e = s.advance(1e6, &rails()).unwrap_err().to_string();
        assert!(e.contains("period"), "{e}");
        assert_eq!(s.x(), &before);
    }
}
