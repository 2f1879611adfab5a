//! Master tests with the in-process two-mass slaves of [`super::mock`]: convergence to the monolithic
//! solution, observed orders 1, 2, 3 for extrapolation 0, 1, 2, and configuration errors.

use super::mock::{MockSlave, TwoMass};
use super::*;
use crate::importer::Causality;
use std::cell::RefCell;
use std::rc::Rc;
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
    assert!(m
        .communication_points()
        .iter()
        .any(|&t| t > 0.25 && t < 0.25 + 1e-8));
    m.run().unwrap();
    assert_eq!(m.rows().len(), grid.n + 1);
    assert_eq!(m.slaves()[0].steps, 12);
}

/// A mock slave that logs every call, with the values' bit patterns, into a shared log; with
/// `hide_dependencies` it declares no output dependencies (the master then sweeps).
#[derive(Clone)]
struct Traced {
    s: MockSlave,
    log: Rc<RefCell<Vec<String>>>,
    hide_dependencies: bool,
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

impl Traced {
    /// Logs `call` (the function and its references) and the values.
    fn note(&self, call: String, values: &[f64]) {
        let line = format!("{} {call} | {:x?}", self.s.name(), bits(values));
        self.log.borrow_mut().push(line);
    }
}

impl CoSimSlave for Traced {
    fn name(&self) -> &str {
        self.s.name()
    }
    fn real_variable(&self, var: &str) -> Result<(u32, Causality)> {
        self.s.real_variable(var)
    }
    fn can_interpolate_inputs(&self) -> bool {
        self.s.can_interpolate_inputs()
    }
    fn max_output_derivative_order(&self) -> u32 {
        self.s.max_output_derivative_order()
    }
    fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Result<()> {
        self.note(format!("set {vrs:?}"), values);
        self.s.set_real(vrs, values)
    }
    fn get_real(&mut self, vrs: &[u32], values: &mut [f64]) -> Result<()> {
        let r = self.s.get_real(vrs, values);
        self.note(format!("get {vrs:?}"), values);
        r
    }
    fn set_real_input_derivatives(&mut self, vrs: &[u32], o: &[i32], v: &[f64]) -> Result<()> {
        self.note(format!("setder {vrs:?} {o:?}"), v);
        self.s.set_real_input_derivatives(vrs, o, v)
    }
    fn get_real_output_derivatives(&mut self, vrs: &[u32], o: &[i32], v: &mut [f64]) -> Result<()> {
        self.note(format!("getder {vrs:?} {o:?}"), &[]);
        self.s.get_real_output_derivatives(vrs, o, v)
    }
    fn do_step(&mut self, t: f64, h: f64) -> Result<()> {
        self.note("step".into(), &[t, h]);
        self.s.do_step(t, h)
    }
    fn output_dependencies(&self, vr: u32) -> Option<Vec<u32>> {
        (!self.hide_dependencies)
            .then(|| self.s.output_dependencies(vr))
            .flatten()
    }
}

type Log = Rc<RefCell<Vec<String>>>;

/// A traced two-mass master recording a.x, b.x (read with the exchange) and b.f.
fn traced(opts: &MasterOptions, hide_dependencies: bool) -> (Master<Traced>, Log) {
    let log = Log::default();
    let (a, b) = TwoMass::default().slaves(1e-3);
    let wrap = |s| Traced {
        s,
        log: log.clone(),
        hide_dependencies,
    };
    let rec = vec![
        (0, "x".to_string()),
        (1, "x".to_string()),
        (1, "f".to_string()),
    ];
    let grid = Grid::new(0.0, 1.0, 0.01).unwrap();
    let m = Master::new(vec![wrap(a), wrap(b)], &links(), &rec, grid, opts.clone()).unwrap();
    (m, log)
}

/// Every configuration the master distinguishes: algorithm, order p, output derivatives,
/// stepping order, restart points, sweeps.
fn configurations() -> Vec<MasterOptions> {
    let mut all = Vec::new();
    for algorithm in [Algorithm::Jacobi, Algorithm::GaussSeidel] {
        for extrapolation in 0..=2 {
            for (output_derivatives, order, sweeps) in
                [(false, vec![0, 1], 1), (true, vec![1, 0], 2)]
            {
                all.push(MasterOptions {
                    algorithm,
                    extrapolation,
                    output_derivatives,
                    order,
                    sweeps,
                    restart_times: vec![0.333],
                    ..Default::default()
                });
            }
        }
    }
    all
}

#[test]
fn the_fmi_calls_of_a_macro_step_are_as_documented() {
    // Jacobi, zero-order hold: the dependency plan (read a's x, v; set them on b; read b's f
    // with the recorded b.x; set f on a), then every component steps from what it was just set.
    let (mut m, log) = traced(&MasterOptions::default(), false);
    m.step().unwrap();
    m.step().unwrap();
    // The calls without their values.
    let calls = |log: &Log| -> Vec<String> {
        let log = log.borrow();
        let names = log.iter().map(|l| l.split(" |").next().unwrap());
        names.map(str::to_string).collect()
    };
    let exchange = ["a get [1, 2]", "b set [0, 1]", "b get [2, 3]", "a set [0]"];
    let step = ["a step", "b step"];
    let expected: Vec<&str> = [&exchange[..], &step, &exchange, &step, &exchange].concat();
    assert_eq!(calls(&log), expected);
    // Gauss–Seidel a then b, p = 1: a extrapolates f (no derivative before two past values),
    // a's new x, v are read and b interpolates through them; the exchange skips the read of a's
    // outputs (read after its step, nothing set since).
    let opts = MasterOptions {
        algorithm: Algorithm::GaussSeidel,
        extrapolation: 1,
        ..Default::default()
    };
    let (mut m, log) = traced(&opts, false);
    m.step().unwrap();
    m.step().unwrap();
    let after = ["b set [0, 1]", "b get [2, 3]", "a set [0]"];
    let first = ["a step", "a get [1, 2]", "b setder [0, 1] [1, 1]", "b step"];
    let second = [
        "a setder [0] [1]",
        "a step",
        "a get [1, 2]",
        "b setder [0, 1] [1, 1]",
    ];
    let expected: Vec<&str> =
        [&exchange[..], &first, &after, &second, &["b step"], &after].concat();
    assert_eq!(calls(&log), expected);
    // A feedthrough loop (unknown dependencies): sweeps of set-all / read-all per component.
    let (mut m, log) = traced(&MasterOptions::default(), true);
    assert!(!m.has_exchange_plan());
    m.start().unwrap();
    let sweep = ["a set [0]", "a get [1, 2]", "b set [0, 1]", "b get [2]"];
    // sweeps + components = 4 passes at the start, then the read of the recorded b.x.
    let expected: Vec<&str> = [&sweep[..], &sweep, &sweep, &sweep, &["b get [3]"]].concat();
    assert_eq!(calls(&log), expected);
}

#[test]
fn comparing_every_input_value_changes_no_call_and_no_bit() {
    // The invariant that lets the master skip the comparison of input values with what an FMU
    // holds (Inputs::check_values false): the exchange has just set exactly those values. Forcing
    // the comparison on for every component must leave the FMI calls and the rows unchanged.
    for opts in configurations() {
        for hide in [false, true] {
            let what = format!("{opts:?}, dependencies hidden: {hide}");
            let (mut fast, fast_log) = traced(&opts, hide);
            let (mut checked, checked_log) = traced(&opts, hide);
            let (p, od) = (opts.extrapolation, opts.output_derivatives);
            let n = checked.slaves.len();
            checked.inputs = Inputs::new(
                &checked.topo.ports,
                checked.topo.conns.len(),
                p,
                vec![true; n],
            );
            checked.history = History::new(&checked.slaves, &checked.topo, p, od);
            fast.run().unwrap();
            checked.run().unwrap();
            assert_eq!(
                fast.n_steps(),
                101,
                "{what}: 100 grid steps + 1 at the restart"
            );
            assert_eq!(fast.rows().len(), 3 * 101, "{what}");
            assert!(fast.rows().iter().any(|&v| v != 0.0), "{what}");
            assert_eq!(bits(fast.rows()), bits(checked.rows()), "{what}");
            assert_eq!(*fast_log.borrow(), *checked_log.borrow(), "{what}");
        }
    }
}

#[test]
fn a_step_computed_again_from_restored_states_gives_the_same_bits() {
    // Advance changes only the slaves and the exchange buffer: restoring both and advancing
    // again (what iterative coupling and rejected adaptive steps do) must give the rows of a run
    // that never retried, with the same calls once the discarded attempts are left out.
    for opts in configurations() {
        let what = format!("{opts:?}");
        let (mut plain, plain_log) = traced(&opts, false);
        plain.run().unwrap();
        let (mut m, log) = traced(&opts, false);
        m.start().unwrap();
        let mut k = 0;
        while let Some(iv) = m.schedule.interval() {
            if k % 7 == 3 || iv.restart {
                let (slaves, plan) = (m.slaves.clone(), m.plan.clone());
                let kept = log.borrow().len();
                m.advance(&iv).unwrap();
                (m.slaves, m.plan) = (slaves, plan);
                log.borrow_mut().truncate(kept);
            }
            m.advance(&iv).unwrap();
            m.schedule.advance();
            m.accept(&iv, 1).unwrap();
            k += 1;
        }
        assert!(m.done() && k == plain.n_steps(), "{what}");
        assert_eq!(bits(m.rows()), bits(plain.rows()), "{what}");
        assert_eq!(*log.borrow(), *plain_log.borrow(), "{what}");
    }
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
