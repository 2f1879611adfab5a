//! Integrated moving-force passages: the modal equations of a train by Dormand–Prince or Newmark-β.
//!
//! The same physics as [`crate::passage`] (q̈_n + 2ζω_n q̇_n + ω_n² q_n = (2/(mL)) Σ_j P_j
//! sin(k_n (v t − d_j)) for the axles on the span), integrated by the general-purpose solvers of
//! `vbi-solvers` instead of the exact step: an independent check of the exact passage, and a way
//! to show the time-discretisation error of each method. The peaks are the maxima over the output
//! samples (no refinement).

use super::bridge::ModalBridge;
use super::passage::{PassageOptions, PassagePeaks};
use super::train::Train;
use vbi_core::{Error, Grid, Result};
use vbi_solvers::{dopri5, newmark, OdeProblem, SecondOrderProblem};

/// A general-purpose method for [`integrated_peaks`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum IntegratedMethod {
    /// Dormand–Prince 5(4) with relative tolerance `rtol` (absolute tolerance rtol · 1e-3 of the
    /// static modal scale), sampled by its dense output `samples` times per fastest period.
    Rk45 { rtol: f64, samples: f64 },
    /// Newmark-β average acceleration with fixed step `dt` (s), sampled at every step.
    Newmark { dt: f64 },
}

/// The modal equations of a train crossing the bridge at constant speed.
#[derive(Clone, Debug)]
pub struct ModalTrainProblem {
    k: Vec<f64>,
    omega2: Vec<f64>,
    rate: Vec<f64>,
    phi: Vec<f64>,
    /// (entry time, exit time, modal load factor · P) per axle.
    axles: Vec<(f64, f64, f64)>,
    v: f64,
}

impl ModalTrainProblem {
    pub fn new(bridge: &ModalBridge, train: &Train, v: f64, monitor: f64) -> Result<Self> {
        train.validate()?;
        if !(v.is_finite() && v > 0.0) {
            return Err(Error::param("speed", format!("must be > 0, got {v} m/s")));
        }
        let l = bridge.params().length;
        let k: Vec<f64> = (1..=bridge.n_modes())
            .map(|n| n as f64 * std::f64::consts::PI / l)
            .collect();
        Ok(ModalTrainProblem {
            phi: k.iter().map(|k| (k * monitor).sin()).collect(),
            k,
            omega2: bridge.omegas().iter().map(|w| w * w).collect(),
            rate: bridge.damping_rates().to_vec(),
            axles: train
                .axles
                .iter()
                .map(|a| (a.d / v, (a.d + l) / v, bridge.load_factor() * a.p))
                .collect(),
            v,
        })
    }

    /// Modal loads at time t.
    fn loads(&self, t: f64, out: &mut [f64]) {
        out.fill(0.0);
        for &(t0, t1, c) in &self.axles {
            if t >= t0 && t <= t1 {
                let x = self.v * (t - t0);
                for (o, k) in out.iter_mut().zip(&self.k) {
                    *o += c * (k * x).sin();
                }
            }
        }
    }

    /// Deflection and acceleration at the monitored point from (q, q̇) at t.
    pub fn outputs(&self, t: f64, q: &[f64], qd: &[f64]) -> (f64, f64) {
        let mut f = vec![0.0; q.len()];
        self.loads(t, &mut f);
        let mut w = 0.0;
        let mut a = 0.0;
        for n in 0..q.len() {
            w += self.phi[n] * q[n];
            a += self.phi[n] * (f[n] - self.rate[n] * qd[n] - self.omega2[n] * q[n]);
        }
        (w, a)
    }

    fn events(&self) -> Vec<f64> {
        self.axles.iter().flat_map(|a| [a.0, a.1]).collect()
    }
}

impl OdeProblem for ModalTrainProblem {
    fn dim(&self) -> usize {
        2 * self.k.len()
    }
    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) {
        let n = self.k.len();
        self.loads(t, &mut dy[n..]);
        for i in 0..n {
            dy[n + i] -= self.rate[i] * y[n + i] + self.omega2[i] * y[i];
        }
        dy[..n].copy_from_slice(&y[n..]);
    }
    fn breakpoints(&self) -> Vec<f64> {
        self.events()
    }
}

impl SecondOrderProblem for ModalTrainProblem {
    fn dim(&self) -> usize {
        self.k.len()
    }
    fn mass_mul(&self, _t: f64, x: &[f64], out: &mut [f64]) {
        out.copy_from_slice(x);
    }
    fn damping_mul(&self, _t: f64, x: &[f64], out: &mut [f64]) {
        for i in 0..x.len() {
            out[i] = self.rate[i] * x[i];
        }
    }
    fn stiffness_mul(&self, _t: f64, x: &[f64], out: &mut [f64]) {
        for i in 0..x.len() {
            out[i] = self.omega2[i] * x[i];
        }
    }
    fn load(&self, t: f64, out: &mut [f64]) {
        self.loads(t, out);
    }
    fn solve_combination(
        &mut self,
        _t: f64,
        a: f64,
        b: f64,
        c: f64,
        rhs: &[f64],
        x: &mut [f64],
    ) -> Result<()> {
        for i in 0..rhs.len() {
            x[i] = rhs[i] / (a + b * self.rate[i] + c * self.omega2[i]);
        }
        Ok(())
    }
    fn breakpoints(&self) -> Vec<f64> {
        self.events()
    }
}

/// The sample maxima of |w| and |a| of the passage of `train` at `v` by a general-purpose method
/// (the options' monitor and free vibration; no peak refinement).
pub fn integrated_peaks(
    bridge: &ModalBridge,
    train: &Train,
    v: f64,
    opts: &PassageOptions,
    method: IntegratedMethod,
) -> Result<PassagePeaks> {
    let mut p = ModalTrainProblem::new(bridge, train, v, opts.monitor)?;
    let l = bridge.params().length;
    let t_end = (train.length() + l) / v + opts.free_vibration;
    let n = bridge.n_modes();
    let mut peaks = PassagePeaks {
        t_end,
        ..Default::default()
    };
    let mut record = |t: f64, w: f64, a: f64| {
        peaks.points += 1;
        if w.abs() > peaks.w_max {
            peaks.w_max = w.abs();
            peaks.t_w = t;
        }
        if a.abs() > peaks.a_max {
            peaks.a_max = a.abs();
            peaks.t_a = t;
        }
    };
    match method {
        IntegratedMethod::Rk45 { rtol, samples } => {
            let fastest = bridge
                .omegas()
                .iter()
                .zip(&p.k)
                .map(|(w, k)| w.max(k * v))
                .fold(0.0, f64::max);
            let grid = Grid::new(0.0, t_end, 2.0 * std::f64::consts::PI / (fastest * samples))?;
            let scale = bridge.load_factor() * train.total_load() / bridge.omegas()[0].powi(2);
            let o = dopri5::Options {
                rtol,
                atol: rtol * 1e-3 * scale,
                ..Default::default()
            };
            dopri5::integrate(&p, &vec![0.0; 2 * n], &grid, &o, |t, y| {
                let (w, a) = p.outputs(t, &y[..n], &y[n..]);
                record(t, w, a);
            })?;
        }
        IntegratedMethod::Newmark { dt } => {
            let grid = Grid::new(0.0, t_end, dt)?;
            let phi = p.phi.clone();
            let z = vec![0.0; n];
            newmark::integrate(
                &mut p,
                newmark::Params::default(),
                &z,
                &z,
                &grid,
                1,
                |t, u, _v, acc| {
                    let w: f64 = u.iter().zip(&phi).map(|(q, f)| q * f).sum();
                    let a: f64 = acc.iter().zip(&phi).map(|(q, f)| q * f).sum();
                    record(t, w, a);
                },
            )?;
        }
    }
    peaks.w_grid = peaks.w_max;
    peaks.a_grid = peaks.a_max;
    Ok(peaks)
}
