//! The FMI 2.0 C types (as in `fmi2TypesPlatform.h` / `fmi2FunctionTypes.h`) and the table of
//! function pointers resolved from a dlopened FMU binary.

use std::ffi::{c_char, c_int, c_uint, c_void, CStr, CString};
use std::path::Path;

use vbi_core::{Error, Result};

pub type Fmi2Component = *mut c_void;
pub type Fmi2ComponentEnvironment = *mut c_void;
pub type Fmi2FmuState = *mut c_void;
pub type Fmi2ValueReference = c_uint;
pub type Fmi2Real = f64;
pub type Fmi2Integer = c_int;
pub type Fmi2Boolean = c_int;
pub type Fmi2String = *const c_char;
pub type Fmi2Byte = c_char;
pub type Fmi2Status = c_int;

pub const FMI2_OK: Fmi2Status = 0;
pub const FMI2_WARNING: Fmi2Status = 1;
pub const FMI2_DISCARD: Fmi2Status = 2;
pub const FMI2_ERROR: Fmi2Status = 3;
pub const FMI2_FATAL: Fmi2Status = 4;
pub const FMI2_PENDING: Fmi2Status = 5;
pub const FMI2_CO_SIMULATION: c_int = 1;
pub const FMI2_TRUE: Fmi2Boolean = 1;
pub const FMI2_FALSE: Fmi2Boolean = 0;

/// Name of an fmi2Status value.
pub fn status_name(s: Fmi2Status) -> &'static str {
    match s {
        FMI2_OK => "fmi2OK",
        FMI2_WARNING => "fmi2Warning",
        FMI2_DISCARD => "fmi2Discard",
        FMI2_ERROR => "fmi2Error",
        FMI2_FATAL => "fmi2Fatal",
        FMI2_PENDING => "fmi2Pending",
        _ => "unknown fmi2Status",
    }
}

/// The variadic `fmi2CallbackLogger` (implemented by the C shim `logger_shim.c`).
pub type Fmi2CallbackLogger = unsafe extern "C" fn(
    Fmi2ComponentEnvironment,
    Fmi2String,
    Fmi2Status,
    Fmi2String,
    Fmi2String,
    ...
);

/// `fmi2CallbackFunctions`.
#[repr(C)]
pub struct Fmi2CallbackFunctions {
    pub logger: Fmi2CallbackLogger,
    pub allocate_memory: unsafe extern "C" fn(usize, usize) -> *mut c_void,
    pub free_memory: unsafe extern "C" fn(*mut c_void),
    pub step_finished: Option<unsafe extern "C" fn(Fmi2ComponentEnvironment, Fmi2Status)>,
    pub component_environment: Fmi2ComponentEnvironment,
}

/// The sink the C shim calls with the formatted message.
pub type LogSink =
    unsafe extern "C" fn(*mut c_void, Fmi2String, Fmi2Status, Fmi2String, Fmi2String);

/// Layout of `vbi_log_env` in `logger_shim.c`.
#[repr(C)]
pub struct LogEnv {
    pub sink: LogSink,
    pub ctx: *mut c_void,
}

extern "C" {
    /// The variadic logger of `logger_shim.c`.
    pub fn vbi_fmi2_logger(
        env: Fmi2ComponentEnvironment,
        instance: Fmi2String,
        status: Fmi2Status,
        category: Fmi2String,
        message: Fmi2String,
        ...
    );
}

type GetStr = unsafe extern "C" fn() -> *const c_char;
type SetDebugLogging =
    unsafe extern "C" fn(Fmi2Component, Fmi2Boolean, usize, *const Fmi2String) -> Fmi2Status;
type Instantiate = unsafe extern "C" fn(
    Fmi2String,
    c_int,
    Fmi2String,
    Fmi2String,
    *const Fmi2CallbackFunctions,
    Fmi2Boolean,
    Fmi2Boolean,
) -> Fmi2Component;
type FreeInstance = unsafe extern "C" fn(Fmi2Component);
type SetupExperiment = unsafe extern "C" fn(
    Fmi2Component,
    Fmi2Boolean,
    Fmi2Real,
    Fmi2Real,
    Fmi2Boolean,
    Fmi2Real,
) -> Fmi2Status;
type NoArg = unsafe extern "C" fn(Fmi2Component) -> Fmi2Status;
type GetReal = unsafe extern "C" fn(
    Fmi2Component,
    *const Fmi2ValueReference,
    usize,
    *mut Fmi2Real,
) -> Fmi2Status;
type SetReal = unsafe extern "C" fn(
    Fmi2Component,
    *const Fmi2ValueReference,
    usize,
    *const Fmi2Real,
) -> Fmi2Status;
type GetInteger = unsafe extern "C" fn(
    Fmi2Component,
    *const Fmi2ValueReference,
    usize,
    *mut Fmi2Integer,
) -> Fmi2Status;
type SetInteger = unsafe extern "C" fn(
    Fmi2Component,
    *const Fmi2ValueReference,
    usize,
    *const Fmi2Integer,
) -> Fmi2Status;
type GetState = unsafe extern "C" fn(Fmi2Component, *mut Fmi2FmuState) -> Fmi2Status;
type SetState = unsafe extern "C" fn(Fmi2Component, Fmi2FmuState) -> Fmi2Status;
type SerializedSize = unsafe extern "C" fn(Fmi2Component, Fmi2FmuState, *mut usize) -> Fmi2Status;
type Serialize =
    unsafe extern "C" fn(Fmi2Component, Fmi2FmuState, *mut Fmi2Byte, usize) -> Fmi2Status;
type Deserialize =
    unsafe extern "C" fn(Fmi2Component, *const Fmi2Byte, usize, *mut Fmi2FmuState) -> Fmi2Status;
type InputDerivatives = unsafe extern "C" fn(
    Fmi2Component,
    *const Fmi2ValueReference,
    usize,
    *const Fmi2Integer,
    *const Fmi2Real,
) -> Fmi2Status;
type OutputDerivatives = unsafe extern "C" fn(
    Fmi2Component,
    *const Fmi2ValueReference,
    usize,
    *const Fmi2Integer,
    *mut Fmi2Real,
) -> Fmi2Status;
type DirectionalDerivative = unsafe extern "C" fn(
    Fmi2Component,
    *const Fmi2ValueReference,
    usize,
    *const Fmi2ValueReference,
    usize,
    *const Fmi2Real,
    *mut Fmi2Real,
) -> Fmi2Status;
type DoStep = unsafe extern "C" fn(Fmi2Component, Fmi2Real, Fmi2Real, Fmi2Boolean) -> Fmi2Status;

/// The resolved FMI 2.0 functions. Those this importer always calls are required; the optional
/// ones are required when the model description declares the matching capability.
pub struct Functions {
    pub get_types_platform: GetStr,
    pub get_version: GetStr,
    pub set_debug_logging: SetDebugLogging,
    pub instantiate: Instantiate,
    pub free_instance: FreeInstance,
    pub setup_experiment: SetupExperiment,
    pub enter_initialization_mode: NoArg,
    pub exit_initialization_mode: NoArg,
    pub terminate: NoArg,
    pub reset: NoArg,
    pub get_real: GetReal,
    pub get_integer: GetInteger,
    pub set_real: SetReal,
    pub set_integer: SetInteger,
    pub do_step: DoStep,
    pub get_fmu_state: Option<GetState>,
    pub set_fmu_state: Option<SetState>,
    pub free_fmu_state: Option<GetState>,
    pub serialized_fmu_state_size: Option<SerializedSize>,
    pub serialize_fmu_state: Option<Serialize>,
    pub deserialize_fmu_state: Option<Deserialize>,
    pub set_real_input_derivatives: Option<InputDerivatives>,
    pub get_real_output_derivatives: Option<OutputDerivatives>,
    pub get_directional_derivative: Option<DirectionalDerivative>,
}

/// A dlopened shared library, closed on drop.
pub struct Library {
    handle: *mut c_void,
}

fn dl_error() -> String {
    // SAFETY: dlerror returns NULL or a NUL-terminated string owned by libc.
    unsafe {
        let e = libc::dlerror();
        if e.is_null() {
            "unknown dlopen error".into()
        } else {
            CStr::from_ptr(e).to_string_lossy().into_owned()
        }
    }
}

impl Library {
    /// `dlopen(path, RTLD_NOW | RTLD_LOCAL)`.
    pub fn open(path: &Path) -> Result<Self> {
        let c = CString::new(path.as_os_str().as_encoded_bytes())
            .map_err(|_| Error::Fmi(format!("binary path {} contains NUL", path.display())))?;
        // SAFETY: c is a valid C string; dlopen has no other preconditions.
        let handle = unsafe { libc::dlopen(c.as_ptr(), libc::RTLD_NOW | libc::RTLD_LOCAL) };
        if handle.is_null() {
            return Err(Error::Fmi(format!(
                "cannot load FMU binary {}: {}",
                path.display(),
                dl_error()
            )));
        }
        Ok(Library { handle })
    }

    fn symbol(&self, name: &str) -> Option<*mut c_void> {
        let c = CString::new(name).ok()?;
        // SAFETY: handle is a live dlopen handle; c is a valid C string.
        let p = unsafe { libc::dlsym(self.handle, c.as_ptr()) };
        (!p.is_null()).then_some(p)
    }
}

/// `dlopen(path, RTLD_NOW | RTLD_GLOBAL)`, kept loaded for the life of the process: a runtime
/// that FMU binaries expect from their host (libpython), whose symbols must be visible to them
/// and to the extension modules the runtime loads. Never closed: an embedded runtime cannot be
/// unloaded safely. Returns the dlerror text on failure.
pub fn load_global(path: &Path) -> std::result::Result<(), String> {
    let c = CString::new(path.as_os_str().as_encoded_bytes())
        .map_err(|_| "the path contains NUL".to_string())?;
    // SAFETY: c is a valid C string; dlopen has no other preconditions. The handle is
    // deliberately never closed.
    let handle = unsafe { libc::dlopen(c.as_ptr(), libc::RTLD_NOW | libc::RTLD_GLOBAL) };
    if handle.is_null() {
        return Err(dl_error());
    }
    Ok(())
}

impl Drop for Library {
    fn drop(&mut self) {
        // SAFETY: handle came from dlopen and is closed once.
        unsafe {
            libc::dlclose(self.handle);
        }
    }
}

/// What the model description promises, so that the matching functions become required.
#[derive(Clone, Copy, Debug, Default)]
pub struct Needs {
    pub fmu_state: bool,
    pub serialize: bool,
    pub input_derivatives: bool,
    pub output_derivatives: bool,
    pub directional_derivative: bool,
}

impl Functions {
    /// Resolves every fmi2 function from `lib`; a missing required symbol is an error naming it.
    pub fn resolve(lib: &Library, binary: &Path, needs: Needs) -> Result<Self> {
        let missing = |name: &str, why: &str| {
            Error::Fmi(format!(
                "FMU binary {} does not export {name}{why}",
                binary.display()
            ))
        };
        macro_rules! req {
            ($name:literal, $ty:ty) => {{
                let p = lib.symbol($name).ok_or_else(|| missing($name, ""))?;
                // SAFETY: the FMI 2.0 standard fixes the signature of this symbol.
                unsafe { std::mem::transmute::<*mut c_void, $ty>(p) }
            }};
        }
        macro_rules! opt {
            ($name:literal, $ty:ty, $needed:expr, $why:literal) => {{
                match lib.symbol($name) {
                    // SAFETY: the FMI 2.0 standard fixes the signature of this symbol.
                    Some(p) => Some(unsafe { std::mem::transmute::<*mut c_void, $ty>(p) }),
                    None if $needed => return Err(missing($name, $why)),
                    None => None,
                }
            }};
        }
        Ok(Functions {
            get_types_platform: req!("fmi2GetTypesPlatform", GetStr),
            get_version: req!("fmi2GetVersion", GetStr),
            set_debug_logging: req!("fmi2SetDebugLogging", SetDebugLogging),
            instantiate: req!("fmi2Instantiate", Instantiate),
            free_instance: req!("fmi2FreeInstance", FreeInstance),
            setup_experiment: req!("fmi2SetupExperiment", SetupExperiment),
            enter_initialization_mode: req!("fmi2EnterInitializationMode", NoArg),
            exit_initialization_mode: req!("fmi2ExitInitializationMode", NoArg),
            terminate: req!("fmi2Terminate", NoArg),
            reset: req!("fmi2Reset", NoArg),
            get_real: req!("fmi2GetReal", GetReal),
            get_integer: req!("fmi2GetInteger", GetInteger),
            set_real: req!("fmi2SetReal", SetReal),
            set_integer: req!("fmi2SetInteger", SetInteger),
            do_step: req!("fmi2DoStep", DoStep),
            get_fmu_state: opt!(
                "fmi2GetFMUstate",
                GetState,
                needs.fmu_state,
                " although canGetAndSetFMUstate=\"true\""
            ),
            set_fmu_state: opt!(
                "fmi2SetFMUstate",
                SetState,
                needs.fmu_state,
                " although canGetAndSetFMUstate=\"true\""
            ),
            free_fmu_state: opt!(
                "fmi2FreeFMUstate",
                GetState,
                needs.fmu_state,
                " although canGetAndSetFMUstate=\"true\""
            ),
            serialized_fmu_state_size: opt!(
                "fmi2SerializedFMUstateSize",
                SerializedSize,
                needs.serialize,
                " although canSerializeFMUstate=\"true\""
            ),
            serialize_fmu_state: opt!(
                "fmi2SerializeFMUstate",
                Serialize,
                needs.serialize,
                " although canSerializeFMUstate=\"true\""
            ),
            deserialize_fmu_state: opt!(
                "fmi2DeSerializeFMUstate",
                Deserialize,
                needs.serialize,
                " although canSerializeFMUstate=\"true\""
            ),
            set_real_input_derivatives: opt!(
                "fmi2SetRealInputDerivatives",
                InputDerivatives,
                needs.input_derivatives,
                " although canInterpolateInputs=\"true\""
            ),
            get_real_output_derivatives: opt!(
                "fmi2GetRealOutputDerivatives",
                OutputDerivatives,
                needs.output_derivatives,
                " although maxOutputDerivativeOrder > 0"
            ),
            get_directional_derivative: opt!(
                "fmi2GetDirectionalDerivative",
                DirectionalDerivative,
                needs.directional_derivative,
                " although providesDirectionalDerivative=\"true\""
            ),
        })
    }
}
