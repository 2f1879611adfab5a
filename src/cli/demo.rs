//! `vbi demo`: the main job (see `crate::demo`).

use std::path::PathBuf;

use clap::Args;

use crate::demo::{run as run_demo, DemoOptions};
use crate::error::{Error, Result};
use crate::scenario::{Scenario, SEED_SPEEDS_KMH};

/// Most output rows of one solution of the demo.
const MAX_ROWS: f64 = 1.0e6;
/// Most bridge modes of the demo.
const MAX_MODES: usize = 50;

#[derive(Args, Debug)]
pub struct DemoArgs {
    /// Folder for the table and the figures.
    #[arg(long, default_value = "out/demo", value_name = "DIR")]
    pub out_dir: PathBuf,
    /// Number of bridge modes (the seed uses 1; at most 50).
    #[arg(long, default_value_t = 1, allow_negative_numbers = true)]
    pub modes: usize,
    /// Output interval, Newmark step and co-simulation macro step, s (the seed's 0.002).
    #[arg(long, default_value_t = 0.002, allow_negative_numbers = true)]
    pub dt: f64,
}

/// Refuses a step or a mode count the demo cannot do in bounded memory and time, and warns
/// where its results will not mean much.
fn check(a: &DemoArgs) -> Result<()> {
    if !(a.dt.is_finite() && a.dt > 0.0) {
        return Err(Error::param(
            "--dt",
            format!("must be a finite step > 0, got {}", a.dt),
        ));
    }
    // Every solution of every speed is kept for the table and the figures: bound the rows.
    let slowest = SEED_SPEEDS_KMH
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min);
    let longest = Scenario {
        speed_kmh: slowest,
        ..Default::default()
    }
    .default_t_end();
    let rows = longest / a.dt;
    if rows > MAX_ROWS {
        return Err(Error::param(
            "--dt",
            format!(
                "{} s gives {rows:.3e} rows per solution at {slowest} km/h (the demo keeps 21 \
                 solutions; at most {MAX_ROWS:.0e}): use --dt >= {:.1e}, or `vbi simulate` / \
                 `vbi cosim` for one finer run",
                a.dt,
                longest / MAX_ROWS
            ),
        ));
    }
    // RK45 (the reference of every row) takes steps the highest mode limits: ~50 s at 50 modes.
    if !(1..=MAX_MODES).contains(&a.modes) {
        return Err(Error::param(
            "--modes",
            format!(
                "must be in 1..={MAX_MODES} (its RK45 reference is limited by the highest mode; \
                 for more use `vbi simulate --method newmark --modes N`), got {}",
                a.modes
            ),
        ));
    }
    let period = crate::figures::first_period(&Scenario::default());
    if a.dt > period / 10.0 {
        eprintln!(
            "warning: --dt {} s resolves the bridge's first period ({period:.3} s) with {:.1} steps: \
             the Newmark and co-simulation results are far from converged (use --dt <= {:.3})",
            a.dt,
            period / a.dt,
            period / 20.0
        );
    }
    Ok(())
}

pub fn run(a: DemoArgs) -> Result<()> {
    check(&a)?;
    let fmu_dir = a.out_dir.join("fmu");
    let opts = DemoOptions {
        out_dir: a.out_dir,
        modes: a.modes,
        dt: a.dt,
        fmu_dir,
    };
    println!(
        "vbi demo: the seed's case (Table 1) at 5, 60 and 160 km/h, {} mode(s)",
        opts.modes
    );
    let (_, table, files) = run_demo(&opts)?;
    println!(
        "built Bridge.fmu, Vehicle.fmu, MovingForce.fmu in {}",
        opts.fmu_dir.display()
    );
    println!();
    print!("{table}");
    println!();
    println!("w_max: peak midspan deflection on the span; free: free-vibration amplitude after the vehicle left;");
    println!("DAF: w_max / (M g L^3 / 48 E I = 5.62 mm); dw/w_max: max |w_mid - w_mid(RK45 oscillator)| / w_max,");
    println!("i.e. the co-simulation error for the co-sim rows, the model difference for the FE and moving-force rows.");
    println!("co-sim: Bridge.fmu + Vehicle.fmu through the C ABI, Rust master, macro step H, extrapolation order p.");
    println!();
    println!(
        "wrote {} files into {}:",
        files.len(),
        opts.out_dir.display()
    );
    for f in files {
        println!("  {}", f.display());
    }
    Ok(())
}
