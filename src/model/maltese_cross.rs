//! Kinematics of the Maltese cross (paper eqs. 1–5) in terms of zones of the
//! motor angle: engagement `k` is zone `2k`, the dwell after it zone `2k + 1`.
//! Inside a zone the formulas are smooth and are continued smoothly beyond its
//! edges, so the integrator sees no kink until it has located the edge.

use std::f64::consts::PI;

use super::Params;

/// Geometry of the cross and of the gears in front of it.
#[derive(Clone, Copy, Debug)]
pub struct Cross {
    mu: f64,
    alpha_e: f64,
    roller_pitch: f64,
    slot_pitch: f64,
    alpha0: f64,
    i13: f64,
    beta_at_zero: f64,
}

/// Transmission ratio and its derivatives at one motor angle: what the
/// equations of motion need.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ratio {
    /// Transmission ratio dbeta/dalpha.
    pub i3: f64,
    /// di3/dalpha.
    pub di3: f64,
    /// d²i3/dalpha², needed by the Jacobian.
    pub d2i3: f64,
}

impl Ratio {
    /// In a dwell the cross stands still.
    const DWELL: Ratio = Ratio { i3: 0.0, di3: 0.0, d2i3: 0.0 };
}

/// Angles at one motor angle: what the outputs add.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Angles {
    /// Driver angle relative to the nearest roller.
    pub alpha: f64,
    /// Cross angle, continuous over passes.
    pub beta: f64,
}

impl Cross {
    pub fn new(params: &Params) -> Self {
        let mut cross = Cross {
            mu: params.mu(),
            alpha_e: params.alpha_e(),
            roller_pitch: 2.0 * PI / f64::from(params.n_rollers),
            slot_pitch: 2.0 * PI / f64::from(params.n_slots),
            alpha0: params.alpha0,
            i13: params.i13,
            beta_at_zero: 0.0,
        };
        cross.beta_at_zero = cross.angles(cross.zone_of(0.0), 0.0).beta;
        cross
    }

    /// Cross angle at phi1 = 0, the origin of the conveyor position.
    pub fn beta_at_zero(&self) -> f64 {
        self.beta_at_zero
    }

    fn theta(&self, phi1: f64) -> f64 {
        self.alpha0 + self.i13 * phi1
    }

    fn phi_of_theta(&self, theta: f64) -> f64 {
        (theta - self.alpha0) / self.i13
    }

    /// Zone containing phi1; an edge counts as engaged (|alpha| <= alpha_e).
    pub fn zone_of(&self, phi1: f64) -> i64 {
        let theta = self.theta(phi1);
        let k = ((theta + self.roller_pitch / 2.0) / self.roller_pitch).floor();
        let alpha = theta - k * self.roller_pitch;
        let k = k as i64;
        if alpha.abs() <= self.alpha_e {
            2 * k
        } else if alpha > 0.0 {
            2 * k + 1
        } else {
            2 * k - 1
        }
    }

    /// Motor angles (lower, upper) of the edges of a zone.
    pub fn zone_bounds(&self, zone: i64) -> (f64, f64) {
        let k = zone.div_euclid(2) as f64;
        let centre = k * self.roller_pitch;
        let (lo, hi) = if zone.rem_euclid(2) == 0 {
            (centre - self.alpha_e, centre + self.alpha_e)
        } else {
            (centre + self.alpha_e, centre + self.roller_pitch - self.alpha_e)
        };
        (self.phi_of_theta(lo), self.phi_of_theta(hi))
    }

    pub fn is_engaged(zone: i64) -> bool {
        zone.rem_euclid(2) == 0
    }

    /// Roller passes completed since phi1 = 0 when the drive is in this zone
    /// (a start in a dwell counts from there).
    pub fn passes(&self, zone: i64) -> i64 {
        let ends_before = |zone: i64| (zone + 1).div_euclid(2);
        ends_before(zone) - ends_before(self.zone_of(0.0))
    }

    /// Transmission ratio in `zone` at phi1 (the zone's formulas, continued
    /// smoothly beyond its edges).
    #[inline(always)]
    pub fn ratio(&self, zone: i64, phi1: f64) -> Ratio {
        if !Self::is_engaged(zone) {
            return Ratio::DWELL;
        }
        let (sin, cos) = libm::sincos(self.engaged_angle(zone, phi1));
        self.engaged_ratio(sin, cos)
    }

    /// Driver and cross angles in `zone` at phi1.
    pub fn angles(&self, zone: i64, phi1: f64) -> Angles {
        self.ratio_and_angles(zone, phi1).1
    }

    /// Ratio and angles together: the outputs need both, and in an
    /// engagement they share one sine and cosine.
    #[inline(always)]
    pub fn ratio_and_angles(&self, zone: i64, phi1: f64) -> (Ratio, Angles) {
        let theta = self.theta(phi1);
        let nearest = ((theta + self.roller_pitch / 2.0) / self.roller_pitch).floor();
        let alpha = theta - nearest * self.roller_pitch;
        let k = zone.div_euclid(2) as f64;
        if !Self::is_engaged(zone) {
            return (Ratio::DWELL, Angles { alpha, beta: k * self.slot_pitch + self.slot_pitch / 2.0 });
        }
        let (sin, cos) = libm::sincos(self.engaged_angle(zone, phi1));
        let beta = k * self.slot_pitch + libm::atan2(sin, self.mu - cos);
        (self.engaged_ratio(sin, cos), Angles { alpha, beta })
    }

    /// The driver's angle from the roller of engagement `zone`.
    #[inline(always)]
    fn engaged_angle(&self, zone: i64, phi1: f64) -> f64 {
        self.theta(phi1) - zone.div_euclid(2) as f64 * self.roller_pitch
    }

    /// The engagement's ratio from the sine and cosine of its driver angle.
    #[inline(always)]
    fn engaged_ratio(&self, sin: f64, cos: f64) -> Ratio {
        let mu = self.mu;
        let denominator = mu * mu - 2.0 * mu * cos + 1.0;
        let inverse = 1.0 / denominator;
        let scale = mu * (1.0 - mu * mu) * inverse * inverse;
        Ratio {
            i3: (mu * cos - 1.0) * inverse,
            di3: scale * sin,
            d2i3: scale * (cos * denominator - 4.0 * mu * sin * sin) * inverse,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::variables::start_params;

    fn cross() -> Cross {
        Cross::new(&start_params().0)
    }

    #[test]
    fn i3_is_the_derivative_of_beta_and_di3_of_i3() {
        let cross = cross();
        let (lo, hi) = cross.zone_bounds(0);
        let step = 1e-3;
        for i in 1..50 {
            let phi = lo + (hi - lo) * f64::from(i) / 50.0;
            let at = |p: f64| cross.ratio(0, p);
            let beta = |p: f64| cross.angles(0, p).beta;
            let dalpha = cross.i13 * step;
            let numeric_i3 = (beta(phi + step) - beta(phi - step)) / (2.0 * dalpha);
            let numeric_di3 = (at(phi + step).i3 - at(phi - step).i3) / (2.0 * dalpha);
            let numeric_d2i3 = (at(phi + step).di3 - at(phi - step).di3) / (2.0 * dalpha);
            assert!((numeric_i3 - at(phi).i3).abs() < 1e-7, "i3 at phi {phi}");
            assert!((numeric_di3 - at(phi).di3).abs() < 1e-6, "di3 at phi {phi}");
            assert!((numeric_d2i3 - at(phi).d2i3).abs() < 1e-5, "d2i3 at phi {phi}");
        }
    }

    #[test]
    fn i3_vanishes_at_the_edges_and_beta_is_continuous_over_zones() {
        let cross = cross();
        for zone in -3..6 {
            let (lo, hi) = cross.zone_bounds(zone);
            assert!(hi > lo);
            let (below, above) = (cross.angles(zone, hi), cross.angles(zone + 1, hi));
            assert!((below.beta - above.beta).abs() < 1e-12, "beta jumps at the top of zone {zone}");
            assert!(cross.ratio(zone, hi).i3.abs() < 1e-12 && cross.ratio(zone + 1, hi).i3.abs() < 1e-12);
            assert_eq!(cross.zone_bounds(zone + 1).0, hi);
        }
    }

    #[test]
    fn passes_count_from_the_start_zone() {
        let cross = cross();
        assert_eq!(cross.passes(0), 0);
        assert_eq!(cross.passes(1), 1);
        assert_eq!(cross.passes(2), 1);
        assert_eq!(cross.passes(-1), 0);
        let mut params = start_params().0;
        params.alpha0 = 1.5; // in the dwell after roller 0
        let from_dwell = Cross::new(&params);
        assert_eq!(from_dwell.zone_of(0.0), 1);
        assert_eq!(from_dwell.passes(1), 0);
        assert_eq!(from_dwell.passes(3), 1);
    }

    #[test]
    fn one_pass_turns_the_cross_by_one_slot_and_the_start_is_an_entering_roller() {
        let cross = cross();
        assert_eq!(cross.zone_of(0.0), 0);
        let (_, hi) = cross.zone_bounds(0);
        let (_, next_hi) = cross.zone_bounds(2);
        let turn = cross.angles(2, next_hi).beta - cross.angles(0, hi).beta;
        assert!((turn - 2.0 * PI / 6.0).abs() < 1e-12);
        assert!(cross.ratio(0, 0.0).i3.abs() < 1e-12 && (cross.angles(0, 0.0).beta + PI / 6.0).abs() < 1e-12);
        // Peak ratio of a shock-free six-slot cross is 1/(mu - 1) = 1.
        assert!((cross.ratio(0, hi / 2.0).i3 - 1.0).abs() < 1e-12);
    }
}
