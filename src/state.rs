//! Serialized FMU states: a versioned header naming this model, the
//! parameters, the instance's state and the integrator's (lookahead
//! included), and a checksum. Reading checks all of it before anything is
//! handed back, so a bad byte string can never half-set an instance.

use crate::hybrid::States;
use crate::hybrid::{Hybrid, NX};
use crate::model::{Dof, Inputs, Params, Plant};
use crate::simulation::Simulation;
use crate::simulation::{decode_mode, encode_mode};
use crate::variables::GUID;
use fmu_shell::codec::{checksum, DecodeError, Reader, Writer};
use fmu_shell::{Interface, Phase, Standard};

const MAGIC: &[u8; 8] = b"ShConvSt";
/// Raise when the layout or the meaning of a field changes; older states
/// are then refused by name.
/// Version 2: the continuous inputs (valve_command in [−1, 1], pG_mean,
/// Q_G_max, M_hand, F_N) and the parameter i_hand. Version 3: the interface
/// and the Model Exchange state. Version 4: the standard (FMI 2.0 or 3.0) and
/// the simulation's last event time. Version 5: the rigid model's dense
/// output as Tsitouras' polynomial in θ (Dormand–Prince's form before).
pub const FORMAT_VERSION: u64 = 6;

/// A Model Exchange instance after initialization: the model with its
/// discrete state, the time and the continuous states the importer set.
#[derive(Clone, Copy, Debug)]
pub struct Exchange {
    pub hybrid: Hybrid,
    pub t: f64,
    pub x: States,
}

/// Everything an FMU state holds: all of the instance but its name,
/// callbacks and logging switches.
#[derive(Clone, Copy, Debug)]
pub struct Snapshot {
    pub standard: Standard,
    pub interface: Interface,
    pub phase: Phase,
    pub params: Params,
    pub dof: i32,
    /// The inputs as last set (the valve command clamped).
    pub inputs: Inputs,
    pub clamp_warned: bool,
    pub tolerance: f64,
    pub start_time: f64,
    pub stop_time: Option<f64>,
    pub last_successful_time: f64,
    pub simulation: Option<Simulation>,
    pub exchange: Option<Exchange>,
}

/// A snapshot on its way to or from bytes.
#[derive(Clone, Copy, Debug)]
pub struct SavedState(pub Snapshot);

fn phase_code(phase: Phase) -> i64 {
    phase as i64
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

pub fn encode(state: &SavedState) -> Vec<u8> {
    let s = &state.0;
    let mut w = Writer::default();
    w.raw(MAGIC);
    w.u64(FORMAT_VERSION);
    w.u64(GUID.len() as u64);
    w.raw(GUID.as_bytes());
    w.i64(match s.standard {
        Standard::Fmi2 => 2,
        Standard::Fmi3 => 3,
    });
    w.i64(match s.interface {
        Interface::CoSimulation => 0,
        Interface::ModelExchange => 1,
    });
    w.i64(phase_code(s.phase));
    w.i64(i64::from(s.dof));
    encode_params(&mut w, &s.params);
    let i = &s.inputs;
    w.f64s(&[i.valve_command, i.pg_mean, i.q_g_max, i.m_hand, i.f_n]);
    w.f64s(&[s.tolerance, s.start_time, s.last_successful_time]);
    w.bool(s.clamp_warned);
    w.bool(s.stop_time.is_some());
    w.f64(s.stop_time.unwrap_or(0.0));
    w.bool(s.simulation.is_some());
    if let Some(simulation) = &s.simulation {
        simulation.encode(&mut w);
    }
    w.bool(s.exchange.is_some());
    if let Some(exchange) = &s.exchange {
        w.f64(exchange.t);
        w.f64s(&exchange.x);
        encode_mode(&mut w, exchange.hybrid.mode());
    }
    let sum = checksum(&w.bytes);
    w.u64(sum);
    w.bytes
}

pub fn decode(bytes: &[u8]) -> Result<SavedState, DecodeError> {
    if bytes.len() < MAGIC.len() + 16 || &bytes[..MAGIC.len()] != MAGIC {
        return Err("not a state of this FMU (wrong magic bytes)".into());
    }
    let (body, tail) = bytes.split_at(bytes.len() - 8);
    let mut r = Reader::new(body);
    r.raw(MAGIC.len())?;
    let version = r.u64()?;
    if version != FORMAT_VERSION {
        return Err(format!(
            "format version {version}, this FMU reads version {FORMAT_VERSION} only (states of other versions of the FMU cannot be restored)"
        ));
    }
    let guid_len = r.u64()?;
    if guid_len != GUID.len() as u64 || r.raw(GUID.len())? != GUID.as_bytes() {
        return Err("the state belongs to another model (GUID differs)".into());
    }
    let stored_sum = u64::from_le_bytes(tail.try_into().expect("8 bytes"));
    if checksum(body) != stored_sum {
        return Err("checksum mismatch: the bytes are truncated or corrupted".into());
    }
    let standard = match r.i64()? {
        2 => Standard::Fmi2,
        3 => Standard::Fmi3,
        code => return Err(format!("unknown standard {code}")),
    };
    let interface = match r.i64()? {
        0 => Interface::CoSimulation,
        1 => Interface::ModelExchange,
        code => return Err(format!("unknown interface {code}")),
    };
    let phase = Phase::saved(r.i64()?)?;
    let dof = i32::try_from(r.i64()?).map_err(|_| "dof out of range".to_string())?;
    let params = decode_params(&mut r)?;
    let inputs = Inputs {
        valve_command: r.finite("valve_command")?,
        pg_mean: r.finite("pG_mean")?,
        q_g_max: r.finite("Q_G_max")?,
        m_hand: r.finite("M_hand")?,
        f_n: r.finite("F_N")?,
    };
    let tolerance = r.finite("tolerance")?;
    let start_time = r.finite("start time")?;
    let last_successful_time = r.finite("last successful time")?;
    let clamp_warned = r.bool()?;
    let has_stop = r.bool()?;
    let stop = r.finite("stop time")?;
    if !(tolerance > 0.0 && tolerance < 1.0) {
        return Err("tolerance out of range".into());
    }
    let plant = || -> Result<Plant, DecodeError> {
        let dof = match dof {
            1 => Dof::One,
            2 => Dof::Two,
            _ => return Err(format!("dof = {dof} must be 1 or 2")),
        };
        Plant::new(params, dof).map_err(|e| format!("invalid parameters: {e}"))
    };
    let simulation = if r.bool()? { Some(Simulation::decode(plant()?, &mut r)?) } else { None };
    let exchange = if r.bool()? {
        let mut plant = plant()?;
        plant.set_inputs(inputs);
        let t = r.finite("time")?;
        let mut x = [0.0; NX];
        for v in x.iter_mut() {
            *v = r.finite("continuous state")?;
        }
        let hybrid = Hybrid::with_mode(plant, decode_mode(&mut r, &plant)?);
        Some(Exchange { hybrid, t, x })
    } else {
        None
    };
    // Before initialization the inputs may still wait for the parameters
    // they are checked against (exitInitializationMode checks them).
    if simulation.is_some() || exchange.is_some() {
        inputs.validate(&params).map_err(|e| format!("inputs out of range: {e}"))?;
    }
    let allowed = match interface {
        Interface::CoSimulation => {
            matches!(phase, Phase::Instantiated | Phase::InitializationMode | Phase::StepComplete | Phase::StepFailed)
                || (standard == Standard::Fmi3 && phase == Phase::EventMode)
        }
        Interface::ModelExchange => matches!(
            phase,
            Phase::Instantiated | Phase::InitializationMode | Phase::EventMode | Phase::ContinuousTimeMode
        ),
    };
    if !(allowed || matches!(phase, Phase::Terminated | Phase::Error)) {
        return Err(format!("phase {phase:?} does not exist in {}", interface.name()));
    }
    let mixed = match interface {
        Interface::CoSimulation => exchange.is_some(),
        Interface::ModelExchange => simulation.is_some(),
    };
    if mixed {
        return Err("the state mixes the two interfaces".into());
    }
    let initialized = match interface {
        Interface::CoSimulation => {
            matches!(phase, Phase::StepComplete | Phase::StepFailed | Phase::EventMode | Phase::Terminated)
        }
        Interface::ModelExchange => matches!(phase, Phase::EventMode | Phase::ContinuousTimeMode | Phase::Terminated),
    };
    if initialized && simulation.is_none() && exchange.is_none() {
        return Err(format!("a state in phase {phase:?} must carry the model's state"));
    }
    if !r.is_empty() {
        return Err("trailing bytes after the state".into());
    }
    Ok(SavedState(Snapshot {
        standard,
        interface,
        phase,
        params,
        dof,
        inputs,
        clamp_warned,
        tolerance,
        start_time,
        stop_time: has_stop.then_some(stop),
        last_successful_time,
        simulation,
        exchange,
    }))
}
