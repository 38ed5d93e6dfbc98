//! The CPU reference backend: each world runs `model::step` for a whole block while its
//! weights are hot in cache, on the threads of rayon's pool. The step runs in the copy
//! compiled for the fastest instruction set the machine has (`model::simd`), which gives the
//! same bits as the portable one.
//!
//! Worlds are taken longest first (docs/cpu.md, "Load balance"): a block ends when its last
//! world does, so a long world started last keeps the other threads idle at the join. Each
//! block's order is the last block's steps, most first, and each thread takes the next world
//! in that order as it finishes one (list scheduling, within 4/3 of the best end). Worlds are
//! independent within a block: the order changes no result.

use super::Backend;
use crate::model::profile;
use crate::model::simd::Isa;
use crate::model::step::{self, Block, WorldBlock};
use crate::records::{BlockMetrics, BlockSpec, Grids, Params, WorldState};
use crate::Result;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// The worlds a CPU backend steps (this one and `gpu_like`'s): their parameters, states and
/// weights, and how many steps each took in the last block (the next block's order).
pub struct Worlds {
    pub grids: Grids,
    pub params: Vec<Params>,
    pub states: Vec<WorldState>,
    pub weights: Vec<f32>,
    last_steps: Vec<u32>,
}

impl Worlds {
    /// Fresh worlds at their first trial, with their initial weights.
    pub fn new(grids: Grids, params: Vec<Params>) -> Self {
        let n = grids.weights_per_world();
        let mut weights = vec![0.0f32; n * params.len()];
        for (p, w) in params.iter().zip(weights.chunks_mut(n)) {
            step::init_weights(p, w);
        }
        let states = params.iter().map(step::init_world).collect();
        let last_steps = vec![0; params.len()];
        Worlds { grids, params, states, weights, last_steps }
    }

    /// Runs `run` on each world's block, longest first on every thread of the pool, and
    /// returns what each world measured.
    pub fn run_block(&mut self, spec: BlockSpec, run: impl Fn(WorldBlock) + Sync) -> Vec<BlockMetrics> {
        let g = self.grids;
        let n = g.weights_per_world();
        let mut metrics = vec![BlockMetrics::default(); self.params.len()];
        let mut jobs: Vec<_> = self
            .params
            .iter()
            .zip(self.states.iter_mut())
            .zip(self.weights.chunks_mut(n))
            .zip(metrics.iter_mut())
            .zip(&self.last_steps)
            .map(|((((p, s), w), m), &last)| (last, Mutex::new(Some((p, s, w, m)))))
            .collect();
        // Stable: equal worlds (the first block's) keep the batch's order.
        jobs.sort_by_key(|j| std::cmp::Reverse(j.0));
        let next = AtomicUsize::new(0);
        let started = profile::now();
        rayon::broadcast(|_| {
            while let Some((_, job)) = jobs.get(next.fetch_add(1, Ordering::Relaxed)) {
                let (p, s, w, m) = job.lock().unwrap_or_else(|e| e.into_inner()).take().expect("each world once");
                run(WorldBlock { at: Block { p, g: &g, spec: &spec }, s, w, m });
            }
        });
        profile::join(profile::now().wrapping_sub(started), rayon::current_num_threads());
        drop(jobs);
        for (last, m) in self.last_steps.iter_mut().zip(&metrics) {
            *last = m.train_steps + m.test_steps;
        }
        metrics
    }

    /// Takes the states and weights of a block's end (`Backend::load`).
    pub fn load(&mut self, states: &[WorldState], weights: &[f32]) -> Result<()> {
        super::check_load(self.params.len(), self.grids.weights_per_world(), states, weights)?;
        self.states = states.to_vec();
        self.weights = weights.to_vec();
        Ok(())
    }
}

pub struct CpuBackend {
    worlds: Worlds,
    isa: Isa,
}

impl CpuBackend {
    /// On the fastest instruction set the machine has.
    pub fn new(grids: Grids, params: Vec<Params>) -> Self {
        Self::with_isa(grids, params, Isa::fastest())
    }

    /// On the instruction set `isa` (which must be available: `Isa::available`).
    pub fn with_isa(grids: Grids, params: Vec<Params>, isa: Isa) -> Self {
        assert!(isa.available(), "{} is not available on this machine", isa.name());
        CpuBackend { worlds: Worlds::new(grids, params), isa }
    }
}

impl Backend for CpuBackend {
    fn name(&self) -> String {
        format!("cpu {} ({} threads)", self.isa.name(), rayon::current_num_threads())
    }

    fn id(&self) -> super::BackendId {
        super::BackendId::Cpu { isa: Some(self.isa) }
    }

    fn isa(&self) -> Option<&'static str> {
        Some(self.isa.name())
    }

    fn run_block(&mut self, spec: BlockSpec) -> Result<Vec<BlockMetrics>> {
        let isa = self.isa;
        Ok(self.worlds.run_block(spec, |world| isa.run_block(world)))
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
        let (grids, isa) = (self.worlds.grids, self.isa);
        drop(self);
        Ok(Box::new(CpuBackend::with_isa(grids, params, isa)))
    }
}
