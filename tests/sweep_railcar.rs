//! `vbi sweep --model railcar`: the sweep of RailCar trains through its public API and the
//! command line: DAF -> 1 at a crawl, 1 thread = 2 threads and shards = whole byte for byte, the
//! plan's new fields survive the JSON Lines round trip, and bad input is a one-line error.

use std::process::{Command, Output};

use vbi_cosim::sweep::railcar::{bench_plan, RailCarSolver};
use vbi_cosim::sweep::{output, run, run_all, PassageSolver, Shard, SweepOutcome, SweepPlan};

/// The bench's plan (L15, railcar-x8) on a few speeds, at a coarse step to keep the test short.
fn plan(cars: usize, speeds: &[f64]) -> SweepPlan {
    let mut p = bench_plan(24.0).unwrap();
    let spec = p.railcar.clone().unwrap();
    p.trains = vec![spec.train_case(cars).unwrap()];
    p.speeds_kmh = speeds.to_vec();
    p
}

fn vbi(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_vbi"))
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn one_car_at_a_crawl_gives_the_static_deflection() {
    // 5 km/h: DAF = w_max / (static max of the four wheel loads on the same modes) -> 1.
    // Measured: 1.00025 (the car's own bounce on entry at the default step).
    let mut p = bench_plan(96.0).unwrap();
    p.trains = vec![p.railcar.clone().unwrap().train_case(1).unwrap()];
    p.speeds_kmh = vec![5.0];
    let o = run_all(&p, 1, &|| {}).unwrap();
    let daf = o.records[0].daf;
    println!("crawl DAF {daf}");
    assert!((daf - 1.0).abs() < 2e-3, "DAF {daf}");
    // The static maximum is the train's (4 wheel loads of 9.81 (34500/4 + 3500/2 + 2200) N).
    let p_k = 9.81 * (34_500.0 / 4.0 + 3500.0 / 2.0 + 2200.0);
    assert!((p.trains[0].p[0] - p_k).abs() < 1e-9 * p_k);
}

#[test]
fn threads_and_shards_give_the_same_envelope_byte_for_byte() {
    let p = plan(2, &[160.0, 250.0, 330.0, 400.0]);
    let one = run_all(&p, 1, &|| {}).unwrap();
    let two = run_all(&p, 2, &|| {}).unwrap();
    assert_eq!(output::csv_text(&one), output::csv_text(&two));
    // Two shards through their JSON Lines text, merged = the whole sweep.
    let dir = std::env::temp_dir().join(format!("vbi-railsweep-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut files = Vec::new();
    for i in 1..=2 {
        let s = Shard { index: i, count: 2 };
        let records = run(&p, s, &|| {}).unwrap();
        let path = dir.join(format!("s{i}.jsonl"));
        std::fs::write(&path, output::shard_text(&p, s, &records).unwrap()).unwrap();
        files.push(path);
    }
    let merged: SweepOutcome = output::merge(&files).unwrap();
    assert_eq!(
        merged.plan, p,
        "the plan (with its railcar block) survives the round trip"
    );
    assert_eq!(output::csv_text(&merged), output::csv_text(&one));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_train_of_railcars_interacts_and_counts_its_cars() {
    // Against the moving force of the same wheel loads the cars change the peaks (their
    // suspension), and the passage record counts steps over the whole passage + 1 s.
    let p = plan(3, &[270.0]);
    let s = RailCarSolver::new(&p).unwrap();
    let r = s.passage(0, 0, 75.0).unwrap();
    let t_end = (2.0 * 25.0 + 20.0 + 15.0) / 75.0 + 1.0;
    assert!(r.peaks.t_end >= t_end && r.peaks.t_end < t_end + 1e-3);
    let mut mf = p.clone();
    mf.model = vbi_cosim::sweep::Model::MovingForce;
    mf.method = vbi_cosim::sweep::Method::Exact {
        samples_per_period: 6.0,
    };
    let forces = vbi_cosim::sweep::MovingForceSolver::new(&mf).unwrap();
    let mut w = vbi_cosim::physics::PassageWork::default();
    let f = forces.peaks(0, 0, 75.0, &mut w).unwrap();
    let dw = (r.peaks.w_max / f.w_max - 1.0).abs();
    println!("railcar vs moving force at 270 km/h: w {dw:.3}");
    assert!(dw > 1e-3 && dw < 0.5, "{dw}");
}

#[test]
fn the_command_line_sweeps_railcars_and_refuses_the_meaningless() {
    let out = vbi(&[
        "sweep", "--model", "railcar", "--cars", "1,2", "--speeds", "200,300", "--dt", "2e-4",
    ]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        text.contains("railcar-x1") && text.contains("railcar-x2"),
        "{text}"
    );
    for (args, flag) in [
        (vec!["--model", "railcar", "--train", "hslm-a1"], "--train"),
        (vec!["--cars", "3", "--train", "hslm-a1"], "--cars"),
        (
            vec!["--car-length", "26", "--train", "hslm-a1"],
            "--car-length",
        ),
        (vec!["--model", "railcar", "--cars", "0"], "--cars"),
        (vec!["--model", "railcar", "--cars", "65"], "--cars"),
        (vec!["--model", "railcar", "--cars", "2,x"], "--cars"),
        (vec!["--model", "railcar", "--cars", "2,2"], "--cars"),
        (
            vec!["--model", "railcar", "--cars", "2", "--car-length", "10"],
            "--car-length",
        ),
        (
            vec!["--model", "railcar", "--cars", "2", "--car-length", "-1"],
            "--car-length",
        ),
        (vec!["--model", "railcar", "--method", "exact"], "--method"),
        (vec!["--model", "railcar", "--method", "rk45"], "--method"),
        (vec!["--model", "railcar", "--rtol", "1e-6"], "--rtol"),
        (vec!["--model", "railcar", "--dt", "0"], "--dt"),
        (vec!["--model", "railcar", "--dt", "nan"], "--dt"),
        (
            vec!["--model", "railcar", "--vehicle", "wheel"],
            "--vehicle",
        ),
    ] {
        let mut all = vec!["sweep", "--speeds", "200"];
        all.extend(args.iter());
        let out = vbi(&all);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?} succeeded");
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
        assert!(err.contains(&format!("`{flag}`")), "{args:?}: {err}");
    }
}
