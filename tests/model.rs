//! Model-level tests: the physics against balances, limits and independent
//! computations, through the safe simulation API.

mod common;

use common::{bisect, empty_clean, full_dirty};

use nalgebra::SVector;
use shell_conveyor::model::one_dof::OneDof;
use shell_conveyor::model::two_dof::TwoDof;
use shell_conveyor::model::{Dof, Outputs, Params, Plant};
use shell_conveyor::simulation::Simulation;
use shell_conveyor::solver::OdeSystem;

/// Outputs every `h` seconds up to `t_end`.
fn run(params: Params, dof: Dof, rtol: f64, h: f64, t_end: f64) -> Vec<(f64, Outputs)> {
    let mut simulation = Simulation::new(Plant::new(params, dof).unwrap(), 0.0, rtol, 1.0);
    let steps = (t_end / h).round() as usize;
    let mut out = vec![(0.0, simulation.outputs())];
    for i in 1..=steps {
        let t = i as f64 * h;
        simulation.advance_to(t, &mut |_| {}).unwrap();
        out.push((t, simulation.outputs()));
    }
    out
}

#[test]
fn one_pass_moves_the_conveyor_one_pitch_then_it_rests() {
    for params in [empty_clean(), full_dirty()] {
        for dof in [Dof::One, Dof::Two] {
            let out = run(params, dof, 1e-6, 1e-3, 4.0);
            let (_, last) = out.last().unwrap();
            assert!((last.x_conv - params.x_step()).abs() < 1e-9, "{dof:?}: x = {}", last.x_conv);
            assert!(last.v_conv.abs() < 1e-6 && !last.engaged && last.passes == 1);
            assert!(out.iter().all(|(_, o)| o.v_conv > -1e-4), "{dof:?}: the conveyor runs backwards");
            let v_max = out.iter().map(|(_, o)| o.v_conv).fold(0.0, f64::max);
            assert!(v_max > 0.09, "{dof:?}: v_max = {v_max}");
        }
    }
}

/// Steady state in the dwell: omega1, p1, p2 solved from the algebraic
/// balances (torque: q(p1 - p2) = b_D omega; flows into line 1 and out of
/// line 2) at the mean supply pressure, by bisection.
fn dwell_balance(p: &Params) -> (f64, f64, f64) {
    let q = p.v_g / (2.0 * std::f64::consts::PI);
    let flow = |dp: f64, r: f64| dp.signum() * (dp.abs() / r).sqrt();
    let pressures = |omega: f64| {
        let p2 = bisect(&|p2| q * omega - flow(p2 - p.p0, p.r2_open) - p.z2 * p2, p.p0, p.pg_mean);
        (p2 + p.b_d * omega / q, p2)
    };
    let omega = bisect(
        &|omega| {
            let (p1, _) = pressures(omega);
            flow(p.pg_mean - p1, p.r1_open) - q * omega - p.z1 * p1
        },
        1.0,
        1000.0,
    );
    let (p1, p2) = pressures(omega);
    (omega, p1, p2)
}

#[test]
fn dwell_with_open_valve_matches_the_algebraic_balance() {
    for dof in [Dof::One, Dof::Two] {
        let params = empty_clean();
        let (omega, p1, p2) = dwell_balance(&params);
        // Average over three ripple periods (2π/30π s each) in the dwell.
        let out = run(params, dof, 1e-8, 1e-4, 4.0);
        let window: Vec<_> = out.iter().filter(|(t, _)| *t > 4.0 - 0.2 + 1e-9).map(|(_, o)| o).collect();
        let mean = |f: fn(&Outputs) -> f64| window.iter().map(|o| f(o)).sum::<f64>() / window.len() as f64;
        assert!(window.iter().all(|o| !o.engaged));
        assert!((mean(|o| o.omega1) - omega).abs() < 1e-3 * omega, "omega {} vs {omega}", mean(|o| o.omega1));
        assert!((mean(|o| o.p1) - p1).abs() < 1e-3 * p1, "p1 {} vs {p1}", mean(|o| o.p1));
        assert!((mean(|o| o.p2) - p2).abs() < 1e-3 * p2, "p2 {} vs {p2}", mean(|o| o.p2));
        // The paper's empty conveyor: about 2.0 MPa at the inlet.
        assert!((p1 - 2.0e6).abs() < 0.05e6, "p1 = {p1}");
    }
}

#[test]
fn paper_claims_hold_for_the_empty_and_the_full_dirty_conveyor() {
    let stats = |params: Params| {
        let out = run(params, Dof::One, 1e-8, 1e-4, 4.0);
        let (t_max, max_p1) =
            out.iter().map(|(t, o)| (*t, o.p1)).fold((0.0, 0.0), |a, b| if b.1 > a.1 { b } else { a });
        let pass_end = out.iter().filter(|(_, o)| o.engaged).map(|(t, _)| *t).fold(0.0, f64::max);
        let min_omega = out.iter().filter(|(t, _)| *t > 0.5).map(|(_, o)| o.omega1).fold(f64::MAX, f64::min);
        let mid = out.iter().find(|(t, _)| (*t - 1.6).abs() < 1e-9).unwrap().1.p1;
        (out.last().unwrap().1.p1, max_p1, t_max, pass_end, min_omega, mid)
    };
    let (p1_end, max_p1, t_max, pass_end, _, mid_empty) = stats(empty_clean());
    // model documentation §8.2, measured on two independent implementations.
    assert!((p1_end / 1e6 - 2.00463).abs() < 2e-4, "{p1_end}");
    assert!((max_p1 / 1e6 - 2.6385).abs() < 5e-4 && (t_max - 0.0705).abs() < 1e-3, "{max_p1} at {t_max}");
    assert!((pass_end - 3.2912).abs() < 2e-4, "{pass_end}");
    let (p1_end_full, max_p1, t_max, pass_end, min_omega, mid_full) = stats(full_dirty());
    assert!((max_p1 / 1e6 - 2.6693).abs() < 5e-4 && (t_max - 1.829).abs() < 2e-3, "{max_p1} at {t_max}");
    assert!((pass_end - 3.5323).abs() < 2e-4 && (min_omega - 88.88).abs() < 0.01, "{pass_end} {min_omega}");
    assert!(mid_full > mid_empty + 0.3e6, "heavier load, higher pressure");
    assert!((p1_end_full - p1_end).abs() < 1e-3 * p1_end, "in the dwell all cases are alike");
}

#[test]
fn energy_balance_over_a_pass() {
    // Motor work = kinetic energy + friction + damping losses (1-DOF).
    let h = 1e-5;
    let out = run(full_dirty(), Dof::One, 1e-10, h, 3.6);
    let trapezoid =
        |f: &dyn Fn(&Outputs) -> f64| out.windows(2).map(|w| 0.5 * (f(&w[0].1) + f(&w[1].1)) * h).sum::<f64>();
    let work = trapezoid(&|o| o.m_m * o.omega1);
    let friction = trapezoid(&|o| o.m_z * o.omega1);
    let damping = trapezoid(&|o| o.m_d * o.omega1);
    let last = &out.last().unwrap().1;
    let kinetic = 0.5 * last.i_m * last.omega1 * last.omega1;
    let residual = work - kinetic - friction - damping;
    assert!(friction > 0.3 * work, "a dirty conveyor loses much to friction");
    assert!(residual.abs() < 1e-5 * work, "residual {residual} of {work} J");
}

#[test]
fn stiff_two_dof_converges_to_one_dof() {
    let base = full_dirty();
    let reference = run(base, Dof::One, 1e-10, 1e-2, 4.0);
    let mut errors = Vec::new();
    for k_t in [5.8e4, 5.8e6, 5.8e8] {
        let params = Params { k_t, ..base };
        let out = run(params, Dof::Two, 1e-10, 1e-2, 4.0);
        let error = out
            .iter()
            .zip(&reference)
            .map(|((_, a), (_, b))| ((a.omega1 - b.omega1) / 120.0).abs().max(((a.p1 - b.p1) / 3e6).abs()))
            .fold(0.0, f64::max);
        errors.push(error);
    }
    assert!(errors[0] < 1e-3, "{errors:?}");
    assert!(errors[2] < errors[0] / 100.0 && errors[2] < 1e-7, "{errors:?}");
}

/// Largest difference of the main signals, relative to each signal's range.
fn relative_difference(a: &[(f64, Outputs)], b: &[(f64, Outputs)]) -> f64 {
    let signals: [fn(&Outputs) -> f64; 6] = [|o| o.x_conv, |o| o.v_conv, |o| o.omega1, |o| o.p1, |o| o.p2, |o| o.m_m];
    signals
        .iter()
        .map(|f| {
            let (lo, hi) = b.iter().fold((f64::MAX, f64::MIN), |(lo, hi), (_, o)| (lo.min(f(o)), hi.max(f(o))));
            a.iter().zip(b).map(|((_, x), (_, y))| (f(x) - f(y)).abs()).fold(0.0, f64::max) / (hi - lo)
        })
        .fold(0.0, f64::max)
}

#[test]
fn default_tolerance_is_within_1e_5_of_a_tight_run() {
    for dof in [Dof::One, Dof::Two] {
        let tight = run(full_dirty(), dof, 1e-10, 1e-3, 4.0);
        let default = run(full_dirty(), dof, 1e-6, 1e-3, 4.0);
        let difference = relative_difference(&default, &tight);
        assert!(difference < 1e-5, "{dof:?}: {difference}");
    }
}

/// The error stays within the tolerance, loose or tight. Where the return
/// flow reverses (t ≈ 0.025 s) the orifice's square root has its branch
/// point; steps across it fooled the error estimate, and the rigid model was
/// off by 7–14× the tolerance at 3e-5 and 1e-5 until steps were kept to a
/// share of the time left to get there (a share that shrinks with the
/// tolerance, so the tight end holds as well).
#[test]
fn errors_stay_within_the_tolerance() {
    for dof in [Dof::One, Dof::Two] {
        let tight = run(full_dirty(), dof, 1e-10, 1e-3, 4.0);
        for rtol in [3e-5, 1e-5, 3e-8] {
            let difference = relative_difference(&run(full_dirty(), dof, rtol, 1e-3, 4.0), &tight);
            assert!(difference < rtol, "{dof:?}, tolerance {rtol}: {difference}");
        }
    }
}

/// The same through a closing cycle at the default tolerance: the valve
/// closes at 3.6 s, after the pass, and both lines drain to the tank through
/// their orifices, whose pressure drops pass the laminar band (the rigid
/// model was off by 1.5× the tolerance before the horizon).
#[test]
fn a_closing_cycle_holds_the_default_tolerance() {
    let cycle = |dof: Dof, rtol: f64| {
        let mut simulation = Simulation::new(Plant::new(full_dirty(), dof).unwrap(), 0.0, rtol, 1.0);
        let mut out = Vec::new();
        for k in 1..=7000 {
            if k == 3600 {
                simulation.set_valve_command(0.0);
            }
            let t = f64::from(k) * 1e-3;
            simulation.advance_to(t, &mut |_| {}).unwrap();
            out.push((t, simulation.outputs()));
        }
        out
    };
    for dof in [Dof::One, Dof::Two] {
        let difference = relative_difference(&cycle(dof, 1e-6), &cycle(dof, 1e-10));
        assert!(difference < 1e-6, "{dof:?}: {difference}");
    }
}

#[test]
fn results_do_not_depend_on_the_communication_step() {
    for dof in [Dof::One, Dof::Two] {
        let sample = |h: f64| {
            let every = (1e-2 / h).round() as usize;
            run(empty_clean(), dof, 1e-6, h, 4.0).into_iter().step_by(every).collect::<Vec<_>>()
        };
        let coarse = sample(1e-2);
        for h in [1e-3, 1e-4] {
            let difference = relative_difference(&sample(h), &coarse);
            assert!(difference < 1e-5, "{dof:?}, h = {h}: {difference}");
        }
    }
}

#[test]
fn closing_after_the_pass_stops_the_conveyor_at_one_pitch() {
    for dof in [Dof::One, Dof::Two] {
        let params = empty_clean();
        let mut simulation = Simulation::new(Plant::new(params, dof).unwrap(), 0.0, 1e-8, 1.0);
        let h = 1e-4;
        let mut t = 0.0;
        while simulation.outputs().passes == 0 {
            t += h;
            simulation.advance_to(t, &mut |_| {}).unwrap();
        }
        let phi_closed = simulation.outputs().phi1;
        simulation.set_valve_command(0.0);
        let (mut min_omega, mut max_p2, mut min_p) = (f64::MAX, 0.0_f64, f64::MAX);
        while t < 3.3 + 3.0 {
            t += h;
            simulation.advance_to(t, &mut |_| {}).unwrap();
            let o = simulation.outputs();
            min_omega = min_omega.min(o.omega1);
            max_p2 = max_p2.max(o.p2);
            min_p = min_p.min(o.p1.min(o.p2));
            assert!(!o.engaged && o.passes == 1);
        }
        let o = simulation.outputs();
        // model documentation §8.3: one swing back to about -14 rad/s, outlet peak near
        // 2.1 MPa, about 4 rad net, then a slow creep; the cross holds.
        assert!((o.x_conv - params.x_step()).abs() < 1e-9);
        assert!((-20.0..-8.0).contains(&min_omega), "{dof:?}: swing back to {min_omega}");
        assert!((1.7e6..2.5e6).contains(&max_p2), "{dof:?}: p2 peak {max_p2}");
        assert!((2.0..6.0).contains(&(o.phi1 - phi_closed)), "{dof:?}: turned {}", o.phi1 - phi_closed);
        assert!(o.omega1.abs() < 1e-2 && min_p > -1e5, "{dof:?}: omega {} p_min {min_p}", o.omega1);
    }
}

/// The analytic Jacobian and ∂f/∂t against central differences of the
/// right-hand side, in engagement and dwell, with the spool moving, at rest
/// and centred.
fn check_jacobian<const N: usize, S: OdeSystem<N>>(system: &S, t: f64, y: SVector<f64, N>, label: &str) {
    let (f, jacobian, dfdt) = system.rhs_and_jacobian(t, &y);
    assert_eq!(f, system.rhs(t, &y), "{label}: f differs");
    for column in 0..=N {
        let (delta, numeric) = if column < N {
            let delta = 1e-6 * y[column].abs().max(1e-3);
            let (mut up, mut down) = (y, y);
            up[column] += delta;
            down[column] -= delta;
            (delta, (system.rhs(t, &up) - system.rhs(t, &down)) / (2.0 * delta))
        } else {
            let delta = 1e-7;
            (delta, (system.rhs(t + delta, &y) - system.rhs(t - delta, &y)) / (2.0 * delta))
        };
        let analytic: SVector<f64, N> = if column < N { jacobian.column(column).into() } else { dfdt };
        for row in 0..N {
            let scale = analytic[row].abs().max(numeric[row].abs()).max(1e-9 * jacobian.row(row).amax());
            let error = (analytic[row] - numeric[row]).abs() / scale.max(f64::MIN_POSITIVE);
            assert!(
                error < 2e-4,
                "{label}: d f[{row}] / d y[{column}]: analytic {} numeric {} (delta {delta})",
                analytic[row],
                numeric[row]
            );
        }
    }
}

#[test]
fn analytic_jacobians_match_finite_differences() {
    use shell_conveyor::model::hydraulics::Valve;
    let params = Params { i_a: 2e-4, ..full_dirty() };
    let valves = [
        ("moving", Valve { t0: 0.0, u0: 0.2, command: 1.0 }),
        ("open", Valve { t0: 0.0, u0: 1.0, command: 1.0 }),
        ("centred", Valve { t0: 0.0, u0: 0.0, command: 0.0 }),
    ];
    for (valve_label, valve) in valves {
        for (zone, phi) in [(0, 40.0), (0, 160.0), (0, 300.0), (1, 400.0)] {
            let label = format!("{valve_label}, zone {zone}, phi {phi}");
            let plant = Plant::new(params, Dof::One).unwrap();
            let mode = plant.mode_in_zone(zone, valve);
            let one = OneDof { plant, mode };
            check_jacobian(&one, 0.013, SVector::<f64, 4>::new(phi, 95.0, 2.3e6, 0.9e6), &format!("1-DOF {label}"));
            check_jacobian(
                &one,
                0.013,
                SVector::<f64, 4>::new(phi, 0.05, 0.61e6, 0.5995e6),
                &format!("1-DOF slow {label}"),
            );
            let plant = Plant::new(params, Dof::Two).unwrap();
            let two = TwoDof { plant, mode: plant.mode_in_zone(zone, valve) };
            let y = SVector::<f64, 6>::new(phi, 95.0, 2e-4, 0.3, 2.3e6, 0.9e6);
            check_jacobian(&two, 0.013, y, &format!("2-DOF {label}"));
        }
    }
}

/// Stopping at events (what FMI 3.0's early return uses) changes nothing of
/// the trajectory: the stops are the events a plain run reports, to the bit,
/// and the state at the end is the same; an event the integrator handled
/// ahead of a short stop time is still stopped at by the next call.
#[test]
fn advancing_to_events_stops_at_every_event_of_a_plain_run() {
    for dof in [Dof::One, Dof::Two] {
        let plant = Plant::new(full_dirty(), dof).unwrap();
        let mut plain = Simulation::new(plant, 0.0, 1e-6, 1.0);
        let mut expected = Vec::new();
        plain.advance_to(8.0, &mut |event| expected.push(event.time())).unwrap();
        let mut stopping = Simulation::new(plant, 0.0, 1e-6, 1.0);
        let mut stops = Vec::new();
        // Stop times just before each event: the integrator's step across
        // the stop time finds the event ahead of it; the next call must stop
        // there without stepping.
        let mut targets: Vec<f64> = expected.iter().flat_map(|&e| [e - 1e-7, e + 0.5]).collect();
        targets.push(8.0);
        let mut t: f64 = 0.0;
        for target in targets {
            if target <= t {
                continue;
            }
            let reached = stopping.advance_to_event(target, &mut |_| {}).unwrap();
            assert!(reached <= target && reached > t);
            if stopping.last_event_time() == Some(reached) {
                stops.push(reached);
            }
            t = reached;
        }
        assert!(stopping.integrator_time() >= 8.0);
        assert!(expected.len() >= 3, "{expected:?}");
        assert_eq!(stops, expected, "{dof:?}");
        assert_eq!(stopping.outputs().x_conv, plain.outputs().x_conv);
        assert_eq!(stopping.outputs().p1, plain.outputs().p1);
    }
}
