//! The command line, in one place (checked by a test).

use crate::backend::gpu::GpuKernel;
use crate::backend::BackendKind;
use crate::config::Condition;
use clap::{Args, Parser, Subcommand};
use std::path::PathBuf;

#[derive(Debug, Parser)]
#[command(
    name = "cumulearn",
    version,
    about = "Train the robot of 'Cumulative learning through intrinsic reinforcements' as batches of worlds"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run an experiment (default: the paper's, from the embedded configs/paper.toml).
    Train(TrainArgs),
    /// Run a sweep: every point of the config's [sweep.axes] grid as worlds of one batch.
    Sweep(TrainArgs),
    /// Run one of the paper's experiments by name (see `--help` for the list).
    Reproduce(ReproduceArgs),
    /// Continue a stopped, killed or crashed run from its checkpoint.bin, bit for bit as if
    /// it had never stopped; with --trials, train a finished run further.
    Resume(ResumeArgs),
    /// Join finished runs of one experiment made apart (other seeds via run.first_seed, other
    /// conditions or sweep values, other machines) into one run directory for plot and report.
    Merge {
        /// The run directories, each finished (with a summary.json).
        #[arg(required = true, num_args = 2..)]
        dirs: Vec<PathBuf>,
        /// The merged run directory; must be empty or new.
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
        /// Write into a non-empty directory, replacing a previous run's files.
        #[arg(long)]
        force: bool,
    },
    /// Measure world-steps per second of training.
    Bench(BenchArgs),
    /// Draw a run's figures (the paper's Figs. 3–6) from its curves.csv as SVG and PNG.
    Plot(PlotArgs),
    /// Print a run's summary as a markdown table: final performance per condition (and sweep
    /// point) with its 95% interval, every seed's final performance and trials to 50%.
    Report {
        /// Run directories (each with a summary.json).
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
    },
}

#[derive(Debug, Args)]
pub struct TrainArgs {
    /// A TOML config layered over the paper's (only the keys it changes are needed; not for
    /// reproduce, which runs its experiment's own).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Run only these conditions (repeat or comma-separate).
    #[arg(long, value_enum, value_delimiter = ',')]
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
    #[command(flatten)]
    pub session: SessionArgs,
}

/// How a run is carried out, for a fresh run and a resumed one alike.
#[derive(Debug, Args)]
pub struct SessionArgs {
    /// Which backend runs the worlds [default: auto for a new run; for `resume`, the kind
    /// that ran the run so far, so that it continues bit for bit].
    #[arg(long, value_enum)]
    pub backend: Option<BackendKind>,
    /// The GPU backend's kernel [default: workgroup on a GPU, invocation on a software adapter;
    /// docs/gpu.md]; recorded in summary.json with the backend.
    #[arg(long, value_enum)]
    pub gpu_kernel: Option<GpuKernel>,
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
}

fn at_least_one(s: &str) -> Result<usize, String> {
    match s.parse::<usize>() {
        Ok(v) if v >= 1 => Ok(v),
        _ => Err(format!("`{s}` is not a whole number of at least 1")),
    }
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

impl TrainArgs {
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
    /// Experiment: fig3 (Figs. 3–5), fig6, or a sensitivity study (sens-geometry,
    /// sens-eat-radius, sens-hand, sens-fovea, sens-test-noise).
    #[arg(value_parser = clap::builder::PossibleValuesParser::new(crate::experiments::NAMES))]
    pub name: String,
    /// Everything `train` takes, layered over the experiment's config (default --out:
    /// results/<name>).
    #[command(flatten)]
    pub run: TrainArgs,
}

#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Backends to time, comma-separated; several are timed with their repeats interleaved and
    /// compared.
    #[arg(long, value_enum, value_delimiter = ',', default_value = "cpu")]
    pub backend: Vec<BackendKind>,
    /// GPU kernels to time, comma-separated, each as its own setup [default: the adapter's].
    #[arg(long, value_enum, value_delimiter = ',')]
    pub gpu_kernel: Vec<GpuKernel>,
    /// The device's peak memory bandwidth in GB/s, for the fraction of it the weight traffic
    /// reaches [default: known for H100, H200 and A100 80GB by the adapter's name].
    #[arg(long, value_name = "GBPS")]
    pub peak_gbps: Option<f64>,
    /// Batch sizes to time, comma-separated (e.g. 1,64,1024).
    #[arg(long, value_delimiter = ',', default_values_t = [1usize, 64, 1024], value_parser = at_least_one)]
    pub worlds: Vec<usize>,
    /// World-steps per timed repeat, about: whole trials are run, at least one per world,
    /// so a large batch times at least one trial per world; the table gives the steps run.
    #[arg(long, default_value_t = 2_000_000, value_parser = clap::value_parser!(u64).range(1..))]
    pub steps: u64,
    /// Timed repeats per batch size (and setup); the median is reported.
    #[arg(long, default_value_t = 5, value_parser = at_least_one)]
    pub repeats: usize,
    /// Also write the table as CSV.
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Overwrite an existing --out file.
    #[arg(long)]
    pub force: bool,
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
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn cli_definition_is_consistent() {
        Cli::command().debug_assert();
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
            t.overrides(),
            vec!["learning.Re=3", "run.conditions=[\"intrinsic\",\"sub-tasks\"]", "run.trials=100"]
        );
        assert!(Cli::try_parse_from(["cumulearn", "train", "--condition", "lazy"]).is_err());
    }
}
