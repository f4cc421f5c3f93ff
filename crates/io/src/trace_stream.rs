//! `timeseries.csv` written while the run is still simulating.
//!
//! Formatting numbers as text is the dearest part of a run's outputs (at 10 Hz it costs a
//! fifth of a city-bus run's simulation). A [`CsvStream`] takes the rows a recorder has added
//! since it last looked, in blocks, and a second thread formats them into a part file beside
//! the CSV's final name while the simulation goes on; when the run ends only the last block
//! is left, and the complete part file is renamed into place (the atomic write of
//! [`crate::results`]). The bytes are exactly those of [`crate::results::write_trace_csv`].
//!
//! **Key decisions.**
//! * Rows travel as row-major copies through a bounded channel: the recorder's columns are
//!   never shared with the writer, and a writer that falls behind (every model step
//!   recorded) holds the simulation back rather than queueing the whole run in memory.
//! * A stream that cannot match the final trace — rows it had sent were dropped again (a
//!   snapshot restored), the signals differ, or its thread failed — is abandoned: its part
//!   file is removed and [`CsvStream::finish`] writes the trace in one go. A stream dropped
//!   without `finish` (the run failed) removes its part file and leaves no result behind.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{sync_channel, SyncSender};
use std::thread::JoinHandle;

use drivelab_core::trace::Trace;

use crate::error::IoError;
use crate::results::{self, CsvRow};

/// Rows a block holds before it is sent (fewer only for the last one).
const BLOCK_ROWS: usize = 256;
/// Blocks queued before the simulation waits for the writer.
const QUEUE: usize = 8;

type Worker = JoinHandle<Result<tempfile::NamedTempFile, IoError>>;

/// A trace CSV being written as the trace grows (see the module doc).
pub struct CsvStream {
    path: PathBuf,
    /// The stream's signals, once started (the first trace it saw).
    names: Option<Vec<String>>,
    tx: Option<SyncSender<Vec<f64>>>,
    worker: Option<Worker>,
    /// Rows sent so far.
    sent: usize,
    /// Set when the stream can no longer give the final trace's file.
    abandoned: bool,
    /// The folders the stream created for its part file, deepest first (removed again, if
    /// still empty, when the run ends without results).
    created_dirs: Vec<PathBuf>,
}

impl CsvStream {
    /// A stream to `path`; it starts with the first rows it is fed.
    pub fn new(path: &Path) -> Self {
        Self {
            path: path.to_path_buf(),
            names: None,
            tx: None,
            worker: None,
            sent: 0,
            abandoned: false,
            created_dirs: Vec::new(),
        }
    }

    /// Hands the rows `trace` gained since the last call to the writer, a block at a time.
    pub fn feed(&mut self, trace: &Trace) {
        self.send(trace, BLOCK_ROWS);
    }

    /// Writes the rest of `trace` and puts the file in place (or, for an abandoned stream,
    /// writes `trace` whole).
    pub fn finish(mut self, trace: &Trace) -> Result<(), IoError> {
        self.created_dirs.clear();
        self.send(trace, 1);
        if !self.abandoned && self.names.as_deref() == Some(trace.names.as_slice()) {
            self.tx = None;
            if let Some(w) = self.worker.take() {
                if let Ok(Ok(tmp)) = w.join() {
                    return results::persist_part(tmp, &self.path);
                }
            }
        }
        self.stop();
        results::write_trace_csv(&self.path, trace)
    }

    /// Sends the new rows if at least `min` of them are waiting.
    fn send(&mut self, trace: &Trace, min: usize) {
        if self.abandoned {
            return;
        }
        let len = trace.len();
        if len < self.sent {
            return self.abandon();
        }
        if len - self.sent < min {
            return;
        }
        if self.names.as_ref().is_some_and(|n| *n != trace.names) {
            return self.abandon();
        }
        if self.names.is_none() && !self.start(&trace.names) {
            return self.abandon();
        }
        let width = trace.columns.len() + 1;
        let mut block = Vec::with_capacity((len - self.sent) * width);
        for i in self.sent..len {
            block.push(trace.time[i]);
            block.extend(trace.columns.iter().map(|c| c[i]));
        }
        let delivered = self.tx.as_ref().is_some_and(|tx| tx.send(block).is_ok());
        if !delivered {
            return self.abandon();
        }
        self.sent = len;
    }

    /// Opens the part file and starts the writer; false if the file cannot be made.
    fn start(&mut self, names: &[String]) -> bool {
        if let Some(dir) = self.path.parent() {
            self.created_dirs = dir
                .ancestors()
                .take_while(|d| !d.as_os_str().is_empty() && !d.exists())
                .map(Path::to_path_buf)
                .collect();
        }
        let Ok(mut tmp) = results::part_file(&self.path) else {
            return false;
        };
        let (tx, rx) = sync_channel::<Vec<f64>>(QUEUE);
        let path = self.path.clone();
        let header = names.to_vec();
        let spawned = std::thread::Builder::new()
            .name("timeseries.csv".into())
            .spawn(move || {
                let fs = |source| IoError::Fs {
                    path: path.clone(),
                    source,
                };
                {
                    let mut w = std::io::BufWriter::new(tmp.as_file_mut());
                    results::write_csv_header(&mut w, &header).map_err(fs)?;
                    let width = header.len() + 1;
                    let mut row = CsvRow::new(header.len());
                    for block in rx {
                        for r in block.chunks_exact(width) {
                            w.write_all(row.format(r[0], r[1..].iter().copied()))
                                .map_err(fs)?;
                        }
                    }
                    w.flush().map_err(fs)?;
                }
                Ok(tmp)
            });
        match spawned {
            Ok(worker) => {
                self.names = Some(names.to_vec());
                self.tx = Some(tx);
                self.worker = Some(worker);
                true
            }
            Err(_) => false,
        }
    }

    fn abandon(&mut self) {
        self.abandoned = true;
        self.stop();
    }

    /// Ends the writer; its part file is removed.
    fn stop(&mut self) {
        self.tx = None;
        if let Some(w) = self.worker.take() {
            let _ = w.join();
        }
    }
}

impl Drop for CsvStream {
    fn drop(&mut self) {
        self.stop();
        // Only while empty: nothing but the removed part file was ever in them.
        for d in std::mem::take(&mut self.created_dirs) {
            if std::fs::remove_dir(d).is_err() {
                break;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn trace(rows: usize, names: &[&str]) -> Trace {
        Trace {
            time: (0..rows).map(|i| i as f64 * 0.1).collect(),
            names: names.iter().map(|s| s.to_string()).collect(),
            columns: (0..names.len())
                .map(|c| {
                    (0..rows)
                        .map(|i| (i as f64 * 0.37 + c as f64).sin() * 10f64.powi(c as i32 - 2))
                        .collect()
                })
                .collect(),
        }
    }

    fn grown(full: &Trace, rows: usize) -> Trace {
        Trace {
            time: full.time[..rows].to_vec(),
            names: full.names.clone(),
            columns: full.columns.iter().map(|c| c[..rows].to_vec()).collect(),
        }
    }

    fn parts(dir: &Path) -> usize {
        std::fs::read_dir(dir)
            .unwrap()
            .flatten()
            .filter(|e| e.file_name().to_string_lossy().ends_with(".part"))
            .count()
    }

    #[test]
    fn streamed_file_is_the_batch_file_byte_for_byte() {
        let dir = tempfile::tempdir().unwrap();
        let full = trace(2_000, &["a", "b,quoted", "gear"]);
        let mut s = CsvStream::new(&dir.path().join("streamed.csv"));
        // Irregular growth: blocks cut at every size, one step at a time near the end.
        for rows in [0, 1, 7, 300, 301, 900, 1_500, 1_999] {
            s.feed(&grown(&full, rows));
        }
        s.finish(&full).unwrap();
        results::write_trace_csv(&dir.path().join("batch.csv"), &full).unwrap();
        let a = std::fs::read(dir.path().join("streamed.csv")).unwrap();
        let b = std::fs::read(dir.path().join("batch.csv")).unwrap();
        assert_eq!(a, b);
        assert_eq!(parts(dir.path()), 0);
    }

    #[test]
    fn dropped_rows_fall_back_to_the_whole_trace() {
        let dir = tempfile::tempdir().unwrap();
        let full = trace(1_000, &["x"]);
        let path = dir.path().join("t.csv");
        let mut s = CsvStream::new(&path);
        s.feed(&grown(&full, 800));
        // A snapshot restored: the trace lost rows the stream had sent.
        let shorter = grown(&full, 500);
        s.feed(&shorter);
        s.finish(&shorter).unwrap();
        let b = dir.path().join("b.csv");
        results::write_trace_csv(&b, &shorter).unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), std::fs::read(&b).unwrap());
        assert_eq!(parts(dir.path()), 0);
    }

    #[test]
    fn a_failed_run_leaves_no_file() {
        let dir = tempfile::tempdir().unwrap();
        let full = trace(1_000, &["x", "y"]);
        let path = dir.path().join("t.csv");
        let mut s = CsvStream::new(&path);
        s.feed(&full);
        assert_eq!(parts(dir.path()), 1);
        drop(s);
        assert!(!path.exists());
        assert_eq!(parts(dir.path()), 0);
        // A folder the stream made for the run is gone with it.
        let out = dir.path().join("new/run");
        let mut s = CsvStream::new(&out.join("timeseries.csv"));
        s.feed(&full);
        assert!(out.is_dir());
        drop(s);
        assert!(!dir.path().join("new").exists());
    }
}
