//! The fast RailCar passage (condensed cars, fixed-step Newmark) against the monolithic
//! `RailCarSystem` solve: the same step gives the same numbers, the chosen step agrees with the
//! converged RK45 solve within 0.1 %, and a crawling car gives the static deflection.

use vbi_core::Grid;
use vbi_physics::switching::{self, dopri5_advance, newmark_advance, Monitor};
use vbi_physics::{
    Beam, BridgeParams, ExactPassage, ModalBridge, Motion, PassageOptions, PassageWork,
    RailCarParams, RailCarPassage, RailCarPassageOptions, RailCarSystem, RailCarWork, Train,
};
use vbi_solvers::{dopri5, newmark, OdeProblem};

const G: f64 = 9.81;
const CAR_LENGTH: f64 = 25.0;

/// The target bridge: L = 15 m, m = 20 t/m, f1 = 6 Hz, ζ = 1.35 %, 3 modes.
fn target_bridge() -> ModalBridge {
    ModalBridge::new(BridgeParams {
        length: 15.0,
        mass_per_length: 20_000.0,
        f1: Some(6.0),
        zeta: Some(0.0135),
        n_modes: 3,
        ..Default::default()
    })
    .unwrap()
}

fn fast(b: &ModalBridge, dt: f64) -> RailCarPassage {
    with_correction(b, dt, true)
}

fn with_correction(b: &ModalBridge, dt: f64, contact_correction: bool) -> RailCarPassage {
    let opts = RailCarPassageOptions {
        monitor: 0.5 * b.params().length,
        free_vibration: 1.0,
        dt,
        contact_correction,
    };
    RailCarPassage::new(b, RailCarParams::default(), G, opts).unwrap()
}

/// Refined peak of |y| over samples `dt` apart (the parabola through the three around the max).
fn peak(y: &[f64]) -> f64 {
    let (i, b) =
        y.iter().enumerate().fold(
            (0, 0.0f64),
            |(j, m), (i, v)| if v.abs() > m { (i, v.abs()) } else { (j, m) },
        );
    if i == 0 || i + 1 >= y.len() {
        return b;
    }
    let (a, c) = (y[i - 1].abs(), y[i + 1].abs());
    let curv = a - 2.0 * b + c;
    if curv >= 0.0 {
        return b;
    }
    let p = 0.5 * (a - c) / curv;
    b - 0.25 * (a - c) * p
}

#[derive(Clone, Copy)]
enum Mono {
    Rk45(f64),
    Newmark,
}

/// (w_max, a_max, lift-offs) at midspan of the monolithic solve, sampled every `dt`.
fn monolithic(b: &ModalBridge, cars: usize, v: f64, dt: f64, m: Mono) -> (f64, f64, usize) {
    let mut sys = RailCarSystem::new(
        Beam::Modal(b.clone()),
        Motion { speed: v, x0: 0.0 },
        RailCarParams::default(),
        cars,
        CAR_LENGTH,
        G,
    )
    .unwrap();
    let last = (cars - 1) as f64 * CAR_LENGTH + RailCarParams::default().wheelbase();
    let t_end = (last + b.params().length) / v + 1.0;
    let grid = Grid::new(0.0, t_end, dt).unwrap();
    let observer = sys.clone();
    let (mut w, mut a) = (Vec::new(), Vec::new());
    let mut obs = |t: f64, y: &[f64]| {
        let o = observer.outputs(t, y);
        w.push(o.w_mid);
        a.push(o.a_mid);
    };
    let y0 = vec![0.0; OdeProblem::dim(&sys)];
    let events = match m {
        Mono::Rk45(rtol) => {
            let per = (dt / (0.125 * 2.0 * std::f64::consts::PI / sys.omega_contact())).ceil();
            let monitor = Monitor {
                per_interval: per.max(1.0) as usize,
                ..Default::default()
            };
            let o = dopri5::Options {
                rtol,
                atol: rtol * 1e-6,
                ..Default::default()
            };
            switching::integrate(
                &mut sys,
                &y0,
                &grid,
                &monitor,
                &mut dopri5_advance(o),
                &mut obs,
            )
        }
        Mono::Newmark => switching::integrate(
            &mut sys,
            &y0,
            &grid,
            &Monitor::default(),
            &mut newmark_advance(newmark::Params::default()),
            &mut obs,
        ),
    }
    .unwrap();
    (
        peak(&w),
        peak(&a),
        events.iter().filter(|e| e.lift_off).count(),
    )
}

/// Three speeds of a 3-car train on the target bridge: 180 km/h, 270 km/h (resonance of the
/// first mode with the car length, v = f1 D / 2 = 6 Hz × 25 m / 2 = 75 m/s) and 360 km/h, where
/// wheelsets lift off (3 lift-offs in the monolithic solve).
const SPEEDS_KMH: [f64; 3] = [180.0, 270.0, 360.0];

#[test]
fn same_step_as_the_monolithic_newmark_to_round_off() {
    // The condensation is exact algebra: at the same step (no lift-off at these speeds) the fast
    // passage is the monolithic Newmark solve. The monolithic Newmark lands its steps on the
    // wheelsets' entries and exits (multiples of 2.5 m / v here), so the step is chosen to
    // divide them: v dt = 2.5 m / 390 = 6.4 mm (dt = 1.28e-4 s at 180 km/h, 8.5e-5 s at 270).
    // Measured (w_max / a_max):
    // 1.3e-10 / 1.4e-8 at 180 km/h, 1.9e-11 / 1.7e-8 at 270 km/h.
    let b = target_bridge();
    let mut work = RailCarWork::default();
    for kmh in &SPEEDS_KMH[..2] {
        let v = kmh / 3.6;
        let dt = 2.5 / (390.0 * v);
        let (w, a, lifts) = monolithic(&b, 3, v, dt, Mono::Newmark);
        let r = with_correction(&b, dt, false)
            .run(3, CAR_LENGTH, v, &mut work)
            .unwrap();
        assert_eq!((lifts, r.lift_offs), (0, 0));
        let (ew, ea) = (r.peaks.w_max / w - 1.0, r.peaks.a_max / a - 1.0);
        println!("{kmh} km/h: same-step w_max {ew:.1e}, a_max {ea:.1e}");
        assert!(
            ew.abs() < 1e-8 && ea.abs() < 1e-6,
            "{kmh} km/h: {ew:e} {ea:e}"
        );
    }
}

#[test]
fn default_step_agrees_with_the_converged_monolithic_solve_within_0_1_percent() {
    // Reference: RailCarSystem by RK45 at rtol 1e-10 (lift-off and touch-down located events),
    // sampled every 2e-5 s. The default step (96 steps per period of the wheelsets' contact mode,
    // dt = 6.4e-5 s, contact correction on); measured relative errors w_max / a_max:
    //   3 cars 180 km/h    -6.2e-7 / -1.4e-4
    //   3 cars 270 km/h     1.8e-6 /  3.6e-6   (resonance, v = f1 D / 2)
    //   3 cars 360 km/h    -4.6e-7 /  4.2e-5   (3 lift-offs, as in the reference)
    //   8 cars 217.5 km/h  -7.6e-7 /  7.1e-4   (the worst speeds of the bench sweep without
    //   8 cars 310 km/h    -5.3e-7 / -9.6e-5    the correction: 1.3e-2 there at 48 steps)
    let b = target_bridge();
    let car = RailCarParams::default();
    let mut work = RailCarWork::default();
    let cases = [(3, 180.0), (3, 270.0), (3, 360.0), (8, 217.5), (8, 310.0)];
    for (cars, kmh) in cases {
        let v = kmh / 3.6;
        let (rw, ra, lifts) = monolithic(&b, cars, v, 2e-5, Mono::Rk45(1e-10));
        let r = fast(&b, RailCarPassage::auto_step(&b, &car))
            .run(cars, CAR_LENGTH, v, &mut work)
            .unwrap();
        let (ew, ea) = (r.peaks.w_max / rw - 1.0, r.peaks.a_max / ra - 1.0);
        println!(
            "{cars} cars {kmh} km/h: w_max {ew:.1e}, a_max {ea:.1e}, lift-offs {} (reference {lifts})",
            r.lift_offs
        );
        assert!(
            ew.abs() < 1e-3 && ea.abs() < 1e-3,
            "{kmh} km/h: {ew:e} {ea:e}"
        );
        assert_eq!(r.lift_offs, lifts, "{kmh} km/h");
    }
}

#[test]
fn uncorrected_newmark_converges_at_second_order() {
    // Without the contact correction the a_max error is Newmark's period error of the contact
    // mode: 3 cars at 270 km/h, 24 -> 48 steps per period. Measured: 7.6e-4 at 48, order ~2.
    let b = target_bridge();
    let car = RailCarParams::default();
    let v = 75.0;
    let (_, ra, _) = monolithic(&b, 3, v, 2e-5, Mono::Rk45(1e-10));
    let mut work = RailCarWork::default();
    let err = |spp: f64, work: &mut RailCarWork| {
        let dt = RailCarPassage::step_for(&b, &car, spp);
        let r = with_correction(&b, dt, false)
            .run(3, CAR_LENGTH, v, work)
            .unwrap();
        r.peaks.a_max / ra - 1.0
    };
    let (e1, e2) = (err(24.0, &mut work), err(48.0, &mut work));
    let order = (e1 / e2).abs().log2();
    println!("uncorrected: {e1:.2e} at 24, {e2:.2e} at 48 steps per period, order {order:.2}");
    assert!((1.5..2.7).contains(&order), "order {order}: {e1:e} {e2:e}");
}

#[test]
fn a_crawling_car_deflects_the_bridge_statically() {
    // One car at 5 km/h: the peak deflection is the static maximum of its four wheel loads on
    // the same 3 modes (ExactPassage::static_peak), DAF -> 1.
    let b = target_bridge();
    let car = RailCarParams::default();
    let p = fast(&b, RailCarPassage::auto_step(&b, &car));
    let r = p
        .run(1, CAR_LENGTH, 5.0 / 3.6, &mut RailCarWork::default())
        .unwrap();
    let axles = p
        .offsets(1, CAR_LENGTH)
        .iter()
        .map(|&d| vbi_physics::Axle {
            d,
            p: p.wheel_load(),
        })
        .collect();
    let train = Train::new("railcar", axles).unwrap();
    let ex = ExactPassage::new(&b, PassageOptions::midspan(15.0)).unwrap();
    let (w_static, _) = ex.static_peak(&train, &mut PassageWork::default()).unwrap();
    let daf = r.peaks.w_max / w_static;
    println!(
        "crawl: w_max {:e}, static {w_static:e}, DAF {daf}",
        r.peaks.w_max
    );
    assert!((daf - 1.0).abs() < 5e-3, "DAF {daf}");
}

#[test]
fn bad_input_is_an_error_naming_the_field() {
    let b = target_bridge();
    let car = RailCarParams::default();
    let mut work = RailCarWork::default();
    let p = fast(&b, 1e-4);
    for (r, field) in [
        (p.run(3, CAR_LENGTH, 0.0, &mut work), "speed"),
        (p.run(3, CAR_LENGTH, f64::NAN, &mut work), "speed"),
        (p.run(0, CAR_LENGTH, 50.0, &mut work), "cars"),
        (p.run(2, 10.0, 50.0, &mut work), "car_length"),
    ] {
        let e = r.unwrap_err().to_string();
        assert!(e.contains(&format!("`{field}`")), "{field}: {e}");
    }
    let opts = |monitor: f64, dt: f64| RailCarPassageOptions {
        monitor,
        free_vibration: 1.0,
        dt,
        contact_correction: true,
    };
    for (o, field) in [
        (opts(16.0, 1e-4), "monitor"),
        (opts(7.5, 0.0), "dt"),
        (opts(7.5, f64::NAN), "dt"),
    ] {
        let e = RailCarPassage::new(&b, car.clone(), G, o)
            .unwrap_err()
            .to_string();
        assert!(e.contains(&format!("`{field}`")), "{field}: {e}");
    }
    let bad = RailCarParams { m_w: -1.0, ..car };
    let e = RailCarPassage::new(&b, bad, G, opts(7.5, 1e-4))
        .unwrap_err()
        .to_string();
    assert!(e.contains("`railcar.M_w`"), "{e}");
    // A step count beyond the bound is refused before the loop starts.
    let e = fast(&b, 1e-9)
        .run(8, CAR_LENGTH, 1.0, &mut work)
        .unwrap_err()
        .to_string();
    assert!(e.contains("`dt`"), "{e}");
}
