//! `vbi bench` as a command: sub-command or none (the co-simulation benchmark), bad input refused
//! before any timing with a one-line error and a non-zero exit. The figures themselves are not
//! checked (a benchmark prints ratios; no test depends on timing).

use std::process::{Command, Output};

/// Runs `vbi bench ARGS` in an empty folder (so no `.venv/bin/python` is found there).
fn bench(args: &[&str]) -> Output {
    let cwd = tempfile::tempdir().unwrap();
    Command::new(env!("CARGO_BIN_EXE_vbi"))
        .arg("bench")
        .args(args)
        .current_dir(cwd.path())
        .output()
        .unwrap()
}

fn one_line_error(out: &Output, code: i32, field: &str) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(code), "{stderr}");
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(stderr.contains(field), "{stderr}");
    assert!(
        out.stdout.is_empty(),
        "work was done: {}",
        String::from_utf8_lossy(&out.stdout)
    );
}

#[test]
fn bench_refuses_zero_repeats() {
    one_line_error(&bench(&["--repeats", "0"]), 2, "--repeats");
    one_line_error(&bench(&["cosim", "--repeats", "0"]), 2, "--repeats");
    one_line_error(&bench(&["--repeats", "10001"]), 2, "--repeats");
}

#[test]
fn bench_refuses_a_python_it_cannot_run() {
    one_line_error(
        &bench(&["--python", "/nonexistent", "--repeats", "1"]),
        1,
        "--python",
    );
    one_line_error(
        &bench(&["cosim", "--python", "/bin/false", "--repeats", "1"]),
        1,
        "fmpy",
    );
}

#[test]
fn bench_and_bench_cosim_are_the_same_benchmark() {
    for args in [
        &["--repeats", "1", "--t-end", "0.05"][..],
        &["cosim", "--repeats", "1", "--t-end", "0.05"][..],
    ] {
        let out = bench(args);
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        for line in [
            "vbi bench: oscillator at 160 km/h",
            "Rust master through the C ABI",
            "monolithic RK4, same step",
            "ratio co-simulation / RK4",
            "fmpy masters: skipped",
        ] {
            assert!(stdout.contains(line), "{args:?}: no `{line}` in\n{stdout}");
        }
    }
}
