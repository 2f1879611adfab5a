//! The sweep's `railcar` model: a train of identical 10-DOF RailCars, solved monolithically.
//!
//! A RailCar train is `--cars N` cars of the default [`RailCarParams`], the front wheelsets of
//! consecutive cars `--car-length` apart; in the plan it is the [`TrainCase`] of its wheelsets
//! (4 per car) with their static loads, so the summary, the DAF (the static maximum of those
//! loads at the monitor) and the figure are the other models'. A passage is the modal
//! [`RailCarSystem`] with its unilateral wheel–rail contacts, integrated from rest by RK45 (the
//! default, rtol 1e-8, sampled 64 times per period of the fastest of the bridge's components and
//! the wheelsets' contact frequency), Newmark (Fox–Goodwin at 48 steps per such period, as the
//! sprung axles) or average acceleration at `--dt`, through the contact-mode driver of
//! [`crate::physics::switching`]; the peaks at the monitor are refined between the samples as for
//! the sprung axles.

use super::sprung::{PeakTracker, FOX_GOODWIN, G};
use super::{Method, SweepPlan, TrainCase};
use crate::error::{Error, Result};
use crate::physics::switching::{self, Monitor};
use crate::physics::{
    Beam, ExactPassage, ModalBridge, Motion, PassagePeaks, PassageWork, PointLoad, RailCarParams,
    RailCarSystem, Train,
};

/// The plan's train of `cars` default RailCars, front wheelsets `car_length` apart.
pub fn railcar_train(cars: usize, car_length: f64) -> Result<TrainCase> {
    let car = RailCarParams::default();
    crate::physics::railcar_coupled::check_train(&car, cars, car_length).map_err(|e| match e {
        Error::InvalidParameter { field, reason } => {
            Error::param(format!("--{}", field.replace('_', "-")), reason)
        }
        other => other,
    })?;
    let d: Vec<f64> = (0..cars)
        .flat_map(|c| car.wheel_offsets().map(|e| e + c as f64 * car_length))
        .collect();
    Ok(TrainCase {
        name: format!("RailCar x{cars}"),
        p: vec![car.static_load(G); d.len()],
        d,
        coach_length: Some(car_length),
    })
}

/// RailCar trains on the modal bridges of the plan.
pub struct RailCarSolver {
    bridges: Vec<ModalBridge>,
    monitor_shapes: Vec<Vec<f64>>,
    exact: Vec<ExactPassage>,
    trains: Vec<Train>,
    /// (cars, car length) of each train.
    layout: Vec<(usize, f64)>,
    method: Method,
    free_vibration: f64,
}

impl RailCarSolver {
    pub fn new(plan: &SweepPlan) -> Result<Self> {
        if let Method::Exact { .. } = plan.method {
            return Err(Error::param(
                "--method",
                "exact is the moving-force model's closed-form step; railcar passages are integrated by newmark (the default) or rk45",
            ));
        }
        let mut s = RailCarSolver {
            bridges: Vec::new(),
            monitor_shapes: Vec::new(),
            exact: Vec::new(),
            trains: Vec::new(),
            layout: Vec::new(),
            method: plan.method,
            free_vibration: plan.free_vibration,
        };
        (s.bridges, s.monitor_shapes, s.exact) = super::sprung::modal_bridges(plan)?;
        for t in &plan.trains {
            let cars = t.d.len() / 4;
            let car_length = t.coach_length.unwrap_or(0.0);
            if cars == 0 || railcar_train(cars, car_length)? != *t {
                return Err(Error::param(
                    "--train",
                    format!(
                        "`{}` is not a RailCar train: --model railcar sweeps --cars N RailCars --car-length apart",
                        t.name
                    ),
                ));
            }
            s.trains.push(TrainCase::to_train(t)?);
            s.layout.push((cars, car_length));
        }
        Ok(s)
    }

    /// The passage's system, grid and Newmark parameters.
    fn passage(&self, b: usize, train: usize, v: f64) -> Result<(RailCarSystem, vbi_core::Grid)> {
        let mb = &self.bridges[b];
        let (cars, car_length) = self.layout[train];
        let sys = RailCarSystem::new(
            Beam::Modal(mb.clone()),
            Motion { speed: v, x0: 0.0 },
            RailCarParams::default(),
            cars,
            car_length,
            G,
        )?;
        let l = mb.params().length;
        let t_end = (self.trains[train].length() + l) / v + self.free_vibration;
        let n = mb.n_modes() as f64;
        let bridge = mb.omegas()[mb.n_modes() - 1].max(n * std::f64::consts::PI * v / l);
        let tau = 2.0 * std::f64::consts::PI;
        let dt = match self.method {
            Method::Newmark { dt } => dt,
            Method::NewmarkPerMode { steps_per_period } => {
                tau / (bridge.max(sys.omega_contact()) * steps_per_period)
            }
            _ => tau / (bridge.max(sys.omega_contact()) * 64.0),
        };
        Ok((sys, vbi_core::Grid::new(0.0, t_end, dt)?))
    }
}

impl super::PassageSolver for RailCarSolver {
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
        let (mut sys, grid) = self.passage(bridge, train, v)?;
        let observer = sys.clone();
        let mb = &self.bridges[bridge];
        let (nq, nd) = (mb.n_modes(), sys.n_dof());
        let phi = &self.monitor_shapes[bridge];
        let mut tracker = PeakTracker::default();
        let (mut forces, mut loads, mut qdd) = (
            vec![0.0; sys.offsets().len()],
            Vec::with_capacity(sys.offsets().len()),
            vec![0.0; nq],
        );
        let mut obs = |t: f64, y: &[f64]| {
            // The deck's modal accelerations from the wheelsets' contact forces.
            observer.contact_forces(t, y, &mut forces);
            loads.clear();
            for (j, &f) in forces.iter().enumerate() {
                let x = observer.contact_x(j, t);
                if mb.on_span(x) {
                    loads.push(PointLoad { x, force: f });
                }
            }
            let (q, qd) = (&y[..nq], &y[nd..nd + nq]);
            mb.modal_accelerations(q, qd, &loads, &mut qdd);
            let dot = |x: &[f64]| -> f64 { x.iter().zip(phi).map(|(a, b)| a * b).sum() };
            tracker.push(t, dot(q), dot(qd), dot(&qdd));
        };
        let y0 = vec![0.0; 2 * nd];
        let monitor = Monitor::default();
        match self.method {
            Method::Rk45 { rtol } => {
                let o = crate::solvers::dopri5::Options {
                    rtol,
                    ..Default::default()
                };
                let mut adv = switching::dopri5_advance(o);
                switching::integrate(&mut sys, &y0, &grid, &monitor, &mut adv, &mut obs)?;
            }
            _ => {
                let params = match self.method {
                    Method::NewmarkPerMode { .. } => FOX_GOODWIN,
                    _ => crate::solvers::newmark::Params::default(),
                };
                let mut adv = switching::newmark_advance(params);
                switching::integrate(&mut sys, &y0, &grid, &monitor, &mut adv, &mut obs)?;
            }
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
