//! The integration tests as one test binary: each module was a binary of its own, and every
//! binary links wgpu and the whole library with debug info (README, "On a new machine"). The
//! GPU's own tests (`tests/layout.rs`, `tests/kernels.rs`, `tests/backends.rs`) stay binaries
//! of their own, which `cargo test --test NAME` runs alone on a GPU machine.

mod budgets;
mod cli;
mod configs;
mod dense;
mod determinism;
mod halving;
mod plot;
mod provenance;
mod render;
mod shards;
mod signals;
mod simd;
mod slurm;
mod td_previous;
mod weights;
