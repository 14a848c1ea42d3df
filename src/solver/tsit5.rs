use nalgebra::SVector;

use super::power::{power, power2};
use super::{locate_crossing, Integrator, OdeSystem, SolverError, Stats, StepEnd};
use crate::codec::{DecodeError, Reader, Writer};

// Tsitouras 5(4) (Tsitouras 2011, "Runge-Kutta pairs of order 5(4)
// satisfying only the first column simplifying assumption"), FSAL, with its
// free dense output of order 4.
const C2: f64 = 0.161;
const C3: f64 = 0.327;
const C4: f64 = 0.9;
const C5: f64 = 0.980_025_540_904_509_7;
const A21: f64 = 0.161;
const A31: f64 = -0.008_480_655_492_356_989;
const A32: f64 = 0.335_480_655_492_357;
const A41: f64 = 2.897_153_057_105_493_5;
const A42: f64 = -6.359_448_489_975_075;
const A43: f64 = 4.362_295_432_869_581_5;
const A51: f64 = 5.325_864_828_439_257;
const A52: f64 = -11.748_883_564_062_828;
const A53: f64 = 7.495_539_342_889_836_5;
const A54: f64 = -0.092_495_066_361_755_25;
const A61: f64 = 5.861_455_442_946_42;
const A62: f64 = -12.920_969_317_847_11;
const A63: f64 = 8.159_367_898_576_159;
const A64: f64 = -0.071_584_973_281_401;
const A65: f64 = -0.028_269_050_394_068_383;
const A71: f64 = 0.096_460_766_818_065_23;
const A72: f64 = 0.01;
const A73: f64 = 0.479_889_650_414_499_6;
const A74: f64 = 1.379_008_574_103_742;
const A75: f64 = -3.290_069_515_436_081;
const A76: f64 = 2.324_710_524_099_774;
const E1: f64 = -0.001_780_011_052_225_777;
const E2: f64 = -0.000_816_434_459_656_746_9;
const E3: f64 = 0.007_880_878_010_261_995;
const E4: f64 = -0.144_711_007_173_262_9;
const E5: f64 = 0.582_357_165_452_555_2;
const E6: f64 = -0.458_082_105_929_186_97;
const E7: f64 = 1.0 / 66.0;
/// Dense output b_i(θ) = Σ_k R[i][k]·θ^(k+1).
const R: [[f64; 4]; 7] = [
    [1.0, -2.763_706_197_274_826, 2.913_255_461_821_912_6, -1.053_088_497_729_021_6],
    [0.0, 0.131_7, -0.223_4, 0.101_7],
    [0.0, 3.930_296_236_894_751_6, -5.941_033_872_131_505, 2.490_627_285_651_253],
    [0.0, -12.411_077_166_933_676, 30.338_188_630_282_32, -16.548_102_889_244_902],
    [0.0, 37.509_313_416_511_04, -88.178_904_894_766_4, 47.379_521_962_819_28],
    [0.0, -27.896_526_289_197_286, 65.091_894_674_793_66, -34.870_657_861_496_61],
    [0.0, 1.5, -4.0, 2.5],
];

/// Safety factor of the step-size proposal. With Hairer's 0.9 about one
/// step in eight was rejected (Dormand–Prince 5(4), the method before), in
/// step with the 15 Hz supply ripple (the error of a step of nearly constant
/// size follows the ripple's phase); 0.8 rejects about one in a hundred at
/// the same work for the same error, and does so for Tsitouras' method too.
const SAFETY: f64 = 0.8;
/// Exponents of the PI step-size controller (as Hairer's DOPRI5, beta = 0.04).
const BETA: f64 = 0.04;
const EXPONENT: f64 = 0.2 - BETA * 0.75;
const MIN_FACTOR: f64 = 0.2;
const MAX_FACTOR: f64 = 10.0;
const MAX_STEP: f64 = 0.05;
const FIRST_STEP: f64 = 1e-6;
/// The local error is held to this share of the requested tolerance: the
/// order-4 dense output, which the outputs between steps come from, needs
/// the margin to stay within the tolerance at every communication point.
const TOLERANCE_SHARE: f64 = 0.3;

#[derive(Clone, Copy, Debug, PartialEq)]
struct Dense<const N: usize> {
    t0: f64,
    h: f64,
    r: [SVector<f64, N>; 5],
}

impl<const N: usize> Dense<N> {
    fn at(&self, t: f64) -> SVector<f64, N> {
        let s = (t - self.t0) / self.h;
        let r = &self.r;
        r[0] + (r[1] + (r[2] + (r[3] + r[4] * s) * s) * s) * s
    }
}

/// Explicit Tsitouras 5(4) integrator for non-stiff systems; the derivative
/// at the current point is kept (first same as last) until the system changes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tsit5<const N: usize> {
    t: f64,
    y: SVector<f64, N>,
    rtol: f64,
    /// horizon_share(rtol), kept: a power per step cost 3–4 % of a run.
    horizon_share: f64,
    h_next: f64,
    err_previous: f64,
    derivative: Option<SVector<f64, N>>,
    dense: Option<Dense<N>>,
    pub stats: Stats,
}

struct Attempt<const N: usize> {
    y: SVector<f64, N>,
    derivative: SVector<f64, N>,
    /// Square of the error norm.
    err2: f64,
    dense: Dense<N>,
}

impl<const N: usize> Integrator<N> for Tsit5<N> {
    fn new(t: f64, y: SVector<f64, N>, rtol: f64) -> Self {
        Tsit5 {
            t,
            y,
            rtol,
            horizon_share: super::horizon_share(rtol),
            h_next: FIRST_STEP,
            err_previous: 1e-4,
            derivative: None,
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

    fn t_previous(&self) -> f64 {
        self.dense.map_or(self.t, |d| d.t0)
    }

    fn restart(&mut self, t: f64, y: SVector<f64, N>) {
        self.t = t;
        self.y = y;
        self.dense = None;
        self.derivative = None;
    }

    fn jump(&mut self, y: SVector<f64, N>) {
        self.y = y;
        self.derivative = None;
    }

    fn interpolate(&self, t: f64) -> SVector<f64, N> {
        match self.dense {
            Some(d) if t != self.t => d.at(t),
            _ => self.y,
        }
    }

    fn step<S: OdeSystem<N>>(&mut self, system: &S, t_limit: f64) -> Result<StepEnd, SolverError> {
        let k1 = match self.derivative {
            Some(k1) => k1,
            None => {
                self.stats.rhs_evaluations += 1;
                system.rhs(self.t, &self.y)
            }
        };
        if !super::all_finite(k1.as_slice()) {
            return Err(SolverError::NonFiniteState { t: self.t });
        }
        let nominal = system.nominal();
        let max_step = MAX_STEP.min(self.horizon_share * system.smooth_horizon(&self.y, &k1));
        let mut rejected = false;
        loop {
            let (h, lands) = super::plan_step(self.t, t_limit, self.h_next, max_step)?;
            let attempt = self.attempt(system, &k1, h, &nominal);
            let err2 = attempt.err2;
            if err2 <= 1.0 {
                // h·SAFETY·err^-EXPONENT·err_previous^BETA, from err² directly.
                let growth =
                    (power2(err2, -0.5 * EXPONENT, self.err_previous, BETA) * SAFETY).clamp(MIN_FACTOR, MAX_FACTOR);
                let mut h_new = h * growth;
                if rejected {
                    h_new = h_new.min(h);
                }
                self.h_next = if lands { h_new.max(self.h_next) } else { h_new };
                self.err_previous = err2.sqrt().max(1e-4);
                self.stats.accepted_steps += 1;
                let t_end = if lands { t_limit } else { self.t + h };
                return Ok(self.accept(system, attempt, t_end, &k1, &nominal));
            }
            self.stats.rejected_steps += 1;
            rejected = true;
            self.h_next =
                if err2.is_finite() { h / (power(err2, 0.1) / SAFETY).min(1.0 / MIN_FACTOR) } else { h * MIN_FACTOR };
            if self.h_next < super::min_step(self.t) {
                return Err(SolverError::StepSizeUnderflow { t: self.t, h: self.h_next });
            }
        }
    }

    /// Writes the whole integrator state, lookahead included.
    fn encode(&self, w: &mut Writer) {
        w.f64s(&[self.t, self.rtol, self.h_next, self.err_previous]);
        w.f64s(self.y.as_slice());
        w.bool(self.derivative.is_some());
        if let Some(derivative) = &self.derivative {
            w.f64s(derivative.as_slice());
        }
        w.bool(self.dense.is_some());
        if let Some(d) = &self.dense {
            w.f64s(&[d.t0, d.h]);
            for r in &d.r {
                w.f64s(r.as_slice());
            }
        }
        self.stats.encode(w);
    }

    fn decode(r: &mut Reader) -> Result<Self, DecodeError> {
        let t = r.finite("integrator time")?;
        let rtol = r.finite("tolerance")?;
        let h_next = r.finite("step size")?;
        let err_previous = r.finite("previous error")?;
        if !(rtol > 0.0 && rtol < 1.0 && h_next > 0.0 && err_previous > 0.0) {
            return Err("the integrator settings are out of range".into());
        }
        let y = super::read_vector(r, "state")?;
        let derivative = if r.bool()? { Some(super::read_vector(r, "derivative")?) } else { None };
        let dense = if r.bool()? {
            let t0 = r.finite("step start")?;
            let h = r.finite("step size")?;
            if !(h > 0.0 && t0 < t) {
                return Err("the last step is inconsistent".into());
            }
            let mut coefficients = [SVector::zeros(); 5];
            for c in coefficients.iter_mut() {
                *c = super::read_vector(r, "dense output")?;
            }
            Some(Dense { t0, h, r: coefficients })
        } else {
            None
        };
        Ok(Tsit5 {
            t,
            y,
            rtol,
            horizon_share: super::horizon_share(rtol),
            h_next,
            err_previous,
            derivative,
            dense,
            stats: Stats::decode(r)?,
        })
    }

    fn stats(&self) -> Stats {
        self.stats
    }
}

impl<const N: usize> Tsit5<N> {
    fn accept<S: OdeSystem<N>>(
        &mut self,
        system: &S,
        mut attempt: Attempt<N>,
        t_end: f64,
        k1: &SVector<f64, N>,
        nominal: &SVector<f64, N>,
    ) -> StepEnd {
        super::flush_subnormals(&mut attempt.y);
        let (g0, g1) = (system.event_indicator(&self.y), system.event_indicator(&attempt.y));
        if g1 >= 0.0 {
            self.t = t_end;
            self.y = attempt.y;
            self.derivative = Some(attempt.derivative);
            self.dense = Some(attempt.dense);
            return StepEnd::Step;
        }
        let dense = attempt.dense;
        let t_event = locate_crossing(|t| system.event_indicator(&dense.at(t)), self.t, t_end, g0, g1);
        self.stats.events += 1;
        let h_event = t_event - self.t;
        if h_event > super::min_step(self.t) {
            let mut redone = self.attempt(system, k1, h_event, nominal);
            super::flush_subnormals(&mut redone.y);
            self.y = redone.y;
            self.dense = Some(redone.dense);
        }
        self.derivative = None;
        self.t = t_event;
        StepEnd::Event
    }

    fn attempt<S: OdeSystem<N>>(
        &mut self,
        system: &S,
        k1: &SVector<f64, N>,
        h: f64,
        nominal: &SVector<f64, N>,
    ) -> Attempt<N> {
        let (t, y) = (self.t, self.y);
        self.stats.rhs_evaluations += 6;
        // Stage states as y + Σ k_j·(h·a_ij) from the left: each waits on its
        // last derivative for one multiply-add only.
        let k2 = system.rhs(t + C2 * h, &(y + k1 * (h * A21)));
        let k3 = system.rhs(t + C3 * h, &(y + k1 * (h * A31) + k2 * (h * A32)));
        let k4 = system.rhs(t + C4 * h, &(y + k1 * (h * A41) + k2 * (h * A42) + k3 * (h * A43)));
        let k5 = system.rhs(t + C5 * h, &(y + k1 * (h * A51) + k2 * (h * A52) + k3 * (h * A53) + k4 * (h * A54)));
        let k6 = system
            .rhs(t + h, &(y + k1 * (h * A61) + k2 * (h * A62) + k3 * (h * A63) + k4 * (h * A64) + k5 * (h * A65)));
        let y_new =
            y + k1 * (h * A71) + k2 * (h * A72) + k3 * (h * A73) + k4 * (h * A74) + k5 * (h * A75) + k6 * (h * A76);
        let k7 = system.rhs(t + h, &y_new);
        let error = (k1 * E1 + k2 * E2 + k3 * E3 + k4 * E4 + k5 * E5 + k6 * E6 + k7 * E7) * h;
        let err2 = super::error_norm_squared(&error, &y, &y_new, nominal, self.rtol * TOLERANCE_SHARE);
        let finite = super::all_finite(k7.as_slice());
        let k = [*k1, k2, k3, k4, k5, k6, k7];
        let theta_coefficient =
            |p: usize| k.iter().zip(&R).fold(SVector::zeros(), |sum, (ki, r)| sum + ki * (r[p] * h));
        Attempt {
            y: y_new,
            derivative: k7,
            err2: if finite { err2 } else { f64::INFINITY },
            dense: Dense {
                t0: t,
                h,
                r: [y, theta_coefficient(0), theta_coefficient(1), theta_coefficient(2), theta_coefficient(3)],
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{SMatrix, Vector2};

    /// Harmonic oscillator y'' = -y with y(0) = 1; event where y[0] = 0.5.
    struct Oscillator;

    impl OdeSystem<2> for Oscillator {
        fn rhs(&self, _t: f64, y: &SVector<f64, 2>) -> SVector<f64, 2> {
            Vector2::new(y[1], -y[0])
        }
        fn rhs_and_jacobian(
            &self,
            t: f64,
            y: &SVector<f64, 2>,
        ) -> (SVector<f64, 2>, SMatrix<f64, 2, 2>, SVector<f64, 2>) {
            (self.rhs(t, y), SMatrix::<f64, 2, 2>::new(0.0, 1.0, -1.0, 0.0), SVector::zeros())
        }
        fn event_indicator(&self, y: &SVector<f64, 2>) -> f64 {
            y[0] - 0.5
        }
        fn nominal(&self) -> SVector<f64, 2> {
            Vector2::new(1.0, 1.0)
        }
    }

    /// The tableau as rounded to doubles: each stage at its node, the weights
    /// of order 5 on the bushy trees and on one tall one, the error weights
    /// summing to zero, and the dense output ending on the step's weights
    /// with order 4 on the bushy trees for every θ.
    #[test]
    fn tableau_meets_its_order_conditions() {
        let a: [&[f64]; 7] = [
            &[],
            &[A21],
            &[A31, A32],
            &[A41, A42, A43],
            &[A51, A52, A53, A54],
            &[A61, A62, A63, A64, A65],
            &[A71, A72, A73, A74, A75, A76],
        ];
        let c = [0.0, C2, C3, C4, C5, 1.0, 1.0];
        for (row, ci) in a.iter().zip(c) {
            assert!((row.iter().sum::<f64>() - ci).abs() < 1e-14, "row sum against c = {ci}");
        }
        let b = a[6];
        for k in 0..5 {
            let quadrature: f64 = b.iter().zip(c).map(|(bi, ci)| bi * ci.powi(k)).sum();
            assert!((quadrature - 1.0 / f64::from(k + 1)).abs() < 1e-14, "Σ b c^{k}");
        }
        let tall: f64 = (0..6).map(|i| b[i] * (0..i).map(|j| a[i][j] * c[j]).sum::<f64>()).sum();
        assert!((tall - 1.0 / 6.0).abs() < 1e-14, "Σ b a c = {tall}");
        assert!([E1, E2, E3, E4, E5, E6, E7].iter().sum::<f64>().abs() < 1e-14);
        let weight = |i: usize, theta: f64| R[i].iter().rev().fold(0.0, |acc, r| (acc + r) * theta);
        for (i, bi) in b.iter().enumerate() {
            assert!((weight(i, 1.0) - bi).abs() < 1e-13, "b_{i}(1)");
        }
        assert!(weight(6, 1.0).abs() < 1e-14);
        for theta in [0.1, 0.5, 0.9] {
            for k in 0..4 {
                let q: f64 = (0..7).map(|i| weight(i, theta) * c[i].powi(k)).sum();
                assert!((q - theta.powi(k + 1) / f64::from(k + 1)).abs() < 1e-13, "θ = {theta}, k = {k}");
            }
        }
    }

    #[test]
    fn accurate_steps_dense_output_and_events() {
        let mut solver = Tsit5::new(0.0, Vector2::new(1.0, 0.0), 1e-9);
        let mut worst: f64 = 0.0;
        loop {
            let end = solver.step(&Oscillator, 10.0).unwrap();
            let (a, b) = (solver.t_previous(), solver.t());
            for i in 1..4 {
                let t = a + (b - a) * f64::from(i) / 4.0;
                worst = worst.max((solver.interpolate(t)[0] - t.cos()).abs());
            }
            if end == StepEnd::Event {
                break;
            }
        }
        assert!(worst < 1e-8, "dense output error {worst}");
        assert!((solver.t() - std::f64::consts::FRAC_PI_3).abs() < 1e-9, "event at {}", solver.t());
    }
}
