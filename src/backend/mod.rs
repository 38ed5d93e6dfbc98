//! The interface every backend implements: step a batch of worlds block by block.

pub mod auto;
pub mod cpu;
mod create;
pub mod gpu;
pub mod gpu_like;
pub mod pretrain;

use crate::error::{LoadError, Result};
use crate::records::{BlockMetrics, BlockSpec, Params, WorldState};
/// The identity of a backend, which the run directory records (`run_dir::backend_id`).
pub use crate::run_dir::backend_id::{BackendId, BackendKind};
/// The factory: a backend of a kind for a batch, and the `auto` hook-up.
pub use create::{create, create_with};

pub trait Backend {
    /// What runs the worlds, for logs and benchmark tables.
    fn name(&self) -> String;
    /// What runs the worlds, as data that a later command reads back (`resume`).
    fn id(&self) -> BackendId;
    /// The instruction set the CPU step runs on (`model::simd`); `None` for a GPU.
    fn isa(&self) -> Option<&'static str> {
        None
    }
    /// Runs every world through one block; one entry per world, in batch order.
    fn run_block(&mut self, spec: BlockSpec) -> Result<Vec<BlockMetrics>>;
    /// Every world's state, in batch order.
    fn states(&mut self) -> Result<Vec<WorldState>>;
    /// Every world's weights, concatenated in batch order.
    fn weights(&mut self) -> Result<Vec<f32>>;
    /// Replaces every world's state and weights (as `states` and `weights` return them, from
    /// any backend) at a block boundary: the batch then continues from there.
    fn load(&mut self, states: &[WorldState], weights: &[f32]) -> Result<()>;
    /// Seconds the device spent stepping worlds since the last call, where it measures them
    /// (a GPU backend with timing on and TIMESTAMP_QUERY).
    fn device_seconds(&mut self) -> Option<f64> {
        None
    }
    /// The same backend over another batch of worlds of the same grids, its worlds as
    /// `create` starts them (`load` them after): what does not depend on the batch is kept
    /// (the GPU's opened device and compiled pipelines), and this batch's memory is released
    /// before the new one's is taken. Successive halving shrinks a run's batch at each rung.
    fn for_worlds(self: Box<Self>, params: Vec<Params>) -> Result<Box<dyn Backend>>;
}

/// Refuses states and weights that do not match the batch, naming what differs.
pub fn check_load(n_worlds: usize, weights_per_world: usize, states: &[WorldState], weights: &[f32]) -> Result<()> {
    if states.len() != n_worlds || weights.len() != n_worlds * weights_per_world {
        let (states, weights) = (states.len(), weights.len());
        return Err(LoadError::Size { states, weights, worlds: n_worlds, weights_per_world }.into());
    }
    if let Some(world) = states.iter().position(|s| s.block_done != 1) {
        return Err(LoadError::MidBlock { world }.into());
    }
    Ok(())
}
