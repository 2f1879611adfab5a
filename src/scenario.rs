//! Scenario files (serde JSON): bridge, vehicle, speed and gravity; the default is the seed's Table 1.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{check_finite, check_non_negative, check_positive, Error, Result};
use crate::physics::coupled::{force_contacts, vehicle_contacts, Contact};
use crate::physics::railcar_coupled::check_train;
use crate::physics::{
    Beam, BridgeParams, CoupledSystem, FeBeam, FeCoupledSystem, FeOptions, LoadModel, ModalBridge,
    Motion, RailCarParams, RailCarSystem, Train, VehicleParams,
};
use crate::simulate::{BridgeKind, VehicleKind};

/// A bridge gives its damping as `c` or `zeta` and its stiffness as `E`, `I` or `f1`, not both.
fn check_exclusive_bridge_fields(bridge: &serde_json::Value) -> Result<()> {
    let has = |k: &str| bridge.get(k).is_some_and(|v| !v.is_null());
    if has("c") && has("zeta") {
        return Err(Error::param(
            "bridge.zeta",
            "give either `c` (damping per unit length) or `zeta` (damping ratio), not both",
        ));
    }
    if has("f1") && (has("E") || has("I")) {
        return Err(Error::param(
            "bridge.f1",
            "give either `f1` or `E` and `I` (f1 sets EI = m (2 L² f1 / π)²), not both",
        ));
    }
    Ok(())
}

/// The seed's three speeds (km/h).
pub const SEED_SPEEDS_KMH: [f64; 3] = [5.0, 60.0, 160.0];

/// One vehicle–bridge case.
///
/// ```json
/// { "bridge": {"L": 30, "E": 205e9, "I": 0.08143, "m": 2971, "c": 1744, "n_modes": 1},
///   "vehicle": {"M": 17000, "k": 2762950, "c": 20762},
///   "g": 9.81, "speed_kmh": 160, "x0": 0, "P": null }
/// ```
/// Every field is optional (missing ones take the seed's values); unknown fields are errors.
/// `--vehicle railcar` reads `"railcar": {"M_c": …, "L_t": …}` (docs/design.md's coach by default),
/// `"cars"` (1) and `"car_length"` (25 m between the front wheelsets of consecutive cars).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Scenario {
    /// Free-form label.
    pub name: Option<String>,
    pub bridge: BridgeParams,
    pub vehicle: VehicleParams,
    /// Gravity g (m/s²).
    pub g: f64,
    /// Vehicle speed (km/h).
    pub speed_kmh: f64,
    /// Contact position at t = 0 (m); 0 = entering the span.
    pub x0: f64,
    /// Amplitude of the moving force (N); default M g.
    #[serde(rename = "P")]
    pub force: Option<f64>,
    /// The RailCar of `--vehicle railcar` (docs/design.md §1).
    pub railcar: RailCarParams,
    /// Cars of a RailCar train (`--cars`).
    pub cars: usize,
    /// Distance between the front wheelsets of two consecutive cars (m; `--car-length`).
    pub car_length: f64,
    /// Distance from the first contact to the last one (m): 0 for one contact, the train's
    /// length for RailCars. Follows the vehicle model ([`Scenario::for_kind`]), not the file.
    #[serde(skip)]
    pub contact_extent: f64,
    /// A train instead of the one vehicle or force: axle j at x0 + v t − d_j with load P_j, each
    /// a moving force or a vehicle of the axle's mass ([`crate::physics::axles`]). Set from the
    /// command line (`--train`), not read from scenario files.
    #[serde(skip)]
    pub train: Option<Train>,
}

/// Default distance between the front wheelsets of two consecutive RailCars (m): DESIGN's coach
/// has 20 m between its outer wheelsets and 2.5 m of overhang at each end.
pub const DEFAULT_CAR_LENGTH: f64 = 25.0;

impl Default for Scenario {
    /// The seed's case at 160 km/h, one mode.
    fn default() -> Self {
        Scenario {
            name: Some("seed Table 1".into()),
            bridge: BridgeParams::default(),
            vehicle: VehicleParams::default(),
            g: 9.81,
            speed_kmh: 160.0,
            x0: 0.0,
            force: None,
            railcar: RailCarParams::default(),
            cars: 1,
            car_length: DEFAULT_CAR_LENGTH,
            contact_extent: 0.0,
            train: None,
        }
    }
}

impl Scenario {
    /// Reads and validates a scenario file; errors name the file and the field.
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::File {
            path: path.into(),
            reason: format!("cannot read: {e}"),
        })?;
        Self::from_json(&text).map_err(|e| match e {
            Error::Msg(reason) => Error::File {
                path: path.into(),
                reason,
            },
            other => other,
        })
    }

    /// Parses and validates a scenario from JSON text. A field of the wrong type is named by its
    /// path (`bridge.E: invalid type: string "x", expected f64 at line 1 column 20`).
    pub fn from_json(text: &str) -> Result<Self> {
        let malformed = |e: String| Error::Msg(format!("malformed scenario: {e}"));
        let v: serde_json::Value =
            serde_json::from_str(text).map_err(|e| malformed(e.to_string()))?;
        if !v.is_object() {
            let kind = match v {
                serde_json::Value::Array(_) => "an array",
                serde_json::Value::String(_) => "a string",
                serde_json::Value::Number(_) => "a number",
                serde_json::Value::Bool(_) => "a boolean",
                _ => "null",
            };
            return Err(malformed(format!(
                "a scenario is a JSON object such as {{\"bridge\": {{\"L\": 30}}, \"speed_kmh\": 60}}, got {kind}"
            )));
        }
        let mut de = serde_json::Deserializer::from_str(text);
        let sc: Scenario = serde_path_to_error::deserialize(&mut de).map_err(|e| {
            let path = e.path().to_string();
            let inner = e.into_inner().to_string();
            malformed(if path == "." || path.is_empty() {
                inner
            } else {
                format!("{path}: {inner}")
            })
        })?;
        check_exclusive_bridge_fields(&v["bridge"])?;
        sc.validate()?;
        Ok(sc)
    }

    /// Rejects non-physical values, naming the field.
    pub fn validate(&self) -> Result<()> {
        self.bridge.validate("bridge.")?;
        self.vehicle.validate("vehicle.")?;
        check_positive("g", self.g)?;
        check_non_negative("speed_kmh", self.speed_kmh)?;
        if self.speed_kmh > 2000.0 {
            return Err(Error::param(
                "speed_kmh",
                format!("must be at most 2000 km/h, got {}", self.speed_kmh),
            ));
        }
        check_finite("x0", self.x0)?;
        if let Some(p) = self.force {
            check_positive("P", p)?;
        }
        self.railcar.validate("railcar.")?;
        check_train(&self.railcar, self.cars, self.car_length)?;
        if let Some(t) = &self.train {
            t.validate()?;
        }
        self.check_crossing()
    }

    /// The vehicle must load the span at some time: a moving one must not start at or beyond its
    /// end, a standing one must stand inside it (on a support it loads nothing).
    fn check_crossing(&self) -> Result<()> {
        let l = self.bridge.length;
        if self.speed_kmh > 0.0 && self.x0 >= l {
            return Err(Error::param(
                "x0",
                format!(
                    "{} m is at or beyond the end of the span (L = {l} m): the vehicle never crosses the bridge; x0 <= 0 starts it before the span",
                    self.x0
                ),
            ));
        }
        if self.speed_kmh == 0.0 && !(self.x0 > 0.0 && self.x0 < l) {
            return Err(Error::param(
                "speed_kmh",
                format!(
                    "0 with x0 = {} m: a vehicle standing off the span or on a support loads nothing; give a speed > 0, or x0 inside the span (0 < x0 < {l} m) for a standing load",
                    self.x0
                ),
            ));
        }
        Ok(())
    }

    /// Speed in m/s.
    pub fn speed(&self) -> f64 {
        self.speed_kmh / 3.6
    }

    /// The contact's motion.
    pub fn motion(&self) -> Motion {
        Motion {
            speed: self.speed(),
            x0: self.x0,
        }
    }

    /// What crosses the bridge: the sprung mass (`force = false`) or the moving force.
    pub fn load_model(&self, force: bool) -> LoadModel {
        if force {
            LoadModel::Force {
                p: self.force_amplitude(),
            }
        } else {
            LoadModel::Oscillator {
                vehicle: self.vehicle.clone(),
                g: self.g,
            }
        }
    }

    /// The contacts that cross: the one vehicle or force, or the train's axles (moving forces
    /// of their loads, or one vehicle per axle, [`crate::physics::axles::axle_vehicles`]).
    pub fn contacts(&self, force: bool) -> Result<Vec<Contact>> {
        Ok(match (&self.train, force) {
            (None, _) => vec![Contact {
                offset: 0.0,
                load: self.load_model(force),
            }],
            (Some(t), true) => force_contacts(&t.contacts()),
            (Some(t), false) => vehicle_contacts(
                &crate::physics::axles::axle_vehicles(t, &self.vehicle, self.g)?,
                self.g,
            ),
        })
    }

    /// The monolithic system of this case on the modal bridge (seed eq. 6 for N modes).
    pub fn coupled_system(&self, force: bool) -> Result<CoupledSystem> {
        self.validate()?;
        let bridge = ModalBridge::new(self.bridge.clone())?;
        CoupledSystem::with_contacts(bridge, self.motion(), self.contacts(force)?)
    }

    /// The monolithic system of this case on the FE bridge of `opts`.
    pub fn fe_coupled_system(&self, force: bool, opts: &FeOptions) -> Result<FeCoupledSystem> {
        self.validate()?;
        let beam = FeBeam::new(&self.bridge, opts)?;
        FeCoupledSystem::with_contacts(beam, self.motion(), self.contacts(force)?)
    }

    /// Moving force amplitude (P, default M g; (M + m_w) g, the axle load, with a wheel).
    pub fn force_amplitude(&self) -> f64 {
        self.force.unwrap_or(self.vehicle.total_mass() * self.g)
    }

    /// Distance from the first to the last contact (m): the axle train's length (`--train`), or
    /// the RailCar train's ([`Scenario::for_kind`]); 0 for one contact.
    pub fn train_length(&self) -> f64 {
        self.train
            .as_ref()
            .map_or(self.contact_extent, Train::length)
    }

    /// The largest static midspan deflection of what crosses (m): P L³/(48 E I) for one load of
    /// `kind` (a vehicle's (M + m_w) g), the train's maximum over its positions for a train.
    pub fn static_deflection(&self, force: bool) -> f64 {
        match &self.train {
            Some(t) => crate::physics::axles::static_midspan_peak(t, &self.bridge),
            None if force => self.bridge.static_midspan(self.force_amplitude()),
            None => self
                .bridge
                .static_midspan(self.vehicle.total_mass() * self.g),
        }
    }

    /// Time at which the (last) contact leaves the span (None when it never moves).
    pub fn exit_time(&self) -> Option<f64> {
        self.motion()
            .time_at(self.bridge.length + self.train_length())
            .filter(|t| *t > 0.0)
    }

    /// This case for the vehicle model `kind`: the extent of its contacts follows it (the
    /// RailCar train's length for [`VehicleKind::RailCar`], else 0).
    pub fn for_kind(mut self, kind: VehicleKind) -> Self {
        self.contact_extent = match kind {
            VehicleKind::RailCar => {
                (self.cars.max(1) - 1) as f64 * self.car_length + self.railcar.wheelbase()
            }
            _ => 0.0,
        };
        self
    }

    /// The monolithic system of this case's RailCar train on `bridge` (modal: `n_modes` modes).
    pub fn railcar_system(&self, bridge: &BridgeKind) -> Result<RailCarSystem> {
        self.validate()?;
        let beam = match bridge {
            BridgeKind::Modal => Beam::Modal(ModalBridge::new(self.bridge.clone())?),
            BridgeKind::Fe(o) => Beam::Fe(FeBeam::new(&self.bridge, o)?),
        };
        RailCarSystem::new(
            beam,
            self.motion(),
            self.railcar.clone(),
            self.cars,
            self.car_length,
            self.g,
        )
    }

    /// Default simulation end: exit time + 2 s of free vibration (20 s when standing still).
    pub fn default_t_end(&self) -> f64 {
        self.exit_time().map(|t| t + 2.0).unwrap_or(20.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn partial_file_takes_defaults_and_unknown_field_is_refused() {
        let sc: Scenario =
            serde_json::from_str(r#"{"bridge": {"n_modes": 5}, "speed_kmh": 60}"#).unwrap();
        assert_eq!(sc.bridge.n_modes, 5);
        assert_eq!(sc.bridge.length, 30.0);
        assert_eq!(sc.speed_kmh, 60.0);
        let e = serde_json::from_str::<Scenario>(r#"{"bridge": {"Ee": 1}}"#)
            .unwrap_err()
            .to_string();
        assert!(e.contains("Ee"), "{e}");
    }

    #[test]
    fn damping_and_stiffness_are_each_given_one_way() {
        let sc = Scenario::from_json(r#"{"bridge": {"zeta": 0.01, "f1": 5}}"#).unwrap();
        assert_eq!((sc.bridge.zeta, sc.bridge.f1), (Some(0.01), Some(5.0)));
        for (json, field) in [
            (r#"{"bridge": {"c": 1000, "zeta": 0.01}}"#, "bridge.zeta"),
            (r#"{"bridge": {"E": 2e11, "f1": 5}}"#, "bridge.f1"),
            (r#"{"bridge": {"I": 0.1, "f1": 5}}"#, "bridge.f1"),
            (r#"{"bridge": {"zeta": 1.2}}"#, "bridge.zeta"),
        ] {
            let e = Scenario::from_json(json).unwrap_err().to_string();
            assert!(e.contains(field), "{json}: {e}");
        }
    }

    #[test]
    fn a_field_of_the_wrong_type_is_named_by_its_path() {
        let e = Scenario::from_json(r#"{"bridge": {"E": "steel"}}"#)
            .unwrap_err()
            .to_string();
        assert!(e.contains("bridge.E:") && e.contains("line 1"), "{e}");
        let e = Scenario::from_json("[1, 2, 3]").unwrap_err().to_string();
        assert!(e.contains("JSON object") && e.contains("array"), "{e}");
    }

    #[test]
    fn a_vehicle_that_never_loads_the_span_is_refused() {
        for (json, field) in [
            (r#"{"x0": 50}"#, "x0"),
            (r#"{"x0": 30}"#, "x0"),
            (r#"{"speed_kmh": 0}"#, "speed_kmh"),
            (r#"{"speed_kmh": 0, "x0": -5}"#, "speed_kmh"),
            (r#"{"P": -1}"#, "P"),
            (r#"{"P": 0}"#, "P"),
        ] {
            let e = Scenario::from_json(json).unwrap_err().to_string();
            assert!(e.contains(&format!("`{field}`")), "{json}: {e}");
        }
        // Standing inside the span, and starting before it, are fine.
        Scenario::from_json(r#"{"speed_kmh": 0, "x0": 15}"#).unwrap();
        Scenario::from_json(r#"{"x0": -20}"#).unwrap();
    }

    #[test]
    fn a_railcar_train_reads_its_fields_and_its_length_follows_the_vehicle() {
        let sc = Scenario::from_json(
            r#"{"railcar": {"M_c": 40000, "L_t": 1.5}, "cars": 3, "car_length": 26.4}"#,
        )
        .unwrap();
        assert_eq!((sc.railcar.m_c, sc.railcar.l_t, sc.cars), (40000.0, 1.5, 3));
        assert_eq!(sc.railcar.k_h, RailCarParams::default().k_h);
        // The last wheelset of the third car is 2 × 26.4 + 2 (8.75 + 1.5) m behind the first.
        let rc = sc.clone().for_kind(VehicleKind::RailCar);
        let v = sc.speed();
        assert!((rc.exit_time().unwrap() - (30.0 + 52.8 + 20.5) / v).abs() < 1e-12);
        assert_eq!(
            sc.for_kind(VehicleKind::Oscillator).exit_time(),
            Some(30.0 / v)
        );
        for (json, field) in [
            (r#"{"railcar": {"M_w": -1}}"#, "railcar.M_w"),
            (r#"{"railcar": {"L_t": 9}}"#, "railcar.L_t"),
            (r#"{"railcar": {"L_c": 70}}"#, "railcar.L_c"),
            (r#"{"cars": 0}"#, "cars"),
            (r#"{"cars": 2, "car_length": 12}"#, "car_length"),
            (r#"{"railcar": {"kh": 1}}"#, "kh"),
        ] {
            let e = Scenario::from_json(json).unwrap_err().to_string();
            assert!(e.contains(field), "{json}: {e}");
        }
    }

    #[test]
    fn non_physical_values_name_their_field() {
        let mut sc = Scenario::default();
        sc.vehicle.stiffness = 0.0;
        assert!(sc.validate().unwrap_err().to_string().contains("vehicle.k"));
        let sc = Scenario {
            speed_kmh: -3.0,
            ..Default::default()
        };
        assert!(sc.validate().unwrap_err().to_string().contains("speed_kmh"));
    }
}
