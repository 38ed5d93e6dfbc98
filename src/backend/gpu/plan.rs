//! Chunk planning: how the backend runs (`GpuOptions`), which worlds share a weights buffer
//! (`split`, from the adapter's limits), and the weight traffic of one step.

use crate::model::agent::{ARM_OUT, EYE_OUT, N_PRED, PRED_OUT};
use crate::records::{BlockMetrics, Grids, Params, WorldState, WIN};
use crate::{error::GpuError, Result};

/// Which compute kernel steps the worlds: a record of the run directory's
/// (`run_dir::backend_id`), since checkpoints name the kernel that ran.
pub use crate::run_dir::backend_id::GpuKernel;

/// The default kernel for an adapter, by reasoning until a hardware GPU has measured both
/// (docs/gpu.md). On a GPU the workgroup kernel: a warp per world reads each row of the arm
/// in 3 sectors and 4,096 worlds are 4,096 warps, where one invocation per world spreads each
/// load over 32 worlds' sectors and 4,096 worlds are 128 warps. On a CPU adapter (llvmpipe)
/// the invocation kernel, measured 6 times faster there: its SIMD lanes run eight worlds'
/// scalar parts at once.
pub fn kernel_for_adapter(info: &wgpu::AdapterInfo) -> GpuKernel {
    if info.device_type == wgpu::DeviceType::Cpu {
        GpuKernel::Invocation
    } else {
        GpuKernel::Workgroup
    }
}

/// The form of a kernel's shader: the kernels as they are, or the frozen baseline that the
/// first hardware GPU times them against (`bench --gpu-variant old,lean-lanes`). The rungs
/// between the two (`unbounded-loops` to `aligned-rows`) are history: their measures stay in
/// docs/gpu.md ("Cost model per world-step"), their code in git. Both forms give the same bits.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum GpuVariant {
    /// The workgroup kernel before the ladder of changes, frozen as main 1763410 assembled it
    /// (shaders/frozen/workgroup-old.wgsl, the paper's grids only), created with naga's loop
    /// countdown (`ShaderRuntimeChecks::force_loop_bounding`) as it was then.
    Old,
    /// The kernels as they are (shaders/kernels/): one `step()` in step.wgsl, the workgroup
    /// kernel's lead keeping a step's values in workgroup memory, every loop as written.
    #[default]
    LeanLanes,
}

impl GpuVariant {
    /// Every form, the frozen one first.
    pub const ALL: [GpuVariant; 2] = [GpuVariant::Old, GpuVariant::LeanLanes];

    pub fn name(self) -> &'static str {
        match self {
            GpuVariant::Old => "old",
            GpuVariant::LeanLanes => "lean-lanes",
        }
    }

    /// Whether each world's arm comes first on the device (`DeviceLayout`).
    pub fn arm_first(self) -> bool {
        self != GpuVariant::Old
    }

    /// The runtime checks the shader module is created with: bounds checks always, naga's
    /// loop countdown only in the frozen baseline.
    pub fn runtime_checks(self) -> wgpu::ShaderRuntimeChecks {
        wgpu::ShaderRuntimeChecks {
            force_loop_bounding: self == GpuVariant::Old,
            ..wgpu::ShaderRuntimeChecks::checked()
        }
    }
}

impl std::fmt::Display for GpuVariant {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Where each network of a world lies in the world's block of the device's weights, against
/// the CPU's layout (`Grids::arm_offset`, `Grids::pred_offset`): the same networks, each in one
/// piece, in the same world stride; the kernels put the arm first (its rows on 16 bytes), the
/// frozen `old` baseline keeps the CPU's order. The WGSL's
/// `NET_EYE`, `NET_ARM` and `NET_PRED`; the host converts on upload and read-back.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DeviceLayout {
    /// (start in the CPU's layout, start on the device, length) of the eye, the arm and the
    /// predictors (all N_PRED).
    blocks: [(usize, usize, usize); 3],
    per_world: usize,
}

impl DeviceLayout {
    pub fn new(g: &Grids, variant: GpuVariant) -> Self {
        let (eye, arm, preds) = (g.eye_len(), g.arm_len(), N_PRED * g.pred_len());
        let (eye_at, arm_at) = if variant.arm_first() { (arm, 0) } else { (0, eye) };
        DeviceLayout {
            blocks: [(0, eye_at, eye), (eye, arm_at, arm), (eye + arm, eye + arm, preds)],
            per_world: g.weights_per_world(),
        }
    }

    /// Where the eye's weights start in a world's block on the device.
    pub fn eye(&self) -> usize {
        self.blocks[0].1
    }

    pub fn arm(&self) -> usize {
        self.blocks[1].1
    }

    /// Where the first predictor's start; each next one `Grids::pred_len` after.
    pub fn pred(&self) -> usize {
        self.blocks[2].1
    }

    /// Whether the device's layout is the CPU's (nothing to convert).
    pub fn is_the_cpus(&self) -> bool {
        self.blocks.iter().all(|&(cpu, device, _)| cpu == device)
    }

    /// Whole worlds' weights from the CPU's layout into the device's.
    pub fn to_device(&self, cpu: &[f32]) -> Vec<f32> {
        self.convert(cpu, true)
    }

    /// Whole worlds' weights from the device's layout into the CPU's.
    pub fn to_cpu(&self, device: &[f32]) -> Vec<f32> {
        self.convert(device, false)
    }

    fn convert(&self, from: &[f32], to_device: bool) -> Vec<f32> {
        assert_eq!(from.len() % self.per_world.max(1), 0, "whole worlds");
        if self.is_the_cpus() {
            return from.to_vec();
        }
        let mut out = vec![0.0; from.len()];
        for (src, dst) in from.chunks_exact(self.per_world).zip(out.chunks_exact_mut(self.per_world)) {
            for &(cpu, device, n) in &self.blocks {
                let (a, b) = if to_device { (cpu, device) } else { (device, cpu) };
                dst[b..b + n].copy_from_slice(&src[a..a + n]);
            }
        }
        out
    }
}

/// How the backend runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct GpuOptions {
    /// The kernel that steps the worlds.
    pub kernel: GpuKernel,
    /// The form of its shader (the newest by default).
    pub variant: GpuVariant,
    /// Most steps a world runs per dispatch (bounds the time of one dispatch).
    pub steps_per_dispatch: u32,
    /// Dispatches recorded per submission before the host reads how many worlds still run.
    pub dispatches_per_submit: u32,
    /// Treat storage bindings and buffers as holding at most this many bytes (to exercise
    /// the splitting of the weights on any device).
    pub max_binding_bytes: Option<u64>,
    /// Treat max_compute_workgroups_per_dimension as this (to exercise 2-D dispatch on few worlds).
    pub max_workgroups_per_dimension: Option<u32>,
    /// Time the step dispatches on the device (timestamp queries, where the adapter has them):
    /// `Backend::device_seconds`. Costs one more read-back per submission.
    pub timing: bool,
}

/// Steps a world runs per dispatch on a GPU, and on a CPU adapter (`GpuOptions::for_adapter`).
pub const STEPS_PER_DISPATCH: u32 = 256;
pub const CPU_STEPS_PER_DISPATCH: u32 = 32;

impl GpuOptions {
    /// llvmpipe ends every loop of an invocation once the invocation has taken 65,535 loop
    /// iterations in all (Mesa's LP_MAX_TGSI_LOOP_ITERATIONS), silently. A step takes a few
    /// hundred, so a CPU adapter runs 32 steps per dispatch; the shader checks (`LOOPS_CUT`).
    pub fn for_adapter(info: &wgpu::AdapterInfo) -> Self {
        let (steps_per_dispatch, dispatches_per_submit) = if info.device_type == wgpu::DeviceType::Cpu {
            (CPU_STEPS_PER_DISPATCH, 16)
        } else {
            (STEPS_PER_DISPATCH, 8)
        };
        GpuOptions {
            kernel: kernel_for_adapter(info),
            variant: GpuVariant::default(),
            steps_per_dispatch,
            dispatches_per_submit,
            max_binding_bytes: None,
            max_workgroups_per_dimension: None,
            timing: false,
        }
    }
}

/// The workgroup counts (x, y) of a dispatch of `groups` workgroups, at most `max` along x:
/// 2-D beyond `max`, the shader's `group_index` numbers them back, and the extra groups of
/// the last row find no world.
pub fn dispatch_shape(groups: u32, max: u32) -> (u32, u32) {
    if groups <= max {
        (groups, 1)
    } else {
        (max, groups.div_ceil(max))
    }
}

/// Bytes of weights one learning step of one world reads and writes: each network is read at
/// the windows of s_t (`eval`) and read and written at those of s_{t-1} (`learn`), biases
/// included. With the paper's grids: 2,810 weights, 33,720 bytes; the roofline of docs/gpu.md.
pub fn weight_bytes_per_step() -> u64 {
    let w = WIN as u64;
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
pub fn split(g: &Grids, n: usize, limits: &wgpu::Limits, max_binding_bytes: Option<u64>) -> Result<Split> {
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
        return Err(GpuError::Limit {
            limit: name,
            message: format!(
                "a batch of {n} worlds needs {} bytes of {what} in one storage binding, over {name} of {limit} bytes; the largest batch that fits is {largest} worlds",
                n as u64 * *size as u64
            ),
        }
        .into());
    }
    let per_world = g.weights_per_world() as u64 * 4;
    let by_index = u32::MAX as u64 / g.weights_per_world() as u64;
    let per_chunk = (limit / per_world).min(by_index) as usize;
    if per_chunk == 0 {
        return Err(GpuError::Limit {
            limit: name,
            message: format!("one world's weights take {per_world} bytes, over {name} of {limit} bytes: no batch fits"),
        }
        .into());
    }
    Ok(Split { worlds_per_chunk: per_chunk, chunks: n.div_ceil(per_chunk) })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::paper;

    fn limits(binding: u64, buffer: u64) -> wgpu::Limits {
        wgpu::Limits { max_storage_buffer_binding_size: binding, max_buffer_size: buffer, ..wgpu::Limits::default() }
    }

    #[test]
    fn weights_split_into_chunks_that_fit_one_binding_and_one_buffer() {
        let g = paper::grids();
        let per_world = g.weights_per_world() as u64 * 4;
        // WebGPU's default 128 MiB binding holds 1,235 worlds' weights.
        let s = split(&g, 4096, &limits(128 << 20, 256 << 20), None).unwrap();
        assert_eq!(s, Split { worlds_per_chunk: ((128u64 << 20) / per_world) as usize, chunks: 4 });
        // The smaller of the two limits counts, and so does an explicit cap.
        assert_eq!(split(&g, 10, &limits(1 << 30, 3 * per_world), None).unwrap().worlds_per_chunk, 3);
        assert_eq!(
            split(&g, 10, &limits(1 << 30, 1 << 30), Some(2 * per_world + 5)).unwrap(),
            Split { worlds_per_chunk: 2, chunks: 5 }
        );
    }

    #[test]
    fn dispatches_beyond_the_per_dimension_limit_go_2d() {
        assert_eq!(dispatch_shape(0, 65_535), (0, 1));
        assert_eq!(dispatch_shape(65_535, 65_535), (65_535, 1));
        assert_eq!(dispatch_shape(65_536, 65_535), (65_535, 2));
        assert_eq!(dispatch_shape(7, 3), (3, 3));
    }

    #[test]
    fn a_batch_that_cannot_fit_is_refused_naming_the_limit_and_the_largest_batch() {
        let g = paper::grids();
        // The largest per-world record sets the limit (`Params`, since it holds the terms).
        let record = std::mem::size_of::<WorldState>().max(std::mem::size_of::<Params>()) as u64;
        let err = split(&g, 5000, &limits(1 << 20, 1 << 30), None).unwrap_err().to_string();
        let largest = (1u64 << 20) / record;
        assert!(
            err.contains("max_storage_buffer_binding_size")
                && err.contains(&format!("the largest batch that fits is {largest} worlds")),
            "{err}"
        );
        assert!(split(&g, largest as usize, &limits(1 << 20, 1 << 30), None).is_ok());
        let err = split(&g, 5000, &limits(1 << 30, 1 << 20), None).unwrap_err().to_string();
        assert!(err.contains("max_buffer_size"), "{err}");
        let err = split(&g, 1, &limits(100_000, 1 << 30), None).unwrap_err().to_string();
        assert!(err.contains("one world's weights take 108624 bytes") && err.contains("no batch fits"), "{err}");
    }

    #[test]
    fn both_forms_keep_bounds_checks_and_only_the_frozen_one_the_loop_countdown() {
        let checks = GpuVariant::ALL.map(|v| v.runtime_checks());
        assert!(checks.iter().all(|c| c.bounds_checks && c.int_div_checks));
        assert_eq!(checks.map(|c| c.force_loop_bounding), [true, false]);
        assert_eq!(GpuVariant::ALL.map(|v| v.arm_first()), [false, true]);
        assert_eq!(GpuVariant::default(), *GpuVariant::ALL.last().unwrap(), "the kernels as they are by default");
        assert_eq!(GpuVariant::ALL.map(|v| v.name()), ["old", "lean-lanes"]);
    }

    #[test]
    fn the_device_layout_moves_whole_networks_and_back() {
        let g = Grids { eye_grid: 2, arm_grid: 2, predictor_grid: 2 };
        let per = g.weights_per_world();
        let cpu: Vec<f32> = (0..2 * per).map(|i| i as f32).collect();
        for v in GpuVariant::ALL {
            let l = DeviceLayout::new(&g, v);
            let device = l.to_device(&cpu);
            assert_eq!(l.to_cpu(&device), cpu, "{v}: there and back");
            assert_eq!(l.is_the_cpus(), !v.arm_first(), "{v}");
            for w in 0..2 {
                let (d, c) = (&device[w * per..], &cpu[w * per..]);
                // Each network in one piece at its offset, the predictors after both.
                assert_eq!(d[l.eye()..l.eye() + g.eye_len()], c[..g.eye_len()], "{v}: eye");
                assert_eq!(d[l.arm()..l.arm() + g.arm_len()], c[g.arm_offset()..g.pred_offset(0)], "{v}: arm");
                assert_eq!(d[l.pred()..per], c[g.pred_offset(0)..per], "{v}: predictors");
            }
        }
        let paper = paper::grids();
        let aligned = DeviceLayout::new(&paper, GpuVariant::LeanLanes);
        assert_eq!((aligned.arm(), aligned.eye(), aligned.pred()), (0, 19_212, 19_803));
        // A world's block starts on 16 bytes (27,156 floats a world) and so does each arm row
        // (a unit is ARM_OUT = 4 floats): 3 sectors a row wherever it starts.
        assert_eq!((paper.weights_per_world() % 4, aligned.arm() % 4, ARM_OUT), (0, 0, 4));
        assert_eq!(DeviceLayout::new(&paper, GpuVariant::Old).arm() % 4, 3, "behind the eye's 591");
    }

    #[test]
    fn weight_traffic_per_step() {
        // Eye 2 × 25 units × 3 + 3, arm 625 × 4 + 4, predictors 3 × (2 × 25 + 1).
        assert_eq!(weight_bytes_per_step(), 3 * 4 * (153 + 2504 + 153));
        assert_eq!(weight_bytes_per_step(), 33_720);
    }
}
