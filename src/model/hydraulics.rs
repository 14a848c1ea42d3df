//! Hydraulic circuit (paper eqs. 13–18), the reversible distributor spool
//! and the source's flow limit (model documentation §2.5, §2.8).

use std::f64::consts::TAU;

use super::{Inputs, Params};

/// Flow through an orifice of resistance `r` at pressure drop `dp`,
/// Q = sgn(dp)·sqrt(|dp|/r), with an odd cubic inside |dp| < dp_lam that
/// matches value and slope at the band's edge (finite Jacobian at dp = 0).
/// Returns (Q, dQ/d(dp)); dQ/dr is always -Q/(2r).
#[inline(always)]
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
#[inline(always)]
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

/// Relative half-width of the band in which the source's flow limit
/// min(Q, Q_max) is rounded off (a quadratic, C¹): below Q_max·(1 − band) the
/// flow is untouched, above Q_max·(1 + band) it is Q_max.
pub const FLOW_LIMIT_BAND: f64 = 1e-3;

/// The supply-path flow limited to what the source delivers, smoothed:
/// returns (limited flow, d limited / d flow). Never exceeds `q_max`.
#[inline(always)]
pub fn flow_limit(q: f64, q_max: f64) -> (f64, f64) {
    let w = FLOW_LIMIT_BAND * q_max;
    if q <= q_max - w {
        (q, 1.0)
    } else if q >= q_max + w {
        (q_max, 0.0)
    } else {
        let s = q - (q_max - w);
        (q - s * s / (4.0 * w), 1.0 - s / (2.0 * w))
    }
}

/// Supply pressure pG(t) = pG_mean + ripple, and its time derivative (eq. 18).
#[inline(always)]
pub fn supply_pressure(params: &Params, pg_mean: f64, t: f64) -> (f64, f64) {
    let (sin, cos) = libm::sincos(ripple_phase(params.pg_omega, t));
    (pg_mean + params.pg_amp * sin, params.pg_amp * params.pg_omega * cos)
}

/// ω·t reduced to [−π, π] by whole periods, counted in cycles: libm's own
/// reduction of ω·t grows dearer with the phase (at 15 Hz about ten times
/// dearer after 17 000 s), and the cycle count carries the same rounding.
#[inline(always)]
fn ripple_phase(omega: f64, t: f64) -> f64 {
    // Round to the nearest whole cycle by the 1.5·2^52 trick: exact below
    // 2^51 cycles, so plain arithmetic and the same on every platform.
    const SHIFTER: f64 = 6_755_399_441_055_744.0;
    let cycles = omega * (1.0 / TAU) * t;
    let whole = (cycles + SHIFTER) - SHIFTER;
    (cycles - whole) * TAU
}

/// Which way the distributor connects the motor lines during one segment.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    /// Supply → line 1, line 2 → tank (u > 0, or opening from 0 forwards).
    Forward,
    /// Crossed: supply → line 2, line 1 → tank (u < 0).
    Backward,
    /// Spool at rest in the centre: supply blocked, both lines to the tank.
    Centre,
}

/// One stretch of the spool's travel: from opening `u0` at `t0` towards the
/// command (in [−1, 1]) at the rate limit 1/t_open, then at rest. Segments end
/// at the kinks of u(t) and where u passes 0 (the flows switch sides there),
/// which the integrator treats as time events.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Valve {
    pub t0: f64,
    pub u0: f64,
    pub command: f64,
}

impl Valve {
    /// Time at which the segment ends: the spool reaches the command, or
    /// passes the centre on its way to the other side (t0 if at rest).
    pub fn kink_time(&self, t_open: f64) -> f64 {
        if self.crosses_centre() {
            self.t0 + self.u0.abs() * t_open
        } else {
            self.t0 + (self.command - self.u0).abs() * t_open
        }
    }

    /// The spool is on one side and the command on the other.
    pub fn crosses_centre(&self) -> bool {
        self.u0 * self.command < 0.0
    }

    /// The connection of the lines during this segment.
    pub fn side(&self) -> Side {
        if self.is_centred() {
            Side::Centre
        } else if self.u0 > 0.0 || (self.u0 == 0.0 && self.command > 0.0) {
            Side::Forward
        } else {
            Side::Backward
        }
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

    /// The segment at rest at the command, from the time it is reached.
    pub fn at_rest(&self, t_open: f64) -> Valve {
        Valve { t0: self.kink_time(t_open), u0: self.command, command: self.command }
    }

    /// The segment that starts at this one's end: moving on from the centre
    /// to the other side, or at rest.
    pub fn after_kink(&self, t_open: f64) -> Valve {
        if self.crosses_centre() {
            Valve { t0: self.kink_time(t_open), u0: 0.0, command: self.command }
        } else {
            self.at_rest(t_open)
        }
    }
}

/// Distributor flows at one instant, with the derivatives the Jacobian needs.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Flows {
    pub pg: f64,
    pub u: f64,
    /// Resistance of the supply path, R1(|u|).
    pub r1: f64,
    /// Resistance of the return path, R2(|u|).
    pub r2: f64,
    /// Flow the source delivers through the valve (after its limit).
    pub q_g: f64,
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
// Inlined, so that in `rhs` what only the Jacobian needs drops out.
#[inline(always)]
pub fn distributor(params: &Params, inputs: &Inputs, valve: &Valve, t: f64, p1: f64, p2: f64) -> Flows {
    let (pg, dpg_dt) = supply_pressure(params, inputs.pg_mean, t);
    let (u, du_dt) = valve.opening(t, params.t_open);
    let side = valve.side();
    // Opening a = |u|: the side is fixed within a segment.
    let (a, da_dt) = if side == Side::Backward { (-u, -du_dt) } else { (u, du_dt) };
    let (dr1_da, dr2_da) = (params.r1_open - params.r1_closed, params.r2_open - params.r2_closed);
    let r1 = params.r1_closed + a * dr1_da;
    let r2 = params.r2_closed + a * dr2_da;
    let lam = params.dp_lam;
    match side {
        Side::Centre => {
            let (q1, dq1_ddp) = orifice(params.p0 - p1, r1, lam);
            let (q2, dq2_ddp) = orifice(p2 - params.p0, r2, lam);
            Flows { pg, u, r1, r2, q_g: 0.0, q1, q2, dq1_dp1: -dq1_ddp, dq2_dp2: dq2_ddp, dq1_dt: 0.0, dq2_dt: 0.0 }
        }
        Side::Forward => {
            let (q2, dq2_ddp) = orifice(p2 - params.p0, r2, lam);
            let dq2_dt = -q2 / (2.0 * r2) * dr2_da * da_dt;
            let (supply, dsupply_ddp) = orifice(pg - p1, r1, lam);
            let (q1, dlimit) = flow_limit(supply, inputs.q_g_max);
            let dq1_dt = dlimit * (dsupply_ddp * dpg_dt - supply / (2.0 * r1) * dr1_da * da_dt);
            let dq1_dp1 = -dlimit * dsupply_ddp;
            Flows { pg, u, r1, r2, q_g: q1, q1, q2, dq1_dp1, dq2_dp2: dq2_ddp, dq1_dt, dq2_dt }
        }
        Side::Backward => {
            // Line 1 drains through the return path, the supply feeds line 2.
            let (drain, ddrain_ddp) = orifice(p1 - params.p0, r2, lam);
            let (supply, dsupply_ddp) = orifice(pg - p2, r1, lam);
            let (q_g, dlimit) = flow_limit(supply, inputs.q_g_max);
            let dq1_dt = drain / (2.0 * r2) * dr2_da * da_dt;
            let dq2_dt = -dlimit * (dsupply_ddp * dpg_dt - supply / (2.0 * r1) * dr1_da * da_dt);
            Flows {
                pg,
                u,
                r1,
                r2,
                q_g,
                q1: -drain,
                q2: -q_g,
                dq1_dp1: -ddrain_ddp,
                dq2_dp2: dlimit * dsupply_ddp,
                dq1_dt,
                dq2_dt,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ripple_phase_is_the_phase_modulo_whole_periods() {
        let omega = 2.0 * std::f64::consts::PI * 15.0;
        for t in [0.0, 1e-3, 0.0333, 0.5, 3.7, 61.0, 1234.567, 2e4, 3.6e5] {
            let phase = ripple_phase(omega, t);
            assert!(phase.abs() <= std::f64::consts::PI, "t = {t}: {phase}");
            // Against the unreduced phase: both carry a rounding of ω·t's size.
            let (sin, cos) = libm::sincos(omega * t);
            let tolerance = 8.0 * f64::EPSILON * (omega * t).max(1.0);
            assert!((libm::sin(phase) - sin).abs() < tolerance, "t = {t}");
            assert!((libm::cos(phase) - cos).abs() < tolerance, "t = {t}");
        }
        // Half a period on: the opposite sign.
        let period = TAU / omega;
        for t in [0.01, 2.0, 3000.0] {
            let (a, b) = (ripple_phase(omega, t), ripple_phase(omega, t + period / 2.0));
            assert!((libm::sin(a) + libm::sin(b)).abs() < 1e-9, "t = {t}");
        }
    }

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

    #[test]
    fn reversing_spool_passes_the_centre_as_a_kink_and_switches_sides() {
        let reversing = Valve { t0: 1.0, u0: 1.0, command: -1.0 };
        assert!(reversing.crosses_centre() && reversing.side() == Side::Forward);
        assert!((reversing.kink_time(0.04) - 1.04).abs() < 1e-15);
        let backward = reversing.after_kink(0.04);
        assert_eq!(backward, Valve { t0: reversing.kink_time(0.04), u0: 0.0, command: -1.0 });
        assert!(backward.side() == Side::Backward && !backward.crosses_centre());
        assert!((backward.kink_time(0.04) - 1.08).abs() < 1e-15);
        assert!((backward.opening(1.06, 0.04).0 + 0.5).abs() < 1e-12);
        let rest = backward.after_kink(0.04);
        assert!(!rest.is_moving() && rest.u0 == -1.0 && rest.side() == Side::Backward);
    }

    #[test]
    fn flow_limit_is_c1_never_exceeds_the_limit_and_leaves_small_flows_alone() {
        let q_max = 4e-4;
        assert_eq!(flow_limit(1e-4, q_max), (1e-4, 1.0));
        assert_eq!(flow_limit(-1e-4, q_max), (-1e-4, 1.0));
        assert_eq!(flow_limit(1e-3, q_max), (q_max, 0.0));
        let w = FLOW_LIMIT_BAND * q_max;
        for edge in [q_max - w, q_max + w] {
            let (a, b) = (flow_limit(edge * (1.0 - 1e-12), q_max), flow_limit(edge * (1.0 + 1e-12), q_max));
            assert!((a.0 - b.0).abs() < 1e-15 && (a.1 - b.1).abs() < 1e-6);
        }
        for i in 0..=100 {
            let q = q_max * (0.99 + 0.02 * f64::from(i) / 100.0);
            let (limited, _) = flow_limit(q, q_max);
            assert!(limited <= q_max && limited <= q && limited >= q.min(q_max) - w);
        }
    }
}
