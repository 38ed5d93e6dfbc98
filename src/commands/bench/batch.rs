//! The batch every timing and check runs: the paper's worlds, one seed each, cycled to any
//! size. A leaf of `bench`: the timings and `check` build on it.

use crate::error::Result;
use crate::experiment::batch::Batch;
use crate::experiment::config::Config;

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
