//! The monolithic coupled system: modal bridge + sprung mass (seed eq. 6 for N modes, eq. 10 after
//! the vehicle has left) or bridge + moving force, as a first-order [`OdeProblem`] (for RK4/RK45)
//! and as a second-order [`DenseSecondOrder`] problem (for Newmark-β).
//!
//! DOFs are d = [q_1 … q_N, u] (u only for the oscillator); the first-order state is y = [d, ḋ].

use nalgebra::{DMatrix, DVector};
use std::f64::consts::PI;

use super::bridge::{ModalBridge, PointLoad};
use super::moving_force::Motion;
use super::vehicle::VehicleParams;
use vbi_core::Result;
use vbi_solvers::newmark::DenseSecondOrder;
use vbi_solvers::OdeProblem;

/// What crosses the bridge.
#[derive(Clone, Debug, PartialEq)]
pub enum LoadModel {
    /// Sprung-mass oscillator with gravity g.
    Oscillator { vehicle: VehicleParams, g: f64 },
    /// Concentrated force of amplitude P (N).
    Force { p: f64 },
}

/// Quantities derived from a state, as written to CSV.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Outputs {
    pub t: f64,
    /// Midspan deflection (m, downward).
    pub w_mid: f64,
    /// Midspan acceleration (m/s²).
    pub a_mid: f64,
    /// Vehicle body displacement from static equilibrium (m); 0 for the moving force.
    pub u: f64,
    /// Contact force on the beam (N); zero contribution while off the span.
    pub force: f64,
    /// Contact position (m).
    pub x: f64,
    /// Beam deflection under the contact (m).
    pub w_contact: f64,
}

/// Bridge + load model + motion.
#[derive(Clone, Debug)]
pub struct CoupledSystem {
    pub bridge: ModalBridge,
    pub load: LoadModel,
    pub motion: Motion,
    mid_shape: Vec<f64>,
}

impl CoupledSystem {
    pub fn new(bridge: ModalBridge, load: LoadModel, motion: Motion) -> Result<Self> {
        motion.validate()?;
        if let LoadModel::Oscillator { vehicle, g } = &load {
            vehicle.validate("vehicle.")?;
            vbi_core::check_positive("g", *g)?;
        }
        let mid_shape = (1..=bridge.n_modes())
            .map(|n| (n as f64 * PI / 2.0).sin())
            .collect();
        Ok(CoupledSystem {
            bridge,
            load,
            motion,
            mid_shape,
        })
    }

    /// Number of second-order DOFs.
    pub fn n_dof(&self) -> usize {
        self.bridge.n_modes() + usize::from(self.has_body())
    }

    fn has_body(&self) -> bool {
        matches!(self.load, LoadModel::Oscillator { .. })
    }

    /// Force on the beam for DOFs `d` and rates `dd` at time t (before the on-span test).
    pub fn contact_force(&self, t: f64, d: &[f64], dd: &[f64]) -> f64 {
        let n = self.bridge.n_modes();
        match &self.load {
            LoadModel::Force { p } => *p,
            LoadModel::Oscillator { vehicle, g } => {
                let (w, wd) = self.bridge.contact_kinematics(
                    &d[..n],
                    &dd[..n],
                    self.motion.x(t),
                    self.motion.speed,
                );
                vehicle.contact_force(*g, d[n], dd[n], w, wd)
            }
        }
    }

    /// Accelerations of all DOFs (bridge modes, then body).
    pub fn accelerations(&self, t: f64, d: &[f64], dd: &[f64], acc: &mut [f64]) {
        let n = self.bridge.n_modes();
        let x = self.motion.x(t);
        let f = self.contact_force(t, d, dd);
        self.bridge.modal_accelerations(
            &d[..n],
            &dd[..n],
            &[PointLoad { x, force: f }],
            &mut acc[..n],
        );
        if let LoadModel::Oscillator { vehicle, g } = &self.load {
            acc[n] = (vehicle.mass * g - f) / vehicle.mass;
        }
    }

    /// Derived outputs from a first-order state y = [d, ḋ].
    pub fn outputs(&self, t: f64, y: &[f64]) -> Outputs {
        let nd = self.n_dof();
        let mut acc = vec![0.0; nd];
        self.accelerations(t, &y[..nd], &y[nd..], &mut acc);
        self.outputs_with(t, &y[..nd], &y[nd..], &acc)
    }

    /// Derived outputs from DOFs, rates and accelerations.
    pub fn outputs_with(&self, t: f64, d: &[f64], dd: &[f64], acc: &[f64]) -> Outputs {
        let n = self.bridge.n_modes();
        let x = self.motion.x(t);
        let on = self.bridge.on_span(x);
        let q = &d[..n];
        Outputs {
            t,
            w_mid: q.iter().zip(&self.mid_shape).map(|(a, b)| a * b).sum(),
            a_mid: acc[..n]
                .iter()
                .zip(&self.mid_shape)
                .map(|(a, b)| a * b)
                .sum(),
            u: if self.has_body() { d[n] } else { 0.0 },
            force: if on || self.has_body() {
                self.contact_force(t, d, dd)
            } else {
                0.0
            },
            x,
            w_contact: self
                .bridge
                .contact_kinematics(q, &dd[..n], x, self.motion.speed)
                .0,
        }
    }

    /// Times where the contact enters or leaves the span.
    pub fn event_times(&self) -> Vec<f64> {
        self.motion.span_events(self.bridge.params().length)
    }
}

impl OdeProblem for CoupledSystem {
    fn dim(&self) -> usize {
        2 * self.n_dof()
    }
    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) {
        let nd = self.n_dof();
        dy[..nd].copy_from_slice(&y[nd..]);
        let (d, dd) = y.split_at(nd);
        self.accelerations(t, d, dd, &mut dy[nd..]);
    }
    fn breakpoints(&self) -> Vec<f64> {
        self.event_times()
    }
}

impl DenseSecondOrder for CoupledSystem {
    fn dim(&self) -> usize {
        self.n_dof()
    }
    fn assemble(
        &self,
        t: f64,
        m: &mut DMatrix<f64>,
        c: &mut DMatrix<f64>,
        k: &mut DMatrix<f64>,
        p: &mut DVector<f64>,
    ) {
        let n = self.bridge.n_modes();
        let x = self.motion.x(t);
        let v = self.motion.speed;
        let lf = self.bridge.load_factor();
        let r = self.bridge.damping_rates();
        let shapes: Vec<(f64, f64)> = (1..=n)
            .map(|j| {
                let (s, ds, _) = self.bridge.shape(j, x);
                (s, ds)
            })
            .collect();
        for i in 0..n {
            m[(i, i)] = 1.0;
            c[(i, i)] = r[i];
            k[(i, i)] = self.bridge.omegas()[i].powi(2);
        }
        match &self.load {
            LoadModel::Force { p: force } => {
                for i in 0..n {
                    p[i] = lf * force * shapes[i].0;
                }
            }
            LoadModel::Oscillator { vehicle, g } => {
                let (cv, kv, mv) = (vehicle.damping, vehicle.stiffness, vehicle.mass);
                m[(n, n)] = mv;
                c[(n, n)] = cv;
                k[(n, n)] = kv;
                for i in 0..n {
                    let fi = lf * shapes[i].0;
                    p[i] = fi * mv * g;
                    c[(i, n)] = -fi * cv;
                    k[(i, n)] = -fi * kv;
                    for j in 0..n {
                        c[(i, j)] += fi * cv * shapes[j].0;
                        k[(i, j)] += fi * (cv * v * shapes[j].1 + kv * shapes[j].0);
                    }
                }
                for j in 0..n {
                    c[(n, j)] = -cv * shapes[j].0;
                    k[(n, j)] = -(kv * shapes[j].0 + cv * v * shapes[j].1);
                }
            }
        }
    }
    fn breakpoints(&self) -> Vec<f64> {
        self.event_times()
    }
}
