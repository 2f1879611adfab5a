//! The co-simulation step-size study: for each macro step H, algorithm and extrapolation order, the
//! error against the tight monolithic RK45 solution and the observed order between successive H;
//! table, CSV and an SVG log–log plot.

use std::io::Write;
use std::path::Path;

use plotters::prelude::*;

use crate::cosim::{macro_grid, reference_for, run_system, Comparison, CosimResult, ReferenceCase};
use crate::error::{Error, Result};
use crate::master::system::SystemSpec;
use crate::master::{Algorithm, MasterOptions};
use crate::simulate::output_stride;

/// One co-simulation of the study.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StudyRow {
    pub algorithm: Algorithm,
    pub extrapolation: usize,
    /// Macro step actually used (the grid's, ≈ the requested one).
    pub h: f64,
    /// Whole run.
    pub all: Comparison,
    /// While the vehicle is on the span.
    pub on_span: Comparison,
    /// Observed order against the previous (larger) H of the same scheme, whole run / on span.
    pub order: Option<f64>,
    pub order_on_span: Option<f64>,
    /// Losses of wheel–rail contact over the run, where the system records them (`*lift_offs`
    /// columns: the RailCar); a co-simulation whose monolithic reference keeps contact and that
    /// loses it is unstable (the stiff contact's oscillation outgrew the static wheel load).
    pub lift_offs: Option<usize>,
}

impl StudyRow {
    /// Scheme label, e.g. `jacobi p=1`.
    pub fn scheme(&self) -> String {
        format!("{} p={}", self.algorithm.name(), self.extrapolation)
    }
}

/// The default steps: 8 ms … 0.25 ms, halving.
pub fn default_steps() -> Vec<f64> {
    (0..6).map(|i| 0.008 / f64::powi(2.0, i)).collect()
}

/// Runs the study of `spec` against its monolithic counterpart `case`; errors are measured every
/// `output_interval` seconds (a multiple of every H; None: at every macro step). `tick` is called
/// after each co-simulation.
pub fn run(
    case: &ReferenceCase,
    spec: &SystemSpec,
    steps: &[f64],
    schemes: &[(Algorithm, usize)],
    t_end: Option<f64>,
    output_interval: Option<f64>,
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
    let mut rows = Vec::with_capacity(hs.len() * schemes.len());
    for &h in &hs {
        let grid = macro_grid(sc, h, t_end)?;
        let stride = output_stride(output_interval, h, "--output-interval")?;
        let r = reference_for(sc, case.kind, &grid, case.bridge)?;
        let cmp = |res: &CosimResult, w| {
            Comparison::of_columns(res, &r, w, &case.w_column, case.u_column.as_deref(), stride)
        };
        for &(algorithm, p) in schemes {
            let opts = MasterOptions {
                algorithm,
                extrapolation: p,
                ..Default::default()
            };
            let res = run_system(spec, grid, &opts)?;
            let all = cmp(&res, None);
            let on_span = match on {
                Some(w) => cmp(&res, Some(w)),
                None => all,
            };
            let prev = rows
                .iter()
                .rev()
                .find(|x: &&StudyRow| x.algorithm == algorithm && x.extrapolation == p);
            let order_of = |a: f64, b: f64, ha: f64| {
                let q = (a / b).ln() / (ha / grid.dt).ln();
                q.is_finite().then_some(q)
            };
            let (order, order_on_span) = match prev {
                Some(x) => (
                    order_of(x.all.rel(), all.rel(), x.h),
                    order_of(x.on_span.rel(), on_span.rel(), x.h),
                ),
                None => (None, None),
            };
            rows.push(StudyRow {
                algorithm,
                extrapolation: p,
                h: grid.dt,
                all,
                on_span,
                order,
                order_on_span,
                lift_offs: lift_offs_of(&res),
            });
            tick();
        }
    }
    rows.sort_by(|a, b| {
        (a.algorithm.name(), a.extrapolation)
            .cmp(&(b.algorithm.name(), b.extrapolation))
            .then(b.h.total_cmp(&a.h))
    });
    Ok(rows)
}

/// The run's recorded losses of contact, None when the system records none.
fn lift_offs_of(res: &CosimResult) -> Option<usize> {
    res.columns
        .iter()
        .any(|c| c.ends_with("lift_offs"))
        .then(|| crate::cosim::recorded_lift_offs(res).0)
}

fn opt(q: Option<f64>) -> String {
    q.map_or("-".into(), |q| format!("{q:.2}"))
}

/// The table as text.
pub fn table(rows: &[StudyRow]) -> String {
    let lifts = rows.iter().any(|r| r.lift_offs.is_some());
    let mut s = String::new();
    s.push_str(&format!(
        "{:<16} {:>9} {:>11} {:>10} {:>11} {:>10} {:>10} {:>6} {:>10} {:>6}{}\n",
        "scheme",
        "H (ms)",
        "err w_mid",
        "% peak",
        "err u",
        "% peak",
        "rel",
        "order",
        "rel span",
        "order",
        if lifts { "  lift-offs" } else { "" }
    ));
    for r in rows {
        let l = match (lifts, r.lift_offs) {
            (true, Some(n)) => format!(" {n:>10}"),
            (true, None) => format!(" {:>10}", "-"),
            _ => String::new(),
        };
        s.push_str(&format!(
            "{:<16} {:>9.4} {:>11.3e} {:>10.3e} {:>11.3e} {:>10.3e} {:>10.3e} {:>6} {:>10.3e} {:>6}{l}\n",
            r.scheme(),
            r.h * 1e3,
            r.all.err_w_mid,
            100.0 * r.all.err_w_mid / r.all.peak_w_mid,
            r.all.err_u,
            100.0 * r.all.err_u / r.all.peak_u,
            r.all.rel(),
            opt(r.order),
            r.on_span.rel(),
            opt(r.order_on_span)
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
        "algorithm,extrapolation,H,err_w_mid,peak_w_mid,err_u,peak_u,rel,order,rel_on_span,order_on_span,lift_offs"
    )
    .map_err(io)?;
    let o = |q: Option<f64>| q.map_or(String::new(), |q| format!("{q:.4}"));
    for r in rows {
        writeln!(
            w,
            "{},{},{:.9e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{},{:.6e},{},{}",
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
        .filter(|r| r.all.rel().is_finite() && r.all.rel() > 0.0)
        .collect();
    if pos.is_empty() {
        return Err(Error::Msg("nothing to plot".into()));
    }
    let hmin = pos.iter().map(|r| r.h).fold(f64::INFINITY, f64::min);
    let hmax = pos.iter().map(|r| r.h).fold(0.0, f64::max);
    let emin = pos
        .iter()
        .map(|r| r.all.rel())
        .fold(f64::INFINITY, f64::min);
    let emax = pos.iter().map(|r| r.all.rel()).fold(0.0, f64::max);
    let root = SVGBackend::new(path, (900, 650)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| plot_err(e.to_string()))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "Co-simulation error vs macro step (relative to peak, whole run)",
            ("sans-serif", 20),
        )
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(
            (hmin / 1.5..hmax * 1.5).log_scale(),
            (emin / 3.0..emax * 6.0).log_scale(),
        )
        .map_err(|e| plot_err(e.to_string()))?;
    chart
        .configure_mesh()
        .x_desc("macro step H (s)")
        .x_labels(6)
        .y_labels(10)
        .y_desc("max relative error")
        .x_label_formatter(&|x| format!("{x:.1e}"))
        .y_label_formatter(&|y| format!("{y:.0e}"))
        .draw()
        .map_err(|e| plot_err(e.to_string()))?;
    let mut schemes: Vec<String> = rows.iter().map(|r| r.scheme()).collect();
    schemes.dedup();
    for (i, s) in schemes.iter().enumerate() {
        let pts: Vec<(f64, f64)> = rows
            .iter()
            .filter(|r| &r.scheme() == s && r.all.rel() > 0.0)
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
            .filter(|r| r.extrapolation + 1 == k && r.h == hmax && r.all.rel() > 0.0)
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
