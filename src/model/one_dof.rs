//! Rigid drive (paper eqs. 8–12, 19, 20, with the hand crank's torque of
//! model documentation §2.8): state (phi1, omega1, p1, p2).

use nalgebra::{SMatrix, SVector, Vector4};

use super::hydraulics::Flows;
use super::maltese_cross::Ratio;
use super::plant::{LineRates, Mode, Outputs, Plant};
use crate::solver::OdeSystem;

const PHI: usize = 0;
const OMEGA: usize = 1;
const P1: usize = 2;
const P2: usize = 3;

/// The 1-DOF model in one mode.
#[derive(Clone, Copy, Debug)]
pub struct OneDof {
    pub plant: Plant,
    pub mode: Mode,
}

/// Everything the right-hand side computes on the way, reused by the
/// Jacobian and the outputs.
struct Terms {
    ratio: Ratio,
    i_m: f64,
    di_m: f64,
    v: f64,
    sign: f64,
    dsign: f64,
    m_z: f64,
    dir: f64,
    domega: f64,
    dydt: SVector<f64, 4>,
    lines: LineRates,
    flows: Flows,
}

impl OneDof {
    // Inlined, so that in `rhs` what only the Jacobian needs drops out.
    #[inline(always)]
    fn terms(&self, t: f64, y: &SVector<f64, 4>) -> Terms {
        self.terms_in(&self.mode, self.plant.cross.ratio(self.mode.zone, y[PHI]), t, y)
    }

    /// The terms in `mode`, with the ratio at y already known.
    #[inline(always)]
    fn terms_in(&self, mode: &Mode, ratio: Ratio, t: f64, y: &SVector<f64, 4>) -> Terms {
        let plant = &self.plant;
        let p = &plant.params;
        let (omega, p1, p2) = (y[OMEGA], y[P1], y[P2]);
        let flows = plant.flows(mode, t, p1, p2);
        let i_m = p.i_m1 + ratio.i3 * ratio.i3 * plant.i_m2;
        let di_m = 2.0 * plant.i_m2 * ratio.i3 * ratio.di3 * p.i13;
        let v = plant.i_const * ratio.i3 * omega;
        let (sign, dsign) = plant.friction_sign(v);
        let m_z = plant.f_f * plant.i_const * ratio.i3 * sign;
        let dir = 0.5 * omega * omega * di_m;
        let domega = (plant.q * (p1 - p2) - m_z - p.b_d * omega - dir + plant.hand_torque()) / i_m;
        let lines = plant.line_rates(&flows, omega, p1, p2);
        Terms {
            ratio,
            i_m,
            di_m,
            v,
            sign,
            dsign,
            m_z,
            dir,
            domega,
            dydt: Vector4::new(omega, domega, lines.dp1, lines.dp2),
            lines,
            flows,
        }
    }

    pub fn initial_state() -> SVector<f64, 4> {
        SVector::zeros()
    }

    pub fn phi(y: &SVector<f64, 4>) -> f64 {
        y[PHI]
    }

    pub fn set_phi(y: &mut SVector<f64, 4>, phi: f64) {
        y[PHI] = phi;
    }

    pub fn outputs(&self, t: f64, y: &SVector<f64, 4>) -> Outputs {
        self.outputs_in(&self.mode, t, y)
    }

    /// The outputs with the drive in `mode` (an integrator's step can end
    /// past an event the model has already taken).
    pub fn outputs_in(&self, mode: &Mode, t: f64, y: &SVector<f64, 4>) -> Outputs {
        let plant = &self.plant;
        let (ratio, angles) = plant.cross.ratio_and_angles(mode.zone, y[PHI]);
        let terms = self.terms_in(mode, ratio, t, y);
        let omega = y[OMEGA];
        // Angular acceleration of the conveyor side in motor coordinates.
        let conveyor_acceleration = ratio.i3 * terms.domega + plant.params.i13 * ratio.di3 * omega * omega;
        Outputs {
            x_conv: plant.i_const / plant.params.i13 * (angles.beta - plant.cross.beta_at_zero()),
            v_conv: terms.v,
            a_conv: plant.i_const * conveyor_acceleration,
            i_m: terms.i_m,
            di_m_dphi1: terms.di_m,
            dir: terms.dir,
            m_z: terms.m_z,
            m_torz: plant.i_m2 * conveyor_acceleration + plant.f_f * plant.i_const * terms.sign,
            ..plant.common_outputs(mode, [y[PHI], omega, y[P1], y[P2]], &ratio, &angles, &terms.flows)
        }
    }
}

impl OdeSystem<4> for OneDof {
    fn rhs(&self, t: f64, y: &SVector<f64, 4>) -> SVector<f64, 4> {
        self.terms(t, y).dydt
    }

    fn rhs_and_jacobian(&self, t: f64, y: &SVector<f64, 4>) -> (SVector<f64, 4>, SMatrix<f64, 4, 4>, SVector<f64, 4>) {
        let plant = &self.plant;
        let p = &plant.params;
        let e = self.terms(t, y);
        let omega = y[OMEGA];
        let (i3, di3, d2i3) = (e.ratio.i3, e.ratio.di3, e.ratio.d2i3);
        let friction = plant.f_f * plant.i_const;
        let dm_z_di3 = friction * (e.sign + i3 * e.dsign * plant.i_const * omega);
        let dm_z_dphi = dm_z_di3 * di3 * p.i13;
        let dm_z_domega = friction * i3 * e.dsign * plant.i_const * i3;
        let ddi_m_dphi = 2.0 * plant.i_m2 * p.i13 * p.i13 * (di3 * di3 + i3 * d2i3);
        let dn_dphi = -dm_z_dphi - 0.5 * omega * omega * ddi_m_dphi;

        let mut j = SMatrix::<f64, 4, 4>::zeros();
        j[(PHI, OMEGA)] = 1.0;
        j[(OMEGA, PHI)] = (dn_dphi - e.domega * e.di_m) / e.i_m;
        j[(OMEGA, OMEGA)] = (-dm_z_domega - p.b_d - omega * e.di_m) / e.i_m;
        j[(OMEGA, P1)] = plant.q / e.i_m;
        j[(OMEGA, P2)] = -plant.q / e.i_m;
        j[(P1, OMEGA)] = e.lines.dp1_domega;
        j[(P1, P1)] = e.lines.dp1_dp1;
        j[(P2, OMEGA)] = e.lines.dp2_domega;
        j[(P2, P2)] = e.lines.dp2_dp2;
        let dfdt = Vector4::new(0.0, 0.0, e.lines.dp1_dt, e.lines.dp2_dt);
        (e.dydt, j, dfdt)
    }

    fn event_indicator(&self, y: &SVector<f64, 4>) -> f64 {
        Plant::zone_indicator(&self.mode, y[PHI])
    }

    fn nominal(&self) -> SVector<f64, 4> {
        let p = self.plant.nominal_pressure();
        Vector4::new(1.0, 1.0, p, p)
    }

    fn smooth_horizon(&self, y: &SVector<f64, 4>, dydt: &SVector<f64, 4>) -> f64 {
        let plant = &self.plant;
        let orifices = plant.orifice_horizon(&self.mode, [y[P1], y[P2]], [dydt[P1], dydt[P2]]);
        orifices.min(plant.friction_horizon(&self.mode, y[PHI], y[OMEGA]))
    }
}
