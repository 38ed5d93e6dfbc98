//! The CPU reference with the arithmetic a conformant Vulkan device may do instead of
//! Rust's, for testing the tolerances of `check` without a GPU (`tests/gpu_like.rs`).
//! `Fused` is the step's arithmetic as a shader may compute it:
//! - the row loops of `rbf::eval` and `rbf::learn` as fused multiply-adds (where a driver may
//!   contract `acc + a * row`), and the hand position's too;
//! - `dim`'s two divisions (`Kernel::div`) and the sigmoid's within 2 ulp of the quotient
//!   (Vulkan allows 2.5);
//! - the hand position's sine and cosine within `transcendental::sin_cos_bound` and the
//!   sigmoid's `exp` within `transcendental::EXP_ULPS` of libm's: the bounds of the shaders'
//!   own polynomials on any device (Vulkan's built-ins would be allowed far more).
//!
//! After every step each carried float of the world's state is moved by a couple of ulp (a
//! contracted multiply-add): read-outs, commands, positions and error averages,
//! deterministically per world, trial and step. Not covered: the hand position inside
//! `world::reset` (it decides only whether a placement is clear, a discrete event that
//! `check` counts).
//! Test-only: the plain CPU backend never runs this.

use super::cpu::Worlds;
use super::Backend;
use crate::model::kernel::{Kernel, Portable, MAX_ROW};
use crate::model::step::{self, Nets, PrevWindows, WorldBlock};
use crate::model::transcendental::{sin_cos_bound, EXP_ULPS};
use crate::records::{BlockMetrics, BlockSpec, Grids, Params, WorldState, WIN};
use crate::Result;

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

    /// libm's values moved within `transcendental::sin_cos_bound`, how far the shaders'
    /// `sin_cos` of the hand's angle may lie from them on any device, by a key of the argument.
    fn sin_cos(self, x: f32) -> [f32; 2] {
        let (key, bound) = ((x.to_bits() as u64) << 8, sin_cos_bound(x));
        [nudge_abs(x.sin(), bound, key), nudge_abs(x.cos(), bound, key | 1)]
    }

    fn madd(self, a: f32, b: f32, c: f32) -> f32 {
        a.mul_add(b, c)
    }

    /// libm's `exp` moved within `transcendental::EXP_ULPS` (the shaders' `exp`), then the
    /// division within 2 ulp, as `div`.
    fn sigmoid(self, x: f32) -> f32 {
        let e = nudge((-x).exp(), EXP_ULPS, ((x.to_bits() as u64) << 8) | 2);
        self.div(1.0, 1.0 + e)
    }
}

/// `x` moved by one of nine offsets spread over [-bound, bound], chosen by `key`.
fn nudge_abs(x: f32, bound: f32, key: u64) -> f32 {
    let off = (splitmix(key) % 9) as f32 - 4.0;
    x + off * (bound / 4.0)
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

/// Moves the carried floats of `s` (see the module header).
fn perturb(s: &mut WorldState, seed: u32) {
    let base = ((seed as u64) << 40) ^ ((s.trial as u64) << 20) ^ s.step as u64;
    let mut k = 0u64;
    let mut next = || {
        k += 1;
        base.wrapping_mul(0x1000_0000_01b3) ^ k
    };
    for x in s.eye_on.iter_mut().chain(&mut s.arm_on).chain(&mut s.value).chain(&mut s.pred) {
        *x = nudge(*x, 2, next());
    }
    for x in s.joints.iter_mut().chain(&mut s.eye).chain(&mut s.error_fast).chain(&mut s.error_slow) {
        *x = nudge(*x, 2, next());
    }
}

/// The CPU backend with `Fused` row loops and the state perturbed after every step.
pub struct GpuLikeCpuBackend {
    worlds: Worlds,
}

impl GpuLikeCpuBackend {
    pub fn new(grids: Grids, params: Vec<Params>) -> Self {
        GpuLikeCpuBackend { worlds: Worlds::new(grids, params) }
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
        Ok(self.worlds.run_block(spec, |WorldBlock { at, s, w, m }| {
            s.block_done = 0;
            let mut nets = Nets::split(at.g, w);
            let mut prev = PrevWindows::of(at.p, at.g, s);
            while s.block_done == 0 {
                step::step_with(Fused, at, s, &mut nets, &mut prev, m);
                perturb(s, at.p.seed);
            }
        }))
    }

    fn states(&mut self) -> Result<Vec<WorldState>> {
        Ok(self.worlds.states.clone())
    }

    fn weights(&mut self) -> Result<Vec<f32>> {
        Ok(self.worlds.weights.clone())
    }

    fn load(&mut self, states: &[WorldState], weights: &[f32]) -> Result<()> {
        self.worlds.load(states, weights)
    }

    fn for_worlds(self: Box<Self>, params: Vec<Params>) -> Result<Box<dyn Backend>> {
        let grids = self.worlds.grids;
        drop(self);
        Ok(Box::new(GpuLikeCpuBackend::new(grids, params)))
    }
}
