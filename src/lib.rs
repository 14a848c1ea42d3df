//! FMI 2.0 and FMI 3.0 FMU (Co-Simulation and Model Exchange) of the
//! hydraulic drive of a shell conveyor with a Maltese cross (Geneva drive).
//!
//! The FMI side is the workspace's shell (`fmu_shell`): its generic
//! instance checks every call against the state machine of its standard and
//! interface, the variables, settability and lengths, logs, and keeps saved
//! states; its exports check pointers and catch panics. Here, from the C
//! border inwards: [`ffi`] (the only module with `unsafe`: the shell's
//! `export_fmi2!` and `export_fmi3!`), [`engine`] (the conveyor as the shell's engine: variables,
//! inputs, initialization, the step, the Model Exchange view), [`state`]
//! (its saved-state body), [`simulation`] (runs the model with the
//! integrator, events; what Co-Simulation uses), [`hybrid`] (the model as a
//! hybrid ODE; what Model Exchange uses), [`solver`] (Rodas4P2, Tsitouras
//! 5(4)) and [`model`] (the physics). The physics and the solver know
//! nothing about FMI.

#![deny(unsafe_code)]

/// The saved-state byte format, from the shell.
pub use fmu_shell::codec;
pub mod engine;
#[allow(unsafe_code)]
pub mod ffi;
pub mod hybrid;
pub mod model;
pub mod simulation;
pub mod solver;
pub mod state;
pub mod variables;
