//! The command line, in one place (checked by a test): clap's types live here alone, and
//! what the library takes (its options and enums) is made from them here.
//!
//! Over 450 lines on purpose: the whole command line in one file, checked by one test.

use crate::backend::gpu::{GpuKernel, GpuVariant};
use crate::backend::BackendKind;
use crate::commands::render::Noise;
use crate::commands::train::{SnapshotPlan, TrainOptions};
use crate::experiment::config::Condition;
use crate::experiment::shard::Shard;
use crate::run_dir::dir::command_line;
use crate::run_dir::metrics::Metric;
use crate::run_dir::CurvesFormat;
use clap::{Args, Parser, Subcommand};
use std::path::PathBuf;

/// clap's mirror of a library enum, each value with its `--help` text, so that the library
/// needs no clap. `From` both ways is an exhaustive match: a value added on one side alone
/// does not build. (`Condition` derives `ValueEnum` itself until the reinforcement terms
/// replace it.)
macro_rules! mirror {
    ($(#[$meta:meta])* $name:ident => $lib:ident { $($(#[$vmeta:meta])* $variant:ident),* $(,)? }) => {
        $(#[$meta])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
        pub enum $name {
            $($(#[$vmeta])* $variant),*
        }

        impl From<$name> for $lib {
            fn from(v: $name) -> $lib {
                match v {
                    $($name::$variant => $lib::$variant),*
                }
            }
        }

        impl From<$lib> for $name {
            fn from(v: $lib) -> $name {
                match v {
                    $($lib::$variant => $name::$variant),*
                }
            }
        }
    };
}

mirror! {
    /// `--backend`: which backend runs the worlds.
    BackendArg => BackendKind {
        Cpu,
        Gpu,
        /// The CPU backend or a hardware GPU adapter, whichever is expected to step this batch
        /// faster, saying so with its numbers (docs/commands.md); never a software adapter such
        /// as llvmpipe, which runs the shaders several times slower than the CPU backend.
        Auto,
    }
}

mirror! {
    /// `--gpu-kernel`: which compute kernel steps the worlds (docs/gpu.md).
    GpuKernelArg => GpuKernel {
        /// One invocation per world (`shaders/kernels/invocation.wgsl`): each walks its windows
        /// alone; the lanes of a SIMD group read rows of different worlds.
        Invocation,
        /// One workgroup per world (`shaders/kernels/workgroup.wgsl`): the lanes share each
        /// window's rows and read neighbouring addresses; the scalar parts run on one lane.
        Workgroup,
    }
}

mirror! {
    /// `bench --gpu-variant`: the kernels as they are or their frozen baseline, each value's help a line of
    /// `GpuVariant`'s (docs/gpu.md, "Cost model per world-step", says it all); `bench --help`
    /// lists them, and the GPU bundle reads them from there.
    GpuVariantArg => GpuVariant {
        /// The workgroup kernel frozen before the ladder of changes (shaders/frozen/), loops counted down.
        Old,
        /// The kernels as they are: one `step()`, the lead's values in workgroup memory.
        LeanLanes,
    }
}

mirror! {
    /// `--curves`: what a finished run's curves become.
    CurvesArg => CurvesFormat {
        /// curves.csv as it is.
        Csv,
        /// curves.csv.gz: the same bytes gzipped.
        Gz,
        /// curves.parquet (zstd), 5 to 12 times smaller than the text (src/run_dir/parquet/).
        Parquet,
    }
}

mirror! {
    /// `report --by`: what a leaderboard ranks groups by.
    MetricArg => Metric {
        /// Mean final performance over seeds (higher first).
        Final,
        /// Mean area under the performance curve (mean performance over all test blocks).
        Auc,
        /// Median trials to 50% over all seeds, a seed that never got there counting as never
        /// (fewer first).
        T50,
    }
}

mirror! {
    /// `render --noise`: the action noise of the replay.
    NoiseArg => Noise {
        /// As in the test block (agent.test_noise): the trial the block ran.
        Test,
        /// None: the actors' own choice, not a trial the block ran.
        Off,
    }
}

/// The library's values of a list of mirrored flags.
pub fn values<A: Copy + Into<L>, L>(args: &[A]) -> Vec<L> {
    args.iter().map(|&a| a.into()).collect()
}

#[derive(Debug, Parser)]
#[command(
    name = "cumulearn",
    version,
    about = "Train the robot of 'Cumulative learning through intrinsic reinforcements' as batches of worlds"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
    /// CPU threads to step the worlds on [default: one per core] (for a shared machine).
    #[arg(long, global = true, value_name = "N", value_parser = at_least_one)]
    pub threads: Option<usize>,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run an experiment (default: the paper's, from the embedded configs/paper.toml).
    Train(TrainArgs),
    /// Run a sweep: every point of the config's [sweep] (a grid of [sweep.axes], or points
    /// sampled from it with method = "random" or "sobol") as worlds of one batch.
    Sweep(TrainArgs),
    /// Run one of the paper's experiments by name (see `--help` for the list), on the CPU
    /// backend unless --backend: it made the committed results/, and a GPU's runs agree with
    /// them within `check`'s tolerances, not bit for bit.
    Reproduce(ReproduceArgs),
    /// Continue a stopped, killed or crashed run from its checkpoint.bin, bit for bit as if
    /// it had never stopped; with --trials, train a finished run further.
    Resume(ResumeArgs),
    /// Join finished runs of one experiment made apart (other seeds via run.first_seed, other
    /// conditions or sweep values, other machines) into one run directory for plot and report.
    Merge {
        /// The run directories, each finished (with a summary.json); for the shards of one
        /// batch (`--shard`), the shard directories or the one directory that holds them.
        #[arg(required = true, num_args = 1..)]
        dirs: Vec<PathBuf>,
        /// The merged run directory; must be empty or new.
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
        /// Write into a non-empty directory, replacing a previous run's files.
        #[arg(long)]
        force: bool,
        /// What the merged curves.csv becomes, as for `train --curves` [default: parquet from
        /// 1 GiB of text, else csv].
        #[arg(long, value_enum, value_name = "FORMAT")]
        curves: Option<CurvesArg>,
    },
    /// Turn a run's curves into another form (curves.csv, curves.csv.gz or curves.parquet)
    /// without training: the new file is synced and renamed into place before the old one goes.
    Convert {
        /// The run directory (with curves in any form).
        dir: PathBuf,
        /// The form the curves are to be in.
        #[arg(long, value_enum, value_name = "FORMAT")]
        curves: CurvesArg,
    },
    /// Measure world-steps per second of training.
    Bench(BenchArgs),
    /// Check the GPU backend against the CPU reference on the adapter present: events
    /// exactly, weights and state within tolerance, learning curves within the seeds' spread
    /// (docs/gpu.md). Run it on any new GPU, driver or build before trusting it with a sweep;
    /// exit status 1 names the failed check, the world and the trial, step and state field where
    /// it first differed, and writes both backends' state there to check-failure-*.json.
    Check {
        /// Smaller batches and fewer trials: seconds on a GPU instead of a minute.
        #[arg(long)]
        quick: bool,
        /// GPU kernels to check, comma-separated [default: both].
        #[arg(long, value_enum, value_delimiter = ',')]
        gpu_kernel: Vec<GpuKernelArg>,
        /// Only print the adapter, its driver and features (exit status 1 without one).
        #[arg(long)]
        adapter: bool,
        /// Only the arithmetic probes: whether the driver fuses multiply-adds, its division's
        /// error, the shaders' exp and sin/cos against their Rust mirrors.
        #[arg(long)]
        probes: bool,
        /// Only the big check: 65,536 worlds in binding chunks, one short block, the worlds at
        /// each chunk boundary against CPU runs of those worlds (with --quick: 1,024 in 4 chunks).
        #[arg(long)]
        big: bool,
        /// Only the GPU compiler's statistics of every kernel (registers, spills, waves, ...: what
        /// the driver reports through VK_KHR_pipeline_executable_properties), as a table, and as
        /// a CSV at CSV (overwritten) where one is named (docs/gpu.md).
        #[arg(long, value_name = "CSV", num_args = 0..=1, require_equals = true)]
        compiler: Option<Option<PathBuf>>,
    },
    /// Draw a run's figures (the paper's Figs. 3–6) from its curves.csv as SVG and PNG.
    Plot(PlotArgs),
    /// Replay a world's test trials from the run's checkpoint and draw them: an animated SVG
    /// (default), an animated GIF or a PNG contact sheet of every step.
    Render(RenderArgs),
    /// Print a run's summary as a markdown table: final performance per condition (and sweep
    /// point) with its 95% interval, every seed's final performance and trials to 50%.
    Report {
        /// Run directories (each with a summary.json).
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Print the K best groups (condition × sweep point) as a ranked leaderboard; the full
        /// table then only with --all. A sweep of more than 24 groups gets its top 10 by default.
        #[arg(long, value_name = "K", value_parser = clap::value_parser!(u32).range(1..))]
        top: Option<u32>,
        /// What the leaderboard ranks by: mean final performance, area under the curve (mean
        /// performance over all blocks), or median trials to 50%.
        #[arg(long, value_enum, default_value_t = MetricArg::Final, value_name = "METRIC")]
        by: MetricArg,
        /// Also print the full table, every group and every seed.
        #[arg(long)]
        all: bool,
        /// Print the trap table only, its measures averaged over the test blocks at FROM to TO
        /// training trials (inclusive) instead of the last 10: a window of training.
        #[arg(long, value_name = "FROM..TO", value_parser = parse_window)]
        trials: Option<(u32, u32)>,
    },
    /// Whether two groups of seeds learn equally often: `RUN_DIR[:CONDITION[,AXIS=VALUE...]]`
    /// each (e.g. `results/fig6:sub-tasks,learning.Re=45`), or several joined by `+`, pooled
    /// (samples of one configuration on disjoint seeds). Groups with the same seeds are
    /// paired (exact sign test); others are independent (Fisher's exact test).
    Compare {
        /// The first group.
        #[arg(required_unless_present = "family")]
        a: Option<crate::commands::compare::Pooled>,
        /// The second group.
        #[arg(required_unless_present = "family")]
        b: Option<crate::commands::compare::Pooled>,
        /// A family of tests (a TOML file: `name`, then `[[test]]` tables of `name`, `a`, `b`,
        /// and `kind = "interaction"` with `c`, `d` or `kind = "logrank"`), each with its
        /// statistic, effect, raw p and p adjusted by Holm within the family.
        #[arg(long, value_name = "FILE", conflicts_with_all = ["a", "b"])]
        family: Option<PathBuf>,
    },
    /// Run a batch on a Slurm cluster as an array of shards, merged when all have finished
    /// (docs/cluster.md).
    #[command(subcommand)]
    Slurm(SlurmCommand),
}

#[derive(Debug, Subcommand)]
pub enum SlurmCommand {
    /// Write DIR/slurm/array.sbatch and merge.sbatch and submit them: the shards as a job
    /// array, then the merge and the figures once every shard has finished.
    Submit(SubmitArgs),
    /// Each shard's progress (test blocks done of the run's) and job state, and the merge's.
    Status {
        /// The directory given to `slurm submit --out`.
        #[arg(value_name = "DIR")]
        dir: PathBuf,
    },
}

#[derive(Debug, Args)]
pub struct SubmitArgs {
    /// A TOML config layered over the paper's; its resolved form is kept in DIR/slurm/config.toml.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Set any config key, as for train (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Parts to split the batch's worlds into: one array task each.
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
    pub shards: u32,
    /// The run directory: shards run in DIR/shards/K/, the merged run and figures land in DIR.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Time limit of each shard's job (sbatch --time), e.g. 04:00:00; a shard stopped by it
    /// is requeued and resumes.
    #[arg(long, value_name = "HH:MM:SS")]
    pub time: Option<String>,
    /// Slurm partition (sbatch --partition).
    #[arg(long, value_name = "P")]
    pub partition: Option<String>,
    /// GPUs per shard (sbatch --gpus-per-task); the shards then run on the GPU backend.
    #[arg(long, value_name = "G")]
    pub gpus_per_task: Option<u32>,
    /// CPUs per shard (sbatch --cpus-per-task).
    #[arg(long, value_name = "C")]
    pub cpus_per_task: Option<u32>,
    /// Any other sbatch option for both jobs, e.g. `--sbatch-arg=--account=lab` (repeatable).
    #[arg(long = "sbatch-arg", value_name = "ARG", allow_hyphen_values = true)]
    pub sbatch_arg: Vec<String>,
    /// Backend of the shards [default: gpu with --gpus-per-task, else cpu].
    #[arg(long, value_enum)]
    pub backend: Option<BackendArg>,
    /// Seconds before its time limit at which Slurm warns a shard (SIGUSR1), so that it can
    /// finish its block and checkpoint.
    #[arg(long, value_name = "SECONDS", default_value_t = 120)]
    pub warn: u32,
    /// Write the scripts without submitting them.
    #[arg(long)]
    pub dry_run: bool,
    /// Write into a non-empty DIR: replaces the scripts and clears an old merge's and each old
    /// shard's run files.
    #[arg(long)]
    pub force: bool,
}

#[derive(Debug, Args)]
pub struct TrainArgs {
    /// A TOML config layered over the paper's (only the keys it changes are needed).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    #[command(flatten)]
    pub run: RunArgs,
}

/// What `train`, `sweep` and `reproduce` share: the run's flags over its config.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// Run only these conditions (repeat or comma-separate): presets (extrinsic, sub-tasks,
    /// intrinsic, progress) or the config's own, `[conditions.NAME]`.
    #[arg(long, value_delimiter = ',')]
    pub condition: Vec<Condition>,
    /// Training trials per world (run.trials).
    #[arg(long)]
    pub trials: Option<u32>,
    /// Replications per condition (run.seeds).
    #[arg(long)]
    pub seeds: Option<u32>,
    /// Set any config key, e.g. `--set learning.Re=10` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Run directory (default: runs/train-<unix time>; for reproduce, results/NAME); must be
    /// empty or new.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Write into a non-empty run directory, replacing its files.
    #[arg(long)]
    pub force: bool,
    /// Keep the weights of some worlds at the first test block at or past every multiple of
    /// this many trials in snapshots.bin, for `render --from-block`.
    #[arg(long, value_name = "TRIALS", value_parser = clap::value_parser!(u32).range(1..))]
    pub snapshot_every: Option<u32>,
    /// The last snapshot: none after this many trials (learning is fastest early on).
    #[arg(long, value_name = "TRIALS", requires = "snapshot_every")]
    pub snapshot_until: Option<u32>,
    /// Which worlds --snapshot-every keeps: the first this many seeds of every condition and
    /// sweep point.
    #[arg(long, value_name = "N", default_value_t = 1, requires = "snapshot_every", value_parser = clap::value_parser!(u32).range(1..))]
    pub snapshot_seeds: u32,
    /// Run only the K-th of N parts of the batch's worlds (0 ≤ K < N; world i is in part
    /// i mod N); `slurm/N` takes K from $SLURM_ARRAY_TASK_ID. `cumulearn merge` joins the parts.
    #[arg(long, value_name = "K/N", value_parser = shard)]
    pub shard: Option<Shard>,
    #[command(flatten)]
    pub session: SessionArgs,
}

/// How a run is carried out, for a fresh run and a resumed one alike.
#[derive(Debug, Args)]
pub struct SessionArgs {
    /// Which backend runs the worlds [default: auto for a new run; for `resume`, the kind
    /// that ran the run so far, so that it continues bit for bit].
    #[arg(long, value_enum)]
    pub backend: Option<BackendArg>,
    /// The GPU backend's kernel [default: workgroup on a GPU, invocation on a software adapter;
    /// docs/gpu.md]; recorded in summary.json with the backend.
    #[arg(long, value_enum)]
    pub gpu_kernel: Option<GpuKernelArg>,
    /// No progress report.
    #[arg(long, short)]
    pub quiet: bool,
    /// Stop after the test block that reaches this many training trials, leaving a
    /// checkpoint; `cumulearn resume RUN_DIR` continues (for jobs with a time limit).
    #[arg(long, value_name = "TRIALS", value_parser = clap::value_parser!(u32).range(1..))]
    pub until: Option<u32>,
    /// Seconds between checkpoints (taken at the end of a test block; 0: every block).
    #[arg(long, value_name = "SECONDS", default_value_t = 60.0, value_parser = seconds)]
    pub checkpoint_every: f64,
    /// What curves.csv becomes when the run finishes: kept as it is, gzipped into
    /// curves.csv.gz (the same bytes), or converted to curves.parquet (zstd, 5 to 12 times
    /// smaller than the text) [default: parquet from 1 GiB of text, else csv]. Every reader of
    /// the project reads each, pandas and polars in one call; `resume` turns either back into
    /// curves.csv first.
    #[arg(long, value_enum, value_name = "FORMAT")]
    pub curves: Option<CurvesArg>,
    /// The same as --curves gz.
    #[arg(long, conflicts_with = "curves")]
    pub gzip_curves: bool,
    /// On SIGTERM, SIGINT or SIGUSR1, the seconds allowed to finish the block in progress and
    /// checkpoint it before stopping (exit status 75); a block that would take longer is left
    /// and the last checkpoint stands. A second signal stops at once.
    #[arg(long, value_name = "SECONDS", default_value_t = 20.0, value_parser = seconds)]
    pub grace: f64,
}

fn at_least_one(s: &str) -> Result<usize, String> {
    match s.parse::<usize>() {
        Ok(v) if v >= 1 => Ok(v),
        _ => Err(format!("`{s}` is not a whole number of at least 1")),
    }
}

fn shard(s: &str) -> Result<Shard, String> {
    Shard::parse(s)
}

fn seconds(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v >= 0.0 => Ok(v),
        _ => Err(format!("`{s}` is not a number of seconds (0 or more)")),
    }
}

#[derive(Debug, Args)]
pub struct ResumeArgs {
    /// The run directory (with its checkpoint.bin).
    #[arg(value_name = "RUN_DIR")]
    pub run_dir: PathBuf,
    /// Train to this many trials instead of the run's own run.trials.
    #[arg(long)]
    pub trials: Option<u32>,
    #[command(flatten)]
    pub session: SessionArgs,
}

impl SessionArgs {
    /// The options of a run into `out`, recording this process's command line.
    pub fn options(&self, out: PathBuf) -> TrainOptions {
        TrainOptions {
            progress: !self.quiet,
            until: self.until,
            checkpoint_every: self.checkpoint_every,
            command: Some(command_line()),
            gpu_kernel: self.gpu_kernel.map(GpuKernel::from),
            curves: if self.gzip_curves { Some(CurvesFormat::Gz) } else { self.curves.map(CurvesFormat::from) },
            ..TrainOptions::new(out, self.backend.map(BackendKind::from))
        }
    }
}

impl RunArgs {
    /// The options of the run: `--out` or `default_out`, `--force`, the session flags.
    pub fn options(&self, default_out: PathBuf) -> crate::Result<TrainOptions> {
        let out = self.out.clone().unwrap_or(default_out);
        let shard = self.shard.unwrap_or(Shard::WHOLE);
        let snapshots = self.snapshot_every.map(|every| SnapshotPlan {
            every,
            until: self.snapshot_until.unwrap_or(u32::MAX),
            seeds: self.snapshot_seeds,
        });
        Ok(TrainOptions { force: self.force, snapshots, shard, ..self.session.options(out) })
    }

    /// The flags as config overrides, after the user's `--set`s.
    pub fn overrides(&self) -> Vec<String> {
        let mut sets = self.set.clone();
        if !self.condition.is_empty() {
            let names: Vec<String> = self.condition.iter().map(|c| format!("\"{c}\"")).collect();
            sets.push(format!("run.conditions=[{}]", names.join(",")));
        }
        if let Some(t) = self.trials {
            sets.push(format!("run.trials={t}"));
        }
        if let Some(s) = self.seeds {
            sets.push(format!("run.seeds={s}"));
        }
        sets
    }
}

#[derive(Debug, Args)]
pub struct ReproduceArgs {
    /// Experiment: fig3 (Figs. 3–5), fig6, shoulder-at-mouth (Figs. 3–5 in the earlier
    /// geometry), td-previous and td-previous-at-mouth (the two readings of the TD errors), a
    /// sensitivity study (sens-geometry, sens-eat-radius, sens-hand, sens-fovea,
    /// sens-test-noise), noisy-distractor (beyond the paper: the progress condition and a
    /// flickering distractor), or the trap runs beyond it (trap-flicker, trap-salience,
    /// trap-horizon, sub-tasks-re).
    #[arg(value_parser = clap::builder::PossibleValuesParser::new(crate::experiment::catalog::names()))]
    pub name: String,
    /// Everything `train` takes but --config, layered over the experiment's config (default
    /// --out: results/<name>).
    #[command(flatten)]
    pub run: RunArgs,
}

#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Backends to time, comma-separated; several are timed with their repeats interleaved and
    /// compared.
    #[arg(long, value_enum, value_delimiter = ',', default_value = "cpu")]
    pub backend: Vec<BackendArg>,
    /// GPU kernels to time, comma-separated, each as its own setup [default: the adapter's].
    #[arg(long, value_enum, value_delimiter = ',')]
    pub gpu_kernel: Vec<GpuKernelArg>,
    /// Variants of each GPU kernel to time, comma-separated, each as its own setup
    /// (docs/gpu.md, "Cost model per world-step") [default: the newest].
    #[arg(long, value_enum, value_delimiter = ',')]
    pub gpu_variant: Vec<GpuVariantArg>,
    /// The device's peak memory bandwidth in GB/s, for the fraction of it the weight traffic
    /// reaches [default: known for H100, H200 and A100 80GB by the adapter's name].
    #[arg(long, value_name = "GBPS")]
    pub peak_gbps: Option<f64>,
    /// Batch sizes to time, comma-separated (e.g. 1,64,1024).
    #[arg(long, value_delimiter = ',', default_values_t = [1usize, 64, 1024, 4096], value_parser = at_least_one)]
    pub worlds: Vec<usize>,
    /// World-steps per timed repeat, about: whole trials are run, at least one per world,
    /// so a large batch times at least one trial per world; the table gives the steps run.
    #[arg(long, default_value_t = 2_000_000, value_parser = clap::value_parser!(u64).range(1..))]
    pub steps: u64,
    /// Timed repeats per batch size (and setup); the median and the range are reported.
    #[arg(long, default_value_t = 5, value_parser = at_least_one)]
    pub repeats: usize,
    /// Also write the table as CSV.
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Overwrite an existing --out file.
    #[arg(long)]
    pub force: bool,
}

impl BenchArgs {
    pub fn options(&self) -> crate::commands::bench::BenchOptions {
        crate::commands::bench::BenchOptions {
            backend: values(&self.backend),
            gpu_kernel: values(&self.gpu_kernel),
            gpu_variant: values(&self.gpu_variant),
            peak_gbps: self.peak_gbps,
            worlds: self.worlds.clone(),
            steps: self.steps,
            repeats: self.repeats,
            out: self.out.clone(),
            force: self.force,
        }
    }
}

impl SubmitArgs {
    pub fn options(&self) -> crate::commands::slurm::SubmitOptions {
        crate::commands::slurm::SubmitOptions {
            config: self.config.clone(),
            set: self.set.clone(),
            shards: self.shards,
            out: self.out.clone(),
            time: self.time.clone(),
            partition: self.partition.clone(),
            gpus_per_task: self.gpus_per_task,
            cpus_per_task: self.cpus_per_task,
            sbatch_arg: self.sbatch_arg.clone(),
            backend: self.backend.map(BackendKind::from),
            warn: self.warn,
            dry_run: self.dry_run,
            force: self.force,
        }
    }
}

#[derive(Debug, Args)]
pub struct PlotArgs {
    /// Run directory holding curves.csv (it may still be training).
    #[arg(value_name = "RUN_DIR")]
    pub run_dir: PathBuf,
    /// Write the figures here instead of into RUN_DIR (replacing figures of the same name).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Running mean over this many test blocks per seed before averaging (1: none).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..))]
    pub smooth: u32,
    /// Per-point Figs. 3–5 for the K best sweep points by final performance (every point of a
    /// sweep with no more); the per-axis figures show them all.
    #[arg(long, value_name = "K", default_value_t = crate::commands::plot::DEFAULT_TOP)]
    pub top: usize,
    /// Per-point figures for this point instead of the best, `AXIS=VALUE,...` with the run's
    /// sweep values (e.g. `learning.Re=5,learning.eta_a_arm=0.1`); repeat for more.
    #[arg(long, value_name = "AXIS=VALUE,...", value_parser = parse_point)]
    pub point: Vec<Vec<(String, f64)>>,
}

impl PlotArgs {
    pub fn options(&self) -> crate::commands::plot::PlotOptions {
        crate::commands::plot::PlotOptions { smooth: self.smooth as usize, top: self.top, points: self.point.clone() }
    }
}

/// `learning.Re=5,learning.eta_a_arm=0.1` as (axis, value) pairs.
fn parse_point(s: &str) -> Result<Vec<(String, f64)>, String> {
    s.split(',')
        .map(|pair| {
            let (k, v) = pair.split_once('=').ok_or_else(|| format!("`{pair}`: expected AXIS=VALUE"))?;
            let v: f64 = v.trim().parse().map_err(|_| format!("`{pair}`: `{v}` is not a number"))?;
            Ok((k.trim().to_string(), v))
        })
        .collect()
}

#[derive(Debug, Args)]
pub struct RenderArgs {
    /// The run directory (with its checkpoint.bin).
    #[arg(value_name = "RUN_DIR")]
    pub run_dir: PathBuf,
    /// The world, by its index in the batch (curves.csv's `world` column).
    #[arg(long, conflicts_with_all = ["condition", "seed"], required_unless_present = "condition")]
    pub world: Option<usize>,
    /// The world, by its condition's name (with --seed).
    #[arg(long, requires = "seed")]
    pub condition: Option<Condition>,
    /// The world, by its seed (with --condition).
    #[arg(long, requires = "condition")]
    pub seed: Option<u32>,
    /// Test trials to replay, of the test block the checkpoint ended (or --from-block's).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..))]
    pub trials: u32,
    /// The first of them, counted from 0 among the block's test trials.
    #[arg(long, value_name = "T", default_value_t = 0)]
    pub first_trial: u32,
    /// Action noise: as in the test blocks (the trials they ran), or none.
    #[arg(long, value_enum, default_value = "test")]
    pub noise: NoiseArg,
    /// Draw the world also as it was at the snapshot after this many training trials and
    /// every later one (train --snapshot-every), side by side, every stage on that block's
    /// test trials (the same starts and noise).
    #[arg(long, value_name = "TRIALS")]
    pub from_block: Option<u32>,
    /// With a .png --out: this one step (0: the start) instead of a contact sheet.
    #[arg(long)]
    pub step: Option<usize>,
    /// The file to write; its extension picks the format: .svg, .gif or .png [default:
    /// CONDITION-seedS.svg in the current directory].
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Overwrite an existing --out file.
    #[arg(long)]
    pub force: bool,
}

impl RenderArgs {
    pub fn world(&self) -> crate::commands::render::WorldChoice {
        match (self.world, self.condition, self.seed) {
            (Some(i), _, _) => crate::commands::render::WorldChoice::Index(i),
            (None, Some(condition), Some(seed)) => crate::commands::render::WorldChoice::Seed { condition, seed },
            _ => unreachable!("clap requires --world or --condition with --seed"),
        }
    }
}

/// `FROM..TO` training trials, FROM at most TO.
fn parse_window(s: &str) -> Result<(u32, u32), String> {
    let bad = || format!("`{s}` is not FROM..TO (training trials, e.g. 7500..20000)");
    let (a, b) = s.split_once("..").ok_or_else(bad)?;
    let (a, b): (u32, u32) = (a.trim().parse().map_err(|_| bad())?, b.trim().parse().map_err(|_| bad())?);
    if a > b {
        return Err(format!("`{s}`: FROM is past TO"));
    }
    Ok((a, b))
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn cli_definition_is_consistent() {
        Cli::command().debug_assert();
    }

    /// Each mirror's flag values, read back by the library's `FromStr` (what the Python module
    /// parses with) or named by its `name`, are the mirror's values.
    #[test]
    fn mirrors_take_the_names_the_library_reads() {
        use clap::ValueEnum;
        fn parsed<A, L>() -> usize
        where
            A: ValueEnum + Copy + Into<L>,
            L: std::str::FromStr + PartialEq + std::fmt::Debug,
            L::Err: std::fmt::Debug,
        {
            for a in A::value_variants() {
                let name = a.to_possible_value().expect("no value is hidden").get_name().to_string();
                assert_eq!(name.parse::<L>().unwrap(), (*a).into(), "`{name}`");
            }
            A::value_variants().len()
        }
        assert_eq!(parsed::<BackendArg, BackendKind>(), BackendKind::ALL.len());
        assert_eq!(parsed::<CurvesArg, CurvesFormat>(), CurvesFormat::ALL.len());
        assert_eq!(parsed::<MetricArg, Metric>(), Metric::ALL.len());
        assert_eq!(parsed::<NoiseArg, Noise>(), 2);
        for a in GpuKernelArg::value_variants() {
            assert_eq!(a.to_possible_value().unwrap().get_name(), GpuKernel::from(*a).name());
        }
        for v in GpuVariant::ALL {
            let a = GpuVariantArg::from(v);
            assert_eq!(a.to_possible_value().unwrap().get_name(), v.name(), "the flag's value is the row's name");
        }
        let e = "gpus".parse::<BackendKind>().unwrap_err().to_string();
        assert_eq!(e, "`gpus` is not a backend: choose cpu, gpu, auto");
    }

    #[test]
    fn flags_become_overrides() {
        let cli = Cli::try_parse_from([
            "cumulearn",
            "train",
            "--condition",
            "intrinsic,sub-tasks",
            "--trials",
            "100",
            "--set",
            "learning.Re=3",
        ])
        .unwrap();
        let Command::Train(t) = cli.command else { panic!("train") };
        assert_eq!(
            t.run.overrides(),
            vec!["learning.Re=3", "run.conditions=[\"intrinsic\",\"sub-tasks\"]", "run.trials=100"]
        );
        // Any name parses (the config refuses one it does not define); one that no config
        // could define does not.
        assert!(Cli::try_parse_from(["cumulearn", "train", "--condition", "lazy"]).is_ok());
        assert!(Cli::try_parse_from(["cumulearn", "train", "--condition", "half mix"]).is_err());
    }

    #[test]
    fn threads_and_shard_are_typed_and_reproduce_takes_no_config() {
        let cli = Cli::try_parse_from(["cumulearn", "train", "--threads", "3", "--shard", "1/4"]).unwrap();
        let Command::Train(t) = cli.command else { panic!("train") };
        assert_eq!((cli.threads, t.run.shard), (Some(3), Some(Shard { index: 1, count: 4 })));
        let e = Cli::try_parse_from(["cumulearn", "train", "--shard", "4/4"]).unwrap_err().to_string();
        assert!(e.contains("--shard") && e.contains("4/4"), "{e}");
        assert!(Cli::try_parse_from(["cumulearn", "--threads", "2", "bench"]).unwrap().threads == Some(2));
        assert!(Cli::try_parse_from(["cumulearn", "reproduce", "fig3", "--config", "x.toml"]).is_err());
    }
}
