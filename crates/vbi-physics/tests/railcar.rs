//! The RailCar on the modal and the FE bridge (monolithic): the solvers agree, converge, conserve
//! the energy of the undamped car on rigid track, and lift-off is an event.

use nalgebra::{DMatrix, DVector};
use vbi_core::Grid;
use vbi_physics::railcar_coupled::static_midspan_peak;
use vbi_physics::switching::{self, dopri5_advance, newmark_advance, rk4_advance, Monitor};
use vbi_physics::{
    Beam, BridgeParams, FeBeam, FeOptions, ModalBridge, Motion, RailCarParams, RailCarSystem,
};
use vbi_solvers::{dopri5, newmark, OdeProblem, SecondOrderProblem};

const V: f64 = 160.0 / 3.6;

fn modal(n: usize) -> Beam {
    Beam::Modal(
        ModalBridge::new(BridgeParams {
            n_modes: n,
            ..Default::default()
        })
        .unwrap(),
    )
}

fn fe(elements: usize) -> Beam {
    Beam::Fe(
        FeBeam::new(
            &BridgeParams::default(),
            &FeOptions {
                elements,
                ..Default::default()
            },
        )
        .unwrap(),
    )
}

fn system(beam: Beam, car: RailCarParams, cars: usize, x0: f64) -> RailCarSystem {
    RailCarSystem::new(beam, Motion { speed: V, x0 }, car, cars, 25.0, 9.81).unwrap()
}

#[derive(Clone, Copy, Debug)]
enum M {
    Rk45,
    Rk4,
    Newmark,
}

/// w_mid, z_c, F_1 on the grid, and the events.
struct Run {
    w: Vec<f64>,
    z: Vec<f64>,
    f: Vec<f64>,
    events: Vec<switching::SwitchEvent>,
    last: Vec<f64>,
}

fn run(
    sys: &mut RailCarSystem,
    m: M,
    dt: f64,
    sub: usize,
    t_end: f64,
    y0: Option<Vec<f64>>,
) -> Run {
    let grid = Grid::new(0.0, t_end, dt).unwrap();
    let y0 = y0.unwrap_or_else(|| vec![0.0; OdeProblem::dim(sys)]);
    let mon_rk45 =
        ((dt / (0.125 * 2.0 * std::f64::consts::PI / sys.omega_contact())).ceil()) as usize;
    let monitor = Monitor {
        per_interval: match m {
            M::Rk45 => mon_rk45.max(1),
            _ => sub,
        },
        ..Default::default()
    };
    let observer = sys.clone();
    let mut out = Run {
        w: vec![],
        z: vec![],
        f: vec![],
        events: vec![],
        last: vec![],
    };
    let mut obs = |t: f64, y: &[f64]| {
        let o = observer.outputs(t, y);
        out.w.push(o.w_mid);
        out.z.push(o.u);
        out.f.push(o.force);
        out.last = y.to_vec();
    };
    let opts = dopri5::Options {
        rtol: 1e-12,
        atol: 1e-15,
        ..Default::default()
    };
    let events = match m {
        M::Rk45 => switching::integrate(
            sys,
            &y0,
            &grid,
            &monitor,
            &mut dopri5_advance(opts),
            &mut obs,
        ),
        M::Rk4 => switching::integrate(sys, &y0, &grid, &monitor, &mut rk4_advance(), &mut obs),
        M::Newmark => switching::integrate(
            sys,
            &y0,
            &grid,
            &monitor,
            &mut newmark_advance(newmark::Params::default()),
            &mut obs,
        ),
    }
    .unwrap();
    out.events = events;
    out
}

fn peak(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |a, b| a.max(b.abs()))
}

/// Dense a M + b C + c K at t from the products, column by column.
fn dense(sys: &RailCarSystem, t: f64, a: f64, b: f64, c: f64) -> DMatrix<f64> {
    let n = SecondOrderProblem::dim(sys);
    let mut m = DMatrix::zeros(n, n);
    let (mut e, mut o1, mut o2, mut o3) = (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    for j in 0..n {
        e.fill(0.0);
        e[j] = 1.0;
        sys.mass_mul(t, &e, &mut o1);
        sys.damping_mul(t, &e, &mut o2);
        sys.stiffness_mul(t, &e, &mut o3);
        for i in 0..n {
            m[(i, j)] = a * o1[i] + b * o2[i] + c * o3[i];
        }
    }
    m
}

#[test]
fn the_effective_system_is_solved_as_its_dense_form() {
    // Two cars (8 wheelsets) on the modal and the FE bridge, wheelsets entering, on the span, on
    // a node, leaving and on rigid track, some lifted: the banded solve with the contact system
    // against a dense LU of a M + b C + c K.
    use vbi_physics::switching::Switched;
    for beam in [modal(3), fe(6)] {
        let mut sys = system(beam, RailCarParams::default(), 2, 0.0);
        sys.set_pressing(2, false);
        sys.set_pressing(5, false);
        let n = SecondOrderProblem::dim(&sys);
        for x in [0.0, 10.0, 15.0, 31.0, 48.0] {
            let t = x / V;
            for (a, b, c) in [(1.0, 0.0, 0.0), (1.0, 5e-5, 1e-8), (1.0, 1e-3, 2.5e-7)] {
                let rhs: Vec<f64> = (0..n).map(|i| (i as f64 * 1.3).cos() * 1e4).collect();
                let mut xs = vec![0.0; n];
                sys.solve_combination(t, a, b, c, &rhs, &mut xs).unwrap();
                let lu = dense(&sys, t, a, b, c).lu();
                let xd = lu.solve(&DVector::from_column_slice(&rhs)).unwrap();
                let scale = xd.amax();
                for i in 0..n {
                    assert!(
                        (xs[i] - xd[i]).abs() < 1e-9 * scale,
                        "x {x} ({a},{b},{c}) dof {i}: {} vs {}",
                        xs[i],
                        xd[i]
                    );
                }
            }
        }
        // The stiffness is symmetric (no contact damping, hence no convective term).
        let k = dense(&sys, 12.0 / V, 0.0, 0.0, 1.0);
        assert!((&k - k.transpose()).amax() <= 1e-9 * k.amax());
    }
}

#[test]
fn rk45_newmark_and_the_fe_bridge_agree_on_the_peaks() {
    // DESIGN's coach at 160 km/h over the seed's bridge: modal (5 modes) by RK45 and Newmark,
    // the FE bridge (30 elements) by Newmark. Measured peaks: w_mid 10.2311 mm (modal, both
    // methods) and 10.2323 mm (FE), 0.012 % apart; z_c 8.6564 / 8.6599 mm (0.04 %).
    let car = RailCarParams::default();
    let rk = run(
        &mut system(modal(5), car.clone(), 1, 0.0),
        M::Rk45,
        0.002,
        1,
        1.5,
        None,
    );
    let nm = run(
        &mut system(modal(5), car.clone(), 1, 0.0),
        M::Newmark,
        0.002,
        10,
        1.5,
        None,
    );
    let fe = run(
        &mut system(fe(30), car, 1, 0.0),
        M::Newmark,
        0.002,
        20,
        1.5,
        None,
    );
    let (w, z) = (peak(&rk.w), peak(&rk.z));
    assert!(w > 9e-3 && w < 1.2e-2, "{w}");
    for (name, r) in [("newmark", &nm), ("fe", &fe)] {
        let (dw, dz) = ((peak(&r.w) - w).abs() / w, (peak(&r.z) - z).abs() / z);
        assert!(dw < 5e-3 && dz < 5e-3, "{name}: w {dw:e} z {dz:e}");
    }
    assert!(rk.events.is_empty() && nm.events.is_empty() && fe.events.is_empty());
    // The static deflection of the four wheel loads, for the amplification.
    let st = static_midspan_peak(
        &BridgeParams::default(),
        &RailCarParams::default().wheel_offsets(),
        RailCarParams::default().static_load(9.81),
    );
    assert!(w / st > 1.0 && w / st < 1.5, "DAF {}", w / st);
}

#[test]
fn newmark_converges_with_order_two_and_rk4_with_order_four() {
    // Against RK45 at rtol 1e-12 on the modal bridge (2 modes), max |w_mid| error over the grid.
    // Measured with 8, 16, 32 steps per 2 ms: Newmark 4.8e-7, 1.2e-7, 2.9e-8 m (orders 2.02,
    // 2.03; at 4 steps, ω_contact h = 0.53, it is 1.77), RK4 3.3e-9, 2.1e-10, 1.3e-11 m (4.0).
    let car = RailCarParams::default();
    let reference = run(
        &mut system(modal(2), car.clone(), 1, 0.0),
        M::Rk45,
        0.002,
        1,
        1.0,
        None,
    );
    let err = |m: M, sub: usize| {
        let r = run(
            &mut system(modal(2), car.clone(), 1, 0.0),
            m,
            0.002,
            sub,
            1.0,
            None,
        );
        r.w.iter()
            .zip(&reference.w)
            .fold(0.0f64, |a, (x, y)| a.max((x - y).abs()))
    };
    let orders = |m: M, subs: [usize; 3]| {
        let e: Vec<f64> = subs.iter().map(|&s| err(m, s)).collect();
        [(e[0] / e[1]).log2(), (e[1] / e[2]).log2()]
    };
    let nm = orders(M::Newmark, [8, 16, 32]);
    assert!(
        nm.iter().all(|q| (q - 2.0).abs() < 0.1),
        "newmark orders {nm:?}"
    );
    let rk = orders(M::Rk4, [8, 16, 32]);
    assert!(
        rk.iter().all(|q| (q - 4.0).abs() < 0.2),
        "rk4 orders {rk:?}"
    );
}

#[test]
fn the_response_converges_with_the_number_of_modes() {
    // max |w_mid(t) − w_mid,16(t)| by RK45 over the run, for N = 1, 3, 5, 9 symmetric-mode
    // cuts, relative to the peak. Measured: 1.7e-2, 2.4e-3, 6.8e-4, 2.4e-4 (the peaks: 1.5e-2,
    // 1.5e-4, 9.3e-5, 2.2e-5).
    let car = RailCarParams::default();
    let w = |n: usize| {
        run(
            &mut system(modal(n), car.clone(), 1, 0.0),
            M::Rk45,
            0.002,
            1,
            1.2,
            None,
        )
        .w
    };
    let w16 = w(16);
    let p16 = peak(&w16);
    let d: Vec<f64> = [1, 3, 5, 9]
        .iter()
        .map(|&n| {
            w(n).iter()
                .zip(&w16)
                .fold(0.0f64, |a, (x, y)| a.max((x - y).abs()))
                / p16
        })
        .collect();
    assert!(d[0] > 1e-2, "{d:?}");
    for i in 1..d.len() {
        assert!(d[i] < 0.6 * d[i - 1], "{d:?}");
    }
    assert!(d[3] < 5e-4, "{d:?}");
}

/// The undamped car far before the bridge (rigid track) with an initial velocity of every DOF.
fn thrown(v: f64) -> (RailCarSystem, Vec<f64>) {
    let car = RailCarParams {
        c1: 0.0,
        c2: 0.0,
        ..Default::default()
    };
    let sys = system(modal(1), car, 1, -1000.0);
    let n = SecondOrderProblem::dim(&sys);
    let mut y0 = vec![0.0; 2 * n];
    for i in 0..10 {
        y0[n + sys.car_dof(0) + i] = v * (1.0 + 0.1 * i as f64);
    }
    (sys, y0)
}

#[test]
fn the_undamped_car_on_rigid_track_conserves_its_energy() {
    // A small perturbation (contact kept): RK45 at rtol 1e-12 and Newmark (average acceleration
    // conserves the energy of a linear undamped system exactly). A throw that lifts the
    // wheelsets off: RK45 through the 46 located events. Measured drifts over 1 s: 3.9e-11,
    // 7e-16 and 2.5e-12.
    for (v, methods) in [(-0.01, vec![M::Rk45, M::Newmark]), (-1.0, vec![M::Rk45])] {
        for m in methods {
            let (mut sys, y0) = thrown(v);
            let e0 = sys.car_energy(0.0, &y0);
            let r = run(&mut sys, m, 0.002, 4, 1.0, Some(y0));
            let e1 = sys.car_energy(1.0, &r.last);
            let drift = (e1 - e0).abs() / e0;
            assert!(drift < 1e-9, "{m:?} v {v}: drift {drift:e}");
            assert_eq!(
                r.events.is_empty(),
                v > -0.1,
                "{m:?} v {v}: {} events",
                r.events.len()
            );
        }
    }
}

#[test]
fn lift_off_on_the_bridge_is_located_by_every_method() {
    // The coach at 250 km/h: the wheelsets' dynamic load after the span entry exceeds the static
    // one and they lift off (34 events in 0.6 s). RK45, RK4 and Newmark at fine steps find the
    // first lift-off at the same time; the contact forces are never negative. Measured: wheelset
    // 3 at 0.252929485 s (RK45), RK4 1e-10 s and Newmark 5e-8 s later.
    let car = RailCarParams::default();
    let mk = || {
        RailCarSystem::new(
            modal(2),
            Motion {
                speed: 250.0 / 3.6,
                x0: 0.0,
            },
            car.clone(),
            1,
            25.0,
            9.81,
        )
        .unwrap()
    };
    let first = |m: M, sub: usize| {
        let r = run(&mut mk(), m, 0.002, sub, 0.6, None);
        assert!(!r.events.is_empty(), "{m:?}: no lift-off");
        let e = r.events[0];
        assert!(e.lift_off);
        assert!(r.f.iter().all(|f| *f >= 0.0));
        assert!(r.f.contains(&0.0), "{m:?}: no grid point in flight");
        (e.t, e.contact, r.events.len())
    };
    let (t45, k45, n45) = first(M::Rk45, 1);
    let (t4, k4, _) = first(M::Rk4, 40);
    let (tn, kn, _) = first(M::Newmark, 80);
    assert!(n45 >= 2, "{n45} events");
    assert_eq!((k4, kn), (k45, k45));
    assert!((t4 - t45).abs() < 1e-6, "rk4 {t4} vs rk45 {t45}");
    assert!((tn - t45).abs() < 2e-5, "newmark {tn} vs rk45 {t45}");
}

#[test]
fn a_second_car_far_behind_leaves_the_first_cars_crossing_unchanged() {
    // Cars 1000 m apart: while the first crosses, the bridge sees it alone (bit-identical
    // outputs: the second car's wheelsets are on rigid track and touch no bridge DOF).
    let car = RailCarParams::default();
    let one = run(
        &mut system(modal(3), car.clone(), 1, 0.0),
        M::Newmark,
        0.002,
        4,
        1.2,
        None,
    );
    let mut two_sys =
        RailCarSystem::new(modal(3), Motion { speed: V, x0: 0.0 }, car, 2, 1000.0, 9.81).unwrap();
    let two = run(&mut two_sys, M::Newmark, 0.002, 4, 1.2, None);
    let d = one
        .w
        .iter()
        .zip(&two.w)
        .fold(0.0f64, |a, (x, y)| a.max((x - y).abs()));
    assert!(d <= 1e-15 * peak(&one.w), "{d:e}");
}

#[test]
fn a_bad_train_names_its_field() {
    let car = RailCarParams::default();
    let mk = |cars: usize, len: f64, car: RailCarParams| {
        RailCarSystem::new(modal(1), Motion { speed: V, x0: 0.0 }, car, cars, len, 9.81)
            .unwrap_err()
            .to_string()
    };
    assert!(mk(0, 25.0, car.clone()).contains("`cars`"));
    assert!(mk(65, 25.0, car.clone()).contains("`cars`"));
    assert!(mk(2, 10.0, car.clone()).contains("`car_length`"));
    let long = RailCarParams {
        l_c: 80.0,
        ..Default::default()
    };
    assert!(mk(1, 25.0, long).contains("`railcar.L_c`"));
}

#[test]
fn the_static_peak_of_one_axle_is_pl3_over_48ei() {
    let b = BridgeParams::default();
    let p = 1e5;
    let one = static_midspan_peak(&b, &[0.0], p);
    let exact = p * b.length.powi(3) / (48.0 * b.ei());
    assert!((one / exact - 1.0).abs() < 1e-12, "{one} vs {exact}");
    let two = static_midspan_peak(&b, &[0.0, 0.0], p);
    assert!((two / one - 2.0).abs() < 1e-12);
}
