//! Columnar result tables and their files: Parquet for analysis tools, CSV for eyes and
//! spreadsheets, and the atomic-write helpers every output file goes through.
//!
//! A [`Table`] is plain data (named, equally long columns in insertion order); the writers here
//! own the file formats. A run that fails part-way never leaves a file that looks complete:
//! output is written to a hidden temporary file in the destination directory, synced, and only
//! then renamed over the final name.

#![allow(
    dead_code,
    reason = "the subcommands that write tables are wired in separately"
)]

use std::fs::{self, File};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::{Context, Result, bail};
use parquet::basic::{Compression, ConvertedType, LogicalType, Repetition, Type as PhysicalType};
use parquet::data_type::{BoolType, ByteArray, ByteArrayType, DoubleType, Int64Type};
use parquet::file::properties::WriterProperties;
use parquet::file::writer::{SerializedColumnWriter, SerializedFileWriter};
use parquet::schema::types::Type;

/// Rows per Parquet row group: large enough for good compression and fast scans, small enough
/// that readers can stream a big ensemble table without loading it whole.
const ROW_GROUP_ROWS: usize = 1 << 20;

pub use drillstring::columns::Column;

/// The Parquet type a column is written as: DOUBLE, INT64, BYTE_ARRAY (UTF8 logical type) or
/// BOOLEAN.
fn physical_type(column: &Column) -> PhysicalType {
    match column {
        Column::F64(_) => PhysicalType::DOUBLE,
        Column::I64(_) => PhysicalType::INT64,
        Column::Str(_) => PhysicalType::BYTE_ARRAY,
        Column::Bool(_) => PhysicalType::BOOLEAN,
    }
}

/// Named columns of equal length, kept in insertion order.
///
/// Built with chained methods that each check the new column's length and name:
/// `Table::new().f64("time_s", t)?.f64("bit_speed_rad_per_s", w)?`.
/// Column names should carry their unit, as the config keys do.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Table {
    columns: Vec<(String, Column)>,
}

impl Table {
    /// An empty table with no columns.
    pub fn new() -> Table {
        Table::default()
    }

    /// Appends a column of 64-bit floats.
    pub fn f64(self, name: impl Into<String>, values: impl Into<Vec<f64>>) -> Result<Table> {
        self.push(name.into(), Column::F64(values.into()))
    }

    /// Appends a column of 64-bit signed integers.
    pub fn i64(self, name: impl Into<String>, values: impl Into<Vec<i64>>) -> Result<Table> {
        self.push(name.into(), Column::I64(values.into()))
    }

    /// Appends a column of strings.
    pub fn str<S: Into<String>>(
        self,
        name: impl Into<String>,
        values: impl IntoIterator<Item = S>,
    ) -> Result<Table> {
        let values = values.into_iter().map(Into::into).collect();
        self.push(name.into(), Column::Str(values))
    }

    /// Appends a column of booleans.
    pub fn bool(self, name: impl Into<String>, values: impl Into<Vec<bool>>) -> Result<Table> {
        self.push(name.into(), Column::Bool(values.into()))
    }

    /// Appends the library's named columns in their order (see [`Table::push`]).
    pub fn with_columns(self, columns: drillstring::columns::Columns) -> Result<Table> {
        columns
            .into_iter()
            .try_fold(self, |table, (name, column)| table.push(name, column))
    }

    /// Appends an already built column; fails if its length differs from the table's or the
    /// name is empty or already taken.
    pub fn push(mut self, name: String, column: Column) -> Result<Table> {
        if name.is_empty() {
            bail!("table column names must not be empty");
        }
        if self.columns.iter().any(|(n, _)| *n == name) {
            bail!("table already has a column named {name:?}");
        }
        if let Some((first, existing)) = self.columns.first()
            && existing.len() != column.len()
        {
            bail!(
                "column {name:?} has {} rows but column {first:?} has {}",
                column.len(),
                existing.len()
            );
        }
        self.columns.push((name, column));
        Ok(self)
    }

    /// Number of rows (0 for a table without columns).
    pub fn len(&self) -> usize {
        self.columns.first().map_or(0, |(_, c)| c.len())
    }

    /// True if the table has no rows.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The columns with their names, in insertion order.
    pub fn columns(&self) -> impl Iterator<Item = (&str, &Column)> {
        self.columns.iter().map(|(n, c)| (n.as_str(), c))
    }

    /// The column called `name`, if any.
    pub fn column(&self, name: &str) -> Option<&Column> {
        self.columns.iter().find(|(n, _)| n == name).map(|(_, c)| c)
    }

    /// Writes the table as a Parquet file (atomically, see [`atomic_write_with`]).
    ///
    /// Every field is REQUIRED (no nulls), pages are Snappy-compressed, and rows are split into
    /// row groups of at most 2²⁰ rows. The files load in pyarrow, polars and pandas.
    pub fn write_parquet(&self, path: &Path) -> Result<()> {
        if self.columns.is_empty() {
            bail!("cannot write {}: the table has no columns", path.display());
        }
        let schema = Arc::new(self.parquet_schema()?);
        let props = Arc::new(
            WriterProperties::builder()
                .set_compression(Compression::SNAPPY)
                .build(),
        );
        atomic_write_with(path, |file| {
            let mut writer = SerializedFileWriter::new(file, schema, props)?;
            let rows = self.len();
            // At least one row group, so an empty table still records its schema with data pages
            // that readers accept.
            let mut start = 0;
            loop {
                let end = (start + ROW_GROUP_ROWS).min(rows);
                let mut group = writer.next_row_group()?;
                for (name, column) in &self.columns {
                    let Some(mut col) = group.next_column()? else {
                        bail!("Parquet writer has no slot for column {name:?}");
                    };
                    write_column_chunk(&mut col, column, start..end)
                        .with_context(|| format!("writing column {name:?}"))?;
                    col.close()?;
                }
                group.close()?;
                start = end;
                if start >= rows {
                    break;
                }
            }
            writer.close()?;
            Ok(())
        })
        .with_context(|| format!("writing Parquet file {}", path.display()))
    }

    fn parquet_schema(&self) -> Result<Type> {
        let fields = self
            .columns
            .iter()
            .map(|(name, column)| {
                let mut field = Type::primitive_type_builder(name, physical_type(column))
                    .with_repetition(Repetition::REQUIRED);
                if let Column::Str(_) = column {
                    field = field
                        .with_logical_type(Some(LogicalType::String))
                        .with_converted_type(ConvertedType::UTF8);
                }
                Ok(Arc::new(field.build()?))
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(Type::group_type_builder("schema")
            .with_fields(fields)
            .build()?)
    }

    /// Writes the table as CSV (atomically, see [`atomic_write_with`]).
    ///
    /// A header row of column names, then one line per row, `\n`-terminated. Floats use Rust's
    /// shortest round-trip decimal form (`{}`: never an exponent, reads back bit-identical;
    /// non-finite values as `NaN`, `inf`, `-inf`), booleans `true`/`false`. Fields containing a
    /// comma, quote or line break are quoted with inner quotes doubled (RFC 4180).
    pub fn write_csv(&self, path: &Path) -> Result<()> {
        if self.columns.is_empty() {
            bail!("cannot write {}: the table has no columns", path.display());
        }
        atomic_write_with(path, |file| {
            let mut out = BufWriter::new(file);
            let names: Vec<&str> = self.columns.iter().map(|(n, _)| n.as_str()).collect();
            write_csv_line(&mut out, names.iter().map(|n| csv_field(n)))?;
            for row in 0..self.len() {
                let fields = self.columns.iter().map(|(_, column)| match column {
                    Column::F64(v) => v[row].to_string().into(),
                    Column::I64(v) => v[row].to_string().into(),
                    Column::Str(v) => csv_field(&v[row]),
                    Column::Bool(v) => v[row].to_string().into(),
                });
                write_csv_line(&mut out, fields)?;
            }
            out.flush()?;
            Ok(())
        })
        .with_context(|| format!("writing CSV file {}", path.display()))
    }
}

fn write_column_chunk(
    col: &mut SerializedColumnWriter<'_>,
    column: &Column,
    rows: std::ops::Range<usize>,
) -> Result<()> {
    match column {
        Column::F64(v) => col
            .typed::<DoubleType>()
            .write_batch(&v[rows], None, None)?,
        Column::I64(v) => col.typed::<Int64Type>().write_batch(&v[rows], None, None)?,
        Column::Bool(v) => col.typed::<BoolType>().write_batch(&v[rows], None, None)?,
        Column::Str(v) => {
            let bytes: Vec<ByteArray> = v[rows].iter().map(|s| s.as_str().into()).collect();
            col.typed::<ByteArrayType>()
                .write_batch(&bytes, None, None)?
        }
    };
    Ok(())
}

fn csv_field(s: &str) -> std::borrow::Cow<'_, str> {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\"")).into()
    } else {
        s.into()
    }
}

fn write_csv_line<'a>(
    out: &mut impl Write,
    fields: impl Iterator<Item = std::borrow::Cow<'a, str>>,
) -> Result<()> {
    for (i, field) in fields.enumerate() {
        if i > 0 {
            out.write_all(b",")?;
        }
        out.write_all(field.as_bytes())?;
    }
    out.write_all(b"\n")?;
    Ok(())
}

/// Writes `bytes` to `path` atomically; see [`atomic_write_with`].
pub fn atomic_write(path: &Path, bytes: &[u8]) -> Result<()> {
    atomic_write_with(path, |file| Ok(file.write_all(bytes)?))
}

/// Creates `path` atomically from whatever `write` puts into the file it is handed.
///
/// The content goes to `.<name>.tmp-<pid>` in the same directory (so the final rename never
/// crosses file systems), is flushed to disk with `fsync`, and is renamed over `path` only if
/// `write` succeeded. Readers therefore see either the previous file or the complete new one;
/// on error the temporary file is removed and an existing `path` is left untouched.
pub fn atomic_write_with<F>(path: &Path, write: F) -> Result<()>
where
    F: FnOnce(&mut File) -> Result<()>,
{
    let tmp = temporary_sibling(path)?;
    let result = (|| {
        let mut file = File::create(&tmp)
            .with_context(|| format!("creating temporary file {}", tmp.display()))?;
        write(&mut file)?;
        file.sync_all()
            .with_context(|| format!("syncing {}", tmp.display()))?;
        drop(file);
        fs::rename(&tmp, path)
            .with_context(|| format!("renaming {} to {}", tmp.display(), path.display()))
    })();
    if result.is_err() {
        // The temporary may not exist (creation failed); either way there is nothing to report
        // beyond the original error.
        let _ = fs::remove_file(&tmp);
        return result;
    }
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty())
        && let Ok(dir) = File::open(dir)
    {
        // Persists the rename itself across a power cut. The file is already complete and in
        // place, and some file systems refuse to sync directories, so a failure is not an error.
        let _ = dir.sync_all();
    }
    Ok(())
}

fn temporary_sibling(path: &Path) -> Result<PathBuf> {
    let Some(name) = path.file_name() else {
        bail!("{} does not name a file", path.display());
    };
    let tmp_name = format!(".{}.tmp-{}", name.to_string_lossy(), std::process::id());
    Ok(path.with_file_name(tmp_name))
}

#[cfg(test)]
mod tests {
    use super::*;
    use parquet::file::reader::{FileReader, SerializedFileReader};
    use parquet::record::RowAccessor;
    use std::time::{SystemTime, UNIX_EPOCH};

    /// A fresh directory under the system temp dir, removed when dropped.
    struct TempDir(PathBuf);

    impl TempDir {
        fn new(tag: &str) -> TempDir {
            let nanos = SystemTime::now()
                .duration_since(UNIX_EPOCH)
                .map_or(0, |d| d.as_nanos());
            let dir = std::env::temp_dir()
                .join(format!("drillstring-{tag}-{}-{nanos}", std::process::id()));
            fs::create_dir_all(&dir).expect("create test directory");
            TempDir(dir)
        }
    }

    impl Drop for TempDir {
        fn drop(&mut self) {
            let _ = fs::remove_dir_all(&self.0);
        }
    }

    fn sample_table() -> Table {
        Table::new()
            .f64("time_s", [0.0, 0.1, 1e-300, f64::MAX, -2.5])
            .and_then(|t| t.i64("sample", [0, -1, i64::MAX, i64::MIN, 42]))
            .and_then(|t| {
                t.str(
                    "label",
                    ["plain", "comma, here", "quote \"q\"", "ünïcødé ω", ""],
                )
            })
            .and_then(|t| t.bool("stuck", [true, false, false, true, true]))
            .expect("columns of equal length")
    }

    #[test]
    fn builder_rejects_mismatched_or_duplicate_columns() {
        let t = Table::new().f64("a", [1.0, 2.0]).expect("first column");
        assert_eq!(t.len(), 2);
        assert!(t.clone().i64("b", [1]).is_err());
        assert!(t.clone().bool("a", [true, false]).is_err());
        assert!(t.clone().f64("", [1.0, 2.0]).is_err());
        assert!(Table::new().is_empty());
    }

    #[test]
    fn parquet_round_trip_is_exact() {
        let dir = TempDir::new("parquet");
        let path = dir.0.join("table.parquet");
        let table = sample_table();
        table.write_parquet(&path).expect("write parquet");

        let reader = SerializedFileReader::new(File::open(&path).expect("open")).expect("reader");
        let schema = reader.metadata().file_metadata().schema_descr_ptr();
        let names: Vec<&str> = schema.columns().iter().map(|c| c.name()).collect();
        assert_eq!(names, ["time_s", "sample", "label", "stuck"]);
        let label = schema.column(2);
        assert_eq!(label.logical_type_ref(), Some(&LogicalType::String));
        assert_eq!(label.converted_type(), ConvertedType::UTF8);

        let rows: Vec<_> = reader
            .get_row_iter(None)
            .expect("rows")
            .collect::<Result<_, _>>()
            .expect("decode rows");
        assert_eq!(rows.len(), table.len());
        let [
            Some(Column::F64(t)),
            Some(Column::I64(s)),
            Some(Column::Str(l)),
            Some(Column::Bool(b)),
        ] = ["time_s", "sample", "label", "stuck"].map(|n| table.column(n))
        else {
            panic!("sample table changed shape");
        };
        for (i, row) in rows.iter().enumerate() {
            assert_eq!(row.get_double(0).expect("f64").to_bits(), t[i].to_bits());
            assert_eq!(row.get_long(1).expect("i64"), s[i]);
            assert_eq!(row.get_string(2).expect("str"), &l[i]);
            assert_eq!(row.get_bool(3).expect("bool"), b[i]);
        }
        assert!(!dir.0.join(".table.parquet.tmp").exists());
        let leftovers = fs::read_dir(&dir.0).expect("list").count();
        assert_eq!(leftovers, 1, "only the final file remains");
    }

    #[test]
    fn csv_quotes_and_round_trips_floats() {
        let dir = TempDir::new("csv");
        let path = dir.0.join("table.csv");
        sample_table().write_csv(&path).expect("write csv");
        let text = fs::read_to_string(&path).expect("read back");
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], "time_s,sample,label,stuck");
        assert_eq!(lines[1], "0,0,plain,true");
        assert_eq!(lines[2], "0.1,-1,\"comma, here\",false");
        assert_eq!(lines[5], "-2.5,42,,true");
        assert!(lines[3].contains("\"quote \"\"q\"\"\""));
        let tiny_field = lines[3].split(',').next().unwrap_or_default();
        assert!(!tiny_field.contains('e'), "plain notation: {tiny_field}");
        assert_eq!(tiny_field.parse::<f64>().ok(), Some(1e-300));
    }

    #[test]
    fn failed_write_leaves_previous_file_and_no_temporary() {
        let dir = TempDir::new("atomic");
        let path = dir.0.join("out.bin");
        atomic_write(&path, b"complete").expect("first write");
        let failed = atomic_write_with(&path, |file| {
            file.write_all(b"half")?;
            bail!("simulated failure")
        });
        assert!(failed.is_err());
        assert_eq!(fs::read(&path).expect("read"), b"complete");
        assert_eq!(fs::read_dir(&dir.0).expect("list").count(), 1);
        assert!(atomic_write(&dir.0.join("missing-dir").join("x"), b"x").is_err());
    }
}
