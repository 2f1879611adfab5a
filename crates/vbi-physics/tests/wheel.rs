//! The vehicle with a wheel on the monolithic systems (docs/design.md §1): the limit of a light wheel
//! on a stiff contact is the seed's sprung mass; RK45, RK4 and Newmark on the modal bridge and
//! Newmark on the FE bridge agree; the undamped vehicle on rigid track conserves its energy
//! through lift-offs; bad parameters name their field.

use vbi_physics::coupled::{Contact, LoadModel};
use vbi_physics::{
    BridgeParams, CoupledSystem, FeBeam, FeCoupledSystem, FeOptions, ModalBridge, Motion,
    VehicleParams,
};
use vbi_solvers::newmark;
use vbi_solvers::{dopri5, rk4, Event, Grid, OdeProblem};

const G: f64 = 9.81;

fn motion() -> Motion {
    Motion {
        speed: 160.0 / 3.6,
        x0: 0.0,
    }
}

fn modal(n_modes: usize, vehicle: VehicleParams) -> CoupledSystem {
    let bridge = ModalBridge::new(BridgeParams {
        n_modes,
        ..Default::default()
    })
    .unwrap();
    CoupledSystem::new(bridge, LoadModel::Oscillator { vehicle, g: G }, motion()).unwrap()
}

fn tight() -> dopri5::Options {
    dopri5::Options {
        rtol: 1e-10,
        atol: 1e-14,
        ..Default::default()
    }
}

/// (w_mid, F) on the grid by RK45, and the events.
fn rk45(sys: &CoupledSystem, grid: &Grid) -> (Vec<(f64, f64)>, Vec<Event>) {
    let mut out = Vec::new();
    let mut evs = Vec::new();
    dopri5::integrate_events(
        sys,
        &vec![0.0; sys.dim()],
        grid,
        &tight(),
        |t, y| {
            let o = sys.outputs(t, y);
            out.push((o.w_mid, o.force));
        },
        |e| evs.push(*e),
    )
    .unwrap();
    (out, evs)
}

fn max_diff(a: &[(f64, f64)], b: &[(f64, f64)]) -> (f64, f64) {
    a.iter().zip(b).fold((0.0, 0.0), |m, (x, y)| {
        (m.0.max((x.0 - y.0).abs()), m.1.max((x.1 - y.1).abs()))
    })
}

fn peak(a: &[(f64, f64)]) -> (f64, f64) {
    a.iter()
        .fold((0.0, 0.0), |m, x| (m.0.max(x.0.abs()), m.1.max(x.1.abs())))
}

#[test]
fn a_light_wheel_on_a_stiff_contact_tends_to_the_sprung_mass() {
    // m_w = 2200 kg / 10^i, k_h = 2.29e9 N/m · 10^i: the extra mass and the contact's give
    // both vanish. The peak difference of w_mid from the seed's vehicle, relative to its peak,
    // falls with m_w: measured (README table) 1.3e-1, 1.3e-2, 1.3e-3, 1.3e-4.
    let grid = Grid::new(0.0, 1.2, 0.002).unwrap();
    let (sprung, _) = rk45(&modal(1, VehicleParams::default()), &grid);
    let scale = peak(&sprung);
    let mut last = f64::INFINITY;
    for i in 0..4 {
        let f = 10f64.powi(i);
        let v = VehicleParams {
            wheel_mass: 2200.0 / f,
            contact_stiffness: 2.29e9 * f,
            ..Default::default()
        };
        let (wheel, evs) = rk45(&modal(1, v), &grid);
        assert!(evs.is_empty(), "no lift-off: {evs:?}");
        let (dw, df) = max_diff(&wheel, &sprung);
        let (rw, rf) = (dw / scale.0, df / scale.1);
        println!(
            "m_w {:.3} kg, k_h {:.3e} N/m: w_mid {rw:.3e}, F {rf:.3e}",
            2200.0 / f,
            2.29e9 * f
        );
        assert!(
            rw < 0.2 * last && rw < 0.2 / f,
            "step {i}: {rw:e} after {last:e}"
        );
        last = rw;
    }
}

/// The wheel preset on the seed's vehicle.
fn wheel() -> VehicleParams {
    VehicleParams::default().with_preset_wheel()
}

#[test]
fn rk45_rk4_newmark_and_the_fe_bridge_agree_on_the_wheel_vehicle() {
    // 160 km/h over the seed's bridge, 3 modes; the contact mode is ~162 Hz. RK45 at rtol 1e-10
    // is the reference; RK4 and Newmark at 0.05 ms resolve the contact mode (Newmark's period
    // error (ωh)²/12 = 2e-4); the FE bridge of 30 elements by Newmark at 0.05 ms. Measured, of
    // the peaks (7.532 mm, 203.2 kN): RK4 2.6e-11 in w_mid and 1.6e-7 in F, Newmark 2.2e-6 and
    // 6.2e-4, FE 2.2e-3 and 7.3e-3 (its peak w_mid 0.04 % below the three-mode one).
    let grid = Grid::new(0.0, 1.2, 5e-4).unwrap();
    let sys = modal(3, wheel());
    let (reference, evs) = rk45(&sys, &grid);
    assert!(evs.is_empty());
    let scale = peak(&reference);
    let mut rk = Vec::new();
    rk4::integrate(&sys, &vec![0.0; sys.dim()], &grid, 10, |t, y| {
        let o = sys.outputs(t, y);
        rk.push((o.w_mid, o.force));
    })
    .unwrap();
    let nd = sys.n_dof();
    let mut nm = Vec::new();
    newmark::integrate(
        &mut sys.clone(),
        newmark::Params::default(),
        &vec![0.0; nd],
        &vec![0.0; nd],
        &grid,
        10,
        |t, u, v, a| {
            let o = sys.outputs_with(t, u, v, a);
            nm.push((o.w_mid, o.force));
        },
    )
    .unwrap();
    let beam = FeBeam::new(
        &BridgeParams::default(),
        &FeOptions {
            elements: 30,
            ..Default::default()
        },
    )
    .unwrap();
    let mut fe_sys = FeCoupledSystem::new(
        beam,
        LoadModel::Oscillator {
            vehicle: wheel(),
            g: G,
        },
        motion(),
    )
    .unwrap();
    let observer = fe_sys.clone();
    let nf = fe_sys.n_dof();
    let mut fe = Vec::new();
    newmark::integrate(
        &mut fe_sys,
        newmark::Params::default(),
        &vec![0.0; nf],
        &vec![0.0; nf],
        &grid,
        10,
        |t, u, v, a| {
            let o = observer.outputs_with(t, u, v, a);
            fe.push((o.w_mid, o.force));
        },
    )
    .unwrap();
    for (name, run, tol_w, tol_f) in [
        ("rk4", &rk, 1e-9, 1e-6),
        ("newmark", &nm, 1e-5, 2e-3),
        ("fe", &fe, 5e-3, 2e-2),
    ] {
        let (dw, df) = max_diff(run, &reference);
        let (pw, pf) = peak(run);
        println!(
            "{name}: w_mid {:.3e}, F {:.3e}; peaks {:.3e} {:.3e} vs {:.3e} {:.3e}",
            dw / scale.0,
            df / scale.1,
            pw,
            pf,
            scale.0,
            scale.1
        );
        assert!(dw < tol_w * scale.0, "{name}: w_mid {dw:e}");
        assert!(df < tol_f * scale.1, "{name}: F {df:e}");
        assert!(
            (pw / scale.0 - 1.0).abs() < 5e-3,
            "{name}: peak w_mid {pw:e}"
        );
    }
}

/// Energy of the undamped body and wheel on rigid track: kinetic, suspension, and the Hertz
/// spring with gravity (V(z) = k_h z²/2 in contact, k_h δ²/2 − W (z + δ) above it, δ = W/k_h).
fn energy(v: &VehicleParams, [u, ud, z, zd]: [f64; 4]) -> f64 {
    let w = v.total_mass() * G;
    let delta = w / v.contact_stiffness;
    let hertz = if z >= -delta {
        0.5 * v.contact_stiffness * z * z
    } else {
        0.5 * v.contact_stiffness * delta * delta - w * (z + delta)
    };
    0.5 * v.mass * ud * ud
        + 0.5 * v.wheel_mass * zd * zd
        + 0.5 * v.stiffness * (u - z).powi(2)
        + hertz
}

#[test]
fn the_undamped_vehicle_on_rigid_track_conserves_energy_through_its_lift_offs() {
    // Far before the bridge (rigid track), no suspension damping, the wheel kicked upward at
    // 0.3 m/s: its contact oscillation (0.3 / 1020 = 0.29 mm) exceeds the static compression
    // (W / k_h = 82 µm), so it lifts off again and again. Measured: 387 events in 2 s, the
    // energy kept to 4e-10 of 99 J.
    let v = VehicleParams {
        damping: 0.0,
        ..wheel()
    };
    let bridge = ModalBridge::new(BridgeParams::default()).unwrap();
    let sys = CoupledSystem::with_contacts(
        bridge,
        Motion {
            speed: 0.0,
            x0: -100.0,
        },
        vec![Contact {
            offset: 0.0,
            load: LoadModel::Oscillator {
                vehicle: v.clone(),
                g: G,
            },
        }],
    )
    .unwrap();
    let nd = sys.n_dof();
    let mut y0 = vec![0.0; 2 * nd];
    y0[nd + sys.body_dof(0) + 1] = -0.3;
    let b = sys.body_dof(0);
    let state = |y: &[f64]| [y[b], y[nd + b], y[b + 1], y[nd + b + 1]];
    let e0 = energy(&v, state(&y0));
    let grid = Grid::new(0.0, 2.0, 1e-3).unwrap();
    let opts = dopri5::Options {
        rtol: 1e-12,
        atol: 1e-16,
        ..Default::default()
    };
    let mut drift: f64 = 0.0;
    let mut evs = Vec::new();
    dopri5::integrate_events(
        &sys,
        &y0,
        &grid,
        &opts,
        |_, y| drift = drift.max((energy(&v, state(y)) - e0).abs()),
        |e| evs.push(*e),
    )
    .unwrap();
    println!(
        "energy drift {:.3e} of {e0:.3e} J, {} events",
        drift / e0,
        evs.len()
    );
    assert!(evs.len() >= 10 && !evs[0].rising, "{evs:?}");
    assert!(drift < 1e-9 * e0, "energy drift {drift:e} of {e0:e} J");
}

#[test]
fn k_h_without_m_w_or_the_reverse_names_the_field() {
    for (v, field) in [
        (
            VehicleParams {
                contact_stiffness: 1e9,
                ..Default::default()
            },
            "vehicle.m_w",
        ),
        (
            VehicleParams {
                wheel_mass: 1e3,
                ..Default::default()
            },
            "vehicle.k_h",
        ),
        (
            VehicleParams {
                wheel_mass: -1.0,
                contact_stiffness: 1e9,
                ..Default::default()
            },
            "vehicle.m_w",
        ),
    ] {
        let bridge = ModalBridge::new(BridgeParams::default()).unwrap();
        let e = CoupledSystem::new(bridge, LoadModel::Oscillator { vehicle: v, g: G }, motion())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains(&format!("`{field}`")) && !e.contains('\n'),
            "{e}"
        );
    }
}
