//! Model Exchange through the C API: an importer of our own (classic RK4
//! with event iteration) against the co-simulation engine, directional
//! derivatives against finite differences, the event iteration's flags, and
//! bad calls.

mod common;

use common::*;
use fmi_sys::fmi2::*;

const NX: usize = 7;
const PHI1: usize = 0;
const OMEGA1: usize = 1;
const P1: usize = 2;
const TWIST_RATE: usize = 5;
const SPOOL: usize = 6;

const FULL_DIRTY: [(&str, f64); 3] = [("m_conveyor", 591.0), ("F_N", 5886.0), ("f", 4250.0 / 5886.0)];
const EMPTY_CLEAN: [(&str, f64); 3] = [("m_conveyor", 147.75), ("F_N", 1471.5), ("f", 100.0 / 1471.5)];

fn empty_event_info() -> fmi2EventInfo {
    fmi2EventInfo {
        newDiscreteStatesNeeded: 0,
        terminateSimulation: 0,
        nominalsOfContinuousStatesChanged: 0,
        valuesOfContinuousStatesChanged: 0,
        nextEventTimeDefined: 0,
        nextEventTime: 0.0,
    }
}

/// What an importer keeps of a Model Exchange instance.
struct Importer {
    slave: Slave,
    t: f64,
    next_time_event: Option<f64>,
    indicators: [f64; 2],
    events: usize,
    states_changed: usize,
}

impl Importer {
    fn new(name: &str, reals: &[(&str, f64)], dof: i32) -> Importer {
        let slave = Slave::exchange(name).initialise(reals, &[("dof", dof)], 1e-6);
        let mut importer =
            Importer { slave, t: 0.0, next_time_event: None, indicators: [0.0; 2], events: 0, states_changed: 0 };
        importer.event_iteration();
        importer.indicators = importer.indicators();
        importer
    }

    fn event_iteration(&mut self) -> fmi2EventInfo {
        let mut info = fmi2EventInfo {
            newDiscreteStatesNeeded: 1,
            terminateSimulation: 0,
            nominalsOfContinuousStatesChanged: 0,
            valuesOfContinuousStatesChanged: 0,
            nextEventTimeDefined: 0,
            nextEventTime: 0.0,
        };
        // SAFETY: live instance, valid out pointer.
        unsafe {
            assert_eq!(self.slave.lib.fmi2NewDiscreteStates(self.slave.c, &mut info), OK);
            assert_eq!(self.slave.lib.fmi2EnterContinuousTimeMode(self.slave.c), OK);
        }
        assert_eq!(info.newDiscreteStatesNeeded, 0, "one pass settles the discrete states");
        self.next_time_event = (info.nextEventTimeDefined != 0).then_some(info.nextEventTime);
        self.states_changed += usize::from(info.valuesOfContinuousStatesChanged != 0);
        info
    }

    fn states(&self) -> [f64; NX] {
        let mut x = [f64::NAN; NX];
        // SAFETY: live instance, array of NX.
        assert_eq!(unsafe { self.slave.lib.fmi2GetContinuousStates(self.slave.c, x.as_mut_ptr(), NX) }, OK);
        x
    }

    fn indicators(&self) -> [f64; 2] {
        let mut z = [f64::NAN; 2];
        // SAFETY: live instance, array of 2.
        assert_eq!(unsafe { self.slave.lib.fmi2GetEventIndicators(self.slave.c, z.as_mut_ptr(), 2) }, OK);
        z
    }

    fn derivatives_at(&self, t: f64, x: &[f64; NX]) -> [f64; NX] {
        let mut dx = [f64::NAN; NX];
        // SAFETY: live instance, arrays of NX.
        unsafe {
            assert_eq!(self.slave.lib.fmi2SetTime(self.slave.c, t), OK);
            assert_eq!(self.slave.lib.fmi2SetContinuousStates(self.slave.c, x.as_ptr(), NX), OK);
            assert_eq!(self.slave.lib.fmi2GetDerivatives(self.slave.c, dx.as_mut_ptr(), NX), OK);
        }
        dx
    }

    /// One classic Runge-Kutta step of at most h, ending on a time event;
    /// an event iteration when an indicator changed sign or a time event is due.
    fn step(&mut self, h: f64) {
        let mut h = h;
        let mut time_event = false;
        if let Some(te) = self.next_time_event {
            if te <= self.t + h {
                h = te - self.t;
                time_event = true;
            }
        }
        let (t, x) = (self.t, self.states());
        let add = |a: &[f64; NX], k: &[f64; NX], f: f64| -> [f64; NX] { std::array::from_fn(|i| a[i] + f * k[i]) };
        let k1 = self.derivatives_at(t, &x);
        let k2 = self.derivatives_at(t + h / 2.0, &add(&x, &k1, h / 2.0));
        let k3 = self.derivatives_at(t + h / 2.0, &add(&x, &k2, h / 2.0));
        let k4 = self.derivatives_at(t + h, &add(&x, &k3, h));
        let x1: [f64; NX] = std::array::from_fn(|i| x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
        self.t = if time_event { self.next_time_event.unwrap() } else { t + h };
        self.derivatives_at(self.t, &x1);
        let z = self.indicators();
        let crossed = z.iter().zip(self.indicators).any(|(now, before)| (*now < 0.0) != (before < 0.0));
        if crossed || time_event {
            // SAFETY: live instance.
            assert_eq!(unsafe { self.slave.lib.fmi2EnterEventMode(self.slave.c) }, OK);
            self.event_iteration();
            self.events += 1;
        }
        self.indicators = self.indicators();
    }
}

impl Importer {
    /// fmi2CompletedIntegratorStep: does the FMU ask for an event now?
    fn completed_step_wants_event(&self) -> bool {
        let (mut enter, mut terminate) = (0, 0);
        // SAFETY: live instance, valid out pointers.
        let status = unsafe { self.slave.lib.fmi2CompletedIntegratorStep(self.slave.c, 1, &mut enter, &mut terminate) };
        assert_eq!(status, OK);
        assert_eq!(terminate, 0);
        enter != 0
    }
}

#[test]
fn a_valve_command_set_in_continuous_time_mode_is_held_and_applied_at_the_next_step_end() {
    let t_open = 0.04;
    let mut me = Importer::new("me-held-command", &EMPTY_CLEAN, 1);
    let h = 1e-4;
    for _ in 0..1000 {
        me.step(h);
        assert!(!me.completed_step_wants_event(), "no event is asked for without a held command");
    }
    assert_eq!(me.slave.real("valve_opening"), 1.0, "the spool rests fully open");
    // Tools set discrete inputs in Continuous-Time Mode too.
    assert_eq!(me.slave.set_real("valve_command", 0.0), OK);
    assert_eq!(me.slave.real("valve_command"), 0.0, "the held command is what the input reads");
    let dx = me.derivatives_at(me.t, &me.states());
    assert_eq!(dx[SPOOL], 0.0, "held: the spool does not move before the event");
    assert!(me.completed_step_wants_event(), "the step end asks for the event that applies it");
    // SAFETY: live instance.
    assert_eq!(unsafe { me.slave.lib.fmi2EnterEventMode(me.slave.c) }, OK);
    me.event_iteration();
    let t_event = me.t;
    assert!(!me.completed_step_wants_event());
    assert!(me.next_time_event.is_some_and(|t| (t - (t_event + t_open)).abs() < 1e-12), "the spool's kink");
    // The spool closes at the rate 1/t_open from the event on.
    for _ in 0..200 {
        me.step(h);
    }
    let opening = 1.0 - (me.t - t_event) / t_open;
    assert!((me.slave.real("valve_opening") - opening).abs() < 1e-9, "{} vs {opening}", me.slave.real("valve_opening"));
    // The same as a command set in Event Mode at that time, bit for bit.
    let mut reference = Importer::new("me-event-command", &EMPTY_CLEAN, 1);
    for _ in 0..1000 {
        reference.step(h);
    }
    // SAFETY: live instance.
    assert_eq!(unsafe { reference.slave.lib.fmi2EnterEventMode(reference.slave.c) }, OK);
    assert_eq!(reference.slave.set_real("valve_command", 0.0), OK);
    reference.event_iteration();
    for _ in 0..200 {
        reference.step(h);
    }
    assert_eq!(me.states(), reference.states());
}

fn co_simulation_end(name: &str, reals: &[(&str, f64)], dof: i32, t_end: f64) -> Slave {
    let mut slave = Slave::initialised(name, reals, &[("dof", dof)], 1e-10);
    assert_eq!(slave.step(t_end), OK);
    slave
}

#[test]
fn an_own_rk4_importer_reproduces_the_co_simulation_run() {
    for (case, reals) in [("empty_clean", EMPTY_CLEAN), ("full_dirty", FULL_DIRTY)] {
        let mut me = Importer::new(&format!("me-rk4-{case}"), &reals, 1);
        let h: f64 = 1e-4;
        let mut pass_end = None;
        while me.t < 4.0 - 1e-12 {
            me.step(h.min(4.0 - me.t));
            if pass_end.is_none() && me.slave.integer("passes") == 1 {
                pass_end = Some(me.t);
            }
        }
        let cs = co_simulation_end(&format!("cs-tight-{case}"), &reals, 1, 4.0);
        let x_step = cs.real("x_step");
        // The dwell holds the conveyor exactly: the rest position is geometry.
        assert!((me.slave.real("x_conv") - x_step).abs() < 1e-12, "{case}");
        assert_eq!(me.slave.integer("passes"), 1, "{case}");
        for (name, scale) in [("omega1", 100.0), ("p1", 2e6), ("p2", 2e6), ("phi1", 600.0)] {
            let (a, b) = (me.slave.real(name), cs.real(name));
            assert!((a - b).abs() < 1e-6 * scale, "{case} {name}: ME {a} against CS {b}");
        }
        // Edges are found at step ends: the pass ends within one step of the
        // co-simulation's located edge (read off its event log).
        let pass_end = pass_end.expect("the pass ends before 4 s");
        assert!(me.events >= 2, "{case}: spool kink and the pass end, {} events", me.events);
        let cs_pass_end = pass_end_of(&format!("cs-log-{case}"), &reals);
        assert!((pass_end - cs_pass_end).abs() <= h * 1.0001, "{case}: ME {pass_end} s, CS {cs_pass_end} s");
    }
}

/// The pass end as the co-simulation engine locates it.
fn pass_end_of(name: &str, reals: &[(&str, f64)]) -> f64 {
    let slave = Slave::new(name);
    let category = std::ffi::CString::new("logEvents").unwrap();
    let categories = [category.as_ptr()];
    // SAFETY: live instance, one valid category string.
    assert_eq!(unsafe { slave.lib.fmi2SetDebugLogging(slave.c, 1, 1, categories.as_ptr()) }, OK);
    let mut slave = slave.initialise(reals, &[("dof", 1)], 1e-10);
    assert_eq!(slave.step(4.0), OK);
    let line = slave.log().into_iter().find(|l| l.contains("leaves the cross")).expect("a pass-end event");
    line.split_whitespace().nth(2).unwrap().parse().unwrap()
}

#[test]
fn directional_derivatives_match_finite_differences_of_the_derivatives() {
    for dof in [1, 2] {
        // A mid-pass state of the co-simulation, loaded into a ME instance.
        let cs = co_simulation_end(&format!("dd-cs-{dof}"), &FULL_DIRTY, dof, 1.7);
        let names = ["phi1", "omega1", "p1", "p2", "shaft_twist", "shaft_twist_rate", "valve_opening"];
        let x: [f64; NX] = std::array::from_fn(|i| cs.real(names[i]));
        let me = Importer::new(&format!("dd-me-{dof}"), &FULL_DIRTY, dof);
        let t = 1.7;
        me.derivatives_at(t, &x);
        let states: Vec<u32> = names.iter().map(|n| vr(n)).collect();
        let derivatives: Vec<u32> = names.iter().map(|n| vr(&format!("der({n})"))).collect();
        let nominal: [f64; NX] = [1.0, 1.0, 1e5, 1e5, 1e-6, 1e-4, 1.0];
        for (j, &known) in states.iter().enumerate() {
            if dof == 1 && (j == 4 || j == 5) {
                continue;
            }
            let mut column = [f64::NAN; NX];
            // SAFETY: live instance; arrays of the stated lengths.
            let status = unsafe {
                me.slave.lib.fmi2GetDirectionalDerivative(
                    me.slave.c,
                    derivatives.as_ptr(),
                    NX,
                    &known,
                    1,
                    &1.0,
                    column.as_mut_ptr(),
                )
            };
            assert_eq!(status, OK);
            let h = 1e-6 * nominal[j].max(x[j].abs() * 1e-3);
            let (mut up, mut down) = (x, x);
            up[j] += h;
            down[j] -= h;
            let (f_up, f_down) = (me.derivatives_at(t, &up), me.derivatives_at(t, &down));
            for i in 0..NX {
                let difference = (f_up[i] - f_down[i]) / (2.0 * h);
                let scale = difference.abs().max(column[i].abs()).max(1e-9);
                assert!(
                    (column[i] - difference).abs() <= 1e-4 * scale,
                    "dof {dof}: d der({})/d {} = {} analytic, {difference} by differences",
                    names[i],
                    names[j],
                    column[i]
                );
            }
            me.derivatives_at(t, &x);
        }
        // A continuous input: the crank torque reaches the motor shaft through
        // the gearing, d der(omega1) / d M_hand = 1/(i_hand·I_M) (dof 1).
        if dof == 1 {
            let mut slope = f64::NAN;
            // SAFETY: live instance; one-element arrays.
            let status = unsafe {
                me.slave.lib.fmi2GetDirectionalDerivative(
                    me.slave.c,
                    &vr("der(omega1)"),
                    1,
                    &vr("M_hand"),
                    1,
                    &1.0,
                    &mut slope,
                )
            };
            assert_eq!(status, OK);
            let expected = 1.0 / (me.slave.real("i_hand") * me.slave.real("I_M"));
            assert!((slope - expected).abs() < 1e-6 * expected, "{slope} against 1/(i_hand I_M) = {expected}");
        }
        // An output along a direction: x_conv moves with phi1 as v/omega.
        let mut dx_conv = f64::NAN;
        // SAFETY: live instance; one-element arrays.
        let status = unsafe {
            me.slave.lib.fmi2GetDirectionalDerivative(me.slave.c, &vr("x_conv"), 1, &states[0], 1, &1.0, &mut dx_conv)
        };
        assert_eq!(status, OK);
        if dof == 1 {
            let ratio = me.slave.real("v_conv") / me.slave.real("omega1");
            assert!((dx_conv - ratio).abs() < 1e-6 * ratio.abs(), "{dx_conv} against v/omega {ratio}");
        }
    }
}

#[test]
fn the_event_iteration_reports_changed_states_and_spool_kinks_not_one_dof_zone_changes() {
    let mut me = Importer::new("flags", &EMPTY_CLEAN, 1);
    assert_eq!(me.next_time_event, Some(0.04), "the spool opens in t_open from t = 0");
    assert_eq!(me.states_changed, 0);
    // Perturb the spool state: at the kink it is reset to the command exactly.
    while me.t < 0.03 {
        me.step(1e-3);
    }
    let mut x = me.states();
    x[SPOOL] -= 1e-3;
    me.derivatives_at(me.t, &x);
    while me.next_time_event.is_some() {
        me.step(1e-3);
    }
    assert_eq!(me.states()[SPOOL], 1.0);
    assert_eq!(me.states_changed, 1, "the reset of the spool is reported");
    // 1-DOF zone edges change the mode, never the states or the right-hand side.
    let before = me.states_changed;
    while me.t < 4.0 {
        me.step(1e-3);
    }
    assert_eq!(me.slave.integer("passes"), 1);
    assert_eq!(me.states_changed, before);
    assert!(me.next_time_event.is_none(), "the spool rests at its command");
}

/// An event iteration at time t with the states x; its valuesOfContinuousStatesChanged.
fn event_at(me: &mut Importer, t: f64, x: &[f64; NX]) -> bool {
    me.derivatives_at(t, x);
    // SAFETY: live instance.
    assert_eq!(unsafe { me.slave.lib.fmi2EnterEventMode(me.slave.c) }, OK);
    me.event_iteration().valuesOfContinuousStatesChanged != 0
}

#[test]
fn at_a_pass_end_the_two_dof_right_hand_side_jumps_and_the_integrator_is_told_to_restart() {
    // The cross side's acceleration i13·i3'·omega1² is part of
    // der(shaft_twist_rate); i3' (eq. 4) jumps to 0 where the roller leaves.
    let (mu, alpha_e, i13, omega) = (2.0f64, std::f64::consts::FRAC_PI_3, 1.0 / 160.0, 100.0);
    let di3 = mu * alpha_e.sin() * (1.0 - mu * mu) / (mu * mu - 2.0 * mu * alpha_e.cos() + 1.0).powi(2);
    let expected_jump = i13 * di3 * omega * omega;
    for dof in [1, 2] {
        let mut me = Importer::new(&format!("pass-end-{dof}"), &FULL_DIRTY, dof);
        let mut x = me.states();
        x[SPOOL] = 1.0;
        x[OMEGA1] = omega;
        x[PHI1] = 300.0;
        assert!(event_at(&mut me, 0.5, &x), "the spool's kink: der(valve_opening) jumps to 0");
        me.derivatives_at(0.5, &x);
        x[PHI1] += me.indicators()[1]; // onto the upper edge of the engagement
        loop {
            me.derivatives_at(0.5, &x);
            if me.indicators()[1] < 0.0 {
                break;
            }
            x[PHI1] = x[PHI1].next_up();
        }
        // Just past the edge: the old zone's formulas, then the new one's.
        let before = me.derivatives_at(0.5, &x);
        let restart = event_at(&mut me, 0.5, &x);
        assert_eq!(me.slave.integer("passes"), 1);
        let after = me.derivatives_at(0.5, &x);
        let jump: [f64; NX] = std::array::from_fn(|i| before[i] - after[i]);
        if dof == 2 {
            assert!((jump[TWIST_RATE] - expected_jump).abs() < 1e-9 * expected_jump.abs(), "{jump:?}");
            assert!(restart, "a multistep integrator must not carry its history across the jump");
        } else {
            assert!(jump.iter().all(|d| d.abs() < 1e-9), "1-DOF stays continuous: {jump:?}");
            assert!(!restart, "nothing jumps, nothing to restart");
        }
        assert!(jump[..TWIST_RATE].iter().chain(&jump[TWIST_RATE + 1..]).all(|d| d.abs() < 1e-9), "{jump:?}");
    }
}

#[test]
fn a_step_far_across_edges_lands_in_the_zone_of_the_angle() {
    let me = Importer::new("far-step", &EMPTY_CLEAN, 1);
    let per_pass = 160.0 * std::f64::consts::PI;
    for (i, (fraction, passes, engaged)) in [(2.5, 2, true), (2.8, 3, false), (-0.2, 0, false)].into_iter().enumerate()
    {
        let mut x = me.states();
        x[PHI1] = fraction * per_pass;
        x[SPOOL] = 1.0;
        me.derivatives_at(0.5, &x);
        // SAFETY: live instance, valid out pointer.
        let mut info = unsafe { std::mem::zeroed::<fmi2EventInfo>() };
        // SAFETY: live instances; NULL and short arrays are checked by the FMU before use.
        unsafe {
            assert_eq!(me.slave.lib.fmi2EnterEventMode(me.slave.c), OK);
            assert_eq!(me.slave.lib.fmi2NewDiscreteStates(me.slave.c, &mut info), OK);
            assert_eq!(me.slave.lib.fmi2EnterContinuousTimeMode(me.slave.c), OK);
        }
        assert_eq!(me.slave.integer("passes"), passes, "phi1 = {fraction} passes");
        let mut flag = -1;
        // SAFETY: one-element arrays.
        unsafe { me.slave.lib.fmi2GetBoolean(me.slave.c, &vr("engaged"), 1, &mut flag) };
        assert_eq!(flag != 0, engaged, "phi1 = {fraction} passes");
        assert!(me.indicators().iter().all(|&z| z >= 0.0), "inside the new zone");
        // Only the first event passes the spool's kink (der(valve_opening)
        // jumps there); the 1-DOF zone changes keep the right-hand side continuous.
        assert_eq!(info.valuesOfContinuousStatesChanged != 0, i == 0);
    }
}

#[test]
fn an_event_exactly_on_an_edge_follows_the_motion() {
    // An importer's root finder may stop with the angle exactly on the edge:
    // going back through the start edge leads into the dwell before it.
    let me = Importer::new("on-edge", &EMPTY_CLEAN, 1);
    let mut x = me.states();
    x[SPOOL] = 1.0;
    me.derivatives_at(0.5, &x);
    // The angle of the lower edge of the start zone, to the last bit.
    x[PHI1] -= me.indicators()[0];
    loop {
        me.derivatives_at(0.5, &x);
        if me.indicators()[0] <= 0.0 {
            break;
        }
        x[PHI1] = x[PHI1].next_down();
    }
    for (omega, passes, engaged) in [(5.0, 0, true), (-5.0, 0, false)] {
        x[1] = omega;
        me.derivatives_at(0.5, &x);
        let mut info = empty_event_info();
        // SAFETY: live instance, valid out pointer.
        unsafe {
            assert_eq!(me.slave.lib.fmi2EnterEventMode(me.slave.c), OK);
            assert_eq!(me.slave.lib.fmi2NewDiscreteStates(me.slave.c, &mut info), OK);
            assert_eq!(me.slave.lib.fmi2EnterContinuousTimeMode(me.slave.c), OK);
        }
        let mut flag = -1;
        // SAFETY: one-element arrays.
        unsafe { me.slave.lib.fmi2GetBoolean(me.slave.c, &vr("engaged"), 1, &mut flag) };
        assert_eq!((me.slave.integer("passes"), flag != 0), (passes, engaged), "omega1 = {omega} at phi1 = 0");
        assert!(me.indicators().iter().all(|&z| z >= 0.0));
    }
}

#[test]
fn saved_states_restore_the_model_exchange_instance_exactly() {
    let mut me = Importer::new("me-state", &FULL_DIRTY, 2);
    while me.t < 1.0 {
        me.step(1e-5);
    }
    let state = me.slave.get_state();
    let bytes = me.slave.serialize(state);
    let (t, x) = (me.t, me.states());
    let reference = me.derivatives_at(t, &x);
    for _ in 0..100 {
        me.step(1e-5);
    }
    let later = me.states();
    assert_eq!(me.slave.set_state(state), OK);
    assert_eq!(me.states(), x);
    let mut other = Importer::new("me-state-copy", &EMPTY_CLEAN, 1);
    let (status, restored) = other.slave.deserialize(&bytes);
    assert_eq!(status, OK);
    assert_eq!(other.slave.set_state(restored), OK);
    assert_eq!(other.derivatives_at(t, &x), reference);
    other.t = t;
    other.next_time_event = None;
    other.indicators = other.indicators();
    for _ in 0..100 {
        other.step(1e-5);
    }
    assert_eq!(other.states(), later, "the restored copy continues bit-identically");
    other.slave.free_state(restored);
    me.slave.free_state(state);
}

#[test]
fn model_exchange_bad_calls_answer_error_with_a_reason() {
    let lib = library();
    let mut x = [0.0; NX];
    let mut z = [0.0; 2];
    // Wrong mode: before initialization there are no derivatives.
    let me = Slave::exchange("me-bad-mode");
    // SAFETY: live instance, arrays of the stated length.
    unsafe {
        assert_eq!(lib.fmi2GetDerivatives(me.c, x.as_mut_ptr(), NX), ERROR, "{:?}", me.log());
    }
    assert!(me.last_log().contains("fmi2GetDerivatives: illegal call sequence: not allowed in the Instantiated state"));
    // Co-simulation calls on a Model Exchange instance, and the reverse.
    let me = Slave::exchange("me-dostep").initialise(&[], &[], 1e-6);
    // SAFETY: live instances.
    unsafe {
        assert_eq!(lib.fmi2DoStep(me.c, 0.0, 1e-3, 1), ERROR);
    }
    assert!(me.last_log().contains("fmi2DoStep: not a function of Model Exchange"), "{}", me.last_log());
    let cs = Slave::initialised("cs-getderivatives", &[], &[], 1e-6);
    // SAFETY: live instance, arrays of the stated length.
    unsafe {
        assert_eq!(lib.fmi2GetDerivatives(cs.c, x.as_mut_ptr(), NX), ERROR);
    }
    assert!(cs.last_log().contains("not a function of Co-Simulation"), "{}", cs.last_log());

    let fresh = || {
        let mut me = Importer::new("me-bad", &EMPTY_CLEAN, 2);
        me.slave.name = "me-bad".into();
        me
    };
    let expect = |me: &Importer, status: fmi2Status, words: &[&str]| {
        assert_eq!(status, ERROR, "{words:?}");
        let line = me.slave.last_log();
        assert!(words.iter().all(|w| line.contains(w)), "{line:?} should name {words:?}");
    };
    let me = fresh();
    // SAFETY: live instances; NULL and short arrays are checked by the FMU before use.
    expect(&me, unsafe { lib.fmi2GetDerivatives(me.slave.c, std::ptr::null_mut(), NX) }, &["derivatives", "NULL"]);
    let me = fresh();
    // SAFETY: live instances; NULL and short arrays are checked by the FMU before use.
    expect(&me, unsafe { lib.fmi2GetContinuousStates(me.slave.c, x.as_mut_ptr(), 5) }, &["nx = 5", "7"]);
    let me = fresh();
    // SAFETY: live instances; NULL and short arrays are checked by the FMU before use.
    expect(&me, unsafe { lib.fmi2GetEventIndicators(me.slave.c, z.as_mut_ptr(), 3) }, &["ni = 3", "2"]);
    let me = fresh();
    let mut bad = me.states();
    bad[P1] = f64::NAN;
    // SAFETY: live instances; NULL and short arrays are checked by the FMU before use.
    expect(&me, unsafe { lib.fmi2SetContinuousStates(me.slave.c, bad.as_ptr(), NX) }, &["state 2 (p1)", "NaN"]);
    let me = fresh();
    bad[P1] = f64::INFINITY;
    // SAFETY: live instances; NULL and short arrays are checked by the FMU before use.
    expect(&me, unsafe { lib.fmi2SetContinuousStates(me.slave.c, bad.as_ptr(), NX) }, &["p1", "inf"]);
    let me = fresh();
    // SAFETY: live instances; NULL and short arrays are checked by the FMU before use.
    expect(&me, unsafe { lib.fmi2SetTime(me.slave.c, f64::NAN) }, &["time = NaN"]);
    let me = fresh();
    // SAFETY: live instances; NULL and short arrays are checked by the FMU before use.
    expect(&me, unsafe { lib.fmi2NewDiscreteStates(me.slave.c, std::ptr::null_mut()) }, &["fmi2EventInfo", "NULL"]);
    let me = fresh();
    let known = vr("valve_command");
    let mut out = 0.0;
    // SAFETY: live instances; NULL and short arrays are checked by the FMU before use.
    let status = unsafe { lib.fmi2GetDirectionalDerivative(me.slave.c, &vr("der(p1)"), 1, &known, 1, &1.0, &mut out) };
    expect(&me, status, &["valve_command", "neither a continuous state nor a continuous input"]);
    // After an error only the standard's calls work, and reset recovers.
    // SAFETY: live instances; NULL and short arrays are checked by the FMU before use.
    unsafe {
        assert_eq!(lib.fmi2EnterContinuousTimeMode(me.slave.c), ERROR);
        assert_eq!(lib.fmi2Reset(me.slave.c), OK);
        assert_eq!(lib.fmi2GetNominalsOfContinuousStates(me.slave.c, x.as_mut_ptr(), NX), OK);
    }
    assert_eq!(x[P1], 1e5);

    // A state of one interface refused by the other, as a pointer and as bytes.
    let me = fresh();
    let cs = Slave::initialised("cs-state", &[], &[], 1e-6);
    let cs_state = cs.get_state();
    let me_state = me.slave.get_state();
    let cs_bytes = cs.serialize(cs_state);
    let me_bytes = me.slave.serialize(me_state);
    let mut me_slave = Importer::new("me-foreign", &EMPTY_CLEAN, 1).slave;
    assert_eq!(me_slave.set_state(cs_state), ERROR);
    assert!(me_slave.last_log().contains("the state is of a Co-Simulation instance; this instance is Model Exchange"));
    let mut cs2 = Slave::initialised("cs-foreign", &[], &[], 1e-6);
    assert_eq!(cs2.set_state(me_state), ERROR);
    assert!(cs2.last_log().contains("the state is of a Model Exchange instance; this instance is Co-Simulation"));
    let cs3 = Slave::initialised("cs-foreign-bytes", &[], &[], 1e-6);
    assert_eq!(cs3.deserialize(&me_bytes).0, ERROR);
    assert!(cs3.last_log().contains("Model Exchange instance"));
    let me2 = Importer::new("me-foreign-bytes", &EMPTY_CLEAN, 1);
    assert_eq!(me2.slave.deserialize(&cs_bytes).0, ERROR);
    assert!(me2.slave.last_log().contains("Co-Simulation instance"));
    cs.free_state(cs_state);
    me.slave.free_state(me_state);
}

#[test]
fn fuzz_random_model_exchange_call_sequences_never_crash() {
    let mut random = Random(0x9e37_79b9_7f4a_7c15);
    let vrs: Vec<u32> =
        shell_conveyor::variables::VARIABLES.iter().map(|v| v.vr).chain([0, 77, 4000, u32::MAX]).collect();
    let values = [0.0, 1.0, -1.0, 0.5, 1e-3, 1e300, -1e300, f64::NAN, f64::INFINITY, 6.0, 2.0, 600.0];
    for _ in 0..20 {
        let slave = Slave::exchange("fuzz-me");
        let mut states = Vec::new();
        for _ in 0..300 {
            let vr = vrs[random.below(vrs.len() as u64) as usize];
            let value = values[random.below(values.len() as u64) as usize];
            let n = [0, 1, 2, 5, NX, NX + 1][random.below(6) as usize];
            let mut buffer = [value; NX + 1];
            let (lib, c) = (slave.lib, slave.c);
            let mut info = fmi2EventInfo {
                newDiscreteStatesNeeded: 0,
                terminateSimulation: 0,
                nominalsOfContinuousStatesChanged: 0,
                valuesOfContinuousStatesChanged: 0,
                nextEventTimeDefined: 0,
                nextEventTime: 0.0,
            };
            // SAFETY: valid pointers, arrays of at least n elements and a
            // live instance; the library must answer any order and value.
            // SAFETY: live instances; NULL and short arrays are checked by the FMU before use.
            let status = unsafe {
                match random.below(16) {
                    0 => lib.fmi2SetupExperiment(c, 1, value, 0.0, 0, 0.0),
                    1 => lib.fmi2EnterInitializationMode(c),
                    2 => lib.fmi2ExitInitializationMode(c),
                    3 => lib.fmi2SetReal(c, &vr, 1, &value),
                    4 => lib.fmi2GetReal(c, &vr, 1, &mut 0.0),
                    5 => lib.fmi2EnterEventMode(c),
                    6 => lib.fmi2NewDiscreteStates(c, &mut info),
                    7 => lib.fmi2EnterContinuousTimeMode(c),
                    8 => lib.fmi2SetTime(c, value),
                    9 => lib.fmi2SetContinuousStates(c, buffer.as_ptr(), n),
                    10 => lib.fmi2GetDerivatives(c, buffer.as_mut_ptr(), n),
                    11 => lib.fmi2GetEventIndicators(c, buffer.as_mut_ptr(), n),
                    12 => {
                        let mut state = std::ptr::null_mut();
                        let status = lib.fmi2GetFMUstate(c, &mut state);
                        if status == OK {
                            states.push(state);
                        }
                        status
                    }
                    13 => match states.last() {
                        Some(&state) => lib.fmi2SetFMUstate(c, state),
                        None => lib.fmi2SetFMUstate(c, std::ptr::null_mut()),
                    },
                    14 => lib.fmi2Terminate(c),
                    _ => lib.fmi2Reset(c),
                }
            };
            assert!([OK, WARNING, DISCARD, ERROR].contains(&status), "status {status}");
        }
        for state in states {
            slave.free_state(state);
        }
    }
}
