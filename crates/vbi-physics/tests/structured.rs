//! The structured second-order form of the modal [`CoupledSystem`] (diagonal modes, each body
//! eliminated, the contacts a Woodbury update) against its dense assembly ([`Dense`], LU or
//! frozen LU + GMRES): one solve of a M + b C + c K, and whole Newmark runs with 1, 5 and 40
//! modes for a sprung mass, a wheel that lifts off, and several contacts of every kind.

use vbi_physics::coupled::{Contact, LoadModel};
use vbi_physics::{BridgeParams, CoupledSystem, ModalBridge, Motion, VehicleParams};
use vbi_solvers::newmark::{self, Dense};
use vbi_solvers::{Event, Grid, SecondOrderProblem};

const G: f64 = 9.81;

fn bridge(n_modes: usize) -> ModalBridge {
    ModalBridge::new(BridgeParams {
        n_modes,
        ..Default::default()
    })
    .unwrap()
}

fn sprung(vehicle: VehicleParams, offset: f64) -> Contact {
    Contact {
        offset,
        load: LoadModel::Oscillator { vehicle, g: G },
    }
}

/// The seed's vehicle at 160 km/h from the left support.
fn one_vehicle(n_modes: usize) -> CoupledSystem {
    let motion = Motion {
        speed: 160.0 / 3.6,
        x0: 0.0,
    };
    CoupledSystem::with_contacts(
        bridge(n_modes),
        motion,
        vec![sprung(VehicleParams::default(), 0.0)],
    )
    .unwrap()
}

/// A leading wheel vehicle, a moving force, a soft sprung mass and a second wheel vehicle.
fn several(n_modes: usize) -> CoupledSystem {
    let v = VehicleParams::default();
    let soft = VehicleParams {
        stiffness: 0.4 * v.stiffness,
        ..v.clone()
    };
    let contacts = vec![
        sprung(v.clone().with_preset_wheel(), 0.0),
        Contact {
            offset: 4.0,
            load: LoadModel::Force { p: 1e5 },
        },
        sprung(soft, 10.0),
        sprung(v.with_preset_wheel(), 17.5),
    ];
    let motion = Motion {
        speed: 200.0 / 3.6,
        x0: 0.0,
    };
    CoupledSystem::with_contacts(bridge(n_modes), motion, contacts).unwrap()
}

/// The outputs (w_mid, a_mid, u, F, w_contact, z) at every grid point, and the events, of a
/// Newmark run from (u0, v0).
fn run<P: SecondOrderProblem>(
    p: &mut P,
    observer: &CoupledSystem,
    (u0, v0): (&[f64], &[f64]),
    grid: &Grid,
    substeps: usize,
) -> (Vec<[f64; 6]>, Vec<Event>) {
    let mut out = Vec::new();
    let mut evs = Vec::new();
    newmark::integrate_events(
        p,
        newmark::Params::default(),
        u0,
        v0,
        grid,
        substeps,
        |t, u, v, a| {
            let o = observer.outputs_with(t, u, v, a);
            out.push([o.w_mid, o.a_mid, o.u, o.force, o.w_contact, o.z]);
        },
        |e| evs.push(*e),
    )
    .unwrap();
    (out, evs)
}

/// Largest difference of each output between the structured and the dense runs, relative to its
/// largest |value|, the largest over the outputs; and the number of events.
fn compare(
    sys: &CoupledSystem,
    u0: &[f64],
    v0: &[f64],
    grid: &Grid,
    substeps: usize,
) -> (f64, usize) {
    let (fast, ev_fast) = run(&mut sys.clone(), sys, (u0, v0), grid, substeps);
    let (slow, ev_slow) = run(&mut Dense::new(sys.clone()), sys, (u0, v0), grid, substeps);
    assert_eq!(ev_fast.len(), ev_slow.len(), "events");
    for (a, b) in ev_fast.iter().zip(&ev_slow) {
        assert!(a.index == b.index && a.rising == b.rising && (a.t - b.t).abs() < 1e-9);
    }
    let err = (0..6)
        .map(|c| {
            let scale = slow.iter().fold(0.0f64, |m, x| m.max(x[c].abs()));
            let err = fast
                .iter()
                .zip(&slow)
                .fold(0.0f64, |m, (x, y)| m.max((x[c] - y[c]).abs()));
            if scale > 0.0 {
                err / scale
            } else {
                err
            }
        })
        .fold(0.0, f64::max);
    (err, ev_fast.len())
}

#[test]
fn structured_newmark_equals_the_dense_one_for_a_sprung_mass() {
    // Of the outputs' peaks, measured: 1 mode 1.1e-12, 5 modes 1.8e-12, 40 modes 1.1e-11 (a_mid;
    // the dense path's GMRES above 48 DOFs stops at a residual of 1e-14).
    let grid = Grid::new(0.0, 0.8, 1e-3).unwrap();
    for n in [1, 5, 40] {
        let sys = one_vehicle(n);
        let z = vec![0.0; sys.n_dof()];
        let (err, _) = compare(&sys, &z, &z, &grid, 2);
        println!("{n} modes: {err:.1e}");
        assert!(err < 1e-10, "{n} modes: {err:e}");
    }
}

#[test]
fn structured_newmark_equals_the_dense_one_through_lift_offs() {
    // The wheel vehicle on the span at 160 km/h, its wheel kicked upward at 0.3 m/s (0.29 mm of
    // contact oscillation against 82 µm of static compression): it lifts off and lands again.
    // Measured: 22, 25, 22 events and 1.8e-11, 2.1e-12, 3.8e-12 for 1, 5, 40 modes (the event
    // times are located by bisection to ~1e-12 s, which moves the solution after each).
    for n in [1, 5, 40] {
        let motion = Motion {
            speed: 160.0 / 3.6,
            x0: 3.0,
        };
        let vehicle = VehicleParams::default().with_preset_wheel();
        let sys =
            CoupledSystem::with_contacts(bridge(n), motion, vec![sprung(vehicle, 0.0)]).unwrap();
        let nd = sys.n_dof();
        let u0 = vec![0.0; nd];
        let mut v0 = vec![0.0; nd];
        v0[sys.body_dof(0) + 1] = -0.3;
        let grid = Grid::new(0.0, 0.1, 1e-4).unwrap();
        let (err, events) = compare(&sys, &u0, &v0, &grid, 1);
        println!("{n} modes: {events} events, {err:.1e}");
        assert!(events >= 2, "{events} events");
        assert!(err < 1e-10, "{n} modes: {err:e}");
    }
}

#[test]
fn structured_newmark_equals_the_dense_one_for_several_contacts() {
    // Two wheel vehicles, a moving force and a sprung mass, entering and leaving the span.
    // Measured: 3.8e-12, 5.3e-12, 4.0e-12 for 1, 5, 40 modes.
    let grid = Grid::new(0.0, 1.0, 1e-3).unwrap();
    for n in [1, 5, 40] {
        let sys = several(n);
        let z = vec![0.0; sys.n_dof()];
        let (err, _) = compare(&sys, &z, &z, &grid, 2);
        println!("{n} modes: {err:.1e}");
        assert!(err < 1e-10, "{n} modes: {err:e}");
    }
}

#[test]
fn one_structured_solve_equals_the_dense_lu() {
    // a M + b C + c K at entry, on the span, at the exit of each contact and beyond.
    for n in [1, 5, 40] {
        let mut sys = several(n);
        let nd = sys.n_dof();
        let mut dense = Dense::new(sys.clone());
        for t in [0.0, 0.1, 0.3, 0.5, 0.85, 2.0] {
            for (a, b, c) in [(1.0, 0.0, 0.0), (1.0, 5e-4, 2.5e-7), (1.0, 0.01, 1e-4)] {
                let rhs: Vec<f64> = (0..nd).map(|i| (i as f64 * 0.7).sin() * 1e4).collect();
                let (mut xs, mut xd) = (vec![0.0; nd], vec![0.0; nd]);
                sys.solve_combination(t, a, b, c, &rhs, &mut xs).unwrap();
                dense.solve_combination(t, a, b, c, &rhs, &mut xd).unwrap();
                // The residual of the structured solution in the dense matrices.
                let (mut m, mut d, mut k) = (vec![0.0; nd], vec![0.0; nd], vec![0.0; nd]);
                dense.mass_mul(t, &xs, &mut m);
                dense.damping_mul(t, &xs, &mut d);
                dense.stiffness_mul(t, &xs, &mut k);
                // Relative to the size of the terms of each row.
                let res = (0..nd)
                    .map(|i| {
                        let size = (a * m[i]).abs() + (b * d[i]).abs() + (c * k[i]).abs();
                        (a * m[i] + b * d[i] + c * k[i] - rhs[i]).abs() / (size + rhs[i].abs())
                    })
                    .fold(0.0, f64::max);
                let err = xs
                    .iter()
                    .zip(&xd)
                    .map(|(x, y)| (x - y).abs())
                    .fold(0.0, f64::max);
                let xmax = xd.iter().fold(0.0f64, |s, x| s.max(x.abs()));
                assert!(
                    res < 1e-12,
                    "{n} modes t {t} ({a},{b},{c}): residual {res:e}"
                );
                assert!(err < 1e-10 * xmax, "{n} modes t {t} ({a},{b},{c}): {err:e}");
            }
        }
    }
}
