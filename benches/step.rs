//! World-steps per second of training (learning on) for the CPU backend and, when an adapter
//! exists, the GPU backend, at 64, 1,024 and 4,096 worlds. One iteration is one training
//! trial of every world (a block); `run_block` reads the metrics back, so the device has
//! finished before the clock is read.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use cumulearn::backend::{self, BackendKind};
use cumulearn::commands::bench::bench_batch;
use cumulearn::records::BlockSpec;
use std::time::Duration;

fn world_steps(c: &mut Criterion) {
    let mut kinds = vec![("cpu", BackendKind::Cpu)];
    if cumulearn::testing::adapter_or_skip("the GPU benchmarks") {
        kinds.push(("gpu", BackendKind::Gpu));
    }
    let mut group = c.benchmark_group("world-steps");
    group.sample_size(10).warm_up_time(Duration::from_secs(1)).measurement_time(Duration::from_secs(5));
    for (label, kind) in kinds {
        for n in [64, 1024, 4096] {
            let batch = bench_batch(n).expect("paper config");
            let mut b = backend::create(kind, batch.grids, batch.params()).expect("backend");
            // The first block also compiles the shader; its steps give the throughput (untrained
            // worlds mostly time out, so every trial takes about as many steps).
            let mut done = 1;
            let first = b.run_block(BlockSpec { train_target: done, test_trials: 0 }).expect("block");
            let steps: u64 = first.iter().map(|m| m.train_steps as u64).sum();
            eprintln!("{label} {n}: {}, {steps} world-steps per trial of every world", b.name());
            group.throughput(Throughput::Elements(steps));
            group.bench_function(BenchmarkId::new(label, n), |bench| {
                bench.iter(|| {
                    done += 1;
                    b.run_block(BlockSpec { train_target: done, test_trials: 0 }).expect("block")
                })
            });
        }
    }
    group.finish();
}

criterion_group!(benches, world_steps);
criterion_main!(benches);
