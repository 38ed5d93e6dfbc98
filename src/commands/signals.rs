//! Stopping a run cleanly when a scheduler or a user asks: SIGTERM (Slurm at a time limit or
//! preemption, `kill`, Kubernetes), SIGINT (Ctrl-C) and SIGUSR1 (Slurm's `--signal=B:USR1@T`
//! ahead of a limit) all mean "stop, keeping what is done".
//!
//! A world can only be saved at the end of a block, so on the first signal the run finishes
//! the block in progress on every world, checkpoints it and exits with [`EXIT_STOPPED`];
//! `cumulearn resume` then continues bit for bit. Where the block would not end within the
//! grace period (estimated from the last block's duration, or found past it), the process
//! exits at once with the same status: the last checkpoint written stays (the first block is
//! always checkpointed, then one every `--checkpoint-every` seconds). A second Ctrl-C (SIGINT)
//! exits at once with 130, as if it had not been caught; a repeated SIGTERM or SIGUSR1 changes
//! nothing (a scheduler may send both, and to every process of a job).
//!
//! The signals are taken by a thread (signal-hook's iterator), not in a handler, so printing
//! and deciding are ordinary code; the training loop tells it where it is through atomics.

use std::sync::atomic::{AtomicBool, AtomicI32, AtomicU64, Ordering};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

/// The exit status of a run stopped by a signal with its work kept in checkpoint.bin:
/// `cumulearn resume RUN_DIR` continues it (EX_TEMPFAIL of sysexits.h: "try again").
pub const EXIT_STOPPED: i32 = 75;

static REQUESTED: AtomicI32 = AtomicI32::new(0);
static INSTALLED: AtomicBool = AtomicBool::new(false);
/// Milliseconds since `epoch()` at which the block in progress started, +1 (0: no block runs).
static BLOCK_START: AtomicU64 = AtomicU64::new(0);
/// The expected milliseconds of the block in progress and the checkpoint after it (0: unknown).
static BLOCK_EXPECTED: AtomicU64 = AtomicU64::new(0);

fn epoch() -> Instant {
    static EPOCH: OnceLock<Instant> = OnceLock::new();
    *EPOCH.get_or_init(Instant::now)
}

fn now_ms() -> u64 {
    epoch().elapsed().as_millis() as u64
}

/// The signal that asked the run to stop, if one did.
pub fn requested() -> Option<i32> {
    Some(REQUESTED.load(Ordering::SeqCst)).filter(|&s| s != 0)
}

/// Asks the run in progress to stop after its block with a checkpoint, as a first signal
/// does, for a caller that takes the signals itself (the Python module, whose interpreter
/// owns SIGINT): the training loop reads it after every block.
pub fn request(signal: i32) {
    REQUESTED.store(signal, Ordering::SeqCst);
}

/// Forgets a `request`, so that the next run in this process trains: a caller that takes
/// the signals itself clears it before and after each run it asked to stop.
pub fn clear() {
    REQUESTED.store(0, Ordering::SeqCst);
}

/// The signal's name, for messages.
pub fn name(signal: i32) -> &'static str {
    match signal {
        signal_hook::consts::SIGTERM => "SIGTERM",
        signal_hook::consts::SIGINT => "SIGINT",
        signal_hook::consts::SIGUSR1 => "SIGUSR1",
        _ => "a signal",
    }
}

/// The training loop starts a block expected to take `expected` (with its checkpoint).
pub fn block_started(expected: Option<Duration>) {
    BLOCK_EXPECTED.store(expected.map_or(0, |d| d.as_millis() as u64 + 1), Ordering::SeqCst);
    BLOCK_START.store(now_ms() + 1, Ordering::SeqCst);
}

/// The block ended: from here the loop saves and stops by itself when asked.
pub fn block_ended() {
    BLOCK_START.store(0, Ordering::SeqCst);
}

/// Takes SIGTERM, SIGINT and SIGUSR1 for the rest of the process: the first asks the run to
/// stop after the block in progress if that ends within `grace`, else exits at once; a
/// second SIGINT exits at once. Installing twice does nothing.
pub fn install(grace: Duration) -> std::io::Result<()> {
    use signal_hook::consts::{SIGINT, SIGTERM, SIGUSR1};
    if INSTALLED.swap(true, Ordering::SeqCst) {
        return Ok(());
    }
    epoch();
    let mut signals = signal_hook::iterator::Signals::new([SIGTERM, SIGINT, SIGUSR1])?;
    std::thread::Builder::new().name("signals".into()).spawn(move || {
        let Some(first) = signals.forever().next() else { return };
        REQUESTED.store(first, Ordering::SeqCst);
        let deadline = now_ms() + grace.as_millis() as u64;
        let start = BLOCK_START.load(Ordering::SeqCst);
        let expected = BLOCK_EXPECTED.load(Ordering::SeqCst);
        if start != 0 && expected != 0 && start - 1 + expected - 1 > deadline {
            let left = (start - 1 + expected - 1).saturating_sub(now_ms()) as f64 / 1000.0;
            eprintln!("{}: the block in progress would end in about {left:.0} s, past the grace of {} s (--grace); stopping now, the last checkpoint stands (`cumulearn resume` continues from it)", name(first), grace.as_secs_f64());
            std::process::exit(EXIT_STOPPED);
        }
        eprintln!("{}: finishing the block in progress and checkpointing it, then stopping (Ctrl-C again stops at once)", name(first));
        loop {
            for again in signals.pending() {
                if again == SIGINT {
                    eprintln!("SIGINT again: stopping at once; the last checkpoint stands");
                    std::process::exit(128 + SIGINT);
                }
            }
            if BLOCK_START.load(Ordering::SeqCst) != 0 && now_ms() > deadline {
                eprintln!("{}: the block in progress did not end within the grace of {} s (--grace); stopping now, the last checkpoint stands", name(first), grace.as_secs_f64());
                std::process::exit(EXIT_STOPPED);
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    })?;
    Ok(())
}
