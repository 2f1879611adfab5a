//! The C ABI: every function of FMI 2.0 `fmi2Functions.h` for Co-Simulation (and the common ones).
//!
//! This is the only `extern "C"` module. Each function starts with a panic boundary
//! (`catch_unwind` → fmi2Error), checks every pointer for NULL, turns pointers into slices, calls
//! the safe [`Instance`] and converts its `Result` into an `fmi2Status`, here and only here.
//! Outputs are written only when the call succeeds. Each is a plain `pub extern "C" fn` (C cannot
//! honour Rust's `unsafe fn`); the body wraps the pointer handling in one `unsafe` block: non-NULL
//! pointers must be valid for the given sizes, which the FMI 2.0 calling rules require of the caller.

// not_unsafe_ptr_arg_deref: the exports take raw pointers by the FMI 2.0 C signatures; each is
// null-checked before use (see `slice`, `out_ptr`, `instance`).
#![allow(
    non_snake_case,
    clippy::missing_safety_doc,
    clippy::not_unsafe_ptr_arg_deref
)]

use std::ffi::{c_char, c_int, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::ptr;

use crate::fmustate::{SavedState, LIVE_TAG};
use crate::instance::{Instance, INSTANCE_TAG};
use crate::state_machine::{Func, State};
use crate::types::*;
use vbi_core::{Error, Result};

fn panic_message(p: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        s.to_string()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown panic".into()
    }
}

/// The instance behind `c`, or None for NULL or a pointer that is not a live instance.
unsafe fn instance<'a>(c: fmi2Component) -> Option<&'a mut Instance> {
    if c.is_null() {
        return None;
    }
    let inst = &mut *(c as *mut Instance);
    (inst.tag == INSTANCE_TAG).then_some(inst)
}

/// The panic boundary and status conversion around one call on an instance.
unsafe fn call(
    c: fmi2Component,
    func: Func,
    body: impl FnOnce(&mut Instance) -> Result<fmi2Status>,
) -> fmi2Status {
    let r = catch_unwind(AssertUnwindSafe(|| {
        let Some(inst) = instance(c) else {
            return fmi2Status::fmi2Error;
        };
        inst.call(func);
        if let Err(e) = inst.check_state(func) {
            inst.log_error(&e.to_string());
            return fmi2Status::fmi2Error;
        }
        match body(inst) {
            Ok(s) => s,
            Err(e) => {
                inst.log_error(&format!("{}: {e}", func.name()));
                fmi2Status::fmi2Error
            }
        }
    }));
    match r {
        Ok(s) => s,
        Err(p) => {
            let msg = panic_message(p.as_ref());
            let _ = catch_unwind(AssertUnwindSafe(|| {
                if let Some(inst) = instance(c) {
                    inst.state = State::Error;
                    inst.log_error(&format!(
                        "{}: internal error (panic: {msg}); the instance is now in the error state",
                        func.name()
                    ));
                }
            }));
            fmi2Status::fmi2Error
        }
    }
}

/// A slice from a C array; NULL is allowed only for an empty array.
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

unsafe fn out_ptr<'a, T>(p: *mut T, what: &str) -> Result<&'a mut T> {
    p.as_mut()
        .ok_or_else(|| Error::Fmi(format!("{what} is NULL")))
}

unsafe fn saved<'a>(s: fmi2FMUstate) -> Result<&'a mut SavedState> {
    let st = (s as *mut SavedState)
        .as_mut()
        .ok_or_else(|| Error::Fmi("FMUstate is NULL".into()))?;
    if st.tag != LIVE_TAG {
        return Err(Error::Fmi(
            "FMUstate is not a live state of this library".into(),
        ));
    }
    Ok(st)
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
    // SAFETY: pointers come from the C caller; `call` and the slice helpers null-check them and
    // the caller guarantees non-NULL ones are valid for the given sizes (FMI 2.0 calling rules).
    unsafe {
        call(c, Func::SetDebugLogging, |inst| {
            let cats = slice(categories, nCategories, "categories")?;
            let mut names = Vec::with_capacity(cats.len());
            for &p in cats {
                if p.is_null() {
                    return Err(Error::Fmi("a category name is NULL".into()));
                }
                names.push(CStr::from_ptr(p).to_string_lossy().into_owned());
            }
            inst.set_debug_logging(loggingOn != fmi2False, &names)?;
            Ok(fmi2Status::fmi2OK)
        })
    }
}

/// Creates an instance of the model whose GUID is `fmuGUID` (Bridge, Vehicle or MovingForce);
/// NULL on any error (logged through the callback when there is one).
#[no_mangle]
pub extern "C" fn fmi2Instantiate(
    instanceName: fmi2String,
    fmuType: c_int,
    fmuGUID: fmi2String,
    fmuResourceLocation: fmi2String,
    functions: *const fmi2CallbackFunctions,
    visible: fmi2Boolean,
    loggingOn: fmi2Boolean,
) -> fmi2Component {
    // SAFETY: pointers come from the C caller; `call` and the slice helpers null-check them and
    // the caller guarantees non-NULL ones are valid for the given sizes (FMI 2.0 calling rules).
    unsafe {
        let r = catch_unwind(AssertUnwindSafe(|| {
            let _ = (fmuResourceLocation, visible);
            let Some(cb) = functions.as_ref() else {
                return ptr::null_mut();
            };
            let name = if instanceName.is_null() {
                None
            } else {
                Some(CStr::from_ptr(instanceName).to_string_lossy().into_owned())
            };
            let log_name =
                CString::new(name.clone().unwrap_or_else(|| "?".into()).replace('\0', ""))
                    .unwrap_or_default();
            let Some(logger) = Logger::new(cb.logger, cb.componentEnvironment, log_name) else {
                return ptr::null_mut();
            };
            let fail = |msg: &str| {
                logger.log(
                    fmi2Status::fmi2Error,
                    "logStatusError",
                    &format!("fmi2Instantiate: {msg}"),
                );
                ptr::null_mut()
            };
            match &name {
                None => return fail("instanceName is NULL"),
                Some(n) if n.is_empty() => return fail("instanceName is empty"),
                _ => {}
            }
            if fmuType != fmi2CoSimulation {
                return fail(&format!(
                "fmuType {fmuType} is not supported: these FMUs are Co-Simulation only (fmi2CoSimulation = 1)"
            ));
            }
            if fmuGUID.is_null() {
                return fail("fmuGUID is NULL");
            }
            let guid = CStr::from_ptr(fmuGUID).to_string_lossy().into_owned();
            match Instance::new(&guid, logger, loggingOn != fmi2False) {
                Ok(inst) => Box::into_raw(Box::new(inst)) as fmi2Component,
                Err(_) => ptr::null_mut(),
            }
        }));
        r.unwrap_or(ptr::null_mut())
    }
}

/// Frees an instance (NULL is ignored).
#[no_mangle]
pub extern "C" fn fmi2FreeInstance(c: fmi2Component) {
    // SAFETY: pointers come from the C caller; `call` and the slice helpers null-check them and
    // the caller guarantees non-NULL ones are valid for the given sizes (FMI 2.0 calling rules).
    unsafe {
        let _ = catch_unwind(AssertUnwindSafe(|| {
            if let Some(inst) = instance(c) {
                inst.call(Func::FreeInstance);
                inst.event("fmi2FreeInstance: instance freed");
                inst.tag = 0;
                drop(Box::from_raw(c as *mut Instance));
            }
        }));
    }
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
    // SAFETY: pointers come from the C caller; `call` and the slice helpers null-check them and
    // the caller guarantees non-NULL ones are valid for the given sizes (FMI 2.0 calling rules).
    unsafe {
        call(c, Func::SetupExperiment, |inst| {
            inst.setup_experiment(
                (toleranceDefined != fmi2False).then_some(tolerance),
                startTime,
                (stopTimeDefined != fmi2False).then_some(stopTime),
            )?;
            Ok(fmi2Status::fmi2OK)
        })
    }
}

#[no_mangle]
pub extern "C" fn fmi2EnterInitializationMode(c: fmi2Component) -> fmi2Status {
    // SAFETY: pointers come from the C caller; `call` and the slice helpers null-check them and
    // the caller guarantees non-NULL ones are valid for the given sizes (FMI 2.0 calling rules).
    unsafe {
        call(c, Func::EnterInitializationMode, |inst| {
            inst.enter_initialization_mode()?;
            Ok(fmi2Status::fmi2OK)
        })
    }
}

#[no_mangle]
pub extern "C" fn fmi2ExitInitializationMode(c: fmi2Component) -> fmi2Status {
    // SAFETY: pointers come from the C caller; `call` and the slice helpers null-check them and
    // the caller guarantees non-NULL ones are valid for the given sizes (FMI 2.0 calling rules).
    unsafe {
        call(c, Func::ExitInitializationMode, |inst| {
            inst.exit_initialization_mode()?;
            Ok(fmi2Status::fmi2OK)
        })
    }
}

#[no_mangle]
pub extern "C" fn fmi2Terminate(c: fmi2Component) -> fmi2Status {
    // SAFETY: pointers come from the C caller; `call` and the slice helpers null-check them and
    // the caller guarantees non-NULL ones are valid for the given sizes (FMI 2.0 calling rules).
    unsafe {
        call(c, Func::Terminate, |inst| {
            inst.terminate()?;
            Ok(fmi2Status::fmi2OK)
        })
    }
}

#[no_mangle]
pub extern "C" fn fmi2Reset(c: fmi2Component) -> fmi2Status {
    // SAFETY: pointers come from the C caller; `call` and the slice helpers null-check them and
    // the caller guarantees non-NULL ones are valid for the given sizes (FMI 2.0 calling rules).
    unsafe {
        call(c, Func::Reset, |inst| {
            inst.reset()?;
            Ok(fmi2Status::fmi2OK)
        })
    }
}

#[no_mangle]
pub extern "C" fn fmi2GetReal(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Real,
) -> fmi2Status {
    // SAFETY: pointers come from the C caller; `call` and the slice helpers null-check them and
    // the caller guarantees non-NULL ones are valid for the given sizes (FMI 2.0 calling rules).
    unsafe {
        call(c, Func::GetReal, |inst| {
            let vrs = slice(vr, nvr, "vr[]")?;
            let out = slice_mut(value, nvr, "value[]")?;
            inst.get_real(vrs, out)?;
            Ok(fmi2Status::fmi2OK)
        })
    }
}

#[no_mangle]
pub extern "C" fn fmi2GetInteger(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Integer,
) -> fmi2Status {
    // SAFETY: pointers come from the C caller; `call` and the slice helpers null-check them and
    // the caller guarantees non-NULL ones are valid for the given sizes (FMI 2.0 calling rules).
    unsafe {
        call(c, Func::GetInteger, |inst| {
            let vrs = slice(vr, nvr, "vr[]")?;
            let out = slice_mut(value, nvr, "value[]")?;
            inst.get_integer(vrs, out)?;
            Ok(fmi2Status::fmi2OK)
        })
    }
}

#[no_mangle]
pub extern "C" fn fmi2GetBoolean(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    // SAFETY: pointers come from the C caller; `call` and the slice helpers null-check them and
    // the caller guarantees non-NULL ones are valid for the given sizes (FMI 2.0 calling rules).
    unsafe {
        call(c, Func::GetBoolean, |_| {
            let _ = (vr, nvr, value);
            Err(unsupported("Boolean"))
        })
    }
}

#[no_mangle]
pub extern "C" fn fmi2GetString(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2String,
) -> fmi2Status {
    // SAFETY: pointers come from the C caller; `call` and the slice helpers null-check them and
    // the caller guarantees non-NULL ones are valid for the given sizes (FMI 2.0 calling rules).
    unsafe {
        call(c, Func::GetString, |_| {
            let _ = (vr, nvr, value);
            Err(unsupported("String"))
        })
    }
}

#[no_mangle]
pub extern "C" fn fmi2SetReal(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Real,
) -> fmi2Status {
    // SAFETY: pointers come from the C caller; `call` and the slice helpers null-check them and
    // the caller guarantees non-NULL ones are valid for the given sizes (FMI 2.0 calling rules).
    unsafe {
        call(c, Func::SetReal, |inst| {
            let vrs = slice(vr, nvr, "vr[]")?;
            let vals = slice(value, nvr, "value[]")?;
            inst.set_real(vrs, vals)?;
            Ok(fmi2Status::fmi2OK)
        })
    }
}

#[no_mangle]
pub extern "C" fn fmi2SetInteger(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Integer,
) -> fmi2Status {
    // SAFETY: pointers come from the C caller; `call` and the slice helpers null-check them and
    // the caller guarantees non-NULL ones are valid for the given sizes (FMI 2.0 calling rules).
    unsafe {
        call(c, Func::SetInteger, |inst| {
            let vrs = slice(vr, nvr, "vr[]")?;
            let vals = slice(value, nvr, "value[]")?;
            inst.set_integer(vrs, vals)?;
            Ok(fmi2Status::fmi2OK)
        })
    }
}

#[no_mangle]
pub extern "C" fn fmi2SetBoolean(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Boolean,
) -> fmi2Status {
    // SAFETY: pointers come from the C caller; `call` and the slice helpers null-check them and
    // the caller guarantees non-NULL ones are valid for the given sizes (FMI 2.0 calling rules).
    unsafe {
        call(c, Func::SetBoolean, |_| {
            let _ = (vr, nvr, value);
            Err(unsupported("Boolean"))
        })
    }
}

#[no_mangle]
pub extern "C" fn fmi2SetString(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2String,
) -> fmi2Status {
    // SAFETY: pointers come from the C caller; `call` and the slice helpers null-check them and
    // the caller guarantees non-NULL ones are valid for the given sizes (FMI 2.0 calling rules).
    unsafe {
        call(c, Func::SetString, |_| {
            let _ = (vr, nvr, value);
            Err(unsupported("String"))
        })
    }
}

/// Saves the instance's state into `*FMUstate` (a new state when `*FMUstate` is NULL, else the
/// existing one is overwritten).
#[no_mangle]
pub extern "C" fn fmi2GetFMUstate(c: fmi2Component, FMUstate: *mut fmi2FMUstate) -> fmi2Status {
    // SAFETY: pointers come from the C caller; `call` and the slice helpers null-check them and
    // the caller guarantees non-NULL ones are valid for the given sizes (FMI 2.0 calling rules).
    unsafe {
        call(c, Func::GetFMUstate, |inst| {
            let slot = out_ptr(FMUstate, "FMUstate")?;
            let snap = inst.snapshot();
            if slot.is_null() {
                *slot = Box::into_raw(Box::new(SavedState::new(snap))) as fmi2FMUstate;
            } else {
                saved(*slot)?.snapshot = snap;
            }
            inst.event(&format!("FMU state saved at t = {} s", inst.time()));
            Ok(fmi2Status::fmi2OK)
        })
    }
}

#[no_mangle]
pub extern "C" fn fmi2SetFMUstate(c: fmi2Component, FMUstate: fmi2FMUstate) -> fmi2Status {
    // SAFETY: pointers come from the C caller; `call` and the slice helpers null-check them and
    // the caller guarantees non-NULL ones are valid for the given sizes (FMI 2.0 calling rules).
    unsafe {
        call(c, Func::SetFMUstate, |inst| {
            let s = saved(FMUstate)?;
            inst.restore(&s.snapshot.clone())?;
            Ok(fmi2Status::fmi2OK)
        })
    }
}

/// Frees `*FMUstate` and sets it to NULL (a NULL `*FMUstate` is a no-op).
#[no_mangle]
pub extern "C" fn fmi2FreeFMUstate(c: fmi2Component, FMUstate: *mut fmi2FMUstate) -> fmi2Status {
    // SAFETY: pointers come from the C caller; `call` and the slice helpers null-check them and
    // the caller guarantees non-NULL ones are valid for the given sizes (FMI 2.0 calling rules).
    unsafe {
        call(c, Func::FreeFMUstate, |_| {
            let slot = out_ptr(FMUstate, "FMUstate")?;
            if slot.is_null() {
                return Ok(fmi2Status::fmi2OK);
            }
            let s = saved(*slot)?;
            s.tag = 0;
            drop(Box::from_raw(*slot as *mut SavedState));
            *slot = ptr::null_mut();
            Ok(fmi2Status::fmi2OK)
        })
    }
}

#[no_mangle]
pub extern "C" fn fmi2SerializedFMUstateSize(
    c: fmi2Component,
    FMUstate: fmi2FMUstate,
    size: *mut usize,
) -> fmi2Status {
    // SAFETY: pointers come from the C caller; `call` and the slice helpers null-check them and
    // the caller guarantees non-NULL ones are valid for the given sizes (FMI 2.0 calling rules).
    unsafe {
        call(c, Func::SerializedFMUstateSize, |inst| {
            let s = saved(FMUstate)?;
            let out = out_ptr(size, "size")?;
            *out = inst.serialize(&s.snapshot)?.len();
            Ok(fmi2Status::fmi2OK)
        })
    }
}

#[no_mangle]
pub extern "C" fn fmi2SerializeFMUstate(
    c: fmi2Component,
    FMUstate: fmi2FMUstate,
    serializedState: *mut fmi2Byte,
    size: usize,
) -> fmi2Status {
    // SAFETY: pointers come from the C caller; `call` and the slice helpers null-check them and
    // the caller guarantees non-NULL ones are valid for the given sizes (FMI 2.0 calling rules).
    unsafe {
        call(c, Func::SerializeFMUstate, |inst| {
            let s = saved(FMUstate)?;
            let bytes = inst.serialize(&s.snapshot)?;
            if size < bytes.len() {
                return Err(Error::Fmi(format!(
                    "buffer of {size} bytes is too small, {} needed (fmi2SerializedFMUstateSize)",
                    bytes.len()
                )));
            }
            let out = slice_mut(serializedState as *mut u8, bytes.len(), "serializedState")?;
            out.copy_from_slice(&bytes);
            Ok(fmi2Status::fmi2OK)
        })
    }
}

#[no_mangle]
pub extern "C" fn fmi2DeSerializeFMUstate(
    c: fmi2Component,
    serializedState: *const fmi2Byte,
    size: usize,
    FMUstate: *mut fmi2FMUstate,
) -> fmi2Status {
    // SAFETY: pointers come from the C caller; `call` and the slice helpers null-check them and
    // the caller guarantees non-NULL ones are valid for the given sizes (FMI 2.0 calling rules).
    unsafe {
        call(c, Func::DeSerializeFMUstate, |inst| {
            let slot = out_ptr(FMUstate, "FMUstate")?;
            let bytes = slice(serializedState as *const u8, size, "serializedState")?;
            let snap = inst.deserialize(bytes)?;
            if slot.is_null() {
                *slot = Box::into_raw(Box::new(SavedState::new(snap))) as fmi2FMUstate;
            } else {
                saved(*slot)?.snapshot = snap;
            }
            Ok(fmi2Status::fmi2OK)
        })
    }
}

/// Not provided (`providesDirectionalDerivative="false"`): fmi2Error with a log message.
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
    // SAFETY: pointers come from the C caller; `call` and the slice helpers null-check them and
    // the caller guarantees non-NULL ones are valid for the given sizes (FMI 2.0 calling rules).
    unsafe {
        call(c, Func::GetDirectionalDerivative, |_| {
            let _ = (
                vUnknown_ref,
                nUnknown,
                vKnown_ref,
                nKnown,
                dvKnown,
                dvUnknown,
            );
            Err(Error::Fmi(
                "not provided by these FMUs (providesDirectionalDerivative = false)".into(),
            ))
        })
    }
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
    // SAFETY: pointers come from the C caller; `call` and the slice helpers null-check them and
    // the caller guarantees non-NULL ones are valid for the given sizes (FMI 2.0 calling rules).
    unsafe {
        call(c, Func::SetRealInputDerivatives, |inst| {
            let vrs = slice(vr, nvr, "vr[]")?;
            let ord = slice(order, nvr, "order[]")?;
            let vals = slice(value, nvr, "value[]")?;
            inst.set_input_derivatives(vrs, ord, vals)?;
            Ok(fmi2Status::fmi2OK)
        })
    }
}

#[no_mangle]
pub extern "C" fn fmi2GetRealOutputDerivatives(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    order: *const fmi2Integer,
    value: *mut fmi2Real,
) -> fmi2Status {
    // SAFETY: pointers come from the C caller; `call` and the slice helpers null-check them and
    // the caller guarantees non-NULL ones are valid for the given sizes (FMI 2.0 calling rules).
    unsafe {
        call(c, Func::GetRealOutputDerivatives, |inst| {
            let vrs = slice(vr, nvr, "vr[]")?;
            let ord = slice(order, nvr, "order[]")?;
            let out = slice_mut(value, nvr, "value[]")?;
            inst.get_output_derivatives(vrs, ord, out)?;
            Ok(fmi2Status::fmi2OK)
        })
    }
}

#[no_mangle]
pub extern "C" fn fmi2DoStep(
    c: fmi2Component,
    currentCommunicationPoint: fmi2Real,
    communicationStepSize: fmi2Real,
    noSetFMUStatePriorToCurrentPoint: fmi2Boolean,
) -> fmi2Status {
    // SAFETY: pointers come from the C caller; `call` and the slice helpers null-check them and
    // the caller guarantees non-NULL ones are valid for the given sizes (FMI 2.0 calling rules).
    unsafe {
        call(c, Func::DoStep, |inst| {
            inst.do_step(
                currentCommunicationPoint,
                communicationStepSize,
                noSetFMUStatePriorToCurrentPoint != fmi2False,
            )?;
            Ok(fmi2Status::fmi2OK)
        })
    }
}

/// Steps are synchronous, so there is never a step to cancel: fmi2Error with a log message.
#[no_mangle]
pub extern "C" fn fmi2CancelStep(c: fmi2Component) -> fmi2Status {
    // SAFETY: pointers come from the C caller; `call` and the slice helpers null-check them and
    // the caller guarantees non-NULL ones are valid for the given sizes (FMI 2.0 calling rules).
    unsafe {
        call(c, Func::CancelStep, |_| {
            Err(Error::Fmi("no asynchronous step to cancel".into()))
        })
    }
}

/// `fmi2DoStepStatus` and `fmi2PendingStatus` are not available (steps never return
/// fmi2Pending): fmi2Discard, as the standard asks.
#[no_mangle]
pub extern "C" fn fmi2GetStatus(c: fmi2Component, s: c_int, value: *mut fmi2Status) -> fmi2Status {
    // SAFETY: pointers come from the C caller; `call` and the slice helpers null-check them and
    // the caller guarantees non-NULL ones are valid for the given sizes (FMI 2.0 calling rules).
    unsafe {
        call(c, Func::GetStatus, |inst| {
            let _ = out_ptr(value, "value")?;
            inst.log(
                fmi2Status::fmi2Discard,
                "logStatusDiscard",
                &format!("fmi2GetStatus: status kind {s} is not available (steps are synchronous)"),
            );
            Ok(fmi2Status::fmi2Discard)
        })
    }
}

/// `fmi2LastSuccessfulTime`: the FMU's current time.
#[no_mangle]
pub extern "C" fn fmi2GetRealStatus(
    c: fmi2Component,
    s: c_int,
    value: *mut fmi2Real,
) -> fmi2Status {
    // SAFETY: pointers come from the C caller; `call` and the slice helpers null-check them and
    // the caller guarantees non-NULL ones are valid for the given sizes (FMI 2.0 calling rules).
    unsafe {
        call(c, Func::GetRealStatus, |inst| {
            let out = out_ptr(value, "value")?;
            if s == fmi2LastSuccessfulTime {
                *out = inst.time();
                Ok(fmi2Status::fmi2OK)
            } else {
                inst.log(
                    fmi2Status::fmi2Discard,
                    "logStatusDiscard",
                    &format!("fmi2GetRealStatus: status kind {s} is not available"),
                );
                Ok(fmi2Status::fmi2Discard)
            }
        })
    }
}

#[no_mangle]
pub extern "C" fn fmi2GetIntegerStatus(
    c: fmi2Component,
    s: c_int,
    value: *mut fmi2Integer,
) -> fmi2Status {
    // SAFETY: pointers come from the C caller; `call` and the slice helpers null-check them and
    // the caller guarantees non-NULL ones are valid for the given sizes (FMI 2.0 calling rules).
    unsafe {
        call(c, Func::GetIntegerStatus, |inst| {
            let _ = out_ptr(value, "value")?;
            inst.log(
                fmi2Status::fmi2Discard,
                "logStatusDiscard",
                &format!("fmi2GetIntegerStatus: status kind {s} is not available"),
            );
            Ok(fmi2Status::fmi2Discard)
        })
    }
}

/// `fmi2Terminated`: false (these FMUs never ask to end the simulation).
#[no_mangle]
pub extern "C" fn fmi2GetBooleanStatus(
    c: fmi2Component,
    s: c_int,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    // SAFETY: pointers come from the C caller; `call` and the slice helpers null-check them and
    // the caller guarantees non-NULL ones are valid for the given sizes (FMI 2.0 calling rules).
    unsafe {
        call(c, Func::GetBooleanStatus, |inst| {
            let out = out_ptr(value, "value")?;
            if s == fmi2Terminated {
                *out = fmi2False;
                Ok(fmi2Status::fmi2OK)
            } else {
                inst.log(
                    fmi2Status::fmi2Discard,
                    "logStatusDiscard",
                    &format!("fmi2GetBooleanStatus: status kind {s} is not available"),
                );
                Ok(fmi2Status::fmi2Discard)
            }
        })
    }
}

#[no_mangle]
pub extern "C" fn fmi2GetStringStatus(
    c: fmi2Component,
    s: c_int,
    value: *mut fmi2String,
) -> fmi2Status {
    // SAFETY: pointers come from the C caller; `call` and the slice helpers null-check them and
    // the caller guarantees non-NULL ones are valid for the given sizes (FMI 2.0 calling rules).
    unsafe {
        call(c, Func::GetStringStatus, |inst| {
            let _ = out_ptr(value, "value")?;
            inst.log(
                fmi2Status::fmi2Discard,
                "logStatusDiscard",
                &format!("fmi2GetStringStatus: status kind {s} is not available"),
            );
            Ok(fmi2Status::fmi2Discard)
        })
    }
}
