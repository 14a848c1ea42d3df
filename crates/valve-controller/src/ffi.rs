//! The `fmi2*` and `fmi3*` exports of the controller, all from the shell:
//! each checks its pointers, catches panics and calls the shell's safe
//! instance.
#![allow(clippy::missing_safety_doc)]

fmu_shell::export_fmi2_co_simulation!(crate::ValveController);

/// The FMI 3.0 exports (a module of their own: each macro brings its imports).
mod fmi3 {
    fmu_shell::export_fmi3!(fmu_shell::Sampled<crate::ValveController>);
}
