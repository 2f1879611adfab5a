//! The vehicles' part of a monolithic second-order system, shared by the modal and the FE bridge.
//!
//! Both [`crate::CoupledSystem`] (modal) and [`crate::FeCoupledSystem`] (FE) have DOFs
//! d = [beam DOFs, body DOFs]: a beam part with constant M, C, K (diagonal for the modal bridge,
//! banded for the FE beam) and vehicles that meet it through one contact each. A contact at x is
//! described by [`ContactVectors`]: the load vector L (how a force there enters the beam's rows:
//! the shape functions N, or (2/(mL)) φ(x) for the modes) and the kinematic vectors R, R' (the
//! deflection w_c = Rᵀw and the slope R'ᵀw under it: N and N', or φ(x) and φ'(x)). A sprung mass
//! (F = M g + c_v(u̇ − ẇ_c) + k(u − w_c), ẇ_c = Rᵀẇ + v R'ᵀw) then adds L (c_v Rᵀ) to C and
//! L (k Rᵀ + c_v v R'ᵀ) to K, bordered by −c_v L, −k L on its u and by −c_v Rᵀ, −(k Rᵀ + c_v v R'ᵀ)
//! on the beam in its own row; a wheel adds k_h L Rᵀ bordered by −k_h L on z (see
//! [`crate::wheel`]).
//!
//! The effective matrix a M + b C + c K is therefore the beam part A plus one rank-one term per
//! vehicle on the span, bordered by the body DOFs. [`solve`] eliminates each vehicle's body block
//! (a Schur complement on 1×1 or 2×2), solves with A through [`BeamSolve`] (the diagonal or the
//! cached banded Cholesky factor), and corrects for the rank-one terms by a Woodbury update: one
//! A-solve per vehicle on the span and a k×k system for the k of them, O(N k + k³) per step for
//! the modal bridge instead of the O(N³) of a dense factorization.

use super::coupled::{wheel_blocks, Bodies, Contact, LoadModel};
use super::fe_beam::ContactShape;
use vbi_core::{Error, Result};
use vbi_solvers::banded::BandedCholesky;

/// The vectors of one contact at one time (empty off the span: rigid track, no coupling).
pub(crate) trait ContactVectors {
    /// True off the span (all three vectors zero).
    fn is_empty(&self) -> bool;
    /// Rᵀ x: the deflection under the contact for beam DOFs x.
    fn dot(&self, x: &[f64]) -> f64;
    /// R'ᵀ x: the slope under the contact.
    fn dot_slope(&self, x: &[f64]) -> f64;
    /// out += s L: a force s at the contact on the beam's rows.
    fn add_to(&self, s: f64, out: &mut [f64]);
}

impl<T: ContactVectors> ContactVectors for &T {
    fn is_empty(&self) -> bool {
        (**self).is_empty()
    }
    fn dot(&self, x: &[f64]) -> f64 {
        (**self).dot(x)
    }
    fn dot_slope(&self, x: &[f64]) -> f64 {
        (**self).dot_slope(x)
    }
    fn add_to(&self, s: f64, out: &mut [f64]) {
        (**self).add_to(s, out)
    }
}

impl ContactVectors for ContactShape {
    fn is_empty(&self) -> bool {
        self.len == 0
    }
    fn dot(&self, x: &[f64]) -> f64 {
        ContactShape::dot(self, x)
    }
    fn dot_slope(&self, x: &[f64]) -> f64 {
        ContactShape::dot_slope(self, x)
    }
    fn add_to(&self, s: f64, out: &mut [f64]) {
        ContactShape::add_to(self, s, out)
    }
}

/// The modal contact vectors: R = φ(x), R' = φ'(x), L = (2/(mL)) φ(x); empty off the span.
#[derive(Clone, Debug, Default)]
pub(crate) struct ModalShape {
    pub phi: Vec<f64>,
    pub dphi: Vec<f64>,
    pub load_factor: f64,
}

impl ContactVectors for ModalShape {
    fn is_empty(&self) -> bool {
        self.phi.is_empty()
    }
    fn dot(&self, x: &[f64]) -> f64 {
        self.phi.iter().zip(x).map(|(a, b)| a * b).sum()
    }
    fn dot_slope(&self, x: &[f64]) -> f64 {
        self.dphi.iter().zip(x).map(|(a, b)| a * b).sum()
    }
    fn add_to(&self, s: f64, out: &mut [f64]) {
        let f = s * self.load_factor;
        out.iter_mut().zip(&self.phi).for_each(|(o, p)| *o += f * p);
    }
}

/// The beam part's solve A x = rhs in place, for the (a, b, c) of the current solve.
pub(crate) trait BeamSolve {
    fn solve_in_place(&self, x: &mut [f64]);
}

impl BeamSolve for BandedCholesky {
    fn solve_in_place(&self, x: &mut [f64]) {
        BandedCholesky::solve_in_place(self, x)
    }
}

/// A diagonal beam part (the modal bridge), stored as its inverse.
#[derive(Clone, Debug)]
pub(crate) struct Diagonal(pub Vec<f64>);

impl BeamSolve for Diagonal {
    fn solve_in_place(&self, x: &mut [f64]) {
        x.iter_mut().zip(&self.0).for_each(|(x, d)| *x *= d);
    }
}

/// The vehicles of a monolithic system: the contacts, where their body DOFs are, the side of
/// each wheel and the speed (for the convective term).
pub(crate) struct Vehicles<'a> {
    pub contacts: &'a [Contact],
    pub bodies: &'a Bodies,
    pub in_contact: &'a [bool],
    /// Number of beam DOFs (the body DOFs follow).
    pub n_beam: usize,
    pub speed: f64,
}

impl Vehicles<'_> {
    /// The DOF index of contact `j`'s vehicle (its u; z is the next one with a wheel).
    pub fn dof(&self, j: usize) -> usize {
        self.n_beam + self.bodies.first[j]
    }

    /// Is contact `j` in contact on the second-order form's side (always, but for a wheel in the
    /// air)?
    pub fn wheel_side(&self, j: usize) -> bool {
        let i = self.bodies.wheels.iter().position(|&w| w == j);
        i.is_none_or(|i| self.in_contact[i])
    }

    /// out += M x for the body rows (the beam rows are the caller's).
    pub fn mass_mul(&self, x: &[f64], out: &mut [f64]) {
        for (j, c) in self.contacts.iter().enumerate() {
            if let LoadModel::Oscillator { vehicle, .. } = &c.load {
                let b = self.dof(j);
                out[b] = vehicle.mass * x[b];
                if vehicle.has_wheel() {
                    out[b + 1] = vehicle.wheel_mass * x[b + 1];
                }
            }
        }
    }

    /// Adds the vehicles' terms of C x to `out` (whose beam rows hold the beam's C x).
    pub fn damping_mul<S: ContactVectors>(
        &self,
        shape: impl Fn(usize) -> S,
        x: &[f64],
        out: &mut [f64],
    ) {
        let nb = self.n_beam;
        for (j, c) in self.contacts.iter().enumerate() {
            if let LoadModel::Oscillator { vehicle, .. } = &c.load {
                let b = self.dof(j);
                let cv = vehicle.damping;
                if vehicle.has_wheel() {
                    out[b] = cv * (x[b] - x[b + 1]);
                    out[b + 1] = -out[b];
                    continue;
                }
                let s = shape(j);
                let nx = s.dot(&x[..nb]);
                s.add_to(cv * (nx - x[b]), &mut out[..nb]);
                out[b] = cv * (x[b] - nx);
            }
        }
    }

    /// Adds the vehicles' terms of K x to `out` (whose beam rows hold the beam's K x).
    pub fn stiffness_mul<S: ContactVectors>(
        &self,
        shape: impl Fn(usize) -> S,
        x: &[f64],
        out: &mut [f64],
    ) {
        let nb = self.n_beam;
        for (j, c) in self.contacts.iter().enumerate() {
            if let LoadModel::Oscillator { vehicle, .. } = &c.load {
                let b = self.dof(j);
                let s = shape(j);
                let (kv, cv) = (vehicle.stiffness, vehicle.damping);
                if vehicle.has_wheel() {
                    out[b] = kv * (x[b] - x[b + 1]);
                    out[b + 1] = -out[b];
                    if self.wheel_side(j) {
                        let kh = vehicle.contact_stiffness;
                        let rel = x[b + 1] - s.dot(&x[..nb]);
                        s.add_to(-kh * rel, &mut out[..nb]);
                        out[b + 1] += kh * rel;
                    }
                    continue;
                }
                let coupling = kv * s.dot(&x[..nb]) + cv * self.speed * s.dot_slope(&x[..nb]);
                s.add_to(coupling - kv * x[b], &mut out[..nb]);
                out[b] = kv * x[b] - coupling;
            }
        }
    }

    /// out = P(t): each contact's weight (or force) on the beam, a wheel in the air's on itself.
    pub fn load<S: ContactVectors>(&self, shape: impl Fn(usize) -> S, out: &mut [f64]) {
        let nb = self.n_beam;
        out.fill(0.0);
        for (j, c) in self.contacts.iter().enumerate() {
            let f = match &c.load {
                LoadModel::Force { p } => *p,
                LoadModel::Oscillator { vehicle, g } if vehicle.has_wheel() => {
                    let weight = vehicle.total_mass() * g;
                    if !self.wheel_side(j) {
                        out[self.dof(j) + 1] = weight;
                        continue;
                    }
                    weight
                }
                LoadModel::Oscillator { vehicle, g } => vehicle.mass * g,
            };
            shape(j).add_to(f, &mut out[..nb]);
        }
    }
}

/// One vehicle's terms in the effective matrix a M + b C + c K at one time, after its body DOFs
/// are eliminated: the beam gets L (σ R + ρ R')ᵀ and the right-hand side r L (L, R, R' of
/// contact `j`).
#[derive(Clone, Debug)]
struct BodyTerms {
    j: usize,
    sigma: f64,
    rho: f64,
    r: f64,
    body: BodyRows,
}

/// How a vehicle's body DOFs follow from the beam's solution x.
#[derive(Clone, Debug)]
enum BodyRows {
    /// A sprung mass: y = (h + σ Rᵀx + ρ R'ᵀx) / d at `dof`.
    Sprung {
        dof: usize,
        sigma: f64,
        rho: f64,
        d: f64,
        h: f64,
    },
    /// A vehicle with a wheel: (u, z) = B⁻¹ (h + s e_z Rᵀx) at `dof`, `dof + 1` (s = 0 in the air).
    Wheel {
        dof: usize,
        binv: [[f64; 2]; 2],
        s: f64,
        h: [f64; 2],
    },
}

impl BodyTerms {
    /// gᵀ z = σ Rᵀ z + ρ R'ᵀ z of the reduced beam term.
    fn g_dot(&self, shape: &impl ContactVectors, z: &[f64]) -> f64 {
        let mut g = self.sigma * shape.dot(z);
        if self.rho != 0.0 {
            g += self.rho * shape.dot_slope(z);
        }
        g
    }

    /// Does the vehicle's rank-one term touch the beam (on the span, in contact)?
    fn active(&self, shape: &impl ContactVectors) -> bool {
        !shape.is_empty() && (self.sigma != 0.0 || self.rho != 0.0)
    }

    /// Writes the body DOFs of the solution from its beam part.
    fn back_substitute(&self, shape: &impl ContactVectors, x: &mut [f64], nb: usize) {
        match self.body {
            BodyRows::Sprung {
                dof,
                sigma,
                rho,
                d,
                h,
            } => {
                let g = if shape.is_empty() {
                    0.0
                } else {
                    sigma * shape.dot(&x[..nb]) + rho * shape.dot_slope(&x[..nb])
                };
                x[dof] = (h + g) / d;
            }
            BodyRows::Wheel { dof, binv, s, h } => {
                let hz = h[1] + s * shape.dot(&x[..nb]);
                x[dof] = binv[0][0] * h[0] + binv[0][1] * hz;
                x[dof + 1] = binv[1][0] * h[0] + binv[1][1] * hz;
            }
        }
    }
}

/// Work space of [`solve`], kept by the system from step to step (no allocation per step).
#[derive(Clone, Debug, Default)]
pub(crate) struct Scratch {
    terms: Vec<BodyTerms>,
    /// Indices into `terms` of the vehicles whose contact term is active.
    active: Vec<usize>,
    /// z_i = A⁻¹ L_i of the active vehicles, one after the other (n_beam each).
    z: Vec<f64>,
    /// The Woodbury system S y = r, S row-major.
    s: Vec<f64>,
    r: Vec<f64>,
}

/// The inverse of a 2×2 matrix (None when singular).
fn inverse2(m: [[f64; 2]; 2]) -> Option<[[f64; 2]; 2]> {
    let det = m[0][0] * m[1][1] - m[0][1] * m[1][0];
    let scale = m[0][0].abs().max(m[1][1].abs()).powi(2);
    if !(det.is_finite() && det.abs() > 1e-14 * scale) {
        return None;
    }
    Some([
        [m[1][1] / det, -m[0][1] / det],
        [-m[1][0] / det, m[0][0] / det],
    ])
}

/// The body rows of a M + b C + c K at t with right-hand side `rhs`, eliminated, into `terms`.
fn body_terms(
    veh: &Vehicles,
    t: f64,
    (a, b, c): (f64, f64, f64),
    rhs: &[f64],
    terms: &mut Vec<BodyTerms>,
) -> Result<()> {
    terms.clear();
    let singular = |j: usize| {
        Error::Solver(format!(
            "singular body rows of contact {j} in the effective matrix at t = {t}"
        ))
    };
    for (j, contact) in veh.contacts.iter().enumerate() {
        let LoadModel::Oscillator { vehicle, .. } = &contact.load else {
            continue;
        };
        let dof = veh.dof(j);
        if vehicle.has_wheel() {
            let contact = veh.wheel_side(j);
            let [bm, bc, bk] = wheel_blocks(vehicle, contact);
            let blk = std::array::from_fn(|r| {
                std::array::from_fn(|q| a * bm[r][q] + b * bc[r][q] + c * bk[r][q])
            });
            let binv = inverse2(blk).ok_or_else(|| singular(j))?;
            let s = if contact {
                c * vehicle.contact_stiffness
            } else {
                0.0
            };
            let h = [rhs[dof], rhs[dof + 1]];
            let yz = binv[1][0] * h[0] + binv[1][1] * h[1];
            terms.push(BodyTerms {
                j,
                sigma: s - s * s * binv[1][1],
                rho: 0.0,
                r: s * yz,
                body: BodyRows::Wheel { dof, binv, s, h },
            });
            continue;
        }
        let sigma = b * vehicle.damping + c * vehicle.stiffness;
        let rho = c * vehicle.damping * veh.speed;
        let am = a * vehicle.mass;
        let d = am + sigma;
        if d == 0.0 || !d.is_finite() {
            return Err(singular(j));
        }
        let kappa = am / d;
        terms.push(BodyTerms {
            j,
            sigma: kappa * sigma,
            rho: kappa * rho,
            r: sigma * rhs[dof] / d,
            body: BodyRows::Sprung {
                dof,
                sigma,
                rho,
                d,
                h: rhs[dof],
            },
        });
    }
    Ok(())
}

/// Solves (a M + b C + c K) x = rhs at t: the beam part through `fac` (A = a M_b + b C_b + c K_b),
/// each vehicle's body DOFs eliminated (a Schur complement on its block), and the rank-one contact
/// terms of the vehicles on the span by a Woodbury update (one A-solve per such vehicle).
#[allow(clippy::too_many_arguments)]
pub(crate) fn solve<S: ContactVectors>(
    veh: &Vehicles,
    fac: &impl BeamSolve,
    shape: impl Fn(usize) -> S,
    t: f64,
    abc: (f64, f64, f64),
    rhs: &[f64],
    x: &mut [f64],
    w: &mut Scratch,
) -> Result<()> {
    let nb = veh.n_beam;
    if veh.bodies.dofs == 0 {
        x.copy_from_slice(rhs);
        fac.solve_in_place(x);
        return Ok(());
    }
    // Each vehicle's body rows eliminated leave (A + Σ L_j g_jᵀ) x = f + Σ r_j L_j.
    body_terms(veh, t, abc, rhs, &mut w.terms)?;
    let xb = &mut x[..nb];
    xb.copy_from_slice(&rhs[..nb]);
    w.active.clear();
    for (i, bt) in w.terms.iter().enumerate() {
        let sh = shape(bt.j);
        if !sh.is_empty() {
            sh.add_to(bt.r, xb);
            if bt.active(&sh) {
                w.active.push(i);
            }
        }
    }
    fac.solve_in_place(xb);
    let m = w.active.len();
    if m > 0 {
        w.z.clear();
        w.z.resize(m * nb, 0.0);
        for (k, &i) in w.active.iter().enumerate() {
            let z = &mut w.z[k * nb..(k + 1) * nb];
            shape(w.terms[i].j).add_to(1.0, z);
            fac.solve_in_place(z);
        }
        woodbury_coefficients(w, &shape, xb, nb, t)?;
        for k in 0..m {
            let (y, z) = (w.r[k], &w.z[k * nb..(k + 1) * nb]);
            xb.iter_mut().zip(z).for_each(|(x, z)| *x -= y * z);
        }
    }
    for bt in &w.terms {
        bt.back_substitute(&shape(bt.j), x, nb);
    }
    Ok(())
}

/// y of the Woodbury update x = x_b − Σ y_k z_k into `w.r`: S y = r with S_ik = δ_ik + g_iᵀ z_k,
/// r_i = g_iᵀ x_b (one contact: y = r / S, the Sherman–Morrison form); Gaussian elimination with
/// partial pivoting on the k×k system.
fn woodbury_coefficients<S: ContactVectors>(
    w: &mut Scratch,
    shape: &impl Fn(usize) -> S,
    xb: &[f64],
    nb: usize,
    t: f64,
) -> Result<()> {
    let m = w.active.len();
    let singular = || {
        Error::Solver(format!(
            "singular contact update of the effective matrix at t = {t}"
        ))
    };
    w.r.clear();
    w.s.clear();
    for &i in &w.active {
        let bt = &w.terms[i];
        let sh = shape(bt.j);
        w.r.push(bt.g_dot(&sh, xb));
        for k in 0..m {
            let e = if w.active[k] == i { 1.0 } else { 0.0 };
            w.s.push(e + bt.g_dot(&sh, &w.z[k * nb..(k + 1) * nb]));
        }
    }
    let (s, r) = (&mut w.s, &mut w.r);
    for col in 0..m {
        let p = (col..m)
            .max_by(|&a, &b| s[a * m + col].abs().total_cmp(&s[b * m + col].abs()))
            .unwrap_or(col);
        let piv = s[p * m + col];
        if !piv.is_finite() || piv.abs() <= 1e-14 {
            return Err(singular());
        }
        if p != col {
            for k in 0..m {
                s.swap(p * m + k, col * m + k);
            }
            r.swap(p, col);
        }
        for row in col + 1..m {
            let f = s[row * m + col] / piv;
            if f != 0.0 {
                for k in col..m {
                    s[row * m + k] -= f * s[col * m + k];
                }
                r[row] -= f * r[col];
            }
        }
    }
    for row in (0..m).rev() {
        let mut acc = r[row];
        for k in row + 1..m {
            acc -= s[row * m + k] * r[k];
        }
        r[row] = acc / s[row * m + row];
    }
    if r.iter().any(|v| !v.is_finite()) {
        return Err(singular());
    }
    Ok(())
}
