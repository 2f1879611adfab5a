//! The sweep's `sprung-axle` model: one sprung mass per axle (mass P/g), solved monolithically.
//!
//! Each axle of load P_j is a vehicle of total mass P_j / g built from a template (the seed's
//! oscillator or the `wheel` preset) by [`axle_vehicles`]: suspension frequency and damping ratio
//! kept, the wheel's m_w and k_h kept. A passage is the modal [`CoupledSystem`] of the bridge and
//! all the axles (the first axle enters at t = 0), integrated from rest by Dormand–Prince
//! (default, rtol 1e-8) or Newmark-β, with the wheels' lift-offs as solver events; the peaks of
//! |w| and |a| at the monitored point are the maxima over a grid of 64 samples per period of the
//! fastest bridge component. The static maximum (for the DAF) is the moving-force train's: at rest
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
        };
        for b in &plan.bridges {
            let mb = ModalBridge::new(b.params.clone()).map_err(|e| name_bridge(e, &b.name))?;
            let opts = PassageOptions {
                monitor: b.monitor,
                ..PassageOptions::midspan(b.params.length)
            };
            let ex = ExactPassage::new(&mb, opts).map_err(|e| name_bridge(e, &b.name))?;
            s.monitor_shapes.push(
                (1..=mb.n_modes())
                    .map(|n| mb.shape(n, b.monitor).0)
                    .collect(),
            );
            s.bridges.push(mb);
            s.exact.push(ex);
        }
        for t in &plan.trains {
            let train = TrainCase::to_train(t)?;
            s.vehicles.push(axle_vehicles(&train, template, G)?);
            s.trains.push(train);
        }
        Ok(s)
    }

    /// The peak grid of a passage of `train` at `v` on bridge `b` (to 1 s after the last axle
    /// leaves by default).
    fn grid(&self, b: usize, train: usize, v: f64) -> Result<Grid> {
        let mb = &self.bridges[b];
        let l = mb.params().length;
        let t_end = (self.trains[train].length() + l) / v + self.free_vibration;
        let n = mb.n_modes() as f64;
        let fastest = mb.omegas()[mb.n_modes() - 1].max(n * std::f64::consts::PI * v / l);
        let dt = match self.method {
            Method::Newmark { dt } => dt,
            _ => 2.0 * std::f64::consts::PI / (fastest * SAMPLES),
        };
        Grid::new(0.0, t_end, dt)
    }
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
        let mut peaks = PassagePeaks {
            t_end: grid.t_end(),
            ..Default::default()
        };
        let mut record = |t: f64, q: &[f64], acc: &[f64]| {
            let w: f64 = q.iter().zip(phi).map(|(a, b)| a * b).sum();
            let a: f64 = acc.iter().zip(phi).map(|(a, b)| a * b).sum();
            peaks.points += 1;
            if w.abs() > peaks.w_max {
                (peaks.w_max, peaks.t_w) = (w.abs(), t);
            }
            if a.abs() > peaks.a_max {
                (peaks.a_max, peaks.t_a) = (a.abs(), t);
            }
        };
        let y0 = vec![0.0; 2 * nd];
        match self.method {
            Method::Newmark { .. } => {
                let mut sys = sys;
                let observe = |t, u: &[f64], _: &[f64], a: &[f64]| record(t, &u[..nq], &a[..nq]);
                newmark::integrate_events(
                    &mut sys,
                    newmark::Params::default(),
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
                    record(t, &y[..nq], &acc[..nq]);
                };
                dopri5::integrate_events(&sys, &y0, &grid, &o, observe, |_| ())?;
            }
            Method::Exact { .. } => return Err(exact_refused()),
        }
        peaks.w_grid = peaks.w_max;
        peaks.a_grid = peaks.a_max;
        Ok(peaks)
    }

    fn static_max(&self, bridge: usize, train: usize, work: &mut PassageWork) -> Result<f64> {
        Ok(self.exact[bridge].static_peak(&self.trains[train], work)?.0)
    }
}
