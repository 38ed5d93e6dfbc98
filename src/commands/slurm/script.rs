//! The two job scripts of `cumulearn slurm submit`, written to DIR/slurm/ as plain bash that a
//! user can read, edit and resubmit by hand (docs/cluster.md): `array.sbatch` runs one shard
//! per array task and requeues itself when stopped by its time limit; `merge.sbatch` joins the
//! shards into DIR and draws the figures.

use crate::commands::signals::EXIT_STOPPED;
use crate::run_dir::submission::{
    ARRAY_SCRIPT, MERGE_SCRIPT, SCRIPT_CHECKPOINT as CHECKPOINT, SCRIPT_CONFIG as CONFIG, SCRIPT_SUMMARY as SUMMARY,
    SHARDS, SLURM,
};
use std::path::Path;

/// What the scripts are made from.
pub struct Scripts<'a> {
    /// The cumulearn binary, by absolute path (a job does not inherit the submitter's PATH
    /// reliably).
    pub bin: &'a Path,
    /// The absolute run directory.
    pub dir: &'a Path,
    pub shards: u32,
    pub backend: &'a str,
    pub time: Option<&'a str>,
    pub partition: Option<&'a str>,
    pub gpus_per_task: Option<u32>,
    pub cpus_per_task: Option<u32>,
    pub sbatch_args: &'a [String],
    /// Seconds of warning (SIGUSR1) before the time limit.
    pub warn: u32,
}

/// A word for bash, single-quoted where it needs to be.
pub fn quote(s: &str) -> String {
    if !s.is_empty() && s.chars().all(|c| c.is_ascii_alphanumeric() || "-_./=,:+@%".contains(c)) {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', "'\\''"))
    }
}

impl Scripts<'_> {
    fn common(&self, lines: &mut Vec<String>) {
        if let Some(p) = self.partition {
            lines.push(format!("#SBATCH --partition={p}"));
        }
        for a in self.sbatch_args {
            lines.push(format!("#SBATCH {a}"));
        }
    }

    fn paths(&self) -> String {
        format!("bin={}\ndir={}\n", quote(&self.bin.display().to_string()), quote(&self.dir.display().to_string()))
    }

    pub fn array(&self) -> String {
        let n = self.shards;
        let dir = self.dir.display();
        let mut l = vec![
            "#!/bin/bash".to_string(),
            "# One shard of the batch per array task: `--shard slurm/N` takes the shard from".into(),
            "# $SLURM_ARRAY_TASK_ID (world i runs in shard i mod N). Written by `cumulearn slurm submit`;".into(),
            format!("# resubmit by hand with `sbatch {dir}/{SLURM}/{ARRAY_SCRIPT}` (finished shards exit at once)."),
            "#SBATCH --job-name=cumulearn-shards".into(),
            format!("#SBATCH --array=0-{}", n - 1),
            format!("#SBATCH --output={dir}/{SLURM}/shard-%a.out"),
            "#SBATCH --open-mode=append".into(),
            "# Stopped by its time limit or preempted, a shard checkpoints and is requeued.".into(),
            "#SBATCH --requeue".into(),
            format!("#SBATCH --signal=B:USR1@{}", self.warn),
        ];
        if let Some(t) = self.time {
            l.push(format!("#SBATCH --time={t}"));
        }
        if let Some(c) = self.cpus_per_task {
            l.push(format!("#SBATCH --cpus-per-task={c}"));
        }
        if let Some(g) = self.gpus_per_task {
            l.push(format!("#SBATCH --gpus-per-task={g}"));
        }
        self.common(&mut l);
        // The grace: the warning less a margin for the checkpoint to reach the disk.
        let grace = self.warn.saturating_sub(self.warn / 4).max(1);
        let backend = self.backend;
        format!(
            r#"{head}
set -u
{paths}k=$SLURM_ARRAY_TASK_ID
shard="$dir/{SHARDS}/$k"
echo "$(date -u +%FT%TZ) shard $k/{n} on $(hostname), job ${{SLURM_ARRAY_JOB_ID}}_$k, start $((${{SLURM_RESTART_COUNT:-0}} + 1))"
if [ -e "$shard/{SUMMARY}" ]; then
    echo "shard $k/{n} has finished before"
    exit 0
elif [ -e "$shard/{CHECKPOINT}" ]; then
    "$bin" resume "$shard" --grace {grace} &
else
    mkdir -p "$shard"
    "$bin" train --config "$dir/{SLURM}/{CONFIG}" --shard slurm/{n} --out "$shard" --force --backend {backend} --grace {grace} &
fi
pid=$!
# Slurm signals this shell (USR1 ahead of the time limit, TERM at it or on preemption):
# pass it on. cumulearn finishes its block, checkpoints and exits with {stopped}.
trap 'kill -USR1 "$pid" 2>/dev/null' USR1
trap 'kill -TERM "$pid" 2>/dev/null' TERM
status=0
wait "$pid" || status=$?
# A trapped signal ends `wait` early: wait for cumulearn itself.
while kill -0 "$pid" 2>/dev/null; do
    status=0
    wait "$pid" || status=$?
done
if [ "$status" -eq {stopped} ]; then
    echo "$(date -u +%FT%TZ) shard $k/{n} stopped with a checkpoint; requeueing it to resume"
    scontrol requeue "${{SLURM_ARRAY_JOB_ID}}_$k"
fi
exit "$status"
"#,
            head = l.join("\n"),
            paths = self.paths(),
            stopped = EXIT_STOPPED,
        )
    }

    pub fn merge(&self) -> String {
        let dir = self.dir.display();
        let mut l = vec![
            "#!/bin/bash".to_string(),
            "# Once every shard has finished: the merged run (curves.csv, summary.json, config.toml)".into(),
            "# and its figures in DIR, as if the batch had run at once. Written by `cumulearn slurm".into(),
            format!("# submit`; by hand: `sbatch --dependency=afterok:ARRAY_JOB_ID {dir}/{SLURM}/{MERGE_SCRIPT}`."),
            "#SBATCH --job-name=cumulearn-merge".into(),
            format!("#SBATCH --output={dir}/{SLURM}/merge.out"),
            "#SBATCH --open-mode=append".into(),
        ];
        self.common(&mut l);
        format!(
            r#"{head}
set -eu
{paths}"$bin" merge "$dir/{SHARDS}" --out "$dir" --force
"$bin" plot "$dir"
"#,
            head = l.join("\n"),
            paths = self.paths(),
        )
    }
}
