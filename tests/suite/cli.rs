//! The binary end to end: a short run writes its files; bad input is refused before work
//! starts, with the key or path named and a non-zero exit; results are never overwritten.

use std::path::Path;
use std::process::Command;

fn cumulearn(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_cumulearn")).args(args).output().expect("runs")
}

fn stderr(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// `cumulearn train --backend cpu FLAGS --out OUT -q`, FLAGS split at whitespace.
fn train(out: &Path, flags: &str) -> std::process::Output {
    let mut args = vec!["train", "--backend", "cpu"];
    args.extend(flags.split_whitespace());
    args.extend(["--out", out.to_str().unwrap(), "-q"]);
    cumulearn(&args)
}

#[test]
fn short_run_writes_curves_config_and_summary() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let o = train(&out, "--trials 1000 --seeds 2 --set run.test_every=500 --set run.test_trials=5");
    assert!(o.status.success(), "{}", stderr(&o));
    let curves = std::fs::read_to_string(out.join("curves.csv")).unwrap();
    let mut lines = curves.lines();
    assert_eq!(
        lines.next().unwrap(),
        "world,condition,seed,trial,perf,l_food,l_distr,touch,r_food,r_distr,r_touch,fixations,p_distr,\
         arrivals,arrival_rate,dwell,o_arrival,o_held,distr_pay"
    );
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), 2 * 6, "2 blocks × 3 conditions × 2 seeds");
    assert!(rows[0].starts_with("0,extrinsic,1,500,"), "{}", rows[0]);
    assert!(rows.last().unwrap().starts_with("5,intrinsic,2,1000,"));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["conditions"].as_array().unwrap().len(), 3);
    assert_eq!(summary["per_world"].as_array().unwrap().len(), 6);
    let table = cumulearn::commands::report::markdown(&cumulearn::run_dir::RunDir::read(&out).summary().unwrap());
    let rows: Vec<&str> = table.lines().skip(2).collect();
    assert_eq!(rows.len(), 3, "{table}");
    assert!(rows[2].starts_with("| intrinsic |"), "{table}");
    let config = std::fs::read_to_string(out.join("config.toml")).unwrap();
    assert!(config.contains("trials = 1000"));

    // The run directory is now not empty: a second run is refused and changes nothing.
    let before = std::fs::read(out.join("curves.csv")).unwrap();
    let o = train(&out, "--trials 500");
    assert!(!o.status.success());
    assert!(stderr(&o).contains("not empty") && stderr(&o).contains("--force"), "{}", stderr(&o));
    assert_eq!(std::fs::read(out.join("curves.csv")).unwrap(), before);
}

/// Runs `command` (train or sweep) on one intrinsic seed with this `[run]` protocol and one
/// sweep axis; the run directory and the output.
fn one_axis(dir: &Path, command: &str, protocol: &str, axis: &str) -> (std::path::PathBuf, std::process::Output) {
    let cfg = dir.join("sweep.toml");
    std::fs::write(&cfg, format!("[run]\nconditions = [\"intrinsic\"]\nseeds = 1\n{protocol}\n[sweep.axes]\n{axis}\n"))
        .unwrap();
    let out = dir.join("run");
    let o = cumulearn(&[
        command,
        "--backend",
        "cpu",
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "-q",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    (out, o)
}

#[test]
fn sweep_axes_become_columns() {
    let dir = tempfile::tempdir().unwrap();
    let (out, _) = one_axis(
        dir.path(),
        "train",
        "trials = 100\ntest_every = 100\ntest_trials = 2",
        "\"learning.Re\" = [5.0, 30.0]",
    );
    let curves = std::fs::read_to_string(out.join("curves.csv")).unwrap();
    let lines: Vec<&str> = curves.lines().collect();
    assert!(
        lines[0].ends_with(",p_distr,arrivals,arrival_rate,dwell,o_arrival,o_held,distr_pay,learning.Re"),
        "{}",
        lines[0]
    );
    assert!(lines[1].ends_with(",5") && lines[2].ends_with(",30"), "{curves}");
}

#[test]
fn worlds_whose_learning_diverges_are_flagged() {
    let dir = tempfile::tempdir().unwrap();
    let (out, o) = one_axis(
        dir.path(),
        "sweep",
        "trials = 500\ntest_every = 250\ntest_trials = 5",
        "\"learning.eta_c_arm\" = [0.02, 50.0]",
    );
    assert!(
        stderr(&o).contains("non-finite values by 250 trials in world 1 (intrinsic, seed 1, learning.eta_c_arm = 50)"),
        "{}",
        stderr(&o)
    );
    assert!(!stderr(&o).contains("world 0"), "{}", stderr(&o));
    let s = cumulearn::run_dir::RunDir::read(&out).summary().unwrap();
    assert_eq!(s.per_world.iter().map(|w| w.diverged_by).collect::<Vec<_>>(), vec![None, Some(250)]);
    assert_eq!(s.conditions.iter().map(|g| g.seeds_diverged).collect::<Vec<_>>(), vec![0, 1]);
    let table = cumulearn::commands::report::markdown(&s);
    assert!(table.contains("| 0.02 |") && table.contains("(diverged by 0.25k)"), "{table}");
}

#[test]
fn a_diverged_predictor_leaves_its_prediction_empty_and_the_run_finishes() {
    // The distractor predictor's output turns NaN: its trap measure is written empty, and the
    // run still ends with its summary, the world flagged.
    let dir = tempfile::tempdir().unwrap();
    let (out, o) = one_axis(
        dir.path(),
        "sweep",
        "trials = 500\ntest_every = 250\ntest_trials = 5",
        "\"learning.eta_p\" = [0.00008, 3e38]",
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let s = cumulearn::run_dir::RunDir::read(&out).summary().unwrap();
    assert_eq!(s.per_world.iter().map(|w| w.diverged_by.is_some()).collect::<Vec<_>>(), vec![false, true]);
    let curves = std::fs::read_to_string(out.join("curves.csv")).unwrap();
    assert!(!curves.contains("NaN"), "{curves}");
    assert!(s.per_world[0].trap.as_ref().is_some_and(|t| t.get("p_distr").is_some()), "{:?}", s.per_world[0].trap);
}

#[test]
fn a_stopped_or_crashed_run_resumes_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let run = |out: &Path, extra: &[&str]| {
        let mut args = vec![
            "train",
            "--backend",
            "cpu",
            "--trials",
            "2000",
            "--seeds",
            "1",
            "--set",
            "run.test_every=500",
            "--set",
            "run.test_trials=5",
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        cumulearn(&args)
    };
    let straight = dir.path().join("straight");
    assert!(run(&straight, &["-q"]).status.success());
    let stopped = dir.path().join("stopped");
    let o = run(&stopped, &["--until", "1000"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("stopped at 1000 trials") && stderr(&o).contains("cumulearn resume"), "{}", stderr(&o));
    assert!(stopped.join("checkpoint.bin").exists() && !stopped.join("summary.json").exists());
    // A crash after the checkpoint: rows the checkpoint does not account for are dropped.
    let curves = stopped.join("curves.csv");
    let mut text = std::fs::read_to_string(&curves).unwrap();
    text.push_str("0,extrinsic,1,1500,99.00,half a row");
    std::fs::write(&curves, text).unwrap();
    let o = cumulearn(&["resume", stopped.to_str().unwrap(), "--backend", "cpu"]);
    assert!(o.status.success(), "{}", stderr(&o));
    // Progress goes to a pipe here: plain lines, the last one at the end of the run.
    assert!(stderr(&o).contains("2000/2000 trials (100%)"), "{}", stderr(&o));
    assert_eq!(std::fs::read(straight.join("curves.csv")).unwrap(), std::fs::read(&curves).unwrap());
    let summary = |d: &Path| {
        let mut v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(d.join("summary.json")).unwrap()).unwrap();
        v["wall_seconds"] = serde_json::Value::Null;
        v
    };
    assert_eq!(summary(&straight), summary(&stopped));
    // Killed between the last checkpoint and the summary: resume only writes the summary.
    std::fs::remove_file(stopped.join("summary.json")).unwrap();
    let o = cumulearn(&["resume", stopped.to_str().unwrap(), "--backend", "cpu", "-q"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(summary(&straight), summary(&stopped));
    assert_eq!(std::fs::read(straight.join("curves.csv")).unwrap(), std::fs::read(&curves).unwrap());
    // Finished: refused unless trained further.
    let o = cumulearn(&["resume", stopped.to_str().unwrap(), "--backend", "cpu", "-q"]);
    assert!(
        !o.status.success() && stderr(&o).contains("complete at 2000 trials") && stderr(&o).contains("--trials"),
        "{}",
        stderr(&o)
    );
    // --force over an old run leaves nothing of it to resume from.
    let o = run(&stopped, &["--force", "--until", "0"]);
    assert!(!o.status.success() && stderr(&o).contains("--until"), "{}", stderr(&o));
    let o = train(&stopped, "--trials 600 --seeds 1 --set run.test_every=500 --force --until 500");
    assert!(o.status.success(), "{}", stderr(&o));
    let o = cumulearn(&["resume", stopped.to_str().unwrap(), "--backend", "cpu", "-q"]);
    assert!(o.status.success() && stderr(&o).contains("600 trials each"), "{}", stderr(&o));
    let o = cumulearn(&["resume", dir.path().to_str().unwrap(), "-q"]);
    assert!(!o.status.success() && stderr(&o).contains("checkpoint.bin"), "{}", stderr(&o));
    std::fs::write(stopped.join("checkpoint.bin"), b"CUMULCK3 and then garbage").unwrap();
    let o = cumulearn(&["resume", stopped.to_str().unwrap(), "--trials", "3000", "-q"]);
    assert!(!o.status.success() && stderr(&o).contains("corrupt"), "{}", stderr(&o));
}

/// The columns after `distr_pay` that a batch with a condition of its own adds: each term's
/// pay per test step over the sensors, gains included.
const TERM_COLUMNS: [&str; 5] = ["r_on", "r_unpredicted", "r_error", "r_progress", "r_novelty"];

#[test]
fn a_condition_of_its_own_adds_each_terms_pay_to_the_curves() {
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("mix.toml");
    std::fs::write(&config, "[conditions.mix]\nunpredicted = 0.5\nprogress = 0.5\n").unwrap();
    let out = dir.path().join("run");
    let flags = "--condition intrinsic,mix --trials 1000 --seeds 2 --set run.test_every=500 --set run.test_trials=5";
    let o = train(&out, &format!("--config {} {flags}", config.display()));
    assert!(o.status.success(), "{}", stderr(&o));
    let curves = std::fs::read_to_string(out.join("curves.csv")).unwrap();
    let mut lines = curves.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(
        header[header.len() - 6..],
        ["distr_pay", TERM_COLUMNS[0], TERM_COLUMNS[1], TERM_COLUMNS[2], TERM_COLUMNS[3], TERM_COLUMNS[4]]
    );
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 2 * 2 * 2, "2 blocks × 2 conditions × 2 seeds");
    let mut paid = 0.0;
    for r in &rows {
        let v = |name: &str| r[col(name)].parse::<f64>().unwrap();
        let by_sensor = v("r_food") + v("r_distr") + v("r_touch");
        let by_term: f64 = TERM_COLUMNS.iter().map(|t| v(t)).sum();
        // The same pay split two ways, each rounded to 6 decimals per column.
        assert!((by_sensor - by_term).abs() < 1e-5, "{r:?}");
        assert_eq!((v("r_on"), v("r_error"), v("r_novelty")), (0.0, 0.0, 0.0), "terms of weight 0 pay nothing: {r:?}");
        if r[1] == "intrinsic" {
            assert_eq!(v("r_progress"), 0.0, "intrinsic pays the unpredicted term alone: {r:?}");
        }
        paid += v("r_unpredicted");
    }
    assert!(paid > 0.0, "{curves}");
    // The report's table shows them, from summary.json.
    let o = cumulearn(&["report", out.to_str().unwrap()]);
    assert!(
        o.status.success() && String::from_utf8_lossy(&o.stdout).contains("| unpredicted's pay per step |"),
        "{}",
        stderr(&o)
    );
    // The presets alone keep the columns they had.
    let presets = dir.path().join("presets");
    let o = train(
        &presets,
        &format!("--config {} --condition intrinsic,progress --trials 500 --seeds 1", config.display()),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(presets.join("curves.csv")).unwrap();
    assert!(text.lines().next().unwrap().ends_with(",o_held,distr_pay"), "{text}");
    let summary = std::fs::read_to_string(presets.join("summary.json")).unwrap();
    assert!(summary.contains("\"distr_pay\"") && !summary.contains("r_unpredicted"), "{summary}");
}

/// A committed run resumed keeps its file's columns: results/shoulder-at-mouth's curves carry
/// the paper's measures alone, and gain a block of them, its old rows unchanged.
#[test]
fn a_committed_run_resumes_with_the_columns_it_has() {
    use std::io::Read;
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("results/shoulder-at-mouth");
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    std::fs::create_dir(&run).unwrap();
    for f in ["COMMAND", "config.toml", "checkpoint.bin", "curves.csv.gz", "summary.json"] {
        std::fs::copy(root.join(f), run.join(f)).unwrap();
    }
    let mut old = String::new();
    flate2::read::GzDecoder::new(std::fs::File::open(root.join("curves.csv.gz")).unwrap())
        .read_to_string(&mut old)
        .unwrap();
    let o = cumulearn(&["resume", run.to_str().unwrap(), "--trials", "500500", "--backend", "cpu", "-q"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let now = std::fs::read_to_string(run.join("curves.csv")).unwrap();
    assert_eq!(now.lines().next(), Some("world,condition,seed,trial,perf,l_food,l_distr,touch,r_food,r_distr,r_touch"));
    assert_eq!(old.lines().next(), now.lines().next());
    let added: Vec<&str> = now.strip_prefix(old.as_str()).expect("the old rows first, unchanged").lines().collect();
    assert_eq!(added.len(), 30, "one block of 30 worlds");
    assert!(added.iter().all(|l| l.contains(",500500,") && l.split(',').count() == 11), "{added:?}");
}

#[test]
fn the_paper_conditions_give_the_curves_they_gave_before_the_flicker_and_progress() {
    // tests/data/paper-2000-trials-2-seeds.csv was written by cumulearn before the flickering
    // distractor, the progress condition and the distractor gain existed, with the same
    // command: with the flicker off and the gain 1 (the defaults), the paper's three
    // conditions must not change by a digit.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let o = cumulearn(&[
        "train",
        "--trials",
        "2000",
        "--seeds",
        "2",
        "--backend",
        "cpu",
        "--out",
        out.to_str().unwrap(),
        "-q",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    // The columns that file has: the trap measures came later.
    let now: String = std::fs::read_to_string(out.join("curves.csv"))
        .unwrap()
        .lines()
        .map(|l| l.split(',').take(11).collect::<Vec<_>>().join(",") + "\n")
        .collect();
    let before = include_str!("../data/paper-2000-trials-2-seeds.csv");
    assert!(now == before, "curves.csv changed:\n{now}\nwas\n{before}");
}

#[test]
fn bad_input_is_refused_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("never");
    let o_str = out.to_str().unwrap();
    let cases: &[(&[&str], &str)] = &[
        (&["--set", "learning.Rf=3"], "learning.Rf"),
        (&["--set", "learning.eta_p=fast"], "learning.eta_p"),
        (&["--set", "learning.eta_a_arm=-0.2"], "learning.eta_a_arm"),
        (&["--trials", "0"], "run.trials"),
        (&["--set", "world.fovea=15"], "world.fovea"),
        (
            &["--set", "world.table_y_min=10", "--set", "world.table_y_max=12", "--set", "world.distractor_y=11"],
            "reach",
        ),
        (&["--config", "/nonexistent/config.toml"], "/nonexistent/config.toml"),
        (&["--set", "learning.Re=nan"], "`learning.Re` = NaN is out of range: must be a finite number"),
        (&["--set", "agent.test_noise=inf"], "agent.test_noise"),
        (&["--condition", "intrinsic", "--condition", "intrinsic"], "`intrinsic` is named twice"),
        (&["--set", "run.first_seed=-1"], "run.first_seed"),
        (&["--until", "0"], "--until"),
        (&["--checkpoint-every=-5"], "not a number of seconds"),
    ];
    for (args, needle) in cases {
        let mut all = vec!["train", "--backend", "cpu", "--out", o_str, "-q"];
        all.extend_from_slice(args);
        let o = cumulearn(&all);
        assert!(!o.status.success(), "{args:?} was accepted");
        assert!(stderr(&o).contains(needle), "{args:?}: {}", stderr(&o));
        assert!(!out.exists(), "{args:?} created the output directory");
    }
}

/// Options that cannot run together, or with the config, are refused naming the flag (or the
/// command) first, before the output directory exists.
#[test]
fn option_conflicts_name_the_flag() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("never");
    let cfg = dir.path().join("halving.toml");
    std::fs::write(&cfg, "[sweep.axes]\n\"learning.Re\" = [5.0, 15.0]\n[sweep.halving]\nrungs = [500]\n").unwrap();
    let (o_str, cfg) = (out.to_str().unwrap(), cfg.to_str().unwrap());
    let cases: &[(&[&str], &str)] = &[
        (&["train", "--config", cfg, "--snapshot-every", "500"], "error: training into"),
        (&["train", "--config", cfg, "--snapshot-every", "500"], ": --snapshot-every: snapshots keep"),
        (&["train", "--config", cfg, "--shard", "0/2"], ": --shard: halving ranks every point"),
        (&["sweep"], "error: sweep: the config has no [sweep.axes] table"),
    ];
    for (args, needle) in cases {
        let mut all = args.to_vec();
        all.extend(["--backend", "cpu", "--trials", "1000", "--out", o_str, "-q"]);
        let o = cumulearn(&all);
        assert!(!o.status.success() && stderr(&o).contains(needle), "{args:?}: {}", stderr(&o));
        assert!(!out.exists(), "{args:?} created the output directory");
    }
}

/// `reproduce` runs on the CPU backend unless told, which made results/, and says so; with
/// --backend gpu it says that a GPU agrees with results/ within tolerances, not bit for bit.
#[test]
fn reproduce_takes_the_cpu_that_made_the_results_unless_told() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("fig3");
    let o = cumulearn(&["reproduce", "fig3", "--trials", "500", "--seeds", "1", "--out", out.to_str().unwrap(), "-q"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("reproduce: on the CPU backend, which made the committed results/"), "{}", stderr(&o));
    assert!(!stderr(&o).contains("backend auto"), "{}", stderr(&o));
    let s = cumulearn::run_dir::RunDir::read(&out).summary().unwrap();
    assert_eq!(s.backend_ids.iter().map(|id| id.kind()).collect::<Vec<_>>(), [cumulearn::backend::BackendKind::Cpu]);
    // Told otherwise, it says what to expect before it starts (here a batch too large for any
    // machine's memory stops it before a backend is made, so no GPU is needed).
    let never = dir.path().join("never");
    let o = cumulearn(&[
        "reproduce",
        "fig3",
        "--backend",
        "gpu",
        "--seeds",
        "4000000000",
        "--out",
        never.to_str().unwrap(),
    ]);
    assert!(!o.status.success() && !never.exists());
    let e = stderr(&o);
    assert!(e.contains("reproduce: --backend gpu: the committed results/ were made on the CPU backend"), "{e}");
    assert!(e.contains("within `cumulearn check`'s tolerances (docs/gpu.md), not bit for bit"), "{e}");
}

#[test]
fn bad_sweeps_are_refused_naming_the_fix() {
    let dir = tempfile::tempdir().unwrap();
    for (axes, needle) in [
        ("learning.Re = [5.0, 15.0]", "must be quoted, `\"learning.Re\" = [...]`"),
        ("\"learning.Re\" = [5.0, 5.0]", "lists 5 twice"),
        ("\"run.seeds\" = [1.0, 2.0]", "conditions and seeds are not axes"),
    ] {
        let cfg = dir.path().join("sweep.toml");
        std::fs::write(&cfg, format!("[sweep.axes]\n{axes}\n")).unwrap();
        let o = cumulearn(&[
            "sweep",
            "--backend",
            "cpu",
            "--config",
            cfg.to_str().unwrap(),
            "--out",
            dir.path().join("never").to_str().unwrap(),
            "-q",
        ]);
        assert!(!o.status.success() && stderr(&o).contains(needle), "{axes}: {}", stderr(&o));
    }
}

#[test]
fn a_run_directory_has_one_writer_and_says_when_it_is_unfinished() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let o = train(&out, "--trials 1000 --seeds 1 --set run.test_every=500 --until 500");
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        std::fs::read_to_string(out.join("COMMAND")).unwrap(),
        format!(
            "cumulearn train --backend cpu --trials 1000 --seeds 1 --set run.test_every=500 --until 500 --out {} -q\n",
            out.display()
        )
    );
    let o = cumulearn(&["report", out.to_str().unwrap()]);
    assert!(
        !o.status.success() && stderr(&o).contains("has not finished") && stderr(&o).contains("cumulearn resume"),
        "{}",
        stderr(&o)
    );
    // Another process holds the lock (as a run in progress does): no second writer.
    let lock = std::fs::File::open(out.join(".cumulearn.lock")).unwrap();
    lock.lock().unwrap();
    for args in [
        vec!["resume", out.to_str().unwrap(), "-q"],
        vec!["train", "--backend", "cpu", "--trials", "10", "--out", out.to_str().unwrap(), "--force", "-q"],
    ] {
        let o = cumulearn(&args);
        assert!(
            !o.status.success() && stderr(&o).contains("being written by another cumulearn process"),
            "{args:?}: {}",
            stderr(&o)
        );
    }
    drop(lock);
    let o = cumulearn(&["resume", out.to_str().unwrap(), "--until", "500", "-q"]);
    assert!(!o.status.success() && stderr(&o).contains("nothing to do"), "{}", stderr(&o));
    let o = cumulearn(&["resume", out.to_str().unwrap(), "-q"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(std::fs::read_to_string(out.join("COMMAND"))
        .unwrap()
        .ends_with(&format!("\ncumulearn resume {} -q\n", out.display())));
    // --force over a finished run: its figures (every drawing plot wrote, by any name) and
    // summary go with it.
    assert!(cumulearn(&["plot", out.to_str().unwrap()]).status.success());
    let drawings = |d: &Path| {
        let mut names: Vec<String> = std::fs::read_dir(d)
            .unwrap()
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n.ends_with(".svg") || n.ends_with(".png"))
            .collect();
        names.sort();
        names
    };
    let drawn = drawings(&out);
    assert!(drawn.iter().any(|n| n.starts_with("trial_")), "{drawn:?}");
    assert!(drawn.iter().all(|n| cumulearn::run_dir::dir::is_figure(n)), "{drawn:?}");
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    let o = train(&out, "--trials 1000 --seeds 1 --set run.test_every=500 --force --until 500");
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(drawings(&out), Vec::<String>::new());
    assert!(!out.join("summary.json").exists() && out.join("notes.txt").exists());
}

#[test]
fn unwritable_output_is_refused() {
    let o = train(Path::new("/proc/cumulearn-run"), "--trials 10");
    assert!(!o.status.success());
    assert!(stderr(&o).contains("/proc/cumulearn-run"), "{}", stderr(&o));
}

#[test]
fn bench_writes_csv_and_keeps_existing_files() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("bench.csv");
    let o = cumulearn(&[
        "bench",
        "--backend",
        "cpu",
        "--worlds",
        "1,4",
        "--steps",
        "4000",
        "--repeats",
        "3",
        "--threads",
        "1",
        "--out",
        csv.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(&csv).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(
        lines[0],
        "backend,kernel,variant,n_worlds,steps,seconds,kernel_seconds,world_steps_per_s,gbps,peak_fraction,isa,flush,threads,min_world_steps_per_s,max_world_steps_per_s,repeats"
    );
    assert_eq!(lines.len(), 3);
    let row: Vec<&str> = lines[2].split(',').collect();
    assert_eq!((row[12], row[3], row[15]), ("1", "4", "3"), "threads, worlds, repeats: {}", lines[2]);
    assert!(!row[10].is_empty() && row[2].is_empty(), "the instruction set is named, no GPU variant");
    assert_eq!(row[11], cumulearn::model::fpu::MODE, "how subnormals are treated");
    let rate = |i: usize| row[i].parse::<f64>().unwrap();
    assert!(rate(13) <= rate(7) && rate(7) <= rate(14), "min <= median <= max: {}", lines[2]);
    let o =
        cumulearn(&["bench", "--backend", "cpu", "--worlds", "1", "--steps", "1000", "--out", csv.to_str().unwrap()]);
    assert!(!o.status.success() && stderr(&o).contains("exists"));
    assert!(Path::new(&csv).exists());
}

#[test]
fn runs_made_apart_merge_into_the_batch_they_split() {
    let dir = tempfile::tempdir().unwrap();
    let run = |name: &str, extra: &str| {
        let out = dir.path().join(name);
        let o = train(&out, &format!("--trials 600 --set run.test_every=200 --set run.test_trials=10 {extra}"));
        assert!(o.status.success(), "{}", stderr(&o));
        out
    };
    let whole = run("whole", "--seeds 3");
    let a = run("a", "--seeds 2");
    let b = run("b", "--seeds 1 --set run.first_seed=3 --condition sub-tasks,intrinsic,extrinsic");
    let merged = dir.path().join("merged");
    let o = cumulearn(&["merge", a.to_str().unwrap(), b.to_str().unwrap(), "--out", merged.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    // Every (condition, seed, trial) row is the one the whole batch wrote (worlds are
    // independent of the batch they run in); only the world numbers differ.
    let rows = |d: &Path| {
        let text = std::fs::read_to_string(d.join("curves.csv")).unwrap();
        let mut rows: Vec<String> = text.lines().skip(1).map(|l| l.split_once(',').unwrap().1.to_string()).collect();
        rows.sort();
        rows
    };
    assert_eq!(rows(&merged), rows(&whole));
    let (m, w) = (
        cumulearn::run_dir::RunDir::read(&merged).summary().unwrap(),
        cumulearn::run_dir::RunDir::read(&whole).summary().unwrap(),
    );
    assert_eq!(m.worlds, 9);
    let key = |s: &cumulearn::run_dir::Summary| {
        let mut v: Vec<_> =
            s.per_world.iter().map(|x| (x.condition, x.seed, x.final_perf.to_bits(), x.trials_to_50)).collect();
        v.sort();
        v
    };
    assert_eq!(key(&m), key(&w));
    assert_eq!(
        m.conditions.iter().map(|g| (g.condition, g.seeds)).collect::<Vec<_>>(),
        w.conditions.iter().map(|g| (g.condition, g.seeds)).collect::<Vec<_>>()
    );
    // Different experiments, or the same world twice, are refused.
    let c = run("c", "--seeds 1 --set run.first_seed=9 --set learning.Re=10");
    let never = dir.path().join("never");
    let (swept, _) = one_axis(
        dir.path(),
        "sweep",
        "trials = 600\ntest_every = 200\ntest_trials = 10",
        "\"learning.Re\" = [5.0, 30.0]",
    );
    let o = cumulearn(&["merge", a.to_str().unwrap(), swept.to_str().unwrap(), "--out", never.to_str().unwrap()]);
    assert!(!o.status.success() && stderr(&o).contains("sweeps [\"learning.Re\"]"), "{}", stderr(&o));
    for (dirs, out, needle) in [
        ([&a, &c], &never, "different experiments"),
        ([&a, &a], &never, "repeats a world"),
        ([&a, &b], &a, "is one of the runs"),
        ([&merged, &c], &never, "no config.toml"),
    ] {
        let o = cumulearn(&[
            "merge",
            dirs[0].to_str().unwrap(),
            dirs[1].to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--force",
        ]);
        assert!(!o.status.success() && stderr(&o).contains(needle), "{needle}: {}", stderr(&o));
    }
    assert!(a.join("config.toml").exists() && a.join("checkpoint.bin").exists());
}

#[test]
fn a_run_killed_before_its_first_timed_checkpoint_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let args = [
        "train",
        "--backend",
        "cpu",
        "--trials",
        "200000",
        "--seeds",
        "1",
        "--set",
        "run.test_every=500",
        "--set",
        "run.test_trials=5",
        "--checkpoint-every",
        "100000",
        "--out",
        out.to_str().unwrap(),
        "-q",
    ];
    let mut child =
        Command::new(env!("CARGO_BIN_EXE_cumulearn")).args(args).stderr(std::process::Stdio::null()).spawn().unwrap();
    // Only the first block's checkpoint can appear before the run ends (or 100,000 s pass).
    let t = std::time::Instant::now();
    while !out.join("checkpoint.bin").exists() {
        assert!(t.elapsed().as_secs() < 120, "no checkpoint after the first block");
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let o = cumulearn(&["resume", out.to_str().unwrap(), "--until", "1000", "-q"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let rows = std::fs::read_to_string(out.join("curves.csv")).unwrap().lines().count() - 1;
    assert_eq!(rows, 2 * 3, "blocks at 500 and 1000 for 3 worlds");
}

/// `compare` on the committed Fig. 6 run: at Re = 45 intrinsic learns in 10 of 10 seeds and
/// sub-tasks in 8 of the same 10, so the test is paired and the two discordant seeds give
/// p = 2 · (1/2)^2 = 0.5; against Fig. 3's intrinsic seeds (1-10, fig6 has 201-210) the groups
/// are independent: Fisher, 90/190.
#[test]
fn compare_picks_the_test_by_the_seeds_the_groups_share() {
    let root = env!("CARGO_MANIFEST_DIR");
    let fig6 = |g: &str| format!("{root}/results/fig6:{g}");
    let o = cumulearn(&["compare", &fig6("intrinsic,learning.Re=45"), &fig6("sub-tasks,learning.Re=45")]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(out.contains("10 of 10 seeds") && out.contains("8 of 10 seeds"), "{out}");
    assert!(out.contains("paired") && out.contains("p = 0.5000"), "{out}");
    let o = cumulearn(&["compare", &fig6("sub-tasks,learning.Re=45"), &format!("{root}/results/fig3:intrinsic")]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("Fisher") && out.contains(&format!("p = {:.4}", 90.0 / 190.0)), "{out}");
    let o = cumulearn(&["compare", &fig6("intrinsic,learning.Re=7"), &fig6("intrinsic")]);
    assert!(!o.status.success() && stderr(&o).contains("no worlds match"), "{}", stderr(&o));
}

#[test]
fn resume_continues_on_the_backend_the_checkpoint_records() {
    // A GPU run stopped and resumed without --backend goes on on the GPU with its kernel
    // (no note of a change), read from the checkpoint's backend identity; `--backend cpu`
    // changes it, and the summary records both, in order.
    if !cumulearn::testing::adapter_or_skip("resume_continues_on_the_backend_the_checkpoint_records") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let flags = ["--trials", "1000", "--seeds", "1", "--set", "run.test_every=500", "--set", "run.test_trials=5"];
    let mut args = vec!["train", "--backend", "gpu", "--gpu-kernel", "workgroup", "--until", "500", "-q"];
    args.extend(flags);
    args.extend(["--out", out.to_str().unwrap()]);
    let o = cumulearn(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = cumulearn(&["resume", out.to_str().unwrap(), "--until", "1000", "-q"]);
    assert!(o.status.success() && !stderr(&o).contains("note: resuming"), "{}", stderr(&o));
    let o = cumulearn(&["resume", out.to_str().unwrap(), "--trials", "1500", "--backend", "cpu", "-q"]);
    assert!(o.status.success() && stderr(&o).contains("note: resuming on cpu"), "{}", stderr(&o));
    let summary = cumulearn::run_dir::RunDir::read(&out).summary().unwrap();
    let kinds: Vec<_> = summary.backend_ids.iter().map(|b| (b.kind(), b.kernel())).collect();
    use cumulearn::backend::{gpu::GpuKernel, BackendKind};
    assert_eq!(kinds, vec![(BackendKind::Gpu, Some(GpuKernel::Workgroup)), (BackendKind::Cpu, None)]);
}

#[test]
fn gzip_curves_leaves_the_same_bytes_gzipped_and_a_resume_continues_them() {
    let dir = tempfile::tempdir().unwrap();
    let (plain, gz) = (dir.path().join("plain"), dir.path().join("gz"));
    let flags = "--trials 1000 --seeds 1 --set run.test_every=500 --set run.test_trials=5";
    assert!(train(&plain, flags).status.success());
    let o = train(&gz, &format!("{flags} --gzip-curves"));
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!gz.join("curves.csv").exists() && gz.join("curves.csv.gz").exists());
    let unpacked = {
        use std::io::Read;
        let mut text = String::new();
        flate2::read::GzDecoder::new(std::fs::File::open(gz.join("curves.csv.gz")).unwrap())
            .read_to_string(&mut text)
            .unwrap();
        text
    };
    assert_eq!(unpacked, std::fs::read_to_string(plain.join("curves.csv")).unwrap());
    assert!(cumulearn(&["report", gz.to_str().unwrap()]).status.success());
    // Trained further, both continue alike.
    for d in [&plain, &gz] {
        let o = cumulearn(&["resume", d.to_str().unwrap(), "--trials", "1500", "-q"]);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    assert_eq!(
        std::fs::read_to_string(gz.join("curves.csv")).unwrap(),
        std::fs::read_to_string(plain.join("curves.csv")).unwrap()
    );
}

#[test]
fn curves_as_parquet_read_as_the_csv_and_a_resume_continues_them() {
    use cumulearn::run_dir::{Curves, Summary};
    let dir = tempfile::tempdir().unwrap();
    let d = |name: &str| dir.path().join(name);
    let flags = "--trials 1000 --seeds 2 --set run.test_every=500 --set run.test_trials=5";
    assert!(train(&d("plain"), flags).status.success());
    let o = train(&d("pq"), &format!("{flags} --curves parquet"));
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!d("pq").join("curves.csv").exists() && d("pq").join("curves.parquet").exists());
    let plain = Curves::read(&d("plain").join("curves.csv")).unwrap();
    assert!(Curves::read(&d("pq").join("curves.parquet")).unwrap() == plain, "the Parquet file reads otherwise");
    // What is made from the curves is the same.
    let json = |s: &Summary| serde_json::to_string(&(&s.per_world, &s.conditions)).unwrap();
    let (mut a, mut b) = (
        cumulearn::run_dir::RunDir::read(&d("plain")).summary().unwrap(),
        cumulearn::run_dir::RunDir::read(&d("pq")).summary().unwrap(),
    );
    assert_eq!(json(&a), json(&b));
    cumulearn::run_dir::RunDir::read(&d("plain")).fill_summary(&mut a, true).unwrap();
    cumulearn::run_dir::RunDir::read(&d("pq")).fill_summary(&mut b, true).unwrap();
    assert_eq!(json(&a), json(&b), "trap measures and peaks read from Parquet differ");
    let o = train(&d("seed3"), &format!("{flags} --set run.first_seed=3 --curves parquet"));
    assert!(o.status.success(), "{}", stderr(&o));
    let (merged_pq, merged) = (d("merged-pq"), d("merged"));
    for (out, first) in [(&merged_pq, "pq"), (&merged, "plain")] {
        let (first, seed3) = (d(first), d("seed3"));
        let args = ["merge", first.to_str().unwrap(), seed3.to_str().unwrap(), "--out", out.to_str().unwrap()];
        let o = cumulearn(&args);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let text = |p: &Path| std::fs::read_to_string(p).unwrap();
    assert_eq!(text(&merged_pq.join("curves.csv")), text(&merged.join("curves.csv")));
    let e = stderr(&train(&d("both"), &format!("{flags} --curves parquet --gzip-curves")));
    assert!(e.contains("cannot be used with"), "{e}");
    // Trained further: curves.csv again, the same rows as a run that never stopped.
    let o = cumulearn(&["resume", d("pq").to_str().unwrap(), "--trials", "1500", "-q"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!d("pq").join("curves.parquet").exists());
    let straight = d("straight");
    assert!(train(&straight, &flags.replace("--trials 1000", "--trials 1500")).status.success());
    assert_eq!(text(&d("pq").join("curves.csv")), text(&straight.join("curves.csv")));
    // A stop before the end leaves the journal; the session that finishes the run converts.
    let o = train(&d("until"), &format!("{flags} --until 500 --curves parquet"));
    assert!(o.status.success() && d("until").join("curves.csv").exists(), "{}", stderr(&o));
    let o = cumulearn(&["resume", d("until").to_str().unwrap(), "--curves", "parquet", "-q"]);
    assert!(o.status.success() && d("until").join("curves.parquet").exists(), "{}", stderr(&o));
    assert!(Curves::read(&d("until").join("curves.parquet")).unwrap() == plain);
    // --force takes a Parquet run's files too.
    assert!(train(&d("pq"), &format!("{flags} --force --curves gz")).status.success());
    let mut left: Vec<String> = std::fs::read_dir(d("pq"))
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with("curves"))
        .collect();
    left.sort();
    assert_eq!(left, ["curves.csv.gz"]);
}
