//! The monolithic system of a train of RailCars on the modal or the FE bridge, with unilateral
//! wheel–rail contacts, as a first-order [`OdeProblem`] (RK45, RK4) and a [`SecondOrderProblem`]
//! (Newmark-β), both in a contact mode for the event driver of [`crate::switching`].
//!
//! The bridge is written in one symmetric form for both models, M_b ẅ + C_b ẇ + K_b w =
//! Σ_k N(x_k) F_k with w = N(x)ᵀ w: the modal beam has w = q, N_n(x) = φ_n(x) and diagonal
//! M_b = mL/2, C_b = r_n mL/2, K_b = ω_n² mL/2 (the seed's modal equations multiplied by mL/2); the
//! FE beam has its banded matrices and Hermite shape vectors. Car c has DOFs d_c (see
//! [`crate::railcar`]); wheelset j of the train is at x0 + v t − e_j, e_j = (car offset) +
//! [0, 2L_t, 2L_c, 2L_c + 2L_t], and presses with F_j = P + k_h (z_wj − N(x_j)ᵀ w) while its gap
//! is positive (in the mode), 0 otherwise (a wheelset off the span sits on rigid track, w = 0).
//!
//! In a mode the system is linear and symmetric (there is no contact damping, hence no
//! convective term). Newmark's effective matrix [[A + κ Σ N Nᵀ, −κ N], [−κ Nᵀ, D]]
//! (A = a M_b + b C_b + c K_b banded, κ = c k_h, D the cars' 10×10 blocks) is solved with the
//! cached banded factor of A, one banded solve per pressing contact on the span, and a dense
//! system in the contact deflections s_j = N_jᵀ w: no refactoring as the contacts move.

use std::cell::{RefCell, RefMut};

use nalgebra::{DMatrix, DVector};

use super::bridge::{BridgeParams, ModalBridge};
use super::coupled::Outputs;
use super::fe_beam::FeBeam;
use super::moving_force::Motion;
use super::railcar::{CarMatrix, CarVector, RailCarParams, N_DOF, N_WHEELS, WHEEL_DOF};
use super::switching::Switched;
use vbi_core::{check_positive, Error, Result};
use vbi_solvers::banded::{BandedCholesky, SymBanded};
use vbi_solvers::{OdeProblem, SecondOrderProblem};

/// Most cars of a monolithic train.
pub const MAX_CARS: usize = 64;

/// Factorizations kept per (a, b, c) combination.
const CACHE: usize = 8;

/// The bridge under the train.
#[derive(Clone, Debug)]
pub enum Beam {
    /// N sine modes.
    Modal(ModalBridge),
    /// Cubic Hermite elements.
    Fe(FeBeam),
}

/// The shape vector N(x) of a point of the beam: the DOFs it touches, the values N_i(x) and the
/// slopes N_i'(x); empty off the span (rigid track).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Shape {
    pub idx: Vec<usize>,
    pub n: Vec<f64>,
    pub dn: Vec<f64>,
}

impl Shape {
    /// Σ N_i x_i.
    #[inline]
    pub fn dot(&self, x: &[f64]) -> f64 {
        self.idx.iter().zip(&self.n).map(|(&i, n)| n * x[i]).sum()
    }
    /// Σ N_i' x_i.
    pub fn dot_slope(&self, x: &[f64]) -> f64 {
        self.idx.iter().zip(&self.dn).map(|(&i, n)| n * x[i]).sum()
    }
    /// out += s N.
    #[inline]
    pub fn add_to(&self, s: f64, out: &mut [f64]) {
        for (&i, n) in self.idx.iter().zip(&self.n) {
            out[i] += s * n;
        }
    }
    pub fn is_empty(&self) -> bool {
        self.idx.is_empty()
    }
}

impl Beam {
    /// Bridge DOFs.
    pub fn n_dof(&self) -> usize {
        match self {
            Beam::Modal(b) => b.n_modes(),
            Beam::Fe(b) => b.n_dof(),
        }
    }
    pub fn params(&self) -> &BridgeParams {
        match self {
            Beam::Modal(b) => b.params(),
            Beam::Fe(b) => b.params(),
        }
    }
    /// M_b, C_b, K_b (the modal beam's diagonal, bandwidth 0).
    fn matrices(&self) -> Result<[SymBanded; 3]> {
        match self {
            Beam::Fe(b) => Ok([b.mass().clone(), b.damping().clone(), b.stiffness().clone()]),
            Beam::Modal(b) => {
                let n = b.n_modes();
                let mm = 0.5 * b.params().mass_per_length * b.params().length;
                let mut out = [0, 1, 2].map(|_| SymBanded::zeros(n, 0));
                for i in 0..n {
                    out[0].add(i, i, mm)?;
                    out[1].add(i, i, mm * b.damping_rates()[i])?;
                    out[2].add(i, i, mm * b.omegas()[i].powi(2))?;
                }
                Ok(out)
            }
        }
    }
    /// N(x) into `s`.
    pub fn fill_shape(&self, x: f64, s: &mut Shape) {
        s.idx.clear();
        s.n.clear();
        s.dn.clear();
        match self {
            Beam::Modal(b) => {
                if b.on_span(x) {
                    for n in 1..=b.n_modes() {
                        let (v, d, _) = b.shape(n, x);
                        s.idx.push(n - 1);
                        s.n.push(v);
                        s.dn.push(d);
                    }
                }
            }
            Beam::Fe(b) => {
                let c = b.contact_shape(x);
                s.idx.extend_from_slice(&c.idx[..c.len]);
                s.n.extend_from_slice(&c.n[..c.len]);
                s.dn.extend_from_slice(&c.dn[..c.len]);
            }
        }
    }
    /// Points where a contact makes the right-hand side kink: the supports, and the FE nodes.
    fn kinks(&self) -> Vec<f64> {
        let l = self.params().length;
        let mut p = vec![0.0, l];
        if let Beam::Fe(b) = self {
            p.extend(b.inner_nodes());
        }
        p
    }
}

/// A train of identical RailCars on a bridge (see the module documentation).
#[derive(Clone, Debug)]
pub struct RailCarSystem {
    beam: Beam,
    /// M_b, C_b, K_b.
    mats: [SymBanded; 3],
    m_factor: BandedCholesky,
    pub motion: Motion,
    car: RailCarParams,
    g: f64,
    p_k: f64,
    car_m: [f64; N_DOF],
    car_k: CarMatrix,
    car_c: CarMatrix,
    /// Offset of each wheelset behind the first one of the train (4 per car).
    offsets: Vec<f64>,
    pressing: Vec<bool>,
    /// N(x_j) of every wheelset at the time whose bits are the key.
    shapes: RefCell<(u64, Vec<Shape>)>,
    mid: Shape,
    cache: Vec<([u64; 3], BandedCholesky)>,
}

impl RailCarSystem {
    /// `cars` cars of `car` on `beam`, the front wheelsets of consecutive cars `car_length`
    /// apart, the first wheelset at x0 + v t, under gravity `g`. Errors name the field.
    pub fn new(
        beam: Beam,
        motion: Motion,
        car: RailCarParams,
        cars: usize,
        car_length: f64,
        g: f64,
    ) -> Result<Self> {
        motion.validate()?;
        car.validate("railcar.")?;
        check_positive("g", g)?;
        check_train(&car, cars, car_length)?;
        let mats = beam.matrices()?;
        let m_factor = mats[0].cholesky()?;
        let offsets = (0..cars)
            .flat_map(|c| car.wheel_offsets().map(|e| e + c as f64 * car_length))
            .collect::<Vec<_>>();
        let mut mid = Shape::default();
        beam.fill_shape(0.5 * beam.params().length, &mut mid);
        let n = offsets.len();
        Ok(RailCarSystem {
            p_k: car.static_load(g),
            car_m: car.mass_diagonal(),
            car_k: car.stiffness(),
            car_c: car.damping(),
            mats,
            m_factor,
            beam,
            motion,
            car,
            g,
            pressing: vec![true; n],
            shapes: RefCell::new((u64::MAX, vec![Shape::default(); n])),
            offsets,
            mid,
            cache: Vec::new(),
        })
    }

    pub fn beam(&self) -> &Beam {
        &self.beam
    }
    pub fn car(&self) -> &RailCarParams {
        &self.car
    }
    pub fn g(&self) -> f64 {
        self.g
    }
    /// Number of cars.
    pub fn cars(&self) -> usize {
        self.offsets.len() / N_WHEELS
    }
    /// Offsets of the wheelsets behind the first one (m), 4 per car.
    pub fn offsets(&self) -> &[f64] {
        &self.offsets
    }
    /// Bridge DOFs.
    pub fn n_beam(&self) -> usize {
        self.beam.n_dof()
    }
    /// Second-order DOFs: the bridge's, then 10 per car.
    pub fn n_dof(&self) -> usize {
        self.n_beam() + N_DOF * self.cars()
    }
    /// Index of car c's first DOF.
    pub fn car_dof(&self, c: usize) -> usize {
        self.n_beam() + N_DOF * c
    }
    /// Index of the DOF of wheelset j (of the train).
    fn wheel_dof(&self, j: usize) -> usize {
        self.car_dof(j / N_WHEELS) + WHEEL_DOF + j % N_WHEELS
    }
    /// Position of wheelset j at t.
    pub fn contact_x(&self, j: usize, t: f64) -> f64 {
        self.motion.x(t) - self.offsets[j]
    }
    /// The highest frequency of the model that a fixed step must resolve (rad/s): the car's
    /// wheelsets on their contact springs.
    pub fn omega_contact(&self) -> f64 {
        self.car.omega_max()
    }

    /// The shape vectors of every wheelset at t.
    fn shapes(&self, t: f64) -> RefMut<'_, (u64, Vec<Shape>)> {
        let mut s = self.shapes.borrow_mut();
        if s.0 != t.to_bits() {
            for j in 0..self.offsets.len() {
                self.beam.fill_shape(self.contact_x(j, t), &mut s.1[j]);
            }
            s.0 = t.to_bits();
        }
        s
    }

    /// The gap of every wheelset for DOFs `d` at t: P + k_h (z_w − w).
    fn gaps_of(&self, t: f64, d: &[f64], out: &mut [f64]) {
        let nb = self.n_beam();
        let s = self.shapes(t);
        for (j, o) in out.iter_mut().enumerate() {
            let w = s.1[j].dot(&d[..nb]);
            *o = self.p_k + self.car.k_h * (d[self.wheel_dof(j)] - w);
        }
    }

    /// Contact forces max(0, gap) of every wheelset for the first-order state `y` at t.
    pub fn contact_forces(&self, t: f64, y: &[f64], out: &mut [f64]) {
        self.gaps_of(t, y, out);
        out.iter_mut().for_each(|f| *f = self.car.contact_force(*f));
    }

    /// Accelerations of every DOF in the current mode.
    fn accelerations(&self, t: f64, d: &[f64], dd: &[f64], acc: &mut [f64]) {
        let nb = self.n_beam();
        acc.fill(0.0);
        {
            let s = self.shapes(t);
            for (j, shape) in s.1.iter().enumerate() {
                let r = self.wheel_dof(j);
                let gap = self.p_k + self.car.k_h * (d[r] - shape.dot(&d[..nb]));
                let f = if self.pressing[j] { gap } else { 0.0 };
                shape.add_to(f, &mut acc[..nb]);
                acc[r] += self.p_k - f;
            }
        }
        let (ab, av) = acc.split_at_mut(nb);
        self.mats[1].mul_add(-1.0, &dd[..nb], ab);
        self.mats[2].mul_add(-1.0, &d[..nb], ab);
        self.m_factor.solve_in_place(ab);
        for c in 0..self.cars() {
            let o = N_DOF * c;
            let z = CarVector::from_column_slice(&d[nb + o..nb + o + N_DOF]);
            let zd = CarVector::from_column_slice(&dd[nb + o..nb + o + N_DOF]);
            let f = self.car_k * z + self.car_c * zd;
            for i in 0..N_DOF {
                av[o + i] = (av[o + i] - f[i]) / self.car_m[i];
            }
        }
    }

    /// Outputs of the first-order state `y` at t: midspan deflection and acceleration, and for
    /// the first car its body bounce (`u` = z_c), wheelset 1's force, position and rail deflection.
    pub fn outputs(&self, t: f64, y: &[f64]) -> Outputs {
        let nd = self.n_dof();
        let nb = self.n_beam();
        let mut acc = vec![0.0; nd];
        self.accelerations(t, &y[..nd], &y[nd..], &mut acc);
        let mut f = vec![0.0; self.offsets.len()];
        self.contact_forces(t, y, &mut f);
        let w0 = self.shapes(t).1[0].dot(&y[..nb]);
        Outputs {
            t,
            w_mid: self.mid.dot(&y[..nb]),
            a_mid: self.mid.dot(&acc[..nb]),
            u: y[self.car_dof(0)],
            force: f[0],
            x: self.contact_x(0, t),
            w_contact: w0,
            // The first car's leading wheelset.
            z: y[self.car_dof(0) + WHEEL_DOF],
        }
    }

    /// Mechanical energy of the cars (J; see [`RailCarParams::energy`]) for the first-order state
    /// `y` at t, over the beam's deflection under each wheelset.
    pub fn car_energy(&self, t: f64, y: &[f64]) -> f64 {
        let (nd, nb) = (self.n_dof(), self.n_beam());
        let s = self.shapes(t);
        (0..self.cars())
            .map(|c| {
                let w = std::array::from_fn(|k| s.1[N_WHEELS * c + k].dot(&y[..nb]));
                let o = self.car_dof(c);
                self.car
                    .energy(self.g, &y[o..o + N_DOF], &y[nd + o..nd + o + N_DOF], &w)
            })
            .sum()
    }

    /// Times t > 0 where a wheelset passes one of `points`, sorted.
    fn passing_times(&self, points: &[f64]) -> Vec<f64> {
        let mut t: Vec<f64> = self
            .offsets
            .iter()
            .flat_map(|e| {
                points
                    .iter()
                    .filter_map(move |&x| self.motion.time_at(x + e))
            })
            .filter(|t| *t > 0.0)
            .collect();
        t.sort_by(f64::total_cmp);
        t.dedup();
        t
    }

    /// Times where a wheelset enters or leaves the span.
    pub fn event_times(&self) -> Vec<f64> {
        self.passing_times(&[0.0, self.beam.params().length])
    }

    /// The banded factor of a M_b + b C_b + c K_b (cached).
    fn factor(&mut self, a: f64, b: f64, c: f64) -> Result<usize> {
        let key = [a.to_bits(), b.to_bits(), c.to_bits()];
        if let Some(i) = self.cache.iter().position(|(k, _)| *k == key) {
            return Ok(i);
        }
        let [m, cm, k] = &self.mats;
        let f = SymBanded::combine(a, m, b, cm, c, k)?
            .cholesky()
            .map_err(|e| Error::Solver(format!("effective bridge matrix: {e}")))?;
        if self.cache.len() >= CACHE {
            self.cache.remove(0);
        }
        self.cache.push((key, f));
        Ok(self.cache.len() - 1)
    }

    /// Car c's block of a M + b C + c K in the mode: D = a M + b C + c (K + k_h Σ e eᵀ).
    fn car_block(&self, car: usize, (a, b, c): (f64, f64, f64)) -> CarMatrix {
        let mut d = self.car_c * b + self.car_k * c;
        for i in 0..N_DOF {
            d[(i, i)] += a * self.car_m[i];
        }
        for k in 0..N_WHEELS {
            if self.pressing[N_WHEELS * car + k] {
                d[(WHEEL_DOF + k, WHEEL_DOF + k)] += c * self.car.k_h;
            }
        }
        d
    }
}

/// Checks the train: 1..=[`MAX_CARS`] cars, consecutive cars at least a wheelbase apart.
pub fn check_train(car: &RailCarParams, cars: usize, car_length: f64) -> Result<()> {
    if !(1..=MAX_CARS).contains(&cars) {
        return Err(Error::param(
            "cars",
            format!("must be in 1..={MAX_CARS}, got {cars}"),
        ));
    }
    if cars > 1 {
        check_positive("car_length", car_length)?;
        if car_length < car.wheelbase() {
            return Err(Error::param(
                "car_length",
                format!(
                    "{car_length} m between the front wheelsets of two cars is shorter than a \
                     car's wheelbase 2 (L_c + L_t) = {} m: the cars would overlap",
                    car.wheelbase()
                ),
            ));
        }
    }
    Ok(())
}

/// The largest static midspan deflection of a simply supported Euler–Bernoulli beam under axle
/// loads `p` at `offsets` behind the first (m), over every position of the train: the beam's
/// influence line P a (3L² − 4a²)/(48 EI) (a ≤ L/2, symmetric), sampled on 4000 positions of the
/// first axle and refined by golden section around the best.
pub fn static_midspan_peak(bridge: &BridgeParams, offsets: &[f64], p: f64) -> f64 {
    let (l, ei) = (bridge.length, bridge.ei());
    let influence = |a: f64| {
        if !(0.0..=l).contains(&a) {
            return 0.0;
        }
        let a = a.min(l - a);
        a * (3.0 * l * l - 4.0 * a * a) / (48.0 * ei)
    };
    let at = |x: f64| p * offsets.iter().map(|e| influence(x - e)).sum::<f64>();
    let end = l + offsets.iter().fold(0.0f64, |m, e| m.max(*e));
    let n = 4000;
    let dx = end / n as f64;
    let best = (0..=n)
        .map(|i| i as f64 * dx)
        .max_by(|a, b| at(*a).total_cmp(&at(*b)))
        .unwrap_or(0.0);
    let (mut a, mut b) = ((best - dx).max(0.0), (best + dx).min(end));
    let r = 0.5 * (5f64.sqrt() - 1.0);
    for _ in 0..60 {
        let (c, d) = (b - r * (b - a), a + r * (b - a));
        if at(c) > at(d) {
            b = d;
        } else {
            a = c;
        }
    }
    at(best).max(at(0.5 * (a + b)))
}

impl Switched for RailCarSystem {
    fn n_contacts(&self) -> usize {
        self.offsets.len()
    }
    fn gaps(&self, t: f64, y: &[f64], out: &mut [f64]) {
        self.gaps_of(t, y, out)
    }
    fn pressing(&self, k: usize) -> bool {
        self.pressing[k]
    }
    fn set_pressing(&mut self, k: usize, on: bool) {
        self.pressing[k] = on;
    }
}

impl OdeProblem for RailCarSystem {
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
        self.passing_times(&self.beam.kinks())
    }
}

impl SecondOrderProblem for RailCarSystem {
    fn dim(&self) -> usize {
        self.n_dof()
    }
    fn mass_mul(&self, _t: f64, x: &[f64], out: &mut [f64]) {
        let nb = self.n_beam();
        self.mats[0].mul(&x[..nb], &mut out[..nb]);
        for i in nb..x.len() {
            out[i] = self.car_m[(i - nb) % N_DOF] * x[i];
        }
    }
    fn damping_mul(&self, _t: f64, x: &[f64], out: &mut [f64]) {
        let nb = self.n_beam();
        self.mats[1].mul(&x[..nb], &mut out[..nb]);
        self.cars_mul(&self.car_c, x, out);
    }
    fn stiffness_mul(&self, t: f64, x: &[f64], out: &mut [f64]) {
        let nb = self.n_beam();
        self.mats[2].mul(&x[..nb], &mut out[..nb]);
        self.cars_mul(&self.car_k, x, out);
        let s = self.shapes(t);
        for (j, shape) in s.1.iter().enumerate() {
            if !self.pressing[j] {
                continue;
            }
            let r = self.wheel_dof(j);
            let rel = self.car.k_h * (x[r] - shape.dot(&x[..nb]));
            shape.add_to(-rel, &mut out[..nb]);
            out[r] += rel;
        }
    }
    fn load(&self, t: f64, out: &mut [f64]) {
        let nb = self.n_beam();
        out.fill(0.0);
        let s = self.shapes(t);
        for (j, shape) in s.1.iter().enumerate() {
            if self.pressing[j] {
                shape.add_to(self.p_k, &mut out[..nb]);
            } else {
                out[self.wheel_dof(j)] += self.p_k;
            }
        }
    }
    /// Solves (a M + b C + c K) x = rhs in the mode (see the module documentation).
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
        let nb = self.n_beam();
        // The cars: x_v = D⁻¹ f_v, and D⁻¹ e_r for every wheelset.
        let mut dinv_e = Vec::with_capacity(self.cars());
        for car in 0..self.cars() {
            let o = self.car_dof(car);
            let lu = self.car_block(car, (a, b, c)).lu();
            let singular =
                || Error::Solver(format!("singular block of car {} at t = {t}", car + 1));
            let f = CarVector::from_column_slice(&rhs[o..o + N_DOF]);
            x[o..o + N_DOF].copy_from_slice(lu.solve(&f).ok_or_else(singular)?.as_slice());
            let cols: [CarVector; N_WHEELS] = std::array::from_fn(|k| {
                let mut e = CarVector::zeros();
                e[WHEEL_DOF + k] = 1.0;
                lu.solve(&e).unwrap_or(e * f64::NAN)
            });
            dinv_e.push(cols);
        }
        let fac = &self.cache[fi].1;
        x[..nb].copy_from_slice(&rhs[..nb]);
        fac.solve_in_place(&mut x[..nb]);
        let kappa = c * self.car.k_h;
        let s = self.shapes(t);
        let act: Vec<usize> = (0..self.offsets.len())
            .filter(|&j| self.pressing[j] && !s.1[j].is_empty())
            .collect();
        if act.is_empty() || kappa == 0.0 {
            return Ok(());
        }
        let z: Vec<Vec<f64>> = act
            .iter()
            .map(|&j| {
                let mut z = vec![0.0; nb];
                s.1[j].add_to(1.0, &mut z);
                fac.solve_in_place(&mut z);
                z
            })
            .collect();
        let m = act.len();
        let g = DMatrix::from_fn(m, m, |i, j| s.1[act[i]].dot(&z[j]));
        let w = DMatrix::from_fn(m, m, |i, j| {
            let (ji, jj) = (act[i], act[j]);
            if ji / N_WHEELS == jj / N_WHEELS {
                dinv_e[jj / N_WHEELS][jj % N_WHEELS][WHEEL_DOF + ji % N_WHEELS]
            } else {
                0.0
            }
        });
        let ev = DVector::from_fn(m, |i, _| x[self.wheel_dof(act[i])]);
        let ny0 = DVector::from_fn(m, |i, _| s.1[act[i]].dot(&x[..nb]));
        let h = DMatrix::identity(m, m) + &g * (DMatrix::identity(m, m) - &w * kappa) * kappa;
        let sv = h
            .lu()
            .solve(&(ny0 + &g * ev * kappa))
            .filter(|v| v.iter().all(|x| x.is_finite()))
            .ok_or_else(|| Error::Solver(format!("singular contact system at t = {t}")))?;
        for (i, &j) in act.iter().enumerate() {
            let o = self.car_dof(j / N_WHEELS);
            let col = &dinv_e[j / N_WHEELS][j % N_WHEELS];
            for r in 0..N_DOF {
                x[o + r] += kappa * sv[i] * col[r];
            }
        }
        for (i, &j) in act.iter().enumerate() {
            let coef = kappa * (sv[i] - x[self.wheel_dof(j)]);
            x[..nb]
                .iter_mut()
                .zip(&z[i])
                .for_each(|(xb, zi)| *xb -= coef * zi);
        }
        Ok(())
    }
    fn breakpoints(&self) -> Vec<f64> {
        self.event_times()
    }
}

impl RailCarSystem {
    /// out_v += M x_v for each car's block `m` (C or K).
    fn cars_mul(&self, m: &CarMatrix, x: &[f64], out: &mut [f64]) {
        let nb = self.n_beam();
        for c in 0..self.cars() {
            let o = nb + N_DOF * c;
            let v = m * CarVector::from_column_slice(&x[o..o + N_DOF]);
            out[o..o + N_DOF].copy_from_slice(v.as_slice());
        }
    }
}
