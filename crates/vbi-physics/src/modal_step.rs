//! Exact modal time stepping of the modal bridge under any number of moving contacts.
//!
//! Each mode is advanced by its exact [`Stepper`](super::sdof::Stepper); the modal load
//! Σ_j (2/(mL)) F_j φ_n(x_j) is sampled at the Gauss nodes of each sub-step. Sub-steps are split
//! where any contact enters or leaves the span, so the kink in its load does not spoil the
//! accuracy. Steppers are cached per sub-step length.

use super::bridge::{ModalBridge, PointLoad};
use super::contact::{find_crossing, ContactPath};
use super::sdof::{bounded_substeps, StepperCache, GAUSS4_NODES, NODES, SUBSTEP_SLACK};
use vbi_core::Result;

/// The contacts that load a bridge over one step.
pub trait Loads {
    /// Number of contacts.
    fn count(&self) -> usize;
    /// Position and force of contact `j` at τ into the step.
    fn load(&mut self, j: usize, tau: f64) -> PointLoad;
    /// `Some(v)` promises x_j(τ) = x_j(0) + v τ over the step (a constant-speed contact).
    fn speed(&self, j: usize) -> Option<f64>;
}

/// Contacts given by their paths over the step.
pub struct Paths<'a>(pub &'a [ContactPath]);

impl Loads for Paths<'_> {
    fn count(&self) -> usize {
        self.0.len()
    }
    #[inline]
    fn load(&mut self, j: usize, tau: f64) -> PointLoad {
        self.0[j].load(tau)
    }
    fn speed(&self, j: usize) -> Option<f64> {
        self.0[j].constant_speed()
    }
}

/// One contact given by a closure of τ (x(τ) monotone over the step).
pub struct OneLoad<F> {
    pub load: F,
    pub speed: Option<f64>,
}

impl<F: FnMut(f64) -> PointLoad> Loads for OneLoad<F> {
    fn count(&self) -> usize {
        1
    }
    #[inline]
    fn load(&mut self, _j: usize, tau: f64) -> PointLoad {
        (self.load)(tau)
    }
    fn speed(&self, _j: usize) -> Option<f64> {
        self.speed
    }
}

/// The mean speed over a step of length `h` of the fastest contact, and its index; a NaN speed
/// (a path that overflows) counts as the fastest, so that the step bound refuses it.
pub(crate) fn fastest<L: Loads + ?Sized>(loads: &mut L, h: f64) -> (f64, usize) {
    let (mut vmax, mut fastest) = (0.0_f64, 0);
    for j in 0..loads.count() {
        let x0 = loads.load(j, 0.0).x;
        let v = ((loads.load(j, h).x - x0) / h).abs();
        if v > vmax || v.is_nan() {
            (vmax, fastest) = (v, j);
        }
    }
    (vmax, fastest)
}

/// Does a contact cross x = 0 or x = `length` strictly inside [t0, t1]?
#[inline]
fn crosses_edge<L: Loads + ?Sized>(loads: &mut L, t0: f64, t1: f64, length: f64) -> bool {
    (0..loads.count()).any(|j| {
        let (xa, xb) = (loads.load(j, t0).x, loads.load(j, t1).x);
        xa * xb < 0.0 || (xa - length) * (xb - length) < 0.0
    })
}

/// Rotation tables kept at once (one per distinct contact speed and piece length).
const ROT_CAPACITY: usize = 4;

/// For a contact at constant speed v over a piece of length h: (cos, sin) of k_n v (c_i − c_0) h
/// per mode n and Gauss node i, so the shapes at the four nodes follow from one sine and cosine
/// per mode at the first node (angle addition).
#[derive(Clone, Debug)]
struct Rotations {
    /// Bits of (v, h).
    key: [u64; 2],
    rot: Vec<[[f64; 2]; NODES]>,
}

/// Exact modal time stepping of the bridge under moving contacts, for the Bridge FMU.
#[derive(Clone, Debug)]
pub struct ModalStepper {
    cache: StepperCache,
    fbuf: Vec<[f64; NODES]>,
    /// Most recently used last.
    rot: Vec<Rotations>,
    /// Wavenumbers k_n = n π / L of the bridge this stepper was made for.
    k: Vec<f64>,
    /// Crossing times of a sub-step (kept to avoid allocating).
    cuts: Vec<f64>,
}

impl ModalStepper {
    pub fn new(bridge: &ModalBridge) -> Self {
        ModalStepper {
            cache: StepperCache::new(bridge.oscillators()),
            fbuf: vec![[0.0; NODES]; bridge.n_modes()],
            rot: Vec::new(),
            k: bridge.wavenumbers().to_vec(),
            cuts: Vec::new(),
        }
    }

    /// Largest sub-step that keeps the moving load's variation well resolved: the load on mode N
    /// oscillates at N π vx / L, and the forcing interpolant needs a fraction of a radian per sub-step.
    pub fn max_substep(bridge: &ModalBridge, vx: f64) -> f64 {
        let rate =
            bridge.n_modes() as f64 * std::f64::consts::PI * vx.abs() / bridge.params().length;
        if rate > 0.0 {
            (0.25 / rate).min(1.0e-3)
        } else {
            1.0e-3
        }
    }

    /// Advances (q, q̇) over [0, h] with one contact load `load(τ)` for τ in [0, h].
    /// The path x(τ) must be monotone over the step (constant-speed contacts are).
    pub fn advance(
        &mut self,
        bridge: &ModalBridge,
        q: &mut [f64],
        qd: &mut [f64],
        h: f64,
        load: impl FnMut(f64) -> PointLoad,
    ) -> Result<()> {
        self.advance_loads(bridge, q, qd, h, &mut OneLoad { load, speed: None })
    }

    /// As [`ModalStepper::advance`]; `speed` = Some(v) promises x(τ) = x(0) + v τ, which lets the
    /// shapes at the Gauss nodes come from one sine and cosine per mode and piece (the node values
    /// then differ from direct evaluation by round-off only).
    pub fn advance_at_speed(
        &mut self,
        bridge: &ModalBridge,
        q: &mut [f64],
        qd: &mut [f64],
        h: f64,
        speed: Option<f64>,
        load: impl FnMut(f64) -> PointLoad,
    ) -> Result<()> {
        self.advance_loads(bridge, q, qd, h, &mut OneLoad { load, speed })
    }

    /// Advances (q, q̇) over [0, h] under the contacts moving along `paths`.
    pub fn advance_paths(
        &mut self,
        bridge: &ModalBridge,
        q: &mut [f64],
        qd: &mut [f64],
        h: f64,
        paths: &[ContactPath],
    ) -> Result<()> {
        self.advance_loads(bridge, q, qd, h, &mut Paths(paths))
    }

    /// Advances (q, q̇) over [0, h] under `loads`; refused (nothing changed) when the step would
    /// need more sub-steps than [`MAX_STEP_WORK`](super::sdof::MAX_STEP_WORK) allows.
    pub fn advance_loads<L: Loads + ?Sized>(
        &mut self,
        bridge: &ModalBridge,
        q: &mut [f64],
        qd: &mut [f64],
        h: f64,
        loads: &mut L,
    ) -> Result<()> {
        let nsub = Self::plan(bridge, h, loads)?;
        let hs = h / nsub as f64;
        let length = bridge.params().length;
        for s in 0..nsub {
            let t0 = s as f64 * hs;
            let t1 = t0 + hs;
            if crosses_edge(loads, t0, t1, length) {
                self.advance_split(bridge, q, qd, (t0, t1), loads);
            } else {
                // No crossing of an edge: one piece (the same arithmetic as the general case).
                self.advance_piece(bridge, q, qd, (t0, t1 - t0), loads);
            }
        }
        Ok(())
    }

    /// Advances over the sub-step [t0, t1] in pieces split where a contact crosses x = 0 or
    /// x = L.
    #[inline(never)]
    fn advance_split<L: Loads + ?Sized>(
        &mut self,
        bridge: &ModalBridge,
        q: &mut [f64],
        qd: &mut [f64],
        (t0, t1): (f64, f64),
        loads: &mut L,
    ) {
        let length = bridge.params().length;
        let mut cuts = std::mem::take(&mut self.cuts);
        cuts.clear();
        for j in 0..loads.count() {
            let (xa, xb) = (loads.load(j, t0).x, loads.load(j, t1).x);
            for edge in [0.0, length] {
                if (xa - edge) * (xb - edge) < 0.0 {
                    let mut x = |t: f64| loads.load(j, t).x;
                    cuts.push(find_crossing(&mut x, t0, t1, edge));
                }
            }
        }
        cuts.sort_by(f64::total_cmp);
        let mut start = t0;
        for end in cuts.iter().copied().chain(std::iter::once(t1)) {
            if end > start {
                self.advance_piece(bridge, q, qd, (start, end - start), loads);
            }
            start = end;
        }
        self.cuts = cuts;
    }

    /// The number of sub-steps of a step of length `h`, from the fastest contact (bounded).
    fn plan<L: Loads + ?Sized>(bridge: &ModalBridge, h: f64, loads: &mut L) -> Result<usize> {
        let (vmax, fastest) = fastest(loads, h);
        let hmax = Self::max_substep(bridge, vmax);
        if h > 0.0 && h <= hmax * (1.0 + SUBSTEP_SLACK) {
            // One sub-step (at most MAX_MODES × 64 updates): nothing to bound.
            return Ok(1);
        }
        let work = bridge.n_modes() * loads.count().max(1);
        bounded_substeps(h, hmax, work, || {
            format!(
                "contact {} moves at {vmax:e} m/s over {} mode(s) of a {} m span, {} contact(s)",
                fastest + 1,
                bridge.n_modes(),
                bridge.params().length,
                loads.count()
            )
        })
    }

    fn advance_piece<L: Loads + ?Sized>(
        &mut self,
        bridge: &ModalBridge,
        q: &mut [f64],
        qd: &mut [f64],
        (t0, h): (f64, f64),
        loads: &mut L,
    ) {
        for f in self.fbuf.iter_mut() {
            *f = [0.0; NODES];
        }
        for j in 0..loads.count() {
            let g = &GAUSS4_NODES;
            let nodes = [
                loads.load(j, t0 + g[0] * h),
                loads.load(j, t0 + g[1] * h),
                loads.load(j, t0 + g[2] * h),
                loads.load(j, t0 + g[3] * h),
            ];
            match loads.speed(j) {
                Some(v) if nodes.iter().all(|l| bridge.on_span(l.x)) => {
                    self.add_at_speed(bridge, v, h, &nodes)
                }
                _ => self.add_direct(bridge, &nodes),
            }
        }
        let st = self.cache.get(h);
        for (((s, q), qd), f) in st.iter().zip(q).zip(qd).zip(&self.fbuf) {
            s.step(q, qd, f);
        }
    }

    /// Adds the modal forces of one contact at the Gauss nodes, shapes evaluated directly (zero
    /// for nodes off the span).
    fn add_direct(&mut self, bridge: &ModalBridge, nodes: &[PointLoad; NODES]) {
        if !nodes.iter().any(|l| bridge.on_span(l.x)) {
            return;
        }
        let lf = bridge.load_factor();
        for (i, l) in nodes.iter().enumerate() {
            if bridge.on_span(l.x) {
                for (f, &k) in self.fbuf.iter_mut().zip(&self.k) {
                    f[i] += lf * l.force * (k * l.x).sin();
                }
            }
        }
    }

    /// Adds the modal forces of one contact at the Gauss nodes of a piece of length `h` with every
    /// node on the span and the contact at speed `v`: φ_n(x_i) = sin(k_n x_0 + k_n v (c_i − c_0) h)
    /// by angle addition from sin and cos of k_n x_0, with the rotations cached per (v, h).
    fn add_at_speed(&mut self, bridge: &ModalBridge, v: f64, h: f64, nodes: &[PointLoad; NODES]) {
        let r = self.rotations(v, h);
        let lf = bridge.load_factor();
        let x0 = nodes[0].x;
        let rot = &self.rot[r].rot;
        for ((&k, f), r) in self.k.iter().zip(self.fbuf.iter_mut()).zip(rot) {
            let (s0, c0) = (k * x0).sin_cos();
            for i in 0..NODES {
                let phi = if i == 0 {
                    s0
                } else {
                    s0 * r[i][0] + c0 * r[i][1]
                };
                f[i] += lf * nodes[i].force * phi;
            }
        }
    }

    /// Index in `self.rot` of the rotations for (v, h), computed when not cached.
    fn rotations(&mut self, v: f64, h: f64) -> usize {
        let key = [v.to_bits(), h.to_bits()];
        let last = self.rot.len().wrapping_sub(1);
        if self.rot.last().is_some_and(|r| r.key == key) {
            return last;
        }
        if let Some(i) = self.rot.iter().position(|r| r.key == key) {
            let r = self.rot.remove(i);
            self.rot.push(r);
            return self.rot.len() - 1;
        }
        if self.rot.len() >= ROT_CAPACITY {
            self.rot.remove(0);
        }
        let rot = self
            .k
            .iter()
            .map(|&k| {
                let mut r = [[1.0, 0.0]; NODES];
                for (i, ri) in r.iter_mut().enumerate() {
                    let (s, c) = (k * v * (GAUSS4_NODES[i] - GAUSS4_NODES[0]) * h).sin_cos();
                    *ri = [c, s];
                }
                r
            })
            .collect();
        self.rot.push(Rotations { key, rot });
        self.rot.len() - 1
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bridge::BridgeParams;

    #[test]
    fn modal_stepper_reproduces_fryba_moving_force() {
        let params = BridgeParams {
            damping: 0.0,
            n_modes: 3,
            ..Default::default()
        };
        let b = ModalBridge::new(params.clone()).unwrap();
        let v = 160.0 / 3.6;
        let p = 17_000.0 * 9.81;
        let mut st = ModalStepper::new(&b);
        let mut q = vec![0.0; 3];
        let mut qd = vec![0.0; 3];
        let h = 0.004;
        let mut t = 0.0;
        while t + h <= params.length / v {
            st.advance(&b, &mut q, &mut qd, h, |s| PointLoad {
                x: v * (t + s),
                force: p,
            })
            .unwrap();
            t += h;
        }
        for n in 1..=3 {
            let exact = crate::closed_form::fryba_modal(&params, p, v, n, t);
            assert!(
                (q[n - 1] - exact).abs() < 1e-10 * 5.6e-3,
                "mode {n}: {} vs {exact}",
                q[n - 1]
            );
        }
    }

    #[test]
    fn constant_speed_path_matches_direct_shapes_to_round_off() {
        // The angle-addition shapes of advance_at_speed against the direct sines of advance, for
        // a contact that enters and leaves the span (pieces off the span and split at the edges
        // take the direct path) with a varying force and damping, 10 modes.
        let params = BridgeParams {
            n_modes: 10,
            ..Default::default()
        };
        let b = ModalBridge::new(params.clone()).unwrap();
        let v = 160.0 / 3.6;
        let x0 = -3.3;
        let (mut a, mut b_) = (ModalStepper::new(&b), ModalStepper::new(&b));
        let (mut qa, mut qda) = (vec![0.0; 10], vec![0.0; 10]);
        let (mut qb, mut qdb) = (vec![0.0; 10], vec![0.0; 10]);
        let h = 0.001;
        let mut peak = 0.0f64;
        let mut diff = 0.0f64;
        for k in 0..900 {
            let t = k as f64 * h;
            let load = |s: f64| PointLoad {
                x: x0 + v * (t + s),
                force: 1.6e5 * (1.0 + 0.1 * (3.0 * (t + s)).sin()),
            };
            a.advance(&b, &mut qa, &mut qda, h, load).unwrap();
            b_.advance_at_speed(&b, &mut qb, &mut qdb, h, Some(v), load)
                .unwrap();
            for (x, y) in qa.iter().zip(&qb) {
                peak = peak.max(x.abs());
                diff = diff.max((x - y).abs());
            }
        }
        assert!(peak > 1e-4, "{peak}");
        assert!(diff <= 1e-12 * peak, "{diff} vs peak {peak}");
    }

    /// Runs `steps` steps of `h` under `paths` (moved along at their speeds) from rest.
    fn run(b: &ModalBridge, paths: &[ContactPath], h: f64, steps: usize) -> Vec<f64> {
        let mut st = ModalStepper::new(b);
        let n = b.n_modes();
        let (mut q, mut qd) = (vec![0.0; n], vec![0.0; n]);
        let mut p = paths.to_vec();
        for _ in 0..steps {
            st.advance_paths(b, &mut q, &mut qd, h, &p).unwrap();
            for c in p.iter_mut() {
                c.x[0] = c.load(h).x;
            }
        }
        q.extend(qd);
        q
    }

    #[test]
    fn several_contacts_superpose_and_identical_ones_scale() {
        let b = ModalBridge::new(BridgeParams {
            n_modes: 6,
            ..Default::default()
        })
        .unwrap();
        let v = 160.0 / 3.6;
        // Axles 0, 2.5 and 17 m behind the first, entering and leaving during the run.
        let axles = [(0.0, 1.2e5), (2.5, 0.8e5), (17.0, 1.5e5)];
        let paths: Vec<ContactPath> = axles
            .iter()
            .map(|&(d, p)| ContactPath::constant(-d, v, p))
            .collect();
        let all = run(&b, &paths, 0.002, 500);
        let mut sum = vec![0.0; all.len()];
        for p in &paths {
            for (s, x) in sum.iter_mut().zip(run(&b, &[*p], 0.002, 500)) {
                *s += x;
            }
        }
        let scale = all.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
        assert!(scale > 1e-4);
        for (a, s) in all.iter().zip(&sum) {
            assert!((a - s).abs() <= 1e-12 * scale, "{a} vs {s}");
        }
        // Four identical contacts at one place: four times one.
        let one = run(&b, &paths[..1], 0.002, 500);
        let four = run(&b, &[paths[0]; 4], 0.002, 500);
        for (a, x) in four.iter().zip(&one) {
            assert!((a - 4.0 * x).abs() <= 1e-13 * scale, "{a} vs 4 × {x}");
        }
    }

    #[test]
    fn a_step_that_needs_too_many_substeps_is_refused_unchanged() {
        let b = ModalBridge::new(BridgeParams::default()).unwrap();
        let mut st = ModalStepper::new(&b);
        let (mut q, mut qd) = (vec![1e-3], vec![0.0]);
        for (h, vx) in [
            (1e300, 40.0),
            (1e4, 40.0),
            (1e-3, 1e12),
            (1e-3, 1e300),
            (1e-3, f64::MAX),
        ] {
            let p = ContactPath::constant(1.0, vx, 1e5);
            let e = st
                .advance_paths(&b, &mut q, &mut qd, h, &[p])
                .unwrap_err()
                .to_string();
            assert!(
                e.contains("sub-steps") && e.contains("m/s"),
                "{h} {vx}: {e}"
            );
            assert_eq!((q[0], qd[0]), (1e-3, 0.0));
        }
        // A long step off the span is fine: 10 s of free vibration in 1e4 sub-steps.
        st.advance_paths(
            &b,
            &mut q,
            &mut qd,
            10.0,
            &[ContactPath::constant(40.0, 0.0, 0.0)],
        )
        .unwrap();
    }
}
