//! Tests of the Bridge FMU with the FE beam (`n_elements` ≥ 2): the FE model itself in all of
//! its eigenmodes, advanced exactly ([`vbi_physics::FeDynamics`]).

use crate::bridge::{
    BridgeFmu, VR_C, VR_F, VR_MID_A, VR_MID_V, VR_MID_W, VR_N_ELEMENTS, VR_N_MODES, VR_V, VR_VX,
    VR_W, VR_X,
};
use crate::model::Model;
use vbi_physics::closed_form::fryba_deflection;
use vbi_physics::{BridgeParams, FeModalStepper, FeModes, FeOptions, PointLoad};

const P: f64 = 166_770.0;
const V: f64 = 160.0 / 3.6;

fn loaded(elements: i32, c: f64) -> BridgeFmu {
    let mut b = BridgeFmu::new();
    b.set_integer(VR_N_ELEMENTS, elements).unwrap();
    b.set_real(VR_C, c).unwrap();
    b.set_real(VR_F, P).unwrap();
    b.set_real(VR_VX, V).unwrap();
    b
}

#[test]
fn fe_bridge_fmu_under_a_moving_force_is_the_fe_model_and_close_to_fryba() {
    let mut b = loaded(60, 0.0);
    let params = BridgeParams {
        damping: 0.0,
        ..Default::default()
    };
    let modes = FeModes::new(
        &params,
        &FeOptions {
            elements: 60,
            ..Default::default()
        },
    )
    .unwrap();
    let mut st = FeModalStepper::new(&modes);
    let (mut q, mut qd) = (vec![0.0; 120], vec![0.0; 120]);
    let h = 0.005;
    let peak = params.static_midspan(P);
    let (mut t, mut e_model, mut e_fryba) = (0.0, 0.0_f64, 0.0_f64);
    for _ in 0..130 {
        b.do_step(h).unwrap();
        let t0 = t;
        st.advance(&modes, &mut q, &mut qd, h, |s| PointLoad {
            x: V * (t0 + s),
            force: P,
        })
        .unwrap();
        t += h;
        let w = b.get_real(VR_MID_W).unwrap();
        e_model = e_model.max((w - modes.deflection(&q, 15.0)).abs());
        e_fryba = e_fryba.max((w - fryba_deflection(&params, P, V, 400, t, 15.0)).abs());
    }
    assert!(e_model < 1e-12 * peak, "FMU vs FE modal model: {e_model:e}");
    // 60 elements against the continuous beam (400 modes): element error only.
    assert!(e_fryba < 1e-4 * peak, "FMU vs Fryba: {e_fryba:e}");
    assert_eq!(b.get_integer(VR_N_ELEMENTS).unwrap(), 60);
}

#[test]
fn fe_output_derivatives_match_finite_differences() {
    let mut b = loaded(12, 1744.0);
    for _ in 0..20 {
        b.do_step(0.01).unwrap();
    }
    b.set_input_derivative(VR_F, 1, 2.0e5).unwrap();
    b.set_input_derivative(VR_F, 2, -1.0e6).unwrap();
    let vrs = [VR_W, VR_V, VR_MID_W, VR_MID_V, VR_MID_A];
    let d1: Vec<f64> = vrs
        .iter()
        .map(|&v| b.output_derivative(v, 1).unwrap())
        .collect();
    let y0: Vec<f64> = vrs.iter().map(|&v| b.get_real(v).unwrap()).collect();
    let eval = |h: f64| -> Vec<f64> {
        let mut c = BridgeFmu::new();
        c.restore(&b.snapshot()).unwrap();
        c.do_step(h).unwrap();
        vrs.iter().map(|&v| c.get_real(v).unwrap()).collect()
    };
    let h = 1e-6;
    let (y1, y2) = (eval(h), eval(2.0 * h));
    for i in 0..vrs.len() {
        let fd1 = (-3.0 * y0[i] + 4.0 * y1[i] - y2[i]) / (2.0 * h);
        assert!(
            (fd1 - d1[i]).abs() < 1e-3 * d1[i].abs().max(1e-9),
            "vr {}: fd {fd1} vs {}",
            vrs[i],
            d1[i]
        );
    }
    // The contact's deflection rate includes the convective term and agrees with contact.v.
    assert!((b.get_real(VR_V).unwrap() - b.output_derivative(VR_W, 1).unwrap()).abs() < 1e-15);
}

#[test]
fn fe_snapshot_round_trip_continues_bit_identically() {
    let mut a = loaded(10, 1744.0);
    for _ in 0..7 {
        a.do_step(0.013).unwrap();
    }
    let s = a.snapshot();
    assert_eq!(s.ints, vec![1, 10]);
    let mut b = BridgeFmu::new();
    b.restore(&s).unwrap();
    assert_eq!(b.get_integer(VR_N_ELEMENTS).unwrap(), 10);
    for _ in 0..5 {
        a.do_step(0.013).unwrap();
        b.do_step(0.013).unwrap();
    }
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&a.snapshot().reals), bits(&b.snapshot().reals));
    let mut bad = s.clone();
    bad.reals.pop();
    assert!(b.restore(&bad).is_err());
    let mut bad = s;
    bad.ints = vec![1, 1];
    assert!(b.restore(&bad).is_err());
}

#[test]
fn n_elements_is_validated_and_zero_selects_the_modal_backend() {
    let mut b = BridgeFmu::new();
    assert_eq!(b.get_integer(VR_N_ELEMENTS).unwrap(), 0);
    for n in [1, -1, 1001, i32::MAX] {
        let e = b.set_integer(VR_N_ELEMENTS, n).unwrap_err().to_string();
        assert!(e.contains("n_elements"), "{e}");
    }
    assert_eq!(b.get_integer(VR_N_ELEMENTS).unwrap(), 0);
    assert!(b.get_real(VR_N_ELEMENTS).is_err());
    // FE with 2 elements, then back to modal: the modal backend follows n_modes again.
    b.set_integer(VR_N_ELEMENTS, 2).unwrap();
    b.set_integer(VR_N_ELEMENTS, 0).unwrap();
    b.set_integer(VR_N_MODES, 3).unwrap();
    assert_eq!(b.snapshot().ints, vec![3, 0]);
    assert_eq!(b.get_real(VR_X).unwrap(), 0.0);
}
