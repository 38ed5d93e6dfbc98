//! Errors of the library: each message names the key, flag, file or limit to fix.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("cannot read {path}: {source}")]
    Read { path: PathBuf, source: std::io::Error },
    #[error("{origin} is not valid TOML: {message}")]
    Parse { origin: String, message: String },
    #[error("config: {message}")]
    Invalid { message: String },
    #[error("unknown config key `{key}` in {origin}")]
    UnknownKey { key: String, origin: String },
    #[error("config key `{key}` in {origin} must be {expected}, got {got}")]
    WrongType { key: String, origin: String, expected: String, got: String },
    #[error("`{key}` = {value} is out of range: {why}")]
    OutOfRange { key: String, value: String, why: String },
    #[error("--set `{arg}`: expected KEY=VALUE with KEY like `learning.Re`")]
    BadOverride { arg: String },
    #[error("output directory {path} is not empty (it holds {entry}); choose another --out or pass --force")]
    OutputNotEmpty { path: PathBuf, entry: String },
    #[error("output file {path} exists; choose another path or pass --force")]
    OutputExists { path: PathBuf },
    #[error("{path}, line {line}: {message}")]
    Curves { path: PathBuf, line: u64, message: String },
    #[error("cannot draw {path}: {message}")]
    Plot { path: PathBuf, message: String },
    #[error("cannot write {path}: {source}")]
    Write { path: PathBuf, source: std::io::Error },
    #[error("GPU: {0}")]
    Gpu(String),
    #[error("{dir} has no summary.json: the run has not finished (stopped by --until, killed, or still running); `cumulearn resume {dir}` continues it, `cumulearn plot {dir}` draws what it has")]
    Unfinished { dir: PathBuf },
    #[error("{dir} is being written by another cumulearn process (its {lock} is locked); wait for it, or choose another --out")]
    Busy { dir: PathBuf, lock: &'static str },
    #[error("snapshot: {0}")]
    Snapshot(String),
    #[error("checkpoint {path}: {message}")]
    Checkpoint { path: PathBuf, message: String },
    #[error("merge: {0}")]
    Merge(String),
    #[error("sweep: {0}")]
    Sweep(String),
    #[error("shard: {0}")]
    Shard(String),
    #[error("{0}")]
    Memory(String),
    #[error("slurm: {0}")]
    Slurm(String),
}

pub type Result<T> = std::result::Result<T, Error>;
