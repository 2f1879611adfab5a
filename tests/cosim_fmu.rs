//! Co-simulation of the project's Bridge and Vehicle FMUs (through the C ABI) against the monolithic
//! RK45 solution: convergence as H -> 0, the observed orders 1, 2, 3 for extrapolation 0, 1, 2
//! (Jacobi and Gauss–Seidel), and a third-party vehicle FMU (hand-written C, own RK4) in place of
//! ours.

mod cfmu;

use std::path::PathBuf;
use std::sync::OnceLock;

use vbi_cosim::cosim::{macro_grid, reference, run_system, Comparison, CosimResult};
use vbi_cosim::master::system::SystemSpec;
use vbi_cosim::master::{Algorithm, MasterOptions};
use vbi_cosim::scenario::Scenario;
use vbi_cosim::simulate::VehicleKind;

fn fmus() -> &'static PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let d = cfmu::scratch("cosim_fmu_fmus");
        vbi_cosim::fmu_build::build_fmus(&d).unwrap();
        d
    })
}

fn cosim(spec: &SystemSpec, sc: &Scenario, alg: Algorithm, p: usize, h: f64) -> CosimResult {
    let grid = macro_grid(sc, h, None).unwrap();
    let opts = MasterOptions {
        algorithm: alg,
        extrapolation: p,
        ..Default::default()
    };
    run_system(spec, grid, &opts).unwrap()
}

/// Relative errors (whole run, vehicle on the span) against the monolithic RK45 solution.
fn errors(sc: &Scenario, alg: Algorithm, p: usize, h: f64) -> (f64, f64) {
    let spec = vbi_cosim::systems::bridge_vehicle(sc, VehicleKind::Oscillator, fmus(), None);
    let res = cosim(&spec, sc, alg, p, h);
    let r = reference(sc, VehicleKind::Oscillator, &res.grid).unwrap();
    let on = (0.0, sc.exit_time().unwrap());
    (
        Comparison::of(&res, &r, None).rel(),
        Comparison::of(&res, &r, Some(on)).rel(),
    )
}

#[test]
fn cosimulation_converges_to_the_monolithic_solution_as_h_goes_to_zero() {
    let sc = Scenario::default();
    for alg in [Algorithm::Jacobi, Algorithm::GaussSeidel] {
        let e: Vec<f64> = [0.004, 0.001, 0.00025]
            .iter()
            .map(|&h| errors(&sc, alg, 0, h).0)
            .collect();
        assert!(e[0] > e[1] && e[1] > e[2], "{alg:?}: {e:?}");
        assert!(
            e[2] < 2e-3,
            "{alg:?}: relative error {} at H = 0.25 ms",
            e[2]
        );
    }
}

#[test]
fn observed_orders_are_1_2_3_for_extrapolation_0_1_2() {
    let sc = Scenario::default();
    let hs = [0.004, 0.002, 0.001];
    for alg in [Algorithm::Jacobi, Algorithm::GaussSeidel] {
        for p in 0..=2 {
            let e: Vec<(f64, f64)> = hs.iter().map(|&h| errors(&sc, alg, p, h)).collect();
            for w in e.windows(2) {
                for (what, a, b) in [
                    ("whole run", w[0].0, w[1].0),
                    ("on the span", w[0].1, w[1].1),
                ] {
                    let q = (a / b).log2();
                    assert!(
                        (q - (p as f64 + 1.0)).abs() < 0.15,
                        "{alg:?} p = {p} ({what}): errors {e:?}, observed order {q}"
                    );
                }
            }
        }
    }
}

/// Without the restart at the exit time the kink in the contact velocity limits the error after
/// the vehicle has left the span (free vibration); on the span the order is unaffected.
#[test]
fn the_exit_kink_spoils_the_order_without_a_restart() {
    let sc = Scenario::default();
    let run = |h: f64| {
        let mut spec =
            vbi_cosim::systems::bridge_vehicle(&sc, VehicleKind::Oscillator, fmus(), None);
        spec.restart_times.clear();
        let res = cosim(&spec, &sc, Algorithm::Jacobi, 2, h);
        let r = reference(&sc, VehicleKind::Oscillator, &res.grid).unwrap();
        Comparison::of(&res, &r, None).rel()
    };
    let (a, b) = (run(0.002), run(0.001));
    assert!((a / b).log2() < 2.0, "{a} {b}");
    assert!(b > 10.0 * errors(&sc, Algorithm::Jacobi, 2, 0.001).0);
}

#[test]
fn a_third_party_vehicle_fmu_gives_our_answer_within_its_integration_error() {
    let dir = cfmu::scratch("cosim_third_party");
    let sm = cfmu::sprung_mass_fmu(&dir, &[]);
    let sc = Scenario {
        speed_kmh: 60.0,
        ..Default::default()
    };
    let ours = vbi_cosim::systems::bridge_vehicle(&sc, VehicleKind::Oscillator, fmus(), None);
    let theirs = |h_int: f64| {
        let mut s =
            vbi_cosim::systems::bridge_vehicle(&sc, VehicleKind::Oscillator, fmus(), Some(&sm));
        s.components[1].parameters.insert("h_int".into(), h_int);
        s
    };
    for (alg, p) in [(Algorithm::Jacobi, 2), (Algorithm::GaussSeidel, 1)] {
        let a = cosim(&ours, &sc, alg, p, 0.002);
        let r = reference(&sc, VehicleKind::Oscillator, &a.grid).unwrap();
        let coupling = Comparison::of(&a, &r, None);
        let diff = |h_int: f64| {
            let b = cosim(&theirs(h_int), &sc, alg, p, 0.002);
            assert_eq!(b.columns, a.columns);
            let mut d = 0.0f64;
            for col in ["w_mid", "u"] {
                let (x, y) = (a.column(col).unwrap(), b.column(col).unwrap());
                let peak = x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                for (x, y) in x.iter().zip(&y) {
                    d = d.max((x - y).abs() / peak);
                }
            }
            d
        };
        let (d_fine, d_coarse, d_coarser) = (diff(1e-4), diff(1e-3), diff(2e-3));
        // RK4 with h_int = 0.1 ms is exact to ~1e-10 here, far below the coupling error.
        assert!(d_fine < 1e-8, "{alg:?}: {d_fine}");
        assert!(
            d_fine < 1e-3 * coupling.rel(),
            "{alg:?}: {d_fine} vs {}",
            coupling.rel()
        );
        // The difference is the C FMU's own RK4 error: fourth order in its internal step.
        let q = (d_coarser / d_coarse).log2();
        assert!(
            (q - 4.0).abs() < 0.5,
            "{alg:?}: {d_coarse} {d_coarser} order {q}"
        );
    }
}

#[test]
fn the_step_size_study_reports_orders_1_2_3_and_writes_csv_and_svg() {
    let sc = Scenario::default();
    let spec = vbi_cosim::systems::bridge_vehicle(&sc, VehicleKind::Oscillator, fmus(), None);
    let schemes: Vec<(Algorithm, usize)> = [Algorithm::Jacobi, Algorithm::GaussSeidel]
        .iter()
        .flat_map(|&a| (0..=2).map(move |p| (a, p)))
        .collect();
    let mut ticks = 0;
    let case = vbi_cosim::cosim::ReferenceCase::of_scenario(
        &sc,
        VehicleKind::Oscillator,
        Default::default(),
    );
    let rows = vbi_cosim::study::run(
        &case,
        &spec,
        &[0.002, 0.004, 0.001],
        &schemes,
        None,
        None,
        || ticks += 1,
    )
    .unwrap();
    assert_eq!((rows.len(), ticks), (18, 18));
    for r in &rows {
        let want = r.extrapolation as f64 + 1.0;
        if let Some(q) = r.order {
            assert!(
                (q - want).abs() < 0.1,
                "{} H = {}: order {q}",
                r.scheme(),
                r.h
            );
        } else {
            assert!(
                (r.h - 0.004).abs() < 1e-5,
                "first row of a scheme has the largest H"
            );
        }
    }
    let dir = cfmu::scratch("study_files");
    vbi_cosim::study::write_csv(&rows, &dir.join("s.csv")).unwrap();
    vbi_cosim::study::write_svg(&rows, &dir.join("s.svg")).unwrap();
    let csv = std::fs::read_to_string(dir.join("s.csv")).unwrap();
    assert_eq!(csv.lines().count(), 19);
    assert!(csv.starts_with("algorithm,extrapolation,H,"));
    let svg = std::fs::read_to_string(dir.join("s.svg")).unwrap();
    assert!(svg.contains("<svg") && svg.contains("slope 3") && svg.contains("jacobi p=2"));
    assert!(vbi_cosim::study::table(&rows).contains("gauss-seidel p=1"));
}

#[test]
fn output_derivatives_keep_the_orders() {
    let sc = Scenario::default();
    let spec = vbi_cosim::systems::bridge_vehicle(&sc, VehicleKind::Oscillator, fmus(), None);
    for (alg, p) in [(Algorithm::Jacobi, 2), (Algorithm::GaussSeidel, 1)] {
        let e: Vec<f64> = [0.004, 0.002]
            .iter()
            .map(|&h| {
                let grid = macro_grid(&sc, h, None).unwrap();
                let opts = MasterOptions {
                    algorithm: alg,
                    extrapolation: p,
                    output_derivatives: true,
                    ..Default::default()
                };
                let res = run_system(&spec, grid, &opts).unwrap();
                let r = reference(&sc, VehicleKind::Oscillator, &grid).unwrap();
                Comparison::of(&res, &r, None).rel()
            })
            .collect();
        let q = (e[0] / e[1]).log2();
        assert!(
            (q - (p as f64 + 1.0)).abs() < 0.15,
            "{alg:?} p = {p}: {e:?} order {q}"
        );
    }
}
