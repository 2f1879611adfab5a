//! `vbi simulate`: one monolithic run, CSV output and the printed summary.

use std::path::PathBuf;

use clap::Args;

use super::{BridgeArgs, MethodArg, ScenarioArgs};
use crate::error::{Error, Result};
use crate::plot::write_svg;
use crate::simulate::{simulate_with, Hooks, SimOptions, Summary, VehicleKind};

#[derive(Args, Debug)]
pub struct SimulateArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    #[command(flatten)]
    pub bridge: BridgeArgs,
    /// Integration method.
    #[arg(long, value_enum, default_value_t = MethodArg::Rk45)]
    pub method: MethodArg,
    /// Grid interval (and fixed step of rk4/newmark), s; the summary is taken on this grid.
    #[arg(long, default_value_t = 0.002, allow_negative_numbers = true)]
    pub dt: f64,
    /// Internal steps per grid interval (rk4, newmark; default 1).
    #[arg(long, value_parser = super::count_parser, allow_negative_numbers = true)]
    pub substeps: Option<usize>,
    /// Relative tolerance of rk45 (default 1e-8).
    #[arg(long, allow_negative_numbers = true)]
    pub rtol: Option<f64>,
    /// Absolute tolerance of rk45 (default 1e-12).
    #[arg(long, allow_negative_numbers = true)]
    pub atol: Option<f64>,
    /// Newmark β (default 0.25).
    #[arg(long, allow_negative_numbers = true)]
    pub beta: Option<f64>,
    /// Newmark γ (default 0.5).
    #[arg(long, allow_negative_numbers = true)]
    pub gamma: Option<f64>,
    /// Record a row every this many seconds (a multiple of --dt; default: every --dt), as fmpy's
    /// output_interval. The summary is still taken on every grid point.
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub output_interval: Option<f64>,
    /// Write the time series to this CSV file (t,w_mid,u,F,w_contact,x,a_mid, then q1.. for the
    /// modal bridge).
    #[arg(long, value_name = "FILE.csv")]
    pub out: Option<PathBuf>,
    /// Draw w_mid(t) and u(t) into this SVG file (seed Figs. 6–10 style).
    #[arg(long, value_name = "FILE.svg")]
    pub plot: Option<PathBuf>,
}

impl SimulateArgs {
    /// The options, refusing flags that the chosen method does not use.
    fn options(&self, bridge: crate::simulate::BridgeKind) -> Result<SimOptions> {
        let method: crate::simulate::Method = self.method.into();
        let name = method.name();
        let only = |flag: &str, given: bool, methods: &str, ok: bool| -> Result<()> {
            if given && !ok {
                return Err(Error::param(
                    flag,
                    format!("applies to --method {methods} only, not {name}"),
                ));
            }
            Ok(())
        };
        let rk45 = self.method == MethodArg::Rk45;
        let nm = self.method == MethodArg::Newmark;
        only("--substeps", self.substeps.is_some(), "rk4|newmark", !rk45)?;
        only("--rtol", self.rtol.is_some(), "rk45", rk45)?;
        only("--atol", self.atol.is_some(), "rk45", rk45)?;
        only("--beta", self.beta.is_some(), "newmark", nm)?;
        only("--gamma", self.gamma.is_some(), "newmark", nm)?;
        let d = SimOptions::default();
        Ok(SimOptions {
            method,
            bridge,
            dt: self.dt,
            t_end: self.scenario.t_end,
            substeps: self.substeps.unwrap_or(1),
            rtol: self.rtol.unwrap_or(d.rtol),
            atol: self.atol.unwrap_or(d.atol),
            newmark: crate::solvers::newmark::Params {
                beta: self.beta.unwrap_or(d.newmark.beta),
                gamma: self.gamma.unwrap_or(d.newmark.gamma),
            },
            output_interval: self.output_interval,
        })
    }
}

pub fn run(a: SimulateArgs) -> Result<()> {
    let sc = a.scenario.scenario()?;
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
    let opts = a.options(bridge)?;
    opts.check().map_err(super::flag_error)?;
    super::check_output("--out", a.out.as_deref())?;
    super::check_output("--plot", a.plot.as_deref())?;
    let kind: VehicleKind = a.scenario.vehicle.into();
    println!(
        "vbi simulate: {} at {} km/h, {}, {}, dt = {} s",
        crate::simulate::describe_load(&sc, kind),
        sc.speed_kmh,
        opts.bridge.describe(sc.bridge.n_modes),
        opts.method.name(),
        opts.dt
    );
    let bar = super::progress_bar("simulating");
    let (ts, s) = simulate_with(
        &sc,
        kind,
        &opts,
        &mut Hooks {
            warn: &mut |w| bar.suspend(|| eprintln!("warning: {w}")),
            progress: &mut |f| bar.set_position((f * 1000.0) as u64),
        },
    )
    .map_err(super::flag_error)?;
    bar.finish_and_clear();
    if let Some(p) = &a.out {
        ts.write_csv(p)?;
    }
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
    println!("  {} : {:.4} mm", s.static_label, s.static_deflection * 1e3);
    println!(
        "  dynamic amplification               : {:.4}",
        s.amplification
    );
    if s.contact.wheels {
        println!(
            "  loss of wheel-rail contact          : {}",
            s.contact.describe()
        );
    }
}
