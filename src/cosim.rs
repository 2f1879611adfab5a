//! Co-simulation runs of a [`SystemSpec`] through the FMUs' C ABI, their CSV output, and the
//! comparison with the monolithic reference solution sampled on the same macro-step grid.

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::master::system::{ComponentSpec, SystemSpec};
use crate::master::{BondEnergy, MasterOptions, PowerBond, Stats};
use crate::physics::Outputs;
use crate::scenario::Scenario;
use crate::simulate::{BridgeKind, Method, SimOptions, TimeSeries, VehicleKind};
use crate::solvers::Grid;

/// Columns of `vbi simulate`'s CSV that a co-simulation writes too.
pub const CSV_COLUMNS: [&str; 7] = ["t", "w_mid", "u", "F", "w_contact", "x", "a_mid"];

/// The recorded outputs of one co-simulation.
#[derive(Clone, Debug, PartialEq)]
pub struct CosimResult {
    /// The output grid (an adaptive run: its start, end and first step).
    pub grid: Grid,
    /// The time of each row: the grid's points, or every accepted point of an adaptive run.
    pub times: Vec<f64>,
    /// Recorded column names (without `t`).
    pub columns: Vec<String>,
    /// Row-major values, `columns.len()` per grid point.
    pub rows: Vec<f64>,
    /// Macro steps taken (grid intervals plus restart points).
    pub steps: usize,
    /// Wall time of the stepping loop alone (s).
    pub loop_seconds: f64,
    /// What the run cost and how it went (the master's statistics).
    pub stats: Stats,
    /// The energy balance of each power bond, with its connections' names.
    pub energy: Vec<(String, BondEnergy)>,
    /// The FMUs' warnings (`[instance] message`, a loss of wheel–rail contact), in order.
    pub warnings: Vec<String>,
    /// Messages the FMUs logged in coupling attempts the master rolled back (not in `warnings`).
    pub discarded_messages: u64,
    /// The losses of contact each component with a wheel reported at the end (its outputs
    /// `lift_off_count` and `airborne_time`).
    pub contact_losses: Vec<WheelReport>,
}

/// What a component with a wheel reports at the end of a run.
#[derive(Clone, Debug, PartialEq)]
pub struct WheelReport {
    pub component: String,
    pub lift_offs: i32,
    /// Time out of contact over the run (s).
    pub airborne: f64,
}

impl CosimResult {
    /// The recorded columns as a [`TimeSeries`] (for summaries and plots), when `w_mid`, `x` and
    /// `F` were recorded; `u`, `a_mid` and `w_contact` are 0 where they were not.
    pub fn time_series(&self) -> Option<TimeSeries> {
        let w = self.column("w_mid")?;
        let x = self.column("x")?;
        let f = self.column("F")?;
        let or_zero = |name: &str| self.column(name).unwrap_or_else(|| vec![0.0; w.len()]);
        let (u, a, wc) = (or_zero("u"), or_zero("a_mid"), or_zero("w_contact"));
        let z = self.column("z");
        let rows = (0..w.len())
            .map(|i| Outputs {
                t: self.times[i],
                w_mid: w[i],
                a_mid: a[i],
                u: u[i],
                force: f[i],
                x: x[i],
                w_contact: wc[i],
                z: z.as_ref().map_or(0.0, |z| z[i]),
            })
            .collect();
        Some(TimeSeries {
            rows,
            wheel: z.is_some(),
            ..Default::default()
        })
    }

    /// The values of column `name` (None if not recorded).
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let k = self.columns.iter().position(|c| c == name)?;
        let n = self.columns.len();
        Some(self.rows.chunks(n).map(|r| r[k]).collect())
    }

    /// Writes `t,w_mid,u,F,w_contact,x,a_mid` (as `vbi simulate`), then any further recorded
    /// columns, every `stride`-th grid point and the last one. A standard column that was not
    /// recorded is written as `missing_u` (0 for the moving force's `u`) or NaN. Numbers are in
    /// their shortest form that reads back to the same f64.
    pub fn write_csv(&self, path: &Path, missing_u: f64, stride: usize) -> Result<usize> {
        let f = std::fs::File::create(path)
            .map_err(|e| Error::io(format!("cannot create {}", path.display()), e))?;
        let mut w = std::io::BufWriter::with_capacity(1 << 16, f);
        let io = |e| Error::io(format!("writing {}", path.display()), e);
        let std_cols: Vec<Option<usize>> = CSV_COLUMNS[1..]
            .iter()
            .map(|c| self.columns.iter().position(|x| x == c))
            .collect();
        let extra: Vec<usize> = (0..self.columns.len())
            .filter(|k| !CSV_COLUMNS.contains(&self.columns[*k].as_str()))
            .collect();
        let mut line = CSV_COLUMNS.join(",");
        for &k in &extra {
            line.push(',');
            line.push_str(&self.columns[k]);
        }
        writeln!(w, "{line}").map_err(io)?;
        let n = self.columns.len().max(1);
        let last = self.rows.len() / n;
        let mut buf = ryu::Buffer::new();
        let mut written = 0;
        for (i, r) in self.rows.chunks(n).enumerate() {
            if i % stride.max(1) != 0 && i + 1 != last {
                continue;
            }
            line.clear();
            line.push_str(buf.format(self.times[i]));
            for (j, c) in std_cols.iter().enumerate() {
                let v = match c {
                    Some(k) => r[*k],
                    None if CSV_COLUMNS[j + 1] == "u" => missing_u,
                    None => f64::NAN,
                };
                line.push(',');
                line.push_str(buf.format(v));
            }
            for &k in &extra {
                line.push(',');
                line.push_str(buf.format(r[k]));
            }
            line.push('\n');
            w.write_all(line.as_bytes()).map_err(io)?;
            written += 1;
        }
        w.flush().map_err(io)?;
        Ok(written)
    }
}

/// Loads the system and runs it over `grid`.
pub fn run_system(spec: &SystemSpec, grid: Grid, opts: &MasterOptions) -> Result<CosimResult> {
    let mut m = spec.master(grid, opts)?;
    m.start()?;
    let t0 = std::time::Instant::now();
    m.run()?;
    let loop_seconds = t0.elapsed().as_secs_f64();
    let steps = m.n_steps();
    let (rows, times) = (m.rows().to_vec(), m.times().to_vec());
    let names = m.connection_names();
    let energy = (m.energy().iter())
        .map(|e| {
            let (a, b) = (&names[e.bond.0], &names[e.bond.1]);
            (format!("{a} / {b}"), *e)
        })
        .collect();
    let stats = m.stats();
    let (mut warnings, mut discarded_messages) = (Vec::new(), 0);
    let mut contact_losses = Vec::new();
    for s in m.slaves_mut() {
        if s.description().variable("lift_off_count").is_some() {
            contact_losses.push(WheelReport {
                component: s.name().to_string(),
                lift_offs: s.get_integer_by_name("lift_off_count")?,
                airborne: s.get_real_by_name("airborne_time")?,
            });
        }
        s.terminate()?;
        warnings.extend(
            s.log_records()
                .into_iter()
                .filter(|r| r.category == "logStatusWarning")
                .map(|r| format!("[{}] {}", r.instance, r.message)),
        );
        discarded_messages += s.discarded_log_records();
    }
    Ok(CosimResult {
        grid,
        times,
        columns: spec.columns(),
        rows,
        steps,
        loop_seconds,
        stats,
        energy,
        warnings,
        discarded_messages,
        contact_losses,
    })
}

/// The interface of a system for the coupling schemes, from the contract's port names: each
/// power bond (an effort `A.….F` → `B.….F` with the flow `B.….v` → `A.….v` back between the same
/// contacts), and each connection's nominal magnitude for scenario `sc` (the scale of its
/// tolerance while it is still near zero: the static load for a force, the static midspan
/// deflection for a deflection, that over the time a contact takes to cross a span for a
/// velocity, the span for a position, the speed for a speed; 0 where the name says nothing).
pub fn interface_of(
    spec: &SystemSpec,
    sc: Option<&Scenario>,
    kind: VehicleKind,
) -> (Vec<PowerBond>, Vec<f64>) {
    let conns = &spec.connections;
    // `comp.contact[k].F` → `comp.contact[k]`.
    let force_port = |s: &str| s.strip_suffix(".F").map(str::to_string);
    let mut bonds = Vec::new();
    for (e, c) in conns.iter().enumerate() {
        let (Some(from), Some(to)) = (force_port(&c.from), force_port(&c.to)) else {
            continue;
        };
        let (fv, tv) = (format!("{to}.v"), format!("{from}.v"));
        if let Some(f) = conns.iter().position(|d| d.from == fv && d.to == tv) {
            bonds.push(PowerBond { effort: e, flow: f });
        }
    }
    let nominal = match sc {
        None => Vec::new(),
        Some(sc) => {
            let forces = conns.iter().filter(|c| c.to.ends_with(".F")).count().max(1) as f64;
            let load = match kind {
                VehicleKind::Force => sc.force_amplitude(),
                _ => sc.vehicle.total_mass() * sc.g,
            };
            let w = sc.bridge.static_midspan(load);
            let (l, v) = (sc.bridge.length, sc.speed());
            (conns.iter())
                .map(|c| match c.from.rsplit_once('.').map_or("", |x| x.1) {
                    "F" => load / forces,
                    "w" => w,
                    "v" => w * v.max(1e-3) / l,
                    "x" => l,
                    "vx" => v,
                    _ => 0.0,
                })
                .collect()
        }
    };
    (bonds, nominal)
}

/// The monolithic reference at the times of `res`: on its grid (a fixed step), or, for an
/// adaptive run, on a fine grid (at most 50 µs and the run's first step) interpolated to the
/// accepted times by cubic Lagrange polynomials through four reference points on the same side
/// of every restart time (`breaks`); interpolation error about (ω Δt)⁴/200 of a component of
/// frequency ω, below 1e-7 for the contact modes near 160 Hz.
pub fn reference_at(
    sc: &Scenario,
    kind: VehicleKind,
    bridge: BridgeKind,
    res: &CosimResult,
    breaks: &[f64],
) -> Result<TimeSeries> {
    let on_grid = res.times.len() == res.grid.n + 1
        && (res.times.iter().enumerate())
            .all(|(i, &t)| (t - res.grid.t(i)).abs() <= 1e-12 * (1.0 + t.abs()));
    if on_grid {
        return reference_for(sc, kind, &res.grid, bridge);
    }
    let span = res.grid.t_end() - res.grid.t0;
    let dt = 5e-5_f64.min(res.grid.dt);
    let fine = Grid::new(res.grid.t0, res.grid.t_end(), span / (span / dt).ceil())?;
    let r = reference_for(sc, kind, &fine, bridge)?;
    let ne = r.extra_names.len();
    let mut extra = Vec::with_capacity(ne * res.times.len());
    let mut rows = Vec::with_capacity(res.times.len());
    for &t in &res.times {
        let (lo, w) = lagrange4(&fine, r.rows.len(), t, breaks);
        let mix = |f: &dyn Fn(usize) -> f64| (0..4).map(|k| w[k] * f(lo + k)).sum::<f64>();
        let at = |f: fn(&Outputs) -> f64| mix(&|i| f(&r.rows[i]));
        rows.push(Outputs {
            t,
            w_mid: at(|r| r.w_mid),
            a_mid: at(|r| r.a_mid),
            u: at(|r| r.u),
            force: at(|r| r.force),
            x: at(|r| r.x),
            w_contact: at(|r| r.w_contact),
            z: at(|r| r.z),
        });
        extra.extend((0..ne).map(|j| mix(&|i| r.extra[i * ne + j])));
    }
    Ok(TimeSeries {
        rows,
        modal: Vec::new(),
        extra_names: r.extra_names.clone(),
        extra,
        wheel: r.wheel,
    })
}

/// The first of four points of `grid` (`n` of them) and their cubic Lagrange weights at `t`
/// (see [`reference_at`]).
fn lagrange4(grid: &Grid, n: usize, t: f64, breaks: &[f64]) -> (usize, [f64; 4]) {
    let i = (((t - grid.t0) / grid.dt).floor().max(0.0) as usize).min(n.saturating_sub(2));
    // Four points i-1..=i+2, moved so that none lies across a break from t.
    let mut lo = i.saturating_sub(1).min(n.saturating_sub(4));
    for &b in breaks {
        if b <= t {
            while lo < n - 4 && grid.t(lo) < b {
                lo += 1;
            }
        } else {
            while lo > 0 && grid.t(lo + 3) > b {
                lo -= 1;
            }
        }
    }
    let ts: [f64; 4] = std::array::from_fn(|k| grid.t(lo + k));
    let w = std::array::from_fn(|k| {
        (0..4)
            .filter(|&j| j != k)
            .map(|j| (t - ts[j]) / (ts[k] - ts[j]))
            .product()
    });
    (lo, w)
}

/// The macro-step grid of a scenario: 0 … t_end (default: exit time + 2 s) in n equal steps of
/// about `h` (n = ⌈t_end / h⌉). A step longer than the run, or one that gives more than
/// [`crate::simulate::MAX_GRID_POINTS`], is refused naming `--macro-step` or `--t-end`.
pub fn macro_grid(sc: &Scenario, h: f64, t_end: Option<f64>) -> Result<Grid> {
    if !(h.is_finite() && h > 0.0) {
        return Err(Error::param(
            "--macro-step",
            format!("must be a finite step > 0, got {h}"),
        ));
    }
    let default_end = sc.default_t_end();
    let end = t_end.unwrap_or(default_end);
    if !(end.is_finite() && end > 0.0) {
        return Err(Error::param(
            "--t-end",
            format!("must be a finite time > 0, got {end}"),
        ));
    }
    if h > end * (1.0 + 1e-9) {
        return Err(Error::param(
            "--macro-step",
            format!("{h} s is longer than the run 0..{end} s"),
        ));
    }
    let n = (end / h - 1e-9).ceil().max(1.0);
    let max = crate::simulate::MAX_GRID_POINTS as f64;
    if n + 1.0 > max {
        let field = if end / default_end > 1e-3 / h {
            "--t-end"
        } else {
            "--macro-step"
        };
        return Err(Error::param(
            field,
            format!("t-end {end} s with macro step {h} s gives {n:.3e} steps, at most {max:.0e}"),
        ));
    }
    Grid::new(0.0, end, h).map_err(|e| match e {
        Error::InvalidParameter { field, reason } if field == "dt" => {
            Error::param("--macro-step", reason)
        }
        other => other,
    })
}

/// A warning when the macro steps of `grid` resolve the crossing of `sc` poorly (fewer than
/// [`crate::simulate::MIN_STEPS_PER_CROSSING`]).
pub fn crossing_warning(sc: &Scenario, grid: &Grid) -> Option<String> {
    sc.exit_time()?;
    let tc = sc.bridge.length / sc.speed();
    let k = tc / grid.dt;
    (k < crate::simulate::MIN_STEPS_PER_CROSSING).then(|| {
        format!(
            "the crossing ({tc:.3} s on the span) gets only {k:.1} macro steps of {:.4} s: the coupling error is of the order of the response; use --macro-step <= {:.3e} s",
            grid.dt,
            tc / 50.0
        )
    })
}

/// A number for a message: at most 9 significant digits, no trailing zeros (60.012, 0.000999905).
pub fn short(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return x.to_string();
    }
    let digits = (8 - x.abs().log10().floor() as i32).max(0) as usize;
    let s = format!("{x:.digits$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// A note when the grid's step differs from the requested `h` by more than 0.1 % (the run is
/// divided into equal steps).
pub fn grid_note(h: f64, grid: &Grid) -> Option<String> {
    ((grid.dt / h - 1.0).abs() > 1e-3).then(|| {
        format!(
            "H = {:.6} s: the run 0..{} s in {} equal steps ({h} s does not divide it)",
            grid.dt,
            grid.t_end(),
            grid.n
        )
    })
}

/// The monolithic reference: Dormand–Prince 5(4) at tight tolerance, sampled on `grid`.
pub fn reference(sc: &Scenario, kind: VehicleKind, grid: &Grid) -> Result<TimeSeries> {
    reference_for(sc, kind, grid, BridgeKind::Modal)
}

/// Newmark step of the FE reference (s): its error is about 1e-6 of the peak at 60 elements
/// (6.9e-6 at 31 µs, falling with order 1.5–2 while the element modes leave the asymptotic range).
pub const FE_REFERENCE_STEP: f64 = 5.0e-6;

/// The monolithic reference for the modal bridge (as [`reference`]) or for the FE bridge: the same
/// FE model by Newmark-β with steps of at most [`FE_REFERENCE_STEP`] (RK45 on the FE model is
/// limited by its highest element frequency and would take minutes).
pub fn reference_for(
    sc: &Scenario,
    kind: VehicleKind,
    grid: &Grid,
    bridge: BridgeKind,
) -> Result<TimeSeries> {
    let opts = match bridge {
        BridgeKind::Modal => SimOptions {
            method: Method::Rk45,
            dt: grid.dt,
            t_end: Some(grid.t_end()),
            rtol: 1e-11,
            atol: 1e-15,
            ..Default::default()
        },
        BridgeKind::Fe(_) => SimOptions {
            method: Method::Newmark,
            bridge,
            dt: grid.dt,
            t_end: Some(grid.t_end()),
            substeps: (grid.dt / FE_REFERENCE_STEP).ceil().max(1.0) as usize,
            ..Default::default()
        },
    };
    // Quiet: a coarse grid is the co-simulation's to warn about ([`crossing_warning`]).
    let (ts, _) = crate::simulate::simulate_with(
        sc,
        kind,
        &opts,
        &mut crate::simulate::Hooks {
            warn: &mut |_| (),
            progress: &mut |_| (),
        },
    )?;
    if ts.rows.len() != grid.n + 1 {
        return Err(Error::Msg(format!(
            "reference has {} rows, grid {}",
            ts.rows.len(),
            grid.n + 1
        )));
    }
    Ok(ts)
}

/// Max errors of a co-simulation against a reference on the same grid.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Comparison {
    /// max |w_mid − w_mid_ref| (m) and the reference's max |w_mid|.
    pub err_w_mid: f64,
    pub peak_w_mid: f64,
    /// max |u − u_ref| (m) and the reference's max |u| (NaN when u was not recorded).
    pub err_u: f64,
    pub peak_u: f64,
    /// The co-simulation's own max |w_mid|.
    pub cosim_peak_w_mid: f64,
    /// Contact force `F` (when recorded, else NaN): max |F − F_ref| (N), the reference's and the
    /// co-simulation's max |F|.
    pub err_f: f64,
    pub peak_f: f64,
    pub cosim_peak_f: f64,
}

impl Comparison {
    /// Compares the columns `w_mid` and `u` over the grid points with t in `window` (all when
    /// None).
    pub fn of(res: &CosimResult, reference: &TimeSeries, window: Option<(f64, f64)>) -> Self {
        Self::of_columns(res, reference, window, "w_mid", Some("u"), 1)
    }

    /// Compares the column `w_col` with the reference's w_mid and `u_col` (when recorded) with its
    /// u, over every `stride`-th grid point (and the last) with t in `window` (all when None).
    pub fn of_columns(
        res: &CosimResult,
        reference: &TimeSeries,
        window: Option<(f64, f64)>,
        w_col: &str,
        u_col: Option<&str>,
        stride: usize,
    ) -> Self {
        let inside = |t: f64| match window {
            None => true,
            Some((a, b)) => t >= a - 1e-12 && t <= b + 1e-12,
        };
        let mut c = Comparison::default();
        let w = res.column(w_col).unwrap_or_default();
        let u = u_col.and_then(|k| res.column(k));
        let f = res.column("F");
        let last = reference.rows.len().saturating_sub(1);
        for (i, r) in reference.rows.iter().enumerate() {
            if !inside(r.t) || (i % stride.max(1) != 0 && i != last) {
                continue;
            }
            if let Some(x) = w.get(i) {
                c.err_w_mid = c.err_w_mid.max((x - r.w_mid).abs());
                c.cosim_peak_w_mid = c.cosim_peak_w_mid.max(x.abs());
            }
            c.peak_w_mid = c.peak_w_mid.max(r.w_mid.abs());
            if let Some(x) = u.as_ref().and_then(|u| u.get(i)) {
                c.err_u = c.err_u.max((x - r.u).abs());
            }
            c.peak_u = c.peak_u.max(r.u.abs());
            if let Some(x) = f.as_ref().and_then(|f| f.get(i)) {
                c.err_f = c.err_f.max((x - r.force).abs());
                c.cosim_peak_f = c.cosim_peak_f.max(x.abs());
            }
            c.peak_f = c.peak_f.max(r.force.abs());
        }
        if u.is_none() {
            c.err_u = f64::NAN;
        }
        if f.is_none() {
            c.err_f = f64::NAN;
        }
        c
    }

    /// Larger of the two relative errors (w_mid, and u where recorded and non-zero).
    pub fn rel(&self) -> f64 {
        let rw = self.err_w_mid / self.peak_w_mid;
        if self.peak_u > 0.0 && self.err_u.is_finite() {
            rw.max(self.err_u / self.peak_u)
        } else {
            rw
        }
    }
}

/// The built-in Bridge–Vehicle (or Bridge–MovingForce) system of `sc` on the FMUs of `fmu_dir`
/// (default: the cache of [`fmu_dir`]), with `vehicle_fmu` in place of Vehicle.fmu and the Bridge
/// FMU's FE beam for [`BridgeKind::Fe`]; restart times only inside the run (0, `t_end`). The notes
/// say what was adapted for a third-party vehicle FMU.
pub fn builtin_system(
    sc: &Scenario,
    kind: VehicleKind,
    bridge: BridgeKind,
    fmu_dir_arg: Option<&Path>,
    vehicle_fmu: Option<&Path>,
    t_end: f64,
) -> Result<(SystemSpec, Vec<String>)> {
    if vehicle_fmu.is_some() && kind != VehicleKind::Oscillator {
        return Err(Error::param(
            "--vehicle-fmu",
            "needs --vehicle oscillator (it replaces Vehicle.fmu)",
        ));
    }
    if vehicle_fmu.is_some() && sc.train.is_some() {
        return Err(Error::param(
            "--vehicle-fmu",
            "cannot be combined with --train (a train is vbi-cosim's own MovingForce or Vehicle per axle; couple your own train with --system)",
        ));
    }
    let dir = fmu_dir(fmu_dir_arg)?;
    if kind == VehicleKind::RailCar {
        ensure_bridge(&dir, 4 * sc.cars, fmu_dir_arg.is_some())?;
    }
    let mut spec = match &sc.train {
        None => crate::systems::bridge_vehicle(sc, kind, &dir, vehicle_fmu),
        Some(t) => {
            let bridge = bridge_fmu(&dir, t.axles.len(), fmu_dir_arg.is_some())?;
            crate::systems::train_system(sc, kind, &dir, &bridge)?
        }
    };
    spec.restart_times.retain(|&t| t > 0.0 && t < t_end);
    let mut notes = Vec::new();
    if let Some(p) = vehicle_fmu {
        let fmu = crate::importer::Fmu::open(p).map_err(|e| match e {
            Error::Fmi(m) => Error::Fmi(format!("--vehicle-fmu: {m}")),
            other => Error::Fmi(format!("--vehicle-fmu: {other}")),
        })?;
        let md = fmu.description();
        if md.variable("u").is_none() {
            spec.record.retain(|r| r.variable != "vehicle.u");
            notes.push(format!(
                "{} has no output `u`: the u column is NaN",
                p.display()
            ));
        }
        let missing: Vec<&str> = spec.components[1]
            .optional_parameters
            .keys()
            .filter(|k| md.variable(k).is_none())
            .map(String::as_str)
            .collect();
        if !missing.is_empty() {
            notes.push(format!(
                "{} has no parameter(s) {}: left at the FMU's own values",
                p.display(),
                missing.join(", ")
            ));
        }
    }
    if let BridgeKind::Fe(fe) = &bridge {
        use_fe_bridge(&mut spec, fe)?;
    }
    Ok((spec, notes))
}

/// Makes the `bridge` component the Bridge FMU's FE beam of `fe.elements` elements (parameter
/// `n_elements`), refusing what that FMU cannot do: Rayleigh damping, too many elements.
pub fn use_fe_bridge(spec: &mut SystemSpec, fe: &crate::physics::FeOptions) -> Result<()> {
    if fe.damping != crate::physics::fe_beam::FeDamping::MassProportional {
        return Err(Error::param(
            "--rayleigh",
            "the Bridge FMU damps its FE beam with c/m (parameter c) only",
        ));
    }
    let max = crate::physics::fe_modal::MAX_MODAL_ELEMENTS;
    if fe.elements > max {
        return Err(Error::param(
            "--elements",
            format!(
                "the Bridge FMU takes at most {max} elements, got {}",
                fe.elements
            ),
        ));
    }
    let c = spec
        .components
        .iter_mut()
        .find(|c| c.name == "bridge")
        .ok_or_else(|| Error::Msg("the system has no `bridge` component".into()))?;
    c.parameters.remove("n_modes");
    c.parameters.insert("n_elements".into(), fe.elements as f64);
    Ok(())
}

/// The monolithic counterpart of a system: its scenario, vehicle and bridge model, and the
/// recorded columns that hold w_mid and u.
#[derive(Clone, Debug, PartialEq)]
pub struct ReferenceCase {
    pub scenario: Scenario,
    pub kind: VehicleKind,
    pub bridge: BridgeKind,
    pub w_column: String,
    pub u_column: Option<String>,
}

impl ReferenceCase {
    /// The built-in coupling's counterpart: scenario `sc` on `bridge`, columns `w_mid` and `u`.
    pub fn of_scenario(sc: &Scenario, kind: VehicleKind, bridge: BridgeKind) -> Self {
        ReferenceCase {
            scenario: sc.clone(),
            kind,
            bridge,
            w_column: "w_mid".into(),
            u_column: (kind != VehicleKind::Force).then(|| "u".into()),
        }
    }
}

/// The monolithic case a system describes, when it is vbi-cosim's own Bridge with its own Vehicle
/// or MovingForce, coupled as in the contract, with parameters the scenario has; otherwise why
/// there is none. Parameters not given are the FMUs' defaults, the seed's case.
pub fn reference_case(spec: &SystemSpec) -> std::result::Result<ReferenceCase, String> {
    use crate::fmi2::{BRIDGE_GUID, MOVING_FORCE_GUID, VEHICLE_GUID};
    let mut guids = Vec::new();
    for c in &spec.components {
        let fmu = crate::importer::Fmu::open(&c.fmu).map_err(|e| e.to_string())?;
        guids.push(fmu.description().guid.clone());
    }
    if guids.iter().any(|g| g == crate::fmi2::RAILCAR_GUID) {
        return crate::railcar_case::reference_case(spec, &guids);
    }
    if spec.components.len() != 2 {
        return Err(format!(
            "it has {} components, not a Bridge and a vehicle",
            spec.components.len()
        ));
    }
    let b = guids
        .iter()
        .position(|g| g == BRIDGE_GUID)
        .ok_or("it has no vbi-cosim Bridge FMU")?;
    let v = 1 - b;
    let kind = match guids[v].as_str() {
        g if g == VEHICLE_GUID => VehicleKind::Oscillator,
        g if g == MOVING_FORCE_GUID => VehicleKind::Force,
        _ => {
            return Err(format!(
                "`{}` is not vbi-cosim's Vehicle or MovingForce",
                spec.components[v].name
            ))
        }
    };
    let (bn, vn) = (&spec.components[b].name, &spec.components[v].name);
    check_contact_connections(spec, bn, vn, kind == VehicleKind::Oscillator)?;
    let mut sc = Scenario::default();
    let bridge = bridge_case(&mut sc, &spec.components[b])?;
    vehicle_case(&mut sc, kind, &spec.components[v])?;
    own_parameters(&mut sc)?;
    let w_column = midspan_column(spec, bn)?;
    let u_column = match kind {
        VehicleKind::Oscillator => recorded_column(spec, &format!("{vn}.u")),
        VehicleKind::Force | VehicleKind::RailCar => None,
    };
    Ok(ReferenceCase {
        scenario: sc,
        kind,
        bridge,
        w_column,
        u_column,
    })
}

/// Refuses connections other than the contract's one contact between vehicle `vn` and Bridge
/// `bn`: F, x, vx to the Bridge and, for a vehicle that follows the deck (`back`), w, v back.
fn check_contact_connections(
    spec: &SystemSpec,
    bn: &str,
    vn: &str,
    back: bool,
) -> std::result::Result<(), String> {
    let (vehicle_port, bridge_port) = (format!("{vn}.contact"), format!("{bn}.contact"));
    let mut expected: Vec<(String, String)> =
        crate::systems::contact_connections(&vehicle_port, &bridge_port, back)
            .into_iter()
            .map(|c| (c.from, c.to))
            .collect();
    let mut given: Vec<(String, String)> = (spec.connections.iter())
        .map(|c| (c.from.clone(), c.to.clone()))
        .collect();
    given.sort();
    expected.sort();
    if given != expected {
        return Err("its connections are not the Bridge-vehicle coupling of the contract".into());
    }
    Ok(())
}

/// Sets the vehicle (or moving force) of `sc` from the parameters of vehicle component `c`.
fn vehicle_case(
    sc: &mut Scenario,
    kind: VehicleKind,
    c: &ComponentSpec,
) -> std::result::Result<(), String> {
    for (k, &x) in c.parameters.iter().chain(&c.optional_parameters) {
        match (kind, k.as_str()) {
            (_, "v") => sc.speed_kmh = 3.6 * x,
            (_, "x0") => sc.x0 = x,
            (VehicleKind::Oscillator, "M") => sc.vehicle.mass = x,
            (VehicleKind::Oscillator, "k") => sc.vehicle.stiffness = x,
            (VehicleKind::Oscillator, "c") => sc.vehicle.damping = x,
            (VehicleKind::Oscillator, "g") => sc.g = x,
            (VehicleKind::Oscillator, "m_w") => sc.vehicle.wheel_mass = x,
            (VehicleKind::Oscillator, "k_h") => sc.vehicle.contact_stiffness = x,
            (VehicleKind::Force, "P") => sc.force = Some(x),
            (_, other) => {
                return Err(format!(
                    "the vehicle parameter `{other}` has no monolithic counterpart"
                ))
            }
        }
    }
    Ok(())
}

/// Names the scenario built from a system's parameters and checks it.
pub(crate) fn own_parameters(sc: &mut Scenario) -> std::result::Result<(), String> {
    sc.name = Some("the system's own parameters".into());
    sc.validate()
        .map_err(|e| format!("its parameters are not a valid case ({e})"))
}

/// The column a system records variable `var` in.
pub(crate) fn recorded_column(spec: &SystemSpec, var: &str) -> Option<String> {
    (spec.record.iter())
        .find(|r| r.variable == var)
        .map(|r| r.column.clone())
}

/// The column of Bridge `bn`'s midspan deflection (the comparison needs it).
pub(crate) fn midspan_column(spec: &SystemSpec, bn: &str) -> std::result::Result<String, String> {
    recorded_column(spec, &format!("{bn}.midspan.w"))
        .ok_or_else(|| "it records no midspan.w of the Bridge".into())
}

/// Sets the bridge of `sc` from the parameters of a vbi-cosim Bridge component; returns the
/// bridge model (FE when `n_elements` >= 2), or which parameter has no monolithic counterpart.
pub fn bridge_case(
    sc: &mut Scenario,
    c: &crate::master::system::ComponentSpec,
) -> std::result::Result<BridgeKind, String> {
    let mut bridge = BridgeKind::Modal;
    for (k, &x) in c.parameters.iter().chain(&c.optional_parameters) {
        let p = &mut sc.bridge;
        match k.as_str() {
            "L" => p.length = x,
            "E" => p.youngs_modulus = x,
            "I" => p.second_moment = x,
            "m" => p.mass_per_length = x,
            "c" => p.damping = x,
            "zeta" if x > 0.0 => p.zeta = Some(x),
            "f1" if x > 0.0 => p.f1 = Some(x),
            "zeta" | "f1" => {}
            "n_modes" => p.n_modes = x as usize,
            "n_elements" if x >= 2.0 => {
                bridge = BridgeKind::Fe(crate::physics::FeOptions {
                    elements: x as usize,
                    ..Default::default()
                })
            }
            "n_elements" => {}
            other => {
                return Err(format!(
                    "the Bridge parameter `{other}` has no monolithic counterpart"
                ))
            }
        }
    }
    Ok(bridge)
}

/// The Bridge FMU with `k` contacts in the FMU folder `dir`: `Bridge.fmu` for one, else
/// `Bridge<k>.fmu`, built there (next to the others, moved in whole) when missing or older than
/// the library; in a folder the user gave (`user_dir`) a missing one is an error saying how to
/// build it.
pub fn bridge_fmu(dir: &Path, k: usize, user_dir: bool) -> Result<PathBuf> {
    let c = crate::fmi2::instance::Contacts::new(k).map_err(|_| {
        Error::param(
            "--train",
            format!(
                "has {k} axles; the Bridge FMU takes at most {} contacts (the monolithic `vbi simulate --train` takes any number)",
                crate::fmi2::bridge::MAX_CONTACTS
            ),
        )
    })?;
    cached_bridge(dir, c, user_dir, &format!(" for the train's {k} axles"))
}

/// The Bridge with `c` contacts in `dir` (see [`bridge_fmu`]); `purpose` ends the error message.
fn cached_bridge(
    dir: &Path,
    c: crate::fmi2::instance::Contacts,
    user_dir: bool,
    purpose: &str,
) -> Result<PathBuf> {
    let kind = crate::fmi2::ModelKind::Bridge(c);
    let k = c.get();
    let path = dir.join(format!("{}.fmu", kind.file_stem()));
    if user_dir {
        if !path.is_file() {
            return Err(Error::param(
                "--fmu-dir",
                format!(
                    "{} has no {}.fmu{purpose}; build it with `vbi fmu build --contacts {k} --out {}`",
                    dir.display(),
                    kind.file_stem(),
                    dir.display()
                ),
            ));
        }
        return Ok(path);
    }
    let so = crate::fmu_build::find_cdylib()?;
    let modified = |p: &Path| std::fs::metadata(p).and_then(|m| m.modified()).ok();
    if matches!((modified(&path), modified(&so)), (Some(a), Some(b)) if a >= b) {
        return Ok(path);
    }
    // Written next to the cache and moved in, so that a concurrent run never sees half a file.
    let tmp = dir.with_file_name(format!("vbi-fmu-cache.tmp-{}-{k}", std::process::id()));
    let built = crate::fmu_build::build_fmus_of(&[kind], &tmp)?;
    for p in built {
        std::fs::rename(&p, &path)
            .map_err(|e| Error::io(format!("cannot move {} into the cache", p.display()), e))?;
    }
    let _ = std::fs::remove_dir_all(&tmp);
    Ok(path)
}

/// The FMU folder: `dir` if given (must hold the FMUs), else a cache next to the cdylib,
/// rebuilt with [`crate::fmu_build::build_fmus`] when older than the library.
pub fn fmu_dir(dir: Option<&Path>) -> Result<PathBuf> {
    if let Some(d) = dir {
        return Ok(d.to_path_buf());
    }
    let so = crate::fmu_build::find_cdylib()?;
    let cache = so.parent().unwrap_or(Path::new(".")).join("vbi-fmu-cache");
    let so_time = std::fs::metadata(&so).and_then(|m| m.modified()).ok();
    let fresh = [
        "Bridge.fmu",
        "Vehicle.fmu",
        "MovingForce.fmu",
        "RailCar.fmu",
    ]
    .iter()
    .all(|f| {
        let t = std::fs::metadata(cache.join(f))
            .and_then(|m| m.modified())
            .ok();
        matches!((t, so_time), (Some(a), Some(b)) if a >= b)
    });
    if !fresh {
        // Build next to the cache and move the files in, so that a concurrent run never sees a
        // half-written FMU.
        let tmp = cache.with_file_name(format!("vbi-fmu-cache.tmp-{}", std::process::id()));
        let built = crate::fmu_build::build_fmus(&tmp)?;
        std::fs::create_dir_all(&cache)
            .map_err(|e| Error::io(format!("cannot create {}", cache.display()), e))?;
        for p in built {
            let dest = cache.join(p.file_name().unwrap_or_default());
            std::fs::rename(&p, &dest)
                .map_err(|e| Error::io(format!("cannot move {} into the cache", p.display()), e))?;
        }
        let _ = std::fs::remove_dir_all(&tmp);
    }
    Ok(cache)
}

/// The Bridge for a train of `cars` RailCars (4 contacts per car) in `dir`, as
/// [`bridge_fmu`]; too many cars is an error naming `--cars`.
pub fn ensure_bridge(dir: &Path, contacts: usize, user: bool) -> Result<PathBuf> {
    let c = crate::fmi2::instance::Contacts::new(contacts).map_err(|_| {
        Error::param(
            "--cars",
            format!(
                "needs a Bridge with 4 contacts per car, at most {} contacts: {contacts} is too many (at most 16 cars in a co-simulation)",
                crate::fmi2::bridge::MAX_CONTACTS
            ),
        )
    })?;
    cached_bridge(dir, c, user, "")
}

/// Lift-offs a co-simulation of RailCars recorded (the last value of every `lift_offs` column,
/// summed) and the first grid time at which one had happened, if any.
pub fn recorded_lift_offs(res: &CosimResult) -> (usize, Option<f64>) {
    let mut total = 0.0;
    let mut first: Option<f64> = None;
    for name in res.columns.iter().filter(|c| c.ends_with("lift_offs")) {
        let v = res.column(name).unwrap_or_default();
        total += v.last().copied().unwrap_or(0.0);
        if let Some(i) = v.iter().position(|x| *x > 0.0) {
            let t = res.grid.t(i);
            first = Some(first.map_or(t, |f: f64| f.min(t)));
        }
    }
    (total as usize, first)
}
