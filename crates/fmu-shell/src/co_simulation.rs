//! One FMI 2.0 Co-Simulation instance of any [`Model`], in safe Rust: every
//! call checked once on entry against the state machine table, value
//! references, types and settability checked against the model's variable
//! table, logging, and saved states in the shell's envelope.

use crate::calls::FATAL_STATE;
use crate::codec::{checksum, DecodeError, Reader, Writer};
use crate::model::{Category, Model};
use crate::variables::{lookup, Kind, Variable};
use crate::{Call, CallResult, Interface, Log, Logger, Phase, Standard, Status};

/// Opens every serialized state of the shell.
const MAGIC: &[u8; 8] = b"FMUSHELL";
/// The envelope's own version (the model's body has its own).
pub const ENVELOPE_FORMAT: u64 = 1;

/// Everything an FMU state holds: all of the instance but its name and
/// logging.
#[derive(Clone, Debug)]
pub struct Saved<M> {
    pub phase: Phase,
    pub start_time: f64,
    pub stop_time: Option<f64>,
    /// The time of the last communication point.
    pub time: f64,
    pub model: M,
}

impl<M: Model> Saved<M> {
    fn fresh() -> Self {
        Saved { phase: Phase::Instantiated, start_time: 0.0, stop_time: None, time: 0.0, model: M::new() }
    }
}

/// The kinds of `fmi2Get*Status`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StatusKind {
    DoStepStatus,
    PendingStatus,
    LastSuccessfulTime,
    Terminated,
}

/// One instance.
#[derive(Debug)]
pub struct CoSimulation<M> {
    name: String,
    logger: Logger,
    state: Saved<M>,
}

impl<M: Model> CoSimulation<M> {
    pub fn new(name: &str, log: Box<dyn Log>, logging_on: bool) -> Self {
        CoSimulation {
            name: name.to_owned(),
            logger: Logger::new(log, logging_on, M::LOG_CATEGORIES),
            state: Saved::fresh(),
        }
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    pub fn phase(&self) -> Phase {
        self.state.phase
    }

    pub fn model(&self) -> &M {
        &self.state.model
    }

    pub fn log(&self, status: Status, category: Category, message: &str) {
        self.logger.log(status, category as usize, message);
    }

    /// Logs an error, enters the Error phase and returns the status to answer.
    pub fn fail(&mut self, function: &str, message: &str) -> Status {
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

    /// Checks the call against the Co-Simulation table.
    #[inline]
    pub fn check(&mut self, call: Call) -> CallResult<()> {
        if call.allowed_in(Interface::CoSimulation) & self.state.phase.bit() != 0 {
            return Ok(());
        }
        Err(self.refuse(call))
    }

    #[cold]
    #[inline(never)]
    fn refuse(&mut self, call: Call) -> Status {
        match call.refusal(Interface::CoSimulation, self.state.phase) {
            Some(reason) => self.fail(call.name(), &reason),
            None => {
                self.log(Status::Error, Category::Error, &format!("{}: {FATAL_STATE}", call.name()));
                Status::Error
            }
        }
    }

    /// A function this FMU does not provide (see its capability flags).
    pub fn unsupported(&mut self, call: Call) -> Status {
        if let Err(status) = self.check(call) {
            return status;
        }
        self.fail(call.name_in(Standard::Fmi2), "not supported by this FMU (see its capability flags)")
    }

    pub fn set_debug_logging(&mut self, on: bool, categories: &[&str]) -> CallResult<Status> {
        self.check(Call::SetDebugLogging)?;
        Ok(self.logger.set_debug_logging(on, categories, Call::SetDebugLogging.name(), Category::Warning as usize))
    }

    pub fn setup_experiment(&mut self, start: f64, stop: Option<f64>) -> CallResult<()> {
        let call = Call::SetupExperiment;
        self.check(call)?;
        if !start.is_finite() {
            return Err(self.fail(call.name(), &format!("startTime = {start} is not finite")));
        }
        if let Some(stop) = stop {
            if !(stop.is_finite() && stop >= start) {
                let message = format!("stopTime = {stop} must be finite and >= startTime = {start}");
                return Err(self.fail(call.name(), &message));
            }
        }
        self.state.start_time = start;
        self.state.stop_time = stop;
        Ok(())
    }

    pub fn enter_initialization_mode(&mut self) -> CallResult<()> {
        self.check(Call::EnterInitializationMode)?;
        self.state.phase = Phase::InitializationMode;
        Ok(())
    }

    pub fn exit_initialization_mode(&mut self) -> CallResult<()> {
        let call = Call::ExitInitializationMode;
        self.check(call)?;
        let start = self.state.start_time;
        if let Err(reason) = self.state.model.initialize(start) {
            return Err(self.fail(call.name(), &format!("invalid parameters: {reason}")));
        }
        self.state.time = start;
        self.state.phase = Phase::StepComplete;
        Ok(())
    }

    pub fn terminate(&mut self) -> CallResult<()> {
        self.check(Call::Terminate)?;
        self.state.phase = Phase::Terminated;
        Ok(())
    }

    pub fn reset(&mut self) -> CallResult<()> {
        self.check(Call::Reset)?;
        self.state = Saved::fresh();
        Ok(())
    }

    /// The variable behind `vr` if it has the getter's or setter's type.
    fn variable(&mut self, call: Call, vr: u32, kind: Kind) -> CallResult<&'static Variable> {
        match lookup(M::VARIABLES, vr) {
            Some(v) if v.kind == kind => Ok(v),
            Some(v) => {
                let message =
                    format!("value reference {vr} is {} of type {}, not {}", v.name, v.kind.name(), kind.name());
                Err(self.fail(call.name(), &message))
            }
            None => Err(self.fail(call.name(), &format!("unknown value reference {vr}"))),
        }
    }

    fn get<T>(
        &mut self,
        call: Call,
        kind: Kind,
        vrs: &[u32],
        values: &mut [T],
        read: fn(&M, u32) -> T,
    ) -> CallResult<()> {
        self.check(call)?;
        for (&vr, value) in vrs.iter().zip(values) {
            self.variable(call, vr, kind)?;
            *value = read(&self.state.model, vr);
        }
        Ok(())
    }

    fn set<T: Copy>(
        &mut self,
        call: Call,
        kind: Kind,
        vrs: &[u32],
        values: &[T],
        write: fn(&mut M, u32, T) -> Result<(), String>,
    ) -> CallResult<()> {
        self.check(call)?;
        for (&vr, &value) in vrs.iter().zip(values) {
            let variable = self.variable(call, vr, kind)?;
            if let Some(reason) = variable.refuses_set(self.state.phase) {
                let message = format!("{} cannot be set in the {:?} state: {reason}", variable.name, self.state.phase);
                return Err(self.fail(call.name(), &message));
            }
            if let Err(reason) = write(&mut self.state.model, vr, value) {
                return Err(self.fail(call.name(), &format!("{}: {reason}", variable.name)));
            }
        }
        Ok(())
    }

    pub fn get_real(&mut self, vrs: &[u32], values: &mut [f64]) -> CallResult<()> {
        self.get(Call::GetReal, Kind::Real, vrs, values, M::get_real)
    }
    pub fn get_integer(&mut self, vrs: &[u32], values: &mut [i32]) -> CallResult<()> {
        self.get(Call::GetInteger, Kind::Integer, vrs, values, M::get_integer)
    }
    pub fn get_boolean(&mut self, vrs: &[u32], values: &mut [bool]) -> CallResult<()> {
        self.get(Call::GetBoolean, Kind::Boolean, vrs, values, M::get_boolean)
    }
    pub fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> CallResult<()> {
        self.set(Call::SetReal, Kind::Real, vrs, values, M::set_real)
    }
    pub fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> CallResult<()> {
        self.set(Call::SetInteger, Kind::Integer, vrs, values, M::set_integer)
    }
    pub fn set_boolean(&mut self, vrs: &[u32], values: &[bool]) -> CallResult<()> {
        self.set(Call::SetBoolean, Kind::Boolean, vrs, values, M::set_boolean)
    }

    /// A getter or setter of a type the shell's models have no variables of.
    pub fn no_variables_of_type(&mut self, call: Call, vrs: &[u32]) -> CallResult<()> {
        self.check(call)?;
        match vrs.first() {
            None => Ok(()),
            Some(vr) => Err(self.fail(call.name(), &format!("value reference {vr}: this FMU has no String variables"))),
        }
    }

    pub fn do_step(&mut self, t: f64, h: f64) -> CallResult<()> {
        let call = Call::DoStep;
        self.check(call)?;
        let now = self.state.time;
        if !(t.is_finite() && h.is_finite() && h >= 0.0) {
            return Err(self.fail(
                call.name(),
                &format!(
                    "currentCommunicationPoint = {t} and communicationStepSize = {h} must be finite, the step >= 0"
                ),
            ));
        }
        // The importer's time must be ours (to rounding of its sums).
        if (t - now).abs() > 1e-9 * (1.0 + now.abs()) {
            return Err(
                self.fail(call.name(), &format!("currentCommunicationPoint = {t}, but the instance is at {now}"))
            );
        }
        if let Some(stop) = self.state.stop_time {
            if t + h > stop * (1.0 + 1e-12) + 1e-12 {
                return Err(self.fail(call.name(), &format!("the step to {} goes beyond stopTime = {stop}", t + h)));
            }
        }
        let result = if self.logger.enabled(Category::Events as usize) {
            let logger = &self.logger;
            let mut event = |time: f64, text: &str| {
                logger.log(Status::Ok, Category::Events as usize, &format!("t = {time}: {text}"))
            };
            self.state.model.step(t, h, Some(&mut event))
        } else {
            self.state.model.step(t, h, None)
        };
        if let Err(reason) = result {
            return Err(self.fail(call.name(), &reason));
        }
        self.state.time = t + h;
        Ok(())
    }

    /// `fmi2Get*Status`: the step is synchronous, so only the last
    /// successful time and termination can be asked; the other kinds are
    /// answered with Discard.
    pub fn status(&mut self, kind: StatusKind) -> CallResult<(f64, bool)> {
        self.check(Call::GetStatus)?;
        match kind {
            StatusKind::LastSuccessfulTime => Ok((self.state.time, false)),
            StatusKind::Terminated => Ok((0.0, false)),
            StatusKind::DoStepStatus | StatusKind::PendingStatus => {
                let message = format!("fmi2Get*Status: {kind:?} is not given: no step is ever pending");
                self.log(Status::Discard, Category::Discard, &message);
                Err(Status::Discard)
            }
        }
    }

    pub fn get_state(&mut self) -> CallResult<Saved<M>> {
        self.check(Call::GetFmuState)?;
        Ok(self.state.clone())
    }

    pub fn set_state(&mut self, saved: &Saved<M>) -> CallResult<()> {
        self.check(Call::SetFmuState)?;
        self.state = saved.clone();
        Ok(())
    }

    /// The serialized form of a saved state.
    pub fn serialize(&mut self, call: Call, saved: &Saved<M>) -> CallResult<Vec<u8>> {
        self.check(call)?;
        Ok(encode(saved))
    }

    pub fn deserialize(&mut self, bytes: &[u8]) -> CallResult<Saved<M>> {
        let call = Call::DeSerializeFmuState;
        self.check(call)?;
        decode(bytes).map_err(|reason| self.fail(call.name(), &format!("not a state of this FMU: {reason}")))
    }
}

/// The envelope: magic, both versions, the GUID, the shell's fields, the
/// model's body, a checksum of all before it.
pub fn encode<M: Model>(saved: &Saved<M>) -> Vec<u8> {
    let mut w = Writer::default();
    w.raw(MAGIC);
    w.u64(ENVELOPE_FORMAT);
    w.u64(M::STATE_FORMAT);
    w.u64(M::GUID.len() as u64);
    w.raw(M::GUID.as_bytes());
    w.i64(saved.phase as i64);
    w.f64s(&[saved.start_time, saved.time]);
    w.bool(saved.stop_time.is_some());
    w.f64(saved.stop_time.unwrap_or(0.0));
    saved.model.encode(&mut w);
    let sum = checksum(&w.bytes);
    w.u64(sum);
    w.bytes
}

pub fn decode<M: Model>(bytes: &[u8]) -> Result<Saved<M>, DecodeError> {
    if bytes.len() < 8 {
        return Err("the state is truncated".into());
    }
    let (body, sum) = bytes.split_at(bytes.len() - 8);
    let mut r = Reader::new(body);
    if r.raw(8)? != MAGIC {
        return Err("it does not start as a state of this shell does".into());
    }
    if checksum(body) != Reader::new(sum).u64()? {
        return Err("the checksum does not match (truncated or corrupted)".into());
    }
    let (envelope, format) = (r.u64()?, r.u64()?);
    if (envelope, format) != (ENVELOPE_FORMAT, M::STATE_FORMAT) {
        return Err(format!("format {envelope}.{format}, this FMU reads format {ENVELOPE_FORMAT}.{}", M::STATE_FORMAT));
    }
    let n = r.u64()?;
    let guid = r.raw(usize::try_from(n).map_err(|_| "the GUID's length is impossible")?)?;
    if guid != M::GUID.as_bytes() {
        return Err(format!("saved by the model of GUID {:?}", String::from_utf8_lossy(guid)));
    }
    let phase = Phase::saved(r.i64()?)?;
    if matches!(phase, Phase::EventMode | Phase::ContinuousTimeMode) {
        return Err(format!("the phase {phase:?} is not one of Co-Simulation"));
    }
    let start_time = r.finite("startTime")?;
    let time = r.finite("the time")?;
    let has_stop = r.bool()?;
    let stop = r.f64()?;
    let stop_time = has_stop.then_some(stop);
    let model = M::decode(&mut r)?;
    if !r.is_empty() {
        return Err("bytes follow the state".into());
    }
    Ok(Saved { phase, start_time, stop_time, time, model })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::SHELL_CATEGORIES;
    use crate::variables::{Causality, Variability};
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
        fn step(&mut self, _: f64, h: f64, _: Option<crate::model::EventSink>) -> Result<(), String> {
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

    fn instance() -> (CoSimulation<Integrator>, Rc<RefCell<Vec<String>>>) {
        let lines = Rc::new(RefCell::new(Vec::new()));
        (CoSimulation::new("mock", Box::new(Lines(lines.clone())), false), lines)
    }

    fn running(k: f64) -> CoSimulation<Integrator> {
        let (mut i, _) = instance();
        i.setup_experiment(0.0, None).unwrap();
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
            i.do_step(f64::from(n) * 0.25, 0.25).unwrap();
        }
        let mut x = [0.0];
        i.get_real(&[0], &mut x).unwrap();
        // x = k·u·t exactly in binary fractions.
        assert_eq!(x[0], 2.0 * 0.5 * 1.0);
    }

    #[test]
    fn bad_calls_fail_with_a_reason_and_enter_the_error_state() {
        type Case = (&'static str, fn(&mut CoSimulation<Integrator>) -> CallResult<()>);
        let cases: [Case; 6] = [
            ("illegal call sequence", |i| i.do_step(0.0, 0.1)),
            ("unknown value reference 9", |i| i.get_real(&[9], &mut [0.0]).and(Err(Status::Ok))),
            ("only parameters and inputs", |i| i.set_real(&[0], &[1.0])),
            ("not finite", |i| i.set_real(&[1], &[f64::NAN])),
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
        assert_eq!(i.do_step(0.5, 0.1), Err(Status::Error), "a step from another time");
    }

    #[test]
    fn saved_states_round_trip_and_bad_bytes_are_refused() {
        let mut i = running(3.0);
        i.set_real(&[1], &[1.0]).unwrap();
        i.do_step(0.0, 0.5).unwrap();
        let saved = i.get_state().unwrap();
        let bytes = i.serialize(Call::SerializeFmuState, &saved).unwrap();
        i.do_step(0.5, 0.5).unwrap();
        let ahead = i.model().clone();
        let restored = i.deserialize(&bytes).unwrap();
        assert_eq!(restored.model, saved.model);
        i.set_state(&restored).unwrap();
        i.do_step(0.5, 0.5).unwrap();
        assert_eq!(*i.model(), ahead);
        // Any flipped byte, a truncation, trailing bytes: refused, never half-read.
        for n in 0..bytes.len() {
            let mut bad = bytes.clone();
            bad[n] ^= 0x20;
            assert!(decode::<Integrator>(&bad).is_err(), "byte {n}");
        }
        assert!(decode::<Integrator>(&bytes[..bytes.len() - 1]).is_err());
        let mut longer = bytes.clone();
        longer.insert(bytes.len() - 8, 0);
        assert!(decode::<Integrator>(&longer).is_err());
    }
}
