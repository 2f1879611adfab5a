//! The Vehicle FMU with a wheel through the C ABI: the contact force responds to the track as the
//! unilateral Hertz spring says (∂F/∂w = −k_h, nothing from contact.v), a falling track lifts the
//! wheel, which is counted, shown by `in_contact` and logged with its time under `logEvents`; the
//! flight record survives fmi2GetFMUstate/SetFMUstate; k_h without m_w is refused with a line
//! naming the field; the Integer outputs cannot be set.

mod common;

use common::*;
use vbi_cosim::fmi2::vehicle as veh;
use vbi_cosim::fmi2::VEHICLE_GUID;

const MW: f64 = 2200.0;
const KH: f64 = 2.29e9;

/// The Vehicle with the wheel preset, initialized, logging on.
fn wheel() -> Fmu {
    let f = Fmu::new(VEHICLE_GUID);
    assert_eq!(f.setup(0.0, None), OK);
    assert_eq!(f.enter(), OK);
    assert_eq!(f.set_real(&[veh::VR_MW, veh::VR_KH], &[MW, KH]), OK);
    assert_eq!(f.exit(), OK, "{:?}", f.errors());
    f
}

fn ints(f: &Fmu) -> (i32, i32) {
    let (s, v) = f.get_integer(&[veh::VR_LIFT_OFFS, veh::VR_IN_CONTACT]);
    assert_eq!(s, OK);
    (v[0], v[1])
}

#[test]
fn the_contact_force_follows_the_track_as_the_hertz_spring_says() {
    let f = wheel();
    let weight = (17_000.0 + MW) * 9.81;
    assert!((f.real(veh::VR_F) - weight).abs() < 1e-9 * weight);
    // The track 10 µm lower: the spring unloads by k_h · 10 µm at once (direct feedthrough);
    // the track's rate alone changes nothing (the Hertz spring has no damping).
    assert_eq!(f.set_real(&[veh::VR_W], &[1e-5]), OK);
    let df = f.real(veh::VR_F) - weight;
    assert!((df + KH * 1e-5).abs() < 1e-6 * KH * 1e-5, "{df}");
    assert_eq!(f.set_real(&[veh::VR_V], &[0.3]), OK);
    assert!((f.real(veh::VR_F) - weight - df).abs() < 1e-9 * weight);
    // The track 0.1 mm lower than the static compression: the bracket is negative, F = 0, but
    // the wheel is still on its side until a step finds the root.
    assert_eq!(f.set_real(&[veh::VR_W], &[1e-4]), OK);
    assert_eq!(f.real(veh::VR_F), 0.0);
    // The body and the wheel: z and u start at rest; without a wheel z is the track.
    assert_eq!(f.real(veh::VR_Z), 0.0);
    let s = Fmu::new(VEHICLE_GUID);
    s.init();
    assert_eq!(s.set_real(&[veh::VR_W, veh::VR_V], &[2e-3, 0.1]), OK);
    assert_eq!(s.get_real(&[veh::VR_Z, veh::VR_ZD]).1, vec![2e-3, 0.1]);
    assert_eq!(ints(&s), (0, 1));
}

#[test]
fn a_falling_track_lifts_the_wheel_counted_and_logged_with_its_time() {
    let f = wheel();
    f.clear_log();
    // The track accelerates downward at 12 g for 4 ms (second input derivative), then stands.
    assert_eq!(
        f.set_input_derivatives(&[veh::VR_W], &[2], &[12.0 * 9.81]),
        OK
    );
    let h = 1e-3;
    let mut saw_air = false;
    for k in 0..30 {
        if k == 4 {
            let w = f.real(veh::VR_W);
            assert_eq!(f.set_real(&[veh::VR_W], &[w]), OK);
        }
        assert_eq!(f.step(f.time(), h), OK, "{:?}", f.errors());
        if ints(&f).1 == 0 {
            saw_air = true;
            assert_eq!(f.real(veh::VR_F), 0.0, "no force in the air");
        }
    }
    assert!(saw_air);
    let (n, _) = ints(&f);
    assert!(n >= 1);
    let events: Vec<String> = f
        .lines()
        .into_iter()
        .filter(|l| l.category == "logEvents" && l.message.contains("contact"))
        .map(|l| l.message)
        .collect();
    assert!(
        events[0].starts_with("wheel lost contact at t = 0.00") && events[0].contains("lift-off 1"),
        "{events:?}"
    );
    assert_eq!(
        events.iter().filter(|m| m.contains("lost contact")).count(),
        n as usize
    );
    assert!(
        events.iter().any(|m| m.contains("back in contact")),
        "{events:?}"
    );
    let air = f.real(veh::VR_AIRBORNE);
    assert!(air > 0.0 && air < 0.03, "{air}");
    // The flight record is in the FMU state: step on, restore, the record is back.
    let s = f.get_state();
    assert_eq!(f.step(f.time(), h), OK);
    assert_eq!(f.set_state(s), OK);
    assert_eq!(ints(&f).0, n);
    assert_eq!(f.real(veh::VR_AIRBORNE), air);
    f.free_state(s);
}

#[test]
fn k_h_without_m_w_is_refused_with_a_line_naming_the_field() {
    let f = Fmu::new(VEHICLE_GUID);
    assert_eq!(f.setup(0.0, None), OK);
    assert_eq!(f.enter(), OK);
    assert_eq!(
        f.set_real(&[veh::VR_KH], &[KH]),
        OK,
        "a conflict is only a conflict at the end"
    );
    assert_eq!(f.exit(), ERR);
    let e = f.errors().join("\n");
    assert!(e.contains("`m_w`") && e.contains("k_h"), "{e}");
    // Negative values are refused at once.
    let g = Fmu::new(VEHICLE_GUID);
    assert_eq!(g.setup(0.0, None), OK);
    assert_eq!(g.enter(), OK);
    assert_eq!(g.set_real(&[veh::VR_MW], &[-1.0]), ERR);
    assert!(g.last_message().contains("m_w"), "{}", g.last_message());
}

#[test]
fn the_integer_outputs_cannot_be_set() {
    let f = wheel();
    assert_eq!(f.set_integer(&[veh::VR_LIFT_OFFS], &[3]), ERR);
    assert!(
        f.last_message().contains("lift_off_count"),
        "{}",
        f.last_message()
    );
    assert_eq!(ints(&f), (0, 1));
}
