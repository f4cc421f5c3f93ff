//! Measured traces: a time column and named signal columns, from CSV or Apache Parquet, as
//! `drivelab identify` reads them.
//!
//! * **CSV**: a header row, then numbers (cells trimmed); the file's other columns are
//!   allowed and ignored.
//! * **Parquet** (`.parquet`, `.parq`): one row per sample, numeric columns (DOUBLE, FLOAT,
//!   INT32, INT64), uncompressed or Snappy (pandas' and pyarrow's default).
//! * **MDF4** (`.mf4`, `.mdf`; ASAM MDF 4.x, read with the `mf4-rs` crate): channels by name,
//!   conversions applied, the time among them (a master channel such as `time_s` counts). All
//!   asked channels must share one channel group (one sampling); a logger's groups at other
//!   rates are refused with the group each channel is in, rather than resampled silently.
//!
//! Every column asked for must exist (else the columns there are listed, with the closest
//! name), every cell must be a finite number (the file, line — the row, for Parquet — and
//! column are named), and time must increase strictly.

use std::path::Path;

use crate::error::IoError;

/// The columns read from a measurement, time first.
#[derive(Debug, Clone, PartialEq)]
pub struct Measurement {
    /// The file as named in messages.
    pub source: String,
    pub time: Vec<f64>,
    /// Each asked column's values, in the order asked.
    pub columns: Vec<Vec<f64>>,
}

/// Reads `time` and `columns` from the measured trace at `path`.
pub fn load_measurement(path: &Path, time: &str, columns: &[&str]) -> Result<Measurement, IoError> {
    let source = path.display().to_string();
    let bytes = crate::error::read_input(path)?;
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let names: Vec<&str> = std::iter::once(time)
        .chain(columns.iter().copied())
        .collect();
    let (mut cols, row_word) = match ext.as_deref() {
        Some("parquet" | "parq") => (parquet_columns(bytes, &names, &source)?, "row"),
        Some("mf4" | "mdf") => (mdf_columns(bytes, &names, &source)?, "sample"),
        _ => {
            let text = String::from_utf8(bytes).map_err(|e| {
                IoError::content(
                    &source,
                    format!(
                        "not UTF-8 text (byte {}); expected a CSV file (or a .parquet or .mf4 file)",
                        e.utf8_error().valid_up_to() + 1
                    ),
                )
            })?;
            (csv_columns(&text, &names, &source)?, "line")
        }
    };
    let t = cols.remove(0);
    // Row k of the data is line k + 2 of a CSV (after the header), row (sample) k + 1 of a
    // Parquet (MDF4) file.
    let at = |k: usize| if row_word == "line" { k + 2 } else { k + 1 };
    if t.len() < 2 {
        return Err(IoError::content(
            &source,
            format!("{} sample(s); a measured trace needs at least 2", t.len()),
        ));
    }
    for k in 1..t.len() {
        if t[k] <= t[k - 1] {
            return Err(IoError::content(
                &source,
                format!(
                    "{row_word} {}, column {time}: {} does not come after the previous time {}; time must increase",
                    at(k),
                    t[k],
                    t[k - 1]
                ),
            ));
        }
    }
    Ok(Measurement {
        source,
        time: t,
        columns: cols,
    })
}

/// Where each of `names` is among the file's columns `have` (a missing one is an error naming
/// the closest column there).
fn column_indices(have: &[String], names: &[&str], source: &str) -> Result<Vec<usize>, IoError> {
    names
        .iter()
        .map(|n| {
            have.iter()
                .position(|h| h == n)
                .ok_or_else(|| missing(have, n, source))
        })
        .collect()
}

fn missing(have: &[String], want: &str, source: &str) -> IoError {
    let close = have
        .iter()
        .map(|h| (strsim::jaro_winkler(h, want), h))
        .filter(|(s, _)| *s > 0.8)
        .max_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, h)| format!(" (did you mean `{h}`?)"))
        .unwrap_or_default();
    IoError::content(
        source,
        format!(
            "no column `{want}`{close}; the file has {}",
            have.join(", ")
        ),
    )
}

fn finite(
    x: f64,
    line: &str,
    col: &str,
    cell: &dyn std::fmt::Display,
    source: &str,
) -> Result<f64, IoError> {
    if x.is_finite() {
        Ok(x)
    } else {
        Err(IoError::content(
            source,
            format!("{line}, column {col}: `{cell}` is not a finite number"),
        ))
    }
}

fn csv_columns(text: &str, names: &[&str], source: &str) -> Result<Vec<Vec<f64>>, IoError> {
    let (mut rdr, headers) = crate::error::csv_with_headers(text, source)?;
    crate::error::check_columns(&headers, None, source)?;
    let have: Vec<String> = headers.iter().map(String::from).collect();
    let idx = column_indices(&have, names, source)?;
    let mut cols = vec![Vec::new(); names.len()];
    for (k, rec) in rdr.records().enumerate() {
        let line = format!("line {}", k + 2);
        let rec = rec.map_err(|e| IoError::content(source, format!("{line}: {e}")))?;
        for (c, &i) in idx.iter().enumerate() {
            let cell = rec.get(i).unwrap_or("");
            let x: f64 = cell.parse().map_err(|_| {
                IoError::content(
                    source,
                    format!("{line}, column {}: `{cell}` is not a number", names[c]),
                )
            })?;
            cols[c].push(finite(x, &line, names[c], &cell, source)?);
        }
    }
    Ok(cols)
}

fn parquet_columns(bytes: Vec<u8>, names: &[&str], source: &str) -> Result<Vec<Vec<f64>>, IoError> {
    use parquet::file::reader::{FileReader, SerializedFileReader};
    use parquet::record::Field;
    let perr = |e: parquet::errors::ParquetError| {
        IoError::content(
            source,
            format!("not a Parquet file drivelab can read ({e}); expected numeric columns, uncompressed or Snappy"),
        )
    };
    let reader = SerializedFileReader::new(bytes::Bytes::from(bytes)).map_err(perr)?;
    let have: Vec<String> = reader
        .metadata()
        .file_metadata()
        .schema_descr()
        .columns()
        .iter()
        .map(|c| c.path().string())
        .collect();
    let idx = column_indices(&have, names, source)?;
    let mut cols = vec![Vec::new(); names.len()];
    for (k, row) in reader.get_row_iter(None).map_err(perr)?.enumerate() {
        let row = row.map_err(perr)?;
        let line = format!("row {}", k + 1);
        let fields: Vec<&Field> = row.get_column_iter().map(|(_, f)| f).collect();
        for (c, &i) in idx.iter().enumerate() {
            let f = fields.get(i).copied().unwrap_or(&Field::Null);
            let x = match f {
                Field::Double(x) => *x,
                Field::Float(x) => f64::from(*x),
                Field::Int(x) => f64::from(*x),
                Field::Long(x) => *x as f64,
                Field::Short(x) => f64::from(*x),
                Field::Byte(x) => f64::from(*x),
                Field::UInt(x) => f64::from(*x),
                other => {
                    return Err(IoError::content(
                        source,
                        format!("{line}, column {}: `{other}` is not a number", names[c]),
                    ))
                }
            };
            cols[c].push(finite(x, &line, names[c], f, source)?);
        }
    }
    Ok(cols)
}

fn mdf_columns(bytes: Vec<u8>, names: &[&str], source: &str) -> Result<Vec<Vec<f64>>, IoError> {
    let merr = |e: mf4_rs::error::MdfError| {
        IoError::content(
            source,
            format!("not an MDF4 file drivelab can read ({e}); expected ASAM MDF 4.x"),
        )
    };
    let mdf = mf4_rs::api::mdf::MDF::from_bytes(bytes).map_err(merr)?;
    let groups = mdf.channel_groups();
    let group_names: Vec<Vec<String>> = groups
        .iter()
        .map(|g| {
            g.channels()
                .iter()
                .map(|c| c.name().ok().flatten().unwrap_or_default())
                .collect()
        })
        .collect();
    let Some(gi) = group_names
        .iter()
        .position(|have| names.iter().all(|n| have.iter().any(|h| h == n)))
    else {
        let all: Vec<String> = group_names.iter().flatten().cloned().collect();
        // A missing channel is named with the closest there; one in another group says so.
        for n in names {
            if !all.iter().any(|h| h == n) {
                return Err(missing(&all, n, source));
            }
        }
        let place: Vec<String> = names
            .iter()
            .map(|n| {
                let g = group_names.iter().position(|h| h.iter().any(|x| x == n));
                format!("{n} in group {}", g.unwrap_or(0))
            })
            .collect();
        return Err(IoError::content(
            source,
            format!(
                "the channels are in different channel groups ({}); expected them sampled together in one group (resample them to one rate)",
                place.join(", ")
            ),
        ));
    };
    let chans = groups[gi].channels();
    let mut cols = Vec::with_capacity(names.len());
    for n in names {
        let i = group_names[gi].iter().position(|h| h == n).unwrap_or(0);
        let values = chans[i].values_as_f64().map_err(merr)?;
        for (k, v) in values.iter().enumerate() {
            finite(*v, &format!("sample {}", k + 1), n, v, source)?;
        }
        cols.push(values);
    }
    Ok(cols)
}

#[cfg(test)]
mod tests {
    use super::*;
    use drivelab_core::trace::Trace;

    fn write(name: &str, bytes: &[u8]) -> (tempfile::TempDir, std::path::PathBuf) {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join(name);
        std::fs::write(&p, bytes).unwrap();
        (dir, p)
    }

    #[test]
    fn csv_and_parquet_give_the_same_columns() {
        let tr = Trace {
            time: vec![0.0, 0.5, 1.0],
            names: vec!["speed_kmh".into(), "fuel_gps".into()],
            columns: vec![vec![0.0, 1.5, 3.25], vec![0.1, 0.2, 1.0 / 3.0]],
        };
        let (_d, pq) = write("m.parquet", &crate::trace_parquet::to_parquet(&tr).unwrap());
        let m = load_measurement(&pq, "time_s", &["fuel_gps", "speed_kmh"]).unwrap();
        assert_eq!(m.time, tr.time);
        assert_eq!(
            m.columns,
            vec![tr.columns[1].clone(), tr.columns[0].clone()]
        );
        let (_d2, csv) = write(
            "m.csv",
            b"time_s, speed_kmh ,fuel_gps,extra\n0,0,0.1,x\n0.5,1.5,0.2,y\n1,3.25,0.5,z\n",
        );
        let m = load_measurement(&csv, "time_s", &["speed_kmh"]).unwrap();
        assert_eq!(m.columns, vec![vec![0.0, 1.5, 3.25]]);
    }

    #[test]
    fn an_mdf4_trace_reads_as_its_columns() {
        let tr = Trace {
            time: vec![0.0, 0.5, 1.0],
            names: vec!["speed_kmh".into(), "gear".into()],
            columns: vec![vec![0.0, 1.5, 3.25], vec![1.0, 1.0, 2.0]],
        };
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("m.mf4");
        let info = vec![
            crate::trace_mdf::ChannelInfo::default(),
            crate::trace_mdf::ChannelInfo {
                countable: true,
                ..Default::default()
            },
        ];
        crate::trace_mdf::write_mdf4(&p, &tr, &info, &[]).unwrap();
        let m = load_measurement(&p, "time_s", &["gear", "speed_kmh"]).unwrap();
        assert_eq!(m.time, tr.time);
        assert_eq!(
            m.columns,
            vec![tr.columns[1].clone(), tr.columns[0].clone()]
        );
        let e = load_measurement(&p, "time_s", &["speed_kph"])
            .unwrap_err()
            .to_string();
        assert!(e.contains("speed_kph") && e.contains("speed_kmh"), "{e}");
        let (_d, bad) = write("b.mf4", b"MDF     4.10    this is no mdf file");
        let e = load_measurement(&bad, "time_s", &["x"])
            .unwrap_err()
            .to_string();
        assert!(e.contains("not an MDF4 file drivelab can read"), "{e}");
    }

    #[test]
    fn bad_files_name_the_line_column_and_value() {
        let cases: [(&[u8], &str); 5] = [
            (
                b"time_s,speed\n0,1\n",
                "no column `speed_kmh` (did you mean `speed`?); the file has time_s, speed",
            ),
            (
                b"time_s,speed_kmh\n0,1\n1,abc\n",
                "line 3, column speed_kmh: `abc` is not a number",
            ),
            (
                b"time_s,speed_kmh\n0,1\n1,inf\n",
                "line 3, column speed_kmh: `inf` is not a finite number",
            ),
            (
                b"time_s,speed_kmh\n0,1\n0,2\n",
                "line 3, column time_s: 0 does not come after the previous time 0",
            ),
            (
                b"time_s,speed_kmh\n0,1\n",
                "1 sample(s); a measured trace needs at least 2",
            ),
        ];
        for (text, want) in cases {
            let (_d, p) = write("m.csv", text);
            let e = load_measurement(&p, "time_s", &["speed_kmh"])
                .unwrap_err()
                .to_string();
            assert!(
                e.contains(want) && e.contains("m.csv"),
                "{e}\nwanted: {want}"
            );
        }
        let (_d, p) = write("m.parquet", b"PAR1 this is no parquet file");
        let e = load_measurement(&p, "time_s", &[]).unwrap_err().to_string();
        assert!(e.contains("not a Parquet file drivelab can read"), "{e}");
    }
}
