//! Flexible shaft behind the cross (paper eqs. 22–23 with the model documentation's (§2.6)
//! corrections): state (phi1, omega1, twist, twist_rate, p1, p2). The twist
//! δ = s(phi1) − ψ and its rate σ = i3·ω1 − ψ̇ are integrated directly: they
//! are tiny differences of large angles and speeds, and the shaft torque
//! k_t·δ + b_t·σ would otherwise lose its digits to cancellation.

use nalgebra::{SMatrix, SVector, Vector6};

use super::hydraulics::Flows;
use super::maltese_cross::Ratio;
use super::plant::{LineRates, Mode, Outputs, Plant};
use crate::solver::OdeSystem;

const PHI: usize = 0;
const OMEGA: usize = 1;
const TWIST: usize = 2;
const TWIST_RATE: usize = 3;
const P1: usize = 4;
const P2: usize = 5;

/// The 2-DOF model in one mode.
#[derive(Clone, Copy, Debug)]
pub struct TwoDof {
    pub plant: Plant,
    pub mode: Mode,
}

struct Terms {
    ratio: Ratio,
    i_1: f64,
    di_1: f64,
    m_torz: f64,
    dsign: f64,
    m_z: f64,
    dir: f64,
    domega: f64,
    dpsi_dot: f64,
    dtwist_rate: f64,
    lines: LineRates,
    flows: Flows,
}

impl TwoDof {
    // Inlined, so that in `rhs` what only the Jacobian needs drops out.
    #[inline(always)]
    fn terms(&self, t: f64, y: &SVector<f64, 6>) -> Terms {
        self.terms_in(&self.mode, self.plant.cross.ratio(self.mode.zone, y[PHI]), t, y)
    }

    /// The terms in `mode`, with the ratio at y already known.
    #[inline(always)]
    fn terms_in(&self, mode: &Mode, ratio: Ratio, t: f64, y: &SVector<f64, 6>) -> Terms {
        let plant = &self.plant;
        let p = &plant.params;
        let (omega, twist, twist_rate, p1, p2) = (y[OMEGA], y[TWIST], y[TWIST_RATE], y[P1], y[P2]);
        let flows = plant.flows(mode, t, p1, p2);
        let i_1 = p.i_m1 + ratio.i3 * ratio.i3 * p.i_a;
        let di_1 = 2.0 * p.i_a * ratio.i3 * ratio.di3 * p.i13;
        let m_torz = p.k_t * twist + p.b_t * twist_rate;
        let psi_dot = ratio.i3 * omega - twist_rate;
        let (sign, dsign) = plant.friction_sign(plant.i_const * psi_dot);
        let m_z = plant.f_f * plant.i_const * sign;
        let dir = 0.5 * omega * omega * di_1;
        let domega = (plant.q * (p1 - p2) - p.b_d * omega - ratio.i3 * m_torz - dir + plant.hand_torque()) / i_1;
        let dpsi_dot = (m_torz - m_z) * plant.inverse_i_m2;
        let dtwist_rate = p.i13 * ratio.di3 * omega * omega + ratio.i3 * domega - dpsi_dot;
        Terms {
            ratio,
            i_1,
            di_1,
            m_torz,
            dsign,
            m_z,
            dir,
            domega,
            dpsi_dot,
            dtwist_rate,
            lines: plant.line_rates(&flows, omega, p1, p2),
            flows,
        }
    }

    pub fn initial_state() -> SVector<f64, 6> {
        SVector::zeros()
    }

    pub fn phi(y: &SVector<f64, 6>) -> f64 {
        y[PHI]
    }

    pub fn set_phi(y: &mut SVector<f64, 6>, phi: f64) {
        y[PHI] = phi;
    }

    pub fn outputs(&self, t: f64, y: &SVector<f64, 6>) -> Outputs {
        self.outputs_in(&self.mode, t, y)
    }

    /// The outputs with the drive in `mode` (an integrator's step can end
    /// past an event the model has already taken).
    pub fn outputs_in(&self, mode: &Mode, t: f64, y: &SVector<f64, 6>) -> Outputs {
        let plant = &self.plant;
        let (ratio, angles) = plant.cross.ratio_and_angles(mode.zone, y[PHI]);
        let terms = self.terms_in(mode, ratio, t, y);
        let cross_side = (angles.beta - plant.cross.beta_at_zero()) / plant.params.i13;
        Outputs {
            x_conv: plant.i_const * (cross_side - y[TWIST]),
            v_conv: plant.i_const * (terms.ratio.i3 * y[OMEGA] - y[TWIST_RATE]),
            a_conv: plant.i_const * terms.dpsi_dot,
            i_m: terms.i_1,
            di_m_dphi1: terms.di_1,
            dir: terms.dir,
            m_z: terms.m_z,
            m_torz: terms.m_torz,
            ..plant.common_outputs(mode, [y[PHI], y[OMEGA], y[P1], y[P2]], &terms.ratio, &angles, &terms.flows)
        }
    }
}

impl OdeSystem<6> for TwoDof {
    fn rhs(&self, t: f64, y: &SVector<f64, 6>) -> SVector<f64, 6> {
        let e = self.terms(t, y);
        Vector6::new(y[OMEGA], e.domega, y[TWIST_RATE], e.dtwist_rate, e.lines.dp1, e.lines.dp2)
    }

    fn rhs_and_jacobian(&self, t: f64, y: &SVector<f64, 6>) -> (SVector<f64, 6>, SMatrix<f64, 6, 6>, SVector<f64, 6>) {
        let plant = &self.plant;
        let p = &plant.params;
        let e = self.terms(t, y);
        let omega = y[OMEGA];
        let (i3, di3, d2i3) = (e.ratio.i3, e.ratio.di3, e.ratio.d2i3);
        let ddi_1_dphi = 2.0 * p.i_a * p.i13 * p.i13 * (di3 * di3 + i3 * d2i3);
        let dn_dphi = -di3 * p.i13 * e.m_torz - 0.5 * omega * omega * ddi_1_dphi;
        // Friction torque against the conveyor speed i_const·(i3·ω1 − σ).
        let dm_z_dv = plant.f_f * plant.i_const * e.dsign * plant.i_const;

        let mut j = SMatrix::<f64, 6, 6>::zeros();
        j[(PHI, OMEGA)] = 1.0;
        j[(OMEGA, PHI)] = (dn_dphi - e.domega * e.di_1) / e.i_1;
        j[(OMEGA, OMEGA)] = (-p.b_d - omega * e.di_1) / e.i_1;
        j[(OMEGA, TWIST)] = -i3 * p.k_t / e.i_1;
        j[(OMEGA, TWIST_RATE)] = -i3 * p.b_t / e.i_1;
        j[(OMEGA, P1)] = plant.q / e.i_1;
        j[(OMEGA, P2)] = -plant.q / e.i_1;
        j[(TWIST, TWIST_RATE)] = 1.0;
        let i_2 = plant.i_m2;
        j[(TWIST_RATE, PHI)] = p.i13 * p.i13 * d2i3 * omega * omega
            + p.i13 * di3 * e.domega
            + i3 * j[(OMEGA, PHI)]
            + dm_z_dv * di3 * p.i13 * omega / i_2;
        j[(TWIST_RATE, OMEGA)] = 2.0 * p.i13 * di3 * omega + i3 * j[(OMEGA, OMEGA)] + dm_z_dv * i3 / i_2;
        j[(TWIST_RATE, TWIST)] = i3 * j[(OMEGA, TWIST)] - p.k_t / i_2;
        j[(TWIST_RATE, TWIST_RATE)] = i3 * j[(OMEGA, TWIST_RATE)] - (p.b_t + dm_z_dv) / i_2;
        j[(TWIST_RATE, P1)] = i3 * j[(OMEGA, P1)];
        j[(TWIST_RATE, P2)] = i3 * j[(OMEGA, P2)];
        j[(P1, OMEGA)] = e.lines.dp1_domega;
        j[(P1, P1)] = e.lines.dp1_dp1;
        j[(P2, OMEGA)] = e.lines.dp2_domega;
        j[(P2, P2)] = e.lines.dp2_dp2;
        let dfdt = Vector6::new(0.0, 0.0, 0.0, 0.0, e.lines.dp1_dt, e.lines.dp2_dt);
        let f = Vector6::new(y[OMEGA], e.domega, y[TWIST_RATE], e.dtwist_rate, e.lines.dp1, e.lines.dp2);
        (f, j, dfdt)
    }

    fn event_indicator(&self, y: &SVector<f64, 6>) -> f64 {
        Plant::zone_indicator(&self.mode, y[PHI])
    }

    fn nominal(&self) -> SVector<f64, 6> {
        let pressure = self.plant.nominal_pressure();
        let [twist, twist_rate] = self.plant.shaft_nominals;
        Vector6::new(1.0, 1.0, twist, twist_rate, pressure, pressure)
    }

    // The angle, the twist and the pressures each depend, besides on
    // themselves, only on the speeds (see `rhs_and_jacobian`).
    const DIAGONAL_STATES: usize = 4;
    const DIAGONAL_ORDER: [usize; 6] = [PHI, TWIST, P1, P2, OMEGA, TWIST_RATE];

    fn smooth_horizon(&self, y: &SVector<f64, 6>, dydt: &SVector<f64, 6>) -> f64 {
        self.plant.orifice_horizon(&self.mode, [y[P1], y[P2]], [dydt[P1], dydt[P2]])
    }
}
