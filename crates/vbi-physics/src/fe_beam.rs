//! Finite-element bridge: planar Euler–Bernoulli beam of cubic Hermite elements (2 DOF per node,
//! w and θ = w'), consistent mass, simply supported ends, damping C = α M + β K (α = c/m by default,
//! which reproduces the modal model's mass-proportional c; or Rayleigh from two damping ratios).
//!
//! Free DOFs are ordered node by node (θ_0, w_1, θ_1, …, w_{N−1}, θ_{N−1}, θ_N); the constrained
//! w_0 = w_N = 0 are dropped. The matrices are banded (half-bandwidth 3). A moving contact acts
//! through the Hermite shape functions of the element under it, see [`FeBeam::contact_shape`].

use std::f64::consts::PI;

use super::bridge::BridgeParams;
use vbi_core::{check_non_negative, check_positive, Error, Result};
use vbi_solvers::banded::{BandedCholesky, SymBanded};

/// Largest number of elements accepted.
pub const MAX_ELEMENTS: usize = 100_000;

/// How the FE bridge is damped.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub enum FeDamping {
    /// The bridge's own damping: C = (c/m) M, every mode with the modal model's damping rate c/m
    /// (seed Table 1's c); when the bridge gives `zeta` instead, Rayleigh damping with that ratio at
    /// the first mode and at mode max(2, n_modes) (the ratio is exact at those two, lower between).
    #[default]
    MassProportional,
    /// C = α M + β K with damping ratios ζ_1, ζ_2 at frequencies f_1, f_2 (Hz).
    Rayleigh { zeta: [f64; 2], freq_hz: [f64; 2] },
}

impl FeDamping {
    /// (α, β) of C = α M + β K for a beam of parameters `p`.
    pub fn coefficients(&self, p: &BridgeParams) -> Result<(f64, f64)> {
        match *self {
            FeDamping::MassProportional => match p.zeta {
                None => Ok((p.damping / p.mass_per_length, 0.0)),
                Some(z) => {
                    let f = |n: usize| p.omega(n) / (2.0 * PI);
                    FeDamping::Rayleigh {
                        zeta: [z, z],
                        freq_hz: [f(1), f(p.n_modes.max(2))],
                    }
                    .coefficients(p)
                }
            },
            FeDamping::Rayleigh { zeta, freq_hz } => {
                for i in 0..2 {
                    check_non_negative(&format!("rayleigh.zeta{}", i + 1), zeta[i])?;
                    check_positive(&format!("rayleigh.f{}", i + 1), freq_hz[i])?;
                }
                let (w1, w2) = (2.0 * PI * freq_hz[0], 2.0 * PI * freq_hz[1]);
                if (w2 - w1).abs() <= 1e-9 * w1.max(w2) {
                    return Err(Error::param(
                        "rayleigh.f2",
                        "must differ from rayleigh.f1".to_string(),
                    ));
                }
                // ζ(ω) = α/(2ω) + β ω/2 through both points.
                let den = w2 * w2 - w1 * w1;
                let alpha = 2.0 * w1 * w2 * (zeta[0] * w2 - zeta[1] * w1) / den;
                let beta = 2.0 * (zeta[1] * w2 - zeta[0] * w1) / den;
                if alpha < 0.0 || beta < 0.0 {
                    return Err(Error::param(
                        "rayleigh",
                        format!("gives a negative coefficient (alpha = {alpha:e}, beta = {beta:e}); choose ratios that grow less than the frequencies"),
                    ));
                }
                Ok((alpha, beta))
            }
        }
    }
}

/// Options of the FE bridge.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FeOptions {
    /// Number of elements (≥ 2).
    pub elements: usize,
    pub damping: FeDamping,
}

impl Default for FeOptions {
    /// 60 elements (the seed's SOFiSTiK model), mass-proportional damping.
    fn default() -> Self {
        FeOptions {
            elements: 60,
            damping: FeDamping::MassProportional,
        }
    }
}

/// The shape-function vector of a point x on the beam: up to four free DOFs with the values N_i(x)
/// and the slopes N_i'(x). Empty off the span (rigid track).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContactShape {
    pub idx: [usize; 4],
    pub n: [f64; 4],
    pub dn: [f64; 4],
    pub len: usize,
}

impl ContactShape {
    /// Σ N_i x_i.
    pub fn dot(&self, x: &[f64]) -> f64 {
        (0..self.len).map(|k| self.n[k] * x[self.idx[k]]).sum()
    }
    /// Σ N_i' x_i.
    pub fn dot_slope(&self, x: &[f64]) -> f64 {
        (0..self.len).map(|k| self.dn[k] * x[self.idx[k]]).sum()
    }
    /// out += s · N.
    pub fn add_to(&self, s: f64, out: &mut [f64]) {
        for k in 0..self.len {
            out[self.idx[k]] += s * self.n[k];
        }
    }
}

/// Shape-function derivatives 0..=3 at a point, see [`FeBeam::shape_derivatives`].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ShapeDerivatives {
    pub idx: [usize; 4],
    pub d: [[f64; 4]; 4],
    pub len: usize,
}

/// The assembled FE beam.
#[derive(Clone, Debug)]
pub struct FeBeam {
    params: BridgeParams,
    n_el: usize,
    le: f64,
    mass: SymBanded,
    stiff: SymBanded,
    damp: SymBanded,
    alpha: f64,
    beta: f64,
}

impl FeBeam {
    /// Assembles the beam of `params` (its `n_modes` is ignored) with `opts`.
    pub fn new(params: &BridgeParams, opts: &FeOptions) -> Result<Self> {
        let mut params = params.clone();
        params.n_modes = 1;
        params.validate("bridge.")?;
        if opts.elements < 2 || opts.elements > MAX_ELEMENTS {
            return Err(Error::param(
                "elements",
                format!("must be in 2..={MAX_ELEMENTS}, got {}", opts.elements),
            ));
        }
        let (alpha, beta) = opts.damping.coefficients(&params)?;
        let n_el = opts.elements;
        let le = params.length / n_el as f64;
        let nd = 2 * n_el;
        let mut mass = SymBanded::zeros(nd, 3);
        let mut stiff = SymBanded::zeros(nd, 3);
        let (ke, me) = element_matrices(params.ei(), params.mass_per_length, le);
        for e in 0..n_el {
            let dofs = element_dofs(n_el, e);
            for a in 0..4 {
                let Some(i) = dofs[a] else { continue };
                for b in 0..=a {
                    let Some(j) = dofs[b] else { continue };
                    mass.add(i, j, me[a][b])?;
                    stiff.add(i, j, ke[a][b])?;
                }
            }
        }
        let damp = SymBanded::combine(alpha, &mass, beta, &stiff, 0.0, &stiff)?;
        Ok(FeBeam {
            params,
            n_el,
            le,
            mass,
            stiff,
            damp,
            alpha,
            beta,
        })
    }

    pub fn params(&self) -> &BridgeParams {
        &self.params
    }
    /// Number of elements.
    pub fn elements(&self) -> usize {
        self.n_el
    }
    /// Number of free DOFs (2 N).
    pub fn n_dof(&self) -> usize {
        2 * self.n_el
    }
    /// Element length (m).
    pub fn element_length(&self) -> f64 {
        self.le
    }
    pub fn mass(&self) -> &SymBanded {
        &self.mass
    }
    pub fn stiffness(&self) -> &SymBanded {
        &self.stiff
    }
    pub fn damping(&self) -> &SymBanded {
        &self.damp
    }
    /// (α, β) of C = α M + β K.
    pub fn rayleigh_coefficients(&self) -> (f64, f64) {
        (self.alpha, self.beta)
    }
    /// True when `x` lies on the span [0, L].
    pub fn on_span(&self, x: f64) -> bool {
        (0.0..=self.params.length).contains(&x)
    }
    /// Positions of the nodes strictly inside the span.
    pub fn inner_nodes(&self) -> impl Iterator<Item = f64> + '_ {
        (1..self.n_el).map(move |j| j as f64 * self.le)
    }

    /// Hermite shape functions of the element under x (and their x-derivatives); empty off the span.
    pub fn contact_shape(&self, x: f64) -> ContactShape {
        let d = self.shape_derivatives(x);
        ContactShape {
            idx: d.idx,
            n: d.d[0],
            dn: d.d[1],
            len: d.len,
        }
    }

    /// The free DOFs under x and the x-derivatives 0..=3 of their Hermite shape functions
    /// (`d[j][k]` = d^j N_k/dx^j); `len` = 0 off the span.
    pub fn shape_derivatives(&self, x: f64) -> ShapeDerivatives {
        let mut s = ShapeDerivatives::default();
        if !self.on_span(x) {
            return s;
        }
        let e = ((x / self.le).floor() as usize).min(self.n_el - 1);
        let l = self.le;
        let xi = ((x - e as f64 * l) / l).clamp(0.0, 1.0);
        let (x2, x3) = (xi * xi, xi * xi * xi);
        let all = [
            [
                1.0 - 3.0 * x2 + 2.0 * x3,
                l * (xi - 2.0 * x2 + x3),
                3.0 * x2 - 2.0 * x3,
                l * (x3 - x2),
            ],
            [
                (6.0 * x2 - 6.0 * xi) / l,
                1.0 - 4.0 * xi + 3.0 * x2,
                (6.0 * xi - 6.0 * x2) / l,
                3.0 * x2 - 2.0 * xi,
            ],
            [
                (12.0 * xi - 6.0) / (l * l),
                (6.0 * xi - 4.0) / l,
                (6.0 - 12.0 * xi) / (l * l),
                (6.0 * xi - 2.0) / l,
            ],
            [
                12.0 / (l * l * l),
                6.0 / (l * l),
                -12.0 / (l * l * l),
                6.0 / (l * l),
            ],
        ];
        for (a, d) in element_dofs(self.n_el, e).iter().enumerate() {
            if let Some(i) = d {
                s.idx[s.len] = *i;
                for j in 0..4 {
                    s.d[j][s.len] = all[j][a];
                }
                s.len += 1;
            }
        }
        s
    }

    /// Deflection w(x) interpolated from the DOF vector `d` (zero off the span).
    pub fn deflection(&self, d: &[f64], x: f64) -> f64 {
        self.contact_shape(x).dot(d)
    }

    /// Static deflection under point loads: K d = Σ N(x_j) F_j.
    pub fn static_solution(&self, loads: &[super::PointLoad]) -> Result<Vec<f64>> {
        let mut f = vec![0.0; self.n_dof()];
        for l in loads {
            self.contact_shape(l.x).add_to(l.force, &mut f);
        }
        self.stiff.cholesky()?.solve_in_place(&mut f);
        Ok(f)
    }

    /// Factor of M (for accelerations of the first-order form).
    pub fn mass_factor(&self) -> Result<BandedCholesky> {
        self.mass.cholesky()
    }

    /// Largest natural circular frequency (rad/s), by power iteration on M⁻¹K (an upper estimate
    /// within a few per cent); limits explicit steppers.
    pub fn omega_max_estimate(&self) -> Result<f64> {
        let mf = self.mass.cholesky()?;
        let n = self.n_dof();
        let mut x: Vec<f64> = (0..n).map(|i| if i % 4 < 2 { 1.0 } else { -1.0 }).collect();
        let mut y = vec![0.0; n];
        let mut lambda = 0.0;
        for _ in 0..200 {
            self.stiff.mul(&x, &mut y);
            mf.solve_in_place(&mut y);
            let norm = y.iter().map(|v| v * v).sum::<f64>().sqrt();
            let xn = x.iter().map(|v| v * v).sum::<f64>().sqrt();
            let new = norm / xn;
            x.iter_mut().zip(&y).for_each(|(a, b)| *a = b / norm);
            if (new - lambda).abs() < 1e-6 * new {
                lambda = new;
                break;
            }
            lambda = new;
        }
        Ok(lambda.sqrt() * 1.05)
    }

    /// Natural frequencies (rad/s, ascending) and M-orthonormal modes (columns) by a dense
    /// generalized eigen-solution (K Φ = M Φ Ω², via the Cholesky factor of M). O(n³): meant for
    /// up to a few hundred elements.
    pub fn eigen(&self) -> Result<(Vec<f64>, nalgebra::DMatrix<f64>)> {
        let mf = self.mass.cholesky()?;
        Ok(self.eigen_with(&mf))
    }

    /// [`FeBeam::eigen`] with the factor of M already at hand (then it cannot fail).
    pub fn eigen_with(&self, mf: &BandedCholesky) -> (Vec<f64>, nalgebra::DMatrix<f64>) {
        let n = self.n_dof();
        // Y = L⁻¹ K, then A = L⁻¹ Yᵀ = L⁻¹ K L⁻ᵀ (K symmetric).
        let k = self.stiff.to_dense();
        let mut y = nalgebra::DMatrix::zeros(n, n);
        let mut col = vec![0.0; n];
        for j in 0..n {
            col.copy_from_slice(k.column(j).as_slice());
            mf.forward_in_place(&mut col);
            y.column_mut(j).copy_from_slice(&col);
        }
        let yt = y.transpose();
        let mut a = nalgebra::DMatrix::zeros(n, n);
        for j in 0..n {
            col.copy_from_slice(yt.column(j).as_slice());
            mf.forward_in_place(&mut col);
            a.column_mut(j).copy_from_slice(&col);
        }
        let a = (&a + a.transpose()) * 0.5;
        let eig = nalgebra::SymmetricEigen::new(a);
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&i, &j| eig.eigenvalues[i].total_cmp(&eig.eigenvalues[j]));
        let omegas = order
            .iter()
            .map(|&i| eig.eigenvalues[i].max(0.0).sqrt())
            .collect();
        // Φ = L⁻ᵀ V: M-orthonormal.
        let mut phi = nalgebra::DMatrix::zeros(n, n);
        for (c, &i) in order.iter().enumerate() {
            col.copy_from_slice(eig.eigenvectors.column(i).as_slice());
            mf.backward_in_place(&mut col);
            phi.column_mut(c).copy_from_slice(&col);
        }
        (omegas, phi)
    }
}

impl FeBeam {
    /// The eigen-solution of this uniform simply supported mesh in closed form, O(N²): the modes
    /// are w_j = A sin(jκ), θ_j = B cos(jκ) at node j with κ = kπ/N. For k = 1..N−1 the assembled
    /// equations reduce to a 2×2 generalized eigenproblem in (A, B) (two branches); k = 0 and k = N
    /// are rotation-only modes (w = 0). The supports' half rows are satisfied by symmetry. Returns
    /// ascending ω and M-orthonormal modes, the same as [`FeBeam::eigen`] (tested against it).
    pub fn eigen_uniform(&self) -> (Vec<f64>, Vec<Vec<f64>>) {
        let n = self.n_el;
        let l = self.le;
        let ei = self.params.ei();
        let m = self.params.mass_per_length;
        let (kf, mf) = (ei / l.powi(3), m * l / 420.0);
        let nd = self.n_dof();
        let mut modes: Vec<(f64, Vec<f64>)> = Vec::with_capacity(nd);
        let build = |kappa: f64, a: f64, b: f64| -> Vec<f64> {
            let mut d = vec![0.0; nd];
            for j in 0..=n {
                let (sj, cj) = (j as f64 * kappa).sin_cos();
                let t = if j < n { 2 * j } else { nd - 1 };
                d[t] = b * cj;
                if j > 0 && j < n {
                    d[2 * j - 1] = a * sj;
                }
            }
            d
        };
        // Rotation-only modes: κ = 0 (θ uniform) and κ = π (θ alternating).
        modes.push((kf * 12.0 / (mf * 2.0), build(0.0, 0.0, 1.0)));
        modes.push((kf * 4.0 / (mf * 14.0), build(PI, 0.0, 1.0)));
        for k in 1..n {
            let kappa = k as f64 * PI / n as f64;
            let (s, c) = kappa.sin_cos();
            let k11 = kf * 24.0 * (1.0 - c);
            let k12 = -kf * 12.0 * l * s;
            let k22 = kf * l * l * (8.0 + 4.0 * c);
            let m11 = mf * (312.0 + 108.0 * c);
            let m12 = mf * 26.0 * l * s;
            let m22 = mf * l * l * (8.0 - 6.0 * c);
            // det(K − λM) = qa λ² + qb λ + qc, roots by the cancellation-free pair of formulas.
            let qa = m11 * m22 - m12 * m12;
            let qb = -(k11 * m22 + k22 * m11 - 2.0 * k12 * m12);
            let qc = k11 * k22 - k12 * k12;
            let disc = (qb * qb - 4.0 * qa * qc).max(0.0).sqrt();
            let big = (-qb + disc) / (2.0 * qa);
            let small = qc / (qa * big);
            for lam in [small, big] {
                // A null vector of the 2×2 K − λM from its better-conditioned row.
                let r1 = (k11 - lam * m11, k12 - lam * m12);
                let r2 = (k12 - lam * m12, k22 - lam * m22);
                let (a, b) = if r1.0.hypot(r1.1) >= r2.0.hypot(r2.1) {
                    (-r1.1, r1.0)
                } else {
                    (-r2.1, r2.0)
                };
                modes.push((lam, build(kappa, a, b)));
            }
        }
        let mut out: Vec<(f64, Vec<f64>)> = modes
            .into_iter()
            .map(|(lam, mut d)| {
                let mut md = vec![0.0; nd];
                self.mass.mul(&d, &mut md);
                let norm = d.iter().zip(&md).map(|(x, y)| x * y).sum::<f64>().sqrt();
                d.iter_mut().for_each(|x| *x /= norm);
                (lam.max(0.0).sqrt(), d)
            })
            .collect();
        out.sort_by(|a, b| a.0.total_cmp(&b.0));
        out.into_iter().unzip()
    }
}

/// Free-DOF indices of the four element DOFs (w_e, θ_e, w_{e+1}, θ_{e+1}); None where constrained.
fn element_dofs(n_el: usize, e: usize) -> [Option<usize>; 4] {
    let w = |j: usize| (j > 0 && j < n_el).then(|| 2 * j - 1);
    let t = |j: usize| if j < n_el { 2 * j } else { 2 * n_el - 1 };
    [w(e), Some(t(e)), w(e + 1), Some(t(e + 1))]
}

/// Element stiffness and consistent mass of a Hermite beam element of length l.
fn element_matrices(ei: f64, m: f64, l: f64) -> ([[f64; 4]; 4], [[f64; 4]; 4]) {
    let k = ei / l.powi(3);
    let l2 = l * l;
    let ke = [
        [12.0 * k, 6.0 * l * k, -12.0 * k, 6.0 * l * k],
        [6.0 * l * k, 4.0 * l2 * k, -6.0 * l * k, 2.0 * l2 * k],
        [-12.0 * k, -6.0 * l * k, 12.0 * k, -6.0 * l * k],
        [6.0 * l * k, 2.0 * l2 * k, -6.0 * l * k, 4.0 * l2 * k],
    ];
    let c = m * l / 420.0;
    let me = [
        [156.0 * c, 22.0 * l * c, 54.0 * c, -13.0 * l * c],
        [22.0 * l * c, 4.0 * l2 * c, 13.0 * l * c, -3.0 * l2 * c],
        [54.0 * c, 13.0 * l * c, 156.0 * c, -22.0 * l * c],
        [-13.0 * l * c, -3.0 * l2 * c, -22.0 * l * c, 4.0 * l2 * c],
    ];
    (ke, me)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::PointLoad;

    fn beam(n: usize) -> FeBeam {
        FeBeam::new(
            &BridgeParams::default(),
            &FeOptions {
                elements: n,
                ..Default::default()
            },
        )
        .unwrap()
    }

    /// Exact deflection of a simply supported beam under P at a (Euler–Bernoulli closed form).
    fn exact_point_load(p: &BridgeParams, force: f64, a: f64, x: f64) -> f64 {
        let l = p.length;
        let (a, b, x) = if x <= a {
            (a, l - a, x)
        } else {
            (l - a, a, l - x)
        };
        let _ = a;
        force * b * x * (l * l - b * b - x * x) / (6.0 * l * p.ei())
    }

    #[test]
    fn static_midspan_force_gives_pl3_over_48ei() {
        let p = BridgeParams::default();
        let force = 17_000.0 * 9.81;
        for n in [60, 2, 8] {
            let b = beam(n);
            let d = b
                .static_solution(&[PointLoad {
                    x: p.length / 2.0,
                    force,
                }])
                .unwrap();
            let w = b.deflection(&d, p.length / 2.0);
            let exact = p.static_midspan(force);
            let rel = (w - exact).abs() / exact;
            eprintln!("static midspan, {n} elements: {w:.9e} m vs {exact:.9e} m, rel {rel:.2e}");
            assert!(rel < 1e-6, "{n} elements: rel error {rel:e}");
        }
        // docs/design.md §1: M g L³/(48 E I) = 5.62 mm.
        assert!((p.static_midspan(force) - 5.62e-3).abs() < 5e-6);
    }

    #[test]
    fn static_off_node_force_is_exact_at_the_nodes() {
        // Hermite elements with consistent loads give exact nodal values for any point load.
        let p = BridgeParams::default();
        let b = beam(7);
        let a = 0.37 * p.length;
        let d = b
            .static_solution(&[PointLoad { x: a, force: 1e5 }])
            .unwrap();
        for x in b.inner_nodes() {
            let exact = exact_point_load(&p, 1e5, a, x);
            assert!(
                (b.deflection(&d, x) - exact).abs() < 1e-9 * exact.abs(),
                "x = {x}"
            );
        }
    }

    #[test]
    fn first_three_frequencies_match_the_exact_beam() {
        let p = BridgeParams::default();
        let b = beam(60);
        let (om, phi) = b.eigen().unwrap();
        for n in 1..=3 {
            let exact = p.omega(n);
            let rel = (om[n - 1] - exact).abs() / exact;
            eprintln!(
                "f{n}: FE {:.6} Hz, exact {:.6} Hz, rel {rel:.2e}",
                om[n - 1] / (2.0 * PI),
                exact / (2.0 * PI)
            );
            assert!(rel < 1e-3, "mode {n}: rel error {rel:e}");
        }
        // The modes are M-orthonormal.
        let g = phi.transpose() * b.mass().to_dense() * &phi;
        for i in 0..5 {
            for j in 0..5 {
                let e = if i == j { 1.0 } else { 0.0 };
                assert!((g[(i, j)] - e).abs() < 1e-9);
            }
        }
        // Coarse meshes are stiffer (consistent mass: upper bounds), converging as h⁴.
        let e4 = beam(4).eigen().unwrap().0[0] / p.omega(1) - 1.0;
        let e8 = beam(8).eigen().unwrap().0[0] / p.omega(1) - 1.0;
        assert!(e4 > 0.0 && e8 > 0.0);
        let order = (e4 / e8).log2();
        assert!((3.7..4.3).contains(&order), "order {order}");
    }

    #[test]
    fn shape_functions_interpolate_cubics_exactly() {
        let p = BridgeParams::default();
        let l = p.length;
        let b = beam(5);
        // f(x) = x (L − x)(x + 1) vanishes at both supports.
        let f = |x: f64| x * (l - x) * (x + 1.0);
        let df = |x: f64| (l - x) * (x + 1.0) - x * (x + 1.0) + x * (l - x);
        let mut d = vec![0.0; b.n_dof()];
        for j in 0..=5 {
            let x = j as f64 * b.element_length();
            let s = b.contact_shape(x);
            // Node j's θ DOF and (if free) w DOF.
            let t = if j < 5 { 2 * j } else { 9 };
            d[t] = df(x);
            if j > 0 && j < 5 {
                d[2 * j - 1] = f(x);
            }
            assert!(s.len > 0);
        }
        for k in 0..=37 {
            let x = k as f64 * l / 37.0;
            let s = b.contact_shape(x);
            assert!((s.dot(&d) - f(x)).abs() < 1e-9 * 1e3, "x = {x}");
            assert!((s.dot_slope(&d) - df(x)).abs() < 1e-9 * 1e2, "x = {x}");
        }
        assert_eq!(b.contact_shape(-0.01).len, 0);
        assert_eq!(b.contact_shape(l + 0.01).len, 0);
    }

    #[test]
    fn damping_choices() {
        let p = BridgeParams::default();
        let (a, b) = FeDamping::MassProportional.coefficients(&p).unwrap();
        assert_eq!((a, b), (p.damping / p.mass_per_length, 0.0));
        let r = FeDamping::Rayleigh {
            zeta: [0.01, 0.03],
            freq_hz: [4.0, 40.0],
        };
        let (a, b) = r.coefficients(&p).unwrap();
        for (z, f) in [(0.01, 4.0), (0.03, 40.0)] {
            let w = 2.0 * PI * f;
            assert!((a / (2.0 * w) + b * w / 2.0 - z).abs() < 1e-12);
        }
        let bad = FeDamping::Rayleigh {
            zeta: [0.05, 0.001],
            freq_hz: [4.0, 40.0],
        };
        assert!(bad.coefficients(&p).is_err());
        let opts = FeOptions {
            elements: 1,
            ..Default::default()
        };
        let e = FeBeam::new(&p, &opts).unwrap_err().to_string();
        assert!(e.contains("elements"), "{e}");
    }

    #[test]
    fn closed_form_eigen_solution_equals_the_dense_one() {
        for n in [2, 3, 8, 25] {
            let b = beam(n);
            let (om_d, _) = b.eigen().unwrap();
            let (om, phi) = b.eigen_uniform();
            assert_eq!(om.len(), b.n_dof());
            let nd = b.n_dof();
            for (i, (w, wd)) in om.iter().zip(&om_d).enumerate() {
                assert!((w - wd).abs() < 1e-9 * wd, "{n} el., mode {i}: {w} vs {wd}");
            }
            // K φ = ω² M φ and Φᵀ M Φ = I.
            let (mut kp, mut mp) = (vec![0.0; nd], vec![0.0; nd]);
            for (i, p) in phi.iter().enumerate() {
                b.stiffness().mul(p, &mut kp);
                b.mass().mul(p, &mut mp);
                let res = kp
                    .iter()
                    .zip(&mp)
                    .map(|(k, m)| (k - om[i] * om[i] * m).abs())
                    .fold(0.0, f64::max);
                let scale = mp.iter().fold(0.0_f64, |a, m| a.max(m.abs())) * om[i] * om[i];
                assert!(res < 1e-9 * scale, "{n} el., mode {i}: residual {res:e}");
                for (j, q) in phi.iter().enumerate().take(i + 1) {
                    b.mass().mul(q, &mut mp);
                    let g: f64 = p.iter().zip(&mp).map(|(x, y)| x * y).sum();
                    let e = if i == j { 1.0 } else { 0.0 };
                    assert!((g - e).abs() < 1e-9, "{n} el., ({i},{j}): {g}");
                }
            }
        }
    }

    #[test]
    fn omega_max_estimate_bounds_the_spectrum() {
        let b = beam(10);
        let (om, _) = b.eigen().unwrap();
        let top = *om.last().unwrap();
        let est = b.omega_max_estimate().unwrap();
        assert!(est >= top && est < 1.2 * top, "{est} vs {top}");
    }
}
