//! `cumulearn check`: a backend against the CPU reference, the checks `tests/backends.rs`
//! runs (the tests call these functions), as a command for anyone about to trust a sweep to
//! a new device. Each check runs the same batch on both backends and compares them world by
//! world: discrete events exactly, weights, float state and reinforcement sums within the
//! tolerances of `tolerance`, learning curves within the spread between seeds. Why the
//! tolerances are what they are: docs/gpu.md.
//!
//! `results`: what a check gives; `state`: the state's words as compared; `tolerance`: the
//! comparison; `checks`: the checks of batches; `big`: `--big`; `replay`: where a failed world
//! first differs; `probes`: the device's arithmetic (`--probes`). This module runs them.

pub mod big;
pub mod checks;
pub mod probes;
pub mod replay;
pub mod results;
pub mod state;
pub mod tolerance;

pub use checks::{
    curves, curves_at, learning_steps, progress_and_flicker, short_block, trained, varied_worlds, TRAINED_TRIALS,
};
pub use results::{CheckResult, Comparison, Make, Replay, Scale, REPLAYED};
pub use state::{counts, discrete, state_words, StateWord};
pub use tolerance::{compare, Blocks, ATOL, RTOL, STATE_TOL};

use crate::backend::cpu::CpuBackend;
use crate::backend::gpu::{self, GpuBackend, GpuDevice, GpuKernel, GpuOptions};
use crate::backend::Backend;
use crate::experiment::batch::Batch;
use crate::records::{Grids, Params, WorldState};
use crate::Result;
use replay::{CpuStepper, GpuStepper, Stepper};

/// Every check, in order, at `scale`; stops at the first that cannot run (an error), not at
/// the first that fails.
pub fn all(
    reference: Make,
    other: Make,
    scale: Scale,
    slow: bool,
    mut each: impl FnMut(&CheckResult),
) -> Result<Vec<CheckResult>> {
    let checks: [&dyn Fn() -> Result<CheckResult>; 5] = [
        &|| short_block(reference, other, scale),
        &|| learning_steps(reference, other, scale),
        &|| progress_and_flicker(reference, other, scale),
        &|| trained(reference, other, scale),
        &|| curves_at(reference, other, scale, slow),
    ];
    let mut out = Vec::new();
    for check in checks {
        let r = check()?;
        each(&r);
        out.push(r);
    }
    Ok(out)
}

/// Where a failed check's failing worlds first differed, replayed alone.
#[derive(Clone, Debug, PartialEq)]
pub enum Explained {
    /// Each world's first difference, and the file holding both backends' state there.
    Located(String),
    /// Nothing to replay: a check too long to replay step by step, or no failing world.
    NotReplayed,
    /// The replay itself failed.
    ReplayFailed(String),
}

/// A failed check of one kernel, with what replaying its failing worlds found.
#[derive(Clone, Debug)]
pub struct Failure {
    pub kernel: GpuKernel,
    pub result: CheckResult,
    pub explained: Explained,
}

impl Failure {
    /// One line naming the kernel, the check and the world, and where it first differed.
    pub fn line(&self) -> String {
        let mut line = format!("{} kernel: {}", self.kernel.name(), self.result.failure.as_deref().unwrap_or(""));
        match &self.explained {
            Explained::Located(why) => line.push_str(&format!("; {why}")),
            Explained::NotReplayed => {}
            Explained::ReplayFailed(e) => line.push_str(&format!("; replaying the failing worlds alone failed: {e}")),
        }
        line
    }
}

/// What `cumulearn check` found: every check of every kernel, and the failures explained.
#[derive(Clone, Debug, Default)]
pub struct Report {
    pub results: Vec<(GpuKernel, CheckResult)>,
    pub failures: Vec<Failure>,
}

impl Report {
    pub fn passed(&self) -> bool {
        self.failures.is_empty()
    }
}

/// `cumulearn check`: prints the adapter, driver and features, then every check of each
/// kernel against the CPU reference (`big`: the big check alone, `big::big`), one line each,
/// as it finishes. Returns every result, and each failure with, for a failed world (at most
/// `REPLAYED` a check), the trial, step and state field where it first differed when replayed
/// alone, and the file in the current directory that holds both backends' state and weights
/// there; an adapter that cannot be opened or a batch that cannot run is an error.
pub fn run(scale: Scale, kernels: &[GpuKernel], big: bool) -> Result<Report> {
    let info = print_adapter()?;
    let kernels = if kernels.is_empty() { vec![GpuKernel::Invocation, GpuKernel::Workgroup] } else { kernels.to_vec() };
    let slow = info.device_type == wgpu::DeviceType::Cpu;
    let reference = |b: &Batch| -> Result<Box<dyn Backend>> { Ok(Box::new(CpuBackend::new(b.grids, b.params()))) };
    let mut report = Report::default();
    // One device for every check: each kernel's shader compiles once (`GpuDevice::cached`).
    let device = GpuDevice::new()?;
    for kernel in kernels {
        let other = |b: &Batch| -> Result<Box<dyn Backend>> {
            let options = GpuOptions { kernel, ..GpuOptions::for_adapter(&device.info) };
            Ok(Box::new(GpuBackend::on(device.clone(), b.grids, b.params(), options)?))
        };
        println!("{} kernel against the CPU reference ({scale:?}{}):", kernel.name(), if big { ", big" } else { "" });
        let start = std::time::Instant::now();
        let print = |r: &CheckResult| println!("  {} ({:.1} s)", r.line(), start.elapsed().as_secs_f64());
        let results = if big {
            let r = big::big(&device, kernel, scale)?;
            print(&r);
            vec![r]
        } else {
            all(&reference, &other, scale, slow && kernel == GpuKernel::Workgroup, print)?
        };
        let on_gpu = |g: &Grids, p: Params, s: &WorldState, w: &[f32]| -> Result<Box<dyn Stepper>> {
            Ok(Box::new(GpuStepper::new(&device, kernel, g, p, s, w)?))
        };
        let here = std::env::current_dir().unwrap_or_else(|_| ".".into());
        let names = ["cpu", &format!("gpu ({}, {} kernel)", device.info.name, kernel.name())];
        for r in results.iter().filter(|r| !r.passed()) {
            let label = format!("{}-{}", kernel.name(), r.name);
            let explained = match replay::explain(r, &label, &here, names, &CpuStepper::make, &on_gpu) {
                Ok(Some(why)) => Explained::Located(why),
                Ok(None) => Explained::NotReplayed,
                Err(e) => Explained::ReplayFailed(e.to_string()),
            };
            report.failures.push(Failure { kernel, result: r.clone(), explained });
        }
        report.results.extend(results.into_iter().map(|r| (kernel, r)));
    }
    Ok(report)
}

/// Prints the adapter wgpu picks (name, type, graphics API), its driver, features, the limits
/// a batch's size meets, the subgroup size and the kernel it runs by default; an error when
/// there is none. The bundle's run.sh reads the `adapter: ` and `default kernel: ` lines.
pub fn print_adapter() -> Result<wgpu::AdapterInfo> {
    let adapter = gpu::adapter()?;
    let info = adapter.get_info();
    let l = adapter.limits();
    println!("adapter: {} ({:?}, {:?})", info.name, info.device_type, info.backend);
    println!("driver: {} {} (vendor {:#06x}, device {:#06x})", info.driver, info.driver_info, info.vendor, info.device);
    println!("features: {:?}", adapter.features());
    println!(
        "limits: max_storage_buffer_binding_size {}, max_buffer_size {}, max_compute_workgroups_per_dimension {}, max_compute_invocations_per_workgroup {}, max_compute_workgroup_storage_size {}",
        l.max_storage_buffer_binding_size,
        l.max_buffer_size,
        l.max_compute_workgroups_per_dimension,
        l.max_compute_invocations_per_workgroup,
        l.max_compute_workgroup_storage_size
    );
    println!("subgroup size: {} to {}", info.subgroup_min_size, info.subgroup_max_size);
    println!("default kernel: {}", gpu::kernel_for_adapter(&info).name());
    Ok(info)
}
