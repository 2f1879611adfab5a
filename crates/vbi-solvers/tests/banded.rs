//! The symmetric banded matrix and its Cholesky factor against nalgebra's dense ones: products,
//! combinations, the factor itself (through the triangular solves), the full solve, and the
//! refusal of indefinite matrices and of entries outside the band.

mod common;

use common::Rng;
use nalgebra::DVector;
use vbi_solvers::banded::SymBanded;

/// A random symmetric positive definite matrix of half-bandwidth `kd` (diagonally dominant).
fn spd(n: usize, kd: usize, rng: &mut Rng) -> SymBanded {
    let mut a = SymBanded::zeros(n, kd);
    let mut row_sum = vec![0.0; n];
    for i in 0..n {
        for j in i.saturating_sub(kd)..i {
            let v = rng.sym();
            a.add(i, j, v).unwrap();
            row_sum[i] += v.abs();
            row_sum[j] += v.abs();
        }
    }
    for (i, s) in row_sum.iter().enumerate() {
        a.add(i, i, s + 0.5 + rng.next_f64()).unwrap();
    }
    a
}

const SHAPES: [(usize, usize); 9] = [
    (1, 0),
    (2, 1),
    (5, 0),
    (6, 2),
    (17, 3),
    (20, 19),
    (61, 3),
    (122, 5),
    (400, 7),
];

#[test]
fn products_and_combinations_match_dense() {
    let mut rng = Rng(1);
    for (n, kd) in SHAPES {
        let (a, b, c) = (
            spd(n, kd, &mut rng),
            spd(n, kd, &mut rng),
            spd(n, kd, &mut rng),
        );
        let (da, db, dc) = (a.to_dense(), b.to_dense(), c.to_dense());
        assert_eq!(da, da.transpose(), "n {n} kd {kd}: not symmetric");
        let x: Vec<f64> = (0..n).map(|_| rng.sym()).collect();
        let mut ax = vec![0.0; n];
        a.mul(&x, &mut ax);
        let dx = &da * DVector::from_column_slice(&x);
        let mut acc = vec![1.0; n];
        a.mul_add(-2.0, &x, &mut acc);
        for i in 0..n {
            assert!(
                (ax[i] - dx[i]).abs() < 1e-12 * (1.0 + dx[i].abs()),
                "n {n} kd {kd}"
            );
            assert!((acc[i] - (1.0 - 2.0 * dx[i])).abs() < 1e-12 * (1.0 + dx[i].abs()));
        }
        let m = SymBanded::combine(0.5, &a, -1.0, &b, 2.0, &c)
            .unwrap()
            .to_dense();
        let dm = &da * 0.5 - &db + &dc * 2.0;
        assert!((m - dm).abs().max() < 1e-12, "n {n} kd {kd}: combine");
    }
    let other = SymBanded::zeros(3, 1);
    let a = SymBanded::zeros(3, 2);
    assert!(SymBanded::combine(1.0, &a, 1.0, &other, 1.0, &a).is_err());
}

#[test]
fn the_factor_and_the_solve_match_nalgebra() {
    let mut rng = Rng(7);
    for (n, kd) in SHAPES {
        let a = spd(n, kd, &mut rng);
        let dense = a.to_dense();
        let chol = a.cholesky().unwrap();
        let reference = dense.clone().cholesky().expect("nalgebra: not SPD");
        let l = reference.l();
        // L is unique: column j of L⁻¹ from our forward solve equals nalgebra's.
        let linv = l.clone().try_inverse().unwrap();
        for j in 0..n {
            let mut e = vec![0.0; n];
            e[j] = 1.0;
            chol.forward_in_place(&mut e);
            for i in 0..n {
                let d = (e[i] - linv[(i, j)]).abs();
                assert!(
                    d < 1e-11 * (1.0 + linv[(i, j)].abs()),
                    "n {n} kd {kd}: L⁻¹({i},{j})"
                );
            }
        }
        let b: Vec<f64> = (0..n).map(|_| rng.sym()).collect();
        let mut x = b.clone();
        chol.solve_in_place(&mut x);
        let xr = reference.solve(&DVector::from_column_slice(&b));
        let scale = xr.amax().max(1.0);
        for i in 0..n {
            assert!(
                (x[i] - xr[i]).abs() < 1e-12 * scale,
                "n {n} kd {kd}: x[{i}]"
            );
        }
        let r = &dense * DVector::from_column_slice(&x) - DVector::from_column_slice(&b);
        assert!(
            r.amax() < 1e-12 * (1.0 + dense.amax()),
            "n {n} kd {kd}: residual {}",
            r.amax()
        );
        assert_eq!((chol.dim(), a.dim(), a.bandwidth()), (n, n, kd));
    }
}

#[test]
fn indefinite_matrices_and_entries_outside_the_band_are_refused() {
    let mut rng = Rng(3);
    for (n, kd) in SHAPES.iter().copied().filter(|&(n, _)| n > 1) {
        let mut a = spd(n, kd, &mut rng);
        // Make the last diagonal entry hugely negative: the matrix is indefinite.
        a.add(n - 1, n - 1, -1e6).unwrap();
        assert!(a.to_dense().cholesky().is_none(), "nalgebra accepts it");
        let e = a.cholesky().unwrap_err();
        assert!(e.to_string().contains("not positive definite"), "{e}");
        if kd + 1 < n {
            assert!(a.add(n - 1, n - 2 - kd, 1.0).is_err(), "n {n} kd {kd}");
            assert_eq!(a.get(n - 1, n - 2 - kd), 0.0);
        }
    }
    let singular = SymBanded::zeros(4, 1);
    assert!(singular.cholesky().is_err());
}
