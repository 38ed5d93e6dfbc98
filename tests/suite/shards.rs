//! Shards of a batch (`--shard K/N`) merged back equal the batch run at once, byte for byte;
//! a merge with a shard missing, repeated or from another config is refused, naming it; a
//! batch too large for memory is refused before any work.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn cumulearn(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_cumulearn")).args(args).output().expect("runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// 3 conditions × 2 sweep points × 2 seeds = 12 worlds, 4 test blocks.
const SWEEP: &str = "[run]\nseeds = 2\ntrials = 400\ntest_every = 100\ntest_trials = 5\n\n[sweep.axes]\n\"learning.Re\" = [5.0, 30.0]\n";

fn config(dir: &Path, text: &str) -> PathBuf {
    let path = dir.join("sweep.toml");
    std::fs::write(&path, text).unwrap();
    path
}

fn train(config: &Path, out: &Path, extra: &[&str]) {
    let mut args =
        vec!["train", "--backend", "cpu", "--config", config.to_str().unwrap(), "--out", out.to_str().unwrap(), "-q"];
    args.extend(extra);
    let o = cumulearn(&args);
    assert!(o.status.success(), "{}", stderr(&o));
}

/// Runs shards 0..n of `config` into `parent/K/`.
fn shards(config: &Path, parent: &Path, n: u32, extra: &[&str]) -> Vec<PathBuf> {
    (0..n)
        .map(|k| {
            let out = parent.join(k.to_string());
            let shard = format!("{k}/{n}");
            let mut args = vec!["--shard", shard.as_str()];
            args.extend(extra);
            train(config, &out, &args);
            out
        })
        .collect()
}

fn merge(dirs: &[&Path], out: &Path) -> Output {
    let mut args = vec!["merge"];
    args.extend(dirs.iter().map(|d| d.to_str().unwrap()));
    args.extend(["--out", out.to_str().unwrap()]);
    cumulearn(&args)
}

/// summary.json without its wall time, the one line that may differ.
fn summary_sans_wall(dir: &Path) -> String {
    let text = std::fs::read_to_string(dir.join("summary.json")).unwrap();
    let kept: Vec<&str> = text.lines().filter(|l| !l.trim_start().starts_with("\"wall_seconds\"")).collect();
    assert_eq!(kept.len() + 1, text.lines().count(), "one wall_seconds line");
    kept.join("\n")
}

#[test]
fn merged_shards_equal_the_batch_run_at_once_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = config(dir.path(), SWEEP);
    let whole = dir.path().join("whole");
    train(&cfg, &whole, &[]);
    let parent = dir.path().join("shards");
    let parts = shards(&cfg, &parent, 3, &[]);
    // A shard records which part it is and keeps the whole batch's world numbers.
    let record = std::fs::read_to_string(parts[1].join("shard.toml")).unwrap();
    assert!(record.contains("index = 1") && record.contains("count = 3"), "{record}");
    let rows: Vec<String> =
        std::fs::read_to_string(parts[1].join("curves.csv")).unwrap().lines().skip(1).map(String::from).collect();
    let worlds: Vec<&str> = rows.iter().take(4).map(|r| r.split(',').next().unwrap()).collect();
    assert_eq!(worlds, ["1", "4", "7", "10"], "world i in shard i mod 3");

    // By the parent directory, and by the shard directories in any order.
    let by_parent = dir.path().join("merged");
    let o = merge(&[&parent], &by_parent);
    assert!(o.status.success(), "{}", stderr(&o));
    let by_name = dir.path().join("merged-by-name");
    let o = merge(&[&parts[2], &parts[0], &parts[1]], &by_name);
    assert!(o.status.success(), "{}", stderr(&o));
    for merged in [&by_parent, &by_name] {
        assert!(std::fs::read(merged.join("curves.csv")).unwrap() == std::fs::read(whole.join("curves.csv")).unwrap());
        assert_eq!(summary_sans_wall(merged), summary_sans_wall(&whole));
        assert_eq!(
            std::fs::read(merged.join("config.toml")).unwrap(),
            std::fs::read(whole.join("config.toml")).unwrap()
        );
    }
    let o = cumulearn(&["report", by_parent.to_str().unwrap()]);
    assert!(o.status.success() && String::from_utf8_lossy(&o.stdout).contains("| intrinsic | 30 |"), "{}", stderr(&o));
}

#[test]
fn a_merge_refuses_a_missing_repeated_or_foreign_shard_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let one_block = SWEEP.replace("trials = 400", "trials = 100");
    let cfg = config(dir.path(), &one_block);
    let parts = shards(&cfg, &dir.path().join("a"), 3, &[]);
    let out = dir.path().join("merged");
    let refused = |dirs: &[&Path], says: &[&str]| {
        let o = merge(dirs, &out);
        assert!(!o.status.success());
        for s in says {
            assert!(stderr(&o).contains(s), "wanted `{s}` in: {}", stderr(&o));
        }
        assert!(!out.join("curves.csv").exists());
    };
    let name = |p: &Path| p.display().to_string();
    refused(&[&parts[0], &parts[2]], &["shard 1/3 is missing", &name(&parts[0]), &name(&parts[2])]);
    let copy = dir.path().join("copy-of-1");
    std::fs::create_dir(&copy).unwrap();
    for f in ["shard.toml", "config.toml", "curves.csv", "summary.json"] {
        std::fs::copy(parts[1].join(f), copy.join(f)).unwrap();
    }
    refused(&[&parts[0], &parts[1], &copy, &parts[2]], &["are both shard 1/3", &name(&parts[1]), &name(&copy)]);
    // Another config: other trials; another split: 1/4.
    let other = dir.path().join("other.toml");
    std::fs::write(&other, one_block.replace("test_trials = 5", "test_trials = 6")).unwrap();
    let foreign = dir.path().join("foreign");
    train(&other, &foreign, &["--shard", "1/3"]);
    refused(&[&parts[0], &foreign, &parts[2]], &[&name(&foreign), "another config", "test_trials = 6"]);
    let split = dir.path().join("split");
    train(&cfg, &split, &["--shard", "1/4"]);
    refused(&[&parts[0], &split, &parts[2]], &[&name(&split), "shard 1/4", "another split"]);
    let whole = dir.path().join("whole");
    train(&cfg, &whole, &[]);
    refused(&[&parts[0], &parts[1], &parts[2], &whole], &[&name(&whole), "is not a shard"]);
}

#[test]
fn a_slurm_shard_takes_its_number_from_the_array_task() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = config(dir.path(), &SWEEP.replace("trials = 400", "trials = 100"));
    let out = dir.path().join("task");
    let run = |task: Option<&str>| {
        let mut c = Command::new(env!("CARGO_BIN_EXE_cumulearn"));
        c.args(["train", "--backend", "cpu", "--config", cfg.to_str().unwrap(), "--shard", "slurm/3", "--out"])
            .arg(&out)
            .arg("-q")
            .env_remove("SLURM_ARRAY_TASK_ID");
        if let Some(t) = task {
            c.env("SLURM_ARRAY_TASK_ID", t);
        }
        c.output().unwrap()
    };
    let o = run(None);
    assert!(!o.status.success() && stderr(&o).contains("$SLURM_ARRAY_TASK_ID is not set"), "{}", stderr(&o));
    let o = run(Some("3"));
    assert!(!o.status.success() && stderr(&o).contains("K = 3 is not below N = 3"), "{}", stderr(&o));
    let o = run(Some("2"));
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(std::fs::read_to_string(out.join("shard.toml")).unwrap().contains("index = 2"));
}

#[test]
fn a_batch_larger_than_memory_is_refused_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("huge");
    let o = cumulearn(&["train", "--backend", "cpu", "--seeds", "10000000", "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let e = stderr(&o);
    for s in ["30,000,000 worlds needs", "bytes are available", "worlds fit", "--shard K/"] {
        assert!(e.contains(s), "wanted `{s}` in: {e}");
    }
    assert!(!e.contains("panicked") && !e.contains("memory allocation"), "{e}");
    assert!(!out.exists(), "nothing is written, not even the lock");
}

/// 2 Sobol points of two distributions × 1 condition × 2 seeds.
const SAMPLED: &str =
    "[run]\nconditions = [\"intrinsic\"]\nseeds = 2\ntrials = 300\ntest_every = 100\ntest_trials = 5\n\n\
    [sweep]\nmethod = \"sobol\"\npoints = 4\nseed = 5\n\n[sweep.axes]\n\
    \"learning.Re\" = { log_uniform = [1.0, 50.0] }\n\"world.max_steps\" = { int = [30, 50] }\n";

#[test]
fn a_sampled_sweep_shards_merges_and_reruns_from_its_config_toml() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = config(dir.path(), SAMPLED);
    let whole = dir.path().join("whole");
    train(&cfg, &whole, &[]);
    // The drawn points are recorded: its config.toml lists them and reruns the same worlds.
    let recorded = std::fs::read_to_string(whole.join("config.toml")).unwrap();
    assert!(
        recorded.contains("method = \"list\"") && recorded.contains("sampled = \"sobol, 4 points, seed 5\""),
        "{recorded}"
    );
    let again = dir.path().join("again");
    train(&whole.join("config.toml"), &again, &[]);
    let curves = |d: &Path| std::fs::read(d.join("curves.csv")).unwrap();
    assert_eq!(curves(&whole), curves(&again));
    // Shards of the spec merge into the whole run.
    let parts = shards(&cfg, &dir.path().join("shards"), 3, &[]);
    let merged = dir.path().join("merged");
    let o = merge(&[&dir.path().join("shards")], &merged);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(curves(&whole), curves(&merged));
    assert_eq!(parts.len(), 3);
}
