//! The wheel vehicle and trains end to end: `vbi simulate --vehicle wheel` (summary line for the
//! loss of contact, `z` column, the step warning), the lift-off case of `examples/` by every
//! method, `--train` monolithic against the closed-form passage, `vbi cosim` of the wheel and of
//! trains against the monolithic solution, and the one-line errors.

mod cfmu;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use vbi_cosim::physics::{ExactPassage, ModalBridge, PassageOptions, Train};
use vbi_cosim::scenario::Scenario;
use vbi_cosim::simulate::{simulate, Method, SimOptions, VehicleKind};

fn vbi(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_vbi"))
        .args(args)
        .output()
        .unwrap()
}

fn ok(args: &[&str]) -> String {
    let out = vbi(args);
    let (o, e) = (
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr),
    );
    assert!(out.status.success(), "{args:?}: {o} {e}");
    assert!(!e.contains("panicked"), "{e}");
    o + &e
}

fn fails_with_one_line(args: &[&str], needle: &str) {
    let out = vbi(args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success(),
        "{args:?}: expected failure, stderr: {err}"
    );
    assert_eq!(err.trim_end().lines().count(), 1, "not one line: {err:?}");
    assert!(err.contains(needle), "`{needle}` not in: {err}");
    assert!(!err.contains("panicked"), "{err}");
}

fn example(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("examples")
        .join(name)
}

/// The number after `key` in `text` (e.g. "the first at t = ").
fn number_after(text: &str, key: &str) -> f64 {
    let i = text
        .find(key)
        .unwrap_or_else(|| panic!("no `{key}` in {text}"))
        + key.len();
    let s: String = text[i..]
        .chars()
        .take_while(|c| c.is_ascii_digit() || *c == '.' || *c == '-' || *c == 'e')
        .collect();
    s.parse().unwrap_or_else(|_| panic!("`{s}` after `{key}`"))
}

#[test]
fn the_wheel_preset_keeps_contact_on_the_seed_bridge_and_writes_z() {
    let dir = cfmu::scratch("wheel_simulate");
    let csv = dir.join("w.csv");
    let out = ok(&[
        "simulate",
        "--vehicle",
        "wheel",
        "--out",
        csv.to_str().unwrap(),
    ]);
    assert!(
        out.contains("wheel (m_w = 2200 kg, k_h = 2.29e9 N/m)"),
        "{out}"
    );
    assert!(
        out.contains("loss of wheel-rail contact          : none"),
        "{out}"
    );
    // Static deflection of (M + m_w) g: 6.3468 mm (5.6196 mm for M g alone).
    assert!(out.contains("6.3468 mm"), "{out}");
    let text = std::fs::read_to_string(&csv).unwrap();
    let header = text.lines().next().unwrap();
    assert!(
        header.starts_with("t,w_mid,u,F,w_contact,x,a_mid,z,q1"),
        "{header}"
    );
    // The sprung mass alone has no wheel: no loss-of-contact line, no z column.
    let plain = ok(&["simulate"]);
    assert!(!plain.contains("loss of wheel-rail contact"), "{plain}");
    // A fixed step that leaves the 162 Hz contact mode unresolved is warned about.
    let rk4 = ok(&["simulate", "--vehicle", "wheel", "--method", "rk4"]);
    assert!(
        rk4.contains(
            "warning: step dt/substeps = 2.000e-3 s resolves the wheel's contact mode poorly"
        ),
        "{rk4}"
    );
    // RK4 above its stability limit (the contact mode, |λ| ≈ 1.08e3 1/s) is refused.
    fails_with_one_line(
        &[
            "simulate",
            "--vehicle",
            "wheel",
            "--method",
            "rk4",
            "--dt",
            "0.0025",
        ],
        "RK4 is unstable",
    );
}

#[test]
fn the_lift_off_case_loses_contact_at_the_exit_by_every_method() {
    // A compliant 30 m span (f1 = 2 Hz) at 250 km/h: the wheel leaves the span at t = 0.432 s
    // rising with the end rotation of the deflected beam and flies off the rigid track beyond
    // (measured: 38 lift-offs, the first at 0.432796 s, 100.77 ms in the air, by RK45, RK4 at
    // 0.1 ms and Newmark at 20 µs; Newmark at 0.1 ms 100.88 ms).
    let sc = example("wheel_lift_off.json");
    let sc = sc.to_str().unwrap();
    let mut firsts = Vec::new();
    let mut air = Vec::new();
    for method in [
        &["--method", "rk45"][..],
        &["--method", "rk4", "--dt", "1e-4"],
        &["--method", "newmark", "--dt", "2e-5"],
    ] {
        let mut args = vec!["simulate", "--scenario", sc];
        args.extend_from_slice(method);
        let out = ok(&args);
        assert!(out.contains("38 lift-off(s)"), "{method:?}: {out}");
        firsts.push(number_after(&out, "the first at t = "));
        air.push(number_after(&out, "(contact 1), "));
    }
    for (f, a) in firsts.iter().zip(&air) {
        assert!((f - 0.432796).abs() < 2e-6, "{firsts:?}");
        assert!((a - 100.77).abs() < 0.05, "{air:?} ms");
    }
}

#[test]
fn a_train_of_moving_forces_matches_the_closed_form_passage() {
    // HSLM-A1 at 160 km/h over the seed's bridge, 5 modes: RK45 (rtol 1e-8) against the exact
    // passage (closed-form transition between axle events), sample by sample.
    let train = Train::hslm_a(1).unwrap();
    let sc = Scenario {
        train: Some(train.clone()),
        bridge: vbi_cosim::physics::BridgeParams {
            n_modes: 5,
            ..Default::default()
        },
        ..Default::default()
    };
    let opts = SimOptions {
        method: Method::Rk45,
        dt: 0.002,
        ..Default::default()
    };
    let (ts, summary) = simulate(&sc, VehicleKind::Force, &opts).unwrap();
    let times: Vec<f64> = ts.rows.iter().map(|r| r.t).collect();
    let exact = ExactPassage::new(
        &ModalBridge::new(sc.bridge.clone()).unwrap(),
        PassageOptions::midspan(sc.bridge.length),
    )
    .unwrap()
    .sample(&train, sc.speed(), &times)
    .unwrap();
    let peak = exact.iter().fold(0.0_f64, |m, e| m.max(e[0].abs()));
    let err = ts
        .rows
        .iter()
        .zip(&exact)
        .fold(0.0_f64, |m, (r, e)| m.max((r.w_mid - e[0]).abs()));
    // Measured: 2.1e-11 m of a 23.9 mm peak (9e-10).
    assert!(err < 1e-8 * peak, "{err:e} of {peak:e}");
    // The run covers the whole train and its summary is the train's.
    assert!(summary.t_exit.is_some());
    let last_exit = (sc.bridge.length + train.length()) / sc.speed();
    assert!((summary.t_exit.unwrap() - last_exit).abs() < 1e-9);
    let stat = vbi_cosim::physics::axles::static_midspan_peak(&train, &sc.bridge);
    assert!((summary.static_deflection - stat).abs() < 1e-15);
    assert!(summary.amplification > 1.0 && summary.amplification < 1.3);
}

#[test]
fn cosim_of_the_wheel_and_of_trains_compares_with_the_monolithic_run() {
    // The wheel by Jacobi with quadratic extrapolation at H = 0.1 ms: 2.1e-9 m, 2.8e-5 % of the
    // peak (measured).
    let out = ok(&[
        "cosim",
        "--vehicle",
        "wheel",
        "--macro-step",
        "1e-4",
        "--extrapolation",
        "2",
    ]);
    assert!(
        out.contains("the vehicle FMU reports: 0 lift-off(s)"),
        "{out}"
    );
    let pct = number_after(&out, "max |w_mid error| = ");
    assert!(pct < 1e-8, "{out}");
    // A four-axle train file of moving forces on Bridge4: exact to round-off (the Bridge FMU
    // steps exactly under constant forces).
    let dir = cfmu::scratch("wheel_trains");
    let file = dir.join("bogies.json");
    std::fs::write(
        &file,
        r#"{"name": "two bogies", "d": [0, 2.5, 15, 17.5], "P": [1.6e5, 1.6e5, 1.8e5, 1.8e5]}"#,
    )
    .unwrap();
    let f = file.to_str().unwrap();
    let out = ok(&["cosim", "--vehicle", "force", "--train", f, "--modes", "3"]);
    assert!(
        out.contains("moving forces, train two bogies (4 axles"),
        "{out}"
    );
    assert!(number_after(&out, "max |w_mid error| = ") < 1e-12, "{out}");
    // The same train of sprung masses (one Vehicle FMU per axle), CSV with each axle's force.
    let csv = dir.join("t.csv");
    let out = ok(&[
        "cosim",
        "--vehicle",
        "oscillator",
        "--train",
        f,
        "--extrapolation",
        "1",
        "--out",
        csv.to_str().unwrap(),
    ]);
    assert!(
        out.contains("oscillator per axle, train two bogies"),
        "{out}"
    );
    assert!(number_after(&out, "max |w_mid error| = ") < 1e-5, "{out}");
    let text = std::fs::read_to_string(&csv).unwrap();
    assert!(
        text.lines().next().unwrap() == "t,w_mid,u,F,w_contact,x,a_mid,F2,F3,F4",
        "{}",
        text.lines().next().unwrap()
    );
}

#[test]
fn bad_trains_and_wheels_are_one_line_errors_naming_the_field() {
    let dir = cfmu::scratch("wheel_bad");
    fails_with_one_line(
        &["simulate", "--vehicle", "force", "--train", "hslm-a11"],
        "HSLM-A11",
    );
    let unsorted = dir.join("unsorted.json");
    std::fs::write(
        &unsorted,
        r#"{"name": "T", "d": [0, 5, 3], "P": [1e5, 1e5, 1e5]}"#,
    )
    .unwrap();
    fails_with_one_line(
        &[
            "simulate",
            "--vehicle",
            "force",
            "--train",
            unsorted.to_str().unwrap(),
        ],
        "T.d[2]",
    );
    let light = dir.join("light.json");
    std::fs::write(&light, r#"{"name": "L", "d": [0], "P": [1e4]}"#).unwrap();
    fails_with_one_line(
        &[
            "simulate",
            "--vehicle",
            "wheel",
            "--train",
            light.to_str().unwrap(),
        ],
        "L.P[0]",
    );
    let half = dir.join("half_wheel.json");
    std::fs::write(&half, r#"{"vehicle": {"k_h": 2.29e9}}"#).unwrap();
    fails_with_one_line(
        &["simulate", "--scenario", half.to_str().unwrap()],
        "vehicle.m_w",
    );
    fails_with_one_line(
        &["cosim", "--train", "hslm-a1", "--vehicle-fmu", "x.fmu"],
        "--vehicle-fmu",
    );
    let many = dir.join("many.json");
    let d: Vec<String> = (0..70).map(|i| (i as f64 * 3.0).to_string()).collect();
    let p = vec!["1e5"; 70];
    std::fs::write(
        &many,
        format!(
            r#"{{"name": "long", "d": [{}], "P": [{}]}}"#,
            d.join(","),
            p.join(",")
        ),
    )
    .unwrap();
    fails_with_one_line(
        &[
            "cosim",
            "--vehicle",
            "force",
            "--train",
            many.to_str().unwrap(),
        ],
        "at most 64 contacts",
    );
}
