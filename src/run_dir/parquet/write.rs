//! curves.parquet's writer: curves.csv's text converted row group by row group, refused
//! where a field is not in the form this version writes (the module header of
//! `run_dir::parquet` says why).

use super::format::{stored, DECIMALS_KEY, PAGE_BYTES, ROW_GROUP, ZSTD_LEVEL};
use crate::error::{Error, Result, RunDirError};
use crate::records::Condition;
use crate::run_dir::measures::{self, Group, Measure, IDS};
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

/// Writes the curves.csv at `csv` as Parquet at `out` (replacing it), row group by row group
/// as it reads (a run's text may be larger than memory); the caller syncs and renames.
pub fn from_csv(csv: &Path, out: &Path) -> Result<Converted> {
    from_csv_in_groups(csv, out, ROW_GROUP)
}

/// `from_csv` with row groups of `group` rows.
pub(crate) fn from_csv_in_groups(csv: &Path, out: &Path, group: usize) -> Result<Converted> {
    let read_err = |e: csv::Error| {
        let line = e.position().map_or(0, |p| p.line());
        Error::from(RunDirError::Curves { path: csv.to_path_buf(), line, message: e.to_string() })
    };
    let file = fs::File::open(csv).map_err(|source| Error::Read { path: csv.to_path_buf(), source })?;
    let length = file.metadata().map_err(|source| Error::Read { path: csv.to_path_buf(), source })?.len();
    let mut reader =
        csv::ReaderBuilder::new().has_headers(true).from_reader(std::io::BufReader::with_capacity(1 << 20, file));
    let header = reader.byte_headers().map_err(read_err)?.clone();
    let names: Vec<String> = header.iter().map(|h| String::from_utf8_lossy(h).into_owned()).collect();
    let Some(kept) = measures::kept_in(&names) else {
        let message = format!("the header must start with {}", measures::required_columns().join(","));
        return Err(RunDirError::Curves { path: csv.to_path_buf(), line: 1, message }.into());
    };
    let kept_measures: Vec<&Measure> = measures::kept(kept).collect();
    let first_axis = IDS.len() + kept_measures.len();
    let axes: Vec<String> = names[first_axis..].to_vec();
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
    // Each world's sweep values as last read and checked: a world's axes repeat every block.
    let mut seen_axes: Vec<Option<(Vec<u8>, Vec<f64>)>> = Vec::new();
    let mut record = csv::ByteRecord::new();
    let mut rows = 0u64;
    let mut line = 1u64;
    let refuse = |line: u64, i: usize, field: &[u8]| {
        Ok(Converted::Refused { line, column: names[i].clone(), text: String::from_utf8_lossy(field).into_owned() })
    };
    // Where each line must start if the text is plain fields, commas and "\n" (what `to_csv`
    // writes back): a quoted field, a "\r\n" or a last line without "\n" is refused, so that
    // the bytes always come back and a checkpoint's byte count still cuts between lines.
    let bytes_of = |r: &csv::ByteRecord| r.iter().map(|f| f.len() as u64 + 1).sum::<u64>();
    let mut next_line_at = bytes_of(&header);
    let not_plain = |line: u64| {
        Ok(Converted::Refused {
            line,
            column: "(the line)".into(),
            text: "not plain fields, commas and a newline".into(),
        })
    };
    while reader.read_byte_record(&mut record).map_err(read_err)? {
        line = record.position().map_or(line + 1, |p| p.line());
        if record.position().map(|p| p.byte()) != Some(next_line_at) {
            return not_plain(line - 1);
        }
        next_line_at += bytes_of(&record);
        if record.len() != names.len() {
            let message = format!("{} fields where the header has {}", record.len(), names.len());
            return Err(RunDirError::Curves { path: csv.to_path_buf(), line, message }.into());
        }
        let int = |i: usize| -> Option<i32> {
            let f = &record[i];
            let canonical = !f.is_empty() && f.iter().all(u8::is_ascii_digit) && (f.len() == 1 || f[0] != b'0');
            let v: u32 = std::str::from_utf8(f).ok().filter(|_| canonical)?.parse().ok()?;
            Some(v as i32)
        };
        let (Some(world), Some(seed), Some(trial)) = (int(0), int(2), int(3)) else {
            let i = [0, 2, 3].into_iter().find(|&i| int(i).is_none()).expect("one failed");
            return refuse(line, i, &record[i]);
        };
        let condition = match cols.conditions.iter().position(|c| c.name().as_bytes() == &record[1]) {
            Some(i) => i,
            None => match std::str::from_utf8(&record[1]).ok().and_then(|n| n.parse::<Condition>().ok()) {
                Some(c) => {
                    cols.conditions.push(c);
                    cols.conditions.len() - 1
                }
                None => return refuse(line, 1, &record[1]),
            },
        };
        cols.world.push(world);
        cols.condition.push(condition as u32);
        cols.seed.push(seed);
        cols.trial.push(trial);
        for (k, m) in kept_measures.iter().enumerate() {
            let (i, (values, def)) = (IDS.len() + k, &mut cols.measures[k]);
            let f = &record[i];
            if !m.required() && f.is_empty() {
                def.push(0);
                continue;
            }
            let Some(q) = stored(f, m.digits, m.on_grid) else { return refuse(line, i, f) };
            values.push(q);
            if !m.required() {
                def.push(1);
            }
        }
        if !axes.is_empty() {
            let w = world as u32 as usize;
            if seen_axes.len() <= w {
                seen_axes.resize(w + 1, None);
            }
            let text: Vec<u8> = {
                let mut t = Vec::new();
                for f in record.iter().skip(first_axis) {
                    t.extend_from_slice(f);
                    t.push(b',');
                }
                t
            };
            if seen_axes[w].as_ref().is_none_or(|(t, _)| *t != text) {
                let mut values = Vec::with_capacity(axes.len());
                for (j, f) in record.iter().enumerate().skip(first_axis) {
                    // Shortest form only, so that writing the double back gives the text.
                    let v = std::str::from_utf8(f).ok().and_then(|s| s.parse::<f64>().ok());
                    match v.filter(|v| v.is_finite() && v.to_string().as_bytes() == f) {
                        Some(v) => values.push(v),
                        None => return refuse(line, j, f),
                    }
                }
                seen_axes[w] = Some((text, values));
            }
            let (_, values) = seen_axes[w].as_ref().expect("just filled");
            for (c, v) in cols.axes.iter_mut().zip(values) {
                c.push(*v);
            }
        }
        cols.rows += 1;
        rows += 1;
        if cols.rows == group {
            cols.write(&mut w, kept).map_err(write_err)?;
        }
    }
    if next_line_at != length {
        return not_plain(line);
    }
    if cols.rows > 0 {
        cols.write(&mut w, kept).map_err(write_err)?;
    }
    let out_file = w.into_inner().map_err(write_err)?;
    let file = out_file.into_inner().map_err(|e| Error::Write { path: out.to_path_buf(), source: e.into_error() })?;
    let bytes = file.metadata().map_err(|source| Error::Write { path: out.to_path_buf(), source })?.len();
    Ok(Converted::Written { rows, bytes })
}
