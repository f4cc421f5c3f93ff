//! Drive-cycle CSV files: `time_s,speed_kmh[,grade_pct]` (a header row, then numbers).
//!
//! Every problem is reported with the file, the line and the column: a missing column, a
//! non-numeric cell, a negative speed, time that does not increase.

use std::path::Path;

use drivelab_core::units::KMH_TO_MPS;
use drivelab_sim::DriveCycle;

use crate::embedded;
use crate::error::IoError;

/// Parses cycle CSV text; `source_name` names it in errors, `name` is the cycle's name.
pub fn parse_cycle(text: &str, name: &str, source_name: &str) -> Result<DriveCycle, IoError> {
    let err = |m: String| IoError::content(source_name, m);
    let (mut rdr, headers) = crate::error::csv_with_headers(text, source_name)?;
    let col = |n: &str| headers.iter().position(|h| h == n);
    let (Some(ti), Some(vi)) = (col("time_s"), col("speed_kmh")) else {
        return Err(err(format!(
            "line 1: header is `{}`; expected the columns time_s,speed_kmh and optionally grade_pct",
            headers.iter().collect::<Vec<_>>().join(",")
        )));
    };
    crate::error::check_columns(
        &headers,
        Some(&["time_s", "speed_kmh", "grade_pct"]),
        source_name,
    )?;
    let gi = col("grade_pct");
    let (mut t, mut v, mut g) = (Vec::new(), Vec::new(), Vec::new());
    for (k, rec) in rdr.records().enumerate() {
        let line = k + 2;
        let rec = rec.map_err(|e| err(format!("line {line}: {e}")))?;
        let num = |i: usize, what: &str| -> Result<f64, IoError> {
            let cell = rec.get(i).unwrap_or("");
            let x: f64 = cell.parse().map_err(|_| {
                err(format!(
                    "line {line}, column {what}: `{cell}` is not a number"
                ))
            })?;
            if !x.is_finite() {
                return Err(err(format!(
                    "line {line}, column {what}: `{cell}` is not a finite number"
                )));
            }
            Ok(x)
        };
        let time = num(ti, "time_s")?;
        let speed = num(vi, "speed_kmh")?;
        if let Some(&prev) = t.last() {
            if time <= prev {
                return Err(err(format!("line {line}, column time_s: {time} does not come after the previous time {prev}; time must increase")));
            }
        }
        if speed < 0.0 {
            return Err(err(format!(
                "line {line}, column speed_kmh: {speed} is negative; expected a speed ≥ 0"
            )));
        }
        t.push(time);
        v.push(speed * KMH_TO_MPS);
        if let Some(gi) = gi {
            g.push(num(gi, "grade_pct")?);
        }
    }
    if t.len() < 2 {
        return Err(err(format!(
            "{} data row(s); a cycle needs at least 2",
            t.len()
        )));
    }
    DriveCycle::new(name, t, v, g).map_err(|e| err(e.to_string()))
}

/// Reads a cycle: an embedded cycle name or a path to a CSV file.
pub fn load_cycle(name_or_path: &str) -> Result<DriveCycle, IoError> {
    if let Some(text) = embedded::cycle(name_or_path) {
        return parse_cycle(text, name_or_path, &format!("cycle {name_or_path}"));
    }
    let path = Path::new(name_or_path);
    if !path.exists() {
        return Err(IoError::NotFound {
            message: format!("cycle `{name_or_path}` is neither an embedded cycle (`drivelab list cycles`) nor an existing file"),
        });
    }
    let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("cycle");
    if crate::vecto::cycle::is_vdri(path) {
        if let crate::vecto::cycle::Vdri::Time(c) = crate::vecto::cycle::load_vdri(path, false)? {
            return Ok(c);
        }
    }
    let text = crate::error::read_input_text(path)?;
    parse_cycle(&text, stem, &path.display().to_string())
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn reads_embedded_cycles_with_their_published_distances() {
        for (name, km) in [
            ("manhattan_bus", 3.324),
            ("hd_udds", 8.935),
            ("wltc_class3b", 23.266),
            ("cbd14", 3.237),
        ] {
            let c = load_cycle(name).unwrap();
            assert!(
                (c.distance() / 1000.0 - km).abs() < 0.0015,
                "{name}: {}",
                c.distance()
            );
        }
    }

    #[test]
    fn errors_name_line_and_column() {
        let e = parse_cycle("time_s,speed_kmh\n0,0\n1,abc\n", "c", "c.csv")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("c.csv")
                && e.contains("line 3")
                && e.contains("speed_kmh")
                && e.contains("`abc`"),
            "{e}"
        );
        let e = parse_cycle("time_s,speed_kmh\n0,0\n2,1\n1,2\n", "c", "c.csv")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("line 4") && e.contains("time must increase"),
            "{e}"
        );
        let e = parse_cycle("t,v\n0,0\n", "c", "c.csv")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("line 1") && e.contains("time_s,speed_kmh"),
            "{e}"
        );
        let e = parse_cycle("time_s,speed_kmh\n0,0\n1,-3\n", "c", "c.csv")
            .unwrap_err()
            .to_string();
        assert!(e.contains("negative"), "{e}");
        let e = parse_cycle("time_s,speed_kmh\n0,0,5\n", "c", "c.csv")
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 2"), "{e}");
    }

    #[test]
    fn grade_column_is_optional() {
        let c = parse_cycle(
            "time_s,speed_kmh,grade_pct\n0,0,1.5\n10,36,2\n",
            "c",
            "c.csv",
        )
        .unwrap();
        assert_eq!(c.points().nth(1).unwrap(), (10.0, 10.0, 2.0));
    }

    proptest! {
        /// Whatever bytes arrive, the reader answers with a cycle or an error, never a panic.
        #[test]
        fn never_panics_on_arbitrary_text(s in "\\PC{0,200}") {
            let _ = parse_cycle(&s, "c", "c.csv");
            let _ = parse_cycle(&format!("time_s,speed_kmh\n{s}"), "c", "c.csv");
        }
    }
}
