//! `vbi cosim` from the command line: a normal run with CSV, a third-party vehicle FMU, and the
//! one-line errors (missing FMU, FMU without the needed ports, connection to an unknown variable,
//! H <= 0).

mod cfmu;
mod cli_util;
use cli_util::fails_with_one_line;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

fn fmus() -> &'static PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let d = cfmu::scratch("cli_cosim_fmus");
        vbi_cosim::fmu_build::build_fmus(&d).unwrap();
        d
    })
}

fn vbi(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_vbi"))
        .arg("cosim")
        .args(args)
        .output()
        .unwrap()
}

fn d() -> &'static str {
    fmus().to_str().unwrap()
}

#[test]
fn writes_the_simulate_columns_and_compares() {
    let dir = cfmu::scratch("cli_cosim_run");
    let csv = dir.join("c.csv");
    let out = vbi(&[
        "--fmu-dir",
        d(),
        "--algorithm",
        "gauss-seidel",
        "--extrapolation",
        "1",
        "--macro-step",
        "0.002",
        "--out",
        csv.to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout} {}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.contains("max |w_mid error|") && stdout.contains("max |u error|"),
        "{stdout}"
    );
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next().unwrap(), "t,w_mid,u,F,w_contact,x,a_mid");
    // Default end: exit time (0.675 s) + 2 s, H = 2 ms: 1338 intervals.
    assert_eq!(lines.count(), 1339);

    let force = dir.join("f.csv");
    let out = vbi(&[
        "--fmu-dir",
        d(),
        "--vehicle",
        "force",
        "--no-compare",
        "--out",
        force.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(&force).unwrap();
    let row: Vec<&str> = text.lines().nth(100).unwrap().split(',').collect();
    assert_eq!(row[2].parse::<f64>().unwrap(), 0.0, "u of the moving force");
}

#[test]
fn couples_a_third_party_vehicle_fmu() {
    let dir = cfmu::scratch("cli_cosim_third");
    let sm = cfmu::sprung_mass_fmu(&dir, &[]);
    let out = vbi(&[
        "--fmu-dir",
        d(),
        "--vehicle-fmu",
        sm.to_str().unwrap(),
        "--speed-kmh",
        "60",
        "--extrapolation",
        "2",
    ]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout} {}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.contains("at 60 km/h") && stdout.contains("max |u error|"),
        "{stdout}"
    );
}

#[test]
fn a_missing_fmu_is_a_one_line_error() {
    fails_with_one_line(&vbi(&["--fmu-dir", "/nonexistent/fmus"]), "Bridge.fmu");
    fails_with_one_line(
        &vbi(&["--fmu-dir", d(), "--vehicle-fmu", "/nonexistent/V.fmu"]),
        "cannot open FMU /nonexistent/V.fmu",
    );
}

#[test]
fn an_fmu_without_the_needed_ports_is_a_one_line_error() {
    let mf = Path::new(d()).join("MovingForce.fmu");
    fails_with_one_line(
        &vbi(&["--fmu-dir", d(), "--vehicle-fmu", mf.to_str().unwrap()]),
        "has no variable `contact.w`",
    );
}

#[test]
fn a_connection_to_an_unknown_variable_is_a_one_line_error() {
    let dir = cfmu::scratch("cli_cosim_system");
    let sys = format!(
        r#"{{"components": [
            {{"name": "bridge", "fmu": "{d}/Bridge.fmu"}},
            {{"name": "vehicle", "fmu": "{d}/Vehicle.fmu"}}],
          "connections": [
            {{"from": "vehicle.contact.Fx", "to": "bridge.contact.F"}}],
          "record": [{{"column": "w_mid", "variable": "bridge.midspan.w"}}]}}"#,
        d = d()
    );
    let p = dir.join("bad.json");
    std::fs::write(&p, &sys).unwrap();
    fails_with_one_line(
        &vbi(&["--system", p.to_str().unwrap()]),
        "connection vehicle.contact.Fx -> bridge.contact.F",
    );
    let p2 = dir.join("bad2.json");
    std::fs::write(&p2, sys.replace("vehicle.contact.Fx", "truck.contact.F")).unwrap();
    fails_with_one_line(
        &vbi(&["--system", p2.to_str().unwrap()]),
        "unknown component `truck`",
    );
    let good = dir.join("good.json");
    std::fs::write(&good, sys.replace("contact.Fx", "contact.F")).unwrap();
    let out = vbi(&["--system", good.to_str().unwrap(), "--no-compare"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn a_macro_step_not_above_zero_is_a_one_line_error() {
    for h in ["0", "-0.001", "nan"] {
        fails_with_one_line(&vbi(&["--fmu-dir", d(), "--macro-step", h]), "--macro-step");
    }
}

fn vbi_cmd(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_vbi"))
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn study_and_bench_refuse_bad_steps_with_one_line_errors() {
    fails_with_one_line(
        &vbi_cmd(&["study", "step-size", "--fmu-dir", d(), "--steps", "0.002,0"]),
        "--steps",
    );
    fails_with_one_line(
        &vbi_cmd(&[
            "study",
            "step-size",
            "--fmu-dir",
            d(),
            "--h-min",
            "0.01",
            "--h-max",
            "0.001",
        ]),
        "--h-min",
    );
    fails_with_one_line(
        &vbi_cmd(&["bench", "--fmu-dir", d(), "--macro-step", "-1"]),
        "--macro-step",
    );
}

#[test]
fn study_writes_its_table_csv_and_plot() {
    let dir = cfmu::scratch("cli_study");
    let out = vbi_cmd(&[
        "study",
        "step-size",
        "--fmu-dir",
        d(),
        "--steps",
        "0.004,0.002",
        "--algorithms",
        "jacobi",
        "--extrapolations",
        "1",
        "--out-dir",
        dir.to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout} {}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("jacobi p=1"), "{stdout}");
    assert!(dir.join("step_size.csv").is_file() && dir.join("step_size.svg").is_file());
    let out = vbi_cmd(&[
        "bench",
        "--fmu-dir",
        d(),
        "--repeats",
        "1",
        "--t-end",
        "0.2",
        "--python",
        "/nonexistent/python",
    ]);
    // A Python that cannot run is refused before any timing, naming the flag (it exited 0 once,
    // with the failure only in stdout); tests/bench_cli.rs runs the benchmark itself.
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("--python") && stderr.lines().count() == 1,
        "{stderr}"
    );
}

/// The README's `--system` example (3 modes, v = 16.67 m/s) on the FMUs of this build.
fn readme_system(dir: &Path, extra: &str) -> PathBuf {
    let sys = format!(
        r#"{{ "components": [
            {{"name": "bridge",  "fmu": "{d}/Bridge.fmu",  "parameters": {{"n_modes": 3}}}},
            {{"name": "vehicle", "fmu": "{d}/Vehicle.fmu", "parameters": {{"v": 16.67}}}} ],
          "connections": [
            {{"from": "vehicle.contact.F",  "to": "bridge.contact.F"}},
            {{"from": "vehicle.contact.x",  "to": "bridge.contact.x"}},
            {{"from": "vehicle.contact.vx", "to": "bridge.contact.vx"}},
            {{"from": "bridge.contact.w",   "to": "vehicle.contact.w"}},
            {{"from": "bridge.contact.v",   "to": "vehicle.contact.v"}} ],
          "order": ["vehicle", "bridge"],
          "record": [{{"column": "w_mid", "variable": "bridge.midspan.w"}}{extra}],
          "restart_times": [1.8] }}"#,
        d = d()
    );
    let p = dir.join("readme.json");
    std::fs::write(&p, sys).unwrap();
    p
}

#[test]
fn a_system_is_compared_with_its_own_parameters() {
    // Before: "160 km/h, 1 mode(s)" and a 101.6 % error against the default scenario.
    let dir = cfmu::scratch("cli_cosim_readme");
    let p = readme_system(&dir, "");
    let out = vbi(&["--system", p.to_str().unwrap()]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.contains("at 60.012 km/h, modal bridge, 3 mode(s)"),
        "{stdout}"
    );
    let line = stdout
        .lines()
        .find(|l| l.contains("max |w_mid error|"))
        .unwrap();
    let pct: f64 = line
        .split('(')
        .nth(1)
        .unwrap()
        .split_whitespace()
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!(pct < 0.2, "{line}");
    // A vehicle that is not ours: no reference, and no number pretending to be one.
    let sm = cfmu::sprung_mass_fmu(&dir, &[]);
    let text = std::fs::read_to_string(&p).unwrap();
    let other = dir.join("other.json");
    std::fs::write(
        &other,
        text.replace(&format!("{}/Vehicle.fmu", d()), sm.to_str().unwrap()),
    )
    .unwrap();
    let out = vbi(&["--system", other.to_str().unwrap(), "--t-end", "3"]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.contains("no monolithic reference for this system"),
        "{stdout}"
    );
    assert!(!stdout.contains("max |w_mid error|"), "{stdout}");
}

#[test]
fn a_system_file_that_would_be_silently_changed_is_refused() {
    let dir = cfmu::scratch("cli_cosim_bad_system");
    let good = readme_system(&dir, "");
    let text = std::fs::read_to_string(&good).unwrap();
    let variant = |name: &str, from: &str, to: &str| {
        let p = dir.join(name);
        assert!(text.contains(from), "{from}");
        std::fs::write(&p, text.replace(from, to)).unwrap();
        p
    };
    let dup = readme_system(
        &dir,
        r#", {"column": "w_mid", "variable": "bridge.contact.w"}"#,
    );
    fails_with_one_line(&vbi(&["--system", dup.to_str().unwrap()]), "appears twice");
    let neg = variant("neg.json", "[1.8]", "[-1]");
    fails_with_one_line(&vbi(&["--system", neg.to_str().unwrap()]), "restart_times");
    let late = variant("late.json", "[1.8]", "[100]");
    fails_with_one_line(&vbi(&["--system", late.to_str().unwrap()]), "restart_times");
    let start = text.find(r#""connections""#).unwrap();
    let end = text.find(r#""order""#).unwrap();
    let none = dir.join("none.json");
    std::fs::write(
        &none,
        format!("{}\"connections\": [],\n {}", &text[..start], &text[end..]),
    )
    .unwrap();
    fails_with_one_line(
        &vbi(&["--system", none.to_str().unwrap()]),
        "no connections",
    );
    let g = good.to_str().unwrap();
    fails_with_one_line(&vbi(&["--system", g, "--fmu-dir", d()]), "--fmu-dir");
    fails_with_one_line(&vbi(&["--system", g, "--speed-kmh", "60"]), "--speed-kmh");
    fails_with_one_line(&vbi(&["--system", g, "--modes", "2"]), "--modes");
}

#[test]
fn a_macro_step_that_does_not_fit_the_run_is_refused_or_reported() {
    // Silently cut to t-end (100 % error) before.
    fails_with_one_line(
        &vbi(&["--fmu-dir", d(), "--macro-step", "100"]),
        "longer than the run",
    );
    // Silently 0.4458 s before; now said, with the warning that it cannot resolve the crossing.
    let out = vbi(&["--fmu-dir", d(), "--macro-step", "0.5", "--no-compare"]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success());
    assert!(stdout.contains("note: H = 0.445833 s"), "{stdout}");
    assert!(String::from_utf8_lossy(&out.stderr).contains("warning: the crossing"));
    fails_with_one_line(&vbi(&["--fmu-dir", d(), "--t-end", "1e12"]), "--t-end");
    // "NaN %" before: a vehicle that never loads the span is refused.
    fails_with_one_line(&vbi(&["--fmu-dir", d(), "--speed-kmh", "0"]), "--speed-kmh");
}

#[test]
fn output_interval_writes_a_fraction_of_the_rows() {
    let dir = cfmu::scratch("cli_cosim_interval");
    let csv = dir.join("c.csv");
    let run = |extra: &[&str]| {
        let mut a = vec![
            "--fmu-dir",
            d(),
            "--no-compare",
            "--macro-step",
            "1e-4",
            "--t-end",
            "1",
        ];
        a.extend(extra);
        a.extend(["--out", csv.to_str().unwrap()]);
        let out = vbi(&a);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        std::fs::read_to_string(&csv).unwrap()
    };
    let all = run(&[]);
    let tenth = run(&["--output-interval", "1e-3"]);
    let all: Vec<&str> = all.lines().collect();
    let tenth: Vec<&str> = tenth.lines().collect();
    assert_eq!((all.len(), tenth.len()), (10_002, 1_002));
    for (k, l) in tenth.iter().enumerate().skip(1) {
        assert_eq!(*l, all[1 + 10 * (k - 1)], "row {k}");
    }
    fails_with_one_line(
        &vbi(&["--fmu-dir", d(), "--output-interval", "0.0015"]),
        "--output-interval",
    );
    fails_with_one_line(
        &vbi_cmd(&[
            "study",
            "step-size",
            "--fmu-dir",
            d(),
            "--steps",
            "0.004,0.002",
            "--output-interval",
            "0.006",
        ]),
        "--output-interval",
    );
}
