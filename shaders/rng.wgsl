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

// A word mapped to [lo, hi): rng::uniform (in WGSL `uniform` names an address space), bit for
// bit by construction: `lo + (hi - lo) * unit(word)` in Rust rounds the product, then the sum.
// A driver may contract a float product and the add after it into one fused operation (naga
// marks nothing NoContraction), which changes the last bit in about 40% of words, and even an
// explicit `fma` may be two roundings; so the product is rounded here from integers alone
// (`times_unit`), and the one float operation left, the add, is correctly rounded in Vulkan.
fn uniform_in(word: u32, lo: f32, hi: f32) -> f32 {
    return lo + times_unit(hi - lo, word);
}

// d * unit(word), rounded to nearest even as one f32 product, for a d whose product is normal
// (the model's ranges; anything else takes the float product): the 48-bit product of d's
// 24-bit significand and the word's 24 bits, in two u32 halves, rounded to 24 bits.
fn times_unit(d: f32, word: u32) -> f32 {
    let m = word >> 8u;
    let bits = bitcast<u32>(d);
    let sign = bits & 0x80000000u;
    let e = (bits >> 23u) & 0xffu;
    if m == 0u || (bits & 0x7fffffffu) == 0u {
        return bitcast<f32>(sign);
    }
    if e == 0u || e == 0xffu {
        return d * unit(word);
    }
    let md = (bits & 0x7fffffu) | 0x800000u;
    // md * m = hi * 2^32 + lo, from 16-bit halves (each partial product fits a u32).
    let a0 = md & 0xffffu;
    let a1 = md >> 16u;
    let b0 = m & 0xffffu;
    let b1 = m >> 16u;
    let p00 = a0 * b0;
    let mid = a0 * b1 + a1 * b0;
    let lo = p00 + (mid << 16u);
    let hi = a1 * b1 + (mid >> 16u) + select(0u, 1u, lo < p00);
    // The leading bit (at 23 or above, as md >= 2^23), then s bits to round away.
    var top = 31u - countLeadingZeros(lo);
    if hi != 0u {
        top = 63u - countLeadingZeros(hi);
    }
    var s = top - 23u;
    var mant = lo;
    if s > 0u {
        mant = (lo >> s) | (hi << (32u - s));
        let rest = lo & ((1u << s) - 1u);
        let half = 1u << (s - 1u);
        if rest > half || (rest == half && (mant & 1u) == 1u) {
            mant += 1u;
            if mant == 0x1000000u {
                mant = 0x800000u;
                s += 1u;
            }
        }
    }
    // md * m * 2^(e - 150) * 2^-24 = mant * 2^(s + e - 174): biased exponent s + e - 24.
    let biased = i32(s + e) - 24;
    if biased <= 0 {
        return d * unit(word);
    }
    return bitcast<f32>(sign | (u32(biased) << 23u) | (mant & 0x7fffffu));
}
