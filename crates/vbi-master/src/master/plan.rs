//! The exchange plan: the fmi2SetReal / fmi2GetReal calls of a communication point, compiled into
//! one flat buffer of values.
//!
//! Every value the exchange reads or sets has a fixed *place* in the buffer: an input set is a
//! copy from its source output's place, then one `fmi2SetReal` of a contiguous run of places; an
//! output read is one `fmi2GetReal` into a run of places. The recorder and the history read the
//! places too, so after the exchange nothing is copied again.
//!
//! The calls come from the outputs' direct dependencies (ModelStructure) when those allow it
//! ([`ExchangePlan::by_dependencies`]): each input is set once, after its source output was read
//! for the last time, and each output is read once, after every input it depends on was set. When
//! the dependencies form a loop (an algebraic loop, or unknown dependencies that act as one),
//! the calls are *sweeps*: passes over the components in order, each setting all its inputs and
//! reading all its outputs.
//!
//! Invariants the master relies on:
//! - every input slot is set by exactly one call of a pass, every output slot read by exactly
//!   one, so each has one place ([`ExchangePlan::held`], [`ExchangePlan::source_value`]);
//! - a place of an input holds the value the FMU was last given (the master writes it back when
//!   it sets an input itself, [`ExchangePlan::set_held`]);
//! - a component whose exchanged outputs were read just after its step, with nothing set or
//!   stepped since, is *fresh*: a dependency-plan read of only those outputs is then skipped, as
//!   its places already hold the values.

use super::topology::{Recorded, Topology};
use super::CoSimSlave;
use vbi_core::Result;

/// One call of the plan: `fmi2SetReal` (after the copies `copy_lo..copy_hi`) or `fmi2GetReal` of
/// the places `lo..hi` on `comp`.
#[derive(Clone, Copy, Debug)]
struct Call {
    comp: usize,
    set: bool,
    lo: usize,
    hi: usize,
    copy_lo: usize,
    copy_hi: usize,
    /// A read of exchanged outputs only, skipped when the component is fresh.
    skippable: bool,
}

/// A call before places are assigned: set or read some slots of a component.
#[derive(Debug)]
struct Draft {
    comp: usize,
    set: bool,
    slots: Vec<usize>,
}

/// A copy of the plan's values, to restore them with the slaves' states (rollback).
#[derive(Clone, Debug)]
pub(super) struct PlanSnapshot {
    buf: Vec<f64>,
    fresh: Vec<bool>,
}

/// The compiled exchange (see the module docs).
#[derive(Clone, Debug)]
pub(super) struct ExchangePlan {
    buf: Vec<f64>,
    /// Value references, in the places of `buf`.
    vrs: Vec<u32>,
    calls: Vec<Call>,
    /// (from, to) places: set calls' inputs from their sources' outputs.
    copies: Vec<(usize, usize)>,
    /// Place of each component's input and output slots.
    in_at: Vec<Vec<usize>>,
    out_at: Vec<Vec<usize>>,
    /// Place of each connection's source output.
    conn_at: Vec<usize>,
    /// Place of the recorded (not exchanged) outputs of each component: read with its last
    /// exchange read, or by a call of `rec_calls` (at recorded points only).
    rec_at: Vec<Option<usize>>,
    rec_calls: Vec<Call>,
    /// Post-step reads (Gauss–Seidel): exchanged output references and values per component.
    out_vrs: Vec<Vec<u32>>,
    out_vals: Vec<Vec<f64>>,
    fresh: Vec<bool>,
    by_dependencies: bool,
    /// Passes of a sweeps plan at later points and at the first one.
    sweeps: usize,
    first_sweeps: usize,
}

impl ExchangePlan {
    /// Compiles the plan of `topo`. The `recorded` outputs that are not exchanged are read with
    /// their component's last exchange read when every input is set by then (the values are the
    /// same as a read of their own: nothing is set or stepped in between).
    pub fn new<S: CoSimSlave>(
        slaves: &[S],
        topo: &Topology,
        recorded: &[Recorded],
        sweeps: usize,
    ) -> Self {
        let (drafts, by_dependencies) = match dependency_drafts(slaves, topo) {
            Some(d) => (d, true),
            None => (sweep_drafts(topo), false),
        };
        let n = topo.ports.len();
        let mut plan = ExchangePlan {
            buf: Vec::new(),
            vrs: Vec::new(),
            calls: Vec::with_capacity(drafts.len()),
            copies: Vec::new(),
            in_at: topo.ports.iter().map(|p| vec![0; p.in_vrs.len()]).collect(),
            out_at: topo
                .ports
                .iter()
                .map(|p| vec![0; p.out_vrs.len()])
                .collect(),
            conn_at: Vec::new(),
            rec_at: vec![None; n],
            rec_calls: Vec::new(),
            out_vrs: topo.ports.iter().map(|p| p.out_vrs.clone()).collect(),
            out_vals: topo
                .ports
                .iter()
                .map(|p| vec![0.0; p.out_vrs.len()])
                .collect(),
            fresh: vec![false; n],
            by_dependencies,
            sweeps,
            first_sweeps: sweeps + n,
        };
        plan.place(&drafts, topo, recorded);
        plan.connect(&drafts, topo);
        plan
    }

    /// Assigns the places of every call, in call order; recorded outputs join their component's
    /// last call when it is a read of a dependency plan, else get a call of their own.
    fn place(&mut self, drafts: &[Draft], topo: &Topology, recorded: &[Recorded]) {
        for (i, d) in drafts.iter().enumerate() {
            let lo = self.vrs.len();
            let port = &topo.ports[d.comp];
            let (vrs, at) = match d.set {
                true => (&port.in_vrs, &mut self.in_at[d.comp]),
                false => (&port.out_vrs, &mut self.out_at[d.comp]),
            };
            for (k, &s) in d.slots.iter().enumerate() {
                self.vrs.push(vrs[s]);
                at[s] = lo + k;
            }
            let last = !drafts[i + 1..].iter().any(|e| e.comp == d.comp);
            // Only a component read after its step (it feeds a later one) can be fresh.
            let mut skippable = self.by_dependencies && !d.set && port.feeds_later;
            if last && self.by_dependencies && !d.set {
                let rec = other_recorded(recorded, d.comp);
                if !rec.is_empty() {
                    self.rec_at[d.comp] = Some(self.vrs.len());
                    self.vrs.extend(rec);
                    skippable = false;
                }
            }
            self.calls.push(Call {
                comp: d.comp,
                set: d.set,
                lo,
                hi: self.vrs.len(),
                copy_lo: 0,
                copy_hi: 0,
                skippable,
            });
        }
        for c in 0..topo.ports.len() {
            let rec = other_recorded(recorded, c);
            if self.rec_at[c].is_none() && !rec.is_empty() {
                let lo = self.vrs.len();
                self.rec_at[c] = Some(lo);
                self.vrs.extend(rec);
                self.rec_calls.push(Call {
                    comp: c,
                    set: false,
                    lo,
                    hi: self.vrs.len(),
                    copy_lo: 0,
                    copy_hi: 0,
                    skippable: false,
                });
            }
        }
        self.buf = vec![0.0; self.vrs.len()];
    }

    /// The copies of the set calls and the places of the connections' sources.
    fn connect(&mut self, drafts: &[Draft], topo: &Topology) {
        for (call, d) in self.calls.iter_mut().zip(drafts) {
            call.copy_lo = self.copies.len();
            if d.set {
                for &s in &d.slots {
                    let cn = topo.conns[topo.ports[d.comp].in_conn[s]];
                    let from = self.out_at[cn.src][cn.src_slot];
                    self.copies.push((from, self.in_at[d.comp][s]));
                }
            }
            call.copy_hi = self.copies.len();
        }
        self.conn_at = topo
            .conns
            .iter()
            .map(|c| self.out_at[c.src][c.src_slot])
            .collect();
    }

    /// A snapshot of the values (allocated once; see [`ExchangePlan::save_to`]).
    pub fn snapshot(&self) -> PlanSnapshot {
        PlanSnapshot {
            buf: self.buf.clone(),
            fresh: self.fresh.clone(),
        }
    }

    /// Copies the values into `s` (no allocation).
    pub fn save_to(&self, s: &mut PlanSnapshot) {
        s.buf.copy_from_slice(&self.buf);
        s.fresh.copy_from_slice(&self.fresh);
    }

    /// Restores the values of `s`.
    pub fn restore_from(&mut self, s: &PlanSnapshot) {
        self.buf.copy_from_slice(&s.buf);
        self.fresh.copy_from_slice(&s.fresh);
    }

    /// True when the calls follow the outputs' dependencies (no feedthrough loop).
    pub fn by_dependencies(&self) -> bool {
        self.by_dependencies
    }

    /// Runs the exchange: once for a dependency plan; `sweeps` passes of a sweeps plan (at the
    /// first point, when no output has been read yet, enough for any feedthrough chain).
    #[inline]
    pub fn run<S: CoSimSlave>(&mut self, slaves: &mut [S], first: bool) -> Result<()> {
        let passes = match (self.by_dependencies, first) {
            (true, _) => 1,
            (false, false) => self.sweeps,
            (false, true) => self.first_sweeps,
        };
        for _ in 0..passes {
            for call in &self.calls {
                let slave = &mut slaves[call.comp];
                let vrs = &self.vrs[call.lo..call.hi];
                if call.set {
                    for &(from, to) in &self.copies[call.copy_lo..call.copy_hi] {
                        self.buf[to] = self.buf[from];
                    }
                    self.fresh[call.comp] = false;
                    slave.set_real(vrs, &self.buf[call.lo..call.hi])?;
                } else if !(call.skippable && self.fresh[call.comp]) {
                    slave.get_real(vrs, &mut self.buf[call.lo..call.hi])?;
                }
            }
        }
        Ok(())
    }

    /// Reads every exchanged output of component `c` right after its step (Gauss–Seidel: a later
    /// component interpolates through the new values); `c` is fresh until set or stepped.
    pub fn read_outputs<S: CoSimSlave>(&mut self, c: usize, slave: &mut S) -> Result<()> {
        slave.get_real(&self.out_vrs[c], &mut self.out_vals[c])?;
        for (&at, &v) in self.out_at[c].iter().zip(&self.out_vals[c]) {
            self.buf[at] = v;
        }
        self.fresh[c] = true;
        Ok(())
    }

    /// Component `c` steps: its outputs are no longer current.
    #[inline]
    pub fn mark_stepped(&mut self, c: usize) {
        self.fresh[c] = false;
    }

    /// The newest value of connection `ci`'s source output.
    #[inline]
    pub fn source_value(&self, ci: usize) -> f64 {
        self.buf[self.conn_at[ci]]
    }

    /// The buffer and each connection's place in it (`source_value(ci)` is
    /// `values[places[ci]]`).
    #[inline]
    pub fn source_places(&self) -> (&[f64], &[usize]) {
        (&self.buf, &self.conn_at)
    }

    /// The value input slot `slot` of component `c` was last given.
    #[inline]
    pub fn held(&self, c: usize, slot: usize) -> f64 {
        self.buf[self.in_at[c][slot]]
    }

    /// Component `c`'s inputs were set to `vals` (one per input slot) outside the exchange.
    pub fn set_held(&mut self, c: usize, vals: &[f64]) {
        for (&at, &v) in self.in_at[c].iter().zip(vals) {
            self.buf[at] = v;
        }
    }

    /// Reads the recorded outputs that the exchange does not read (a call per component;
    /// inlined into the recorder's one call per macro step).
    #[inline(always)]
    pub fn read_recorded<S: CoSimSlave>(&mut self, slaves: &mut [S]) -> Result<()> {
        for call in &self.rec_calls {
            let vrs = &self.vrs[call.lo..call.hi];
            slaves[call.comp].get_real(vrs, &mut self.buf[call.lo..call.hi])?;
        }
        Ok(())
    }

    /// The values at every place (for the recorder).
    #[inline]
    pub fn values(&self) -> &[f64] {
        &self.buf
    }

    /// Place of output slot `slot` of component `c`.
    pub fn out_place(&self, c: usize, slot: usize) -> usize {
        self.out_at[c][slot]
    }

    /// Place of the recorded, not exchanged outputs of component `c` (in record order).
    pub fn recorded_place(&self, c: usize) -> Option<usize> {
        self.rec_at[c]
    }
}

/// The recorded, not exchanged outputs of component `c`, in record order.
pub(super) fn other_recorded(recorded: &[Recorded], c: usize) -> Vec<u32> {
    recorded
        .iter()
        .filter_map(|r| match *r {
            Recorded::Other { comp, vr } if comp == c => Some(vr),
            _ => None,
        })
        .collect()
}

/// One pass over the components in order: set all inputs, read all outputs.
fn sweep_drafts(topo: &Topology) -> Vec<Draft> {
    let mut drafts = Vec::new();
    for &c in &topo.order {
        let p = &topo.ports[c];
        for (set, n) in [(true, p.in_vrs.len()), (false, p.out_vrs.len())] {
            if n > 0 {
                drafts.push(Draft {
                    comp: c,
                    set,
                    slots: (0..n).collect(),
                });
            }
        }
    }
    drafts
}

/// Orders the exchange by direct feedthrough: an input is set once its source output has been
/// read, an output is read once every connected input it depends on has been set. Components are
/// visited in order, inputs and outputs grouped into one call each time. None when the
/// dependencies form a loop.
fn dependency_drafts<S: CoSimSlave>(slaves: &[S], topo: &Topology) -> Option<Vec<Draft>> {
    let deps = input_dependencies(slaves, topo);
    let ports = &topo.ports;
    let mut in_done: Vec<Vec<bool>> = ports.iter().map(|p| vec![false; p.in_vrs.len()]).collect();
    let mut out_done: Vec<Vec<bool>> = ports.iter().map(|p| vec![false; p.out_vrs.len()]).collect();
    let mut drafts = Vec::new();
    loop {
        let mut progress = false;
        for &c in &topo.order {
            let ready: Vec<usize> = (0..ports[c].in_vrs.len())
                .filter(|&s| {
                    let cn = topo.conns[ports[c].in_conn[s]];
                    !in_done[c][s] && out_done[cn.src][cn.src_slot]
                })
                .collect();
            progress |= take(&mut drafts, c, true, ready, &mut in_done[c]);
            let ready: Vec<usize> = (0..ports[c].out_vrs.len())
                .filter(|&s| !out_done[c][s] && deps[c][s].iter().all(|&i| in_done[c][i]))
                .collect();
            progress |= take(&mut drafts, c, false, ready, &mut out_done[c]);
        }
        if in_done.iter().chain(&out_done).flatten().all(|&d| d) {
            return Some(drafts);
        }
        if !progress {
            return None;
        }
    }
}

/// Appends a call of the `ready` slots (if any) and marks them done.
fn take(
    drafts: &mut Vec<Draft>,
    comp: usize,
    set: bool,
    ready: Vec<usize>,
    done: &mut [bool],
) -> bool {
    if ready.is_empty() {
        return false;
    }
    for &s in &ready {
        done[s] = true;
    }
    drafts.push(Draft {
        comp,
        set,
        slots: ready,
    });
    true
}

/// `deps[c][out slot]`: the input slots of `c` that the output depends on (all when unknown).
fn input_dependencies<S: CoSimSlave>(slaves: &[S], topo: &Topology) -> Vec<Vec<Vec<usize>>> {
    topo.ports
        .iter()
        .zip(slaves)
        .map(|(p, s)| {
            p.out_vrs
                .iter()
                .map(|&vr| match s.output_dependencies(vr) {
                    None => (0..p.in_vrs.len()).collect(),
                    Some(d) => (0..p.in_vrs.len())
                        .filter(|&i| d.contains(&p.in_vrs[i]))
                        .collect(),
                })
                .collect()
        })
        .collect()
}
