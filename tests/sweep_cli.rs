//! `vbi sweep` from the command line: envelope CSV and plot, sharded = unsharded and 1 thread =
//! 2 threads byte for byte, resonance speeds of the HSLM on the 15 m bridge, bridge lists, and
//! the one-line errors of bad input.

mod cli_util;
use cli_util::fails_with_one_line;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn scratch(name: &str) -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn vbi(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_vbi"))
        .arg("sweep")
        .args(args)
        .output()
        .unwrap()
}

fn ok(out: Output) -> String {
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "failed: {err}");
    String::from_utf8(out.stdout).unwrap()
}

/// The sweep issue's bridge.
fn bridge15(dir: &Path) -> String {
    let p = dir.join("b15.json");
    std::fs::write(
        &p,
        r#"{"name": "L15", "L": 15, "m": 20000, "f1": 6, "zeta": 0.0135}"#,
    )
    .unwrap();
    p.to_str().unwrap().to_string()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn envelope_csv_plot_and_summary() {
    let d = scratch("sweep_envelope");
    let b = bridge15(&d);
    let (csv, svg) = (d.join("env.csv"), d.join("env.svg"));
    let text = ok(vbi(&[
        "--train",
        "hslm-a1,hslm-a4",
        "--speeds",
        "200:400:50",
        "--bridge-file",
        &b,
        "--out",
        s(&csv),
        "--plot",
        s(&svg),
        "--deck",
        "slab",
    ]));
    let csv = std::fs::read_to_string(&csv).unwrap();
    let mut lines = csv.lines();
    assert!(lines
        .next()
        .unwrap()
        .starts_with("bridge,train,v_kmh,w_max,a_max,daf,w_static"));
    assert_eq!(lines.count(), 2 * 5);
    assert!(csv.contains("\nL15,HSLM-A4,300,"), "{csv}");
    assert!(std::fs::metadata(&svg).unwrap().len() > 10_000);
    // The summary: the EN mode range (f3 = 54 Hz: 3 modes), the slab limit, one row per train.
    assert!(text.contains("3 mode(s) up to 54.0 Hz"), "{text}");
    assert!(text.contains("limit 5 m/s²"), "{text}");
    assert!(
        text.contains("HSLM-A1 ") && text.contains("HSLM-A4 "),
        "{text}"
    );
    assert!(text.contains("FAIL") || text.contains("pass"), "{text}");
}

#[test]
fn sharded_equals_unsharded_and_threads_do_not_matter() {
    let d = scratch("sweep_shards");
    let b = bridge15(&d);
    let args = [
        "--train",
        "hslm-a1..a3",
        "--speeds",
        "140:420:10",
        "--bridge-file",
        &b,
    ];
    let run = |extra: &[&str]| {
        let mut a: Vec<&str> = args.to_vec();
        a.extend_from_slice(extra);
        ok(vbi(&a))
    };
    let one = d.join("t1.csv");
    let two = d.join("t2.csv");
    run(&["--threads", "1", "--out", s(&one)]);
    run(&["--threads", "2", "--out", s(&two)]);
    let whole = std::fs::read(&one).unwrap();
    assert_eq!(whole, std::fs::read(&two).unwrap(), "1 thread != 2 threads");
    let shards: Vec<PathBuf> = (1..=3).map(|i| d.join(format!("s{i}.jsonl"))).collect();
    for (i, p) in shards.iter().enumerate() {
        let spec = format!("{}/3", i + 1);
        run(&["--shard", &spec, "--out", s(p), "--threads", "1"]);
    }
    // Shards on stdout are the same bytes.
    assert_eq!(
        run(&["--shard", "2/3"]).as_bytes(),
        std::fs::read(&shards[1]).unwrap()
    );
    let merged = d.join("merged.csv");
    let mut m = vec!["--merge"];
    m.extend(shards.iter().rev().map(|p| s(p)));
    m.extend(["--out", s(&merged)]);
    ok(vbi(&m));
    assert_eq!(
        std::fs::read(&merged).unwrap(),
        whole,
        "merged shards != unsharded"
    );
    // A missing shard, a repeated one, a shard of another sweep: one-line errors.
    fails_with_one_line(
        &vbi(&["--merge", s(&shards[0]), s(&shards[1])]),
        "all 3 shards",
    );
    fails_with_one_line(
        &vbi(&["--merge", s(&shards[0]), s(&shards[0]), s(&shards[2])]),
        "given twice",
    );
    let other = d.join("other.jsonl");
    ok(vbi(&[
        "--train",
        "hslm-a1",
        "--speeds",
        "300",
        "--bridge-file",
        &b,
        "--shard",
        "1/3",
        "--out",
        s(&other),
    ]));
    fails_with_one_line(
        &vbi(&["--merge", s(&other), s(&shards[1]), s(&shards[2])]),
        "different sweep",
    );
    fails_with_one_line(
        &vbi(&["--merge", s(&shards[0]), "--train", "hslm-a1"]),
        "--train",
    );
}

#[test]
fn hslm_peaks_fall_at_the_resonance_speeds() {
    // EN 1991-2: resonance at v = f1 D / i. On the 15 m bridge (f1 = 6 Hz) each HSLM train's
    // largest acceleration over 140..600 km/h is its i = 1 resonance, 3.6 f1 D km/h: within the
    // 2.5 km/h speed step for A1, A2, A3, A4, A6, A8, A9, A10. A finite train's peak sits a
    // little below f1 D (HSLM-A7: 516.3 km/h against 518.4 even with one mode, found with a
    // 0.1 km/h step), so A5 and A7 are held to 0.7 %. Inside 140..420 km/h the trains with
    // D >= 25 m peak at i = 2, again within the step.
    let d = scratch("sweep_resonance");
    let b = bridge15(&d);
    let csv = d.join("env.csv");
    ok(vbi(&[
        "--train",
        "hslm-a1..a10",
        "--speeds",
        "140:600:2.5",
        "--bridge-file",
        &b,
        "--out",
        s(&csv),
    ]));
    let text = std::fs::read_to_string(&csv).unwrap();
    let rows: Vec<Vec<String>> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect();
    let ns = 185;
    assert_eq!(rows.len(), 10 * ns);
    let peak_speed = |t: usize, v_max: f64| {
        let r = &rows[t * ns..(t + 1) * ns];
        assert_eq!(r[0][1], format!("HSLM-A{}", t + 1));
        r.iter()
            .map(|x| (x[2].parse::<f64>().unwrap(), x[4].parse::<f64>().unwrap()))
            .filter(|x| x.0 <= v_max)
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap()
            .0
    };
    for t in 0..10 {
        let big_d = 18.0 + t as f64;
        let res = 3.6 * 6.0 * big_d;
        let tol = if t == 4 || t == 6 { 0.007 * res } else { 2.5 };
        let v = peak_speed(t, 600.0);
        assert!(
            (v - res).abs() <= tol,
            "HSLM-A{}: peak at {v} km/h, resonance {res}",
            t + 1
        );
        if big_d >= 25.0 {
            let v = peak_speed(t, 420.0);
            assert!(
                (v - res / 2.0).abs() <= 2.5,
                "HSLM-A{}: i = 2 peak at {v}",
                t + 1
            );
        }
    }
}

#[test]
fn bridge_lists_in_json_and_csv() {
    let d = scratch("sweep_bridges");
    let json = d.join("br.json");
    std::fs::write(
        &json,
        r#"[{"name": "A", "L": 15, "m": 20000, "f1": 6, "zeta": 0.0135},
            {"name": "B", "L": 21, "m": 14000, "E": 3.4e10, "I": 0.9, "type": "prestressed-concrete", "delta_zeta": true}]"#,
    )
    .unwrap();
    let csvin = d.join("br.csv");
    std::fs::write(
        &csvin,
        "name,L,m,E,I,f1,zeta,type,delta_zeta\nA,15,20000,,,6,0.0135,,\nB,21,14000,3.4e10,0.9,,,prestressed-concrete,true\n",
    )
    .unwrap();
    let (o1, o2) = (d.join("j.csv"), d.join("c.csv"));
    let text = ok(vbi(&[
        "--train",
        "hslm-a1,hslm-a2",
        "--speeds",
        "300,350",
        "--bridges",
        s(&json),
        "--out",
        s(&o1),
    ]));
    ok(vbi(&[
        "--train",
        "hslm-a1,hslm-a2",
        "--speeds",
        "300,350",
        "--bridges",
        s(&csvin),
        "--out",
        s(&o2),
    ]));
    assert_eq!(std::fs::read(&o1).unwrap(), std::fs::read(&o2).unwrap());
    // One summary row per bridge × train.
    let rows = text
        .lines()
        .filter(|l| l.starts_with("A ") || l.starts_with("B "))
        .count();
    assert_eq!(rows, 4, "{text}");
    assert_eq!(std::fs::read_to_string(&o1).unwrap().lines().count(), 1 + 8);
}

#[test]
fn bad_input_gives_one_line_errors() {
    let d = scratch("sweep_bad");
    let b = bridge15(&d);
    let base = ["--train", "hslm-a1", "--bridge-file", b.as_str()];
    let with = |extra: &[&str]| {
        let mut a: Vec<&str> = base.to_vec();
        a.extend_from_slice(extra);
        vbi(&a)
    };
    fails_with_one_line(&with(&["--speeds", "420:140:2.5"]), "empty");
    fails_with_one_line(&with(&["--speeds", "-100:200:5"]), "--speeds");
    fails_with_one_line(&with(&["--speeds", "100:200:0"]), "--speeds");
    fails_with_one_line(
        &with(&["--speeds", "300", "--monitor", "16"]),
        "off the span",
    );
    fails_with_one_line(&with(&["--speeds", "300", "--monitor", "-1"]), "--monitor");
    fails_with_one_line(&with(&["--speeds", "300", "--monitor", "0"]), "supports");
    fails_with_one_line(&with(&["--speeds", "300", "--monitor", "1L"]), "supports");
    // A RailCar train is defined by its cars (--cars), not by --train's axle list.
    fails_with_one_line(
        &with(&["--speeds", "300", "--model", "railcar"]),
        "not an axle list",
    );
    fails_with_one_line(
        &with(&[
            "--speeds",
            "300",
            "--model",
            "sprung-axle",
            "--method",
            "exact",
        ]),
        "--method",
    );
    fails_with_one_line(
        &with(&["--speeds", "300", "--vehicle", "wheel"]),
        "--vehicle",
    );
    fails_with_one_line(&with(&["--speeds", "300", "--modes", "0"]), "--modes");
    fails_with_one_line(&with(&["--speeds", "300", "--a-limit", "0"]), "--a-limit");
    fails_with_one_line(&with(&["--speeds", "300", "--dt", "1e-4"]), "--dt");
    fails_with_one_line(&with(&["--speeds", "300", "--shard", "4/3"]), "--shard");
    fails_with_one_line(
        &with(&["--speeds", "300", "--out", "/nonexistent/dir/x.csv"]),
        "--out",
    );
    fails_with_one_line(
        &vbi(&["--train", "hslm-a11", "--speeds", "300"]),
        "hslm-a11",
    );
    fails_with_one_line(
        &vbi(&["--train", "hslm-a1", "--bridge-file", &b]),
        "--speeds",
    );
    let empty = d.join("empty.json");
    std::fs::write(&empty, r#"{"name": "E", "d": [], "P": []}"#).unwrap();
    fails_with_one_line(&vbi(&["--train", s(&empty), "--speeds", "300"]), "no axles");
    let unsorted = d.join("unsorted.json");
    std::fs::write(
        &unsorted,
        r#"{"name": "U", "d": [0, 5, 2], "P": [1e5, 1e5, 1e5]}"#,
    )
    .unwrap();
    fails_with_one_line(
        &vbi(&["--train", s(&unsorted), "--speeds", "300"]),
        "U.d[2]",
    );
    let z = d.join("z.json");
    std::fs::write(&z, r#"{"L": 15, "m": 20000, "f1": 6, "zeta": 1.0}"#).unwrap();
    fails_with_one_line(
        &vbi(&[
            "--train",
            "hslm-a1",
            "--speeds",
            "300",
            "--bridge-file",
            s(&z),
        ]),
        "zeta",
    );
    fails_with_one_line(
        &vbi(&["--train", "nofile.json", "--speeds", "300"]),
        "nofile.json",
    );
    // A crawl that would need more than the sample bound is refused before it starts.
    fails_with_one_line(&with(&["--speeds", "0.001"]), "samples");
}

#[test]
fn bench_sweep_reports_the_ratio_and_the_accuracy() {
    // Not a timing test: it only checks that the benchmark runs and says what it measured.
    let out = Command::new(env!("CARGO_BIN_EXE_vbi"))
        .args(["bench", "sweep", "--repeats", "1"])
        .output()
        .unwrap();
    let text = ok(out);
    assert!(text.contains("1130 passages"), "{text}");
    assert!(text.contains("ratio to the 0.2 s target"), "{text}");
    assert!(text.contains("(target <= 1e-3: met)"), "{text}");
}
