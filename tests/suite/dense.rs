//! The windowed population codes against a dense reference: every network's `eval` and
//! `learn` (`src/model/rbf.rs`), which visit only the 5 preferred values per dimension
//! nearest the input, against faer's dense matrix-vector products over the full grids with
//! the exact (f64) Gaussian code of paper §2.3, on random inputs and weights.

use cumulearn::experiment::config::Config;
use cumulearn::model::agent::{self, ARM_OUT, EYE_OUT, PRED_OUT};
use cumulearn::model::rbf::{self, Window};
use cumulearn::records::{Params, CONDITION_INTRINSIC};
use faer::{Col, Mat};

/// A small deterministic generator (xorshift64*) for the random inputs and weights.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
}

/// One dimension of a grid: n preferred values spread over [lo, hi].
#[derive(Clone, Copy)]
struct Axis {
    lo: f64,
    hi: f64,
    n: usize,
}

impl Axis {
    /// The exact code of `x` at preferred value `i`: 2^(-(2 d / h)^2), the input clamped to the range.
    fn factor(&self, x: f64, i: usize) -> f64 {
        let h = (self.hi - self.lo) / (self.n - 1) as f64;
        let x = x.clamp(self.lo, self.hi);
        let d = x - (self.lo + i as f64 * h);
        (-(2.0 * d / h).powi(2)).exp2()
    }
}

/// The dense activation of a product grid at `base` (row-major over `axes`) for input `x`.
fn dense_grid(a: &mut [f64], base: usize, axes: &[Axis], x: &[f32]) {
    let count: usize = axes.iter().map(|ax| ax.n).product();
    for k in 0..count {
        let (mut rest, mut act) = (k, 1.0);
        for (d, ax) in axes.iter().enumerate().rev() {
            act *= ax.factor(x[d] as f64, rest % ax.n);
            rest /= ax.n;
        }
        a[base + k] += act;
    }
}

/// A network's windows and the dense activation they stand for (units, then 1 for the bias).
struct Case<const D: usize> {
    windows: Vec<Window<D>>,
    dense: Col<f64>,
}

/// `eval` and `learn` of one network (`N` read-outs) against the dense products.
fn check<const N: usize, const D: usize>(name: &str, units: usize, case: &Case<D>, rng: &mut Rng) {
    let w: Vec<f32> = (0..(units + 1) * N).map(|_| rng.uniform(-1.0, 1.0) as f32).collect();
    let dense_w = Mat::<f64>::from_fn(units + 1, N, |u, j| w[u * N + j] as f64);
    let want = dense_w.transpose() * &case.dense;
    let got: [f32; N] = rbf::eval(&w, units, &case.windows);
    // The skipped factors are below 2^-25 of the nearest's; each kept factor is within 2e-6
    // (relative) of the exact code (rbf's own test), so an activation, a product of D of them,
    // is within 2e-6 D; a read-out sums at most 2 x 125 of them times weights of size <= 1.
    // A unit at a wrong index would be off by the size of a weight.
    let tol = 2e-6 * D as f64 * case.windows.len() as f64 * 5f64.powi(D as i32);
    for j in 0..N {
        let err = (got[j] as f64 - want[j]).abs();
        assert!(err < tol, "{name}: read-out {j}: windowed {} vs dense {} ({err:e})", got[j], want[j]);
    }

    let c: [f32; N] = std::array::from_fn(|_| rng.uniform(-2.0, 2.0) as f32);
    let dense_c = Col::<f64>::from_fn(N, |j| c[j] as f64);
    let want = &dense_w + &case.dense * dense_c.transpose();
    let mut learned = w.clone();
    rbf::learn(&mut learned, units, &case.windows, c);
    let mut worst = 0.0f64;
    for u in 0..=units {
        for j in 0..N {
            worst = worst.max((learned[u * N + j] as f64 - want[(u, j)]).abs());
        }
    }
    // Per weight: one activation (within 2e-6 D) times |c| <= 2, plus f32 rounding.
    assert!(worst < 2e-6 * D as f64 * 2.0 + 5e-7, "{name}: learn differs from the dense outer product by {worst:e}");
    // The update reached the units it should: some weight moved by more than 0.5 |c|.
    let moved = learned.iter().zip(&w).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
    assert!(moved > 0.5 * c.iter().map(|x| x.abs()).fold(0.0, f32::max), "{name}: learn moved nothing");
}

#[test]
fn windowed_codes_match_dense_products_on_every_network() {
    let config = Config::paper();
    let g = config.grids;
    let p: Params = config.params(CONDITION_INTRINSIC, 1);
    let r = 0.5 * p.world.retina as f64;
    let (jl, jh) = (p.world.joint_min as f64, p.world.joint_max as f64);
    let m = p.agent.displacement_range as f64;
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    for trial in 0..20 {
        let touch = trial % 2;
        // Inputs over the range and a little beyond (clamped to its ends).
        let on = |rng: &mut Rng, lo: f64, hi: f64| rng.uniform(lo - 0.1 * (hi - lo), hi + 0.1 * (hi - lo)) as f32;

        let eye_in: [f32; 4] = std::array::from_fn(|_| on(&mut rng, -r, r));
        let (n, half) = (g.eye_grid as usize, (g.eye_grid * g.eye_grid) as usize);
        let axis = Axis { lo: -r, hi: r, n };
        let mut a = vec![0.0; g.eye_units() + 1];
        for k in 0..2 {
            dense_grid(&mut a, k * 2 * half + touch as usize * half, &[axis, axis], &eye_in[2 * k..2 * k + 2]);
        }
        a[g.eye_units()] = 1.0;
        let eye = Case {
            windows: agent::eye_windows(&p, &g, eye_in, touch).to_vec(),
            dense: Col::from_fn(a.len(), |i| a[i]),
        };
        check::<EYE_OUT, 2>("eye", g.eye_units(), &eye, &mut rng);

        let arm_in = [on(&mut rng, jl, jh), on(&mut rng, jl, jh), on(&mut rng, -r, r), on(&mut rng, -r, r)];
        let n = g.arm_grid as usize;
        let (joint, retina) = (Axis { lo: jl, hi: jh, n }, Axis { lo: -r, hi: r, n });
        let mut a = vec![0.0; g.arm_units() + 1];
        dense_grid(&mut a, touch as usize * n.pow(4), &[joint, joint, retina, retina], &arm_in);
        a[g.arm_units()] = 1.0;
        let arm =
            Case { windows: vec![agent::arm_window(&p, &g, arm_in, touch)], dense: Col::from_fn(a.len(), |i| a[i]) };
        check::<ARM_OUT, 4>("arm", g.arm_units(), &arm, &mut rng);

        let pred_in = [on(&mut rng, -r, r), on(&mut rng, -m, m), on(&mut rng, -r, r), on(&mut rng, -m, m)];
        let n = g.predictor_grid as usize;
        let (pos, disp) = (Axis { lo: -r, hi: r, n }, Axis { lo: -m, hi: m, n });
        let mut a = vec![0.0; g.pred_units() + 1];
        for k in 0..2 {
            dense_grid(&mut a, k * n * n, &[pos, disp], &pred_in[2 * k..2 * k + 2]);
        }
        a[g.pred_units()] = 1.0;
        let pred =
            Case { windows: agent::pred_windows(&p, &g, pred_in).to_vec(), dense: Col::from_fn(a.len(), |i| a[i]) };
        check::<PRED_OUT, 2>("predictor", g.pred_units(), &pred, &mut rng);
    }
}
