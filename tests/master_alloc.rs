//! The master's stepping loop does not allocate: a counting global allocator around
//! `Master::step` (in-process mock slaves, Jacobi and Gauss–Seidel, extrapolation 0..2, restarts).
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
use vbi_cosim::master::{Algorithm, Link, Master, MasterOptions};
use vbi_cosim::solvers::Grid;

#[test]
fn the_counter_sees_this_threads_allocations() {
    let before = allocations();
    let v = std::hint::black_box(vec![1u8; 64]);
    assert_eq!(allocations(), before + 1, "{}", v.len());
}

#[test]
fn stepping_does_not_allocate() {
    let l = |a: usize, av: &str, b: usize, bv: &str| Link {
        from: (a, av.into()),
        to: (b, bv.into()),
    };
    let links = vec![
        l(1, "f", 0, "f"),
        l(0, "x", 1, "x_in"),
        l(0, "v", 1, "v_in"),
    ];
    for alg in [Algorithm::Jacobi, Algorithm::GaussSeidel] {
        for p in 0..=2 {
            let (a, b) = TwoMass::default().slaves(1e-3);
            let grid = Grid::new(0.0, 1.0, 1e-3).unwrap();
            let opts = MasterOptions {
                algorithm: alg,
                extrapolation: p,
                restart_times: vec![0.3337],
                ..Default::default()
            };
            let rec = vec![(0, "x".to_string()), (1, "f".to_string())];
            let mut m = Master::new(vec![a, b], &links, &rec, grid, opts).unwrap();
            m.start().unwrap();
            let before = allocations();
            let mut steps = 0;
            while m.step().unwrap() {
                steps += 1;
            }
            let after = allocations();
            assert!(steps >= 1000, "{steps}");
            assert_eq!(
                after - before,
                0,
                "{alg:?} p = {p}: {} allocations",
                after - before
            );
            assert_eq!(m.rows().len(), 2 * (grid.n + 1));
        }
    }
}
