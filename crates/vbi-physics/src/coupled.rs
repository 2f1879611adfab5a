//! The monolithic coupled system: modal bridge + sprung mass (seed eq. 6 for N modes, eq. 10 after
//! the vehicle has left) or bridge + moving force, as a first-order [`OdeProblem`] (for RK4/RK45)
//! and as a structured [`SecondOrderProblem`] (for Newmark-β: the diagonal modal part, each
//! vehicle's body rows eliminated and its contact a rank-one update, O(N k) per step for N modes
//! and k contacts on the span, see [`crate::bordered`]). The dense assembly of the same matrices
//! ([`DenseSecondOrder`], through [`vbi_solvers::newmark::Dense`]) is kept as the reference the
//! tests check the structured solve against.
//!
//! DOFs are d = [q_1 … q_N, u] (u only for the oscillator; u, z for a vehicle with a wheel); the
//! first-order state is y = [d, ḋ].
//!
//! A wheel's contact is unilateral (F = max(0, (M + m_w) g + k_h (z − w_c)), [`crate::wheel`]):
//! each wheel has an event function, the unclamped force, whose sign changes are lift-offs and
//! touch-downs. The first-order form uses the max(0, ·) force (continuous, with a kink that the
//! integrators land on); the second-order form keeps the side of each wheel and assembles the
//! matrices of that side (switched by [`SecondOrderProblem::handle_event`]).

use nalgebra::{DMatrix, DVector};
use std::cell::RefCell;
use std::f64::consts::PI;

use super::bordered::{self, Diagonal, ModalShape};
use super::bridge::{ModalBridge, PointLoad};
use super::moving_force::Motion;
use super::vehicle::VehicleParams;
use vbi_core::{Error, Result};
use vbi_solvers::newmark::DenseSecondOrder;
use vbi_solvers::{Event, OdeProblem, SecondOrderProblem};

/// What crosses the bridge.
#[derive(Clone, Debug, PartialEq)]
pub enum LoadModel {
    /// Sprung-mass oscillator with gravity g.
    Oscillator { vehicle: VehicleParams, g: f64 },
    /// Concentrated force of amplitude P (N).
    Force { p: f64 },
}

/// Quantities derived from a state, as written to CSV.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Outputs {
    pub t: f64,
    /// Midspan deflection (m, downward).
    pub w_mid: f64,
    /// Midspan acceleration (m/s²).
    pub a_mid: f64,
    /// Vehicle body displacement from static equilibrium (m); 0 for the moving force.
    pub u: f64,
    /// Contact force on the beam (N); zero contribution while off the span.
    pub force: f64,
    /// Contact position (m).
    pub x: f64,
    /// Beam deflection under the contact (m).
    pub w_contact: f64,
    /// Wheel displacement from static equilibrium (m) of the first vehicle with a wheel; 0 when
    /// there is none.
    pub z: f64,
}

/// One contact of a monolithic system: what crosses the bridge there, `offset` (m, ≥ 0) behind
/// the first contact (an axle j of a train at x0 + v t − d_j).
#[derive(Clone, Debug, PartialEq)]
pub struct Contact {
    pub offset: f64,
    pub load: LoadModel,
}

/// Most contacts a monolithic system accepts.
pub const MAX_CONTACTS: usize = 10_000;

/// Where the vehicles' DOFs are among the body DOFs of a monolithic system.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Bodies {
    /// For each contact, the index of its vehicle's first DOF (u; z follows) among the body DOFs
    /// (unused for a force).
    pub first: Vec<usize>,
    /// Number of body DOFs (one per sprung mass, two per vehicle with a wheel).
    pub dofs: usize,
    /// The contacts with a wheel, in order: event i is the contact of wheel i.
    pub wheels: Vec<usize>,
}

/// Checks the contacts of a monolithic system (names the field: `vehicle.k`, `P` for one
/// contact, `contacts[j].vehicle.k`, `contacts[j].P`, `contacts[j].offset` for several) and lays
/// out their body DOFs.
pub(crate) fn check_contacts(contacts: &[Contact]) -> Result<Bodies> {
    if contacts.is_empty() || contacts.len() > MAX_CONTACTS {
        return Err(Error::param(
            "contacts",
            format!(
                "must be 1..={MAX_CONTACTS} contacts, got {}",
                contacts.len()
            ),
        ));
    }
    let one = contacts.len() == 1;
    let name = |j: usize, f: &str| {
        if one {
            f.to_string()
        } else {
            format!("contacts[{j}].{f}")
        }
    };
    let mut b = Bodies {
        first: Vec::with_capacity(contacts.len()),
        dofs: 0,
        wheels: Vec::new(),
    };
    for (j, c) in contacts.iter().enumerate() {
        vbi_core::check_non_negative(&name(j, "offset"), c.offset)?;
        b.first.push(b.dofs);
        match &c.load {
            LoadModel::Oscillator { vehicle, g } => {
                vehicle.validate(&name(j, "vehicle."))?;
                vbi_core::check_positive("g", *g)?;
                if vehicle.has_wheel() {
                    b.wheels.push(j);
                    b.dofs += 2;
                } else {
                    b.dofs += 1;
                }
            }
            LoadModel::Force { p } => vbi_core::check_finite(&name(j, "P"), *p)?,
        }
    }
    Ok(b)
}

/// The body rows of a vehicle with a wheel in M, C and K: (u, z) with the suspension between
/// them, the Hertz spring k_h on z while in contact (`contact`), none in the air.
pub(crate) fn wheel_blocks(v: &VehicleParams, contact: bool) -> [[[f64; 2]; 2]; 3] {
    let (c, k) = (v.damping, v.stiffness);
    let kh = if contact { v.contact_stiffness } else { 0.0 };
    [
        [[v.mass, 0.0], [0.0, v.wheel_mass]],
        [[c, -c], [-c, c]],
        [[k, -k], [-k, k + kh]],
    ]
}

/// Bridge + contacts (moving forces and sprung masses) + the motion of the first contact.
#[derive(Clone, Debug)]
pub struct CoupledSystem {
    pub bridge: ModalBridge,
    pub motion: Motion,
    contacts: Vec<Contact>,
    /// The body DOFs of the contacts.
    bodies: Bodies,
    /// Side of each wheel for the second-order form (in contact), switched at its events.
    in_contact: Vec<bool>,
    mid_shape: Vec<f64>,
    /// The contact vectors of every contact at the last time the second-order form asked for them.
    shapes: RefCell<ShapeCache>,
    /// The inverse diagonal of a M + b C + c K of the modes, per (a, b, c) (the last few).
    diagonals: Vec<([u64; 3], Diagonal)>,
    scratch: bordered::Scratch,
}

/// [`ModalShape`]s of all contacts at time `t` (buffers reused from step to step).
#[derive(Clone, Debug, Default)]
struct ShapeCache {
    t: Option<u64>,
    shapes: Vec<ModalShape>,
}

impl CoupledSystem {
    /// One contact (the seed's case): `load` at x0 + v t.
    pub fn new(bridge: ModalBridge, load: LoadModel, motion: Motion) -> Result<Self> {
        Self::with_contacts(bridge, motion, vec![Contact { offset: 0.0, load }])
    }

    /// Any number of contacts, contact j at x0 + v t − `contacts[j].offset`.
    pub fn with_contacts(
        bridge: ModalBridge,
        motion: Motion,
        contacts: Vec<Contact>,
    ) -> Result<Self> {
        motion.validate()?;
        let bodies = check_contacts(&contacts)?;
        let mid_shape = (1..=bridge.n_modes())
            .map(|n| (n as f64 * PI / 2.0).sin())
            .collect();
        Ok(CoupledSystem {
            bridge,
            motion,
            contacts,
            in_contact: vec![true; bodies.wheels.len()],
            bodies,
            mid_shape,
            shapes: RefCell::default(),
            diagonals: Vec::new(),
            scratch: Default::default(),
        })
    }

    /// Moving forces: axle j at x0 + v t − d_j with load P_j, from (d_j, P_j) pairs.
    pub fn moving_forces(
        bridge: ModalBridge,
        motion: Motion,
        axles: &[(f64, f64)],
    ) -> Result<Self> {
        Self::with_contacts(bridge, motion, force_contacts(axles))
    }

    /// Sprung masses, one per axle: vehicle j at x0 + v t − d_j, from (d_j, vehicle) pairs.
    pub fn sprung_masses(
        bridge: ModalBridge,
        motion: Motion,
        vehicles: &[(f64, VehicleParams)],
        g: f64,
    ) -> Result<Self> {
        Self::with_contacts(bridge, motion, vehicle_contacts(vehicles, g))
    }

    /// The contacts, first (leading) one first.
    pub fn contacts(&self) -> &[Contact] {
        &self.contacts
    }

    /// Number of second-order DOFs: N modes, then each vehicle's (u, and z with a wheel).
    pub fn n_dof(&self) -> usize {
        self.bridge.n_modes() + self.bodies.dofs
    }

    /// Number of sprung masses.
    pub fn n_bodies(&self) -> usize {
        self.contacts
            .iter()
            .filter(|c| matches!(c.load, LoadModel::Oscillator { .. }))
            .count()
    }

    /// The contacts that have a wheel (event i is a loss or a return of contact of wheel i).
    pub fn wheel_contacts(&self) -> &[usize] {
        &self.bodies.wheels
    }

    /// The DOF index of contact `j`'s vehicle (its u; z is the next one with a wheel).
    pub fn body_dof(&self, j: usize) -> usize {
        self.bridge.n_modes() + self.bodies.first[j]
    }

    /// Position of contact `j` at time t.
    pub fn contact_x(&self, j: usize, t: f64) -> f64 {
        self.motion.x(t) - self.contacts[j].offset
    }

    /// Force of contact `j` on the beam for DOFs `d` and rates `dd` at time t (before the
    /// on-span test).
    pub fn contact_force_of(&self, j: usize, t: f64, d: &[f64], dd: &[f64]) -> f64 {
        let n = self.bridge.n_modes();
        match &self.contacts[j].load {
            LoadModel::Force { p } => *p,
            LoadModel::Oscillator { vehicle, g } => {
                let b = n + self.bodies.first[j];
                let (w, wd) = self.bridge.contact_kinematics(
                    &d[..n],
                    &dd[..n],
                    self.contact_x(j, t),
                    self.motion.speed,
                );
                if vehicle.has_wheel() {
                    vehicle.wheel_force(*g, d[b + 1], w).0
                } else {
                    vehicle.contact_force(*g, d[b], dd[b], w, wd)
                }
            }
        }
    }

    /// Force of the first contact (see [`CoupledSystem::contact_force_of`]).
    pub fn contact_force(&self, t: f64, d: &[f64], dd: &[f64]) -> f64 {
        self.contact_force_of(0, t, d, dd)
    }

    /// Accelerations of all DOFs (bridge modes, then bodies).
    pub fn accelerations(&self, t: f64, d: &[f64], dd: &[f64], acc: &mut [f64]) {
        let n = self.bridge.n_modes();
        self.bridge
            .modal_accelerations(&d[..n], &dd[..n], &[], &mut acc[..n]);
        for j in 0..self.contacts.len() {
            let f = self.contact_force_of(j, t, d, dd);
            let x = self.contact_x(j, t);
            self.bridge
                .add_modal_load(PointLoad { x, force: f }, &mut acc[..n]);
            if let LoadModel::Oscillator { vehicle, g } = &self.contacts[j].load {
                let b = n + self.bodies.first[j];
                if vehicle.has_wheel() {
                    let state = [d[b], dd[b], d[b + 1], dd[b + 1]];
                    (acc[b], acc[b + 1]) = vehicle.wheel_accelerations(*g, state, f);
                } else {
                    acc[b] = (vehicle.mass * g - f) / vehicle.mass;
                }
            }
        }
    }

    /// The unclamped contact force of each wheel into `g` (see [`crate::wheel`]).
    fn wheel_events(&self, t: f64, d: &[f64], g: &mut [f64]) {
        let n = self.bridge.n_modes();
        for (i, &j) in self.bodies.wheels.iter().enumerate() {
            let LoadModel::Oscillator { vehicle, g: grav } = &self.contacts[j].load else {
                continue;
            };
            let x = self.contact_x(j, t);
            let w = if self.bridge.on_span(x) {
                self.bridge.deflection(&d[..n], x)
            } else {
                0.0
            };
            g[i] = vehicle.unclamped_wheel_force(*grav, d[n + self.bodies.first[j] + 1], w);
        }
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
        let n = self.bridge.n_modes();
        let x = self.contact_x(0, t);
        let on = self.bridge.on_span(x);
        let has_body = matches!(self.contacts[0].load, LoadModel::Oscillator { .. });
        let q = &d[..n];
        Outputs {
            t,
            w_mid: q.iter().zip(&self.mid_shape).map(|(a, b)| a * b).sum(),
            a_mid: acc[..n]
                .iter()
                .zip(&self.mid_shape)
                .map(|(a, b)| a * b)
                .sum(),
            u: if self.n_dof() > n { d[n] } else { 0.0 },
            z: self
                .bodies
                .wheels
                .first()
                .map_or(0.0, |&j| d[n + self.bodies.first[j] + 1]),
            force: if on || has_body {
                self.contact_force(t, d, dd)
            } else {
                0.0
            },
            x,
            w_contact: self
                .bridge
                .contact_kinematics(q, &dd[..n], x, self.motion.speed)
                .0,
        }
    }

    /// Times where a contact enters or leaves the span.
    pub fn event_times(&self) -> Vec<f64> {
        event_times(
            &self.motion,
            &self.contacts,
            &[0.0, self.bridge.params().length],
        )
    }
}

/// Moving-force contacts from (d_j, P_j) pairs.
pub fn force_contacts(axles: &[(f64, f64)]) -> Vec<Contact> {
    axles
        .iter()
        .map(|&(offset, p)| Contact {
            offset,
            load: LoadModel::Force { p },
        })
        .collect()
}

/// Sprung-mass contacts from (d_j, vehicle) pairs under gravity g.
pub fn vehicle_contacts(vehicles: &[(f64, VehicleParams)], g: f64) -> Vec<Contact> {
    vehicles
        .iter()
        .map(|(offset, vehicle)| Contact {
            offset: *offset,
            load: LoadModel::Oscillator {
                vehicle: vehicle.clone(),
                g,
            },
        })
        .collect()
}

/// The times t > 0 at which some contact passes one of `points` (sorted, without duplicates).
pub(crate) fn event_times(motion: &Motion, contacts: &[Contact], points: &[f64]) -> Vec<f64> {
    let mut t: Vec<f64> = contacts
        .iter()
        .flat_map(|c| {
            points
                .iter()
                .filter_map(move |&x| motion.time_at(x + c.offset))
        })
        .filter(|t| *t > 0.0)
        .collect();
    t.sort_by(f64::total_cmp);
    t.dedup();
    t
}

impl OdeProblem for CoupledSystem {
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
        self.event_times()
    }
    fn n_events(&self) -> usize {
        self.bodies.wheels.len()
    }
    fn events(&self, t: f64, y: &[f64], g: &mut [f64]) {
        self.wheel_events(t, &y[..self.n_dof()], g)
    }
}

impl CoupledSystem {
    /// The vehicles' part of the second-order form ([`bordered`]).
    fn vehicles(&self) -> bordered::Vehicles<'_> {
        bordered::Vehicles {
            contacts: &self.contacts,
            bodies: &self.bodies,
            in_contact: &self.in_contact,
            n_beam: self.bridge.n_modes(),
            speed: self.motion.speed,
        }
    }

    /// The index in `diagonals` of the inverse of a + b 2ζω + c ω² (computed once per (a, b, c)).
    fn diagonal(&mut self, t: f64, a: f64, b: f64, c: f64) -> Result<usize> {
        const KEEP: usize = 4;
        let key = [a.to_bits(), b.to_bits(), c.to_bits()];
        if let Some(i) = self.diagonals.iter().position(|(k, _)| *k == key) {
            return Ok(i);
        }
        let r = self.bridge.damping_rates();
        let mut inv = Vec::with_capacity(r.len());
        for (ri, w) in r.iter().zip(self.bridge.omegas()) {
            let d = a + b * ri + c * w * w;
            if !(d.is_finite() && d != 0.0) {
                return Err(Error::Solver(format!(
                    "singular modal part of the effective matrix ({a:e} M + {b:e} C + {c:e} K) at t = {t}"
                )));
            }
            inv.push(1.0 / d);
        }
        if self.diagonals.len() >= KEEP {
            self.diagonals.remove(0);
        }
        self.diagonals.push((key, Diagonal(inv)));
        Ok(self.diagonals.len() - 1)
    }

    /// Calls `f` with the contact vectors of every contact at t (computed once per t).
    fn with_shapes<R>(&self, t: f64, f: impl FnOnce(&[ModalShape]) -> R) -> R {
        let mut cache = self.shapes.borrow_mut();
        if cache.t != Some(t.to_bits()) {
            let n = self.bridge.n_modes();
            let lf = self.bridge.load_factor();
            cache
                .shapes
                .resize_with(self.contacts.len(), Default::default);
            for (j, sh) in cache.shapes.iter_mut().enumerate() {
                let x = self.contact_x(j, t);
                sh.load_factor = lf;
                sh.phi.clear();
                sh.dphi.clear();
                if self.bridge.on_span(x) {
                    for i in 1..=n {
                        let (p, dp, _) = self.bridge.shape(i, x);
                        sh.phi.push(p);
                        sh.dphi.push(dp);
                    }
                }
            }
            cache.t = Some(t.to_bits());
        }
        f(&cache.shapes)
    }
}

/// The structured second-order form: M, C, K of the modes are diagonal (1, 2ζω, ω²), each
/// vehicle adds its body rows and its contact's rank-one terms ([`bordered`]).
impl SecondOrderProblem for CoupledSystem {
    fn dim(&self) -> usize {
        self.n_dof()
    }
    fn mass_mul(&self, _t: f64, x: &[f64], out: &mut [f64]) {
        let n = self.bridge.n_modes();
        out[..n].copy_from_slice(&x[..n]);
        self.vehicles().mass_mul(x, out);
    }
    fn damping_mul(&self, t: f64, x: &[f64], out: &mut [f64]) {
        let r = self.bridge.damping_rates();
        for (i, ri) in r.iter().enumerate() {
            out[i] = ri * x[i];
        }
        self.with_shapes(t, |sh| self.vehicles().damping_mul(|j| &sh[j], x, out));
    }
    fn stiffness_mul(&self, t: f64, x: &[f64], out: &mut [f64]) {
        for (i, w) in self.bridge.omegas().iter().enumerate() {
            out[i] = w * w * x[i];
        }
        self.with_shapes(t, |sh| self.vehicles().stiffness_mul(|j| &sh[j], x, out));
    }
    fn load(&self, t: f64, out: &mut [f64]) {
        self.with_shapes(t, |sh| self.vehicles().load(|j| &sh[j], out));
    }
    /// Solves (a M + b C + c K) x = rhs with the diagonal modal part a + b 2ζω + c ω² and the
    /// vehicles eliminated and updated ([`bordered::solve`]): O(N k + k³) for k contacts on the span.
    fn solve_combination(
        &mut self,
        t: f64,
        a: f64,
        b: f64,
        c: f64,
        rhs: &[f64],
        x: &mut [f64],
    ) -> Result<()> {
        let fi = self.diagonal(t, a, b, c)?;
        let mut work = std::mem::take(&mut self.scratch);
        let fac = &self.diagonals[fi].1;
        let r = self.with_shapes(t, |sh| {
            let veh = self.vehicles();
            bordered::solve(&veh, fac, |j| &sh[j], t, (a, b, c), rhs, x, &mut work)
        });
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

/// The dense assembly of the second-order form (the reference of the structured one).
impl DenseSecondOrder for CoupledSystem {
    fn dim(&self) -> usize {
        self.n_dof()
    }
    fn assemble(
        &self,
        t: f64,
        m: &mut DMatrix<f64>,
        c: &mut DMatrix<f64>,
        k: &mut DMatrix<f64>,
        p: &mut DVector<f64>,
    ) {
        let n = self.bridge.n_modes();
        let r = self.bridge.damping_rates();
        for i in 0..n {
            m[(i, i)] = 1.0;
            c[(i, i)] = r[i];
            k[(i, i)] = self.bridge.omegas()[i].powi(2);
        }
        for j in 0..self.contacts.len() {
            self.assemble_contact(j, t, m, c, k, p);
        }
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

impl CoupledSystem {
    /// Adds contact `j`'s terms to the dense matrices (zero off the span but for the body's own).
    fn assemble_contact(
        &self,
        j: usize,
        t: f64,
        m: &mut DMatrix<f64>,
        c: &mut DMatrix<f64>,
        k: &mut DMatrix<f64>,
        p: &mut DVector<f64>,
    ) {
        let n = self.bridge.n_modes();
        let x = self.contact_x(j, t);
        let v = self.motion.speed;
        let lf = self.bridge.load_factor();
        let shapes: Vec<(f64, f64)> = (1..=n)
            .map(|i| {
                let (s, ds, _) = self.bridge.shape(i, x);
                (s, ds)
            })
            .collect();
        match &self.contacts[j].load {
            LoadModel::Force { p: force } => {
                for i in 0..n {
                    p[i] += lf * force * shapes[i].0;
                }
            }
            LoadModel::Oscillator { vehicle, g } if vehicle.has_wheel() => {
                let b = n + self.bodies.first[j];
                let i_wheel = self.bodies.wheels.iter().position(|&w| w == j);
                let contact = i_wheel.is_none_or(|i| self.in_contact[i]);
                let blocks = wheel_blocks(vehicle, contact);
                for r in 0..2 {
                    for q in 0..2 {
                        m[(b + r, b + q)] = blocks[0][r][q];
                        c[(b + r, b + q)] = blocks[1][r][q];
                        k[(b + r, b + q)] = blocks[2][r][q];
                    }
                }
                let weight = vehicle.total_mass() * g;
                if !contact {
                    p[b + 1] += weight;
                    return;
                }
                // F = W + k_h (z − Σ φ_l q_l) on the beam (zero shapes off the span).
                let kh = vehicle.contact_stiffness;
                for i in 0..n {
                    let fi = lf * shapes[i].0;
                    p[i] += fi * weight;
                    k[(i, b + 1)] = -fi * kh;
                    k[(b + 1, i)] = -kh * shapes[i].0;
                    for l in 0..n {
                        k[(i, l)] += fi * kh * shapes[l].0;
                    }
                }
            }
            LoadModel::Oscillator { vehicle, g } => {
                let (cv, kv, mv) = (vehicle.damping, vehicle.stiffness, vehicle.mass);
                let b = n + self.bodies.first[j];
                m[(b, b)] = mv;
                c[(b, b)] = cv;
                k[(b, b)] = kv;
                for i in 0..n {
                    let fi = lf * shapes[i].0;
                    p[i] += fi * mv * g;
                    c[(i, b)] = -fi * cv;
                    k[(i, b)] = -fi * kv;
                    for l in 0..n {
                        c[(i, l)] += fi * cv * shapes[l].0;
                        k[(i, l)] += fi * (cv * v * shapes[l].1 + kv * shapes[l].0);
                    }
                }
                for l in 0..n {
                    c[(b, l)] = -cv * shapes[l].0;
                    k[(b, l)] = -(kv * shapes[l].0 + cv * v * shapes[l].1);
                }
            }
        }
    }
}
