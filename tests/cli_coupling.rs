//! The coupling schemes from the command line: `vbi cosim --coupling … --adaptive` and its
//! summary against the monolithic solution, the flags refused where they do not apply, a
//! non-convergent configuration reported as an error, and `vbi study step-size` over schemes
//! with its Pareto plot.

mod cfmu;
mod cli_util;
use cli_util::{fails_with_one_line, ok};

use std::path::PathBuf;
use std::process::{Command, Output};
use std::sync::OnceLock;

fn fmus() -> &'static PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let d = cfmu::scratch("cli_coupling_fmus");
        vbi_cosim::fmu_build::build_fmus(&d).unwrap();
        d
    })
}

fn vbi(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_vbi"))
        .args(args)
        .arg("--fmu-dir")
        .arg(fmus())
        .output()
        .unwrap()
}

/// The number after `key` in `text` (e.g. `true error 3.4e-5`).
fn number_after(text: &str, key: &str) -> f64 {
    let at = text
        .find(key)
        .unwrap_or_else(|| panic!("`{key}` not in {text}"));
    let rest = text[at + key.len()..].trim_start();
    let end = rest
        .find(|c: char| !(c.is_ascii_digit() || "+-.e".contains(c)))
        .unwrap_or(rest.len());
    rest[..end]
        .parse()
        .unwrap_or_else(|_| panic!("no number after `{key}`: {rest}"))
}

#[test]
fn each_scheme_prints_its_summary_and_its_error_against_the_monolithic_solution() {
    // The seed case at H = 2 ms, linear interpolation: every converged scheme has the same
    // error (the fixed point of the same interpolation), far below the explicit one's.
    let mut errors = Vec::new();
    for scheme in ["explicit", "iterative", "iqn-ils", "jacobian"] {
        let out = ok(&vbi(&[
            "cosim",
            "--macro-step",
            "0.002",
            "--extrapolation",
            "1",
            "--coupling",
            scheme,
        ]));
        assert!(out.contains(&format!("coupling: {scheme}")), "{out}");
        assert!(out.contains("iterations per step: mean"), "{out}");
        assert!(out.contains("energy residual"), "{out}");
        assert!(out.contains("peak contact force"), "{out}");
        let e = number_after(&out, "true error");
        let est = number_after(&out, "estimated error");
        assert!(e.is_finite() && est > 0.0, "{out}");
        errors.push(e);
        if scheme == "iqn-ils" {
            assert!(
                number_after(&out, "iterations per step: mean") <= 3.0,
                "{out}"
            );
        }
    }
    assert!(errors[0] > 3.0 * errors[1], "{errors:?}");
    for e in &errors[2..] {
        assert!((e / errors[1] - 1.0).abs() < 0.05, "{errors:?}");
    }
}

/// The count after `key` (`fmi2DoStep 3356`, `directional derivatives 6`), 0 when absent.
fn count_after(text: &str, key: &str) -> f64 {
    match text.contains(key) {
        true => number_after(text, key),
        false => 0.0,
    }
}

/// The relative difference (%) of the peak on the line starting with `peak {what}`.
fn peak_pct(text: &str, what: &str) -> f64 {
    let line = (text.lines())
        .find(|l| l.trim_start().starts_with(&format!("peak {what}")))
        .unwrap_or_else(|| panic!("no `peak {what}` in {text}"));
    number_after(line, "monolithic (")
}

#[test]
fn the_jacobian_scheme_on_the_wheel_costs_at_most_twice_the_explicit_step() {
    // Issue 14's target at H = 2 ms, 160 km/h: within 0.5 % of the monolithic peaks of w_mid
    // and F, and fmi2DoStep + directional-derivative calls at most twice the explicit run's.
    // Gauss–Seidel is the default and the cheaper; Jacobi is accepted too.
    let run = |extra: &[&str]| {
        let base = ["cosim", "--vehicle", "wheel", "--macro-step", "0.002"];
        ok(&vbi(&[&base[..], extra].concat()))
    };
    let explicit = count_after(&run(&[]), "fmi2DoStep");
    let mut evaluations = Vec::new();
    for (extra, alg) in [
        (&[][..], "gauss-seidel"),
        (&["--algorithm", "gauss-seidel"][..], "gauss-seidel"),
        (&["--algorithm", "jacobi"][..], "jacobi"),
    ] {
        let out = run(&[&["--coupling", "jacobian"][..], extra].concat());
        let what = format!("{extra:?}: {out}");
        assert!(out.contains(&format!(", {alg}, H = ")), "{what}");
        assert!(peak_pct(&out, "w_mid").abs() < 0.5, "{what}");
        assert!(peak_pct(&out, "contact force").abs() < 0.5, "{what}");
        let cost = count_after(&out, "fmi2DoStep") + count_after(&out, "directional derivatives");
        evaluations.push(number_after(&out, "iterations per step: mean"));
        if alg == "gauss-seidel" {
            assert!(
                cost <= 2.0 * explicit,
                "cost {cost} vs explicit {explicit}: {what}"
            );
        }
    }
    assert_eq!(evaluations[0], evaluations[1]);
    assert!(evaluations[0] < evaluations[2], "{evaluations:?}");
}

#[test]
fn the_adaptive_step_reaches_its_tolerance() {
    let out = ok(&vbi(&[
        "cosim",
        "--macro-step",
        "0.002",
        "--extrapolation",
        "2",
        "--coupling",
        "iqn-ils",
        "--adaptive",
        "--tol",
        "1e-4",
    ]));
    assert!(out.contains("rejected)"), "{out}");
    let e = number_after(&out, "true error");
    assert!(e < 3e-4, "true error {e} for --tol 1e-4: {out}");
}

#[test]
fn coupling_flags_that_do_not_apply_and_bad_values_are_one_line_errors() {
    let cases: [(&[&str], &str); 6] = [
        (&["--max-iter", "5"], "--max-iter"),
        (&["--coupling", "iqn-ils", "--omega", "0.5"], "--omega"),
        (&["--coupling", "iterative", "--reuse", "4"], "--reuse"),
        (&["--coupling", "iqn-ils", "--tol", "0"], "--tol"),
        (&["--min-step", "1e-5"], "--min-step"),
        (&["--coupling", "jacobian", "--nepce"], "--nepce"),
    ];
    for (args, flag) in cases {
        let mut a = vec!["cosim"];
        a.extend_from_slice(args);
        fails_with_one_line(&vbi(&a), flag);
    }
}

#[test]
fn a_coupling_that_cannot_converge_is_an_error_not_a_result() {
    // A tolerance below round-off with one evaluation per step.
    let out = vbi(&[
        "cosim",
        "--coupling",
        "iqn-ils",
        "--tol",
        "1e-17",
        "--max-iter",
        "1",
    ]);
    fails_with_one_line(&out, "did not converge");
    // The Jacobian scheme (Gauss–Seidel, its default) with at most 2 evaluations.
    let out = vbi(&[
        "cosim",
        "--coupling",
        "jacobian",
        "--tol",
        "1e-17",
        "--max-iter",
        "2",
    ]);
    fails_with_one_line(&out, "jacobian coupling did not converge in 2 iteration");
}

#[test]
fn the_study_covers_the_schemes_and_draws_the_pareto_plot() {
    let dir = cfmu::scratch("cli_coupling_study");
    let out = ok(&vbi(&[
        "study",
        "step-size",
        "--steps",
        "0.004,0.002",
        "--algorithms",
        "jacobi",
        "--extrapolations",
        "1",
        "--adaptive-tols",
        "1e-4",
        "--out-dir",
        dir.to_str().unwrap(),
    ]));
    for label in [
        "jacobi p=1",
        "iterative jacobi p=1",
        "iqn-ils jacobi p=1",
        "jacobian jacobi p=1",
        "adaptive 1e-4 iqn-ils jacobi p=1",
        "largest stable H per scheme",
        "Pareto front, error vs FMU calls",
    ] {
        assert!(out.contains(label), "`{label}` not in {out}");
    }
    let svg = std::fs::read_to_string(dir.join("step_size_pareto.svg")).unwrap();
    assert!(svg.contains("<svg") && svg.contains("Pareto front") && svg.contains("FMU calls"));
    let csv = std::fs::read_to_string(dir.join("step_size.csv")).unwrap();
    // Header, 4 schemes x 2 steps, 4 adaptive runs.
    assert_eq!(csv.lines().count(), 1 + 8 + 4, "{csv}");
    assert!(csv.lines().next().unwrap().contains("fmi_calls"));
}

/// The study's header names the vehicle as `vbi cosim` does: the wheel vehicle is the wheel,
/// not the oscillator it is built on.
#[test]
fn the_study_header_names_the_wheel() {
    let dir = cfmu::scratch("cli_coupling_study_wheel");
    let out = ok(&vbi(&[
        "study",
        "step-size",
        "--vehicle",
        "wheel",
        "--t-end",
        "0.3",
        "--steps",
        "0.002",
        "--algorithms",
        "gauss-seidel",
        "--extrapolations",
        "2",
        "--couplings",
        "explicit",
        "--out-dir",
        dir.to_str().unwrap(),
    ]));
    let first = out.lines().next().unwrap_or_default();
    assert!(
        first.starts_with(
            "vbi study step-size: wheel (m_w = 2200 kg, k_h = 2.29e9 N/m) at 160 km/h"
        ),
        "{first}"
    );
}

/// The explicit default on the wheel (Jacobi, hold, H = 1 ms: beyond the 162 Hz contact mode's
/// limit, 28 % off) is not an answer: `vbi cosim` says so and names the implicit coupling; the
/// same vehicle with IQN-ILS at 2 ms (0.03 % off) and the seed's default draw no such warning.
#[test]
fn an_explicit_result_far_from_the_monolithic_one_is_warned_about() {
    let warned = |args: &[&str]| {
        let out = vbi(args);
        ok(&out);
        String::from_utf8_lossy(&out.stderr).contains("off the monolithic solution")
    };
    let explicit = vbi(&["cosim", "--vehicle", "wheel", "--t-end", "0.6"]);
    ok(&explicit);
    let err = String::from_utf8_lossy(&explicit.stderr);
    assert!(
        err.contains("off the monolithic solution") && err.contains("--coupling jacobian"),
        "{err}"
    );
    let iqn = [
        "cosim",
        "--vehicle",
        "wheel",
        "--t-end",
        "0.6",
        "--coupling",
        "iqn-ils",
    ];
    assert!(!warned(&[&iqn[..], &["--macro-step", "0.002"]].concat()));
    assert!(!warned(&["cosim", "--t-end", "0.6"]));
}
