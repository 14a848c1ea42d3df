//! One FMU instance in safe Rust: getters and setters by value reference,
//! saved states, logging, and the check of every call against the FMI 2.0
//! state machine of its interface (the tables are in `calls`). The
//! Co-Simulation calls are in `co_simulation`, the Model Exchange calls in
//! [`model_exchange`].
//! The `extern "C"` layer in `ffi` only converts pointers and calls in here.
//!
//! The FMI 3.0 shell ([`crate::fmi3`]) drives the same instance for
//! everything both standards share (variables, settable rules, the step,
//! saved states, logging); it checks its own state machine table first, so
//! an FMI 3.0 instance skips the FMI 2.0 table here.

mod co_simulation;
pub mod model_exchange;

pub use fmu_shell::calls::{
    Phases, ALIVE, CONTINUOUS, ERROR, EVENT, FATAL_STATE, INITIALIZATION, INSTANTIATED, STEP_COMPLETE, STEP_FAILED,
    TERMINATED,
};
pub use fmu_shell::{Call, CallResult, Interface, Log, Logger, Phase, Standard, Status};

use crate::hybrid::{Hybrid, States, NZ};
use crate::model::{Dof, Inputs, Outputs, Params, Plant};
use crate::simulation::{Event, Simulation};
use crate::state::{self, SavedState};
pub use crate::state::{Exchange, Snapshot};
use crate::variables::{
    slot, start_inputs, start_params, Causality, Kind, Slot, Var, DEFAULT_TOLERANCE, LOG_CATEGORIES,
};

/// Log categories of the model description, by position.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Category {
    Events = 0,
    Warning = 1,
    Error = 2,
    SolverStatistics = 3,
    Discard = 4,
    Fatal = 5,
}

fn dof_of(value: i32) -> Option<Dof> {
    match value {
        1 => Some(Dof::One),
        2 => Some(Dof::Two),
        _ => None,
    }
}

/// One instance of the FMU.
pub struct Instance {
    name: String,
    logger: Logger,
    state: Snapshot,
    /// Outputs at the current time, computed by the first getter after a
    /// change (importers read Reals, Integers and Booleans separately).
    cached_outputs: Option<Outputs>,
    /// F_N < 0 was clamped and said so.
    normal_force_warned: bool,
}

/// The model at the current time as states and derivatives, for the
/// variables that are no outputs.
#[derive(Clone, Copy, Debug)]
struct StateValues {
    t: f64,
    x: States,
    dx: States,
    z: [f64; NZ],
}

/// `get` computes the outputs and state values before a reader needs them.
const COMPUTED: &str = "computed by `get` before the read";

impl std::fmt::Debug for Instance {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Instance").field("name", &self.name).field("state", &self.state).finish()
    }
}

fn fresh_state(standard: Standard, interface: Interface) -> Snapshot {
    let (params, dof) = start_params();
    Snapshot {
        standard,
        interface,
        phase: Phase::Instantiated,
        params,
        dof,
        inputs: start_inputs(),
        clamp_warned: false,
        tolerance: DEFAULT_TOLERANCE,
        start_time: 0.0,
        stop_time: None,
        last_successful_time: 0.0,
        simulation: None,
        exchange: None,
    }
}

impl Instance {
    pub fn new(name: &str, interface: Interface, log: Box<dyn Log>, logging_on: bool) -> Instance {
        Self::of_standard(Standard::Fmi2, name, interface, log, logging_on)
    }

    pub fn of_standard(
        standard: Standard,
        name: &str,
        interface: Interface,
        log: Box<dyn Log>,
        logging_on: bool,
    ) -> Instance {
        Instance {
            name: name.to_owned(),
            logger: Logger::new(log, logging_on, &LOG_CATEGORIES),
            state: fresh_state(standard, interface),
            cached_outputs: None,
            normal_force_warned: false,
        }
    }

    /// Logs through the importer, if logging of the category is on. Errors
    /// and warnings are always logged: an importer must learn why a call
    /// failed.
    pub fn log(&self, status: Status, category: Category, message: &str) {
        self.logger.log(status, category as usize, message);
    }

    fn category_on(&self, category: Category) -> bool {
        self.logger.enabled(category as usize)
    }

    /// The name of the function the importer called, in its standard.
    pub fn call_name(&self, call: Call) -> &'static str {
        call.name_in(self.state.standard)
    }

    /// Logs an error, enters the Error phase and returns the status to answer.
    pub fn fail(&mut self, call: Call, message: &str) -> Status {
        self.fail_named(self.call_name(call), message)
    }

    /// As [`Instance::fail`], for a function known by its name.
    pub fn fail_named(&mut self, function: &str, message: &str) -> Status {
        self.log(Status::Error, Category::Error, &format!("{function}: {message}"));
        if self.state.phase != Phase::Fatal {
            self.state.phase = Phase::Error;
        }
        Status::Error
    }

    /// A panic was caught: nothing about this instance can be trusted.
    pub fn fatal(&mut self, call: &str, message: &str) {
        self.state.phase = Phase::Fatal;
        self.log(Status::Fatal, Category::Fatal, &format!("{call}: internal error: {message}"));
    }

    #[inline]
    pub fn interface(&self) -> Interface {
        self.state.interface
    }

    pub fn standard(&self) -> Standard {
        self.state.standard
    }

    #[inline]
    pub fn phase(&self) -> Phase {
        self.state.phase
    }

    /// For the FMI 3.0 shell, whose transitions differ from FMI 2.0's.
    pub(crate) fn set_phase(&mut self, phase: Phase) {
        self.state.phase = phase;
    }

    /// After initialization: parameters are fixed.
    fn initialized(&self) -> bool {
        self.state.simulation.is_some() || self.state.exchange.is_some()
    }

    /// Checks the call against the phase table of the instance's interface.
    #[inline]
    pub fn check(&mut self, call: Call) -> CallResult<()> {
        if self.state.standard == Standard::Fmi3 {
            // The FMI 3.0 shell checked its own table before it called in.
            return Ok(());
        }
        if call.allowed_in(self.state.interface) & self.state.phase.bit() != 0 {
            return Ok(());
        }
        Err(self.refuse(call))
    }

    /// Logs why `call` is not allowed now and moves to the Error state
    /// (unless Fatal). Out of line: the calls that pass pay nothing for it.
    #[cold]
    #[inline(never)]
    fn refuse(&mut self, call: Call) -> Status {
        match call.refusal(self.state.interface, self.state.phase) {
            Some(reason) => self.fail(call, &reason),
            None => {
                self.log(Status::Error, Category::Error, &format!("{}: {FATAL_STATE}", call.name()));
                Status::Error
            }
        }
    }

    pub fn set_debug_logging(&mut self, on: bool, categories: &[&str]) -> CallResult<Status> {
        self.check(Call::SetDebugLogging)?;
        let function = self.call_name(Call::SetDebugLogging);
        Ok(self.logger.set_debug_logging(on, categories, function, Category::Warning as usize))
    }

    pub fn setup_experiment(&mut self, tolerance: Option<f64>, start: f64, stop: Option<f64>) -> CallResult<()> {
        let call = Call::SetupExperiment;
        self.cached_outputs = None;
        self.check(call)?;
        if let Some(tol) = tolerance {
            if !(tol.is_finite() && tol > 0.0 && tol < 1.0) {
                return Err(self.fail(call, &format!("tolerance = {tol} must be in (0, 1)")));
            }
        }
        if !start.is_finite() {
            return Err(self.fail(call, &format!("startTime = {start} is not finite")));
        }
        if let Some(stop) = stop {
            if !(stop.is_finite() && stop >= start) {
                return Err(self.fail(call, &format!("stopTime = {stop} must be finite and >= startTime = {start}")));
            }
        }
        self.state.tolerance = tolerance.unwrap_or(DEFAULT_TOLERANCE);
        self.state.start_time = start;
        self.state.stop_time = stop;
        Ok(())
    }

    pub fn enter_initialization_mode(&mut self) -> CallResult<()> {
        self.check(Call::EnterInitializationMode)?;
        self.state.phase = Phase::InitializationMode;
        Ok(())
    }

    /// The plant of the parameters, checked with the inputs' values (the
    /// parameter set carries the start values of pG_mean and F_N).
    fn plant(&self) -> Result<Plant, String> {
        let dof = dof_of(self.state.dof).ok_or_else(|| format!("dof = {} must be 1 or 2", self.state.dof))?;
        let inputs = self.state.inputs;
        let params = Params { pg_mean: inputs.pg_mean, f_n: inputs.f_n, ..self.state.params };
        inputs.validate(&params)?;
        let mut plant = Plant::new(params, dof)?;
        plant.set_inputs(inputs);
        Ok(plant)
    }

    pub fn exit_initialization_mode(&mut self) -> CallResult<()> {
        let call = Call::ExitInitializationMode;
        self.check(call)?;
        self.cached_outputs = None;
        let plant = match self.plant() {
            Ok(plant) => plant,
            Err(reason) => return Err(self.fail(call, &format!("invalid parameters: {reason}"))),
        };
        let s = &mut self.state;
        // The parameter set keeps the inputs' values at the start, as the
        // plant has them: a restored state rebuilds the same plant.
        s.params = plant.params;
        match s.interface {
            Interface::CoSimulation => {
                s.simulation = Some(Simulation::with_inputs(plant, s.start_time, s.tolerance, s.inputs));
                s.last_successful_time = s.start_time;
                s.phase = Phase::StepComplete;
            }
            Interface::ModelExchange => {
                let (hybrid, x) = Hybrid::new(plant, s.start_time, s.inputs.valve_command);
                s.exchange = Some(Exchange { hybrid, t: s.start_time, x });
                s.phase = Phase::EventMode;
            }
        }
        Ok(())
    }

    pub fn terminate(&mut self) -> CallResult<()> {
        self.check(Call::Terminate)?;
        self.state.phase = Phase::Terminated;
        Ok(())
    }

    pub fn reset(&mut self) -> CallResult<()> {
        self.check(Call::Reset)?;
        self.state = fresh_state(self.state.standard, self.state.interface);
        self.cached_outputs = None;
        Ok(())
    }

    /// Answers a function the FMU does not support.
    pub fn unsupported(&mut self, call: Call) -> Status {
        if let Err(status) = self.check(call) {
            return status;
        }
        self.fail(call, "not supported by this FMU (see its capability flags)")
    }

    fn describe(var: Var) -> String {
        let info = var.info();
        format!("{} (value reference {})", info.name, info.vr)
    }

    fn lookup(&mut self, call: Call, vr: u32, kind: Kind) -> CallResult<Var> {
        match Var::from_vr(vr) {
            Some(var) if var.info().kind == kind => Ok(var),
            _ => Err(self.refuse_vr(call, vr, kind)),
        }
    }

    /// Logs why `vr` is not a variable of `kind`.
    #[cold]
    #[inline(never)]
    fn refuse_vr(&mut self, call: Call, vr: u32, kind: Kind) -> Status {
        let message = match Var::from_vr(vr) {
            None => format!("unknown value reference {vr}"),
            Some(var) => format!("{} is {:?}, not {kind:?}", Self::describe(var), var.info().kind),
        };
        self.fail(call, &message)
    }

    /// Outputs at the current time (at the start state before initialization).
    fn outputs(&self) -> Result<Outputs, String> {
        if let Some(e) = &self.state.exchange {
            return Ok(e.hybrid.outputs(e.t, &e.x));
        }
        match &self.state.simulation {
            Some(simulation) => Ok(simulation.outputs()),
            None => {
                let plant = self.plant()?;
                Ok(Simulation::with_inputs(plant, self.state.start_time, self.state.tolerance, self.state.inputs)
                    .outputs())
            }
        }
    }

    /// States and derivatives at the current time (the start state before
    /// initialization).
    fn state_values(&self) -> Result<StateValues, String> {
        let (hybrid, t, x) = match (&self.state.exchange, &self.state.simulation) {
            (Some(e), _) => (e.hybrid, e.t, e.x),
            (None, Some(simulation)) => {
                let (hybrid, x) = simulation.hybrid_view();
                (hybrid, simulation.time(), x)
            }
            (None, None) => {
                let (hybrid, x) = Hybrid::new(self.plant()?, self.state.start_time, self.state.inputs.valve_command);
                (hybrid, self.state.start_time, x)
            }
        };
        Ok(StateValues { t, x, dx: hybrid.derivatives(t, &x), z: hybrid.event_indicators(&x) })
    }

    /// Reads variables of one kind into `values` via `read`.
    fn get<T>(
        &mut self,
        call: Call,
        kind: Kind,
        vrs: &[u32],
        values: &mut [T],
        read: fn(Slot, &Snapshot, Option<&Outputs>, Option<&StateValues>) -> T,
    ) -> CallResult<()> {
        self.check(call)?;
        // The outputs are computed once, into the cache, on the first one asked for.
        let mut states: Option<StateValues> = None;
        for (vr, value) in vrs.iter().zip(values.iter_mut()) {
            let var = self.lookup(call, *vr, kind)?;
            let slot = slot(var);
            if matches!(slot, Slot::State(_) | Slot::Derivative(_) | Slot::EventIndicator(_) | Slot::Time)
                && states.is_none()
            {
                match self.state_values() {
                    Ok(values) => states = Some(values),
                    Err(reason) => return Err(self.cannot_compute(call, var, &reason)),
                }
            }
            if matches!(slot, Slot::RealOutput(_) | Slot::BooleanOutput(_) | Slot::IntegerOutput(_))
                && self.cached_outputs.is_none()
            {
                match self.outputs() {
                    Ok(o) => self.cached_outputs = Some(o),
                    Err(reason) => return Err(self.cannot_compute(call, var, &reason)),
                }
            }
            *value = read(slot, &self.state, self.cached_outputs.as_ref(), states.as_ref());
        }
        Ok(())
    }

    #[cold]
    #[inline(never)]
    fn cannot_compute(&mut self, call: Call, var: Var, reason: &str) -> Status {
        self.fail(call, &format!("cannot compute {}: {reason}", Self::describe(var)))
    }

    pub fn get_real(&mut self, vrs: &[u32], values: &mut [f64]) -> CallResult<()> {
        self.get(Call::GetReal, Kind::Real, vrs, values, |slot, state, outputs, states| match slot {
            Slot::RealParameter(field) => *field(&mut state.params.clone()),
            Slot::Calculated(compute) => compute(&state.params),
            Slot::ValveCommand => state.inputs.valve_command,
            Slot::Input(field) => *field(&mut state.inputs.clone()),
            Slot::RealOutput(read) => read(outputs.expect(COMPUTED)),
            Slot::State(i) => states.expect(COMPUTED).x[i],
            Slot::Derivative(i) => states.expect(COMPUTED).dx[i],
            Slot::EventIndicator(i) => states.expect(COMPUTED).z[i],
            Slot::Time => states.expect(COMPUTED).t,
            _ => unreachable!("kinds are checked by lookup"),
        })
    }

    pub fn get_integer(&mut self, vrs: &[u32], values: &mut [i32]) -> CallResult<()> {
        self.get(Call::GetInteger, Kind::Integer, vrs, values, |slot, state, outputs, _| match slot {
            Slot::Dof => state.dof,
            Slot::IntegerParameter(field) => *field(&mut state.params.clone()),
            Slot::IntegerOutput(read) => {
                read(outputs.expect(COMPUTED)).clamp(i64::from(i32::MIN), i64::from(i32::MAX)) as i32
            }
            _ => unreachable!("kinds are checked by lookup"),
        })
    }

    pub fn get_boolean(&mut self, vrs: &[u32], values: &mut [bool]) -> CallResult<()> {
        self.get(Call::GetBoolean, Kind::Boolean, vrs, values, |slot, _, outputs, _| match slot {
            Slot::BooleanOutput(read) => read(outputs.expect(COMPUTED)),
            _ => unreachable!("kinds are checked by lookup"),
        })
    }

    /// Checks that a variable may be set now.
    fn settable(&mut self, call: Call, var: Var) -> CallResult<()> {
        let info = var.info();
        match info.causality {
            Causality::Parameter if self.initialized() => Err(self.fail(
                call,
                &format!("{} is a fixed parameter and cannot be set after initialization", Self::describe(var)),
            )),
            Causality::Parameter | Causality::Input => Ok(()),
            Causality::CalculatedParameter | Causality::Output | Causality::Local | Causality::Independent => {
                Err(self.fail(call, &format!("{} is {:?} and cannot be set", Self::describe(var), info.causality)))
            }
        }
    }

    pub fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> CallResult<Status> {
        let call = Call::SetReal;
        self.check(call)?;
        self.cached_outputs = None;
        let mut status = Status::Ok;
        for (&vr, &value) in vrs.iter().zip(values) {
            let var = self.lookup(call, vr, Kind::Real)?;
            self.settable(call, var)?;
            if !value.is_finite() {
                return Err(self.fail(call, &format!("{} = {value} is not finite", Self::describe(var))));
            }
            match slot(var) {
                Slot::RealParameter(field) => *field(&mut self.state.params) = value,
                Slot::ValveCommand => status = status.max(self.set_valve_command(value)),
                Slot::Input(field) => {
                    let mut inputs = self.state.inputs;
                    let value = if var == Var::F_N { self.clamp_normal_force(value, &mut status) } else { value };
                    *field(&mut inputs) = value;
                    // Conditions between variables (pG_mean > pG_amp) wait for
                    // exitInitializationMode, when all are set; after it
                    // pG_amp is fixed and each input is checked as it comes.
                    if self.initialized() {
                        if let Err(reason) = inputs.validate(&self.state.params) {
                            return Err(self.fail(call, &format!("{}: {reason}", Self::describe(var))));
                        }
                    }
                    self.apply_inputs(inputs);
                }
                _ => unreachable!("settable and lookup admit only real parameters and inputs"),
            }
        }
        Ok(status)
    }

    /// F_N < 0 (the conveyor lifts off its guides, e.g. in a bump) is
    /// clamped to 0 with a warning, as the valve command is.
    fn clamp_normal_force(&mut self, value: f64, status: &mut Status) -> f64 {
        if value >= 0.0 {
            return value;
        }
        *status = (*status).max(Status::Warning);
        if !self.normal_force_warned {
            self.normal_force_warned = true;
            let message = format!("F_N = {value} is negative and is clamped to 0: no friction while the conveyor lifts off its guides (said once per instance)");
            self.log(Status::Warning, Category::Warning, &message);
        }
        0.0
    }

    /// Stores the inputs and hands them to the simulation, if there is one.
    fn apply_inputs(&mut self, inputs: Inputs) {
        self.state.inputs = inputs;
        if let Some(simulation) = &mut self.state.simulation {
            simulation.set_inputs(inputs);
        }
        let held = self.state.phase == Phase::ContinuousTimeMode;
        if let Some(e) = &mut self.state.exchange {
            if e.hybrid.mode().valve.command != inputs.valve_command && !held {
                e.hybrid.set_valve_command(e.t, &e.x, inputs.valve_command);
            }
            e.hybrid.set_inputs(inputs);
        }
    }

    fn set_valve_command(&mut self, value: f64) -> Status {
        let clamped = value.clamp(-1.0, 1.0);
        let mut status = Status::Ok;
        if clamped != value {
            status = Status::Warning;
            if !self.state.clamp_warned {
                self.state.clamp_warned = true;
                self.log(
                    Status::Warning,
                    Category::Warning,
                    &format!("valve_command = {value} is outside [-1, 1] and is clamped to {clamped} (said once per instance)"),
                );
            }
        }
        if self.state.phase == Phase::ContinuousTimeMode {
            // FMI changes discrete inputs in Event Mode only; tools set them
            // in Continuous-Time Mode too. The command is held and applied at
            // the next event, which fmi2CompletedIntegratorStep asks for.
            if clamped != self.state.inputs.valve_command {
                let message = format!(
                    "valve_command = {clamped} set in Continuous-Time Mode at t = {}: held until the next event",
                    self.state.exchange.map_or(f64::NAN, |e| e.t)
                );
                self.log(Status::Ok, Category::Events, &message);
            }
            self.state.inputs.valve_command = clamped;
            return status;
        }
        self.apply_inputs(Inputs { valve_command: clamped, ..self.state.inputs });
        status
    }

    pub fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> CallResult<()> {
        let call = Call::SetInteger;
        self.check(call)?;
        self.cached_outputs = None;
        for (&vr, &value) in vrs.iter().zip(values) {
            let var = self.lookup(call, vr, Kind::Integer)?;
            self.settable(call, var)?;
            match slot(var) {
                Slot::Dof => {
                    if dof_of(value).is_none() {
                        return Err(self.fail(call, &format!("dof = {value} must be 1 or 2")));
                    }
                    self.state.dof = value;
                }
                Slot::IntegerParameter(field) => *field(&mut self.state.params) = value,
                _ => unreachable!("settable and lookup admit only integer parameters"),
            }
        }
        Ok(())
    }

    pub fn set_boolean(&mut self, vrs: &[u32], _values: &[bool]) -> CallResult<()> {
        let call = Call::SetBoolean;
        self.check(call)?;
        for &vr in vrs {
            let var = self.lookup(call, vr, Kind::Boolean)?;
            self.settable(call, var)?;
        }
        Ok(())
    }

    pub fn string_variables(&mut self, call: Call, vrs: &[u32]) -> CallResult<()> {
        self.check(call)?;
        match vrs.first() {
            None => Ok(()),
            Some(vr) => Err(self.fail(call, &format!("value reference {vr}: this FMU has no String variables"))),
        }
    }

    pub fn get_state(&mut self) -> CallResult<Snapshot> {
        self.check(Call::GetFmuState)?;
        Ok(self.state)
    }

    /// Refuses a state of the other interface.
    fn check_interface(&mut self, call: Call, snapshot: &Snapshot) -> CallResult<()> {
        let ours = (self.state.standard, self.state.interface);
        let theirs = (snapshot.standard, snapshot.interface);
        if ours == theirs {
            return Ok(());
        }
        let message = if ours.0 == theirs.0 {
            format!("the state is of a {} instance; this instance is {}", theirs.1.name(), ours.1.name())
        } else {
            format!(
                "the state is of an {} {} instance; this instance is {} {}",
                theirs.0.name(),
                theirs.1.name(),
                ours.0.name(),
                ours.1.name()
            )
        };
        Err(self.fail(call, &message))
    }

    pub fn set_state(&mut self, snapshot: &Snapshot) -> CallResult<()> {
        self.check(Call::SetFmuState)?;
        self.check_interface(Call::SetFmuState, snapshot)?;
        self.state = *snapshot;
        self.cached_outputs = None;
        Ok(())
    }

    pub fn serialize(&mut self, snapshot: &Snapshot) -> CallResult<Vec<u8>> {
        self.check(Call::SerializeFmuState)?;
        Ok(state::encode(&SavedState(*snapshot)))
    }

    pub fn check_call(&mut self, call: Call) -> CallResult<()> {
        self.check(call)
    }

    pub fn deserialize(&mut self, bytes: &[u8]) -> CallResult<Snapshot> {
        let call = Call::DeSerializeFmuState;
        self.check(call)?;
        match state::decode(bytes) {
            Ok(SavedState(snapshot)) => {
                self.check_interface(call, &snapshot)?;
                Ok(snapshot)
            }
            Err(reason) => Err(self.fail(call, &format!("the serialized state is rejected: {reason}"))),
        }
    }
}

fn describe_event(event: Event) -> String {
    match event {
        Event::Zone { t, engaged: true, passes } => {
            format!("t = {t:.9} s: a roller enters a slot of the cross ({passes} passes completed)")
        }
        Event::Zone { t, engaged: false, passes } => {
            format!("t = {t:.9} s: the roller leaves the cross, dwell ({passes} passes completed)")
        }
        Event::ValveAtRest { t, centred: true, .. } => format!("t = {t:.9} s: the spool is centred (supply blocked)"),
        Event::ValveAtRest { t, opening, .. } => format!("t = {t:.9} s: the spool rests at opening {opening}"),
        Event::ValveCrossesCentre { t, backward: true } => {
            format!("t = {t:.9} s: the spool passes the centre, the supply now feeds line 2 (backwards)")
        }
        Event::ValveCrossesCentre { t, backward: false } => {
            format!("t = {t:.9} s: the spool passes the centre, the supply now feeds line 1 (forwards)")
        }
    }
}
