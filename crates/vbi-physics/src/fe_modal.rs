//! The FE beam in its own eigenmodes, advanced by the exact modal stepper (for the Bridge FMU).
//!
//! With C = α M + β K the M-orthonormal eigenmodes Φ_n of the FE beam stay uncoupled:
//! q̈_n + (α + β ω_n²) q̇_n + ω_n² q_n = φ_n(x) F with φ_n(x) = Φ_nᵀ N(x) (Hermite interpolation of
//! the mode). Keeping all 2N modes this is the FE model itself, and each mode is advanced by the
//! exact damped-SDOF [`Stepper`](super::sdof::Stepper), so the time integration error is at round-off level (well below
//! any co-simulation coupling error) instead of Newmark's O(h²). Pieces of a step are split where
//! the contact crosses a node (the shape functions' curvature jumps there) or a support.

use super::bridge::{BridgeParams, PointLoad};
use super::contact::{find_crossing, ContactPath};
use super::fe_beam::{FeBeam, FeOptions};
use super::modal_step::{fastest, Loads, OneLoad, Paths};
use super::sdof::{bounded_substeps, Oscillator, StepperCache, GAUSS4_NODES, NODES};
use vbi_core::{Error, Result};

/// Largest element count of the modal FE form: set-up (closed-form modes, O(N²)) and each step
/// (2N modes) grow with N: 60 elements cost about 12 µs per 1 ms step at 160 km/h, 1000 elements
/// about 1.6 ms.
pub const MAX_MODAL_ELEMENTS: usize = 1000;

/// The FE beam's eigenmodes, frequencies and modal damping rates.
#[derive(Clone, Debug)]
pub struct FeModes {
    beam: FeBeam,
    omega: Vec<f64>,
    rate: Vec<f64>,
    /// phi[i·n_modes + m]: DOF i of mode m (M-orthonormal), DOF-major so that the four DOFs under
    /// a contact are four contiguous rows.
    phi: Vec<f64>,
}

impl FeModes {
    pub fn new(params: &BridgeParams, opts: &FeOptions) -> Result<Self> {
        if opts.elements > MAX_MODAL_ELEMENTS {
            return Err(Error::param(
                "n_elements",
                format!(
                    "must be at most {MAX_MODAL_ELEMENTS} for the modal FE form, got {}",
                    opts.elements
                ),
            ));
        }
        let beam = FeBeam::new(params, opts)?;
        let (omega, modes) = beam.eigen_uniform();
        let (alpha, beta) = beam.rayleigh_coefficients();
        let rate = omega.iter().map(|w| alpha + beta * w * w).collect();
        let nd = beam.n_dof();
        let mut phi = vec![0.0; nd * nd];
        for (m, v) in modes.iter().enumerate() {
            for (i, x) in v.iter().enumerate() {
                phi[i * nd + m] = *x;
            }
        }
        Ok(FeModes {
            beam,
            omega,
            rate,
            phi,
        })
    }

    pub fn beam(&self) -> &FeBeam {
        &self.beam
    }
    /// Number of modes (2N, all of them).
    pub fn n_modes(&self) -> usize {
        self.omega.len()
    }
    /// ω_n (rad/s), ascending.
    pub fn omegas(&self) -> &[f64] {
        &self.omega
    }
    /// Modal damping rates α + β ω_n² (= 2 ζ_n ω_n).
    pub fn damping_rates(&self) -> &[f64] {
        &self.rate
    }
    /// Mode m as a DOF vector.
    pub fn mode(&self, m: usize) -> Vec<f64> {
        let n = self.n_modes();
        (0..self.beam.n_dof())
            .map(|i| self.phi[i * n + m])
            .collect()
    }
    /// Row of DOF i: its value in every mode.
    fn dof_row(&self, i: usize) -> &[f64] {
        let n = self.n_modes();
        &self.phi[i * n..(i + 1) * n]
    }

    /// x-derivatives 0..=3 of every mode shape φ_n(x) = Φ_nᵀ N(x) at x, into `out` (one row per
    /// mode); zeros off the span.
    pub fn shapes(&self, x: f64, out: &mut [[f64; 4]]) {
        let s = self.beam.shape_derivatives(x);
        out.iter_mut().for_each(|o| *o = [0.0; 4]);
        for k in 0..s.len {
            for (o, p) in out.iter_mut().zip(self.dof_row(s.idx[k])) {
                for (j, oj) in o.iter_mut().enumerate() {
                    *oj += p * s.d[j][k];
                }
            }
        }
    }

    /// Value of every mode shape at x (zeros off the span).
    pub fn values(&self, x: f64, out: &mut [f64]) {
        let s = self.beam.contact_shape(x);
        out.fill(0.0);
        for k in 0..s.len {
            for (o, p) in out.iter_mut().zip(self.dof_row(s.idx[k])) {
                *o += s.n[k] * p;
            }
        }
    }

    /// Deflection Σ q_n φ_n(x).
    pub fn deflection(&self, q: &[f64], x: f64) -> f64 {
        let mut v = vec![0.0; self.n_modes()];
        self.values(x, &mut v);
        v.iter().zip(q).map(|(a, b)| a * b).sum()
    }

    /// FE DOFs from modal coordinates: d = Σ q_n Φ_n.
    pub fn dofs(&self, q: &[f64]) -> Vec<f64> {
        (0..self.beam.n_dof())
            .map(|i| self.dof_row(i).iter().zip(q).map(|(p, qm)| p * qm).sum())
            .collect()
    }

    /// One exact oscillator per mode.
    pub fn oscillators(&self) -> Vec<Oscillator> {
        self.omega
            .iter()
            .zip(&self.rate)
            .map(|(w, r)| Oscillator {
                omega0_sq: w * w,
                a: 0.5 * r,
            })
            .collect()
    }
}

/// Exact modal time stepping of the FE beam under moving contacts.
#[derive(Clone, Debug)]
pub struct FeModalStepper {
    cache: StepperCache,
    fbuf: Vec<[f64; NODES]>,
    vbuf: Vec<f64>,
    /// Crossing times of a sub-step (kept to avoid allocating).
    cuts: Vec<f64>,
}

impl FeModalStepper {
    pub fn new(modes: &FeModes) -> Self {
        FeModalStepper {
            cache: StepperCache::new(modes.oscillators()),
            fbuf: vec![[0.0; NODES]; modes.n_modes()],
            vbuf: vec![0.0; modes.n_modes()],
            cuts: Vec::new(),
        }
    }

    /// Advances (q, q̇) over [0, h] with the contact load `load(τ)`, τ ∈ [0, h]; x(τ) must be
    /// monotone over the step. Sub-steps are at most 1 ms and a quarter of the time the contact
    /// takes to cross an element, and are split at nodes and supports.
    pub fn advance(
        &mut self,
        modes: &FeModes,
        q: &mut [f64],
        qd: &mut [f64],
        h: f64,
        load: impl FnMut(f64) -> PointLoad,
    ) -> Result<()> {
        self.advance_loads(modes, q, qd, h, &mut OneLoad { load, speed: None })
    }

    /// Advances (q, q̇) over [0, h] under the contacts moving along `paths`.
    pub fn advance_paths(
        &mut self,
        modes: &FeModes,
        q: &mut [f64],
        qd: &mut [f64],
        h: f64,
        paths: &[ContactPath],
    ) -> Result<()> {
        self.advance_loads(modes, q, qd, h, &mut Paths(paths))
    }

    /// Advances (q, q̇) over [0, h] under `loads`; refused (nothing changed) when the step would
    /// need more sub-steps than [`MAX_STEP_WORK`](super::sdof::MAX_STEP_WORK) allows.
    pub fn advance_loads<L: Loads + ?Sized>(
        &mut self,
        modes: &FeModes,
        q: &mut [f64],
        qd: &mut [f64],
        h: f64,
        loads: &mut L,
    ) -> Result<()> {
        let nsub = Self::plan(modes, h, loads)?;
        let hs = h / nsub as f64;
        let mut cuts = std::mem::take(&mut self.cuts);
        for s in 0..nsub {
            let t0 = s as f64 * hs;
            let t1 = t0 + hs;
            cuts.clear();
            for j in 0..loads.count() {
                node_crossings(modes.beam(), &mut |t| loads.load(j, t).x, t0, t1, &mut cuts);
            }
            cuts.sort_by(f64::total_cmp);
            let mut start = t0;
            for end in cuts.iter().copied().chain(std::iter::once(t1)) {
                if end > start {
                    self.advance_piece(modes, q, qd, start, end - start, loads);
                }
                start = end;
            }
        }
        self.cuts = cuts;
        Ok(())
    }

    /// The number of sub-steps of a step of length `h`: at most 1 ms and a quarter of the time
    /// the fastest contact takes to cross an element (bounded).
    fn plan<L: Loads + ?Sized>(modes: &FeModes, h: f64, loads: &mut L) -> Result<usize> {
        let le = modes.beam.element_length();
        let (vmax, fastest) = fastest(loads, h);
        let hmax = if vmax > 0.0 {
            (0.25 * le / vmax).min(1.0e-3)
        } else if vmax == 0.0 {
            1.0e-3
        } else {
            f64::NAN
        };
        let work = modes.n_modes() * loads.count().max(1);
        bounded_substeps(h, hmax, work, || {
            format!(
                "contact {} moves at {vmax:e} m/s over elements of {le} m, {} mode(s), {} contact(s)",
                fastest + 1,
                modes.n_modes(),
                loads.count()
            )
        })
    }

    fn advance_piece<L: Loads + ?Sized>(
        &mut self,
        modes: &FeModes,
        q: &mut [f64],
        qd: &mut [f64],
        t0: f64,
        h: f64,
        loads: &mut L,
    ) {
        for f in self.fbuf.iter_mut() {
            *f = [0.0; NODES];
        }
        for j in 0..loads.count() {
            for (i, c) in GAUSS4_NODES.iter().enumerate() {
                let l = loads.load(j, t0 + c * h);
                if modes.beam.on_span(l.x) {
                    modes.values(l.x, &mut self.vbuf);
                    for (f, v) in self.fbuf.iter_mut().zip(&self.vbuf) {
                        f[i] += l.force * v;
                    }
                }
            }
        }
        let st = self.cache.get(h);
        for n in 0..q.len() {
            st[n].step(&mut q[n], &mut qd[n], &self.fbuf[n]);
        }
    }
}

/// Pushes onto `cuts` the times in (t0, t1) where the contact at `x(τ)` strictly crosses a node
/// of the beam (supports included).
fn node_crossings(
    beam: &FeBeam,
    x: &mut impl FnMut(f64) -> f64,
    t0: f64,
    t1: f64,
    cuts: &mut Vec<f64>,
) {
    let le = beam.element_length();
    let length = beam.params().length;
    let (xa, xb) = (x(t0), x(t1));
    let j0 = (xa.min(xb) / le).ceil().max(0.0) as i64;
    let j1 = (xa.max(xb) / le).floor().min(beam.elements() as f64) as i64;
    for j in j0..=j1 {
        let edge = if j as usize == beam.elements() {
            length
        } else {
            j as f64 * le
        };
        if (xa - edge) * (xb - edge) < 0.0 {
            cuts.push(find_crossing(x, t0, t1, edge));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::FeDamping;

    fn modes(n: usize, damping: FeDamping) -> FeModes {
        FeModes::new(
            &BridgeParams::default(),
            &FeOptions {
                elements: n,
                damping,
            },
        )
        .unwrap()
    }

    #[test]
    fn modal_damping_matches_the_damping_matrix() {
        let p = BridgeParams::default();
        let m = modes(10, FeDamping::MassProportional);
        assert!(m
            .damping_rates()
            .iter()
            .all(|r| (r - p.damping / p.mass_per_length).abs() < 1e-15));
        // Φᵀ C Φ is diagonal with the rates (Rayleigh damping too).
        let r = FeDamping::Rayleigh {
            zeta: [0.01, 0.02],
            freq_hz: [4.0, 40.0],
        };
        let m = modes(6, r);
        let nd = m.beam.n_dof();
        let mut cphi = vec![0.0; nd];
        for a in 0..4 {
            m.beam.damping().mul(&m.mode(a), &mut cphi);
            for b in 0..4 {
                let c: f64 = m.mode(b).iter().zip(&cphi).map(|(x, y)| x * y).sum();
                let e = if a == b { m.damping_rates()[a] } else { 0.0 };
                assert!(
                    (c - e).abs() < 1e-9 * m.damping_rates()[3],
                    "{a},{b}: {c} vs {e}"
                );
            }
        }
    }

    #[test]
    fn shapes_interpolate_the_modes_and_expansion_is_complete() {
        let m = modes(8, FeDamping::MassProportional);
        let n = m.n_modes();
        let mut sh = vec![[0.0; 4]; n];
        let mut v = vec![0.0; n];
        for x in [0.0, 3.3, 11.25, 29.99] {
            m.shapes(x, &mut sh);
            m.values(x, &mut v);
            for k in 0..n {
                assert!((sh[k][0] - v[k]).abs() < 1e-12);
            }
            // Slope by central differences (inside an element).
            let e = 1e-6;
            let mut vp = vec![0.0; n];
            let mut vm = vec![0.0; n];
            m.values(x + e, &mut vp);
            m.values((x - e).max(0.0), &mut vm);
            let dx = x + e - (x - e).max(0.0);
            for k in 0..3 {
                assert!((sh[k][1] - (vp[k] - vm[k]) / dx).abs() < 1e-5 * sh[k][1].abs().max(1e-3));
            }
        }
        // q = Φᵀ M d recovers any DOF vector.
        let nd = m.beam.n_dof();
        let d: Vec<f64> = (0..nd).map(|i| (i as f64).sin()).collect();
        let mut md = vec![0.0; nd];
        m.beam.mass().mul(&d, &mut md);
        let q: Vec<f64> = (0..n)
            .map(|k| m.mode(k).iter().zip(&md).map(|(a, b)| a * b).sum())
            .collect();
        let back = m.dofs(&q);
        for i in 0..nd {
            assert!((back[i] - d[i]).abs() < 1e-9);
        }
    }

    #[test]
    fn too_many_elements_for_the_modal_form_is_refused() {
        let e = FeModes::new(
            &BridgeParams::default(),
            &FeOptions {
                elements: MAX_MODAL_ELEMENTS + 1,
                ..Default::default()
            },
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("n_elements"), "{e}");
    }
}
