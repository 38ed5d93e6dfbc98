//! The shapes a merge's files share (mod.rs checks and writes, stream.rs streams): a run to
//! merge, the order of the merged rows, and the error a merge refuses with. A leaf, so that
//! mod.rs only dispatches and stream.rs does not import it back.

use crate::error::Error;
use crate::run_dir::measures::Group;
use crate::run_dir::{RunDir, Summary};
use std::path::PathBuf;

pub(super) fn merge_error(message: String) -> Error {
    Error::Merge(message)
}

/// A run to merge: its summary, and its curves' columns and test blocks, found in a first
/// pass over them that holds a count per world, not the rows.
pub(super) struct Input {
    pub(super) dir: PathBuf,
    pub(super) run: RunDir,
    pub(super) summary: Summary,
    pub(super) axes: Vec<String>,
    pub(super) kept: Group,
    /// The training trials of its test blocks (every world has the same).
    pub(super) trials: Vec<u32>,
}

/// The order of the merged rows: each run's after the last's, its worlds renumbered after
/// the runs before; or the shards' interleaved by test block, then world.
pub(super) enum Order {
    RunByRun,
    ByBlockThenWorld,
}
