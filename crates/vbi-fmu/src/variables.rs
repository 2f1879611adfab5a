//! The variable table of an FMU model: one row per variable, the single source of the XML, the
//! documentation and the get/set checks.

use vbi_core::{check_finite, check_non_negative, check_positive, Error, Result};

/// FMI 2.0 base type of a variable.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VarType {
    Real,
    Integer,
}

/// FMI 2.0 causality.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Causality {
    Parameter,
    Input,
    Output,
    Local,
}

/// FMI 2.0 variability.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Variability {
    Fixed,
    Tunable,
    Discrete,
    Continuous,
}

/// FMI 2.0 `initial` attribute.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Initial {
    Exact,
    Calculated,
    /// Inputs carry no `initial` attribute.
    None,
}

impl Causality {
    pub fn xml(self) -> &'static str {
        match self {
            Causality::Parameter => "parameter",
            Causality::Input => "input",
            Causality::Output => "output",
            Causality::Local => "local",
        }
    }
}

impl Variability {
    pub fn xml(self) -> &'static str {
        match self {
            Variability::Fixed => "fixed",
            Variability::Tunable => "tunable",
            Variability::Discrete => "discrete",
            Variability::Continuous => "continuous",
        }
    }
}

impl Initial {
    pub fn xml(self) -> Option<&'static str> {
        match self {
            Initial::Exact => Some("exact"),
            Initial::Calculated => Some("calculated"),
            Initial::None => None,
        }
    }
}

/// The rule a parameter value must satisfy (checked when it is set; errors name the variable).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Check {
    /// Any finite value.
    Finite,
    /// Finite and > 0.
    Positive,
    /// Finite and ≥ 0.
    NonNegative,
    /// 0 ≤ v < 1 (a damping ratio).
    Ratio,
    /// Within the row's `min` and `max` (Integer parameters).
    Bounds,
}

impl Check {
    /// Checks `v` for the variable `var` (by this rule and the row's bounds).
    pub fn check(self, var: &Variable, v: f64) -> Result<()> {
        let name = var.name;
        match self {
            Check::Finite => check_finite(name, v),
            Check::Positive => check_positive(name, v),
            Check::NonNegative => check_non_negative(name, v),
            Check::Ratio => {
                check_non_negative(name, v)?;
                if v >= 1.0 {
                    return Err(Error::param(
                        name,
                        format!("must be below 1 (a damping ratio; 0.01 is 1 %), got {v}"),
                    ));
                }
                Ok(())
            }
            Check::Bounds => {
                let (lo, hi) = (var.min.unwrap_or(f64::MIN), var.max.unwrap_or(f64::MAX));
                if (lo..=hi).contains(&v) {
                    return Ok(());
                }
                Err(Error::param(
                    name,
                    format!("must be in {lo}..={hi}, got {v}"),
                ))
            }
        }
    }
}

/// One variable of a model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Variable {
    /// Structured name, e.g. `contact.F`.
    pub name: &'static str,
    /// Value reference (unique over all types of one model).
    pub vr: u32,
    pub ty: VarType,
    pub causality: Causality,
    pub variability: Variability,
    pub initial: Initial,
    /// Unit name (declared in `UnitDefinitions`), empty for none.
    pub unit: &'static str,
    /// Start value (parameters and inputs); `None` for calculated outputs.
    pub start: Option<f64>,
    /// Lower bound (`min` attribute), if any.
    pub min: Option<f64>,
    /// Upper bound (`max` attribute), if any.
    pub max: Option<f64>,
    pub description: &'static str,
    /// For outputs: the names of the inputs it depends on directly (ModelStructure `dependencies`).
    pub depends_on: &'static [&'static str],
    /// For parameters: the rule a value must satisfy.
    pub check: Check,
}

impl Variable {
    /// A fixed Real parameter with start value.
    pub const fn param(
        name: &'static str,
        vr: u32,
        unit: &'static str,
        start: f64,
        description: &'static str,
    ) -> Self {
        Variable {
            name,
            vr,
            ty: VarType::Real,
            causality: Causality::Parameter,
            variability: Variability::Fixed,
            initial: Initial::Exact,
            unit,
            start: Some(start),
            min: None,
            max: None,
            description,
            depends_on: &[],
            check: Check::Finite,
        }
    }

    /// A continuous Real input with start value.
    pub const fn input(
        name: &'static str,
        vr: u32,
        unit: &'static str,
        start: f64,
        description: &'static str,
    ) -> Self {
        Variable {
            name,
            vr,
            ty: VarType::Real,
            causality: Causality::Input,
            variability: Variability::Continuous,
            initial: Initial::None,
            unit,
            start: Some(start),
            min: None,
            max: None,
            description,
            depends_on: &[],
            check: Check::Finite,
        }
    }

    /// A continuous Real output (initial = calculated) and the inputs it depends on.
    pub const fn output(
        name: &'static str,
        vr: u32,
        unit: &'static str,
        description: &'static str,
        depends_on: &'static [&'static str],
    ) -> Self {
        Variable {
            name,
            vr,
            ty: VarType::Real,
            causality: Causality::Output,
            variability: Variability::Continuous,
            initial: Initial::Calculated,
            unit,
            start: None,
            min: None,
            max: None,
            description,
            depends_on,
            check: Check::Finite,
        }
    }

    /// A discrete Integer output (initial = calculated), changing only at steps.
    pub const fn int_output(name: &'static str, vr: u32, description: &'static str) -> Self {
        Variable {
            name,
            vr,
            ty: VarType::Integer,
            causality: Causality::Output,
            variability: Variability::Discrete,
            initial: Initial::Calculated,
            unit: "",
            start: None,
            min: None,
            max: None,
            description,
            depends_on: &[],
            check: Check::Bounds,
        }
    }

    /// Sets the bounds (builder style, for `const` tables).
    pub const fn bounds(mut self, min: Option<f64>, max: Option<f64>) -> Self {
        self.min = min;
        self.max = max;
        self
    }

    /// Makes it an Integer variable (checked against its bounds).
    pub const fn integer(mut self) -> Self {
        self.ty = VarType::Integer;
        self.check = Check::Bounds;
        self
    }

    /// Sets the rule of a parameter's values (builder style).
    pub const fn checked(mut self, check: Check) -> Self {
        self.check = check;
        self
    }
}

/// O(1) look-up of a table's variables by value reference (value references are small integers):
/// a dense array indexed by the value reference.
#[derive(Clone, Debug)]
pub struct VrIndex(Vec<Option<&'static Variable>>);

impl VrIndex {
    pub fn new(t: Table) -> Self {
        let len = t
            .vars()
            .iter()
            .map(|v| v.vr as usize + 1)
            .max()
            .unwrap_or(0);
        let mut idx = vec![None; len];
        for v in t.vars() {
            idx[v.vr as usize] = Some(v);
        }
        VrIndex(idx)
    }
    pub fn get(&self, vr: u32) -> Option<&'static Variable> {
        self.0.get(vr as usize).copied().flatten()
    }
}

/// The variables of one model with look-ups.
#[derive(Clone, Copy, Debug)]
pub struct Table(pub &'static [Variable]);

impl Table {
    pub fn vars(&self) -> &'static [Variable] {
        self.0
    }
    pub fn by_vr(&self, vr: u32) -> Option<&'static Variable> {
        self.0.iter().find(|v| v.vr == vr)
    }
    pub fn by_name(&self, name: &str) -> Option<&'static Variable> {
        self.0.iter().find(|v| v.name == name)
    }
    /// The value reference of `name`; panics on a typo (tables are static, tests cover them).
    pub fn vr(&self, name: &str) -> u32 {
        match self.by_name(name) {
            Some(v) => v.vr,
            None => panic!("no variable {name}"),
        }
    }
    /// 1-based index of a variable in the ModelVariables list (as the XML's ModelStructure uses).
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.0.iter().position(|v| v.name == name).map(|i| i + 1)
    }
}
