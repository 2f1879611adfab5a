//! The C ABI: every function of FMI 2.0 `fmi2Functions.h` for Co-Simulation (and the common ones).
//!
//! This is the only `extern "C"` module. Every export is a literal `#[no_mangle] pub extern "C"
//! fn fmi2…` (cbindgen writes them into `include/vbi_cosim.h`) whose body is one [`ffi!`]: the
//! macro gives each the same boundary, written once here:
//! - the handle is checked against the registry of live instances ([`handles`]) before anything
//!   is touched: NULL, freed, foreign or made-up handles return fmi2Error (fmi2FreeInstance
//!   ignores them), and nothing they point to is read;
//! - a panic is caught (`catch_unwind`): fmi2Error, a log line, and the instance goes to the
//!   error state;
//! - the state machine is checked ([`Func::allowed_in`]);
//! - the safe [`Instance`] method's `Result` becomes an `fmi2Status`, here and only here, and an
//!   error is logged through the importer's logger with the function's name.
//!
//! Every pointer is null-checked (`slice`, `slice_mut`, `out`, `c_str`) and outputs are written
//! only when the call succeeds. C cannot honour Rust's `unsafe fn`, so the exports are plain
//! `extern "C" fn`s and the macro holds the one `unsafe` block, with its reasoning.

// non_snake_case: the FMI names. not_unsafe_ptr_arg_deref: the exports take raw pointers by the
// FMI 2.0 C signatures (see the SAFETY note of `ffi!`). macro_metavars_in_unsafe: `ffi!` exists to
// grant the exports' bodies the one unsafe context whose reasoning it documents.
#![allow(
    non_snake_case,
    clippy::missing_safety_doc,
    clippy::not_unsafe_ptr_arg_deref,
    clippy::macro_metavars_in_unsafe
)]

use std::any::Any;
use std::ffi::{c_char, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::ptr::{self, NonNull};

use crate::handles;
use crate::instance::Instance;
use crate::state_machine::{Func, State};
use crate::types::*;
use vbi_core::{Error, Result};

/// The body of an export, inside the one boundary of this module.
///
/// - `ffi!(c, Func, |inst| body)`: a function on an instance. `body` returns `Result<()>` (OK)
///   or `Result<fmi2Status>`; see [`on_instance`].
/// - `ffi!(guarded on_panic, body)`: fmi2Instantiate (no instance to check yet); `on_panic` is
///   returned if `body` panics.
///
/// SAFETY (of every export): the FMI 2.0 calling rules (section 2.1) oblige the caller to pass,
/// with every non-NULL pointer argument, memory valid for the element count it passes with it
/// (and NUL-terminated strings), and not to call one instance from two threads at once. The
/// bodies null-check each pointer before turning it into a reference or slice (`slice`,
/// `slice_mut`, `out`, `c_str`), and never dereference a handle: [`on_instance`] looks it up in
/// the registry, which hands out the one `&mut Instance` of the call.
macro_rules! ffi {
    (guarded $on_panic:expr, $body:expr) => {{
        // SAFETY: see the macro's documentation.
        unsafe { guarded($on_panic, || $body) }
    }};
    ($c:expr, $func:ident, |$inst:ident| $body:expr) => {{
        // SAFETY: see the macro's documentation.
        unsafe { on_instance($c, Func::$func, |$inst: &mut Instance| $body) }
    }};
}

/// What a body may return: `()` is fmi2OK, or a status of its own (fmi2Discard).
trait Outcome {
    fn status(self) -> fmi2Status;
}

impl Outcome for () {
    #[inline]
    fn status(self) -> fmi2Status {
        fmi2Status::fmi2OK
    }
}

impl Outcome for fmi2Status {
    #[inline]
    fn status(self) -> fmi2Status {
        self
    }
}

/// Runs `f`, returning `on_panic` if it panics.
#[inline]
fn guarded<R>(on_panic: R, f: impl FnOnce() -> R) -> R {
    catch_unwind(AssertUnwindSafe(f)).unwrap_or(on_panic)
}

/// One call on the instance behind `c`: registry check, panic boundary, log of the call, state
/// machine check, then `body`, whose `Result` becomes the status (an error is logged).
///
/// # Safety
/// No other reference to the instance may be alive during the call (FMI 2.0: one instance is
/// never called from two threads at once).
#[inline]
unsafe fn on_instance<R: Outcome>(
    c: fmi2Component,
    func: Func,
    body: impl FnOnce(&mut Instance) -> Result<R>,
) -> fmi2Status {
    let Some(p) = handles::lookup(c) else {
        return fmi2Status::fmi2Error;
    };
    match catch_unwind(AssertUnwindSafe(|| run(&mut *p.as_ptr(), func, body))) {
        Ok(s) => s,
        Err(payload) => after_panic(p, func, payload.as_ref()),
    }
}

#[inline]
fn run<R: Outcome>(
    inst: &mut Instance,
    func: Func,
    body: impl FnOnce(&mut Instance) -> Result<R>,
) -> fmi2Status {
    inst.call(func);
    if let Err(e) = inst.check_state(func) {
        inst.log_error(&e.to_string());
        return fmi2Status::fmi2Error;
    }
    match body(inst) {
        Ok(r) => r.status(),
        Err(e) => {
            inst.log_error(&format!("{}: {e}", func.name()));
            fmi2Status::fmi2Error
        }
    }
}

/// A panic inside a call: the instance goes to the error state, with a log line.
///
/// # Safety
/// As [`on_instance`]; the reference made there is gone (its closure unwound).
#[cold]
#[inline(never)]
unsafe fn after_panic(p: NonNull<Instance>, func: Func, payload: &(dyn Any + Send)) -> fmi2Status {
    let msg = if let Some(s) = payload.downcast_ref::<&str>() {
        s.to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown panic".into()
    };
    guarded((), || {
        let inst = &mut *p.as_ptr();
        inst.state = State::Error;
        inst.log_error(&format!(
            "{}: internal error (panic: {msg}); the instance is now in the error state",
            func.name()
        ));
    });
    fmi2Status::fmi2Error
}

/// A slice from a C array; NULL is allowed only for an empty array.
///
/// # Safety
/// A non-NULL `p` points to `n` valid elements (the FMI calling rules).
#[inline]
unsafe fn slice<'a, T>(p: *const T, n: usize, what: &str) -> Result<&'a [T]> {
    if n == 0 {
        return Ok(&[]);
    }
    if p.is_null() || n > isize::MAX as usize / std::mem::size_of::<T>().max(1) {
        return Err(bad_array(p.is_null(), n, what));
    }
    Ok(std::slice::from_raw_parts(p, n))
}

/// [`slice`] for an output array.
///
/// # Safety
/// As [`slice`], writable.
#[inline]
unsafe fn slice_mut<'a, T>(p: *mut T, n: usize, what: &str) -> Result<&'a mut [T]> {
    if n == 0 {
        return Ok(&mut []);
    }
    if p.is_null() || n > isize::MAX as usize / std::mem::size_of::<T>().max(1) {
        return Err(bad_array(p.is_null(), n, what));
    }
    Ok(std::slice::from_raw_parts_mut(p, n))
}

#[cold]
fn bad_array(null: bool, n: usize, what: &str) -> Error {
    if null {
        Error::Fmi(format!("{what} is NULL (with {n} elements)"))
    } else {
        Error::Fmi(format!("{what}: {n} elements is too many"))
    }
}

/// An out-parameter.
///
/// # Safety
/// A non-NULL `p` is valid for writes.
#[inline]
unsafe fn out<'a, T>(p: *mut T, what: &str) -> Result<&'a mut T> {
    p.as_mut()
        .ok_or_else(|| Error::Fmi(format!("{what} is NULL")))
}

/// A C string argument (None for NULL).
///
/// # Safety
/// A non-NULL `p` is a NUL-terminated string.
unsafe fn c_str(p: fmi2String) -> Option<String> {
    (!p.is_null()).then(|| CStr::from_ptr(p).to_string_lossy().into_owned())
}

fn unsupported(what: &str) -> Error {
    Error::Fmi(format!("{what}: this FMU has no {what} variables"))
}

// ---------------------------------------------------------------------------------------------
// Common functions
// ---------------------------------------------------------------------------------------------

/// Returns "default".
#[no_mangle]
pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
    TYPES_PLATFORM.as_ptr() as *const c_char
}

/// Returns "2.0".
#[no_mangle]
pub extern "C" fn fmi2GetVersion() -> *const c_char {
    FMI_VERSION.as_ptr() as *const c_char
}

#[no_mangle]
pub extern "C" fn fmi2SetDebugLogging(
    c: fmi2Component,
    loggingOn: fmi2Boolean,
    nCategories: usize,
    categories: *const fmi2String,
) -> fmi2Status {
    ffi!(c, SetDebugLogging, |inst| {
        let mut names = Vec::new();
        for &p in slice(categories, nCategories, "categories")? {
            names.push(c_str(p).ok_or_else(|| Error::Fmi("a category name is NULL".into()))?);
        }
        inst.set_debug_logging(loggingOn != fmi2False, &names)
    })
}

/// Creates an instance of the model whose GUID is `fmuGUID`; NULL on any error (logged through
/// the callback when there is one). A binary named after a model (`Bridge.so` in Bridge.fmu)
/// serves only that model's GUIDs; `libvbi_fmu.so` serves every model. The handle is an opaque
/// token of the library's registry of live instances, not a pointer.
#[no_mangle]
pub extern "C" fn fmi2Instantiate(
    instanceName: fmi2String,
    fmuType: fmi2Type,
    fmuGUID: fmi2String,
    fmuResourceLocation: fmi2String,
    functions: *const fmi2CallbackFunctions,
    visible: fmi2Boolean,
    loggingOn: fmi2Boolean,
) -> fmi2Component {
    let _ = (fmuResourceLocation, visible);
    ffi!(
        guarded ptr::null_mut(),
        instantiate(instanceName, fmuType, fmuGUID, functions, loggingOn)
    )
}

/// fmi2Instantiate with its pointers read: the logger first (without one nothing can be
/// reported), then the instance, registered.
///
/// # Safety
/// Non-NULL pointers are valid (the FMI calling rules).
unsafe fn instantiate(
    name: fmi2String,
    fmu_type: fmi2Type,
    guid: fmi2String,
    functions: *const fmi2CallbackFunctions,
    logging_on: fmi2Boolean,
) -> fmi2Component {
    let Some(cb) = functions.as_ref() else {
        return ptr::null_mut();
    };
    let name = c_str(name);
    let log_name =
        CString::new(name.as_deref().unwrap_or("?").replace('\0', "")).unwrap_or_default();
    let Some(logger) = Logger::new(cb.logger, cb.componentEnvironment, log_name) else {
        return ptr::null_mut();
    };
    let guid = c_str(guid);
    let Ok(inst) = Instance::instantiate(
        name.as_deref(),
        fmu_type,
        guid.as_deref(),
        logger,
        logging_on != fmi2False,
    ) else {
        return ptr::null_mut();
    };
    match handles::insert(inst) {
        Ok(c) => c,
        Err((inst, e)) => {
            inst.log_error(&format!("fmi2Instantiate: {e}"));
            ptr::null_mut()
        }
    }
}

/// Frees an instance with the FMU states it still holds. NULL, an already freed or a foreign
/// handle is ignored.
#[no_mangle]
pub extern "C" fn fmi2FreeInstance(c: fmi2Component) {
    // No unsafe here: the registry only compares `c` with its slots.
    guarded((), || {
        if let Some(inst) = handles::remove(c) {
            inst.call(Func::FreeInstance);
            inst.free_event();
        }
    })
}

#[no_mangle]
pub extern "C" fn fmi2SetupExperiment(
    c: fmi2Component,
    toleranceDefined: fmi2Boolean,
    tolerance: fmi2Real,
    startTime: fmi2Real,
    stopTimeDefined: fmi2Boolean,
    stopTime: fmi2Real,
) -> fmi2Status {
    ffi!(c, SetupExperiment, |inst| inst.setup_experiment(
        (toleranceDefined != fmi2False).then_some(tolerance),
        startTime,
        (stopTimeDefined != fmi2False).then_some(stopTime),
    ))
}

#[no_mangle]
pub extern "C" fn fmi2EnterInitializationMode(c: fmi2Component) -> fmi2Status {
    ffi!(c, EnterInitializationMode, |inst| inst
        .enter_initialization_mode())
}

#[no_mangle]
pub extern "C" fn fmi2ExitInitializationMode(c: fmi2Component) -> fmi2Status {
    ffi!(c, ExitInitializationMode, |inst| inst
        .exit_initialization_mode())
}

#[no_mangle]
pub extern "C" fn fmi2Terminate(c: fmi2Component) -> fmi2Status {
    ffi!(c, Terminate, |inst| inst.terminate())
}

#[no_mangle]
pub extern "C" fn fmi2Reset(c: fmi2Component) -> fmi2Status {
    ffi!(c, Reset, |inst| inst.reset())
}

#[no_mangle]
pub extern "C" fn fmi2GetReal(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Real,
) -> fmi2Status {
    ffi!(c, GetReal, |inst| inst.get_real(
        slice(vr, nvr, "vr[]")?,
        slice_mut(value, nvr, "value[]")?
    ))
}

#[no_mangle]
pub extern "C" fn fmi2GetInteger(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Integer,
) -> fmi2Status {
    ffi!(c, GetInteger, |inst| inst.get_integer(
        slice(vr, nvr, "vr[]")?,
        slice_mut(value, nvr, "value[]")?
    ))
}

#[no_mangle]
pub extern "C" fn fmi2GetBoolean(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    let _ = (vr, nvr, value);
    ffi!(c, GetBoolean, |_inst| Err::<(), _>(unsupported("Boolean")))
}

#[no_mangle]
pub extern "C" fn fmi2GetString(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2String,
) -> fmi2Status {
    let _ = (vr, nvr, value);
    ffi!(c, GetString, |_inst| Err::<(), _>(unsupported("String")))
}

#[no_mangle]
pub extern "C" fn fmi2SetReal(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Real,
) -> fmi2Status {
    ffi!(c, SetReal, |inst| inst.set_real(
        slice(vr, nvr, "vr[]")?,
        slice(value, nvr, "value[]")?
    ))
}

#[no_mangle]
pub extern "C" fn fmi2SetInteger(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Integer,
) -> fmi2Status {
    ffi!(c, SetInteger, |inst| inst.set_integer(
        slice(vr, nvr, "vr[]")?,
        slice(value, nvr, "value[]")?
    ))
}

#[no_mangle]
pub extern "C" fn fmi2SetBoolean(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Boolean,
) -> fmi2Status {
    let _ = (vr, nvr, value);
    ffi!(c, SetBoolean, |_inst| Err::<(), _>(unsupported("Boolean")))
}

#[no_mangle]
pub extern "C" fn fmi2SetString(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2String,
) -> fmi2Status {
    let _ = (vr, nvr, value);
    ffi!(c, SetString, |_inst| Err::<(), _>(unsupported("String")))
}

/// Saves the instance's state into `*FMUstate`: a new state when `*FMUstate` is NULL, else the
/// live state it names is overwritten. The instance owns its states: those not freed with
/// fmi2FreeFMUstate are freed by fmi2FreeInstance.
#[no_mangle]
pub extern "C" fn fmi2GetFMUstate(c: fmi2Component, FMUstate: *mut fmi2FMUstate) -> fmi2Status {
    ffi!(c, GetFMUstate, |inst| {
        let slot = out(FMUstate, "FMUstate")?;
        *slot = inst.save_state(*slot)?;
        Ok(())
    })
}

#[no_mangle]
pub extern "C" fn fmi2SetFMUstate(c: fmi2Component, FMUstate: fmi2FMUstate) -> fmi2Status {
    ffi!(c, SetFMUstate, |inst| inst.restore_state(FMUstate))
}

/// Frees `*FMUstate` and sets it to NULL (a NULL `*FMUstate` is a no-op; a state that is not a
/// live state of this instance is an error).
#[no_mangle]
pub extern "C" fn fmi2FreeFMUstate(c: fmi2Component, FMUstate: *mut fmi2FMUstate) -> fmi2Status {
    ffi!(c, FreeFMUstate, |inst| {
        let slot = out(FMUstate, "FMUstate")?;
        if !slot.is_null() {
            inst.free_state(*slot)?;
            *slot = ptr::null_mut();
        }
        Ok(())
    })
}

#[no_mangle]
pub extern "C" fn fmi2SerializedFMUstateSize(
    c: fmi2Component,
    FMUstate: fmi2FMUstate,
    size: *mut usize,
) -> fmi2Status {
    ffi!(c, SerializedFMUstateSize, |inst| {
        let n = inst.serialize_state(FMUstate)?.len();
        *out(size, "size")? = n;
        Ok(())
    })
}

#[no_mangle]
pub extern "C" fn fmi2SerializeFMUstate(
    c: fmi2Component,
    FMUstate: fmi2FMUstate,
    serializedState: *mut fmi2Byte,
    size: usize,
) -> fmi2Status {
    ffi!(c, SerializeFMUstate, |inst| {
        let bytes = inst.serialize_state(FMUstate)?;
        if size < bytes.len() {
            return Err(Error::Fmi(format!(
                "buffer of {size} bytes is too small, {} needed (fmi2SerializedFMUstateSize)",
                bytes.len()
            )));
        }
        slice_mut(serializedState as *mut u8, bytes.len(), "serializedState")?
            .copy_from_slice(&bytes);
        Ok(())
    })
}

/// A state from bytes of fmi2SerializeFMUstate, into `*FMUstate` (a new state when NULL, else
/// the live state it names is overwritten).
#[no_mangle]
pub extern "C" fn fmi2DeSerializeFMUstate(
    c: fmi2Component,
    serializedState: *const fmi2Byte,
    size: usize,
    FMUstate: *mut fmi2FMUstate,
) -> fmi2Status {
    ffi!(c, DeSerializeFMUstate, |inst| {
        let slot = out(FMUstate, "FMUstate")?;
        let bytes = slice(serializedState as *const u8, size, "serializedState")?;
        *slot = inst.deserialize_state(bytes, *slot)?;
        Ok(())
    })
}

/// `providesDirectionalDerivative="true"`: the step response. After fmi2DoStep(t, h), the
/// derivatives of the outputs at t + h with respect to each input held shifted by a constant
/// over that step; before any step, the direct feedthrough.
#[no_mangle]
pub extern "C" fn fmi2GetDirectionalDerivative(
    c: fmi2Component,
    vUnknown_ref: *const fmi2ValueReference,
    nUnknown: usize,
    vKnown_ref: *const fmi2ValueReference,
    nKnown: usize,
    dvKnown: *const fmi2Real,
    dvUnknown: *mut fmi2Real,
) -> fmi2Status {
    ffi!(c, GetDirectionalDerivative, |inst| inst
        .directional_derivative(
            slice(vUnknown_ref, nUnknown, "vUnknown_ref[]")?,
            slice(vKnown_ref, nKnown, "vKnown_ref[]")?,
            slice(dvKnown, nKnown, "dvKnown[]")?,
            slice_mut(dvUnknown, nUnknown, "dvUnknown[]")?
        ))
}

// ---------------------------------------------------------------------------------------------
// Co-Simulation functions
// ---------------------------------------------------------------------------------------------

#[no_mangle]
pub extern "C" fn fmi2SetRealInputDerivatives(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    order: *const fmi2Integer,
    value: *const fmi2Real,
) -> fmi2Status {
    ffi!(c, SetRealInputDerivatives, |inst| inst
        .set_input_derivatives(
            slice(vr, nvr, "vr[]")?,
            slice(order, nvr, "order[]")?,
            slice(value, nvr, "value[]")?
        ))
}

#[no_mangle]
pub extern "C" fn fmi2GetRealOutputDerivatives(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    order: *const fmi2Integer,
    value: *mut fmi2Real,
) -> fmi2Status {
    ffi!(c, GetRealOutputDerivatives, |inst| inst
        .get_output_derivatives(
            slice(vr, nvr, "vr[]")?,
            slice(order, nvr, "order[]")?,
            slice_mut(value, nvr, "value[]")?
        ))
}

#[no_mangle]
pub extern "C" fn fmi2DoStep(
    c: fmi2Component,
    currentCommunicationPoint: fmi2Real,
    communicationStepSize: fmi2Real,
    noSetFMUStatePriorToCurrentPoint: fmi2Boolean,
) -> fmi2Status {
    ffi!(c, DoStep, |inst| inst.do_step(
        currentCommunicationPoint,
        communicationStepSize,
        noSetFMUStatePriorToCurrentPoint != fmi2False,
    ))
}

/// Steps are synchronous, so there is never a step to cancel: fmi2Error with a log message.
#[no_mangle]
pub extern "C" fn fmi2CancelStep(c: fmi2Component) -> fmi2Status {
    ffi!(c, CancelStep, |_inst| Err::<(), _>(Error::Fmi(
        "no asynchronous step to cancel".into()
    )))
}

/// A status kind that these FMUs do not provide: fmi2Discard with a log line, as the standard
/// asks (nothing is written).
fn not_available(inst: &Instance, func: Func, s: fmi2StatusKind) -> fmi2Status {
    inst.log(
        fmi2Status::fmi2Discard,
        "logStatusDiscard",
        &format!(
            "{}: status kind {s} is not available (steps are synchronous)",
            func.name()
        ),
    );
    fmi2Status::fmi2Discard
}

/// `fmi2DoStepStatus` and `fmi2PendingStatus` are not available (steps never return
/// fmi2Pending): fmi2Discard.
#[no_mangle]
pub extern "C" fn fmi2GetStatus(
    c: fmi2Component,
    s: fmi2StatusKind,
    value: *mut fmi2Status,
) -> fmi2Status {
    ffi!(c, GetStatus, |inst| {
        out(value, "value")?;
        Ok(not_available(inst, Func::GetStatus, s))
    })
}

/// `fmi2LastSuccessfulTime`: the FMU's current time.
#[no_mangle]
pub extern "C" fn fmi2GetRealStatus(
    c: fmi2Component,
    s: fmi2StatusKind,
    value: *mut fmi2Real,
) -> fmi2Status {
    ffi!(c, GetRealStatus, |inst| {
        let v = out(value, "value")?;
        if s != fmi2LastSuccessfulTime {
            return Ok(not_available(inst, Func::GetRealStatus, s));
        }
        *v = inst.time();
        Ok(fmi2Status::fmi2OK)
    })
}

#[no_mangle]
pub extern "C" fn fmi2GetIntegerStatus(
    c: fmi2Component,
    s: fmi2StatusKind,
    value: *mut fmi2Integer,
) -> fmi2Status {
    ffi!(c, GetIntegerStatus, |inst| {
        out(value, "value")?;
        Ok(not_available(inst, Func::GetIntegerStatus, s))
    })
}

/// `fmi2Terminated`: false (these FMUs never ask to end the simulation).
#[no_mangle]
pub extern "C" fn fmi2GetBooleanStatus(
    c: fmi2Component,
    s: fmi2StatusKind,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    ffi!(c, GetBooleanStatus, |inst| {
        let v = out(value, "value")?;
        if s != fmi2Terminated {
            return Ok(not_available(inst, Func::GetBooleanStatus, s));
        }
        *v = fmi2False;
        Ok(fmi2Status::fmi2OK)
    })
}

#[no_mangle]
pub extern "C" fn fmi2GetStringStatus(
    c: fmi2Component,
    s: fmi2StatusKind,
    value: *mut fmi2String,
) -> fmi2Status {
    ffi!(c, GetStringStatus, |inst| {
        out(value, "value")?;
        Ok(not_available(inst, Func::GetStringStatus, s))
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bridge::VR_MID_W;
    use std::sync::Mutex;

    /// The messages logged to one test (its component environment).
    type Log = Mutex<Vec<String>>;

    type FixedLogger = unsafe extern "C" fn(
        fmi2ComponentEnvironment,
        fmi2String,
        fmi2Status,
        fmi2String,
        fmi2String,
        *const c_char,
    );

    type VariadicLogger = unsafe extern "C" fn(
        fmi2ComponentEnvironment,
        fmi2String,
        fmi2Status,
        fmi2String,
        fmi2String,
        ...
    );

    /// Records the message; the library always logs `"%s", message`.
    unsafe extern "C" fn record(
        env: fmi2ComponentEnvironment,
        _name: fmi2String,
        _status: fmi2Status,
        _category: fmi2String,
        _format: fmi2String,
        message: *const c_char,
    ) {
        let log = &*(env as *const Log);
        let msg = CStr::from_ptr(message).to_string_lossy().into_owned();
        log.lock().unwrap().push(msg);
    }

    fn callbacks(log: &Log) -> fmi2CallbackFunctions {
        // SAFETY: the library's messages are `"%s", message`, and on x86-64 and AArch64 Linux a
        // variadic call passes those fixed arguments as a non-variadic callee reads them (as in
        // tests/common/mod.rs).
        let logger =
            unsafe { std::mem::transmute::<FixedLogger, VariadicLogger>(record as FixedLogger) };
        fmi2CallbackFunctions {
            logger: Some(logger),
            allocateMemory: None,
            freeMemory: None,
            stepFinished: None,
            componentEnvironment: log as *const Log as *mut _,
        }
    }

    /// Hides the message of the injected panic (other panics print as usual).
    fn quiet_test_hook_panics() {
        static ONCE: std::sync::Once = std::sync::Once::new();
        ONCE.call_once(|| {
            let default = std::panic::take_hook();
            std::panic::set_hook(Box::new(move |info| {
                let hook = info
                    .payload()
                    .downcast_ref::<&str>()
                    .is_some_and(|s| s.starts_with("test hook:"));
                if !hook {
                    default(info);
                }
            }));
        });
    }

    #[test]
    fn a_panic_inside_a_call_returns_error_and_leaves_a_usable_instance() {
        quiet_test_hook_panics();
        let log = Log::default();
        let cb = callbacks(&log);
        let guid = CString::new(crate::BRIDGE_GUID).unwrap();
        let c = fmi2Instantiate(
            c"t".as_ptr(),
            fmi2CoSimulation,
            guid.as_ptr(),
            ptr::null(),
            &cb,
            fmi2False,
            fmi2False,
        );
        assert!(!c.is_null());
        let ok = fmi2Status::fmi2OK;
        let err = fmi2Status::fmi2Error;
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), ok);
        assert_eq!(fmi2EnterInitializationMode(c), ok);
        assert_eq!(fmi2ExitInitializationMode(c), ok);
        let state = || unsafe { handles::instance(c) }.unwrap().state;
        unsafe { handles::instance(c) }
            .unwrap()
            .panic_in_next_step();
        assert_eq!(fmi2DoStep(c, 0.0, 0.01, fmi2False), err);
        assert_eq!(state(), State::Error);
        let last = || log.lock().unwrap().last().cloned().unwrap_or_default();
        let msg = last();
        assert!(msg.contains("panic") && msg.contains("fmi2DoStep"), "{msg}");
        assert!(msg.contains("test hook"), "{msg}");
        assert_eq!(fmi2DoStep(c, 0.0, 0.01, fmi2False), err);
        assert!(
            last().contains("not allowed in state 'error'"),
            "{}",
            last()
        );
        let mut w = [f64::NAN];
        assert_eq!(fmi2GetReal(c, [VR_MID_W].as_ptr(), 1, w.as_mut_ptr()), ok);
        assert!(w[0].is_finite(), "values stay readable in the error state");
        assert_eq!(fmi2Reset(c), ok);
        assert_eq!(fmi2EnterInitializationMode(c), ok);
        assert_eq!(fmi2ExitInitializationMode(c), ok);
        assert_eq!(
            fmi2DoStep(c, 0.0, 0.01, fmi2False),
            ok,
            "the hook fires once"
        );
        fmi2FreeInstance(c);
        assert_eq!(fmi2DoStep(c, 0.01, 0.01, fmi2False), err, "freed");
    }
}
