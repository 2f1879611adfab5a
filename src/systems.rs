//! The built-in systems of vbi-cosim's own FMUs: the Bridge–Vehicle (or Bridge–MovingForce)
//! coupling of docs/design.md §2 for a [`Scenario`], a train of them on a K-contact Bridge
//! ([`train_system`]) and a train of RailCars on a Bridge with 4 contacts per car
//! ([`bridge_railcars`]), as generic [`SystemSpec`]s for the master.

use std::collections::BTreeMap;
use std::path::Path;

use crate::error::Result;
use crate::master::system::{ComponentSpec, ConnectionSpec, RecordSpec, SystemSpec};
use crate::physics::VehicleParams;
use crate::scenario::Scenario;
use crate::simulate::VehicleKind;

/// The Bridge FMU's parameters for the scenario's bridge (`zeta` in place of `c`, `f1` in place
/// of `E`, `I` where the scenario gives them).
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
        p.insert("c".into(), 0.0);
        p.insert("zeta".into(), z);
    }
    if let Some(f) = b.f1 {
        p.insert("f1".into(), f);
    }
    p
}

/// The Vehicle FMU's parameters for vehicle `v` starting at `x0` (m_w and k_h only for a wheel,
/// so that a third-party vehicle without them gets no note about them).
fn vehicle_parameters(sc: &Scenario, v: &VehicleParams, x0: f64) -> BTreeMap<String, f64> {
    let mut p = BTreeMap::from([
        ("M".into(), v.mass),
        ("k".into(), v.stiffness),
        ("c".into(), v.damping),
        ("v".into(), sc.speed()),
        ("x0".into(), x0),
        ("g".into(), sc.g),
    ]);
    if v.has_wheel() {
        p.insert("m_w".into(), v.wheel_mass);
        p.insert("k_h".into(), v.contact_stiffness);
    }
    p
}

fn connection(a: &str, b: &str) -> ConnectionSpec {
    ConnectionSpec {
        from: a.into(),
        to: b.into(),
    }
}

fn record(col: &str, var: &str) -> RecordSpec {
    RecordSpec {
        column: col.into(),
        variable: var.into(),
    }
}

/// The Bridge–Vehicle (or Bridge–MovingForce) system of docs/design.md §2 for a scenario, with the
/// FMUs in `fmu_dir` (`vehicle_fmu` replaces the Vehicle FMU; its parameters are then optional).
pub fn bridge_vehicle(
    sc: &Scenario,
    kind: VehicleKind,
    fmu_dir: &Path,
    vehicle_fmu: Option<&Path>,
) -> SystemSpec {
    let bridge = ComponentSpec {
        name: "bridge".into(),
        fmu: fmu_dir.join("Bridge.fmu"),
        parameters: bridge_parameters(sc),
        optional_parameters: BTreeMap::new(),
    };
    let (vehicle, ports_back) = match kind {
        VehicleKind::RailCar => return bridge_railcars(sc, fmu_dir),
        VehicleKind::Oscillator => {
            let params = vehicle_parameters(sc, &sc.vehicle, sc.x0);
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
    let c = connection;
    let mut connections = vec![
        c("vehicle.contact.F", "bridge.contact.F"),
        c("vehicle.contact.x", "bridge.contact.x"),
        c("vehicle.contact.vx", "bridge.contact.vx"),
    ];
    if ports_back {
        connections.push(c("bridge.contact.w", "vehicle.contact.w"));
        connections.push(c("bridge.contact.v", "vehicle.contact.v"));
    }
    let r = record;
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
    if ports_back && sc.vehicle.has_wheel() {
        record.push(r("z", "vehicle.z"));
    }
    // The contact enters (x0 < 0) or leaves the span: the contact velocity jumps there.
    let restart_times = sc.motion().span_events(sc.bridge.length);
    SystemSpec {
        components: vec![bridge, vehicle],
        connections,
        order: vec!["vehicle".into(), "bridge".into()],
        record,
        restart_times,
        sweeps: None,
    }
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

/// The components of a train: `axle1` … `axleK`, one FMU instance per axle.
pub fn axle_name(k: usize) -> String {
    format!("axle{}", k + 1)
}

/// A train of `sc.train` on the K-contact Bridge FMU `bridge_fmu` (K = the train's axles): one
/// MovingForce instance per axle (load P_j) or one Vehicle instance per axle (mass P_j / g,
/// [`crate::physics::axles::axle_vehicles`]), axle j started d_j behind the first. Axle j drives
/// `contact[j]` (`contact` for K = 1). Records w_mid, a_mid and the first axle's columns as the
/// single vehicle, and for vehicles each further axle's force `F2` … `FK`. Restart times: each
/// axle's entry and exit.
pub fn train_system(
    sc: &Scenario,
    kind: VehicleKind,
    fmu_dir: &Path,
    bridge_fmu: &Path,
) -> Result<SystemSpec> {
    let Some(train) = &sc.train else {
        return Ok(bridge_vehicle(sc, kind, fmu_dir, None));
    };
    let k = train.axles.len();
    let port = |j: usize, p: &str| match k {
        1 => format!("bridge.contact.{p}"),
        _ => format!("bridge.contact[{}].{p}", j + 1),
    };
    let vehicles =
        match kind {
            VehicleKind::Oscillator => Some(crate::physics::axles::axle_vehicles(
                train,
                &sc.vehicle,
                sc.g,
            )?),
            VehicleKind::Force => None,
            VehicleKind::RailCar => return Err(crate::error::Error::param(
                "--train",
                "is an axle list for moving forces or vehicles; a train of RailCars is --cars N",
            )),
        };
    let mut components = vec![ComponentSpec {
        name: "bridge".into(),
        fmu: bridge_fmu.to_path_buf(),
        parameters: bridge_parameters(sc),
        optional_parameters: BTreeMap::new(),
    }];
    let mut connections = Vec::new();
    let mut restart_times = Vec::new();
    for (j, a) in train.axles.iter().enumerate() {
        let name = axle_name(j);
        let x0 = sc.x0 - a.d;
        let (fmu, parameters) = match &vehicles {
            Some(v) => ("Vehicle.fmu", vehicle_parameters(sc, &v[j].1, x0)),
            None => (
                "MovingForce.fmu",
                BTreeMap::from([
                    ("P".into(), a.p),
                    ("v".into(), sc.speed()),
                    ("x0".into(), x0),
                ]),
            ),
        };
        components.push(ComponentSpec {
            name: name.clone(),
            fmu: fmu_dir.join(fmu),
            parameters,
            optional_parameters: BTreeMap::new(),
        });
        for p in ["F", "x", "vx"] {
            connections.push(connection(&format!("{name}.contact.{p}"), &port(j, p)));
        }
        if vehicles.is_some() {
            for p in ["w", "v"] {
                connections.push(connection(&port(j, p), &format!("{name}.contact.{p}")));
            }
        }
        let motion = crate::physics::Motion {
            speed: sc.speed(),
            x0,
        };
        restart_times.extend(motion.span_events(sc.bridge.length));
    }
    restart_times.sort_by(f64::total_cmp);
    restart_times.dedup();
    let r = record;
    let mut rec = vec![r("w_mid", "bridge.midspan.w")];
    if vehicles.is_some() {
        rec.push(r("u", "axle1.u"));
    }
    rec.extend([
        r("F", "axle1.contact.F"),
        r("w_contact", &port(0, "w")),
        r("x", "axle1.contact.x"),
        r("a_mid", "bridge.midspan.a"),
    ]);
    if vehicles.is_some() {
        if sc.vehicle.has_wheel() {
            rec.push(r("z", "axle1.z"));
        }
        for j in 1..k {
            rec.push(r(
                &format!("F{}", j + 1),
                &format!("{}.contact.F", axle_name(j)),
            ));
        }
    }
    let mut order: Vec<String> = (0..k).map(axle_name).collect();
    order.push("bridge".into());
    Ok(SystemSpec {
        components,
        connections,
        order,
        record: rec,
        restart_times,
        sweeps: None,
    })
}
