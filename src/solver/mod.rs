//! Integrators for the drive: an embedded Rosenbrock method (Rodas4P2, order
//! 4(3), L-stable, of the RODAS4 family) with an analytic Jacobian, and an
//! explicit Tsitouras 5(4) for the non-stiff rigid model; both with
//! step-size control, dense output and location of state events. Their whole
//! state is a small `Copy` value, so saving and restoring it is exact.
//! Nothing here knows about the model.

mod lu;
mod power;
mod rodas4;
mod tsit5;

pub use rodas4::{Rodas4, StepEnd};
pub use tsit5::Tsit5;

use nalgebra::{SMatrix, SVector};

use crate::codec::{DecodeError, Reader};

/// A system y' = f(t, y) with piecewise-smooth structure.
pub trait OdeSystem<const N: usize> {
    fn rhs(&self, t: f64, y: &SVector<f64, N>) -> SVector<f64, N>;

    /// f, ∂f/∂y and ∂f/∂t at (t, y), in one pass over the model.
    fn rhs_and_jacobian(&self, t: f64, y: &SVector<f64, N>) -> (SVector<f64, N>, SMatrix<f64, N, N>, SVector<f64, N>);

    /// Non-negative while the current formulas hold; the integrator locates
    /// the time where it turns negative and stops there.
    fn event_indicator(&self, y: &SVector<f64, N>) -> f64;

    /// Magnitude below which a component counts as small: its absolute
    /// tolerance is the relative tolerance times this.
    fn nominal(&self) -> SVector<f64, N>;

    /// Time over which the right-hand side stays smooth from state y with
    /// derivative dydt, as far as the system knows (e.g. until a square root
    /// reaches its branch point): steps are kept to a share of it, because an
    /// embedded error estimate is blind to a singularity inside the step.
    fn smooth_horizon(&self, _y: &SVector<f64, N>, _dydt: &SVector<f64, N>) -> f64 {
        f64::INFINITY
    }

    /// How many states, first in [`OdeSystem::DIAGONAL_ORDER`], meet each
    /// other in the Jacobian only on the diagonal: the linear solves
    /// eliminate them first. The solver checks the structure at every
    /// factorization.
    const DIAGONAL_STATES: usize = 0;
    /// The states in the order of elimination.
    const DIAGONAL_ORDER: [usize; N] = identity();
}

/// 0, 1, …, N − 1.
const fn identity<const N: usize>() -> [usize; N] {
    let mut order = [0; N];
    let mut i = 0;
    while i < N {
        order[i] = i;
        i += 1;
    }
    order
}

/// What the simulation needs of an integrator: it owns the state and steps
/// it towards a limit, keeps its last step for interpolation, and saves
/// itself exactly.
pub trait Integrator<const N: usize>: Copy + std::fmt::Debug {
    fn new(t: f64, y: SVector<f64, N>, rtol: f64) -> Self;
    fn t(&self) -> f64;
    fn y(&self) -> &SVector<f64, N>;
    /// Start of the last accepted step (the current time if there is none).
    fn t_previous(&self) -> f64;
    /// Continues from (t, y), forgetting the last step (after an input change).
    fn restart(&mut self, t: f64, y: SVector<f64, N>);
    /// Replaces the current state (an event's reset), keeping the last step
    /// for interpolation before it.
    fn jump(&mut self, y: SVector<f64, N>);
    /// State at time t inside the last accepted step (or at its end).
    fn interpolate(&self, t: f64) -> SVector<f64, N>;
    /// One accepted step, not beyond `t_limit`, landing on it exactly when it
    /// is reached, cut back to an event where the indicator turns negative.
    fn step<S: OdeSystem<N>>(&mut self, system: &S, t_limit: f64) -> Result<StepEnd, SolverError>;
    fn stats(&self) -> Stats;
    fn encode(&self, w: &mut crate::codec::Writer);
    fn decode(r: &mut Reader) -> Result<Self, DecodeError>;
}

/// Share of the system's smooth horizon one step may cover at tolerance
/// rtol. A step that covers a share s of the way to a singularity has an
/// error the estimate does not see, growing like s^6 for a fifth-order
/// method; so s shrinks like rtol^(1/6), from all of it at 1e-4.
fn horizon_share(rtol: f64) -> f64 {
    power::power(rtol * 1e4, 1.0 / 6.0).min(1.0)
}

/// Smallest step the time resolution allows at t.
fn min_step(t: f64) -> f64 {
    16.0 * f64::EPSILON * t.abs().max(1.0)
}

/// The size of the next attempt from (t, proposal): at most `max_step`,
/// cut to land exactly on `t_limit`, never leaving a sliver before it.
/// Returns the size and whether the step lands on the limit.
fn plan_step(t: f64, t_limit: f64, proposal: f64, max_step: f64) -> Result<(f64, bool), SolverError> {
    let remaining = t_limit - t;
    let h = proposal.min(max_step);
    if h >= remaining * (1.0 - 1e-9) || remaining - h < min_step(t) {
        return Ok((remaining, true));
    }
    if h < min_step(t) {
        return Err(SolverError::StepSizeUnderflow { t, h });
    }
    Ok((h, false))
}

/// Square of the weighted RMS norm of a local error estimate: each component
/// against rtol·(nominal + the larger magnitude at the step's ends). Infinite
/// when the new state is not finite, so the step is rejected. The square: the
/// controllers take its power directly, keeping a square root off the path
/// from one step to the next.
fn error_norm_squared<const N: usize>(
    error: &SVector<f64, N>,
    y0: &SVector<f64, N>,
    y1: &SVector<f64, N>,
    nominal: &SVector<f64, N>,
    rtol: f64,
) -> f64 {
    if !all_finite(y1.as_slice()) {
        return f64::INFINITY;
    }
    let sum: f64 = (0..N).map(|i| (error[i] / (rtol * (nominal[i] + y0[i].abs().max(y1[i].abs())))).powi(2)).sum();
    sum / N as f64
}

/// Whether every value is finite, as a sum of v·0 (0 for finite values, NaN
/// otherwise): the element-wise test through nalgebra's iterators was a
/// branch per element and cost a tenth of a Rosenbrock step.
fn all_finite(values: &[f64]) -> bool {
    values.iter().fold(0.0, |sum, v| sum + v * 0.0) == 0.0
}

/// Sets state components below the smallest normal number to zero. A state
/// that decays towards rest (the motor speed after the pass, the shaft's
/// twist) otherwise enters the subnormal range, where every arithmetic
/// operation on it costs about a hundred times as much: runs that did were
/// 4-7x slower. The change is below 2.3e-308, and applied to every step, so
/// results stay independent of the communication step.
fn flush_subnormals<const N: usize>(y: &mut SVector<f64, N>) {
    for v in y.as_mut_slice() {
        if v.abs() < f64::MIN_POSITIVE {
            *v = 0.0;
        }
    }
}

/// Why the integrator could not go on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SolverError {
    /// The step size fell below what the time resolution allows.
    StepSizeUnderflow { t: f64, h: f64 },
    /// The state or its derivative is not finite.
    NonFiniteState { t: f64 },
    /// The iteration matrix is singular.
    SingularMatrix { t: f64 },
}

impl std::fmt::Display for SolverError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SolverError::StepSizeUnderflow { t, h } => {
                write!(f, "step size underflow at t = {t} s (h = {h:e} s)")
            }
            SolverError::NonFiniteState { t } => write!(f, "the state became non-finite at t = {t} s"),
            SolverError::SingularMatrix { t } => write!(f, "singular iteration matrix at t = {t} s"),
        }
    }
}

/// Work counters, for the benchmark and the debug log.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Stats {
    pub rhs_evaluations: u64,
    pub jacobian_evaluations: u64,
    pub lu_factorizations: u64,
    pub accepted_steps: u64,
    pub rejected_steps: u64,
    pub events: u64,
}

/// Time in [a, b] where a continuous indicator, >= 0 at a and < 0 at b,
/// turns negative (Illinois method; the result is on the negative side).
pub fn locate_crossing(indicator: impl Fn(f64) -> f64, mut a: f64, mut b: f64, mut ga: f64, mut gb: f64) -> f64 {
    let mut side = 0;
    for _ in 0..100 {
        if b - a <= 4.0 * f64::EPSILON * b.abs().max(1.0) {
            break;
        }
        let secant = if ga > 0.0 && gb < 0.0 { (a * gb - b * ga) / (gb - ga) } else { 0.5 * (a + b) };
        let c = if secant > a && secant < b { secant } else { 0.5 * (a + b) };
        let gc = indicator(c);
        if gc < 0.0 {
            (b, gb) = (c, gc);
            if side == -1 {
                ga *= 0.5;
            }
            side = -1;
        } else {
            (a, ga) = (c, gc);
            if side == 1 {
                gb *= 0.5;
            }
            side = 1;
        }
    }
    b
}

fn read_vector<const N: usize>(r: &mut Reader, what: &str) -> Result<SVector<f64, N>, DecodeError> {
    let mut v = SVector::<f64, N>::zeros();
    for x in v.iter_mut() {
        *x = r.finite(what)?;
    }
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn all_finite_finds_every_kind_of_non_finite_value_anywhere() {
        let finite = [0.0, -0.0, 1e308, -1e308, 5e-324, 1.0];
        assert!(all_finite(&finite));
        assert!(all_finite(&[]));
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            for position in 0..finite.len() {
                let mut values = finite;
                values[position] = bad;
                assert!(!all_finite(&values), "{bad} at {position}");
            }
        }
    }
}
