//! Issue 11 at the command line (`vbi simulate`, scenario files): every run whose counts come from
//! the user is bounded before it starts, meaningless results are refused with a one-line error
//! naming the flag or field (or warned about up front), output paths are checked before the work,
//! and `--output-interval` records a fraction of the rows.

use std::process::{Command, Output};

fn vbi(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_vbi"))
        .args(args)
        .output()
        .unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Fails with exit != 0 and exactly one stderr line containing every needle.
fn refused(args: &[&str], needles: &[&str]) {
    let o = vbi(args);
    let err = stderr(&o);
    assert!(
        !o.status.success(),
        "{args:?} should fail; stdout: {}",
        stdout(&o)
    );
    assert_eq!(
        err.trim_end().lines().count(),
        1,
        "{args:?}: not one line: {err:?}"
    );
    for n in needles {
        assert!(err.contains(n), "{args:?}: `{n}` not in: {err}");
    }
    assert!(!err.contains("panicked"), "{err}");
}

fn simulate(extra: &[&str], needles: &[&str]) {
    let mut a = vec!["simulate"];
    a.extend(extra);
    refused(&a, needles);
}

#[test]
fn step_counts_from_the_user_are_bounded_before_the_run() {
    // Each ran without end (or for > 10 min) before.
    simulate(
        &["--method", "rk4", "--substeps", "1000000000"],
        &["--substeps", "at most"],
    );
    simulate(&["--t-end", "1e12"], &["--t-end", "at most"]);
    simulate(&["--dt", "1e-9"], &["--dt", "at most"]);
    // Recording every one of 2.7e7 Newmark steps took 2.9 GB: refused, pointing to the interval.
    simulate(
        &["--method", "newmark", "--dt", "1e-7"],
        &["--dt", "GB", "output-interval"],
    );
    // rk45 on 1000 stiff modes: refused at once, naming the better method.
    simulate(&["--modes", "1000"], &["--method", "stiff", "newmark"]);
}

#[test]
fn unstable_or_meaningless_options_are_refused_naming_the_flag() {
    // RK4 at dt = 1 s printed a 1.1e13 mm amplitude with exit 0.
    simulate(
        &["--method", "rk4", "--dt", "1"],
        &["--dt", "unstable", "substeps >= "],
    );
    simulate(&["--rtol", "10"], &["--rtol"]);
    simulate(&["--atol", "1"], &["--atol"]);
    simulate(&["--method", "newmark", "--gamma", "0"], &["--gamma"]);
    simulate(&["--method", "newmark", "--beta", "0"], &["--beta"]);
    // Linear acceleration (beta 1/6) is only conditionally stable: 20 modes at 2 ms are beyond it.
    simulate(
        &[
            "--method",
            "newmark",
            "--beta",
            "0.1666667",
            "--modes",
            "20",
        ],
        &["--dt", "conditionally stable"],
    );
    // Flags the method does not use were silently ignored.
    simulate(&["--beta", "0.3"], &["--beta", "newmark only"]);
    simulate(
        &["--method", "newmark", "--rtol", "1e-6"],
        &["--rtol", "rk45 only"],
    );
    simulate(&["--substeps", "4"], &["--substeps"]);
    simulate(
        &["--method", "rk4", "--substeps", "0"],
        &["--substeps", ">= 1"],
    );
    simulate(
        &["--method", "newmark", "--dt", "5", "--t-end", "1"],
        &["--dt", "longer than the run"],
    );
    simulate(
        &["--output-interval", "0.003"],
        &["--output-interval", "multiple"],
    );
    // A negative count was "unexpected argument '-1' found".
    simulate(&["--modes", "-1"], &["--modes", ">= 1"]);
    simulate(
        &["--bridge", "fe", "--elements", "-3"],
        &["--elements", ">= 1"],
    );
}

#[test]
fn a_coarse_step_is_warned_about_up_front() {
    // Newmark with two steps over the run: meaningless, and it said nothing.
    let o = vbi(&[
        "simulate", "--method", "newmark", "--dt", "0.9", "--t-end", "1",
    ]);
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("warning: the crossing") && err.contains("steps"),
        "{err}"
    );
    assert!(err.contains("resolves mode 1 poorly"), "{err}");
    // Newmark on 20 modes at 2 ms: modes 4..20 are not resolved; it says which.
    let o = vbi(&["simulate", "--method", "newmark", "--modes", "20"]);
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("modes 4-20 poorly (1-3 are resolved)"),
        "{err}"
    );
    // The default run is quiet.
    let o = vbi(&["simulate", "--method", "newmark"]);
    assert!(
        o.status.success() && stderr(&o).is_empty(),
        "{}",
        stderr(&o)
    );
}

#[test]
fn output_paths_are_checked_before_the_work() {
    for flag in ["--plot", "--out"] {
        let o = vbi(&["simulate", flag, "/proc/vbi-no/x.svg"]);
        assert!(!o.status.success());
        assert!(stderr(&o).contains(flag), "{}", stderr(&o));
        assert!(
            !stdout(&o).contains("peak midspan"),
            "the run was done first: {}",
            stdout(&o)
        );
    }
    let dir = tempfile::tempdir().unwrap();
    simulate(
        &["--out", dir.path().to_str().unwrap()],
        &["--out", "folder"],
    );
}

#[test]
fn output_interval_records_a_fraction_of_the_rows() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("s.csv");
    let run = |extra: &[&str]| {
        let mut a = vec!["simulate", "--method", "newmark", "--dt", "1e-4"];
        a.extend(extra);
        a.extend(["--out", csv.to_str().unwrap()]);
        let o = vbi(&a);
        assert!(o.status.success(), "{}", stderr(&o));
        let text = std::fs::read_to_string(&csv).unwrap();
        let rows: Vec<Vec<f64>> = text
            .lines()
            .skip(1)
            .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
            .collect();
        (rows, stdout(&o))
    };
    let (all, out_all) = run(&[]);
    let (tenth, out_tenth) = run(&["--output-interval", "1e-3"]);
    // 2.675 s at 0.1 ms: 26750 steps, 26751 rows; every 10th: 2676.
    assert_eq!(all.len(), 26751);
    assert_eq!(tenth.len(), 2676);
    for (k, r) in tenth.iter().enumerate() {
        assert_eq!(r, &all[10 * k], "row {k}");
    }
    // The summary is taken on every step either way.
    let peak = |s: &str| {
        s.lines()
            .find(|l| l.contains("peak midspan"))
            .unwrap()
            .to_string()
    };
    assert_eq!(peak(&out_all), peak(&out_tenth));
}

#[test]
fn scenarios_that_load_nothing_or_do_not_parse_are_refused_naming_the_field() {
    let dir = tempfile::tempdir().unwrap();
    let file = |name: &str, json: &str| {
        let p = dir.path().join(name);
        std::fs::write(&p, json).unwrap();
        p.to_str().unwrap().to_string()
    };
    for (json, needles) in [
        // All zeros and "(vehicle still on the span)" before.
        (r#"{"x0": 50}"#, vec!["`x0`", "never crosses"]),
        (r#"{"P": -1}"#, vec!["`P`"]),
        // "expected a string".
        ("[1, 2, 3]", vec!["JSON object", "array"]),
        // Line and column, but not the field.
        (r#"{"bridge": {"E": "205e9"}}"#, vec!["bridge.E", "line 1"]),
    ] {
        let p = file("s.json", json);
        simulate(&["--scenario", &p], &needles);
    }
    simulate(&["--speed-kmh", "0"], &["--speed-kmh", "loads nothing"]);
    // A vehicle standing inside the span is a load case.
    let p = file(
        "stand.json",
        r#"{"speed_kmh": 0, "x0": 15, "bridge": {"c": 20000}}"#,
    );
    let o = vbi(&["simulate", "--scenario", &p, "--t-end", "2"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stdout(&o).contains("(vehicle still on the span)"),
        "{}",
        stdout(&o)
    );
}

#[test]
fn a_long_legitimate_run_says_so_before_its_first_step() {
    // Newmark on 1000 modes: 7.5 minutes without a word before; now about a minute, announced with
    // an estimate before the first step. The test reads the warning and stops the run.
    use std::io::{BufRead, BufReader};
    let mut child = Command::new(env!("CARGO_BIN_EXE_vbi"))
        .args(["simulate", "--method", "newmark", "--modes", "1000"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let lines: Vec<String> = BufReader::new(child.stderr.take().unwrap())
        .lines()
        .take(2)
        .map(|l| l.unwrap())
        .collect();
    child.kill().unwrap();
    child.wait().unwrap();
    let text = lines.join("\n");
    assert!(text.contains("resolves modes 4-1000 poorly"), "{text}");
    assert!(
        text.contains("dense 1001×1001") && text.contains(" s for 1338 steps"),
        "{text}"
    );
}
