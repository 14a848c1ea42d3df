//! Parameter set of the drive and the physical constraints it must meet.

use std::f64::consts::PI;

/// Which model of the drive is integrated.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dof {
    /// Rigid drive, state (phi1, omega1, p1, p2).
    One,
    /// Flexible shaft behind the cross, state (phi1, omega1, twist, psi_dot, p1, p2).
    Two,
}

/// The parameters of model documentation §5 in SI units; names follow its symbols.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Params {
    pub v_g: f64,
    pub b_d: f64,
    pub c1: f64,
    pub c2: f64,
    pub z1: f64,
    pub z2: f64,
    pub p0: f64,
    /// Start value of the input pG_mean (the source's set pressure).
    pub pg_mean: f64,
    pub pg_amp: f64,
    pub pg_omega: f64,
    pub r1_closed: f64,
    pub r1_open: f64,
    pub r2_closed: f64,
    pub r2_open: f64,
    pub t_open: f64,
    pub dp_lam: f64,
    pub g_cav: f64,
    pub n_slots: i32,
    pub n_rollers: i32,
    pub alpha0: f64,
    pub i13: f64,
    pub i_out: f64,
    pub r10: f64,
    pub i_m1: f64,
    pub i_a: f64,
    pub i_gears2: f64,
    pub m_conveyor: f64,
    /// Start value of the input F_N (the normal force in the guides).
    pub f_n: f64,
    pub f: f64,
    pub v_eps: f64,
    pub k_t: f64,
    pub b_t: f64,
    /// Hand-crank gearing ω1/ω6.
    pub i_hand: f64,
}

impl Params {
    /// mu = a/r for shock-free entry of the roller.
    pub fn mu(&self) -> f64 {
        1.0 / libm::sin(PI / f64::from(self.n_slots))
    }
    /// Conveyor metres per motor radian at i3 = 1.
    pub fn i_const(&self) -> f64 {
        self.i13 * self.i_out * self.r10
    }
    /// Inertia behind the cross reduced to the motor shaft at i3 = 1.
    pub fn i_m2(&self) -> f64 {
        self.m_conveyor * self.i_const().powi(2) + self.i_gears2
    }
    /// Conveyor travel of one roller pass.
    pub fn x_step(&self) -> f64 {
        self.i_const() / self.i13 * 2.0 * PI / f64::from(self.n_slots)
    }
    /// Friction force in the guides at the start value of F_N.
    pub fn f_f(&self) -> f64 {
        self.f * self.f_n
    }
    /// Half-angle of the driver over which a roller is in a slot.
    pub fn alpha_e(&self) -> f64 {
        PI / 2.0 - PI / f64::from(self.n_slots)
    }

    /// Checks the constraints a physical drive meets; the error names the
    /// first one that fails.
    pub fn validate(&self, dof: Dof) -> Result<(), String> {
        let reals = [
            ("V_G", self.v_g),
            ("b_D", self.b_d),
            ("C1", self.c1),
            ("C2", self.c2),
            ("Z1", self.z1),
            ("Z2", self.z2),
            ("p0", self.p0),
            ("pG_mean", self.pg_mean),
            ("pG_amp", self.pg_amp),
            ("pG_omega", self.pg_omega),
            ("R1_closed", self.r1_closed),
            ("R1_open", self.r1_open),
            ("R2_closed", self.r2_closed),
            ("R2_open", self.r2_open),
            ("t_open", self.t_open),
            ("dp_lam", self.dp_lam),
            ("G_cav", self.g_cav),
            ("alpha0", self.alpha0),
            ("i13", self.i13),
            ("i_out", self.i_out),
            ("r10", self.r10),
            ("I_M1", self.i_m1),
            ("I_a", self.i_a),
            ("I_gears2", self.i_gears2),
            ("m_conveyor", self.m_conveyor),
            ("F_N", self.f_n),
            ("f", self.f),
            ("v_eps", self.v_eps),
            ("k_t", self.k_t),
            ("b_t", self.b_t),
            ("i_hand", self.i_hand),
        ];
        if let Some((name, value)) = reals.iter().find(|(_, v)| !v.is_finite()) {
            return Err(format!("{name} = {value} is not finite"));
        }
        let positive = [
            ("V_G", self.v_g),
            ("C1", self.c1),
            ("C2", self.c2),
            ("R1_open", self.r1_open),
            ("R2_open", self.r2_open),
            ("t_open", self.t_open),
            ("dp_lam", self.dp_lam),
            ("i13", self.i13),
            ("i_out", self.i_out),
            ("r10", self.r10),
            ("I_M1", self.i_m1),
            ("v_eps", self.v_eps),
            ("i_hand", self.i_hand),
        ];
        if let Some((name, value)) = positive.iter().find(|(_, v)| *v <= 0.0) {
            return Err(format!("{name} = {value} must be > 0"));
        }
        let non_negative = [
            ("b_D", self.b_d),
            ("Z1", self.z1),
            ("Z2", self.z2),
            ("p0", self.p0),
            ("pG_amp", self.pg_amp),
            ("pG_omega", self.pg_omega),
            ("G_cav", self.g_cav),
            ("I_a", self.i_a),
            ("I_gears2", self.i_gears2),
            ("m_conveyor", self.m_conveyor),
            ("F_N", self.f_n),
            ("f", self.f),
        ];
        if let Some((name, value)) = non_negative.iter().find(|(_, v)| *v < 0.0) {
            return Err(format!("{name} = {value} must be >= 0"));
        }
        if self.pg_mean <= self.pg_amp {
            return Err(format!(
                "pG_mean = {} must exceed pG_amp = {} so that the supply pressure stays positive",
                self.pg_mean, self.pg_amp
            ));
        }
        if self.r1_open > self.r1_closed {
            return Err(format!(
                "R1_open = {} must not exceed R1_closed = {}: opening the valve cannot raise its resistance",
                self.r1_open, self.r1_closed
            ));
        }
        if self.r2_open > self.r2_closed {
            return Err(format!(
                "R2_open = {} must not exceed R2_closed = {}: opening the valve cannot raise its resistance",
                self.r2_open, self.r2_closed
            ));
        }
        if self.n_slots < 3 {
            return Err(format!("n_slots = {} must be >= 3", self.n_slots));
        }
        if self.n_rollers < 1 {
            return Err(format!("n_rollers = {} must be >= 1", self.n_rollers));
        }
        // The engagements of neighbouring rollers must not overlap.
        if f64::from(self.n_rollers) * 2.0 * self.alpha_e() >= 2.0 * PI {
            return Err(format!(
                "n_rollers = {} is too many for n_slots = {}: engagements would overlap (need n_rollers * 2 * alpha_e < 2*pi)",
                self.n_rollers, self.n_slots
            ));
        }
        if dof == Dof::Two {
            if self.i_m2() <= 0.0 {
                return Err(format!(
                    "I_M2 = m_conveyor*i_const^2 + I_gears2 = {} must be > 0 in the 2-DOF model",
                    self.i_m2()
                ));
            }
            if self.k_t <= 0.0 {
                return Err(format!("k_t = {} must be > 0 in the 2-DOF model", self.k_t));
            }
            if self.b_t < 0.0 {
                return Err(format!("b_t = {} must be >= 0", self.b_t));
            }
        }
        Ok(())
    }
}
