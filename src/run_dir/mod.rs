//! A run directory and every file it holds, each named, written and read here and nowhere
//! else, as cargo's `Layout` is to `target/`: `dir` (`RunDir`: the lock, COMMAND,
//! config.toml), `files` (`RunDir`'s method for each other file, reading as writing), `names`
//! (the files' names, private to this module), `atomic` (the one whole-file write),
//! `measures` (the curves' columns as one table, which every form of them reads), `curves`
//! (curves.csv and what it becomes when a run ends), `convert` (a finished run's curves into another form), `parquet` (curves.parquet), `reader`
//! (curves read row by row, in bounded memory), `row_text` (a row as curves.csv's text), `summary` (summary.json), `checkpoint`
//! (checkpoint.bin), `snapshots` (snapshots.bin), `shard` (shard.toml), `backend_id` (which
//! backend ran it), `submission` (a Slurm submission's folders and jobs.toml), `provenance`
//! (provenance.json). The commands
//! that make and read runs (`train`, `merge`, `plot`, `report`) sit above it side by side.

pub mod atomic;
pub mod backend_id;
pub mod checkpoint;
pub mod convert;
pub mod curves;
pub mod dir;
mod files;
pub mod measures;
pub mod metrics;
mod names;
pub mod parquet;
pub mod provenance;
pub mod reader;
mod row_text;
pub mod shard;
pub mod snapshots;
pub mod submission;
pub mod summary;
#[cfg(test)]
pub(crate) mod test_rows;

pub use checkpoint::{Checkpoint, SavedWorld};
pub use curves::{Curves, CurvesFormat, CurvesWriter, Row, WorldCurve};
pub use dir::RunDir;
pub use summary::{GroupSummary, Summary, WorldSummary};
