//! Vehicle files (TOML): read, point at the offending line, validate.
//!
//! Keys carry their unit (`mass_kg`, `speed_rpm`); unknown keys are errors, which is also how a
//! wrong unit is caught (`mass_lb` is not a key) — the message then names the key drivelab
//! expects. Validation errors from the models name a field path (`engine.full_load.speed_rpm`);
//! this module finds that key's line in the file so the message can point at it.

use std::path::Path;

use drivelab_sim::VehicleParams;

use crate::embedded;
use crate::error::IoError;

/// Parses and validates vehicle TOML text; `source_name` names it in errors.
pub fn parse_vehicle(text: &str, source_name: &str) -> Result<VehicleParams, IoError> {
    let params: VehicleParams =
        toml::from_str(text).map_err(|e| IoError::content(source_name, describe_toml_error(&e)))?;
    params.validate().map_err(|e| {
        let msg = e.to_string();
        // "table: key must …" (tables) or "table.key = value: expected …" (parameters).
        let field = msg.split([':', ' ', '=']).next().unwrap_or("");
        let key = msg
            .split_once(": ")
            .and_then(|(_, r)| r.split([' ', '[']).next())
            .unwrap_or("");
        let line = find_field_line(text, &format!("{field}.{key}"))
            .or_else(|| find_field_line(text, field));
        match line {
            Some(line) => IoError::content(format!("{source_name}:{line}"), msg),
            None => IoError::content(source_name, msg),
        }
    })?;
    Ok(params)
}

/// Reads a vehicle: a preset name or a path to a TOML file.
pub fn load_vehicle(name_or_path: &str) -> Result<VehicleParams, IoError> {
    if let Some(text) = embedded::preset(name_or_path) {
        return parse_vehicle(text, &format!("preset {name_or_path}"));
    }
    let path = Path::new(name_or_path);
    if !path.exists() {
        let names: Vec<&str> = embedded::PRESETS.iter().map(|p| p.0).collect();
        return Err(IoError::NotFound {
            message: format!(
                "vehicle `{name_or_path}` is neither a preset ({}) nor an existing file",
                names.join(", ")
            ),
        });
    }
    let text = crate::error::read_input_text(path)?;
    parse_vehicle(&text, &path.display().to_string())
}

pub(crate) fn describe_toml_error(e: &toml::de::Error) -> String {
    let mut msg = e.message().to_string();
    // A wrong unit shows up as an unknown key: name the key with drivelab's unit.
    if let Some(rest) = msg.strip_prefix("unknown field `") {
        if let Some((bad, expected)) = rest.split_once('`') {
            let stem = bad.rsplit_once('_').map(|(s, _)| s).unwrap_or(bad);
            let candidates: Vec<&str> = expected
                .split('`')
                .skip(1)
                .step_by(2)
                .filter(|k| k.rsplit_once('_').map(|(s, _)| s) == Some(stem))
                .collect();
            if let Some(k) = candidates.first() {
                msg.push_str(&format!(" — drivelab reads this quantity as `{k}` (the unit is part of the key name; convert the value)"));
            }
        }
    }
    let full = e.to_string();
    // `full` starts with "TOML parse error at line L, column C" and shows the offending line.
    match full.lines().next() {
        Some(first) if first.starts_with("TOML parse error at") => {
            let place = first.trim_start_matches("TOML parse error at ");
            let snippet: Vec<&str> = full.lines().skip(1).take(3).collect();
            format!("{place}: {msg}\n{}", snippet.join("\n"))
        }
        _ => msg,
    }
}

/// The 1-based line of a dotted field path (`engine.full_load.speed_rpm[3]`) in TOML text.
pub fn find_field_line(text: &str, path: &str) -> Option<usize> {
    let path = path.split('[').next()?;
    let (table, key) = match path.rsplit_once('.') {
        Some((t, k)) => (t, k),
        None => ("", path),
    };
    let mut current = String::new();
    for (i, raw) in text.lines().enumerate() {
        let line = raw.split('#').next().unwrap_or("").trim();
        if let Some(h) = line.strip_prefix('[').and_then(|l| l.strip_suffix(']')) {
            current = h.trim().to_string();
            if current == path {
                return Some(i + 1);
            }
            continue;
        }
        if current == table {
            if let Some((k, _)) = line.split_once('=') {
                if k.trim() == key {
                    return Some(i + 1);
                }
            }
        }
    }
    None
}

/// Writes vehicle parameters as TOML text (used for round trips and new vehicle files): one
/// `[table]` per component, curves as inline arrays, maps one row per line. Reading it back
/// gives the same parameters bit for bit (floats are written in their shortest exact form).
/// An imported vehicle's file: the comment block `header` (its lines, `# `-prefixed as given),
/// then one `#   ` line per conversion or choice in `notes`, then the parameters.
pub fn to_toml_with_notes(
    header: &str,
    notes: &[String],
    p: &VehicleParams,
) -> Result<String, IoError> {
    let mut out = header.to_string();
    for n in notes {
        out.push_str("#   ");
        out.push_str(n);
        out.push('\n');
    }
    out.push('\n');
    out.push_str(&to_toml(p)?);
    Ok(out)
}

pub fn to_toml(p: &VehicleParams) -> Result<String, IoError> {
    let value = toml::Table::try_from(p).map_err(|e| IoError::content("vehicle", e.to_string()))?;
    let mut out = String::new();
    emit_table(&value, "", &mut out);
    Ok(out)
}

fn emit_table(t: &toml::Table, path: &str, out: &mut String) {
    for (k, v) in t {
        if !v.is_table() {
            out.push_str(&format!("{} = {}\n", toml_key(k), toml_value(v)));
        }
    }
    for (k, v) in t {
        if let toml::Value::Table(sub) = v {
            let p = if path.is_empty() {
                toml_key(k)
            } else {
                format!("{path}.{}", toml_key(k))
            };
            // A table of tables only (named maps) needs no header of its own.
            if sub.values().any(|v| !v.is_table()) || sub.is_empty() {
                out.push_str(&format!("\n[{p}]\n"));
            }
            emit_table(sub, &p, out);
        }
    }
}

fn toml_key(k: &str) -> String {
    let bare = !k.is_empty()
        && k.chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
    if bare {
        k.to_string()
    } else {
        toml::Value::String(k.to_string()).to_string()
    }
}

fn toml_value(v: &toml::Value) -> String {
    match v {
        toml::Value::Array(rows) if !rows.is_empty() && rows.iter().all(|r| r.is_array()) => {
            let mut s = String::from("[\n");
            for r in rows {
                s.push_str(&format!("  {},\n", r));
            }
            s.push(']');
            s
        }
        _ => v.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig { cases: 200, .. ProptestConfig::default() })]
        /// The preset with a line deleted, duplicated or a character replaced: parsed or
        /// refused with a message, never a panic.
        #[test]
        fn mutated_vehicle_files_never_panic(line in 0usize..200, op in 0u8..3, pos in 0usize..60, ch in proptest::char::any()) {
            let mut lines: Vec<String> = BUS.lines().map(String::from).collect();
            let i = line % lines.len();
            match op {
                0 => { lines.remove(i); }
                1 => { let l = lines[i].clone(); lines.insert(i, l); }
                _ => {
                    let mut cs: Vec<char> = lines[i].chars().collect();
                    if !cs.is_empty() { let p = pos % cs.len(); cs[p] = ch; }
                    lines[i] = cs.into_iter().collect();
                }
            }
            let text = lines.join("\n");
            if let Err(e) = parse_vehicle(&text, "m.toml") {
                prop_assert!(e.to_string().starts_with("m.toml"), "{}", e);
            }
        }
    }

    const BUS: &str = include_str!("../../../data/presets/city-bus.toml");

    #[test]
    fn preset_parses_and_round_trips() {
        let p = parse_vehicle(BUS, "bus").unwrap();
        let again = parse_vehicle(&to_toml(&p).unwrap(), "again").unwrap();
        assert_eq!(p, again);
    }

    #[test]
    fn unknown_field_names_line_and_expected_key() {
        let bad = BUS.replace("mass_kg = 14000.0", "mass_lb = 30865.0");
        let e = parse_vehicle(&bad, "bus.toml").unwrap_err().to_string();
        assert!(
            e.contains("bus.toml")
                && e.contains("line 14")
                && e.contains("mass_lb")
                && e.contains("`mass_kg`"),
            "{e}"
        );
    }

    #[test]
    fn mistyped_value_is_reported() {
        let bad = BUS.replace("mass_kg = 14000.0", "mass_kg = \"heavy\"");
        let e = parse_vehicle(&bad, "bus.toml").unwrap_err().to_string();
        assert!(
            e.contains("line 14") && e.contains("mass_kg") && e.contains("invalid type"),
            "{e}"
        );
    }

    #[test]
    fn non_monotonic_axis_points_at_the_key() {
        let bad = BUS.replace(
            "speed_rpm = [0, 500, 700, 900,",
            "speed_rpm = [0, 500, 900, 700,",
        );
        let e = parse_vehicle(&bad, "bus.toml").unwrap_err().to_string();
        assert!(
            e.contains("engine.friction")
                && e.contains("strictly increasing")
                && e.contains("speed_rpm[3] = 700"),
            "{e}"
        );
        let line = find_field_line(&bad, "engine.friction.speed_rpm").unwrap();
        assert!(e.starts_with(&format!("bus.toml:{line}:")), "{e}");
    }

    #[test]
    fn out_of_range_value_is_reported_with_field() {
        let bad = BUS.replace("efficiency = 0.97                 #", "efficiency = 1.7 #");
        let e = parse_vehicle(&bad, "bus.toml").unwrap_err().to_string();
        assert!(
            e.contains("final_drive.efficiency = 1.7") && e.contains("(0, 1]"),
            "{e}"
        );
    }
}
