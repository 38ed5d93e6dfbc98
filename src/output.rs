//! What a run leaves in its directory: `config.toml` (resolved), `curves.csv` (one row per
//! world per test block, flushed as it goes so a crash loses nothing written),
//! `checkpoint.bin` (crate::checkpoint), `summary.json`, `COMMAND` (the command lines that
//! made it).

use crate::batch::Batch;
use crate::error::{Error, Result};
use crate::metrics::BlockRow;
use std::fs;
use std::path::{Path, PathBuf};

/// Creates `dir`, refusing one that already holds files unless `force`.
pub fn prepare_dir(dir: &Path, force: bool) -> Result<()> {
    if let Ok(entries) = fs::read_dir(dir) {
        if let Some(e) = entries.flatten().find(|e| e.file_name() != LOCK) {
            if !force {
                return Err(Error::OutputNotEmpty {
                    path: dir.to_path_buf(),
                    entry: e.file_name().to_string_lossy().into_owned(),
                });
            }
        }
    }
    fs::create_dir_all(dir).map_err(|source| Error::Write { path: dir.to_path_buf(), source })?;
    // Fail now, not after hours of training, if the directory is not writable.
    let probe = dir.join(".cumulearn-write-test");
    fs::write(&probe, b"").map_err(|source| Error::Write { path: dir.to_path_buf(), source })?;
    let _ = fs::remove_file(probe);
    Ok(())
}

/// The lock a process holds on a run directory while it writes it.
pub const LOCK: &str = ".cumulearn.lock";

/// Locks `dir` for this process (an advisory lock the OS drops when the process ends, crash
/// or not): two runs writing one directory would interleave their files.
pub fn lock_dir(dir: &Path) -> Result<fs::File> {
    let path = dir.join(LOCK);
    let file = fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&path)
        .map_err(|source| Error::Write { path: path.clone(), source })?;
    match file.try_lock() {
        Ok(()) => Ok(file),
        Err(fs::TryLockError::WouldBlock) => Err(Error::Busy { dir: dir.to_path_buf(), lock: LOCK }),
        Err(fs::TryLockError::Error(source)) => Err(Error::Write { path, source }),
    }
}

/// Removes what a run writes — config, curves, checkpoint, summary, figures — from `dir`.
pub fn remove_outputs(dir: &Path) -> Result<()> {
    let entries = fs::read_dir(dir).map_err(|source| Error::Read { path: dir.to_path_buf(), source })?;
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let ours =
            ["COMMAND", "config.toml", "curves.csv", "summary.json", crate::checkpoint::FILE, crate::checkpoint::TMP]
                .contains(&name.as_str())
                || name == crate::shard::FILE
                || crate::plot::is_figure(&name);
        if ours {
            remove_file(&e.path())?;
        }
    }
    Ok(())
}

/// Refuses an existing file unless `force`.
pub fn check_new_file(path: &Path, force: bool) -> Result<()> {
    if path.exists() && !force {
        return Err(Error::OutputExists { path: path.to_path_buf() });
    }
    Ok(())
}

/// Writes a whole file atomically: a temporary file beside it, then a rename, so a crash
/// leaves the old file or the new one, never half of one.
pub fn write_file(path: &Path, contents: &[u8]) -> Result<()> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    fs::write(&tmp, contents)
        .and_then(|_| fs::rename(&tmp, path))
        .map_err(|source| Error::Write { path: path.to_path_buf(), source })
}

/// Removes a file if it is there.
pub fn remove_file(path: &Path) -> Result<()> {
    match fs::remove_file(path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(Error::Write { path: path.to_path_buf(), source: e }),
        _ => Ok(()),
    }
}

pub const CURVE_COLUMNS: [&str; 11] =
    ["world", "condition", "seed", "trial", "perf", "l_food", "l_distr", "touch", "r_food", "r_distr", "r_touch"];

pub struct CurvesWriter {
    path: PathBuf,
    out: csv::Writer<fs::File>,
}

impl CurvesWriter {
    pub fn create(path: &Path, axes: &[String]) -> Result<CurvesWriter> {
        let file = fs::File::create(path).map_err(|source| Error::Write { path: path.to_path_buf(), source })?;
        let mut w = CurvesWriter { path: path.to_path_buf(), out: csv::Writer::from_writer(file) };
        let header: Vec<&str> = CURVE_COLUMNS.iter().copied().chain(axes.iter().map(|s| s.as_str())).collect();
        w.record(&header)?;
        Ok(w)
    }

    /// Reopens a run's curves.csv to append after its first `bytes` bytes (a checkpoint's
    /// count), dropping rows written after that checkpoint.
    pub fn append(path: &Path, bytes: u64) -> Result<CurvesWriter> {
        let file = fs::OpenOptions::new()
            .write(true)
            .open(path)
            .map_err(|source| Error::Read { path: path.to_path_buf(), source })?;
        let len = file.metadata().map_err(|source| Error::Read { path: path.to_path_buf(), source })?.len();
        if len < bytes {
            return Err(Error::Checkpoint {
                path: path.to_path_buf(),
                message: format!("{len} bytes, fewer than the {bytes} the checkpoint accounts for: the file was replaced or truncated since"),
            });
        }
        let cut = |mut f: &fs::File| -> std::io::Result<()> {
            use std::io::{Seek, SeekFrom};
            f.set_len(bytes)?;
            f.seek(SeekFrom::End(0))?;
            Ok(())
        };
        cut(&file).map_err(|source| Error::Write { path: path.to_path_buf(), source })?;
        Ok(CurvesWriter { path: path.to_path_buf(), out: csv::Writer::from_writer(file) })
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
        for (i, (w, r)) in batch.worlds.iter().zip(rows).enumerate() {
            let mut rec = vec![w.index.to_string(), w.condition.to_string(), w.seed.to_string(), trial.to_string()];
            for v in [r.perf, r.l_food, r.l_distr, r.touch] {
                rec.push(format!("{v:.2}"));
            }
            for v in [r.r_food, r.r_distr, r.r_touch] {
                rec.push(format!("{v:.6}"));
            }
            rec.extend(batch.axis_values(i).iter().map(|v| v.to_string()));
            self.record(&rec)?;
        }
        self.out.flush().map_err(|source| Error::Write { path: self.path.clone(), source })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn remove_outputs_takes_a_runs_files_and_figures_only() {
        let dir = tempfile::tempdir().unwrap();
        let ours = [
            "COMMAND",
            "config.toml",
            "curves.csv",
            "summary.json",
            "checkpoint.bin",
            "checkpoint.bin.tmp",
            "fig3_performance.png",
            "fig5_intrinsic_learning_Re_1.svg",
            "final_vs_learning_Re.png",
        ];
        let theirs = ["notes.txt", "fig3_performance.txt", "my_plot.png"];
        for f in ours.iter().chain(&theirs) {
            fs::write(dir.path().join(f), b"x").unwrap();
        }
        remove_outputs(dir.path()).unwrap();
        let mut left: Vec<String> =
            fs::read_dir(dir.path()).unwrap().flatten().map(|e| e.file_name().to_string_lossy().into_owned()).collect();
        left.sort();
        assert_eq!(left, vec!["fig3_performance.txt", "my_plot.png", "notes.txt"]);
    }
}
