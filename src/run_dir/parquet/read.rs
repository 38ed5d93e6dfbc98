//! curves.parquet's reader: row group by row group, every page header and the footer judged
//! before the parquet crate allocates what they claim, each measure given back as the CSV's
//! reader would have it.

use super::format::{as_in_csv, DECIMALS_KEY, PAGE_BYTES};
use super::pages;
use crate::error::{Error, Result, RunDirError};
use crate::records::Condition;
use crate::run_dir::measures::{self, Group, Measure, Row, IDS, MEASURES};
use crate::run_dir::metrics::BlockRow;
use parquet::basic::Type as Physical;
use parquet::column::reader::get_typed_column_reader;
use parquet::data_type::{ByteArray, ByteArrayType, DataType, DoubleType, Int32Type};
use parquet::file::reader::{FileReader, RowGroupReader};
use parquet::file::serialized_reader::SerializedFileReader;
use std::fs;
use std::path::{Path, PathBuf};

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
                    let c: Condition = text.parse().map_err(|why| bad(line, format!("column `condition`: {why}")))?;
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
