//! The built library through its C API: full lifecycles of both models,
//! saved and serialized states, many instances and threads.

mod common;

use common::*;

const FULL_DIRTY: [(&str, f64); 3] = [("m_conveyor", 591.0), ("F_N", 5886.0), ("f", 4250.0 / 5886.0)];

#[test]
fn every_fmi2_function_of_both_interfaces_is_exported() {
    let lib = library();
    let found = [
        lib.fmi2GetTypesPlatform.is_ok(),
        lib.fmi2GetVersion.is_ok(),
        lib.fmi2SetDebugLogging.is_ok(),
        lib.fmi2Instantiate.is_ok(),
        lib.fmi2FreeInstance.is_ok(),
        lib.fmi2SetupExperiment.is_ok(),
        lib.fmi2EnterInitializationMode.is_ok(),
        lib.fmi2ExitInitializationMode.is_ok(),
        lib.fmi2Terminate.is_ok(),
        lib.fmi2Reset.is_ok(),
        lib.fmi2GetReal.is_ok(),
        lib.fmi2GetInteger.is_ok(),
        lib.fmi2GetBoolean.is_ok(),
        lib.fmi2GetString.is_ok(),
        lib.fmi2SetReal.is_ok(),
        lib.fmi2SetInteger.is_ok(),
        lib.fmi2SetBoolean.is_ok(),
        lib.fmi2SetString.is_ok(),
        lib.fmi2GetFMUstate.is_ok(),
        lib.fmi2SetFMUstate.is_ok(),
        lib.fmi2FreeFMUstate.is_ok(),
        lib.fmi2SerializedFMUstateSize.is_ok(),
        lib.fmi2SerializeFMUstate.is_ok(),
        lib.fmi2DeSerializeFMUstate.is_ok(),
        lib.fmi2GetDirectionalDerivative.is_ok(),
        lib.fmi2SetRealInputDerivatives.is_ok(),
        lib.fmi2GetRealOutputDerivatives.is_ok(),
        lib.fmi2DoStep.is_ok(),
        lib.fmi2CancelStep.is_ok(),
        lib.fmi2GetStatus.is_ok(),
        lib.fmi2GetRealStatus.is_ok(),
        lib.fmi2GetIntegerStatus.is_ok(),
        lib.fmi2GetBooleanStatus.is_ok(),
        lib.fmi2GetStringStatus.is_ok(),
        lib.fmi2EnterEventMode.is_ok(),
        lib.fmi2NewDiscreteStates.is_ok(),
        lib.fmi2EnterContinuousTimeMode.is_ok(),
        lib.fmi2CompletedIntegratorStep.is_ok(),
        lib.fmi2SetTime.is_ok(),
        lib.fmi2SetContinuousStates.is_ok(),
        lib.fmi2GetDerivatives.is_ok(),
        lib.fmi2GetEventIndicators.is_ok(),
        lib.fmi2GetContinuousStates.is_ok(),
        lib.fmi2GetNominalsOfContinuousStates.is_ok(),
    ];
    assert!(found.iter().all(|&f| f), "{found:?}");
    // SAFETY: functions without arguments returning static strings.
    unsafe {
        assert_eq!(c_str(lib.fmi2GetVersion()), "2.0");
        assert_eq!(c_str(lib.fmi2GetTypesPlatform()), "default");
    }
}

#[test]
fn full_lifecycle_of_both_models() {
    for dof in [1, 2] {
        let name = format!("lifecycle{dof}");
        let mut slave = Slave::initialised(&name, &FULL_DIRTY, &[("dof", dof)], 1e-6);
        let x_step = slave.real("x_step");
        assert!((x_step - 2.0 * 0.09 * 2.0 * std::f64::consts::PI / 6.0).abs() < 1e-12);
        let mut max_p1: f64 = 0.0;
        for _ in 0..2000 {
            assert_eq!(slave.step(1e-3), OK);
            max_p1 = max_p1.max(slave.real("p1"));
        }
        // Save at 2 s, run on, restore, run on again: bit-identical.
        let saved = slave.get_state();
        let t_saved = slave.time;
        let bytes = slave.serialize(saved);
        let outputs = main_outputs();
        let mut first = Vec::new();
        for _ in 0..2000 {
            assert_eq!(slave.step(1e-3), OK);
            first.push(slave.reals(&outputs));
            max_p1 = max_p1.max(slave.real("p1"));
        }
        assert!((slave.real("x_conv") - x_step).abs() < 1e-9 && slave.integer("passes") == 1);
        assert!((max_p1 / 1e6 - 2.6693).abs() < 1e-3, "max p1 {max_p1}");
        assert_eq!(slave.set_state(saved), OK);
        slave.time = t_saved;
        for expected in &first {
            assert_eq!(slave.step(1e-3), OK);
            assert_eq!(&slave.reals(&outputs), expected);
        }
        slave.free_state(saved);
        // The serialized state continues bit-identically in a fresh instance.
        let mut fresh = Slave::initialised(&format!("{name}-fresh"), &[], &[], 1e-6);
        let (status, state) = fresh.deserialize(&bytes);
        assert_eq!(status, OK);
        assert_eq!(fresh.set_state(state), OK);
        fresh.free_state(state);
        fresh.time = t_saved;
        assert_eq!(fresh.integer("dof"), dof, "the state carries the model variant");
        for expected in &first {
            assert_eq!(fresh.step(1e-3), OK);
            assert_eq!(&fresh.reals(&outputs), expected);
        }
        // SAFETY: live instances.
        unsafe {
            assert_eq!(slave.lib.fmi2Terminate(slave.c), OK);
            assert_eq!(slave.lib.fmi2Reset(slave.c), OK);
        }
    }
}

#[test]
fn variable_communication_steps_and_input_changes() {
    let mut slave = Slave::initialised("variable-steps", &[], &[], 1e-6);
    let mut h = 1e-4;
    while slave.time < 1.0 {
        assert_eq!(slave.step(h), OK);
        h = if h < 5e-3 { h * 1.7 } else { 1e-4 };
    }
    let omega_open = slave.real("omega1");
    assert_eq!(slave.set_real("valve_command", 0.5), OK);
    for _ in 0..200 {
        assert_eq!(slave.step(1e-3), OK);
    }
    assert!((slave.real("valve_opening") - 0.5).abs() < 1e-12);
    assert!(slave.real("omega1") < omega_open, "a half-open valve slows the motor");
    // Out of range: clamped, warned once, not silent.
    assert_eq!(slave.set_real("valve_command", 1.5), WARNING);
    assert_eq!(slave.set_real("valve_command", -3.0), WARNING);
    assert_eq!(slave.real("valve_command"), -1.0);
    let warnings = slave.log().iter().filter(|m| m.contains("clamped")).count();
    assert_eq!(warnings, 1);
}

fn run_to_end(name: &str, dof: i32) -> Vec<f64> {
    let mut slave = Slave::initialised(name, &FULL_DIRTY, &[("dof", dof)], 1e-6);
    for _ in 0..400 {
        assert_eq!(slave.step(1e-2), OK);
    }
    slave.reals(&main_outputs())
}

#[test]
fn hundred_instances_and_threads_give_the_same_results_as_one() {
    let reference = run_to_end("alone", 2);
    let mut slaves: Vec<Slave> =
        (0..100).map(|i| Slave::initialised(&format!("many{i}"), &FULL_DIRTY, &[("dof", 2)], 1e-6)).collect();
    for _ in 0..400 {
        for slave in slaves.iter_mut() {
            assert_eq!(slave.step(1e-2), OK);
        }
    }
    for slave in &slaves {
        assert_eq!(slave.reals(&main_outputs()), reference);
    }
    let threads: Vec<_> = (0..4).map(|i| std::thread::spawn(move || run_to_end(&format!("thread{i}"), 2))).collect();
    for thread in threads {
        assert_eq!(thread.join().unwrap(), reference);
    }
}

/// doStep takes an out-of-line path when events or solver statistics are
/// logged: it must reach the same states, bit for bit, and log on the way.
#[test]
fn logging_does_not_change_the_results() {
    for dof in [1, 2] {
        let mut quiet = Slave::initialised(&format!("quiet{dof}"), &FULL_DIRTY, &[("dof", dof)], 1e-6);
        let mut logged = Slave::initialised(&format!("logged{dof}"), &FULL_DIRTY, &[("dof", dof)], 1e-6);
        let categories = [c"logEvents".as_ptr(), c"logSolverStatistics".as_ptr()];
        // SAFETY: live instance, two valid strings.
        assert_eq!(unsafe { logged.lib.fmi2SetDebugLogging(logged.c, 1, 2, categories.as_ptr()) }, OK);
        // Communication steps inside and across the integrator's steps.
        for k in 0..4000 {
            let h = if k % 7 == 0 { 3e-3 } else { 7e-4 };
            assert_eq!(quiet.step(h), OK);
            assert_eq!(logged.step(h), OK);
            if k % 50 == 0 {
                assert_eq!(
                    quiet.reals(&main_outputs()),
                    logged.reals(&main_outputs()),
                    "dof {dof}, t = {}",
                    quiet.time
                );
            }
        }
        assert_eq!(quiet.reals(&main_outputs()), logged.reals(&main_outputs()), "dof {dof} at the end");
        assert_eq!(quiet.integer("passes"), logged.integer("passes"));
        let lines = logged.log();
        assert!(lines.iter().any(|l| l.contains("leaves the cross")), "dof {dof}: {lines:?}");
        assert!(lines.iter().any(|l| l.contains("steps accepted")), "dof {dof}: no statistics");
        assert!(quiet.log().is_empty(), "dof {dof}: the quiet instance logged {:?}", quiet.log());
    }
}

fn resident_kib() -> usize {
    let status = std::fs::read_to_string("/proc/self/status").unwrap();
    let line = status.lines().find(|l| l.starts_with("VmRSS:")).unwrap();
    line.split_whitespace().nth(1).unwrap().parse().unwrap()
}

/// A saved state carries the inputs: restoring it brings back the inputs
/// in force then, and the run continues as if never left.
#[test]
fn saved_states_carry_the_inputs() {
    // The source's pressure set before initialization enters the 2-DOF
    // model's error scaling: the restored plant must have it too.
    let mut slave = Slave::initialised("inputs-state", &[("pG_mean", 3.5e6)], &[("dof", 2)], 1e-6);
    assert_eq!(slave.set_real("Q_G_max", 3e-4), OK);
    assert_eq!(slave.set_real("M_hand", 10.0), OK);
    assert_eq!(slave.step(0.5), OK);
    let state = slave.get_state();
    let bytes = slave.serialize(state);
    let t_saved = slave.time;
    let mut reference = Vec::new();
    for _ in 0..20 {
        assert_eq!(slave.step(0.05), OK);
        reference.push(slave.reals(&main_outputs()));
    }
    assert_eq!(slave.set_real("Q_G_max", 1.0), OK);
    assert_eq!(slave.set_real("valve_command", -1.0), OK);
    for restored in [state, slave.deserialize(&bytes).1] {
        assert_eq!(slave.set_state(restored), OK);
        slave.time = t_saved;
        assert_eq!((slave.real("Q_G_max"), slave.real("M_hand"), slave.real("valve_command")), (3e-4, 10.0, 1.0));
        for expected in &reference {
            assert_eq!(slave.step(0.05), OK);
            assert_eq!(&slave.reals(&main_outputs()), expected);
        }
        assert!(slave.real("Q_G") <= 3e-4);
        slave.free_state(restored);
    }
}

#[test]
fn ten_thousand_instance_cycles_do_not_grow_memory() {
    let cycle = |i: usize| {
        let mut slave = Slave::initialised(&format!("cycle{}", i % 7), &[], &[("dof", 1 + (i % 2) as i32)], 1e-6);
        assert_eq!(slave.step(1e-2), OK);
        let state = slave.get_state();
        let bytes = slave.serialize(state);
        let (_, copy) = slave.deserialize(&bytes);
        slave.free_state(copy);
        slave.free_state(state);
    };
    for i in 0..1000 {
        cycle(i);
    }
    let before = resident_kib();
    for i in 0..10_000 {
        cycle(i);
    }
    let grown = resident_kib().saturating_sub(before);
    assert!(grown < 2048, "resident memory grew by {grown} KiB");
}

/// Serialized in this process, restored in a fresh process: the child
/// (this test binary, run for the ignored test below) continues from the
/// bytes and writes its outputs; they must equal this process's.
#[test]
fn a_serialized_state_continues_bit_identically_in_another_process() {
    let mut slave = Slave::initialised("parent", &FULL_DIRTY, &[("dof", 2)], 1e-6);
    for _ in 0..150 {
        assert_eq!(slave.step(1e-2), OK);
    }
    let state = slave.get_state();
    let bytes = slave.serialize(state);
    slave.free_state(state);
    let t_saved = slave.time;
    let dir = std::env::temp_dir().join(format!("shell-conveyor-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let state_file = dir.join("state.bin");
    let out_file = dir.join("outputs.txt");
    std::fs::write(&state_file, &bytes).unwrap();
    let status = std::process::Command::new(std::env::current_exe().unwrap())
        .args(["--ignored", "--exact", "restore_in_child", "--test-threads", "1"])
        .env("SHELL_CONVEYOR_STATE", &state_file)
        .env("SHELL_CONVEYOR_OUT", &out_file)
        .env("SHELL_CONVEYOR_TIME", t_saved.to_bits().to_string())
        .status()
        .unwrap();
    assert!(status.success());
    let mut mine = Vec::new();
    for _ in 0..100 {
        assert_eq!(slave.step(1e-2), OK);
        mine.extend(slave.reals(&main_outputs()).iter().map(|v| v.to_bits()));
    }
    let theirs: Vec<u64> =
        std::fs::read_to_string(&out_file).unwrap().split_whitespace().map(|s| s.parse().unwrap()).collect();
    assert_eq!(theirs, mine);
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
#[ignore = "run by a_serialized_state_continues_bit_identically_in_another_process"]
fn restore_in_child() {
    let bytes = std::fs::read(std::env::var("SHELL_CONVEYOR_STATE").unwrap()).unwrap();
    let mut slave = Slave::initialised("child", &[], &[], 1e-6);
    let (status, state) = slave.deserialize(&bytes);
    assert_eq!(status, OK);
    assert_eq!(slave.set_state(state), OK);
    slave.free_state(state);
    slave.time = f64::from_bits(std::env::var("SHELL_CONVEYOR_TIME").unwrap().parse().unwrap());
    let mut bits = Vec::new();
    for _ in 0..100 {
        assert_eq!(slave.step(1e-2), OK);
        bits.extend(slave.reals(&main_outputs()).iter().map(|v| v.to_bits().to_string()));
    }
    std::fs::write(std::env::var("SHELL_CONVEYOR_OUT").unwrap(), bits.join(" ")).unwrap();
}
