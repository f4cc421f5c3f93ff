//! Physical plausibility of a vehicle file: values a component's own range check lets through
//! but no vehicle can have.
//!
//! Each component validates its own section (positive masses, monotonic axes, efficiencies in
//! (0, 1]); what a section cannot see alone, or a magnitude that is a typing slip, is refused
//! here, before anything runs, naming the field (`drivelab check` reports the same):
//! * **magnitude**: every number of the file is finite (TOML's `nan` and `inf` are refused) and
//!   0 or within `10⁻⁹ … 10⁹` of its unit (the file's
//!   units are SI or engineering units: kg, m², N·m, rpm, W, s, %). `cda_m2 = 1e300` or an
//!   inertia of `1e-300` would otherwise run and produce infinities or a solver with no step;
//! * **full load**: the engine's full-load curve must reach a positive torque somewhere;
//! * **idle**: the idle speeds (engine and ECU) must lie below the highest speed of the
//!   full-load curve — the engine must be able to run at idle;
//! * **pedal map**: pedal positions within 0–100 %;
//! * **gear ratios**: 1st gear first, so the ratios of a stepped or clutch-per-gear automatic
//!   gearbox strictly decrease (an ascending list is almost always a reversed one).

use crate::vehicle::VehicleParams;
use drivelab_core::CoreError;

/// Smallest non-zero magnitude of any number in a vehicle file.
pub const MIN_MAGNITUDE: f64 = 1e-9;
/// Largest magnitude of any number in a vehicle file.
pub const MAX_MAGNITUDE: f64 = 1e9;

/// Refuses what no vehicle can have (module doc).
pub fn check(p: &VehicleParams) -> Result<(), CoreError> {
    // As TOML, not JSON: JSON has no NaN (it would turn into null and slip through).
    let v = toml::Value::try_from(p)
        .map_err(|e| CoreError::param("vehicle", e, "a vehicle that serialises"))?;
    magnitudes(&v, &mut String::new())?;
    let fl = &p.engine.full_load;
    if !fl.torque_nm.iter().any(|&t| t > 0.0) {
        return Err(CoreError::param(
            "engine.full_load.torque_nm",
            "no positive value",
            "a full-load curve with a positive torque (the engine must be able to deliver torque)",
        ));
    }
    let max_rpm = fl
        .speed_rpm
        .iter()
        .copied()
        .fold(f64::NEG_INFINITY, f64::max);
    for (field, idle) in [
        ("engine.idle_speed_rpm", p.engine.idle_speed_rpm),
        ("ecu.idle_speed_rpm", p.ecu.idle_speed_rpm),
    ] {
        if idle >= max_rpm {
            return Err(CoreError::param(
                field,
                idle,
                format!(
                    "an idle speed below the full-load curve's highest speed \
                     (engine.full_load.speed_rpm ends at {max_rpm} rpm)"
                ),
            ));
        }
    }
    for (i, &x) in p.ecu.pedal_map.pedal_pct.iter().enumerate() {
        if !(0.0..=100.0).contains(&x) {
            return Err(CoreError::param(
                format!("ecu.pedal_map.pedal_pct[{i}]"),
                x,
                "a pedal position within 0–100 %",
            ));
        }
    }
    let ratio_lists = [
        ("gearbox.ratios", p.gearbox.as_ref().map(|g| &g.ratios)),
        (
            "automatic_gearbox.ratios",
            p.automatic_gearbox.as_ref().map(|g| &g.ratios),
        ),
    ];
    for (field, ratios) in ratio_lists {
        if let Some(r) = ratios {
            if let Some(i) = (1..r.len()).find(|&i| r[i] >= r[i - 1]) {
                return Err(CoreError::param(
                    format!("{field}[{i}]"),
                    r[i],
                    format!(
                        "gear ratios from 1st gear up, each below the one before ({field}[{}] = {}); \
                         a list in ascending order is probably reversed",
                        i - 1,
                        r[i - 1]
                    ),
                ));
            }
        }
    }
    Ok(())
}

fn magnitudes(v: &toml::Value, path: &mut String) -> Result<(), CoreError> {
    match v {
        toml::Value::Float(x) => check_number(*x, path)?,
        toml::Value::Integer(i) => check_number(*i as f64, path)?,
        toml::Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                let len = path.len();
                path.push_str(&format!("[{i}]"));
                magnitudes(x, path)?;
                path.truncate(len);
            }
        }
        toml::Value::Table(m) => {
            for (k, x) in m {
                let len = path.len();
                if !path.is_empty() {
                    path.push('.');
                }
                path.push_str(k);
                magnitudes(x, path)?;
                path.truncate(len);
            }
        }
        _ => {}
    }
    Ok(())
}

fn check_number(x: f64, path: &str) -> Result<(), CoreError> {
    let a = x.abs();
    if x.is_nan() || (a != 0.0 && !(MIN_MAGNITUDE..=MAX_MAGNITUDE).contains(&a)) {
        return Err(CoreError::param(
            path,
            format!("{x:e}"),
            format!(
                "a finite number, 0 or of magnitude {MIN_MAGNITUDE:e} … {MAX_MAGNITUDE:e} \
                 (in the unit the key names): no vehicle has this value"
            ),
        ));
    }
    Ok(())
}
