//! Hydraulic circuit (paper eqs. 13–18) and the distributor spool (model documentation §2.5).

use super::Params;

/// Flow through an orifice of resistance `r` at pressure drop `dp`,
/// Q = sgn(dp)·sqrt(|dp|/r), with an odd cubic inside |dp| < dp_lam that
/// matches value and slope at the band's edge (finite Jacobian at dp = 0).
/// Returns (Q, dQ/d(dp)); dQ/dr is always -Q/(2r).
pub fn orifice(dp: f64, r: f64, dp_lam: f64) -> (f64, f64) {
    if dp.abs() >= dp_lam {
        let q = (dp.abs() / r).sqrt();
        (q.copysign(dp), q / (2.0 * dp.abs()))
    } else {
        let q_lam = (dp_lam / r).sqrt();
        let s = dp / dp_lam;
        (q_lam * s * (1.25 - 0.25 * s * s), q_lam / dp_lam * (1.25 - 0.75 * s * s))
    }
}

/// Pressure band (Pa) in which the anti-cavitation valve's kink at 0 Pa is
/// rounded off by a quadratic, so the right-hand side stays C¹.
pub const CAVITATION_BAND: f64 = 5.0;

/// Anti-cavitation inflow G·max(0, -p), smoothed in |p| < CAVITATION_BAND.
/// Returns (Q, dQ/dp).
pub fn cavitation_inflow(p: f64, g: f64) -> (f64, f64) {
    let e = CAVITATION_BAND;
    if p >= e {
        (0.0, 0.0)
    } else if p <= -e {
        (-g * p, -g)
    } else {
        let s = e - p;
        (g * s * s / (4.0 * e), -g * s / (2.0 * e))
    }
}

/// Supply pressure pG(t) and its time derivative (eq. 18).
pub fn supply_pressure(params: &Params, t: f64) -> (f64, f64) {
    let (sin, cos) = libm::sincos(params.pg_omega * t);
    (params.pg_mean + params.pg_amp * sin, params.pg_amp * params.pg_omega * cos)
}

/// One stretch of the spool's travel: from opening `u0` at `t0` towards the
/// command at the rate limit 1/t_open, then at rest. Valve segments end at
/// the kinks of u(t), which the integrator treats as time events.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Valve {
    pub t0: f64,
    pub u0: f64,
    pub command: f64,
}

impl Valve {
    /// Time at which the spool reaches the command (t0 if it is there).
    pub fn kink_time(&self, t_open: f64) -> f64 {
        self.t0 + (self.command - self.u0).abs() * t_open
    }

    pub fn is_moving(&self) -> bool {
        self.u0 != self.command
    }

    /// Spool at rest in the centre: supply blocked, both lines to the tank.
    pub fn is_centred(&self) -> bool {
        self.u0 == 0.0 && self.command == 0.0
    }

    /// Opening u(t) and du/dt inside this segment.
    pub fn opening(&self, t: f64, t_open: f64) -> (f64, f64) {
        if !self.is_moving() {
            return (self.u0, 0.0);
        }
        let rate = (self.command - self.u0).signum() / t_open;
        (self.u0 + rate * (t - self.t0), rate)
    }

    /// The segment that starts at the kink.
    pub fn at_rest(&self, t_open: f64) -> Valve {
        Valve { t0: self.kink_time(t_open), u0: self.command, command: self.command }
    }
}

/// Distributor flows at one instant, with the derivatives the Jacobian needs.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Flows {
    pub pg: f64,
    pub u: f64,
    pub r1: f64,
    pub r2: f64,
    /// Flow into line 1 (from the supply, or from the tank when centred).
    pub q1: f64,
    /// Flow out of line 2 to the tank.
    pub q2: f64,
    pub dq1_dp1: f64,
    pub dq2_dp2: f64,
    pub dq1_dt: f64,
    pub dq2_dt: f64,
}

/// Flows through the distributor at time t with line pressures p1, p2.
pub fn distributor(params: &Params, valve: &Valve, t: f64, p1: f64, p2: f64) -> Flows {
    let (pg, dpg_dt) = supply_pressure(params, t);
    let (u, du_dt) = valve.opening(t, params.t_open);
    let r1 = params.r1_closed + u * (params.r1_open - params.r1_closed);
    let r2 = params.r2_closed + u * (params.r2_open - params.r2_closed);
    let (q2, dq2_ddp) = orifice(p2 - params.p0, r2, params.dp_lam);
    let dq2_dt = -q2 / (2.0 * r2) * (params.r2_open - params.r2_closed) * du_dt;
    if valve.is_centred() {
        let (q1, dq1_ddp) = orifice(params.p0 - p1, r1, params.dp_lam);
        return Flows { pg, u, r1, r2, q1, q2, dq1_dp1: -dq1_ddp, dq2_dp2: dq2_ddp, dq1_dt: 0.0, dq2_dt };
    }
    let (q1, dq1_ddp) = orifice(pg - p1, r1, params.dp_lam);
    let dq1_dt = dq1_ddp * dpg_dt - q1 / (2.0 * r1) * (params.r1_open - params.r1_closed) * du_dt;
    Flows { pg, u, r1, r2, q1, q2, dq1_dp1: -dq1_ddp, dq2_dp2: dq2_ddp, dq1_dt, dq2_dt }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn orifice_is_continuous_with_continuous_slope_and_matches_the_square_root() {
        let (r, band) = (2.45e12, 1e3);
        for dp in [band, -band] {
            let inside = orifice(dp * (1.0 - 1e-12), r, band);
            let outside = orifice(dp * (1.0 + 1e-12), r, band);
            assert!((inside.0 - outside.0).abs() < 1e-9 * outside.0.abs());
            assert!((inside.1 - outside.1).abs() < 1e-6 * outside.1.abs());
        }
        let (q, slope) = orifice(4e6, r, band);
        assert!((q - (4e6_f64 / r).sqrt()).abs() < 1e-18);
        let numeric = (orifice(4e6 + 1.0, r, band).0 - orifice(4e6 - 1.0, r, band).0) / 2.0;
        assert!((numeric - slope).abs() < 1e-6 * slope);
        assert_eq!(orifice(0.0, r, band).0, 0.0);
    }

    #[test]
    fn cavitation_inflow_is_c1_and_acts_only_below_zero() {
        let g = 1e-8;
        assert_eq!(cavitation_inflow(1e5, g).0, 0.0);
        assert!((cavitation_inflow(-1e5, g).0 - 1e-3).abs() < 1e-15);
        for p in [CAVITATION_BAND, -CAVITATION_BAND] {
            let a = cavitation_inflow(p * (1.0 - 1e-9), g);
            let b = cavitation_inflow(p * (1.0 + 1e-9), g);
            assert!((a.0 - b.0).abs() < 1e-14 && (a.1 - b.1).abs() < 1e-14);
        }
    }

    #[test]
    fn spool_ramps_at_the_rate_limit_and_rests_at_the_command() {
        let valve = Valve { t0: 0.0, u0: 0.0, command: 1.0 };
        assert!((valve.kink_time(0.04) - 0.04).abs() < 1e-15);
        assert!((valve.opening(0.02, 0.04).0 - 0.5).abs() < 1e-15);
        let rest = valve.at_rest(0.04);
        assert!(!rest.is_moving() && rest.u0 == 1.0 && !rest.is_centred());
        let closing = Valve { t0: 1.0, u0: 0.5, command: 0.0 };
        assert!((closing.kink_time(0.04) - 1.02).abs() < 1e-15);
        assert!(!closing.is_centred() && closing.at_rest(0.04).is_centred());
    }
}
