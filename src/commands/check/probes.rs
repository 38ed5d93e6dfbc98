//! `cumulearn check --probes`: the device's arithmetic, measured and printed for a first run's
//! log where there is no cargo to run `tests/kernels.rs`: whether the driver contracts
//! `a * b + c` (and what it makes of an explicit `fma`), the error of its division against the
//! correctly rounded quotient, and the shaders' own `exp_poly` and `sin_cos`
//! (`shaders/transcendental.wgsl`) against their Rust mirrors (`model::transcendental`). It
//! reports and judges nothing: `tests/kernels.rs` holds the bounds; docs/gpu.md says why they
//! matter. A module of its own, under `check`: a command of its own (`check --probes`).

use crate::backend::gpu::{self, compute_pipeline, GpuDevice, GpuVariant};
use crate::experiment::config::Config;
use crate::model::{rng, transcendental as tr};
use crate::Result;
use wgpu::util::DeviceExt;

/// Inputs per probe.
const N: usize = 4096;

/// Distance in units in the last place between two finite floats of the same sign region.
fn ulps(a: f32, b: f32) -> u32 {
    let key = |x: f32| {
        let i = x.to_bits() as i32;
        if i < 0 {
            i32::MIN - i
        } else {
            i
        }
    };
    key(a).abs_diff(key(b))
}

/// `N` inputs (a, b, c, x), a, b and c in [-4, 4) where `a * b + c` fused and unfused round
/// differently, x in [-8, 8); one kernel computes every probe of each.
fn inputs() -> Vec<[f32; 4]> {
    let mut v = Vec::with_capacity(N);
    let mut k = 0u32;
    while v.len() < N {
        let w = rng::draw(777, 0, k, 0);
        k += 1;
        let [a, b, c, x] = [0, 1, 2, 3].map(|j| rng::uniform(w[j], -4.0, 4.0));
        if a * b + c != a.mul_add(b, c) {
            v.push([a, b, c, 2.0 * x]);
        }
    }
    v
}

/// What the probes measured, over `N` inputs each.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Probes {
    /// Results of `a * b + c` and of `fma(a, b, c)` that came back fused, and those that were
    /// neither rounding.
    pub plain_fused: usize,
    pub fma_fused: usize,
    pub neither: usize,
    /// Quotients that were the correctly rounded one, and the worst distance from it in ulp.
    pub div_exact: usize,
    pub div_worst_ulps: u32,
    /// `exp_poly` and `sin_cos` results with their mirror's bits, and the worst distance.
    pub exp_mirror: usize,
    pub exp_worst_ulps: u32,
    pub sin_cos_mirror: usize,
    /// In units of 1e-9, absolute.
    pub sin_cos_worst_nano: u32,
}

/// Runs the probes on an opened device.
pub fn measure(d: &GpuDevice) -> Result<Probes> {
    let shader = gpu::source(&Config::paper().grids, gpu::WORKGROUP_SIZE, &["rng", "transcendental"]);
    // A lone product (x * 10.0) is rounded alone on every device: exp_poly's argument is the
    // same bits on the host.
    let src = format!(
        "{shader}\n@group(0) @binding(0) var<storage, read> input: array<vec4<f32>>;\n\
         @group(0) @binding(1) var<storage, read_write> out: array<u32>;\n\
         @compute @workgroup_size(64)\nfn probes(@builtin(global_invocation_id) id: vec3<u32>) {{\n\
             let i = id.x;\n    if i >= arrayLength(&input) {{ return; }}\n    let x = input[i];\n\
             let sc = sin_cos(x.w);\n\
             out[8u * i] = bitcast<u32>(x.x * x.y + x.z);\n    out[8u * i + 1u] = bitcast<u32>(fma(x.x, x.y, x.z));\n\
             out[8u * i + 2u] = bitcast<u32>(x.x / x.y);\n    out[8u * i + 3u] = bitcast<u32>(exp_poly(x.w * 10.0));\n\
             out[8u * i + 4u] = bitcast<u32>(sc.x);\n    out[8u * i + 5u] = bitcast<u32>(sc.y);\n}}\n"
    );
    let input = inputs();
    let out = run_kernel(
        d,
        GpuVariant::default(),
        &src,
        "probes",
        bytemuck::cast_slice(&input),
        (N * 32) as u64,
        N.div_ceil(64) as u32,
    )?;
    let got: Vec<[f32; 8]> =
        bytemuck::pod_collect_to_vec::<u8, [u32; 8]>(&out).iter().map(|w| w.map(f32::from_bits)).collect();
    let mut p = Probes {
        plain_fused: 0,
        fma_fused: 0,
        neither: 0,
        div_exact: 0,
        div_worst_ulps: 0,
        exp_mirror: 0,
        exp_worst_ulps: 0,
        sin_cos_mirror: 0,
        sin_cos_worst_nano: 0,
    };
    for (x, g) in input.iter().zip(&got) {
        let (unfused, fused) = (x[0] * x[1] + x[2], x[0].mul_add(x[1], x[2]));
        p.plain_fused += (g[0] == fused) as usize;
        p.fma_fused += (g[1] == fused) as usize;
        p.neither += (g[0] != fused && g[0] != unfused || g[1] != fused && g[1] != unfused) as usize;
        let q = x[0] / x[1];
        p.div_exact += (g[2] == q) as usize;
        p.div_worst_ulps = p.div_worst_ulps.max(ulps(g[2], q));
        let e = tr::exp(x[3] * 10.0);
        p.exp_mirror += (g[3] == e) as usize;
        p.exp_worst_ulps = p.exp_worst_ulps.max(ulps(g[3], e));
        let sc = tr::sin_cos(x[3]);
        p.sin_cos_mirror += (g[4] == sc[0] && g[5] == sc[1]) as usize;
        let d = (g[4] - sc[0]).abs().max((g[5] - sc[1]).abs());
        p.sin_cos_worst_nano = p.sin_cos_worst_nano.max(if d.is_nan() { u32::MAX } else { (d * 1e9).ceil() as u32 });
    }
    Ok(p)
}

impl Probes {
    /// One line per probe.
    pub fn lines(&self) -> [String; 4] {
        [
            format!("a * b + c: fused in {} of {N} (inputs where the two roundings differ); fma(a, b, c): fused in {} of {N}; neither rounding in {}", self.plain_fused, self.fma_fused, self.neither),
            format!("a / b: the correctly rounded quotient in {} of {N}, worst {} ulp from it (Vulkan allows 2.5)", self.div_exact, self.div_worst_ulps),
            format!("exp_poly(x), x in [-80, 80): its mirror's bits in {} of {N}, worst {} ulp from the mirror", self.exp_mirror, self.exp_worst_ulps),
            format!("sin_cos(x), x in [-8, 8): its mirror's bits in {} of {N}, worst {:.1e} from the mirror (its bound against the true values {:.0e})", self.sin_cos_mirror, self.sin_cos_worst_nano as f64 * 1e-9, tr::SIN_COS_ABS),
        ]
    }
}

/// `check --probes`: runs the probes on the adapter wgpu picks and prints one line each.
pub fn run() -> Result<()> {
    let d = GpuDevice::new()?;
    println!("arithmetic probes on {}:", d.describe());
    for l in measure(&d)?.lines() {
        println!("  {l}");
    }
    Ok(())
}

/// Runs `entry` of a small compute shader, built as `variant` builds the step shader, over
/// `workgroups` workgroups with `input` at binding 0 (read-only storage) and an output of
/// `output_bytes` at binding 1; returns the output. For the probes here and the tests of single
/// shader functions against their Rust mirror (`tests/kernels.rs`).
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ulps_count_floats_between() {
        assert_eq!(ulps(1.0, 1.0), 0);
        assert_eq!(ulps(1.0, f32::from_bits(1.0f32.to_bits() + 3)), 3);
        assert_eq!(ulps(-0.0, 0.0), 0);
        assert_eq!(ulps(f32::from_bits(1), -f32::from_bits(1)), 2);
    }

    #[test]
    fn the_inputs_are_where_fusing_matters() {
        let v = inputs();
        assert_eq!(v.len(), N);
        assert!(v.iter().all(|x| x[0] * x[1] + x[2] != x[0].mul_add(x[1], x[2]) && x[3].abs() <= 8.0));
    }

    /// On any conformant device every result is one of the two roundings and a quotient is
    /// within 2.5 ulp; llvmpipe (CI) neither contracts nor fuses, divides correctly rounded and
    /// gives the mirrors' bits (docs/gpu.md).
    #[test]
    fn the_probes_measure_the_adapter() {
        if !crate::testing::adapter_or_skip("the_probes_measure_the_adapter") {
            return;
        }
        let d = GpuDevice::new().unwrap();
        let p = measure(&d).unwrap();
        eprintln!("{}", p.lines().join("\n"));
        assert!(p.neither == 0 && p.div_worst_ulps <= 3, "{p:?}");
        if d.info.device_type == wgpu::DeviceType::Cpu {
            let llvmpipe = (0, 0, N, 0, N, 0, N, 0);
            let got = (
                p.plain_fused,
                p.fma_fused,
                p.div_exact,
                p.div_worst_ulps,
                p.exp_mirror,
                p.exp_worst_ulps,
                p.sin_cos_mirror,
                p.sin_cos_worst_nano,
            );
            assert_eq!(got, llvmpipe, "{p:?}");
        }
    }
}
