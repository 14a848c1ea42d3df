//! The FMI 3.0 functions through the C API of the built library: the state
//! machine with Event Mode and early return, output derivatives against
//! differences, Model Exchange against the FMI 2.0 interface, bad calls
//! (NULL pointers, foreign instances, wrong lengths and sequences, FMI 2.0
//! states) and fuzzed call sequences that must never crash or go Fatal.

mod common;

use std::ffi::{c_char, CStr, CString};
use std::sync::{Mutex, OnceLock};

use common::{library_path, vr, Random, Slave, GUID};
use fmi_sys::fmi3::*;

const OK: fmi3Status = fmi3Status_fmi3OK;
const ERROR: fmi3Status = fmi3Status_fmi3Error;
const FATAL: fmi3Status = fmi3Status_fmi3Fatal;

/// Log lines by instance environment (the address of the instance's tag).
static LINES: Mutex<Vec<(usize, String)>> = Mutex::new(Vec::new());

unsafe extern "C" fn capture(environment: fmi3InstanceEnvironment, _: fmi3Status, _: fmi3String, message: fmi3String) {
    // SAFETY: the FMU passes a NUL-terminated message that lives through the call.
    let text = unsafe { CStr::from_ptr(message) }.to_string_lossy().into_owned();
    LINES.lock().unwrap().push((environment as usize, text));
}

fn lib() -> &'static Fmi3Binding {
    static LIBRARY: OnceLock<Fmi3Binding> = OnceLock::new();
    // SAFETY: loading our own library; its initialisers are Rust's.
    LIBRARY.get_or_init(|| unsafe { Fmi3Binding::new(library_path()) }.expect("build the cdylib first"))
}

/// One FMI 3.0 instance and its log.
struct Instance {
    c: fmi3Instance,
    /// Boxed so its address identifies the instance's log lines.
    environment: Box<u8>,
}

impl Instance {
    fn co_simulation(event_mode: bool, early_return: bool) -> Instance {
        let environment = Box::new(0u8);
        let name = CString::new("fmi3").unwrap();
        let token = CString::new(GUID).unwrap();
        // SAFETY: valid strings, a logger that outlives the instance.
        let c = unsafe {
            lib().fmi3InstantiateCoSimulation(
                name.as_ptr(),
                token.as_ptr(),
                std::ptr::null(),
                false,
                false,
                event_mode,
                early_return,
                std::ptr::null(),
                0,
                (&*environment as *const u8).cast_mut().cast(),
                Some(capture),
                None,
            )
        };
        assert!(!c.is_null());
        Instance { c, environment }
    }

    fn model_exchange() -> Instance {
        let environment = Box::new(0u8);
        let name = CString::new("fmi3-me").unwrap();
        let token = CString::new(GUID).unwrap();
        // SAFETY: valid strings, a logger that outlives the instance.
        let c = unsafe {
            lib().fmi3InstantiateModelExchange(
                name.as_ptr(),
                token.as_ptr(),
                std::ptr::null(),
                false,
                false,
                (&*environment as *const u8).cast_mut().cast(),
                Some(capture),
            )
        };
        assert!(!c.is_null());
        Instance { c, environment }
    }

    fn log(&self) -> Vec<String> {
        let key = &*self.environment as *const u8 as usize;
        LINES.lock().unwrap().iter().filter(|(k, _)| *k == key).map(|(_, m)| m.clone()).collect()
    }

    fn last_log(&self) -> String {
        self.log().last().cloned().unwrap_or_default()
    }

    fn initialise(&self, dof: i32) -> &Self {
        self.initialise_with(dof, 1e-6)
    }

    fn initialise_with(&self, dof: i32, tolerance: f64) -> &Self {
        // SAFETY: live instance, arrays of the stated lengths.
        unsafe {
            assert_eq!(lib().fmi3SetInt32(self.c, &vr("dof"), 1, &dof, 1), OK);
            assert_eq!(lib().fmi3EnterInitializationMode(self.c, true, tolerance, 0.0, false, 0.0), OK);
            assert_eq!(lib().fmi3ExitInitializationMode(self.c), OK);
        }
        self
    }

    fn floats(&self, names: &[&str]) -> Vec<f64> {
        let vrs: Vec<u32> = names.iter().map(|n| vr(n)).collect();
        let mut values = vec![f64::NAN; vrs.len()];
        // SAFETY: live instance, arrays of the stated lengths.
        let status =
            unsafe { lib().fmi3GetFloat64(self.c, vrs.as_ptr(), vrs.len(), values.as_mut_ptr(), values.len()) };
        assert_eq!(status, OK);
        values
    }

    fn int(&self, name: &str) -> i32 {
        let mut value = 0;
        // SAFETY: live instance, arrays of length one.
        assert_eq!(unsafe { lib().fmi3GetInt32(self.c, &vr(name), 1, &mut value, 1) }, OK);
        value
    }

    /// fmi3DoStep: (status, eventHandlingNeeded, earlyReturn, lastSuccessfulTime).
    fn step(&self, t: f64, h: f64) -> (fmi3Status, bool, bool, f64) {
        let (mut event, mut terminate, mut early, mut last) = (false, false, false, f64::NAN);
        // SAFETY: live instance, valid out pointers.
        let status = unsafe { lib().fmi3DoStep(self.c, t, h, true, &mut event, &mut terminate, &mut early, &mut last) };
        (status, event, early, last)
    }

    fn update(&self) -> fmi3Status {
        let (mut a, mut b, mut c, mut d, mut e, mut f) = (false, false, false, false, false, 0.0);
        // SAFETY: live instance, valid out pointers.
        unsafe { lib().fmi3UpdateDiscreteStates(self.c, &mut a, &mut b, &mut c, &mut d, &mut e, &mut f) }
    }
}

impl Drop for Instance {
    fn drop(&mut self) {
        // SAFETY: the instance came from fmi3Instantiate* and is freed once.
        unsafe { lib().fmi3FreeInstance(self.c) };
    }
}

#[test]
fn version_and_instantiation_refusals() {
    // SAFETY: a static string of the library.
    assert_eq!(unsafe { CStr::from_ptr(lib().fmi3GetVersion()) }.to_str().unwrap(), "3.0");
    let name = CString::new("bad").unwrap();
    let wrong = CString::new("{not the token}").unwrap();
    let environment = Box::new(0u8);
    let env: fmi3InstanceEnvironment = (&*environment as *const u8).cast_mut().cast();
    // SAFETY: valid or NULL strings; the FMU must refuse, not crash.
    unsafe {
        let null: *const c_char = std::ptr::null();
        let token = CString::new(GUID).unwrap();
        assert!(lib()
            .fmi3InstantiateModelExchange(name.as_ptr(), wrong.as_ptr(), null, false, false, env, Some(capture))
            .is_null());
        assert!(lib()
            .fmi3InstantiateModelExchange(null, token.as_ptr(), null, false, false, env, Some(capture))
            .is_null());
        assert!(lib()
            .fmi3InstantiateModelExchange(name.as_ptr(), null, null, false, false, env, Some(capture))
            .is_null());
    }
    let lines: Vec<String> = LINES.lock().unwrap().iter().map(|(_, m)| m.clone()).collect();
    assert!(lines.iter().any(|m| m.contains("instantiationToken") && m.contains("does not match")));
    assert!(lines.iter().any(|m| m.contains("instanceName is NULL")));
}

#[test]
fn early_return_stops_at_every_event_and_event_mode_takes_the_valve_command() {
    let fmu = Instance::co_simulation(true, true);
    fmu.initialise(1);
    // Co-simulation with eventModeUsed starts in Event Mode.
    assert_eq!(fmu.step(0.0, 1.0).0, ERROR);
    assert!(fmu.last_log().contains("fmi3DoStep: illegal call sequence: not allowed in the Event Mode state"));
    // SAFETY: live instance.
    unsafe {
        assert_eq!(lib().fmi3Reset(fmu.c), OK);
    }
    fmu.initialise(1);
    assert_eq!(fmu.update(), OK);
    // SAFETY: live instance.
    assert_eq!(unsafe { lib().fmi3EnterStepMode(fmu.c) }, OK);
    let mut t = 0.0;
    let mut events = Vec::new();
    while t < 6.0 {
        let (status, event, early, last) = fmu.step(t, 1.0);
        assert_eq!(status, OK);
        assert_eq!(early, last < t + 1.0);
        if event {
            events.push((last, fmu.int("passes"), fmu.floats(&["valve_opening"])[0]));
            // SAFETY: live instance.
            unsafe {
                assert_eq!(lib().fmi3EnterEventMode(fmu.c), OK);
                assert_eq!(fmu.update(), OK);
                if events.len() == 2 {
                    // Close at the end of the first pass, in Event Mode.
                    assert_eq!(lib().fmi3SetFloat64(fmu.c, &vr("valve_command"), 1, &0.0, 1), OK);
                }
                assert_eq!(lib().fmi3EnterStepMode(fmu.c), OK);
            }
        }
        t = if early { last } else { t + 1.0 };
    }
    // The spool reaches 1 after t_open, the pass ends (passes 0 -> 1), the
    // spool centres t_open after the close; then nothing until the reopen.
    let t_open = fmu.floats(&["t_open"])[0];
    assert_eq!(events.len(), 3, "{events:?}");
    assert!((events[0].0 - t_open).abs() < 1e-12 && events[0].2 == 1.0);
    assert_eq!(events[1].1, 1);
    assert!((events[2].0 - events[1].0 - t_open).abs() < 1e-9 && events[2].2 == 0.0, "{events:?}");
    let x = fmu.floats(&["x_conv", "x_step"]);
    assert!((x[0] - x[1]).abs() < 1e-6, "the conveyor rests one pitch on: {x:?}");
}

#[test]
fn without_the_flags_steps_are_plain_and_event_mode_is_refused() {
    let fmu = Instance::co_simulation(false, false);
    fmu.initialise(2);
    let (status, event, early, last) = fmu.step(0.0, 4.0);
    assert_eq!((status, event, early, last), (OK, false, false, 4.0));
    assert_eq!(fmu.int("passes"), 1);
    // SAFETY: live instance.
    assert_eq!(unsafe { lib().fmi3EnterEventMode(fmu.c) }, ERROR);
    assert!(fmu.last_log().contains("eventModeUsed"), "{}", fmu.last_log());
}

#[test]
fn output_derivatives_match_differences_and_refuse_bad_orders() {
    let names = ["x_conv", "v_conv", "omega1", "p1", "p2", "M_M", "alpha", "valve_opening"];
    let vrs: Vec<u32> = names.iter().map(|n| vr(n)).collect();
    for dof in [1, 2] {
        let (t, delta) = (1.3, 1e-6);
        let mut samples = Vec::new();
        let mut derivatives = vec![f64::NAN; vrs.len()];
        for (k, t_end) in [t - delta, t, t + delta].into_iter().enumerate() {
            // A tight tolerance: the differences then measure the trajectory.
            let fmu = Instance::co_simulation(false, false);
            fmu.initialise_with(dof, 1e-10);
            assert_eq!(fmu.step(0.0, t_end).0, OK);
            samples.push(fmu.floats(&names));
            if k == 1 {
                let orders = vec![1; vrs.len()];
                // SAFETY: live instance, arrays of the stated lengths.
                let status = unsafe {
                    lib().fmi3GetOutputDerivatives(
                        fmu.c,
                        vrs.as_ptr(),
                        vrs.len(),
                        orders.as_ptr(),
                        derivatives.as_mut_ptr(),
                        derivatives.len(),
                    )
                };
                assert_eq!(status, OK);
                let mut value = 0.0;
                // SAFETY: as above, length one.
                unsafe {
                    assert_eq!(lib().fmi3GetOutputDerivatives(fmu.c, &vrs[0], 1, &2, &mut value, 1), ERROR);
                    assert!(fmu.last_log().contains("order 2"));
                    assert_eq!(lib().fmi3GetOutputDerivatives(fmu.c, &vr("passes"), 1, &1, &mut value, 1), ERROR);
                }
            }
        }
        for (i, name) in names.iter().enumerate() {
            let difference = (samples[2][i] - samples[0][i]) / (2.0 * delta);
            let scale = derivatives[i].abs().max(difference.abs()).max(1e-3 * samples[1][i].abs());
            assert!(
                (derivatives[i] - difference).abs() <= 1e-3 * scale + 1e-9,
                "dof {dof}: d({name})/dt = {}, difference {difference}",
                derivatives[i]
            );
        }
    }
}

#[test]
fn model_exchange_answers_as_the_fmi2_interface() {
    let fmu = Instance::model_exchange();
    fmu.initialise(2);
    let (mut nx, mut nz) = (0, 0);
    // SAFETY: live instance, valid out pointers and arrays.
    unsafe {
        assert_eq!(lib().fmi3GetNumberOfContinuousStates(fmu.c, &mut nx), OK);
        assert_eq!(lib().fmi3GetNumberOfEventIndicators(fmu.c, &mut nz), OK);
        assert_eq!((nx, nz), (7, 2));
        assert_eq!(fmu.update(), OK);
        assert_eq!(lib().fmi3EnterContinuousTimeMode(fmu.c), OK);
        let x = [0.3, 12.0, 8e6, 1e6, 1e-4, 0.5, 1.0];
        assert_eq!(lib().fmi3SetTime(fmu.c, 0.5), OK);
        assert_eq!(lib().fmi3SetContinuousStates(fmu.c, x.as_ptr(), 7), OK);
        let mut dx = [0.0; 7];
        assert_eq!(lib().fmi3GetContinuousStateDerivatives(fmu.c, dx.as_mut_ptr(), 7), OK);
        assert_eq!(lib().fmi3GetContinuousStateDerivatives(fmu.c, dx.as_mut_ptr(), 6), ERROR);
        // The FMI 2.0 interface, same states.
        let fmi2 = Slave::exchange("fmi2-me").initialise(&[], &[("dof", 2)], 1e-6);
        let mut info = std::mem::zeroed();
        assert_eq!(fmi2.lib.fmi2NewDiscreteStates(fmi2.c, &mut info), common::OK);
        assert_eq!(fmi2.lib.fmi2EnterContinuousTimeMode(fmi2.c), common::OK);
        assert_eq!(fmi2.lib.fmi2SetTime(fmi2.c, 0.5), common::OK);
        assert_eq!(fmi2.lib.fmi2SetContinuousStates(fmi2.c, x.as_ptr(), 7), common::OK);
        let mut dx2 = [0.0; 7];
        assert_eq!(fmi2.lib.fmi2GetDerivatives(fmi2.c, dx2.as_mut_ptr(), 7), common::OK);
        assert_eq!(dx, dx2);
        let mut z = [0.0; 2];
        assert_eq!(lib().fmi3GetEventIndicators(fmu.c, z.as_mut_ptr(), 2), OK);
        assert_eq!(fmu.floats(&["zone_edge_lower", "zone_edge_upper"]), z.to_vec());
        // A directional derivative equals the Jacobian column of the FMI 2.0 interface.
        let (known, unknown) = (vr("omega1"), vr("der(p1)"));
        let (mut d3, mut d2) = (0.0, 0.0);
        assert_eq!(lib().fmi3GetDirectionalDerivative(fmu.c, &unknown, 1, &known, 1, &1.0, 1, &mut d3, 1), OK);
        assert_eq!(fmi2.lib.fmi2GetDirectionalDerivative(fmi2.c, &unknown, 1, &known, 1, &1.0, &mut d2), common::OK);
        assert!(d3 != 0.0 && d3 == d2);
        assert_eq!(lib().fmi3GetDirectionalDerivative(fmu.c, &unknown, 1, &known, 1, &1.0, 2, &mut d3, 1), ERROR);
        assert!(fmu.last_log().contains("nSeed = 2"));
    }
}

#[test]
fn bad_calls_answer_error_with_a_reason() {
    let fmu = Instance::co_simulation(true, true);
    let null = std::ptr::null_mut();
    // SAFETY: the calls pass NULL or bad values on purpose; the FMU checks them.
    unsafe {
        // A NULL or foreign instance.
        assert_eq!(lib().fmi3ExitInitializationMode(null), ERROR);
        let fmi2 = Slave::new("fmi2-as-fmi3");
        assert_eq!(lib().fmi3ExitInitializationMode(fmi2.c), ERROR);
        // Wrong phase, wrong lengths, unknown and mistyped references, NaN.
        assert_eq!(lib().fmi3EnterStepMode(fmu.c), ERROR);
        assert!(fmu.last_log().contains("fmi3EnterStepMode: illegal call sequence: not allowed in the Instantiated"));
        assert_eq!(lib().fmi3Reset(fmu.c), OK);
        let mut value = 0.0;
        assert_eq!(lib().fmi3GetFloat64(fmu.c, &99_999, 1, &mut value, 1), ERROR);
        assert!(fmu.last_log().contains("fmi3GetFloat64: unknown value reference 99999"));
        assert_eq!(lib().fmi3Reset(fmu.c), OK);
        assert_eq!(lib().fmi3SetFloat64(fmu.c, &vr("V_G"), 1, &1.0, 2), ERROR);
        assert!(fmu.last_log().contains("nValues = 2"));
        assert_eq!(lib().fmi3Reset(fmu.c), OK);
        assert_eq!(lib().fmi3SetFloat64(fmu.c, &99_999, 1, &1.0, 1), ERROR);
        assert!(fmu.last_log().contains("unknown value reference 99999"));
        assert_eq!(lib().fmi3Reset(fmu.c), OK);
        assert_eq!(lib().fmi3SetFloat64(fmu.c, &vr("dof"), 1, &1.0, 1), ERROR);
        assert!(fmu.last_log().contains("is Integer"));
        assert_eq!(lib().fmi3Reset(fmu.c), OK);
        assert_eq!(lib().fmi3SetFloat64(fmu.c, &vr("V_G"), 1, &f64::NAN, 1), ERROR);
        assert_eq!(lib().fmi3Reset(fmu.c), OK);
        assert_eq!(lib().fmi3SetFloat64(fmu.c, &vr("V_G"), 1, std::ptr::null(), 1), ERROR);
        assert!(fmu.last_log().contains("values is NULL"));
        assert_eq!(lib().fmi3Reset(fmu.c), OK);
        assert_eq!(lib().fmi3SetFloat32(fmu.c, &vr("V_G"), 1, &1.0f32, 1), ERROR);
        assert!(fmu.last_log().contains("no Float32 variables"));
        assert_eq!(lib().fmi3Reset(fmu.c), OK);
        assert_eq!(lib().fmi3SetFloat32(fmu.c, std::ptr::null(), 0, std::ptr::null(), 0), OK);
        assert_eq!(lib().fmi3Reset(fmu.c), OK);
        assert_eq!(lib().fmi3EnterConfigurationMode(fmu.c), ERROR);
        assert!(fmu.last_log().contains("not supported"));
        assert_eq!(lib().fmi3Reset(fmu.c), OK);
        fmu.initialise(1);
        assert_eq!(fmu.update(), OK);
        assert_eq!(lib().fmi3EnterStepMode(fmu.c), OK);
        // NULL out pointers of fmi3DoStep and a step from the wrong time.
        let (mut a, mut b, mut c) = (false, false, false);
        assert_eq!(lib().fmi3DoStep(fmu.c, 0.0, 0.1, true, &mut a, &mut b, &mut c, std::ptr::null_mut()), ERROR);
        assert!(fmu.last_log().contains("lastSuccessfulTime is NULL"), "{}", fmu.last_log());
        assert_eq!(lib().fmi3Reset(fmu.c), OK);
        fmu.initialise(1);
        assert_eq!(fmu.update(), OK);
        assert_eq!(lib().fmi3EnterStepMode(fmu.c), OK);
        assert_eq!(fmu.step(0.5, 0.1).0, ERROR);
        assert!(fmu.last_log().contains("currentCommunicationPoint = 0.5"));
    }
}

#[test]
fn states_round_trip_and_fmi2_states_are_refused() {
    let fmu = Instance::co_simulation(false, false);
    fmu.initialise(2);
    assert_eq!(fmu.step(0.0, 1.0).0, OK);
    let mut state: fmi3FMUState = std::ptr::null_mut();
    // SAFETY: live instances, valid out pointers and buffers of the stated sizes.
    unsafe {
        assert_eq!(lib().fmi3GetFMUState(fmu.c, &mut state), OK);
        let mut size = 0;
        assert_eq!(lib().fmi3SerializedFMUStateSize(fmu.c, state, &mut size), OK);
        let mut bytes = vec![0u8; size];
        assert_eq!(lib().fmi3SerializeFMUState(fmu.c, state, bytes.as_mut_ptr(), size), OK);
        let before = fmu.floats(&["p1", "omega1"]);
        assert_eq!(fmu.step(1.0, 1.0).0, OK);
        let later = fmu.floats(&["p1", "omega1"]);
        let mut restored: fmi3FMUState = std::ptr::null_mut();
        assert_eq!(lib().fmi3DeserializeFMUState(fmu.c, bytes.as_ptr(), size, &mut restored), OK);
        assert_eq!(lib().fmi3SetFMUState(fmu.c, restored), OK);
        assert_eq!(fmu.floats(&["p1", "omega1"]), before);
        assert_eq!(fmu.step(1.0, 1.0).0, OK);
        assert_eq!(fmu.floats(&["p1", "omega1"]), later, "a restored state continues exactly");
        assert_eq!(lib().fmi3FreeFMUState(fmu.c, &mut restored), OK);
        assert_eq!(lib().fmi3FreeFMUState(fmu.c, &mut state), OK);
        assert!(state.is_null());
        // A state of the FMI 2.0 interface.
        let mut fmi2 = Slave::initialised("fmi2-state", &[], &[], 1e-6);
        assert_eq!(fmi2.step(0.01), common::OK);
        let fmi2_state = fmi2.get_state();
        let fmi2_bytes = fmi2.serialize(fmi2_state);
        assert_eq!(lib().fmi3SetFMUState(fmu.c, fmi2_state), ERROR);
        assert!(fmu.last_log().contains("the state is of an FMI 2.0 Co-Simulation instance; this instance is FMI 3.0"));
        assert_eq!(lib().fmi3Reset(fmu.c), OK);
        let mut other: fmi3FMUState = std::ptr::null_mut();
        assert_eq!(lib().fmi3DeserializeFMUState(fmu.c, fmi2_bytes.as_ptr(), fmi2_bytes.len(), &mut other), ERROR);
        assert!(other.is_null());
        assert!(fmu.last_log().contains("FMI 2.0 Co-Simulation"), "{}", fmu.last_log());
        let mut truncated: fmi3FMUState = std::ptr::null_mut();
        assert_eq!(lib().fmi3DeserializeFMUState(fmu.c, fmi2_bytes.as_ptr(), 20, &mut truncated), ERROR);
        fmi2.free_state(fmi2_state);
    }
}

/// Random calls with random (also NULL and out-of-range) arguments on both
/// interfaces: every answer is a status, never Fatal, never a crash.
#[test]
fn fuzzed_call_sequences_never_crash_or_go_fatal() {
    let mut random = Random(0x9e37_79b9_7f4a_7c15);
    let reals = [0.0, 1.0, -1.0, 0.5, 1e-3, 3.0, f64::NAN, f64::INFINITY, -1e300, 1e-12];
    let vrs = [vr("valve_command"), vr("x_conv"), vr("V_G"), vr("dof"), vr("passes"), vr("engaged"), 0, 77_777];
    for round in 0..40 {
        let fmu = if round % 3 == 2 {
            Instance::model_exchange()
        } else {
            Instance::co_simulation(round % 2 == 0, round % 4 == 0)
        };
        // Half of the rounds start initialised (co-simulation: in Step Mode).
        if round % 2 == 1 {
            fmu.initialise(1 + (round % 4 == 1) as i32);
        }
        let mut t = 0.0;
        for _ in 0..60 {
            let r = reals[random.below(reals.len() as u64) as usize];
            let v = vrs[random.below(vrs.len() as u64) as usize];
            let n = random.below(3) as usize;
            let mut buffer = [0.0f64; 8];
            let mut ints = [0i32; 8];
            let mut flags = [false; 8];
            // SAFETY: buffers hold at least the lengths passed; NULL where
            // chosen is part of what the FMU must refuse.
            let status = unsafe {
                let l = lib();
                match random.below(16) {
                    0 => l.fmi3EnterInitializationMode(fmu.c, r.is_finite(), r, 0.0, false, 0.0),
                    1 => l.fmi3ExitInitializationMode(fmu.c),
                    2 => l.fmi3EnterEventMode(fmu.c),
                    3 => l.fmi3EnterStepMode(fmu.c),
                    4 => fmu.update(),
                    5 => {
                        let (status, _, early, last) = fmu.step(t, r.abs().min(2.0));
                        if status == OK {
                            t = if early { last } else { t + r.abs().min(2.0) };
                        }
                        status
                    }
                    6 => l.fmi3SetFloat64(fmu.c, &v, 1, &r, 1),
                    7 => l.fmi3GetFloat64(fmu.c, [v, v].as_ptr(), n, buffer.as_mut_ptr(), n),
                    8 => l.fmi3GetInt32(fmu.c, &v, 1, ints.as_mut_ptr(), n),
                    9 => l.fmi3GetBoolean(fmu.c, &v, 1, flags.as_mut_ptr(), 1),
                    10 => l.fmi3SetInt32(fmu.c, &v, 1, &(r as i32), 1),
                    11 => l.fmi3GetOutputDerivatives(fmu.c, &v, 1, &(n as i32), buffer.as_mut_ptr(), 1),
                    12 => l.fmi3SetTime(fmu.c, r),
                    13 => l.fmi3GetContinuousStateDerivatives(fmu.c, buffer.as_mut_ptr(), 7 - n),
                    14 => l.fmi3Terminate(fmu.c),
                    _ => l.fmi3Reset(fmu.c),
                }
            };
            assert!(status != FATAL && status <= ERROR, "status {status}: {:?}", fmu.log().last());
            if status == ERROR && random.below(2) == 0 {
                // SAFETY: live instance.
                assert_eq!(unsafe { lib().fmi3Reset(fmu.c) }, OK, "Reset recovers from Error");
                t = 0.0;
            }
        }
    }
}

/// Serialized FMI 3.0 states with bytes flipped, cut or appended: refused
/// with Error or (if the change hits no checked field) restored, never a crash.
#[test]
fn fuzzed_serialized_states_are_refused_or_restored() {
    let fmu = Instance::co_simulation(true, true);
    fmu.initialise(2);
    assert_eq!(fmu.update(), OK);
    // SAFETY: live instance, valid pointers and buffers of the stated sizes.
    unsafe {
        assert_eq!(lib().fmi3EnterStepMode(fmu.c), OK);
        assert_eq!(fmu.step(0.0, 0.5).0, OK);
        let mut state: fmi3FMUState = std::ptr::null_mut();
        assert_eq!(lib().fmi3GetFMUState(fmu.c, &mut state), OK);
        let mut size = 0;
        assert_eq!(lib().fmi3SerializedFMUStateSize(fmu.c, state, &mut size), OK);
        let mut bytes = vec![0u8; size];
        assert_eq!(lib().fmi3SerializeFMUState(fmu.c, state, bytes.as_mut_ptr(), size), OK);
        assert_eq!(lib().fmi3FreeFMUState(fmu.c, &mut state), OK);
        let mut random = Random(0x2545_f491_4f6c_dd1d);
        let mut refused = 0;
        for _ in 0..300 {
            let mut mutated = bytes.clone();
            match random.below(3) {
                0 => {
                    let i = random.below(size as u64) as usize;
                    mutated[i] ^= 1 << random.below(8);
                }
                1 => mutated.truncate(random.below(size as u64) as usize),
                _ => mutated.extend_from_slice(&[random.below(256) as u8]),
            }
            let mut restored: fmi3FMUState = std::ptr::null_mut();
            let status = lib().fmi3DeserializeFMUState(fmu.c, mutated.as_ptr(), mutated.len(), &mut restored);
            assert!(status == OK || status == ERROR, "status {status}");
            if status == OK {
                assert_eq!(lib().fmi3FreeFMUState(fmu.c, &mut restored), OK);
            } else {
                refused += 1;
                assert!(restored.is_null());
                assert_eq!(lib().fmi3Reset(fmu.c), OK);
            }
        }
        // A checksum covers the bytes: every change is refused.
        assert_eq!(refused, 300);
    }
}

#[test]
fn without_a_logger_both_interfaces_instantiate_and_run_silently() {
    let name = CString::new("no-logger").unwrap();
    let token = CString::new(GUID).unwrap();
    let null: *const c_char = std::ptr::null();
    // SAFETY: valid strings; logMessage NULL, which FMI 3.0 allows; the
    // instances are freed at the end.
    unsafe {
        let cs = lib().fmi3InstantiateCoSimulation(
            name.as_ptr(),
            token.as_ptr(),
            null,
            false,
            true,
            false,
            false,
            std::ptr::null(),
            0,
            std::ptr::null_mut(),
            None,
            None,
        );
        let me = lib().fmi3InstantiateModelExchange(
            name.as_ptr(),
            token.as_ptr(),
            null,
            false,
            true,
            std::ptr::null_mut(),
            None,
        );
        assert!(!cs.is_null() && !me.is_null());
        for c in [cs, me] {
            assert_eq!(lib().fmi3EnterInitializationMode(c, false, 0.0, 0.0, false, 0.0), OK);
            assert_eq!(lib().fmi3ExitInitializationMode(c), OK);
            // A bad call answers as with a logger, only without a message.
            assert_eq!(lib().fmi3SetFloat64(c, &99_999, 1, &1.0, 1), ERROR);
            assert_eq!(lib().fmi3Reset(c), OK);
        }
        let (mut event, mut terminate, mut early, mut last) = (false, false, false, f64::NAN);
        assert_eq!(lib().fmi3EnterInitializationMode(cs, false, 0.0, 0.0, false, 0.0), OK);
        assert_eq!(lib().fmi3ExitInitializationMode(cs), OK);
        assert_eq!(lib().fmi3DoStep(cs, 0.0, 0.5, true, &mut event, &mut terminate, &mut early, &mut last), OK);
        let mut x = f64::NAN;
        assert_eq!(lib().fmi3GetFloat64(cs, &vr("x_conv"), 1, &mut x, 1), OK);
        assert!(x > 0.0, "the conveyor moved: {x}");
        lib().fmi3FreeInstance(cs);
        lib().fmi3FreeInstance(me);
    }
}

#[test]
fn getters_in_the_instantiated_state_give_the_start_values() {
    for fmu in [Instance::co_simulation(false, false), Instance::model_exchange()] {
        // Parameters and inputs: their declared start values.
        for info in shell_conveyor::variables::VARIABLES.iter().filter(|v| v.start.is_some()) {
            let start = info.start.unwrap();
            let value = match info.kind {
                shell_conveyor::variables::Kind::Real => fmu.floats(&[info.name])[0],
                shell_conveyor::variables::Kind::Integer => f64::from(fmu.int(info.name)),
                _ => continue,
            };
            assert_eq!(value, start, "{}", info.name);
        }
        // Calculated values at rest: mu = 1/sin(pi/6) = 2, nothing moves yet.
        let [mu, x_conv, omega1, opening] = fmu.floats(&["mu", "x_conv", "omega1", "valve_opening"])[..] else {
            unreachable!()
        };
        assert!((mu - 2.0).abs() < 1e-15, "{mu}");
        assert_eq!([x_conv, omega1, opening], [0.0, 0.0, 0.0]);
        // The instance goes on as usual.
        fmu.initialise(2);
        assert_eq!(fmu.int("dof"), 2);
    }
}

#[test]
fn model_exchange_holds_a_valve_command_set_in_continuous_time_mode_until_the_event_it_asks_for() {
    let fmu = Instance::model_exchange();
    fmu.initialise(1);
    let (mut enter, mut terminate) = (true, true);
    let mut dx = [f64::NAN; 7];
    // SAFETY: live instance, valid out pointers and arrays of the stated lengths.
    unsafe {
        assert_eq!(fmu.update(), OK);
        assert_eq!(lib().fmi3EnterContinuousTimeMode(fmu.c), OK);
        assert_eq!(lib().fmi3CompletedIntegratorStep(fmu.c, true, &mut enter, &mut terminate), OK);
        assert!(!enter && !terminate, "nothing held, no event asked for");
        assert_eq!(lib().fmi3SetFloat64(fmu.c, &vr("valve_command"), 1, &-1.0, 1), OK);
        assert_eq!(fmu.floats(&["valve_command"]), [-1.0]);
        assert_eq!(lib().fmi3GetContinuousStateDerivatives(fmu.c, dx.as_mut_ptr(), 7), OK);
        assert_eq!(dx[6], 1.0 / 0.04, "held: the spool still opens forwards");
        assert_eq!(lib().fmi3CompletedIntegratorStep(fmu.c, true, &mut enter, &mut terminate), OK);
        assert!(enter, "the step end asks for the event that applies it");
        assert_eq!(lib().fmi3EnterEventMode(fmu.c), OK);
        assert_eq!(fmu.update(), OK);
        assert_eq!(lib().fmi3EnterContinuousTimeMode(fmu.c), OK);
        assert_eq!(lib().fmi3GetContinuousStateDerivatives(fmu.c, dx.as_mut_ptr(), 7), OK);
        assert_eq!(dx[6], -1.0 / 0.04, "applied: the spool now travels backwards");
        assert_eq!(lib().fmi3CompletedIntegratorStep(fmu.c, true, &mut enter, &mut terminate), OK);
        assert!(!enter);
    }
}
