//! The `fmi2*` exports of the controller, all from the shell: each checks
//! its pointers, catches panics and calls the shell's safe instance.
#![allow(clippy::missing_safety_doc)]

fmu_shell::export_fmi2_co_simulation!(crate::ValveController);
