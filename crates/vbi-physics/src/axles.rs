//! A train's axles on the monolithic systems: one vehicle per axle (its load sets its mass) and
//! the largest static midspan deflection of the train on the exact beam.
//!
//! An axle of load P_j carried by a vehicle model is a vehicle of total mass P_j / g: the body
//! mass M_j = P_j / g − m_w (the wheel, when there is one, keeps its m_w and k_h) and the
//! suspension k, c scaled by M_j / M, so that every axle keeps the given vehicle's suspension
//! frequency √(k/M) and damping ratio c / (2 √(k M)).

use super::bridge::BridgeParams;
use super::train::Train;
use super::vehicle::VehicleParams;
use vbi_core::{Error, Result};

/// The vehicle of each axle of `train` (offset d_j, vehicle j) from the template `vehicle` under
/// gravity `g`; an axle too light to carry the wheel is an error naming it.
pub fn axle_vehicles(
    train: &Train,
    vehicle: &VehicleParams,
    g: f64,
) -> Result<Vec<(f64, VehicleParams)>> {
    vehicle.validate("vehicle.")?;
    train.validate()?;
    train
        .axles
        .iter()
        .enumerate()
        .map(|(j, a)| {
            let body = a.p / g - vehicle.wheel_mass;
            if !(body > 0.0 && body.is_finite()) {
                return Err(Error::param(
                    format!("{}.P[{j}]", train.name),
                    format!(
                        "an axle load of {} N is a total mass of {:.1} kg, not more than the \
                         wheel's m_w = {} kg: no body is left to carry",
                        a.p,
                        a.p / g,
                        vehicle.wheel_mass
                    ),
                ));
            }
            let r = body / vehicle.mass;
            Ok((
                a.d,
                VehicleParams {
                    mass: body,
                    stiffness: vehicle.stiffness * r,
                    damping: vehicle.damping * r,
                    ..vehicle.clone()
                },
            ))
        })
        .collect()
}

/// Midspan deflection of the exact simply supported beam under a unit load at `a` (m/N): the
/// influence line a (3L² − 4a²) / (48 EI) for a ≤ L/2, symmetric, 0 off the span.
fn influence(p: &BridgeParams, a: f64) -> f64 {
    let l = p.length;
    if !(0.0..=l).contains(&a) {
        return 0.0;
    }
    let a = a.min(l - a);
    a * (3.0 * l * l - 4.0 * a * a) / (48.0 * p.ei())
}

/// The largest static midspan deflection of `train` rolling over the exact beam of `p` (m): the
/// maximum over the head position s of Σ P_j δ(s − d_j). Between positions where an axle enters
/// or leaves the span the sum is concave (each influence line is concave on the span), so a
/// golden-section search on each such interval finds its maximum.
pub fn static_midspan_peak(train: &Train, p: &BridgeParams) -> f64 {
    let w = |s: f64| -> f64 {
        train
            .axles
            .iter()
            .map(|ax| ax.p * influence(p, s - ax.d))
            .sum()
    };
    let mut cuts: Vec<f64> = train
        .axles
        .iter()
        .flat_map(|a| [a.d, a.d + p.length])
        .collect();
    cuts.sort_by(f64::total_cmp);
    cuts.dedup();
    let inv_phi = 0.5 * (5f64.sqrt() - 1.0);
    let mut best: f64 = 0.0;
    for pair in cuts.windows(2) {
        let (mut a, mut b) = (pair[0], pair[1]);
        best = best.max(w(a)).max(w(b));
        // Each pass shrinks the bracket by 0.618: 80 passes are below round-off of any span.
        for _ in 0..80 {
            if b - a <= 1e-12 * (1.0 + b.abs()) {
                break;
            }
            let (c, d) = (b - inv_phi * (b - a), a + inv_phi * (b - a));
            if w(c) >= w(d) {
                b = d;
            } else {
                a = c;
            }
        }
        best = best.max(w(0.5 * (a + b)));
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::train::Axle;

    #[test]
    fn one_axle_is_p_l3_over_48_ei_and_two_close_axles_are_twice_that() {
        let p = BridgeParams::default();
        let one = Train::new("one", vec![Axle { d: 0.0, p: 1e5 }]).unwrap();
        let exact = p.static_midspan(1e5);
        assert!((static_midspan_peak(&one, &p) - exact).abs() < 1e-12 * exact);
        let two = Train::new(
            "two",
            vec![Axle { d: 0.0, p: 1e5 }, Axle { d: 0.0, p: 1e5 }],
        )
        .unwrap();
        assert!((static_midspan_peak(&two, &p) - 2.0 * exact).abs() < 1e-12 * exact);
        // Two axles 4 m apart: the peak is where the pair straddles midspan, by the closed form
        // of the influence line at L/2 ± 2 (a symmetric pair is the maximum).
        let pair = Train::new(
            "pair",
            vec![Axle { d: 0.0, p: 1e5 }, Axle { d: 4.0, p: 1e5 }],
        )
        .unwrap();
        let want = 2.0 * 1e5 * influence(&p, 13.0);
        assert!((static_midspan_peak(&pair, &p) - want).abs() < 1e-9 * want);
    }

    #[test]
    fn each_axle_keeps_the_suspension_frequency_and_carries_its_load() {
        let v = VehicleParams::default().with_preset_wheel();
        let t = Train::new(
            "t",
            vec![Axle { d: 0.0, p: 1.7e5 }, Axle { d: 3.0, p: 2.0e5 }],
        )
        .unwrap();
        let axles = axle_vehicles(&t, &v, 9.81).unwrap();
        for ((d, a), ax) in axles.iter().zip(&t.axles) {
            assert_eq!(*d, ax.d);
            assert!((a.total_mass() * 9.81 - ax.p).abs() < 1e-9 * ax.p);
            assert!((a.omega() - v.omega()).abs() < 1e-12 * v.omega());
            assert_eq!(a.wheel_mass, v.wheel_mass);
            assert_eq!(a.contact_stiffness, v.contact_stiffness);
        }
        let light = Train::new("light", vec![Axle { d: 0.0, p: 1e4 }]).unwrap();
        let e = axle_vehicles(&light, &v, 9.81).unwrap_err().to_string();
        assert!(e.contains("light.P[0]") && e.contains("m_w"), "{e}");
    }
}
