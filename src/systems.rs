//! The built-in systems of vbi-cosim's own FMUs: the Bridge–Vehicle (or Bridge–MovingForce)
//! coupling of docs/design.md §2 for a [`Scenario`], a train of them on a K-contact Bridge
//! ([`train_system`]) and a train of RailCars on a Bridge with 4 contacts per car
//! ([`bridge_railcars`]), as generic [`SystemSpec`]s for the master.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::error::Result;
use crate::master::system::{ComponentSpec, ConnectionSpec, RecordSpec, SystemSpec};
use crate::physics::axles::axle_vehicles;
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

/// A component whose parameters are all required.
fn component(name: &str, fmu: PathBuf, parameters: BTreeMap<String, f64>) -> ComponentSpec {
    ComponentSpec {
        name: name.into(),
        fmu,
        parameters,
        optional_parameters: BTreeMap::new(),
    }
}

/// The connections of one contact between a vehicle's `vehicle_port` (e.g. `axle1.contact`) and
/// the Bridge's `bridge_port` (`bridge.contact` or `bridge.contact[k]`): the vehicle's F, x, vx
/// to the Bridge and, for a vehicle that follows the deck (`back`), the Bridge's w, v to it. The
/// systems are built from it and the monolithic counterparts of `--system` files checked with it.
pub(crate) fn contact_connections(
    vehicle_port: &str,
    bridge_port: &str,
    back: bool,
) -> Vec<ConnectionSpec> {
    let forward = ["F", "x", "vx"].map(|p| {
        connection(
            &format!("{vehicle_port}.{p}"),
            &format!("{bridge_port}.{p}"),
        )
    });
    let backward = ["w", "v"].map(|p| {
        connection(
            &format!("{bridge_port}.{p}"),
            &format!("{vehicle_port}.{p}"),
        )
    });
    let n = if back { 5 } else { 3 };
    forward.into_iter().chain(backward).take(n).collect()
}

/// Restart times of a system: the positive ones, sorted, each once.
fn restart_times(times: impl IntoIterator<Item = f64>) -> Vec<f64> {
    let mut t: Vec<f64> = times.into_iter().filter(|t| *t > 0.0).collect();
    t.sort_by(f64::total_cmp);
    t.dedup();
    t
}

/// The Bridge–Vehicle (or Bridge–MovingForce) system of docs/design.md §2 for a scenario, with the
/// FMUs in `fmu_dir` (`vehicle_fmu` replaces the Vehicle FMU; its parameters are then optional).
pub fn bridge_vehicle(
    sc: &Scenario,
    kind: VehicleKind,
    fmu_dir: &Path,
    vehicle_fmu: Option<&Path>,
) -> SystemSpec {
    let bridge = component("bridge", fmu_dir.join("Bridge.fmu"), bridge_parameters(sc));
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
        VehicleKind::Force => {
            let parameters = BTreeMap::from([
                ("P".into(), sc.force_amplitude()),
                ("v".into(), sc.speed()),
                ("x0".into(), sc.x0),
            ]);
            let fmu = fmu_dir.join("MovingForce.fmu");
            (component("vehicle", fmu, parameters), false)
        }
    };
    let connections = contact_connections("vehicle.contact", "bridge.contact", ports_back);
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
    let bridge_fmu = fmu_dir.join(format!("Bridge{}.fmu", 4 * n));
    let mut components = vec![component("bridge", bridge_fmu, bridge_parameters(sc))];
    let first = car_name(0, n);
    let mut rec = vec![
        record("w_mid", "bridge.midspan.w"),
        record("u", &format!("{first}.z_c")),
        record("F", &format!("{first}.contact[1].F")),
        record("w_contact", "bridge.contact[1].w"),
        record("x", &format!("{first}.contact[1].x")),
        record("a_mid", "bridge.midspan.a"),
    ];
    let mut connections = Vec::new();
    let columns = crate::simulate::railcar_columns(n);
    for car in 0..n {
        let name = car_name(car, n);
        let x0 = sc.x0 - car as f64 * sc.car_length;
        let fmu = fmu_dir.join("RailCar.fmu");
        components.push(component(&name, fmu, railcar_parameters(sc, x0)));
        for k in 1..=4 {
            let bridge_port = format!("bridge.contact[{}]", 4 * car + k);
            let car_port = format!("{name}.contact[{k}]");
            connections.extend(contact_connections(&car_port, &bridge_port, true));
        }
        let vars = ["z_c", "theta_c"]
            .into_iter()
            .map(String::from)
            .chain((1..=4).map(|k| format!("contact[{k}].F")));
        for (col, var) in columns[6 * car..6 * car + 6].iter().zip(vars) {
            rec.push(record(col, &format!("{name}.{var}")));
        }
        let prefix = if n == 1 {
            String::new()
        } else {
            format!("{name}.")
        };
        for v in ["lifted", "lift_offs"] {
            rec.push(record(&format!("{prefix}{v}"), &format!("{name}.{v}")));
        }
    }
    let mut order: Vec<String> = (0..n).map(|car| car_name(car, n)).collect();
    order.push("bridge".into());
    // Every wheelset of every car enters and leaves the span.
    let m = sc.motion();
    let wheel_positions = (0..n).flat_map(|car| {
        sc.railcar
            .wheel_offsets()
            .map(|e| e + car as f64 * sc.car_length)
    });
    let events = wheel_positions.flat_map(|e| [m.time_at(e), m.time_at(sc.bridge.length + e)]);
    SystemSpec {
        components,
        connections,
        order,
        record: rec,
        restart_times: restart_times(events.flatten()),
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
    let port = |j: usize| match k {
        1 => "bridge.contact".to_string(),
        _ => format!("bridge.contact[{}]", j + 1),
    };
    let vehicles = match kind {
        VehicleKind::Oscillator => Some(axle_vehicles(train, &sc.vehicle, sc.g)?),
        VehicleKind::Force => None,
        VehicleKind::RailCar => {
            let why =
                "is an axle list for moving forces or vehicles; a train of RailCars is --cars N";
            return Err(crate::error::Error::param("--train", why));
        }
    };
    let bridge = component("bridge", bridge_fmu.to_path_buf(), bridge_parameters(sc));
    let mut components = vec![bridge];
    let mut connections = Vec::new();
    let mut events = Vec::new();
    for (j, a) in train.axles.iter().enumerate() {
        let name = axle_name(j);
        let motion = crate::physics::Motion {
            speed: sc.speed(),
            x0: sc.x0 - a.d,
        };
        let (fmu, parameters) = match &vehicles {
            Some(v) => ("Vehicle.fmu", vehicle_parameters(sc, &v[j].1, motion.x0)),
            None => (
                "MovingForce.fmu",
                BTreeMap::from([
                    ("P".into(), a.p),
                    ("v".into(), motion.speed),
                    ("x0".into(), motion.x0),
                ]),
            ),
        };
        components.push(component(&name, fmu_dir.join(fmu), parameters));
        let bridge_port = port(j);
        let back = vehicles.is_some();
        connections.extend(contact_connections(
            &format!("{name}.contact"),
            &bridge_port,
            back,
        ));
        events.extend(motion.span_events(sc.bridge.length));
    }
    let rec = train_records(sc, k, &port(0), vehicles.is_some());
    let mut order: Vec<String> = (0..k).map(axle_name).collect();
    order.push("bridge".into());
    Ok(SystemSpec {
        components,
        connections,
        order,
        record: rec,
        restart_times: restart_times(events),
        sweeps: None,
    })
}

/// The recorded columns of a train system: w_mid, a_mid and the first axle's columns as for one
/// vehicle (its body u and wheel z where it has them), and each further vehicle axle's force F2 … FK.
fn train_records(sc: &Scenario, k: usize, port0: &str, vehicles: bool) -> Vec<RecordSpec> {
    let mut rec = vec![record("w_mid", "bridge.midspan.w")];
    if vehicles {
        rec.push(record("u", "axle1.u"));
    }
    rec.extend([
        record("F", "axle1.contact.F"),
        record("w_contact", &format!("{port0}.w")),
        record("x", "axle1.contact.x"),
        record("a_mid", "bridge.midspan.a"),
    ]);
    if vehicles {
        if sc.vehicle.has_wheel() {
            rec.push(record("z", "axle1.z"));
        }
        for j in 1..k {
            let var = format!("{}.contact.F", axle_name(j));
            rec.push(record(&format!("F{}", j + 1), &var));
        }
    }
    rec
}
