//! SVG figures (plotters): stacked panels of time histories sharing one legend and a caption, with
//! fixed line styles, guarded axis ranges, our own ticks and paths decimated to the pixel scale.
//!
//! Everything that reaches the plotting library is checked first: every axis range is finite,
//! non-degenerate and of bounded magnitude, and the ticks are computed here (a bounded loop), so
//! no data — coarse, empty, NaN or huge — can make the library's own tick search run away.
//! A [`Figure`] is a title, a list of [`Panel`]s (each with its [`Scale`]) and caption lines; its
//! legend is the union of the series' labels, drawn once above the panels, outside the data.

use std::path::Path;

use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint, Ranged};
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::error::{Error, Result};

/// How a series is drawn: colour, stroke width (px) and dash pattern (on, off in px; None = solid).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Style {
    pub color: RGBColor,
    pub width: u32,
    pub dash: Option<(u32, u32)>,
}

/// One curve.
#[derive(Clone, Debug)]
pub struct Series {
    pub label: String,
    pub style: Style,
    pub points: Vec<(f64, f64)>,
}

/// The vertical axis of a panel.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scale {
    /// Values grow upward.
    Linear,
    /// Values grow downward (displacements positive downward, drawn as in the seed's figures).
    Down,
    /// log10 of |value|, decades labelled as powers of ten.
    Log10,
}

/// One panel: several curves sharing axes; `x_range` zooms (None = all data).
#[derive(Clone, Debug)]
pub struct Panel {
    pub title: String,
    pub y_label: String,
    pub scale: Scale,
    pub x_range: Option<(f64, f64)>,
    pub series: Vec<Series>,
}

/// A figure: title, panels one above the other with a common x label, caption lines below.
#[derive(Clone, Debug)]
pub struct Figure {
    pub title: String,
    pub x_label: String,
    pub panels: Vec<Panel>,
    pub caption: Vec<String>,
}

/// Width of every figure (px).
pub const WIDTH: u32 = 960;
/// The figure is drawn at SCALE times its size and shown at its size (the SVG's viewBox): the
/// library rounds coordinates to whole units, which are then a quarter of a pixel.
const SCALE: u32 = 4;

/// `v` display pixels in drawing units.
const fn s(v: u32) -> u32 {
    v * SCALE
}

/// `v` display pixels in drawing units, signed.
const fn si(v: i32) -> i32 {
    v * SCALE as i32
}
const PANEL_HEIGHT: u32 = 290;
const TITLE_HEIGHT: u32 = 40;
const LEGEND_ROW: u32 = 22;
const CAPTION_ROW: u32 = 18;
/// Largest |value| an axis accepts; beyond it the data are not a response one can read.
pub const MAX_MAGNITUDE: f64 = 1e100;
/// Path decimation tolerance (px): no kept path is farther than this from the full one.
pub const TOLERANCE_PX: f64 = 0.25;
/// Most tick labels on an axis.
const MAX_TICKS: usize = 11;

/// Writes `fig` as an SVG file.
pub fn write_svg(path: &Path, fig: &Figure) -> Result<()> {
    if fig.panels.is_empty() {
        return Err(Error::Msg("nothing to plot".into()));
    }
    let legend = legend_entries(fig);
    let legend_layout = LegendLayout::new(&legend);
    let legend_h = legend_layout.height();
    let caption_h = CAPTION_ROW * fig.caption.len() as u32 + 12;
    let h = TITLE_HEIGHT + legend_h + PANEL_HEIGHT * fig.panels.len() as u32 + caption_h;
    let err = |e: &dyn std::fmt::Display| Error::Msg(format!("plotting {}: {e}", path.display()));
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (s(WIDTH), s(h))).into_drawing_area();
        draw_figure(&root, fig, &legend, &legend_layout).map_err(|e| err(&e))?;
        root.present().map_err(|e| err(&e))?;
    }
    let big = format!("width=\"{}\" height=\"{}\"", s(WIDTH), s(h));
    let svg = svg.replacen(&big, &format!("width=\"{WIDTH}\" height=\"{h}\""), 1);
    std::fs::write(path, svg).map_err(|e| Error::io(format!("cannot write {}", path.display()), e))
}

/// Title, legend, panels and caption on `root`.
fn draw_figure<'a>(
    root: &Area<'a>,
    fig: &Figure,
    legend: &[(String, Style)],
    legend_layout: &LegendLayout,
) -> DrawResult<'a> {
    root.fill(&WHITE)?;
    let (top, rest) = root.split_vertically(s(TITLE_HEIGHT + legend_layout.height()));
    let (body, bottom) = rest.split_vertically(s(PANEL_HEIGHT * fig.panels.len() as u32));
    let font = |size: u32| ("sans-serif", s(size)).into_font().color(&BLACK);
    let title_pos = Pos::new(HPos::Center, VPos::Center);
    top.draw(&Text::new(
        fig.title.as_str(),
        (si(WIDTH as i32 / 2), si(20)),
        font(20).pos(title_pos),
    ))?;
    legend_layout.draw(&top, legend, si(TITLE_HEIGHT as i32))?;
    for (panel, area) in fig
        .panels
        .iter()
        .zip(body.split_evenly((fig.panels.len(), 1)).iter())
    {
        draw_panel(area, panel, &fig.x_label)?;
    }
    for (i, line) in fig.caption.iter().enumerate() {
        let y = 4 + (i as u32 * CAPTION_ROW) as i32;
        bottom.draw(&Text::new(line.as_str(), (si(16), si(y)), font(13)))?;
    }
    Ok(())
}

type Area<'a> = DrawingArea<SVGBackend<'a>, plotters::coord::Shift>;
type DrawResult<'a> =
    std::result::Result<(), DrawingAreaErrorKind<<SVGBackend<'a> as DrawingBackend>::ErrorType>>;

/// The legend: each label once, in the order of first appearance, with its style.
fn legend_entries(fig: &Figure) -> Vec<(String, Style)> {
    let mut out: Vec<(String, Style)> = Vec::new();
    for s in fig.panels.iter().flat_map(|p| &p.series) {
        if !out.iter().any(|(l, _)| *l == s.label) {
            out.push((s.label.clone(), s.style));
        }
    }
    out
}

/// Legend entries in columns across the figure's width.
struct LegendLayout {
    columns: usize,
    rows: usize,
    col_width: u32,
}

impl LegendLayout {
    fn new(entries: &[(String, Style)]) -> Self {
        let chars = entries
            .iter()
            .map(|(l, _)| l.chars().count())
            .max()
            .unwrap_or(0) as u32;
        let col_width = 46 + chars * 7;
        let columns = ((WIDTH - 80) / col_width.max(1)).clamp(1, entries.len().max(1) as u32);
        let rows = entries.len().div_ceil(columns as usize);
        LegendLayout {
            columns: columns as usize,
            rows,
            col_width,
        }
    }
    fn height(&self) -> u32 {
        LEGEND_ROW * self.rows as u32 + if self.rows > 0 { 8 } else { 0 }
    }
    fn draw<'a>(&self, area: &Area<'a>, entries: &[(String, Style)], y0: i32) -> DrawResult<'a> {
        let total = self.col_width * self.columns as u32;
        let x0 = (WIDTH.saturating_sub(total) / 2) as i32;
        for (k, (label, style)) in entries.iter().enumerate() {
            let (r, c) = (k / self.columns, k % self.columns);
            let x = x0 + (c as u32 * self.col_width) as i32;
            let y = (r as u32 * LEGEND_ROW) as i32 + LEGEND_ROW as i32 / 2;
            let (x, y) = (si(x), y0 + si(y));
            draw_path(area, vec![(x, y), (x + si(34), y)], style)?;
            area.draw(&Text::new(
                label.as_str(),
                (x + si(40), y),
                ("sans-serif", s(13))
                    .into_font()
                    .color(&BLACK)
                    .pos(Pos::new(HPos::Left, VPos::Center)),
            ))?;
        }
        Ok(())
    }
}

/// Draws a path in `style` (dashed where the style says so) in the area's coordinates.
fn draw_path<'a, C>(
    area: &DrawingArea<SVGBackend<'a>, C>,
    pts: Vec<C::From>,
    style: &Style,
) -> DrawResult<'a>
where
    C: CoordTranslate,
    C::From: Clone + 'static,
{
    let shape = ShapeStyle {
        color: style.color.to_rgba(),
        filled: false,
        stroke_width: s(style.width),
    };
    match style.dash {
        None => area.draw(&PathElement::new(pts, shape)),
        Some((on, off)) => area.draw(&DashedPathElement::new(pts, s(on), s(off), shape)),
    }
}

/// One panel: guarded ranges, own ticks, clipped and decimated paths.
fn draw_panel<'a>(area: &Area<'a>, panel: &Panel, x_label: &str) -> DrawResult<'a> {
    let pieces: Vec<(Style, Vec<Line>)> = panel
        .series
        .iter()
        .map(|s| (s.style, prepared(s, panel)))
        .collect();
    let ((x0, x1), (y0, y1)) = panel_ranges(panel, &pieces);
    let xt = ticks(x0, x1, MAX_TICKS);
    let yt = if panel.scale == Scale::Log10 {
        decade_ticks(y0, y1)
    } else {
        ticks(y0, y1, MAX_TICKS)
    };
    let y_range = if panel.scale == Scale::Down {
        y1..y0
    } else {
        y0..y1
    };
    let mut chart = ChartBuilder::on(area)
        .caption(panel.title.as_str(), ("sans-serif", s(16)))
        .margin_left(s(12))
        .margin_right(s(24))
        .margin_top(s(4))
        .margin_bottom(s(4))
        .x_label_area_size(s(40))
        .y_label_area_size(s(72))
        .build_cartesian_2d(Axis::new(x0..x1, &xt), Axis::new(y_range, &yt))?;
    let log = panel.scale == Scale::Log10;
    let xf = |v: &f64| format_tick(*v, xt.decimals);
    let yf = |v: &f64| {
        if log {
            power_of_ten(*v)
        } else {
            format_tick(*v, yt.decimals)
        }
    };
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(panel.y_label.as_str())
        .x_label_formatter(&xf)
        .y_label_formatter(&yf)
        .bold_line_style(RGBColor(228, 228, 228).stroke_width(s(1)))
        .light_line_style(TRANSPARENT)
        .axis_style(BLACK.stroke_width(s(1)))
        .set_all_tick_mark_size(s(4))
        .label_style(("sans-serif", s(13)))
        .axis_desc_style(("sans-serif", s(14)))
        .draw()?;
    let (w, h) = chart.plotting_area().dim_in_pixel();
    let to_px = |p: (f64, f64)| {
        let fx = (p.0 - x0) / (x1 - x0);
        let fy = (p.1 - y0) / (y1 - y0);
        (fx * w as f64, fy * h as f64)
    };
    let plot = chart.plotting_area();
    for (style, paths) in &pieces {
        for path in paths {
            let kept: Vec<(f64, f64)> = decimate(path, to_px, TOLERANCE_PX * SCALE as f64)
                .into_iter()
                .map(|(x, y)| (x, y.clamp(y0, y1)))
                .collect();
            draw_path(plot, kept, style)?;
        }
    }
    Ok(())
}

/// A path in data coordinates.
type Line = Vec<(f64, f64)>;

/// The x and y ranges of a panel from its prepared pieces (y in log10 for a log panel, widened
/// to whole decades), every one guarded by [`axis_range`].
fn panel_ranges(panel: &Panel, pieces: &[(Style, Vec<Line>)]) -> ((f64, f64), (f64, f64)) {
    let all = || pieces.iter().flat_map(|(_, p)| p.iter().flatten());
    let min_max = |f: fn(&(f64, f64)) -> f64| {
        all()
            .map(f)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(v), b.max(v))
            })
    };
    let x = match panel.x_range {
        Some((a, b)) => axis_range(a, b, false),
        None => {
            let (a, b) = min_max(|p| p.0);
            axis_range(a, b, false)
        }
    };
    let (a, b) = min_max(|p| p.1);
    let y = if panel.scale == Scale::Log10 {
        let (a, b) = axis_range(a, b, false);
        (a.floor(), b.ceil().max(a.floor() + 1.0))
    } else {
        axis_range(a, b, true)
    };
    (x, y)
}

/// A linear axis over a checked range (reversed when `range.start > range.end`) whose ticks are
/// ours: plotters' own tick search never runs.
#[derive(Clone)]
struct Axis {
    from: f64,
    to: f64,
    ticks: Vec<f64>,
}

impl Axis {
    fn new(range: std::ops::Range<f64>, ticks: &Ticks) -> Self {
        Axis {
            from: range.start,
            to: range.end,
            ticks: ticks.values.clone(),
        }
    }
}

impl Ranged for Axis {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;
    fn map(&self, v: &f64, limit: (i32, i32)) -> i32 {
        let f = ((v - self.from) / (self.to - self.from)).clamp(-1.0, 2.0);
        let f = if f.is_finite() { f } else { 0.5 };
        limit.0 + (f * (limit.1 - limit.0) as f64).round() as i32
    }
    fn key_points<H: KeyPointHint>(&self, hint: H) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            Vec::new()
        } else {
            self.ticks.clone()
        }
    }
    fn range(&self) -> std::ops::Range<f64> {
        self.from..self.to
    }
}

/// The series as drawable pieces: in the panel's x window (interpolated at its ends), split at
/// non-finite values, mapped to the panel's scale (Log10: log10 |y|, floored).
fn prepared(s: &Series, panel: &Panel) -> Vec<Line> {
    let pieces = match panel.x_range {
        Some((a, b)) => clip_x(&s.points, a, b),
        None => finite_pieces(&s.points),
    };
    match panel.scale {
        Scale::Log10 => {
            let floor = log_floor(panel);
            pieces
                .into_iter()
                .map(|p| {
                    p.into_iter()
                        .map(|(x, y)| (x, y.abs().max(floor).log10()))
                        .collect()
                })
                .collect()
        }
        _ => pieces,
    }
}

/// The smallest value a log panel shows: 1e-6 of its largest |y| (zeros sit on it).
fn log_floor(panel: &Panel) -> f64 {
    let top = panel
        .series
        .iter()
        .flat_map(|s| &s.points)
        .filter(|p| p.1.is_finite() && in_window(panel.x_range, p.0))
        .fold(0.0_f64, |m, p| m.max(p.1.abs()))
        .min(MAX_MAGNITUDE);
    if top > 0.0 {
        (top * 1e-6).max(f64::MIN_POSITIVE)
    } else {
        1e-12
    }
}

fn in_window(w: Option<(f64, f64)>, x: f64) -> bool {
    w.is_none_or(|(a, b)| x >= a && x <= b)
}

/// Splits a path at points with a non-finite coordinate.
pub fn finite_pieces(points: &[(f64, f64)]) -> Vec<Vec<(f64, f64)>> {
    let mut out: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut cur = Vec::new();
    for &(x, y) in points {
        if x.is_finite() && y.is_finite() && x.abs() <= MAX_MAGNITUDE && y.abs() <= MAX_MAGNITUDE {
            cur.push((x, y));
        } else if !cur.is_empty() {
            out.push(std::mem::take(&mut cur));
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

/// The part of a path (x increasing) inside a ≤ x ≤ b, with points interpolated where it crosses
/// a and b: a zoom into a coarse series still shows the line through the window.
pub fn clip_x(points: &[(f64, f64)], a: f64, b: f64) -> Vec<Vec<(f64, f64)>> {
    let mut out = Vec::new();
    for piece in finite_pieces(points) {
        let mut cur = Vec::new();
        for (i, &p) in piece.iter().enumerate() {
            if let Some(&q) = i.checked_sub(1).and_then(|j| piece.get(j)) {
                for edge in [a, b] {
                    let crosses = (q.0 < edge && p.0 > edge) || (q.0 > edge && p.0 < edge);
                    if crosses {
                        let f = (edge - q.0) / (p.0 - q.0);
                        cur.push((edge, q.1 + f * (p.1 - q.1)));
                    }
                }
            }
            if p.0 >= a && p.0 <= b {
                cur.push(p);
            }
        }
        cur.sort_by(|u, v| u.0.total_cmp(&v.0));
        if !cur.is_empty() {
            out.push(cur);
        }
    }
    out
}

/// An axis range from the data's min and max: finite, of bounded magnitude, not degenerate
/// (a single value or no data gets a range around it), padded by 5 % when `pad`.
pub fn axis_range(lo: f64, hi: f64, pad: bool) -> (f64, f64) {
    let clamp = |v: f64| v.clamp(-MAX_MAGNITUDE, MAX_MAGNITUDE);
    let (lo, hi) = match (lo.is_finite(), hi.is_finite()) {
        (true, true) if lo <= hi => (clamp(lo), clamp(hi)),
        (true, true) => (clamp(hi), clamp(lo)),
        (true, false) => (clamp(lo), clamp(lo)),
        (false, true) => (clamp(hi), clamp(hi)),
        (false, false) => (0.0, 0.0),
    };
    let scale = lo.abs().max(hi.abs());
    let min_span = (scale * 1e-9).max(1e-12);
    let (lo, hi) = if hi - lo < min_span {
        let half = (scale * 0.05)
            .max(min_span)
            .max(if scale == 0.0 { 1.0 } else { 0.0 });
        let c = 0.5 * (lo + hi);
        (c - half, c + half)
    } else {
        (lo, hi)
    };
    if pad {
        let p = 0.05 * (hi - lo);
        (lo - p, hi + p)
    } else {
        (lo, hi)
    }
}

/// Tick values of an axis and the decimals that label them.
#[derive(Clone, Debug, PartialEq)]
pub struct Ticks {
    pub values: Vec<f64>,
    pub decimals: usize,
}

/// At most `max_n` ticks at a step of 1, 2 or 5 × 10^k inside [lo, hi] (from [`axis_range`]).
pub fn ticks(lo: f64, hi: f64, max_n: usize) -> Ticks {
    let (lo, hi) = axis_range(lo, hi, false);
    let max_n = max_n.max(2);
    let raw = (hi - lo) / (max_n - 1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| (hi - lo) / s <= (max_n - 1) as f64 + 1e-9)
        .unwrap_or(10.0 * mag);
    let first = (lo / step).ceil();
    let values: Vec<f64> = (0..=max_n)
        .map(|i| (first + i as f64) * step)
        .take_while(|v| *v <= hi + 1e-9 * step)
        .collect();
    let decimals = (-(step.log10() + 1e-9).floor()).max(0.0) as usize;
    Ticks { values, decimals }
}

/// Integer decades of a log10 axis (every second or more when there are many).
fn decade_ticks(lo: f64, hi: f64) -> Ticks {
    let (lo, hi) = (lo.ceil(), hi.floor());
    let n = (hi - lo).max(0.0);
    let step = (n / 8.0).ceil().max(1.0);
    let values = (0..=9)
        .map(|i| lo + i as f64 * step)
        .take_while(|v| *v <= hi)
        .collect();
    Ticks {
        values,
        decimals: 0,
    }
}

/// A tick label with `decimals` decimals; never "-0" or "-0.0".
pub fn format_tick(v: f64, decimals: usize) -> String {
    let s = format!("{v:.decimals$}");
    match s.strip_prefix('-') {
        Some(rest) if rest.chars().all(|c| c == '0' || c == '.') => rest.to_string(),
        _ => s,
    }
}

/// "10⁻⁶" for a log10 value of -6.
pub fn power_of_ten(e: f64) -> String {
    const SUP: [char; 10] = ['⁰', '¹', '²', '³', '⁴', '⁵', '⁶', '⁷', '⁸', '⁹'];
    let k = e.round() as i64;
    let mut s = String::from("10");
    if k < 0 {
        s.push('⁻');
    }
    for d in k.unsigned_abs().to_string().bytes() {
        s.push(SUP[(d - b'0') as usize]);
    }
    s
}

/// The points of a path that matter at the pixel scale: per column `tol` wide its first, last,
/// lowest and highest point (what a rasterised line touches), then Ramer–Douglas–Peucker with
/// tolerance `tol`. `to_px` maps a point to drawing units. Linear in the path length before the RDP
/// pass, which then sees at most a few thousand points.
pub fn decimate(
    path: &[(f64, f64)],
    to_px: impl Fn((f64, f64)) -> (f64, f64),
    tol: f64,
) -> Vec<(f64, f64)> {
    if path.len() <= 2 {
        return path.to_vec();
    }
    let px: Vec<(f64, f64)> = path.iter().map(|&p| to_px(p)).collect();
    let cols = column_extremes(&px, tol);
    let sub: Vec<(f64, f64)> = cols.iter().map(|&i| px[i]).collect();
    let keep = rdp(&sub, tol);
    keep.into_iter().map(|k| path[cols[k]]).collect()
}

/// Indices of the first, lowest, highest and last point of each column `width` wide, in order.
fn column_extremes(px: &[(f64, f64)], width: f64) -> Vec<usize> {
    let col = |i: usize| (px[i].0 / width).floor() as i64;
    let mut out = Vec::with_capacity(px.len().min(16 * 1024));
    let mut start = 0;
    while start < px.len() {
        let c = col(start);
        let mut end = start;
        let (mut lo, mut hi) = (start, start);
        while end + 1 < px.len() && col(end + 1) == c {
            end += 1;
            if px[end].1 < px[lo].1 {
                lo = end;
            }
            if px[end].1 > px[hi].1 {
                hi = end;
            }
        }
        let mut group = [start, lo, hi, end];
        group.sort_unstable();
        for i in group {
            if out.last() != Some(&i) {
                out.push(i);
            }
        }
        start = end + 1;
    }
    out
}

/// Ramer–Douglas–Peucker (iterative): indices of the points kept at tolerance `tol`.
fn rdp(px: &[(f64, f64)], tol: f64) -> Vec<usize> {
    let n = px.len();
    if n <= 2 {
        return (0..n).collect();
    }
    let mut keep = vec![false; n];
    keep[0] = true;
    keep[n - 1] = true;
    let mut stack = vec![(0usize, n - 1)];
    while let Some((a, b)) = stack.pop() {
        let (pa, pb) = (px[a], px[b]);
        let (dx, dy) = (pb.0 - pa.0, pb.1 - pa.1);
        let len = dx.hypot(dy);
        let dist = |p: (f64, f64)| {
            if len == 0.0 {
                (p.0 - pa.0).hypot(p.1 - pa.1)
            } else {
                ((p.0 - pa.0) * dy - (p.1 - pa.1) * dx).abs() / len
            }
        };
        let far = (a + 1..b)
            .map(|i| (i, dist(px[i])))
            .max_by(|u, v| u.1.total_cmp(&v.1));
        if let Some((i, d)) = far {
            if d > tol {
                keep[i] = true;
                stack.push((a, i));
                stack.push((i, b));
            }
        }
    }
    (0..n).filter(|&i| keep[i]).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn axis_ranges_are_finite_and_not_degenerate() {
        for (lo, hi) in [
            (f64::INFINITY, f64::NEG_INFINITY),
            (f64::NAN, f64::NAN),
            (0.0, 0.0),
            (5.0, 5.0),
            (-1e300, 1e300),
            (1e-300, 2e-300),
            (3.0, 1.0),
            (1.0, f64::NAN),
        ] {
            let (a, b) = axis_range(lo, hi, true);
            assert!(
                a.is_finite() && b.is_finite() && b > a,
                "{lo} {hi} -> {a} {b}"
            );
            let t = ticks(a, b, 9);
            assert!(
                !t.values.is_empty() && t.values.len() <= 10,
                "{a} {b}: {t:?}"
            );
        }
    }

    #[test]
    fn ticks_are_round_and_labels_have_no_minus_zero() {
        let t = ticks(-0.31, 7.4, 9);
        assert_eq!(t.values.first().copied(), Some(0.0));
        assert_eq!(t.decimals, 0);
        let t = ticks(0.1, 0.5, 11);
        assert_eq!(t.decimals, 2);
        assert_eq!(format_tick(-0.0, 1), "0.0");
        assert_eq!(format_tick(-1e-17, 2), "0.00");
        assert_eq!(format_tick(-0.5, 1), "-0.5");
        assert_eq!(power_of_ten(-6.0), "10⁻⁶");
        assert_eq!(power_of_ten(2.0), "10²");
    }

    /// Data that once sent the plotting library's tick search into an endless loop (a zoom window
    /// between two samples gave an infinite y range), and its whole class: every figure is written.
    #[test]
    fn degenerate_data_still_makes_a_figure() {
        let dir = tempfile::tempdir().unwrap();
        let style = Style {
            color: RGBColor(0, 0, 0),
            width: 2,
            dash: Some((4, 4)),
        };
        let cases: Vec<Vec<(f64, f64)>> = vec![
            vec![],
            vec![(0.0, 1.0)],
            vec![(0.0, 0.0), (1.0, 0.0)],
            vec![(0.0, f64::NAN), (1.0, f64::INFINITY)],
            vec![(0.0, -1e300), (1.0, 1e300)],
            vec![(0.0, 1e-300), (1.0, 2e-300)],
            vec![(0.0, 0.0), (0.89, 1.0), (1.78, -1.0)],
            vec![(f64::NAN, 1.0), (2.0, 3.0), (1e300, 2.0)],
        ];
        for (k, points) in cases.into_iter().enumerate() {
            for scale in [Scale::Linear, Scale::Down, Scale::Log10] {
                for x_range in [
                    None,
                    Some((0.1, 0.5)),
                    Some((5.0, 5.0)),
                    Some((f64::NAN, 1.0)),
                ] {
                    let fig = Figure {
                        title: format!("case {k}"),
                        x_label: "t [s]".into(),
                        panels: vec![Panel {
                            title: "p".into(),
                            y_label: "y".into(),
                            scale,
                            x_range,
                            series: vec![Series {
                                label: "s".into(),
                                style,
                                points: points.clone(),
                            }],
                        }],
                        caption: vec!["c".into()],
                    };
                    let path = dir.path().join(format!("{k}.svg"));
                    write_svg(&path, &fig)
                        .unwrap_or_else(|e| panic!("{k} {scale:?} {x_range:?}: {e}"));
                    let text = std::fs::read_to_string(&path).unwrap();
                    assert!(text.starts_with("<svg width=\"960\""), "{}", &text[..80]);
                }
            }
        }
    }

    #[test]
    fn clipping_interpolates_at_the_window_ends() {
        let pts = [(0.0, 0.0), (1.0, 10.0), (2.0, 20.0)];
        let c = clip_x(&pts, 0.25, 0.75);
        assert_eq!(c, vec![vec![(0.25, 2.5), (0.75, 7.5)]]);
        let c = clip_x(&[(0.0, 1.0), (f64::NAN, 2.0), (2.0, 3.0)], -1.0, 3.0);
        assert_eq!(c.len(), 2);
    }

    #[test]
    fn decimation_keeps_a_line_close_and_short() {
        let n = 20_001;
        let path: Vec<(f64, f64)> = (0..n)
            .map(|i| {
                let t = i as f64 / (n - 1) as f64;
                (t, (20.0 * t).sin())
            })
            .collect();
        let to_px = |p: (f64, f64)| (p.0 * 900.0, (p.1 + 1.0) * 130.0);
        let kept = decimate(&path, to_px, TOLERANCE_PX);
        assert!(kept.len() < 600, "{} points kept", kept.len());
        assert_eq!(kept.first(), path.first());
        assert_eq!(kept.last(), path.last());
        // Every original point lies within the tolerance (+ the column width) of the kept path.
        let kp: Vec<(f64, f64)> = kept.iter().map(|&p| to_px(p)).collect();
        for &p in &path {
            let q = to_px(p);
            let j = kp.partition_point(|k| k.0 < q.0).clamp(1, kp.len() - 1);
            let (a, b) = (kp[j - 1], kp[j]);
            let f = if b.0 > a.0 {
                (q.0 - a.0) / (b.0 - a.0)
            } else {
                0.0
            };
            let y = a.1 + f.clamp(0.0, 1.0) * (b.1 - a.1);
            assert!((y - q.1).abs() < 1.0, "{q:?}: {y}");
        }
    }
}
