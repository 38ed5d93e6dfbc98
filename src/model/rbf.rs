//! Gaussian population codes over product grids (paper §2.3, docs/model.md §1), evaluated where
//! they are not zero in single precision. Mirrored in `shaders/rbf.wgsl`.
//!
//! Per dimension the factor is `2^(-(2 d / h)^2)` (0.5 half-way between preferred values);
//! a unit's activation is the product over its dimensions. Each dimension keeps the `WIN`
//! preferred values nearest the input (shifted inwards at the grid's edges): every other value
//! is more than 2.5 spacings away, where the factor is below 2^-25, under f32 resolution next
//! to the nearest value's factor (at least 0.5). A fixed window makes every loop a fixed
//! length, which vectorizes on the CPU and does not diverge on the GPU.
//!
//! Over 450 lines with its unit tests, which check each evaluation against a dense reference.

use super::kernel::{Kernel, Portable};
use crate::records::WIN;

/// One dimension's code: the factors of preferred values start .. start + WIN.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Dim {
    pub start: u32,
    pub f: [f32; WIN],
}

/// Cephes' coefficients of 2^f = 1 + f p(f) on [-0.5, 0.5], highest power first (also
/// injected into the WGSL prelude as EXP2_C0..EXP2_C5).
#[allow(clippy::excessive_precision)] // Cephes' digits as published.
pub const EXP2_POLY: [f32; 6] =
    [1.535_336_2e-4, 1.339_887_4e-3, 9.618_437_4e-3, 5.550_332_5e-2, 2.402_264_8e-1, 6.931_472e-1];

/// 2^x for |x| <= 126 (0 below -126): the exponent from the bits, the fraction from
/// Cephes' degree-6 polynomial on [-0.5, 0.5] (relative error below 2.5e-7). The same
/// operations run in `shaders/rbf.wgsl`, its `floor(x + 0.5)` as `floor_small` (the same
/// integer). Branch-free (below -126 the result is selected away), so that `dims` vectorises
/// over its lanes.
#[inline(always)]
pub fn exp2(x: f32) -> f32 {
    let [c0, c1, c2, c3, c4, c5] = EXP2_POLY;
    let under = x < -126.0;
    let x = if under { 0.0 } else { x };
    let (n, nf) = floor_small(x + 0.5); // x rounded
    let f = x - nf;
    let p = ((((c0 * f + c1) * f + c2) * f + c3) * f + c4) * f + c5;
    let y = (1.0 + f * p) * f32::from_bits(((n + 127) as u32) << 23);
    if under {
        0.0
    } else {
        y
    }
}

/// 1.5 * 2^23: a float of [2^23, 2^24) has an ulp of 1, so `t + ROUND` is `t` rounded to an
/// integer, and that integer is its bits less `ROUND`'s.
const ROUND: f32 = 12_582_912.0;

/// `floor(t)` for |t| < 2^22, as an integer and as a float (the same value), from the
/// rounding of `t + ROUND` and one compare: what the shader's `i32(t) - i32(t < f32(i32(t)))`
/// gives, without a float-to-integer conversion. Rust's `as i32` saturates (NaN to 0, the
/// ends to i32's), which costs a dozen instructions a lane; the codes took half their
/// instructions in it. Beyond 2^22 in size (never in the step, whose exponents and grid
/// positions are below 128) the result is not the floor.
#[inline(always)]
pub fn floor_small(t: f32) -> (i32, f32) {
    let k = t + ROUND;
    let r = k - ROUND; // t rounded to nearest, exactly
    let above = t < r;
    let n = (k.to_bits() as i32).wrapping_sub(ROUND.to_bits() as i32) - above as i32;
    (n, if above { r - 1.0 } else { r })
}

/// The code of `x` on `n >= WIN` preferred values spread uniformly over [lo, hi]; inputs
/// outside the range are coded as its nearest end.
pub fn dim(x: f32, lo: f32, hi: f32, n: u32) -> Dim {
    let [d] = dims([x], [lo], [hi], [n]);
    d
}

/// `dim` of M inputs at once, each step done for every lane before the next (the same
/// operations per lane as one `dim`), so that the compiler can vectorise across the lanes.
#[inline(always)]
pub fn dims<const M: usize>(x: [f32; M], lo: [f32; M], hi: [f32; M], n: [u32; M]) -> [Dim; M] {
    dims_with(Portable, x, lo, hi, n)
}

/// `dims` with `kernel`'s division.
#[inline(always)]
pub fn dims_with<K: Kernel, const M: usize>(
    kernel: K,
    x: [f32; M],
    lo: [f32; M],
    hi: [f32; M],
    n: [u32; M],
) -> [Dim; M] {
    // The lanes padded to whole 8-lane vectors (at most 16: two), so that no lane is done
    // by a masked vector whose stores the next load could not be forwarded from; the padding
    // lanes code 0 on a grid of WIN values.
    const MAX: usize = 16;
    const { assert!(M <= MAX) };
    let lanes = if M <= 8 { 8 } else { MAX };
    let (mut xs, mut los, mut his, mut ns) = ([0.0f32; MAX], [0.0f32; MAX], [1.0f32; MAX], [WIN as u32; MAX]);
    for k in 0..M {
        (xs[k], los[k], his[k], ns[k]) = (x[k], lo[k], hi[k], n[k]);
    }
    let (x, lo, hi, n) = (xs, los, his, ns);
    let mut start = [0u32; MAX];
    let mut z = [0.0f32; MAX];
    for k in 0..lanes {
        // u32 to f32 through i32 (the same value for every grid size): SSE2 converts only
        // signed integers.
        let top = (n[k] - 1) as i32 as f32;
        let h = kernel.div(hi[k] - lo[k], top);
        let u = kernel.div(x[k] - lo[k], h);
        // `clamp`, without its panic on a NaN bound (the bounds are never NaN).
        let u = if u < 0.0 {
            0.0
        } else if u > top {
            top
        } else {
            u
        };
        // Nearest preferred value minus 2, kept inside [0, n - WIN]: the floor of
        // `u + 0.5 - 2` (its truncation where positive), kept in range as a float, then read
        // as an integer (`floor_small`: no saturating conversions; a NaN gives 0, as before).
        let (_, c) = floor_small(u + 0.5 - (WIN / 2) as f32);
        let last = (n[k] - WIN as u32) as i32 as f32;
        let s = if c > 0.0 { c } else { 0.0 };
        let s = if s < last { s } else { last };
        start[k] = floor_small(s).0 as u32;
        z[k] = u - s;
    }
    // f_i = 2^(-4 z_i^2) with z_i = z_0 - i: each factor is the last times
    // r_i = 2^(8 z_0 - 8 i + 4), and r_{i+1} = r_i / 256 exactly. Lane by lane, factor by
    // factor, then gathered into the codes.
    let mut f = [[0.0f32; MAX]; WIN];
    let mut r = [0.0f32; MAX];
    for k in 0..lanes {
        f[0][k] = exp2(-4.0 * z[k] * z[k]);
        r[k] = exp2(8.0 * z[k] - 4.0);
    }
    for i in 1..WIN {
        for k in 0..lanes {
            f[i][k] = f[i - 1][k] * r[k];
            r[k] *= 1.0 / 256.0;
        }
    }
    std::array::from_fn(|k| Dim { start: start[k], f: std::array::from_fn(|i| f[i][k]) })
}

/// A product window over a D-dimensional grid: the unit at window index (i_0, .., i_{D-1}) is
/// `base + sum_d (d.start + i_d) * stride_d`, with the last stride 1.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Window<const D: usize> {
    pub base: u32,
    pub stride: [u32; D],
    pub d: [Dim; D],
}

impl Window<2> {
    /// A 2-D grid (n × n, row-major) at `base`.
    #[inline(always)]
    pub fn grid2(base: u32, n: u32, a: Dim, b: Dim) -> Self {
        Window { base, stride: [n, 1], d: [a, b] }
    }
}

impl Window<4> {
    /// A 4-D grid (n^4, row-major) at `base`.
    #[inline(always)]
    pub fn grid4(base: u32, n: u32, d: [Dim; 4]) -> Self {
        Window { base, stride: [n * n * n, n * n, n, 1], d }
    }
}

impl<const D: usize> Window<D> {
    /// Calls `f(first unit, a, factors)` for each row of `WIN` consecutive units along the
    /// last dimension: their activations are `a * factors[i]`.
    #[inline(always)]
    fn for_each_row(&self, mut f: impl FnMut(usize, f32, &[f32; WIN])) {
        let last = &self.d[D - 1];
        let row = |u: u32| (u + last.start) as usize;
        match D {
            2 => {
                let d0 = &self.d[0];
                for i0 in 0..WIN as u32 {
                    f(row(self.base + (d0.start + i0) * self.stride[0]), d0.f[i0 as usize], &last.f);
                }
            }
            4 => {
                let [d0, d1, d2] = [&self.d[0], &self.d[1], &self.d[2]];
                for i0 in 0..WIN as u32 {
                    let a0 = d0.f[i0 as usize];
                    let u0 = self.base + (d0.start + i0) * self.stride[0];
                    for i1 in 0..WIN as u32 {
                        let a1 = a0 * d1.f[i1 as usize];
                        let u1 = u0 + (d1.start + i1) * self.stride[1];
                        for i2 in 0..WIN as u32 {
                            f(row(u1 + (d2.start + i2) * self.stride[2]), a1 * d2.f[i2 as usize], &last.f);
                        }
                    }
                }
            }
            _ => unreachable!("grids are 2-D or 4-D"),
        }
    }

    /// Calls `op.group(first unit, stride, scale, f)` for each group of `WIN` rows along the
    /// last-but-one dimension: row `i` starts at unit `first + i * stride` and has the
    /// coefficient `scale * f[i]` (the same products, in the same order, as `for_each_row`;
    /// for a 2-D grid `1 * f[i]`, which is `f[i]`). The index arithmetic is done once per
    /// group, not once per row. The kernel forms each row's coefficient itself: a group's
    /// coefficients built here as an array went through the stack, and the kernel's wider
    /// reload of them could not be forwarded from the narrower stores (a stall of about 20%
    /// of the step's time).
    #[inline(always)]
    fn for_each_group<O: GroupOp>(&self, op: &mut O) {
        let last = self.d[D - 1].start;
        match D {
            2 => {
                let d0 = &self.d[0];
                op.group((self.base + d0.start * self.stride[0] + last) as usize, self.stride[0] as usize, 1.0, &d0.f);
            }
            4 => {
                // The groups' first units by increments of the strides from the window's first
                // unit (in usize: a grid's units fit a u32, so no sum wraps), instead of a
                // multiply and two adds a group; the five groups of each i0 written out (WIN is
                // 5), with no loop count between them.
                let [d0, d1, d2] = [&self.d[0], &self.d[1], &self.d[2]];
                let [s0, s1, s2] = [self.stride[0] as usize, self.stride[1] as usize, self.stride[2] as usize];
                let mut u0 = self.base as usize
                    + d0.start as usize * s0
                    + d1.start as usize * s1
                    + d2.start as usize * s2
                    + last as usize;
                let [f10, f11, f12, f13, f14] = d1.f;
                for &a0 in &d0.f {
                    op.group(u0, s2, a0 * f10, &d2.f);
                    op.group(u0 + s1, s2, a0 * f11, &d2.f);
                    op.group(u0 + 2 * s1, s2, a0 * f12, &d2.f);
                    op.group(u0 + 3 * s1, s2, a0 * f13, &d2.f);
                    op.group(u0 + 4 * s1, s2, a0 * f14, &d2.f);
                    u0 += s0;
                }
            }
            _ => unreachable!("grids are 2-D or 4-D"),
        }
    }

    /// Calls `f(unit, activation)` for every unit in the window.
    pub fn for_each(&self, mut f: impl FnMut(usize, f32)) {
        self.for_each_row(|u, a, row| {
            for (i, &x) in row.iter().enumerate() {
                f(u + i, a * x);
            }
        });
    }
}

/// What `Window::for_each_group` does with each group of rows (a trait rather than a
/// closure, so that it can be forced inline into each instruction set's copy of the step).
trait GroupOp {
    /// Group of `WIN` rows: row `r` starts at unit `first + r * stride`, coefficient
    /// `scale * f[r]`.
    fn group(&mut self, first: usize, stride: usize, scale: f32, f: &[f32; WIN]);
}

/// `acc += a_r * row_r` over the rows, in their order; `acc` holds unit i, read-out j at
/// `i * N + j`, like the weights. `INSIDE`: every group lies inside `w` (`Window::inside`),
/// so no group's span is checked again.
struct AddRows<'a, K: Kernel, const N: usize, const INSIDE: bool> {
    w: &'a [f32],
    acc: K::Row,
    kernel: K,
}

impl<K: Kernel, const N: usize, const INSIDE: bool> GroupOp for AddRows<'_, K, N, INSIDE> {
    #[inline(always)]
    fn group(&mut self, first: usize, stride: usize, scale: f32, f: &[f32; WIN]) {
        let (first, stride) = (first * N, stride * N);
        let len = (WIN - 1) * stride + WIN * N;
        let span = if INSIDE {
            // SAFETY: `INSIDE` only where `Window::inside` found the window's last unit, at
            // or after this group's last, inside `w`.
            unsafe { self.w.get_unchecked(first..first + len) }
        } else {
            &self.w[first..first + len]
        };
        // The kernel's own check of its rows against `span` is then true by construction.
        self.kernel.add_rows::<N>(&mut self.acc, span, 0, stride, scale, f);
    }
}

/// `row_r += a_r * cf` over the rows; `INSIDE` as for `AddRows`.
struct ScatterRows<'a, K: Kernel, const N: usize, const INSIDE: bool> {
    w: &'a mut [f32],
    cf: K::Row,
    kernel: K,
}

impl<K: Kernel, const N: usize, const INSIDE: bool> GroupOp for ScatterRows<'_, K, N, INSIDE> {
    #[inline(always)]
    fn group(&mut self, first: usize, stride: usize, scale: f32, f: &[f32; WIN]) {
        let (first, stride) = (first * N, stride * N);
        let len = (WIN - 1) * stride + WIN * N;
        let span = if INSIDE {
            // SAFETY: as in `AddRows::group`.
            unsafe { self.w.get_unchecked_mut(first..first + len) }
        } else {
            &mut self.w[first..first + len]
        };
        self.kernel.scatter_rows::<N>(&self.cf, span, 0, stride, scale, f);
    }
}

impl<const D: usize> Window<D> {
    /// Whether every unit of the window lies inside weights of `floats` floats, `n` a unit,
    /// so that every group of rows `for_each_group` gives does: its last unit (each index at
    /// its window's end) is the largest of them, and below 2^32, so that no group's unit
    /// index wrapped in u32 on the way. Checked once for a 4-D window (the arm's 25 groups)
    /// instead of once a group; a 2-D window has one group, which checks itself.
    #[inline(always)]
    fn inside(&self, n: usize, floats: usize) -> bool {
        if D != 4 {
            return false;
        }
        let mut last = self.base as u64;
        for (d, &stride) in self.d.iter().zip(&self.stride) {
            last += (d.start as u64 + WIN as u64 - 1) * stride as u64;
        }
        last < u32::MAX as u64 && (last + 1) * (n as u64) <= floats as u64
    }
}

/// `sum_i a_i b_i` over the units two windows share: the change of a read-out at `b` after a
/// learning step at `a`. The code is a product, so this is a product of 1-D dot products.
#[inline(always)]
pub fn overlap<const D: usize>(a: &Window<D>, b: &Window<D>) -> f32 {
    overlap_with(Portable, a, b)
}

/// `overlap` with the dot products of `kernel` (`Kernel::dot_shifted`), which give the same
/// bits.
#[inline(always)]
pub fn overlap_with<K: Kernel, const D: usize>(kernel: K, a: &Window<D>, b: &Window<D>) -> f32 {
    if a.base != b.base {
        return 0.0;
    }
    let mut k = 1.0f32;
    for (da, db) in a.d.iter().zip(&b.d) {
        // b's factor at each of a's window positions, 0 where b's window does not reach: a
        // fixed loop over a's window. The terms outside the shared units are +0, so the sum
        // is the one over the shared units, in the same order. (Selected in registers, not
        // copied into a zero-padded array, whose reload the CPU could not forward.)
        k *= kernel.dot_shifted(&da.f, &db.f, (db.start as usize).wrapping_sub(da.start as usize));
    }
    k
}

/// The change of a read-out at windows `b` after a learning step at windows `a`, per unit of
/// the step's coefficient: the windows' `overlap`s summed, plus 1 for the bias unit.
#[inline(always)]
pub fn correction_factor<K: Kernel, const D: usize, const W: usize>(
    kernel: K,
    a: &[Window<D>; W],
    b: &[Window<D>; W],
) -> f32 {
    const { assert!(W > 0) };
    let mut sum = overlap_with(kernel, &a[0], &b[0]);
    for i in 1..W {
        sum += overlap_with(kernel, &a[i], &b[i]);
    }
    sum + 1.0
}

/// `N` linear read-outs of the windows' units plus a bias (stored as unit `units`):
/// weights are unit-major, `N` per unit. The rows are summed first and the last dimension's
/// factors applied once at the end: they are the same for every row.
pub fn eval<const N: usize, const D: usize>(w: &[f32], units: usize, wins: &[Window<D>]) -> [f32; N] {
    eval_with(Portable, w, units, wins)
}

/// `eval` with the row loops of `kernel`, which gives the same bits.
#[inline(always)]
pub fn eval_with<K: Kernel, const N: usize, const D: usize>(
    kernel: K,
    w: &[f32],
    units: usize,
    wins: &[Window<D>],
) -> [f32; N] {
    let mut out = [0.0f32; N];
    out.copy_from_slice(&w[units * N..units * N + N]);
    for win in wins {
        let zero = kernel.load(&[[0.0f32; N]; WIN]);
        // Two copies of the window's loop, the one without the groups' checks where it may.
        let sums = if win.inside(N, w.len()) {
            let mut op = AddRows::<K, N, true> { w, acc: zero, kernel };
            win.for_each_group(&mut op);
            op.acc
        } else {
            let mut op = AddRows::<K, N, false> { w, acc: zero, kernel };
            win.for_each_group(&mut op);
            op.acc
        };
        kernel.add_last(sums, &win.d[D - 1].f, &mut out);
    }
    out
}

/// `w_ji += c_j * a_i` over the windows' units, and `b_j += c_j` for the bias.
pub fn learn<const N: usize, const D: usize>(w: &mut [f32], units: usize, wins: &[Window<D>], c: [f32; N]) {
    learn_with(Portable, w, units, wins, c)
}

/// `learn` with the row loops of `kernel`, which gives the same bits.
#[inline(always)]
pub fn learn_with<K: Kernel, const N: usize, const D: usize>(
    kernel: K,
    w: &mut [f32],
    units: usize,
    wins: &[Window<D>],
    c: [f32; N],
) {
    for win in wins {
        let cf = kernel.outer(c, &win.d[D - 1].f);
        if win.inside(N, w.len()) {
            win.for_each_group(&mut ScatterRows::<K, N, true> { w: &mut *w, cf, kernel });
        } else {
            win.for_each_group(&mut ScatterRows::<K, N, false> { w: &mut *w, cf, kernel });
        }
    }
    let b = &mut w[units * N..units * N + N];
    for j in 0..N {
        b[j] += c[j];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exp2_matches_libm() {
        let mut worst = 0.0f64;
        for k in 0..=200_000 {
            let x = -60.0 + 100.0 * k as f32 / 200_000.0;
            let want = (x as f64).exp2();
            worst = worst.max(((exp2(x) as f64 - want) / want).abs());
        }
        assert!(worst < 2.5e-7, "worst relative error {worst}");
        assert_eq!(exp2(0.0), 1.0);
        assert_eq!(exp2(-1.0), 0.5);
        assert_eq!(exp2(-24.0), 2f32.powi(-24));
        assert_eq!(exp2(20.0), 2f32.powi(20));
        assert_eq!(exp2(-200.0), 0.0);
    }

    /// `shaders/rbf.wgsl`'s floor of `x + 0.5` in `rbf_exp2`: by integer conversions.
    fn shader_round(x: f32) -> i32 {
        let t = x + 0.5;
        t as i32 - (t < (t as i32) as f32) as i32
    }

    /// `shaders/rbf.wgsl`'s `rbf_exp2`, operation for operation (its early return too).
    fn shader_exp2(x: f32) -> f32 {
        if x < -126.0 {
            return 0.0;
        }
        let [c0, c1, c2, c3, c4, c5] = EXP2_POLY;
        let n = shader_round(x);
        let f = x - n as f32;
        let p = ((((c0 * f + c1) * f + c2) * f + c3) * f + c4) * f + c5;
        (1.0 + f * p) * f32::from_bits(((n + 127) as u32) << 23)
    }

    /// `shaders/rbf.wgsl`'s `dim`, operation for operation (its start by `min(u32(c), n - WIN)`).
    fn shader_dim(x: f32, lo: f32, hi: f32, n: u32) -> Dim {
        let exp2 = shader_exp2;
        let h = (hi - lo) / (n - 1) as f32;
        let u = ((x - lo) / h).clamp(0.0, (n - 1) as f32);
        let c = u + 0.5 - (WIN / 2) as f32;
        let start = if c > 0.0 { (c as u32).min(n - WIN as u32) } else { 0 };
        let z0 = u - start as f32;
        let mut d = Dim { start, f: [0.0; WIN] };
        d.f[0] = exp2(-4.0 * z0 * z0);
        let mut r = exp2(8.0 * z0 - 4.0);
        for i in 1..WIN {
            d.f[i] = d.f[i - 1] * r;
            r *= 1.0 / 256.0;
        }
        d
    }

    #[test]
    fn codes_are_the_shaders_bit_for_bit() {
        // Every grid the paper uses, inputs across and beyond each range, through the batched
        // `dims` (twelve lanes, as the predictors') and one at a time.
        for (lo, hi, n) in
            [(-7.0f32, 7.0f32, 7u32), (0.0, 180.0, 7), (-7.0, 7.0, 35), (-25.0, 25.0, 35), (-1.0, 1.0, 5)]
        {
            for k in 0..20_000 {
                let x: [f32; 12] =
                    std::array::from_fn(|j| lo - 1.0 + (hi - lo + 2.0) * (12 * k + j) as f32 / 240_000.0);
                let batch = dims(x, [lo; 12], [hi; 12], [n; 12]);
                for j in 0..12 {
                    let want = shader_dim(x[j], lo, hi, n);
                    assert_eq!(batch[j].start, want.start, "x {} on [{lo}, {hi}] x {n}", x[j]);
                    assert_eq!(batch[j].f.map(f32::to_bits), want.f.map(f32::to_bits), "x {}", x[j]);
                    assert_eq!(dim(x[j], lo, hi, n), batch[j]);
                }
            }
        }
        // The exponents themselves, over the step's range [-64, 28] at a step of 2^-12 (every
        // integer and half-integer, where the floor changes, included) and below -126.
        for i in -(130 << 12)..=(28 << 12) {
            let x = i as f32 / 4096.0;
            let (n, nf) = floor_small(x + 0.5);
            assert_eq!((n, nf), (shader_round(x), shader_round(x) as f32), "{x}");
            assert_eq!(exp2(x).to_bits(), shader_exp2(x).to_bits(), "{x}");
        }
        assert_eq!(floor_small(-0.5), (-1, -1.0));
        assert_eq!(floor_small(f32::from_bits(0.5f32.to_bits() - 1)), (0, 0.0));
        assert_eq!(floor_small(-1e-30), (-1, -1.0));
        assert_eq!(floor_small(4_194_303.5), (4_194_303, 4_194_303.0));
    }

    #[test]
    fn overlap_is_the_shaders_sum_over_the_shared_units_bit_for_bit() {
        // `shaders/rbf.wgsl`'s `dim_dot` adds only the units both windows cover; `overlap`
        // adds +0 for the others. b's starts from 6 below a's to 6 above (clamped at 0),
        // factors from the codes.
        let dim_dot = |da: &Dim, db: &Dim| {
            let (lo, hi) = (da.start.max(db.start), (da.start + WIN as u32).min(db.start + WIN as u32));
            (lo..hi).fold(0.0f32, |dot, i| dot + da.f[(i - da.start) as usize] * db.f[(i - db.start) as usize])
        };
        let mut shared = 0;
        for k in 0..8_281u32 {
            let x = |j: u32| -7.0 + 14.0 * ((k * 7 + j * 13) % 1000) as f32 / 999.0;
            let at = |j: u32, start: u32| Dim { start, ..dim(x(j), -7.0, 7.0, 35) };
            let (s0, s1) = (6 + k % 7, 6 + k / 7 % 7);
            let (t0, t1) = ((s0 + k / 49 % 13).saturating_sub(6), (s1 + k / 637 % 13).saturating_sub(6));
            let (a, b) = (Window::grid2(0, 35, at(0, s0), at(1, s1)), Window::grid2(0, 35, at(2, t0), at(3, t1)));
            let want = dim_dot(&a.d[0], &b.d[0]) * dim_dot(&a.d[1], &b.d[1]);
            assert_eq!(overlap(&a, &b).to_bits(), want.to_bits(), "{a:?} {b:?}");
            shared += (want > 0.0) as u32;
        }
        assert!(shared > 1_500, "only {shared} pairs of windows share units");
    }

    #[test]
    fn half_way_between_preferred_values_gives_half() {
        // 7 values on [-7, 7]: spacing 14/6; half-way between the 3rd and 4th.
        let h = 14.0 / 6.0;
        let d = dim(-7.0 + 2.5 * h, -7.0, 7.0, 7);
        let i = (2 - d.start) as usize;
        assert!((d.f[i] - 0.5).abs() < 1e-6 && (d.f[i + 1] - 0.5).abs() < 1e-6, "{d:?}");
    }

    #[test]
    fn on_a_preferred_value_gives_one_and_window_is_centred() {
        let d = dim(90.0, 0.0, 180.0, 7);
        assert_eq!(d.start, 1);
        assert_eq!(d.f[2], 1.0);
        assert!((d.f[1] - 2f32.powi(-4)).abs() < 1e-9 && (d.f[0] - 2f32.powi(-16)).abs() < 1e-12);
        // At the range's edge the window shifts inwards.
        let e = dim(0.0, 0.0, 180.0, 7);
        assert_eq!(e.start, 0);
        assert_eq!(e.f[0], 1.0);
        let e = dim(180.0, 0.0, 180.0, 7);
        assert_eq!((e.start, e.f[4]), (2, 1.0));
    }

    #[test]
    fn skipped_factors_are_below_single_precision() {
        // Every preferred value outside the window has a factor below 2^-25; inside, the
        // factors match the exact code (in f64) to single precision.
        for k in 0..1000 {
            let x = -7.0 + 14.0 * k as f32 / 999.0;
            let d = dim(x, -7.0, 7.0, 35);
            // The input as the code sees it: u = (x - lo) / h in f32.
            let u = (x + 7.0) / (14.0f32 / 34.0);
            for j in 0..35u32 {
                let z = u as f64 - j as f64;
                let full = (-4.0 * z * z).exp2();
                if j < d.start || j >= d.start + WIN as u32 {
                    assert!(full <= 2f64.powi(-25), "x {x} j {j} f {full}");
                } else {
                    let got = d.f[(j - d.start) as usize] as f64;
                    assert!((got - full).abs() < 2e-6 * full + 1e-7, "x {x} j {j}: {got} vs {full}");
                }
            }
        }
    }

    #[test]
    fn overlap_is_the_change_a_learning_step_makes() {
        let n = 7;
        let a = Window::grid4(
            0,
            n,
            [dim(40.0, 0.0, 180.0, n), dim(100.0, 0.0, 180.0, n), dim(1.0, -7.0, 7.0, n), dim(-3.0, -7.0, 7.0, n)],
        );
        let b = Window::grid4(
            0,
            n,
            [dim(55.0, 0.0, 180.0, n), dim(90.0, 0.0, 180.0, n), dim(2.5, -7.0, 7.0, n), dim(-1.0, -7.0, 7.0, n)],
        );
        let units = 2 * 7usize.pow(4);
        let mut w = vec![0.0f32; (units + 1) * 2];
        let before = eval::<2, 4>(&w, units, &[b]);
        learn::<2, 4>(&mut w, units, &[a], [0.5, -2.0]);
        let after = eval::<2, 4>(&w, units, &[b]);
        let k = overlap(&a, &b) + 1.0; // + 1 for the bias
        assert!(k > 1.01);
        for j in 0..2 {
            let c = [0.5, -2.0][j];
            assert!((after[j] - before[j] - c * k).abs() < 1e-5, "{j}: {} vs {}", after[j] - before[j], c * k);
        }
        // Different touch halves share no unit.
        let c = Window::<4> { base: 2401, ..a };
        assert_eq!(overlap(&a, &c), 0.0);
    }

    #[test]
    fn a_4d_window_is_inside_exactly_the_weights_that_hold_its_last_unit() {
        // Every start at its grid's end, in the touch-1 half: the window's last unit is the
        // grid's last, 2 * 7^4 - 1, so 2 * 7^4 units of 4 floats hold it and one float less
        // does not. A 2-D window is never taken as inside (its one group checks itself).
        let n = 7;
        let end = dim(180.0, 0.0, 180.0, n);
        assert_eq!(end.start, n - WIN as u32);
        let win = Window::grid4(n * n * n * n, n, [end; 4]);
        let floats = 2 * 7usize.pow(4) * 4;
        assert!(win.inside(4, floats));
        assert!(!win.inside(4, floats - 1));
        let first = Window::grid4(0, n, [dim(0.0, 0.0, 180.0, n); 4]);
        assert!(first.inside(4, 1601 * 4) && !first.inside(4, 1601 * 4 - 1)); // last unit 4 * (343 + 49 + 7 + 1)
        assert!(!Window::grid2(0, n, end, end).inside(1, 1 << 20));
        // A window past the weights is read through the checked path, which refuses it.
        let w = vec![0.0f32; floats - 4];
        assert!(std::panic::catch_unwind(|| eval::<4, 4>(&w, 0, &[win])).is_err());
    }

    #[test]
    fn window_product_matches_dense_code() {
        let n = 7;
        let d = [dim(33.0, 0.0, 180.0, n), dim(121.0, 0.0, 180.0, n), dim(-2.2, -7.0, 7.0, n), dim(6.5, -7.0, 7.0, n)];
        let win = Window::grid4(n * n * n * n, n, d);
        let mut dense = vec![0.0f32; 2 * (n * n * n * n) as usize + 1];
        win.for_each(|u, a| dense[u] += a);
        let lo = [0.0, 0.0, -7.0, -7.0];
        let hi = [180.0, 180.0, 7.0, 7.0];
        let x = [33.0f32, 121.0, -2.2, 6.5];
        for u in 0..(n * n * n * n) as usize {
            let idx = [u / 343, u / 49 % 7, u / 7 % 7, u % 7];
            let mut a = 1.0f32;
            for k in 0..4 {
                let h = (hi[k] - lo[k]) / 6.0;
                let z = (x[k] - (lo[k] + idx[k] as f32 * h)) / h;
                a *= (-4.0 * z * z).exp2();
            }
            assert_eq!(dense[u], 0.0, "touch-0 half must be exactly zero");
            let got = dense[u + 2401];
            assert!((got - a).abs() <= 1e-6 * a + 6.0e-8, "unit {u}: {got} vs {a}");
        }
    }
}
