//! The conveyor's loading program as a sampled discrete controller of its
//! valve command, plugged into the FMI shell (`fmu-shell`) as one [`Model`]:
//! stop-and-go (N passes in one direction, a pause on each bed between
//! them) or bed selection (a requested bed brought to the rammer the
//! shortest way on a chain loop, then held). It reacts to a completed pass
//! (the cross locked on a new bed) at its next sample by closing the valve:
//! the cross then holds the conveyor exactly on the bed.
//!
//! Nothing here knows FMI beyond the trait; the exports are in [`ffi`].

#![deny(unsafe_code)]

use fmu_shell::codec::{DecodeError, Reader, Writer};
use fmu_shell::model::EventSink;
use fmu_shell::variables::{Causality, Kind, Variability, Variable};
use fmu_shell::Model;

#[allow(unsafe_code)]
pub mod ffi;

include!(concat!(env!("OUT_DIR"), "/variables.rs"));

/// The loading programs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Program {
    StopAndGo = 1,
    BedSelection = 2,
}

/// What the controller is doing (the output `stage`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    Driving = 0,
    Pausing = 1,
    /// Stop-and-go finished, or the requested bed reached and held.
    Resting = 2,
}

/// The bed to drive to from `current` for the request `bed`: on a loop of
/// `beds` beds the nearer way (forwards on a tie), on an open chain
/// (`beds` = 0) straight there.
pub fn bed_target(current: i32, bed: i32, beds: i32) -> i32 {
    if beds <= 0 {
        return bed;
    }
    let ahead = (bed - current).rem_euclid(beds);
    if ahead <= beds - ahead {
        current + ahead
    } else {
        current - (beds - ahead)
    }
}

/// The controller: parameters, inputs as last set, and its discrete state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ValveController {
    // Parameters.
    pub program: i32,
    pub n_passes: i32,
    pub pause: f64,
    pub direction: i32,
    pub beds: i32,
    pub sample_period: f64,
    // Inputs.
    pub bed: i32,
    pub locked: bool,
    pub bed_request: i32,
    // State.
    pub command: f64,
    pub stage: Stage,
    pub passes_done: i32,
    pub target: i32,
    /// The bed the current stop-and-go pass started from.
    pub start_bed: i32,
    pub pause_until: f64,
    /// Bed selection: the request the target was computed for.
    pub request: Option<i32>,
    /// Bed selection: the way the conveyor was sent when it left a bed.
    pub travel: f64,
    /// Samples are at `t0 + k * sample_period`; the next is k = `next`.
    pub t0: f64,
    pub next: u64,
}

impl ValveController {
    fn program(&self) -> Program {
        if self.program == 2 {
            Program::BedSelection
        } else {
            Program::StopAndGo
        }
    }

    /// One sample at time `t` with the inputs as set.
    fn sample(&mut self, t: f64, event: &mut Option<EventSink>) {
        let mut say = |text: &str| {
            if let Some(sink) = event.as_mut() {
                sink(t, text);
            }
        };
        match self.program() {
            Program::StopAndGo => match self.stage {
                Stage::Driving if self.locked && self.bed != self.start_bed => {
                    self.passes_done += 1;
                    self.command = 0.0;
                    if self.passes_done >= self.n_passes {
                        self.stage = Stage::Resting;
                        say(&format!(
                            "pass {} of {} done on bed {}: valve closed, program over",
                            self.passes_done, self.n_passes, self.bed
                        ));
                    } else {
                        self.stage = Stage::Pausing;
                        self.pause_until = t + self.pause;
                        say(&format!(
                            "pass {} of {} done on bed {}: valve closed for the pause",
                            self.passes_done, self.n_passes, self.bed
                        ));
                    }
                }
                Stage::Pausing if t >= self.pause_until - 1e-9 * self.sample_period => self.start_pass(&mut say),
                _ => {}
            },
            Program::BedSelection => {
                if self.request != Some(self.bed_request) {
                    self.request = Some(self.bed_request);
                    self.target = bed_target(self.bed, self.bed_request, self.beds);
                    say(&format!("bed {} requested: driving to bed {}", self.bed_request, self.target));
                }
                if self.locked && self.bed == self.target {
                    if self.stage != Stage::Resting {
                        say(&format!("bed {} reached: valve closed, the cross holds it", self.bed));
                    }
                    self.stage = Stage::Resting;
                    self.command = 0.0;
                } else {
                    self.stage = Stage::Driving;
                    if self.locked {
                        self.travel = f64::from((self.target - self.bed).signum());
                        self.command = self.travel;
                    } else if self.bed == self.target {
                        // Left the target in the middle of a pass: back to it.
                        self.command = -self.travel;
                    } else {
                        self.command = f64::from((self.target - self.bed).signum());
                    }
                }
            }
        }
        self.target = match self.program() {
            Program::StopAndGo if self.stage == Stage::Driving => self.start_bed + self.direction,
            Program::StopAndGo => self.bed,
            Program::BedSelection => self.target,
        };
    }

    fn start_pass(&mut self, say: &mut impl FnMut(&str)) {
        self.stage = Stage::Driving;
        self.start_bed = self.bed;
        self.command = f64::from(self.direction);
        say(&format!("pass {} of {} from bed {}: valve open", self.passes_done + 1, self.n_passes, self.bed));
    }

    fn check(&self) -> Result<(), String> {
        if !matches!(self.program, 1 | 2) {
            return Err(format!("program = {} must be 1 (stop-and-go) or 2 (bed selection)", self.program));
        }
        if self.n_passes < 0 {
            return Err(format!("n_passes = {} must be >= 0", self.n_passes));
        }
        if !(self.pause.is_finite() && self.pause >= 0.0) {
            return Err(format!("pause = {} must be >= 0", self.pause));
        }
        if !matches!(self.direction, -1 | 1) {
            return Err(format!("direction = {} must be +1 or -1", self.direction));
        }
        if self.beds < 0 {
            return Err(format!("beds = {} must be >= 0", self.beds));
        }
        if !(self.sample_period.is_finite() && self.sample_period > 0.0) {
            return Err(format!("sample_period = {} must be > 0", self.sample_period));
        }
        Ok(())
    }
}

fn finite(value: f64) -> Result<f64, String> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(format!("{value} is not finite"))
    }
}

impl Model for ValveController {
    const MODEL_IDENTIFIER: &'static str = MODEL_IDENTIFIER;
    const GUID: &'static str = GUID;
    const VARIABLES: &'static [Variable] = VARIABLES;
    const LOG_CATEGORIES: &'static [&'static str] = LOG_CATEGORIES;
    const STATE_FORMAT: u64 = 1;

    fn new() -> Self {
        ValveController {
            program: 1,
            n_passes: 3,
            pause: 2.0,
            direction: 1,
            beds: 0,
            sample_period: 1e-3,
            bed: 0,
            locked: true,
            bed_request: 0,
            command: 0.0,
            stage: Stage::Driving,
            passes_done: 0,
            target: 0,
            start_bed: 0,
            pause_until: 0.0,
            request: None,
            travel: 0.0,
            t0: 0.0,
            next: 0,
        }
    }

    fn get_real(&self, vr: u32) -> f64 {
        match vr {
            vr::VALVE_COMMAND => self.command,
            vr::PAUSE => self.pause,
            vr::SAMPLE_PERIOD => self.sample_period,
            _ => unreachable!("value reference {vr} is no Real"),
        }
    }

    fn get_integer(&self, vr: u32) -> i32 {
        match vr {
            vr::BED => self.bed,
            vr::BED_REQUEST => self.bed_request,
            vr::PROGRAM => self.program,
            vr::N_PASSES => self.n_passes,
            vr::DIRECTION => self.direction,
            vr::BEDS => self.beds,
            vr::PASSES_DONE => self.passes_done,
            vr::TARGET_BED => self.target,
            vr::STAGE => self.stage as i32,
            _ => unreachable!("value reference {vr} is no Integer"),
        }
    }

    fn get_boolean(&self, vr: u32) -> bool {
        match vr {
            vr::LOCKED => self.locked,
            _ => unreachable!("value reference {vr} is no Boolean"),
        }
    }

    fn set_real(&mut self, vr: u32, value: f64) -> Result<(), String> {
        let value = finite(value)?;
        match vr {
            vr::PAUSE => self.pause = value,
            vr::SAMPLE_PERIOD => self.sample_period = value,
            _ => unreachable!("value reference {vr} is no settable Real"),
        }
        Ok(())
    }

    fn set_integer(&mut self, vr: u32, value: i32) -> Result<(), String> {
        match vr {
            vr::BED => self.bed = value,
            vr::BED_REQUEST => self.bed_request = value,
            vr::PROGRAM => self.program = value,
            vr::N_PASSES => self.n_passes = value,
            vr::DIRECTION => self.direction = value,
            vr::BEDS => self.beds = value,
            _ => unreachable!("value reference {vr} is no settable Integer"),
        }
        Ok(())
    }

    fn set_boolean(&mut self, vr: u32, value: bool) -> Result<(), String> {
        match vr {
            vr::LOCKED => self.locked = value,
            _ => unreachable!("value reference {vr} is no settable Boolean"),
        }
        Ok(())
    }

    fn initialize(&mut self, start_time: f64) -> Result<(), String> {
        self.check()?;
        self.t0 = start_time;
        self.next = 1;
        self.start_bed = self.bed;
        self.target = self.bed;
        match self.program() {
            Program::StopAndGo if self.n_passes > 0 => self.start_pass(&mut |_| {}),
            Program::StopAndGo => self.stage = Stage::Resting,
            Program::BedSelection => {}
        }
        // The first sample is at the start time.
        self.sample(start_time, &mut None);
        Ok(())
    }

    fn step(&mut self, t: f64, h: f64, mut event: Option<EventSink>) -> Result<(), String> {
        let end = t + h + 1e-6 * self.sample_period;
        loop {
            let at = self.t0 + self.next as f64 * self.sample_period;
            if at > end {
                return Ok(());
            }
            self.sample(at, &mut event);
            self.next += 1;
        }
    }

    fn encode(&self, w: &mut Writer) {
        for v in [self.program, self.n_passes, self.direction, self.beds, self.bed, self.bed_request] {
            w.i64(i64::from(v));
        }
        w.f64s(&[self.pause, self.sample_period, self.command, self.pause_until, self.travel, self.t0]);
        w.bool(self.locked);
        w.i64(self.stage as i64);
        for v in [self.passes_done, self.target, self.start_bed] {
            w.i64(i64::from(v));
        }
        w.bool(self.request.is_some());
        w.i64(i64::from(self.request.unwrap_or(0)));
        w.u64(self.next);
    }

    fn decode(r: &mut Reader) -> Result<Self, DecodeError> {
        let mut int = || -> Result<i32, DecodeError> {
            let v = r.i64()?;
            i32::try_from(v).map_err(|_| format!("an Integer has the value {v}"))
        };
        let [program, n_passes, direction, beds, bed, bed_request] = [int()?, int()?, int()?, int()?, int()?, int()?];
        let pause = r.finite("pause")?;
        let sample_period = r.finite("sample_period")?;
        let command = r.finite("valve_command")?;
        let pause_until = r.finite("the end of the pause")?;
        let travel = r.finite("the way of travel")?;
        let t0 = r.finite("the start time")?;
        let locked = r.bool()?;
        let stage = match r.i64()? {
            0 => Stage::Driving,
            1 => Stage::Pausing,
            2 => Stage::Resting,
            s => return Err(format!("stage {s} is unknown")),
        };
        let mut int = || -> Result<i32, DecodeError> {
            let v = r.i64()?;
            i32::try_from(v).map_err(|_| format!("an Integer has the value {v}"))
        };
        let [passes_done, target, start_bed] = [int()?, int()?, int()?];
        let has_request = r.bool()?;
        let request = i32::try_from(r.i64()?).map_err(|_| "the request is out of range".to_string())?;
        let next = r.u64()?;
        let c = ValveController {
            program,
            n_passes,
            pause,
            direction,
            beds,
            sample_period,
            bed,
            locked,
            bed_request,
            command,
            stage,
            passes_done,
            target,
            start_bed,
            pause_until,
            request: has_request.then_some(request),
            travel,
            t0,
            next,
        };
        c.check()?;
        Ok(c)
    }
}
