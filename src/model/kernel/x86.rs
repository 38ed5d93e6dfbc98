//! The AVX2 and AVX-512 row kernels (`Avx2`, `Avx512`): `Kernel`'s loops over 8- and
//! 16-lane vectors, each lane the portable loop's multiply and add for its element.

use super::*;
use std::arch::x86_64::*;

/// How a row of `len` floats is cut into vectors, widest first: `wide` vectors of the
/// widest width (16 lanes for AVX-512, 8 for AVX2), then at most one 8-lane and one
/// 4-lane vector, then the last `tail` (< 4) floats by a masked 4-lane load and store.
/// Every piece is exactly its floats wide, so a row's stores never overlap the next
/// row's loads (a wider masked store would, and stall them).
#[derive(Clone, Copy)]
struct Cut {
    wide: usize,
    y: bool,
    x: bool,
    tail: usize,
    at_y: usize,
    at_x: usize,
    at_tail: usize,
}

#[inline(always)]
const fn cut(len: usize, width: usize, max_wide: usize) -> Cut {
    let mut wide = len / width;
    if wide > max_wide {
        wide = max_wide;
    }
    let mut at = wide * width;
    let y = width > 8 && len - at >= 8;
    let at_y = at;
    if y {
        at += 8;
    }
    let x = len - at >= 4;
    let at_x = at;
    if x {
        at += 4;
    }
    Cut { wide, y, x, tail: len - at, at_y, at_x, at_tail: at }
}

/// One row in registers: `w` the wide vectors, `y`, `x`, `t` the narrower pieces.
#[derive(Clone, Copy)]
pub struct Regs<W: Copy, const K: usize> {
    w: [W; K],
    y: __m256,
    x: __m128,
    t: __m128,
}

/// A row's floats rounded up to whole 4-lane vectors (`store_cut::<true>`).
const PADDED: usize = MAX_ROW + 4;

#[inline(always)]
fn lanes4(f: impl Fn(usize) -> f32) -> __m128 {
    // SAFETY: SSE, always there on x86-64.
    unsafe { _mm_setr_ps(f(0), f(1), f(2), f(3)) }
}

#[inline(always)]
fn lanes8(f: impl Fn(usize) -> f32) -> __m256 {
    // SAFETY: only called from the AVX kernels' code (see `kernel!`).
    unsafe { _mm256_setr_ps(f(0), f(1), f(2), f(3), f(4), f(5), f(6), f(7)) }
}

#[inline(always)]
fn lanes16(f: impl Fn(usize) -> f32) -> __m512 {
    // SAFETY: only called from the AVX-512 kernel's code.
    unsafe {
        _mm512_setr_ps(
            f(0),
            f(1),
            f(2),
            f(3),
            f(4),
            f(5),
            f(6),
            f(7),
            f(8),
            f(9),
            f(10),
            f(11),
            f(12),
            f(13),
            f(14),
            f(15),
        )
    }
}

/// Lanes below `n` of a 4-lane vector, as the sign mask of AVX's masked moves.
#[inline(always)]
fn mask4(n: usize) -> __m128i {
    // SAFETY: SSE2 integer compare, always there on x86-64.
    unsafe { _mm_cmpgt_epi32(_mm_set1_epi32(n as i32), _mm_setr_epi32(0, 1, 2, 3)) }
}

/// `Kernel::dot_shifted` in one 8-lane vector: b's factors moved to a's positions by a
/// permutation and zeroed where they do not reach, the five products at once, then the
/// five sums one after the other in the loop's order (`0 + p0`, `+ p1`, ..), each a
/// single-lane add: the same products and sums, so the same bits. The factors are read by
/// masked loads of exactly their five floats. The positions are 32-bit lanes: `shift`,
/// a difference of two windows' starts (below 2^16: a grid's units fit a u32), wraps in
/// 32 bits as in 64.
#[inline(always)]
unsafe fn dot_shifted_avx2(a: &[f32; WIN], b: &[f32; WIN], shift: usize) -> f32 {
    const { assert!(WIN == 5) };
    let five = _mm256_setr_epi32(-1, -1, -1, -1, -1, 0, 0, 0);
    let va = _mm256_maskload_ps(a.as_ptr(), five);
    let vb = _mm256_maskload_ps(b.as_ptr(), five);
    let at = _mm256_sub_epi32(_mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7), _mm256_set1_epi32(shift as i32));
    // Lanes whose wrapped position is at most WIN - 1.
    let inside = _mm256_cmpeq_epi32(_mm256_min_epu32(at, _mm256_set1_epi32(WIN as i32 - 1)), at);
    let fb = _mm256_and_ps(_mm256_permutevar8x32_ps(vb, at), _mm256_castsi256_ps(inside));
    let p = _mm256_mul_ps(va, fb);
    let lo = _mm256_castps256_ps128(p);
    let mut dot = _mm_add_ss(_mm_setzero_ps(), lo);
    dot = _mm_add_ss(dot, _mm_movehdup_ps(lo));
    dot = _mm_add_ss(dot, _mm_movehl_ps(lo, lo));
    dot = _mm_add_ss(dot, _mm_shuffle_ps::<3>(lo, lo));
    dot = _mm_add_ss(dot, _mm256_extractf128_ps::<1>(p));
    _mm_cvtss_f32(dot)
}

/// AVX2 rows: 8-lane vectors (a 20-float row is 8 + 8 + 4).
#[derive(Clone, Copy, Debug)]
pub struct Avx2(());

/// AVX-512 rows: 16-lane vectors (a 20-float row is 16 + 4).
#[derive(Clone, Copy, Debug)]
pub struct Avx512(());

// A kernel is built only where its features are enabled: safe to call from code compiled
// with them (`simd`'s `run_block_avx2`), `unsafe` anywhere else.
impl Avx2 {
    /// # Safety
    /// Outside code compiled with AVX2, the machine must have it (`simd::Isa::available`).
    #[target_feature(enable = "avx2")]
    pub fn new() -> Self {
        Avx2(())
    }
}

impl Avx512 {
    /// # Safety
    /// Outside code compiled with AVX-512 F and VL, the machine must have them.
    #[target_feature(enable = "avx512f,avx512vl")]
    pub fn new() -> Self {
        Avx512(())
    }
}

// SAFETY (every `unsafe` block below): `Avx2` and `Avx512` are only built by their `new`,
// which runs only where the machine has those features (`simd::Isa::run_block` checks). A `Cut` of `len` touches exactly floats 0..len from its pointer, and every
// pointer is the start of `len` floats inside a Rust slice: `x` itself, or a row inside
// the span that `add_rows` and `scatter_rows` bound-check first.
macro_rules! kernel {
    ($isa:ident, $wide:ty, $k:literal, $width:literal, $lanes:ident, $zero:ident, $loadu:ident, $storeu:ident, $add:ident, $mul:ident, $set1:ident, $lo256:expr) => {
        impl $isa {
            #[inline(always)]
            unsafe fn load_cut(c: Cut, p: *const f32) -> Regs<$wide, $k> {
                let mut r = Regs { w: [$zero(); $k], y: _mm256_setzero_ps(), x: _mm_setzero_ps(), t: _mm_setzero_ps() };
                for i in 0..c.wide {
                    r.w[i] = $loadu(p.add($width * i));
                }
                if c.y {
                    r.y = _mm256_loadu_ps(p.add(c.at_y));
                }
                if c.x {
                    r.x = _mm_loadu_ps(p.add(c.at_x));
                }
                if c.tail > 0 {
                    r.t = _mm_maskload_ps(p.add(c.at_tail), mask4(c.tail));
                }
                r
            }

            /// Back to memory, piece by piece; the tail by a masked store of its floats, or
            /// (`WHOLE`) as a whole 4-lane vector, where `p` holds `PADDED` floats.
            #[inline(always)]
            unsafe fn store_cut<const WHOLE: bool>(c: Cut, p: *mut f32, r: &Regs<$wide, $k>) {
                for i in 0..c.wide {
                    $storeu(p.add($width * i), r.w[i]);
                }
                if c.y {
                    _mm256_storeu_ps(p.add(c.at_y), r.y);
                }
                if c.x {
                    _mm_storeu_ps(p.add(c.at_x), r.x);
                }
                if c.tail > 0 && WHOLE {
                    _mm_storeu_ps(p.add(c.at_tail), r.t);
                } else if c.tail > 0 {
                    _mm_maskstore_ps(p.add(c.at_tail), mask4(c.tail), r.t);
                }
            }

            /// A row whose float `k` is `lane(k)`, built in registers.
            #[inline(always)]
            unsafe fn from_lanes(c: Cut, lane: impl Fn(usize) -> f32) -> Regs<$wide, $k> {
                let mut r = Regs { w: [$zero(); $k], y: _mm256_setzero_ps(), x: _mm_setzero_ps(), t: _mm_setzero_ps() };
                for i in 0..c.wide {
                    r.w[i] = $lanes(|k| lane($width * i + k));
                }
                if c.y {
                    r.y = lanes8(|k| lane(c.at_y + k));
                }
                if c.x {
                    r.x = lanes4(|k| lane(c.at_x + k));
                }
                if c.tail > 0 {
                    r.t = lanes4(|k| lane(c.at_tail + k));
                }
                r
            }

            /// `acc + a * v`, piece by piece (the same multiply and add in every lane).
            #[inline(always)]
            unsafe fn axpy(c: Cut, acc: &Regs<$wide, $k>, a: f32, v: &Regs<$wide, $k>) -> Regs<$wide, $k> {
                let aw = $set1(a);
                let ay: __m256 = $lo256(aw);
                let ax = _mm256_castps256_ps128(ay);
                let mut r = *acc;
                for i in 0..c.wide {
                    r.w[i] = $add(acc.w[i], $mul(aw, v.w[i]));
                }
                if c.y {
                    r.y = _mm256_add_ps(acc.y, _mm256_mul_ps(ay, v.y));
                }
                if c.x {
                    r.x = _mm_add_ps(acc.x, _mm_mul_ps(ax, v.x));
                }
                if c.tail > 0 {
                    r.t = _mm_add_ps(acc.t, _mm_mul_ps(ax, v.t));
                }
                r
            }
        }

        impl Kernel for $isa {
            type Row = Regs<$wide, $k>;

            #[inline(always)]
            fn outer<const N: usize>(self, c: [f32; N], last: &[f32; WIN]) -> Self::Row {
                let len = WIN * N;
                let lane = |k: usize| if k < len { c[k % N] * last[k / N] } else { 0.0 };
                unsafe { Self::from_lanes(cut(len, $width, $k), lane) }
            }

            #[inline(always)]
            fn add_last<const N: usize>(self, sums: Self::Row, last: &[f32; WIN], out: &mut [f32; N]) {
                // Each piece stored whole into a padded array (no masked store, which
                // the scalar loads that follow could not be forwarded from).
                let mut acc = [0.0f32; PADDED];
                unsafe { Self::store_cut::<true>(cut(WIN * N, $width, $k), acc.as_mut_ptr(), &sums) };
                for i in 0..WIN {
                    for j in 0..N {
                        out[j] += last[i] * acc[i * N + j];
                    }
                }
            }

            #[inline(always)]
            fn dot_shifted(self, a: &[f32; WIN], b: &[f32; WIN], shift: usize) -> f32 {
                unsafe { dot_shifted_avx2(a, b, shift) }
            }

            #[inline(always)]
            fn load<const N: usize>(self, x: &[[f32; N]; WIN]) -> Self::Row {
                unsafe { Self::load_cut(cut(WIN * N, $width, $k), x.as_flattened().as_ptr()) }
            }

            #[inline(always)]
            fn store<const N: usize>(self, v: Self::Row, x: &mut [[f32; N]; WIN]) {
                unsafe { Self::store_cut::<false>(cut(WIN * N, $width, $k), x.as_flattened_mut().as_mut_ptr(), &v) }
            }

            #[inline(always)]
            fn add_rows<const N: usize>(
                self,
                acc: &mut Self::Row,
                w: &[f32],
                first: usize,
                stride: usize,
                scale: f32,
                f: &[f32; WIN],
            ) {
                let len = WIN * N;
                let c = cut(len, $width, $k);
                let span = &w[first..first + (WIN - 1) * stride + len];
                for (r, &fr) in f.iter().enumerate() {
                    let ar = scale * fr;
                    unsafe {
                        let row = Self::load_cut(c, span.as_ptr().add(r * stride));
                        *acc = Self::axpy(c, acc, ar, &row);
                    }
                }
            }

            #[inline(always)]
            fn scatter_rows<const N: usize>(
                self,
                v: &Self::Row,
                w: &mut [f32],
                first: usize,
                stride: usize,
                scale: f32,
                f: &[f32; WIN],
            ) {
                let len = WIN * N;
                let c = cut(len, $width, $k);
                let span = &mut w[first..first + (WIN - 1) * stride + len];
                for (r, &fr) in f.iter().enumerate() {
                    let ar = scale * fr;
                    unsafe {
                        let p = span.as_mut_ptr().add(r * stride);
                        let row = Self::load_cut(c, p);
                        Self::store_cut::<false>(c, p, &Self::axpy(c, &row, ar, v));
                    }
                }
            }
        }
    };
}

kernel!(
    Avx2,
    __m256,
    2,
    8,
    lanes8,
    _mm256_setzero_ps,
    _mm256_loadu_ps,
    _mm256_storeu_ps,
    _mm256_add_ps,
    _mm256_mul_ps,
    _mm256_set1_ps,
    |a: __m256| a
);
kernel!(
    Avx512,
    __m512,
    1,
    16,
    lanes16,
    _mm512_setzero_ps,
    _mm512_loadu_ps,
    _mm512_storeu_ps,
    _mm512_add_ps,
    _mm512_mul_ps,
    _mm512_set1_ps,
    |a: __m512| _mm512_castps512_ps256(a)
);
