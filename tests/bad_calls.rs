//! Bad calls from the C side: every case answers a clear status, logs what
//! was wrong, and leaves the process alive.

mod common;

use std::ffi::CString;
use std::ptr::{null, null_mut};

use common::*;
use fmi_sys::fmi2::*;

fn logged(slave: &Slave, words: &[&str]) {
    let line = slave.last_log();
    for word in words {
        assert!(line.contains(word), "log line {line:?} lacks {word:?}");
    }
}

#[test]
fn null_instance_is_refused_by_every_function() {
    let lib = library();
    let vr = 1u32;
    let mut real = 0.0;
    let mut integer = 0;
    let mut state: fmi2FMUstate = null_mut();
    let mut size = 0usize;
    let c = null_mut();
    // SAFETY: NULL instances; the library must refuse them without touching anything.
    let statuses = unsafe {
        [
            lib.fmi2SetDebugLogging(c, 1, 0, null()),
            lib.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0),
            lib.fmi2EnterInitializationMode(c),
            lib.fmi2ExitInitializationMode(c),
            lib.fmi2Terminate(c),
            lib.fmi2Reset(c),
            lib.fmi2GetReal(c, &vr, 1, &mut real),
            lib.fmi2GetInteger(c, &vr, 1, &mut integer),
            lib.fmi2GetBoolean(c, &vr, 1, &mut integer),
            lib.fmi2SetReal(c, &vr, 1, &real),
            lib.fmi2SetInteger(c, &vr, 1, &integer),
            lib.fmi2SetBoolean(c, &vr, 1, &integer),
            lib.fmi2GetFMUstate(c, &mut state),
            lib.fmi2SetFMUstate(c, state),
            lib.fmi2FreeFMUstate(c, &mut state),
            lib.fmi2SerializedFMUstateSize(c, state, &mut size),
            lib.fmi2DoStep(c, 0.0, 1e-3, 0),
            lib.fmi2CancelStep(c),
            lib.fmi2GetRealStatus(c, fmi2StatusKind_fmi2LastSuccessfulTime, &mut real),
            lib.fmi2GetBooleanStatus(c, fmi2StatusKind_fmi2Terminated, &mut integer),
        ]
    };
    assert!(statuses.iter().all(|&s| s == ERROR), "{statuses:?}");
    // SAFETY: freeing NULL is a no-op.
    unsafe { lib.fmi2FreeInstance(c) };
}

#[test]
fn instantiate_refuses_bad_arguments_with_null() {
    let lib = library();
    let name = CString::new("bad-instantiate").unwrap();
    let guid = CString::new(GUID).unwrap();
    let callbacks = callbacks();
    let empty = CString::new("").unwrap();
    let wrong_guid = CString::new("{00000000-0000-0000-0000-000000000000}").unwrap();
    // SAFETY: valid or NULL strings and callback structs that outlive the calls.
    unsafe {
        let instantiate = |name: *const _, kind, guid: *const _, callbacks: *const _| {
            lib.fmi2Instantiate(name, kind, guid, null(), callbacks, 0, 0)
        };
        let co_simulation = fmi2Type_fmi2CoSimulation;
        assert!(instantiate(name.as_ptr(), co_simulation, guid.as_ptr(), null()).is_null());
        assert!(instantiate(null(), co_simulation, guid.as_ptr(), &callbacks).is_null());
        assert!(instantiate(empty.as_ptr(), co_simulation, guid.as_ptr(), &callbacks).is_null());
        assert!(instantiate(name.as_ptr(), co_simulation, null(), &callbacks).is_null());
        assert!(instantiate(name.as_ptr(), co_simulation, wrong_guid.as_ptr(), &callbacks).is_null());
        assert!(instantiate(name.as_ptr(), 7, guid.as_ptr(), &callbacks).is_null());
    }
    let lines = log_of("bad-instantiate");
    assert!(lines.iter().any(|l| l.contains("fmuGUID") && l.contains("00000000")), "{lines:?}");
    assert!(lines.iter().any(|l| l.contains("fmuType = 7 is neither")), "{lines:?}");
    assert!(log_of("ShellConveyor").iter().any(|l| l.contains("instanceName")));
}

#[test]
fn wrong_call_sequences_answer_error_and_name_the_state() {
    let mut slave = Slave::new("sequence");
    assert_eq!(slave.step(1e-3), ERROR);
    logged(&slave, &["fmi2DoStep", "illegal call sequence", "Instantiated"]);
    // After an error only what the standard allows works: not even setup.
    assert_eq!(slave.setup(1e-6), ERROR);
    logged(&slave, &["fmi2SetupExperiment", "Error"]);
    assert!((slave.real("x_step") - 2.0 * 0.09 * std::f64::consts::PI / 3.0).abs() < 1e-12);
    // SAFETY: live instance.
    unsafe {
        assert_eq!(slave.lib.fmi2Reset(slave.c), OK);
        assert_eq!(slave.lib.fmi2ExitInitializationMode(slave.c), ERROR);
        assert_eq!(slave.lib.fmi2Reset(slave.c), OK);
        assert_eq!(slave.lib.fmi2Terminate(slave.c), ERROR);
        assert_eq!(slave.lib.fmi2Reset(slave.c), OK);
    }
    let mut slave = Slave::initialised("sequence2", &[], &[], 1e-6);
    assert_eq!(slave.setup(1e-6), ERROR);
    logged(&slave, &["illegal call sequence", "StepComplete"]);
}

#[test]
fn null_arrays_unknown_and_mistyped_value_references() {
    let cases: [(&str, &[&str]); 7] = [
        ("null-vr", &["vr", "NULL", "2"]),
        ("null-value", &["value", "NULL"]),
        ("null-int", &["value", "NULL"]),
        ("unknown-vr", &["unknown", "9999"]),
        ("mistyped-real", &["dof", "Integer", "not Real"]),
        ("mistyped-int", &["p1", "Real", "not Integer"]),
        ("string", &["no String variables"]),
    ];
    for (name, words) in cases {
        let s = Slave::initialised(name, &[], &[], 1e-6);
        let mut reals = [0.0; 2];
        let mut integer = 0;
        let mut strings = [null(); 1];
        // SAFETY: live instance; the NULL arrays are for the library to refuse.
        let status = unsafe {
            match name {
                "null-vr" => s.lib.fmi2GetReal(s.c, null(), 2, reals.as_mut_ptr()),
                "null-value" => s.lib.fmi2SetReal(s.c, [2u32].as_ptr(), 1, null()),
                "null-int" => s.lib.fmi2GetInteger(s.c, [1u32].as_ptr(), 1, null_mut()),
                "unknown-vr" => s.lib.fmi2GetReal(s.c, [9999u32].as_ptr(), 1, reals.as_mut_ptr()),
                "mistyped-real" => s.lib.fmi2GetReal(s.c, [vr("dof")].as_ptr(), 1, reals.as_mut_ptr()),
                "mistyped-int" => s.lib.fmi2GetInteger(s.c, [vr("p1")].as_ptr(), 1, &mut integer),
                _ => s.lib.fmi2GetString(s.c, [vr("p1")].as_ptr(), 1, strings.as_mut_ptr()),
            }
        };
        assert_eq!(status, ERROR, "{name}");
        logged(&s, words);
    }
}

#[test]
fn setting_what_cannot_be_set_is_an_error_naming_the_variable() {
    let mut slave = Slave::initialised("fixed-after-init", &[], &[], 1e-6);
    assert_eq!(slave.set_real("V_G", 40e-6), ERROR);
    logged(&slave, &["V_G", "fixed parameter", "after initialization"]);
    let mut slave = Slave::new("calculated");
    assert_eq!(slave.set_real("mu", 2.0), ERROR);
    logged(&slave, &["mu", "CalculatedParameter", "cannot be set"]);
    let mut slave = Slave::new("output");
    assert_eq!(slave.set_real("p1", 1e6), ERROR);
    logged(&slave, &["p1", "Output"]);
    let mut slave = Slave::new("dof3");
    assert_eq!(slave.set_integer("dof", 3), ERROR);
    logged(&slave, &["dof = 3", "1 or 2"]);
    for (name, value) in [("V_G", f64::NAN), ("valve_command", f64::INFINITY), ("k_t", f64::NEG_INFINITY)] {
        let mut slave = Slave::new(&format!("non-finite-{name}"));
        assert_eq!(slave.set_real(name, value), ERROR);
        logged(&slave, &[name, &value.to_string(), "not finite"]);
    }
}

#[test]
fn bad_steps_and_tolerances() {
    for (name, current, h, words) in [
        ("h-zero", 0.0, 0.0, &["communicationStepSize = 0"][..]),
        ("h-negative", 0.0, -1e-3, &["communicationStepSize = -0.001"]),
        ("h-nan", 0.0, f64::NAN, &["communicationStepSize = NaN"]),
        ("wrong-time", 0.5, 1e-3, &["currentCommunicationPoint = 0.5", "instance's time 0"]),
    ] {
        let slave = Slave::initialised(name, &[], &[], 1e-6);
        // SAFETY: live instance.
        assert_eq!(unsafe { slave.lib.fmi2DoStep(slave.c, current, h, 0) }, ERROR, "{name}");
        logged(&slave, words);
    }
    for tolerance in [0.0, -1e-6, f64::NAN] {
        let mut slave = Slave::new("bad-tolerance");
        assert_eq!(slave.setup(tolerance), ERROR);
        logged(&slave, &["tolerance"]);
    }
}

#[test]
fn physically_invalid_parameters_are_rejected_at_exit_initialization() {
    type Case<'a> = (&'a str, &'a [(&'a str, f64)], &'a [(&'a str, i32)], &'a str);
    let cases: [Case; 8] = [
        ("slots", &[], &[("n_slots", 2)], "n_slots = 2 must be >= 3"),
        ("rollers", &[], &[("n_rollers", 3)], "engagements would overlap"),
        ("V_G", &[("V_G", 0.0)], &[], "V_G = 0 must be > 0"),
        ("I_M1", &[("I_M1", -1.0)], &[], "I_M1 = -1 must be > 0"),
        ("C1", &[("C1", 0.0)], &[], "C1 = 0 must be > 0"),
        ("valve", &[("R1_open", 3e13)], &[], "R1_open = 30000000000000 must not exceed R1_closed"),
        ("stiffness", &[("k_t", 0.0)], &[("dof", 2)], "k_t = 0 must be > 0"),
        ("inertia2", &[("m_conveyor", 0.0)], &[("dof", 2)], "I_M2"),
    ];
    for (name, reals, integers, reason) in cases {
        let mut slave = Slave::new(name);
        assert_eq!(slave.setup(1e-6), OK);
        // SAFETY: live instance.
        assert_eq!(unsafe { slave.lib.fmi2EnterInitializationMode(slave.c) }, OK);
        for (n, v) in reals {
            assert_eq!(slave.set_real(n, *v), OK);
        }
        for (n, v) in integers {
            assert_eq!(slave.set_integer(n, *v), OK);
        }
        // SAFETY: live instance.
        assert_eq!(unsafe { slave.lib.fmi2ExitInitializationMode(slave.c) }, ERROR, "{name}");
        logged(&slave, &["fmi2ExitInitializationMode", "invalid parameters", reason]);
    }
}

#[test]
fn a_failed_step_reports_its_time_and_a_saved_state_rescues_the_instance() {
    let mut healthy = Slave::initialised("healthy", &[], &[("dof", 2)], 1e-6);
    for _ in 0..100 {
        assert_eq!(healthy.step(1e-2), OK);
    }
    let state = healthy.get_state();
    let bytes = healthy.serialize(state);
    healthy.free_state(state);
    let t_saved = healthy.time;
    // A shaft of stiffness 1e308 N·m/rad overflows the Jacobian; the step
    // must fail cleanly. (At 1e300 the integrator copes: the rigid limit.)
    let mut broken = Slave::initialised("broken", &[("v_eps", 1e-300), ("k_t", 1e308)], &[("dof", 2)], 1e-6);
    let status = broken.step(1.0);
    assert!(status == DISCARD || status == ERROR, "{status}");
    let (mut time, mut terminated) = (f64::NAN, 0);
    // SAFETY: live instance, valid out pointers.
    unsafe {
        assert_eq!(broken.lib.fmi2GetRealStatus(broken.c, fmi2StatusKind_fmi2LastSuccessfulTime, &mut time), OK);
        assert_eq!(broken.lib.fmi2GetBooleanStatus(broken.c, fmi2StatusKind_fmi2Terminated, &mut terminated), OK);
    }
    assert!((0.0..1.0).contains(&time) && terminated == 1, "{time} {terminated}");
    assert!(broken.log().iter().any(|l| l.contains("failed") && l.contains("last successful time")));
    assert_eq!(broken.step(1e-3), ERROR, "no step after a failed one");
    let (status, rescue) = broken.deserialize(&bytes);
    assert_eq!(status, OK);
    assert_eq!(broken.set_state(rescue), OK);
    broken.free_state(rescue);
    broken.time = t_saved;
    for _ in 0..50 {
        assert_eq!(broken.step(1e-2), OK);
        assert_eq!(healthy.step(1e-2), OK);
    }
    assert_eq!(broken.reals(&main_outputs()), healthy.reals(&main_outputs()));
}

#[test]
fn bad_serialized_states_are_refused_and_change_nothing() {
    let mut slave = Slave::initialised("bad-bytes", &[], &[], 1e-6);
    assert_eq!(slave.step(0.5), OK);
    let state = slave.get_state();
    let good = slave.serialize(state);
    slave.free_state(state);
    let before = slave.reals(&main_outputs());
    let mut corrupted = good.clone();
    corrupted[good.len() / 2] ^= 0x40;
    let mut wrong_version = good.clone();
    wrong_version[8] = 99;
    let cases: [(&str, Vec<u8>, &str); 5] = [
        ("empty", vec![], "wrong magic"),
        ("truncated", good[..good.len() - 9].to_vec(), "checksum"),
        ("corrupted", corrupted, "checksum"),
        ("foreign", b"this is not a state at all, just some bytes".to_vec(), "wrong magic"),
        ("version", wrong_version, "format version 99"),
    ];
    for (name, bytes, reason) in cases {
        let probe = Slave::initialised(&format!("bad-bytes-{name}"), &[], &[], 1e-6);
        let (status, state) = probe.deserialize(&bytes);
        assert_eq!(status, ERROR, "{name}");
        assert!(state.is_null());
        logged(&probe, &["fmi2DeSerializeFMUstate", reason]);
        // SAFETY: live instance.
        assert_eq!(unsafe { probe.lib.fmi2Reset(probe.c) }, OK);
    }
    assert_eq!(slave.reals(&main_outputs()), before);
    // A foreign pointer where an FMU state belongs.
    let mut not_a_state = [0u64; 8];
    assert_eq!(slave.set_state(not_a_state.as_mut_ptr().cast()), ERROR);
    logged(&slave, &["not a state of this FMU"]);
}

#[test]
fn logging_uses_a_constant_format_and_categories_switch() {
    let slave = Slave::new("percent%s%n%d");
    let weird = CString::new("%s%n%x").unwrap();
    let pointers = [weird.as_ptr()];
    // SAFETY: live instance, one valid string.
    assert_eq!(unsafe { slave.lib.fmi2SetDebugLogging(slave.c, 1, 1, pointers.as_ptr()) }, WARNING);
    logged(&slave, &["unknown log category \"%s%n%x\""]);
    let mut slave = Slave::initialised("events", &[], &[], 1e-6);
    let events = CString::new("logEvents").unwrap();
    let pointers = [events.as_ptr()];
    // SAFETY: live instance, one valid string.
    assert_eq!(unsafe { slave.lib.fmi2SetDebugLogging(slave.c, 1, 1, pointers.as_ptr()) }, OK);
    for _ in 0..40 {
        assert_eq!(slave.step(0.1), OK);
    }
    let lines = slave.log();
    assert!(lines.iter().any(|l| l.contains("leaves the cross")), "{lines:?}");
    assert!(!lines.iter().any(|l| l.contains("steps accepted")), "statistics stay off");
}

/// A small deterministic generator, so failures reproduce.
#[test]
fn fuzz_deserialization_with_mutated_and_random_bytes() {
    let mut slave = Slave::initialised("fuzz-bytes", &[], &[("dof", 2)], 1e-6);
    assert_eq!(slave.step(1.7), OK);
    let state = slave.get_state();
    let good = slave.serialize(state);
    slave.free_state(state);
    let mut random = Random(0x9e37_79b9_7f4a_7c15);
    for round in 0..3000 {
        let mut bytes = good.clone();
        match round % 3 {
            0 => {
                let i = random.below(bytes.len() as u64) as usize;
                bytes[i] ^= 1 << random.below(8);
            }
            1 => bytes.truncate(random.below(good.len() as u64) as usize),
            _ => bytes = (0..random.below(600)).map(|_| random.next() as u8).collect(),
        }
        let (status, state) = slave.deserialize(&bytes);
        assert!(status == ERROR && state.is_null(), "round {round} was accepted");
        // SAFETY: live instance.
        assert_eq!(unsafe { slave.lib.fmi2Reset(slave.c) }, OK);
    }
}

#[test]
fn fuzz_random_call_sequences_never_crash() {
    let mut random = Random(0x2545_f491_4f6c_dd1d);
    let vrs: Vec<u32> =
        shell_conveyor::variables::VARIABLES.iter().map(|v| v.vr).chain([0, 77, 4000, u32::MAX]).collect();
    let values = [0.0, 1.0, -1.0, 0.5, 1e-3, 1e300, -1e300, f64::NAN, f64::INFINITY, 6.0, 2.0];
    for _ in 0..20 {
        let slave = Slave::new("fuzz-calls");
        let mut states = Vec::new();
        let mut time = 0.0;
        for _ in 0..300 {
            let vr = vrs[random.below(vrs.len() as u64) as usize];
            let value = values[random.below(values.len() as u64) as usize];
            let (lib, c) = (slave.lib, slave.c);
            // SAFETY: valid pointers and a live instance; the library must
            // answer any order of calls and any value.
            let status = unsafe {
                match random.below(12) {
                    0 => lib.fmi2SetupExperiment(c, 1, value, 0.0, 0, 0.0),
                    1 => lib.fmi2EnterInitializationMode(c),
                    2 => lib.fmi2ExitInitializationMode(c),
                    3 => lib.fmi2SetReal(c, &vr, 1, &value),
                    4 => lib.fmi2SetInteger(c, &vr, 1, &(value as i32)),
                    5 => lib.fmi2GetReal(c, &vr, 1, &mut 0.0),
                    6 | 7 => {
                        let h = [1e-3, 0.1, 1.0, -1.0, 0.0][random.below(5) as usize];
                        let status = lib.fmi2DoStep(c, time, h, 0);
                        if status == OK {
                            time += h;
                        }
                        status
                    }
                    8 => {
                        let mut state = null_mut();
                        let status = lib.fmi2GetFMUstate(c, &mut state);
                        if status == OK {
                            states.push(state);
                        }
                        status
                    }
                    9 => match states.last() {
                        Some(&state) => lib.fmi2SetFMUstate(c, state),
                        None => lib.fmi2SetFMUstate(c, null_mut()),
                    },
                    10 => lib.fmi2Terminate(c),
                    _ => {
                        time = 0.0;
                        lib.fmi2Reset(c)
                    }
                }
            };
            assert!([OK, WARNING, DISCARD, ERROR].contains(&status), "status {status}");
            // Keep the master's clock in step with the instance after a restore.
            let mut t = 0.0;
            // SAFETY: live instance, valid out pointer.
            if unsafe { lib.fmi2GetRealStatus(c, fmi2StatusKind_fmi2LastSuccessfulTime, &mut t) } == OK {
                time = t;
            }
        }
        for state in states {
            slave.free_state(state);
        }
    }
}

#[test]
fn bad_values_of_the_inputs_are_refused_by_name() {
    let inputs = ["valve_command", "pG_mean", "Q_G_max", "M_hand", "F_N"];
    for name in inputs {
        for value in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            // Before and after initialization.
            for initialised in [false, true] {
                let label = format!("non-finite-{name}-{initialised}");
                let mut slave =
                    if initialised { Slave::initialised(&label, &[], &[], 1e-6) } else { Slave::new(&label) };
                assert_eq!(slave.set_real(name, value), ERROR, "{label}");
                logged(&slave, &["fmi2SetReal", name, &value.to_string(), "not finite"]);
            }
        }
    }
    for (name, value, words) in [
        ("Q_G_max", -1e-4, &["Q_G_max = -0.0001", "must be >= 0"][..]),
        ("pG_mean", 1e3, &["pG_mean = 1000", "must exceed pG_amp"]),
    ] {
        let mut slave = Slave::initialised(&format!("bad-{name}"), &[], &[], 1e-6);
        assert_eq!(slave.step(0.1), OK);
        assert_eq!(slave.set_real(name, value), ERROR, "{name}");
        logged(&slave, &words.iter().copied().chain([name]).collect::<Vec<_>>());
        assert_eq!(slave.step(0.1), ERROR, "an instance in the Error state does not step");
    }
    // Good values of every input are taken during the run.
    let mut slave = Slave::initialised("good-inputs", &[], &[], 1e-6);
    for (name, value) in [("valve_command", -0.5), ("pG_mean", 3e6), ("Q_G_max", 2e-4), ("M_hand", -5.0), ("F_N", 0.0)]
    {
        assert_eq!(slave.set_real(name, value), OK, "{name}");
        assert_eq!(slave.step(0.05), OK);
        assert_eq!(slave.real(name), value);
    }
}
