//! Reads `modelDescription/modelDescription.xml`, the one place the FMU's
//! variables are declared, checks it for the inconsistencies an importer would
//! trip over, and generates the variable table that the crate matches on
//! (`$OUT_DIR/variables.rs`). Any inconsistency fails the build.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;
use std::{env, fs, path::PathBuf};

use quick_xml::events::{BytesStart, Event};
use quick_xml::{Reader, XmlVersion};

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
}

#[derive(Debug, Default)]
struct Description {
    guid: String,
    model_identifier: String,
    units: BTreeMap<String, BTreeSet<String>>,
    log_categories: Vec<String>,
    variables: Vec<Variable>,
    outputs: Vec<usize>,
    initial_unknowns: Vec<usize>,
    default_tolerance: Option<f64>,
}

fn attributes(element: &BytesStart) -> BTreeMap<String, String> {
    element
        .attributes()
        .map(|attribute| {
            let attribute = attribute.expect("malformed attribute");
            let key = attribute.key.as_ref().to_string();
            let value =
                attribute.normalized_value(XmlVersion::Explicit1_0).expect("malformed attribute value").into_owned();
            (key, value)
        })
        .collect()
}

fn parse(text: &str) -> Description {
    let mut reader = Reader::from_str(text);
    let mut description = Description::default();
    let mut current_unit: Option<String> = None;
    let mut in_outputs = false;
    let mut in_initial_unknowns = false;
    loop {
        let event = reader.read_event().expect("malformed XML");
        let (element, is_empty) = match &event {
            Event::Start(element) => (element, false),
            Event::Empty(element) => (element, true),
            Event::End(end) => {
                match end.name().as_ref() {
                    "Unit" => current_unit = None,
                    "Outputs" => in_outputs = false,
                    "InitialUnknowns" => in_initial_unknowns = false,
                    _ => {}
                }
                continue;
            }
            Event::Eof => break,
            _ => continue,
        };
        let attrs = attributes(element);
        let attr = |key: &str| attrs.get(key).cloned();
        match element.name().as_ref() {
            "fmiModelDescription" => {
                assert_eq!(attr("fmiVersion").as_deref(), Some("2.0"), "fmiVersion must be 2.0");
                description.guid = attr("guid").expect("guid missing");
            }
            "CoSimulation" => {
                description.model_identifier = attr("modelIdentifier").expect("modelIdentifier missing");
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
            }
            "Outputs" => in_outputs = !is_empty,
            "InitialUnknowns" => in_initial_unknowns = !is_empty,
            "Unknown" => {
                let index: usize = attr("index").expect("Unknown without index").parse().expect("index");
                if in_outputs {
                    description.outputs.push(index);
                } else if in_initial_unknowns {
                    description.initial_unknowns.push(index);
                }
            }
            _ => {}
        }
    }
    description
}

/// Every rule returns the list of what breaks it, so one build names all problems.
fn check(description: &Description) -> Vec<String> {
    let mut problems = Vec::new();
    let mut names = BTreeSet::new();
    let mut vrs = BTreeSet::new();
    for variable in &description.variables {
        let name = &variable.name;
        let is_identifier = name.chars().next().is_some_and(|c| c.is_ascii_alphabetic())
            && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
        if !is_identifier {
            problems.push(format!("{name}: the name must be an ASCII identifier"));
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
            "parameter" | "input" | "calculatedParameter" | "output" => {}
            other => problems.push(format!("{name}: causality {other} is not used by this FMU")),
        }
        if let Some(start) = &variable.start {
            let parses = match variable.kind.as_str() {
                "Real" => start.parse::<f64>().is_ok_and(f64::is_finite),
                "Integer" => start.parse::<i32>().is_ok(),
                _ => start == "true" || start == "false",
            };
            if !parses {
                problems.push(format!("{name}: start value {start} is not a {}", variable.kind));
            }
        }
    }
    let indices_where = |wanted: &dyn Fn(&Variable) -> bool| -> Vec<usize> {
        (1..=description.variables.len()).filter(|&i| wanted(&description.variables[i - 1])).collect()
    };
    let outputs = indices_where(&|v| v.causality == "output");
    if description.outputs != outputs {
        problems.push(format!("ModelStructure/Outputs lists {:?}, the outputs are {outputs:?}", description.outputs));
    }
    let initial_unknowns = indices_where(&|v| {
        matches!(v.causality.as_str(), "output" | "calculatedParameter") && v.initial.as_deref() == Some("calculated")
    });
    if description.initial_unknowns != initial_unknowns {
        problems.push(format!(
            "ModelStructure/InitialUnknowns lists {:?}, expected {initial_unknowns:?}",
            description.initial_unknowns
        ));
    }
    if description.log_categories.is_empty() {
        problems.push("no LogCategories declared".into());
    }
    if description.default_tolerance.is_none() {
        problems.push("DefaultExperiment needs a tolerance".into());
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
        writeln!(w, "    {},", variable.name).unwrap();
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
            "    VarInfo {{ var: Var::{name}, name: {name:?}, vr: {vr}, kind: Kind::{kind}, causality: Causality::{causality}, variability: Variability::{variability}, start: {start}, unit: {unit:?} }},",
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
    writeln!(w, "impl Var {{").unwrap();
    writeln!(w, "    /// The variable with this value reference, if any.").unwrap();
    writeln!(w, "    pub const fn from_vr(vr: u32) -> Option<Var> {{").unwrap();
    writeln!(w, "        match vr {{").unwrap();
    for variable in &description.variables {
        writeln!(w, "            {} => Some(Var::{}),", variable.vr, variable.name).unwrap();
    }
    writeln!(w, "            _ => None,").unwrap();
    writeln!(w, "        }}").unwrap();
    writeln!(w, "    }}").unwrap();
    writeln!(w, "}}").unwrap();
    out
}

fn main() {
    println!("cargo:rerun-if-changed={SOURCE}");
    println!("cargo:rerun-if-changed=build.rs");
    let text = fs::read_to_string(SOURCE).unwrap_or_else(|e| panic!("cannot read {SOURCE}: {e}"));
    let description = parse(&text);
    let problems = check(&description);
    if !problems.is_empty() {
        panic!("{SOURCE} is inconsistent:\n  {}", problems.join("\n  "));
    }
    let out_dir = PathBuf::from(env::var("OUT_DIR").unwrap());
    fs::write(out_dir.join("variables.rs"), generate(&description)).expect("cannot write the variable table");
}
