//! The master's stepping loop does not allocate: a counting global allocator around
//! `Master::step` (in-process mock slaves, Jacobi and Gauss–Seidel, extrapolation 0..2, restarts;
//! explicit, iterative (Aitken), IQN-ILS and Jacobian coupling with rollback; adaptive steps with
//! rejections; energy accounting with NEPCE).
//!
//! The counter is per thread: the test harness's other threads (and anything else the process
//! runs) allocate whenever they like, and only the allocations of the thread that steps the master
//! count. A process-wide counter made this test fail at random on a busy machine.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

thread_local! {
    // `const` initialisation: no lazy allocation of the slot itself inside the allocator.
    static ALLOCS: Cell<usize> = const { Cell::new(0) };
}

fn count() {
    // `try_with`: during thread teardown the slot may be gone; such allocations are not ours.
    let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
}

fn allocations() -> usize {
    ALLOCS.with(Cell::get)
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        count();
        // SAFETY: forwarded unchanged.
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        // SAFETY: forwarded unchanged.
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        count();
        // SAFETY: forwarded unchanged.
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

use vbi_cosim::master::mock::TwoMass;
use vbi_cosim::master::{
    AdaptiveOptions, Algorithm, Coupling, IterationOptions, Link, Master, MasterOptions, PowerBond,
    Relaxation,
};
use vbi_cosim::solvers::Grid;

#[test]
fn the_counter_sees_this_threads_allocations() {
    let before = allocations();
    let v = std::hint::black_box(vec![1u8; 64]);
    assert_eq!(allocations(), before + 1, "{}", v.len());
}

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

/// Steps a two-mass master with `opts` to the end; returns (steps, allocations while stepping).
fn run_counting(
    opts: MasterOptions,
    h: f64,
) -> (usize, usize, Master<vbi_cosim::master::mock::MockSlave>) {
    let (a, b) = TwoMass::default().slaves(1e-3);
    let grid = Grid::new(0.0, 1.0, h).unwrap();
    let rec = vec![(0, "x".to_string()), (1, "f".to_string())];
    let mut m = Master::new(vec![a, b], &links(), &rec, grid, opts).unwrap();
    m.start().unwrap();
    let before = allocations();
    let mut steps = 0;
    while m.step().unwrap() {
        steps += 1;
    }
    (steps, allocations() - before, m)
}

#[test]
fn stepping_does_not_allocate() {
    for alg in [Algorithm::Jacobi, Algorithm::GaussSeidel] {
        for p in 0..=2 {
            let opts = MasterOptions {
                algorithm: alg,
                extrapolation: p,
                restart_times: vec![0.3337],
                power_bonds: vec![PowerBond { effort: 0, flow: 2 }],
                nepce: p == 1,
                ..Default::default()
            };
            let (steps, allocs, m) = run_counting(opts, 1e-3);
            assert!(steps >= 1000, "{steps}");
            assert_eq!(allocs, 0, "{alg:?} p = {p}: {allocs} allocations");
            assert_eq!(m.rows().len(), 2 * (1000 + 1));
        }
    }
}

#[test]
fn iterating_rolling_back_and_adapting_do_not_allocate() {
    let schemes = [
        (
            Coupling::Iterative,
            Algorithm::GaussSeidel,
            Relaxation::Aitken(0.5),
        ),
        (
            Coupling::Iterative,
            Algorithm::Jacobi,
            Relaxation::Constant(0.7),
        ),
        (Coupling::IqnIls, Algorithm::Jacobi, Relaxation::Aitken(0.5)),
        (
            Coupling::IqnIls,
            Algorithm::GaussSeidel,
            Relaxation::Aitken(0.5),
        ),
        (
            Coupling::Jacobian,
            Algorithm::Jacobi,
            Relaxation::Aitken(0.5),
        ),
        (
            Coupling::Jacobian,
            Algorithm::GaussSeidel,
            Relaxation::Aitken(0.5),
        ),
        (
            Coupling::Explicit,
            Algorithm::Jacobi,
            Relaxation::Aitken(0.5),
        ),
    ];
    for (coupling, algorithm, relaxation) in schemes {
        for p in 0..=2 {
            for adaptive in [false, true] {
                let what = format!("{coupling:?} {algorithm:?} p = {p} adaptive {adaptive}");
                if coupling == Coupling::Explicit && !adaptive {
                    continue;
                }
                let opts = MasterOptions {
                    algorithm,
                    extrapolation: p,
                    coupling,
                    restart_times: vec![0.3337],
                    power_bonds: vec![PowerBond { effort: 0, flow: 2 }],
                    iteration: IterationOptions {
                        rtol: 1e-9,
                        relaxation,
                        nominal: vec![10.0, 0.5, 2.0],
                        ..Default::default()
                    },
                    adaptive: adaptive.then(|| AdaptiveOptions::new(1e-4, 0.02)),
                    ..Default::default()
                };
                let h = if adaptive { 0.02 } else { 1e-2 };
                let (steps, allocs, m) = run_counting(opts, h);
                let s = m.stats();
                let iterated = coupling != Coupling::Explicit;
                // 1 s in steps of 0.01 s, or adaptive, at least as many as its longest step needs.
                let foreseen = if adaptive { 1.0 / s.h_max } else { 100.0 };
                assert!(
                    steps as f64 >= foreseen - 1.0 && (s.iterations > s.steps || !iterated),
                    "{what}: {s:?}"
                );
                if adaptive {
                    assert!(s.rejected > 0, "{what}: no rejected step: {s:?}");
                    // Only the recorder may grow, doubling its two buffers, from the rows
                    // foreseen for the first step (1 / 0.02 + 2).
                    let rows = m.times().len() as f64;
                    let doublings = (rows / 52.0).log2().ceil().max(0.0) as usize;
                    assert!(
                        allocs <= 2 * doublings,
                        "{what}: {allocs} allocations, {s:?}"
                    );
                } else {
                    assert_eq!(allocs, 0, "{what}: {allocs} allocations");
                }
            }
        }
    }
}
