//! `cumulearn slurm submit|status`: a batch on a Slurm cluster as a job array of shards
//! (crate::experiment::shard), merged into one run when all have finished, on Slurm itself (`sbatch`,
//! `squeue`, `scontrol`) with no scheduler of our own. docs/cluster.md is the user's guide.
//!
//! DIR/slurm/ holds `config.toml` (the resolved config every shard runs), `array.sbatch` and
//! `merge.sbatch` (crate::commands::slurm::script), `jobs.toml` (the shard count and the job ids, read
//! by `status`) and the jobs' logs; the shards run in DIR/shards/K/; the merged run lands in
//! DIR.

pub mod script;
mod status;

pub use status::status;

use crate::backend::BackendKind;
use crate::error::{ConfigError, Error, Result};
use crate::experiment::batch::Batch;
use crate::experiment::config::Config;
use crate::experiment::shard::Shard;
use crate::run_dir::submission::{Jobs, Layout, ARRAY_SCRIPT, MERGE_SCRIPT};
use crate::run_dir::{atomic, RunDir};
use std::path::PathBuf;
use std::process::Command;

fn slurm_error(message: String) -> Error {
    Error::Slurm(message)
}

/// Runs a Slurm command, returning its stdout; an error names the command and says what it printed.
fn run(program: &str, args: &[String]) -> Result<String> {
    let shown =
        std::iter::once(program.to_string()).chain(args.iter().map(|a| script::quote(a))).collect::<Vec<_>>().join(" ");
    let out = Command::new(program).args(args).output().map_err(|e| {
        slurm_error(format!(
            "cannot run `{shown}`: {e} (is this a Slurm login node? `--dry-run` writes the scripts without submitting)"
        ))
    })?;
    if !out.status.success() {
        return Err(slurm_error(format!(
            "`{shown}` failed ({}): {}",
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        )));
    }
    Ok(String::from_utf8_lossy(&out.stdout).into_owned())
}

/// The job id `sbatch --parsable` prints (`ID` or `ID;CLUSTER`).
fn job_id(printed: &str) -> Result<String> {
    let id = printed.trim().split(';').next().unwrap_or_default().to_string();
    if id.is_empty() || !id.chars().all(|c| c.is_ascii_digit()) {
        return Err(slurm_error(format!("sbatch --parsable printed `{}`, not a job id", printed.trim())));
    }
    Ok(id)
}

/// What `cumulearn slurm submit` submits (docs/cluster.md; each field is the flag of its name).
#[derive(Clone, Debug)]
pub struct SubmitOptions {
    /// A TOML config layered over the paper's.
    pub config: Option<PathBuf>,
    /// Config overrides, `KEY=VALUE`.
    pub set: Vec<String>,
    /// Parts to split the batch's worlds into: one array task each.
    pub shards: u32,
    /// The run directory: shards in DIR/shards/K/, the merged run and figures in DIR.
    pub out: PathBuf,
    /// Time limit of each shard's job (sbatch --time).
    pub time: Option<String>,
    /// Slurm partition (sbatch --partition).
    pub partition: Option<String>,
    /// GPUs per shard (sbatch --gpus-per-task); the shards then run on the GPU backend.
    pub gpus_per_task: Option<u32>,
    /// CPUs per shard (sbatch --cpus-per-task).
    pub cpus_per_task: Option<u32>,
    /// Other sbatch options for both jobs.
    pub sbatch_arg: Vec<String>,
    /// Backend of the shards (`None`: gpu with `gpus_per_task`, else cpu).
    pub backend: Option<BackendKind>,
    /// Seconds before its time limit at which Slurm warns a shard (SIGUSR1).
    pub warn: u32,
    /// Write the scripts without submitting them.
    pub dry_run: bool,
    /// Write into a non-empty DIR, clearing an old merge's and old shards' run files.
    pub force: bool,
}

/// A submission checked against its config, before anything is written.
pub struct Plan<'a> {
    args: &'a SubmitOptions,
    config: Config,
    worlds: u64,
    /// What the caller should know before it goes on (a --time that leaves no time to train).
    pub notes: Vec<String>,
}

/// What `submit` wrote and submitted, for the command to print.
#[derive(Clone, Debug)]
pub struct Submission {
    pub worlds: u64,
    pub shards: u32,
    /// Worlds in the largest shard.
    pub per_shard: u64,
    /// The run directory (absolute) and its slurm/ folder with the scripts.
    pub dir: PathBuf,
    pub slurm: PathBuf,
    pub array: PathBuf,
    pub merge: PathBuf,
    /// The array's and the merge's job ids; `None` under --dry-run.
    pub jobs: Option<(String, String)>,
}

impl std::fmt::Display for Submission {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        let n = self.shards;
        writeln!(
            f,
            "{} worlds in {n} shards of about {}; scripts in {}",
            self.worlds,
            self.per_shard,
            self.slurm.display()
        )?;
        let Some((array_id, merge_id)) = &self.jobs else {
            writeln!(f, "not submitted (--dry-run); to submit by hand:")?;
            writeln!(f, "    sbatch --parsable {}", self.array.display())?;
            return writeln!(f, "    sbatch --dependency=afterok:ARRAY_JOB_ID {}", self.merge.display());
        };
        writeln!(
            f,
            "submitted: shards as array job {array_id} (tasks 0-{}), merge and figures as job {merge_id} after them",
            n - 1
        )?;
        writeln!(f, "follow with: cumulearn slurm status {}", self.dir.display())?;
        writeln!(
            f,
            "         or: squeue -j {array_id},{merge_id}   (sacct -j {array_id},{merge_id} once they have ended)"
        )?;
        writeln!(
            f,
            "logs in {}/shard-K.out and merge.out; the merged run and figures land in {}",
            self.slurm.display(),
            self.dir.display()
        )
    }
}

/// Peak bytes per sampled sweep value while `slurm submit` draws the points and writes them
/// into slurm/config.toml: 219 measured (GNU time's peak over 2 x 10^6 and 8 x 10^6 values:
/// `/usr/bin/time -f %M cumulearn slurm submit --dry-run --shards 100 --config C --out D` with
/// C a Sobol sweep of 10^6 and 4 x 10^6 points over `learning.Re` and `learning.eta_a_arm`).
const DRAWN_BYTES: u64 = 224;

/// Checks a submission: its config, shard count and time limit.
pub fn plan(args: &SubmitOptions) -> Result<Plan<'_>> {
    // A sampled sweep's drawn points, written out: slurm/config.toml names every world.
    let config = Config::load(args.config.as_deref(), &args.set)?;
    // Judged from the counts before a point is drawn: the sweep's points, each in memory and
    // then as text in slurm/config.toml (DRAWN_BYTES a value, measured).
    if config.sweep.method.samples() {
        let points = config.sweep.count();
        let values = points.saturating_mul(config.sweep.axes.len() as u64);
        crate::experiment::memory::refuse_bytes_with(
            &format!(
                "slurm submit: sweep.points = {} drawn and written into slurm/config.toml",
                crate::text::with_commas(points)
            ),
            values.saturating_mul(DRAWN_BYTES),
            "fewer points fit; a sweep that large is best drawn in parts (several submissions, each its own `sweep.seed`)",
        )?;
    }
    let config = config.resolved()?;
    let worlds = Batch::count(&config);
    if config.sweep.halving().is_some() && args.shards > 1 {
        return Err(crate::error::ConfigError::Sweep("halving ranks every point of the sweep at each rung, so it runs as one batch: submit it with --shards 1, or drop [sweep.halving] to shard the full sweep".into()).into());
    }
    if args.shards as u64 > worlds {
        return Err(ConfigError::OutOfRange {
            key: "--shards".into(),
            value: args.shards.to_string(),
            why: format!("the batch has only {worlds} worlds; a shard needs at least one"),
        }
        .into());
    }
    if let Some(t) = &args.time {
        // sbatch takes more forms; this catches a typo before anything is submitted.
        if t.is_empty() || !t.chars().all(|c| c.is_ascii_digit() || c == ':' || c == '-') {
            return Err(ConfigError::OutOfRange {
                key: "--time".into(),
                value: t.clone(),
                why: "expected HH:MM:SS, MM or D-HH:MM:SS".into(),
            }
            .into());
        }
    }
    let mut notes = Vec::new();
    if let Some(limit) = args.time.as_deref().and_then(seconds) {
        // Slurm sends its warning up to a minute early.
        if args.warn as u64 + 60 >= limit {
            notes.push(format!("--time {} leaves no time to train before the --warn {} s warning (which Slurm may send up to 60 s early): every start of a shard would stop at once; raise --time or lower --warn", args.time.as_deref().unwrap_or_default(), args.warn));
        }
    }
    Ok(Plan { args, config, worlds, notes })
}

impl Plan<'_> {
    /// Writes DIR/slurm/ and, unless `--dry-run`, submits the array and the merge after it.
    pub fn submit(self) -> Result<Submission> {
        let Plan { args, config, worlds, .. } = self;
        let dir = prepare(args)?;
        let bin = std::env::current_exe()
            .and_then(|p| p.canonicalize())
            .map_err(|e| slurm_error(format!("cannot find this program's own path for the job scripts: {e}")))?;
        let backend = args.backend.map(|b| format!("{b:?}").to_lowercase()).unwrap_or_else(|| {
            if args.gpus_per_task.is_some() {
                "gpu".into()
            } else {
                "cpu".into()
            }
        });
        let scripts = script::Scripts {
            bin: &bin,
            dir: &dir,
            shards: args.shards,
            backend: &backend,
            time: args.time.as_deref(),
            partition: args.partition.as_deref(),
            gpus_per_task: args.gpus_per_task,
            cpus_per_task: args.cpus_per_task,
            sbatch_args: &args.sbatch_arg,
            warn: args.warn,
        };
        let sub = Layout::at(&dir);
        sub.write_config(&config.to_toml())?;
        let array = sub.slurm_file(ARRAY_SCRIPT);
        let merge = sub.slurm_file(MERGE_SCRIPT);
        atomic::write(&array, scripts.array().as_bytes())?;
        atomic::write(&merge, scripts.merge().as_bytes())?;
        let mut jobs = Jobs { shards: args.shards, ..Jobs::default() };
        sub.write_jobs(&jobs)?;
        let n = args.shards;
        let mut done = Submission {
            worlds,
            shards: n,
            per_shard: Shard { index: 0, count: n }.len(worlds),
            dir: dir.clone(),
            slurm: sub.slurm(),
            array,
            merge,
            jobs: None,
        };
        if args.dry_run {
            return Ok(done);
        }
        let array_id = job_id(&run(
            "sbatch",
            &["--parsable".into(), format!("--array=0-{}", n - 1), done.array.display().to_string()],
        )?)?;
        jobs.array = Some(array_id.clone());
        sub.write_jobs(&jobs)?;
        let merge_id = job_id(&run(
            "sbatch",
            &["--parsable".into(), format!("--dependency=afterok:{array_id}"), done.merge.display().to_string()],
        )?)?;
        jobs.merge = Some(merge_id.clone());
        sub.write_jobs(&jobs)?;
        done.jobs = Some((array_id, merge_id));
        Ok(done)
    }
}

/// Makes DIR and DIR/slurm/, or under --force clears an old submission's run files from DIR
/// and its shards; returns DIR as an absolute path the #SBATCH lines can carry.
fn prepare(args: &SubmitOptions) -> Result<PathBuf> {
    let dir = &args.out;
    let shards_dir = Layout::at(dir).shards();
    if !args.force {
        // Refused if it holds files; the lock goes with this check (jobs take it later).
        drop(RunDir::create(dir, false)?);
    }
    let slurm = Layout::at(dir).slurm();
    std::fs::create_dir_all(&slurm).map_err(|source| Error::Write { path: slurm.clone(), source })?;
    let dir = dir.canonicalize().map_err(|source| Error::Read { path: dir.clone(), source })?;
    let shown = dir.display().to_string();
    if shown.chars().any(|c| c.is_whitespace() || "'\"\\$`".contains(c)) {
        return Err(slurm_error(format!(
            "{shown}: #SBATCH lines cannot carry whitespace or quotes in a path; choose another --out"
        )));
    }
    if args.force {
        // An old merge's files and figures are not this submission's.
        RunDir::open(&dir)?.clear()?;
    }
    if args.force && shards_dir.is_dir() {
        // An old shard's checkpoint must not be resumed as this submission's.
        for e in
            std::fs::read_dir(&shards_dir).map_err(|source| Error::Read { path: shards_dir.clone(), source })?.flatten()
        {
            if e.path().is_dir() {
                RunDir::open(&e.path())?.clear()?;
            }
        }
    }
    Ok(dir)
}

/// A time limit in seconds, from sbatch's forms MM, MM:SS, HH:MM:SS, D-HH, D-HH:MM and
/// D-HH:MM:SS; `None` for one it does not read.
fn seconds(time: &str) -> Option<u64> {
    let (days, rest) = match time.split_once('-') {
        Some((d, r)) => (d.parse::<u64>().ok()?, r),
        None => (0, time),
    };
    let parts: Vec<u64> = rest.split(':').map(|p| p.parse().ok()).collect::<Option<_>>()?;
    let (h, m, s) = match (time.contains('-'), parts.as_slice()) {
        (false, [m]) => (0, *m, 0),
        (false, [m, s]) => (0, *m, *s),
        (_, [h, m, s]) => (*h, *m, *s),
        (true, [h]) => (*h, 0, 0),
        (true, [h, m]) => (*h, *m, 0),
        _ => return None,
    };
    Some(((days * 24 + h) * 60 + m) * 60 + s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_limits_in_sbatchs_forms() {
        assert_eq!(seconds("30"), Some(1800));
        assert_eq!(seconds("05:30"), Some(330));
        assert_eq!(seconds("04:00:00"), Some(4 * 3600));
        assert_eq!(seconds("1-02"), Some(26 * 3600));
        assert_eq!(seconds("1-00:30"), Some(24 * 3600 + 1800));
        assert_eq!(seconds("2-00:00:10"), Some(48 * 3600 + 10));
        assert_eq!(seconds("soon"), None);
    }

    #[test]
    fn job_ids_as_sbatch_prints_them() {
        assert_eq!(job_id("1234\n").unwrap(), "1234");
        assert_eq!(job_id("77;cluster-a\n").unwrap(), "77");
        assert!(job_id("Submitted batch job 5").is_err());
    }
}
