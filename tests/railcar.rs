//! The RailCar end to end: `vbi simulate --vehicle railcar` (modal and FE, CSV columns, lift-off
//! in the summary), `vbi cosim --vehicle railcar` through the C ABI against the monolithic
//! solution (one car and a train, the explicit coupling's limit with the stiff contact),
//! `examples/railcar_system.json`, and the one-line errors.

mod cfmu;
mod cli_util;
use cli_util::{fails_with_one_line, ok};

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

use vbi_cosim::cosim::{builtin_system, macro_grid, reference, run_system, Comparison};
use vbi_cosim::master::{Algorithm, MasterOptions};
use vbi_cosim::scenario::Scenario;
use vbi_cosim::simulate::{BridgeKind, VehicleKind};

/// The FMUs of this build, with the 4- and 8-contact Bridges.
fn fmus() -> &'static PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let d = cfmu::scratch("railcar_fmus");
        vbi_cosim::fmu_build::build_fmus(&d).unwrap();
        let kinds = vbi_cosim::fmu_build::fmu_set(8).unwrap();
        vbi_cosim::fmu_build::build_fmus_of(&kinds[4..], &d).unwrap();
        let kinds = vbi_cosim::fmu_build::fmu_set(4).unwrap();
        vbi_cosim::fmu_build::build_fmus_of(&kinds[4..], &d).unwrap();
        d
    })
}

fn vbi(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_vbi"))
        .args(args)
        .output()
        .unwrap()
}

/// The percentage of the `max |w_mid error|` line of `vbi cosim`.
fn w_error_pct(stdout: &str) -> f64 {
    let line = stdout
        .lines()
        .find(|l| l.contains("max |w_mid error|"))
        .unwrap_or_else(|| panic!("no error line in {stdout}"));
    line.split('(')
        .nth(1)
        .unwrap()
        .split_whitespace()
        .next()
        .unwrap()
        .parse()
        .unwrap()
}

fn railcar(cars: usize, modes: usize) -> Scenario {
    let mut sc = Scenario {
        cars,
        ..Default::default()
    };
    sc.bridge.n_modes = modes;
    sc.for_kind(VehicleKind::RailCar)
}

/// The co-simulation of `sc` against the monolithic reference: relative max error of w_mid and u.
fn cosim_error(sc: &Scenario, alg: Algorithm, p: usize, h: f64) -> (f64, Vec<String>) {
    let grid = macro_grid(sc, h, None).unwrap();
    let (spec, _) = builtin_system(
        sc,
        VehicleKind::RailCar,
        BridgeKind::Modal,
        Some(fmus()),
        None,
        grid.t_end(),
    )
    .unwrap();
    let opts = MasterOptions {
        algorithm: alg,
        extrapolation: p,
        ..Default::default()
    };
    let res = run_system(&spec, grid, &opts).unwrap();
    let r = reference(sc, VehicleKind::RailCar, &grid).unwrap();
    (Comparison::of(&res, &r, None).rel(), res.warnings)
}

#[test]
fn the_railcar_co_simulation_converges_to_the_monolithic_solution() {
    // DESIGN's coach at 160 km/h over the seed's bridge (1 mode), through the C ABI. Measured
    // (vbi study step-size --vehicle railcar): Gauss-Seidel p = 2 at H = 1 and 0.5 ms 3.8e-5
    // and 6.5e-6 of the peak; Jacobi p = 0 at 0.5 and 0.25 ms 1.3e-3 and 3.1e-4.
    let sc = railcar(1, 1);
    let (gs1, _) = cosim_error(&sc, Algorithm::GaussSeidel, 2, 1e-3);
    let (gs05, w) = cosim_error(&sc, Algorithm::GaussSeidel, 2, 5e-4);
    assert!(
        gs1 < 1e-4 && gs05 < 2e-5 && gs05 < gs1 / 3.0,
        "{gs1:e} {gs05:e}"
    );
    assert!(w.is_empty(), "{w:?}");
    let (j05, _) = cosim_error(&sc, Algorithm::Jacobi, 0, 5e-4);
    let (j025, _) = cosim_error(&sc, Algorithm::Jacobi, 0, 2.5e-4);
    assert!(j05 < 3e-3 && j025 < j05 / 2.0, "{j05:e} {j025:e}");
}

#[test]
fn the_stiff_contact_breaks_explicit_coupling_at_two_milliseconds() {
    // The contact mode (162 Hz) against the bridge: at H = 2 ms the explicit schemes are more
    // than 5 % off and the co-simulated wheelsets lift off where the monolithic ones never do
    // (measured: Jacobi p = 1 10.9 %, 242 lift-offs, each a warning line of the RailCar FMU).
    let sc = railcar(1, 1);
    let (e, warnings) = cosim_error(&sc, Algorithm::Jacobi, 1, 2e-3);
    assert!(e > 0.05, "{e:e}");
    assert!(
        warnings
            .iter()
            .any(|w| w.contains("lost contact with the rail at t =")),
        "{warnings:?}"
    );
}

#[test]
fn the_step_size_study_counts_the_lift_offs_that_mark_instability() {
    // The monolithic car keeps contact at 160 km/h, so a lift-off in the co-simulation is the
    // coupling's instability. Measured (vbi study step-size --vehicle railcar, README): Gauss-
    // Seidel p = 0 (vehicle first) keeps contact up to H = 4 ms, Jacobi p = 0 only up to
    // 0.6 ms (38 lift-offs at 0.7 ms, 209 at 1 ms).
    let sc = railcar(1, 1);
    let grid = macro_grid(&sc, 1e-3, None).unwrap();
    let (spec, _) = builtin_system(
        &sc,
        VehicleKind::RailCar,
        BridgeKind::Modal,
        Some(fmus()),
        None,
        grid.t_end(),
    )
    .unwrap();
    let case =
        vbi_cosim::cosim::ReferenceCase::of_scenario(&sc, VehicleKind::RailCar, BridgeKind::Modal);
    let schemes = [(Algorithm::GaussSeidel, 0), (Algorithm::Jacobi, 0)];
    let rows =
        vbi_cosim::study::run(&case, &spec, &[2e-3, 1e-3], &schemes, None, None, || {}).unwrap();
    let lifts = |a: Algorithm, h: f64| {
        rows.iter()
            .find(|r| r.algorithm == a && (r.h - h).abs() < 1e-5)
            .and_then(|r| r.lift_offs)
            .unwrap()
    };
    assert_eq!(lifts(Algorithm::GaussSeidel, 2e-3), 0);
    assert_eq!(lifts(Algorithm::GaussSeidel, 1e-3), 0);
    assert!(lifts(Algorithm::Jacobi, 1e-3) > 10, "{rows:?}");
    let table = vbi_cosim::study::table(&rows);
    assert!(
        table.lines().next().unwrap().ends_with("lift-offs"),
        "{table}"
    );
    let dir = cfmu::scratch("railcar_study");
    vbi_cosim::study::write_csv(&rows, &dir.join("s.csv")).unwrap();
    let csv = std::fs::read_to_string(dir.join("s.csv")).unwrap();
    assert!(csv.lines().next().unwrap().ends_with(",lift_offs"));
    assert!(csv.lines().nth(1).unwrap().ends_with(",0"), "{csv}");
}

#[test]
fn a_train_of_two_cars_co_simulates_with_one_fmu_per_car() {
    // Two RailCar instances on an 8-contact Bridge, 3 modes. Measured: 3.8e-5 of the peak, with
    // the lift-offs at the span exit (6; the monolithic run has 5 of them).
    let sc = railcar(2, 3);
    let (e, _) = cosim_error(&sc, Algorithm::GaussSeidel, 2, 5e-4);
    assert!(e < 1e-4, "{e:e}");
}

#[test]
fn simulate_writes_the_railcar_columns_and_reports_lift_off() {
    let dir = cfmu::scratch("railcar_simulate");
    let csv = dir.join("r.csv");
    let out = vbi(&[
        "simulate",
        "--vehicle",
        "railcar",
        "--modes",
        "2",
        "--out",
        csv.to_str().unwrap(),
    ]);
    let stdout = ok(&out);
    assert!(
        stdout.contains("static deflection of the axle loads"),
        "{stdout}"
    );
    assert!(
        stdout.contains(
            "loss of wheel-rail contact          : none (every wheelset stays on the rail)"
        ),
        "{stdout}"
    );
    let text = std::fs::read_to_string(&csv).unwrap();
    assert_eq!(
        text.lines().next().unwrap(),
        "t,w_mid,u,F,w_contact,x,a_mid,q1,q2,z_c,theta_c,F1,F2,F3,F4,lifted"
    );
    // Default end: the last wheelset leaves at (30 + 20) / 44.44 = 1.125 s, + 2 s: 1563 steps.
    assert_eq!(text.lines().count(), 1 + 1564);
    // At 250 km/h the wheelsets lift off after the span entry: counted, with the first one.
    let stdout = ok(&vbi(&[
        "simulate",
        "--vehicle",
        "railcar",
        "--modes",
        "2",
        "--speed-kmh",
        "250",
        "--t-end",
        "0.6",
    ]));
    assert!(
        stdout.contains("lift-off(s), the first at t = 0.2529")
            && stdout.contains("(wheelset 3 of car 1)")
            && stdout.contains("ms in the air in total"),
        "{stdout}"
    );
}

#[test]
fn simulate_on_the_fe_bridge_agrees_with_the_modal_bridge() {
    // 30 elements by Newmark against 5 modes by RK45: peaks within 0.5 % (measured 0.012 %).
    let peak = |args: &[&str]| -> f64 {
        let mut a = vec!["simulate", "--vehicle", "railcar", "--t-end", "1.5"];
        a.extend_from_slice(args);
        let stdout = ok(&vbi(&a));
        let line = stdout.lines().find(|l| l.contains("peak midspan")).unwrap();
        line.split(':')
            .nth(1)
            .unwrap()
            .split_whitespace()
            .next()
            .unwrap()
            .parse()
            .unwrap()
    };
    let modal = peak(&["--modes", "5"]);
    let fe = peak(&[
        "--bridge",
        "fe",
        "--elements",
        "30",
        "--method",
        "newmark",
        "--substeps",
        "20",
    ]);
    assert!((fe / modal - 1.0).abs() < 5e-3, "{fe} vs {modal}");
}

#[test]
fn cosim_prints_its_error_against_the_monolithic_railcar() {
    let d = fmus().to_str().unwrap();
    let stdout = ok(&vbi(&[
        "cosim",
        "--vehicle",
        "railcar",
        "--speed-kmh",
        "160",
        "--fmu-dir",
        d,
        "--algorithm",
        "gauss-seidel",
        "--extrapolation",
        "2",
        "--macro-step",
        "0.0005",
    ]));
    assert!(
        stdout.contains("vbi cosim: railcar at 160 km/h"),
        "{stdout}"
    );
    assert!(w_error_pct(&stdout) < 1e-2, "{stdout}");
    assert!(stdout.contains("max |u error|"), "{stdout}");
}

#[test]
fn cosim_says_when_its_lift_offs_are_the_couplings_instability() {
    // The default scheme (Jacobi, hold, H = 1 ms) is beyond its measured stability limit for
    // the stiff contact (0.6 ms): 209 lift-offs where the monolithic car keeps contact.
    let d = fmus().to_str().unwrap();
    let base = ["cosim", "--vehicle", "railcar", "--fmu-dir", d];
    let out = vbi(&base);
    ok(&out);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("the monolithic RailCar keeps contact throughout")
            && stderr.contains("the coupling's instability"),
        "{stderr}"
    );
    // A stable scheme gets no such warning.
    let out = vbi(&[&base[..], &["--algorithm", "gauss-seidel"]].concat());
    ok(&out);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("instability"), "{stderr}");
}

#[test]
fn lift_offs_of_rolled_back_iterations_are_not_reported_as_the_runs() {
    // IQN-ILS at 2 ms: some trial iterations lift a wheelset off (the RailCar FMU logs a
    // warning each time), the converged steps keep contact. Those warnings went with the
    // rolled-back attempts; printing them contradicted the summary's "every wheelset stays on
    // the rail". The explicit run's lift-offs are the run's own and stay reported.
    let d = fmus().to_str().unwrap();
    let base = [
        "cosim",
        "--vehicle",
        "railcar",
        "--fmu-dir",
        d,
        "--macro-step",
        "0.002",
    ];
    let out = vbi(&[&base[..], &["--coupling", "iqn-ils"]].concat());
    let stdout = ok(&out);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stdout.contains("every wheelset stays on the rail"),
        "{stdout}"
    );
    assert!(!stderr.contains("lost contact"), "{stderr}");
    assert!(
        stdout.contains("logged in coupling attempts that were rolled back"),
        "{stdout}"
    );
    let out = vbi(&base);
    ok(&out);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("lost contact with the rail"), "{stderr}");
}

/// `examples/railcar_system.json` with its FMUs taken from `dir`.
fn example_system(dir: &Path) -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join("examples/railcar_system.json")).unwrap();
    assert!(
        text.contains("\"../target/fmu/Bridge4.fmu\"")
            && text.contains("\"../target/fmu/RailCar.fmu\"")
    );
    let d = fmus().to_str().unwrap();
    let p = dir.join("railcar_system.json");
    std::fs::write(&p, text.replace("../target/fmu", d)).unwrap();
    p
}

#[test]
fn the_example_system_is_compared_with_its_own_monolithic_case() {
    // Measured: GS p = 2, H = 0.5 ms: 2.5e-3 % of the peak.
    let dir = cfmu::scratch("railcar_example");
    let p = example_system(&dir);
    let stdout = ok(&vbi(&[
        "cosim",
        "--system",
        p.to_str().unwrap(),
        "--algorithm",
        "gauss-seidel",
        "--extrapolation",
        "2",
        "--macro-step",
        "0.0005",
    ]));
    assert!(
        stdout.contains("railcar at 160 km/h, modal bridge, 3 mode(s)"),
        "{stdout}"
    );
    assert!(w_error_pct(&stdout) < 1e-2, "{stdout}");
    // A car that is coupled to the wrong contacts has no monolithic counterpart.
    let text = std::fs::read_to_string(&p).unwrap();
    let swapped = dir.join("swapped.json");
    std::fs::write(
        &swapped,
        text.replace("\"bridge.contact[1].F\"", "\"bridge.contact[9].F\"")
            .replace("\"bridge.contact[2].F\"", "\"bridge.contact[1].F\"")
            .replace("\"bridge.contact[9].F\"", "\"bridge.contact[2].F\""),
    )
    .unwrap();
    let stdout = ok(&vbi(&[
        "cosim",
        "--system",
        swapped.to_str().unwrap(),
        "--t-end",
        "1.5",
    ]));
    assert!(stdout.contains("no monolithic reference"), "{stdout}");
}

#[test]
fn bad_railcar_input_is_a_one_line_error() {
    let dir = cfmu::scratch("railcar_bad");
    let d = fmus().to_str().unwrap();
    fails_with_one_line(&vbi(&["simulate", "--cars", "2"]), "--cars");
    fails_with_one_line(
        &vbi(&["simulate", "--vehicle", "wheel", "--cars", "2"]),
        "--cars",
    );
    // An axle list is for moving forces and vehicles; a RailCar train is --cars.
    fails_with_one_line(
        &vbi(&["cosim", "--vehicle", "railcar", "--train", "hslm-a1"]),
        "--train",
    );
    fails_with_one_line(
        &vbi(&["simulate", "--vehicle", "railcar", "--cars", "0"]),
        "--cars",
    );
    fails_with_one_line(
        &vbi(&["simulate", "--vehicle", "railcar", "--cars", "65"]),
        "--cars",
    );
    fails_with_one_line(
        &vbi(&[
            "simulate",
            "--vehicle",
            "railcar",
            "--cars",
            "2",
            "--car-length",
            "12",
        ]),
        "--car-length",
    );
    fails_with_one_line(
        &vbi(&[
            "cosim",
            "--vehicle",
            "railcar",
            "--cars",
            "17",
            "--fmu-dir",
            d,
        ]),
        "--cars",
    );
    fails_with_one_line(
        &vbi(&["cosim", "--vehicle", "railcar", "--vehicle-fmu", "x.fmu"]),
        "--vehicle-fmu",
    );
    // An --fmu-dir without the Bridge the train needs says how to write it.
    let empty = dir.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    vbi_cosim::fmu_build::build_fmus(&empty).unwrap();
    fails_with_one_line(
        &vbi(&[
            "cosim",
            "--vehicle",
            "railcar",
            "--fmu-dir",
            empty.to_str().unwrap(),
        ]),
        "vbi fmu build --contacts 4",
    );
    for (json, field) in [
        (r#"{"railcar": {"L_t": 9}}"#, "railcar.L_t"),
        (r#"{"railcar": {"M_c": -1}}"#, "railcar.M_c"),
        (r#"{"railcar": {"L_c": 80}}"#, "railcar.L_c"),
    ] {
        let p = dir.join("bad.json");
        std::fs::write(&p, json).unwrap();
        fails_with_one_line(
            &vbi(&[
                "simulate",
                "--vehicle",
                "railcar",
                "--scenario",
                p.to_str().unwrap(),
            ]),
            field,
        );
    }
}
