//! Settings from the command line: `--set PATH=VALUE` changes any value of a vehicle by its
//! dotted path in the vehicle file, without copying and editing the file.
//!
//! # Paths and operations
//! * `chassis.cda_m2=4.95` — a value by its keys, as the vehicle file nests them;
//! * `gearbox.ratios[0]=6.7` — an array element by its index (from 0);
//! * `engine.full_load.torque_nm[*]*=1.1` — every element of an array (`[*]`), scaled (`*=`)
//!   or offset (`+=`; a negative offset is `+=-50`).
//!
//! The value is read as a TOML value (`5.04`, `true`, `"text"`, `[1, 2]`); text that is no
//! TOML value is taken as a string (`name=bus-light`). An integer set where the vehicle has a
//! number with a fraction becomes that number (`cda_m2=5`).
//!
//! # One reader
//! The vehicle (a preset, a vehicle file or an imported VECTO job) is written out as its TOML
//! tree, every default filled in; the settings change that tree; the result is read back by
//! the same typed reader and the same validation as a vehicle file, so a set value gets the
//! message a value in the file would get. A path that names nothing is refused with what is
//! there and the closest key.
//!
//! # What changed
//! [`changes`] compares two vehicles leaf by leaf (an array as one value) and lists every path
//! whose value differs, with the base and the new value: a run's `summary.json` keeps them as
//! `settings`, so variants of one vehicle can be told apart afterwards.

use drivelab_sim::VehicleParams;
use serde::Serialize;

use crate::error::IoError;

/// One step of a path.
#[derive(Debug, Clone, PartialEq)]
enum Seg {
    Key(String),
    Index(usize),
    All,
}

/// What a setting does to the value at its path.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Op {
    Assign,
    Scale,
    Add,
}

/// A parsed `--set` argument.
#[derive(Debug, Clone, PartialEq)]
pub struct Setting {
    /// As given (for messages and the run's record).
    pub text: String,
    path: Vec<Seg>,
    op: Op,
    value: toml::Value,
}

/// A value that differs from the base vehicle.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Change {
    /// Dotted path (`chassis.cda_m2`).
    pub path: String,
    pub base: serde_json::Value,
    pub value: serde_json::Value,
}

fn bad(text: &str, why: impl std::fmt::Display) -> IoError {
    IoError::content(format!("--set {text}"), why.to_string())
}

/// Parses `PATH=VALUE`, `PATH*=FACTOR` or `PATH+=OFFSET`.
pub fn parse_setting(text: &str) -> Result<Setting, IoError> {
    let Some((lhs, rhs)) = text.split_once('=') else {
        return Err(bad(
            text,
            "expected PATH=VALUE (e.g. chassis.cda_m2=4.95), PATH*=FACTOR or PATH+=OFFSET",
        ));
    };
    let (lhs, op) = if let Some(l) = lhs.strip_suffix('*') {
        (l, Op::Scale)
    } else if let Some(l) = lhs.strip_suffix('+') {
        (l, Op::Add)
    } else {
        (lhs, Op::Assign)
    };
    let path = parse_path(lhs.trim()).map_err(|e| bad(text, e))?;
    let rhs = rhs.trim();
    let value = match toml::from_str::<toml::Table>(&format!("v = {rhs}")) {
        Ok(mut t) => t.remove("v").unwrap_or(toml::Value::String(rhs.into())),
        Err(_) => toml::Value::String(rhs.into()),
    };
    if op != Op::Assign && number(&value).is_none() {
        return Err(bad(
            text,
            format!("`{rhs}`: expected a number to scale or offset by"),
        ));
    }
    Ok(Setting {
        text: text.to_string(),
        path,
        op,
        value,
    })
}

fn parse_path(p: &str) -> Result<Vec<Seg>, String> {
    let mut segs = Vec::new();
    if p.is_empty() {
        return Err("empty path: expected a dotted key such as chassis.cda_m2".into());
    }
    for part in p.split('.') {
        let (key, mut rest) = match part.find('[') {
            Some(i) => (&part[..i], &part[i..]),
            None => (part, ""),
        };
        let valid = |c: char| c.is_ascii_alphanumeric() || c == '_' || c == '-';
        if key.is_empty() || !key.chars().all(valid) {
            return Err(format!(
                "`{part}` in `{p}`: expected a key (letters, digits, `_`), optionally with [index] or [*]"
            ));
        }
        segs.push(Seg::Key(key.to_string()));
        while !rest.is_empty() {
            let Some(close) = rest.find(']') else {
                return Err(format!("`{part}` in `{p}`: `[` without `]`"));
            };
            let inner = &rest[1..close];
            segs.push(if inner == "*" {
                Seg::All
            } else {
                Seg::Index(inner.parse().map_err(|_| {
                    format!("`[{inner}]` in `{p}`: expected an index (0, 1, …) or `*`")
                })?)
            });
            rest = &rest[close + 1..];
            if !rest.is_empty() && !rest.starts_with('[') {
                return Err(format!("`{part}` in `{p}`: unexpected `{rest}` after `]`"));
            }
        }
    }
    Ok(segs)
}

fn number(v: &toml::Value) -> Option<f64> {
    match v {
        toml::Value::Float(x) => Some(*x),
        toml::Value::Integer(i) => Some(*i as f64),
        _ => None,
    }
}

/// The key among `keys` closest to `key` (a suggestion), if any is close.
fn closest<'a>(key: &str, keys: impl Iterator<Item = &'a str>) -> Option<&'a str> {
    keys.map(|k| (strsim::jaro_winkler(key, k), k))
        .filter(|(s, _)| *s >= 0.75)
        .max_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, k)| k)
}

fn path_text(segs: &[Seg]) -> String {
    let mut s = String::new();
    for seg in segs {
        match seg {
            Seg::Key(k) => {
                if !s.is_empty() {
                    s.push('.');
                }
                s.push_str(k);
            }
            Seg::Index(i) => s.push_str(&format!("[{i}]")),
            Seg::All => s.push_str("[*]"),
        }
    }
    s
}

/// Applies one setting to the subtree `v` reached by `done` (for messages).
fn apply_at(v: &mut toml::Value, rest: &[Seg], done: &[Seg], s: &Setting) -> Result<(), IoError> {
    let here = || {
        if done.is_empty() {
            "the vehicle".to_string()
        } else {
            format!("`{}`", path_text(done))
        }
    };
    let Some((seg, tail)) = rest.split_first() else {
        return set_leaf(v, s, &path_text(done));
    };
    let next = |n: usize| &s.path[..n];
    let depth = done.len() + 1;
    match (seg, v) {
        (Seg::Key(k), toml::Value::Table(t)) => {
            if !t.contains_key(k) {
                let keys: Vec<&str> = t.keys().map(String::as_str).collect();
                if tail.is_empty() && s.op == Op::Assign {
                    // A key the file may leave out: the reader says whether it is one.
                    t.insert(k.clone(), s.value.clone());
                    return Ok(());
                }
                let hint = closest(k, keys.iter().copied())
                    .map(|c| format!(" — did you mean `{c}`?"))
                    .unwrap_or_default();
                return Err(bad(
                    &s.text,
                    format!(
                        "{} has no `{k}` (it has: {}){hint}",
                        here(),
                        keys.join(", ")
                    ),
                ));
            }
            let child = t.get_mut(k).expect("checked above");
            apply_at(child, tail, next(depth), s)
        }
        (Seg::Index(i), toml::Value::Array(a)) => {
            let n = a.len();
            match a.get_mut(*i) {
                Some(child) => apply_at(child, tail, next(depth), s),
                None => Err(bad(
                    &s.text,
                    format!(
                        "index {i} out of range: {} has {n} elements (0 to {})",
                        here(),
                        n.saturating_sub(1)
                    ),
                )),
            }
        }
        (Seg::All, toml::Value::Array(a)) => {
            for child in a.iter_mut() {
                apply_at(child, tail, next(depth), s)?;
            }
            Ok(())
        }
        (Seg::Key(k), other) => Err(bad(
            &s.text,
            format!(
                "{} is {}, not a table: it has no key `{k}`",
                here(),
                kind(other)
            ),
        )),
        (_, other) => Err(bad(
            &s.text,
            format!(
                "{} is {}, not an array: it has no elements to index",
                here(),
                kind(other)
            ),
        )),
    }
}

fn kind(v: &toml::Value) -> &'static str {
    match v {
        toml::Value::String(_) => "text",
        toml::Value::Integer(_) => "an integer",
        toml::Value::Float(_) => "a number",
        toml::Value::Boolean(_) => "a boolean",
        toml::Value::Datetime(_) => "a date",
        toml::Value::Array(_) => "an array",
        toml::Value::Table(_) => "a table",
    }
}

fn set_leaf(v: &mut toml::Value, s: &Setting, at: &str) -> Result<(), IoError> {
    let new = match s.op {
        Op::Assign => match (&*v, &s.value) {
            (toml::Value::Float(_), toml::Value::Integer(i)) => toml::Value::Float(*i as f64),
            (toml::Value::Table(_), x) if !matches!(x, toml::Value::Table(_)) => {
                return Err(bad(
                    &s.text,
                    format!("`{at}` is a table: set one of its keys (`{at}.KEY=VALUE`)"),
                ))
            }
            (_, x) => x.clone(),
        },
        Op::Scale | Op::Add => {
            let k = number(&s.value).expect("checked when parsed");
            let combine = |x: f64| if s.op == Op::Scale { x * k } else { x + k };
            match &*v {
                toml::Value::Float(x) => toml::Value::Float(combine(*x)),
                toml::Value::Integer(i) => {
                    let r = combine(*i as f64);
                    if r.fract() != 0.0 || !r.is_finite() {
                        return Err(bad(
                            &s.text,
                            format!("`{at}` = {i} is an integer; the result {r} is not"),
                        ));
                    }
                    toml::Value::Integer(r as i64)
                }
                toml::Value::Array(_) => {
                    return Err(bad(
                        &s.text,
                        format!("`{at}` is an array: scale or offset its elements with `{at}[*]`"),
                    ))
                }
                other => {
                    return Err(bad(
                        &s.text,
                        format!(
                            "`{at}` is {}: only numbers can be scaled or offset",
                            kind(other)
                        ),
                    ))
                }
            }
        }
    };
    *v = new;
    Ok(())
}

/// The vehicle with `settings` applied in order, read back and validated as a vehicle file is.
pub fn apply(base: &VehicleParams, settings: &[Setting]) -> Result<VehicleParams, IoError> {
    if settings.is_empty() {
        return Ok(base.clone());
    }
    let mut tree = toml::Value::try_from(base)
        .map_err(|e| IoError::content("--set", format!("the vehicle as TOML: {e}")))?;
    for s in settings {
        apply_at(&mut tree, &s.path, &[], s)?;
    }
    let label = settings
        .iter()
        .map(|s| s.text.as_str())
        .collect::<Vec<_>>()
        .join(" ");
    let p: VehicleParams = tree.try_into().map_err(|e: toml::de::Error| {
        let mut msg = e.message().to_string();
        if let Some(rest) = msg.strip_prefix("unknown field `") {
            if let Some((key, expected)) = rest.split_once('`') {
                let keys = expected.split('`').skip(1).step_by(2);
                if let Some(c) = closest(key, keys) {
                    msg.push_str(&format!(" — did you mean `{c}`?"));
                }
            }
        }
        IoError::content(format!("--set {label}"), msg)
    })?;
    p.validate()
        .map_err(|e| IoError::content(format!("--set {label}"), e.to_string()))?;
    Ok(p)
}

/// The number at `path` in `p` (one value: no `[*]`), with `--set`'s messages for a path that
/// names nothing or no number.
pub fn number_at(p: &VehicleParams, path: &str) -> Result<f64, IoError> {
    // `PATH*=1` checks the path as `--set` does (a number there, or the closest key); its
    // messages then name the path alone.
    let named = |e: IoError| match e {
        IoError::Content { message, .. } => IoError::content(format!("path {path}"), message),
        other => other,
    };
    let s = parse_setting(&format!("{path}*=1")).map_err(named)?;
    let mut tree = toml::Value::try_from(p)
        .map_err(|e| IoError::content("--set", format!("the vehicle as TOML: {e}")))?;
    apply_at(&mut tree, &s.path, &[], &s).map_err(named)?;
    let mut v = &tree;
    for seg in &s.path {
        v = match seg {
            Seg::Key(k) => v.get(k.as_str()),
            Seg::Index(i) => v.get(*i),
            Seg::All => None,
        }
        .ok_or_else(|| {
            IoError::content(
                format!("path {path}"),
                "expected the path of one number (an index, not [*], for an array element)",
            )
        })?;
    }
    number(v).ok_or_else(|| {
        IoError::content(format!("path {path}"), format!("{} is no number", kind(v)))
    })
}

/// A preset or vehicle file with the `--set` texts `sets` applied, and what they changed.
pub fn load(name_or_path: &str, sets: &[String]) -> Result<(VehicleParams, Vec<Change>), IoError> {
    let settings = sets
        .iter()
        .map(|s| parse_setting(s))
        .collect::<Result<Vec<_>, _>>()?;
    let base = crate::vehicle_file::load_vehicle(name_or_path)?;
    let p = apply(&base, &settings)?;
    let ch = changes(&base, &p);
    Ok((p, ch))
}

/// Every value of `now` that differs from `base`, by path (arrays as one value).
pub fn changes(base: &VehicleParams, now: &VehicleParams) -> Vec<Change> {
    let (Ok(a), Ok(b)) = (toml::Value::try_from(base), toml::Value::try_from(now)) else {
        return Vec::new();
    };
    let mut out = Vec::new();
    diff(&a, &b, "", &mut out);
    out
}

fn json(v: Option<&toml::Value>) -> serde_json::Value {
    v.and_then(|v| serde_json::to_value(v).ok())
        .unwrap_or(serde_json::Value::Null)
}

fn diff(a: &toml::Value, b: &toml::Value, at: &str, out: &mut Vec<Change>) {
    let sub = |k: &str| {
        if at.is_empty() {
            k.to_string()
        } else {
            format!("{at}.{k}")
        }
    };
    match (a, b) {
        (toml::Value::Table(ta), toml::Value::Table(tb)) => {
            for (k, va) in ta {
                match tb.get(k) {
                    Some(vb) => diff(va, vb, &sub(k), out),
                    None => out.push(Change {
                        path: sub(k),
                        base: json(Some(va)),
                        value: serde_json::Value::Null,
                    }),
                }
            }
            for (k, vb) in tb {
                if !ta.contains_key(k) {
                    out.push(Change {
                        path: sub(k),
                        base: serde_json::Value::Null,
                        value: json(Some(vb)),
                    });
                }
            }
        }
        _ if a != b => out.push(Change {
            path: at.to_string(),
            base: json(Some(a)),
            value: json(Some(b)),
        }),
        _ => {}
    }
}

/// A short label of the changes for folder names and listings (`cda_m2=5.04,payload_kg=2000`).
pub fn label(changes: &[Change]) -> String {
    changes
        .iter()
        .map(|c| {
            let key = c.path.rsplit('.').next().unwrap_or(&c.path);
            match &c.value {
                serde_json::Value::Array(_) => format!("{key}=[…]"),
                v => format!("{key}={v}"),
            }
        })
        .collect::<Vec<_>>()
        .join(",")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bus() -> VehicleParams {
        crate::vehicle_file::load_vehicle("city-bus").unwrap()
    }
    fn set(p: &VehicleParams, s: &[&str]) -> Result<VehicleParams, IoError> {
        let s: Vec<Setting> = s.iter().map(|t| parse_setting(t).unwrap()).collect();
        apply(p, &s)
    }

    #[test]
    fn a_value_an_element_and_a_whole_curve() {
        let b = bus();
        let p = set(
            &b,
            &[
                "chassis.cda_m2=5.04",
                "final_drive.ratio=5",
                "engine.full_load.torque_nm[*]*=0.95",
                "engine.full_load.torque_nm[0]+=-10",
            ],
        )
        .unwrap();
        assert_eq!(p.chassis.cda_m2, 5.04);
        assert_eq!(p.final_drive.ratio, 5.0);
        let (t0, t1) = (&b.engine.full_load.torque_nm, &p.engine.full_load.torque_nm);
        assert_eq!(t1[0], t0[0] * 0.95 - 10.0);
        for i in 1..t0.len() {
            assert_eq!(t1[i], t0[i] * 0.95);
        }
        let ch = changes(&b, &p);
        let paths: Vec<&str> = ch.iter().map(|c| c.path.as_str()).collect();
        assert_eq!(
            paths,
            [
                "chassis.cda_m2",
                "final_drive.ratio",
                "engine.full_load.torque_nm"
            ]
        );
        assert_eq!(ch[0].value, serde_json::json!(5.04));
        assert_eq!(changes(&b, &b), Vec::new());
    }

    /// Every preset survives the trip through its TOML tree unchanged: a setting that changes
    /// nothing gives the same vehicle and no changes.
    #[test]
    fn every_preset_round_trips_through_its_tree() {
        for (name, _, _) in crate::embedded::PRESETS {
            let b = crate::vehicle_file::load_vehicle(name).unwrap();
            let p = set(&b, &["chassis.mass_kg*=1", "final_drive.ratio+=0"]).unwrap();
            assert_eq!(p, b, "{name}");
            assert_eq!(changes(&b, &p), Vec::new(), "{name}");
        }
    }

    #[test]
    fn bad_paths_and_values_are_refused_with_what_is_there() {
        let b = bus();
        let e = set(&b, &["chassis.cda=5"]).unwrap_err().to_string();
        assert!(e.contains("did you mean `cda_m2`"), "{e}");
        let e = set(&b, &["chasis.cda_m2=5"]).unwrap_err().to_string();
        assert!(
            e.contains("has no `chasis`") && e.contains("did you mean `chassis`"),
            "{e}"
        );
        let e = set(&b, &["engine.full_load.torque_nm[99]=5"])
            .unwrap_err()
            .to_string();
        assert!(e.contains("index 99 out of range"), "{e}");
        let e = set(&b, &["chassis.cda_m2=abc"]).unwrap_err().to_string();
        assert!(
            e.contains("--set chassis.cda_m2=abc") && e.contains("string"),
            "{e}"
        );
        let e = set(&b, &["chassis.cda_m2=-1"]).unwrap_err().to_string();
        assert!(e.contains("cda_m2"), "{e}");
        // The same validation as a vehicle file: a curve beyond the fuel map.
        let e = set(&b, &["engine.full_load.torque_nm[*]*=1.5"])
            .unwrap_err()
            .to_string();
        assert!(e.contains("fuel map"), "{e}");
        let e = set(&b, &["engine.full_load.torque_nm*=2"])
            .unwrap_err()
            .to_string();
        assert!(e.contains("[*]"), "{e}");
        assert!(parse_setting("chassis.cda_m2").is_err());
        assert!(parse_setting("chassis.cda_m2*=x").is_err());
        assert!(parse_setting("gearbox.ratios[a]=1").is_err());
    }
}
