//! The C border of FMI 2.0 for any [`Engine`]: one generic function per
//! `fmi2*` export, which checks its pointers and lengths, runs the body under
//! `catch_unwind` (a panic answers `fmi2Fatal`, it never unwinds into the
//! importer) and hands over to the safe [`Instance`]. [`export_fmi2!`] emits
//! the `extern "C"` symbols of one model crate (Co-Simulation, and Model
//! Exchange for an [`ExchangeEngine`]), each calling one of these.
//!
//! # Safety
//!
//! The importer keeps the FMI 2.0 contract: components and FMU states that
//! this library returned and did not free, arrays of at least the stated
//! length, NUL-terminated strings, one thread per instance at a time. What
//! can be checked is: NULL, alignment, a tag on instances and states.
#![allow(unsafe_code)]
#![allow(clippy::missing_safety_doc)]
// Names of constants follow the FMI headers.
#![allow(non_upper_case_globals)]

use std::ffi::c_char;
use std::panic::{catch_unwind, AssertUnwindSafe};

use fmi_sys::fmi2::*;

use crate::border::{
    c_string, slice, slice_mut, status_of, tagged, text, to_fmi, with_handle, CallbackLogger, Handle, Silent,
};
use crate::engine::{Engine, ExchangeEngine};
use crate::instance::{Instance, Saved};
use crate::model::Category;
use crate::{Call, CallResult, Interface, Log, Status};

/// Marks live instances and states of the shell, so that a stale or foreign
/// pointer is answered with an error rather than used.
const INSTANCE_TAG: u64 = 0x464d_5553_4845_4c49; // "FMUSHELI"
pub const STATE_TAG: u64 = 0x464d_5553_4845_4c53; // "FMUSHELS"

#[repr(C)]
struct Component<E> {
    tag: u64,
    instance: Instance<E>,
}

/// An FMU state as the importer holds it; the FMI 3.0 border shares it
/// (the instance checks the standard).
#[derive(Debug)]
#[repr(C)]
pub struct StateBox<E> {
    tag: u64,
    pub saved: Saved<E>,
}

impl<E: Engine> Handle for Component<E> {
    const TAG: u64 = INSTANCE_TAG;
    fn fatal(&mut self, function: &str, message: &str) {
        self.instance.fatal(function, message);
    }
}

/// Runs `body` on the instance behind `c`; a panic becomes `fmi2Fatal`.
pub unsafe fn with<E: Engine>(
    c: fmi2Component,
    call: Call,
    body: impl FnOnce(&mut Instance<E>) -> fmi2Status,
) -> fmi2Status {
    let answers = [fmi2Status_fmi2Error, fmi2Status_fmi2Fatal];
    // SAFETY: `with_handle` checks NULL, alignment and the tag before any reference.
    unsafe { with_handle::<Component<E>, _>(c, call.name(), answers, |component| body(&mut component.instance)) }
}

fn null_argument<E: Engine>(instance: &mut Instance<E>, call: Call, argument: &str, n: usize) -> fmi2Status {
    to_fmi(instance.fail(call, &format!("{argument} is NULL (or misaligned) while its length is {n}")))
}

/// A setter of [`Instance`] for one type.
pub type Setter<E, T> = fn(&mut Instance<E>, &[u32], &[T]) -> CallResult<Status>;

fn answer(result: CallResult<Status>) -> fmi2Status {
    to_fmi(result.unwrap_or_else(|status| status))
}

pub fn get_types_platform() -> *const c_char {
    c"default".as_ptr()
}

pub fn get_version() -> *const c_char {
    c"2.0".as_ptr()
}

/// `model_exchange`: the FMU has Model Exchange too.
pub unsafe fn instantiate<E: Engine>(
    instance_name: fmi2String,
    fmu_type: fmi2Type,
    fmu_guid: fmi2String,
    functions: *const fmi2CallbackFunctions,
    logging_on: fmi2Boolean,
    model_exchange: bool,
) -> fmi2Component {
    let result = catch_unwind(|| {
        if functions.is_null() || !functions.is_aligned() {
            return std::ptr::null_mut();
        }
        // SAFETY: non-NULL and aligned; the importer passes a valid struct
        // that outlives the instance (FMI 2.0 §2.1.5).
        let functions = unsafe { &*functions };
        // SAFETY: NULL or a NUL-terminated string.
        let name = unsafe { text(instance_name) }.unwrap_or("");
        // Without a logger the instance works and stays silent.
        let log: Box<dyn Log> = match functions.logger {
            Some(logger) => Box::new(CallbackLogger {
                logger,
                environment: functions.componentEnvironment,
                name: c_string(if name.is_empty() { E::MODEL_IDENTIFIER } else { name }),
            }),
            None => Box::new(Silent),
        };
        let refuse = |message: String| {
            log.log(Status::Error, error_category::<E>(), &format!("fmi2Instantiate: {message}"));
            std::ptr::null_mut()
        };
        if name.is_empty() {
            return refuse("instanceName is NULL or empty".into());
        }
        let interface = match fmu_type {
            fmi2Type_fmi2CoSimulation => Interface::CoSimulation,
            fmi2Type_fmi2ModelExchange if model_exchange => Interface::ModelExchange,
            fmi2Type_fmi2ModelExchange => {
                return refuse(format!("fmuType = {fmu_type}: this FMU has Co-Simulation only"))
            }
            other => return refuse(format!("fmuType = {other} is neither fmi2ModelExchange nor fmi2CoSimulation")),
        };
        // SAFETY: NULL or a NUL-terminated string.
        match unsafe { text(fmu_guid) } {
            Some(guid) if guid == E::GUID => {}
            guid => return refuse(format!("fmuGUID = {guid:?} does not match {}", E::GUID)),
        }
        let instance = Instance::<E>::new(name, interface, log, logging_on != 0);
        Box::into_raw(Box::new(Component { tag: INSTANCE_TAG, instance })).cast()
    });
    result.unwrap_or(std::ptr::null_mut())
}

pub unsafe fn free_instance<E: Engine>(c: fmi2Component) {
    // SAFETY: `tagged` checks NULL, alignment and the tag.
    if let Some(component) = unsafe { tagged::<Component<E>>(c, INSTANCE_TAG) } {
        // The cleared tag refuses a second free.
        component.tag = 0;
        // SAFETY: a live component of ours, leaked by `instantiate`.
        let boxed = unsafe { Box::from_raw(c.cast::<Component<E>>()) };
        let _ = catch_unwind(AssertUnwindSafe(move || drop(boxed)));
    }
}

pub unsafe fn set_debug_logging<E: Engine>(
    c: fmi2Component,
    on: fmi2Boolean,
    n: usize,
    categories: *const fmi2String,
) -> fmi2Status {
    let call = Call::SetDebugLogging;
    // SAFETY: checks its pointer first.
    unsafe {
        with::<E>(c, call, |i| {
            let Some(pointers) = slice(categories, n) else { return null_argument(i, call, "categories", n) };
            let mut names = Vec::with_capacity(n);
            for &p in pointers {
                // SAFETY: NULL or a NUL-terminated string, by the contract.
                match text(p) {
                    Some(name) => names.push(name),
                    None => return to_fmi(i.fail(call, "a category is NULL or not UTF-8")),
                }
            }
            answer(i.set_debug_logging(on != 0, &names))
        })
    }
}

pub unsafe fn setup_experiment<E: Engine>(
    c: fmi2Component,
    tolerance_defined: fmi2Boolean,
    tolerance: fmi2Real,
    start: fmi2Real,
    stop_defined: fmi2Boolean,
    stop: fmi2Real,
) -> fmi2Status {
    // SAFETY: `with` checks the component.
    unsafe {
        with::<E>(c, Call::SetupExperiment, |i| {
            status_of(i.setup_experiment(
                (tolerance_defined != 0).then_some(tolerance),
                start,
                (stop_defined != 0).then_some(stop),
            ))
        })
    }
}

/// The calls without arguments.
pub unsafe fn simple<E: Engine>(c: fmi2Component, call: Call) -> fmi2Status {
    // SAFETY: `with` checks the component.
    unsafe {
        with::<E>(c, call, |i| {
            status_of(match call {
                Call::EnterInitializationMode => i.enter_initialization_mode(),
                Call::ExitInitializationMode => i.exit_initialization_mode(),
                Call::Terminate => i.terminate(),
                Call::Reset => i.reset(),
                _ => Err(i.unsupported(call)),
            })
        })
    }
}

/// The Model Exchange calls without arguments.
pub unsafe fn simple_exchange<E: ExchangeEngine>(c: fmi2Component, call: Call) -> fmi2Status {
    // SAFETY: `with` checks the component.
    unsafe {
        with::<E>(c, call, |i| {
            status_of(match call {
                Call::EnterEventMode => i.enter_event_mode(),
                Call::EnterContinuousTimeMode => i.enter_continuous_time_mode(),
                _ => Err(i.unsupported(call)),
            })
        })
    }
}

pub unsafe fn get<E: Engine, T: Copy>(
    c: fmi2Component,
    call: Call,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *mut T,
    read: impl FnOnce(&mut Instance<E>, &[u32], &mut [T]) -> CallResult<()>,
) -> fmi2Status {
    // SAFETY: the slices are checked before use.
    unsafe {
        with::<E>(c, call, |i| {
            let Some(vrs) = slice(vr, n) else { return null_argument(i, call, "vr", n) };
            let Some(values) = slice_mut(value, n) else { return null_argument(i, call, "value", n) };
            status_of(read(i, vrs, values))
        })
    }
}

pub unsafe fn set<E: Engine, T: Copy>(
    c: fmi2Component,
    call: Call,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *const T,
    write: Setter<E, T>,
) -> fmi2Status {
    // SAFETY: the slices are checked before use.
    unsafe {
        with::<E>(c, call, |i| {
            let Some(vrs) = slice(vr, n) else { return null_argument(i, call, "vr", n) };
            let Some(values) = slice(value, n) else { return null_argument(i, call, "value", n) };
            answer(write(i, vrs, values))
        })
    }
}

pub unsafe fn get_boolean<E: Engine>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    // SAFETY: as `get`.
    unsafe {
        get::<E, fmi2Boolean>(c, Call::GetBoolean, vr, n, value, |i, vrs, out| {
            let mut flag = [false];
            for (&vr, o) in vrs.iter().zip(out) {
                i.get_boolean(&[vr], &mut flag)?;
                *o = fmi2Boolean::from(flag[0]);
            }
            Ok(())
        })
    }
}

pub unsafe fn set_boolean<E: Engine>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *const fmi2Boolean,
) -> fmi2Status {
    // SAFETY: as `set`.
    unsafe {
        set::<E, fmi2Boolean>(c, Call::SetBoolean, vr, n, value, |i, vrs, values| {
            let mut status = Status::Ok;
            for (&vr, &v) in vrs.iter().zip(values) {
                status = status.max(i.set_boolean(&[vr], &[v != 0])?);
            }
            Ok(status)
        })
    }
}

/// String getters and setters: the shell's engines have no String variables.
pub unsafe fn strings<E: Engine, T>(
    c: fmi2Component,
    call: Call,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *const T,
) -> fmi2Status {
    // SAFETY: the slices are checked before use.
    unsafe {
        with::<E>(c, call, |i| {
            let Some(vrs) = slice(vr, n) else { return null_argument(i, call, "vr", n) };
            if slice(value, n).is_none() {
                return null_argument(i, call, "value", n);
            }
            status_of(i.no_variables_of_type(call, vrs))
        })
    }
}

pub unsafe fn do_step<E: Engine>(c: fmi2Component, t: fmi2Real, h: fmi2Real) -> fmi2Status {
    // SAFETY: `with` checks the component.
    unsafe { with::<E>(c, Call::DoStep, |i| status_of(i.do_step(t, h, false))) }
}

pub unsafe fn output_derivatives<E: Engine>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    order: *const fmi2Integer,
    value: *mut fmi2Real,
) -> fmi2Status {
    let call = Call::GetRealOutputDerivatives;
    // SAFETY: every array is checked before use.
    unsafe {
        with::<E>(c, call, |i| {
            let Some(vrs) = slice(vr, n) else { return null_argument(i, call, "vr", n) };
            let Some(orders) = slice(order, n) else { return null_argument(i, call, "order", n) };
            let Some(values) = slice_mut(value, n) else { return null_argument(i, call, "value", n) };
            status_of(i.output_derivatives(vrs, orders, values))
        })
    }
}

fn kind_name(kind: fmi2StatusKind) -> String {
    match kind {
        fmi2StatusKind_fmi2DoStepStatus => "fmi2DoStepStatus".into(),
        fmi2StatusKind_fmi2PendingStatus => "fmi2PendingStatus".into(),
        fmi2StatusKind_fmi2LastSuccessfulTime => "fmi2LastSuccessfulTime".into(),
        fmi2StatusKind_fmi2Terminated => "fmi2Terminated".into(),
        other => format!("{other} (unknown)"),
    }
}

/// The status queries: the last successful time and termination are
/// given; the step is synchronous, so no other kind is.
pub unsafe fn get_status<E: Engine, T>(
    c: fmi2Component,
    function: &str,
    kind: fmi2StatusKind,
    value: *mut T,
    body: impl FnOnce(&mut Instance<E>, fmi2StatusKind) -> Option<CallResult<T>>,
) -> fmi2Status {
    // SAFETY: `value` is checked before it is written.
    unsafe {
        with::<E>(c, Call::GetStatus, |i| {
            if value.is_null() || !value.is_aligned() {
                return null_argument(i, Call::GetStatus, "value", 1);
            }
            match body(i, kind).unwrap_or_else(|| Err(i.status_not_available(function, &kind_name(kind)))) {
                Ok(v) => {
                    *value = v;
                    fmi2Status_fmi2OK
                }
                Err(status) => to_fmi(status),
            }
        })
    }
}

/// Stores a saved state in the importer's slot, reusing the box there.
///
/// # Safety
///
/// A non-NULL content of the slot is a state this library returned
/// (FMI 2.0 §2.1.8); `tagged` refuses what it can detect.
pub unsafe fn store<E: Engine>(slot: &mut *mut std::ffi::c_void, saved: Saved<E>) {
    // SAFETY: see above.
    match unsafe { tagged::<StateBox<E>>(*slot, STATE_TAG) } {
        Some(existing) => existing.saved = saved,
        None => *slot = Box::into_raw(Box::new(StateBox { tag: STATE_TAG, saved })).cast(),
    }
}

/// The saved state behind an FMU state pointer, if it is one of ours.
///
/// # Safety
///
/// As [`tagged`].
pub unsafe fn saved<'a, E: Engine>(state: *mut std::ffi::c_void) -> Option<&'a mut StateBox<E>> {
    // SAFETY: the tag is read before any reference.
    unsafe { tagged::<StateBox<E>>(state, STATE_TAG) }
}

/// Frees the state in `slot` (NULL is fine); false if it is not one of ours.
///
/// # Safety
///
/// As [`tagged`].
pub unsafe fn free_state<E: Engine>(slot: &mut *mut std::ffi::c_void) -> bool {
    if slot.is_null() {
        return true;
    }
    // SAFETY: the tag is read before any reference.
    let Some(boxed) = (unsafe { saved::<E>(*slot) }) else { return false };
    boxed.tag = 0;
    // SAFETY: a tagged state came from Box::into_raw in `store`.
    drop(unsafe { Box::from_raw((*slot).cast::<StateBox<E>>()) });
    *slot = std::ptr::null_mut();
    true
}

pub unsafe fn get_fmu_state<E: Engine>(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
    let call = Call::GetFmuState;
    // SAFETY: the slot is checked before use.
    unsafe {
        with::<E>(c, call, |i| {
            let Some(slot) = slice_mut(state, 1) else { return null_argument(i, call, "FMUstate", 1) };
            match i.get_state() {
                Ok(saved) => {
                    store(&mut slot[0], saved);
                    fmi2Status_fmi2OK
                }
                Err(status) => to_fmi(status),
            }
        })
    }
}

pub unsafe fn set_fmu_state<E: Engine>(c: fmi2Component, state: fmi2FMUstate) -> fmi2Status {
    let call = Call::SetFmuState;
    // SAFETY: `with` checks the component, `saved` the state.
    unsafe {
        with::<E>(c, call, |i| match saved::<E>(state) {
            Some(boxed) => status_of(i.set_state(&boxed.saved)),
            None => to_fmi(i.fail(call, "FMUstate is NULL or not a state of this FMU")),
        })
    }
}

pub unsafe fn free_fmu_state<E: Engine>(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
    let call = Call::FreeFmuState;
    // SAFETY: the slot is checked before use; its content is ours or NULL.
    unsafe {
        with::<E>(c, call, |i| {
            if let Err(status) = i.check_call(call) {
                return to_fmi(status);
            }
            let Some(slot) = slice_mut(state, 1) else { return null_argument(i, call, "FMUstate", 1) };
            if free_state::<E>(&mut slot[0]) {
                fmi2Status_fmi2OK
            } else {
                to_fmi(i.fail(call, "*FMUstate is not a state of this FMU"))
            }
        })
    }
}

pub unsafe fn serialized_size<E: Engine>(c: fmi2Component, state: fmi2FMUstate, size: *mut usize) -> fmi2Status {
    let call = Call::SerializedFmuStateSize;
    // SAFETY: the pointers are checked before use.
    unsafe {
        with::<E>(c, call, |i| {
            if let Err(status) = i.check_call(call) {
                return to_fmi(status);
            }
            let Some(out) = slice_mut(size, 1) else { return null_argument(i, call, "size", 1) };
            let Some(boxed) = saved::<E>(state) else {
                return to_fmi(i.fail(call, "FMUstate is NULL or not a state of this FMU"));
            };
            match i.serialize(&boxed.saved) {
                Ok(bytes) => {
                    out[0] = bytes.len();
                    fmi2Status_fmi2OK
                }
                Err(status) => to_fmi(status),
            }
        })
    }
}

pub unsafe fn serialize<E: Engine>(
    c: fmi2Component,
    state: fmi2FMUstate,
    bytes: *mut fmi2Byte,
    size: usize,
) -> fmi2Status {
    let call = Call::SerializeFmuState;
    // SAFETY: the pointers are checked before use.
    unsafe {
        with::<E>(c, call, |i| {
            if let Err(status) = i.check_call(call) {
                return to_fmi(status);
            }
            let Some(boxed) = saved::<E>(state) else {
                return to_fmi(i.fail(call, "FMUstate is NULL or not a state of this FMU"));
            };
            let data = match i.serialize(&boxed.saved) {
                Ok(data) => data,
                Err(status) => return to_fmi(status),
            };
            if size != data.len() {
                let message = format!("size = {size}, but fmi2SerializedFMUstateSize gives {}", data.len());
                return to_fmi(i.fail(call, &message));
            }
            let Some(out) = slice_mut(bytes.cast::<u8>(), size) else {
                return null_argument(i, call, "serializedState", size);
            };
            out.copy_from_slice(&data);
            fmi2Status_fmi2OK
        })
    }
}

pub unsafe fn deserialize<E: Engine>(
    c: fmi2Component,
    bytes: *const fmi2Byte,
    size: usize,
    state: *mut fmi2FMUstate,
) -> fmi2Status {
    let call = Call::DeSerializeFmuState;
    // SAFETY: the buffer and the slot are checked before use.
    unsafe {
        with::<E>(c, call, |i| {
            if let Err(status) = i.check_call(call) {
                return to_fmi(status);
            }
            let Some(slot) = slice_mut(state, 1) else { return null_argument(i, call, "FMUstate", 1) };
            let Some(data) = slice(bytes.cast::<u8>(), size) else {
                return null_argument(i, call, "serializedState", size);
            };
            match i.deserialize(data) {
                Ok(saved) => {
                    store(&mut slot[0], saved);
                    fmi2Status_fmi2OK
                }
                Err(status) => to_fmi(status),
            }
        })
    }
}

pub unsafe fn unsupported<E: Engine>(c: fmi2Component, call: Call) -> fmi2Status {
    // SAFETY: `with` checks the component.
    unsafe { with::<E>(c, call, |i| to_fmi(i.unsupported(call))) }
}

// ---------------------------------------------------------------------------
// Model Exchange

pub unsafe fn new_discrete_states<E: ExchangeEngine>(c: fmi2Component, event_info: *mut fmi2EventInfo) -> fmi2Status {
    let call = Call::NewDiscreteStates;
    // SAFETY: `event_info` is checked before it is written.
    unsafe {
        with::<E>(c, call, |i| {
            let Some(out) = slice_mut(event_info, 1) else { return null_argument(i, call, "fmi2EventInfo", 1) };
            match i.new_discrete_states() {
                Ok(info) => {
                    out[0] = fmi2EventInfo {
                        newDiscreteStatesNeeded: info.new_discrete_states_needed.into(),
                        terminateSimulation: info.terminate_simulation.into(),
                        nominalsOfContinuousStatesChanged: info.nominals_of_continuous_states_changed.into(),
                        valuesOfContinuousStatesChanged: info.values_of_continuous_states_changed.into(),
                        nextEventTimeDefined: info.next_event_time.is_some().into(),
                        nextEventTime: info.next_event_time.unwrap_or(0.0),
                    };
                    fmi2Status_fmi2OK
                }
                Err(status) => to_fmi(status),
            }
        })
    }
}

pub unsafe fn completed_integrator_step<E: ExchangeEngine>(
    c: fmi2Component,
    enter_event_mode: *mut fmi2Boolean,
    terminate_simulation: *mut fmi2Boolean,
) -> fmi2Status {
    let call = Call::CompletedIntegratorStep;
    // SAFETY: both flags are checked before they are written.
    unsafe {
        with::<E>(c, call, |i| {
            let Some(event) = slice_mut(enter_event_mode, 1) else {
                return null_argument(i, call, "enterEventMode", 1);
            };
            let Some(terminate) = slice_mut(terminate_simulation, 1) else {
                return null_argument(i, call, "terminateSimulation", 1);
            };
            match i.completed_integrator_step() {
                Ok((enter, stop)) => {
                    event[0] = enter.into();
                    terminate[0] = stop.into();
                    fmi2Status_fmi2OK
                }
                Err(status) => to_fmi(status),
            }
        })
    }
}

pub unsafe fn set_time<E: ExchangeEngine>(c: fmi2Component, time: fmi2Real) -> fmi2Status {
    // SAFETY: `with` checks the component.
    unsafe { with::<E>(c, Call::SetTime, |i| status_of(i.set_time(time))) }
}

pub unsafe fn set_continuous_states<E: ExchangeEngine>(c: fmi2Component, x: *const fmi2Real, nx: usize) -> fmi2Status {
    let call = Call::SetContinuousStates;
    // SAFETY: `x` is checked before use.
    unsafe {
        with::<E>(c, call, |i| {
            let Some(x) = slice(x, nx) else { return null_argument(i, call, "x", nx) };
            status_of(i.set_continuous_states(x))
        })
    }
}

/// The four getters of a vector of the model.
pub unsafe fn vector<E: ExchangeEngine>(
    c: fmi2Component,
    call: Call,
    argument: &str,
    values: *mut fmi2Real,
    n: usize,
    read: Getter1<E>,
) -> fmi2Status {
    // SAFETY: the array is checked before use.
    unsafe {
        with::<E>(c, call, |i| {
            let Some(values) = slice_mut(values, n) else { return null_argument(i, call, argument, n) };
            status_of(read(i, values))
        })
    }
}

/// A getter of one vector of [`Instance`].
pub type Getter1<E> = fn(&mut Instance<E>, &mut [f64]) -> CallResult<()>;

pub unsafe fn directional_derivative<E: ExchangeEngine>(
    c: fmi2Component,
    unknown: *const fmi2ValueReference,
    n_unknown: usize,
    known: *const fmi2ValueReference,
    n_known: usize,
    dv_known: *const fmi2Real,
    dv_unknown: *mut fmi2Real,
) -> fmi2Status {
    let call = Call::GetDirectionalDerivative;
    // SAFETY: every array is checked before use.
    unsafe {
        with::<E>(c, call, |i| {
            let Some(unknowns) = slice(unknown, n_unknown) else {
                return null_argument(i, call, "vUnknown_ref", n_unknown);
            };
            let Some(knowns) = slice(known, n_known) else { return null_argument(i, call, "vKnown_ref", n_known) };
            let Some(dv_known) = slice(dv_known, n_known) else { return null_argument(i, call, "dvKnown", n_known) };
            let Some(dv_unknown) = slice_mut(dv_unknown, n_unknown) else {
                return null_argument(i, call, "dvUnknown", n_unknown);
            };
            status_of(i.directional_derivative(unknowns, knowns, dv_known, dv_unknown))
        })
    }
}

/// The log category of the shell's errors, for messages before an instance exists.
pub fn error_category<E: Engine>() -> &'static str {
    let name = crate::model::SHELL_CATEGORIES[Category::Error as usize];
    E::LOG_CATEGORIES.iter().copied().find(|&c| c == name).unwrap_or(name)
}

/// Emits every `fmi2*` export of FMI 2.0 Co-Simulation of one sampled
/// [`Model`](crate::Model); invoke it once in the model crate's export module.
#[macro_export]
macro_rules! export_fmi2_co_simulation {
    ($model:ty) => {
        $crate::export_fmi2!($crate::Sampled<$model>);
    };
}

/// Emits every `fmi2*` export of one engine: `export_fmi2!(Engine)` for
/// Co-Simulation, `export_fmi2!(Engine, model_exchange)` for both
/// interfaces (the engine is an [`ExchangeEngine`](crate::ExchangeEngine)).
/// Invoke it once in the model crate's export module.
#[macro_export]
macro_rules! export_fmi2 {
    ($model:ty) => {
        $crate::__fmi2_common!($model, false);
        $crate::__fmi2_co_simulation_only!($model);
    };
    ($model:ty, model_exchange) => {
        $crate::__fmi2_common!($model, true);
        $crate::__fmi2_model_exchange!($model);
    };
}

/// The exports both interfaces have (see [`export_fmi2!`]).
#[doc(hidden)]
#[macro_export]
macro_rules! __fmi2_common {
    ($model:ty, $model_exchange:expr) => {
        use $crate::fmi2 as shell;
        use $crate::fmi_sys::fmi2::*;
        use $crate::Call;

        #[no_mangle]
        pub extern "C" fn fmi2GetTypesPlatform() -> *const ::std::ffi::c_char {
            shell::get_types_platform()
        }
        #[no_mangle]
        pub extern "C" fn fmi2GetVersion() -> *const ::std::ffi::c_char {
            shell::get_version()
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi2Instantiate(
            name: fmi2String,
            fmu_type: fmi2Type,
            guid: fmi2String,
            _resources: fmi2String,
            functions: *const fmi2CallbackFunctions,
            _visible: fmi2Boolean,
            logging_on: fmi2Boolean,
        ) -> fmi2Component {
            // SAFETY: the shell checks every pointer.
            unsafe { shell::instantiate::<$model>(name, fmu_type, guid, functions, logging_on, $model_exchange) }
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi2FreeInstance(c: fmi2Component) {
            // SAFETY: the shell checks the component.
            unsafe { shell::free_instance::<$model>(c) }
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi2SetDebugLogging(
            c: fmi2Component,
            on: fmi2Boolean,
            n: usize,
            categories: *const fmi2String,
        ) -> fmi2Status {
            // SAFETY: the shell checks every pointer.
            unsafe { shell::set_debug_logging::<$model>(c, on, n, categories) }
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi2SetupExperiment(
            c: fmi2Component,
            td: fmi2Boolean,
            tol: fmi2Real,
            start: fmi2Real,
            sd: fmi2Boolean,
            stop: fmi2Real,
        ) -> fmi2Status {
            // SAFETY: the shell checks the component.
            unsafe { shell::setup_experiment::<$model>(c, td, tol, start, sd, stop) }
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi2EnterInitializationMode(c: fmi2Component) -> fmi2Status {
            // SAFETY: the shell checks the component.
            unsafe { shell::simple::<$model>(c, Call::EnterInitializationMode) }
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi2ExitInitializationMode(c: fmi2Component) -> fmi2Status {
            // SAFETY: the shell checks the component.
            unsafe { shell::simple::<$model>(c, Call::ExitInitializationMode) }
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi2Terminate(c: fmi2Component) -> fmi2Status {
            // SAFETY: the shell checks the component.
            unsafe { shell::simple::<$model>(c, Call::Terminate) }
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi2Reset(c: fmi2Component) -> fmi2Status {
            // SAFETY: the shell checks the component.
            unsafe { shell::simple::<$model>(c, Call::Reset) }
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi2GetReal(
            c: fmi2Component,
            vr: *const fmi2ValueReference,
            n: usize,
            value: *mut fmi2Real,
        ) -> fmi2Status {
            // SAFETY: the shell checks every pointer.
            unsafe { shell::get::<$model, f64>(c, Call::GetReal, vr, n, value, $crate::Instance::get_real) }
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi2GetInteger(
            c: fmi2Component,
            vr: *const fmi2ValueReference,
            n: usize,
            value: *mut fmi2Integer,
        ) -> fmi2Status {
            // SAFETY: the shell checks every pointer.
            unsafe { shell::get::<$model, i32>(c, Call::GetInteger, vr, n, value, $crate::Instance::get_integer) }
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi2GetBoolean(
            c: fmi2Component,
            vr: *const fmi2ValueReference,
            n: usize,
            value: *mut fmi2Boolean,
        ) -> fmi2Status {
            // SAFETY: the shell checks every pointer.
            unsafe { shell::get_boolean::<$model>(c, vr, n, value) }
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi2GetString(
            c: fmi2Component,
            vr: *const fmi2ValueReference,
            n: usize,
            value: *mut fmi2String,
        ) -> fmi2Status {
            // SAFETY: the shell checks every pointer.
            unsafe { shell::strings::<$model, fmi2String>(c, Call::GetString, vr, n, value) }
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi2SetReal(
            c: fmi2Component,
            vr: *const fmi2ValueReference,
            n: usize,
            value: *const fmi2Real,
        ) -> fmi2Status {
            // SAFETY: the shell checks every pointer.
            unsafe { shell::set::<$model, f64>(c, Call::SetReal, vr, n, value, $crate::Instance::set_real) }
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi2SetInteger(
            c: fmi2Component,
            vr: *const fmi2ValueReference,
            n: usize,
            value: *const fmi2Integer,
        ) -> fmi2Status {
            // SAFETY: the shell checks every pointer.
            unsafe { shell::set::<$model, i32>(c, Call::SetInteger, vr, n, value, $crate::Instance::set_integer) }
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi2SetBoolean(
            c: fmi2Component,
            vr: *const fmi2ValueReference,
            n: usize,
            value: *const fmi2Boolean,
        ) -> fmi2Status {
            // SAFETY: the shell checks every pointer.
            unsafe { shell::set_boolean::<$model>(c, vr, n, value) }
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi2SetString(
            c: fmi2Component,
            vr: *const fmi2ValueReference,
            n: usize,
            value: *const fmi2String,
        ) -> fmi2Status {
            // SAFETY: the shell checks every pointer.
            unsafe { shell::strings::<$model, fmi2String>(c, Call::SetString, vr, n, value) }
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi2GetFMUstate(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
            // SAFETY: the shell checks every pointer.
            unsafe { shell::get_fmu_state::<$model>(c, state) }
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi2SetFMUstate(c: fmi2Component, state: fmi2FMUstate) -> fmi2Status {
            // SAFETY: the shell checks every pointer.
            unsafe { shell::set_fmu_state::<$model>(c, state) }
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi2FreeFMUstate(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
            // SAFETY: the shell checks every pointer.
            unsafe { shell::free_fmu_state::<$model>(c, state) }
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
            c: fmi2Component,
            state: fmi2FMUstate,
            size: *mut usize,
        ) -> fmi2Status {
            // SAFETY: the shell checks every pointer.
            unsafe { shell::serialized_size::<$model>(c, state, size) }
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi2SerializeFMUstate(
            c: fmi2Component,
            state: fmi2FMUstate,
            bytes: *mut fmi2Byte,
            size: usize,
        ) -> fmi2Status {
            // SAFETY: the shell checks every pointer.
            unsafe { shell::serialize::<$model>(c, state, bytes, size) }
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
            c: fmi2Component,
            bytes: *const fmi2Byte,
            size: usize,
            state: *mut fmi2FMUstate,
        ) -> fmi2Status {
            // SAFETY: the shell checks every pointer.
            unsafe { shell::deserialize::<$model>(c, bytes, size, state) }
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
            c: fmi2Component,
            _vr: *const fmi2ValueReference,
            _n: usize,
            _order: *const fmi2Integer,
            _value: *const fmi2Real,
        ) -> fmi2Status {
            // SAFETY: the shell checks the component.
            unsafe { shell::unsupported::<$model>(c, Call::SetRealInputDerivatives) }
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
            c: fmi2Component,
            vr: *const fmi2ValueReference,
            n: usize,
            order: *const fmi2Integer,
            value: *mut fmi2Real,
        ) -> fmi2Status {
            // SAFETY: the shell checks every pointer.
            unsafe { shell::output_derivatives::<$model>(c, vr, n, order, value) }
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi2DoStep(
            c: fmi2Component,
            t: fmi2Real,
            h: fmi2Real,
            _no_prior: fmi2Boolean,
        ) -> fmi2Status {
            // SAFETY: the shell checks the component.
            unsafe { shell::do_step::<$model>(c, t, h) }
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi2CancelStep(c: fmi2Component) -> fmi2Status {
            // SAFETY: the shell checks the component.
            unsafe { shell::unsupported::<$model>(c, Call::CancelStep) }
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi2GetStatus(
            c: fmi2Component,
            kind: fmi2StatusKind,
            value: *mut fmi2Status,
        ) -> fmi2Status {
            // SAFETY: the shell checks every pointer.
            unsafe { shell::get_status::<$model, fmi2Status>(c, "fmi2GetStatus", kind, value, |_, _| None) }
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi2GetRealStatus(
            c: fmi2Component,
            kind: fmi2StatusKind,
            value: *mut fmi2Real,
        ) -> fmi2Status {
            // SAFETY: the shell checks every pointer.
            unsafe {
                shell::get_status::<$model, f64>(c, "fmi2GetRealStatus", kind, value, |i, kind| {
                    (kind == fmi2StatusKind_fmi2LastSuccessfulTime).then(|| i.last_successful_time())
                })
            }
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi2GetIntegerStatus(
            c: fmi2Component,
            kind: fmi2StatusKind,
            value: *mut fmi2Integer,
        ) -> fmi2Status {
            // SAFETY: the shell checks every pointer.
            unsafe { shell::get_status::<$model, fmi2Integer>(c, "fmi2GetIntegerStatus", kind, value, |_, _| None) }
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi2GetBooleanStatus(
            c: fmi2Component,
            kind: fmi2StatusKind,
            value: *mut fmi2Boolean,
        ) -> fmi2Status {
            // SAFETY: the shell checks every pointer.
            unsafe {
                shell::get_status::<$model, fmi2Boolean>(c, "fmi2GetBooleanStatus", kind, value, |i, kind| {
                    (kind == fmi2StatusKind_fmi2Terminated).then(|| i.terminated().map(fmi2Boolean::from))
                })
            }
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi2GetStringStatus(
            c: fmi2Component,
            kind: fmi2StatusKind,
            value: *mut fmi2String,
        ) -> fmi2Status {
            // SAFETY: the shell checks every pointer.
            unsafe { shell::get_status::<$model, fmi2String>(c, "fmi2GetStringStatus", kind, value, |_, _| None) }
        }
        // The exports have exactly the signatures of the FMI headers' typedefs.
        const _: () = {
            let _: fmi2GetTypesPlatformTYPE = Some(fmi2GetTypesPlatform);
            let _: fmi2GetVersionTYPE = Some(fmi2GetVersion);
            let _: fmi2SetDebugLoggingTYPE = Some(fmi2SetDebugLogging);
            let _: fmi2InstantiateTYPE = Some(fmi2Instantiate);
            let _: fmi2FreeInstanceTYPE = Some(fmi2FreeInstance);
            let _: fmi2SetupExperimentTYPE = Some(fmi2SetupExperiment);
            let _: fmi2EnterInitializationModeTYPE = Some(fmi2EnterInitializationMode);
            let _: fmi2ExitInitializationModeTYPE = Some(fmi2ExitInitializationMode);
            let _: fmi2TerminateTYPE = Some(fmi2Terminate);
            let _: fmi2ResetTYPE = Some(fmi2Reset);
            let _: fmi2GetRealTYPE = Some(fmi2GetReal);
            let _: fmi2GetIntegerTYPE = Some(fmi2GetInteger);
            let _: fmi2GetBooleanTYPE = Some(fmi2GetBoolean);
            let _: fmi2GetStringTYPE = Some(fmi2GetString);
            let _: fmi2SetRealTYPE = Some(fmi2SetReal);
            let _: fmi2SetIntegerTYPE = Some(fmi2SetInteger);
            let _: fmi2SetBooleanTYPE = Some(fmi2SetBoolean);
            let _: fmi2SetStringTYPE = Some(fmi2SetString);
            let _: fmi2GetFMUstateTYPE = Some(fmi2GetFMUstate);
            let _: fmi2SetFMUstateTYPE = Some(fmi2SetFMUstate);
            let _: fmi2FreeFMUstateTYPE = Some(fmi2FreeFMUstate);
            let _: fmi2SerializedFMUstateSizeTYPE = Some(fmi2SerializedFMUstateSize);
            let _: fmi2SerializeFMUstateTYPE = Some(fmi2SerializeFMUstate);
            let _: fmi2DeSerializeFMUstateTYPE = Some(fmi2DeSerializeFMUstate);
            let _: fmi2SetRealInputDerivativesTYPE = Some(fmi2SetRealInputDerivatives);
            let _: fmi2GetRealOutputDerivativesTYPE = Some(fmi2GetRealOutputDerivatives);
            let _: fmi2DoStepTYPE = Some(fmi2DoStep);
            let _: fmi2CancelStepTYPE = Some(fmi2CancelStep);
            let _: fmi2GetStatusTYPE = Some(fmi2GetStatus);
            let _: fmi2GetRealStatusTYPE = Some(fmi2GetRealStatus);
            let _: fmi2GetIntegerStatusTYPE = Some(fmi2GetIntegerStatus);
            let _: fmi2GetBooleanStatusTYPE = Some(fmi2GetBooleanStatus);
            let _: fmi2GetStringStatusTYPE = Some(fmi2GetStringStatus);
        };
    };
}

/// What an FMU without Model Exchange answers in its place (see [`export_fmi2!`]).
#[doc(hidden)]
#[macro_export]
macro_rules! __fmi2_co_simulation_only {
    ($model:ty) => {
        // The imports of `__fmi2_common`.
        #[no_mangle]
        pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
            c: fmi2Component,
            _unknown: *const fmi2ValueReference,
            _n_unknown: usize,
            _known: *const fmi2ValueReference,
            _n_known: usize,
            _dv_known: *const fmi2Real,
            _dv_unknown: *mut fmi2Real,
        ) -> fmi2Status {
            // SAFETY: the shell checks the component.
            unsafe { shell::unsupported::<$model>(c, Call::GetDirectionalDerivative) }
        }
    };
}

/// The Model Exchange exports (see [`export_fmi2!`]).
#[doc(hidden)]
#[macro_export]
macro_rules! __fmi2_model_exchange {
    ($model:ty) => {
        // The imports of `__fmi2_common`.

        #[no_mangle]
        pub unsafe extern "C" fn fmi2EnterEventMode(c: fmi2Component) -> fmi2Status {
            // SAFETY: the shell checks the component.
            unsafe { shell::simple_exchange::<$model>(c, Call::EnterEventMode) }
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi2EnterContinuousTimeMode(c: fmi2Component) -> fmi2Status {
            // SAFETY: the shell checks the component.
            unsafe { shell::simple_exchange::<$model>(c, Call::EnterContinuousTimeMode) }
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi2NewDiscreteStates(c: fmi2Component, info: *mut fmi2EventInfo) -> fmi2Status {
            // SAFETY: the shell checks every pointer.
            unsafe { shell::new_discrete_states::<$model>(c, info) }
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi2CompletedIntegratorStep(
            c: fmi2Component,
            _no_prior: fmi2Boolean,
            enter_event_mode: *mut fmi2Boolean,
            terminate_simulation: *mut fmi2Boolean,
        ) -> fmi2Status {
            // SAFETY: the shell checks every pointer.
            unsafe { shell::completed_integrator_step::<$model>(c, enter_event_mode, terminate_simulation) }
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi2SetTime(c: fmi2Component, time: fmi2Real) -> fmi2Status {
            // SAFETY: the shell checks the component.
            unsafe { shell::set_time::<$model>(c, time) }
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi2SetContinuousStates(
            c: fmi2Component,
            x: *const fmi2Real,
            nx: usize,
        ) -> fmi2Status {
            // SAFETY: the shell checks every pointer.
            unsafe { shell::set_continuous_states::<$model>(c, x, nx) }
        }
        $crate::__fmi2_vector_getter!(
            $model,
            fmi2GetDerivatives,
            Call::GetDerivatives,
            "derivatives",
            get_derivatives,
        );
        $crate::__fmi2_vector_getter!(
            $model,
            fmi2GetEventIndicators,
            Call::GetEventIndicators,
            "eventIndicators",
            get_event_indicators,
        );
        $crate::__fmi2_vector_getter!(
            $model,
            fmi2GetContinuousStates,
            Call::GetContinuousStates,
            "x",
            get_continuous_states,
        );
        $crate::__fmi2_vector_getter!(
            $model,
            fmi2GetNominalsOfContinuousStates,
            Call::GetNominalsOfContinuousStates,
            "x_nominal",
            get_nominals_of_continuous_states,
        );
        #[no_mangle]
        pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
            c: fmi2Component,
            unknown: *const fmi2ValueReference,
            n_unknown: usize,
            known: *const fmi2ValueReference,
            n_known: usize,
            dv_known: *const fmi2Real,
            dv_unknown: *mut fmi2Real,
        ) -> fmi2Status {
            // SAFETY: the shell checks every pointer.
            unsafe {
                shell::directional_derivative::<$model>(c, unknown, n_unknown, known, n_known, dv_known, dv_unknown)
            }
        }
        const _: () = {
            let _: fmi2GetDirectionalDerivativeTYPE = Some(fmi2GetDirectionalDerivative);
            let _: fmi2EnterEventModeTYPE = Some(fmi2EnterEventMode);
            let _: fmi2NewDiscreteStatesTYPE = Some(fmi2NewDiscreteStates);
            let _: fmi2EnterContinuousTimeModeTYPE = Some(fmi2EnterContinuousTimeMode);
            let _: fmi2CompletedIntegratorStepTYPE = Some(fmi2CompletedIntegratorStep);
            let _: fmi2SetTimeTYPE = Some(fmi2SetTime);
            let _: fmi2SetContinuousStatesTYPE = Some(fmi2SetContinuousStates);
            let _: fmi2GetDerivativesTYPE = Some(fmi2GetDerivatives);
            let _: fmi2GetEventIndicatorsTYPE = Some(fmi2GetEventIndicators);
            let _: fmi2GetContinuousStatesTYPE = Some(fmi2GetContinuousStates);
            let _: fmi2GetNominalsOfContinuousStatesTYPE = Some(fmi2GetNominalsOfContinuousStates);
        };
    };
}

/// One of the four getters of a vector of the model (see [`export_fmi2!`]).
#[doc(hidden)]
#[macro_export]
macro_rules! __fmi2_vector_getter {
    ($model:ty, $export:ident, $call:expr, $argument:literal, $method:ident $(,)?) => {
        #[no_mangle]
        pub unsafe extern "C" fn $export(c: fmi2Component, values: *mut fmi2Real, n: usize) -> fmi2Status {
            // SAFETY: the shell checks every pointer.
            unsafe { shell::vector::<$model>(c, $call, $argument, values, n, $crate::Instance::$method) }
        }
    };
}
