//! The same seed gives identical curves; different seeds give different ones; a world's
//! results do not depend on the other worlds of its batch.

use cumulearn::backend::cpu::CpuBackend;
use cumulearn::backend::Backend;
use cumulearn::experiment::config::Config;
use cumulearn::records::{BlockMetrics, BlockSpec, CONDITION_INTRINSIC, CONDITION_SUB_TASKS};

fn run(seeds: &[u32], blocks: u32) -> (Vec<Vec<BlockMetrics>>, Vec<f32>) {
    let c = Config::paper();
    let params = seeds
        .iter()
        .map(|&s| c.params(if s % 2 == 0 { CONDITION_SUB_TASKS } else { CONDITION_INTRINSIC }, s))
        .collect();
    let mut b = CpuBackend::new(c.grids, params);
    let curves =
        (1..=blocks).map(|k| b.run_block(BlockSpec { train_target: 200 * k, test_trials: 10 }).unwrap()).collect();
    (curves, b.weights().unwrap())
}

#[test]
fn same_seed_same_curves_and_weights() {
    let (a, wa) = run(&[1, 2, 3], 3);
    let (b, wb) = run(&[1, 2, 3], 3);
    assert_eq!(a, b);
    assert!(wa == wb, "weights differ");
    assert!(wa.iter().any(|&x| x != 0.0), "nothing was learned");
}

#[test]
fn different_seeds_differ_and_worlds_are_independent() {
    let (a, wa) = run(&[1, 3], 2);
    let (b, wb) = run(&[3, 1], 2);
    let n = wa.len() / 2;
    // Seed 1 and seed 3 (both intrinsic) learn different weights...
    assert!(wa[..n] != wa[n..]);
    assert_ne!(a[1][0], a[1][1]);
    // ...and each world gives the same result wherever it sits in the batch.
    assert!(wa[..n] == wb[n..] && wa[n..] == wb[..n]);
    assert_eq!(a[1][0], b[1][1]);
}
