//! Benchmark through the C API, in-process: the paper's scenario (4 s, full
//! conveyor, dirty guides) for both models. Prints a Markdown report.
//! Run with `bash scripts/bench.sh` (it builds the library first).

use std::hint::black_box;
use std::time::Instant;

use fmi_sys::fmi2::*;
use nalgebra::SVector;
use shell_conveyor::model::hydraulics::Valve;
use shell_conveyor::model::one_dof::OneDof;
use shell_conveyor::model::two_dof::TwoDof;
use shell_conveyor::model::{Dof, Mode, Params, Plant};
use shell_conveyor::simulation::Simulation;
use shell_conveyor::solver::{OdeSystem, Stats};
use shell_conveyor::variables::{start_params, GUID, VARIABLES};

const T_END: f64 = 4.0;
const REPEATS: usize = 15;

fn full_dirty() -> Params {
    let (mut p, _) = start_params();
    p.m_conveyor = 591.0;
    p.f_n = 5886.0;
    p.f = 4250.0 / 5886.0;
    p
}

fn vr(name: &str) -> u32 {
    VARIABLES.iter().find(|v| v.name == name).unwrap().vr
}

fn median(mut samples: Vec<f64>) -> f64 {
    samples.sort_by(f64::total_cmp);
    samples[samples.len() / 2]
}

struct Library(Fmi2Binding);

impl Library {
    /// Seconds for one run of the scenario with communication step h.
    fn run(&self, dof: i32, h: f64, read_outputs: bool) -> f64 {
        let lib = &self.0;
        let callbacks = fmi2CallbackFunctions {
            logger: Some(fmi_sys::fmi2::logger::callback_logger_handler),
            allocateMemory: None,
            freeMemory: None,
            stepFinished: None,
            componentEnvironment: std::ptr::null_mut(),
        };
        let guid = std::ffi::CString::new(GUID).unwrap();
        let p = full_dirty();
        let reals = [(vr("m_conveyor"), p.m_conveyor), (vr("F_N"), p.f_n), (vr("f"), p.f)];
        let outputs = [vr("x_conv"), vr("v_conv"), vr("omega1"), vr("p1"), vr("p2"), vr("M_M")];
        let mut values = [0.0; 6];
        let steps = (T_END / h).round() as usize;
        // SAFETY: a live instance with valid arguments throughout, freed at the end.
        unsafe {
            let c = lib.fmi2Instantiate(
                c"bench".as_ptr(),
                fmi2Type_fmi2CoSimulation,
                guid.as_ptr(),
                std::ptr::null(),
                &callbacks,
                0,
                0,
            );
            assert!(!c.is_null());
            lib.fmi2SetupExperiment(c, 1, 1e-6, 0.0, 1, T_END);
            lib.fmi2EnterInitializationMode(c);
            for (r, v) in reals {
                lib.fmi2SetReal(c, &r, 1, &v);
            }
            lib.fmi2SetInteger(c, &vr("dof"), 1, &dof);
            lib.fmi2ExitInitializationMode(c);
            let start = Instant::now();
            let mut t = 0.0;
            for _ in 0..steps {
                assert_eq!(lib.fmi2DoStep(c, t, h, 1), fmi2Status_fmi2OK);
                t += h;
                if read_outputs {
                    lib.fmi2GetReal(c, outputs.as_ptr(), outputs.len(), values.as_mut_ptr());
                }
            }
            let elapsed = start.elapsed().as_secs_f64();
            black_box(values);
            lib.fmi2FreeInstance(c);
            elapsed
        }
    }

    fn median_run(&self, dof: i32, h: f64, read_outputs: bool) -> f64 {
        median((0..REPEATS).map(|_| self.run(dof, h, read_outputs)).collect())
    }
}

/// Integrator work for the scenario (the same code the library runs).
fn work(dof: Dof) -> Stats {
    let mut simulation = Simulation::new(Plant::new(full_dirty(), dof).unwrap(), 0.0, 1e-6, 1.0);
    simulation.advance_to(T_END, &mut |_| {}).unwrap();
    simulation.stats()
}

/// Seconds for the scenario in-process, in one call: the same steps as
/// through the C API (the integrator's steps do not depend on the
/// communication points), without the 4000 doStep calls.
fn in_process(dof: Dof) -> f64 {
    median(
        (0..REPEATS)
            .map(|_| {
                let mut simulation = Simulation::new(Plant::new(full_dirty(), dof).unwrap(), 0.0, 1e-6, 1.0);
                let start = Instant::now();
                simulation.advance_to(black_box(T_END), &mut |_| {}).unwrap();
                let elapsed = start.elapsed().as_secs_f64();
                black_box(simulation.time());
                elapsed
            })
            .collect(),
    )
}

/// Nanoseconds per right-hand side, over the scenario's trajectory. Each
/// evaluation's input depends on the previous one's result (times zero), as
/// in an integrator's stages: independent calls would overlap in the CPU and
/// time its throughput, not the latency a step waits for.
fn rhs_cost<const N: usize, S: OdeSystem<N>>(samples: &[(S, f64, SVector<f64, N>)]) -> f64 {
    let rounds = 50;
    let mut carry = SVector::<f64, N>::zeros();
    let start = Instant::now();
    for _ in 0..rounds {
        for (system, t, y) in samples {
            carry = system.rhs(*t, &(y + carry * black_box(0.0)));
        }
    }
    black_box(carry);
    start.elapsed().as_secs_f64() * 1e9 / (rounds * samples.len()) as f64
}

/// The states every millisecond of the scenario after the spool has opened,
/// each with the model in its mode there.
fn trajectory<const N: usize, S>(dof: Dof, model: impl Fn(Plant, Mode) -> S) -> Vec<(S, f64, SVector<f64, N>)> {
    let plant = Plant::new(full_dirty(), dof).unwrap();
    let open = Valve { t0: 0.0, u0: 1.0, command: 1.0 };
    let mut simulation = Simulation::new(plant, 0.0, 1e-6, 1.0);
    (50..4000)
        .map(|k| {
            let t = k as f64 * 1e-3;
            simulation.advance_to(t, &mut |_| {}).unwrap();
            let mut y = SVector::<f64, N>::zeros();
            simulation.continuous_state(y.as_mut_slice());
            (model(plant, plant.mode_at(y[0], open)), t, y)
        })
        .collect()
}

fn rhs_nanoseconds(dof: Dof) -> f64 {
    let costs: Vec<f64> = match dof {
        Dof::One => {
            let samples = trajectory::<4, _>(dof, |plant, mode| OneDof { plant, mode });
            (0..9).map(|_| rhs_cost(&samples)).collect()
        }
        Dof::Two => {
            let samples = trajectory::<6, _>(dof, |plant, mode| TwoDof { plant, mode });
            (0..9).map(|_| rhs_cost(&samples)).collect()
        }
    };
    median(costs)
}

fn main() {
    let path = std::env::current_exe().unwrap().parent().unwrap().parent().unwrap().join("libshell_conveyor.so");
    // SAFETY: our own library.
    let library = Library(unsafe { Fmi2Binding::new(&path) }.expect("build the library first: cargo build --release"));
    println!("| quantity | dof 1 | dof 2 |");
    println!("|---|---|---|");
    let row = |name: &str, f: &dyn Fn(i32) -> String| println!("| {name} | {} | {} |", f(1), f(2));
    let dof_of = |d: i32| if d == 1 { Dof::One } else { Dof::Two };
    // Measured once per model, so the ratio below uses the figures shown.
    let measured = [1, 2].map(|d| library.median_run(d, 1e-3, false));
    let rhs_ns = [1, 2].map(|d| rhs_nanoseconds(dof_of(d)));
    let floor = |d: i32| work(dof_of(d)).rhs_evaluations as f64 * rhs_ns[d as usize - 1] * 1e-9;
    row("4 s, h = 1e-3, doStep only [ms]", &|d| format!("{:.3}", measured[d as usize - 1] * 1e3));
    row("4 s, h = 1e-3, doStep + 6 outputs [ms]", &|d| format!("{:.3}", library.median_run(d, 1e-3, true) * 1e3));
    row("4 s, h = 1e-4, doStep only [ms]", &|d| format!("{:.3}", library.median_run(d, 1e-4, false) * 1e3));
    row("one doStep at h = 1e-4 [µs]", &|d| format!("{:.3}", library.median_run(d, 1e-4, false) / 4e4 * 1e6));
    row("one doStep at h = 1e-5 [µs]", &|d| format!("{:.3}", library.median_run(d, 1e-5, false) / 4e5 * 1e6));
    let per_second = |n: u64| format!("{:.0}", n as f64 / T_END);
    row("RHS evaluations / s", &|d| per_second(work(dof_of(d)).rhs_evaluations));
    row("Jacobian evaluations / s", &|d| per_second(work(dof_of(d)).jacobian_evaluations));
    row("LU factorizations / s", &|d| per_second(work(dof_of(d)).lu_factorizations));
    row("accepted steps / s", &|d| per_second(work(dof_of(d)).accepted_steps));
    row("rejected steps / s", &|d| per_second(work(dof_of(d)).rejected_steps));
    row("one RHS evaluation [ns]", &|d| format!("{:.1}", rhs_ns[d as usize - 1]));
    row("floor = RHS evaluations × cost [ms]", &|d| format!("{:.3}", floor(d) * 1e3));
    row("measured (h = 1e-3) / floor", &|d| format!("{:.2}", measured[d as usize - 1] / floor(d)));
    // Where the measured time goes: the right-hand sides (the floor), the
    // method's own work (stage arithmetic, step-size control, dense output,
    // events; for dof 2 also Jacobians, LUs and solves) and the 4000 doStep
    // calls through the C API.
    let engine = [1, 2].map(|d| in_process(dof_of(d)));
    row("4 s in-process, one call, same steps [ms]", &|d| format!("{:.3}", engine[d as usize - 1] * 1e3));
    row("of measured: RHS / method's own work / doStep calls [%]", &|d| {
        let (total, engine, floor) = (measured[d as usize - 1], engine[d as usize - 1], floor(d));
        let share = |x: f64| 100.0 * x / total;
        format!("{:.0} / {:.0} / {:.0}", share(floor), share(engine - floor), share(total - engine))
    });
}
