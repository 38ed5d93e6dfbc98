//! The backend: pipelines, buffers and one bind group per chunk of worlds, built once; each
//! block writes the `BlockSpec` uniform, resets the block on the device, then submits rounds
//! of dispatches until a 4-byte counter says every world is done.

use super::{
    check_variant, compute_pipeline, dispatch_shape, shader_source, split, DeviceLayout, GpuDevice, GpuKernel,
    GpuOptions, GpuVariant, LOOPS_CUT,
};
use crate::backend::Backend;
use crate::error::GpuError;
use crate::model::step;
use crate::records::{BlockMetrics, BlockSpec, DispatchSpec, Grids, Params, WorldState};
use crate::Result;
use wgpu::util::DeviceExt;

struct Chunk {
    worlds: u32,
    weights: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
}

/// The compiled shader of a grid and kernel: what a batch of any size runs.
#[derive(Clone)]
struct Pipelines {
    grids: Grids,
    layout: wgpu::BindGroupLayout,
    begin: wgpu::ComputePipeline,
    run: wgpu::ComputePipeline,
    init_weights: wgpu::ComputePipeline,
}

pub struct GpuBackend {
    gpu: GpuDevice,
    pipelines: Pipelines,
    n_worlds: usize,
    weights_per_world: usize,
    /// Where each network lies in a world's block of `weights` (the host converts).
    layout: DeviceLayout,
    workgroup_size: u32,
    options: GpuOptions,
    /// Longest trial of any world, to bound the dispatches of a block.
    max_steps: u32,
    /// Training trials every world has done at least.
    min_train_trials: u32,
    states: wgpu::Buffer,
    metrics: wgpu::Buffer,
    spec: wgpu::Buffer,
    running: wgpu::Buffer,
    chunks: Vec<Chunk>,
    /// Timestamps around each submission of step dispatches, when `GpuOptions::timing` and
    /// the adapter has TIMESTAMP_QUERY; the seconds they add up to since the last read.
    timer: Option<Timer>,
    device_seconds: f64,
}

/// What `dispatch_all` dispatches: `run_steps` (a workgroup per world in the workgroup kernel),
/// or an entry point of one invocation per world.
enum Entry<'a> {
    Steps,
    PerWorld(&'a wgpu::ComputePipeline),
}

/// Two timestamps (the start of a submission's first pass, the end of its last) and where
/// they are resolved to.
struct Timer {
    queries: wgpu::QuerySet,
    resolved: wgpu::Buffer,
    /// Nanoseconds per timestamp tick.
    period: f64,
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
        check_variant(&grids, options.kernel, options.variant)?;
        let pipelines = Pipelines::compile(&gpu, grids, options)?;
        Self::with(gpu, pipelines, params, options)
    }

    /// The buffers for a batch, on compiled pipelines.
    fn with(gpu: GpuDevice, pipelines: Pipelines, params: Vec<Params>, options: GpuOptions) -> Result<Self> {
        let n = params.len();
        let grids = pipelines.grids;
        let wg = gpu.workgroup_size();
        let plan = split(&grids, n, &gpu.limits, options.max_binding_bytes)?;
        // Weights, state, parameters and metrics of each world, against the device's memory.
        let device_bytes = grids.weights_per_world() as u64 * 4
            + (std::mem::size_of::<WorldState>() + std::mem::size_of::<Params>() + std::mem::size_of::<BlockMetrics>())
                as u64;
        super::device::check_device_memory(n, device_bytes, gpu.device_memory, &gpu.info.name)?;
        let d = &gpu.device;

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
                    layout: &pipelines.layout,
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
            return Err(GpuError::Limit {
                limit: "device memory",
                message: format!(
                    "out of device memory for {n} worlds ({} bytes of weights, {per_world} per world) on {}: {e}; run fewer worlds per batch",
                    n as u64 * per_world,
                    gpu.info.name
                ),
            }
            .into());
        }
        let max_steps = params.iter().map(|p| p.world.max_steps).max().unwrap_or(0).max(1);
        let timer = (options.timing && d.features().contains(wgpu::Features::TIMESTAMP_QUERY)).then(|| Timer {
            queries: d.create_query_set(&wgpu::QuerySetDescriptor {
                label: Some("step time"),
                ty: wgpu::QueryType::Timestamp,
                count: 2,
            }),
            resolved: d.create_buffer(&wgpu::BufferDescriptor {
                label: Some("step time"),
                size: 16,
                usage: U::QUERY_RESOLVE | U::COPY_SRC,
                mapped_at_creation: false,
            }),
            period: gpu.queue.get_timestamp_period() as f64,
        });
        let backend = GpuBackend {
            gpu,
            pipelines,
            n_worlds: n,
            weights_per_world: grids.weights_per_world(),
            layout: DeviceLayout::new(&grids, options.variant),
            workgroup_size: wg,
            options,
            max_steps,
            min_train_trials: 0,
            states,
            metrics,
            spec,
            running,
            chunks,
            timer,
            device_seconds: 0.0,
        };
        backend.dispatch_all(Entry::PerWorld(&backend.pipelines.init_weights), 1);
        Ok(backend)
    }

    /// Records and submits `rounds` dispatches of `pipeline` over every chunk, each round
    /// after clearing the `running` counter; the steps between the two timestamps of `timer`.
    fn dispatch_all(&self, entry: Entry, rounds: u32) {
        let (pipeline, steps) = match entry {
            Entry::Steps => (&self.pipelines.run, true),
            Entry::PerWorld(p) => (p, false),
        };
        let timer = self.timer.as_ref().filter(|_| steps);
        let mut enc = self.gpu.device.create_command_encoder(&Default::default());
        let max = self
            .options
            .max_workgroups_per_dimension
            .unwrap_or(u32::MAX)
            .min(self.gpu.limits.max_compute_workgroups_per_dimension);
        for round in 0..rounds {
            enc.clear_buffer(&self.running, 0, None);
            // The first pass writes the start, the last the end; the others none.
            let ends = round == 0 || round + 1 == rounds;
            let timestamp_writes = timer.filter(|_| ends).map(|t| wgpu::ComputePassTimestampWrites {
                query_set: &t.queries,
                beginning_of_pass_write_index: (round == 0).then_some(0),
                end_of_pass_write_index: (round + 1 == rounds).then_some(1),
            });
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor { label: None, timestamp_writes });
            pass.set_pipeline(pipeline);
            for c in &self.chunks {
                // The workgroup kernel's run_steps takes a workgroup per world, every other
                // entry point an invocation per world.
                let groups = if steps && self.options.kernel == GpuKernel::Workgroup {
                    c.worlds
                } else {
                    c.worlds.div_ceil(self.workgroup_size)
                };
                let (x, y) = dispatch_shape(groups, max);
                pass.set_bind_group(0, &c.bind_group, &[]);
                pass.dispatch_workgroups(x, y, 1);
            }
        }
        if let Some(t) = timer {
            enc.resolve_query_set(&t.queries, 0..2, &t.resolved, 0);
        }
        self.gpu.queue.submit([enc.finish()]);
    }

    /// The device time of the last timed submission, added to `device_seconds`.
    fn add_device_time(&mut self) -> Result<()> {
        if let Some(t) = &self.timer {
            let ticks: [u64; 2] = bytemuck::pod_read_unaligned(&self.gpu.read(&t.resolved, 0, 16)?);
            self.device_seconds += ticks[1].saturating_sub(ticks[0]) as f64 * t.period * 1e-9;
        }
        Ok(())
    }

    /// Begins a block of `spec` (`None`: goes on with the one begun) and submits `dispatches`
    /// dispatches of it, waiting for no end: `cumulearn check` steps one world so, a step per
    /// dispatch, beside the CPU, to name the step where the two part.
    pub fn steps_into_block(&mut self, begin: Option<BlockSpec>, dispatches: u32) {
        if let Some(spec) = begin {
            self.gpu.queue.write_buffer(&self.spec, 0, bytemuck::bytes_of(&spec));
            self.dispatch_all(Entry::PerWorld(&self.pipelines.begin), 1);
        }
        self.dispatch_all(Entry::Steps, dispatches);
    }

    /// One world's weights, read back alone (a big batch's need not fit the host twice).
    pub fn world_weights(&self, world: usize) -> Result<Vec<f32>> {
        let (per, chunk) = (self.weights_per_world, world / self.chunks[0].worlds as usize);
        let at = (world - chunk * self.chunks[0].worlds as usize) * per * 4;
        let device: Vec<f32> =
            bytemuck::pod_collect_to_vec(&self.gpu.read(&self.chunks[chunk].weights, at as u64, per as u64 * 4)?);
        Ok(self.layout.to_cpu(&device))
    }

    fn read_vec<T: bytemuck::Pod>(&self, buffer: &wgpu::Buffer) -> Result<Vec<T>> {
        let bytes = self.gpu.read(buffer, 0, (self.n_worlds * std::mem::size_of::<T>()) as u64)?;
        Ok(bytemuck::pod_collect_to_vec(&bytes))
    }
}

impl Pipelines {
    /// The step shader for a grid and kernel, compiled once per device (the slow part of
    /// starting a backend: about 30 s on llvmpipe without its disk cache).
    fn compile(gpu: &GpuDevice, grids: Grids, options: GpuOptions) -> Result<Pipelines> {
        let wg = gpu.workgroup_size();
        let key =
            format!("step shader: {grids:?}, {:?} kernel, {} variant, workgroup {wg}", options.kernel, options.variant);
        gpu.cached(&key, || Self::build(gpu, grids, options.kernel, options.variant, wg))
    }

    fn build(gpu: &GpuDevice, grids: Grids, kernel: GpuKernel, variant: GpuVariant, wg: u32) -> Result<Pipelines> {
        let source = shader_source(&grids, kernel, variant, wg);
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
            let desc =
                wgpu::ShaderModuleDescriptor { label: Some("step"), source: wgpu::ShaderSource::Wgsl(source.into()) };
            // SAFETY: the checks dropped from the variant's are naga's loop countdown alone
            // (bounds checks stay), and every loop of shaders/ ends: each is bounded by a
            // constant or a uniform, as the comment above it says (tests/layout.rs checks
            // that every loop has one).
            let module = unsafe { d.create_shader_module_trusted(desc, variant.runtime_checks()) };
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
            let pipeline = |entry| compute_pipeline(d, Some(&pl), &module, entry);
            (layout, ["begin_block", "run_steps", "init_weights"].map(pipeline))
        })?;

        Ok(Pipelines { grids, layout, begin, run, init_weights })
    }
}

impl Backend for GpuBackend {
    fn name(&self) -> String {
        let (info, o) = (&self.gpu.info, &self.options);
        if o.variant == GpuVariant::default() {
            format!("gpu ({}, {:?}, {} kernel)", info.name, info.backend, o.kernel)
        } else {
            format!("gpu ({}, {:?}, {} kernel, {} variant)", info.name, info.backend, o.kernel, o.variant)
        }
    }

    fn id(&self) -> crate::backend::BackendId {
        crate::backend::BackendId::Gpu {
            adapter: self.gpu.info.name.clone(),
            api: format!("{:?}", self.gpu.info.backend),
            kernel: self.options.kernel,
        }
    }

    fn device_seconds(&mut self) -> Option<f64> {
        self.timer.as_ref()?;
        Some(std::mem::take(&mut self.device_seconds))
    }

    fn run_block(&mut self, spec: BlockSpec) -> Result<Vec<BlockMetrics>> {
        if self.n_worlds == 0 {
            return Ok(Vec::new());
        }
        self.gpu.queue.write_buffer(&self.spec, 0, bytemuck::bytes_of(&spec));
        self.dispatch_all(Entry::PerWorld(&self.pipelines.begin), 1);
        // No world needs more steps than its trials in this block at their longest.
        let after = spec.train_target.max(self.min_train_trials + 1);
        let trials = (after - self.min_train_trials) as u64 + spec.test_trials as u64 + 1;
        let bound = trials * self.max_steps as u64 + 1;
        let per_submit = self.options.steps_per_dispatch as u64 * self.options.dispatches_per_submit as u64;
        let mut steps = 0u64;
        loop {
            self.dispatch_all(Entry::Steps, self.options.dispatches_per_submit);
            steps += per_submit;
            let running: u32 = bytemuck::pod_read_unaligned(&self.gpu.read(&self.running, 0, 4)?);
            self.add_device_time()?;
            if running & LOOPS_CUT != 0 {
                return Err(GpuError::Failed {
                    adapter: self.gpu.info.name.clone(),
                    what: "a block",
                    message: format!(
                        "the driver ended the step's loops early (llvmpipe stops an invocation's loops after 65,535 iterations in all): run fewer than {} steps per dispatch (GpuOptions::steps_per_dispatch)",
                        self.options.steps_per_dispatch
                    ),
                }
                .into());
            }
            if running == 0 {
                break;
            }
            if steps > bound {
                return Err(GpuError::Failed {
                    adapter: self.gpu.info.name.clone(),
                    what: "a block",
                    message: format!("{running} worlds still run after {steps} steps of a block that needs at most {bound}: the shader does not end trials"),
                }
                .into());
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
            let device: Vec<f32> = bytemuck::pod_collect_to_vec(&self.gpu.read(&c.weights, 0, c.weights.size())?);
            out.extend(self.layout.to_cpu(&device));
        }
        Ok(out)
    }

    fn load(&mut self, states: &[WorldState], weights: &[f32]) -> Result<()> {
        let per_world = self.weights_per_world;
        crate::backend::check_load(self.n_worlds, per_world, states, weights)?;
        if self.n_worlds == 0 {
            return Ok(());
        }
        self.gpu.queue.write_buffer(&self.states, 0, bytemuck::cast_slice(states));
        let mut rest = weights;
        for c in &self.chunks {
            let (mine, tail) = rest.split_at(c.worlds as usize * per_world);
            self.gpu.queue.write_buffer(&c.weights, 0, bytemuck::cast_slice(&self.layout.to_device(mine)));
            rest = tail;
        }
        self.min_train_trials = states.iter().map(|s| s.train_trials).min().unwrap_or(0);
        Ok(())
    }

    /// The opened device and compiled pipelines kept: no shader compiles again.
    fn for_worlds(self: Box<Self>, params: Vec<Params>) -> Result<Box<dyn Backend>> {
        let GpuBackend { gpu, pipelines, options, states, metrics, spec, running, chunks, timer, .. } = *self;
        drop((states, metrics, spec, running, chunks, timer));
        Ok(Box::new(GpuBackend::with(gpu, pipelines, params, options)?))
    }
}
