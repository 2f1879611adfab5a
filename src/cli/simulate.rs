//! `vbi simulate`: one monolithic run, CSV output and the printed summary.

use std::path::PathBuf;

use clap::Args;

use super::{BridgeArgs, MethodArg, ScenarioArgs};
use crate::error::{Error, Result};
use crate::plot::write_svg;
use crate::simulate::{simulate, SimOptions, Summary, VehicleKind};

#[derive(Args, Debug)]
pub struct SimulateArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    #[command(flatten)]
    pub bridge: BridgeArgs,
    /// Integration method.
    #[arg(long, value_enum, default_value_t = MethodArg::Rk45)]
    pub method: MethodArg,
    /// Output interval and fixed step of rk4/newmark, s.
    #[arg(long, default_value_t = 0.002, allow_negative_numbers = true)]
    pub dt: f64,
    /// Internal steps per output interval (rk4, newmark).
    #[arg(long, default_value_t = 1)]
    pub substeps: usize,
    /// Relative tolerance of rk45.
    #[arg(long, default_value_t = 1e-8)]
    pub rtol: f64,
    /// Absolute tolerance of rk45.
    #[arg(long, default_value_t = 1e-12)]
    pub atol: f64,
    /// Newmark β.
    #[arg(long, default_value_t = 0.25)]
    pub beta: f64,
    /// Newmark γ.
    #[arg(long, default_value_t = 0.5)]
    pub gamma: f64,
    /// Write the time series to this CSV file (t,w_mid,u,F,w_contact,x,a_mid, then q1.. for the
    /// modal bridge).
    #[arg(long, value_name = "FILE.csv")]
    pub out: Option<PathBuf>,
    /// Draw w_mid(t) and u(t) into this SVG file (seed Figs. 6–10 style).
    #[arg(long, value_name = "FILE.svg")]
    pub plot: Option<PathBuf>,
}

pub fn run(a: SimulateArgs) -> Result<()> {
    let sc = a.scenario.scenario()?;
    if let Some(p) = &a.plot {
        crate::plot::check_writable(p, "--plot")?;
    }
    if !(a.dt.is_finite() && a.dt > 0.0) {
        return Err(Error::param(
            "--dt",
            format!("must be a finite step > 0, got {}", a.dt),
        ));
    }
    let bridge = a.bridge.kind()?;
    if let crate::simulate::BridgeKind::Fe(fe) = &bridge {
        if a.scenario.modes.is_some() {
            return Err(Error::param(
                "--modes",
                "applies to --bridge modal only (the FE bridge takes --elements)",
            ));
        }
        // Validate the damping choice now, so a bad --rayleigh names the flag.
        fe.damping.coefficients(&sc.bridge).map_err(|e| match e {
            Error::InvalidParameter { reason, .. } => Error::param("--rayleigh", reason),
            other => other,
        })?;
    }
    let opts = SimOptions {
        method: a.method.into(),
        bridge,
        dt: a.dt,
        t_end: a.scenario.t_end,
        substeps: a.substeps.max(1),
        rtol: a.rtol,
        atol: a.atol,
        newmark: crate::solvers::newmark::Params {
            beta: a.beta,
            gamma: a.gamma,
        },
    };
    let kind: VehicleKind = a.scenario.vehicle.into();
    let (ts, s) = simulate(&sc, kind, &opts)?;
    if let Some(p) = &a.out {
        ts.write_csv(p)?;
    }
    println!(
        "vbi simulate: {} at {} km/h, {}, {}, dt = {} s",
        kind.name(),
        sc.speed_kmh,
        opts.bridge.describe(sc.bridge.n_modes),
        opts.method.name(),
        opts.dt
    );
    print_summary(&s);
    if let Some(p) = &a.out {
        println!("wrote {} ({} rows)", p.display(), ts.rows.len());
    }
    if let Some(p) = &a.plot {
        write_svg(p, &crate::figures::run_figure(&sc, kind, &opts, &ts))?;
        println!("wrote {}", p.display());
    }
    Ok(())
}

/// Prints the seed's summary figures.
pub fn print_summary(s: &Summary) {
    println!(
        "  peak midspan deflection on the span : {:.4} mm at t = {:.3} s",
        s.peak_w_mid * 1e3,
        s.t_peak
    );
    match s.t_exit {
        Some(te) => println!(
            "  free-vibration amplitude (t > {:.3} s): {:.4} mm",
            te,
            s.free_amplitude * 1e3
        ),
        None => println!("  free-vibration amplitude             : (vehicle still on the span)"),
    }
    println!(
        "  peak body displacement |u|          : {:.4} mm",
        s.peak_u * 1e3
    );
    println!(
        "  static deflection M g L^3/(48 E I)  : {:.4} mm",
        s.static_deflection * 1e3
    );
    println!(
        "  dynamic amplification               : {:.4}",
        s.amplification
    );
}
