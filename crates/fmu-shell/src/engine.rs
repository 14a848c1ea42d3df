//! What an engine gives the shell's [`Instance`](crate::Instance): its
//! identity and variables, getters and setters, initialization, the
//! co-simulation step and, for Model Exchange ([`ExchangeEngine`]), its
//! states, derivatives, event indicators and event update; and the body of
//! its saved state. The shell does everything FMI asks around it (call
//! order, checks of value references, types, settability and lengths, the
//! saved-state envelope, the C exports). A simple sampled [`Model`] becomes
//! an engine through [`Sampled`].

use std::cell::Cell;

use crate::codec::{DecodeError, Reader, Writer};
use crate::model::{Category, Model};
use crate::variables::{lookup, Causality, Kind, Variable};
use crate::{Call, Interface, Logger, Phase, Standard, Status};

/// What an engine call sees of its instance: the standard, interface and
/// phase, and the importer's logger.
#[derive(Clone, Copy, Debug)]
pub struct Context<'a> {
    pub standard: Standard,
    pub interface: Interface,
    pub phase: Phase,
    pub(crate) logger: &'a Logger,
    /// The positions of the shell's categories among the engine's.
    pub(crate) categories: &'a [usize; 5],
    /// One bit per message an instance says once in its life.
    pub(crate) said: &'a Cell<u64>,
}

impl Context<'_> {
    /// Whether messages of the category at `index` of the engine's
    /// `LOG_CATEGORIES` are wanted.
    #[inline]
    pub fn enabled(&self, index: usize) -> bool {
        self.logger.enabled(index)
    }

    /// Logs through the importer (warnings and errors always).
    pub fn log(&self, status: Status, index: usize, message: &str) {
        self.logger.log(status, index, message);
    }

    /// Whether messages of one of the shell's categories are wanted.
    #[inline]
    pub fn wants(&self, category: Category) -> bool {
        self.logger.enabled(self.categories[category as usize])
    }

    /// Logs to one of the shell's categories (warnings and errors always).
    pub fn log_to(&self, status: Status, category: Category, message: &str) {
        self.logger.log(status, self.categories[category as usize], message);
    }

    /// True the first time it is asked for `bit` (0..64) in the instance's
    /// life: saved states, restores and resets do not bring it back.
    pub fn first_time(&self, bit: u32) -> bool {
        let said = self.said.get();
        self.said.set(said | 1 << bit);
        said & 1 << bit == 0
    }

    /// The name of `call` in the standard the importer called through.
    pub fn name(&self, call: Call) -> &'static str {
        call.name_in(self.standard)
    }
}

/// The shell's fields of a saved state, for the engine's body to be read with.
#[derive(Clone, Copy, Debug)]
pub struct Envelope {
    pub standard: Standard,
    pub interface: Interface,
    /// After exitInitializationMode: the engine's state must be there.
    pub initialized: bool,
    pub tolerance: f64,
    pub start_time: f64,
    /// Co-simulation: the time the last step reached.
    pub last_successful_time: f64,
}

/// A co-simulation step that could not be completed.
#[derive(Clone, Debug, PartialEq)]
pub struct StepFailure {
    /// The time the engine reached and stays at.
    pub reached: f64,
    pub reason: String,
}

/// Why a getter stopped.
#[derive(Clone, Debug, PartialEq)]
pub enum GetError {
    /// The value reference is no variable of the getter's type.
    NotOfKind(u32),
    /// A value cannot be computed: why.
    Failed(String),
}

/// Why a call is refused: with an error (the instance is then in the Error
/// state) or with a discard (the instance goes on).
#[derive(Clone, Debug, PartialEq)]
pub enum Refusal {
    Error(String),
    Discard(String),
}

impl From<String> for Refusal {
    fn from(reason: String) -> Self {
        Refusal::Error(reason)
    }
}

/// What the event update reports (`fmi2EventInfo`, `fmi3UpdateDiscreteStates`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EventInfo {
    pub new_discrete_states_needed: bool,
    pub terminate_simulation: bool,
    pub nominals_of_continuous_states_changed: bool,
    pub values_of_continuous_states_changed: bool,
    pub next_event_time: Option<f64>,
}

impl EventInfo {
    /// Nothing changed, nothing asked for.
    pub const QUIET: EventInfo = EventInfo {
        new_discrete_states_needed: false,
        terminate_simulation: false,
        nominals_of_continuous_states_changed: false,
        values_of_continuous_states_changed: false,
        next_event_time: None,
    };
}

/// An engine behind the shell. Its state is plain data (`Clone`), so a
/// saved FMU state is a copy. Messages the engine returns as `Err` are
/// logged by the shell after the function's name.
pub trait Engine: Clone + std::fmt::Debug + 'static {
    /// The model description's `modelIdentifier` (the default instance name in log lines).
    const MODEL_IDENTIFIER: &'static str;
    const GUID: &'static str;
    /// The log categories of the model description; the shell's
    /// ([`crate::model::SHELL_CATEGORIES`]) among them.
    const LOG_CATEGORIES: &'static [&'static str];
    /// The version of [`Engine::encode`]'s format: a saved state of another
    /// version is refused.
    const STATE_FORMAT: u64;
    /// The tolerance when the importer gives none.
    const DEFAULT_TOLERANCE: f64;
    /// The highest order of `fmi2GetRealOutputDerivatives` (0: none).
    const OUTPUT_DERIVATIVE_ORDER: i32 = 0;

    /// The variable of a value reference, from the model description.
    fn variable(vr: u32) -> Option<&'static Variable>;

    /// The engine with the start values of the model description.
    fn new() -> Self;

    /// Values of variables of the getter's type; a value reference that is
    /// none (see [`Engine::variable`]) ends the reading with
    /// [`GetError::NotOfKind`], and the shell says why. The engine looks
    /// the value references up itself: importers read outputs after every
    /// step, once is enough.
    fn get_real(&mut self, vrs: &[u32], values: &mut [f64]) -> Result<(), GetError>;
    fn get_integer(&mut self, vrs: &[u32], values: &mut [i32]) -> Result<(), GetError>;
    fn get_boolean(&mut self, vrs: &[u32], values: &mut [bool]) -> Result<(), GetError>;

    /// Sets a variable the shell found settable now (a Real is finite);
    /// `Ok(Status::Warning)` when the value was adapted and said so.
    fn set_real(&mut self, cx: &Context, vr: u32, value: f64) -> Result<Status, String>;
    fn set_integer(&mut self, cx: &Context, vr: u32, value: i32) -> Result<Status, String>;
    fn set_boolean(&mut self, cx: &Context, vr: u32, value: bool) -> Result<Status, String>;

    /// The experiment the importer set up (before initialization; the
    /// engine's start values until then).
    fn setup_experiment(&mut self, _tolerance: f64, _start_time: f64) {}

    /// Leaves initialization at `start_time` for the interface of `cx`:
    /// checks the parameters; `Err` says which is invalid.
    fn initialize(&mut self, cx: &Context, start_time: f64, tolerance: f64) -> Result<(), String>;

    /// Co-simulation: advances from the communication point `t` (the
    /// engine's time, the shell checked) by `h` > 0, or with `stop_at_event`
    /// to the first event on the way; returns the time reached.
    fn step(&mut self, cx: &Context, t: f64, h: f64, stop_at_event: bool) -> Result<f64, StepFailure>;

    /// Co-simulation: the last step ended on an event.
    fn stopped_at_event(&self) -> bool {
        false
    }

    /// d/dt of the continuous Real outputs `vrs` at the communication point
    /// (the shell checked them and the order).
    fn output_derivatives(&mut self, _vrs: &[u32], _values: &mut [f64]) -> Result<(), String> {
        Err("no output derivatives".into())
    }

    /// The body of a saved state, and its reading back (every field checked)
    /// inside the shell's envelope, whose fields are read already.
    fn encode(&self, w: &mut Writer);
    fn decode(r: &mut Reader, envelope: &Envelope) -> Result<Self, DecodeError>;
}

/// An engine with Model Exchange: the importer integrates.
pub trait ExchangeEngine: Engine {
    const CONTINUOUS_STATES: usize;
    const EVENT_INDICATORS: usize;

    /// The name of the continuous state at `index`.
    fn state_name(index: usize) -> &'static str;

    /// The time the importer set (after initialization).
    fn set_time(&mut self, t: f64) -> Result<(), String>;
    /// The states the importer set (all finite, as many as the engine has).
    fn set_continuous_states(&mut self, x: &[f64]) -> Result<(), String>;
    /// The vectors of the model now (before initialization: at the start).
    fn continuous_states(&self, out: &mut [f64]) -> Result<(), String>;
    fn derivatives(&self, cx: &Context, out: &mut [f64]) -> Result<(), Refusal>;
    fn event_indicators(&self, out: &mut [f64]) -> Result<(), String>;
    fn nominals(&self, out: &mut [f64]) -> Result<(), String>;
    /// The event iteration at the current time.
    fn update_discrete_states(&mut self, cx: &Context) -> Result<EventInfo, String>;
    /// After an integrator step: whether the engine asks for Event Mode.
    fn event_pending(&self) -> bool;
    /// dv_unknown = ∂unknown/∂known · dv_known (the shell checked that the
    /// value references are Reals and `dv_known` is finite).
    fn directional_derivative(
        &self,
        unknowns: &[u32],
        knowns: &[u32],
        dv_known: &[f64],
        dv_unknown: &mut [f64],
    ) -> Result<(), String>;
}

/// A sampled [`Model`] as an engine: Co-Simulation only, its variables
/// indexed by value reference, its errors named by the variable. The
/// independent variable (time) is the communication point the model is at.
#[derive(Clone, Debug, PartialEq)]
pub struct Sampled<M> {
    pub model: M,
    pub time: f64,
}

impl<M: Model> Sampled<M> {
    fn read<T>(
        &mut self,
        vrs: &[u32],
        values: &mut [T],
        kind: Kind,
        get: impl Fn(&M, u32) -> T,
        time: impl Fn(f64) -> T,
    ) -> Result<(), GetError> {
        for (&vr, value) in vrs.iter().zip(values) {
            *value = match lookup(M::VARIABLES, vr) {
                Some(v) if v.kind == kind && v.causality == Causality::Independent => time(self.time),
                Some(v) if v.kind == kind => get(&self.model, vr),
                _ => return Err(GetError::NotOfKind(vr)),
            };
        }
        Ok(())
    }

    fn named(vr: u32, result: Result<(), String>) -> Result<Status, String> {
        result.map(|()| Status::Ok).map_err(|reason| format!("{}: {reason}", M::VARIABLES[vr as usize].name))
    }
}

impl<M: Model> Engine for Sampled<M> {
    const MODEL_IDENTIFIER: &'static str = M::MODEL_IDENTIFIER;
    const GUID: &'static str = M::GUID;
    const LOG_CATEGORIES: &'static [&'static str] = M::LOG_CATEGORIES;
    const STATE_FORMAT: u64 = M::STATE_FORMAT;
    const DEFAULT_TOLERANCE: f64 = 1e-6;

    fn variable(vr: u32) -> Option<&'static Variable> {
        lookup(M::VARIABLES, vr)
    }

    fn new() -> Self {
        Sampled { model: M::new(), time: 0.0 }
    }

    fn get_real(&mut self, vrs: &[u32], values: &mut [f64]) -> Result<(), GetError> {
        self.read(vrs, values, Kind::Real, M::get_real, |t| t)
    }
    fn get_integer(&mut self, vrs: &[u32], values: &mut [i32]) -> Result<(), GetError> {
        self.read(vrs, values, Kind::Integer, M::get_integer, |_| unreachable!("the time is a Real"))
    }
    fn get_boolean(&mut self, vrs: &[u32], values: &mut [bool]) -> Result<(), GetError> {
        self.read(vrs, values, Kind::Boolean, M::get_boolean, |_| unreachable!("the time is a Real"))
    }
    fn set_real(&mut self, _: &Context, vr: u32, value: f64) -> Result<Status, String> {
        Self::named(vr, self.model.set_real(vr, value))
    }
    fn set_integer(&mut self, _: &Context, vr: u32, value: i32) -> Result<Status, String> {
        Self::named(vr, self.model.set_integer(vr, value))
    }
    fn set_boolean(&mut self, _: &Context, vr: u32, value: bool) -> Result<Status, String> {
        Self::named(vr, self.model.set_boolean(vr, value))
    }

    fn setup_experiment(&mut self, _tolerance: f64, start_time: f64) {
        self.time = start_time;
    }

    fn initialize(&mut self, _: &Context, start_time: f64, _tolerance: f64) -> Result<(), String> {
        self.time = start_time;
        self.model.initialize(start_time)
    }

    fn step(&mut self, cx: &Context, t: f64, h: f64, _stop_at_event: bool) -> Result<f64, StepFailure> {
        let result = if cx.wants(Category::Events) {
            let mut event =
                |time: f64, text: &str| cx.log_to(Status::Ok, Category::Events, &format!("t = {time}: {text}"));
            self.model.step(t, h, Some(&mut event))
        } else {
            self.model.step(t, h, None)
        };
        result.map_err(|reason| StepFailure { reached: t, reason })?;
        self.time = t + h;
        Ok(self.time)
    }

    fn encode(&self, w: &mut Writer) {
        self.model.encode(w);
    }

    /// The time is the envelope's.
    fn decode(r: &mut Reader, envelope: &Envelope) -> Result<Self, DecodeError> {
        let time = if envelope.initialized { envelope.last_successful_time } else { envelope.start_time };
        M::decode(r).map(|model| Sampled { model, time })
    }
}
