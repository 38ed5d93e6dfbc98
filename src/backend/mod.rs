//! The interface every backend implements: step a batch of worlds block by block.

pub mod auto;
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
/// else the fastest). `Auto` takes whichever `auto::auto` expects to step this batch faster
/// and says on stderr which, with the model's numbers; an adapter that fails to open is an
/// error naming it.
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
        BackendKind::Auto => {
            let probe = gpu::GpuDevice::new();
            let (adapter, name) = match &probe {
                Ok(device) if device.info.device_type == wgpu::DeviceType::Cpu => {
                    (auto::Adapter::Software, device.describe())
                }
                Ok(device) => (auto::Adapter::Hardware, device.describe()),
                Err(Error::Gpu(e @ GpuError::NoAdapter { .. })) => (auto::Adapter::None, e.to_string()),
                Err(e) => (auto::Adapter::Failed, e.to_string()),
            };
            let decision = auto::auto(adapter, params.len(), rayon::current_num_threads());
            match (decision.choice, probe) {
                // An adapter that exists and fails is not a reason to run elsewhere unasked.
                (auto::Choice::Refuse, Err(e)) => Err(e),
                (auto::Choice::Gpu, Ok(device)) => {
                    eprintln!("{}", decision.message(&name));
                    on(device)
                }
                _ => {
                    eprintln!("{}", decision.message(&name));
                    Ok(Box::new(cpu::CpuBackend::with_isa(grids, params, Isa::from_env()?)))
                }
            }
        }
    }
}
