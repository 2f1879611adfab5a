//! The envelope of the exact passage against Dormand–Prince and Newmark-β on the same modal
//! equations: the exact step has no discretisation error, the integrators show theirs.

use vbi_physics::passage_ode::{integrated_peaks, IntegratedMethod};
use vbi_physics::{BridgeParams, ExactPassage, ModalBridge, PassageOptions, PassageWork, Train};

#[test]
fn exact_envelope_against_rk45_and_newmark() {
    let p = BridgeParams {
        length: 15.0,
        mass_per_length: 20_000.0,
        f1: Some(6.0),
        zeta: Some(0.0135),
        n_modes: 3,
        ..Default::default()
    };
    let b = ModalBridge::new(p).unwrap();
    let opts = PassageOptions::midspan(15.0);
    let ex = ExactPassage::new(&b, opts).unwrap();
    let mut work = PassageWork::default();
    let methods = [
        (
            "rk45 rtol 1e-10",
            IntegratedMethod::Rk45 {
                rtol: 1e-10,
                samples: 256.0,
            },
        ),
        ("newmark dt 2e-4", IntegratedMethod::Newmark { dt: 2e-4 }),
        ("newmark dt 1e-4", IntegratedMethod::Newmark { dt: 1e-4 }),
    ];
    let mut err = [[0.0_f64; 2]; 3];
    for train in [1, 7] {
        let t = Train::hslm_a(train).unwrap();
        for i in 0..8 {
            let v = (150.0 + 37.5 * i as f64) / 3.6;
            let e = ex.run(&t, v, &mut work).unwrap();
            for (m, (_, method)) in methods.iter().enumerate() {
                let r = integrated_peaks(&b, &t, v, &opts, *method).unwrap();
                err[m][0] = err[m][0].max((r.w_max / e.w_max - 1.0).abs());
                err[m][1] = err[m][1].max((r.a_max / e.a_max - 1.0).abs());
            }
        }
    }
    for (m, (name, _)) in methods.iter().enumerate() {
        println!(
            "{name:>16}: max |rel. error| w_max {:.2e}, a_max {:.2e}",
            err[m][0], err[m][1]
        );
    }
    // Dormand–Prince at a tight tolerance, sampled at 256 points per fastest period (sampling
    // error of the peak (π/256)²/2 ≈ 7.5e-5 at most).
    assert!(err[0][0] < 1e-4 && err[0][1] < 1e-4, "{:?}", err[0]);
    // Newmark-β is second order: its error falls about 4× when the step halves.
    assert!(err[2][1] < 5e-3, "{:?}", err[2]);
    let ratio = err[1][1] / err[2][1];
    assert!(
        (2.5..6.0).contains(&ratio),
        "Newmark a_max error ratio {ratio}"
    );
}
