//! The whole system of model documentation §2.8 (MODEL.md §7): both
//! directions, the variable source, the hand crank and the normal force as
//! inputs, against mirror symmetry, algebraic balances, an energy balance
//! and the figures measured on an independent implementation.

mod common;

use common::{bisect, empty_clean, full_dirty};

use shell_conveyor::model::{Dof, Inputs, Outputs, Params, Plant};
use shell_conveyor::simulation::Simulation;

/// One sample of a run: time, the inputs in force after it, the outputs.
struct Sample {
    t: f64,
    inputs: Inputs,
    o: Outputs,
}

/// Runs with the inputs `schedule(t)` applied at each communication point
/// (every `h` seconds) up to `t_end`.
fn run(params: Params, dof: Dof, h: f64, t_end: f64, schedule: &dyn Fn(f64, Inputs) -> Inputs) -> Vec<Sample> {
    let plant = Plant::new(params, dof).unwrap();
    let inputs = schedule(0.0, Inputs::paper(&params));
    inputs.validate(&params).unwrap();
    let mut simulation = Simulation::with_inputs(plant, 0.0, 1e-8, inputs);
    let steps = (t_end / h).round() as usize;
    let mut out = vec![Sample { t: 0.0, inputs, o: simulation.outputs() }];
    for i in 1..=steps {
        let t = i as f64 * h;
        simulation.advance_to(t, &mut |_| {}).unwrap();
        let inputs = schedule(t, simulation.inputs());
        simulation.set_inputs(inputs);
        out.push(Sample { t, inputs, o: simulation.outputs() });
    }
    out
}

/// Engaged intervals (start, end) after `after`, from the sampled `engaged`.
fn passes_after(out: &[Sample], after: f64) -> Vec<(f64, f64)> {
    let mut intervals = Vec::new();
    let mut start = (out[0].t >= after && out[0].o.engaged).then_some(out[0].t);
    for pair in out.windows(2) {
        let (a, b) = (&pair[0], &pair[1]);
        if b.t <= after {
            continue;
        }
        if !a.o.engaged && b.o.engaged {
            start = Some(b.t);
        }
        if a.o.engaged && !b.o.engaged {
            if let Some(s) = start.take() {
                intervals.push((s, b.t));
            }
        }
    }
    intervals
}

fn flow(dp: f64, r: f64) -> f64 {
    dp.signum() * (dp.abs() / r).sqrt()
}

/// Forward steady state in the dwell with the valve open (no friction, no
/// hand torque): torque q(p1 − p2) = b_D ω, the outlet passes q ω less the
/// leakage of line 2, and line 1 receives the source's flow (the orifice
/// flow at the set pressure, at most `q_g_max`) less its leakage.
fn dwell_balance(p: &Params, pg_mean: f64, q_g_max: f64) -> (f64, f64, f64) {
    let q = p.v_g / (2.0 * std::f64::consts::PI);
    let pressures = |omega: f64| {
        let p2 = bisect(&|p2| q * omega - flow(p2 - p.p0, p.r2_open) - p.z2 * p2, p.p0, pg_mean);
        (p2 + p.b_d * omega / q, p2)
    };
    let omega = bisect(
        &|omega| {
            let (p1, _) = pressures(omega);
            flow(pg_mean - p1, p.r1_open).min(q_g_max) - q * omega - p.z1 * p1
        },
        1.0,
        1000.0,
    );
    let (p1, p2) = pressures(omega);
    (omega, p1, p2)
}

fn mean(samples: &[&Sample], f: fn(&Outputs) -> f64) -> f64 {
    samples.iter().map(|s| f(&s.o)).sum::<f64>() / samples.len() as f64
}

/// Samples in [from, to], for averages over whole ripple periods.
fn window(out: &[Sample], from: f64, to: f64) -> Vec<&Sample> {
    out.iter().filter(|s| s.t > from + 1e-9 && s.t <= to + 1e-9).collect()
}

const RIPPLE_PERIOD: f64 = 2.0 / 30.0;

#[test]
fn forward_then_backward_returns_to_the_start_in_both_models() {
    for dof in [Dof::One, Dof::Two] {
        let params = empty_clean();
        // MODEL.md §7.1: +1 for 5 s, −1 for 6 s, then 0.
        let command = |t: f64| {
            if t < 5.0 - 1e-9 {
                1.0
            } else if t < 11.0 - 1e-9 {
                -1.0
            } else {
                0.0
            }
        };
        let out = run(params, dof, 1e-3, 14.0, &|t, i| Inputs { valve_command: command(t), ..i });
        let at = |t: f64| &out.iter().find(|s| (s.t - t).abs() < 1e-9).unwrap().o;
        assert_eq!(at(4.9).passes, 1);
        assert!((at(4.9).x_conv - params.x_step()).abs() < 1e-9);
        let last = &out.last().unwrap().o;
        assert!(last.x_conv.abs() < 1e-9, "{dof:?}: x = {}", last.x_conv);
        assert_eq!(last.passes, 0, "{dof:?}");
        assert!(!last.engaged && last.valve_opening == 0.0);
        // The spool passes the centre 40 ms after the reversal and is fully
        // crossed 40 ms later.
        assert!(at(5.02).valve_opening > 0.0 && at(5.06).valve_opening < 0.0);
        assert_eq!(at(5.2).valve_opening, -1.0);
        // Going back, x falls monotonically apart from the braking swing.
        let back = passes_after(&out, 5.0);
        assert_eq!(back.len(), 1, "{dof:?}: {back:?}");
        let (start, end) = back[0];
        let engaged: Vec<_> = out.iter().filter(|s| s.t > start && s.t < end).collect();
        assert!(engaged.iter().all(|s| s.o.v_conv < 1e-4), "{dof:?}: the conveyor must run backwards");
        assert!(engaged.iter().all(|s| s.o.passes == 0), "the backward pass subtracts one on re-entry");
        let (omega_min, p2_max) = out
            .iter()
            .filter(|s| s.t > 5.0 && s.t < 6.0)
            .fold((f64::MAX, 0.0_f64), |(w, p), s| (w.min(s.o.omega1), p.max(s.o.p2)));
        let p_min = out.iter().map(|s| s.o.p1.min(s.o.p2)).fold(f64::MAX, f64::min);
        eprintln!(
            "{dof:?}: backward pass {start:.3} -> {end:.3} s, braking p2 max {p2_max:.4e} Pa, omega1 min {omega_min:.2} rad/s, x end {:.3e} m, p min {p_min:.3e}",
            last.x_conv
        );
        // MODEL.md §7.1, measured on an independent implementation.
        assert!((start - 6.81).abs() < 0.02 && (end - 10.06).abs() < 0.02, "{dof:?}: {start} -> {end}");
        assert!((p2_max - 3.8e6).abs() < 0.15e6, "{dof:?}: p2 max {p2_max}");
        assert!((omega_min + 140.0).abs() < 7.0, "{dof:?}: omega1 min {omega_min}");
        assert!(p_min > -1e3, "{dof:?}: no cavitation, p min {p_min}");
    }
}

/// With the start in the middle of the dwell, a backward run is the forward
/// run mirrored (x → −x, ω → −ω, p1 ↔ p2) exactly when the circuit is
/// symmetric: the supply path is R1 and the return path R2 in both
/// directions, Z1 = Z2, but C1 and C2 swap roles. So the mirror holds to
/// the integrator's accuracy with C2 = C1; with the paper's C1 ≠ C2 only
/// the pressure transients differ (steady states do not contain C).
#[test]
fn the_backward_run_mirrors_the_forward_run_where_the_circuit_is_symmetric() {
    let mid_dwell = std::f64::consts::FRAC_PI_2;
    for (symmetric, dof) in [(true, Dof::One), (true, Dof::Two), (false, Dof::One)] {
        let mut params = Params { alpha0: mid_dwell, ..full_dirty() };
        if symmetric {
            params.c2 = params.c1;
        }
        let t_end = 10.5;
        let forward = run(params, dof, 1e-3, t_end, &|_, i| Inputs { valve_command: 1.0, ..i });
        let backward = run(params, dof, 1e-3, t_end, &|_, i| Inputs { valve_command: -1.0, ..i });
        let (mut dx, mut domega, mut dp) = (0.0_f64, 0.0_f64, 0.0_f64);
        for (f, b) in forward.iter().zip(&backward) {
            dx = dx.max((f.o.x_conv + b.o.x_conv).abs());
            domega = domega.max((f.o.omega1 + b.o.omega1).abs());
            dp = dp.max((f.o.p1 - b.o.p2).abs()).max((f.o.p2 - b.o.p1).abs());
            // passes counts a forward pass on leaving the slot, a backward
            // one on re-entering it: they mirror in the dwell.
            if !f.o.engaged && !b.o.engaged {
                assert_eq!(f.o.passes, -b.o.passes, "t = {}", f.t);
            }
        }
        let (fp, bp) = (passes_after(&forward, 0.0), passes_after(&backward, 0.0));
        let duration = |p: &[(f64, f64)]| p[0].1 - p[0].0;
        eprintln!(
            "symmetric {symmetric}, {dof:?}: max |x_f + x_b| {dx:.2e} m, |w_f + w_b| {domega:.2e} rad/s, |p1_f - p2_b| {dp:.2e} Pa; pass {:.4} s vs {:.4} s",
            duration(&fp),
            duration(&bp)
        );
        assert_eq!(forward.last().unwrap().o.passes, 2);
        if symmetric {
            assert!(dx < 1e-6 && domega < 1e-2 && dp < 1e2, "{dof:?}: {dx} {domega} {dp}");
            assert!((duration(&fp) - duration(&bp)).abs() <= 2e-3);
        } else {
            // The start transient differs (line 2 is stiffer, C2 < C1) ...
            assert!(dp > 1e3, "C1 != C2 must show in the transient, max difference {dp} Pa");
            // ... the steady dwell after the second pass does not.
            let from = t_end - 3.0 * RIPPLE_PERIOD;
            let (f, b) = (window(&forward, from, t_end), window(&backward, from, t_end));
            assert!(f.iter().chain(&b).all(|s| !s.o.engaged));
            let (wf, wb) = (mean(&f, |o| o.omega1), mean(&b, |o| o.omega1));
            let (pf, pb) = (mean(&f, |o| o.p1), mean(&b, |o| o.p2));
            let (omega, p1, _) = dwell_balance(&params, params.pg_mean, f64::INFINITY);
            eprintln!("dwell: omega {wf} vs {wb} (balance {omega}), inlet {pf} vs {pb} (balance {p1})");
            assert!((wf + wb).abs() < 1e-5 * wf && (wf - omega).abs() < 1e-3 * omega, "{wf} vs {wb}");
            assert!((pf - pb).abs() < 1e-5 * pf && (pf - p1).abs() < 1e-3 * p1, "{pf} vs {pb}");
            assert!((duration(&fp) - duration(&bp)).abs() < 0.01 * duration(&fp));
        }
    }
}

/// Saturated source: line 1 receives exactly Q_G_max, so in the dwell
/// q·ω = Q_G_max − Z1·p1 with p1 = p2 + b_D·ω/q and p2 from the outlet.
#[test]
fn the_flow_limit_sets_the_motor_speed_and_is_never_exceeded() {
    for dof in [Dof::One, Dof::Two] {
        let params = empty_clean();
        let q_g_max = 4e-4;
        let out = run(params, dof, 1e-3, 6.0, &|_, i| Inputs { q_g_max, ..i });
        let (omega, p1, p2) = dwell_balance(&params, params.pg_mean, q_g_max);
        let q = params.v_g / (2.0 * std::f64::consts::PI);
        assert!((omega - (q_g_max - params.z1 * p1) / q).abs() < 1e-9 * omega);
        let last = &out.last().unwrap().o;
        assert!(!last.engaged);
        assert!((last.omega1 - omega).abs() < 1e-5 * omega, "{dof:?}: omega {} vs {omega}", last.omega1);
        assert!((last.p1 - p1).abs() < 1e-5 * p1 && (last.p2 - p2).abs() < 1e-5 * p2);
        assert_eq!(last.q_g, q_g_max, "saturated: the limit exactly");
        assert!(out.iter().all(|s| s.o.q_g <= q_g_max), "Q_G above Q_G_max");
        let pass = passes_after(&out, 0.0)[0];
        eprintln!(
            "{dof:?}: Q_G_max 4e-4: omega {:.3} (balance {omega:.3}, Q/q {:.3}), p1 {:.4e}, pass ends {:.4} s",
            last.omega1,
            q_g_max / q,
            last.p1,
            pass.1
        );
        // MODEL.md §7.2: 78.24 rad/s (78.54 less 0.30 for leakage), p1 near
        // 1.54 MPa, the pass ends at 4.314 s.
        assert!((last.omega1 - 78.24).abs() < 0.02 && (q_g_max / q - 78.54).abs() < 0.01);
        assert!((last.p1 - 1.54e6).abs() < 0.01e6);
        assert!((pass.1 - 4.314).abs() < 0.005, "pass ends {}", pass.1);
        // Unlimited, the demand is about 5.26e-4 m³/s.
        let free = run(params, dof, 1e-3, 4.0, &|_, i| i);
        let demand = q * free.last().unwrap().o.omega1;
        assert!((demand - 5.26e-4).abs() < 0.01e-4, "{demand}");
    }
}

/// Full, dirty conveyor with the source stepping 4.6 → 3.0 MPa at 1 s:
/// MODEL.md §7.2's figures, and the dwell settles on the balance at 3 MPa.
#[test]
fn a_source_pressure_step_settles_on_the_algebraic_balance() {
    let params = full_dirty();
    for dof in [Dof::One, Dof::Two] {
        let out =
            run(params, dof, 1e-3, 7.0, &|t, i| Inputs { pg_mean: if t < 1.0 - 1e-9 { 4.6e6 } else { 3.0e6 }, ..i });
        let pass = passes_after(&out, 0.0)[0];
        let omega_min = out.iter().filter(|s| s.t > 0.5 && s.t < pass.1).map(|s| s.o.omega1).fold(f64::MAX, f64::min);
        eprintln!("{dof:?}: pG step: pass ends {:.3} s, omega1 min {omega_min:.2}", pass.1);
        assert!((pass.1 - 4.63).abs() < 0.01, "{dof:?}: {}", pass.1);
        assert!((omega_min - 58.3).abs() < 0.3, "{dof:?}: {omega_min}");
        let (omega, p1, p2) = dwell_balance(&params, 3.0e6, f64::INFINITY);
        // The end of the dwell after the pass, before the next one.
        let next = out.iter().find(|s| s.t > pass.1 && s.o.engaged).map_or(7.0, |s| s.t - 1e-3);
        eprintln!("{dof:?}: pG step: next pass from {next:.3} s");
        let w = window(&out, next - 3.0 * RIPPLE_PERIOD, next);
        assert!(w.iter().all(|s| !s.o.engaged && s.o.pg < 3.01e6));
        for (name, got, want) in
            [("omega1", mean(&w, |o| o.omega1), omega), ("p1", mean(&w, |o| o.p1), p1), ("p2", mean(&w, |o| o.p2), p2)]
        {
            assert!((got - want).abs() < 1e-3 * want, "{dof:?}: {name} {got} vs {want}");
        }
    }
}

/// F_N ramping 1× → 2× over the pass: at every sample the torque balance of
/// eq. 8 holds with the friction of the current normal force,
/// M_Z = f·F_N(t)·i_const·i3·tanh(v/v_eps), and more normal force slows the pass.
#[test]
fn a_normal_force_ramp_enters_the_friction_torque() {
    let params = full_dirty();
    let ramp = |t: f64| params.f_n * (1.0 + (t / 3.0).min(1.0));
    let h = 1e-3;
    let out = run(params, Dof::One, h, 4.5, &|t, i| Inputs { f_n: ramp(t), ..i });
    for s in &out {
        let want = params.f * s.inputs.f_n * params.i_const() * s.o.i3 * (s.o.v_conv / params.v_eps).tanh();
        assert!((s.o.m_z - want).abs() <= 1e-12 * want.abs().max(1e-9), "t = {}: {} vs {want}", s.t, s.o.m_z);
        assert!((s.o.f_f - params.f * s.inputs.f_n).abs() < 1e-9);
    }
    // Eq. 8 from the outputs: I_M ω̇ + dir = M_M − M_Z − M_D, ω̇ by central
    // differences (F_N is constant within each communication step).
    let mut worst = 0.0_f64;
    for trio in out.windows(3).filter(|w| w[1].t > 0.2 && w[0].o.engaged && w[2].o.engaged) {
        let omega_dot = (trio[2].o.omega1 - trio[0].o.omega1) / (2.0 * h);
        let o = &trio[1].o;
        let residual = o.i_m * omega_dot + o.dir - (o.m_m - o.m_z - o.m_d);
        worst = worst.max(residual.abs() / o.m_m.abs());
    }
    assert!(worst < 2e-3, "torque balance residual {worst}");
    let constant = run(params, Dof::One, h, 4.5, &|_, i| i);
    let (ramped, plain) = (passes_after(&out, 0.0)[0].1, passes_after(&constant, 0.0)[0].1);
    assert!(ramped > plain + 0.05, "more friction must slow the pass: {ramped} vs {plain}");
}

/// Hand drive, valve at the centre, full dirty conveyor, M_hand = 40 N·m
/// (MODEL.md §7.3), with the energy balance of the 1-DOF model over the run:
/// crank work = friction + damping + hydraulic losses + Δ kinetic + Δ hydraulic
/// energy, where the hydraulic losses are those of the centre's orifices,
/// the leakage and the anti-cavitation valves (pressures relative to the tank).
#[test]
fn the_hand_crank_drives_the_conveyor_and_its_work_balances() {
    let params = full_dirty();
    let t_end = 60.0;
    let h = 1e-3;
    let hand = |m_hand: f64| move |_: f64, i: Inputs| Inputs { valve_command: 0.0, m_hand, ..i };
    let out = run(params, Dof::One, h, t_end, &hand(40.0));
    for s in &out {
        assert_eq!(s.o.omega_hand, s.o.omega1 / params.i_hand);
        assert_eq!(s.o.p_hand, 40.0 * s.o.omega_hand);
        assert_eq!(s.o.q_g, 0.0, "the centre blocks the source");
    }
    let passes = passes_after(&out, 0.0);
    let first_end = out.iter().find(|s| s.o.passes == 1).unwrap().t;
    let periods: Vec<f64> = passes.windows(2).map(|w| w[1].1 - w[0].1).collect();
    let steady = out.iter().filter(|s| s.t > first_end);
    let (w_min, w_max) = steady.clone().fold((f64::MAX, f64::MIN), |(a, b), s| (a.min(s.o.omega1), b.max(s.o.omega1)));
    let crank_mean = out.iter().map(|s| s.o.omega_hand).sum::<f64>() / out.len() as f64;
    let power_mean = out.iter().map(|s| s.o.p_hand).sum::<f64>() / out.len() as f64;
    let last = &out.last().unwrap().o;
    let p1_cranking = out.iter().filter(|s| s.t > first_end).map(|s| s.o.p1).fold(f64::MAX, f64::min);
    let p2_max = out.iter().map(|s| s.o.p2).fold(0.0, f64::max);
    eprintln!(
        "hand 40 N.m: first pass ends {first_end:.3} s, periods {periods:.3?} s, omega1 {w_min:.2}..{w_max:.2}, crank {:.2}..{:.2} mean {crank_mean:.2} rad/s, power {power_mean:.1} W, x(60) {:.4} m, passes {}, p1 min {p1_cranking:.3e}, p2 max {p2_max:.4e}",
        w_min / params.i_hand,
        w_max / params.i_hand,
        last.x_conv,
        last.passes
    );
    assert!((first_end - 9.37).abs() < 0.05, "{first_end}");
    assert!(periods.iter().all(|p| (p - 12.9).abs() < 0.1), "{periods:?}");
    assert!((w_min - 26.7).abs() < 0.3 && (w_max - 48.0).abs() < 0.3, "{w_min} {w_max}");
    assert!((crank_mean - 9.6).abs() < 0.1 && (power_mean - 384.0).abs() < 4.0);
    assert!((last.x_conv - 0.938).abs() < 0.002 && last.passes == 4);
    assert!((p2_max - 1.84e6).abs() < 0.03e6 && (-12e3..-8e3).contains(&p1_cranking), "{p2_max} {p1_cranking}");

    // The energy balance, integrated with the trapezoidal rule.
    let p = &params;
    let cav = |pressure: f64| p.g_cav * (-pressure).max(0.0);
    let losses = |o: &Outputs| {
        let (g1, g2) = (o.p1 - p.p0, o.p2 - p.p0);
        let orifices = -g1 * o.q1 + g2 * o.q2;
        let leakage = g1 * p.z1 * o.p1 + g2 * p.z2 * o.p2;
        let anti_cavitation = -g1 * cav(o.p1) - g2 * cav(o.p2);
        (o.m_z * o.omega1, o.m_d * o.omega1, orifices + leakage + anti_cavitation)
    };
    let (mut crank, mut friction, mut damping, mut hydraulic) = (0.0, 0.0, 0.0, 0.0);
    for pair in out.windows(2) {
        let (a, b) = (losses(&pair[0].o), losses(&pair[1].o));
        crank += 0.5 * h * (pair[0].o.p_hand + pair[1].o.p_hand);
        friction += 0.5 * h * (a.0 + b.0);
        damping += 0.5 * h * (a.1 + b.1);
        hydraulic += 0.5 * h * (a.2 + b.2);
    }
    let energy = |o: &Outputs| {
        let kinetic = 0.5 * o.i_m * o.omega1 * o.omega1;
        let stored = 0.5 * p.c1 * (o.p1 - p.p0).powi(2) + 0.5 * p.c2 * (o.p2 - p.p0).powi(2);
        kinetic + stored
    };
    let stored = energy(last) - energy(&out[0].o);
    let balance = crank - (friction + damping + hydraulic + stored);
    eprintln!("crank {crank:.2} J = friction {friction:.2} + damping {damping:.2} + hydraulic {hydraulic:.2} + stored {stored:.3}; residual {balance:.3e} J");
    assert!(friction > 0.0 && damping > 0.0 && hydraulic > 0.0);
    assert!(balance.abs() < 1e-5 * crank, "residual {balance} J of {crank} J");

    // The other way round: backwards, more slowly.
    let back = run(params, Dof::One, h, 30.0, &hand(-40.0));
    let b = &back.last().unwrap().o;
    let forward_at_30 = &out.iter().find(|s| (s.t - 30.0).abs() < 1e-9).unwrap().o;
    eprintln!("hand -40 N.m: x(30) {:.4} m, passes {}, forward x(30) {:.4}", b.x_conv, b.passes, forward_at_30.x_conv);
    assert!(b.x_conv < -params.x_step() && b.passes <= -1);
    assert!(back.iter().all(|s| s.o.v_conv < 1e-4));
    assert!(-b.x_conv < forward_at_30.x_conv, "backwards is slower");
}

/// The 2-DOF model under the crank: same crank speed relation and, with
/// its stiff shaft, the same motion as the 1-DOF model.
#[test]
fn the_hand_crank_moves_the_flexible_model_like_the_rigid_one() {
    let params = full_dirty();
    let hand = |_: f64, i: Inputs| Inputs { valve_command: 0.0, m_hand: 40.0, ..i };
    let one = run(params, Dof::One, 1e-2, 20.0, &hand);
    let two = run(params, Dof::Two, 1e-2, 20.0, &hand);
    for (a, b) in one.iter().zip(&two) {
        assert_eq!(b.o.omega_hand, b.o.omega1 / params.i_hand);
        assert!((a.o.x_conv - b.o.x_conv).abs() < 1e-4, "t = {}: {} vs {}", a.t, a.o.x_conv, b.o.x_conv);
        assert_eq!(a.o.passes, b.o.passes);
    }
}

/// Inputs at their start values reproduce the paper's scenario: setting
/// them explicitly changes nothing at all.
#[test]
fn inputs_at_their_start_values_leave_the_paper_scenario_alone() {
    for dof in [Dof::One, Dof::Two] {
        let params = full_dirty();
        let plant = Plant::new(params, dof).unwrap();
        let mut plain = Simulation::new(plant, 0.0, 1e-6, 1.0);
        let mut touched = Simulation::with_inputs(plant, 0.0, 1e-6, Inputs::paper(&params));
        for i in 1..=400 {
            let t = f64::from(i) * 1e-2;
            plain.advance_to(t, &mut |_| {}).unwrap();
            touched.set_inputs(Inputs::paper(&params));
            touched.advance_to(t, &mut |_| {}).unwrap();
            assert_eq!(plain.outputs(), touched.outputs(), "{dof:?} at {t}");
        }
        assert_eq!(plain.stats(), touched.stats(), "an unchanged input must not restart the integrator");
    }
}

/// The analytic Jacobian and ∂f/∂t against central differences for the
/// new branches: the crossed valve (moving and open), the saturated and
/// the smoothing band of the flow limit, the crank torque.
#[test]
fn analytic_jacobians_hold_for_the_crossed_valve_and_the_flow_limit() {
    use nalgebra::SVector;
    use shell_conveyor::model::hydraulics::Valve;
    use shell_conveyor::model::one_dof::OneDof;
    use shell_conveyor::model::two_dof::TwoDof;
    use shell_conveyor::solver::OdeSystem;

    fn check<const N: usize, S: OdeSystem<N>>(system: &S, t: f64, y: SVector<f64, N>, label: &str) {
        let (f, jacobian, dfdt) = system.rhs_and_jacobian(t, &y);
        assert_eq!(f, system.rhs(t, &y), "{label}");
        for column in 0..=N {
            let numeric = if column < N {
                let delta = 1e-6 * y[column].abs().max(1e-3);
                let (mut up, mut down) = (y, y);
                up[column] += delta;
                down[column] -= delta;
                (system.rhs(t, &up) - system.rhs(t, &down)) / (2.0 * delta)
            } else {
                (system.rhs(t + 1e-7, &y) - system.rhs(t - 1e-7, &y)) / 2e-7
            };
            let analytic: SVector<f64, N> = if column < N { jacobian.column(column).into() } else { dfdt };
            for row in 0..N {
                let scale = analytic[row].abs().max(numeric[row].abs()).max(1e-9 * jacobian.row(row).amax());
                let error = (analytic[row] - numeric[row]).abs() / scale.max(f64::MIN_POSITIVE);
                assert!(error < 2e-4, "{label}: d f[{row}]/d y[{column}]: {} vs {}", analytic[row], numeric[row]);
            }
        }
    }

    let params = Params { i_a: 2e-4, ..full_dirty() };
    let valves = [
        ("crossing", Valve { t0: 0.0, u0: 0.6, command: -1.0 }),
        ("backward moving", Valve { t0: 0.0, u0: -0.2, command: -1.0 }),
        ("backward open", Valve { t0: 0.0, u0: -1.0, command: -1.0 }),
    ];
    // Forward and backward states at which the supply flow is far below,
    // inside the smoothing band of, and above a limit of 4e-4 m³/s.
    // Open backwards: Q_or(pG(0.013) − 3 MPa, R1_open) = 4.1538e-4 m³/s.
    let limits = [("unlimited", 1.0), ("band", 4.154e-4), ("saturated", 4e-4)];
    for (valve_label, valve) in valves {
        for (limit_label, q_g_max) in limits {
            for (zone, phi) in [(0, 160.0), (1, 400.0)] {
                let label = format!("{valve_label}, {limit_label}, zone {zone}");
                let mut plant = Plant::new(params, Dof::One).unwrap();
                plant.set_inputs(Inputs { q_g_max, m_hand: 12.0, ..plant.inputs });
                let one = OneDof { plant, mode: plant.mode_in_zone(zone, valve) };
                let (p_fed, p_drained) = (3.0e6, 0.9e6);
                let (p1, p2) = if valve.side() == shell_conveyor::model::hydraulics::Side::Backward {
                    (p_drained, p_fed)
                } else {
                    (p_fed, p_drained)
                };
                check(&one, 0.013, SVector::<f64, 4>::new(phi, -95.0, p1, p2), &format!("1-DOF {label}"));
                let mut plant = Plant::new(params, Dof::Two).unwrap();
                plant.set_inputs(Inputs { q_g_max, m_hand: 12.0, ..plant.inputs });
                let two = TwoDof { plant, mode: plant.mode_in_zone(zone, valve) };
                check(&two, 0.013, SVector::<f64, 6>::new(phi, -95.0, -2e-4, -0.3, p1, p2), &format!("2-DOF {label}"));
            }
        }
    }
}
