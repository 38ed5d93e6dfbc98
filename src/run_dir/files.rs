//! The names of a run directory's files, the lock one writer holds on it, and the small files
//! (COMMAND, config.toml); every whole-file write is atomic.

use crate::error::{Error, Result, RunDirError};
use crate::experiment::config::Config;
use std::fs;
use std::path::{Path, PathBuf};

/// The command lines that made the run, one per line (a `resume` adds its own).
pub const COMMAND: &str = "COMMAND";
/// The resolved config (rerun it with `--config`).
pub const CONFIG: &str = "config.toml";
/// One row per world per test block (`curves`).
pub const CURVES: &str = "curves.csv";
/// The same, gzipped: how committed runs keep it (`curves_in` finds each form).
pub const CURVES_GZ: &str = "curves.csv.gz";
/// The same rows as Parquet: what a big run's curves.csv becomes when it ends
/// (`curves::finish`, `parquet`).
pub const CURVES_PARQUET: &str = "curves.parquet";
/// Where each of the three is written before it replaces another (`curves::finish`,
/// `resume`).
const CURVES_TMP: [&str; 3] = ["curves.csv.tmp", "curves.csv.gz.tmp", "curves.parquet.tmp"];
/// Final performance per world and group (`summary`).
pub const SUMMARY: &str = "summary.json";
/// States and weights to continue from (`checkpoint`).
pub const CHECKPOINT: &str = "checkpoint.bin";
/// Where a checkpoint is written before it replaces the last one.
pub const CHECKPOINT_TMP: &str = "checkpoint.bin.tmp";
/// Chosen worlds' weights at earlier blocks, for `render --from-block` (`snapshots`).
pub const SNAPSHOTS: &str = "snapshots.bin";
/// Which part of a batch the run is (`--shard K/N`; crate::experiment::shard reads and writes it).
pub const SHARD: &str = "shard.toml";
/// The lock a process holds on a run directory while it writes it.
pub const LOCK: &str = ".cumulearn.lock";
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
}

impl Figure {
    pub const ALL: [Figure; 9] = [
        Figure::Performance,
        Figure::SubTasks,
        Figure::Intrinsic,
        Figure::Progress,
        Figure::FinalVs,
        Figure::Importance,
        Figure::Heatmap,
        Figure::Trap,
        Figure::Trial,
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

/// Creates `dir`, refusing one that already holds files unless `force`.
pub fn prepare_dir(dir: &Path, force: bool) -> Result<()> {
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
        Err(fs::TryLockError::WouldBlock) => Err(RunDirError::Busy { dir: dir.to_path_buf(), lock: LOCK }.into()),
        Err(fs::TryLockError::Error(source)) => Err(Error::Write { path, source }),
    }
}

/// Removes what a run writes — config, curves, checkpoint, summary, figures — from `dir`.
pub fn remove_outputs(dir: &Path) -> Result<()> {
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

/// Refuses an existing file unless `force`.
pub fn check_new_file(path: &Path, force: bool) -> Result<()> {
    if path.exists() && !force {
        return Err(RunDirError::OutputExists { path: path.to_path_buf() }.into());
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

/// Records `line` in `dir`'s COMMAND, after the lines already there if `append`.
pub fn record_command(dir: &Path, line: &str, append: bool) -> Result<()> {
    let path = dir.join(COMMAND);
    let before = if append { fs::read_to_string(&path).unwrap_or_default() } else { String::new() };
    write_file(&path, format!("{before}{line}\n").as_bytes())
}

/// Writes the resolved config as `dir`'s config.toml.
pub fn write_config(dir: &Path, config: &Config) -> Result<()> {
    write_file(&dir.join(CONFIG), config.to_toml().as_bytes())
}

/// The config in `dir`'s config.toml, `None` where there is none (a merged directory).
pub fn read_config(dir: &Path) -> Result<Option<Config>> {
    let path = dir.join(CONFIG);
    if !path.exists() {
        return Ok(None);
    }
    let text = fs::read_to_string(&path).map_err(|source| Error::Read { path: path.clone(), source })?;
    Config::layered(Some((&text, &path.display().to_string())), &[]).map(Some)
}

/// A run directory's curves: `curves.csv` (a run's journal while it trains), else
/// `curves.parquet` or `curves.csv.gz` (a finished run's, a committed run's), else the path
/// `curves.csv` would have.
pub fn curves_in(dir: &Path) -> PathBuf {
    let plain = dir.join(CURVES);
    [CURVES_PARQUET, CURVES_GZ].iter().map(|f| dir.join(f)).find(|p| !plain.exists() && p.exists()).unwrap_or(plain)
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
