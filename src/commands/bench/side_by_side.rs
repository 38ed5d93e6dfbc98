//! Backends, GPU kernels and their variants timed side by side: `cumulearn bench --backend
//! cpu,gpu --gpu-kernel invocation,workgroup --gpu-variant old,lean-lanes`. Each batch size builds every setup once, warms each up,
//! then interleaves their timed repeats (A B A B …, so a drifting machine hits all alike) and
//! reports each setup's median, its device time (timestamp queries) where the adapter has
//! them, the weight bandwidth that implies, and its ratio to the first setup.

use super::batch::bench_batch;
use crate::backend::gpu::{
    check_variant, kernel_for_adapter, weight_bytes_per_step, GpuBackend, GpuDevice, GpuKernel, GpuOptions, GpuVariant,
};
use crate::backend::{self, Backend, BackendKind};
use crate::error::Result;
use crate::records::BlockSpec;
use serde::Serialize;
use std::time::Instant;

/// One thing to time: a backend, and for the GPU its kernel (`None`: the adapter's default)
/// and the kernel's variant (`None`: the newest).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Setup {
    pub kind: BackendKind,
    pub kernel: Option<GpuKernel>,
    pub variant: Option<GpuVariant>,
}

/// Every backend asked for, a GPU backend once per kernel and variant asked for (variants
/// within each kernel, so each variant's ratio to the first setup reads off the table).
pub fn setups(kinds: &[BackendKind], kernels: &[GpuKernel], variants: &[GpuVariant]) -> Vec<Setup> {
    let kernels: Vec<Option<GpuKernel>> =
        if kernels.is_empty() { vec![None] } else { kernels.iter().copied().map(Some).collect() };
    let variants: Vec<Option<GpuVariant>> =
        if variants.is_empty() { vec![None] } else { variants.iter().copied().map(Some).collect() };
    let mut out = Vec::new();
    for &kind in kinds {
        match kind {
            BackendKind::Gpu => {
                for &kernel in &kernels {
                    out.extend(variants.iter().map(|&variant| Setup { kind, kernel, variant }));
                }
            }
            _ => out.push(Setup { kind, kernel: None, variant: None }),
        }
    }
    out.dedup();
    out
}

/// One setup at one batch size: the median repeat, and the bandwidth it implies.
#[derive(Clone, Debug, Serialize)]
pub struct TimedRow {
    pub backend: String,
    /// The GPU kernel; empty for the CPU backend.
    pub kernel: String,
    /// The kernel's variant (`GpuVariant`); empty for the CPU backend.
    pub variant: String,
    pub n_worlds: usize,
    pub steps: u64,
    /// Wall time of the median repeat (the device synchronised: the block's metrics are read).
    pub seconds: f64,
    /// Device time of the same repeat's step dispatches, where the adapter has timestamps.
    pub kernel_seconds: Option<f64>,
    pub world_steps_per_s: f64,
    /// Weight traffic (`weight_bytes_per_step` per world-step) over the kernel time, or over
    /// the wall time where there is none, in GB/s.
    pub gbps: f64,
    /// `gbps` over the device's peak memory bandwidth (`--peak-gbps`, or the adapter's name).
    pub peak_fraction: Option<f64>,
    /// The instruction set the CPU backend dispatched to; empty for a GPU.
    pub isa: String,
    /// How the CPU step treats subnormal numbers (`model::fpu::MODE`: `ftz+daz` on x86-64,
    /// `fz` on aarch64, `off` elsewhere); empty for a GPU.
    pub flush: String,
    /// CPU threads stepping the worlds (the CPU backend), or 0.
    pub threads: usize,
    /// The slowest and fastest repeat, in world-steps per second.
    pub min_world_steps_per_s: f64,
    pub max_world_steps_per_s: f64,
    pub repeats: usize,
}

/// Peak memory bandwidth in GB/s of the GPUs this is meant to be measured on, from the name
/// the driver reports (e.g. "NVIDIA H100 80GB HBM3"); `None` for others.
pub fn known_peak_gbps(adapter: &str) -> Option<f64> {
    let a = adapter.to_ascii_lowercase();
    let pcie = a.contains("pcie");
    if a.contains("h200") {
        Some(4800.0)
    } else if a.contains("h100") {
        // The SXM part reports itself as "H100 80GB HBM3"; the PCIe part says so.
        Some(if pcie { 2000.0 } else { 3350.0 })
    } else if a.contains("a100") && a.contains("80gb") {
        Some(if pcie { 1935.0 } else { 2039.0 })
    } else {
        None
    }
}

struct Live {
    backend: Box<dyn Backend>,
    kernel: String,
    variant: String,
    /// Peak bandwidth for `peak_fraction`.
    peak: Option<f64>,
    /// Training trials done so far (each repeat trains the next `trials`).
    done: u32,
    samples: Vec<(u64, f64, Option<f64>)>,
}

/// `device`: the one GPU every GPU setup runs on, opened once, so that each kernel's shader
/// compiles once for all batch sizes (`GpuDevice::cached`).
fn build(setup: Setup, n: usize, peak_gbps: Option<f64>, device: Option<&GpuDevice>) -> Result<Live> {
    let batch = bench_batch(n)?;
    let (backend, kernel, variant, peak): (Box<dyn Backend>, String, String, Option<f64>) =
        match (setup.kind, setup.kernel) {
            (BackendKind::Gpu, kernel) => {
                let device = match device {
                    Some(d) => d.clone(),
                    None => GpuDevice::new()?,
                };
                let peak = peak_gbps.or_else(|| known_peak_gbps(&device.info.name));
                let defaults = GpuOptions::for_adapter(&device.info);
                let options = GpuOptions {
                    kernel: kernel.unwrap_or(defaults.kernel),
                    variant: setup.variant.unwrap_or(defaults.variant),
                    timing: true,
                    ..defaults
                };
                let b = GpuBackend::on(device, batch.grids, batch.params(), options)?;
                (Box::new(b), options.kernel.to_string(), options.variant.to_string(), peak)
            }
            (kind, _) => (backend::create(kind, batch.grids, batch.params())?, String::new(), String::new(), None),
        };
    Ok(Live { backend, kernel, variant, peak, done: 0, samples: Vec::new() })
}

impl Live {
    /// Trains every world `trials` more trials; world-steps, wall and device seconds.
    fn run(&mut self, trials: u32) -> Result<(u64, f64, Option<f64>)> {
        self.done += trials;
        self.backend.device_seconds();
        let t = Instant::now();
        let m = self.backend.run_block(BlockSpec { train_target: self.done, test_trials: 0 })?;
        let secs = t.elapsed().as_secs_f64();
        Ok((m.iter().map(|m| m.train_steps as u64).sum(), secs, self.backend.device_seconds()))
    }

    fn median(&self, n: usize) -> TimedRow {
        let mut s = self.samples.clone();
        s.sort_by(|a, b| (a.0 as f64 / a.1).total_cmp(&(b.0 as f64 / b.1)));
        let (steps, seconds, kernel_seconds) = s[s.len() / 2];
        let rate = |x: &(u64, f64, Option<f64>)| x.0 as f64 / x.1;
        let bytes = steps as f64 * weight_bytes_per_step() as f64;
        let gbps = bytes / kernel_seconds.unwrap_or(seconds) / 1e9;
        let isa = self.backend.isa().unwrap_or_default().to_string();
        TimedRow {
            backend: self.backend.name(),
            kernel: self.kernel.clone(),
            variant: self.variant.clone(),
            n_worlds: n,
            steps,
            seconds,
            kernel_seconds,
            world_steps_per_s: steps as f64 / seconds,
            gbps,
            peak_fraction: self.peak.map(|p| gbps / p),
            threads: if isa.is_empty() { 0 } else { rayon::current_num_threads() },
            flush: if isa.is_empty() { String::new() } else { crate::model::fpu::MODE.to_string() },
            isa,
            min_world_steps_per_s: rate(&s[0]),
            max_world_steps_per_s: rate(&s[s.len() - 1]),
            repeats: s.len(),
        }
    }
}

/// Times every setup at every batch size, `repeats` interleaved repeats of about `steps`
/// world-steps each after a warm-up; one row per setup and size, handed to `done` once per
/// size as soon as it is measured, sizes in the given order.
pub fn interleaved<E: From<crate::Error>>(
    setups: &[Setup],
    worlds: &[usize],
    steps: u64,
    repeats: usize,
    peak_gbps: Option<f64>,
    mut done: impl FnMut(&[TimedRow]) -> std::result::Result<(), E>,
) -> std::result::Result<(), E> {
    let device = if setups.iter().any(|s| s.kind == BackendKind::Gpu) { Some(GpuDevice::new()?) } else { None };
    // A form a kernel has no shader in (the frozen `old` baseline is the workgroup kernel's
    // alone) is left out, saying so, and the other setups are timed.
    let setups: Vec<Setup> = setups
        .iter()
        .copied()
        .filter(|s| {
            let Some(d) = device.as_ref().filter(|_| s.kind == BackendKind::Gpu) else { return true };
            let kernel = s.kernel.unwrap_or_else(|| kernel_for_adapter(&d.info));
            let variant = s.variant.unwrap_or_default();
            let checked = check_variant(&crate::experiment::config::Config::paper().grids, kernel, variant);
            checked.map_err(|e| eprintln!("bench: not timed: the {kernel} kernel in `{variant}`: {e}")).is_ok()
        })
        .collect();
    let setups = &setups[..];
    for &n in worlds {
        // Untrained worlds mostly time out: about 40 steps a trial.
        let trials = ((steps / 40) / n as u64).max(1) as u32;
        let mut live: Vec<Live> =
            setups.iter().map(|&s| build(s, n, peak_gbps, device.as_ref())).collect::<Result<_>>()?;
        for l in &mut live {
            l.run((trials / 4).max(1))?; // warm-up: shader compilation, caches
        }
        for _ in 0..repeats.max(1) {
            for l in &mut live {
                let sample = l.run(trials)?;
                l.samples.push(sample);
            }
        }
        let rows: Vec<TimedRow> = live.iter().map(|l| l.median(n)).collect();
        drop(live);
        done(&rows)?;
    }
    Ok(())
}

/// The rows as a table (with a header), then per batch size each setup's throughput over the
/// first's.
pub fn table(rows: &[TimedRow]) -> String {
    let mut out = format!(
        "{:<44} {:>10} {:>15} {:>7} {:>7} {:>7} {:>9} {:>11} {:>8} {:>10} {:>14} {:>23} {:>12} {:>8} {:>6}\n",
        "backend",
        "kernel",
        "variant",
        "isa",
        "flush",
        "threads",
        "n_worlds",
        "steps",
        "seconds",
        "kernel_s",
        "world_steps/s",
        "min-max",
        "per_world/s",
        "GB/s",
        "peak"
    );
    let opt = |x: Option<f64>, f: fn(f64) -> String| x.map(f).unwrap_or_else(|| "-".into());
    for r in rows {
        out += &format!(
            "{:<44} {:>10} {:>15} {:>7} {:>7} {:>7} {:>9} {:>11} {:>8.3} {:>10} {:>14.0} {:>23} {:>12.0} {:>8.2} {:>6}\n",
            r.backend,
            if r.kernel.is_empty() { "-" } else { &r.kernel },
            if r.variant.is_empty() { "-" } else { &r.variant },
            if r.isa.is_empty() { "-" } else { &r.isa },
            if r.flush.is_empty() { "-" } else { &r.flush },
            r.threads,
            r.n_worlds,
            r.steps,
            r.seconds,
            opt(r.kernel_seconds, |s| format!("{s:.3}")),
            r.world_steps_per_s,
            format!("{:.0}-{:.0}", r.min_world_steps_per_s, r.max_world_steps_per_s),
            r.world_steps_per_s / r.n_worlds as f64,
            r.gbps,
            opt(r.peak_fraction, |f| format!("{:.0}%", 100.0 * f)),
        );
    }
    let mut sizes: Vec<usize> = rows.iter().map(|r| r.n_worlds).collect();
    sizes.dedup();
    for n in sizes {
        let at: Vec<&TimedRow> = rows.iter().filter(|r| r.n_worlds == n).collect();
        for r in &at[1..] {
            let label = |r: &TimedRow| {
                if r.kernel.is_empty() {
                    r.backend.clone()
                } else {
                    format!("{} kernel ({})", r.kernel, r.variant)
                }
            };
            out += &format!(
                "{n} worlds: {} / {} = {:.2}x\n",
                label(r),
                label(at[0]),
                r.world_steps_per_s / at[0].world_steps_per_s
            );
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_gpu_backend_is_timed_once_per_kernel() {
        use BackendKind::{Cpu, Gpu};
        use GpuKernel::{Invocation, Workgroup};
        let s = setups(&[Cpu, Gpu], &[Invocation, Workgroup], &[]);
        assert_eq!(
            s,
            [
                Setup { kind: Cpu, kernel: None, variant: None },
                Setup { kind: Gpu, kernel: Some(Invocation), variant: None },
                Setup { kind: Gpu, kernel: Some(Workgroup), variant: None }
            ]
        );
        assert_eq!(setups(&[Gpu], &[], &[]), [Setup { kind: Gpu, kernel: None, variant: None }]);
    }

    #[test]
    fn a_gpu_backend_is_timed_once_per_kernel_and_variant() {
        use BackendKind::{Cpu, Gpu};
        use GpuKernel::{Invocation, Workgroup};
        use GpuVariant::{LeanLanes, Old};
        let s = setups(&[Cpu, Gpu], &[Workgroup, Invocation], &[Old, LeanLanes]);
        let gpu = |k, v| Setup { kind: Gpu, kernel: Some(k), variant: Some(v) };
        assert_eq!(
            s,
            [
                Setup { kind: Cpu, kernel: None, variant: None },
                gpu(Workgroup, Old),
                gpu(Workgroup, LeanLanes),
                gpu(Invocation, Old),
                gpu(Invocation, LeanLanes)
            ]
        );
        // The adapter's kernel, in each variant.
        assert_eq!(setups(&[Gpu], &[], &[Old]), [Setup { kind: Gpu, kernel: None, variant: Some(Old) }]);
    }

    #[test]
    fn peaks_of_the_known_gpus_by_name() {
        assert_eq!(known_peak_gbps("NVIDIA H100 80GB HBM3"), Some(3350.0));
        assert_eq!(known_peak_gbps("NVIDIA H100 PCIe"), Some(2000.0));
        assert_eq!(known_peak_gbps("NVIDIA H200"), Some(4800.0));
        assert_eq!(known_peak_gbps("NVIDIA A100-SXM4-80GB"), Some(2039.0));
        assert_eq!(known_peak_gbps("llvmpipe (LLVM 15.0.6, 256 bits)"), None);
    }
}
