//! Reads `modelDescription/modelDescription.xml`, the one place the FMU's
//! variables are declared, checks it for the inconsistencies an importer would
//! trip over, and generates the variable table that the crate matches on
//! (`$OUT_DIR/variables.rs`); the shell's generator writes the FMI 3.0 model
//! description (`$OUT_DIR/fmi3/modelDescription.xml`, same variables with
//! FMI 3.0 types).
//! Any inconsistency fails the build.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;
use std::{env, fs, path::PathBuf};

use fmu_shell::build::{variable_row, walk, Item};

const SOURCE: &str = "modelDescription/modelDescription.xml";

#[derive(Debug, Default)]
struct Variable {
    name: String,
    vr: u32,
    causality: String,
    variability: String,
    initial: Option<String>,
    description: String,
    kind: String,
    unit: Option<String>,
    display_unit: Option<String>,
    start: Option<String>,
    /// 1-based index of the state this variable is the derivative of.
    derivative: Option<usize>,
    /// A state the event update may change.
    reinit: bool,
    min: Option<String>,
    max: Option<String>,
}

/// A ModelStructure entry: index and dependencies (None: on every known).
type Unknown = (usize, Option<Vec<usize>>);

#[derive(Debug, Default)]
struct Description {
    guid: String,
    model_identifier: String,
    exchange_model_identifier: Option<String>,
    number_of_event_indicators: usize,
    units: BTreeMap<String, BTreeSet<String>>,
    log_categories: Vec<String>,
    variables: Vec<Variable>,
    outputs: Vec<Unknown>,
    initial_unknowns: Vec<Unknown>,
    derivatives: Vec<Unknown>,
    default_tolerance: Option<f64>,
    /// VendorAnnotations: value references of the event indicator variables.
    event_indicators: Vec<u32>,
    version: String,
    /// author, copyright and license, in this order, as FMI 2.0 and 3.0 name them.
    release: [(&'static str, String); 3],
}

fn parse(text: &str) -> Description {
    let mut description = Description::default();
    let mut current_unit: Option<String> = None;
    let mut in_outputs = false;
    let mut in_initial_unknowns = false;
    let mut in_derivatives = false;
    walk(text, |item| {
        let (element, attrs, is_empty) = match item {
            Item::Element { name, attrs, empty } => (name, attrs, empty),
            Item::End(end) => {
                match end {
                    "Unit" => current_unit = None,
                    "Outputs" => in_outputs = false,
                    "InitialUnknowns" => in_initial_unknowns = false,
                    "Derivatives" => in_derivatives = false,
                    _ => {}
                }
                return;
            }
        };
        let attr = |key: &str| attrs.get(key).cloned();
        match element {
            "fmiModelDescription" => {
                assert_eq!(attr("fmiVersion").as_deref(), Some("2.0"), "fmiVersion must be 2.0");
                description.guid = attr("guid").expect("guid missing");
                description.version = attr("version").unwrap_or_default();
                description.release =
                    ["author", "copyright", "license"].map(|key| (key, attr(key).unwrap_or_default()));
                description.number_of_event_indicators = attr("numberOfEventIndicators")
                    .map_or(0, |n| n.parse().expect("numberOfEventIndicators must be an unsigned integer"));
            }
            "CoSimulation" => {
                description.model_identifier = attr("modelIdentifier").expect("modelIdentifier missing");
            }
            "ModelExchange" => {
                description.exchange_model_identifier =
                    Some(attr("modelIdentifier").expect("ModelExchange without modelIdentifier"));
            }
            "Unit" => {
                let name = attr("name").expect("Unit without name");
                assert!(
                    description.units.insert(name.clone(), BTreeSet::new()).is_none(),
                    "unit {name} declared twice"
                );
                if !is_empty {
                    current_unit = Some(name);
                }
            }
            "DisplayUnit" => {
                let unit = current_unit.as_ref().expect("DisplayUnit outside a Unit");
                let name = attr("name").expect("DisplayUnit without name");
                description.units.get_mut(unit).unwrap().insert(name);
            }
            "EventIndicator" => description.event_indicators.push(
                attr("valueReference").expect("EventIndicator without valueReference").parse().expect("valueReference"),
            ),
            "Category" => description.log_categories.push(attr("name").expect("Category without name")),
            "DefaultExperiment" => {
                description.default_tolerance = attr("tolerance").map(|t| t.parse().expect("tolerance"));
            }
            "ScalarVariable" => description.variables.push(Variable {
                name: attr("name").expect("ScalarVariable without name"),
                vr: attr("valueReference")
                    .expect("valueReference missing")
                    .parse()
                    .expect("valueReference must be an unsigned integer"),
                causality: attr("causality").unwrap_or_else(|| "local".into()),
                variability: attr("variability").unwrap_or_else(|| "continuous".into()),
                initial: attr("initial"),
                description: attr("description").unwrap_or_default(),
                ..Variable::default()
            }),
            kind @ ("Real" | "Integer" | "Boolean") => {
                let variable = description.variables.last_mut().expect("type element outside a ScalarVariable");
                variable.kind = kind.to_string();
                variable.unit = attr("unit");
                variable.display_unit = attr("displayUnit");
                variable.start = attr("start");
                variable.derivative = attr("derivative").map(|i| i.parse().expect("derivative must be an index"));
                variable.reinit = attr("reinit").is_some_and(|r| r == "true");
                variable.min = attr("min");
                variable.max = attr("max");
            }
            "Outputs" => in_outputs = !is_empty,
            "InitialUnknowns" => in_initial_unknowns = !is_empty,
            "Derivatives" => in_derivatives = !is_empty,
            "Unknown" => {
                let index: usize = attr("index").expect("Unknown without index").parse().expect("index");
                let dependencies = attr("dependencies").map(|list| {
                    list.split_whitespace().map(|i| i.parse().expect("dependencies must be indices")).collect()
                });
                if in_outputs {
                    description.outputs.push((index, dependencies));
                } else if in_derivatives {
                    description.derivatives.push((index, dependencies));
                } else if in_initial_unknowns {
                    description.initial_unknowns.push((index, dependencies));
                }
            }
            _ => {}
        }
    });
    description
}

/// Every rule returns the list of what breaks it, so one build names all problems.
fn check(description: &Description) -> Vec<String> {
    let mut problems = Vec::new();
    let mut names = BTreeSet::new();
    let mut vrs = BTreeSet::new();
    for variable in &description.variables {
        let name = &variable.name;
        if !is_identifier(plain_name(name)) {
            problems.push(format!("{name}: the name must be an ASCII identifier or der(identifier)"));
        }
        if !names.insert(name.clone()) {
            problems.push(format!("{name}: declared twice"));
        }
        if !vrs.insert(variable.vr) {
            problems.push(format!("{name}: value reference {} used twice", variable.vr));
        }
        if variable.description.trim().is_empty() {
            problems.push(format!("{name}: no description"));
        }
        if !["Real", "Integer", "Boolean"].contains(&variable.kind.as_str()) {
            problems.push(format!("{name}: no Real, Integer or Boolean element"));
        }
        if variable.kind == "Real" {
            match &variable.unit {
                None => problems.push(format!("{name}: a Real needs a unit")),
                Some(unit) => match description.units.get(unit) {
                    None => problems.push(format!("{name}: unit {unit} is not declared in UnitDefinitions")),
                    Some(display_units) => {
                        if let Some(display) = &variable.display_unit {
                            if !display_units.contains(display) {
                                problems.push(format!("{name}: display unit {display} is not declared for {unit}"));
                            }
                        }
                    }
                },
            }
        }
        let has_start = variable.start.is_some();
        match variable.causality.as_str() {
            "parameter" | "input" if !has_start => problems.push(format!("{name}: needs a start value")),
            "calculatedParameter" | "output" if has_start => {
                problems.push(format!("{name}: is calculated and must have no start value"))
            }
            "calculatedParameter" | "output" if variable.initial.as_deref() != Some("calculated") => {
                problems.push(format!("{name}: must have initial=\"calculated\""))
            }
            "local" if has_start || variable.initial.as_deref() != Some("calculated") => {
                problems.push(format!("{name}: a local variable here is calculated: initial=\"calculated\", no start"))
            }
            "independent"
                if has_start
                    || variable.initial.is_some()
                    || variable.kind != "Real"
                    || variable.variability != "continuous" =>
            {
                problems.push(format!("{name}: the independent variable is a continuous Real without start or initial"))
            }
            "parameter" | "input" | "calculatedParameter" | "output" | "local" | "independent" => {}
            other => problems.push(format!("{name}: causality {other} is not used by this FMU")),
        }
        let number = |text: &str| match variable.kind.as_str() {
            "Real" => text.parse::<f64>().ok().filter(|v| v.is_finite()),
            "Integer" => text.parse::<i32>().ok().map(f64::from),
            _ => None,
        };
        if let Some(start) = &variable.start {
            let parses = match variable.kind.as_str() {
                "Boolean" => start == "true" || start == "false",
                _ => number(start).is_some(),
            };
            if !parses {
                problems.push(format!("{name}: start value {start} is not a {}", variable.kind));
            }
        }
        let bounds = [&variable.min, &variable.max].map(|b| b.as_deref().map(|text| (text, number(text))));
        for (text, value) in bounds.iter().flatten() {
            if value.is_none() {
                problems.push(format!("{name}: bound {text} is not a number of its type {}", variable.kind));
            }
        }
        let (low, high) = (bounds[0].and_then(|b| b.1), bounds[1].and_then(|b| b.1));
        if let Some(start) = variable.start.as_deref().and_then(number) {
            if low.is_some_and(|low| start < low) || high.is_some_and(|high| start > high) {
                problems.push(format!("{name}: start value {start} is outside [min, max]"));
            }
        }
        if low.zip(high).is_some_and(|(low, high)| low > high) {
            problems.push(format!("{name}: min exceeds max"));
        }
    }
    let indices_where = |wanted: &dyn Fn(&Variable) -> bool| -> Vec<usize> {
        (1..=description.variables.len()).filter(|&i| wanted(&description.variables[i - 1])).collect()
    };
    let outputs = indices_where(&|v| v.causality == "output");
    let listed_outputs: Vec<usize> = description.outputs.iter().map(|(i, _)| *i).collect();
    if listed_outputs != outputs {
        problems.push(format!("ModelStructure/Outputs lists {listed_outputs:?}, the outputs are {outputs:?}"));
    }
    problems.extend(check_states(description));
    let states: BTreeSet<usize> = description.variables.iter().filter_map(|v| v.derivative).collect();
    let initial_unknowns: Vec<usize> = (1..=description.variables.len())
        .filter(|&i| {
            let v = &description.variables[i - 1];
            let exposed = matches!(v.causality.as_str(), "output" | "calculatedParameter")
                || v.derivative.is_some()
                || states.contains(&i);
            exposed && v.initial.as_deref() == Some("calculated")
        })
        .collect();
    let listed_initial: Vec<usize> = description.initial_unknowns.iter().map(|(i, _)| *i).collect();
    if listed_initial != initial_unknowns {
        problems
            .push(format!("ModelStructure/InitialUnknowns lists {listed_initial:?}, expected {initial_unknowns:?}"));
    }
    // Knowns (FMI 2.0 §3.4.8): inputs, states and time in the run; inputs,
    // time and exact start values in Initialization Mode.
    let run_knowns: BTreeSet<usize> = indices_where(&|v| matches!(v.causality.as_str(), "input" | "independent"))
        .into_iter()
        .chain(states.iter().copied())
        .collect();
    let initial_knowns: BTreeSet<usize> = indices_where(&|v| {
        matches!(v.causality.as_str(), "input" | "independent") || v.initial.as_deref() == Some("exact")
    })
    .into_iter()
    .collect();
    for (section, unknowns, knowns) in [
        ("Outputs", &description.outputs, &run_knowns),
        ("Derivatives", &description.derivatives, &run_knowns),
        ("InitialUnknowns", &description.initial_unknowns, &initial_knowns),
    ] {
        for (index, dependencies) in unknowns {
            for dependency in dependencies.iter().flatten().filter(|d| !knowns.contains(d)) {
                problems.push(format!("{section}/Unknown {index}: dependency {dependency} is not a known there"));
            }
        }
    }
    for (i, variable) in description.variables.iter().enumerate() {
        if variable.reinit && !states.contains(&(i + 1)) {
            problems.push(format!("{}: reinit is for continuous states only", variable.name));
        }
    }
    let independent = indices_where(&|v| v.causality == "independent");
    if independent.len() != 1 {
        problems.push(format!("FMI 3.0 needs exactly one independent variable (time), found {}", independent.len()));
    }
    if description.event_indicators.len() != description.number_of_event_indicators {
        problems.push(format!(
            "VendorAnnotations lists {} event indicators, numberOfEventIndicators is {}",
            description.event_indicators.len(),
            description.number_of_event_indicators
        ));
    }
    for vr in &description.event_indicators {
        match description.variables.iter().find(|v| v.vr == *vr) {
            Some(v) if v.kind == "Real" && v.causality == "local" && v.variability == "continuous" => {}
            _ => problems.push(format!("event indicator {vr}: not a continuous local Real")),
        }
    }
    let crate_version = env::var("CARGO_PKG_VERSION").unwrap_or_default();
    if description.version != crate_version {
        problems.push(format!(
            "version {:?}: must be Cargo.toml's version {crate_version:?}, so that the FMU names its release",
            description.version
        ));
    }
    for (key, value) in &description.release {
        if value.trim().is_empty() {
            problems.push(format!("fmiModelDescription needs a {key} attribute"));
        }
    }
    if description.log_categories.is_empty() {
        problems.push("no LogCategories declared".into());
    }
    if description.default_tolerance.is_none() {
        problems.push("DefaultExperiment needs a tolerance".into());
    }
    problems
}

fn is_identifier(name: &str) -> bool {
    name.chars().next().is_some_and(|c| c.is_ascii_alphabetic())
        && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
}

/// `x` for a derivative's name `der(x)`, else the name itself.
fn plain_name(name: &str) -> &str {
    name.strip_prefix("der(").and_then(|rest| rest.strip_suffix(')')).unwrap_or(name)
}

/// The Rust identifier of a variable: `der(x)` becomes `der_x`.
fn rust_name(name: &str) -> String {
    if name.starts_with("der(") {
        format!("der_{}", plain_name(name))
    } else {
        name.to_string()
    }
}

/// Continuous states, their derivatives and ModelStructure/Derivatives agree;
/// the Model Exchange interface names the same binary.
fn check_states(description: &Description) -> Vec<String> {
    let mut problems = Vec::new();
    let variables = &description.variables;
    let derivative_indices: Vec<usize> =
        (1..=variables.len()).filter(|&i| variables[i - 1].derivative.is_some()).collect();
    let listed: Vec<usize> = description.derivatives.iter().map(|(i, _)| *i).collect();
    if listed != derivative_indices {
        problems.push(format!(
            "ModelStructure/Derivatives lists {listed:?}, the variables with a derivative attribute are {derivative_indices:?}"
        ));
    }
    for &i in &derivative_indices {
        let derivative = &variables[i - 1];
        let state_index = derivative.derivative.unwrap();
        match variables.get(state_index.wrapping_sub(1)) {
            None => {
                problems.push(format!("{}: derivative of index {state_index}, which does not exist", derivative.name))
            }
            Some(state) => {
                if derivative.name != format!("der({})", state.name) {
                    problems.push(format!("{}: must be named der({}) after its state", derivative.name, state.name));
                }
                if state.kind != "Real" || state.variability != "continuous" {
                    problems.push(format!("{}: a continuous state must be a continuous Real", state.name));
                }
            }
        }
    }
    let events = description.number_of_event_indicators;
    if events == 0 && !derivative_indices.is_empty() {
        problems.push("numberOfEventIndicators is 0 while the model has states and zone edges".into());
    }
    match &description.exchange_model_identifier {
        Some(id) if *id != description.model_identifier => {
            problems.push(format!("ModelExchange names {id}, CoSimulation {}", description.model_identifier))
        }
        None if !derivative_indices.is_empty() => {
            problems.push("continuous states without a ModelExchange element".into())
        }
        _ => {}
    }
    problems
}

fn pascal_case(text: &str) -> String {
    let mut chars = text.chars();
    chars.next().map(|c| c.to_ascii_uppercase().to_string() + chars.as_str()).unwrap_or_default()
}

fn generate(description: &Description) -> String {
    let mut out = String::new();
    let w = &mut out;
    writeln!(w, "// Generated by build.rs from {SOURCE}. Do not edit.").unwrap();
    writeln!(w, "pub const GUID: &str = {:?};", description.guid).unwrap();
    writeln!(w, "pub const MODEL_IDENTIFIER: &str = {:?};", description.model_identifier).unwrap();
    writeln!(w, "pub const DEFAULT_TOLERANCE: f64 = {:?};", description.default_tolerance.unwrap()).unwrap();
    writeln!(
        w,
        "pub const LOG_CATEGORIES: [&str; {}] = {:?};",
        description.log_categories.len(),
        description.log_categories
    )
    .unwrap();
    writeln!(w, "/// One variant per model variable, in the order of the model description.").unwrap();
    writeln!(w, "#[allow(non_camel_case_types)]").unwrap();
    writeln!(w, "#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]").unwrap();
    writeln!(w, "pub enum Var {{").unwrap();
    for variable in &description.variables {
        writeln!(w, "    /// {}", variable.description).unwrap();
        writeln!(w, "    {},", rust_name(&variable.name)).unwrap();
    }
    writeln!(w, "}}").unwrap();
    writeln!(w, "pub const VARIABLES: [VarInfo; {}] = [", description.variables.len()).unwrap();
    for variable in &description.variables {
        let start = match (variable.kind.as_str(), &variable.start) {
            (_, None) => "None".to_string(),
            ("Boolean", Some(s)) => format!("Some({}.0)", u8::from(s == "true")),
            (_, Some(s)) => format!("Some({:?})", s.parse::<f64>().unwrap()),
        };
        writeln!(
            w,
            "    VarInfo {{ var: Var::{var}, name: {name:?}, vr: {vr}, kind: Kind::{kind}, causality: Causality::{causality}, variability: Variability::{variability}, start: {start}, unit: {unit:?} }},",
            var = rust_name(&variable.name),
            name = variable.name,
            vr = variable.vr,
            kind = variable.kind,
            causality = pascal_case(&variable.causality),
            variability = pascal_case(&variable.variability),
            unit = variable.unit.clone().unwrap_or_default(),
        )
        .unwrap();
    }
    writeln!(w, "];").unwrap();
    writeln!(w, "/// The same rows as the shell reads them, in the same order.").unwrap();
    writeln!(w, "pub const TABLE: [Variable; {}] = [", description.variables.len()).unwrap();
    for variable in &description.variables {
        let unit = variable.unit.clone().unwrap_or_default();
        let row = variable_row(
            &variable.name,
            variable.vr,
            &variable.kind,
            &variable.causality,
            &variable.variability,
            &unit,
        );
        writeln!(w, "    {row}").unwrap();
    }
    writeln!(w, "];").unwrap();
    writeln!(w, "impl Var {{").unwrap();
    writeln!(w, "    /// The variable with this value reference, if any.").unwrap();
    writeln!(w, "    #[inline(always)]").unwrap();
    writeln!(w, "    pub const fn from_vr(vr: u32) -> Option<Var> {{").unwrap();
    writeln!(w, "        match vr {{").unwrap();
    for variable in &description.variables {
        writeln!(w, "            {} => Some(Var::{}),", variable.vr, rust_name(&variable.name)).unwrap();
    }
    writeln!(w, "            _ => None,").unwrap();
    writeln!(w, "        }}").unwrap();
    writeln!(w, "    }}").unwrap();
    writeln!(w, "}}").unwrap();
    let var_of = |index: usize| format!("Var::{}", rust_name(&description.variables[index - 1].name));
    let derivatives: Vec<String> = description.derivatives.iter().map(|(i, _)| var_of(*i)).collect();
    let states: Vec<String> =
        description.derivatives.iter().map(|(i, _)| var_of(description.variables[i - 1].derivative.unwrap())).collect();
    writeln!(w, "/// The continuous states, in the order of ModelStructure/Derivatives.").unwrap();
    writeln!(w, "pub const CONTINUOUS_STATES: [Var; {}] = [{}];", states.len(), states.join(", ")).unwrap();
    writeln!(w, "/// Their derivatives, in the same order.").unwrap();
    writeln!(w, "pub const STATE_DERIVATIVES: [Var; {}] = [{}];", derivatives.len(), derivatives.join(", ")).unwrap();
    writeln!(w, "pub const NUMBER_OF_EVENT_INDICATORS: usize = {};", description.number_of_event_indicators).unwrap();
    let indicators: Vec<String> = description
        .event_indicators
        .iter()
        .map(|vr| {
            let v = description.variables.iter().find(|v| v.vr == *vr).unwrap();
            format!("Var::{}", rust_name(&v.name))
        })
        .collect();
    writeln!(w, "/// The event indicator variables, in their order.").unwrap();
    writeln!(w, "pub const EVENT_INDICATORS: [Var; {}] = [{}];", indicators.len(), indicators.join(", ")).unwrap();
    out
}

fn main() {
    println!("cargo:rerun-if-changed={SOURCE}");
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed=Cargo.toml");
    let text = fs::read_to_string(SOURCE).unwrap_or_else(|e| panic!("cannot read {SOURCE}: {e}"));
    let description = parse(&text);
    let problems = check(&description);
    if !problems.is_empty() {
        panic!("{SOURCE} is inconsistent:\n  {}", problems.join("\n  "));
    }
    let out_dir = PathBuf::from(env::var("OUT_DIR").unwrap());
    fs::write(out_dir.join("variables.rs"), generate(&description)).expect("cannot write the variable table");
    let fmi3_dir = out_dir.join("fmi3");
    fs::create_dir_all(&fmi3_dir).expect("cannot create the FMI 3.0 folder");
    // Event Mode in FMI 3.0 Co-Simulation: the conveyor is an ExchangeEngine.
    fs::write(fmi3_dir.join("modelDescription.xml"), fmu_shell::build::fmi3_description(&text, "shell_conveyor", true))
        .expect("cannot write the FMI 3.0 model description");
}
