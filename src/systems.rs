//! The built-in systems of vbi-cosim's own FMUs: the Bridge–Vehicle (or Bridge–MovingForce)
//! coupling of docs/design.md §2 for a [`Scenario`], as a generic [`SystemSpec`] for the master.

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
        parameters: BTreeMap::from([
            ("L".into(), b.length),
            ("E".into(), b.youngs_modulus),
            ("I".into(), b.second_moment),
            ("m".into(), b.mass_per_length),
            ("c".into(), b.damping),
            ("n_modes".into(), b.n_modes as f64),
        ]),
        optional_parameters: BTreeMap::new(),
    };
    let (vehicle, ports_back) = match kind {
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
