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
//!
//! A vehicle with a wheel has DOFs (u, z) and loads the beam through F = (M + m_w) g + k_h (z − Nᵀw)
//! while in contact ([`crate::wheel`]): the beam gets k_h N Nᵀ, bordered by −k_h N on z (no
//! damping and no convective term: the Hertz spring acts on w_c alone). Its 2×2 body block is
//! eliminated the same way (a rank-one symmetric update). In the air the wheel carries
//! (M + m_w) g and the beam nothing. The side of each wheel is kept and switched at its events
//! (the sign changes of the unclamped force); the first-order form uses max(0, ·).

use super::bordered;
use super::coupled::{
    check_contacts, event_times, force_contacts, vehicle_contacts, Bodies, Contact, LoadModel,
    Outputs,
};
use super::fe_beam::{ContactShape, FeBeam};
use super::moving_force::Motion;
use super::{BridgeParams, VehicleParams};
use vbi_core::{Error, Result};
use vbi_solvers::banded::{BandedCholesky, SymBanded};
use vbi_solvers::{Event, OdeProblem, SecondOrderProblem};

/// Factorizations kept per (a, b, c) combination.
const CACHE: usize = 8;

/// FE bridge + contacts (moving forces and sprung masses) + the motion of the first contact.
#[derive(Clone, Debug)]
pub struct FeCoupledSystem {
    pub beam: FeBeam,
    pub motion: Motion,
    contacts: Vec<Contact>,
    /// The body DOFs of the contacts.
    bodies: Bodies,
    /// Side of each wheel for the second-order form (in contact), switched at its events.
    in_contact: Vec<bool>,
    m_factor: BandedCholesky,
    cache: Vec<([u64; 3], BandedCholesky)>,
    scratch: bordered::Scratch,
}

impl FeCoupledSystem {
    /// One contact (the seed's case): `load` at x0 + v t.
    pub fn new(beam: FeBeam, load: LoadModel, motion: Motion) -> Result<Self> {
        Self::with_contacts(beam, motion, vec![Contact { offset: 0.0, load }])
    }

    /// Any number of contacts, contact j at x0 + v t − `contacts[j].offset`.
    pub fn with_contacts(beam: FeBeam, motion: Motion, contacts: Vec<Contact>) -> Result<Self> {
        motion.validate()?;
        let bodies = check_contacts(&contacts)?;
        let m_factor = beam.mass_factor()?;
        Ok(FeCoupledSystem {
            beam,
            motion,
            contacts,
            in_contact: vec![true; bodies.wheels.len()],
            bodies,
            m_factor,
            cache: Vec::new(),
            scratch: Default::default(),
        })
    }

    /// Moving forces: axle j at x0 + v t − d_j with load P_j, from (d_j, P_j) pairs.
    pub fn moving_forces(beam: FeBeam, motion: Motion, axles: &[(f64, f64)]) -> Result<Self> {
        Self::with_contacts(beam, motion, force_contacts(axles))
    }

    /// Sprung masses, one per axle: vehicle j at x0 + v t − d_j, from (d_j, vehicle) pairs.
    pub fn sprung_masses(
        beam: FeBeam,
        motion: Motion,
        vehicles: &[(f64, VehicleParams)],
        g: f64,
    ) -> Result<Self> {
        Self::with_contacts(beam, motion, vehicle_contacts(vehicles, g))
    }

    pub fn params(&self) -> &BridgeParams {
        self.beam.params()
    }

    /// The contacts, first (leading) one first.
    pub fn contacts(&self) -> &[Contact] {
        &self.contacts
    }

    /// Number of second-order DOFs: the beam's, then each vehicle's (u, and z with a wheel).
    pub fn n_dof(&self) -> usize {
        self.beam.n_dof() + self.bodies.dofs
    }

    /// The contacts that have a wheel (event i is a loss or a return of contact of wheel i).
    pub fn wheel_contacts(&self) -> &[usize] {
        &self.bodies.wheels
    }

    /// The DOF index of contact `j`'s vehicle (its u; z is the next one with a wheel).
    pub fn body_dof(&self, j: usize) -> usize {
        self.beam.n_dof() + self.bodies.first[j]
    }

    /// The vehicles' part of the second-order form ([`bordered`]).
    fn vehicles(&self) -> bordered::Vehicles<'_> {
        bordered::Vehicles {
            contacts: &self.contacts,
            bodies: &self.bodies,
            in_contact: &self.in_contact,
            n_beam: self.beam.n_dof(),
            speed: self.motion.speed,
        }
    }

    /// Position of contact `j` at time t.
    pub fn contact_x(&self, j: usize, t: f64) -> f64 {
        self.motion.x(t) - self.contacts[j].offset
    }

    fn shape(&self, j: usize, t: f64) -> ContactShape {
        self.beam.contact_shape(self.contact_x(j, t))
    }

    /// (w_c, ẇ_c) under a contact of shape `s`.
    fn contact_kinematics(&self, s: &ContactShape, d: &[f64], dd: &[f64]) -> (f64, f64) {
        (s.dot(d), s.dot(dd) + s.dot_slope(d) * self.motion.speed)
    }

    /// Force of contact `j` on the beam for DOFs `d` and rates `dd` at t (before the on-span
    /// test).
    pub fn contact_force_of(&self, j: usize, t: f64, d: &[f64], dd: &[f64]) -> f64 {
        match &self.contacts[j].load {
            LoadModel::Force { p } => *p,
            LoadModel::Oscillator { vehicle, g } => {
                let b = self.body_dof(j);
                let (w, wd) = self.contact_kinematics(&self.shape(j, t), d, dd);
                if vehicle.has_wheel() {
                    vehicle.wheel_force(*g, d[b + 1], w).0
                } else {
                    vehicle.contact_force(*g, d[b], dd[b], w, wd)
                }
            }
        }
    }

    /// Force of the first contact (see [`FeCoupledSystem::contact_force_of`]).
    pub fn contact_force(&self, t: f64, d: &[f64], dd: &[f64]) -> f64 {
        self.contact_force_of(0, t, d, dd)
    }

    /// Accelerations of all DOFs from the state (first-order form).
    fn accelerations(&self, t: f64, d: &[f64], dd: &[f64], acc: &mut [f64]) {
        let nb = self.beam.n_dof();
        acc[..nb].fill(0.0);
        for j in 0..self.contacts.len() {
            let f = self.contact_force_of(j, t, d, dd);
            self.shape(j, t).add_to(f, &mut acc[..nb]);
            if let LoadModel::Oscillator { vehicle, g } = &self.contacts[j].load {
                let b = self.body_dof(j);
                if vehicle.has_wheel() {
                    let state = [d[b], dd[b], d[b + 1], dd[b + 1]];
                    (acc[b], acc[b + 1]) = vehicle.wheel_accelerations(*g, state, f);
                } else {
                    acc[b] = (vehicle.mass * g - f) / vehicle.mass;
                }
            }
        }
        let a = &mut acc[..nb];
        self.beam.damping().mul_add(-1.0, &dd[..nb], a);
        self.beam.stiffness().mul_add(-1.0, &d[..nb], a);
        self.m_factor.solve_in_place(a);
    }

    /// Derived outputs from a first-order state y = [d, ḋ].
    pub fn outputs(&self, t: f64, y: &[f64]) -> Outputs {
        let nd = self.n_dof();
        let mut acc = vec![0.0; nd];
        self.accelerations(t, &y[..nd], &y[nd..], &mut acc);
        self.outputs_with(t, &y[..nd], &y[nd..], &acc)
    }

    /// Derived outputs from DOFs, rates and accelerations; the contact columns (`u`, `force`,
    /// `x`, `w_contact`) are those of the first contact (`u` of the first sprung mass).
    pub fn outputs_with(&self, t: f64, d: &[f64], dd: &[f64], acc: &[f64]) -> Outputs {
        let nb = self.beam.n_dof();
        let x = self.contact_x(0, t);
        let on = self.beam.on_span(x);
        let mid = self.params().length / 2.0;
        let s = self.beam.contact_shape(x);
        Outputs {
            t,
            w_mid: self.beam.deflection(&d[..nb], mid),
            a_mid: self.beam.deflection(&acc[..nb], mid),
            u: if self.bodies.dofs > 0 { d[nb] } else { 0.0 },
            z: self
                .bodies
                .wheels
                .first()
                .map_or(0.0, |&j| d[self.body_dof(j) + 1]),
            force: if on || is_body(&self.contacts[0].load) {
                self.contact_force(t, d, dd)
            } else {
                0.0
            },
            x,
            w_contact: s.dot(&d[..nb]),
        }
    }

    /// Times where a contact enters or leaves the span.
    pub fn event_times(&self) -> Vec<f64> {
        event_times(&self.motion, &self.contacts, &[0.0, self.params().length])
    }

    /// Entry/exit plus the times a contact passes an inner node (the curvature of the shape
    /// functions jumps there, so the first-order right-hand side has a kink).
    fn node_times(&self) -> Vec<f64> {
        let points: Vec<f64> = std::iter::once(0.0)
            .chain(self.beam.inner_nodes())
            .chain(std::iter::once(self.params().length))
            .collect();
        event_times(&self.motion, &self.contacts, &points)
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

    /// The unclamped contact force of each wheel into `g` (see [`crate::wheel`]).
    fn wheel_events(&self, t: f64, d: &[f64], g: &mut [f64]) {
        for (i, &j) in self.bodies.wheels.iter().enumerate() {
            let LoadModel::Oscillator { vehicle, g: grav } = &self.contacts[j].load else {
                continue;
            };
            let w = self.shape(j, t).dot(d);
            g[i] = vehicle.unclamped_wheel_force(*grav, d[self.body_dof(j) + 1], w);
        }
    }
}

fn is_body(load: &LoadModel) -> bool {
    matches!(load, LoadModel::Oscillator { .. })
}

impl SecondOrderProblem for FeCoupledSystem {
    fn dim(&self) -> usize {
        self.n_dof()
    }
    fn mass_mul(&self, _t: f64, x: &[f64], out: &mut [f64]) {
        let nb = self.beam.n_dof();
        self.beam.mass().mul(&x[..nb], &mut out[..nb]);
        self.vehicles().mass_mul(x, out);
    }
    fn damping_mul(&self, t: f64, x: &[f64], out: &mut [f64]) {
        let nb = self.beam.n_dof();
        self.beam.damping().mul(&x[..nb], &mut out[..nb]);
        self.vehicles().damping_mul(|j| self.shape(j, t), x, out);
    }
    fn stiffness_mul(&self, t: f64, x: &[f64], out: &mut [f64]) {
        let nb = self.beam.n_dof();
        self.beam.stiffness().mul(&x[..nb], &mut out[..nb]);
        self.vehicles().stiffness_mul(|j| self.shape(j, t), x, out);
    }
    fn load(&self, t: f64, out: &mut [f64]) {
        self.vehicles().load(|j| self.shape(j, t), out);
    }
    /// Solves (a M + b C + c K) x = rhs: the banded beam part A from the cached factor, each
    /// vehicle's body DOFs eliminated and the contacts by a Woodbury update ([`bordered::solve`]).
    fn solve_combination(
        &mut self,
        t: f64,
        a: f64,
        b: f64,
        c: f64,
        rhs: &[f64],
        x: &mut [f64],
    ) -> Result<()> {
        let fi = self.factor(a, b, c)?;
        let mut work = std::mem::take(&mut self.scratch);
        let fac = &self.cache[fi].1;
        let shape = |j| self.shape(j, t);
        let r = bordered::solve(
            &self.vehicles(),
            fac,
            shape,
            t,
            (a, b, c),
            rhs,
            x,
            &mut work,
        );
        self.scratch = work;
        r
    }
    fn breakpoints(&self) -> Vec<f64> {
        self.event_times()
    }
    fn n_events(&self) -> usize {
        self.bodies.wheels.len()
    }
    fn events(&self, t: f64, u: &[f64], _v: &[f64], g: &mut [f64]) {
        self.wheel_events(t, u, g)
    }
    fn handle_event(&mut self, e: &Event) {
        self.in_contact[e.index] = e.rising;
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
    fn n_events(&self) -> usize {
        self.bodies.wheels.len()
    }
    fn events(&self, t: f64, y: &[f64], g: &mut [f64]) {
        self.wheel_events(t, &y[..self.n_dof()], g)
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
    fn several_sprung_masses_are_solved_as_the_dense_effective_system() {
        // Three vehicles (one entering, one on a node, one leaving) and a moving force: the
        // Woodbury update of the banded factor against a dense LU of a M + b C + c K.
        let beam = FeBeam::new(
            &BridgeParams::default(),
            &FeOptions {
                elements: 6,
                ..Default::default()
            },
        )
        .unwrap();
        let v = VehicleParams::default();
        let soft = VehicleParams {
            stiffness: 0.4 * v.stiffness,
            ..v.clone()
        };
        let mut contacts =
            crate::coupled::vehicle_contacts(&[(0.0, v.clone()), (10.0, soft), (25.0, v)], 9.81);
        contacts.insert(
            1,
            Contact {
                offset: 4.0,
                load: LoadModel::Force { p: 1e5 },
            },
        );
        let motion = Motion {
            speed: 160.0 / 3.6,
            x0: 0.0,
        };
        let mut sys = FeCoupledSystem::with_contacts(beam, motion, contacts).unwrap();
        let n = sys.n_dof();
        assert_eq!(n, sys.beam.n_dof() + 3);
        for x in [2.0, 15.0, 27.0, 35.0, 56.0] {
            let t = x / sys.motion.speed;
            for (a, b, c) in [(1.0, 0.0, 0.0), (1e6, 1e3, 1.0)] {
                let rhs: Vec<f64> = (0..n).map(|i| (i as f64 * 0.7).sin() * 1e4).collect();
                let mut x_w = vec![0.0; n];
                sys.solve_combination(t, a, b, c, &rhs, &mut x_w).unwrap();
                let x_lu = dense(&sys, t, a, b, c)
                    .lu()
                    .solve(&DVector::from_column_slice(&rhs))
                    .unwrap();
                let scale = x_lu.amax();
                for i in 0..n {
                    assert!(
                        (x_w[i] - x_lu[i]).abs() < 1e-9 * scale,
                        "x {x} ({a},{b},{c}) dof {i}"
                    );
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
