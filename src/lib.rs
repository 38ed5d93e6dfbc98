//! cumulearn: the robot of "Cumulative learning through intrinsic reinforcements", trained
//! as batches of independent worlds on the CPU (reference) or a GPU (WGSL compute).
//!
//! Data flow: `config` → `batch` (one `records::Params` per world) → `backend` steps every
//! world through `model::step` (sense, reinforce, learn, act) → test blocks → `metrics` →
//! `run_dir` (curves.csv, summary.json, checkpoint.bin) → `plot` (the paper's figures) and
//! `report`; `train` (the protocol), `merge`, `plot`, `report`, `render` (a world's test
//! trials replayed from its checkpoint and drawn) and `bench` sit side by side above `run_dir`.

// The model's loops index several parallel arrays by one index (predictor k: its sensor,
// prediction and window), as the WGSL mirror does; iterators over one of them would hide that.
#![allow(clippy::needless_range_loop)]

pub mod backend;
pub mod batch;
pub mod bench;
pub mod check;
pub mod cli;
pub mod compare;
pub mod config;
pub mod error;
pub mod experiments;
pub mod font;
pub mod halving;
pub mod memory;
pub mod merge;
pub mod metrics;
pub mod model;
pub mod plot;
pub mod records;
pub mod render;
pub mod report;
pub mod run_dir;
pub mod shard;
pub mod signals;
pub mod slurm;
pub mod stats;
pub mod sweep;
#[doc(hidden)]
pub mod testing;
pub mod text;
pub mod train;

pub use error::{Error, Result};
