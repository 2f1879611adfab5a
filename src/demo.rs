//! `vbi demo`, the main job: the seed's three speeds solved monolithically (RK45, Newmark), with the
//! moving force, and as co-simulation of the FMUs; one comparison table and the seed's Figs. 6–10.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::cosim::{macro_grid, run_system};
use crate::error::{Error, Result};
use crate::figures::{
    cosim_style, curve, difference, difference_panel, first_period, run_style, u_panel, w_panel,
    SIGN_CONVENTION,
};
use crate::master::{Algorithm, MasterOptions};
use crate::physics::FeOptions;
use crate::plot::{write_svg, Figure, Style};
use crate::scenario::{Scenario, SEED_SPEEDS_KMH};
use crate::simulate::{simulate, BridgeKind, Method, SimOptions, Summary, TimeSeries, VehicleKind};

/// One solution of one case, as shown in the table and the figures.
#[derive(Clone, Debug)]
pub struct Solution {
    /// Short label ("RK45 oscillator", …).
    pub label: String,
    /// How the figures draw it (fixed per method, see [`crate::figures`]).
    pub style: Style,
    /// Whether it solves the reference's model (modal bridge, sprung mass), so that its
    /// difference from the reference is a numerical error and goes into the difference panel.
    pub same_model: bool,
    pub series: TimeSeries,
    pub summary: Summary,
    /// Max |error| of w_mid against the monolithic RK45 oscillator solution, relative to its peak.
    pub error_vs_rk45: Option<f64>,
}

/// Options of the demo.
#[derive(Clone, Debug)]
pub struct DemoOptions {
    pub out_dir: PathBuf,
    pub modes: usize,
    /// Output interval, Newmark step and co-simulation macro step (s).
    pub dt: f64,
    /// Folder holding Bridge.fmu and Vehicle.fmu (built there by [`run`]).
    pub fmu_dir: PathBuf,
}

/// The co-simulation schemes shown by the demo: the naive one and the best one.
pub const COSIM_SCHEMES: [(Algorithm, usize); 2] =
    [(Algorithm::Jacobi, 0), (Algorithm::GaussSeidel, 2)];

/// Co-simulations of the Bridge and Vehicle FMUs for one speed (macro step = `opts.dt`).
pub fn cosim_solutions(sc: &Scenario, opts: &DemoOptions) -> Result<Vec<Solution>> {
    let spec = crate::systems::bridge_vehicle(sc, VehicleKind::Oscillator, &opts.fmu_dir, None);
    let grid = macro_grid(sc, opts.dt, None)?;
    let mut out = Vec::new();
    for (algorithm, p) in COSIM_SCHEMES {
        let mo = MasterOptions {
            algorithm,
            extrapolation: p,
            ..Default::default()
        };
        let res = run_system(&spec, grid, &mo)?;
        let series = res
            .time_series()
            .ok_or_else(|| Error::Msg("co-simulation did not record w_mid, x and F".into()))?;
        let summary = Summary::of(&series, sc, VehicleKind::Oscillator);
        let label = format!("co-sim {} p={p} H={}ms", algorithm.name(), opts.dt * 1e3);
        out.push(Solution {
            label,
            style: cosim_style(algorithm),
            same_model: true,
            series,
            summary,
            error_vs_rk45: None,
        });
    }
    Ok(out)
}

/// All solutions of one speed.
pub struct Case {
    pub speed_kmh: f64,
    pub solutions: Vec<Solution>,
}

/// Max |a − b| of w_mid over the rows both share (same time grid), relative to `peak`.
pub fn relative_error(a: &TimeSeries, b: &TimeSeries, peak: f64) -> f64 {
    a.rows
        .iter()
        .zip(&b.rows)
        .map(|(x, y)| (x.w_mid - y.w_mid).abs())
        .fold(0.0, f64::max)
        / peak.abs().max(1e-300)
}

/// Runs the monolithic solutions of one speed.
pub fn monolithic_case(speed_kmh: f64, opts: &DemoOptions) -> Result<Case> {
    let mut sc = Scenario {
        speed_kmh,
        ..Default::default()
    };
    sc.bridge.n_modes = opts.modes;
    let base = SimOptions {
        dt: opts.dt,
        ..Default::default()
    };
    let mut solutions = Vec::new();
    // The seed's second method: a 60-element FE beam by Newmark-β (its SOFiSTiK model).
    let fe = BridgeKind::Fe(FeOptions::default());
    for (label, kind, method, bridge) in [
        (
            "RK45 oscillator",
            VehicleKind::Oscillator,
            Method::Rk45,
            BridgeKind::Modal,
        ),
        (
            "Newmark oscillator",
            VehicleKind::Oscillator,
            Method::Newmark,
            BridgeKind::Modal,
        ),
        (
            "FE60 Newmark oscillator",
            VehicleKind::Oscillator,
            Method::Newmark,
            fe,
        ),
        (
            "RK45 moving force",
            VehicleKind::Force,
            Method::Rk45,
            BridgeKind::Modal,
        ),
        (
            "FE60 Newmark moving force",
            VehicleKind::Force,
            Method::Newmark,
            fe,
        ),
    ] {
        let (series, summary) = simulate(
            &sc,
            kind,
            &SimOptions {
                method,
                bridge,
                ..base
            },
        )?;
        solutions.push(Solution {
            label: label.into(),
            style: run_style(kind, &bridge, method),
            same_model: kind == VehicleKind::Oscillator && bridge == BridgeKind::Modal,
            series,
            summary,
            error_vs_rk45: None,
        });
    }
    solutions.extend(cosim_solutions(&sc, opts)?);
    let reference = solutions[0].series.clone();
    let peak = solutions[0].summary.peak_w_mid;
    for s in solutions.iter_mut().skip(1) {
        s.error_vs_rk45 = Some(relative_error(&s.series, &reference, peak));
    }
    Ok(Case {
        speed_kmh,
        solutions,
    })
}

/// The comparison table (plain text).
pub fn table(cases: &[Case]) -> String {
    let mut t = String::new();
    let _ = writeln!(
        t,
        "{:>6}  {:<30} {:>10} {:>8} {:>10} {:>10} {:>7} {:>12}",
        "km/h", "method", "w_max[mm]", "t[s]", "free[mm]", "u_max[mm]", "DAF", "dw/w_max"
    );
    for c in cases {
        for s in &c.solutions {
            let m = &s.summary;
            let err = s
                .error_vs_rk45
                .map(|e| format!("{:.2e}", e))
                .unwrap_or_else(|| "(reference)".into());
            let u = if m.peak_u > 0.0 {
                format!("{:.4}", m.peak_u * 1e3)
            } else {
                "-".into()
            };
            let _ = writeln!(
                t,
                "{:>6}  {:<30} {:>10.4} {:>8.3} {:>10.4} {:>10} {:>7.4} {:>12}",
                c.speed_kmh,
                s.label,
                m.peak_w_mid * 1e3,
                m.t_peak,
                m.free_amplitude * 1e3,
                u,
                m.amplification,
                err
            );
        }
    }
    t
}

/// The curves of `f` (mm) of the solutions of `c` (those with a vehicle body only, when `with_u`).
fn curves(
    c: &Case,
    f: fn(&crate::physics::Outputs) -> f64,
    with_u: bool,
) -> Vec<crate::plot::Series> {
    c.solutions
        .iter()
        .filter(|s| !with_u || s.summary.peak_u > 0.0)
        .map(|s| curve(&s.label, s.style, &s.series, f))
        .collect()
}

/// |w − w_reference| of the solutions of the reference's model (the numerical errors).
fn differences(c: &Case, window: f64) -> Vec<crate::plot::Series> {
    let reference = &c.solutions[0];
    c.solutions
        .iter()
        .skip(1)
        .filter(|s| s.same_model)
        .map(|s| {
            difference(
                &s.label,
                s.style,
                &s.series,
                &reference.series,
                window,
                |r| r.w_mid,
            )
        })
        .collect()
}

/// The caption of the demo's figures.
fn caption(extra: &str) -> Vec<String> {
    vec![
        SIGN_CONVENTION.into(),
        format!(
            "Reference: RK45 oscillator (one-mode modal beam, sprung mass). Dashed: other solvers of \
             that model; solid: other models (FE beam, moving force).{extra}"
        ),
    ]
}

/// Writes the seed's Figs. 6–10 for the cases (5, 60, 160 km/h) into `dir`; returns the files.
/// Figs. 6, 7 and 9 add a panel (c) with the difference of each solver of the reference's model
/// from the reference, where the curves of (a) lie on top of each other.
pub fn figures(cases: &[Case], dir: &Path) -> Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    // The seed's bridge (the demo varies only the speed): one period of its first mode.
    let window = first_period(&Scenario::default());
    let w = |c: &Case| curves(c, |r| r.w_mid, false);
    let find = |v: f64| cases.iter().find(|c| (c.speed_kmh - v).abs() < 1e-9);
    let mut emit = |name: &str, fig: Figure| -> Result<()> {
        let p = dir.join(name);
        write_svg(&p, &fig)?;
        files.push(p);
        Ok(())
    };
    for (fig, v) in [(6, 5.0), (7, 60.0), (9, 160.0)] {
        if let Some(c) = find(v) {
            let title =
                format!("Fig. {fig}: vibration of the bridge span and of the vehicle, {v} km/h");
            let panels = vec![
                w_panel("(a) midspan deflection", w(c), None),
                u_panel("(b) vehicle body displacement", curves(c, |r| r.u, true)),
                difference_panel(
                    "(c) difference from the RK45 oscillator",
                    window,
                    differences(c, window),
                ),
            ];
            emit(
                &format!("fig{fig}_{v}kmh.svg"),
                Figure {
                    title,
                    x_label: "t [s]".into(),
                    panels,
                    caption: caption(""),
                },
            )?;
        }
    }
    for (fig, v, a, b, diff_fig) in [
        (8, 60.0, (0.5, 1.3), (1.7, 2.4), 7),
        (10, 160.0, (0.1, 0.5), (0.4, 1.6), 9),
    ] {
        if let Some(c) = find(v) {
            let panels = vec![
                w_panel(
                    &format!("(a) {:.1} – {:.1} s (maximum displacement)", a.0, a.1),
                    w(c),
                    Some(a),
                ),
                w_panel(
                    &format!("(b) {:.1} – {:.1} s (free response)", b.0, b.1),
                    w(c),
                    Some(b),
                ),
            ];
            emit(
                &format!("fig{fig}_{v}kmh_zoom.svg"),
                Figure {
                    title: format!("Fig. {fig}: midspan deflection at {v} km/h, zoomed"),
                    x_label: "t [s]".into(),
                    panels,
                    caption: caption(&format!(" Differences: Fig. {diff_fig}(c).")),
                },
            )?;
        }
    }
    Ok(files)
}

/// Runs the demo: all cases, the table (printed and written), the figures.
pub fn run(opts: &DemoOptions) -> Result<(Vec<Case>, String, Vec<PathBuf>)> {
    std::fs::create_dir_all(&opts.out_dir)
        .map_err(|e| Error::io(format!("cannot create {}", opts.out_dir.display()), e))?;
    crate::fmu_build::build_fmus(&opts.fmu_dir)?;
    let mut cases = Vec::new();
    for &v in &SEED_SPEEDS_KMH {
        cases.push(monolithic_case(v, opts)?);
    }
    let text = table(&cases);
    let table_path = opts.out_dir.join("table.txt");
    std::fs::write(&table_path, &text)
        .map_err(|e| Error::io(format!("cannot write {}", table_path.display()), e))?;
    let mut files = figures(&cases, &opts.out_dir)?;
    files.push(table_path);
    Ok((cases, text, files))
}
