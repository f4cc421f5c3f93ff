//! A table of results (one row per run of a study: its inputs, status and metrics) as CSV and
//! as Parquet.
//!
//! Numeric columns may have missing cells (a failed variant has no metrics): an empty CSV
//! cell, a null in Parquet (an OPTIONAL DOUBLE column). Text columns are UTF-8 strings
//! (Parquet BYTE_ARRAY with the STRING logical type). Numbers in the CSV are written in the
//! shortest form that reads back to the same `f64`; the Parquet file keeps every bit.

use std::sync::Arc;

use parquet::basic::{LogicalType, Repetition, Type as Physical};
use parquet::data_type::{ByteArray, ByteArrayType, DoubleType};
use parquet::file::writer::SerializedFileWriter;
use parquet::schema::types::Type;

use crate::error::IoError;

/// One column's cells.
#[derive(Debug, Clone, PartialEq)]
pub enum Cells {
    Number(Vec<Option<f64>>),
    Text(Vec<String>),
}

impl Cells {
    fn len(&self) -> usize {
        match self {
            Cells::Number(v) => v.len(),
            Cells::Text(v) => v.len(),
        }
    }
}

/// A table: named columns of equal length.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Table {
    pub columns: Vec<(String, Cells)>,
}

impl Table {
    /// Rows (the first column's length).
    pub fn rows(&self) -> usize {
        self.columns.first().map_or(0, |(_, c)| c.len())
    }

    fn check(&self, what: &str) -> Result<(), IoError> {
        let n = self.rows();
        match self.columns.iter().find(|(_, c)| c.len() != n) {
            Some((name, c)) => Err(IoError::content(
                what,
                format!("column {name} has {} rows, expected {n}", c.len()),
            )),
            None => Ok(()),
        }
    }

    /// The table as CSV text: a header row, then one row per record.
    pub fn to_csv(&self) -> Result<String, IoError> {
        self.check("table.csv")?;
        let mut w = csv::Writer::from_writer(Vec::new());
        let bad = |e: csv::Error| IoError::content("table.csv", e.to_string());
        w.write_record(self.columns.iter().map(|(n, _)| n.as_str()))
            .map_err(bad)?;
        let mut buf = ryu::Buffer::new();
        for r in 0..self.rows() {
            for (_, c) in &self.columns {
                match c {
                    Cells::Number(v) => match v[r] {
                        Some(x) if x.is_finite() && x.fract() == 0.0 && x.abs() < 1e15 => {
                            w.write_field(format!("{}", x as i64)).map_err(bad)?
                        }
                        Some(x) => w.write_field(buf.format(x)).map_err(bad)?,
                        None => w.write_field("").map_err(bad)?,
                    },
                    Cells::Text(v) => w.write_field(&v[r]).map_err(bad)?,
                }
            }
            w.write_record(None::<&[u8]>).map_err(bad)?;
        }
        let bytes = w
            .into_inner()
            .map_err(|e| IoError::content("table.csv", e.to_string()))?;
        String::from_utf8(bytes).map_err(|e| IoError::content("table.csv", e.to_string()))
    }

    /// The table as a Parquet file's bytes (one row group), with `metadata` as key-value
    /// metadata.
    pub fn to_parquet(&self, metadata: &[(&str, String)]) -> Result<Vec<u8>, IoError> {
        self.check("table.parquet")?;
        let err =
            |e: parquet::errors::ParquetError| IoError::content("table.parquet", e.to_string());
        let fields = self
            .columns
            .iter()
            .map(|(name, c)| match c {
                Cells::Number(_) => Type::primitive_type_builder(name, Physical::DOUBLE)
                    .with_repetition(Repetition::OPTIONAL)
                    .build()
                    .map(Arc::new),
                Cells::Text(_) => Type::primitive_type_builder(name, Physical::BYTE_ARRAY)
                    .with_repetition(Repetition::REQUIRED)
                    .with_logical_type(Some(LogicalType::String))
                    .build()
                    .map(Arc::new),
            })
            .collect::<Result<Vec<_>, _>>()
            .map_err(err)?;
        let schema = Arc::new(
            Type::group_type_builder("drivelab_table")
                .with_fields(fields)
                .build()
                .map_err(err)?,
        );
        let props = crate::trace_parquet::properties(
            (!metadata.is_empty()).then(|| metadata.iter().map(|(k, v)| (*k, v.clone())).collect()),
        );
        let mut out = Vec::new();
        let mut w = SerializedFileWriter::new(&mut out, schema, props).map_err(err)?;
        let mut rg = w.next_row_group().map_err(err)?;
        for (name, cells) in &self.columns {
            let mut c = rg
                .next_column()
                .map_err(err)?
                .ok_or_else(|| IoError::content("table.parquet", format!("column {name}")))?;
            match cells {
                Cells::Number(v) => {
                    let values: Vec<f64> = v.iter().flatten().copied().collect();
                    let def: Vec<i16> = v.iter().map(|x| i16::from(x.is_some())).collect();
                    c.typed::<DoubleType>()
                        .write_batch(&values, Some(&def), None)
                        .map_err(err)?;
                }
                Cells::Text(v) => {
                    let values: Vec<ByteArray> =
                        v.iter().map(|s| ByteArray::from(s.as_str())).collect();
                    c.typed::<ByteArrayType>()
                        .write_batch(&values, None, None)
                        .map_err(err)?;
                }
            }
            c.close().map_err(err)?;
        }
        rg.close().map_err(err)?;
        w.close().map_err(err)?;
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use parquet::file::reader::{FileReader, SerializedFileReader};
    use parquet::record::Field;

    fn table() -> Table {
        Table {
            columns: vec![
                ("variant".into(), Cells::Number(vec![Some(0.0), Some(1.0)])),
                (
                    "status".into(),
                    Cells::Text(vec!["done".into(), "failed, \"x\"".into()]),
                ),
                ("fuel".into(), Cells::Number(vec![Some(1.0 / 3.0), None])),
            ],
        }
    }

    /// Missing cells stay missing, numbers read back exactly, text with commas and quotes is
    /// quoted in the CSV.
    #[test]
    fn csv_and_parquet_keep_every_cell() {
        let t = table();
        let csv = t.to_csv().unwrap();
        let mut r = csv::Reader::from_reader(csv.as_bytes());
        let rows: Vec<csv::StringRecord> = r.records().map(|x| x.unwrap()).collect();
        assert_eq!(&rows[0][2].parse::<f64>().unwrap(), &(1.0 / 3.0));
        assert_eq!(&rows[1][1], "failed, \"x\"");
        assert_eq!(&rows[1][2], "");
        assert_eq!(&rows[0][0], "0");
        let bytes = t.to_parquet(&[("drivelab.study", "s".into())]).unwrap();
        let r = SerializedFileReader::new(bytes::Bytes::from(bytes)).unwrap();
        let kv = r.metadata().file_metadata().key_value_metadata().unwrap();
        assert_eq!(kv[0].value.as_deref(), Some("s"));
        let rows: Vec<Vec<Field>> = r
            .get_row_iter(None)
            .unwrap()
            .map(|row| {
                row.unwrap()
                    .get_column_iter()
                    .map(|(_, f)| f.clone())
                    .collect()
            })
            .collect();
        assert_eq!(rows[0][2], Field::Double(1.0 / 3.0));
        assert_eq!(rows[1][2], Field::Null);
        assert_eq!(rows[1][1], Field::Str("failed, \"x\"".into()));
    }

    #[test]
    fn columns_of_unequal_length_are_refused() {
        let mut t = table();
        t.columns.push(("x".into(), Cells::Number(vec![Some(1.0)])));
        let e = t.to_csv().unwrap_err().to_string();
        assert!(e.contains("column x has 1 rows, expected 2"), "{e}");
    }
}
