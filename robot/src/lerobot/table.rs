//! The few Parquet column shapes a LeRobot v3.0 dataset needs, written with the `parquet`
//! crate's low-level column writers (no Arrow: that would pull in arrow-rs whole for a dozen
//! columns).
//!
//! Every column is nullable, as pyarrow and HF `datasets` write them, and lists use the
//! standard three-level LIST encoding (`optional group name (LIST) { repeated group list {
//! optional T element } }`), which pyarrow reads as `list<element: T>`; HF `datasets` then
//! casts to the fixed-size lists and `Image` structs the dataset's features declare. A column
//! is built whole for one row group (one episode), then written leaf by leaf with its
//! definition and repetition levels.

use std::fs::File;
use std::path::Path;
use std::sync::Arc;

use parquet::basic::{Compression, LogicalType, Repetition, Type as Physical};
use parquet::data_type::{ByteArray, ByteArrayType, DoubleType, FloatType, Int64Type};
use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;
use parquet::file::writer::SerializedFileWriter;
use parquet::schema::types::{Type, TypePtr};

use super::LeRobotError;

/// One leaf's values with their levels.
enum Values {
    I64(Vec<i64>),
    F32(Vec<f32>),
    F64(Vec<f64>),
    Bytes(Vec<ByteArray>),
}

struct Leaf {
    values: Values,
    def: Vec<i16>,
    /// Empty for a leaf outside any list.
    rep: Vec<i16>,
}

/// A top-level column: its schema field and its leaves in schema order.
pub struct Column {
    field: TypePtr,
    leaves: Vec<Leaf>,
}

fn primitive(name: &str, ty: Physical, logical: Option<LogicalType>) -> Result<Type, LeRobotError> {
    Ok(Type::primitive_type_builder(name, ty)
        .with_repetition(Repetition::OPTIONAL)
        .with_logical_type(logical)
        .build()?)
}

/// The repetition level of element `i` (row-major) of a row of fixed `shape`: 0 for the
/// first, else 1 + the outermost dimension whose index differs from element `i - 1`'s.
fn repetition_level(shape: &[usize], i: usize) -> i16 {
    if i == 0 {
        return 0;
    }
    let mut stride: usize = shape.iter().product();
    for (d, &len) in shape.iter().enumerate() {
        stride /= len.max(1);
        let s = stride.max(1);
        let len = len.max(1);
        if (i / s) % len != ((i - 1) / s) % len {
            return i16::try_from(d + 1).unwrap_or(i16::MAX);
        }
    }
    i16::try_from(shape.len()).unwrap_or(i16::MAX)
}

/// `depth` nested three-level LISTs around `element`.
fn list_of(name: &str, element: Type, depth: usize) -> Result<Type, LeRobotError> {
    let mut inner = element;
    for level in 0..depth {
        let list = Type::group_type_builder("list")
            .with_repetition(Repetition::REPEATED)
            .with_fields(vec![Arc::new(inner)])
            .build()?;
        let outer = if level + 1 == depth { name } else { "element" };
        inner = Type::group_type_builder(outer)
            .with_repetition(Repetition::OPTIONAL)
            .with_logical_type(Some(LogicalType::List))
            .with_fields(vec![Arc::new(list)])
            .build()?;
    }
    Ok(inner)
}

fn flat(field: Type, values: Values, n: usize) -> Column {
    Column {
        field: Arc::new(field),
        leaves: vec![Leaf {
            values,
            def: vec![1; n],
            rep: Vec::new(),
        }],
    }
}

impl Column {
    pub fn int64(name: &str, values: Vec<i64>) -> Result<Column, LeRobotError> {
        let n = values.len();
        Ok(flat(
            primitive(name, Physical::INT64, None)?,
            Values::I64(values),
            n,
        ))
    }

    pub fn float32(name: &str, values: Vec<f32>) -> Result<Column, LeRobotError> {
        let n = values.len();
        Ok(flat(
            primitive(name, Physical::FLOAT, None)?,
            Values::F32(values),
            n,
        ))
    }

    pub fn string(name: &str, values: Vec<String>) -> Result<Column, LeRobotError> {
        let n = values.len();
        let values = values
            .into_iter()
            .map(|s| ByteArray::from(s.into_bytes()))
            .collect();
        Ok(flat(
            primitive(name, Physical::BYTE_ARRAY, Some(LogicalType::String))?,
            Values::Bytes(values),
            n,
        ))
    }

    /// A list column whose rows are `rows` (each a row's elements, row-major) of
    /// `shape`-shaped nested lists: `shape = [7]` is `list<f32>` of 7, `[3, 1, 1]` the
    /// per-channel image statistics. Every row has `shape`'s product elements.
    fn nested(
        name: &str,
        physical: Physical,
        logical: Option<LogicalType>,
        shape: &[usize],
        rows: usize,
        values: Values,
    ) -> Result<Column, LeRobotError> {
        let per_row: usize = shape.iter().product();
        let depth = shape.len();
        let field = list_of(name, primitive("element", physical, logical)?, depth)?;
        let max_def = i16::try_from(1 + 2 * depth).unwrap_or(i16::MAX);
        let mut rep = Vec::with_capacity(rows * per_row);
        let mut def = Vec::with_capacity(rows * per_row);
        for _ in 0..rows {
            if per_row == 0 {
                // An empty outermost list: present (1), no element.
                rep.push(0);
                def.push(1);
                continue;
            }
            for i in 0..per_row {
                rep.push(repetition_level(shape, i));
                def.push(max_def);
            }
        }
        Ok(Column {
            field: Arc::new(field),
            leaves: vec![Leaf { values, def, rep }],
        })
    }

    /// `list<float>` rows of `width` each (`values` row-major).
    pub fn list_f32(name: &str, width: usize, values: Vec<f32>) -> Result<Column, LeRobotError> {
        let rows = values.len().checked_div(width).unwrap_or(0);
        Column::nested(
            name,
            Physical::FLOAT,
            None,
            &[width],
            rows,
            Values::F32(values),
        )
    }

    /// Nested `list<double>` rows of `shape`.
    pub fn list_f64(name: &str, shape: &[usize], values: Vec<f64>) -> Result<Column, LeRobotError> {
        let per: usize = shape.iter().product();
        let rows = values.len().checked_div(per).unwrap_or(0);
        Column::nested(
            name,
            Physical::DOUBLE,
            None,
            shape,
            rows,
            Values::F64(values),
        )
    }

    /// `list<int64>` rows of `width` each.
    pub fn list_i64(name: &str, width: usize, values: Vec<i64>) -> Result<Column, LeRobotError> {
        let rows = values.len().checked_div(width).unwrap_or(0);
        Column::nested(
            name,
            Physical::INT64,
            None,
            &[width],
            rows,
            Values::I64(values),
        )
    }

    /// `list<string>` with one string per row.
    pub fn list_string_one(name: &str, values: Vec<String>) -> Result<Column, LeRobotError> {
        let rows = values.len();
        let values = values
            .into_iter()
            .map(|s| ByteArray::from(s.into_bytes()))
            .collect();
        Column::nested(
            name,
            Physical::BYTE_ARRAY,
            Some(LogicalType::String),
            &[1],
            rows,
            Values::Bytes(values),
        )
    }

    /// HF `datasets`' `Image` storage: `struct<bytes: binary, path: string>`.
    pub fn image(
        name: &str,
        bytes: Vec<Vec<u8>>,
        paths: Vec<String>,
    ) -> Result<Column, LeRobotError> {
        let n = bytes.len();
        let field = Type::group_type_builder(name)
            .with_repetition(Repetition::OPTIONAL)
            .with_fields(vec![
                Arc::new(primitive("bytes", Physical::BYTE_ARRAY, None)?),
                Arc::new(primitive(
                    "path",
                    Physical::BYTE_ARRAY,
                    Some(LogicalType::String),
                )?),
            ])
            .build()?;
        Ok(Column {
            field: Arc::new(field),
            leaves: vec![
                Leaf {
                    values: Values::Bytes(bytes.into_iter().map(ByteArray::from).collect()),
                    def: vec![2; n],
                    rep: Vec::new(),
                },
                Leaf {
                    values: Values::Bytes(
                        paths
                            .into_iter()
                            .map(|s| ByteArray::from(s.into_bytes()))
                            .collect(),
                    ),
                    def: vec![2; n],
                    rep: Vec::new(),
                },
            ],
        })
    }
}

/// A Parquet file written one row group at a time; every row group has the same columns.
pub struct TableWriter {
    writer: SerializedFileWriter<File>,
    path: std::path::PathBuf,
}

impl TableWriter {
    /// Opens `path` for a table of `columns`' schema (the first row group's columns),
    /// with `metadata` as the file's key-value metadata (`huggingface`, `pandas`).
    pub fn create(
        path: &Path,
        columns: &[Column],
        metadata: Vec<(String, String)>,
    ) -> Result<TableWriter, LeRobotError> {
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).map_err(LeRobotError::io(dir))?;
        }
        let schema = Type::group_type_builder("schema")
            .with_fields(columns.iter().map(|c| c.field.clone()).collect())
            .build()?;
        let kv = metadata
            .into_iter()
            .map(|(k, v)| KeyValue::new(k, v))
            .collect::<Vec<_>>();
        let props = WriterProperties::builder()
            .set_compression(Compression::SNAPPY)
            .set_key_value_metadata((!kv.is_empty()).then_some(kv))
            .set_created_by(format!("rb2 {}", env!("CARGO_PKG_VERSION")))
            .build();
        let file = File::create(path).map_err(LeRobotError::io(path))?;
        Ok(TableWriter {
            writer: SerializedFileWriter::new(file, Arc::new(schema), Arc::new(props))?,
            path: path.to_path_buf(),
        })
    }

    /// Writes one row group.
    pub fn write(&mut self, columns: Vec<Column>) -> Result<(), LeRobotError> {
        let mut rg = self.writer.next_row_group()?;
        for column in columns {
            for leaf in column.leaves {
                let Some(mut col) = rg.next_column()? else {
                    return Err(LeRobotError::Schema(format!(
                        "{}: more columns than the schema has",
                        self.path.display()
                    )));
                };
                let rep = (!leaf.rep.is_empty()).then_some(leaf.rep.as_slice());
                let def = Some(leaf.def.as_slice());
                match &leaf.values {
                    Values::I64(v) => col.typed::<Int64Type>().write_batch(v, def, rep)?,
                    Values::F32(v) => col.typed::<FloatType>().write_batch(v, def, rep)?,
                    Values::F64(v) => col.typed::<DoubleType>().write_batch(v, def, rep)?,
                    Values::Bytes(v) => col.typed::<ByteArrayType>().write_batch(v, def, rep)?,
                };
                col.close()?;
            }
        }
        rg.close()?;
        Ok(())
    }

    /// Bytes written so far (row groups closed).
    pub fn bytes_written(&self) -> usize {
        self.writer.bytes_written()
    }

    pub fn close(self) -> Result<(), LeRobotError> {
        self.writer.close()?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::repetition_level;

    #[test]
    fn repetition_levels_name_the_outermost_list_that_moved() {
        let levels: Vec<i16> = (0..4).map(|i| repetition_level(&[2, 2], i)).collect();
        assert_eq!(levels, [0, 2, 1, 2]);
        let levels: Vec<i16> = (0..3).map(|i| repetition_level(&[3, 1, 1], i)).collect();
        assert_eq!(levels, [0, 1, 1]);
        let levels: Vec<i16> = (0..3).map(|i| repetition_level(&[3], i)).collect();
        assert_eq!(levels, [0, 1, 1]);
    }
}
