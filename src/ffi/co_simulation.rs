//! The Co-Simulation exports of FMI 2.0: the step, the status queries and
//! the input and output derivatives. Same rules as the parent module: check
//! every pointer and length, run the body under the panic boundary, hand over
//! to the safe instance.

use fmi_sys::fmi2::*;

use super::{null_argument, slice, slice_mut, status_of, to_fmi, with_instance};
use crate::instance::{Call, CallResult, Instance};

// ---------------------------------------------------------------------------
// Output derivatives of co-simulation (order 1)

#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    order: *const fmi2Integer,
    value: *mut fmi2Real,
) -> fmi2Status {
    // SAFETY: see the parent module's safety contract; every array is checked by
    // `slice` or `slice_mut` before use.
    unsafe {
        with_instance(c, "fmi2GetRealOutputDerivatives", |instance| {
            let call = Call::GetRealOutputDerivatives;
            let Some(vrs) = slice(vr, nvr) else { return null_argument(instance, call, "vr", nvr) };
            let Some(orders) = slice(order, nvr) else { return null_argument(instance, call, "order", nvr) };
            let Some(values) = slice_mut(value, nvr) else { return null_argument(instance, call, "value", nvr) };
            status_of(instance.output_derivatives(vrs, orders, values))
        })
    }
}

// ---------------------------------------------------------------------------
// Not supported: present, and answering fmi2Error with a reason

#[no_mangle]
pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
    c: fmi2Component,
    _vr: *const fmi2ValueReference,
    _nvr: usize,
    _order: *const fmi2Integer,
    _value: *const fmi2Real,
) -> fmi2Status {
    // SAFETY: see the parent module's safety contract; no array is touched.
    unsafe { with_instance(c, "fmi2SetRealInputDerivatives", |i| to_fmi(i.unsupported(Call::SetRealInputDerivatives))) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2CancelStep(c: fmi2Component) -> fmi2Status {
    // SAFETY: see the parent module's safety contract.
    unsafe { with_instance(c, "fmi2CancelStep", |i| to_fmi(i.unsupported(Call::CancelStep))) }
}

// ---------------------------------------------------------------------------
// Stepping and its status

#[no_mangle]
pub unsafe extern "C" fn fmi2DoStep(
    c: fmi2Component,
    current_communication_point: fmi2Real,
    communication_step_size: fmi2Real,
    _no_set_fmu_state_prior_to_current_point: fmi2Boolean,
) -> fmi2Status {
    // SAFETY: see the parent module's safety contract.
    unsafe {
        with_instance(c, "fmi2DoStep", |instance| {
            status_of(instance.do_step(current_communication_point, communication_step_size, false))
        })
    }
}

unsafe fn status_query<T>(
    c: fmi2Component,
    name: &str,
    value: *mut T,
    body: impl FnOnce(&mut Instance) -> CallResult<T>,
) -> fmi2Status {
    // SAFETY: see the parent module's safety contract; `value` is checked first.
    unsafe {
        with_instance(c, name, |instance| {
            if value.is_null() || !value.is_aligned() {
                return null_argument(instance, Call::GetStatus, "value", 1);
            }
            match body(instance) {
                Ok(v) => {
                    *value = v;
                    fmi2Status_fmi2OK
                }
                Err(status) => to_fmi(status),
            }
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

#[no_mangle]
pub unsafe extern "C" fn fmi2GetStatus(c: fmi2Component, kind: fmi2StatusKind, value: *mut fmi2Status) -> fmi2Status {
    // SAFETY: see the parent module's safety contract.
    unsafe {
        status_query(c, "fmi2GetStatus", value, |i| Err(i.status_not_available("fmi2GetStatus", &kind_name(kind))))
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealStatus(c: fmi2Component, kind: fmi2StatusKind, value: *mut fmi2Real) -> fmi2Status {
    // SAFETY: see the parent module's safety contract.
    unsafe {
        status_query(c, "fmi2GetRealStatus", value, |i| {
            if kind == fmi2StatusKind_fmi2LastSuccessfulTime {
                i.last_successful_time()
            } else {
                Err(i.status_not_available("fmi2GetRealStatus", &kind_name(kind)))
            }
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetIntegerStatus(
    c: fmi2Component,
    kind: fmi2StatusKind,
    value: *mut fmi2Integer,
) -> fmi2Status {
    // SAFETY: see the parent module's safety contract.
    unsafe {
        status_query(c, "fmi2GetIntegerStatus", value, |i| {
            Err(i.status_not_available("fmi2GetIntegerStatus", &kind_name(kind)))
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetBooleanStatus(
    c: fmi2Component,
    kind: fmi2StatusKind,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    // SAFETY: see the parent module's safety contract.
    unsafe {
        status_query(c, "fmi2GetBooleanStatus", value, |i| {
            if kind == fmi2StatusKind_fmi2Terminated {
                i.terminated().map(fmi2Boolean::from)
            } else {
                Err(i.status_not_available("fmi2GetBooleanStatus", &kind_name(kind)))
            }
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetStringStatus(
    c: fmi2Component,
    kind: fmi2StatusKind,
    value: *mut fmi2String,
) -> fmi2Status {
    // SAFETY: see the parent module's safety contract.
    unsafe {
        status_query(c, "fmi2GetStringStatus", value, |i| {
            Err(i.status_not_available("fmi2GetStringStatus", &kind_name(kind)))
        })
    }
}
