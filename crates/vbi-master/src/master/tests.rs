//! Master tests with the in-process two-mass slaves of [`super::mock`]: convergence to the monolithic
//! solution, observed orders 1, 2, 3 for extrapolation 0, 1, 2, and configuration errors.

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

fn reference(p: &TwoMass, grid: &Grid) -> Vec<[f64; 2]> {
    let mut out = Vec::new();
    let o = dopri5::Options {
        rtol: 1e-12,
        atol: 1e-15,
        ..Default::default()
    };
    dopri5::integrate(p, &[p.x1_0, 0.0, 0.0, 0.0], grid, &o, |_, y| {
        out.push([y[0], y[1]])
    })
    .unwrap();
    out
}

fn run(alg: Algorithm, p_ord: usize, order: Vec<usize>, h: f64) -> f64 {
    let p = TwoMass::default();
    let grid = Grid::new(0.0, 2.0, h).unwrap();
    let (a, b) = p.slaves(1e-4);
    let opts = MasterOptions {
        algorithm: alg,
        extrapolation: p_ord,
        order,
        sweeps: 1,
        ..Default::default()
    };
    let rec = vec![(0, "x".to_string()), (1, "x".to_string())];
    let mut m = Master::new(vec![a, b], &links(), &rec, grid, opts).unwrap();
    m.run().unwrap();
    let r = reference(&p, &grid);
    let rows = m.rows();
    assert_eq!(rows.len(), 2 * (grid.n + 1));
    r.iter()
        .enumerate()
        .map(|(i, y)| {
            (rows[2 * i] - y[0])
                .abs()
                .max((rows[2 * i + 1] - y[1]).abs())
        })
        .fold(0.0, f64::max)
}

#[test]
fn observed_orders_are_p_plus_one_for_jacobi_and_gauss_seidel() {
    let hs = [0.02, 0.01, 0.005];
    for (alg, order) in [
        (Algorithm::Jacobi, vec![0, 1]),
        (Algorithm::GaussSeidel, vec![0, 1]),
        (Algorithm::GaussSeidel, vec![1, 0]),
    ] {
        for p_ord in 0..=2 {
            let e: Vec<f64> = hs
                .iter()
                .map(|&h| run(alg, p_ord, order.clone(), h))
                .collect();
            for w in e.windows(2) {
                let q = (w[0] / w[1]).log2();
                assert!(
                    (q - (p_ord as f64 + 1.0)).abs() < 0.3,
                    "{alg:?} {order:?} p = {p_ord}: errors {e:?}, observed order {q}"
                );
            }
        }
    }
}

#[test]
fn converges_to_the_monolithic_solution_as_h_goes_to_zero() {
    for alg in [Algorithm::Jacobi, Algorithm::GaussSeidel] {
        let e1 = run(alg, 0, vec![], 0.01);
        let e2 = run(alg, 0, vec![], 0.00125);
        let grid = Grid::new(0.0, 2.0, 0.01).unwrap();
        let peak = reference(&TwoMass::default(), &grid)
            .iter()
            .map(|y| y[0].abs().max(y[1].abs()))
            .fold(0.0, f64::max);
        assert!(
            e2 < e1 / 6.0 && e2 < 0.01 * peak,
            "{alg:?}: {e1} -> {e2} (peak {peak})"
        );
    }
    // Gauss–Seidel with the new values is more accurate than Jacobi at the same step.
    assert!(run(Algorithm::GaussSeidel, 0, vec![], 0.01) < run(Algorithm::Jacobi, 0, vec![], 0.01));
}

fn build(links: &[Link], opts: MasterOptions) -> Result<Master<MockSlave>> {
    let (a, b) = TwoMass::default().slaves(1e-3);
    Master::new(
        vec![a, b],
        links,
        &[],
        Grid::new(0.0, 1.0, 0.01).unwrap(),
        opts,
    )
}

#[test]
fn bad_configurations_are_refused_with_clear_messages() {
    let mut l = links();
    l[0].from.1 = "nope".into();
    let e = build(&l, MasterOptions::default())
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("connection b.nope -> a.f") && e.contains("no variable `nope`"),
        "{e}"
    );
    let mut l = links();
    l[1].to.1 = "f".into();
    let e = build(&l, MasterOptions::default())
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("`b.f` is not an input"), "{e}");
    let mut l = links();
    l[2].to.1 = "x_in".into();
    let e = build(&l, MasterOptions::default())
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("already connected"), "{e}");
    let e = build(
        &links(),
        MasterOptions {
            extrapolation: 3,
            ..Default::default()
        },
    )
    .err()
    .unwrap()
    .to_string();
    assert!(e.contains("extrapolation"), "{e}");
    let e = build(
        &links(),
        MasterOptions {
            order: vec![0, 0],
            ..Default::default()
        },
    )
    .err()
    .unwrap()
    .to_string();
    assert!(e.contains("order"), "{e}");
    let (mut a, b) = TwoMass::default().slaves(1e-3);
    a.no_interpolation = true;
    let opts = MasterOptions {
        extrapolation: 1,
        ..Default::default()
    };
    let e = Master::new(
        vec![a, b],
        &links(),
        &[],
        Grid::new(0.0, 1.0, 0.01).unwrap(),
        opts,
    )
    .err()
    .unwrap()
    .to_string();
    assert!(e.contains("cannot interpolate inputs"), "{e}");
}

#[test]
fn restart_times_add_a_communication_point_just_after_the_event() {
    let (a, b) = TwoMass::default().slaves(1e-3);
    let grid = Grid::new(0.0, 1.0, 0.1).unwrap();
    let opts = MasterOptions {
        restart_times: vec![0.25, 0.5, -1.0, 7.0],
        ..Default::default()
    };
    let mut m = Master::new(vec![a, b], &links(), &[(0, "x".into())], grid, opts).unwrap();
    // 10 grid intervals + one extra point after 0.25; 0.5 + 1e-9 lies within the snapping distance
    // of no grid point, so it is a point of its own as well.
    assert_eq!(m.n_steps(), 12);
    assert!(m.points.iter().any(|&t| t > 0.25 && t < 0.25 + 1e-8));
    m.run().unwrap();
    assert_eq!(m.rows().len(), grid.n + 1);
    assert_eq!(m.slaves()[0].steps, 12);
}

#[test]
fn the_flat_plan_is_bit_identical_to_the_general_path() {
    // Jacobi with a plan: the compiled FlatPlan carries the run. The general path (plan actions,
    // per-port buffers, history from them, recording map) must give the same bits, for every
    // extrapolation order, with and without output derivatives, for both stepping orders, with
    // a restart point, recording exchanged outputs (a.x, b.f) and one that is not (b.x).
    let rec = vec![
        (0, "x".to_string()),
        (1, "x".to_string()),
        (1, "f".to_string()),
    ];
    for p in 0..=2 {
        for output_derivatives in [false, true] {
            for order in [vec![0, 1], vec![1, 0]] {
                let what = format!("p = {p}, output derivatives {output_derivatives}, {order:?}");
                let opts = MasterOptions {
                    algorithm: Algorithm::Jacobi,
                    extrapolation: p,
                    output_derivatives,
                    order: order.clone(),
                    restart_times: vec![0.333],
                    ..Default::default()
                };
                let make = || {
                    let (a, b) = TwoMass::default().slaves(1e-3);
                    let grid = Grid::new(0.0, 1.0, 0.01).unwrap();
                    Master::new(vec![a, b], &links(), &rec, grid, opts.clone()).unwrap()
                };
                let mut fast = make();
                assert!(fast.flat.is_some(), "{what}: the flat plan is built");
                let mut general = make();
                general.flat = None;
                fast.run().unwrap();
                general.run().unwrap();
                assert_eq!(fast.rows().len(), 3 * 101, "{what}: the grid rows");
                assert_eq!(
                    fast.n_steps(),
                    101,
                    "{what}: 100 grid steps + 1 at the restart"
                );
                let bits = |m: &Master<MockSlave>| {
                    m.rows().iter().map(|v| v.to_bits()).collect::<Vec<_>>()
                };
                assert_eq!(bits(&fast), bits(&general), "{what}");
                assert!(fast.rows().iter().any(|&v| v != 0.0));
            }
        }
    }
    // Gauss–Seidel with interpolated inputs keeps the general path.
    let opts = MasterOptions {
        algorithm: Algorithm::GaussSeidel,
        ..Default::default()
    };
    assert!(build(&links(), opts).unwrap().flat.is_none());
}

/// Monolithic form: y = [x1, x2, v1, v2].
impl OdeProblem for TwoMass {
    fn dim(&self) -> usize {
        4
    }
    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) {
        let f = self.kc * (y[1] - y[0]) + self.cc * (y[3] - y[2]);
        dy[0] = y[2];
        dy[1] = y[3];
        dy[2] = (-self.k1 * y[0] - self.c1 * y[2] + f) / self.m1;
        dy[3] = (-f + self.f0 * (self.omega * t).sin()) / self.m2;
    }
}
