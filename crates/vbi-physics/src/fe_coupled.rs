//! The monolithic coupled system with the FE bridge: beam + sprung mass (or moving force), as a
//! [`SecondOrderProblem`] for Newmark-β and as a first-order [`OdeProblem`] (RK4/RK45, with M⁻¹
//! applied through the constant banded factor of M).
//!
//! DOFs are d = [beam DOFs (2N), u] (u only for the oscillator). With the contact's shape vector N
//! and slope vector N' (so w_c = Nᵀw, ẇ_c = Nᵀẇ + v N'ᵀw), the force F = M g + c_v(u̇ − ẇ_c) + k(u − w_c)
//! gives
//!
//! ```text
//! M_b ẅ + (C_b + c_v N Nᵀ) ẇ + (K_b + k N Nᵀ + c_v v N N'ᵀ) w − c_v N u̇ − k N u = N M g
//! M ü + c_v u̇ + k u − c_v Nᵀ ẇ − (k Nᵀ + c_v v N'ᵀ) w = 0
//! ```
//!
//! The effective matrix a M + b C + c K is then the constant banded bridge part A plus a rank-one
//! contact term, bordered by the body DOF: it is solved with the cached factor of A, a Schur
//! complement on the body DOF and a Sherman–Morrison update (two banded solves per step, no
//! refactoring). The convective term makes the system non-symmetric; the update does not care.

use super::coupled::{LoadModel, Outputs};
use super::fe_beam::{ContactShape, FeBeam};
use super::moving_force::Motion;
use super::BridgeParams;
use vbi_core::{Error, Result};
use vbi_solvers::banded::{BandedCholesky, SymBanded};
use vbi_solvers::{OdeProblem, SecondOrderProblem};

/// Factorizations kept per (a, b, c) combination.
const CACHE: usize = 8;

/// FE bridge + load model + motion.
#[derive(Clone, Debug)]
pub struct FeCoupledSystem {
    pub beam: FeBeam,
    pub load: LoadModel,
    pub motion: Motion,
    m_factor: BandedCholesky,
    cache: Vec<([u64; 3], BandedCholesky)>,
}

impl FeCoupledSystem {
    pub fn new(beam: FeBeam, load: LoadModel, motion: Motion) -> Result<Self> {
        motion.validate()?;
        if let LoadModel::Oscillator { vehicle, g } = &load {
            vehicle.validate("vehicle.")?;
            vbi_core::check_positive("g", *g)?;
        }
        let m_factor = beam.mass_factor()?;
        Ok(FeCoupledSystem {
            beam,
            load,
            motion,
            m_factor,
            cache: Vec::new(),
        })
    }

    pub fn params(&self) -> &BridgeParams {
        self.beam.params()
    }

    fn has_body(&self) -> bool {
        matches!(self.load, LoadModel::Oscillator { .. })
    }

    /// Number of second-order DOFs.
    pub fn n_dof(&self) -> usize {
        self.beam.n_dof() + usize::from(self.has_body())
    }

    fn shape(&self, t: f64) -> ContactShape {
        self.beam.contact_shape(self.motion.x(t))
    }

    /// (w_c, ẇ_c) under the contact at t.
    fn contact_kinematics(&self, s: &ContactShape, d: &[f64], dd: &[f64]) -> (f64, f64) {
        (s.dot(d), s.dot(dd) + s.dot_slope(d) * self.motion.speed)
    }

    /// Force on the beam for DOFs `d` and rates `dd` at t (before the on-span test).
    pub fn contact_force(&self, t: f64, d: &[f64], dd: &[f64]) -> f64 {
        match &self.load {
            LoadModel::Force { p } => *p,
            LoadModel::Oscillator { vehicle, g } => {
                let nb = self.beam.n_dof();
                let (w, wd) = self.contact_kinematics(&self.shape(t), d, dd);
                vehicle.contact_force(*g, d[nb], dd[nb], w, wd)
            }
        }
    }

    /// Accelerations of all DOFs from the state (first-order form).
    fn accelerations(&self, t: f64, d: &[f64], dd: &[f64], acc: &mut [f64]) {
        let nb = self.beam.n_dof();
        let s = self.shape(t);
        let f = self.contact_force(t, d, dd);
        let a = &mut acc[..nb];
        a.fill(0.0);
        s.add_to(f, a);
        self.beam.damping().mul_add(-1.0, &dd[..nb], a);
        self.beam.stiffness().mul_add(-1.0, &d[..nb], a);
        self.m_factor.solve_in_place(a);
        if let LoadModel::Oscillator { vehicle, g } = &self.load {
            acc[nb] = (vehicle.mass * g - f) / vehicle.mass;
        }
    }

    /// Derived outputs from a first-order state y = [d, ḋ].
    pub fn outputs(&self, t: f64, y: &[f64]) -> Outputs {
        let nd = self.n_dof();
        let mut acc = vec![0.0; nd];
        self.accelerations(t, &y[..nd], &y[nd..], &mut acc);
        self.outputs_with(t, &y[..nd], &y[nd..], &acc)
    }

    /// Derived outputs from DOFs, rates and accelerations.
    pub fn outputs_with(&self, t: f64, d: &[f64], dd: &[f64], acc: &[f64]) -> Outputs {
        let nb = self.beam.n_dof();
        let x = self.motion.x(t);
        let on = self.beam.on_span(x);
        let mid = self.params().length / 2.0;
        let s = self.beam.contact_shape(x);
        Outputs {
            t,
            w_mid: self.beam.deflection(&d[..nb], mid),
            a_mid: self.beam.deflection(&acc[..nb], mid),
            u: if self.has_body() { d[nb] } else { 0.0 },
            force: if on || self.has_body() {
                self.contact_force(t, d, dd)
            } else {
                0.0
            },
            x,
            w_contact: s.dot(&d[..nb]),
        }
    }

    /// Times where the contact enters or leaves the span.
    pub fn event_times(&self) -> Vec<f64> {
        self.motion.span_events(self.params().length)
    }

    /// Entry/exit plus the times the contact passes the inner nodes (the curvature of the shape
    /// functions jumps there, so the first-order right-hand side has a kink).
    fn node_times(&self) -> Vec<f64> {
        let mut t = self.event_times();
        t.extend(
            self.beam
                .inner_nodes()
                .filter_map(|x| self.motion.time_at(x))
                .filter(|t| *t > 0.0),
        );
        t
    }

    /// Largest stable step of classic RK4 on this system (about 2.78/ω_max).
    pub fn rk4_stable_step(&self) -> Result<f64> {
        Ok(2.7 / self.beam.omega_max_estimate()?)
    }

    fn factor(&mut self, a: f64, b: f64, c: f64) -> Result<usize> {
        let key = [a.to_bits(), b.to_bits(), c.to_bits()];
        if let Some(i) = self.cache.iter().position(|(k, _)| *k == key) {
            return Ok(i);
        }
        let eff = SymBanded::combine(
            a,
            self.beam.mass(),
            b,
            self.beam.damping(),
            c,
            self.beam.stiffness(),
        )?;
        let f = eff.cholesky().map_err(|e| {
            Error::Solver(format!(
                "effective matrix ({a:e} M + {b:e} C + {c:e} K): {e}"
            ))
        })?;
        if self.cache.len() >= CACHE {
            self.cache.remove(0);
        }
        self.cache.push((key, f));
        Ok(self.cache.len() - 1)
    }
}

impl SecondOrderProblem for FeCoupledSystem {
    fn dim(&self) -> usize {
        self.n_dof()
    }
    fn mass_mul(&self, _t: f64, x: &[f64], out: &mut [f64]) {
        let nb = self.beam.n_dof();
        self.beam.mass().mul(&x[..nb], &mut out[..nb]);
        if let LoadModel::Oscillator { vehicle, .. } = &self.load {
            out[nb] = vehicle.mass * x[nb];
        }
    }
    fn damping_mul(&self, t: f64, x: &[f64], out: &mut [f64]) {
        let nb = self.beam.n_dof();
        self.beam.damping().mul(&x[..nb], &mut out[..nb]);
        if let LoadModel::Oscillator { vehicle, .. } = &self.load {
            let s = self.shape(t);
            let cv = vehicle.damping;
            let nx = s.dot(&x[..nb]);
            s.add_to(cv * (nx - x[nb]), &mut out[..nb]);
            out[nb] = cv * (x[nb] - nx);
        }
    }
    fn stiffness_mul(&self, t: f64, x: &[f64], out: &mut [f64]) {
        let nb = self.beam.n_dof();
        self.beam.stiffness().mul(&x[..nb], &mut out[..nb]);
        if let LoadModel::Oscillator { vehicle, .. } = &self.load {
            let s = self.shape(t);
            let (kv, cv, v) = (vehicle.stiffness, vehicle.damping, self.motion.speed);
            let coupling = kv * s.dot(&x[..nb]) + cv * v * s.dot_slope(&x[..nb]);
            s.add_to(coupling - kv * x[nb], &mut out[..nb]);
            out[nb] = kv * x[nb] - coupling;
        }
    }
    fn load(&self, t: f64, out: &mut [f64]) {
        let nb = self.beam.n_dof();
        out.fill(0.0);
        let s = self.shape(t);
        match &self.load {
            LoadModel::Force { p } => s.add_to(*p, &mut out[..nb]),
            LoadModel::Oscillator { vehicle, g } => s.add_to(vehicle.mass * g, &mut out[..nb]),
        }
    }
    fn solve_combination(
        &mut self,
        t: f64,
        a: f64,
        b: f64,
        c: f64,
        rhs: &[f64],
        x: &mut [f64],
    ) -> Result<()> {
        let nb = self.beam.n_dof();
        let fi = self.factor(a, b, c)?;
        let LoadModel::Oscillator { vehicle, .. } = &self.load else {
            x.copy_from_slice(rhs);
            self.cache[fi].1.solve_in_place(x);
            return Ok(());
        };
        let s = self.shape(t);
        let (mv, cv, kv, v) = (
            vehicle.mass,
            vehicle.damping,
            vehicle.stiffness,
            self.motion.speed,
        );
        // [[A + N gᵀ, −σ N], [−gᵀ, d]] [x; y] = [f; h], g = σ N + ρ N'.
        let sigma = b * cv + c * kv;
        let rho = c * cv * v;
        let d = a * mv + sigma;
        if d == 0.0 || !d.is_finite() {
            return Err(Error::Solver(format!(
                "singular body row of the effective matrix at t = {t}"
            )));
        }
        let h = rhs[nb];
        let kappa = a * mv / d;
        let g_dot = |z: &[f64]| sigma * s.dot(z) + rho * s.dot_slope(z);
        // (A + κ N gᵀ) x = f + (σ h / d) N, by Sherman–Morrison with z = A⁻¹ N.
        let fac = &self.cache[fi].1;
        let xb = &mut x[..nb];
        xb.copy_from_slice(&rhs[..nb]);
        s.add_to(sigma * h / d, xb);
        fac.solve_in_place(xb);
        if s.len > 0 && kappa != 0.0 {
            let mut z = vec![0.0; nb];
            s.add_to(1.0, &mut z);
            fac.solve_in_place(&mut z);
            let den = 1.0 + kappa * g_dot(&z);
            if !den.is_finite() || den.abs() <= 1e-14 {
                return Err(Error::Solver(format!(
                    "singular contact update of the effective matrix at t = {t}"
                )));
            }
            let coef = kappa * g_dot(xb) / den;
            xb.iter_mut().zip(&z).for_each(|(xi, zi)| *xi -= coef * zi);
        }
        x[nb] = (h + g_dot(&x[..nb])) / d;
        Ok(())
    }
    fn breakpoints(&self) -> Vec<f64> {
        self.event_times()
    }
}

/// First-order form y = [d, ḋ] for RK4/RK45.
impl OdeProblem for FeCoupledSystem {
    fn dim(&self) -> usize {
        2 * self.n_dof()
    }
    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) {
        let nd = self.n_dof();
        dy[..nd].copy_from_slice(&y[nd..]);
        let (d, dd) = y.split_at(nd);
        self.accelerations(t, d, dd, &mut dy[nd..]);
    }
    fn breakpoints(&self) -> Vec<f64> {
        self.node_times()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{FeOptions, VehicleParams};
    use nalgebra::{DMatrix, DVector};

    /// The seed's case at 160 km/h on an FE beam of `elements` elements.
    fn system(force: bool, elements: usize) -> FeCoupledSystem {
        let opts = FeOptions {
            elements,
            ..Default::default()
        };
        let beam = FeBeam::new(&BridgeParams::default(), &opts).unwrap();
        let vehicle = VehicleParams::default();
        let load = if force {
            LoadModel::Force {
                p: vehicle.mass * 9.81,
            }
        } else {
            LoadModel::Oscillator { vehicle, g: 9.81 }
        };
        let motion = Motion {
            speed: 160.0 / 3.6,
            x0: 0.0,
        };
        FeCoupledSystem::new(beam, load, motion).unwrap()
    }

    /// Dense a M + b C + c K at t, column by column from the products.
    fn dense(sys: &FeCoupledSystem, t: f64, a: f64, b: f64, c: f64) -> DMatrix<f64> {
        let n = sys.n_dof();
        let mut m = DMatrix::zeros(n, n);
        let (mut e, mut o1, mut o2, mut o3) =
            (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        for j in 0..n {
            e.fill(0.0);
            e[j] = 1.0;
            sys.mass_mul(t, &e, &mut o1);
            sys.damping_mul(t, &e, &mut o2);
            sys.stiffness_mul(t, &e, &mut o3);
            for i in 0..n {
                m[(i, j)] = a * o1[i] + b * o2[i] + c * o3[i];
            }
        }
        m
    }

    #[test]
    fn bordered_update_solves_the_coupled_effective_system() {
        for force in [false, true] {
            let mut sys = system(force, 6);
            let n = sys.n_dof();
            let v = sys.motion.speed;
            // On an element, on a node, at the supports and off the span.
            for x in [0.0, 7.3, 15.0, 29.9, 30.0, 31.0] {
                let t = x / v;
                for (a, b, c) in [(1.0, 0.0, 0.0), (1e6, 1e3, 1.0), (2.5e5, 5e2, 1.0)] {
                    let rhs: Vec<f64> = (0..n).map(|i| (i as f64 * 1.3).cos() * 1e4).collect();
                    let mut x_sm = vec![0.0; n];
                    sys.solve_combination(t, a, b, c, &rhs, &mut x_sm).unwrap();
                    let eff = dense(&sys, t, a, b, c);
                    let x_lu = eff.lu().solve(&DVector::from_column_slice(&rhs)).unwrap();
                    let scale = x_lu.amax();
                    for i in 0..n {
                        assert!(
                            (x_sm[i] - x_lu[i]).abs() < 1e-9 * scale,
                            "force={force} x={x} ({a},{b},{c}) dof {i}: {} vs {}",
                            x_sm[i],
                            x_lu[i]
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn coupling_is_non_symmetric_and_first_order_form_agrees() {
        let mut sys = system(false, 6);
        let n = sys.n_dof();
        let t = 11.0 / sys.motion.speed;
        let k = dense(&sys, t, 0.0, 0.0, 1.0);
        assert!((&k - k.transpose()).amax() > 1.0, "convective term missing");
        // ÿ from the first-order form equals M⁻¹ (P − C ẏ − K y).
        let d: Vec<f64> = (0..n).map(|i| 1e-3 * (i as f64).sin()).collect();
        let dd: Vec<f64> = (0..n).map(|i| 1e-2 * (i as f64 * 0.5).cos()).collect();
        let mut y = d.clone();
        y.extend(&dd);
        let mut dy = vec![0.0; 2 * n];
        OdeProblem::rhs(&sys, t, &y, &mut dy);
        let (mut p, mut cv, mut ku) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        sys.load(t, &mut p);
        sys.damping_mul(t, &dd, &mut cv);
        sys.stiffness_mul(t, &d, &mut ku);
        let r: Vec<f64> = (0..n).map(|i| p[i] - cv[i] - ku[i]).collect();
        let mut acc = vec![0.0; n];
        sys.solve_combination(t, 1.0, 0.0, 0.0, &r, &mut acc)
            .unwrap();
        for i in 0..n {
            assert!(
                (acc[i] - dy[n + i]).abs() < 1e-9 * (1.0 + acc[i].abs()),
                "dof {i}"
            );
        }
    }
}
