//! Single shader functions against their Rust mirror, through tiny compute kernels: the
//! random numbers bit for bit (shaders/rng.wgsl vs src/model/rng.rs), and the float functions whose
//! last-bit differences the backend tolerance of docs/gpu.md is built on.

use cumulearn::backend::gpu::{self, GpuDevice, GpuKernel, GpuVariant};
use cumulearn::experiment::config::Config;
use cumulearn::model::transcendental::{self as tr, EXP_ULPS, SIN_COS_ABS};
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
/// `out[4i..4i+4]`) after `shader`, for every item, built as each variant of the step shader
/// is (`GpuVariant::runtime_checks`: with naga's loop countdown, as the frozen baseline, and
/// without): both must give the same bits.
fn kernel(d: &GpuDevice, shader: &dyn Fn(GpuVariant) -> String, input: &Input, body: &str) -> Vec<u32> {
    let mut outs = GpuVariant::ALL.map(|v| (v, kernel_as(d, v, &shader(v), input, body)));
    let (newest, out) = outs.last_mut().map(|(v, o)| (*v, std::mem::take(o))).expect("a variant");
    for (v, o) in &outs[..outs.len() - 1] {
        assert!(*o == out, "the {v} variant gives other bits than the {newest} variant");
    }
    out
}

fn kernel_as(d: &GpuDevice, variant: GpuVariant, shader: &str, input: &Input, body: &str) -> Vec<u32> {
    let src = format!(
        "{}\nstruct Hand {{ w: WorldParams, j: array<f32> }}\n@group(0) @binding(0) var<storage, read> input: {};\n@group(0) @binding(1) var<storage, read_write> out: array<u32>;\n\
         @compute @workgroup_size(64)\nfn kernel(@builtin(global_invocation_id) id: vec3<u32>) {{\n    let i = id.x;\n    if i >= {} {{ return; }}\n    let x = {};\n    {body}\n}}\n",
        shader,
        input.ty,
        input.len,
        input.item,
    );
    let out = cumulearn::commands::check::probes::run_kernel(
        d,
        variant,
        &src,
        "kernel",
        &input.bytes,
        input.n as u64 * 16,
        (input.n as u32).div_ceil(64),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    bytemuck::pod_collect_to_vec(&out)
}

/// The prelude and the random numbers alone (the same in every variant).
fn rng_only(_: GpuVariant) -> String {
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
    let got = kernel(&d, &rng_only, &plain(&keys, "array<vec4<u32>>"), "let v = draw(x.x, x.y, x.z, x.w); out[4u * i] = v.x; out[4u * i + 1u] = v.y; out[4u * i + 2u] = v.z; out[4u * i + 3u] = v.w;");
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
        &rng_only,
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

fn xs(lo: f32, hi: f32, n: usize) -> Vec<f32> {
    (0..n).map(|k| lo + (hi - lo) * k as f32 / (n - 1) as f32).collect()
}

/// Bounds from the precision Vulkan requires of a conformant device (the SPIR-V precision
/// table of the Vulkan specification), not from one device: `x / y` within 2.5 ulp, `+`, `-`
/// and `*` correctly rounded, and any `a * b + c` fused or not; with these the shaders' own
/// `exp` and `sin_cos` keep `model::transcendental`'s bounds (the built-ins, which the shaders
/// do not use, may be 3 + 2|x| ulp and 2^-11 off).
mod vulkan {
    use super::EXP_ULPS;

    /// ulp of relative error, with a factor 2 for the spread between the relative size of an
    /// ulp and the ulp count of a value.
    pub fn sigmoid_ulps(t: f32) -> u32 {
        // exp(-t): the shaders' polynomial, within EXP_ULPS of libm's, carried to 1 / (1 + e) at
        // most as it is; 1 + e: 1; the division: 2.5; the argument `0.4 x + 5` fused or not:
        // |t| more (d sigmoid / dt = s (1 - s)).
        (2.0 * (EXP_ULPS as f32 + 1.0 + 2.5 + t.abs() + 1.0)).ceil() as u32
    }

    /// Relative error of u = (x - lo) / h, h = (hi - lo) / top: two divisions of 2.5 ulp
    /// each and the roundings around them, 6 ulp of u.
    pub const DIM_U_ULPS: f32 = 6.0;

    /// Hand position error in units: each of the shaders' sin and cos within
    /// `transcendental::sin_cos_bound` of libm's at angles up to 2 pi, times the segment
    /// lengths; plus the products' and sums' roundings, fused or not (4 ulp of a coordinate
    /// below 16).
    pub fn hand_units(upper_arm: f32, forearm: f32) -> f32 {
        (upper_arm + forearm) * super::tr::sin_cos_bound(std::f32::consts::TAU) + 4.0 * 8.0 * f32::EPSILON
    }
}

#[test]
fn codes_and_activations_agree_within_the_precision_vulkan_requires() {
    let Some(d) = device("codes_and_activations_agree_within_the_precision_vulkan_requires") else { return };
    let all = |_| {
        gpu::shader_source(&Config::paper().grids, GpuKernel::Invocation, GpuVariant::default(), gpu::WORKGROUP_SIZE)
    };
    // rbf::exp2 over the code's range, sigmoid over the read-outs' range.
    let x = xs(-60.0, 40.0, 20_001);
    let got = kernel(&d, &all, &plain(&x, "array<f32>"), "out[4u * i] = bitcast<u32>(rbf_exp2(x)); out[4u * i + 1u] = bitcast<u32>(sigmoid(x * 0.4 + 5.0)); out[4u * i + 2u] = bitcast<u32>(exp_poly(x)); out[4u * i + 3u] = 0u;");
    let (mut worst, mut worst_vs_bound) = ([0u32; 2], [0f32; 2]);
    // The shaders' exp of the input itself (an argument computed on the device could be
    // contracted), against the true value, within its bound on any contraction
    // (`model::transcendental`); and whether the device computed its mirror's bits.
    let (mut worst_exp, mut exp_as_mirror) = (0f64, 0);
    for (i, &t) in x.iter().enumerate() {
        let got = f32::from_bits(got[4 * i + 2]);
        let want = (t as f64).exp();
        let ulp = f64::from(f32::EPSILON) * 2f64.powi(want.log2().floor() as i32);
        let e = (got as f64 - want).abs() / ulp;
        worst_exp = worst_exp.max(e);
        exp_as_mirror += (got == tr::exp(t)) as usize;
        assert!(e <= EXP_ULPS as f64 - 0.5, "exp_poly({t}) = {got}, {e:.2} ulp from e^t");
    }
    eprintln!("exp_poly: worst {worst_exp:.2} ulp; the mirror's bits on {exp_as_mirror} of {}", x.len());
    for (i, &x) in x.iter().enumerate() {
        let t = x * 0.4 + 5.0;
        // rbf::exp2 is the same arithmetic on both sides, a polynomial of degree 6 by Horner's
        // rule and a scaling by a power of 2: each of its six multiply-adds fused or not moves
        // it by at most an ulp.
        for (k, (want, bound)) in
            [(rbf::exp2(x), 8), (agent::sigmoid(t), vulkan::sigmoid_ulps(t))].into_iter().enumerate()
        {
            let u = ulps(f32::from_bits(got[4 * i + k]), want);
            worst[k] = worst[k].max(u);
            worst_vs_bound[k] = worst_vs_bound[k].max(u as f32 / bound as f32);
            assert!(u <= bound, "x = {x}: {} ulp over a bound of {bound} ({})", u, ["rbf::exp2", "sigmoid"][k]);
        }
    }
    eprintln!(
        "rbf::exp2: worst {} ulp ({:.2} of its bound); sigmoid: worst {} ulp ({:.2} of its bound)",
        worst[0], worst_vs_bound[0], worst[1], worst_vs_bound[1]
    );

    // Codes of a retina position on the 35-value predictor grid: the same window except where
    // u lies within the divisions' error of a window boundary, factors within what that error
    // of u moves them: f_i = 2^(-4 z_i^2), so d f_i / f_i = 8 ln 2 |z_i| du, plus a few ulp
    // for rbf::exp2 and the recurrence of the factors.
    let (lo, hi, n) = (-7.0f32, 7.0f32, 35u32);
    let x = xs(-8.0, 8.0, 4_001);
    let got = kernel(&d, &all, &plain(&x, "array<f32>"), "let c = dim(x, -7.0, 7.0, 35u); out[4u * i] = c.start; out[4u * i + 1u] = bitcast<u32>(c.f[0]); out[4u * i + 2u] = bitcast<u32>(c.f[2]); out[4u * i + 3u] = bitcast<u32>(c.f[4]);");
    let (mut worst, mut worst_vs_bound, mut at_boundary) = (0, 0f32, 0);
    let top = (n - 1) as f32;
    for (i, &x) in x.iter().enumerate() {
        let c = rbf::dim(x, lo, hi, n);
        let u = ((x - lo) / ((hi - lo) / top)).clamp(0.0, top);
        let du = vulkan::DIM_U_ULPS * u.abs() * f32::EPSILON;
        let boundary = u + 0.5 - 2.0;
        if (boundary - boundary.round()).abs() <= du && (1.0..(n - 5) as f32).contains(&boundary.round()) {
            at_boundary += 1;
            continue;
        }
        assert_eq!(got[4 * i], c.start, "window of {x}");
        for (k, j) in [(1, 0), (2, 2), (3, 4)] {
            let z = (u - (c.start + j as u32) as f32).abs();
            let bound = 8.0 + 2.0 * 8.0 * std::f32::consts::LN_2 * z * du / f32::EPSILON;
            let e = ulps(f32::from_bits(got[4 * i + k]), c.f[j]);
            worst = worst.max(e);
            worst_vs_bound = worst_vs_bound.max(e as f32 / bound);
            assert!(e as f32 <= bound, "x = {x}, factor {j}: {e} ulp over a bound of {bound}");
        }
    }
    eprintln!(
        "dim: worst factor {worst} ulp ({worst_vs_bound:.3} of its bound); {at_boundary} inputs at a window boundary"
    );
    assert!(at_boundary * 100 <= x.len(), "at most 1% of the inputs lie at a boundary");

    // The shaders' sin and cos over the arm's angles (0..2 pi) and beyond, against the true
    // values, within their bound on any contraction.
    let a = xs(-8.0, 8.0, 40_001);
    let got = kernel(&d, &all, &plain(&a, "array<f32>"), "let sc = sin_cos(x); out[4u * i] = bitcast<u32>(sc.x); out[4u * i + 1u] = bitcast<u32>(sc.y); out[4u * i + 2u] = 0u; out[4u * i + 3u] = 0u;");
    let (mut worst_sc, mut sc_as_mirror) = (0f64, 0);
    for (i, &x) in a.iter().enumerate() {
        let (s, c) = (f32::from_bits(got[4 * i]), f32::from_bits(got[4 * i + 1]));
        let (ws, wc) = (x as f64).sin_cos();
        let e = (s as f64 - ws).abs().max((c as f64 - wc).abs());
        worst_sc = worst_sc.max(e);
        sc_as_mirror += ([s, c] == tr::sin_cos(x)) as usize;
        assert!(e <= SIN_COS_ABS as f64, "sin_cos({x}) = ({s}, {c}), {e:e} from the true values");
    }
    eprintln!("sin_cos: worst {worst_sc:.3e} absolute; the mirror's bits on {sc_as_mirror} of {}", a.len());

    // The hand for joint angles over their range, with the shaders' sin and cos.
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
    let bound = vulkan::hand_units(w.upper_arm, w.forearm);
    eprintln!("hand_position: worst {worst:e} units, bound {bound:e}");
    assert!(worst <= bound, "hand position {worst} apart, over {bound}");
}

/// Does the driver contract `a * b + c` into a fused multiply-add? naga marks no SPIR-V
/// operation `NoContraction`, so a driver may. On inputs where the fused and the unfused
/// results differ, counts which one the device returns for `a * b + c` written as one
/// expression, and for WGSL's explicit `fma`; and, for `uniform_in`, on how many words the two
/// roundings differ at all (the bit-identity test above passes only where the driver does not
/// fuse it). Asserts only that every result is one of the two roundings: GLSL.std.450 lets even
/// an explicit `Fma` be computed as a product and a sum, so neither way is promised. Prints
/// the counts (docs/gpu.md, "Fused multiply-add", quotes them for llvmpipe).
#[test]
fn reports_whether_the_driver_fuses_multiply_add() {
    let Some(d) = device("reports_whether_the_driver_fuses_multiply_add") else { return };
    let mut triples: Vec<[f32; 4]> = Vec::new();
    let mut k = 0u32;
    while triples.len() < 4096 {
        let w = rng::draw(777, 0, k, 0);
        k += 1;
        let (a, b, c) = (rng::uniform(w[0], -4.0, 4.0), rng::uniform(w[1], -4.0, 4.0), rng::uniform(w[2], -4.0, 4.0));
        if a * b + c != a.mul_add(b, c) {
            triples.push([a, b, c, 0.0]);
        }
    }
    let got = kernel(
        &d,
        &rng_only,
        &plain(&triples, "array<vec4<f32>>"),
        "out[4u * i] = bitcast<u32>(x.x * x.y + x.z); out[4u * i + 1u] = bitcast<u32>(fma(x.x, x.y, x.z)); \
         out[4u * i + 2u] = bitcast<u32>(uniform_in(bitcast<u32>(x.x), -3.5, 3.5)); out[4u * i + 3u] = 0u;",
    );
    let (mut plain_fused, mut fma_fused, mut uniform_fused) = (0, 0, 0);
    for (i, t) in triples.iter().enumerate() {
        let (unfused, fused) = (t[0] * t[1] + t[2], t[0].mul_add(t[1], t[2]));
        for col in [0, 1] {
            let g = f32::from_bits(got[4 * i + col]);
            assert!(g == unfused || g == fused, "{t:?}: {g} is neither {unfused} nor {fused}");
        }
        plain_fused += (f32::from_bits(got[4 * i]) == fused) as usize;
        fma_fused += (f32::from_bits(got[4 * i + 1]) == fused) as usize;
        let w = t[0].to_bits();
        let u = rng::unit(w);
        let fused_u = (3.5f32 - -3.5).mul_add(u, -3.5);
        uniform_fused += (f32::from_bits(got[4 * i + 2]) == fused_u && fused_u != rng::uniform(w, -3.5, 3.5)) as usize;
    }
    let words = keys();
    let differ =
        words.iter().filter(|k| rng::uniform(k[1], -3.5, 3.5) != (7.0f32).mul_add(rng::unit(k[1]), -3.5)).count();
    eprintln!(
        "{}: `a * b + c` fused in {plain_fused} of {n}, `fma` in {fma_fused} of {n} (inputs where the roundings differ); \
         `uniform_in` fused in {uniform_fused} of {n}; its fused and unfused roundings differ in {differ} of {} words",
        d.describe(),
        words.len(),
        n = triples.len()
    );
}

/// `uniform_in` bit for bit over 2^18 words for each range the model draws from (the table,
/// the joints, the noises, the initial weights) and a few others: its product is rounded from
/// integers (`times_unit` in shaders/rng.wgsl), so this holds whether or not the driver fuses.
#[test]
fn uniform_in_is_exact_over_the_models_ranges() {
    let Some(d) = device("uniform_in_is_exact_over_the_models_ranges") else { return };
    let c = Config::paper();
    let (w, a) = (&c.world, &c.agent);
    let ranges: Vec<(f32, f32)> = vec![
        (w.table_x_min, w.table_x_max),
        (w.table_y_min, w.table_y_max),
        (w.joint_min, w.joint_max),
        (-a.eye_noise, a.eye_noise),
        (-a.arm_noise, a.arm_noise),
        (-a.grasp_noise, a.grasp_noise),
        (-0.05, 0.05),
        (0.0, 0.0),
        (-0.0, 0.0),
        (1.0, 1.0e-3),
        (-1.0e6, 3.0e7),
        (-3.5, 3.5),
    ];
    let n = 1usize << 18;
    let words: Vec<u32> = (0..n as u32)
        .map(|i| match i % 4 {
            0 => i << 8,
            1 => (i << 14) | (i >> 4),
            2 => u32::MAX - i,
            _ => rng::draw(99, 1, i, 2)[0],
        })
        .collect();
    for (lo, hi) in ranges {
        let body = format!(
            "out[4u * i] = bitcast<u32>(uniform_in(x, {lo:?}, {hi:?})); out[4u * i + 1u] = 0u; out[4u * i + 2u] = 0u; out[4u * i + 3u] = 0u;"
        );
        let got = kernel(&d, &rng_only, &plain(&words, "array<u32>"), &body);
        let bad = words.iter().enumerate().filter(|&(i, &w)| got[4 * i] != rng::uniform(w, lo, hi).to_bits()).count();
        let first = words.iter().enumerate().find(|&(i, &w)| got[4 * i] != rng::uniform(w, lo, hi).to_bits());
        assert_eq!(bad, 0, "[{lo}, {hi}): {bad} of {n} words differ, e.g. {first:?}");
    }
}

/// `times_unit` of shaders/rng.wgsl, line for line in Rust: integer operations only, so it
/// rounds as it does on any device.
fn times_unit(d: f32, word: u32) -> f32 {
    let m = word >> 8;
    let bits = d.to_bits();
    let sign = bits & 0x8000_0000;
    let e = (bits >> 23) & 0xff;
    if m == 0 || (bits & 0x7fff_ffff) == 0 {
        return f32::from_bits(sign);
    }
    if e == 0 || e == 0xff {
        return d * rng::unit(word);
    }
    let md = (bits & 0x7f_ffff) | 0x80_0000;
    let (a0, a1, b0, b1) = (md & 0xffff, md >> 16, m & 0xffff, m >> 16);
    let p00 = a0 * b0;
    let mid = a0 * b1 + a1 * b0;
    let lo = p00.wrapping_add(mid << 16);
    let hi = a1 * b1 + (mid >> 16) + (lo < p00) as u32;
    let top = if hi != 0 { 63 - hi.leading_zeros() } else { 31 - lo.leading_zeros() };
    let mut s = top - 23;
    let mut mant = lo;
    if s > 0 {
        mant = (lo >> s) | hi.checked_shl(32 - s).unwrap_or(0);
        let rest = lo & ((1 << s) - 1);
        let half = 1 << (s - 1);
        if rest > half || (rest == half && mant & 1 == 1) {
            mant += 1;
            if mant == 0x100_0000 {
                mant = 0x80_0000;
                s += 1;
            }
        }
    }
    let biased = (s + e) as i32 - 24;
    if biased <= 0 {
        return d * rng::unit(word);
    }
    f32::from_bits(sign | ((biased as u32) << 23) | (mant & 0x7f_ffff))
}

/// The integer rounding of `times_unit` equals the f32 product `d * unit(word)` for every one
/// of the 2^24 values a word gives and each range width the model draws from (no GPU needed).
#[test]
fn times_unit_rounds_as_the_float_product_for_every_word() {
    let c = Config::paper();
    let (w, a) = (&c.world, &c.agent);
    let widths = [
        w.table_x_max - w.table_x_min,
        w.table_y_max - w.table_y_min,
        w.joint_max - w.joint_min,
        2.0 * a.eye_noise,
        2.0 * a.arm_noise,
        2.0 * a.grasp_noise,
        0.1,
        -7.0,
        1.0,
        3.0e7,
        1.0e-30,
    ];
    for d in widths {
        let bad =
            (0..1u32 << 24).filter(|&m| times_unit(d, m << 8).to_bits() != (d * rng::unit(m << 8)).to_bits()).count();
        assert_eq!(bad, 0, "width {d}: {bad} words round otherwise");
    }
}
