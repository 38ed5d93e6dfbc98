//! The CPU reference backend: each world runs `model::step` for a whole block while its
//! weights are hot in cache; rayon spreads the worlds over the cores. The step runs in the
//! copy compiled for the fastest instruction set the machine has (`model::simd`), which gives
//! the same bits as the portable one.

use super::Backend;
use crate::model::simd::Isa;
use crate::model::step::{self, Block, WorldBlock};
use crate::records::{BlockMetrics, BlockSpec, Grids, Params, WorldState};
use crate::Result;
use rayon::prelude::*;

pub struct CpuBackend {
    grids: Grids,
    params: Vec<Params>,
    states: Vec<WorldState>,
    weights: Vec<f32>,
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
        let n = grids.weights_per_world();
        let mut weights = vec![0.0f32; n * params.len()];
        for (p, w) in params.iter().zip(weights.chunks_mut(n)) {
            step::init_weights(p, w);
        }
        let states = params.iter().map(step::init_world).collect();
        CpuBackend { grids, params, states, weights, isa }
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
        let (g, isa) = (self.grids, self.isa);
        let n = g.weights_per_world();
        let mut metrics = vec![BlockMetrics::default(); self.params.len()];
        self.params
            .par_iter()
            .zip(self.states.par_iter_mut())
            .zip(self.weights.par_chunks_mut(n))
            .zip(metrics.par_iter_mut())
            .with_max_len(1)
            .for_each(|(((p, s), w), m)| isa.run_block(WorldBlock { at: Block { p, g: &g, spec: &spec }, s, w, m }));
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

    fn for_worlds(self: Box<Self>, params: Vec<Params>) -> Result<Box<dyn Backend>> {
        let (grids, isa) = (self.grids, self.isa);
        drop(self);
        Ok(Box::new(CpuBackend::with_isa(grids, params, isa)))
    }
}
