//! A bridge as a dynamical system under moving contacts: advance over a step, the kinematics seen
//! by each contact and at midspan with their time derivatives, and the state as one vector.
//!
//! [`BridgeDynamics`] is what a Bridge FMU (or any stepper-driven master) needs of the physics;
//! [`ModalDynamics`] is the modal beam of [`ModalBridge`] advanced by the exact [`ModalStepper`],
//! [`FeDynamics`] the FE beam in all its eigenmodes advanced by the exact [`FeModalStepper`].
//! Both have no time-discretisation error beyond round-off for loads that are polynomials of
//! degree ≤ 3 over a sub-step, which is why a co-simulation study can attribute every error it
//! sees to the coupling.

use std::cell::{RefCell, RefMut};

use super::bridge::{BridgeParams, ModalBridge};
use super::contact::{add_leibniz, along, modal_derivatives, modal_load, ContactPath};
use super::fe_beam::FeOptions;
use super::fe_modal::{FeModalStepper, FeModes};
use super::modal_step::ModalStepper;
use vbi_core::{Error, Result};

/// The physics of a bridge under moving contacts, independent of any co-simulation interface.
///
/// `paths[j]` is contact j over the coming step (from its start); a contact off the span sees
/// w = 0 and loads nothing. The midspan values are [w, ẇ, ẅ] at x = L/2, ẅ with the loads of
/// `paths` at the step start.
pub trait BridgeDynamics: Send {
    /// Number of modal coordinates.
    fn n_modes(&self) -> usize;
    /// Deflection and its total time derivative seen by contact j into `contact[2j]` and
    /// `contact[2j + 1]` (`contact.len() == 2 * paths.len()`); returns the midspan values.
    fn values(&self, paths: &[ContactPath], contact: &mut [f64]) -> [f64; 3];
    /// The midspan acceleration alone, bit-identical to `values(paths, …)[2]` (after a new
    /// contact force with unchanged positions, a backend may skip the shapes).
    fn midspan_acceleration(&self, paths: &[ContactPath]) -> f64 {
        let mut c = vec![0.0; 2 * paths.len()];
        self.values(paths, &mut c)[2]
    }
    /// Time derivatives 0..=3 of the deflection seen by each contact into `contact[j]`; returns
    /// the time derivatives 0..=4 of the midspan deflection (zeroth ones bit-identical to
    /// [`BridgeDynamics::values`]).
    fn derivatives(&self, paths: &[ContactPath], contact: &mut [[f64; 4]]) -> [f64; 5];
    /// Advances the state over [0, h] under the contacts of `paths`; refused, with the state
    /// unchanged, when the step needs more internal sub-steps than allowed
    /// ([`MAX_STEP_WORK`](super::sdof::MAX_STEP_WORK)).
    fn advance(&mut self, h: f64, paths: &[ContactPath]) -> Result<()>;
    /// Appends the state (all modal coordinates, then their rates) to `out`.
    fn state(&self, out: &mut Vec<f64>);
    /// Restores a state of the same length (finite values).
    fn set_state(&mut self, s: &[f64]) -> Result<()>;
    /// True when every state value is finite.
    fn state_is_finite(&self) -> bool;
}

/// The bridge dynamics for `params`: the modal beam (`elements` = 0, `params.n_modes` sine modes)
/// or the FE beam of `elements` ≥ 2 elements in all its eigenmodes.
pub fn bridge_dynamics(params: &BridgeParams, elements: usize) -> Result<AnyDynamics> {
    Ok(match elements {
        0 => AnyDynamics::Modal(ModalDynamics::new(params.clone())?),
        n => AnyDynamics::Fe(FeDynamics::new(params, n)?),
    })
}

/// The modal or the FE bridge: one type for an FMU to hold (an enum, so that a call dispatches
/// once and the backend's code inlines into it).
pub enum AnyDynamics {
    Modal(ModalDynamics),
    Fe(FeDynamics),
}

/// `$e` with `$d` bound to the backend inside `$self`.
macro_rules! each {
    ($self:expr, $d:ident => $e:expr) => {
        match $self {
            AnyDynamics::Modal($d) => $e,
            AnyDynamics::Fe($d) => $e,
        }
    };
}

impl BridgeDynamics for AnyDynamics {
    #[inline]
    fn n_modes(&self) -> usize {
        each!(self, d => d.n_modes())
    }
    #[inline]
    fn values(&self, paths: &[ContactPath], contact: &mut [f64]) -> [f64; 3] {
        each!(self, d => d.values(paths, contact))
    }
    #[inline]
    fn midspan_acceleration(&self, paths: &[ContactPath]) -> f64 {
        each!(self, d => d.midspan_acceleration(paths))
    }
    fn derivatives(&self, paths: &[ContactPath], contact: &mut [[f64; 4]]) -> [f64; 5] {
        each!(self, d => d.derivatives(paths, contact))
    }
    #[inline]
    fn advance(&mut self, h: f64, paths: &[ContactPath]) -> Result<()> {
        each!(self, d => d.advance(h, paths))
    }
    fn state(&self, out: &mut Vec<f64>) {
        each!(self, d => d.state(out))
    }
    fn set_state(&mut self, s: &[f64]) -> Result<()> {
        each!(self, d => d.set_state(s))
    }
    #[inline]
    fn state_is_finite(&self) -> bool {
        each!(self, d => d.state_is_finite())
    }
}

/// Modal coordinates q and rates q̇ of `n` modes.
#[derive(Clone, Debug)]
struct ModalState {
    q: Vec<f64>,
    qd: Vec<f64>,
}

impl ModalState {
    fn new(n: usize) -> Self {
        ModalState {
            q: vec![0.0; n],
            qd: vec![0.0; n],
        }
    }
    fn append(&self, out: &mut Vec<f64>) {
        out.extend_from_slice(&self.q);
        out.extend_from_slice(&self.qd);
    }
    fn set(&mut self, s: &[f64], what: &str) -> Result<()> {
        let n = self.q.len();
        if s.len() != 2 * n || s.iter().any(|v| !v.is_finite()) {
            return Err(Error::Msg(format!(
                "{what} state has {} values, expected {} finite ones",
                s.len(),
                2 * n
            )));
        }
        self.q.copy_from_slice(&s[..n]);
        self.qd.copy_from_slice(&s[n..]);
        Ok(())
    }
    #[inline]
    fn is_finite(&self) -> bool {
        self.q.iter().all(|v| v.is_finite()) && self.qd.iter().all(|v| v.is_finite())
    }
}

/// Time derivatives along the paths of every mode shape at every contact, for the paths whose
/// bits are `keys` (a new force alone needs no sine or cosine).
#[derive(Clone, Debug, Default)]
struct ShapeCache {
    /// The key of each contact's path ([`OFF_SPAN`] off the span, [`UNSET`] before the first).
    keys: Vec<[u64; 3]>,
    /// p[n K + j]: mode n at contact j (the contacts of one mode side by side).
    p: Vec<[f64; 4]>,
}

/// The key of a contact off the span: its shapes are zero wherever it is (no finite path has
/// these bits).
const OFF_SPAN: [u64; 3] = [u64::MAX; 3];
/// The key of a contact whose shapes are not computed yet (a NaN pattern, as [`OFF_SPAN`], that
/// no path's key has).
const UNSET: [u64; 3] = [u64::MAX - 1; 3];

/// The constants of one mode in its equation and at midspan.
#[derive(Clone, Copy, Debug)]
struct Mode {
    /// ω_n².
    w2: f64,
    /// Damping rate r_n.
    r: f64,
    /// φ_n(L/2).
    phi_mid: f64,
}

impl Mode {
    /// q̈_n from q_n, q̇_n and the modal load `lf` Σ_j F_j φ_n(x_j). `rows` yields the shapes
    /// mode by mode and, within a mode, contact by contact (the layout of [`ShapeCache`]); this
    /// takes this mode's K of them (a zip takes from `rows` only while `paths` lasts), so a loop
    /// over the modes walks the cache once without slicing it.
    #[inline(always)]
    fn acceleration<'a>(
        &self,
        (q, qd): (f64, f64),
        lf: f64,
        paths: &[ContactPath],
        rows: &mut impl Iterator<Item = &'a [f64; 4]>,
    ) -> f64 {
        let mut g = 0.0;
        for (path, pj) in paths.iter().zip(rows) {
            g += lf * path.f[0] * pj[0];
        }
        g - self.r * qd - self.w2 * q
    }
}

/// Exact modal dynamics: N sine modes advanced by [`ModalStepper`].
pub struct ModalDynamics {
    bridge: ModalBridge,
    stepper: ModalStepper,
    s: ModalState,
    modes: Vec<Mode>,
    shapes: RefCell<ShapeCache>,
}

impl ModalDynamics {
    pub fn new(params: BridgeParams) -> Result<Self> {
        let bridge = ModalBridge::new(params)?;
        let n = bridge.n_modes();
        let xm = 0.5 * bridge.params().length;
        let modes = (0..n)
            .map(|i| Mode {
                w2: bridge.omegas()[i].powi(2),
                r: bridge.damping_rates()[i],
                phi_mid: bridge.shape_derivatives(i + 1, xm)[0],
            })
            .collect();
        Ok(ModalDynamics {
            stepper: ModalStepper::new(&bridge),
            s: ModalState::new(n),
            bridge,
            modes,
            shapes: RefCell::new(ShapeCache::default()),
        })
    }

    pub fn bridge(&self) -> &ModalBridge {
        &self.bridge
    }

    /// The shapes along every path (recomputed only for paths that differ from the last ones).
    #[inline(always)]
    fn shapes_along(&self, paths: &[ContactPath]) -> RefMut<'_, ShapeCache> {
        let mut c = self.shapes.borrow_mut();
        let k = paths.len();
        if c.keys.len() != k {
            self.resize_shapes(&mut c, k);
        }
        let ShapeCache { keys, p } = &mut *c;
        for (j, (path, key)) in paths.iter().zip(keys.iter_mut()).enumerate() {
            let now = if self.bridge.on_span(path.x[0]) {
                path.x.map(f64::to_bits)
            } else {
                OFF_SPAN
            };
            if *key != now {
                self.fill_shapes(p, k, j, path);
                *key = now;
            }
        }
        c
    }

    /// A cache for `k` contacts, all to be computed.
    #[cold]
    fn resize_shapes(&self, c: &mut ShapeCache, k: usize) {
        c.keys = vec![UNSET; k];
        c.p = vec![[0.0; 4]; k * self.bridge.n_modes()];
    }

    /// The shapes of every mode along `path` as contact `j` of `k` in `p`.
    #[inline(never)]
    fn fill_shapes(&self, p: &mut [[f64; 4]], k: usize, j: usize, path: &ContactPath) {
        for (n, pn) in p[j..].iter_mut().step_by(k).enumerate() {
            *pn = along(self.bridge.shape_derivatives(n + 1, path.x[0]), &path.x);
        }
    }
}

impl BridgeDynamics for ModalDynamics {
    fn n_modes(&self) -> usize {
        self.bridge.n_modes()
    }

    #[inline]
    fn values(&self, paths: &[ContactPath], contact: &mut [f64]) -> [f64; 3] {
        let c = self.shapes_along(paths);
        let (k, lf) = (paths.len(), self.bridge.load_factor());
        let (q, qd) = (&self.s.q[..], &self.s.qd[..]);
        let mut mid = [0.0; 3];
        let mut rows = c.p.iter();
        for ((m, &qn), &qdn) in self.modes.iter().zip(q).zip(qd) {
            let q2 = m.acceleration((qn, qdn), lf, paths, &mut rows);
            mid[0] += qn * m.phi_mid;
            mid[1] += qdn * m.phi_mid;
            mid[2] += q2 * m.phi_mid;
        }
        for (j, (path, out)) in paths.iter().zip(contact.chunks_exact_mut(2)).enumerate() {
            let (mut w, mut v) = (0.0, 0.0);
            if self.bridge.on_span(path.x[0]) {
                for ((&qn, &qdn), p) in q.iter().zip(qd).zip(c.p[j..].iter().step_by(k)) {
                    w += qn * p[0];
                    v += qdn * p[0];
                    v += qn * p[1];
                }
            }
            out[0] = w;
            out[1] = v;
        }
        mid
    }

    #[inline]
    fn midspan_acceleration(&self, paths: &[ContactPath]) -> f64 {
        let c = self.shapes_along(paths);
        let lf = self.bridge.load_factor();
        let mut a = 0.0;
        let mut rows = c.p.iter();
        for ((m, &qn), &qdn) in self.modes.iter().zip(&self.s.q).zip(&self.s.qd) {
            a += m.acceleration((qn, qdn), lf, paths, &mut rows) * m.phi_mid;
        }
        a
    }

    fn derivatives(&self, paths: &[ContactPath], contact: &mut [[f64; 4]]) -> [f64; 5] {
        let c = self.shapes_along(paths);
        let k = paths.len();
        let lf = self.bridge.load_factor();
        contact.fill([0.0; 4]);
        let mut mid = [0.0; 5];
        for (n, ((m, &qn), &qdn)) in self.modes.iter().zip(&self.s.q).zip(&self.s.qd).enumerate() {
            let p = &c.p[n * k..n * k + k];
            let mut g = [0.0; 3];
            for (path, pj) in paths.iter().zip(p) {
                let gj = modal_load(lf, &path.f, pj);
                for (a, b) in g.iter_mut().zip(gj) {
                    *a += b;
                }
            }
            let q = modal_derivatives(qn, qdn, m.r, m.w2, g);
            for ((o, pj), path) in contact.iter_mut().zip(p).zip(paths) {
                if self.bridge.on_span(path.x[0]) {
                    add_leibniz(o, &q, pj);
                }
            }
            for (o, qk) in mid.iter_mut().zip(q) {
                *o += qk * m.phi_mid;
            }
        }
        mid
    }

    #[inline]
    fn advance(&mut self, h: f64, paths: &[ContactPath]) -> Result<()> {
        self.stepper
            .advance_paths(&self.bridge, &mut self.s.q, &mut self.s.qd, h, paths)
    }

    fn state(&self, out: &mut Vec<f64>) {
        self.s.append(out)
    }

    fn set_state(&mut self, s: &[f64]) -> Result<()> {
        self.s.set(s, "bridge")
    }

    #[inline]
    fn state_is_finite(&self) -> bool {
        self.s.is_finite()
    }
}

/// FE dynamics: the Hermite-element beam in all of its eigenmodes, advanced exactly.
///
/// With C = α M + β K the FE modes are uncoupled, so each is an exact damped SDOF step under the
/// sampled contact loads: the internal error is at round-off level and independent of the step,
/// whereas Newmark's O(h²) error (≈ 1e-4 of the peak at the seed's 2 ms) would be of the same
/// order as the co-simulation coupling errors being studied.
pub struct FeDynamics {
    modes: FeModes,
    stepper: FeModalStepper,
    s: ModalState,
    /// Every mode shape at midspan.
    mid: Vec<f64>,
}

impl FeDynamics {
    /// `params.n_modes` is ignored; all 2 N modes of the `elements`-element beam are kept.
    pub fn new(params: &BridgeParams, elements: usize) -> Result<Self> {
        let modes = FeModes::new(
            params,
            &FeOptions {
                elements,
                ..Default::default()
            },
        )?;
        let n = modes.n_modes();
        let mut mid = vec![0.0; n];
        modes.values(0.5 * params.length, &mut mid);
        Ok(FeDynamics {
            stepper: FeModalStepper::new(&modes),
            s: ModalState::new(n),
            modes,
            mid,
        })
    }

    pub fn modes(&self) -> &FeModes {
        &self.modes
    }

    /// Time derivatives 0..=3 of every φ_n(x(t)) along the path.
    fn shapes_along(&self, x: &[f64; 3]) -> Vec<[f64; 4]> {
        let mut s = vec![[0.0; 4]; self.modes.n_modes()];
        self.modes.shapes(x[0], &mut s);
        for p in s.iter_mut() {
            *p = along(*p, x);
        }
        s
    }
}

impl BridgeDynamics for FeDynamics {
    fn n_modes(&self) -> usize {
        self.modes.n_modes()
    }

    fn values(&self, paths: &[ContactPath], contact: &mut [f64]) -> [f64; 3] {
        let mut d = vec![[0.0; 4]; paths.len()];
        let mid = self.derivatives(paths, &mut d);
        for (c, dj) in contact.chunks_exact_mut(2).zip(&d) {
            c.copy_from_slice(&dj[..2]);
        }
        [mid[0], mid[1], mid[2]]
    }

    fn derivatives(&self, paths: &[ContactPath], contact: &mut [[f64; 4]]) -> [f64; 5] {
        let shapes: Vec<Vec<[f64; 4]>> = paths.iter().map(|p| self.shapes_along(&p.x)).collect();
        contact.fill([0.0; 4]);
        let mut mid = [0.0; 5];
        for n in 0..self.modes.n_modes() {
            let mut g = [0.0; 3];
            for (path, s) in paths.iter().zip(&shapes) {
                let gj = modal_load(1.0, &path.f, &s[n]);
                for (a, b) in g.iter_mut().zip(gj) {
                    *a += b;
                }
            }
            let w2 = self.modes.omegas()[n].powi(2);
            let r = self.modes.damping_rates()[n];
            let q = modal_derivatives(self.s.q[n], self.s.qd[n], r, w2, g);
            for ((o, s), path) in contact.iter_mut().zip(&shapes).zip(paths) {
                if self.modes.beam().on_span(path.x[0]) {
                    add_leibniz(o, &q, &s[n]);
                }
            }
            for (o, qk) in mid.iter_mut().zip(q) {
                *o += qk * self.mid[n];
            }
        }
        mid
    }

    fn advance(&mut self, h: f64, paths: &[ContactPath]) -> Result<()> {
        self.stepper
            .advance_paths(&self.modes, &mut self.s.q, &mut self.s.qd, h, paths)
    }

    fn state(&self, out: &mut Vec<f64>) {
        self.s.append(out)
    }

    fn set_state(&mut self, s: &[f64]) -> Result<()> {
        self.s.set(s, "FE bridge")
    }

    fn state_is_finite(&self) -> bool {
        self.s.is_finite()
    }
}
