//! Calls that importers really make, through the FMI 2.0 C API: a status
//! kind the FMU cannot give, no logger, the standard log categories and
//! unknown ones, inputs set together and a normal force that goes negative.

mod common;

use std::ffi::CString;

use common::*;
use fmi_sys::fmi2::*;

fn set_debug_logging(slave: &Slave, on: bool, categories: &[&str]) -> fmi2Status {
    let names: Vec<CString> = categories.iter().map(|c| CString::new(*c).unwrap()).collect();
    let pointers: Vec<*const std::ffi::c_char> = names.iter().map(|c| c.as_ptr()).collect();
    // SAFETY: live instance, valid strings that outlive the call.
    unsafe { slave.lib.fmi2SetDebugLogging(slave.c, i32::from(on), pointers.len(), pointers.as_ptr()) }
}

#[test]
fn a_status_kind_the_fmu_cannot_give_is_a_discard_and_the_run_goes_on() {
    let mut slave = Slave::initialised("status-kind", &[], &[], 1e-6);
    assert_eq!(slave.step(0.1), OK);
    let mut status = fmi2Status_fmi2OK;
    let mut integer = 0;
    // SAFETY: live instance, valid out pointers.
    unsafe {
        assert_eq!(slave.lib.fmi2GetStatus(slave.c, fmi2StatusKind_fmi2DoStepStatus, &mut status), DISCARD);
        assert!(slave.last_log().contains("fmi2GetStatus: status kind fmi2DoStepStatus is not provided"));
        assert_eq!(slave.lib.fmi2GetIntegerStatus(slave.c, fmi2StatusKind_fmi2PendingStatus, &mut integer), DISCARD);
    }
    assert_eq!(slave.step(0.1), OK, "a Discard leaves the instance stepping");
    let mut time = f64::NAN;
    // SAFETY: live instance, valid out pointer.
    let status = unsafe { slave.lib.fmi2GetRealStatus(slave.c, fmi2StatusKind_fmi2LastSuccessfulTime, &mut time) };
    assert_eq!((status, time), (OK, 0.2));
}

#[test]
fn without_a_logger_the_instance_works_and_refuses_bad_calls_all_the_same() {
    let lib = library();
    let name = CString::new("no-logger").unwrap();
    let guid = CString::new(GUID).unwrap();
    let callbacks = fmi2CallbackFunctions { logger: None, ..callbacks() };
    for kind in [fmi2Type_fmi2CoSimulation, fmi2Type_fmi2ModelExchange] {
        // SAFETY: valid strings; the callbacks outlive the instance, freed at the end.
        unsafe {
            let c = lib.fmi2Instantiate(name.as_ptr(), kind, guid.as_ptr(), std::ptr::null(), &callbacks, 0, 1);
            assert!(!c.is_null());
            assert_eq!(lib.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), OK);
            assert_eq!(lib.fmi2EnterInitializationMode(c), OK);
            assert_eq!(lib.fmi2ExitInitializationMode(c), OK);
            if kind == fmi2Type_fmi2CoSimulation {
                assert_eq!(lib.fmi2DoStep(c, 0.0, 0.5, 1), OK);
                let mut x = f64::NAN;
                assert_eq!(lib.fmi2GetReal(c, &vr("x_conv"), 1, &mut x), OK);
                assert!(x > 0.0, "the conveyor moved: {x}");
            }
            assert_eq!(lib.fmi2SetReal(c, &99_999, 1, &1.0), ERROR, "refused without a message");
            lib.fmi2FreeInstance(c);
        }
    }
}

#[test]
fn the_standard_log_categories_are_declared_and_switch() {
    let xml =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/modelDescription/modelDescription.xml")).unwrap();
    for category in ["logStatusWarning", "logStatusDiscard", "logStatusError", "logStatusFatal", "logAll"] {
        assert!(xml.contains(&format!("<Category name=\"{category}\"")), "{category} is not declared");
    }
    // logAll turns on every category: the solver statistics appear.
    let slave = Slave::new("log-all");
    assert_eq!(set_debug_logging(&slave, true, &["logAll"]), OK);
    let mut slave = slave.initialise(&[], &[], 1e-6);
    assert_eq!(slave.step(0.1), OK);
    assert!(slave.log().iter().any(|l| l.contains("steps accepted")), "{:?}", slave.log());
    // Standard categories a tool sends are accepted.
    let slave = Slave::new("log-standard");
    assert_eq!(set_debug_logging(&slave, true, &["logStatusDiscard", "logStatusFatal", "logStatusError"]), OK);
    // An unknown one is a warning naming it; the instance goes on.
    let slave = Slave::new("log-unknown");
    assert_eq!(set_debug_logging(&slave, true, &["logEvents", "logDynamicStateSelection"]), WARNING);
    assert!(slave.last_log().contains("unknown log category \"logDynamicStateSelection\" is ignored"));
    let mut slave = slave.initialise(&[], &[], 1e-6);
    assert_eq!(slave.step(4.0), OK);
    assert!(slave.log().iter().any(|l| l.contains("leaves the cross")), "logEvents is on");
    assert!(!slave.log().iter().any(|l| l.contains("steps accepted")), "statistics stay off");
}

#[test]
fn parameters_and_inputs_set_together_are_checked_together_at_exit_initialization() {
    let (pg_mean, pg_amp) = (3e3, 1e3);
    for set_in_initialization in [false, true] {
        let mut slave = Slave::new(&format!("together-{set_in_initialization}"));
        assert_eq!(slave.setup(1e-6), OK);
        if set_in_initialization {
            // SAFETY: live instance.
            assert_eq!(unsafe { slave.lib.fmi2EnterInitializationMode(slave.c) }, OK);
        }
        let vrs = [vr("pG_mean"), vr("pG_amp")];
        // pG_mean = 3e3 is below the old pG_amp (5e3), above the new one.
        // SAFETY: live instance, arrays of two.
        assert_eq!(unsafe { slave.lib.fmi2SetReal(slave.c, vrs.as_ptr(), 2, [pg_mean, pg_amp].as_ptr()) }, OK);
        // SAFETY: live instance.
        unsafe {
            if !set_in_initialization {
                assert_eq!(slave.lib.fmi2EnterInitializationMode(slave.c), OK);
            }
            assert_eq!(slave.lib.fmi2ExitInitializationMode(slave.c), OK);
        }
        // The supply pressure is the set mean plus the ripple.
        assert_eq!(slave.real("pG"), pg_mean);
        assert_eq!(slave.step(0.01), OK);
        let omega = slave.real("pG_omega");
        let expected = pg_mean + pg_amp * (omega * 0.01).sin();
        assert!((slave.real("pG") - expected).abs() < 1e-9, "{} vs {expected}", slave.real("pG"));
    }
    // What still contradicts at exitInitializationMode is refused there, by name.
    let mut slave = Slave::new("together-bad");
    assert_eq!(slave.setup(1e-6), OK);
    assert_eq!(slave.set_real("pG_mean", 4e3), OK);
    // SAFETY: live instance.
    unsafe {
        assert_eq!(slave.lib.fmi2EnterInitializationMode(slave.c), OK);
        assert_eq!(slave.lib.fmi2ExitInitializationMode(slave.c), ERROR);
    }
    assert!(slave.last_log().contains("pG_mean = 4000 must exceed pG_amp = 5000"), "{}", slave.last_log());
}

#[test]
fn a_negative_normal_force_during_the_run_is_clamped_to_zero_with_a_warning() {
    let mut clamped = Slave::initialised("normal-force-negative", &[], &[], 1e-6);
    let mut zero = Slave::initialised("normal-force-zero", &[], &[], 1e-6);
    for slave in [&mut clamped, &mut zero] {
        assert_eq!(slave.step(0.5), OK);
    }
    assert_eq!(clamped.set_real("F_N", -300.0), WARNING);
    assert!(clamped.last_log().contains("F_N = -300 is negative and is clamped to 0"), "{}", clamped.last_log());
    assert_eq!(zero.set_real("F_N", 0.0), OK);
    assert_eq!(clamped.real("F_N"), 0.0);
    assert_eq!(clamped.real("F_f"), 0.0, "no friction without a normal force");
    for slave in [&mut clamped, &mut zero] {
        assert_eq!(slave.step(1.0), OK);
    }
    assert_eq!(clamped.reals(&main_outputs()), zero.reals(&main_outputs()), "clamped is F_N = 0, bit for bit");
    // Set again, no second message; a valid value afterwards is taken as is.
    let lines = clamped.log().len();
    assert_eq!(clamped.set_real("F_N", -1.0), WARNING);
    assert_eq!(clamped.log().len(), lines, "said once per instance");
    assert_eq!(clamped.set_real("F_N", 2000.0), OK);
    assert_eq!(clamped.real("F_f"), 2000.0 * clamped.real("f"));
}
