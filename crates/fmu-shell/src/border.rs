//! The parts of the C border of FMI 2.0 that know no model: the importer's
//! logger, status conversion, the panic message, and the checked borrowing
//! of the importer's arrays and strings. The model crates' export modules
//! use these; this is the shell's only module with `unsafe`.
#![allow(unsafe_code)]
// Names of constants follow the FMI headers.
#![allow(non_upper_case_globals)]

use std::ffi::{c_void, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};

use fmi_sys::fmi2::*;

use crate::{CallResult, Log, Status};

/// Logs through the importer's callback.
#[derive(Debug)]
pub struct CallbackLogger {
    pub logger: unsafe extern "C" fn(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...),
    pub environment: fmi2ComponentEnvironment,
    pub name: CString,
}

pub fn c_string(text: &str) -> CString {
    CString::new(text.replace('\0', "\u{FFFD}")).expect("NUL bytes were replaced")
}

impl Log for CallbackLogger {
    fn log(&self, status: Status, category: &str, message: &str) {
        let category = c_string(category);
        // The text itself is the format, '%' doubled: loggers that never
        // read varargs (plain ctypes callbacks, some tools) still show it.
        let format = c_string(&message.replace('%', "%%"));
        // SAFETY: the importer gave a logger that stays valid for the
        // instance's lifetime; all strings are NUL-terminated and outlive the
        // call; the format has no conversion left ('%' is doubled), so the
        // logger reads no vararg.
        unsafe {
            (self.logger)(self.environment, self.name.as_ptr(), to_fmi(status), category.as_ptr(), format.as_ptr())
        }
    }
}

/// Where messages go when the importer gave no logger: nowhere.
#[derive(Debug)]
pub struct Silent;

impl Log for Silent {
    fn log(&self, _status: Status, _category: &str, _message: &str) {}
}

pub fn to_fmi(status: Status) -> fmi2Status {
    match status {
        Status::Ok => fmi2Status_fmi2OK,
        Status::Warning => fmi2Status_fmi2Warning,
        Status::Discard => fmi2Status_fmi2Discard,
        Status::Error => fmi2Status_fmi2Error,
        Status::Fatal => fmi2Status_fmi2Fatal,
    }
}

pub fn status_of<T>(result: CallResult<T>) -> fmi2Status {
    match result {
        Ok(_) => fmi2Status_fmi2OK,
        Err(status) => to_fmi(status),
    }
}

pub fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "a panic without message".into())
}

/// Borrows `n` elements at `pointer`; `None` if it is NULL while n > 0 or the
/// length is impossible.
///
/// # Safety
///
/// A non-NULL `pointer` points to `n` valid elements that nobody changes
/// during the borrow.
pub unsafe fn slice<'a, T>(pointer: *const T, n: usize) -> Option<&'a [T]> {
    if n == 0 {
        return Some(&[]);
    }
    if pointer.is_null() || !pointer.is_aligned() || n.checked_mul(size_of::<T>())? > isize::MAX as usize {
        return None;
    }
    // SAFETY: non-NULL, aligned, size within isize::MAX; the importer
    // guarantees n valid elements that it does not change during the call.
    Some(unsafe { std::slice::from_raw_parts(pointer, n) })
}

/// As [`slice`], mutable.
///
/// # Safety
///
/// As [`slice`], and the elements are ours alone during the borrow.
pub unsafe fn slice_mut<'a, T>(pointer: *mut T, n: usize) -> Option<&'a mut [T]> {
    if n == 0 {
        return Some(&mut []);
    }
    if pointer.is_null() || !pointer.is_aligned() || n.checked_mul(size_of::<T>())? > isize::MAX as usize {
        return None;
    }
    // SAFETY: as in `slice`, and the importer hands the array to us alone
    // for the duration of the call.
    Some(unsafe { std::slice::from_raw_parts_mut(pointer, n) })
}

/// A NUL-terminated string from the importer, if non-NULL and UTF-8.
///
/// # Safety
///
/// A non-NULL `pointer` is a NUL-terminated string that lives through the borrow.
pub unsafe fn text<'a>(pointer: fmi2String) -> Option<&'a str> {
    if pointer.is_null() {
        return None;
    }
    // SAFETY: non-NULL; the FMI contract makes it a NUL-terminated string
    // that lives through the call.
    unsafe { CStr::from_ptr(pointer) }.to_str().ok()
}

/// The tagged block behind `pointer` (an instance or an FMU state), if it
/// is one of ours: NULL, misaligned and foreign pointers give `None`, and the
/// tag is read through the raw pointer before any reference is formed.
///
/// # Safety
///
/// A non-NULL, aligned `pointer` points to at least 8 readable bytes; if they
/// hold `tag`, it is a live `T` (a `repr(C)` struct whose first field is the
/// tag) that nobody else uses during the borrow.
pub unsafe fn tagged<'a, T>(pointer: *mut c_void, tag: u64) -> Option<&'a mut T> {
    let pointer = pointer.cast::<T>();
    if pointer.is_null() || !pointer.is_aligned() {
        return None;
    }
    // SAFETY: non-NULL and aligned; by the FMI contract it came from this
    // library (a leaked Box whose first field is the tag) or the importer
    // passed another block of at least 8 bytes. Only the tag is read here.
    if unsafe { pointer.cast::<u64>().read() } != tag {
        return None;
    }
    // SAFETY: the tag says it is a live block of type T.
    Some(unsafe { &mut *pointer })
}

/// A block the C border hands out as a pointer (an instance): a `repr(C)`
/// struct whose first field is its tag.
pub trait Handle {
    const TAG: u64;
    /// A panic of `function` was caught inside: record it (the instance is
    /// then Fatal) and log it.
    fn fatal(&mut self, function: &str, message: &str);
}

/// Runs `body` on the handle behind `pointer` under `catch_unwind`: NULL,
/// misaligned and foreign pointers answer `refused`; a panic is recorded
/// with [`Handle::fatal`] and answers `panicked`. It never unwinds.
///
/// # Safety
///
/// As [`tagged`].
pub unsafe fn with_handle<H: Handle, R>(
    pointer: *mut c_void,
    function: &str,
    [refused, panicked]: [R; 2],
    body: impl FnOnce(&mut H) -> R,
) -> R {
    // SAFETY: the caller keeps `tagged`'s contract.
    let Some(handle) = (unsafe { tagged::<H>(pointer, H::TAG) }) else {
        return refused;
    };
    match catch_unwind(AssertUnwindSafe(|| body(&mut *handle))) {
        Ok(result) => result,
        Err(payload) => {
            let message = panic_message(payload.as_ref());
            // Logging itself must not unwind out of here either.
            let _ = catch_unwind(AssertUnwindSafe(|| handle.fatal(function, &message)));
            panicked
        }
    }
}
