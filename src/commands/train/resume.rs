//! `cumulearn resume`: a run continued from its checkpoint.bin, as if it had never stopped.

use super::{run, running, subset, Outcome, TrainOptions};
use crate::backend;
use crate::error::{ConfigError, Result, RunDirError};
use crate::experiment::batch::Batch;
use crate::experiment::config::Config;
use crate::experiment::shard::Shard;
use crate::run_dir::provenance;
use crate::run_dir::RunDir;

/// Continues the run in `opts.out` from its checkpoint.bin, with `trials` (run.trials) changed
/// if given: curves.csv is cut back to the checkpoint and the run goes on as if never stopped.
pub fn resume(trials: Option<u32>, opts: &TrainOptions) -> Result<Outcome> {
    let dir = &opts.out;
    // Only a run directory is locked (the lock is a file: none is left in another folder).
    if !RunDir::is_run(dir) {
        return Err(RunDirError::Checkpoint {
            path: dir.clone(),
            message: format!("not a run directory: it has none of {}", RunDir::run_files()),
        }
        .into());
    }
    // The lock first: every file below is read, then written, as one writer's.
    let run_dir = RunDir::open(dir)?;
    let path = run_dir.checkpoint_path();
    if !run_dir.has_checkpoint() {
        return Err(RunDirError::Checkpoint { path, message: "missing: the run has written no checkpoint yet (the first comes --checkpoint-every seconds after its start)".into() }.into());
    }
    let shard = run_dir.shard()?.unwrap_or(Shard::WHOLE);
    // The memory check reads the run's config.toml: the checkpoint itself is as large as the batch.
    // Without one, from the checkpoint's size: read whole, parsed, then copied to the backend.
    if let Ok(Some(config)) = Config::of_run(&run_dir) {
        crate::experiment::memory::check(&config, shard, true)?;
    } else if let Some(bytes) = run_dir.checkpoint_bytes() {
        let what = format!("resume: reading {} ({} bytes)", path.display(), crate::text::with_commas(bytes));
        crate::experiment::memory::refuse_bytes(&what, bytes.saturating_mul(3))?;
    }
    let mut ckpt = run_dir.checkpoint()?;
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
    if config.run.trials == done && run_dir.has_summary() {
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
        let name = backend.name();
        eprintln!("note: resuming on {name}, the run so far ran on {last}; the two agree within the tolerances of docs/gpu.md, not bit for bit (--backend picks one)");
        ckpt.backend = format!("{}, then {name}", ckpt.backend);
        ckpt.backend_ids.push(now);
    }
    let curves = run_dir.append_curves(ckpt.curves_bytes)?;
    // The files change only once the checkpoint, the backend and curves.csv have been accepted.
    run_dir.remove_summary()?;
    opts.record_command(&run_dir, true)?;
    run_dir.write_config(&config.to_toml())?;
    let session = provenance::session("resume", done, None, Some(&config.to_toml()), backend.name());
    provenance::record(&run_dir, session, Vec::new())?;
    ckpt.config = config.to_toml();
    run_dir.write_checkpoint(&ckpt)?;
    // Snapshots taken after the checkpoint are taken again.
    let mut snapshots = run_dir.snapshots_if_any()?;
    if let Some(s) = &mut snapshots {
        s.truncate(ckpt.trials());
        run_dir.write_snapshots(s)?;
    }
    run(&batch, &run_dir, backend, curves, ckpt, snapshots, opts)
}
