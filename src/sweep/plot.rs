//! The envelope figure (plotters SVG): deck acceleration and deflection against speed, per train.
//!
//! Per bridge two panels: max |a| with the EN limit line, max |w| (mm); one colour per train. The
//! resonance speeds v = f1 D / i (i = 1, 2, 3, …) of each train with a coach length D are marked
//! by short ticks along the top of the acceleration panel, labelled i, in the train's colour.

use std::path::Path;

use plotters::prelude::*;

use super::SweepOutcome;
use crate::error::{Error, Result};

/// Most bridges one figure draws (two panels each).
pub const MAX_PLOTTED_BRIDGES: usize = 8;

const COLORS: [RGBColor; 10] = [
    RGBColor(0, 90, 181),
    RGBColor(220, 50, 32),
    RGBColor(0, 140, 70),
    RGBColor(120, 60, 170),
    RGBColor(230, 140, 0),
    RGBColor(90, 90, 90),
    RGBColor(0, 170, 200),
    RGBColor(200, 0, 140),
    RGBColor(140, 110, 20),
    RGBColor(30, 30, 120),
];

/// Checks that a figure of `o`'s size can be drawn.
pub fn check(bridges: usize) -> Result<()> {
    if bridges > MAX_PLOTTED_BRIDGES {
        return Err(Error::param(
            "--plot",
            format!("draws at most {MAX_PLOTTED_BRIDGES} bridges, the sweep has {bridges}; plot a shorter list"),
        ));
    }
    Ok(())
}

/// Writes the envelope figure.
pub fn envelope(path: &Path, o: &SweepOutcome) -> Result<()> {
    let p = &o.plan;
    check(p.bridges.len())?;
    let err = |e: &dyn std::fmt::Display| Error::Msg(format!("plotting {}: {e}", path.display()));
    let h = 40 + 660 * p.bridges.len() as u32;
    let root = SVGBackend::new(path, (1000, h)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let root = root
        .titled(
            &format!(
                "vbi sweep: {} envelopes, {}",
                p.model_name(),
                p.method.describe()
            ),
            ("sans-serif", 20),
        )
        .map_err(|e| err(&e))?;
    let (plots, key) = root.split_horizontally(850);
    legend(&key, o).map_err(|e| err(&e))?;
    let areas = plots.split_evenly((2 * p.bridges.len(), 1));
    for b in 0..p.bridges.len() {
        panel(&areas[2 * b], o, b, true).map_err(|e| err(&e))?;
        panel(&areas[2 * b + 1], o, b, false).map_err(|e| err(&e))?;
    }
    root.present().map_err(|e| err(&e))?;
    Ok(())
}

type Area<'a> = DrawingArea<SVGBackend<'a>, plotters::coord::Shift>;

fn panel(
    area: &Area,
    o: &SweepOutcome,
    bridge: usize,
    accel: bool,
) -> std::result::Result<(), Box<dyn std::error::Error>> {
    let p = &o.plan;
    let ns = p.speeds_kmh.len();
    let nt = p.trains.len();
    let (v0, v1) = (p.speeds_kmh[0], p.speeds_kmh[ns - 1]);
    let (v0, v1) = if v1 > v0 {
        (v0, v1)
    } else {
        (v0 - 1.0, v1 + 1.0)
    };
    let value = |r: &super::SweepRecord| if accel { r.a_max } else { 1e3 * r.w_max };
    let base = bridge * nt * ns;
    let series: Vec<Vec<(f64, f64)>> = (0..nt)
        .map(|t| {
            o.records[base + t * ns..base + (t + 1) * ns]
                .iter()
                .map(|r| (r.v_kmh, value(r)))
                .collect()
        })
        .collect();
    let mut top = series.iter().flatten().map(|x| x.1).fold(0.0, f64::max);
    if accel {
        top = top.max(p.a_limit);
    }
    // Guarded like every other figure (crate::plot): a finite, non-degenerate range whatever
    // the data (all zero, NaN, 1e300), and labels with as many decimals as the ticks need.
    let (_, top) = crate::plot::axis_range(0.0, 1.12 * top, false);
    let y_decimals = crate::plot::ticks(0.0, top, 8).decimals;
    let b = &p.bridges[bridge];
    let title = if accel {
        format!("{}: max |a| at x = {} m", b.name, b.monitor)
    } else {
        format!(
            "{}: max |w| at x = {} m (positive downward)",
            b.name, b.monitor
        )
    };
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 16))
        .margin(10)
        .x_label_area_size(36)
        .y_label_area_size(60)
        .build_cartesian_2d(v0..v1, 0.0..top)?;
    chart
        .configure_mesh()
        .x_label_formatter(&|v| format!("{v:.0}"))
        .y_label_formatter(&|v| crate::plot::format_tick(*v, y_decimals))
        .x_desc("v [km/h]")
        .y_desc(if accel { "a_max [m/s²]" } else { "w_max [mm]" })
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    for (t, pts) in series.iter().enumerate() {
        let c = COLORS[t % COLORS.len()];
        chart.draw_series(LineSeries::new(pts.iter().copied(), c.stroke_width(2)))?;
    }
    if accel {
        let lim = p.a_limit;
        chart.draw_series(DashedLineSeries::new(
            vec![(v0, lim), (v1, lim)],
            8,
            5,
            RED.stroke_width(2),
        ))?;
        resonance_ticks(&mut chart, o, bridge, (v0, v1), top)?;
    }
    Ok(())
}

/// The key beside the panels: one line per train, the limit, what the ticks mean.
fn legend(area: &Area, o: &SweepOutcome) -> std::result::Result<(), Box<dyn std::error::Error>> {
    let p = &o.plan;
    let font = ("sans-serif", 13).into_font();
    let mut y = 70;
    for (t, tr) in p.trains.iter().enumerate() {
        let c = COLORS[t % COLORS.len()];
        area.draw(&PathElement::new(vec![(8, y), (34, y)], c.stroke_width(3)))?;
        area.draw(&Text::new(tr.name.clone(), (40, y - 7), font.clone()))?;
        y += 20;
    }
    y += 6;
    area.draw(&PathElement::new(
        vec![(8, y), (34, y)],
        RED.stroke_width(2),
    ))?;
    area.draw(&Text::new(
        format!("limit {} m/s²", p.a_limit),
        (40, y - 7),
        font.clone(),
    ))?;
    y += 30;
    let small = ("sans-serif", 11).into_font();
    for line in ["ticks i: resonance", "v = f1 D / i", "(D: coach length)"] {
        area.draw(&Text::new(line, (8, y), small.clone()))?;
        y += 15;
    }
    Ok(())
}

fn resonance_ticks<DB: DrawingBackend>(
    chart: &mut ChartContext<
        DB,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
    o: &SweepOutcome,
    bridge: usize,
    (v0, v1): (f64, f64),
    top: f64,
) -> std::result::Result<(), Box<dyn std::error::Error>>
where
    DB::ErrorType: 'static,
{
    let p = &o.plan;
    let f1 = p.bridges[bridge].params.omega(1) / (2.0 * std::f64::consts::PI);
    for (t, tr) in p.trains.iter().enumerate() {
        let Some(d) = tr.coach_length else { continue };
        let c = COLORS[t % COLORS.len()];
        for i in 1..=6 {
            let v = 3.6 * f1 * d / i as f64;
            if v < v0 || v > v1 {
                continue;
            }
            let y0 = top * (0.97 - 0.012 * t as f64);
            chart.draw_series(std::iter::once(PathElement::new(
                vec![(v, y0), (v, y0 - 0.05 * top)],
                c.stroke_width(2),
            )))?;
            chart.draw_series(std::iter::once(Text::new(
                format!("{i}"),
                (v, y0 - 0.05 * top),
                ("sans-serif", 10).into_font().color(&c),
            )))?;
        }
    }
    Ok(())
}
