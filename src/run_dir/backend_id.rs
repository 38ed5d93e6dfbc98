//! Which backend ran a run, as the run directory records it (checkpoint.bin, summary.json):
//! the kind, the CPU's instruction set or the GPU's adapter, API and kernel. Here, below the
//! backends, so that the formats that store it do not depend on the code that runs it.

use crate::model::simd::Isa;
use serde::{Deserialize, Serialize};

/// Which compute kernel steps the worlds (docs/gpu.md).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum GpuKernel {
    /// One invocation per world (`shaders/kernels/invocation.wgsl`): each walks its windows
    /// alone; the lanes of a SIMD group read rows of different worlds.
    Invocation,
    /// One workgroup per world (`shaders/kernels/workgroup.wgsl`): the lanes share each
    /// window's rows and read neighbouring addresses; the scalar parts run on one lane.
    Workgroup,
}

impl GpuKernel {
    pub fn name(self) -> &'static str {
        match self {
            GpuKernel::Invocation => "invocation",
            GpuKernel::Workgroup => "workgroup",
        }
    }
}

impl std::fmt::Display for GpuKernel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Which backend ran a run, as data: checkpoint.bin and summary.json store it and `resume`
/// picks its backend from it, so that rewording `Backend::name` (for people) changes nothing.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum BackendId {
    /// The CPU backend, on an instruction set (`None`: not recorded, a run of a version
    /// before there was a choice).
    Cpu { isa: Option<Isa> },
    /// A GPU: the adapter and graphics API as wgpu names them, and the kernel that ran.
    Gpu { adapter: String, api: String, kernel: GpuKernel },
}

impl BackendId {
    pub fn kind(&self) -> BackendKind {
        match self {
            BackendId::Cpu { .. } => BackendKind::Cpu,
            BackendId::Gpu { .. } => BackendKind::Gpu,
        }
    }

    /// The GPU kernel that ran; `None` for the CPU.
    pub fn kernel(&self) -> Option<GpuKernel> {
        match self {
            BackendId::Cpu { .. } => None,
            BackendId::Gpu { kernel, .. } => Some(*kernel),
        }
    }

    /// Whether two backends give the same bits: the CPU backend does on every instruction
    /// set and thread count (`tests/suite/simd.rs`); a GPU only matches itself (docs/gpu.md: the CPU
    /// and a GPU agree within tolerances).
    pub fn same_bits(&self, other: &BackendId) -> bool {
        self.kind() == BackendKind::Cpu && other.kind() == BackendKind::Cpu || self == other
    }
}

/// The identity for people: `cpu ISA` (`cpu` where not recorded) or `gpu (ADAPTER, API,
/// K kernel)`, as `Backend::name` says it less what is no part of the identity (threads).
impl std::fmt::Display for BackendId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            BackendId::Cpu { isa: Some(isa) } => write!(f, "cpu {}", isa.name()),
            BackendId::Cpu { isa: None } => f.write_str("cpu"),
            BackendId::Gpu { adapter, api, kernel } => write!(f, "gpu ({adapter}, {api}, {kernel} kernel)"),
        }
    }
}

/// Which backend a command asks for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BackendKind {
    Cpu,
    Gpu,
    /// The CPU or a hardware GPU adapter, whichever `backend::auto` expects to step this
    /// batch faster (a software adapter such as llvmpipe never: it runs the shaders several
    /// times slower than the CPU backend).
    Auto,
}

impl BackendKind {
    pub const ALL: [BackendKind; 3] = [BackendKind::Cpu, BackendKind::Gpu, BackendKind::Auto];

    /// The name `--backend` and the Python module's `backend=` take.
    pub fn name(self) -> &'static str {
        match self {
            BackendKind::Cpu => "cpu",
            BackendKind::Gpu => "gpu",
            BackendKind::Auto => "auto",
        }
    }
}

impl std::str::FromStr for BackendKind {
    type Err = crate::error::UnknownName;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        crate::error::UnknownName::pick("a backend", s, &BackendKind::ALL.map(|k| (k.name(), k)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_identity_reads_as_the_backend_it_names_without_its_threads() {
        assert_eq!(BackendId::Cpu { isa: Some(Isa::Avx2) }.to_string(), "cpu avx2");
        assert_eq!(BackendId::Cpu { isa: None }.to_string(), "cpu");
        let gpu = BackendId::Gpu {
            adapter: "llvmpipe (LLVM 15.0.6, 256 bits)".into(),
            api: "Vulkan".into(),
            kernel: GpuKernel::Invocation,
        };
        assert_eq!(gpu.to_string(), "gpu (llvmpipe (LLVM 15.0.6, 256 bits), Vulkan, invocation kernel)");
    }
}
