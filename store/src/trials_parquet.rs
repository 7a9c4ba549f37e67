//! The trials table (`trials::TrialRow`) as a Parquet file: `rb2 export trials --format
//! parquet`, for `pandas.read_parquet` and R's `arrow::read_parquet`, with typed columns
//! (integers, a float metric, a boolean success) instead of CSV text.
//!
//! The columns are the CSV's, in the same order and with the same names (a test checks the
//! two headers agree): strings are UTF-8, `protocol_version`, `object`, `position` and `seq`
//! are int64, `metric` is double and `success` boolean; every column is required (no
//! nulls). Written with the `parquet` crate's column writers (no Arrow), Snappy-compressed
//! with dictionary encoding, one row group per 65,536 trials.

use std::sync::Arc;

use parquet::basic::{Compression, LogicalType, Repetition, Type as Physical};
use parquet::data_type::{BoolType, ByteArray, ByteArrayType, DoubleType, Int64Type};
use parquet::errors::ParquetError;
use parquet::file::properties::WriterProperties;
use parquet::file::writer::SerializedFileWriter;
use parquet::schema::types::Type;

use crate::trials::TrialRow;

/// Trials per row group.
const ROW_GROUP: usize = 65_536;

/// Why the table could not be written.
#[derive(Debug, thiserror::Error)]
#[error("writing the trials parquet: {0}")]
pub struct TrialsParquetError(#[from] ParquetError);

enum Kind {
    Str(fn(&TrialRow) -> &str),
    Int(fn(&TrialRow) -> i64),
    Float(fn(&TrialRow) -> f64),
    Bool(fn(&TrialRow) -> bool),
}

/// The columns in `TrialRow`'s (the CSV's) order.
fn columns() -> Vec<(&'static str, Kind)> {
    use Kind::*;
    vec![
        ("lab", Str(|r| &r.lab)),
        ("lab_id", Str(|r| &r.lab_id)),
        ("org", Str(|r| &r.org)),
        ("task", Str(|r| &r.task)),
        ("protocol_version", Int(|r| i64::from(r.protocol_version))),
        ("campaign", Str(|r| &r.campaign)),
        ("method", Str(|r| &r.method)),
        ("method_version", Str(|r| &r.method_version)),
        ("method_id", Str(|r| &r.method_id)),
        ("code_hash", Str(|r| &r.code_hash)),
        ("config_hash", Str(|r| &r.config_hash)),
        ("weights_hash", Str(|r| &r.weights_hash)),
        ("split", Str(|r| &r.split)),
        ("object", Int(|r| i64::from(r.object))),
        ("position", Int(|r| i64::from(r.position))),
        ("metric", Float(|r| r.metric)),
        ("success", Bool(|r| r.success)),
        ("record_id", Str(|r| &r.record_id)),
        // A seq is a feed position, far below 2^63.
        ("seq", Int(|r| i64::try_from(r.seq).unwrap_or(i64::MAX))),
    ]
}

/// The column names, in order.
pub fn column_names() -> Vec<&'static str> {
    columns().into_iter().map(|(n, _)| n).collect()
}

/// `rows` as the bytes of a Parquet file.
pub fn to_parquet(rows: &[TrialRow]) -> Result<Vec<u8>, TrialsParquetError> {
    let cols = columns();
    let fields = cols
        .iter()
        .map(|(name, kind)| {
            let (physical, logical) = match kind {
                Kind::Str(_) => (Physical::BYTE_ARRAY, Some(LogicalType::String)),
                Kind::Int(_) => (Physical::INT64, None),
                Kind::Float(_) => (Physical::DOUBLE, None),
                Kind::Bool(_) => (Physical::BOOLEAN, None),
            };
            Type::primitive_type_builder(name, physical)
                .with_repetition(Repetition::REQUIRED)
                .with_logical_type(logical)
                .build()
                .map(Arc::new)
        })
        .collect::<Result<Vec<_>, _>>()?;
    let schema = Type::group_type_builder("trials")
        .with_fields(fields)
        .build()?;
    let props = WriterProperties::builder()
        .set_compression(Compression::SNAPPY)
        .set_created_by(format!("rb2 {}", env!("CARGO_PKG_VERSION")))
        .build();
    let mut out = Vec::new();
    let mut w = SerializedFileWriter::new(&mut out, Arc::new(schema), Arc::new(props))?;
    for group in rows.chunks(ROW_GROUP) {
        let mut rg = w.next_row_group()?;
        for (_, kind) in &cols {
            let Some(mut col) = rg.next_column()? else {
                return Err(ParquetError::General("fewer columns than the schema".into()).into());
            };
            match kind {
                Kind::Str(f) => {
                    let v: Vec<ByteArray> = group.iter().map(|r| ByteArray::from(f(r))).collect();
                    col.typed::<ByteArrayType>().write_batch(&v, None, None)?
                }
                Kind::Int(f) => {
                    let v: Vec<i64> = group.iter().map(f).collect();
                    col.typed::<Int64Type>().write_batch(&v, None, None)?
                }
                Kind::Float(f) => {
                    let v: Vec<f64> = group.iter().map(f).collect();
                    col.typed::<DoubleType>().write_batch(&v, None, None)?
                }
                Kind::Bool(f) => {
                    let v: Vec<bool> = group.iter().map(f).collect();
                    col.typed::<BoolType>().write_batch(&v, None, None)?
                }
            };
            col.close()?;
        }
        rg.close()?;
    }
    w.close()?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use parquet::file::reader::{FileReader, SerializedFileReader};
    use parquet::record::Field;

    fn row(i: u16) -> TrialRow {
        TrialRow {
            lab: format!("lab-{i}"),
            lab_id: "ab".repeat(32),
            org: "org, \"quoted\"".into(),
            task: "zipping".into(),
            protocol_version: 1,
            campaign: "c1".into(),
            method: "BC-Open".into(),
            method_version: "1".into(),
            method_id: "cd".repeat(32),
            code_hash: "01".repeat(32),
            config_hash: "02".repeat(32),
            weights_hash: String::new(),
            split: "test".into(),
            object: i,
            position: 7,
            metric: f64::from(i) / 3.0,
            success: i.is_multiple_of(2),
            record_id: "ef".repeat(32),
            seq: 40 + u64::from(i),
        }
    }

    #[test]
    fn the_columns_are_the_csvs() {
        let mut w = csv::Writer::from_writer(Vec::new());
        w.serialize(row(0)).unwrap();
        let text = String::from_utf8(w.into_inner().unwrap()).unwrap();
        let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
        assert_eq!(header, column_names());
    }

    #[test]
    fn rows_read_back_with_their_types() {
        let rows: Vec<TrialRow> = (0..3).map(row).collect();
        let bytes = to_parquet(&rows).unwrap();
        let reader = SerializedFileReader::new(bytes::Bytes::from(bytes)).unwrap();
        assert_eq!(reader.metadata().file_metadata().num_rows(), 3);
        let back: Vec<_> = reader
            .get_row_iter(None)
            .unwrap()
            .map(|r| r.unwrap())
            .collect();
        for (r, src) in back.iter().zip(&rows) {
            let cols: Vec<_> = r.get_column_iter().collect();
            assert_eq!(cols.len(), 19);
            assert_eq!(cols[0].1, &Field::Str(src.lab.clone()));
            assert_eq!(cols[2].1, &Field::Str(src.org.clone()));
            assert_eq!(cols[13].1, &Field::Long(i64::from(src.object)));
            assert_eq!(cols[15].1, &Field::Double(src.metric));
            assert_eq!(cols[16].1, &Field::Bool(src.success));
            assert_eq!(cols[18].1, &Field::Long(src.seq as i64));
        }
        // An empty table is a valid file with the same schema.
        let empty = to_parquet(&[]).unwrap();
        let reader = SerializedFileReader::new(bytes::Bytes::from(empty)).unwrap();
        assert_eq!(reader.metadata().file_metadata().num_rows(), 0);
        assert_eq!(
            reader
                .metadata()
                .file_metadata()
                .schema_descr()
                .num_columns(),
            19
        );
    }
}
