//! The FMI 3.0 instance of any [`Engine`]: its own state machine table for
//! Co-Simulation (with Event Mode and early return) and Model Exchange
//! ([`crate::fmi3_calls`]), in front of the same [`Instance`] the FMI 2.0
//! exports use. Everything the two standards share (variables, settable
//! rules, the step, saved states, logging, the Model Exchange calls) is the
//! instance's; what is new in FMI 3.0 (Event Mode in co-simulation, early
//! return at events, Step Mode) is here.

use super::{Instance, Saved};
use crate::engine::{Engine, EventInfo, ExchangeEngine};
use crate::model::Category;
use crate::{Call, CallResult, Function, Interface, Log, Phase, Standard, Status};

/// What `fmi3DoStep` reports.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepResult {
    pub event_handling_needed: bool,
    pub terminate_simulation: bool,
    pub early_return: bool,
    pub last_successful_time: f64,
}

/// One FMI 3.0 instance: the shared instance and the instantiation flags.
#[derive(Debug)]
pub struct Fmi3Instance<E> {
    core: Instance<E>,
    /// Co-simulation: the importer handles events in Event Mode.
    event_mode_used: bool,
    /// Co-simulation: fmi3DoStep may end early at an event.
    early_return_allowed: bool,
}

impl<E: Engine> Fmi3Instance<E> {
    pub fn new(
        name: &str,
        interface: Interface,
        event_mode_used: bool,
        early_return_allowed: bool,
        log: Box<dyn Log>,
        logging_on: bool,
    ) -> Self {
        let core = Instance::of_standard(Standard::Fmi3, name, interface, log, logging_on);
        let co_simulation = interface == Interface::CoSimulation;
        Fmi3Instance {
            core,
            event_mode_used: co_simulation && event_mode_used,
            early_return_allowed: co_simulation && early_return_allowed,
        }
    }

    /// The shared instance, for the calls both standards have, once the
    /// FMI 3.0 table allowed them.
    pub fn core(&mut self, call: Call) -> CallResult<&mut Instance<E>> {
        self.check(Function::Shared(call))?;
        Ok(&mut self.core)
    }

    /// The shared instance, for logging and failing without a check.
    pub fn unchecked(&mut self) -> &mut Instance<E> {
        &mut self.core
    }

    /// Checks a call against the FMI 3.0 table of the instance's interface.
    #[inline]
    pub fn check(&mut self, function: Function) -> CallResult<()> {
        if function.allowed(self.core.interface(), self.event_mode_used) & self.core.phase().bit() != 0 {
            return Ok(());
        }
        Err(self.refuse(function))
    }

    /// Logs why `function` is not allowed now and moves to the Error state
    /// (unless Fatal). Out of line: the calls that pass pay nothing for it.
    #[cold]
    #[inline(never)]
    fn refuse(&mut self, function: Function) -> Status {
        let interface = self.core.interface();
        let phase = self.core.phase();
        let name = function.name();
        if phase == Phase::Fatal {
            self.core.log(Status::Error, Category::Error, &format!("{name}: {}", crate::calls::FATAL_STATE));
            return Status::Error;
        }
        let reason = if function.allowed(interface, true) == 0 {
            format!("not a function of {}; this instance was instantiated for it", interface.name())
        } else if function.allowed(interface, self.event_mode_used) == 0 {
            "Event Mode of co-simulation needs eventModeUsed = fmi3True at instantiation".to_string()
        } else {
            format!("illegal call sequence: not allowed in the {} state", phase_name(phase))
        };
        self.core.fail_named(name, &reason)
    }

    /// Answers a function this FMU does not provide (see its capability
    /// flags): clocks, other variable types' arrays, adjoint derivatives.
    pub fn unsupported(&mut self, name: &str) -> Status {
        if self.core.phase() == Phase::Fatal {
            return Status::Error;
        }
        self.core.fail_named(name, "not supported by this FMU (see its capability flags)")
    }

    /// A getter or setter of a type this FMU has no variables of.
    pub fn no_variables_of_type(&mut self, name: &str, type_name: &str, vrs: &[u32]) -> CallResult<()> {
        if self.core.phase() == Phase::Fatal {
            return Err(Status::Error);
        }
        match vrs.first() {
            None => Ok(()),
            Some(vr) => {
                Err(self.core.fail_named(name, &format!("value reference {vr}: this FMU has no {type_name} variables")))
            }
        }
    }

    /// FMI 3.0 getters and setters pass nValues; for scalars it is nvr.
    pub fn check_values(&mut self, name: &str, n_vr: usize, n_values: usize) -> CallResult<()> {
        if n_vr == n_values {
            return Ok(());
        }
        let message = format!("nValues = {n_values}, but {n_vr} scalar variables are named (nValueReferences)");
        Err(self.core.fail_named(name, &message))
    }

    pub fn enter_initialization_mode(
        &mut self,
        tolerance: Option<f64>,
        start: f64,
        stop: Option<f64>,
    ) -> CallResult<()> {
        let core = self.core(Call::EnterInitializationMode)?;
        core.setup_experiment(tolerance, start, stop)?;
        core.enter_initialization_mode()
    }

    /// Co-simulation with eventModeUsed starts in Event Mode (FMI 3.0 §4.2).
    pub fn exit_initialization_mode(&mut self) -> CallResult<()> {
        let event_mode = self.event_mode_used;
        let core = self.core(Call::ExitInitializationMode)?;
        core.exit_initialization_mode()?;
        if core.interface() == Interface::CoSimulation && event_mode {
            core.set_phase(Phase::EventMode);
        }
        Ok(())
    }

    pub fn enter_event_mode(&mut self) -> CallResult<()> {
        self.check(Function::Shared(Call::EnterEventMode))?;
        self.core.set_phase(Phase::EventMode);
        Ok(())
    }

    pub fn enter_step_mode(&mut self) -> CallResult<()> {
        self.check(Function::EnterStepMode)?;
        self.core.set_phase(Phase::StepComplete);
        Ok(())
    }

    /// Model Exchange: the engine's event iteration (`model_exchange`).
    /// Co-simulation: the step already handled the event; nothing is left
    /// to update.
    pub fn update_discrete_states(
        &mut self,
        model_exchange: fn(&mut Instance<E>) -> CallResult<EventInfo>,
    ) -> CallResult<EventInfo> {
        let core = self.core(Call::NewDiscreteStates)?;
        match core.interface() {
            Interface::ModelExchange => model_exchange(core),
            Interface::CoSimulation => Ok(EventInfo::QUIET),
        }
    }

    /// fmi3DoStep: with earlyReturnAllowed and eventModeUsed it ends at the
    /// first zone edge or spool rest on the way and asks for Event Mode.
    pub fn do_step(&mut self, current: f64, step: f64) -> CallResult<StepResult> {
        let stop_at_events = self.early_return_allowed && self.event_mode_used;
        let core = self.core(Call::DoStep)?;
        let reached = core.do_step(current, step, stop_at_events)?;
        let event = stop_at_events && core.stopped_at_event();
        Ok(StepResult {
            event_handling_needed: event,
            terminate_simulation: false,
            early_return: reached < current + step,
            last_successful_time: reached,
        })
    }

    /// The time a failed step got to.
    pub fn last_successful_time(&self) -> f64 {
        self.core.last_successful_time_unchecked()
    }

    pub fn snapshot(&mut self) -> CallResult<Saved<E>> {
        self.core(Call::GetFmuState)?.get_state()
    }
}

impl<E: ExchangeEngine> Fmi3Instance<E> {
    pub fn number_of(&mut self, function: Function) -> CallResult<usize> {
        self.check(function)?;
        Ok(match function {
            Function::GetNumberOfContinuousStates => E::CONTINUOUS_STATES,
            _ => E::EVENT_INDICATORS,
        })
    }
}

fn phase_name(phase: Phase) -> &'static str {
    match phase {
        Phase::Instantiated => "Instantiated",
        Phase::InitializationMode => "Initialization Mode",
        Phase::StepComplete => "Step Mode",
        Phase::StepFailed => "Step Mode after a discarded step",
        Phase::EventMode => "Event Mode",
        Phase::ContinuousTimeMode => "Continuous-Time Mode",
        Phase::Terminated => "Terminated",
        Phase::Error => "Error",
        Phase::Fatal => "Fatal",
    }
}
