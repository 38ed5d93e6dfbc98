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

use cumulearn::experiment::config::Condition;
use cumulearn::run_dir::parquet::{self, Converted};
use cumulearn::run_dir::{Curves, CurvesWriter, Row, RunDir};
use std::path::Path;
use std::time::Instant;

/// Committed runs with the trap columns, whose rows the measures are drawn from.
const SOURCES: [&str; 6] =
    ["sweep-full", "sweep-halving", "trap-flicker", "trap-horizon", "trap-salience", "sub-tasks-re"];

fn main() {
    let args: Vec<usize> = std::env::args().skip(1).filter_map(|a| a.parse().ok()).collect();
    let (worlds, blocks) = (args.first().copied().unwrap_or(65_536), args.get(1).copied().unwrap_or(1_000));
    let results = Path::new(env!("CARGO_MANIFEST_DIR")).join("results");
    let mut pool = Vec::new();
    for name in SOURCES {
        let c = Curves::read(&RunDir::read(&results.join(name)).curves()).expect("a committed run's curves");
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
    let dir = tempfile::tempdir().expect("a temp directory");
    let (csv, out) = (dir.path().join("curves.csv"), dir.path().join("curves.parquet"));

    let t = Instant::now();
    let mut w = CurvesWriter::create(&csv, &names, cumulearn::run_dir::measures::Group::NEWEST).expect("curves.csv");
    for b in 0..blocks {
        let rows: Vec<Row> = (0..worlds)
            .map(|i| Row {
                world: i,
                condition: Condition::Intrinsic,
                seed: 1,
                trial: 500 * (b as u32 + 1),
                block: pool[(next() * pool.len() as f64) as usize],
                axes: axes[i].clone(),
            })
            .collect();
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
