//! fmi2GetDirectionalDerivative of the project's FMUs, through their C ABI (the importer over the
//! built FMUs): after fmi2DoStep(t, h) the step response (each output at t + h for each input
//! held shifted over the step) against central finite differences of that step (restored with
//! fmi2SetFMUstate, stepped with the input shifted by ±ε), relative 1e-6; before any step the
//! direct feedthrough against differences of the outputs; the modelDescription flag; the
//! derivatives restored with an FMU state; bad calls refused.

mod cfmu;

use std::path::PathBuf;
use std::sync::OnceLock;

use vbi_cosim::importer::{Causality, Fmu, Instance, InstanceOptions};

fn fmus() -> &'static PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let d = cfmu::scratch("fmu_directional");
        let kinds = vbi_cosim::fmu_build::fmu_set(3).unwrap();
        vbi_cosim::fmu_build::build_fmus_of(&kinds, &d).unwrap();
        d
    })
}

fn instance(file: &str, params: &[(&str, f64)]) -> Instance {
    let fmu = Fmu::open(&fmus().join(file)).unwrap();
    assert!(
        fmu.description()
            .co_simulation
            .provides_directional_derivative,
        "{file}"
    );
    let mut i = fmu.instantiate("dut", &InstanceOptions::default()).unwrap();
    i.setup_experiment(None, 0.0, None).unwrap();
    i.enter_initialization_mode().unwrap();
    for (k, v) in params {
        i.set_number_by_name(k, *v).unwrap();
    }
    i.exit_initialization_mode().unwrap();
    i
}

/// Variable names with their value references.
type Ports = Vec<(String, u32)>;

/// Value references of the Real inputs and outputs.
fn ports(i: &Instance) -> (Ports, Ports) {
    let vars = &i.description().variables;
    let of = |c: Causality| {
        (vars.iter())
            .filter(|v| v.causality == c && v.ty.name() == "Real")
            .map(|v| (v.name.clone(), v.value_reference))
            .collect()
    };
    (of(Causality::Input), of(Causality::Output))
}

/// An input over the next step: value, first and second derivative (None: not set).
#[derive(Clone, Copy, Debug)]
struct In {
    vr: u32,
    value: f64,
    d1: Option<f64>,
    d2: Option<f64>,
}

fn send(i: &mut Instance, inputs: &[In], shift: Option<(usize, f64)>) {
    for (k, u) in inputs.iter().enumerate() {
        let s = shift.filter(|&(j, _)| j == k).map_or(0.0, |(_, e)| e);
        i.set_real(&[u.vr], &[u.value + s]).unwrap();
        if let Some(d) = u.d1 {
            i.set_real_input_derivatives(&[u.vr], &[1], &[d]).unwrap();
        }
        if let Some(d) = u.d2 {
            i.set_real_input_derivatives(&[u.vr], &[2], &[d]).unwrap();
        }
    }
}

/// The outputs `outs` after a step (t, h) from the instance's saved state with the inputs
/// (input `shift.0` shifted by `shift.1`).
fn stepped(
    i: &mut Instance,
    t: f64,
    h: f64,
    inputs: &[In],
    shift: Option<(usize, f64)>,
    outs: &[u32],
) -> Vec<f64> {
    i.restore_rollback().unwrap();
    send(i, inputs, shift);
    i.do_step(t, h).unwrap();
    let mut y = vec![0.0; outs.len()];
    i.get_real(outs, &mut y).unwrap();
    y
}

/// Checks J (directional derivatives of the step just taken from the saved state) against
/// central differences; ε per input.
fn check_step(i: &mut Instance, t: f64, h: f64, inputs: &[In], eps: &[f64], what: &str) -> usize {
    let (ins, outs) = ports(i);
    let out_vrs: Vec<u32> = outs.iter().map(|o| o.1).collect();
    let base = stepped(i, t, h, inputs, None, &out_vrs);
    let mut jac = Vec::new();
    for u in inputs {
        let mut col = vec![0.0; out_vrs.len()];
        i.get_directional_derivative(&out_vrs, &[u.vr], &[1.0], &mut col)
            .unwrap();
        jac.push(col);
    }
    let mut nonzero = 0;
    for (k, u) in inputs.iter().enumerate() {
        let yp = stepped(i, t, h, inputs, Some((k, eps[k])), &out_vrs);
        let ym = stepped(i, t, h, inputs, Some((k, -eps[k])), &out_vrs);
        let name = &ins.iter().find(|x| x.1 == u.vr).unwrap().0;
        for (o, (oname, _)) in outs.iter().enumerate() {
            let fd = (yp[o] - ym[o]) / (2.0 * eps[k]);
            // Round-off of the differences: a few ulps of the outputs over ε.
            let floor = 1e3 * f64::EPSILON * base[o].abs().max(yp[o].abs()) / eps[k];
            let d = jac[k][o];
            assert!(
                (d - fd).abs() <= 1e-6 * fd.abs().max(d.abs()) + floor,
                "{what}: d {oname} / d {name}: directional derivative {d:e}, central difference {fd:e}"
            );
            nonzero += usize::from(fd.abs() > floor);
        }
    }
    nonzero
}

/// Steps `n` times with varied inputs (to leave rest), saving the state before the last.
fn warm(i: &mut Instance, n: usize, h: f64, vary: impl Fn(usize) -> Vec<In>) -> f64 {
    let mut t = 0.0;
    for k in 0..n {
        send(i, &vary(k), None);
        i.do_step(t, h).unwrap();
        t += h;
    }
    i.save_rollback().unwrap();
    t
}

#[test]
fn vehicle_step_response_matches_central_differences() {
    let mut i = instance("Vehicle.fmu", &[]);
    let (w, v) = (
        i.real_vr("contact.w").unwrap(),
        i.real_vr("contact.v").unwrap(),
    );
    let inputs = |k: usize| {
        let s = (k as f64 * 0.3).sin();
        vec![
            In {
                vr: w,
                value: 2e-3 * s,
                d1: Some(1e-2),
                d2: None,
            },
            In {
                vr: v,
                value: 1e-2 * s,
                d1: Some(-0.2),
                d2: Some(3.0),
            },
        ]
    };
    let t = warm(&mut i, 7, 1e-3, inputs);
    for h in [1e-3, 2e-3, 0.02] {
        let n = check_step(
            &mut i,
            t,
            h,
            &inputs(7),
            &[1e-7, 1e-5],
            &format!("Vehicle h = {h}"),
        );
        // F, u, ud, a respond to both inputs.
        assert!(n >= 8, "only {n} non-zero derivatives");
    }
}

#[test]
fn wheel_vehicle_step_response_matches_central_differences() {
    // DESIGN.md §1's wheel (m_w = 2200 kg, k_h = 2.29e9 N/m) pressed on the track by gravity:
    // in contact over every step (F stays near (M + m_w) g), where the model is linear.
    let mut i = instance("Vehicle.fmu", &[("m_w", 2200.0), ("k_h", 2.29e9)]);
    let (w, v) = (
        i.real_vr("contact.w").unwrap(),
        i.real_vr("contact.v").unwrap(),
    );
    let inputs = |k: usize| {
        let s = (k as f64 * 0.3).sin();
        vec![
            In {
                vr: w,
                value: 2e-5 * s,
                d1: Some(1e-4),
                d2: Some(-0.1),
            },
            In {
                vr: v,
                value: 1e-3 * s,
                d1: None,
                d2: None,
            },
        ]
    };
    let t = warm(&mut i, 7, 1e-3, inputs);
    for h in [1e-4, 1e-3, 2e-3, 0.01] {
        let n = check_step(
            &mut i,
            t,
            h,
            &inputs(7),
            &[1e-8, 1e-5],
            &format!("wheel h = {h}"),
        );
        // F, u, ud, a, z, zd respond to contact.w.
        assert!(n >= 6, "only {n} non-zero derivatives");
    }
}

/// The RailCar's four rails at step `n` (`vrs`: contact[k].w, contact[k].v): w with its own
/// derivatives (`own`, as the master's interpolation sends them) or moved by its rate v.
fn railcar_inputs(vrs: &[(u32, u32)], n: usize, own: bool) -> Vec<In> {
    (vrs.iter().enumerate())
        .flat_map(|(k, &(w, v))| {
            let s = (n as f64 * 0.3 + k as f64).sin();
            [
                In {
                    vr: w,
                    value: 2e-5 * s,
                    d1: own.then_some(1e-4 * (k as f64 - 1.5)),
                    d2: own.then_some(-0.1),
                },
                In {
                    vr: v,
                    value: 1e-3 * s,
                    d1: (!own).then_some(0.05),
                    d2: None,
                },
            ]
        })
        .collect()
}

#[test]
fn railcar_step_response_matches_central_differences() {
    // DESIGN.md §2's coach pressed on the rails by gravity: every wheelset stays in contact
    // (its gap P = 8.6e4 N against k_h · 2e-5 m = 3.2e4 N), where the car is linear. The rails
    // with their own derivatives (contact[k].v then does not act) and moved by their rates.
    for own in [true, false] {
        let mut i = instance("RailCar.fmu", &[]);
        let vrs: Vec<(u32, u32)> = (1..=4)
            .map(|k| {
                let w = i.real_vr(&format!("contact[{k}].w")).unwrap();
                (w, i.real_vr(&format!("contact[{k}].v")).unwrap())
            })
            .collect();
        let t = warm(&mut i, 7, 1e-3, |n| railcar_inputs(&vrs, n, own));
        let eps: Vec<f64> = (0..4).flat_map(|_| [1e-8, 1e-6]).collect();
        for h in [1e-4, 1e-3, 2e-3, 0.01] {
            let what = format!("RailCar h = {h}, own derivatives {own}");
            let n = check_step(&mut i, t, h, &railcar_inputs(&vrs, 7, own), &eps, &what);
            // Each rail moves its F, the body's z_c, theta_c, a_c, both bogies and its wheelset;
            // v moves most of them too where it is the rail's rate (less at h = 0.1 ms).
            let want = if own { 4 * 8 } else { 6 * 8 };
            assert!(n >= want, "{what}: only {n} non-zero derivatives");
        }
    }
}

#[test]
fn bridge_step_response_matches_central_differences() {
    for (file, n_modes) in [
        ("Bridge.fmu", 1.0),
        ("Bridge.fmu", 5.0),
        ("Bridge3.fmu", 3.0),
    ] {
        let mut i = instance(file, &[("n_modes", n_modes)]);
        let (ins, _) = ports(&i);
        let contacts = ins.len() / 3;
        // Contacts 4 m apart on the span, moving at 44 m/s; forces with derivatives; the first
        // contact's position with its own derivatives, the others moved by their speed.
        let inputs = |k: usize| -> Vec<In> {
            let t = k as f64 * 0.01;
            (0..contacts)
                .flat_map(|c| {
                    let x = 6.0 + 4.0 * c as f64 + 44.0 * t;
                    let f = 1.7e5 * (1.0 + 0.1 * (7.0 * t + c as f64).sin());
                    let own = c == 0;
                    [
                        In {
                            vr: ins[3 * c].1,
                            value: f,
                            d1: Some(2e4),
                            d2: Some(-1e5),
                        },
                        In {
                            vr: ins[3 * c + 1].1,
                            value: x,
                            d1: own.then_some(44.0),
                            d2: own.then_some(0.5),
                        },
                        In {
                            vr: ins[3 * c + 2].1,
                            value: 44.0,
                            d1: None,
                            d2: None,
                        },
                    ]
                })
                .collect()
        };
        let t = warm(&mut i, 12, 0.01, inputs);
        let eps: Vec<f64> = (0..contacts).flat_map(|_| [100.0, 1e-4, 1e-4]).collect();
        for h in [1e-3, 0.01] {
            let what = format!("{file} {n_modes} modes h = {h}");
            let n = check_step(&mut i, t, h, &inputs(12), &eps, &what);
            assert!(n >= 4 * contacts, "{what}: only {n} non-zero derivatives");
        }
    }
}

#[test]
fn before_any_step_the_derivatives_are_the_direct_feedthrough() {
    let mut i = instance("Vehicle.fmu", &[]);
    let (w, v) = (
        i.real_vr("contact.w").unwrap(),
        i.real_vr("contact.v").unwrap(),
    );
    let (f, a) = (i.real_vr("contact.F").unwrap(), i.real_vr("a").unwrap());
    let (k, c, m) = (2762.95e3, 20.762e3, 17_000.0);
    let mut d = [0.0; 2];
    i.get_directional_derivative(&[f, a], &[w, v], &[1.0, 0.0], &mut d)
        .unwrap();
    assert_eq!(d, [-k, k / m]);
    i.get_directional_derivative(&[f, a], &[w, v], &[0.0, 2.0], &mut d)
        .unwrap();
    assert_eq!(d, [-2.0 * c, 2.0 * c / m]);
    // The Bridge: contact.w at a loaded position depends on the position only through the
    // shapes (zero deflection before any step), midspan.a on the force.
    let mut b = instance("Bridge.fmu", &[]);
    let (bf, bx) = (
        b.real_vr("contact.F").unwrap(),
        b.real_vr("contact.x").unwrap(),
    );
    let (bw, ba) = (
        b.real_vr("contact.w").unwrap(),
        b.real_vr("midspan.a").unwrap(),
    );
    b.set_real(&[bx], &[10.0]).unwrap();
    let mut d = [0.0; 2];
    b.get_directional_derivative(&[bw, ba], &[bf], &[1.0], &mut d)
        .unwrap();
    // midspan.a = (2/(mL)) F φ1(x) φ1(L/2) / 1 for one mode: 2/(2971·30)·sin(π/3).
    let want = 2.0 / (2971.0 * 30.0) * (std::f64::consts::PI * 10.0 / 30.0).sin();
    assert_eq!(d[0], 0.0);
    assert!((d[1] - want).abs() < 1e-12 * want, "{} vs {want}", d[1]);
}

#[test]
fn derivatives_come_back_with_the_fmu_state_and_bad_calls_are_refused() {
    let mut i = instance("Vehicle.fmu", &[]);
    let (w, f) = (
        i.real_vr("contact.w").unwrap(),
        i.real_vr("contact.F").unwrap(),
    );
    i.set_real(&[w], &[1e-3]).unwrap();
    i.do_step(0.0, 0.01).unwrap();
    let st = i.get_state().unwrap();
    let mut d0 = [0.0];
    i.get_directional_derivative(&[f], &[w], &[1.0], &mut d0)
        .unwrap();
    i.do_step(0.01, 0.002).unwrap();
    let mut d1 = [0.0];
    i.get_directional_derivative(&[f], &[w], &[1.0], &mut d1)
        .unwrap();
    assert_ne!(d0, d1, "another step length, another response");
    i.set_state(&st).unwrap();
    let mut d2 = [0.0];
    i.get_directional_derivative(&[f], &[w], &[1.0], &mut d2)
        .unwrap();
    assert_eq!(d0[0].to_bits(), d2[0].to_bits());
    // An output as a known, an input as an unknown, a NaN seed: fmi2Error with a message.
    for (unknown, known, seed, msg) in [
        (f, f, 1.0, "must be a Real input"),
        (w, w, 1.0, "is not an output"),
        (f, w, f64::NAN, "finite seed"),
    ] {
        let e = i
            .get_directional_derivative(&[unknown], &[known], &[seed], &mut [0.0])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("fmi2GetDirectionalDerivative returned fmi2Error") && e.contains(msg),
            "{e}"
        );
    }
    // The MovingForce has no inputs: nothing to differentiate, nothing refused.
    let mut mf = instance("MovingForce.fmu", &[]);
    let x = mf.real_vr("contact.x").unwrap();
    mf.get_directional_derivative(&[x], &[], &[], &mut [7.0])
        .unwrap();
}
