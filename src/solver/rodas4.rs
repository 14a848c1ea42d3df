use nalgebra::{SMatrix, SVector};

use super::lu::Lu;
use super::{read_vector, Integrator, OdeSystem, SolverError, Stats};
use crate::codec::{DecodeError, Reader, Writer};

// Coefficients of Rodas4P2 (Steinebach, "Construction of Rosenbrock-Wanner
// methods with higher order of convergence for the Prothero-Robinson model",
// 2020, with its order-3 dense output), in RODAS4's form (Hairer & Wanner,
// Solving ODEs II, §IV.7), where the stage increments k_i include the step
// size. Same six stages and stiff accuracy as RODAS4, but without its order
// reduction on stiff components: on the flexible shaft (twist rate, pole near
// -5e5 1/s) RODAS4 fell to order ~3 and needed 2.4x the steps at tolerance 1e-8.
const GAMMA: f64 = 0.25;
const C2: f64 = 0.75;
const C3: f64 = 0.321448134013046;
const C4: f64 = 0.519745732277726;
const D1: f64 = 0.25;
const D2: f64 = -0.5;
const D3: f64 = -0.189532918363016;
const D4: f64 = 0.085612108792769;
const A21: f64 = 3.0;
const A31: f64 = 0.906377755268814;
const A32: f64 = -0.189707390391685;
const A41: f64 = 3.758617027739064;
const A42: f64 = 1.161741776019525;
const A43: f64 = -0.849258085312803;
const A51: f64 = 7.089566927282776;
const A52: f64 = 4.573591406461604;
const A53: f64 = -8.423496976860259;
const A54: f64 = -0.959280113459775;
const C21: f64 = -12.0;
const C31: f64 = -6.354581592719008;
const C32: f64 = 0.338972550544623;
const C41: f64 = -8.575016317114033;
const C42: f64 = -7.606483992117508;
const C43: f64 = 12.224_997_650_124_82;
const C51: f64 = -5.888975457523102;
const C52: f64 = -8.157_396_617_841_82;
const C53: f64 = 24.805546872612922;
const C54: f64 = 12.790_401_512_796_98;
const C61: f64 = -4.408651676063871;
const C62: f64 = -6.692003137674639;
const C63: f64 = 24.625568527593117;
const C64: f64 = 16.627521966636085;
const C65: f64 = -5.714285714285718;
// Dense output.
const D21: f64 = -5.323528268423303;
const D22: f64 = -10.042123754867493;
const D23: f64 = 17.175254928256965;
const D24: f64 = -5.079931171878093;
const D25: f64 = -0.016185991706112;
const D31: f64 = 6.984505741529879;
const D32: f64 = 6.914061169603662;
const D33: f64 = -0.849178943070653;
const D34: f64 = 18.104410789349338;
const D35: f64 = -3.516963011559032;

/// Step-size control: a PI controller (Gustafsson) with a safety factor of
/// 0.8. Gustafsson's predictive controller with 0.9 rejected one step in
/// five to six, in step with the 15 Hz supply ripple; this one rejects about
/// one in a hundred at the same work for the same error.
const SAFETY: f64 = 0.8;
const PI_BETA: f64 = 0.08;
const PI_EXPONENT: f64 = 0.25 - 0.75 * PI_BETA;
/// Bounds of h_new/h after one step.
const MIN_FACTOR: f64 = 0.2;
const MAX_FACTOR: f64 = 6.0;
/// Longest step: keeps event detection by sign change safe.
const MAX_STEP: f64 = 0.05;
const FIRST_STEP: f64 = 1e-6;

/// The last accepted step, for interpolation inside it.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Dense<const N: usize> {
    t0: f64,
    h: f64,
    y0: SVector<f64, N>,
    y1: SVector<f64, N>,
    c3: SVector<f64, N>,
    c4: SVector<f64, N>,
}

impl<const N: usize> Dense<N> {
    fn at(&self, t: f64) -> SVector<f64, N> {
        let s = (t - self.t0) / self.h;
        let s1 = 1.0 - s;
        self.y0 * s1 + (self.y1 + (self.c3 + self.c4 * s) * s1) * s
    }
}

/// How a call of [`Rodas4::step`] ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StepEnd {
    /// An ordinary step (possibly landing on the time limit).
    Step,
    /// The step ends where the event indicator turns negative.
    Event,
}

/// Rosenbrock integrator state (RODAS4 family): current point, step-size history, the last step's
/// dense output and the work counters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rodas4<const N: usize> {
    t: f64,
    y: SVector<f64, N>,
    rtol: f64,
    /// horizon_share(rtol), kept: a power per step cost 3–4 % of a run.
    horizon_share: f64,
    h_next: f64,
    /// Size and error of the previous accepted step (PI control; size 0
    /// after a restart, when there is no history).
    h_previous: f64,
    err_previous: f64,
    dense: Option<Dense<N>>,
    pub stats: Stats,
}

/// f, ∂f/∂y and ∂f/∂t at the start of a step: shared by its attempts.
struct Linearization<const N: usize> {
    f0: SVector<f64, N>,
    jacobian: SMatrix<f64, N, N>,
    dfdt: SVector<f64, N>,
}

struct Attempt<const N: usize> {
    y: SVector<f64, N>,
    /// Square of the error norm.
    err2: f64,
    dense: Dense<N>,
}

impl<const N: usize> Integrator<N> for Rodas4<N> {
    fn new(t: f64, y: SVector<f64, N>, rtol: f64) -> Self {
        Rodas4 {
            t,
            y,
            rtol,
            horizon_share: super::horizon_share(rtol),
            h_next: FIRST_STEP,
            h_previous: 0.0,
            err_previous: 0.0,
            dense: None,
            stats: Stats::default(),
        }
    }

    fn t(&self) -> f64 {
        self.t
    }

    fn y(&self) -> &SVector<f64, N> {
        &self.y
    }

    /// Start of the last accepted step (the current time if there is none).
    fn t_previous(&self) -> f64 {
        self.dense.map_or(self.t, |d| d.t0)
    }

    /// Continues from (t, y), forgetting the last step (after an input change
    /// or an event). Keeps the step-size proposal.
    fn restart(&mut self, t: f64, y: SVector<f64, N>) {
        self.t = t;
        self.y = y;
        self.dense = None;
        self.h_previous = 0.0;
    }

    /// Replaces the current state (an event's reset), keeping the last step
    /// for interpolation before it.
    fn jump(&mut self, y: SVector<f64, N>) {
        self.y = y;
        self.h_previous = 0.0;
    }

    /// State at time t inside the last accepted step (or at its end).
    fn interpolate(&self, t: f64) -> SVector<f64, N> {
        match self.dense {
            Some(d) if t != self.t => d.at(t),
            _ => self.y,
        }
    }

    /// Takes one accepted step, not beyond `t_limit`, landing on it exactly
    /// when it is reached. If the event indicator turns negative inside the
    /// step, the step is cut back to the located crossing.
    fn step<S: OdeSystem<N>>(&mut self, system: &S, t_limit: f64) -> Result<StepEnd, SolverError> {
        let (f0, jacobian, dfdt) = system.rhs_and_jacobian(self.t, &self.y);
        let linearization = Linearization { f0, jacobian, dfdt };
        self.stats.rhs_evaluations += 1;
        self.stats.jacobian_evaluations += 1;
        if !(super::all_finite(f0.as_slice())
            && super::all_finite(jacobian.as_slice())
            && super::all_finite(dfdt.as_slice()))
        {
            return Err(SolverError::NonFiniteState { t: self.t });
        }
        let nominal = system.nominal();
        let max_step = MAX_STEP.min(self.horizon_share * system.smooth_horizon(&self.y, &f0));
        let mut rejected = false;
        loop {
            let (h, lands) = super::plan_step(self.t, t_limit, self.h_next, max_step)?;
            let attempt = self.attempt(system, &linearization, h, &nominal)?;
            let err2 = attempt.err2;
            if err2 <= 1.0 {
                // h·SAFETY·err^-PI_EXPONENT·err_previous^PI_BETA, from err² directly.
                let growth = if self.h_previous > 0.0 && self.err_previous > 0.0 {
                    super::power::power2(err2, -0.5 * PI_EXPONENT, self.err_previous, PI_BETA) * SAFETY
                } else {
                    SAFETY / err2.sqrt().sqrt().sqrt()
                }
                .clamp(MIN_FACTOR, MAX_FACTOR);
                let mut h_new = h * growth;
                if rejected {
                    h_new = h_new.min(h);
                }
                // A step cut short by the limit says little about the next one.
                self.h_next = if lands { h_new.max(self.h_next) } else { h_new };
                self.h_previous = h;
                self.err_previous = err2.sqrt().max(1e-4);
                self.stats.accepted_steps += 1;
                let t_end = if lands { t_limit } else { self.t + h };
                return self.accept(system, attempt, t_end, &linearization, &nominal);
            }
            self.stats.rejected_steps += 1;
            rejected = true;
            let factor = (err2.sqrt().sqrt().sqrt() / SAFETY).clamp(1.0, 1.0 / MIN_FACTOR);
            self.h_next = if err2.is_finite() { h / factor } else { h * MIN_FACTOR };
            if self.h_next < super::min_step(self.t) {
                return Err(SolverError::StepSizeUnderflow { t: self.t, h: self.h_next });
            }
        }
    }

    fn stats(&self) -> Stats {
        self.stats
    }

    /// Writes the whole integrator state, lookahead included.
    fn encode(&self, w: &mut Writer) {
        w.f64s(&[self.t, self.rtol, self.h_next, self.h_previous, self.err_previous]);
        write_vector(w, &self.y);
        w.bool(self.dense.is_some());
        if let Some(d) = &self.dense {
            w.f64s(&[d.t0, d.h]);
            for v in [&d.y0, &d.y1, &d.c3, &d.c4] {
                write_vector(w, v);
            }
        }
        self.stats.encode(w);
    }

    fn decode(r: &mut Reader) -> Result<Self, DecodeError> {
        let t = r.finite("integrator time")?;
        let rtol = r.finite("tolerance")?;
        let h_next = r.finite("step size")?;
        let h_previous = r.finite("previous step size")?;
        let err_previous = r.finite("previous error")?;
        if !(rtol > 0.0 && rtol < 1.0 && h_next > 0.0 && h_previous >= 0.0 && err_previous >= 0.0) {
            return Err("the integrator settings are out of range".into());
        }
        let y = read_vector(r, "state")?;
        let dense = if r.bool()? {
            let t0 = r.finite("step start")?;
            let h = r.finite("step size")?;
            if !(h > 0.0 && t0 < t) {
                return Err("the last step is inconsistent".into());
            }
            Some(Dense {
                t0,
                h,
                y0: read_vector(r, "state")?,
                y1: read_vector(r, "state")?,
                c3: read_vector(r, "dense output")?,
                c4: read_vector(r, "dense output")?,
            })
        } else {
            None
        };
        Ok(Rodas4 {
            t,
            y,
            rtol,
            horizon_share: super::horizon_share(rtol),
            h_next,
            h_previous,
            err_previous,
            dense,
            stats: Stats::decode(r)?,
        })
    }
}

impl<const N: usize> Rodas4<N> {
    fn accept<S: OdeSystem<N>>(
        &mut self,
        system: &S,
        mut attempt: Attempt<N>,
        t_end: f64,
        linearization: &Linearization<N>,
        nominal: &SVector<f64, N>,
    ) -> Result<StepEnd, SolverError> {
        super::flush_subnormals(&mut attempt.y);
        if system.event_indicator(&attempt.y) >= 0.0 {
            self.t = t_end;
            self.y = attempt.y;
            self.dense = Some(attempt.dense);
            return Ok(StepEnd::Step);
        }
        // Locate the crossing on the dense output, then redo the step to it
        // so the state there is integrated, not interpolated.
        let dense = attempt.dense;
        let (g0, g1) = (system.event_indicator(&self.y), system.event_indicator(&attempt.y));
        let t_event = super::locate_crossing(|t| system.event_indicator(&dense.at(t)), self.t, t_end, g0, g1);
        self.stats.events += 1;
        let h_event = t_event - self.t;
        if h_event > super::min_step(self.t) {
            let mut redone = self.attempt(system, linearization, h_event, nominal)?;
            super::flush_subnormals(&mut redone.y);
            self.y = redone.y;
            self.dense = Some(redone.dense);
        }
        self.t = t_event;
        Ok(StepEnd::Event)
    }

    fn attempt<S: OdeSystem<N>>(
        &mut self,
        system: &S,
        linearization: &Linearization<N>,
        h: f64,
        nominal: &SVector<f64, N>,
    ) -> Result<Attempt<N>, SolverError> {
        let (t, y) = (self.t, self.y);
        let Linearization { f0, jacobian, dfdt } = linearization;
        // A system that broke its declared structure is a model error; it
        // is reported as a singular matrix, and the tests would catch it.
        let m = S::DIAGONAL_STATES;
        let lu =
            Lu::new(1.0 / (GAMMA * h), jacobian, &S::DIAGONAL_ORDER, m).ok_or(SolverError::SingularMatrix { t })?;
        self.stats.lu_factorizations += 1;
        let solve = |rhs: SVector<f64, N>| -> Result<SVector<f64, N>, SolverError> {
            let mut k = lu.solve(rhs, m);
            super::flush_subnormals(&mut k);
            Ok(k)
        };
        let mut rhs = |t: f64, y: &SVector<f64, N>| {
            self.stats.rhs_evaluations += 1;
            system.rhs(t, y)
        };
        // Each stage's right-hand side is added last: the terms from earlier
        // stages are summed while it is being evaluated.
        let k1 = solve(f0 + dfdt * (h * D1))?;
        let k2 = solve(rhs(t + C2 * h, &(y + k1 * A21)) + (dfdt * (h * D2) + k1 * (C21 / h)))?;
        let k3 = solve(rhs(t + C3 * h, &(y + k1 * A31 + k2 * A32)) + (dfdt * (h * D3) + (k1 * C31 + k2 * C32) / h))?;
        let k4 = solve(
            rhs(t + C4 * h, &(y + k1 * A41 + k2 * A42 + k3 * A43))
                + (dfdt * (h * D4) + (k1 * C41 + k2 * C42 + k3 * C43) / h),
        )?;
        let stage5 = y + k1 * A51 + k2 * A52 + k3 * A53 + k4 * A54;
        let k5 = solve(rhs(t + h, &stage5) + (k1 * C51 + k2 * C52 + k3 * C53 + k4 * C54) / h)?;
        let stage6 = stage5 + k5;
        let k6 = solve(rhs(t + h, &stage6) + (k1 * C61 + k2 * C62 + k3 * C63 + k4 * C64 + k5 * C65) / h)?;
        let y_new = stage6 + k6;
        let err2 = super::error_norm_squared(&k6, &y, &y_new, nominal, self.rtol);
        Ok(Attempt {
            y: y_new,
            err2,
            dense: Dense {
                t0: t,
                h,
                y0: y,
                y1: y_new,
                c3: k1 * D21 + k2 * D22 + k3 * D23 + k4 * D24 + k5 * D25,
                c4: k1 * D31 + k2 * D32 + k3 * D33 + k4 * D34 + k5 * D35,
            },
        })
    }
}

fn write_vector<const N: usize>(w: &mut Writer, v: &SVector<f64, N>) {
    w.f64s(v.as_slice());
}

impl Stats {
    pub fn encode(&self, w: &mut Writer) {
        for n in [
            self.rhs_evaluations,
            self.jacobian_evaluations,
            self.lu_factorizations,
            self.accepted_steps,
            self.rejected_steps,
            self.events,
        ] {
            w.u64(n);
        }
    }

    pub fn decode(r: &mut Reader) -> Result<Self, DecodeError> {
        Ok(Stats {
            rhs_evaluations: r.u64()?,
            jacobian_evaluations: r.u64()?,
            lu_factorizations: r.u64()?,
            accepted_steps: r.u64()?,
            rejected_steps: r.u64()?,
            events: r.u64()?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;

    /// Stiff linear test problem with a known solution (Prothero–Robinson):
    /// y' = -1000 (y - cos wt) - w sin wt, y = cos wt; plus a driven first-order
    /// lag y' = -y + cos wt. The frequency w makes the step size, not the
    /// step limit, set the error. The event is where y reaches `event_level`.
    struct Test {
        event_level: f64,
    }

    const W: f64 = 10.0;

    impl OdeSystem<2> for Test {
        fn rhs(&self, t: f64, y: &SVector<f64, 2>) -> SVector<f64, 2> {
            let (sin, cos) = (W * t).sin_cos();
            Vector2::new(-1000.0 * (y[0] - cos) - W * sin, -y[1] + cos)
        }
        fn rhs_and_jacobian(
            &self,
            t: f64,
            y: &SVector<f64, 2>,
        ) -> (SVector<f64, 2>, SMatrix<f64, 2, 2>, SVector<f64, 2>) {
            let (sin, cos) = (W * t).sin_cos();
            (
                self.rhs(t, y),
                SMatrix::<f64, 2, 2>::new(-1000.0, 0.0, 0.0, -1.0),
                Vector2::new(-1000.0 * W * sin - W * W * cos, -W * sin),
            )
        }
        fn event_indicator(&self, y: &SVector<f64, 2>) -> f64 {
            y[0] - self.event_level
        }
        fn nominal(&self) -> SVector<f64, 2> {
            Vector2::new(1.0, 1.0)
        }
    }

    fn exact(t: f64) -> Vector2<f64> {
        // y1 = cos wt; y1' = -y1 + cos wt with y1(0) = 0.
        let (sin, cos) = (W * t).sin_cos();
        Vector2::new(cos, (cos + W * sin - (-t).exp()) / (1.0 + W * W))
    }

    #[test]
    fn converges_with_the_tolerance_and_lands_on_the_limit() {
        let mut errors = Vec::new();
        for rtol in [1e-5, 1e-8] {
            let mut solver = Rodas4::new(0.0, Vector2::new(1.0, 0.0), rtol);
            while solver.t() < 0.9 {
                solver.step(&Test { event_level: -2.0 }, 0.9).unwrap();
            }
            assert_eq!(solver.t(), 0.9);
            errors.push((solver.y() - exact(0.9)).amax());
        }
        assert!(errors[0] < 1e-4 && errors[1] < 1e-7, "{errors:?}");
        assert!(errors[1] < errors[0] / 30.0, "{errors:?}");
    }

    #[test]
    fn dense_output_is_accurate_inside_steps_and_events_are_located() {
        let mut solver = Rodas4::new(0.0, Vector2::new(1.0, 0.0), 1e-8);
        let mut worst: f64 = 0.0;
        loop {
            let end = solver.step(&Test { event_level: 0.5 }, 2.0).unwrap();
            let (a, b) = (solver.t_previous(), solver.t());
            for i in 1..4 {
                let t = a + (b - a) * f64::from(i) / 4.0;
                worst = worst.max((solver.interpolate(t) - exact(t)).amax());
            }
            if end == StepEnd::Event {
                break;
            }
        }
        assert!(worst < 1e-6, "dense output error {worst}");
        // Where cos wt = 0.5.
        let t_event = std::f64::consts::FRAC_PI_3 / W;
        assert!((solver.t() - t_event).abs() < 1e-7, "event at {}", solver.t());
    }
}
