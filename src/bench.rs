//! `cumulearn bench`: world-steps per second of training (learning on), warm-up excluded,
//! the median and the range of several timed repeats, with what ran them (the instruction
//! set the CPU step dispatched to, the thread count).

use crate::backend::{self, BackendKind};
use crate::batch::Batch;
use crate::config::Config;
use crate::error::Result;
use crate::records::BlockSpec;
use serde::Serialize;
use std::time::Instant;

pub mod compare;

#[derive(Clone, Debug, Serialize)]
pub struct BenchRow {
    pub backend: String,
    /// The instruction set the CPU step ran on (`model::simd`); empty for a GPU.
    pub isa: String,
    /// Threads of the CPU pool (`--threads`).
    pub threads: usize,
    pub n_worlds: usize,
    /// World-steps and seconds of the median repeat.
    pub steps: u64,
    pub seconds: f64,
    /// Median, slowest and fastest repeat.
    pub world_steps_per_s: f64,
    pub min_world_steps_per_s: f64,
    pub max_world_steps_per_s: f64,
    pub repeats: usize,
}

/// A batch of `n` worlds cycling through the three conditions, seeds 1..=n.
pub fn bench_batch(n: usize) -> Result<Batch> {
    let mut c = Config::paper();
    c.run.seeds = 1;
    let mut b = Batch::from_config(&c)?;
    let template = b.worlds.clone();
    b.worlds = (0..n)
        .map(|i| {
            let mut w = template[i % template.len()].clone();
            w.seed = i as u32 + 1;
            w.params.seed = w.seed;
            w
        })
        .collect();
    Ok(b)
}

/// Times `repeats` runs of about `steps` world-steps each on `n` worlds; returns the median
/// and the range.
pub fn bench_one(kind: BackendKind, n: usize, steps: u64, repeats: usize) -> Result<BenchRow> {
    let batch = bench_batch(n)?;
    let mut b = backend::create(kind, batch.grids, batch.params())?;
    // Untrained worlds mostly time out: about 40 steps a trial.
    let trials = ((steps / 40) / n as u64).max(1) as u32;
    let mut done = 0;
    let mut run = |trials: u32, done: &mut u32| -> Result<(u64, f64)> {
        *done += trials;
        let t = Instant::now();
        let m = b.run_block(BlockSpec { train_target: *done, test_trials: 0 })?;
        let secs = t.elapsed().as_secs_f64();
        Ok((m.iter().map(|m| m.train_steps as u64).sum(), secs))
    };
    run((trials / 4).max(1), &mut done)?; // warm-up
    let mut samples: Vec<(u64, f64)> = (0..repeats.max(1)).map(|_| run(trials, &mut done)).collect::<Result<_>>()?;
    let rate = |s: &(u64, f64)| s.0 as f64 / s.1;
    samples.sort_by(|a, b| rate(a).total_cmp(&rate(b)));
    let (steps, seconds) = samples[samples.len() / 2];
    Ok(BenchRow {
        backend: b.name(),
        isa: b.isa().unwrap_or("").to_string(),
        threads: rayon::current_num_threads(),
        n_worlds: n,
        steps,
        seconds,
        world_steps_per_s: steps as f64 / seconds,
        min_world_steps_per_s: rate(&samples[0]),
        max_world_steps_per_s: rate(&samples[samples.len() - 1]),
        repeats: samples.len(),
    })
}
