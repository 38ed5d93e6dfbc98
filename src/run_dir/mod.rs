//! A run directory and every file it holds, each named, written and read here and nowhere
//! else: `dir` (`RunDir`: the names, the lock, COMMAND, config.toml), `atomic` (the one
//! whole-file write), `measures` (the
//! curves' columns as one table, which every form of them reads), `curves`
//! (curves.csv and what it becomes when a run ends), `parquet` (curves.parquet), `rows` (curves read row by row, in bounded memory), `summary`
//! (summary.json), `checkpoint` (checkpoint.bin), `snapshots`
//! (snapshots.bin), `submission` (a Slurm submission's folders), `provenance` (provenance.json). The commands that
//! make and read runs (`train`, `merge`, `plot`, `report`) sit above it side by side.

pub mod atomic;
pub mod backend_id;
pub mod checkpoint;
pub mod curves;
pub mod dir;
pub mod measures;
pub mod metrics;
pub mod parquet;
pub mod provenance;
pub mod rows;
pub mod snapshots;
pub mod submission;
pub mod summary;

pub use checkpoint::{Checkpoint, SavedWorld};
pub use curves::{Curves, CurvesFormat, CurvesWriter, Row, WorldCurve};
pub use dir::RunDir;
pub use summary::{GroupSummary, Summary, WorldSummary};
