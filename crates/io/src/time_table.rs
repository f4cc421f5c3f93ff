//! Time tables (CSV `time_s,<column>,…`): scripted inputs and override profiles.
//!
//! Every column after `time_s` becomes a table over time (linear, held at the ends). Errors
//! name the file, line and column.

use std::path::Path;

use drivelab_core::table::{Extrapolation, Table1D};

use crate::error::IoError;

/// Parses time-table CSV text; `source_name` names it in errors.
pub fn parse_time_tables(text: &str, source_name: &str) -> Result<Vec<(String, Table1D)>, IoError> {
    let err = |m: String| IoError::content(source_name, m);
    let (mut rdr, headers) = crate::error::csv_with_headers(text, source_name)?;
    if headers.get(0) != Some("time_s") || headers.len() < 2 {
        return Err(err(format!(
            "line 1: header is `{}`; expected time_s followed by one or more input columns",
            headers.iter().collect::<Vec<_>>().join(",")
        )));
    }
    crate::error::check_columns(&headers, None, source_name)?;
    let n = headers.len();
    let mut cols: Vec<Vec<f64>> = vec![Vec::new(); n];
    for (k, rec) in rdr.records().enumerate() {
        let line = k + 2;
        let rec = rec.map_err(|e| err(format!("line {line}: {e}")))?;
        for (j, col) in cols.iter_mut().enumerate() {
            let cell = rec.get(j).unwrap_or("");
            let x: f64 = cell.parse().map_err(|_| {
                err(format!(
                    "line {line}, column {}: `{cell}` is not a number",
                    &headers[j]
                ))
            })?;
            if !x.is_finite() {
                return Err(err(format!(
                    "line {line}, column {}: `{cell}` is not a finite number",
                    &headers[j]
                )));
            }
            col.push(x);
        }
    }
    let time = cols[0].clone();
    (1..n)
        .map(|j| {
            Table1D::named(
                source_name,
                "time_s",
                time.clone(),
                &headers[j],
                cols[j].clone(),
                Extrapolation::Clamp,
            )
            .map(|t| (headers[j].to_string(), t))
            .map_err(|e| err(e.to_string()))
        })
        .collect()
}

/// Reads a time-table CSV file.
pub fn load_time_tables(path: &Path) -> Result<Vec<(String, Table1D)>, IoError> {
    let text = crate::error::read_input_text(path)?;
    parse_time_tables(&text, &path.display().to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_columns_and_reports_errors() {
        let t = parse_time_tables("time_s,accel_pct,gear\n0,50,3\n2,0,4\n", "s.csv").unwrap();
        assert_eq!(t.len(), 2);
        assert_eq!(t[0].0, "accel_pct");
        assert_eq!(t[0].1.eval(1.0), 25.0);
        let e = parse_time_tables("time_s,gear\n0,3\n1,x\n", "s.csv")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("s.csv") && e.contains("line 3") && e.contains("gear"),
            "{e}"
        );
        let e = parse_time_tables("time_s,gear\n0,3\n0,4\n", "s.csv")
            .unwrap_err()
            .to_string();
        assert!(e.contains("strictly increasing"), "{e}");
        assert!(parse_time_tables("t,gear\n0,3\n", "s.csv").is_err());
    }
}
