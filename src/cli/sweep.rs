//! `vbi sweep`: flags → a sweep plan; runs it (whole, one shard, or the merge of shards) and writes the outputs.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::time::Instant;

use clap::{Args, ValueEnum};

use crate::en1991::Deck;
use crate::error::{Error, Result};
use crate::scenario::Scenario;
use crate::sweep::input::{self, ModeRule};
use crate::sweep::railcar::{self, RailCarTrain};
use crate::sweep::sprung::AxleVehicle;
use crate::sweep::{
    output, plot, run, run_all, BridgeCase, Method, Model, Shard, SweepOutcome, SweepPlan,
    TrainCase,
};

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ModelArg {
    /// Moving axle loads (exact modal step by default).
    MovingForce,
    /// Trains of 10-DOF RailCars (--cars N[,N2..], --car-length; the --scenario railcar block), condensed fixed-step Newmark.
    Railcar,
    /// One sprung mass per axle, mass P/g (--vehicle oscillator|wheel), integrated monolithically.
    SprungAxle,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum AxleVehicleArg {
    /// The seed's sprung mass (2.03 Hz, 4.8 %), scaled to each axle's mass P/g.
    Oscillator,
    /// The same on the wheel preset (m_w = 2200 kg, k_h = 2.29e9 N/m).
    Wheel,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum SweepMethodArg {
    /// Exact modal step, refined peaks.
    Exact,
    /// Dormand–Prince 5(4) on the same modal equations (--rtol).
    Rk45,
    /// Newmark-β average acceleration (--dt).
    Newmark,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum DeckArg {
    /// Ballasted track: 3.5 m/s² (EN 1990 A2.4.4.2.1).
    Ballasted,
    /// Direct fastened (slab) track: 5 m/s².
    Slab,
}

#[derive(Args, Debug)]
pub struct SweepArgs {
    /// Trains: hslm-a1..a10, hslm-a1,hslm-a4, or a train file (JSON); repeatable. Not for --model railcar (its trains are --cars).
    #[arg(long, value_name = "TRAINS")]
    pub train: Vec<String>,
    /// Speeds in km/h: START:STOP:STEP (e.g. 140:420:2.5), V1,V2,..., or both.
    #[arg(long, value_name = "KMH", allow_hyphen_values = true)]
    pub speeds: Option<String>,
    /// Scenario JSON file whose bridge is swept (default: the seed's Table 1 bridge).
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<PathBuf>,
    /// A bridge file: {"L", "m", "E" and "I" or "f1", "c" or "zeta" or "type", "n_modes"?}.
    #[arg(long, value_name = "FILE")]
    pub bridge_file: Option<PathBuf>,
    /// A list of bridges (JSON list or CSV with the bridge file's fields as columns).
    #[arg(long, value_name = "FILE.json|csv")]
    pub bridges: Option<PathBuf>,
    /// Number of modes of every bridge.
    #[arg(long, allow_hyphen_values = true)]
    pub modes: Option<String>,
    /// Modes up to max(F, 1.5 f1, f3) Hz (EN 1990 A2.4.4.2.1; default 30 unless a bridge states n_modes).
    #[arg(long, value_name = "HZ", allow_hyphen_values = true)]
    pub max_frequency: Option<f64>,
    /// Monitored point: metres from the left support or a fraction of the span like 0.25L (default midspan).
    #[arg(long, value_name = "X", allow_hyphen_values = true)]
    pub monitor: Option<String>,
    /// Vehicle model.
    #[arg(long, value_enum, default_value_t = ModelArg::MovingForce)]
    pub model: ModelArg,
    /// The vehicle of every axle of --model sprung-axle (default oscillator).
    #[arg(long, value_enum)]
    pub vehicle: Option<AxleVehicleArg>,
    /// Solution method (default: exact for moving-force; newmark for sprung-axle, at 48 steps per
    /// period of the fastest bridge or vehicle component unless --dt; newmark for railcar).
    #[arg(long, value_enum)]
    pub method: Option<SweepMethodArg>,
    /// Newmark step (s; default 1e-4 for moving-force, 48 steps per fastest period otherwise).
    #[arg(long, allow_hyphen_values = true)]
    pub dt: Option<f64>,
    /// Dormand–Prince relative tolerance (default 1e-8).
    #[arg(long, allow_hyphen_values = true)]
    pub rtol: Option<f64>,
    /// Exact step: regular samples per period of the fastest component (default 6; peaks are refined).
    #[arg(long, allow_hyphen_values = true)]
    pub samples_per_period: Option<f64>,
    /// Deck type for the acceleration limit.
    #[arg(long, value_enum)]
    pub deck: Option<DeckArg>,
    /// Acceleration limit (m/s²) instead of --deck.
    #[arg(long, value_name = "M_S2", allow_hyphen_values = true)]
    pub a_limit: Option<f64>,
    /// Free vibration after the last axle leaves (s).
    #[arg(long, default_value_t = 1.0, allow_hyphen_values = true)]
    pub free_vibration: f64,
    /// Envelope CSV (header bridge,train,v_kmh,w_max,a_max,daf,...; SI); with --shard, JSON Lines (default stdout).
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Envelope figure (SVG).
    #[arg(long, value_name = "FILE.svg")]
    pub plot: Option<PathBuf>,
    /// Run the deterministic slice I of N (jobs j with j mod N = I - 1) and write JSON Lines.
    #[arg(long, value_name = "I/N")]
    pub shard: Option<String>,
    /// Merge shard files (all N of one sweep) into the envelope, summary and plot of the whole sweep.
    #[arg(long, value_name = "SHARD.jsonl", num_args = 1..)]
    pub merge: Vec<PathBuf>,
    /// Worker threads (0 = one per core); the results do not depend on it.
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// --model railcar: cars per train, N or N1,N2,... (a RailCar train is defined by its cars, not by an axle list; default the scenario's `cars`, 1).
    #[arg(long, value_name = "N[,N2..]")]
    pub cars: Option<String>,
    /// --model railcar: distance between the front wheelsets of consecutive cars (m; default the scenario's `car_length`, 25).
    #[arg(long, value_name = "M", allow_hyphen_values = true)]
    pub car_length: Option<f64>,
}

pub fn run_cmd(a: SweepArgs) -> Result<()> {
    if !a.merge.is_empty() {
        return merge_cmd(a);
    }
    let plan = plan(&a)?;
    let shard = a.shard.as_deref().map(Shard::parse).transpose()?;
    if shard.is_some() && a.plot.is_some() {
        return Err(Error::param(
            "--plot",
            "a shard has no figure: plot the --merge of the shards",
        ));
    }
    let (out, fig) = outputs(&a)?;
    if fig.is_some() {
        plot::check(plan.bridges.len())?;
    }
    let shard_count = shard.map_or(plan.jobs(), |s| {
        (0..plan.jobs()).filter(|&j| s.contains(j)).count()
    });
    let bar = progress(shard_count as u64);
    let tick = || bar.inc(1);
    let t0 = Instant::now();
    if let Some(s) = shard {
        let records = crate::sweep::with_threads(a.threads, || run(&plan, s, &tick))?;
        bar.finish_and_clear();
        let text = output::shard_text(&plan, s, &records)?;
        return match out {
            Some((p, f)) => output::write_all(f, p, &text),
            None => {
                print!("{text}");
                Ok(())
            }
        };
    }
    let outcome = run_all(&plan, a.threads, &tick)?;
    bar.finish_and_clear();
    let secs = t0.elapsed().as_secs_f64();
    finish(&outcome, out, fig)?;
    println!(
        "  ({} passages in {secs:.3} s on {} thread(s))",
        plan.jobs(),
        if a.threads == 0 {
            rayon::current_num_threads()
        } else {
            a.threads
        }
    );
    Ok(())
}

/// Writes the CSV and figure and prints the summary.
fn finish(
    o: &SweepOutcome,
    out: Option<(&PathBuf, std::fs::File)>,
    fig: Option<&PathBuf>,
) -> Result<()> {
    if let Some((p, f)) = out {
        output::write_all(f, p, &output::csv_text(o))?;
    }
    if let Some(p) = fig {
        plot::envelope(p, o)?;
    }
    print!("{}", output::summary(o));
    Ok(())
}

/// The files of `--out` (CSV) and `--plot` (figure), created up front so that a bad path fails
/// before the sweep runs.
type Outputs<'a> = (Option<(&'a PathBuf, std::fs::File)>, Option<&'a PathBuf>);

fn outputs(a: &SweepArgs) -> Result<Outputs<'_>> {
    let out = a
        .out
        .as_ref()
        .map(|p| output::create(p, "--out").map(|f| (p, f)))
        .transpose()?;
    let fig = a
        .plot
        .as_ref()
        .map(|p| output::create(p, "--plot").map(|_| p))
        .transpose()?;
    Ok((out, fig))
}

fn merge_cmd(a: SweepArgs) -> Result<()> {
    let plan_flags = [
        ("--train", !a.train.is_empty()),
        ("--speeds", a.speeds.is_some()),
        ("--scenario", a.scenario.is_some()),
        ("--bridge-file", a.bridge_file.is_some()),
        ("--bridges", a.bridges.is_some()),
        ("--shard", a.shard.is_some()),
        ("--modes", a.modes.is_some()),
        ("--monitor", a.monitor.is_some()),
    ];
    if let Some((f, _)) = plan_flags.iter().find(|(_, on)| *on) {
        return Err(Error::param(
            *f,
            "--merge takes the plan from the shards; drop it",
        ));
    }
    let (out, fig) = outputs(&a)?;
    let o = output::merge(&a.merge)?;
    finish(&o, out, fig)
}

fn progress(n: u64) -> indicatif::ProgressBar {
    if !std::io::stderr().is_terminal() || n < 200 {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(n);
    if let Ok(style) =
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} passages {elapsed}")
    {
        bar.set_style(style);
    }
    bar
}

/// The plan of the flags.
pub fn plan(a: &SweepArgs) -> Result<SweepPlan> {
    let model = match a.model {
        ModelArg::MovingForce => Model::MovingForce,
        ModelArg::Railcar => Model::Railcar,
        ModelArg::SprungAxle => Model::SprungAxle,
    };
    let axle_vehicle = match (a.vehicle, model) {
        (Some(_), m) if m != Model::SprungAxle => {
            return Err(Error::param("--vehicle", "is for --model sprung-axle"))
        }
        (Some(AxleVehicleArg::Wheel), _) => AxleVehicle::Wheel,
        _ => AxleVehicle::Oscillator,
    };
    let fixed = match model {
        Model::Railcar => None,
        _ => Some(method(a)?),
    };
    let speeds = a
        .speeds
        .as_deref()
        .ok_or_else(|| Error::param("--speeds", "is required (e.g. --speeds 140:420:2.5, km/h)"))?;
    let speeds_kmh = input::parse_speeds(speeds)?;
    let (trains, railcar) = trains(a, model)?;
    let bridges = bridges(a)?;
    let (a_limit, limit_from) = acceleration_limit(a)?;
    if !(a.free_vibration.is_finite() && (0.0..=60.0).contains(&a.free_vibration)) {
        return Err(Error::param(
            "--free-vibration",
            format!("must be in 0..=60 s, got {}", a.free_vibration),
        ));
    }
    let method = match (fixed, &railcar) {
        (Some(m), _) => m,
        (None, Some(spec)) => railcar_method(a, &bridges, spec)?,
        (None, None) => method(a)?,
    };
    let plan = SweepPlan {
        bridges,
        trains,
        speeds_kmh,
        model,
        method,
        a_limit,
        limit_from,
        free_vibration: a.free_vibration,
        axle_vehicle,
        railcar,
    };
    plan.validate()?;
    Ok(plan)
}

/// `--modes` / `--max-frequency`: how many modes each bridge keeps.
fn mode_rule(a: &SweepArgs) -> Result<ModeRule> {
    Ok(match (&a.modes, a.max_frequency) {
        (Some(_), Some(_)) => {
            return Err(Error::param(
                "--max-frequency",
                "give --modes or --max-frequency, not both",
            ))
        }
        (Some(n), None) => ModeRule::Count(n.trim().parse().map_err(|_| {
            Error::param(
                "--modes",
                format!("must be a whole number of modes >= 1, got `{n}`"),
            )
        })?),
        (None, Some(f)) => ModeRule::MaxFrequency(f),
        (None, None) => ModeRule::Default,
    })
}

/// The bridges of `--bridges`, `--bridge-file` or `--scenario` (one of them), with their modes.
fn bridges(a: &SweepArgs) -> Result<Vec<BridgeCase>> {
    let rule = mode_rule(a)?;
    let sources = [
        a.scenario.is_some(),
        a.bridge_file.is_some(),
        a.bridges.is_some(),
    ];
    if sources.iter().filter(|s| **s).count() > 1 {
        return Err(Error::param(
            "--bridges",
            "give one of --scenario, --bridge-file, --bridges",
        ));
    }
    let raw = if let Some(p) = &a.bridges {
        input::load_bridges(p)?
    } else if let Some(p) = &a.bridge_file {
        vec![input::load_bridge_file(p)?]
    } else {
        vec![input::scenario_bridge(a.scenario.as_deref())?]
    };
    raw.into_iter()
        .map(|(n, p, s)| input::with_modes(n, p, s, rule, a.monitor.as_deref()))
        .collect()
}

/// The deck acceleration limit (`--a-limit` or `--deck`) and where it comes from.
fn acceleration_limit(a: &SweepArgs) -> Result<(f64, String)> {
    Ok(match (a.deck, a.a_limit) {
        (Some(_), Some(_)) => {
            return Err(Error::param(
                "--a-limit",
                "give --deck or --a-limit, not both",
            ))
        }
        (None, Some(x)) => (x, "--a-limit".to_string()),
        (Some(DeckArg::Slab), None) => (
            Deck::Slab.acceleration_limit(),
            "slab track, EN 1990 A2.4.4.2.1".into(),
        ),
        _ => (
            Deck::Ballasted.acceleration_limit(),
            "ballasted track, EN 1990 A2.4.4.2.1".into(),
        ),
    })
}

/// The trains of the plan: `--train` for the axle models, `--cars` for RailCars (and the cars).
fn trains(a: &SweepArgs, model: Model) -> Result<(Vec<TrainCase>, Option<RailCarTrain>)> {
    if model != Model::Railcar {
        for (flag, on) in [
            ("--cars", a.cars.is_some()),
            ("--car-length", a.car_length.is_some()),
        ] {
            if on {
                return Err(Error::param(flag, "is for --model railcar (its trains are RailCars); the other models take --train"));
            }
        }
        if a.train.is_empty() {
            return Err(Error::param(
                "--train",
                "is required (e.g. --train hslm-a1..a10, or a train file)",
            ));
        }
        return Ok((input::parse_trains(&a.train)?, None));
    }
    if !a.train.is_empty() {
        return Err(Error::param(
            "--train",
            "--model railcar sweeps trains of RailCars defined by their cars, not an axle list: give --cars N[,N2,...] (and --car-length, the --scenario railcar block)",
        ));
    }
    let sc = match &a.scenario {
        Some(p) => Scenario::load(p)?,
        None => Scenario::default(),
    };
    if let Some(l) = a.car_length {
        crate::error::check_positive("--car-length", l)?;
    }
    let spec = RailCarTrain {
        car: sc.railcar,
        car_length: a.car_length.unwrap_or(sc.car_length),
        g: sc.g,
    };
    let cars = match &a.cars {
        Some(s) => railcar::parse_cars(s)?,
        None => vec![sc.cars],
    };
    let trains = cars
        .iter()
        .map(|&n| spec.train_case(n))
        .collect::<Result<Vec<_>>>()?;
    Ok((trains, Some(spec)))
}

/// The RailCar's method: Newmark at `--dt` or the default step of the plan's bridges.
fn railcar_method(a: &SweepArgs, bridges: &[BridgeCase], spec: &RailCarTrain) -> Result<Method> {
    let refuse = |flag: &str, what: &str| {
        Err(Error::param(
            flag,
            format!("{what}: --model railcar steps Newmark (average acceleration) at --dt or its default step"),
        ))
    };
    match a.method {
        Some(SweepMethodArg::Exact) => {
            return refuse("--method", "exact is the moving force's step")
        }
        Some(SweepMethodArg::Rk45) => {
            return refuse("--method", "rk45 is not a RailCar sweep method")
        }
        _ => {}
    }
    if a.rtol.is_some() {
        return refuse("--rtol", "is for --method rk45");
    }
    if a.samples_per_period.is_some() {
        return refuse("--samples-per-period", "is for --method exact");
    }
    Ok(Method::Newmark {
        dt: railcar::step(a.dt, bridges, &spec.car)?,
    })
}

fn method(a: &SweepArgs) -> Result<Method> {
    let not_for = |flag: &str, m: &str| Err(Error::param(flag, format!("is for --method {m}")));
    // (--model railcar takes railcar_method.)
    let default = match a.model {
        ModelArg::SprungAxle => SweepMethodArg::Newmark,
        _ => SweepMethodArg::Exact,
    };
    match a.method.unwrap_or(default) {
        SweepMethodArg::Exact => {
            if a.dt.is_some() {
                return not_for("--dt", "newmark");
            }
            if a.rtol.is_some() {
                return not_for("--rtol", "rk45");
            }
            let spp = a
                .samples_per_period
                .unwrap_or(crate::physics::PassageOptions::midspan(1.0).samples_per_period);
            if !(spp.is_finite() && (4.0..=1024.0).contains(&spp)) {
                return Err(Error::param(
                    "--samples-per-period",
                    format!("must be in 4..=1024, got {spp}"),
                ));
            }
            Ok(Method::Exact {
                samples_per_period: spp,
            })
        }
        SweepMethodArg::Rk45 => {
            if a.dt.is_some() {
                return not_for("--dt", "newmark");
            }
            let rtol = a.rtol.unwrap_or(1e-8);
            if !(rtol.is_finite() && rtol > 0.0 && rtol <= 1e-3) {
                return Err(Error::param(
                    "--rtol",
                    format!("must be in (0, 1e-3], got {rtol}"),
                ));
            }
            Ok(Method::Rk45 { rtol })
        }
        SweepMethodArg::Newmark => {
            if a.rtol.is_some() {
                return not_for("--rtol", "rk45");
            }
            if a.dt.is_none() && a.model != ModelArg::MovingForce {
                return Ok(Method::NewmarkPerMode {
                    steps_per_period: crate::sweep::sprung::STEPS_PER_PERIOD,
                });
            }
            let dt = a.dt.unwrap_or(1e-4);
            if !(dt.is_finite() && dt > 0.0 && dt <= 0.01) {
                return Err(Error::param(
                    "--dt",
                    format!("must be in (0, 0.01] s, got {dt}"),
                ));
            }
            Ok(Method::Newmark { dt })
        }
    }
}
