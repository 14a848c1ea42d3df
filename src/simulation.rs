//! Couples a model to the integrator: runs ahead of the communication time,
//! handles the cross's zone edges (state events) and the spool's kinks (time
//! events), and answers outputs at the communication time from the dense
//! output. The whole simulation is a `Copy` value: saving it is exact.

use nalgebra::SVector;

use crate::codec::{DecodeError, Reader, Writer};
use crate::model::one_dof::OneDof;
use crate::model::two_dof::TwoDof;
use crate::model::{hydraulics::Valve, Dof, Mode, Outputs, Plant};
use crate::solver::{Dopri5, Integrator, OdeSystem, Rodas4, SolverError, Stats, StepEnd};

/// Steps one call of [`Simulation::advance_to`] may take before it gives up.
const MAX_STEPS_PER_ADVANCE: u64 = 2_000_000;

/// Something the caller may want to log.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Event {
    /// The motor angle crossed an edge of the cross's engagement.
    Zone { t: f64, engaged: bool, passes: i64 },
    /// The spool reached its command.
    ValveAtRest { t: f64, opening: f64, centred: bool },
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
    fn phi(y: &SVector<f64, N>) -> f64;
    fn set_phi(y: &mut SVector<f64, N>, phi: f64);
    fn outputs(&self, t: f64, y: &SVector<f64, N>) -> Outputs;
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
            fn phi(y: &SVector<f64, $n>) -> f64 {
                <$model>::phi(y)
            }
            fn set_phi(y: &mut SVector<f64, $n>, phi: f64) {
                <$model>::set_phi(y, phi)
            }
            fn outputs(&self, t: f64, y: &SVector<f64, $n>) -> Outputs {
                <$model>::outputs(self, t, y)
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

    fn advance_to(&mut self, t_end: f64, on_event: &mut dyn FnMut(Event)) -> Result<(), SimulationError> {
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
                let new_mode = self.model.plant().mode_in_zone(zone, mode.valve);
                self.model.set_mode(new_mode);
                on_event(Event::Zone {
                    t,
                    engaged: crate::model::maltese_cross::Cross::is_engaged(zone),
                    passes: self.model.plant().cross.passes(zone),
                });
            } else if t == t_kink {
                let valve = mode.valve.at_rest(t_open);
                self.model.set_mode(Mode { valve, ..mode });
                self.solver.jump(*self.solver.y());
                on_event(Event::ValveAtRest { t, opening: valve.u0, centred: valve.is_centred() });
            }
        }
        Ok(())
    }

    /// Changes the valve command at time t (inside the last step): the
    /// integrator goes back to t and continues from the interpolated state.
    fn set_valve_command(&mut self, t: f64, command: f64) {
        let (mode, y) = self.state_at(t);
        if mode.valve.command == command {
            return;
        }
        let t_open = self.model.plant().params.t_open;
        let (u, _) = mode.valve.opening(t, t_open);
        let valve = Valve { t0: t, u0: u, command };
        let mode = Mode { valve, ..mode };
        self.model.set_mode(mode);
        self.step_mode = mode;
        self.solver.restart(t, y);
    }

    fn outputs(&self, t: f64) -> Outputs {
        let (mode, y) = self.state_at(t);
        let mut model = self.model;
        model.set_mode(mode);
        model.outputs(t, &y)
    }
}

/// The rigid drive is not stiff: an explicit method does it with fewer
/// right-hand sides and no Jacobian. The flexible shaft is stiff (pole near
/// -5e5 1/s): it needs the L-stable Rosenbrock method.
#[derive(Clone, Copy, Debug)]
enum Variant {
    One(Run<OneDof, Dopri5<4>, 4>),
    Two(Run<TwoDof, Rodas4<6>, 6>),
}

/// One run of the conveyor: owns the state and steps it to stop times.
#[derive(Clone, Copy, Debug)]
pub struct Simulation {
    variant: Variant,
    /// Communication time: the outputs refer to it.
    t: f64,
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
    /// Starts at rest (phi1 = omega1 = p1 = p2 = 0, spool closed) at time t0.
    pub fn new(plant: Plant, t0: f64, rtol: f64, valve_command: f64) -> Self {
        let valve = Valve { t0, u0: 0.0, command: valve_command };
        let mode = plant.mode_at(0.0, valve);
        let variant = match plant.dof {
            Dof::One => Variant::One(Run::new(OneDof { plant, mode }, OneDof::initial_state(), t0, rtol)),
            Dof::Two => Variant::Two(Run::new(TwoDof { plant, mode }, TwoDof::initial_state(), t0, rtol)),
        };
        Simulation { variant, t: t0 }
    }

    pub fn time(&self) -> f64 {
        self.t
    }

    /// Applies a new valve command from the current time on.
    pub fn set_valve_command(&mut self, command: f64) {
        let t = self.t;
        each_variant!(&mut self.variant, run => run.set_valve_command(t, command))
    }

    /// Advances the communication time to t_end.
    pub fn advance_to(&mut self, t_end: f64, on_event: &mut dyn FnMut(Event)) -> Result<(), SimulationError> {
        each_variant!(&mut self.variant, run => run.advance_to(t_end, on_event))?;
        self.t = t_end;
        Ok(())
    }

    pub fn outputs(&self) -> Outputs {
        let t = self.t;
        each_variant!(&self.variant, run => run.outputs(t))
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

fn encode_mode(w: &mut Writer, mode: &Mode) {
    w.i64(mode.zone);
    w.f64s(&[mode.valve.t0, mode.valve.u0, mode.valve.command]);
}

fn decode_mode(r: &mut Reader, plant: &Plant) -> Result<Mode, DecodeError> {
    let zone = r.i64()?;
    let valve = Valve {
        t0: r.finite("valve segment start")?,
        u0: r.finite("spool opening")?,
        command: r.finite("valve command")?,
    };
    let in_range = |u: f64| (0.0..=1.0).contains(&u);
    if !(in_range(valve.u0) && in_range(valve.command)) || zone.unsigned_abs() > 1 << 40 {
        return Err("the discrete state is out of range".into());
    }
    // The zone's edges follow from the parameters; they are not trusted from the bytes.
    Ok(plant.mode_in_zone(zone, valve))
}

impl<M: Conveyor<N>, I: Integrator<N>, const N: usize> Run<M, I, N> {
    fn encode(&self, w: &mut Writer) {
        encode_mode(w, &self.model.mode());
        encode_mode(w, &self.step_mode);
        self.solver.encode(w);
    }

    fn decode(mut model: M, r: &mut Reader) -> Result<Self, DecodeError> {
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
        each_variant!(&self.variant, run => run.encode(w));
    }

    /// Reads a simulation of `plant` written by [`Simulation::encode`].
    pub fn decode(plant: Plant, r: &mut Reader) -> Result<Self, DecodeError> {
        let t = r.finite("communication time")?;
        let mode = plant.mode_at(0.0, Valve { t0: 0.0, u0: 0.0, command: 0.0 });
        let variant = match plant.dof {
            Dof::One => Variant::One(Run::decode(OneDof { plant, mode }, r)?),
            Dof::Two => Variant::Two(Run::decode(TwoDof { plant, mode }, r)?),
        };
        let simulation = Simulation { variant, t };
        let t_solver = simulation.integrator_time();
        let t_previous = each_variant!(&simulation.variant, run => run.solver.t_previous());
        if !(t_previous <= t && t <= t_solver) {
            return Err("the communication time lies outside the integrator's last step".into());
        }
        Ok(simulation)
    }
}
