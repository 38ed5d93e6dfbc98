//! `cumulearn slurm status`: each shard's test blocks (from its curves, counted as they pass),
//! its files and its job's state, then the merge's.

use super::run;
use crate::error::Result;
use crate::experiment::batch::Batch;
use crate::experiment::config::Config;
use crate::experiment::shard::Shard;
use crate::run_dir::reader::RunSize;
use crate::run_dir::submission::Layout;
use crate::run_dir::RunDir;
use crate::Error;
use std::fmt::Write as _;
use std::path::Path;

/// Slurm's state of each job and array task in `ids`, from squeue (jobs still known to the
/// controller), then sacct (ended ones, where accounting is on); `id` or `id_task` → state.
fn states(ids: &[&str]) -> Vec<(String, String)> {
    let list = ids.join(",");
    let mut out = Vec::new();
    let squeue = run(
        "squeue",
        &[
            "-h".into(),
            "-r".into(),
            "-t".into(),
            "all".into(),
            "-j".into(),
            list.clone(),
            "-o".into(),
            "%i|%T|%r".into(),
        ],
    );
    for line in squeue.unwrap_or_default().lines() {
        let f: Vec<&str> = line.split('|').collect();
        if f.len() == 3 {
            let reason = if f[2] == "None" || f[2].is_empty() { String::new() } else { format!(" ({})", f[2]) };
            out.push((f[0].trim().to_string(), format!("{}{reason}", f[1])));
        }
    }
    let sacct =
        run("sacct", &["-n".into(), "-P".into(), "-X".into(), "-j".into(), list, "-o".into(), "JobID,State".into()]);
    for line in sacct.unwrap_or_default().lines() {
        if let Some((id, state)) = line.split_once('|') {
            if !out.iter().any(|(i, _)| i == id) {
                out.push((id.to_string(), state.to_string()));
            }
        }
    }
    out
}

/// Each world's test blocks in `run`'s curves, refused past the rows a shard of `size` can
/// have written.
fn blocks_per_world(run: &RunDir, size: RunSize) -> Result<std::collections::HashMap<usize, u64>> {
    let reader = run.curves_reader(Some(size))?;
    let mut counts = std::collections::HashMap::new();
    reader.for_each(|row| {
        *counts.entry(row.world).or_insert(0) += 1;
        Ok(())
    })?;
    Ok(counts)
}

/// One line per shard (test blocks done of the run's, from its curves.csv; which files it
/// has; its job's state) and one for the merge.
pub fn status(dir: &Path) -> Result<String> {
    let jobs = Layout::at(dir).jobs()?;
    let path = Layout::at(dir).config_path();
    let text = std::fs::read_to_string(&path).map_err(|source| Error::Read { path: path.clone(), source })?;
    let config = Config::layered(Some((&text, &path.display().to_string())), &[])?;
    let worlds = Batch::count(&config);
    let blocks = config.run.trials.div_ceil(config.run.test_every) as u64;
    let ids: Vec<&str> = jobs.array.iter().chain(&jobs.merge).map(|s| s.as_str()).collect();
    let states = if ids.is_empty() { Vec::new() } else { states(&ids) };
    let state_of = |id: &str| states.iter().find(|(i, _)| i == id).map(|(_, s)| s.clone());
    let mut out = String::new();
    writeln!(out, "{:<8} {:>13} {:<14} {:<14} state", "shard", "blocks", "files", "job").unwrap();
    let mut finished = 0;
    for k in 0..jobs.shards {
        let shard = Shard { index: k, count: jobs.shards };
        let sdir = RunDir::read(&Layout::at(dir).shard(k));
        // Blocks every world of the shard has finished (curves.csv may be mid-block).
        // Counted as the rows pass (a count per world held, not the curves), bounded by the
        // rows the shard can have written.
        let size = RunSize { worlds: shard.len(worlds), trials: config.run.trials, file: "config.toml" };
        let counts = blocks_per_world(&sdir, size).ok();
        let done = counts
            .filter(|c| c.len() as u64 == shard.len(worlds))
            .map_or(0, |c| c.values().copied().min().unwrap_or(0));
        let files = if sdir.has_summary() {
            finished += 1;
            "finished"
        } else if sdir.has_checkpoint() {
            "checkpointed"
        } else if sdir.has_curves() {
            "started"
        } else {
            "not started"
        };
        let job = jobs.array.as_ref().map(|a| format!("{a}_{k}")).unwrap_or_else(|| "-".into());
        // A pending array shows as one line for its waiting tasks, `ID_[1-2]`.
        let state = state_of(&job)
            .or_else(|| {
                jobs.array
                    .as_ref()
                    .and_then(|a| states.iter().find(|(i, _)| i.starts_with(&format!("{a}_["))).map(|(_, s)| s.clone()))
            })
            .unwrap_or_else(|| "-".into());
        writeln!(out, "{:<8} {:>13} {files:<14} {job:<14} {state}", shard.to_string(), format!("{done}/{blocks}"))
            .unwrap();
    }
    let merged = if RunDir::read(dir).has_summary() { "merged" } else { "not merged" };
    let merge_job = jobs.merge.clone().unwrap_or_else(|| "-".into());
    let merge_state = jobs.merge.as_deref().and_then(state_of).unwrap_or_else(|| "-".into());
    writeln!(
        out,
        "{:<8} {:>13} {merged:<14} {merge_job:<14} {merge_state}",
        "merge",
        format!("{finished}/{} shards", jobs.shards)
    )
    .unwrap();
    Ok(out)
}
