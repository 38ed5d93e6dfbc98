//! Successive halving (`[sweep.halving]`): a kept world's curve is bit for bit its curve in
//! the full sweep, a stopped one's is the full sweep's up to its rung; the rungs drop the
//! groups that the leaderboard's ranking of the full sweep's first blocks puts last; a run
//! stopped between rungs and resumed is the run made at once; shards and bad rungs are
//! refused; llvmpipe takes the CPU's decisions.

use cumulearn::run_dir::Curves;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn cumulearn(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_cumulearn")).args(args).output().expect("runs")
}

/// Intrinsic, 4 points of the arm's actor rate x 2 seeds = 8 worlds, 12 blocks of 500 trials.
const SWEEP: &str = "[run]\nconditions = [\"intrinsic\"]\nseeds = 2\ntrials = 6000\ntest_every = 500\ntest_trials = 20\n\n[sweep.axes]\n\"learning.eta_a_arm\" = [0.02, 0.2, 0.6, 2.0]\n";
const HALVING: &str = "\n[sweep.halving]\nrungs = [1500, 3000]\nkeep = 0.5\nmetric = \"auc\"\n";

fn config(dir: &Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

fn train(config: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec!["train", "--config", config.to_str().unwrap(), "--out", out.to_str().unwrap(), "-q"];
    args.extend(extra);
    cumulearn(&args)
}

fn ok(o: Output) {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// Per world: its curve's (trial, row) pairs, as written.
fn rows(dir: &Path) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(dir.join("curves.csv")).unwrap();
    let mut per: Vec<Vec<String>> = vec![Vec::new(); 8];
    for line in text.lines().skip(1) {
        let world: usize = line.split(',').next().unwrap().parse().unwrap();
        per[world].push(line.to_string());
    }
    per
}

#[test]
fn kept_worlds_are_the_full_runs_bit_for_bit_and_the_rungs_drop_the_ranked_last() {
    let dir = tempfile::tempdir().unwrap();
    let (full, halved) = (dir.path().join("full"), dir.path().join("halved"));
    ok(train(&config(dir.path(), "full.toml", SWEEP), &full, &["--backend", "cpu"]));
    ok(train(&config(dir.path(), "halved.toml", &format!("{SWEEP}{HALVING}")), &halved, &["--backend", "cpu"]));
    // Rungs set to none: the full sweep.
    let off = dir.path().join("off");
    ok(train(&dir.path().join("halved.toml"), &off, &["--backend", "cpu", "--set", "sweep.halving.rungs=[]"]));
    assert_eq!(rows(&off), rows(&full), "rungs = [] runs the sweep in full");
    let (f, h) = (rows(&full), rows(&halved));
    let s = cumulearn::run_dir::RunDir::read(&halved).summary().unwrap();
    let stops: Vec<Option<u32>> = s.per_world.iter().map(|w| w.stopped_at).collect();
    for w in 0..8 {
        let blocks = stops[w].map_or(12, |t| t as usize / 500);
        assert_eq!(h[w], f[w][..blocks], "world {w} (stopped at {:?})", stops[w]);
    }
    // 4 groups: 2 go on at 1,500 trials, 1 of them at 3,000.
    let at = |t: Option<u32>| s.conditions.iter().filter(|g| g.stopped_at == t).count();
    assert_eq!((at(Some(1500)), at(Some(3000)), at(None)), (2, 1, 1), "{stops:?}");
    // The decisions, recomputed from the full run: each rung drops the groups still running
    // with the lowest mean over seeds of their mean performance up to it (ties: the lower
    // final performance, then the later point).
    let curves = Curves::read(&full.join("curves.csv")).unwrap();
    let auc = |point: usize, blocks: usize| -> (f64, f64) {
        let ws: Vec<_> = curves.worlds.iter().filter(|c| c.world / 2 == point).collect();
        let mean = |xs: &[f64]| xs.iter().sum::<f64>() / xs.len() as f64;
        let a = mean(
            &ws.iter().map(|c| mean(&c.rows[..blocks].iter().map(|r| r.perf).collect::<Vec<_>>())).collect::<Vec<_>>(),
        );
        let last = |c: &&cumulearn::run_dir::WorldCurve| {
            mean(&c.rows[blocks.saturating_sub(10)..blocks].iter().map(|r| r.perf).collect::<Vec<_>>())
        };
        (a, mean(&ws.iter().map(last).collect::<Vec<_>>()))
    };
    let mut running: Vec<usize> = (0..4).collect();
    for (rung, keep) in [(1500u32, 2usize), (3000, 1)] {
        let blocks = rung as usize / 500;
        let mut order = running.clone();
        order.sort_by(|&a, &b| {
            let (ka, kb) = (auc(a, blocks), auc(b, blocks));
            kb.0.total_cmp(&ka.0).then(kb.1.total_cmp(&ka.1)).then(a.cmp(&b))
        });
        for &p in &order[keep..] {
            assert_eq!(stops[2 * p], Some(rung), "point {p} at rung {rung}: {order:?}");
            assert_eq!(stops[2 * p + 1], Some(rung));
        }
        running = order[..keep].to_vec();
    }
    assert_eq!(stops[2 * running[0]], None);
    // The leaderboard puts the survivor first and says where each group stopped.
    let o = cumulearn(&["report", halved.to_str().unwrap(), "--top", "4"]);
    let text = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(
        text.contains("| 1 | intrinsic |") && text.contains("the end |") && text.contains("1,500 (stopped) |"),
        "{text}"
    );
}

#[test]
fn a_halving_run_stopped_between_rungs_and_resumed_is_the_run_made_at_once() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = config(dir.path(), "halved.toml", &format!("{SWEEP}{HALVING}"));
    let (once, twice) = (dir.path().join("once"), dir.path().join("twice"));
    ok(train(&cfg, &once, &["--backend", "cpu"]));
    ok(train(&cfg, &twice, &["--backend", "cpu", "--until", "2000"]));
    ok(cumulearn(&["resume", twice.to_str().unwrap(), "-q"]));
    let text = |d: &Path| std::fs::read_to_string(d.join("curves.csv")).unwrap();
    assert!(text(&once) == text(&twice), "curves differ after a resume between the rungs");
}

#[test]
fn halving_refuses_shards_and_rungs_off_the_test_grid_naming_them() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let o = train(&config(dir.path(), "a.toml", &format!("{SWEEP}{HALVING}")), &out, &["--shard", "0/2"]);
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("cannot be split into shards"));
    for (bad, says) in [
        ("rungs = [1250]\nkeep = 0.5\n", "rung 1250 is not a positive multiple of run.test_every = 500"),
        ("rungs = [6000]\nkeep = 0.5\n", "rung 6000 is not below run.trials = 6000"),
        ("rungs = [1000, 500]\nkeep = 0.5\n", "rungs must increase"),
        ("rungs = [1000]\nkeep = 1.0\n", "keep = 1 must lie strictly between 0 and 1"),
    ] {
        let o = train(&config(dir.path(), "b.toml", &format!("{SWEEP}\n[sweep.halving]\n{bad}")), &out, &[]);
        let err = String::from_utf8_lossy(&o.stderr).into_owned();
        assert!(!o.status.success() && err.contains(says), "{bad}: {err}");
        assert!(!out.exists(), "refused before any work");
    }
}

#[test]
fn llvmpipe_takes_the_cpus_halving_decisions() {
    if !cumulearn::testing::adapter_or_skip("llvmpipe_takes_the_cpus_halving_decisions") {
        return;
    }
    // 4 points x 1 seed, rungs at 500 and 1,000 of 1,500 trials: small enough for llvmpipe.
    let small = "[run]\nconditions = [\"intrinsic\"]\nseeds = 1\ntrials = 1500\ntest_every = 250\ntest_trials = 10\n\n[sweep.axes]\n\"learning.eta_a_arm\" = [0.02, 0.2, 0.6, 2.0]\n\n[sweep.halving]\nrungs = [500, 1000]\nkeep = 0.5\n";
    let dir = tempfile::tempdir().unwrap();
    let cfg = config(dir.path(), "small.toml", small);
    let (cpu, gpu) = (dir.path().join("cpu"), dir.path().join("gpu"));
    ok(train(&cfg, &cpu, &["--backend", "cpu"]));
    ok(train(&cfg, &gpu, &["--backend", "gpu"]));
    let stops = |d: &Path| {
        cumulearn::run_dir::RunDir::read(d)
            .summary()
            .unwrap()
            .per_world
            .iter()
            .map(|w| w.stopped_at)
            .collect::<Vec<_>>()
    };
    let c = stops(&cpu);
    assert_eq!(c.iter().filter(|s| s.is_none()).count(), 1, "{c:?}");
    assert_eq!(stops(&gpu), c);
}
