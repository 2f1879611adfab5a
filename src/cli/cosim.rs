//! `vbi cosim`: the scenario as a co-simulation of the Bridge and Vehicle FMUs through their C ABI,
//! coupled by the Rust master, with the comparison against the monolithic solution.

use std::path::PathBuf;

use clap::{Args, ValueEnum};

use super::{BridgeArgs, ScenarioArgs};
use crate::cosim::{fmu_dir, macro_grid, reference_for, run_system, Comparison, FE_REFERENCE_STEP};
use crate::error::{Error, Result};
use crate::importer::Fmu;
use crate::master::system::SystemSpec;
use crate::master::{Algorithm, MasterOptions};
use crate::scenario::Scenario;
use crate::simulate::{BridgeKind, Summary, VehicleKind};

/// Coupling algorithm.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum AlgorithmArg {
    /// All components step from the values at the start of the macro step.
    Jacobi,
    /// Components step in turn; later ones interpolate the earlier ones' new outputs.
    GaussSeidel,
}

impl From<AlgorithmArg> for Algorithm {
    fn from(a: AlgorithmArg) -> Self {
        match a {
            AlgorithmArg::Jacobi => Algorithm::Jacobi,
            AlgorithmArg::GaussSeidel => Algorithm::GaussSeidel,
        }
    }
}

/// Flags that choose the FMUs and the system (shared with `vbi study`).
#[derive(Args, Debug, Clone)]
pub struct SystemArgs {
    /// Folder with Bridge.fmu, Vehicle.fmu, MovingForce.fmu (default: built from this build into a
    /// cache folder next to the library).
    #[arg(long, value_name = "DIR")]
    pub fmu_dir: Option<PathBuf>,
    /// Any FMI 2.0 Co-Simulation vehicle FMU with the contract's ports (inputs contact.w,
    /// contact.v; outputs contact.F, contact.x, contact.vx) in place of Vehicle.fmu. Its
    /// parameters M, k, c, v, x0, g are set from the scenario where it has them.
    #[arg(long, value_name = "PATH")]
    pub vehicle_fmu: Option<PathBuf>,
    /// A system file (components, connections, order, record, restart_times) instead of the
    /// built-in Bridge-Vehicle coupling.
    #[arg(long, value_name = "FILE.json")]
    pub system: Option<PathBuf>,
    /// Gauss-Seidel stepping order, e.g. `bridge,vehicle` (default: the system's, vehicle first).
    #[arg(long, value_name = "A,B")]
    pub order: Option<String>,
    /// Do not end a macro step at the exit of the span (the contact velocity jumps there).
    #[arg(long)]
    pub no_restart: bool,
}

impl SystemArgs {
    /// The system for scenario `sc`, with a note for the user when something was adapted.
    pub fn spec(&self, sc: &Scenario, kind: VehicleKind) -> Result<(SystemSpec, Vec<String>)> {
        let mut notes = Vec::new();
        let mut spec = match &self.system {
            Some(p) => {
                if self.vehicle_fmu.is_some() {
                    return Err(Error::param(
                        "--vehicle-fmu",
                        "cannot be combined with --system (name the FMU in the system file)",
                    ));
                }
                SystemSpec::load(p)?
            }
            None => {
                if self.vehicle_fmu.is_some() && kind == VehicleKind::Force {
                    return Err(Error::param(
                        "--vehicle-fmu",
                        "needs --vehicle oscillator (it replaces Vehicle.fmu)",
                    ));
                }
                let dir = fmu_dir(self.fmu_dir.as_deref())?;
                let mut spec =
                    crate::systems::bridge_vehicle(sc, kind, &dir, self.vehicle_fmu.as_deref());
                if let Some(p) = &self.vehicle_fmu {
                    let fmu = Fmu::open(p)
                        .map_err(|e| Error::Fmi(format!("--vehicle-fmu: {}", strip(&e))))?;
                    let md = fmu.description();
                    if md.variable("u").is_none() {
                        spec.record.retain(|r| r.variable != "vehicle.u");
                        notes.push(format!(
                            "{} has no output `u`: the u column is NaN",
                            p.display()
                        ));
                    }
                    let missing: Vec<&str> = spec.components[1]
                        .optional_parameters
                        .keys()
                        .filter(|k| md.variable(k).is_none())
                        .map(String::as_str)
                        .collect();
                    if !missing.is_empty() {
                        notes.push(format!(
                            "{} has no parameter(s) {}: left at the FMU's own values",
                            p.display(),
                            missing.join(", ")
                        ));
                    }
                }
                spec
            }
        };
        if let Some(o) = &self.order {
            spec.order = o.split(',').map(|s| s.trim().to_string()).collect();
            if spec.order.len() != spec.components.len() {
                return Err(Error::param(
                    "--order",
                    format!(
                        "must name all {} components, got `{o}`",
                        spec.components.len()
                    ),
                ));
            }
        }
        if self.no_restart {
            spec.restart_times.clear();
        }
        Ok((spec, notes))
    }
}

#[derive(Args, Debug)]
pub struct CosimArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    #[command(flatten)]
    pub system: SystemArgs,
    #[command(flatten)]
    pub bridge: BridgeArgs,
    /// Coupling algorithm.
    #[arg(long, value_enum, default_value_t = AlgorithmArg::Jacobi)]
    pub algorithm: AlgorithmArg,
    /// Macro (communication) step H in s.
    #[arg(
        long,
        value_name = "H",
        default_value_t = 0.001,
        allow_negative_numbers = true
    )]
    pub macro_step: f64,
    /// Input extrapolation order (0 = hold, 1 = linear, 2 = quadratic), sent to the FMUs as input
    /// derivatives.
    #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(u8).range(0..=2))]
    pub extrapolation: u8,
    /// Take extrapolation derivatives from fmi2GetRealOutputDerivatives where the source FMU
    /// provides them, for outputs that depend on no input (the others use past values).
    #[arg(long)]
    pub output_derivatives: bool,
    /// Write the time series to this CSV file (t,w_mid,u,F,w_contact,x,a_mid).
    #[arg(long, value_name = "FILE.csv")]
    pub out: Option<PathBuf>,
    /// Skip the comparison with the monolithic RK45 solution.
    #[arg(long)]
    pub no_compare: bool,
    /// Draw w_mid(t), u(t) and, when compared, the reference and the difference, into this SVG.
    #[arg(long, value_name = "FILE.svg")]
    pub plot: Option<PathBuf>,
}

pub fn run(a: CosimArgs) -> Result<()> {
    let sc = a.scenario.scenario()?;
    if let Some(p) = &a.plot {
        crate::plot::check_writable(p, "--plot")?;
    }
    let kind: VehicleKind = a.scenario.vehicle.into();
    let grid = macro_grid(&sc, a.macro_step, a.scenario.t_end)?;
    let bridge = a.bridge.kind()?;
    let (mut spec, notes) = a.system.spec(&sc, kind)?;
    if let BridgeKind::Fe(fe) = &bridge {
        fe_bridge_component(&a, fe, &mut spec)?;
    }
    let opts = MasterOptions {
        algorithm: a.algorithm.into(),
        extrapolation: a.extrapolation as usize,
        output_derivatives: a.output_derivatives,
        ..Default::default()
    };
    let res = run_system(&spec, grid, &opts)?;
    println!(
        "vbi cosim: {} at {} km/h, {}, {}, H = {} s, extrapolation {}",
        kind.name(),
        sc.speed_kmh,
        bridge.describe(sc.bridge.n_modes),
        opts.algorithm.name(),
        grid.dt,
        opts.extrapolation
    );
    for n in &notes {
        println!("  note: {n}");
    }
    println!(
        "  {} macro steps through the FMUs' C ABI in {:.1} ms ({:.2} us per step)",
        res.steps,
        res.loop_seconds * 1e3,
        res.loop_seconds * 1e6 / res.steps.max(1) as f64
    );
    if let Some(ts) = res.time_series() {
        super::simulate::print_summary(&Summary::of(&ts, &sc, kind));
    }
    let mut reference = None;
    if !a.no_compare {
        if res.column("w_mid").is_none() {
            println!("  comparison skipped: the system records no `w_mid` column");
        } else {
            if a.system.system.is_some() {
                println!(
                    "  note: compared with the monolithic solution of the scenario (flags / --scenario)"
                );
            }
            let r = reference_for(&sc, kind, &grid, bridge)?;
            if matches!(bridge, BridgeKind::Fe(_)) {
                println!(
                    "  reference: the same FE model by Newmark-beta, steps <= {FE_REFERENCE_STEP:e} s (own error ~1e-6 of the peak)"
                );
            }
            print_comparison(&Comparison::of(&res, &r, None));
            reference = Some(r);
        }
    }
    if let Some(p) = &a.plot {
        let ts = res
            .time_series()
            .ok_or_else(|| Error::param("--plot", "needs the recorded columns w_mid, x and F"))?;
        let scheme = (opts.algorithm, opts.extrapolation, grid.dt);
        let fig = crate::figures::cosim_figure(&sc, kind, &bridge, scheme, &ts, reference.as_ref());
        crate::plot::write_svg(p, &fig)?;
        println!("wrote {}", p.display());
    }
    if let Some(p) = &a.out {
        let missing_u = if kind == VehicleKind::Force {
            0.0
        } else {
            f64::NAN
        };
        res.write_csv(p, missing_u)?;
        println!("wrote {} ({} rows)", p.display(), grid.n + 1);
    }
    Ok(())
}

/// Makes the Bridge component the FE beam of `fe` (`n_elements`), refusing what the Bridge FMU
/// cannot do (Rayleigh damping, a system file, too many elements, `--modes`).
fn fe_bridge_component(
    a: &CosimArgs,
    fe: &crate::physics::FeOptions,
    spec: &mut SystemSpec,
) -> Result<()> {
    if a.system.system.is_some() {
        return Err(Error::param(
            "--bridge",
            "fe cannot be combined with --system (set the bridge's n_elements in the system file)",
        ));
    }
    if a.bridge.rayleigh.is_some() {
        return Err(Error::param(
            "--rayleigh",
            "the Bridge FMU damps its FE beam with c/m (parameter c) only",
        ));
    }
    if a.scenario.modes.is_some() {
        return Err(Error::param(
            "--modes",
            "applies to --bridge modal only (the FE bridge takes --elements)",
        ));
    }
    let max = crate::physics::fe_modal::MAX_MODAL_ELEMENTS;
    if fe.elements > max {
        return Err(Error::param(
            "--elements",
            format!(
                "the Bridge FMU takes at most {max} elements, got {}",
                fe.elements
            ),
        ));
    }
    let c = spec
        .components
        .iter_mut()
        .find(|c| c.name == "bridge")
        .ok_or_else(|| Error::Msg("the system has no `bridge` component".into()))?;
    c.parameters.remove("n_modes");
    c.parameters.insert("n_elements".into(), fe.elements as f64);
    Ok(())
}

/// Prints the max errors against the monolithic solution.
pub fn print_comparison(c: &Comparison) {
    println!("  against the monolithic solution on the macro-step grid:");
    println!(
        "    max |w_mid error| = {:.3e} m ({} % of peak {:.4} mm)",
        c.err_w_mid,
        pct(c.err_w_mid / c.peak_w_mid),
        c.peak_w_mid * 1e3
    );
    if c.peak_u > 0.0 && c.err_u.is_finite() {
        println!(
            "    max |u error|     = {:.3e} m ({} % of peak {:.4} mm)",
            c.err_u,
            pct(c.err_u / c.peak_u),
            c.peak_u * 1e3
        );
    }
}

/// A ratio as a percentage, in scientific notation when small.
pub fn pct(r: f64) -> String {
    let p = 100.0 * r;
    if p.abs() >= 0.01 {
        format!("{p:.4}")
    } else {
        format!("{p:.2e}")
    }
}

fn strip(e: &Error) -> String {
    match e {
        Error::Fmi(m) => m.clone(),
        other => other.to_string(),
    }
}
