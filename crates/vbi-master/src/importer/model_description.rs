//! Reading an FMI 2.0 `modelDescription.xml` (roxmltree): identity, Co-Simulation capabilities,
//! scalar variables and the default experiment. Unknown attributes and vendor annotations are ignored.

use std::collections::HashMap;

use vbi_core::{Error, Result};

/// Causality of a scalar variable.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Causality {
    Parameter,
    CalculatedParameter,
    Input,
    Output,
    Local,
    Independent,
}

/// Variability of a scalar variable.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Variability {
    Constant,
    Fixed,
    Tunable,
    Discrete,
    Continuous,
}

/// Base type of a scalar variable with its start value, if any.
#[derive(Clone, Debug, PartialEq)]
pub enum VarType {
    Real(Option<f64>),
    Integer(Option<i32>),
    Boolean(Option<bool>),
    String(Option<String>),
    Enumeration(Option<i32>),
}

impl VarType {
    pub fn name(&self) -> &'static str {
        match self {
            VarType::Real(_) => "Real",
            VarType::Integer(_) => "Integer",
            VarType::Boolean(_) => "Boolean",
            VarType::String(_) => "String",
            VarType::Enumeration(_) => "Enumeration",
        }
    }
}

/// One `ScalarVariable`.
#[derive(Clone, Debug, PartialEq)]
pub struct ScalarVariable {
    pub name: String,
    pub value_reference: u32,
    pub causality: Causality,
    pub variability: Variability,
    pub ty: VarType,
    pub description: Option<String>,
}

/// `<CoSimulation>` element.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct CoSimulation {
    pub model_identifier: String,
    pub can_handle_variable_communication_step_size: bool,
    pub can_interpolate_inputs: bool,
    pub max_output_derivative_order: u32,
    pub can_get_and_set_fmu_state: bool,
    pub can_serialize_fmu_state: bool,
    pub provides_directional_derivative: bool,
}

/// `<DefaultExperiment>` (all optional).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct DefaultExperiment {
    pub start_time: Option<f64>,
    pub stop_time: Option<f64>,
    pub tolerance: Option<f64>,
    pub step_size: Option<f64>,
}

/// What the importer needs from a model description.
#[derive(Clone, Debug, PartialEq)]
pub struct ModelDescription {
    pub fmi_version: String,
    pub model_name: String,
    pub guid: String,
    pub co_simulation: CoSimulation,
    pub default_experiment: DefaultExperiment,
    pub variables: Vec<ScalarVariable>,
    /// `ModelStructure/Outputs`: for each output's value reference, the value references it
    /// depends on (`None`: no `dependencies` attribute, i.e. it may depend on everything).
    pub output_dependencies: HashMap<u32, Option<Vec<u32>>>,
    by_name: HashMap<String, usize>,
}

fn bool_attr(node: roxmltree::Node, name: &str) -> Result<bool> {
    match node.attribute(name) {
        None => Ok(false),
        Some("true") | Some("1") => Ok(true),
        Some("false") | Some("0") => Ok(false),
        Some(other) => Err(Error::Fmi(format!(
            "modelDescription.xml: attribute {name}=\"{other}\" is not a boolean"
        ))),
    }
}

fn num_attr<T: std::str::FromStr>(
    node: roxmltree::Node,
    name: &str,
    what: &str,
) -> Result<Option<T>> {
    match node.attribute(name) {
        None => Ok(None),
        Some(s) => s.trim().parse::<T>().map(Some).map_err(|_| {
            Error::Fmi(format!(
                "modelDescription.xml: {what}: attribute {name}=\"{s}\" is not a valid number"
            ))
        }),
    }
}

impl ModelDescription {
    /// Parses the XML text of a model description.
    pub fn parse(xml: &str) -> Result<Self> {
        let doc = roxmltree::Document::parse(xml)
            .map_err(|e| Error::Fmi(format!("modelDescription.xml is malformed XML: {e}")))?;
        let root = doc.root_element();
        if root.tag_name().name() != "fmiModelDescription" {
            return Err(Error::Fmi(format!(
                "modelDescription.xml: root element is <{}>, expected <fmiModelDescription>",
                root.tag_name().name()
            )));
        }
        let fmi_version = root.attribute("fmiVersion").unwrap_or("").to_string();
        if !fmi_version.starts_with("2.") {
            return Err(Error::Fmi(format!(
                "modelDescription.xml: fmiVersion=\"{fmi_version}\"; only FMI 2.0 is supported"
            )));
        }
        let guid = root
            .attribute("guid")
            .ok_or_else(|| Error::Fmi("modelDescription.xml: missing attribute guid".into()))?
            .to_string();
        let model_name = root.attribute("modelName").unwrap_or("").to_string();
        let child = |name: &str| root.children().find(|n| n.has_tag_name(name));
        let cs = child("CoSimulation").ok_or_else(|| {
            Error::Fmi(
                "modelDescription.xml: no <CoSimulation> element (not a Co-Simulation FMU)".into(),
            )
        })?;
        let co_simulation = parse_co_simulation(cs)?;
        let default_experiment = match child("DefaultExperiment") {
            None => DefaultExperiment::default(),
            Some(d) => DefaultExperiment {
                start_time: num_attr(d, "startTime", "DefaultExperiment")?,
                stop_time: num_attr(d, "stopTime", "DefaultExperiment")?,
                tolerance: num_attr(d, "tolerance", "DefaultExperiment")?,
                step_size: num_attr(d, "stepSize", "DefaultExperiment")?,
            },
        };
        let mut variables = Vec::new();
        if let Some(mv) = child("ModelVariables") {
            for sv in mv.children().filter(|n| n.has_tag_name("ScalarVariable")) {
                variables.push(parse_variable(sv)?);
            }
        }
        let structure = child("ModelStructure");
        let outputs = structure.and_then(|m| m.children().find(|n| n.has_tag_name("Outputs")));
        let output_dependencies = match outputs {
            Some(outs) => parse_output_dependencies(outs, &variables)?,
            None => HashMap::new(),
        };
        let mut by_name = HashMap::with_capacity(variables.len());
        for (i, v) in variables.iter().enumerate() {
            if by_name.insert(v.name.clone(), i).is_some() {
                return Err(Error::Fmi(format!(
                    "modelDescription.xml: variable name `{}` appears twice",
                    v.name
                )));
            }
        }
        Ok(ModelDescription {
            fmi_version,
            model_name,
            guid,
            co_simulation,
            default_experiment,
            variables,
            output_dependencies,
            by_name,
        })
    }

    /// The variable called `name`.
    pub fn variable(&self, name: &str) -> Option<&ScalarVariable> {
        self.by_name.get(name).map(|&i| &self.variables[i])
    }
}

/// The `<CoSimulation>` element: the model identifier (a plain file name) and the capabilities.
fn parse_co_simulation(cs: roxmltree::Node) -> Result<CoSimulation> {
    let model_identifier = cs
        .attribute("modelIdentifier")
        .filter(|s| !s.is_empty())
        .ok_or_else(|| {
            Error::Fmi("modelDescription.xml: <CoSimulation> has no modelIdentifier".into())
        })?
        .to_string();
    if model_identifier.contains(['/', '\\']) || model_identifier.contains("..") {
        return Err(Error::Fmi(format!(
            "modelDescription.xml: modelIdentifier \"{model_identifier}\" is not a valid file name"
        )));
    }
    Ok(CoSimulation {
        model_identifier,
        can_handle_variable_communication_step_size: bool_attr(
            cs,
            "canHandleVariableCommunicationStepSize",
        )?,
        can_interpolate_inputs: bool_attr(cs, "canInterpolateInputs")?,
        max_output_derivative_order: num_attr(cs, "maxOutputDerivativeOrder", "CoSimulation")?
            .unwrap_or(0),
        can_get_and_set_fmu_state: bool_attr(cs, "canGetAndSetFMUstate")?,
        can_serialize_fmu_state: bool_attr(cs, "canSerializeFMUstate")?,
        provides_directional_derivative: bool_attr(cs, "providesDirectionalDerivative")?,
    })
}

/// The `<Outputs>` of `<ModelStructure>`: each output's value reference and the value references
/// it depends on (None: the attribute is absent, i.e. every input).
fn parse_output_dependencies(
    outs: roxmltree::Node,
    variables: &[ScalarVariable],
) -> Result<HashMap<u32, Option<Vec<u32>>>> {
    let mut output_dependencies = HashMap::new();
    let vr_of = |idx: &str| -> Result<u32> {
        idx.parse::<usize>()
            .ok()
            .and_then(|i| i.checked_sub(1))
            .and_then(|i| variables.get(i))
            .map(|v| v.value_reference)
            .ok_or_else(|| {
                Error::Fmi(format!(
                    "modelDescription.xml: ModelStructure refers to variable index {idx}, \
                     which does not exist"
                ))
            })
    };
    for u in outs.children().filter(|n| n.has_tag_name("Unknown")) {
        let vr = vr_of(u.attribute("index").unwrap_or(""))?;
        let deps = match u.attribute("dependencies") {
            None => None,
            Some(d) => Some(
                d.split_whitespace()
                    .map(vr_of)
                    .collect::<Result<Vec<_>>>()?,
            ),
        };
        output_dependencies.insert(vr, deps);
    }
    Ok(output_dependencies)
}

fn parse_variable(sv: roxmltree::Node) -> Result<ScalarVariable> {
    let name = sv
        .attribute("name")
        .ok_or_else(|| Error::Fmi("modelDescription.xml: ScalarVariable without name".into()))?
        .to_string();
    let what = format!("variable `{name}`");
    let value_reference = num_attr::<u32>(sv, "valueReference", &what)?.ok_or_else(|| {
        Error::Fmi(format!(
            "modelDescription.xml: {what} has no valueReference"
        ))
    })?;
    let causality = match sv.attribute("causality").unwrap_or("local") {
        "parameter" => Causality::Parameter,
        "calculatedParameter" => Causality::CalculatedParameter,
        "input" => Causality::Input,
        "output" => Causality::Output,
        "local" => Causality::Local,
        "independent" => Causality::Independent,
        other => {
            return Err(Error::Fmi(format!(
                "modelDescription.xml: {what}: unknown causality \"{other}\""
            )))
        }
    };
    let variability = match sv.attribute("variability").unwrap_or("continuous") {
        "constant" => Variability::Constant,
        "fixed" => Variability::Fixed,
        "tunable" => Variability::Tunable,
        "discrete" => Variability::Discrete,
        "continuous" => Variability::Continuous,
        other => {
            return Err(Error::Fmi(format!(
                "modelDescription.xml: {what}: unknown variability \"{other}\""
            )))
        }
    };
    let tnode = sv
        .children()
        .find(|n| n.is_element() && !n.has_tag_name("Annotations"))
        .ok_or_else(|| Error::Fmi(format!("modelDescription.xml: {what} has no type element")))?;
    let ty = match tnode.tag_name().name() {
        "Real" => VarType::Real(num_attr(tnode, "start", &what)?),
        "Integer" => VarType::Integer(num_attr(tnode, "start", &what)?),
        "Enumeration" => VarType::Enumeration(num_attr(tnode, "start", &what)?),
        "Boolean" => VarType::Boolean(match tnode.attribute("start") {
            None => None,
            Some(_) => Some(bool_attr(tnode, "start")?),
        }),
        "String" => VarType::String(tnode.attribute("start").map(str::to_string)),
        other => {
            return Err(Error::Fmi(format!(
                "modelDescription.xml: {what}: unknown type element <{other}>"
            )))
        }
    };
    Ok(ScalarVariable {
        name,
        value_reference,
        causality,
        variability,
        ty,
        description: sv.attribute("description").map(str::to_string),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const XML: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="X" guid="{abc}" vendorThing="42"
    variableNamingConvention="structured">
  <CoSimulation modelIdentifier="X" canInterpolateInputs="true" maxOutputDerivativeOrder="2"
      canGetAndSetFMUstate="true" someVendorFlag="yes">
    <SourceFiles><File name="x.c"/></SourceFiles>
  </CoSimulation>
  <VendorAnnotations><Tool name="t"><anything deep="1"/></Tool></VendorAnnotations>
  <DefaultExperiment startTime="0" stopTime="2.5" stepSize="1e-3"/>
  <ModelVariables>
    <ScalarVariable name="k" valueReference="1" causality="parameter" variability="fixed">
      <Real start="2.5" unit="N/m"/>
      <Annotations><Tool name="t"/></Annotations>
    </ScalarVariable>
    <ScalarVariable name="n" valueReference="2" causality="parameter" variability="fixed"><Integer start="3"/></ScalarVariable>
    <ScalarVariable name="contact.w" valueReference="3" causality="input"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="y" valueReference="4" causality="output" initial="calculated"><Real/></ScalarVariable>
    <ScalarVariable name="b" valueReference="5"><Boolean start="true"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure><Outputs><Unknown index="4"/></Outputs></ModelStructure>
</fmiModelDescription>"#;

    #[test]
    fn parses_capabilities_variables_and_ignores_vendor_content() {
        let md = ModelDescription::parse(XML).unwrap();
        assert_eq!(md.guid, "{abc}");
        assert_eq!(md.co_simulation.model_identifier, "X");
        assert!(md.co_simulation.can_interpolate_inputs);
        assert_eq!(md.co_simulation.max_output_derivative_order, 2);
        assert!(md.co_simulation.can_get_and_set_fmu_state);
        assert!(!md.co_simulation.can_serialize_fmu_state);
        assert_eq!(md.default_experiment.stop_time, Some(2.5));
        assert_eq!(md.variables.len(), 5);
        let k = md.variable("k").unwrap();
        assert_eq!(k.value_reference, 1);
        assert_eq!(k.causality, Causality::Parameter);
        assert_eq!(k.variability, Variability::Fixed);
        assert_eq!(k.ty, VarType::Real(Some(2.5)));
        assert_eq!(md.variable("n").unwrap().ty, VarType::Integer(Some(3)));
        let w = md.variable("contact.w").unwrap();
        assert_eq!(
            (w.causality, w.variability),
            (Causality::Input, Variability::Continuous)
        );
        assert_eq!(md.variable("b").unwrap().causality, Causality::Local);
        assert!(md.variable("nope").is_none());
        assert_eq!(md.output_dependencies.get(&4), Some(&None));
    }

    #[test]
    fn reads_output_dependencies_as_value_references() {
        let xml = XML.replace(
            r#"<Unknown index="4"/>"#,
            r#"<Unknown index="4" dependencies="3 1"/>"#,
        );
        let md = ModelDescription::parse(&xml).unwrap();
        assert_eq!(md.output_dependencies.get(&4), Some(&Some(vec![3, 1])));
        let bad = XML.replace(r#"<Unknown index="4"/>"#, r#"<Unknown index="9"/>"#);
        let e = ModelDescription::parse(&bad).unwrap_err().to_string();
        assert!(e.contains("index 9"), "{e}");
    }

    #[test]
    fn refuses_malformed_and_non_cs_descriptions() {
        let e = ModelDescription::parse("<fmiModelDescription").unwrap_err();
        assert!(e.to_string().contains("malformed XML"), "{e}");
        let e = ModelDescription::parse(r#"<fmiModelDescription fmiVersion="2.0" guid="g"/>"#)
            .unwrap_err();
        assert!(e.to_string().contains("CoSimulation"), "{e}");
        let e = ModelDescription::parse(r#"<fmiModelDescription fmiVersion="3.0" guid="g"/>"#)
            .unwrap_err();
        assert!(e.to_string().contains("FMI 2.0"), "{e}");
        let bad = XML.replace("valueReference=\"4\"", "valueReference=\"x\"");
        let e = ModelDescription::parse(&bad).unwrap_err();
        assert!(e.to_string().contains("variable `y`"), "{e}");
    }
}
