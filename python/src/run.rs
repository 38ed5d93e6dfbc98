//! Training and resuming as `cumulearn train` and `cumulearn resume` do (the library's
//! `train`/`resume` with the same options, COMMAND recorded).
//!
//! A run trains on a thread of its own while the calling thread waits with the GIL released,
//! waking every 50 ms to let Python look at its signals: Ctrl-C (a `KeyboardInterrupt` from
//! the interpreter's own SIGINT handler) becomes the library's stop request
//! (`signals::request`), honoured after the block in progress, which is checkpointed; the
//! call then raises `KeyboardInterrupt` naming the run directory.

use crate::config::PyConfig;
use crate::{invalid, to_py};
use cumulearn::backend::BackendKind;
use cumulearn::commands::signals;
use cumulearn::commands::train::{Outcome, TrainOptions};
use cumulearn::run_dir::metrics::Metric;
use pyo3::exceptions::PyKeyboardInterrupt;
use pyo3::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::Duration;

/// A backend's name as `--backend` takes it.
fn backend_kind(name: &str) -> PyResult<Option<BackendKind>> {
    name.parse::<BackendKind>()
        .map(Some)
        .map_err(|_| invalid("backend", &format!("\"{name}\""), "choose \"auto\", \"cpu\" or \"gpu\""))
}

/// A metric's name as `report --by` takes it.
pub(crate) fn metric(name: &str) -> PyResult<Metric> {
    name.parse::<Metric>().map_err(|_| invalid("by", &format!("\"{name}\""), "choose \"final\", \"auc\" or \"t50\""))
}

/// What a finished run's curves become, as `--curves` takes it (`None`: the library's default).
fn curves_format(name: Option<&str>) -> PyResult<Option<cumulearn::run_dir::CurvesFormat>> {
    name.map(|n| {
        n.parse::<cumulearn::run_dir::CurvesFormat>()
            .map_err(|_| invalid("curves", &format!("\"{n}\""), "choose \"csv\", \"gz\" or \"parquet\""))
    })
    .transpose()
}

/// `path` quoted for a shell where it needs to be, as COMMAND quotes the CLI's arguments.
fn shell(path: &Path) -> String {
    let a = path.display().to_string();
    if !a.is_empty() && a.chars().all(|c| c.is_ascii_alphanumeric() || "-_./=,:+@%".contains(c)) {
        a
    } else {
        format!("'{}'", a.replace('\'', "'\\''"))
    }
}

/// Runs `work` (a training) on a thread of its own with the GIL released and the rayon pool
/// of `threads` (the global one where `None`), turning Ctrl-C into the library's stop
/// request. Returns its outcome and whether a stop was asked for.
fn supervised<T: Send>(
    py: Python<'_>,
    threads: Option<usize>,
    work: impl FnOnce() -> cumulearn::Result<T> + Send,
) -> PyResult<(T, bool)> {
    let pool = match threads {
        Some(0) => return Err(invalid("threads", "0", "must be at least 1")),
        Some(n) => Some(
            rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .map_err(|e| crate::CumulearnError::new_err(format!("threads: the thread pool: {e}")))?,
        ),
        None => None,
    };
    signals::clear();
    let (done, wait) = mpsc::channel();
    // (Behind a mutex so that the wait, with the GIL released, may borrow it.)
    let wait = std::sync::Mutex::new(wait);
    let mut asked = false;
    let result = std::thread::scope(|scope| {
        scope.spawn(move || {
            let result = match &pool {
                Some(pool) => pool.install(work),
                None => work(),
            };
            let _ = done.send(result);
        });
        loop {
            match py.allow_threads(|| wait.lock().expect("one waiter").recv_timeout(Duration::from_millis(50))) {
                Ok(result) => return Some(result),
                Err(mpsc::RecvTimeoutError::Timeout) => {}
                // The training thread panicked: the scope re-raises its panic when it ends.
                Err(mpsc::RecvTimeoutError::Disconnected) => return None,
            }
            if py.check_signals().is_err() {
                if !asked {
                    eprintln!("SIGINT: finishing the block in progress and checkpointing it, then stopping");
                    signals::request(signal_hook::consts::SIGINT);
                    asked = true;
                } else {
                    eprintln!("SIGINT again: the block in progress is still running; the run stops with a checkpoint as soon as it ends");
                }
            }
        }
    });
    signals::clear();
    let result = result.expect("a training thread that ended without its result panicked, and the scope re-raised it");
    Ok((result.map_err(to_py)?, asked))
}

/// What the caller gets for a run's outcome: the run directory where it finished or stopped
/// at `until`; `KeyboardInterrupt` naming it where Ctrl-C stopped it.
fn outcome(outcome: Outcome, asked: bool, out: &Path) -> PyResult<(PathBuf, Option<u32>)> {
    match outcome {
        Outcome::Finished(_) if asked => Err(PyKeyboardInterrupt::new_err(format!(
            "the run in {} finished its last block before it could stop: it is complete",
            out.display()
        ))),
        Outcome::Finished(_) => Ok((out.to_path_buf(), None)),
        Outcome::Stopped { trials } => Ok((out.to_path_buf(), Some(trials))),
        Outcome::Interrupted { trials: 0, .. } => Err(PyKeyboardInterrupt::new_err(format!(
            "stopped before the first test block of the run in {}, no checkpoint: train again with force=True",
            out.display()
        ))),
        Outcome::Interrupted { trials, .. } => Err(PyKeyboardInterrupt::new_err(format!(
            "stopped with a checkpoint at {trials} trials: cumulearn.open({:?}).resume() continues the run in {}",
            out.display().to_string(),
            out.display()
        ))),
    }
}

/// Trains `config` into `out` (default: runs/train-<unix time>, as the CLI's); returns the
/// run directory and, for a run stopped at `until`, its trials.
#[pyfunction]
#[pyo3(signature = (config, *, backend="auto", out=None, threads=None, progress=true, force=false, until=None, checkpoint_every=60.0, curves=None))]
#[allow(clippy::too_many_arguments)]
pub fn train(
    py: Python<'_>,
    config: &PyConfig,
    backend: &str,
    out: Option<PathBuf>,
    threads: Option<usize>,
    progress: bool,
    force: bool,
    until: Option<u32>,
    checkpoint_every: f64,
    curves: Option<&str>,
) -> PyResult<(PathBuf, Option<u32>)> {
    let kind = backend_kind(backend)?;
    let format = curves_format(curves)?;
    if !(checkpoint_every.is_finite() && checkpoint_every >= 0.0) {
        return Err(invalid("checkpoint_every", &checkpoint_every.to_string(), "a number of seconds, 0 or more"));
    }
    if until == Some(0) {
        return Err(invalid("until", "0", "must be at least 1"));
    }
    let out = out.unwrap_or_else(cumulearn::run_dir::dir::default_run_dir);
    // COMMAND holds the CLI's line for the same run: its config.toml is the config resolved.
    let command = format!(
        "cumulearn train --config {} --backend {backend} --out {} --force{}{}",
        shell(&cumulearn::run_dir::RunDir::read(&out).config_path()),
        shell(&out),
        until.map_or(String::new(), |u| format!(" --until {u}")),
        curves.map_or(String::new(), |c| format!(" --curves {c}"))
    );
    let opts = TrainOptions {
        force,
        progress,
        until,
        checkpoint_every,
        command: Some(command),
        curves: format,
        ..TrainOptions::new(out.clone(), kind)
    };
    let config = &config.config;
    let (result, asked) = supervised(py, threads, || {
        cumulearn::commands::train::train(&cumulearn::experiment::resolved::Resolved::new(config, opts.shard)?, &opts)
    })?;
    outcome(result, asked, &out)
}

/// Continues the run in `run_dir` from its checkpoint, to `trials` if given, as `cumulearn
/// resume` does; the backend is the kind that ran it so far unless `backend` is given.
#[pyfunction]
#[pyo3(signature = (run_dir, *, trials=None, backend=None, threads=None, progress=true, until=None, checkpoint_every=60.0, curves=None))]
#[allow(clippy::too_many_arguments)]
pub fn resume(
    py: Python<'_>,
    run_dir: PathBuf,
    trials: Option<u32>,
    backend: Option<&str>,
    threads: Option<usize>,
    progress: bool,
    until: Option<u32>,
    checkpoint_every: f64,
    curves: Option<&str>,
) -> PyResult<(PathBuf, Option<u32>)> {
    let format = curves_format(curves)?;
    let kind = match backend {
        Some(b) => backend_kind(b)?,
        None => None,
    };
    let command = format!(
        "cumulearn resume {}{}{}{}{}",
        shell(&run_dir),
        trials.map_or(String::new(), |t| format!(" --trials {t}")),
        backend.map_or(String::new(), |b| format!(" --backend {b}")),
        until.map_or(String::new(), |u| format!(" --until {u}")),
        curves.map_or(String::new(), |c| format!(" --curves {c}"))
    );
    let opts = TrainOptions {
        progress,
        until,
        checkpoint_every,
        command: Some(command),
        curves: format,
        ..TrainOptions::new(run_dir.clone(), kind)
    };
    let (result, asked) = supervised(py, threads, || cumulearn::commands::train::resume(trials, &opts))?;
    outcome(result, asked, &run_dir)
}
