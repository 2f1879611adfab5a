//! The monolithic coupled system: modal bridge + sprung mass (seed eq. 6 for N modes, eq. 10 after
//! the vehicle has left) or bridge + moving force, as a first-order [`OdeProblem`] (for RK4/RK45)
//! and as a second-order [`DenseSecondOrder`] problem (for Newmark-β).
//!
//! DOFs are d = [q_1 … q_N, u] (u only for the oscillator); the first-order state is y = [d, ḋ].

use nalgebra::{DMatrix, DVector};
use std::f64::consts::PI;

use super::bridge::{ModalBridge, PointLoad};
use super::moving_force::Motion;
use super::vehicle::VehicleParams;
use vbi_core::{Error, Result};
use vbi_solvers::newmark::DenseSecondOrder;
use vbi_solvers::OdeProblem;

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

/// Checks the contacts of a monolithic system (names the field: `vehicle.k`, `P` for one
/// contact, `contacts[j].vehicle.k`, `contacts[j].P`, `contacts[j].offset` for several); returns
/// the body index of each contact (its place among the sprung masses; unused for a force).
pub(crate) fn check_contacts(contacts: &[Contact]) -> Result<Vec<usize>> {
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
    let mut bodies = 0;
    let mut index = Vec::with_capacity(contacts.len());
    for (j, c) in contacts.iter().enumerate() {
        vbi_core::check_non_negative(&name(j, "offset"), c.offset)?;
        index.push(bodies);
        match &c.load {
            LoadModel::Oscillator { vehicle, g } => {
                vehicle.validate(&name(j, "vehicle."))?;
                vbi_core::check_positive("g", *g)?;
                bodies += 1;
            }
            LoadModel::Force { p } => vbi_core::check_finite(&name(j, "P"), *p)?,
        }
    }
    Ok(index)
}

/// Bridge + contacts (moving forces and sprung masses) + the motion of the first contact.
#[derive(Clone, Debug)]
pub struct CoupledSystem {
    pub bridge: ModalBridge,
    pub motion: Motion,
    contacts: Vec<Contact>,
    /// Body index (among the sprung masses) of each contact.
    body: Vec<usize>,
    mid_shape: Vec<f64>,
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
        let body = check_contacts(&contacts)?;
        let mid_shape = (1..=bridge.n_modes())
            .map(|n| (n as f64 * PI / 2.0).sin())
            .collect();
        Ok(CoupledSystem {
            bridge,
            motion,
            contacts,
            body,
            mid_shape,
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

    /// Number of second-order DOFs: N modes, then one body per sprung mass.
    pub fn n_dof(&self) -> usize {
        self.bridge.n_modes() + self.n_bodies()
    }

    /// Number of sprung masses.
    pub fn n_bodies(&self) -> usize {
        self.contacts
            .iter()
            .filter(|c| matches!(c.load, LoadModel::Oscillator { .. }))
            .count()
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
                let b = n + self.body[j];
                let (w, wd) = self.bridge.contact_kinematics(
                    &d[..n],
                    &dd[..n],
                    self.contact_x(j, t),
                    self.motion.speed,
                );
                vehicle.contact_force(*g, d[b], dd[b], w, wd)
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
                acc[n + self.body[j]] = (vehicle.mass * g - f) / vehicle.mass;
            }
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
}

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
            LoadModel::Oscillator { vehicle, g } => {
                let (cv, kv, mv) = (vehicle.damping, vehicle.stiffness, vehicle.mass);
                let b = n + self.body[j];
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
