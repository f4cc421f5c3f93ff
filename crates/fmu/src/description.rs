//! `modelDescription.xml` (FMI 2.0 or FMI 3.0, co-simulation) from the variables of
//! [`crate::model`], and the FMU's GUID: a name-based UUID (v5) of the vehicle file, the cycle
//! and drivelab's version, so the same export gives the same GUID and any change gives
//! another. FMI 3.0 calls it the instantiation token.
//!
//! The two versions differ in form, not in content: FMI 3.0 names each variable's type as
//! its element (`Float64`, `Int64`, `Boolean`), adds the independent variable `time` (value
//! reference after the last variable) and lists the model structure by value reference
//! instead of by index.
//!
//! Units are declared with their SI base units (`km/h` = m·s⁻¹ × 1/3.6, `rpm` = rad·s⁻¹ ×
//! 2π/60, `degC` = K + 273.15 …) so an importing tool can convert. The XML is written by hand:
//! it is flat and small, and the one thing to get right, escaping, is [`escape`].

use drivelab_core::signal::UnitToken;

use crate::model::{Kind, Ty, Var};

/// FMI unit name and base-unit exponents (kg, m, s, A, K, rad), factor and offset.
fn unit_def(u: UnitToken) -> Option<(&'static str, [i32; 6], f64, f64)> {
    use UnitToken::*;
    let pi = std::f64::consts::PI;
    Some(match u {
        Rad => ("rad", [0, 0, 0, 0, 0, 1], 1.0, 0.0),
        Radps => ("rad/s", [0, 0, -1, 0, 0, 1], 1.0, 0.0),
        Rpm => ("rpm", [0, 0, -1, 0, 0, 1], 2.0 * pi / 60.0, 0.0),
        Nm => ("N.m", [1, 2, -2, 0, 0, 0], 1.0, 0.0),
        N => ("N", [1, 1, -2, 0, 0, 0], 1.0, 0.0),
        M => ("m", [0, 1, 0, 0, 0, 0], 1.0, 0.0),
        Mps => ("m/s", [0, 1, -1, 0, 0, 0], 1.0, 0.0),
        Kmh => ("km/h", [0, 1, -1, 0, 0, 0], 1.0 / 3.6, 0.0),
        Mps2 => ("m/s2", [0, 1, -2, 0, 0, 0], 1.0, 0.0),
        Kg => ("kg", [1, 0, 0, 0, 0, 0], 1.0, 0.0),
        Kgps => ("kg/s", [1, 0, -1, 0, 0, 0], 1.0, 0.0),
        Gps => ("g/s", [1, 0, -1, 0, 0, 0], 1e-3, 0.0),
        W => ("W", [1, 2, -3, 0, 0, 0], 1.0, 0.0),
        KW => ("kW", [1, 2, -3, 0, 0, 0], 1e3, 0.0),
        J => ("J", [1, 2, -2, 0, 0, 0], 1.0, 0.0),
        KWh => ("kWh", [1, 2, -2, 0, 0, 0], 3.6e6, 0.0),
        K => ("K", [0, 0, 0, 0, 1, 0], 1.0, 0.0),
        DegC => ("degC", [0, 0, 0, 0, 1, 0], 1.0, 273.15),
        S => ("s", [0, 0, 1, 0, 0, 0], 1.0, 0.0),
        Pct => ("%", [0, 0, 0, 0, 0, 0], 0.01, 0.0),
        V => ("V", [1, 2, -3, -1, 0, 0], 1.0, 0.0),
        A => ("A", [0, 0, 0, 1, 0, 0], 1.0, 0.0),
        Ah => ("A.h", [0, 0, 1, 1, 0, 0], 3600.0, 0.0),
        Kgm2 => ("kg.m2", [1, 2, 0, 0, 0, 0], 1.0, 0.0),
        One | Bool => return None,
    })
}

/// Escapes text for an XML attribute.
pub fn escape(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&apos;"),
            c if (c as u32) < 0x20 => o.push(' '),
            c => o.push(c),
        }
    }
    o
}

/// The GUID of an export.
pub fn guid(vehicle_toml: &str, cycle_csv: &str) -> String {
    let mut key = Vec::new();
    for part in [env!("CARGO_PKG_VERSION"), vehicle_toml, cycle_csv] {
        key.extend_from_slice(part.as_bytes());
        key.push(0);
    }
    format!(
        "{{{}}}",
        uuid::Uuid::new_v5(&uuid::Uuid::NAMESPACE_OID, &key)
    )
}

/// What the description says about the model beyond its variables.
pub struct About<'a> {
    pub model_name: &'a str,
    pub guid: &'a str,
    pub description: &'a str,
    pub stop_time_s: f64,
}

/// The model identifier: the binary's name inside the FMU.
pub const MODEL_IDENTIFIER: &str = "drivelab_fmu";

/// The FMI version of an export.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FmiVersion {
    V2,
    V3,
}

impl FmiVersion {
    /// From the major version a user gives (`--fmi-version 2|3`).
    pub fn from_major(major: u8) -> Result<Self, String> {
        match major {
            2 => Ok(Self::V2),
            3 => Ok(Self::V3),
            _ => Err(format!(
                "FMI version {major}: expected 2 (FMI 2.0) or 3 (FMI 3.0)"
            )),
        }
    }

    /// `2.0` or `3.0`, as `fmiVersion` writes it.
    pub fn label(self) -> &'static str {
        match self {
            Self::V2 => "2.0",
            Self::V3 => "3.0",
        }
    }
}

/// `modelDescription.xml`.
pub fn model_description(about: &About, vars: &[Var], version: FmiVersion) -> String {
    let v3 = version == FmiVersion::V3;
    let mut x = String::new();
    x.push_str("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    let (token, extra) = match version {
        FmiVersion::V2 => ("guid", " numberOfEventIndicators=\"0\""),
        FmiVersion::V3 => ("instantiationToken", ""),
    };
    x.push_str(&format!(
        "<fmiModelDescription fmiVersion=\"{}\" modelName=\"{}\" {token}=\"{}\" description=\"{}\" \
         generationTool=\"drivelab {}\" variableNamingConvention=\"flat\"{extra}>\n",
        version.label(),
        escape(about.model_name),
        about.guid,
        escape(about.description),
        env!("CARGO_PKG_VERSION")
    ));
    x.push_str(&match version {
        FmiVersion::V2 => format!(
            "  <CoSimulation modelIdentifier=\"{MODEL_IDENTIFIER}\" canHandleVariableCommunicationStepSize=\"true\" \
             canGetAndSetFMUstate=\"true\" canSerializeFMUstate=\"false\" canNotUseMemoryManagementFunctions=\"true\" \
             canBeInstantiatedOnlyOncePerProcess=\"false\" needsExecutionTool=\"false\"/>\n"
        ),
        FmiVersion::V3 => format!(
            "  <CoSimulation modelIdentifier=\"{MODEL_IDENTIFIER}\" canHandleVariableCommunicationStepSize=\"true\" \
             canGetAndSetFMUState=\"true\" canSerializeFMUState=\"false\" canBeInstantiatedOnlyOncePerProcess=\"false\" \
             needsExecutionTool=\"false\" hasEventMode=\"false\" providesIntermediateUpdate=\"false\" \
             mightReturnEarlyFromDoStep=\"false\"/>\n"
        ),
    });
    let mut units: Vec<UnitToken> = Vec::new();
    for v in vars {
        if let Some(u) = v.unit {
            if unit_def(u).is_some() && !units.contains(&u) {
                units.push(u);
            }
        }
    }
    if v3 && !units.contains(&UnitToken::S) {
        units.push(UnitToken::S);
    }
    x.push_str("  <UnitDefinitions>\n");
    for u in &units {
        let (name, e, factor, offset) = unit_def(*u).expect("filtered");
        let mut base = String::new();
        for (k, label) in ["kg", "m", "s", "A", "K", "rad"].iter().enumerate() {
            if e[k] != 0 {
                base.push_str(&format!(" {label}=\"{}\"", e[k]));
            }
        }
        if factor != 1.0 {
            base.push_str(&format!(" factor=\"{factor:?}\""));
        }
        if offset != 0.0 {
            base.push_str(&format!(" offset=\"{offset:?}\""));
        }
        x.push_str(&format!(
            "    <Unit name=\"{}\"><BaseUnit{base}/></Unit>\n",
            escape(name)
        ));
    }
    x.push_str("  </UnitDefinitions>\n");
    x.push_str(&format!(
        "  <DefaultExperiment startTime=\"0.0\" stopTime=\"{:?}\" stepSize=\"0.01\"/>\n",
        about.stop_time_s
    ));
    x.push_str("  <ModelVariables>\n");
    if v3 {
        x.push_str(&format!(
            "    <Float64 name=\"time\" valueReference=\"{}\" causality=\"independent\" variability=\"continuous\" unit=\"s\" description=\"model time from the start of the cycle\"/>\n",
            vars.len()
        ));
    }
    let mut outputs = Vec::new();
    for (vr, v) in vars.iter().enumerate() {
        let (causality, variability, initial) = match v.kind {
            Kind::Output(_) => ("output", "continuous", None),
            Kind::Input(_) => ("input", "continuous", None),
            Kind::InputOn(_) => ("input", "discrete", None),
            Kind::Parameter(_) | Kind::Step => ("parameter", "fixed", Some("exact")),
        };
        if matches!(v.kind, Kind::Output(_)) {
            // FMI 2.0 lists the model structure by 1-based index, FMI 3.0 by value reference.
            outputs.push(if v3 { vr } else { vr + 1 });
        }
        let initial = initial
            .map(|i| format!(" initial=\"{i}\""))
            .unwrap_or_default();
        let start = v
            .start
            .as_ref()
            .map(|s| format!(" start=\"{}\"", escape(s)))
            .unwrap_or_default();
        let unit = match v.ty {
            Ty::Real => v
                .unit
                .and_then(unit_def)
                .map(|(n, ..)| format!(" unit=\"{}\"", escape(n)))
                .unwrap_or_default(),
            _ => String::new(),
        };
        let common = format!(
            "name=\"{}\" valueReference=\"{vr}\" causality=\"{causality}\" variability=\"{variability}\"{initial} description=\"{}\"",
            escape(&v.name),
            escape(&v.description)
        );
        if v3 {
            let elem = match v.ty {
                Ty::Real => "Float64",
                Ty::Integer => "Int64",
                Ty::Boolean => "Boolean",
            };
            x.push_str(&format!("    <{elem} {common}{unit}{start}/>\n"));
        } else {
            let elem = match v.ty {
                Ty::Real => "Real",
                Ty::Integer => "Integer",
                Ty::Boolean => "Boolean",
            };
            x.push_str(&format!(
                "    <ScalarVariable {common}>\n      <{elem}{unit}{start}/>\n    </ScalarVariable>\n"
            ));
        }
    }
    x.push_str("  </ModelVariables>\n  <ModelStructure>\n");
    if v3 {
        for tag in ["Output", "InitialUnknown"] {
            for i in &outputs {
                x.push_str(&format!("    <{tag} valueReference=\"{i}\"/>\n"));
            }
        }
    } else {
        for tag in ["Outputs", "InitialUnknowns"] {
            x.push_str(&format!("    <{tag}>\n"));
            for i in &outputs {
                x.push_str(&format!("      <Unknown index=\"{i}\"/>\n"));
            }
            x.push_str(&format!("    </{tag}>\n"));
        }
    }
    x.push_str("  </ModelStructure>\n</fmiModelDescription>\n");
    x
}
