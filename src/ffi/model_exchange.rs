//! The Model Exchange exports of FMI 2.0, and `fmi2GetDirectionalDerivative`
//! (Model Exchange instances only). Same rules as the parent module: check
//! every pointer and length, run the body under the panic boundary, hand over
//! to the safe instance.

use fmi_sys::fmi2::*;

use super::{null_argument, slice, slice_mut, status_of, to_fmi, with_instance};
use crate::instance::Call;

fn boolean(flag: bool) -> fmi2Boolean {
    fmi2Boolean::from(flag)
}

#[no_mangle]
pub unsafe extern "C" fn fmi2EnterEventMode(c: fmi2Component) -> fmi2Status {
    // SAFETY: see the parent module's safety contract; no pointer but `c`.
    unsafe { with_instance(c, "fmi2EnterEventMode", |i| status_of(i.enter_event_mode())) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2EnterContinuousTimeMode(c: fmi2Component) -> fmi2Status {
    // SAFETY: see the parent module's safety contract; no pointer but `c`.
    unsafe { with_instance(c, "fmi2EnterContinuousTimeMode", |i| status_of(i.enter_continuous_time_mode())) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2NewDiscreteStates(c: fmi2Component, event_info: *mut fmi2EventInfo) -> fmi2Status {
    // SAFETY: see the parent module's safety contract; `event_info` is
    // checked for NULL and alignment before it is written.
    unsafe {
        with_instance(c, "fmi2NewDiscreteStates", |instance| {
            if event_info.is_null() || !event_info.is_aligned() {
                return null_argument(instance, Call::NewDiscreteStates, "fmi2EventInfo", 1);
            }
            match instance.new_discrete_states() {
                Ok(info) => {
                    *event_info = fmi2EventInfo {
                        newDiscreteStatesNeeded: boolean(info.new_discrete_states_needed),
                        terminateSimulation: boolean(info.terminate_simulation),
                        nominalsOfContinuousStatesChanged: boolean(info.nominals_of_continuous_states_changed),
                        valuesOfContinuousStatesChanged: boolean(info.values_of_continuous_states_changed),
                        nextEventTimeDefined: boolean(info.next_event_time.is_some()),
                        nextEventTime: info.next_event_time.unwrap_or(0.0),
                    };
                    fmi2Status_fmi2OK
                }
                Err(status) => to_fmi(status),
            }
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2CompletedIntegratorStep(
    c: fmi2Component,
    _no_set_fmu_state_prior_to_current_point: fmi2Boolean,
    enter_event_mode: *mut fmi2Boolean,
    terminate_simulation: *mut fmi2Boolean,
) -> fmi2Status {
    // SAFETY: see the parent module's safety contract; both flags are checked
    // for NULL and alignment before they are written.
    unsafe {
        with_instance(c, "fmi2CompletedIntegratorStep", |instance| {
            for (pointer, name) in [(enter_event_mode, "enterEventMode"), (terminate_simulation, "terminateSimulation")]
            {
                if pointer.is_null() || !pointer.is_aligned() {
                    return null_argument(instance, Call::CompletedIntegratorStep, name, 1);
                }
            }
            match instance.completed_integrator_step() {
                Ok((event, terminate)) => {
                    *enter_event_mode = boolean(event);
                    *terminate_simulation = boolean(terminate);
                    fmi2Status_fmi2OK
                }
                Err(status) => to_fmi(status),
            }
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetTime(c: fmi2Component, time: fmi2Real) -> fmi2Status {
    // SAFETY: see the parent module's safety contract; no pointer but `c`.
    unsafe { with_instance(c, "fmi2SetTime", |i| status_of(i.set_time(time))) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetContinuousStates(c: fmi2Component, x: *const fmi2Real, nx: usize) -> fmi2Status {
    // SAFETY: see the parent module's safety contract; `x` is checked by `slice`.
    unsafe {
        with_instance(c, "fmi2SetContinuousStates", |instance| {
            let Some(x) = slice(x, nx) else {
                return null_argument(instance, Call::SetContinuousStates, "x", nx);
            };
            status_of(instance.set_continuous_states(x))
        })
    }
}

/// The four getters of a vector of the model: same checks, same shape.
macro_rules! vector_getter {
    ($export:ident, $call:expr, $method:ident, $argument:literal) => {
        #[no_mangle]
        pub unsafe extern "C" fn $export(c: fmi2Component, values: *mut fmi2Real, n: usize) -> fmi2Status {
            // SAFETY: see the parent module's safety contract; the array is
            // checked by `slice_mut`.
            unsafe {
                with_instance(c, stringify!($export), |instance| {
                    let Some(values) = slice_mut(values, n) else {
                        return null_argument(instance, $call, $argument, n);
                    };
                    status_of(instance.$method(values))
                })
            }
        }
    };
}

vector_getter!(fmi2GetDerivatives, Call::GetDerivatives, get_derivatives, "derivatives");
vector_getter!(fmi2GetEventIndicators, Call::GetEventIndicators, get_event_indicators, "eventIndicators");
vector_getter!(fmi2GetContinuousStates, Call::GetContinuousStates, get_continuous_states, "x");
vector_getter!(
    fmi2GetNominalsOfContinuousStates,
    Call::GetNominalsOfContinuousStates,
    get_nominals_of_continuous_states,
    "x_nominal"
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
    // SAFETY: see the parent module's safety contract; every array is checked
    // by `slice` or `slice_mut` before use.
    unsafe {
        with_instance(c, "fmi2GetDirectionalDerivative", |instance| {
            let call = Call::GetDirectionalDerivative;
            let Some(unknowns) = slice(unknown, n_unknown) else {
                return null_argument(instance, call, "vUnknown_ref", n_unknown);
            };
            let Some(knowns) = slice(known, n_known) else {
                return null_argument(instance, call, "vKnown_ref", n_known);
            };
            let Some(dv_known) = slice(dv_known, n_known) else {
                return null_argument(instance, call, "dvKnown", n_known);
            };
            let Some(dv_unknown) = slice_mut(dv_unknown, n_unknown) else {
                return null_argument(instance, call, "dvUnknown", n_unknown);
            };
            status_of(instance.directional_derivative(unknowns, knowns, dv_known, dv_unknown))
        })
    }
}
