//! The FMU's variables, derived the same way at export (for `modelDescription.xml`) and at run
//! time (in the FMU's binary) from the vehicle file and its signal registry, so their value
//! references agree by construction.
//!
//! * **Outputs** (Real): every signal of the vehicle's bus, named as in the registry, unit from
//!   the name's unit token (`Vehicle_Speed_kmh` → `km/h`).
//! * **Inputs**: for each command a controller writes (`*Cmd_*`, `Driver_*`) and the road grade,
//!   a Real `override.<signal>` and a Boolean `override.<signal>.on`. While `.on` is false the
//!   vehicle's own driver and controllers drive; while it is true the value holds the signal,
//!   through the bus's one override mechanism (as `drivelab run --override` does).
//! * **Parameters** (fixed, set before initialisation): every number and flag of the vehicle
//!   file that is not inside an array — `chassis.mass_kg`, `engine.idle_speed_rpm` … — and the
//!   model step `fmu.step_s`. Curves and maps (arrays) stay as the file gives them.
//!
//! Value references are the variables' positions, one numbering across all types.

use drivelab_core::signal::{Registry, SignalId, UnitToken};

/// An FMI base type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ty {
    Real,
    Integer,
    Boolean,
}

/// What a variable is.
#[derive(Debug, Clone, PartialEq)]
pub enum Kind {
    Output(SignalId),
    /// The override value of a signal.
    Input(SignalId),
    /// Whether the override is on.
    InputOn(SignalId),
    /// A vehicle-file number or flag, by its path of keys.
    Parameter(Vec<String>),
    /// The model step, s.
    Step,
}

/// One variable of the model description.
#[derive(Debug, Clone, PartialEq)]
pub struct Var {
    pub name: String,
    pub ty: Ty,
    pub kind: Kind,
    pub unit: Option<UnitToken>,
    pub description: String,
    /// Start value as written in the XML (parameters and inputs).
    pub start: Option<String>,
}

/// The default model step, s.
pub const DEFAULT_STEP_S: f64 = 1e-3;

/// Whether a signal is offered as an override input.
pub fn is_input(name: &str) -> bool {
    name.contains("Cmd_") || name.starts_with("Driver_") || name == "Road_Grade_pct"
}

/// The unit of a vehicle-file key, from its suffix: a signal token (`_kgm2`, `_rpm`, `_s`) or
/// its lower-case spelling in keys (`_nm`, `_k`, `_w`, `_kwh`, `_v`, `_ah`). A compound unit
/// (`stiffness_nm_per_rad`, `kp_per_mps`) has no token: such a key gets no unit rather than
/// the unit of its last word.
fn unit_of_key(key: &str) -> Option<UnitToken> {
    if key.contains("_per_") {
        return None;
    }
    let (_, u) = key.rsplit_once('_')?;
    // No two tokens differ only in case, so the lower-case spelling names one.
    UnitToken::parse(u).or_else(|| {
        UnitToken::ALL
            .iter()
            .find(|(t, ..)| t.eq_ignore_ascii_case(u))
            .map(|(_, t, _)| *t)
    })
}

fn parameters(t: &toml::Table, path: &mut Vec<String>, out: &mut Vec<Var>) {
    for (k, v) in t {
        path.push(k.clone());
        let name = path.join(".");
        let (ty, start) = match v {
            toml::Value::Float(x) => (Some(Ty::Real), format!("{x:?}")),
            toml::Value::Integer(i) => (Some(Ty::Integer), i.to_string()),
            toml::Value::Boolean(b) => (Some(Ty::Boolean), b.to_string()),
            _ => (None, String::new()),
        };
        if let Some(ty) = ty {
            out.push(Var {
                name: name.clone(),
                ty,
                kind: Kind::Parameter(path.clone()),
                unit: if ty == Ty::Real { unit_of_key(k) } else { None },
                description: format!("vehicle file: {name}"),
                start: Some(start),
            });
        } else if let toml::Value::Table(sub) = v {
            parameters(sub, path, out);
        }
        path.pop();
    }
}

/// The variables of a vehicle: its file as a TOML table and its signal registry.
pub fn variables(vehicle: &toml::Table, registry: &Registry) -> Vec<Var> {
    let mut vars = Vec::new();
    for (i, s) in registry.specs().iter().enumerate() {
        vars.push(Var {
            name: s.name.clone(),
            ty: Ty::Real,
            kind: Kind::Output(SignalId(i as u16)),
            unit: Some(s.unit),
            description: format!("{} (written by {})", s.doc, s.writer),
            start: None,
        });
    }
    for (i, s) in registry.specs().iter().enumerate() {
        if !is_input(&s.name) {
            continue;
        }
        let id = SignalId(i as u16);
        vars.push(Var {
            name: format!("override.{}", s.name),
            ty: Ty::Real,
            kind: Kind::Input(id),
            unit: Some(s.unit),
            description: format!("value {} is held at while override.{}.on", s.name, s.name),
            start: Some("0.0".into()),
        });
        vars.push(Var {
            name: format!("override.{}.on", s.name),
            ty: Ty::Boolean,
            kind: Kind::InputOn(id),
            unit: None,
            description: format!(
                "hold {} at override.{} (false: the vehicle's own {} writes it)",
                s.name, s.name, s.writer
            ),
            start: Some("false".into()),
        });
    }
    vars.push(Var {
        name: "fmu.step_s".into(),
        ty: Ty::Real,
        kind: Kind::Step,
        unit: Some(UnitToken::S),
        description: "internal fixed model step; each communication step is sub-stepped".into(),
        start: Some(format!("{DEFAULT_STEP_S:?}")),
    });
    parameters(vehicle, &mut Vec::new(), &mut vars);
    vars
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parameter_units_follow_the_key_suffix() {
        let cases = [
            ("max_torque_nm", Some(UnitToken::Nm)),
            ("nominal_temp_k", Some(UnitToken::K)),
            ("power_w", Some(UnitToken::W)),
            ("cell_voltage_v", Some(UnitToken::V)),
            ("cell_capacity_ah", Some(UnitToken::Ah)),
            ("self_discharge_a", Some(UnitToken::A)),
            ("inertia_kgm2", Some(UnitToken::Kgm2)),
            ("idle_speed_rpm", Some(UnitToken::Rpm)),
            ("time_constant_s", Some(UnitToken::S)),
            ("mass_kg", Some(UnitToken::Kg)),
            // Compound units have no token: no unit, not the last word's.
            ("stiffness_nm_per_rad", None),
            ("kp_per_mps", None),
            ("rolling_speed_coeff_s_per_m", None),
            ("charge_power_w_per_pct", None),
            ("cda_m2", None),
            ("ratio", None),
        ];
        for (key, want) in cases {
            assert_eq!(unit_of_key(key), want, "{key}");
        }
        // What the lower-case reading relies on.
        for (i, (a, ..)) in UnitToken::ALL.iter().enumerate() {
            for (b, ..) in &UnitToken::ALL[i + 1..] {
                assert!(
                    !a.eq_ignore_ascii_case(b),
                    "{a} and {b} differ only in case"
                );
            }
        }
    }
}
