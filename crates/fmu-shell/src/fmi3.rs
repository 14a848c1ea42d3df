//! The C border of FMI 3.0 for any [`ExchangeEngine`]: Co-Simulation with
//! Event Mode and early return, and Model Exchange. The same rules as the
//! FMI 2.0 border ([`crate::fmi2`]): every export checks its pointers and
//! lengths, runs its body under the panic boundary and hands over to the
//! safe [`Fmi3Instance`]; FMU states share the FMI 2.0 box, their standard
//! is checked by the instance. [`export_fmi3!`] emits the `fmi3*` symbols
//! of one model crate.
//!
//! # Safety
//!
//! As in [`crate::fmi2`], by the FMI 3.0 contract.
#![allow(unsafe_code)]
#![allow(clippy::missing_safety_doc)]
// Names of constants follow the FMI headers.
#![allow(non_upper_case_globals)]

use std::panic::{catch_unwind, AssertUnwindSafe};

use fmi_sys::fmi3::*;

use crate::border::{c_string, text, with_handle, Handle, Silent};
use crate::engine::{Engine, EventInfo};
use crate::fmi2::{saved, store, StateBox};
use crate::instance::Saved;
use crate::{CallResult, Fmi3Instance, Interface, Log, Status};

/// Marks live FMI 3.0 instances (an FMI 2.0 component is refused).
const INSTANCE_TAG: u64 = 0x464d_5553_4833_4c49; // "FMUSH3LI"

/// `repr(C)` with the tag first, like the FMI 2.0 component: either kind
/// of pointer can be told apart by its first word.
#[repr(C)]
struct Component<E> {
    tag: u64,
    instance: Fmi3Instance<E>,
}

struct CallbackLogger {
    logger: unsafe extern "C" fn(fmi3InstanceEnvironment, fmi3Status, fmi3String, fmi3String),
    environment: fmi3InstanceEnvironment,
}

impl Log for CallbackLogger {
    fn log(&self, status: Status, category: &str, message: &str) {
        let category = c_string(category);
        let message = c_string(message);
        // SAFETY: the importer gave a logger that stays valid for the
        // instance's lifetime; both strings are NUL-terminated and outlive
        // the call (FMI 3.0 passes the message as is, without a format).
        unsafe { (self.logger)(self.environment, to_fmi(status), category.as_ptr(), message.as_ptr()) }
    }
}

pub fn to_fmi(status: Status) -> fmi3Status {
    match status {
        Status::Ok => fmi3Status_fmi3OK,
        Status::Warning => fmi3Status_fmi3Warning,
        Status::Discard => fmi3Status_fmi3Discard,
        Status::Error => fmi3Status_fmi3Error,
        Status::Fatal => fmi3Status_fmi3Fatal,
    }
}

pub fn status_of<T>(result: CallResult<T>) -> fmi3Status {
    match result {
        Ok(_) => fmi3Status_fmi3OK,
        Err(status) => to_fmi(status),
    }
}

/// The instance behind a pointer, if it is one of ours.
unsafe fn component<'a, E: Engine>(c: fmi3Instance) -> Option<&'a mut Component<E>> {
    // SAFETY: `tagged` reads the tag first, on its own: an FMI 2.0 component
    // of this library also starts with its (different) tag, so mixing the
    // two up is refused without reading past its end.
    unsafe { crate::border::tagged::<Component<E>>(c, INSTANCE_TAG) }
}

impl<E: Engine> Handle for Component<E> {
    const TAG: u64 = INSTANCE_TAG;
    fn fatal(&mut self, function: &str, message: &str) {
        self.instance.unchecked().fatal(function, message);
    }
}

/// Runs `body` on the instance behind `c`: NULL and foreign pointers are
/// refused, a panic becomes `fmi3Fatal`.
pub unsafe fn with_instance<E: Engine>(
    c: fmi3Instance,
    name: &str,
    body: impl FnOnce(&mut Fmi3Instance<E>) -> fmi3Status,
) -> fmi3Status {
    let answers = [fmi3Status_fmi3Error, fmi3Status_fmi3Fatal];
    // SAFETY: `with_handle` checks NULL, alignment and the tag before any reference.
    unsafe { with_handle::<Component<E>, _>(c, name, answers, |component| body(&mut component.instance)) }
}

pub fn null_argument<E: Engine>(instance: &mut Fmi3Instance<E>, name: &str, argument: &str, n: usize) -> fmi3Status {
    let message = format!("{argument} is NULL (or misaligned) while its length is {n}");
    to_fmi(instance.unchecked().fail_named(name, &message))
}

/// The saved state behind an FMU state pointer, if it is one of ours.
pub unsafe fn snapshot<'a, E: Engine>(state: fmi3FMUState) -> Option<&'a mut StateBox<E>> {
    // SAFETY: `saved` reads the tag before any reference.
    unsafe { saved::<E>(state) }
}

/// Stores a saved state in the importer's slot (checked non-NULL and aligned).
pub unsafe fn store_snapshot<E: Engine>(slot: *mut fmi3FMUState, value: Saved<E>) {
    // SAFETY: the caller checked the slot; its content is NULL or ours.
    unsafe { store::<E>(&mut *slot, value) }
}

/// Both instantiate functions: checks the name and token, creates the instance.
#[allow(clippy::too_many_arguments)]
pub unsafe fn instantiate<E: Engine>(
    function: &str,
    instance_name: fmi3String,
    token: fmi3String,
    (interface, model_exchange): (Interface, bool),
    flags: (bool, bool),
    logging_on: bool,
    environment: fmi3InstanceEnvironment,
    log_message: fmi3LogMessageCallback,
) -> fmi3Instance {
    let result = catch_unwind(AssertUnwindSafe(|| {
        // logMessage "can be NULL" (FMI 3.0 §2.3.1): the instance then stays silent.
        let log: Box<dyn Log> = match log_message {
            Some(logger) => Box::new(CallbackLogger { logger, environment }),
            None => Box::new(Silent),
        };
        let refuse = |message: String| {
            log.log(Status::Error, crate::fmi2::error_category::<E>(), &format!("{function}: {message}"));
            std::ptr::null_mut()
        };
        // SAFETY: instance_name is NULL or a NUL-terminated string.
        let name = unsafe { text(instance_name) }.unwrap_or("");
        if name.is_empty() {
            return refuse("instanceName is NULL or empty".into());
        }
        if interface == Interface::ModelExchange && !model_exchange {
            return refuse("this FMU has Co-Simulation only".into());
        }
        // SAFETY: token is NULL or a NUL-terminated string.
        match unsafe { text(token) } {
            Some(t) if t == E::GUID => {}
            t => return refuse(format!("instantiationToken = {t:?} does not match {}", E::GUID)),
        }
        let instance = Fmi3Instance::<E>::new(name, interface, flags.0, flags.1, log, logging_on);
        Box::into_raw(Box::new(Component { tag: INSTANCE_TAG, instance })).cast()
    }));
    result.unwrap_or(std::ptr::null_mut())
}

pub unsafe fn free_instance<E: Engine>(c: fmi3Instance) {
    // SAFETY: `component` checks NULL, alignment and the tag.
    if let Some(component) = unsafe { component::<E>(c) } {
        component.tag = 0;
        // SAFETY: the pointer came from Box::into_raw in `instantiate`; the
        // cleared tag refuses any later use we can detect.
        let boxed = unsafe { Box::from_raw(c.cast::<Component<E>>()) };
        let _ = catch_unwind(AssertUnwindSafe(move || drop(boxed)));
    }
}

/// The event update of an engine without Model Exchange: its instances
/// are co-simulations, whose step handled every event already.
pub fn no_model_exchange<E: Engine>(_: &mut crate::Instance<E>) -> CallResult<EventInfo> {
    Ok(EventInfo::QUIET)
}

/// Writes through out-pointers after checking them all.
#[doc(hidden)]
#[macro_export]
macro_rules! __fmi3_out_pointers {
    ($instance:expr, $name:expr, $($pointer:ident => $argument:literal),+ $(,)?) => {
        $(
            if $pointer.is_null() || !$pointer.is_aligned() {
                return null_argument($instance, $name, $argument, 1);
            }
        )+
    };
}

/// Exports whose only argument is the instance.
#[doc(hidden)]
#[macro_export]
macro_rules! __fmi3_plain {
    ($engine:ty, $export:ident, $body:expr) => {
        #[no_mangle]
        pub unsafe extern "C" fn $export(c: fmi3Instance) -> fmi3Status {
            // SAFETY: see the parent module's safety contract; no pointer but `c`.
            unsafe { with_instance::<$engine>(c, stringify!($export), $body) }
        }
    };
}

/// A getter or setter of a type the FMU has: checks the arrays, hands over
/// to the instance; `$answer` turns the instance's answer into a status
/// (only a Float64 setter can warn: a clamped valve command).
#[doc(hidden)]
#[macro_export]
macro_rules! __fmi3_accessor {
    ($engine:ty, $export:ident, $values:ty, $slice:ident, $call:expr, $method:ident, $answer:expr) => {
        #[no_mangle]
        pub unsafe extern "C" fn $export(
            c: fmi3Instance,
            vrs: *const fmi3ValueReference,
            n_vr: usize,
            values: $values,
            n_values: usize,
        ) -> fmi3Status {
            // SAFETY: see the parent module's safety contract; both arrays
            // are checked by `slice` or `slice_mut`.
            unsafe {
                with_instance::<$engine>(c, stringify!($export), |instance| {
                    let name = stringify!($export);
                    if let Err(status) = instance.check(Function::Shared($call)) {
                        return to_fmi(status);
                    }
                    if let Err(status) = instance.check_values(name, n_vr, n_values) {
                        return to_fmi(status);
                    }
                    let Some(vrs) = slice(vrs, n_vr) else {
                        return null_argument(instance, name, "valueReferences", n_vr);
                    };
                    let Some(values) = $slice(values, n_values) else {
                        return null_argument(instance, name, "values", n_values);
                    };
                    match instance.core($call) {
                        Ok(core) => match core.$method(vrs, values) {
                            Ok(answer) => to_fmi($answer(answer)),
                            Err(status) => to_fmi(status),
                        },
                        Err(status) => to_fmi(status),
                    }
                })
            }
        }
    };
}

/// Getters and setters of types the FMU has no variables of: fine for no
/// variables, an error naming the first value reference otherwise.
#[doc(hidden)]
#[macro_export]
macro_rules! __fmi3_no_such_type {
    ($engine:ty, $export:ident, $values:ty, $type_name:literal, $call:expr) => {
        #[no_mangle]
        pub unsafe extern "C" fn $export(
            c: fmi3Instance,
            vrs: *const fmi3ValueReference,
            n_vr: usize,
            _values: $values,
            _n_values: usize,
        ) -> fmi3Status {
            // SAFETY: see the parent module's safety contract; only the
            // value references are read, checked by `slice`.
            unsafe {
                with_instance::<$engine>(c, stringify!($export), |instance| {
                    let name = stringify!($export);
                    if let Err(status) = instance.check(Function::Shared($call)) {
                        return to_fmi(status);
                    }
                    let Some(vrs) = slice(vrs, n_vr) else {
                        return null_argument(instance, name, "valueReferences", n_vr);
                    };
                    status_of(instance.no_variables_of_type(name, $type_name, vrs))
                })
            }
        }
    };
}

/// Functions of features the FMU does not declare (clocks, dependencies,
/// adjoints, input derivatives): present, answering fmi3Error with a reason.
#[doc(hidden)]
#[macro_export]
macro_rules! __fmi3_unsupported {
    ($engine:ty, $export:ident ( $($argument:ident : $type:ty),* )) => {
        #[no_mangle]
        pub unsafe extern "C" fn $export(c: fmi3Instance, $($argument: $type),*) -> fmi3Status {
            $(let _ = $argument;)*
            // SAFETY: see the parent module's safety contract; no argument
            // but `c` is touched.
            unsafe { with_instance::<$engine>(c, stringify!($export), |i| to_fmi(i.unsupported(stringify!($export)))) }
        }
    };
}

/// The four getters of a vector of the model: same checks, same shape.
#[doc(hidden)]
#[macro_export]
macro_rules! __fmi3_vector_getter {
    ($engine:ty, $export:ident, $call:expr, $method:ident, $argument:literal) => {
        #[no_mangle]
        pub unsafe extern "C" fn $export(c: fmi3Instance, values: *mut fmi3Float64, n: usize) -> fmi3Status {
            // SAFETY: see the parent module's safety contract; the array is
            // checked by `slice_mut`.
            unsafe {
                with_instance::<$engine>(c, stringify!($export), |instance| {
                    if let Err(status) = instance.check(Function::Shared($call)) {
                        return to_fmi(status);
                    }
                    let Some(values) = slice_mut(values, n) else {
                        return null_argument(instance, stringify!($export), $argument, n);
                    };
                    status_of(instance.unchecked().$method(values))
                })
            }
        }
    };
}

/// The two counts of the model's vectors.
#[doc(hidden)]
#[macro_export]
macro_rules! __fmi3_count {
    ($engine:ty, $export:ident, $function:expr) => {
        #[no_mangle]
        pub unsafe extern "C" fn $export(c: fmi3Instance, n: *mut usize) -> fmi3Status {
            // SAFETY: see the parent module's safety contract; `n` is checked
            // for NULL and alignment before it is written.
            unsafe {
                with_instance::<$engine>(c, stringify!($export), |instance| {
                    $crate::__fmi3_out_pointers!(instance, stringify!($export), n => "n");
                    match instance.number_of($function) {
                        Ok(count) => {
                            *n = count;
                            fmi3Status_fmi3OK
                        }
                        Err(status) => to_fmi(status),
                    }
                })
            }
        }
    };
}

/// Emits every `fmi3*` export of one engine: `export_fmi3!(Engine)` for
/// Co-Simulation (with Event Mode and early return), and
/// `export_fmi3!(Engine, model_exchange)` for Model Exchange too (the
/// engine is an [`ExchangeEngine`](crate::ExchangeEngine)). Invoke it once
/// in a module of the model crate's exports.
#[macro_export]
macro_rules! export_fmi3 {
    ($engine:ty) => {
        $crate::__fmi3_common!($engine, false, $crate::fmi3::no_model_exchange::<$engine>);
        // What an FMU without Model Exchange answers in its place.
        $crate::__fmi3_unsupported!($engine, fmi3EnterContinuousTimeMode());
        $crate::__fmi3_unsupported!($engine, fmi3CompletedIntegratorStep(
            no_set_fmu_state_prior: fmi3Boolean,
            enter_event_mode: *mut fmi3Boolean,
            terminate_simulation: *mut fmi3Boolean
        ));
        $crate::__fmi3_unsupported!($engine, fmi3SetTime(time: fmi3Float64));
        $crate::__fmi3_unsupported!($engine, fmi3SetContinuousStates(x: *const fmi3Float64, nx: usize));
        $crate::__fmi3_unsupported!($engine, fmi3GetContinuousStateDerivatives(values: *mut fmi3Float64, n: usize));
        $crate::__fmi3_unsupported!($engine, fmi3GetEventIndicators(values: *mut fmi3Float64, n: usize));
        $crate::__fmi3_unsupported!($engine, fmi3GetContinuousStates(values: *mut fmi3Float64, n: usize));
        $crate::__fmi3_unsupported!($engine, fmi3GetNominalsOfContinuousStates(values: *mut fmi3Float64, n: usize));
        $crate::__fmi3_unsupported!($engine, fmi3GetNumberOfContinuousStates(n: *mut usize));
        $crate::__fmi3_unsupported!($engine, fmi3GetNumberOfEventIndicators(n: *mut usize));
        $crate::__fmi3_unsupported!($engine, fmi3GetDirectionalDerivative(
            unknowns: *const fmi3ValueReference,
            n_unknowns: usize,
            knowns: *const fmi3ValueReference,
            n_knowns: usize,
            seed: *const fmi3Float64,
            n_seed: usize,
            sensitivity: *mut fmi3Float64,
            n_sensitivity: usize
        ));
    };
    ($engine:ty, model_exchange) => {
        $crate::__fmi3_common!($engine, true, $crate::Instance::<$engine>::new_discrete_states);
        $crate::__fmi3_model_exchange!($engine);
    };
}

/// The exports both interfaces have (see [`export_fmi3!`]).
#[doc(hidden)]
#[macro_export]
macro_rules! __fmi3_common {
    ($engine:ty, $model_exchange:expr, $update:expr) => {
        use ::std::ffi::c_char;
        use $crate::border::{slice, slice_mut, text};
        use $crate::fmi2::free_state;
        use $crate::fmi3::{
            free_instance, instantiate, null_argument, snapshot, status_of, store_snapshot, to_fmi, with_instance,
        };
        use $crate::fmi_sys::fmi3::*;
        use $crate::{Call, Function, Interface, Status};

        // ---------------------------------------------------------------------------
        // Instantiation

        #[no_mangle]
        pub extern "C" fn fmi3GetVersion() -> *const c_char {
            c"3.0".as_ptr()
        }

        #[no_mangle]
        pub unsafe extern "C" fn fmi3InstantiateCoSimulation(
            instance_name: fmi3String,
            instantiation_token: fmi3String,
            _resource_path: fmi3String,
            _visible: fmi3Boolean,
            logging_on: fmi3Boolean,
            event_mode_used: fmi3Boolean,
            early_return_allowed: fmi3Boolean,
            _required_intermediate_variables: *const fmi3ValueReference,
            _n_required_intermediate_variables: usize,
            instance_environment: fmi3InstanceEnvironment,
            log_message: fmi3LogMessageCallback,
            _intermediate_update: fmi3IntermediateUpdateCallback,
        ) -> fmi3Instance {
            // SAFETY: the strings are checked by `text`; no other pointer is read.
            unsafe {
                instantiate::<$engine>(
                    "fmi3InstantiateCoSimulation",
                    instance_name,
                    instantiation_token,
                    (Interface::CoSimulation, $model_exchange),
                    (event_mode_used, early_return_allowed),
                    logging_on,
                    instance_environment,
                    log_message,
                )
            }
        }

        #[no_mangle]
        pub unsafe extern "C" fn fmi3InstantiateModelExchange(
            instance_name: fmi3String,
            instantiation_token: fmi3String,
            _resource_path: fmi3String,
            _visible: fmi3Boolean,
            logging_on: fmi3Boolean,
            instance_environment: fmi3InstanceEnvironment,
            log_message: fmi3LogMessageCallback,
        ) -> fmi3Instance {
            // SAFETY: the strings are checked by `text`; no other pointer is read.
            unsafe {
                instantiate::<$engine>(
                    "fmi3InstantiateModelExchange",
                    instance_name,
                    instantiation_token,
                    (Interface::ModelExchange, $model_exchange),
                    (false, false),
                    logging_on,
                    instance_environment,
                    log_message,
                )
            }
        }

        #[no_mangle]
        pub unsafe extern "C" fn fmi3InstantiateScheduledExecution(
            _instance_name: fmi3String,
            _instantiation_token: fmi3String,
            _resource_path: fmi3String,
            _visible: fmi3Boolean,
            _logging_on: fmi3Boolean,
            _instance_environment: fmi3InstanceEnvironment,
            _log_message: fmi3LogMessageCallback,
            _clock_update: fmi3ClockUpdateCallback,
            _lock_preemption: fmi3LockPreemptionCallback,
            _unlock_preemption: fmi3UnlockPreemptionCallback,
        ) -> fmi3Instance {
            // The model description declares no ScheduledExecution interface.
            std::ptr::null_mut()
        }

        #[no_mangle]
        pub unsafe extern "C" fn fmi3FreeInstance(c: fmi3Instance) {
            // SAFETY: the shell checks NULL, alignment and the tag.
            unsafe { free_instance::<$engine>(c) }
        }

        // ---------------------------------------------------------------------------
        // Logging, initialization, modes

        #[no_mangle]
        pub unsafe extern "C" fn fmi3SetDebugLogging(
            c: fmi3Instance,
            logging_on: fmi3Boolean,
            n_categories: usize,
            categories: *const fmi3String,
        ) -> fmi3Status {
            // SAFETY: see the parent module's safety contract; the array and each
            // string are checked before use.
            unsafe {
                with_instance::<$engine>(c, "fmi3SetDebugLogging", |instance| {
                    let name = "fmi3SetDebugLogging";
                    let Some(pointers) = slice(categories, n_categories) else {
                        return null_argument(instance, name, "categories", n_categories);
                    };
                    let mut names = Vec::with_capacity(pointers.len());
                    for &pointer in pointers {
                        match text(pointer) {
                            Some(category) => names.push(category),
                            None => return to_fmi(instance.unchecked().fail_named(name, "a category is NULL or not UTF-8")),
                        }
                    }
                    match instance.core(Call::SetDebugLogging) {
                        Ok(core) => to_fmi(core.set_debug_logging(logging_on, &names).unwrap_or_else(|status| status)),
                        Err(status) => to_fmi(status),
                    }
                })
            }
        }

        #[no_mangle]
        pub unsafe extern "C" fn fmi3EnterInitializationMode(
            c: fmi3Instance,
            tolerance_defined: fmi3Boolean,
            tolerance: fmi3Float64,
            start_time: fmi3Float64,
            stop_time_defined: fmi3Boolean,
            stop_time: fmi3Float64,
        ) -> fmi3Status {
            // SAFETY: see the parent module's safety contract; no pointer but `c`.
            unsafe {
                with_instance::<$engine>(c, "fmi3EnterInitializationMode", |i| {
                    let tolerance = tolerance_defined.then_some(tolerance);
                    let stop = stop_time_defined.then_some(stop_time);
                    status_of(i.enter_initialization_mode(tolerance, start_time, stop))
                })
            }
        }


        $crate::__fmi3_plain!($engine, fmi3ExitInitializationMode, |i| status_of(i.exit_initialization_mode()));
        $crate::__fmi3_plain!($engine, fmi3EnterEventMode, |i| status_of(i.enter_event_mode()));
        $crate::__fmi3_plain!($engine, fmi3EnterStepMode, |i| status_of(i.enter_step_mode()));
        $crate::__fmi3_plain!($engine, fmi3Terminate, |i| status_of(i.core(Call::Terminate).and_then(|core| core.terminate())));
        $crate::__fmi3_plain!($engine, fmi3Reset, |i| status_of(i.core(Call::Reset).and_then(|core| core.reset())));
        $crate::__fmi3_plain!($engine, fmi3EnterConfigurationMode, |i| to_fmi(i.unsupported("fmi3EnterConfigurationMode")));
        $crate::__fmi3_plain!($engine, fmi3ExitConfigurationMode, |i| to_fmi(i.unsupported("fmi3ExitConfigurationMode")));
        $crate::__fmi3_plain!($engine, fmi3EvaluateDiscreteStates, |i| to_fmi(i.unsupported("fmi3EvaluateDiscreteStates")));

        #[no_mangle]
        pub unsafe extern "C" fn fmi3UpdateDiscreteStates(
            c: fmi3Instance,
            discrete_states_need_update: *mut fmi3Boolean,
            terminate_simulation: *mut fmi3Boolean,
            nominals_changed: *mut fmi3Boolean,
            values_changed: *mut fmi3Boolean,
            next_event_time_defined: *mut fmi3Boolean,
            next_event_time: *mut fmi3Float64,
        ) -> fmi3Status {
            // SAFETY: see the parent module's safety contract; every out-pointer is
            // checked for NULL and alignment before it is written.
            unsafe {
                with_instance::<$engine>(c, "fmi3UpdateDiscreteStates", |instance| {
                    $crate::__fmi3_out_pointers!(
                        instance,
                        "fmi3UpdateDiscreteStates",
                        discrete_states_need_update => "discreteStatesNeedUpdate",
                        terminate_simulation => "terminateSimulation",
                        nominals_changed => "nominalsOfContinuousStatesChanged",
                        values_changed => "valuesOfContinuousStatesChanged",
                        next_event_time_defined => "nextEventTimeDefined",
                        next_event_time => "nextEventTime",
                    );
                    match instance.update_discrete_states($update) {
                        Ok(info) => {
                            *discrete_states_need_update = info.new_discrete_states_needed;
                            *terminate_simulation = info.terminate_simulation;
                            *nominals_changed = info.nominals_of_continuous_states_changed;
                            *values_changed = info.values_of_continuous_states_changed;
                            *next_event_time_defined = info.next_event_time.is_some();
                            *next_event_time = info.next_event_time.unwrap_or(0.0);
                            fmi3Status_fmi3OK
                        }
                        Err(status) => to_fmi(status),
                    }
                })
            }
        }

        // ---------------------------------------------------------------------------
        // Getters and setters


        $crate::__fmi3_accessor!($engine, fmi3GetFloat64, *mut fmi3Float64, slice_mut, Call::GetReal, get_real, |()| Status::Ok);
        $crate::__fmi3_accessor!($engine, fmi3GetInt32, *mut fmi3Int32, slice_mut, Call::GetInteger, get_integer, |()| Status::Ok);
        $crate::__fmi3_accessor!($engine, fmi3GetBoolean, *mut fmi3Boolean, slice_mut, Call::GetBoolean, get_boolean, |()| Status::Ok);
        $crate::__fmi3_accessor!($engine, fmi3SetFloat64, *const fmi3Float64, slice, Call::SetReal, set_real, |status: Status| status);
        $crate::__fmi3_accessor!($engine, fmi3SetInt32, *const fmi3Int32, slice, Call::SetInteger, set_integer, |status: Status| status);
        $crate::__fmi3_accessor!($engine, fmi3SetBoolean, *const fmi3Boolean, slice, Call::SetBoolean, set_boolean, |status: Status| status);


        $crate::__fmi3_no_such_type!($engine, fmi3GetFloat32, *mut fmi3Float32, "Float32", Call::GetReal);
        $crate::__fmi3_no_such_type!($engine, fmi3GetInt8, *mut fmi3Int8, "Int8", Call::GetInteger);
        $crate::__fmi3_no_such_type!($engine, fmi3GetUInt8, *mut fmi3UInt8, "UInt8", Call::GetInteger);
        $crate::__fmi3_no_such_type!($engine, fmi3GetInt16, *mut fmi3Int16, "Int16", Call::GetInteger);
        $crate::__fmi3_no_such_type!($engine, fmi3GetUInt16, *mut fmi3UInt16, "UInt16", Call::GetInteger);
        $crate::__fmi3_no_such_type!($engine, fmi3GetUInt32, *mut fmi3UInt32, "UInt32", Call::GetInteger);
        $crate::__fmi3_no_such_type!($engine, fmi3GetInt64, *mut fmi3Int64, "Int64", Call::GetInteger);
        $crate::__fmi3_no_such_type!($engine, fmi3GetUInt64, *mut fmi3UInt64, "UInt64", Call::GetInteger);
        $crate::__fmi3_no_such_type!($engine, fmi3GetString, *mut fmi3String, "String", Call::GetString);
        $crate::__fmi3_no_such_type!($engine, fmi3SetFloat32, *const fmi3Float32, "Float32", Call::SetReal);
        $crate::__fmi3_no_such_type!($engine, fmi3SetInt8, *const fmi3Int8, "Int8", Call::SetInteger);
        $crate::__fmi3_no_such_type!($engine, fmi3SetUInt8, *const fmi3UInt8, "UInt8", Call::SetInteger);
        $crate::__fmi3_no_such_type!($engine, fmi3SetInt16, *const fmi3Int16, "Int16", Call::SetInteger);
        $crate::__fmi3_no_such_type!($engine, fmi3SetUInt16, *const fmi3UInt16, "UInt16", Call::SetInteger);
        $crate::__fmi3_no_such_type!($engine, fmi3SetUInt32, *const fmi3UInt32, "UInt32", Call::SetInteger);
        $crate::__fmi3_no_such_type!($engine, fmi3SetInt64, *const fmi3Int64, "Int64", Call::SetInteger);
        $crate::__fmi3_no_such_type!($engine, fmi3SetUInt64, *const fmi3UInt64, "UInt64", Call::SetInteger);
        $crate::__fmi3_no_such_type!($engine, fmi3SetString, *const fmi3String, "String", Call::SetString);

        #[no_mangle]
        pub unsafe extern "C" fn fmi3GetBinary(
            c: fmi3Instance,
            vrs: *const fmi3ValueReference,
            n_vr: usize,
            _value_sizes: *mut usize,
            _values: *mut fmi3Binary,
            _n_values: usize,
        ) -> fmi3Status {
            // SAFETY: see the parent module's safety contract; only the value
            // references are read, checked by `slice`.
            unsafe {
                with_instance::<$engine>(c, "fmi3GetBinary", |instance| {
                    let Some(vrs) = slice(vrs, n_vr) else {
                        return null_argument(instance, "fmi3GetBinary", "valueReferences", n_vr);
                    };
                    status_of(instance.no_variables_of_type("fmi3GetBinary", "Binary", vrs))
                })
            }
        }

        #[no_mangle]
        pub unsafe extern "C" fn fmi3SetBinary(
            c: fmi3Instance,
            vrs: *const fmi3ValueReference,
            n_vr: usize,
            _value_sizes: *const usize,
            _values: *const fmi3Binary,
            _n_values: usize,
        ) -> fmi3Status {
            // SAFETY: see the parent module's safety contract; only the value
            // references are read, checked by `slice`.
            unsafe {
                with_instance::<$engine>(c, "fmi3SetBinary", |instance| {
                    let Some(vrs) = slice(vrs, n_vr) else {
                        return null_argument(instance, "fmi3SetBinary", "valueReferences", n_vr);
                    };
                    status_of(instance.no_variables_of_type("fmi3SetBinary", "Binary", vrs))
                })
            }
        }


        $crate::__fmi3_unsupported!($engine, fmi3GetClock(vrs: *const fmi3ValueReference, n: usize, values: *mut fmi3Clock));
        $crate::__fmi3_unsupported!($engine, fmi3SetClock(vrs: *const fmi3ValueReference, n: usize, values: *const fmi3Clock));
        $crate::__fmi3_unsupported!($engine, fmi3GetNumberOfVariableDependencies(vr: fmi3ValueReference, n: *mut usize));
        $crate::__fmi3_unsupported!($engine, fmi3GetVariableDependencies(
            dependent: fmi3ValueReference,
            element_indices: *mut usize,
            independents: *mut fmi3ValueReference,
            independent_indices: *mut usize,
            kinds: *mut fmi3DependencyKind,
            n: usize
        ));
        $crate::__fmi3_unsupported!($engine, fmi3GetAdjointDerivative(
            unknowns: *const fmi3ValueReference,
            n_unknowns: usize,
            knowns: *const fmi3ValueReference,
            n_knowns: usize,
            seed: *const fmi3Float64,
            n_seed: usize,
            sensitivity: *mut fmi3Float64,
            n_sensitivity: usize
        ));
        $crate::__fmi3_unsupported!($engine, fmi3SetInputDerivatives(
            vrs: *const fmi3ValueReference,
            n_vr: usize,
            orders: *const fmi3Int32,
            values: *const fmi3Float64,
            n_values: usize
        ));
        $crate::__fmi3_unsupported!($engine, fmi3GetIntervalDecimal(
            vrs: *const fmi3ValueReference,
            n: usize,
            intervals: *mut fmi3Float64,
            qualifiers: *mut fmi3IntervalQualifier
        ));
        $crate::__fmi3_unsupported!($engine, fmi3GetIntervalFraction(
            vrs: *const fmi3ValueReference,
            n: usize,
            counters: *mut fmi3UInt64,
            resolutions: *mut fmi3UInt64,
            qualifiers: *mut fmi3IntervalQualifier
        ));
        $crate::__fmi3_unsupported!($engine, fmi3GetShiftDecimal(vrs: *const fmi3ValueReference, n: usize, shifts: *mut fmi3Float64));
        $crate::__fmi3_unsupported!($engine, fmi3GetShiftFraction(
            vrs: *const fmi3ValueReference,
            n: usize,
            counters: *mut fmi3UInt64,
            resolutions: *mut fmi3UInt64
        ));
        $crate::__fmi3_unsupported!($engine, fmi3SetIntervalDecimal(vrs: *const fmi3ValueReference, n: usize, intervals: *const fmi3Float64));
        $crate::__fmi3_unsupported!($engine, fmi3SetIntervalFraction(
            vrs: *const fmi3ValueReference,
            n: usize,
            counters: *const fmi3UInt64,
            resolutions: *const fmi3UInt64
        ));
        $crate::__fmi3_unsupported!($engine, fmi3SetShiftDecimal(vrs: *const fmi3ValueReference, n: usize, shifts: *const fmi3Float64));
        $crate::__fmi3_unsupported!($engine, fmi3SetShiftFraction(
            vrs: *const fmi3ValueReference,
            n: usize,
            counters: *const fmi3UInt64,
            resolutions: *const fmi3UInt64
        ));
        $crate::__fmi3_unsupported!($engine, fmi3ActivateModelPartition(clock: fmi3ValueReference, time: fmi3Float64));

        // ---------------------------------------------------------------------------
        // FMU states

        #[no_mangle]
        pub unsafe extern "C" fn fmi3GetFMUState(c: fmi3Instance, state: *mut fmi3FMUState) -> fmi3Status {
            // SAFETY: see the parent module's safety contract; `state` is checked
            // before it is read or written.
            unsafe {
                with_instance::<$engine>(c, "fmi3GetFMUState", |instance| {
                    if state.is_null() || !state.is_aligned() {
                        return null_argument(instance, "fmi3GetFMUState", "FMUState", 1);
                    }
                    match instance.snapshot() {
                        Ok(value) => {
                            store_snapshot(state, value);
                            fmi3Status_fmi3OK
                        }
                        Err(status) => to_fmi(status),
                    }
                })
            }
        }

        #[no_mangle]
        pub unsafe extern "C" fn fmi3SetFMUState(c: fmi3Instance, state: fmi3FMUState) -> fmi3Status {
            // SAFETY: see the parent module's safety contract; `snapshot` checks the state.
            unsafe {
                with_instance::<$engine>(c, "fmi3SetFMUState", |instance| {
                    let core = match instance.core(Call::SetFmuState) {
                        Ok(core) => core,
                        Err(status) => return to_fmi(status),
                    };
                    match snapshot::<$engine>(state) {
                        Some(saved) => status_of(core.set_state(&saved.saved)),
                        None => to_fmi(core.fail(Call::SetFmuState, "FMUState is NULL or not a state of this FMU")),
                    }
                })
            }
        }

        #[no_mangle]
        pub unsafe extern "C" fn fmi3FreeFMUState(c: fmi3Instance, state: *mut fmi3FMUState) -> fmi3Status {
            // SAFETY: see the parent module's safety contract; `state` is checked,
            // its content by `snapshot`.
            unsafe {
                with_instance::<$engine>(c, "fmi3FreeFMUState", |instance| {
                    let core = match instance.core(Call::FreeFmuState) {
                        Ok(core) => core,
                        Err(status) => return to_fmi(status),
                    };
                    if state.is_null() || !state.is_aligned() {
                        return to_fmi(core.fail(Call::FreeFmuState, "FMUState is NULL (or misaligned)"));
                    }
                    if (*state).is_null() {
                        return fmi3Status_fmi3OK;
                    }
                    if free_state::<$engine>(&mut *state) {
                        fmi3Status_fmi3OK
                    } else {
                        to_fmi(core.fail(Call::FreeFmuState, "*FMUState is not a state of this FMU"))
                    }
                })
            }
        }

        #[no_mangle]
        pub unsafe extern "C" fn fmi3SerializedFMUStateSize(
            c: fmi3Instance,
            state: fmi3FMUState,
            size: *mut usize,
        ) -> fmi3Status {
            // SAFETY: see the parent module's safety contract; pointers are checked first.
            unsafe {
                with_instance::<$engine>(c, "fmi3SerializedFMUStateSize", |instance| {
                    let call = Call::SerializedFmuStateSize;
                    if let Err(status) = instance.check(Function::Shared(call)) {
                        return to_fmi(status);
                    }
                    $crate::__fmi3_out_pointers!(instance, "fmi3SerializedFMUStateSize", size => "size");
                    let core = instance.unchecked();
                    let Some(saved) = snapshot::<$engine>(state) else {
                        return to_fmi(core.fail(call, "FMUState is NULL or not a state of this FMU"));
                    };
                    match core.serialize(&saved.saved) {
                        Ok(bytes) => {
                            *size = bytes.len();
                            fmi3Status_fmi3OK
                        }
                        Err(status) => to_fmi(status),
                    }
                })
            }
        }

        #[no_mangle]
        pub unsafe extern "C" fn fmi3SerializeFMUState(
            c: fmi3Instance,
            state: fmi3FMUState,
            serialized: *mut fmi3Byte,
            size: usize,
        ) -> fmi3Status {
            // SAFETY: see the parent module's safety contract; the buffer is checked by `slice_mut`.
            unsafe {
                with_instance::<$engine>(c, "fmi3SerializeFMUState", |instance| {
                    let call = Call::SerializeFmuState;
                    let core = match instance.core(call) {
                        Ok(core) => core,
                        Err(status) => return to_fmi(status),
                    };
                    let Some(saved) = snapshot::<$engine>(state) else {
                        return to_fmi(core.fail(call, "FMUState is NULL or not a state of this FMU"));
                    };
                    let bytes = match core.serialize(&saved.saved) {
                        Ok(bytes) => bytes,
                        Err(status) => return to_fmi(status),
                    };
                    if size != bytes.len() {
                        let message = format!("size = {size}, but fmi3SerializedFMUStateSize gives {}", bytes.len());
                        return to_fmi(core.fail(call, &message));
                    }
                    let Some(buffer) = slice_mut(serialized, size) else {
                        return null_argument(instance, "fmi3SerializeFMUState", "serializedState", size);
                    };
                    buffer.copy_from_slice(&bytes);
                    fmi3Status_fmi3OK
                })
            }
        }

        #[no_mangle]
        pub unsafe extern "C" fn fmi3DeserializeFMUState(
            c: fmi3Instance,
            serialized: *const fmi3Byte,
            size: usize,
            state: *mut fmi3FMUState,
        ) -> fmi3Status {
            // SAFETY: see the parent module's safety contract; pointers are checked first.
            unsafe {
                with_instance::<$engine>(c, "fmi3DeserializeFMUState", |instance| {
                    let name = "fmi3DeserializeFMUState";
                    if let Err(status) = instance.check(Function::Shared(Call::DeSerializeFmuState)) {
                        return to_fmi(status);
                    }
                    $crate::__fmi3_out_pointers!(instance, name, state => "FMUState");
                    let Some(bytes) = slice(serialized, size) else {
                        return null_argument(instance, name, "serializedState", size);
                    };
                    match instance.unchecked().deserialize(bytes) {
                        Ok(value) => {
                            store_snapshot(state, value);
                            fmi3Status_fmi3OK
                        }
                        Err(status) => to_fmi(status),
                    }
                })
            }
        }

        // ---------------------------------------------------------------------------
        // Co-simulation

        #[no_mangle]
        pub unsafe extern "C" fn fmi3DoStep(
            c: fmi3Instance,
            current_communication_point: fmi3Float64,
            communication_step_size: fmi3Float64,
            _no_set_fmu_state_prior_to_current_point: fmi3Boolean,
            event_handling_needed: *mut fmi3Boolean,
            terminate_simulation: *mut fmi3Boolean,
            early_return: *mut fmi3Boolean,
            last_successful_time: *mut fmi3Float64,
        ) -> fmi3Status {
            // SAFETY: see the parent module's safety contract; every out-pointer is
            // checked for NULL and alignment before it is written.
            unsafe {
                with_instance::<$engine>(c, "fmi3DoStep", |instance| {
                    $crate::__fmi3_out_pointers!(
                        instance,
                        "fmi3DoStep",
                        event_handling_needed => "eventHandlingNeeded",
                        terminate_simulation => "terminateSimulation",
                        early_return => "earlyReturn",
                        last_successful_time => "lastSuccessfulTime",
                    );
                    match instance.do_step(current_communication_point, communication_step_size) {
                        Ok(result) => {
                            *event_handling_needed = result.event_handling_needed;
                            *terminate_simulation = result.terminate_simulation;
                            *early_return = result.early_return;
                            *last_successful_time = result.last_successful_time;
                            fmi3Status_fmi3OK
                        }
                        Err(status) => {
                            *event_handling_needed = false;
                            *terminate_simulation = status == Status::Discard;
                            *early_return = false;
                            *last_successful_time = instance.last_successful_time();
                            to_fmi(status)
                        }
                    }
                })
            }
        }

        #[no_mangle]
        pub unsafe extern "C" fn fmi3GetOutputDerivatives(
            c: fmi3Instance,
            vrs: *const fmi3ValueReference,
            n_vr: usize,
            orders: *const fmi3Int32,
            values: *mut fmi3Float64,
            n_values: usize,
        ) -> fmi3Status {
            // SAFETY: see the parent module's safety contract; every array is
            // checked by `slice` or `slice_mut`.
            unsafe {
                with_instance::<$engine>(c, "fmi3GetOutputDerivatives", |instance| {
                    let name = "fmi3GetOutputDerivatives";
                    let call = Call::GetRealOutputDerivatives;
                    if let Err(status) = instance.check(Function::Shared(call)) {
                        return to_fmi(status);
                    }
                    if let Err(status) = instance.check_values(name, n_vr, n_values) {
                        return to_fmi(status);
                    }
                    let Some(vrs) = slice(vrs, n_vr) else { return null_argument(instance, name, "valueReferences", n_vr) };
                    let Some(orders) = slice(orders, n_vr) else { return null_argument(instance, name, "orders", n_vr) };
                    let Some(values) = slice_mut(values, n_values) else {
                        return null_argument(instance, name, "values", n_values);
                    };
                    status_of(instance.unchecked().output_derivatives(vrs, orders, values))
                })
            }
        }

    };
}

/// The Model Exchange exports (see [`export_fmi3!`]).
#[doc(hidden)]
#[macro_export]
macro_rules! __fmi3_model_exchange {
    ($engine:ty) => {
        // The imports of `__fmi3_common`.
        $crate::__fmi3_plain!($engine, fmi3EnterContinuousTimeMode, |i| status_of(
            i.core(Call::EnterContinuousTimeMode).and_then(|core| core.enter_continuous_time_mode())
        ));
        // ---------------------------------------------------------------------------
        // Model exchange

        #[no_mangle]
        pub unsafe extern "C" fn fmi3CompletedIntegratorStep(
            c: fmi3Instance,
            _no_set_fmu_state_prior_to_current_point: fmi3Boolean,
            enter_event_mode: *mut fmi3Boolean,
            terminate_simulation: *mut fmi3Boolean,
        ) -> fmi3Status {
            // SAFETY: see the parent module's safety contract; both flags are checked
            // for NULL and alignment before they are written.
            unsafe {
                with_instance::<$engine>(c, "fmi3CompletedIntegratorStep", |instance| {
                    $crate::__fmi3_out_pointers!(
                        instance,
                        "fmi3CompletedIntegratorStep",
                        enter_event_mode => "enterEventMode",
                        terminate_simulation => "terminateSimulation",
                    );
                    match instance.core(Call::CompletedIntegratorStep).and_then(|core| core.completed_integrator_step()) {
                        Ok((event, terminate)) => {
                            *enter_event_mode = event;
                            *terminate_simulation = terminate;
                            fmi3Status_fmi3OK
                        }
                        Err(status) => to_fmi(status),
                    }
                })
            }
        }

        #[no_mangle]
        pub unsafe extern "C" fn fmi3SetTime(c: fmi3Instance, time: fmi3Float64) -> fmi3Status {
            // SAFETY: see the parent module's safety contract; no pointer but `c`.
            unsafe {
                with_instance::<$engine>(c, "fmi3SetTime", |i| status_of(i.core(Call::SetTime).and_then(|core| core.set_time(time))))
            }
        }

        #[no_mangle]
        pub unsafe extern "C" fn fmi3SetContinuousStates(c: fmi3Instance, x: *const fmi3Float64, nx: usize) -> fmi3Status {
            // SAFETY: see the parent module's safety contract; `x` is checked by `slice`.
            unsafe {
                with_instance::<$engine>(c, "fmi3SetContinuousStates", |instance| {
                    if let Err(status) = instance.check(Function::Shared(Call::SetContinuousStates)) {
                        return to_fmi(status);
                    }
                    let Some(x) = slice(x, nx) else { return null_argument(instance, "fmi3SetContinuousStates", "x", nx) };
                    status_of(instance.unchecked().set_continuous_states(x))
                })
            }
        }


        $crate::__fmi3_vector_getter!($engine, fmi3GetContinuousStateDerivatives, Call::GetDerivatives, get_derivatives, "derivatives");
        $crate::__fmi3_vector_getter!($engine, fmi3GetEventIndicators, Call::GetEventIndicators, get_event_indicators, "eventIndicators");
        $crate::__fmi3_vector_getter!($engine, fmi3GetContinuousStates, Call::GetContinuousStates, get_continuous_states, "continuousStates");
        $crate::__fmi3_vector_getter!($engine,
            fmi3GetNominalsOfContinuousStates,
            Call::GetNominalsOfContinuousStates,
            get_nominals_of_continuous_states,
            "nominals"
        );


        $crate::__fmi3_count!($engine, fmi3GetNumberOfContinuousStates, Function::GetNumberOfContinuousStates);
        $crate::__fmi3_count!($engine, fmi3GetNumberOfEventIndicators, Function::GetNumberOfEventIndicators);

        #[no_mangle]
        pub unsafe extern "C" fn fmi3GetDirectionalDerivative(
            c: fmi3Instance,
            unknowns: *const fmi3ValueReference,
            n_unknowns: usize,
            knowns: *const fmi3ValueReference,
            n_knowns: usize,
            seed: *const fmi3Float64,
            n_seed: usize,
            sensitivity: *mut fmi3Float64,
            n_sensitivity: usize,
        ) -> fmi3Status {
            // SAFETY: see the parent module's safety contract; every array is checked
            // by `slice` or `slice_mut` before use.
            unsafe {
                with_instance::<$engine>(c, "fmi3GetDirectionalDerivative", |instance| {
                    let name = "fmi3GetDirectionalDerivative";
                    let call = Call::GetDirectionalDerivative;
                    if let Err(status) = instance.check(Function::Shared(call)) {
                        return to_fmi(status);
                    }
                    for (n, expected, what) in [(n_seed, n_knowns, "nSeed"), (n_sensitivity, n_unknowns, "nSensitivity")] {
                        if n != expected {
                            let message = format!("{what} = {n} must equal the number of scalar variables, {expected}");
                            return to_fmi(instance.unchecked().fail_named(name, &message));
                        }
                    }
                    let Some(unknowns) = slice(unknowns, n_unknowns) else {
                        return null_argument(instance, name, "unknowns", n_unknowns);
                    };
                    let Some(knowns) = slice(knowns, n_knowns) else {
                        return null_argument(instance, name, "knowns", n_knowns);
                    };
                    let Some(seed) = slice(seed, n_seed) else { return null_argument(instance, name, "seed", n_seed) };
                    let Some(sensitivity) = slice_mut(sensitivity, n_sensitivity) else {
                        return null_argument(instance, name, "sensitivity", n_sensitivity);
                    };
                    status_of(instance.unchecked().directional_derivative(unknowns, knowns, seed, sensitivity))
                })
            }
        }
    };
}
