//! Work-precision benchmark: the FMU's integrators against SUNDIALS CVODE on
//! the same right-hand side (the crate's model functions), full conveyor with
//! dirty guides, valve command 1 from t = 0, 4 s, outputs every 1 ms.
//!
//! CVODE runs in its best mode for this problem: one step at a time with
//! dense output (`CVodeGetDky`) to the communication points, the zone edges as
//! root functions, the spool kink as a stop time, `CVodeReInit` after each.
//! The error of a run is the largest deviation over p1, p2, ω1 and x_conv at
//! the communication points, each relative to its range, against a run of the
//! FMU's engine at tolerance 1e-10.
//!
//! Usage: `cvode-bench OUT.csv` writes the raw points and prints Markdown.

use std::ffi::{c_int, c_long, c_void};
use std::hint::black_box;
use std::io::Write;
use std::time::Instant;

use nalgebra::SVector;
use shell_conveyor::model::hydraulics::Valve;
use shell_conveyor::model::one_dof::OneDof;
use shell_conveyor::model::two_dof::TwoDof;
use shell_conveyor::model::{Dof, Mode, Params, Plant};
use shell_conveyor::simulation::Simulation;
use shell_conveyor::solver::OdeSystem;
use shell_conveyor::variables::start_params;
use sundials_sys::*;

const T_END: f64 = 4.0;
const H_OUT: f64 = 1e-3;
const POINTS: usize = 4001;
const REPEATS: usize = 21;
const REFERENCE_TOLERANCE: f64 = 1e-10;
/// Error levels at which the configurations are compared.
const LEVELS: [f64; 4] = [1e-5, 1e-6, 1e-7, 1e-8];

fn full_dirty() -> Params {
    let (mut p, _) = start_params();
    p.m_conveyor = 591.0;
    p.f_n = 5886.0;
    p.f = 4250.0 / 5886.0;
    p
}

fn output_time(k: usize) -> f64 {
    k as f64 * H_OUT
}

fn median(mut samples: Vec<f64>) -> f64 {
    samples.sort_by(f64::total_cmp);
    samples[samples.len() / 2]
}

/// What the CVODE driver needs of a model.
trait Model<const N: usize>: OdeSystem<N> + Copy {
    fn with(plant: Plant, mode: Mode) -> Self;
    fn mode(&self) -> Mode;
    fn set_mode(&mut self, mode: Mode);
    /// Conveyor position at state y (zone from the angle; the position is
    /// continuous across zone edges).
    fn x_conv(plant: &Plant, t: f64, y: &SVector<f64, N>) -> f64;
}

macro_rules! model_impl {
    ($model:ty, $n:literal) => {
        impl Model<$n> for $model {
            fn with(plant: Plant, mode: Mode) -> Self {
                Self { plant, mode }
            }
            fn mode(&self) -> Mode {
                self.mode
            }
            fn set_mode(&mut self, mode: Mode) {
                self.mode = mode;
            }
            fn x_conv(plant: &Plant, t: f64, y: &SVector<f64, $n>) -> f64 {
                let valve = Valve { t0: 0.0, u0: 1.0, command: 1.0 };
                Self { plant: *plant, mode: plant.mode_at(y[0], valve) }.outputs(t, y).x_conv
            }
        }
    };
}
model_impl!(OneDof, 4);
model_impl!(TwoDof, 6);

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Config {
    /// The FMU's engine (Tsitouras 5(4) for 1-DOF, Rodas4P2 for 2-DOF).
    Engine,
    /// CVODE Adams–Moulton with the fixed-point iteration.
    Adams,
    /// CVODE BDF, Newton with the dense direct solver and our analytic Jacobian.
    BdfAnalytic,
    /// CVODE BDF, Newton with the dense direct solver and CVODE's difference quotients.
    BdfDifference,
}

impl Config {
    fn name(self) -> &'static str {
        match self {
            Config::Engine => "FMU engine",
            Config::Adams => "CVODE Adams, fixed point",
            Config::BdfAnalytic => "CVODE BDF, dense, analytic Jacobian",
            Config::BdfDifference => "CVODE BDF, dense, difference Jacobian",
        }
    }
}

/// Work of one run.
#[derive(Clone, Copy, Debug, Default)]
struct Work {
    rhs: u64,
    jacobians: u64,
    steps: u64,
    rejected: u64,
}

/// States at the communication points.
type Trajectory<const N: usize> = Vec<SVector<f64, N>>;

fn engine_run<const N: usize>(plant: Plant, rtol: f64, out: &mut Trajectory<N>) -> Work {
    let mut simulation = Simulation::new(plant, 0.0, rtol, 1.0);
    simulation.continuous_state(out[0].as_mut_slice());
    for (k, y) in out.iter_mut().enumerate().skip(1) {
        simulation.advance_to(output_time(k), &mut |_| {}).unwrap();
        simulation.continuous_state(y.as_mut_slice());
    }
    let stats = simulation.stats();
    Work {
        rhs: stats.rhs_evaluations,
        jacobians: stats.jacobian_evaluations,
        steps: stats.accepted_steps,
        rejected: stats.rejected_steps,
    }
}

/// The model a CVODE instance integrates; CVODE's user data points here.
struct Problem<M> {
    model: M,
}

/// # Safety
/// `v` is a serial N_Vector of length N.
unsafe fn read<const N: usize>(v: N_Vector) -> SVector<f64, N> {
    // SAFETY: a serial vector's data is N contiguous doubles (caller's contract).
    unsafe { SVector::from_column_slice(std::slice::from_raw_parts(N_VGetArrayPointer(v), N)) }
}

/// # Safety
/// `v` is a serial N_Vector of length N.
unsafe fn write<const N: usize>(v: N_Vector, x: &SVector<f64, N>) {
    // SAFETY: as in `read`; CVODE does not alias the vector during the call.
    unsafe { std::slice::from_raw_parts_mut(N_VGetArrayPointer(v), N).copy_from_slice(x.as_slice()) }
}

unsafe extern "C" fn rhs<M: Model<N>, const N: usize>(t: f64, y: N_Vector, ydot: N_Vector, data: *mut c_void) -> c_int {
    // SAFETY: CVODE passes back the Problem<M> given to CVodeSetUserData and vectors of length N.
    unsafe {
        let problem = &*(data as *const Problem<M>);
        let f = problem.model.rhs(t, &read::<N>(y));
        write(ydot, &f);
        if f.iter().all(|v| v.is_finite()) {
            0
        } else {
            1 // recoverable: CVODE retries with a smaller step
        }
    }
}

unsafe extern "C" fn jacobian<M: Model<N>, const N: usize>(
    t: f64,
    y: N_Vector,
    _fy: N_Vector,
    matrix: SUNMatrix,
    data: *mut c_void,
    _tmp1: N_Vector,
    _tmp2: N_Vector,
    _tmp3: N_Vector,
) -> c_int {
    // SAFETY: as in `rhs`; `matrix` is the N×N dense matrix given to CVodeSetLinearSolver,
    // whose columns are N contiguous doubles.
    unsafe {
        let problem = &*(data as *const Problem<M>);
        let (_, j, _) = problem.model.rhs_and_jacobian(t, &read::<N>(y));
        for c in 0..N {
            let column = std::slice::from_raw_parts_mut(SUNDenseMatrix_Column(matrix, c as sunindextype), N);
            for (r, value) in column.iter_mut().enumerate() {
                *value = j[(r, c)];
            }
        }
        0
    }
}

/// The zone's edges: g0 = phi1 − lower edge, g1 = upper edge − phi1.
unsafe extern "C" fn edges<M: Model<N>, const N: usize>(
    _t: f64,
    y: N_Vector,
    gout: *mut f64,
    data: *mut c_void,
) -> c_int {
    // SAFETY: as in `rhs`; `gout` has the two entries given to CVodeRootInit.
    unsafe {
        let problem = &*(data as *const Problem<M>);
        let mode = problem.model.mode();
        let phi = *N_VGetArrayPointer(y);
        *gout = phi - mode.zone_lo;
        *gout.add(1) = mode.zone_hi - phi;
        0
    }
}

fn check(flag: c_int, what: &str) {
    assert!(flag >= 0, "{what} failed with flag {flag}");
}

/// One CVODE run of the scenario; the trajectory goes into `out`.
fn cvode_run<M: Model<N>, const N: usize>(
    context: SUNContext,
    config: Config,
    plant: Plant,
    rtol: f64,
    out: &mut Trajectory<N>,
) -> (Work, f64) {
    let t_open = plant.params.t_open;
    let valve = Valve { t0: 0.0, u0: 0.0, command: 1.0 };
    let mut problem = Problem { model: M::with(plant, plant.mode_at(0.0, valve)) };
    let nominal = problem.model.nominal();
    let mut work = Work::default();
    // SAFETY: every SUNDIALS object is created in the context, used only while
    // alive and freed at the end; `problem` outlives the CVODE instance.
    unsafe {
        let y = N_VNew_Serial(N as sunindextype, context);
        let dense = N_VNew_Serial(N as sunindextype, context);
        let absolute = N_VNew_Serial(N as sunindextype, context);
        write(y, &SVector::<f64, N>::zeros());
        write(absolute, &(nominal * rtol));
        let lmm = if config == Config::Adams { CV_ADAMS } else { CV_BDF };
        let mem = CVodeCreate(lmm, context);
        check(CVodeInit(mem, Some(rhs::<M, N>), 0.0, y), "CVodeInit");
        check(CVodeSVtolerances(mem, rtol, absolute), "CVodeSVtolerances");
        check(CVodeSetUserData(mem, &mut problem as *mut Problem<M> as *mut c_void), "CVodeSetUserData");
        check(CVodeSetMaxNumSteps(mem, 10_000_000), "CVodeSetMaxNumSteps");
        check(CVodeRootInit(mem, 2, Some(edges::<M, N>)), "CVodeRootInit");
        let mut directions = [-1, -1];
        check(CVodeSetRootDirection(mem, directions.as_mut_ptr()), "CVodeSetRootDirection");
        let (mut matrix, mut linear, mut nonlinear) =
            (std::ptr::null_mut(), std::ptr::null_mut(), std::ptr::null_mut());
        if config == Config::Adams {
            nonlinear = SUNNonlinSol_FixedPoint(y, 0, context);
            check(CVodeSetNonlinearSolver(mem, nonlinear), "CVodeSetNonlinearSolver");
        } else {
            matrix = SUNDenseMatrix(N as sunindextype, N as sunindextype, context);
            linear = SUNLinSol_Dense(y, matrix, context);
            check(CVodeSetLinearSolver(mem, linear, matrix), "CVodeSetLinearSolver");
            if config == Config::BdfAnalytic {
                check(CVodeSetJacFn(mem, Some(jacobian::<M, N>)), "CVodeSetJacFn");
            }
        }
        let mut kink = valve.kink_time(t_open);
        check(CVodeSetStopTime(mem, kink), "CVodeSetStopTime");
        let counters = |mem: *mut c_void, work: &mut Work| {
            let (mut rhs, mut linear_rhs, mut jacobians, mut steps, mut fails): (
                c_long,
                c_long,
                c_long,
                c_long,
                c_long,
            ) = (0, 0, 0, 0, 0);
            CVodeGetNumRhsEvals(mem, &mut rhs);
            CVodeGetNumSteps(mem, &mut steps);
            CVodeGetNumErrTestFails(mem, &mut fails);
            if config != Config::Adams {
                CVodeGetNumJacEvals(mem, &mut jacobians);
                CVodeGetNumLinRhsEvals(mem, &mut linear_rhs);
            }
            work.rhs += (rhs + linear_rhs) as u64;
            work.jacobians += jacobians as u64;
            work.steps += steps as u64;
            work.rejected += fails as u64;
        };

        let start = Instant::now();
        out[0] = read(y);
        let mut k = 1;
        let mut t = 0.0;
        while k < POINTS {
            let flag = CVode(mem, T_END, y, &mut t, CV_ONE_STEP);
            check(flag, "CVode");
            while k < POINTS && output_time(k) <= t {
                check(CVodeGetDky(mem, output_time(k), 0, dense), "CVodeGetDky");
                out[k] = read(dense);
                k += 1;
            }
            if flag == CV_ROOT_RETURN {
                let mut found = [0 as c_int; 2];
                check(CVodeGetRootInfo(mem, found.as_mut_ptr()), "CVodeGetRootInfo");
                let mode = problem.model.mode();
                let (zone, edge) =
                    if found[1] != 0 { (mode.zone + 1, mode.zone_hi) } else { (mode.zone - 1, mode.zone_lo) };
                let mut state = read::<N>(y);
                state[0] = edge;
                write(y, &state);
                problem.model.set_mode(plant.mode_in_zone(zone, mode.valve));
                counters(mem, &mut work);
                check(CVodeReInit(mem, t, y), "CVodeReInit");
            } else if flag == CV_TSTOP_RETURN && t == kink {
                let mode = problem.model.mode();
                problem.model.set_mode(Mode { valve: mode.valve.at_rest(t_open), ..mode });
                kink = f64::INFINITY;
                counters(mem, &mut work);
                check(CVodeClearStopTime(mem), "CVodeClearStopTime");
                check(CVodeReInit(mem, t, y), "CVodeReInit");
            }
        }
        let elapsed = start.elapsed().as_secs_f64();
        counters(mem, &mut work);

        let mut mem = mem;
        CVodeFree(&mut mem);
        if !nonlinear.is_null() {
            SUNNonlinSolFree(nonlinear);
        }
        if !linear.is_null() {
            SUNLinSolFree(linear);
            SUNMatDestroy(matrix);
        }
        N_VDestroy(y);
        N_VDestroy(dense);
        N_VDestroy(absolute);
        (work, elapsed)
    }
}

/// The four compared signals at each communication point.
fn signals<M: Model<N>, const N: usize>(plant: &Plant, trajectory: &Trajectory<N>) -> Vec<[f64; 4]> {
    trajectory
        .iter()
        .enumerate()
        .map(|(k, y)| [y[N - 2], y[N - 1], y[1], M::x_conv(plant, output_time(k), y)])
        .collect()
}

fn error(reference: &[[f64; 4]], run: &[[f64; 4]]) -> f64 {
    (0..4)
        .map(|i| {
            let (lo, hi) =
                reference.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), s| (lo.min(s[i]), hi.max(s[i])));
            let worst = reference.iter().zip(run).map(|(a, b)| (a[i] - b[i]).abs()).fold(0.0, f64::max);
            worst / (hi - lo)
        })
        .fold(0.0, f64::max)
}

/// One measured point of a work-precision diagram.
#[derive(Clone, Copy, Debug)]
struct Point {
    config: Config,
    tolerance: f64,
    milliseconds: f64,
    error: f64,
    work: Work,
}

fn sweep<M: Model<N>, const N: usize>(
    context: SUNContext,
    dof: Dof,
    configs: &[Config],
    tolerances: &[f64],
) -> Vec<Point> {
    let plant = Plant::new(full_dirty(), dof).unwrap();
    let mut trajectory: Trajectory<N> = vec![SVector::zeros(); POINTS];
    engine_run(plant, REFERENCE_TOLERANCE, &mut trajectory);
    let reference = signals::<M, N>(&plant, &trajectory);
    // The whole sweep is repeated, every configuration and tolerance once per
    // repetition, so that a burst of load on the shared machine spreads over
    // all points instead of spoiling one.
    let runs: Vec<(Config, f64)> = tolerances
        .iter()
        .flat_map(|&t| configs.iter().map(move |&c| (c, t)))
        .filter(|&(c, t)| !(c == Config::Engine && t < 2.0 * REFERENCE_TOLERANCE)) // the reference itself
        .collect();
    let mut times = vec![Vec::new(); runs.len()];
    let mut results = vec![(Work::default(), 0.0); runs.len()];
    for repetition in 0..REPEATS {
        for (r, &(config, tolerance)) in runs.iter().enumerate() {
            let (work, seconds) = if config == Config::Engine {
                let start = Instant::now();
                let work = engine_run(plant, tolerance, &mut trajectory);
                (work, start.elapsed().as_secs_f64())
            } else {
                cvode_run::<M, N>(context, config, plant, tolerance, &mut trajectory)
            };
            black_box(&trajectory);
            times[r].push(seconds);
            if repetition == 0 {
                results[r] = (work, error(&reference, &signals::<M, N>(&plant, &trajectory)));
            }
        }
    }
    let mut points = Vec::new();
    for (r, &(config, tolerance)) in runs.iter().enumerate() {
        let (work, error) = results[r];
        points.push(Point { config, tolerance, milliseconds: median(times[r].clone()) * 1e3, error, work });
    }
    points
}

/// Time a configuration needs for `level`: log-log interpolation along its
/// best points (those no other point beats in both time and error).
fn time_at(points: &[Point], config: Config, level: f64) -> Option<f64> {
    let mut own: Vec<&Point> = points.iter().filter(|p| p.config == config).collect();
    own.sort_by(|a, b| a.error.total_cmp(&b.error));
    let front: Vec<&Point> = own
        .iter()
        .enumerate()
        .filter(|(i, p)| own[..*i].iter().all(|q| q.milliseconds > p.milliseconds))
        .map(|(_, p)| *p)
        .collect();
    front.windows(2).find(|w| w[0].error <= level && level <= w[1].error).map(|w| {
        let s = (level.ln() - w[0].error.ln()) / (w[1].error.ln() - w[0].error.ln());
        (w[0].milliseconds.ln() + s * (w[1].milliseconds.ln() - w[0].milliseconds.ln())).exp()
    })
}

fn report(model: &str, points: &[Point], configs: &[Config], csv: &mut impl Write) {
    println!("### {model}");
    println!();
    println!("| configuration | tolerance | time [ms] | error | RHS | Jacobians | steps | rejected |");
    println!("|---|---|---|---|---|---|---|---|");
    for p in points {
        println!(
            "| {} | {:.0e} | {:.3} | {:.1e} | {} | {} | {} | {} |",
            p.config.name(),
            p.tolerance,
            p.milliseconds,
            p.error,
            p.work.rhs,
            p.work.jacobians,
            p.work.steps,
            p.work.rejected
        );
        writeln!(
            csv,
            "{model},\"{}\",{:e},{:e},{:e},{},{},{},{}",
            p.config.name(),
            p.tolerance,
            p.milliseconds,
            p.error,
            p.work.rhs,
            p.work.jacobians,
            p.work.steps,
            p.work.rejected
        )
        .unwrap();
    }
    println!();
    println!("Time at equal error [ms], and CVODE's best over the FMU engine:");
    println!();
    print!("| configuration |");
    LEVELS.iter().for_each(|l| print!(" {l:.0e} |"));
    println!();
    println!("|---|{}", "---|".repeat(LEVELS.len()));
    let cell = |t: Option<f64>| t.map_or("—".to_string(), |t| format!("{t:.3}"));
    for &config in configs {
        print!("| {} |", config.name());
        LEVELS.iter().for_each(|&l| print!(" {} |", cell(time_at(points, config, l))));
        println!();
    }
    print!("| **speed ratio** (CVODE best / FMU) |");
    for &level in &LEVELS {
        let engine = time_at(points, Config::Engine, level);
        let best = configs
            .iter()
            .filter(|&&c| c != Config::Engine)
            .filter_map(|&c| time_at(points, c, level))
            .reduce(f64::min);
        match (engine, best) {
            (Some(e), Some(b)) => print!(" **{:.2}** |", b / e),
            _ => print!(" — |"),
        }
    }
    println!();
    println!();
}

fn main() {
    let path = std::env::args().nth(1).unwrap_or_else(|| "out/work_precision.csv".into());
    let mut csv = std::fs::File::create(&path).expect("cannot write the CSV");
    writeln!(csv, "model,configuration,tolerance,time_ms,error,rhs,jacobians,steps,rejected").unwrap();
    let mut context: SUNContext = std::ptr::null_mut();
    // SAFETY: creates the one context all SUNDIALS objects of this program use.
    check(unsafe { SUNContext_Create(comm_no_mpi(), &mut context) }, "SUNContext_Create");
    let tolerances: Vec<f64> = (0..=12).map(|i| 10f64.powf(-4.0 - 0.5 * f64::from(i))).collect();
    let one = [Config::Engine, Config::Adams, Config::BdfAnalytic];
    let points = sweep::<OneDof, 4>(context, Dof::One, &one, &tolerances);
    report("1-DOF", &points, &one, &mut csv);
    let two = [Config::Engine, Config::BdfAnalytic, Config::BdfDifference];
    let points = sweep::<TwoDof, 6>(context, Dof::Two, &two, &tolerances);
    report("2-DOF", &points, &two, &mut csv);
    // SAFETY: every object of the context was freed by its run.
    unsafe { SUNContext_Free(&mut context) };
}
