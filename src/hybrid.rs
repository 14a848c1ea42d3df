//! The model as a hybrid ODE for an integrator outside the FMU (what Model
//! Exchange needs): one continuous-state layout for both models, the zone
//! edges as event indicators, the spool's kinks as time events, and the
//! discrete update at an event. Like the simulation, it knows nothing about
//! FMI; it is a `Copy` value, so saving it is exact.
//!
//! The layout holds the 2-DOF states and the spool opening for either model:
//! with `dof = 1` the shaft twist and its rate are not part of the model;
//! they stay 0 with zero derivative.

use nalgebra::{SMatrix, SVector};

use crate::model::hydraulics::Valve;
use crate::model::one_dof::OneDof;
use crate::model::two_dof::TwoDof;
use crate::model::{Dof, Inputs, Mode, Outputs, Plant};
use crate::solver::OdeSystem;

/// Number of continuous states.
pub const NX: usize = 7;
/// Number of event indicators: the lower and the upper zone edge.
pub const NZ: usize = 2;

pub const PHI1: usize = 0;
pub const OMEGA1: usize = 1;
pub const P1: usize = 2;
pub const P2: usize = 3;
pub const TWIST: usize = 4;
pub const TWIST_RATE: usize = 5;
pub const SPOOL: usize = 6;

/// The continuous state (or its derivative) in the layout above.
pub type States = [f64; NX];

/// Where each model's own state components sit in the layout.
const ONE_DOF_SLOTS: [usize; 4] = [PHI1, OMEGA1, P1, P2];
const TWO_DOF_SLOTS: [usize; 6] = [PHI1, OMEGA1, TWIST, TWIST_RATE, P1, P2];

/// What an event iteration changed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EventUpdate {
    /// Some continuous state was reset.
    pub states_changed: bool,
    /// The right-hand side jumps here, so an integrator must restart: a
    /// multistep method's history describes the old mode, and with it the
    /// error test fails at every step size.
    pub restart: bool,
    /// The next time event, if one is known.
    pub next_time_event: Option<f64>,
    /// The zone changed (a roller entered or left a slot).
    pub zone_changed: bool,
    /// The spool reached its command, or the centre on its way across.
    pub spool_kink: bool,
}

/// The model with its discrete state: the cross zone and the spool's travel.
#[derive(Clone, Copy, Debug)]
pub struct Hybrid {
    plant: Plant,
    mode: Mode,
}

fn gather<const N: usize>(x: &States, slots: &[usize; N]) -> SVector<f64, N> {
    SVector::from_fn(|i, _| x[slots[i]])
}

fn scatter<const N: usize>(y: &SVector<f64, N>, slots: &[usize; N]) -> States {
    let mut x = [0.0; NX];
    for (i, &slot) in slots.iter().enumerate() {
        x[slot] = y[i];
    }
    x
}

/// A point of the time resolution at `t`: events closer than this count as now.
fn time_resolution(t: f64) -> f64 {
    1e-12 * t.abs().max(1.0)
}

impl Hybrid {
    /// At rest (all states 0, spool closed) at time t0, the spool starting
    /// towards `valve_command`.
    pub fn new(plant: Plant, t0: f64, valve_command: f64) -> (Hybrid, States) {
        let valve = Valve { t0, u0: 0.0, command: valve_command };
        (Hybrid { plant, mode: plant.mode_at(0.0, valve) }, [0.0; NX])
    }

    /// The view of a running simulation at time t in state y of its model.
    pub(crate) fn of_model_state(plant: Plant, mode: Mode, t: f64, y: &[f64]) -> (Self, States) {
        let slots: &[usize] = match plant.dof {
            Dof::One => &ONE_DOF_SLOTS,
            Dof::Two => &TWO_DOF_SLOTS,
        };
        let mut x = [0.0; NX];
        for (&slot, &value) in slots.iter().zip(y) {
            x[slot] = value;
        }
        x[SPOOL] = mode.valve.opening(t, plant.params.t_open).0;
        (Hybrid { plant, mode }, x)
    }

    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    pub fn mode(&self) -> &Mode {
        &self.mode
    }

    /// Direction of the spool's travel: +1 opening, -1 closing, 0 at rest.
    fn spool_direction(&self) -> f64 {
        let valve = &self.mode.valve;
        if valve.is_moving() {
            (valve.command - valve.u0).signum()
        } else {
            0.0
        }
    }

    /// The valve segment that starts at time t from the spool state u and
    /// moves the way the current segment does, so the model's flows use the
    /// integrated opening u.
    fn valve_at(&self, t: f64, u: f64) -> Valve {
        Valve { t0: t, u0: u, command: u + self.spool_direction() }
    }

    fn mode_at(&self, t: f64, x: &States) -> Mode {
        Mode { valve: self.valve_at(t, x[SPOOL]), ..self.mode }
    }

    /// dx/dt at (t, x).
    pub fn derivatives(&self, t: f64, x: &States) -> States {
        let mode = self.mode_at(t, x);
        let mut dx = match self.plant.dof {
            Dof::One => scatter(&OneDof { plant: self.plant, mode }.rhs(t, &gather(x, &ONE_DOF_SLOTS)), &ONE_DOF_SLOTS),
            Dof::Two => scatter(&TwoDof { plant: self.plant, mode }.rhs(t, &gather(x, &TWO_DOF_SLOTS)), &TWO_DOF_SLOTS),
        };
        dx[SPOOL] = self.spool_direction() / self.plant.params.t_open;
        dx
    }

    /// ∂(dx/dt)/∂x at (t, x): the model's analytic Jacobian; the spool column
    /// (the valve resistances' effect on the flows) by a central difference.
    pub fn jacobian(&self, t: f64, x: &States) -> SMatrix<f64, NX, NX> {
        let mode = self.mode_at(t, x);
        let mut j = SMatrix::<f64, NX, NX>::zeros();
        fn place<const N: usize>(j: &mut SMatrix<f64, NX, NX>, jm: &SMatrix<f64, N, N>, slots: &[usize; N]) {
            for (r, &row) in slots.iter().enumerate() {
                for (c, &col) in slots.iter().enumerate() {
                    j[(row, col)] = jm[(r, c)];
                }
            }
        }
        match self.plant.dof {
            Dof::One => {
                let (_, jm, _) = OneDof { plant: self.plant, mode }.rhs_and_jacobian(t, &gather(x, &ONE_DOF_SLOTS));
                place(&mut j, &jm, &ONE_DOF_SLOTS);
            }
            Dof::Two => {
                let (_, jm, _) = TwoDof { plant: self.plant, mode }.rhs_and_jacobian(t, &gather(x, &TWO_DOF_SLOTS));
                place(&mut j, &jm, &TWO_DOF_SLOTS);
            }
        }
        // The opening only scales the resistances; the band keeps u within [0, 1].
        let h = 1e-7;
        let (mut up, mut down) = (*x, *x);
        up[SPOOL] += h;
        down[SPOOL] -= h;
        let (f_up, f_down) = (self.derivatives(t, &up), self.derivatives(t, &down));
        for row in 0..NX {
            if row != SPOOL {
                j[(row, SPOOL)] = (f_up[row] - f_down[row]) / (2.0 * h);
            }
        }
        j
    }

    /// The zone edges relative to the motor angle: both >= 0 inside the zone.
    pub fn event_indicators(&self, x: &States) -> [f64; NZ] {
        [x[PHI1] - self.mode.zone_lo, self.mode.zone_hi - x[PHI1]]
    }

    /// Magnitudes below which a state counts as small.
    pub fn nominals(&self) -> States {
        let mut nominal = [1.0; NX];
        let pressure = self.plant.nominal_pressure();
        nominal[P1] = pressure;
        nominal[P2] = pressure;
        if self.plant.dof == Dof::Two {
            [nominal[TWIST], nominal[TWIST_RATE]] = self.plant.shaft_nominals;
        }
        nominal
    }

    pub fn outputs(&self, t: f64, x: &States) -> Outputs {
        let mode = self.mode_at(t, x);
        match self.plant.dof {
            Dof::One => OneDof { plant: self.plant, mode }.outputs(t, &gather(x, &ONE_DOF_SLOTS)),
            Dof::Two => TwoDof { plant: self.plant, mode }.outputs(t, &gather(x, &TWO_DOF_SLOTS)),
        }
    }

    /// The outputs a small time h before and after t along the trajectory
    /// through x (the state moved by h times its derivative), and h: their
    /// central difference is each output's time derivative. h moves no state
    /// by more than 1e-7 of its nominal and is at most 1e-7 s, but at least
    /// 1e-9 s: the stiff shaft's fast states would otherwise shrink it until
    /// outputs with a large offset (the conveyor position, from the cross
    /// angle) lose their digits in the difference. The outputs are smooth
    /// along the state's direction, so a larger move costs no accuracy.
    pub fn outputs_around(&self, t: f64, x: &States) -> (Outputs, Outputs, f64) {
        let dx = self.derivatives(t, x);
        let nominals = self.nominals();
        let speed = (0..NX).map(|i| (dx[i] / nominals[i]).abs()).fold(1.0, f64::max);
        let h = (1e-7 / speed).max(1e-9);
        let along = |sign: f64| -> States { std::array::from_fn(|i| x[i] + sign * h * dx[i]) };
        (self.outputs(t - h, &along(-1.0)), self.outputs(t + h, &along(1.0)), h)
    }

    /// The spool's next kink (reaching its command or the centre), if it moves.
    pub fn next_time_event(&self) -> Option<f64> {
        let valve = &self.mode.valve;
        valve.is_moving().then(|| valve.kink_time(self.plant.params.t_open))
    }

    /// New continuous inputs (the valve command goes through
    /// [`Hybrid::set_valve_command`]).
    pub fn set_inputs(&mut self, inputs: Inputs) {
        self.plant.set_inputs(inputs);
    }

    /// A new valve command at time t, with the spool at u: its travel
    /// starts there.
    pub fn set_valve_command(&mut self, t: f64, x: &States, command: f64) {
        let valve = Valve { t0: t, u0: x[SPOOL], command };
        self.mode = Mode { valve, ..self.mode };
    }

    /// The event iteration at time t: the zone the motor angle is in (however
    /// far the integrator stepped past an edge), and the spool's next segment
    /// once its kink time is reached (at rest, or on from the centre).
    pub fn update(&mut self, t: f64, x: &mut States) -> EventUpdate {
        let mut update = EventUpdate {
            states_changed: false,
            restart: false,
            next_time_event: None,
            zone_changed: false,
            spool_kink: false,
        };
        if let Some(kink) = self.next_time_event() {
            if t + time_resolution(t) >= kink {
                let valve = self.mode.valve.after_kink(self.plant.params.t_open);
                self.mode = Mode { valve: Valve { t0: t, ..valve }, ..self.mode };
                if x[SPOOL] != valve.u0 {
                    x[SPOOL] = valve.u0;
                    update.states_changed = true;
                }
                // der(valve_opening) jumps from ±1/t_open to 0 or on.
                update.spool_kink = true;
                update.restart = true;
            }
        }
        let (phi, omega) = (x[PHI1], x[OMEGA1]);
        let mut zone = self.plant.cross.zone_of(phi);
        // A root finder may stop exactly on the edge it located, where the
        // angle alone still names the old zone: the motion decides.
        if zone == self.mode.zone {
            if phi <= self.mode.zone_lo && omega < 0.0 {
                zone -= 1;
            } else if phi >= self.mode.zone_hi && omega > 0.0 {
                zone += 1;
            }
        }
        if zone != self.mode.zone {
            self.mode = self.plant.next_mode(&self.mode, zone);
            update.zone_changed = true;
            // der(shaft_twist_rate) holds the cross side's acceleration
            // i13·i3'·omega1², and i3' jumps at the edge (by about 36 rad/s²
            // at a pass end). The 1-DOF right-hand side stays continuous.
            update.restart |= self.plant.dof == Dof::Two;
        }
        update.next_time_event = self.next_time_event();
        update
    }

    /// The model in a given discrete state (a restored one).
    pub fn with_mode(plant: Plant, mode: Mode) -> Self {
        Hybrid { plant, mode }
    }
}
