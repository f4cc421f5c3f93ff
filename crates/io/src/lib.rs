//! # drivelab-io
//!
//! The only crate that touches files: vehicle files (TOML), drive cycles (CSV), the presets and
//! cycles embedded in the binary, and the result files of a run.
//!
//! **Key design decision:** every error that leaves this crate names the file, the line or the
//! field, the offending value and what was expected; nothing here panics on user data. Results
//! are written to a temporary file in the target folder and renamed into place, so a reader
//! never sees a half-written result.

pub mod car_file;
pub mod catalog;
pub mod cycle_csv;
pub mod embedded;
pub mod engine_cycle_csv;
pub mod error;
pub mod fastsim;
pub mod identify_file;
pub mod measurement;
pub mod mission_csv;
pub mod optimize_file;
pub mod results;
pub mod scenario_file;
pub mod study_file;
pub mod table_file;
pub mod time_table;
pub mod trace_info;
pub mod trace_mdf;
pub mod trace_parquet;
pub mod trace_stream;
pub mod vecto;
pub mod vehicle_file;
pub mod vehicle_settings;

pub use error::IoError;
