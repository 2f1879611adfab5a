//! The built-in systems of vbi-cosim's own FMUs: the Bridge–Vehicle (or Bridge–MovingForce)
//! coupling of docs/design.md §2 for a [`Scenario`], and a train of RailCars on a Bridge with 4
//! contacts per car ([`bridge_railcars`]), as a generic [`SystemSpec`] for the master.

use std::collections::BTreeMap;
use std::path::Path;

use crate::master::system::{ComponentSpec, ConnectionSpec, RecordSpec, SystemSpec};
use crate::scenario::Scenario;
use crate::simulate::VehicleKind;

/// The Bridge–Vehicle (or Bridge–MovingForce) system of docs/design.md §2 for a scenario, with the
/// FMUs in `fmu_dir` (`vehicle_fmu` replaces the Vehicle FMU; its parameters are then optional).
pub fn bridge_vehicle(
    sc: &Scenario,
    kind: VehicleKind,
    fmu_dir: &Path,
    vehicle_fmu: Option<&Path>,
) -> SystemSpec {
    let b = &sc.bridge;
    let bridge = ComponentSpec {
        name: "bridge".into(),
        fmu: fmu_dir.join("Bridge.fmu"),
        parameters: bridge_parameters(sc),
        optional_parameters: BTreeMap::new(),
    };
    let (vehicle, ports_back) = match kind {
        VehicleKind::RailCar => return bridge_railcars(sc, fmu_dir),
        VehicleKind::Oscillator => {
            let v = &sc.vehicle;
            let params = BTreeMap::from([
                ("M".into(), v.mass),
                ("k".into(), v.stiffness),
                ("c".into(), v.damping),
                ("v".into(), sc.speed()),
                ("x0".into(), sc.x0),
                ("g".into(), sc.g),
            ]);
            let (fmu, parameters, optional_parameters) = match vehicle_fmu {
                Some(p) => (p.to_path_buf(), BTreeMap::new(), params),
                None => (fmu_dir.join("Vehicle.fmu"), params, BTreeMap::new()),
            };
            (
                ComponentSpec {
                    name: "vehicle".into(),
                    fmu,
                    parameters,
                    optional_parameters,
                },
                true,
            )
        }
        VehicleKind::Force => (
            ComponentSpec {
                name: "vehicle".into(),
                fmu: fmu_dir.join("MovingForce.fmu"),
                parameters: BTreeMap::from([
                    ("P".into(), sc.force_amplitude()),
                    ("v".into(), sc.speed()),
                    ("x0".into(), sc.x0),
                ]),
                optional_parameters: BTreeMap::new(),
            },
            false,
        ),
    };
    let c = |a: &str, b: &str| ConnectionSpec {
        from: a.into(),
        to: b.into(),
    };
    let mut connections = vec![
        c("vehicle.contact.F", "bridge.contact.F"),
        c("vehicle.contact.x", "bridge.contact.x"),
        c("vehicle.contact.vx", "bridge.contact.vx"),
    ];
    if ports_back {
        connections.push(c("bridge.contact.w", "vehicle.contact.w"));
        connections.push(c("bridge.contact.v", "vehicle.contact.v"));
    }
    let r = |col: &str, var: &str| RecordSpec {
        column: col.into(),
        variable: var.into(),
    };
    let mut record = vec![r("w_mid", "bridge.midspan.w")];
    if ports_back {
        record.push(r("u", "vehicle.u"));
    }
    record.extend([
        r("F", "vehicle.contact.F"),
        r("w_contact", "bridge.contact.w"),
        r("x", "vehicle.contact.x"),
        r("a_mid", "bridge.midspan.a"),
    ]);
    // The contact enters (x0 < 0) or leaves the span: the contact velocity jumps there.
    let restart_times = sc.motion().span_events(b.length);
    SystemSpec {
        components: vec![bridge, vehicle],
        connections,
        order: vec!["vehicle".into(), "bridge".into()],
        record,
        restart_times,
        sweeps: None,
    }
}

/// The Bridge FMU's parameters for the scenario's bridge (`zeta` with c = 0, `f1`, when given).
fn bridge_parameters(sc: &Scenario) -> BTreeMap<String, f64> {
    let b = &sc.bridge;
    let mut p = BTreeMap::from([
        ("L".into(), b.length),
        ("E".into(), b.youngs_modulus),
        ("I".into(), b.second_moment),
        ("m".into(), b.mass_per_length),
        ("c".into(), b.damping),
        ("n_modes".into(), b.n_modes as f64),
    ]);
    if let Some(z) = b.zeta {
        p.insert("zeta".into(), z);
        p.insert("c".into(), 0.0);
    }
    if let Some(f) = b.f1 {
        p.insert("f1".into(), f);
    }
    p
}

/// Name of car `c` (0-based) of a train of `cars`: `railcar` alone, else `car1`, `car2`, ….
pub fn car_name(c: usize, cars: usize) -> String {
    if cars == 1 {
        "railcar".into()
    } else {
        format!("car{}", c + 1)
    }
}

/// The scenario's train of RailCars (one RailCar.fmu instance per car, car c starting
/// c × `car_length` behind the first) on the Bridge with 4 contacts per car (`Bridge<4N>.fmu`
/// in `fmu_dir`): car c's `contact[k]` is the Bridge's `contact[4c + k]`. Records the columns of
/// `vbi simulate` (`u` is the first car's `z_c`, `F` its first wheelset's force) and the
/// RailCar columns ([`crate::simulate::railcar_columns`]), with each car's `lifted` and
/// `lift_offs`; restarts where a wheelset enters or leaves the span.
pub fn bridge_railcars(sc: &Scenario, fmu_dir: &Path) -> SystemSpec {
    let n = sc.cars.max(1);
    let bridge = ComponentSpec {
        name: "bridge".into(),
        fmu: fmu_dir.join(format!("Bridge{}.fmu", 4 * n)),
        parameters: bridge_parameters(sc),
        optional_parameters: BTreeMap::new(),
    };
    let r = &sc.railcar;
    let mut components = vec![bridge];
    let c = |a: String, b: String| ConnectionSpec { from: a, to: b };
    let rec = |col: String, var: String| RecordSpec {
        column: col,
        variable: var,
    };
    let mut connections = Vec::new();
    let mut record = vec![rec("w_mid".into(), "bridge.midspan.w".into())];
    let first = car_name(0, n);
    record.extend([
        rec("u".into(), format!("{first}.z_c")),
        rec("F".into(), format!("{first}.contact[1].F")),
        rec("w_contact".into(), "bridge.contact[1].w".into()),
        rec("x".into(), format!("{first}.contact[1].x")),
        rec("a_mid".into(), "bridge.midspan.a".into()),
    ]);
    let names = crate::simulate::railcar_columns(n);
    for car in 0..n {
        let name = car_name(car, n);
        components.push(ComponentSpec {
            name: name.clone(),
            fmu: fmu_dir.join("RailCar.fmu"),
            parameters: railcar_parameters(sc, sc.x0 - car as f64 * sc.car_length),
            optional_parameters: BTreeMap::new(),
        });
        for k in 1..=4 {
            let b = 4 * car + k;
            for p in ["F", "x", "vx"] {
                connections.push(c(
                    format!("{name}.contact[{k}].{p}"),
                    format!("bridge.contact[{b}].{p}"),
                ));
            }
            for p in ["w", "v"] {
                connections.push(c(
                    format!("bridge.contact[{b}].{p}"),
                    format!("{name}.contact[{k}].{p}"),
                ));
            }
        }
        let vars = [
            "z_c",
            "theta_c",
            "contact[1].F",
            "contact[2].F",
            "contact[3].F",
            "contact[4].F",
        ];
        for (col, var) in names[6 * car..6 * car + 6].iter().zip(vars) {
            record.push(rec(col.clone(), format!("{name}.{var}")));
        }
        let p = if n == 1 {
            String::new()
        } else {
            format!("{name}.")
        };
        record.push(rec(format!("{p}lifted"), format!("{name}.lifted")));
        record.push(rec(format!("{p}lift_offs"), format!("{name}.lift_offs")));
    }
    let mut order: Vec<String> = (0..n).map(|car| car_name(car, n)).collect();
    order.push("bridge".into());
    let mut restart_times: Vec<f64> = (0..n)
        .flat_map(|car| {
            r.wheel_offsets()
                .map(|e| e + car as f64 * sc.car_length)
                .into_iter()
        })
        .flat_map(|e| {
            let m = sc.motion();
            [m.time_at(e), m.time_at(sc.bridge.length + e)]
        })
        .flatten()
        .filter(|t| *t > 0.0)
        .collect();
    restart_times.sort_by(f64::total_cmp);
    restart_times.dedup();
    SystemSpec {
        components,
        connections,
        order,
        record,
        restart_times,
        sweeps: None,
    }
}

/// The RailCar FMU's parameters for the scenario's car with its first wheelset at `x0`.
fn railcar_parameters(sc: &Scenario, x0: f64) -> BTreeMap<String, f64> {
    let r = &sc.railcar;
    BTreeMap::from([
        ("M_c".into(), r.m_c),
        ("J_c".into(), r.j_c),
        ("M_b".into(), r.m_b),
        ("J_b".into(), r.j_b),
        ("M_w".into(), r.m_w),
        ("k1".into(), r.k1),
        ("c1".into(), r.c1),
        ("k2".into(), r.k2),
        ("c2".into(), r.c2),
        ("L_c".into(), r.l_c),
        ("L_t".into(), r.l_t),
        ("k_h".into(), r.k_h),
        ("v".into(), sc.speed()),
        ("x0".into(), x0),
        ("g".into(), sc.g),
    ])
}
