//! The Co-Simulation calls of an instance: the step (with FMI 3.0's early
//! return at events), its failure, the status queries and the outputs'
//! derivatives. The engine's [`Simulation`] integrates.

use super::{describe_event, Call, CallResult, Category, Instance, Phase, Status};
use crate::simulation::{Event, Simulation, SimulationError};
use crate::variables::{slot, Kind, Slot, Variability};

impl Instance {
    /// The co-simulation step from `current` to `current + step`; with
    /// `stop_at_event` it ends early at the first event on the way. Returns
    /// the time reached. Logging and failures are out of line: a master that
    /// steps at 1 ms calls this thousands of times per integrator step.
    pub fn do_step(&mut self, current: f64, step: f64, stop_at_event: bool) -> CallResult<f64> {
        let call = Call::DoStep;
        self.check(call)?;
        self.cached_outputs = None;
        let Some(now) = self.state.simulation.as_ref().map(Simulation::time) else {
            return Err(self.fail(call, "no simulation (internal state error)"));
        };
        // Masters accumulate t += h in floating point; accept their rounding.
        let on_time = current.is_finite() && (current - now).abs() <= 1e-9 * now.abs().max(1.0);
        if !(step.is_finite() && step > 0.0 && on_time) {
            return Err(self.refuse_step(current, step, now));
        }
        let target = current + step;
        let result = if self.category_on(Category::Events) || self.category_on(Category::SolverStatistics) {
            self.advance_logged(target, stop_at_event)
        } else {
            let simulation = self.state.simulation.as_mut().expect("checked above");
            simulation.advance(target, stop_at_event, &mut |_| {})
        };
        match result {
            Ok(reached) => {
                self.state.last_successful_time = reached;
                Ok(reached)
            }
            Err(error) => Err(self.step_failed(current, target, error)),
        }
    }

    #[cold]
    #[inline(never)]
    fn refuse_step(&mut self, current: f64, step: f64, now: f64) -> Status {
        let message = if !(step.is_finite() && step > 0.0) {
            format!("communicationStepSize = {step} must be finite and > 0")
        } else {
            format!("currentCommunicationPoint = {current} is not the instance's time {now}")
        };
        self.fail(Call::DoStep, &message)
    }

    /// [`Simulation::advance`], logging the events on the way and the solver's work.
    #[inline(never)]
    fn advance_logged(&mut self, target: f64, stop_at_event: bool) -> Result<f64, SimulationError> {
        let log_events = self.category_on(Category::Events);
        let mut events: Vec<Event> = Vec::new();
        let simulation = self.state.simulation.as_mut().expect("checked by the caller");
        let result = simulation.advance(target, stop_at_event, &mut |event| {
            if log_events {
                events.push(event);
            }
        });
        for event in events {
            self.log(Status::Ok, Category::Events, &describe_event(event));
        }
        let simulation = self.state.simulation.as_ref().expect("checked by the caller");
        if self.category_on(Category::SolverStatistics) {
            let stats = simulation.stats();
            self.log(
                Status::Ok,
                Category::SolverStatistics,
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

    #[cold]
    #[inline(never)]
    fn step_failed(&mut self, current: f64, target: f64, error: SimulationError) -> Status {
        let simulation = self.state.simulation.as_ref().expect("checked by the caller");
        self.state.last_successful_time = simulation.time();
        self.log(
            Status::Discard,
            Category::Discard,
            &format!(
                "{}: the step from {current} to {target} failed: {error}; the last successful time is {}. Restore a saved state to go on.",
                self.call_name(Call::DoStep),
                self.state.last_successful_time
            ),
        );
        self.state.phase = Phase::StepFailed;
        Status::Discard
    }

    /// d/dt of continuous outputs at the communication time (order 1 only),
    /// along the trajectory of the integrator's dense output.
    pub fn output_derivatives(&mut self, vrs: &[u32], orders: &[i32], values: &mut [f64]) -> CallResult<()> {
        let call = Call::GetRealOutputDerivatives;
        self.check(call)?;
        let Some(simulation) = self.state.simulation.as_ref() else {
            return Err(self.fail(call, "no simulation (internal state error)"));
        };
        let t = simulation.time();
        let (hybrid, x) = simulation.hybrid_view();
        let (before, after, h) = hybrid.outputs_around(t, &x);
        for ((&vr, &order), value) in vrs.iter().zip(orders).zip(values.iter_mut()) {
            let var = self.lookup(call, vr, Kind::Real)?;
            let Slot::RealOutput(read) = slot(var) else {
                return Err(self.fail(call, &format!("{} is no Real output", Self::describe(var))));
            };
            if var.info().variability != Variability::Continuous {
                return Err(self.fail(call, &format!("{} is not continuous", Self::describe(var))));
            }
            if order != 1 {
                let message = format!("order {order} for {}: this FMU provides order 1", Self::describe(var));
                return Err(self.fail(call, &message));
            }
            *value = (read(&after) - read(&before)) / (2.0 * h);
        }
        Ok(())
    }

    /// A co-simulation whose last step ended on an event (the engine has
    /// handled it; an importer may now react in Event Mode).
    pub fn stopped_at_event(&self) -> bool {
        self.state.simulation.as_ref().is_some_and(|s| s.last_event_time() == Some(s.time()))
    }

    pub(crate) fn last_successful_time_unchecked(&self) -> f64 {
        self.state.last_successful_time
    }

    /// fmi2LastSuccessfulTime.
    pub fn last_successful_time(&mut self) -> CallResult<f64> {
        self.check(Call::GetStatus)?;
        Ok(self.state.last_successful_time)
    }

    /// fmi2Terminated: after a failed step the simulation cannot go on.
    pub fn terminated(&mut self) -> CallResult<bool> {
        self.check(Call::GetStatus)?;
        Ok(self.state.phase == Phase::StepFailed)
    }

    /// fmi2DoStepStatus and the other status kinds nothing here provides:
    /// fmi2Discard, the instance goes on (FMI 2.0 §4.2.3).
    pub fn status_not_available(&mut self, function: &str, kind: &str) -> Status {
        if let Err(status) = self.check(Call::GetStatus) {
            return status;
        }
        let message = format!("{function}: status kind {kind} is not provided (doStep never returns fmi2Pending)");
        self.log(Status::Discard, Category::Discard, &message);
        Status::Discard
    }
}
