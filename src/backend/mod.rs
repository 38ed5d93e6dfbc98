//! The interface every backend implements: step a batch of worlds block by block.

pub mod cpu;
pub mod gpu;
pub mod gpu_like;

use crate::error::{Error, GpuError, LoadError, Result};
use crate::model::simd::Isa;
use crate::records::{BlockMetrics, BlockSpec, Grids, Params, WorldState};
/// The identity of a backend, which the run directory records (`run_dir::backend_id`).
pub use crate::run_dir::backend_id::{BackendId, BackendKind};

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

/// Builds the backend for a batch (the CPU one on the instruction set `CUMULEARN_ISA` names,
/// else the fastest). `Auto` says on stderr which adapter it took, or why it
/// fell back to the CPU: only where there is no adapter (or only a software one); an adapter
/// that fails to open is an error naming it.
pub fn create(kind: BackendKind, grids: Grids, params: Vec<Params>) -> Result<Box<dyn Backend>> {
    create_with(kind, None, grids, params)
}

/// `create` with the GPU kernel to run (`None`: the adapter's default, `GpuKernel::for_adapter`).
pub fn create_with(
    kind: BackendKind,
    kernel: Option<gpu::GpuKernel>,
    grids: Grids,
    params: Vec<Params>,
) -> Result<Box<dyn Backend>> {
    let on = |device: gpu::GpuDevice| -> Result<Box<dyn Backend>> {
        let defaults = gpu::GpuOptions::for_adapter(&device.info);
        let options = gpu::GpuOptions { kernel: kernel.unwrap_or(defaults.kernel), ..defaults };
        Ok(Box::new(gpu::GpuBackend::on(device, grids, params.clone(), options)?))
    };
    match kind {
        BackendKind::Cpu => Ok(Box::new(cpu::CpuBackend::with_isa(grids, params, Isa::from_env()?))),
        BackendKind::Gpu => on(gpu::GpuDevice::new()?),
        BackendKind::Auto => match gpu::GpuDevice::new() {
            Ok(device) if device.info.device_type == wgpu::DeviceType::Cpu => {
                eprintln!("backend auto: only the software adapter {} (slower than the CPU backend); using the CPU backend, --backend gpu forces it", device.describe());
                Ok(Box::new(cpu::CpuBackend::with_isa(grids, params, Isa::from_env()?)))
            }
            Ok(device) => {
                eprintln!("backend auto: GPU adapter {}", device.describe());
                on(device)
            }
            Err(Error::Gpu(e @ GpuError::NoAdapter { .. })) => {
                eprintln!("backend auto: {e}; using the CPU backend");
                Ok(Box::new(cpu::CpuBackend::with_isa(grids, params, Isa::from_env()?)))
            }
            // An adapter that exists and fails is not a reason to run elsewhere unasked.
            Err(e) => Err(e),
        },
    }
}
