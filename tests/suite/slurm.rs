//! `cumulearn slurm submit` on a real Slurm (.ci/slurm-setup.sh brings up one node): a sweep
//! as 3 shards merges to the one-batch run byte for byte, and a shard signalled mid-run (as at
//! a time limit) is requeued and finishes with the same bytes. Skipped, saying why, where
//! Slurm is not there, unless CUMULEARN_REQUIRE_SLURM=1 (CI), which makes that a failure.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

fn cumulearn(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_cumulearn")).args(args).output().expect("runs")
}

fn text(o: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

/// Whether a Slurm controller answers here; otherwise skips, or fails under CUMULEARN_REQUIRE_SLURM=1.
fn slurm_is_up() -> bool {
    let why = match Command::new("sinfo").args(["-h", "-o", "%T"]).output() {
        Err(e) => format!("no Slurm here (`sinfo`: {e}); .ci/slurm-setup.sh installs and starts one"),
        Ok(o) if !o.status.success() => {
            format!("Slurm does not answer (`sinfo`: {}); .ci/slurm-setup.sh starts it", text(&o).trim())
        }
        Ok(o) if text(&o).trim().is_empty() => "Slurm has no node; .ci/slurm-setup.sh configures one".to_string(),
        Ok(_) => return true,
    };
    if std::env::var("CUMULEARN_REQUIRE_SLURM").as_deref() == Ok("1") {
        panic!("CUMULEARN_REQUIRE_SLURM=1 but {why}");
    }
    eprintln!("skipped: {why}");
    false
}

/// The state of job `id` (`ARRAY_TASK` or a plain id) and its pending reason.
fn state(id: &str) -> String {
    let o = Command::new("squeue").args(["-h", "-r", "-t", "all", "-j", id, "-o", "%i %T %r"]).output().unwrap();
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    out.lines().find(|l| l.starts_with(&format!("{id} "))).map(|l| l[id.len() + 1..].to_string()).unwrap_or_default()
}

fn wait_for(what: &str, limit: Duration, mut done: impl FnMut() -> bool) {
    let t = Instant::now();
    while !done() {
        assert!(t.elapsed() < limit, "{what}: not within {limit:?}");
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// The job ids `slurm submit` recorded in DIR/slurm/jobs.toml: (array, merge).
fn job_ids(dir: &Path) -> (String, String) {
    let t: toml::Table = std::fs::read_to_string(dir.join("slurm/jobs.toml")).unwrap().parse().unwrap();
    let id = |k: &str| t[k].as_str().unwrap().to_string();
    (id("array"), id("merge"))
}

/// `cumulearn slurm submit --config CFG --shards N --out OUT` and then `more`.
fn slurm_submit(cfg: &Path, shards: u32, out: &Path, more: &[&str]) -> Output {
    let shards = shards.to_string();
    let mut args =
        vec!["slurm", "submit", "--config", cfg.to_str().unwrap(), "--shards", &shards, "--out", out.to_str().unwrap()];
    args.extend_from_slice(more);
    cumulearn(&args)
}

/// Submits `config` as 3 shards into DIR/cluster; returns the config file and DIR/cluster.
fn submit(dir: &Path, config: &str) -> (PathBuf, PathBuf) {
    let cfg = dir.join("sweep.toml");
    std::fs::write(&cfg, config).unwrap();
    let out = dir.join("cluster");
    let o = slurm_submit(&cfg, 3, &out, &[]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("submitted: shards as array job"), "{}", text(&o));
    (cfg, out)
}

/// The batch of `config` run at once, here, into DIR/whole.
fn whole(config: &Path) -> PathBuf {
    let whole = config.with_file_name("whole");
    let o = cumulearn(&[
        "train",
        "--backend",
        "cpu",
        "--config",
        config.to_str().unwrap(),
        "--out",
        whole.to_str().unwrap(),
        "-q",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    whole
}

fn wait_for_merge(out: &Path, merge: &str, limit: Duration) {
    wait_for("the merge job", limit, || {
        let s = state(merge);
        assert!(
            !s.starts_with("FAILED") && !s.contains("DependencyNeverSatisfied"),
            "merge job {merge}: {s}; {}",
            logs(out)
        );
        s.starts_with("COMPLETED")
    });
}

fn logs(out: &Path) -> String {
    let mut all = String::new();
    for f in ["shard-0.out", "shard-1.out", "shard-2.out", "merge.out"] {
        all += &format!("--- {f}\n{}\n", std::fs::read_to_string(out.join("slurm").join(f)).unwrap_or_default());
    }
    all
}

#[test]
fn a_sweep_submitted_as_three_shards_merges_to_the_batch_run_byte_for_byte() {
    if !slurm_is_up() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let sweep = "[run]\nseeds = 2\ntrials = 400\ntest_every = 100\ntest_trials = 5\n\n[sweep.axes]\n\"learning.Re\" = [5.0, 30.0]\n";
    let (cfg, out) = submit(dir.path(), sweep);
    let (_, merge) = job_ids(&out);
    let whole = whole(&cfg);
    wait_for_merge(&out, &merge, Duration::from_secs(150));
    assert!(
        std::fs::read(out.join("curves.csv")).unwrap() == std::fs::read(whole.join("curves.csv")).unwrap(),
        "{}",
        logs(&out)
    );
    assert!(out.join("final_vs_learning_Re.png").exists(), "the figures: {}", logs(&out));
    let o = cumulearn(&["slurm", "status", out.to_str().unwrap()]);
    let status = text(&o);
    assert!(o.status.success(), "{status}");
    assert_eq!(status.lines().filter(|l| l.contains(" 4/4 ") && l.contains("finished")).count(), 3, "{status}");
    assert!(status.lines().last().unwrap().contains("merged"), "{status}");
}

#[test]
fn a_shard_signalled_mid_run_is_requeued_and_finishes_with_the_same_bytes() {
    if !slurm_is_up() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    // 6 worlds, 2 a shard, 10 blocks: a shard runs some seconds.
    let sweep = "[run]\nconditions = [\"intrinsic\"]\nseeds = 3\ntrials = 5000\ntest_every = 500\ntest_trials = 5\n\n[sweep.axes]\n\"learning.Re\" = [5.0, 30.0]\n";
    let (cfg, out) = submit(dir.path(), sweep);
    let (array, merge) = job_ids(&out);
    let task = format!("{array}_1");
    let shard = out.join("shards/1");
    wait_for("shard 1's first checkpoint", Duration::from_secs(120), || shard.join("checkpoint.bin").exists());
    assert!(!shard.join("summary.json").exists(), "shard 1 finished before it could be signalled");
    // As at a time limit: TERM to the job's shell and its processes.
    let o = Command::new("scancel").args(["--signal=TERM", "--full", &task]).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let log = out.join("slurm/shard-1.out");
    wait_for("the requeue", Duration::from_secs(60), || {
        std::fs::read_to_string(&log).unwrap_or_default().contains("requeueing")
    });
    // Slurm holds a requeued job back for its credential's lifetime (`AuthInfo=cred_expire`,
    // 10 s in .ci/slurm-setup.sh, 120 s by default); a start forced sooner can fail with "Job
    // credential revoked", so the test waits it out.
    let whole = whole(&cfg);
    wait_for_merge(&out, &merge, Duration::from_secs(300));
    let shard_log = std::fs::read_to_string(&log).unwrap();
    assert!(shard_log.contains("stopped by SIGTERM with a checkpoint at"), "{}", logs(&out));
    assert!(shard_log.contains("start 2"), "resumed in a second start: {}", logs(&out));
    assert!(
        std::fs::read(out.join("curves.csv")).unwrap() == std::fs::read(whole.join("curves.csv")).unwrap(),
        "{}",
        logs(&out)
    );
}

#[test]
fn a_dry_run_writes_scripts_that_call_this_binary_and_submits_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("sweep.toml");
    std::fs::write(&cfg, "[run]\nseeds = 2\ntrials = 400\n").unwrap();
    let out = dir.path().join("cluster");
    let o = slurm_submit(
        &cfg,
        4,
        &out,
        &[
            "--time",
            "04:00:00",
            "--partition",
            "gpu",
            "--gpus-per-task",
            "1",
            "--sbatch-arg=--account=lab",
            "--dry-run",
        ],
    );
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("not submitted (--dry-run)"), "{}", text(&o));
    let array = std::fs::read_to_string(out.join("slurm/array.sbatch")).unwrap();
    let bin = Path::new(env!("CARGO_BIN_EXE_cumulearn")).canonicalize().unwrap();
    for line in [
        "#SBATCH --array=0-3",
        "#SBATCH --requeue",
        "#SBATCH --signal=B:USR1@120",
        "#SBATCH --time=04:00:00",
        "#SBATCH --partition=gpu",
        "#SBATCH --gpus-per-task=1",
        "#SBATCH --account=lab",
        &format!("bin={}", bin.display()),
        "--shard slurm/4",
        "--backend gpu",
        "scontrol requeue",
    ] {
        assert!(array.contains(line), "wanted `{line}` in:\n{array}");
    }
    let merge = std::fs::read_to_string(out.join("slurm/merge.sbatch")).unwrap();
    assert!(
        merge.contains("merge \"$dir/shards\" --out \"$dir\" --force") && merge.contains("--account=lab"),
        "{merge}"
    );
    assert!(!merge.contains("--time"), "the time limit is the shards': {merge}");
    // The resolved config, as every shard will run it; no job ids.
    let config = std::fs::read_to_string(out.join("slurm/config.toml")).unwrap();
    assert!(config.contains("seeds = 2") && config.contains("[learning]"), "{config}");
    assert_eq!(std::fs::read_to_string(out.join("slurm/jobs.toml")).unwrap().trim(), "shards = 4");
    // The directory is taken now: again only with --force; more shards than worlds never.
    let o = slurm_submit(&cfg, 4, &out, &["--dry-run"]);
    assert!(!o.status.success() && text(&o).contains("--force"), "{}", text(&o));
    let o = slurm_submit(&cfg, 7, &out, &["--dry-run"]);
    assert!(!o.status.success() && text(&o).contains("the batch has only 6 worlds"), "{}", text(&o));
}

#[test]
fn a_sampled_sweep_submitted_names_its_drawn_points_and_halving_is_refused_in_shards() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("sobol.toml");
    let sweep = "[run]\nconditions = [\"intrinsic\"]\nseeds = 1\ntrials = 1000\n\n[sweep]\nmethod = \"sobol\"\npoints = 4\nseed = 3\n\n[sweep.axes]\n\"learning.Re\" = { log_uniform = [2.0, 50.0] }\n";
    std::fs::write(&cfg, sweep).unwrap();
    let out = dir.path().join("cluster");
    let o = slurm_submit(&cfg, 2, &out, &["--dry-run"]);
    assert!(o.status.success(), "{}", text(&o));
    let config = std::fs::read_to_string(out.join("slurm/config.toml")).unwrap();
    assert!(
        config.contains("method = \"list\"") && config.contains("sampled = \"sobol, 4 points, seed 3\""),
        "{config}"
    );
    std::fs::write(&cfg, format!("{sweep}\n[sweep.halving]\nrungs = [500]\nkeep = 0.5\n")).unwrap();
    let o = slurm_submit(&cfg, 2, &dir.path().join("halved"), &["--dry-run"]);
    assert!(!o.status.success() && text(&o).contains("--shards 1"), "{}", text(&o));
}
