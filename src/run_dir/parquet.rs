//! A run's curves as Parquet, `curves.parquet`: what a big run's curves.csv becomes when the
//! run ends (`curves::finish`), 5 to 12 times smaller than the text, which pandas and polars
//! read in one call (`pandas.read_parquet`, `polars.read_parquet`). curves.csv stays the
//! journal while the run trains (appended, flushed, cut back by `resume`); this is written
//! from it, and `to_csv` gives its bytes back.
//!
//! Columns: curves.csv's, with its names, in its order. `world`, `seed` and `trial` are
//! unsigned 32-bit integers (delta-encoded), `condition` a string (dictionary), the measures
//! doubles (`measures::MEASURES`: the paper's required, a later group's nullable, an empty
//! CSV field a null), each sweep axis a double (dictionary). zstd, row groups of `ROW_GROUP` rows, data pages of up to
//! `PAGE_BYTES`.
//!
//! The values. The CSV writes each measure with d decimals (`Measure::digits`): 2 for the
//! percentages, 4 for the counts per trial (`fixations`), 6 for the means per step (`r_*`,
//! `p_distr`). The percentages and counts per trial take few values (a percentage of 50 test
//! trials has 51), which a dictionary holds whatever their bits: they are stored as the CSV's
//! doubles. The 6-decimal ones (`Measure::on_grid`) hardly repeat, and the double nearest a decimal has 52 bits of mantissa that no
//! compressor removes (they alone would cost 25 bytes a row). So a field m/10^6 is stored on a
//! grid: q = round(m·2^b / 10^d) / 2^b (exact integer arithmetic, halves away from zero), b
//! the least with 2^-b ≤ 10^-d, 20 for 6 decimals (`grid_bits`). |q − m/10^d| ≤ 2^-(b+1) =
//! 2^-21, under half the CSV's own step (never equal to it: 2^-b is not 10^-d). q has its low
//! mantissa bits zero, and byte-stream-split puts those zero bytes together for zstd: 2.1 to
//! 2.6 bytes a row for each such column, 13 bytes a row in all with the paper's and the trap
//! measures, about 27 with the gaze measures too (docs/outputs.md). A reader
//! outside the project sees q; `round(q, 6)` is the CSV's value. This module's reader gives
//! back exactly the double the CSV's text parses to, round(q·10^d) / 10^d (q·10^d is within
//! 0.48 of the integer m), so curves read from either file are equal bit for bit, and written
//! back as text they are the CSV's bytes. A value with |m| ≥ 2^40 (only a diverging
//! predictor's `p_distr` gets there) is kept as the CSV's double, off the grid; the reader
//! tells the two apart by |q·10^d| < 2^41.
//!
//! Only text in the form this version writes converts (a field with other decimals, an
//! exponent, a leading `+` or zero, an axis value not in its shortest form): anything else is
//! refused, naming the line and the column, so that `to_csv` always gives the bytes back.
//!
//! Over 450 lines on purpose: one format's writer, reader and the checks that its bytes come
//! back, in its one home.

mod pages;

use super::measures::{self, Group, Measure, Row, IDS, MEASURES};
use crate::error::{Error, Result, RunDirError};
use crate::records::Condition;
use crate::run_dir::metrics::BlockRow;
use parquet::basic::{Compression, Encoding, LogicalType, Repetition, Type as Physical, ZstdLevel};
use parquet::column::reader::get_typed_column_reader;
use parquet::data_type::{ByteArray, ByteArrayType, DataType, DoubleType, Int32Type};
use parquet::file::properties::WriterProperties;
use parquet::file::reader::{FileReader, RowGroupReader};
use parquet::file::serialized_reader::SerializedFileReader;
use parquet::file::writer::SerializedFileWriter;
use parquet::schema::types::{ColumnPath, Type};
use std::fs;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Rows per row group (64 blocks of 65,536 worlds): about 60 MB on disk, and 0.5 GB of memory
/// while writing. Each row group holds a dictionary per sweep axis, 512 kB for 65,536
/// distinct values: three such axes took 1.9 bytes a row with row groups of a million rows,
/// 0.80 with four million (with 4 MB pages).
pub const ROW_GROUP: usize = 1 << 22;
/// The most bytes a data page holds before compression: a page of dictionary indices spans
/// many blocks, so that zstd finds a block's sweep values again in the next (it compresses
/// each page alone). With the crate's default of 20,000 rows a page, three axes of 65,536
/// values took 7.1 bytes a row, with 4 MB pages 1.9 (row groups of a million rows); with 8 MB
/// pages and `ROW_GROUP` 0.73.
const PAGE_BYTES: usize = 8 << 20;
/// zstd's level, its default: on a 65,536-world file level 9 saved 1.8% of the bytes and took
/// 15 to 30% longer.
pub const ZSTD_LEVEL: i32 = 3;
/// A Parquet file's first (and last) four bytes.
pub const MAGIC: &[u8; 4] = b"PAR1";
/// The key-value metadata entry that records each measure's CSV decimals.
const DECIMALS_KEY: &str = "cumulearn.decimals";

/// Whether the file at `path` starts as a Parquet file does.
pub fn is_parquet(path: &Path) -> bool {
    use std::io::Read;
    let mut head = [0u8; 4];
    fs::File::open(path).and_then(|mut f| f.read_exact(&mut head)).is_ok() && &head == MAGIC
}

/// The grid's exponent for a measure with `digits` decimals: the least b with 2^-b ≤ 10^-d.
pub fn grid_bits(digits: usize) -> u32 {
    (0..).find(|&b| (1u64 << b) >= 10u64.pow(digits as u32)).expect("a power of two past any power of ten")
}

/// Bound on |m| (the field's digits as an integer) up to which a value is put on the grid.
const ON_GRID_BELOW: u64 = 1 << 40;

/// A measure's CSV field as stored, on the grid or not: `None` where the text is not in the
/// form `measures` writes with `digits` decimals (the caller refuses the file).
pub fn stored(field: &[u8], digits: usize, grid: bool) -> Option<f64> {
    let (negative, body) = match field.split_first() {
        Some((b'-', rest)) => (true, rest),
        _ => (false, field),
    };
    let point = body.len().checked_sub(digits + 1)?;
    let (int, frac) = (&body[..point], &body[point + 1..]);
    let digit = |c: &u8| c.is_ascii_digit();
    if body[point] != b'.' || int.is_empty() || (int.len() > 1 && int[0] == b'0') || !int.iter().all(digit) {
        return None;
    }
    if !frac.iter().all(digit) {
        return None;
    }
    // (More than 18 digits are past the grid's range and past u64's.)
    let m = int.iter().chain(frac).take(19).fold(0u64, |m, c| m * 10 + (c - b'0') as u64);
    let small = int.len() + digits <= 18 && m < ON_GRID_BELOW;
    let p = 10u64.pow(digits as u32);
    let magnitude = match (small, grid) {
        (true, true) => {
            let b = grid_bits(digits);
            // round(m·2^b / p), halves away from zero; m·2^(b+1) < 2^61.
            let k = ((m << (b + 1)) + p) / (2 * p);
            k as f64 / (1u64 << b) as f64
        }
        // The double nearest m/p, as parsing the text gives (m and p exact, one rounding).
        (true, false) => m as f64 / p as f64,
        _ => std::str::from_utf8(body).ok()?.parse().ok()?,
    };
    Some(if negative { -magnitude } else { magnitude })
}

/// The double a CSV reader gets from the field that `stored` made `q` of.
pub fn as_in_csv(q: f64, digits: usize) -> f64 {
    let p = 10u64.pow(digits as u32) as f64;
    let scaled = q.abs() * p;
    if scaled < (2 * ON_GRID_BELOW) as f64 {
        let magnitude = scaled.round() / p;
        if q.is_sign_negative() {
            -magnitude
        } else {
            magnitude
        }
    } else {
        q
    }
}

/// What `from_csv` did.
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
    /// Indices into `Condition::ALL`.
    condition: Vec<u8>,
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
            Condition::ALL.iter().map(|c| ByteArray::from(c.name().as_bytes().to_vec())).collect();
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
fn from_csv_in_groups(csv: &Path, out: &Path, group: usize) -> Result<Converted> {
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
        let Some(condition) = Condition::ALL.iter().position(|c| c.name().as_bytes() == &record[1]) else {
            return refuse(line, 1, &record[1]);
        };
        cols.world.push(world);
        cols.condition.push(condition as u8);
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

/// A curves.parquet opened for reading, row group by row group.
pub struct ParquetCurves {
    path: PathBuf,
    reader: SerializedFileReader<fs::File>,
    pub axes: Vec<String>,
    /// The measures' groups the file carries.
    pub kept: Group,
    /// Each measure's CSV decimals, in `MEASURES`' order (the file's record of them, else
    /// this version's).
    digits: Vec<usize>,
    /// Where reading has got to.
    at: Cursor,
    /// The file again, for reading page headers.
    scan: fs::File,
}

/// A reader's place in the file: the next row group, the current one's columns and the
/// rows left in them, the CSV line of the next row.
struct Cursor {
    group: usize,
    columns: Vec<Column>,
    left: usize,
    line: u64,
}

impl ParquetCurves {
    pub fn open(path: &Path) -> Result<ParquetCurves> {
        let bad = |message: String| Error::from(RunDirError::Curves { path: path.to_path_buf(), line: 0, message });
        let file = fs::File::open(path).map_err(|source| Error::Read { path: path.to_path_buf(), source })?;
        let length = file.metadata().map_err(|source| Error::Read { path: path.to_path_buf(), source })?.len();
        let scan = file.try_clone().map_err(|source| Error::Read { path: path.to_path_buf(), source })?;
        let reader = SerializedFileReader::new(file).map_err(|e| bad(e.to_string()))?;
        check_footer(reader.metadata(), length).map_err(bad)?;
        let meta = reader.metadata().file_metadata();
        let names: Vec<String> = meta.schema_descr().columns().iter().map(|c| c.name().to_string()).collect();
        let Some(kept) = measures::kept_in(&names) else {
            return Err(bad(format!("the columns must start with {}", measures::required_columns().join(","))));
        };
        let axes = names[IDS.len() + measures::count(kept)..].to_vec();
        let mut digits: Vec<usize> = MEASURES.iter().map(|m| m.digits).collect();
        let recorded = meta.key_value_metadata().and_then(|kv| kv.iter().find(|e| e.key == DECIMALS_KEY));
        if let Some(text) = recorded.and_then(|e| e.value.as_deref()) {
            for entry in text.split(',') {
                let parsed = entry.split_once('=').and_then(|(m, d)| Some((m, d.parse::<usize>().ok()?)));
                let at = parsed.and_then(|(m, d)| Some((MEASURES.iter().position(|x| x.name == m)?, d)));
                match at {
                    Some((i, d)) if d <= 12 => digits[i] = d,
                    _ => return Err(bad(format!("metadata {DECIMALS_KEY}: `{entry}` is not MEASURE=DECIMALS"))),
                }
            }
        }
        Ok(ParquetCurves {
            path: path.to_path_buf(),
            reader,
            axes,
            kept,
            digits,
            at: Cursor { group: 0, columns: Vec::new(), left: 0, line: 2 },
            scan,
        })
    }

    pub fn groups(&self) -> usize {
        self.reader.num_row_groups()
    }

    /// The rows the footer claims (checked against its row groups when the file opened).
    pub fn rows(&self) -> u64 {
        self.reader.metadata().file_metadata().num_rows() as u64
    }

    /// Every row in order, `SLICE` rows at a time to `each`, each measure as the CSV's reader
    /// would have it.
    pub fn for_each(&mut self, mut each: impl FnMut(Vec<Row>) -> Result<()>) -> Result<()> {
        while let Some(rows) = self.next_slice()? {
            each(rows)?;
        }
        Ok(())
    }

    /// The next `SLICE` rows (fewer at a row group's end), `None` after the last: one slice
    /// of every column in memory at a time.
    pub fn next_slice(&mut self) -> Result<Option<Vec<Row>>> {
        let bad = |path: &Path, line: u64, message: String| {
            Error::from(RunDirError::Curves { path: path.to_path_buf(), line, message })
        };
        while self.at.left == 0 {
            if self.at.group == self.groups() {
                return Ok(None);
            }
            let rg =
                self.reader.get_row_group(self.at.group).map_err(|e| bad(&self.path, self.at.line, e.to_string()))?;
            self.at.left = rg.metadata().num_rows() as usize;
            // Every page header judged before the crate allocates what it claims.
            for c in rg.metadata().columns() {
                let start = c.dictionary_page_offset().unwrap_or(c.data_page_offset()) as u64;
                let end = start + c.compressed_size() as u64;
                pages::check_chunk(&mut self.scan, start, end, self.at.left as u64).map_err(|e| {
                    let g = self.at.group;
                    bad(&self.path, self.at.line, format!("column `{}` of row group {g}: {e}", c.column_descr().name()))
                })?;
            }
            self.at.columns.clear();
            for i in 0..rg.metadata().num_columns() {
                self.at.columns.push(Column::open(&*rg, i).map_err(|e| bad(&self.path, self.at.line, e))?);
            }
            self.at.group += 1;
        }
        let (k, line) = (SLICE.min(self.at.left), self.at.line);
        for c in &mut self.at.columns {
            // The parquet crate panics on some damaged pages (a dictionary index
            // without its dictionary): a refusal of the file, not a crash.
            let read = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| c.read(k)));
            read.unwrap_or_else(|p| Err(format!("column `{}`: a damaged page ({})", c.name, panic_text(&p))))
                .map_err(|e| bad(&self.path, line, e))?;
        }
        let rows = self.rows_of(&self.at.columns, k, line)?;
        self.at.left -= k;
        self.at.line += k as u64;
        Ok(Some(rows))
    }

    /// The `k` rows just read into `columns`, the first of them at `line` (of the CSV).
    fn rows_of(&self, columns: &[Column], k: usize, line: u64) -> Result<Vec<Row>> {
        let bad =
            |line: u64, message: String| Error::from(RunDirError::Curves { path: self.path.clone(), line, message });
        let ints = |i: usize| match &columns[i].data {
            Data::Int(_, v) => Ok(v),
            _ => Err(bad(line, format!("column `{}` is not 32-bit integers", columns[i].name))),
        };
        let doubles = |i: usize| match &columns[i].data {
            Data::Double(_, v, def) => Ok((v, def)),
            _ => Err(bad(line, format!("column `{}` is not doubles", columns[i].name))),
        };
        let (world, seed, trial) = (ints(0)?, ints(2)?, ints(3)?);
        let Data::Strings(_, names) = &columns[1].data else {
            return Err(bad(line, "column `condition` is not strings".into()));
        };
        let kept_measures: Vec<&Measure> = measures::kept(self.kept).collect();
        let columns_of: Vec<_> = (0..kept_measures.len()).map(|k| doubles(IDS.len() + k)).collect::<Result<_>>()?;
        let first_axis = IDS.len() + kept_measures.len();
        let axes: Vec<_> = (0..self.axes.len()).map(|j| doubles(first_axis + j).map(|c| c.0)).collect::<Result<_>>()?;
        let mut by_name: Vec<(&[u8], Condition)> = Vec::new();
        // A nullable column's values are packed: each present one is the next.
        let mut next = vec![0usize; kept_measures.len()];
        let mut rows = Vec::with_capacity(k);
        for r in 0..k {
            let line = line + r as u64;
            let name = names[r].data();
            let condition = match by_name.iter().find(|(b, _)| *b == name) {
                Some(&(_, c)) => c,
                None => {
                    let text = String::from_utf8_lossy(name);
                    let c = Condition::ALL
                        .into_iter()
                        .find(|c| c.name() == text)
                        .ok_or_else(|| bad(line, format!("column `condition`: unknown condition `{text}`")))?;
                    by_name.push((name, c));
                    c
                }
            };
            let mut block = BlockRow::default();
            let mut finite = true;
            for (j, m) in kept_measures.iter().enumerate() {
                let (values, def) = columns_of[j];
                let at = if m.required() {
                    Some(r)
                } else if def[r] > 0 {
                    next[j] += 1;
                    Some(next[j] - 1)
                } else {
                    None
                };
                let value = at.map(|i| as_in_csv(values[i], self.digits[j]));
                finite &= value.is_none_or(f64::is_finite);
                (m.set)(&mut block, value);
            }
            if !(finite && axes.iter().all(|a| a[r].is_finite())) {
                return Err(bad(line, "a value is not a finite number".into()));
            }
            rows.push(Row {
                world: world[r] as u32 as usize,
                condition,
                seed: seed[r] as u32,
                trial: trial[r] as u32,
                block,
                axes: axes.iter().map(|a| a[r]).collect(),
            });
        }
        Ok(rows)
    }
}

/// What a file's footer claims, checked against the file before any of it is read: every
/// column chunk starts and ends inside the file, no row group holds more bytes than the file
/// or a negative count of rows, and the rows claimed are the row groups' sum. (The parquet
/// crate panics on a negative offset, and would read a row group longer than the file until
/// it failed.)
fn check_footer(meta: &parquet::file::metadata::ParquetMetaData, length: u64) -> std::result::Result<(), String> {
    let mut rows = 0i64;
    for (g, rg) in meta.row_groups().iter().enumerate() {
        if rg.num_rows() < 0 {
            return Err(format!("its footer claims {} rows in row group {g}", rg.num_rows()));
        }
        rows = rows.saturating_add(rg.num_rows());
        for c in rg.columns() {
            let start = c.dictionary_page_offset().unwrap_or(c.data_page_offset());
            let size = c.compressed_size();
            let inside = start >= 0 && size >= 0 && (start as u64).saturating_add(size as u64) <= length;
            if !inside {
                return Err(format!(
                    "its footer puts column `{}` of row group {g} at bytes {start} to {} of a {length}-byte file",
                    c.column_descr().name(),
                    start.saturating_add(size)
                ));
            }
        }
    }
    let claimed = meta.file_metadata().num_rows();
    if claimed != rows {
        return Err(format!("its footer claims {claimed} rows, its row groups {rows}"));
    }
    Ok(())
}

/// A caught panic's message.
fn panic_text(p: &Box<dyn std::any::Any + Send>) -> String {
    p.downcast_ref::<String>().cloned().or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string())).unwrap_or_default()
}

/// About the most memory a reader holds at once: a decompressed page of every column (the
/// ids, every measure and up to four sweep axes) and a slice of rows (`Row`, about 200 bytes
/// each). 224 MB measured with three axes (`slurm status`, docs/commands.md).
pub const READER_BYTES: u64 = (PAGE_BYTES * (IDS.len() + MEASURES.len() + 4)) as u64 + SLICE as u64 * 200;

/// Rows read from every column at a time.
pub const SLICE: usize = 1 << 16;

/// One column of a row group while it is read: its reader and the values of the last slice
/// (the present ones; with the definition levels for a nullable column).
struct Column {
    name: String,
    optional: bool,
    data: Data,
}

enum Data {
    Int(parquet::column::reader::ColumnReaderImpl<Int32Type>, Vec<i32>),
    Strings(parquet::column::reader::ColumnReaderImpl<ByteArrayType>, Vec<ByteArray>),
    Double(parquet::column::reader::ColumnReaderImpl<DoubleType>, Vec<f64>, Vec<i16>),
}

impl Column {
    fn open(rg: &dyn RowGroupReader, i: usize) -> std::result::Result<Column, String> {
        let descr = rg.metadata().column(i).column_descr();
        let name = descr.name().to_string();
        let reader = rg.get_column_reader(i).map_err(|e| format!("column `{name}`: {e}"))?;
        let data = match descr.physical_type() {
            Physical::INT32 => Data::Int(get_typed_column_reader(reader), Vec::new()),
            Physical::BYTE_ARRAY => Data::Strings(get_typed_column_reader(reader), Vec::new()),
            Physical::DOUBLE => Data::Double(get_typed_column_reader(reader), Vec::new(), Vec::new()),
            t => return Err(format!("column `{name}` is of type {t}")),
        };
        Ok(Column { name, optional: descr.max_def_level() > 0, data })
    }

    /// The next `k` rows' values, in place of the last slice's.
    fn read(&mut self, k: usize) -> std::result::Result<(), String> {
        fn read<T: DataType>(
            r: &mut parquet::column::reader::ColumnReaderImpl<T>,
            values: &mut Vec<T::T>,
            mut def: Option<&mut Vec<i16>>,
            k: usize,
        ) -> parquet::errors::Result<usize> {
            values.clear();
            if let Some(d) = def.as_mut() {
                d.clear();
            }
            let mut read = 0;
            while read < k {
                let (records, _, _) = r.read_records(k - read, def.as_deref_mut(), None, values)?;
                if records == 0 {
                    break;
                }
                read += records;
            }
            Ok(read)
        }
        let optional = self.optional;
        let read = match &mut self.data {
            Data::Int(r, v) => read(r, v, None, k),
            Data::Strings(r, v) => read(r, v, None, k),
            Data::Double(r, v, def) => read(r, v, Some(def).filter(|_| optional), k),
        };
        match read {
            Ok(n) if n == k => Ok(()),
            Ok(n) => Err(format!("column `{}` ends {} rows early", self.name, k - n)),
            Err(e) => Err(format!("column `{}`: {e}", self.name)),
        }
    }
}

/// Writes the curves of `parquet` as text at `csv`: curves.csv's bytes, as they were before
/// `from_csv` (the module header says why).
pub fn to_csv(parquet: &Path, csv: &Path) -> Result<()> {
    let mut p = ParquetCurves::open(parquet)?;
    let mut w = super::CurvesWriter::create(csv, &p.axes, p.kept)?;
    p.for_each(|rows| w.write_rows(&rows))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run_dir::Curves;

    /// A few million numbers of every size a measure takes, from a fixed seed.
    fn numbers() -> Vec<f64> {
        let mut x = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = move || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut v: Vec<f64> = (0..200_000).map(|_| next()).collect();
        v.extend((0..100_000).map(|_| 100.0 * next()));
        v.extend((0..100_000).map(|_| -5.0 * next()));
        v.extend((0..50_000).map(|_| 10f64.powf(16.0 * next() - 4.0)));
        // Halves of the CSV's steps and of the grid, and the edges of the grid's range.
        for d in [2, 4, 6] {
            let (step, cell) = (10f64.powi(-(d as i32)), 0.5f64.powi(grid_bits(d) as i32));
            v.extend((0..2000).map(|i| (i as f64 + 0.5) * step));
            v.extend((0..2000).map(|i| (i as f64 + 0.5) * cell));
            let edge = ON_GRID_BELOW as f64 * step;
            v.extend((-3..=3).map(|i| edge + i as f64 * step));
        }
        v.extend([0.0, -0.0, -1e-9, 1e-9, 0.004999, 0.005, 99.995, 100.0, 1e15, -1e15, 123456789.0]);
        v
    }

    #[test]
    fn the_grid_is_the_coarsest_power_of_two_within_the_csvs_step() {
        assert_eq!([2, 4, 6].map(grid_bits), [7, 14, 20]);
        for d in [2, 4, 6] {
            let b = grid_bits(d) as i32;
            assert!(2f64.powi(-b) <= 10f64.powi(-(d as i32)) && 2f64.powi(1 - b) > 10f64.powi(-(d as i32)));
        }
    }

    #[test]
    fn a_stored_value_is_within_half_a_cell_and_gives_the_csvs_double_and_text_back() {
        for d in [2, 4, 6] {
            let half_cell = 0.5f64.powi(grid_bits(d) as i32 + 1);
            for x in numbers() {
                let text = format!("{x:.d$}");
                let csv: f64 = text.parse().unwrap();
                let exact = stored(text.as_bytes(), d, false).unwrap_or_else(|| panic!("`{text}` refused"));
                assert_eq!(exact.to_bits(), csv.to_bits(), "{text}: off the grid it is the CSV's double");
                let q = stored(text.as_bytes(), d, true).unwrap();
                if csv.abs() * 10f64.powi(d as i32) < ON_GRID_BELOW as f64 {
                    assert!((q - csv).abs() <= half_cell, "{text}: {q} is {} off", (q - csv).abs());
                    assert_eq!((q * (1u64 << grid_bits(d)) as f64).fract(), 0.0, "{text}: {q} is off the grid");
                } else {
                    assert_eq!(q.to_bits(), csv.to_bits(), "{text}: a large value is kept as it is");
                }
                assert_eq!(format!("{q:.d$}"), text, "{q} written back");
                let back = as_in_csv(q, d);
                assert_eq!(back.to_bits(), csv.to_bits(), "{text}: {back} is not the CSV's {csv}");
            }
        }
    }

    #[test]
    fn text_in_another_form_is_refused() {
        for (field, d) in [
            ("0.1", 6),
            ("1.500", 2),
            ("+1.50", 2),
            ("01.50", 2),
            (".50", 2),
            ("1e2", 2),
            ("", 2),
            ("-", 2),
            ("1.5x", 2),
            ("NaN", 6),
            ("inf", 6),
        ] {
            for grid in [false, true] {
                assert_eq!(stored(field.as_bytes(), d, grid), None, "`{field}` with {d} decimals");
            }
        }
        for grid in [false, true] {
            assert_eq!(stored(b"-0.00", 2, grid).map(f64::to_bits), Some((-0.0f64).to_bits()));
        }
    }

    /// The trap-flicker run's committed curves (80,000 rows, two sweep axes) as a plain file in
    /// `dir`.
    fn committed(dir: &Path) -> PathBuf {
        let text = super::super::curves::testing::committed_text("results/trap-flicker/curves.csv.gz");
        let path = dir.join("curves.csv");
        fs::write(&path, text).unwrap();
        path
    }

    #[test]
    fn a_run_read_back_from_parquet_equals_its_csv_bit_for_bit_and_gives_its_bytes_back() {
        let dir = tempfile::tempdir().unwrap();
        let csv = committed(dir.path());
        let pq = dir.path().join("curves.parquet");
        // Row groups of 7,000 rows: several, none starting at a block.
        let Converted::Written { rows, bytes } = from_csv_in_groups(&csv, &pq, 7000).unwrap() else { panic!() };
        assert_eq!(rows, 80_000);
        // 12.9 bytes a row with the paper's and the trap measures; the six gaze measures (four
        // on the grid) bring it to 27.4 at these small row groups, against 147 of text.
        assert!(bytes < 30 * rows, "{bytes} bytes for {rows} rows");
        let (a, b) = (Curves::read(&csv).unwrap(), Curves::read(&pq).unwrap());
        assert_eq!(a.axes, ["learning.Re", "world.distractor_flicker"]);
        assert!(a.worlds.iter().flat_map(|w| &w.rows).any(|r| r.p_distr.is_none()), "some p_distr are empty");
        assert!(a == b, "the curves read from Parquet differ from the CSV's");
        let again = dir.path().join("again.csv");
        to_csv(&pq, &again).unwrap();
        assert!(fs::read(&again).unwrap() == fs::read(&csv).unwrap(), "the text written back differs");
        assert_eq!(ParquetCurves::open(&pq).unwrap().groups(), 12);
    }

    #[test]
    fn an_empty_trap_measure_is_a_null_and_a_file_without_them_has_no_such_columns() {
        use super::super::curves::testing::{row, HEADER};
        let dir = tempfile::tempdir().unwrap();
        let (csv, pq) = (dir.path().join("curves.csv"), dir.path().join("curves.parquet"));
        let r = |w: usize, trial: u32, trap: &str| row(w, "progress", 7, trial, 50.0).replace('\n', trap);
        let text = format!("{HEADER},fixations,p_distr\n{}{}", r(0, 500, ",0.5000,\n"), r(0, 1000, ",,0.250000\n"));
        fs::write(&csv, &text).unwrap();
        assert!(matches!(from_csv(&csv, &pq).unwrap(), Converted::Written { rows: 2, .. }));
        let file = SerializedFileReader::new(fs::File::open(&pq).unwrap()).unwrap();
        let descr = file.metadata().file_metadata().schema_descr();
        let column = |name: &str| (0..descr.num_columns()).find(|&i| descr.column(i).name() == name).unwrap();
        for (name, nulls) in [("fixations", 1), ("p_distr", 1)] {
            let chunk = file.metadata().row_group(0).column(column(name));
            assert_eq!(descr.column(column(name)).self_type().get_basic_info().repetition(), Repetition::OPTIONAL);
            assert_eq!(chunk.statistics().and_then(|s| s.null_count_opt()), Some(nulls), "{name}");
        }
        let w = &Curves::read(&pq).unwrap().worlds[0];
        assert_eq!(
            w.rows.iter().map(|r| (r.fixations, r.p_distr)).collect::<Vec<_>>(),
            [(Some(0.5), None), (None, Some(0.25))]
        );
        // Curves from before the trap measures.
        fs::write(&csv, format!("{HEADER}\n{}", row(0, "intrinsic", 1, 500, 12.0))).unwrap();
        from_csv(&csv, &pq).unwrap();
        let p = ParquetCurves::open(&pq).unwrap();
        assert!(p.kept == Group::Paper && p.axes.is_empty());
        assert_eq!(
            SerializedFileReader::new(fs::File::open(&pq).unwrap())
                .unwrap()
                .metadata()
                .file_metadata()
                .schema_descr()
                .num_columns(),
            11
        );
    }

    #[test]
    fn a_file_in_another_form_is_refused_naming_the_line_and_the_column() {
        use super::super::curves::testing::{row, HEADER};
        let dir = tempfile::tempdir().unwrap();
        let (csv, pq) = (dir.path().join("curves.csv"), dir.path().join("curves.parquet"));
        let good = row(0, "intrinsic", 1, 500, 12.0);
        // The tests' rows write the reinforcements with 6 decimals; an older form had fewer.
        let old = good.replace("0.300000", "0.3");
        fs::write(&csv, format!("{HEADER}\n{good}{old}")).unwrap();
        let refused = from_csv(&csv, &pq).unwrap();
        assert_eq!(refused, Converted::Refused { line: 3, column: "r_touch".into(), text: "0.3".into() });
        let axis = format!("{HEADER},learning.Re\n{}", good.replace('\n', ",5.0\n"));
        fs::write(&csv, axis).unwrap();
        assert!(matches!(from_csv(&csv, &pq).unwrap(), Converted::Refused { line: 2, ref text, .. } if text == "5.0"));
    }

    /// Text that `to_csv` would not give back byte for byte is refused though every field
    /// reads: "\r\n" line ends, a quoted field, a last line without its newline.
    #[test]
    fn text_whose_bytes_would_not_come_back_is_refused() {
        use super::super::curves::testing::{row, HEADER};
        let dir = tempfile::tempdir().unwrap();
        let (csv, pq) = (dir.path().join("curves.csv"), dir.path().join("curves.parquet"));
        let good = format!("{HEADER}\n{}{}", row(0, "intrinsic", 1, 500, 12.0), row(1, "intrinsic", 2, 500, 14.0));
        fs::write(&csv, &good).unwrap();
        assert!(matches!(from_csv(&csv, &pq).unwrap(), Converted::Written { rows: 2, .. }));
        let quoted = good.replacen(",intrinsic,", ",\"intrinsic\",", 2);
        for (text, line) in [(good.replace('\n', "\r\n"), 1), (quoted, 2), (good.trim_end().to_string(), 3)] {
            fs::write(&csv, &text).unwrap();
            let got = from_csv(&csv, &pq).unwrap();
            assert!(matches!(got, Converted::Refused { line: l, .. } if l == line), "{text:?}: {got:?}");
        }
    }
}
