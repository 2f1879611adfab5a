//! A small in-process FMI 2.0 importer over the exported C functions, for the ABI tests.
//!
//! The logger callback of FMI is variadic; stable Rust cannot define a variadic function, so the
//! test logger takes the one argument the library always passes (its messages are sent as
//! `"%s", message`) and is cast to the variadic type. On x86-64 and AArch64 Linux the fixed
//! arguments are passed identically, and the logger records a failure if the format is not "%s".

#![allow(dead_code)]

use std::ffi::{c_char, CStr, CString};
use std::ptr;
use std::sync::Mutex;

use vbi_cosim::fmi2::export::*;
use vbi_cosim::fmi2::instance::Instance;
use vbi_cosim::fmi2::state_machine::State;
use vbi_cosim::fmi2::types::*;

/// One logged message.
#[derive(Clone, Debug)]
pub struct Line {
    pub status: fmi2Status,
    pub category: String,
    pub instance: String,
    pub message: String,
}

/// Where the logger writes (the component environment).
#[derive(Default)]
pub struct Sink {
    pub lines: Mutex<Vec<Line>>,
}

type FixedLogger = unsafe extern "C" fn(
    fmi2ComponentEnvironment,
    fmi2String,
    fmi2Status,
    fmi2String,
    fmi2String,
    *const c_char,
);

unsafe extern "C" fn test_logger(
    env: fmi2ComponentEnvironment,
    name: fmi2String,
    status: fmi2Status,
    category: fmi2String,
    format: fmi2String,
    arg: *const c_char,
) {
    let sink = &*(env as *const Sink);
    let s = |p: *const c_char| {
        if p.is_null() {
            "<NULL>".to_string()
        } else {
            CStr::from_ptr(p).to_string_lossy().into_owned()
        }
    };
    let message = if s(format) == "%s" {
        s(arg)
    } else {
        format!("BAD FORMAT {:?}", s(format))
    };
    if let Ok(mut l) = sink.lines.lock() {
        l.push(Line {
            status,
            category: s(category),
            instance: s(name),
            message,
        });
    }
}

/// The logger as the variadic FMI type.
pub fn logger() -> fmi2CallbackLogger {
    // SAFETY: see the module documentation; both are `extern "C"` function pointers.
    Some(unsafe {
        std::mem::transmute::<
            FixedLogger,
            unsafe extern "C" fn(
                fmi2ComponentEnvironment,
                fmi2String,
                fmi2Status,
                fmi2String,
                fmi2String,
                ...
            ),
        >(test_logger)
    })
}

/// An instance with its own log.
pub struct Fmu {
    pub c: fmi2Component,
    pub sink: Box<Sink>,
    pub cb: Box<fmi2CallbackFunctions>,
}

unsafe impl Send for Fmu {}

pub fn callbacks(sink: &Sink) -> fmi2CallbackFunctions {
    fmi2CallbackFunctions {
        logger: logger(),
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: sink as *const Sink as *mut _,
    }
}

impl Fmu {
    /// Instantiates `guid` with logging on; None when refused.
    pub fn try_new(guid: &str, logging_on: bool) -> (Option<Fmu>, Box<Sink>) {
        let sink = Box::<Sink>::default();
        let cb = Box::new(callbacks(&sink));
        let name = CString::new("test").unwrap();
        let g = CString::new(guid).unwrap();
        let c = {
            fmi2Instantiate(
                name.as_ptr(),
                fmi2CoSimulation,
                g.as_ptr(),
                ptr::null(),
                &*cb,
                fmi2False,
                if logging_on { fmi2True } else { fmi2False },
            )
        };
        if c.is_null() {
            (None, sink)
        } else {
            let dummy = Box::<Sink>::default();
            (Some(Fmu { c, sink, cb }), dummy)
        }
    }

    pub fn new(guid: &str) -> Fmu {
        Fmu::try_new(guid, true).0.expect("instantiated")
    }

    /// `f` on the instance behind the handle (found through the library's registry, as the
    /// exports find it).
    pub fn with<R>(&self, f: impl FnOnce(&mut Instance) -> R) -> R {
        // SAFETY: the tests call one Fmu from one thread, and the reference ends with `f`.
        f(unsafe { vbi_cosim::fmi2::handles::instance(self.c) }.expect("a live instance"))
    }
    pub fn state(&self) -> State {
        self.with(|i| i.state)
    }
    pub fn time(&self) -> f64 {
        self.with(|i| i.time())
    }
    pub fn lines(&self) -> Vec<Line> {
        self.sink.lines.lock().unwrap().clone()
    }
    pub fn clear_log(&self) {
        self.sink.lines.lock().unwrap().clear();
    }
    pub fn last_message(&self) -> String {
        self.lines()
            .last()
            .map(|l| l.message.clone())
            .unwrap_or_default()
    }
    pub fn errors(&self) -> Vec<String> {
        self.lines()
            .into_iter()
            .filter(|l| l.status == fmi2Status::fmi2Error)
            .map(|l| l.message)
            .collect()
    }

    pub fn setup(&self, start: f64, stop: Option<f64>) -> fmi2Status {
        {
            fmi2SetupExperiment(
                self.c,
                fmi2False,
                0.0,
                start,
                stop.is_some() as i32,
                stop.unwrap_or(0.0),
            )
        }
    }
    pub fn enter(&self) -> fmi2Status {
        {
            fmi2EnterInitializationMode(self.c)
        }
    }
    pub fn exit(&self) -> fmi2Status {
        {
            fmi2ExitInitializationMode(self.c)
        }
    }
    /// setup (0, no stop time), enter, exit.
    pub fn init(&self) {
        assert_eq!(self.setup(0.0, None), fmi2Status::fmi2OK);
        assert_eq!(self.enter(), fmi2Status::fmi2OK);
        assert_eq!(self.exit(), fmi2Status::fmi2OK);
    }
    pub fn set_real(&self, vr: &[u32], v: &[f64]) -> fmi2Status {
        assert_eq!(vr.len(), v.len());
        {
            fmi2SetReal(self.c, vr.as_ptr(), vr.len(), v.as_ptr())
        }
    }
    pub fn set_integer(&self, vr: &[u32], v: &[i32]) -> fmi2Status {
        {
            fmi2SetInteger(self.c, vr.as_ptr(), vr.len(), v.as_ptr())
        }
    }
    pub fn get_real(&self, vr: &[u32]) -> (fmi2Status, Vec<f64>) {
        let mut out = vec![f64::NAN; vr.len()];
        let s = { fmi2GetReal(self.c, vr.as_ptr(), vr.len(), out.as_mut_ptr()) };
        (s, out)
    }
    pub fn real(&self, vr: u32) -> f64 {
        let (s, v) = self.get_real(&[vr]);
        assert_eq!(s, fmi2Status::fmi2OK, "{:?}", self.lines());
        v[0]
    }
    pub fn get_integer(&self, vr: &[u32]) -> (fmi2Status, Vec<i32>) {
        let mut out = vec![-7; vr.len()];
        let s = { fmi2GetInteger(self.c, vr.as_ptr(), vr.len(), out.as_mut_ptr()) };
        (s, out)
    }
    pub fn step(&self, t: f64, h: f64) -> fmi2Status {
        {
            fmi2DoStep(self.c, t, h, fmi2False)
        }
    }
    pub fn set_input_derivatives(&self, vr: &[u32], order: &[i32], v: &[f64]) -> fmi2Status {
        {
            fmi2SetRealInputDerivatives(self.c, vr.as_ptr(), vr.len(), order.as_ptr(), v.as_ptr())
        }
    }
    pub fn output_derivatives(&self, vr: &[u32], order: &[i32]) -> (fmi2Status, Vec<f64>) {
        let mut out = vec![f64::NAN; vr.len()];
        let s = {
            fmi2GetRealOutputDerivatives(
                self.c,
                vr.as_ptr(),
                vr.len(),
                order.as_ptr(),
                out.as_mut_ptr(),
            )
        };
        (s, out)
    }
    /// A new saved state.
    pub fn get_state(&self) -> fmi2FMUstate {
        let mut s: fmi2FMUstate = ptr::null_mut();
        assert_eq!({ fmi2GetFMUstate(self.c, &mut s) }, fmi2Status::fmi2OK);
        assert!(!s.is_null());
        s
    }
    /// A new saved state that the test leaves to fmi2FreeInstance.
    pub fn get_state_kept(&self) -> fmi2FMUstate {
        self.get_state()
    }
    pub fn set_state(&self, s: fmi2FMUstate) -> fmi2Status {
        {
            fmi2SetFMUstate(self.c, s)
        }
    }
    pub fn free_state(&self, mut s: fmi2FMUstate) {
        assert_eq!({ fmi2FreeFMUstate(self.c, &mut s) }, fmi2Status::fmi2OK);
        assert!(s.is_null());
    }
    pub fn serialize(&self, s: fmi2FMUstate) -> Vec<u8> {
        let mut n = 0usize;
        assert_eq!(
            { fmi2SerializedFMUstateSize(self.c, s, &mut n) },
            fmi2Status::fmi2OK
        );
        let mut buf = vec![0u8; n];
        assert_eq!(
            { fmi2SerializeFMUstate(self.c, s, buf.as_mut_ptr() as *mut fmi2Byte, n) },
            fmi2Status::fmi2OK
        );
        buf
    }
    pub fn deserialize(&self, bytes: &[u8]) -> (fmi2Status, fmi2FMUstate) {
        let mut s: fmi2FMUstate = ptr::null_mut();
        let st = {
            fmi2DeSerializeFMUstate(
                self.c,
                bytes.as_ptr() as *const fmi2Byte,
                bytes.len(),
                &mut s,
            )
        };
        (st, s)
    }
}

impl Drop for Fmu {
    fn drop(&mut self) {
        fmi2FreeInstance(self.c);
    }
}

pub const OK: fmi2Status = fmi2Status::fmi2OK;
pub const ERR: fmi2Status = fmi2Status::fmi2Error;
/// The seed's moving force M g (N) and speed 160 km/h (m/s).
pub const P: f64 = 17_000.0 * 9.81;
pub const V: f64 = 160.0 / 3.6;

/// A Bridge in step mode, undamped, with the Integer parameter `vr` (n_modes or n_elements) set
/// to `value`, loaded by the moving force at x = 0.
pub fn loaded_bridge(vr: fmi2ValueReference, value: i32) -> Fmu {
    let f = Fmu::new(vbi_cosim::fmi2::BRIDGE_GUID);
    assert_eq!(f.setup(0.0, None), OK);
    assert_eq!(f.enter(), OK);
    assert_eq!(f.set_integer(&[vr], &[value]), OK);
    assert_eq!(f.set_real(&[vbi_cosim::fmi2::bridge::VR_C], &[0.0]), OK);
    assert_eq!(f.exit(), OK);
    use vbi_cosim::fmi2::bridge::{VR_F, VR_VX, VR_X};
    assert_eq!(f.set_real(&[VR_F, VR_X, VR_VX], &[P, 0.0, V]), OK);
    f
}

/// Steps `f` n times from its time and returns every Real output after each step, as bits.
pub fn run(f: &Fmu, outputs: &[u32], n: usize, h: f64) -> Vec<u64> {
    let mut out = Vec::new();
    for _ in 0..n {
        let t = f.time();
        assert_eq!(f.step(t, h), OK);
        for &vr in outputs {
            out.push(f.real(vr).to_bits());
        }
    }
    out
}
