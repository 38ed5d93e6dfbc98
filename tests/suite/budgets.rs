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

/// A config in `dir` of one condition and seed at `points` Sobol points of Re, with `run`
/// (TOML lines) added to its `[run]`.
fn sobol_config(dir: &std::path::Path, points: u64, run: &str) -> std::path::PathBuf {
    let path = dir.join("sobol.toml");
    let text = format!(
        "[run]\nconditions = [\"intrinsic\"]\nseeds = 1\n{run}[sweep]\nmethod = \"sobol\"\npoints = {points}\n[sweep.axes]\n\"learning.Re\" = {{ log_uniform = [2.0, 50.0] }}\n"
    );
    std::fs::write(&path, text).unwrap();
    path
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
    let config = sobol_config(dir.path(), 1_000_000_000, "");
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

#[test]
fn slurm_submit_refuses_a_sampled_sweep_too_large_to_draw_before_drawing_it() {
    let dir = tempfile::tempdir().unwrap();
    let config = sobol_config(dir.path(), 1_000_000_000, "");
    let out = dir.path().join("sub");
    let o = limited(&[
        "slurm",
        "submit",
        "--config",
        config.to_str().unwrap(),
        "--shards",
        "1000",
        "--dry-run",
        "--out",
        out.to_str().unwrap(),
    ]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("sweep.points = 1,000,000,000 drawn and written into slurm/config.toml: needs"), "{e}");
    assert!(!out.exists(), "nothing written");
}

/// `cumulearn ARGS` under `ulimit -v LIMIT_KB`: its exit status, stderr and peak resident
/// memory in KiB, as GNU time counts it. (The test's own `wait4` would not do: a child
/// spawned by vfork inherits the test process's peak through its exec.)
fn peak(args: &[&str], dir: &std::path::Path) -> (i32, String, u64) {
    let time = std::path::Path::new("/usr/bin/time");
    assert!(time.exists(), "peak memory is measured by GNU time: install Debian's `time` (.ci/run does)");
    let kb = dir.join("peak-kb.txt");
    let o = Command::new("bash")
        .arg("-c")
        .arg(format!("ulimit -v {LIMIT_KB} && exec \"$0\" \"$@\""))
        .arg(time)
        .args(["-f", "%M", "-o", kb.to_str().unwrap()])
        .arg(env!("CARGO_BIN_EXE_cumulearn"))
        .args(args)
        .output()
        .expect("bash runs");
    let text = std::fs::read_to_string(&kb).unwrap();
    let peak =
        text.lines().last().and_then(|l| l.trim().parse().ok()).unwrap_or_else(|| panic!("GNU time wrote `{text}`"));
    (o.status.code().unwrap_or(-1), stderr(&o), peak)
}

/// Every row of `dir`'s curves.csv repeated over `blocks` test blocks, 100 trials apart,
/// block by block as training writes them, and its config and summary saying the run was that
/// long: a run of the same worlds trained `blocks` blocks.
fn grow(dir: &std::path::Path, blocks: u32) {
    let path = dir.join("curves.csv");
    let text = std::fs::read_to_string(&path).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap();
    // The first block's row of each world, its trial field (the fourth) replaced per block.
    let first: Vec<(String, String)> = lines
        .filter(|l| l.split(',').nth(3) == Some("100"))
        .map(|l| {
            let f: Vec<&str> = l.splitn(5, ',').collect();
            (f[..3].join(","), f[4].to_string())
        })
        .collect();
    assert!(!first.is_empty(), "the run tested at trial 100");
    let mut out = std::io::BufWriter::new(std::fs::File::create(&path).unwrap());
    use std::io::Write;
    writeln!(out, "{header}").unwrap();
    for b in 1..=blocks {
        for (ids, rest) in &first {
            writeln!(out, "{ids},{},{rest}", 100 * b).unwrap();
        }
    }
    drop(out);
    let trials = 100 * blocks;
    for (file, from, to) in [
        ("config.toml", "trials = 200\n", format!("trials = {trials}\n")),
        ("summary.json", "\"trials\": 200,", format!("\"trials\": {trials},")),
    ] {
        let p = dir.join(file);
        let t = std::fs::read_to_string(&p).unwrap();
        assert!(t.contains(from), "{file} holds `{from}`");
        std::fs::write(&p, t.replacen(from, &to, 1)).unwrap();
    }
}

#[test]
fn report_plot_and_merge_stream_a_runs_curves_in_memory_that_does_not_grow_with_them() {
    // 256 sweep points as two shards, each grown to a short and a long run of the same worlds:
    // 256 worlds x 250 blocks, then x 2,500 (640,000 rows, about 150 MB as a gathered
    // `Curves`). Streaming, each command holds a summary (and for plot the last blocks) per
    // world and the whole curves of the 4 points it draws: the long run may take only a few
    // MB more than the short one.
    let dir = tempfile::tempdir().unwrap();
    let config = sobol_config(dir.path(), 256, "trials = 200\ntest_every = 100\ntest_trials = 2\n");
    let mut peaks = Vec::new();
    for blocks in [250, 2500] {
        let runs = dir.path().join(format!("runs-{blocks}"));
        for k in 0..2 {
            let out = runs.join(k.to_string());
            let (c, o, shard) = (config.to_str().unwrap(), out.to_str().unwrap(), format!("{k}/2"));
            let o = limited(&["train", "--backend", "cpu", "--config", c, "--out", o, "--shard", &shard, "-q"]);
            assert!(o.status.success(), "{}", stderr(&o));
            grow(&out, blocks);
        }
        let (shard, merged) = (runs.join("0"), runs.join("merged"));
        let mut row = Vec::new();
        for args in [
            vec!["report", shard.to_str().unwrap(), "--trials", "1000..1000000"],
            vec!["plot", shard.to_str().unwrap(), "--out", dir.path().join("fig").to_str().unwrap()],
            vec!["merge", runs.to_str().unwrap(), "--out", merged.to_str().unwrap()],
        ] {
            let (code, err, kb) = peak(&args, dir.path());
            assert_eq!(code, 0, "{args:?}: {err}");
            row.push(kb);
        }
        let rows = std::fs::read_to_string(merged.join("curves.csv")).unwrap().lines().count() - 1;
        assert_eq!(rows, 256 * blocks as usize, "the merge holds every row");
        eprintln!("{blocks} blocks: report, plot, merge peak at {row:?} KiB");
        peaks.push(row);
    }
    for (i, name) in ["report", "plot", "merge"].iter().enumerate() {
        let (short, long) = (peaks[0][i], peaks[1][i]);
        assert!(long < short + 30 * 1024, "{name}: {short} KiB for 250 blocks, {long} KiB for 2,500");
    }
}

#[test]
fn render_resume_and_merge_judge_their_files_by_size_before_reading_them() {
    // Sparse files of 10 TB: no disk taken, and reading one would fail the address-space
    // limit long before its end.
    let dir = tempfile::tempdir().unwrap();
    let sparse = |path: std::path::PathBuf| {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::File::create(&path).unwrap().set_len(10_000_000_000_000).unwrap();
    };
    let run = dir.path().join("run");
    sparse(run.join("checkpoint.bin"));
    let o = limited(&[
        "render",
        run.to_str().unwrap(),
        "--world",
        "0",
        "--out",
        dir.path().join("r.svg").to_str().unwrap(),
    ]);
    let e = stderr(&o);
    assert!(
        e.contains("reading") && e.contains("checkpoint.bin (10,000,000,000,000 bytes) to replay a world: needs"),
        "{e}"
    );
    assert!(e.contains("render a shard of the run") && o.status.code() == Some(1), "{e}");
    let o = limited(&["resume", run.to_str().unwrap()]);
    let e = stderr(&o);
    assert!(
        e.contains("resume: reading") && e.contains("(10,000,000,000,000 bytes): needs 30,000,000,000,000 bytes"),
        "{e}"
    );
    assert_eq!(o.status.code(), Some(1), "{e}");
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    sparse(a.join("summary.json"));
    sparse(b.join("summary.json"));
    let o =
        limited(&["merge", a.to_str().unwrap(), b.to_str().unwrap(), "--out", dir.path().join("m").to_str().unwrap()]);
    let e = stderr(&o);
    assert!(e.contains("merge of 2 runs: needs 60,000,000,000,000 bytes"), "{e}");
    assert_eq!(o.status.code(), Some(1), "{e}");
}
