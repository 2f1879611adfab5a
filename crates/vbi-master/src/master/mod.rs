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
//! Restart times are points where inputs are known not to be smooth (a contact leaving the span:
//! the contact velocity jumps). The master ends a macro step just after such a time (so that the
//! exchanged values are the ones after the event), does not interpolate across it, and restarts
//! the extrapolation history there. Without that the kink limits every scheme to first order.
//!
//! Start-up: the first p steps have fewer than p + 1 past values and use the order available. That
//! does not lower the global order when the inputs start smoothly from rest (a vehicle entering the
//! span: w ~ t³); otherwise `output_derivatives` supplies the derivatives from the first step.
//!
//! All buffers are allocated in [`Master::new`]; [`Master::step`] does not allocate.
//!
//! [`fmi2SetRealInputDerivatives`]: crate::importer::Instance::set_real_input_derivatives

pub mod mock;
pub mod system;

use crate::importer::{Causality, Instance};
use vbi_core::Grid;
use vbi_core::{Error, Result};

/// A co-simulation slave as the master sees it.
pub trait CoSimSlave {
    /// Instance name (for messages).
    fn name(&self) -> &str;
    /// Value reference and causality of the Real variable `var`.
    fn real_variable(&self, var: &str) -> Result<(u32, Causality)>;
    /// `canInterpolateInputs`.
    fn can_interpolate_inputs(&self) -> bool;
    /// `maxOutputDerivativeOrder`.
    fn max_output_derivative_order(&self) -> u32;
    fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Result<()>;
    fn get_real(&mut self, vrs: &[u32], values: &mut [f64]) -> Result<()>;
    fn set_real_input_derivatives(
        &mut self,
        vrs: &[u32],
        orders: &[i32],
        values: &[f64],
    ) -> Result<()>;
    fn get_real_output_derivatives(
        &mut self,
        vrs: &[u32],
        orders: &[i32],
        values: &mut [f64],
    ) -> Result<()>;
    fn do_step(&mut self, t: f64, h: f64) -> Result<()>;
    /// Value references of the inputs that output `vr` depends on directly (ModelStructure);
    /// `None` when unknown (then it may depend on every input).
    fn output_dependencies(&self, _vr: u32) -> Option<Vec<u32>> {
        None
    }
}

impl CoSimSlave for Instance {
    fn name(&self) -> &str {
        Instance::name(self)
    }
    fn real_variable(&self, var: &str) -> Result<(u32, Causality)> {
        let v = self.variable(var)?;
        if v.ty.name() != "Real" {
            return Err(Error::Fmi(format!(
                "`{}.{var}` is {}, only Real variables can be connected",
                Instance::name(self),
                v.ty.name()
            )));
        }
        Ok((v.value_reference, v.causality))
    }
    fn can_interpolate_inputs(&self) -> bool {
        self.description().co_simulation.can_interpolate_inputs
    }
    fn max_output_derivative_order(&self) -> u32 {
        self.description().co_simulation.max_output_derivative_order
    }
    #[inline]
    fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Result<()> {
        Instance::set_real(self, vrs, values)
    }
    #[inline]
    fn get_real(&mut self, vrs: &[u32], values: &mut [f64]) -> Result<()> {
        Instance::get_real(self, vrs, values)
    }
    #[inline]
    fn set_real_input_derivatives(
        &mut self,
        vrs: &[u32],
        orders: &[i32],
        values: &[f64],
    ) -> Result<()> {
        Instance::set_real_input_derivatives(self, vrs, orders, values)
    }
    #[inline]
    fn get_real_output_derivatives(
        &mut self,
        vrs: &[u32],
        orders: &[i32],
        values: &mut [f64],
    ) -> Result<()> {
        Instance::get_real_output_derivatives(self, vrs, orders, values)
    }
    #[inline]
    fn do_step(&mut self, t: f64, h: f64) -> Result<()> {
        Instance::do_step(self, t, h)
    }
    fn output_dependencies(&self, vr: u32) -> Option<Vec<u32>> {
        self.description()
            .output_dependencies
            .get(&vr)
            .cloned()
            .flatten()
    }
}

impl<T: CoSimSlave + ?Sized> CoSimSlave for Box<T> {
    fn name(&self) -> &str {
        (**self).name()
    }
    fn real_variable(&self, var: &str) -> Result<(u32, Causality)> {
        (**self).real_variable(var)
    }
    fn can_interpolate_inputs(&self) -> bool {
        (**self).can_interpolate_inputs()
    }
    fn max_output_derivative_order(&self) -> u32 {
        (**self).max_output_derivative_order()
    }
    fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Result<()> {
        (**self).set_real(vrs, values)
    }
    fn get_real(&mut self, vrs: &[u32], values: &mut [f64]) -> Result<()> {
        (**self).get_real(vrs, values)
    }
    fn set_real_input_derivatives(
        &mut self,
        vrs: &[u32],
        orders: &[i32],
        values: &[f64],
    ) -> Result<()> {
        (**self).set_real_input_derivatives(vrs, orders, values)
    }
    fn get_real_output_derivatives(
        &mut self,
        vrs: &[u32],
        orders: &[i32],
        values: &mut [f64],
    ) -> Result<()> {
        (**self).get_real_output_derivatives(vrs, orders, values)
    }
    fn do_step(&mut self, t: f64, h: f64) -> Result<()> {
        (**self).do_step(t, h)
    }
    fn output_dependencies(&self, vr: u32) -> Option<Vec<u32>> {
        (**self).output_dependencies(vr)
    }
}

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

/// Per-component exchange buffers.
#[derive(Debug, Default)]
struct Ports {
    out_vrs: Vec<u32>,
    out_vals: Vec<f64>,
    in_vrs: Vec<u32>,
    in_vals: Vec<f64>,
    /// For each input slot, the connection feeding it.
    in_conn: Vec<usize>,
    /// The value last given to the FMU per input slot (NaN: unknown, e.g. advanced by a step).
    set_vals: Vec<f64>,
    der_vrs: Vec<u32>,
    der_orders: Vec<i32>,
    der_vals: Vec<f64>,
    /// Per input slot: derivatives were given for it in this step.
    has_der: Vec<bool>,
    /// Output derivative queries (vr repeated per order) and where they go.
    oder_vrs: Vec<u32>,
    oder_orders: Vec<i32>,
    oder_vals: Vec<f64>,
    /// (connection, order) of each output-derivative entry.
    oder_dest: Vec<(usize, usize)>,
    /// Recorded outputs that are not exchanged (read with the exchange or by the recording).
    rec_vrs: Vec<u32>,
    rec_vals: Vec<f64>,
    /// `out_vals` hold the FMU's current outputs (read after a step, nothing set or stepped since).
    fresh: bool,
    /// Gauss–Seidel: a component stepping later interpolates from one of these outputs.
    feeds_later: bool,
    /// Some input of this component is interpolated (Gauss–Seidel, source stepping earlier).
    has_interp: bool,
}

/// One call of the exchange plan: set some inputs of a component, or read some of its outputs.
#[derive(Debug)]
struct Action {
    comp: usize,
    set: bool,
    slots: Vec<usize>,
    /// Set actions: the source (component, output slot) of each input slot.
    srcs: Vec<(usize, usize)>,
    vrs: Vec<u32>,
    vals: Vec<f64>,
}

/// Where a recorded value is after the exchange.
#[derive(Clone, Copy, Debug)]
enum RecSrc {
    /// An exchanged output: (component, output slot).
    Out(usize, usize),
    /// Read with the exchange: (plan action, index in its values).
    Plan(usize, usize),
    /// Read by the recording itself: (component, index in its recorded values).
    Own(usize, usize),
}

#[derive(Clone, Copy, Debug)]
struct Conn {
    src: usize,
    src_slot: usize,
    /// Gauss–Seidel: the source steps before the destination.
    interp: bool,
}

/// History depth (p + 1 for p = 2).
const HIST: usize = 3;

/// The exchange plan compiled into one flat buffer: every value that a plan call reads or sets
/// has a fixed place in `buf`, an input set is a copy from its source's place, and every
/// recorded column and every connection's source has a place too. Built when each component
/// steps from the values the exchange has just set (a plan, and Jacobi or Gauss–Seidel without
/// interpolated inputs): a macro step is then, per component, the input derivatives (order
/// p > 0) and the step, then the plan's calls and one copy per recorded column and per
/// connection's history, with the same calls in the same order as the general path, so the
/// results are bit-identical (test `the_flat_plan_is_bit_identical_to_the_general_path`).
#[derive(Debug)]
struct FlatPlan {
    buf: Vec<f64>,
    /// Value references, in the places of `buf`.
    vrs: Vec<u32>,
    calls: Vec<FlatCall>,
    /// (from, to) places: set calls' inputs from their sources' outputs.
    copies: Vec<(usize, usize)>,
    /// (column, place) of each recorded column.
    rec: Vec<(usize, usize)>,
    /// Place of each connection's source output.
    conn_at: Vec<usize>,
}

/// One call of a [`FlatPlan`]: `fmi2SetReal` or `fmi2GetReal` of `buf[lo..hi]` on `comp`, after
/// the copies `copies[copy_lo..copy_hi]` (set calls).
#[derive(Clone, Copy, Debug)]
struct FlatCall {
    comp: usize,
    set: bool,
    lo: usize,
    hi: usize,
    copy_lo: usize,
    copy_hi: usize,
}

impl FlatPlan {
    /// Compiles `plan` (then the recording reads of `rec_read`) with the recorded columns of
    /// `rec_map` and the sources of `conns`.
    fn new(
        plan: &[Action],
        ports: &[Ports],
        conns: &[Conn],
        rec_map: &[(RecSrc, usize)],
        rec_read: &[usize],
    ) -> Self {
        let mut fp = FlatPlan {
            buf: Vec::new(),
            vrs: Vec::new(),
            calls: Vec::new(),
            copies: Vec::new(),
            rec: Vec::new(),
            conn_at: Vec::new(),
        };
        // Place of each component's output slot (read by a get call of the plan).
        let mut out_at: Vec<Vec<usize>> = ports
            .iter()
            .map(|p| vec![usize::MAX; p.out_vrs.len()])
            .collect();
        let mut action_at = Vec::with_capacity(plan.len());
        for a in plan {
            let lo = fp.vrs.len();
            fp.vrs.extend_from_slice(&a.vrs);
            let copy_lo = fp.copies.len();
            if a.set {
                for (k, &(src, slot)) in a.srcs.iter().enumerate() {
                    fp.copies.push((out_at[src][slot], lo + k));
                }
            } else {
                for (k, &slot) in a.slots.iter().enumerate() {
                    out_at[a.comp][slot] = lo + k;
                }
            }
            fp.calls.push(FlatCall {
                comp: a.comp,
                set: a.set,
                lo,
                hi: fp.vrs.len(),
                copy_lo,
                copy_hi: fp.copies.len(),
            });
            action_at.push(lo);
        }
        let mut own_at = vec![0; ports.len()];
        for &c in rec_read {
            let lo = fp.vrs.len();
            fp.vrs.extend_from_slice(&ports[c].rec_vrs);
            own_at[c] = lo;
            fp.calls.push(FlatCall {
                comp: c,
                set: false,
                lo,
                hi: fp.vrs.len(),
                copy_lo: 0,
                copy_hi: 0,
            });
        }
        for &(src, col) in rec_map {
            let at = match src {
                RecSrc::Out(c, slot) => out_at[c][slot],
                RecSrc::Plan(ai, k) => action_at[ai] + k,
                RecSrc::Own(c, k) => own_at[c] + k,
            };
            fp.rec.push((col, at));
        }
        fp.conn_at = conns.iter().map(|c| out_at[c.src][c.src_slot]).collect();
        fp.buf = vec![0.0; fp.vrs.len()];
        debug_assert!(fp.copies.iter().all(|&(f, _)| f != usize::MAX));
        debug_assert!(fp.conn_at.iter().all(|&f| f != usize::MAX));
        fp
    }
}

/// The master over slaves `S`.
pub struct Master<S: CoSimSlave> {
    slaves: Vec<S>,
    ports: Vec<Ports>,
    conns: Vec<Conn>,
    opts: MasterOptions,
    order: Vec<usize>,
    /// Exchange plan from the outputs' dependencies (None: a feedthrough loop or unknown
    /// dependencies that no order resolves; then `sweeps` passes are used).
    plan: Option<Vec<Action>>,
    /// The plan compiled into a flat buffer (see [`FlatPlan`]); when present, it alone carries
    /// the exchange, the recording and the history.
    flat: Option<FlatPlan>,
    /// Communication points and, for each, its output-grid row (usize::MAX if none) and whether it is
    /// a restart point.
    points: Vec<f64>,
    point_row: Vec<usize>,
    point_restart: Vec<bool>,
    next: usize,
    /// History times (newest first) and the number of valid entries.
    hist_t: [f64; HIST],
    hist_len: usize,
    /// History values per connection (newest first).
    hist_y: Vec<[f64; HIST]>,
    /// Per connection: new source value (Gauss–Seidel) and output derivatives (orders 1, 2).
    new_y: Vec<f64>,
    out_der: Vec<[f64; 2]>,
    out_der_len: Vec<usize>,
    /// Recording: `n_cols` values per output-grid row.
    n_cols: usize,
    /// The source of each recorded column.
    rec_map: Vec<(RecSrc, usize)>,
    /// Components whose recorded outputs are read by a call of their own.
    rec_read: Vec<usize>,
    rows: Vec<f64>,
    rows_done: usize,
    grid: Grid,
}

fn divided(y0: f64, y1: f64, t0: f64, t1: f64) -> f64 {
    (y0 - y1) / (t0 - t1)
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
        let n = slaves.len();
        if opts.extrapolation > 2 {
            return Err(Error::param(
                "extrapolation",
                format!("must be 0, 1 or 2, got {}", opts.extrapolation),
            ));
        }
        if opts.sweeps == 0 {
            return Err(Error::param("sweeps", "must be at least 1"));
        }
        let order = if opts.order.is_empty() {
            (0..n).collect::<Vec<_>>()
        } else {
            opts.order.clone()
        };
        let mut seen = vec![false; n];
        for &c in &order {
            if c >= n || seen[c] {
                return Err(Error::param(
                    "order",
                    "must list every component exactly once",
                ));
            }
            seen[c] = true;
        }
        if order.len() != n {
            return Err(Error::param(
                "order",
                "must list every component exactly once",
            ));
        }
        let mut pos = vec![0; n];
        for (i, &c) in order.iter().enumerate() {
            pos[c] = i;
        }
        let mut ports: Vec<Ports> = (0..n).map(|_| Ports::default()).collect();
        let mut conns = Vec::with_capacity(links.len());
        let comp_name = |i: usize| slaves.get(i).map(|s| s.name().to_string());
        for l in links {
            let (s, sv) = (&l.from.0, &l.from.1);
            let (d, dv) = (&l.to.0, &l.to.1);
            let sname = comp_name(*s)
                .ok_or_else(|| Error::param("connection", "unknown source component"))?;
            let dname = comp_name(*d)
                .ok_or_else(|| Error::param("connection", "unknown target component"))?;
            let what = format!("connection {sname}.{sv} -> {dname}.{dv}");
            let (svr, scaus) = slaves[*s]
                .real_variable(sv)
                .map_err(|e| Error::Fmi(format!("{what}: {}", strip(&e))))?;
            let (dvr, dcaus) = slaves[*d]
                .real_variable(dv)
                .map_err(|e| Error::Fmi(format!("{what}: {}", strip(&e))))?;
            if scaus != Causality::Output {
                return Err(Error::Fmi(format!(
                    "{what}: `{sname}.{sv}` is not an output (causality {scaus:?})"
                )));
            }
            if dcaus != Causality::Input {
                return Err(Error::Fmi(format!(
                    "{what}: `{dname}.{dv}` is not an input (causality {dcaus:?})"
                )));
            }
            if s == d {
                return Err(Error::Fmi(format!(
                    "{what}: a component cannot feed itself"
                )));
            }
            if ports[*d].in_vrs.contains(&dvr) {
                return Err(Error::Fmi(format!(
                    "{what}: input `{dname}.{dv}` is already connected"
                )));
            }
            let src_slot = match ports[*s].out_vrs.iter().position(|&v| v == svr) {
                Some(i) => i,
                None => {
                    ports[*s].out_vrs.push(svr);
                    ports[*s].out_vals.push(0.0);
                    ports[*s].out_vrs.len() - 1
                }
            };
            let ci = conns.len();
            ports[*d].in_vrs.push(dvr);
            ports[*d].in_vals.push(0.0);
            ports[*d].set_vals.push(f64::NAN);
            ports[*d].has_der.push(false);
            ports[*d].in_conn.push(ci);
            conns.push(Conn {
                src: *s,
                src_slot,
                interp: opts.algorithm == Algorithm::GaussSeidel && pos[*s] < pos[*d],
            });
        }
        for cn in &conns {
            if cn.interp {
                ports[cn.src].feeds_later = true;
            }
        }
        for port in ports.iter_mut() {
            port.has_interp = port.in_conn.iter().any(|&ci| conns[ci].interp);
        }
        let p = opts.extrapolation;
        if p > 0 {
            for (c, port) in ports.iter_mut().enumerate() {
                if port.in_vrs.is_empty() {
                    continue;
                }
                if !slaves[c].can_interpolate_inputs() {
                    return Err(Error::Fmi(format!(
                        "component `{}` cannot interpolate inputs (canInterpolateInputs=\"false\"): \
                         use extrapolation order 0",
                        slaves[c].name()
                    )));
                }
                for &vr in &port.in_vrs {
                    for k in 1..=p {
                        port.der_vrs.push(vr);
                        port.der_orders.push(k as i32);
                        port.der_vals.push(0.0);
                    }
                }
            }
        }
        let mut out_der_len = vec![0; conns.len()];
        if opts.output_derivatives && p > 0 {
            for (ci, c) in conns.iter().enumerate() {
                // Only outputs that depend on no input: the derivative of a direct-feedthrough
                // output needs the derivatives of its inputs, which a fresh fmi2SetReal clears.
                let vr = ports[c.src].out_vrs[c.src_slot];
                let free = slaves[c.src]
                    .output_dependencies(vr)
                    .is_some_and(|d| d.is_empty());
                let m = if free {
                    (slaves[c.src].max_output_derivative_order() as usize).min(p)
                } else {
                    0
                };
                out_der_len[ci] = m;
                let port = &mut ports[c.src];
                for k in 1..=m {
                    port.oder_vrs.push(port.out_vrs[c.src_slot]);
                    port.oder_orders.push(k as i32);
                    port.oder_vals.push(0.0);
                    port.oder_dest.push((ci, k));
                }
            }
        }
        // Where each recorded column comes from: exchanged outputs now, the others (columns in
        // `rec_cols`, per component) once the exchange plan is known.
        let mut rec_map = Vec::with_capacity(records.len());
        let mut rec_cols: Vec<Vec<usize>> = vec![Vec::new(); n];
        for (col, (c, var)) in records.iter().enumerate() {
            let s = slaves
                .get(*c)
                .ok_or_else(|| Error::param("record", "unknown component"))?;
            let (vr, _) = s.real_variable(var).map_err(|e| {
                Error::Fmi(format!("recording `{}.{var}`: {}", s.name(), strip(&e)))
            })?;
            if let Some(slot) = ports[*c].out_vrs.iter().position(|&v| v == vr) {
                rec_map.push((RecSrc::Out(*c, slot), col));
            } else {
                ports[*c].rec_vrs.push(vr);
                ports[*c].rec_vals.push(0.0);
                rec_cols[*c].push(col);
            }
        }
        // Communication points: the grid plus a point just after each restart time inside it.
        let mut restarts: Vec<f64> = opts
            .restart_times
            .iter()
            .copied()
            .filter(|t| t.is_finite())
            .map(|t| t + 1e-9 * (1.0 + t.abs()))
            .filter(|&t| t > grid.t0 && t < grid.t_end())
            .collect();
        restarts.sort_by(f64::total_cmp);
        let mut ri = 0;
        let mut points = Vec::with_capacity(grid.n + 1 + restarts.len());
        let mut point_row = Vec::with_capacity(points.capacity());
        let mut point_restart = Vec::with_capacity(points.capacity());
        for i in 0..=grid.n {
            let t = grid.t(i);
            let eps = 0.5e-9 * (1.0 + t.abs());
            while ri < restarts.len() && restarts[ri] < t - eps {
                points.push(restarts[ri]);
                point_row.push(usize::MAX);
                point_restart.push(true);
                ri += 1;
            }
            let mut restart = false;
            while ri < restarts.len() && restarts[ri] <= t + eps {
                restart = true; // the grid point itself lies just after the event
                ri += 1;
            }
            points.push(t);
            point_row.push(i);
            point_restart.push(restart);
        }
        let mut plan = exchange_plan(&slaves, &ports, &conns, &order);
        // Read the recorded outputs of a component in the same fmi2GetReal as its last exchanged
        // outputs when every input has been set by then (the values are the same: nothing is set
        // or stepped between the exchange and the recording); otherwise by a read of their own.
        let mut rec_read = Vec::new();
        for (c, port) in ports.iter().enumerate() {
            if port.rec_vrs.is_empty() {
                continue;
            }
            let last_read = plan.as_mut().and_then(|plan| {
                let ai = plan.iter().rposition(|a| a.comp == c)?;
                (!plan[ai].set).then_some((ai, &mut plan[ai]))
            });
            match last_read {
                Some((ai, a)) => {
                    let off = a.vrs.len();
                    a.vrs.extend_from_slice(&port.rec_vrs);
                    a.vals.resize(a.vrs.len(), 0.0);
                    for (k, &col) in rec_cols[c].iter().enumerate() {
                        rec_map.push((RecSrc::Plan(ai, off + k), col));
                    }
                }
                None => {
                    rec_read.push(c);
                    for (k, &col) in rec_cols[c].iter().enumerate() {
                        rec_map.push((RecSrc::Own(c, k), col));
                    }
                }
            }
        }
        let n_cols = records.len();
        let nconn = conns.len();
        // Every component steps from the values the exchange has just set.
        let from_exchange =
            opts.algorithm == Algorithm::Jacobi || ports.iter().all(|p| !p.has_interp);
        let flat = match &plan {
            Some(plan) if from_exchange => {
                Some(FlatPlan::new(plan, &ports, &conns, &rec_map, &rec_read))
            }
            _ => None,
        };
        Ok(Master {
            slaves,
            ports,
            conns,
            opts,
            order,
            plan,
            flat,
            points,
            point_row,
            point_restart,
            next: 0,
            hist_t: [0.0; HIST],
            hist_len: 0,
            hist_y: vec![[0.0; HIST]; nconn],
            new_y: vec![0.0; nconn],
            out_der: vec![[0.0; 2]; nconn],
            out_der_len,
            n_cols,
            rec_map,
            rec_read,
            rows: vec![0.0; (grid.n + 1) * n_cols],
            rows_done: 0,
            grid,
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
        &self.rows[..self.rows_done * self.n_cols]
    }
    /// Number of recorded columns.
    pub fn n_cols(&self) -> usize {
        self.n_cols
    }
    /// Number of macro steps (communication intervals) in a full run.
    pub fn n_steps(&self) -> usize {
        self.points.len() - 1
    }
    /// True when the run has reached the end of the grid.
    pub fn done(&self) -> bool {
        self.next + 1 >= self.points.len() && self.next > 0
    }

    /// Makes every connected input hold its source's current output and every exchanged output
    /// consistent with the inputs: by the dependency plan (each input set and each output read
    /// once, in an order that respects direct feedthrough; compiled as the [`FlatPlan`] where
    /// there is one, which also reads the recorded outputs), or by `sweeps` passes over the
    /// components in `order` (set inputs, read outputs) when there is no plan.
    fn exchange(&mut self, sweeps: usize) -> Result<()> {
        if self.flat.is_some() {
            return self.flat_exchange();
        }
        if let Some(mut plan) = self.plan.take() {
            let r = self.run_plan(&mut plan);
            self.plan = Some(plan);
            return r;
        }
        for _ in 0..sweeps {
            for oi in 0..self.order.len() {
                let c = self.order[oi];
                {
                    let (conns, ports) = (&self.conns, &mut self.ports);
                    for slot in 0..ports[c].in_conn.len() {
                        let cn = conns[ports[c].in_conn[slot]];
                        let v = ports[cn.src].out_vals[cn.src_slot];
                        ports[c].in_vals[slot] = v;
                        ports[c].set_vals[slot] = v;
                    }
                }
                let port = &mut self.ports[c];
                let s = &mut self.slaves[c];
                if !port.in_vrs.is_empty() {
                    port.fresh = false;
                    s.set_real(&port.in_vrs, &port.in_vals)?;
                }
                if !port.out_vrs.is_empty() {
                    s.get_real(&port.out_vrs, &mut port.out_vals)?;
                }
            }
        }
        Ok(())
    }

    fn run_plan(&mut self, plan: &mut [Action]) -> Result<()> {
        for a in plan.iter_mut() {
            let c = a.comp;
            if a.set {
                for ((v, &slot), &(src, src_slot)) in a.vals.iter_mut().zip(&a.slots).zip(&a.srcs) {
                    *v = self.ports[src].out_vals[src_slot];
                    let port = &mut self.ports[c];
                    port.in_vals[slot] = *v;
                    port.set_vals[slot] = *v;
                }
                self.ports[c].fresh = false;
                self.slaves[c].set_real(&a.vrs, &a.vals)?;
            } else if self.ports[c].fresh && a.vrs.len() == a.slots.len() {
                // Read just after the step and nothing set since: out_vals are current.
                continue;
            } else {
                self.slaves[c].get_real(&a.vrs, &mut a.vals)?;
                for (k, &slot) in a.slots.iter().enumerate() {
                    self.ports[c].out_vals[slot] = a.vals[k];
                }
            }
        }
        Ok(())
    }

    /// The exchange of the [`FlatPlan`] (with the reads of the recorded outputs).
    fn flat_exchange(&mut self) -> Result<()> {
        let Some(fp) = self.flat.as_mut() else {
            return Ok(());
        };
        for call in &fp.calls {
            let slave = &mut self.slaves[call.comp];
            let vrs = &fp.vrs[call.lo..call.hi];
            if call.set {
                for &(from, to) in &fp.copies[call.copy_lo..call.copy_hi] {
                    fp.buf[to] = fp.buf[from];
                }
                slave.set_real(vrs, &fp.buf[call.lo..call.hi])?;
            } else {
                slave.get_real(vrs, &mut fp.buf[call.lo..call.hi])?;
            }
        }
        Ok(())
    }

    /// Pushes the current source outputs into the history at time t.
    fn push_history(&mut self, t: f64, restart: bool) {
        if restart {
            self.hist_len = 0;
        }
        self.hist_t.copy_within(0..HIST - 1, 1);
        self.hist_t[0] = t;
        self.hist_len = (self.hist_len + 1).min(HIST);
        // Order 0 uses the newest value only, and with the flat plan none at all.
        let shift = self.opts.extrapolation > 0;
        match &self.flat {
            Some(_) if !shift => {}
            Some(fp) => {
                for (h, &at) in self.hist_y.iter_mut().zip(&fp.conn_at) {
                    h.copy_within(0..HIST - 1, 1);
                    h[0] = fp.buf[at];
                }
            }
            None => {
                for (h, c) in self.hist_y.iter_mut().zip(&self.conns) {
                    if shift {
                        h.copy_within(0..HIST - 1, 1);
                    }
                    h[0] = self.ports[c.src].out_vals[c.src_slot];
                }
            }
        }
    }

    fn record(&mut self, row: usize) -> Result<()> {
        if let Some(fp) = &self.flat {
            // The flat exchange has read every recorded output.
            let dst = &mut self.rows[row * self.n_cols..(row + 1) * self.n_cols];
            for &(col, at) in &fp.rec {
                dst[col] = fp.buf[at];
            }
            self.rows_done = row + 1;
            return Ok(());
        }
        for &c in &self.rec_read {
            let port = &mut self.ports[c];
            self.slaves[c].get_real(&port.rec_vrs, &mut port.rec_vals)?;
        }
        let dst = &mut self.rows[row * self.n_cols..(row + 1) * self.n_cols];
        for &(src, col) in &self.rec_map {
            dst[col] = match src {
                RecSrc::Out(c, slot) => self.ports[c].out_vals[slot],
                RecSrc::Own(c, k) => self.ports[c].rec_vals[k],
                RecSrc::Plan(ai, k) => match &self.plan {
                    Some(plan) => plan[ai].vals[k],
                    None => f64::NAN,
                },
            };
        }
        self.rows_done = row + 1;
        Ok(())
    }

    fn fetch_output_derivatives(&mut self) -> Result<()> {
        for c in 0..self.slaves.len() {
            let port = &mut self.ports[c];
            if port.oder_vrs.is_empty() {
                continue;
            }
            self.slaves[c].get_real_output_derivatives(
                &port.oder_vrs,
                &port.oder_orders,
                &mut port.oder_vals,
            )?;
            for (k, &(ci, order)) in port.oder_dest.iter().enumerate() {
                self.out_der[ci][order - 1] = port.oder_vals[k];
            }
        }
        Ok(())
    }

    /// Derivatives (orders 1, 2) at t_k of the input polynomial of connection `ci` and the order
    /// available (fewer past values at the start and after a restart); `tn` is the end of the step
    /// (for interpolation).
    fn input_derivatives(&self, ci: usize, interp: bool, tn: f64) -> ([f64; 2], usize) {
        let p = self.opts.extrapolation;
        let y = &self.hist_y[ci];
        let t = &self.hist_t;
        let mut d = [0.0; 2];
        let pe;
        if interp {
            let yn = self.new_y[ci];
            pe = p.min(self.hist_len);
            match pe {
                0 => {}
                1 => d[0] = divided(yn, y[0], tn, t[0]),
                _ => {
                    let f0n = divided(yn, y[0], tn, t[0]);
                    let f01 = divided(y[0], y[1], t[0], t[1]);
                    let f0n1 = (f0n - f01) / (tn - t[1]);
                    d[0] = f0n + f0n1 * (t[0] - tn);
                    d[1] = 2.0 * f0n1;
                }
            }
        } else {
            let m = self.out_der_len[ci];
            pe = p.min(self.hist_len.saturating_sub(1)).max(m);
            match pe {
                0 => {}
                1 => d[0] = divided(y[0], y[1], t[0], t[1]),
                _ => {
                    let f01 = divided(y[0], y[1], t[0], t[1]);
                    let f12 = divided(y[1], y[2], t[1], t[2]);
                    let f012 = (f01 - f12) / (t[0] - t[2]);
                    d[0] = f01 + f012 * (t[0] - t[1]);
                    d[1] = 2.0 * f012;
                }
            }
            // (A loop rather than copy_from_slice: m ≤ 2, and a memcpy call per input cost
            // more than the copy.)
            for (dk, &o) in d.iter_mut().zip(&self.out_der[ci]).take(m) {
                *dk = o;
            }
        }
        (d, pe)
    }

    /// Appends the input derivatives of input `slot` of component `c` to its derivative buffers
    /// (from `n_der` on, advanced); false when there are none (no past values yet).
    #[inline]
    fn add_derivatives(
        &mut self,
        c: usize,
        slot: usize,
        interp: bool,
        tn: f64,
        n_der: &mut usize,
    ) -> bool {
        let ci = self.ports[c].in_conn[slot];
        let (d, pe) = self.input_derivatives(ci, interp, tn);
        let port = &mut self.ports[c];
        let vr = port.in_vrs[slot];
        for (k, dk) in d.iter().enumerate().take(pe) {
            port.der_vrs[*n_der] = vr;
            port.der_orders[*n_der] = k as i32 + 1;
            port.der_vals[*n_der] = *dk;
            *n_der += 1;
        }
        pe > 0
    }

    /// Steps component `c` with the flat plan: the exchange has just set every input to the
    /// newest exchanged value, so only the derivatives of the input polynomials (p > 0) are sent.
    fn flat_step_component(&mut self, c: usize, t: f64, tn: f64) -> Result<()> {
        if self.opts.extrapolation > 0 {
            let mut n_der = 0;
            for slot in 0..self.ports[c].in_conn.len() {
                self.add_derivatives(c, slot, false, tn, &mut n_der);
            }
            if n_der > 0 {
                let port = &self.ports[c];
                self.slaves[c].set_real_input_derivatives(
                    &port.der_vrs[..n_der],
                    &port.der_orders[..n_der],
                    &port.der_vals[..n_der],
                )?;
            }
        }
        self.slaves[c].do_step(t, tn - t)
    }

    /// Prepares component `c`'s inputs for the step [t, tn] and steps it: the values at t (the last
    /// exchanged ones, or the source's new value for a zero-order Gauss–Seidel interpolation), then
    /// the derivatives of the input polynomial (`fmi2SetReal` resets an FMU's input derivatives).
    /// Only the orders that the available past values support are sent: an FMU told "derivative
    /// = 0" may treat that differently from "no derivative" (the Bridge then ignores `contact.vx`).
    fn step_component(&mut self, c: usize, t: f64, tn: f64, no_interp: bool) -> Result<()> {
        let p = self.opts.extrapolation;
        if p == 0 && (no_interp || !self.ports[c].has_interp) && self.plan.is_some() {
            // Zero-order hold of the values the exchange plan has just set (each input once,
            // after its source was read for the last time): nothing to send.
            self.ports[c].fresh = false;
            return self.slaves[c].do_step(t, tn - t);
        }
        let n_in = self.ports[c].in_conn.len();
        let mut n_der = 0;
        for slot in 0..n_in {
            let ci = self.ports[c].in_conn[slot];
            let interp = self.conns[ci].interp && !no_interp;
            self.ports[c].in_vals[slot] = if interp && p == 0 {
                self.new_y[ci]
            } else {
                self.hist_y[ci][0]
            };
            if p > 0 {
                self.ports[c].has_der[slot] = self.add_derivatives(c, slot, interp, tn, &mut n_der);
            }
        }
        let port = &mut self.ports[c];
        port.fresh = false;
        let s = &mut self.slaves[c];
        // The exchange has just set the inputs to these values (and an FMI set clears input
        // derivatives); only a Gauss–Seidel hold of a new value changes them here.
        let changed = port
            .in_vals
            .iter()
            .zip(&port.set_vals)
            .any(|(a, b)| a.to_bits() != b.to_bits());
        if changed {
            s.set_real(&port.in_vrs, &port.in_vals)?;
            port.set_vals.copy_from_slice(&port.in_vals);
        }
        if n_der > 0 {
            s.set_real_input_derivatives(
                &port.der_vrs[..n_der],
                &port.der_orders[..n_der],
                &port.der_vals[..n_der],
            )?;
            // The FMU moves these inputs along their polynomials during the step.
            for (sv, &d) in port.set_vals.iter_mut().zip(&port.has_der) {
                if d {
                    *sv = f64::NAN;
                }
            }
        }
        s.do_step(t, tn - t)
    }

    /// Initial exchange at t0 and the first recorded row. Called by [`Master::step`] if needed.
    pub fn start(&mut self) -> Result<()> {
        if self.next > 0 || self.hist_len > 0 {
            return Ok(());
        }
        // No output has been read yet: without a plan, enough passes for any feedthrough chain
        // through every component.
        self.exchange(self.opts.sweeps + self.slaves.len())?;
        self.push_history(self.points[0], false);
        if self.opts.output_derivatives {
            self.fetch_output_derivatives()?;
        }
        self.record(0)
    }

    /// One macro step; returns false when the run is complete.
    pub fn step(&mut self) -> Result<bool> {
        if self.hist_len == 0 {
            self.start()?;
        }
        if self.next + 1 >= self.points.len() {
            return Ok(false);
        }
        let t = self.points[self.next];
        let tn = self.points[self.next + 1];
        let ends_at_restart = self.point_restart[self.next + 1];
        match self.opts.algorithm {
            _ if self.flat.is_some() => {
                for oi in 0..self.order.len() {
                    self.flat_step_component(self.order[oi], t, tn)?;
                }
            }
            Algorithm::Jacobi => {
                for c in 0..self.slaves.len() {
                    self.step_component(c, t, tn, true)?;
                }
            }
            Algorithm::GaussSeidel => {
                for oi in 0..self.order.len() {
                    let c = self.order[oi];
                    self.step_component(c, t, tn, ends_at_restart)?;
                    let port = &mut self.ports[c];
                    // Only a component that a later one interpolates from needs reading now.
                    // (Without a plan the sweeps set inputs from out_vals before reading them.)
                    if port.out_vrs.is_empty() || (!port.feeds_later && self.plan.is_some()) {
                        continue;
                    }
                    self.slaves[c].get_real(&port.out_vrs, &mut port.out_vals)?;
                    port.fresh = true;
                    for (ci, cn) in self.conns.iter().enumerate() {
                        if cn.src == c {
                            self.new_y[ci] = self.ports[c].out_vals[cn.src_slot];
                        }
                    }
                }
            }
        }
        self.next += 1;
        self.exchange(self.opts.sweeps)?;
        self.push_history(tn, ends_at_restart);
        if self.opts.output_derivatives {
            self.fetch_output_derivatives()?;
        }
        let row = self.point_row[self.next];
        if row != usize::MAX {
            self.record(row)?;
        }
        Ok(self.next + 1 < self.points.len())
    }

    /// Runs to the end of the grid.
    pub fn run(&mut self) -> Result<()> {
        while self.step()? {}
        Ok(())
    }

    /// True when the exchange follows the outputs' dependencies (no feedthrough loop).
    pub fn has_exchange_plan(&self) -> bool {
        self.plan.is_some()
    }

    /// Gives the slaves back (e.g. to terminate them).
    pub fn into_slaves(self) -> Vec<S> {
        self.slaves
    }
}

/// Orders the exchange by direct feedthrough: an input is set once its source output has been
/// read, an output is read once every connected input it depends on has been set. Components are
/// visited in `order`, inputs and outputs grouped into one call each time. None when the
/// dependencies form a loop (an algebraic loop between components, or unknown dependencies that
/// act as one).
fn exchange_plan<S: CoSimSlave>(
    slaves: &[S],
    ports: &[Ports],
    conns: &[Conn],
    order: &[usize],
) -> Option<Vec<Action>> {
    let n = slaves.len();
    // deps[c][out slot] = input slots it depends on.
    let deps: Vec<Vec<Vec<usize>>> = (0..n)
        .map(|c| {
            let p = &ports[c];
            p.out_vrs
                .iter()
                .map(|&vr| match slaves[c].output_dependencies(vr) {
                    None => (0..p.in_vrs.len()).collect(),
                    Some(d) => (0..p.in_vrs.len())
                        .filter(|&s| d.contains(&p.in_vrs[s]))
                        .collect(),
                })
                .collect()
        })
        .collect();
    let mut in_done: Vec<Vec<bool>> = ports.iter().map(|p| vec![false; p.in_vrs.len()]).collect();
    let mut out_done: Vec<Vec<bool>> = ports.iter().map(|p| vec![false; p.out_vrs.len()]).collect();
    let mut plan = Vec::new();
    loop {
        let mut progress = false;
        for &c in order {
            let slots: Vec<usize> = (0..ports[c].in_vrs.len())
                .filter(|&s| {
                    let cn = conns[ports[c].in_conn[s]];
                    !in_done[c][s] && out_done[cn.src][cn.src_slot]
                })
                .collect();
            if !slots.is_empty() {
                for &s in &slots {
                    in_done[c][s] = true;
                }
                plan.push(Action {
                    comp: c,
                    set: true,
                    srcs: slots
                        .iter()
                        .map(|&s| {
                            let cn = conns[ports[c].in_conn[s]];
                            (cn.src, cn.src_slot)
                        })
                        .collect(),
                    vrs: slots.iter().map(|&s| ports[c].in_vrs[s]).collect(),
                    vals: vec![0.0; slots.len()],
                    slots,
                });
                progress = true;
            }
            let slots: Vec<usize> = (0..ports[c].out_vrs.len())
                .filter(|&s| !out_done[c][s] && deps[c][s].iter().all(|&i| in_done[c][i]))
                .collect();
            if !slots.is_empty() {
                for &s in &slots {
                    out_done[c][s] = true;
                }
                plan.push(Action {
                    comp: c,
                    set: false,
                    srcs: Vec::new(),
                    vrs: slots.iter().map(|&s| ports[c].out_vrs[s]).collect(),
                    vals: vec![0.0; slots.len()],
                    slots,
                });
                progress = true;
            }
        }
        let all = in_done.iter().flatten().all(|&d| d) && out_done.iter().flatten().all(|&d| d);
        if all {
            return Some(plan);
        }
        if !progress {
            return None;
        }
    }
}

fn strip(e: &Error) -> String {
    match e {
        Error::Fmi(m) => m.clone(),
        other => other.to_string(),
    }
}

#[cfg(test)]
mod tests;
