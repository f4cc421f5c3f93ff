//! A trace as Apache Parquet, for pandas / pyarrow / Polars / MATLAB users: one row group,
//! `time_s` then one required column per signal, the values exactly as recorded (the CSV
//! rounds to 10 significant digits; Parquet keeps every bit).
//!
//! # Columns and what they say
//! - A signal that counts (dimensionless or boolean in the registry: gears, modes, states,
//!   flags) whose every sample is whole is an `INT32` column (logical type `INT(32, signed)`),
//!   dictionary- and run-length-encoded: a gear column of a 1 h run is a few hundred bytes.
//! - Every other signal is a `DOUBLE` column with `BYTE_STREAM_SPLIT` encoding (the bytes of
//!   equal significance stored together, which is what lets a compressor find the repetition
//!   in slowly varying floats).
//! - Pages are Snappy-compressed (pure Rust; pyarrow, Polars, DuckDB and MATLAB read it).
//! - Each column's unit and description are its **field metadata** (`unit`, `description`),
//!   stored as Arrow readers expect them: the Arrow schema, IPC-encoded, under
//!   `ARROW:schema` (`pyarrow.parquet.read_schema(f).field("Engine_Speed_rpm").metadata`).
//! - The run's properties (run id, vehicle, scenario, cycle, mode, step, each `--set`) are the
//!   file's key-value metadata as `drivelab.<key>`, and the Arrow schema's metadata.
//!
//! Built with the `parquet` crate's column writer; the `arrow` feature serves only to encode
//! the schema (no record batches are built).

use std::collections::HashMap;
use std::sync::Arc;

use arrow_schema::{DataType, Field, Schema};
use drivelab_core::trace::Trace;
use parquet::basic::{Compression, Encoding, IntType, LogicalType, Repetition, Type as Physical};
use parquet::data_type::{DoubleType, Int32Type};
use parquet::file::properties::WriterProperties;
use parquet::file::writer::SerializedFileWriter;
use parquet::schema::types::{ColumnPath, Type};

use crate::error::IoError;
use crate::trace_info::whole;
pub use crate::trace_info::ChannelInfo;

/// The key of the run id in a trace file's metadata.
pub const RUN_ID_KEY: &str = "drivelab.run_id";

fn err(e: parquet::errors::ParquetError) -> IoError {
    IoError::content("timeseries.parquet", e.to_string())
}

/// drivelab's writer properties: `created_by`, and `metadata` as key-value metadata.
pub(crate) fn properties(metadata: Option<Vec<(&str, String)>>) -> Arc<WriterProperties> {
    Arc::new(
        WriterProperties::builder()
            .set_created_by(created_by())
            .set_key_value_metadata(metadata.map(|kv| {
                kv.into_iter()
                    .map(|(k, v)| parquet::file::metadata::KeyValue::new(k.to_string(), v))
                    .collect()
            }))
            .build(),
    )
}

fn created_by() -> String {
    format!("drivelab {}", env!("CARGO_PKG_VERSION"))
}

/// The trace as a Parquet file's bytes, with no units and no run properties (every signal
/// a `DOUBLE`).
pub fn to_parquet(trace: &Trace) -> Result<Vec<u8>, IoError> {
    to_parquet_described(trace, &vec![ChannelInfo::default(); trace.names.len()], &[])
}

/// One column of the file: its name, whether it is written as integers, unit, description.
struct Column<'a> {
    name: &'a str,
    values: &'a [f64],
    integer: bool,
    unit: &'a str,
    description: &'a str,
}

/// The trace as a Parquet file's bytes: `info` is one entry per signal (the trace's order),
/// `run` the run's properties (see the module doc).
pub fn to_parquet_described(
    trace: &Trace,
    info: &[ChannelInfo],
    run: &[(String, String)],
) -> Result<Vec<u8>, IoError> {
    encode_columns(trace, info)?.finish(run)
}

/// A trace's columns encoded into its Parquet file, the footer not yet written: the run's
/// properties, known only once the run is summarised, go into it at
/// [`EncodedTrace::finish`] (so the columns can be encoded while the summary is made). The
/// file is the one [`to_parquet_described`] writes, byte for byte.
pub struct EncodedTrace {
    w: SerializedFileWriter<Vec<u8>>,
    /// The Arrow fields (units, descriptions) of the `ARROW:schema` entry.
    fields: Vec<Field>,
}

/// Encodes `trace`'s columns (see [`EncodedTrace`]); `info` as for [`to_parquet_described`].
pub fn encode_columns(trace: &Trace, info: &[ChannelInfo]) -> Result<EncodedTrace, IoError> {
    if info.len() != trace.names.len() {
        return Err(IoError::content(
            "timeseries.parquet",
            format!(
                "{} channel descriptions for {} signals",
                info.len(),
                trace.names.len()
            ),
        ));
    }
    let columns: Vec<Column> = std::iter::once(Column {
        name: "time_s",
        values: &trace.time,
        integer: false,
        unit: "s",
        description: "time since the start of the run",
    })
    .chain(
        trace
            .names
            .iter()
            .zip(&trace.columns)
            .zip(info)
            .map(|((name, values), i)| Column {
                name,
                values,
                integer: i.countable && whole(values),
                unit: &i.unit,
                description: &i.comment,
            }),
    )
    .collect();
    let fields = columns
        .iter()
        .map(|c| {
            let b = if c.integer {
                Type::primitive_type_builder(c.name, Physical::INT32).with_logical_type(Some(
                    LogicalType::Integer(IntType {
                        bit_width: 32,
                        is_signed: true,
                    }),
                ))
            } else {
                Type::primitive_type_builder(c.name, Physical::DOUBLE)
            };
            b.with_repetition(Repetition::REQUIRED)
                .build()
                .map(Arc::new)
        })
        .collect::<Result<Vec<_>, _>>()
        .map_err(err)?;
    let schema = Arc::new(
        Type::group_type_builder("drivelab_trace")
            .with_fields(fields)
            .build()
            .map_err(err)?,
    );
    let fields: Vec<Field> = columns
        .iter()
        .map(|c| {
            let mut m = HashMap::new();
            if !c.unit.is_empty() {
                m.insert("unit".to_string(), c.unit.to_string());
            }
            if !c.description.is_empty() {
                m.insert("description".to_string(), c.description.to_string());
            }
            let t = if c.integer {
                DataType::Int32
            } else {
                DataType::Float64
            };
            Field::new(c.name, t, false).with_metadata(m)
        })
        .collect();
    let mut props = WriterProperties::builder()
        .set_created_by(created_by())
        .set_compression(Compression::SNAPPY);
    for c in columns.iter().filter(|c| !c.integer) {
        let path = ColumnPath::from(c.name);
        props = props
            .set_column_dictionary_enabled(path.clone(), false)
            .set_column_encoding(path, Encoding::BYTE_STREAM_SPLIT);
    }
    let mut w =
        SerializedFileWriter::new(Vec::new(), schema, Arc::new(props.build())).map_err(err)?;
    let mut rg = w.next_row_group().map_err(err)?;
    let mut ints: Vec<i32> = Vec::new();
    for c in &columns {
        let mut cw = rg
            .next_column()
            .map_err(err)?
            .ok_or_else(|| IoError::content("timeseries.parquet", "column count"))?;
        if c.integer {
            ints.clear();
            // Whole and within i32 (checked above): the cast is exact.
            ints.extend(c.values.iter().map(|&v| v as i32));
            cw.typed::<Int32Type>()
                .write_batch(&ints, None, None)
                .map_err(err)?;
        } else {
            cw.typed::<DoubleType>()
                .write_batch(c.values, None, None)
                .map_err(err)?;
        }
        cw.close().map_err(err)?;
    }
    rg.close().map_err(err)?;
    Ok(EncodedTrace { w, fields })
}

impl EncodedTrace {
    /// Writes the footer with the run's properties (`drivelab.<key>`, then the Arrow schema
    /// with them as its metadata) and hands back the file.
    pub fn finish(mut self, run: &[(String, String)]) -> Result<Vec<u8>, IoError> {
        for (k, v) in run {
            self.w
                .append_key_value_metadata(parquet::file::metadata::KeyValue::new(
                    format!("drivelab.{k}"),
                    v.clone(),
                ));
        }
        let arrow = Schema::new(self.fields)
            .with_metadata(run.iter().cloned().collect::<HashMap<String, String>>());
        self.w
            .append_key_value_metadata(parquet::file::metadata::KeyValue::new(
                "ARROW:schema".to_string(),
                parquet::arrow::encode_arrow_schema(&arrow),
            ));
        self.w.into_inner().map_err(err)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use parquet::file::reader::{FileReader, SerializedFileReader};
    use parquet::record::Field;

    /// Every row of a file, doubles and integers as `f64`.
    fn rows(r: &SerializedFileReader<bytes::Bytes>) -> Vec<Vec<f64>> {
        r.get_row_iter(None)
            .unwrap()
            .map(|row| {
                row.unwrap()
                    .get_column_iter()
                    .map(|(_, f)| match f {
                        Field::Double(x) => *x,
                        Field::Int(x) => f64::from(*x),
                        other => panic!("{other:?}"),
                    })
                    .collect()
            })
            .collect()
    }

    #[test]
    fn every_value_comes_back_bit_for_bit() {
        let tr = Trace {
            time: vec![0.0, 0.1, 0.2],
            names: vec!["Vehicle_Speed_kmh".into(), "Gearbox_Gear_1".into()],
            columns: vec![vec![0.0, 1.0 / 3.0, 2.5e-17], vec![1.0, 1.0, 2.0]],
        };
        let bytes = to_parquet(&tr).unwrap();
        assert_eq!(&bytes[..4], b"PAR1");
        let r = SerializedFileReader::new(bytes::Bytes::from(bytes)).unwrap();
        assert_eq!(r.metadata().file_metadata().num_rows(), 3);
        let rows = rows(&r);
        assert_eq!(rows[1], vec![0.1, 1.0 / 3.0, 1.0]);
        assert_eq!(rows[2][1], 2.5e-17);
    }

    #[test]
    fn counts_are_integers_and_every_column_carries_its_unit() {
        let tr = Trace {
            time: vec![0.0, 0.1, 0.2],
            names: vec![
                "Vehicle_Speed_kmh".into(),
                "Gearbox_Gear_1".into(),
                "Hcu_Share".into(),
            ],
            columns: vec![
                vec![0.0, 1.0 / 3.0, 2.5e-17],
                vec![1.0, 1.0, 2.0],
                vec![0.5, 1.0, 0.0],
            ],
        };
        let count = |unit: &str, comment: &str| ChannelInfo {
            unit: unit.into(),
            comment: comment.into(),
            countable: unit.is_empty(),
        };
        let info = [
            count("km/h", "vehicle speed"),
            count("", "engaged gear"),
            // Countable but not whole: stays a float.
            count("", "a share"),
        ];
        let run = [("vehicle".to_string(), "city-bus".to_string())];
        let bytes = to_parquet_described(&tr, &info, &run).unwrap();
        let r = SerializedFileReader::new(bytes::Bytes::from(bytes)).unwrap();
        let meta = r.metadata();
        let types: Vec<Physical> = meta
            .file_metadata()
            .schema_descr()
            .columns()
            .iter()
            .map(|c| c.physical_type())
            .collect();
        use Physical::{DOUBLE, INT32};
        assert_eq!(types, vec![DOUBLE, DOUBLE, INT32, DOUBLE]);
        let kv = meta.file_metadata().key_value_metadata().unwrap();
        let get = |k: &str| kv.iter().find(|e| e.key == k).and_then(|e| e.value.clone());
        assert_eq!(get("drivelab.vehicle").as_deref(), Some("city-bus"));
        let arrow =
            parquet::arrow::parquet_to_arrow_schema(meta.file_metadata().schema_descr(), Some(kv))
                .unwrap();
        let f = arrow.field_with_name("Vehicle_Speed_kmh").unwrap();
        assert_eq!(f.metadata().get("unit").map(String::as_str), Some("km/h"));
        assert_eq!(
            arrow.field_with_name("Gearbox_Gear_1").unwrap().data_type(),
            &DataType::Int32
        );
        assert_eq!(
            arrow.metadata().get("vehicle").map(String::as_str),
            Some("city-bus")
        );
        let rows = rows(&r);
        assert_eq!(rows[1], vec![0.1, 1.0 / 3.0, 1.0, 1.0]);
        assert_eq!(rows[2], vec![0.2, 2.5e-17, 2.0, 0.0]);
        let wrong = to_parquet_described(&tr, &info[..2], &run)
            .unwrap_err()
            .to_string();
        assert!(
            wrong.contains("2 channel descriptions for 3 signals"),
            "{wrong}"
        );
    }
}
