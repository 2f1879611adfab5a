//! The figures of `vbi demo`, `vbi simulate --plot` and `vbi cosim --plot`: one style per method
//! in every panel, displacements drawn downward, and a difference panel where curves coincide.
//!
//! Styles are fixed by what produced a curve ([`run_style`], [`cosim_style`]): the modal RK45
//! solution of the sprung mass (the reference of every comparison) is a solid black line; other
//! solvers of the same model are dashed lines in their own colour on top of it, so that a curve
//! lying on the reference still shows; other models (FE beam, moving force) are solid lines.

use crate::master::Algorithm;
use crate::plot::Figure;
use crate::plot::{Panel, Scale, Series, Style};
use crate::scenario::Scenario;
use crate::simulate::{BridgeKind, Method, SimOptions, TimeSeries, VehicleKind};
use plotters::style::RGBColor;

/// The caption line every figure with displacement axes carries.
pub const SIGN_CONVENTION: &str =
    "Displacements are positive downward: their axes point down, as in the seed's figures.";

const fn style(rgb: (u8, u8, u8), width: u32, dash: Option<(u32, u32)>) -> Style {
    Style {
        color: RGBColor(rgb.0, rgb.1, rgb.2),
        width,
        dash,
    }
}

// Okabe–Ito colours (distinguishable with the common colour-vision deficiencies).
/// The reference: modal bridge, sprung mass, RK45.
pub const REFERENCE: Style = style((0, 0, 0), 2, None);
const NEWMARK: Style = style((213, 94, 0), 2, Some((10, 6)));
const RK4: Style = style((204, 121, 167), 2, Some((10, 6)));
const FE: Style = style((150, 60, 150), 2, None);
const FORCE: Style = style((230, 159, 0), 2, None);
const FORCE_FE: Style = style((86, 180, 233), 2, None);
const RAILCAR: Style = style((0, 114, 178), 2, None);
const RAILCAR_FE: Style = style((0, 158, 115), 2, None);
const JACOBI: Style = style((0, 114, 178), 2, Some((4, 4)));
const GAUSS_SEIDEL: Style = style((0, 158, 115), 2, Some((2, 4)));

/// The style of a monolithic run (what the legend of every figure shows for it).
pub fn run_style(kind: VehicleKind, bridge: &BridgeKind, method: Method) -> Style {
    match (kind, bridge, method) {
        (VehicleKind::Oscillator, BridgeKind::Modal, Method::Rk45) => REFERENCE,
        (VehicleKind::Oscillator, BridgeKind::Modal, Method::Newmark) => NEWMARK,
        (VehicleKind::Oscillator, BridgeKind::Modal, Method::Rk4) => RK4,
        (VehicleKind::Oscillator, BridgeKind::Fe(_), _) => FE,
        (VehicleKind::Force, BridgeKind::Modal, _) => FORCE,
        (VehicleKind::Force, BridgeKind::Fe(_), _) => FORCE_FE,
        (VehicleKind::RailCar, BridgeKind::Modal, _) => RAILCAR,
        (VehicleKind::RailCar, BridgeKind::Fe(_), _) => RAILCAR_FE,
    }
}

/// The style of a co-simulation by `algorithm` (any extrapolation order and macro step).
pub fn cosim_style(algorithm: Algorithm) -> Style {
    match algorithm {
        Algorithm::Jacobi => JACOBI,
        Algorithm::GaussSeidel => GAUSS_SEIDEL,
    }
}

/// The method as a reader names it.
pub fn method_name(m: Method) -> &'static str {
    match m {
        Method::Rk45 => "RK45 (Dormand–Prince)",
        Method::Rk4 => "RK4",
        Method::Newmark => "Newmark-β",
    }
}

/// The vehicle model as a reader names it.
pub fn vehicle_name(k: VehicleKind) -> &'static str {
    match k {
        VehicleKind::Oscillator => "sprung mass",
        VehicleKind::Force => "moving force",
        VehicleKind::RailCar => "RailCar",
    }
}

/// The bridge model: "1 mode" / "N modes" / "FE beam, N elements".
pub fn bridge_name(b: &BridgeKind, n_modes: usize) -> String {
    match b {
        BridgeKind::Modal if n_modes == 1 => "modal beam, 1 mode".into(),
        BridgeKind::Modal => format!("modal beam, {n_modes} modes"),
        BridgeKind::Fe(o) => format!("FE beam, {} elements", o.elements),
    }
}

/// A curve of a time series: `f(row)` in mm against t.
pub fn curve(
    label: &str,
    style: Style,
    ts: &TimeSeries,
    f: impl Fn(&crate::physics::Outputs) -> f64,
) -> Series {
    Series {
        label: label.into(),
        style,
        points: ts.rows.iter().map(|r| (r.t, f(r) * 1e3)).collect(),
    }
}

/// The size of a − b of `f` in mm over the times where both have a row (same output grid): its
/// RMS over a moving window of `window` s ([`moving_rms`]). Over one period of the dominant mode
/// it hides the zero crossings of an oscillating difference and follows its growth and decay.
pub fn difference(
    label: &str,
    style: Style,
    a: &TimeSeries,
    b: &TimeSeries,
    window: f64,
    f: impl Fn(&crate::physics::Outputs) -> f64,
) -> Series {
    let raw: Vec<(f64, f64)> = a
        .rows
        .iter()
        .zip(&b.rows)
        .filter(|(x, y)| (x.t - y.t).abs() <= 1e-9 * (1.0 + x.t.abs()))
        .map(|(x, y)| (x.t, (f(x) - f(y)) * 1e3))
        .collect();
    Series {
        label: label.into(),
        style,
        points: moving_rms(&raw, window),
    }
}

/// √(mean of y²) over the samples with x in [x_i − w/2, x_i + w/2] (x increasing; the window is
/// cut at the ends), in linear time from prefix sums. A non-finite y poisons its windows (NaN).
pub fn moving_rms(points: &[(f64, f64)], window: f64) -> Vec<(f64, f64)> {
    let half = if window.is_finite() {
        0.5 * window.max(0.0)
    } else {
        0.0
    };
    let mut sum = Vec::with_capacity(points.len() + 1);
    sum.push(0.0_f64);
    for p in points {
        sum.push(sum[sum.len() - 1] + p.1 * p.1);
    }
    let (mut lo, mut hi) = (0, 0);
    points
        .iter()
        .map(|&(x, _)| {
            while lo < points.len() && points[lo].0 < x - half {
                lo += 1;
            }
            while hi < points.len() && points[hi].0 <= x + half {
                hi += 1;
            }
            let n = (hi - lo).max(1) as f64;
            (x, ((sum[hi] - sum[lo]).max(0.0) / n).sqrt())
        })
        .collect()
}

/// The window of the difference panels: one period of the bridge's first mode.
pub fn first_period(sc: &Scenario) -> f64 {
    2.0 * std::f64::consts::PI / sc.bridge.omega(1)
}

/// A panel of midspan deflection (downward).
pub fn w_panel(title: &str, series: Vec<Series>, x_range: Option<(f64, f64)>) -> Panel {
    Panel {
        title: title.into(),
        y_label: "w(L/2, t) [mm]".into(),
        scale: Scale::Down,
        x_range,
        series,
    }
}

/// A panel of vehicle body displacement (downward).
pub fn u_panel(title: &str, series: Vec<Series>) -> Panel {
    Panel {
        title: title.into(),
        y_label: "u(t) [mm]".into(),
        scale: Scale::Down,
        x_range: None,
        series,
    }
}

/// A panel of differences Δw as their moving RMS (log scale) over windows of `window` s.
pub fn difference_panel(title: &str, window: f64, series: Vec<Series>) -> Panel {
    Panel {
        title: format!("{title}: moving RMS of Δw over one period of mode 1, {window:.3} s"),
        y_label: "RMS Δw(L/2, t) [mm], log".into(),
        scale: Scale::Log10,
        x_range: None,
        series,
    }
}

/// The figure of one monolithic run (`vbi simulate --plot`): w_mid, and u for the sprung mass.
pub fn run_figure(sc: &Scenario, kind: VehicleKind, opts: &SimOptions, ts: &TimeSeries) -> Figure {
    let bridge = bridge_name(&opts.bridge, sc.bridge.n_modes);
    let label = format!("{}, dt = {} s", method_name(opts.method), opts.dt);
    let style = run_style(kind, &opts.bridge, opts.method);
    let mut panels = vec![w_panel(
        "(a) midspan deflection of the bridge",
        vec![curve(&label, style, ts, |r| r.w_mid)],
        None,
    )];
    if kind == VehicleKind::Oscillator {
        panels.push(u_panel(
            "(b) vehicle body displacement",
            vec![curve(&label, style, ts, |r| r.u)],
        ));
    }
    Figure {
        title: format!("{} km/h, {bridge}, {}", sc.speed_kmh, vehicle_name(kind)),
        x_label: "t [s]".into(),
        panels,
        caption: vec![SIGN_CONVENTION.into()],
    }
}

/// The figure of one co-simulation (`vbi cosim --plot`): w_mid and u of the co-simulation and,
/// when it was compared, of the monolithic reference, with the envelope of their difference.
pub fn cosim_figure(
    sc: &Scenario,
    kind: VehicleKind,
    bridge: &BridgeKind,
    scheme: (Algorithm, usize, f64),
    ts: &TimeSeries,
    reference: Option<&TimeSeries>,
) -> Figure {
    let (algorithm, p, h) = scheme;
    let label = format!(
        "co-simulation, {}, p = {p}, H = {} ms",
        algorithm.name(),
        crate::plot::format_tick(h * 1e3, 4)
            .trim_end_matches('0')
            .trim_end_matches('.')
    );
    let style = cosim_style(algorithm);
    let ref_label = match bridge {
        BridgeKind::Modal => "monolithic RK45 (reference)",
        BridgeKind::Fe(_) => "monolithic Newmark-β (reference)",
    };
    let ref_style = run_style(kind, bridge, Method::Rk45);
    let with = |f: fn(&crate::physics::Outputs) -> f64| {
        let mut v: Vec<Series> = reference
            .map(|r| curve(ref_label, ref_style, r, f))
            .into_iter()
            .collect();
        v.push(curve(&label, style, ts, f));
        v
    };
    let mut panels = vec![w_panel(
        "(a) midspan deflection of the bridge",
        with(|r| r.w_mid),
        None,
    )];
    if kind == VehicleKind::Oscillator {
        panels.push(u_panel("(b) vehicle body displacement", with(|r| r.u)));
    }
    if let Some(r) = reference {
        let window = first_period(sc);
        let d = difference(&label, style, ts, r, window, |r| r.w_mid);
        let title = format!(
            "({}) co-simulation minus reference",
            (b'a' + panels.len() as u8) as char
        );
        panels.push(difference_panel(&title, window, vec![d]));
    }
    Figure {
        title: format!(
            "{} km/h, {}, {}: co-simulation of the FMUs",
            sc.speed_kmh,
            bridge_name(bridge, sc.bridge.n_modes),
            vehicle_name(kind)
        ),
        x_label: "t [s]".into(),
        panels,
        caption: vec![SIGN_CONVENTION.into()],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::FeOptions;

    #[test]
    fn every_method_has_its_own_style() {
        let fe = BridgeKind::Fe(FeOptions::default());
        let mut styles = vec![
            cosim_style(Algorithm::Jacobi),
            cosim_style(Algorithm::GaussSeidel),
        ];
        for (k, b, m) in [
            (VehicleKind::Oscillator, BridgeKind::Modal, Method::Rk45),
            (VehicleKind::Oscillator, BridgeKind::Modal, Method::Newmark),
            (VehicleKind::Oscillator, BridgeKind::Modal, Method::Rk4),
            (VehicleKind::Oscillator, fe, Method::Newmark),
            (VehicleKind::Force, BridgeKind::Modal, Method::Rk45),
            (VehicleKind::Force, fe, Method::Newmark),
        ] {
            styles.push(run_style(k, &b, m));
        }
        for (i, a) in styles.iter().enumerate() {
            for b in &styles[i + 1..] {
                assert_ne!(a.color, b.color, "{a:?} {b:?}");
            }
        }
        assert_eq!(
            run_style(VehicleKind::Oscillator, &BridgeKind::Modal, Method::Rk45),
            REFERENCE
        );
    }

    #[test]
    fn moving_rms_of_a_sine_is_its_amplitude_over_root_two() {
        let n = 4001;
        let pts: Vec<(f64, f64)> = (0..n)
            .map(|i| {
                let t = i as f64 * 1e-3;
                (t, 3.0 * (2.0 * std::f64::consts::PI * 4.0 * t).sin())
            })
            .collect();
        let rms = moving_rms(&pts, 0.25);
        for &(t, r) in &rms[200..n - 200] {
            assert!((r - 3.0 / 2f64.sqrt()).abs() < 0.01, "t = {t}: {r}");
        }
        assert!(moving_rms(&[], 1.0).is_empty());
        let flat = moving_rms(&[(0.0, -2.0), (1.0, -2.0)], f64::NAN);
        assert_eq!(flat, vec![(0.0, 2.0), (1.0, 2.0)]);
    }
}
