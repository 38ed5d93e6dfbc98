//! The GPU backend: every world's whole step in WGSL compute (`shaders/*.wgsl`, which mirror
//! `src/model` line for line), one invocation per world.
//!
//! Built once: device, shader, pipelines, buffers and one bind group per chunk of worlds.
//! Each block writes the `BlockSpec` uniform, resets the block on the device, then submits
//! rounds of dispatches (each world runs up to `steps_per_dispatch` steps per dispatch) until
//! a 4-byte counter says every world is done, and reads back the metrics (states and weights
//! only when asked: `Backend::states`, `Backend::weights`).

use super::Backend;
use crate::model::agent::{Grids, ARM_OUT, EYE_OUT, N_PRED, PRED_DISTR, PRED_FOOD, PRED_OUT, PRED_TOUCH};
use crate::model::{geometry, rbf, step, world};
use crate::records::{self, BlockMetrics, BlockSpec, DispatchSpec, Params, WorldState};
use crate::{rng, Error, Result};
use std::fmt::Write as _;
use wgpu::util::DeviceExt;

/// One shader stage: its file in `shaders/` and the Rust it mirrors.
pub struct Stage {
    pub name: &'static str,
    pub mirrors: &'static str,
    pub source: &'static str,
}

/// The stages, in the order they are concatenated after the generated prelude.
pub const STAGES: [Stage; 4] = [
    Stage { name: "rng", mirrors: "src/rng.rs", source: include_str!("../../shaders/rng.wgsl") },
    Stage {
        name: "world",
        mirrors: "src/model/geometry.rs, src/model/world.rs",
        source: include_str!("../../shaders/world.wgsl"),
    },
    Stage {
        name: "agent",
        mirrors: "src/model/rbf.rs, src/model/agent.rs, src/model/reinforcement.rs",
        source: include_str!("../../shaders/agent.wgsl"),
    },
    Stage { name: "step", mirrors: "src/model/step.rs", source: include_str!("../../shaders/step.wgsl") },
];

/// Invocations per workgroup on a GPU. On a CPU adapter (llvmpipe) each workgroup runs on one
/// thread as SIMD lanes, so smaller groups spread a small batch over the cores.
pub const WORKGROUP_SIZE: u32 = 64;
pub const CPU_WORKGROUP_SIZE: u32 = 8;

/// The bit of the `running` counter a world sets when the device ended its loops early.
pub const LOOPS_CUT: u32 = 1 << 31;

/// Set to 1 to make GPU tests fail instead of skipping when there is no adapter.
pub const REQUIRE_GPU_ENV: &str = "CUMULEARN_REQUIRE_GPU";

/// A constant the shaders share with Rust.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Constant {
    U32(u32),
    F32(f32),
}

/// Every constant the WGSL needs, taken from the Rust definitions.
pub fn constants(g: &Grids, workgroup_size: u32) -> Vec<(&'static str, Constant)> {
    use Constant::U32;
    let u = |x: usize| U32(u32::try_from(x).expect("grid sizes fit u32"));
    vec![
        ("WORKGROUP_SIZE", U32(workgroup_size)),
        ("EYE_GRID", U32(g.eye_grid)),
        ("ARM_GRID", U32(g.arm_grid)),
        ("PRED_GRID", U32(g.predictor_grid)),
        ("EYE_UNITS", u(g.eye_units())),
        ("ARM_UNITS", u(g.arm_units())),
        ("PRED_UNITS", u(g.pred_units())),
        ("EYE_OUT", u(EYE_OUT)),
        ("ARM_OUT", u(ARM_OUT)),
        ("PRED_OUT", u(PRED_OUT)),
        ("N_PRED", u(N_PRED)),
        ("PRED_FOOD", u(PRED_FOOD)),
        ("PRED_DISTR", u(PRED_DISTR)),
        ("PRED_TOUCH", u(PRED_TOUCH)),
        ("ARM_OFFSET", u(g.arm_offset())),
        ("PRED_OFFSET", u(g.pred_offset(0))),
        ("PRED_LEN", u(g.pred_len())),
        ("WEIGHTS_PER_WORLD", u(g.weights_per_world())),
        ("WIN", u(rbf::WIN)),
        ("DEG", Constant::F32(geometry::DEG)),
        ("EXP2_C0", Constant::F32(rbf::EXP2_POLY[0])),
        ("EXP2_C1", Constant::F32(rbf::EXP2_POLY[1])),
        ("EXP2_C2", Constant::F32(rbf::EXP2_POLY[2])),
        ("EXP2_C3", Constant::F32(rbf::EXP2_POLY[3])),
        ("EXP2_C4", Constant::F32(rbf::EXP2_POLY[4])),
        ("EXP2_C5", Constant::F32(rbf::EXP2_POLY[5])),
        ("CONDITION_EXTRINSIC", U32(records::CONDITION_EXTRINSIC)),
        ("CONDITION_SUB_TASKS", U32(records::CONDITION_SUB_TASKS)),
        ("CONDITION_INTRINSIC", U32(records::CONDITION_INTRINSIC)),
        ("CONDITION_PROGRESS", U32(records::CONDITION_PROGRESS)),
        ("PHASE_TRAIN", U32(records::PHASE_TRAIN)),
        ("PHASE_TEST", U32(records::PHASE_TEST)),
        ("EVENT_NONE", U32(records::EVENT_NONE)),
        ("EVENT_EATEN", U32(records::EVENT_EATEN)),
        ("EVENT_FELL", U32(records::EVENT_FELL)),
        ("EVENT_TIMEOUT", U32(records::EVENT_TIMEOUT)),
        ("STREAM_ACTION", U32(rng::STREAM_ACTION)),
        ("STREAM_GRASP", U32(rng::STREAM_GRASP)),
        ("STREAM_RESET", U32(rng::STREAM_RESET)),
        ("STREAM_RESET_ARM", U32(rng::STREAM_RESET_ARM)),
        ("STREAM_INIT", U32(rng::STREAM_INIT)),
        ("STREAM_FLICKER", U32(rng::STREAM_FLICKER)),
        ("PCG_MUL", U32(rng::PCG_MUL)),
        ("PCG_INC", U32(rng::PCG_INC)),
        ("MAX_RESET_ATTEMPTS", U32(world::MAX_RESET_ATTEMPTS)),
        ("LOOPS_CUT", U32(LOOPS_CUT)),
    ]
}

/// The WGSL declarations of `constants` and of every shared struct (`records::wgsl_structs`).
/// f32 values are written with Rust's shortest round-trip formatting, so the shader gets the
/// same bits.
pub fn prelude(g: &Grids, workgroup_size: u32) -> String {
    let mut s = String::from("// Generated by src/backend/gpu.rs from the Rust definitions.\n");
    for (name, c) in constants(g, workgroup_size) {
        match c {
            Constant::U32(v) => writeln!(s, "const {name}: u32 = {v}u;"),
            Constant::F32(v) => writeln!(s, "const {name}: f32 = {v:?}f;"),
        }
        .expect("writing to a String");
    }
    write!(s, "\n// Every struct shared with the host (src/records.rs).\n{}", records::wgsl_structs())
        .expect("writing to a String");
    s
}

/// The prelude followed by the named stages (in `STAGES` order).
pub fn source(g: &Grids, workgroup_size: u32, stages: &[&str]) -> String {
    let mut s = prelude(g, workgroup_size);
    for st in STAGES.iter().filter(|st| stages.contains(&st.name)) {
        write!(s, "\n// ---- shaders/{}.wgsl (mirrors {}) ----\n{}", st.name, st.mirrors, st.source)
            .expect("writing to a String");
    }
    s
}

/// The whole shader of the backend.
pub fn shader_source(g: &Grids, workgroup_size: u32) -> String {
    let names: Vec<&str> = STAGES.iter().map(|s| s.name).collect();
    source(g, workgroup_size, &names)
}

/// The adapter wgpu prefers (high performance), from `WGPU_BACKEND` or the primary backends.
pub fn adapter() -> Result<wgpu::Adapter> {
    let instance = wgpu::Instance::new(wgpu::InstanceDescriptor {
        backends: wgpu::Backends::from_env().unwrap_or(wgpu::Backends::PRIMARY),
        ..wgpu::InstanceDescriptor::new_without_display_handle()
    });
    let options =
        wgpu::RequestAdapterOptions { power_preference: wgpu::PowerPreference::HighPerformance, ..Default::default() };
    pollster::block_on(instance.request_adapter(&options)).map_err(|e| {
        Error::Gpu(format!("no GPU adapter ({e}); on Linux without a GPU, Mesa's software Vulkan driver (package mesa-vulkan-drivers) provides one"))
    })
}

/// For GPU tests: `true` when an adapter exists. Without one the test should return: this
/// prints why, unless `CUMULEARN_REQUIRE_GPU=1`, which turns the missing adapter into a panic.
pub fn adapter_or_skip(test: &str) -> bool {
    match adapter() {
        Ok(_) => true,
        Err(e) if std::env::var(REQUIRE_GPU_ENV).as_deref() == Ok("1") => panic!("{test}: {REQUIRE_GPU_ENV}=1 but {e}"),
        Err(e) => {
            eprintln!("skipping {test}: {e} (set {REQUIRE_GPU_ENV}=1 to fail instead)");
            false
        }
    }
}

/// An opened device and what it is.
pub struct GpuDevice {
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub info: wgpu::AdapterInfo,
    pub limits: wgpu::Limits,
}

impl GpuDevice {
    /// Opens the preferred adapter with all the limits it supports.
    pub fn new() -> Result<GpuDevice> {
        let adapter = adapter()?;
        let info = adapter.get_info();
        let limits = adapter.limits();
        let desc =
            wgpu::DeviceDescriptor { label: Some("cumulearn"), required_limits: limits.clone(), ..Default::default() };
        let (device, queue) = pollster::block_on(adapter.request_device(&desc))
            .map_err(|e| Error::Gpu(format!("cannot open adapter {}: {e}", info.name)))?;
        Ok(GpuDevice { device, queue, info, limits })
    }

    /// Adapter name, driver and graphics API, for logs.
    pub fn describe(&self) -> String {
        let i = &self.info;
        format!("{} (driver {} {}, {:?})", i.name, i.driver, i.driver_info, i.backend)
    }

    /// Workgroup size for this adapter (see `CPU_WORKGROUP_SIZE`).
    pub fn workgroup_size(&self) -> u32 {
        if self.info.device_type == wgpu::DeviceType::Cpu {
            CPU_WORKGROUP_SIZE
        } else {
            WORKGROUP_SIZE
        }
    }

    /// Compiles WGSL, turning validation errors into `Error::Gpu` instead of a panic.
    pub fn compile<T>(&self, what: &str, build: impl FnOnce(&wgpu::Device) -> T) -> Result<T> {
        let scope = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let out = build(&self.device);
        match pollster::block_on(scope.pop()) {
            None => Ok(out),
            Some(e) => Err(Error::Gpu(format!("{what} is not valid: {e}"))),
        }
    }

    /// Waits for the queue, then copies `size` bytes of `src` from `offset` back to the host.
    pub fn read(&self, src: &wgpu::Buffer, offset: u64, size: u64) -> Result<Vec<u8>> {
        if size == 0 {
            return Ok(Vec::new());
        }
        let staging = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("read-back"),
            size,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut enc = self.device.create_command_encoder(&Default::default());
        enc.copy_buffer_to_buffer(src, offset, &staging, 0, size);
        self.queue.submit([enc.finish()]);
        let slice = staging.slice(..);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| Error::Gpu(format!("waiting for the device: {e}")))?;
        rx.recv()
            .expect("map_async calls back during poll")
            .map_err(|e| Error::Gpu(format!("reading back a buffer: {e}")))?;
        let data = slice.get_mapped_range().map_err(|e| Error::Gpu(format!("reading back a buffer: {e}")))?.to_vec();
        staging.unmap();
        Ok(data)
    }

    /// Runs `entry` of a small compute shader over `workgroups` workgroups with `input` at
    /// binding 0 (read-only storage) and an output of `output_bytes` at binding 1; returns the
    /// output. For tests of single shader functions against their Rust mirror.
    pub fn run_kernel(
        &self,
        source: &str,
        entry: &str,
        input: &[u8],
        output_bytes: u64,
        workgroups: u32,
    ) -> Result<Vec<u8>> {
        let d = &self.device;
        let pipeline = self.compile("the kernel", |d| {
            let module = d.create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some(entry),
                source: wgpu::ShaderSource::Wgsl(source.into()),
            });
            d.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(entry),
                layout: None,
                module: &module,
                entry_point: Some(entry),
                compilation_options: Default::default(),
                cache: None,
            })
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
        self.queue.submit([enc.finish()]);
        self.read(&output, 0, output_bytes)
    }
}

/// How the backend runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct GpuOptions {
    /// Most steps a world runs per dispatch (bounds the time of one dispatch).
    pub steps_per_dispatch: u32,
    /// Dispatches recorded per submission before the host reads how many worlds still run.
    pub dispatches_per_submit: u32,
    /// Treat storage bindings and buffers as holding at most this many bytes (to exercise
    /// the splitting of the weights on any device).
    pub max_binding_bytes: Option<u64>,
}

impl GpuOptions {
    /// llvmpipe ends every loop of an invocation once the invocation has taken 65,535 loop
    /// iterations in all (Mesa's LP_MAX_TGSI_LOOP_ITERATIONS), silently. A step takes a few
    /// hundred, so a CPU adapter runs 32 steps per dispatch; the shader checks (`LOOPS_CUT`).
    pub fn for_adapter(info: &wgpu::AdapterInfo) -> Self {
        if info.device_type == wgpu::DeviceType::Cpu {
            GpuOptions { steps_per_dispatch: 32, dispatches_per_submit: 16, max_binding_bytes: None }
        } else {
            GpuOptions { steps_per_dispatch: 256, dispatches_per_submit: 8, max_binding_bytes: None }
        }
    }
}

/// Bytes of weights one learning step of one world reads and writes: each network is read at
/// the windows of s_t (`eval`) and read and written at those of s_{t-1} (`learn`), biases
/// included. With the paper's grids: 2,810 weights, 33,720 bytes; the roofline of docs/gpu.md.
pub fn weight_bytes_per_step() -> u64 {
    let w = rbf::WIN as u64;
    let touched = (2 * w * w + 1) * EYE_OUT as u64
        + (w.pow(4) + 1) * ARM_OUT as u64
        + N_PRED as u64 * (2 * w * w + 1) * PRED_OUT as u64;
    (1 + 2) * touched * std::mem::size_of::<f32>() as u64
}

/// How a batch is laid out on the device: worlds per weights buffer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Split {
    pub worlds_per_chunk: usize,
    pub chunks: usize,
}

/// Splits `n` worlds' weights into chunks that each fit one storage binding and one buffer;
/// refuses a batch whose batch-wide buffers (parameters, states, metrics) do not fit one
/// binding, naming the limit and the largest batch that fits.
pub fn split(
    g: &Grids,
    n: usize,
    limits: &wgpu::Limits,
    workgroup_size: u32,
    max_binding_bytes: Option<u64>,
) -> Result<Split> {
    let (mut limit, mut name) =
        (limits.max_storage_buffer_binding_size, "the adapter's max_storage_buffer_binding_size");
    if limits.max_buffer_size < limit {
        (limit, name) = (limits.max_buffer_size, "the adapter's max_buffer_size");
    }
    if let Some(cap) = max_binding_bytes.filter(|&c| c < limit) {
        (limit, name) = (cap, "GpuOptions::max_binding_bytes");
    }
    let sizes = [
        ("world states", std::mem::size_of::<WorldState>()),
        ("parameters", std::mem::size_of::<Params>()),
        ("metrics", std::mem::size_of::<BlockMetrics>()),
    ];
    let largest = sizes.iter().map(|(_, s)| limit / *s as u64).min().expect("three sizes") as usize;
    if let Some((what, size)) = sizes.iter().find(|(_, s)| (n as u64) * (*s as u64) > limit) {
        return Err(Error::Gpu(format!(
            "a batch of {n} worlds needs {} bytes of {what} in one storage binding, over {name} of {limit} bytes; the largest batch that fits is {largest} worlds",
            n as u64 * *size as u64
        )));
    }
    let per_world = g.weights_per_world() as u64 * 4;
    let by_index = u32::MAX as u64 / g.weights_per_world() as u64;
    let by_dispatch = limits.max_compute_workgroups_per_dimension as u64 * workgroup_size as u64;
    let per_chunk = (limit / per_world).min(by_index).min(by_dispatch) as usize;
    if per_chunk == 0 {
        return Err(Error::Gpu(format!(
            "one world's weights take {per_world} bytes, over {name} of {limit} bytes: no batch fits"
        )));
    }
    Ok(Split { worlds_per_chunk: per_chunk, chunks: n.div_ceil(per_chunk) })
}

struct Chunk {
    worlds: u32,
    weights: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
}

pub struct GpuBackend {
    gpu: GpuDevice,
    n_worlds: usize,
    weights_per_world: usize,
    workgroup_size: u32,
    options: GpuOptions,
    /// Longest trial of any world, to bound the dispatches of a block.
    max_steps: u32,
    /// Training trials every world has done at least.
    min_train_trials: u32,
    begin: wgpu::ComputePipeline,
    run: wgpu::ComputePipeline,
    states: wgpu::Buffer,
    metrics: wgpu::Buffer,
    spec: wgpu::Buffer,
    running: wgpu::Buffer,
    chunks: Vec<Chunk>,
}

impl GpuBackend {
    /// Opens the preferred adapter; an error if there is none.
    pub fn new(grids: Grids, params: Vec<Params>) -> Result<Self> {
        let device = GpuDevice::new()?;
        let options = GpuOptions::for_adapter(&device.info);
        Self::on(device, grids, params, options)
    }

    /// Builds the pipelines and buffers for a batch on an opened device. The worlds start as
    /// the CPU reference's do (`step::init_world`); weights are initialised on the device.
    pub fn on(gpu: GpuDevice, grids: Grids, params: Vec<Params>, options: GpuOptions) -> Result<Self> {
        let n = params.len();
        let wg = gpu.workgroup_size();
        let plan = split(&grids, n, &gpu.limits, wg, options.max_binding_bytes)?;
        let d = &gpu.device;
        let source = shader_source(&grids, wg);
        let storage = |binding, read_only| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Storage { read_only },
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        };
        let uniform = |binding| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Uniform,
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        };
        let (layout, [begin, run, init_weights]) = gpu.compile("the step shader (shaders/*.wgsl)", |d| {
            let module = d.create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some("step"),
                source: wgpu::ShaderSource::Wgsl(source.into()),
            });
            let layout = d.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some("world"),
                entries: &[
                    storage(0, true),
                    storage(1, false),
                    storage(2, false),
                    storage(3, false),
                    uniform(4),
                    uniform(5),
                    storage(6, false),
                ],
            });
            let pl = d.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: Some("world"),
                bind_group_layouts: &[Some(&layout)],
                immediate_size: 0,
            });
            let pipeline = |entry| {
                d.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                    label: Some(entry),
                    layout: Some(&pl),
                    module: &module,
                    entry_point: Some(entry),
                    compilation_options: Default::default(),
                    cache: None,
                })
            };
            (layout, ["begin_block", "run_steps", "init_weights"].map(pipeline))
        })?;

        let oom = d.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let buffer = |label, contents: &[u8], usage| {
            d.create_buffer_init(&wgpu::util::BufferInitDescriptor { label: Some(label), contents, usage })
        };
        use wgpu::BufferUsages as U;
        // Zero-sized bindings are invalid; an empty batch gets one unused element.
        let states0: Vec<WorldState> = params.iter().map(step::init_world).collect();
        let pad = |b: &[u8], size: usize| if b.is_empty() { vec![0u8; size] } else { b.to_vec() };
        let params_buf =
            buffer("params", &pad(bytemuck::cast_slice(&params), std::mem::size_of::<Params>()), U::STORAGE);
        let states = buffer(
            "states",
            &pad(bytemuck::cast_slice(&states0), std::mem::size_of::<WorldState>()),
            U::STORAGE | U::COPY_SRC | U::COPY_DST,
        );
        let metrics =
            buffer("metrics", &vec![0u8; n.max(1) * std::mem::size_of::<BlockMetrics>()], U::STORAGE | U::COPY_SRC);
        let spec = buffer(
            "spec",
            bytemuck::bytes_of(&BlockSpec { train_target: 0, test_trials: 0 }),
            U::UNIFORM | U::COPY_DST,
        );
        let running = buffer("running", &[0u8; 4], U::STORAGE | U::COPY_SRC | U::COPY_DST);
        let per_world = grids.weights_per_world() as u64 * 4;
        let chunks: Vec<Chunk> = (0..plan.chunks)
            .map(|c| {
                let first = c * plan.worlds_per_chunk;
                let worlds = plan.worlds_per_chunk.min(n - first) as u32;
                let weights = d.create_buffer(&wgpu::BufferDescriptor {
                    label: Some("weights"),
                    size: worlds as u64 * per_world,
                    usage: U::STORAGE | U::COPY_SRC | U::COPY_DST,
                    mapped_at_creation: false,
                });
                let ds =
                    DispatchSpec { first_world: first as u32, worlds, steps: options.steps_per_dispatch, check: 2 };
                let dispatch = buffer("dispatch", bytemuck::bytes_of(&ds), U::UNIFORM);
                let bind_group = d.create_bind_group(&wgpu::BindGroupDescriptor {
                    label: Some("chunk"),
                    layout: &layout,
                    entries: &[
                        wgpu::BindGroupEntry { binding: 0, resource: params_buf.as_entire_binding() },
                        wgpu::BindGroupEntry { binding: 1, resource: states.as_entire_binding() },
                        wgpu::BindGroupEntry { binding: 2, resource: metrics.as_entire_binding() },
                        wgpu::BindGroupEntry { binding: 3, resource: weights.as_entire_binding() },
                        wgpu::BindGroupEntry { binding: 4, resource: spec.as_entire_binding() },
                        wgpu::BindGroupEntry { binding: 5, resource: dispatch.as_entire_binding() },
                        wgpu::BindGroupEntry { binding: 6, resource: running.as_entire_binding() },
                    ],
                });
                Chunk { worlds, weights, bind_group }
            })
            .collect();
        if let Some(e) = pollster::block_on(oom.pop()) {
            return Err(Error::Gpu(format!(
                "out of device memory for {n} worlds ({} bytes of weights, {per_world} per world) on {}: {e}; run fewer worlds per batch",
                n as u64 * per_world,
                gpu.info.name
            )));
        }
        let max_steps = params.iter().map(|p| p.world.max_steps).max().unwrap_or(0).max(1);
        let backend = GpuBackend {
            gpu,
            n_worlds: n,
            weights_per_world: grids.weights_per_world(),
            workgroup_size: wg,
            options,
            max_steps,
            min_train_trials: 0,
            begin,
            run,
            states,
            metrics,
            spec,
            running,
            chunks,
        };
        backend.dispatch_all(&init_weights, 1);
        Ok(backend)
    }

    /// Records and submits `rounds` dispatches of `pipeline` over every chunk, each round
    /// after clearing the `running` counter.
    fn dispatch_all(&self, pipeline: &wgpu::ComputePipeline, rounds: u32) {
        let mut enc = self.gpu.device.create_command_encoder(&Default::default());
        for _ in 0..rounds {
            enc.clear_buffer(&self.running, 0, None);
            let mut pass = enc.begin_compute_pass(&Default::default());
            pass.set_pipeline(pipeline);
            for c in &self.chunks {
                pass.set_bind_group(0, &c.bind_group, &[]);
                pass.dispatch_workgroups(c.worlds.div_ceil(self.workgroup_size), 1, 1);
            }
        }
        self.gpu.queue.submit([enc.finish()]);
    }

    fn read_vec<T: bytemuck::Pod>(&self, buffer: &wgpu::Buffer) -> Result<Vec<T>> {
        let bytes = self.gpu.read(buffer, 0, (self.n_worlds * std::mem::size_of::<T>()) as u64)?;
        Ok(bytemuck::pod_collect_to_vec(&bytes))
    }
}

impl Backend for GpuBackend {
    fn name(&self) -> String {
        format!("gpu ({}, {:?})", self.gpu.info.name, self.gpu.info.backend)
    }

    fn run_block(&mut self, spec: BlockSpec) -> Result<Vec<BlockMetrics>> {
        if self.n_worlds == 0 {
            return Ok(Vec::new());
        }
        self.gpu.queue.write_buffer(&self.spec, 0, bytemuck::bytes_of(&spec));
        self.dispatch_all(&self.begin, 1);
        // No world needs more steps than its trials in this block at their longest.
        let after = spec.train_target.max(self.min_train_trials + 1);
        let trials = (after - self.min_train_trials) as u64 + spec.test_trials as u64 + 1;
        let bound = trials * self.max_steps as u64 + 1;
        let per_submit = self.options.steps_per_dispatch as u64 * self.options.dispatches_per_submit as u64;
        let mut steps = 0u64;
        loop {
            self.dispatch_all(&self.run, self.options.dispatches_per_submit);
            steps += per_submit;
            let running: u32 = bytemuck::pod_read_unaligned(&self.gpu.read(&self.running, 0, 4)?);
            if running & LOOPS_CUT != 0 {
                return Err(Error::Gpu(format!(
                    "{} ended the step's loops early (llvmpipe stops an invocation's loops after 65,535 iterations in all): run fewer than {} steps per dispatch (GpuOptions::steps_per_dispatch)",
                    self.gpu.info.name, self.options.steps_per_dispatch
                )));
            }
            if running == 0 {
                break;
            }
            if steps > bound {
                return Err(Error::Gpu(format!("{running} worlds still run after {steps} steps of a block that needs at most {bound}: the shader does not end trials")));
            }
        }
        self.min_train_trials = after;
        self.read_vec(&self.metrics)
    }

    fn states(&mut self) -> Result<Vec<WorldState>> {
        self.read_vec(&self.states)
    }

    fn weights(&mut self) -> Result<Vec<f32>> {
        let mut out = Vec::new();
        for c in &self.chunks {
            out.extend(bytemuck::pod_collect_to_vec::<u8, f32>(&self.gpu.read(&c.weights, 0, c.weights.size())?));
        }
        Ok(out)
    }

    fn load(&mut self, states: &[WorldState], weights: &[f32]) -> Result<()> {
        let per_world = self.weights_per_world;
        super::check_snapshot(self.n_worlds, per_world, states, weights)?;
        if self.n_worlds == 0 {
            return Ok(());
        }
        self.gpu.queue.write_buffer(&self.states, 0, bytemuck::cast_slice(states));
        let mut rest = weights;
        for c in &self.chunks {
            let (mine, tail) = rest.split_at(c.worlds as usize * per_world);
            self.gpu.queue.write_buffer(&c.weights, 0, bytemuck::cast_slice(mine));
            rest = tail;
        }
        self.min_train_trials = states.iter().map(|s| s.train_trials).min().unwrap_or(0);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;

    fn limits(binding: u64, buffer: u64) -> wgpu::Limits {
        wgpu::Limits { max_storage_buffer_binding_size: binding, max_buffer_size: buffer, ..wgpu::Limits::default() }
    }

    #[test]
    fn weights_split_into_chunks_that_fit_one_binding_and_one_buffer() {
        let g = Config::paper().grids;
        let per_world = g.weights_per_world() as u64 * 4;
        // WebGPU's default 128 MiB binding holds 1,235 worlds' weights.
        let s = split(&g, 4096, &limits(128 << 20, 256 << 20), 64, None).unwrap();
        assert_eq!(s, Split { worlds_per_chunk: ((128u64 << 20) / per_world) as usize, chunks: 4 });
        // The smaller of the two limits counts, and so does an explicit cap.
        assert_eq!(split(&g, 10, &limits(1 << 30, 3 * per_world), 64, None).unwrap().worlds_per_chunk, 3);
        assert_eq!(
            split(&g, 10, &limits(1 << 30, 1 << 30), 64, Some(2 * per_world + 5)).unwrap(),
            Split { worlds_per_chunk: 2, chunks: 5 }
        );
        // A chunk's dispatch stays within max_compute_workgroups_per_dimension.
        let mut l = limits(u64::MAX, u64::MAX);
        l.max_compute_workgroups_per_dimension = 2;
        assert_eq!(split(&g, 100, &l, 8, None).unwrap().worlds_per_chunk, 16);
    }

    #[test]
    fn a_batch_that_cannot_fit_is_refused_naming_the_limit_and_the_largest_batch() {
        let g = Config::paper().grids;
        let states = std::mem::size_of::<WorldState>() as u64;
        let err = split(&g, 5000, &limits(1 << 20, 1 << 30), 64, None).unwrap_err().to_string();
        let largest = (1u64 << 20) / states;
        assert!(
            err.contains("max_storage_buffer_binding_size")
                && err.contains(&format!("the largest batch that fits is {largest} worlds")),
            "{err}"
        );
        assert!(split(&g, largest as usize, &limits(1 << 20, 1 << 30), 64, None).is_ok());
        let err = split(&g, 5000, &limits(1 << 30, 1 << 20), 64, None).unwrap_err().to_string();
        assert!(err.contains("max_buffer_size"), "{err}");
        let err = split(&g, 1, &limits(100_000, 1 << 30), 64, None).unwrap_err().to_string();
        assert!(err.contains("one world's weights take 108624 bytes") && err.contains("no batch fits"), "{err}");
    }

    #[test]
    fn weight_traffic_per_step() {
        // Eye 2 × 25 units × 3 + 3, arm 625 × 4 + 4, predictors 3 × (2 × 25 + 1).
        assert_eq!(weight_bytes_per_step(), 3 * 4 * (153 + 2504 + 153));
        assert_eq!(weight_bytes_per_step(), 33_720);
    }

    #[test]
    fn stages_concatenate_in_table_order_after_the_prelude() {
        let g = Config::paper().grids;
        let src = shader_source(&g, 8);
        assert!(src.starts_with("// Generated by src/backend/gpu.rs"));
        assert!(
            src.contains("const WORKGROUP_SIZE: u32 = 8u;")
                && src.contains(&format!("const WEIGHTS_PER_WORLD: u32 = {}u;", g.weights_per_world()))
        );
        let at: Vec<usize> = STAGES
            .iter()
            .map(|s| src.find(&format!("// ---- shaders/{}.wgsl", s.name)).expect("stage included"))
            .collect();
        assert!(at.windows(2).all(|w| w[0] < w[1]), "{at:?}");
        assert!(!source(&g, 8, &["rng"]).contains("shaders/step.wgsl"));
    }
}
