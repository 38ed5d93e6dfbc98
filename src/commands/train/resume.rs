//! `cumulearn resume`: a run continued from its checkpoint.bin, as if it had never stopped.

use super::{run, running, subset, Outcome, TrainOptions};
use crate::backend;
use crate::error::{ConfigError, Result, RunDirError};
use crate::experiment::batch::Batch;
use crate::experiment::config::Config;
use crate::experiment::shard::Shard;
use crate::run_dir::dir::{self, CHECKPOINT, CURVES, SUMMARY};
use crate::run_dir::provenance;
use crate::run_dir::snapshots::Snapshots;
use crate::run_dir::{Checkpoint, CurvesWriter, RunDir};

/// Continues the run in `opts.out` from its checkpoint.bin, with `trials` (run.trials) changed
/// if given: curves.csv is cut back to the checkpoint and the run goes on as if never stopped.
pub fn resume(trials: Option<u32>, opts: &TrainOptions) -> Result<Outcome> {
    let dir = &opts.out;
    let path = dir.join(CHECKPOINT);
    // Lock only a run directory (one with a checkpoint), then read the checkpoint under it.
    if !path.exists() && RunDir::read(dir).curves().exists() {
        return Err(RunDirError::Checkpoint { path, message: "missing: the run has written no checkpoint yet (the first comes --checkpoint-every seconds after its start)".into() }.into());
    }
    let shard = Shard::load(dir)?.unwrap_or(Shard::WHOLE);
    // The memory check reads the run's config.toml: the checkpoint itself is as large as the batch.
    // Without one, from the checkpoint's size: read whole, parsed, then copied to the backend.
    if let Ok(Some(config)) = Config::of_run(&RunDir::read(dir)) {
        crate::experiment::memory::check(&config, shard, true)?;
    } else if let Ok(m) = std::fs::metadata(&path) {
        let what = format!("resume: reading {} ({} bytes)", path.display(), crate::text::with_commas(m.len()));
        crate::experiment::memory::refuse_bytes(&what, m.len().saturating_mul(3))?;
    }
    let locked = if path.exists() { Some(RunDir::open(dir)?) } else { None };
    let mut ckpt = Checkpoint::load(dir)?;
    let origin = format!("the config in {}", path.display());
    let sets: Vec<(String, toml::Value)> =
        trials.map(|t| ("run.trials".to_string(), toml::Value::Integer(t as i64))).into_iter().collect();
    let config = Config::layered(Some((&ckpt.config, &origin)), &sets)?;
    let done = ckpt.trials();
    let was = Config::layered(Some((&ckpt.config, &origin)), &[])?.run.trials;
    if config.run.trials < done {
        return Err(ConfigError::OutOfRange {
            key: "run.trials".into(),
            value: config.run.trials.to_string(),
            why: format!("the run in {} already has {done} training trials", dir.display()),
        }
        .into());
    }
    // (Complete but without a summary: killed between the last checkpoint and the summary.)
    if config.run.trials == done && dir.join(SUMMARY).exists() {
        return Err(RunDirError::Checkpoint {
            path,
            message: format!("the run is complete at {done} trials; pass --trials with more to train further"),
        }
        .into());
    }
    if let Some(u) = opts.until.filter(|&u| u <= done) {
        return Err(ConfigError::OutOfRange {
            key: "--until".into(),
            value: u.to_string(),
            why: format!("the run already has {done} training trials; nothing to do"),
        }
        .into());
    }
    if done == was && done % config.run.test_every != 0 {
        eprintln!("note: the run ended off the test_every grid ({done} trials, test_every {}); its blocks from here on differ from a fresh run of {} trials", config.run.test_every, config.run.trials);
    }
    let batch = Batch::shard(&config, shard)?;
    let last = ckpt.backend_ids.last().cloned().expect("a checkpoint names the backend that ran it");
    let kind = opts.backend.unwrap_or(last.kind());
    let kernel = opts.gpu_kernel.or(last.kernel());
    // Under successive halving only the worlds still training run on.
    let running = running(&ckpt);
    let mut backend = backend::create_with(kind, kernel, batch.grids, subset(&batch.params(), &running))?;
    let per = batch.grids.weights_per_world();
    let weights: Vec<f32> =
        running.iter().flat_map(|&i| ckpt.weights[i * per..(i + 1) * per].iter().copied()).collect();
    backend.load(&subset(&ckpt.states, &running), &weights)?;
    let now = backend.id();
    if !now.same_bits(&last) {
        let (name, was) = (backend.name(), ckpt.backend.rsplit(", then ").next().unwrap_or_default().to_string());
        eprintln!("note: resuming on {name}, the run so far ran on {was}; the two agree within the tolerances of docs/gpu.md, not bit for bit (--backend picks one)");
        ckpt.backend = format!("{}, then {name}", ckpt.backend);
        ckpt.backend_ids.push(now);
    }
    let curves = CurvesWriter::append(&dir.join(CURVES), ckpt.curves_bytes)?;
    // The files change only once the checkpoint, the backend and curves.csv have been accepted.
    dir::remove_file(&dir.join(SUMMARY))?;
    // (A checkpoint was read, so the directory was there to lock.)
    let run_dir = match locked {
        Some(run) => run,
        None => RunDir::open(dir)?,
    };
    opts.record_command(&run_dir, true)?;
    run_dir.write_config(&config.to_toml())?;
    let session = provenance::session("resume", done, None, Some(&config.to_toml()), backend.name());
    provenance::record(&run_dir, session, Vec::new())?;
    ckpt.config = config.to_toml();
    ckpt.save(&run_dir)?;
    // Snapshots taken after the checkpoint are taken again.
    let mut snapshots = Snapshots::load_if_any(dir)?;
    if let Some(s) = &mut snapshots {
        s.truncate(ckpt.trials());
        s.save(&run_dir)?;
    }
    run(&batch, &run_dir, backend, curves, ckpt, snapshots, opts)
}
