//! The floating-point environment the step runs in: subnormal numbers flushed to zero.
//!
//! The codes' far factors reach 2^-64 and their products over three dimensions underflow, so
//! far weights and row sums become subnormal (docs/cpu.md). On many x86 CPUs (Intel's above
//! all) every operation on a subnormal operand or result takes a microcode assist of about a
//! hundred cycles, which cost 40–45% of the step there. So the step runs with subnormal
//! results flushed to zero and subnormal operands read as zero: FTZ and DAZ in the MXCSR on
//! x86-64, FZ in the FPCR on aarch64 (docs/model.md: a reading of the model's arithmetic).
//! [`Flush`] sets them in the calling thread and puts the previous state back when dropped,
//! so a library user's own threads and the code around a block are untouched.
//!
//! Every instruction set of a target obeys the same control register (scalar SSE, AVX2 and
//! AVX-512 alike), so all of them still give the same bits. On other targets the step keeps
//! IEEE subnormals ([`MODE`] says which).

/// What [`Flush`] does on this target, for logs and benchmark tables.
#[cfg(target_arch = "x86_64")]
pub const MODE: &str = "ftz+daz";
#[cfg(target_arch = "aarch64")]
pub const MODE: &str = "fz";
#[cfg(not(any(target_arch = "x86_64", target_arch = "aarch64")))]
pub const MODE: &str = "off";

/// Subnormal results flushed to zero and subnormal operands read as zero in this thread,
/// while the value lives; the thread's previous control word comes back on drop.
#[must_use = "the flush lasts only as long as the guard"]
pub struct Flush {
    #[cfg_attr(not(any(target_arch = "x86_64", target_arch = "aarch64")), allow(dead_code))]
    saved: u64,
}

impl Flush {
    /// Starts flushing subnormals in the calling thread.
    #[inline]
    pub fn subnormals() -> Flush {
        let saved = control::read();
        control::write(saved | control::FLUSH);
        Flush { saved }
    }
}

impl Drop for Flush {
    #[inline]
    fn drop(&mut self) {
        control::write(self.saved);
    }
}

/// Whether the calling thread flushes subnormals now (both bits set, where there are two).
pub fn flushing() -> bool {
    control::FLUSH != 0 && control::read() & control::FLUSH == control::FLUSH
}

#[cfg(target_arch = "x86_64")]
mod control {
    use std::arch::asm;

    /// MXCSR bit 15 (FTZ: flush subnormal results) and bit 6 (DAZ: subnormal inputs are 0).
    pub const FLUSH: u64 = (1 << 15) | (1 << 6);

    #[inline]
    pub fn read() -> u64 {
        let mut csr: u32 = 0;
        // SAFETY: stores the 32-bit MXCSR into a local.
        unsafe { asm!("stmxcsr [{}]", in(reg) &mut csr, options(nostack, preserves_flags)) };
        csr as u64
    }

    #[inline]
    pub fn write(v: u64) {
        let csr = v as u32;
        // SAFETY: loads a control word read from MXCSR with only FTZ/DAZ changed, both of
        // which every x86-64 CPU with SSE2 supports; no reserved bit is set.
        unsafe { asm!("ldmxcsr [{}]", in(reg) &csr, options(nostack, preserves_flags)) };
    }
}

#[cfg(target_arch = "aarch64")]
mod control {
    use std::arch::asm;

    /// FPCR bit 24 (FZ: subnormal inputs and results of single and double precision are 0).
    pub const FLUSH: u64 = 1 << 24;

    #[inline]
    pub fn read() -> u64 {
        let v: u64;
        // SAFETY: reads the FPCR.
        unsafe { asm!("mrs {}, fpcr", out(reg) v, options(nomem, nostack, preserves_flags)) };
        v
    }

    #[inline]
    pub fn write(v: u64) {
        // SAFETY: writes back the FPCR read above with only FZ changed.
        unsafe { asm!("msr fpcr, {}", in(reg) v, options(nostack, preserves_flags)) };
    }
}

#[cfg(not(any(target_arch = "x86_64", target_arch = "aarch64")))]
mod control {
    pub const FLUSH: u64 = 0;
    pub fn read() -> u64 {
        0
    }
    pub fn write(_: u64) {}
}

#[cfg(test)]
mod tests {
    use super::*;

    // Through a black box, so the compiler cannot fold the arithmetic at build time, where
    // the control register does not apply.
    fn mul(a: f32, b: f32) -> f32 {
        std::hint::black_box(a) * std::hint::black_box(b)
    }

    #[test]
    #[cfg(any(target_arch = "x86_64", target_arch = "aarch64"))]
    fn flushes_inside_the_guard_and_restores_after() {
        let tiny = f32::from_bits(1 << 20); // a subnormal, 2^-129 or so
        assert!(tiny.is_subnormal());
        assert!(!flushing());
        // 2^-70 · 2^-70 = 2^-140 is subnormal in IEEE arithmetic.
        let a = 2f32.powi(-70);
        assert_eq!(mul(a, a), 2f32.powi(-140));
        assert!(mul(a, a).is_subnormal());
        {
            let _f = Flush::subnormals();
            assert!(flushing());
            assert_eq!(mul(a, a).to_bits(), 0, "a subnormal result is flushed to +0");
            assert_eq!(mul(tiny, 2f32.powi(20)), 0.0, "a subnormal operand reads as 0");
            {
                let _inner = Flush::subnormals();
                assert!(flushing());
            }
            assert!(flushing(), "an inner guard restores the outer one's state");
        }
        assert!(!flushing());
        assert!(mul(a, a).is_subnormal());
        assert_eq!(mul(tiny, 2f32.powi(20)), f32::from_bits(1 << 20) * 2f32.powi(20));
    }

    #[test]
    fn other_threads_are_untouched() {
        use std::sync::{Arc, Barrier};
        // A thread started before the guard (new threads copy their creator's environment).
        let (set, checked) = (Arc::new(Barrier::new(2)), Arc::new(Barrier::new(2)));
        let (s, c) = (set.clone(), checked.clone());
        let other = std::thread::spawn(move || {
            s.wait();
            let seen = flushing();
            c.wait();
            seen
        });
        let f = Flush::subnormals();
        set.wait();
        checked.wait();
        drop(f);
        assert!(!other.join().unwrap(), "another thread's environment changed");
    }
}
