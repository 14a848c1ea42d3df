//! Integrator for the drive: an embedded Rosenbrock method (RODAS4, order
//! 4(3), L-stable) with an analytic Jacobian, step-size control, dense output
//! and location of state events. Its whole state is a small `Copy` value, so
//! saving and restoring it is exact. Nothing here knows about the model.

mod lu;
mod rodas4;

pub use rodas4::{Rodas4, StepEnd};

use nalgebra::{SMatrix, SVector};

/// A system y' = f(t, y) with piecewise-smooth structure.
pub trait OdeSystem<const N: usize> {
    fn rhs(&self, t: f64, y: &SVector<f64, N>) -> SVector<f64, N>;

    /// ∂f/∂y and ∂f/∂t at (t, y).
    fn jacobian(&self, t: f64, y: &SVector<f64, N>) -> (SMatrix<f64, N, N>, SVector<f64, N>);

    /// Non-negative while the current formulas hold; the integrator locates
    /// the time where it turns negative and stops there.
    fn event_indicator(&self, y: &SVector<f64, N>) -> f64;

    /// Magnitude below which a component counts as small: its absolute
    /// tolerance is the relative tolerance times this.
    fn nominal(&self) -> SVector<f64, N>;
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
