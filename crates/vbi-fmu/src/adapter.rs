//! The generic FMU model over a variable table: parameters, inputs, output caches and FMU states
//! are kept by [`TableModel`] from the table; a model supplies only its physics glue ([`Glue`]).
//!
//! This is the split of the Reference FMUs' `fmi2Functions.c` (generic) and `model.c` +
//! `config.h` (per model): a model is its table (`config.h`: the variables, their value
//! references, start values, rules and dependencies) and a [`Glue`] (`model.c`: build the physics
//! from the parameters, step it, compute the outputs), with the physics itself in `vbi-physics`.
//!
//! Outputs are cached: the first read after a change computes them, later reads reuse them. A
//! new input value marks stale only the outputs that depend on it (the table's `depends_on`, the
//! same data as the XML's ModelStructure), so a glue can update those alone (the Bridge's
//! `midspan.a` after a new contact force).
//!
//! # Directional derivatives: the step response
//!
//! `fmi2GetDirectionalDerivative` of these FMUs gives what a co-simulation master coupling them
//! implicitly needs (interface-Jacobian coupling): **after `fmi2DoStep(t, h)`**, the derivative
//! of each output at t + h with respect to each input's value held over that step (the input's
//! polynomial over [t, t + h] shifted by a constant; the outputs' direct feedthrough at t + h
//! included); **before any step**, the direct feedthrough ∂y/∂u at the current point, as FMI 2.0
//! defines it for Co-Simulation. [`TableModel`] keeps the last step's start, length and inputs
//! ([`StepRecord`], part of the FMU state); a [`Glue`] computes the derivatives from it
//! ([`Glue::directional_derivative`]): the models are linear apart from their contact
//! kinematics and a unilateral contact, so for most inputs the tangent of the step is the
//! model's own step of the perturbation (from rest, no gravity, in the same contact regime).

use std::cell::RefCell;

use crate::model::{
    all_finite, check_order, not_input, take, unknown_vr, InputPoly, Model, ModelSnapshot,
};
use crate::variables::{Causality, Table, VarType, Variable};
use vbi_core::{Error, Result};

/// Where a variable's value lives in a [`TableModel`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Slot {
    /// A Real parameter, index into the Real parameter values.
    Real(usize),
    /// An Integer parameter.
    Int(usize),
    /// A Real input.
    Input(usize),
    /// A Real output.
    Output(usize),
    /// An Integer output (discrete), index among the Integer outputs.
    IntOutput(usize),
}

/// Error for an input derivative refused by [`Model::set_input_derivative`].
#[cold]
fn not_input_derivative(vr: u32, order: i32) -> Error {
    match order {
        1 | 2 => not_input(vr),
        _ => Error::Fmi(format!(
            "input derivative order {order} not supported (1 or 2)"
        )),
    }
}

/// No slot (a value reference that is not in the table).
const NO_SLOT: u32 = u32::MAX;
const INDEX_BITS: u32 = (1 << 29) - 1;
/// The kind bits of [`Slot::Output`]: `packed ^ OUTPUT_BITS` is the index of an output and
/// at least 2^29 for any other slot.
const OUTPUT_BITS: u32 = 3 << 29;
/// The kind bits of [`Slot::Input`] (as [`OUTPUT_BITS`] for the inputs).
const INPUT_BITS: u32 = 2 << 29;

impl Slot {
    /// Packed into a `u32`: the kind in the three top bits, the index below.
    fn pack(self) -> u32 {
        let (kind, i) = match self {
            Slot::Real(i) => (0, i),
            Slot::Int(i) => (1, i),
            Slot::Input(i) => (2, i),
            Slot::Output(i) => (3, i),
            Slot::IntOutput(i) => (4, i),
        };
        (kind << 29) | i as u32
    }
    #[inline]
    fn unpack(s: u32) -> Option<Slot> {
        let i = (s & INDEX_BITS) as usize;
        match s >> 29 {
            _ if s == NO_SLOT => None,
            0 => Some(Slot::Real(i)),
            1 => Some(Slot::Int(i)),
            2 => Some(Slot::Input(i)),
            3 => Some(Slot::Output(i)),
            4 => Some(Slot::IntOutput(i)),
            _ => None,
        }
    }
}

/// Most outputs a table may have (the width of a [`Mask`]).
pub const MAX_OUTPUTS: usize = 192;

/// A set of outputs, by their index among the table's outputs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Mask([u64; MAX_OUTPUTS / 64]);

impl Mask {
    /// Every output.
    pub const ALL: Mask = Mask([u64::MAX; MAX_OUTPUTS / 64]);
    /// No output.
    pub const NONE: Mask = Mask([0; MAX_OUTPUTS / 64]);
    /// Output `i` alone.
    pub fn one(i: usize) -> Mask {
        let mut m = Mask::NONE;
        m.0[i / 64] = 1 << (i % 64);
        m
    }
    /// Is output `i` in the set?
    #[inline]
    pub fn has(&self, i: usize) -> bool {
        (self.0[i / 64] >> (i % 64)) & 1 == 1
    }
    #[inline]
    pub fn is_empty(&self) -> bool {
        *self == Mask::NONE
    }
    /// Adds the outputs of `other`.
    #[inline]
    pub fn add(&mut self, other: &Mask) {
        for (a, b) in self.0.iter_mut().zip(other.0) {
            *a |= b;
        }
    }
}

/// A table digested for the generic model: value reference → slot, the rows of each kind, and
/// the outputs each input affects.
#[derive(Debug)]
pub struct Layout {
    table: Table,
    /// [`Slot::pack`] of each value reference ([`NO_SLOT`] for none).
    slots: Vec<u32>,
    reals: Vec<&'static Variable>,
    ints: Vec<&'static Variable>,
    inputs: Vec<&'static Variable>,
    outputs: Vec<&'static Variable>,
    int_outputs: Vec<&'static Variable>,
    /// For each input, the outputs that depend on it directly.
    affects: Vec<Mask>,
}

impl Layout {
    /// The layout of `table`; panics on a table that is not well formed (duplicate value
    /// references, a dependency that is not an input, too many outputs), which the tables'
    /// tests rule out.
    pub fn new(table: Table) -> Self {
        let len = table.vars().iter().map(|v| v.vr as usize + 1).max();
        let mut l = Layout {
            table,
            slots: vec![NO_SLOT; len.unwrap_or(0)],
            reals: Vec::new(),
            ints: Vec::new(),
            inputs: Vec::new(),
            outputs: Vec::new(),
            int_outputs: Vec::new(),
            affects: Vec::new(),
        };
        for v in table.vars() {
            let slot = match (v.causality, v.ty) {
                (Causality::Parameter, VarType::Real) => Slot::Real(push(&mut l.reals, v)),
                (Causality::Parameter, VarType::Integer) => Slot::Int(push(&mut l.ints, v)),
                (Causality::Input, VarType::Real) => Slot::Input(push(&mut l.inputs, v)),
                (Causality::Output, VarType::Real) => Slot::Output(push(&mut l.outputs, v)),
                (Causality::Output, VarType::Integer) => {
                    Slot::IntOutput(push(&mut l.int_outputs, v))
                }
                other => panic!("{}: {other:?} variables are not supported", v.name),
            };
            let s = &mut l.slots[v.vr as usize];
            assert!(*s == NO_SLOT, "{}: duplicate value reference", v.name);
            *s = slot.pack();
        }
        assert!(
            l.outputs.len() <= MAX_OUTPUTS,
            "more than {MAX_OUTPUTS} outputs"
        );
        l.affects = vec![Mask::NONE; l.inputs.len()];
        for (o, v) in l.outputs.iter().enumerate() {
            for d in v.depends_on {
                let i = l.inputs.iter().position(|x| x.name == *d);
                let i = i.unwrap_or_else(|| panic!("{}: dependency {d} is not an input", v.name));
                l.affects[i].add(&Mask::one(o));
            }
        }
        l
    }

    pub fn table(&self) -> Table {
        self.table
    }
    /// The Real parameter rows, in the order of their values.
    pub fn real_params(&self) -> &[&'static Variable] {
        &self.reals
    }
    /// The Real input rows, in the order of the inputs.
    pub fn inputs(&self) -> &[&'static Variable] {
        &self.inputs
    }
    /// The Real output rows, in the order of the output values.
    pub fn outputs(&self) -> &[&'static Variable] {
        &self.outputs
    }
    /// The Integer output rows, in the order of [`Glue::integer_output`]'s index.
    pub fn int_outputs(&self) -> &[&'static Variable] {
        &self.int_outputs
    }

    #[inline]
    fn slot(&self, vr: u32) -> Option<Slot> {
        Slot::unpack(self.packed_slot(vr))
    }

    /// [`Slot::pack`] of `vr` ([`NO_SLOT`] for none).
    #[inline]
    fn packed_slot(&self, vr: u32) -> u32 {
        self.slots.get(vr as usize).copied().unwrap_or(NO_SLOT)
    }

    /// The index of input `vr` among the inputs, and at least 2^29 when `vr` is not an input.
    #[inline]
    fn input_index(&self, vr: u32) -> usize {
        (self.packed_slot(vr) ^ INPUT_BITS) as usize
    }
}

/// `n` packed inputs of a snapshot from `pos` on, into `out` (cleared first).
fn unpack_inputs(r: &[f64], pos: &mut usize, n: usize, out: &mut Vec<InputPoly>) -> Result<()> {
    out.clear();
    for _ in 0..n {
        out.push(InputPoly::unpack(take(r, pos, InputPoly::PACKED)?)?);
    }
    Ok(())
}

/// The inputs of `layout` at their start values.
fn inputs_of(layout: &Layout) -> Vec<InputPoly> {
    let start = |v: &&Variable| v.start.unwrap_or(0.0);
    layout
        .inputs
        .iter()
        .map(|v| InputPoly::new(start(v)))
        .collect()
}

#[cold]
fn not_known(vr: u32) -> Error {
    Error::Fmi(format!(
        "value reference {vr} is not a Real input: directional derivatives are taken with respect to inputs"
    ))
}

#[cold]
fn not_unknown(vr: u32) -> Error {
    Error::Fmi(format!(
        "value reference {vr} is not a Real output: directional derivatives are of outputs"
    ))
}

fn push(rows: &mut Vec<&'static Variable>, v: &'static Variable) -> usize {
    rows.push(v);
    rows.len() - 1
}

/// The parameter values of a model, by value reference.
#[derive(Clone, Copy, Debug)]
pub struct Params<'a> {
    layout: &'a Layout,
    reals: &'a [f64],
    ints: &'a [i32],
}

impl Params<'_> {
    /// The layout of the model's table.
    pub fn layout(&self) -> &Layout {
        self.layout
    }
    /// A Real parameter's value; panics on a value reference that is not one (glue code names
    /// its own table's constants, which the tests cover).
    pub fn real(&self, vr: u32) -> f64 {
        match self.layout.slot(vr) {
            Some(Slot::Real(i)) => self.reals[i],
            other => panic!("value reference {vr} is not a Real parameter ({other:?})"),
        }
    }
    /// An Integer parameter's value (panics as [`Params::real`]).
    pub fn int(&self, vr: u32) -> i32 {
        match self.layout.slot(vr) {
            Some(Slot::Int(i)) => self.ints[i],
            other => panic!("value reference {vr} is not an Integer parameter ({other:?})"),
        }
    }
}

/// What the glue sees of the model at a communication point.
#[derive(Clone, Copy, Debug)]
pub struct Ctx<'a> {
    /// Model time (s).
    pub t: f64,
    /// The inputs (table order of the inputs), each a polynomial over the coming step.
    pub inputs: &'a [InputPoly],
    pub params: Params<'a>,
}

/// The last step of a model: its start time and length and the inputs at its start (what the
/// step-response derivatives refer to).
#[derive(Clone, Debug, PartialEq)]
pub struct StepRecord {
    pub t: f64,
    pub h: f64,
    /// Table order of the inputs, as they were over the step.
    pub inputs: Vec<InputPoly>,
}

/// A message a model sends about a step (a loss of contact): logged by the instance through the
/// importer's logger after the step, as a warning (`logStatusWarning`, on by default) or an
/// event (`logEvents`).
#[derive(Clone, Debug, PartialEq)]
pub struct LogLine {
    pub warning: bool,
    pub text: String,
}

impl LogLine {
    pub fn warning(text: String) -> Self {
        LogLine {
            warning: true,
            text,
        }
    }
    pub fn event(text: String) -> Self {
        LogLine {
            warning: false,
            text,
        }
    }
}

/// The physics glue of one FMU model: build the physics from the parameters, step it, compute
/// the outputs. Everything FMI (value references, causality, states, caching) is
/// [`TableModel`]'s.
pub trait Glue: Sized + Send {
    /// True when [`Glue::directional_derivative`] is implemented (providesDirectionalDerivative).
    const DIRECTIONAL_DERIVATIVES: bool = false;
    /// The physics for these parameter values, each already checked by its row's rule and
    /// [`Glue::check_param`]; rules between parameters are checked here (the error names them).
    fn build(p: &Params) -> Result<Self>;
    /// A model-specific rule for one parameter value, beyond its row's
    /// [`Check`](crate::variables::Check).
    fn check_param(_vr: u32, _v: f64) -> Result<()> {
        Ok(())
    }
    /// Computes the output values into `out` (order of the table's outputs); at least those
    /// in `stale` (the others hold their last values, still valid).
    fn outputs(&self, c: &Ctx, stale: &Mask, out: &mut [f64]);
    /// The first and second time derivatives of every output along the inputs' polynomials.
    fn output_derivatives(&self, c: &Ctx, out: &mut [[f64; 2]]);
    /// Advances the physics from `c.t` by `h` under the inputs' polynomials; on an error nothing
    /// has changed.
    fn step(&mut self, c: &Ctx, h: f64) -> Result<()>;
    /// Moves the inputs to the end of a step of length `h` (each polynomial re-expanded there);
    /// called right after a successful [`Glue::step`].
    fn advance_inputs(&mut self, inputs: &mut [InputPoly], h: f64) {
        for i in inputs.iter_mut() {
            i.advance(h);
        }
    }
    /// Moves the messages about the last step into `out` (none by default).
    fn drain_log(&mut self, _out: &mut Vec<LogLine>) {}
    /// Appends the physical state to `out`.
    fn state(&self, out: &mut Vec<f64>);
    /// Restores a state written by [`Glue::state`] of the same physics.
    fn set_state(&mut self, s: &[f64]) -> Result<()>;
    /// True when every state value is finite.
    fn state_is_finite(&self) -> bool;
    /// The directional derivative of every output (table order of the outputs, into `out`) for
    /// the input perturbations `seed` (table order of the inputs). After a step (`last`; `c` is
    /// the model now, at the step's end): each output at the end of that step with each input's
    /// polynomial shifted by its seed over the whole step. Before any step (`last` None): the
    /// direct feedthrough at `c`. Must leave the model as it was (a scratch copy of the physics
    /// may be stepped).
    fn directional_derivative(
        &mut self,
        _c: &Ctx,
        _last: Option<&StepRecord>,
        _seed: &[f64],
        _out: &mut [f64],
    ) -> Result<()> {
        Err(Error::Fmi(
            "this model provides no directional derivatives".into(),
        ))
    }
    /// The value of Integer output `i` (table order of the Integer outputs; discrete: constant
    /// between steps).
    fn integer_output(&self, _i: usize) -> i32 {
        0
    }
}

/// The cached output values and which of them are stale.
#[derive(Clone, Debug)]
struct OutputCache {
    values: Vec<f64>,
    stale: Mask,
    /// Every value is finite (known when nothing is stale).
    finite: bool,
    /// Output derivatives (orders 1 and 2), valid when `derivatives_valid`.
    derivatives: Vec<[f64; 2]>,
    derivatives_valid: bool,
}

impl OutputCache {
    fn new(n: usize) -> Self {
        OutputCache {
            values: vec![0.0; n],
            stale: Mask::ALL,
            finite: false,
            derivatives: vec![[0.0; 2]; n],
            derivatives_valid: false,
        }
    }
    #[inline]
    fn forget(&mut self) {
        self.stale = Mask::ALL;
        self.derivatives_valid = false;
    }
    /// Computes the stale values by `glue` (none stale after), and whether all are finite.
    #[inline]
    fn update<G: Glue>(&mut self, glue: &G, c: &Ctx) {
        glue.outputs(c, &self.stale, &mut self.values);
        self.stale = Mask::NONE;
        self.finite = all_finite(&self.values);
    }
}

/// An FMU model from a variable table and a [`Glue`].
pub struct TableModel<G: Glue> {
    /// The table digested (each instance its own: the library keeps no heap memory of its own, so
    /// nothing is lost when it is unloaded).
    layout: Layout,
    reals: Vec<f64>,
    ints: Vec<i32>,
    inputs: Vec<InputPoly>,
    t: f64,
    glue: G,
    /// A rule between parameters that the current values break (checked when leaving
    /// initialization mode and at every step).
    conflict: Option<String>,
    cache: RefCell<OutputCache>,
    /// The last step (`stepped`: there was one since the start or a reset), and buffers for
    /// the directional derivatives' seed and outputs.
    last: StepRecord,
    stepped: bool,
    dd_seed: Vec<f64>,
    dd_out: Vec<f64>,
    /// Buffers a restored state's inputs and step-record inputs are unpacked into (swapped
    /// in when the whole state is found valid: no allocation per rollback).
    spare: (Vec<InputPoly>, Vec<InputPoly>),
}

/// What the glue sees: the time, the inputs and the parameters (from the model's fields, so
/// that the glue itself can be borrowed mutably beside it).
fn glue_view<'a>(
    t: f64,
    inputs: &'a [InputPoly],
    layout: &'a Layout,
    reals: &'a [f64],
    ints: &'a [i32],
) -> Ctx<'a> {
    Ctx {
        t,
        inputs,
        params: Params {
            layout,
            reals,
            ints,
        },
    }
}

impl<G: Glue> TableModel<G> {
    /// A fresh model of `table` with its start values.
    pub fn from_table(table: Table) -> Result<Self> {
        let layout = Layout::new(table);
        let start = |v: &&Variable| v.start.unwrap_or(0.0);
        let reals: Vec<f64> = layout.reals.iter().map(start).collect();
        let ints: Vec<i32> = layout.ints.iter().map(|v| start(v) as i32).collect();
        let inputs = inputs_of(&layout);
        let glue = G::build(&Params {
            layout: &layout,
            reals: &reals,
            ints: &ints,
        })?;
        let cache = RefCell::new(OutputCache::new(layout.outputs.len()));
        let (n_in, n_out) = (layout.inputs.len(), layout.outputs.len());
        Ok(TableModel {
            last: StepRecord {
                t: 0.0,
                h: 0.0,
                inputs: inputs_of(&layout),
            },
            stepped: false,
            dd_seed: vec![0.0; n_in],
            dd_out: vec![0.0; n_out],
            spare: (Vec::with_capacity(n_in), Vec::with_capacity(n_in)),
            layout,
            reals,
            ints,
            inputs,
            t: 0.0,
            glue,
            conflict: None,
            cache,
        })
    }

    pub fn layout(&self) -> &Layout {
        &self.layout
    }
    /// The physics glue.
    pub fn glue(&self) -> &G {
        &self.glue
    }
    /// The inputs, in the table order of the inputs.
    pub fn inputs(&self) -> &[InputPoly] {
        &self.inputs
    }

    fn params(&self) -> Params<'_> {
        Params {
            layout: &self.layout,
            reals: &self.reals,
            ints: &self.ints,
        }
    }

    /// What the glue sees now.
    pub fn ctx(&self) -> Ctx<'_> {
        glue_view(self.t, &self.inputs, &self.layout, &self.reals, &self.ints)
    }

    /// Parameters of a snapshot other than the current ones, each checked: (Reals, Integers).
    fn checked_params(&self, reals: &[f64], ints: &[i64]) -> Result<(Vec<f64>, Vec<i32>)> {
        let l = &self.layout;
        let mut out = Vec::with_capacity(ints.len());
        for (v, &i) in l.ints.iter().zip(ints) {
            let i = i32::try_from(i).map_err(|_| {
                Error::Fmi(
                    "FMU state does not fit this model: Integer parameter out of range".into(),
                )
            })?;
            self.check_param(v, i as f64)?;
            out.push(i);
        }
        for (v, &x) in l.reals.iter().zip(reals) {
            self.check_param(v, x)?;
        }
        Ok((reals.to_vec(), out))
    }

    /// Rebuilds the physics after a parameter change; a broken rule between parameters is kept
    /// as the conflict (reported when initialization ends or a step is asked for).
    fn rebuild(&mut self) -> Result<()> {
        match G::build(&self.params()) {
            Ok(g) => {
                self.glue = g;
                self.conflict = None;
            }
            Err(e @ Error::InvalidParameter { .. }) => self.conflict = Some(e.to_string()),
            Err(e) => return Err(e),
        }
        self.cache.get_mut().forget();
        Ok(())
    }

    /// The conflict between parameters, as an error.
    fn check_conflict(&self) -> Result<()> {
        match &self.conflict {
            None => Ok(()),
            Some(c) => Err(Error::Fmi(c.clone())),
        }
    }

    /// Brings the stale output values up to date.
    #[inline]
    fn refresh(&self) -> Result<()> {
        let mut c = self.cache.borrow_mut();
        if !c.stale.is_empty() {
            self.check_conflict()?;
            c.update(&self.glue, &self.ctx());
        }
        Ok(())
    }

    /// The output values (refreshed), in the table order of the outputs.
    pub fn output_values(&self) -> Result<Vec<f64>> {
        self.refresh()?;
        Ok(self.cache.borrow().values.clone())
    }

    /// Input `i` changed: its dependent outputs and all derivatives are stale.
    #[inline]
    fn input_changed(&mut self, i: usize) {
        let c = self.cache.get_mut();
        c.stale.add(&self.layout.affects[i]);
        c.derivatives_valid = false;
    }

    /// [`Model::get_reals`] one value at a time (while the parameters conflict: the outputs are
    /// errors, the parameters and inputs readable).
    #[cold]
    fn get_reals_one_by_one(&self, vrs: &[u32], out: &mut [f64]) -> Result<()> {
        for (o, &vr) in out.iter_mut().zip(vrs) {
            *o = self.get_real(vr)?;
        }
        Ok(())
    }

    /// Checks a parameter value against its row and the glue's rule.
    fn check_param(&self, v: &Variable, x: f64) -> Result<()> {
        v.check.check(v, x)?;
        G::check_param(v.vr, x)
    }
}

impl<G: Glue> Model for TableModel<G> {
    fn table(&self) -> Table {
        self.layout.table
    }
    fn time(&self) -> f64 {
        self.t
    }
    fn set_time(&mut self, t: f64) {
        self.t = t;
    }

    #[inline]
    fn get_real(&self, vr: u32) -> Result<f64> {
        match self.layout.slot(vr) {
            Some(Slot::Output(i)) => {
                self.refresh()?;
                Ok(self.cache.borrow().values[i])
            }
            Some(Slot::Real(i)) => Ok(self.reals[i]),
            Some(Slot::Input(i)) => Ok(self.inputs[i].value),
            Some(Slot::Int(_) | Slot::IntOutput(_)) => Err(Error::Fmi(format!(
                "value reference {vr} is an Integer variable"
            ))),
            None => Err(unknown_vr(vr)),
        }
    }

    /// One borrow of the cache (refreshed when stale), then the values: one model call per
    /// `fmi2GetReal`.
    #[inline]
    fn get_reals(&self, vrs: &[u32], out: &mut [f64]) -> Result<()> {
        if self.conflict.is_some() {
            return self.get_reals_one_by_one(vrs, out);
        }
        let mut c = self.cache.borrow_mut();
        if !c.stale.is_empty() {
            c.update(&self.glue, &self.ctx());
        }
        for (o, &vr) in out.iter_mut().zip(vrs) {
            // Outputs, the common read, first.
            let s = self.layout.packed_slot(vr);
            *o = match c.values.get((s ^ OUTPUT_BITS) as usize) {
                Some(&v) => v,
                None => self.get_real(vr)?,
            };
        }
        Ok(())
    }

    /// The cache (refreshed when stale) when it is all finite and every `vrs` is an output:
    /// a check of the value references, then the copies.
    #[inline]
    fn get_finite_outputs(&self, vrs: &[u32], out: &mut [f64]) -> bool {
        if self.conflict.is_some() {
            return false;
        }
        let mut c = self.cache.borrow_mut();
        if !c.stale.is_empty() {
            c.update(&self.glue, &self.ctx());
        }
        let n = c.values.len();
        let at = |vr: u32| (self.layout.packed_slot(vr) ^ OUTPUT_BITS) as usize;
        if !c.finite || !vrs.iter().all(|&vr| at(vr) < n) {
            return false;
        }
        for (o, &vr) in out.iter_mut().zip(vrs) {
            *o = c.values[at(vr)];
        }
        true
    }

    fn check_real(&self, vr: u32, v: f64) -> Result<()> {
        match self.layout.slot(vr) {
            Some(Slot::Real(i)) => self.check_param(self.layout.reals[i], v),
            Some(Slot::Input(_)) => Ok(()),
            Some(Slot::Output(_)) => Err(Error::Fmi(format!(
                "value reference {vr} is an output and cannot be set"
            ))),
            Some(Slot::Int(_) | Slot::IntOutput(_)) => Err(Error::Fmi(format!(
                "value reference {vr} is an Integer variable"
            ))),
            None => Err(unknown_vr(vr)),
        }
    }

    fn set_real(&mut self, vr: u32, v: f64) -> Result<()> {
        self.check_real(vr, v)?;
        match self.layout.slot(vr) {
            Some(Slot::Input(i)) => {
                if self.inputs[i].set(v) {
                    self.input_changed(i);
                }
                Ok(())
            }
            Some(Slot::Real(i)) => {
                self.reals[i] = v;
                self.rebuild()
            }
            _ => Err(unknown_vr(vr)),
        }
    }

    /// All or nothing: the value references are checked first, then the values set.
    #[inline]
    fn set_inputs(&mut self, vrs: &[u32], vals: &[f64]) -> bool {
        let n = self.inputs.len();
        if !vrs.iter().all(|&vr| self.layout.input_index(vr) < n) {
            return false;
        }
        for (&vr, &v) in vrs.iter().zip(vals) {
            let i = self.layout.input_index(vr);
            if self.inputs[i].set(v) {
                self.input_changed(i);
            }
        }
        true
    }

    fn get_integer(&self, vr: u32) -> Result<i32> {
        match self.layout.slot(vr) {
            Some(Slot::Int(i)) => Ok(self.ints[i]),
            Some(Slot::IntOutput(i)) => {
                self.check_conflict()?;
                Ok(self.glue.integer_output(i))
            }
            Some(_) => Err(Error::Fmi(format!(
                "value reference {vr} is a Real variable"
            ))),
            None => Err(unknown_vr(vr)),
        }
    }

    fn check_integer(&self, vr: u32, v: i32) -> Result<()> {
        match self.layout.slot(vr) {
            Some(Slot::Int(i)) => self.check_param(self.layout.ints[i], v as f64),
            Some(Slot::IntOutput(_)) => Err(Error::Fmi(format!(
                "value reference {vr} is an output and cannot be set"
            ))),
            Some(_) => Err(Error::Fmi(format!(
                "value reference {vr} is a Real variable"
            ))),
            None => Err(unknown_vr(vr)),
        }
    }

    fn set_integer(&mut self, vr: u32, v: i32) -> Result<()> {
        self.check_integer(vr, v)?;
        if let Some(Slot::Int(i)) = self.layout.slot(vr) {
            self.ints[i] = v;
        }
        self.rebuild()
    }

    fn set_input_derivative(&mut self, vr: u32, order: i32, v: f64) -> Result<()> {
        self.set_input_derivatives(&[vr], &[order], &[v])
            .then_some(())
            .ok_or_else(|| not_input_derivative(vr, order))
    }

    /// All or nothing, as [`Model::set_inputs`]: value references and orders are checked first.
    #[inline]
    fn set_input_derivatives(&mut self, vrs: &[u32], orders: &[i32], vals: &[f64]) -> bool {
        let n = self.inputs.len();
        let valid = |(&vr, &o): (&u32, &i32)| self.layout.input_index(vr) < n && (o == 1 || o == 2);
        if !vrs.iter().zip(orders).all(valid) {
            return false;
        }
        for ((&vr, &o), &v) in vrs.iter().zip(orders).zip(vals) {
            let set = self.inputs[self.layout.input_index(vr)].set_derivative(o, v);
            debug_assert!(set.is_ok(), "the orders are checked above");
        }
        // A derivative can change the values too (a contact's speed): everything is stale.
        self.cache.get_mut().forget();
        true
    }

    fn output_derivative(&self, vr: u32, order: i32) -> Result<f64> {
        check_order(order)?;
        let Some(Slot::Output(i)) = self.layout.slot(vr) else {
            return Err(Error::Fmi(format!(
                "value reference {vr} is not a Real output"
            )));
        };
        self.check_conflict()?;
        let mut c = self.cache.borrow_mut();
        if !c.derivatives_valid {
            self.glue
                .output_derivatives(&self.ctx(), &mut c.derivatives);
            c.derivatives_valid = true;
        }
        Ok(c.derivatives[i][order as usize - 1])
    }

    fn do_step(&mut self, h: f64) -> Result<()> {
        self.check_conflict()?;
        // Field by field (not `self.ctx()`): the glue is borrowed mutably beside it.
        let ctx = glue_view(self.t, &self.inputs, &self.layout, &self.reals, &self.ints);
        self.glue.step(&ctx, h)?;
        // The step record (what the directional derivatives refer to): one copy of the inputs
        // (a memcpy: cheaper than element by element for the 32-byte polynomials).
        self.last.inputs.copy_from_slice(&self.inputs);
        (self.last.t, self.last.h, self.stepped) = (self.t, h, true);
        self.glue.advance_inputs(&mut self.inputs, h);
        self.t += h;
        self.cache.get_mut().forget();
        if !self.glue.state_is_finite() {
            return Err(Error::Solver("the state became non-finite".into()));
        }
        Ok(())
    }

    fn provides_directional_derivative(&self) -> bool {
        G::DIRECTIONAL_DERIVATIVES
    }

    /// Maps the value references to the glue's seed (inputs) and outputs.
    fn directional_derivative(
        &mut self,
        unknowns: &[u32],
        knowns: &[u32],
        dv_known: &[f64],
        dv_unknown: &mut [f64],
    ) -> Result<()> {
        if !G::DIRECTIONAL_DERIVATIVES {
            return Err(Error::Fmi(
                "this model provides no directional derivatives".into(),
            ));
        }
        self.check_conflict()?;
        self.dd_seed.fill(0.0);
        for (&vr, &dv) in knowns.iter().zip(dv_known) {
            match self.layout.slot(vr) {
                Some(Slot::Input(i)) => self.dd_seed[i] += dv,
                _ => return Err(not_known(vr)),
            }
        }
        // Field by field (not `self.ctx()`): the glue is borrowed mutably beside it.
        let ctx = glue_view(self.t, &self.inputs, &self.layout, &self.reals, &self.ints);
        let last = self.stepped.then_some(&self.last);
        (self.glue).directional_derivative(&ctx, last, &self.dd_seed, &mut self.dd_out)?;
        for (o, &vr) in dv_unknown.iter_mut().zip(unknowns) {
            *o = match self.layout.slot(vr) {
                Some(Slot::Output(i)) => self.dd_out[i],
                _ => return Err(not_unknown(vr)),
            };
        }
        Ok(())
    }

    fn nonfinite_output(&self) -> Option<(&'static str, f64)> {
        if self.refresh().is_err() {
            return None;
        }
        let c = self.cache.borrow();
        c.values
            .iter()
            .zip(&self.layout.outputs)
            .find(|(x, _)| !x.is_finite())
            .map(|(&x, v)| (v.name, x))
    }

    fn ready(&self) -> Result<()> {
        self.check_conflict()
    }

    fn drain_log(&mut self, out: &mut Vec<LogLine>) {
        self.glue.drain_log(out)
    }

    /// `[t, Real parameters…, inputs (packed)…, last step…, state…]` and the Integer
    /// parameters.
    fn snapshot(&self) -> ModelSnapshot {
        let mut s = ModelSnapshot {
            reals: Vec::new(),
            ints: Vec::new(),
        };
        self.snapshot_into(&mut s);
        s
    }

    fn snapshot_into(&self, s: &mut ModelSnapshot) {
        let reals = &mut s.reals;
        reals.clear();
        reals.push(self.t);
        reals.extend_from_slice(&self.reals);
        for i in &self.inputs {
            reals.extend_from_slice(&i.packed());
        }
        // The last step (for the directional derivatives): stepped, t, h, its inputs.
        reals.extend([f64::from(u8::from(self.stepped)), self.last.t, self.last.h]);
        for i in &self.last.inputs {
            reals.extend_from_slice(&i.packed());
        }
        self.glue.state(reals);
        s.ints.clear();
        s.ints.extend(self.ints.iter().map(|&i| i as i64));
    }

    fn restore(&mut self, s: &ModelSnapshot) -> Result<()> {
        let bad = |why: &str| Error::Fmi(format!("FMU state does not fit this model: {why}"));
        let l = &self.layout;
        if s.ints.len() != l.ints.len() {
            return Err(bad("wrong number of Integer parameters"));
        }
        let mut pos = 0;
        let t = take(&s.reals, &mut pos, 1)?[0];
        let reals = take(&s.reals, &mut pos, l.reals.len())?;
        // The same parameters as now (a rollback to a state of this run): valid, the same
        // physics (its caches kept), nothing to check or rebuild.
        let bits = |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits());
        let same_ints = (s.ints.iter().zip(&self.ints)).all(|(&a, &b)| a == i64::from(b));
        let same = self.conflict.is_none() && bits(reals, &self.reals) && same_ints;
        let params = match same {
            true => None,
            false => Some(self.checked_params(reals, &s.ints)?),
        };
        let (mut inputs, mut last_inputs) = std::mem::take(&mut self.spare);
        unpack_inputs(&s.reals, &mut pos, l.inputs.len(), &mut inputs)?;
        let [stepped, last_t, last_h] = take(&s.reals, &mut pos, 3)? else {
            return Err(bad("no last step"));
        };
        let (stepped, last_t, last_h) = (*stepped, *last_t, *last_h);
        if !(stepped == 0.0 || stepped == 1.0) || !last_t.is_finite() || !last_h.is_finite() {
            return Err(bad("corrupt last step"));
        }
        unpack_inputs(&s.reals, &mut pos, l.inputs.len(), &mut last_inputs)?;
        if !t.is_finite() {
            return Err(bad("non-finite time"));
        }
        match params {
            None => self.glue.set_state(&s.reals[pos..])?,
            Some((reals, ints)) => {
                let mut glue = G::build(&Params {
                    layout: l,
                    reals: &reals,
                    ints: &ints,
                })?;
                glue.set_state(&s.reals[pos..])?;
                (self.glue, self.reals, self.ints) = (glue, reals, ints);
            }
        }
        std::mem::swap(&mut self.inputs, &mut inputs);
        std::mem::swap(&mut self.last.inputs, &mut last_inputs);
        self.spare = (inputs, last_inputs);
        (self.t, self.last.t, self.last.h) = (t, last_t, last_h);
        self.stepped = stepped == 1.0;
        self.conflict = None;
        self.cache.get_mut().forget();
        Ok(())
    }

    fn reset(&mut self) {
        if let Ok(fresh) = TableModel::from_table(self.layout.table) {
            *self = fresh;
        }
    }
}
