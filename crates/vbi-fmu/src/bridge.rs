//! The Bridge FMU: a simply supported beam under K moving contacts (K = 1..=[`MAX_CONTACTS`]):
//! its variable table and the glue over [`vbi_physics::BridgeDynamics`] (the modal beam, or the
//! FE beam when `n_elements` ≥ 2).
//!
//! One contact has the inputs `contact.F`, `contact.x`, `contact.vx` and the outputs `contact.w`,
//! `contact.v`; K > 1 contacts have `contact[k].F` … `contact[k].v`, k = 1..K (FMI 2.0 structured
//! names). Every Bridge has `midspan.w`, `midspan.v`, `midspan.a`.

use std::cell::RefCell;
use std::sync::OnceLock;

use crate::adapter::{Ctx, Glue, Mask, Params, StepRecord, TableModel};
use crate::model::InputPoly;
use crate::variables::{Check, Table, Variable};
use vbi_core::{Error, Result};
use vbi_physics::fe_modal::MAX_MODAL_ELEMENTS;
use vbi_physics::{
    bridge_dynamics, AnyDynamics, BridgeDynamics, BridgeParams, ContactPath, MAX_MODES,
};

pub const VR_L: u32 = 0;
pub const VR_E: u32 = 1;
pub const VR_I: u32 = 2;
pub const VR_M: u32 = 3;
pub const VR_C: u32 = 4;
pub const VR_N_MODES: u32 = 5;
pub const VR_N_ELEMENTS: u32 = 6;
pub const VR_ZETA: u32 = 7;
pub const VR_F1: u32 = 8;
/// Inputs and outputs of the one-contact Bridge.
pub const VR_F: u32 = 10;
pub const VR_X: u32 = 11;
pub const VR_VX: u32 = 12;
pub const VR_W: u32 = 20;
pub const VR_V: u32 = 21;
pub const VR_MID_W: u32 = 22;
pub const VR_MID_A: u32 = 23;
pub const VR_MID_V: u32 = 24;

/// Most contacts a Bridge FMU carries.
pub const MAX_CONTACTS: usize = 64;

/// Value references of contact k (1-based) of a Bridge with `n` contacts: `[F, x, vx, w, v]`
/// (one contact: 10, 11, 12, 20, 21; several: 1000 + 10 (k − 1) + 0..4).
pub fn contact_vrs(n: usize, k: usize) -> [u32; 5] {
    if n == 1 {
        return [VR_F, VR_X, VR_VX, VR_W, VR_V];
    }
    let b = 1000 + 10 * (k as u32 - 1);
    [b, b + 1, b + 2, b + 3, b + 4]
}

/// The Bridge's parameters (docs/design.md §2, plus `n_elements`, `zeta`, `f1`).
static PARAMETERS: &[Variable] = &[
    Variable::param("L", VR_L, "m", 30.0, "Span length").checked(Check::Positive),
    Variable::param(
        "E",
        VR_E,
        "Pa",
        205.0e9,
        "Young's modulus (not used when f1 > 0)",
    )
    .checked(Check::Positive),
    Variable::param(
        "I",
        VR_I,
        "m4",
        0.08143,
        "Second moment of area (not used when f1 > 0)",
    )
    .checked(Check::Positive),
    Variable::param("m", VR_M, "kg/m", 2971.0, "Mass per unit length").checked(Check::Positive),
    Variable::param(
        "c",
        VR_C,
        "N.s/m2",
        1744.0,
        "Viscous damping per unit length (mass proportional); set it to 0 to damp by zeta instead",
    )
    .checked(Check::NonNegative),
    Variable::param(
        "zeta",
        VR_ZETA,
        "",
        0.0,
        "Damping ratio of every mode, 0 <= zeta < 1 (EN 1991-2); 0: not used (damping by c). \
         zeta > 0 needs c = 0: giving both is an error",
    )
    .checked(Check::Ratio),
    Variable::param(
        "f1",
        VR_F1,
        "Hz",
        0.0,
        "First natural frequency; 0: not used (EI = E I). f1 > 0 sets EI = m (2 L^2 f1 / pi)^2 \
         in place of E and I",
    )
    .checked(Check::NonNegative),
    Variable::param(
        "n_modes",
        VR_N_MODES,
        "",
        1.0,
        "Number of sine modes N (1..1000)",
    )
    .integer()
    .bounds(Some(1.0), Some(MAX_MODES as f64)),
    Variable::param(
        "n_elements",
        VR_N_ELEMENTS,
        "",
        0.0,
        "0: modal beam (n_modes sine modes); 2..1000: finite-element beam of that many cubic Hermite elements, all its eigenmodes advanced exactly (n_modes ignored)",
    )
    .integer()
    .bounds(Some(0.0), Some(MAX_MODAL_ELEMENTS as f64)),
];

/// The names and dependencies of the contacts of a Bridge with several contacts (static text:
/// the tables hold no heap memory, so nothing is left behind when the library is unloaded).
macro_rules! contact_names {
    ($($k:literal)*) => {
        /// `contact[k].F`, `.x`, `.vx`, `.w`, `.v` of contact k = 1..=64 (index k − 1).
        static NAMES: [[&str; 5]; MAX_CONTACTS] = [$([
            concat!("contact[", $k, "].F"),
            concat!("contact[", $k, "].x"),
            concat!("contact[", $k, "].vx"),
            concat!("contact[", $k, "].w"),
            concat!("contact[", $k, "].v"),
        ]),*];
        /// The inputs contact k's `w` depends on.
        static DEPS_W: [[&str; 1]; MAX_CONTACTS] = [$([concat!("contact[", $k, "].x")]),*];
        /// The inputs contact k's `v` depends on.
        static DEPS_V: [[&str; 2]; MAX_CONTACTS] =
            [$([concat!("contact[", $k, "].x"), concat!("contact[", $k, "].vx")]),*];
        /// F and x of every contact in order: `midspan.a` of K contacts depends on the first 2K.
        static FORCES: [&str; 2 * MAX_CONTACTS] =
            [$(concat!("contact[", $k, "].F"), concat!("contact[", $k, "].x")),*];
    };
}

contact_names!(
    1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16 17 18 19 20 21 22 23 24 25 26 27 28 29 30 31 32
    33 34 35 36 37 38 39 40 41 42 43 44 45 46 47 48 49 50 51 52 53 54 55 56 57 58 59 60 61 62 63 64
);

/// The one-contact Bridge's names (today's, `contact.*`) and dependencies.
static ONE_NAMES: [&str; 5] = [
    "contact.F",
    "contact.x",
    "contact.vx",
    "contact.w",
    "contact.v",
];
static ONE_DEPS_W: [&str; 1] = ["contact.x"];
static ONE_DEPS_V: [&str; 2] = ["contact.x", "contact.vx"];
static ONE_FORCES: [&str; 2] = ["contact.F", "contact.x"];

/// Rows of a Bridge with `n` contacts.
fn row_count(n: usize) -> usize {
    PARAMETERS.len() + 5 * n + 3
}

/// Most rows of a Bridge table.
const MAX_ROWS: usize = 9 + 5 * MAX_CONTACTS + 3;

/// Names of contact `k` (1-based) among `n`: `[F, x, vx, w, v]`, and the dependencies of its
/// `w` and `v`.
fn names(
    n: usize,
    k: usize,
) -> (
    &'static [&'static str; 5],
    &'static [&'static str],
    &'static [&'static str],
) {
    if n == 1 {
        (&ONE_NAMES, &ONE_DEPS_W, &ONE_DEPS_V)
    } else {
        (&NAMES[k - 1], &DEPS_W[k - 1], &DEPS_V[k - 1])
    }
}

/// The rows of the `n`-contact Bridge: parameters, the contacts' inputs, their outputs, midspan
/// (unused rows at the end of the buffer).
fn rows(n: usize) -> [Variable; MAX_ROWS] {
    let mut v = [PARAMETERS[0]; MAX_ROWS];
    v[..PARAMETERS.len()].copy_from_slice(PARAMETERS);
    let mut i = PARAMETERS.len();
    let mut push = |row: Variable| {
        v[i] = row;
        i += 1;
    };
    let speed = if n == 1 {
        "Contact speed along the track (moves contact.x within a step)"
    } else {
        "Contact speed along the track (moves the contact's position within a step)"
    };
    for k in 1..=n {
        let ([f, x, vx, _, _], [nf, nx, nvx, _, _]) = (contact_vrs(n, k), names(n, k).0);
        push(Variable::input(
            nf,
            f,
            "N",
            0.0,
            "Contact force on the beam, positive downward",
        ));
        push(Variable::input(
            nx,
            x,
            "m",
            0.0,
            "Contact position along the track (on the span for 0 <= x <= L)",
        ));
        push(Variable::input(nvx, vx, "m/s", 0.0, speed));
    }
    for k in 1..=n {
        let [_, _, _, w, wd] = contact_vrs(n, k);
        let (nm, deps_w, deps_v) = names(n, k);
        push(Variable::output(
            nm[3],
            w,
            "m",
            "Beam deflection at the contact, positive downward (0 off the span)",
            deps_w,
        ));
        push(Variable::output(
            nm[4],
            wd,
            "m/s",
            "Total time derivative of the deflection seen by the moving contact",
            deps_v,
        ));
    }
    let forces: &'static [&'static str] = if n == 1 {
        &ONE_FORCES
    } else {
        &FORCES[..2 * n]
    };
    push(Variable::output(
        "midspan.w",
        VR_MID_W,
        "m",
        "Midspan deflection",
        &[],
    ));
    push(Variable::output(
        "midspan.a",
        VR_MID_A,
        "m/s2",
        "Midspan acceleration",
        forces,
    ));
    push(Variable::output(
        "midspan.v",
        VR_MID_V,
        "m/s",
        "Midspan velocity",
        &[],
    ));
    v
}

/// The variable table of the `n`-contact Bridge (built once per n, in static memory).
pub fn table(n: usize) -> Result<Table> {
    static TABLES: [OnceLock<[Variable; MAX_ROWS]>; MAX_CONTACTS] =
        [const { OnceLock::new() }; MAX_CONTACTS];
    check_contacts(n)?;
    Ok(Table(
        &TABLES[n - 1].get_or_init(|| rows(n))[..row_count(n)],
    ))
}

/// Refuses a contact count outside 1..=[`MAX_CONTACTS`].
pub fn check_contacts(n: usize) -> Result<()> {
    if (1..=MAX_CONTACTS).contains(&n) {
        Ok(())
    } else {
        Err(Error::param(
            "contacts",
            format!("a Bridge has 1..={MAX_CONTACTS} contacts, got {n}"),
        ))
    }
}

/// The bridge parameters of the FMU's values; a broken rule between them names the parameter.
pub fn bridge_params(p: &Params) -> Result<BridgeParams> {
    let (c, zeta, f1) = (p.real(VR_C), p.real(VR_ZETA), p.real(VR_F1));
    if zeta > 0.0 && c > 0.0 {
        return Err(Error::param(
            "zeta",
            format!(
                "zeta = {zeta} and c = {c} N.s/m2 are both set; the damping is given by c (per \
                 unit length) or by zeta (ratio of every mode): set c = 0 to use zeta, or zeta = 0 \
                 to use c"
            ),
        ));
    }
    Ok(BridgeParams {
        length: p.real(VR_L),
        youngs_modulus: p.real(VR_E),
        second_moment: p.real(VR_I),
        mass_per_length: p.real(VR_M),
        damping: c,
        n_modes: p.int(VR_N_MODES) as usize,
        zeta: (zeta > 0.0).then_some(zeta),
        f1: (f1 > 0.0).then_some(f1),
    })
}

/// The Bridge's physics glue: the dynamics, and buffers for the contact paths and the
/// kinematics at the contacts.
pub struct BridgeGlue {
    dynamics: AnyDynamics,
    scratch: RefCell<Scratch>,
    /// What builds the dynamics (for the directional derivatives' own copy, made at their
    /// first call).
    params: BridgeParams,
    elements: usize,
    tangent: Option<Box<Tangent>>,
}

/// A copy of the dynamics for the directional derivatives, and its buffers.
struct Tangent {
    dynamics: AnyDynamics,
    /// States: the bridge's now, the response to the forces of the last step from rest along
    /// its paths, along shifted paths, and a sum of them.
    q: Vec<f64>,
    z0: Vec<f64>,
    z: Vec<f64>,
    sum: Vec<f64>,
    zero: Vec<f64>,
    inputs: Vec<InputPoly>,
    paths: Vec<ContactPath>,
    plus: Vec<f64>,
    minus: Vec<f64>,
}

/// The contact paths of the coming step and the kinematics at each contact.
struct Scratch {
    paths: Vec<ContactPath>,
    derivatives: Vec<[f64; 4]>,
    /// `midspan.a` alone (stale after a new contact force alone).
    acc_only: Mask,
}

impl Scratch {
    /// The paths from the inputs `[F, x, vx]` of each contact.
    #[inline(always)]
    fn fill_paths(&mut self, inputs: &[InputPoly]) {
        for (p, i) in self.paths.iter_mut().zip(inputs.chunks_exact(3)) {
            *p = path_of(i);
        }
    }
}

impl BridgeGlue {
    /// The bridge dynamics (modal or FE).
    pub fn dynamics(&self) -> &AnyDynamics {
        &self.dynamics
    }
    /// The contact paths over the coming step for the Bridge's `inputs`.
    pub fn paths(inputs: &[InputPoly]) -> Vec<ContactPath> {
        inputs.chunks_exact(3).map(path_of).collect()
    }
}

/// The path of the contact whose inputs are `[F, x, vx]`: x follows its own derivatives when
/// set, else ẋ = vx (and ẍ = its derivative).
#[inline(always)]
fn path_of(i: &[InputPoly]) -> ContactPath {
    let (f, x, vx) = (&i[0], &i[1], &i[2]);
    let xs = if x.has_derivatives() {
        [x.value, x.d1_or0(), x.d2_or0()]
    } else {
        [x.value, vx.value, vx.d1_or0()]
    };
    ContactPath {
        x: xs,
        f: [f.value, f.d1_or0(), f.d2_or0()],
    }
}

impl Glue for BridgeGlue {
    fn build(p: &Params) -> Result<Self> {
        let n = p.layout().inputs().len() / 3;
        let elements = p.int(VR_N_ELEMENTS) as usize;
        Ok(BridgeGlue {
            dynamics: bridge_dynamics(&bridge_params(p)?, elements)?,
            scratch: RefCell::new(Scratch {
                paths: vec![ContactPath::default(); n],
                derivatives: vec![[0.0; 4]; n],
                acc_only: Mask::one(2 * n + 1),
            }),
            params: bridge_params(p)?,
            elements,
            tangent: None,
        })
    }

    fn check_param(vr: u32, v: f64) -> Result<()> {
        if vr == VR_N_ELEMENTS && v == 1.0 {
            return Err(Error::param(
                "n_elements",
                format!("must be 0 (modal) or in 2..={MAX_MODAL_ELEMENTS} (FE), got {v}"),
            ));
        }
        Ok(())
    }

    /// Outputs: `contact[k].w`, `contact[k].v` for each k, then `midspan.w`, `midspan.a`,
    /// `midspan.v`. A new contact force alone leaves only `midspan.a` stale: then it is updated
    /// alone (no sines for the unchanged positions).
    #[inline]
    fn outputs(&self, c: &Ctx, stale: &Mask, out: &mut [f64]) {
        let mut s = self.scratch.borrow_mut();
        s.fill_paths(c.inputs);
        let Scratch {
            paths, acc_only, ..
        } = &mut *s;
        let n = paths.len();
        if stale == acc_only {
            out[2 * n + 1] = self.dynamics.midspan_acceleration(paths);
            return;
        }
        let (contacts, midspan) = out.split_at_mut(2 * n);
        let mid = self.dynamics.values(paths, contacts);
        midspan.copy_from_slice(&[mid[0], mid[2], mid[1]]);
    }

    fn output_derivatives(&self, c: &Ctx, out: &mut [[f64; 2]]) {
        let mut s = self.scratch.borrow_mut();
        s.fill_paths(c.inputs);
        let Scratch {
            paths, derivatives, ..
        } = &mut *s;
        let n = paths.len();
        let mid = self.dynamics.derivatives(paths, derivatives);
        for (o, d) in out.chunks_exact_mut(2).zip(derivatives.iter()) {
            o[0] = [d[1], d[2]];
            o[1] = [d[2], d[3]];
        }
        out[2 * n] = [mid[1], mid[2]];
        out[2 * n + 1] = [mid[3], mid[4]];
        out[2 * n + 2] = [mid[2], mid[3]];
    }

    fn step(&mut self, c: &Ctx, h: f64) -> Result<()> {
        let s = self.scratch.get_mut();
        s.fill_paths(c.inputs);
        self.dynamics.advance(h, &s.paths)
    }

    /// A contact without derivatives of its position moves at its speed within the step (along
    /// the path of the step just taken).
    #[inline]
    fn advance_inputs(&mut self, inputs: &mut [InputPoly], h: f64) {
        advance_contacts(inputs, &self.scratch.get_mut().paths, h);
    }

    fn state(&self, out: &mut Vec<f64>) {
        self.dynamics.state(out)
    }

    fn set_state(&mut self, s: &[f64]) -> Result<()> {
        self.dynamics.set_state(s)
    }

    fn state_is_finite(&self) -> bool {
        self.dynamics.state_is_finite()
    }

    const DIRECTIONAL_DERIVATIVES: bool = true;

    /// The beam is linear in its state and the contact forces: a force held shifted by δF over
    /// the step responds as the beam's own exact step from rest under δF along the step's
    /// paths. The contact positions and speeds enter through the mode shapes, not linearly:
    /// their derivatives are central differences of the exact response along paths shifted by
    /// ±s (1e-6 of the span at the step's end; truncation (π s / L)² ~ 1e-14), the response to
    /// the step's forces from rest along the shifted paths replacing that along the step's
    /// paths (the free response does not depend on them).
    fn directional_derivative(
        &mut self,
        c: &Ctx,
        last: Option<&StepRecord>,
        seed: &[f64],
        out: &mut [f64],
    ) -> Result<()> {
        if self.tangent.is_none() {
            self.tangent = Some(Box::new(Tangent::new(&self.params, self.elements, c)?));
        }
        let Some(tg) = self.tangent.as_deref_mut() else {
            return Ok(());
        };
        out.fill(0.0);
        if seed.chunks_exact(3).any(|s| s[0] != 0.0) {
            tg.forces(c, last, seed, out)?;
        }
        if seed.chunks_exact(3).any(|s| s[1] != 0.0 || s[2] != 0.0) {
            self.dynamics.state(tg.q_cleared());
            tg.positions(c, last, seed, self.params.length, out)?;
        }
        Ok(())
    }
}

/// Moves the inputs `[F, x, vx]` of each contact to the end of a step of length `h` along
/// `paths` (a contact without derivatives of its position moves at its speed).
#[inline(always)]
fn advance_contacts(inputs: &mut [InputPoly], paths: &[ContactPath], h: f64) {
    for (i, path) in inputs.chunks_exact_mut(3).zip(paths) {
        if !i[1].has_derivatives() {
            i[1].value = path.load(h).x;
        } else {
            i[1].advance(h);
        }
        i[0].advance(h);
        i[2].advance(h);
    }
}

/// Every output of the Bridge (table order) from `dynamics` with the contacts on `paths`.
fn all_outputs(dynamics: &AnyDynamics, paths: &[ContactPath], out: &mut [f64]) {
    let (contacts, midspan) = out.split_at_mut(2 * paths.len());
    let mid = dynamics.values(paths, contacts);
    midspan.copy_from_slice(&[mid[0], mid[2], mid[1]]);
}

impl Tangent {
    fn new(params: &BridgeParams, elements: usize, c: &Ctx) -> Result<Self> {
        let dynamics = bridge_dynamics(params, elements)?;
        let ns = 2 * dynamics.n_modes();
        let n_out = c.params.layout().outputs().len();
        let z = || vec![0.0; ns];
        Ok(Tangent {
            dynamics,
            q: z(),
            z0: z(),
            z: z(),
            sum: z(),
            zero: z(),
            inputs: c.inputs.to_vec(),
            paths: BridgeGlue::paths(c.inputs),
            plus: vec![0.0; n_out],
            minus: vec![0.0; n_out],
        })
    }

    fn q_cleared(&mut self) -> &mut Vec<f64> {
        self.q.clear();
        &mut self.q
    }

    /// The paths of `inputs` with each contact's force replaced by the constant `seed` force.
    fn seeded_paths(&mut self, inputs: &[InputPoly], seed: &[f64]) {
        for ((p, i), s) in self
            .paths
            .iter_mut()
            .zip(inputs.chunks_exact(3))
            .zip(seed.chunks_exact(3))
        {
            *p = path_of(i);
            p.f = [s[0], 0.0, 0.0];
        }
    }

    /// `out += ∂y/∂F δF`: the step from rest under the seed forces (before any step: the
    /// direct feedthrough of the forces into `midspan.a`).
    fn forces(
        &mut self,
        c: &Ctx,
        last: Option<&StepRecord>,
        seed: &[f64],
        out: &mut [f64],
    ) -> Result<()> {
        self.dynamics.set_state(&self.zero)?;
        if let Some(l) = last {
            self.seeded_paths(&l.inputs, seed);
            self.dynamics.advance(l.h, &self.paths)?;
        }
        self.seeded_paths(c.inputs, seed);
        all_outputs(&self.dynamics, &self.paths, &mut self.plus);
        for (o, d) in out.iter_mut().zip(&self.plus) {
            *o += d;
        }
        Ok(())
    }

    /// The state, after the step from rest under the forces of `inputs` (shifted by `sign · s`
    /// of the seed's positions and speeds), into `z`; the inputs at the end of the step into
    /// `self.inputs`.
    fn response(
        &mut self,
        l: &StepRecord,
        seed: &[f64],
        shift: f64,
        z_into_z0: bool,
    ) -> Result<()> {
        self.inputs.copy_from_slice(&l.inputs);
        shift_positions(&mut self.inputs, seed, shift);
        self.paths
            .iter_mut()
            .zip(self.inputs.chunks_exact(3))
            .for_each(|(p, i)| *p = path_of(i));
        self.dynamics.set_state(&self.zero)?;
        self.dynamics.advance(l.h, &self.paths)?;
        let z = if z_into_z0 { &mut self.z0 } else { &mut self.z };
        z.clear();
        self.dynamics.state(z);
        advance_contacts(&mut self.inputs, &self.paths, l.h);
        Ok(())
    }

    /// The outputs with the contacts shifted by `shift` times the seed's positions and speeds
    /// (over the last step, when there was one), into `y`.
    fn shifted(
        &mut self,
        c: &Ctx,
        last: Option<&StepRecord>,
        seed: &[f64],
        shift: f64,
        plus: bool,
    ) -> Result<()> {
        match last {
            Some(l) => {
                self.response(l, seed, shift, false)?;
                for i in 0..self.sum.len() {
                    self.sum[i] = self.q[i] + self.z[i] - self.z0[i];
                }
            }
            None => {
                self.inputs.copy_from_slice(c.inputs);
                shift_positions(&mut self.inputs, seed, shift);
                self.sum.copy_from_slice(&self.q);
            }
        }
        self.dynamics.set_state(&self.sum)?;
        self.paths
            .iter_mut()
            .zip(self.inputs.chunks_exact(3))
            .for_each(|(p, i)| *p = path_of(i));
        let y = if plus {
            &mut self.plus
        } else {
            &mut self.minus
        };
        all_outputs(&self.dynamics, &self.paths, y);
        Ok(())
    }

    /// `out += ∂y/∂x δx + ∂y/∂vx δvx` by central differences (see
    /// [`BridgeGlue::directional_derivative`]); `self.q` holds the bridge's state.
    fn positions(
        &mut self,
        c: &Ctx,
        last: Option<&StepRecord>,
        seed: &[f64],
        length: f64,
        out: &mut [f64],
    ) -> Result<()> {
        let h = last.map_or(0.0, |l| l.h);
        let reach = (seed.chunks_exact(3))
            .map(|s| s[1].abs() + s[2].abs() * h)
            .fold(0.0, f64::max);
        let s = 1e-6 * length / reach.max(f64::MIN_POSITIVE);
        if let Some(l) = last {
            self.response(l, seed, 0.0, true)?;
        }
        self.shifted(c, last, seed, s, true)?;
        self.shifted(c, last, seed, -s, false)?;
        for (o, (p, m)) in out.iter_mut().zip(self.plus.iter().zip(&self.minus)) {
            *o += (p - m) / (2.0 * s);
        }
        Ok(())
    }
}

/// Shifts each contact's position and speed inputs by `shift` times the seed's.
fn shift_positions(inputs: &mut [InputPoly], seed: &[f64], shift: f64) {
    for (i, s) in inputs.chunks_exact_mut(3).zip(seed.chunks_exact(3)) {
        i[1].value += shift * s[1];
        i[2].value += shift * s[2];
    }
}

/// The Bridge FMU model.
pub type BridgeFmu = TableModel<BridgeGlue>;

impl Default for TableModel<BridgeGlue> {
    fn default() -> Self {
        Self::new()
    }
}

impl TableModel<BridgeGlue> {
    /// A fresh one-contact Bridge with the table's defaults (the seed's bridge, one mode).
    pub fn new() -> Self {
        Self::with_contacts(1).expect("the default Bridge is valid")
    }

    /// A fresh Bridge with `n` contacts.
    pub fn with_contacts(n: usize) -> Result<Self> {
        TableModel::from_table(table(n)?)
    }

    /// Number of contacts.
    pub fn contacts(&self) -> usize {
        self.inputs().len() / 3
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{Model, ModelSnapshot};
    use vbi_physics::closed_form::fryba_deflection;

    const P: f64 = 166_770.0;
    const V: f64 = 160.0 / 3.6;

    fn loaded(n: i32) -> BridgeFmu {
        let mut b = BridgeFmu::new();
        b.set_integer(VR_N_MODES, n).unwrap();
        b.set_real(VR_C, 0.0).unwrap();
        b.set_real(VR_F, P).unwrap();
        b.set_real(VR_VX, V).unwrap();
        b
    }

    /// `fmi2GetReal` of every output of `b` in table order.
    fn outputs(b: &BridgeFmu) -> Vec<f64> {
        let vrs: Vec<u32> = b.layout().outputs().iter().map(|v| v.vr).collect();
        let mut out = vec![0.0; vrs.len()];
        b.get_reals(&vrs, &mut out).unwrap();
        out
    }

    #[test]
    fn output_values_are_bit_identical_to_the_zeroth_derivatives() {
        // The values path (fmi2GetReal) and the derivatives path (fmi2GetRealOutputDerivatives)
        // must agree exactly, with the contact on and off the span and with input derivatives.
        for n in [1, 3, 9] {
            let mut b = loaded(n);
            b.set_real(VR_C, 1744.0).unwrap();
            for step in 0..40 {
                b.set_real(VR_F, P + 1000.0 * step as f64).unwrap();
                if step % 3 == 1 {
                    b.set_input_derivative(VR_F, 1, -250.0).unwrap();
                    b.set_input_derivative(VR_X, 1, 44.0).unwrap();
                    b.set_input_derivative(VR_X, 2, 0.3).unwrap();
                }
                let paths = BridgeGlue::paths(b.inputs());
                let (dyn_, paths) = (b.glue().dynamics(), &paths[..]);
                let mut d = [[0.0; 4]];
                let mut v = [0.0; 2];
                let md = dyn_.derivatives(paths, &mut d);
                let mv = dyn_.values(paths, &mut v);
                let bits = |x: &[f64]| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&v), bits(&d[0][..2]));
                assert_eq!(bits(&mv), bits(&md[..3]));
                let want = [v[0], v[1], mv[0], mv[2], mv[1]];
                assert_eq!(bits(&outputs(&b)), bits(&want));
                // A new force alone: midspan.a from the partial update equals a fresh read.
                let w_before = b.get_real(VR_MID_W).unwrap();
                b.set_real(VR_F, 150_000.0 + 10.0 * step as f64).unwrap();
                let a = b.get_real(VR_MID_A).unwrap();
                let paths = BridgeGlue::paths(b.inputs());
                let fresh = b.glue().dynamics().values(&paths, &mut v)[2];
                assert_eq!(a.to_bits(), fresh.to_bits());
                assert_eq!(b.get_real(VR_MID_W).unwrap().to_bits(), w_before.to_bits());
                b.do_step(0.02).unwrap();
            }
            // 40 steps of 20 ms at 44 m/s: the contact has left the 30 m span.
            assert_eq!(b.get_real(VR_W).unwrap(), 0.0);
            assert!(b.get_real(VR_MID_W).unwrap() != 0.0);
        }
    }

    #[test]
    fn moving_force_with_zoh_inputs_matches_fryba() {
        // contact.x moves with contact.vx inside each step, so a held input is exact here.
        for n in [1, 5] {
            let mut b = loaded(n);
            for _ in 0..60 {
                b.do_step(0.01).unwrap();
            }
            let params = BridgeParams {
                damping: 0.0,
                ..Default::default()
            };
            let exact = fryba_deflection(&params, P, V, n as usize, b.time(), 15.0);
            let w = b.get_real(VR_MID_W).unwrap();
            assert!((w - exact).abs() < 1e-9 * 5.6e-3, "{n}: {w} vs {exact}");
            assert!((b.get_real(VR_X).unwrap() - V * b.time()).abs() < 1e-9);
        }
    }

    #[test]
    fn output_derivatives_match_finite_differences() {
        let mut b = loaded(3);
        b.set_real(VR_C, 1744.0).unwrap();
        for _ in 0..20 {
            b.do_step(0.01).unwrap();
        }
        b.set_input_derivative(VR_F, 1, 2.0e5).unwrap();
        b.set_input_derivative(VR_F, 2, -1.0e6).unwrap();
        let vrs = [VR_W, VR_V, VR_MID_W, VR_MID_V, VR_MID_A];
        let d = |o: i32| -> Vec<f64> {
            vrs.iter()
                .map(|&v| b.output_derivative(v, o).unwrap())
                .collect()
        };
        let (d1, d2) = (d(1), d(2));
        let y0: Vec<f64> = vrs.iter().map(|&v| b.get_real(v).unwrap()).collect();
        // One-sided differences of the outputs after short steps from this state, O(h²) accurate.
        let eval = |h: f64| -> Vec<f64> {
            let mut c = BridgeFmu::new();
            c.restore(&b.snapshot()).unwrap();
            c.do_step(h).unwrap();
            vrs.iter().map(|&v| c.get_real(v).unwrap()).collect()
        };
        let h = 1e-5;
        let (y1, y2, y3) = (eval(h), eval(2.0 * h), eval(3.0 * h));
        for i in 0..vrs.len() {
            let fd1 = (-3.0 * y0[i] + 4.0 * y1[i] - y2[i]) / (2.0 * h);
            let fd2 = (2.0 * y0[i] - 5.0 * y1[i] + 4.0 * y2[i] - y3[i]) / (h * h);
            let (s1, s2) = (d1[i].abs().max(1e-12), d2[i].abs().max(1e-12));
            assert!(
                (fd1 - d1[i]).abs() < 1e-4 * s1,
                "vr {} d1 {fd1} vs {}",
                vrs[i],
                d1[i]
            );
            assert!(
                (fd2 - d2[i]).abs() < 1e-3 * s2,
                "vr {} d2 {fd2} vs {}",
                vrs[i],
                d2[i]
            );
        }
    }

    #[test]
    fn snapshot_round_trip_continues_bit_identically() {
        for contacts in [1, 3] {
            let mut a = BridgeFmu::with_contacts(contacts).unwrap();
            a.set_integer(VR_N_MODES, 4).unwrap();
            for k in 1..=contacts {
                let [f, x, vx, _, _] = contact_vrs(contacts, k);
                a.set_reals(&[f, x, vx], &[P, -2.0 * k as f64, V]).unwrap();
            }
            for _ in 0..7 {
                a.do_step(0.013).unwrap();
            }
            let s = a.snapshot();
            let mut b = BridgeFmu::with_contacts(contacts).unwrap();
            b.restore(&s).unwrap();
            for _ in 0..5 {
                a.do_step(0.013).unwrap();
                b.do_step(0.013).unwrap();
            }
            let bits =
                |s: ModelSnapshot| -> Vec<u64> { s.reals.iter().map(|x| x.to_bits()).collect() };
            assert_eq!(bits(a.snapshot()), bits(b.snapshot()));
            let mut bad = s.clone();
            bad.reals.pop();
            assert!(b.restore(&bad).is_err());
            // Another contact count's state does not fit.
            let mut other = BridgeFmu::with_contacts(contacts + 1).unwrap();
            assert!(other.restore(&s).is_err());
        }
    }

    #[test]
    fn n_modes_out_of_range_is_refused_without_allocation() {
        let mut b = BridgeFmu::new();
        for n in [0, -1, 1001, i32::MAX] {
            assert!(b.set_integer(VR_N_MODES, n).is_err());
        }
        assert_eq!(b.get_integer(VR_N_MODES).unwrap(), 1);
        assert!(b.check_real(VR_L, -1.0).is_err());
        assert!(b.check_real(VR_C, -1.0).is_err());
        assert!(b.check_real(VR_C, 0.0).is_ok());
        for z in [-0.1, 1.0, 2.0] {
            let e = b.check_real(VR_ZETA, z).unwrap_err().to_string();
            assert!(e.contains("zeta"), "{e}");
        }
        assert!(b.check_real(VR_F1, -1.0).is_err());
    }

    #[test]
    fn the_table_of_k_contacts_has_structured_names_and_k_1_keeps_todays() {
        let one = table(1).unwrap();
        for (name, vr) in [
            ("contact.F", 10),
            ("contact.x", 11),
            ("contact.vx", 12),
            ("contact.w", 20),
            ("contact.v", 21),
            ("midspan.w", 22),
            ("midspan.a", 23),
            ("midspan.v", 24),
        ] {
            assert_eq!(one.vr(name), vr, "{name}");
        }
        let t = table(4).unwrap();
        assert!(t.by_name("contact.F").is_none());
        for k in 1..=4 {
            for (f, vr) in ["F", "x", "vx", "w", "v"].iter().zip(contact_vrs(4, k)) {
                assert_eq!(t.vr(&format!("contact[{k}].{f}")), vr);
            }
        }
        let a = t.by_name("midspan.a").unwrap();
        assert_eq!(a.depends_on.len(), 8);
        assert_eq!(
            table(64).unwrap().vars().len(),
            PARAMETERS.len() + 5 * 64 + 3
        );
        for n in [0, 65, 1000] {
            let e = table(n).unwrap_err().to_string();
            assert!(e.contains("contacts"), "{e}");
        }
        // Built once: the same static table each time.
        assert!(std::ptr::eq(table(4).unwrap().vars(), t.vars()));
    }

    /// A K-contact Bridge with axle j at −d_j moving at V under P_j, undamped, N modes.
    fn train(axles: &[(f64, f64)], n_modes: i32) -> BridgeFmu {
        let k = axles.len();
        let mut b = BridgeFmu::with_contacts(k).unwrap();
        b.set_integer(VR_N_MODES, n_modes).unwrap();
        b.set_real(VR_C, 0.0).unwrap();
        for (j, &(d, p)) in axles.iter().enumerate() {
            let [f, x, vx, _, _] = contact_vrs(k, j + 1);
            assert!(b.set_inputs(&[f, x, vx], &[p, -d, V]));
        }
        b
    }

    #[test]
    fn k_contacts_match_fryba_summed_over_axles() {
        let params = BridgeParams {
            damping: 0.0,
            ..Default::default()
        };
        let axles = [(0.0, 1.4e5), (2.5, 1.4e5), (11.0, 1.7e5), (13.5, 1.7e5)];
        let mut b = train(&axles, 5);
        let h = 0.005;
        let (mut err, mut peak) = (0.0_f64, 0.0_f64);
        // Until the first axle leaves the span (Frýba's form holds on the span).
        for _ in 0..(params.length / V / h) as usize {
            b.do_step(h).unwrap();
            let t = b.time();
            let exact: f64 = axles
                .iter()
                .map(|&(d, p)| {
                    let t_in = d / V;
                    if t > t_in {
                        fryba_deflection(&params, p, V, 5, t - t_in, 15.0)
                    } else {
                        0.0
                    }
                })
                .sum();
            peak = peak.max(exact.abs());
            err = err.max((b.get_real(VR_MID_W).unwrap() - exact).abs());
        }
        assert!(peak > 1e-2, "{peak}");
        assert!(err <= 1e-8 * peak, "{err:e} of peak {peak:e}");
    }

    #[test]
    fn identical_contacts_scale_and_distinct_ones_superpose() {
        let axles = [(0.0, 1.2e5), (3.0, 0.9e5), (18.0, 1.6e5)];
        let run = |axles: &[(f64, f64)]| -> Vec<f64> {
            let mut b = train(axles, 4);
            b.set_real(VR_C, 1744.0).unwrap();
            let mut out = Vec::new();
            for _ in 0..300 {
                b.do_step(0.004).unwrap();
                let o = outputs(&b);
                out.extend_from_slice(&o[o.len() - 3..]);
            }
            out
        };
        let all = run(&axles);
        let mut sum = vec![0.0; all.len()];
        for a in &axles {
            for (s, x) in sum.iter_mut().zip(run(&[*a])) {
                *s += x;
            }
        }
        let scale = all.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
        for (a, s) in all.iter().zip(&sum) {
            assert!((a - s).abs() <= 1e-12 * scale, "{a} vs {s}");
        }
        let one = run(&axles[..1]);
        let three = run(&[axles[0]; 3]);
        for (a, x) in three.iter().zip(&one) {
            assert!((a - 3.0 * x).abs() <= 1e-12 * scale, "{a} vs 3 × {x}");
        }
    }

    #[test]
    fn zeta_and_c_together_are_refused_and_f1_replaces_e_and_i() {
        let mut b = BridgeFmu::new();
        b.set_real(VR_ZETA, 0.02).unwrap();
        let e = b.ready().unwrap_err().to_string();
        assert!(e.contains("zeta") && e.contains("c = 1744"), "{e}");
        assert!(b.do_step(0.001).is_err());
        assert!(b.get_real(VR_MID_W).is_err());
        // Parameters stay readable, and c = 0 resolves it.
        assert_eq!(b.get_real(VR_ZETA).unwrap(), 0.02);
        b.set_real(VR_C, 0.0).unwrap();
        b.ready().unwrap();
        // One damping ratio of 2 % for every mode: the physics with zeta.
        let want = vbi_physics::ModalBridge::new(BridgeParams {
            damping: 0.0,
            zeta: Some(0.02),
            n_modes: 1,
            ..Default::default()
        })
        .unwrap()
        .damping_rates()[0];
        let p = BridgeParams::default();
        assert!((want - 2.0 * 0.02 * p.omega(1)).abs() < 1e-12);
        // f1 > 0: EI from f1; the E, I of the same f1 give the same response.
        let f1 = p.omega(1) / (2.0 * std::f64::consts::PI);
        let run = |with_f1: bool| -> f64 {
            let mut b = loaded(3);
            if with_f1 {
                b.set_real(VR_F1, f1).unwrap();
                b.set_real(VR_E, 1.0).unwrap();
            }
            for _ in 0..100 {
                b.do_step(0.004).unwrap();
            }
            b.get_real(VR_MID_W).unwrap()
        };
        let (a, c) = (run(false), run(true));
        assert!((a - c).abs() < 1e-12 * a.abs(), "{a} vs {c}");
    }
}
