//! The Model Exchange calls of an instance: time, continuous states,
//! derivatives, event indicators, the event iteration and directional
//! derivatives. The importer integrates; the engine answers.

use super::{describe, Instance};
use crate::engine::{EventInfo, ExchangeEngine, Refusal};
use crate::model::Category;
use crate::variables::Kind;
use crate::{Call, CallResult, Interface, Phase, Status};

impl<E: ExchangeEngine> Instance<E> {
    /// Checks the length the importer passed against the engine's.
    fn check_length(&mut self, call: Call, what: &str, n: usize, expected: usize) -> CallResult<()> {
        if n == expected {
            return Ok(());
        }
        Err(self.fail(call, &format!("{what} = {n}, but the FMU has {expected}")))
    }

    fn answer<T>(&mut self, call: Call, result: Result<T, String>) -> CallResult<T> {
        result.map_err(|reason| self.fail(call, &reason))
    }

    pub fn enter_event_mode(&mut self) -> CallResult<()> {
        self.enter(Call::EnterEventMode, Phase::EventMode)
    }

    pub fn enter_continuous_time_mode(&mut self) -> CallResult<()> {
        self.enter(Call::EnterContinuousTimeMode, Phase::ContinuousTimeMode)
    }

    /// The event iteration at the current time.
    pub fn new_discrete_states(&mut self) -> CallResult<EventInfo> {
        let call = Call::NewDiscreteStates;
        self.check(call)?;
        let (cx, engine) = self.parts();
        let result = engine.update_discrete_states(&cx);
        self.answer(call, result)
    }

    /// Returns (enterEventMode, terminateSimulation).
    pub fn completed_integrator_step(&mut self) -> CallResult<(bool, bool)> {
        self.check(Call::CompletedIntegratorStep)?;
        Ok((self.state.engine.event_pending(), false))
    }

    pub fn set_time(&mut self, t: f64) -> CallResult<()> {
        let call = Call::SetTime;
        self.check(call)?;
        if !t.is_finite() {
            return Err(self.fail(call, &format!("time = {t} is not finite")));
        }
        let result = self.state.engine.set_time(t);
        self.answer(call, result)
    }

    pub fn set_continuous_states(&mut self, x: &[f64]) -> CallResult<()> {
        let call = Call::SetContinuousStates;
        self.check(call)?;
        self.check_length(call, "nx", x.len(), E::CONTINUOUS_STATES)?;
        if let Some(i) = x.iter().position(|v| !v.is_finite()) {
            let name = E::state_name(i);
            return Err(self.fail(call, &format!("state {i} ({name}) = {} is not finite; no state was set", x[i])));
        }
        let result = self.state.engine.set_continuous_states(x);
        self.answer(call, result)
    }

    /// One of the getters of a vector of `n` values.
    fn vector(
        &mut self,
        call: Call,
        what: &str,
        n: usize,
        out: &mut [f64],
        read: fn(&E, &mut [f64]) -> Result<(), String>,
    ) -> CallResult<()> {
        self.check(call)?;
        self.check_length(call, what, out.len(), n)?;
        let result = read(&self.state.engine, out);
        self.answer(call, result)
    }

    pub fn get_continuous_states(&mut self, out: &mut [f64]) -> CallResult<()> {
        self.vector(Call::GetContinuousStates, "nx", E::CONTINUOUS_STATES, out, E::continuous_states)
    }

    pub fn get_event_indicators(&mut self, out: &mut [f64]) -> CallResult<()> {
        self.vector(Call::GetEventIndicators, "ni", E::EVENT_INDICATORS, out, E::event_indicators)
    }

    pub fn get_nominals_of_continuous_states(&mut self, out: &mut [f64]) -> CallResult<()> {
        self.vector(Call::GetNominalsOfContinuousStates, "nx", E::CONTINUOUS_STATES, out, E::nominals)
    }

    pub fn get_derivatives(&mut self, out: &mut [f64]) -> CallResult<()> {
        let call = Call::GetDerivatives;
        self.check(call)?;
        self.check_length(call, "nx", out.len(), E::CONTINUOUS_STATES)?;
        let (cx, engine) = self.parts();
        match engine.derivatives(&cx, out) {
            Ok(()) => Ok(()),
            Err(Refusal::Error(reason)) => Err(self.fail(call, &reason)),
            Err(Refusal::Discard(reason)) => {
                self.log(Status::Discard, Category::Discard, &format!("{}: {reason}", self.call_name(call)));
                Err(Status::Discard)
            }
        }
    }

    /// dv_unknown = ∂unknown/∂known · dv_known (Model Exchange instances only).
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
        for (&vr, &dv) in knowns.iter().zip(dv_known) {
            self.lookup(call, vr, Kind::Real)?;
            if !dv.is_finite() {
                return Err(self.fail(call, &format!("dvKnown for {} = {dv} is not finite", describe::<E>(vr))));
            }
        }
        self.lookup_all(call, unknowns, Kind::Real)?;
        let result = self.state.engine.directional_derivative(unknowns, knowns, dv_known, dv_unknown);
        self.answer(call, result)
    }
}
