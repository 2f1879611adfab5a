//! In-process tests of the C ABI (`fmi2…` functions of libvbi_fmu) against FMI 2.0's rules:
//! the normal sequence, every forbidden call order, GUID/NULL/value-reference/NaN misuse, step
//! checks, FMU state round trips and corruption, threads and logging. (Injected panics are tested
//! in vbi-fmu's own unit tests, the only build in which the panic hook exists.)

mod common;

use std::ffi::{c_char, CString};
use std::ptr;

use common::{callbacks, loaded_bridge, run, Fmu, Sink, ERR, OK, P, V};
use vbi_cosim::fmi2::bridge as b;
use vbi_cosim::fmi2::export::*;
use vbi_cosim::fmi2::moving_force as mf;
use vbi_cosim::fmi2::state_machine::{Func, State, TABLE};
use vbi_cosim::fmi2::types::*;
use vbi_cosim::fmi2::vehicle as veh;
use vbi_cosim::fmi2::{BRIDGE_GUID, MOVING_FORCE_GUID, VEHICLE_GUID};
use vbi_cosim::physics::{closed_form::fryba_deflection, BridgeParams};

#[test]
fn normal_sequence_reproduces_fryba_and_reports_status() {
    for n in [1, 5] {
        let f = loaded_bridge(b::VR_N_MODES, n);
        let h = 0.0025;
        let mut t = 0.0;
        let p = BridgeParams {
            damping: 0.0,
            n_modes: n as usize,
            ..Default::default()
        };
        let peak = p.static_midspan(P);
        let mut err: f64 = 0.0;
        for k in 0..270 {
            assert_eq!(f.step(t, h), OK);
            t = (k + 1) as f64 * h;
            let w = f.real(b::VR_MID_W);
            err = err.max((w - fryba_deflection(&p, P, V, n as usize, t, 15.0)).abs());
            // contact.w is w at the moved contact position.
            let x = f.real(b::VR_X);
            assert!((x - V * t).abs() < 1e-9);
        }
        assert!(err < 1e-9 * peak, "{n} modes: {err:e}");
        let mut last = 0.0;
        assert_eq!(
            { fmi2GetRealStatus(f.c, fmi2LastSuccessfulTime, &mut last) },
            OK
        );
        assert!((last - t).abs() < 1e-12);
        let mut term = fmi2True;
        assert_eq!({ fmi2GetBooleanStatus(f.c, fmi2Terminated, &mut term) }, OK);
        assert_eq!(term, fmi2False);
        let mut st = OK;
        assert_eq!(
            { fmi2GetStatus(f.c, fmi2DoStepStatus, &mut st) },
            fmi2Status::fmi2Discard
        );
        assert_eq!({ fmi2Terminate(f.c) }, OK);
        assert_eq!(f.state(), State::Terminated);
        assert!(f.real(b::VR_MID_W).is_finite());
        assert!(f.errors().is_empty(), "{:?}", f.errors());
    }
}

#[test]
fn outputs_are_readable_in_initialization_mode_and_reset_restores_defaults() {
    let f = Fmu::new(BRIDGE_GUID);
    assert_eq!(f.enter(), OK);
    assert_eq!(f.set_real(&[b::VR_L], &[40.0]), OK);
    assert_eq!(f.real(b::VR_L), 40.0);
    assert_eq!(f.real(b::VR_MID_W), 0.0);
    assert_eq!(f.exit(), OK);
    assert_eq!({ fmi2Reset(f.c) }, OK);
    assert_eq!(f.state(), State::Instantiated);
    f.init();
    assert_eq!(f.real(b::VR_L), 30.0);
    assert_eq!(f.get_integer(&[b::VR_N_MODES]), (OK, vec![1]));
}

/// Calls `func` on `f` with valid arguments; `saved` is a state of the same model.
unsafe fn invoke(f: &Fmu, func: Func, saved: fmi2FMUstate, bytes: &[u8]) -> fmi2Status {
    let c = f.c;
    let vr_in = [b::VR_F];
    let vr_out = [b::VR_MID_W];
    let vr_int = [b::VR_N_MODES];
    let mut r = [0.0];
    let mut i = [0];
    let one = [1];
    match func {
        Func::SetDebugLogging => fmi2SetDebugLogging(c, fmi2True, 0, ptr::null()),
        Func::FreeInstance => unreachable!("allowed in every state"),
        Func::SetupExperiment => fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0),
        Func::EnterInitializationMode => fmi2EnterInitializationMode(c),
        Func::ExitInitializationMode => fmi2ExitInitializationMode(c),
        Func::Terminate => fmi2Terminate(c),
        Func::Reset => fmi2Reset(c),
        Func::GetReal => fmi2GetReal(c, vr_out.as_ptr(), 1, r.as_mut_ptr()),
        Func::GetInteger => fmi2GetInteger(c, vr_int.as_ptr(), 1, i.as_mut_ptr()),
        Func::GetBoolean => fmi2GetBoolean(c, vr_int.as_ptr(), 1, i.as_mut_ptr()),
        Func::GetString => {
            let mut s: fmi2String = ptr::null();
            fmi2GetString(c, vr_int.as_ptr(), 1, &mut s)
        }
        Func::SetReal => fmi2SetReal(c, vr_in.as_ptr(), 1, [1.0].as_ptr()),
        Func::SetInteger => fmi2SetInteger(c, vr_int.as_ptr(), 1, [2].as_ptr()),
        Func::SetBoolean => fmi2SetBoolean(c, vr_int.as_ptr(), 1, [1].as_ptr()),
        Func::SetString => {
            let s = c"x".as_ptr();
            fmi2SetString(c, vr_int.as_ptr(), 1, &s)
        }
        Func::GetFMUstate => {
            let mut s: fmi2FMUstate = ptr::null_mut();
            let st = fmi2GetFMUstate(c, &mut s);
            if !s.is_null() {
                fmi2FreeFMUstate(c, &mut s);
            }
            st
        }
        Func::SetFMUstate => fmi2SetFMUstate(c, saved),
        Func::FreeFMUstate => {
            let mut s: fmi2FMUstate = ptr::null_mut();
            fmi2FreeFMUstate(c, &mut s)
        }
        Func::SerializedFMUstateSize => {
            let mut n = 0;
            fmi2SerializedFMUstateSize(c, saved, &mut n)
        }
        Func::SerializeFMUstate => {
            let mut buf = vec![0 as c_char; bytes.len()];
            fmi2SerializeFMUstate(c, saved, buf.as_mut_ptr(), buf.len())
        }
        Func::DeSerializeFMUstate => {
            let mut s: fmi2FMUstate = ptr::null_mut();
            let st =
                fmi2DeSerializeFMUstate(c, bytes.as_ptr() as *const c_char, bytes.len(), &mut s);
            if !s.is_null() {
                fmi2FreeFMUstate(c, &mut s);
            }
            st
        }
        Func::GetDirectionalDerivative => fmi2GetDirectionalDerivative(
            c,
            vr_out.as_ptr(),
            1,
            vr_in.as_ptr(),
            1,
            [1.0].as_ptr(),
            r.as_mut_ptr(),
        ),
        Func::SetRealInputDerivatives => {
            fmi2SetRealInputDerivatives(c, vr_in.as_ptr(), 1, one.as_ptr(), [1.0].as_ptr())
        }
        Func::GetRealOutputDerivatives => {
            fmi2GetRealOutputDerivatives(c, vr_out.as_ptr(), 1, one.as_ptr(), r.as_mut_ptr())
        }
        Func::DoStep => fmi2DoStep(c, f.time(), 1e-3, fmi2False),
        Func::CancelStep => fmi2CancelStep(c),
        Func::GetStatus => {
            let mut s = OK;
            fmi2GetStatus(c, fmi2DoStepStatus, &mut s)
        }
        Func::GetRealStatus => fmi2GetRealStatus(c, fmi2LastSuccessfulTime, r.as_mut_ptr()),
        Func::GetIntegerStatus => fmi2GetIntegerStatus(c, fmi2DoStepStatus, i.as_mut_ptr()),
        Func::GetBooleanStatus => fmi2GetBooleanStatus(c, fmi2Terminated, i.as_mut_ptr()),
        Func::GetStringStatus => {
            let mut s: fmi2String = ptr::null();
            fmi2GetStringStatus(c, fmi2PendingStatus, &mut s)
        }
    }
}

/// A fresh Bridge brought into `state`.
fn bridge_in(state: State) -> Fmu {
    let f = Fmu::new(BRIDGE_GUID);
    if state == State::Instantiated {
        return f;
    }
    assert_eq!(f.enter(), OK);
    if state == State::InitializationMode {
        return f;
    }
    assert_eq!(f.exit(), OK);
    match state {
        State::StepComplete => {}
        State::Terminated => assert_eq!({ fmi2Terminate(f.c) }, OK),
        // The state a failed step or a caught panic leaves (the panic itself is tested in
        // vbi-fmu's export.rs, where the panic hook exists).
        State::Error => f.with(|i| i.state = State::Error),
        s => panic!("state {s:?} is not reachable with synchronous steps"),
    }
    assert_eq!(f.state(), state);
    f.clear_log();
    f
}

#[test]
fn every_forbidden_call_order_is_refused_and_every_allowed_one_passes_the_state_check() {
    let donor = bridge_in(State::StepComplete);
    let saved = donor.get_state();
    let bytes = donor.serialize(saved);
    let reachable = [
        State::Instantiated,
        State::InitializationMode,
        State::StepComplete,
        State::Terminated,
        State::Error,
    ];
    let mut forbidden = 0;
    for state in reachable {
        for &(func, _) in TABLE {
            if func == Func::FreeInstance {
                continue;
            }
            let f = bridge_in(state);
            let st = unsafe { invoke(&f, func, saved, &bytes) };
            let refused = f
                .errors()
                .iter()
                .any(|m| m.contains("is not allowed in state"));
            if func.allowed_in(state) {
                assert!(
                    !refused,
                    "{} refused in {state:?}: {:?}",
                    func.name(),
                    f.errors()
                );
            } else {
                forbidden += 1;
                assert_eq!(st, ERR, "{} in {state:?}", func.name());
                assert!(
                    refused,
                    "{} in {state:?} logged {:?}",
                    func.name(),
                    f.lines()
                );
                assert_eq!(f.state(), state, "{} changed the state", func.name());
            }
        }
    }
    assert!(forbidden >= 50, "{forbidden}");
    donor.free_state(saved);
}

#[test]
fn unknown_guid_type_name_and_null_callbacks_are_refused() {
    let (f, sink) = Fmu::try_new("{00000000-0000-0000-0000-000000000000}", true);
    assert!(f.is_none());
    let lines = sink.lines.lock().unwrap().clone();
    assert_eq!(lines.len(), 1);
    assert!(lines[0].message.contains("unknown fmuGUID"), "{lines:?}");
    assert!(lines[0].message.contains(BRIDGE_GUID));
    // A GUID with printf directives is logged verbatim (messages go through "%s").
    let (_, sink) = Fmu::try_new("{%s%n%d}", true);
    assert!(sink.lines.lock().unwrap()[0].message.contains("{%s%n%d}"));

    let sink = Sink::default();
    let cb = callbacks(&sink);
    let g = CString::new(BRIDGE_GUID).unwrap();
    {
        // Model Exchange is not offered.
        let c = fmi2Instantiate(
            c"x".as_ptr(),
            fmi2ModelExchange,
            g.as_ptr(),
            ptr::null(),
            &cb,
            0,
            0,
        );
        assert!(c.is_null());
        assert!(fmi2Instantiate(
            ptr::null(),
            fmi2CoSimulation,
            g.as_ptr(),
            ptr::null(),
            &cb,
            0,
            0
        )
        .is_null());
        assert!(fmi2Instantiate(
            c"".as_ptr(),
            fmi2CoSimulation,
            g.as_ptr(),
            ptr::null(),
            &cb,
            0,
            0
        )
        .is_null());
        assert!(fmi2Instantiate(
            c"x".as_ptr(),
            fmi2CoSimulation,
            ptr::null(),
            ptr::null(),
            &cb,
            0,
            0
        )
        .is_null());
        assert!(fmi2Instantiate(
            c"x".as_ptr(),
            fmi2CoSimulation,
            g.as_ptr(),
            ptr::null(),
            ptr::null(),
            0,
            0
        )
        .is_null());
        let no_logger = fmi2CallbackFunctions { logger: None, ..cb };
        assert!(fmi2Instantiate(
            c"x".as_ptr(),
            fmi2CoSimulation,
            g.as_ptr(),
            ptr::null(),
            &no_logger,
            0,
            0
        )
        .is_null());
    }
    let msgs: Vec<String> = sink
        .lines
        .lock()
        .unwrap()
        .iter()
        .map(|l| l.message.clone())
        .collect();
    assert_eq!(msgs.len(), 4, "{msgs:?}");
    assert!(msgs[0].contains("Co-Simulation only"));
    assert!(msgs[1].contains("instanceName is NULL"));
    assert!(msgs[2].contains("instanceName is empty"));
    assert!(msgs[3].contains("fmuGUID is NULL"));
    // All three GUIDs instantiate.
    for g in [BRIDGE_GUID, VEHICLE_GUID, MOVING_FORCE_GUID] {
        assert!(Fmu::try_new(g, false).0.is_some());
    }
}

/// Every function that takes an instance, called on `n`, with valid other arguments.
fn every_call(n: fmi2Component) -> Vec<fmi2Status> {
    let mut r = [0.0];
    let mut i = [0];
    let vr = [0u32];
    let mut s: fmi2FMUstate = ptr::null_mut();
    let mut size = 0usize;
    let all = vec![
        fmi2SetDebugLogging(n, 1, 0, ptr::null()),
        fmi2SetupExperiment(n, 0, 0.0, 0.0, 0, 0.0),
        fmi2EnterInitializationMode(n),
        fmi2ExitInitializationMode(n),
        fmi2Terminate(n),
        fmi2Reset(n),
        fmi2GetReal(n, vr.as_ptr(), 1, r.as_mut_ptr()),
        fmi2GetInteger(n, vr.as_ptr(), 1, i.as_mut_ptr()),
        fmi2GetBoolean(n, vr.as_ptr(), 1, i.as_mut_ptr()),
        fmi2GetString(n, vr.as_ptr(), 0, ptr::null_mut()),
        fmi2SetReal(n, vr.as_ptr(), 1, r.as_ptr()),
        fmi2SetInteger(n, vr.as_ptr(), 1, i.as_ptr()),
        fmi2SetBoolean(n, vr.as_ptr(), 1, i.as_ptr()),
        fmi2SetString(n, vr.as_ptr(), 0, ptr::null()),
        fmi2GetFMUstate(n, &mut s),
        fmi2SetFMUstate(n, s),
        fmi2FreeFMUstate(n, &mut s),
        fmi2SerializedFMUstateSize(n, s, &mut size),
        fmi2SerializeFMUstate(n, s, ptr::null_mut(), 0),
        fmi2DeSerializeFMUstate(n, ptr::null(), 0, &mut s),
        fmi2GetDirectionalDerivative(
            n,
            ptr::null(),
            0,
            ptr::null(),
            0,
            ptr::null(),
            ptr::null_mut(),
        ),
        fmi2SetRealInputDerivatives(n, vr.as_ptr(), 1, i.as_ptr(), r.as_ptr()),
        fmi2GetRealOutputDerivatives(n, vr.as_ptr(), 1, i.as_ptr(), r.as_mut_ptr()),
        fmi2DoStep(n, 0.0, 0.1, 0),
        fmi2CancelStep(n),
        fmi2GetStatus(n, 0, &mut fmi2Status::fmi2OK),
        fmi2GetRealStatus(n, 2, r.as_mut_ptr()),
        fmi2GetIntegerStatus(n, 0, i.as_mut_ptr()),
        fmi2GetBooleanStatus(n, 3, i.as_mut_ptr()),
        fmi2GetStringStatus(n, 1, &mut ptr::null()),
    ];
    assert!(s.is_null(), "nothing written through a refused call");
    assert_eq!((r, i, size), ([0.0], [0], 0), "nothing written");
    all
}

#[test]
fn null_instance_is_an_error_for_every_function() {
    fmi2FreeInstance(ptr::null_mut());
    let all = every_call(ptr::null_mut());
    assert!(all.iter().all(|&st| st == ERR), "{all:?}");
}

/// A handle is checked against the registry of live instances before anything is read: a freed
/// handle (also after its slot holds a new instance), a state, a pointer to other memory or a
/// made-up value is refused by every function and ignored by fmi2FreeInstance, freed twice or
/// more, and the live instances are untouched.
#[test]
fn freed_foreign_and_made_up_handles_are_refused_by_every_function() {
    let live = loaded_bridge(b::VR_N_MODES, 2);
    let state = live.get_state();
    let freed = Fmu::new(BRIDGE_GUID);
    let dead = freed.c;
    fmi2FreeInstance(dead);
    fmi2FreeInstance(dead);
    // The Fmu's drop frees it a third time.
    drop(freed);
    let reuser = Fmu::new(VEHICLE_GUID);
    reuser.init();
    assert_ne!(reuser.c, dead, "a new instance gets a new handle");
    let local = [7u64; 8];
    let made_up: Vec<fmi2Component> = vec![
        dead,
        state,
        local.as_ptr() as fmi2Component,
        (&live.sink as *const _) as fmi2Component,
        1 as fmi2Component,
        usize::MAX as fmi2Component,
        (live.c as usize ^ 1) as fmi2Component,
        (live.c as usize ^ (1 << 40)) as fmi2Component,
    ];
    for &h in &made_up {
        let all = every_call(h);
        assert!(all.iter().all(|&st| st == ERR), "{h:p}: {all:?}");
        fmi2FreeInstance(h);
    }
    assert_eq!(local, [7u64; 8]);
    // The live instances saw none of it.
    assert!(live.errors().is_empty(), "{:?}", live.errors());
    assert!(reuser.errors().is_empty(), "{:?}", reuser.errors());
    assert_eq!(live.step(0.0, 0.01), OK);
    assert_eq!(reuser.step(0.0, 0.01), OK);
    assert_eq!(live.set_state(state), OK);
    live.free_state(state);
}

/// An FMU state is checked against its instance's live states: a freed one, another instance's,
/// an instance handle or any other value is an error with a log line, and nothing is written.
#[test]
fn freed_foreign_and_made_up_fmu_states_are_refused() {
    let f = loaded_bridge(b::VR_N_MODES, 1);
    let s = f.get_state();
    f.free_state(s);
    let other = Fmu::new(BRIDGE_GUID);
    let theirs = other.get_state();
    let local = [0u8; 64];
    for bad in [
        s,
        theirs,
        f.c,
        local.as_ptr() as fmi2FMUstate,
        8 as fmi2FMUstate,
    ] {
        f.clear_log();
        assert_eq!(f.set_state(bad), ERR);
        assert!(
            f.last_message().contains("not a live state"),
            "{:?}",
            f.lines()
        );
        let mut n = 12345usize;
        assert_eq!({ fmi2SerializedFMUstateSize(f.c, bad, &mut n) }, ERR);
        assert_eq!(n, 12345);
        let mut buf = [1 as c_char; 8];
        assert_eq!(
            { fmi2SerializeFMUstate(f.c, bad, buf.as_mut_ptr(), buf.len()) },
            ERR
        );
        assert_eq!(buf, [1; 8]);
        let mut slot = bad;
        assert_eq!({ fmi2FreeFMUstate(f.c, &mut slot) }, ERR);
        assert_eq!({ fmi2GetFMUstate(f.c, &mut slot) }, ERR, "overwrite");
        let bytes = f.serialize(f.get_state_kept());
        assert_eq!(
            {
                fmi2DeSerializeFMUstate(
                    f.c,
                    bytes.as_ptr() as *const c_char,
                    bytes.len(),
                    &mut slot,
                )
            },
            ERR,
            "deserialize over"
        );
        assert_eq!(slot, bad, "the caller's pointer is left as it was");
    }
    assert_eq!(local, [0u8; 64]);
    assert_eq!(f.state(), State::StepComplete);
    assert_eq!(f.step(0.0, 0.01), OK);
    assert_eq!(
        other.set_state(theirs),
        OK,
        "still live in its own instance"
    );
    other.free_state(theirs);
}

/// fmi2FreeInstance frees the states the importer left (FMI 2.0: all memory allocated since
/// fmi2Instantiate); the count of live states is bounded, with an error naming the limit.
#[test]
fn states_left_to_free_instance_are_freed_with_it_and_their_number_is_bounded() {
    let f = Fmu::new(MOVING_FORCE_GUID);
    f.init();
    let max = vbi_cosim::fmi2::handles::MAX_LIVE;
    let states: Vec<fmi2FMUstate> = (0..max - 1).map(|_| f.get_state()).collect();
    assert_eq!(f.with(|i| i.live_states()), max - 1);
    let last = f.get_state();
    let mut s: fmi2FMUstate = ptr::null_mut();
    assert_eq!({ fmi2GetFMUstate(f.c, &mut s) }, ERR);
    assert!(s.is_null());
    assert!(
        f.last_message().contains(&format!("{max} FMU states")),
        "{}",
        f.last_message()
    );
    f.free_state(last);
    let again = f.get_state();
    assert_eq!(f.set_state(states[123]), OK);
    assert_eq!(f.set_state(again), OK);
    fmi2FreeInstance(f.c);
    let msg = f.last_message();
    assert!(
        msg.contains(&format!("freed with the {max} FMU state(s)")),
        "{msg}"
    );
}

#[test]
fn null_arrays_are_errors_and_nothing_is_written() {
    let f = bridge_in(State::StepComplete);
    let vr = [b::VR_MID_W];
    let mut out = [42.0];
    let mut iout = [42];
    {
        assert_eq!(fmi2GetReal(f.c, ptr::null(), 1, out.as_mut_ptr()), ERR);
        assert_eq!(fmi2GetReal(f.c, vr.as_ptr(), 1, ptr::null_mut()), ERR);
        assert_eq!(fmi2SetReal(f.c, [b::VR_F].as_ptr(), 1, ptr::null()), ERR);
        assert_eq!(fmi2SetReal(f.c, ptr::null(), 1, [1.0].as_ptr()), ERR);
        assert_eq!(fmi2GetInteger(f.c, ptr::null(), 1, iout.as_mut_ptr()), ERR);
        assert_eq!(fmi2SetInteger(f.c, ptr::null(), 1, [1].as_ptr()), ERR);
        assert_eq!(
            fmi2SetRealInputDerivatives(f.c, [b::VR_F].as_ptr(), 1, ptr::null(), [1.0].as_ptr()),
            ERR
        );
        assert_eq!(
            fmi2GetRealOutputDerivatives(f.c, vr.as_ptr(), 1, [1].as_ptr(), ptr::null_mut()),
            ERR
        );
        assert_eq!(fmi2GetFMUstate(f.c, ptr::null_mut()), ERR);
        assert_eq!(fmi2SetFMUstate(f.c, ptr::null_mut()), ERR);
        assert_eq!(fmi2FreeFMUstate(f.c, ptr::null_mut()), ERR);
        assert_eq!(
            fmi2SerializedFMUstateSize(f.c, ptr::null_mut(), &mut 0),
            ERR
        );
        let s = f.get_state();
        assert_eq!(fmi2SerializedFMUstateSize(f.c, s, ptr::null_mut()), ERR);
        assert_eq!(fmi2SerializeFMUstate(f.c, s, ptr::null_mut(), 100_000), ERR);
        assert_eq!(
            fmi2DeSerializeFMUstate(f.c, ptr::null(), 10, &mut ptr::null_mut()),
            ERR
        );
        assert_eq!(
            fmi2DeSerializeFMUstate(f.c, [0 as c_char; 4].as_ptr(), 4, ptr::null_mut()),
            ERR
        );
        assert_eq!(fmi2SetDebugLogging(f.c, 1, 1, ptr::null()), ERR);
        assert_eq!(fmi2SetDebugLogging(f.c, 1, 1, [ptr::null()].as_ptr()), ERR);
        assert_eq!(
            fmi2GetRealStatus(f.c, fmi2LastSuccessfulTime, ptr::null_mut()),
            ERR
        );
        // Empty arrays may be NULL.
        assert_eq!(fmi2GetReal(f.c, ptr::null(), 0, ptr::null_mut()), OK);
        assert_eq!(fmi2SetReal(f.c, ptr::null(), 0, ptr::null()), OK);
        f.free_state(s);
    }
    assert_eq!(out, [42.0]);
    assert_eq!(iout, [42]);
    assert!(f.errors().iter().any(|m| m.contains("vr[] is NULL")));
    assert!(f.errors().iter().any(|m| m.contains("value[] is NULL")));
    assert_eq!(f.state(), State::StepComplete);
}

#[test]
fn unknown_value_references_and_wrong_types_are_errors() {
    let f = bridge_in(State::StepComplete);
    let (st, v) = f.get_real(&[b::VR_MID_W, 999]);
    assert_eq!(st, ERR);
    assert!(v[0].is_nan(), "nothing written on failure");
    assert!(f.last_message().contains("unknown value reference 999"));
    assert_eq!(f.set_real(&[999], &[1.0]), ERR);
    assert_eq!(f.get_real(&[b::VR_N_MODES]).0, ERR, "n_modes is an Integer");
    assert_eq!(f.get_integer(&[b::VR_L]).0, ERR, "L is a Real");
    assert_eq!(f.get_integer(&[12345]).0, ERR);
    assert_eq!(f.set_real(&[b::VR_MID_W], &[1.0]), ERR);
    assert!(f.last_message().contains("is an output and cannot be set"));
    assert_eq!(f.set_input_derivatives(&[b::VR_MID_W], &[1], &[1.0]), ERR);
    assert_eq!(f.set_input_derivatives(&[b::VR_F], &[3], &[1.0]), ERR);
    assert_eq!(f.set_input_derivatives(&[b::VR_F], &[0], &[1.0]), ERR);
    assert_eq!(
        f.output_derivatives(&[b::VR_F], &[1]).0,
        ERR,
        "an input has no output derivative"
    );
    assert_eq!(f.output_derivatives(&[b::VR_W], &[3]).0, ERR);
    assert_eq!(f.output_derivatives(&[999], &[1]).0, ERR);
    let v = Fmu::new(VEHICLE_GUID);
    v.init();
    assert_eq!(v.get_real(&[26]).0, ERR);
    assert_eq!(v.get_integer(&[veh::VR_MASS]).0, ERR);
}

#[test]
fn nan_and_inf_inputs_and_parameters_are_refused_and_change_nothing() {
    let f = Fmu::new(BRIDGE_GUID);
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        assert_eq!(f.set_real(&[b::VR_E], &[bad]), ERR);
        assert!(f.last_message().contains("E"), "{}", f.last_message());
    }
    assert_eq!(f.set_real(&[b::VR_L], &[-1.0]), ERR);
    assert_eq!(f.set_real(&[b::VR_C], &[-1.0]), ERR);
    f.init();
    assert_eq!(f.set_real(&[b::VR_F, b::VR_X], &[1e5, f64::NAN]), ERR);
    assert_eq!(f.real(b::VR_F), 0.0, "a refused set is all or nothing");
    assert_eq!(f.set_input_derivatives(&[b::VR_F], &[1], &[f64::NAN]), ERR);
    assert_eq!(f.state(), State::StepComplete);
    let v = Fmu::new(VEHICLE_GUID);
    assert_eq!(v.set_real(&[veh::VR_SPEED], &[f64::NAN]), ERR);
    assert_eq!(v.set_real(&[veh::VR_SPEED], &[-1.0]), ERR);
    assert_eq!(v.set_real(&[veh::VR_MASS], &[0.0]), ERR);
    v.init();
    assert_eq!(v.set_real(&[veh::VR_W], &[f64::INFINITY]), ERR);
    let m = Fmu::new(MOVING_FORCE_GUID);
    assert_eq!(m.set_real(&[mf::VR_P], &[f64::NAN]), ERR);
    assert_eq!(m.set_real(&[mf::VR_X0], &[f64::NEG_INFINITY]), ERR);
}

#[test]
fn n_modes_outside_1_to_1000_is_refused() {
    let f = Fmu::new(BRIDGE_GUID);
    for n in [0, -1, 1001, i32::MAX, i32::MIN] {
        assert_eq!(f.set_integer(&[b::VR_N_MODES], &[n]), ERR, "{n}");
        assert!(f.last_message().contains("n_modes"));
    }
    assert_eq!(f.set_integer(&[b::VR_N_MODES], &[1000]), OK);
    f.init();
    assert_eq!(f.get_integer(&[b::VR_N_MODES]), (OK, vec![1000]));
    assert_eq!(f.set_real(&[b::VR_F, b::VR_VX], &[P, V]), OK);
    assert_eq!(f.step(0.0, 0.01), OK);
}

#[test]
fn fixed_parameters_cannot_be_set_after_initialization() {
    let f = Fmu::new(BRIDGE_GUID);
    assert_eq!(f.set_real(&[b::VR_L], &[31.0]), OK, "after instantiation");
    assert_eq!(f.enter(), OK);
    assert_eq!(
        f.set_real(&[b::VR_L], &[32.0]),
        OK,
        "in initialization mode"
    );
    assert_eq!(f.exit(), OK);
    assert_eq!(f.set_real(&[b::VR_L], &[33.0]), ERR);
    assert!(
        f.last_message().contains("fixed parameter"),
        "{}",
        f.last_message()
    );
    assert_eq!(f.set_integer(&[b::VR_N_MODES], &[2]), ERR);
    assert_eq!(f.real(b::VR_L), 32.0);
    assert_eq!(f.set_real(&[b::VR_F], &[1.0]), OK, "inputs stay settable");
    let v = Fmu::new(VEHICLE_GUID);
    v.init();
    assert_eq!(v.set_real(&[veh::VR_SPEED], &[10.0]), ERR);
}

#[test]
fn bad_step_sizes_communication_points_and_stop_time_are_refused() {
    let f = Fmu::new(BRIDGE_GUID);
    assert_eq!(f.setup(0.0, Some(0.1)), OK);
    assert_eq!(f.enter(), OK);
    assert_eq!(f.exit(), OK);
    for h in [0.0, -0.01, f64::NAN, f64::INFINITY] {
        assert_eq!(f.step(0.0, h), ERR, "h = {h}");
    }
    assert!(f.last_message().contains("communicationStepSize"));
    assert_eq!(f.step(0.05, 0.01), ERR);
    assert!(f.last_message().contains("currentCommunicationPoint"));
    assert_eq!(f.step(f64::NAN, 0.01), ERR);
    assert_eq!(f.step(0.0, 0.2), ERR);
    assert!(f.last_message().contains("stop time"));
    assert_eq!(f.state(), State::StepComplete);
    // Ten steps of 0.01 reach the stop time despite round-off in the sum.
    let mut t = 0.0;
    for _ in 0..10 {
        assert_eq!(f.step(t, 0.01), OK);
        t += 0.01;
    }
    assert_eq!(f.step(t, 0.01), ERR);
    // A communication point off by round-off is accepted.
    let g = bridge_in(State::StepComplete);
    assert_eq!(g.step(0.0, 0.1), OK);
    assert_eq!(g.step(0.1 * (1.0 + 1e-15), 0.1), OK);
    // Bad experiment set-up.
    let h = Fmu::new(BRIDGE_GUID);
    assert_eq!(h.setup(1.0, Some(0.5)), ERR);
    assert_eq!(h.setup(f64::NAN, None), ERR);
    assert_eq!(h.setup(1.0, Some(2.0)), OK);
    assert_eq!(h.enter(), OK);
    assert_eq!(h.exit(), OK);
    assert_eq!(h.step(0.0, 0.1), ERR, "time starts at startTime = 1");
    assert_eq!(h.step(1.0, 0.1), OK);
}

#[test]
fn fmu_state_round_trips_continue_bit_identically() {
    let outs = [b::VR_W, b::VR_V, b::VR_MID_W, b::VR_MID_A];
    let f = loaded_bridge(b::VR_N_MODES, 5);
    run(&f, &outs, 37, 0.003);
    assert_eq!(f.set_input_derivatives(&[b::VR_F], &[1], &[1e4]), OK);
    let s = f.get_state();
    let bytes = f.serialize(s);
    let reference = run(&f, &outs, 40, 0.003);
    // Same instance, in-memory state.
    assert_eq!(f.set_state(s), OK);
    assert_eq!(run(&f, &outs, 40, 0.003), reference);
    // GetFMUstate into an existing state overwrites it.
    let mut s2 = s;
    assert_eq!({ fmi2GetFMUstate(f.c, &mut s2) }, OK);
    assert_eq!(s2, s);
    f.free_state(s);
    // Another instance, from the bytes (as if in another process).
    let g = Fmu::new(BRIDGE_GUID);
    let (st, s3) = g.deserialize(&bytes);
    assert_eq!(st, OK);
    assert_eq!(g.set_state(s3), OK);
    assert_eq!(g.state(), State::StepComplete);
    assert_eq!(g.get_integer(&[b::VR_N_MODES]), (OK, vec![5]));
    assert_eq!(run(&g, &outs, 40, 0.003), reference);
    g.free_state(s3);
    // The Vehicle and the MovingForce too.
    for (guid, outs) in [
        (
            VEHICLE_GUID,
            vec![veh::VR_F, veh::VR_U, veh::VR_A, veh::VR_X],
        ),
        (MOVING_FORCE_GUID, vec![mf::VR_F, mf::VR_X]),
    ] {
        let a = Fmu::new(guid);
        a.init();
        if guid == VEHICLE_GUID {
            assert_eq!(a.set_real(&[veh::VR_W, veh::VR_V], &[1e-3, 2e-3]), OK);
        }
        run(&a, &outs, 13, 0.01);
        let s = a.get_state();
        let bytes = a.serialize(s);
        let reference = run(&a, &outs, 20, 0.01);
        let c = Fmu::new(guid);
        let (st, s2) = c.deserialize(&bytes);
        assert_eq!(st, OK);
        assert_eq!(c.set_state(s2), OK);
        assert_eq!(run(&c, &outs, 20, 0.01), reference);
        a.free_state(s);
        c.free_state(s2);
    }
}

#[test]
fn corrupted_truncated_or_foreign_state_bytes_are_refused() {
    let f = loaded_bridge(b::VR_N_MODES, 2);
    run(&f, &[b::VR_MID_W], 5, 0.01);
    let s = f.get_state();
    let bytes = f.serialize(s);
    for i in (0..bytes.len()).step_by(7) {
        let mut c = bytes.clone();
        c[i] = c[i].wrapping_add(1);
        assert_eq!(f.deserialize(&c).0, ERR, "byte {i}");
    }
    assert_eq!(f.deserialize(&bytes[..bytes.len() - 3]).0, ERR);
    assert_eq!(f.deserialize(b"not a state at all").0, ERR);
    assert!(f.errors().iter().any(|m| m.contains("checksum")));
    // A Bridge state does not restore into a Vehicle, neither as bytes nor in memory.
    let v = Fmu::new(VEHICLE_GUID);
    assert_eq!(v.deserialize(&bytes).0, ERR);
    assert!(v.last_message().contains("saved by model"));
    assert_eq!(v.set_state(s), ERR);
    // Too small a buffer.
    let mut small = vec![0 as c_char; bytes.len() - 1];
    assert_eq!(
        { fmi2SerializeFMUstate(f.c, s, small.as_mut_ptr(), small.len()) },
        ERR
    );
    // The instance is untouched.
    assert_eq!(f.state(), State::StepComplete);
    assert_eq!(f.step(f.time(), 0.01), OK);
    f.free_state(s);
}

#[test]
fn two_instances_in_two_threads_do_not_interfere() {
    let solo = |n: i32, speed: f64| -> Vec<u64> {
        let f = loaded_bridge(b::VR_N_MODES, n);
        assert_eq!(f.set_real(&[b::VR_VX], &[speed]), OK);
        run(&f, &[b::VR_MID_W, b::VR_W], 300, 0.002)
    };
    let a_ref = solo(3, 20.0);
    let b_ref = solo(4, 50.0);
    let ha = std::thread::spawn(move || solo(3, 20.0));
    let hb = std::thread::spawn(move || solo(4, 50.0));
    assert_eq!(ha.join().unwrap(), a_ref);
    assert_eq!(hb.join().unwrap(), b_ref);
    assert_ne!(a_ref, b_ref);
}

#[test]
fn boolean_and_string_access_is_an_error_with_a_log_line() {
    let f = bridge_in(State::StepComplete);
    let vr = [0u32];
    let mut bv = [0];
    let mut sv: [fmi2String; 1] = [ptr::null()];
    {
        assert_eq!(fmi2GetBoolean(f.c, vr.as_ptr(), 1, bv.as_mut_ptr()), ERR);
        assert!(f.last_message().contains("no Boolean variables"));
        assert_eq!(fmi2SetBoolean(f.c, vr.as_ptr(), 1, bv.as_ptr()), ERR);
        assert!(f.last_message().contains("no Boolean variables"));
        assert_eq!(fmi2GetString(f.c, vr.as_ptr(), 1, sv.as_mut_ptr()), ERR);
        assert!(f.last_message().contains("no String variables"));
        assert_eq!(fmi2SetString(f.c, vr.as_ptr(), 1, sv.as_ptr()), ERR);
        assert!(f.last_message().contains("no String variables"));
    }
    assert_eq!(f.errors().len(), 4);
    assert_eq!(f.state(), State::StepComplete);
}

#[test]
fn logging_honours_logging_on_and_set_debug_logging() {
    // loggingOn = false: no events, but errors are still reported (as the Reference FMUs do).
    let (f, _) = Fmu::try_new(BRIDGE_GUID, false);
    let f = f.unwrap();
    f.init();
    assert!(f.lines().is_empty(), "{:?}", f.lines());
    assert_eq!(f.get_real(&[999]).0, ERR);
    assert_eq!(f.lines().len(), 1);
    assert_eq!(f.lines()[0].category, "logStatusError");
    assert_eq!(f.lines()[0].instance, "test");
    // Everything off.
    assert_eq!({ fmi2SetDebugLogging(f.c, fmi2False, 0, ptr::null()) }, OK);
    f.clear_log();
    assert_eq!(f.get_real(&[999]).0, ERR);
    assert!(f.lines().is_empty());
    // Only logCalls on.
    let cats = [c"logCalls".as_ptr()];
    assert_eq!({ fmi2SetDebugLogging(f.c, fmi2True, 1, cats.as_ptr()) }, OK);
    assert_eq!(f.get_real(&[b::VR_MID_W]).0, OK);
    let l = f.lines();
    assert_eq!(l.len(), 1);
    assert_eq!(l[0].category, "logCalls");
    assert!(l[0].message.contains("fmi2GetReal"));
    // Unknown category.
    let bad = [c"logNonsense".as_ptr()];
    assert_eq!({ fmi2SetDebugLogging(f.c, fmi2True, 1, bad.as_ptr()) }, ERR);
    // loggingOn = true: events under logEvents.
    let g = Fmu::new(BRIDGE_GUID);
    g.init();
    assert!(g
        .lines()
        .iter()
        .all(|l| l.category == "logEvents" && !l.message.starts_with("BAD")));
    assert!(g.lines().len() >= 3);
}

#[test]
fn vehicle_and_moving_force_run_through_the_abi() {
    let v = Fmu::new(VEHICLE_GUID);
    v.init();
    assert!((v.real(veh::VR_F) - P).abs() < 1e-9);
    // A prescribed track deflection pushes the body down.
    assert_eq!(v.set_real(&[veh::VR_W, veh::VR_V], &[1e-3, 0.0]), OK);
    let mut t = 0.0;
    for _ in 0..200 {
        assert_eq!(v.step(t, 0.005), OK);
        t += 0.005;
    }
    let u = v.real(veh::VR_U);
    assert!(u > 0.0 && u < 2.1e-3, "{u}");
    assert!((v.real(veh::VR_X) - V * t).abs() < 1e-9);
    let (st, d) = v.output_derivatives(&[veh::VR_X, veh::VR_VX, veh::VR_U], &[1, 1, 1]);
    assert_eq!(st, OK);
    assert_eq!(d[0], V);
    assert_eq!(d[1], 0.0);
    assert_eq!(d[2], v.real(veh::VR_UD));
    let m = Fmu::new(MOVING_FORCE_GUID);
    assert_eq!(m.set_real(&[mf::VR_P, mf::VR_X0], &[1e5, -5.0]), OK);
    m.init();
    assert_eq!(m.step(0.0, 0.5), OK);
    assert_eq!(m.real(mf::VR_F), 1e5);
    assert!((m.real(mf::VR_X) - (-5.0 + 0.5 * V)).abs() < 1e-12);
    assert_eq!(m.set_real(&[mf::VR_F], &[1.0]), ERR);
    assert_eq!(m.set_input_derivatives(&[mf::VR_F], &[1], &[1.0]), ERR);
}

#[test]
fn input_derivatives_follow_the_standard_rules() {
    // With dF/dt set, the Bridge integrates the ramp, and the input moves along it.
    let ramp = loaded_bridge(b::VR_N_MODES, 1);
    assert_eq!(ramp.set_real(&[b::VR_F], &[0.0]), OK);
    assert_eq!(ramp.set_input_derivatives(&[b::VR_F], &[1], &[P / 0.1]), OK);
    assert_eq!(ramp.step(0.0, 0.1), OK);
    assert!(
        (ramp.real(b::VR_F) - P).abs() < 1e-6,
        "input advanced along its polynomial"
    );
    assert!(ramp.real(b::VR_MID_W) > 0.0);
    // Derivatives set at the current point survive an fmi2SetReal at that point (call order is
    // free) ...
    let other_order = loaded_bridge(b::VR_N_MODES, 1);
    assert_eq!(
        other_order.set_input_derivatives(&[b::VR_F], &[1], &[P / 0.1]),
        OK
    );
    assert_eq!(other_order.set_real(&[b::VR_F], &[0.0]), OK);
    assert_eq!(other_order.step(0.0, 0.1), OK);
    assert_eq!(
        other_order.real(b::VR_MID_W).to_bits(),
        ramp.real(b::VR_MID_W).to_bits()
    );
    // ... and an fmi2SetReal at the next point resets them: the input is then held.
    assert_eq!(other_order.set_real(&[b::VR_F], &[P]), OK);
    assert_eq!(other_order.step(0.1, 0.1), OK);
    assert_eq!(other_order.real(b::VR_F), P);
    // Without a new fmi2SetReal the input keeps its polynomial over the next step.
    assert_eq!(ramp.step(0.1, 0.1), OK);
    assert!((ramp.real(b::VR_F) - 2.0 * P).abs() < 1e-6);
    // No derivatives: zero-order hold.
    let held = loaded_bridge(b::VR_N_MODES, 1);
    assert_eq!(held.set_real(&[b::VR_F], &[0.0]), OK);
    assert_eq!(held.step(0.0, 0.1), OK);
    assert_eq!(held.real(b::VR_F), 0.0);
    assert_eq!(held.real(b::VR_MID_W), 0.0);
    // Second order: F = P t²/2 / 0.005 reaches P at 0.1 s.
    let quad = loaded_bridge(b::VR_N_MODES, 1);
    assert_eq!(quad.set_real(&[b::VR_F], &[0.0]), OK);
    assert_eq!(
        quad.set_input_derivatives(&[b::VR_F], &[2], &[P / 0.005]),
        OK
    );
    assert_eq!(quad.step(0.0, 0.1), OK);
    assert!((quad.real(b::VR_F) - P).abs() < 1e-6);
    // Explicit derivatives of contact.x override contact.vx.
    let x = loaded_bridge(b::VR_N_MODES, 1);
    assert_eq!(x.set_input_derivatives(&[b::VR_X], &[1], &[10.0]), OK);
    assert_eq!(x.step(0.0, 0.1), OK);
    assert!((x.real(b::VR_X) - 1.0).abs() < 1e-12);
}

#[test]
fn a_non_finite_output_is_refused_where_it_is_read() {
    // The steps check only the state; outputs are checked by fmi2GetReal. A MovingForce at
    // 1e300 m/s is at x = 1e300 * 1e10 = inf after one step of 1e10 s.
    let f = Fmu::new(MOVING_FORCE_GUID);
    assert_eq!(f.set_real(&[mf::VR_SPEED], &[1e300]), OK);
    f.init();
    assert_eq!(f.step(0.0, 1e10), OK);
    let (st, vals) = f.get_real(&[mf::VR_F, mf::VR_X]);
    assert_eq!(st, ERR);
    // Outputs are written only on success: not even the finite contact.F (the harness fills
    // the array with NaN first).
    assert!(vals.iter().all(|v| v.is_nan()), "{vals:?}");
    assert_eq!(f.state(), State::Error);
    let msg = f.last_message();
    assert!(msg.contains("contact.x is inf"), "{msg}");

    // The same for a read of more values than the stack buffer holds (the heap path).
    let f = Fmu::new(MOVING_FORCE_GUID);
    assert_eq!(f.set_real(&[mf::VR_SPEED], &[1e300]), OK);
    f.init();
    let (st, ok) = f.get_real(&[mf::VR_F, mf::VR_SPEED].repeat(12));
    assert_eq!(st, OK);
    assert!(ok.iter().all(|v| v.is_finite()), "{ok:?}");
    assert_eq!(f.step(0.0, 1e10), OK);
    let many: Vec<u32> = [mf::VR_F, mf::VR_SPEED, mf::VR_X].repeat(12);
    let (st, vals) = f.get_real(&many);
    assert_eq!(st, ERR);
    assert!(vals.iter().all(|v| v.is_nan()), "{vals:?}");
    assert!(f.last_message().contains("contact.x is inf"));
}

/// The registry under threads: instances made and freed concurrently in four threads each get
/// a handle of their own that works until freed and is refused after, whatever the interleaving.
#[test]
fn instances_made_and_freed_in_parallel_threads_keep_their_own_handles() {
    let worker = |speed: f64| {
        let mut dead = Vec::new();
        for _ in 0..200 {
            let f = Fmu::new(MOVING_FORCE_GUID);
            assert_eq!(f.set_real(&[mf::VR_SPEED], &[speed]), OK);
            f.init();
            assert_eq!(f.step(0.0, 0.5), OK);
            assert_eq!(f.real(mf::VR_X), 0.5 * speed, "its own instance");
            dead.push(f.c as usize);
        }
        dead
    };
    let threads: Vec<_> = (1..=4)
        .map(|k| std::thread::spawn(move || worker(k as f64)))
        .collect();
    let mut handles: Vec<usize> = threads
        .into_iter()
        .flat_map(|t| t.join().unwrap())
        .collect();
    for &h in &handles {
        assert_eq!(fmi2DoStep(h as fmi2Component, 0.5, 0.5, 0), ERR, "freed");
    }
    let n = handles.len();
    handles.sort_unstable();
    handles.dedup();
    assert_eq!(handles.len(), n, "no handle was handed out twice");
}
