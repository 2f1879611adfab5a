//! FMI 2.0 Co-Simulation importer: unzips an FMU, reads its modelDescription.xml, dlopens its
//! binary and drives it through a safe wrapper.
//!
//! ```no_run
//! # fn main() -> vbi_master::Result<()> {
//! use vbi_master::importer::{Fmu, InstanceOptions};
//! let fmu = Fmu::open("Vehicle.fmu".as_ref())?;
//! let mut v = fmu.instantiate("vehicle", &InstanceOptions::default())?;
//! v.setup_experiment(None, 0.0, Some(1.0))?;
//! v.enter_initialization_mode()?;
//! v.set_real_by_name("v", 20.0)?;
//! v.exit_initialization_mode()?;
//! v.do_step(0.0, 1e-3)?;
//! let f = v.get_real_by_name("contact.F")?;
//! # let _ = f; Ok(()) }
//! ```
//!
//! The FMU's logger callback is variadic (printf-style). Stable Rust cannot define a variadic
//! function, so a small C shim (`logger_shim.c`, compiled by `build.rs`) formats the message with
//! `vsnprintf` and passes the finished text to Rust; messages are collected per instance (and
//! optionally echoed to stderr).

/// The importer's C declarations are not part of the exported ABI (include/vbi_cosim.h).
/// cbindgen:ignore
pub mod ffi;
pub mod libpython;
pub mod model_description;

use std::ffi::{c_char, c_void, CStr, CString};
use std::path::{Path, PathBuf};
use std::rc::Rc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;

pub use model_description::{
    Causality, CoSimulation, DefaultExperiment, ModelDescription, ScalarVariable, VarType,
    Variability,
};

use ffi::*;
use vbi_core::{Error, Result};

/// A private temporary folder, removed (with its contents) on drop.
#[derive(Debug)]
struct TempDir(PathBuf);

impl TempDir {
    fn new(prefix: &str) -> Result<Self> {
        static COUNTER: AtomicU64 = AtomicU64::new(0);
        let base = std::env::temp_dir();
        for _ in 0..100 {
            let nanos = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.subsec_nanos());
            let p = base.join(format!(
                "{prefix}-{}-{}-{nanos:08x}",
                std::process::id(),
                COUNTER.fetch_add(1, Ordering::Relaxed)
            ));
            match std::fs::create_dir(&p) {
                Ok(()) => return Ok(TempDir(p)),
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
                Err(e) => {
                    return Err(Error::io(
                        format!("cannot create a temporary folder in {}", base.display()),
                        e,
                    ))
                }
            }
        }
        Err(Error::Fmi("cannot create a unique temporary folder".into()))
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

struct FmuInner {
    // Field order matters: the library is closed before the folder is removed.
    functions: Functions,
    _library: Library,
    description: ModelDescription,
    host_python: Option<libpython::HostPython>,
    path: PathBuf,
    resource_uri: CString,
    _dir: TempDir,
}

/// An opened FMU: unzipped, described and loaded. Cheap to clone; instances keep it alive.
#[derive(Clone)]
pub struct Fmu {
    inner: Rc<FmuInner>,
}

impl std::fmt::Debug for Fmu {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Fmu")
            .field("path", &self.inner.path)
            .field("model", &self.inner.description.model_name)
            .finish()
    }
}

fn file_uri(p: &Path) -> String {
    let mut s = String::from("file://");
    for b in p.as_os_str().as_encoded_bytes() {
        let c = *b as char;
        if c.is_ascii_alphanumeric() || "/-_.~".contains(c) {
            s.push(c);
        } else {
            s.push_str(&format!("%{b:02X}"));
        }
    }
    s
}

impl Fmu {
    /// Opens `path`: unzips it into a private temporary folder, parses `modelDescription.xml` and
    /// dlopens `binaries/linux64/<modelIdentifier>.so`, resolving the fmi2 functions.
    pub fn open(path: &Path) -> Result<Self> {
        let file = std::fs::File::open(path)
            .map_err(|e| Error::Fmi(format!("cannot open FMU {}: {e}", path.display())))?;
        let mut zip = zip::ZipArchive::new(file)
            .map_err(|e| Error::Fmi(format!("{} is not a valid FMU (zip): {e}", path.display())))?;
        let dir = TempDir::new("vbi-fmu")?;
        zip.extract(&dir.0)
            .map_err(|e| Error::Fmi(format!("cannot unzip FMU {}: {e}", path.display())))?;
        let md_path = dir.0.join("modelDescription.xml");
        let xml = std::fs::read_to_string(&md_path).map_err(|e| {
            Error::Fmi(format!(
                "{}: no readable modelDescription.xml ({e})",
                path.display()
            ))
        })?;
        let description = ModelDescription::parse(&xml)
            .map_err(|e| Error::Fmi(format!("{}: {}", path.display(), strip_fmi(&e))))?;
        let cs = &description.co_simulation;
        let binary = dir
            .0
            .join("binaries")
            .join(platform_folder())
            .join(format!("{}.so", cs.model_identifier));
        if !binary.is_file() {
            return Err(Error::Fmi(format!(
                "{}: no binary binaries/{}/{}.so for this platform",
                path.display(),
                platform_folder(),
                cs.model_identifier
            )));
        }
        // A binary that is not readable ELF is left for dlopen to refuse with its own message.
        let host_python = match libpython::python_need(&binary).ok().flatten() {
            Some(need) => Some(
                libpython::provide(&binary, &dir.0.join("resources"), &need)
                    .map_err(|e| Error::Fmi(format!("{}: {}", path.display(), strip_fmi(&e))))?,
            ),
            None => None,
        };
        let library = Library::open(&binary)?;
        let needs = Needs {
            fmu_state: cs.can_get_and_set_fmu_state,
            serialize: cs.can_serialize_fmu_state,
            input_derivatives: cs.can_interpolate_inputs,
            output_derivatives: cs.max_output_derivative_order > 0,
            directional_derivative: cs.provides_directional_derivative,
        };
        let functions = Functions::resolve(&library, &binary, needs)
            .map_err(|e| Error::Fmi(format!("{}: {}", path.display(), strip_fmi(&e))))?;
        // SAFETY: fmi2GetVersion takes no arguments and returns a static C string.
        let version = unsafe { CStr::from_ptr((functions.get_version)()) }
            .to_string_lossy()
            .into_owned();
        if !version.starts_with("2.") {
            return Err(Error::Fmi(format!(
                "{}: fmi2GetVersion returned \"{version}\", expected 2.0",
                path.display()
            )));
        }
        let resource_uri = CString::new(file_uri(&dir.0.join("resources")))
            .map_err(|_| Error::Fmi("temporary path contains NUL".into()))?;
        Ok(Fmu {
            inner: Rc::new(FmuInner {
                functions,
                _library: library,
                description,
                host_python,
                path: path.to_path_buf(),
                resource_uri,
                _dir: dir,
            }),
        })
    }

    /// The parsed model description.
    pub fn description(&self) -> &ModelDescription {
        &self.inner.description
    }

    /// The libpython loaded for this FMU's binary, if it needs the Python runtime from its host
    /// (a pythonfmu FMU; see [`libpython`]).
    pub fn host_python(&self) -> Option<&libpython::HostPython> {
        self.inner.host_python.as_ref()
    }

    /// The path the FMU was opened from.
    pub fn path(&self) -> &Path {
        &self.inner.path
    }

    /// The private folder the FMU was unzipped into (removed when the last handle is dropped).
    pub fn unpacked_dir(&self) -> &Path {
        &self.inner._dir.0
    }

    /// Instantiates a Co-Simulation slave called `name`.
    pub fn instantiate(&self, name: &str, opts: &InstanceOptions) -> Result<Instance> {
        Instance::new(self.clone(), name, opts)
    }
}

fn platform_folder() -> &'static str {
    if cfg!(all(target_os = "linux", target_pointer_width = "64")) {
        "linux64"
    } else if cfg!(target_os = "linux") {
        "linux32"
    } else if cfg!(target_os = "macos") {
        "darwin64"
    } else {
        "unknown"
    }
}

fn strip_fmi(e: &Error) -> String {
    match e {
        Error::Fmi(m) => m.clone(),
        other => other.to_string(),
    }
}

/// One message the FMU sent to its logger.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LogRecord {
    pub instance: String,
    pub status: String,
    pub category: String,
    pub message: String,
}

impl std::fmt::Display for LogRecord {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "[{}] {} ({}): {}",
            self.instance, self.status, self.category, self.message
        )
    }
}

/// Keeps at most this many log records per instance (the oldest are dropped).
const MAX_LOG_RECORDS: usize = 10_000;

struct LogCtx {
    book: Mutex<LogBook>,
    echo: bool,
}

/// The messages an instance logged: the newest [`MAX_LOG_RECORDS`], how many arrived in all,
/// and how many were dropped with the rolled-back attempts that logged them.
#[derive(Default)]
struct LogBook {
    records: Vec<LogRecord>,
    pushed: u64,
    discarded: u64,
}

impl LogBook {
    fn push(&mut self, rec: LogRecord) {
        if self.records.len() >= MAX_LOG_RECORDS {
            self.records.remove(0);
        }
        self.records.push(rec);
        self.pushed += 1;
    }

    /// Forgets the messages that arrived after `mark` (a value of `pushed`).
    fn rewind(&mut self, mark: u64) {
        let n = self.pushed.saturating_sub(mark);
        let keep = self.records.len().saturating_sub(n as usize);
        self.records.truncate(keep);
        self.pushed = mark.min(self.pushed);
        self.discarded += n;
    }
}

fn lossy(p: *const c_char) -> String {
    if p.is_null() {
        String::new()
    } else {
        // SAFETY: the FMU passes NUL-terminated strings (or NULL, handled above).
        unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
    }
}

/// Called by the C shim with the fully formatted message.
unsafe extern "C" fn log_sink(
    ctx: *mut c_void,
    instance: Fmi2String,
    status: Fmi2Status,
    category: Fmi2String,
    message: Fmi2String,
) {
    let _ = std::panic::catch_unwind(|| {
        if ctx.is_null() {
            return;
        }
        // SAFETY: ctx is the LogCtx kept alive by the Instance for as long as the FMU lives.
        let ctx = unsafe { &*(ctx as *const LogCtx) };
        let rec = LogRecord {
            instance: lossy(instance),
            status: status_name(status).to_string(),
            category: lossy(category),
            message: lossy(message),
        };
        if ctx.echo {
            eprintln!("{rec}");
        }
        if let Ok(mut book) = ctx.book.lock() {
            book.push(rec);
        }
    });
}

/// Options of [`Fmu::instantiate`].
#[derive(Clone, Debug, Default)]
pub struct InstanceOptions {
    /// `loggingOn` of fmi2Instantiate (the FMU logs its debug categories).
    pub logging_on: bool,
    /// Echo every log message to stderr as it arrives.
    pub echo_log: bool,
}

/// A saved FMU state (from [`Instance::get_state`]); free it with [`Instance::free_state`]
/// (the FMU frees any left over when the instance is freed).
#[derive(Debug)]
pub struct FmuState(Fmi2FmuState);

/// A Co-Simulation slave: the instantiated FMU. Freed (fmi2FreeInstance) on drop.
pub struct Instance {
    component: Fmi2Component,
    name: String,
    fatal: bool,
    /// fmi2 calls that returned a status, and fmi2DoStep calls among them (statistics).
    calls: u64,
    steps: u64,
    /// The state saved for rollback ([`Instance::save_rollback`]), reused from step to step.
    rollback: Option<FmuState>,
    /// The log's `pushed` count when the rollback state was saved.
    rollback_mark: u64,
    // The FMU may keep pointers to these until fmi2FreeInstance: boxed so they never move.
    _callbacks: Box<Fmi2CallbackFunctions>,
    _env: Box<LogEnv>,
    log: Box<LogCtx>,
    fmu: Fmu,
}

impl std::fmt::Debug for Instance {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Instance")
            .field("name", &self.name)
            .field("fmu", &self.fmu)
            .finish()
    }
}

impl Instance {
    fn new(fmu: Fmu, name: &str, opts: &InstanceOptions) -> Result<Self> {
        let cname = CString::new(name)
            .map_err(|_| Error::Fmi(format!("instance name {name:?} contains NUL")))?;
        let guid = CString::new(fmu.description().guid.as_str())
            .map_err(|_| Error::Fmi("GUID contains NUL".into()))?;
        let log = Box::new(LogCtx {
            book: Mutex::new(LogBook::default()),
            echo: opts.echo_log,
        });
        let mut env = Box::new(LogEnv {
            sink: log_sink,
            ctx: &*log as *const LogCtx as *mut c_void,
        });
        let callbacks = Box::new(Fmi2CallbackFunctions {
            logger: vbi_fmi2_logger,
            allocate_memory: libc::calloc,
            free_memory: libc::free,
            step_finished: None,
            component_environment: &mut *env as *mut LogEnv as *mut c_void,
        });
        let f = &fmu.inner.functions;
        // SAFETY: all strings are valid C strings; callbacks outlive the component (boxed, freed
        // after fmi2FreeInstance in Drop).
        let component = unsafe {
            (f.instantiate)(
                cname.as_ptr(),
                FMI2_CO_SIMULATION,
                guid.as_ptr(),
                fmu.inner.resource_uri.as_ptr(),
                &*callbacks,
                FMI2_FALSE,
                if opts.logging_on {
                    FMI2_TRUE
                } else {
                    FMI2_FALSE
                },
            )
        };
        let mut inst = Instance {
            component,
            name: name.to_string(),
            fatal: false,
            calls: 0,
            steps: 0,
            rollback: None,
            rollback_mark: 0,
            _callbacks: callbacks,
            _env: env,
            log,
            fmu,
        };
        if component.is_null() {
            inst.fatal = true; // nothing to free
            return Err(Error::Fmi(format!(
                "{}: fmi2Instantiate(\"{name}\") failed{}",
                inst.fmu.path().display(),
                inst.last_log_suffix()
            )));
        }
        Ok(inst)
    }

    /// The instance name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The FMU this is an instance of.
    pub fn fmu(&self) -> &Fmu {
        &self.fmu
    }

    /// The model description.
    pub fn description(&self) -> &ModelDescription {
        self.fmu.description()
    }

    /// A copy of the messages the FMU logged so far (without those of rolled-back attempts:
    /// see [`Instance::restore_rollback`]).
    pub fn log_records(&self) -> Vec<LogRecord> {
        (self.log.book.lock())
            .map(|b| b.records.clone())
            .unwrap_or_default()
    }

    /// Messages the FMU logged in attempts that were rolled back (not in
    /// [`Instance::log_records`]).
    pub fn discarded_log_records(&self) -> u64 {
        self.log.book.lock().map_or(0, |b| b.discarded)
    }

    fn log_mark(&self) -> u64 {
        self.log.book.lock().map_or(0, |b| b.pushed)
    }

    fn last_log_suffix(&self) -> String {
        match (self.log.book.lock().ok()).and_then(|b| b.records.last().cloned()) {
            Some(r) => format!(" (FMU log: {}: {})", r.category, r.message),
            None => String::new(),
        }
    }

    #[inline]
    fn funcs(&self) -> Result<&Functions> {
        if self.fatal {
            return Err(self.fatal_error());
        }
        Ok(&self.fmu.inner.functions)
    }

    #[cold]
    fn fatal_error(&self) -> Error {
        Error::Fmi(format!(
            "instance `{}` returned fmi2Fatal earlier; it cannot be used any more",
            self.name
        ))
    }

    /// Maps a status to Ok (fmi2OK, fmi2Warning) or an error naming the call.
    #[inline]
    fn check(&mut self, status: Fmi2Status, call: &'static str) -> Result<()> {
        self.calls += 1;
        if status == FMI2_OK || status == FMI2_WARNING {
            return Ok(());
        }
        self.fail(status, call)
    }

    #[cold]
    fn fail(&mut self, status: Fmi2Status, call: &'static str) -> Result<()> {
        if status == FMI2_FATAL {
            self.fatal = true;
        }
        Err(Error::Fmi(format!(
            "{} `{}`: {call} returned {}{}",
            self.fmu.description().co_simulation.model_identifier,
            self.name,
            status_name(status),
            self.last_log_suffix()
        )))
    }

    fn missing(&self, func: &str) -> Error {
        Error::Fmi(format!(
            "{} `{}`: the FMU does not provide {func}",
            self.fmu.description().co_simulation.model_identifier,
            self.name
        ))
    }

    /// fmi2SetDebugLogging for all categories.
    pub fn set_debug_logging(&mut self, on: bool) -> Result<()> {
        let f = self.funcs()?.set_debug_logging;
        // SAFETY: live component; zero categories with a NULL array is allowed by the standard.
        let s = unsafe { f(self.component, on as Fmi2Boolean, 0, std::ptr::null()) };
        self.check(s, "fmi2SetDebugLogging")
    }

    /// fmi2SetupExperiment.
    pub fn setup_experiment(
        &mut self,
        tolerance: Option<f64>,
        start: f64,
        stop: Option<f64>,
    ) -> Result<()> {
        let f = self.funcs()?.setup_experiment;
        // SAFETY: live component, plain values.
        let s = unsafe {
            f(
                self.component,
                tolerance.is_some() as Fmi2Boolean,
                tolerance.unwrap_or(0.0),
                start,
                stop.is_some() as Fmi2Boolean,
                stop.unwrap_or(0.0),
            )
        };
        self.check(s, "fmi2SetupExperiment")
    }

    /// fmi2EnterInitializationMode.
    pub fn enter_initialization_mode(&mut self) -> Result<()> {
        let f = self.funcs()?.enter_initialization_mode;
        // SAFETY: live component.
        let s = unsafe { f(self.component) };
        self.check(s, "fmi2EnterInitializationMode")
    }

    /// fmi2ExitInitializationMode.
    pub fn exit_initialization_mode(&mut self) -> Result<()> {
        let f = self.funcs()?.exit_initialization_mode;
        // SAFETY: live component.
        let s = unsafe { f(self.component) };
        self.check(s, "fmi2ExitInitializationMode")
    }

    /// fmi2Terminate.
    pub fn terminate(&mut self) -> Result<()> {
        let f = self.funcs()?.terminate;
        // SAFETY: live component.
        let s = unsafe { f(self.component) };
        self.check(s, "fmi2Terminate")
    }

    /// fmi2Reset.
    pub fn reset(&mut self) -> Result<()> {
        let f = self.funcs()?.reset;
        // SAFETY: live component.
        let s = unsafe { f(self.component) };
        self.check(s, "fmi2Reset")
    }

    /// fmi2DoStep(t, h, noSetFMUStatePriorToCurrentPoint = true).
    #[inline]
    pub fn do_step(&mut self, t: f64, h: f64) -> Result<()> {
        let f = self.funcs()?.do_step;
        // SAFETY: live component, plain values.
        let s = unsafe { f(self.component, t, h, FMI2_TRUE) };
        self.steps += 1;
        self.check(s, "fmi2DoStep")
    }

    /// fmi2 calls made so far that returned a status (every call but fmi2Instantiate and
    /// fmi2FreeInstance), and the fmi2DoStep calls among them.
    pub fn call_counts(&self) -> (u64, u64) {
        (self.calls, self.steps)
    }

    /// fmi2GetDirectionalDerivative: `dv_unknown = J dv_known`, J = ∂unknowns/∂knowns.
    pub fn get_directional_derivative(
        &mut self,
        unknowns: &[u32],
        knowns: &[u32],
        dv_known: &[f64],
        dv_unknown: &mut [f64],
    ) -> Result<()> {
        self.same_len("fmi2GetDirectionalDerivative", knowns.len(), dv_known.len())?;
        self.same_len(
            "fmi2GetDirectionalDerivative",
            unknowns.len(),
            dv_unknown.len(),
        )?;
        let f = self
            .funcs()?
            .get_directional_derivative
            .ok_or_else(|| self.missing("fmi2GetDirectionalDerivative"))?;
        // SAFETY: every array has the length passed with it.
        let s = unsafe {
            f(
                self.component,
                unknowns.as_ptr(),
                unknowns.len(),
                knowns.as_ptr(),
                knowns.len(),
                dv_known.as_ptr(),
                dv_unknown.as_mut_ptr(),
            )
        };
        self.check(s, "fmi2GetDirectionalDerivative")
    }

    /// Saves the FMU state for a rollback (fmi2GetFMUstate into the one state this instance
    /// keeps for it, so the FMU allocates it only the first time).
    pub fn save_rollback(&mut self) -> Result<()> {
        let r = match self.rollback.take() {
            None => self.get_state().map(|st| self.rollback = Some(st)),
            Some(mut st) => {
                let r = self.update_state(&mut st);
                self.rollback = Some(st);
                r
            }
        };
        self.rollback_mark = self.log_mark();
        r
    }

    /// Restores the state of the last [`Instance::save_rollback`] (fmi2SetFMUstate). The messages
    /// the FMU logged since then go with the attempt that logged them: they are dropped from
    /// [`Instance::log_records`] and counted in [`Instance::discarded_log_records`] (a lift-off
    /// warning of an iteration the master discarded did not happen in the run).
    pub fn restore_rollback(&mut self) -> Result<()> {
        match self.rollback.take() {
            None => Err(Error::Fmi(format!(
                "instance `{}`: no state saved to roll back to",
                self.name
            ))),
            Some(st) => {
                let r = self.set_state(&st);
                self.rollback = Some(st);
                if r.is_ok() {
                    if let Ok(mut book) = self.log.book.lock() {
                        book.rewind(self.rollback_mark);
                    }
                }
                r
            }
        }
    }

    #[inline]
    fn same_len(&self, call: &str, a: usize, b: usize) -> Result<()> {
        if a != b {
            return Err(length_mismatch(call, a, b));
        }
        Ok(())
    }

    /// fmi2GetReal.
    #[inline]
    pub fn get_real(&mut self, vrs: &[u32], values: &mut [f64]) -> Result<()> {
        self.same_len("fmi2GetReal", vrs.len(), values.len())?;
        let f = self.funcs()?.get_real;
        // SAFETY: both arrays have vrs.len() elements.
        let s = unsafe { f(self.component, vrs.as_ptr(), vrs.len(), values.as_mut_ptr()) };
        self.check(s, "fmi2GetReal")
    }

    /// fmi2SetReal.
    #[inline]
    pub fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Result<()> {
        self.same_len("fmi2SetReal", vrs.len(), values.len())?;
        let f = self.funcs()?.set_real;
        // SAFETY: both arrays have vrs.len() elements.
        let s = unsafe { f(self.component, vrs.as_ptr(), vrs.len(), values.as_ptr()) };
        self.check(s, "fmi2SetReal")
    }

    /// fmi2GetInteger.
    pub fn get_integer(&mut self, vrs: &[u32], values: &mut [i32]) -> Result<()> {
        self.same_len("fmi2GetInteger", vrs.len(), values.len())?;
        let f = self.funcs()?.get_integer;
        // SAFETY: both arrays have vrs.len() elements.
        let s = unsafe { f(self.component, vrs.as_ptr(), vrs.len(), values.as_mut_ptr()) };
        self.check(s, "fmi2GetInteger")
    }

    /// fmi2SetInteger.
    pub fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> Result<()> {
        self.same_len("fmi2SetInteger", vrs.len(), values.len())?;
        let f = self.funcs()?.set_integer;
        // SAFETY: both arrays have vrs.len() elements.
        let s = unsafe { f(self.component, vrs.as_ptr(), vrs.len(), values.as_ptr()) };
        self.check(s, "fmi2SetInteger")
    }

    /// The variable called `name`, or an error naming the FMU and the variable.
    pub fn variable(&self, name: &str) -> Result<&ScalarVariable> {
        self.description().variable(name).ok_or_else(|| {
            Error::Fmi(format!(
                "{} `{}` has no variable `{name}`",
                self.description().co_simulation.model_identifier,
                self.name
            ))
        })
    }

    fn typed_vr(&self, name: &str, want: &str) -> Result<u32> {
        let v = self.variable(name)?;
        if v.ty.name() != want {
            return Err(Error::Fmi(format!(
                "{} `{}`: variable `{name}` is {}, not {want}",
                self.description().co_simulation.model_identifier,
                self.name,
                v.ty.name()
            )));
        }
        Ok(v.value_reference)
    }

    /// Value reference of the Real variable `name`.
    pub fn real_vr(&self, name: &str) -> Result<u32> {
        self.typed_vr(name, "Real")
    }

    /// Reads the Real variable `name`.
    pub fn get_real_by_name(&mut self, name: &str) -> Result<f64> {
        let vr = self.typed_vr(name, "Real")?;
        let mut v = [0.0];
        self.get_real(&[vr], &mut v)?;
        Ok(v[0])
    }

    /// Sets the Real variable `name`.
    pub fn set_real_by_name(&mut self, name: &str, value: f64) -> Result<()> {
        let vr = self.typed_vr(name, "Real")?;
        self.set_real(&[vr], &[value])
    }

    /// Reads the Integer variable `name`.
    pub fn get_integer_by_name(&mut self, name: &str) -> Result<i32> {
        let vr = self.typed_vr(name, "Integer")?;
        let mut v = [0];
        self.get_integer(&[vr], &mut v)?;
        Ok(v[0])
    }

    /// Sets the Integer variable `name`.
    pub fn set_integer_by_name(&mut self, name: &str, value: i32) -> Result<()> {
        let vr = self.typed_vr(name, "Integer")?;
        self.set_integer(&[vr], &[value])
    }

    /// Sets a numeric variable by name: Real as is, Integer when `value` is integral.
    pub fn set_number_by_name(&mut self, name: &str, value: f64) -> Result<()> {
        let v = self.variable(name)?;
        match v.ty {
            VarType::Real(_) => self.set_real_by_name(name, value),
            VarType::Integer(_) | VarType::Enumeration(_) => {
                if value.fract() != 0.0 || value.abs() > i32::MAX as f64 {
                    return Err(Error::param(
                        name,
                        format!("is an Integer variable; {value} is not an integer"),
                    ));
                }
                let vr = v.value_reference;
                self.set_integer(&[vr], &[value as i32])
            }
            _ => Err(Error::param(
                name,
                format!("is a {} variable, not numeric", v.ty.name()),
            )),
        }
    }

    /// fmi2SetRealInputDerivatives: `orders[i]`-th derivative of input `vrs[i]` at the current
    /// communication point.
    #[inline]
    pub fn set_real_input_derivatives(
        &mut self,
        vrs: &[u32],
        orders: &[i32],
        values: &[f64],
    ) -> Result<()> {
        self.same_len("fmi2SetRealInputDerivatives", vrs.len(), values.len())?;
        self.same_len("fmi2SetRealInputDerivatives", vrs.len(), orders.len())?;
        let f = self
            .funcs()?
            .set_real_input_derivatives
            .ok_or_else(|| self.missing("fmi2SetRealInputDerivatives"))?;
        // SAFETY: all arrays have vrs.len() elements.
        let s = unsafe {
            f(
                self.component,
                vrs.as_ptr(),
                vrs.len(),
                orders.as_ptr(),
                values.as_ptr(),
            )
        };
        self.check(s, "fmi2SetRealInputDerivatives")
    }

    /// fmi2GetRealOutputDerivatives.
    #[inline]
    pub fn get_real_output_derivatives(
        &mut self,
        vrs: &[u32],
        orders: &[i32],
        values: &mut [f64],
    ) -> Result<()> {
        self.same_len("fmi2GetRealOutputDerivatives", vrs.len(), values.len())?;
        self.same_len("fmi2GetRealOutputDerivatives", vrs.len(), orders.len())?;
        let f = self
            .funcs()?
            .get_real_output_derivatives
            .ok_or_else(|| self.missing("fmi2GetRealOutputDerivatives"))?;
        // SAFETY: all arrays have vrs.len() elements.
        let s = unsafe {
            f(
                self.component,
                vrs.as_ptr(),
                vrs.len(),
                orders.as_ptr(),
                values.as_mut_ptr(),
            )
        };
        self.check(s, "fmi2GetRealOutputDerivatives")
    }

    /// fmi2GetFMUstate (a new state).
    pub fn get_state(&mut self) -> Result<FmuState> {
        let f = self
            .funcs()?
            .get_fmu_state
            .ok_or_else(|| self.missing("fmi2GetFMUstate"))?;
        let mut st: Fmi2FmuState = std::ptr::null_mut();
        // SAFETY: live component; st is a valid out pointer, NULL asks for a new state.
        let s = unsafe { f(self.component, &mut st) };
        self.check(s, "fmi2GetFMUstate")?;
        Ok(FmuState(st))
    }

    /// fmi2GetFMUstate into an existing state (overwrites it).
    pub fn update_state(&mut self, state: &mut FmuState) -> Result<()> {
        let f = self
            .funcs()?
            .get_fmu_state
            .ok_or_else(|| self.missing("fmi2GetFMUstate"))?;
        // SAFETY: live component; state.0 came from this FMU.
        let s = unsafe { f(self.component, &mut state.0) };
        self.check(s, "fmi2GetFMUstate")
    }

    /// fmi2SetFMUstate.
    pub fn set_state(&mut self, state: &FmuState) -> Result<()> {
        let f = self
            .funcs()?
            .set_fmu_state
            .ok_or_else(|| self.missing("fmi2SetFMUstate"))?;
        // SAFETY: live component; the state came from this FMU.
        let s = unsafe { f(self.component, state.0) };
        self.check(s, "fmi2SetFMUstate")
    }

    /// fmi2FreeFMUstate.
    pub fn free_state(&mut self, mut state: FmuState) -> Result<()> {
        let f = self
            .funcs()?
            .free_fmu_state
            .ok_or_else(|| self.missing("fmi2FreeFMUstate"))?;
        // SAFETY: live component; the state came from this FMU and is freed once (consumed).
        let s = unsafe { f(self.component, &mut state.0) };
        self.check(s, "fmi2FreeFMUstate")
    }

    /// fmi2SerializedFMUstateSize + fmi2SerializeFMUstate.
    pub fn serialize_state(&mut self, state: &FmuState) -> Result<Vec<u8>> {
        let fs = self.funcs()?;
        let (size_f, ser_f) = match (fs.serialized_fmu_state_size, fs.serialize_fmu_state) {
            (Some(a), Some(b)) => (a, b),
            _ => return Err(self.missing("fmi2SerializeFMUstate")),
        };
        let mut n = 0usize;
        // SAFETY: live component; n is a valid out pointer.
        let s = unsafe { size_f(self.component, state.0, &mut n) };
        self.check(s, "fmi2SerializedFMUstateSize")?;
        let mut buf = vec![0u8; n];
        // SAFETY: buf has n bytes.
        let s = unsafe {
            ser_f(
                self.component,
                state.0,
                buf.as_mut_ptr() as *mut Fmi2Byte,
                n,
            )
        };
        self.check(s, "fmi2SerializeFMUstate")?;
        Ok(buf)
    }

    /// fmi2DeSerializeFMUstate.
    pub fn deserialize_state(&mut self, bytes: &[u8]) -> Result<FmuState> {
        let f = self
            .funcs()?
            .deserialize_fmu_state
            .ok_or_else(|| self.missing("fmi2DeSerializeFMUstate"))?;
        let mut st: Fmi2FmuState = std::ptr::null_mut();
        // SAFETY: bytes is a valid slice; st a valid out pointer.
        let s = unsafe {
            f(
                self.component,
                bytes.as_ptr() as *const Fmi2Byte,
                bytes.len(),
                &mut st,
            )
        };
        self.check(s, "fmi2DeSerializeFMUstate")?;
        Ok(FmuState(st))
    }
}

impl Drop for Instance {
    fn drop(&mut self) {
        if self.fatal || self.component.is_null() {
            return;
        }
        if let Some(st) = self.rollback.take() {
            let _ = self.free_state(st);
        }
        let f = self.fmu.inner.functions.free_instance;
        // SAFETY: live component, freed once; callbacks and log context are still alive.
        unsafe { f(self.component) };
        self.component = std::ptr::null_mut();
    }
}

#[cold]
fn length_mismatch(call: &str, a: usize, b: usize) -> Error {
    Error::Fmi(format!("{call}: {a} value references but {b} values"))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(n: usize) -> LogRecord {
        LogRecord {
            instance: "i".into(),
            status: "fmi2Warning".into(),
            category: "logStatusWarning".into(),
            message: format!("m{n}"),
        }
    }

    #[test]
    fn a_rewind_drops_the_messages_of_the_rolled_back_attempt() {
        let mut b = LogBook::default();
        b.push(record(0));
        let mark = b.pushed;
        b.push(record(1));
        b.push(record(2));
        b.rewind(mark);
        assert_eq!(b.records.len(), 1);
        assert_eq!(b.records[0].message, "m0");
        assert_eq!((b.pushed, b.discarded), (1, 2));
        // Nothing new since the mark: nothing dropped.
        b.rewind(mark);
        assert_eq!((b.records.len(), b.discarded), (1, 2));
        // An attempt that logged more than the book keeps empties it, no more.
        for n in 0..MAX_LOG_RECORDS + 5 {
            b.push(record(n));
        }
        b.rewind(mark);
        assert!(b.records.is_empty());
        assert_eq!(b.pushed, mark);
        assert_eq!(b.discarded, 2 + MAX_LOG_RECORDS as u64 + 5);
    }
}
