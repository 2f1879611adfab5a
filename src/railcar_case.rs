//! The monolithic counterpart of a system of vbi-cosim RailCar FMUs on a vbi-cosim Bridge (a
//! `--system` file such as `examples/railcar_system.json`): the scenario it describes, when the
//! cars are identical, evenly spaced and coupled to the Bridge's contacts as
//! [`crate::systems::bridge_railcars`] couples them.

use std::collections::{BTreeMap, BTreeSet};

use crate::cosim::{bridge_case, ReferenceCase};
use crate::fmi2::{ModelKind, RAILCAR_GUID};
use crate::master::system::SystemSpec;
use crate::physics::RailCarParams;
use crate::scenario::Scenario;
use crate::simulate::VehicleKind;

/// One car's parameters as the FMU would have them (its defaults where the file is silent).
#[derive(Clone, Debug, PartialEq)]
struct Car {
    name: String,
    params: RailCarParams,
    v: f64,
    x0: f64,
    g: f64,
}

/// A RailCar component's parameters, or which one has no monolithic counterpart.
fn car_of(c: &crate::master::system::ComponentSpec) -> Result<Car, String> {
    let mut car = Car {
        name: c.name.clone(),
        params: RailCarParams::default(),
        v: 160.0 / 3.6,
        x0: 0.0,
        g: 9.81,
    };
    let p = &mut car.params;
    for (k, &x) in c.parameters.iter().chain(&c.optional_parameters) {
        match k.as_str() {
            "M_c" => p.m_c = x,
            "J_c" => p.j_c = x,
            "M_b" => p.m_b = x,
            "J_b" => p.j_b = x,
            "M_w" => p.m_w = x,
            "k1" => p.k1 = x,
            "c1" => p.c1 = x,
            "k2" => p.k2 = x,
            "c2" => p.c2 = x,
            "L_c" => p.l_c = x,
            "L_t" => p.l_t = x,
            "k_h" => p.k_h = x,
            "v" => car.v = x,
            "x0" => car.x0 = x,
            "g" => car.g = x,
            other => {
                return Err(format!(
                    "the RailCar parameter `{other}` of `{}` has no monolithic counterpart",
                    c.name
                ))
            }
        }
    }
    Ok(car)
}

/// The monolithic case of a system whose components include a RailCar (`guids` in component
/// order), or why it has none.
pub fn reference_case(spec: &SystemSpec, guids: &[String]) -> Result<ReferenceCase, String> {
    let bridges: Vec<(usize, usize)> = guids
        .iter()
        .enumerate()
        .filter_map(|(i, g)| match ModelKind::from_guid(g) {
            Some(ModelKind::Bridge(c)) => Some((i, c.get())),
            _ => None,
        })
        .collect();
    let [(b, contacts)] = bridges[..] else {
        return Err(format!(
            "it has {} vbi-cosim Bridges, not one",
            bridges.len()
        ));
    };
    let mut cars = Vec::new();
    for (i, g) in guids.iter().enumerate() {
        if g == RAILCAR_GUID {
            cars.push(car_of(&spec.components[i])?);
        } else if i != b {
            return Err(format!(
                "`{}` is neither the Bridge nor a vbi-cosim RailCar",
                spec.components[i].name
            ));
        }
    }
    if contacts != 4 * cars.len() {
        return Err(format!(
            "its Bridge has {contacts} contacts for {} RailCars (4 per car)",
            cars.len()
        ));
    }
    // First car first: the one furthest ahead.
    cars.sort_by(|a, b| b.x0.total_cmp(&a.x0));
    let car_length = check_train(&cars)?;
    let bn = &spec.components[b].name;
    check_connections(spec, bn, &cars)?;
    let mut sc = Scenario::default();
    let bridge = bridge_case(&mut sc, &spec.components[b])?;
    let c0 = &cars[0];
    (sc.railcar, sc.speed_kmh, sc.x0, sc.g) = (c0.params.clone(), 3.6 * c0.v, c0.x0, c0.g);
    (sc.cars, sc.car_length) = (cars.len(), car_length);
    crate::cosim::own_parameters(&mut sc)?;
    let w_column = crate::cosim::midspan_column(spec, bn)?;
    Ok(ReferenceCase {
        scenario: sc.for_kind(VehicleKind::RailCar),
        kind: VehicleKind::RailCar,
        bridge,
        w_column,
        u_column: crate::cosim::recorded_column(spec, &format!("{}.z_c", c0.name)),
    })
}

/// Identical cars evenly spaced; returns the spacing (the default car length for one car).
fn check_train(cars: &[Car]) -> Result<f64, String> {
    let first = &cars[0];
    for c in &cars[1..] {
        if (c.params.clone(), c.v, c.g) != (first.params.clone(), first.v, first.g) {
            return Err(format!(
                "`{}` and `{}` differ in more than x0 (the monolithic train has identical cars)",
                first.name, c.name
            ));
        }
    }
    if cars.len() < 2 {
        return Ok(crate::scenario::DEFAULT_CAR_LENGTH);
    }
    let d = cars[0].x0 - cars[1].x0;
    for w in cars.windows(2) {
        if ((w[0].x0 - w[1].x0) - d).abs() > 1e-9 * (1.0 + d.abs()) {
            return Err("its cars are not evenly spaced (x0)".into());
        }
    }
    Ok(d)
}

/// The connections must be those of [`crate::systems::bridge_railcars`] for these cars.
fn check_connections(spec: &SystemSpec, bn: &str, cars: &[Car]) -> Result<(), String> {
    let mut expected = BTreeSet::new();
    for (c, car) in cars.iter().enumerate() {
        for k in 1..=4 {
            let car_port = format!("{}.contact[{k}]", car.name);
            let bridge_port = format!("{bn}.contact[{}]", 4 * c + k);
            let pairs = crate::systems::contact_connections(&car_port, &bridge_port, true);
            expected.extend(pairs.into_iter().map(|p| (p.from, p.to)));
        }
    }
    let given: BTreeSet<(String, String)> = spec
        .connections
        .iter()
        .map(|c| (c.from.clone(), c.to.clone()))
        .collect();
    if given != expected {
        let missing: BTreeMap<_, _> = expected.difference(&given).take(1).cloned().collect();
        return Err(match missing.into_iter().next() {
            Some((a, b)) => format!(
                "its connections are not the RailCar-Bridge coupling (car c's contact[k] on the Bridge's contact[4c+k], first car first): {a} -> {b} is missing"
            ),
            None => "it has connections beyond the RailCar-Bridge coupling".into(),
        });
    }
    Ok(())
}
