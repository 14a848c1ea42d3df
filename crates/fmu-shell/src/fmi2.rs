//! The C border of FMI 2.0 Co-Simulation for any [`Model`]: one generic
//! function per `fmi2*` export, which checks its pointers and lengths, runs
//! the body under `catch_unwind` (a panic answers `fmi2Fatal`) and hands
//! over to the safe [`CoSimulation`]. [`export_fmi2_co_simulation!`] emits
//! the `extern "C"` symbols of one model crate, each calling one of these.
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
use std::panic::catch_unwind;

use fmi_sys::fmi2::*;

use crate::border::{
    c_string, slice, slice_mut, status_of, tagged, text, to_fmi, with_handle, CallbackLogger, Handle, Silent,
};
use crate::co_simulation::{CoSimulation, Saved, StatusKind};
use crate::model::{Category, Model};
use crate::{Call, Log, Status};

/// Marks live instances and states of the shell, so that a stale or foreign
/// pointer is answered with an error rather than used.
const INSTANCE_TAG: u64 = 0x464d_5553_4845_4c49; // "FMUSHELI"
const STATE_TAG: u64 = 0x464d_5553_4845_4c53; // "FMUSHELS"

#[repr(C)]
struct Component<M> {
    tag: u64,
    instance: CoSimulation<M>,
}

#[repr(C)]
struct StateBox<M> {
    tag: u64,
    saved: Saved<M>,
}

impl<M: Model> Handle for Component<M> {
    const TAG: u64 = INSTANCE_TAG;
    fn fatal(&mut self, function: &str, message: &str) {
        self.instance.fatal(function, message);
    }
}

/// Runs `body` on the instance behind `c`; a panic becomes `fmi2Fatal`.
unsafe fn with<M: Model>(
    c: fmi2Component,
    call: Call,
    body: impl FnOnce(&mut CoSimulation<M>) -> fmi2Status,
) -> fmi2Status {
    let answers = [fmi2Status_fmi2Error, fmi2Status_fmi2Fatal];
    // SAFETY: `with_handle` checks NULL, alignment and the tag before any reference.
    unsafe { with_handle::<Component<M>, _>(c, call.name(), answers, |component| body(&mut component.instance)) }
}

fn null_argument<M: Model>(instance: &mut CoSimulation<M>, call: Call, argument: &str, n: usize) -> fmi2Status {
    to_fmi(instance.fail(call.name(), &format!("{argument} is NULL (or misaligned) while its length is {n}")))
}

/// A getter and a setter of [`CoSimulation`] for one type.
pub type Getter<M, T> = fn(&mut CoSimulation<M>, &[u32], &mut [T]) -> crate::CallResult<()>;
pub type Setter<M, T> = fn(&mut CoSimulation<M>, &[u32], &[T]) -> crate::CallResult<()>;

pub fn get_types_platform() -> *const c_char {
    c"default".as_ptr()
}

pub fn get_version() -> *const c_char {
    c"2.0".as_ptr()
}

pub unsafe fn instantiate<M: Model>(
    instance_name: fmi2String,
    fmu_type: fmi2Type,
    fmu_guid: fmi2String,
    functions: *const fmi2CallbackFunctions,
    logging_on: fmi2Boolean,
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
        let log: Box<dyn Log> = match functions.logger {
            Some(logger) => Box::new(CallbackLogger {
                logger,
                environment: functions.componentEnvironment,
                name: c_string(if name.is_empty() { M::MODEL_IDENTIFIER } else { name }),
            }),
            None => Box::new(Silent),
        };
        let refuse = |message: String| {
            log.log(Status::Error, M::LOG_CATEGORIES[Category::Error as usize], &format!("fmi2Instantiate: {message}"));
            std::ptr::null_mut()
        };
        if name.is_empty() {
            return refuse("instanceName is NULL or empty".into());
        }
        if fmu_type != fmi2Type_fmi2CoSimulation {
            return refuse(format!("fmuType = {fmu_type}: this FMU has Co-Simulation only"));
        }
        // SAFETY: NULL or a NUL-terminated string.
        match unsafe { text(fmu_guid) } {
            Some(guid) if guid == M::GUID => {}
            other => return refuse(format!("GUID {other:?} is not this FMU's {}", M::GUID)),
        }
        let instance = CoSimulation::<M>::new(name, log, logging_on != 0);
        Box::into_raw(Box::new(Component { tag: INSTANCE_TAG, instance })).cast()
    });
    result.unwrap_or(std::ptr::null_mut())
}

pub unsafe fn free_instance<M: Model>(c: fmi2Component) {
    let _ = catch_unwind(|| {
        // SAFETY: `tagged` checks NULL, alignment and the tag.
        if unsafe { tagged::<Component<M>>(c, INSTANCE_TAG) }.is_some() {
            // SAFETY: a live component of ours, leaked by `instantiate`;
            // the tag is cleared first so that a second free is refused.
            unsafe {
                (*c.cast::<Component<M>>()).tag = 0;
                drop(Box::from_raw(c.cast::<Component<M>>()));
            }
        }
    });
}

pub unsafe fn set_debug_logging<M: Model>(
    c: fmi2Component,
    on: fmi2Boolean,
    n: usize,
    categories: *const fmi2String,
) -> fmi2Status {
    let call = Call::SetDebugLogging;
    // SAFETY: checks its pointer first.
    unsafe {
        with::<M>(c, call, |i| {
            let Some(pointers) = slice(categories, n) else { return null_argument(i, call, "categories", n) };
            let mut names = Vec::with_capacity(n);
            for &p in pointers {
                // SAFETY: NULL or a NUL-terminated string, by the contract.
                match text(p) {
                    Some(name) => names.push(name),
                    None => return to_fmi(i.fail(call.name(), "a category is NULL or not UTF-8")),
                }
            }
            to_fmi(i.set_debug_logging(on != 0, &names).unwrap_or_else(|status| status))
        })
    }
}

pub unsafe fn setup_experiment<M: Model>(
    c: fmi2Component,
    _tolerance_defined: fmi2Boolean,
    _tolerance: fmi2Real,
    start: fmi2Real,
    stop_defined: fmi2Boolean,
    stop: fmi2Real,
) -> fmi2Status {
    // SAFETY: `with` checks the component.
    unsafe {
        with::<M>(c, Call::SetupExperiment, |i| {
            status_of(i.setup_experiment(start, (stop_defined != 0).then_some(stop)))
        })
    }
}

/// The calls without arguments.
pub unsafe fn simple<M: Model>(c: fmi2Component, call: Call) -> fmi2Status {
    // SAFETY: `with` checks the component.
    unsafe {
        with::<M>(c, call, |i| {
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

pub unsafe fn get<M: Model, T: Copy>(
    c: fmi2Component,
    call: Call,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *mut T,
    read: Getter<M, T>,
) -> fmi2Status {
    // SAFETY: the slices are checked before use.
    unsafe {
        with::<M>(c, call, |i| {
            let Some(vrs) = slice(vr, n) else { return null_argument(i, call, "vr", n) };
            let Some(values) = slice_mut(value, n) else { return null_argument(i, call, "value", n) };
            status_of(read(i, vrs, values))
        })
    }
}

pub unsafe fn set<M: Model, T: Copy>(
    c: fmi2Component,
    call: Call,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *const T,
    write: Setter<M, T>,
) -> fmi2Status {
    // SAFETY: the slices are checked before use.
    unsafe {
        with::<M>(c, call, |i| {
            let Some(vrs) = slice(vr, n) else { return null_argument(i, call, "vr", n) };
            let Some(values) = slice(value, n) else { return null_argument(i, call, "value", n) };
            status_of(write(i, vrs, values))
        })
    }
}

pub unsafe fn get_boolean<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    // SAFETY: as `get`.
    unsafe {
        get::<M, fmi2Boolean>(c, Call::GetBoolean, vr, n, value, |i, vrs, out| {
            let mut flag = [false];
            for (&vr, o) in vrs.iter().zip(out) {
                i.get_boolean(&[vr], &mut flag)?;
                *o = fmi2Boolean::from(flag[0]);
            }
            Ok(())
        })
    }
}

pub unsafe fn set_boolean<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *const fmi2Boolean,
) -> fmi2Status {
    // SAFETY: as `set`.
    unsafe {
        set::<M, fmi2Boolean>(c, Call::SetBoolean, vr, n, value, |i, vrs, values| {
            for (&vr, &v) in vrs.iter().zip(values) {
                i.set_boolean(&[vr], &[v != 0])?;
            }
            Ok(())
        })
    }
}

/// String getters and setters: the shell's models have no String variables.
pub unsafe fn strings<M: Model>(c: fmi2Component, call: Call, vr: *const fmi2ValueReference, n: usize) -> fmi2Status {
    // SAFETY: the slice is checked before use.
    unsafe {
        with::<M>(c, call, |i| {
            let Some(vrs) = slice(vr, n) else { return null_argument(i, call, "vr", n) };
            status_of(i.no_variables_of_type(call, vrs))
        })
    }
}

pub unsafe fn do_step<M: Model>(c: fmi2Component, t: fmi2Real, h: fmi2Real, _no_prior: fmi2Boolean) -> fmi2Status {
    // SAFETY: `with` checks the component.
    unsafe { with::<M>(c, Call::DoStep, |i| status_of(i.do_step(t, h))) }
}

pub unsafe fn get_status<M: Model, T: Copy>(
    c: fmi2Component,
    kind: fmi2StatusKind,
    value: *mut T,
    fill: fn(f64, bool) -> T,
) -> fmi2Status {
    let call = Call::GetStatus;
    // SAFETY: the output pointer is checked before use.
    unsafe {
        with::<M>(c, call, |i| {
            let Some(out) = slice_mut(value, 1) else { return null_argument(i, call, "value", 1) };
            let kind = match kind {
                fmi2StatusKind_fmi2DoStepStatus => StatusKind::DoStepStatus,
                fmi2StatusKind_fmi2PendingStatus => StatusKind::PendingStatus,
                fmi2StatusKind_fmi2LastSuccessfulTime => StatusKind::LastSuccessfulTime,
                fmi2StatusKind_fmi2Terminated => StatusKind::Terminated,
                _ => return to_fmi(i.fail("fmi2Get*Status", &format!("unknown status kind {kind}"))),
            };
            match i.status(kind) {
                Ok((time, terminated)) => {
                    out[0] = fill(time, terminated);
                    fmi2Status_fmi2OK
                }
                Err(status) => to_fmi(status),
            }
        })
    }
}

/// `fmi2GetStringStatus`: the only kind it could give is the pending
/// status, and no step is ever pending.
pub unsafe fn string_status<M: Model>(c: fmi2Component) -> fmi2Status {
    // SAFETY: `with` checks the component; the value is never written.
    unsafe { with::<M>(c, Call::GetStatus, |i| status_of(i.status(StatusKind::PendingStatus))) }
}

/// Stores a saved state in the importer's slot, reusing the box there.
unsafe fn store<M: Model>(slot: &mut fmi2FMUstate, saved: Saved<M>) {
    // SAFETY: a non-NULL content must be a state this library returned
    // (FMI 2.0 §2.1.8); `tagged` refuses what it can detect.
    match unsafe { tagged::<StateBox<M>>(*slot, STATE_TAG) } {
        Some(existing) => existing.saved = saved,
        None => *slot = Box::into_raw(Box::new(StateBox { tag: STATE_TAG, saved })).cast(),
    }
}

pub unsafe fn get_fmu_state<M: Model>(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
    let call = Call::GetFmuState;
    // SAFETY: the slot is checked before use.
    unsafe {
        with::<M>(c, call, |i| {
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

/// Runs `body` with the saved state behind `state`, or fails the call.
unsafe fn with_state<M: Model>(
    c: fmi2Component,
    call: Call,
    state: fmi2FMUstate,
    body: impl FnOnce(&mut CoSimulation<M>, &Saved<M>) -> fmi2Status,
) -> fmi2Status {
    // SAFETY: `with` checks the component, `tagged` the state.
    unsafe {
        with::<M>(c, call, |i| match tagged::<StateBox<M>>(state, STATE_TAG) {
            Some(saved) => body(i, &saved.saved),
            None => to_fmi(i.fail(call.name(), "FMUstate is NULL or not a state of this FMU")),
        })
    }
}

pub unsafe fn set_fmu_state<M: Model>(c: fmi2Component, state: fmi2FMUstate) -> fmi2Status {
    // SAFETY: as `with_state`.
    unsafe { with_state::<M>(c, Call::SetFmuState, state, |i, saved| status_of(i.set_state(saved))) }
}

pub unsafe fn free_fmu_state<M: Model>(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
    let call = Call::FreeFmuState;
    // SAFETY: the slot is checked before use; its content is ours or NULL.
    unsafe {
        with::<M>(c, call, |i| {
            let Some(slot) = slice_mut(state, 1) else { return null_argument(i, call, "FMUstate", 1) };
            if let Err(status) = i.check(call) {
                return to_fmi(status);
            }
            if slot[0].is_null() {
                return fmi2Status_fmi2OK;
            }
            if tagged::<StateBox<M>>(slot[0], STATE_TAG).is_none() {
                return to_fmi(i.fail(call.name(), "FMUstate is not a state of this FMU"));
            }
            let boxed = slot[0].cast::<StateBox<M>>();
            (*boxed).tag = 0;
            drop(Box::from_raw(boxed));
            slot[0] = std::ptr::null_mut();
            fmi2Status_fmi2OK
        })
    }
}

pub unsafe fn serialized_size<M: Model>(c: fmi2Component, state: fmi2FMUstate, size: *mut usize) -> fmi2Status {
    let call = Call::SerializedFmuStateSize;
    // SAFETY: as `with_state`; the output pointer is checked before use.
    unsafe {
        with_state::<M>(c, call, state, |i, saved| {
            let Some(out) = slice_mut(size, 1) else { return null_argument(i, call, "size", 1) };
            match i.serialize(call, saved) {
                Ok(bytes) => {
                    out[0] = bytes.len();
                    fmi2Status_fmi2OK
                }
                Err(status) => to_fmi(status),
            }
        })
    }
}

pub unsafe fn serialize<M: Model>(
    c: fmi2Component,
    state: fmi2FMUstate,
    bytes: *mut fmi2Byte,
    size: usize,
) -> fmi2Status {
    let call = Call::SerializeFmuState;
    // SAFETY: as `with_state`; the buffer is checked before use.
    unsafe {
        with_state::<M>(c, call, state, |i, saved| {
            let Some(out) = slice_mut(bytes.cast::<u8>(), size) else {
                return null_argument(i, call, "serializedState", size);
            };
            match i.serialize(call, saved) {
                Ok(data) if data.len() == size => {
                    out.copy_from_slice(&data);
                    fmi2Status_fmi2OK
                }
                Ok(data) => {
                    to_fmi(i.fail(call.name(), &format!("size = {size}, but the state takes {} bytes", data.len())))
                }
                Err(status) => to_fmi(status),
            }
        })
    }
}

pub unsafe fn deserialize<M: Model>(
    c: fmi2Component,
    bytes: *const fmi2Byte,
    size: usize,
    state: *mut fmi2FMUstate,
) -> fmi2Status {
    let call = Call::DeSerializeFmuState;
    // SAFETY: the buffer and the slot are checked before use.
    unsafe {
        with::<M>(c, call, |i| {
            let Some(data) = slice(bytes.cast::<u8>(), size) else {
                return null_argument(i, call, "serializedState", size);
            };
            let Some(slot) = slice_mut(state, 1) else { return null_argument(i, call, "FMUstate", 1) };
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

pub unsafe fn unsupported<M: Model>(c: fmi2Component, call: Call) -> fmi2Status {
    // SAFETY: `with` checks the component.
    unsafe { with::<M>(c, call, |i| to_fmi(i.unsupported(call))) }
}

/// Emits every `fmi2*` export of FMI 2.0 Co-Simulation for one model type;
/// invoke it once in the model crate's export module.
#[macro_export]
macro_rules! export_fmi2_co_simulation {
    ($model:ty) => {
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
            unsafe { shell::instantiate::<$model>(name, fmu_type, guid, functions, logging_on) }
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
            unsafe { shell::get::<$model, f64>(c, Call::GetReal, vr, n, value, $crate::CoSimulation::get_real) }
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi2GetInteger(
            c: fmi2Component,
            vr: *const fmi2ValueReference,
            n: usize,
            value: *mut fmi2Integer,
        ) -> fmi2Status {
            // SAFETY: the shell checks every pointer.
            unsafe { shell::get::<$model, i32>(c, Call::GetInteger, vr, n, value, $crate::CoSimulation::get_integer) }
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
            _value: *mut fmi2String,
        ) -> fmi2Status {
            // SAFETY: the shell checks every pointer.
            unsafe { shell::strings::<$model>(c, Call::GetString, vr, n) }
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi2SetReal(
            c: fmi2Component,
            vr: *const fmi2ValueReference,
            n: usize,
            value: *const fmi2Real,
        ) -> fmi2Status {
            // SAFETY: the shell checks every pointer.
            unsafe { shell::set::<$model, f64>(c, Call::SetReal, vr, n, value, $crate::CoSimulation::set_real) }
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi2SetInteger(
            c: fmi2Component,
            vr: *const fmi2ValueReference,
            n: usize,
            value: *const fmi2Integer,
        ) -> fmi2Status {
            // SAFETY: the shell checks every pointer.
            unsafe { shell::set::<$model, i32>(c, Call::SetInteger, vr, n, value, $crate::CoSimulation::set_integer) }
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
            _value: *const fmi2String,
        ) -> fmi2Status {
            // SAFETY: the shell checks every pointer.
            unsafe { shell::strings::<$model>(c, Call::SetString, vr, n) }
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
            _vr: *const fmi2ValueReference,
            _n: usize,
            _order: *const fmi2Integer,
            _value: *mut fmi2Real,
        ) -> fmi2Status {
            // SAFETY: the shell checks the component.
            unsafe { shell::unsupported::<$model>(c, Call::GetRealOutputDerivatives) }
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi2DoStep(
            c: fmi2Component,
            t: fmi2Real,
            h: fmi2Real,
            no_prior: fmi2Boolean,
        ) -> fmi2Status {
            // SAFETY: the shell checks the component.
            unsafe { shell::do_step::<$model>(c, t, h, no_prior) }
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
            unsafe { shell::get_status::<$model, fmi2Status>(c, kind, value, |_, _| fmi2Status_fmi2OK) }
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi2GetRealStatus(
            c: fmi2Component,
            kind: fmi2StatusKind,
            value: *mut fmi2Real,
        ) -> fmi2Status {
            // SAFETY: the shell checks every pointer.
            unsafe { shell::get_status::<$model, f64>(c, kind, value, |time, _| time) }
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi2GetIntegerStatus(
            c: fmi2Component,
            kind: fmi2StatusKind,
            value: *mut fmi2Integer,
        ) -> fmi2Status {
            // SAFETY: the shell checks every pointer.
            unsafe { shell::get_status::<$model, i32>(c, kind, value, |_, _| 0) }
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi2GetBooleanStatus(
            c: fmi2Component,
            kind: fmi2StatusKind,
            value: *mut fmi2Boolean,
        ) -> fmi2Status {
            // SAFETY: the shell checks every pointer.
            unsafe {
                shell::get_status::<$model, fmi2Boolean>(c, kind, value, |_, terminated| fmi2Boolean::from(terminated))
            }
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi2GetStringStatus(
            c: fmi2Component,
            _kind: fmi2StatusKind,
            _value: *mut fmi2String,
        ) -> fmi2Status {
            // SAFETY: the shell checks the component.
            unsafe { shell::string_status::<$model>(c) }
        }
    };
}
