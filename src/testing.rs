//! Support for the project's own tests and benchmarks, kept out of the library's interface:
//! skipping a GPU test where there is no adapter, and running one shader function alone.

use crate::backend::gpu::{compute_pipeline, GpuDevice, GpuVariant, REQUIRE_GPU_ENV};
use crate::Result;
use wgpu::util::DeviceExt;

/// For GPU tests: `true` when an adapter exists. Without one the test should return: this
/// prints why, unless `CUMULEARN_REQUIRE_GPU=1`, which turns the missing adapter into a panic.
pub fn adapter_or_skip(test: &str) -> bool {
    match crate::backend::gpu::adapter() {
        Ok(_) => true,
        Err(e) if std::env::var(REQUIRE_GPU_ENV).as_deref() == Ok("1") => panic!("{test}: {REQUIRE_GPU_ENV}=1 but {e}"),
        Err(e) => {
            eprintln!("skipping {test}: {e} (set {REQUIRE_GPU_ENV}=1 to fail instead)");
            false
        }
    }
}

/// Runs `entry` of a small compute shader, built as `variant` builds the step shader, over
/// `workgroups` workgroups with `input` at binding 0 (read-only storage) and an output of
/// `output_bytes` at binding 1; returns the output. For tests of single shader functions
/// against their Rust mirror.
pub fn run_kernel(
    gpu: &GpuDevice,
    variant: GpuVariant,
    source: &str,
    entry: &str,
    input: &[u8],
    output_bytes: u64,
    workgroups: u32,
) -> Result<Vec<u8>> {
    let d = &gpu.device;
    let pipeline = gpu.compile("the kernel", |d| {
        let desc = wgpu::ShaderModuleDescriptor { label: Some(entry), source: wgpu::ShaderSource::Wgsl(source.into()) };
        // SAFETY: bounds checks stay; the tests' kernels loop only where the step shader does.
        let module = unsafe { d.create_shader_module_trusted(desc, variant.runtime_checks()) };
        compute_pipeline(d, None, &module, entry)
    })?;
    let usage = wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC;
    let input =
        d.create_buffer_init(&wgpu::util::BufferInitDescriptor { label: Some("input"), contents: input, usage });
    let output = d.create_buffer(&wgpu::BufferDescriptor {
        label: Some("output"),
        size: output_bytes,
        usage,
        mapped_at_creation: false,
    });
    let bind = d.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some(entry),
        layout: &pipeline.get_bind_group_layout(0),
        entries: &[
            wgpu::BindGroupEntry { binding: 0, resource: input.as_entire_binding() },
            wgpu::BindGroupEntry { binding: 1, resource: output.as_entire_binding() },
        ],
    });
    let mut enc = d.create_command_encoder(&Default::default());
    {
        let mut pass = enc.begin_compute_pass(&Default::default());
        pass.set_pipeline(&pipeline);
        pass.set_bind_group(0, &bind, &[]);
        pass.dispatch_workgroups(workgroups, 1, 1);
    }
    gpu.queue.submit([enc.finish()]);
    gpu.read(&output, 0, output_bytes)
}
