//! FMI 2.0 and FMI 3.0 FMU (Co-Simulation and Model Exchange) of the
//! hydraulic drive of a shell conveyor with a Maltese cross (Geneva drive).
//!
//! Layers, from the C border inwards: [`ffi`] (the only module with
//! `unsafe`: every `fmi2*` and `fmi3*` export, pointer checks, panic
//! boundary), [`fmi3`] (the FMI 3.0 state machine in front of the shared
//! instance), [`instance`] (the FMI 2.0 state machines, getters and setters,
//! doStep, the Model Exchange calls, logging), [`state`] (serialized states),
//! [`simulation`] (runs the model with the integrator, events; what
//! Co-Simulation uses), [`hybrid`] (the model as a hybrid ODE; what Model
//! Exchange uses), [`solver`] (Rodas4P2, Tsitouras 5(4)) and [`model`] (the physics).
//! The physics and the solver know nothing about FMI.

#![deny(unsafe_code)]

/// The saved-state byte format, from the shell.
pub use fmu_shell::codec;
#[allow(unsafe_code)]
pub mod ffi;
pub mod fmi3;
pub mod hybrid;
pub mod instance;
pub mod model;
pub mod simulation;
pub mod solver;
pub mod state;
pub mod variables;
