//! cumulearn: the robot of "Cumulative learning through intrinsic reinforcements", trained
//! as batches of independent worlds on the CPU (reference) or a GPU (WGSL compute).
//!
//! Data flow: `config` → `batch` (one `layout::Params` per world) → `backend` steps every
//! world through `model::step` (sense, reinforce, learn, act) → test blocks → `metrics` →
//! `output` (curves.csv, summary.json) → `plot` (the paper's figures).

pub mod backend;
pub mod batch;
pub mod bench;
pub mod checkpoint;
pub mod cli;
pub mod config;
pub mod error;
pub mod experiments;
pub mod layout;
pub mod memory;
pub mod merge;
pub mod metrics;
pub mod model;
pub mod output;
pub mod plot;
pub mod report;
pub mod rng;
pub mod shard;
pub mod signals;
pub mod slurm;
pub mod train;

pub use error::{Error, Result};
