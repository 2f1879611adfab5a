//! The Bridge FMU with its FE backend (`n_elements` ≥ 2) through the C ABI: the backend-dependent
//! cases of `fmi_abi.rs` again — normal sequence (against the in-process FE model and Frýba),
//! parameter checks, fixed-parameter rule, reset, FMU state round trips and corruption, input
//! derivatives, two threads. The state machine itself does not depend on the backend.

mod common;

use common::{loaded_bridge, run, Fmu, ERR, OK, P, V};
use vbi_cosim::fmi2::bridge as b;
use vbi_cosim::fmi2::export::*;
use vbi_cosim::fmi2::state_machine::State;
use vbi_cosim::fmi2::BRIDGE_GUID;
use vbi_cosim::physics::{
    closed_form::fryba_deflection, BridgeParams, FeModalStepper, FeModes, FeOptions, PointLoad,
};

#[test]
fn normal_sequence_is_the_fe_model_and_close_to_fryba() {
    let f = loaded_bridge(b::VR_N_ELEMENTS, 60);
    let p = BridgeParams {
        damping: 0.0,
        ..Default::default()
    };
    let modes = FeModes::new(
        &p,
        &FeOptions {
            elements: 60,
            ..Default::default()
        },
    )
    .unwrap();
    let mut st = FeModalStepper::new(&modes);
    let (mut q, mut qd) = (vec![0.0; 120], vec![0.0; 120]);
    let h = 0.0025;
    let peak = p.static_midspan(P);
    let (mut e_model, mut e_fryba) = (0.0_f64, 0.0_f64);
    let mut t = 0.0;
    for k in 0..270 {
        assert_eq!(f.step(t, h), OK);
        let t0 = t;
        st.advance(&modes, &mut q, &mut qd, h, |s| PointLoad {
            x: V * (t0 + s),
            force: P,
        })
        .unwrap();
        t = (k + 1) as f64 * h;
        let w = f.real(b::VR_MID_W);
        e_model = e_model.max((w - modes.deflection(&q, 15.0)).abs());
        e_fryba = e_fryba.max((w - fryba_deflection(&p, P, V, 400, t, 15.0)).abs());
        assert!((f.real(b::VR_W) - modes.deflection(&q, V * t)).abs() < 1e-12 * peak);
    }
    assert!(e_model < 1e-12 * peak, "{e_model:e}");
    assert!(e_fryba < 1e-4 * peak, "{e_fryba:e}");
    assert_eq!(f.get_integer(&[b::VR_N_ELEMENTS]), (OK, vec![60]));
    assert_eq!(fmi2Terminate(f.c), OK);
    assert_eq!(f.state(), State::Terminated);
    assert!(f.errors().is_empty(), "{:?}", f.errors());
}

#[test]
fn n_elements_is_checked_fixed_after_initialization_and_reset_to_modal() {
    let f = Fmu::new(BRIDGE_GUID);
    for n in [1, -1, 1001, i32::MAX, i32::MIN] {
        assert_eq!(f.set_integer(&[b::VR_N_ELEMENTS], &[n]), ERR, "{n}");
        assert!(
            f.last_message().contains("n_elements"),
            "{}",
            f.last_message()
        );
    }
    assert_eq!(f.get_real(&[b::VR_N_ELEMENTS]).0, ERR, "an Integer");
    assert_eq!(f.set_integer(&[b::VR_N_ELEMENTS], &[1000]), OK);
    assert_eq!(f.set_integer(&[b::VR_N_ELEMENTS], &[8]), OK);
    f.init();
    assert_eq!(f.set_integer(&[b::VR_N_ELEMENTS], &[10]), ERR);
    assert!(f.last_message().contains("fixed parameter"));
    assert_eq!(f.get_integer(&[b::VR_N_ELEMENTS]), (OK, vec![8]));
    assert_eq!(f.set_real(&[b::VR_F, b::VR_VX], &[P, V]), OK);
    run(&f, &[b::VR_MID_W], 20, 0.01);
    assert!(f.real(b::VR_MID_W) > 1e-3, "{}", f.real(b::VR_MID_W));
    assert_eq!(fmi2Reset(f.c), OK);
    f.init();
    assert_eq!(f.get_integer(&[b::VR_N_ELEMENTS]), (OK, vec![0]));
}

#[test]
fn fe_state_round_trips_continue_bit_identically_and_corruption_is_refused() {
    let outs = [b::VR_W, b::VR_V, b::VR_MID_W, b::VR_MID_A];
    let f = loaded_bridge(b::VR_N_ELEMENTS, 16);
    run(&f, &outs, 37, 0.003);
    assert_eq!(f.set_input_derivatives(&[b::VR_F], &[1], &[1e4]), OK);
    let s = f.get_state();
    let bytes = f.serialize(s);
    let reference = run(&f, &outs, 40, 0.003);
    assert_eq!(f.set_state(s), OK);
    assert_eq!(run(&f, &outs, 40, 0.003), reference);
    // Another instance (modal by default) takes the FE state from the bytes.
    let g = Fmu::new(BRIDGE_GUID);
    let (st, s3) = g.deserialize(&bytes);
    assert_eq!(st, OK);
    assert_eq!(g.set_state(s3), OK);
    assert_eq!(g.get_integer(&[b::VR_N_ELEMENTS]), (OK, vec![16]));
    assert_eq!(run(&g, &outs, 40, 0.003), reference);
    g.free_state(s3);
    for i in (0..bytes.len()).step_by(11) {
        let mut c = bytes.clone();
        c[i] = c[i].wrapping_add(1);
        assert_eq!(f.deserialize(&c).0, ERR, "byte {i}");
    }
    assert_eq!(f.deserialize(&bytes[..bytes.len() - 3]).0, ERR);
    assert_eq!(f.state(), State::StepComplete);
    f.free_state(s);
}

#[test]
fn fe_input_derivatives_drive_the_load_polynomial() {
    // F ramps from 0 to P over one step of 0.1 s: the FMU integrates F(τ) = P τ / 0.1, which the
    // in-process FE model reproduces.
    let ramp = loaded_bridge(b::VR_N_ELEMENTS, 10);
    assert_eq!(ramp.set_real(&[b::VR_F], &[0.0]), OK);
    assert_eq!(ramp.set_input_derivatives(&[b::VR_F], &[1], &[P / 0.1]), OK);
    assert_eq!(ramp.step(0.0, 0.1), OK);
    assert!((ramp.real(b::VR_F) - P).abs() < 1e-6);
    let p = BridgeParams {
        damping: 0.0,
        ..Default::default()
    };
    let modes = FeModes::new(
        &p,
        &FeOptions {
            elements: 10,
            ..Default::default()
        },
    )
    .unwrap();
    let mut st = FeModalStepper::new(&modes);
    let (mut q, mut qd) = (vec![0.0; 20], vec![0.0; 20]);
    st.advance(&modes, &mut q, &mut qd, 0.1, |s| PointLoad {
        x: V * s,
        force: P * s / 0.1,
    })
    .unwrap();
    let w = modes.deflection(&q, 15.0);
    assert!((ramp.real(b::VR_MID_W) - w).abs() < 1e-12 * w.abs(), "{w}");
    assert!(w > 0.0);
}

#[test]
fn two_fe_instances_in_two_threads_do_not_interfere() {
    let solo = |ne: i32, speed: f64| -> Vec<u64> {
        let f = loaded_bridge(b::VR_N_ELEMENTS, ne);
        assert_eq!(f.set_real(&[b::VR_VX], &[speed]), OK);
        run(&f, &[b::VR_MID_W, b::VR_W], 200, 0.002)
    };
    let a_ref = solo(6, 20.0);
    let b_ref = solo(12, 50.0);
    let ha = std::thread::spawn(move || solo(6, 20.0));
    let hb = std::thread::spawn(move || solo(12, 50.0));
    assert_eq!(ha.join().unwrap(), a_ref);
    assert_eq!(hb.join().unwrap(), b_ref);
    assert_ne!(a_ref, b_ref);
}
