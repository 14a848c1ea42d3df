//! One instance of any [`Engine`], in safe Rust: every call checked once on
//! entry against the FMI 2.0 state machine table of its interface (in
//! [`crate::calls`]), value references, types, settability and lengths
//! checked against the model description, logging, and saved states in the
//! shell's envelope. The Co-Simulation calls are here, the Model Exchange
//! calls in [`model_exchange`]. The `extern "C"` layer ([`crate::fmi2`])
//! only converts pointers and calls in here.
//!
//! An FMI 3.0 instance drives the same instance for everything both
//! standards share; it checks its own table first, so an instance of
//! standard FMI 3.0 skips the FMI 2.0 table here.

pub mod fmi3;
pub mod model_exchange;

use std::cell::Cell;

use crate::calls::FATAL_STATE;
use crate::codec::{checksum, DecodeError, Reader, Writer};
use crate::engine::{Context, Engine, Envelope, GetError, StepFailure};
use crate::model::{Category, SHELL_CATEGORIES};
use crate::variables::{Causality, Kind, Variability, Variable};
use crate::{Call, CallResult, Interface, Log, Logger, Phase, Standard, Status};

/// Opens every serialized state of the shell.
const MAGIC: &[u8; 8] = b"FMUSHELL";
/// The envelope's own version (the engine's body has its own).
pub const ENVELOPE_FORMAT: u64 = 2;

/// Everything an FMU state holds: all of the instance but its name and
/// logging.
#[derive(Clone, Debug)]
pub struct Saved<E> {
    pub standard: Standard,
    pub interface: Interface,
    pub phase: Phase,
    pub tolerance: f64,
    pub start_time: f64,
    pub stop_time: Option<f64>,
    /// Co-simulation: the time the last step reached.
    pub last_successful_time: f64,
    pub engine: E,
}

impl<E: Engine> Saved<E> {
    fn fresh(standard: Standard, interface: Interface) -> Self {
        Saved {
            standard,
            interface,
            phase: Phase::Instantiated,
            tolerance: E::DEFAULT_TOLERANCE,
            start_time: 0.0,
            stop_time: None,
            last_successful_time: 0.0,
            engine: E::new(),
        }
    }
}

/// An engine's setter of one type.
type EngineSetter<E, T> = fn(&mut E, &Context, u32, T) -> Result<Status, String>;

/// One instance.
#[derive(Debug)]
pub struct Instance<E> {
    name: String,
    logger: Logger,
    /// The positions of the shell's categories among the engine's.
    categories: [usize; 5],
    /// Messages said once in the instance's life (see [`Context::first_time`]).
    said: Cell<u64>,
    state: Saved<E>,
}

/// "name (value reference vr)", or the bare value reference if unknown.
pub fn describe<E: Engine>(vr: u32) -> String {
    match E::variable(vr) {
        Some(v) => format!("{} (value reference {vr})", v.name),
        None => format!("value reference {vr}"),
    }
}

impl<E: Engine> Instance<E> {
    pub fn new(name: &str, interface: Interface, log: Box<dyn Log>, logging_on: bool) -> Self {
        Self::of_standard(Standard::Fmi2, name, interface, log, logging_on)
    }

    pub fn of_standard(
        standard: Standard,
        name: &str,
        interface: Interface,
        log: Box<dyn Log>,
        logging_on: bool,
    ) -> Self {
        let categories = SHELL_CATEGORIES.map(|c| {
            E::LOG_CATEGORIES.iter().position(|&name| name == c).expect("the build script checks the categories")
        });
        Instance {
            name: name.to_owned(),
            logger: Logger::new(log, logging_on, E::LOG_CATEGORIES),
            categories,
            said: Cell::new(0),
            state: Saved::fresh(standard, interface),
        }
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    pub fn engine(&self) -> &E {
        &self.state.engine
    }

    /// What the engine sees of the instance, and the engine.
    fn parts(&mut self) -> (Context<'_>, &mut E) {
        let s = &mut self.state;
        let cx = Context {
            standard: s.standard,
            interface: s.interface,
            phase: s.phase,
            logger: &self.logger,
            categories: &self.categories,
            said: &self.said,
        };
        (cx, &mut s.engine)
    }

    /// Logs through the importer to one of the shell's categories (errors,
    /// discards and warnings always).
    pub fn log(&self, status: Status, category: Category, message: &str) {
        self.logger.log(status, self.categories[category as usize], message);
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
    pub fn fatal(&mut self, function: &str, message: &str) {
        self.state.phase = Phase::Fatal;
        self.log(Status::Fatal, Category::Fatal, &format!("{function}: internal error: {message}"));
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

    /// For the FMI 3.0 state machine, whose transitions differ from FMI 2.0's.
    pub fn set_phase(&mut self, phase: Phase) {
        self.state.phase = phase;
    }

    /// Checks the call against the phase table of the instance's interface.
    #[inline]
    pub fn check(&mut self, call: Call) -> CallResult<()> {
        if self.state.standard == Standard::Fmi3 {
            // The FMI 3.0 state machine checked its own table before it called in.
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

    /// Answers a function the FMU does not support.
    pub fn unsupported(&mut self, call: Call) -> Status {
        if let Err(status) = self.check(call) {
            return status;
        }
        self.fail(call, "not supported by this FMU (see its capability flags)")
    }

    pub fn set_debug_logging(&mut self, on: bool, categories: &[&str]) -> CallResult<Status> {
        self.check(Call::SetDebugLogging)?;
        let function = self.call_name(Call::SetDebugLogging);
        let warning = self.categories[Category::Warning as usize];
        Ok(self.logger.set_debug_logging(on, categories, function, warning))
    }

    pub fn setup_experiment(&mut self, tolerance: Option<f64>, start: f64, stop: Option<f64>) -> CallResult<()> {
        let call = Call::SetupExperiment;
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
        self.state.tolerance = tolerance.unwrap_or(E::DEFAULT_TOLERANCE);
        self.state.start_time = start;
        self.state.stop_time = stop;
        self.state.engine.setup_experiment(self.state.tolerance, start);
        Ok(())
    }

    pub fn enter_initialization_mode(&mut self) -> CallResult<()> {
        self.enter(Call::EnterInitializationMode, Phase::InitializationMode)
    }

    pub fn exit_initialization_mode(&mut self) -> CallResult<()> {
        let call = Call::ExitInitializationMode;
        self.check(call)?;
        let (start, tolerance) = (self.state.start_time, self.state.tolerance);
        let (cx, engine) = self.parts();
        if let Err(reason) = engine.initialize(&cx, start, tolerance) {
            return Err(self.fail(call, &format!("invalid parameters: {reason}")));
        }
        let s = &mut self.state;
        match s.interface {
            Interface::CoSimulation => {
                s.last_successful_time = start;
                s.phase = Phase::StepComplete;
            }
            Interface::ModelExchange => s.phase = Phase::EventMode,
        }
        Ok(())
    }

    pub fn terminate(&mut self) -> CallResult<()> {
        self.enter(Call::Terminate, Phase::Terminated)
    }

    /// A call whose whole work is to move to `phase`.
    fn enter(&mut self, call: Call, phase: Phase) -> CallResult<()> {
        self.check(call)?;
        self.state.phase = phase;
        Ok(())
    }

    pub fn reset(&mut self) -> CallResult<()> {
        self.check(Call::Reset)?;
        self.state = Saved::fresh(self.state.standard, self.state.interface);
        Ok(())
    }

    /// The variable behind `vr` if it has the getter's or setter's type.
    #[inline]
    fn lookup(&mut self, call: Call, vr: u32, kind: Kind) -> CallResult<&'static Variable> {
        match E::variable(vr) {
            Some(v) if v.kind == kind => Ok(v),
            _ => Err(self.refuse_vr(call, vr, kind)),
        }
    }

    /// Logs why `vr` is not a variable of `kind`.
    #[cold]
    #[inline(never)]
    fn refuse_vr(&mut self, call: Call, vr: u32, kind: Kind) -> Status {
        let message = match E::variable(vr) {
            None => format!("unknown value reference {vr}"),
            Some(v) => format!("{} is {}, not {}", describe::<E>(vr), v.kind.name(), kind.name()),
        };
        self.fail(call, &message)
    }

    /// Checks that every value reference is a variable of `kind`.
    fn lookup_all(&mut self, call: Call, vrs: &[u32], kind: Kind) -> CallResult<()> {
        for &vr in vrs {
            self.lookup(call, vr, kind)?;
        }
        Ok(())
    }

    #[inline]
    fn get<T>(
        &mut self,
        call: Call,
        kind: Kind,
        vrs: &[u32],
        values: &mut [T],
        read: impl FnOnce(&mut E, &[u32], &mut [T]) -> Result<(), GetError>,
    ) -> CallResult<()> {
        self.check(call)?;
        match read(&mut self.state.engine, vrs, values) {
            Ok(()) => Ok(()),
            Err(GetError::NotOfKind(vr)) => Err(self.refuse_vr(call, vr, kind)),
            Err(GetError::Failed(reason)) => Err(self.fail(call, &reason)),
        }
    }

    pub fn get_real(&mut self, vrs: &[u32], values: &mut [f64]) -> CallResult<()> {
        self.get(Call::GetReal, Kind::Real, vrs, values, E::get_real)
    }
    pub fn get_integer(&mut self, vrs: &[u32], values: &mut [i32]) -> CallResult<()> {
        self.get(Call::GetInteger, Kind::Integer, vrs, values, E::get_integer)
    }
    pub fn get_boolean(&mut self, vrs: &[u32], values: &mut [bool]) -> CallResult<()> {
        self.get(Call::GetBoolean, Kind::Boolean, vrs, values, E::get_boolean)
    }

    /// Checks that a variable may be set now (FMI 2.0 §2.2.7): fixed
    /// parameters before initialization ends, tunable ones and inputs also
    /// after it, nothing else ever.
    fn settable(&mut self, call: Call, vr: u32, variable: &Variable) -> CallResult<()> {
        let initialized = !matches!(self.state.phase, Phase::Instantiated | Phase::InitializationMode);
        match (variable.causality, variable.variability) {
            (Causality::Parameter, Variability::Fixed) if initialized => Err(self.fail(
                call,
                &format!("{} is a fixed parameter and cannot be set after initialization", describe::<E>(vr)),
            )),
            (Causality::Parameter, _) | (Causality::Input, _) => Ok(()),
            (causality, _) => {
                let message = format!(
                    "{} is {causality:?} and cannot be set: only parameters and inputs can be set",
                    describe::<E>(vr)
                );
                Err(self.fail(call, &message))
            }
        }
    }

    fn set<T: Copy>(
        &mut self,
        call: Call,
        kind: Kind,
        vrs: &[u32],
        values: &[T],
        write: EngineSetter<E, T>,
        refuse_value: fn(T) -> Option<String>,
    ) -> CallResult<Status> {
        self.check(call)?;
        let mut status = Status::Ok;
        for (&vr, &value) in vrs.iter().zip(values) {
            let variable = self.lookup(call, vr, kind)?;
            self.settable(call, vr, variable)?;
            if let Some(why) = refuse_value(value) {
                return Err(self.fail(call, &format!("{}{why}", describe::<E>(vr))));
            }
            let (cx, engine) = self.parts();
            match write(engine, &cx, vr, value) {
                Ok(s) => status = status.max(s),
                Err(reason) => return Err(self.fail(call, &reason)),
            }
        }
        Ok(status)
    }

    pub fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> CallResult<Status> {
        let finite = |v: f64| (!v.is_finite()).then(|| format!(" = {v} is not finite"));
        self.set(Call::SetReal, Kind::Real, vrs, values, E::set_real, finite)
    }
    pub fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> CallResult<Status> {
        self.set(Call::SetInteger, Kind::Integer, vrs, values, E::set_integer, |_| None)
    }
    pub fn set_boolean(&mut self, vrs: &[u32], values: &[bool]) -> CallResult<Status> {
        self.set(Call::SetBoolean, Kind::Boolean, vrs, values, E::set_boolean, |_| None)
    }

    /// A getter or setter of a type the shell's engines have no variables of.
    pub fn no_variables_of_type(&mut self, call: Call, vrs: &[u32]) -> CallResult<()> {
        self.check(call)?;
        match vrs.first() {
            None => Ok(()),
            Some(vr) => Err(self.fail(call, &format!("value reference {vr}: this FMU has no String variables"))),
        }
    }

    /// The co-simulation step from `current` to `current + step`; with
    /// `stop_at_event` it ends early at the first event on the way. Returns
    /// the time reached. Failures are out of line: a master that steps at
    /// 1 ms calls this thousands of times per integrator step.
    #[inline]
    pub fn do_step(&mut self, current: f64, step: f64, stop_at_event: bool) -> CallResult<f64> {
        let call = Call::DoStep;
        self.check(call)?;
        let now = self.state.last_successful_time;
        // Masters accumulate t += h in floating point; accept their rounding.
        let on_time = current.is_finite() && (current - now).abs() <= 1e-9 * now.abs().max(1.0);
        if !(step.is_finite() && step > 0.0 && on_time) {
            return Err(self.refuse_step(current, step, now));
        }
        let (cx, engine) = self.parts();
        match engine.step(&cx, current, step, stop_at_event) {
            Ok(reached) => {
                self.state.last_successful_time = reached;
                Ok(reached)
            }
            Err(failure) => Err(self.step_failed(current, current + step, failure)),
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

    #[cold]
    #[inline(never)]
    fn step_failed(&mut self, current: f64, target: f64, failure: StepFailure) -> Status {
        self.state.last_successful_time = failure.reached;
        self.log(
            Status::Discard,
            Category::Discard,
            &format!(
                "{}: the step from {current} to {target} failed: {}; the last successful time is {}. Restore a saved state to go on.",
                self.call_name(Call::DoStep),
                failure.reason,
                failure.reached
            ),
        );
        self.state.phase = Phase::StepFailed;
        Status::Discard
    }

    /// Output derivatives of co-simulation at the communication point.
    pub fn output_derivatives(&mut self, vrs: &[u32], orders: &[i32], values: &mut [f64]) -> CallResult<()> {
        let call = Call::GetRealOutputDerivatives;
        if E::OUTPUT_DERIVATIVE_ORDER == 0 {
            return Err(self.unsupported(call));
        }
        self.check(call)?;
        for (&vr, &order) in vrs.iter().zip(orders) {
            let variable = self.lookup(call, vr, Kind::Real)?;
            if variable.causality != Causality::Output {
                return Err(self.fail(call, &format!("{} is no Real output", describe::<E>(vr))));
            }
            if variable.variability != Variability::Continuous {
                return Err(self.fail(call, &format!("{} is not continuous", describe::<E>(vr))));
            }
            if !(1..=E::OUTPUT_DERIVATIVE_ORDER).contains(&order) {
                let message = format!(
                    "order {order} for {}: this FMU provides order {}",
                    describe::<E>(vr),
                    E::OUTPUT_DERIVATIVE_ORDER
                );
                return Err(self.fail(call, &message));
            }
        }
        let n = vrs.len().min(values.len());
        match self.state.engine.output_derivatives(&vrs[..n], &mut values[..n]) {
            Ok(()) => Ok(()),
            Err(reason) => Err(self.fail(call, &reason)),
        }
    }

    /// A co-simulation whose last step ended on an event.
    pub fn stopped_at_event(&self) -> bool {
        self.state.engine.stopped_at_event()
    }

    pub fn last_successful_time_unchecked(&self) -> f64 {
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

    pub fn check_call(&mut self, call: Call) -> CallResult<()> {
        self.check(call)
    }

    pub fn get_state(&mut self) -> CallResult<Saved<E>> {
        self.check(Call::GetFmuState)?;
        Ok(self.state.clone())
    }

    /// Refuses a state of the other interface or standard.
    fn check_interface(&mut self, call: Call, saved: &Saved<E>) -> CallResult<()> {
        let ours = (self.state.standard, self.state.interface);
        let theirs = (saved.standard, saved.interface);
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

    pub fn set_state(&mut self, saved: &Saved<E>) -> CallResult<()> {
        self.check(Call::SetFmuState)?;
        self.check_interface(Call::SetFmuState, saved)?;
        self.state = saved.clone();
        Ok(())
    }

    /// The serialized form of a saved state.
    pub fn serialize(&mut self, saved: &Saved<E>) -> CallResult<Vec<u8>> {
        self.check(Call::SerializeFmuState)?;
        Ok(encode(saved))
    }

    pub fn deserialize(&mut self, bytes: &[u8]) -> CallResult<Saved<E>> {
        let call = Call::DeSerializeFmuState;
        self.check(call)?;
        match decode::<E>(bytes) {
            Ok(saved) => {
                self.check_interface(call, &saved)?;
                Ok(saved)
            }
            Err(reason) => Err(self.fail(call, &format!("the serialized state is rejected: {reason}"))),
        }
    }
}

/// The envelope: magic, both versions, the GUID, the shell's fields, the
/// engine's body, a checksum of all before it.
pub fn encode<E: Engine>(saved: &Saved<E>) -> Vec<u8> {
    let mut w = Writer::default();
    w.raw(MAGIC);
    w.u64(ENVELOPE_FORMAT);
    w.u64(E::STATE_FORMAT);
    w.u64(E::GUID.len() as u64);
    w.raw(E::GUID.as_bytes());
    w.i64(match saved.standard {
        Standard::Fmi2 => 2,
        Standard::Fmi3 => 3,
    });
    w.i64(match saved.interface {
        Interface::CoSimulation => 0,
        Interface::ModelExchange => 1,
    });
    w.i64(saved.phase as i64);
    w.f64s(&[saved.tolerance, saved.start_time, saved.last_successful_time]);
    w.bool(saved.stop_time.is_some());
    w.f64(saved.stop_time.unwrap_or(0.0));
    saved.engine.encode(&mut w);
    let sum = checksum(&w.bytes);
    w.u64(sum);
    w.bytes
}

/// Reads a state back, every field checked before anything is handed
/// back, so a bad byte string can never half-set an instance.
pub fn decode<E: Engine>(bytes: &[u8]) -> Result<Saved<E>, DecodeError> {
    if bytes.len() < MAGIC.len() + 16 || &bytes[..MAGIC.len()] != MAGIC {
        return Err("not a state of this FMU (wrong magic bytes)".into());
    }
    let (body, tail) = bytes.split_at(bytes.len() - 8);
    let mut r = Reader::new(body);
    r.raw(MAGIC.len())?;
    let (envelope, format) = (r.u64()?, r.u64()?);
    if (envelope, format) != (ENVELOPE_FORMAT, E::STATE_FORMAT) {
        return Err(format!(
            "format version {envelope}.{format}, this FMU reads version {ENVELOPE_FORMAT}.{} only (states of other versions of the FMU cannot be restored)",
            E::STATE_FORMAT
        ));
    }
    let guid_len = r.u64()?;
    if guid_len != E::GUID.len() as u64 || r.raw(E::GUID.len())? != E::GUID.as_bytes() {
        return Err("the state belongs to another model (GUID differs)".into());
    }
    if checksum(body) != Reader::new(tail).u64()? {
        return Err("checksum mismatch: the bytes are truncated or corrupted".into());
    }
    let standard = match r.i64()? {
        2 => Standard::Fmi2,
        3 => Standard::Fmi3,
        code => return Err(format!("unknown standard {code}")),
    };
    let interface = match r.i64()? {
        0 => Interface::CoSimulation,
        1 => Interface::ModelExchange,
        code => return Err(format!("unknown interface {code}")),
    };
    let phase = Phase::saved(r.i64()?)?;
    let tolerance = r.finite("tolerance")?;
    let start_time = r.finite("start time")?;
    let last_successful_time = r.finite("last successful time")?;
    let has_stop = r.bool()?;
    let stop = r.finite("stop time")?;
    if !(tolerance > 0.0 && tolerance < 1.0) {
        return Err("tolerance out of range".into());
    }
    let allowed = match interface {
        Interface::CoSimulation => {
            matches!(phase, Phase::Instantiated | Phase::InitializationMode | Phase::StepComplete | Phase::StepFailed)
                || (standard == Standard::Fmi3 && phase == Phase::EventMode)
        }
        Interface::ModelExchange => matches!(
            phase,
            Phase::Instantiated | Phase::InitializationMode | Phase::EventMode | Phase::ContinuousTimeMode
        ),
    };
    if !(allowed || matches!(phase, Phase::Terminated | Phase::Error)) {
        return Err(format!("phase {phase:?} does not exist in {}", interface.name()));
    }
    let initialized = match interface {
        Interface::CoSimulation => {
            matches!(phase, Phase::StepComplete | Phase::StepFailed | Phase::EventMode | Phase::Terminated)
        }
        Interface::ModelExchange => matches!(phase, Phase::EventMode | Phase::ContinuousTimeMode | Phase::Terminated),
    };
    let envelope = Envelope { standard, interface, initialized, tolerance, start_time, last_successful_time };
    let engine = E::decode(&mut r, &envelope)?;
    if !r.is_empty() {
        return Err("trailing bytes after the state".into());
    }
    Ok(Saved {
        standard,
        interface,
        phase,
        tolerance,
        start_time,
        stop_time: has_stop.then_some(stop),
        last_successful_time,
        engine,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{EventSink, Model, SHELL_CATEGORIES};
    use crate::variables::{Causality, Kind, Variability, Variable};
    use crate::Sampled;
    use std::cell::RefCell;
    use std::rc::Rc;

    /// dx/dt = k·u, stepped exactly (u is held over a step).
    #[derive(Clone, Debug, PartialEq)]
    struct Integrator {
        k: f64,
        u: f64,
        x: f64,
    }

    const fn var(name: &'static str, vr: u32, causality: Causality, variability: Variability) -> Variable {
        Variable { name, vr, kind: Kind::Real, causality, variability, unit: "1" }
    }

    impl Model for Integrator {
        const MODEL_IDENTIFIER: &'static str = "Integrator";
        const GUID: &'static str = "{mock}";
        const VARIABLES: &'static [Variable] = &[
            var("x", 0, Causality::Output, Variability::Continuous),
            var("u", 1, Causality::Input, Variability::Continuous),
            var("k", 2, Causality::Parameter, Variability::Fixed),
        ];
        const LOG_CATEGORIES: &'static [&'static str] = &SHELL_CATEGORIES;
        const STATE_FORMAT: u64 = 7;
        fn new() -> Self {
            Integrator { k: 1.0, u: 0.0, x: 0.0 }
        }
        fn get_real(&self, vr: u32) -> f64 {
            [self.x, self.u, self.k][vr as usize]
        }
        fn get_integer(&self, _: u32) -> i32 {
            unreachable!()
        }
        fn get_boolean(&self, _: u32) -> bool {
            unreachable!()
        }
        fn set_real(&mut self, vr: u32, value: f64) -> Result<(), String> {
            if !value.is_finite() {
                return Err(format!("{value} is not finite"));
            }
            *[&mut self.x, &mut self.u, &mut self.k][vr as usize] = value;
            Ok(())
        }
        fn set_integer(&mut self, _: u32, _: i32) -> Result<(), String> {
            unreachable!()
        }
        fn set_boolean(&mut self, _: u32, _: bool) -> Result<(), String> {
            unreachable!()
        }
        fn initialize(&mut self, _: f64) -> Result<(), String> {
            if self.k < 0.0 {
                return Err(format!("k = {} must be >= 0", self.k));
            }
            Ok(())
        }
        fn step(&mut self, _: f64, h: f64, _: Option<EventSink>) -> Result<(), String> {
            self.x += self.k * self.u * h;
            Ok(())
        }
        fn encode(&self, w: &mut Writer) {
            w.f64s(&[self.k, self.u, self.x]);
        }
        fn decode(r: &mut Reader) -> Result<Self, DecodeError> {
            Ok(Integrator { k: r.finite("k")?, u: r.finite("u")?, x: r.finite("x")? })
        }
    }

    struct Lines(Rc<RefCell<Vec<String>>>);
    impl Log for Lines {
        fn log(&self, _: Status, _: &str, message: &str) {
            self.0.borrow_mut().push(message.to_owned());
        }
    }

    fn instance() -> (Instance<Sampled<Integrator>>, Rc<RefCell<Vec<String>>>) {
        let lines = Rc::new(RefCell::new(Vec::new()));
        (Instance::new("mock", Interface::CoSimulation, Box::new(Lines(lines.clone())), false), lines)
    }

    fn running(k: f64) -> Instance<Sampled<Integrator>> {
        let (mut i, _) = instance();
        i.setup_experiment(None, 0.0, None).unwrap();
        i.set_real(&[2], &[k]).unwrap();
        i.enter_initialization_mode().unwrap();
        i.exit_initialization_mode().unwrap();
        i
    }

    #[test]
    fn steps_integrate_the_input() {
        let mut i = running(2.0);
        i.set_real(&[1], &[0.5]).unwrap();
        for n in 0..4 {
            i.do_step(f64::from(n) * 0.25, 0.25, false).unwrap();
        }
        let mut x = [0.0];
        i.get_real(&[0], &mut x).unwrap();
        // x = k·u·t exactly in binary fractions.
        assert_eq!(x[0], 2.0 * 0.5 * 1.0);
    }

    #[test]
    fn bad_calls_fail_with_a_reason_and_enter_the_error_state() {
        type Case = (&'static str, fn(&mut Instance<Sampled<Integrator>>) -> CallResult<()>);
        let cases: [Case; 6] = [
            ("illegal call sequence", |i| i.do_step(0.0, 0.1, false).map(drop)),
            ("unknown value reference 9", |i| i.get_real(&[9], &mut [0.0]).and(Err(Status::Ok))),
            ("only parameters and inputs", |i| i.set_real(&[0], &[1.0]).map(drop)),
            ("not finite", |i| i.set_real(&[1], &[f64::NAN]).map(drop)),
            ("not Integer", |i| i.get_integer(&[1], &mut [0])),
            ("k = -1 must be >= 0", |i| {
                i.set_real(&[2], &[-1.0])?;
                i.enter_initialization_mode()?;
                i.exit_initialization_mode()
            }),
        ];
        for (words, call) in cases {
            let (mut i, lines) = instance();
            if words.starts_with("unknown") || words == "not Integer" {
                i.enter_initialization_mode().unwrap();
            }
            assert_eq!(call(&mut i), Err(Status::Error), "{words}");
            assert!(lines.borrow().last().is_some_and(|l| l.contains(words)), "{words}: {:?}", lines.borrow());
            assert_eq!(i.phase(), Phase::Error);
            assert_eq!(i.set_real(&[1], &[1.0]), Err(Status::Error));
        }
        let mut i = running(1.0);
        assert_eq!(i.set_real(&[2], &[3.0]), Err(Status::Error), "a fixed parameter after initialization");
        let mut i = running(1.0);
        assert_eq!(i.do_step(0.5, 0.1, false), Err(Status::Error), "a step from another time");
    }

    #[test]
    fn saved_states_round_trip_and_bad_bytes_are_refused() {
        let mut i = running(3.0);
        i.set_real(&[1], &[1.0]).unwrap();
        i.do_step(0.0, 0.5, false).unwrap();
        let saved = i.get_state().unwrap();
        let bytes = i.serialize(&saved).unwrap();
        i.do_step(0.5, 0.5, false).unwrap();
        let ahead = i.engine().clone();
        let restored = i.deserialize(&bytes).unwrap();
        assert_eq!(restored.engine, saved.engine);
        i.set_state(&restored).unwrap();
        i.do_step(0.5, 0.5, false).unwrap();
        assert_eq!(*i.engine(), ahead);
        // Any flipped byte, a truncation, trailing bytes: refused, never half-read.
        for n in 0..bytes.len() {
            let mut bad = bytes.clone();
            bad[n] ^= 0x20;
            assert!(decode::<Sampled<Integrator>>(&bad).is_err(), "byte {n}");
        }
        assert!(decode::<Sampled<Integrator>>(&bytes[..bytes.len() - 1]).is_err());
        let mut longer = bytes.clone();
        longer.insert(bytes.len() - 8, 0);
        assert!(decode::<Sampled<Integrator>>(&longer).is_err());
    }
}
