//! The CPU step's per-stage profile (docs/cpu.md, "Where a step's time goes"): `step.rs` marks
//! each stage of step.wgsl with `stage!(name, expr)`.
//!
//! Without the `profile` cargo feature `stage!` is its expression alone: the step compiles to
//! the code it would be without it. With the feature it runs the expression in a closure
//! inside the `#[inline(never)]` function of the stage's name below, so callgrind counts the
//! stage's instructions inclusively under its own name (`cumulearn::model::profile::eval`),
//! and that function adds the time-stamp counter's cycles (`rdtsc`) of its body to this
//! thread's sums, which `run_block_with` folds into the process's totals at each block's end
//! (`flush`) and `take` reads. The closures carry no target features, so the AVX copies of
//! the step call their vector intrinsics out of line in a profiling build: its figures are
//! the portable build's (docs/cpu.md).

/// Marks a stage of the step: `stage!(eval, eval_with(..))`.
#[cfg(feature = "profile")]
macro_rules! stage {
    ($name:ident, $e:expr) => {
        $crate::model::profile::$name(|| $e)
    };
}

/// Marks a stage of the step: without the `profile` feature, the expression alone.
#[cfg(not(feature = "profile"))]
macro_rules! stage {
    ($name:ident, $e:expr) => {
        $e
    };
}

pub(crate) use stage;

/// The stages of a step, in the order they are reported.
pub const STAGES: [&str; 9] = ["sense", "codes", "eval", "learn", "reinforce", "draws", "act", "test", "step"];

macro_rules! stages {
    ($($(#[$doc:meta])* $name:ident = $i:expr;)*) => {
        $(
            $(#[$doc])*
            #[cfg(feature = "profile")]
            #[inline(never)]
            pub fn $name<R>(f: impl FnOnce() -> R) -> R {
                timed::<R, $i>(f)
            }
        )*
    };
}

stages! {
    /// `world::observe`: the senses of s_t.
    sense = 0;
    /// The 20 one-dimensional codes and the windows they make (`agent::*_windows_with`),
    /// and their copies kept for the next step's updates (`PrevWindows`).
    codes = 1;
    /// The read-outs of the eye, the arm and the predictors (`rbf::eval_with`), their
    /// overlap corrections and the predictors' sigmoids.
    eval = 2;
    /// The TD updates of the eye, the arm and the predictors (`rbf::learn_with`).
    learn = 3;
    /// R_t and the error averages (`reinforcement::signal`, `track_errors`).
    reinforce = 4;
    /// The action's random draws (`rng::draw`).
    draws = 5;
    /// The actors' sigmoids and noise, the planned motion and its application (`world::plan`,
    /// `world::apply`), and what the next step reads back; `draws` is marked inside it.
    act = 6;
    /// The test blocks' measures (`count_trap`, the sums of R's parts).
    test = 7;
    /// A whole step; what the other stages leave of it is bookkeeping (the trial's end and
    /// reset, the phase, the block's counters, the marks' own calls).
    step = 8;
}

/// Cycles and calls of each stage, summed over the threads' flushed blocks.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Totals {
    pub cycles: [u64; STAGES.len()],
    pub calls: [u64; STAGES.len()],
    /// Thread-cycles of the blocks' parallel sections: their wall cycles times the threads.
    /// What the steps (`step`) leave of it is the threads' idle time, at the join above all.
    pub pool: u64,
}

#[cfg(feature = "profile")]
mod on {
    use super::{Totals, STAGES};
    use std::cell::Cell;
    use std::sync::Mutex;

    thread_local! {
        static SUMS: Cell<Totals> = const { Cell::new(Totals { cycles: [0; STAGES.len()], calls: [0; STAGES.len()], pool: 0 }) };
    }
    static TOTALS: Mutex<Totals> = Mutex::new(Totals { cycles: [0; STAGES.len()], calls: [0; STAGES.len()], pool: 0 });

    #[inline(always)]
    pub fn now() -> u64 {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: rdtsc has no preconditions on x86-64.
        unsafe {
            std::arch::x86_64::_rdtsc()
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            // Nanoseconds where there is no time-stamp counter.
            use std::time::Instant;
            thread_local!(static START: Instant = Instant::now());
            START.with(|s| s.elapsed().as_nanos() as u64)
        }
    }

    #[inline(always)]
    pub fn timed<R, const I: usize>(f: impl FnOnce() -> R) -> R {
        let t0 = now();
        let r = f();
        let dt = now().wrapping_sub(t0);
        SUMS.with(|c| {
            let mut t = c.get();
            t.cycles[I] += dt;
            t.calls[I] += 1;
            c.set(t);
        });
        r
    }

    pub fn flush() {
        let t = SUMS.with(|c| c.replace(Totals::default()));
        let mut all = TOTALS.lock().unwrap_or_else(|e| e.into_inner());
        for i in 0..STAGES.len() {
            all.cycles[i] += t.cycles[i];
            all.calls[i] += t.calls[i];
        }
    }

    pub fn join(cycles: u64, threads: usize) {
        TOTALS.lock().unwrap_or_else(|e| e.into_inner()).pool += cycles * threads as u64;
    }

    pub fn take() -> Totals {
        flush();
        std::mem::take(&mut *TOTALS.lock().unwrap_or_else(|e| e.into_inner()))
    }
}

#[cfg(feature = "profile")]
use on::timed;

/// Whether this build times the stages (the `profile` feature).
pub const ON: bool = cfg!(feature = "profile");

/// The time-stamp counter (0 without the feature).
#[inline(always)]
pub fn now() -> u64 {
    #[cfg(feature = "profile")]
    return on::now();
    #[cfg(not(feature = "profile"))]
    0
}

/// Notes a block's parallel section: `cycles` of wall time on `threads` threads.
#[inline(always)]
pub fn join(cycles: u64, threads: usize) {
    #[cfg(feature = "profile")]
    on::join(cycles, threads);
    #[cfg(not(feature = "profile"))]
    let _ = (cycles, threads);
}

/// Adds this thread's sums to the process's totals (each block's end).
#[inline(always)]
pub fn flush() {
    #[cfg(feature = "profile")]
    on::flush();
}

/// The process's totals so far, this thread's included, and zero after.
pub fn take() -> Totals {
    #[cfg(feature = "profile")]
    return on::take();
    #[cfg(not(feature = "profile"))]
    Totals::default()
}

/// The cycles a timer records around an empty body (two back-to-back counter reads), which
/// readers of `take` subtract per call: the least of many tries, since an interrupted try
/// only adds.
pub fn overhead() -> u64 {
    #[cfg(feature = "profile")]
    {
        (0..10_000)
            .map(|_| {
                let t0 = on::now();
                on::now().wrapping_sub(t0)
            })
            .min()
            .unwrap_or(0)
    }
    #[cfg(not(feature = "profile"))]
    0
}
