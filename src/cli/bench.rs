//! `vbi bench`: cost per macro step of the Rust master through the FMUs' C ABI, of the monolithic
//! RK4 at the same step, and of the fmpy master (examples/fmpy_cosim.py) on the same FMUs; prints
//! the ratios and whether the targets of issue 4 are met. Steady state: one untimed warm-up run,
//! then the wall-clock minimum over repeats (co-simulation and RK4 alternating); a benchmark,
//! not a test.

use std::path::PathBuf;
use std::process::Command;
use std::time::Instant;

use clap::Args;

use super::cosim::{AlgorithmArg, SystemArgs};
use super::ScenarioArgs;
use crate::cosim::{macro_grid, run_system};
use crate::error::Result;
use crate::master::MasterOptions;
use crate::simulate::VehicleKind;
use crate::solvers::{rk4, OdeProblem};

#[derive(Args, Debug)]
#[command(args_conflicts_with_subcommands = true)]
pub struct BenchArgs {
    /// Another benchmark (default: the co-simulation step cost below).
    #[command(subcommand)]
    pub kind: Option<BenchKind>,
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
    /// Repeats after one warm-up run (the minimum is reported).
    #[arg(long, default_value_t = 10)]
    pub repeats: usize,
    /// Python with fmpy for the fmpy master (default: .venv/bin/python if present, else skipped).
    #[arg(long, value_name = "PYTHON")]
    pub python: Option<PathBuf>,
}

/// The sibling benchmarks of `vbi bench`.
#[derive(clap::Subcommand, Debug)]
pub enum BenchKind {
    /// The sweep target: 1130 exact moving-force passages against 0.2 s wall, and their accuracy.
    Sweep(crate::sweep::bench::SweepBenchArgs),
}

pub fn run(a: BenchArgs) -> Result<()> {
    if let Some(BenchKind::Sweep(s)) = &a.kind {
        return crate::sweep::bench::run(s);
    }
    let sc = a.scenario.scenario()?;
    let kind: VehicleKind = a.scenario.vehicle.into();
    let grid = macro_grid(&sc, a.macro_step, a.scenario.t_end)?;
    let (spec, _) = a.system.spec(&sc, kind)?;
    let repeats = a.repeats.max(1);
    let opts = MasterOptions {
        algorithm: a.algorithm.into(),
        extrapolation: a.extrapolation as usize,
        ..Default::default()
    };
    // The co-simulation loop (macro steps with exchange and the recorded columns of the system),
    // and the monolithic RK4 of the same coupled system (same modes, same step, same time span),
    // timed twice: recording only w_mid and u, and recording the same six columns as the
    // co-simulation (w_mid, u, F, w_contact, x, a_mid, as `vbi simulate` derives them), into
    // preallocated buffers. The targets are judged on the second (the same output for the same
    // problem). The three alternate within each repeat, so a slow spell of a shared machine
    // falls on all of them; the first repeat warms caches and code up and is not timed.
    let sys = sc.coupled_system(kind == VehicleKind::Force)?;
    let nq = sys.bridge.n_modes();
    let nd = sys.n_dof();
    let y0 = vec![0.0; sys.dim()];
    let mid: Vec<f64> = (1..=nq)
        .map(|n| (n as f64 * std::f64::consts::PI / 2.0).sin())
        .collect();
    let mut buf = vec![0.0; 6 * (grid.n + 1)];
    let mut acc = vec![0.0; nd];
    let mut cosim = f64::INFINITY;
    let mut steps = 0;
    let mut mono_bare = f64::INFINITY;
    let mut mono = f64::INFINITY;
    for k in 0..=repeats {
        let r = run_system(&spec, grid, &opts)?;
        if k > 0 {
            cosim = cosim.min(r.loop_seconds / r.steps as f64);
        }
        steps = r.steps;
        let mut i = 0;
        let t0 = Instant::now();
        rk4::integrate(&sys, &y0, &grid, 1, |_, y| {
            buf[2 * i] = y[..nq].iter().zip(&mid).map(|(a, b)| a * b).sum();
            buf[2 * i + 1] = if nq < y.len() / 2 { y[nq] } else { 0.0 };
            i += 1;
        })?;
        if k > 0 {
            mono_bare = mono_bare.min(t0.elapsed().as_secs_f64() / grid.n as f64);
        }
        let mut i = 0;
        let t0 = Instant::now();
        rk4::integrate(&sys, &y0, &grid, 1, |t, y| {
            sys.accelerations(t, &y[..nd], &y[nd..], &mut acc);
            let o = sys.outputs_with(t, &y[..nd], &y[nd..], &acc);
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
        if k > 0 {
            mono = mono.min(t0.elapsed().as_secs_f64() / grid.n as f64);
        }
    }
    std::hint::black_box(&buf);
    let met = |ok: bool| if ok { "met" } else { "NOT met" };
    println!(
        "vbi bench: {} at {} km/h, {} mode(s), {}, H = {} s, extrapolation {}, {} macro steps, best of {repeats} after a warm-up",
        kind.name(),
        sc.speed_kmh,
        sc.bridge.n_modes,
        opts.algorithm.name(),
        grid.dt,
        opts.extrapolation,
        steps
    );
    println!(
        "  Rust master through the C ABI : {:>9.3} us per macro step",
        cosim * 1e6
    );
    println!(
        "  monolithic RK4, same step     : {:>9.3} us per step (recording the same 6 columns)",
        mono * 1e6
    );
    println!(
        "  monolithic RK4, w_mid, u only : {:>9.3} us per step",
        mono_bare * 1e6
    );
    println!(
        "  ratio co-simulation / RK4     : {:>9.2}  (target <= 2: {}; {:.2} against RK4 recording w_mid, u only)",
        cosim / mono,
        met(cosim / mono <= 2.0),
        cosim / mono_bare
    );
    let py = a.python.clone().or_else(|| {
        let p = PathBuf::from(".venv/bin/python");
        p.is_file().then_some(p)
    });
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("examples/fmpy_cosim.py");
    match (
        py,
        a.system.system.is_none() && a.system.vehicle_fmu.is_none(),
    ) {
        (Some(py), true) if script.is_file() => {
            let dir = crate::cosim::fmu_dir(a.system.fmu_dir.as_deref())?;
            let out = Command::new(&py)
                .arg(&script)
                .arg("--fmu-dir")
                .arg(&dir)
                .args([
                    "--algorithm",
                    opts.algorithm.name(),
                    "--macro-step",
                    &a.macro_step.to_string(),
                    "--extrapolation",
                    &a.extrapolation.to_string(),
                    "--speed-kmh",
                    &sc.speed_kmh.to_string(),
                ])
                .args(match a.scenario.t_end {
                    Some(t) => vec!["--t-end".to_string(), t.to_string()],
                    None => vec![],
                })
                .args(if a.system.no_restart {
                    vec!["--no-restart"]
                } else {
                    vec![]
                })
                .output();
            let out = match out {
                Ok(o) => o,
                Err(e) => {
                    println!("  fmpy master: cannot run {}: {e}", py.display());
                    return Ok(());
                }
            };
            let text = String::from_utf8_lossy(&out.stdout);
            let us = text
                .split(" us per step")
                .next()
                .and_then(|s| s.rsplit('(').next())
                .and_then(|s| s.trim().parse::<f64>().ok());
            match us {
                Some(us) if out.status.success() => {
                    println!("  fmpy master (FMU2Slave)       : {us:>9.3} us per macro step");
                    println!(
                        "  ratio fmpy / Rust master      : {:>9.1}  (target >= 100: {})",
                        us / (cosim * 1e6),
                        met(us / (cosim * 1e6) >= 100.0)
                    );
                }
                _ => println!(
                    "  fmpy master: failed ({})",
                    super::one_line(&String::from_utf8_lossy(&out.stderr))
                ),
            }
        }
        (None, _) => println!("  fmpy master: skipped (no .venv/bin/python; pass --python)"),
        _ => println!("  fmpy master: skipped (it runs the built-in system with our FMUs only)"),
    }
    Ok(())
}
