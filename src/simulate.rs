//! Monolithic reference runs: the coupled system solved by RK45, RK4 or Newmark-β, sampled on a
//! uniform grid, with the seed's summary figures (peaks, free-vibration amplitude, amplification).

use std::io::Write;
use std::path::Path;

use crate::error::{Error, Result};
use crate::physics::fe_beam::FeOptions;
use crate::physics::{CoupledSystem, FeCoupledSystem, Outputs};
use crate::scenario::Scenario;
use crate::solvers::{dopri5, newmark, rk4, Grid};

/// Monolithic integration method.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Method {
    /// Dormand–Prince 5(4), adaptive (MATLAB's ode45, the seed's method).
    Rk45,
    /// Classic RK4, fixed step.
    Rk4,
    /// Newmark-β (average acceleration by default).
    Newmark,
}

impl Method {
    pub fn name(&self) -> &'static str {
        match self {
            Method::Rk45 => "rk45",
            Method::Rk4 => "rk4",
            Method::Newmark => "newmark",
        }
    }
}

/// Vehicle model.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum VehicleKind {
    /// Sprung-mass oscillator.
    Oscillator,
    /// Moving concentrated force.
    Force,
}

impl VehicleKind {
    pub fn name(&self) -> &'static str {
        match self {
            VehicleKind::Oscillator => "oscillator",
            VehicleKind::Force => "force",
        }
    }
}

/// Bridge model.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub enum BridgeKind {
    /// Modal (Bubnov–Galerkin) beam with the scenario's `n_modes` sine modes.
    #[default]
    Modal,
    /// Finite-element beam (cubic Hermite elements).
    Fe(FeOptions),
}

impl BridgeKind {
    pub fn describe(&self, n_modes: usize) -> String {
        match self {
            BridgeKind::Modal => format!("modal bridge, {n_modes} mode(s)"),
            BridgeKind::Fe(o) => format!("FE bridge, {} elements", o.elements),
        }
    }
}

/// Options of one monolithic run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimOptions {
    pub method: Method,
    /// Bridge model (modal by default).
    pub bridge: BridgeKind,
    /// Output interval (and step of RK4/Newmark), s.
    pub dt: f64,
    /// End time; default: exit time + 2 s.
    pub t_end: Option<f64>,
    /// Internal steps per output interval for RK4/Newmark.
    pub substeps: usize,
    pub rtol: f64,
    pub atol: f64,
    pub newmark: newmark::Params,
}

impl Default for SimOptions {
    fn default() -> Self {
        SimOptions {
            method: Method::Rk45,
            bridge: BridgeKind::Modal,
            dt: 0.002,
            t_end: None,
            substeps: 1,
            rtol: 1e-8,
            atol: 1e-12,
            newmark: newmark::Params::default(),
        }
    }
}

/// Sampled outputs of a run.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TimeSeries {
    pub rows: Vec<Outputs>,
    /// Modal coordinates q_1..q_N per row (empty for the FE bridge).
    pub modal: Vec<Vec<f64>>,
}

impl TimeSeries {
    /// Writes `t,w_mid,u,F,w_contact,x,a_mid,q1..qN` (no q columns for the FE bridge).
    pub fn write_csv(&self, path: &Path) -> Result<()> {
        let f = std::fs::File::create(path)
            .map_err(|e| Error::io(format!("cannot create {}", path.display()), e))?;
        let mut w = std::io::BufWriter::new(f);
        let io = |e| Error::io(format!("writing {}", path.display()), e);
        let nq = self.modal.first().map_or(0, |q| q.len());
        write!(w, "t,w_mid,u,F,w_contact,x,a_mid").map_err(io)?;
        for i in 1..=nq {
            write!(w, ",q{i}").map_err(io)?;
        }
        writeln!(w).map_err(io)?;
        for (i, r) in self.rows.iter().enumerate() {
            write!(
                w,
                "{:.9},{:.9e},{:.9e},{:.9e},{:.9e},{:.6},{:.9e}",
                r.t, r.w_mid, r.u, r.force, r.w_contact, r.x, r.a_mid
            )
            .map_err(io)?;
            for v in self.modal.get(i).into_iter().flatten() {
                write!(w, ",{v:.9e}").map_err(io)?;
            }
            writeln!(w).map_err(io)?;
        }
        w.flush().map_err(io)
    }
}

/// The seed's summary figures of a run.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Summary {
    /// Largest downward midspan deflection while the contact is on the span (m) and its time (s).
    pub peak_w_mid: f64,
    pub t_peak: f64,
    /// Largest |w_mid| after the contact has left the span (free vibration), m; 0 if never left.
    pub free_amplitude: f64,
    /// Largest |u| (m).
    pub peak_u: f64,
    /// M g L³ / (48 E I) (P L³ / (48 E I) for the moving force), m.
    pub static_deflection: f64,
    /// peak_w_mid / static_deflection.
    pub amplification: f64,
    /// Time the contact leaves the span (s), if it does within the run.
    pub t_exit: Option<f64>,
}

impl Summary {
    /// Computes the summary of `ts` for scenario `sc`.
    pub fn of(ts: &TimeSeries, sc: &Scenario, kind: VehicleKind) -> Summary {
        let t_exit = sc.exit_time();
        let static_force = match kind {
            VehicleKind::Oscillator => sc.vehicle.mass * sc.g,
            VehicleKind::Force => sc.force_amplitude(),
        };
        let mut s = Summary {
            static_deflection: sc.bridge.static_midspan(static_force),
            t_exit: t_exit.filter(|t| ts.rows.last().is_some_and(|r| r.t >= *t)),
            peak_w_mid: f64::NEG_INFINITY,
            ..Default::default()
        };
        for r in &ts.rows {
            let on = sc.bridge.length >= r.x && r.x >= 0.0;
            if on && r.w_mid > s.peak_w_mid {
                s.peak_w_mid = r.w_mid;
                s.t_peak = r.t;
            }
            if t_exit.is_some_and(|te| r.t > te) {
                s.free_amplitude = s.free_amplitude.max(r.w_mid.abs());
            }
            s.peak_u = s.peak_u.max(r.u.abs());
        }
        if !s.peak_w_mid.is_finite() {
            s.peak_w_mid = 0.0;
        }
        s.amplification = s.peak_w_mid / s.static_deflection;
        s
    }
}

/// Runs one monolithic simulation.
pub fn simulate(
    sc: &Scenario,
    kind: VehicleKind,
    opts: &SimOptions,
) -> Result<(TimeSeries, Summary)> {
    let force = kind == VehicleKind::Force;
    let t_end = opts.t_end.unwrap_or_else(|| sc.default_t_end());
    let grid = Grid::new(0.0, t_end, opts.dt)?;
    let ts = match &opts.bridge {
        BridgeKind::Modal => run(sc.coupled_system(force)?, &grid, opts)?,
        BridgeKind::Fe(fe) => run_fe(sc.fe_coupled_system(force, fe)?, &grid, opts)?,
    };
    let summary = Summary::of(&ts, sc, kind);
    Ok((ts, summary))
}

/// Integrates an already-built system over `grid`.
pub fn run(sys: CoupledSystem, grid: &Grid, opts: &SimOptions) -> Result<TimeSeries> {
    let nd = sys.n_dof();
    let nq = sys.bridge.n_modes();
    let mut ts = TimeSeries {
        rows: Vec::with_capacity(grid.n + 1),
        modal: Vec::with_capacity(grid.n + 1),
    };
    let y0 = vec![0.0; 2 * nd];
    match opts.method {
        Method::Rk45 => {
            let o = dopri5::Options {
                rtol: opts.rtol,
                atol: opts.atol,
                ..Default::default()
            };
            dopri5::integrate(&sys, &y0, grid, &o, |t, y| {
                ts.rows.push(sys.outputs(t, y));
                ts.modal.push(y[..nq].to_vec());
            })?;
        }
        Method::Rk4 => {
            rk4::integrate(&sys, &y0, grid, opts.substeps, |t, y| {
                ts.rows.push(sys.outputs(t, y));
                ts.modal.push(y[..nq].to_vec());
            })?;
        }
        Method::Newmark => {
            let mut dense = newmark::Dense::new(sys.clone());
            newmark::integrate(
                &mut dense,
                opts.newmark,
                &y0[..nd],
                &y0[nd..],
                grid,
                opts.substeps,
                |t, u, v, a| {
                    ts.rows.push(sys.outputs_with(t, u, v, a));
                    ts.modal.push(u[..nq].to_vec());
                },
            )?;
        }
    }
    Ok(ts)
}

/// Integrates an already-built FE system over `grid` (CSV without modal columns).
pub fn run_fe(sys: FeCoupledSystem, grid: &Grid, opts: &SimOptions) -> Result<TimeSeries> {
    let nd = sys.n_dof();
    let mut ts = TimeSeries {
        rows: Vec::with_capacity(grid.n + 1),
        modal: Vec::new(),
    };
    let y0 = vec![0.0; 2 * nd];
    match opts.method {
        Method::Rk45 => {
            let o = dopri5::Options {
                rtol: opts.rtol,
                atol: opts.atol,
                ..Default::default()
            };
            dopri5::integrate(&sys, &y0, grid, &o, |t, y| ts.rows.push(sys.outputs(t, y)))?;
        }
        Method::Rk4 => {
            let h = grid.dt / opts.substeps.max(1) as f64;
            let h_max = sys.rk4_stable_step()?;
            if h > h_max {
                return Err(Error::param(
                    "dt",
                    format!(
                        "RK4 is unstable on the FE bridge with dt/substeps = {h:.3e} s (its highest frequency needs <= {h_max:.3e} s): use substeps >= {}, fewer elements, or newmark",
                        (grid.dt / h_max).ceil()
                    ),
                ));
            }
            rk4::integrate(&sys, &y0, grid, opts.substeps, |t, y| {
                ts.rows.push(sys.outputs(t, y))
            })?;
        }
        Method::Newmark => {
            let observer = sys.clone();
            let mut sys = sys;
            newmark::integrate(
                &mut sys,
                opts.newmark,
                &y0[..nd],
                &y0[nd..],
                grid,
                opts.substeps,
                |t, u, v, a| ts.rows.push(observer.outputs_with(t, u, v, a)),
            )?;
        }
    }
    Ok(ts)
}
