//! What a model gives the shell: its identity, its variables by value
//! reference, initialization, a step to a time, and the body of its saved
//! state. The shell does everything FMI asks around it (call order, checks
//! of value references, types and settability, logging, the saved-state
//! envelope, the C exports).

use crate::codec::{DecodeError, Reader, Writer};
use crate::variables::Variable;

/// The categories the shell logs to, in the order of [`SHELL_CATEGORIES`];
/// an instance finds each by name among the model's
/// [`Model::LOG_CATEGORIES`] (the build script checks that all are there).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Category {
    Events = 0,
    Warning = 1,
    Error = 2,
    Discard = 3,
    Fatal = 4,
}

/// The category names a model description lists first, in this order.
pub const SHELL_CATEGORIES: [&str; 5] =
    ["logEvents", "logStatusWarning", "logStatusError", "logStatusDiscard", "logStatusFatal"];

/// Receives the time and description of an event.
pub type EventSink<'a> = &'a mut dyn FnMut(f64, &str);

/// A model behind the shell. Its state is plain data (`Clone`), so a saved
/// FMU state is a copy.
pub trait Model: Clone + std::fmt::Debug + 'static {
    /// The model description's `modelIdentifier` (the default instance name in log lines).
    const MODEL_IDENTIFIER: &'static str;
    const GUID: &'static str;
    /// The variable table generated from the model description.
    const VARIABLES: &'static [Variable];
    /// The log categories of the model description, [`SHELL_CATEGORIES`] among them.
    const LOG_CATEGORIES: &'static [&'static str];
    /// The version of [`Model::encode`]'s format: a saved state of another
    /// version is refused.
    const STATE_FORMAT: u64;

    /// The model with the start values of the model description.
    fn new() -> Self;

    /// The value of a variable of the type asked for (the shell checked `vr`).
    fn get_real(&self, vr: u32) -> f64;
    fn get_integer(&self, vr: u32) -> i32;
    fn get_boolean(&self, vr: u32) -> bool;

    /// Sets a variable the shell found settable now; `Err` says why the
    /// value is refused.
    fn set_real(&mut self, vr: u32, value: f64) -> Result<(), String>;
    fn set_integer(&mut self, vr: u32, value: i32) -> Result<(), String>;
    fn set_boolean(&mut self, vr: u32, value: bool) -> Result<(), String>;

    /// Leaves initialization at `start_time`: checks the parameters and
    /// computes the outputs there.
    fn initialize(&mut self, start_time: f64) -> Result<(), String>;

    /// Advances from `t` to `t + h`, with the inputs as set; `event` receives
    /// the description of each event on the way (called only when events
    /// are logged).
    fn step(&mut self, t: f64, h: f64, event: Option<EventSink>) -> Result<(), String>;

    /// The body of a saved state, and its reading back (every field checked).
    fn encode(&self, w: &mut Writer);
    fn decode(r: &mut Reader) -> Result<Self, DecodeError>;
}
