//! The row loops of the RBF read-outs and updates (`rbf::eval`, `rbf::learn`), once per
//! instruction set (docs/cpu.md). `model::simd` compiles the step with each of them.
//!
//! The step's hot loops are the rows of `rbf::eval` and `rbf::learn`: `WIN` units × `N`
//! read-outs of contiguous weights, `acc += a * row` or `row += a * c`. `Kernel` is those
//! two loops; `Portable` writes them as plain Rust, `Avx2` and `Avx512` with `std::arch`
//! vectors over a row (a 20-float arm row is 16 + 4 lanes in AVX-512, 8 + 8 + 4 in AVX2).
//! Every lane is one element doing the same multiply and add as the plain loop, rows in the
//! same order, no FMA and no reduction across lanes: every path gives the same bits.

use crate::records::WIN;

/// The longest row: `WIN` units × 4 read-outs (the arm).
pub const MAX_ROW: usize = WIN * 4;

/// The row loops of `rbf::eval` and `rbf::learn`. `w` holds `WIN` rows: row `r` is the
/// `WIN * N` floats from `first + r * stride`, and `a_r = scale * f[r]` its coefficient. A row's values
/// (sums or coefficients) are held in `Row`, the kernel's registers, across all the row
/// groups of a window.
pub trait Kernel: Copy {
    type Row: Copy;
    /// The `WIN * N` floats of `x`, in registers.
    fn load<const N: usize>(self, x: &[[f32; N]; WIN]) -> Self::Row;
    /// Back from registers.
    fn store<const N: usize>(self, v: Self::Row, x: &mut [[f32; N]; WIN]);
    /// The coefficients of a window's rows, `c_j * last_i` at `i * N + j` (unit i, read-out
    /// j): `rbf::learn`'s, formed where the kernel holds rows. Built as an array here; the
    /// vector kernels form them in registers, since a wide load of narrow stores just made
    /// cannot be forwarded and waits for them.
    #[inline(always)]
    fn outer<const N: usize>(self, c: [f32; N], last: &[f32; WIN]) -> Self::Row {
        let mut cf = [[0.0f32; N]; WIN];
        for i in 0..WIN {
            for j in 0..N {
                cf[i][j] = c[j] * last[i];
            }
        }
        self.load(&cf)
    }
    /// `out[j] += last_i * sums[i * N + j]`, i = 0, 1, .. in turn, j within each i: a
    /// window's read-outs from its row sums (`rbf::eval`).
    #[inline(always)]
    fn add_last<const N: usize>(self, sums: Self::Row, last: &[f32; WIN], out: &mut [f32; N]) {
        let mut acc = [[0.0f32; N]; WIN];
        self.store(sums, &mut acc);
        for i in 0..WIN {
            for j in 0..N {
                out[j] += last[i] * acc[i][j];
            }
        }
    }
    /// `acc += a_r * row_r`, r = 0, 1, .. in turn.
    fn add_rows<const N: usize>(
        self,
        acc: &mut Self::Row,
        w: &[f32],
        first: usize,
        stride: usize,
        scale: f32,
        f: &[f32; WIN],
    );
    /// `row_r += a_r * c`.
    fn scatter_rows<const N: usize>(
        self,
        c: &Self::Row,
        w: &mut [f32],
        first: usize,
        stride: usize,
        scale: f32,
        f: &[f32; WIN],
    );
    /// `sum_i a[i] * b[i - shift]` for i = 0, 1, .. in turn from 0, with 0 for b's factor
    /// where `i - shift` (wrapping) is not below `WIN`: one dimension's dot product in
    /// `rbf::overlap`, `shift` the difference of the two windows' starts.
    #[inline(always)]
    fn dot_shifted(self, a: &[f32; WIN], b: &[f32; WIN], shift: usize) -> f32 {
        let mut dot = 0.0f32;
        for i in 0..WIN {
            // b's position wraps below 0 to far above WIN, so that one unsigned compare,
            // `get`'s bound check, both selects and guards the load.
            let fb = b.get(i.wrapping_sub(shift)).copied().unwrap_or(0.0);
            dot += a[i] * fb;
        }
        dot
    }
    /// `a / b` as the step divides in `rbf::dims`: correctly rounded on every CPU path; the
    /// GPU-like reference (`backend::gpu_like`) divides within Vulkan's 2.5 ulp instead.
    #[inline(always)]
    fn div(self, a: f32, b: f32) -> f32 {
        a / b
    }
    /// `[sin x, cos x]` of the hand position: glibc's bits (`libm::sincosf`, inlined) on every
    /// CPU path; a shader computes `transcendental::sin_cos`, which the GPU-like reference
    /// stands in for.
    #[inline(always)]
    fn sin_cos(self, x: f32) -> [f32; 2] {
        crate::model::libm::sincosf(x)
    }
    /// `a * b + c` where a shader's compiler may contract it: two roundings on every CPU path.
    #[inline(always)]
    fn madd(self, a: f32, b: f32, c: f32) -> f32 {
        a * b + c
    }
    /// The logistic function of the actors and predictors (`agent::sigmoid`), with glibc's
    /// `expf` bits (`libm::expf`, inlined); a shader computes it with `transcendental::exp`.
    #[inline(always)]
    fn sigmoid(self, x: f32) -> f32 {
        1.0 / (1.0 + crate::model::libm::expf(-x))
    }
}

/// The reference: plain loops (which the compiler may vectorise for the target's baseline).
#[derive(Clone, Copy, Debug)]
pub struct Portable;

impl Kernel for Portable {
    type Row = [f32; MAX_ROW];

    #[inline(always)]
    fn load<const N: usize>(self, x: &[[f32; N]; WIN]) -> Self::Row {
        let mut v = [0.0; MAX_ROW];
        v[..WIN * N].copy_from_slice(x.as_flattened());
        v
    }

    #[inline(always)]
    fn store<const N: usize>(self, v: Self::Row, x: &mut [[f32; N]; WIN]) {
        x.as_flattened_mut().copy_from_slice(&v[..WIN * N]);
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
        let span = &w[first..first + (WIN - 1) * stride + len];
        for (r, &fr) in f.iter().enumerate() {
            let ar = scale * fr;
            let row = &span[r * stride..r * stride + len];
            for k in 0..len {
                acc[k] += ar * row[k];
            }
        }
    }

    #[inline(always)]
    fn scatter_rows<const N: usize>(
        self,
        c: &Self::Row,
        w: &mut [f32],
        first: usize,
        stride: usize,
        scale: f32,
        f: &[f32; WIN],
    ) {
        let len = WIN * N;
        let span = &mut w[first..first + (WIN - 1) * stride + len];
        for (r, &fr) in f.iter().enumerate() {
            let ar = scale * fr;
            let row = &mut span[r * stride..r * stride + len];
            for k in 0..len {
                row[k] += ar * c[k];
            }
        }
    }
}

#[cfg(target_arch = "x86_64")]
pub use x86::{Avx2, Avx512};

#[cfg(target_arch = "x86_64")]
mod x86;
