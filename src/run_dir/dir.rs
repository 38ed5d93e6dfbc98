//! A run directory as a type: `RunDir` creates the directory (`create`) or opens an existing
//! one (`open`) under the lock one writer holds on it, clears a run's outputs, and reads and
//! writes the small files (COMMAND, config.toml); its other files are `files`' methods, their
//! names `names`' and their formats beside them (`curves`, `checkpoint`, `summary`,
//! `snapshots`, `shard`). Every whole-file write goes through `atomic`.

use super::atomic;
pub use super::atomic::{check_new_file, remove_file};
use super::names::*;
use crate::error::{Error, Result, RunDirError};
use std::fs;
use std::path::{Path, PathBuf};

/// The figures `plot` writes, each as `<name>.svg` and `<name>.png`: a name is its figure's
/// prefix and what it shows (a sweep point, an axis, a condition). `plot` names its files
/// from here and `train --force` removes what matches here, so the two cannot drift apart.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Figure {
    /// Fig. 3: performance per condition.
    Performance,
    /// Fig. 4: the sub-tasks condition's behaviour.
    SubTasks,
    /// Fig. 5: the intrinsic condition's behaviour.
    Intrinsic,
    /// Fig. 5's measures for the progress condition (beyond the paper).
    Progress,
    /// Final performance along a sweep axis.
    FinalVs,
    /// The sweep axes ranked by their rank correlation with final performance.
    Importance,
    /// Mean final performance over the two most important axes, per condition.
    Heatmap,
    /// The trap measures at a point (fixations of the distractor, its prediction).
    Trap,
    /// One rendered test trial of a condition.
    Trial,
    /// The fraction of seeds that have reached 50% by each trial, per condition at a point.
    TimeToLearn,
}

impl Figure {
    pub const ALL: [Figure; 10] = [
        Figure::Performance,
        Figure::SubTasks,
        Figure::Intrinsic,
        Figure::Progress,
        Figure::FinalVs,
        Figure::Importance,
        Figure::Heatmap,
        Figure::Trap,
        Figure::Trial,
        Figure::TimeToLearn,
    ];

    /// How the names of this figure's files start.
    pub fn prefix(self) -> &'static str {
        match self {
            Figure::Performance => "fig3_performance",
            Figure::SubTasks => "fig4_sub-tasks",
            Figure::Intrinsic => "fig5_intrinsic",
            Figure::Progress => "fig5_progress",
            Figure::FinalVs => "final_vs_",
            Figure::Importance => "axis_importance",
            Figure::Heatmap => "heatmap_",
            Figure::Trap => "trap_measures",
            Figure::Trial => "trial_",
            Figure::TimeToLearn => "time_to_learn",
        }
    }

    /// The name (without extension) of this figure's files for `what` (may be empty).
    pub fn name(self, what: &str) -> String {
        format!("{}{what}", self.prefix())
    }

    /// The figure a file name is one of, `None` where it is none of them.
    pub fn of(file_name: &str) -> Option<Figure> {
        let drawing = file_name.ends_with(".png") || file_name.ends_with(".svg");
        Figure::ALL.into_iter().find(|f| drawing && file_name.starts_with(f.prefix()))
    }
}

/// Whether a file name is one of the figures `plot` writes.
pub fn is_figure(name: &str) -> bool {
    Figure::of(name).is_some()
}

/// Removes what a run writes — config, curves, checkpoint, summary, figures — from `dir`.
fn remove_outputs(dir: &Path) -> Result<()> {
    let entries = fs::read_dir(dir).map_err(|source| Error::Read { path: dir.to_path_buf(), source })?;
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let ours = [COMMAND, CONFIG, CURVES, CURVES_GZ, CURVES_PARQUET, SUMMARY, CHECKPOINT, CHECKPOINT_TMP]
            .iter()
            .chain(&[SNAPSHOTS, SHARD])
            .chain(&CURVES_TMP)
            .any(|&f| f == name);
        if ours || is_figure(&name) {
            remove_file(&e.path())?;
        }
    }
    Ok(())
}

/// This process's command line as a shell would take it back (program name `cumulearn`):
/// what COMMAND records.
pub fn command_line() -> String {
    let quote = |a: String| {
        let plain = !a.is_empty() && a.chars().all(|c| c.is_ascii_alphanumeric() || "-_./=,:+@%".contains(c));
        if plain {
            a
        } else {
            format!("'{}'", a.replace('\'', "'\\''"))
        }
    };
    std::iter::once("cumulearn".to_string())
        .chain(std::env::args_os().skip(1).map(|a| quote(a.to_string_lossy().into_owned())))
        .collect::<Vec<_>>()
        .join(" ")
}

/// Where `train` writes a run unless told otherwise: `runs/train-<unix time>`.
pub fn default_run_dir() -> PathBuf {
    let t = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0);
    PathBuf::from(format!("runs/train-{t}"))
}

/// A run directory: its path and, for a writer, the lock it holds until it is dropped.
#[derive(Debug)]
pub struct RunDir {
    path: PathBuf,
    /// An advisory lock the OS drops when the process ends, crash or not: two processes
    /// writing one directory would interleave their files.
    _lock: Option<fs::File>,
}

impl RunDir {
    /// A new run in `path`: created if missing, refused if it holds files unless `force`,
    /// locked, and checked again under the lock (a run may have filled it in between). A
    /// previous run's files stay until `clear`, so a run that cannot start leaves them alone.
    pub fn create(path: &Path, force: bool) -> Result<RunDir> {
        prepare(path, force)?;
        let lock = lock(path)?;
        prepare(path, force)?;
        Ok(RunDir { path: path.to_path_buf(), _lock: Some(lock) })
    }

    /// An existing run to write (`resume`, a Slurm array's folders): locked.
    pub fn open(path: &Path) -> Result<RunDir> {
        if !path.is_dir() {
            return Err(Error::Read {
                path: path.to_path_buf(),
                source: std::io::Error::new(std::io::ErrorKind::NotFound, "no such run directory"),
            });
        }
        let lock = lock(path)?;
        Ok(RunDir { path: path.to_path_buf(), _lock: Some(lock) })
    }

    /// An existing run to read only (`plot`, `report`, `merge`'s inputs): no lock, so a
    /// running run can be looked at.
    pub fn read(path: &Path) -> RunDir {
        RunDir { path: path.to_path_buf(), _lock: None }
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The path of the file `name` (one of `names`) in the run.
    pub(super) fn file(&self, name: &str) -> PathBuf {
        self.path.join(name)
    }

    /// Removes what a run writes — config, curves, checkpoint, summary, figures — so that
    /// nothing of an earlier run (under `--force`) is taken for this one's; other files stay.
    pub fn clear(&self) -> Result<()> {
        remove_outputs(&self.path)
    }

    /// Records `line` in COMMAND, after the lines already there if `append`.
    pub fn record_command(&self, line: &str, append: bool) -> Result<()> {
        let path = self.file(COMMAND);
        let before = if append { fs::read_to_string(&path).unwrap_or_default() } else { String::new() };
        atomic::write(&path, format!("{before}{line}\n").as_bytes())
    }

    /// Where config.toml is (a COMMAND line passes it to `--config`).
    pub fn config_path(&self) -> PathBuf {
        self.file(CONFIG)
    }

    /// Writes the resolved config (its TOML) as config.toml.
    pub fn write_config(&self, toml: &str) -> Result<()> {
        atomic::write(&self.file(CONFIG), toml.as_bytes())
    }

    /// The text of config.toml and its path, `None` where there is none (a merged run);
    /// `experiment::config::Config::of_run` parses it.
    pub fn config_text(&self) -> Result<Option<(String, PathBuf)>> {
        let path = self.file(CONFIG);
        match fs::read_to_string(&path) {
            Ok(text) => Ok(Some((text, path))),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(source) => Err(Error::Read { path, source }),
        }
    }
}

/// Creates `dir`, refusing one that already holds files unless `force`.
fn prepare(dir: &Path, force: bool) -> Result<()> {
    if let Ok(entries) = fs::read_dir(dir) {
        if let Some(e) = entries.flatten().find(|e| e.file_name() != LOCK) {
            if !force {
                return Err(RunDirError::OutputNotEmpty {
                    path: dir.to_path_buf(),
                    entry: e.file_name().to_string_lossy().into_owned(),
                }
                .into());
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

/// Locks `dir` for this process.
fn lock(dir: &Path) -> Result<fs::File> {
    let path = dir.join(LOCK);
    let file = fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&path)
        .map_err(|source| Error::Write { path: path.clone(), source })?;
    match file.try_lock() {
        Ok(()) => Ok(file),
        Err(fs::TryLockError::WouldBlock) => Err(RunDirError::Busy { dir: dir.to_path_buf(), lock: LOCK }.into()),
        Err(fs::TryLockError::Error(source)) => Err(Error::Write { path, source }),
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
            "curves.csv.gz",
            "curves.parquet",
            "curves.parquet.tmp",
            "summary.json",
            "checkpoint.bin",
            "checkpoint.bin.tmp",
            "fig3_performance.png",
            "fig5_intrinsic_learning_Re_1.svg",
            "fig5_progress.png",
            "final_vs_learning_Re.png",
            "snapshots.bin",
            "trial_intrinsic.svg",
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

#[cfg(test)]
mod lock_tests {
    use super::*;

    #[test]
    fn a_second_writer_of_a_run_is_refused_until_the_first_drops_its_lock() {
        let dir = tempfile::tempdir().unwrap();
        let first = RunDir::create(dir.path(), false).unwrap();
        assert!(matches!(RunDir::open(dir.path()), Err(Error::RunDir(RunDirError::Busy { .. }))));
        assert!(matches!(RunDir::create(dir.path(), true), Err(Error::RunDir(RunDirError::Busy { .. }))));
        drop(first);
        assert!(RunDir::open(dir.path()).is_ok());
    }

    #[test]
    fn create_refuses_a_directory_with_files_unless_forced_and_clear_keeps_other_files() {
        let dir = tempfile::tempdir().unwrap();
        fs::write(dir.path().join(SUMMARY), b"{}").unwrap();
        fs::write(dir.path().join("notes.txt"), b"mine").unwrap();
        let refused = RunDir::create(dir.path(), false).unwrap_err();
        assert!(matches!(refused, Error::RunDir(RunDirError::OutputNotEmpty { .. })), "{refused}");
        let run = RunDir::create(dir.path(), true).unwrap();
        assert!(run.file(SUMMARY).exists(), "create leaves an earlier run's files until clear");
        run.clear().unwrap();
        assert!(!run.file(SUMMARY).exists() && run.file("notes.txt").exists());
    }

    #[test]
    fn command_lines_accumulate_and_the_config_reads_back() {
        let dir = tempfile::tempdir().unwrap();
        let run = RunDir::create(dir.path(), false).unwrap();
        assert_eq!(run.config_text().unwrap(), None);
        run.record_command("cumulearn train", false).unwrap();
        run.record_command("cumulearn resume x", true).unwrap();
        assert_eq!(fs::read_to_string(run.file(COMMAND)).unwrap(), "cumulearn train\ncumulearn resume x\n");
        run.write_config("[run]\nseeds = 2\n").unwrap();
        assert_eq!(run.config_text().unwrap().unwrap().0, "[run]\nseeds = 2\n");
    }
}
