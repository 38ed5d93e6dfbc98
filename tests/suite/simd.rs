//! Every instruction set the CPU step is compiled for gives the portable build's bits: the
//! same worlds stepped for thousands of steps on each path end with the same weights and
//! states, float for float, bit for bit (`model::simd`, docs/cpu.md).

use cumulearn::backend::cpu::CpuBackend;
use cumulearn::backend::Backend;
use cumulearn::bench::bench_batch;
use cumulearn::model::simd::Isa;
use cumulearn::records::{BlockMetrics, BlockSpec, WorldState};

/// Six worlds (the three conditions, twice), half of them from random initial weights, run
/// through a training block of 100 trials (several thousand steps each) and 10 test trials.
fn run(isa: Isa) -> (Vec<BlockMetrics>, Vec<WorldState>, Vec<f32>) {
    let mut batch = bench_batch(6).expect("paper config");
    for (i, w) in batch.worlds.iter_mut().enumerate() {
        w.params.agent.init_weights = if i % 2 == 1 { 0.05 } else { 0.0 };
    }
    let mut b = CpuBackend::with_isa(batch.grids, batch.params(), isa);
    let m = b.run_block(BlockSpec { train_target: 100, test_trials: 10 }).expect("block");
    (m, b.states().unwrap(), b.weights().unwrap())
}

fn bits(x: &[f32]) -> Vec<u32> {
    x.iter().map(|v| v.to_bits()).collect()
}

#[test]
fn every_instruction_set_gives_the_portable_bits() {
    let (m0, s0, w0) = run(Isa::Portable);
    let steps: u32 = m0.iter().map(|m| m.train_steps).sum();
    assert!(steps > 6 * 2000, "only {steps} steps");
    // Subnormal weights too: every path must round them the same way.
    assert!(w0.iter().any(|x| x.is_subnormal()), "no subnormal weight to compare");
    let fast: Vec<Isa> = Isa::ALL.into_iter().filter(|i| *i != Isa::Portable && i.available()).collect();
    if fast.is_empty() {
        eprintln!("only the portable build runs on this machine: nothing to compare");
    }
    for isa in fast {
        let (m, s, w) = run(isa);
        assert_eq!(m, m0, "{}: metrics", isa.name());
        assert_eq!(bytemuck::cast_slice::<_, u32>(&s), bytemuck::cast_slice::<_, u32>(&s0), "{}: states", isa.name());
        let (a, b) = (bits(&w), bits(&w0));
        if let Some(i) = (0..a.len()).find(|&i| a[i] != b[i]) {
            panic!("{}: weight {i} is {:e}, portable gives {:e}", isa.name(), w[i], w0[i]);
        }
    }
}

#[test]
fn names_parse_to_what_the_machine_runs_and_the_fastest_is_avx2_where_there_is_avx2() {
    for isa in Isa::ALL {
        match Isa::named(isa.name()) {
            Ok(named) => assert!(named == isa && isa.available(), "{isa:?}"),
            Err(e) => {
                assert!(!isa.available(), "{isa:?}: {e}");
                assert!(e.to_string().contains("it has: portable"), "{e}");
            }
        }
    }
    let e = Isa::named("sse9").unwrap_err().to_string();
    assert!(e.contains("CUMULEARN_ISA=sse9") && e.contains("portable"), "{e}");
    #[cfg(target_arch = "x86_64")]
    let avx2 = std::arch::is_x86_feature_detected!("avx2");
    #[cfg(not(target_arch = "x86_64"))]
    let avx2 = false;
    assert_eq!(Isa::fastest(), if avx2 { Isa::Avx2 } else { Isa::Portable });
}
