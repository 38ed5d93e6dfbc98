//! The CPU step compiled once per instruction set, chosen at run time (docs/cpu.md).
//!
//! `step::run_block_with` and everything it calls are `#[inline(always)]`, so each
//! `#[target_feature]` function below holds its own copy of the whole step with the row
//! kernels of its instruction set (`model::kernel`), its scalar code compiled with the wider
//! instruction set too, which changes no result: Rust never fuses `a * b + c` into an FMA
//! nor reorders float arithmetic. `tests/suite/simd.rs` checks every path the machine has against
//! `Portable`, weight for weight, bit for bit.

use super::step::{self, WorldBlock};

/// Set to an instruction set's name (`portable`, `avx2`, `avx512`) to use it instead of the
/// fastest one the machine has; `portable` is the reference build every path must equal.
pub const ENV: &str = "CUMULEARN_ISA";

/// An instruction set the step is compiled for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Isa {
    /// The target's baseline only (SSE2 on x86-64, NEON on aarch64): runs everywhere.
    Portable,
    /// AVX2 (256-bit vectors).
    Avx2,
    /// AVX-512 F/VL (512-bit vectors).
    Avx512,
}

impl Isa {
    pub const ALL: [Isa; 3] = [Isa::Portable, Isa::Avx2, Isa::Avx512];

    pub fn name(self) -> &'static str {
        match self {
            Isa::Portable => "portable",
            Isa::Avx2 => "avx2",
            Isa::Avx512 => "avx512",
        }
    }

    /// Whether this machine can run it.
    pub fn available(self) -> bool {
        match self {
            Isa::Portable => true,
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma"),
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => {
                std::arch::is_x86_feature_detected!("avx512f") && std::arch::is_x86_feature_detected!("avx512vl")
            }
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    /// The fastest instruction set this machine has, as measured (docs/cpu.md): `choice`.
    pub fn fastest() -> Isa {
        Isa::choice().0
    }

    /// The fastest instruction set this machine has, and why, by CPU family as measured
    /// (docs/cpu.md, "Which instruction set"): AVX-512 on AMD Zen 5 (family 26, 512-bit
    /// pipes; a row of 20 floats is 2 AVX-512 pieces against 3 AVX2 ones), AVX2 wherever else
    /// there is AVX2: AVX-512 measured slower on AMD Zen 4 (family 25, which splits a 512-bit
    /// operation in two) and on Intel Xeon. A family measured otherwise changes `pick`.
    pub fn choice() -> (Isa, &'static str) {
        Isa::pick(Isa::Avx2.available(), Isa::Avx512.available(), cpu_family())
    }

    /// `choice` for a CPU with or without AVX2 and AVX-512, of `family` (`cpu_family`).
    pub fn pick(avx2: bool, avx512: bool, family: Option<(bool, u32)>) -> (Isa, &'static str) {
        match (avx2, avx512, family) {
            (false, _, _) => (Isa::Portable, "no AVX2 on this CPU"),
            (true, false, _) => (Isa::Avx2, "AVX2, the widest vectors this CPU has"),
            (true, true, Some((true, f))) if f >= 0x1a => {
                (Isa::Avx512, "AVX-512: on AMD family 26 (Zen 5) measured 1.05x AVX2 (its 512-bit pipes)")
            }
            (true, true, Some((true, _))) => {
                (Isa::Avx2, "AVX2: on AMD family 25 (Zen 4) AVX-512 measured slower (0.92x)")
            }
            (true, true, _) => (Isa::Avx2, "AVX2: on Intel AVX-512 measured slower"),
        }
    }

    /// The instruction set named by `CUMULEARN_ISA`, else the fastest one. A name this build
    /// does not know, or one the machine lacks, is an error that says which ones it has.
    pub fn from_env() -> crate::Result<Isa> {
        match std::env::var(ENV) {
            Err(_) => Ok(Isa::fastest()),
            Ok(name) => Isa::named(&name),
        }
    }

    /// The instruction set of this name, where the machine runs it.
    pub fn named(name: &str) -> crate::Result<Isa> {
        Isa::ALL.into_iter().find(|i| i.name() == name && i.available()).ok_or_else(|| {
            let available = Isa::ALL.into_iter().filter(|i| i.available()).map(Isa::name).collect();
            crate::Error::Isa { asked: name.to_string(), available }
        })
    }

    /// `step::run_block` in this instruction set's copy.
    pub fn run_block(self, world: WorldBlock) {
        assert!(self.available(), "{} is not available on this machine", self.name());
        match self {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: the machine has the features (checked above).
            Isa::Avx2 => unsafe { x86::run_block_avx2(world) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: as above.
            Isa::Avx512 => unsafe { x86::run_block_avx512(world) },
            _ => step::run_block(world),
        }
    }
}

/// Whether the CPU is AMD's, and its family (base plus extended, as AMD and Intel number
/// them): `None` off x86-64.
pub fn cpu_family() -> Option<(bool, u32)> {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::__cpuid;
        // `__cpuid` is safe from Rust 1.88 on and has no preconditions on x86-64 before it.
        #[allow(unused_unsafe)]
        // SAFETY: CPUID leaves 0 and 1 exist on every x86-64 CPU.
        let (vendor, id) = unsafe { (__cpuid(0), __cpuid(1)) };
        let amd = [vendor.ebx, vendor.edx, vendor.ecx] == [0x6874_7541, 0x6974_6e65, 0x444d_4163];
        let base = (id.eax >> 8) & 0xf;
        Some((amd, base + if base == 0xf { (id.eax >> 20) & 0xff } else { 0 }))
    }
    #[cfg(not(target_arch = "x86_64"))]
    None
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::*;
    use crate::model::kernel::{Avx2, Avx512};

    // FMA inlines `libm`'s `mul_add`s (without it each is a call to `fma`); Rust counts
    // "fma" as part of "avx512f". That changes no other result: the compiler emits a fused
    // multiply-add only where the source calls `mul_add`.
    #[target_feature(enable = "avx2,fma")]
    pub fn run_block_avx2(world: WorldBlock) {
        step::run_block_with(Avx2::new(), world)
    }

    #[target_feature(enable = "avx512f,avx512vl")]
    pub fn run_block_avx512(world: WorldBlock) {
        step::run_block_with(Avx512::new(), world)
    }
}
