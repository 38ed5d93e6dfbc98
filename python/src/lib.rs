//! `cumulearn._cumulearn`: the library's configs, runs and results for the Python package in
//! `cumulearn/`, which wraps them in Python classes. Every function here calls the library
//! (`cumulearn` at the repository's root) as the CLI does; none computes anything of its own.
//!
//! `config`: `Config`, layered as `--config`/`--set` layer it. `run`: training and resuming
//! (the GIL released, Ctrl-C turned into the library's stop after the block). `dir`: what a
//! run directory holds (summary, report, scores, figures, weights, states, a replay).
//! `curves`: a run's curves as columns.

mod config;
mod curves;
mod dir;
mod run;

use cumulearn::error::{ConfigError, Error, RunDirError};
use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyFileExistsError, PyFileNotFoundError, PyMemoryError, PyOSError, PyValueError};
use pyo3::prelude::*;

create_exception!(
    _cumulearn,
    CumulearnError,
    PyException,
    "An error of cumulearn's that is neither a bad config (ValueError) nor a missing file."
);

/// The library's error as the Python exception a caller expects, with the library's text (the
/// CLI's wording): a bad config or a bad argument is a `ValueError`, a missing file a
/// `FileNotFoundError`, a non-empty output directory a `FileExistsError`, too little memory a
/// `MemoryError`; the rest are `CumulearnError`.
pub(crate) fn to_py(e: Error) -> PyErr {
    let text = e.to_string();
    match e {
        Error::Config(_) | Error::PlotPoint { .. } | Error::EmptyShard { .. } | Error::Isa { .. } => {
            PyValueError::new_err(text)
        }
        Error::Read { ref source, .. } if source.kind() == std::io::ErrorKind::NotFound => {
            PyFileNotFoundError::new_err(text)
        }
        Error::Read { .. } | Error::Write { .. } => PyOSError::new_err(text),
        Error::RunDir(RunDirError::OutputNotEmpty { .. } | RunDirError::OutputExists { .. }) => {
            PyFileExistsError::new_err(text)
        }
        Error::Memory { .. } => PyMemoryError::new_err(text),
        _ => CumulearnError::new_err(text),
    }
}

/// A bad argument of the module's own (a backend's name, say), in the library's words.
pub(crate) fn invalid(key: &str, value: &str, why: &str) -> PyErr {
    to_py(ConfigError::OutOfRange { key: key.into(), value: value.into(), why: why.into() }.into())
}

#[pymodule]
fn _cumulearn(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("CumulearnError", m.py().get_type::<CumulearnError>())?;
    m.add_class::<config::PyConfig>()?;
    m.add_function(wrap_pyfunction!(run::train, m)?)?;
    m.add_function(wrap_pyfunction!(run::resume, m)?)?;
    m.add_function(wrap_pyfunction!(dir::summary_json, m)?)?;
    m.add_function(wrap_pyfunction!(dir::report, m)?)?;
    m.add_function(wrap_pyfunction!(dir::scores, m)?)?;
    m.add_function(wrap_pyfunction!(dir::plot, m)?)?;
    m.add_function(wrap_pyfunction!(dir::run_config, m)?)?;
    m.add_function(wrap_pyfunction!(dir::world_weights, m)?)?;
    m.add_function(wrap_pyfunction!(dir::checkpoint_trials, m)?)?;
    m.add_function(wrap_pyfunction!(dir::is_run, m)?)?;
    m.add_function(wrap_pyfunction!(dir::finished, m)?)?;
    m.add_function(wrap_pyfunction!(dir::checkpoint_scores, m)?)?;
    m.add_function(wrap_pyfunction!(dir::stop_worlds, m)?)?;
    m.add_function(wrap_pyfunction!(dir::render, m)?)?;
    m.add_function(wrap_pyfunction!(dir::world_states, m)?)?;
    m.add_function(wrap_pyfunction!(curves::curves_columns, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
