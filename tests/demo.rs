//! `vbi demo` end to end: it must run, print the table and write the seed's figures, readable
//! ones (legend, caption with the sign convention, no "-0" tick, small files), for any step.

use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// Runs `vbi` with `args`, killing it if it has not finished after `limit` (a guard against a
/// hang, far above the normal run time; not a speed check).
fn run_guarded(args: &[&str], limit: Duration) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_vbi"))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > limit {
            let _ = child.kill();
            panic!("vbi {args:?} still running after {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().unwrap()
}

/// The text contents of an SVG file (plotters writes each on its own line).
fn svg_texts(svg: &str) -> Vec<String> {
    let lines: Vec<&str> = svg.lines().collect();
    lines
        .windows(2)
        .filter(|w| w[0].starts_with("<text"))
        .map(|w| w[1].trim().to_string())
        .collect()
}

/// What every figure must have: curves, the legend once per label, the sign convention, no
/// "-0" tick, and a size that shows the paths were decimated.
fn check_figure(path: &Path, labels: &[&str]) {
    let svg = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let name = path.display();
    assert!(svg.contains("<polyline"), "{name} has no curves");
    assert!(svg.len() < 300_000, "{name}: {} bytes", svg.len());
    let texts = svg_texts(&svg);
    assert!(
        texts.iter().any(|t| t.contains("positive downward")),
        "{name}: no sign convention in {texts:?}"
    );
    for t in &texts {
        let minus_zero = t
            .strip_prefix('-')
            .is_some_and(|r| r.chars().all(|c| c == '0' || c == '.'));
        assert!(!minus_zero, "{name}: tick label {t}");
    }
    for l in labels {
        let n = texts.iter().filter(|t| t == l).count();
        assert_eq!(
            n, 1,
            "{name}: legend entry {l} appears {n} times in {texts:?}"
        );
    }
}

#[test]
fn demo_writes_table_and_figures() {
    let dir = tempfile::tempdir().unwrap();
    let out = run_guarded(
        &["demo", "--out-dir", dir.path().to_str().unwrap()],
        Duration::from_secs(600),
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for speed in ["5", "60", "160"] {
        assert!(
            stdout
                .lines()
                .any(|l| l.trim_start().starts_with(speed) && l.contains("RK45 oscillator")),
            "{stdout}"
        );
        assert!(
            stdout
                .lines()
                .any(|l| l.trim_start().starts_with(speed) && l.contains("FE60 Newmark oscillator")),
            "{stdout}"
        );
    }
    // The co-simulation rows: their last column is the error against the monolithic RK45 solution.
    let err_of = |speed: &str, label: &str| -> f64 {
        let line = stdout
            .lines()
            .find(|l| l.trim_start().starts_with(speed) && l.contains(label))
            .unwrap_or_else(|| panic!("no `{label}` row at {speed} km/h:\n{stdout}"));
        line.split_whitespace().last().unwrap().parse().unwrap()
    };
    for speed in ["5", "60", "160"] {
        let naive = err_of(speed, "co-sim jacobi p=0 H=2ms");
        let best = err_of(speed, "co-sim gauss-seidel p=2 H=2ms");
        assert!(
            naive < 1e-2 && best < 1e-4 && best < naive / 10.0,
            "{speed}: {naive} {best}"
        );
    }
    assert!(dir.path().join("fmu/Bridge.fmu").is_file());
    assert!(dir.path().join("table.txt").is_file());
    let labels = [
        "RK45 oscillator",
        "Newmark oscillator",
        "FE60 Newmark oscillator",
        "RK45 moving force",
        "FE60 Newmark moving force",
        "co-sim jacobi p=0 H=2ms",
        "co-sim gauss-seidel p=2 H=2ms",
    ];
    for f in [
        "fig6_5kmh.svg",
        "fig7_60kmh.svg",
        "fig8_60kmh_zoom.svg",
        "fig9_160kmh.svg",
        "fig10_160kmh_zoom.svg",
    ] {
        check_figure(&dir.path().join(f), &labels);
    }
    for f in ["fig6_5kmh.svg", "fig7_60kmh.svg", "fig9_160kmh.svg"] {
        let svg = std::fs::read_to_string(dir.path().join(f)).unwrap();
        assert!(svg.contains("moving RMS of Δw"), "{f}: no difference panel");
    }
}

/// `vbi demo --dt 1` (also 0.7, 0.9) hung in the plotting library's tick search (Fig. 10's zoom
/// window fell between two samples: an infinite y range). Now it writes every figure.
#[test]
fn demo_with_coarse_steps_finishes_with_every_figure() {
    for dt in ["1", "0.7", "0.9"] {
        let dir = tempfile::tempdir().unwrap();
        let out = run_guarded(
            &[
                "demo",
                "--dt",
                dt,
                "--out-dir",
                dir.path().to_str().unwrap(),
            ],
            Duration::from_secs(120),
        );
        assert!(
            out.status.success(),
            "--dt {dt}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(
            stderr.contains("warning: --dt"),
            "--dt {dt}: no warning: {stderr}"
        );
        for f in [
            "fig6_5kmh.svg",
            "fig8_60kmh_zoom.svg",
            "fig10_160kmh_zoom.svg",
        ] {
            check_figure(&dir.path().join(f), &["RK45 oscillator"]);
        }
    }
}

/// A step so small that the demo's 21 solutions would not fit in memory, a non-physical step,
/// and more modes than its RK45 reference can take in a minute are refused up front.
#[test]
fn demo_refuses_a_step_or_modes_it_cannot_do() {
    for (flag, value, code) in [
        ("--dt", "1e-7", 1),
        ("--dt", "-1", 1),
        ("--dt", "nan", 1),
        ("--modes", "51", 1),
        ("--modes", "0", 1),
        ("--modes", "-1", 2),
    ] {
        let dir = tempfile::tempdir().unwrap();
        let out = run_guarded(
            &[
                "demo",
                flag,
                value,
                "--out-dir",
                dir.path().to_str().unwrap(),
            ],
            Duration::from_secs(60),
        );
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(code), "{flag} {value}: {stderr}");
        assert_eq!(stderr.lines().count(), 1, "{stderr}");
        assert!(stderr.contains(flag), "{stderr}");
        assert!(
            !dir.path().join("fmu").exists(),
            "work started before the check"
        );
    }
}

/// `simulate --plot` names the bridge model it ran (the FE bridge was labelled "1 mode(s)") and
/// the method; `cosim --plot` draws the co-simulation, the reference and their difference.
#[test]
fn simulate_and_cosim_figures_say_what_they_show() {
    let dir = tempfile::tempdir().unwrap();
    let sim = dir.path().join("sim.svg");
    let out = run_guarded(
        &[
            "simulate",
            "--bridge",
            "fe",
            "--method",
            "newmark",
            "--plot",
            sim.to_str().unwrap(),
        ],
        Duration::from_secs(300),
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    check_figure(&sim, &["Newmark-β, dt = 0.002 s"]);
    let texts = svg_texts(&std::fs::read_to_string(&sim).unwrap());
    assert!(
        texts
            .iter()
            .any(|t| t == "160 km/h, FE beam, 60 elements, sprung mass"),
        "{texts:?}"
    );
    assert!(!texts.iter().any(|t| t.contains("mode(s)")), "{texts:?}");

    let co = dir.path().join("cosim.svg");
    let out = run_guarded(
        &[
            "cosim",
            "--extrapolation",
            "1",
            "--plot",
            co.to_str().unwrap(),
        ],
        Duration::from_secs(300),
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    check_figure(
        &co,
        &[
            "monolithic RK45 (reference)",
            "co-simulation, jacobi, p = 1, H = 1 ms",
        ],
    );
    let svg = std::fs::read_to_string(&co).unwrap();
    assert!(
        svg.contains("co-simulation minus reference"),
        "no difference panel"
    );
}

/// The step-size study's log–log plot with an infinite relative error (a run whose reference
/// peak is 0) used to hand the plotting library an infinite axis range; it must still finish.
#[test]
fn the_step_size_plot_ignores_infinite_errors() {
    use vbi_cosim::cosim::Comparison;
    use vbi_cosim::master::Algorithm;
    use vbi_cosim::study::{write_svg, StudyRow};
    let row = |h: f64, err: f64, peak: f64| StudyRow {
        algorithm: Algorithm::Jacobi,
        extrapolation: 0,
        h,
        all: Comparison {
            err_w_mid: err,
            peak_w_mid: peak,
            err_u: f64::NAN,
            peak_u: 0.0,
            ..Comparison::default()
        },
        on_span: Comparison::default(),
        order: None,
        order_on_span: None,
        coupling: Default::default(),
        adaptive: None,
        cost: Default::default(),
        failure: None,
        lift_offs: None,
    };
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("step_size.svg");
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let rows = [
            row(0.002, 1e-5, 1e-2),
            row(0.001, 5e-6, 1e-2),
            row(0.0005, 1e-6, 0.0),
        ];
        tx.send(write_svg(&rows, &path).map(|_| path)).unwrap();
    });
    let done = rx
        .recv_timeout(Duration::from_secs(120))
        .expect("the step-size plot is still being drawn after 120 s");
    let path = done.unwrap();
    assert!(std::fs::read_to_string(path).unwrap().contains("<svg"));
}

/// A figure that cannot be written is refused before the run, naming --plot (the whole job
/// used to run first, then fail with "backend error").
#[test]
fn an_unwritable_plot_is_refused_before_the_work() {
    for cmd in ["simulate", "cosim"] {
        for path in ["/proc/x.svg", "/nonexistent/dir/x.svg"] {
            let out = run_guarded(&[cmd, "--plot", path], Duration::from_secs(60));
            let stderr = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(1), "{cmd} {path}: {stderr}");
            assert_eq!(stderr.lines().count(), 1, "{stderr}");
            assert!(
                stderr.contains("--plot") && stderr.contains(path),
                "{stderr}"
            );
            assert!(
                out.stdout.is_empty(),
                "{cmd} ran: {}",
                String::from_utf8_lossy(&out.stdout)
            );
        }
    }
}
