//! The FMI shell that every model of the workspace plugs into: what FMI
//! knows about an instance whatever the model (status, interface, standard,
//! the phases of its state machines and the tables of allowed calls, one per
//! standard and interface, checked once on entry), one generic [`Instance`]
//! of FMI 2.0 Co-Simulation and Model Exchange in safe Rust with the FMI
//! 3.0 state machine in front of it ([`Fmi3Instance`]), their C exports
//! ([`fmi2`] and [`fmi3`], emitted by [`export_fmi2!`] and
//! [`export_fmi3!`]), the logging interface and the byte codec of saved
//! states. Nothing here knows a model: an [`Engine`]
//! (an [`ExchangeEngine`] for Model Exchange) plugs in, or a sampled
//! [`Model`] through [`Sampled`].

pub mod border;
#[cfg(feature = "build")]
pub mod build;
pub mod calls;
pub mod codec;
pub mod engine;
pub mod fmi2;
pub mod fmi3;
pub mod fmi3_calls;
pub mod instance;
pub mod logging;
pub mod model;
pub mod variables;

pub use calls::{Call, Phase, Phases};
pub use engine::{Context, Engine, EventInfo, ExchangeEngine, GetError, Refusal, Sampled, StepFailure};
pub use fmi3_calls::Function;
/// The FMI headers' types, for the exports a model crate emits.
pub use fmi_sys;
pub use instance::fmi3::{Fmi3Instance, StepResult};
pub use instance::Instance;
pub use logging::Logger;
pub use model::Model;

/// Status of a call, as FMI knows it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Status {
    Ok,
    Warning,
    Discard,
    Error,
    Fatal,
}

/// The interface an instance was created for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Interface {
    CoSimulation,
    ModelExchange,
}

impl Interface {
    pub fn name(self) -> &'static str {
        match self {
            Interface::CoSimulation => "Co-Simulation",
            Interface::ModelExchange => "Model Exchange",
        }
    }
}

/// The standard an instance was created through.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Standard {
    Fmi2,
    Fmi3,
}

impl Standard {
    pub fn name(self) -> &'static str {
        match self {
            Standard::Fmi2 => "FMI 2.0",
            Standard::Fmi3 => "FMI 3.0",
        }
    }
}

/// Where log messages go: the importer's callback, behind the export layer.
pub trait Log {
    fn log(&self, status: Status, category: &str, message: &str);
}

/// What a call failed with: its status and, already logged, nothing more.
pub type CallResult<T> = Result<T, Status>;
