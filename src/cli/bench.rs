//! `vbi bench [cosim]`: cost per macro step of the Rust master through the FMUs' C ABI against the
//! monolithic RK4 at the same step and two fmpy masters on the same FMUs (see `crate::bench`).
//! A benchmark, not a test: it prints figures and ratios. Sibling benchmarks are subcommands
//! (`vbi bench sweep`, in `crate::sweep::bench`).

use std::path::PathBuf;

use clap::{Args, Subcommand};

use super::cosim::{AlgorithmArg, SystemArgs};
use super::ScenarioArgs;
use crate::bench::{
    cosim_and_rk4, find_python, python_step_cost, PythonMaster, StepCosts, MAX_REPEATS,
};
use crate::cosim::macro_grid;
use crate::error::Result;
use crate::master::MasterOptions;
use crate::simulate::VehicleKind;

/// `vbi bench` with no subcommand is `vbi bench cosim`.
#[derive(Args, Debug)]
#[command(args_conflicts_with_subcommands = true, flatten_help = true)]
pub struct BenchArgs {
    #[command(subcommand)]
    pub command: Option<BenchCommand>,
    #[command(flatten)]
    pub cosim: CosimBenchArgs,
}

/// The benchmarks.
// Parsed once per process: the size of the variants does not matter.
#[allow(clippy::large_enum_variant)]
#[derive(Subcommand, Debug)]
pub enum BenchCommand {
    /// Rust master (C ABI) vs monolithic RK4 vs the fmpy masters, per macro step (the default).
    Cosim(CosimBenchArgs),
    /// The sweep target: 1130 exact moving-force passages against 0.2 s wall, and their accuracy.
    Sweep(crate::sweep::bench::SweepBenchArgs),
}

#[derive(Args, Debug)]
pub struct CosimBenchArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    #[command(flatten)]
    pub system: SystemArgs,
    /// Coupling algorithm.
    #[arg(long, value_enum, default_value_t = AlgorithmArg::Jacobi)]
    pub algorithm: AlgorithmArg,
    /// Macro step H (and the RK4 step), s.
    #[arg(
        long,
        value_name = "H",
        default_value_t = 0.001,
        allow_negative_numbers = true
    )]
    pub macro_step: f64,
    /// Extrapolation order.
    #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(u8).range(0..=2))]
    pub extrapolation: u8,
    /// Timed repeats after one warm-up run (the minimum is reported).
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u32).range(1..=MAX_REPEATS as i64))]
    pub repeats: u32,
    /// Python with fmpy for the fmpy masters (default: .venv/bin/python if present, else skipped).
    #[arg(long, value_name = "PYTHON")]
    pub python: Option<PathBuf>,
}

pub fn run(a: BenchArgs) -> Result<()> {
    match a.command {
        Some(BenchCommand::Cosim(c)) => cosim(c),
        Some(BenchCommand::Sweep(s)) => crate::sweep::bench::run(&s),
        None => cosim(a.cosim),
    }
}

fn cosim(a: CosimBenchArgs) -> Result<()> {
    let sc = a.scenario.scenario()?;
    let kind: VehicleKind = a.scenario.vehicle.into();
    let grid = macro_grid(&sc, a.macro_step, a.scenario.t_end)?;
    let (spec, _) = a.system.spec(&sc, kind)?;
    let python = find_python(a.python.as_deref())?;
    let opts = MasterOptions {
        algorithm: a.algorithm.into(),
        extrapolation: a.extrapolation as usize,
        ..Default::default()
    };
    let sys = sc.coupled_system(kind == VehicleKind::Force)?;
    let c = cosim_and_rk4(&spec, grid, &opts, &sys, a.repeats)?;
    println!(
        "vbi bench: {} at {} km/h, {} mode(s), {}, H = {} s, extrapolation {}, {} macro steps, best of {} after a warm-up",
        kind.name(),
        sc.speed_kmh,
        sc.bridge.n_modes,
        opts.algorithm.name(),
        grid.dt,
        opts.extrapolation,
        c.steps,
        a.repeats
    );
    print_rust(&c);
    if a.system.system.is_some()
        || a.system.vehicle_fmu.is_some()
        || kind != VehicleKind::Oscillator
    {
        println!("  fmpy masters: skipped (they run the built-in Bridge-Vehicle system only)");
        return Ok(());
    }
    let Some(py) = python else {
        println!("  fmpy masters: skipped (no .venv/bin/python; pass --python)");
        return Ok(());
    };
    let dir = crate::cosim::fmu_dir(a.system.fmu_dir.as_deref())?;
    let mut args = vec![
        "--fmu-dir".to_string(),
        dir.display().to_string(),
        "--macro-step".into(),
        a.macro_step.to_string(),
        "--speed-kmh".into(),
        sc.speed_kmh.to_string(),
        "--modes".into(),
        sc.bridge.n_modes.to_string(),
        "--repeats".into(),
        a.repeats.to_string(),
    ];
    if let Some(t) = a.scenario.t_end {
        args.extend(["--t-end".into(), t.to_string()]);
    }
    let lean = python_step_cost(&py, PythonMaster::Lean, &args)?;
    args.extend([
        "--algorithm".into(),
        opts.algorithm.name().into(),
        "--extrapolation".into(),
        a.extrapolation.to_string(),
    ]);
    if a.system.no_restart {
        args.push("--no-restart".into());
    }
    let generic = python_step_cost(&py, PythonMaster::Generic, &args)?;
    if a.scenario.scenario.is_some() {
        println!("  note: the fmpy masters run the seed's parameters at this speed and mode count");
    }
    print_python(&c, generic, lean);
    Ok(())
}

fn print_rust(c: &StepCosts) {
    let met = |ok: bool| if ok { "met" } else { "NOT met" };
    println!(
        "  Rust master through the C ABI : {:>9.3} us per macro step",
        c.cosim * 1e6
    );
    println!(
        "  monolithic RK4, same step     : {:>9.3} us per step (recording the same 6 columns)",
        c.rk4 * 1e6
    );
    println!(
        "  monolithic RK4, w_mid, u only : {:>9.3} us per step",
        c.rk4_bare * 1e6
    );
    println!(
        "  ratio co-simulation / RK4     : {:>9.2}  (target <= 2: {}; {:.2} against RK4 recording w_mid, u only)",
        c.cosim / c.rk4,
        met(c.cosim / c.rk4 <= 2.0),
        c.cosim / c.rk4_bare
    );
}

fn print_python(c: &StepCosts, generic_us: f64, lean_us: f64) {
    let rust_us = c.cosim * 1e6;
    println!(
        "  fmpy, generic master          : {generic_us:>9.3} us per macro step (examples/fmpy_cosim.py: this scheme in Python, with history and recording)"
    );
    println!(
        "  fmpy, lean loop               : {lean_us:>9.3} us per macro step (examples/fmpy_lean_loop.py: Jacobi hold, 2 getReal + 2 setReal + 2 doStep, no recording)"
    );
    println!(
        "  ratio fmpy generic / Rust     : {:>9.1}  (the same work in Python)",
        generic_us / rust_us
    );
    println!(
        "  ratio fmpy lean loop / Rust   : {:>9.1}  (against the least a Python master can do per step)",
        lean_us / rust_us
    );
}
