//! A trace as Apache Parquet, for pandas / pyarrow / Polars / MATLAB users: one row group,
//! `time_s` then one required DOUBLE column per signal, the values exactly as recorded (the
//! CSV rounds to 10 significant digits; Parquet keeps every bit). Uncompressed, so any reader
//! opens it. Built with the `parquet` crate's column writer (no Arrow dependency).

use std::sync::Arc;

use drivelab_core::trace::Trace;
use parquet::basic::{Repetition, Type as Physical};
use parquet::data_type::DoubleType;
use parquet::file::properties::WriterProperties;
use parquet::file::writer::SerializedFileWriter;
use parquet::schema::types::Type;

use crate::error::IoError;

/// The key of the run id in a trace file's metadata.
pub const RUN_ID_KEY: &str = "drivelab.run_id";

fn err(e: parquet::errors::ParquetError) -> IoError {
    IoError::content("timeseries.parquet", e.to_string())
}

/// drivelab's writer properties: `created_by`, and `metadata` as key-value metadata.
pub(crate) fn properties(metadata: Option<Vec<(&str, String)>>) -> Arc<WriterProperties> {
    Arc::new(
        WriterProperties::builder()
            .set_created_by(format!("drivelab {}", env!("CARGO_PKG_VERSION")))
            .set_key_value_metadata(metadata.map(|kv| {
                kv.into_iter()
                    .map(|(k, v)| parquet::file::metadata::KeyValue::new(k.to_string(), v))
                    .collect()
            }))
            .build(),
    )
}

/// The trace as a Parquet file's bytes.
pub fn to_parquet(trace: &Trace) -> Result<Vec<u8>, IoError> {
    to_parquet_tagged(trace, None)
}

/// The trace as a Parquet file's bytes, with the run's id as key-value metadata
/// (`drivelab.run_id`) where given.
pub fn to_parquet_tagged(trace: &Trace, run_id: Option<&str>) -> Result<Vec<u8>, IoError> {
    let names = std::iter::once("time_s").chain(trace.names.iter().map(String::as_str));
    let fields = names
        .map(|n| {
            Type::primitive_type_builder(n, Physical::DOUBLE)
                .with_repetition(Repetition::REQUIRED)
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
    let props = properties(run_id.map(|id| vec![(RUN_ID_KEY, id.to_string())]));
    let mut out = Vec::new();
    let mut w = SerializedFileWriter::new(&mut out, schema, props).map_err(err)?;
    let mut rg = w.next_row_group().map_err(err)?;
    for col in std::iter::once(&trace.time).chain(trace.columns.iter()) {
        let mut c = rg
            .next_column()
            .map_err(err)?
            .ok_or_else(|| IoError::content("timeseries.parquet", "column count"))?;
        c.typed::<DoubleType>()
            .write_batch(col, None, None)
            .map_err(err)?;
        c.close().map_err(err)?;
    }
    rg.close().map_err(err)?;
    w.close().map_err(err)?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use parquet::file::reader::{FileReader, SerializedFileReader};
    use parquet::record::Field;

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
        let rows: Vec<Vec<f64>> = r
            .get_row_iter(None)
            .unwrap()
            .map(|row| {
                row.unwrap()
                    .get_column_iter()
                    .map(|(_, f)| match f {
                        Field::Double(x) => *x,
                        other => panic!("{other:?}"),
                    })
                    .collect()
            })
            .collect();
        assert_eq!(rows[1], vec![0.1, 1.0 / 3.0, 1.0]);
        assert_eq!(rows[2][1], 2.5e-17);
    }
}
