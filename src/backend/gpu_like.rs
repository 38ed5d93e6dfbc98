//! The CPU reference with the arithmetic a conformant Vulkan device may do instead of
//! Rust's, for testing the tolerances of `check` without a GPU (`tests/gpu_like.rs`): the
//! row loops of `rbf::eval` and `rbf::learn` as fused multiply-adds (`Fused`, where a driver
//! may contract `acc + a * row`), and after every step each carried float of the world's
//! state moved by a few ulp within what Vulkan allows the operation that made it (sigmoid
//! outputs by the bound of `exp` and the division, other read-outs, commands, positions and
//! error averages by a couple of ulp for a contracted multiply-add), deterministically per
//! world, trial and step; and `dim`'s two divisions (`Kernel::div`) within 2 ulp of the
//! quotient. Not covered: `cos`/`sin` inside a step (the hand position), whose last bits the
//! step uses before the state is stored.
//! Test-only: the plain CPU backend never runs this.

use super::Backend;
use crate::model::kernel::{Kernel, Portable, MAX_ROW};
use crate::model::step::{self, Nets, PrevWindows};
use crate::records::{BlockMetrics, BlockSpec, Grids, Params, WorldState, WIN};
use crate::Result;
use rayon::prelude::*;

/// The row loops with one rounding per multiply-add.
#[derive(Clone, Copy, Debug)]
pub struct Fused;

impl Kernel for Fused {
    type Row = [f32; MAX_ROW];

    // Rows in registers as the reference holds them; only the multiply-adds differ.
    fn load<const N: usize>(self, x: &[[f32; N]; WIN]) -> Self::Row {
        Portable.load(x)
    }

    fn store<const N: usize>(self, v: Self::Row, x: &mut [[f32; N]; WIN]) {
        Portable.store(v, x)
    }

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
        for (r, &fr) in f.iter().enumerate() {
            let ar = scale * fr;
            let row = &w[first + r * stride..first + r * stride + len];
            for k in 0..len {
                acc[k] = ar.mul_add(row[k], acc[k]);
            }
        }
    }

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
        for (r, &fr) in f.iter().enumerate() {
            let ar = scale * fr;
            let row = &mut w[first + r * stride..first + r * stride + len];
            for k in 0..len {
                row[k] = ar.mul_add(c[k], row[k]);
            }
        }
    }

    /// Within 2 ulp of the quotient (Vulkan allows 2.5), by a key of the operands.
    fn div(self, a: f32, b: f32) -> f32 {
        nudge(a / b, 2, ((a.to_bits() as u64) << 32) | b.to_bits() as u64)
    }
}

/// `x` moved by an offset in [-ulps, ulps] ulp chosen by `key` (zero stays zero).
fn nudge(x: f32, ulps: u32, key: u64) -> f32 {
    if x == 0.0 || !x.is_finite() || ulps == 0 {
        return x;
    }
    let h = splitmix(key);
    let off = (h % (2 * ulps as u64 + 1)) as i64 - ulps as i64;
    let bits = x.to_bits() as i64 + if x > 0.0 { off } else { -off };
    let y = f32::from_bits(bits.clamp(0, u32::MAX as i64) as u32);
    if y.is_finite() && y.signum() == x.signum() {
        y
    } else {
        x
    }
}

fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// Vulkan's bound for `1 / (1 + exp(-t))` at an output `o`, in ulp: exp within 3 + 2|t|, the
/// add 1, the division 2.5, a contracted argument |t|, with a factor 2 for ulp counts.
fn sigmoid_ulps(o: f32) -> u32 {
    let t = if o > 0.0 && o < 1.0 { (o / (1.0 - o)).ln().abs() } else { 20.0 };
    (2.0 * (3.0 + 2.0 * t + 1.0 + 2.5 + t + 1.0)).ceil() as u32
}

/// Moves the carried floats of `s` (see the module header).
fn perturb(s: &mut WorldState, seed: u32) {
    let base = ((seed as u64) << 40) ^ ((s.trial as u64) << 20) ^ s.step as u64;
    let mut k = 0u64;
    let mut next = || {
        k += 1;
        base.wrapping_mul(0x1000_0000_01b3) ^ k
    };
    for o in s.eye_o.iter_mut().chain(s.arm_o.iter_mut()) {
        *o = nudge(*o, sigmoid_ulps(*o), next());
    }
    for x in s.eye_on.iter_mut().chain(&mut s.arm_on).chain(&mut s.value).chain(&mut s.pred) {
        *x = nudge(*x, 2, next());
    }
    for x in s.joints.iter_mut().chain(&mut s.eye).chain(&mut s.error_fast).chain(&mut s.error_slow) {
        *x = nudge(*x, 2, next());
    }
}

/// The CPU backend with `Fused` row loops and the state perturbed after every step.
pub struct GpuLikeCpuBackend {
    grids: Grids,
    params: Vec<Params>,
    states: Vec<WorldState>,
    weights: Vec<f32>,
}

impl GpuLikeCpuBackend {
    pub fn new(grids: Grids, params: Vec<Params>) -> Self {
        let n = grids.weights_per_world();
        let mut weights = vec![0.0; params.len() * n];
        for (p, w) in params.iter().zip(weights.chunks_mut(n)) {
            step::init_weights(p, w);
        }
        let states = params.iter().map(step::init_world).collect();
        GpuLikeCpuBackend { grids, params, states, weights }
    }
}

impl Backend for GpuLikeCpuBackend {
    fn name(&self) -> String {
        "cpu with GPU-like arithmetic (fused row loops, perturbed state)".into()
    }

    fn id(&self) -> super::BackendId {
        // Test-only: it never writes a checkpoint a later command reads.
        super::BackendId::Cpu { isa: None }
    }

    fn run_block(&mut self, spec: BlockSpec) -> Result<Vec<BlockMetrics>> {
        let g = self.grids;
        let n = g.weights_per_world();
        let mut metrics = vec![BlockMetrics::default(); self.params.len()];
        self.params
            .par_iter()
            .zip(self.states.par_iter_mut())
            .zip(self.weights.par_chunks_mut(n))
            .zip(metrics.par_iter_mut())
            .for_each(|(((p, s), w), m)| {
                s.block_done = 0;
                let mut nets = Nets::split(&g, w);
                let mut prev = PrevWindows::of(p, &g, s);
                while s.block_done == 0 {
                    step::step_with(Fused, step::Block { p, g: &g, spec: &spec }, s, &mut nets, &mut prev, m);
                    perturb(s, p.seed);
                }
            });
        Ok(metrics)
    }

    fn states(&mut self) -> Result<Vec<WorldState>> {
        Ok(self.states.clone())
    }

    fn weights(&mut self) -> Result<Vec<f32>> {
        Ok(self.weights.clone())
    }

    fn load(&mut self, states: &[WorldState], weights: &[f32]) -> Result<()> {
        super::check_load(self.params.len(), self.grids.weights_per_world(), states, weights)?;
        self.states = states.to_vec();
        self.weights = weights.to_vec();
        Ok(())
    }
}
