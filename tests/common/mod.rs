//! Drives the built library through its C API, as an importer would: loads
//! it with libloading, logs through fmi-sys's C logger into a capture.
#![allow(dead_code)]

use std::ffi::{CStr, CString};
use std::path::PathBuf;
use std::sync::{Mutex, Once};

use fmi_sys::fmi2::*;
use shell_conveyor::model::Params;
use shell_conveyor::variables::start_params;

pub const GUID: &str = shell_conveyor::variables::GUID;

/// Log lines captured per instance name.
static LINES: Mutex<Vec<(String, String)>> = Mutex::new(Vec::new());

struct Capture;

impl log::Log for Capture {
    fn enabled(&self, _: &log::Metadata) -> bool {
        true
    }
    fn log(&self, record: &log::Record) {
        LINES.lock().unwrap().push((record.target().to_string(), record.args().to_string()));
    }
    fn flush(&self) {}
}

static CAPTURE: Capture = Capture;

/// Log messages of one instance so far.
pub fn log_of(name: &str) -> Vec<String> {
    LINES.lock().unwrap().iter().filter(|(n, _)| n == name).map(|(_, m)| m.clone()).collect()
}

/// The library built with this test binary (target/<profile>/).
pub fn library_path() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    exe.parent().unwrap().parent().unwrap().join("libshell_conveyor.so")
}

pub fn library() -> &'static Fmi2Binding {
    static INIT: Once = Once::new();
    static mut LIBRARY: Option<Fmi2Binding> = None;
    INIT.call_once(|| {
        let _ = log::set_logger(&CAPTURE);
        log::set_max_level(log::LevelFilter::Trace);
        // SAFETY: loading our own library; its initialisers are Rust's.
        let binding = unsafe { Fmi2Binding::new(library_path()) }.expect("build the cdylib first");
        // SAFETY: written once inside call_once, read only afterwards.
        unsafe { LIBRARY = Some(binding) };
    });
    // SAFETY: initialised above and never written again.
    unsafe { (*std::ptr::addr_of!(LIBRARY)).as_ref().unwrap() }
}

pub fn callbacks() -> fmi2CallbackFunctions {
    fmi2CallbackFunctions {
        logger: Some(fmi_sys::fmi2::logger::callback_logger_handler),
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: std::ptr::null_mut(),
    }
}

pub const OK: fmi2Status = fmi2Status_fmi2OK;
pub const WARNING: fmi2Status = fmi2Status_fmi2Warning;
pub const DISCARD: fmi2Status = fmi2Status_fmi2Discard;
pub const ERROR: fmi2Status = fmi2Status_fmi2Error;

/// Value reference of a variable by name.
pub fn vr(name: &str) -> u32 {
    shell_conveyor::variables::VARIABLES.iter().find(|v| v.name == name).unwrap_or_else(|| panic!("{name}")).vr
}

/// One instance of the FMU behind the C API.
pub struct Slave {
    pub c: fmi2Component,
    pub name: String,
    pub lib: &'static Fmi2Binding,
    callbacks: Box<fmi2CallbackFunctions>,
    pub time: f64,
}

impl Slave {
    pub fn try_new(name: &str, guid: &str) -> Option<Slave> {
        Slave::instantiate(name, guid, fmi2Type_fmi2CoSimulation)
    }

    /// A Model Exchange instance (the same struct drives both interfaces).
    pub fn exchange(name: &str) -> Slave {
        Slave::instantiate(name, GUID, fmi2Type_fmi2ModelExchange).expect("instantiate")
    }

    pub fn instantiate(name: &str, guid: &str, kind: fmi2Type) -> Option<Slave> {
        let lib = library();
        let callbacks = Box::new(callbacks());
        let name_c = CString::new(name).unwrap();
        let guid_c = CString::new(guid).unwrap();
        // SAFETY: valid strings and callbacks that outlive the instance.
        let c =
            unsafe { lib.fmi2Instantiate(name_c.as_ptr(), kind, guid_c.as_ptr(), std::ptr::null(), &*callbacks, 0, 0) };
        (!c.is_null()).then(|| Slave { c, name: name.into(), lib, callbacks, time: 0.0 })
    }

    pub fn new(name: &str) -> Slave {
        Slave::try_new(name, GUID).expect("instantiate")
    }

    /// Instantiated, parameters set, initialised at t = 0.
    pub fn initialised(name: &str, reals: &[(&str, f64)], integers: &[(&str, i32)], tolerance: f64) -> Slave {
        Slave::new(name).initialise(reals, integers, tolerance)
    }

    /// Sets parameters and initialises at t = 0 (Model Exchange: in Event Mode then).
    pub fn initialise(self, reals: &[(&str, f64)], integers: &[(&str, i32)], tolerance: f64) -> Slave {
        let mut slave = self;
        assert_eq!(slave.setup(tolerance), OK);
        // SAFETY: live instance.
        assert_eq!(unsafe { slave.lib.fmi2EnterInitializationMode(slave.c) }, OK);
        for (n, v) in reals {
            assert_eq!(slave.set_real(n, *v), OK, "{n}");
        }
        for (n, v) in integers {
            assert_eq!(slave.set_integer(n, *v), OK, "{n}");
        }
        // SAFETY: live instance.
        assert_eq!(unsafe { slave.lib.fmi2ExitInitializationMode(slave.c) }, OK);
        slave.time = 0.0;
        slave
    }

    pub fn setup(&mut self, tolerance: f64) -> fmi2Status {
        // SAFETY: live instance.
        unsafe { self.lib.fmi2SetupExperiment(self.c, 1, tolerance, 0.0, 0, 0.0) }
    }

    pub fn set_real(&mut self, name: &str, value: f64) -> fmi2Status {
        let vr = vr(name);
        // SAFETY: one-element arrays.
        unsafe { self.lib.fmi2SetReal(self.c, &vr, 1, &value) }
    }

    pub fn set_integer(&mut self, name: &str, value: i32) -> fmi2Status {
        let vr = vr(name);
        // SAFETY: one-element arrays.
        unsafe { self.lib.fmi2SetInteger(self.c, &vr, 1, &value) }
    }

    pub fn real(&self, name: &str) -> f64 {
        self.reals(&[vr(name)])[0]
    }

    pub fn reals(&self, vrs: &[u32]) -> Vec<f64> {
        let mut values = vec![f64::NAN; vrs.len()];
        // SAFETY: arrays of equal length.
        let status = unsafe { self.lib.fmi2GetReal(self.c, vrs.as_ptr(), vrs.len(), values.as_mut_ptr()) };
        assert_eq!(status, OK, "{vrs:?}");
        values
    }

    pub fn integer(&self, name: &str) -> i32 {
        let vr = vr(name);
        let mut value = -1;
        // SAFETY: one-element arrays.
        let status = unsafe { self.lib.fmi2GetInteger(self.c, &vr, 1, &mut value) };
        assert_eq!(status, OK, "{name}");
        value
    }

    pub fn step(&mut self, h: f64) -> fmi2Status {
        // SAFETY: live instance.
        let status = unsafe { self.lib.fmi2DoStep(self.c, self.time, h, 1) };
        if status == OK {
            self.time += h;
        }
        status
    }

    pub fn get_state(&self) -> fmi2FMUstate {
        let mut state: fmi2FMUstate = std::ptr::null_mut();
        // SAFETY: live instance, valid out pointer.
        assert_eq!(unsafe { self.lib.fmi2GetFMUstate(self.c, &mut state) }, OK);
        state
    }

    pub fn set_state(&mut self, state: fmi2FMUstate) -> fmi2Status {
        // SAFETY: live instance; the state came from this library.
        unsafe { self.lib.fmi2SetFMUstate(self.c, state) }
    }

    pub fn free_state(&self, mut state: fmi2FMUstate) {
        // SAFETY: live instance; the state came from this library.
        assert_eq!(unsafe { self.lib.fmi2FreeFMUstate(self.c, &mut state) }, OK);
        assert!(state.is_null());
    }

    pub fn serialize(&self, state: fmi2FMUstate) -> Vec<u8> {
        let mut size = 0;
        // SAFETY: live instance and state, valid out pointers and buffer.
        unsafe {
            assert_eq!(self.lib.fmi2SerializedFMUstateSize(self.c, state, &mut size), OK);
            let mut bytes = vec![0u8; size];
            assert_eq!(self.lib.fmi2SerializeFMUstate(self.c, state, bytes.as_mut_ptr().cast(), size), OK);
            bytes
        }
    }

    pub fn deserialize(&self, bytes: &[u8]) -> (fmi2Status, fmi2FMUstate) {
        let mut state: fmi2FMUstate = std::ptr::null_mut();
        // SAFETY: live instance, buffer of the stated size, valid out pointer.
        let status =
            unsafe { self.lib.fmi2DeSerializeFMUstate(self.c, bytes.as_ptr().cast(), bytes.len(), &mut state) };
        (status, state)
    }

    pub fn log(&self) -> Vec<String> {
        log_of(&self.name)
    }

    pub fn last_log(&self) -> String {
        self.log().last().cloned().unwrap_or_default()
    }
}

impl Drop for Slave {
    fn drop(&mut self) {
        // SAFETY: the instance is freed once, here.
        unsafe { self.lib.fmi2FreeInstance(self.c) };
        let _ = &self.callbacks;
    }
}

pub fn c_str(pointer: *const std::ffi::c_char) -> String {
    // SAFETY: the library returns static NUL-terminated strings.
    unsafe { CStr::from_ptr(pointer) }.to_string_lossy().into_owned()
}

/// The main outputs, by value reference.
pub fn main_outputs() -> Vec<u32> {
    ["x_conv", "v_conv", "a_conv", "omega1", "p1", "p2", "M_M", "Q1", "M_TORZ", "valve_opening"]
        .iter()
        .map(|n| vr(n))
        .collect()
}

/// A small deterministic generator (xorshift) for the fuzz tests.
pub struct Random(pub u64);

impl Random {
    pub fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
    pub fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
}

/// The parameters of a load case: conveyor mass, normal force, friction force.
pub fn params_for(m_conveyor: f64, f_n: f64, f_f: f64) -> Params {
    let (mut p, _) = start_params();
    p.m_conveyor = m_conveyor;
    p.f_n = f_n;
    p.f = f_f / f_n;
    p
}

pub fn empty_clean() -> Params {
    params_for(147.75, 1471.5, 100.0)
}

pub fn full_dirty() -> Params {
    params_for(591.0, 5886.0, 4250.0)
}

/// Root of f in [lo, hi] (f(lo) and f(hi) of opposite signs), by bisection
/// to the last bit: the tests' independent steady-state solutions.
pub fn bisect(f: &dyn Fn(f64) -> f64, mut lo: f64, mut hi: f64) -> f64 {
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if f(lo) * f(mid) <= 0.0 {
            hi = mid
        } else {
            lo = mid
        }
    }
    0.5 * (lo + hi)
}
