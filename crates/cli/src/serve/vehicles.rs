//! Vehicles for the UI: the presets and the workspace's `vehicles/*.toml`, each as a form of
//! its file's fields, with the maps a calibration engineer looks at; edits validated by the
//! vehicle-file reader itself and saved as a new vehicle file.
//!
//! # Form fields
//! Every number and flag of the file outside an array, by its dotted path (`chassis.mass_kg`),
//! with the unit its key carries (`_kg` → kg) and, as help, the comment the file has on that
//! line (the presets say where each value comes from). Every array of numbers too (gear
//! ratios, the full-load and friction curves, the fuel map's rows: kind `array`, its value a
//! JSON array, nested for a map), edited as a table of cells. There is no second list of ranges: a
//! value is checked by [`drivelab_io::vehicle_file::parse_vehicle`], the reader `drivelab run`
//! uses, and its message is shown next to the field it names.
//!
//! # Names
//! A vehicle name is 1–64 characters of letters, digits, `-`, `_` and `.`, not starting with a
//! dot: it is a file name inside the workspace, never a path.

use std::path::{Path, PathBuf};

use drivelab_core::signal::UnitToken;
use drivelab_io::{embedded, results, vehicle_file};
use serde::Serialize;
use serde_json::{json, Value};

/// A vehicle the UI can offer.
#[derive(Debug, Clone, Serialize)]
pub struct Entry {
    pub name: String,
    /// `preset` or `workspace`.
    pub source: &'static str,
    pub description: String,
}

/// One form field.
#[derive(Debug, Clone, Serialize)]
pub struct Field {
    pub path: String,
    /// `number`, `integer`, `boolean` or `array` (of numbers, or of arrays of numbers).
    pub kind: &'static str,
    pub value: Value,
    pub unit: String,
    pub help: String,
}

/// A refused request, for the API to turn into a 4xx.
#[derive(Debug, Clone, PartialEq)]
pub enum Refusal {
    BadName(String),
    NotFound(String),
    Exists(String),
    /// (field or "", message)
    Invalid(Vec<(String, String)>),
    Io(String),
}

/// Checks a vehicle name (a file name in the workspace, never a path).
pub fn check_name(name: &str) -> Result<(), Refusal> {
    let ok = !name.is_empty()
        && name.len() <= 64
        && !name.starts_with('.')
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'))
        && !name.contains("..");
    if ok {
        Ok(())
    } else {
        Err(Refusal::BadName(format!(
            "vehicle name \"{name}\": expected 1–64 letters, digits, '-', '_' or '.', not a path"
        )))
    }
}

fn user_file(workspace: &Path, name: &str) -> PathBuf {
    workspace.join("vehicles").join(format!("{name}.toml"))
}

/// The presets, then the workspace's vehicles.
pub fn list(workspace: &Path) -> Vec<Entry> {
    let mut v: Vec<Entry> = embedded::PRESETS
        .iter()
        .map(|(n, d, _)| Entry {
            name: n.to_string(),
            source: "preset",
            description: d.to_string(),
        })
        .collect();
    let mut users: Vec<Entry> = std::fs::read_dir(workspace.join("vehicles"))
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| {
            let p = e.path();
            let name = p.file_stem()?.to_str()?.to_string();
            (p.extension()? == "toml" && check_name(&name).is_ok()).then(|| Entry {
                description: format!("vehicles/{name}.toml"),
                name,
                source: "workspace",
            })
        })
        .collect();
    users.sort_by(|a, b| a.name.cmp(&b.name));
    v.extend(users);
    v
}

/// A vehicle's file text and what a run passes as `--vehicle` (a preset name or the file).
pub fn resolve(workspace: &Path, name: &str) -> Result<(String, String), Refusal> {
    check_name(name)?;
    if let Some(t) = embedded::preset(name) {
        return Ok((t.to_string(), name.to_string()));
    }
    let f = user_file(workspace, name);
    match std::fs::read_to_string(&f) {
        Ok(t) => Ok((t, f.display().to_string())),
        Err(_) => Err(Refusal::NotFound(format!(
            "vehicle \"{name}\": neither a preset nor vehicles/{name}.toml in the workspace"
        ))),
    }
}

/// The comment at the end of each `key = value` line, by dotted path.
fn comments(text: &str) -> Vec<(String, String)> {
    let mut table = String::new();
    let mut out = Vec::new();
    for line in text.lines() {
        let l = line.trim();
        if let Some(h) = l.strip_prefix('[') {
            table = h.split(']').next().unwrap_or("").trim().to_string();
            continue;
        }
        let Some((key, rest)) = l.split_once('=') else {
            continue;
        };
        if let Some((_, c)) = rest.split_once('#') {
            let path = if table.is_empty() {
                key.trim().to_string()
            } else {
                format!("{table}.{}", key.trim())
            };
            out.push((path, c.trim().to_string()));
        }
    }
    out
}

/// Unit words of vehicle-file keys beyond the signal unit tokens (`fuel_g_per_h`,
/// `density_kg_per_l`, `torque_ramp_nm_per_s` …).
const KEY_UNITS: &[(&str, &str)] = &[
    ("nm", "N·m"),
    ("n", "N"),
    ("kg", "kg"),
    ("g", "g"),
    ("l", "l"),
    ("m", "m"),
    ("m2", "m²"),
    ("m3", "m³"),
    ("s", "s"),
    ("h", "h"),
    ("mj", "MJ"),
    ("j", "J"),
    ("w", "W"),
    ("kw", "kW"),
    ("rpm", "rpm"),
    ("mps", "m/s"),
    ("mps2", "m/s²"),
    ("kmh", "km/h"),
    ("pct", "%"),
    ("v", "V"),
    ("a", "A"),
    ("ah", "A·h"),
    ("ohm", "Ω"),
    ("k", "K"),
    ("hz", "Hz"),
    ("kgm2", "kg·m²"),
    ("rad", "rad"),
    ("radps", "rad/s"),
];

fn key_unit(word: &str) -> Option<&'static str> {
    KEY_UNITS.iter().find(|(w, _)| *w == word).map(|(_, u)| *u)
}

/// The unit a key carries: `mass_kg` → kg, `torque_ramp_nm_per_s` → N·m/s,
/// `kp_per_mps` → 1/(m/s), `idle_ki_nm_per_rpm_s` → N·m/(rpm·s).
fn unit_of(key: &str) -> String {
    if let Some((num, den)) = key.split_once("_per_") {
        let num = num.rsplit('_').next().and_then(key_unit).unwrap_or("1");
        let den: Option<Vec<&str>> = den.split('_').map(key_unit).collect();
        return match den {
            Some(d) if d.len() == 1 && !d[0].contains('/') => format!("{num}/{}", d[0]),
            Some(d) => format!("{num}/({})", d.join("·")),
            None => String::new(),
        };
    }
    // The signal unit tokens first (`_rpm` → 1/min, as the bus names it), then the
    // vehicle file's own lower-case words (`_nm`, `_w`, `_k`, `_hz`, `cda_m2`).
    key.rsplit_once('_')
        .and_then(|(_, u)| {
            UnitToken::parse(u)
                .map(|t| t.symbol())
                .or_else(|| key_unit(u))
        })
        .map(str::to_string)
        .unwrap_or_default()
}

fn fields_of(t: &toml::Table, path: &str, notes: &[(String, String)], out: &mut Vec<Field>) {
    for (k, v) in t {
        let p = if path.is_empty() {
            k.clone()
        } else {
            format!("{path}.{k}")
        };
        let help = || {
            notes
                .iter()
                .find(|(n, _)| *n == p)
                .map(|(_, c)| c.clone())
                .unwrap_or_default()
        };
        let (kind, value) = match v {
            toml::Value::Float(x) => ("number", json!(x)),
            toml::Value::Integer(i) => ("integer", json!(i)),
            toml::Value::Boolean(b) => ("boolean", json!(b)),
            toml::Value::Table(sub) => {
                fields_of(sub, &p, notes, out);
                continue;
            }
            toml::Value::Array(a) if numeric(a) => ("array", json!(v)),
            _ => continue,
        };
        out.push(Field {
            unit: unit_of(k),
            help: help(),
            path: p,
            kind,
            value,
        });
    }
}

/// An array of numbers, or of arrays of numbers (a map's rows).
fn numeric(a: &[toml::Value]) -> bool {
    !a.is_empty()
        && a.iter().all(|x| match x {
            toml::Value::Float(_) | toml::Value::Integer(_) => true,
            toml::Value::Array(row) => row
                .iter()
                .all(|y| matches!(y, toml::Value::Float(_) | toml::Value::Integer(_))),
            _ => false,
        })
}

/// A JSON array as the TOML array it replaces: numbers as floats (integers where the file
/// had integers), rows as rows; None where it is not an array of numbers (of the same depth).
fn array_like(was: &[toml::Value], new: &Value) -> Option<toml::Value> {
    let items = new.as_array()?;
    let ints = was.iter().all(|x| matches!(x, toml::Value::Integer(_)));
    let nested = was.iter().any(|x| x.is_array());
    let out = items
        .iter()
        .map(|x| match (x, nested) {
            (Value::Number(n), false) if ints => n.as_i64().map(toml::Value::Integer),
            (Value::Number(n), false) => n.as_f64().map(toml::Value::Float),
            (Value::Array(_), true) => {
                let row = was.iter().find_map(|w| w.as_array())?;
                array_like(row, x)
            }
            _ => None,
        })
        .collect::<Option<Vec<_>>>()?;
    (!out.is_empty()).then_some(toml::Value::Array(out))
}

fn table_of(text: &str, source: &str) -> Result<toml::Table, Refusal> {
    let params = vehicle_file::parse_vehicle(text, source)
        .map_err(|e| Refusal::Invalid(vec![(String::new(), e.to_string())]))?;
    toml::Table::try_from(&params).map_err(|e| Refusal::Io(e.to_string()))
}

/// The form and the maps of a vehicle.
pub fn describe(workspace: &Path, name: &str) -> Result<Value, Refusal> {
    let (text, _) = resolve(workspace, name)?;
    let table = table_of(&text, name)?;
    let mut fields = Vec::new();
    fields_of(&table, "", &comments(&text), &mut fields);
    let source = if embedded::preset(name).is_some() {
        "preset"
    } else {
        "workspace"
    };
    Ok(json!({
        "name": name,
        "source": source,
        "fields": fields,
        "maps": maps(&table),
    }))
}

/// The maps the pages draw: full load, friction, fuel map, shift speeds, idle, ratios.
pub fn maps(table: &toml::Table) -> Value {
    let get = |p: &[&str]| {
        let mut v = table.get(p[0])?;
        for k in &p[1..] {
            v = v.get(k)?;
        }
        serde_json::to_value(v).ok()
    };
    json!({
        "full_load": get(&["engine", "full_load"]),
        "friction": get(&["engine", "friction"]),
        "fuel_map": get(&["engine", "fuel_map"]),
        "upshift_rpm": get(&["tcu", "upshift_rpm"]),
        "downshift_rpm": get(&["tcu", "downshift_rpm"]),
        "idle_rpm": get(&["engine", "idle_speed_rpm"]),
        "gear_ratios": get(&["gearbox", "ratios"]),
    })
}

/// The maps of the vehicle a run drove (its folder's `vehicle.toml`).
pub fn maps_of_file(path: &Path) -> Option<Value> {
    let text = std::fs::read_to_string(path).ok()?;
    let table = table_of(&text, &path.display().to_string()).ok()?;
    Some(maps(&table))
}

fn table_at<'a>(t: &'a toml::Table, keys: &[&str]) -> Option<&'a toml::Table> {
    match keys.split_first() {
        None => Some(t),
        Some((k, rest)) => table_at(t.get(*k)?.as_table()?, rest),
    }
}

fn table_at_mut<'a>(t: &'a mut toml::Table, keys: &[&str]) -> Option<&'a mut toml::Table> {
    match keys.split_first() {
        None => Some(t),
        Some((k, rest)) => table_at_mut(t.get_mut(*k)?.as_table_mut()?, rest),
    }
}

/// Applies `changes` (dotted path → JSON value) to a vehicle; returns the new file text, or
/// every refused field with the reader's message.
pub fn apply(
    workspace: &Path,
    name: &str,
    changes: &serde_json::Map<String, Value>,
    new_name: Option<&str>,
) -> Result<String, Refusal> {
    let (text, _) = resolve(workspace, name)?;
    let mut table = table_of(&text, name)?;
    let mut errors = Vec::new();
    for (path, value) in changes {
        let keys: Vec<&str> = path.split('.').collect();
        let (parents, last) = keys.split_at(keys.len() - 1);
        let last = last[0];
        let current = table_at(&table, parents).and_then(|t| t.get(last)).cloned();
        let current = current.as_ref();
        let new = match (current, value) {
            (Some(toml::Value::Float(_)), Value::Number(n)) => n.as_f64().map(toml::Value::Float),
            (Some(toml::Value::Integer(_)), Value::Number(n)) => {
                n.as_i64().map(toml::Value::Integer)
            }
            (Some(toml::Value::Boolean(_)), Value::Bool(b)) => Some(toml::Value::Boolean(*b)),
            (Some(toml::Value::Array(a)), v) if numeric(a) => array_like(a, v),
            (None, _) => {
                errors.push((
                    path.clone(),
                    format!("{path}: not a field of vehicle {name}"),
                ));
                continue;
            }
            _ => None,
        };
        match new {
            Some(n) => {
                if let Some(t) = table_at_mut(&mut table, parents) {
                    t.insert(last.to_string(), n);
                }
            }
            None => errors.push((
                path.clone(),
                format!(
                    "{path} = {value}: expected {}",
                    match current {
                        Some(toml::Value::Integer(_)) => "a whole number",
                        Some(toml::Value::Boolean(_)) => "true or false",
                        Some(toml::Value::Array(a)) if a.iter().any(|x| x.is_array()) => {
                            "rows of numbers"
                        }
                        Some(toml::Value::Array(_)) => "an array of numbers",
                        _ => "a number",
                    }
                ),
            )),
        }
    }
    if let Some(n) = new_name {
        table.insert("name".into(), toml::Value::String(n.to_string()));
    }
    if !errors.is_empty() {
        return Err(Refusal::Invalid(errors));
    }
    let edited = toml::to_string(&table).map_err(|e| Refusal::Io(e.to_string()))?;
    let params = vehicle_file::parse_vehicle(&edited, "vehicle").map_err(|e| {
        let msg = e.to_string();
        let mut paths: Vec<&String> = changes.keys().collect();
        paths.sort_by_key(|p| std::cmp::Reverse(p.len()));
        // The field the message names: its whole path, or its table and its key (a curve's
        // reader says "engine.full_load: speed_rpm must …").
        let names = |p: &str| {
            msg.contains(p)
                || p.rsplit_once('.')
                    .is_some_and(|(table, key)| msg.contains(&format!("{table}: {key}")))
        };
        let field = paths
            .into_iter()
            .find(|p| names(p))
            .cloned()
            .unwrap_or_default();
        let msg = msg.trim_start_matches("vehicle: ").to_string();
        Refusal::Invalid(vec![(field, msg)])
    })?;
    vehicle_file::to_toml(&params).map_err(|e| Refusal::Io(e.to_string()))
}

/// Saves an edited vehicle as `vehicles/<new_name>.toml` (refusing to overwrite a preset or
/// an existing file).
pub fn save(
    workspace: &Path,
    base: &str,
    new_name: &str,
    changes: &serde_json::Map<String, Value>,
) -> Result<PathBuf, Refusal> {
    check_name(new_name)?;
    let f = user_file(workspace, new_name);
    if embedded::preset(new_name).is_some() || f.exists() {
        return Err(Refusal::Exists(format!(
            "vehicle \"{new_name}\" exists already; choose another name"
        )));
    }
    let text = apply(workspace, base, changes, Some(new_name))?;
    let body = format!(
        "# {new_name}: saved from the drivelab UI, based on {base} ({} change{}).\n{text}",
        changes.len(),
        if changes.len() == 1 { "" } else { "s" }
    );
    results::write_atomic(&f, |w| w.write_all(body.as_bytes()))
        .map_err(|e| Refusal::Io(e.to_string()))?;
    Ok(f)
}

#[cfg(test)]
mod tests {
    #[test]
    fn keys_say_their_units() {
        for (key, unit) in [
            ("mass_kg", "kg"),
            ("torque_ramp_nm_per_s", "N·m/s"),
            ("kp_per_mps", "1/(m/s)"),
            ("ki_per_m", "1/m"),
            ("idle_ki_nm_per_rpm_s", "N·m/(rpm·s)"),
            ("density_kg_per_l", "kg/l"),
            ("idle_speed_rpm", "1/min"),
            ("rolling_coeff", ""),
            ("max_torque_nm", "N·m"),
            ("power_w", "W"),
            ("initial_temp_k", "K"),
            ("rate_hz", "Hz"),
            ("cda_m2", "m²"),
            ("inertia_kgm2", "kg·m²"),
            ("capacity_ah", "A·h"),
        ] {
            assert_eq!(super::unit_of(key), unit, "{key}");
        }
    }

    /// Every number of every preset whose key ends in a unit word shows a unit; the keys
    /// left blank are the dimensionless ones (ratios, gains, factors, coefficients).
    #[test]
    fn every_preset_field_with_a_unit_word_shows_it() {
        let dimensionless = [
            "factor",
            "gear",
            "gain",
            "coeff",
            "efficiency",
            "ratio",
            "series",
            "parallel",
            "share",
            "load",
            "equivalence",
            "ring2",
            "ring3",
        ];
        for entry in super::list(std::path::Path::new("/nonexistent")) {
            let v = super::describe(std::path::Path::new("/nonexistent"), &entry.name).unwrap();
            for f in v["fields"].as_array().unwrap() {
                let path = f["path"].as_str().unwrap();
                let last = path.rsplit('.').next().unwrap();
                let word = last.rsplit('_').next().unwrap();
                if f["kind"] == "number" && last.contains('_') && !dimensionless.contains(&word) {
                    assert_ne!(f["unit"], "", "{}: {path} has no unit", entry.name);
                }
            }
        }
    }

    /// A curve is edited as an array: the new torques go into the file, a curve the reader
    /// refuses (speeds not increasing) is refused with its message and field, and a value
    /// that is no array of numbers is named.
    #[test]
    fn curves_and_maps_are_edited_as_arrays() {
        let ws = std::path::Path::new("/nonexistent");
        let v = super::describe(ws, "city-bus").unwrap();
        let field = |p: &str| {
            v["fields"]
                .as_array()
                .unwrap()
                .iter()
                .find(|f| f["path"] == p)
                .cloned()
                .unwrap_or_else(|| panic!("no field {p}"))
        };
        let torque = field("engine.full_load.torque_nm");
        assert_eq!(torque["kind"], "array");
        assert_eq!(torque["unit"], "N·m");
        assert_eq!(field("gearbox.ratios")["value"][0], 3.4);
        assert!(
            field("engine.fuel_map.fuel_g_per_h")["value"][0].is_array(),
            "map rows"
        );
        let mut t: Vec<f64> = torque["value"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        for x in t.iter_mut() {
            *x = x.min(1100.0);
        }
        let mut changes = serde_json::Map::new();
        changes.insert("engine.full_load.torque_nm".into(), serde_json::json!(t));
        let text = super::apply(ws, "city-bus", &changes, None).unwrap();
        let p = drivelab_io::vehicle_file::parse_vehicle(&text, "edited").unwrap();
        let peak = p
            .engine
            .full_load
            .torque_nm
            .iter()
            .copied()
            .fold(0.0, f64::max);
        assert_eq!(peak, 1100.0);
        let mut speeds: Vec<f64> = field("engine.full_load.speed_rpm")["value"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        speeds.swap(3, 4);
        let mut bad = serde_json::Map::new();
        bad.insert(
            "engine.full_load.speed_rpm".into(),
            serde_json::json!(speeds),
        );
        match super::apply(ws, "city-bus", &bad, None) {
            Err(super::Refusal::Invalid(e)) => {
                assert_eq!(e[0].0, "engine.full_load.speed_rpm", "{e:?}")
            }
            other => panic!("{other:?}"),
        }
        let mut junk = serde_json::Map::new();
        junk.insert("gearbox.ratios".into(), serde_json::json!(["a"]));
        match super::apply(ws, "city-bus", &junk, None) {
            Err(super::Refusal::Invalid(e)) => {
                assert!(e[0].1.contains("an array of numbers"), "{e:?}")
            }
            other => panic!("{other:?}"),
        }
    }
}
