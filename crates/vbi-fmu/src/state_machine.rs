//! The FMI 2.0 Co-Simulation call-order rules as data: one allowed-state bitmask per function.
//!
//! States follow the standard's state machine (section 4.2.4): instantiated → initialization mode →
//! step complete (↔ step in progress, step failed, step canceled) → terminated, plus error and fatal.
//! Each FMI function has one mask of the states in which it may be called, as in the Reference FMUs.

use serde::{Deserialize, Serialize};

/// State of an instance.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum State {
    Instantiated,
    InitializationMode,
    StepComplete,
    StepInProgress,
    StepFailed,
    StepCanceled,
    Terminated,
    Error,
    Fatal,
}

impl State {
    /// The bit of this state in a mask.
    pub const fn bit(self) -> u32 {
        1 << (self as u32)
    }
    pub fn name(self) -> &'static str {
        match self {
            State::Instantiated => "instantiated",
            State::InitializationMode => "initialization mode",
            State::StepComplete => "step complete",
            State::StepInProgress => "step in progress",
            State::StepFailed => "step failed",
            State::StepCanceled => "step canceled",
            State::Terminated => "terminated",
            State::Error => "error",
            State::Fatal => "fatal",
        }
    }
}

const INST: u32 = State::Instantiated.bit();
const INIT: u32 = State::InitializationMode.bit();
const DONE: u32 = State::StepComplete.bit();
const PROG: u32 = State::StepInProgress.bit();
const FAIL: u32 = State::StepFailed.bit();
const CANC: u32 = State::StepCanceled.bit();
const TERM: u32 = State::Terminated.bit();
const ERR: u32 = State::Error.bit();
const FATAL: u32 = State::Fatal.bit();

/// Every state but fatal.
const ALIVE: u32 = INST | INIT | DONE | PROG | FAIL | CANC | TERM | ERR;

/// One FMI function that takes an instance.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Func {
    SetDebugLogging,
    FreeInstance,
    SetupExperiment,
    EnterInitializationMode,
    ExitInitializationMode,
    Terminate,
    Reset,
    GetReal,
    GetInteger,
    GetBoolean,
    GetString,
    SetReal,
    SetInteger,
    SetBoolean,
    SetString,
    GetFMUstate,
    SetFMUstate,
    FreeFMUstate,
    SerializedFMUstateSize,
    SerializeFMUstate,
    DeSerializeFMUstate,
    GetDirectionalDerivative,
    SetRealInputDerivatives,
    GetRealOutputDerivatives,
    DoStep,
    CancelStep,
    GetStatus,
    GetRealStatus,
    GetIntegerStatus,
    GetBooleanStatus,
    GetStringStatus,
}

/// The allowed-state table (FMI 2.0, section 4.2.4, table of the Co-Simulation state machine).
pub const TABLE: &[(Func, u32)] = &[
    (Func::SetDebugLogging, ALIVE),
    (Func::FreeInstance, ALIVE | FATAL),
    (Func::SetupExperiment, INST),
    (Func::EnterInitializationMode, INST),
    (Func::ExitInitializationMode, INIT),
    (Func::Terminate, DONE | FAIL),
    (Func::Reset, ALIVE),
    (Func::GetReal, INIT | DONE | FAIL | CANC | TERM | ERR),
    (Func::GetInteger, INIT | DONE | FAIL | CANC | TERM | ERR),
    (Func::GetBoolean, INIT | DONE | FAIL | CANC | TERM | ERR),
    (Func::GetString, INIT | DONE | FAIL | CANC | TERM | ERR),
    (Func::SetReal, INST | INIT | DONE),
    (Func::SetInteger, INST | INIT | DONE),
    (Func::SetBoolean, INST | INIT | DONE),
    (Func::SetString, INST | INIT | DONE),
    (
        Func::GetFMUstate,
        INST | INIT | DONE | FAIL | CANC | TERM | ERR,
    ),
    (
        Func::SetFMUstate,
        INST | INIT | DONE | FAIL | CANC | TERM | ERR,
    ),
    (
        Func::FreeFMUstate,
        INST | INIT | DONE | FAIL | CANC | TERM | ERR,
    ),
    (
        Func::SerializedFMUstateSize,
        INST | INIT | DONE | FAIL | CANC | TERM | ERR,
    ),
    (
        Func::SerializeFMUstate,
        INST | INIT | DONE | FAIL | CANC | TERM | ERR,
    ),
    (
        Func::DeSerializeFMUstate,
        INST | INIT | DONE | FAIL | CANC | TERM | ERR,
    ),
    (
        Func::GetDirectionalDerivative,
        INIT | DONE | FAIL | CANC | TERM | ERR,
    ),
    (Func::SetRealInputDerivatives, INST | INIT | DONE),
    (
        Func::GetRealOutputDerivatives,
        DONE | FAIL | CANC | TERM | ERR,
    ),
    (Func::DoStep, DONE),
    (Func::CancelStep, PROG),
    (Func::GetStatus, DONE | PROG | FAIL | TERM),
    (Func::GetRealStatus, DONE | PROG | FAIL | TERM),
    (Func::GetIntegerStatus, DONE | PROG | FAIL | TERM),
    (Func::GetBooleanStatus, DONE | PROG | FAIL | TERM),
    (Func::GetStringStatus, DONE | PROG | FAIL | TERM),
];

/// [`TABLE`]'s masks indexed by `Func as usize` (built at compile time; a function missing from
/// the table has mask 0).
const MASKS: [u32; 32] = {
    let mut m = [0u32; 32];
    let mut i = 0;
    while i < TABLE.len() {
        m[TABLE[i].0 as usize] = TABLE[i].1;
        i += 1;
    }
    m
};

impl Func {
    /// The C name of the function.
    pub fn name(self) -> &'static str {
        match self {
            Func::SetDebugLogging => "fmi2SetDebugLogging",
            Func::FreeInstance => "fmi2FreeInstance",
            Func::SetupExperiment => "fmi2SetupExperiment",
            Func::EnterInitializationMode => "fmi2EnterInitializationMode",
            Func::ExitInitializationMode => "fmi2ExitInitializationMode",
            Func::Terminate => "fmi2Terminate",
            Func::Reset => "fmi2Reset",
            Func::GetReal => "fmi2GetReal",
            Func::GetInteger => "fmi2GetInteger",
            Func::GetBoolean => "fmi2GetBoolean",
            Func::GetString => "fmi2GetString",
            Func::SetReal => "fmi2SetReal",
            Func::SetInteger => "fmi2SetInteger",
            Func::SetBoolean => "fmi2SetBoolean",
            Func::SetString => "fmi2SetString",
            Func::GetFMUstate => "fmi2GetFMUstate",
            Func::SetFMUstate => "fmi2SetFMUstate",
            Func::FreeFMUstate => "fmi2FreeFMUstate",
            Func::SerializedFMUstateSize => "fmi2SerializedFMUstateSize",
            Func::SerializeFMUstate => "fmi2SerializeFMUstate",
            Func::DeSerializeFMUstate => "fmi2DeSerializeFMUstate",
            Func::GetDirectionalDerivative => "fmi2GetDirectionalDerivative",
            Func::SetRealInputDerivatives => "fmi2SetRealInputDerivatives",
            Func::GetRealOutputDerivatives => "fmi2GetRealOutputDerivatives",
            Func::DoStep => "fmi2DoStep",
            Func::CancelStep => "fmi2CancelStep",
            Func::GetStatus => "fmi2GetStatus",
            Func::GetRealStatus => "fmi2GetRealStatus",
            Func::GetIntegerStatus => "fmi2GetIntegerStatus",
            Func::GetBooleanStatus => "fmi2GetBooleanStatus",
            Func::GetStringStatus => "fmi2GetStringStatus",
        }
    }

    /// The states in which this function may be called (O(1): [`MASKS`] indexed by the function).
    pub fn allowed(self) -> u32 {
        MASKS[self as usize]
    }

    /// True when the function may be called in `state`.
    pub fn allowed_in(self, state: State) -> bool {
        self.allowed() & state.bit() != 0
    }
}

/// All states, for tests and documentation.
pub const ALL_STATES: [State; 9] = [
    State::Instantiated,
    State::InitializationMode,
    State::StepComplete,
    State::StepInProgress,
    State::StepFailed,
    State::StepCanceled,
    State::Terminated,
    State::Error,
    State::Fatal,
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_function_has_a_mask() {
        for (f, m) in TABLE {
            assert_ne!(*m, 0, "{}", f.name());
            assert_eq!(f.allowed(), *m);
        }
        assert_eq!(TABLE.len(), 31);
    }

    #[test]
    fn key_rules_of_the_standard() {
        assert!(Func::DoStep.allowed_in(State::StepComplete));
        assert!(!Func::DoStep.allowed_in(State::InitializationMode));
        assert!(!Func::SetupExperiment.allowed_in(State::InitializationMode));
        assert!(Func::GetReal.allowed_in(State::Error));
        assert!(!Func::GetReal.allowed_in(State::Instantiated));
        assert!(!Func::SetReal.allowed_in(State::Terminated));
        assert!(Func::FreeInstance.allowed_in(State::Fatal));
        for s in ALL_STATES {
            if s != State::Fatal {
                assert!(Func::Reset.allowed_in(s), "{}", s.name());
            }
        }
    }
}
