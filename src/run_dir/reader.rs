//! A run's curves read row by row in the order they were written, in memory that does not
//! grow with the file: a line of text at a time (plain or gzipped) or a slice of
//! `parquet::SLICE` rows of a Parquet row group. Every reader of curves goes through
//! `CurvesReader`: `Curves::read`, which gathers them, and the commands that fold them as they
//! pass (the summary's measures, `plot`, `merge`, `slurm status`).
//!
//! Two bounds refuse a file that is no curves file before it is all read: a gzipped one that
//! expands past `GZ_RATIO` times its size (a bomb), and, where the caller knows the run's
//! config, a file with more rows than the run can have written (`with_bound`; a Parquet footer
//! is judged by its claim, before any row is read).

use super::measures::{self, Group, Row};
use super::parquet::ParquetCurves;
use crate::error::{Error, Result, RunDirError};
use crate::records::Condition;
use crate::run_dir::metrics::BlockRow;
use std::fs;
use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};

/// The most a gzipped curves file may expand, as a multiple of its size...
pub const GZ_RATIO: u64 = 100;
/// ...and in any case up to this many bytes.
pub const GZ_FLOOR: u64 = 64 << 20;

/// A run's size as one of its files gives it: its worlds, its training trials, that file.
#[derive(Clone, Copy, Debug)]
pub struct RunSize {
    pub worlds: u64,
    pub trials: u32,
    pub file: &'static str,
}

/// A curves file open for reading, its header read.
pub struct CurvesReader {
    path: PathBuf,
    /// The sweep axes, in the order of each row's `axes`.
    pub axes: Vec<String>,
    /// The measures' groups the file carries.
    pub kept: Group,
    source: Source,
    /// Rows read so far.
    rows: u64,
    /// The line (of the text; of the CSV it stands for, in Parquet) of the last row read.
    line: u64,
    /// The most rows the file may hold, and why.
    bound: Option<(u64, String)>,
}

enum Source {
    Text { records: csv::Reader<CompleteLines<Box<dyn BufRead>>>, header: csv::StringRecord, record: csv::StringRecord },
    Parquet { file: Box<ParquetCurves>, slice: std::vec::IntoIter<Row> },
}

impl CurvesReader {
    /// Opens curves text (plain or gzipped) or Parquet and reads its header.
    pub fn open(path: &Path) -> Result<CurvesReader> {
        let bad =
            |line: u64, message: String| Error::from(RunDirError::Curves { path: path.to_path_buf(), line, message });
        if super::parquet::is_parquet(path) {
            let file = ParquetCurves::open(path)?;
            let (axes, kept) = (file.axes.clone(), file.kept);
            let source = Source::Parquet { file: Box::new(file), slice: Vec::new().into_iter() };
            return Ok(CurvesReader { path: path.to_path_buf(), axes, kept, source, rows: 0, line: 1, bound: None });
        }
        let text = text_reader(path)?;
        let mut records = csv::ReaderBuilder::new().flexible(true).from_reader(CompleteLines::new(text));
        let header = records.headers().map_err(|e| bad(1, error_text(&e)))?.clone();
        let names: Vec<&str> = header.iter().collect();
        let Some(kept) = measures::kept_in(&names) else {
            return Err(bad(1, format!("the header must start with {}", measures::required_columns().join(","))));
        };
        let first_axis = measures::IDS.len() + measures::count(kept);
        let axes: Vec<String> = header.iter().skip(first_axis).map(String::from).collect();
        let source = Source::Text { records, header, record: csv::StringRecord::new() };
        Ok(CurvesReader { path: path.to_path_buf(), axes, kept, source, rows: 0, line: 1, bound: None })
    }

    /// `open`, refused past the rows a run of `size` can have written (where it is known):
    /// a world tests at most once a training trial, and at trial 0.
    pub fn open_in_run(path: &Path, size: Option<RunSize>) -> Result<CurvesReader> {
        let reader = CurvesReader::open(path)?;
        let Some(RunSize { worlds, trials, file }) = size else { return Ok(reader) };
        let why = format!("its {file} allows ({worlds} worlds of {trials} trials, each tested at most once a trial)");
        reader.with_bound(worlds.saturating_mul(u64::from(trials) + 1), why)
    }

    /// Refuses the file, naming `why`, once it holds more than `rows` rows; a Parquet file
    /// whose footer claims more is refused now, before a row is read.
    pub fn with_bound(mut self, rows: u64, why: String) -> Result<CurvesReader> {
        if let Source::Parquet { file, .. } = &self.source {
            if file.rows() > rows {
                let message = format!("its footer claims {} rows, more than the {rows} {why}", file.rows());
                return Err(self.error(0, message));
            }
        }
        self.bound = Some((rows, why));
        Ok(self)
    }

    /// The file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The line of the last row read (1 before the first).
    pub fn line(&self) -> u64 {
        self.line
    }

    /// For curves text, its header and the last row's fields as the text holds them, with the
    /// byte the row's line starts at; `None` for Parquet. The Parquet conversion holds them
    /// against the text the writer would write.
    pub fn text(&self) -> Option<(&csv::StringRecord, &csv::StringRecord, u64)> {
        match &self.source {
            Source::Text { header, record, .. } => Some((header, record, record.position().map_or(0, |p| p.byte()))),
            Source::Parquet { .. } => None,
        }
    }

    /// Whether text after the last newline was left out (a row not yet complete), once every
    /// row is read.
    pub fn unfinished(&self) -> bool {
        matches!(&self.source, Source::Text { records, .. } if records.get_ref().unfinished)
    }

    /// A refusal of the file at `line`.
    pub fn error(&self, line: u64, message: String) -> Error {
        RunDirError::Curves { path: self.path.clone(), line, message }.into()
    }

    /// The next row, `None` at the end (an unfinished last line of text is no row).
    pub fn next_row(&mut self) -> Result<Option<Row>> {
        let row = match &mut self.source {
            Source::Text { records, header, record } => {
                let more = records.read_record(record).map_err(|e| {
                    let line = e.position().map_or(self.line + 1, |p| p.line());
                    Error::from(RunDirError::Curves { path: self.path.clone(), line, message: error_text(&e) })
                })?;
                if !more {
                    return Ok(None);
                }
                self.line = record.position().map_or(self.line + 1, |p| p.line());
                let row = parse_row(record, header, self.kept).map_err(|m| {
                    Error::from(RunDirError::Curves { path: self.path.clone(), line: self.line, message: m })
                })?;
                Some(row)
            }
            Source::Parquet { file, slice } => {
                if slice.len() == 0 {
                    match file.next_slice()? {
                        Some(rows) => *slice = rows.into_iter(),
                        None => return Ok(None),
                    }
                }
                self.line += 1;
                slice.next()
            }
        };
        self.rows += 1;
        if let Some((most, why)) = &self.bound {
            if self.rows > *most {
                let message = format!("it holds more than the {most} rows {why}: refused without reading the rest");
                return Err(self.error(self.line, message));
            }
        }
        Ok(row)
    }

    /// `each` on every row in order; a sentence it returns refuses the file at that row's
    /// line. A file without a row is refused: it has no test block yet.
    pub fn for_each(mut self, mut each: impl FnMut(Row) -> std::result::Result<(), String>) -> Result<()> {
        while let Some(row) = self.next_row()? {
            each(row).map_err(|m| self.error(self.line, m))?;
        }
        if self.rows == 0 {
            return Err(self.error(1, "no test blocks yet".into()));
        }
        Ok(())
    }
}

/// A csv error's text, with the file's own sentence where it was a read that failed.
fn error_text(e: &csv::Error) -> String {
    match e.kind() {
        csv::ErrorKind::Io(io) => io.to_string(),
        _ => e.to_string(),
    }
}

/// A curves text's bytes, gunzipped where it starts with gzip's magic bytes, and then refused
/// once it expands past `GZ_RATIO` times the file (and `GZ_FLOOR`): curves text gzips 4 to 12
/// times (docs/outputs.md), so past that it is no curves file but a bomb.
pub fn text_reader(path: &Path) -> Result<Box<dyn BufRead>> {
    let err = |source| Error::Read { path: path.to_path_buf(), source };
    let mut file = BufReader::with_capacity(1 << 16, fs::File::open(path).map_err(err)?);
    if !file.fill_buf().map_err(err)?.starts_with(&[0x1f, 0x8b]) {
        return Ok(Box::new(file));
    }
    let size = file.get_ref().metadata().map_err(err)?.len();
    let limit = size.saturating_mul(GZ_RATIO).max(GZ_FLOOR);
    let guarded = Guarded { inner: flate2::bufread::MultiGzDecoder::new(file), left: limit, limit, size };
    Ok(Box::new(BufReader::with_capacity(1 << 16, guarded)))
}

/// A gzip stream cut off with an error once it has given `limit` bytes.
struct Guarded<R> {
    inner: R,
    left: u64,
    limit: u64,
    size: u64,
}

impl<R: Read> Read for Guarded<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        // One byte past the limit tells a file of exactly `limit` bytes from a longer one.
        let want = buf.len().min(self.left.saturating_add(1).min(usize::MAX as u64) as usize);
        let n = self.inner.read(&mut buf[..want])?;
        if n as u64 > self.left {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidData,
                format!(
                    "it expands past {} bytes, {GZ_RATIO} times its {} (curves text gzips 4 to 12 times): refused without expanding the rest",
                    self.limit, self.size
                ),
            ));
        }
        self.left -= n as u64;
        Ok(n)
    }
}

/// The longest line a curves file may have: a row of every measure and a few dozen sweep axes
/// is under 2,000 bytes.
pub const MAX_LINE: u64 = 1 << 20;

/// Text up to its last newline: rows are appended as blocks end, so text after the last
/// newline is a row not yet complete, left out.
pub struct CompleteLines<R> {
    inner: R,
    line: Vec<u8>,
    at: usize,
    /// Whether an unfinished last line was left out.
    unfinished: bool,
}

impl<R: BufRead> CompleteLines<R> {
    pub fn new(inner: R) -> CompleteLines<R> {
        CompleteLines { inner, line: Vec::new(), at: 0, unfinished: false }
    }
}

impl<R: BufRead> Read for CompleteLines<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        if self.at == self.line.len() {
            self.line.clear();
            self.at = 0;
            (&mut self.inner).take(MAX_LINE + 1).read_until(b'\n', &mut self.line)?;
            if self.line.len() as u64 > MAX_LINE {
                let message = format!("a line runs past {MAX_LINE} bytes (a row is a few hundred): no curves file");
                return Err(std::io::Error::new(std::io::ErrorKind::InvalidData, message));
            }
            if self.line.last() != Some(&b'\n') {
                self.unfinished |= !self.line.is_empty();
                self.line.clear();
                return Ok(0);
            }
        }
        let n = buf.len().min(self.line.len() - self.at);
        buf[..n].copy_from_slice(&self.line[self.at..self.at + n]);
        self.at += n;
        Ok(n)
    }
}

/// One record as a row, its measures those of the groups up to `kept`.
fn parse_row(rec: &csv::StringRecord, header: &csv::StringRecord, kept: Group) -> std::result::Result<Row, String> {
    if rec.len() != header.len() {
        return Err(format!("{} fields where the header has {}", rec.len(), header.len()));
    }
    fn num<T: std::str::FromStr>(
        rec: &csv::StringRecord,
        header: &csv::StringRecord,
        i: usize,
    ) -> std::result::Result<T, String> {
        rec[i].parse().map_err(|_| format!("column `{}`: `{}` is not a number", &header[i], &rec[i]))
    }
    let condition: Condition = rec[1].parse().map_err(|why| format!("column `condition`: {why}"))?;
    let finite = |i: usize| -> std::result::Result<f64, String> {
        let x: f64 = num(rec, header, i)?;
        x.is_finite()
            .then_some(x)
            .ok_or_else(|| format!("column `{}`: `{}` is not a finite number", &header[i], &rec[i]))
    };
    // A later group's measure may be empty (no step to measure); every other field holds a number.
    let mut block = BlockRow::default();
    let mut i = measures::IDS.len();
    for m in measures::kept(kept) {
        let value = if rec[i].is_empty() && !m.required() { None } else { Some(finite(i)?) };
        (m.set)(&mut block, value);
        i += 1;
    }
    let axes = (i..rec.len()).map(finite).collect::<std::result::Result<_, _>>()?;
    Ok(Row {
        world: num(rec, header, 0)?,
        condition,
        seed: num(rec, header, 2)?,
        trial: num(rec, header, 3)?,
        block,
        axes,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn complete_lines_drop_an_unfinished_last_line_and_keep_every_finished_one() {
        let mut out = String::new();
        CompleteLines::new(&b"a,b\n1,2\n3,"[..]).read_to_string(&mut out).unwrap();
        assert_eq!(out, "a,b\n1,2\n");
        out.clear();
        CompleteLines::new(&b"a,b\n1,2\n"[..]).read_to_string(&mut out).unwrap();
        assert_eq!(out, "a,b\n1,2\n");
        out.clear();
        CompleteLines::new(&b"no newline"[..]).read_to_string(&mut out).unwrap();
        assert_eq!(out, "");
        // A line longer than any row is refused as it is read, not held.
        let long = vec![b'7'; MAX_LINE as usize + 10];
        let e = CompleteLines::new(&long[..]).read_to_string(&mut out).unwrap_err().to_string();
        assert!(e.contains("a line runs past 1048576 bytes"), "{e}");
    }
}
