//! study-runner: runs a batch of a design study's runs (scripts/studies/native.py
//! writes the batch to stdin) on one instance of the FMU's own library,
//! reset between runs, and writes one line of metrics or failure per run to
//! stdout, as soon as the run ends.
//!
//! Input, one item per line, fields separated by tabs (numbers as Python's
//! repr, which parses back to the same bits):
//!   library PATH | guid GUID | resources URI | instance NAME | tolerance TOL
//!   paper H N_STEPS | stop_and_go H N_STEPS PASSES PAUSE_STEPS
//!   outputs VR(p1 p2 v_conv M_M Q1 Q2 alpha) VR(passes) VR(valve_command)
//!   run INDEX ALPHA_E P0 OPEN_COMMAND [R|I|B VR VALUE]...
//! Output per run: `INDEX ok M...` (the metrics, shortest round-trip form) or
//! `INDEX fail CALL ARG STATUS [STATUS MESSAGE]...` (messages escaped: \\ \t \n \r).
//! A line `time NS_IN_FMI NS_TOTAL RUNS` ends the output.

mod fmi;
mod metrics;

use std::io::{BufRead, BufWriter, Write};
use std::time::{Duration, Instant};

use fmi::{Instance, Library, Message};
use metrics::Trace;

const FMI2_WARNING: i32 = 1;

#[derive(Debug, Clone, Copy)]
enum Scenario {
    Paper { h: f64, n_steps: usize },
    StopAndGo { h: f64, n_steps: usize, passes: i32, pause_steps: usize },
}

#[derive(Debug)]
enum Value {
    Real(f64),
    Integer(i32),
    Boolean(bool),
}

#[derive(Debug)]
struct Run {
    index: u64,
    alpha_e: f64,
    p0: f64,
    open_command: f64,
    values: Vec<(u32, Value)>,
}

#[derive(Debug, Default)]
struct Batch {
    library: String,
    guid: String,
    resources: String,
    instance: String,
    tolerance: f64,
    scenario: Option<Scenario>,
    reals: Vec<u32>,
    passes: u32,
    command: u32,
    runs: Vec<Run>,
}

/// Where a run stopped: the call (as scripts/studies/native.py names it), its
/// argument (the value's position, the step, or the passes done), the status.
#[derive(Debug)]
struct Failure {
    call: &'static str,
    arg: i64,
    status: i32,
}

fn fail(call: &'static str, arg: i64, status: i32) -> Failure {
    Failure { call, arg, status }
}

fn field<T: std::str::FromStr>(fields: &[&str], i: usize, line: &str) -> Result<T, String> {
    fields.get(i).and_then(|f| f.parse().ok()).ok_or_else(|| format!("bad input line {line:?}"))
}

fn parse(input: impl BufRead) -> Result<Batch, String> {
    let mut batch = Batch::default();
    for line in input.lines() {
        let line = line.map_err(|e| e.to_string())?;
        let fields: Vec<&str> = line.split('\t').collect();
        let rest = || fields[1..].join("\t");
        match fields[0] {
            "library" => batch.library = rest(),
            "guid" => batch.guid = rest(),
            "resources" => batch.resources = rest(),
            "instance" => batch.instance = rest(),
            "tolerance" => batch.tolerance = field(&fields, 1, &line)?,
            "paper" => {
                batch.scenario =
                    Some(Scenario::Paper { h: field(&fields, 1, &line)?, n_steps: field(&fields, 2, &line)? })
            }
            "stop_and_go" => {
                batch.scenario = Some(Scenario::StopAndGo {
                    h: field(&fields, 1, &line)?,
                    n_steps: field(&fields, 2, &line)?,
                    passes: field(&fields, 3, &line)?,
                    pause_steps: field(&fields, 4, &line)?,
                })
            }
            "outputs" => {
                batch.reals = (1..8).map(|i| field(&fields, i, &line)).collect::<Result<_, _>>()?;
                batch.passes = field(&fields, 8, &line)?;
                batch.command = field(&fields, 9, &line)?;
            }
            "run" => {
                let mut values = Vec::new();
                for i in (5..fields.len()).step_by(3) {
                    let vr = field(&fields, i + 1, &line)?;
                    let value = match fields[i] {
                        "R" => Value::Real(field(&fields, i + 2, &line)?),
                        "I" => Value::Integer(field(&fields, i + 2, &line)?),
                        "B" => Value::Boolean(field::<u8>(&fields, i + 2, &line)? != 0),
                        _ => return Err(format!("bad value type in {line:?}")),
                    };
                    values.push((vr, value));
                }
                batch.runs.push(Run {
                    index: field(&fields, 1, &line)?,
                    alpha_e: field(&fields, 2, &line)?,
                    p0: field(&fields, 3, &line)?,
                    open_command: field(&fields, 4, &line)?,
                    values,
                });
            }
            "" => {}
            other => return Err(format!("unknown input item {other:?}")),
        }
    }
    Ok(batch)
}

/// The instance across runs: instantiated at the first run, reset between
/// runs, replaced when a reset fails (as scripts/studies/runner.py does).
#[derive(Debug)]
struct Slot<'a> {
    library: &'a Library,
    batch: &'a Batch,
    instance: Option<Instance<'a>>,
    trace: Trace,
    in_fmi: Duration,
}

impl<'a> Slot<'a> {
    fn instantiate(&mut self) -> Result<(), (Failure, Vec<Message>)> {
        let b = self.batch;
        match Instance::new(self.library, &b.instance, &b.guid, &b.resources) {
            Ok(instance) => {
                self.instance = Some(instance);
                Ok(())
            }
            Err(messages) => Err((fail("instantiate", 0, -1), messages)),
        }
    }

    fn start(&mut self, run: &Run) -> Result<(), (Failure, Vec<Message>)> {
        match self.instance.as_mut() {
            None => self.instantiate()?,
            Some(instance) => {
                if instance.reset() > FMI2_WARNING {
                    self.instance = None;
                    self.instantiate()?;
                }
            }
        }
        let instance = self.instance.as_mut().expect("instantiated above");
        instance.clear_messages();
        let checked =
            |status: i32, call, arg| if status > FMI2_WARNING { Err(fail(call, arg, status)) } else { Ok(()) };
        let started = (|| {
            checked(instance.setup_experiment(self.batch.tolerance), "setup", 0)?;
            for (i, (vr, value)) in run.values.iter().enumerate() {
                let status = match *value {
                    Value::Real(v) => instance.set_real(*vr, v),
                    Value::Integer(v) => instance.set_integer(*vr, v),
                    Value::Boolean(v) => instance.set_boolean(*vr, v),
                };
                checked(status, "set", i as i64)?;
            }
            checked(instance.enter_initialization_mode(), "enter", 0)?;
            checked(instance.exit_initialization_mode(), "exit", 0)
        })();
        started.map_err(|f| (f, instance.take_messages()))
    }

    /// One run's scenario; fills `self.trace`.
    fn simulate(&mut self, run: &Run) -> Result<(), (Failure, Vec<Message>)> {
        self.start(run)?;
        let b = self.batch;
        let instance = self.instance.as_mut().expect("started");
        let scenario = b.scenario.expect("checked before the runs");
        let (h, n_steps, schedule) = match scenario {
            Scenario::Paper { h, n_steps } => (h, n_steps, None),
            Scenario::StopAndGo { h, n_steps, passes, pause_steps } => (h, n_steps, Some((passes, pause_steps))),
        };
        let trace = &mut self.trace;
        trace.clear();
        trace.h = h;
        let mut reals = [0.0; 7];
        let mut ints = [0i32; 1];
        let clock = Instant::now();
        let mut get = |instance: &mut Instance, trace: &mut Trace, k: i64| -> Result<(), Failure> {
            if instance.get_reals(&b.reals, &mut reals) > FMI2_WARNING {
                return Err(fail("get_real", k, 3));
            }
            if instance.get_integers(&[b.passes], &mut ints) > FMI2_WARNING {
                return Err(fail("get_integer", k, 3));
            }
            trace.push(&reals, ints[0]);
            Ok(())
        };
        let looped = (|| {
            get(instance, trace, 0)?;
            let passes0 = trace.passes[0];
            let mut u = run.open_command;
            let (mut done, mut reopen_at, mut end_at) = (0i32, usize::MAX, n_steps);
            let mut k = 0;
            while k < end_at {
                let t = k as f64 * h;
                let status = instance.do_step(t, (k + 1) as f64 * h - t);
                get(instance, trace, k as i64 + 1)?;
                if status > FMI2_WARNING {
                    return Err(fail("do_step", k as i64, status));
                }
                k += 1;
                if let Some((passes, pause_steps)) = schedule {
                    if u != 0.0 && trace.passes[k] != passes0.wrapping_add(done) {
                        // The pass ended within the last step: close the valve for the pause.
                        done += 1;
                        u = 0.0;
                        checked_command(instance, b.command, u)?;
                        if done >= passes {
                            end_at = n_steps.min(k + pause_steps);
                        } else {
                            reopen_at = k + pause_steps;
                        }
                    } else if u == 0.0 && k == reopen_at {
                        u = run.open_command;
                        checked_command(instance, b.command, u)?;
                    }
                }
            }
            if let Some((passes, _)) = schedule {
                if done < passes {
                    return Err(fail("passes", i64::from(done), 0));
                }
            }
            for p in trace.passes.iter_mut() {
                *p = p.wrapping_sub(passes0);
            }
            Ok(())
        })();
        self.in_fmi += clock.elapsed();
        looped.map_err(|f| (f, instance.take_messages()))
    }
}

fn checked_command(instance: &mut Instance, vr: u32, u: f64) -> Result<(), Failure> {
    let status = instance.set_real(vr, u);
    if status > FMI2_WARNING {
        return Err(fail("set_command", 0, status));
    }
    Ok(())
}

fn escape(text: &str) -> String {
    text.replace('\\', "\\\\").replace('\t', "\\t").replace('\n', "\\n").replace('\r', "\\r")
}

fn main() {
    let stdin = std::io::stdin();
    let batch = match parse(stdin.lock()) {
        Ok(batch) if batch.scenario.is_some() => batch,
        Ok(_) => exit("no scenario in the input"),
        Err(e) => exit(&e),
    };
    let library = Library::load(&batch.library).unwrap_or_else(|e| exit(&e));
    let mut slot =
        Slot { library: &library, batch: &batch, instance: None, trace: Trace::default(), in_fmi: Duration::ZERO };
    let mut out = BufWriter::new(std::io::stdout().lock());
    let total = Instant::now();
    for run in &batch.runs {
        let line = match slot.simulate(run) {
            Ok(()) => {
                let m = metrics::metrics_of(&slot.trace, run.alpha_e, run.p0);
                let values: Vec<String> = m.iter().map(|v| format!("{v:e}")).collect();
                format!("{}\tok\t{}", run.index, values.join("\t"))
            }
            Err((f, messages)) => {
                let mut line = format!("{}\tfail\t{}\t{}\t{}", run.index, f.call, f.arg, f.status);
                for (status, text) in messages {
                    line.push_str(&format!("\t{status}\t{}", escape(&text)));
                }
                line
            }
        };
        // Flushed per run: a row written is a row kept if a later run crashes.
        // A reader that went away ends the batch.
        if writeln!(out, "{line}").and_then(|()| out.flush()).is_err() {
            std::process::exit(1);
        }
    }
    let _ = writeln!(out, "time\t{}\t{}\t{}", slot.in_fmi.as_nanos(), total.elapsed().as_nanos(), batch.runs.len());
}

fn exit(message: &str) -> ! {
    eprintln!("study-runner: {message}");
    std::process::exit(2)
}
