//! The FMI 2.0 state machines of both interfaces as tables: which call is
//! allowed in which phase (FMI 2.0 §3.2.3 and §4.2.4, as in the Reference
//! FMUs). An instance answers every call against them on entry.

use crate::{Interface, Standard};

/// The phases of the FMI 2.0 state machines: Co-Simulation steps between
/// StepComplete and StepFailed, Model Exchange between EventMode and
/// ContinuousTimeMode.
/// The numbers are fixed: saved states store them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    Instantiated = 0,
    InitializationMode = 1,
    StepComplete = 2,
    StepFailed = 3,
    Terminated = 4,
    Error = 5,
    Fatal = 6,
    EventMode = 7,
    ContinuousTimeMode = 8,
}

/// What a call in the Fatal state is told.
pub const FATAL_STATE: &str = "the instance is in the Fatal state";

/// A set of phases, one bit each.
pub type Phases = u16;

impl Phase {
    /// The phase a saved state stored as `code`: any but Fatal (a state is
    /// never saved from it).
    pub fn saved(code: i64) -> Result<Phase, String> {
        Ok(match code {
            0 => Phase::Instantiated,
            1 => Phase::InitializationMode,
            2 => Phase::StepComplete,
            3 => Phase::StepFailed,
            4 => Phase::Terminated,
            5 => Phase::Error,
            7 => Phase::EventMode,
            8 => Phase::ContinuousTimeMode,
            _ => return Err(format!("unknown instance phase {code}")),
        })
    }

    pub const fn bit(self) -> Phases {
        1 << self as Phases
    }
}

pub const INSTANTIATED: Phases = Phase::Instantiated.bit();
pub const INITIALIZATION: Phases = Phase::InitializationMode.bit();
pub const STEP_COMPLETE: Phases = Phase::StepComplete.bit();
pub const STEP_FAILED: Phases = Phase::StepFailed.bit();
pub const TERMINATED: Phases = Phase::Terminated.bit();
pub const ERROR: Phases = Phase::Error.bit();
pub const EVENT: Phases = Phase::EventMode.bit();
pub const CONTINUOUS: Phases = Phase::ContinuousTimeMode.bit();
/// Every phase but Fatal.
pub const ALIVE: Phases =
    INSTANTIATED | INITIALIZATION | STEP_COMPLETE | STEP_FAILED | TERMINATED | ERROR | EVENT | CONTINUOUS;
const READABLE: Phases = INITIALIZATION | STEP_COMPLETE | STEP_FAILED | TERMINATED | ERROR;
const STATUS_QUERY: Phases = STEP_COMPLETE | STEP_FAILED | TERMINATED;
/// Model Exchange: where values can be read.
const ME_READABLE: Phases = INITIALIZATION | EVENT | CONTINUOUS | TERMINATED | ERROR;

/// The FMI functions an instance answers, with the phases each is allowed in
/// (the table of FMI 2.0 §4.2.4, as in the Reference FMUs).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Call {
    SetDebugLogging,
    SetupExperiment,
    EnterInitializationMode,
    ExitInitializationMode,
    Terminate,
    Reset,
    GetReal,
    GetInteger,
    GetBoolean,
    GetString,
    SetReal,
    SetInteger,
    SetBoolean,
    SetString,
    GetFmuState,
    SetFmuState,
    FreeFmuState,
    SerializedFmuStateSize,
    SerializeFmuState,
    DeSerializeFmuState,
    GetDirectionalDerivative,
    SetRealInputDerivatives,
    GetRealOutputDerivatives,
    DoStep,
    CancelStep,
    GetStatus,
    EnterEventMode,
    NewDiscreteStates,
    EnterContinuousTimeMode,
    CompletedIntegratorStep,
    SetTime,
    SetContinuousStates,
    GetDerivatives,
    GetEventIndicators,
    GetContinuousStates,
    GetNominalsOfContinuousStates,
}

impl Call {
    pub fn name(self) -> &'static str {
        match self {
            Call::SetDebugLogging => "fmi2SetDebugLogging",
            Call::SetupExperiment => "fmi2SetupExperiment",
            Call::EnterInitializationMode => "fmi2EnterInitializationMode",
            Call::ExitInitializationMode => "fmi2ExitInitializationMode",
            Call::Terminate => "fmi2Terminate",
            Call::Reset => "fmi2Reset",
            Call::GetReal => "fmi2GetReal",
            Call::GetInteger => "fmi2GetInteger",
            Call::GetBoolean => "fmi2GetBoolean",
            Call::GetString => "fmi2GetString",
            Call::SetReal => "fmi2SetReal",
            Call::SetInteger => "fmi2SetInteger",
            Call::SetBoolean => "fmi2SetBoolean",
            Call::SetString => "fmi2SetString",
            Call::GetFmuState => "fmi2GetFMUstate",
            Call::SetFmuState => "fmi2SetFMUstate",
            Call::FreeFmuState => "fmi2FreeFMUstate",
            Call::SerializedFmuStateSize => "fmi2SerializedFMUstateSize",
            Call::SerializeFmuState => "fmi2SerializeFMUstate",
            Call::DeSerializeFmuState => "fmi2DeSerializeFMUstate",
            Call::GetDirectionalDerivative => "fmi2GetDirectionalDerivative",
            Call::SetRealInputDerivatives => "fmi2SetRealInputDerivatives",
            Call::GetRealOutputDerivatives => "fmi2GetRealOutputDerivatives",
            Call::DoStep => "fmi2DoStep",
            Call::CancelStep => "fmi2CancelStep",
            Call::GetStatus => "fmi2Get*Status",
            Call::EnterEventMode => "fmi2EnterEventMode",
            Call::NewDiscreteStates => "fmi2NewDiscreteStates",
            Call::EnterContinuousTimeMode => "fmi2EnterContinuousTimeMode",
            Call::CompletedIntegratorStep => "fmi2CompletedIntegratorStep",
            Call::SetTime => "fmi2SetTime",
            Call::SetContinuousStates => "fmi2SetContinuousStates",
            Call::GetDerivatives => "fmi2GetDerivatives",
            Call::GetEventIndicators => "fmi2GetEventIndicators",
            Call::GetContinuousStates => "fmi2GetContinuousStates",
            Call::GetNominalsOfContinuousStates => "fmi2GetNominalsOfContinuousStates",
        }
    }

    /// The name of the function in the standard the importer called it through.
    pub fn name_in(self, standard: Standard) -> &'static str {
        match standard {
            Standard::Fmi2 => self.name(),
            Standard::Fmi3 => self.fmi3_name(),
        }
    }

    /// The FMI 3.0 name (two FMI 2.0 calls are parts of one FMI 3.0 function).
    pub fn fmi3_name(self) -> &'static str {
        match self {
            Call::SetDebugLogging => "fmi3SetDebugLogging",
            Call::SetupExperiment | Call::EnterInitializationMode => "fmi3EnterInitializationMode",
            Call::ExitInitializationMode => "fmi3ExitInitializationMode",
            Call::Terminate => "fmi3Terminate",
            Call::Reset => "fmi3Reset",
            Call::GetReal => "fmi3GetFloat64",
            Call::GetInteger => "fmi3GetInt32",
            Call::GetBoolean => "fmi3GetBoolean",
            Call::GetString => "fmi3GetString",
            Call::SetReal => "fmi3SetFloat64",
            Call::SetInteger => "fmi3SetInt32",
            Call::SetBoolean => "fmi3SetBoolean",
            Call::SetString => "fmi3SetString",
            Call::GetFmuState => "fmi3GetFMUState",
            Call::SetFmuState => "fmi3SetFMUState",
            Call::FreeFmuState => "fmi3FreeFMUState",
            Call::SerializedFmuStateSize => "fmi3SerializedFMUStateSize",
            Call::SerializeFmuState => "fmi3SerializeFMUState",
            Call::DeSerializeFmuState => "fmi3DeserializeFMUState",
            Call::GetDirectionalDerivative => "fmi3GetDirectionalDerivative",
            Call::SetRealInputDerivatives => "fmi3SetInputDerivatives",
            Call::GetRealOutputDerivatives => "fmi3GetOutputDerivatives",
            Call::DoStep => "fmi3DoStep",
            Call::CancelStep => "fmi3CancelStep",
            Call::GetStatus => "fmi3GetStatus",
            Call::EnterEventMode => "fmi3EnterEventMode",
            Call::NewDiscreteStates => "fmi3UpdateDiscreteStates",
            Call::EnterContinuousTimeMode => "fmi3EnterContinuousTimeMode",
            Call::CompletedIntegratorStep => "fmi3CompletedIntegratorStep",
            Call::SetTime => "fmi3SetTime",
            Call::SetContinuousStates => "fmi3SetContinuousStates",
            Call::GetDerivatives => "fmi3GetContinuousStateDerivatives",
            Call::GetEventIndicators => "fmi3GetEventIndicators",
            Call::GetContinuousStates => "fmi3GetContinuousStates",
            Call::GetNominalsOfContinuousStates => "fmi3GetNominalsOfContinuousStates",
        }
    }

    #[inline]
    pub fn allowed_in(self, interface: Interface) -> Phases {
        match (self.allowed_in_both(), interface) {
            (Some(phases), _) => phases,
            (None, Interface::CoSimulation) => self.allowed_in_co_simulation(),
            (None, Interface::ModelExchange) => self.allowed_in_model_exchange(),
        }
    }

    /// Calls whose phases are the same in every table (both interfaces, both
    /// standards).
    #[inline]
    pub fn allowed_in_both(self) -> Option<Phases> {
        Some(match self {
            Call::SetDebugLogging | Call::Reset => ALIVE,
            Call::SetupExperiment | Call::EnterInitializationMode => INSTANTIATED,
            Call::ExitInitializationMode => INITIALIZATION,
            Call::GetFmuState
            | Call::SetFmuState
            | Call::FreeFmuState
            | Call::SerializedFmuStateSize
            | Call::SerializeFmuState
            | Call::DeSerializeFmuState => ALIVE,
            _ => return None,
        })
    }

    /// The Model Exchange table (FMI 2.0 §3.2.3) beyond the common calls; 0
    /// for Co-Simulation calls.
    #[inline]
    fn allowed_in_model_exchange(self) -> Phases {
        match self {
            Call::Terminate => EVENT | CONTINUOUS,
            Call::GetReal | Call::GetInteger | Call::GetBoolean | Call::GetString => ME_READABLE,
            // Per variable: discrete inputs only in Event Mode (see `settable`).
            Call::SetReal => INSTANTIATED | INITIALIZATION | EVENT | CONTINUOUS,
            Call::SetInteger | Call::SetBoolean | Call::SetString => INSTANTIATED | INITIALIZATION | EVENT,
            Call::GetDirectionalDerivative => ME_READABLE,
            Call::EnterEventMode => EVENT | CONTINUOUS,
            Call::NewDiscreteStates | Call::EnterContinuousTimeMode => EVENT,
            Call::CompletedIntegratorStep | Call::SetContinuousStates => CONTINUOUS,
            Call::SetTime => EVENT | CONTINUOUS,
            Call::GetDerivatives => EVENT | CONTINUOUS | TERMINATED | ERROR,
            Call::GetEventIndicators | Call::GetContinuousStates => ME_READABLE,
            Call::GetNominalsOfContinuousStates => INSTANTIATED | EVENT | CONTINUOUS | TERMINATED | ERROR,
            Call::SetRealInputDerivatives
            | Call::GetRealOutputDerivatives
            | Call::DoStep
            | Call::CancelStep
            | Call::GetStatus => 0,
            _ => unreachable!("{self:?} is in the common table"),
        }
    }

    /// The Co-Simulation table (FMI 2.0 §4.2.4) beyond the common calls; 0
    /// for Model Exchange calls.
    #[inline]
    fn allowed_in_co_simulation(self) -> Phases {
        match self {
            Call::Terminate => STEP_COMPLETE | STEP_FAILED,
            Call::GetReal | Call::GetInteger | Call::GetBoolean | Call::GetString => READABLE,
            Call::SetReal => INSTANTIATED | INITIALIZATION | STEP_COMPLETE,
            Call::SetInteger | Call::SetBoolean | Call::SetString => INSTANTIATED | INITIALIZATION | STEP_COMPLETE,
            Call::GetDirectionalDerivative => READABLE,
            Call::SetRealInputDerivatives => INSTANTIATED | INITIALIZATION | STEP_COMPLETE,
            Call::GetRealOutputDerivatives => STEP_COMPLETE | STEP_FAILED | TERMINATED | ERROR,
            Call::DoStep => STEP_COMPLETE,
            // No step is ever in progress (doStep is synchronous).
            Call::CancelStep => 0,
            Call::GetStatus => STATUS_QUERY,
            Call::EnterEventMode
            | Call::NewDiscreteStates
            | Call::EnterContinuousTimeMode
            | Call::CompletedIntegratorStep
            | Call::SetTime
            | Call::SetContinuousStates
            | Call::GetDerivatives
            | Call::GetEventIndicators
            | Call::GetContinuousStates
            | Call::GetNominalsOfContinuousStates => 0,
            _ => unreachable!("{self:?} is in the common table"),
        }
    }

    /// Why the call is refused in `phase` of `interface`; `None` in the
    /// Fatal state, where the refusal is only logged ([`FATAL_STATE`]) and the
    /// state stays.
    pub fn refusal(self, interface: Interface, phase: Phase) -> Option<String> {
        if !self.belongs_to(interface) {
            return Some(format!("not a function of {}; this instance was instantiated for it", interface.name()));
        }
        (phase != Phase::Fatal).then(|| format!("illegal call sequence: not allowed in the {phase:?} state"))
    }

    /// Calls that belong to one interface only.
    pub fn belongs_to(self, interface: Interface) -> bool {
        self.allowed_in(interface) != 0 || self == Call::CancelStep
    }
}
