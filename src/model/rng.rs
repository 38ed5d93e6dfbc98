//! Counter-based random numbers keyed by (seed, trial, step, stream); mirrored bit for bit by
//! `shaders/rng.wgsl`, so the CPU reference and the GPU draw the same numbers for a world.
//!
//! The generator is the `pcg4d` hash of Jarzynski & Olano (2020), applied twice: only 32-bit
//! wrapping multiplies, adds, xors and shifts, which WGSL has exactly.

/// Stream ids: each kind of draw has its own, so adding a draw never shifts another.
pub const STREAM_ACTION: u32 = 0;
pub const STREAM_GRASP: u32 = 1;
pub const STREAM_RESET: u32 = 2;
pub const STREAM_RESET_ARM: u32 = 3;
pub const STREAM_INIT: u32 = 4;
/// Whether the distractor is seen at a step (`world.distractor_flicker`).
pub const STREAM_FLICKER: u32 = 5;

/// The linear congruential step that opens each pcg4d round (injected into the WGSL).
pub const PCG_MUL: u32 = 1664525;
pub const PCG_INC: u32 = 1013904223;

/// One round of pcg4d.
pub fn pcg4d(mut v: [u32; 4]) -> [u32; 4] {
    for x in v.iter_mut() {
        *x = x.wrapping_mul(PCG_MUL).wrapping_add(PCG_INC);
    }
    v[0] = v[0].wrapping_add(v[1].wrapping_mul(v[3]));
    v[1] = v[1].wrapping_add(v[2].wrapping_mul(v[0]));
    v[2] = v[2].wrapping_add(v[0].wrapping_mul(v[1]));
    v[3] = v[3].wrapping_add(v[1].wrapping_mul(v[2]));
    for x in v.iter_mut() {
        *x ^= *x >> 16;
    }
    v[0] = v[0].wrapping_add(v[1].wrapping_mul(v[3]));
    v[1] = v[1].wrapping_add(v[2].wrapping_mul(v[0]));
    v[2] = v[2].wrapping_add(v[0].wrapping_mul(v[1]));
    v[3] = v[3].wrapping_add(v[1].wrapping_mul(v[2]));
    v
}

/// Four independent 32-bit words for one key.
#[inline(always)]
pub fn draw(seed: u32, trial: u32, step: u32, stream: u32) -> [u32; 4] {
    pcg4d(pcg4d([seed, trial, step, stream]))
}

/// A word mapped to [0, 1) with 24 bits: exact in f32 on both sides.
pub fn unit(word: u32) -> f32 {
    (word >> 8) as f32 * (1.0 / 16_777_216.0)
}

/// A word mapped to [lo, hi).
#[inline(always)]
pub fn uniform(word: u32, lo: f32, hi: f32) -> f32 {
    lo + (hi - lo) * unit(word)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unit_is_in_range_and_uses_24_bits() {
        assert_eq!(unit(0), 0.0);
        assert_eq!(unit(u32::MAX), 16_777_215.0 / 16_777_216.0);
        assert!(unit(u32::MAX) < 1.0);
    }

    #[test]
    fn keys_decorrelate() {
        // Neighbouring keys must give unrelated words: count equal bits over many pairs.
        let mut same = 0u64;
        let n = 4000;
        for i in 0..n {
            let a = draw(1, i, 0, 0)[0];
            let b = draw(1, i + 1, 0, 0)[0];
            same += (!(a ^ b)).count_ones() as u64;
        }
        let frac = same as f64 / (32.0 * n as f64);
        assert!((frac - 0.5).abs() < 0.01, "bit agreement {frac}");
    }

    #[test]
    fn uniform_mean_and_variance() {
        let n = 100_000;
        let xs: Vec<f64> = (0..n).map(|i| unit(draw(7, 3, i, STREAM_ACTION)[(i % 4) as usize]) as f64).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        assert!((mean - 0.5).abs() < 0.005, "mean {mean}");
        assert!((var - 1.0 / 12.0).abs() < 0.002, "var {var}");
    }
}
