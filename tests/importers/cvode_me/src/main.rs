//! The FMU's FMI 2.0 Model Exchange interface integrated by SUNDIALS CVODE
//! the way fmusim (the Reference FMUs' simulator, fmusim/FMICVode.c and
//! FMI2MESimulation.c) does it:
//! - BDF, Newton with the dense direct solver and CVODE's difference-quotient
//!   Jacobian; reltol = T, abstol_i = T·nominal_i from
//!   fmi2GetNominalsOfContinuousStates; CVODE's other settings at their defaults;
//! - the event indicators as root functions, `CVode(CV_NORMAL)` to every
//!   output point (1e-3 s) or to the next time event, no stop time;
//! - after an event, `CVodeReInit` only if the FMU reports changed values or
//!   nominals (fmusim's rule), or after every event (`--reinit always`).
//!
//! Each run (dof 1 and 2, the four load cases, T = 1e-4 … 1e-10) is checked
//! against the FMU's Co-Simulation at tolerance 1e-10: the time the roller
//! leaves the slot, the rest position and the trajectory at the output points.
//!
//! Usage: `cvode-me LIBRARY MODEL_DESCRIPTION SSV_DIR [--reinit flags|always|both]`;
//! prints a table and exits with 1 if a run fails or misses its bounds.

use std::collections::HashMap;
use std::ffi::{c_int, c_long, c_void, CString};
use std::process::ExitCode;

use fmi_sys::fmi2::*;
use sundials_sys::*;

const STOP_TIME: f64 = 4.0;
const OUTPUT_INTERVAL: f64 = 1e-3;
const POINTS: usize = 4001;
const TOLERANCES: [f64; 7] = [1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10];
const REFERENCE_TOLERANCE: f64 = 1e-10;
const CASES: [&str; 4] = ["empty_clean", "empty_dirty", "full_clean", "full_dirty"];
/// Signals compared at the output points, each relative to its range.
const SIGNALS: [&str; 5] = ["phi1", "omega1", "p1", "p2", "x_conv"];

/// When the integrator restarts after an event.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Reinit {
    /// fmusim: only if valuesOfContinuousStatesChanged or nominalsOfContinuousStatesChanged.
    OnFlags,
    /// After every event (fmpy does so).
    Always,
}

/// The library and what the model description says about it.
struct Fmu {
    lib: Fmi2Binding,
    guid: CString,
    vrs: HashMap<String, u32>,
}

/// The value of attribute `name` in an XML element's text.
fn attribute<'a>(element: &'a str, name: &str) -> Option<&'a str> {
    let start = element.find(&format!(" {name}=\""))? + name.len() + 3;
    let end = element[start..].find('"')?;
    Some(&element[start..start + end])
}

impl Fmu {
    fn load(library: &str, model_description: &str) -> Fmu {
        let xml = std::fs::read_to_string(model_description).expect("cannot read the model description");
        let guid = attribute(&xml, "guid").expect("no guid in the model description");
        let vrs = xml
            .split("<ScalarVariable")
            .skip(1)
            .filter_map(|e| Some((attribute(e, "name")?.to_string(), attribute(e, "valueReference")?.parse().ok()?)))
            .collect();
        // SAFETY: loading the FMU's own library; its initialisers are Rust's.
        let lib = unsafe { Fmi2Binding::new(library) }.expect("cannot load the library");
        Fmu { lib, guid: CString::new(guid).unwrap(), vrs }
    }

    fn vr(&self, name: &str) -> u32 {
        *self.vrs.get(name).unwrap_or_else(|| panic!("no variable {name}"))
    }
}

/// A load case's parameters from its SSP parameter set (scripts/ssp/*.ssv).
fn load_case(dir: &str, case: &str) -> Vec<(String, f64)> {
    let text = std::fs::read_to_string(format!("{dir}/{case}.ssv")).expect("cannot read the load case");
    text.split("<ssv:Parameter ")
        .skip(1)
        .map(|p| {
            let name = attribute(&format!(" {p}"), "name").unwrap().to_string();
            let value = attribute(p, "value").unwrap().parse().unwrap();
            (name, value)
        })
        .collect()
}

fn check(status: fmi2Status, what: &str) -> Result<(), String> {
    if status == fmi2Status_fmi2OK {
        Ok(())
    } else {
        Err(format!("{what} returned status {status}"))
    }
}

/// One FMU instance, freed on drop.
struct Instance<'a> {
    fmu: &'a Fmu,
    c: fmi2Component,
    _callbacks: Box<fmi2CallbackFunctions>,
}

impl<'a> Instance<'a> {
    /// Instantiated, set up at tolerance T, in initialization mode with the
    /// start values set, then initialised.
    fn new(fmu: &'a Fmu, kind: fmi2Type, tolerance: f64, dof: i32, case: &[(String, f64)]) -> Result<Self, String> {
        let callbacks = Box::new(fmi2CallbackFunctions {
            logger: Some(fmi_sys::fmi2::logger::callback_logger_handler),
            allocateMemory: None,
            freeMemory: None,
            stepFinished: None,
            componentEnvironment: std::ptr::null_mut(),
        });
        let name = CString::new("cvode-me").unwrap();
        // SAFETY: valid strings, and callbacks that outlive the instance.
        let c = unsafe {
            fmu.lib.fmi2Instantiate(name.as_ptr(), kind, fmu.guid.as_ptr(), std::ptr::null(), &*callbacks, 0, 0)
        };
        if c.is_null() {
            return Err("fmi2Instantiate failed".into());
        }
        let instance = Instance { fmu, c, _callbacks: callbacks };
        let lib = &fmu.lib;
        // SAFETY: a live instance; value references and values are arrays of one.
        unsafe {
            check(lib.fmi2SetupExperiment(c, 1, tolerance, 0.0, 0, 0.0), "fmi2SetupExperiment")?;
            check(lib.fmi2SetInteger(c, &fmu.vr("dof"), 1, &dof), "fmi2SetInteger(dof)")?;
            for (name, value) in case {
                check(lib.fmi2SetReal(c, &fmu.vr(name), 1, value), name)?;
            }
            check(lib.fmi2EnterInitializationMode(c), "fmi2EnterInitializationMode")?;
            check(lib.fmi2ExitInitializationMode(c), "fmi2ExitInitializationMode")?;
        }
        Ok(instance)
    }

    fn real(&self, name: &str) -> f64 {
        let mut value = f64::NAN;
        // SAFETY: a live instance; arrays of one.
        unsafe { self.fmu.lib.fmi2GetReal(self.c, &self.fmu.vr(name), 1, &mut value) };
        value
    }

    fn integer(&self, name: &str) -> i32 {
        let mut value = i32::MIN;
        // SAFETY: a live instance; arrays of one.
        unsafe { self.fmu.lib.fmi2GetInteger(self.c, &self.fmu.vr(name), 1, &mut value) };
        value
    }

    fn sample(&self) -> [f64; SIGNALS.len()] {
        SIGNALS.map(|name| self.real(name))
    }

    /// Motor angle at which the first roller leaves its slot: the driver
    /// angle alpha0 + i13·phi1 reaches the engagement's half-angle pi/2 − pi/n.
    fn pass_end_angle(&self) -> f64 {
        let n = f64::from(self.integer("n_slots"));
        let alpha_e = std::f64::consts::FRAC_PI_2 - std::f64::consts::PI / n;
        (alpha_e - self.real("alpha0")) / self.real("i13")
    }
}

impl Drop for Instance<'_> {
    fn drop(&mut self) {
        // SAFETY: a live instance, freed once.
        unsafe {
            self.fmu.lib.fmi2Terminate(self.c);
            self.fmu.lib.fmi2FreeInstance(self.c);
        }
    }
}

/// What a run gives: the signals at the output points, the time the roller
/// left the slot, the passes at the end, the solver's work.
#[derive(Debug, Default)]
struct Run {
    samples: Vec<[f64; SIGNALS.len()]>,
    pass_end: f64,
    passes: i32,
    steps: c_long,
    error_test_failures: c_long,
    events: usize,
    /// One bed pitch, from the parameters.
    x_step: f64,
}

/// Co-Simulation at the reference tolerance, communication step 1e-3 s; the
/// pass end by cubic Hermite interpolation of (phi1, omega1) over the step
/// in which phi1 crosses the edge.
fn co_simulation(fmu: &Fmu, dof: i32, case: &[(String, f64)]) -> Result<Run, String> {
    let instance = Instance::new(fmu, fmi2Type_fmi2CoSimulation, REFERENCE_TOLERANCE, dof, case)?;
    let edge = instance.pass_end_angle();
    let mut run = Run { samples: vec![instance.sample()], pass_end: f64::NAN, ..Run::default() };
    let (mut phi, mut omega) = (instance.real("phi1"), instance.real("omega1"));
    for k in 1..POINTS {
        let t = (k - 1) as f64 * OUTPUT_INTERVAL;
        // SAFETY: a live instance.
        check(unsafe { fmu.lib.fmi2DoStep(instance.c, t, OUTPUT_INTERVAL, 1) }, "fmi2DoStep")?;
        let (next_phi, next_omega) = (instance.real("phi1"), instance.real("omega1"));
        if run.pass_end.is_nan() && phi < edge && next_phi >= edge {
            let h = OUTPUT_INTERVAL;
            let hermite = |s: f64| {
                let (s2, s3) = (s * s, s * s * s);
                (2.0 * s3 - 3.0 * s2 + 1.0) * phi
                    + (s3 - 2.0 * s2 + s) * h * omega
                    + (-2.0 * s3 + 3.0 * s2) * next_phi
                    + (s3 - s2) * h * next_omega
                    - edge
            };
            let (mut lo, mut hi) = (0.0, 1.0);
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                if hermite(mid) < 0.0 {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            run.pass_end = t + 0.5 * (lo + hi) * h;
        }
        (phi, omega) = (next_phi, next_omega);
        run.samples.push(instance.sample());
    }
    run.passes = instance.integer("passes");
    run.x_step = instance.real("x_step");
    Ok(run)
}

/// What CVODE's callbacks reach through their user data.
struct Model<'a> {
    lib: &'a Fmi2Binding,
    c: fmi2Component,
    nz: usize,
}

/// # Safety
/// `v` is a serial N_Vector.
unsafe fn slice<'v>(v: N_Vector) -> &'v mut [f64] {
    // SAFETY: a serial vector's data is its length in contiguous doubles (caller's contract).
    unsafe { std::slice::from_raw_parts_mut(N_VGetArrayPointer(v), N_VGetLength(v) as usize) }
}

/// fmusim's right-hand side: fmi2SetTime, fmi2SetContinuousStates, fmi2GetDerivatives.
unsafe extern "C" fn rhs(t: f64, x: N_Vector, dx: N_Vector, data: *mut c_void) -> c_int {
    // SAFETY: CVODE passes back the Model given to CVodeSetUserData, and vectors of length nx.
    unsafe {
        let model = &*(data as *const Model);
        let (x, dx) = (slice(x), slice(dx));
        let ok = model.lib.fmi2SetTime(model.c, t) == fmi2Status_fmi2OK
            && model.lib.fmi2SetContinuousStates(model.c, x.as_ptr(), x.len()) == fmi2Status_fmi2OK
            && model.lib.fmi2GetDerivatives(model.c, dx.as_mut_ptr(), dx.len()) == fmi2Status_fmi2OK;
        if ok {
            0
        } else {
            -1
        }
    }
}

/// fmusim's root function: the event indicators at (t, x).
unsafe extern "C" fn indicators(t: f64, x: N_Vector, gout: *mut f64, data: *mut c_void) -> c_int {
    // SAFETY: as in `rhs`; `gout` has the nz entries given to CVodeRootInit.
    unsafe {
        let model = &*(data as *const Model);
        let x = slice(x);
        let ok = model.lib.fmi2SetTime(model.c, t) == fmi2Status_fmi2OK
            && model.lib.fmi2SetContinuousStates(model.c, x.as_ptr(), x.len()) == fmi2Status_fmi2OK
            && model.lib.fmi2GetEventIndicators(model.c, gout, model.nz) == fmi2Status_fmi2OK;
        if ok {
            0
        } else {
            -1
        }
    }
}

fn flag(flag: c_int, what: &str) -> Result<(), String> {
    if flag >= 0 {
        Ok(())
    } else {
        Err(format!("{what} failed with flag {flag}"))
    }
}

/// The event iteration: (reset the integrator?, next time event).
fn event_iteration(lib: &Fmi2Binding, c: fmi2Component) -> Result<(bool, f64), String> {
    // SAFETY: a C struct of integers and a double, for which zero bits are valid.
    let mut info: fmi2EventInfo = unsafe { std::mem::zeroed() };
    info.newDiscreteStatesNeeded = 1;
    let mut reset = false;
    while info.newDiscreteStatesNeeded != 0 {
        // SAFETY: a live instance in Event Mode; a valid out pointer.
        check(unsafe { lib.fmi2NewDiscreteStates(c, &mut info) }, "fmi2NewDiscreteStates")?;
        if info.terminateSimulation != 0 {
            return Err("the FMU terminated the simulation".into());
        }
        reset |= info.nominalsOfContinuousStatesChanged != 0 || info.valuesOfContinuousStatesChanged != 0;
    }
    let next = if info.nextEventTimeDefined != 0 { info.nextEventTime } else { f64::INFINITY };
    Ok((reset, next))
}

/// Model Exchange under CVODE as fmusim drives it.
fn model_exchange(
    fmu: &Fmu,
    context: SUNContext,
    dof: i32,
    case: &[(String, f64)],
    tolerance: f64,
    reinit: Reinit,
) -> Result<Run, String> {
    let instance = Instance::new(fmu, fmi2Type_fmi2ModelExchange, tolerance, dof, case)?;
    let (lib, c) = (&fmu.lib, instance.c);
    let (_, mut next_event) = event_iteration(lib, c)?;
    // SAFETY: a live instance after its initialization.
    check(unsafe { lib.fmi2EnterContinuousTimeMode(c) }, "fmi2EnterContinuousTimeMode")?;
    let nx = fmu.vrs.keys().filter(|name| name.starts_with("der(")).count();
    let nz = 2;
    let model = Model { lib, c, nz };
    let mut run = Run { pass_end: f64::NAN, ..Run::default() };
    // SAFETY: every SUNDIALS object is created in the context, used while alive
    // and freed at the end; `model` and `instance` outlive the CVODE instance.
    unsafe {
        let x = N_VNew_Serial(nx as sunindextype, context);
        let abstol = N_VNew_Serial(nx as sunindextype, context);
        let set_tolerances = |x: N_Vector, abstol: N_Vector| -> Result<(), String> {
            check(lib.fmi2GetContinuousStates(c, N_VGetArrayPointer(x), nx), "fmi2GetContinuousStates")?;
            let nominals = slice(abstol);
            check(lib.fmi2GetNominalsOfContinuousStates(c, nominals.as_mut_ptr(), nx), "nominals")?;
            nominals.iter_mut().for_each(|n| *n *= tolerance);
            Ok(())
        };
        // CVodeReInit zeroes CVODE's counters: add them up before.
        let count = |mem: *mut c_void, run: &mut Run| {
            let (mut steps, mut fails): (c_long, c_long) = (0, 0);
            CVodeGetNumSteps(mem, &mut steps);
            CVodeGetNumErrTestFails(mem, &mut fails);
            run.steps += steps;
            run.error_test_failures += fails;
        };
        let mem = CVodeCreate(CV_BDF, context);
        let matrix = SUNDenseMatrix(nx as sunindextype, nx as sunindextype, context);
        let linear = SUNLinSol_Dense(x, matrix, context);
        let result = (|| -> Result<(), String> {
            set_tolerances(x, abstol)?;
            flag(CVodeSetUserData(mem, &model as *const Model as *mut c_void), "CVodeSetUserData")?;
            flag(CVodeInit(mem, Some(rhs), 0.0, x), "CVodeInit")?;
            flag(CVodeSVtolerances(mem, tolerance, abstol), "CVodeSVtolerances")?;
            flag(CVodeSetLinearSolver(mem, linear, matrix), "CVodeSetLinearSolver")?;
            flag(CVodeRootInit(mem, nz as c_int, Some(indicators)), "CVodeRootInit")?;
            let mut time = 0.0;
            let mut steps = 0usize;
            let mut at_point = true;
            loop {
                if at_point {
                    run.samples.push(instance.sample());
                }
                if time >= STOP_TIME {
                    break;
                }
                let next_point = (steps + 1) as f64 * OUTPUT_INTERVAL;
                let time_event = next_point >= next_event;
                let target = if time_event { next_event } else { next_point };
                check(lib.fmi2GetContinuousStates(c, N_VGetArrayPointer(x), nx), "fmi2GetContinuousStates")?;
                let reached = CVode(mem, target, x, &mut time, CV_NORMAL);
                let state_event = reached == CV_ROOT_RETURN;
                check(lib.fmi2SetContinuousStates(c, N_VGetArrayPointer(x), nx), "fmi2SetContinuousStates")?;
                flag(reached, &format!("CVode at t = {time}"))?;
                check(lib.fmi2SetTime(c, time), "fmi2SetTime")?;
                at_point = time == next_point;
                if at_point {
                    steps += 1;
                }
                if time_event || state_event {
                    let passes = instance.integer("passes");
                    check(lib.fmi2EnterEventMode(c), "fmi2EnterEventMode")?;
                    let (reset, next) = event_iteration(lib, c)?;
                    next_event = next;
                    check(lib.fmi2EnterContinuousTimeMode(c), "fmi2EnterContinuousTimeMode")?;
                    run.events += 1;
                    if run.pass_end.is_nan() && passes == 0 && instance.integer("passes") == 1 {
                        run.pass_end = time;
                    }
                    if reset || reinit == Reinit::Always {
                        count(mem, &mut run);
                        set_tolerances(x, abstol)?;
                        flag(CVodeReInit(mem, time, x), "CVodeReInit")?;
                    }
                }
            }
            Ok(())
        })();
        count(mem, &mut run);
        let mut mem = mem;
        CVodeFree(&mut mem);
        SUNLinSolFree(linear);
        SUNMatDestroy(matrix);
        N_VDestroy(x);
        N_VDestroy(abstol);
        result?;
    }
    run.passes = instance.integer("passes");
    Ok(run)
}

/// Largest |ME − CS| over the output points of each signal, relative to the
/// signal's range in the reference.
fn deviations(reference: &Run, run: &Run) -> [f64; SIGNALS.len()] {
    std::array::from_fn(|i| {
        let (lo, hi) = reference
            .samples
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), s| (lo.min(s[i]), hi.max(s[i])));
        let worst = reference.samples.iter().zip(&run.samples).map(|(a, b)| (a[i] - b[i]).abs()).fold(0.0, f64::max);
        worst / (hi - lo)
    })
}

/// Bound on the deviations from the reference at tolerance T: measured, CVODE
/// stays within 60·T here; the reference's own error sets a floor.
fn trajectory_bound(tolerance: f64) -> f64 {
    (100.0 * tolerance).max(3e-9)
}

/// Bound on the pass end's deviation [s]: measured, within 0.3·T·(1 s).
fn pass_end_bound(tolerance: f64) -> f64 {
    (2.0 * tolerance).max(1e-10)
}

/// The rest position is one pitch to the last digits, whatever the tolerance:
/// the cross holds it in the dwell and the shaft's twist has relaxed.
const REST_POSITION_BOUND: f64 = 1e-9;

/// A stderr logger for the FMU's warnings and errors.
struct Stderr;

impl log::Log for Stderr {
    fn enabled(&self, metadata: &log::Metadata) -> bool {
        metadata.level() <= log::Level::Warn
    }
    fn log(&self, record: &log::Record) {
        if self.enabled(record.metadata()) {
            eprintln!("FMU {}: {}", record.level(), record.args());
        }
    }
    fn flush(&self) {}
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 4 {
        eprintln!("usage: cvode-me LIBRARY MODEL_DESCRIPTION SSV_DIR [--reinit flags|always|both]");
        return ExitCode::from(2);
    }
    let policies = match args.get(5).map(String::as_str) {
        Some("flags") => vec![Reinit::OnFlags],
        Some("always") => vec![Reinit::Always],
        _ => vec![Reinit::OnFlags, Reinit::Always],
    };
    static LOGGER: Stderr = Stderr;
    let _ = log::set_logger(&LOGGER);
    log::set_max_level(log::LevelFilter::Warn);
    let fmu = Fmu::load(&args[1], &args[2]);
    let mut context: SUNContext = std::ptr::null_mut();
    // SAFETY: creates the one context all SUNDIALS objects of this program use.
    assert!(unsafe { SUNContext_Create(comm_no_mpi(), &mut context) } >= 0);
    let mut failures = 0;
    println!("| dof | case | reinit | T | steps | error test fails | events | pass end − CS [s] | x(4 s) − CS [m] | worst signal deviation / range |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for dof in [1, 2] {
        for case in CASES {
            let parameters = load_case(&args[3], case);
            let reference = co_simulation(&fmu, dof, &parameters).expect("Co-Simulation reference");
            assert_eq!(reference.passes, 1, "the reference completes one pass");
            for &reinit in &policies {
                for tolerance in TOLERANCES {
                    let label = format!("| {dof} | {case} | {reinit:?} | {tolerance:.0e} |");
                    let run = match model_exchange(&fmu, context, dof, &parameters, tolerance, reinit) {
                        Ok(run) => run,
                        Err(reason) => {
                            println!("{label} FAILED: {reason} |||||");
                            failures += 1;
                            continue;
                        }
                    };
                    let dt = run.pass_end - reference.pass_end;
                    let rest = run.samples.last().unwrap()[4];
                    let dx = rest - reference.samples.last().unwrap()[4];
                    let worst = deviations(&reference, &run).into_iter().fold(0.0, f64::max);
                    let bound = trajectory_bound(tolerance);
                    let ok = run.samples.len() == POINTS
                        && run.passes == 1
                        && dt.abs() <= pass_end_bound(tolerance)
                        && dx.abs() <= REST_POSITION_BOUND
                        && (rest - reference.x_step).abs() <= REST_POSITION_BOUND
                        && worst <= bound;
                    println!(
                        "{label} {} | {} | {} | {dt:.1e} | {dx:.1e} | {worst:.1e}{} |",
                        run.steps,
                        run.error_test_failures,
                        run.events,
                        if ok { "" } else { " **out of bounds**" }
                    );
                    failures += usize::from(!ok);
                }
            }
        }
    }
    // SAFETY: every object of the context was freed by its run.
    unsafe { SUNContext_Free(&mut context) };
    if failures > 0 {
        println!("\n{failures} runs failed or missed their bounds");
        ExitCode::FAILURE
    } else {
        println!("\nall runs within their bounds");
        ExitCode::SUCCESS
    }
}
