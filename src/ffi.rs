//! The C border: every `fmi2*` function of FMI 2.0 and every `fmi3*`
//! function of FMI 3.0, Co-Simulation and Model Exchange, emitted by the
//! shell for the conveyor's engine (each checks its pointers, catches
//! panics and calls the shell's safe instance).
//!
//! # Safety
//!
//! The exports are `unsafe extern "C"`: the importer must keep the FMI
//! contract, i.e. pass an instance that instantiation returned and that has
//! not been freed, arrays of at least the stated length, and NUL-terminated
//! strings, and not call one instance from two threads at once. What can be
//! checked is checked: NULL pointers, a tag that tells an instance or FMU
//! state of this library from other memory, and every value.
#![allow(clippy::missing_safety_doc)]

fmu_shell::export_fmi2!(crate::engine::Conveyor, model_exchange);

/// The FMI 3.0 exports (a module of their own: each macro brings its imports).
mod fmi3 {
    fmu_shell::export_fmi3!(crate::engine::Conveyor, model_exchange);
}

/// Test builds only (feature `panic-probe`): panics inside the panic
/// boundary, so that a host can check on each platform that the panic is
/// caught (`fmi2Fatal`) and never unwinds into it.
#[cfg(feature = "panic-probe")]
#[no_mangle]
pub unsafe extern "C" fn shellConveyorTestPanic(c: fmi2Component) -> fmi2Status {
    // SAFETY: the shell checks the pointer before it touches it.
    unsafe { shell::with::<crate::engine::Conveyor>(c, Call::Reset, |_| panic!("deliberate panic of the test build")) }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::ffi::CString;

    fn instance() -> fmi2Component {
        let callbacks = fmi2CallbackFunctions {
            logger: Some(fmi_sys::fmi2::logger::callback_logger_handler),
            allocateMemory: None,
            freeMemory: None,
            stepFinished: None,
            componentEnvironment: std::ptr::null_mut(),
        };
        let guid = CString::new(crate::variables::GUID).unwrap();
        // SAFETY: valid strings and callbacks for the call.
        unsafe {
            fmi2Instantiate(
                c"panics".as_ptr(),
                fmi2Type_fmi2CoSimulation,
                guid.as_ptr(),
                std::ptr::null(),
                &callbacks,
                0,
                0,
            )
        }
    }

    #[test]
    fn a_panic_inside_a_call_answers_fatal_and_the_instance_stays_fatal() {
        let c = instance();
        assert!(!c.is_null());
        // SAFETY: a live instance from fmi2Instantiate, freed at the end.
        unsafe {
            let status = shell::with::<crate::engine::Conveyor>(c, Call::DoStep, |_| panic!("deliberate"));
            assert_eq!(status, fmi2Status_fmi2Fatal);
            assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), fmi2Status_fmi2Error);
            assert_eq!(fmi2Reset(c), fmi2Status_fmi2Error);
            fmi2FreeInstance(c);
        }
    }
}
