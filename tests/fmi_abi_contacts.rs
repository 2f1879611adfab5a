//! The Bridge with K contacts through the C ABI: Frýba's closed form summed over the axles of a
//! train, superposition, the GUID of each K, the damping given two ways; and every step size,
//! speed or stiffness that once made fmi2DoStep run for ever now returns (or is refused) at once.

mod common;

use common::*;
use vbi_cosim::fmi2::bridge::{self as b, contact_vrs};
use vbi_cosim::fmi2::instance::{bridge_guid, Contacts};
use vbi_cosim::fmi2::moving_force as mf;
use vbi_cosim::fmi2::vehicle as veh;
use vbi_cosim::fmi2::{ModelKind, MOVING_FORCE_GUID, VEHICLE_GUID};
use vbi_cosim::physics::closed_form::fryba_deflection;
use vbi_cosim::physics::BridgeParams;

/// A K-contact Bridge in step mode, `n_modes` modes, damping `c`, loaded by axle j at −d_j
/// moving at V with load P_j (held inputs: each contact moves at its speed within a step).
fn train_bridge(axles: &[(f64, f64)], n_modes: i32, c: f64) -> Fmu {
    let k = axles.len();
    let f = Fmu::new(bridge_guid(k));
    assert_eq!(f.setup(0.0, None), OK);
    assert_eq!(f.enter(), OK);
    assert_eq!(f.set_integer(&[b::VR_N_MODES], &[n_modes]), OK);
    assert_eq!(f.set_real(&[b::VR_C], &[c]), OK);
    assert_eq!(f.exit(), OK, "{:?}", f.errors());
    for (j, &(d, p)) in axles.iter().enumerate() {
        let [vf, vx, vvx, _, _] = contact_vrs(k, j + 1);
        assert_eq!(f.set_real(&[vf, vx, vvx], &[p, -d, V]), OK);
    }
    f
}

/// Midspan deflection after each of `n` steps of `h`.
fn midspan(f: &Fmu, n: usize, h: f64) -> Vec<f64> {
    (0..n)
        .map(|_| {
            assert_eq!(f.step(f.time(), h), OK, "{:?}", f.errors());
            f.real(b::VR_MID_W)
        })
        .collect()
}

#[test]
fn a_four_contact_bridge_matches_frybas_closed_form_summed_over_the_axles() {
    // Two bogies of two axles (2.5 m apart, bogie centres 11 m apart), undamped, 5 modes.
    let axles = [(0.0, 1.4e5), (2.5, 1.4e5), (11.0, 1.7e5), (13.5, 1.7e5)];
    let f = train_bridge(&axles, 5, 0.0);
    let params = BridgeParams {
        damping: 0.0,
        ..Default::default()
    };
    let h = 0.002;
    // While the first axle is on the span (Frýba's form holds there).
    let n = (params.length / V / h) as usize;
    let w = midspan(&f, n, h);
    let (mut err, mut peak) = (0.0_f64, 0.0_f64);
    for (i, wi) in w.iter().enumerate() {
        let t = (i + 1) as f64 * h;
        let exact: f64 = axles
            .iter()
            .filter(|&&(d, _)| t > d / V)
            .map(|&(d, p)| fryba_deflection(&params, p, V, 5, t - d / V, 15.0))
            .sum();
        peak = peak.max(exact.abs());
        err = err.max((wi - exact).abs());
    }
    assert!(peak > 0.02, "{peak}");
    eprintln!(
        "4-contact Bridge FMU: error {:.2e} of the peak {peak:.4e} m",
        err / peak
    );
    assert!(err <= 1e-8 * peak, "error {err:e} of the peak {peak:e}");
    // Each contact sees its own deflection; the ones still off the span see none.
    let t = f.time();
    for (j, &(d, _)) in axles.iter().enumerate() {
        let [_, vx, _, vw, _] = contact_vrs(4, j + 1);
        assert!((f.real(vx) - (V * t - d)).abs() < 1e-9);
        assert!(f.real(vw) > 0.0, "contact {}", j + 1);
    }
}

#[test]
fn identical_contacts_scale_and_distinct_ones_superpose_through_the_abi() {
    let axles = [(0.0, 1.2e5), (4.0, 0.9e5), (17.0, 1.6e5)];
    let run = |a: &[(f64, f64)]| midspan(&train_bridge(a, 3, 1744.0), 400, 0.003);
    let all = run(&axles);
    let mut sum = vec![0.0; all.len()];
    for a in &axles {
        sum.iter_mut().zip(run(&[*a])).for_each(|(s, x)| *s += x);
    }
    let scale = all.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
    for (a, s) in all.iter().zip(&sum) {
        assert!((a - s).abs() <= 1e-12 * scale, "{a} vs {s}");
    }
    let one = run(&axles[..1]);
    for (a, x) in run(&[axles[0]; 5]).iter().zip(&one) {
        assert!((a - 5.0 * x).abs() <= 1e-12 * scale, "{a} vs 5 × {x}");
    }
}

#[test]
fn each_contact_count_has_its_guid_and_a_bridge_of_one_keeps_todays() {
    assert_eq!(bridge_guid(1), vbi_cosim::fmi2::BRIDGE_GUID);
    let mut seen = std::collections::HashSet::new();
    for k in 1..=64 {
        let g = bridge_guid(k);
        assert!(seen.insert(g), "duplicate GUID for {k}");
        let kind = ModelKind::from_guid(g).unwrap();
        assert_eq!(kind, ModelKind::Bridge(Contacts::new(k).unwrap()));
        assert_eq!(kind.identifier(), "Bridge");
        let f = Fmu::new(g);
        f.init();
        let [_, _, _, vw, _] = contact_vrs(k, k);
        assert_eq!(f.get_real(&[vw]).0, OK);
    }
    // A GUID of the same pattern for 0, 1 (spelled the new way) or 65 contacts is unknown.
    for bad in ["0000", "0001", "0041", "zz04"] {
        let g = format!("{{8c4e1f3a-2b7d-4e59-9a61-0f3c5d7e{bad}}}");
        let (f, sink) = Fmu::try_new(&g, true);
        assert!(f.is_none(), "{g}");
        let log = sink.lines.lock().unwrap();
        assert!(
            log.iter().any(|l| l.message.contains("unknown fmuGUID")),
            "{log:?}"
        );
    }
    assert!(Contacts::new(0)
        .unwrap_err()
        .to_string()
        .contains("contacts"));
    assert!(Contacts::new(65)
        .unwrap_err()
        .to_string()
        .contains("contacts"));
}

#[test]
fn damping_given_as_c_and_zeta_is_refused_when_initialization_ends() {
    let f = Fmu::new(bridge_guid(2));
    assert_eq!(f.setup(0.0, None), OK);
    assert_eq!(f.enter(), OK);
    // Set in any order: the rule is checked once all parameters are in.
    assert_eq!(f.set_real(&[b::VR_ZETA], &[0.015]), OK);
    assert_eq!(f.exit(), ERR);
    let e = f.errors().join("\n");
    assert!(e.contains("zeta") && e.contains("c = 1744"), "{e}");
    let g = Fmu::new(bridge_guid(2));
    assert_eq!(g.setup(0.0, None), OK);
    assert_eq!(g.enter(), OK);
    assert_eq!(
        g.set_real(&[b::VR_ZETA, b::VR_C, b::VR_F1], &[0.015, 0.0, 4.0]),
        OK
    );
    assert_eq!(g.exit(), OK, "{:?}", g.errors());
    assert_eq!(g.real(b::VR_ZETA), 0.015);
    // zeta ≥ 1 and a negative f1 are refused when set.
    assert_eq!(g.set_real(&[b::VR_ZETA], &[1.0]), ERR);
}

/// A step that must return: fmi2Error with a log line that names `what`.
fn refused(f: &Fmu, h: f64, what: &[&str]) {
    f.clear_log();
    assert_eq!(f.step(f.time(), h), ERR);
    let e = f.errors().join("\n");
    for w in what {
        assert!(e.contains(w), "{w:?} not in {e:?}");
    }
}

#[test]
fn a_step_of_1e300_s_returns_on_every_fmu() {
    let br = loaded_bridge(b::VR_N_MODES, 1);
    refused(&br, 1e300, &["sub-steps", "1e300"]);
    let v = Fmu::new(VEHICLE_GUID);
    v.init();
    refused(&v, 1e300, &["sub-steps", "1e300"]);
    // The MovingForce has no internal steps: the step is exact and immediate.
    let m = Fmu::new(MOVING_FORCE_GUID);
    m.init();
    assert_eq!(m.step(0.0, 1e300), OK);
    assert_eq!(m.real(mf::VR_X), V * 1e300);
}

#[test]
fn a_step_of_1e4_s_on_the_bridge_returns() {
    // 1e7 sub-steps of 1 ms are more work than one step may take: refused at once. A step of
    // 1000 s (free vibration after the crossing, 1e6 sub-steps) is taken.
    let br = loaded_bridge(b::VR_N_MODES, 1);
    refused(&br, 1e4, &["sub-steps", "1e4 s"]);
    let br = loaded_bridge(b::VR_N_MODES, 1);
    assert_eq!(br.step(0.0, 1e3), OK, "{:?}", br.errors());
    assert!(br.real(b::VR_MID_W).abs() < 1e-2);
    let br = loaded_bridge(b::VR_N_MODES, 100);
    refused(&br, 1e3, &["sub-steps", "100 mode(s)"]);
}

#[test]
fn a_contact_speed_of_1e12_or_1e300_is_refused_at_the_next_step() {
    for (vr, value) in [(b::VR_N_MODES, 1), (b::VR_N_ELEMENTS, 2)] {
        for vx in [1e12, 1e300] {
            let br = loaded_bridge(vr, value);
            assert_eq!(br.set_real(&[b::VR_VX], &[vx]), OK);
            refused(&br, 1e-3, &["sub-steps", &format!("{vx:e} m/s")]);
        }
    }
}

#[test]
fn a_vehicle_of_tiny_mass_or_huge_stiffness_is_refused_at_the_next_step() {
    for (vr, value, name) in [
        (veh::VR_MASS, 1e-300, "M = 1e-300"),
        (veh::VR_K, 1e300, "k = 1e300"),
    ] {
        let v = Fmu::new(VEHICLE_GUID);
        assert_eq!(v.setup(0.0, None), OK);
        assert_eq!(v.enter(), OK);
        assert_eq!(v.set_real(&[vr], &[value]), OK);
        assert_eq!(v.exit(), OK);
        assert_eq!(v.set_real(&[veh::VR_W, veh::VR_V], &[1e-3, 0.0]), OK);
        refused(&v, 1e-3, &["sub-steps", name, "rad/s"]);
    }
}

#[test]
fn an_fe_bridge_damped_by_zeta_steps_at_once_and_stays_finite() {
    // zeta on the FE beam is Rayleigh damping: its highest modes are damped hundreds of times
    // critically. Their exact step is in closed form (it took quadrature with 2e5 panels a mode,
    // 20 s for a 1 ms step of 200 elements, and overflowed to NaN).
    let f = Fmu::new(bridge_guid(1));
    assert_eq!(f.setup(0.0, None), OK);
    assert_eq!(f.enter(), OK);
    assert_eq!(f.set_integer(&[b::VR_N_ELEMENTS], &[300]), OK);
    assert_eq!(f.set_real(&[b::VR_C, b::VR_ZETA], &[0.0, 0.02]), OK);
    assert_eq!(f.exit(), OK, "{:?}", f.errors());
    assert_eq!(f.set_real(&[b::VR_F, b::VR_X, b::VR_VX], &[P, 0.0, V]), OK);
    for _ in 0..300 {
        assert_eq!(f.step(f.time(), 1e-3), OK, "{:?}", f.errors());
    }
    let w = f.real(b::VR_MID_W);
    assert!(w > 1e-3 && w < 1e-2, "{w}");
}
