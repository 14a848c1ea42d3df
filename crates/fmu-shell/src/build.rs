//! For a model crate's build script (feature `build`): reads the model
//! description, the one declaration of the model's variables, checks it
//! (value references 0..n in order, a type and a unit for every Real, the
//! shell's log categories first, the crate's version) and writes the
//! variable table with one constant per value reference, and the model's
//! FMI 3.0 model description generated from it.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use quick_xml::events::{BytesStart, Event};
use quick_xml::{Reader, XmlVersion};

use crate::model::SHELL_CATEGORIES;

/// The attributes of an element, by name, normalized as XML 1.0 says.
pub fn attributes(element: &BytesStart) -> BTreeMap<String, String> {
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

/// What [`walk`] meets in a model description.
#[derive(Debug)]
pub enum Item<'a> {
    /// An element with its attributes; `empty` if it has no content.
    Element { name: &'a str, attrs: BTreeMap<String, String>, empty: bool },
    /// The end of an element with content.
    End(&'a str),
}

/// Hands every element and end tag of `text` to `visit`, in document order;
/// panics on malformed XML.
pub fn walk(text: &str, mut visit: impl FnMut(Item)) {
    let mut reader = Reader::from_str(text);
    loop {
        let event = reader.read_event().expect("malformed XML");
        match &event {
            Event::Start(e) | Event::Empty(e) => {
                let name: String = e.name().as_ref().to_owned();
                let empty = matches!(event, Event::Empty(_));
                visit(Item::Element { name: &name, attrs: attributes(e), empty });
            }
            Event::End(e) => {
                let name: String = e.name().as_ref().to_owned();
                visit(Item::End(&name));
            }
            Event::Eof => break,
            _ => {}
        }
    }
}

/// FMI's camelCase causality or variability as the variant of
/// [`crate::variables`] it names.
pub fn pascal(text: &str) -> String {
    let mut c = text.chars();
    c.next().map(|first| first.to_uppercase().chain(c).collect()).unwrap_or_default()
}

/// One row of a [`crate::variables::Variable`] table, as Rust source (the
/// generated code has `Kind`, `Causality` and `Variability` in scope).
pub fn variable_row(name: &str, vr: u32, kind: &str, causality: &str, variability: &str, unit: &str) -> String {
    format!(
        "Variable {{ name: {name:?}, vr: {vr}, kind: Kind::{kind}, causality: Causality::{}, \
         variability: Variability::{}, unit: {unit:?} }},",
        pascal(causality),
        pascal(variability)
    )
}

/// The Rust source of the variable table of the model description `text`;
/// panics with the reason on any inconsistency. `version` is the crate's.
pub fn generate(text: &str, version: &str) -> String {
    let mut out = String::new();
    let mut rows = Vec::new();
    let mut consts = Vec::new();
    let mut categories = Vec::new();
    let mut current: Option<BTreeMap<String, String>> = None;
    let (mut guid, mut identifier) = (String::new(), String::new());
    walk(text, |item| {
        let Item::Element { name: element, attrs, .. } = item else { return };
        let attr = |key: &str| attrs.get(key).cloned();
        match element {
            "fmiModelDescription" => {
                assert_eq!(attr("fmiVersion").as_deref(), Some("2.0"), "fmiVersion must be 2.0");
                guid = attr("guid").expect("guid missing");
                let declared = attr("version").unwrap_or_default();
                assert_eq!(declared, version, "the model description's version is not the crate's");
            }
            "CoSimulation" => identifier = attr("modelIdentifier").expect("modelIdentifier missing"),
            "Category" => categories.push(attr("name").expect("Category without name")),
            "ScalarVariable" => current = Some(attrs.clone()),
            kind @ ("Real" | "Integer" | "Boolean") => {
                let Some(var) = current.take() else { return };
                let name = var["name"].clone();
                let vr: u32 = var["valueReference"].parse().expect("valueReference must be an unsigned integer");
                assert_eq!(vr as usize, rows.len(), "{name}: value references must be 0, 1, 2... in order");
                let causality = var.get("causality").map_or("local", String::as_str);
                let variability = var.get("variability").map_or("continuous", String::as_str);
                let unit = attr("unit").unwrap_or_default();
                assert!(kind != "Real" || !unit.is_empty(), "{name}: a Real needs a unit");
                assert!(var.contains_key("description"), "{name}: a description is missing");
                rows.push(format!("    {}", variable_row(&name, vr, kind, causality, variability, &unit)));
                let constant: String =
                    name.chars().map(|c| if c.is_alphanumeric() { c.to_ascii_uppercase() } else { '_' }).collect();
                consts.push(format!("    pub const {constant}: u32 = {vr};"));
            }
            _ => {}
        }
    });
    assert!(
        categories.len() >= SHELL_CATEGORIES.len() && categories[..SHELL_CATEGORIES.len()] == SHELL_CATEGORIES,
        "the log categories must start with {SHELL_CATEGORIES:?}"
    );
    writeln!(out, "/// The modelIdentifier of the model description.").unwrap();
    writeln!(out, "pub const MODEL_IDENTIFIER: &str = {identifier:?};").unwrap();
    writeln!(out, "pub const GUID: &str = {guid:?};").unwrap();
    writeln!(out, "pub const LOG_CATEGORIES: &[&str] = &{categories:?};").unwrap();
    writeln!(out, "/// Every variable, indexed by its value reference.").unwrap();
    writeln!(out, "pub const VARIABLES: &[Variable] = &[\n{}\n];", rows.join("\n")).unwrap();
    writeln!(out, "/// The value reference of each variable, by name.").unwrap();
    writeln!(out, "pub mod vr {{\n{}\n}}", consts.join("\n")).unwrap();
    out
}

fn xml_escape(text: &str) -> String {
    text.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// The source text of the element `tag` of `text`, from its start tag to its end.
pub fn section(text: &str, tag: &str) -> String {
    let start = text.find(&format!("<{tag}")).unwrap_or_else(|| panic!("no {tag}"));
    let closing = format!("</{tag}>");
    let end = match text[start..].find(&closing) {
        Some(i) => start + i + closing.len(),
        None => start + text[start..].find("/>").expect("unterminated element") + 2,
    };
    text[start..end].to_string()
}

/// A ScalarVariable's attributes, its type element's name and attributes.
type Declared = (BTreeMap<String, String>, String, BTreeMap<String, String>);

/// The FMI 3.0 model description of a model from its FMI 2.0 one `text`:
/// the same variables with FMI 3.0's types, a derivative and the
/// ModelStructure by value reference, the event indicators of the vendor
/// annotation `EventIndicators` as ModelStructure/EventIndicator, both
/// interfaces the FMI 2.0 one declares with its capabilities, and its
/// units, log categories and default experiment as written there. `tool`
/// is the generationTool; `event_mode`: the engine's FMI 3.0 Co-Simulation
/// has Event Mode and returns early from doStep at events (an
/// [`crate::ExchangeEngine`] under `export_fmi3!(E, model_exchange)`).
pub fn fmi3_description(text: &str, tool: &str, event_mode: bool) -> String {
    let mut root = BTreeMap::new();
    let mut model_exchange: Option<BTreeMap<String, String>> = None;
    let mut co_simulation = BTreeMap::new();
    let mut variables: Vec<Declared> = Vec::new();
    let mut current: Option<BTreeMap<String, String>> = None;
    let mut element = "";
    let mut unknowns: Vec<(&'static str, usize, Option<String>)> = Vec::new();
    let mut event_indicators: Vec<String> = Vec::new();
    walk(text, |item| match item {
        Item::Element { name, attrs, .. } => match name {
            "fmiModelDescription" => root = attrs,
            "ModelExchange" => model_exchange = Some(attrs),
            "CoSimulation" => co_simulation = attrs,
            "ScalarVariable" => current = Some(attrs),
            "Real" | "Integer" | "Boolean" => {
                let variable = current.take().expect("a type element outside a ScalarVariable");
                variables.push((variable, name.to_owned(), attrs));
            }
            "Outputs" => element = "Output",
            "Derivatives" => element = "ContinuousStateDerivative",
            "InitialUnknowns" => element = "InitialUnknown",
            "Unknown" => {
                let index = attrs["index"].parse().expect("index");
                unknowns.push((element, index, attrs.get("dependencies").cloned()));
            }
            "EventIndicator" => event_indicators.push(attrs["valueReference"].clone()),
            _ => {}
        },
        Item::End(_) => {}
    });
    let get = |attrs: &BTreeMap<String, String>, key: &str| attrs.get(key).map(|v| xml_escape(v));
    let vr_of = |index: usize| variables[index - 1].0["valueReference"].clone();
    let mut out = String::new();
    let w = &mut out;
    writeln!(w, r#"<?xml version="1.0" encoding="UTF-8"?>"#).unwrap();
    writeln!(w, "<!-- Generated by the build script from the FMI 2.0 model description. Do not edit. -->").unwrap();
    write!(w, r#"<fmiModelDescription fmiVersion="3.0""#).unwrap();
    for (fmi3, fmi2) in [
        ("modelName", "modelName"),
        ("instantiationToken", "guid"),
        ("description", "description"),
        ("version", "version"),
        ("author", "author"),
        ("copyright", "copyright"),
        ("license", "license"),
    ] {
        if let Some(value) = get(&root, fmi2) {
            write!(w, r#" {fmi3}="{value}""#).unwrap();
        }
    }
    writeln!(w, r#" generationTool="{tool}" variableNamingConvention="flat">"#).unwrap();
    let flag = |attrs: &BTreeMap<String, String>, key: &str| get(attrs, key).unwrap_or_else(|| "false".into());
    // The attributes both interfaces share, FMI 3.0's spelling first.
    let common = |w: &mut String, attrs: &BTreeMap<String, String>| {
        let id = get(attrs, "modelIdentifier").expect("modelIdentifier missing");
        write!(w, r#"modelIdentifier="{id}""#).unwrap();
        for (fmi3, fmi2) in [
            ("needsExecutionTool", "needsExecutionTool"),
            ("canBeInstantiatedOnlyOncePerProcess", "canBeInstantiatedOnlyOncePerProcess"),
            ("canGetAndSetFMUState", "canGetAndSetFMUstate"),
            ("canSerializeFMUState", "canSerializeFMUstate"),
            ("providesDirectionalDerivative", "providesDirectionalDerivative"),
        ] {
            write!(w, r#" {fmi3}="{}""#, flag(attrs, fmi2)).unwrap();
        }
    };
    if let Some(me) = &model_exchange {
        write!(w, "  <ModelExchange ").unwrap();
        common(w, me);
        let needs_step = flag(me, "completedIntegratorStepNotNeeded") != "true";
        writeln!(w, r#" needsCompletedIntegratorStep="{needs_step}"/>"#).unwrap();
    }
    write!(w, "  <CoSimulation ").unwrap();
    common(w, &co_simulation);
    writeln!(
        w,
        r#" canHandleVariableCommunicationStepSize="{}" maxOutputDerivativeOrder="{}" hasEventMode="{event_mode}" mightReturnEarlyFromDoStep="{event_mode}" canReturnEarlyAfterIntermediateUpdate="false" providesIntermediateUpdate="false"/>"#,
        flag(&co_simulation, "canHandleVariableCommunicationStepSize"),
        get(&co_simulation, "maxOutputDerivativeOrder").unwrap_or_else(|| "0".into()),
    )
    .unwrap();
    for tag in ["UnitDefinitions", "LogCategories", "DefaultExperiment"] {
        writeln!(w, "  {}", section(text, tag)).unwrap();
    }
    writeln!(w, "  <ModelVariables>").unwrap();
    for (variable, kind, attrs) in &variables {
        let element = match kind.as_str() {
            "Real" => "Float64",
            "Integer" => "Int32",
            _ => "Boolean",
        };
        write!(w, r#"    <{element}"#).unwrap();
        for key in ["name", "valueReference", "description", "causality", "variability", "initial"] {
            if let Some(value) = get(variable, key) {
                write!(w, r#" {key}="{value}""#).unwrap();
            }
        }
        for key in ["unit", "displayUnit", "min", "max", "reinit", "start"] {
            if let Some(value) = get(attrs, key) {
                write!(w, r#" {key}="{value}""#).unwrap();
            }
        }
        if let Some(state) = attrs.get("derivative") {
            write!(w, r#" derivative="{}""#, vr_of(state.parse().expect("derivative is an index"))).unwrap();
        }
        writeln!(w, "/>").unwrap();
    }
    writeln!(w, "  </ModelVariables>").unwrap();
    writeln!(w, "  <ModelStructure>").unwrap();
    for (element, index, dependencies) in &unknowns {
        write!(w, r#"    <{element} valueReference="{}""#, vr_of(*index)).unwrap();
        if let Some(dependencies) = dependencies {
            let vrs: Vec<String> =
                dependencies.split_whitespace().map(|d| vr_of(d.parse().expect("dependencies are indices"))).collect();
            write!(w, r#" dependencies="{}""#, vrs.join(" ")).unwrap();
        }
        writeln!(w, "/>").unwrap();
    }
    for vr in &event_indicators {
        writeln!(w, r#"    <EventIndicator valueReference="{vr}"/>"#).unwrap();
    }
    writeln!(w, "  </ModelStructure>").unwrap();
    writeln!(w, "</fmiModelDescription>").unwrap();
    out
}
