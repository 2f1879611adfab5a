//! FMI 2.0 C types mirroring `fmi2TypesPlatform.h` / `fmi2FunctionTypes.h`, and the logger wrapper.

#![allow(non_camel_case_types, non_snake_case, non_upper_case_globals)]

use std::ffi::{c_char, c_int, c_uint, c_void, CString};

/// Opaque pointer to an FMU instance.
pub type fmi2Component = *mut c_void;
/// Opaque pointer to the importer's environment, passed back to the callbacks.
pub type fmi2ComponentEnvironment = *mut c_void;
/// Opaque pointer to a saved FMU state.
pub type fmi2FMUstate = *mut c_void;
pub type fmi2ValueReference = c_uint;
pub type fmi2Real = f64;
pub type fmi2Integer = c_int;
pub type fmi2Boolean = c_int;
pub type fmi2Char = c_char;
pub type fmi2String = *const fmi2Char;
pub type fmi2Byte = c_char;

pub const fmi2True: fmi2Boolean = 1;
pub const fmi2False: fmi2Boolean = 0;

/// `fmi2TypesPlatform` as returned by `fmi2GetTypesPlatform` (NUL-terminated).
pub const TYPES_PLATFORM: &[u8] = b"default\0";
/// `fmi2Version` as returned by `fmi2GetVersion` (NUL-terminated).
pub const FMI_VERSION: &[u8] = b"2.0\0";

/// Status returned by every FMI function.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum fmi2Status {
    fmi2OK = 0,
    fmi2Warning = 1,
    fmi2Discard = 2,
    fmi2Error = 3,
    fmi2Fatal = 4,
    fmi2Pending = 5,
}

/// `fmi2Type`, a C enum of the standard, received as its `int` (any value the caller passes is
/// representable, and checked), with the standard's values.
pub type fmi2Type = c_int;
pub const fmi2ModelExchange: fmi2Type = 0;
pub const fmi2CoSimulation: fmi2Type = 1;

/// `fmi2StatusKind`, a C enum of the standard, received as its `int` (as `fmi2Type`).
pub type fmi2StatusKind = c_int;
pub const fmi2DoStepStatus: fmi2StatusKind = 0;
pub const fmi2PendingStatus: fmi2StatusKind = 1;
pub const fmi2LastSuccessfulTime: fmi2StatusKind = 2;
pub const fmi2Terminated: fmi2StatusKind = 3;

/// The importer's logger: `logger(env, instanceName, status, category, message, ...)`, printf-style.
pub type fmi2CallbackLogger = Option<
    unsafe extern "C" fn(
        componentEnvironment: fmi2ComponentEnvironment,
        instanceName: fmi2String,
        status: fmi2Status,
        category: fmi2String,
        message: fmi2String,
        ...
    ),
>;
pub type fmi2CallbackAllocateMemory =
    Option<unsafe extern "C" fn(nobj: usize, size: usize) -> *mut c_void>;
pub type fmi2CallbackFreeMemory = Option<unsafe extern "C" fn(obj: *mut c_void)>;
pub type fmi2StepFinished = Option<
    unsafe extern "C" fn(componentEnvironment: fmi2ComponentEnvironment, status: fmi2Status),
>;

/// The callback functions handed to `fmi2Instantiate` (copied by the FMU).
#[repr(C)]
#[derive(Clone, Copy)]
pub struct fmi2CallbackFunctions {
    pub logger: fmi2CallbackLogger,
    pub allocateMemory: fmi2CallbackAllocateMemory,
    pub freeMemory: fmi2CallbackFreeMemory,
    pub stepFinished: fmi2StepFinished,
    pub componentEnvironment: fmi2ComponentEnvironment,
}

/// The importer's logger with its environment and the instance name, already checked non-NULL.
///
/// Messages are passed as the argument of a `"%s"` format, so a `%` in them is never interpreted.
pub struct Logger {
    callback: unsafe extern "C" fn(
        fmi2ComponentEnvironment,
        fmi2String,
        fmi2Status,
        fmi2String,
        fmi2String,
        ...
    ),
    env: fmi2ComponentEnvironment,
    instance_name: CString,
}

impl Logger {
    /// `None` when the callback is NULL.
    pub fn new(
        callback: fmi2CallbackLogger,
        env: fmi2ComponentEnvironment,
        instance_name: CString,
    ) -> Option<Self> {
        callback.map(|callback| Logger {
            callback,
            env,
            instance_name,
        })
    }

    pub fn instance_name(&self) -> &str {
        self.instance_name.to_str().unwrap_or("?")
    }

    /// Sends one fully formatted message (interior NULs replaced) to the importer.
    pub fn log(&self, status: fmi2Status, category: &str, message: &str) {
        let msg = CString::new(message.replace('\0', " ")).unwrap_or_default();
        let cat = CString::new(category.replace('\0', " ")).unwrap_or_default();
        // SAFETY: the importer promised a valid logger for the lifetime of the instance; every
        // string argument is a live NUL-terminated C string, and the message is passed through "%s".
        unsafe {
            (self.callback)(
                self.env,
                self.instance_name.as_ptr(),
                status,
                cat.as_ptr(),
                c"%s".as_ptr(),
                msg.as_ptr(),
            );
        }
    }
}

// The environment pointer is only handed back to the importer's own callback.
unsafe impl Send for Logger {}
