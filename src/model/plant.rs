//! What both models share: the parameter set with its derived constants, the
//! continuous inputs, the discrete mode (cross zone and valve segment), the
//! hydraulic line equations and the outputs.

use super::hydraulics::{cavitation_inflow, distributor, Flows, Side, Valve};
use super::maltese_cross::{Angles, Cross, Ratio};
use super::{Dof, Params};

/// The continuous inputs an importer drives (model documentation §2.8). Both
/// models read them from their plant; they change only between integrator
/// steps (see `Simulation::set_inputs`), so within a step they are constants.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Inputs {
    /// Distributor command in [−1, 1]: 1 forward, −1 backward, 0 centre.
    pub valve_command: f64,
    /// Set pressure of the source [Pa]; the ripple pG_amp·sin(pG_omega·t) rides on it.
    pub pg_mean: f64,
    /// Most flow the source delivers [m³/s].
    pub q_g_max: f64,
    /// Torque the crew applies at the hand crank [N·m].
    pub m_hand: f64,
    /// Normal force in the guides [N].
    pub f_n: f64,
}

impl Inputs {
    /// Q_G_max start value: far above any demand of the motor, so no limit.
    pub const Q_G_MAX_UNLIMITED: f64 = 1.0;

    /// The paper's scenario: valve open, the source at the parameters' set
    /// pressure without a flow limit, no crank torque, the nominal normal force.
    pub fn paper(params: &Params) -> Inputs {
        Inputs {
            valve_command: 1.0,
            pg_mean: params.pg_mean,
            q_g_max: Self::Q_G_MAX_UNLIMITED,
            m_hand: 0.0,
            f_n: params.f_n,
        }
    }

    /// The inputs by their names in the model description, in a fixed order.
    pub fn named(&self) -> [(&'static str, f64); 5] {
        [
            ("valve_command", self.valve_command),
            ("pG_mean", self.pg_mean),
            ("Q_G_max", self.q_g_max),
            ("M_hand", self.m_hand),
            ("F_N", self.f_n),
        ]
    }

    /// Checks the physical limits of each input; the error names the first
    /// that fails. The valve command is expected clamped already.
    pub fn validate(&self, params: &Params) -> Result<(), String> {
        if let Some((name, value)) = self.named().iter().find(|(_, v)| !v.is_finite()) {
            return Err(format!("{name} = {value} is not finite"));
        }
        if !(-1.0..=1.0).contains(&self.valve_command) {
            return Err(format!("valve_command = {} must be in [-1, 1]", self.valve_command));
        }
        if self.pg_mean <= params.pg_amp {
            return Err(format!(
                "pG_mean = {} must exceed pG_amp = {} so that the supply pressure stays positive",
                self.pg_mean, params.pg_amp
            ));
        }
        if self.q_g_max < 0.0 {
            return Err(format!("Q_G_max = {} must be >= 0", self.q_g_max));
        }
        if self.f_n < 0.0 {
            return Err(format!(
                "F_N = {} must be >= 0: the guides press on the conveyor, they cannot pull it",
                self.f_n
            ));
        }
        Ok(())
    }
}

/// The drive with its derived constants, validated, and the inputs it runs with.
#[derive(Clone, Copy, Debug)]
pub struct Plant {
    pub params: Params,
    pub dof: Dof,
    pub cross: Cross,
    /// Motor displacement per radian, V_G/2π.
    pub q: f64,
    pub i_const: f64,
    pub i_m2: f64,
    /// 1/C1, 1/C2, 1/v_eps and 1/I_M2: the right-hand side multiplies
    /// rather than divides, as a division costs several multiplications.
    inverse_c1: f64,
    inverse_c2: f64,
    inverse_v_eps: f64,
    pub inverse_i_m2: f64,
    /// Largest rate of change of the supply pressure's ripple.
    ripple_rate: f64,
    /// d(v_conv)/d(phi1) per rad/s of motor speed at a zone's edge, where
    /// the conveyor speed passes zero.
    edge_speed_gain: f64,
    /// Magnitudes below which the shaft's twist and twist rate count as
    /// small (2-DOF); constants of the run, kept off the integrator's steps.
    pub shaft_nominals: [f64; 2],
    /// Friction force in the guides, f·F_N with F_N from the inputs.
    pub f_f: f64,
    /// The continuous inputs; change them with [`Plant::set_inputs`].
    pub inputs: Inputs,
}

/// The discrete part of the state: which formulas hold between two events.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mode {
    pub zone: i64,
    /// The bed the cross holds, or in a pass the one the conveyor left: the
    /// only part of the mode that depends on the way the drive came.
    pub bed: i64,
    /// Motor angles of the zone's edges.
    pub zone_lo: f64,
    pub zone_hi: f64,
    pub valve: Valve,
}

/// Rates of the line pressures and their partial derivatives.
#[derive(Clone, Copy, Debug)]
pub struct LineRates {
    pub dp1: f64,
    pub dp2: f64,
    pub dp1_dp1: f64,
    pub dp2_dp2: f64,
    pub dp1_domega: f64,
    pub dp2_domega: f64,
    pub dp1_dt: f64,
    pub dp2_dt: f64,
}

/// Every output of the FMU at one instant.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Outputs {
    pub x_conv: f64,
    pub v_conv: f64,
    pub a_conv: f64,
    pub phi1: f64,
    pub omega1: f64,
    pub alpha: f64,
    pub beta: f64,
    pub i3: f64,
    pub di3_dalpha: f64,
    pub i_m: f64,
    pub di_m_dphi1: f64,
    pub dir: f64,
    pub m_m: f64,
    pub m_z: f64,
    pub m_d: f64,
    pub m_torz: f64,
    pub p1: f64,
    pub p2: f64,
    pub q1: f64,
    pub q2: f64,
    pub pg: f64,
    pub r1: f64,
    pub r2: f64,
    pub valve_opening: f64,
    pub p_m: f64,
    /// Flow the source delivers through the valve.
    pub q_g: f64,
    /// Crank speed ω1/i_hand.
    pub omega_hand: f64,
    /// Power at the crank, M_hand·omega_hand.
    pub p_hand: f64,
    /// Friction force in the guides, f·F_N.
    pub f_f: f64,
    pub engaged: bool,
    pub passes: i64,
    /// No roller in a slot: the cross holds the conveyor on a bed.
    pub locked: bool,
    /// The bed at the rammer (see [`Mode::bed`]).
    pub bed: i64,
}

impl Plant {
    pub fn new(params: Params, dof: Dof) -> Result<Plant, String> {
        params.validate(dof)?;
        let cross = Cross::new(&params);
        let i_const = params.i_const();
        let (_, edge) = cross.zone_bounds(0);
        let q = params.v_g / (2.0 * std::f64::consts::PI);
        let i_m2 = params.i_m2();
        Ok(Plant {
            params,
            dof,
            cross,
            q,
            i_const,
            inverse_c1: 1.0 / params.c1,
            inverse_c2: 1.0 / params.c2,
            inverse_v_eps: 1.0 / params.v_eps,
            inverse_i_m2: 1.0 / i_m2,
            ripple_rate: (params.pg_amp * params.pg_omega).abs(),
            edge_speed_gain: (i_const * cross.ratio(0, edge).di3 * params.i13).abs(),
            i_m2,
            shaft_nominals: shaft_nominals(&params, dof, q, i_m2),
            f_f: params.f_f(),
            inputs: Inputs::paper(&params),
        })
    }

    /// Applies new inputs (validated by the caller) and what derives from them.
    pub fn set_inputs(&mut self, inputs: Inputs) {
        self.inputs = inputs;
        self.f_f = self.params.f * inputs.f_n;
    }

    /// Torque of the hand crank on the motor shaft, M_hand/i_hand (virtual work).
    pub fn hand_torque(&self) -> f64 {
        self.inputs.m_hand / self.params.i_hand
    }

    /// The mode for motor angle phi1 with the given valve segment.
    pub fn mode_at(&self, phi1: f64, valve: Valve) -> Mode {
        self.mode_in_zone(self.cross.zone_of(phi1), valve)
    }

    /// The mode of a drive that starts in `zone`: inside a pass the bed
    /// counts as the one behind the conveyor.
    pub fn mode_in_zone(&self, zone: i64, valve: Valve) -> Mode {
        let (zone_lo, zone_hi) = self.cross.zone_bounds(zone);
        Mode { zone, bed: self.cross.passes(zone), zone_lo, zone_hi, valve }
    }

    /// The mode after the motor angle moved from `from`'s zone into `zone`:
    /// the bed is that of the last dwell on the way, so it changes only when
    /// the cross locks, the same bed by the same number either way.
    pub fn next_mode(&self, from: &Mode, zone: i64) -> Mode {
        let mut mode = self.mode_in_zone(zone, from.valve);
        if Cross::is_engaged(zone) {
            mode.bed = if zone == from.zone { from.bed } else { self.cross.passes(zone - (zone - from.zone).signum()) };
        }
        mode
    }

    #[inline(always)]
    pub fn flows(&self, mode: &Mode, t: f64, p1: f64, p2: f64) -> Flows {
        distributor(&self.params, &self.inputs, &mode.valve, t, p1, p2)
    }

    /// Time until the pressure drop over an open orifice, extrapolated
    /// linearly, reaches its laminar band: near there the square root has its
    /// branch point. The supply's ripple enters by its largest value and
    /// rate, which keeps the estimate on the short side without a sine.
    #[inline(always)]
    pub fn orifice_horizon(&self, mode: &Mode, p: [f64; 2], dp_dt: [f64; 2]) -> f64 {
        let params = &self.params;
        let supply = |line: f64, rate: f64| {
            let drop = ((self.inputs.pg_mean - line).abs() - params.pg_amp).max(0.0);
            (drop, rate.abs() + self.ripple_rate)
        };
        let tank = |drop: f64, rate: f64| (drop.abs(), rate.abs());
        let [(drop1, rate1), (drop2, rate2)] = match mode.valve.side() {
            Side::Centre => [tank(p[0] - params.p0, dp_dt[0]), tank(p[1] - params.p0, dp_dt[1])],
            Side::Forward => [supply(p[0], dp_dt[0]), tank(p[1] - params.p0, dp_dt[1])],
            Side::Backward => [tank(p[0] - params.p0, dp_dt[0]), supply(p[1], dp_dt[1])],
        };
        ((drop1 + params.dp_lam) / rate1).min((drop2 + params.dp_lam) / rate2)
    }

    /// Time until the drive reaches the engagement's edge at its present
    /// speed, plus the time the conveyor speed then needs to cross the
    /// friction's band |v| < v_eps, where tanh(v/v_eps) has its poles near
    /// the real axis. Near the edge v ≈ gain·(distance)·omega1.
    #[inline(always)]
    pub fn friction_horizon(&self, mode: &Mode, phi1: f64, omega1: f64) -> f64 {
        if !Cross::is_engaged(mode.zone) {
            return f64::INFINITY;
        }
        let speed = omega1.abs();
        (Self::zone_indicator(mode, phi1) + self.params.v_eps / (self.edge_speed_gain * speed)) / speed
    }

    /// Pressure build-up in both lines (eqs. 14–15) with leakage and the
    /// anti-cavitation inflow.
    #[inline(always)]
    pub fn line_rates(&self, flows: &Flows, omega: f64, p1: f64, p2: f64) -> LineRates {
        let p = &self.params;
        let (cav1, dcav1) = cavitation_inflow(p1, p.g_cav);
        let (cav2, dcav2) = cavitation_inflow(p2, p.g_cav);
        let (inverse_c1, inverse_c2) = (self.inverse_c1, self.inverse_c2);
        LineRates {
            dp1: (flows.q1 - self.q * omega - p.z1 * p1 + cav1) * inverse_c1,
            dp2: (self.q * omega - flows.q2 - p.z2 * p2 + cav2) * inverse_c2,
            dp1_dp1: (flows.dq1_dp1 - p.z1 + dcav1) * inverse_c1,
            dp2_dp2: (-flows.dq2_dp2 - p.z2 + dcav2) * inverse_c2,
            dp1_domega: -self.q * inverse_c1,
            dp2_domega: self.q * inverse_c2,
            dp1_dt: flows.dq1_dt * inverse_c1,
            dp2_dt: -flows.dq2_dt * inverse_c2,
        }
    }

    /// Regularised sign of the conveyor velocity, tanh(v/v_eps), and its
    /// derivative: friction opposes motion but never drives the conveyor.
    #[inline(always)]
    pub fn friction_sign(&self, v: f64) -> (f64, f64) {
        let x = v * self.inverse_v_eps;
        // Beyond 20, tanh is 1 to the last bit: libm's path there still
        // divides, and the conveyor is mostly there.
        if x.abs() > 20.0 {
            return (1.0f64.copysign(x), 0.0);
        }
        let sign = libm::tanh(x);
        (sign, (1.0 - sign * sign) * self.inverse_v_eps)
    }

    /// Nominal pressure for absolute tolerances.
    pub fn nominal_pressure(&self) -> f64 {
        1e5
    }

    /// Position of the motor angle relative to the current zone: >= 0 inside.
    pub fn zone_indicator(mode: &Mode, phi1: f64) -> f64 {
        (phi1 - mode.zone_lo).min(mode.zone_hi - phi1)
    }

    /// Outputs that depend only on the hydraulics and the cross.
    pub fn common_outputs(
        &self,
        mode: &Mode,
        state: [f64; 4],
        ratio: &Ratio,
        angles: &Angles,
        flows: &Flows,
    ) -> Outputs {
        let [phi1, omega1, p1, p2] = state;
        let m_m = self.q * (p1 - p2);
        let omega_hand = omega1 / self.params.i_hand;
        Outputs {
            phi1,
            omega1,
            alpha: angles.alpha,
            beta: angles.beta,
            i3: ratio.i3,
            di3_dalpha: ratio.di3,
            m_m,
            m_d: self.params.b_d * omega1,
            p1,
            p2,
            q1: flows.q1,
            q2: flows.q2,
            pg: flows.pg,
            r1: flows.r1,
            r2: flows.r2,
            valve_opening: flows.u,
            p_m: m_m * omega1,
            q_g: flows.q_g,
            omega_hand,
            p_hand: self.inputs.m_hand * omega_hand,
            f_f: self.f_f,
            engaged: Cross::is_engaged(mode.zone),
            passes: self.cross.passes(mode.zone),
            locked: !Cross::is_engaged(mode.zone),
            bed: mode.bed,
            ..Outputs::default()
        }
    }
}

fn nominal_torque(params: &Params, q: f64) -> f64 {
    q * (params.pg_mean - params.p0).abs().max(1e5)
}

/// The shaft torque feeds the conveyor acceleration directly: twist and
/// twist rate are held to a tenth of the motor's nominal torque.
fn shaft_nominals(params: &Params, dof: Dof, q: f64, i_m2: f64) -> [f64; 2] {
    if dof != Dof::Two {
        return [1.0, 1.0];
    }
    let torque = 0.1 * nominal_torque(params, q);
    let impedance = params.b_t + (params.k_t * i_m2).sqrt();
    [torque / params.k_t, torque / impedance]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::variables::start_params;

    #[test]
    fn friction_sign_is_libms_tanh_to_the_last_bit_on_both_sides_of_its_short_cut() {
        let plant = Plant::new(start_params().0, Dof::One).unwrap();
        let v_eps = plant.params.v_eps;
        // Around the short-cut at 20 v_eps, and far into and out of the band.
        let mut ratios: Vec<f64> = (0..=4000).map(|i| 19.0 + f64::from(i) * 5e-4).collect();
        ratios.extend([
            0.0,
            1e-9,
            0.3,
            0.55,
            1.0,
            5.0,
            19.999_999_999_999_996,
            20.0,
            20.000_000_000_000_004,
            1e3,
            1e300,
        ]);
        for ratio in ratios {
            for x in [ratio, -ratio] {
                let (sign, slope) = plant.friction_sign(x * v_eps);
                let expected = libm::tanh(x * v_eps * (1.0 / v_eps));
                assert_eq!(sign.to_bits(), expected.to_bits(), "tanh at v/v_eps = {x}");
                assert_eq!(slope, (1.0 - expected * expected) * (1.0 / v_eps), "slope at v/v_eps = {x}");
            }
        }
    }

    #[test]
    fn the_bed_changes_only_where_the_cross_locks_and_names_a_bed_alike_both_ways() {
        let plant = Plant::new(start_params().0, Dof::One).unwrap();
        let valve = Valve { t0: 0.0, u0: 0.0, command: 1.0 };
        let walk = |zones: &[i64]| -> Vec<(bool, i64)> {
            let mut mode = plant.mode_in_zone(zones[0], valve);
            let mut seen = vec![(!Cross::is_engaged(mode.zone), mode.bed)];
            for &zone in &zones[1..] {
                mode = plant.next_mode(&mode, zone);
                seen.push((!Cross::is_engaged(mode.zone), mode.bed));
            }
            seen
        };
        // Zone 0 is the first pass (the default start), zone 2k+1 the dwell after pass k.
        let forward = walk(&[0, 1, 2, 3]);
        assert_eq!(forward, [(false, 0), (true, 1), (false, 1), (true, 2)]);
        let backward = walk(&[3, 2, 1, 0, -1]);
        assert_eq!(backward, [(true, 2), (false, 2), (true, 1), (false, 1), (true, 0)]);
        // A pass begun and given up keeps its bed; a skipped dwell still counts.
        assert_eq!(walk(&[1, 2, 1]), [(true, 1), (false, 1), (true, 1)]);
        assert_eq!(walk(&[3, 2, 3]), [(true, 2), (false, 2), (true, 2)]);
        assert_eq!(walk(&[0, 2]), [(false, 0), (false, 1)]);
        assert_eq!(walk(&[4, 2]), [(false, 2), (false, 2)]);
        // Locked, the bed is the conveyor's place in pitches, whichever way it came.
        let pitch = plant.params.x_step();
        for dwell in [-3, -1, 1, 3, 5] {
            let phi = 0.5 * (plant.cross.zone_bounds(dwell).0 + plant.cross.zone_bounds(dwell).1);
            let beta = plant.cross.angles(dwell, phi).beta - plant.cross.beta_at_zero();
            let x = plant.i_const / plant.params.i13 * beta;
            assert!((x - plant.mode_in_zone(dwell, valve).bed as f64 * pitch).abs() < 1e-12, "dwell {dwell}");
        }
    }
}
