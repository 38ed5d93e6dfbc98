//! The protocol of paper §3 over a batch: training trials, a test block every
//! `test_every`, rows to curves.csv as blocks end, a summary at the end.

use crate::backend::{self, BackendKind};
use crate::batch::Batch;
use crate::config::{Condition, Config};
use crate::error::Result;
use crate::layout::BlockSpec;
use crate::metrics::{final_value, interval, trials_to, BlockRow, Interval};
use crate::model::geometry::reachable_fraction;
use crate::output::{self, CurvesWriter};
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Instant;

pub struct TrainOptions {
    pub out: PathBuf,
    pub force: bool,
    pub backend: BackendKind,
    /// Draw a progress bar on stderr.
    pub progress: bool,
}

#[derive(Clone, Debug, Serialize, serde::Deserialize)]
pub struct WorldSummary {
    pub world: usize,
    pub condition: Condition,
    pub seed: u32,
    pub axes: BTreeMap<String, f64>,
    /// Mean performance (%) over the last 10 test blocks.
    pub final_perf: f64,
    /// Training trials until the 10-block running mean of performance first reaches 50%.
    pub trials_to_50: Option<u32>,
}

#[derive(Clone, Debug, Serialize, serde::Deserialize)]
pub struct GroupSummary {
    pub condition: Condition,
    pub axes: BTreeMap<String, f64>,
    /// Final performance (%): mean over seeds and its 95% interval.
    pub final_perf: Interval,
    /// Seeds whose running mean reached 50%.
    pub seeds_reaching_50: usize,
    pub seeds: usize,
}

#[derive(Clone, Debug, Serialize, serde::Deserialize)]
pub struct Summary {
    pub backend: String,
    pub trials: u32,
    pub worlds: usize,
    pub wall_seconds: f64,
    /// Fraction of the table the hand can reach (caps performance).
    pub reachable_fraction: f64,
    pub conditions: Vec<GroupSummary>,
    pub per_world: Vec<WorldSummary>,
}

/// Runs the config's batch and writes its run directory.
pub fn train(config: &Config, opts: &TrainOptions) -> Result<Summary> {
    let batch = Batch::from_config(config)?;
    output::prepare_dir(&opts.out, opts.force)?;
    output::write_file(&opts.out.join("config.toml"), config.to_toml().as_bytes())?;
    let mut backend = backend::create(opts.backend, batch.grids, batch.params())?;
    let mut curves = CurvesWriter::create(&opts.out.join("curves.csv"), &batch.axes)?;
    let run = &batch.run;
    let bar = if opts.progress { ProgressBar::new(run.trials as u64) } else { ProgressBar::hidden() };
    bar.set_style(ProgressStyle::with_template("{elapsed_precise} [{bar:40}] {pos}/{len} trials ({per_sec}, {eta} left) {msg}").unwrap().progress_chars("=> "));
    let start = Instant::now();
    let mut perf: Vec<Vec<f64>> = vec![Vec::new(); batch.worlds.len()];
    let mut block_trials = Vec::new();
    let mut done = 0;
    while done < run.trials {
        done = (done + run.test_every).min(run.trials);
        let metrics = backend.run_block(BlockSpec { train_target: done, test_trials: run.test_trials })?;
        let rows: Vec<BlockRow> = metrics.iter().map(BlockRow::from_metrics).collect();
        curves.write_block(&batch, done, &rows)?;
        for (series, r) in perf.iter_mut().zip(&rows) {
            series.push(r.perf);
        }
        block_trials.push(done);
        let mean = rows.iter().map(|r| r.perf).sum::<f64>() / rows.len() as f64;
        bar.set_message(format!("mean perf {mean:.1}%"));
        bar.set_position(done as u64);
    }
    bar.finish_and_clear();
    let summary = summarize(&batch, &perf, &block_trials, backend.name(), start.elapsed().as_secs_f64());
    let json = serde_json::to_string_pretty(&summary).expect("summary serializes");
    output::write_file(&opts.out.join("summary.json"), json.as_bytes())?;
    Ok(summary)
}

fn summarize(batch: &Batch, perf: &[Vec<f64>], trials: &[u32], backend: String, wall: f64) -> Summary {
    let per_world: Vec<WorldSummary> = batch
        .worlds
        .iter()
        .enumerate()
        .map(|(i, w)| WorldSummary {
            world: i,
            condition: w.condition,
            seed: w.seed,
            axes: batch.axes.iter().cloned().zip(batch.axis_values(i)).collect(),
            final_perf: final_value(&perf[i]),
            trials_to_50: trials_to(&perf[i], trials, 50.0),
        })
        .collect();
    let mut groups: Vec<GroupSummary> = Vec::new();
    let key = |w: &WorldSummary| (w.condition, w.axes.values().map(|v| v.to_bits()).collect::<Vec<_>>());
    let mut seen: Vec<(Condition, Vec<u64>)> = Vec::new();
    for w in &per_world {
        let k = key(w);
        if seen.contains(&k) {
            continue;
        }
        let members: Vec<&WorldSummary> = per_world.iter().filter(|v| key(v) == k).collect();
        let finals: Vec<f64> = members.iter().map(|v| v.final_perf).collect();
        groups.push(GroupSummary {
            condition: w.condition,
            axes: w.axes.clone(),
            final_perf: interval(&finals),
            seeds_reaching_50: members.iter().filter(|v| v.trials_to_50.is_some()).count(),
            seeds: members.len(),
        });
        seen.push(k);
    }
    Summary {
        backend,
        trials: batch.run.trials,
        worlds: batch.worlds.len(),
        wall_seconds: wall,
        reachable_fraction: reachable_fraction(&batch.worlds[0].params.world),
        conditions: groups,
        per_world,
    }
}
