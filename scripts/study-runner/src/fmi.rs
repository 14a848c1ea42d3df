//! The FMU's shared library through its FMI 2.0 C API (Co-Simulation): the
//! only unsafe code of the runner.

use std::cell::RefCell;
use std::ffi::{c_char, c_int, c_uint, c_void, CStr, CString};
use std::ptr::NonNull;

type Component = *mut c_void;
type Status = c_int;
type Bool = c_int;

const CO_SIMULATION: c_int = 1;
const FALSE: Bool = 0;
const TRUE: Bool = 1;

/// A message the FMU logged: its status and text.
pub type Message = (i32, String);

/// The logger as this runner defines it: FMI 2.0 declares it variadic
/// (`message` is a printf format). The FMU passes the text itself as the
/// format, with `%` doubled and no variadic arguments, so the named ones are
/// all a callee needs to read.
type Logger = unsafe extern "C" fn(*mut c_void, *const c_char, Status, *const c_char, *const c_char);

#[repr(C)]
struct CallbackFunctions {
    logger: Logger,
    allocate_memory: unsafe extern "C" fn(usize, usize) -> *mut c_void,
    free_memory: unsafe extern "C" fn(*mut c_void),
    step_finished: Option<unsafe extern "C" fn(*mut c_void, Status)>,
    component_environment: *mut c_void,
}

extern "C" {
    fn calloc(n: usize, size: usize) -> *mut c_void;
    fn free(pointer: *mut c_void);
}

unsafe extern "C" fn log_message(
    environment: *mut c_void,
    _instance_name: *const c_char,
    status: Status,
    _category: *const c_char,
    format: *const c_char,
) {
    if environment.is_null() || format.is_null() {
        return;
    }
    // SAFETY: the environment is the `RefCell<Vec<Message>>` an `Instance`
    // boxed and registered with this logger; the FMU calls it only while the
    // instance lives, from the thread that called into the FMU, and no borrow
    // of the cell is held across a call into the FMU.
    let messages = unsafe { &*(environment as *const RefCell<Vec<Message>>) };
    // SAFETY: FMI 2.0 passes NUL-terminated strings valid for the call.
    let format = unsafe { CStr::from_ptr(format) }.to_string_lossy();
    messages.borrow_mut().push((status, format.replace("%%", "%")));
}

macro_rules! api {
    ($($field:ident: $symbol:literal = fn($($arg:ty),*) $(-> $ret:ty)?;)*) => {
        /// The FMI 2.0 functions the runner calls, resolved from the library.
        #[derive(Clone, Copy)]
        struct Api { $($field: unsafe extern "C" fn($($arg),*) $(-> $ret)?,)* }

        impl Api {
            fn resolve(library: &libloading::Library) -> Result<Api, String> {
                Ok(Api {$(
                    // SAFETY: the symbol is the FMI 2.0 function of this
                    // name, whose C signature the field's type spells out.
                    $field: *unsafe { library.get($symbol) }
                        .map_err(|e| format!("{}: {e}", String::from_utf8_lossy(&$symbol[..$symbol.len() - 1])))?,
                )*})
            }
        }
    };
}

api! {
    instantiate: b"fmi2Instantiate\0" = fn(*const c_char, c_int, *const c_char, *const c_char, *const CallbackFunctions, Bool, Bool) -> Component;
    free_instance: b"fmi2FreeInstance\0" = fn(Component);
    set_debug_logging: b"fmi2SetDebugLogging\0" = fn(Component, Bool, usize, *const *const c_char) -> Status;
    setup_experiment: b"fmi2SetupExperiment\0" = fn(Component, Bool, f64, f64, Bool, f64) -> Status;
    enter_initialization_mode: b"fmi2EnterInitializationMode\0" = fn(Component) -> Status;
    exit_initialization_mode: b"fmi2ExitInitializationMode\0" = fn(Component) -> Status;
    terminate: b"fmi2Terminate\0" = fn(Component) -> Status;
    reset: b"fmi2Reset\0" = fn(Component) -> Status;
    set_real: b"fmi2SetReal\0" = fn(Component, *const c_uint, usize, *const f64) -> Status;
    set_integer: b"fmi2SetInteger\0" = fn(Component, *const c_uint, usize, *const c_int) -> Status;
    set_boolean: b"fmi2SetBoolean\0" = fn(Component, *const c_uint, usize, *const Bool) -> Status;
    get_real: b"fmi2GetReal\0" = fn(Component, *const c_uint, usize, *mut f64) -> Status;
    get_integer: b"fmi2GetInteger\0" = fn(Component, *const c_uint, usize, *mut c_int) -> Status;
    do_step: b"fmi2DoStep\0" = fn(Component, f64, f64, Bool) -> Status;
}

/// The FMU's library, loaded once per process.
pub struct Library {
    api: Api,
    _library: libloading::Library,
}

impl std::fmt::Debug for Library {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Library")
    }
}

impl Library {
    pub fn load(path: &str) -> Result<Library, String> {
        // SAFETY: loading runs the library's initializers; the library is an
        // FMU's binary, which FMI requires to be loadable by any importer.
        let library = unsafe { libloading::Library::new(path) }.map_err(|e| format!("{path}: {e}"))?;
        let api = Api::resolve(&library)?;
        Ok(Library { api, _library: library })
    }
}

/// One Co-Simulation instance with its log; freed on drop.
pub struct Instance<'a> {
    library: &'a Library,
    component: NonNull<c_void>,
    // Boxed: the FMU keeps their addresses for the instance's lifetime.
    _callbacks: Box<CallbackFunctions>,
    messages: Box<RefCell<Vec<Message>>>,
}

impl std::fmt::Debug for Instance<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Instance").field("messages", &self.messages).finish()
    }
}

impl<'a> Instance<'a> {
    /// fmi2Instantiate with logging off; Err(messages) when it returns NULL.
    pub fn new(library: &'a Library, name: &str, guid: &str, resources: &str) -> Result<Self, Vec<Message>> {
        let messages = Box::new(RefCell::new(Vec::new()));
        let callbacks = Box::new(CallbackFunctions {
            logger: log_message,
            allocate_memory: calloc,
            free_memory: free,
            step_finished: None,
            component_environment: &*messages as *const RefCell<Vec<Message>> as *mut c_void,
        });
        let text = |s: &str| CString::new(s.replace('\0', "")).expect("NUL bytes removed");
        let (name, guid, resources) = (text(name), text(guid), text(resources));
        // SAFETY: the strings are NUL-terminated and outlive the call; the
        // callbacks and their environment are boxed and live as long as the
        // instance (they are dropped after fmi2FreeInstance).
        let component = unsafe {
            (library.api.instantiate)(
                name.as_ptr(),
                CO_SIMULATION,
                guid.as_ptr(),
                resources.as_ptr(),
                &*callbacks,
                FALSE,
                FALSE,
            )
        };
        let Some(component) = NonNull::new(component) else {
            return Err(messages.take());
        };
        let instance = Instance { library, component, _callbacks: callbacks, messages };
        // SAFETY: a valid component; no categories (a null array of length 0).
        unsafe { (library.api.set_debug_logging)(instance.c(), FALSE, 0, std::ptr::null()) };
        Ok(instance)
    }

    fn c(&self) -> Component {
        self.component.as_ptr()
    }

    pub fn clear_messages(&self) {
        self.messages.borrow_mut().clear();
    }

    pub fn take_messages(&self) -> Vec<Message> {
        self.messages.take()
    }

    pub fn reset(&mut self) -> i32 {
        // SAFETY: a valid component (all calls below: the same).
        unsafe { (self.library.api.reset)(self.c()) }
    }

    pub fn setup_experiment(&mut self, tolerance: f64) -> i32 {
        // SAFETY: see `reset`.
        unsafe { (self.library.api.setup_experiment)(self.c(), TRUE, tolerance, 0.0, FALSE, 0.0) }
    }

    pub fn enter_initialization_mode(&mut self) -> i32 {
        // SAFETY: see `reset`.
        unsafe { (self.library.api.enter_initialization_mode)(self.c()) }
    }

    pub fn exit_initialization_mode(&mut self) -> i32 {
        // SAFETY: see `reset`.
        unsafe { (self.library.api.exit_initialization_mode)(self.c()) }
    }

    pub fn set_real(&mut self, vr: u32, value: f64) -> i32 {
        // SAFETY: one value reference and one value, both live for the call.
        unsafe { (self.library.api.set_real)(self.c(), &vr, 1, &value) }
    }

    pub fn set_integer(&mut self, vr: u32, value: i32) -> i32 {
        // SAFETY: one value reference and one value, both live for the call.
        unsafe { (self.library.api.set_integer)(self.c(), &vr, 1, &value) }
    }

    pub fn set_boolean(&mut self, vr: u32, value: bool) -> i32 {
        let value = if value { TRUE } else { FALSE };
        // SAFETY: one value reference and one value, both live for the call.
        unsafe { (self.library.api.set_boolean)(self.c(), &vr, 1, &value) }
    }

    pub fn get_reals(&mut self, vrs: &[u32], values: &mut [f64]) -> i32 {
        assert_eq!(vrs.len(), values.len());
        // SAFETY: both arrays hold vrs.len() elements.
        unsafe { (self.library.api.get_real)(self.c(), vrs.as_ptr(), vrs.len(), values.as_mut_ptr()) }
    }

    pub fn get_integers(&mut self, vrs: &[u32], values: &mut [i32]) -> i32 {
        assert_eq!(vrs.len(), values.len());
        // SAFETY: both arrays hold vrs.len() elements.
        unsafe { (self.library.api.get_integer)(self.c(), vrs.as_ptr(), vrs.len(), values.as_mut_ptr()) }
    }

    pub fn do_step(&mut self, t: f64, h: f64) -> i32 {
        // SAFETY: see `reset`.
        unsafe { (self.library.api.do_step)(self.c(), t, h, TRUE) }
    }
}

impl Drop for Instance<'_> {
    fn drop(&mut self) {
        // SAFETY: a valid component, freed once; an instance in the error
        // state may refuse to terminate and is freed all the same.
        unsafe {
            (self.library.api.terminate)(self.c());
            (self.library.api.free_instance)(self.c());
        }
    }
}
