//! A minimal FMI 2.0 co-simulation runner on top of fmi-rs 0.3.4.
//!
//! ```text
//! fmi-rs-probe FMU START STOP STEP OUT.csv [name=value ...]
//! ```
//!
//! Unzips the FMU, parses and validates its modelDescription.xml with fmi-rs,
//! runs a co-simulation from START to STOP with the fixed communication step
//! STEP (after setting the given start values), and writes all outputs to
//! OUT.csv (header `time,<outputs>`, one row per communication point).
//!
//! The relative tolerance passed to fmi2SetupExperiment is the one of the
//! DefaultExperiment, as fmpy does; without one, none is passed.
//!
//! Prints `validation problems: N` (and one `VALIDATION: ...` line per
//! problem) on stdout. Exit codes: 0 success, 1 the simulation ran but the
//! model description has validation problems, 2 bad arguments, 3 unzip
//! failed, 4 modelDescription.xml could not be read, 5 the simulation
//! failed, 6 the CSV could not be written.
//!
//! Environment: `FMI_LOG` set turns on the FMU's debug logging,
//! `FMI_LOG_CALLS` set logs every FMI call.

use std::{path::PathBuf, process::ExitCode, sync::Arc};

use fmi_rs::{
    model_description::fmi2::{Causality, ModelDescription},
    sim::fmi2::{SimulationSettings, Trajectories, cs::simulate, csv::write_csv, recorder::Recorder},
    zip::extract_zip_archive,
};

const USAGE: &str = "usage: fmi-rs-probe FMU START STOP STEP OUT.csv [name=value ...]";

/// The command line.
#[derive(Debug)]
struct Args {
    fmu: PathBuf,
    start: f64,
    stop: f64,
    step: f64,
    out: PathBuf,
    start_values: Vec<(String, String)>,
}

fn parse_args(args: &[String]) -> Result<Args, String> {
    if args.len() < 5 {
        return Err(format!("expected at least 5 arguments, got {}", args.len()));
    }
    let number = |what: &str, s: &str| s.parse::<f64>().map_err(|e| format!("{what} {s:?}: {e}"));
    let start_values = args[5..]
        .iter()
        .map(|kv| {
            kv.split_once('=')
                .map(|(k, v)| (k.to_string(), v.to_string()))
                .ok_or_else(|| format!("start value {kv:?} is not name=value"))
        })
        .collect::<Result<_, _>>()?;
    Ok(Args {
        fmu: PathBuf::from(&args[0]),
        start: number("START", &args[1])?,
        stop: number("STOP", &args[2])?,
        step: number("STEP", &args[3])?,
        out: PathBuf::from(&args[4]),
        start_values,
    })
}

fn main() -> ExitCode {
    let argv: Vec<String> = std::env::args().skip(1).collect();
    let args = match parse_args(&argv) {
        Ok(args) => args,
        Err(e) => {
            eprintln!("error: {e}\n{USAGE}");
            return ExitCode::from(2);
        }
    };

    // Removed when it goes out of scope, after the FMU is unloaded.
    let unzipdir = match tempfile::TempDir::new() {
        Ok(dir) => dir,
        Err(e) => {
            eprintln!("error: creating a temporary directory: {e}");
            return ExitCode::from(3);
        }
    };
    if let Err(e) = extract_zip_archive(&args.fmu, &unzipdir) {
        eprintln!("error: unzipping {}: {e}", args.fmu.display());
        return ExitCode::from(3);
    }

    let md = match ModelDescription::from_path(&unzipdir.path().join("modelDescription.xml")) {
        Ok(md) => md,
        Err(e) => {
            eprintln!("error: reading modelDescription.xml: {e}");
            return ExitCode::from(4);
        }
    };
    let problems = md.validate();
    for p in &problems {
        println!("VALIDATION: {}", p.message);
    }
    println!("validation problems: {}", problems.len());

    let tolerance =
        md.defaultExperiment.as_ref().and_then(|e| e.tolerance.as_deref()).and_then(|t| t.parse::<f64>().ok());

    // Record every output (indices into modelVariables).
    let md = Arc::new(md);
    let outputs: Vec<usize> = md
        .modelVariables
        .iter()
        .enumerate()
        .filter(|(_, v)| v.causality == Causality::Output)
        .map(|(i, _)| i)
        .collect();
    // fmi-rs's simulate() takes an Arc<Recorder>; everything runs on this thread.
    #[allow(clippy::arc_with_non_send_sync)]
    let recorder = Arc::new(Recorder::new(Trajectories::new(md.clone(), outputs)));

    let settings = SimulationSettings {
        unzipdir: unzipdir.path().to_path_buf(),
        model_description: md.clone(),
        start_time: args.start,
        stop_time: args.stop,
        logging_on: std::env::var_os("FMI_LOG").is_some(),
        set_stop_time: true,
        output_interval: args.step,
        log_time_scale: false,
        // fmi-rs also compares times with this relative tolerance ("has the
        // stop time been reached"); 1e-6 or 1e-9 are far below STEP/STOP here.
        tolerance: tolerance.unwrap_or(1e-9),
        set_tolerance: tolerance.is_some(),
        start_values: args.start_values,
        log_fmi_calls: std::env::var_os("FMI_LOG_CALLS").is_some(),
        input_file: None,
        early_return_allowed: false,
        event_mode_used: false,
        log_file: None,
        initial_fmu_state_file: None,
        final_fmu_state_file: None,
    };
    if let Err(e) = simulate(&settings, None, recorder.clone()) {
        eprintln!("error: simulation failed: {e} ({e:?})");
        return ExitCode::from(5);
    }

    let trajectories = match Arc::try_unwrap(recorder) {
        Ok(recorder) => recorder.into_trajectories(),
        Err(_) => {
            eprintln!("error: the recorder is still shared after the simulation");
            return ExitCode::from(5);
        }
    };
    if let Err(e) = write_csv(&trajectories, &args.out) {
        eprintln!("error: writing {}: {e}", args.out.display());
        return ExitCode::from(6);
    }
    println!("wrote {} rows to {}", trajectories.step_count(), args.out.display());

    if problems.is_empty() { ExitCode::SUCCESS } else { ExitCode::from(1) }
}
