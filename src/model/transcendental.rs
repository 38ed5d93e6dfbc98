//! The sine, cosine and exponential the shaders compute (`shaders/transcendental.wgsl`,
//! mirrored here operation for operation) instead of WGSL's built-ins. Vulkan allows the
//! built-in `sin` and `cos` an absolute error of 2^-11 and `exp` 3 + 2|x| ulp: enough to move
//! a hand position or a sigmoid output past `cumulearn check`'s tolerances within a few
//! thousand steps on a conformant device. These polynomials use only multiplies, adds,
//! `round`, integer operations and a bit cast, whose precision Vulkan fixes, so their error
//! bound holds on every conformant device, whichever of their multiply-adds the driver
//! contracts: `tests` below evaluate every contraction pattern against f64. (Where the
//! argument is itself a product, a driver may also fuse it into the reduction: `sin_cos_bound`.)
//! The constants are Cephes' single-precision `sinf`/`cosf`/`expf` (S. L. Moshier), with
//! Cody–Waite range reduction by leading parts short enough that `k * C` is exact, so that
//! those steps give the same bits fused or not.
//!
//! The CPU keeps glibc's functions' bits (`model::libm`, the same bits inlined: every committed
//! result is unchanged); `backend::gpu_like` moves those values within `sin_cos_bound` and `EXP_ULPS` inside the
//! step to show that the tolerances hold for a device that computes these.

// The coefficients are written as Cephes publishes them; each rounds to the f32 it names.
#![allow(clippy::excessive_precision)]

/// 2/pi, rounded to single precision.
pub const FRAC_2_PI: f32 = std::f32::consts::FRAC_2_PI;
/// pi/2 in three parts: the first two have 8 and 11 significant bits, so `k * part` is exact
/// for |k| < 2^13; their sum is pi/2 to about 2^-48.
pub const PIO2: [f32; 3] = [1.570_312_5, 4.837_512_969_970_703_125e-4, 7.549_789_954_891_882e-8];
/// sin r = r + r z (S0 z^2 + S1 z + S2), z = r^2, |r| <= pi/4.
pub const SIN_POLY: [f32; 3] = [-1.951_529_589_1e-4, 8.332_160_873_6e-3, -1.666_665_461_1e-1];
/// cos r = 1 - z/2 + z^2 (C0 z^2 + C1 z + C2).
pub const COS_POLY: [f32; 3] = [2.443_315_711_809_948e-5, -1.388_731_625_493_765e-3, 4.166_664_568_298_827e-2];
/// log2(e), rounded to single precision.
pub const LOG2E: f32 = std::f32::consts::LOG2_E;
/// ln 2 in two parts, the first of 9 significant bits (`k * part` exact for |k| < 2^15).
pub const LN2: [f32; 2] = [0.693_359_375, -2.121_944_4e-4];
/// e^r = 1 + r + r^2 (E0 r^5 + .. + E5), |r| <= ln2/2 (about).
pub const EXP_POLY: [f32; 6] = [
    1.987_569_15e-4,
    1.398_199_950_7e-3,
    8.333_451_907_3e-3,
    4.166_579_589_4e-2,
    1.666_666_545_9e-1,
    5.000_000_120_1e-1,
];
/// `exp`'s argument is clamped to [-EXP_CLAMP, EXP_CLAMP], so that the result and its scale
/// 2^k stay normal: beyond, e^x is within 5e-38 of zero or past every sigmoid's saturation.
pub const EXP_CLAMP: f32 = 86.0;

/// Bounds these functions keep on every contraction pattern (the tests measure them; these
/// are the measured worst rounded up): `sin_cos`, absolute, of the sine and cosine of its
/// argument, over the arm's angles and beyond; `exp`, in ulp of the result, over the clamped
/// range.
pub const SIN_COS_ABS: f32 = 1.0e-7;
pub const EXP_ULPS: u32 = 2;

/// How far the shaders' `[sin x, cos x]` may lie from libm's, where `x` is a product (the
/// hand's `angle * DEG`): `SIN_COS_ABS`; plus half an ulp of `x`, since a driver may fuse that
/// product into the reduction's first multiply-add and so take the sine of the unrounded
/// argument; plus libm's own half ulp of the result.
pub fn sin_cos_bound(x: f32) -> f32 {
    let half_ulp =
        |v: f32| if v == 0.0 { 0.0 } else { f32::from_bits(v.abs().to_bits() & 0x7f80_0000) * f32::EPSILON / 2.0 };
    SIN_COS_ABS + half_ulp(x) + f32::EPSILON / 4.0
}

/// The plain evaluation: `a * b + c` rounded twice, as Rust computes it.
#[inline(always)]
fn plain(_site: u32, a: f32, b: f32, c: f32) -> f32 {
    a * b + c
}

/// `[sin x, cos x]` as the shaders compute them (the plain evaluation).
pub fn sin_cos(x: f32) -> [f32; 2] {
    sin_cos_by(x, plain)
}

/// `e^x` as the shaders compute it (the plain evaluation).
pub fn exp(x: f32) -> f32 {
    exp_by(x, plain)
}

/// `sin_cos` with each `a * b + c` of the shader (numbered by `site`) evaluated by `madd`: the
/// tests pass every mix of fused and unfused.
pub fn sin_cos_by(x: f32, madd: impl Fn(u32, f32, f32, f32) -> f32) -> [f32; 2] {
    let k = (x * FRAC_2_PI).round_ties_even();
    let r0 = madd(0, -k, PIO2[0], x);
    sin_cos_from(k, r0, madd)
}

/// `sin_cos_by` after the quadrant `k` and the first step of the reduction, `x - k PIO2[0]`.
fn sin_cos_from(k: f32, r0: f32, madd: impl Fn(u32, f32, f32, f32) -> f32) -> [f32; 2] {
    let [_, p2, p3] = PIO2;
    let r = madd(2, -k, p3, madd(1, -k, p2, r0));
    let z = r * r;
    let [s0, s1, s2] = SIN_POLY;
    let [c0, c1, c2] = COS_POLY;
    let s = madd(5, madd(4, madd(3, s0, z, s1), z, s2), r * z, r);
    let c = madd(8, madd(7, madd(6, c0, z, c1), z, c2), z * z, madd(9, -0.5, z, 1.0));
    match (k as i32) & 3 {
        0 => [s, c],
        1 => [c, -s],
        2 => [-s, -c],
        _ => [-c, s],
    }
}

/// `exp` with each `a * b + c` evaluated by `madd` (see `sin_cos_by`).
pub fn exp_by(x: f32, madd: impl Fn(u32, f32, f32, f32) -> f32) -> f32 {
    let t = x.clamp(-EXP_CLAMP, EXP_CLAMP);
    let k = (t * LOG2E).round_ties_even();
    let r = madd(1, -k, LN2[1], madd(0, -k, LN2[0], t));
    let [e0, e1, e2, e3, e4, e5] = EXP_POLY;
    let p = madd(6, madd(5, madd(4, madd(3, madd(2, e0, r, e1), r, e2), r, e3), r, e4), r, e5);
    let y = madd(7, p, r * r, r + 1.0);
    y * f32::from_bits(((k as i32 + 127) as u32) << 23)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `madd` fused at the sites whose bit is set in `pattern`.
    fn pattern(pattern: u32) -> impl Fn(u32, f32, f32, f32) -> f32 {
        move |site, a, b, c| if pattern >> site & 1 == 1 { a.mul_add(b, c) } else { a * b + c }
    }

    fn ulps(got: f32, want: f64) -> f64 {
        let ulp = f64::from(f32::EPSILON) * 2f64.powi((want.abs().log2().floor()) as i32);
        (got as f64 - want).abs() / ulp
    }

    #[test]
    fn sin_cos_is_within_its_bound_on_every_contraction_pattern() {
        let mut worst = 0.0f64;
        for pat in 0..1u32 << 10 {
            let madd = pattern(pat);
            // The arm's angles are 0..360 degrees; beyond, to show the reduction holds.
            for i in 0..=4_000 {
                let x = -8.0 + 16.0 * i as f32 / 4_000.0 + 1e-3 * (pat % 7) as f32;
                let [s, c] = sin_cos_by(x, &madd);
                let (ws, wc) = (x as f64).sin_cos();
                worst = worst.max((s as f64 - ws).abs()).max((c as f64 - wc).abs());
            }
        }
        // Densely over one period on the plain and the fully fused evaluations.
        for madd in [pattern(0), pattern(u32::MAX)] {
            for i in 0..=2_000_000 {
                let x = -4.0 + 8.0 * i as f32 / 2_000_000.0;
                let [s, c] = sin_cos_by(x, &madd);
                let (ws, wc) = (x as f64).sin_cos();
                worst = worst.max((s as f64 - ws).abs()).max((c as f64 - wc).abs());
            }
        }
        // The hand's argument is a product, `angle * DEG`, which a driver may fuse into the
        // first step of the reduction (the sine of the unrounded product): within
        // `sin_cos_bound` of libm's at the rounded argument.
        let mut worst_vs_bound = 0.0f32;
        for madd in [pattern(0), pattern(u32::MAX)] {
            for i in 0..=360_000 {
                let deg = i as f32 / 1_000.0;
                let x = deg * crate::model::geometry::DEG;
                let k = (x * FRAC_2_PI).round_ties_even();
                let [s, c] = sin_cos_from(k, deg.mul_add(crate::model::geometry::DEG, -k * PIO2[0]), &madd);
                let e = (s - x.sin()).abs().max((c - x.cos()).abs());
                worst_vs_bound = worst_vs_bound.max(e / sin_cos_bound(x));
            }
        }
        eprintln!(
            "sin_cos: worst absolute error {worst:.3e}; of a fused product argument {worst_vs_bound:.3} of its bound"
        );
        assert!(worst_vs_bound <= 1.0, "{worst_vs_bound}");
        assert!(worst <= SIN_COS_ABS as f64, "worst {worst:.3e} over the bound {SIN_COS_ABS:e}");
        assert!(worst > SIN_COS_ABS as f64 / 4.0, "the bound is not loose: {worst:.3e}");
        assert_eq!(sin_cos(0.0), [0.0, 1.0]);
    }

    #[test]
    fn exp_is_within_its_bound_on_every_contraction_pattern() {
        let mut worst = 0.0f64;
        for pat in 0..1u32 << 8 {
            let madd = pattern(pat);
            for i in 0..=20_000 {
                let x = -EXP_CLAMP + 2.0 * EXP_CLAMP * i as f32 / 20_000.0 + 1e-3 * (pat % 5) as f32;
                let x = x.min(EXP_CLAMP);
                worst = worst.max(ulps(exp_by(x, &madd), (x as f64).exp()));
            }
        }
        for madd in [pattern(0), pattern(u32::MAX)] {
            for i in 0..=2_000_000 {
                let x = -20.0 + 40.0 * i as f32 / 2_000_000.0;
                worst = worst.max(ulps(exp_by(x, &madd), (x as f64).exp()));
            }
        }
        eprintln!("exp: worst error {worst:.3} ulp");
        assert!(worst <= EXP_ULPS as f64 - 0.5, "worst {worst:.3} ulp; the bound (with libm's half ulp) is {EXP_ULPS}");
        assert!(worst > 0.5, "the bound is not loose: {worst:.3}");
        assert_eq!(exp(0.0), 1.0);
        assert_eq!(exp(-200.0), exp(-EXP_CLAMP), "clamped, so never subnormal");
        assert!(exp(-EXP_CLAMP).is_normal() && exp(EXP_CLAMP).is_finite());
    }
}
