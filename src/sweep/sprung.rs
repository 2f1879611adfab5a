//! The sweep's `sprung-axle` model: one sprung mass per axle (mass P/g), solved monolithically.
//!
//! Each axle of load P_j is a vehicle of total mass P_j / g built from a template (the seed's
//! oscillator or the `wheel` preset) by [`axle_vehicles`]: suspension frequency and damping ratio
//! kept, the wheel's m_w and k_h kept. A passage is the modal [`CoupledSystem`] of the bridge and
//! all the axles (the first axle enters at t = 0), integrated from rest by Dormand–Prince
//! (`--method rk45`, rtol 1e-8) or Newmark-β (the default: Fox–Goodwin on the structured modal
//! system at 48 steps per period of the fastest bridge component and of the fastest vehicle
//! frequency, see [`FOX_GOODWIN`]; or average acceleration at `--dt`), with the wheels' lift-offs
//! as solver events; the peaks of |w| and |a| at the monitored point are refined between the
//! samples (RK45: 64 per period of the fastest component, vehicles' included; Newmark: its steps)
//! by the cubic Hermite interpolant of (w, ẇ) and the parabola through the extreme a. The static maximum (for the DAF) is the moving-force train's: at rest
//! a sprung axle carries its load P_j.

use serde::{Deserialize, Serialize};

use super::{name_bridge, Method, SweepPlan, TrainCase};
use crate::error::{Error, Result};
use crate::physics::axles::axle_vehicles;
use crate::physics::{
    CoupledSystem, ExactPassage, ModalBridge, Motion, PassageOptions, PassagePeaks, PassageWork,
    Train, VehicleParams,
};
use crate::solvers::{dopri5, newmark, Grid};

/// Gravity of the axle masses M_j = P_j / g (m/s²).
pub const G: f64 = 9.81;

/// Samples per period of the fastest bridge component on the peak grid.
const SAMPLES: f64 = 64.0;

/// The template vehicle of every axle.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum AxleVehicle {
    /// The seed's sprung mass (suspension 2.03 Hz, damping ratio 4.8 %).
    #[default]
    Oscillator,
    /// The seed's sprung mass on the `wheel` preset (m_w = 2200 kg, k_h = 2.29e9 N/m).
    Wheel,
}

impl AxleVehicle {
    pub fn name(self) -> &'static str {
        match self {
            AxleVehicle::Oscillator => "oscillator",
            AxleVehicle::Wheel => "wheel",
        }
    }
    /// The template's parameters.
    pub fn params(self) -> VehicleParams {
        match self {
            AxleVehicle::Oscillator => VehicleParams::default(),
            AxleVehicle::Wheel => VehicleParams::default().with_preset_wheel(),
        }
    }
}

fn exact_refused() -> Error {
    Error::param(
        "--method",
        "exact is the moving-force model's closed-form step; sprung-axle passages are integrated by rk45 (the default) or newmark",
    )
}

/// Sprung axles on the modal bridges of the plan.
pub struct SprungAxleSolver {
    bridges: Vec<ModalBridge>,
    /// Mode shapes at each bridge's monitored point.
    monitor_shapes: Vec<Vec<f64>>,
    exact: Vec<ExactPassage>,
    trains: Vec<Train>,
    /// The vehicles (d_j, params) of each train.
    vehicles: Vec<Vec<(f64, VehicleParams)>>,
    method: Method,
    free_vibration: f64,
    /// RK45's samples per period of the fastest bridge component.
    samples: f64,
    /// The fastest vehicle frequency of each train (rad/s).
    vehicle_omega: Vec<f64>,
}

impl SprungAxleSolver {
    /// The solver of `plan` with every axle built from `template`.
    pub fn new(plan: &SweepPlan, template: &VehicleParams) -> Result<Self> {
        if let Method::Exact { .. } = plan.method {
            return Err(exact_refused());
        }
        let mut s = SprungAxleSolver {
            bridges: Vec::new(),
            monitor_shapes: Vec::new(),
            exact: Vec::new(),
            trains: Vec::new(),
            vehicles: Vec::new(),
            method: plan.method,
            free_vibration: plan.free_vibration,
            samples: SAMPLES,
            vehicle_omega: Vec::new(),
        };
        (s.bridges, s.monitor_shapes, s.exact) = modal_bridges(plan)?;
        for t in &plan.trains {
            let train = TrainCase::to_train(t)?;
            let vehicles = axle_vehicles(&train, template, G)?;
            s.vehicle_omega.push(fastest_vehicle(&vehicles));
            s.vehicles.push(vehicles);
            s.trains.push(train);
        }
        Ok(s)
    }

    /// The peak grid of a passage of `train` at `v` on bridge `b` (to 1 s after the last axle
    /// leaves by default): Newmark's steps, or RK45's samples (64 per fastest period).
    fn grid(&self, b: usize, train: usize, v: f64) -> Result<Grid> {
        let mb = &self.bridges[b];
        let l = mb.params().length;
        let t_end = (self.trains[train].length() + l) / v + self.free_vibration;
        let n = mb.n_modes() as f64;
        // The fastest component: the highest kept mode, the modes' passage, the vehicles' own.
        let bridge = mb.omegas()[mb.n_modes() - 1].max(n * std::f64::consts::PI * v / l);
        let fastest = bridge.max(self.vehicle_omega[train]);
        let tau = 2.0 * std::f64::consts::PI;
        let dt = match self.method {
            Method::Newmark { dt } => dt,
            Method::NewmarkPerMode { steps_per_period } => (tau / (bridge * steps_per_period))
                .min(tau / (self.vehicle_omega[train] * VEHICLE_STEPS_PER_PERIOD)),
            _ => tau / (fastest * self.samples),
        };
        Grid::new(0.0, t_end, dt)
    }

    /// Average acceleration at a given step; Fox–Goodwin (β = 1/12) at the default step.
    fn newmark_params(&self) -> newmark::Params {
        match self.method {
            Method::NewmarkPerMode { .. } => FOX_GOODWIN,
            _ => newmark::Params::default(),
        }
    }

    /// RK45's samples per period of the fastest bridge component (64; more for a reference).
    pub fn with_rk45_samples(mut self, samples: f64) -> Self {
        self.samples = samples;
        self
    }
}

/// The plan's modal bridges, their mode shapes at the monitor and their exact moving-force passages
/// (for the static maximum).
pub(crate) type ModalBridges = (Vec<ModalBridge>, Vec<Vec<f64>>, Vec<ExactPassage>);

/// [`ModalBridges`] of `plan` (errors name the bridge).
pub(crate) fn modal_bridges(plan: &SweepPlan) -> Result<ModalBridges> {
    let mut out: ModalBridges = Default::default();
    for b in &plan.bridges {
        let mb = ModalBridge::new(b.params.clone()).map_err(|e| name_bridge(e, &b.name))?;
        let opts = PassageOptions {
            monitor: b.monitor,
            ..PassageOptions::midspan(b.params.length)
        };
        let ex = ExactPassage::new(&mb, opts).map_err(|e| name_bridge(e, &b.name))?;
        out.1.push(
            (1..=mb.n_modes())
                .map(|n| mb.shape(n, b.monitor).0)
                .collect(),
        );
        out.0.push(mb);
        out.2.push(ex);
    }
    Ok(out)
}

/// Steps per period of the fastest bridge component of the default Newmark (the study in
/// tests/sweep_newmark_step.rs: within 0.1 % of the converged peaks).
pub const STEPS_PER_PERIOD: f64 = 48.0;

/// Steps per period of the fastest vehicle frequency (the wheel's contact mode) of the default
/// (tests/sweep_newmark_step.rs, the wheel preset: a_max 4.9e-3 off at 16, 5.8e-4 at 48).
pub const VEHICLE_STEPS_PER_PERIOD: f64 = 48.0;

/// Newmark β = 1/12, γ = 1/2 (Fox–Goodwin): the period error of an undamped mode is O((ωh)⁴)
/// instead of average acceleration's (ωh)²/12, for stability bounded by ωh < √6 on every
/// frequency of the system. The default step keeps ωh ≤ 2π/48 on the fastest bridge component and
/// on each vehicle's suspension and wheel-contact frequency (the 162 Hz contact mode of the wheel
/// preset shows in the deck's acceleration). On the bench case it meets 0.1 % of a_max at 48
/// steps per period where average acceleration needs ~180 (its a_max error 7.5e-3 at 64).
pub const FOX_GOODWIN: newmark::Params = newmark::Params {
    beta: 1.0 / 12.0,
    gamma: 0.5,
};

/// The fastest vehicle frequency of a train's axles (rad/s): suspension √(k/M), wheel contact
/// √(k_h/m_w).
fn fastest_vehicle(vehicles: &[(f64, VehicleParams)]) -> f64 {
    vehicles
        .iter()
        .map(|(_, v)| {
            let s = (v.stiffness / v.mass).sqrt();
            if v.has_wheel() {
                s.max((v.contact_stiffness / v.wheel_mass).sqrt())
            } else {
                s
            }
        })
        .fold(0.0, f64::max)
}

/// The running peaks of |w| and |a| at the monitor over a uniform grid, refined between the
/// samples: w by the cubic Hermite interpolant of (w, ẇ) on each interval where ẇ changes sign,
/// a by the parabola through a sample that is a local extremum and its two neighbours.
#[derive(Default)]
pub(crate) struct PeakTracker {
    peaks: PassagePeaks,
    /// (t, w, ẇ) of the last sample.
    last_w: Option<(f64, f64, f64)>,
    /// (t, a) of the last two samples, the later second.
    last_a: [Option<(f64, f64)>; 2],
}

impl PeakTracker {
    /// The peaks so far.
    pub(crate) fn peaks(&self) -> PassagePeaks {
        self.peaks
    }

    /// Takes the sample (t, w, ẇ, a) of a uniform grid.
    pub(crate) fn push(&mut self, t: f64, w: f64, wd: f64, a: f64) {
        let p = &mut self.peaks;
        p.points += 1;
        if w.abs() > p.w_grid {
            p.w_grid = w.abs();
        }
        if a.abs() > p.a_grid {
            p.a_grid = a.abs();
        }
        let mut offer_w = |v: f64, tv: f64| {
            if v > p.w_max {
                (p.w_max, p.t_w) = (v, tv);
            }
        };
        offer_w(w.abs(), t);
        if let Some((t0, w0, v0)) = self.last_w {
            if v0 * wd < 0.0 {
                let (s, val) = hermite_extremum(w0, w, v0 * (t - t0), wd * (t - t0));
                offer_w(val.abs(), t0 + s * (t - t0));
            }
        }
        self.last_w = Some((t, w, wd));
        let mut offer_a = |v: f64, tv: f64| {
            if v > p.a_max {
                (p.a_max, p.t_a) = (v, tv);
            }
        };
        offer_a(a.abs(), t);
        if let [Some((_, a0)), Some((t1, a1))] = self.last_a {
            let curv = a - 2.0 * a1 + a0;
            let extremum = (a1 - a0) * (a - a1) <= 0.0 && curv != 0.0;
            if extremum {
                let shift = 0.5 * (a0 - a) / curv;
                let peak = a1 - 0.125 * (a - a0) * (a - a0) / curv;
                offer_a(peak.abs(), t1 + shift * (t - t1));
            }
        }
        self.last_a = [self.last_a[1], Some((t, a))];
    }
}

/// The extremum of the cubic Hermite interpolant on [0, 1] of values y0, y1 and (scaled) slopes
/// s0, s1 of opposite signs: (s, y(s)) at the root of y' inside.
fn hermite_extremum(y0: f64, y1: f64, s0: f64, s1: f64) -> (f64, f64) {
    let y = |s: f64| {
        let (s2, s3) = (s * s, s * s * s);
        (2.0 * s3 - 3.0 * s2 + 1.0) * y0
            + (s3 - 2.0 * s2 + s) * s0
            + (-2.0 * s3 + 3.0 * s2) * y1
            + (s3 - s2) * s1
    };
    let dy = |s: f64| {
        (6.0 * s * s - 6.0 * s) * (y0 - y1)
            + (3.0 * s * s - 4.0 * s + 1.0) * s0
            + (3.0 * s * s - 2.0 * s) * s1
    };
    // y' changes sign on [0, 1]: bisection (bounded, 60 halvings reach the last bit).
    let (mut lo, mut hi) = (0.0, 1.0);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if dy(mid) * dy(lo) <= 0.0 {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    let s = 0.5 * (lo + hi);
    (s, y(s))
}

impl super::PassageSolver for SprungAxleSolver {
    fn peaks(
        &self,
        bridge: usize,
        train: usize,
        v: f64,
        _work: &mut PassageWork,
    ) -> Result<PassagePeaks> {
        if !(v.is_finite() && v > 0.0) {
            return Err(Error::param(
                "--speeds",
                format!("must be > 0, got {v} m/s"),
            ));
        }
        let sys = CoupledSystem::sprung_masses(
            self.bridges[bridge].clone(),
            Motion { speed: v, x0: 0.0 },
            &self.vehicles[train],
            G,
        )?;
        let grid = self.grid(bridge, train, v)?;
        let (nd, nq) = (sys.n_dof(), sys.bridge.n_modes());
        let phi = &self.monitor_shapes[bridge];
        let mut tracker = PeakTracker::default();
        let mut record = |t: f64, q: &[f64], qd: &[f64], acc: &[f64]| {
            let dot = |x: &[f64]| -> f64 { x.iter().zip(phi).map(|(a, b)| a * b).sum() };
            tracker.push(t, dot(q), dot(qd), dot(acc));
        };
        let y0 = vec![0.0; 2 * nd];
        match self.method {
            Method::Newmark { .. } | Method::NewmarkPerMode { .. } => {
                let mut sys = sys;
                let observe =
                    |t, u: &[f64], v: &[f64], a: &[f64]| record(t, &u[..nq], &v[..nq], &a[..nq]);
                newmark::integrate_events(
                    &mut sys,
                    self.newmark_params(),
                    &y0[..nd],
                    &y0[nd..],
                    &grid,
                    1,
                    observe,
                    |_| (),
                )?;
            }
            Method::Rk45 { rtol } => {
                let scale = self.bridges[bridge].load_factor() * self.trains[train].total_load()
                    / self.bridges[bridge].omegas()[0].powi(2);
                let o = dopri5::Options {
                    rtol,
                    atol: rtol * 1e-3 * scale,
                    ..Default::default()
                };
                let mut acc = vec![0.0; nd];
                let observe = |t, y: &[f64]| {
                    sys.accelerations(t, &y[..nd], &y[nd..], &mut acc);
                    record(t, &y[..nq], &y[nd..nd + nq], &acc[..nq]);
                };
                dopri5::integrate_events(&sys, &y0, &grid, &o, observe, |_| ())?;
            }
            Method::Exact { .. } => return Err(exact_refused()),
        }
        Ok(PassagePeaks {
            t_end: grid.t_end(),
            ..tracker.peaks()
        })
    }

    fn static_max(&self, bridge: usize, train: usize, work: &mut PassageWork) -> Result<f64> {
        Ok(self.exact[bridge].static_peak(&self.trains[train], work)?.0)
    }
}
