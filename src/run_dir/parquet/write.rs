//! curves.parquet's writer: the rows `CurvesReader` reads from curves.csv's text, converted
//! row group by row group, refused where the text is not what this version writes for those
//! rows (the module header of `run_dir::parquet` says why). The text is parsed once, by the
//! reader; here it is only held against `row_text::fields`.

use super::format::{stored, DECIMALS_KEY, PAGE_BYTES, ROW_GROUP, ZSTD_LEVEL};
use crate::error::{Error, Result, RunDirError};
use crate::records::Condition;
use crate::run_dir::measures::{self, Group, Measure, IDS};
use crate::run_dir::reader::CurvesReader;
use crate::run_dir::row_text;
use parquet::basic::{Compression, Encoding, LogicalType, Repetition, Type as Physical, ZstdLevel};
use parquet::data_type::{ByteArray, ByteArrayType, DataType, DoubleType, Int32Type};
use parquet::file::properties::WriterProperties;
use parquet::file::writer::SerializedFileWriter;
use parquet::schema::types::{ColumnPath, Type};
use std::fs;
use std::path::Path;
use std::sync::Arc;

#[derive(Debug, PartialEq)]
pub enum Converted {
    /// The file is written: this many rows, this many bytes.
    Written { rows: u64, bytes: u64 },
    /// A field is not in the form this version writes: nothing is written (the caller
    /// removes what was begun).
    Refused { line: u64, column: String, text: String },
}

/// The file's schema: curves.csv's columns, with the measures of the groups up to `kept`.
fn schema(kept: Group, axes: &[String]) -> parquet::errors::Result<Type> {
    let field = |name: &str, physical: Physical, repetition: Repetition, logical: Option<LogicalType>| {
        Type::primitive_type_builder(name, physical)
            .with_repetition(repetition)
            .with_logical_type(logical)
            .build()
            .map(Arc::new)
    };
    let u32_type = || Some(LogicalType::integer(32, false));
    let mut fields = vec![
        field("world", Physical::INT32, Repetition::REQUIRED, u32_type()),
        field("condition", Physical::BYTE_ARRAY, Repetition::REQUIRED, Some(LogicalType::String)),
        field("seed", Physical::INT32, Repetition::REQUIRED, u32_type()),
        field("trial", Physical::INT32, Repetition::REQUIRED, u32_type()),
    ];
    for m in measures::kept(kept) {
        let repetition = if m.required() { Repetition::REQUIRED } else { Repetition::OPTIONAL };
        fields.push(field(m.name, Physical::DOUBLE, repetition, None));
    }
    for a in axes {
        fields.push(field(a, Physical::DOUBLE, Repetition::REQUIRED, None));
    }
    let fields = fields.into_iter().collect::<parquet::errors::Result<Vec<_>>>()?;
    Type::group_type_builder("curves").with_fields(fields).build()
}

/// How each column is written: the integers delta-encoded (a block's worlds count up by one,
/// its trial is one number), the measures on the grid byte-stream-split without a
/// dictionary (their values hardly repeat), the rest by dictionary (a percentage of 50 test
/// trials has 51 values; a condition or a sweep value repeats every block).
fn properties(kept: Group) -> WriterProperties {
    let decimals: Vec<String> = measures::kept(kept).map(|m| format!("{}={}", m.name, m.digits)).collect();
    let mut p = WriterProperties::builder()
        .set_compression(Compression::ZSTD(ZstdLevel::try_new(ZSTD_LEVEL).expect("a valid zstd level")))
        .set_max_row_group_row_count(None)
        .set_data_page_size_limit(PAGE_BYTES)
        .set_data_page_row_count_limit(usize::MAX)
        .set_created_by(format!("cumulearn {}", env!("CARGO_PKG_VERSION")))
        .set_key_value_metadata(Some(vec![parquet::file::metadata::KeyValue::new(
            DECIMALS_KEY.to_string(),
            decimals.join(","),
        )]));
    for c in ["world", "seed", "trial"] {
        p = p
            .set_column_dictionary_enabled(ColumnPath::from(c), false)
            .set_column_encoding(ColumnPath::from(c), Encoding::DELTA_BINARY_PACKED);
    }
    for m in measures::kept(kept).filter(|m| m.on_grid) {
        p = p
            .set_column_dictionary_enabled(ColumnPath::from(m.name), false)
            .set_column_encoding(ColumnPath::from(m.name), Encoding::BYTE_STREAM_SPLIT);
    }
    p.build()
}

/// One row group's columns while they fill.
#[derive(Default)]
struct Columns {
    world: Vec<i32>,
    /// Indices into the file's conditions (presets first, then names as they come).
    condition: Vec<u32>,
    /// The conditions met so far, which `condition` indexes.
    conditions: Vec<Condition>,
    seed: Vec<i32>,
    trial: Vec<i32>,
    /// Each measure's present values and, for a nullable one, its definition levels.
    measures: Vec<(Vec<f64>, Vec<i16>)>,
    axes: Vec<Vec<f64>>,
    rows: usize,
}

impl Columns {
    fn write<W: std::io::Write + Send>(
        &mut self,
        w: &mut SerializedFileWriter<W>,
        kept: Group,
    ) -> parquet::errors::Result<()> {
        fn column<T: DataType, W: std::io::Write + Send>(
            rg: &mut parquet::file::writer::SerializedRowGroupWriter<'_, W>,
            values: &[T::T],
            def: Option<&[i16]>,
        ) -> parquet::errors::Result<()> {
            let mut c = rg.next_column()?.expect("a column per schema field");
            c.typed::<T>().write_batch(values, def, None)?;
            c.close()
        }
        let names: Vec<ByteArray> =
            self.conditions.iter().map(|c| ByteArray::from(c.name().as_bytes().to_vec())).collect();
        let mut wrote = || -> parquet::errors::Result<()> {
            let mut rg = w.next_row_group()?;
            column::<Int32Type, W>(&mut rg, &self.world, None)?;
            // A string is a pointer and a count: written a slice at a time.
            let mut c = rg.next_column()?.expect("a column per schema field");
            for slice in self.condition.chunks(1 << 16) {
                let values: Vec<ByteArray> = slice.iter().map(|&i| names[i as usize].clone()).collect();
                c.typed::<ByteArrayType>().write_batch(&values, None, None)?;
            }
            c.close()?;
            column::<Int32Type, W>(&mut rg, &self.seed, None)?;
            column::<Int32Type, W>(&mut rg, &self.trial, None)?;
            for (m, (values, def)) in measures::kept(kept).zip(&self.measures) {
                column::<DoubleType, W>(&mut rg, values, (!m.required()).then_some(&def[..]))?;
            }
            for a in &self.axes {
                column::<DoubleType, W>(&mut rg, a, None)?;
            }
            rg.close().map(|_| ())
        };
        wrote()?;
        // (Cleared, not dropped: the next row group fills the same memory.)
        for v in [&mut self.world, &mut self.seed, &mut self.trial] {
            v.clear();
        }
        self.condition.clear();
        for v in self.axes.iter_mut() {
            v.clear();
        }
        for (values, def) in &mut self.measures {
            values.clear();
            def.clear();
        }
        self.rows = 0;
        Ok(())
    }
}

/// Writes the curves text at `curves` (a curves.csv, plain or gzipped) as Parquet at `out`
/// (replacing it), row group by row group as `CurvesReader` gives the rows (a run's text may
/// be larger than memory); the caller syncs and renames.
pub fn from_csv(curves: &Path, out: &Path) -> Result<Converted> {
    from_csv_in_groups(curves, out, ROW_GROUP)
}

/// `from_csv` with row groups of `group` rows.
pub(crate) fn from_csv_in_groups(curves: &Path, out: &Path, group: usize) -> Result<Converted> {
    let mut reader = CurvesReader::open(curves)?;
    let Some((header, _, _)) = reader.text() else {
        let message = "it is Parquet already: only curves text converts".to_string();
        return Err(RunDirError::Curves { path: curves.to_path_buf(), line: 0, message }.into());
    };
    let names: Vec<String> = header.iter().map(String::from).collect();
    // Where each line must start if the text is plain fields, commas and "\n" (what `to_csv`
    // writes back): a quoted field or a "\r\n" moves the next line's start, so that the bytes
    // always come back and a checkpoint's byte count still cuts between lines.
    let bytes_of = |r: &csv::StringRecord| r.iter().map(|f| f.len() as u64 + 1).sum::<u64>();
    let mut next_line_at = bytes_of(header);
    let (kept, axes) = (reader.kept, reader.axes.clone());
    let kept_measures: Vec<&Measure> = measures::kept(kept).collect();
    let write_err =
        |e: parquet::errors::ParquetError| Error::Write { path: out.to_path_buf(), source: std::io::Error::other(e) };
    let sink = fs::File::create(out).map_err(|source| Error::Write { path: out.to_path_buf(), source })?;
    let mut w = SerializedFileWriter::new(
        std::io::BufWriter::with_capacity(1 << 20, sink),
        Arc::new(schema(kept, &axes).map_err(write_err)?),
        Arc::new(properties(kept)),
    )
    .map_err(write_err)?;
    let mut cols = Columns {
        measures: vec![Default::default(); kept_measures.len()],
        axes: vec![Vec::new(); axes.len()],
        conditions: Condition::ALL.to_vec(),
        ..Default::default()
    };
    let refuse = |line: u64, i: usize, field: &str| {
        Ok(Converted::Refused { line, column: names[i].clone(), text: field.to_string() })
    };
    let not_plain = |line: u64| {
        Ok(Converted::Refused {
            line,
            column: "(the line)".into(),
            text: "not plain fields, commas and a newline".into(),
        })
    };
    let mut rows = 0u64;
    while let Some(row) = reader.next_row()? {
        let line = reader.line();
        let (_, record, at) = reader.text().expect("a text's rows are text");
        if at != next_line_at {
            return not_plain(line - 1);
        }
        next_line_at += bytes_of(record);
        // The text must be what the writer writes for the row it reads as.
        let written = row_text::fields(&row, kept);
        if let Some(i) = (0..names.len()).find(|&i| written[i] != record[i]) {
            return refuse(line, i, &record[i]);
        }
        let Ok(world) = u32::try_from(row.world) else { return refuse(line, 0, &record[0]) };
        let condition = match cols.conditions.iter().position(|c| *c == row.condition) {
            Some(i) => i,
            None => {
                cols.conditions.push(row.condition);
                cols.conditions.len() - 1
            }
        };
        cols.world.push(world as i32);
        cols.condition.push(condition as u32);
        cols.seed.push(row.seed as i32);
        cols.trial.push(row.trial as i32);
        for (k, m) in kept_measures.iter().enumerate() {
            let (i, (values, def)) = (IDS.len() + k, &mut cols.measures[k]);
            let f = &record[i];
            if !m.required() && f.is_empty() {
                def.push(0);
                continue;
            }
            let Some(q) = stored(f.as_bytes(), m.digits, m.on_grid) else { return refuse(line, i, f) };
            values.push(q);
            if !m.required() {
                def.push(1);
            }
        }
        for (c, v) in cols.axes.iter_mut().zip(&row.axes) {
            c.push(*v);
        }
        cols.rows += 1;
        rows += 1;
        if cols.rows == group {
            cols.write(&mut w, kept).map_err(write_err)?;
        }
    }
    // A last line without its newline is no row to the reader, and would not come back.
    if reader.unfinished() {
        return not_plain(reader.line() + 1);
    }
    if cols.rows > 0 {
        cols.write(&mut w, kept).map_err(write_err)?;
    }
    let out_file = w.into_inner().map_err(write_err)?;
    let file = out_file.into_inner().map_err(|e| Error::Write { path: out.to_path_buf(), source: e.into_error() })?;
    let bytes = file.metadata().map_err(|source| Error::Write { path: out.to_path_buf(), source })?.len();
    Ok(Converted::Written { rows, bytes })
}
