//! What a big run's curves cost as Parquet: bytes a row and the conversion's time, at the
//! size the GPU backend is for (65,536 worlds × 1,000 test blocks, three sweep axes with a
//! distinct value per world). The rows' measures are drawn at random from committed runs
//! (their early and late blocks mixed, which compresses worse than one run's own curves), so
//! the size is an upper estimate. Needs about 9 GB of free disk under the temp directory and
//! several minutes:
//!
//!     cargo bench --bench curves_size                 # 65,536 worlds, 1,000 blocks
//!     cargo bench --bench curves_size -- 4096 100     # smaller: WORLDS BLOCKS
//!
//! Prints the text's size, the Parquet's, bytes a row, and the seconds each step took.
//!
//!     cargo bench --bench curves_size -- 65536 1000 --streaming DIR
//!
//! instead writes those curves as a Slurm submission of two shards in DIR (each shard's
//! config.toml, shard.toml, summary.json and curves.parquet, as training leaves them) and
//! measures the peak memory of `report` (with and without `--trials`), `plot`, `slurm status`
//! and `merge` (with `--curves csv`, then converting to Parquet) on it with GNU
//! time (`/usr/bin/time`): the bound docs/commands.md states. About 6 GB of disk.

use cumulearn::experiment::config::Condition;
use cumulearn::run_dir::parquet::{self, Converted};
use cumulearn::run_dir::{CurvesWriter, Row, RunDir};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Committed runs with the trap columns, whose rows the measures are drawn from.
const SOURCES: [&str; 6] =
    ["sweep-full", "sweep-halving", "trap-flicker", "trap-horizon", "trap-salience", "sub-tasks-re"];

fn main() {
    let all: Vec<String> = std::env::args().skip(1).collect();
    let args: Vec<usize> = all.iter().filter_map(|a| a.parse().ok()).collect();
    let (worlds, blocks) = (args.first().copied().unwrap_or(65_536), args.get(1).copied().unwrap_or(1_000));
    let streaming = all.iter().position(|a| a == "--streaming").map(|i| PathBuf::from(&all[i + 1]));
    let results = Path::new(env!("CARGO_MANIFEST_DIR")).join("results");
    let mut pool = Vec::new();
    for name in SOURCES {
        let c = RunDir::read(&results.join(name)).curves().expect("a committed run's curves");
        pool.extend(c.worlds.iter().flat_map(|w| w.rows.iter().copied()));
    }
    // xorshift64: the same file on every machine.
    let mut x = 0x2545_f491_4f6c_dd1du64;
    let mut next = move || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        (x >> 11) as f64 / (1u64 << 53) as f64
    };
    // configs/sweep-example.toml's axes, log-uniform, each value as an f32 sweep value prints.
    let ranges = [(2.0f64, 50.0f64), (0.01, 0.5), (0.005, 0.2)];
    let axes: Vec<Vec<f64>> = (0..worlds)
        .map(|_| {
            ranges
                .iter()
                .map(|&(lo, hi)| {
                    let v = (lo.ln() + next() * (hi / lo).ln()).exp() as f32;
                    v.to_string().parse::<f64>().expect("a float")
                })
                .collect()
        })
        .collect();
    let names: Vec<String> = ["learning.Re", "learning.eta_a_arm", "learning.eta_c_arm"].map(String::from).into();
    // World i's row of block b, its measures drawn from the pool.
    let row = |i: usize, b: usize, next: &mut dyn FnMut() -> f64| Row {
        world: i,
        condition: Condition::Intrinsic,
        seed: 1,
        trial: 500 * (b as u32 + 1),
        block: pool[(next() * pool.len() as f64) as usize],
        axes: axes[i].clone(),
    };
    if let Some(dir) = streaming {
        return streaming_run(&dir, worlds, blocks, &names, &axes, &mut next, &row);
    }
    let dir = tempfile::tempdir().expect("a temp directory");
    let (csv, out) = (dir.path().join("curves.csv"), dir.path().join("curves.parquet"));

    let t = Instant::now();
    let mut w = CurvesWriter::create(&csv, &names, cumulearn::run_dir::measures::Group::NEWEST).expect("curves.csv");
    for b in 0..blocks {
        let rows: Vec<Row> = (0..worlds).map(|i| row(i, b, &mut next)).collect();
        w.write_rows(&rows).expect("rows");
    }
    drop(w);
    let text = std::fs::metadata(&csv).expect("curves.csv").len();
    let written = t.elapsed().as_secs_f64();

    let t = Instant::now();
    let Converted::Written { rows, bytes } = parquet::from_csv(&csv, &out).expect("conversion") else {
        panic!("the text this version writes converts");
    };
    let converted = t.elapsed().as_secs_f64();
    println!(
        "{worlds} worlds x {blocks} blocks (measures drawn from {} committed rows): {rows} rows, text {text} bytes \
         ({written:.1} s to write), Parquet {bytes} bytes = {:.2} bytes a row ({converted:.1} s to convert, {:.2} us a row)",
        pool.len(),
        bytes as f64 / rows as f64,
        1e6 * converted / rows as f64,
    );
}

/// World i's row of block b, its measures drawn by the random source given.
type MakeRow<'a> = &'a dyn Fn(usize, usize, &mut dyn FnMut() -> f64) -> Row;

/// The big run as a Slurm submission of two shards in `dir` (world i in shard i mod 2, rows
/// block by block), then each streaming command's peak memory on it.
fn streaming_run(
    dir: &Path,
    worlds: usize,
    blocks: usize,
    names: &[String],
    axes: &[Vec<f64>],
    next: &mut dyn FnMut() -> f64,
    row: MakeRow,
) {
    use cumulearn::experiment::config::Config;
    use cumulearn::experiment::shard::Shard;
    use cumulearn::run_dir::{Summary, WorldSummary};
    let trials = 500 * blocks as u32;
    let text = format!(
        "[run]\nconditions = [\"intrinsic\"]\nseeds = 1\ntrials = {trials}\ntest_every = 500\n[sweep]\nmethod = \"sobol\"\npoints = {worlds}\n[sweep.axes]\n\"learning.Re\" = {{ log_uniform = [2.0, 50.0] }}\n\"learning.eta_a_arm\" = {{ log_uniform = [0.01, 0.5] }}\n\"learning.eta_c_arm\" = {{ log_uniform = [0.005, 0.2] }}\n"
    );
    let config = Config::layered(Some((&text, "the bench's config")), &[]).expect("a valid config").to_toml();
    std::fs::create_dir_all(dir.join("slurm")).expect("DIR/slurm");
    std::fs::write(dir.join("slurm/config.toml"), &config).expect("slurm/config.toml");
    std::fs::write(dir.join("slurm/jobs.toml"), "shards = 2\n").expect("slurm/jobs.toml");
    let t = Instant::now();
    for k in 0..2 {
        let shard_dir = dir.join(format!("shards/{k}"));
        let run = RunDir::create(&shard_dir, true).expect("a shard's directory");
        run.write_config(&config).expect("config.toml");
        run.write_shard(&Shard { index: k as u32, count: 2 }).expect("shard.toml");
        let mut w = run.create_curves(names, cumulearn::run_dir::measures::Group::NEWEST).expect("curves.csv");
        let mine: Vec<usize> = (k..worlds).step_by(2).collect();
        let mut last: Vec<Vec<f64>> = vec![Vec::new(); mine.len()];
        for b in 0..blocks {
            let rows: Vec<Row> = mine.iter().map(|&i| row(i, b, next)).collect();
            for (l, r) in last.iter_mut().zip(&rows) {
                if l.len() == 10 {
                    l.remove(0);
                }
                l.push(r.block.perf);
            }
            w.write_rows(&rows).expect("rows");
        }
        drop(w);
        let per_world: Vec<WorldSummary> = mine
            .iter()
            .zip(&last)
            .map(|(&i, l)| {
                let fin = l.iter().sum::<f64>() / l.len() as f64;
                WorldSummary {
                    world: i,
                    condition: Condition::Intrinsic,
                    seed: 1,
                    axes: names.iter().cloned().zip(axes[i].iter().copied()).collect(),
                    final_perf: fin,
                    trials_to_50: None,
                    diverged_by: None,
                    reachable_fraction: 1.0,
                    peak_perf: Some(fin),
                    peak_at: Some(trials),
                    auc: Some(fin),
                    trap: None,
                    stopped_at: None,
                }
            })
            .collect();
        let summary = Summary {
            backend: "cpu".into(),
            backend_ids: Vec::new(),
            trials,
            worlds: per_world.len(),
            wall_seconds: 0.0,
            reachable_fraction: Some(1.0),
            conditions: cumulearn::run_dir::summary::groups(&per_world),
            per_world,
        };
        run.write_summary(&summary).expect("summary.json");
        let finished = run.finish_curves(Some(cumulearn::run_dir::CurvesFormat::Parquet)).expect("conversion");
        assert!(finished.is_some_and(|f| f.note.is_none()), "the text this version writes converts");
    }
    println!(
        "{worlds} worlds x {blocks} blocks as two shards in {} ({:.0} s to write)",
        dir.display(),
        t.elapsed().as_secs_f64()
    );
    let exe = env!("CARGO_BIN_EXE_cumulearn");
    let (shard0, merged, figures) = (dir.join("shards/0"), dir.join("merged"), dir.join("figures"));
    let commands: [(&str, Vec<&str>); 6] = [
        ("report", vec!["report", shard0.to_str().unwrap()]),
        ("report --trials", vec!["report", shard0.to_str().unwrap(), "--trials", "400000..500000"]),
        ("plot", vec!["plot", shard0.to_str().unwrap(), "--out", figures.to_str().unwrap()]),
        ("slurm status", vec!["slurm", "status", dir.to_str().unwrap()]),
        (
            "merge --curves csv",
            vec!["merge", dir.to_str().unwrap(), "--out", merged.to_str().unwrap(), "--curves", "csv"],
        ),
        ("merge", vec!["merge", dir.to_str().unwrap(), "--out", merged.to_str().unwrap(), "--force"]),
    ];
    println!("| command | rows read | peak memory (GNU time) | seconds |\n| --- | --- | --- | --- |");
    for (name, args) in commands {
        let kb = dir.join("peak.txt");
        let t = Instant::now();
        let o = std::process::Command::new("/usr/bin/time")
            .args(["-f", "%M", "-o", kb.to_str().unwrap(), exe])
            .args(&args)
            .output()
            .expect("GNU time runs (Debian's `time`)");
        assert!(o.status.success(), "{name}: {}", String::from_utf8_lossy(&o.stderr));
        let peak: u64 = std::fs::read_to_string(&kb).expect("time's output").trim().parse().expect("KiB");
        // (`report` alone reads the summary, not the curves.)
        let rows = if name == "report" {
            0
        } else if name.starts_with("merge") || name == "slurm status" {
            worlds * blocks
        } else {
            worlds.div_ceil(2) * blocks
        };
        println!("| `{name}` | {rows} | {:.1} MB | {:.0} |", peak as f64 * 1024.0 / 1e6, t.elapsed().as_secs_f64());
    }
}
