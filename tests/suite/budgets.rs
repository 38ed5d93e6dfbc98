//! Inputs that would exhaust the machine are refused before anything that scales with them
//! is allocated: each command runs under an address-space limit (`ulimit -v`) far below what
//! the input asks for, so a missed check fails the test (an allocation error, a kill) instead
//! of taking the machine down.

use std::process::{Command, Output};

/// The address space each command may map: enough for the binary, its threads and a small
/// batch, and a ten-thousandth of what the refused inputs need.
const LIMIT_KB: u64 = 3 << 20;

/// `cumulearn ARGS` under `ulimit -v LIMIT_KB`.
fn limited(args: &[&str]) -> Output {
    let mut cmd = Command::new("bash");
    cmd.arg("-c").arg(format!("ulimit -v {LIMIT_KB} && exec \"$0\" \"$@\"")).arg(env!("CARGO_BIN_EXE_cumulearn"));
    cmd.args(args).output().expect("bash runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn a_bench_size_larger_than_memory_is_refused_by_name_and_the_others_run() {
    let o = limited(&["bench", "--backend", "cpu", "--worlds", "100000000", "--steps", "10"]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("--worlds 100,000,000: needs") && e.contains("available") && e.contains("worlds fit"), "{e}");
    let o = limited(&["bench", "--backend", "cpu", "--worlds", "8,100000000", "--steps", "400", "--repeats", "1"]);
    let e = stderr(&o);
    assert!(o.status.success(), "{e}");
    assert!(e.contains("not timed: --worlds 100,000,000"), "{e}");
    let table = String::from_utf8_lossy(&o.stdout);
    assert!(table.lines().any(|l| l.starts_with("cpu") && l.split_whitespace().any(|w| w == "8")), "{table}");
}

#[test]
fn a_sampled_sweep_larger_than_memory_is_refused_before_a_point_is_drawn() {
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("huge.toml");
    std::fs::write(
        &config,
        "[run]\nconditions = [\"intrinsic\"]\nseeds = 1\n[sweep]\nmethod = \"sobol\"\npoints = 1000000000\n[sweep.axes]\n\"learning.Re\" = { log_uniform = [2.0, 50.0] }\n",
    )
    .unwrap();
    let out = dir.path().join("run");
    let o =
        limited(&["sweep", "--config", config.to_str().unwrap(), "--backend", "cpu", "--out", out.to_str().unwrap()]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("the batch of 1,000,000,000 worlds needs") && e.contains("--shard"), "{e}");
    // (Drawing the 10^9 points would take 8 GB for their coordinates alone: past the limit,
    // an allocation failure and not this refusal.)
    assert!(!out.exists(), "a refused run leaves no directory");
}
