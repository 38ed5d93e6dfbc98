//! `RunDir`'s files, one method a file for reading as for writing, as cargo's `Layout` is to
//! `target/`: the commands ask for a reader or a writer and never join a name themselves.
//! The formats (`curves`, `reader`, `summary`, `checkpoint`, `snapshots`, `shard`) read and
//! write the path they are given; which path is decided here.

use super::checkpoint::{self, Checkpoint};
use super::convert::{self, Conversion};
use super::curves::{self, Curves, CurvesFormat, CurvesWriter, Finished};
use super::dir::RunDir;
use super::measures::Group;
use super::names::*;
use super::reader::{CurvesReader, RunSize};
use super::shard::Shard;
use super::snapshots::Snapshots;
use super::summary::Summary;
use crate::error::{Result, RunDirError};
use std::path::{Path, PathBuf};

/// What makes a directory a run: any of these files (a run that has trained a block, a
/// finished one, a merged one, a shard that has started).
const RUN_FILES: [&str; 7] = [SUMMARY, CURVES, CURVES_GZ, CURVES_PARQUET, CHECKPOINT, CONFIG, SHARD];

impl RunDir {
    /// Whether `path` is a run directory (`merge`'s inputs, Python's `cumulearn.open`): one
    /// holding its summary, curves in any form, a checkpoint, its config or its shard record.
    pub fn is_run(path: &Path) -> bool {
        RUN_FILES.iter().any(|f| path.join(f).exists())
    }

    /// The files `is_run` looks for, for a message that names them.
    pub fn run_files() -> String {
        RUN_FILES.join(", ")
    }

    // curves.csv, curves.csv.gz, curves.parquet

    /// The run's curves in whichever form it holds them: curves.csv (a run's journal while it
    /// trains), else curves.parquet or curves.csv.gz (a finished run's, a committed run's),
    /// else the path curves.csv would have.
    pub fn curves_path(&self) -> PathBuf {
        curves_in(self.path())
    }

    /// Whether the run holds curves in any form.
    pub fn has_curves(&self) -> bool {
        self.curves_path().exists()
    }

    /// A new curves.csv with the sweep `axes` and the measures up to `kept`.
    pub fn create_curves(&self, axes: &[String], kept: Group) -> Result<CurvesWriter> {
        CurvesWriter::create(&self.file(CURVES), axes, kept)
    }

    /// curves.csv reopened after its first `bytes` bytes (a checkpoint's count), turned back
    /// from the form a finished run left it in first.
    pub fn append_curves(&self, bytes: u64) -> Result<CurvesWriter> {
        CurvesWriter::append(&self.file(CURVES), bytes)
    }

    /// A finished run's curves.csv left as `format` says (`curves::finish`); `None` where
    /// there is none.
    pub fn finish_curves(&self, format: Option<CurvesFormat>) -> Result<Option<Finished>> {
        curves::finish(&self.file(CURVES), format)
    }

    /// A finished run's curves turned into `format` from whichever form it holds them in
    /// (`convert::curves`).
    pub fn convert_curves(&self, format: CurvesFormat) -> Result<Conversion> {
        convert::curves(&self.curves_path(), format)
    }

    /// The run's curves row by row, refused past the rows a run of `size` can have written.
    pub fn curves_reader(&self, size: Option<RunSize>) -> Result<CurvesReader> {
        CurvesReader::open_in_run(&self.curves_path(), size)
    }

    /// Every row of the run's curves, held whole (Python's tables; the commands that read
    /// big runs fold `curves_reader`'s rows instead).
    pub fn curves(&self) -> Result<Curves> {
        Curves::read(&self.curves_path())
    }

    // summary.json

    /// The run's summary.json; a run without one but with curves is unfinished. One written
    /// before the peaks were kept has them from the curves, and its groups recounted.
    pub fn summary(&self) -> Result<Summary> {
        let path = self.file(SUMMARY);
        if !path.exists() && self.has_curves() {
            return Err(RunDirError::Unfinished { dir: self.path().to_path_buf() }.into());
        }
        let mut s = Summary::read(&path)?;
        if s.per_world.iter().any(|w| w.peak_perf.is_none()) {
            self.fill_summary(&mut s, true)?;
        }
        s.conditions = super::summary::groups(&s.per_world);
        Ok(s)
    }

    pub fn has_summary(&self) -> bool {
        self.file(SUMMARY).exists()
    }

    /// The size of summary.json in bytes, 0 where there is none (what reading it costs).
    pub fn summary_bytes(&self) -> u64 {
        std::fs::metadata(self.file(SUMMARY)).map_or(0, |m| m.len())
    }

    /// Writes summary.json (a writer holds the run's lock).
    pub fn write_summary(&self, summary: &Summary) -> Result<()> {
        summary.write(&self.file(SUMMARY))
    }

    /// Removes summary.json (a resumed run is unfinished again).
    pub fn remove_summary(&self) -> Result<()> {
        super::atomic::remove_file(&self.file(SUMMARY))
    }

    /// Fills `s`'s trap measures (and, with `peaks`, its peaks) from the run's curves, bounded
    /// by what `s` says the run ran; a run without curves leaves `s` as it is.
    pub fn fill_summary(&self, s: &mut Summary, peaks: bool) -> Result<()> {
        if !self.has_curves() {
            return Ok(());
        }
        s.fill_from_curves(self.curves_reader(Some(s.size()))?, peaks)
    }

    /// `s`'s trap measures over the test blocks at `from` to `to` training trials, from the
    /// run's curves (`report --trials`).
    pub fn trap_over_trials(&self, s: &mut Summary, from: u32, to: u32) -> Result<()> {
        s.trap_over_trials(self.curves_reader(Some(s.size()))?, from, to)
    }

    // checkpoint.bin

    /// The run's checkpoint.bin, read whole.
    pub fn checkpoint(&self) -> Result<Checkpoint> {
        Checkpoint::read(&self.file(CHECKPOINT))
    }

    pub fn has_checkpoint(&self) -> bool {
        self.file(CHECKPOINT).exists()
    }

    /// Where checkpoint.bin is, for a message that names it.
    pub fn checkpoint_path(&self) -> PathBuf {
        self.file(CHECKPOINT)
    }

    /// The size of checkpoint.bin in bytes, `None` where there is none.
    pub fn checkpoint_bytes(&self) -> Option<u64> {
        std::fs::metadata(self.file(CHECKPOINT)).ok().map(|m| m.len())
    }

    /// The training trials of the run's last checkpoint, from its first sections alone
    /// (`checkpoint::trials_in`); `None` where it has none.
    pub fn checkpoint_trials(&self) -> Result<Option<u32>> {
        checkpoint::trials_in(&self.file(CHECKPOINT))
    }

    /// Writes checkpoint.bin atomically (its temporary is checkpoint.bin.tmp).
    pub fn write_checkpoint(&self, c: &Checkpoint) -> Result<()> {
        c.write(&self.file(CHECKPOINT))
    }

    // snapshots.bin

    /// The run's snapshots.bin, refused where there is none with the flag that makes one.
    pub fn snapshots(&self) -> Result<Snapshots> {
        let path = self.file(SNAPSHOTS);
        if !path.exists() {
            return Err(RunDirError::Snapshots {
                path,
                message: "no snapshots.bin in the run: --from-block needs the earlier blocks that `train --snapshot-every TRIALS` keeps"
                    .into(),
            }
            .into());
        }
        Snapshots::read(&path)
    }

    /// snapshots.bin where the run keeps one.
    pub fn snapshots_if_any(&self) -> Result<Option<Snapshots>> {
        if self.file(SNAPSHOTS).exists() {
            self.snapshots().map(Some)
        } else {
            Ok(None)
        }
    }

    /// Writes snapshots.bin atomically.
    pub fn write_snapshots(&self, s: &Snapshots) -> Result<()> {
        s.write(&self.file(SNAPSHOTS))
    }

    // shard.toml

    /// Which part of its config's batch the run is; `None` where it is not a shard.
    pub fn shard(&self) -> Result<Option<Shard>> {
        Shard::read(&self.file(SHARD))
    }

    pub fn write_shard(&self, shard: &Shard) -> Result<()> {
        shard.write(&self.file(SHARD))
    }
}

/// A run directory's curves: `curves.csv`, else `curves.parquet` or `curves.csv.gz`, else the
/// path `curves.csv` would have (`RunDir::curves_path`).
pub(super) fn curves_in(dir: &Path) -> PathBuf {
    let plain = dir.join(CURVES);
    [CURVES_PARQUET, CURVES_GZ].iter().map(|f| dir.join(f)).find(|p| !plain.exists() && p.exists()).unwrap_or(plain)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_run_is_a_directory_with_any_of_its_files_and_its_curves_are_found_in_each_form() {
        let dir = tempfile::tempdir().unwrap();
        assert!(!RunDir::is_run(dir.path()));
        std::fs::write(dir.path().join("notes.txt"), b"mine").unwrap();
        assert!(!RunDir::is_run(dir.path()));
        let run = RunDir::read(dir.path());
        assert_eq!(run.curves_path(), dir.path().join("curves.csv"));
        for name in ["curves.csv.gz", "curves.parquet"] {
            std::fs::write(dir.path().join(name), b"x").unwrap();
            assert!(RunDir::is_run(dir.path()));
            assert_eq!(run.curves_path(), dir.path().join(name));
            std::fs::remove_file(dir.path().join(name)).unwrap();
        }
        // The plain text first: it is the journal a crash between two forms left.
        for name in ["curves.csv.gz", "curves.csv"] {
            std::fs::write(dir.path().join(name), b"x").unwrap();
        }
        assert_eq!(run.curves_path(), dir.path().join("curves.csv"));
        for name in ["checkpoint.bin", "summary.json", "config.toml", "shard.toml"] {
            let other = tempfile::tempdir().unwrap();
            std::fs::write(other.path().join(name), b"x").unwrap();
            assert!(RunDir::is_run(other.path()), "{name}");
        }
    }
}
