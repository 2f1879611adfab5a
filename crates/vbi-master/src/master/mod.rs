//! The co-simulation master algorithm: components, connections, Jacobi and Gauss–Seidel macro
//! steps with input extrapolation of order 0, 1, 2; iterative, quasi-Newton and interface-Jacobian
//! coupling with rollback; adaptive macro steps; energy residuals.
//!
//! The master is generic over [`CoSimSlave`] (implemented by [`crate::importer::Instance`] and by
//! in-process mocks in the tests). One macro step from t_k to t_{k+1} = t_k + H:
//!
//! - **Exchange at t_k** (already done): every connected input holds the source's output at t_k.
//!   Outputs with direct feedthrough (the Vehicle's `contact.F` depends on `contact.w`) are made
//!   consistent by a plan built from the ModelStructure dependencies (each input set and each
//!   output read once, in feedthrough order); when the dependencies form a loop, by `sweeps`
//!   passes over the components in `order` (set inputs, read outputs).
//! - **Jacobi**: each input gets the derivatives (orders 1..p) of the polynomial through the last p+1
//!   exchanged values of its source ([`fmi2SetRealInputDerivatives`]); all components step.
//! - **Gauss–Seidel**: components step in `order`; an input whose source has already stepped gets
//!   the polynomial through the source's new value at t_{k+1} and the last p exchanged values
//!   (interpolation; p = 0 holds the new value); the others are extrapolated as in Jacobi.
//! - **Exchange at t_{k+1}**, then the chosen outputs are recorded if t_{k+1} is on the output grid.
//!
//! Restart times are points where inputs are not smooth (a contact leaving the span: the contact
//! velocity jumps). The master ends a macro step just after such a time (so that the exchanged
//! values are the ones after the event), does not interpolate across it, and restarts the
//! extrapolation history there. Without that the kink limits every scheme to first order.
//!
//! Start-up: the first p steps have fewer than p + 1 past values and use the order available. That
//! does not lower the global order when the inputs start smoothly from rest (a vehicle entering the
//! span: w ~ t³); otherwise `output_derivatives` supplies the derivatives from the first step.
//!
//! # Parts
//!
//! [`Master`] is composed of parts with one job each:
//!
//! | part | job |
//! |---|---|
//! | `topology::Topology` | options, stepping order and connections validated once, as ports |
//! | `plan::ExchangePlan` | the one exchange path: the set/get calls of a communication point over one flat buffer (dependency plan or sweeps) |
//! | `inputs::Inputs` | one input polynomial per connection, sent before the destination steps |
//! | `history::History` | past exchanged values (and output derivatives), the extrapolation and interpolation polynomials |
//! | `recorder::Recorder` | chosen outputs at the output-grid points, into preallocated rows |
//! | `schedule::Schedule` | the communication points (grid + restart points) |
//! | `interface::Scales` | per connection: tolerances, scales, largest error estimate |
//! | `implicit::Iteration`, `accel::Accelerator` | the iterations' unknowns and their updates |
//! | `jacobian::InterfaceJacobian`, `secant::Secant` | step-response sensitivities chained over the order, the interface solve and its secant correction |
//! | `adaptive::Clock` | the adaptive step's points and PI controller |
//! | `energy::Energy` | the power bonds' energy residuals and NEPCE offsets |
//!
//! A macro step is two phases. *Advance*: for each component in stepping order, its input
//! polynomials (predicted from the history), `fmi2SetReal` of values that
//! differ from what it holds, `fmi2SetRealInputDerivatives`, `fmi2DoStep` (and, Gauss–Seidel,
//! reading the outputs a later component interpolates); then the exchange at t_{k+1}. *Accept*:
//! record the row, push the exchanged values into the history, read output derivatives, move
//! to the next point. Advance changes no part but the slaves and the exchange buffer, so a
//! scheme that restores the slaves' states (and the exchange plan) can advance again with other
//! input polynomials before it accepts: iterative coupling, quasi-Newton updates of the
//! interface values and rejected adaptive steps all fit between the two phases.
//!
//! # Coupling schemes ([`Coupling`])
//!
//! - **Explicit** (the default): the above, each component steps once per macro step.
//! - **Iterative** and **IQN-ILS** (`implicit`): the step is saved (every slave's
//!   fmi2GetFMUstate and the plan's values), then repeated with inputs interpolated (order p)
//!   through an iterate of the end values, updated by relaxation (constant or Aitken) or by
//!   interface quasi-Newton (`accel`), until every connection's residual is within
//!   atol + rtol · scale (`interface`); a step that does not converge is an error.
//! - **Jacobian** (`jacobian`): a first sweep from the extrapolated end values, the slaves'
//!   step-response sensitivities (fmi2GetDirectionalDerivative; Gauss–Seidel: chained over
//!   the stepping order, the unknowns only the cut connections), one linear solve of the
//!   interface problem, a corrected sweep (quasi-Newton where the first is not enough).
//! - **Adaptive** macro steps (`adaptive`) with any scheme: a local error estimate from the
//!   inputs' defects, a PI controller, rejected steps rolled back, landing exactly on restart
//!   times. Iterated schemes and adaptive steps also put a point just before each restart time.
//!
//! Every accepted step updates the run's [`Stats`] and, for each [`PowerBond`], the energy
//! residual (`energy`; optionally fed back, NEPCE).
//!
//! All buffers are allocated in [`Master::new`]; [`Master::step`] does not allocate (an
//! adaptive run that takes more steps than foreseen grows the recorder's rows).
//!
//! [`fmi2SetRealInputDerivatives`]: crate::importer::Instance::set_real_input_derivatives

mod accel;
mod adaptive;
mod energy;
mod history;
mod implicit;
mod inputs;
mod interface;
mod jacobian;
pub mod mock;
mod modifier;
mod options;
mod plan;
mod recorder;
mod schedule;
mod secant;
mod slave;
mod stats;
pub mod system;
mod topology;

pub use energy::BondEnergy;
pub use options::{
    AdaptiveOptions, Algorithm, Coupling, IterationOptions, MasterOptions, PowerBond, Relaxation,
};
pub use slave::CoSimSlave;
pub use stats::Stats;

use adaptive::Clock;
use energy::Energy;
use history::History;
use implicit::Iteration;
use inputs::{InputPoly, Inputs};
use interface::Scales;
use jacobian::InterfaceJacobian;
use plan::{ExchangePlan, PlanSnapshot};
use recorder::Recorder;
use schedule::{Interval, Schedule};
use topology::Topology;
use vbi_core::Grid;
use vbi_core::Result;

/// A connection between two components by index and variable name.
#[derive(Clone, Debug, PartialEq)]
pub struct Link {
    pub from: (usize, String),
    pub to: (usize, String),
}

/// Where the input polynomials of a component's step come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Source {
    /// Extrapolated from the history (Gauss–Seidel: interpolated through new values).
    Predicted,
    /// Interpolated through the iterate of the end values (`Master::guess`).
    Guess,
}

/// The master over slaves `S` (see the module docs for its parts and phases).
pub struct Master<S: CoSimSlave> {
    slaves: Vec<S>,
    topo: Topology,
    /// Components in the order they step: `order` (Jacobi without an exchange plan: index order).
    step_order: Vec<usize>,
    /// Per component: read its exchanged outputs right after its step (Gauss–Seidel: a later
    /// component interpolates from them, or the sweeps exchange starts from them).
    read_after_step: Vec<bool>,
    plan: ExchangePlan,
    inputs: Inputs,
    history: History,
    recorder: Recorder,
    schedule: Schedule,
    grid: Grid,
    output_derivatives: bool,
    opts: MasterOptions,
    /// Explicit coupling on the fixed grid: the plain advance / accept path.
    fast: bool,
    /// `fast` with nothing measured at acceptance (no energy, estimate or NEPCE): the row and
    /// the history alone.
    lean: bool,
    /// The local error estimate is tracked ([`MasterOptions::estimate`], NEPCE or adaptive).
    estimating: bool,
    scales: Scales,
    /// The plan's values at the start of the step (rollback), when the scheme rolls back.
    snapshot: Option<PlanSnapshot>,
    /// The state of the iterated schemes, boxed: taken out of the master for each step, it
    /// moves as a pointer (the state itself is a few hundred bytes).
    iteration: Option<Box<Iteration>>,
    jacobian: Option<Box<InterfaceJacobian>>,
    clock: Option<Clock>,
    energy: Energy,
    /// Per connection: the end value the inputs are interpolated through (`Source::Guess`) and
    /// an offset added to the input (Jacobian scheme's solution, NEPCE correction).
    guess: Vec<f64>,
    shift: Vec<f64>,
    shifting: bool,
    source: Source,
    /// Per connection: whether its destination is sent input polynomials (else it holds the
    /// exchanged value).
    dst_sends: Vec<bool>,
    stats: Stats,
    calls_at_start: (u64, u64),
}

impl<S: CoSimSlave> Master<S> {
    /// Builds the master: resolves `links` and `records` (component index, output name) and
    /// preallocates every buffer for the communication points of `grid` (plus restart points).
    /// The slaves must be initialized (after `fmi2ExitInitializationMode`) at `grid.t0`.
    pub fn new(
        slaves: Vec<S>,
        links: &[Link],
        records: &[(usize, String)],
        grid: Grid,
        opts: MasterOptions,
    ) -> Result<Self> {
        let topo = Topology::new(&slaves, links, &opts)?;
        options::check(&slaves, &opts, &topo.ports)?;
        let recorded = topo.recorded(&slaves, records)?;
        let plan = ExchangePlan::new(&slaves, &topo, &recorded, opts.sweeps);
        let (gs, p) = (opts.algorithm == Algorithm::GaussSeidel, opts.extrapolation);
        let sweeping = !plan.by_dependencies();
        let fast = opts.coupling == Coupling::Explicit && opts.adaptive.is_none();
        // Values are compared with what an FMU holds only where they can differ from what the
        // exchange has just set: a sweeps exchange, a Gauss–Seidel hold of new values, and every
        // input of a scheme that sends values of its own (iterates, offsets).
        let own_values = !fast || opts.nepce;
        let check_values: Vec<bool> = (topo.ports.iter())
            .map(|port| own_values || sweeping || (gs && p == 0 && port.has_interp))
            .collect();
        let read_after_step = (topo.ports.iter())
            .map(|port| gs && !port.out_vrs.is_empty() && (port.feeds_later || sweeping))
            .collect();
        let step_order = match gs || !sweeping {
            true => topo.order.clone(),
            false => (0..slaves.len()).collect(),
        };
        let n_conns = topo.conns.len();
        let scales = Scales::new(n_conns, &opts.iteration.atol, &opts.iteration.nominal)?;
        let history = History::new(&slaves, &topo, p, opts.output_derivatives);
        let inputs = Inputs::new(&topo.ports, n_conns, p, check_values);
        let dst_sends = (topo.conns.iter()).map(|c| inputs.sends(c.dst)).collect();
        let schedule = Schedule::new(&grid, &opts.restart_times, !fast);
        let clock = opts
            .adaptive
            .map(|a| Clock::new(&grid, &opts.restart_times, a, p));
        let rows = clock.as_ref().map_or(grid.n + 1, |c| c.expected_rows());
        let recorder = Recorder::new(&recorded, &plan, slaves.len(), rows);
        let iteration = Iteration::new(&topo, &opts).map(Box::new);
        let jacobian = (opts.coupling == Coupling::Jacobian)
            .then(|| Box::new(InterfaceJacobian::new(&topo, opts.algorithm)));
        let snapshot = (!fast).then(|| plan.snapshot());
        let energy = Energy::new(&opts.power_bonds, opts.nepce);
        let calls_at_start = total_calls(&slaves);
        Ok(Master {
            slaves,
            step_order,
            read_after_step,
            plan,
            inputs,
            history,
            recorder,
            schedule,
            grid,
            output_derivatives: opts.output_derivatives,
            fast,
            lean: fast && energy.is_empty() && !opts.estimate && !opts.nepce,
            estimating: opts.estimate || opts.nepce || opts.adaptive.is_some(),
            scales,
            snapshot,
            iteration,
            jacobian,
            clock,
            energy,
            guess: vec![0.0; n_conns],
            shift: vec![0.0; n_conns],
            shifting: opts.coupling == Coupling::Jacobian || opts.nepce,
            source: Source::Predicted,
            dst_sends,
            stats: Stats::default(),
            calls_at_start,
            topo,
            opts,
        })
    }

    /// The slaves (for parameters, states, logs after a run).
    pub fn slaves(&self) -> &[S] {
        &self.slaves
    }
    pub fn slaves_mut(&mut self) -> &mut [S] {
        &mut self.slaves
    }
    /// The output grid (adaptive runs: its start, end and first step).
    pub fn grid(&self) -> &Grid {
        &self.grid
    }
    /// Recorded values: row i (time `times()[i]`; the grid's points for a fixed step, every
    /// accepted point of an adaptive run) holds one value per record.
    pub fn rows(&self) -> &[f64] {
        self.recorder.rows()
    }
    /// The times of the recorded rows.
    pub fn times(&self) -> &[f64] {
        self.recorder.times()
    }
    /// Number of recorded columns.
    pub fn n_cols(&self) -> usize {
        self.recorder.n_cols()
    }
    /// Number of macro steps (communication intervals) in a full run (adaptive: taken so far).
    pub fn n_steps(&self) -> usize {
        match &self.clock {
            None => self.schedule.n_steps(),
            Some(_) => self.stats.steps,
        }
    }
    /// The fixed-step communication points: the grid plus points at each restart time.
    pub fn communication_points(&self) -> &[f64] {
        self.schedule.points()
    }
    /// True when the run has reached the end of the grid.
    pub fn done(&self) -> bool {
        match &self.clock {
            None => self.schedule.done(),
            Some(c) => c.done(),
        }
    }
    /// True when the exchange follows the outputs' dependencies (no feedthrough loop).
    pub fn has_exchange_plan(&self) -> bool {
        self.plan.by_dependencies()
    }
    /// The options the master runs with.
    pub fn options(&self) -> &MasterOptions {
        &self.opts
    }
    /// `source.var -> destination.var` of each connection.
    pub fn connection_names(&self) -> &[String] {
        &self.topo.names
    }
    /// Statistics of the run so far (FMI calls counted by the slaves since the master was made;
    /// the estimate relative to each connection's scale now; NaN when not tracked, see
    /// [`MasterOptions::estimate`]).
    pub fn stats(&self) -> Stats {
        let (calls, steps) = total_calls(&self.slaves);
        let mut s = match self.fast {
            true => self.schedule.stats(),
            false => self.stats,
        };
        s.fmi_calls = calls - self.calls_at_start.0;
        s.fmi_steps = steps - self.calls_at_start.1;
        s.estimate = match self.estimating {
            false => f64::NAN,
            true => self.scales.relative_defect(),
        };
        s
    }

    /// Per connection: the largest local error estimate of an accepted step (in the
    /// connection's units; see [`Stats::estimate`]).
    pub fn defects(&self) -> Vec<f64> {
        (0..self.topo.conns.len())
            .map(|ci| self.scales.defect(ci))
            .collect()
    }
    /// The energy balance of each power bond so far.
    pub fn energy(&self) -> &[BondEnergy] {
        self.energy.report()
    }

    /// Initial exchange at t0 and the first recorded row. Called by [`Master::step`] if needed.
    pub fn start(&mut self) -> Result<()> {
        if !self.history.is_empty() {
            return Ok(());
        }
        self.plan.run(&mut self.slaves, true)?;
        let t0 = self.schedule.t0();
        let (plan, history, scales) = (&mut self.plan, &mut self.history, &mut self.scales);
        let track = |ci, _, yn| scales.accept(ci, yn, 0.0);
        commit(
            plan,
            history,
            &mut self.recorder,
            &mut self.slaves,
            t0,
            false,
            Some(0),
            track,
        )?;
        if self.output_derivatives {
            self.history.fetch_output_derivatives(&mut self.slaves)?;
        }
        Ok(())
    }

    /// One macro step; returns false when the run is complete.
    pub fn step(&mut self) -> Result<bool> {
        if self.history.is_empty() {
            self.start()?;
        }
        if !self.fast {
            return self.step_rolling();
        }
        let Some(iv) = self.schedule.interval() else {
            return Ok(false);
        };
        if self.opts.nepce {
            self.nepce_offsets(&iv);
        }
        self.advance(&iv)?;
        self.schedule.advance();
        self.accept(&iv, 1)?;
        Ok(!self.schedule.at_end())
    }

    /// Runs to the end of the grid. (Never inlined: `*Master*run*` is the symbol that callgrind
    /// measurements of the stepping loop collect.)
    #[inline(never)]
    pub fn run(&mut self) -> Result<()> {
        while self.step()? {}
        Ok(())
    }

    /// Gives the slaves back (e.g. to terminate them).
    pub fn into_slaves(self) -> Vec<S> {
        self.slaves
    }

    /// The input polynomials of component `c` for the step `iv`: from the history (extrapolated,
    /// or, Gauss–Seidel, a source that steps first, not across a restart: interpolated through
    /// the source's new value, read after that source's step), or interpolated through the
    /// iterate of the end values; plus the offsets of the Jacobian scheme or NEPCE.
    #[inline(always)]
    fn predict(&mut self, c: usize, iv: &Interval) {
        let port = &self.topo.ports[c];
        let interp = port.has_interp && !iv.restart;
        let guess = self.source == Source::Guess && !iv.restart;
        for &ci in &port.in_conn {
            let mut poly = if interp && self.topo.conns[ci].interp {
                self.history
                    .interpolation(ci, self.plan.source_value(ci), iv.tn)
            } else if guess {
                self.history.interpolation(ci, self.guess[ci], iv.tn)
            } else {
                self.history.extrapolation(ci)
            };
            if self.shifting {
                poly.u0 += self.shift[ci];
            }
            self.inputs.poly[ci] = poly;
        }
    }

    /// The advance phase: every component steps over `iv` from its input polynomials, then the
    /// exchange at `iv.tn`. Nothing but the slaves and the exchange buffer changes.
    #[inline]
    fn advance(&mut self, iv: &Interval) -> Result<()> {
        for i in 0..self.step_order.len() {
            self.step_component(self.step_order[i], iv)?;
        }
        self.plan.run(&mut self.slaves, false)
    }

    /// Predicts and sends component `c`'s inputs and steps it over `iv`.
    #[inline(always)]
    fn step_component(&mut self, c: usize, iv: &Interval) -> Result<()> {
        if self.inputs.sends(c) {
            self.predict(c, iv);
            let slave = &mut self.slaves[c];
            (self.inputs).send(c, &self.topo.ports[c], &mut self.plan, slave)?;
        }
        self.plan.mark_stepped(c);
        let slave = &mut self.slaves[c];
        slave.do_step(iv.t, iv.tn - iv.t)?;
        if self.read_after_step[c] {
            self.plan.read_outputs(c, slave)?;
        }
        Ok(())
    }

    /// The polynomial connection `ci` delivered over the step just taken (a component that was
    /// sent nothing holds the value the exchange at the start of the step set).
    #[inline]
    fn sent(&self, ci: usize) -> InputPoly {
        sent(&self.inputs, &self.topo, &self.history, ci)
    }

    /// The local error estimate of connection `ci` for the step `iv` just taken (explicit: see
    /// [`History::defect`], measured at the step's ends; converged: see
    /// [`Master::converged_defect`]).
    #[inline]
    fn defect(&self, ci: usize, iv: &Interval) -> f64 {
        let implicit = self.opts.coupling != Coupling::Explicit;
        let yn = self.plan.source_value(ci);
        if implicit && !iv.restart {
            return self.converged_defect(ci, iv, yn);
        }
        self.history.defect(ci, &self.sent(ci), yn, iv.tn)
    }

    /// The largest local error estimate of the step `iv` relative to its connection's
    /// tolerance `tol` (the adaptive step's ε).
    fn estimate(&self, iv: &Interval, tol: f64) -> f64 {
        let mut eps = 0.0f64;
        for ci in 0..self.topo.conns.len() {
            let e = self.defect(ci, iv);
            if e > 0.0 {
                let yn = self.plan.source_value(ci);
                eps = eps.max(e / self.scales.threshold(ci, tol, yn));
            }
        }
        eps
    }

    /// Accepts the step `iv` (after its exchange) that took `iters` evaluations: statistics,
    /// energy, then the row and the history with, in the same pass, each connection's scale
    /// and largest local error estimate.
    #[inline]
    fn accept(&mut self, iv: &Interval, iters: usize) -> Result<()> {
        // Explicit on the fixed grid with nothing measured: the row and the history alone.
        if self.lean {
            let (plan, history, recorder, slaves) = (
                &mut self.plan,
                &mut self.history,
                &mut self.recorder,
                &mut self.slaves,
            );
            let (tn, restart, row) = (iv.tn, iv.restart, iv.row);
            commit(
                plan,
                history,
                recorder,
                slaves,
                tn,
                restart,
                row,
                |_, _, _| {},
            )?;
            if self.output_derivatives {
                self.history.fetch_output_derivatives(&mut self.slaves)?;
            }
            return Ok(());
        }
        self.accept_measured(iv, iters)
    }

    /// [`Master::accept`] with statistics, energy, scales and error estimates.
    #[inline(never)]
    fn accept_measured(&mut self, iv: &Interval, iters: usize) -> Result<()> {
        let h = iv.tn - iv.t;
        if !self.fast {
            self.stats.accept(h, iters, iv.restart);
        }
        if !self.energy.is_empty() {
            let (values, places) = self.plan.source_places();
            let (polys, sends, history) = (&self.inputs.poly, &self.dst_sends, &self.history);
            self.energy.account(h, |ci| {
                let (before, after) = (history.newest(ci), values[places[ci]]);
                match sends[ci] {
                    true => [before, after, polys[ci].u0, polys[ci].value(h)],
                    false => [before, after, before, before],
                }
            });
        }
        let implicit = self.opts.coupling != Coupling::Explicit;
        if implicit && !iv.restart && self.estimating {
            for ci in 0..self.topo.conns.len() {
                let e = self.defect(ci, iv);
                self.scales.accept(ci, 0.0, e);
            }
        }
        // Explicit: the defect at the ends of the step (see `History::defect`), if asked for.
        let explicit = !implicit && !iv.restart;
        if self.fast && !self.estimating {
            let (plan, history, recorder, slaves) = (
                &mut self.plan,
                &mut self.history,
                &mut self.recorder,
                &mut self.slaves,
            );
            commit(
                plan,
                history,
                recorder,
                slaves,
                iv.tn,
                iv.restart,
                iv.row,
                |_, _, _| {},
            )?;
            if self.output_derivatives {
                self.history.fetch_output_derivatives(&mut self.slaves)?;
            }
            return Ok(());
        }
        let (scales, polys, sends) = (&mut self.scales, &self.inputs.poly, &self.dst_sends);
        let track = |ci: usize, y0: f64, yn: f64| {
            let e = match (explicit, sends[ci]) {
                (false, _) => 0.0,
                (true, false) => (yn - y0).abs(),
                (true, true) => {
                    let s = &polys[ci];
                    (s.value(h) - yn).abs().max((s.u0 - y0).abs())
                }
            };
            scales.accept(ci, yn, e);
        };
        let (plan, history, recorder, slaves) = (
            &mut self.plan,
            &mut self.history,
            &mut self.recorder,
            &mut self.slaves,
        );
        commit(
            plan, history, recorder, slaves, iv.tn, iv.restart, iv.row, track,
        )?;
        if self.output_derivatives {
            self.history.fetch_output_derivatives(&mut self.slaves)?;
        }
        Ok(())
    }

    /// Saves every slave's state and the plan's values (the start of a step that may be redone).
    fn save(&mut self) -> Result<()> {
        for s in self.slaves.iter_mut() {
            s.save_state()?;
        }
        if let Some(snap) = self.snapshot.as_mut() {
            self.plan.save_to(snap);
        }
        Ok(())
    }

    /// Restores what [`Master::save`] saved.
    fn restore(&mut self) -> Result<()> {
        for s in self.slaves.iter_mut() {
            s.restore_state()?;
        }
        if let Some(snap) = self.snapshot.as_ref() {
            self.plan.restore_from(snap);
        }
        Ok(())
    }
}

/// The polynomial connection `ci` delivered over the step just taken (a component that was
/// sent nothing holds the value the exchange at the start of the step set).
#[inline]
fn sent(inputs: &Inputs, topo: &Topology, history: &History, ci: usize) -> InputPoly {
    match inputs.sends(topo.conns[ci].dst) {
        true => inputs.poly[ci],
        false => InputPoly {
            u0: history.newest(ci),
            ..Default::default()
        },
    }
}

/// The row at `t` (if on the output grid) and the history's new point (`track` as in
/// [`History::push`]).
#[allow(clippy::too_many_arguments)]
#[inline]
fn commit<S: CoSimSlave>(
    plan: &mut ExchangePlan,
    history: &mut History,
    recorder: &mut Recorder,
    slaves: &mut [S],
    t: f64,
    restart: bool,
    row: Option<usize>,
    track: impl FnMut(usize, f64, f64),
) -> Result<()> {
    if let Some(row) = row {
        recorder.record(row, t, slaves, plan)?;
    }
    history.push(t, restart, plan.source_places(), track);
    Ok(())
}

/// Σ of the slaves' (FMI calls, fmi2DoStep calls).
fn total_calls<S: CoSimSlave>(slaves: &[S]) -> (u64, u64) {
    slaves.iter().fold((0, 0), |(a, b), s| {
        let (c, d) = s.call_counts();
        (a + c, b + d)
    })
}

#[cfg(test)]
mod tests;
#[cfg(test)]
mod tests_coupling;
