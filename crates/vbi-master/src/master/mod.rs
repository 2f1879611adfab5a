//! The co-simulation master algorithm: components, connections, Jacobi and Gauss–Seidel macro
//! steps with input extrapolation of order 0, 1, 2.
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
//! All buffers are allocated in [`Master::new`]; [`Master::step`] does not allocate.
//!
//! [`fmi2SetRealInputDerivatives`]: crate::importer::Instance::set_real_input_derivatives

mod history;
mod inputs;
pub mod mock;
mod plan;
mod recorder;
mod schedule;
mod slave;
pub mod system;
mod topology;

pub use slave::CoSimSlave;

use history::History;
use inputs::Inputs;
use plan::ExchangePlan;
use recorder::Recorder;
use schedule::{Interval, Schedule};
use topology::Topology;
use vbi_core::Grid;
use vbi_core::Result;

/// Coupling algorithm.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Algorithm {
    /// All components step in parallel from the values at t_k.
    Jacobi,
    /// Components step one after another; later ones use the earlier ones' new values.
    GaussSeidel,
}

impl Algorithm {
    pub fn name(&self) -> &'static str {
        match self {
            Algorithm::Jacobi => "jacobi",
            Algorithm::GaussSeidel => "gauss-seidel",
        }
    }
}

/// A connection between two components by index and variable name.
#[derive(Clone, Debug, PartialEq)]
pub struct Link {
    pub from: (usize, String),
    pub to: (usize, String),
}

/// Options of the master.
#[derive(Clone, Debug, PartialEq)]
pub struct MasterOptions {
    pub algorithm: Algorithm,
    /// Input extrapolation / interpolation order p ∈ {0, 1, 2}.
    pub extrapolation: usize,
    /// Use the sources' `fmi2GetRealOutputDerivatives` (up to their `maxOutputDerivativeOrder`)
    /// instead of finite differences of past values, for outputs that ModelStructure declares
    /// independent of every input (others keep the finite differences).
    pub output_derivatives: bool,
    /// Stepping / evaluation order (component indices); empty = as given.
    pub order: Vec<usize>,
    /// Passes over the components at each communication point to make direct-feedthrough outputs
    /// consistent with the new inputs.
    pub sweeps: usize,
    /// Times where inputs are not smooth (see the module docs).
    pub restart_times: Vec<f64>,
}

impl Default for MasterOptions {
    fn default() -> Self {
        MasterOptions {
            algorithm: Algorithm::Jacobi,
            extrapolation: 0,
            output_derivatives: false,
            order: Vec::new(),
            sweeps: 2,
            restart_times: Vec::new(),
        }
    }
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
        let recorded = topo.recorded(&slaves, records)?;
        let plan = ExchangePlan::new(&slaves, &topo, &recorded, opts.sweeps);
        let (gs, p) = (opts.algorithm == Algorithm::GaussSeidel, opts.extrapolation);
        let sweeping = !plan.by_dependencies();
        // Values are compared with what an FMU holds only where they can differ from what the
        // exchange has just set: a sweeps exchange, or a Gauss–Seidel hold of new values.
        let check_values: Vec<bool> = (topo.ports.iter())
            .map(|port| sweeping || (gs && p == 0 && port.has_interp))
            .collect();
        let read_after_step = (topo.ports.iter())
            .map(|port| gs && !port.out_vrs.is_empty() && (port.feeds_later || sweeping))
            .collect();
        let step_order = match gs || !sweeping {
            true => topo.order.clone(),
            false => (0..slaves.len()).collect(),
        };
        let keep = check_values.contains(&true);
        let history = History::new(&slaves, &topo, p, opts.output_derivatives, keep);
        let inputs = Inputs::new(&topo.ports, topo.conns.len(), p, check_values);
        let recorder = Recorder::new(&recorded, &plan, slaves.len(), grid.n + 1);
        let schedule = Schedule::new(&grid, &opts.restart_times);
        Ok(Master {
            slaves,
            topo,
            step_order,
            read_after_step,
            plan,
            inputs,
            history,
            recorder,
            schedule,
            grid,
            output_derivatives: opts.output_derivatives,
        })
    }

    /// The slaves (for parameters, states, logs after a run).
    pub fn slaves(&self) -> &[S] {
        &self.slaves
    }
    pub fn slaves_mut(&mut self) -> &mut [S] {
        &mut self.slaves
    }
    /// The output grid.
    pub fn grid(&self) -> &Grid {
        &self.grid
    }
    /// Recorded values: row i (grid.t(i)) holds one value per record.
    pub fn rows(&self) -> &[f64] {
        self.recorder.rows()
    }
    /// Number of recorded columns.
    pub fn n_cols(&self) -> usize {
        self.recorder.n_cols()
    }
    /// Number of macro steps (communication intervals) in a full run.
    pub fn n_steps(&self) -> usize {
        self.schedule.n_steps()
    }
    /// The communication points: the grid plus a point just after each restart time.
    pub fn communication_points(&self) -> &[f64] {
        self.schedule.points()
    }
    /// True when the run has reached the end of the grid.
    pub fn done(&self) -> bool {
        self.schedule.done()
    }
    /// True when the exchange follows the outputs' dependencies (no feedthrough loop).
    pub fn has_exchange_plan(&self) -> bool {
        self.plan.by_dependencies()
    }

    /// Initial exchange at t0 and the first recorded row. Called by [`Master::step`] if needed.
    pub fn start(&mut self) -> Result<()> {
        if !self.history.is_empty() {
            return Ok(());
        }
        self.plan.run(&mut self.slaves, true)?;
        self.commit(self.schedule.t0(), false, Some(0))
    }

    /// One macro step; returns false when the run is complete.
    pub fn step(&mut self) -> Result<bool> {
        if self.history.is_empty() {
            self.start()?;
        }
        let Some(iv) = self.schedule.interval() else {
            return Ok(false);
        };
        self.advance(&iv)?;
        self.schedule.advance();
        self.commit(iv.tn, iv.restart, iv.row)?;
        Ok(!self.schedule.at_end())
    }

    /// Runs to the end of the grid.
    pub fn run(&mut self) -> Result<()> {
        while self.step()? {}
        Ok(())
    }

    /// Gives the slaves back (e.g. to terminate them).
    pub fn into_slaves(self) -> Vec<S> {
        self.slaves
    }

    /// The input polynomials of component `c` for the step `iv`, from the history: extrapolated,
    /// or (Gauss–Seidel, a source that steps first, not across a restart) interpolated through
    /// the source's new value, which is read after that source's step.
    #[inline]
    fn predict(&mut self, c: usize, iv: &Interval) {
        let port = &self.topo.ports[c];
        let interp = port.has_interp && !iv.restart;
        for &ci in &port.in_conn {
            self.inputs.poly[ci] = if interp && self.topo.conns[ci].interp {
                self.history
                    .interpolation(ci, self.plan.source_value(ci), iv.tn)
            } else {
                self.history.extrapolation(ci)
            };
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

    /// Predicts and sends component `c`'s inputs and steps it over `iv` (an iterative scheme
    /// would send input polynomials of its own in place of the prediction).
    #[inline]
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

    /// The accept phase at point `t` (after its exchange): the row, the history, the output
    /// derivatives.
    #[inline]
    fn commit(&mut self, t: f64, restart: bool, row: Option<usize>) -> Result<()> {
        if let Some(row) = row {
            self.recorder
                .record(row, &mut self.slaves, &mut self.plan)?;
        }
        let plan = &self.plan;
        self.history.push(t, restart, |ci| plan.source_value(ci));
        if self.output_derivatives {
            self.history.fetch_output_derivatives(&mut self.slaves)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests;
