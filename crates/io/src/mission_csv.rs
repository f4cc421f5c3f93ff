//! Distance-based missions (`distance_m,speed_kmh,grade_pct,stop_s`) and driver acceleration
//! limits (VECTO `.vacc`: `v [km/h],acc [m/s²],dec [m/s²]`).
//!
//! Mission names are the file stems without VECTO's `vecto_` prefix, matched case-insensitively
//! (`long_haul`, `CityBus_Urban`). Errors name the file, line and column.

use std::path::Path;

use drivelab_core::units::KMH_TO_MPS;
use drivelab_sim::mission::{AccelLimits, Mission};

use crate::embedded;
use crate::error::IoError;

/// Parses mission CSV text.
pub fn parse_mission(text: &str, name: &str, source_name: &str) -> Result<Mission, IoError> {
    let err = |m: String| IoError::content(source_name, m);
    let (mut rdr, headers) = crate::error::csv_with_headers(text, source_name)?;
    let want = ["distance_m", "speed_kmh", "grade_pct", "stop_s"];
    let idx: Vec<Option<usize>> = want
        .iter()
        .map(|w| headers.iter().position(|h| h == *w))
        .collect();
    if idx.iter().any(Option::is_none) {
        return Err(err(format!(
            "line 1: header is `{}`; expected distance_m,speed_kmh,grade_pct,stop_s",
            headers.iter().collect::<Vec<_>>().join(",")
        )));
    }
    crate::error::check_columns(&headers, Some(&want), source_name)?;
    let mut cols: [Vec<f64>; 4] = Default::default();
    for (k, rec) in rdr.records().enumerate() {
        let line = k + 2;
        let rec = rec.map_err(|e| err(format!("line {line}: {e}")))?;
        for (c, i) in idx.iter().enumerate() {
            let cell = rec.get(i.unwrap_or(0)).unwrap_or("");
            let x: f64 = cell.parse().map_err(|_| {
                err(format!(
                    "line {line}, column {}: `{cell}` is not a number",
                    want[c]
                ))
            })?;
            if !x.is_finite() {
                return Err(err(format!(
                    "line {line}, column {}: `{cell}` is not a finite number",
                    want[c]
                )));
            }
            if c == 0 {
                if let Some(&prev) = cols[0].last() {
                    if x <= prev {
                        return Err(err(format!("line {line}, column distance_m: {x} does not come after {prev}; distance must increase")));
                    }
                }
            }
            cols[c].push(x);
        }
    }
    let [d, v, g, s] = cols;
    let v = v.into_iter().map(|x| x * KMH_TO_MPS).collect();
    Mission::new(name, d, v, g, s).map_err(|e| err(e.to_string()))
}

/// Reads a mission: an embedded mission name (case-insensitive, `vecto_` prefix optional) or a
/// CSV file.
pub fn load_mission(name_or_path: &str) -> Result<Mission, IoError> {
    let key = name_or_path.to_ascii_lowercase();
    let key = key.strip_prefix("vecto_").unwrap_or(&key);
    if let Some((n, _, text)) = embedded::MISSIONS.iter().find(|m| m.0 == key) {
        return parse_mission(text, n, &format!("mission {n}"));
    }
    let path = Path::new(name_or_path);
    if !path.exists() {
        let names: Vec<&str> = embedded::MISSIONS.iter().map(|m| m.0).collect();
        return Err(IoError::NotFound {
            message: format!(
                "mission `{name_or_path}` is neither an embedded mission ({}) nor an existing file",
                names.join(", ")
            ),
        });
    }
    let stem = path
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("mission");
    if crate::vecto::cycle::is_vdri(path) {
        if let crate::vecto::cycle::Vdri::Distance(m) = crate::vecto::cycle::load_vdri(path, true)?
        {
            return Ok(m);
        }
    }
    let text = crate::error::read_input_text(path)?;
    parse_mission(&text, stem, &path.display().to_string())
}

/// Parses a `.vacc` file (a header line, then `speed km/h, acc m/s², dec m/s²`).
pub fn parse_vacc(text: &str, source_name: &str) -> Result<AccelLimits, IoError> {
    let rows = parse_vacc_rows(text, source_name)?;
    AccelLimits::from_rows(source_name, &rows)
        .map_err(|e| IoError::content(source_name, e.to_string()))
}

/// The rows of a `.vacc` file, checked as [`parse_vacc`] checks them.
pub fn parse_vacc_rows(text: &str, source_name: &str) -> Result<Vec<(f64, f64, f64)>, IoError> {
    let mut rows = Vec::new();
    for (k, line) in text.lines().enumerate().skip(1) {
        if line.trim().is_empty() {
            continue;
        }
        let cells: Vec<&str> = line.split(',').map(str::trim).collect();
        if cells.len() != 3 {
            return Err(IoError::content(
                source_name,
                format!(
                    "line {}: {} columns; expected speed, acceleration, deceleration",
                    k + 1,
                    cells.len()
                ),
            ));
        }
        let num = |i: usize| {
            cells[i].parse::<f64>().map_err(|_| {
                IoError::content(
                    source_name,
                    format!(
                        "line {}, column {}: `{}` is not a number",
                        k + 1,
                        i + 1,
                        cells[i]
                    ),
                )
            })
        };
        rows.push((num(0)?, num(1)?, num(2)?));
    }
    AccelLimits::from_rows(source_name, &rows)
        .map_err(|e| IoError::content(source_name, e.to_string()))?;
    Ok(rows)
}

/// VECTO's declaration truck acceleration limits (embedded `Truck.vacc`).
pub fn truck_accel_limits() -> Result<AccelLimits, IoError> {
    parse_vacc(&String::from_utf8_lossy(embedded::TRUCK_VACC), "Truck.vacc")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn embedded_missions_have_their_published_lengths_and_stops() {
        for (name, km, stops) in [
            ("long_haul", 108.191, 6),
            ("citybus_urban", 39.551, 121),
            ("urban_delivery", 27.816, 27),
            ("coach", 275.176, 12),
        ] {
            let m = load_mission(name).unwrap();
            assert!(
                (m.length() / 1000.0 - km).abs() < 0.002,
                "{name}: {}",
                m.length()
            );
            assert_eq!(m.stops(), stops, "{name}");
        }
        assert!(load_mission("CityBus_Urban").is_ok() && load_mission("vecto_long_haul").is_ok());
        let e = load_mission("moon_base").unwrap_err().to_string();
        assert!(e.contains("moon_base") && e.contains("long_haul"), "{e}");
    }

    #[test]
    fn vacc_and_errors() {
        let l = truck_accel_limits().unwrap();
        let rows = drivelab_sim::mission::AccelLimits::from_rows(
            "rows",
            &drivelab_sim::mission::VECTO_TRUCK_VACC_ROWS,
        )
        .unwrap();
        assert_eq!(
            (l.accel.ys(), l.decel.ys()),
            (rows.accel.ys(), rows.decel.ys()),
            "the embedded file and the constant agree"
        );
        assert_eq!(l.accel.eval(0.0), 1.0);
        assert_eq!(l.decel.eval(100.0 / 3.6), 0.5);
        let e = parse_mission(
            "distance_m,speed_kmh,grade_pct,stop_s\n0,10,0,0\n5,x,0,0\n",
            "m",
            "m.csv",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("line 3") && e.contains("speed_kmh"), "{e}");
        let e = parse_mission(
            "distance_m,speed_kmh,grade_pct,stop_s\n0,10,0,0\n0,10,0,0\n",
            "m",
            "m.csv",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("distance must increase"), "{e}");
    }
}
