//! The measurements of `vbi bench`: cost per macro step of the Rust master through the FMUs' C ABI,
//! of the monolithic RK4 of the same coupled system, and of two Python (fmpy) masters.
//!
//! [`cosim_and_rk4`] times the co-simulation and [`Rk4Timer`]'s two RK4 runs alternately within
//! each repeat (a slow spell of a shared machine falls on all three) after one untimed warm-up,
//! and keeps the minimum. [`python_step_cost`] runs one of the example masters (which time
//! their own loop and report their best of the same number of repeats),
//! `examples/fmpy_cosim.py` (the generic master: the same scheme as ours, with history,
//! extrapolation, restart points and recording) or `examples/fmpy_lean_loop.py` (the least a
//! Jacobi zero-order-hold loop can do: two getReal, two setReal, two doStep per macro step).

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use crate::cosim::run_system;
use crate::error::{Error, Result};
use crate::master::system::SystemSpec;
use crate::master::MasterOptions;
use crate::physics::CoupledSystem;
use crate::solvers::{rk4, Grid, OdeProblem};

/// Most repeats a benchmark accepts (each repeat runs the whole passage three times).
pub const MAX_REPEATS: u32 = 10_000;

/// The monolithic RK4 of a coupled system over a grid, recording into preallocated buffers.
pub struct Rk4Timer<'a> {
    sys: &'a CoupledSystem,
    grid: Grid,
    y0: Vec<f64>,
    mid: Vec<f64>,
    buf: Vec<f64>,
    acc: Vec<f64>,
}

impl<'a> Rk4Timer<'a> {
    pub fn new(sys: &'a CoupledSystem, grid: Grid) -> Self {
        let half = 0.5 * sys.bridge.params().length;
        let mid = (1..=sys.bridge.n_modes())
            .map(|n| sys.bridge.shape(n, half).0)
            .collect();
        Rk4Timer {
            sys,
            grid,
            y0: vec![0.0; sys.dim()],
            mid,
            buf: vec![0.0; 6 * (grid.n + 1)],
            acc: vec![0.0; sys.n_dof()],
        }
    }

    /// Seconds per step, recording w_mid and u only.
    pub fn bare(&mut self) -> Result<f64> {
        let nq = self.mid.len();
        let (buf, mid) = (&mut self.buf, &self.mid);
        let mut i = 0;
        let t0 = Instant::now();
        rk4::integrate(self.sys, &self.y0, &self.grid, 1, |_, y| {
            buf[2 * i] = y[..nq].iter().zip(mid).map(|(a, b)| a * b).sum();
            buf[2 * i + 1] = if nq < y.len() / 2 { y[nq] } else { 0.0 };
            i += 1;
        })?;
        let s = t0.elapsed().as_secs_f64() / self.grid.n as f64;
        std::hint::black_box(&self.buf);
        Ok(s)
    }

    /// Seconds per step, recording the six columns a co-simulation records (w_mid, u, F,
    /// w_contact, x, a_mid, derived as `vbi simulate` derives them).
    pub fn recording(&mut self) -> Result<f64> {
        let (sys, nd) = (self.sys, self.sys.n_dof());
        let (buf, acc) = (&mut self.buf, &mut self.acc);
        let mut i = 0;
        let t0 = Instant::now();
        rk4::integrate(sys, &self.y0, &self.grid, 1, |t, y| {
            sys.accelerations(t, &y[..nd], &y[nd..], acc);
            let o = sys.outputs_with(t, &y[..nd], &y[nd..], acc);
            buf[6 * i..6 * i + 6].copy_from_slice(&[
                o.w_mid,
                o.u,
                o.force,
                o.w_contact,
                o.x,
                o.a_mid,
            ]);
            i += 1;
        })?;
        let s = t0.elapsed().as_secs_f64() / self.grid.n as f64;
        std::hint::black_box(&self.buf);
        Ok(s)
    }
}

/// Best-of-repeats costs per step (s).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepCosts {
    /// The Rust master through the C ABI, per macro step.
    pub cosim: f64,
    /// Monolithic RK4 recording the co-simulation's six columns.
    pub rk4: f64,
    /// Monolithic RK4 recording w_mid and u only.
    pub rk4_bare: f64,
    /// Macro steps of one co-simulation run (grid intervals plus restart points).
    pub steps: usize,
}

/// Times the co-simulation of `spec` and the RK4 of `sys` over `grid`: one warm-up, then
/// `repeats` rounds of the three alternating; the minimum of each.
pub fn cosim_and_rk4(
    spec: &SystemSpec,
    grid: Grid,
    opts: &MasterOptions,
    sys: &CoupledSystem,
    repeats: u32,
) -> Result<StepCosts> {
    if !(1..=MAX_REPEATS).contains(&repeats) {
        return Err(Error::param(
            "--repeats",
            format!("must be in 1..={MAX_REPEATS}, got {repeats}"),
        ));
    }
    let mut timer = Rk4Timer::new(sys, grid);
    let mut best = StepCosts {
        cosim: f64::INFINITY,
        rk4: f64::INFINITY,
        rk4_bare: f64::INFINITY,
        steps: 0,
    };
    for k in 0..=repeats {
        let r = run_system(spec, grid, opts)?;
        let cosim = r.loop_seconds / r.steps.max(1) as f64;
        let bare = timer.bare()?;
        let rec = timer.recording()?;
        best.steps = r.steps;
        if k > 0 {
            best.cosim = best.cosim.min(cosim);
            best.rk4_bare = best.rk4_bare.min(bare);
            best.rk4 = best.rk4.min(rec);
        }
    }
    Ok(best)
}

/// The two Python masters `vbi bench` times.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PythonMaster {
    /// `examples/fmpy_cosim.py`: our scheme in Python (any algorithm and order, restart points,
    /// recording), bit-identical to `vbi cosim`.
    Generic,
    /// `examples/fmpy_lean_loop.py`: Jacobi with zero-order hold and nothing else.
    Lean,
}

impl PythonMaster {
    /// The script, in the source tree this binary was built from.
    pub fn script(self) -> PathBuf {
        let name = match self {
            PythonMaster::Generic => "fmpy_cosim.py",
            PythonMaster::Lean => "fmpy_lean_loop.py",
        };
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("examples")
            .join(name)
    }
}

/// The interpreter to use: `explicit` (must be runnable), else `.venv/bin/python` when present.
/// None: no Python to run (the caller says it skipped the Python masters).
pub fn find_python(explicit: Option<&Path>) -> Result<Option<PathBuf>> {
    let Some(p) = explicit else {
        let venv = PathBuf::from(".venv/bin/python");
        return Ok(venv.is_file().then_some(venv));
    };
    let runs = Command::new(p)
        .args(["-c", "import fmpy"])
        .output()
        .map_err(|e| Error::param("--python", format!("cannot run {}: {e}", p.display())))?;
    if !runs.status.success() {
        return Err(Error::param(
            "--python",
            format!(
                "{} cannot import fmpy: {}",
                p.display(),
                last_line(&runs.stderr)
            ),
        ));
    }
    Ok(Some(p.to_path_buf()))
}

/// Runs a Python master with `args` and returns its cost per macro step (µs), which the script
/// prints as "(… us per step)". Any failure is an error naming the script.
pub fn python_step_cost(python: &Path, master: PythonMaster, args: &[String]) -> Result<f64> {
    let script = master.script();
    if !script.is_file() {
        return Err(Error::Msg(format!(
            "{} not found (the bench runs the examples of the source tree)",
            script.display()
        )));
    }
    let out = Command::new(python)
        .arg(&script)
        .args(args)
        .output()
        .map_err(|e| Error::param("--python", format!("cannot run {}: {e}", python.display())))?;
    let name = script.file_name().unwrap_or_default().to_string_lossy();
    if !out.status.success() {
        return Err(Error::Msg(format!(
            "{name} failed ({}): {}",
            out.status,
            last_line(&out.stderr)
        )));
    }
    let text = String::from_utf8_lossy(&out.stdout);
    text.split(" us per step")
        .next()
        .and_then(|s| s.rsplit('(').next())
        .and_then(|s| s.trim().parse::<f64>().ok())
        .filter(|us| us.is_finite() && *us > 0.0)
        .ok_or_else(|| Error::Msg(format!("{name} printed no cost per step: {}", text.trim())))
}

fn last_line(bytes: &[u8]) -> String {
    let text = String::from_utf8_lossy(bytes);
    text.lines()
        .rev()
        .find(|l| !l.trim().is_empty())
        .unwrap_or("(no output)")
        .trim()
        .to_string()
}
