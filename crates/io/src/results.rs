//! Result files of a run: `summary.json` and `timeseries.csv`, written atomically.
//!
//! Each file is written to a temporary file in the destination folder and renamed over the
//! target, so an interrupted run leaves either the previous file or the new one, never half.

use std::io::Write;
use std::path::Path;

use drivelab_core::trace::Trace;
use serde::Serialize;

use crate::error::IoError;

fn fs_err(path: &Path) -> impl Fn(std::io::Error) -> IoError + '_ {
    move |source| IoError::Fs {
        path: path.to_path_buf(),
        source,
    }
}

/// Writes `contents` to `path` via a temporary file and a rename.
pub fn write_atomic(
    path: &Path,
    contents: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<(), IoError> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).map_err(fs_err(dir))?;
    let mut tmp = tempfile::NamedTempFile::new_in(dir).map_err(fs_err(dir))?;
    {
        let mut w = std::io::BufWriter::new(tmp.as_file_mut());
        contents(&mut w).map_err(fs_err(path))?;
        w.flush().map_err(fs_err(path))?;
    }
    tmp.as_file().sync_all().map_err(fs_err(path))?;
    // Temporary files are private; a result is an ordinary file.
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        tmp.as_file()
            .set_permissions(std::fs::Permissions::from_mode(0o644))
            .map_err(fs_err(path))?;
    }
    tmp.persist(path).map_err(|e| IoError::Fs {
        path: path.to_path_buf(),
        source: e.error,
    })?;
    Ok(())
}

/// Writes any serialisable value as pretty JSON.
pub fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<(), IoError> {
    let text = serde_json::to_string_pretty(value)
        .map_err(|e| IoError::content(path.display().to_string(), e.to_string()))?;
    write_atomic(path, |w| {
        w.write_all(text.as_bytes())?;
        w.write_all(b"\n")
    })
}

/// Writes a trace as CSV: `time_s` then one column per signal.
pub fn write_trace_csv(path: &Path, trace: &Trace) -> Result<(), IoError> {
    write_atomic(path, |w| {
        let mut c = csv::Writer::from_writer(w);
        let mut header = vec!["time_s".to_string()];
        header.extend(trace.names.iter().cloned());
        c.write_record(&header)?;
        let mut row: Vec<String> = Vec::with_capacity(header.len());
        for i in 0..trace.len() {
            row.clear();
            row.push(format!("{}", round_sig(trace.time[i])));
            for col in &trace.columns {
                row.push(format!("{}", round_sig(col[i])));
            }
            c.write_record(&row)?;
        }
        c.flush()?;
        Ok(())
    })
}

/// Reads a trace CSV written by [`write_trace_csv`].
pub fn read_trace_csv(path: &Path) -> Result<Trace, IoError> {
    let text = std::fs::read_to_string(path).map_err(fs_err(path))?;
    let name = path.display().to_string();
    let mut rdr = csv::Reader::from_reader(text.as_bytes());
    let headers = rdr
        .headers()
        .map_err(|e| IoError::content(&name, format!("line 1: {e}")))?
        .clone();
    if headers.get(0) != Some("time_s") {
        return Err(IoError::content(
            &name,
            "line 1: first column must be time_s",
        ));
    }
    let mut tr = Trace {
        time: Vec::new(),
        names: headers.iter().skip(1).map(String::from).collect(),
        columns: vec![Vec::new(); headers.len() - 1],
    };
    for (k, rec) in rdr.records().enumerate() {
        let rec = rec.map_err(|e| IoError::content(&name, format!("line {}: {e}", k + 2)))?;
        for (j, cell) in rec.iter().enumerate() {
            let x: f64 = cell.parse().map_err(|_| {
                IoError::content(
                    &name,
                    format!("line {}, column {}: `{cell}` is not a number", k + 2, j + 1),
                )
            })?;
            if j == 0 {
                tr.time.push(x);
            } else {
                tr.columns[j - 1].push(x);
            }
        }
    }
    Ok(tr)
}

/// Reads the `summary.json` of a run folder.
pub fn read_summary(run_dir: &Path) -> Result<serde_json::Value, IoError> {
    let p = run_dir.join("summary.json");
    let text = std::fs::read_to_string(&p).map_err(|source| IoError::Fs {
        path: p.clone(),
        source,
    })?;
    serde_json::from_str(&text).map_err(|e| {
        IoError::content(
            p.display().to_string(),
            format!("{e} (expected the summary.json drivelab run writes)"),
        )
    })
}

/// Ten significant digits: enough for every signal, and files stay diff-friendly.
fn round_sig(x: f64) -> f64 {
    if x == 0.0 || !x.is_finite() {
        return x;
    }
    let d = 10 - x.abs().log10().floor() as i32 - 1;
    if !(0..=300).contains(&d) {
        return x;
    }
    let k = 10f64.powi(d);
    (x * k).round() / k
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trace_round_trips_through_csv_and_write_is_atomic() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("sub/timeseries.csv");
        let tr = Trace {
            time: vec![0.0, 0.1],
            names: vec!["Vehicle_Speed_kmh".into()],
            columns: vec![vec![1.5, 2.25]],
        };
        write_trace_csv(&p, &tr).unwrap();
        assert_eq!(read_trace_csv(&p).unwrap(), tr);
        // No temporary files are left behind.
        let n = std::fs::read_dir(p.parent().unwrap()).unwrap().count();
        assert_eq!(n, 1);
    }
}
