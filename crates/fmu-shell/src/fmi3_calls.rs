//! The FMI 3.0 state machines of both interfaces as one table (FMI 3.0
//! §3.2 and §4.2): Co-Simulation with Event Mode and Step Mode, Model
//! Exchange. Step Mode is the StepComplete phase; after a discarded step
//! (StepFailed) only reading, saved states and terminating are allowed.

use crate::calls::{
    Call, Phases, ALIVE, CONTINUOUS, ERROR, EVENT, INITIALIZATION, INSTANTIATED, STEP_COMPLETE as STEP, STEP_FAILED,
    TERMINATED,
};
use crate::Interface;

/// An FMI 3.0 function: one the standards share (named by the instance's
/// [`Call`]) or one only FMI 3.0 has.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Function {
    Shared(Call),
    EnterStepMode,
    GetNumberOfContinuousStates,
    GetNumberOfEventIndicators,
}

impl Function {
    pub fn name(self) -> &'static str {
        match self {
            Function::Shared(call) => call.fmi3_name(),
            Function::EnterStepMode => "fmi3EnterStepMode",
            Function::GetNumberOfContinuousStates => "fmi3GetNumberOfContinuousStates",
            Function::GetNumberOfEventIndicators => "fmi3GetNumberOfEventIndicators",
        }
    }

    /// The phases the function is allowed in (FMI 3.0 §4.2 and §3.2 state
    /// machines); Event Mode of co-simulation exists only with eventModeUsed.
    #[inline]
    pub fn allowed(self, interface: Interface, event_mode_used: bool) -> Phases {
        let event = if event_mode_used { EVENT } else { 0 };
        if let Some(phases) = match self {
            Function::Shared(call) => call.allowed_in_both(),
            _ => None,
        } {
            return phases;
        }
        match interface {
            Interface::CoSimulation => match self {
                Function::Shared(call) => match call {
                    Call::Terminate => STEP | STEP_FAILED | event,
                    // Instantiated: the start values (FMI 3.0 §2.3.2, as the Reference FMUs).
                    Call::GetReal | Call::GetInteger | Call::GetBoolean | Call::GetString => {
                        INSTANTIATED | INITIALIZATION | STEP | STEP_FAILED | event | TERMINATED | ERROR
                    }
                    Call::SetReal | Call::SetInteger | Call::SetBoolean | Call::SetString => {
                        INSTANTIATED | INITIALIZATION | STEP | event
                    }
                    Call::GetRealOutputDerivatives => STEP | STEP_FAILED | event | TERMINATED | ERROR,
                    Call::DoStep => STEP,
                    Call::EnterEventMode if event_mode_used => STEP,
                    Call::NewDiscreteStates => event,
                    _ => 0,
                },
                Function::EnterStepMode => event,
                Function::GetNumberOfContinuousStates | Function::GetNumberOfEventIndicators => 0,
            },
            Interface::ModelExchange => match self {
                Function::Shared(call) => match call {
                    Call::Terminate => EVENT | CONTINUOUS,
                    Call::GetReal | Call::GetInteger | Call::GetBoolean | Call::GetString => {
                        INSTANTIATED | INITIALIZATION | EVENT | CONTINUOUS | TERMINATED | ERROR
                    }
                    // Per variable: discrete inputs take effect in Event Mode only.
                    Call::SetReal => INSTANTIATED | INITIALIZATION | EVENT | CONTINUOUS,
                    Call::SetInteger | Call::SetBoolean | Call::SetString => INSTANTIATED | INITIALIZATION | EVENT,
                    Call::GetDirectionalDerivative => INITIALIZATION | EVENT | CONTINUOUS | TERMINATED | ERROR,
                    Call::EnterEventMode => CONTINUOUS,
                    Call::NewDiscreteStates | Call::EnterContinuousTimeMode => EVENT,
                    Call::CompletedIntegratorStep | Call::SetContinuousStates => CONTINUOUS,
                    Call::SetTime => EVENT | CONTINUOUS,
                    Call::GetDerivatives | Call::GetEventIndicators => {
                        INITIALIZATION | EVENT | CONTINUOUS | TERMINATED | ERROR
                    }
                    Call::GetContinuousStates | Call::GetNominalsOfContinuousStates => {
                        INSTANTIATED | INITIALIZATION | EVENT | CONTINUOUS | TERMINATED | ERROR
                    }
                    _ => 0,
                },
                Function::EnterStepMode => 0,
                Function::GetNumberOfContinuousStates | Function::GetNumberOfEventIndicators => ALIVE,
            },
        }
    }
}
