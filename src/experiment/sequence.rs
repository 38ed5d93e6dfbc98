//! The unit coordinates a sampled sweep draws its points from (`method = "random"` and
//! `"sobol"`, crate::experiment::sweep): counter-based random bits and the Sobol sequence with
//! Joe and Kuo's direction numbers. Plain integer sequences, with no knowledge of the config.

/// SplitMix64 of (seed, point, axis): the random method's uniform bits, counter-based so a
/// point does not depend on how many are drawn.
pub fn mix(seed: u64, i: u64, j: u64) -> u64 {
    let mut z = seed ^ i.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ j.wrapping_mul(0xD1B5_4A32_D192_ED03);
    for _ in 0..2 {
        z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
    }
    z
}

/// How many axes the Sobol table covers.
pub const SOBOL_DIMS: usize = 12;

/// Joe and Kuo's direction numbers (new-joe-kuo-6.21201) for dimensions 2..=12: the degree
/// s of the primitive polynomial, its coefficients a, and the initial m_1..m_s. Dimension 1
/// is the van der Corput sequence.
const JOE_KUO: [(u32, u32, [u32; 5]); SOBOL_DIMS - 1] = [
    (1, 0, [1, 0, 0, 0, 0]),
    (2, 1, [1, 3, 0, 0, 0]),
    (3, 1, [1, 3, 1, 0, 0]),
    (3, 2, [1, 1, 1, 0, 0]),
    (4, 1, [1, 1, 3, 3, 0]),
    (4, 4, [1, 3, 5, 13, 0]),
    (5, 2, [1, 1, 5, 5, 17]),
    (5, 4, [1, 1, 5, 5, 5]),
    (5, 7, [1, 1, 7, 11, 19]),
    (5, 11, [1, 1, 5, 1, 1]),
    (5, 13, [1, 1, 1, 3, 11]),
];

/// The 32 direction numbers v_k (scaled by 2^32) of Sobol dimension `dim` (0-based).
fn directions(dim: usize) -> [u32; 32] {
    let mut v = [0u32; 32];
    if dim == 0 {
        for (k, x) in v.iter_mut().enumerate() {
            *x = 1 << (31 - k);
        }
        return v;
    }
    let (s, a, m) = JOE_KUO[dim - 1];
    let s = s as usize;
    for k in 0..s {
        v[k] = m[k] << (31 - k);
    }
    for k in s..32 {
        let mut x = v[k - s] ^ (v[k - s] >> s);
        for t in 1..s {
            if (a >> (s - 1 - t)) & 1 == 1 {
                x ^= v[k - t];
            }
        }
        v[k] = x;
    }
    v
}

/// Coordinate `dim` of the `i`-th Sobol point (from 0, which is the origin), scaled by 2^32:
/// the XOR of the direction numbers at the set bits of i's Gray code.
pub fn sobol(i: u32, dim: usize) -> u32 {
    let v = directions(dim);
    let gray = i ^ (i >> 1);
    (0..32).filter(|&k| (gray >> k) & 1 == 1).fold(0, |x, k| x ^ v[k])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sobol_first_points_are_the_known_ones() {
        // The unshifted sequence's first 8 points in 3 dimensions (as Joe and Kuo, and
        // scipy.stats.qmc.Sobol(scramble=False), give them).
        let want = [
            [0.0, 0.0, 0.0],
            [0.5, 0.5, 0.5],
            [0.75, 0.25, 0.25],
            [0.25, 0.75, 0.75],
            [0.375, 0.375, 0.625],
            [0.875, 0.875, 0.125],
            [0.625, 0.125, 0.875],
            [0.125, 0.625, 0.375],
        ];
        for (i, w) in want.iter().enumerate() {
            let got: Vec<f64> = (0..3).map(|d| sobol(i as u32, d) as f64 / 4294967296.0).collect();
            assert_eq!(got, w.to_vec(), "point {i}");
        }
    }

    #[test]
    fn sobol_first_2_to_the_k_points_stratify_every_axis() {
        // A (0, m, 1)-net per coordinate: 64 points fall one into each of 64 equal bins.
        for d in 0..SOBOL_DIMS {
            let mut bins = [0u32; 64];
            for i in 0..64 {
                bins[(sobol(i, d) >> 26) as usize] += 1;
            }
            assert!(bins.iter().all(|&b| b == 1), "dimension {d}: {bins:?}");
        }
    }
}
