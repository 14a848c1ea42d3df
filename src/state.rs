//! The conveyor's body of a serialized FMU state, inside the shell's
//! envelope (a versioned header naming this model, the instance's fields,
//! a checksum): the parameters, the inputs, and the integrator's state
//! (lookahead included) or the Model Exchange state. Reading checks all of
//! it before anything is handed back, so a bad byte string can never
//! half-set an instance.

use crate::engine::Conveyor;
use crate::hybrid::{Hybrid, States, NX};
use crate::model::{Dof, Inputs, Params, Plant};
use crate::simulation::{decode_mode, encode_mode, Simulation};
use fmu_shell::codec::{DecodeError, Reader, Writer};
use fmu_shell::engine::Envelope;
use fmu_shell::Interface;

/// Raise when the layout or the meaning of a field changes; older states
/// are then refused by name.
/// Version 2: the continuous inputs (valve_command in [−1, 1], pG_mean,
/// Q_G_max, M_hand, F_N) and the parameter i_hand. Version 3: the interface
/// and the Model Exchange state. Version 4: the standard (FMI 2.0 or 3.0) and
/// the simulation's last event time. Version 5: the rigid model's dense
/// output as Tsitouras' polynomial in θ (Dormand–Prince's form before).
/// Version 7: the body inside the shell's envelope.
pub const FORMAT_VERSION: u64 = 7;

/// A Model Exchange instance after initialization: the model with its
/// discrete state, the time and the continuous states the importer set.
#[derive(Clone, Copy, Debug)]
pub struct Exchange {
    pub hybrid: Hybrid,
    pub t: f64,
    pub x: States,
}

fn encode_params(w: &mut Writer, p: &Params) {
    w.f64s(&[
        p.v_g,
        p.b_d,
        p.c1,
        p.c2,
        p.z1,
        p.z2,
        p.p0,
        p.pg_mean,
        p.pg_amp,
        p.pg_omega,
        p.r1_closed,
        p.r1_open,
        p.r2_closed,
        p.r2_open,
        p.t_open,
        p.dp_lam,
        p.g_cav,
    ]);
    w.i64(i64::from(p.n_slots));
    w.i64(i64::from(p.n_rollers));
    w.f64s(&[
        p.alpha0,
        p.i13,
        p.i_out,
        p.r10,
        p.i_m1,
        p.i_a,
        p.i_gears2,
        p.m_conveyor,
        p.f_n,
        p.f,
        p.v_eps,
        p.k_t,
        p.b_t,
        p.i_hand,
    ]);
}

fn decode_params(r: &mut Reader) -> Result<Params, DecodeError> {
    let mut head = [0.0; 17];
    for v in head.iter_mut() {
        *v = r.f64()?;
    }
    let integer = |v: i64| i32::try_from(v).map_err(|_| format!("integer parameter {v} out of range"));
    let n_slots = integer(r.i64()?)?;
    let n_rollers = integer(r.i64()?)?;
    let mut tail = [0.0; 14];
    for v in tail.iter_mut() {
        *v = r.f64()?;
    }
    let [v_g, b_d, c1, c2, z1, z2, p0, pg_mean, pg_amp, pg_omega, r1_closed, r1_open, r2_closed, r2_open, t_open, dp_lam, g_cav] =
        head;
    let [alpha0, i13, i_out, r10, i_m1, i_a, i_gears2, m_conveyor, f_n, f, v_eps, k_t, b_t, i_hand] = tail;
    Ok(Params {
        v_g,
        b_d,
        c1,
        c2,
        z1,
        z2,
        p0,
        pg_mean,
        pg_amp,
        pg_omega,
        r1_closed,
        r1_open,
        r2_closed,
        r2_open,
        t_open,
        dp_lam,
        g_cav,
        n_slots,
        n_rollers,
        alpha0,
        i13,
        i_out,
        r10,
        i_m1,
        i_a,
        i_gears2,
        m_conveyor,
        f_n,
        f,
        v_eps,
        k_t,
        b_t,
        i_hand,
    })
}

/// The engine's body inside the shell's envelope (which holds the
/// standard, interface, phase, tolerance and times).
pub fn encode(c: &Conveyor, w: &mut Writer) {
    w.i64(i64::from(c.dof));
    encode_params(w, &c.params);
    let i = &c.inputs;
    w.f64s(&[i.valve_command, i.pg_mean, i.q_g_max, i.m_hand, i.f_n]);
    w.bool(c.clamp_warned);
    w.bool(c.simulation.is_some());
    if let Some(simulation) = &c.simulation {
        simulation.encode(w);
    }
    w.bool(c.exchange.is_some());
    if let Some(exchange) = &c.exchange {
        w.f64(exchange.t);
        w.f64s(&exchange.x);
        encode_mode(w, exchange.hybrid.mode());
    }
}

pub fn decode(r: &mut Reader, envelope: &Envelope) -> Result<Conveyor, DecodeError> {
    let dof = i32::try_from(r.i64()?).map_err(|_| "dof out of range".to_string())?;
    let params = decode_params(r)?;
    let inputs = Inputs {
        valve_command: r.finite("valve_command")?,
        pg_mean: r.finite("pG_mean")?,
        q_g_max: r.finite("Q_G_max")?,
        m_hand: r.finite("M_hand")?,
        f_n: r.finite("F_N")?,
    };
    let clamp_warned = r.bool()?;
    let plant = || -> Result<Plant, DecodeError> {
        let dof = match dof {
            1 => Dof::One,
            2 => Dof::Two,
            _ => return Err(format!("dof = {dof} must be 1 or 2")),
        };
        Plant::new(params, dof).map_err(|e| format!("invalid parameters: {e}"))
    };
    let simulation = if r.bool()? { Some(Simulation::decode(plant()?, r)?) } else { None };
    let exchange = if r.bool()? {
        let mut plant = plant()?;
        plant.set_inputs(inputs);
        let t = r.finite("time")?;
        let mut x = [0.0; NX];
        for v in x.iter_mut() {
            *v = r.finite("continuous state")?;
        }
        let hybrid = Hybrid::with_mode(plant, decode_mode(r, &plant)?);
        Some(Exchange { hybrid, t, x })
    } else {
        None
    };
    // Before initialization the inputs may still wait for the parameters
    // they are checked against (exitInitializationMode checks them).
    if simulation.is_some() || exchange.is_some() {
        inputs.validate(&params).map_err(|e| format!("inputs out of range: {e}"))?;
    }
    let mixed = match envelope.interface {
        Interface::CoSimulation => exchange.is_some(),
        Interface::ModelExchange => simulation.is_some(),
    };
    if mixed {
        return Err("the state mixes the two interfaces".into());
    }
    if envelope.initialized && simulation.is_none() && exchange.is_none() {
        return Err("a state after initialization must carry the model's state".into());
    }
    Ok(Conveyor {
        params,
        dof,
        inputs,
        clamp_warned,
        tolerance: envelope.tolerance,
        start_time: envelope.start_time,
        simulation,
        exchange,
        cached_outputs: None,
    })
}
