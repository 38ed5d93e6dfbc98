//! The names of the files a run directory holds, private to `run_dir`: `RunDir` joins them
//! (dir.rs, files.rs) and the formats name their own in messages; nothing above joins one.

/// The command lines that made the run, one per line (a `resume` adds its own).
pub(super) const COMMAND: &str = "COMMAND";
/// The resolved config (rerun it with `--config`).
pub(super) const CONFIG: &str = "config.toml";
/// One row per world per test block (`curves`).
pub(super) const CURVES: &str = "curves.csv";
/// The same, gzipped: how committed runs keep it (`curves_in` finds each form).
pub(super) const CURVES_GZ: &str = "curves.csv.gz";
/// The same rows as Parquet: what a big run's curves.csv becomes when it ends
/// (`curves::finish`, `parquet`).
pub(super) const CURVES_PARQUET: &str = "curves.parquet";
/// Where each of the three is written before it replaces another (`curves::finish`,
/// `resume`).
pub(super) const CURVES_TMP: [&str; 3] = ["curves.csv.tmp", "curves.csv.gz.tmp", "curves.parquet.tmp"];
/// Final performance per world and group (`summary`).
pub(super) const SUMMARY: &str = "summary.json";
/// States and weights to continue from (`checkpoint`).
pub(super) const CHECKPOINT: &str = "checkpoint.bin";
/// Where a checkpoint is written before it replaces the last one.
pub(super) const CHECKPOINT_TMP: &str = "checkpoint.bin.tmp";
/// Chosen worlds' weights at earlier blocks, for `render --from-block` (`snapshots`).
pub(super) const SNAPSHOTS: &str = "snapshots.bin";
/// Which part of a batch the run is (`--shard K/N`; `experiment::shard` reads and writes it).
pub(super) const SHARD: &str = "shard.toml";
/// The lock a process holds on a run directory while it writes it.
pub(super) const LOCK: &str = ".cumulearn.lock";
