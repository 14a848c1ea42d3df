//! Couples a model to the integrator: runs ahead of the communication time,
//! handles the cross's zone edges (state events) and the spool's kinks and
//! centre crossings (time events), takes new inputs, and answers outputs at
//! the communication time from the dense output. The whole simulation is a
//! `Copy` value: saving it is exact.

use nalgebra::SVector;

use crate::codec::{DecodeError, Reader, Writer};
use crate::hybrid::{Hybrid, States};
use crate::model::one_dof::OneDof;
use crate::model::two_dof::TwoDof;
use crate::model::{hydraulics::Valve, Dof, Inputs, Mode, Outputs, Plant};
use crate::solver::{Integrator, OdeSystem, Rodas4, SolverError, Stats, StepEnd, Tsit5};

/// Steps one call of [`Simulation::advance_to`] may take before it gives up.
const MAX_STEPS_PER_ADVANCE: u64 = 2_000_000;

/// Something the caller may want to log.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Event {
    /// The motor angle crossed an edge of the cross's engagement.
    Zone { t: f64, engaged: bool, passes: i64 },
    /// The spool reached its command.
    ValveAtRest { t: f64, opening: f64, centred: bool },
    /// The spool passed the centre: the supply now feeds the other line.
    ValveCrossesCentre { t: f64, backward: bool },
}

impl Event {
    pub fn time(&self) -> f64 {
        match *self {
            Event::Zone { t, .. } | Event::ValveAtRest { t, .. } | Event::ValveCrossesCentre { t, .. } => t,
        }
    }
}

/// Why a simulation could not advance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SimulationError {
    Solver(SolverError),
    TooManySteps { t: f64 },
}

impl std::fmt::Display for SimulationError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SimulationError::Solver(e) => e.fmt(f),
            SimulationError::TooManySteps { t } => {
                write!(f, "more than {MAX_STEPS_PER_ADVANCE} integrator steps in one call, stopped at t = {t} s")
            }
        }
    }
}

impl From<SolverError> for SimulationError {
    fn from(e: SolverError) -> Self {
        SimulationError::Solver(e)
    }
}

/// What the generic driver needs of a model besides its equations.
trait Conveyor<const N: usize>: OdeSystem<N> + Copy {
    fn mode(&self) -> Mode;
    fn set_mode(&mut self, mode: Mode);
    fn plant(&self) -> &Plant;
    fn plant_mut(&mut self) -> &mut Plant;
    fn phi(y: &SVector<f64, N>) -> f64;
    fn set_phi(y: &mut SVector<f64, N>, phi: f64);
    fn outputs_in(&self, mode: &Mode, t: f64, y: &SVector<f64, N>) -> Outputs;
}

macro_rules! conveyor_impl {
    ($model:ty, $n:literal) => {
        impl Conveyor<$n> for $model {
            fn mode(&self) -> Mode {
                self.mode
            }
            fn set_mode(&mut self, mode: Mode) {
                self.mode = mode;
            }
            fn plant(&self) -> &Plant {
                &self.plant
            }
            fn plant_mut(&mut self) -> &mut Plant {
                &mut self.plant
            }
            fn phi(y: &SVector<f64, $n>) -> f64 {
                <$model>::phi(y)
            }
            fn set_phi(y: &mut SVector<f64, $n>, phi: f64) {
                <$model>::set_phi(y, phi)
            }
            fn outputs_in(&self, mode: &Mode, t: f64, y: &SVector<f64, $n>) -> Outputs {
                <$model>::outputs_in(self, mode, t, y)
            }
        }
    };
}
conveyor_impl!(OneDof, 4);
conveyor_impl!(TwoDof, 6);

#[derive(Clone, Copy, Debug)]
struct Run<M, I, const N: usize> {
    /// The model in the mode at the integrator's time.
    model: M,
    solver: I,
    /// Mode during the integrator's last step, for interpolation inside it.
    step_mode: Mode,
}

impl<M: Conveyor<N>, I: Integrator<N>, const N: usize> Run<M, I, N> {
    fn new(model: M, y0: SVector<f64, N>, t0: f64, rtol: f64) -> Self {
        Run { model, solver: I::new(t0, y0, rtol), step_mode: model.mode() }
    }

    /// Mode and state at time t, which lies inside the last step.
    fn state_at(&self, t: f64) -> (Mode, SVector<f64, N>) {
        if t == self.solver.t() {
            (self.model.mode(), *self.solver.y())
        } else {
            (self.step_mode, self.solver.interpolate(t))
        }
    }

    /// Steps until the integrator reaches t_end; with `stop_at_event`, stops
    /// instead at the first event at or before t_end and returns its time.
    fn advance_to(
        &mut self,
        t_end: f64,
        stop_at_event: bool,
        on_event: &mut dyn FnMut(Event),
    ) -> Result<Option<f64>, SimulationError> {
        let t_open = self.model.plant().params.t_open;
        let mut steps = 0;
        while self.solver.t() < t_end {
            steps += 1;
            if steps > MAX_STEPS_PER_ADVANCE {
                return Err(SimulationError::TooManySteps { t: self.solver.t() });
            }
            let mode = self.model.mode();
            let t_kink = if mode.valve.is_moving() { mode.valve.kink_time(t_open) } else { f64::INFINITY };
            self.step_mode = mode;
            let end = self.solver.step(&self.model, t_kink)?;
            let t = self.solver.t();
            if end == StepEnd::Event {
                let mut y = *self.solver.y();
                let phi = M::phi(&y);
                let upwards = phi - mode.zone_lo > mode.zone_hi - phi;
                let (zone, edge) = if upwards { (mode.zone + 1, mode.zone_hi) } else { (mode.zone - 1, mode.zone_lo) };
                // Start the new zone exactly on its edge.
                M::set_phi(&mut y, edge);
                self.solver.jump(y);
                let new_mode = self.model.plant().next_mode(&mode, zone);
                self.model.set_mode(new_mode);
                on_event(Event::Zone {
                    t,
                    engaged: crate::model::maltese_cross::Cross::is_engaged(zone),
                    passes: self.model.plant().cross.passes(zone),
                });
            } else if t == t_kink {
                let valve = mode.valve.after_kink(t_open);
                self.model.set_mode(Mode { valve, ..mode });
                self.solver.jump(*self.solver.y());
                on_event(if valve.is_moving() {
                    Event::ValveCrossesCentre { t, backward: valve.command < 0.0 }
                } else {
                    Event::ValveAtRest { t, opening: valve.u0, centred: valve.is_centred() }
                });
            } else {
                continue;
            }
            if stop_at_event && t <= t_end {
                return Ok(Some(t));
            }
        }
        Ok(None)
    }

    /// Applies new inputs at time t (inside the last step). If any differs,
    /// the integrator goes back to t and continues from the interpolated
    /// state; a new valve command starts a new spool segment from the
    /// opening at t. Returns whether it restarted.
    fn set_inputs(&mut self, t: f64, inputs: Inputs) -> bool {
        let (mut mode, y) = self.state_at(t);
        let current = Inputs { valve_command: mode.valve.command, ..self.model.plant().inputs };
        if current == inputs {
            return false;
        }
        if mode.valve.command != inputs.valve_command {
            let (u, _) = mode.valve.opening(t, self.model.plant().params.t_open);
            mode.valve = Valve { t0: t, u0: u, command: inputs.valve_command };
        }
        self.model.plant_mut().set_inputs(inputs);
        self.model.set_mode(mode);
        self.step_mode = mode;
        self.solver.restart(t, y);
        true
    }

    fn outputs(&self, t: f64) -> Outputs {
        let (mode, y) = self.state_at(t);
        self.model.outputs_in(&mode, t, &y)
    }
}

/// The rigid drive is not stiff: an explicit method does it with fewer
/// right-hand sides and no Jacobian. The flexible shaft is stiff (pole near
/// -5e5 1/s): it needs the L-stable Rosenbrock method.
#[derive(Clone, Copy, Debug)]
enum Variant {
    One(Run<OneDof, Tsit5<4>, 4>),
    Two(Run<TwoDof, Rodas4<6>, 6>),
}

/// One run of the conveyor: owns the state and steps it to stop times.
#[derive(Clone, Copy, Debug)]
pub struct Simulation {
    variant: Variant,
    /// Communication time: the outputs refer to it.
    t: f64,
    /// Time of the last event the integrator handled (-inf: none yet). One
    /// ahead of the communication time is still to be reported by
    /// [`Simulation::advance_to_event`].
    last_event: f64,
}

macro_rules! each_variant {
    ($self:expr, $run:ident => $body:expr) => {
        match $self {
            Variant::One($run) => $body,
            Variant::Two($run) => $body,
        }
    };
}

impl Simulation {
    /// Starts at rest (phi1 = omega1 = p1 = p2 = 0, spool closed) at time t0
    /// with the plant's inputs but the given valve command.
    pub fn new(plant: Plant, t0: f64, rtol: f64, valve_command: f64) -> Self {
        Self::with_inputs(plant, t0, rtol, Inputs { valve_command, ..plant.inputs })
    }

    /// Starts at rest at time t0 with the given inputs (validated by the caller).
    pub fn with_inputs(mut plant: Plant, t0: f64, rtol: f64, inputs: Inputs) -> Self {
        plant.set_inputs(inputs);
        let valve = Valve { t0, u0: 0.0, command: inputs.valve_command };
        let mode = plant.mode_at(0.0, valve);
        let variant = match plant.dof {
            Dof::One => Variant::One(Run::new(OneDof { plant, mode }, OneDof::initial_state(), t0, rtol)),
            Dof::Two => Variant::Two(Run::new(TwoDof { plant, mode }, TwoDof::initial_state(), t0, rtol)),
        };
        Simulation { variant, t: t0, last_event: f64::NEG_INFINITY }
    }

    pub fn time(&self) -> f64 {
        self.t
    }

    /// Applies new inputs from the current time on; the integrator restarts
    /// at the current time only if something changed.
    pub fn set_inputs(&mut self, inputs: Inputs) {
        let t = self.t;
        let restarted = each_variant!(&mut self.variant, run => run.set_inputs(t, inputs));
        if restarted && self.last_event > t {
            // The lookahead that found it is discarded.
            self.last_event = f64::NEG_INFINITY;
        }
    }

    /// The inputs in force.
    pub fn inputs(&self) -> Inputs {
        each_variant!(&self.variant, run => {
            Inputs { valve_command: run.model.mode().valve.command, ..run.model.plant().inputs }
        })
    }

    /// Applies a new valve command from the current time on.
    pub fn set_valve_command(&mut self, command: f64) {
        self.set_inputs(Inputs { valve_command: command, ..self.inputs() })
    }

    /// Advances the communication time to t_end.
    pub fn advance_to(&mut self, t_end: f64, on_event: &mut dyn FnMut(Event)) -> Result<(), SimulationError> {
        self.advance(t_end, false, on_event).map(|_| ())
    }

    /// Advances the communication time to t_end or to the first event on the
    /// way (zone edge or spool at rest), whichever comes first; returns the
    /// time reached. An event the integrator handled ahead of the
    /// communication time, in an earlier call, counts as on the way.
    pub fn advance_to_event(&mut self, t_end: f64, on_event: &mut dyn FnMut(Event)) -> Result<f64, SimulationError> {
        self.advance(t_end, true, on_event)
    }

    /// [`Simulation::advance_to`] or, with `stop_at_event`,
    /// [`Simulation::advance_to_event`]; returns the time reached.
    #[inline]
    pub fn advance(
        &mut self,
        t_end: f64,
        stop_at_event: bool,
        on_event: &mut dyn FnMut(Event),
    ) -> Result<f64, SimulationError> {
        if stop_at_event && self.t < self.last_event && self.last_event <= t_end {
            self.t = self.last_event;
            return Ok(self.t);
        }
        // Inside the last step (communication steps shorter than the
        // integrator's): nothing to integrate.
        if t_end <= self.integrator_time() {
            self.t = t_end;
            return Ok(t_end);
        }
        self.integrate_to(t_end, stop_at_event, on_event)
    }

    /// Steps the integrator on to t_end, handling the events on the way.
    #[inline(never)]
    fn integrate_to(
        &mut self,
        t_end: f64,
        stop_at_event: bool,
        on_event: &mut dyn FnMut(Event),
    ) -> Result<f64, SimulationError> {
        let mut last_event = self.last_event;
        let result = each_variant!(&mut self.variant, run => run.advance_to(t_end, stop_at_event, &mut |event| {
            last_event = event.time();
            on_event(event);
        }));
        self.last_event = last_event;
        self.t = result?.unwrap_or(t_end);
        Ok(self.t)
    }

    /// Time of the last event the integrator handled, if any.
    pub fn last_event_time(&self) -> Option<f64> {
        self.last_event.is_finite().then_some(self.last_event)
    }

    pub fn outputs(&self) -> Outputs {
        let t = self.t;
        each_variant!(&self.variant, run => run.outputs(t))
    }

    /// The simulation at the communication time as a hybrid ODE: its
    /// discrete state and continuous states in the Model Exchange layout.
    pub fn hybrid_view(&self) -> (Hybrid, States) {
        let t = self.t;
        each_variant!(&self.variant, run => {
            let (mode, y) = run.state_at(t);
            Hybrid::of_model_state(*run.model.plant(), mode, t, y.as_slice())
        })
    }

    /// The continuous state at the communication time, in the model's order
    /// (`y` has the model's length: 4 for the rigid drive, 6 for the flexible one).
    pub fn continuous_state(&self, y: &mut [f64]) {
        let t = self.t;
        each_variant!(&self.variant, run => y.copy_from_slice(run.state_at(t).1.as_slice()))
    }

    pub fn stats(&self) -> Stats {
        each_variant!(&self.variant, run => run.solver.stats())
    }

    /// Time up to which the integrator has run ahead.
    pub fn integrator_time(&self) -> f64 {
        each_variant!(&self.variant, run => run.solver.t())
    }
}

pub(crate) fn encode_mode(w: &mut Writer, mode: &Mode) {
    w.i64(mode.zone);
    w.i64(mode.bed);
    w.f64s(&[mode.valve.t0, mode.valve.u0, mode.valve.command]);
}

pub(crate) fn decode_mode(r: &mut Reader, plant: &Plant) -> Result<Mode, DecodeError> {
    let zone = r.i64()?;
    let bed = r.i64()?;
    let valve = Valve {
        t0: r.finite("valve segment start")?,
        u0: r.finite("spool opening")?,
        command: r.finite("valve command")?,
    };
    let in_range = |u: f64| (-1.0..=1.0).contains(&u);
    if !(in_range(valve.u0) && in_range(valve.command)) || zone.unsigned_abs() > 1 << 40 {
        return Err("the discrete state is out of range".into());
    }
    // The zone's edges follow from the parameters; they are not trusted from the bytes.
    let mode = plant.mode_in_zone(zone, valve);
    // In a pass the bed is one of its two ends; locked, the dwell's own.
    let engaged = crate::model::maltese_cross::Cross::is_engaged(zone);
    if !(bed == mode.bed || engaged && bed == mode.bed + 1) {
        return Err("the bed does not belong to the zone".into());
    }
    Ok(Mode { bed, ..mode })
}

impl<M: Conveyor<N>, I: Integrator<N>, const N: usize> Run<M, I, N> {
    fn encode(&self, w: &mut Writer) {
        let inputs = self.model.plant().inputs;
        w.f64s(&[inputs.valve_command, inputs.pg_mean, inputs.q_g_max, inputs.m_hand, inputs.f_n]);
        encode_mode(w, &self.model.mode());
        encode_mode(w, &self.step_mode);
        self.solver.encode(w);
    }

    fn decode(mut model: M, r: &mut Reader) -> Result<Self, DecodeError> {
        let inputs = Inputs {
            valve_command: r.finite("valve_command")?,
            pg_mean: r.finite("pG_mean")?,
            q_g_max: r.finite("Q_G_max")?,
            m_hand: r.finite("M_hand")?,
            f_n: r.finite("F_N")?,
        };
        inputs.validate(&model.plant().params).map_err(|e| format!("the simulation's inputs: {e}"))?;
        model.plant_mut().set_inputs(inputs);
        let plant = *model.plant();
        model.set_mode(decode_mode(r, &plant)?);
        let step_mode = decode_mode(r, &plant)?;
        Ok(Run { model, step_mode, solver: I::decode(r)? })
    }
}

impl Simulation {
    /// Writes the simulation but its parameters (the caller writes those).
    pub fn encode(&self, w: &mut Writer) {
        w.f64(self.t);
        w.f64(self.last_event);
        each_variant!(&self.variant, run => run.encode(w));
    }

    /// Reads a simulation of `plant` written by [`Simulation::encode`].
    pub fn decode(plant: Plant, r: &mut Reader) -> Result<Self, DecodeError> {
        let t = r.finite("communication time")?;
        let last_event = r.f64()?;
        if last_event.is_nan() || last_event == f64::INFINITY {
            return Err("the last event time is not a time".into());
        }
        let mode = plant.mode_at(0.0, Valve { t0: 0.0, u0: 0.0, command: 0.0 });
        let variant = match plant.dof {
            Dof::One => Variant::One(Run::decode(OneDof { plant, mode }, r)?),
            Dof::Two => Variant::Two(Run::decode(TwoDof { plant, mode }, r)?),
        };
        let simulation = Simulation { variant, t, last_event };
        let t_solver = simulation.integrator_time();
        let t_previous = each_variant!(&simulation.variant, run => run.solver.t_previous());
        if !(t_previous <= t && t <= t_solver) {
            return Err("the communication time lies outside the integrator's last step".into());
        }
        Ok(simulation)
    }
}
