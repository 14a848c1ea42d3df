//! What a model description says of each variable, as the table a model's
//! build script generates from its XML (see [`crate::build`]), and the
//! rules that follow from it: which getter and setter a variable answers,
//! and in which phase it can be set.

use crate::Phase;

/// FMI base type of a variable.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    Real,
    Integer,
    Boolean,
}

impl Kind {
    pub fn name(self) -> &'static str {
        match self {
            Kind::Real => "Real",
            Kind::Integer => "Integer",
            Kind::Boolean => "Boolean",
        }
    }
}

/// FMI causality.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Causality {
    Parameter,
    CalculatedParameter,
    Input,
    Output,
    Local,
    Independent,
}

/// FMI variability.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Variability {
    Constant,
    Fixed,
    Tunable,
    Discrete,
    Continuous,
}

/// One variable of a model description.
#[derive(Clone, Copy, Debug)]
pub struct Variable {
    pub name: &'static str,
    pub vr: u32,
    pub kind: Kind,
    pub causality: Causality,
    pub variability: Variability,
    pub unit: &'static str,
}

/// The variable of `vr` in a table whose value references are its indices
/// (the build script checks that they are).
pub fn lookup(table: &'static [Variable], vr: u32) -> Option<&'static Variable> {
    table.get(vr as usize)
}

impl Variable {
    /// Why this variable cannot be set in `phase`, if it cannot (FMI 2.0
    /// §2.2.7, Co-Simulation): fixed parameters before initialization ends,
    /// tunable ones and inputs also between steps, nothing else ever.
    pub fn refuses_set(&self, phase: Phase) -> Option<&'static str> {
        let before = matches!(phase, Phase::Instantiated | Phase::InitializationMode);
        match (self.causality, self.variability) {
            (Causality::Parameter, Variability::Fixed) if !before => {
                Some("a fixed parameter is set before initialization ends")
            }
            (Causality::Parameter, Variability::Fixed | Variability::Tunable) | (Causality::Input, _) => None,
            _ => Some("only parameters and inputs can be set"),
        }
    }
}
