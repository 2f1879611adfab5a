//! The Bridge FMU: a simply supported beam under one moving contact (inputs `contact.F`, `contact.x`,
//! `contact.vx`), with pluggable physics behind [`BridgeBackend`] (today the exact modal backend
//! over [`vbi_physics::ModalBridge`]; an FE beam can be added as a second backend).

use std::cell::{Cell, OnceCell, RefCell};
use std::f64::consts::PI;

use crate::model::{check_order, not_input, take, unknown_vr, InputPoly, Model, ModelSnapshot};
use crate::variables::{Table, Variable};
use vbi_core::{check_non_negative, check_positive, Error, Result};
use vbi_physics::fe_modal::MAX_MODAL_ELEMENTS;
use vbi_physics::{BridgeParams, ModalBridge, ModalStepper, PointLoad, MAX_MODES};

pub const VR_L: u32 = 0;
pub const VR_E: u32 = 1;
pub const VR_I: u32 = 2;
pub const VR_M: u32 = 3;
pub const VR_C: u32 = 4;
pub const VR_N_MODES: u32 = 5;
pub const VR_N_ELEMENTS: u32 = 6;
pub const VR_F: u32 = 10;
pub const VR_X: u32 = 11;
pub const VR_VX: u32 = 12;
pub const VR_W: u32 = 20;
pub const VR_V: u32 = 21;
pub const VR_MID_W: u32 = 22;
pub const VR_MID_A: u32 = 23;
pub const VR_MID_V: u32 = 24;

/// The Bridge's variables (docs/design.md §2, plus `midspan.v`).
pub static VARIABLES: &[Variable] = &[
    Variable::param("L", VR_L, "m", 30.0, "Span length"),
    Variable::param("E", VR_E, "Pa", 205.0e9, "Young's modulus"),
    Variable::param("I", VR_I, "m4", 0.08143, "Second moment of area"),
    Variable::param("m", VR_M, "kg/m", 2971.0, "Mass per unit length"),
    Variable::param(
        "c",
        VR_C,
        "N.s/m2",
        1744.0,
        "Viscous damping per unit length (mass proportional)",
    ),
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
    Variable::input(
        "contact.F",
        VR_F,
        "N",
        0.0,
        "Contact force on the beam, positive downward",
    ),
    Variable::input(
        "contact.x",
        VR_X,
        "m",
        0.0,
        "Contact position along the track (on the span for 0 <= x <= L)",
    ),
    Variable::input(
        "contact.vx",
        VR_VX,
        "m/s",
        0.0,
        "Contact speed along the track (moves contact.x within a step)",
    ),
    Variable::output(
        "contact.w",
        VR_W,
        "m",
        "Beam deflection at the contact, positive downward (0 off the span)",
        &["contact.x"],
    ),
    Variable::output(
        "contact.v",
        VR_V,
        "m/s",
        "Total time derivative of the deflection seen by the moving contact",
        &["contact.x", "contact.vx"],
    ),
    Variable::output("midspan.w", VR_MID_W, "m", "Midspan deflection", &[]),
    Variable::output(
        "midspan.a",
        VR_MID_A,
        "m/s2",
        "Midspan acceleration",
        &["contact.F", "contact.x"],
    ),
    Variable::output("midspan.v", VR_MID_V, "m/s", "Midspan velocity", &[]),
];

/// The motion and force of the contact over a step, as Taylor coefficients at the step start.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactPath {
    /// x, ẋ, ẍ.
    pub x: [f64; 3],
    /// F, Ḟ, F̈.
    pub f: [f64; 3],
}

impl ContactPath {
    pub fn load(&self, tau: f64) -> PointLoad {
        PointLoad {
            x: self.x[0] + self.x[1] * tau + 0.5 * self.x[2] * tau * tau,
            force: self.f[0] + self.f[1] * tau + 0.5 * self.f[2] * tau * tau,
        }
    }
}

/// The physics of a Bridge FMU, independent of FMI: kinematics at the contact and at midspan,
/// advance over a step under a load path, and the state as one vector.
pub trait BridgeBackend: Send {
    /// Time derivatives 0..=3 of the deflection seen by the contact moving along `path`.
    fn contact_derivatives(&self, path: &ContactPath) -> [f64; 4];
    /// Time derivatives 0..=4 of the midspan deflection with the load of `path`.
    fn midspan_derivatives(&self, path: &ContactPath) -> [f64; 5];
    /// Both at once: [`BridgeBackend::contact_derivatives`] and
    /// [`BridgeBackend::midspan_derivatives`] (a backend may share the work between the two).
    fn output_derivatives(&self, path: &ContactPath) -> Outputs {
        Outputs {
            contact: self.contact_derivatives(path),
            midspan: self.midspan_derivatives(path),
        }
    }
    /// The values alone (what `fmi2GetReal` reads), bit-identical to the zeroth derivatives of
    /// [`BridgeBackend::output_derivatives`]; a backend may compute them with less work.
    fn output_values(&self, path: &ContactPath) -> Values {
        let o = self.output_derivatives(path);
        Values {
            contact: [o.contact[0], o.contact[1]],
            midspan: [o.midspan[0], o.midspan[1], o.midspan[2]],
        }
    }
    /// The midspan acceleration alone (after a new contact force with the same contact path),
    /// bit-identical to `output_values(path).midspan[2]`.
    fn midspan_acceleration(&self, path: &ContactPath) -> f64 {
        self.output_values(path).midspan[2]
    }
    /// Advances the state over [0, h] under the contact load of `path`.
    fn advance(&mut self, h: f64, path: &ContactPath);
    /// The state (all degrees of freedom and their rates).
    fn state(&self) -> Vec<f64>;
    /// True when every state value is finite (without allocating, where the backend can).
    fn state_is_finite(&self) -> bool {
        self.state().iter().all(|v| v.is_finite())
    }
    /// Restores a state of the same length.
    fn set_state(&mut self, s: &[f64]) -> Result<()>;
}

/// Every output of the Bridge with its time derivatives at one communication point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Outputs {
    /// Derivatives 0..=3 of the deflection seen by the contact.
    pub contact: [f64; 4],
    /// Derivatives 0..=4 of the midspan deflection.
    pub midspan: [f64; 5],
}

/// The values of the Bridge's outputs at one communication point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Values {
    /// Deflection at the contact and its total time derivative (`contact.w`, `contact.v`).
    pub contact: [f64; 2],
    /// Midspan deflection, velocity and acceleration.
    pub midspan: [f64; 3],
}

impl Values {
    fn all_finite(&self) -> bool {
        self.contact
            .iter()
            .chain(&self.midspan)
            .all(|v| v.is_finite())
    }
}

/// Exact modal backend: N sine modes advanced by [`ModalStepper`].
pub struct ModalBackend {
    bridge: ModalBridge,
    stepper: ModalStepper,
    q: Vec<f64>,
    qd: Vec<f64>,
    /// φ_n(L/2), n = 1..=N (computed once, as `shape(n, L/2)[0]` would).
    phi_mid: Vec<f64>,
    /// Wave numbers k_n = nπ/L.
    k: Vec<f64>,
    /// `shape_along(n, x)` for every mode at the last contact path x (its bits are the key): a
    /// new force alone needs no sine or cosine.
    shapes: RefCell<ShapeCache>,
}

/// `shape_along` of every mode for the contact path whose bits are `key`.
struct ShapeCache {
    key: Option<[u64; 3]>,
    p: Vec<[f64; 4]>,
}

impl ModalBackend {
    pub fn new(params: BridgeParams) -> Result<Self> {
        let bridge = ModalBridge::new(params)?;
        let stepper = ModalStepper::new(&bridge);
        let n = bridge.n_modes();
        let mut b = ModalBackend {
            bridge,
            stepper,
            q: vec![0.0; n],
            qd: vec![0.0; n],
            phi_mid: Vec::new(),
            k: Vec::new(),
            shapes: RefCell::new(ShapeCache {
                key: None,
                p: vec![[0.0; 4]; n],
            }),
        };
        let length = b.bridge.params().length;
        b.k = (1..=n).map(|k| k as f64 * PI / length).collect();
        let xm = 0.5 * length;
        b.phi_mid = (1..=n).map(|k| b.shape(k, xm)[0]).collect();
        Ok(b)
    }

    /// Mode shape derivatives d^j φ_n/dx^j, j = 0..=3, at x (zero off the span).
    fn shape(&self, n: usize, x: f64) -> [f64; 4] {
        if !self.bridge.on_span(x) {
            return [0.0; 4];
        }
        let k = self.k[n - 1];
        let (s, c) = (k * x).sin_cos();
        [s, k * c, -k * k * s, -k * k * k * c]
    }

    /// Time derivatives 0..=3 of φ_n(x(t)) along the path (x⃛ = 0).
    fn shape_along(&self, n: usize, x: &[f64; 3]) -> [f64; 4] {
        let p = self.shape(n, x[0]);
        let (v, a) = (x[1], x[2]);
        [
            p[0],
            p[1] * v,
            p[2] * v * v + p[1] * a,
            p[3] * v * v * v + 3.0 * p[2] * v * a,
        ]
    }

    /// Time derivatives 0..=4 of q_n from the modal equations with the load of `path`.
    fn modal_derivatives(&self, n: usize, path: &ContactPath) -> [f64; 5] {
        self.modal_derivatives_with(n, path, &self.shape_along(n, &path.x))
    }

    /// As [`ModalBackend::modal_derivatives`] with `p` = `shape_along(n, &path.x)` given.
    fn modal_derivatives_with(&self, n: usize, path: &ContactPath, p: &[f64; 4]) -> [f64; 5] {
        let r = self.bridge.damping_rates()[n - 1];
        let w2 = self.bridge.omegas()[n - 1].powi(2);
        let lf = self.bridge.load_factor();
        let f = &path.f;
        let g0 = lf * f[0] * p[0];
        let g1 = lf * (f[1] * p[0] + f[0] * p[1]);
        let g2 = lf * (f[2] * p[0] + 2.0 * f[1] * p[1] + f[0] * p[2]);
        let q0 = self.q[n - 1];
        let q1 = self.qd[n - 1];
        let q2 = g0 - r * q1 - w2 * q0;
        let q3 = g1 - r * q2 - w2 * q1;
        let q4 = g2 - r * q3 - w2 * q2;
        [q0, q1, q2, q3, q4]
    }
}

/// Binomial coefficients for the Leibniz rule of (q φ)^(k).
const BINOM: [[f64; 4]; 4] = [
    [1.0, 0.0, 0.0, 0.0],
    [1.0, 1.0, 0.0, 0.0],
    [1.0, 2.0, 1.0, 0.0],
    [1.0, 3.0, 3.0, 1.0],
];

/// Adds mode n's share q_n φ_n(x(t)) to the contact derivatives (Leibniz rule).
fn add_contact(out: &mut [f64; 4], q: &[f64; 5], p: &[f64; 4]) {
    for (k, o) in out.iter_mut().enumerate() {
        for j in 0..=k {
            *o += BINOM[k][j] * q[k - j] * p[j];
        }
    }
}

impl ModalBackend {
    /// `shape_along` of every mode for the contact path of `path` (recomputed only when the path
    /// differs from the last one).
    fn shapes_along(&self, path: &ContactPath) -> std::cell::RefMut<'_, ShapeCache> {
        let key = path.x.map(f64::to_bits);
        let mut shapes = self.shapes.borrow_mut();
        if shapes.key != Some(key) {
            for (n, p) in (1..).zip(shapes.p.iter_mut()) {
                *p = self.shape_along(n, &path.x);
            }
            shapes.key = Some(key);
        }
        shapes
    }
}

impl ModalBackend {
    /// Per mode: q_n, q̇_n, q̈_n under the contact force `f0` (the same expression as
    /// [`ModalBackend::modal_derivatives_with`]), φ_n(L/2) and the shapes along the contact path.
    fn modal_values<'a>(
        &'a self,
        f0: f64,
        shapes: &'a ShapeCache,
    ) -> impl Iterator<Item = (f64, f64, f64, f64, &'a [f64; 4])> + 'a {
        let lf = self.bridge.load_factor();
        self.q
            .iter()
            .zip(&self.qd)
            .zip(self.bridge.omegas().iter().zip(&self.phi_mid))
            .zip(shapes.p.iter().zip(self.bridge.damping_rates()))
            .map(move |(((&q0, &q1), (&w, &phi)), (p, &r))| {
                let q2 = lf * f0 * p[0] - r * q1 - w.powi(2) * q0;
                (q0, q1, q2, phi, p)
            })
    }
}

impl BridgeBackend for ModalBackend {
    fn contact_derivatives(&self, path: &ContactPath) -> [f64; 4] {
        let mut out = [0.0; 4];
        if !self.bridge.on_span(path.x[0]) {
            return out;
        }
        for n in 1..=self.bridge.n_modes() {
            let p = self.shape_along(n, &path.x);
            add_contact(&mut out, &self.modal_derivatives_with(n, path, &p), &p);
        }
        out
    }

    fn midspan_derivatives(&self, path: &ContactPath) -> [f64; 5] {
        let mut out = [0.0; 5];
        for (n, &phi) in (1..=self.bridge.n_modes()).zip(&self.phi_mid) {
            let q = self.modal_derivatives(n, path);
            for (o, qk) in out.iter_mut().zip(q) {
                *o += qk * phi;
            }
        }
        out
    }

    /// One pass over the modes: the shape at the contact (one sine and cosine per mode) and the
    /// modal derivatives serve both outputs; the same operations in the same order as the two
    /// separate functions, so the values are bit-identical to theirs.
    fn output_derivatives(&self, path: &ContactPath) -> Outputs {
        let mut contact = [0.0; 4];
        let mut midspan = [0.0; 5];
        let on = self.bridge.on_span(path.x[0]);
        let shapes = self.shapes_along(path);
        for ((n, &phi), p) in (1..=self.bridge.n_modes())
            .zip(&self.phi_mid)
            .zip(shapes.p.iter())
        {
            let q = self.modal_derivatives_with(n, path, p);
            if on {
                add_contact(&mut contact, &q, p);
            }
            for (o, qk) in midspan.iter_mut().zip(q) {
                *o += qk * phi;
            }
        }
        Outputs { contact, midspan }
    }

    /// The same operations as [`ModalBackend::output_derivatives`] up to the values only (the
    /// second derivative of q_n for the midspan acceleration), so bit-identical to its zeroth
    /// derivatives at a fraction of the work.
    fn output_values(&self, path: &ContactPath) -> Values {
        let mut contact = [0.0; 2];
        let mut midspan = [0.0; 3];
        let on = self.bridge.on_span(path.x[0]);
        let shapes = self.shapes_along(path);
        for (q0, q1, q2, phi, p) in self.modal_values(path.f[0], &shapes) {
            if on {
                contact[0] += q0 * p[0];
                contact[1] += q1 * p[0];
                contact[1] += q0 * p[1];
            }
            midspan[0] += q0 * phi;
            midspan[1] += q1 * phi;
            midspan[2] += q2 * phi;
        }
        Values { contact, midspan }
    }

    /// The midspan sum of [`ModalBackend::output_values`] alone (same operations, same order).
    fn midspan_acceleration(&self, path: &ContactPath) -> f64 {
        let shapes = self.shapes_along(path);
        let mut a = 0.0;
        for (_, _, q2, phi, _) in self.modal_values(path.f[0], &shapes) {
            a += q2 * phi;
        }
        a
    }

    fn state_is_finite(&self) -> bool {
        self.q.iter().chain(&self.qd).all(|v| v.is_finite())
    }

    fn advance(&mut self, h: f64, path: &ContactPath) {
        // A contact without acceleration moves at constant speed: the stepper may then use
        // angle addition for the shapes at its Gauss nodes.
        let speed = (path.x[2] == 0.0).then_some(path.x[1]);
        self.stepper
            .advance_at_speed(&self.bridge, &mut self.q, &mut self.qd, h, speed, |tau| {
                path.load(tau)
            });
    }

    fn state(&self) -> Vec<f64> {
        let mut s = self.q.clone();
        s.extend_from_slice(&self.qd);
        s
    }

    fn set_state(&mut self, s: &[f64]) -> Result<()> {
        let n = self.q.len();
        if s.len() != 2 * n || s.iter().any(|v| !v.is_finite()) {
            return Err(Error::Fmi(format!(
                "bridge state has {} values, expected {} finite ones",
                s.len(),
                2 * n
            )));
        }
        self.q.copy_from_slice(&s[..n]);
        self.qd.copy_from_slice(&s[n..]);
        Ok(())
    }
}

#[cold]
fn integer_vr(vr: u32) -> Error {
    Error::Fmi(format!("value reference {vr} is an Integer variable"))
}

/// The Bridge FMU model.
pub struct BridgeFmu {
    params: BridgeParams,
    /// 0: modal backend; ≥ 2: FE backend with that many elements.
    n_elements: usize,
    backend: Box<dyn BridgeBackend>,
    force: InputPoly,
    x: InputPoly,
    vx: InputPoly,
    t: f64,
    /// The output values at the current communication point, computed at the first read after
    /// any change (set, step, restore) and reused by every further read.
    values: OnceCell<Values>,
    /// `midspan.a` at the current communication point: set with `values`, cleared by a new
    /// contact force alone (which changes only the midspan acceleration), then recomputed alone.
    acc: Cell<Option<f64>>,
    /// The outputs with their derivatives, computed at the first derivative query after any
    /// change.
    cache: OnceCell<Outputs>,
}

impl Default for BridgeFmu {
    fn default() -> Self {
        Self::new()
    }
}

impl BridgeFmu {
    /// A fresh instance with the defaults of the variable table (the seed's bridge, one mode).
    pub fn new() -> Self {
        let params = BridgeParams::default();
        BridgeFmu {
            backend: Self::make_backend(&params, 0).expect("default bridge parameters are valid"),
            params,
            n_elements: 0,
            force: InputPoly::new(0.0),
            x: InputPoly::new(0.0),
            vx: InputPoly::new(0.0),
            t: 0.0,
            values: OnceCell::new(),
            acc: Cell::new(None),
            cache: OnceCell::new(),
        }
    }

    /// The backend for `params`: modal for `n_elements` = 0, else the FE beam.
    fn make_backend(params: &BridgeParams, n_elements: usize) -> Result<Box<dyn BridgeBackend>> {
        Ok(match n_elements {
            0 => Box::new(ModalBackend::new(params.clone())?),
            n => Box::new(crate::fe_bridge::FeBackend::new(params, n)?),
        })
    }

    /// The contact path over the coming step: x follows its own derivatives when set, else
    /// ẋ = contact.vx (and ẍ = its derivative).
    fn path(&self) -> ContactPath {
        let x = if self.x.d1.is_some() || self.x.d2.is_some() {
            [self.x.value, self.x.d1_or0(), self.x.d2_or0()]
        } else {
            [self.x.value, self.vx.value, self.vx.d1_or0()]
        };
        ContactPath {
            x,
            f: [self.force.value, self.force.d1_or0(), self.force.d2_or0()],
        }
    }

    /// The outputs with derivatives at the current communication point (cached until the next
    /// change).
    fn outputs(&self) -> &Outputs {
        self.cache
            .get_or_init(|| self.backend.output_derivatives(&self.path()))
    }

    /// The output values at the current communication point (cached until the next change).
    #[inline]
    fn values(&self) -> &Values {
        match self.values.get() {
            Some(v) => v,
            None => self.init_values(),
        }
    }

    #[inline(never)]
    fn init_values(&self) -> &Values {
        self.values.get_or_init(|| {
            let v = self.backend.output_values(&self.path());
            self.acc.set(Some(v.midspan[2]));
            v
        })
    }

    /// The value of output `vr` (None: not an output).
    #[inline]
    fn output(&self, vr: u32) -> Option<f64> {
        Some(match vr {
            VR_W => self.values().contact[0],
            VR_V => self.values().contact[1],
            VR_MID_W => self.values().midspan[0],
            VR_MID_V => self.values().midspan[1],
            VR_MID_A => self.midspan_acceleration(),
            _ => return None,
        })
    }

    /// `midspan.a` at the current communication point.
    #[inline]
    fn midspan_acceleration(&self) -> f64 {
        if let Some(a) = self.acc.get() {
            return a;
        }
        if self.values.get().is_none() {
            return self.values().midspan[2];
        }
        let a = self.backend.midspan_acceleration(&self.path());
        self.acc.set(Some(a));
        a
    }

    /// A new contact force: only the midspan acceleration (and the derivatives) change.
    #[inline]
    fn set_force(&mut self, v: f64) {
        self.force.set(v);
        *self.acc.get_mut() = None;
        self.forget_derivatives();
    }

    /// Forgets the cached outputs (an input, a parameter or the state changed).
    #[inline]
    fn invalidate(&mut self) {
        *self.acc.get_mut() = None;
        if self.values.get().is_some() {
            self.values = OnceCell::new();
        }
        self.forget_derivatives();
    }

    #[inline]
    fn forget_derivatives(&mut self) {
        if self.cache.get().is_some() {
            self.cache = OnceCell::new();
        }
    }

    fn with_params(&mut self, params: BridgeParams) -> Result<()> {
        self.backend = Self::make_backend(&params, self.n_elements)?;
        self.params = params;
        Ok(())
    }

    fn param_with(&self, vr: u32, v: f64) -> Result<BridgeParams> {
        let mut p = self.params.clone();
        match vr {
            VR_L => {
                check_positive("L", v)?;
                p.length = v
            }
            VR_E => {
                check_positive("E", v)?;
                p.youngs_modulus = v
            }
            VR_I => {
                check_positive("I", v)?;
                p.second_moment = v
            }
            VR_M => {
                check_positive("m", v)?;
                p.mass_per_length = v
            }
            VR_C => {
                check_non_negative("c", v)?;
                p.damping = v
            }
            _ => return Err(unknown_vr(vr)),
        }
        Ok(p)
    }
}

impl Model for BridgeFmu {
    fn table(&self) -> Table {
        Table(VARIABLES)
    }
    fn time(&self) -> f64 {
        self.t
    }
    fn set_time(&mut self, t: f64) {
        self.t = t;
    }

    /// Outputs first: the common read, without the parameter table.
    #[inline]
    fn get_real(&self, vr: u32) -> Result<f64> {
        if let Some(x) = self.output(vr) {
            return Ok(x);
        }
        Ok(match vr {
            VR_L => self.params.length,
            VR_E => self.params.youngs_modulus,
            VR_I => self.params.second_moment,
            VR_M => self.params.mass_per_length,
            VR_C => self.params.damping,
            VR_F => self.force.value,
            VR_X => self.x.value,
            VR_VX => self.vx.value,
            VR_N_MODES | VR_N_ELEMENTS => return Err(integer_vr(vr)),
            _ => return Err(unknown_vr(vr)),
        })
    }

    #[inline]
    fn check_real(&self, vr: u32, v: f64) -> Result<()> {
        match vr {
            VR_F | VR_X | VR_VX => Ok(()),
            _ => self.param_with(vr, v).map(|_| ()),
        }
    }

    #[inline]
    fn set_real(&mut self, vr: u32, v: f64) -> Result<()> {
        if vr == VR_F {
            self.set_force(v);
            return Ok(());
        }
        self.invalidate();
        match vr {
            VR_X => self.x.set(v),
            VR_VX => self.vx.set(v),
            _ => {
                let p = self.param_with(vr, v)?;
                self.with_params(p)?;
            }
        }
        Ok(())
    }

    #[inline]
    fn set_inputs(&mut self, vrs: &[u32], vals: &[f64]) -> Result<()> {
        for (&vr, &v) in vrs.iter().zip(vals) {
            if !matches!(vr, VR_F | VR_X | VR_VX) {
                return Err(not_input(vr));
            }
            self.set_real(vr, v)?;
        }
        Ok(())
    }

    fn get_integer(&self, vr: u32) -> Result<i32> {
        match vr {
            VR_N_MODES => Ok(self.params.n_modes as i32),
            VR_N_ELEMENTS => Ok(self.n_elements as i32),
            _ if self.table().by_vr(vr).is_some() => Err(Error::Fmi(format!(
                "value reference {vr} is a Real variable"
            ))),
            _ => Err(unknown_vr(vr)),
        }
    }

    fn check_integer(&self, vr: u32, v: i32) -> Result<()> {
        match vr {
            VR_N_MODES if (1..=MAX_MODES as i32).contains(&v) => Ok(()),
            VR_N_MODES => Err(Error::param(
                "n_modes",
                format!("must be in 1..={MAX_MODES}, got {v}"),
            )),
            VR_N_ELEMENTS if v == 0 || (2..=MAX_MODAL_ELEMENTS as i32).contains(&v) => Ok(()),
            VR_N_ELEMENTS => Err(Error::param(
                "n_elements",
                format!("must be 0 (modal) or in 2..={MAX_MODAL_ELEMENTS} (FE), got {v}"),
            )),
            _ if self.table().by_vr(vr).is_some() => Err(Error::Fmi(format!(
                "value reference {vr} is a Real variable"
            ))),
            _ => Err(unknown_vr(vr)),
        }
    }

    fn set_integer(&mut self, vr: u32, v: i32) -> Result<()> {
        self.check_integer(vr, v)?;
        self.invalidate();
        if vr == VR_N_ELEMENTS {
            self.backend = Self::make_backend(&self.params, v as usize)?;
            self.n_elements = v as usize;
            return Ok(());
        }
        let p = BridgeParams {
            n_modes: v as usize,
            ..self.params.clone()
        };
        self.with_params(p)
    }

    #[inline]
    fn set_input_derivative(&mut self, vr: u32, order: i32, v: f64) -> Result<()> {
        self.invalidate();
        match vr {
            VR_F => self.force.set_derivative(order, v),
            VR_X => self.x.set_derivative(order, v),
            VR_VX => self.vx.set_derivative(order, v),
            _ => Err(Error::Fmi(format!(
                "value reference {vr} is not a Real input"
            ))),
        }
    }

    fn output_derivative(&self, vr: u32, order: i32) -> Result<f64> {
        check_order(order)?;
        let k = order as usize;
        let o = self.outputs();
        Ok(match vr {
            VR_W => o.contact[k],
            VR_V => o.contact[k + 1],
            VR_MID_W => o.midspan[k],
            VR_MID_V => o.midspan[k + 1],
            VR_MID_A => o.midspan[k + 2],
            _ => {
                return Err(Error::Fmi(format!(
                    "value reference {vr} is not a Real output"
                )))
            }
        })
    }

    fn do_step(&mut self, h: f64) -> Result<()> {
        self.invalidate();
        let path = self.path();
        self.backend.advance(h, &path);
        let follows_vx = self.x.d1.is_none() && self.x.d2.is_none();
        if follows_vx {
            self.x.value = path.load(h).x;
        } else {
            self.x.advance(h);
        }
        self.force.advance(h);
        self.vx.advance(h);
        self.t += h;
        if !self.backend.state_is_finite() {
            return Err(Error::Solver("bridge state became non-finite".into()));
        }
        Ok(())
    }

    fn nonfinite_output(&self) -> Option<(&'static str, f64)> {
        // All five outputs come from one cached evaluation (which the next reads reuse).
        if self.values().all_finite() && self.midspan_acceleration().is_finite() {
            None
        } else {
            crate::model::first_nonfinite_output(self)
        }
    }

    fn snapshot(&self) -> ModelSnapshot {
        let p = &self.params;
        let mut reals = vec![
            self.t,
            p.length,
            p.youngs_modulus,
            p.second_moment,
            p.mass_per_length,
            p.damping,
        ];
        for i in [&self.force, &self.x, &self.vx] {
            i.pack(&mut reals);
        }
        reals.extend(self.backend.state());
        ModelSnapshot {
            reals,
            ints: vec![p.n_modes as i64, self.n_elements as i64],
        }
    }

    fn restore(&mut self, s: &ModelSnapshot) -> Result<()> {
        let mut pos = 0;
        let head = take(&s.reals, &mut pos, 6)?;
        let (n_modes, n_elements) = match s.ints.as_slice() {
            [n, e]
                if (1..=MAX_MODES as i64).contains(n)
                    && (*e == 0 || (2..=MAX_MODAL_ELEMENTS as i64).contains(e)) =>
            {
                (*n as usize, *e as usize)
            }
            _ => {
                return Err(Error::Fmi(
                    "FMU state has no valid n_modes and n_elements".into(),
                ))
            }
        };
        let params = BridgeParams {
            length: head[1],
            youngs_modulus: head[2],
            second_moment: head[3],
            mass_per_length: head[4],
            damping: head[5],
            n_modes,
            // The FMU has no `zeta` / `f1` parameters yet.
            zeta: None,
            f1: None,
        };
        let mut backend = Self::make_backend(&params, n_elements)?;
        let force = InputPoly::unpack(take(&s.reals, &mut pos, InputPoly::PACKED)?)?;
        let x = InputPoly::unpack(take(&s.reals, &mut pos, InputPoly::PACKED)?)?;
        let vx = InputPoly::unpack(take(&s.reals, &mut pos, InputPoly::PACKED)?)?;
        backend.set_state(&s.reals[pos..])?;
        if !head[0].is_finite() {
            return Err(Error::Fmi("FMU state has a non-finite time".into()));
        }
        *self = BridgeFmu {
            params,
            n_elements,
            backend,
            force,
            x,
            vx,
            t: head[0],
            values: OnceCell::new(),
            acc: Cell::new(None),
            cache: OnceCell::new(),
        };
        Ok(())
    }

    fn reset(&mut self) {
        *self = BridgeFmu::new();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn loaded(n: i32) -> BridgeFmu {
        let mut b = BridgeFmu::new();
        b.set_integer(VR_N_MODES, n).unwrap();
        b.set_real(VR_C, 0.0).unwrap();
        b.set_real(VR_F, 166_770.0).unwrap();
        b.set_real(VR_VX, 160.0 / 3.6).unwrap();
        b
    }

    #[test]
    fn output_values_are_bit_identical_to_the_zeroth_derivatives() {
        // The values path (fmi2GetReal) and the derivatives path (fmi2GetRealOutputDerivatives)
        // must agree exactly, with the contact on and off the span and with input derivatives.
        for n in [1, 3, 9] {
            let mut b = loaded(n);
            b.set_real(VR_C, 1744.0).unwrap();
            for step in 0..40 {
                b.set_real(VR_F, 166_770.0 + 1000.0 * step as f64).unwrap();
                if step % 3 == 1 {
                    b.set_input_derivative(VR_F, 1, -250.0).unwrap();
                    b.set_input_derivative(VR_X, 1, 44.0).unwrap();
                    b.set_input_derivative(VR_X, 2, 0.3).unwrap();
                }
                let d = b.backend.output_derivatives(&b.path());
                let v = b.backend.output_values(&b.path());
                assert_eq!(
                    v.contact.map(f64::to_bits),
                    [d.contact[0], d.contact[1]].map(f64::to_bits)
                );
                assert_eq!(
                    v.midspan.map(f64::to_bits),
                    [d.midspan[0], d.midspan[1], d.midspan[2]].map(f64::to_bits)
                );
                for (k, vr) in [VR_W, VR_V, VR_MID_W, VR_MID_V, VR_MID_A]
                    .into_iter()
                    .enumerate()
                {
                    let mut one = [0.0];
                    b.get_reals(&[vr], &mut one).unwrap();
                    let want = [
                        v.contact[0],
                        v.contact[1],
                        v.midspan[0],
                        v.midspan[1],
                        v.midspan[2],
                    ][k];
                    assert_eq!(one[0].to_bits(), want.to_bits());
                }
                // A new force alone: midspan.a from the partial update equals a fresh read.
                let w_before = b.get_real(VR_MID_W).unwrap();
                b.set_real(VR_F, 150_000.0 + 10.0 * step as f64).unwrap();
                let a = b.get_real(VR_MID_A).unwrap();
                let fresh = b.backend.output_values(&b.path()).midspan[2];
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
            let v = 160.0 / 3.6;
            let h = 0.01;
            for _ in 0..60 {
                b.do_step(h).unwrap();
            }
            let exact = vbi_physics::closed_form::fryba_deflection(
                &b.params, 166_770.0, v, n as usize, b.t, 15.0,
            );
            let w = b.get_real(VR_MID_W).unwrap();
            assert!((w - exact).abs() < 1e-9 * 5.6e-3, "{n}: {w} vs {exact}");
            assert!((b.get_real(VR_X).unwrap() - v * b.t).abs() < 1e-9);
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
        let d1: Vec<f64> = vrs
            .iter()
            .map(|&v| b.output_derivative(v, 1).unwrap())
            .collect();
        let d2: Vec<f64> = vrs
            .iter()
            .map(|&v| b.output_derivative(v, 2).unwrap())
            .collect();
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
            let s1 = d1[i].abs().max(1e-12);
            let s2 = d2[i].abs().max(1e-12);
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
        let mut a = loaded(4);
        for _ in 0..7 {
            a.do_step(0.013).unwrap();
        }
        let s = a.snapshot();
        let mut b = BridgeFmu::new();
        b.restore(&s).unwrap();
        for _ in 0..5 {
            a.do_step(0.013).unwrap();
            b.do_step(0.013).unwrap();
        }
        let bits = |s: ModelSnapshot| -> Vec<u64> { s.reals.iter().map(|x| x.to_bits()).collect() };
        assert_eq!(bits(a.snapshot()), bits(b.snapshot()));
        let mut bad = s.clone();
        bad.reals.pop();
        assert!(b.restore(&bad).is_err());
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
    }
}
