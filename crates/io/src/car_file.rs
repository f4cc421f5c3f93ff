//! Car and motorcycle files (TOML) for the handling models: read, validate, point at the
//! offending line.
//!
//! As vehicle files: keys carry their unit, unknown keys are errors naming the expected key,
//! and a validation error's field path (`chassis.cg_to_front_axle_m`, `tyre.lateral_a[7]`) is
//! looked up in the text so the message names the line.

use std::path::Path;

use drivelab_handling::bike::{Bike, BikeParams};
use drivelab_handling::car::{Car, CarParams};

use crate::error::IoError;
use crate::vehicle_file::{describe_toml_error, find_field_line};

/// Parses and validates car TOML text; `source_name` names it in errors.
pub fn parse_car(text: &str, source_name: &str) -> Result<(CarParams, Car), IoError> {
    let p: CarParams =
        toml::from_str(text).map_err(|e| IoError::content(source_name, describe_toml_error(&e)))?;
    let car = p.build().map_err(|e| located(text, source_name, e))?;
    Ok((p, car))
}

fn located(text: &str, source_name: &str, e: drivelab_core::CoreError) -> IoError {
    let msg = e.to_string();
    let field = msg.split([' ', '=']).next().unwrap_or("");
    match find_field_line(text, field) {
        Some(line) => IoError::content(format!("{source_name}:{line}"), msg),
        None => IoError::content(source_name, msg),
    }
}

/// Parses and validates motorcycle TOML text; `source_name` names it in errors.
pub fn parse_bike(text: &str, source_name: &str) -> Result<(BikeParams, Bike), IoError> {
    let p: BikeParams =
        toml::from_str(text).map_err(|e| IoError::content(source_name, describe_toml_error(&e)))?;
    let bike = p.build().map_err(|e| located(text, source_name, e))?;
    Ok((p, bike))
}

/// A preset's text by name, or a file's: `kind` names it in messages ("car", "motorcycle").
fn preset_or_file<T>(
    name_or_path: &str,
    kind: &str,
    presets: &[(&str, &str, &'static str)],
    parse: fn(&str, &str) -> Result<T, IoError>,
) -> Result<T, IoError> {
    if let Some(p) = presets.iter().find(|p| p.0 == name_or_path) {
        return parse(p.2, &format!("{kind} preset {name_or_path}"));
    }
    let path = Path::new(name_or_path);
    if !path.exists() {
        let names: Vec<&str> = presets.iter().map(|p| p.0).collect();
        return Err(IoError::NotFound {
            message: format!(
                "{kind} `{name_or_path}` is neither a {kind} preset ({}) nor an existing file",
                names.join(", ")
            ),
        });
    }
    let text = crate::error::read_input_text(path)?;
    parse(&text, &path.display().to_string())
}

/// Reads a motorcycle: a preset name or a path to a TOML file.
pub fn load_bike(name_or_path: &str) -> Result<(BikeParams, Bike), IoError> {
    preset_or_file(
        name_or_path,
        "motorcycle",
        &drivelab_handling::BIKE_PRESETS,
        parse_bike,
    )
}

/// Reads a car: a preset name or a path to a TOML file.
pub fn load_car(name_or_path: &str) -> Result<(CarParams, Car), IoError> {
    preset_or_file(name_or_path, "car", &drivelab_handling::PRESETS, parse_car)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn preset() -> &'static str {
        drivelab_handling::preset("compact-car").unwrap()
    }

    #[test]
    fn presets_load() {
        for (name, _, _) in drivelab_handling::PRESETS {
            load_car(name).unwrap();
        }
    }

    #[test]
    fn a_cg_outside_the_wheelbase_names_file_line_and_field() {
        let text = preset().replace("cg_to_front_axle_m = 1.115", "cg_to_front_axle_m = 2.9");
        let e = parse_car(&text, "my_car.toml").unwrap_err().to_string();
        let line = text
            .lines()
            .position(|l| l.starts_with("cg_to_front_axle_m"))
            .unwrap()
            + 1;
        assert!(
            e.starts_with(&format!(
                "my_car.toml:{line}: chassis.cg_to_front_axle_m = 2.9"
            )),
            "{e}"
        );
        assert!(e.contains("between the axles"), "{e}");
    }

    #[test]
    fn negative_stiffness_and_broken_tyre_curves_name_their_line() {
        let text = preset().replace(
            "spring_rear_n_per_m = 23700.0",
            "spring_rear_n_per_m = -23700.0",
        );
        let e = parse_car(&text, "c.toml").unwrap_err().to_string();
        assert!(
            e.contains("suspension.spring_rear_n_per_m = -23700") && e.starts_with("c.toml:"),
            "{e}"
        );
        let text = preset().replace("0.0, -0.354, 0.707]", "0.0, -0.354, 1.9]");
        let e = parse_car(&text, "c.toml").unwrap_err().to_string();
        let line = text
            .lines()
            .position(|l| l.starts_with("lateral_a"))
            .unwrap()
            + 1;
        assert!(
            e.starts_with(&format!("c.toml:{line}: tyre.lateral_a")) && e.contains("E < 1"),
            "{e}"
        );
    }

    #[test]
    fn motorcycle_files_name_their_line() {
        load_bike("sport-bike").unwrap();
        let text = drivelab_handling::bike_preset("sport-bike")
            .unwrap()
            .replace("cg_to_rear_axle_m = 0.70", "cg_to_rear_axle_m = 1.9");
        let e = parse_bike(&text, "bike.toml").unwrap_err().to_string();
        let line = text
            .lines()
            .position(|l| l.starts_with("cg_to_rear_axle_m"))
            .unwrap()
            + 1;
        assert!(
            e.starts_with(&format!("bike.toml:{line}: frame.cg_to_rear_axle_m = 1.9")),
            "{e}"
        );
    }

    #[test]
    fn unknown_keys_and_wrong_units_are_refused() {
        let text = preset().replace("mass_kg = 1644.0", "mass_lb = 3624.0");
        let e = parse_car(&text, "c.toml").unwrap_err().to_string();
        assert!(e.contains("mass_lb") && e.contains("mass_kg"), "{e}");
        assert!(load_car("no-such-car")
            .unwrap_err()
            .to_string()
            .contains("compact-car"));
    }
}
