//! Monolithic reference runs: the coupled system solved by RK45, RK4 or Newmark-β, sampled on a
//! uniform grid, with the seed's summary figures (peaks, free-vibration amplitude, amplification).
//!
//! [`simulate`] checks a run before it starts: the options ([`SimOptions::check`]), the number of
//! grid points, recorded rows and internal steps against fixed bounds (an error names the value
//! that made it too large), the stability of the explicit steppers, and it warns up front where the
//! step resolves the crossing or the highest mode poorly or where RK45 is held back by stiff modes.
//! Memory grows with the recorded rows only (`output_interval`), never with the internal steps.

use std::io::Write;
use std::path::Path;

use crate::error::{Error, Result};
use crate::physics::fe_beam::FeOptions;
use crate::physics::switching::{self, Monitor, SwitchEvent};
use crate::physics::{CoupledSystem, FeCoupledSystem, Outputs, RailCarSystem};
use crate::scenario::Scenario;
use crate::solvers::{dopri5, newmark, rk4, Grid, OdeProblem};

/// Most grid points (output interval `dt`) of one run.
pub const MAX_GRID_POINTS: usize = 50_000_000;
/// Most internal steps of a fixed-step run (RK4, Newmark): about a minute for one mode.
pub const MAX_STEPS: f64 = 2e8;
/// Most bytes of recorded rows kept in memory (Newmark at dt = 1e-7 s recorded every step was
/// 2.9 GB; with `output_interval` 1 ms it is 4 MB).
pub const MAX_RECORD_BYTES: f64 = 1e9;
/// Steps per period of the highest mode below which a fixed-step run warns (Newmark's period
/// error (ωh)²/12 is 3 % at 10 steps).
pub const MIN_STEPS_PER_PERIOD: f64 = 10.0;
/// Steps over the crossing below which a run warns.
pub const MIN_STEPS_PER_CROSSING: f64 = 20.0;
/// RK45 work (stability-limited lower bound of the steps × state size) above which a run warns
/// up front (the FE bridge of 60 elements: 4e5 steps × 244, about a minute).
pub const WARN_RK45_WORK: f64 = 5e7;

/// Monolithic integration method.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Method {
    /// Dormand–Prince 5(4), adaptive (MATLAB's ode45, the seed's method).
    Rk45,
    /// Classic RK4, fixed step.
    Rk4,
    /// Newmark-β (average acceleration by default).
    Newmark,
}

impl Method {
    pub fn name(&self) -> &'static str {
        match self {
            Method::Rk45 => "rk45",
            Method::Rk4 => "rk4",
            Method::Newmark => "newmark",
        }
    }
}

/// Vehicle model.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum VehicleKind {
    /// Sprung-mass oscillator.
    Oscillator,
    /// Moving concentrated force.
    Force,
    /// The 10-DOF RailCar (docs/design.md §1), a train of the scenario's `cars` of them.
    RailCar,
}

impl VehicleKind {
    pub fn name(&self) -> &'static str {
        match self {
            VehicleKind::Oscillator => "oscillator",
            VehicleKind::Force => "force",
            VehicleKind::RailCar => "railcar",
        }
    }
}

/// What crosses in scenario `sc` as `kind`, for headers: `force`, `oscillator`, `wheel (m_w =
/// 2200 kg, k_h = 2.29e9 N/m)`, and for a train `… per axle, train HSLM-A1 (50 axles over
/// 397.5 m)`.
pub fn describe_load(sc: &Scenario, kind: VehicleKind) -> String {
    let v = &sc.vehicle;
    let one = match kind {
        VehicleKind::Oscillator if v.has_wheel() => format!(
            "wheel (m_w = {} kg, k_h = {:e} N/m)",
            crate::cosim::short(v.wheel_mass),
            v.contact_stiffness
        ),
        VehicleKind::RailCar if sc.cars > 1 => format!(
            "{} railcars {} m apart",
            sc.cars,
            crate::cosim::short(sc.car_length)
        ),
        k => k.name().to_string(),
    };
    let Some(t) = &sc.train else { return one };
    let each = match kind {
        VehicleKind::Force => "moving forces".to_string(),
        VehicleKind::Oscillator => format!("{one} per axle"),
        // A train of RailCars is `cars`, never an axle list (refused before).
        VehicleKind::RailCar => return one,
    };
    format!(
        "{each}, train {} ({} axles over {} m)",
        t.name,
        t.axles.len(),
        crate::cosim::short(t.length())
    )
}

/// Bridge model.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub enum BridgeKind {
    /// Modal (Bubnov–Galerkin) beam with the scenario's `n_modes` sine modes.
    #[default]
    Modal,
    /// Finite-element beam (cubic Hermite elements).
    Fe(FeOptions),
}

impl BridgeKind {
    pub fn describe(&self, n_modes: usize) -> String {
        match self {
            BridgeKind::Modal => format!("modal bridge, {n_modes} mode(s)"),
            BridgeKind::Fe(o) => format!("FE bridge, {} elements", o.elements),
        }
    }
}

/// Options of one monolithic run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimOptions {
    pub method: Method,
    /// Bridge model (modal by default).
    pub bridge: BridgeKind,
    /// Grid interval (and step of RK4/Newmark), s; the summary is taken on this grid.
    pub dt: f64,
    /// End time; default: exit time + 2 s.
    pub t_end: Option<f64>,
    /// Internal steps per grid interval for RK4/Newmark.
    pub substeps: usize,
    pub rtol: f64,
    pub atol: f64,
    pub newmark: newmark::Params,
    /// Record a row every this many seconds (a multiple of `dt`; fmpy's `output_interval`);
    /// None: every grid point.
    pub output_interval: Option<f64>,
}

impl Default for SimOptions {
    fn default() -> Self {
        SimOptions {
            method: Method::Rk45,
            bridge: BridgeKind::Modal,
            dt: 0.002,
            t_end: None,
            substeps: 1,
            rtol: 1e-8,
            atol: 1e-12,
            newmark: newmark::Params::default(),
            output_interval: None,
        }
    }
}

impl SimOptions {
    /// Refuses options that give no meaningful result, naming the field.
    pub fn check(&self) -> Result<()> {
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return Err(Error::param(
                "dt",
                format!("must be a finite step > 0, got {}", self.dt),
            ));
        }
        if let Some(t) = self.t_end {
            if !(t.is_finite() && t > 0.0) {
                return Err(Error::param(
                    "t-end",
                    format!("must be a finite time > 0, got {t}"),
                ));
            }
        }
        if self.substeps == 0 {
            return Err(Error::param("substeps", "must be at least 1, got 0"));
        }
        // Above 1e-2 the error control no longer follows the vibration (rtol 10 gave a 300 mm
        // peak for 6.6 mm); below 1e-13 round-off defeats it.
        if !(self.rtol.is_finite() && (1e-13..=1e-2).contains(&self.rtol)) {
            return Err(Error::param(
                "rtol",
                format!("must be in [1e-13, 1e-2], got {}", self.rtol),
            ));
        }
        // Displacements here are millimetres: an absolute tolerance above 1e-6 m accepts noise.
        if !(self.atol.is_finite() && self.atol > 0.0 && self.atol <= 1e-6) {
            return Err(Error::param(
                "atol",
                format!("must be in (0, 1e-6] (m, m/s), got {}", self.atol),
            ));
        }
        let nm = self.newmark;
        nm.validate()?;
        if nm.gamma < 0.5 {
            return Err(Error::param(
                "gamma",
                format!(
                    "must be in [0.5, 1] (below 1/2 Newmark-β amplifies every mode), got {}",
                    nm.gamma
                ),
            ));
        }
        if let Some(o) = self.output_interval {
            if !(o.is_finite() && o > 0.0) {
                return Err(Error::param(
                    "output-interval",
                    format!("must be a finite interval > 0, got {o}"),
                ));
            }
        }
        Ok(())
    }
}

/// Sampled outputs of a run.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TimeSeries {
    pub rows: Vec<Outputs>,
    /// Modal coordinates q_1..q_N of every row, row after row (empty for the FE bridge).
    pub modal: Vec<f64>,
    /// Names of the model's further columns (the RailCar's body motion and wheel forces).
    pub extra_names: Vec<String>,
    /// Their values, `extra_names.len()` per row, row after row.
    pub extra: Vec<f64>,
    /// The vehicle has a wheel: the CSV gets its displacement `z`.
    pub wheel: bool,
}

impl TimeSeries {
    /// Number of modal coordinates per row.
    pub fn n_modal(&self) -> usize {
        self.modal.len() / self.rows.len().max(1)
    }

    /// The modal coordinates of row `i` (empty for the FE bridge).
    pub fn modal_row(&self, i: usize) -> &[f64] {
        let n = self.n_modal();
        self.modal.get(i * n..(i + 1) * n).unwrap_or(&[])
    }

    /// The further columns of row `i`.
    pub fn extra_row(&self, i: usize) -> &[f64] {
        let n = self.extra_names.len();
        self.extra.get(i * n..(i + 1) * n).unwrap_or(&[])
    }

    /// The values of the further column `name` (None if there is none).
    pub fn extra_column(&self, name: &str) -> Option<Vec<f64>> {
        let k = self.extra_names.iter().position(|c| c == name)?;
        Some((0..self.rows.len()).map(|i| self.extra_row(i)[k]).collect())
    }

    /// Writes `t,w_mid,u,F,w_contact,x,a_mid` (then `z` for a vehicle with a wheel),
    /// `q1..qN` (none for the FE bridge) and the further columns, every number in its shortest
    /// form that reads back to the same f64.
    pub fn write_csv(&self, path: &Path) -> Result<()> {
        let f = std::fs::File::create(path)
            .map_err(|e| Error::io(format!("cannot create {}", path.display()), e))?;
        let mut w = std::io::BufWriter::with_capacity(1 << 16, f);
        let io = |e| Error::io(format!("writing {}", path.display()), e);
        let mut line = String::from("t,w_mid,u,F,w_contact,x,a_mid");
        if self.wheel {
            line.push_str(",z");
        }
        for i in 1..=self.n_modal() {
            line.push_str(&format!(",q{i}"));
        }
        for name in &self.extra_names {
            line.push(',');
            line.push_str(name);
        }
        writeln!(w, "{line}").map_err(io)?;
        let mut buf = ryu::Buffer::new();
        for (i, r) in self.rows.iter().enumerate() {
            line.clear();
            line.push_str(buf.format(r.t));
            for v in [r.w_mid, r.u, r.force, r.w_contact, r.x, r.a_mid] {
                line.push(',');
                line.push_str(buf.format(v));
            }
            if self.wheel {
                line.push(',');
                line.push_str(buf.format(r.z));
            }
            for v in self.modal_row(i).iter().chain(self.extra_row(i)) {
                line.push(',');
                line.push_str(buf.format(*v));
            }
            line.push('\n');
            w.write_all(line.as_bytes()).map_err(io)?;
        }
        w.flush().map_err(io)
    }
}

/// The seed's summary figures of a run.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Summary {
    /// Largest downward midspan deflection while the contact is on the span (m) and its time (s).
    pub peak_w_mid: f64,
    pub t_peak: f64,
    /// Largest |w_mid| after the contact has left the span (free vibration), m; 0 if never left.
    pub free_amplitude: f64,
    /// Largest |u| (m).
    pub peak_u: f64,
    /// M g L³ / (48 E I) (P L³ / (48 E I) for the moving force, (M + m_w) g L³ / (48 E I) with a
    /// wheel, the largest over the positions of a train), m.
    pub static_deflection: f64,
    /// What [`Summary::static_deflection`] is, for the printed summary.
    pub static_label: &'static str,
    /// peak_w_mid / static_deflection.
    pub amplification: f64,
    /// Time the (last) contact leaves the span (s), if it does within the run.
    pub t_exit: Option<f64>,
    /// Losses of wheel–rail contact (a vehicle with a wheel).
    pub contact: ContactLoss,
}

/// The losses of wheel–rail contact of a run: from the integrators' events (exact times) in
/// [`simulate`], from the sampled contact force otherwise ([`Summary::of`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContactLoss {
    /// The run has wheels (a sprung mass alone, or a force, cannot lose contact).
    pub wheels: bool,
    /// Lift-offs over the run (all wheels).
    pub lift_offs: usize,
    /// Time of the first lift-off and its contact (axle, 0-based).
    pub first: Option<(f64, usize)>,
    /// Time in the air summed over the flights (s), and the longest flight (s).
    pub airborne: f64,
    pub longest: f64,
    /// Some wheel is still in the air at the end of the run.
    pub in_air_at_end: bool,
    /// The times come from the sampled force (grid resolution), not from located events.
    pub sampled: bool,
    /// Contacts come in cars of this many wheelsets (4: RailCars, named "wheelset k of car
    /// c"); 0: each contact is an axle.
    pub per_car: usize,
}

impl ContactLoss {
    /// From (time, contact, lost) changes in time order, over a run ending at `t_end`.
    pub fn from_changes(changes: &[(f64, usize, bool)], t_end: f64, wheels: bool) -> Self {
        let mut c = ContactLoss {
            wheels,
            ..Default::default()
        };
        let mut left: std::collections::BTreeMap<usize, f64> = Default::default();
        for &(t, j, lost) in changes {
            if lost {
                c.lift_offs += 1;
                c.first.get_or_insert((t, j));
                left.insert(j, t);
            } else if let Some(t0) = left.remove(&j) {
                c.airborne += t - t0;
                c.longest = c.longest.max(t - t0);
            }
        }
        c.in_air_at_end = !left.is_empty();
        for t0 in left.into_values() {
            c.airborne += t_end - t0;
            c.longest = c.longest.max(t_end - t0);
        }
        c
    }

    /// The summary line: "none", or the count, the first time and the time in the air.
    pub fn describe(&self) -> String {
        let Some((t, j)) = self.first else {
            return match self.per_car {
                0 => "none (the wheel stays on the track)".into(),
                _ => "none (every wheelset stays on the rail)".into(),
            };
        };
        let contact = match self.per_car {
            0 => format!("contact {}", j + 1),
            n => format!("wheelset {} of car {}", j % n + 1, j / n + 1),
        };
        let axle = if self.in_air_at_end {
            ", a wheel still in the air at the end".to_string()
        } else {
            String::new()
        };
        format!(
            "{} lift-off(s), the first at t = {t:.6} s ({contact}){}, {:.3} ms in the air in total, longest flight {:.3} ms{axle}",
            self.lift_offs,
            if self.sampled { " (sampled on the grid)" } else { "" },
            self.airborne * 1e3,
            self.longest * 1e3
        )
    }
}

/// A [`Summary`] taken one output at a time (every grid point of a run, recorded or not).
#[derive(Clone, Debug)]
pub struct SummaryBuilder {
    s: Summary,
    /// Span plus train length: the first contact's x while some contact is on the span.
    reach: f64,
    exit: Option<f64>,
    last_t: f64,
    /// (time, lost) of the first contact's sampled force changing between 0 and > 0.
    sampled: Vec<(f64, usize, bool)>,
    last_force: Option<f64>,
}

impl SummaryBuilder {
    pub fn new(sc: &Scenario, kind: VehicleKind) -> Self {
        let force = kind == VehicleKind::Force;
        let railcar = kind == VehicleKind::RailCar;
        // The summary's window follows the vehicle's contacts (a RailCar train's length).
        let sc = &sc.clone().for_kind(kind);
        SummaryBuilder {
            s: Summary {
                static_deflection: match railcar {
                    true => railcar_static(sc),
                    false => sc.static_deflection(force),
                },
                static_label: match (&sc.train, force, sc.vehicle.has_wheel()) {
                    _ if railcar => "static deflection of the axle loads",
                    (Some(_), _, _) => "max static deflection of the train ",
                    (None, true, _) => "static deflection P L^3/(48 E I)   ",
                    (None, false, true) => "static deflection (M+m_w)g L^3/48EI",
                    (None, false, false) => "static deflection M g L^3/(48 E I) ",
                },
                peak_w_mid: f64::NEG_INFINITY,
                contact: ContactLoss {
                    wheels: railcar || (!force && sc.vehicle.has_wheel()),
                    per_car: if railcar { 4 } else { 0 },
                    ..Default::default()
                },
                ..Default::default()
            },
            reach: sc.bridge.length + sc.train_length(),
            exit: sc.exit_time(),
            last_t: f64::NEG_INFINITY,
            sampled: Vec::new(),
            last_force: None,
        }
    }

    pub fn push(&mut self, r: &Outputs) {
        if self.s.contact.wheels {
            let airborne = r.force == 0.0;
            if let Some(f) = self.last_force {
                if (f == 0.0) != airborne {
                    self.sampled.push((r.t, 0, airborne));
                }
            }
            self.last_force = Some(r.force);
        }
        let s = &mut self.s;
        let on = self.reach >= r.x && r.x >= 0.0;
        if on && r.w_mid > s.peak_w_mid {
            s.peak_w_mid = r.w_mid;
            s.t_peak = r.t;
        }
        if self.exit.is_some_and(|te| r.t > te) {
            s.free_amplitude = s.free_amplitude.max(r.w_mid.abs());
        }
        s.peak_u = s.peak_u.max(r.u.abs());
        self.last_t = r.t;
    }

    pub fn finish(self) -> Summary {
        let mut s = self.s;
        if s.contact.wheels {
            s.contact = ContactLoss {
                sampled: true,
                per_car: s.contact.per_car,
                ..ContactLoss::from_changes(&self.sampled, self.last_t, true)
            };
        }
        s.t_exit = self.exit.filter(|t| self.last_t >= *t);
        if !s.peak_w_mid.is_finite() {
            s.peak_w_mid = 0.0;
        }
        s.amplification = s.peak_w_mid / s.static_deflection;
        s
    }
}

impl Summary {
    /// Computes the summary of `ts` for scenario `sc`.
    pub fn of(ts: &TimeSeries, sc: &Scenario, kind: VehicleKind) -> Summary {
        let mut b = SummaryBuilder::new(sc, kind);
        ts.rows.iter().for_each(|r| b.push(r));
        b.finish()
    }
}

/// Where a run reports to: warnings (before the first step) and progress (fraction done).
pub struct Hooks<'a> {
    pub warn: &'a mut dyn FnMut(&str),
    pub progress: &'a mut dyn FnMut(f64),
}

/// Runs one monolithic simulation; warnings go to stderr as `warning: …` lines.
pub fn simulate(
    sc: &Scenario,
    kind: VehicleKind,
    opts: &SimOptions,
) -> Result<(TimeSeries, Summary)> {
    simulate_with(
        sc,
        kind,
        opts,
        &mut Hooks {
            warn: &mut |w| eprintln!("warning: {w}"),
            progress: &mut |_| (),
        },
    )
}

/// Runs one monolithic simulation, reporting through `hooks`.
pub fn simulate_with(
    sc: &Scenario,
    kind: VehicleKind,
    opts: &SimOptions,
    hooks: &mut Hooks,
) -> Result<(TimeSeries, Summary)> {
    opts.check()?;
    sc.validate()?;
    // The run's length and the summary's window follow the vehicle's contacts.
    let sc = &sc.clone().for_kind(kind);
    let force = kind == VehicleKind::Force;
    let plan = Plan::new(sc, opts)?;
    let mut warnings = plan.warnings(sc, opts);
    if !force && opts.method != Method::Rk45 {
        warnings.extend(wheel_resolution(sc, opts.dt / opts.substeps as f64));
    }
    let mut rec = Recorder::new(sc, kind, opts, &plan, &mut *hooks.progress);
    if kind == VehicleKind::RailCar {
        let mut sys = sc.railcar_system(&opts.bridge)?;
        preflight(&sys, &plan.grid, opts, sc, &mut warnings)?;
        warnings.extend(contact_resolution(&sys, opts, plan.grid.dt));
        warnings.iter().for_each(|w| (hooks.warn)(w));
        let events = integrate_railcar(&mut sys, &plan.grid, opts, &mut rec)?;
        rec.changes
            .extend(events.iter().map(|e| (e.t, e.contact, e.lift_off)));
        return Ok(rec.finish());
    }
    match &opts.bridge {
        BridgeKind::Modal => {
            let sys = sc.coupled_system(force)?;
            preflight(&sys, &plan.grid, opts, sc, &mut warnings)?;
            warnings.iter().for_each(|w| (hooks.warn)(w));
            integrate_modal(&sys, &plan.grid, opts, &mut rec)?;
        }
        BridgeKind::Fe(fe) => {
            let sys = sc.fe_coupled_system(force, fe)?;
            preflight(&sys, &plan.grid, opts, sc, &mut warnings)?;
            warnings.iter().for_each(|w| (hooks.warn)(w));
            integrate_fe(sys, &plan.grid, opts, &mut rec)?;
        }
    }
    Ok(rec.finish())
}

/// The checks that need the system, before any warning is shown: the stability of RK4 and of a
/// conditionally stable Newmark-β, and RK45 on stiff modes.
fn preflight<P: OdeProblem>(
    sys: &P,
    grid: &Grid,
    opts: &SimOptions,
    sc: &Scenario,
    warnings: &mut Vec<String>,
) -> Result<()> {
    match opts.method {
        Method::Rk4 => rk4::check_stable(sys, grid, opts.substeps, &vec![0.0; sys.dim()]),
        Method::Newmark => {
            if opts.bridge == BridgeKind::Modal {
                warnings.extend(dense_cost_warning(sys.dim() / 2, grid.n * opts.substeps));
            }
            check_newmark_stable(sys, grid, opts)
        }
        Method::Rk45 => check_stiff(sys, grid, opts, sc, &mut |w| warnings.push(w.into())),
    }
}

/// The grid of a run, its recording stride and its step count, checked against the bounds.
pub struct Plan {
    pub grid: Grid,
    /// A row is recorded every `stride` grid points (and at the end).
    pub stride: usize,
    /// Rows recorded.
    pub rows: usize,
    /// Internal steps (fixed-step methods; the grid intervals for RK45).
    pub steps: f64,
    /// The time the contact needs to cross the span (s), when it moves.
    crossing: Option<f64>,
    /// The grid step differs from the requested `dt` by more than 0.1 %.
    adjusted: bool,
}

impl Plan {
    pub fn new(sc: &Scenario, opts: &SimOptions) -> Result<Plan> {
        let default_end = sc.default_t_end();
        let t_end = opts.t_end.unwrap_or(default_end);
        if opts.dt > t_end {
            return Err(Error::param(
                "dt",
                format!("{} s is longer than the run (t-end {t_end} s)", opts.dt),
            ));
        }
        let n = (t_end / opts.dt - 1e-9).ceil().max(1.0);
        let blame = |what: &str, count: f64, max: f64| {
            // The value furthest from its usual size made the count too large.
            let by_t = t_end / default_end;
            let by_dt = 0.002 / opts.dt;
            let by_sub = opts.substeps as f64;
            let field = if by_sub >= by_t.max(by_dt) && opts.substeps > 1 {
                "substeps"
            } else if by_t > by_dt {
                "t-end"
            } else {
                "dt"
            };
            Error::param(
                field,
                format!(
                    "t-end {t_end} s with dt {} s and {} substeps gives {count:.3e} {what}, at most {max:.0e}",
                    opts.dt, opts.substeps
                ),
            )
        };
        if n + 1.0 > MAX_GRID_POINTS as f64 {
            return Err(blame("grid points", n + 1.0, MAX_GRID_POINTS as f64));
        }
        let steps = n * opts.substeps as f64;
        if opts.method != Method::Rk45 && steps > MAX_STEPS {
            return Err(blame("steps", steps, MAX_STEPS));
        }
        let grid = Grid::new(0.0, t_end, opts.dt)?;
        let stride = output_stride(opts.output_interval, opts.dt, "output-interval")?;
        let rows = grid.n.div_ceil(stride) + 1;
        let bytes = rows as f64 * (56.0 + 8.0 * sc.bridge.n_modes as f64);
        if bytes > MAX_RECORD_BYTES {
            return Err(Error::param(
                if opts.output_interval.is_some() { "output-interval" } else { "dt" },
                format!(
                    "recording {rows} rows would take {:.1} GB: record less often (output-interval)",
                    bytes / 1e9
                ),
            ));
        }
        Ok(Plan {
            grid,
            stride,
            rows,
            steps,
            crossing: sc.exit_time().map(|_| sc.bridge.length / sc.speed()),
            adjusted: (grid.dt / opts.dt - 1.0).abs() > 1e-3,
        })
    }

    /// Warnings about the resolution of the crossing and of the highest mode.
    pub fn warnings(&self, sc: &Scenario, opts: &SimOptions) -> Vec<String> {
        let mut out = Vec::new();
        let g = &self.grid;
        if self.adjusted {
            out.push(format!(
                "dt = {} s does not divide the run 0..{} s: the grid uses {} steps of {:.6} s",
                opts.dt,
                g.t_end(),
                g.n,
                g.dt
            ));
        }
        let fixed = opts.method != Method::Rk45;
        let h = g.dt / opts.substeps as f64;
        if let Some(tc) = self.crossing {
            let (step, what) = if fixed {
                (h, "steps")
            } else {
                (g.dt, "grid points")
            };
            if tc / step < MIN_STEPS_PER_CROSSING {
                out.push(format!(
                    "the crossing ({tc:.3} s on the span) gets only {:.1} {what} of {step:.3e} s: the response and the summary are meaningless; use dt <= {:.3e} s",
                    tc / step,
                    tc / 50.0
                ));
            }
        }
        if fixed {
            out.extend(mode_resolution(sc, opts, h));
        }
        out
    }
}

/// Grid points per recorded row for `interval` on a grid of step `dt` (1 when None).
pub fn output_stride(interval: Option<f64>, dt: f64, field: &str) -> Result<usize> {
    let Some(o) = interval else { return Ok(1) };
    if !(o.is_finite() && o > 0.0) {
        return Err(Error::param(
            field,
            format!("must be a finite interval > 0, got {o}"),
        ));
    }
    let k = (o / dt).round();
    if k < 1.0 || (k * dt - o).abs() > 1e-6 * o {
        return Err(Error::param(
            field,
            format!("{o} s must be a whole multiple of the step {dt} s"),
        ));
    }
    Ok(k as usize)
}

/// The highest mode of the model (modal: mode N; FE: mode 1, its element modes are not meant to
/// be resolved) and the vehicle, against a fixed step `h`.
fn mode_resolution(sc: &Scenario, opts: &SimOptions, h: f64) -> Option<String> {
    let b = &sc.bridge;
    let top = match opts.bridge {
        BridgeKind::Modal => b.n_modes,
        BridgeKind::Fe(_) => 1,
    };
    let per_period = |w: f64| 2.0 * std::f64::consts::PI / (w * h);
    let resolved = (1..=top)
        .take_while(|&n| per_period(b.omega(n)) >= MIN_STEPS_PER_PERIOD)
        .count();
    if resolved == top {
        return None;
    }
    let w = b.omega(top);
    let which = if top == 1 {
        "mode 1 poorly".to_string()
    } else if resolved == 0 {
        format!("modes 1-{top} poorly")
    } else {
        format!(
            "modes {}-{top} poorly (1-{resolved} are resolved)",
            resolved + 1
        )
    };
    Some(format!(
        "step dt/substeps = {h:.3e} s resolves {which}: mode {top} ({} Hz) gets {:.2} steps per period (>= {MIN_STEPS_PER_PERIOD} keep its period error near 3 %); use steps <= {:.3e} s or fewer modes",
        crate::cosim::short(w / (2.0 * std::f64::consts::PI)),
        per_period(w),
        2.0 * std::f64::consts::PI / (w * MIN_STEPS_PER_PERIOD)
    ))
}

/// Steps per period of the RailCar's contact mode (the wheelsets on their contact springs,
/// about 162 Hz) below which a fixed-step run warns; the bridge's modes are checked by
/// [`Plan::warnings`].
fn contact_resolution(sys: &RailCarSystem, opts: &SimOptions, dt: f64) -> Option<String> {
    if opts.method == Method::Rk45 {
        return None;
    }
    let h = dt / opts.substeps as f64;
    let w = sys.omega_contact();
    let per_period = 2.0 * std::f64::consts::PI / (w * h);
    (per_period < MIN_STEPS_PER_PERIOD).then(|| {
        format!(
            "step dt/substeps = {h:.3e} s resolves the RailCar's contact mode ({:.0} Hz, the wheelsets on k_h) with {per_period:.2} steps per period: the contact forces are poor (the bridge may still be fine); use steps <= {:.3e} s (--substeps {})",
            w / (2.0 * std::f64::consts::PI),
            2.0 * std::f64::consts::PI / (w * MIN_STEPS_PER_PERIOD),
            (MIN_STEPS_PER_PERIOD * opts.substeps as f64 / per_period).ceil()
        )
    })
}

/// The vehicle's fastest mode against a fixed step `h`: with a wheel the body and wheel on the
/// track (the contact mode, ~170 Hz for the wheel preset), which the contact force follows.
fn wheel_resolution(sc: &Scenario, h: f64) -> Option<String> {
    let v = &sc.vehicle;
    if !v.has_wheel() {
        return None;
    }
    let w = v.omega_max();
    let per_period = 2.0 * std::f64::consts::PI / (w * h);
    (per_period < MIN_STEPS_PER_PERIOD).then(|| {
        format!(
            "step dt/substeps = {h:.3e} s resolves the wheel's contact mode poorly: {} Hz (body and wheel on the track, k_h = {:e} N/m) gets {per_period:.2} steps per period (>= {MIN_STEPS_PER_PERIOD} keep its period error near 3 %), so the contact force and any lift-off are wrong; use steps <= {:.3e} s or --method rk45",
            crate::cosim::short(w / (2.0 * std::f64::consts::PI)),
            v.contact_stiffness,
            2.0 * std::f64::consts::PI / (w * MIN_STEPS_PER_PERIOD)
        )
    })
}

/// Names of the RailCar columns of a train of `cars`: body bounce and pitch, the four wheel
/// forces of each car (`z_c`, `theta_c`, `F1` … `F4` for one car, `car2.z_c` … for several),
/// and `lifted`, the wheelsets off the rail.
pub fn railcar_columns(cars: usize) -> Vec<String> {
    let mut names = Vec::new();
    for c in 1..=cars {
        let p = if cars == 1 {
            String::new()
        } else {
            format!("car{c}.")
        };
        names.push(format!("{p}z_c"));
        names.push(format!("{p}theta_c"));
        for k in 1..=4 {
            names.push(format!("{p}F{k}"));
        }
    }
    names.push("lifted".into());
    names
}

/// The static midspan deflection of the scenario's RailCar train (its axle loads, exact beam).
fn railcar_static(sc: &Scenario) -> f64 {
    let car = &sc.railcar;
    let offsets: Vec<f64> = (0..sc.cars.max(1))
        .flat_map(|c| car.wheel_offsets().map(|e| e + c as f64 * sc.car_length))
        .collect();
    crate::physics::railcar_coupled::static_midspan_peak(
        &sc.bridge,
        &offsets,
        car.static_load(sc.g),
    )
}

/// Integrates the RailCar train over `grid` into `rec` with lift-off and touch-down as events
/// (gaps checked every step of RK4/Newmark, and for RK45 every eighth of the contact period);
/// returns the events.
fn integrate_railcar(
    sys: &mut RailCarSystem,
    grid: &Grid,
    opts: &SimOptions,
    rec: &mut Recorder,
) -> Result<Vec<SwitchEvent>> {
    let nd = sys.n_dof();
    let nq = match opts.bridge {
        BridgeKind::Modal => sys.n_beam(),
        BridgeKind::Fe(_) => 0,
    };
    let per_interval = match opts.method {
        Method::Rk45 => {
            let h = 2.0 * std::f64::consts::PI / (8.0 * sys.omega_contact());
            (grid.dt / h).ceil().max(1.0) as usize
        }
        _ => opts.substeps,
    };
    let monitor = Monitor {
        per_interval,
        ..Default::default()
    };
    let observer = sys.clone();
    let cars = sys.cars();
    let mut forces = vec![0.0; 4 * cars];
    let mut extra = vec![0.0; 6 * cars + 1];
    let mut obs = |t: f64, y: &[f64]| {
        observer.contact_forces(t, y, &mut forces);
        for c in 0..cars {
            let o = observer.car_dof(c);
            extra[6 * c] = y[o];
            extra[6 * c + 1] = y[o + 1];
            extra[6 * c + 2..6 * c + 6].copy_from_slice(&forces[4 * c..4 * c + 4]);
        }
        extra[6 * cars] = forces.iter().filter(|f| **f == 0.0).count() as f64;
        rec.push_with(observer.outputs(t, y), &y[..nq], &extra)
    };
    let y0 = vec![0.0; 2 * nd];
    match opts.method {
        Method::Rk45 => {
            let mut adv = switching::dopri5_advance(dopri5_options(opts));
            switching::integrate(sys, &y0, grid, &monitor, &mut adv, &mut obs)
        }
        Method::Rk4 => {
            let mut adv = switching::rk4_advance();
            switching::integrate(sys, &y0, grid, &monitor, &mut adv, &mut obs)
        }
        Method::Newmark => {
            let mut adv = switching::newmark_advance(opts.newmark);
            switching::integrate(sys, &y0, grid, &monitor, &mut adv, &mut obs)
        }
    }
}

/// RK45 on stiff modes: refused when even its stability-limited step count exceeds the step
/// budget, warned about up front when that count is large (minutes of work).
fn check_stiff<P: OdeProblem>(
    sys: &P,
    grid: &Grid,
    opts: &SimOptions,
    sc: &Scenario,
    warn: &mut dyn FnMut(&str),
) -> Result<()> {
    if opts.method != Method::Rk45 {
        return Ok(());
    }
    let y0 = vec![0.0; sys.dim()];
    let rho = crate::solvers::spectral_radius_over(sys, grid, &y0);
    let least = dopri5::stability_limited_steps(rho, grid.t_end() - grid.t0);
    let model = match opts.bridge {
        BridgeKind::Modal => format!("{} modes", sc.bridge.n_modes),
        BridgeKind::Fe(o) => format!("FE bridge of {} elements", o.elements),
    };
    let what = format!(
        "rk45 on the {model} is held back by the stiff highest mode (|λ| ≈ {rho:.3e} 1/s): steps <= {:.2e} s, at least {least:.2e} of them",
        dopri5::STABILITY_BOUND / rho
    );
    let better = format!(
        "newmark is unconditionally stable and needs only the {} grid steps{}",
        grid.n,
        match opts.bridge {
            BridgeKind::Modal => " (vbi cosim advances every mode by its exact step)",
            BridgeKind::Fe(_) => "",
        }
    );
    let budget = dopri5::Options::default().max_steps as f64;
    if least > budget {
        return Err(Error::param(
            "method",
            format!("{what}, over the budget of {budget:.0e}; {better}"),
        ));
    }
    if least * sys.dim() as f64 > WARN_RK45_WORK {
        warn(&format!("{what} (this takes a while); {better}"));
    }
    Ok(())
}

/// Records every `stride`-th grid point into a [`TimeSeries`], summarizes every one, and
/// reports progress about every 0.1 %.
struct Recorder<'a> {
    ts: TimeSeries,
    summary: SummaryBuilder,
    /// (time, contact, lost) of every located loss and return of wheel contact.
    changes: Vec<(f64, usize, bool)>,
    stride: usize,
    n: usize,
    i: usize,
    tick: usize,
    progress: Option<&'a mut dyn FnMut(f64)>,
}

impl<'a> Recorder<'a> {
    fn new(
        sc: &Scenario,
        kind: VehicleKind,
        opts: &SimOptions,
        plan: &Plan,
        progress: &'a mut dyn FnMut(f64),
    ) -> Self {
        let nq = match opts.bridge {
            BridgeKind::Modal => sc.bridge.n_modes,
            BridgeKind::Fe(_) => 0,
        };
        let extra_names = match kind {
            VehicleKind::RailCar => railcar_columns(sc.cars),
            _ => Vec::new(),
        };
        Recorder {
            ts: TimeSeries {
                rows: Vec::with_capacity(plan.rows),
                modal: Vec::with_capacity(plan.rows * nq),
                extra: Vec::with_capacity(plan.rows * extra_names.len()),
                extra_names,
                wheel: kind == VehicleKind::Oscillator && sc.vehicle.has_wheel(),
            },
            summary: SummaryBuilder::new(sc, kind),
            changes: Vec::new(),
            stride: plan.stride,
            n: plan.grid.n,
            i: 0,
            tick: (plan.grid.n / 1000).max(1),
            progress: Some(progress),
        }
    }

    /// Grid point `self.i` with its outputs and modal coordinates (empty for FE).
    fn push(&mut self, o: Outputs, q: &[f64]) {
        self.push_with(o, q, &[])
    }

    /// [`Recorder::push`] with the model's further columns.
    fn push_with(&mut self, o: Outputs, q: &[f64], extra: &[f64]) {
        self.summary.push(&o);
        if self.i % self.stride == 0 || self.i == self.n {
            self.ts.rows.push(o);
            self.ts.modal.extend_from_slice(q);
            self.ts.extra.extend_from_slice(extra);
        }
        if self.i % self.tick == 0 {
            if let Some(p) = self.progress.as_mut() {
                p(self.i as f64 / self.n as f64);
            }
        }
        self.i += 1;
    }

    fn finish(mut self) -> (TimeSeries, Summary) {
        if let Some(p) = self.progress.as_mut() {
            p(1.0);
        }
        let t_end = self.ts.rows.last().map_or(0.0, |r| r.t);
        let mut s = self.summary.finish();
        if s.contact.wheels {
            s.contact = ContactLoss {
                per_car: s.contact.per_car,
                ..ContactLoss::from_changes(&self.changes, t_end, true)
            };
        }
        (self.ts, s)
    }

    /// Records the events of a run as losses (a falling event function) and returns of contact
    /// of the contacts `wheels` (event i is wheel i).
    fn events(&mut self, events: &[crate::solvers::Event], wheels: &[usize]) {
        self.changes
            .extend(events.iter().map(|e| (e.t, wheels[e.index], !e.rising)));
    }
}

fn dopri5_options(opts: &SimOptions) -> dopri5::Options {
    dopri5::Options {
        rtol: opts.rtol,
        atol: opts.atol,
        ..Default::default()
    }
}

/// Seconds per step and per DOF² of Newmark on the dense modal system (assembly, matrix-vector
/// products and GMRES with a frozen LU; measured 4–7e-8 s at 1001 DOFs on a 2-core VM).
const DENSE_SECONDS_PER_DOF2: f64 = 5e-8;

/// A warning with an estimate when Newmark on the dense modal system will take more than 10 s.
fn dense_cost_warning(dofs: usize, steps: usize) -> Option<String> {
    let seconds = DENSE_SECONDS_PER_DOF2 * (dofs * dofs) as f64 * steps as f64;
    (seconds > 10.0).then(|| {
        format!(
            "newmark on the modal bridge works on dense {dofs}×{dofs} matrices (O(N²) per step): about {:.0} s for {steps} steps; fewer modes (those the load excites) or vbi cosim (exact modal steps) are faster",
            seconds
        )
    })
}

/// Refuses a conditionally stable Newmark-β (β < γ/2) above its limit ω h ≤ 1/√(γ/2 − β).
fn check_newmark_stable<P: OdeProblem>(sys: &P, grid: &Grid, opts: &SimOptions) -> Result<()> {
    let nm = opts.newmark;
    if nm.beta >= nm.gamma / 2.0 {
        return Ok(());
    }
    let h = grid.dt / opts.substeps as f64;
    let rho = crate::solvers::spectral_radius_over(sys, grid, &vec![0.0; sys.dim()]);
    let limit = 1.0 / (nm.gamma / 2.0 - nm.beta).sqrt() / 1.1;
    if rho * h > limit {
        return Err(Error::param(
            "dt",
            format!(
                "Newmark with beta = {} < gamma/2 is only conditionally stable: the fastest mode (ω ≈ {rho:.3e} rad/s) needs steps <= {:.3e} s, dt/substeps is {h:.3e} s; use substeps >= {} or beta >= gamma/2",
                nm.beta,
                limit / rho,
                (grid.dt * rho / limit).ceil()
            ),
        ));
    }
    Ok(())
}

/// Integrates the modal system over `grid` into `rec`.
fn integrate_modal(
    sys: &CoupledSystem,
    grid: &Grid,
    opts: &SimOptions,
    rec: &mut Recorder,
) -> Result<()> {
    let nd = sys.n_dof();
    let nq = sys.bridge.n_modes();
    let y0 = vec![0.0; 2 * nd];
    let mut events = Vec::new();
    let on_event = |e: &crate::solvers::Event| events.push(*e);
    match opts.method {
        Method::Rk45 => {
            let observe = |t, y: &[f64]| rec.push(sys.outputs(t, y), &y[..nq]);
            dopri5::integrate_events(sys, &y0, grid, &dopri5_options(opts), observe, on_event)?;
        }
        Method::Rk4 => {
            let observe = |t, y: &[f64]| rec.push(sys.outputs(t, y), &y[..nq]);
            rk4::integrate_events(sys, &y0, grid, opts.substeps, observe, on_event)?;
        }
        Method::Newmark => {
            let mut structured = sys.clone();
            newmark::integrate_events(
                &mut structured,
                opts.newmark,
                &y0[..nd],
                &y0[nd..],
                grid,
                opts.substeps,
                |t, u, v, a| rec.push(sys.outputs_with(t, u, v, a), &u[..nq]),
                on_event,
            )?;
        }
    }
    rec.events(&events, sys.wheel_contacts());
    Ok(())
}

/// Integrates the FE system over `grid` into `rec` (no modal columns).
fn integrate_fe(
    sys: FeCoupledSystem,
    grid: &Grid,
    opts: &SimOptions,
    rec: &mut Recorder,
) -> Result<()> {
    let nd = sys.n_dof();
    let y0 = vec![0.0; 2 * nd];
    let wheels = sys.wheel_contacts().to_vec();
    let mut events = Vec::new();
    let on_event = |e: &crate::solvers::Event| events.push(*e);
    match opts.method {
        Method::Rk45 => {
            let observe = |t, y: &[f64]| rec.push(sys.outputs(t, y), &[]);
            dopri5::integrate_events(&sys, &y0, grid, &dopri5_options(opts), observe, on_event)?;
        }
        Method::Rk4 => {
            let observe = |t, y: &[f64]| rec.push(sys.outputs(t, y), &[]);
            rk4::integrate_events(&sys, &y0, grid, opts.substeps, observe, on_event)?;
        }
        Method::Newmark => {
            let observer = sys.clone();
            let mut sys = sys;
            newmark::integrate_events(
                &mut sys,
                opts.newmark,
                &y0[..nd],
                &y0[nd..],
                grid,
                opts.substeps,
                |t, u, v, a| rec.push(observer.outputs_with(t, u, v, a), &[]),
                on_event,
            )?;
        }
    }
    rec.events(&events, &wheels);
    Ok(())
}

/// Integrates an already-built modal system over `grid`, recording every grid point.
pub fn run(sys: CoupledSystem, grid: &Grid, opts: &SimOptions) -> Result<TimeSeries> {
    let mut rec = bare_recorder(grid, sys.bridge.n_modes());
    integrate_modal(&sys, grid, opts, &mut rec)?;
    Ok(rec.ts)
}

/// Integrates an already-built FE system over `grid`, recording every grid point.
pub fn run_fe(sys: FeCoupledSystem, grid: &Grid, opts: &SimOptions) -> Result<TimeSeries> {
    let mut rec = bare_recorder(grid, 0);
    integrate_fe(sys, grid, opts, &mut rec)?;
    Ok(rec.ts)
}

fn bare_recorder(grid: &Grid, nq: usize) -> Recorder<'static> {
    Recorder {
        ts: TimeSeries {
            rows: Vec::with_capacity(grid.n + 1),
            modal: Vec::with_capacity((grid.n + 1) * nq),
            ..Default::default()
        },
        summary: SummaryBuilder::new(&Scenario::default(), VehicleKind::Force),
        changes: Vec::new(),
        stride: 1,
        n: grid.n,
        i: 0,
        tick: usize::MAX,
        progress: None,
    }
}
