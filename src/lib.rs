//! cumulearn: the robot of "Cumulative learning through intrinsic reinforcements", trained
//! as batches of independent worlds on the CPU (reference) or a GPU (WGSL compute).
//!
//! Data flow: `experiment::config` → `experiment::batch` (one `records::Params` per world)
//! → `backend` steps every world through `model::step` (sense, reinforce, learn, act) → test
//! blocks → `run_dir::metrics` → `run_dir` (`RunDir`: curves, summary.json, checkpoint.bin)
//! → `commands` (`train`, `merge`, `plot`, `report`, `compare`, `render`, `check`, `bench`,
//! `slurm`), side by side above the rest.

// The model's loops index several parallel arrays by one index (predictor k: its sensor,
// prediction and window), as the WGSL mirror does; iterators over one of them would hide that.
#![allow(clippy::needless_range_loop)]

// The layers, bottom to top; nothing below imports anything above.
// The shared records (buffer structs, parameters with their bounds), errors, numbers in text
// and the exact tests on seed counts: what every layer uses.
pub mod error;
#[cfg(test)]
pub(crate) mod paper;
pub mod records;
pub mod stats;
pub mod text;
// The paper: geometry, sensors, controllers, reinforcement, learning, one step.
pub mod model;
// The run directory and every file format in it, with the measures its curves hold.
pub mod run_dir;
// The backends that step a batch: the CPU reference and the WGSL one.
pub mod backend;
// An experiment: config, its worlds (batch, sweep, shard), its memory, successive halving.
pub mod experiment;
// One module per command, and what only commands share (signals, the figures' font).
pub mod cli;
pub mod commands;
#[doc(hidden)]
pub mod testing;

pub use error::{Error, Result};
