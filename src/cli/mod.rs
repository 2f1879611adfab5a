//! The `vbi` command line (clap): argument types, dispatch, and one-line error reporting.

mod bench;
mod cosim;
mod coupling;
mod demo;
mod fmu;
mod simulate;
mod study;
mod sweep;

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand, ValueEnum};

use crate::error::{Error, Result};
use crate::physics::fe_beam::{FeDamping, FeOptions};
use crate::scenario::Scenario;
use crate::simulate::{BridgeKind, Method, VehicleKind};

/// vbi — vehicle–bridge interaction dynamics as FMI 2.0 co-simulation.
///
/// A sprung-mass vehicle (or a moving force) crosses a simply supported Euler–Bernoulli beam
/// (modal, N sine modes). Run the coupled system monolithically (RK45, RK4, Newmark-β), or as a
/// co-simulation of Bridge and Vehicle FMUs, and study the effect of the macro step.
#[derive(Parser, Debug)]
#[command(name = "vbi", version, about, long_about, propagate_version = true)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// The main job: the seed's three speeds, all methods, comparison table and Figs. 6–10.
    Demo(demo::DemoArgs),
    /// One monolithic run of the coupled system (the reference solution).
    Simulate(simulate::SimulateArgs),
    /// Build the FMUs (`vbi fmu build --out DIR`) or their modelDescription.xml files.
    Fmu(fmu::FmuArgs),
    /// The scenario as a co-simulation of the Bridge and Vehicle FMUs (C ABI, Rust master).
    Cosim(cosim::CosimArgs),
    /// Studies: `vbi study step-size` (co-simulation error vs macro step, observed orders).
    Study(study::StudyArgs),
    /// Benchmarks: `vbi bench [cosim]`, cost per macro step of the Rust master (C ABI) vs
    /// monolithic RK4 vs two fmpy masters; `vbi bench sweep`, the sweep's passages.
    Bench(bench::BenchArgs),
    /// Trains × speeds (× bridges): envelopes of deck deflection and acceleration, EN 1991-2 checks.
    Sweep(sweep::SweepArgs),
}

/// Which vehicle model crosses the bridge.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum VehicleArg {
    /// Sprung-mass oscillator (seed Fig. 1).
    Oscillator,
    /// Moving concentrated force P = M g.
    Force,
    /// The 10-DOF RailCar of docs/design.md §1 (four wheelsets with stiff unilateral contact;
    /// `--cars N` for a train).
    Railcar,
    /// The sprung mass on a wheel (m_w = 2200 kg) with a unilateral contact (k_h = 2.29e9 N/m)
    /// unless the scenario gives m_w and k_h.
    Wheel,
}

impl From<VehicleArg> for VehicleKind {
    fn from(v: VehicleArg) -> Self {
        match v {
            VehicleArg::Oscillator | VehicleArg::Wheel => VehicleKind::Oscillator,
            VehicleArg::Force => VehicleKind::Force,
            VehicleArg::Railcar => VehicleKind::RailCar,
        }
    }
}

/// Monolithic method.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum MethodArg {
    /// Dormand–Prince 5(4), adaptive with dense output (ode45).
    Rk45,
    /// Classic Runge–Kutta 4, fixed step --dt.
    Rk4,
    /// Newmark-β, fixed step --dt (average acceleration by default).
    Newmark,
}

impl From<MethodArg> for Method {
    fn from(m: MethodArg) -> Self {
        match m {
            MethodArg::Rk45 => Method::Rk45,
            MethodArg::Rk4 => Method::Rk4,
            MethodArg::Newmark => Method::Newmark,
        }
    }
}

/// Which bridge model.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum BridgeArg {
    /// Modal beam, --modes sine modes.
    Modal,
    /// Finite-element beam, --elements cubic Hermite elements.
    Fe,
}

/// Bridge-model flags (`--bridge`, `--elements`, `--rayleigh`).
#[derive(Args, Debug, Clone)]
pub struct BridgeArgs {
    /// Bridge model.
    #[arg(long, value_enum, default_value_t = BridgeArg::Modal)]
    pub bridge: BridgeArg,
    /// Number of beam elements of the FE bridge (default 60, as the seed's SOFiSTiK model).
    #[arg(long, value_parser = count_parser, allow_negative_numbers = true)]
    pub elements: Option<usize>,
    /// Rayleigh damping of the FE bridge instead of c/m: ZETA1,F1_HZ,ZETA2,F2_HZ.
    #[arg(
        long,
        value_delimiter = ',',
        value_name = "Z1,F1,Z2,F2",
        allow_negative_numbers = true
    )]
    pub rayleigh: Option<Vec<f64>>,
}

impl BridgeArgs {
    /// The bridge model; FE-only flags with the modal bridge are errors.
    pub fn kind(&self) -> Result<BridgeKind> {
        match self.bridge {
            BridgeArg::Modal => {
                if self.elements.is_some() {
                    return Err(Error::param("--elements", "needs --bridge fe"));
                }
                if self.rayleigh.is_some() {
                    return Err(Error::param("--rayleigh", "needs --bridge fe"));
                }
                Ok(BridgeKind::Modal)
            }
            BridgeArg::Fe => {
                let elements = self.elements.unwrap_or(FeOptions::default().elements);
                let max = crate::physics::fe_beam::MAX_ELEMENTS;
                if !(2..=max).contains(&elements) {
                    return Err(Error::param(
                        "--elements",
                        format!("must be in 2..={max}, got {elements}"),
                    ));
                }
                let damping = match &self.rayleigh {
                    None => FeDamping::MassProportional,
                    Some(v) if v.len() == 4 => FeDamping::Rayleigh {
                        zeta: [v[0], v[2]],
                        freq_hz: [v[1], v[3]],
                    },
                    Some(v) => {
                        return Err(Error::param(
                            "--rayleigh",
                            format!("needs 4 numbers ZETA1,F1,ZETA2,F2, got {}", v.len()),
                        ))
                    }
                };
                Ok(BridgeKind::Fe(FeOptions { elements, damping }))
            }
        }
    }
}

/// The scenario flags shared by `simulate`, `cosim` and `study`.
#[derive(Args, Debug, Clone)]
pub struct ScenarioArgs {
    /// Vehicle model.
    #[arg(long, value_enum, default_value_t = VehicleArg::Oscillator)]
    pub vehicle: VehicleArg,
    /// Vehicle speed in km/h (default: the scenario's, 160).
    #[arg(long, allow_negative_numbers = true)]
    pub speed_kmh: Option<f64>,
    /// Number of bridge modes N (default: the scenario's, 1).
    #[arg(long, value_parser = count_parser, allow_negative_numbers = true)]
    pub modes: Option<usize>,
    /// End time in s (default: time on the span + 2 s).
    #[arg(long, allow_negative_numbers = true)]
    pub t_end: Option<f64>,
    /// Scenario JSON file (default: the seed's Table 1).
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<PathBuf>,
    /// Cars of a RailCar train (--vehicle railcar; default: the scenario's, 1).
    #[arg(long, value_parser = count_parser, allow_negative_numbers = true)]
    pub cars: Option<usize>,
    /// Distance between the front wheelsets of two consecutive RailCars, m (default: the
    /// scenario's, 25).
    #[arg(long, value_name = "M", allow_negative_numbers = true)]
    pub car_length: Option<f64>,
    /// A train instead of one vehicle: `hslm-a1` … `hslm-a10` or a train file (JSON axle list,
    /// d in m behind the first axle, P in N). With --vehicle force the axles are moving forces;
    /// with oscillator or wheel each axle is a vehicle of mass P/g (suspension scaled to keep
    /// its frequency and damping ratio).
    #[arg(long, value_name = "FILE.json|hslm-aN")]
    pub train: Option<String>,
}

impl ScenarioArgs {
    /// The scenario with command-line overrides applied and validated.
    pub fn scenario(&self) -> Result<Scenario> {
        let mut sc = match &self.scenario {
            Some(p) => Scenario::load(p)?,
            None => Scenario::default(),
        };
        if let Some(v) = self.speed_kmh {
            if !(v.is_finite() && v >= 0.0) {
                return Err(Error::param(
                    "--speed-kmh",
                    format!("must be a finite speed >= 0, got {v}"),
                ));
            }
            sc.speed_kmh = v;
        }
        if let Some(n) = self.modes {
            sc.bridge.n_modes = n;
        }
        self.apply_train(&mut sc)?;
        if self.vehicle == VehicleArg::Wheel {
            sc.vehicle = sc.vehicle.with_preset_wheel();
        }
        if let Some(t) = &self.train {
            if self.vehicle == VehicleArg::Railcar {
                return Err(Error::param(
                    "--train",
                    "is an axle list for --vehicle force, oscillator or wheel; a train of RailCars is --cars N (with --car-length)",
                ));
            }
            sc.train = Some(load_train(t)?);
        }
        if let Some(t) = self.t_end {
            if !(t.is_finite() && t > 0.0) {
                return Err(Error::param(
                    "--t-end",
                    format!("must be a finite time > 0, got {t}"),
                ));
            }
        }
        sc.validate().map_err(|e| match e {
            Error::InvalidParameter { field, reason }
                if field == "bridge.n_modes" && self.modes.is_some() =>
            {
                Error::param("--modes", reason)
            }
            Error::InvalidParameter { field, reason }
                if field == "speed_kmh" && self.speed_kmh.is_some() =>
            {
                Error::param("--speed-kmh", reason)
            }
            other => other,
        })?;
        Ok(sc.for_kind(self.vehicle.into()))
    }

    /// `--cars` and `--car-length`, for `--vehicle railcar` only.
    fn apply_train(&self, sc: &mut Scenario) -> Result<()> {
        let railcar = self.vehicle == VehicleArg::Railcar;
        for (flag, given) in [
            ("--cars", self.cars.is_some()),
            ("--car-length", self.car_length.is_some()),
        ] {
            if given && !railcar {
                return Err(Error::param(flag, "needs --vehicle railcar"));
            }
        }
        if let Some(n) = self.cars {
            sc.cars = n;
        }
        if let Some(l) = self.car_length {
            sc.car_length = l;
        }
        crate::physics::railcar_coupled::check_train(&sc.railcar, sc.cars, sc.car_length).map_err(
            |e| match e {
                Error::InvalidParameter { field, reason } if field == "cars" => {
                    Error::param("--cars", reason)
                }
                Error::InvalidParameter { field, reason } if field == "car_length" => {
                    Error::param("--car-length", reason)
                }
                other => other,
            },
        )
    }
}

/// The train of `--train`: a built-in `hslm-aN` or a file holding exactly one train.
pub fn load_train(spec: &str) -> Result<crate::physics::Train> {
    let flag = |e: Error| match e {
        Error::InvalidParameter { field, reason } if field == "train" => {
            Error::param("--train", reason)
        }
        other => other,
    };
    if let Some(t) = crate::physics::Train::builtin(spec) {
        return t.map_err(flag);
    }
    let mut trains = crate::sweep::input::load_trains(std::path::Path::new(spec))?;
    if trains.len() != 1 {
        return Err(Error::param(
            "--train",
            format!(
                "{spec} holds {} trains; give one (vbi sweep takes several)",
                trains.len()
            ),
        ));
    }
    Ok(trains.remove(0))
}

/// Parses the command line and runs it; returns the process exit code.
pub fn main() -> i32 {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            use clap::error::ErrorKind;
            if matches!(
                e.kind(),
                ErrorKind::DisplayHelp
                    | ErrorKind::DisplayVersion
                    | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
            ) {
                let _ = e.print();
                return if e.kind() == ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand {
                    2
                } else {
                    0
                };
            }
            eprintln!("{}", one_line(&e.render().to_string()));
            return 2;
        }
    };
    match run(cli) {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("error: {}", one_line(&e.to_string()));
            1
        }
    }
}

/// A count given on the command line: a whole number >= 1 (a negative one gets this message, not
/// clap's "unexpected argument '-1' found").
pub fn count_parser(s: &str) -> std::result::Result<usize, String> {
    match s.trim().parse::<i64>() {
        Ok(n) if n >= 1 => usize::try_from(n).map_err(|e| e.to_string()),
        Ok(n) => Err(format!("must be a whole number >= 1, got {n}")),
        Err(_) => Err(format!("must be a whole number >= 1, got `{s}`")),
    }
}

/// Library fields that are command-line flags (`dt` → `--dt`), so that an error names the flag.
pub fn flag_error(e: Error) -> Error {
    const FLAGS: [&str; 11] = [
        "dt",
        "t-end",
        "substeps",
        "rtol",
        "atol",
        "beta",
        "gamma",
        "output-interval",
        "macro-step",
        "method",
        "steps",
    ];
    match e {
        Error::InvalidParameter { field, reason } if FLAGS.contains(&field.as_str()) => {
            Error::param(format!("--{field}"), reason)
        }
        other => other,
    }
}

/// Checks before any work that `path` (the value of `flag`) can be written: not a folder, its
/// folder exists, the file can be created. A file created by the check is removed again.
pub fn check_output(flag: &str, path: Option<&std::path::Path>) -> Result<()> {
    let Some(p) = path else { return Ok(()) };
    let fail = |why: String| Error::param(flag, format!("cannot write {}: {why}", p.display()));
    if p.is_dir() {
        return Err(fail("it is a folder".into()));
    }
    let existed = p.exists();
    std::fs::OpenOptions::new()
        .append(true)
        .create(true)
        .open(p)
        .map_err(|e| fail(e.to_string()))?;
    if !existed {
        let _ = std::fs::remove_file(p);
    }
    Ok(())
}

/// A progress bar on stderr over 0..=1000 (per mille), drawn only when stderr is a terminal.
pub fn progress_bar(what: &str) -> indicatif::ProgressBar {
    use std::io::IsTerminal;
    if !std::io::stderr().is_terminal() {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(1000);
    if let Ok(style) = indicatif::ProgressStyle::with_template(&format!(
        "{what} {{bar:40}} {{percent:>3}}% {{elapsed}} (eta {{eta}})"
    )) {
        bar.set_style(style);
    }
    bar
}

/// Folds a multi-line message into one line (clap's usage hints dropped).
pub fn one_line(msg: &str) -> String {
    msg.lines()
        .map(str::trim)
        .filter(|l| {
            !l.is_empty() && !l.starts_with("For more information") && !l.starts_with("Usage:")
        })
        .collect::<Vec<_>>()
        .join(" ")
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Demo(a) => demo::run(a),
        Command::Simulate(a) => simulate::run(a),
        Command::Fmu(a) => fmu::run(a),
        Command::Cosim(a) => cosim::run(a),
        Command::Study(a) => study::run(a),
        Command::Bench(a) => bench::run(a),
        Command::Sweep(a) => sweep::run_cmd(a),
    }
}
