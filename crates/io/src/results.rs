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

/// A result being written is a hidden `.drivelab-<pid>-<start>-<random>.part` file beside its
/// final name (renamed into place when complete). A process killed while writing (kill -9, a
/// power cut) leaves its part file behind; the next write into the folder removes the part
/// files of processes that are gone.
const PART_PREFIX: &str = ".drivelab-";
const PART_SUFFIX: &str = ".part";

/// Removes the part files in `dir` whose writing process is gone (best effort).
fn remove_stale_parts(dir: &Path) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let name = e.file_name();
        let Some(rest) = name
            .to_str()
            .and_then(|n| n.strip_prefix(PART_PREFIX))
            .filter(|n| n.ends_with(PART_SUFFIX))
        else {
            continue;
        };
        let mut f = rest.split('-');
        let (Some(Ok(pid)), Some(Ok(start))) = (
            f.next().map(str::parse::<i64>),
            f.next().map(str::parse::<i64>),
        ) else {
            continue;
        };
        let start = (start != 0).then_some(start);
        if !crate::catalog::alive(pid, start) {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

/// A part file beside `path` (see [`PART_PREFIX`]), its folder created if missing.
pub(crate) fn part_file(path: &Path) -> Result<tempfile::NamedTempFile, IoError> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).map_err(fs_err(dir))?;
    remove_stale_parts(dir);
    let pid = std::process::id() as i64;
    let start = crate::catalog::process_start(pid).unwrap_or(0);
    tempfile::Builder::new()
        .prefix(&format!("{PART_PREFIX}{pid}-{start}-"))
        .suffix(PART_SUFFIX)
        .tempfile_in(dir)
        .map_err(fs_err(dir))
}

/// Puts a complete part file in place: synced, made an ordinary file, renamed over `path`.
pub(crate) fn persist_part(tmp: tempfile::NamedTempFile, path: &Path) -> Result<(), IoError> {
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

/// Writes `contents` to `path` atomically: to a part file in the same folder (see
/// [`PART_PREFIX`]), synced, then renamed over `path`.
pub fn write_atomic(
    path: &Path,
    contents: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<(), IoError> {
    let mut tmp = part_file(path)?;
    {
        let mut w = std::io::BufWriter::new(tmp.as_file_mut());
        contents(&mut w).map_err(fs_err(path))?;
        w.flush().map_err(fs_err(path))?;
    }
    persist_part(tmp, path)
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

/// Writes fixed-width rows of numbers as CSV under a header (the handling models' traces),
/// atomically, numbers in their shortest exact form.
pub fn write_rows_csv<const N: usize>(
    path: &Path,
    columns: &[&str; N],
    rows: &[[f64; N]],
) -> Result<(), IoError> {
    write_atomic(path, |w| {
        w.write_all(columns.join(",").as_bytes())?;
        w.write_all(b"\n")?;
        let mut buf = ryu::Buffer::new();
        for row in rows {
            for (j, v) in row.iter().enumerate() {
                if j > 0 {
                    w.write_all(b",")?;
                }
                w.write_all(buf.format(*v).as_bytes())?;
            }
            w.write_all(b"\n")?;
        }
        Ok(())
    })
}

/// Writes a trace as CSV: `time_s` then one column per signal.
pub fn write_trace_csv(path: &Path, trace: &Trace) -> Result<(), IoError> {
    write_atomic(path, |w| write_trace_csv_to(w, trace))
}

/// The CSV of [`write_trace_csv`] into `w`. The header goes through the csv writer (a name
/// may need quoting); a number never does, so the rows are formatted straight into the
/// output (the same bytes, without the per-field quoting scan).
pub fn write_trace_csv_to(w: &mut dyn Write, trace: &Trace) -> std::io::Result<()> {
    write_csv_header(w, &trace.names)?;
    let mut row = CsvRow::new(trace.columns.len());
    for i in 0..trace.len() {
        w.write_all(row.format(trace.time[i], trace.columns.iter().map(|c| c[i])))?;
    }
    Ok(())
}

/// The header line of a trace CSV: `time_s`, then the names (through the csv writer: a name
/// may need quoting).
pub(crate) fn write_csv_header(w: &mut dyn Write, names: &[String]) -> std::io::Result<()> {
    let mut c = csv::Writer::from_writer(&mut *w);
    let mut header = vec!["time_s".to_string()];
    header.extend(names.iter().cloned());
    c.write_record(&header)?;
    c.flush()?;
    Ok(())
}

/// One data line of a trace CSV, formatted into a reused buffer: a number never needs
/// quoting, so the cells go straight into the line (ten significant digits, [`Number`]).
pub(crate) struct CsvRow {
    num: Number,
    line: Vec<u8>,
}

impl CsvRow {
    pub(crate) fn new(columns: usize) -> Self {
        Self {
            num: Number::default(),
            line: Vec::with_capacity(32 * (columns + 1)),
        }
    }

    /// The line of the sample at `time` with these values, newline included.
    pub(crate) fn format(&mut self, time: f64, values: impl Iterator<Item = f64>) -> &[u8] {
        self.line.clear();
        self.line
            .extend_from_slice(self.num.format(round_sig(time)));
        for v in values {
            self.line.push(b',');
            self.line.extend_from_slice(self.num.format(round_sig(v)));
        }
        self.line.push(b'\n');
        &self.line
    }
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

/// A new run's id: its start (ms since the epoch) and the process, in hex — unique on a
/// machine, and sortable by time. Every file of the run carries it (`summary.json`'s
/// `run_id`, the Parquet trace's metadata, a comment line of `vehicle.toml`), and
/// `summary.json`, written last, lists each file's size ([`file_set`]).
pub fn new_run_id() -> String {
    let ms = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_millis());
    format!("{ms:x}-{:x}", std::process::id())
}

/// Starts writing a run's files into `dir`: removes its old `summary.json` (so a run killed
/// while writing leaves a folder without one, never new files beside an old summary) and
/// returns the new run's id. End with [`finish_run_files`].
pub fn begin_run_files(dir: &Path) -> Result<String, IoError> {
    let p = dir.join("summary.json");
    match std::fs::remove_file(&p) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
            return Err(IoError::Fs { path: p, source: e })
        }
        _ => {}
    }
    Ok(new_run_id())
}

/// Ends a run's files: writes `summary.json` last, with the run's id and the sizes of the
/// `files` written before it.
pub fn finish_run_files(
    dir: &Path,
    summary: &serde_json::Value,
    run_id: &str,
    files: &[&str],
) -> Result<(), IoError> {
    let mut json = summary.clone();
    json["run_id"] = run_id.into();
    json["files"] = file_set(dir, files);
    write_json(&dir.join("summary.json"), &json)
}

/// The `files` entry of a summary: each of the run's files in `dir` with its size in bytes.
pub fn file_set(dir: &Path, names: &[&str]) -> serde_json::Value {
    let mut m = serde_json::Map::new();
    for n in names {
        if let Ok(md) = std::fs::metadata(dir.join(n)) {
            m.insert((*n).into(), serde_json::json!({ "bytes": md.len() }));
        }
    }
    serde_json::Value::Object(m)
}

/// Refuses a run folder whose files are not the set its `summary.json` lists (a run killed
/// after renaming some files into place, beside an earlier run's summary).
pub fn check_file_set(dir: &Path, summary: &serde_json::Value) -> Result<(), IoError> {
    let Some(files) = summary.get("files").and_then(|f| f.as_object()) else {
        return Ok(()); // a run folder from before file sets
    };
    let id = summary
        .get("run_id")
        .and_then(|v| v.as_str())
        .unwrap_or("?");
    for (name, f) in files {
        let want = f.get("bytes").and_then(|b| b.as_u64());
        let p = dir.join(name);
        let have = std::fs::metadata(&p).ok().map(|m| m.len());
        if want != have {
            return Err(IoError::content(
                p.display().to_string(),
                format!(
                    "not the file run {id} wrote ({} bytes, summary.json lists {}): the folder mixes the files of two runs (one interrupted while writing?); run it again",
                    have.map_or("missing, 0".to_string(), |b| b.to_string()),
                    want.map_or("?".to_string(), |b| b.to_string())
                ),
            ));
        }
    }
    Ok(())
}

/// Reads the `summary.json` of a run folder.
pub fn read_summary(run_dir: &Path) -> Result<serde_json::Value, IoError> {
    let p = run_dir.join("summary.json");
    let text = std::fs::read_to_string(&p).map_err(|source| IoError::Fs {
        path: p.clone(),
        source,
    })?;
    let summary: serde_json::Value = serde_json::from_str(&text).map_err(|e| {
        IoError::content(
            p.display().to_string(),
            format!("{e} (expected the summary.json drivelab run writes)"),
        )
    })?;
    check_file_set(run_dir, &summary)?;
    Ok(summary)
}

/// Formats a number for a CSV cell without allocating: an integral value (|x| < 2⁵³) as an
/// integer (`3`, not `3.0`: gears, counts, flags), anything else as the shortest text that
/// reads back to the same `f64` (ryu). Display's output would be the same digits, ~5× slower
/// through `format!`, and an allocation per cell.
#[derive(Default)]
struct Number {
    float: ryu::Buffer,
    int: itoa::Buffer,
}

impl Number {
    fn format(&mut self, x: f64) -> &[u8] {
        if x.fract() == 0.0 && x.abs() < 9.007_199_254_740_992e15 {
            self.int.format(x as i64).as_bytes()
        } else {
            self.float.format(x).as_bytes()
        }
    }
}

/// Ten significant digits: enough for every signal, and files stay diff-friendly.
///
/// The digit count comes from `floor(log10 |x|)`; for the magnitudes signals have
/// (10⁻¹³ ≤ |x| < 10¹⁰) it is read off the binary exponent and a table of powers of ten
/// instead of a `log10` call, and the scale `10^d` (d ≤ 22) is exact in the table. Within a
/// relative 10⁻¹³ of a power of ten, where the two could disagree, and outside that range,
/// [`round_sig_exact`] decides: the result is the same number either way (a test compares
/// them).
#[inline]
fn round_sig(x: f64) -> f64 {
    /// 10⁻¹⁴ … 10¹⁰ (index `e + 14`).
    const BOUNDS: [f64; 25] = [
        1e-14, 1e-13, 1e-12, 1e-11, 1e-10, 1e-9, 1e-8, 1e-7, 1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 1e-1,
        1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10,
    ];
    /// 10⁰ … 10²² (all exact in binary).
    const SCALE: [f64; 23] = [
        1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
        1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
    ];
    let a = x.abs();
    if (1e-13..1e10).contains(&a) {
        // floor(b·log10 2) for the binary exponent b: the decade of `a` or the one below.
        let b = ((a.to_bits() >> 52) & 0x7ff) as i32 - 1023;
        let mut e = (b * 1233) >> 12;
        if a >= BOUNDS[(e + 15) as usize] {
            e += 1;
        }
        let (lo, hi) = (BOUNDS[(e + 14) as usize], BOUNDS[(e + 15) as usize]);
        if a > lo * (1.0 + 1e-13) && a < hi * (1.0 - 1e-13) {
            let k = SCALE[(9 - e) as usize];
            return (x * k).round() / k;
        }
    }
    round_sig_exact(x)
}

/// [`round_sig`] by its definition.
fn round_sig_exact(x: f64) -> f64 {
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

/// Every file a run writes into its folder (`run`, `hils`, `whtc`, `realtime`); what
/// [`remove_run_files`] removes.
pub const RUN_FILES: &[&str] = &[
    "summary.json",
    "timeseries.csv",
    "timeseries.parquet",
    "vecto_summary.csv",
    "vehicle.toml",
    "hils.json",
    "engine_profile_10hz.csv",
    "engine_profile_1hz.csv",
    "whtc.json",
    "whtc.html",
    "whtc_reference.csv",
];

/// Removes what a run wrote into `dir` — the [`RUN_FILES`] there, as plain files — and
/// then `dir` itself if that left it empty. Nothing else in it is touched: a run written
/// into a folder of other files (`--out` a vehicles folder) takes only its own files away.
/// Returns how many files it removed.
pub fn remove_run_files(dir: &Path) -> Result<usize, IoError> {
    let mut n = 0;
    for f in RUN_FILES {
        let p = dir.join(f);
        match std::fs::symlink_metadata(&p) {
            Ok(m) if m.file_type().is_file() => {
                std::fs::remove_file(&p).map_err(fs_err(&p))?;
                n += 1;
            }
            _ => {}
        }
    }
    // Only an empty folder goes (remove_dir refuses any other).
    let _ = std::fs::remove_dir(dir);
    Ok(n)
}

/// A name (a vehicle's, a cycle's) made one safe folder-name component: letters, digits, `-`,
/// `_` and inner `.` kept, every other character (a `/`, `\\`, a space, a control character)
/// `_`, no leading `.`; never empty. So `../../x` or `/etc` cannot lead a run's output
/// folder out of the workspace.
pub fn folder_name(name: &str) -> String {
    let mapped: String = name
        .chars()
        .take(80)
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.') {
                c
            } else {
                '_'
            }
        })
        .collect();
    let trimmed = mapped.trim_start_matches('.');
    if trimmed.is_empty() {
        "_".to_string()
    } else {
        trimmed.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The table path of `round_sig` gives the definition's number, bit for bit: on random
    /// magnitudes over the whole range, both signs, and on every power of ten's neighbours.
    #[test]
    fn ten_digit_rounding_matches_its_definition() {
        let same = |x: f64| {
            let (a, b) = (round_sig(x), round_sig_exact(x));
            assert!(a.to_bits() == b.to_bits(), "{x:e}: {a:e} against {b:e}");
        };
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed
        };
        for _ in 0..400_000 {
            let r = next();
            // A decade from 10⁻¹⁶ to 10¹², a mantissa, a sign.
            let e = (r % 29) as i32 - 16;
            let m = 1.0 + ((r >> 8) as f64 / (1u64 << 56) as f64) * 9.0;
            let x = m * 10f64.powi(e);
            same(x);
            same(-x);
            same(x.round());
        }
        for e in -16..=12 {
            let p = 10f64.powi(e);
            let mut lo = p;
            let mut hi = p;
            for _ in 0..2_000 {
                same(lo);
                same(hi);
                lo = f64::from_bits(lo.to_bits() - 1);
                hi = f64::from_bits(hi.to_bits() + 1);
            }
            for k in 1..2_000 {
                same(p * (1.0 + k as f64 * 1e-16));
                same(p * (1.0 - k as f64 * 1e-16));
            }
        }
        for x in [
            0.0,
            -0.0,
            f64::NAN,
            f64::INFINITY,
            1e-300,
            5e-324,
            1e308,
            123456789.04,
        ] {
            let (a, b) = (round_sig(x), round_sig_exact(x));
            assert!(
                a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()),
                "{x:e}"
            );
        }
    }

    /// Every finite number's CSV text reads back to the same value; integral values are
    /// written as integers.
    #[test]
    fn csv_numbers_read_back_exactly() {
        use proptest::prelude::*;
        let mut n = Number::default();
        for (x, want) in [
            (3.0, "3"),
            (-2.0, "-2"),
            (0.0, "0"),
            (0.5, "0.5"),
            (1e300, "1e300"),
        ] {
            assert_eq!(std::str::from_utf8(n.format(x)).unwrap(), want);
        }
        proptest!(ProptestConfig::with_cases(20_000), |(bits in any::<u64>())| {
            let x = f64::from_bits(bits);
            prop_assume!(x.is_finite());
            let mut n = Number::default();
            let text = std::str::from_utf8(n.format(x)).unwrap().to_string();
            let back: f64 = text.parse().unwrap();
            prop_assert_eq!(back, x, "{} → {}", x, text);
        });
    }

    /// Written and read back, a trace is the same to ten significant digits.
    #[test]
    fn trace_csv_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let tr = Trace {
            time: vec![0.0, 0.1, 0.2],
            names: vec!["a".into(), "b c".into()],
            columns: vec![vec![1.0, -2.5, 1.234_567_890_123], vec![1e-9, 3.0e7, 0.0]],
        };
        let p = dir.path().join("t.csv");
        write_trace_csv(&p, &tr).unwrap();
        let back = read_trace_csv(&p).unwrap();
        assert_eq!(back.names, tr.names);
        assert_eq!(back.time, tr.time);
        assert_eq!(back.columns[0], vec![1.0, -2.5, 1.234_567_89]);
        assert_eq!(back.columns[1], tr.columns[1]);
    }

    /// A part file of a process that is gone (killed while writing) is removed by the next
    /// write into its folder; one of a live process is left alone; finished writes leave none.
    #[test]
    fn stale_part_files_are_removed() {
        let dir = tempfile::tempdir().unwrap();
        let mut child = std::process::Command::new("true").spawn().unwrap();
        let dead = child.id();
        child.wait().unwrap();
        let me = std::process::id() as i64;
        let mine = crate::catalog::process_start(me).unwrap();
        let stale = dir.path().join(format!(".drivelab-{dead}-0-x1.part"));
        let live = dir.path().join(format!(".drivelab-{me}-{mine}-x2.part"));
        let other = dir.path().join("notes.part");
        for f in [&stale, &live, &other] {
            std::fs::write(f, "half").unwrap();
        }
        write_atomic(&dir.path().join("summary.json"), |w| w.write_all(b"{}")).unwrap();
        assert!(!stale.exists() && live.exists() && other.exists());
        let left: Vec<String> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.ends_with(".part"))
            .collect();
        assert_eq!(left.len(), 2, "{left:?}");
    }

    /// A run's files go, other files stay, and the folder only goes when it is empty.
    #[test]
    fn removing_a_run_takes_only_its_own_files() {
        let ws = tempfile::tempdir().unwrap();
        let shared = ws.path().join("vehicles");
        std::fs::create_dir_all(shared.join("sub")).unwrap();
        for f in ["summary.json", "timeseries.csv", "my-bus.toml"] {
            std::fs::write(shared.join(f), "x").unwrap();
        }
        assert_eq!(remove_run_files(&shared).unwrap(), 2);
        assert!(shared.join("my-bus.toml").is_file() && shared.join("sub").is_dir());
        assert!(!shared.join("summary.json").exists());
        let own = ws.path().join("run");
        std::fs::create_dir(&own).unwrap();
        for f in RUN_FILES {
            std::fs::write(own.join(f), "x").unwrap();
        }
        assert_eq!(remove_run_files(&own).unwrap(), RUN_FILES.len());
        assert!(!own.exists());
    }

    /// Whatever the name, the folder is one component inside its parent.
    #[test]
    fn folder_names_stay_one_component() {
        for (name, want) in [
            ("city-bus", "city-bus"),
            ("../../../../x", "_.._.._.._x"),
            ("/etc/passwd", "_etc_passwd"),
            ("..", "_"),
            ("", "_"),
            ("a b\tc", "a_b_c"),
            ("bus v1.2", "bus_v1.2"),
        ] {
            let f = folder_name(name);
            assert_eq!(f, want, "{name:?}");
            let p = std::path::Path::new("ws").join(&f);
            assert_eq!(p.parent(), Some(std::path::Path::new("ws")), "{name:?}");
            assert_eq!(p.components().count(), 2, "{name:?}");
        }
    }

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
