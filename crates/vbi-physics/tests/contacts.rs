//! The monolithic systems with several contacts (axle j at x0 + v t − d_j): Frýba's closed form
//! summed over the axles of a train, superposition and scaling of moving forces, K identical
//! sprung masses as one K times heavier vehicle, modal and FE bridges, RK45, RK4 and Newmark.

use vbi_physics::closed_form::fryba_deflection;
use vbi_physics::coupled::{vehicle_contacts, Contact};
use vbi_physics::{
    BridgeParams, CoupledSystem, FeBeam, FeCoupledSystem, FeOptions, LoadModel, ModalBridge,
    Motion, VehicleParams,
};
use vbi_solvers::newmark;
use vbi_solvers::{dopri5, rk4, Grid, OdeProblem};

const V: f64 = 160.0 / 3.6;
/// Two bogies of two axles (2.5 m apart, bogie centres 11 m apart).
const AXLES: [(f64, f64); 4] = [(0.0, 1.4e5), (2.5, 1.4e5), (11.0, 1.7e5), (13.5, 1.7e5)];

fn motion() -> Motion {
    Motion { speed: V, x0: 0.0 }
}

fn modal(n_modes: usize, damping: f64) -> ModalBridge {
    ModalBridge::new(BridgeParams {
        n_modes,
        damping,
        ..Default::default()
    })
    .unwrap()
}

fn fe_beam(elements: usize) -> FeBeam {
    let opts = FeOptions {
        elements,
        ..Default::default()
    };
    FeBeam::new(&BridgeParams::default(), &opts).unwrap()
}

/// Midspan deflection at every grid point, by RK4 (`substeps` per interval) or RK45.
fn midspan_rk(sys: &CoupledSystem, grid: &Grid, substeps: Option<usize>) -> Vec<f64> {
    let y0 = vec![0.0; OdeProblem::dim(sys)];
    let mut w = Vec::new();
    let observe = |t: f64, y: &[f64]| w.push(sys.outputs(t, y).w_mid);
    match substeps {
        Some(s) => {
            rk4::integrate(sys, &y0, grid, s, observe).unwrap();
        }
        None => {
            let o = dopri5::Options {
                rtol: 1e-12,
                atol: 1e-16,
                ..Default::default()
            };
            dopri5::integrate(sys, &y0, grid, &o, observe).unwrap();
        }
    }
    w
}

/// Frýba's midspan deflection of the axles on the span at t (valid while none has left).
fn fryba(p: &BridgeParams, axles: &[(f64, f64)], n_modes: usize, t: f64) -> f64 {
    axles
        .iter()
        .filter(|&&(d, _)| t > d / V)
        .map(|&(d, force)| fryba_deflection(p, force, V, n_modes, t - d / V, 15.0))
        .sum()
}

#[test]
fn moving_axles_match_frybas_closed_form_summed_over_the_axles() {
    let b = modal(5, 0.0);
    let p = b.params().clone();
    let sys = CoupledSystem::moving_forces(b, motion(), &AXLES).unwrap();
    // Until the first axle leaves the span.
    let grid = Grid::new(0.0, p.length / V, 0.005).unwrap();
    for (name, substeps) in [("rk45", None), ("rk4", Some(200))] {
        let w = midspan_rk(&sys, &grid, substeps);
        let (mut err, mut peak) = (0.0_f64, 0.0_f64);
        for (i, wi) in w.iter().enumerate() {
            let exact = fryba(&p, &AXLES, 5, grid.t(i));
            peak = peak.max(exact.abs());
            err = err.max((wi - exact).abs());
        }
        assert!(peak > 0.02, "{peak}");
        eprintln!("{name}: error {:.2e} of the peak {peak:.4e} m", err / peak);
        assert!(
            err <= 1e-8 * peak,
            "{name}: error {err:e} of the peak {peak:e}"
        );
    }
}

/// Midspan deflection of `sys` at every grid point by Newmark (average acceleration).
fn midspan_newmark<P: vbi_solvers::SecondOrderProblem>(
    p: &mut P,
    grid: &Grid,
    w_mid: impl Fn(f64, &[f64], &[f64], &[f64]) -> f64,
) -> Vec<f64> {
    let n = p.dim();
    let mut w = Vec::new();
    newmark::integrate(
        p,
        newmark::Params::default(),
        &vec![0.0; n],
        &vec![0.0; n],
        grid,
        4,
        |t, u, v, a| w.push(w_mid(t, u, v, a)),
    )
    .unwrap();
    w
}

/// Checks `all` = Σ `parts` and `scaled` = k × `one` to round-off of the peak.
fn check_linear(all: &[f64], parts: &[Vec<f64>], scaled: &[f64], one: &[f64], k: f64, what: &str) {
    let peak = all.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
    assert!(peak > 1e-4, "{what}: {peak}");
    for (i, a) in all.iter().enumerate() {
        let s: f64 = parts.iter().map(|p| p[i]).sum();
        assert!(
            (a - s).abs() <= 1e-12 * peak,
            "{what} step {i}: {a} vs Σ {s}"
        );
        assert!(
            (scaled[i] - k * one[i]).abs() <= 1e-12 * peak,
            "{what} step {i}: {} vs {k} × {}",
            scaled[i],
            one[i]
        );
    }
}

/// The train with the load of every axle but `j` set to zero (the same contacts, so the same
/// breakpoints and steps: a fixed-step solution is then linear in the loads to round-off).
fn only(axles: &[(f64, f64)], j: usize) -> Vec<(f64, f64)> {
    axles
        .iter()
        .enumerate()
        .map(|(i, &(d, p))| (d, if i == j { p } else { 0.0 }))
        .collect()
}

#[test]
fn moving_axles_superpose_and_identical_ones_scale_on_modal_and_fe_bridges() {
    let axles = [(0.0, 1.2e5), (4.0, 0.9e5), (17.0, 1.6e5)];
    let grid = Grid::new(0.0, 1.5, 0.004).unwrap();
    let same = [axles[0]; 3];
    let singles: Vec<Vec<(f64, f64)>> = (0..axles.len()).map(|j| only(&axles, j)).collect();
    // Modal bridge, damped: RK4 and Newmark (fixed steps: linear in the loads).
    let modal_sys = |a: &[(f64, f64)]| CoupledSystem::moving_forces(modal(4, 1744.0), motion(), a);
    let rk = |a: &[(f64, f64)]| midspan_rk(&modal_sys(a).unwrap(), &grid, Some(4));
    let parts: Vec<Vec<f64>> = singles.iter().map(|a| rk(a)).collect();
    check_linear(
        &rk(&axles),
        &parts,
        &rk(&same),
        &rk(&same[..1]),
        3.0,
        "modal rk4",
    );
    let nm = |a: &[(f64, f64)]| {
        let sys = modal_sys(a).unwrap();
        let obs = sys.clone();
        midspan_newmark(&mut sys.clone(), &grid, |t, u, v, acc| {
            obs.outputs_with(t, u, v, acc).w_mid
        })
    };
    let parts: Vec<Vec<f64>> = singles.iter().map(|a| nm(a)).collect();
    check_linear(
        &nm(&axles),
        &parts,
        &nm(&same),
        &nm(&same[..1]),
        3.0,
        "modal newmark",
    );
    // FE bridge: Newmark with the banded factor.
    let fe = |a: &[(f64, f64)]| {
        let mut sys = FeCoupledSystem::moving_forces(fe_beam(12), motion(), a).unwrap();
        let obs = sys.clone();
        midspan_newmark(&mut sys, &grid, |t, u, v, acc| {
            obs.outputs_with(t, u, v, acc).w_mid
        })
    };
    let parts: Vec<Vec<f64>> = singles.iter().map(|a| fe(a)).collect();
    check_linear(
        &fe(&axles),
        &parts,
        &fe(&same),
        &fe(&same[..1]),
        3.0,
        "FE newmark",
    );
}

/// Midspan deflection and first body displacement of the FE system by Newmark.
fn fe_vehicles(contacts: Vec<Contact>, grid: &Grid) -> Vec<(f64, f64)> {
    let mut sys = FeCoupledSystem::with_contacts(fe_beam(10), motion(), contacts).unwrap();
    let obs = sys.clone();
    let n = sys.n_dof();
    let mut out = Vec::new();
    newmark::integrate(
        &mut sys,
        newmark::Params::default(),
        &vec![0.0; n],
        &vec![0.0; n],
        grid,
        2,
        |t, u, v, a| {
            let o = obs.outputs_with(t, u, v, a);
            out.push((o.w_mid, o.u));
        },
    )
    .unwrap();
    out
}

#[test]
fn identical_sprung_masses_at_one_place_move_as_one_heavier_vehicle() {
    // Three copies of the seed's vehicle at one place: each body moves as one vehicle of three
    // times the mass, stiffness and damping (the bridge sees three times its force).
    let v = VehicleParams::default();
    let triple = VehicleParams {
        mass: 3.0 * v.mass,
        stiffness: 3.0 * v.stiffness,
        damping: 3.0 * v.damping,
        ..v.clone()
    };
    let grid = Grid::new(0.0, 1.2, 0.002).unwrap();
    let close = |a: &[(f64, f64)], b: &[(f64, f64)], what: &str| {
        let peak = a
            .iter()
            .fold(0.0_f64, |m, x| m.max(x.0.abs()).max(x.1.abs()));
        for (i, (x, y)) in a.iter().zip(b).enumerate() {
            let e = (x.0 - y.0).abs().max((x.1 - y.1).abs());
            assert!(e <= 1e-9 * peak, "{what} step {i}: {x:?} vs {y:?}");
        }
    };
    // Modal bridge, RK4: the state of three bodies against one.
    let run_modal = |vehicles: &[(f64, VehicleParams)]| {
        let sys = CoupledSystem::sprung_masses(modal(3, 1744.0), motion(), vehicles, 9.81).unwrap();
        let mut out = Vec::new();
        rk4::integrate(&sys, &vec![0.0; OdeProblem::dim(&sys)], &grid, 2, |t, y| {
            let o = sys.outputs(t, y);
            out.push((o.w_mid, o.u));
        })
        .unwrap();
        out
    };
    let three = run_modal(&[(0.0, v.clone()), (0.0, v.clone()), (0.0, v.clone())]);
    close(&three, &run_modal(&[(0.0, triple.clone())]), "modal");
    // FE bridge, Newmark: the three rank-one contact terms of the effective matrix are solved by
    // the Woodbury update, the single one by Sherman-Morrison.
    let three = fe_vehicles(vehicle_contacts(&vec![(0.0, v.clone()); 3], 9.81), &grid);
    close(
        &three,
        &fe_vehicles(vehicle_contacts(&[(0.0, triple)], 9.81), &grid),
        "FE",
    );
}

#[test]
fn vehicles_at_several_places_agree_between_newmark_and_rk45() {
    // Two sprung masses 8 m apart on the modal bridge: Newmark at a small step against RK45.
    let v = VehicleParams::default();
    let sys = CoupledSystem::sprung_masses(
        modal(3, 1744.0),
        motion(),
        &[(0.0, v.clone()), (8.0, v)],
        9.81,
    )
    .unwrap();
    assert_eq!(sys.n_dof(), 5);
    let grid = Grid::new(0.0, 1.2, 0.002).unwrap();
    let rk45 = midspan_rk(&sys, &grid, None);
    let obs = sys.clone();
    let mut structured = sys;
    let mut w = Vec::new();
    newmark::integrate(
        &mut structured,
        newmark::Params::default(),
        &[0.0; 5],
        &[0.0; 5],
        &grid,
        20,
        |t, u, v, a| w.push(obs.outputs_with(t, u, v, a).w_mid),
    )
    .unwrap();
    let peak = rk45.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
    let err = rk45
        .iter()
        .zip(&w)
        .fold(0.0_f64, |m, (a, b)| m.max((a - b).abs()));
    // Newmark's O(h²) error at h = 0.1 ms.
    assert!(err < 1e-4 * peak, "{err:e} of {peak:e}");
}

#[test]
fn bad_contacts_are_refused_naming_the_field() {
    let err = |contacts: Vec<Contact>| {
        CoupledSystem::with_contacts(modal(1, 0.0), motion(), contacts.clone())
            .unwrap_err()
            .to_string()
    };
    assert!(err(vec![]).contains("contacts"));
    let force = |offset: f64, p: f64| Contact {
        offset,
        load: LoadModel::Force { p },
    };
    let e = err(vec![force(0.0, 1.0), force(-2.0, 1.0)]);
    assert!(e.contains("contacts[1].offset"), "{e}");
    let e = err(vec![force(0.0, 1.0), force(1.0, f64::NAN)]);
    assert!(e.contains("contacts[1].P"), "{e}");
    let bad = VehicleParams {
        mass: 0.0,
        ..Default::default()
    };
    let mut c = vehicle_contacts(&[(0.0, VehicleParams::default()), (3.0, bad)], 9.81);
    c.push(force(5.0, 1e5));
    let e = err(c.clone());
    assert!(e.contains("contacts[1].vehicle.M"), "{e}");
    let e = FeCoupledSystem::with_contacts(fe_beam(4), motion(), c)
        .unwrap_err()
        .to_string();
    assert!(e.contains("contacts[1].vehicle.M"), "{e}");
    // One contact keeps the field names of a scenario.
    let e = err(vehicle_contacts(
        &[(
            0.0,
            VehicleParams {
                stiffness: -1.0,
                ..Default::default()
            },
        )],
        9.81,
    ));
    assert!(e.contains("vehicle.k"), "{e}");
}

#[test]
fn the_fe_dynamics_with_zeta_steps_its_overdamped_high_modes_and_matches_the_monolithic_fe() {
    // zeta on the FE beam is Rayleigh damping (ratio zeta at modes 1 and 2): the highest of the
    // 2 × 100 modes are damped thousands of times critically. The exact modal stepper of the
    // Bridge FMU against the monolithic FE system (Newmark, 20 µs), two axles.
    use vbi_physics::{BridgeDynamics, ContactPath, FeDynamics};
    let p = BridgeParams {
        zeta: Some(0.02),
        damping: 0.0,
        ..Default::default()
    };
    let axles = [(0.0, 1.5e5), (6.0, 1.5e5)];
    let mut d = FeDynamics::new(&p, 100).unwrap();
    let rates = d.modes().damping_rates();
    let zmax = rates
        .iter()
        .zip(d.modes().omegas())
        .fold(0.0_f64, |m, (r, w)| m.max(r / (2.0 * w)));
    assert!(zmax > 100.0, "{zmax}");
    let h = 0.002;
    let grid = Grid::new(0.0, 1.0, h).unwrap();
    let mut fmu_like = vec![0.0];
    for i in 0..grid.n {
        let t = grid.t(i);
        let paths: Vec<ContactPath> = axles
            .iter()
            .map(|&(o, f)| ContactPath::constant(V * t - o, V, f))
            .collect();
        d.advance(grid.t(i + 1) - t, &paths).unwrap();
        let mut c = [0.0; 4];
        fmu_like.push(d.values(&paths, &mut c)[0]);
    }
    let opts = FeOptions {
        elements: 100,
        ..Default::default()
    };
    let beam = FeBeam::new(&p, &opts).unwrap();
    let mut sys = FeCoupledSystem::moving_forces(beam, motion(), &axles).unwrap();
    let obs = sys.clone();
    let mono = midspan_newmark(&mut sys, &grid, |t, u, v, a| {
        obs.outputs_with(t, u, v, a).w_mid
    });
    let peak = mono.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
    let err = mono
        .iter()
        .zip(&fmu_like)
        .fold(0.0_f64, |m, (a, b)| m.max((a - b).abs()));
    assert!(d.state_is_finite());
    eprintln!(
        "FE with zeta: exact modal step vs Newmark {:.2e} of the peak",
        err / peak
    );
    // Newmark's O(h²) error at 0.5 ms (4 sub-steps of the 2 ms grid): 1.7e-5 of the peak.
    assert!(err < 1e-4 * peak, "{err:e} of {peak:e}");
}
