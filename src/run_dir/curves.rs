//! A run's `curves.csv`: one row per world per test block, written block by block as blocks
//! end (flushed, so a crash loses nothing written) and read back by `plot`, `merge` and
//! `resume`. Columns: `measures::IDS`, the measures of `measures::MEASURES` the file carries
//! (each with its decimals), then one per sweep axis (its shortest decimal). When a run ends the file
//! stays, or becomes `curves.csv.gz` (the same bytes gzipped) or `curves.parquet`
//! (`run_dir::parquet`), by `--curves` or by its size (`finish`). The reader takes all three,
//! and `resume` turns either back into the same curves.csv first.
//!
//! Over 450 lines on purpose: curves.csv, its gzip and its end-of-run conversion are one format
//! with one home.

use super::atomic::{commit, tmp_path};
use crate::error::{Error, Result, RunDirError};
use crate::records::Condition;
use crate::run_dir::metrics::BlockRow;
use std::fs;
use std::path::{Path, PathBuf};

pub use super::measures::Row;
use super::measures::{self, Group, MEASURES};
use super::parquet::ParquetCurves;
use super::reader::CurvesReader;
use super::row_text;

/// What a finished run's curves become (`--curves`): without a choice, Parquet from
/// `PARQUET_AT` on, else the text as it is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CurvesFormat {
    /// curves.csv as it is.
    Csv,
    /// curves.csv.gz: the same bytes gzipped.
    Gz,
    /// curves.parquet (zstd), 5 to 12 times smaller than the text (src/run_dir/parquet/).
    Parquet,
}

impl CurvesFormat {
    pub const ALL: [CurvesFormat; 3] = [CurvesFormat::Csv, CurvesFormat::Gz, CurvesFormat::Parquet];

    /// The name `--curves` and the Python module's `curves=` take.
    pub fn name(self) -> &'static str {
        match self {
            CurvesFormat::Csv => "csv",
            CurvesFormat::Gz => "gz",
            CurvesFormat::Parquet => "parquet",
        }
    }
}

impl std::str::FromStr for CurvesFormat {
    type Err = crate::error::UnknownName;
    fn from_str(s: &str) -> std::result::Result<Self, Self::Err> {
        crate::error::UnknownName::pick("a curves format", s, &CurvesFormat::ALL.map(|f| (f.name(), f)))
    }
}

/// A finished run's curves.csv from this size on becomes curves.parquet unless `--curves`
/// says otherwise: a 65,536-world run writes about 8 GB of text per 1,000 blocks.
pub const PARQUET_AT: u64 = 1 << 30;

pub struct CurvesWriter {
    path: PathBuf,
    out: csv::Writer<fs::File>,
    /// The measures' groups the file carries.
    pub kept: Group,
}

impl CurvesWriter {
    /// A new file with the sweep `axes` and the measures of the groups up to `kept`
    /// (training's files carry all, `Group::NEWEST`; a merge of runs from before a group
    /// writes none of it).
    pub fn create(path: &Path, axes: &[String], kept: Group) -> Result<CurvesWriter> {
        let file = fs::File::create(path).map_err(|source| Error::Write { path: path.to_path_buf(), source })?;
        let mut w = CurvesWriter { path: path.to_path_buf(), out: csv::Writer::from_writer(file), kept };
        let header: Vec<&str> =
            measures::IDS.iter().copied().chain(measures::names(kept)).chain(axes.iter().map(|s| s.as_str())).collect();
        w.record(&header)?;
        Ok(w)
    }

    /// Reopens a run's curves.csv to append after its first `bytes` bytes (a checkpoint's
    /// count), dropping rows written after that checkpoint.
    pub fn append(path: &Path, bytes: u64) -> Result<CurvesWriter> {
        unpack(path)?;
        let file = fs::OpenOptions::new()
            .write(true)
            .open(path)
            .map_err(|source| Error::Read { path: path.to_path_buf(), source })?;
        let len = file.metadata().map_err(|source| Error::Read { path: path.to_path_buf(), source })?.len();
        if len < bytes {
            return Err(RunDirError::Checkpoint {
                path: path.to_path_buf(),
                message: format!("{len} bytes, fewer than the {bytes} the checkpoint accounts for: the file was replaced or truncated since"),
            }.into());
        }
        let cut = |mut f: &fs::File| -> std::io::Result<()> {
            use std::io::{Seek, SeekFrom};
            f.set_len(bytes)?;
            f.seek(SeekFrom::End(0))?;
            Ok(())
        };
        cut(&file).map_err(|source| Error::Write { path: path.to_path_buf(), source })?;
        let header = first_line(path)?;
        let names: Vec<&str> = header.trim_end_matches('\n').split(',').collect();
        let kept = measures::kept_in(&names).ok_or_else(|| RunDirError::Curves {
            path: path.to_path_buf(),
            line: 1,
            message: format!("the header must start with {}", measures::required_columns().join(",")),
        })?;
        Ok(CurvesWriter { path: path.to_path_buf(), out: csv::Writer::from_writer(file), kept })
    }

    /// Bytes written so far, on disk before a checkpoint counts them.
    pub fn bytes(&mut self) -> Result<u64> {
        use std::io::Seek;
        self.out.flush().map_err(|source| Error::Write { path: self.path.clone(), source })?;
        let mut file: &fs::File = self.out.get_ref();
        file.sync_data()
            .and_then(|_| file.stream_position())
            .map_err(|source| Error::Write { path: self.path.clone(), source })
    }

    fn record<I: IntoIterator<Item = T>, T: AsRef<[u8]>>(&mut self, rec: I) -> Result<()> {
        self.out.write_record(rec).map_err(|e| Error::Write { path: self.path.clone(), source: e.into() })
    }

    /// Rows as they are, then a flush.
    pub fn write_rows(&mut self, rows: &[Row]) -> Result<()> {
        for r in rows {
            self.record(row_text::fields(r, self.kept))?;
        }
        self.out.flush().map_err(|source| Error::Write { path: self.path.clone(), source })
    }
}

/// One world's test blocks, in the order they were written.
#[derive(Clone, Debug, PartialEq)]
pub struct WorldCurve {
    pub world: usize,
    pub condition: Condition,
    pub seed: u32,
    /// Values of the sweep axes, in the order of `Curves::axes`.
    pub axes: Vec<f64>,
    pub trials: Vec<u32>,
    pub rows: Vec<BlockRow>,
}

/// The contents of a curves.csv.
#[derive(Clone, Debug, PartialEq)]
pub struct Curves {
    pub axes: Vec<String>,
    /// The measures' groups the file carries.
    pub kept: Group,
    pub worlds: Vec<WorldCurve>,
}

impl Curves {
    /// Rows block by block, each block's worlds in order: the order training writes them.
    pub fn rows(&self) -> Vec<Row> {
        let blocks = self.worlds.iter().map(|w| w.trials.len()).max().unwrap_or(0);
        let mut rows = Vec::new();
        for b in 0..blocks {
            for w in self.worlds.iter().filter(|w| b < w.trials.len()) {
                rows.push(Row {
                    world: w.world,
                    condition: w.condition,
                    seed: w.seed,
                    trial: w.trials[b],
                    block: w.rows[b],
                    axes: w.axes.clone(),
                });
            }
        }
        rows
    }

    /// Reads a curves.csv, possibly one that training is still appending to: text after the
    /// last newline is a row not yet complete and is left out. Every row is held: the
    /// commands that read big runs fold `reader::CurvesReader`'s rows instead.
    pub fn read(path: &Path) -> Result<Curves> {
        Curves::gather(CurvesReader::open(path)?, |_| true)
    }

    /// The rows `reader` gives, of the worlds whose first row `keep` takes, gathered into
    /// their worlds.
    pub fn gather(reader: CurvesReader, mut keep: impl FnMut(&Row) -> bool) -> Result<Curves> {
        let (axes, kept) = (reader.axes.clone(), reader.kept);
        let mut gather = Gather::default();
        reader.for_each(|row| gather.push(row, &mut keep))?;
        Ok(Curves { axes, kept, worlds: gather.worlds })
    }

    /// Every world's last `blocks` test blocks (its final performance; its last trial) and
    /// the most blocks a world has: memory for the worlds, not for their curves.
    pub fn tails(reader: CurvesReader, blocks: usize) -> Result<(Curves, usize)> {
        let (axes, kept) = (reader.axes.clone(), reader.kept);
        let mut gather = Gather::default();
        let mut counts: std::collections::HashMap<usize, usize> = std::collections::HashMap::new();
        reader.for_each(|row| {
            let world = row.world;
            gather.push(row, &mut |_| true)?;
            *counts.entry(world).or_insert(0) += 1;
            let w = &mut gather.worlds[gather.at[&world].expect("every world is kept")];
            if w.rows.len() > blocks.max(1) {
                w.rows.remove(0);
                w.trials.remove(0);
            }
            Ok(())
        })?;
        let longest = counts.values().copied().max().unwrap_or(0);
        Ok((Curves { axes, kept, worlds: gather.worlds }, longest))
    }
}

/// Where `path` (a curves.csv) is missing and `curves.csv.gz` or `curves.parquet` is beside
/// it (a finished run trained further), writes their text to `path` and removes them, so that
/// the run appends to the bytes its checkpoint counted. Where `path` exists, a compressed copy
/// beside it is what a crash left between writing it and removing `path`: it goes too.
pub(super) fn unpack(path: &Path) -> Result<()> {
    let (gz, pq) = (path.with_extension("csv.gz"), path.with_extension("parquet"));
    if !path.exists() {
        let tmp = tmp_path(path);
        let wrote = if pq.exists() {
            to_csv(&pq, &tmp)
        } else if gz.exists() {
            super::reader::text_reader(&gz).and_then(|mut text| {
                let mut out = fs::File::create(&tmp).map_err(|source| Error::Write { path: tmp.clone(), source })?;
                std::io::copy(&mut text, &mut out).map_err(|source| Error::Read { path: gz.clone(), source })?;
                out.sync_all().map_err(|source| Error::Write { path: tmp.clone(), source })
            })
        } else {
            return Ok(());
        };
        if let Err(e) = wrote {
            let _ = fs::remove_file(&tmp);
            return Err(e);
        }
        commit(&tmp, path)?;
    }
    super::atomic::remove_file(&pq)?;
    super::atomic::remove_file(&gz)
}

/// Replaces `path` (a curves.csv) by `curves.csv.gz`, streamed at gzip's default level,
/// synced and renamed into place before the plain file goes; returns the compressed size.
/// Unpacked, it is the same bytes, so a checkpoint's count still holds for `resume`.
pub fn gzip(path: &Path) -> Result<u64> {
    use std::io::Write;
    let gz = path.with_extension("csv.gz");
    let tmp = tmp_path(&gz);
    let wrote = || -> std::io::Result<()> {
        let mut input = std::io::BufReader::with_capacity(1 << 20, fs::File::open(path)?);
        let out = std::io::BufWriter::with_capacity(1 << 20, fs::File::create(&tmp)?);
        let mut enc = flate2::write::GzEncoder::new(out, flate2::Compression::default());
        std::io::copy(&mut input, &mut enc)?;
        enc.finish()?.flush()
    };
    if let Err(source) = wrote() {
        let _ = fs::remove_file(&tmp);
        return Err(Error::Write { path: tmp, source });
    }
    let size = commit(&tmp, &gz)?;
    fs::remove_file(path).map_err(|source| Error::Write { path: path.to_path_buf(), source })?;
    Ok(size)
}

/// What `finish` did to a run's curves.csv.
#[derive(Debug)]
pub struct Finished {
    pub format: CurvesFormat,
    /// The text's size and the size of what replaced it.
    pub from: u64,
    pub to: u64,
    /// Rows written (Parquet only).
    pub rows: Option<u64>,
    pub seconds: f64,
    /// Why the format is not the one asked for.
    pub note: Option<String>,
}

impl std::fmt::Display for Finished {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let mb = |b: u64| b as f64 / 1e6;
        let (from, to, secs) = (mb(self.from), mb(self.to), self.seconds);
        match self.format {
            CurvesFormat::Csv => write!(f, "curves.csv kept ({from:.1} MB)")?,
            CurvesFormat::Gz => write!(f, "curves.csv gzipped: {from:.1} MB to {to:.1} MB in {secs:.1} s")?,
            CurvesFormat::Parquet => {
                let rows = self.rows.unwrap_or(0);
                let per = self.to as f64 / rows.max(1) as f64;
                write!(
                    f,
                    "curves.csv as curves.parquet: {from:.1} MB to {to:.1} MB ({} rows, {per:.2} bytes a row) in {secs:.1} s",
                    crate::text::with_commas(rows)
                )?
            }
        }
        if let Some(note) = &self.note {
            write!(f, " ({note})")?;
        }
        Ok(())
    }
}

/// Leaves a finished run's curves.csv at `path` as `format` asks, or without a choice as
/// Parquet from `PARQUET_AT` on: the new file is written beside it, synced and renamed into
/// place before the text goes, so that a crash leaves the text whole. A text that Parquet
/// would not give back byte for byte (rows in another form, from another version) is gzipped
/// instead, said in `Finished::note`. `None` where there is no curves.csv.
pub fn finish(path: &Path, format: Option<CurvesFormat>) -> Result<Option<Finished>> {
    let Ok(from) = fs::metadata(path).map(|m| m.len()) else { return Ok(None) };
    let format = format.unwrap_or(if from >= PARQUET_AT { CurvesFormat::Parquet } else { CurvesFormat::Csv });
    let t = std::time::Instant::now();
    let done = |format, to, rows, note| Finished { format, from, to, rows, seconds: t.elapsed().as_secs_f64(), note };
    // A conversion that fails (a full disk, text that does not read) keeps the text: the run
    // is finished and its curves whole, so the command still succeeds, with a note.
    let kept = |e: Error| {
        for stale in [tmp_path(&path.with_extension("parquet")), tmp_path(&path.with_extension("csv.gz"))] {
            let _ = fs::remove_file(stale);
        }
        Ok(Some(done(CurvesFormat::Csv, from, None, Some(format!("kept as curves.csv: converting it failed: {e}")))))
    };
    match convert(path, from, format, &done) {
        Ok(f) => Ok(f),
        Err(e) => kept(e),
    }
}

/// `finish`'s conversion of the `from` bytes at `path` (`done` makes its report).
fn convert(
    path: &Path,
    from: u64,
    format: CurvesFormat,
    done: &dyn Fn(CurvesFormat, u64, Option<u64>, Option<String>) -> Finished,
) -> Result<Option<Finished>> {
    match format {
        CurvesFormat::Csv => Ok(Some(done(CurvesFormat::Csv, from, None, None))),
        CurvesFormat::Gz => Ok(Some(done(CurvesFormat::Gz, gzip(path)?, None, None))),
        CurvesFormat::Parquet => {
            use super::parquet::{from_csv, Converted};
            let pq = path.with_extension("parquet");
            let tmp = tmp_path(&pq);
            match from_csv(path, &tmp) {
                Ok(Converted::Written { rows, .. }) => {
                    let size = commit(&tmp, &pq)?;
                    fs::remove_file(path).map_err(|source| Error::Write { path: path.to_path_buf(), source })?;
                    Ok(Some(done(CurvesFormat::Parquet, size, Some(rows), None)))
                }
                Ok(Converted::Refused { line, column, text }) => {
                    let _ = fs::remove_file(&tmp);
                    let note = format!(
                        "gzipped, not Parquet: line {line}, column `{column}`: `{text}` is not as this version writes it"
                    );
                    Ok(Some(done(CurvesFormat::Gz, gzip(path)?, None, Some(note))))
                }
                Err(e) => {
                    let _ = fs::remove_file(&tmp);
                    Err(e)
                }
            }
        }
    }
}

/// `row` as curves.csv holds it: its measures written (`fields`) and read back, what a
/// reader of the file gets, so that numbers made from either agree.
pub fn as_written(row: &BlockRow) -> BlockRow {
    let mut back = BlockRow::default();
    for (m, f) in MEASURES.iter().zip(row_text::measure_fields(row, Group::NEWEST)) {
        (m.set)(&mut back, (!f.is_empty()).then(|| f.parse::<f64>().expect("a written measure parses")));
    }
    back
}

/// The first line of a plain curves file (its header), without reading the rest.
fn first_line(path: &Path) -> Result<String> {
    use std::io::BufRead;
    let file = fs::File::open(path).map_err(|source| Error::Read { path: path.to_path_buf(), source })?;
    let mut line = String::new();
    std::io::BufReader::new(file)
        .read_line(&mut line)
        .map_err(|source| Error::Read { path: path.to_path_buf(), source })?;
    Ok(line)
}

/// Rows as they are read, gathered into their worlds.
#[derive(Default)]
struct Gather {
    worlds: Vec<WorldCurve>,
    /// Each world's place in `worlds` (`None`: a world left out): a lookup per row, not a scan.
    at: std::collections::HashMap<usize, Option<usize>>,
}

impl Gather {
    /// One more row: a new world (kept where `keep` takes its first row), or the next block
    /// of one already read.
    fn push(&mut self, row: Row, keep: &mut impl FnMut(&Row) -> bool) -> std::result::Result<(), String> {
        match self.at.get(&row.world).copied() {
            None => {
                let taken = keep(&row);
                self.at.insert(row.world, taken.then_some(self.worlds.len()));
                if taken {
                    self.worlds.push(WorldCurve {
                        world: row.world,
                        condition: row.condition,
                        seed: row.seed,
                        axes: row.axes,
                        trials: vec![row.trial],
                        rows: vec![row.block],
                    })
                }
            }
            Some(None) => {}
            Some(Some(i)) => {
                let w = &mut self.worlds[i];
                if (w.condition, w.seed, &w.axes) != (row.condition, row.seed, &row.axes) {
                    return Err(format!("world {} changes its condition, seed or sweep values", w.world));
                }
                if w.trials.last() >= Some(&row.trial) {
                    return Err(format!("world {} goes back to trial {}", w.world, row.trial));
                }
                w.trials.push(row.trial);
                w.rows.push(row.block);
            }
        }
        Ok(())
    }
}

/// Writes the curves of the curves.parquet at `parquet` as text at `csv`: curves.csv's bytes,
/// as they were before `parquet::from_csv` (its module header says why).
pub fn to_csv(parquet: &Path, csv: &Path) -> Result<()> {
    let mut p = ParquetCurves::open(parquet)?;
    let mut w = CurvesWriter::create(csv, &p.axes, p.kept)?;
    p.for_each(|rows| w.write_rows(&rows))
}

/// curves.csv texts for the tests of its readers.
#[cfg(test)]
pub(crate) mod testing {
    use super::*;

    pub use crate::run_dir::test_rows::{row, HEADER};

    /// The curves of `text` written to a file and read back.
    pub fn curves_from(text: &str) -> Result<Curves> {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("curves.csv");
        std::fs::write(&path, text).unwrap();
        Curves::read(&path)
    }

    /// The text of a committed run's gzipped curves (`path` from the repository's root).
    pub fn committed_text(path: &str) -> String {
        read_text(&Path::new(env!("CARGO_MANIFEST_DIR")).join(path)).unwrap()
    }

    /// A curves file's text, gunzipped where it is gzip.
    pub fn read_text(path: &Path) -> Result<String> {
        use std::io::Read;
        let mut text = String::new();
        crate::run_dir::reader::text_reader(path)?
            .read_to_string(&mut text)
            .map_err(|source| Error::Read { path: path.to_path_buf(), source })?;
        Ok(text)
    }
}

#[cfg(test)]
mod tests {
    use super::testing::{curves_from, row, HEADER};
    use super::*;

    #[test]
    fn the_trap_columns_round_trip_and_a_run_continued_keeps_its_files_columns() {
        // One seed of each of the paper's conditions, as a batch of `seeds = 1` numbers them.
        let conditions = Condition::PAPER;
        let rows: Vec<BlockRow> = (0..conditions.len())
            .map(|i| BlockRow {
                perf: 10.0 * i as f64,
                fixations: Some(0.5 * i as f64),
                p_distr: (i > 0).then_some(0.25),
                ..Default::default()
            })
            .collect();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("curves.csv");
        let mut w = CurvesWriter::create(&path, &[], Group::Trap).unwrap();
        let at_500 = |(world, (&condition, &block))| Row { world, condition, seed: 1, trial: 500, block, axes: vec![] };
        w.write_rows(&conditions.iter().zip(&rows).enumerate().map(at_500).collect::<Vec<_>>()).unwrap();
        let text = fs::read_to_string(&path).unwrap();
        assert!(text.starts_with(&format!("{HEADER},fixations,p_distr\n")), "{text}");
        assert!(text.contains(",0.000000,0.0000,\n"), "no distractor step: empty p_distr\n{text}");
        let back = Curves::read(&path).unwrap();
        assert_eq!(back.worlds.iter().map(|c| c.rows[0]).collect::<Vec<_>>(), rows);
        // A file from before the trap columns, continued: rows as its header says.
        let old = format!("{HEADER}\n{}", row(0, "extrinsic", 1, 500, 5.0));
        fs::write(&path, &old).unwrap();
        let mut w = CurvesWriter::append(&path, old.len() as u64).unwrap();
        w.write_rows(&[Row {
            world: 0,
            condition: Condition::Extrinsic,
            seed: 1,
            trial: 1000,
            block: rows[1],
            axes: vec![],
        }])
        .unwrap();
        let back = Curves::read(&path).unwrap();
        assert_eq!(
            back.worlds[0].rows.iter().map(|r| (r.perf, r.fixations)).collect::<Vec<_>>(),
            vec![(5.0, None), (10.0, None)]
        );
    }

    /// Every measure of the table, each with values of its own (a later group's empty in some
    /// blocks), written by training's writer and read back from curves.csv, its gzip and
    /// curves.parquet: equal, and the text written back from each is the same bytes. Nothing
    /// here names a measure: a new entry of the table is tested as it is added.
    #[test]
    fn every_measure_of_the_table_round_trips_through_every_format() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("curves.csv");
        let axes = vec!["learning.Re".to_string()];
        let mut w = CurvesWriter::create(&path, &axes, Group::NEWEST).unwrap();
        let mut rows = Vec::new();
        for block in 0..6u32 {
            for world in 0..3usize {
                let mut b = BlockRow::default();
                for (k, m) in MEASURES.iter().enumerate() {
                    // Distinct per measure, block and world, and exact in its decimals.
                    let v = (1 + k) as f64 * 1.5 + block as f64 * 0.25 + world as f64 * 0.125;
                    let empty = !m.required() && (block + k as u32 + world as u32).is_multiple_of(4);
                    (m.set)(&mut b, (!empty).then_some(v));
                }
                let b = as_written(&b);
                rows.push(Row {
                    world,
                    condition: Condition::ALL[world],
                    seed: 7,
                    trial: 500 * (block + 1),
                    block: b,
                    axes: vec![5.0 + world as f64],
                });
            }
        }
        w.write_rows(&rows).unwrap();
        drop(w);
        let text = fs::read_to_string(&path).unwrap();
        let header = text.lines().next().unwrap();
        let names: Vec<&str> = MEASURES.iter().map(|m| m.name).collect();
        assert_eq!(header, format!("world,condition,seed,trial,{},learning.Re", names.join(",")));
        let csv = Curves::read(&path).unwrap();
        assert_eq!((csv.kept, csv.rows()), (Group::NEWEST, rows.clone()));
        let mut empties = 0;
        for m in MEASURES.iter().filter(|m| !m.required()) {
            empties += rows.iter().filter(|r| (m.get)(&r.block).is_none()).count();
        }
        assert!(empties > 0, "some later-group measures are empty");
        // The gzip, then Parquet (on request), each read back and written back as text.
        let kept_text = |p: &Path| {
            let again = dir.path().join("again.csv");
            let c = Curves::read(p).unwrap();
            let mut w = CurvesWriter::create(&again, &c.axes, c.kept).unwrap();
            w.write_rows(&c.rows()).unwrap();
            drop(w);
            (c, fs::read_to_string(&again).unwrap())
        };
        gzip(&path).unwrap();
        let (gz, gz_text) = kept_text(&path.with_extension("csv.gz"));
        assert!(gz == csv && gz_text == text);
        drop(CurvesWriter::append(&path, text.len() as u64).unwrap());
        let f = finish(&path, Some(CurvesFormat::Parquet)).unwrap().unwrap();
        assert!(f.format == CurvesFormat::Parquet && f.note.is_none(), "{f}");
        let (pq, pq_text) = kept_text(&path.with_extension("parquet"));
        assert!(pq == csv && pq_text == text);
    }

    #[test]
    fn reads_worlds_axes_and_drops_an_unfinished_last_row() {
        let text = format!("{HEADER},learning.Re\n0,sub-tasks,3,500,12.00,1.00,2.00,3.00,0.1,0.2,0.3,15\n0,sub-tasks,3,1000,14.00,1.00,2.00,3.00,0.1,0.2,0.3,15\n0,sub-tasks,3,1500,1");
        let c = curves_from(&text).unwrap();
        assert_eq!(c.axes, vec!["learning.Re"]);
        let w = &c.worlds[0];
        assert_eq!(
            (w.condition, w.seed, w.axes.clone(), w.trials.clone()),
            (Condition::SubTasks, 3, vec![15.0], vec![500, 1000])
        );
        assert_eq!((w.rows[1].perf, w.rows[1].r_touch), (14.0, 0.3));
    }

    #[test]
    fn bad_files_name_the_line_and_the_column() {
        let err = |text: String| curves_from(&text).unwrap_err().to_string();
        let e =
            err(format!("{HEADER}\n{}0,intrinsic,1,1000,lots,1,2,3,0.1,0.2,0.3\n", row(0, "intrinsic", 1, 500, 0.0)));
        assert!(e.contains("curves.csv, line 3") && e.contains("column `perf`: `lots` is not a number"), "{e}");
        let e = err(format!("{HEADER},learning.Re\n{},NaN\n", row(0, "intrinsic", 1, 500, 0.0).trim_end()));
        assert!(e.contains("line 2") && e.contains("column `learning.Re`: `NaN` is not a finite number"), "{e}");
        // Any condition name reads (a config's own), but not one that no config could give.
        let e = err(format!("{HEADER}\n{}", row(0, "la zy", 1, 500, 0.0)));
        assert!(e.contains("line 2") && e.contains("`la zy` is not a condition name"), "{e}");
        let e = err(format!("{HEADER}\n0,intrinsic,1,500,3\n"));
        assert!(e.contains("line 2") && e.contains("5 fields where the header has 11"), "{e}");
        let e = err(format!("{HEADER}\n{}{}", row(0, "intrinsic", 1, 1000, 0.0), row(0, "intrinsic", 1, 500, 0.0)));
        assert!(e.contains("line 3") && e.contains("goes back to trial 500"), "{e}");
        let e = err(format!("{HEADER}\n{}{}", row(0, "intrinsic", 1, 500, 0.0), row(0, "extrinsic", 1, 1000, 0.0)));
        assert!(e.contains("line 3") && e.contains("world 0 changes"), "{e}");
        assert!(err("trial,perf\n1,2\n".into()).contains("line 1: the header must start with world,condition,seed"));
        assert!(err(format!("{HEADER}\n")).contains("no test blocks yet"));
    }

    #[test]
    fn rows_written_back_give_the_same_bytes() {
        // Two blocks of two worlds with a sweep axis, as training writes them.
        let text = format!(
            "{HEADER},learning.Re,agent.test_noise\n{}{}{}{}",
            row(0, "intrinsic", 1, 500, 12.5).replace('\n', ",5,0.05\n"),
            row(1, "extrinsic", 2, 500, 0.0).replace('\n', ",45,1\n"),
            row(0, "intrinsic", 1, 1000, 33.25).replace('\n', ",5,0.05\n"),
            row(1, "extrinsic", 2, 1000, 100.0).replace('\n', ",45,1\n"),
        );
        let c = curves_from(&text).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("again.csv");
        let mut w = CurvesWriter::create(&path, &c.axes, c.kept).unwrap();
        w.write_rows(&c.rows()).unwrap();
        drop(w);
        assert_eq!(std::fs::read_to_string(&path).unwrap(), text);
    }
}

#[cfg(test)]
mod gz_tests {
    use super::testing::{read_text, row, HEADER};
    use super::*;
    use std::io::Write;

    fn gzip(text: &str) -> Vec<u8> {
        let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::best());
        e.write_all(text.as_bytes()).unwrap();
        e.finish().unwrap()
    }

    #[test]
    fn reads_a_gzipped_curves_file_as_the_plain_one() {
        let text = format!("{HEADER}\n{}{}", row(0, "intrinsic", 1, 500, 12.0), row(1, "extrinsic", 1, 500, 0.0));
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("curves.csv.gz"), gzip(&text)).unwrap();
        assert_eq!(crate::run_dir::RunDir::read(dir.path()).curves_path(), dir.path().join("curves.csv.gz"));
        let gz = Curves::read(&dir.path().join("curves.csv.gz")).unwrap();
        std::fs::write(dir.path().join("curves.csv"), &text).unwrap();
        assert_eq!(crate::run_dir::RunDir::read(dir.path()).curves_path(), dir.path().join("curves.csv"));
        assert_eq!(gz, Curves::read(&dir.path().join("curves.csv")).unwrap());
    }

    #[test]
    fn a_gzip_bomb_is_refused_naming_the_file_before_it_is_expanded() {
        // 200 MB of one row repeated gzip several hundred to one. Rows pass until the text
        // passes 100 times the file (or 64 MiB, `GZ_FLOOR`), then the file is refused, the
        // rest not expanded.
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("curves.csv.gz");
        let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::best());
        e.write_all(format!("{HEADER}\n").as_bytes()).unwrap();
        let line = row(0, "intrinsic", 1, 500, 12.0);
        let chunk = line.repeat((1 << 20) / line.len());
        for _ in 0..200 {
            e.write_all(chunk.as_bytes()).unwrap();
        }
        std::fs::write(&path, e.finish().unwrap()).unwrap();
        let mut rows = 0u64;
        let err = CurvesReader::open(&path)
            .unwrap()
            .for_each(|_| {
                rows += 1;
                Ok(())
            })
            .unwrap_err()
            .to_string();
        assert!(err.contains("curves.csv.gz") && err.contains("without expanding the rest"), "{err}");
        let limit = (std::fs::metadata(&path).unwrap().len() * super::super::reader::GZ_RATIO)
            .max(super::super::reader::GZ_FLOOR);
        let read = rows * line.len() as u64;
        assert!(limit < 100 << 20 && read <= limit && read > limit - (1 << 20), "{read} bytes of rows, limit {limit}");
        // A real file reads: fig3's curves gzip 6.5 times, far below the ratio refused.
        let fig3 = Path::new(env!("CARGO_MANIFEST_DIR")).join("results/fig3/curves.csv.gz");
        let (text, gz) = (read_text(&fig3).unwrap(), std::fs::metadata(&fig3).unwrap().len());
        assert!((text.len() as u64) < 12 * gz && Curves::read(&fig3).is_ok(), "{} bytes from {gz}", text.len());
    }

    #[test]
    fn appending_to_a_gzipped_run_unpacks_it_first() {
        let text = format!("{HEADER}\n{}", row(0, "intrinsic", 1, 500, 12.0));
        let dir = tempfile::tempdir().unwrap();
        let (plain, gz) = (dir.path().join("curves.csv"), dir.path().join("curves.csv.gz"));
        std::fs::write(&gz, gzip(&text)).unwrap();
        drop(CurvesWriter::append(&plain, text.len() as u64).unwrap());
        assert!(!gz.exists());
        assert_eq!(std::fs::read_to_string(&plain).unwrap(), text);
    }

    #[test]
    fn a_conversion_that_fails_keeps_the_text_and_says_why() {
        let dir = tempfile::tempdir().unwrap();
        let plain = dir.path().join("curves.csv");
        // A row with a field missing reads as an error, not a refusal.
        let text = format!("{HEADER}\n{}0,intrinsic,1,1000\n", row(0, "intrinsic", 1, 500, 12.0));
        std::fs::write(&plain, &text).unwrap();
        let f = finish(&plain, Some(CurvesFormat::Parquet)).unwrap().unwrap();
        assert_eq!(f.format, CurvesFormat::Csv);
        assert!(f.note.as_deref().is_some_and(|n| n.contains("converting it failed")), "{f}");
        assert_eq!(std::fs::read_to_string(&plain).unwrap(), text);
        let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(names, vec![std::ffi::OsString::from("curves.csv")], "nothing left beside it");
    }

    #[test]
    fn finish_keeps_a_small_file_converts_on_request_and_gzips_what_parquet_would_not_give_back() {
        let dir = tempfile::tempdir().unwrap();
        let (plain, pq, gz) =
            (dir.path().join("curves.csv"), dir.path().join("curves.parquet"), dir.path().join("curves.csv.gz"));
        let text = format!("{HEADER}\n{}{}", row(0, "intrinsic", 1, 500, 12.0), row(0, "intrinsic", 1, 1000, 14.0));
        std::fs::write(&plain, &text).unwrap();
        let f = finish(&plain, None).unwrap().unwrap();
        assert!(f.format == CurvesFormat::Csv && plain.exists() && !pq.exists());
        let f = finish(&plain, Some(CurvesFormat::Parquet)).unwrap().unwrap();
        assert!(f.format == CurvesFormat::Parquet && f.rows == Some(2) && f.note.is_none(), "{f}");
        assert!(!plain.exists() && pq.exists() && !dir.path().join("curves.parquet.tmp").exists());
        // A resume turns it back into the same text and cuts it at the checkpoint's bytes.
        let first = HEADER.len() + 1 + row(0, "intrinsic", 1, 500, 12.0).len();
        drop(CurvesWriter::append(&plain, first as u64).unwrap());
        assert!(!pq.exists());
        assert_eq!(std::fs::read_to_string(&plain).unwrap(), text[..first]);
        // Rows from another version (fewer decimals): gzipped, which keeps the bytes.
        let old = text.replace("0.300000", "0.3");
        std::fs::write(&plain, &old).unwrap();
        let f = finish(&plain, Some(CurvesFormat::Parquet)).unwrap().unwrap();
        assert!(f.format == CurvesFormat::Gz && f.note.as_deref().unwrap().contains("line 2, column `r_touch`"), "{f}");
        assert!(!plain.exists() && !pq.exists() && gz.exists());
        assert_eq!(read_text(&gz).unwrap(), old);
        // A crash after the compressed file was renamed into place and before the text went:
        // the text is the journal, the copy goes when the run goes on.
        std::fs::write(&plain, &old).unwrap();
        drop(CurvesWriter::append(&plain, old.len() as u64).unwrap());
        assert!(plain.exists() && !gz.exists());
    }
}

#[cfg(test)]
mod parquet_tests {
    use super::testing::{row, HEADER};
    use super::*;
    use crate::run_dir::measures::Group;
    use crate::run_dir::parquet::{from_csv, from_csv_in_groups, Converted, ParquetCurves};
    use crate::run_dir::reader::CurvesReader;
    use parquet::basic::Repetition;
    use parquet::file::reader::{FileReader, SerializedFileReader};

    /// `dir`.
    fn committed(dir: &Path) -> PathBuf {
        let text = super::testing::committed_text("results/trap-flicker/curves.csv.gz");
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

    /// Three rows of two worlds as text, and the same as Parquet, in `dir`: `CurvesReader` reads
    /// both alike (here, above the writer that is built on it).
    fn three_rows(dir: &Path) -> (PathBuf, PathBuf) {
        let text = format!(
            "{HEADER}\n{}{}{}",
            row(0, "intrinsic", 1, 500, 1.0),
            row(1, "intrinsic", 2, 500, 2.0),
            row(0, "intrinsic", 1, 1000, 3.0)
        );
        let (csv, pq) = (dir.join("curves.csv"), dir.join("curves.parquet"));
        fs::write(&csv, text).unwrap();
        assert!(matches!(from_csv(&csv, &pq).unwrap(), Converted::Written { rows: 3, .. }));
        (csv, pq)
    }

    #[test]
    fn rows_pass_in_the_order_written_and_a_bound_refuses_more_by_name() {
        let dir = tempfile::tempdir().unwrap();
        let (csv, pq) = three_rows(dir.path());
        for path in [&csv, &pq] {
            let mut r = CurvesReader::open(path).unwrap();
            let mut seen = Vec::new();
            while let Some(row) = r.next_row().unwrap() {
                seen.push((row.world, row.trial, row.block.perf, r.line()));
            }
            assert_eq!(seen, vec![(0, 500, 1.0, 2), (1, 500, 2.0, 3), (0, 1000, 3.0, 4)], "{}", path.display());
            // Three rows pass a bound of three.
            CurvesReader::open(path).unwrap().with_bound(3, "allowed".into()).unwrap().for_each(|_| Ok(())).unwrap();
        }
        // Text past its bound is refused at the row that passes it, the rest unread.
        let e = CurvesReader::open(&csv).unwrap().with_bound(2, "its config allows".into()).unwrap();
        let e = e.for_each(|_| Ok(())).unwrap_err().to_string();
        assert!(
            e.contains("curves.csv") && e.contains("line 4") && e.contains("more than the 2 rows its config allows"),
            "{e}"
        );
        // A Parquet footer that claims more is refused when the bound is set, before a row.
        let e = CurvesReader::open(&pq).unwrap().with_bound(2, "its config allows".into()).err().unwrap().to_string();
        assert!(
            e.contains("curves.parquet") && e.contains("its footer claims 3 rows, more than the 2 its config allows"),
            "{e}"
        );
        // A file of a header alone has no test block.
        fs::write(&csv, format!("{HEADER}\n")).unwrap();
        let e = CurvesReader::open(&csv).unwrap().for_each(|_| Ok(())).unwrap_err().to_string();
        assert!(e.contains("no test blocks yet"), "{e}");
    }

    /// The reader's rows are what converts: a committed run's curves.csv.gz converts as it is,
    /// to the bytes of the curves.parquet a run writes from the same text when it ends.
    #[test]
    fn a_gzipped_runs_curves_convert_to_the_parquet_a_run_writes_from_its_text() {
        let dir = tempfile::tempdir().unwrap();
        let gz = Path::new(env!("CARGO_MANIFEST_DIR")).join("results/trap-flicker/curves.csv.gz");
        let from_gz = dir.path().join("from-gz.parquet");
        let Converted::Written { rows, .. } = from_csv(&gz, &from_gz).unwrap() else { panic!() };
        assert_eq!(rows, 80_000);
        let csv = committed(dir.path());
        let f = finish(&csv, Some(CurvesFormat::Parquet)).unwrap().unwrap();
        assert!(f.format == CurvesFormat::Parquet && f.rows == Some(80_000), "{f}");
        let in_run = fs::read(dir.path().join("curves.parquet")).unwrap();
        assert!(fs::read(&from_gz).unwrap() == in_run, "the Parquet made from the gzipped text differs");
        // Parquet is no text to convert.
        let e = from_csv(&from_gz, &dir.path().join("again.parquet")).unwrap_err().to_string();
        assert!(e.contains("from-gz.parquet") && e.contains("only curves text converts"), "{e}");
    }

    #[test]
    fn an_empty_trap_measure_is_a_null_and_a_file_without_them_has_no_such_columns() {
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
