//! Exact moving-force passages: closed forms, superposition, the static limit and the peak search.

use vbi_physics::closed_form::fryba_deflection;
use vbi_physics::passage::PassageWork;
use vbi_physics::{Axle, BridgeParams, ExactPassage, ModalBridge, PassageOptions, Train};

/// The sweep issue's bridge: L = 15 m, m = 20 t/m, f1 = 6 Hz, ζ = 1.35 %, 3 modes.
fn bridge15(zeta: f64, modes: usize) -> BridgeParams {
    BridgeParams {
        length: 15.0,
        mass_per_length: 20_000.0,
        f1: Some(6.0),
        zeta: Some(zeta),
        n_modes: modes,
        ..Default::default()
    }
}

fn passage(p: &BridgeParams, opts: PassageOptions) -> ExactPassage {
    ExactPassage::new(&ModalBridge::new(p.clone()).unwrap(), opts).unwrap()
}

fn one_axle(p: f64) -> Train {
    Train::new("one", vec![Axle { d: 0.0, p }]).unwrap()
}

#[test]
fn one_axle_matches_frybas_closed_form_undamped() {
    let p = bridge15(0.0, 3);
    let ex = passage(&p, PassageOptions::midspan(15.0));
    let force = 170e3;
    for v_kmh in [100.0, 250.0, 400.0] {
        let v = v_kmh / 3.6;
        let t_on = 15.0 / v;
        let times: Vec<f64> = (0..=2000).map(|i| t_on * i as f64 / 2000.0).collect();
        let got = ex.sample(&one_axle(force), v, &times).unwrap();
        let exact: Vec<f64> = times
            .iter()
            .map(|&t| fryba_deflection(&p, force, v, 3, t, 7.5))
            .collect();
        let peak = exact.iter().fold(0.0_f64, |m, w| m.max(w.abs()));
        let err = got
            .iter()
            .zip(&exact)
            .fold(0.0_f64, |m, (g, e)| m.max((g[0] - e).abs()));
        assert!(
            err <= 1e-8 * peak,
            "{v_kmh} km/h: error {err:e} of peak {peak:e}"
        );
        // After the axle leaves, each mode vibrates freely from Frýba's state at the exit.
        let pi = std::f64::consts::PI;
        let exit: Vec<(f64, f64, f64)> = (1..=3)
            .map(|n| {
                let nf = n as f64;
                let om = pi * v / 15.0;
                let alpha = om / p.omega(1);
                let amp = 2.0 * force * 15.0_f64.powi(3) / (pi.powi(4) * p.ei() * nf.powi(4));
                let qd = amp
                    * (nf * om * (nf * om * t_on).cos()
                        - alpha / nf * p.omega(n) * (p.omega(n) * t_on).cos())
                    / (1.0 - alpha * alpha / (nf * nf));
                let q = vbi_physics::closed_form::fryba_modal(&p, force, v, n, t_on);
                (q, qd, p.omega(n))
            })
            .collect();
        let later: Vec<f64> = (1..=500).map(|i| t_on + i as f64 * 2e-3).collect();
        let got = ex.sample(&one_axle(force), v, &later).unwrap();
        let mut err = 0.0_f64;
        for (g, &t) in got.iter().zip(&later) {
            let w: f64 = exit
                .iter()
                .enumerate()
                .map(|(i, &(q, qd, om))| {
                    let s = ((i + 1) as f64 * pi / 2.0).sin();
                    s * (q * (om * (t - t_on)).cos() + qd / om * (om * (t - t_on)).sin())
                })
                .sum();
            err = err.max((g[0] - w).abs());
        }
        assert!(
            err <= 1e-8 * peak,
            "{v_kmh} km/h free phase: {err:e} of {peak:e}"
        );
        // The refined peak over the passage is at least the forced-phase maximum.
        let r = ex
            .run(&one_axle(force), v, &mut PassageWork::default())
            .unwrap();
        assert!(r.w_max >= peak * (1.0 - 1e-12), "{} < {peak}", r.w_max);
    }
}

#[test]
fn superposition_of_single_axles_equals_the_train() {
    let p = bridge15(0.0135, 3);
    let ex = passage(&p, PassageOptions::midspan(15.0));
    let train = Train::new(
        "three",
        vec![
            Axle { d: 0.0, p: 170e3 },
            Axle { d: 3.0, p: 150e3 },
            Axle { d: 18.0, p: 190e3 },
        ],
    )
    .unwrap();
    let v = 300.0 / 3.6;
    let times: Vec<f64> = (0..=3000).map(|i| i as f64 * 1e-3).collect();
    let full = ex.sample(&train, v, &times).unwrap();
    let mut sum = vec![[0.0; 2]; times.len()];
    for a in &train.axles {
        // A single axle d behind the head enters at d / v: shift the times.
        let single = one_axle(a.p);
        let shifted: Vec<f64> = times.iter().map(|t| (t - a.d / v).max(0.0)).collect();
        let r = ex.sample(&single, v, &shifted).unwrap();
        for (i, s) in sum.iter_mut().enumerate() {
            if times[i] >= a.d / v {
                s[0] += r[i][0];
                s[1] += r[i][1];
            }
        }
    }
    let (mut pw, mut pa, mut ew, mut ea) = (0.0_f64, 0.0_f64, 0.0_f64, 0.0_f64);
    for (f, s) in full.iter().zip(&sum) {
        pw = pw.max(f[0].abs());
        pa = pa.max(f[1].abs());
        ew = ew.max((f[0] - s[0]).abs());
        ea = ea.max((f[1] - s[1]).abs());
    }
    assert!(ew <= 1e-12 * pw, "w: {ew:e} of {pw:e}");
    assert!(ea <= 1e-12 * pa, "a: {ea:e} of {pa:e}");
}

#[test]
fn very_low_speed_tends_to_the_static_influence_line() {
    let p = bridge15(0.0135, 3);
    let ex = passage(&p, PassageOptions::midspan(15.0));
    let train = Train::hslm_a(1).unwrap();
    let mut work = PassageWork::default();
    let (w_static, _) = ex.static_peak(&train, &mut work).unwrap();
    let mut prev = f64::INFINITY;
    for v_kmh in [20.0, 5.0, 1.0] {
        let r = ex.run(&train, v_kmh / 3.6, &mut work).unwrap();
        let dev = (r.w_max / w_static - 1.0).abs();
        assert!(dev < prev, "{v_kmh} km/h: DAF - 1 = {dev}");
        prev = dev;
    }
    assert!(prev < 2e-3, "DAF at 1 km/h off by {prev}");
}

#[test]
fn static_influence_line_converges_to_the_beam_formula() {
    // One axle: the maximum at midspan is P L³ / (48 EI) for the exact beam; the 3-mode modal
    // static is (96/π⁴)(1 + 1/81) of it, and many modes converge to it.
    let p = bridge15(0.0135, 3);
    let exact = p.static_midspan(100e3);
    let mut work = PassageWork::default();
    let three = passage(&p, PassageOptions::midspan(15.0));
    let (w3, s3) = three.static_peak(&one_axle(100e3), &mut work).unwrap();
    let want3 = exact * 96.0 / std::f64::consts::PI.powi(4) * (1.0 + 1.0 / 81.0);
    assert!((w3 - want3).abs() < 1e-12 * exact, "{w3} vs {want3}");
    assert!((s3 - 7.5).abs() < 1e-6, "at {s3}");
    let many = passage(&bridge15(0.0135, 199), PassageOptions::midspan(15.0));
    let (w, _) = many.static_peak(&one_axle(100e3), &mut work).unwrap();
    assert!((w / exact - 1.0).abs() < 1e-6, "{w} vs {exact}");
}

#[test]
fn refined_peaks_do_not_depend_on_the_sampling() {
    let p = bridge15(0.0135, 3);
    let mut work = PassageWork::default();
    for (train, v_kmh) in [(1, 388.8), (1, 230.0), (4, 302.5), (10, 145.0)] {
        let t = Train::hslm_a(train).unwrap();
        let mut res = Vec::new();
        for spp in [6.0, 8.0, 16.0, 64.0] {
            let opts = PassageOptions {
                samples_per_period: spp,
                ..PassageOptions::midspan(15.0)
            };
            let r = passage(&p, opts).run(&t, v_kmh / 3.6, &mut work).unwrap();
            assert!(r.w_max >= r.w_grid * (1.0 - 1e-14) && r.a_max >= r.a_grid * (1.0 - 1e-14));
            res.push(r);
        }
        let best = res[3];
        for r in &res {
            assert!(
                (r.w_max / best.w_max - 1.0).abs() < 1e-9,
                "A{train} {v_kmh}: w {} vs {}",
                r.w_max,
                best.w_max
            );
            assert!(
                (r.a_max / best.a_max - 1.0).abs() < 1e-9,
                "A{train} {v_kmh}: a {} vs {}",
                r.a_max,
                best.a_max
            );
        }
        // The plain sample maxima are off by O(dt²) at coarse sampling.
        assert!(res[0].a_grid < best.a_max);
        // The refined peak is the maximum of the exact history sampled very finely near it.
        let ex = passage(&p, PassageOptions::midspan(15.0));
        let times: Vec<f64> = (-2000..=2000)
            .map(|i| (best.t_a + i as f64 * 1e-6).max(0.0))
            .collect();
        let fine = ex.sample(&t, v_kmh / 3.6, &times).unwrap();
        let m = fine.iter().fold(0.0_f64, |m, s| m.max(s[1].abs()));
        assert!(m <= best.a_max * (1.0 + 1e-12) && m >= best.a_max * (1.0 - 1e-9));
    }
}

#[test]
fn resonance_of_the_hslm_on_the_15_m_bridge() {
    // v = f1 D / i for the train's coach length D: HSLM-A1 (D = 18 m) on f1 = 6 Hz resonates at
    // 388.8 km/h (i = 1); the acceleration there is far above its neighbours 20 km/h away.
    let p = bridge15(0.0135, 3);
    let ex = passage(&p, PassageOptions::midspan(15.0));
    let t = Train::hslm_a(1).unwrap();
    let mut work = PassageWork::default();
    let a = |v_kmh: f64| {
        ex.run(&t, v_kmh / 3.6, &mut PassageWork::default())
            .unwrap()
            .a_max
    };
    let res = a(388.8);
    assert!(res > 2.0 * a(368.8) && res > 2.0 * a(408.8), "{res}");
    let r = ex.run(&t, 388.8 / 3.6, &mut work).unwrap();
    assert!(r.t_a < r.t_end && r.points > 1000);
}

#[test]
fn bad_input_is_refused_naming_the_field() {
    let p = bridge15(0.0135, 3);
    let b = ModalBridge::new(p).unwrap();
    for x in [-0.1, 0.0, 15.0, 15.1, f64::NAN] {
        let e = ExactPassage::new(
            &b,
            PassageOptions {
                monitor: x,
                ..PassageOptions::midspan(15.0)
            },
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("monitor"), "{e}");
    }
    let ex = ExactPassage::new(&b, PassageOptions::midspan(15.0)).unwrap();
    let mut work = PassageWork::default();
    for v in [0.0, -3.0, f64::INFINITY] {
        let e = ex
            .run(&one_axle(1e5), v, &mut work)
            .unwrap_err()
            .to_string();
        assert!(e.contains("speed"), "{e}");
    }
    // An overdamped first mode (mass-proportional c) is not a bridge.
    let heavy = BridgeParams {
        damping: 1e9,
        ..Default::default()
    };
    let e = ExactPassage::new(
        &ModalBridge::new(heavy).unwrap(),
        PassageOptions::midspan(30.0),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("bridge.c"), "{e}");
}
