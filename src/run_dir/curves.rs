//! A run's `curves.csv`: one row per world per test block, written block by block as blocks
//! end (flushed, so a crash loses nothing written) and read back by `plot`, `merge` and
//! `resume`. Columns: `COLUMNS`, then one per sweep axis. Percentages have 2 decimals, mean
//! reinforcements 6, sweep values their shortest decimal. Committed runs keep it gzipped
//! (`curves.csv.gz`): the reader takes either, and `resume` unpacks a gzipped one first.

use crate::batch::Batch;
use crate::config::Condition;
use crate::error::{Error, Result, RunDirError};
use crate::metrics::BlockRow;
use std::fs;
use std::path::{Path, PathBuf};

/// The columns every curves.csv starts with.
pub const COLUMNS: [&str; 11] =
    ["world", "condition", "seed", "trial", "perf", "l_food", "l_distr", "touch", "r_food", "r_distr", "r_touch"];

/// The trap measures' columns, next after `COLUMNS` (`BlockRow::fixations`, `p_distr`; the
/// latter empty in a block without a test step on the distractor). Curves written before
/// they were kept lack them, and a run continued keeps its file's columns.
pub const TRAP_COLUMNS: [&str; 2] = ["fixations", "p_distr"];

pub struct CurvesWriter {
    path: PathBuf,
    out: csv::Writer<fs::File>,
    /// The file has `TRAP_COLUMNS`.
    trap: bool,
}

impl CurvesWriter {
    /// A new file with the sweep `axes`, with the trap columns where `trap` (training's
    /// files have them; a merge of runs from before them writes none).
    pub fn create(path: &Path, axes: &[String], trap: bool) -> Result<CurvesWriter> {
        let file = fs::File::create(path).map_err(|source| Error::Write { path: path.to_path_buf(), source })?;
        let mut w = CurvesWriter { path: path.to_path_buf(), out: csv::Writer::from_writer(file), trap };
        let trap_columns = if trap { &TRAP_COLUMNS[..] } else { &[] };
        let header: Vec<&str> =
            COLUMNS.iter().chain(trap_columns).copied().chain(axes.iter().map(|s| s.as_str())).collect();
        w.record(&header)?;
        Ok(w)
    }

    /// Reopens a run's curves.csv to append after its first `bytes` bytes (a checkpoint's
    /// count), dropping rows written after that checkpoint.
    pub fn append(path: &Path, bytes: u64) -> Result<CurvesWriter> {
        unpack_gz(path)?;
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
        let trap = has_trap_columns(&first_line(path)?);
        Ok(CurvesWriter { path: path.to_path_buf(), out: csv::Writer::from_writer(file), trap })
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

    /// One row per world for the block that ended after `trial` training trials.
    pub fn write_block(&mut self, batch: &Batch, trial: u32, rows: &[BlockRow]) -> Result<()> {
        let all: Vec<usize> = (0..batch.worlds.len()).collect();
        self.write_block_of(batch, &all, trial, rows)
    }

    /// `write_block` for the worlds `which` (indices into `batch.worlds`), `rows` theirs.
    pub fn write_block_of(&mut self, batch: &Batch, which: &[usize], trial: u32, rows: &[BlockRow]) -> Result<()> {
        let rows: Vec<Row> = which
            .iter()
            .zip(rows)
            .map(|(&i, r)| {
                let w = &batch.worlds[i];
                Row {
                    world: w.index,
                    condition: w.condition,
                    seed: w.seed,
                    trial,
                    block: *r,
                    axes: batch.axis_values(i),
                }
            })
            .collect();
        self.write_rows(&rows)
    }

    /// Rows as they are, then a flush.
    pub fn write_rows(&mut self, rows: &[Row]) -> Result<()> {
        for r in rows {
            let mut rec = vec![r.world.to_string(), r.condition.to_string(), r.seed.to_string(), r.trial.to_string()];
            let fields = measures(&r.block);
            rec.extend(fields[..7].iter().cloned());
            if self.trap {
                rec.extend(fields[7..].iter().cloned());
            }
            rec.extend(r.axes.iter().map(|v| v.to_string()));
            self.record(&rec)?;
        }
        self.out.flush().map_err(|source| Error::Write { path: self.path.clone(), source })
    }
}

/// One row of curves.csv: one world's measures in one test block.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    pub world: usize,
    pub condition: Condition,
    pub seed: u32,
    /// Training trials done before the block.
    pub trial: u32,
    pub block: BlockRow,
    /// Values of the sweep axes, in the header's order.
    pub axes: Vec<f64>,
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
    /// The file has the trap columns (`TRAP_COLUMNS`).
    pub trap: bool,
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
    /// last newline is a row not yet complete and is left out.
    pub fn read(path: &Path) -> Result<Curves> {
        read_curves(path)
    }
}

/// Where `path` is missing and `path.gz` exists (a committed run continued), writes the
/// unpacked text to `path` and removes `path.gz`, so that the run appends to it.
fn unpack_gz(path: &Path) -> Result<()> {
    let gz = path.with_extension("csv.gz");
    if path.exists() || !gz.exists() {
        return Ok(());
    }
    let text = read_text(&gz)?;
    fs::write(path, text).map_err(|source| Error::Write { path: path.to_path_buf(), source })?;
    fs::remove_file(&gz).map_err(|source| Error::Write { path: gz, source })
}

/// Replaces `path` (a curves.csv) by `path.gz`, streamed at gzip's default level, synced
/// before the plain file goes; returns the compressed size. Unpacked, it is the same bytes,
/// so a checkpoint's count still holds for `resume`.
pub fn gzip(path: &Path) -> Result<u64> {
    use std::io::Write;
    let gz = path.with_extension("csv.gz");
    let wrote = || -> std::io::Result<u64> {
        let mut input = std::io::BufReader::with_capacity(1 << 20, fs::File::open(path)?);
        let out = std::io::BufWriter::with_capacity(1 << 20, fs::File::create(&gz)?);
        let mut enc = flate2::write::GzEncoder::new(out, flate2::Compression::default());
        std::io::copy(&mut input, &mut enc)?;
        let mut out = enc.finish()?;
        out.flush()?;
        let file = out.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()?;
        file.metadata().map(|m| m.len())
    };
    let size = wrote().map_err(|source| Error::Write { path: gz.clone(), source })?;
    fs::remove_file(path).map_err(|source| Error::Write { path: path.to_path_buf(), source })?;
    Ok(size)
}

/// A row's measures as curves.csv writes them, in column order (after `COLUMNS`' first four):
/// percentages to 2 decimals, mean reinforcements and p_distr to 6, fixations to 4, an
/// unknown trap measure empty.
fn measures(b: &BlockRow) -> [String; 9] {
    let opt = |v: Option<f64>, digits: usize| v.map_or(String::new(), |v| format!("{v:.digits$}"));
    [
        format!("{:.2}", b.perf),
        format!("{:.2}", b.l_food),
        format!("{:.2}", b.l_distr),
        format!("{:.2}", b.touch),
        format!("{:.6}", b.r_food),
        format!("{:.6}", b.r_distr),
        format!("{:.6}", b.r_touch),
        opt(b.fixations, 4),
        opt(b.p_distr, 6),
    ]
}

/// `row` as curves.csv holds it: its measures written (`measures`) and read back, what a
/// reader of the file gets, so that numbers made from either agree.
pub fn as_written(row: &BlockRow) -> BlockRow {
    let f = measures(row);
    let num = |i: usize| f[i].parse::<f64>().expect("a written measure parses");
    let opt = |i: usize| (!f[i].is_empty()).then(|| num(i));
    BlockRow {
        perf: num(0),
        l_food: num(1),
        l_distr: num(2),
        touch: num(3),
        r_food: num(4),
        r_distr: num(5),
        r_touch: num(6),
        fixations: opt(7),
        p_distr: opt(8),
    }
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

/// Whether a curves text's header has the trap columns after `COLUMNS`.
fn has_trap_columns(text: &str) -> bool {
    let header = text.lines().next().unwrap_or("");
    header.split(',').skip(COLUMNS.len()).take(TRAP_COLUMNS.len()).eq(TRAP_COLUMNS)
}

/// The text of a curves file, gunzipped where it starts with gzip's magic bytes.
fn read_text(path: &Path) -> Result<String> {
    let err = |source| Error::Read { path: path.to_path_buf(), source };
    let bytes = fs::read(path).map_err(err)?;
    if bytes.starts_with(&[0x1f, 0x8b]) {
        use std::io::Read;
        let mut text = String::new();
        flate2::read::MultiGzDecoder::new(&bytes[..]).read_to_string(&mut text).map_err(err)?;
        Ok(text)
    } else {
        String::from_utf8(bytes).map_err(|e| err(std::io::Error::new(std::io::ErrorKind::InvalidData, e)))
    }
}

fn read_curves(path: &Path) -> Result<Curves> {
    let text = read_text(path)?;
    let bad = |line: u64, message: String| RunDirError::Curves { path: path.to_path_buf(), line, message }.into();
    // Rows are appended as blocks end: text after the last newline is a row not yet complete.
    let complete = &text[..text.rfind('\n').map_or(0, |i| i + 1)];
    let mut reader = csv::ReaderBuilder::new().flexible(true).from_reader(complete.as_bytes());
    let header = reader.headers().map_err(|e| bad(1, e.to_string()))?.clone();
    if header.len() < COLUMNS.len() || header.iter().zip(COLUMNS).any(|(a, b)| a != b) {
        return Err(bad(1, format!("the header must start with {}", COLUMNS.join(","))));
    }
    let trap = header.iter().skip(COLUMNS.len()).take(TRAP_COLUMNS.len()).eq(TRAP_COLUMNS);
    let first_axis = COLUMNS.len() + if trap { TRAP_COLUMNS.len() } else { 0 };
    let axes: Vec<String> = header.iter().skip(first_axis).map(String::from).collect();
    let mut worlds: Vec<WorldCurve> = Vec::new();
    // Each world's place in `worlds`: a lookup per row, not a scan.
    let mut at: std::collections::HashMap<usize, usize> = std::collections::HashMap::new();
    for record in reader.records() {
        let record = record.map_err(|e| bad(e.position().map_or(0, |p| p.line()), e.to_string()))?;
        let line = record.position().map_or(0, |p| p.line());
        let (world, row) = parse_row(&record, &header, trap).map_err(|m| bad(line, m))?;
        match at.get(&world.world).map(|&i| &mut worlds[i]) {
            None => {
                at.insert(world.world, worlds.len());
                worlds.push(world)
            }
            Some(w) if (w.condition, w.seed, &w.axes) != (world.condition, world.seed, &world.axes) => {
                return Err(bad(line, format!("world {} changes its condition, seed or sweep values", w.world)));
            }
            Some(w) if w.trials.last() >= world.trials.last() => {
                return Err(bad(line, format!("world {} goes back to trial {}", w.world, world.trials[0])));
            }
            Some(w) => {
                w.trials.push(world.trials[0]);
                w.rows.push(row);
            }
        }
    }
    if worlds.is_empty() {
        return Err(bad(1, "no test blocks yet".into()));
    }
    Ok(Curves { axes, trap, worlds })
}

/// One record as a world holding that one block.
fn parse_row(
    rec: &csv::StringRecord,
    header: &csv::StringRecord,
    trap: bool,
) -> std::result::Result<(WorldCurve, BlockRow), String> {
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
    let condition = Condition::ALL
        .into_iter()
        .find(|c| c.name() == &rec[1])
        .ok_or_else(|| format!("column `condition`: unknown condition `{}`", &rec[1]))?;
    let finite = |i: usize| -> std::result::Result<f64, String> {
        let x: f64 = num(rec, header, i)?;
        x.is_finite()
            .then_some(x)
            .ok_or_else(|| format!("column `{}`: `{}` is not a finite number", &header[i], &rec[i]))
    };
    // The trap columns may be empty (no step to measure); every other one holds a number.
    let trap_at = COLUMNS.len()..COLUMNS.len() + if trap { TRAP_COLUMNS.len() } else { 0 };
    let optional = |i: usize| if trap_at.contains(&i) && rec[i].is_empty() { Ok(None) } else { finite(i).map(Some) };
    let v: Vec<Option<f64>> = (4..rec.len()).map(optional).collect::<std::result::Result<_, _>>()?;
    let at = |i: usize| v[i - 4].ok_or_else(|| format!("column `{}` is empty", &header[i]));
    let row = BlockRow {
        perf: at(4)?,
        l_food: at(5)?,
        l_distr: at(6)?,
        touch: at(7)?,
        r_food: at(8)?,
        r_distr: at(9)?,
        r_touch: at(10)?,
        fixations: if trap { v[trap_at.start - 4] } else { None },
        p_distr: if trap { v[trap_at.start + 1 - 4] } else { None },
    };
    let axes = (trap_at.end..rec.len()).map(at).collect::<std::result::Result<_, _>>()?;
    let world = WorldCurve {
        world: num(rec, header, 0)?,
        condition,
        seed: num(rec, header, 2)?,
        axes,
        trials: vec![num(rec, header, 3)?],
        rows: vec![row],
    };
    Ok((world, row))
}

/// curves.csv texts for the tests of its readers.
#[cfg(test)]
pub(crate) mod testing {
    use super::*;

    pub const HEADER: &str = "world,condition,seed,trial,perf,l_food,l_distr,touch,r_food,r_distr,r_touch";

    /// The curves of `text` written to a file and read back.
    pub fn curves_from(text: &str) -> Result<Curves> {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("curves.csv");
        std::fs::write(&path, text).unwrap();
        Curves::read(&path)
    }

    /// One row with the given performance and fixed other measures.
    pub fn row(world: usize, condition: &str, seed: u32, trial: u32, perf: f64) -> String {
        format!("{world},{condition},{seed},{trial},{perf:.2},1.00,2.00,3.00,0.100000,0.200000,0.300000\n")
    }
}

#[cfg(test)]
mod tests {
    use super::testing::{curves_from, row, HEADER};
    use super::*;

    #[test]
    fn the_trap_columns_round_trip_and_a_run_continued_keeps_its_files_columns() {
        use crate::config::Config;
        let batch = Batch::from_config(&Config::layered(Some(("[run]\nseeds = 1\n", "test")), &[]).unwrap()).unwrap();
        let rows: Vec<BlockRow> = (0..batch.worlds.len())
            .map(|i| BlockRow {
                perf: 10.0 * i as f64,
                fixations: Some(0.5 * i as f64),
                p_distr: (i > 0).then_some(0.25),
                ..Default::default()
            })
            .collect();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("curves.csv");
        let mut w = CurvesWriter::create(&path, &[], true).unwrap();
        w.write_block(&batch, 500, &rows).unwrap();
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
        let e = err(format!("{HEADER}\n{}", row(0, "lazy", 1, 500, 0.0)));
        assert!(e.contains("line 2") && e.contains("unknown condition `lazy`"), "{e}");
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
        let mut w = CurvesWriter::create(&path, &c.axes, c.trap).unwrap();
        w.write_rows(&c.rows()).unwrap();
        drop(w);
        assert_eq!(std::fs::read_to_string(&path).unwrap(), text);
    }
}

#[cfg(test)]
mod gz_tests {
    use super::testing::{row, HEADER};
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
        assert_eq!(crate::run_dir::files::curves_in(dir.path()), dir.path().join("curves.csv.gz"));
        let gz = Curves::read(&dir.path().join("curves.csv.gz")).unwrap();
        std::fs::write(dir.path().join("curves.csv"), &text).unwrap();
        assert_eq!(crate::run_dir::files::curves_in(dir.path()), dir.path().join("curves.csv"));
        assert_eq!(gz, Curves::read(&dir.path().join("curves.csv")).unwrap());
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
}
