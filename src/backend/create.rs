//! The backends' factory: a `BackendKind` and a batch in, a running backend out, with the
//! `--backend auto` hook-up (its policy is `auto::auto`). Apart from the trait's file, so
//! that `Backend` sits in a leaf that the backends implement.

use super::{auto, cpu, gpu, Backend, BackendKind};
use crate::error::{Error, GpuError, Result};
use crate::model::simd::Isa;
use crate::records::{Grids, Params};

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
