//! The Model Exchange calls of an instance: time, continuous states,
//! derivatives, event indicators, the event iteration and directional
//! derivatives. The importer integrates; the engine's [`Hybrid`] view of the
//! model answers.

use super::{describe_event, Call, CallResult, Category, Exchange, Instance, Interface, Status};
use crate::hybrid::{Hybrid, States, NX, NZ};
use crate::model::maltese_cross::Cross;
use crate::model::Inputs;
use crate::simulation::Event;
use crate::variables::{slot, Kind, Slot, CONTINUOUS_STATES};

/// How a continuous input is reached in the inputs.
type InputField = fn(&mut Inputs) -> &mut f64;

/// What `fmi2NewDiscreteStates` reports.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EventInfo {
    pub new_discrete_states_needed: bool,
    pub terminate_simulation: bool,
    pub nominals_of_continuous_states_changed: bool,
    pub values_of_continuous_states_changed: bool,
    pub next_event_time: Option<f64>,
}

impl Instance {
    /// The model with its states, also before initialization (at rest at
    /// the start time, with the parameters set so far).
    fn exchange_now(&self) -> Result<Exchange, String> {
        if let Some(exchange) = self.state.exchange {
            return Ok(exchange);
        }
        let (hybrid, x) = Hybrid::new(self.plant()?, self.state.start_time, self.state.inputs.valve_command);
        Ok(Exchange { hybrid, t: self.state.start_time, x })
    }

    fn exchange_for(&mut self, call: Call) -> CallResult<Exchange> {
        match self.exchange_now() {
            Ok(exchange) => Ok(exchange),
            Err(reason) => Err(self.fail(call, &format!("invalid parameters: {reason}"))),
        }
    }

    fn exchange_mut(&mut self, call: Call) -> CallResult<&mut Exchange> {
        if self.state.exchange.is_none() {
            return Err(self.fail(call, "no model (internal state error)"));
        }
        Ok(self.state.exchange.as_mut().expect("checked above"))
    }

    /// Checks the length the importer passed against the model's.
    fn check_length(&mut self, call: Call, what: &str, n: usize, expected: usize) -> CallResult<()> {
        if n == expected {
            return Ok(());
        }
        Err(self.fail(call, &format!("{what} = {n}, but the FMU has {expected}")))
    }

    pub fn enter_event_mode(&mut self) -> CallResult<()> {
        self.check(Call::EnterEventMode)?;
        self.state.phase = super::Phase::EventMode;
        Ok(())
    }

    pub fn enter_continuous_time_mode(&mut self) -> CallResult<()> {
        self.check(Call::EnterContinuousTimeMode)?;
        self.state.phase = super::Phase::ContinuousTimeMode;
        Ok(())
    }

    /// The event iteration: new zone and spool segment at the current time.
    /// One pass settles every discrete state, so no second one is needed.
    pub fn new_discrete_states(&mut self) -> CallResult<EventInfo> {
        let call = Call::NewDiscreteStates;
        self.check(call)?;
        self.cached_outputs = None;
        let held = self.state.inputs.valve_command;
        let exchange = self.exchange_mut(call)?;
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
            self.log(Status::Ok, Category::Events, &describe_event(event));
        }
        if update.zone_changed {
            let event = Event::Zone { t, engaged: Cross::is_engaged(mode.zone), passes };
            self.log(Status::Ok, Category::Events, &describe_event(event));
        }
        Ok(EventInfo {
            new_discrete_states_needed: false,
            terminate_simulation: false,
            nominals_of_continuous_states_changed: false,
            // Also where the right-hand side jumps: importers restart their
            // integrators on this flag only (fmusim's CVODE loop does so).
            values_of_continuous_states_changed: update.states_changed || update.restart,
            next_event_time: update.next_time_event,
        })
    }

    /// A step end asks for an event only to apply a valve command held
    /// since Continuous-Time Mode. Returns (enterEventMode, terminateSimulation).
    pub fn completed_integrator_step(&mut self) -> CallResult<(bool, bool)> {
        self.check(Call::CompletedIntegratorStep)?;
        let held = self.state.inputs.valve_command;
        let pending = self.state.exchange.is_some_and(|e| e.hybrid.mode().valve.command != held);
        Ok((pending, false))
    }

    pub fn set_time(&mut self, t: f64) -> CallResult<()> {
        let call = Call::SetTime;
        self.check(call)?;
        if !t.is_finite() {
            return Err(self.fail(call, &format!("time = {t} is not finite")));
        }
        self.cached_outputs = None;
        self.exchange_mut(call)?.t = t;
        Ok(())
    }

    pub fn set_continuous_states(&mut self, x: &[f64]) -> CallResult<()> {
        let call = Call::SetContinuousStates;
        self.check(call)?;
        self.check_length(call, "nx", x.len(), NX)?;
        if let Some(i) = x.iter().position(|v| !v.is_finite()) {
            let name = CONTINUOUS_STATES[i].info().name;
            return Err(self.fail(call, &format!("state {i} ({name}) = {} is not finite; no state was set", x[i])));
        }
        self.cached_outputs = None;
        self.exchange_mut(call)?.x.copy_from_slice(x);
        Ok(())
    }

    pub fn get_continuous_states(&mut self, out: &mut [f64]) -> CallResult<()> {
        let call = Call::GetContinuousStates;
        self.check(call)?;
        self.check_length(call, "nx", out.len(), NX)?;
        out.copy_from_slice(&self.exchange_for(call)?.x);
        Ok(())
    }

    pub fn get_derivatives(&mut self, out: &mut [f64]) -> CallResult<()> {
        let call = Call::GetDerivatives;
        self.check(call)?;
        self.check_length(call, "nx", out.len(), NX)?;
        let e = self.exchange_for(call)?;
        let dx = e.hybrid.derivatives(e.t, &e.x);
        if let Some(i) = dx.iter().position(|v| !v.is_finite()) {
            let name = CONTINUOUS_STATES[i].info().name;
            let message = format!("der({name}) is not finite at t = {} with the states set: try a smaller step", e.t);
            self.log(Status::Discard, Category::Discard, &format!("{}: {message}", self.call_name(call)));
            return Err(Status::Discard);
        }
        out.copy_from_slice(&dx);
        Ok(())
    }

    pub fn get_event_indicators(&mut self, out: &mut [f64]) -> CallResult<()> {
        let call = Call::GetEventIndicators;
        self.check(call)?;
        self.check_length(call, "ni", out.len(), NZ)?;
        let e = self.exchange_for(call)?;
        out.copy_from_slice(&e.hybrid.event_indicators(&e.x));
        Ok(())
    }

    pub fn get_nominals_of_continuous_states(&mut self, out: &mut [f64]) -> CallResult<()> {
        let call = Call::GetNominalsOfContinuousStates;
        self.check(call)?;
        self.check_length(call, "nx", out.len(), NX)?;
        out.copy_from_slice(&self.exchange_for(call)?.hybrid.nominals());
        Ok(())
    }

    /// dv_unknown = ∂unknown/∂known · dv_known, with the knowns among the
    /// continuous states and the continuous inputs. For the derivatives the
    /// states' part comes from the analytic Jacobian; the inputs' part, and
    /// every other unknown (outputs, states), from a central difference along
    /// dv_known.
    pub fn directional_derivative(
        &mut self,
        unknowns: &[u32],
        knowns: &[u32],
        dv_known: &[f64],
        dv_unknown: &mut [f64],
    ) -> CallResult<()> {
        let call = Call::GetDirectionalDerivative;
        if self.interface() == Interface::CoSimulation {
            return Err(self.unsupported(call));
        }
        self.check(call)?;
        let mut direction: States = [0.0; NX];
        let mut input_direction: Vec<(InputField, f64)> = Vec::new();
        for (&vr, &dv) in knowns.iter().zip(dv_known) {
            let var = self.lookup(call, vr, Kind::Real)?;
            if !dv.is_finite() {
                return Err(self.fail(call, &format!("dvKnown for {} = {dv} is not finite", Self::describe(var))));
            }
            match (CONTINUOUS_STATES.iter().position(|&s| s == var), slot(var)) {
                (Some(i), _) => direction[i] += dv,
                (None, Slot::Input(field)) => input_direction.push((field, dv)),
                _ => {
                    let message =
                        format!("{} is neither a continuous state nor a continuous input", Self::describe(var));
                    return Err(self.fail(call, &message));
                }
            }
        }
        let e = self.exchange_for(call)?;
        let mut wanted: Vec<Slot> = Vec::with_capacity(unknowns.len());
        for &vr in unknowns {
            let var = self.lookup(call, vr, Kind::Real)?;
            let slot = slot(var);
            if !matches!(slot, Slot::RealOutput(_) | Slot::State(_) | Slot::Derivative(_)) {
                let message = format!("{} is no output, state or derivative", Self::describe(var));
                return Err(self.fail(call, &message));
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
