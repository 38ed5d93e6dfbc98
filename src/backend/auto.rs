//! Which backend `--backend auto` takes for a batch: a pure function of what the adapter
//! probe found, the batch's worlds and the CPU threads, over a stated throughput model
//! (docs/commands.md, "train").
//!
//! The model, in world-steps per second:
//! - the CPU backend steps each world on one thread, so it runs `min(worlds, threads)`
//!   threads at `CPU_PER_THREAD` each;
//! - a GPU runs every world at once, each at the latency of one step (`GPU_PER_WORLD`),
//!   up to the device's bound (`GPU_BOUND`).
//!
//! So a small batch (the paper's 30 worlds) goes to the CPU, whose one world on one thread
//! steps about 15 times as fast as one world on a GPU, and a large one to the GPU: on 16
//! threads the GPU wins from 248 worlds on. A model and not a calibration: a calibration
//! would compile the step shader (30 s on llvmpipe, unknown on a new driver) and time both
//! backends before every run, and its cache would need a key that names the driver, the
//! build and the machine's load; the model costs nothing, its numbers are printed with the
//! decision, and `--backend cpu|gpu` overrides it. The first measurement on a hardware GPU
//! replaces the GPU's two figures.

/// World-steps per second of the CPU backend per thread: about 0.87 M per CPU-second at 64
/// worlds and 0.84 M at 4,096, measured on a 2-vCPU AMD EPYC (family 25, AVX2) with the flush
/// (docs/cpu.md, "The flush and the stall fixes, measured").
pub const CPU_PER_THREAD: f64 = 850_000.0;

/// World-steps per second of one world on a hardware GPU: one step's latency, about 18 µs
/// for the workgroup kernel on an H100 (docs/gpu.md, "Cost model per world-step"; reasoned,
/// not measured), so about 1.65 M world-steps/s at the paper's 30 worlds.
pub const GPU_PER_WORLD: f64 = 55_000.0;

/// The most world-steps per second a GPU gives however many worlds it holds: the memory
/// bound of the workgroup kernel on an H100 SXM, 3.35 TB/s over 42,300 bytes a world-step
/// (docs/gpu.md; reasoned, not measured).
pub const GPU_BOUND: f64 = 79_000_000.0;

/// What the adapter probe found.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Adapter {
    /// No adapter at all (no driver, loader or device).
    None,
    /// Only a software one (a CPU-type adapter such as llvmpipe): several times slower than
    /// the CPU backend at every batch size (docs/gpu.md, "Performance").
    Software,
    /// An adapter that exists and failed to open.
    Failed,
    /// A hardware GPU (discrete, integrated or virtual).
    Hardware,
}

/// The backend `auto` takes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Choice {
    Cpu,
    Gpu,
    /// None: the adapter failed, which is an error naming it, not a reason to run elsewhere
    /// unasked.
    Refuse,
}

/// `auto`'s decision with the numbers it was made on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Decision {
    pub choice: Choice,
    pub adapter: Adapter,
    pub worlds: usize,
    pub threads: usize,
    /// The model's world-steps per second on the CPU backend.
    pub cpu: f64,
    /// The model's world-steps per second on the GPU (`None` without a hardware adapter).
    pub gpu: Option<f64>,
}

/// The model's world-steps per second of the CPU backend on `threads` threads.
pub fn cpu_rate(worlds: usize, threads: usize) -> f64 {
    worlds.min(threads.max(1)) as f64 * CPU_PER_THREAD
}

/// The model's world-steps per second of a hardware GPU.
pub fn gpu_rate(worlds: usize) -> f64 {
    (worlds as f64 * GPU_PER_WORLD).min(GPU_BOUND)
}

/// The backend for a batch of `worlds` worlds, given what the probe found and the CPU
/// threads the CPU backend would step them on. A tie goes to the CPU, the reference.
pub fn auto(adapter: Adapter, worlds: usize, threads: usize) -> Decision {
    let cpu = cpu_rate(worlds, threads);
    let (choice, gpu) = match adapter {
        Adapter::None | Adapter::Software => (Choice::Cpu, None),
        Adapter::Failed => (Choice::Refuse, None),
        Adapter::Hardware => {
            let gpu = gpu_rate(worlds);
            (if gpu > cpu { Choice::Gpu } else { Choice::Cpu }, Some(gpu))
        }
    };
    Decision { choice, adapter, worlds, threads, cpu, gpu }
}

/// World-steps per second as people read them: "1.7 M".
fn rate(r: f64) -> String {
    format!("{:.1} M", r / 1e6)
}

impl Decision {
    /// The line `auto` prints, naming the adapter as `describe` gives it (or why there is
    /// none) and the model's numbers.
    pub fn message(&self, adapter: &str) -> String {
        let worlds = crate::text::with_commas(self.worlds as u64);
        let cpu = format!("about {} world-steps/s on {} CPU threads", rate(self.cpu), self.threads);
        match (self.adapter, self.choice, self.gpu) {
            (Adapter::None, ..) => format!("backend auto: {adapter}; using the CPU backend"),
            (Adapter::Software, ..) => format!(
                "backend auto: only the software adapter {adapter} (slower than the CPU backend); using the CPU backend, --backend gpu forces it"
            ),
            (Adapter::Failed, ..) => format!("backend auto: the GPU adapter failed ({adapter}); --backend cpu runs without it"),
            (Adapter::Hardware, choice, gpu) => {
                let gpu = rate(gpu.unwrap_or(0.0));
                let model = "the model of backend::auto, docs/commands.md";
                if choice == Choice::Gpu {
                    format!("backend auto: {worlds} worlds, about {gpu} world-steps/s on GPU adapter {adapter} against {cpu} ({model}); using the GPU, --backend cpu forces the CPU")
                } else {
                    format!("backend auto: {worlds} worlds, {cpu} against about {gpu} on GPU adapter {adapter} ({model}); using the CPU backend, --backend gpu forces the GPU")
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn without_an_adapter_the_cpu_at_any_batch() {
        for worlds in [1, 30, 16_384, 1 << 20] {
            let d = auto(Adapter::None, worlds, 16);
            assert_eq!((d.choice, d.gpu), (Choice::Cpu, None), "{worlds} worlds");
        }
        let m = auto(Adapter::None, 30, 16).message("no GPU adapter (no Vulkan loader)");
        assert_eq!(m, "backend auto: no GPU adapter (no Vulkan loader); using the CPU backend");
    }

    #[test]
    fn a_software_adapter_only_is_passed_over_at_any_batch() {
        for worlds in [1, 30, 65_536] {
            assert_eq!(auto(Adapter::Software, worlds, 2).choice, Choice::Cpu, "{worlds} worlds");
        }
        let m = auto(Adapter::Software, 65_536, 2).message("llvmpipe");
        assert!(m.contains("software adapter llvmpipe") && m.contains("--backend gpu forces it"), "{m}");
    }

    #[test]
    fn a_failing_adapter_is_refused_not_replaced() {
        for worlds in [1, 30, 65_536] {
            assert_eq!(auto(Adapter::Failed, worlds, 16).choice, Choice::Refuse, "{worlds} worlds");
        }
    }

    #[test]
    fn a_hardware_gpu_takes_large_batches_and_the_cpu_small_ones() {
        // The paper's 30 worlds on 16 threads: 16 x 0.85 M = 13.6 M against 30 x 55,000 = 1.65 M.
        let d = auto(Adapter::Hardware, 30, 16);
        assert_eq!((d.choice, d.cpu, d.gpu), (Choice::Cpu, 13_600_000.0, Some(1_650_000.0)));
        // 16,384 worlds: the GPU's bound, 79 M, against the same 13.6 M.
        let d = auto(Adapter::Hardware, 16_384, 16);
        assert_eq!((d.choice, d.cpu, d.gpu), (Choice::Gpu, 13_600_000.0, Some(79_000_000.0)));
        // The crossing on 16 threads: 247 x 55,000 = 13.585 M loses, 248 x 55,000 = 13.64 M wins.
        assert_eq!(auto(Adapter::Hardware, 247, 16).choice, Choice::Cpu);
        assert_eq!(auto(Adapter::Hardware, 248, 16).choice, Choice::Gpu);
        // Fewer worlds than threads leave threads idle: 4 worlds are 4 threads' worth.
        assert_eq!(auto(Adapter::Hardware, 4, 16).cpu, 4.0 * CPU_PER_THREAD);
        // A CPU with more threads than the GPU's bound is worth keeps every batch.
        assert_eq!(auto(Adapter::Hardware, 1 << 20, 100).choice, Choice::Cpu);
    }

    #[test]
    fn the_decision_prints_its_numbers() {
        let m = auto(Adapter::Hardware, 30, 16).message("NVIDIA H100 (Vulkan)");
        assert_eq!(
            m,
            "backend auto: 30 worlds, about 13.6 M world-steps/s on 16 CPU threads against about 1.6 M on GPU adapter NVIDIA H100 (Vulkan) (the model of backend::auto, docs/commands.md); using the CPU backend, --backend gpu forces the GPU"
        );
        let m = auto(Adapter::Hardware, 16_384, 16).message("NVIDIA H100 (Vulkan)");
        assert!(m.starts_with("backend auto: 16,384 worlds, about 79.0 M world-steps/s on GPU adapter NVIDIA H100 (Vulkan) against about 13.6 M world-steps/s on 16 CPU threads"), "{m}");
        assert!(m.ends_with("using the GPU, --backend cpu forces the CPU"), "{m}");
    }
}
