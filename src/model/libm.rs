//! The exponential and the sine and cosine of the CPU step (the sigmoids of `agent`, the hand
//! of `geometry`), in Rust, bit for bit those of glibc 2.28 and later (`expf`, `sincosf`: Szabolcs
//! Nagy's double-precision evaluations, glibc's `sysdeps/ieee754/flt-32/e_expf.c`,
//! `e_exp2f_data.c`, `s_sincosf.c`, `s_sincosf_data.c`, `sincosf_poly.h`), so that the step can
//! inline them and its bits no longer depend on the host's libm.
//!
//! glibc compiles each twice on x86-64 and picks one when the library loads
//! (`sysdeps/x86_64/fpu/multiarch/ifunc-fma.h`): with FMA where the CPU has FMA and AVX2,
//! plain SSE2 elsewhere. Its compiler contracts the FMA copy's multiply-adds, and a fused
//! multiply-add rounds once, so the two copies differ in the last bit at some inputs (docs/cpu.md,
//! "The step's exponential and sine"). `*_by::<true>` is the FMA copy, operation for
//! operation as the compiler emitted it in glibc 2.36 (`objdump -d` of `libm.so.6`: which
//! products it fused, including the exponential's range reduction, which the C writes as two
//! roundings); `*_by::<false>` is the SSE2 copy. The step always takes the FMA copy's bits:
//! those every committed result was made with, now on every CPU. `tests` compare both with the
//! running glibc's copy over a dense sample, and `exhaustive` over all 2^32 floats.
//!
//! Each operation is one instruction of the same kind as glibc's (`as f64` is `cvtss2sd`, `as
//! f32` is `cvtsd2ss`), so they obey the thread's MXCSR the same way, subnormals flushed
//! (`model::fpu`) or not.

/// `expf`'s table: the bits of 2^(i/32), less `i << 47` (`__exp2f_data.tab`).
const EXP2_TAB: [u64; 32] = [
    0x3ff0000000000000,
    0x3fefd9b0d3158574,
    0x3fefb5586cf9890f,
    0x3fef9301d0125b51,
    0x3fef72b83c7d517b,
    0x3fef54873168b9aa,
    0x3fef387a6e756238,
    0x3fef1e9df51fdee1,
    0x3fef06fe0a31b715,
    0x3feef1a7373aa9cb,
    0x3feedea64c123422,
    0x3feece086061892d,
    0x3feebfdad5362a27,
    0x3feeb42b569d4f82,
    0x3feeab07dd485429,
    0x3feea47eb03a5585,
    0x3feea09e667f3bcd,
    0x3fee9f75e8ec5f74,
    0x3feea11473eb0187,
    0x3feea589994cce13,
    0x3feeace5422aa0db,
    0x3feeb737b0cdc5e5,
    0x3feec49182a3f090,
    0x3feed503b23e255d,
    0x3feee89f995ad3ad,
    0x3feeff76f2fb5e47,
    0x3fef199bdd85529c,
    0x3fef3720dcef9069,
    0x3fef5818dcfba487,
    0x3fef7c97337b9b5f,
    0x3fefa4afa2a490da,
    0x3fefd0765b6e4540,
];
/// 32 / ln 2 (`invln2_scaled`).
const INV_LN2_32: u64 = 0x40471547652b82fe;
/// 1.5 * 2^52: adding it rounds to an integer (`shift`).
const SHIFT: u64 = 0x4338000000000000;
/// The polynomial of 2^(r/32) - 1 in r, highest power first (`poly_scaled`).
const EXP_POLY: [u64; 3] = [0x3ebc6af84b912394, 0x3f2ebfce50fac4f3, 0x3f962e42ff0c52d6];
/// Beyond these `expf` overflows to infinity or underflows to zero.
const EXP_OVER: f32 = 88.722_84; // 0x1.62e42ep6
const EXP_UNDER: f32 = -103.972_84; // -0x1.9fe368p6

#[inline(always)]
fn d(bits: u64) -> f64 {
    f64::from_bits(bits)
}

/// `a * b + c`, fused (one rounding) in glibc's FMA copy, two roundings in its SSE2 copy.
#[inline(always)]
fn madd<const FUSED: bool>(a: f64, b: f64, c: f64) -> f64 {
    if FUSED {
        a.mul_add(b, c)
    } else {
        a * b + c
    }
}

/// e^x with the bits of glibc's FMA `expf`: the step's.
#[inline(always)]
pub fn expf(x: f32) -> f32 {
    expf_by::<true>(x)
}

/// e^x with the bits of glibc's `expf`, its FMA copy or its SSE2 copy. Branch-free but for
/// |x| >= 88 and NaN.
#[inline(always)]
pub fn expf_by<const FUSED: bool>(x: f32) -> f32 {
    let abstop = (x.to_bits() >> 20) & 0x7ff;
    if abstop >= 0x42b {
        // |x| >= 88 or NaN, in glibc's order.
        if x.to_bits() == f32::NEG_INFINITY.to_bits() {
            return 0.0;
        }
        if abstop >= 0x7f8 {
            return x + x;
        }
        if x > EXP_OVER {
            return f32::INFINITY;
        }
        if x < EXP_UNDER {
            return 0.0;
        }
    }
    let xd = x as f64;
    // x * 32/ln2 = k + r; the FMA copy rounds neither product (`vfmadd`, `vfmsub`).
    let (r, ki) = if FUSED {
        let shifted = d(INV_LN2_32).mul_add(xd, d(SHIFT));
        let kd = shifted - d(SHIFT);
        (d(INV_LN2_32).mul_add(xd, -kd), shifted.to_bits())
    } else {
        let z = d(INV_LN2_32) * xd;
        let shifted = z + d(SHIFT);
        (z - (shifted - d(SHIFT)), shifted.to_bits())
    };
    let s = f64::from_bits(EXP2_TAB[(ki % 32) as usize].wrapping_add(ki << 47));
    let z = madd::<FUSED>(d(EXP_POLY[0]), r, d(EXP_POLY[1]));
    let r2 = r * r;
    let y = madd::<FUSED>(d(EXP_POLY[2]), r, 1.0);
    let y = madd::<FUSED>(z, r2, y);
    (y * s) as f32
}

/// `sincosf`'s constants: `__sincosf_table`, as glibc 2.36 lays them out (the second entry
/// negates the cosine's polynomial, for quadrants 2 and 3).
#[derive(Clone, Copy)]
struct SinCos {
    sign: [f64; 4],
    /// 2/pi, times 2^24 so that the quadrant is an integer's bits 24..31.
    hpi_inv: f64,
    hpi: f64,
    /// The cosine's polynomial c0 .. c4 and the sine's s1 .. s3.
    c: [f64; 5],
    s: [f64; 3],
}

const SINCOS: [SinCos; 2] = [SINCOS_0, negate_cosine(SINCOS_0)];

const SINCOS_0: SinCos = SinCos {
    sign: [1.0, -1.0, -1.0, 1.0],
    hpi_inv: f64::from_bits(0x4164_5f30_6dc9_c883),
    hpi: f64::from_bits(0x3ff9_21fb_5444_2d18),
    c: [
        1.0,
        f64::from_bits(0xbfdf_ffff_fd0c_621c),
        f64::from_bits(0x3fa5_5553_e106_8f19),
        f64::from_bits(0xbf56_c087_e89a_359d),
        f64::from_bits(0x3ef9_9343_027b_f8c3),
    ],
    s: [
        f64::from_bits(0xbfc5_5554_5995_a603),
        f64::from_bits(0x3f81_1076_0523_0bc4),
        f64::from_bits(0xbf29_94eb_3774_cf24),
    ],
};

const fn negate_cosine(p: SinCos) -> SinCos {
    let c = p.c;
    SinCos { c: [-c[0], -c[1], -c[2], -c[3], -c[4]], ..p }
}

/// 4/pi to 192 bits, 8 new bits an entry (`__inv_pio4`).
const INV_PIO4: [u32; 24] = [
    0xa2, 0xa2f9, 0xa2f983, 0xa2f9836e, 0xf9836e4e, 0x836e4e44, 0x6e4e4415, 0x4e441529, 0x441529fc, 0x1529fc27,
    0x29fc2757, 0xfc2757d1, 0x2757d1f5, 0x57d1f534, 0xd1f534dd, 0xf534ddc0, 0x34ddc0db, 0xddc0db62, 0xc0db6295,
    0xdb629599, 0x6295993c, 0x95993c43, 0x993c4390, 0x3c439041,
];
/// 2 pi * 2^-64.
const PI63: u64 = 0x3c1921fb54442d18;

/// `[sin x, cos x]` with the bits of glibc's FMA `sincosf` (and `sinf`, `cosf`): the step's.
#[inline(always)]
pub fn sincosf(y: f32) -> [f32; 2] {
    sincosf_by::<true>(y)
}

/// `[sin x, cos x]` with the bits of glibc's `sincosf`, its FMA copy or its SSE2 copy.
#[inline(always)]
pub fn sincosf_by<const FUSED: bool>(y: f32) -> [f32; 2] {
    let abstop = (y.to_bits() >> 20) & 0x7ff;
    let xd = y as f64;
    let (x, n, p) = if abstop < 0x3f4 {
        // |y| < pi/4.
        if abstop < 0x398 {
            // |y| < 2^-12.
            return [y, 1.0];
        }
        (xd, 0, &SINCOS[0])
    } else if abstop < 0x42f {
        // |y| < 120: one multiply-subtract by pi/2, the quadrant from a scaled truncation.
        let r = xd * SINCOS[0].hpi_inv;
        // SAFETY: |r| < 120 * 2/pi * 2^24 < 2^31, so the truncation is in range.
        let n = (unsafe { r.to_int_unchecked::<i32>() } + 0x80_0000) >> 24;
        let x = madd::<FUSED>(-(n as f64), SINCOS[0].hpi, xd);
        (x, n, &SINCOS[0])
    } else if abstop < 0x7f8 {
        let (x, n) = reduce_large(y.to_bits());
        let sign = (y.to_bits() >> 31) as i32;
        let q = n + sign;
        let s = SINCOS[0].sign[(q & 3) as usize];
        let p = &SINCOS[((q >> 1) & 1) as usize];
        return poly::<FUSED>(x * s, x * x, p, n);
    } else {
        // Infinity or NaN: both NaN, as glibc computes them (`y - y`, a quiet NaN).
        #[allow(clippy::eq_op)]
        let nan = y - y;
        return [nan, nan];
    };
    if abstop < 0x3f4 {
        return poly::<FUSED>(x, x * x, p, n);
    }
    let s = p.sign[(n & 3) as usize];
    let p = &SINCOS[((n >> 1) & 1) as usize];
    poly::<FUSED>(x * s, x * x, p, n)
}

/// glibc's `reduce_large`: |x| mod pi/2 in fixed point from the bits of a float >= 120, and
/// the quadrant.
#[inline(always)]
fn reduce_large(xi: u32) -> (f64, i32) {
    let arr = &INV_PIO4[((xi >> 26) & 15) as usize..];
    let shift = (xi >> 23) & 7;
    let m = ((xi & 0xff_ffff) | 0x80_0000) << shift;
    let res0 = m.wrapping_mul(arr[0]) as u64;
    let res1 = m as u64 * arr[4] as u64;
    let res2 = m as u64 * arr[8] as u64;
    let res0 = ((res2 >> 32) | (res0 << 32)).wrapping_add(res1);
    let n = res0.wrapping_add(1 << 61) >> 62;
    let res0 = res0.wrapping_sub(n << 62);
    ((res0 as i64) as f64 * d(PI63), n as i32)
}

/// glibc's `sincosf_poly`: the sine and cosine polynomials at `x` (`x2` its square), swapped
/// in odd quadrants.
#[inline(always)]
fn poly<const FUSED: bool>(x: f64, x2: f64, p: &SinCos, n: i32) -> [f32; 2] {
    let x3 = x2 * x;
    let x4 = x2 * x2;
    let c2 = madd::<FUSED>(x2, p.c[4], p.c[3]);
    let s1 = madd::<FUSED>(x2, p.s[2], p.s[1]);
    let c1 = madd::<FUSED>(x2, p.c[1], p.c[0]);
    let x5 = x3 * x2;
    let x6 = x4 * x2;
    let s = madd::<FUSED>(x3, p.s[0], x);
    let c = madd::<FUSED>(x4, p.c[2], c1);
    let sin = madd::<FUSED>(s1, x5, s) as f32;
    let cos = madd::<FUSED>(c2, x6, c) as f32;
    if n & 1 == 0 {
        [sin, cos]
    } else {
        [cos, sin]
    }
}

#[cfg(all(test, target_arch = "x86_64", target_os = "linux", target_env = "gnu"))]
mod tests {
    use super::*;
    use crate::model::fpu::Flush;

    mod glibc {
        extern "C" {
            pub fn expf(x: f32) -> f32;
            pub fn sinf(x: f32) -> f32;
            pub fn cosf(x: f32) -> f32;
            pub fn sincosf(x: f32, sin: *mut f32, cos: *mut f32);
        }
    }

    /// Whether the running glibc took its FMA copies: where the CPU has FMA and AVX2
    /// (`ifunc-fma.h`), unless `GLIBC_TUNABLES` masks either (`glibc.cpu.hwcaps=-AVX2,-FMA`
    /// makes it take the SSE2 copies, which is how `exhaustive` checks those).
    fn glibc_fused() -> bool {
        let masked =
            std::env::var("GLIBC_TUNABLES").map(|t| t.contains("-AVX2") || t.contains("-FMA")).unwrap_or(false);
        !masked && std::arch::is_x86_feature_detected!("fma") && std::arch::is_x86_feature_detected!("avx2")
    }

    /// A function's name, an input's bits, and our result's and glibc's bits there.
    type Mismatch = (&'static str, u32, u32, u32);

    /// The first input of `xs` where a function differs from glibc's, and at how many inputs
    /// the FMA and the SSE2 copies differ.
    fn compare(xs: impl Iterator<Item = u32>) -> (Option<Mismatch>, [u64; 2]) {
        let fused = glibc_fused();
        let mut copies_differ = [0u64; 2];
        for b in xs {
            let x = f32::from_bits(b);
            let (ef, eu) = (expf_by::<true>(x), expf_by::<false>(x));
            let (sc_f, sc_u) = (sincosf_by::<true>(x), sincosf_by::<false>(x));
            copies_differ[0] += (ef.to_bits() != eu.to_bits()) as u64;
            copies_differ[1] += (sc_f.map(f32::to_bits) != sc_u.map(f32::to_bits)) as u64;
            let (ours_e, ours_sc) = if fused { (ef, sc_f) } else { (eu, sc_u) };
            let (mut s, mut c) = (0.0, 0.0);
            // SAFETY: glibc's functions, called as declared in <math.h>.
            let (e, sin, cos) = unsafe {
                glibc::sincosf(x, &mut s, &mut c);
                (glibc::expf(x), glibc::sinf(x), glibc::cosf(x))
            };
            for (name, ours, theirs) in [
                ("expf", ours_e, e),
                ("sincosf's sine", ours_sc[0], s),
                ("sincosf's cosine", ours_sc[1], c),
                ("sinf", ours_sc[0], sin),
                ("cosf", ours_sc[1], cos),
            ] {
                if ours.to_bits() != theirs.to_bits() {
                    return (Some((name, b, ours.to_bits(), theirs.to_bits())), copies_differ);
                }
            }
        }
        (None, copies_differ)
    }

    /// Every 251st float, every 61st below 128 in magnitude (the sigmoids' arguments and the
    /// hand's angles), and 64 floats either side of each branch's ends, with subnormals as
    /// they are and flushed.
    #[test]
    fn matches_glibc_on_a_dense_sample() {
        let edges: [u32; 11] = [
            0x3f49_0fdb, // pi/4
            0x3980_0000, // 2^-12
            0x42f0_0000, // 120
            0x42b0_0000, // 88
            0x42b1_7217, // expf's overflow
            0xc2cf_f1b4, // expf's underflow
            0x7f80_0000, // infinity
            0xff80_0000,
            0x7fc0_0000, // NaN
            0x0000_0001, // subnormal
            0x0080_0000, // the least normal
        ];
        let near = edges.into_iter().flat_map(|e| (0..64).flat_map(move |k| [e.wrapping_add(k), e.wrapping_sub(k)]));
        let xs = || {
            (0..=u32::MAX)
                .step_by(251)
                .chain((0..0x4300_0000u32).step_by(61).flat_map(|b| [b, b | (1 << 31)]))
                .chain(near.clone().flat_map(|b| [b, b ^ (1 << 31)]))
        };
        let (first, _) = compare(xs());
        assert_eq!(first, None, "the first input where a function differs from glibc's (name, x, ours, glibc's)");
        let _flush = Flush::subnormals();
        let (first, _) = compare(xs());
        assert_eq!(first, None, "with subnormals flushed: the first input where a function differs from glibc's");
    }

    /// All 2^32 floats, on two threads, subnormals as they are and flushed:
    /// `cargo test --release --lib model::libm -- --ignored --nocapture`, and with
    /// `GLIBC_TUNABLES=glibc.cpu.hwcaps=-AVX2,-FMA` for glibc's SSE2 copies.
    #[test]
    #[ignore = "minutes on two cores: run by hand (docs/cpu.md)"]
    fn exhaustive() {
        for flush in [false, true] {
            let halves: Vec<_> = std::thread::scope(|sc| {
                let run = |lo: u32, hi: u32| {
                    sc.spawn(move || {
                        let _f = flush.then(Flush::subnormals);
                        compare(lo..=hi)
                    })
                };
                let (a, b) = (run(0, 0x7fff_ffff), run(0x8000_0000, u32::MAX));
                vec![a.join().unwrap(), b.join().unwrap()]
            });
            let differ = [0, 1].map(|i| halves[0].1[i] + halves[1].1[i]);
            println!(
                "flush {flush}: glibc's {} copies match; its FMA and SSE2 copies differ at {} floats (expf), {} (sincosf)",
                if glibc_fused() { "FMA" } else { "SSE2" },
                differ[0],
                differ[1]
            );
            for (first, _) in &halves {
                assert_eq!(*first, None, "flush {flush}: the first input where a function differs from glibc's");
            }
        }
    }
}
