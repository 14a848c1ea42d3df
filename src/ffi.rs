//! The C border: every `fmi2*` function of the FMI 2.0 common API, of its
//! co-simulation (in `co_simulation`) and model-exchange (in
//! `model_exchange`) APIs, and (in `fmi3`) every `fmi3*` function of FMI 3.0. Each export checks its pointers and lengths before it
//! touches them, runs its body under `catch_unwind` (a panic answers
//! `fmi2Fatal`, it never unwinds into the importer) and hands over to the
//! safe [`Instance`].
//!
//! # Safety
//!
//! The exports are `unsafe extern "C"`: the importer must keep the FMI 2.0
//! contract, i.e. pass an `fmi2Component` that `fmi2Instantiate` returned and
//! that has not been freed, arrays of at least the stated length, and
//! NUL-terminated strings, and not call one instance from two threads at
//! once. What can be checked is checked: NULL pointers, a tag that tells an
//! instance or FMU state of this library from other memory, and every value.
#![allow(clippy::missing_safety_doc)]
// Names of constants and functions follow the FMI headers.
#![allow(non_upper_case_globals)]

use std::ffi::c_char;
use std::panic::{catch_unwind, AssertUnwindSafe};

use fmi_sys::fmi2::*;

mod co_simulation;
mod fmi3;
mod model_exchange;

use crate::instance::{Call, Instance, Interface, Log, Snapshot, Status};
use crate::variables::{GUID, LOG_CATEGORIES};
use fmu_shell::border::{
    c_string, slice, slice_mut, status_of, tagged, text, to_fmi, with_handle, CallbackLogger, Handle, Silent,
};

/// Marks live instances and states of this library, so that a stale or
/// foreign pointer is answered with an error rather than used.
const INSTANCE_TAG: u64 = 0x5348_454c_4c43_4f4e; // "SHELLCON"
const STATE_TAG: u64 = 0x5343_4f4e_5354_4154; // "SCONSTAT"

/// `repr(C)` with the tag first: the FMI 3.0 exports read the tag of
/// whatever instance pointer they get, also one of these.
#[repr(C)]
struct Component {
    tag: u64,
    instance: Instance,
}

#[repr(C)]
struct StateBox {
    tag: u64,
    snapshot: Snapshot,
}

impl Handle for Component {
    const TAG: u64 = INSTANCE_TAG;
    fn fatal(&mut self, function: &str, message: &str) {
        self.instance.fatal(function, message);
    }
}

/// Runs `body` on the instance behind `c`: NULL and foreign pointers are
/// refused, a panic becomes `fmi2Fatal`.
unsafe fn with_instance(c: fmi2Component, name: &str, body: impl FnOnce(&mut Instance) -> fmi2Status) -> fmi2Status {
    let answers = [fmi2Status_fmi2Error, fmi2Status_fmi2Fatal];
    // SAFETY: `with_handle` checks NULL, alignment and the tag before any reference.
    unsafe { with_handle::<Component, _>(c, name, answers, |component| body(&mut component.instance)) }
}

/// The instance behind a component pointer, if it is one of ours.
unsafe fn component<'a>(c: fmi2Component) -> Option<&'a mut Component> {
    // SAFETY: `tagged` checks NULL, alignment and the tag before any
    // reference; by the FMI contract `c` came from fmi2Instantiate (a leaked
    // Box<Component>, tag first) and is used by one thread at a time.
    unsafe { tagged(c, INSTANCE_TAG) }
}

/// The snapshot behind an FMU state pointer, if it is one of ours.
unsafe fn snapshot<'a>(state: fmi2FMUstate) -> Option<&'a mut StateBox> {
    // SAFETY: as in `component`: the tag is read before any reference; a
    // state came from fmi2GetFMUstate or fmi2DeSerializeFMUstate (a leaked
    // Box<StateBox>, tag first) and has not been freed.
    unsafe { tagged(state, STATE_TAG) }
}

fn null_argument(instance: &mut Instance, call: Call, argument: &str, n: usize) -> fmi2Status {
    to_fmi(instance.fail(call, &format!("{argument} is NULL (or misaligned) while its length is {n}")))
}

/// Stores a snapshot in the importer's FMU state slot, reusing the box that
/// is already there (FMI 2.0 allows it).
unsafe fn store_snapshot(slot: *mut fmi2FMUstate, value: Snapshot) {
    // SAFETY: the caller checked `slot` is non-NULL and aligned; the
    // importer owns it for the call. A non-NULL content must be a state
    // previously returned by this library (FMI 2.0 §2.1.8).
    unsafe {
        if let Some(existing) = snapshot(*slot) {
            existing.snapshot = value;
        } else {
            *slot = Box::into_raw(Box::new(StateBox { tag: STATE_TAG, snapshot: value })).cast();
        }
    }
}

// ---------------------------------------------------------------------------
// Functions without an instance

#[no_mangle]
pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
    c"default".as_ptr()
}

#[no_mangle]
pub extern "C" fn fmi2GetVersion() -> *const c_char {
    c"2.0".as_ptr()
}

#[no_mangle]
pub unsafe extern "C" fn fmi2Instantiate(
    instance_name: fmi2String,
    fmu_type: fmi2Type,
    fmu_guid: fmi2String,
    _fmu_resource_location: fmi2String,
    functions: *const fmi2CallbackFunctions,
    _visible: fmi2Boolean,
    logging_on: fmi2Boolean,
) -> fmi2Component {
    let result = catch_unwind(|| {
        if functions.is_null() || !functions.is_aligned() {
            return std::ptr::null_mut();
        }
        // SAFETY: non-NULL and aligned; the importer passes a valid struct
        // that outlives the instance (FMI 2.0 §2.1.5).
        let functions = unsafe { &*functions };
        // SAFETY: instance_name is NULL or a NUL-terminated string.
        let name = unsafe { text(instance_name) }.unwrap_or("");
        // Without a logger the instance works and stays silent.
        let log: Box<dyn Log> = match functions.logger {
            Some(logger) => Box::new(CallbackLogger {
                logger,
                environment: functions.componentEnvironment,
                name: c_string(if name.is_empty() { "ShellConveyor" } else { name }),
            }),
            None => Box::new(Silent),
        };
        let refuse = |message: String| {
            log.log(Status::Error, LOG_CATEGORIES[2], &format!("fmi2Instantiate: {message}"));
            std::ptr::null_mut()
        };
        if name.is_empty() {
            return refuse("instanceName is NULL or empty".into());
        }
        #[allow(non_upper_case_globals)]
        let interface = match fmu_type {
            fmi2Type_fmi2CoSimulation => Interface::CoSimulation,
            fmi2Type_fmi2ModelExchange => Interface::ModelExchange,
            other => return refuse(format!("fmuType = {other} is neither fmi2ModelExchange nor fmi2CoSimulation")),
        };
        // SAFETY: fmu_guid is NULL or a NUL-terminated string.
        match unsafe { text(fmu_guid) } {
            Some(guid) if guid == GUID => {}
            guid => return refuse(format!("fmuGUID = {guid:?} does not match {GUID}")),
        }
        let instance = Instance::new(name, interface, log, logging_on != 0);
        Box::into_raw(Box::new(Component { tag: INSTANCE_TAG, instance })).cast()
    });
    result.unwrap_or(std::ptr::null_mut())
}

#[no_mangle]
pub unsafe extern "C" fn fmi2FreeInstance(c: fmi2Component) {
    // SAFETY: `component` checks NULL, alignment and the tag.
    if let Some(component) = unsafe { component(c) } {
        component.tag = 0;
        // SAFETY: the pointer came from Box::into_raw in fmi2Instantiate and
        // the cleared tag refuses any later use we can detect.
        let boxed = unsafe { Box::from_raw(c.cast::<Component>()) };
        let _ = catch_unwind(AssertUnwindSafe(move || drop(boxed)));
    }
}

// ---------------------------------------------------------------------------
// Logging, experiment set-up, initialization

#[no_mangle]
pub unsafe extern "C" fn fmi2SetDebugLogging(
    c: fmi2Component,
    logging_on: fmi2Boolean,
    n_categories: usize,
    categories: *const fmi2String,
) -> fmi2Status {
    // SAFETY: see the module's safety contract.
    unsafe {
        with_instance(c, "fmi2SetDebugLogging", |instance| {
            let Some(pointers) = slice(categories, n_categories) else {
                return null_argument(instance, Call::SetDebugLogging, "categories", n_categories);
            };
            let mut names = Vec::with_capacity(pointers.len());
            for &pointer in pointers {
                match text(pointer) {
                    Some(name) => names.push(name),
                    None => return to_fmi(instance.fail(Call::SetDebugLogging, "a category is NULL or not UTF-8")),
                }
            }
            to_fmi(instance.set_debug_logging(logging_on != 0, &names).unwrap_or_else(|status| status))
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetupExperiment(
    c: fmi2Component,
    tolerance_defined: fmi2Boolean,
    tolerance: fmi2Real,
    start_time: fmi2Real,
    stop_time_defined: fmi2Boolean,
    stop_time: fmi2Real,
) -> fmi2Status {
    // SAFETY: see the module's safety contract.
    unsafe {
        with_instance(c, "fmi2SetupExperiment", |instance| {
            status_of(instance.setup_experiment(
                (tolerance_defined != 0).then_some(tolerance),
                start_time,
                (stop_time_defined != 0).then_some(stop_time),
            ))
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2EnterInitializationMode(c: fmi2Component) -> fmi2Status {
    // SAFETY: see the module's safety contract.
    unsafe { with_instance(c, "fmi2EnterInitializationMode", |i| status_of(i.enter_initialization_mode())) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2ExitInitializationMode(c: fmi2Component) -> fmi2Status {
    // SAFETY: see the module's safety contract.
    unsafe { with_instance(c, "fmi2ExitInitializationMode", |i| status_of(i.exit_initialization_mode())) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2Terminate(c: fmi2Component) -> fmi2Status {
    // SAFETY: see the module's safety contract.
    unsafe { with_instance(c, "fmi2Terminate", |i| status_of(i.terminate())) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2Reset(c: fmi2Component) -> fmi2Status {
    // SAFETY: see the module's safety contract.
    unsafe { with_instance(c, "fmi2Reset", |i| status_of(i.reset())) }
}

// ---------------------------------------------------------------------------
// Getters and setters

/// Checks both arrays of a getter or setter and runs `body` on them.
macro_rules! arrays {
    ($instance:ident, $call:expr, $vr:ident, $nvr:ident, $value:ident, $slice:ident, |$vrs:ident, $values:ident| $body:expr) => {{
        let Some($vrs) = slice($vr, $nvr) else {
            return null_argument($instance, $call, "vr", $nvr);
        };
        let Some($values) = $slice($value, $nvr) else {
            return null_argument($instance, $call, "value", $nvr);
        };
        $body
    }};
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetReal(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Real,
) -> fmi2Status {
    // SAFETY: see the module's safety contract; arrays are checked by `arrays!`.
    unsafe {
        with_instance(c, "fmi2GetReal", |instance| {
            arrays!(instance, Call::GetReal, vr, nvr, value, slice_mut, |vrs, values| {
                status_of(instance.get_real(vrs, values))
            })
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetInteger(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Integer,
) -> fmi2Status {
    // SAFETY: see the module's safety contract; arrays are checked by `arrays!`.
    unsafe {
        with_instance(c, "fmi2GetInteger", |instance| {
            arrays!(instance, Call::GetInteger, vr, nvr, value, slice_mut, |vrs, values| {
                status_of(instance.get_integer(vrs, values))
            })
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetBoolean(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    // SAFETY: see the module's safety contract; arrays are checked by `arrays!`.
    unsafe {
        with_instance(c, "fmi2GetBoolean", |instance| {
            arrays!(instance, Call::GetBoolean, vr, nvr, value, slice_mut, |vrs, values| {
                let mut flags = vec![false; vrs.len()];
                let result = instance.get_boolean(vrs, &mut flags);
                for (out, flag) in values.iter_mut().zip(flags) {
                    *out = fmi2Boolean::from(flag);
                }
                status_of(result)
            })
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetString(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2String,
) -> fmi2Status {
    // SAFETY: see the module's safety contract; arrays are checked by `arrays!`.
    unsafe {
        with_instance(c, "fmi2GetString", |instance| {
            arrays!(instance, Call::GetString, vr, nvr, value, slice_mut, |vrs, _values| {
                status_of(instance.string_variables(Call::GetString, vrs))
            })
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetReal(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Real,
) -> fmi2Status {
    // SAFETY: see the module's safety contract; arrays are checked by `arrays!`.
    unsafe {
        with_instance(c, "fmi2SetReal", |instance| {
            arrays!(instance, Call::SetReal, vr, nvr, value, slice, |vrs, values| {
                match instance.set_real(vrs, values) {
                    Ok(status) => to_fmi(status),
                    Err(status) => to_fmi(status),
                }
            })
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetInteger(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Integer,
) -> fmi2Status {
    // SAFETY: see the module's safety contract; arrays are checked by `arrays!`.
    unsafe {
        with_instance(c, "fmi2SetInteger", |instance| {
            arrays!(instance, Call::SetInteger, vr, nvr, value, slice, |vrs, values| {
                status_of(instance.set_integer(vrs, values))
            })
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetBoolean(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Boolean,
) -> fmi2Status {
    // SAFETY: see the module's safety contract; arrays are checked by `arrays!`.
    unsafe {
        with_instance(c, "fmi2SetBoolean", |instance| {
            arrays!(instance, Call::SetBoolean, vr, nvr, value, slice, |vrs, values| {
                let flags: Vec<bool> = values.iter().map(|&v| v != 0).collect();
                status_of(instance.set_boolean(vrs, &flags))
            })
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetString(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2String,
) -> fmi2Status {
    // SAFETY: see the module's safety contract; arrays are checked by `arrays!`.
    unsafe {
        with_instance(c, "fmi2SetString", |instance| {
            arrays!(instance, Call::SetString, vr, nvr, value, slice, |vrs, _values| {
                status_of(instance.string_variables(Call::SetString, vrs))
            })
        })
    }
}

// ---------------------------------------------------------------------------
// FMU states

#[no_mangle]
pub unsafe extern "C" fn fmi2GetFMUstate(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
    // SAFETY: see the module's safety contract; `state` is checked first.
    unsafe {
        with_instance(c, "fmi2GetFMUstate", |instance| {
            if state.is_null() || !state.is_aligned() {
                return null_argument(instance, Call::GetFmuState, "FMUstate", 1);
            }
            match instance.get_state() {
                Ok(value) => {
                    store_snapshot(state, value);
                    fmi2Status_fmi2OK
                }
                Err(status) => to_fmi(status),
            }
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetFMUstate(c: fmi2Component, state: fmi2FMUstate) -> fmi2Status {
    // SAFETY: see the module's safety contract; `snapshot` checks the state.
    unsafe {
        with_instance(c, "fmi2SetFMUstate", |instance| match snapshot(state) {
            Some(saved) => status_of(instance.set_state(&saved.snapshot)),
            None => to_fmi(instance.fail(Call::SetFmuState, "FMUstate is NULL or not a state of this FMU")),
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2FreeFMUstate(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
    // SAFETY: see the module's safety contract; both pointer levels are checked.
    unsafe {
        with_instance(c, "fmi2FreeFMUstate", |instance| {
            if let Err(status) = instance.check_call(Call::FreeFmuState) {
                return to_fmi(status);
            }
            if state.is_null() || !state.is_aligned() {
                return null_argument(instance, Call::FreeFmuState, "FMUstate", 1);
            }
            if (*state).is_null() {
                return fmi2Status_fmi2OK;
            }
            match snapshot(*state) {
                Some(saved) => {
                    saved.tag = 0;
                    // SAFETY: a tagged state came from Box::into_raw here.
                    drop(Box::from_raw((*state).cast::<StateBox>()));
                    *state = std::ptr::null_mut();
                    fmi2Status_fmi2OK
                }
                None => to_fmi(instance.fail(Call::FreeFmuState, "*FMUstate is not a state of this FMU")),
            }
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
    c: fmi2Component,
    state: fmi2FMUstate,
    size: *mut usize,
) -> fmi2Status {
    // SAFETY: see the module's safety contract; pointers are checked first.
    unsafe {
        with_instance(c, "fmi2SerializedFMUstateSize", |instance| {
            if let Err(status) = instance.check_call(Call::SerializedFmuStateSize) {
                return to_fmi(status);
            }
            if size.is_null() || !size.is_aligned() {
                return null_argument(instance, Call::SerializedFmuStateSize, "size", 1);
            }
            let Some(saved) = snapshot(state) else {
                return to_fmi(
                    instance.fail(Call::SerializedFmuStateSize, "FMUstate is NULL or not a state of this FMU"),
                );
            };
            match instance.serialize(&saved.snapshot) {
                Ok(bytes) => {
                    *size = bytes.len();
                    fmi2Status_fmi2OK
                }
                Err(status) => to_fmi(status),
            }
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SerializeFMUstate(
    c: fmi2Component,
    state: fmi2FMUstate,
    serialized: *mut fmi2Byte,
    size: usize,
) -> fmi2Status {
    // SAFETY: see the module's safety contract; the buffer is checked by `slice_mut`.
    unsafe {
        with_instance(c, "fmi2SerializeFMUstate", |instance| {
            if let Err(status) = instance.check_call(Call::SerializeFmuState) {
                return to_fmi(status);
            }
            let Some(saved) = snapshot(state) else {
                return to_fmi(instance.fail(Call::SerializeFmuState, "FMUstate is NULL or not a state of this FMU"));
            };
            let bytes = match instance.serialize(&saved.snapshot) {
                Ok(bytes) => bytes,
                Err(status) => return to_fmi(status),
            };
            if size != bytes.len() {
                return to_fmi(instance.fail(
                    Call::SerializeFmuState,
                    &format!("size = {size}, but fmi2SerializedFMUstateSize gives {}", bytes.len()),
                ));
            }
            let Some(buffer) = slice_mut(serialized.cast::<u8>(), size) else {
                return null_argument(instance, Call::SerializeFmuState, "serializedState", size);
            };
            buffer.copy_from_slice(&bytes);
            fmi2Status_fmi2OK
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
    c: fmi2Component,
    serialized: *const fmi2Byte,
    size: usize,
    state: *mut fmi2FMUstate,
) -> fmi2Status {
    // SAFETY: see the module's safety contract; pointers are checked first.
    unsafe {
        with_instance(c, "fmi2DeSerializeFMUstate", |instance| {
            if let Err(status) = instance.check_call(Call::DeSerializeFmuState) {
                return to_fmi(status);
            }
            if state.is_null() || !state.is_aligned() {
                return null_argument(instance, Call::DeSerializeFmuState, "FMUstate", 1);
            }
            let Some(bytes) = slice(serialized.cast::<u8>(), size) else {
                return null_argument(instance, Call::DeSerializeFmuState, "serializedState", size);
            };
            match instance.deserialize(bytes) {
                Ok(value) => {
                    store_snapshot(state, value);
                    fmi2Status_fmi2OK
                }
                Err(status) => to_fmi(status),
            }
        })
    }
}

// The exports have exactly the signatures of the FMI headers' typedefs.
const _: [(); 0] = {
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
    let _: fmi2GetDirectionalDerivativeTYPE = Some(model_exchange::fmi2GetDirectionalDerivative);
    let _: fmi2EnterEventModeTYPE = Some(model_exchange::fmi2EnterEventMode);
    let _: fmi2NewDiscreteStatesTYPE = Some(model_exchange::fmi2NewDiscreteStates);
    let _: fmi2EnterContinuousTimeModeTYPE = Some(model_exchange::fmi2EnterContinuousTimeMode);
    let _: fmi2CompletedIntegratorStepTYPE = Some(model_exchange::fmi2CompletedIntegratorStep);
    let _: fmi2SetTimeTYPE = Some(model_exchange::fmi2SetTime);
    let _: fmi2SetContinuousStatesTYPE = Some(model_exchange::fmi2SetContinuousStates);
    let _: fmi2GetDerivativesTYPE = Some(model_exchange::fmi2GetDerivatives);
    let _: fmi2GetEventIndicatorsTYPE = Some(model_exchange::fmi2GetEventIndicators);
    let _: fmi2GetContinuousStatesTYPE = Some(model_exchange::fmi2GetContinuousStates);
    let _: fmi2GetNominalsOfContinuousStatesTYPE = Some(model_exchange::fmi2GetNominalsOfContinuousStates);
    let _: fmi2SetRealInputDerivativesTYPE = Some(co_simulation::fmi2SetRealInputDerivatives);
    let _: fmi2GetRealOutputDerivativesTYPE = Some(co_simulation::fmi2GetRealOutputDerivatives);
    let _: fmi2DoStepTYPE = Some(co_simulation::fmi2DoStep);
    let _: fmi2CancelStepTYPE = Some(co_simulation::fmi2CancelStep);
    let _: fmi2GetStatusTYPE = Some(co_simulation::fmi2GetStatus);
    let _: fmi2GetRealStatusTYPE = Some(co_simulation::fmi2GetRealStatus);
    let _: fmi2GetIntegerStatusTYPE = Some(co_simulation::fmi2GetIntegerStatus);
    let _: fmi2GetBooleanStatusTYPE = Some(co_simulation::fmi2GetBooleanStatus);
    let _: fmi2GetStringStatusTYPE = Some(co_simulation::fmi2GetStringStatus);
    []
};

/// Test builds only (feature `panic-probe`): panics inside the panic
/// boundary, so that a host can check on each platform that the panic is
/// caught (`fmi2Fatal`) and never unwinds into it.
#[cfg(feature = "panic-probe")]
#[no_mangle]
pub unsafe extern "C" fn shellConveyorTestPanic(c: fmi2Component) -> fmi2Status {
    // SAFETY: `with_instance` checks the pointer before it touches it.
    unsafe { with_instance(c, "shellConveyorTestPanic", |_| panic!("deliberate panic of the test build")) }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::ffi::CString;

    fn instance() -> fmi2Component {
        let callbacks = fmi2CallbackFunctions {
            logger: Some(fmi_sys::fmi2::logger::callback_logger_handler),
            allocateMemory: None,
            freeMemory: None,
            stepFinished: None,
            componentEnvironment: std::ptr::null_mut(),
        };
        let guid = CString::new(GUID).unwrap();
        // SAFETY: valid strings and callbacks for the call.
        unsafe {
            fmi2Instantiate(
                c"panics".as_ptr(),
                fmi2Type_fmi2CoSimulation,
                guid.as_ptr(),
                std::ptr::null(),
                &callbacks,
                0,
                0,
            )
        }
    }

    #[test]
    fn a_panic_inside_a_call_answers_fatal_and_the_instance_stays_fatal() {
        let c = instance();
        assert!(!c.is_null());
        // SAFETY: a live instance from fmi2Instantiate, freed at the end.
        unsafe {
            let status = with_instance(c, "fmi2Test", |_| panic!("deliberate"));
            assert_eq!(status, fmi2Status_fmi2Fatal);
            assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), fmi2Status_fmi2Error);
            assert_eq!(fmi2Reset(c), fmi2Status_fmi2Error);
            fmi2FreeInstance(c);
        }
    }
}
