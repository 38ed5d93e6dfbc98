// rng.wgsl: counter-based random numbers keyed by (seed, trial, step, stream), mirroring
// src/model/rng.rs bit for bit: pcg4d (Jarzynski & Olano 2020) applied twice. WGSL's u32
// arithmetic wraps, as Rust's wrapping_* calls do.

// One round of pcg4d.
fn pcg4d(key: vec4<u32>) -> vec4<u32> {
    var v = key * PCG_MUL + PCG_INC;
    v.x += v.y * v.w;
    v.y += v.z * v.x;
    v.z += v.x * v.y;
    v.w += v.y * v.z;
    v ^= v >> vec4<u32>(16u);
    v.x += v.y * v.w;
    v.y += v.z * v.x;
    v.z += v.x * v.y;
    v.w += v.y * v.z;
    return v;
}

// Four independent 32-bit words for one key.
fn draw(seed: u32, trial: u32, step: u32, stream: u32) -> vec4<u32> {
    return pcg4d(pcg4d(vec4<u32>(seed, trial, step, stream)));
}

// A word mapped to [0, 1) with 24 bits: exact in f32 on both sides.
fn unit(word: u32) -> f32 {
    return f32(word >> 8u) * (1.0 / 16777216.0);
}

// A word mapped to [lo, hi): rng::uniform (in WGSL `uniform` names an address space).
fn uniform_in(word: u32, lo: f32, hi: f32) -> f32 {
    return lo + (hi - lo) * unit(word);
}
