//! `vbi cosim`: the scenario as a co-simulation of the Bridge and Vehicle FMUs through their C ABI,
//! coupled by the Rust master, with the comparison against the monolithic solution.

use std::path::{Path, PathBuf};

use clap::{Args, ValueEnum};

use super::{BridgeArgs, ScenarioArgs};
use crate::cosim::{
    builtin_system, macro_grid, reference_case, run_system, short, Comparison, CosimResult,
    ReferenceCase, FE_REFERENCE_STEP,
};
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

/// A system ready to run: the spec, notes for the user, the run's end, and its monolithic
/// counterpart (or why it has none).
pub struct Setup {
    pub spec: SystemSpec,
    pub notes: Vec<String>,
    pub t_end: f64,
    pub case: std::result::Result<ReferenceCase, String>,
}

impl SystemArgs {
    /// The system for scenario `sc` on the modal bridge (the built-in coupling, or `--system`).
    pub fn spec(&self, sc: &Scenario, kind: VehicleKind) -> Result<(SystemSpec, Vec<String>)> {
        let s = self.setup(sc, kind, BridgeKind::Modal, None)?;
        Ok((s.spec, s.notes))
    }

    /// The built-in coupling of `sc` on `bridge`, or the `--system` file; `t_end` as given.
    pub fn setup(
        &self,
        sc: &Scenario,
        kind: VehicleKind,
        bridge: BridgeKind,
        t_end: Option<f64>,
    ) -> Result<Setup> {
        let mut s = match &self.system {
            Some(p) => self.file_setup(p, t_end)?,
            None => {
                let end = t_end.unwrap_or_else(|| sc.default_t_end());
                let (spec, notes) = builtin_system(
                    sc,
                    kind,
                    bridge,
                    self.fmu_dir.as_deref(),
                    self.vehicle_fmu.as_deref(),
                    end,
                )?;
                let mut case = ReferenceCase::of_scenario(sc, kind, bridge);
                if !spec.record.iter().any(|r| r.column == "u") {
                    case.u_column = None;
                }
                let case = Ok(case);
                Setup {
                    spec,
                    notes,
                    t_end: end,
                    case,
                }
            }
        };
        if let Some(o) = &self.order {
            s.spec.order = o.split(',').map(|x| x.trim().to_string()).collect();
            if s.spec.order.len() != s.spec.components.len() {
                return Err(Error::param(
                    "--order",
                    format!(
                        "must name all {} components, got `{o}`",
                        s.spec.components.len()
                    ),
                ));
            }
        }
        if self.no_restart {
            s.spec.restart_times.clear();
        }
        Ok(s)
    }

    /// A `--system` file: its own parameters decide the reference and the default end.
    fn file_setup(&self, p: &std::path::Path, t_end: Option<f64>) -> Result<Setup> {
        for (flag, given) in [
            ("--vehicle-fmu", self.vehicle_fmu.is_some()),
            ("--fmu-dir", self.fmu_dir.is_some()),
        ] {
            if given {
                return Err(Error::param(
                    flag,
                    "cannot be combined with --system (name the FMUs in the system file)",
                ));
            }
        }
        let spec = SystemSpec::load(p)?;
        spec.resolve()?;
        let case = reference_case(&spec);
        let end = match (t_end, &case) {
            (Some(t), _) => t,
            (None, Ok(c)) => c.scenario.default_t_end(),
            (None, Err(_)) => default_stop_time(&spec).ok_or_else(|| {
                Error::param(
                    "--t-end",
                    "is needed: the system is not the built-in Bridge-vehicle coupling and its FMUs give no default stop time",
                )
            })?,
        };
        if let Some(t) = spec.restart_times.iter().find(|t| **t >= end) {
            return Err(Error::param(
                "restart_times",
                format!("{t} is not inside the run 0..{end} s"),
            ));
        }
        Ok(Setup {
            spec,
            notes: Vec::new(),
            t_end: end,
            case,
        })
    }
}

/// The latest DefaultExperiment stopTime of the system's FMUs.
fn default_stop_time(spec: &SystemSpec) -> Option<f64> {
    spec.components
        .iter()
        .filter_map(|c| Fmu::open(&c.fmu).ok())
        .filter_map(|f| f.description().default_experiment.stop_time)
        .fold(None, |a: Option<f64>, t| Some(a.map_or(t, |a| a.max(t))))
}

#[derive(Args, Debug)]
pub struct CosimArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    #[command(flatten)]
    pub system: SystemArgs,
    #[command(flatten)]
    pub bridge: BridgeArgs,
    /// Coupling algorithm [default: gauss-seidel for --coupling jacobian (sensitivities chained
    /// over the order, unknowns only the connections back to the FMUs stepped first: on the
    /// wheel 1.25 evaluations per step against 2.1 with jacobi), jacobi otherwise]
    #[arg(long, value_enum)]
    pub algorithm: Option<AlgorithmArg>,
    /// Macro (communication) step H in s.
    #[arg(
        long,
        value_name = "H",
        default_value_t = 0.001,
        allow_negative_numbers = true
    )]
    pub macro_step: f64,
    /// Input extrapolation order (0 = hold, 1 = linear, 2 = quadratic), sent to the FMUs as input
    /// derivatives; for the iterated schemes the order of the interpolation through the step's
    /// end values [default: 0 for --coupling explicit, 2 for the others]
    #[arg(long, value_parser = clap::value_parser!(u8).range(0..=2))]
    pub extrapolation: Option<u8>,
    /// Take extrapolation derivatives from fmi2GetRealOutputDerivatives where the source FMU
    /// provides them, for outputs that depend on no input (the others use past values).
    #[arg(long)]
    pub output_derivatives: bool,
    /// Write the time series to this CSV file (t,w_mid,u,F,w_contact,x,a_mid).
    #[arg(long, value_name = "FILE.csv")]
    pub out: Option<PathBuf>,
    /// Write a CSV row every this many seconds (a multiple of --macro-step; default: every macro
    /// step), as fmpy's output_interval.
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub output_interval: Option<f64>,
    /// Skip the comparison with the monolithic RK45 solution (explicit fixed-step runs then also
    /// skip their error estimate and energy residual: the stepping loop costs what a plain
    /// master's does).
    #[arg(long)]
    pub no_compare: bool,
    #[command(flatten)]
    pub coupling: super::coupling::CouplingArgs,
    /// Draw w_mid(t), u(t) and, when compared, the reference and the difference, into this SVG.
    #[arg(long, value_name = "FILE.svg")]
    pub plot: Option<PathBuf>,
}

pub fn run(a: CosimArgs) -> Result<()> {
    if a.system.system.is_some() {
        refuse_scenario_flags(&a.scenario, Some(&a.bridge))?;
    }
    let sc = a.scenario.scenario()?;
    let kind: VehicleKind = a.scenario.vehicle.into();
    let bridge = a.bridge.kind()?;
    if matches!(bridge, BridgeKind::Fe(_)) && a.scenario.modes.is_some() {
        let why = "applies to --bridge modal only (the FE bridge takes --elements)";
        return Err(Error::param("--modes", why));
    }
    let setup = a.system.setup(&sc, kind, bridge, a.scenario.t_end)?;
    let case_sc = setup.case.as_ref().map(|c| &c.scenario).unwrap_or(&sc);
    let grid = macro_grid(case_sc, a.macro_step, Some(setup.t_end))?;
    let stride =
        crate::simulate::output_stride(a.output_interval, a.macro_step, "--output-interval")?;
    super::check_output("--out", a.out.as_deref())?;
    super::check_output("--plot", a.plot.as_deref())?;
    if a.plot.is_some() {
        check_plot_columns(&setup.spec)?;
    }
    let opts = master_options(&a, &setup, kind, grid.dt)?;
    print_header(&setup, &opts, &grid);
    for n in setup
        .notes
        .iter()
        .chain(&crate::cosim::grid_note(a.macro_step, &grid))
    {
        println!("  note: {n}");
    }
    if let Some(w) = crate::cosim::crossing_warning(case_sc, &grid) {
        eprintln!("warning: {w}");
    }
    let res = run_system(&setup.spec, grid, &opts)?;
    println!(
        "  {} macro steps through the FMUs' C ABI in {:.1} ms ({:.2} us per step)",
        res.steps,
        res.loop_seconds * 1e3,
        res.loop_seconds * 1e6 / res.steps.max(1) as f64
    );
    super::coupling::print_summary(&res, &opts);
    if let (Some(ts), Ok(c)) = (res.time_series(), &setup.case) {
        print_run_summary(&res, &ts, c);
    }
    print_fmu_warnings(&res.warnings, res.discarded_messages);
    let reference = if a.no_compare {
        None
    } else {
        compare(&res, &setup)?
    };
    if let (Some(p), Some(ts)) = (&a.plot, res.time_series()) {
        let fallback = (&sc, kind, bridge);
        let scheme = (opts.algorithm, opts.extrapolation, grid.dt);
        write_plot(p, &setup, fallback, scheme, &ts, reference.as_ref())?;
    }
    if let Some(p) = &a.out {
        let missing_u = if kind == VehicleKind::Force {
            0.0
        } else {
            f64::NAN
        };
        let rows = res.write_csv(p, missing_u, stride)?;
        println!("wrote {} ({rows} rows)", p.display());
    }
    Ok(())
}

/// The master's options of the flags: the algorithm and extrapolation (each coupling scheme's
/// defaults), then the coupling scheme's own flags checked against the system.
fn master_options(
    a: &CosimArgs,
    setup: &Setup,
    kind: VehicleKind,
    dt: f64,
) -> Result<MasterOptions> {
    let mut opts = MasterOptions {
        algorithm: a.algorithm.unwrap_or(a.coupling.default_algorithm()).into(),
        extrapolation: a
            .extrapolation
            .map_or(a.coupling.default_order(), usize::from),
        output_derivatives: a.output_derivatives,
        ..Default::default()
    };
    let case = setup.case.as_ref().ok();
    let case_kind = case.map_or(kind, |c| c.kind);
    let spec_sc = case.map(|c| &c.scenario);
    (a.coupling).apply(&mut opts, &setup.spec, spec_sc, case_kind, dt, a.no_compare)?;
    Ok(opts)
}

/// The physical summary of a run with a monolithic counterpart (as `vbi simulate` prints it),
/// with the FMUs' own lift-off counts.
fn print_run_summary(res: &CosimResult, ts: &crate::simulate::TimeSeries, c: &ReferenceCase) {
    let mut summary = Summary::of(ts, &c.scenario, c.kind);
    if c.kind == VehicleKind::RailCar {
        // The RailCar FMUs count every lift-off; the sampled first-wheelset force would not.
        summary.contact.wheels = false;
        super::simulate::print_summary(&summary);
        let (n, first) = crate::cosim::recorded_lift_offs(res);
        let text = match first {
            Some(t) => format!(
                "{n} lift-off(s) counted by the RailCar FMUs, the first by t = {t:.4} s (the FMU warnings below have each time)"
            ),
            None => "none (every wheelset stays on the rail)".into(),
        };
        println!("  loss of wheel-rail contact          : {text}");
    } else {
        super::simulate::print_summary(&summary);
        if c.kind == VehicleKind::Oscillator && c.scenario.vehicle.has_wheel() {
            print_wheel_reports(&res.contact_losses);
        }
    }
}

/// `--plot`: the co-simulation figure against the reference (when there is one).
fn write_plot(
    p: &Path,
    setup: &Setup,
    fallback: (&Scenario, VehicleKind, BridgeKind),
    scheme: (Algorithm, usize, f64),
    ts: &crate::simulate::TimeSeries,
    reference: Option<&crate::simulate::TimeSeries>,
) -> Result<()> {
    let (fsc, fkind, fbridge) = match &setup.case {
        Ok(c) => (&c.scenario, c.kind, c.bridge),
        Err(_) => fallback,
    };
    let fig = crate::figures::cosim_figure(fsc, fkind, &fbridge, scheme, ts, reference);
    crate::plot::write_svg(p, &fig)?;
    println!("wrote {}", p.display());
    Ok(())
}

/// `--plot` draws w_mid, the contact position and force: the system must record them.
fn check_plot_columns(spec: &SystemSpec) -> Result<()> {
    let cols = spec.columns();
    match ["w_mid", "x", "F"]
        .iter()
        .find(|c| !cols.iter().any(|x| x == *c))
    {
        Some(c) => Err(Error::param(
            "--plot",
            format!("needs the recorded columns w_mid, x and F; the system records no `{c}`"),
        )),
        None => Ok(()),
    }
}

/// The Vehicle FMUs' own count of their losses of contact (exact times inside their steps).
fn print_wheel_reports(reports: &[crate::cosim::WheelReport]) {
    let n: i32 = reports.iter().map(|r| r.lift_offs).sum();
    let air: f64 = reports.iter().map(|r| r.airborne).sum();
    let who = match reports {
        [one] => format!("the {} FMU reports", one.component),
        _ => format!("the {} Vehicle FMUs report", reports.len()),
    };
    println!(
        "  {who}: {n} lift-off(s), {:.3} ms in the air in total (lift_off_count, airborne_time)",
        air * 1e3
    );
}

fn print_header(setup: &Setup, opts: &MasterOptions, grid: &crate::solvers::Grid) {
    match &setup.case {
        Ok(c) => println!(
            "vbi cosim: {} at {} km/h, {}, {}, H = {} s, extrapolation {}",
            crate::simulate::describe_load(&c.scenario, c.kind),
            short(c.scenario.speed_kmh),
            c.bridge.describe(c.scenario.bridge.n_modes),
            opts.algorithm.name(),
            short(grid.dt),
            opts.extrapolation
        ),
        Err(_) => println!(
            "vbi cosim: {} components, {}, H = {} s, extrapolation {}",
            setup.spec.components.len(),
            opts.algorithm.name(),
            short(grid.dt),
            opts.extrapolation
        ),
    }
}

/// Prints the FMUs' warnings, the first few of them (a loss of contact is one).
/// The FMUs' warnings of the run (the first few), and how many messages went with rolled-back
/// coupling attempts.
pub fn print_fmu_warnings(w: &[String], discarded: u64) {
    const SHOWN: usize = 5;
    for line in w.iter().take(SHOWN) {
        eprintln!("warning: FMU {line}");
    }
    if w.len() > SHOWN {
        eprintln!("warning: ... and {} more FMU warnings", w.len() - SHOWN);
    }
    if discarded > 0 {
        println!(
            "  note: {discarded} FMU message(s) logged in coupling attempts that were rolled \
             back are not shown (they describe trial steps, not the run)"
        );
    }
}

/// With `--system` the system file holds the case: the scenario flags would be ignored.
pub fn refuse_scenario_flags(s: &ScenarioArgs, bridge: Option<&BridgeArgs>) -> Result<()> {
    let fe = bridge.is_some_and(|b| b.bridge != super::BridgeArg::Modal);
    for (flag, given) in [
        ("--speed-kmh", s.speed_kmh.is_some()),
        ("--modes", s.modes.is_some()),
        ("--scenario", s.scenario.is_some()),
        ("--vehicle", s.vehicle != super::VehicleArg::Oscillator),
        ("--bridge", fe),
    ] {
        if given {
            return Err(Error::param(
                flag,
                "cannot be combined with --system (set the parameters in the system file)",
            ));
        }
    }
    Ok(())
}

/// The relative error (w_mid, u over their peaks) above which `vbi cosim` warns that the result
/// is not an answer.
const LARGE_ERROR: f64 = 0.05;

/// Prints the comparison with the monolithic reference and returns the reference (None when
/// there is none).
fn compare(res: &CosimResult, setup: &Setup) -> Result<Option<crate::simulate::TimeSeries>> {
    let c = match &setup.case {
        Ok(c) => c,
        Err(why) => {
            println!("  no monolithic reference for this system: {why}");
            return Ok(None);
        }
    };
    if res.column(&c.w_column).is_none() {
        println!("  comparison skipped: the system records no midspan deflection");
        return Ok(None);
    }
    let breaks = &setup.spec.restart_times;
    let r = crate::cosim::reference_at(&c.scenario, c.kind, c.bridge, res, breaks)?;
    if matches!(c.bridge, BridgeKind::Fe(_)) {
        println!(
            "  reference: the same FE model by Newmark-beta, steps <= {FE_REFERENCE_STEP:e} s (own error ~1e-6 of the peak)"
        );
    }
    let cmp = Comparison::of_columns(res, &r, None, &c.w_column, c.u_column.as_deref(), 1);
    print_comparison(&cmp);
    super::coupling::print_true_error(&cmp, res.stats.estimate);
    if cmp.rel() > LARGE_ERROR {
        eprintln!(
            "warning: the co-simulation is {:.1} % off the monolithic solution (w_mid, u over their \
             peaks): this macro step does not resolve the coupling; for the stiff wheel-rail contact \
             take --coupling jacobian (or iqn-ils, iterative) or a shorter --macro-step (README: \
             implicit coupling for the stiff contact)",
            100.0 * cmp.rel()
        );
    }
    if c.kind == VehicleKind::RailCar {
        if let Some(w) = spurious_lift_offs(res, &r, &c.scenario) {
            eprintln!("warning: {w}");
        }
    }
    Ok(Some(r))
}

/// When the co-simulated RailCars lose contact and the monolithic ones never do (at no grid
/// point), the lift-offs are the explicit coupling's instability: says so and what to do.
fn spurious_lift_offs(
    res: &CosimResult,
    r: &crate::simulate::TimeSeries,
    sc: &Scenario,
) -> Option<String> {
    let (n, _) = crate::cosim::recorded_lift_offs(res);
    let cols: Vec<usize> = (r.extra_names.iter().enumerate())
        .filter(|(_, c)| c.ends_with("lifted"))
        .map(|(i, _)| i)
        .collect();
    let ref_lifts = (0..r.rows.len()).any(|i| cols.iter().any(|&j| r.extra_row(i)[j] > 0.0));
    let f = (sc.railcar.k_h / sc.railcar.m_w).sqrt() / (2.0 * std::f64::consts::PI);
    (n > 0 && !ref_lifts).then(|| {
        format!(
            "the monolithic RailCar keeps contact throughout, so the co-simulation's {n} lift-offs are \
             the coupling's instability (the stiff wheel-rail contact, sqrt(k_h/M_w) = {f:.0} Hz): take \
             --coupling jacobian (or iqn-ils), a shorter --macro-step or --algorithm gauss-seidel (README: the largest stable H of each scheme)"
        )
    })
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
    if !r.is_finite() {
        return "n/a".into();
    }
    let p = 100.0 * r;
    if p.abs() >= 0.01 {
        format!("{p:.4}")
    } else {
        format!("{p:.2e}")
    }
}
