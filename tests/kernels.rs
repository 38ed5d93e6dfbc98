//! Single shader functions against their Rust mirror, through tiny compute kernels: the
//! random numbers bit for bit (shaders/rng.wgsl vs src/model/rng.rs), and the float functions whose
//! last-bit differences the backend tolerance of docs/gpu.md is built on.

use cumulearn::backend::gpu::{self, GpuDevice, GpuKernel};
use cumulearn::config::Config;
use cumulearn::model::{agent, geometry, rbf, rng};

fn device(test: &str) -> Option<GpuDevice> {
    cumulearn::testing::adapter_or_skip(test).then(|| GpuDevice::new().expect("an adapter exists, so it opens"))
}

/// What a kernel reads: `array<T>` for plain inputs, or a struct with a header (`Hand`).
struct Input<'a> {
    bytes: Vec<u8>,
    n: usize,
    /// WGSL type of the binding, and expressions for the number of items and for item `i`.
    ty: &'a str,
    len: &'a str,
    item: &'a str,
}

fn plain<T: bytemuck::Pod>(items: &[T], ty: &'static str) -> Input<'static> {
    Input {
        bytes: bytemuck::cast_slice(items).to_vec(),
        n: items.len(),
        ty,
        len: "arrayLength(&input)",
        item: "input[i]",
    }
}

/// Runs `body` (WGSL statements reading `x`, the input's item `i`, and writing
/// `out[4i..4i+4]`) after `shader`, for every item.
fn kernel(d: &GpuDevice, shader: &str, input: &Input, body: &str) -> Vec<u32> {
    let src = format!(
        "{}\nstruct Hand {{ w: WorldParams, j: array<f32> }}\n@group(0) @binding(0) var<storage, read> input: {};\n@group(0) @binding(1) var<storage, read_write> out: array<u32>;\n\
         @compute @workgroup_size(64)\nfn kernel(@builtin(global_invocation_id) id: vec3<u32>) {{\n    let i = id.x;\n    if i >= {} {{ return; }}\n    let x = {};\n    {body}\n}}\n",
        shader,
        input.ty,
        input.len,
        input.item,
    );
    let out = cumulearn::testing::run_kernel(
        d,
        &src,
        "kernel",
        &input.bytes,
        input.n as u64 * 16,
        (input.n as u32).div_ceil(64),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    bytemuck::pod_collect_to_vec(&out)
}

/// The prelude and the random numbers alone.
fn rng_only() -> String {
    gpu::source(&Config::paper().grids, gpu::WORKGROUP_SIZE, &["rng"])
}

/// Keys of every kind: small counters, the extremes, and pseudo-random ones.
fn keys() -> Vec<[u32; 4]> {
    let mut k = Vec::new();
    for a in 0..8u32 {
        for b in 0..8u32 {
            k.push([a, b, a * b, (a + b) % 5]);
        }
    }
    for &x in &[0, 1, u32::MAX, u32::MAX - 1, 1 << 31, 0x8000_0001] {
        k.push([x, x, x, x]);
        k.push([x, 0, u32::MAX, 3]);
    }
    // Pseudo-random keys from the generator itself, one draw each.
    k.extend((0..4000).map(|i| rng::draw(12345, 0, i, 0)));
    k
}

#[test]
fn rng_draws_the_same_words_as_rust() {
    let Some(d) = device("rng_draws_the_same_words_as_rust") else { return };
    let keys = keys();
    let got = kernel(&d, &rng_only(), &plain(&keys, "array<vec4<u32>>"), "let v = draw(x.x, x.y, x.z, x.w); out[4u * i] = v.x; out[4u * i + 1u] = v.y; out[4u * i + 2u] = v.z; out[4u * i + 3u] = v.w;");
    for (i, k) in keys.iter().enumerate() {
        assert_eq!(&got[4 * i..4 * i + 4], &rng::draw(k[0], k[1], k[2], k[3]), "key {k:?}");
    }
}

#[test]
fn rng_uniform_floats_are_bit_identical() {
    let Some(d) = device("rng_uniform_floats_are_bit_identical") else { return };
    let keys = keys();
    // Ranges of the model's draws: table, joints, noise.
    let got = kernel(
        &d,
        &rng_only(),
        &plain(&keys, "array<vec4<u32>>"),
        "out[4u * i] = bitcast<u32>(unit(x.x)); out[4u * i + 1u] = bitcast<u32>(uniform_in(x.y, -3.5, 3.5)); \
         out[4u * i + 2u] = bitcast<u32>(uniform_in(x.z, 0.0, 180.0)); out[4u * i + 3u] = bitcast<u32>(uniform_in(x.w, -0.2, 0.2));",
    );
    for (i, k) in keys.iter().enumerate() {
        let want = [
            rng::unit(k[0]),
            rng::uniform(k[1], -3.5, 3.5),
            rng::uniform(k[2], 0.0, 180.0),
            rng::uniform(k[3], -0.2, 0.2),
        ];
        assert_eq!(&got[4 * i..4 * i + 4], &want.map(f32::to_bits), "key {k:?}");
    }
}

/// Distance in units in the last place between two finite f32 of the same sign (or zero).
fn ulps(a: f32, b: f32) -> u32 {
    if a == b {
        return 0;
    }
    (a.to_bits() as i64 - b.to_bits() as i64).unsigned_abs() as u32
}

/// Largest ulp distance per output column, and how many outputs differ at all.
fn compare(got: &[u32], want: &[[f32; 4]]) -> ([u32; 4], usize) {
    let mut worst = [0u32; 4];
    let mut differ = 0;
    for (i, w) in want.iter().enumerate() {
        for c in 0..4 {
            let u = ulps(f32::from_bits(got[4 * i + c]), w[c]);
            worst[c] = worst[c].max(u);
            differ += (u > 0) as usize;
        }
    }
    (worst, differ)
}

fn xs(lo: f32, hi: f32, n: usize) -> Vec<f32> {
    (0..n).map(|k| lo + (hi - lo) * k as f32 / (n - 1) as f32).collect()
}

#[test]
fn codes_and_activations_agree_to_a_few_ulps() {
    let Some(d) = device("codes_and_activations_agree_to_a_few_ulps") else { return };
    let all = gpu::shader_source(&Config::paper().grids, GpuKernel::Invocation, gpu::WORKGROUP_SIZE);
    // rbf::exp2 over the code's range, sigmoid over the read-outs' range.
    let x = xs(-60.0, 40.0, 20_001);
    let got = kernel(&d, &all, &plain(&x, "array<f32>"), "out[4u * i] = bitcast<u32>(rbf_exp2(x)); out[4u * i + 1u] = bitcast<u32>(sigmoid(x * 0.4 + 5.0)); out[4u * i + 2u] = 0u; out[4u * i + 3u] = 0u;");
    let want: Vec<[f32; 4]> = x.iter().map(|&x| [rbf::exp2(x), agent::sigmoid(x * 0.4 + 5.0), 0.0, 0.0]).collect();
    let (worst, differ) = compare(&got, &want);
    eprintln!(
        "rbf::exp2: worst {} ulp; sigmoid: worst {} ulp; {differ} of {} values differ",
        worst[0],
        worst[1],
        2 * x.len()
    );
    // rbf::exp2 is the same arithmetic on both sides; sigmoid uses each side's own exp.
    assert!(worst[0] <= 2 && worst[1] <= 32, "rbf::exp2 {} ulp, sigmoid {} ulp", worst[0], worst[1]);

    // Codes of a retina position on the 35-value predictor grid: same window, close factors.
    let x = xs(-8.0, 8.0, 4_001);
    let got = kernel(&d, &all, &plain(&x, "array<f32>"), "let c = dim(x, -7.0, 7.0, 35u); out[4u * i] = c.start; out[4u * i + 1u] = bitcast<u32>(c.f[0]); out[4u * i + 2u] = bitcast<u32>(c.f[2]); out[4u * i + 3u] = bitcast<u32>(c.f[4]);");
    let mut worst = 0;
    for (i, &x) in x.iter().enumerate() {
        let c = rbf::dim(x, -7.0, 7.0, 35);
        assert_eq!(got[4 * i], c.start, "window of {x}");
        for (k, j) in [(1, 0), (2, 2), (3, 4)] {
            worst = worst.max(ulps(f32::from_bits(got[4 * i + k]), c.f[j]));
        }
    }
    eprintln!("dim: worst factor {worst} ulp");
    assert!(worst <= 8, "dim factors {worst} ulp apart");

    // The hand for joint angles over their range: cos/sin are the GPU's own.
    let w = Config::paper().world;
    let j = xs(0.0, 180.0, 2_001);
    let mut bytes = bytemuck::bytes_of(&w).to_vec();
    bytes.extend_from_slice(bytemuck::cast_slice(&j));
    let input = Input { bytes, n: j.len(), ty: "Hand", len: "arrayLength(&input.j)", item: "input.j[i]" };
    let got = kernel(
        &d,
        &all,
        &input,
        "let w = input.w; \
         let h = hand_position(w, vec2<f32>(x, 180.0 - x)); let g = hand_position(w, vec2<f32>(x, 0.5 * x)); \
         out[4u * i] = bitcast<u32>(h.x); out[4u * i + 1u] = bitcast<u32>(h.y); out[4u * i + 2u] = bitcast<u32>(g.x); out[4u * i + 3u] = bitcast<u32>(g.y);",
    );
    let mut worst = 0f32;
    for (i, &a) in j.iter().enumerate() {
        let h = geometry::hand_position(&w, [a, 180.0 - a]);
        let g = geometry::hand_position(&w, [a, 0.5 * a]);
        for (k, want) in [h[0], h[1], g[0], g[1]].into_iter().enumerate() {
            worst = worst.max((f32::from_bits(got[4 * i + k]) - want).abs());
        }
    }
    eprintln!("hand_position: worst {worst:e} units");
    // A millionth of a unit: far below the 0.01-unit scale of the overlap tests' margins.
    assert!(worst < 1e-5, "hand position {worst} apart");
}
