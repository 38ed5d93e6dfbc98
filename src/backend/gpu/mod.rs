//! The GPU backend: every world's whole step in WGSL compute (`shaders/*.wgsl`, which mirror
//! `src/model` line for line), in one of two kernels (`GpuKernel`): one invocation or one
//! workgroup per world.
//!
//! Built once: device, shader, pipelines, buffers and one bind group per chunk of worlds.
//! Each block writes the `BlockSpec` uniform, resets the block on the device, then submits
//! rounds of dispatches (each world runs up to `steps_per_dispatch` steps per dispatch) until
//! a 4-byte counter says every world is done, and reads back the metrics (states and weights
//! only when asked: `Backend::states`, `Backend::weights`).
//!
//! `shader`: the stages and the generated prelude; `device`: the adapter and device (and the
//! helpers of the GPU tests); `plan`: options and the split of a batch into chunks;
//! `backend`: `GpuBackend`; `compiler`: the driver's statistics of the kernels (raw Vulkan), of the SPIR-V
//! `spirv` writes as wgpu would; `executed`: the operations a kernel executes per world-step,
//! counted on naga's IR, with `frequencies`, what it cannot say, measured from a CPU run.

mod backend;
pub mod compiler;
mod device;
pub mod executed;
pub mod frequencies;
mod plan;
mod shader;
pub mod spirv;

pub use backend::GpuBackend;
pub use device::{adapter, compute_pipeline, GpuDevice, REQUIRE_GPU_ENV};
pub use plan::{
    dispatch_shape, kernel_for_adapter, split, weight_bytes_per_step, DeviceLayout, GpuKernel, GpuOptions, GpuVariant,
    Split, CPU_STEPS_PER_DISPATCH, STEPS_PER_DISPATCH,
};
pub use shader::{
    check_variant, constants, frozen_old, kernel_file, prelude, shader_source, source, Constant, Stage,
    CPU_WORKGROUP_SIZE, FROZEN_METRICS_END, FROZEN_METRICS_NOW, FROZEN_OLD, LOOPS_CUT, NOT_MIRRORED, STAGES,
    WORKGROUP_SIZE, WORLD_LANES,
};
