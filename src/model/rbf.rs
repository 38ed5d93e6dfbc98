//! Gaussian population codes over product grids (paper §2.3, model-spec §1), evaluated only
//! where they are not zero in single precision. Mirrored in `shaders/agent.wgsl`.
//!
//! Per dimension the factor is `2^(-(2 d / h)^2)` (0.5 half-way between preferred values);
//! a unit's activation is the product over its dimensions. A factor below 2^-24 (|d| beyond
//! sqrt(6) spacings) is below f32 resolution next to the nearest unit's factor (>= 0.5) and is
//! skipped, which leaves at most `WIN` preferred values per dimension.

/// Most preferred values per dimension whose factor is at least 2^-24.
pub const WIN: usize = 5;
/// sqrt(6): at this many spacings the factor is exactly 2^-24.
pub const REACH: f32 = 2.449_489_8;

/// The nonzero part of one dimension's code: factors of preferred values start..start+len.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Dim {
    pub start: u32,
    pub len: u32,
    pub f: [f32; WIN],
}

impl Dim {
    /// A dimension that is not there (factor 1 at index 0): lets 2-D grids use the 4-D loops.
    pub const UNIT: Dim = Dim { start: 0, len: 1, f: [1.0, 0.0, 0.0, 0.0, 0.0] };
}

/// The code of `x` on `n` preferred values spread uniformly over [lo, hi].
pub fn dim(x: f32, lo: f32, hi: f32, n: u32) -> Dim {
    let h = (hi - lo) / (n - 1) as f32;
    let u = (x - lo) / h;
    let k0 = (u - REACH).ceil().max(0.0);
    let k1 = (u + REACH).floor().min((n - 1) as f32);
    let mut d = Dim { start: k0 as u32, len: 0, f: [0.0; WIN] };
    if k1 < k0 {
        return d;
    }
    d.len = (k1 - k0) as u32 + 1;
    for i in 0..d.len as usize {
        let z = u - (k0 + i as f32);
        d.f[i] = (-4.0 * z * z).exp2();
    }
    d
}

/// A product window: unit index = base + sum_d (d.start + i_d) * stride_d.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Window {
    pub base: u32,
    pub stride: [u32; 4],
    pub d: [Dim; 4],
}

impl Window {
    /// A 2-D grid (n × n, row-major) at `base`.
    pub fn grid2(base: u32, n: u32, a: Dim, b: Dim) -> Self {
        Window { base, stride: [0, 0, n, 1], d: [Dim::UNIT, Dim::UNIT, a, b] }
    }

    /// A 4-D grid (n^4, row-major) at `base`.
    pub fn grid4(base: u32, n: u32, d: [Dim; 4]) -> Self {
        Window { base, stride: [n * n * n, n * n, n, 1], d }
    }

    /// Calls `f(unit, activation)` for every unit in the window.
    #[inline(always)]
    pub fn for_each(&self, mut f: impl FnMut(usize, f32)) {
        let [d0, d1, d2, d3] = &self.d;
        for i0 in 0..d0.len {
            let a0 = d0.f[i0 as usize];
            let u0 = self.base + (d0.start + i0) * self.stride[0];
            for i1 in 0..d1.len {
                let a1 = a0 * d1.f[i1 as usize];
                let u1 = u0 + (d1.start + i1) * self.stride[1];
                for i2 in 0..d2.len {
                    let a2 = a1 * d2.f[i2 as usize];
                    let u2 = u1 + (d2.start + i2) * self.stride[2];
                    for i3 in 0..d3.len {
                        f((u2 + d3.start + i3) as usize, a2 * d3.f[i3 as usize]);
                    }
                }
            }
        }
    }
}

/// `sum_i a_i b_i` over the units two windows share: the change of a read-out at `b` after a
/// learning step at `a`. The code is a product, so this is a product of 1-D dot products.
pub fn overlap(a: &Window, b: &Window) -> f32 {
    if a.base != b.base {
        return 0.0;
    }
    let mut k = 1.0f32;
    for (da, db) in a.d.iter().zip(&b.d) {
        let lo = da.start.max(db.start);
        let hi = (da.start + da.len).min(db.start + db.len);
        let mut dot = 0.0f32;
        for i in lo..hi {
            dot += da.f[(i - da.start) as usize] * db.f[(i - db.start) as usize];
        }
        k *= dot;
    }
    k
}

/// `N` linear read-outs of the windows' units plus a bias (stored as unit `units`):
/// weights are unit-major, `N` per unit.
pub fn eval<const N: usize>(w: &[f32], units: usize, wins: &[Window]) -> [f32; N] {
    let mut acc = [0.0f32; N];
    acc.copy_from_slice(&w[units * N..units * N + N]);
    for win in wins {
        win.for_each(|u, a| {
            let wu = &w[u * N..u * N + N];
            for j in 0..N {
                acc[j] += a * wu[j];
            }
        });
    }
    acc
}

/// `w_ji += c_j * a_i` over the windows' units, and `b_j += c_j` for the bias.
pub fn learn<const N: usize>(w: &mut [f32], units: usize, wins: &[Window], c: [f32; N]) {
    for win in wins {
        win.for_each(|u, a| {
            let wu = &mut w[u * N..u * N + N];
            for j in 0..N {
                wu[j] += c[j] * a;
            }
        });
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
    fn half_way_between_preferred_values_gives_half() {
        // 7 values on [-7, 7]: spacing 14/6; half-way between the 3rd and 4th.
        let h = 14.0 / 6.0;
        let d = dim(-7.0 + 2.5 * h, -7.0, 7.0, 7);
        let i = (2 - d.start) as usize;
        assert!((d.f[i] - 0.5).abs() < 1e-6 && (d.f[i + 1] - 0.5).abs() < 1e-6, "{d:?}");
    }

    #[test]
    fn on_a_preferred_value_gives_one_and_window_is_five() {
        let d = dim(90.0, 0.0, 180.0, 7);
        assert_eq!((d.start, d.len), (1, 5));
        assert_eq!(d.f[2], 1.0);
        assert!((d.f[1] - 2f32.powi(-4)).abs() < 1e-9 && (d.f[0] - 2f32.powi(-16)).abs() < 1e-12);
        // At the range's edge only the inner side remains.
        let e = dim(0.0, 0.0, 180.0, 7);
        assert_eq!((e.start, e.len), (0, 3));
    }

    #[test]
    fn skipped_factors_are_below_single_precision() {
        // Every preferred value outside the window has a factor below 2^-24.
        for k in 0..1000 {
            let x = -8.0 + 16.0 * k as f32 / 999.0;
            let d = dim(x, -7.0, 7.0, 35);
            let h = 14.0 / 34.0;
            for j in 0..35u32 {
                let z = (x - (-7.0 + j as f32 * h)) / h;
                let full = (-4.0 * z * z).exp2();
                if j < d.start || j >= d.start + d.len {
                    assert!(full <= 2f32.powi(-24) * 1.0001, "x {x} j {j} f {full}");
                }
            }
        }
    }

    #[test]
    fn overlap_is_the_change_a_learning_step_makes() {
        let n = 7;
        let a = Window::grid4(0, n, [dim(40.0, 0.0, 180.0, n), dim(100.0, 0.0, 180.0, n), dim(1.0, -7.0, 7.0, n), dim(-3.0, -7.0, 7.0, n)]);
        let b = Window::grid4(0, n, [dim(55.0, 0.0, 180.0, n), dim(90.0, 0.0, 180.0, n), dim(2.5, -7.0, 7.0, n), dim(-1.0, -7.0, 7.0, n)]);
        let units = 2 * 7usize.pow(4);
        let mut w = vec![0.0f32; (units + 1) * 2];
        let before = eval::<2>(&w, units, &[b]);
        learn::<2>(&mut w, units, &[a], [0.5, -2.0]);
        let after = eval::<2>(&w, units, &[b]);
        let k = overlap(&a, &b) + 1.0; // + 1 for the bias
        assert!(k > 1.01);
        for j in 0..2 {
            let c = [0.5, -2.0][j];
            assert!((after[j] - before[j] - c * k).abs() < 1e-5, "{j}: {} vs {}", after[j] - before[j], c * k);
        }
        // Different touch halves share no unit.
        let c = Window { base: 2401, ..a };
        assert_eq!(overlap(&a, &c), 0.0);
    }

    #[test]
    fn window_product_matches_dense_code() {
        let n = 7;
        let d = [dim(33.0, 0.0, 180.0, n), dim(121.0, 0.0, 180.0, n), dim(-2.2, -7.0, 7.0, n), dim(6.5, -7.0, 7.0, n)];
        let win = Window::grid4(n * n * n * n, n, d);
        let mut dense = vec![0.0f32; 2 * (n * n * n * n) as usize];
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
