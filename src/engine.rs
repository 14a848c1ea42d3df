//! The conveyor as the shell's engine: its variables by value reference
//! (through [`slot`]), the parameters and inputs as set, initialization,
//! the co-simulation step on [`Simulation`] and Model Exchange on the
//! [`Hybrid`] view. FMI's call order, checks of value references, types,
//! settability and lengths, logging, saved-state envelope and C exports are
//! the shell's ([`fmu_shell::Instance`]).

use fmu_shell::codec::{DecodeError, Reader, Writer};
use fmu_shell::engine::Envelope;
use fmu_shell::instance::describe;
use fmu_shell::model::Category;
use fmu_shell::variables::Variable;
use fmu_shell::{Context, Engine, EventInfo, ExchangeEngine, GetError, Interface, Phase, Refusal, Status, StepFailure};

use crate::hybrid::{Hybrid, States, NX, NZ};
use crate::model::maltese_cross::Cross;
use crate::model::{Dof, Inputs, Outputs, Params, Plant};
use crate::simulation::{Event, Simulation, SimulationError};
use crate::state::{self, Exchange};
use crate::variables::{
    slot, start_inputs, start_params, Kind, Slot, Var, CONTINUOUS_STATES, DEFAULT_TOLERANCE, GUID, LOG_CATEGORIES,
    MODEL_IDENTIFIER, TABLE,
};

/// The conveyor's own category beside the shell's, by its position in the
/// model description.
const SOLVER_STATISTICS: usize = position(&LOG_CATEGORIES, "logSolverStatistics");

/// The position of `name` in `names` (a missing name fails the build).
const fn position(names: &[&str], name: &str) -> usize {
    let mut i = 0;
    while i < names.len() {
        let (a, b) = (names[i].as_bytes(), name.as_bytes());
        if a.len() == b.len() {
            let mut j = 0;
            while j < a.len() && a[j] == b[j] {
                j += 1;
            }
            if j == a.len() {
                return i;
            }
        }
        i += 1;
    }
    panic!("a log category the model description does not declare")
}

/// What the instance says once in its life ([`Context::first_time`]).
const NORMAL_FORCE_CLAMPED: u32 = 0;

/// How a continuous input is reached in the inputs.
type InputField = fn(&mut Inputs) -> &mut f64;

fn dof_of(value: i32) -> Option<Dof> {
    match value {
        1 => Some(Dof::One),
        2 => Some(Dof::Two),
        _ => None,
    }
}

/// The conveyor behind one instance: parameters and inputs as set, the
/// experiment, and after initialization the simulation (Co-Simulation) or
/// the model with its states (Model Exchange).
#[derive(Clone, Copy, Debug)]
pub struct Conveyor {
    pub params: Params,
    pub dof: i32,
    /// The inputs as last set (the valve command clamped).
    pub inputs: Inputs,
    pub clamp_warned: bool,
    pub tolerance: f64,
    pub start_time: f64,
    pub simulation: Option<Simulation>,
    pub exchange: Option<Exchange>,
    /// Outputs at the current time, computed by the first getter after a
    /// change (importers read Reals, Integers and Booleans separately).
    pub(crate) cached_outputs: Option<Outputs>,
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

fn name_of(var: Var) -> String {
    describe::<Conveyor>(var.info().vr)
}

impl Conveyor {
    /// After initialization: parameters are fixed.
    fn initialized(&self) -> bool {
        self.simulation.is_some() || self.exchange.is_some()
    }

    /// The plant of the parameters, checked with the inputs' values (the
    /// parameter set carries the start values of pG_mean and F_N).
    fn plant(&self) -> Result<Plant, String> {
        let dof = dof_of(self.dof).ok_or_else(|| format!("dof = {} must be 1 or 2", self.dof))?;
        let inputs = self.inputs;
        let params = Params { pg_mean: inputs.pg_mean, f_n: inputs.f_n, ..self.params };
        inputs.validate(&params)?;
        let mut plant = Plant::new(params, dof)?;
        plant.set_inputs(inputs);
        Ok(plant)
    }

    /// Fills the cache with the outputs at the current time (at the start
    /// state before initialization).
    fn cache_outputs(&mut self) -> Result<(), String> {
        self.cached_outputs = Some(match (&self.exchange, &self.simulation) {
            (Some(e), _) => e.hybrid.outputs(e.t, &e.x),
            (None, Some(simulation)) => simulation.outputs(),
            (None, None) => {
                let plant = self.plant()?;
                Simulation::with_inputs(plant, self.start_time, self.tolerance, self.inputs).outputs()
            }
        });
        Ok(())
    }

    /// States and derivatives at the current time (the start state before
    /// initialization).
    fn state_values(&self) -> Result<StateValues, String> {
        let (hybrid, t, x) = match (&self.exchange, &self.simulation) {
            (Some(e), _) => (e.hybrid, e.t, e.x),
            (None, Some(simulation)) => {
                let (hybrid, x) = simulation.hybrid_view();
                (hybrid, simulation.time(), x)
            }
            (None, None) => {
                let (hybrid, x) = Hybrid::new(self.plant()?, self.start_time, self.inputs.valve_command);
                (hybrid, self.start_time, x)
            }
        };
        Ok(StateValues { t, x, dx: hybrid.derivatives(t, &x), z: hybrid.event_indicators(&x) })
    }

    /// Reads variables of `kind` into `values` via `read`.
    fn get<T>(
        &mut self,
        kind: Kind,
        vrs: &[u32],
        values: &mut [T],
        read: fn(Slot, &Conveyor, Option<&Outputs>, Option<&StateValues>) -> T,
    ) -> Result<(), GetError> {
        // The outputs are computed once, into the cache, on the first one asked for.
        let mut states: Option<StateValues> = None;
        for (vr, value) in vrs.iter().zip(values.iter_mut()) {
            let var = match Var::from_vr(*vr) {
                Some(var) if var.info().kind == kind => var,
                _ => return Err(GetError::NotOfKind(*vr)),
            };
            let slot = slot(var);
            if matches!(slot, Slot::State(_) | Slot::Derivative(_) | Slot::EventIndicator(_) | Slot::Time)
                && states.is_none()
            {
                match self.state_values() {
                    Ok(values) => states = Some(values),
                    Err(reason) => return Err(GetError::Failed(cannot_compute(var, &reason))),
                }
            }
            if matches!(slot, Slot::RealOutput(_) | Slot::BooleanOutput(_) | Slot::IntegerOutput(_))
                && self.cached_outputs.is_none()
            {
                if let Err(reason) = self.cache_outputs() {
                    return Err(GetError::Failed(cannot_compute(var, &reason)));
                }
            }
            *value = read(slot, self, self.cached_outputs.as_ref(), states.as_ref());
        }
        Ok(())
    }

    /// F_N < 0 (the conveyor lifts off its guides, e.g. in a bump) is
    /// clamped to 0 with a warning, as the valve command is.
    fn clamp_normal_force(cx: &Context, value: f64, status: &mut Status) -> f64 {
        if value >= 0.0 {
            return value;
        }
        *status = (*status).max(Status::Warning);
        if cx.first_time(NORMAL_FORCE_CLAMPED) {
            let message = format!("F_N = {value} is negative and is clamped to 0: no friction while the conveyor lifts off its guides (said once per instance)");
            cx.log_to(Status::Warning, Category::Warning, &message);
        }
        0.0
    }

    /// Stores the inputs and hands them to the simulation, if there is one.
    fn apply_inputs(&mut self, cx: &Context, inputs: Inputs) {
        self.inputs = inputs;
        if let Some(simulation) = &mut self.simulation {
            simulation.set_inputs(inputs);
        }
        let held = cx.phase == Phase::ContinuousTimeMode;
        if let Some(e) = &mut self.exchange {
            if e.hybrid.mode().valve.command != inputs.valve_command && !held {
                e.hybrid.set_valve_command(e.t, &e.x, inputs.valve_command);
            }
            e.hybrid.set_inputs(inputs);
        }
    }

    fn set_valve_command(&mut self, cx: &Context, value: f64) -> Status {
        let clamped = value.clamp(-1.0, 1.0);
        let mut status = Status::Ok;
        if clamped != value {
            status = Status::Warning;
            if !self.clamp_warned {
                self.clamp_warned = true;
                cx.log_to(Status::Warning,
                    Category::Warning,
                    &format!("valve_command = {value} is outside [-1, 1] and is clamped to {clamped} (said once per instance)"),
                );
            }
        }
        if cx.phase == Phase::ContinuousTimeMode {
            // FMI changes discrete inputs in Event Mode only; tools set them
            // in Continuous-Time Mode too. The command is held and applied at
            // the next event, which fmi2CompletedIntegratorStep asks for.
            if clamped != self.inputs.valve_command {
                let message = format!(
                    "valve_command = {clamped} set in Continuous-Time Mode at t = {}: held until the next event",
                    self.exchange.map_or(f64::NAN, |e| e.t)
                );
                cx.log_to(Status::Ok, Category::Events, &message);
            }
            self.inputs.valve_command = clamped;
            return status;
        }
        self.apply_inputs(cx, Inputs { valve_command: clamped, ..self.inputs });
        status
    }

    /// [`Simulation::advance`], logging the events on the way and the solver's work.
    #[inline(never)]
    fn advance_logged(&mut self, cx: &Context, target: f64, stop_at_event: bool) -> Result<f64, SimulationError> {
        let log_events = cx.wants(Category::Events);
        let mut events: Vec<Event> = Vec::new();
        let simulation = self.simulation.as_mut().expect("checked by the caller");
        let result = simulation.advance(target, stop_at_event, &mut |event| {
            if log_events {
                events.push(event);
            }
        });
        for event in events {
            cx.log_to(Status::Ok, Category::Events, &describe_event(event));
        }
        let simulation = self.simulation.as_ref().expect("checked by the caller");
        if cx.enabled(SOLVER_STATISTICS) {
            let stats = simulation.stats();
            cx.log(Status::Ok,
                SOLVER_STATISTICS,
                &format!(
                    "t = {target}: {} steps accepted, {} rejected, {} right-hand sides, {} Jacobians, {} LU, {} events; integrator at {}",
                    stats.accepted_steps,
                    stats.rejected_steps,
                    stats.rhs_evaluations,
                    stats.jacobian_evaluations,
                    stats.lu_factorizations,
                    stats.events,
                    simulation.integrator_time()
                ),
            );
        }
        result
    }

    /// The model with its states, also before initialization (at rest at
    /// the start time, with the parameters set so far).
    fn exchange_now(&self) -> Result<Exchange, String> {
        if let Some(exchange) = self.exchange {
            return Ok(exchange);
        }
        let (hybrid, x) = Hybrid::new(self.plant()?, self.start_time, self.inputs.valve_command);
        Ok(Exchange { hybrid, t: self.start_time, x })
    }

    fn exchange_for(&self) -> Result<Exchange, String> {
        self.exchange_now().map_err(|reason| format!("invalid parameters: {reason}"))
    }

    fn exchange_mut(&mut self) -> Result<&mut Exchange, String> {
        self.exchange.as_mut().ok_or_else(|| "no model (internal state error)".to_string())
    }
}

#[cold]
#[inline(never)]
fn cannot_compute(var: Var, reason: &str) -> String {
    format!("cannot compute {}: {reason}", name_of(var))
}

impl Engine for Conveyor {
    const MODEL_IDENTIFIER: &'static str = MODEL_IDENTIFIER;
    const GUID: &'static str = GUID;
    const LOG_CATEGORIES: &'static [&'static str] = &LOG_CATEGORIES;
    const STATE_FORMAT: u64 = state::FORMAT_VERSION;
    const DEFAULT_TOLERANCE: f64 = DEFAULT_TOLERANCE;
    const OUTPUT_DERIVATIVE_ORDER: i32 = 1;

    #[inline]
    fn variable(vr: u32) -> Option<&'static Variable> {
        Var::from_vr(vr).map(|var| &TABLE[var as usize])
    }

    fn new() -> Self {
        let (params, dof) = start_params();
        Conveyor {
            params,
            dof,
            inputs: start_inputs(),
            clamp_warned: false,
            tolerance: DEFAULT_TOLERANCE,
            start_time: 0.0,
            simulation: None,
            exchange: None,
            cached_outputs: None,
        }
    }

    fn get_real(&mut self, vrs: &[u32], values: &mut [f64]) -> Result<(), GetError> {
        self.get(Kind::Real, vrs, values, |slot, engine, outputs, states| match slot {
            Slot::RealParameter(field) => *field(&mut engine.params.clone()),
            Slot::Calculated(compute) => compute(&engine.params),
            Slot::ValveCommand => engine.inputs.valve_command,
            Slot::Input(field) => *field(&mut engine.inputs.clone()),
            Slot::RealOutput(read) => read(outputs.expect(COMPUTED)),
            Slot::State(i) => states.expect(COMPUTED).x[i],
            Slot::Derivative(i) => states.expect(COMPUTED).dx[i],
            Slot::EventIndicator(i) => states.expect(COMPUTED).z[i],
            Slot::Time => states.expect(COMPUTED).t,
            _ => unreachable!("kinds are checked by `get`"),
        })
    }

    fn get_integer(&mut self, vrs: &[u32], values: &mut [i32]) -> Result<(), GetError> {
        self.get(Kind::Integer, vrs, values, |slot, engine, outputs, _| match slot {
            Slot::Dof => engine.dof,
            Slot::IntegerParameter(field) => *field(&mut engine.params.clone()),
            Slot::IntegerOutput(read) => {
                read(outputs.expect(COMPUTED)).clamp(i64::from(i32::MIN), i64::from(i32::MAX)) as i32
            }
            _ => unreachable!("kinds are checked by `get`"),
        })
    }

    fn get_boolean(&mut self, vrs: &[u32], values: &mut [bool]) -> Result<(), GetError> {
        self.get(Kind::Boolean, vrs, values, |slot, _, outputs, _| match slot {
            Slot::BooleanOutput(read) => read(outputs.expect(COMPUTED)),
            _ => unreachable!("kinds are checked by `get`"),
        })
    }

    fn set_real(&mut self, cx: &Context, vr: u32, value: f64) -> Result<Status, String> {
        self.cached_outputs = None;
        let var = Var::from_vr(vr).expect("checked by the shell");
        let mut status = Status::Ok;
        match slot(var) {
            Slot::RealParameter(field) => *field(&mut self.params) = value,
            Slot::ValveCommand => status = self.set_valve_command(cx, value),
            Slot::Input(field) => {
                let mut inputs = self.inputs;
                let value = if var == Var::F_N { Self::clamp_normal_force(cx, value, &mut status) } else { value };
                *field(&mut inputs) = value;
                // Conditions between variables (pG_mean > pG_amp) wait for
                // exitInitializationMode, when all are set; after it
                // pG_amp is fixed and each input is checked as it comes.
                if self.initialized() {
                    if let Err(reason) = inputs.validate(&self.params) {
                        return Err(format!("{}: {reason}", name_of(var)));
                    }
                }
                self.apply_inputs(cx, inputs);
            }
            _ => unreachable!("the shell admits only real parameters and inputs"),
        }
        Ok(status)
    }

    fn set_integer(&mut self, _: &Context, vr: u32, value: i32) -> Result<Status, String> {
        self.cached_outputs = None;
        match slot(Var::from_vr(vr).expect("checked by the shell")) {
            Slot::Dof => {
                if dof_of(value).is_none() {
                    return Err(format!("dof = {value} must be 1 or 2"));
                }
                self.dof = value;
            }
            Slot::IntegerParameter(field) => *field(&mut self.params) = value,
            _ => unreachable!("the shell admits only integer parameters"),
        }
        Ok(Status::Ok)
    }

    /// The model has no Boolean parameters or inputs.
    fn set_boolean(&mut self, _: &Context, _: u32, _: bool) -> Result<Status, String> {
        Ok(Status::Ok)
    }

    fn setup_experiment(&mut self, tolerance: f64, start_time: f64) {
        self.cached_outputs = None;
        self.tolerance = tolerance;
        self.start_time = start_time;
    }

    fn initialize(&mut self, cx: &Context, start_time: f64, tolerance: f64) -> Result<(), String> {
        self.cached_outputs = None;
        let plant = self.plant()?;
        // The parameter set keeps the inputs' values at the start, as the
        // plant has them: a restored state rebuilds the same plant.
        self.params = plant.params;
        match cx.interface {
            Interface::CoSimulation => {
                self.simulation = Some(Simulation::with_inputs(plant, start_time, tolerance, self.inputs));
            }
            Interface::ModelExchange => {
                let (hybrid, x) = Hybrid::new(plant, start_time, self.inputs.valve_command);
                self.exchange = Some(Exchange { hybrid, t: start_time, x });
            }
        }
        Ok(())
    }

    /// Logging is out of line: a master that steps at 1 ms calls this
    /// thousands of times per integrator step.
    #[inline]
    fn step(&mut self, cx: &Context, t: f64, h: f64, stop_at_event: bool) -> Result<f64, StepFailure> {
        self.cached_outputs = None;
        let target = t + h;
        let result = if cx.wants(Category::Events) || cx.enabled(SOLVER_STATISTICS) {
            if self.simulation.is_none() {
                return Err(StepFailure { reached: t, reason: "no simulation (internal state error)".into() });
            }
            self.advance_logged(cx, target, stop_at_event)
        } else {
            let Some(simulation) = self.simulation.as_mut() else {
                return Err(StepFailure { reached: t, reason: "no simulation (internal state error)".into() });
            };
            simulation.advance(target, stop_at_event, &mut |_| {})
        };
        result.map_err(|error| {
            let reached = self.simulation.as_ref().map_or(t, Simulation::time);
            StepFailure { reached, reason: error.to_string() }
        })
    }

    fn stopped_at_event(&self) -> bool {
        self.simulation.as_ref().is_some_and(|s| s.last_event_time() == Some(s.time()))
    }

    /// d/dt of continuous outputs at the communication time (order 1),
    /// along the trajectory of the integrator's dense output.
    fn output_derivatives(&mut self, vrs: &[u32], values: &mut [f64]) -> Result<(), String> {
        let Some(simulation) = self.simulation.as_ref() else {
            return Err("no simulation (internal state error)".into());
        };
        let t = simulation.time();
        let (hybrid, x) = simulation.hybrid_view();
        let (before, after, h) = hybrid.outputs_around(t, &x);
        for (&vr, value) in vrs.iter().zip(values.iter_mut()) {
            let var = Var::from_vr(vr).expect("checked by the shell");
            let Slot::RealOutput(read) = slot(var) else {
                return Err(format!("{} is no Real output", name_of(var)));
            };
            *value = (read(&after) - read(&before)) / (2.0 * h);
        }
        Ok(())
    }

    fn encode(&self, w: &mut Writer) {
        state::encode(self, w);
    }

    fn decode(r: &mut Reader, envelope: &Envelope) -> Result<Self, DecodeError> {
        state::decode(r, envelope)
    }
}

impl ExchangeEngine for Conveyor {
    const CONTINUOUS_STATES: usize = NX;
    const EVENT_INDICATORS: usize = NZ;

    fn state_name(index: usize) -> &'static str {
        CONTINUOUS_STATES[index].info().name
    }

    fn set_time(&mut self, t: f64) -> Result<(), String> {
        self.cached_outputs = None;
        self.exchange_mut()?.t = t;
        Ok(())
    }

    fn set_continuous_states(&mut self, x: &[f64]) -> Result<(), String> {
        self.cached_outputs = None;
        self.exchange_mut()?.x.copy_from_slice(x);
        Ok(())
    }

    fn continuous_states(&self, out: &mut [f64]) -> Result<(), String> {
        out.copy_from_slice(&self.exchange_for()?.x);
        Ok(())
    }

    fn derivatives(&self, _: &Context, out: &mut [f64]) -> Result<(), Refusal> {
        let e = self.exchange_for()?;
        let dx = e.hybrid.derivatives(e.t, &e.x);
        if let Some(i) = dx.iter().position(|v| !v.is_finite()) {
            let name = CONTINUOUS_STATES[i].info().name;
            let message = format!("der({name}) is not finite at t = {} with the states set: try a smaller step", e.t);
            return Err(Refusal::Discard(message));
        }
        out.copy_from_slice(&dx);
        Ok(())
    }

    fn event_indicators(&self, out: &mut [f64]) -> Result<(), String> {
        let e = self.exchange_for()?;
        out.copy_from_slice(&e.hybrid.event_indicators(&e.x));
        Ok(())
    }

    fn nominals(&self, out: &mut [f64]) -> Result<(), String> {
        out.copy_from_slice(&self.exchange_for()?.hybrid.nominals());
        Ok(())
    }

    /// The event iteration: new zone and spool segment at the current time.
    /// One pass settles every discrete state, so no second one is needed.
    fn update_discrete_states(&mut self, cx: &Context) -> Result<EventInfo, String> {
        self.cached_outputs = None;
        let held = self.inputs.valve_command;
        let exchange = self.exchange_mut()?;
        let t = exchange.t;
        if exchange.hybrid.mode().valve.command != held {
            // A command set in Continuous-Time Mode: the spool starts now.
            exchange.hybrid.set_valve_command(t, &exchange.x, held);
        }
        let update = exchange.hybrid.update(t, &mut exchange.x);
        let mode = *exchange.hybrid.mode();
        let passes = exchange.hybrid.plant().cross.passes(mode.zone);
        if update.spool_kink {
            let valve = mode.valve;
            let event = if valve.is_moving() {
                Event::ValveCrossesCentre { t, backward: valve.command < 0.0 }
            } else {
                Event::ValveAtRest { t, opening: valve.u0, centred: valve.is_centred() }
            };
            cx.log_to(Status::Ok, Category::Events, &describe_event(event));
        }
        if update.zone_changed {
            let event = Event::Zone { t, engaged: Cross::is_engaged(mode.zone), passes };
            cx.log_to(Status::Ok, Category::Events, &describe_event(event));
        }
        Ok(EventInfo {
            // Also where the right-hand side jumps: importers restart their
            // integrators on this flag only (fmusim's CVODE loop does so).
            values_of_continuous_states_changed: update.states_changed || update.restart,
            next_event_time: update.next_time_event,
            ..EventInfo::QUIET
        })
    }

    /// A step end asks for an event only to apply a valve command held
    /// since Continuous-Time Mode.
    fn event_pending(&self) -> bool {
        let held = self.inputs.valve_command;
        self.exchange.is_some_and(|e| e.hybrid.mode().valve.command != held)
    }

    /// With the knowns among the continuous states and the continuous
    /// inputs. For the derivatives the states' part comes from the analytic
    /// Jacobian; the inputs' part, and every other unknown (outputs,
    /// states), from a central difference along dv_known.
    fn directional_derivative(
        &self,
        unknowns: &[u32],
        knowns: &[u32],
        dv_known: &[f64],
        dv_unknown: &mut [f64],
    ) -> Result<(), String> {
        let mut direction: States = [0.0; NX];
        let mut input_direction: Vec<(InputField, f64)> = Vec::new();
        for (&vr, &dv) in knowns.iter().zip(dv_known) {
            let var = Var::from_vr(vr).expect("checked by the shell");
            match (CONTINUOUS_STATES.iter().position(|&s| s == var), slot(var)) {
                (Some(i), _) => direction[i] += dv,
                (None, Slot::Input(field)) => input_direction.push((field, dv)),
                _ => return Err(format!("{} is neither a continuous state nor a continuous input", name_of(var))),
            }
        }
        let e = self.exchange_for()?;
        let mut wanted: Vec<Slot> = Vec::with_capacity(unknowns.len());
        for &vr in unknowns {
            let var = Var::from_vr(vr).expect("checked by the shell");
            let slot = slot(var);
            if !matches!(slot, Slot::RealOutput(_) | Slot::State(_) | Slot::Derivative(_)) {
                return Err(format!("{} is no output, state or derivative", name_of(var)));
            }
            wanted.push(slot);
        }
        // Steps of 1e-7 relative along the direction: of the states' nominals,
        // of the inputs' magnitudes (at least 1 in their unit).
        let nominals = e.hybrid.nominals();
        let inputs = e.hybrid.plant().inputs;
        let state_size = (0..NX).map(|i| (direction[i] / nominals[i]).abs()).fold(0.0, f64::max);
        let input_size = input_direction
            .iter()
            .map(|&(field, dv)| (dv / field(&mut inputs.clone()).abs().max(1.0)).abs())
            .fold(0.0, f64::max);
        let size = state_size.max(input_size);
        let h = if size > 0.0 { 1e-7 / size } else { 0.0 };
        let shifted = |sign: f64, with_states: bool| -> (Hybrid, States) {
            let mut hybrid = e.hybrid;
            let mut moved = inputs;
            for &(field, dv) in &input_direction {
                *field(&mut moved) += sign * h * dv;
            }
            hybrid.set_inputs(moved);
            let scale = if with_states { sign * h } else { 0.0 };
            (hybrid, std::array::from_fn(|i| e.x[i] + scale * direction[i]))
        };
        let (up, down) = (shifted(1.0, true), shifted(-1.0, true));
        let (out_up, out_down) = (up.0.outputs(e.t, &up.1), down.0.outputs(e.t, &down.1));
        // Derivatives: the states' part exactly, the inputs' part by differences.
        let jacobian = e.hybrid.jacobian(e.t, &e.x);
        let (inputs_up, inputs_down) = (shifted(1.0, false), shifted(-1.0, false));
        let (dx_up, dx_down) = if input_direction.is_empty() || h == 0.0 {
            ([0.0; NX], [0.0; NX])
        } else {
            (inputs_up.0.derivatives(e.t, &e.x), inputs_down.0.derivatives(e.t, &e.x))
        };
        let difference = |a: f64, b: f64| if h > 0.0 { (a - b) / (2.0 * h) } else { 0.0 };
        for (slot, value) in wanted.iter().zip(dv_unknown.iter_mut()) {
            *value = match *slot {
                Slot::Derivative(row) => {
                    let states: f64 = (0..NX).map(|col| jacobian[(row, col)] * direction[col]).sum();
                    states + difference(dx_up[row], dx_down[row])
                }
                Slot::State(i) => direction[i],
                Slot::RealOutput(read) => difference(read(&out_up), read(&out_down)),
                _ => unreachable!("checked above"),
            };
        }
        Ok(())
    }
}

pub fn describe_event(event: Event) -> String {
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
