//! Every backend against the block protocol and against the CPU reference. Each check is a
//! function of `Backend`s written once and instantiated per backend; the tolerances and why
//! they are what they are: docs/gpu.md.

use cumulearn::backend::cpu::CpuBackend;
use cumulearn::backend::gpu::{self, GpuBackend, GpuDevice, GpuKernel, GpuOptions, GpuVariant};
use cumulearn::backend::Backend;
use cumulearn::commands::bench::bench_batch;
use cumulearn::commands::check::{self, counts, discrete, Scale};
use cumulearn::experiment::batch::Batch;
use cumulearn::records::{BlockMetrics, BlockSpec, Grids, Params, WorldState, PHASE_TRAIN};
use std::sync::Mutex;

/// llvmpipe spreads each dispatch over every core, so GPU tests run one at a time.
static ONE_GPU_TEST: Mutex<()> = Mutex::new(());

fn cpu(batch: &Batch) -> Box<dyn Backend> {
    Box::new(CpuBackend::new(batch.grids, batch.params()))
}

/// A kernel in one of its variants: what each GPU test runs on.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Kernel {
    kernel: GpuKernel,
    variant: GpuVariant,
}

impl std::fmt::Display for Kernel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}, {} variant", self.kernel, self.variant)
    }
}

fn gpu_with(batch: &Batch, k: Kernel, options: impl FnOnce(GpuOptions) -> GpuOptions) -> Box<dyn Backend> {
    let device = GpuDevice::new().expect("an adapter exists, so it opens");
    let options = options(GpuOptions { kernel: k.kernel, variant: k.variant, ..GpuOptions::for_adapter(&device.info) });
    Box::new(GpuBackend::on(device, batch.grids, batch.params(), options).expect("the batch fits"))
}

fn gpu(k: Kernel) -> impl Fn(&Batch) -> Box<dyn Backend> {
    move |batch| gpu_with(batch, k, |o| o)
}

/// A GPU test per kernel and variant: `name::workgroup::lean_lanes` runs `name` on the
/// workgroup kernel's lean-lanes variant, each skipping (saying why) without an adapter. A
/// variant is one line of `for_each_variant`. Only the default variant (what a hardware GPU
/// runs) has the checks against the CPU: the frozen baseline is held to its bits by
/// `gpu_kernels_give_the_frozen_baselines_bits`.
macro_rules! for_each_kernel {
    ($($name:ident),* $(,)?) => {$(
        mod $name {
            for_each_variant!($name, invocation, Invocation);
            for_each_variant!($name, workgroup, Workgroup);
        }
    )*};
}

macro_rules! for_each_variant {
    ($name:ident, $kernel_mod:ident, $kernel:ident) => {
        mod $kernel_mod {
            variant_test!($name, $kernel, lean_lanes, LeanLanes);
        }
    };
}

macro_rules! variant_test {
    ($name:ident, $kernel:ident, $variant_fn:ident, $variant:ident) => {
        #[test]
        fn $variant_fn() {
            use cumulearn::backend::gpu::{GpuKernel, GpuVariant};
            let k = crate::Kernel { kernel: GpuKernel::$kernel, variant: GpuVariant::$variant };
            let Some(_gpu) = crate::gpu_test(&format!("{} ({k})", stringify!($name))) else { return };
            crate::$name(k);
        }
    };
}

/// `None` (after saying why) when there is no adapter; else the lock that serializes GPU tests.
fn gpu_test(name: &str) -> Option<std::sync::MutexGuard<'static, ()>> {
    cumulearn::testing::adapter_or_skip(name).then(|| ONE_GPU_TEST.lock().unwrap_or_else(|e| e.into_inner()))
}

/// `n` worlds cycling through the three conditions, seeds 1..=n.
fn worlds(n: usize) -> Batch {
    bench_batch(n).expect("paper config")
}

/// `worlds(n)` varied as the checks vary them (`check::varied_worlds`).
fn varied_worlds(n: usize) -> Batch {
    check::varied_worlds(n).expect("paper config")
}

// ---- the block protocol, for any backend ----

fn follows_the_block_protocol(make: impl Fn(&Batch) -> Box<dyn Backend>) {
    let batch = worlds(6);
    let mut b = make(&batch);
    let m = b.run_block(BlockSpec { train_target: 3, test_trials: 2 }).unwrap();
    let s = b.states().unwrap();
    for (i, (m, s)) in m.iter().zip(&s).enumerate() {
        assert_eq!((m.train_trials, m.test_trials), (3, 2), "world {i}: {m:?}");
        assert!((3..=3 * 40).contains(&m.train_steps) && (2..=2 * 40).contains(&m.test_steps), "world {i}: {m:?}");
        assert!(
            m.eaten <= 2 && m.l_food <= 2 && m.l_distr <= 2 && m.touch <= 2 && m.train_eaten + m.train_fell <= 3,
            "world {i}: {m:?}"
        );
        // The block ended at a trial's end: a fresh trial, training next.
        assert_eq!(
            (s.block_done, s.phase, s.train_trials, s.trial, s.step, s.has_prev),
            (1, PHASE_TRAIN, 3, 5, 0, 0),
            "world {i}"
        );
    }
    // A target already reached: one more training trial, then the tests.
    let m = b.run_block(BlockSpec { train_target: 3, test_trials: 1 }).unwrap();
    let s = b.states().unwrap();
    for (m, s) in m.iter().zip(&s) {
        assert_eq!((m.train_trials, m.test_trials, s.train_trials, s.trial), (1, 1, 4, 7));
    }
    let w = b.weights().unwrap();
    assert_eq!(w.len(), 6 * batch.grids.weights_per_world());
    assert!(w.iter().all(|x| x.is_finite()) && w.iter().any(|&x| x != 0.0), "learning changed the weights");
}

#[test]
fn cpu_follows_the_block_protocol() {
    follows_the_block_protocol(cpu);
}

fn gpu_follows_the_block_protocol(k: Kernel) {
    follows_the_block_protocol(gpu(k));
}

// ---- a batch resized, for any backend (successive halving's rungs) ----

/// `for_worlds` over a subset, loaded with the subset's states and weights, continues as a
/// fresh backend of that subset loaded alike: the same bits, and fewer worlds.
fn resizes_to_a_subset(make: impl Fn(&Batch) -> Box<dyn Backend>) {
    let batch = worlds(7);
    let mut b = make(&batch);
    b.run_block(BlockSpec { train_target: 3, test_trials: 1 }).unwrap();
    let (states, weights) = (b.states().unwrap(), b.weights().unwrap());
    let per = batch.grids.weights_per_world();
    let keep = [1usize, 4, 6];
    let params = batch.params();
    let sub_states: Vec<WorldState> = keep.iter().map(|&i| states[i]).collect();
    let sub_weights: Vec<f32> = keep.iter().flat_map(|&i| weights[i * per..(i + 1) * per].to_vec()).collect();
    let sub = Batch { worlds: keep.iter().map(|&i| batch.worlds[i].clone()).collect(), ..batch.clone() };
    assert_eq!(sub.params(), keep.iter().map(|&i| params[i]).collect::<Vec<_>>());

    let mut resized = b.for_worlds(sub.params()).unwrap();
    resized.load(&sub_states, &sub_weights).unwrap();
    let mut fresh = make(&sub);
    fresh.load(&sub_states, &sub_weights).unwrap();
    let spec = BlockSpec { train_target: 6, test_trials: 2 };
    let (a, f) = (snapshot(resized.as_mut(), spec), snapshot(fresh.as_mut(), spec));
    assert_eq!(a.0.len(), 3);
    assert!(a == f, "the resized backend and a fresh one of the subset differ");
}

#[test]
fn cpu_resizes_to_a_subset() {
    resizes_to_a_subset(cpu);
}

fn gpu_resizes_to_a_subset(k: Kernel) {
    resizes_to_a_subset(gpu(k));
}

/// Backends of any size on one device (or its clones) share each kernel and variant's
/// compiled shader.
#[test]
fn gpu_compiles_each_kernel_once_per_device() {
    let Some(_gpu) = gpu_test("gpu_compiles_each_kernel_once_per_device") else { return };
    let device = GpuDevice::new().expect("an adapter exists, so it opens");
    let on = |n: usize, kernel: GpuKernel, variant: GpuVariant| {
        let batch = worlds(n);
        let options = GpuOptions { kernel, variant, ..GpuOptions::for_adapter(&device.info) };
        GpuBackend::on(device.clone(), batch.grids, batch.params(), options).expect("the batch fits")
    };
    let newest = GpuVariant::default();
    assert_eq!(device.cached_builds(), 0);
    let (a, b) = (on(3, GpuKernel::Invocation, newest), on(40, GpuKernel::Invocation, newest));
    assert_eq!(device.cached_builds(), 1, "one shader for both sizes");
    let resized = Box::new(a).for_worlds(worlds(5).params()).unwrap();
    assert_eq!(device.cached_builds(), 1, "for_worlds compiles nothing");
    let _c = on(3, GpuKernel::Workgroup, newest);
    assert_eq!(device.cached_builds(), 2, "one more for the other kernel");
    let _d = on(3, GpuKernel::Workgroup, GpuVariant::Old);
    assert_eq!(device.cached_builds(), 3, "one more for the frozen baseline");
    drop((b, resized));
}

// ---- determinism, for any backend ----

/// Metrics, states and weights after one block.
type Snapshot = (Vec<BlockMetrics>, Vec<WorldState>, Vec<f32>);

fn snapshot(b: &mut dyn Backend, spec: BlockSpec) -> Snapshot {
    let m = b.run_block(spec).unwrap();
    (m, b.states().unwrap(), b.weights().unwrap())
}

fn is_deterministic(make: impl Fn(&Batch) -> Box<dyn Backend>) {
    let batch = worlds(5);
    let spec = BlockSpec { train_target: 4, test_trials: 2 };
    let a = snapshot(make(&batch).as_mut(), spec);
    let b = snapshot(make(&batch).as_mut(), spec);
    assert!(a == b, "two runs of the same batch differ");
}

#[test]
fn cpu_is_deterministic() {
    is_deterministic(cpu);
}

fn gpu_is_deterministic(k: Kernel) {
    is_deterministic(gpu(k));
}

/// Both kernels give the bits (metrics, states, weights) of the frozen `old` baseline, the
/// workgroup kernel as main 1763410 had it, over training and test trials, terminal updates
/// included: the changes since reorder memory traffic and move the step's control flow into
/// step.wgsl, never arithmetic; the sums of each term's pay, which the baseline predates, are
/// left out. (The checks against the CPU run on the default variant:
/// `name::kernel::lean_lanes`.) The baseline is the workgroup kernel's alone.
#[test]
fn gpu_kernels_give_the_frozen_baselines_bits() {
    let Some(_gpu) = gpu_test("gpu_kernels_give_the_frozen_baselines_bits") else { return };
    let batch = varied_worlds(9);
    let spec = BlockSpec { train_target: 12, test_trials: 2 };
    let old = snapshot(gpu(Kernel { kernel: GpuKernel::Workgroup, variant: GpuVariant::Old })(&batch).as_mut(), spec);
    assert!(old.2.iter().any(|&w| w != 0.0) && old.0.iter().all(|m| m.train_steps > 0), "the block learned");
    for kernel in [GpuKernel::Invocation, GpuKernel::Workgroup] {
        let k = Kernel { kernel, variant: GpuVariant::default() };
        let mut new = snapshot(gpu(k)(&batch).as_mut(), spec);
        // The baseline predates each term's pay, which it declares and leaves at 0.
        new.0.iter_mut().for_each(|m| m.term_pay = [0.0; 5]);
        assert!(new == old, "{k}: other bits than the frozen baseline");
    }
    let device = GpuDevice::new().expect("an adapter exists, so it opens");
    let options =
        GpuOptions { kernel: GpuKernel::Invocation, variant: GpuVariant::Old, ..GpuOptions::for_adapter(&device.info) };
    let err = GpuBackend::on(device, batch.grids, batch.params(), options).err().expect("refused").to_string();
    assert!(err.contains("--gpu-variant old") && err.contains("workgroup kernel's only"), "{err}");
}

/// A fresh backend loaded with another's state at a block end continues exactly as the
/// original does; a snapshot of the wrong batch is refused.
fn continues_from_a_loaded_snapshot(
    make: impl Fn(&Batch) -> Box<dyn Backend>,
    fresh: impl Fn(&Batch) -> Box<dyn Backend>,
) {
    let batch = varied_worlds(5);
    let mut a = make(&batch);
    let (_, states, weights) = snapshot(a.as_mut(), BlockSpec { train_target: 3, test_trials: 2 });
    let next = BlockSpec { train_target: 6, test_trials: 2 };
    let expected = snapshot(a.as_mut(), next);
    let mut b = fresh(&batch);
    b.load(&states, &weights).unwrap();
    assert!(
        b.states().unwrap() == states && b.weights().unwrap() == weights,
        "load then read back changed the snapshot"
    );
    assert!(snapshot(b.as_mut(), next) == expected, "the loaded backend continued differently");

    let err = b.load(&states[..4], &weights).unwrap_err().to_string();
    assert!(err.contains("4 world states") && err.contains("batch of 5 worlds"), "{err}");
    let mut mid = states.clone();
    mid[2].block_done = 0;
    assert!(b.load(&mid, &weights).unwrap_err().to_string().contains("world 2 is not at the end of a block"));
}

#[test]
fn cpu_continues_from_a_loaded_snapshot() {
    continues_from_a_loaded_snapshot(cpu, cpu);
}

fn gpu_continues_from_a_loaded_snapshot(k: Kernel) {
    // Loaded into weights split over three buffers.
    let two_worlds = |b: &Batch| 2 * b.grids.weights_per_world() as u64 * 4;
    continues_from_a_loaded_snapshot(gpu(k), |b| {
        gpu_with(b, k, |o| GpuOptions { max_binding_bytes: Some(two_worlds(b)), ..o })
    });
    // A CPU checkpoint goes on on the device (the state layout is shared).
    let batch = varied_worlds(5);
    let (_, states, weights) = snapshot(cpu(&batch).as_mut(), BlockSpec { train_target: 3, test_trials: 2 });
    let mut g = gpu(k)(&batch);
    g.load(&states, &weights).unwrap();
    assert!(g.states().unwrap() == states && g.weights().unwrap() == weights);
    g.run_block(BlockSpec { train_target: 6, test_trials: 2 }).unwrap();
    assert!(g.states().unwrap().iter().all(|s| s.train_trials == 6 && s.block_done == 1));
}

fn gpu_weights_split_over_buffers_give_the_same_bits(k: Kernel) {
    let batch = worlds(7);
    let three_worlds = 3 * batch.grids.weights_per_world() as u64 * 4;
    let limits = GpuDevice::new().unwrap().limits;
    let split = gpu::split(&batch.grids, 7, &limits, Some(three_worlds)).unwrap();
    assert_eq!((split.worlds_per_chunk, split.chunks), (3, 3));
    let spec = BlockSpec { train_target: 3, test_trials: 1 };
    let whole = snapshot(gpu(k)(&batch).as_mut(), spec);
    // Also fewer steps per dispatch: the same block in more submissions.
    let parts =
        |o| GpuOptions { max_binding_bytes: Some(three_worlds), steps_per_dispatch: 5, dispatches_per_submit: 3, ..o };
    let parts = snapshot(gpu_with(&batch, k, parts).as_mut(), spec);
    assert!(whole == parts, "splitting the weights over three buffers, or the dispatch size, changed the results");
}

fn gpu_refuses_results_when_the_device_cut_its_loops_short(k: Kernel) {
    let batch = worlds(2);
    let cpu_adapter = GpuDevice::new().unwrap().info.device_type == wgpu::DeviceType::Cpu;
    let mut b = gpu_with(&batch, k, |o| GpuOptions { steps_per_dispatch: 1000, dispatches_per_submit: 1, ..o });
    let r = b.run_block(BlockSpec { train_target: 30, test_trials: 0 });
    if cpu_adapter {
        let msg = r.expect_err("1,000 steps take more than llvmpipe's 65,535 loop iterations").to_string();
        assert!(msg.contains("steps_per_dispatch"), "{msg}");
    } else {
        r.expect("a GPU runs every loop to its end");
    }
}

fn gpu_runs_an_empty_batch(k: Kernel) {
    let mut b = gpu(k)(&worlds(0));
    assert!(b.run_block(BlockSpec { train_target: 1, test_trials: 1 }).unwrap().is_empty());
    assert!(b.states().unwrap().is_empty() && b.weights().unwrap().is_empty());
}

fn gpu_refuses_a_batch_over_the_binding_limit(k: Kernel) {
    let batch = worlds(600);
    let device = GpuDevice::new().unwrap();
    let options = GpuOptions {
        kernel: k.kernel,
        variant: k.variant,
        max_binding_bytes: Some(120_000),
        ..GpuOptions::for_adapter(&device.info)
    };
    let err = GpuBackend::on(device, batch.grids, batch.params(), options)
        .err()
        .expect("600 worlds' parameters need 160,800 bytes");
    let msg = err.to_string();
    // The largest per-world record sets it (`Params`, since it holds the terms).
    let largest = 120_000 / std::mem::size_of::<WorldState>().max(std::mem::size_of::<Params>());
    assert!(
        msg.contains("max_binding_bytes") && msg.contains(&format!("the largest batch that fits is {largest} worlds")),
        "{msg}"
    );
}

fn gpu_dispatches_in_2d_beyond_the_per_dimension_limit(k: Kernel) {
    // 20 worlds: 3 workgroups of the invocation kernel on llvmpipe, 20 of the workgroup
    // kernel; at most 2 per dimension they go 2-D, with groups to spare in the last row.
    let batch = varied_worlds(20);
    let spec = BlockSpec { train_target: 2, test_trials: 1 };
    let flat = snapshot(gpu(k)(&batch).as_mut(), spec);
    let tiled =
        snapshot(gpu_with(&batch, k, |o| GpuOptions { max_workgroups_per_dimension: Some(2), ..o }).as_mut(), spec);
    assert!(flat == tiled, "a 2-D dispatch changed the results");
}

/// A batch of more worlds than max_compute_workgroups_per_dimension (65,535 on Vulkan) lets
/// workgroups along one dimension, with the workgroup kernel's workgroup per world: where a
/// chunk holds them all it is dispatched in 2-D, elsewhere (llvmpipe's 128 MiB bindings hold
/// 6,145 of these worlds) it is split into chunks. Small grids and one-step trials keep it
/// short (1.4 GB of weights); the last worlds match the CPU. (The forced limit above tests the
/// 2-D dispatch of both kernels on any adapter.)
#[test]
fn gpu_runs_more_than_65535_worlds() {
    let Some(_gpu) = gpu_test("gpu_runs_more_than_65535_worlds") else { return };
    let k = Kernel { kernel: GpuKernel::Workgroup, variant: GpuVariant::default() };
    let n = 65_536 + 64;
    let mut batch = worlds(n);
    batch.grids = Grids { eye_grid: 5, arm_grid: 5, predictor_grid: 5 };
    for w in &mut batch.worlds {
        w.params.world.max_steps = 1;
    }
    let limits = GpuDevice::new().unwrap().limits;
    let plan = gpu::split(&batch.grids, n, &limits, None).unwrap();
    let (x, y) = gpu::dispatch_shape(plan.worlds_per_chunk as u32, limits.max_compute_workgroups_per_dimension);
    eprintln!(
        "{n} worlds: {} chunks of up to {} worlds, dispatched as {x} x {y} workgroups",
        plan.chunks, plan.worlds_per_chunk
    );
    // One trial of one step per world, one dispatch per submission: on llvmpipe every
    // workgroup of a dispatch costs its start even when its world is done.
    let spec = BlockSpec { train_target: 1, test_trials: 0 };
    let mut g = gpu_with(&batch, k, |o| GpuOptions { dispatches_per_submit: 1, ..o });
    let m = g.run_block(spec).unwrap();
    let s = g.states().unwrap();
    let tail: Vec<usize> = (n - 64..n).collect();
    let mut last = batch.clone();
    last.worlds = tail.iter().map(|&i| batch.worlds[i].clone()).collect();
    let mut c = cpu(&last);
    let mc = c.run_block(spec).unwrap();
    let sc = c.states().unwrap();
    for (k, &i) in tail.iter().enumerate() {
        assert_eq!(counts(&m[i]), counts(&mc[k]), "world {i}");
        assert_eq!(discrete(&s[i]), discrete(&sc[k]), "world {i}");
    }
    assert!(m.iter().all(|m| m.train_trials == 1 && m.train_steps == 1), "every world ran the block");
}

for_each_kernel!(
    gpu_follows_the_block_protocol,
    gpu_resizes_to_a_subset,
    gpu_is_deterministic,
    gpu_continues_from_a_loaded_snapshot,
    gpu_weights_split_over_buffers_give_the_same_bits,
    gpu_refuses_results_when_the_device_cut_its_loops_short,
    gpu_runs_an_empty_batch,
    gpu_refuses_a_batch_over_the_binding_limit,
    gpu_dispatches_in_2d_beyond_the_per_dimension_limit,
    gpu_matches_cpu_exactly_on_events_after_a_short_block,
    gpu_matches_cpu_after_2000_learning_steps,
    gpu_learning_curves_agree_with_cpu_over_1000_trials,
);

// ---- the GPU against the CPU reference: the checks of `cumulearn check` (src/commands/check/) ----

fn cpu_ok(batch: &Batch) -> cumulearn::Result<Box<dyn Backend>> {
    Ok(cpu(batch))
}

fn assert_passes(r: cumulearn::Result<check::CheckResult>) {
    let r = r.expect("the check runs");
    eprintln!("{}", r.line());
    assert!(r.passed(), "{}", r.line());
}

fn gpu_matches_cpu_exactly_on_events_after_a_short_block(k: Kernel) {
    let g = gpu(k);
    assert_passes(check::short_block(&cpu_ok, &|b| Ok(g(b)), Scale::Full));
}

fn gpu_matches_cpu_after_2000_learning_steps(k: Kernel) {
    let g = gpu(k);
    assert_passes(check::learning_steps(&cpu_ok, &|b| Ok(g(b)), Scale::Full));
}

for_each_kernel!(gpu_matches_cpu_with_progress_and_a_flickering_distractor);

fn gpu_matches_cpu_with_progress_and_a_flickering_distractor(k: Kernel) {
    let g = gpu(k);
    assert_passes(check::progress_and_flicker(&cpu_ok, &|b| Ok(g(b)), Scale::Full));
}

// ---- learning curves ----

fn gpu_learning_curves_agree_with_cpu_over_1000_trials(k: Kernel) {
    // 15 worlds: two workgroups of the invocation kernel on llvmpipe, one per core. The
    // workgroup kernel runs about 6 times slower there (docs/gpu.md): 300 trials on a CPU
    // adapter keep CI short.
    let cpu_adapter = GpuDevice::new().unwrap().info.device_type == wgpu::DeviceType::Cpu;
    let g = gpu(k);
    assert_passes(check::curves_at(
        &cpu_ok,
        &|b| Ok(g(b)),
        Scale::Full,
        k.kernel == GpuKernel::Workgroup && cpu_adapter,
    ));
}

#[test]
#[ignore = "about 15 million world-steps: minutes on a GPU, far too long on llvmpipe for CI; run with --ignored"]
fn gpu_learning_curves_agree_with_cpu_over_20000_trials() {
    let Some(_gpu) = gpu_test("gpu_learning_curves_agree_with_cpu_over_20000_trials") else { return };
    for kernel in [GpuKernel::Invocation, GpuKernel::Workgroup] {
        let g = gpu(Kernel { kernel, variant: GpuVariant::default() });
        assert_passes(check::curves(&cpu_ok, &|b| Ok(g(b)), 6, 20_000, 500, 50));
    }
}
