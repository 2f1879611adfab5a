//! `vbi study step-size`: co-simulation error against the monolithic solution over a range of macro
//! steps, per coupling scheme, algorithm and extrapolation order (and adaptive runs); table, CSV,
//! SVG plots (error vs H, Pareto error vs cost), the largest stable H, progress bar.

use std::path::PathBuf;

use clap::{Args, Subcommand};

use super::cosim::{AlgorithmArg, SystemArgs};
use super::coupling::CouplingArg;
use super::ScenarioArgs;
use crate::error::{Error, Result};
use crate::simulate::VehicleKind;
use crate::study::{Scheme, StudyOptions};

#[derive(Args, Debug)]
pub struct StudyArgs {
    #[command(subcommand)]
    pub command: StudyCommand,
}

#[derive(Subcommand, Debug)]
pub enum StudyCommand {
    /// Error against the monolithic RK45 solution vs macro step H, with observed orders.
    StepSize(StepSizeArgs),
}

#[derive(Args, Debug)]
pub struct StepSizeArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    #[command(flatten)]
    pub system: SystemArgs,
    /// Macro steps (s), comma separated (default: --h-max halved down to --h-min).
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true)]
    pub steps: Option<Vec<f64>>,
    /// Largest macro step of the halving range (s).
    #[arg(long, default_value_t = 0.008, allow_negative_numbers = true)]
    pub h_max: f64,
    /// Smallest macro step of the halving range (s).
    #[arg(long, default_value_t = 0.00025, allow_negative_numbers = true)]
    pub h_min: f64,
    /// Algorithms to study.
    #[arg(long, value_enum, value_delimiter = ',', default_values_t = [AlgorithmArg::Jacobi, AlgorithmArg::GaussSeidel])]
    pub algorithms: Vec<AlgorithmArg>,
    /// Extrapolation orders to study.
    #[arg(long, value_delimiter = ',', default_values_t = [0u8, 1, 2], value_parser = clap::value_parser!(u8).range(0..=2))]
    pub extrapolations: Vec<u8>,
    /// Coupling schemes to study (each with every algorithm and order).
    #[arg(long, value_enum, value_delimiter = ',', default_values_t = [CouplingArg::Explicit, CouplingArg::Iterative, CouplingArg::IqnIls, CouplingArg::Jacobian])]
    pub couplings: Vec<CouplingArg>,
    /// Also run each scheme with the adaptive macro step at these tolerances (its first step
    /// the largest H), e.g. `1e-3,1e-4`.
    #[arg(
        long,
        value_delimiter = ',',
        value_name = "TOL",
        allow_negative_numbers = true
    )]
    pub adaptive_tols: Vec<f64>,
    /// Tolerance of the coupling iterations, relative to each connection's scale.
    #[arg(long, default_value_t = 1e-6, allow_negative_numbers = true)]
    pub tol: f64,
    /// Most evaluations of a macro step by the iterative schemes (a step that does not converge
    /// fails its run, reported in the table).
    #[arg(long, default_value_t = 50, value_parser = super::count_parser)]
    pub max_iter: usize,
    /// Measure the errors every this many seconds (a multiple of every H; default: at every macro
    /// step of each H), as fmpy's output_interval: the same instants for every H.
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub output_interval: Option<f64>,
    /// Folder for step_size.csv and step_size.svg.
    #[arg(long, value_name = "DIR", default_value = "study-step-size")]
    pub out_dir: PathBuf,
}

pub fn run(a: StudyArgs) -> Result<()> {
    match a.command {
        StudyCommand::StepSize(s) => step_size(s),
    }
}

fn step_size(a: StepSizeArgs) -> Result<()> {
    if a.system.system.is_some() {
        super::cosim::refuse_scenario_flags(&a.scenario, None)?;
    }
    let sc = a.scenario.scenario()?;
    let kind: VehicleKind = a.scenario.vehicle.into();
    let steps = macro_steps(&a)?;
    let setup = a.system.setup(
        &sc,
        kind,
        crate::simulate::BridgeKind::Modal,
        a.scenario.t_end,
    )?;
    let case = setup.case.map_err(|why| {
        Error::param(
            "--system",
            format!("the study needs a monolithic reference and this system has none: {why}"),
        )
    })?;
    let (spec, notes) = (setup.spec, setup.notes);
    let schemes = schemes(&a)?;
    std::fs::create_dir_all(&a.out_dir)
        .map_err(|e| Error::io(format!("cannot create {}", a.out_dir.display()), e))?;
    let n_fixed = schemes.iter().filter(|s| s.adaptive.is_none()).count();
    let total = (steps.len() * n_fixed + schemes.len() - n_fixed) as u64;
    let bar = indicatif::ProgressBar::new(total);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} co-simulations {elapsed}")
            .map_err(|e| Error::Msg(e.to_string()))?,
    );
    let o = StudyOptions {
        t_end: Some(setup.t_end),
        output_interval: a.output_interval,
        tol: a.tol,
        max_iter: a.max_iter,
    };
    let rows = crate::study::run_schemes(&case, &spec, &steps, &schemes, &o, || bar.inc(1));
    bar.finish_and_clear();
    let rows = rows?;
    print_header(&case, &spec, &notes);
    print!("{}", crate::study::table(&rows));
    print_stability(&rows);
    print_pareto(&rows);
    let csv = a.out_dir.join("step_size.csv");
    let svg = a.out_dir.join("step_size.svg");
    let pareto = a.out_dir.join("step_size_pareto.svg");
    crate::study::write_csv(&rows, &csv)?;
    crate::study::write_svg(&rows, &svg)?;
    crate::study::write_pareto_svg(&rows, &pareto)?;
    println!(
        "wrote {}, {} and {}",
        csv.display(),
        svg.display(),
        pareto.display()
    );
    Ok(())
}

/// The macro steps of the study: `--steps`, or `--h-max` halved down to `--h-min` (30 at most).
fn macro_steps(a: &StepSizeArgs) -> Result<Vec<f64>> {
    let steps = match &a.steps {
        Some(s) => s.clone(),
        None => {
            for (f, v) in [("--h-max", a.h_max), ("--h-min", a.h_min)] {
                if !(v.is_finite() && v > 0.0) {
                    return Err(Error::param(
                        f,
                        format!("must be a finite step > 0, got {v}"),
                    ));
                }
            }
            if a.h_min > a.h_max {
                return Err(Error::param("--h-min", "must not exceed --h-max"));
            }
            let mut v = vec![a.h_max];
            while v.last().is_some_and(|&h| h / 2.0 >= a.h_min * (1.0 - 1e-9)) && v.len() < 30 {
                v.push(v.last().unwrap() / 2.0);
            }
            v
        }
    };
    for &h in &steps {
        if !(h.is_finite() && h > 0.0) {
            return Err(Error::param(
                "--steps",
                format!("must be finite steps > 0, got {h}"),
            ));
        }
    }
    Ok(steps)
}

/// Every scheme of the study: each coupling × algorithm × extrapolation, fixed and at each
/// `--adaptive-tols`.
fn schemes(a: &StepSizeArgs) -> Result<Vec<Scheme>> {
    for (f, t) in std::iter::once(("--tol", a.tol))
        .chain(a.adaptive_tols.iter().map(|&t| ("--adaptive-tols", t)))
    {
        if !(t.is_finite() && t > 0.0 && t < 1.0) {
            return Err(Error::param(f, format!("must be in (0, 1), got {t}")));
        }
    }
    let mut schemes = Vec::new();
    for adaptive in std::iter::once(None).chain(a.adaptive_tols.iter().map(|&t| Some(t))) {
        for &c in &a.couplings {
            for &al in &a.algorithms {
                for &p in &a.extrapolations {
                    schemes.push(Scheme {
                        coupling: c.into(),
                        algorithm: al.into(),
                        extrapolation: p as usize,
                        adaptive,
                    });
                }
            }
        }
    }
    Ok(schemes)
}

/// The study's header: case, notes, restarts and the legend of the table.
fn print_header(
    case: &crate::cosim::ReferenceCase,
    spec: &crate::master::system::SystemSpec,
    notes: &[String],
) {
    println!(
        "vbi study step-size: {} at {} km/h, {} mode(s); error against monolithic RK45 (rtol 1e-11)",
        crate::simulate::describe_load(&case.scenario, case.kind),
        crate::cosim::short(case.scenario.speed_kmh),
        case.scenario.bridge.n_modes
    );
    for n in notes {
        println!("  note: {n}");
    }
    if spec.restart_times.is_empty() {
        println!("  no restart at the exit of the span (--no-restart or none in the system)");
    } else {
        println!(
            "  restart at t = {:?} s (the contact leaves the span: its velocity jumps)",
            spec.restart_times
        );
    }
    println!("  rel = max(err w_mid / peak w_mid, err u / peak u); \"span\" = while the vehicle is on the span; est = the master's error estimate");
    println!("  peak w % / peak F % = error of the peak of w_mid / of the contact force; iter = coupled evaluations per step");
}

/// The largest stable H of each scheme (stable: finished, finite, error below the peak).
fn print_stability(rows: &[crate::study::StudyRow]) {
    println!("  largest stable H per scheme (stable: finished, finite, rel < 1):");
    let ms = |h: Option<f64>| h.map_or("-".to_string(), |h| format!("{:.4} ms", h * 1e3));
    for (label, ok, bad) in crate::study::stability(rows) {
        println!(
            "    {label:<34} largest stable {:>11}, smallest unstable {:>11}",
            ms(ok),
            ms(bad)
        );
    }
}

/// The Pareto fronts of error against FMU calls and against wall time.
fn print_pareto(rows: &[crate::study::StudyRow]) {
    let front = |name: &str, cost: fn(&crate::study::StudyRow) -> f64| {
        let f = crate::study::pareto(rows, cost);
        let items: Vec<String> = (f.iter())
            .map(|r| format!("{} @ {:.4} ms ({:.2e})", r.scheme(), r.h * 1e3, r.all.rel()))
            .collect();
        println!("  Pareto front, error vs {name}: {}", items.join("; "));
    };
    front("FMU calls", |r| r.cost.fmi_calls as f64);
    front("wall time", |r| r.cost.seconds);
}
