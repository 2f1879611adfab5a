//! One FMU instance: the model chosen by GUID, the state machine, logging through the importer's
//! callback, its FMU states and every FMI operation in safe Rust (`export.rs` only converts
//! pointers and statuses).

use std::ffi::CString;
use std::sync::OnceLock;

use crate::bridge::BridgeFmu;
use crate::fmustate::{self, Snapshot};
use crate::handles::StateTable;
use crate::model::{all_finite, Model, ModelSnapshot};
use crate::moving_force::MovingForceFmu;
use crate::railcar::RailCarFmu;
use crate::state_machine::{Func, State};
use crate::types::{fmi2CoSimulation, fmi2FMUstate, fmi2Status, fmi2Type, Logger};
use crate::variables::{Causality, Table, VarType, Variability, Variable, VrIndex};
use crate::vehicle::VehicleFmu;
use vbi_core::{Error, Result};

/// GUID of the Bridge FMU (in its modelDescription.xml).
pub const BRIDGE_GUID: &str = "{8c4e1f3a-2b7d-4e59-9a61-0f3c5d7e9b21}";
/// GUID of the Vehicle FMU.
pub const VEHICLE_GUID: &str = "{3d9a7b15-6e2c-4f80-b4a7-1c8e2f6d0a93}";
/// GUID of the MovingForce FMU.
pub const MOVING_FORCE_GUID: &str = "{a71f5c2e-9d34-4b6a-8e05-7b2c9f1d4e68}";
/// GUID of the RailCar FMU.
pub const RAILCAR_GUID: &str = "{5b2e9c4d-7a13-4f6e-8d20-c9e1a3f7b5d4}";

/// The number of contacts of a Bridge, 1..=[`crate::bridge::MAX_CONTACTS`] (checked).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Contacts(u8);

impl Contacts {
    pub const ONE: Contacts = Contacts(1);
    /// `n` contacts; an error naming `contacts` outside 1..=64.
    pub fn new(n: usize) -> Result<Contacts> {
        crate::bridge::check_contacts(n)?;
        Ok(Contacts(n as u8))
    }
    pub fn get(self) -> usize {
        self.0 as usize
    }
}

/// The models served by the one library: the Bridge (with K contacts), the Vehicle, the
/// MovingForce, the RailCar.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ModelKind {
    Bridge(Contacts),
    Vehicle,
    MovingForce,
    RailCar,
}

impl ModelKind {
    /// The FMUs of docs/design.md §2 (the one-contact Bridge).
    pub const ALL: [ModelKind; 4] = [
        ModelKind::Bridge(Contacts::ONE),
        ModelKind::Vehicle,
        ModelKind::MovingForce,
        ModelKind::RailCar,
    ];
    /// The one-contact Bridge.
    pub const BRIDGE: ModelKind = ModelKind::Bridge(Contacts::ONE);

    /// modelIdentifier (and modelName, and the .so file stem): `Bridge` for every K.
    pub fn identifier(self) -> &'static str {
        match self {
            ModelKind::Bridge(_) => "Bridge",
            ModelKind::Vehicle => "Vehicle",
            ModelKind::MovingForce => "MovingForce",
            ModelKind::RailCar => "RailCar",
        }
    }
    /// The .fmu / .xml file stem: the identifier, `Bridge4` for a Bridge of 4 contacts.
    pub fn file_stem(self) -> String {
        match self {
            ModelKind::Bridge(c) if c.get() > 1 => format!("Bridge{}", c.get()),
            k => k.identifier().to_string(),
        }
    }
    pub fn guid(self) -> &'static str {
        match self {
            ModelKind::Bridge(c) => bridge_guid(c.get()),
            ModelKind::Vehicle => VEHICLE_GUID,
            ModelKind::MovingForce => MOVING_FORCE_GUID,
            ModelKind::RailCar => RAILCAR_GUID,
        }
    }
    pub fn from_guid(guid: &str) -> Option<ModelKind> {
        if let Some(k) = ModelKind::ALL.into_iter().find(|k| k.guid() == guid) {
            return Some(k);
        }
        let n = guid
            .strip_prefix(BRIDGE_GUID_PREFIX)?
            .strip_suffix('}')
            .filter(|h| h.len() == 4)
            .and_then(|h| usize::from_str_radix(h, 16).ok())?;
        let c = Contacts::new(n).ok().filter(|c| c.get() > 1)?;
        (bridge_guid(c.get()) == guid).then_some(ModelKind::Bridge(c))
    }
    pub fn table(self) -> Table {
        match self {
            ModelKind::Bridge(c) => {
                crate::bridge::table(c.get()).expect("Contacts is a valid contact count")
            }
            ModelKind::Vehicle => Table(crate::vehicle::VARIABLES),
            ModelKind::MovingForce => Table(crate::moving_force::VARIABLES),
            ModelKind::RailCar => Table(&crate::railcar::VARIABLES),
        }
    }
    pub fn new_model(self) -> AnyModel {
        match self {
            ModelKind::Bridge(c) => AnyModel::Bridge(
                BridgeFmu::with_contacts(c.get()).expect("Contacts is a valid contact count"),
            ),
            ModelKind::Vehicle => AnyModel::Vehicle(VehicleFmu::new()),
            ModelKind::MovingForce => AnyModel::MovingForce(MovingForceFmu::new()),
            ModelKind::RailCar => AnyModel::RailCar(RailCarFmu::new()),
        }
    }
}

/// The Bridge GUIDs of K > 1 contacts: this prefix, K as four hex digits, `}`.
const BRIDGE_GUID_PREFIX: &str = "{8c4e1f3a-2b7d-4e59-9a61-0f3c5d7e";

/// GUID of the Bridge with `k` contacts (1..=64, clamped): [`BRIDGE_GUID`] for one contact
/// (today's), `{8c4e1f3a-2b7d-4e59-9a61-0f3c5d7e00KK}` (K in hex) for K > 1. Static text: the
/// library holds no heap memory of its own.
pub fn bridge_guid(k: usize) -> &'static str {
    const fn hex(d: usize) -> u8 {
        b"0123456789abcdef"[d & 15]
    }
    /// The GUIDs' bytes, `BRIDGE_GUID_PREFIX` + 4 hex digits + `}` (38 bytes each).
    const ALL: [[u8; 38]; crate::bridge::MAX_CONTACTS] = {
        let p = BRIDGE_GUID_PREFIX.as_bytes();
        let mut all = [[0u8; 38]; crate::bridge::MAX_CONTACTS];
        let mut k = 0;
        while k < crate::bridge::MAX_CONTACTS {
            let mut i = 0;
            while i < p.len() {
                all[k][i] = p[i];
                i += 1;
            }
            let n = k + 1;
            all[k][33] = hex(n >> 12);
            all[k][34] = hex(n >> 8);
            all[k][35] = hex(n >> 4);
            all[k][36] = hex(n);
            all[k][37] = b'}';
            k += 1;
        }
        all
    };
    static GUIDS: [[u8; 38]; crate::bridge::MAX_CONTACTS] = ALL;
    match k {
        0 | 1 => BRIDGE_GUID,
        k => std::str::from_utf8(&GUIDS[k.min(crate::bridge::MAX_CONTACTS) - 1])
            .unwrap_or(BRIDGE_GUID),
    }
}

/// One of the three models. An enum rather than `Box<dyn Model>` so that each FMI call
/// dispatches once and the model's code inlines into it (the per-call cost is most of a
/// co-simulation step for these small models). One per instance: the variants' sizes differ
/// (the Bridge holds its dynamics inline) and that costs nothing worth a box.
#[allow(clippy::large_enum_variant)]
pub enum AnyModel {
    Bridge(BridgeFmu),
    Vehicle(VehicleFmu),
    MovingForce(MovingForceFmu),
    RailCar(RailCarFmu),
}

/// `$e` with `$m` bound to the model inside `$self`.
macro_rules! each {
    ($self:expr, $m:ident => $e:expr) => {
        match $self {
            AnyModel::Bridge($m) => $e,
            AnyModel::Vehicle($m) => $e,
            AnyModel::MovingForce($m) => $e,
            AnyModel::RailCar($m) => $e,
        }
    };
}

impl AnyModel {
    /// `fmi2DoStep` with one dispatch: the model's time set to `t`, the step of length `h`,
    /// then the model's messages about it moved into `log`.
    #[inline]
    fn step_from(&mut self, t: f64, h: f64, log: &mut Vec<crate::adapter::LogLine>) -> Result<()> {
        each!(self, m => {
            m.set_time(t);
            m.do_step(h)?;
            m.drain_log(log);
            Ok(())
        })
    }
}

impl Model for AnyModel {
    #[inline]
    fn table(&self) -> Table {
        each!(self, m => m.table())
    }
    #[inline]
    fn time(&self) -> f64 {
        each!(self, m => m.time())
    }
    #[inline]
    fn set_time(&mut self, t: f64) {
        each!(self, m => m.set_time(t))
    }
    #[inline]
    fn get_real(&self, vr: u32) -> Result<f64> {
        each!(self, m => m.get_real(vr))
    }
    #[inline]
    fn check_real(&self, vr: u32, v: f64) -> Result<()> {
        each!(self, m => m.check_real(vr, v))
    }
    #[inline]
    fn set_real(&mut self, vr: u32, v: f64) -> Result<()> {
        each!(self, m => m.set_real(vr, v))
    }
    #[inline]
    fn get_reals(&self, vrs: &[u32], out: &mut [f64]) -> Result<()> {
        each!(self, m => m.get_reals(vrs, out))
    }
    #[inline]
    fn get_finite_outputs(&self, vrs: &[u32], out: &mut [f64]) -> bool {
        each!(self, m => m.get_finite_outputs(vrs, out))
    }
    #[inline]
    fn check_reals(&self, vrs: &[u32], vals: &[f64]) -> std::result::Result<(), (usize, Error)> {
        each!(self, m => m.check_reals(vrs, vals))
    }
    #[inline]
    fn set_reals(&mut self, vrs: &[u32], vals: &[f64]) -> Result<()> {
        each!(self, m => m.set_reals(vrs, vals))
    }
    #[inline]
    fn set_inputs(&mut self, vrs: &[u32], vals: &[f64]) -> bool {
        each!(self, m => m.set_inputs(vrs, vals))
    }
    #[inline]
    fn get_integer(&self, vr: u32) -> Result<i32> {
        each!(self, m => m.get_integer(vr))
    }
    #[inline]
    fn check_integer(&self, vr: u32, v: i32) -> Result<()> {
        each!(self, m => m.check_integer(vr, v))
    }
    #[inline]
    fn set_integer(&mut self, vr: u32, v: i32) -> Result<()> {
        each!(self, m => m.set_integer(vr, v))
    }
    #[inline]
    fn set_input_derivative(&mut self, vr: u32, order: i32, v: f64) -> Result<()> {
        each!(self, m => m.set_input_derivative(vr, order, v))
    }
    #[inline]
    fn set_input_derivatives(&mut self, vrs: &[u32], orders: &[i32], vals: &[f64]) -> bool {
        each!(self, m => m.set_input_derivatives(vrs, orders, vals))
    }
    #[inline]
    fn output_derivative(&self, vr: u32, order: i32) -> Result<f64> {
        each!(self, m => m.output_derivative(vr, order))
    }
    #[inline]
    fn do_step(&mut self, h: f64) -> Result<()> {
        each!(self, m => m.do_step(h))
    }
    fn provides_directional_derivative(&self) -> bool {
        each!(self, m => m.provides_directional_derivative())
    }
    fn directional_derivative(
        &mut self,
        unknowns: &[u32],
        knowns: &[u32],
        dv_known: &[f64],
        dv_unknown: &mut [f64],
    ) -> Result<()> {
        each!(self, m => m.directional_derivative(unknowns, knowns, dv_known, dv_unknown))
    }
    fn ready(&self) -> Result<()> {
        each!(self, m => m.ready())
    }
    fn drain_log(&mut self, out: &mut Vec<crate::adapter::LogLine>) {
        each!(self, m => m.drain_log(out))
    }
    fn nonfinite_output(&self) -> Option<(&'static str, f64)> {
        each!(self, m => m.nonfinite_output())
    }
    fn snapshot(&self) -> ModelSnapshot {
        each!(self, m => m.snapshot())
    }
    fn snapshot_into(&self, s: &mut ModelSnapshot) {
        each!(self, m => m.snapshot_into(s))
    }
    fn restore(&mut self, s: &ModelSnapshot) -> Result<()> {
        each!(self, m => m.restore(s))
    }
    fn reset(&mut self) {
        each!(self, m => m.reset())
    }
}

/// Log categories declared in every modelDescription.xml (name, description).
pub const LOG_CATEGORIES: &[(&str, &str)] = &[
    (
        "logEvents",
        "Instantiation, mode changes, steps and state save/restore",
    ),
    ("logCalls", "Every FMI function call"),
    ("logStatusWarning", "Messages returned with fmi2Warning"),
    ("logStatusDiscard", "Messages returned with fmi2Discard"),
    ("logStatusError", "Messages returned with fmi2Error"),
    ("logStatusFatal", "Messages returned with fmi2Fatal"),
    ("logAll", "All of the above"),
];

/// Categories on by default: the status messages (as the Reference FMUs do); `loggingOn` adds
/// `logEvents`; `fmi2SetDebugLogging` can switch any of them.
const DEFAULT_MASK: u32 = cat_bit("logStatusWarning")
    | cat_bit("logStatusDiscard")
    | cat_bit("logStatusError")
    | cat_bit("logStatusFatal");

const fn str_eq(a: &str, b: &str) -> bool {
    let (a, b) = (a.as_bytes(), b.as_bytes());
    if a.len() != b.len() {
        return false;
    }
    let mut i = 0;
    while i < a.len() {
        if a[i] != b[i] {
            return false;
        }
        i += 1;
    }
    true
}

const fn cat_bit(name: &str) -> u32 {
    let mut i = 0;
    while i < LOG_CATEGORIES.len() {
        if str_eq(LOG_CATEGORIES[i].0, name) {
            return 1 << i;
        }
        i += 1;
    }
    0
}

const ALL_CATEGORIES: u32 = (1 << LOG_CATEGORIES.len()) - 1;

/// `fmi2GetReal` reads up to this many values through a stack buffer (more through the heap;
/// the exchange of a step reads a few values per call, and a small buffer is cheap to clear).
pub const GET_BUFFER: usize = 8;

/// The buffer of a read of more than [`GET_BUFFER`] values (out of the common path's code).
#[cold]
#[inline(never)]
fn heap_buffer(n: usize) -> Vec<f64> {
    vec![0.0; n]
}

/// Relative tolerance on the communication point and the stop time.
pub const TIME_RTOL: f64 = 1e-9;

/// The modelIdentifier this library file serves, from its own file name: as
/// `binaries/linux64/Bridge.so` of Bridge.fmu it serves only the models whose modelIdentifier is
/// `Bridge` (every Bridge GUID); under any other name (`libvbi_fmu.so`, or a program linking this
/// crate) it serves every model.
pub fn served_identifier() -> Option<&'static str> {
    static SERVED: OnceLock<Option<&'static str>> = OnceLock::new();
    *SERVED.get_or_init(|| own_file_name().and_then(|n| identifier_of_file(&n)))
}

/// The modelIdentifier named by a binary's file name (`Bridge.so` → `Bridge`), if any.
pub fn identifier_of_file(file_name: &str) -> Option<&'static str> {
    let stem = [".so", ".dylib", ".dll"]
        .iter()
        .find_map(|ext| file_name.strip_suffix(ext))?;
    ModelKind::ALL
        .iter()
        .map(|k| k.identifier())
        .find(|id| *id == stem)
}

/// The file name of the binary that holds this code (dladdr on one of its functions).
#[cfg(unix)]
fn own_file_name() -> Option<String> {
    let here = served_identifier as fn() -> Option<&'static str> as *const libc::c_void;
    // SAFETY: dladdr only reads its own tables for the address and fills `info`, a plain C
    // struct that may start zeroed; dli_fname, when set, is a NUL-terminated path owned by the
    // dynamic loader for as long as the library stays loaded.
    unsafe {
        let mut info: libc::Dl_info = std::mem::zeroed();
        if libc::dladdr(here, &mut info) == 0 || info.dli_fname.is_null() {
            return None;
        }
        let path = std::ffi::CStr::from_ptr(info.dli_fname).to_string_lossy();
        let name = std::path::Path::new(&*path).file_name()?;
        Some(name.to_string_lossy().into_owned())
    }
}

#[cfg(not(unix))]
fn own_file_name() -> Option<String> {
    None
}

/// The model of `guid` if a binary serving `served` (see [`served_identifier`]) may
/// instantiate it, else the reason it may not.
pub fn kind_for_guid(guid: &str, served: Option<&str>) -> std::result::Result<ModelKind, String> {
    let serves = |k: &ModelKind| served.is_none_or(|s| k.identifier() == s);
    let list: Vec<String> = ModelKind::ALL
        .iter()
        .filter(|k| serves(k))
        .map(|k| format!("{} {}", k.identifier(), k.guid()))
        .collect();
    match ModelKind::from_guid(guid) {
        Some(k) if serves(&k) => Ok(k),
        Some(k) => Err(format!(
            "fmuGUID {guid:?} is the GUID of model {id}, but this binary is {s}.so, the binary \
             of {s}.fmu, which serves only {list}; load {id}.fmu's own binary for {id}",
            id = k.identifier(),
            s = served.unwrap_or("?"),
            list = list.join(", ")
        )),
        None => Err(format!(
            "unknown fmuGUID {guid:?}; this library serves {}",
            list.join(", ")
        )),
    }
}

/// An FMU instance.
pub struct Instance {
    pub kind: ModelKind,
    guid: &'static str,
    logger: Logger,
    log_mask: u32,
    pub state: State,
    model: AnyModel,
    /// The model's variables by value reference (the table is the same for every model of a kind).
    vars: VrIndex,
    stop_time: Option<f64>,
    /// The FMU states of this instance (freed with it).
    states: StateTable,
    /// The model's messages about the last step, before they are logged (kept empty).
    lines: Vec<crate::adapter::LogLine>,
    /// Test hook: the next `fmi2DoStep` panics (exists only in the crate's unit tests).
    #[cfg(test)]
    panic_next_step: bool,
}

impl Instance {
    /// fmi2Instantiate in safe Rust: checks the name, the type and the GUID (see
    /// [`kind_for_guid`]); each refusal is logged through `logger`.
    pub fn instantiate(
        name: Option<&str>,
        fmu_type: fmi2Type,
        guid: Option<&str>,
        logger: Logger,
        logging_on: bool,
    ) -> Result<Box<Instance>> {
        let refuse = |msg: String| {
            logger.log(
                fmi2Status::fmi2Error,
                "logStatusError",
                &format!("fmi2Instantiate: {msg}"),
            );
            Err(Error::Fmi(msg))
        };
        match name {
            None => return refuse("instanceName is NULL".into()),
            Some("") => return refuse("instanceName is empty".into()),
            Some(_) => {}
        }
        if fmu_type != fmi2CoSimulation {
            return refuse(format!(
                "fmuType {fmu_type} is not supported: these FMUs are Co-Simulation only \
                 (fmi2CoSimulation = 1)"
            ));
        }
        let Some(guid) = guid else {
            return refuse("fmuGUID is NULL".into());
        };
        match kind_for_guid(guid, served_identifier()) {
            Ok(kind) => Ok(Box::new(Instance::new(kind, logger, logging_on))),
            Err(msg) => refuse(msg),
        }
    }

    /// A new instance of `kind`.
    pub fn new(kind: ModelKind, logger: Logger, logging_on: bool) -> Self {
        let model = kind.new_model();
        let mut log_mask = DEFAULT_MASK;
        if logging_on {
            log_mask |= cat_bit("logEvents");
        }
        let vars = VrIndex::new(model.table());
        let inst = Instance {
            kind,
            guid: kind.guid(),
            logger,
            log_mask,
            state: State::Instantiated,
            model,
            vars,
            stop_time: None,
            states: StateTable::default(),
            lines: Vec::new(),
            #[cfg(test)]
            panic_next_step: false,
        };
        inst.event(&format!(
            "fmi2Instantiate: {} instance {:?} created",
            kind.identifier(),
            inst.logger.instance_name()
        ));
        inst
    }

    /// The log line of fmi2FreeInstance (the instance is dropped right after).
    pub fn free_event(&self) {
        let n = self.states.len();
        if n == 0 {
            self.event("fmi2FreeInstance: instance freed");
        } else {
            self.event(&format!(
                "fmi2FreeInstance: instance freed with the {n} FMU state(s) not freed by \
                 fmi2FreeFMUstate"
            ));
        }
    }

    /// Test hook: the next `fmi2DoStep` panics.
    #[cfg(test)]
    pub fn panic_in_next_step(&mut self) {
        self.panic_next_step = true;
    }

    /// Logs `msg` under `category` when that category is on.
    pub fn log(&self, status: fmi2Status, category: &str, msg: &str) {
        if self.log_mask & cat_bit(category) != 0 {
            self.logger.log(status, category, msg);
        }
    }
    /// Logs an error message (`logStatusError`).
    pub fn log_error(&self, msg: &str) {
        self.log(fmi2Status::fmi2Error, "logStatusError", msg);
    }
    /// Logs an event (`logEvents`).
    pub fn event(&self, msg: &str) {
        self.log(fmi2Status::fmi2OK, "logEvents", msg);
    }
    /// True when `logEvents` messages are logged (so that a message is formatted only then).
    #[inline]
    pub fn logs_events(&self) -> bool {
        self.log_mask & cat_bit("logEvents") != 0
    }
    /// Logs a call (`logCalls`).
    #[inline]
    pub fn call(&self, f: Func) {
        const LOG_CALLS: u32 = cat_bit("logCalls");
        if self.log_mask & LOG_CALLS != 0 {
            self.log_call(f);
        }
    }

    #[cold]
    fn log_call(&self, f: Func) {
        self.logger.log(
            fmi2Status::fmi2OK,
            "logCalls",
            &format!("{} called", f.name()),
        );
    }

    /// Checks the state machine for `f`.
    #[inline]
    pub fn check_state(&self, f: Func) -> Result<()> {
        if f.allowed_in(self.state) {
            Ok(())
        } else {
            Err(self.not_allowed(f))
        }
    }

    #[cold]
    fn not_allowed(&self, f: Func) -> Error {
        Error::Fmi(format!(
            "{} is not allowed in state '{}'",
            f.name(),
            self.state.name()
        ))
    }

    pub fn time(&self) -> f64 {
        self.model.time()
    }

    pub fn set_debug_logging(&mut self, on: bool, categories: &[String]) -> Result<()> {
        if categories.is_empty() {
            self.log_mask = if on { ALL_CATEGORIES } else { 0 };
            return Ok(());
        }
        let mut mask = 0;
        for c in categories {
            let b = cat_bit(c);
            if b == 0 {
                return Err(Error::Fmi(format!(
                    "fmi2SetDebugLogging: unknown log category {c:?}"
                )));
            }
            mask |= if b == cat_bit("logAll") {
                ALL_CATEGORIES
            } else {
                b
            };
        }
        if on {
            self.log_mask |= mask;
        } else {
            self.log_mask &= !mask;
        }
        Ok(())
    }

    pub fn setup_experiment(
        &mut self,
        tolerance: Option<f64>,
        start: f64,
        stop: Option<f64>,
    ) -> Result<()> {
        if !start.is_finite() {
            return Err(Error::Fmi(format!(
                "fmi2SetupExperiment: startTime must be finite, got {start}"
            )));
        }
        if let Some(tol) = tolerance {
            if !(tol.is_finite() && tol > 0.0) {
                return Err(Error::Fmi(format!(
                    "fmi2SetupExperiment: tolerance must be finite and > 0, got {tol}"
                )));
            }
        }
        if let Some(s) = stop {
            if !(s.is_finite() && s > start) {
                return Err(Error::Fmi(format!(
                    "fmi2SetupExperiment: stopTime must be finite and > startTime = {start}, got {s}"
                )));
            }
        }
        self.model.set_time(start);
        self.stop_time = stop;
        self.event(&format!(
            "fmi2SetupExperiment: start {start} s, stop {}",
            stop.map_or("undefined".to_string(), |s| format!("{s} s"))
        ));
        Ok(())
    }

    pub fn enter_initialization_mode(&mut self) -> Result<()> {
        self.state = State::InitializationMode;
        self.event("entered initialization mode");
        Ok(())
    }

    pub fn exit_initialization_mode(&mut self) -> Result<()> {
        self.model.ready()?;
        self.check_outputs_finite()?;
        self.state = State::StepComplete;
        self.event("exited initialization mode");
        Ok(())
    }

    pub fn terminate(&mut self) -> Result<()> {
        self.state = State::Terminated;
        self.event("terminated");
        Ok(())
    }

    pub fn reset(&mut self) -> Result<()> {
        self.model.reset();
        self.stop_time = None;
        self.state = State::Instantiated;
        self.event("reset to the instantiated state");
        Ok(())
    }

    #[inline]
    fn var(&self, vr: u32, ty: VarType) -> Result<&'static Variable> {
        match self.vars.get(vr) {
            Some(v) if v.ty == ty => Ok(v),
            other => Err(wrong_var(vr, other, ty)),
        }
    }

    /// May the variable `vr` of type `ty` be set in the current state?
    #[inline]
    fn check_settable(&self, vr: u32, ty: VarType) -> Result<&'static Variable> {
        let v = self.var(vr, ty)?;
        // The common case (an input between steps) without the full table below.
        if v.causality == Causality::Input && self.state == State::StepComplete {
            return Ok(v);
        }
        self.check_settable_slow(v)
    }

    #[inline(never)]
    fn check_settable_slow(&self, v: &'static Variable) -> Result<&'static Variable> {
        let ok = match (v.causality, v.variability) {
            (Causality::Parameter, Variability::Fixed) => {
                matches!(self.state, State::Instantiated | State::InitializationMode)
            }
            (Causality::Parameter, Variability::Tunable) | (Causality::Input, _) => matches!(
                self.state,
                State::Instantiated | State::InitializationMode | State::StepComplete
            ),
            _ => false,
        };
        if !ok {
            let why = match v.causality {
                Causality::Output | Causality::Local => {
                    format!("{} is an {} and cannot be set", v.name, v.causality.xml())
                }
                _ => format!(
                    "{} is a fixed parameter and cannot be set in state '{}' (only after \
                     instantiation and in initialization mode)",
                    v.name,
                    self.state.name()
                ),
            };
            return Err(Error::Fmi(why));
        }
        Ok(v)
    }

    /// Values of Real variables, all or nothing. A value that is not finite (an output of a
    /// state that overflowed) is refused and puts the instance in the error state: the steps
    /// check only the few state values, every output is checked here, where it is read.
    ///
    /// `out` is written only on success: outputs of a model whose outputs are all finite go
    /// straight into `out` (the exchange's reads); other reads go through a buffer on the stack
    /// (or the heap for more than [`GET_BUFFER`] values) and are copied out once all are
    /// checked.
    #[inline]
    pub fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) -> Result<()> {
        if self.model.get_finite_outputs(vrs, out) {
            return Ok(());
        }
        // The model refuses a value reference that is not a Real variable; the error then
        // names the variable.
        self.read_checked(vrs, out, "", |m, vrs, buf| m.get_reals(vrs, buf))
            .map_err(|e| self.wrong_type(vrs, VarType::Real).unwrap_or(e))
    }

    /// The error for the first of `vrs` that is not a variable of type `ty`, if any.
    #[cold]
    fn wrong_type(&self, vrs: &[u32], ty: VarType) -> Option<Error> {
        vrs.iter().find_map(|&vr| self.var(vr, ty).err())
    }

    /// Fills a buffer by `fill` (on the stack for up to [`GET_BUFFER`] values), refuses a
    /// non-finite value (see [`Instance::get_real`]) and copies into `out` only on success.
    #[inline]
    fn read_checked(
        &mut self,
        vrs: &[u32],
        out: &mut [f64],
        what: &str,
        fill: impl FnOnce(&AnyModel, &[u32], &mut [f64]) -> Result<()>,
    ) -> Result<()> {
        let n = vrs.len().min(out.len());
        let (vrs, out) = (&vrs[..n], &mut out[..n]);
        if n > GET_BUFFER {
            return self.read_through(&mut heap_buffer(n), vrs, out, what, fill);
        }
        let mut stack = [0.0; GET_BUFFER];
        self.read_through(&mut stack[..n], vrs, out, what, fill)
    }

    /// Fills `buf` by `fill`, refuses a non-finite value, then copies into `out` (always
    /// inlined: called for the stack and the heap buffer, it would otherwise stay a call on the
    /// common path of every fmi2GetReal).
    #[inline(always)]
    fn read_through(
        &mut self,
        buf: &mut [f64],
        vrs: &[u32],
        out: &mut [f64],
        what: &str,
        fill: impl FnOnce(&AnyModel, &[u32], &mut [f64]) -> Result<()>,
    ) -> Result<()> {
        fill(&self.model, vrs, buf)?;
        self.refuse_nonfinite(vrs, buf, what)?;
        out.copy_from_slice(buf);
        Ok(())
    }

    /// Error (and the error state) for the first non-finite value in `vals`.
    #[inline]
    fn refuse_nonfinite(&mut self, vrs: &[u32], vals: &[f64], what: &str) -> Result<()> {
        if all_finite(vals) {
            return Ok(());
        }
        Err(self.nonfinite_error(vrs, vals, what))
    }

    #[cold]
    fn nonfinite_error(&mut self, vrs: &[u32], vals: &[f64], what: &str) -> Error {
        let (vr, x) = vrs
            .iter()
            .zip(vals)
            .find(|(_, x)| !x.is_finite())
            .map(|(&vr, &x)| (vr, x))
            .unwrap_or((0, f64::NAN));
        let name = self.vars.get(vr).map_or("?", |v| v.name);
        self.state = State::Error;
        Error::Solver(format!("{what}{name} is {x}"))
    }

    pub fn get_integer(&self, vrs: &[u32], out: &mut [i32]) -> Result<()> {
        for &vr in vrs {
            self.var(vr, VarType::Integer)?;
        }
        for (o, &vr) in out.iter_mut().zip(vrs) {
            *o = self.model.get_integer(vr)?;
        }
        Ok(())
    }

    /// Sets Real variables: every value checked first (settable now, finite, physical), then all
    /// applied, so a refused call changes nothing.
    ///
    /// Inputs accept every finite value in every state where `fmi2SetReal` is allowed, so a call
    /// of finite values for inputs only (the exchange of a co-simulation step) goes straight to
    /// the model, which sets them or, for any other variable, changes nothing; everything else
    /// takes the checked path.
    #[inline]
    pub fn set_real(&mut self, vrs: &[u32], vals: &[f64]) -> Result<()> {
        if Func::SetReal.allowed_in(self.state)
            && all_finite(vals)
            && self.model.set_inputs(vrs, vals)
        {
            return Ok(());
        }
        self.set_real_checked(vrs, vals)
    }

    /// [`Instance::set_real`] with each value checked, and the refusal naming the variable.
    #[inline(never)]
    fn set_real_checked(&mut self, vrs: &[u32], vals: &[f64]) -> Result<()> {
        for (&vr, &v) in vrs.iter().zip(vals) {
            let var = self.check_settable(vr, VarType::Real)?;
            if !v.is_finite() {
                return Err(not_finite(var, v));
            }
        }
        if let Err((i, e)) = self.model.check_reals(vrs, vals) {
            let name = self.vars.get(vrs[i]).map_or("?", |v| v.name);
            return Err(Error::Fmi(format!("{name}: {e}")));
        }
        self.model.set_reals(vrs, vals)
    }

    pub fn set_integer(&mut self, vrs: &[u32], vals: &[i32]) -> Result<()> {
        for (&vr, &v) in vrs.iter().zip(vals) {
            let var = self.check_settable(vr, VarType::Integer)?;
            self.model
                .check_integer(vr, v)
                .map_err(|e| Error::Fmi(format!("{}: {e}", var.name)))?;
        }
        for (&vr, &v) in vrs.iter().zip(vals) {
            self.model.set_integer(vr, v)?;
        }
        Ok(())
    }

    /// `fmi2SetRealInputDerivatives`: finite values of order 1 or 2 for inputs, all or nothing
    /// (the model checks the value references and orders before it sets any).
    #[inline]
    pub fn set_input_derivatives(
        &mut self,
        vrs: &[u32],
        orders: &[i32],
        vals: &[f64],
    ) -> Result<()> {
        if all_finite(vals) && self.model.set_input_derivatives(vrs, orders, vals) {
            return Ok(());
        }
        Err(self.input_derivative_error(vrs, orders, vals))
    }

    /// Why [`Instance::set_input_derivatives`] refused, naming the first variable at fault.
    #[cold]
    fn input_derivative_error(&self, vrs: &[u32], orders: &[i32], vals: &[f64]) -> Error {
        for ((&vr, &o), &v) in vrs.iter().zip(orders).zip(vals) {
            let var = match self.var(vr, VarType::Real) {
                Ok(var) => var,
                Err(e) => return e,
            };
            if var.causality != Causality::Input || !(o == 1 || o == 2) || !v.is_finite() {
                return bad_input_derivative(var, o, v);
            }
        }
        Error::Fmi("fmi2SetRealInputDerivatives: refused by the model".into())
    }

    pub fn get_output_derivatives(
        &mut self,
        vrs: &[u32],
        orders: &[i32],
        out: &mut [f64],
    ) -> Result<()> {
        for (&vr, &o) in vrs.iter().zip(orders) {
            let var = self.var(vr, VarType::Real)?;
            if var.causality != Causality::Output {
                return Err(Error::Fmi(format!(
                    "{} is not an output; derivatives are provided for outputs",
                    var.name
                )));
            }
            crate::model::check_order(o)?;
        }
        self.read_checked(vrs, out, "derivative of ", |m, vrs, buf| {
            for ((o, &vr), &ord) in buf.iter_mut().zip(vrs).zip(orders) {
                *o = m.output_derivative(vr, ord)?;
            }
            Ok(())
        })
    }

    /// `fmi2GetDirectionalDerivative` (the step-response convention of [`crate::adapter`]):
    /// finite seeds for inputs, derivatives of outputs; `dv_unknown` is written only when every
    /// value is finite.
    pub fn directional_derivative(
        &mut self,
        unknowns: &[u32],
        knowns: &[u32],
        dv_known: &[f64],
        dv_unknown: &mut [f64],
    ) -> Result<()> {
        for (&vr, &dv) in knowns.iter().zip(dv_known) {
            let var = self.var(vr, VarType::Real)?;
            if var.causality != Causality::Input || !dv.is_finite() {
                return Err(Error::Fmi(format!(
                    "fmi2GetDirectionalDerivative: vKnown {} (dvKnown {dv}) must be a Real input with a finite seed",
                    var.name
                )));
            }
        }
        for &vr in unknowns {
            let var = self.var(vr, VarType::Real)?;
            if var.causality != Causality::Output {
                return Err(Error::Fmi(format!(
                    "fmi2GetDirectionalDerivative: vUnknown {} is not an output",
                    var.name
                )));
            }
        }
        let mut buf = vec![0.0; dv_unknown.len()];
        self.model
            .directional_derivative(unknowns, knowns, dv_known, &mut buf)?;
        self.refuse_nonfinite(unknowns, &buf, "directional derivative of ")?;
        dv_unknown.copy_from_slice(&buf);
        Ok(())
    }

    fn check_outputs_finite(&self) -> Result<()> {
        match self.model.nonfinite_output() {
            None => Ok(()),
            Some((name, x)) => Err(Error::Solver(format!("output {name} is {x}"))),
        }
    }

    /// `fmi2DoStep`: checks the communication point (relative tolerance [`TIME_RTOL`]), the step
    /// size and the stop time, then advances the model exactly over the step.
    pub fn do_step(&mut self, t: f64, h: f64, no_set_prior: bool) -> Result<()> {
        // (Each check is one comparison that NaN and the infinities fail.)
        if !(h > 0.0 && h < f64::INFINITY) {
            return Err(Error::Fmi(format!(
                "fmi2DoStep: communicationStepSize must be finite and > 0, got {h}"
            )));
        }
        let now = self.model.time();
        let at_now = (t - now).abs() <= TIME_RTOL * (now.abs() + h);
        if !at_now {
            return Err(Error::Fmi(format!(
                "fmi2DoStep: currentCommunicationPoint {t} s is not the FMU's time {now} s"
            )));
        }
        if let Some(stop) = self.stop_time {
            if t + h > stop + TIME_RTOL * (stop.abs() + h) {
                return Err(Error::Fmi(format!(
                    "fmi2DoStep: step to {} s passes the stop time {stop} s",
                    t + h
                )));
            }
        }
        // The saved states stay valid whatever the master promises: a state is a deep copy.
        let _ = no_set_prior;
        #[cfg(test)]
        if std::mem::take(&mut self.panic_next_step) {
            panic!("test hook: panic injected in fmi2DoStep");
        }
        // From the master's communication point (within TIME_RTOL of the model's time) to t + h;
        // what happened inside the step (a wheel lost contact at a time) as log lines, moved
        // into the instance's own buffer (no allocation) and logged out of the common path.
        if let Err(e) = self.model.step_from(t, h, &mut self.lines) {
            self.state = State::Error;
            return Err(e);
        }
        if !self.lines.is_empty() {
            self.log_model_messages();
        }
        // The model has checked its state; the outputs are checked where they are read
        // (`get_real`), so a step does not evaluate them all once more.
        Ok(())
    }

    /// Logs what the model reported about the step (a loss of contact) and empties the buffer.
    #[cold]
    #[inline(never)]
    fn log_model_messages(&mut self) {
        let lines = std::mem::take(&mut self.lines);
        for l in &lines {
            if l.warning {
                self.log(fmi2Status::fmi2Warning, "logStatusWarning", &l.text);
            } else {
                self.event(&l.text);
            }
        }
        // The buffer's memory back, for the next step's messages.
        self.lines = lines;
        self.lines.clear();
    }

    fn snapshot(&self) -> Snapshot {
        Snapshot {
            guid: self.guid.to_string(),
            state: self.state,
            stop_time: self.stop_time,
            model: self.model.snapshot(),
        }
    }

    /// Restores a snapshot of the same model (refused for another model's).
    fn restore(&mut self, s: &Snapshot) -> Result<()> {
        if s.guid != self.guid {
            return Err(Error::Fmi(format!(
                "FMU state of model {} cannot be restored into {} ({})",
                s.guid,
                self.kind.identifier(),
                self.guid
            )));
        }
        if matches!(s.state, State::Fatal | State::StepInProgress) {
            return Err(Error::Fmi("FMU state has an invalid machine state".into()));
        }
        // In place: the model's restore changes nothing unless it succeeds (and keeps its
        // physics when the parameters are those it has, so a rollback per macro step is cheap).
        self.model.restore(&s.model)?;
        self.stop_time = s.stop_time;
        self.state = s.state;
        if self.logs_events() {
            self.event(&format!(
                "FMU state restored at t = {} s",
                self.model.time()
            ));
        }
        Ok(())
    }

    /// Stores `s` as a new state (`into` NULL) or over the live state `into`; its token.
    fn store_state(&mut self, into: fmi2FMUstate, s: Snapshot) -> Result<fmi2FMUstate> {
        if into.is_null() {
            return self.states.insert(s);
        }
        self.states.replace(into, s)?;
        Ok(into)
    }

    /// `fmi2GetFMUstate`: the current state into a new state or over the live state `into`
    /// (overwritten in place, reusing its memory).
    pub fn save_state(&mut self, into: fmi2FMUstate) -> Result<fmi2FMUstate> {
        let token = match into.is_null() {
            true => self.store_state(into, self.snapshot())?,
            false => {
                let s = self.states.get_mut(into)?;
                (s.state, s.stop_time) = (self.state, self.stop_time);
                self.model.snapshot_into(&mut s.model);
                into
            }
        };
        if self.logs_events() {
            self.event(&format!("FMU state saved at t = {} s", self.time()));
        }
        Ok(token)
    }

    /// `fmi2SetFMUstate`.
    pub fn restore_state(&mut self, token: fmi2FMUstate) -> Result<()> {
        // The table lends the state while the instance restores from it.
        let s = self.states.take(token)?;
        let r = self.restore(&s);
        self.states.put_back(token, s);
        r
    }

    /// `fmi2FreeFMUstate` of a live state.
    pub fn free_state(&mut self, token: fmi2FMUstate) -> Result<()> {
        self.states.remove(token)
    }

    /// How many FMU states of this instance are alive (not yet freed).
    pub fn live_states(&self) -> usize {
        self.states.len()
    }

    /// The bytes of a live state (`fmi2SerializeFMUstate`).
    pub fn serialize_state(&self, token: fmi2FMUstate) -> Result<Vec<u8>> {
        fmustate::to_bytes(self.states.get(token)?)
    }

    /// `fmi2DeSerializeFMUstate`: bytes of this model into a new state or over the live state
    /// `into`.
    pub fn deserialize_state(&mut self, bytes: &[u8], into: fmi2FMUstate) -> Result<fmi2FMUstate> {
        let s = fmustate::from_bytes(bytes, self.guid)?;
        // Check the content fits this model before handing it out.
        let mut probe = self.kind.new_model();
        probe.restore(&s.model)?;
        self.store_state(into, s)
    }
}

/// The error for a refused input derivative (not an input, order not 1 or 2, not finite).
#[cold]
fn bad_input_derivative(var: &Variable, o: i32, v: f64) -> Error {
    if var.causality != Causality::Input {
        Error::Fmi(format!(
            "{} is not an input; derivatives can only be set for inputs",
            var.name
        ))
    } else if !(o == 1 || o == 2) {
        Error::Fmi(format!(
            "{}: derivative order {o} not supported (1 or 2)",
            var.name
        ))
    } else {
        Error::Fmi(format!(
            "{}: derivative of order {o} must be finite, got {v}",
            var.name
        ))
    }
}

/// The error for a non-finite value given to `fmi2SetReal`.
#[cold]
fn not_finite(var: &Variable, v: f64) -> Error {
    Error::param(var.name, format!("must be finite, got {v}"))
}

/// The error for a value reference that is unknown or not of type `ty`.
#[cold]
fn wrong_var(vr: u32, v: Option<&'static Variable>, ty: VarType) -> Error {
    match v {
        None => Error::Fmi(format!("unknown value reference {vr}")),
        Some(v) => Error::Fmi(format!(
            "variable {} (value reference {vr}) is {:?}, not {ty:?}",
            v.name, v.ty
        )),
    }
}

/// A C string for the instance name, refusing NULL-free but empty names.
pub fn instance_name(s: &str) -> Result<CString> {
    if s.is_empty() {
        return Err(Error::Fmi("instanceName must not be empty".into()));
    }
    CString::new(s).map_err(|_| Error::Fmi("instanceName contains NUL".into()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_binary_named_after_a_model_serves_only_that_model() {
        assert_eq!(identifier_of_file("Bridge.so"), Some("Bridge"));
        assert_eq!(identifier_of_file("Vehicle.dll"), Some("Vehicle"));
        assert_eq!(identifier_of_file("libvbi_fmu.so"), None);
        assert_eq!(identifier_of_file("Bridge"), None);
        assert_eq!(identifier_of_file("bridge.so"), None);
        for k in ModelKind::ALL {
            assert_eq!(
                kind_for_guid(k.guid(), None),
                Ok(k),
                "the plain library serves all"
            );
            assert_eq!(kind_for_guid(k.guid(), Some(k.identifier())), Ok(k));
            for other in ModelKind::ALL {
                if other.identifier() != k.identifier() {
                    let e = kind_for_guid(k.guid(), Some(other.identifier())).unwrap_err();
                    assert!(
                        e.contains(k.identifier()) && e.contains(other.guid()),
                        "{e}"
                    );
                    assert!(!e.contains(&format!("serves only {}", k.guid())), "{e}");
                }
            }
        }
        let e = kind_for_guid("{nonsense}", Some("Vehicle")).unwrap_err();
        assert!(
            e.contains("unknown fmuGUID") && e.contains(VEHICLE_GUID),
            "{e}"
        );
        assert!(!e.contains(BRIDGE_GUID), "{e}");
    }

    #[test]
    fn all_finite_refuses_infinities_and_nan_and_nothing_else() {
        assert!(all_finite(&[]));
        assert!(all_finite(&[
            1.0,
            -0.0,
            f64::MAX,
            -f64::MAX,
            f64::MIN_POSITIVE
        ]));
        for bad in [f64::INFINITY, f64::NEG_INFINITY, f64::NAN] {
            assert!(!all_finite(&[1.0, bad, 2.0]), "{bad}");
            assert!(!all_finite(&[bad]), "{bad}");
        }
    }

    /// The direct read of outputs (`Model::get_finite_outputs`, the exchange's reads) gives the
    /// bits of the checked read for every model; it is not taken, and `out` stays as it was,
    /// for a read that is not of outputs only or while an output is not finite.
    #[test]
    fn the_direct_read_of_finite_outputs_matches_the_checked_read() {
        let real = |kind: ModelKind, c: Causality| -> Vec<u32> {
            let vars = kind.table().vars();
            let rows = vars
                .iter()
                .filter(|v| v.ty == VarType::Real && v.causality == c);
            rows.map(|v| v.vr).collect()
        };
        let bits = |x: &[f64]| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        for kind in ModelKind::ALL {
            let mut m = kind.new_model();
            m.do_step(1e-3).unwrap();
            let outputs = real(kind, Causality::Output);
            let mut direct = vec![f64::NAN; outputs.len()];
            assert!(m.get_finite_outputs(&outputs, &mut direct), "{kind:?}");
            let mut checked = vec![0.0; outputs.len()];
            m.get_reals(&outputs, &mut checked).unwrap();
            assert_eq!(bits(&direct), bits(&checked), "{kind:?}");
            let param = real(kind, Causality::Parameter)[0];
            let mut out = [f64::NAN; 2];
            assert!(!m.get_finite_outputs(&[outputs[0], param], &mut out));
            assert!(out.iter().all(|x| x.is_nan()), "{kind:?}: {out:?}");
        }
        // A MovingForce at 1e300 m/s is at x = inf after a step of 1e10 s.
        let mut m = ModelKind::MovingForce.new_model();
        m.set_real(crate::moving_force::VR_SPEED, 1e300).unwrap();
        m.do_step(1e10).unwrap();
        let mut out = [f64::NAN; 1];
        assert!(!m.get_finite_outputs(&[crate::moving_force::VR_F], &mut out));
        assert!(out[0].is_nan());
    }

    /// The fast lane of `fmi2SetReal` (`Model::set_inputs`, taken when every value, settable and
    /// finite, is for a Real input) leaves every model in the same state as the checked path (`check_reals` then
    /// `set_reals`), for each input alone and for all inputs at once, and refuses what is not
    /// an input.
    #[test]
    fn set_inputs_matches_the_checked_set_for_every_input_of_every_model() {
        for kind in ModelKind::ALL {
            let inputs: Vec<u32> = kind
                .table()
                .vars()
                .iter()
                .filter(|v| v.ty == VarType::Real && v.causality == Causality::Input)
                .map(|v| v.vr)
                .collect();
            let mut sets: Vec<Vec<u32>> = inputs.iter().map(|&vr| vec![vr]).collect();
            sets.push(inputs.clone());
            for vrs in sets.iter().filter(|s| !s.is_empty()) {
                let vals: Vec<f64> = (0..vrs.len()).map(|i| 1.5 + 0.25 * i as f64).collect();
                let mut fast = kind.new_model();
                let mut checked = kind.new_model();
                // A step first, so that outputs and caches have been computed once.
                for m in [&mut fast, &mut checked] {
                    m.do_step(1e-3).unwrap();
                    let _ = m.nonfinite_output();
                }
                assert!(fast.set_inputs(vrs, &vals));
                checked.check_reals(vrs, &vals).map_err(|(_, e)| e).unwrap();
                checked.set_reals(vrs, &vals).unwrap();
                let bits = |m: &AnyModel| {
                    let s = m.snapshot();
                    (
                        s.reals.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                        s.ints,
                    )
                };
                assert_eq!(bits(&fast), bits(&checked), "{kind:?} {vrs:?}");
                for v in kind.table().vars().iter().filter(|v| v.ty == VarType::Real) {
                    let (a, b) = (
                        fast.get_real(v.vr).unwrap(),
                        checked.get_real(v.vr).unwrap(),
                    );
                    assert_eq!(a.to_bits(), b.to_bits(), "{kind:?} {vrs:?}: {}", v.name);
                }
            }
            let not_input = kind
                .table()
                .vars()
                .iter()
                .find(|v| v.ty == VarType::Real && v.causality != Causality::Input)
                .unwrap();
            let mut m = kind.new_model();
            let bits = |m: &AnyModel| -> Vec<u64> {
                m.snapshot().reals.iter().map(|v| v.to_bits()).collect()
            };
            let before = bits(&m);
            // Refused as a whole: an input before the other variable is not set either.
            let vrs: Vec<u32> = inputs
                .iter()
                .take(1)
                .chain([&not_input.vr])
                .copied()
                .collect();
            assert!(!m.set_inputs(&vrs, &vec![1.0; vrs.len()]));
            assert_eq!(bits(&m), before, "{kind:?}");
        }
    }
}
