//! Newmark-β alone, against exact solutions: the average-acceleration scheme reproduces its own
//! discrete solution (a rotation by 2 atan(ωh/2) per step), converges with order 2, conserves the
//! energy of an undamped linear system to round-off (also through the dense adapter, 2 DOF) and
//! dissipates it with damping, keeps equilibrium at every output, lands on breakpoints exactly,
//! and checks its parameters.

mod common;

use common::{order, Sdof};
use nalgebra::{DMatrix, DVector};
use vbi_solvers::newmark::{self, Dense, DenseSecondOrder, Params};
use vbi_solvers::Grid;

const AVERAGE: Params = Params {
    beta: 0.25,
    gamma: 0.5,
};

/// (t, u, v, a) at every grid point of the free oscillator from u = 1, v = 0.
fn free(omega: f64, zeta: f64, t_end: f64, n: usize) -> Vec<(f64, f64, f64, f64)> {
    let grid = Grid::new(0.0, t_end, t_end / n as f64).unwrap();
    let mut out = Vec::new();
    let mut p = Sdof::free(omega, zeta);
    newmark::integrate(&mut p, AVERAGE, &[1.0], &[0.0], &grid, 1, |t, u, v, a| {
        out.push((t, u[0], v[0], a[0]))
    })
    .unwrap();
    out
}

#[test]
fn average_acceleration_is_a_rotation_by_two_atan_half_omega_h() {
    let (omega, h) = (2.0 * std::f64::consts::PI, 0.05);
    let theta = 2.0 * (0.5 * omega * h).atan();
    for (n, &(_, u, v, _)) in free(omega, 0.0, 1000.0 * h, 1000).iter().enumerate() {
        let (s, c) = (n as f64 * theta).sin_cos();
        assert!((u - c).abs() < 1e-11, "step {n}: u = {u}, cos = {c}");
        assert!(
            (v / omega + s).abs() < 1e-11,
            "step {n}: v/ω = {}, −sin = {}",
            v / omega,
            -s
        );
    }
}

#[test]
fn order_two_undamped_and_damped() {
    let omega = 2.0 * std::f64::consts::PI;
    for zeta in [0.0, 0.1] {
        let p = common::Oscillator { omega, zeta };
        let e: Vec<f64> = [100, 200, 400, 800]
            .iter()
            .map(|&n| {
                free(omega, zeta, 2.0, n)
                    .iter()
                    .map(|&(t, u, _, _)| (u - p.exact(t)[0]).abs())
                    .fold(0.0, f64::max)
            })
            .collect();
        for w in e.windows(2) {
            let q = order(w[0], w[1]);
            assert!((q - 2.0).abs() < 0.05, "zeta {zeta}: order {q} from {e:?}");
        }
    }
}

#[test]
fn undamped_energy_is_conserved_and_damping_only_removes_it() {
    let omega = 3.0;
    let energy = |u: f64, v: f64| 0.5 * v * v + 0.5 * omega * omega * u * u;
    let e0 = energy(1.0, 0.0);
    for &(t, u, v, _) in &free(omega, 0.0, 1000.0, 10_000) {
        assert!((energy(u, v) / e0 - 1.0).abs() < 1e-12, "t = {t}");
    }
    let damped = free(omega, 0.02, 100.0, 2000);
    for w in damped.windows(2) {
        assert!(
            energy(w[1].1, w[1].2) <= energy(w[0].1, w[0].2),
            "t = {}",
            w[1].0
        );
    }
}

/// Two masses on springs (M, K symmetric positive definite, C = `c` K), for the dense adapter.
struct TwoMass {
    c: f64,
}

impl TwoMass {
    fn m() -> DMatrix<f64> {
        DMatrix::from_row_slice(2, 2, &[2.0, 0.0, 0.0, 1.0])
    }
    fn k() -> DMatrix<f64> {
        DMatrix::from_row_slice(2, 2, &[300.0, -100.0, -100.0, 100.0])
    }
}

impl DenseSecondOrder for TwoMass {
    fn dim(&self) -> usize {
        2
    }
    fn assemble(
        &self,
        _t: f64,
        m: &mut DMatrix<f64>,
        c: &mut DMatrix<f64>,
        k: &mut DMatrix<f64>,
        _p: &mut DVector<f64>,
    ) {
        *m = Self::m();
        *k = Self::k();
        *c = Self::k() * self.c;
    }
}

#[test]
fn the_dense_adapter_conserves_the_energy_of_two_masses() {
    let energy = |u: &[f64], v: &[f64]| {
        let (u, v) = (DVector::from_column_slice(u), DVector::from_column_slice(v));
        0.5 * (v.transpose() * TwoMass::m() * &v)[0] + 0.5 * (u.transpose() * TwoMass::k() * &u)[0]
    };
    let grid = Grid::new(0.0, 20.0, 0.01).unwrap();
    for c in [0.0, 1e-3] {
        let mut p = Dense::new(TwoMass { c });
        let e0 = energy(&[0.01, -0.02], &[0.0, 0.0]);
        let mut last = e0;
        newmark::integrate(
            &mut p,
            AVERAGE,
            &[0.01, -0.02],
            &[0.0, 0.0],
            &grid,
            1,
            |t, u, v, _| {
                let e = energy(u, v);
                if c == 0.0 {
                    assert!((e / e0 - 1.0).abs() < 1e-12, "t = {t}: {e} vs {e0}");
                } else {
                    assert!(e <= last * (1.0 + 1e-14), "t = {t}: energy grew");
                }
                last = e;
            },
        )
        .unwrap();
        if c > 0.0 {
            assert!(
                last < 0.5 * e0,
                "damping removed too little: {last} of {e0}"
            );
        }
    }
}

#[test]
fn equilibrium_holds_at_every_output_and_substeps_divide_the_interval() {
    let mut p = Sdof {
        m: 2.0,
        c: 0.3,
        k: 50.0,
        p0: 10.0,
        tb: 0.0,
        declared: false,
    };
    let coarse = Grid::new(0.0, 3.0, 0.1).unwrap();
    let fine = Grid::new(0.0, 3.0, 0.025).unwrap();
    let mut end = [0.0; 2];
    newmark::integrate(&mut p, AVERAGE, &[0.0], &[0.0], &coarse, 4, |t, u, v, a| {
        let r = 2.0 * a[0] + 0.3 * v[0] + 50.0 * u[0] - 10.0;
        assert!(r.abs() < 1e-10, "t = {t}: residual {r}");
        end = [u[0], v[0]];
    })
    .unwrap();
    let s = newmark::integrate(&mut p, AVERAGE, &[0.0], &[0.0], &fine, 1, |_, _, _, _| {}).unwrap();
    assert!((s.u[0] - end[0]).abs() < 1e-13 && (s.v[0] - end[1]).abs() < 1e-13);
}

#[test]
fn a_declared_load_jump_is_landed_on_exactly() {
    // ü = P(t), P = 1 from tb on: u = (t − tb)²/2 after tb. With tb declared, Newmark steps onto
    // it, re-solves the acceleration on the far side, and is then exact (constant acceleration).
    let tb = 0.314_159;
    let grid = Grid::new(0.0, 1.0, 0.1).unwrap();
    for (declared, expect_exact) in [(true, true), (false, false)] {
        let mut p = Sdof {
            m: 1.0,
            c: 0.0,
            k: 0.0,
            p0: 1.0,
            tb,
            declared,
        };
        let mut err = 0.0_f64;
        newmark::integrate(&mut p, AVERAGE, &[0.0], &[0.0], &grid, 1, |t, u, _, _| {
            err = err.max((u[0] - 0.5 * (t - tb).max(0.0).powi(2)).abs())
        })
        .unwrap();
        if expect_exact {
            assert!(err < 1e-14, "declared: {err:e}");
        } else {
            assert!(err > 1e-4, "not declared: {err:e}");
        }
    }
}

#[test]
fn parameters_out_of_range_are_errors() {
    let grid = Grid::new(0.0, 1.0, 0.1).unwrap();
    for (beta, gamma) in [
        (0.0, 0.5),
        (0.6, 0.5),
        (f64::NAN, 0.5),
        (0.25, f64::INFINITY),
        (0.25, -0.1),
    ] {
        let mut p = Sdof::free(1.0, 0.0);
        let r = newmark::integrate(
            &mut p,
            Params { beta, gamma },
            &[1.0],
            &[0.0],
            &grid,
            1,
            |_, _, _, _| {},
        );
        assert!(r.is_err(), "beta {beta}, gamma {gamma} accepted");
    }
    let mut p = Sdof::free(1.0, 0.0);
    assert!(newmark::integrate(
        &mut p,
        AVERAGE,
        &[1.0, 2.0],
        &[0.0],
        &grid,
        1,
        |_, _, _, _| {}
    )
    .is_err());
}
