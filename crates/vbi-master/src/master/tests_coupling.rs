//! Tests of the coupling schemes that roll back (iterative, IQN-ILS, Jacobian, adaptive) with the
//! in-process two-mass slaves of [`super::mock`]: the converged schemes against an independent
//! direct solve of the same implicit step equations and against the monolithic solution, IQN-ILS
//! iteration counts, bit-identical rollback, refused and non-convergent configurations, energy.

use super::mock::{MockSlave, TwoMass};
use super::*;
use vbi_solvers::{dopri5, OdeProblem};

fn links() -> Vec<Link> {
    let l = |a: usize, av: &str, b: usize, bv: &str| Link {
        from: (a, av.into()),
        to: (b, bv.into()),
    };
    vec![
        l(1, "f", 0, "f"),
        l(0, "x", 1, "x_in"),
        l(0, "v", 1, "v_in"),
    ]
}

fn records() -> Vec<(usize, String)> {
    vec![
        (0, "x".to_string()),
        (1, "x".to_string()),
        (1, "f".to_string()),
    ]
}

fn master(p: &TwoMass, h: f64, t_end: f64, opts: MasterOptions) -> Result<Master<MockSlave>> {
    let (a, b) = p.slaves(1e-3);
    Master::new(
        vec![a, b],
        &links(),
        &records(),
        Grid::new(0.0, t_end, h)?,
        opts,
    )
}

fn opts(coupling: Coupling, algorithm: Algorithm, p: usize, order: Vec<usize>) -> MasterOptions {
    MasterOptions {
        coupling,
        algorithm,
        extrapolation: p,
        order,
        iteration: IterationOptions {
            rtol: 1e-13,
            ..Default::default()
        },
        ..Default::default()
    }
}

/// The polynomial (value, derivatives at t_k) through `past` (newest first, spacing h) and the
/// end value `u` at t_k + h, of order min(p, past.len()); p = 0 holds `u`.
fn interp(p: usize, past: &[f64], u: f64, h: f64) -> ([f64; 1], Vec<f64>) {
    match p.min(past.len()) {
        0 => ([u], vec![]),
        1 => ([past[0]], vec![(u - past[0]) / h]),
        _ => {
            let (y0, y1) = (past[0], past[1]);
            (
                [y0],
                vec![(u - y1) / (2.0 * h), (u - 2.0 * y0 + y1) / (h * h)],
            )
        }
    }
}

/// Steps the mock `s` from its saved state over [t, t + h] with the given input polynomials.
fn step_from(s: &mut MockSlave, t: f64, h: f64, vrs: &[u32], polys: &[([f64; 1], Vec<f64>)]) {
    s.restore_state().unwrap();
    let vals: Vec<f64> = polys.iter().map(|p| p.0[0]).collect();
    s.set_real(vrs, &vals).unwrap();
    for (vr, p) in vrs.iter().zip(polys) {
        for (k, d) in p.1.iter().enumerate() {
            s.set_real_input_derivatives(&[*vr], &[k as i32 + 1], &[*d])
                .unwrap();
        }
    }
    s.do_step(t, h).unwrap();
}

/// The coupled step equations with inputs interpolated (order p) through the unknown end values
/// u = (f, x, v), solved directly each step (the residual is affine in u: 4 evaluations and a
/// 3 × 3 solve), without the master. Rows: a.x, b.x, b.f at each grid point.
fn direct(p_ord: usize, h: f64, t_end: f64) -> Vec<[f64; 3]> {
    let p = TwoMass::default();
    let (mut a, mut b) = p.slaves(1e-3);
    let n = (t_end / h).round() as usize;
    // Accepted interface values (f, x, v), newest first, and the rows.
    let mut past: Vec<[f64; 3]> = vec![[0.0, p.x1_0, 0.0]];
    let mut rows = vec![[p.x1_0, 0.0, 0.0]];
    for k in 0..n {
        let t = k as f64 * h;
        a.save_state().unwrap();
        b.save_state().unwrap();
        let col = |i: usize| past.iter().map(|u| u[i]).collect::<Vec<f64>>();
        let residual = |u: [f64; 3], a: &mut MockSlave, b: &mut MockSlave| {
            step_from(a, t, h, &[0], &[interp(p_ord, &col(0), u[0], h)]);
            let (px, pv) = (
                interp(p_ord, &col(1), u[1], h),
                interp(p_ord, &col(2), u[2], h),
            );
            step_from(b, t, h, &[0, 1], &[px, pv]);
            let mut ya = [0.0; 2];
            a.get_real(&[1, 2], &mut ya).unwrap();
            b.set_real(&[0, 1], &ya).unwrap();
            let mut yb = [0.0; 2];
            b.get_real(&[2, 3], &mut yb).unwrap();
            (
                [yb[0] - u[0], ya[0] - u[1], ya[1] - u[2]],
                [ya[0], yb[1], yb[0]],
            )
        };
        let (r0, _) = residual([0.0; 3], &mut a, &mut b);
        let mut m = [[0.0; 3]; 3];
        for j in 0..3 {
            let mut e = [0.0; 3];
            e[j] = 1.0;
            let (rj, _) = residual(e, &mut a, &mut b);
            for i in 0..3 {
                m[i][j] = rj[i] - r0[i];
            }
        }
        let u = solve3(m, [-r0[0], -r0[1], -r0[2]]);
        let (_, row) = residual(u, &mut a, &mut b);
        past.insert(0, u);
        past.truncate(2);
        rows.push(row);
    }
    rows
}

/// Gaussian elimination with partial pivoting of a 3 × 3 system.
fn solve3(mut m: [[f64; 3]; 3], mut b: [f64; 3]) -> [f64; 3] {
    for k in 0..3 {
        let p = (k..3)
            .max_by(|&i, &j| m[i][k].abs().total_cmp(&m[j][k].abs()))
            .unwrap();
        m.swap(k, p);
        b.swap(k, p);
        for i in k + 1..3 {
            let f = m[i][k] / m[k][k];
            for j in k..3 {
                m[i][j] -= f * m[k][j];
            }
            b[i] -= f * b[k];
        }
    }
    let mut x = [0.0; 3];
    for k in (0..3).rev() {
        x[k] = (b[k] - (k + 1..3).map(|j| m[k][j] * x[j]).sum::<f64>()) / m[k][k];
    }
    x
}

fn max_rel_diff(rows: &[f64], reference: &[[f64; 3]]) -> f64 {
    let peak = reference
        .iter()
        .flatten()
        .fold(0.0f64, |m, v| m.max(v.abs()));
    let diff = (rows.chunks(3).zip(reference))
        .flat_map(|(r, q)| (0..3).map(move |i| (r[i] - q[i]).abs()))
        .fold(0.0, f64::max);
    diff / peak
}

#[test]
fn converged_iterations_reproduce_the_direct_solution_of_the_same_interpolation() {
    let (h, t_end) = (0.02, 1.0);
    for p in 0..=2 {
        let reference = direct(p, h, t_end);
        for coupling in [Coupling::Iterative, Coupling::IqnIls] {
            for (alg, order) in [
                (Algorithm::Jacobi, vec![]),
                (Algorithm::GaussSeidel, vec![0, 1]),
                (Algorithm::GaussSeidel, vec![1, 0]),
            ] {
                let what = format!("{coupling:?} {alg:?} {order:?} p = {p}");
                let mut m =
                    master(&TwoMass::default(), h, t_end, opts(coupling, alg, p, order)).unwrap();
                m.run().unwrap();
                let d = max_rel_diff(m.rows(), &reference);
                assert!(
                    d < 1e-10,
                    "{what}: differs from the direct solve by {d:e} of the peak"
                );
                assert!(m.stats().max_iterations > 1, "{what}");
            }
        }
    }
}

#[test]
fn the_jacobian_scheme_at_p_0_is_the_converged_implicit_step() {
    // p = 0: the extrapolation is the held start value, shifted by the solution: the held end
    // value, as the iterative scheme interpolates it. A linear step needs one correction.
    let (h, t_end) = (0.02, 1.0);
    let reference = direct(0, h, t_end);
    let o = opts(Coupling::Jacobian, Algorithm::Jacobi, 0, vec![]);
    let mut m = master(&TwoMass::default(), h, t_end, o).unwrap();
    m.run().unwrap();
    let d = max_rel_diff(m.rows(), &reference);
    assert!(
        d < 1e-10,
        "differs from the direct solve by {d:e} of the peak"
    );
    let s = m.stats();
    // Two inputs of b and one of a, one directional derivative each, asked for once: the
    // inverse of I - L J is reused over the steps of the same length (at this tolerance, near
    // round-off, a correction that leaves a residual above it takes a third evaluation in a
    // few steps; the GS test below, with one unknown less, needs none).
    assert_eq!(s.derivatives, 3, "{s:?}");
    assert_eq!(s.steps, 50, "{s:?}");
    assert!(s.max_iterations <= 3 && s.iterations <= 120, "{s:?}");
}

#[test]
fn the_gauss_seidel_jacobian_scheme_converges_to_the_implicit_step() {
    // Gauss–Seidel in either order: the unknowns are the cut connections' end values (b then a:
    // x and v; a then b: f), the later component interpolates through the earlier one's new
    // values, and the sensitivities are chained over the order. Converged, it is the iterative
    // Gauss–Seidel fixed point, the direct solve of the same step equations.
    let (h, t_end) = (0.02, 1.0);
    for p in 0..=2 {
        let reference = direct(p, h, t_end);
        for order in [vec![0, 1], vec![1, 0]] {
            let what = format!("order {order:?} p = {p}");
            let o = opts(Coupling::Jacobian, Algorithm::GaussSeidel, p, order);
            let mut m = master(&TwoMass::default(), h, t_end, o).unwrap();
            m.run().unwrap();
            let d = max_rel_diff(m.rows(), &reference);
            assert!(d < 1e-10, "{what}: differs from the direct solve by {d:e}");
            let s = m.stats();
            if p == 0 {
                // The held end value is a constant shift: the sensitivities are exact and a
                // linear step takes one correction (the second evaluation) every step.
                assert_eq!((s.iterations, s.max_iterations), (100, 2), "{what}: {s:?}");
                assert_eq!(s.derivatives, 3, "{what}: asked once, reused: {s:?}");
            } else {
                // The end of an interpolated input: the secant pairs learn the difference.
                assert!(s.mean_iterations() < 4.0, "{what}: {s:?}");
            }
        }
    }
}

#[test]
fn the_secant_pairs_make_one_correction_enough_on_a_linear_step_map() {
    // p = 2, Gauss–Seidel b then a (two unknowns, x and v): the constant-shift sensitivities
    // miss the interpolation's shape; once the pairs of the first steps span the interface, a
    // linear step takes one correction (tolerance well above round-off).
    let mut o = opts(Coupling::Jacobian, Algorithm::GaussSeidel, 2, vec![1, 0]);
    o.iteration.rtol = 1e-9;
    let mut m = master(&TwoMass::default(), 0.02, 2.0, o).unwrap();
    for _ in 0..10 {
        m.step().unwrap();
    }
    let before = m.stats();
    m.run().unwrap();
    let s = m.stats();
    let (steps, iters) = (s.steps - before.steps, s.iterations - before.iterations);
    assert!(iters <= 2 * steps, "{before:?} -> {s:?}");
    assert_eq!(s.derivatives, before.derivatives, "{s:?}");
}

/// y = [x1, x2, v1, v2] of the two masses, as the monolithic reference.
struct Mono(TwoMass);

impl OdeProblem for Mono {
    fn dim(&self) -> usize {
        4
    }
    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) {
        let p = &self.0;
        let f = p.coupling_force(y[1] - y[0], y[3] - y[2]);
        dy[0] = y[2];
        dy[1] = y[3];
        dy[2] = (-p.k1 * y[0] - p.c1 * y[2] + f) / p.m1;
        dy[3] = (-f + p.f0 * (p.omega * t).sin()) / p.m2;
    }
}

/// Max error of a.x and b.x against the monolithic solution, at the master's recorded times.
fn error(p: &TwoMass, m: &Master<MockSlave>) -> f64 {
    let o = dopri5::Options {
        rtol: 1e-12,
        atol: 1e-15,
        ..Default::default()
    };
    let times = m.times();
    let mut e: f64 = 0.0;
    let mut y = vec![p.x1_0, 0.0, 0.0, 0.0];
    for (i, w) in times.windows(2).enumerate() {
        let g = Grid::new(w[0], w[1], w[1] - w[0]).unwrap();
        let (yn, _) = dopri5::integrate(&Mono(*p), &y, &g, &o, |_, _| {}).unwrap();
        y = yn;
        let r = &m.rows()[3 * (i + 1)..3 * (i + 2)];
        e = e.max((r[0] - y[0]).abs()).max((r[1] - y[1]).abs());
    }
    e
}

#[test]
fn converged_schemes_have_the_order_of_their_interpolation() {
    let p = TwoMass::default();
    for coupling in [Coupling::IqnIls, Coupling::Jacobian] {
        for ord in 0..=2 {
            let e: Vec<f64> = [0.04, 0.02, 0.01]
                .iter()
                .map(|&h| {
                    let mut m =
                        master(&p, h, 2.0, opts(coupling, Algorithm::Jacobi, ord, vec![])).unwrap();
                    m.run().unwrap();
                    error(&p, &m)
                })
                .collect();
            for w in e.windows(2) {
                let q = (w[0] / w[1]).log2();
                assert!(
                    (q - (ord as f64 + 1.0)).abs() < 0.3,
                    "{coupling:?} p = {ord}: {e:?}, order {q}"
                );
            }
        }
    }
}

#[test]
fn iqn_ils_converges_in_interface_size_plus_one_iterations_on_a_linear_problem() {
    // The interface: Jacobi iterates all 3 connections; Gauss–Seidel a then b only f (b sees a's
    // new x, v), b then a only x and v. On a linear map the iterate after n + 1 evaluations is
    // exact (n + 1 quasi-Newton iterations); the evaluation after it confirms convergence.
    for (alg, order, n) in [
        (Algorithm::Jacobi, vec![], 3),
        (Algorithm::GaussSeidel, vec![0, 1], 1),
        (Algorithm::GaussSeidel, vec![1, 0], 2),
    ] {
        for reuse in [0, 8] {
            let mut o = opts(Coupling::IqnIls, alg, 1, order.clone());
            o.iteration.reuse = reuse;
            o.iteration.rtol = if reuse > 0 { 1e-10 } else { 1e-12 };
            let mut m = master(&TwoMass::default(), 0.02, 1.0, o).unwrap();
            m.run().unwrap();
            let s = m.stats();
            assert!(
                s.max_iterations <= n + 2,
                "{alg:?} {order:?} reuse {reuse}: {s:?}"
            );
            if reuse > 0 {
                // The same linear step map every step: the reused iterations mostly solve it at
                // once (newer columns of single-iteration steps are nearly parallel, so now and
                // then a step adds one).
                assert!(s.mean_iterations() < 2.5, "{alg:?} {order:?}: {s:?}");
            }
        }
    }
}

#[test]
fn a_rolled_back_step_gives_bit_identical_outputs() {
    for coupling in [Coupling::Iterative, Coupling::Jacobian] {
        let mut m = master(
            &TwoMass::default(),
            0.01,
            1.0,
            opts(coupling, Algorithm::Jacobi, 1, vec![]),
        )
        .unwrap();
        m.start().unwrap();
        for _ in 0..10 {
            m.step().unwrap();
        }
        let iv = m.schedule.interval().unwrap();
        let mut outs = Vec::new();
        for _ in 0..2 {
            m.save().unwrap();
            m.advance(&iv).unwrap();
            let mut y = [0.0; 4];
            m.slaves[0].get_real(&[1, 2], &mut y[..2]).unwrap();
            m.slaves[1].get_real(&[2, 3], &mut y[2..]).unwrap();
            outs.push(y.map(f64::to_bits));
            m.restore().unwrap();
        }
        assert_eq!(outs[0], outs[1], "{coupling:?}");
        assert!(outs[0].iter().any(|&b| b != 0));
        assert_eq!(m.slaves[0].time(), iv.t);
    }
}

#[test]
fn a_configuration_that_cannot_converge_is_reported() {
    // A tolerance below round-off with one or two evaluations per step (more may reach the
    // fixed point exactly in floating point: a linear map can).
    for (rtol, max_iter) in [(1e-20, 1), (1e-20, 2)] {
        for (coupling, alg) in [
            (Coupling::Iterative, Algorithm::Jacobi),
            (Coupling::IqnIls, Algorithm::Jacobi),
            (Coupling::Jacobian, Algorithm::Jacobi),
            (Coupling::Jacobian, Algorithm::GaussSeidel),
        ] {
            let mut o = opts(coupling, alg, 1, vec![]);
            o.iteration.rtol = rtol;
            o.iteration.max_iter = max_iter;
            let mut m = master(&TwoMass::default(), 0.01, 1.0, o).unwrap();
            let e = m.run().unwrap_err().to_string();
            let what = format!("{coupling:?} {alg:?} rtol {rtol} max-iter {max_iter}: {e}");
            assert!(
                e.contains("did not converge") && e.contains(&format!("in {max_iter} iteration")),
                "{what}"
            );
            assert!(e.contains("connection ") && e.contains(" -> "), "{what}");
        }
    }
    // A stiff coupling on which the plain fixed-point iteration diverges, under Gauss–Seidel
    // and Jacobi.
    let stiff = TwoMass {
        kc: 40000.0,
        ..Default::default()
    };
    for alg in [Algorithm::GaussSeidel, Algorithm::Jacobi] {
        let mut o = opts(Coupling::Iterative, alg, 1, vec![]);
        o.iteration.relaxation = Relaxation::Constant(1.0);
        o.iteration.rtol = 1e-8;
        let e = master(&stiff, 0.05, 1.0, o.clone())
            .unwrap()
            .run()
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("did not converge in 50 iteration"),
            "{alg:?}: {e}"
        );
    }
    // Aitken under Jacobi does not, and the error says why.
    let mut o = opts(Coupling::Iterative, Algorithm::Jacobi, 1, vec![]);
    o.iteration.rtol = 1e-8;
    let e = master(&stiff, 0.05, 1.0, o)
        .unwrap()
        .run()
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("did not converge") && e.contains("Aitken's relaxation suits the serial"),
        "{e}"
    );
    // Aitken (Gauss–Seidel: one interface value) and IQN-ILS (either) converge on it.
    for (coupling, alg) in [
        (Coupling::Iterative, Algorithm::GaussSeidel),
        (Coupling::IqnIls, Algorithm::GaussSeidel),
        (Coupling::IqnIls, Algorithm::Jacobi),
    ] {
        let mut o = opts(coupling, alg, 1, vec![]);
        o.iteration.rtol = 1e-8;
        let mut m = master(&stiff, 0.05, 1.0, o).unwrap();
        m.run().unwrap();
        assert!(
            m.stats().mean_iterations() < 4.0,
            "{coupling:?} {alg:?}: {:?}",
            m.stats()
        );
    }
}

#[test]
fn schemes_that_need_states_or_derivatives_refuse_slaves_without_them() {
    let p = TwoMass::default();
    let grid = Grid::new(0.0, 1.0, 0.01).unwrap();
    for coupling in [Coupling::Iterative, Coupling::IqnIls, Coupling::Jacobian] {
        let (a, mut b) = p.slaves(1e-3);
        b.no_state = true;
        let o = opts(coupling, Algorithm::Jacobi, 0, vec![]);
        let e = Master::new(vec![a, b], &links(), &[], grid, o)
            .err()
            .unwrap()
            .to_string();
        assert!(
            e.contains("`b` cannot save and restore its state") && e.contains("needs rollback"),
            "{e}"
        );
    }
    let (mut a, b) = p.slaves(1e-3);
    a.no_derivatives = true;
    let o = opts(Coupling::Jacobian, Algorithm::Jacobi, 0, vec![]);
    let e = Master::new(vec![a, b], &links(), &[], grid, o)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("`a` provides no directional derivatives"), "{e}");
    let mut o = opts(Coupling::Iterative, Algorithm::Jacobi, 0, vec![]);
    o.iteration.max_iter = 0;
    assert!(build(o).err().unwrap().to_string().contains("max-iter"));
    let mut o = opts(Coupling::Iterative, Algorithm::Jacobi, 0, vec![]);
    o.iteration.rtol = f64::NAN;
    assert!(build(o).err().unwrap().to_string().contains("tol"));
    let mut o = opts(Coupling::Iterative, Algorithm::Jacobi, 0, vec![]);
    o.iteration.atol = vec![1.0];
    assert!(build(o)
        .err()
        .unwrap()
        .to_string()
        .contains("one value per connection"));
}

fn build(o: MasterOptions) -> Result<Master<MockSlave>> {
    master(&TwoMass::default(), 0.01, 1.0, o)
}

#[test]
fn the_newton_iteration_follows_a_contact_that_opens() {
    // A unilateral coupling with a small preload: the forcing lifts b off a for part of each
    // period. Jacobian (Newton, its sensitivities switching with the contact) and IQN-ILS
    // converge to the same implicit solution at p = 0 and 2, under Jacobi and Gauss–Seidel in
    // either order.
    let p = TwoMass {
        unilateral: true,
        preload: 2.0,
        f0: 30.0,
        ..Default::default()
    };
    let cases = [
        (Algorithm::Jacobi, vec![]),
        (Algorithm::GaussSeidel, vec![0, 1]),
        (Algorithm::GaussSeidel, vec![1, 0]),
    ];
    for ((alg, order), ord) in cases.into_iter().flat_map(|c| [(c.clone(), 0), (c, 2)]) {
        let mut rows = Vec::new();
        for coupling in [Coupling::IqnIls, Coupling::Jacobian] {
            let what = format!("{coupling:?} {alg:?} {order:?} p = {ord}");
            let o = opts(coupling, alg, ord, order.clone());
            let mut m = master(&p, 0.01, 2.0, o).unwrap();
            m.run().unwrap();
            let f: Vec<f64> = m.rows().chunks(3).map(|r| r[2]).collect();
            let open = f.iter().filter(|&&v| v == 0.0).count();
            assert!(open > 10, "{what}: the contact never opened");
            rows.push(m.rows().to_vec());
            assert!(m.stats().max_iterations > 2, "{what}: {:?}", m.stats());
        }
        let peak = rows[0].iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let d = (rows[0].iter().zip(&rows[1]))
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(
            d < 1e-9 * peak,
            "{alg:?} {order:?} p = {ord}: IQN-ILS and Newton differ by {d:e} (peak {peak})"
        );
    }
}

#[test]
fn the_adaptive_step_meets_its_tolerance_and_lands_on_restart_times() {
    let p = TwoMass::default();
    for (coupling, ord) in [
        (Coupling::Explicit, 2),
        (Coupling::IqnIls, 1),
        (Coupling::Jacobian, 2),
    ] {
        let mut errs = Vec::new();
        for tol in [1e-4, 1e-6] {
            let mut o = opts(coupling, Algorithm::Jacobi, ord, vec![]);
            o.iteration.rtol = 1e-10;
            // Nominal magnitudes of f, x, v: the tolerance's scale while they start from rest.
            o.iteration.nominal = vec![10.0, 0.5, 2.0];
            o.adaptive = Some(AdaptiveOptions::new(tol, 0.01));
            o.restart_times = vec![0.7371];
            let mut m = master(&p, 0.01, 2.0, o).unwrap();
            m.run().unwrap();
            let s = m.stats();
            let t = m.times();
            assert!(
                (t[t.len() - 1] - 2.0).abs() < 1e-12,
                "{coupling:?}: ends at {}",
                t[t.len() - 1]
            );
            assert!(
                t.iter().any(|&x| (x - 0.7371).abs() < 1e-8),
                "{coupling:?}: no point at the event"
            );
            assert!(t.windows(2).all(|w| w[1] > w[0]));
            assert!(
                s.h_max > 2.0 * s.h_min,
                "{coupling:?}: the step never changed: {s:?}"
            );
            errs.push((error(&p, &m), s));
        }
        // The true error follows the tolerance (peak of x about 0.5).
        assert!(errs[1].0 < errs[0].0 / 10.0, "{coupling:?}: {errs:?}");
        assert!(errs[1].1.steps > errs[0].1.steps, "{coupling:?}: {errs:?}");
    }
}

/// A two-mass problem with a transient: A starts displaced by 0.5 and its mode (6.3 rad/s,
/// ζ ≈ 0.3) dies out in about 3 s, leaving the slow forced response at Ω = 3 rad/s (amplitude
/// about 0.03).
fn transient() -> TwoMass {
    TwoMass {
        x1_0: 0.5,
        c1: 4.0,
        f0: 1.0,
        ..Default::default()
    }
}

/// Converged IQN-ILS (p = 2) options: Jacobi, or Gauss–Seidel with A first.
fn iqn2(alg: Algorithm, tol: Option<f64>, h0: f64) -> MasterOptions {
    let order = if alg == Algorithm::GaussSeidel {
        vec![0, 1]
    } else {
        vec![]
    };
    let mut o = opts(Coupling::IqnIls, alg, 2, order);
    o.iteration.rtol = 1e-10;
    o.iteration.nominal = vec![10.0, 0.5, 2.0];
    o.adaptive = tol.map(|t| AdaptiveOptions::new(t, h0));
    o
}

#[test]
fn adaptive_iqn_ils_meets_its_tolerance_with_fewer_steps_than_the_fixed_step_of_its_error() {
    let p = transient();
    let (t_end, tol) = (10.0, 1e-4);
    for alg in [Algorithm::Jacobi, Algorithm::GaussSeidel] {
        let mut m = master(&p, 0.01, t_end, iqn2(alg, Some(tol), 0.01)).unwrap();
        m.run().unwrap();
        let (e, s) = (error(&p, &m), m.stats());
        // x peaks at 0.5 (the initial displacement): the true error within 3x the tolerance.
        assert!(e <= 3.0 * tol * 0.5, "{alg:?}: error {e:e}, {s:?}");
        // The steps follow the transient: small while it rings, larger once it has died out.
        let t = m.times();
        let h_at = |a: f64| {
            let i = t.iter().position(|&x| x >= a).unwrap();
            t[i + 1] - t[i]
        };
        assert!(
            h_at(5.0) > 2.0 * h_at(0.2),
            "{alg:?}: {} vs {}",
            h_at(5.0),
            h_at(0.2)
        );
        // Fixed steps, halved until their error is no larger than the adaptive one's.
        let mut h = 0.04;
        let fixed = loop {
            let mut f = master(&p, h, t_end, iqn2(alg, None, h)).unwrap();
            f.run().unwrap();
            if error(&p, &f) <= e || h < 1e-3 {
                break (h, error(&p, &f), f.stats());
            }
            h /= 2.0;
        };
        assert!(
            fixed.1 <= e,
            "{alg:?}: no fixed step reaches {e:e}: {fixed:?}"
        );
        // Measured: Jacobi 5.0e-6 in 3752 fmi2DoStep against H = 5 ms, 9.1e-7 in 8768 (10 ms is
        // above 5.0e-6); Gauss–Seidel 4.8e-6 in 3566 against 8446.
        assert!(
            3 * s.fmi_steps < 2 * fixed.2.fmi_steps,
            "{alg:?}: adaptive {e:e} in {} fmi2DoStep, fixed {fixed:?}",
            s.fmi_steps
        );
    }
}

#[test]
fn a_rejected_adaptive_step_leaves_no_trace() {
    // A first step of 0.3 s is rejected (several times); the step finally accepted, taken
    // first by a run that starts with it, gives bit-identical rows, history and statistics but
    // for the rejections: the slaves, the exchange, the IQN-ILS columns and the scales were
    // rolled back.
    let p = transient();
    for alg in [Algorithm::Jacobi, Algorithm::GaussSeidel] {
        let o = iqn2(alg, Some(1e-5), 0.3);
        let mut a = master(&p, 0.3, 6.0, o.clone()).unwrap();
        a.start().unwrap();
        a.step().unwrap();
        assert!(a.stats().rejected > 0, "{alg:?}: {:?}", a.stats());
        let h1 = a.times()[1];
        let (x, y) = (a.slaves(), p.slaves(1e-3));
        let grid = Grid {
            t0: 0.0,
            dt: h1,
            n: 1000,
        };
        let mut b = Master::new(vec![y.0, y.1], &links(), &records(), grid, o).unwrap();
        b.start().unwrap();
        b.step().unwrap();
        assert_eq!(b.stats().rejected, 0);
        assert_eq!(b.times()[..2], a.times()[..2], "{alg:?}");
        let bits = |m: &Master<MockSlave>| {
            m.rows()[..6]
                .iter()
                .map(|v| v.to_bits())
                .collect::<Vec<_>>()
        };
        assert_eq!(bits(&a), bits(&b), "{alg:?}");
        assert_eq!(x[0].time(), b.slaves()[0].time());
        // The next steps agree as well: the same history and IQN-ILS columns (the ladders of
        // step lengths, h0 · 2^(j/8), start from h0 = 0.3 and from h1: their rungs differ in
        // the last bits).
        for _ in 0..5 {
            a.step().unwrap();
            b.step().unwrap();
        }
        assert_eq!(a.stats().iterations, b.stats().iterations, "{alg:?}");
        let near = |x: &[f64], y: &[f64]| {
            x.iter()
                .zip(y)
                .all(|(u, v)| (u - v).abs() <= 1e-12 * (1.0 + u.abs()))
        };
        assert!(near(&a.times()[..7], &b.times()[..7]), "{alg:?}");
        assert!(near(&a.rows()[..21], &b.rows()[..21]), "{alg:?}");
    }
}

#[test]
fn the_energy_residual_shrinks_with_the_coupling_error_and_nepce_takes_it_back() {
    let p = TwoMass::default();
    let bond = vec![PowerBond { effort: 0, flow: 2 }];
    let residual = |h: f64, coupling: Coupling, ord: usize, nepce: bool| {
        let mut o = opts(coupling, Algorithm::Jacobi, ord, vec![]);
        o.power_bonds = bond.clone();
        o.nepce = nepce;
        let mut m = master(&p, h, 2.0, o).unwrap();
        m.run().unwrap();
        let e = m.energy()[0];
        assert!(e.transferred > 0.0);
        (e.residual / e.transferred).abs()
    };
    let (r1, r2) = (
        residual(0.02, Coupling::Explicit, 0, false),
        residual(0.01, Coupling::Explicit, 0, false),
    );
    assert!(r2 < 0.6 * r1, "{r1} -> {r2}");
    // Converged implicit coupling with linear interpolation conserves it (to the trapezoidal
    // rule of the energy sums).
    let ri = residual(0.02, Coupling::IqnIls, 1, false);
    assert!(ri < 1e-3 * r1, "explicit {r1}, iqn-ils {ri}");
    let rn = residual(0.02, Coupling::Explicit, 0, true);
    assert!(rn < 0.2 * r1, "explicit {r1}, with NEPCE {rn}");
}

#[test]
fn the_adaptive_jacobian_scheme_asks_for_the_sensitivities_once_per_step_length() {
    // The adaptive clock moves between the rungs of its ladder as the transient rings down;
    // the prior of each length (inverse and secant pairs) is kept, so the sensitivities are
    // asked for at most once per length visited (accepted, or tried and rejected), not at
    // every change of length. Measured: 782 steps, 13 rejected, 46 lengths, 128 changes of
    // length; 147 derivatives (49 evaluations) under Jacobi and Gauss–Seidel, where asking at
    // every change took 402 (Jacobi), for the same error (4.39e-6 either way).
    let p = transient();
    let (t_end, tol) = (10.0, 1e-4);
    for (alg, order) in [
        (Algorithm::Jacobi, vec![]),
        (Algorithm::GaussSeidel, vec![0, 1]),
    ] {
        let mut o = opts(Coupling::Jacobian, alg, 2, order);
        o.iteration.rtol = 1e-10;
        o.iteration.nominal = vec![10.0, 0.5, 2.0];
        o.adaptive = Some(AdaptiveOptions::new(tol, 0.01));
        let mut m = master(&p, 0.01, t_end, o).unwrap();
        m.run().unwrap();
        let (e, s) = (error(&p, &m), m.stats());
        assert!(e <= 3.0 * tol * 0.5, "{alg:?}: error {e:e}, {s:?}");
        let h: Vec<f64> = m.times().windows(2).map(|w| w[1] - w[0]).collect();
        let mut lengths: Vec<f64> = Vec::new();
        for &x in &h {
            if !lengths.iter().any(|&l| (x - l).abs() <= 1e-9 * l) {
                lengths.push(x);
            }
        }
        let changes = h
            .windows(2)
            .filter(|w| (w[1] - w[0]).abs() > 1e-9 * w[0])
            .count();
        // Derivatives per evaluation: every input an unknown reaches (Jacobi 3, Gauss–Seidel
        // with A first: A's force and B's two inputs, at most 3).
        let per = 3;
        let visited = lengths.len() + s.rejected;
        assert!(
            s.derivatives <= per * visited,
            "{alg:?}: {} derivatives, {} lengths visited, {s:?}",
            s.derivatives,
            visited
        );
        assert!(
            visited < changes,
            "{alg:?}: the lengths should repeat ({visited} visited, {changes} changes)"
        );
    }
}
