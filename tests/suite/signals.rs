//! A run told to stop (SIGTERM, as Slurm does at a time limit; Ctrl-C) keeps its work: it
//! checkpoints, exits with status 75, and `resume` finishes it bit for bit. A second Ctrl-C
//! stops it at once.

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// 4 worlds × 3,000 trials in 30 blocks: a few seconds, long enough to be stopped in the middle.
const RUN: &str =
    "[run]\nconditions = [\"intrinsic\", \"sub-tasks\"]\nseeds = 2\ntrials = 3000\ntest_every = 100\ntest_trials = 5\n";

/// The same worlds in two long blocks (about a second each on 2 cores): a signal after the first
/// lands early in the second, long before it ends.
const LONG: &str = "[run]\nconditions = [\"intrinsic\", \"sub-tasks\"]\nseeds = 2\ntrials = 40000\ntest_every = 20000\ntest_trials = 5\n";

fn start(config: &Path, out: &Path, extra: &[&str]) -> Child {
    Command::new(env!("CARGO_BIN_EXE_cumulearn"))
        .args(["train", "--backend", "cpu", "--config", config.to_str().unwrap(), "--out", out.to_str().unwrap(), "-q"])
        .args(extra)
        .stderr(Stdio::piped())
        .spawn()
        .expect("runs")
}

fn signal(child: &Child, name: &str) {
    let ok = Command::new("kill").args([format!("-{name}"), child.id().to_string()]).status().unwrap();
    assert!(ok.success());
}

/// Waits for the run's first checkpoint (written after its first block) and says how long that
/// took from `started`: about one block's cost, which the next block takes again.
fn first_checkpoint(out: &Path, started: Instant) -> Duration {
    while !out.join("checkpoint.bin").exists() {
        assert!(started.elapsed() < Duration::from_secs(60), "no checkpoint in {}", out.display());
        std::thread::sleep(Duration::from_millis(10));
    }
    started.elapsed()
}

fn resume(out: &Path) {
    let o =
        Command::new(env!("CARGO_BIN_EXE_cumulearn")).args(["resume", out.to_str().unwrap(), "-q"]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

fn finish(child: Child) -> (Option<i32>, String) {
    let o = child.wait_with_output().unwrap();
    (o.status.code(), String::from_utf8_lossy(&o.stderr).into_owned())
}

#[test]
fn a_stop_signal_checkpoints_the_block_and_resume_finishes_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("run.toml");
    std::fs::write(&cfg, RUN).unwrap();
    let whole = dir.path().join("whole");
    let (code, e) = finish(start(&cfg, &whole, &[]));
    assert_eq!(code, Some(0), "{e}");

    let stopped = dir.path().join("stopped");
    let child = start(&cfg, &stopped, &[]);
    first_checkpoint(&stopped, Instant::now());
    signal(&child, "TERM");
    // Slurm may signal again (TERM after USR1, or every process of the job): that changes nothing.
    signal(&child, "TERM");
    let (code, e) = finish(child);
    assert_eq!(code, Some(75), "{e}");
    assert!(e.contains("stopped by SIGTERM with a checkpoint at"), "{e}");
    assert!(!stopped.join("summary.json").exists(), "stopped before the end");
    let at: u32 = e.split("checkpoint at ").nth(1).unwrap().split(' ').next().unwrap().parse().unwrap();
    assert!(at < 3000 && at.is_multiple_of(100), "a block's end: {e}");
    let rows = std::fs::read_to_string(stopped.join("curves.csv")).unwrap().lines().count() - 1;
    assert_eq!(rows, 4 * at as usize / 100, "every finished block written, none after: {e}");
    resume(&stopped);
    assert!(std::fs::read(stopped.join("curves.csv")).unwrap() == std::fs::read(whole.join("curves.csv")).unwrap());
}

#[test]
fn a_second_ctrl_c_stops_at_once_and_the_last_checkpoint_stands() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("run.toml");
    std::fs::write(&cfg, LONG).unwrap();
    let out = dir.path().join("run");
    let started = Instant::now();
    let child = start(&cfg, &out, &[]);
    let block = first_checkpoint(&out, started);
    // The two signals apart (not merged into one), both well inside the second block.
    let apart = Duration::from_millis(20);
    assert!(block > 10 * apart, "the first block took {block:?}: too short to signal twice inside the next");
    signal(&child, "INT");
    std::thread::sleep(apart);
    signal(&child, "INT");
    let (code, e) = finish(child);
    assert_eq!(code, Some(130), "{e}");
    assert!(e.contains("SIGINT again: stopping at once"), "{e}");
    // The run continues from its last checkpoint, cutting curves.csv back to it.
    resume(&out);
    let rows = std::fs::read_to_string(out.join("curves.csv")).unwrap().lines().count() - 1;
    assert_eq!(rows, 4 * 2);
}

#[test]
fn a_block_longer_than_the_grace_is_left_and_the_last_checkpoint_stands() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("run.toml");
    std::fs::write(&cfg, LONG).unwrap();
    let out = dir.path().join("run");
    let started = Instant::now();
    let child = start(&cfg, &out, &["--grace", "0.05"]);
    let block = first_checkpoint(&out, started);
    let t = Instant::now();
    signal(&child, "TERM");
    let (code, e) = finish(child);
    assert_eq!(code, Some(75), "{e}");
    assert!(e.contains("past the grace of 0.05 s"), "{e}");
    assert!(t.elapsed() < block / 2, "at once ({:?}), not after the block ({block:?})", t.elapsed());
    resume(&out);
    assert!(out.join("summary.json").exists());
}

#[test]
fn a_halving_sweep_stopped_by_a_signal_resumes_to_the_same_rungs_and_curves() {
    // 4 points, ranked at three rungs: the signal lands before, between or at them.
    let halving = "[run]\nconditions = [\"intrinsic\"]\nseeds = 1\ntrials = 6000\ntest_every = 100\ntest_trials = 5\n\n[sweep.axes]\n\"learning.eta_a_arm\" = [0.02, 0.2, 0.6, 2.0]\n\n[sweep.halving]\nrungs = [500, 1000, 2000]\nkeep = 0.5\n";
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("run.toml");
    std::fs::write(&cfg, halving).unwrap();
    let whole = dir.path().join("whole");
    let (code, e) = finish(start(&cfg, &whole, &[]));
    assert_eq!(code, Some(0), "{e}");
    let stopped = dir.path().join("stopped");
    let child = start(&cfg, &stopped, &["--checkpoint-every", "0"]);
    first_checkpoint(&stopped, Instant::now());
    signal(&child, "TERM");
    let (code, e) = finish(child);
    assert_eq!(code, Some(75), "{e}");
    resume(&stopped);
    let read = |d: &Path, f: &str| std::fs::read_to_string(d.join(f)).unwrap();
    assert!(read(&stopped, "curves.csv") == read(&whole, "curves.csv"), "{e}");
    let stops = |d: &Path| {
        let s: serde_json::Value = serde_json::from_str(&read(d, "summary.json")).unwrap();
        s["per_world"].as_array().unwrap().iter().map(|w| w["stopped_at"].clone()).collect::<Vec<_>>()
    };
    assert_eq!(stops(&stopped), stops(&whole));
}
