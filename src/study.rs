//! The co-simulation step-size study: for each macro step H and each scheme (coupling,
//! algorithm, extrapolation or interpolation order; optionally adaptive runs at given
//! tolerances), the error against the tight monolithic RK45 solution, the observed order between
//! successive H, the cost (FMU calls, fmi2DoStep, wall time, iterations) and the error estimate;
//! table, CSV, an SVG log–log plot of error vs H and an SVG Pareto plot of error vs cost.

use std::io::Write;
use std::path::Path;

use plotters::prelude::*;

use crate::cosim::{
    interface_of, macro_grid, reference_at, reference_for, run_system, Comparison, CosimResult,
    ReferenceCase,
};
use crate::error::{Error, Result};
use crate::master::system::SystemSpec;
use crate::master::{AdaptiveOptions, Algorithm, Coupling, MasterOptions};
use crate::simulate::{output_stride, TimeSeries};

/// One scheme of the study.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scheme {
    pub coupling: Coupling,
    pub algorithm: Algorithm,
    /// Extrapolation order (explicit) or interpolation order (the iterated schemes), 0..=2.
    pub extrapolation: usize,
    /// The tolerance of an adaptive run (None: the fixed steps).
    pub adaptive: Option<f64>,
}

impl Scheme {
    /// An explicit scheme on the fixed steps.
    pub fn explicit(algorithm: Algorithm, extrapolation: usize) -> Self {
        Scheme {
            coupling: Coupling::Explicit,
            algorithm,
            extrapolation,
            adaptive: None,
        }
    }

    /// Label, e.g. `jacobi p=1` (explicit), `iqn-ils jacobi p=1`, `adaptive 1e-4 jacobi p=2`.
    pub fn label(&self) -> String {
        let base = format!("{} p={}", self.algorithm.name(), self.extrapolation);
        let base = match self.coupling {
            Coupling::Explicit => base,
            c => format!("{} {base}", c.name()),
        };
        match self.adaptive {
            None => base,
            Some(tol) => format!("adaptive {tol:.0e} {base}"),
        }
    }
}

/// What a run cost, and the master's own error estimate.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RunCost {
    /// Macro steps accepted and rejected.
    pub steps: usize,
    pub rejected: usize,
    /// Coupled evaluations per accepted step (1 for explicit).
    pub mean_iterations: f64,
    pub max_iterations: usize,
    /// Every FMI call, and the fmi2DoStep calls among them.
    pub fmi_calls: u64,
    pub fmi_steps: u64,
    /// Wall time of the stepping loop (s).
    pub seconds: f64,
    /// The largest local error estimate relative to its connection's scale.
    pub estimate: f64,
}

/// One co-simulation of the study.
#[derive(Clone, Debug, PartialEq)]
pub struct StudyRow {
    pub algorithm: Algorithm,
    pub extrapolation: usize,
    /// Macro step actually used (the grid's, ≈ the requested one; adaptive: the mean step).
    pub h: f64,
    /// Whole run.
    pub all: Comparison,
    /// While the vehicle is on the span.
    pub on_span: Comparison,
    /// Observed order against the previous (larger) H of the same scheme, whole run / on span.
    pub order: Option<f64>,
    pub order_on_span: Option<f64>,
    pub coupling: Coupling,
    /// The tolerance of an adaptive run.
    pub adaptive: Option<f64>,
    pub cost: RunCost,
    /// Why the run failed (a step that did not converge, a non-finite value), if it did.
    pub failure: Option<String>,
    /// Losses of wheel–rail contact over the run, where the system records them (`*lift_offs`
    /// columns: the RailCar); a co-simulation whose monolithic reference keeps contact and that
    /// loses it is unstable (the stiff contact's oscillation outgrew the static wheel load).
    pub lift_offs: Option<usize>,
}

impl StudyRow {
    /// The scheme of the row.
    pub fn scheme_of(&self) -> Scheme {
        Scheme {
            coupling: self.coupling,
            algorithm: self.algorithm,
            extrapolation: self.extrapolation,
            adaptive: self.adaptive,
        }
    }
    /// Scheme label, e.g. `jacobi p=1` (see [`Scheme::label`]).
    pub fn scheme(&self) -> String {
        self.scheme_of().label()
    }
    /// Stable: the run finished with finite values and an error below the response's peak.
    pub fn stable(&self) -> bool {
        self.failure.is_none() && self.all.rel() < 1.0
    }
    /// Relative error of the peak of w_mid (signed).
    pub fn peak_w_error(&self) -> f64 {
        (self.all.cosim_peak_w_mid - self.all.peak_w_mid) / self.all.peak_w_mid
    }
    /// Relative error of the peak contact force (signed; NaN when F is not recorded).
    pub fn peak_f_error(&self) -> f64 {
        match self.all.err_f.is_finite() && self.all.peak_f > 0.0 {
            true => (self.all.cosim_peak_f - self.all.peak_f) / self.all.peak_f,
            false => f64::NAN,
        }
    }
}

/// The default steps: 8 ms … 0.25 ms, halving.
pub fn default_steps() -> Vec<f64> {
    (0..6).map(|i| 0.008 / f64::powi(2.0, i)).collect()
}

/// Settings of the study other than the steps and schemes.
#[derive(Clone, Debug, PartialEq)]
pub struct StudyOptions {
    /// End of the runs (None: the scenario's).
    pub t_end: Option<f64>,
    /// Errors measured every this many seconds (a multiple of every H; None: every macro step).
    pub output_interval: Option<f64>,
    /// Tolerance of the coupling iterations (relative to each connection's scale) and their
    /// most evaluations per step.
    pub tol: f64,
    pub max_iter: usize,
}

impl Default for StudyOptions {
    fn default() -> Self {
        StudyOptions {
            t_end: None,
            output_interval: None,
            tol: 1e-6,
            max_iter: 50,
        }
    }
}

/// Runs the study of `spec` against its monolithic counterpart `case` for explicit schemes
/// (algorithm, extrapolation order); see [`run_schemes`].
pub fn run(
    case: &ReferenceCase,
    spec: &SystemSpec,
    steps: &[f64],
    schemes: &[(Algorithm, usize)],
    t_end: Option<f64>,
    output_interval: Option<f64>,
    tick: impl FnMut(),
) -> Result<Vec<StudyRow>> {
    let schemes: Vec<Scheme> = (schemes.iter())
        .map(|&(a, p)| Scheme::explicit(a, p))
        .collect();
    let o = StudyOptions {
        t_end,
        output_interval,
        ..Default::default()
    };
    run_schemes(case, spec, steps, &schemes, &o, tick)
}

/// The master's options for scheme `s` on `spec` (its interface from the contract's port names).
pub fn scheme_options(
    s: &Scheme,
    spec: &SystemSpec,
    case: &ReferenceCase,
    o: &StudyOptions,
    h0: f64,
) -> MasterOptions {
    let mut m = MasterOptions {
        algorithm: s.algorithm,
        extrapolation: s.extrapolation,
        coupling: s.coupling,
        estimate: true,
        ..Default::default()
    };
    let (bonds, nominal) = interface_of(spec, Some(&case.scenario), case.kind);
    m.power_bonds = bonds;
    m.iteration.nominal = nominal;
    m.iteration.max_iter = o.max_iter;
    m.iteration.rtol = match s.adaptive {
        None => o.tol,
        Some(tol) => (1e-2 * tol).min(o.tol),
    };
    m.adaptive = s.adaptive.map(|tol| AdaptiveOptions::new(tol, h0));
    m
}

/// Runs the study of `spec` against its monolithic counterpart `case`: every scheme on the
/// fixed steps at every H of `steps`, and each adaptive scheme once (its first step the largest
/// H). Errors are measured every `o.output_interval` seconds (fixed steps) or at every accepted
/// step (adaptive). A run that fails (no convergence, a non-finite value) is a row with its
/// reason, not an error of the study. `tick` is called after each co-simulation.
pub fn run_schemes(
    case: &ReferenceCase,
    spec: &SystemSpec,
    steps: &[f64],
    schemes: &[Scheme],
    o: &StudyOptions,
    mut tick: impl FnMut(),
) -> Result<Vec<StudyRow>> {
    if steps.is_empty() {
        return Err(Error::param("--steps", "needs at least one step"));
    }
    let mut hs = steps.to_vec();
    hs.sort_by(|a, b| b.total_cmp(a));
    hs.dedup();
    let sc = &case.scenario;
    let on = sc.exit_time().map(|te| (0.0, te));
    let mut rows: Vec<StudyRow> = Vec::with_capacity(hs.len() * schemes.len());
    let (fixed, adaptive): (Vec<Scheme>, Vec<Scheme>) =
        schemes.iter().partition(|s| s.adaptive.is_none());
    for &h in &hs {
        let grid = macro_grid(sc, h, o.t_end)?;
        let stride = output_stride(o.output_interval, h, "--output-interval")?;
        let r = reference_for(sc, case.kind, &grid, case.bridge)?;
        for s in &fixed {
            let opts = scheme_options(s, spec, case, o, grid.dt);
            let run = run_system(spec, grid, &opts);
            let mut row = measure(s, run, &r, case, on, stride);
            row.h = grid.dt;
            let prev = rows.iter().rev().find(|x| x.scheme_of() == *s);
            if let Some(x) = prev.filter(|x| x.stable() && row.stable()) {
                let order_of = |a: f64, b: f64| {
                    let q = (a / b).ln() / (x.h / row.h).ln();
                    q.is_finite().then_some(q)
                };
                row.order = order_of(x.all.rel(), row.all.rel());
                row.order_on_span = order_of(x.on_span.rel(), row.on_span.rel());
            }
            rows.push(row);
            tick();
        }
    }
    for s in &adaptive {
        let grid = macro_grid(sc, hs[0], o.t_end)?;
        let opts = scheme_options(s, spec, case, o, grid.dt);
        let run = run_system(spec, grid, &opts);
        let row = match &run {
            Ok(res) => {
                let r = reference_at(sc, case.kind, case.bridge, res, &spec.restart_times)?;
                let mut row = measure(s, run, &r, case, on, 1);
                row.h = (grid.t_end() - grid.t0) / row.cost.steps.max(1) as f64;
                row
            }
            Err(_) => {
                let mut row = measure(s, run, &TimeSeries::default(), case, on, 1);
                row.h = grid.dt;
                row
            }
        };
        rows.push(row);
        tick();
    }
    rows.sort_by(|a, b| {
        let key = |r: &StudyRow| {
            let c = r.coupling as usize;
            (r.adaptive.is_some(), c, r.algorithm.name(), r.extrapolation)
        };
        (key(a).partial_cmp(&key(b)))
            .unwrap_or(std::cmp::Ordering::Equal)
            .then(b.h.total_cmp(&a.h))
            .then(
                b.adaptive
                    .unwrap_or(0.0)
                    .total_cmp(&a.adaptive.unwrap_or(0.0)),
            )
    });
    Ok(rows)
}

/// The row of scheme `s` from its run against the reference `r`.
fn measure(
    s: &Scheme,
    run: Result<CosimResult>,
    r: &TimeSeries,
    case: &ReferenceCase,
    on: Option<(f64, f64)>,
    stride: usize,
) -> StudyRow {
    let mut row = StudyRow {
        algorithm: s.algorithm,
        extrapolation: s.extrapolation,
        h: f64::NAN,
        all: Comparison::default(),
        on_span: Comparison::default(),
        order: None,
        order_on_span: None,
        coupling: s.coupling,
        adaptive: s.adaptive,
        cost: RunCost::default(),
        failure: None,
        lift_offs: None,
    };
    let res = match run {
        Ok(res) => res,
        Err(e) => {
            row.failure = Some(e.to_string());
            row.all.err_w_mid = f64::INFINITY;
            row.on_span.err_w_mid = f64::INFINITY;
            row.all.peak_w_mid = 1.0;
            row.on_span.peak_w_mid = 1.0;
            return row;
        }
    };
    let cmp =
        |w| Comparison::of_columns(&res, r, w, &case.w_column, case.u_column.as_deref(), stride);
    row.h = res.grid.dt;
    row.lift_offs = lift_offs_of(&res);
    row.all = cmp(None);
    row.on_span = on.map_or(row.all, |w| cmp(Some(w)));
    let st = &res.stats;
    row.cost = RunCost {
        steps: st.steps.max(res.steps),
        rejected: st.rejected,
        mean_iterations: match st.steps {
            0 => 1.0,
            _ => st.mean_iterations(),
        },
        max_iterations: st.max_iterations.max(1),
        fmi_calls: st.fmi_calls,
        fmi_steps: st.fmi_steps,
        seconds: res.loop_seconds,
        estimate: st.estimate,
    };
    if !row.all.rel().is_finite() || res.rows.iter().any(|v| !v.is_finite()) {
        row.failure = Some("non-finite values (diverged)".into());
    }
    row
}

/// The run's recorded losses of contact, None when the system records none.
fn lift_offs_of(res: &CosimResult) -> Option<usize> {
    res.columns
        .iter()
        .any(|c| c.ends_with("lift_offs"))
        .then(|| crate::cosim::recorded_lift_offs(res).0)
}

/// Per scheme on the fixed steps: the largest H whose run is stable ([`StudyRow::stable`]) and
/// the smallest H that is not (None: none such among the steps studied).
pub fn stability(rows: &[StudyRow]) -> Vec<(String, Option<f64>, Option<f64>)> {
    let mut out: Vec<(String, Option<f64>, Option<f64>)> = Vec::new();
    for r in rows.iter().filter(|r| r.adaptive.is_none()) {
        let label = r.scheme();
        let k = match out.iter().position(|x| x.0 == label) {
            Some(k) => k,
            None => {
                out.push((label, None, None));
                out.len() - 1
            }
        };
        let e = &mut out[k];
        let slot = match r.stable() {
            true => &mut e.1,
            false => &mut e.2,
        };
        *slot = Some(match (*slot, r.stable()) {
            (Some(h), true) => h.max(r.h),
            (Some(h), false) => h.min(r.h),
            (None, _) => r.h,
        });
    }
    out
}

/// The rows on the Pareto front of error against `cost` (no other row is both cheaper and more
/// accurate), cheapest first.
pub fn pareto(rows: &[StudyRow], cost: impl Fn(&StudyRow) -> f64) -> Vec<&StudyRow> {
    let mut ok: Vec<&StudyRow> = (rows.iter())
        .filter(|r| r.stable() && r.all.rel() > 0.0 && cost(r) > 0.0)
        .collect();
    ok.sort_by(|a, b| {
        cost(a)
            .total_cmp(&cost(b))
            .then(a.all.rel().total_cmp(&b.all.rel()))
    });
    let mut front: Vec<&StudyRow> = Vec::new();
    for r in ok {
        if front.last().is_none_or(|l| r.all.rel() < l.all.rel()) {
            front.push(r);
        }
    }
    front
}

fn opt(q: Option<f64>) -> String {
    q.map_or("-".into(), |q| format!("{q:.2}"))
}

/// The table as text.
pub fn table(rows: &[StudyRow]) -> String {
    let lifts = rows.iter().any(|r| r.lift_offs.is_some());
    let lift = |r: &StudyRow| match (lifts, r.lift_offs) {
        (true, Some(n)) => format!(" {n:>10}"),
        (true, None) => format!(" {:>10}", "-"),
        _ => String::new(),
    };
    let mut s = String::new();
    s.push_str(&format!(
        "{:<34} {:>9} {:>10} {:>10} {:>6} {:>10} {:>6} {:>10} {:>10} {:>9} {:>6} {:>9} {:>8}{}\n",
        "scheme",
        "H (ms)",
        "rel",
        "est",
        "order",
        "rel span",
        "order",
        "peak w %",
        "peak F %",
        "FMU steps",
        "iter",
        "FMU calls",
        "ms",
        if lifts { "  lift-offs" } else { "" }
    ));
    for r in rows {
        let pf = r.peak_f_error();
        let pf = match pf.is_finite() {
            true => format!("{:.3e}", 100.0 * pf),
            false => "-".into(),
        };
        let h = match r.adaptive {
            Some(_) => format!("~{:.4}", r.h * 1e3),
            None => format!("{:.4}", r.h * 1e3),
        };
        if let Some(why) = &r.failure {
            s.push_str(&format!("{:<34} {:>9} failed: {why}\n", r.scheme(), h));
            continue;
        }
        s.push_str(&format!(
            "{:<34} {:>9} {:>10.3e} {:>10.3e} {:>6} {:>10.3e} {:>6} {:>10.3e} {:>10} {:>9} {:>6.2} {:>9} {:>8.2}{}\n",
            r.scheme(),
            h,
            r.all.rel(),
            r.cost.estimate,
            opt(r.order),
            r.on_span.rel(),
            opt(r.order_on_span),
            100.0 * r.peak_w_error(),
            pf,
            r.cost.fmi_steps,
            r.cost.mean_iterations,
            r.cost.fmi_calls,
            r.cost.seconds * 1e3,
            lift(r)
        ));
    }
    s
}

/// Writes the rows as CSV.
pub fn write_csv(rows: &[StudyRow], path: &Path) -> Result<()> {
    let f = std::fs::File::create(path)
        .map_err(|e| Error::io(format!("cannot create {}", path.display()), e))?;
    let mut w = std::io::BufWriter::new(f);
    let io = |e| Error::io(format!("writing {}", path.display()), e);
    writeln!(
        w,
        "algorithm,extrapolation,H,err_w_mid,peak_w_mid,err_u,peak_u,rel,order,rel_on_span,order_on_span,\
         coupling,adaptive_tol,stable,peak_w_mid_rel_error,peak_F_rel_error,estimate,steps,rejected,\
         mean_iterations,max_iterations,fmi_steps,fmi_calls,wall_s,failure,lift_offs"
    )
    .map_err(io)?;
    let o = |q: Option<f64>| q.map_or(String::new(), |q| format!("{q:.4}"));
    for r in rows {
        let c = &r.cost;
        writeln!(
            w,
            "{},{},{:.9e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{},{:.6e},{},{},{},{},{:.6e},{:.6e},{:.6e},{},{},{:.4},{},{},{},{:.6e},\"{}\",{}",
            r.algorithm.name(),
            r.extrapolation,
            r.h,
            r.all.err_w_mid,
            r.all.peak_w_mid,
            r.all.err_u,
            r.all.peak_u,
            r.all.rel(),
            o(r.order),
            r.on_span.rel(),
            o(r.order_on_span),
            r.coupling.name(),
            r.adaptive.map_or(String::new(), |t| format!("{t:e}")),
            r.stable(),
            r.peak_w_error(),
            r.peak_f_error(),
            c.estimate,
            c.steps,
            c.rejected,
            c.mean_iterations,
            c.max_iterations,
            c.fmi_steps,
            c.fmi_calls,
            c.seconds,
            r.failure.as_deref().unwrap_or("").replace('"', "'"),
            r.lift_offs.map_or(String::new(), |n| n.to_string())
        )
        .map_err(io)?;
    }
    w.flush().map_err(io)
}

/// Writes the log–log plot (relative error vs H, one line per scheme, slope 1/2/3 guides).
pub fn write_svg(rows: &[StudyRow], path: &Path) -> Result<()> {
    let plot_err = |e: String| Error::Msg(format!("plotting {}: {e}", path.display()));
    // Finite, positive errors only: an infinite one (a zero peak) would give the log axis an
    // infinite range, on which the plotting library's tick search never ends.
    let pos: Vec<&StudyRow> = rows
        .iter()
        .filter(|r| r.all.rel().is_finite() && r.all.rel() > 0.0 && r.adaptive.is_none())
        .collect();
    if pos.is_empty() {
        return Err(Error::Msg("nothing to plot".into()));
    }
    let (hmin, hmax) = range(pos.iter().map(|r| r.h));
    let (emin, emax) = range(pos.iter().map(|r| r.all.rel()));
    let root = SVGBackend::new(path, (900, 650)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| plot_err(e.to_string()))?;
    let root = (root.titled(
        "Co-simulation error vs macro step (relative to peak, whole run)",
        ("sans-serif", 20),
    ))
    .map_err(|e| plot_err(e.to_string()))?;
    let mut chart = error_chart(&root, (hmin, hmax), (emin, emax), "macro step H (s)")
        .map_err(|e| plot_err(e.to_string()))?;
    let mut schemes: Vec<String> = pos.iter().map(|r| r.scheme()).collect();
    schemes.dedup();
    for (i, s) in schemes.iter().enumerate() {
        let pts: Vec<(f64, f64)> = rows
            .iter()
            .filter(|r| &r.scheme() == s && r.adaptive.is_none())
            .filter(|r| r.all.rel().is_finite() && r.all.rel() > 0.0)
            .map(|r| (r.h, r.all.rel()))
            .collect();
        let color = Palette99::pick(i).to_rgba();
        chart
            .draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))
            .map_err(|e| plot_err(e.to_string()))?
            .label(s.clone())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
            });
        chart
            .draw_series(pts.iter().map(|&p| Circle::new(p, 3, color.filled())))
            .map_err(|e| plot_err(e.to_string()))?;
    }
    // Guides of slope k = p + 1 through twice the error of the first scheme with order p at the
    // largest H (or through the top-right corner).
    for k in 1..=3usize {
        let e0 = rows
            .iter()
            .filter(|r| r.extrapolation + 1 == k && r.h == hmax && r.adaptive.is_none())
            .filter(|r| r.all.rel().is_finite() && r.all.rel() > 0.0)
            .map(|r| 2.0 * r.all.rel())
            .next()
            .unwrap_or(emax);
        let pts: Vec<(f64, f64)> = [hmax, hmin]
            .iter()
            .map(|&h| (h, e0 * (h / hmax).powi(k as i32)))
            .collect();
        chart
            .draw_series(DashedLineSeries::new(
                pts,
                6,
                4,
                BLACK.mix(0.5).stroke_width(1),
            ))
            .map_err(|e| plot_err(e.to_string()))?
            .label(format!("slope {k}"))
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.mix(0.5)));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(|e| plot_err(e.to_string()))?;
    root.present().map_err(|e| plot_err(e.to_string()))?;
    Ok(())
}

/// A log–log panel of the relative error (y) against `x_desc` over the data ranges (padded), as
/// both study plots draw it.
fn error_chart<'a, 'b>(
    area: &'a DrawingArea<SVGBackend<'b>, plotters::coord::Shift>,
    (xmin, xmax): (f64, f64),
    (emin, emax): (f64, f64),
    x_desc: &str,
) -> std::result::Result<LogChart<'a, 'b>, Box<dyn std::error::Error + 'a>> {
    let mut chart = ChartBuilder::on(area)
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(
            (xmin / 1.5..xmax * 1.5).log_scale(),
            (emin / 3.0..emax * 6.0).log_scale(),
        )?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc("max relative error")
        .x_labels(6)
        .y_labels(10)
        .x_label_formatter(&|x| format!("{x:.1e}"))
        .y_label_formatter(&|y| format!("{y:.0e}"))
        .draw()?;
    Ok(chart)
}

type LogChart<'a, 'b> = ChartContext<
    'a,
    SVGBackend<'b>,
    Cartesian2d<
        plotters::coord::combinators::LogCoord<f64>,
        plotters::coord::combinators::LogCoord<f64>,
    >,
>;

/// The two costs of the Pareto plot: every FMI call, and the stepping loop's wall time (s).
/// A measure of a run's cost.
type CostOf = fn(&StudyRow) -> f64;

const COSTS: [(&str, CostOf); 2] = [
    ("FMU calls (all fmi2 functions)", |r| {
        r.cost.fmi_calls as f64
    }),
    ("wall time of the stepping loop (s)", |r| r.cost.seconds),
];

/// Writes the Pareto plot: error against cost (FMU calls, wall time; one panel each), one
/// series per scheme over its steps (adaptive runs as squares), the front of the runs no other
/// run beats on both (black line).
pub fn write_pareto_svg(rows: &[StudyRow], path: &Path) -> Result<()> {
    let plot_err = |e: String| Error::Msg(format!("plotting {}: {e}", path.display()));
    let ok: Vec<&StudyRow> = (rows.iter())
        .filter(|r| r.stable() && r.all.rel() > 0.0 && r.cost.seconds > 0.0)
        .collect();
    if ok.is_empty() {
        return Err(Error::Msg("nothing to plot".into()));
    }
    let root = SVGBackend::new(path, (1400, 650)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| plot_err(e.to_string()))?;
    let root = root
        .titled(
            "Co-simulation error vs cost (stable runs; black: Pareto front)",
            ("sans-serif", 20),
        )
        .map_err(|e| plot_err(e.to_string()))?;
    let panels = root.split_evenly((1, 2));
    let mut labels: Vec<String> = ok.iter().map(|r| r.scheme()).collect();
    labels.dedup();
    let (emin, emax) = range(ok.iter().map(|r| r.all.rel()));
    for (panel, (name, cost)) in panels.iter().zip(COSTS) {
        let (cmin, cmax) = range(ok.iter().map(|r| cost(r)));
        let mut chart = error_chart(panel, (cmin, cmax), (emin, emax), name)
            .map_err(|e| plot_err(e.to_string()))?;
        for (i, label) in labels.iter().enumerate() {
            let pts: Vec<(f64, f64)> = (ok.iter())
                .filter(|r| &r.scheme() == label)
                .map(|r| (cost(r), r.all.rel()))
                .collect();
            let color = Palette99::pick(i).to_rgba();
            let adaptive = label.starts_with("adaptive");
            chart
                .draw_series(LineSeries::new(pts.clone(), color.stroke_width(1)))
                .map_err(|e| plot_err(e.to_string()))?
                .label(label.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                });
            // Adaptive runs as large rings, fixed steps as dots.
            let (size, style) = match adaptive {
                true => (7, color.stroke_width(3)),
                false => (3, color.filled()),
            };
            let marks = pts.iter().map(move |&p| Circle::new(p, size, style));
            chart
                .draw_series(marks)
                .map_err(|e| plot_err(e.to_string()))?;
        }
        let front: Vec<(f64, f64)> = (pareto(rows, cost).iter())
            .map(|r| (cost(r), r.all.rel()))
            .collect();
        chart
            .draw_series(LineSeries::new(front, BLACK.stroke_width(2)))
            .map_err(|e| plot_err(e.to_string()))?
            .label("Pareto front")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(2)));
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .label_font(("sans-serif", 11))
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| plot_err(e.to_string()))?;
    }
    root.present().map_err(|e| plot_err(e.to_string()))?;
    Ok(())
}

/// The smallest and largest of finite positive values (1, 1 when none).
fn range(v: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = v
        .filter(|x| x.is_finite() && *x > 0.0)
        .fold((f64::INFINITY, 0.0f64), |(a, b), x| (a.min(x), b.max(x)));
    match lo <= hi {
        true => (lo, hi),
        false => (1.0, 1.0),
    }
}
