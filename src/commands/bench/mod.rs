//! `cumulearn bench`: world-steps per second of training (learning on), warm-up excluded,
//! the median and the range of several timed repeats, with what ran them (the instruction
//! set the CPU step dispatched to, the thread count).

use crate::backend::gpu::{GpuKernel, GpuVariant};
use crate::backend::BackendKind;
use crate::error::{Error, Result};
use crate::experiment::config::Config;
use crate::experiment::memory;
use crate::model::simd::{Isa, ENV as ISA_ENV};
use crate::run_dir::dir;
use std::path::PathBuf;

mod batch;
pub mod side_by_side;

pub use batch::bench_batch;

/// Which instruction set the CPU step runs on, and why: `CUMULEARN_ISA`, or the CPU family's
/// measured fastest (`Isa::choice`).
fn isa_line() -> String {
    let (isa, why) = Isa::choice();
    match std::env::var(ISA_ENV) {
        Ok(asked) => format!("cpu step: {asked}, as {ISA_ENV} asks (else {}: {why})", isa.name()),
        Err(_) => format!("cpu step: {} ({why}; {ISA_ENV}=portable|avx2|avx512 picks another)", isa.name()),
    }
}

/// What `cumulearn bench` times and where it writes the table.
#[derive(Clone, Debug)]
pub struct BenchOptions {
    /// Backends to time; several are timed with their repeats interleaved and compared.
    pub backend: Vec<BackendKind>,
    /// GPU kernels, each timed as its own setup (empty: the adapter's default).
    pub gpu_kernel: Vec<GpuKernel>,
    /// Variants of each GPU kernel, each timed as its own setup (empty: the newest).
    pub gpu_variant: Vec<GpuVariant>,
    /// The device's peak memory bandwidth in GB/s (`None`: known by the adapter's name, or none).
    pub peak_gbps: Option<f64>,
    /// Batch sizes to time.
    pub worlds: Vec<usize>,
    /// World-steps per timed repeat, about (whole trials, at least one per world).
    pub steps: u64,
    /// Timed repeats per batch size and setup.
    pub repeats: usize,
    /// Also write the table as CSV here.
    pub out: Option<PathBuf>,
    /// Overwrite an existing `out`.
    pub force: bool,
}

/// `cumulearn bench`: times every setup the options name, giving `report` each batch size's
/// table and writing its CSV rows (`out`) as soon as they are measured, so a run stopped by a
/// time limit keeps what it did. The CSV is opened before any timing: a bad path fails at once.
pub fn run(args: &BenchOptions, mut report: impl FnMut(String)) -> Result<()> {
    let mut csv_out = match &args.out {
        Some(path) => {
            dir::check_new_file(path, args.force)?;
            let write_err = |e: std::io::Error| Error::Write { path: path.clone(), source: e };
            if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
                std::fs::create_dir_all(parent).map_err(write_err)?;
            }
            Some((csv::Writer::from_path(path).map_err(|e| write_err(std::io::Error::other(e)))?, path.clone()))
        }
        None => None,
    };
    let setups = side_by_side::setups(&args.backend, &args.gpu_kernel, &args.gpu_variant);
    // Each size is judged before its batch is built: those that do not fit are refused by
    // name, the rest run; where none fits, nothing runs.
    let have = memory::available();
    let per_world = memory::bench_per_world(&Config::paper().grids);
    let (worlds, refused) = memory::bench_sizes(&args.worlds, setups.len(), per_world, have);
    if worlds.is_empty() && !refused.is_empty() {
        let (need, available) = (
            per_world
                .saturating_mul(setups.len() as u64)
                .saturating_mul(*args.worlds.iter().min().unwrap_or(&0) as u64),
            have.map_or(0, |h| h.0),
        );
        return Err(Error::Memory { need, available, message: format!("bench: {}", refused.join("; ")) });
    }
    for r in &refused {
        eprintln!("bench: not timed: {r}");
    }
    if args.backend.contains(&BackendKind::Cpu) {
        eprintln!("bench: {}", isa_line());
    }
    side_by_side::interleaved(&setups, &worlds, args.steps, args.repeats, args.peak_gbps, |rows| {
        report(side_by_side::table(rows));
        if let Some((w, path)) = &mut csv_out {
            let write_err = |e: std::io::Error| Error::Write { path: path.clone(), source: e };
            for r in rows {
                w.serialize(r).map_err(|e| write_err(std::io::Error::other(e)))?;
            }
            w.flush().map_err(write_err)?;
        }
        Ok::<(), Error>(())
    })
}
