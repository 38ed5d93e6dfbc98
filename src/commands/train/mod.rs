//! The protocol of paper §3 over a batch: training trials, a test block every
//! `test_every`, rows to curves.csv as blocks end, a checkpoint every minute (`resume`
//! continues from it bit for bit), a summary at the end. What a run says on stderr as it goes
//! is `progress`.

mod progress;
mod resume;

use progress::Progress;
pub use resume::resume;

use crate::backend::gpu::GpuKernel;
use crate::backend::{self, Backend, BackendKind};
use crate::commands::signals;
use crate::error::Result;
use crate::experiment::batch::Batch;
use crate::experiment::resolved::Resolved;
use crate::experiment::shard::Shard;
use crate::records::{BlockSpec, Field, WorldState};
use crate::run_dir::measures::Group;
use crate::run_dir::metrics::{BlockRow, FINAL_BLOCKS};
use crate::run_dir::provenance;
use crate::run_dir::snapshots::Snapshots;
use crate::run_dir::summary::Summary;
use crate::run_dir::RunDir;
use crate::run_dir::{Checkpoint, CurvesFormat, CurvesWriter};
use std::collections::VecDeque;
use std::path::PathBuf;
use std::time::Instant;

pub struct TrainOptions {
    pub out: PathBuf,
    pub force: bool,
    /// `None`: auto for a new run; for a resume, the kind that ran it so far.
    pub backend: Option<BackendKind>,
    /// The GPU kernel; `None`: the adapter's default for a new run, for a resume the kernel
    /// that ran it so far (named in its backend).
    pub gpu_kernel: Option<GpuKernel>,
    /// Report progress on stderr: a bar on a terminal, else a line a minute.
    pub progress: bool,
    /// Stop once this many training trials are done (at the end of that block), leaving a
    /// checkpoint for `resume`.
    pub until: Option<u32>,
    /// Seconds between checkpoints, taken at block ends (and always at the end and at
    /// `until`); never more often than ten times the last checkpoint's cost, except at 0
    /// (every block).
    pub checkpoint_every: f64,
    /// The command line, recorded in the run's COMMAND file (a resume adds its own line).
    pub command: Option<String>,
    /// Keep earlier blocks of some worlds in snapshots.bin (a resume keeps what its run did).
    pub snapshots: Option<SnapshotPlan>,
    /// Which part of the config's batch to run (crate::experiment::shard); a resume reads its own.
    pub shard: Shard,
    /// What curves.csv becomes when the run finishes; `None`: Parquet from
    /// `run_dir::curves::PARQUET_AT` on, else it stays (`run_dir::curves::finish`).
    pub curves: Option<CurvesFormat>,
    /// The config file as given, recorded in provenance.json (`run_dir::provenance`).
    pub given: Option<crate::run_dir::provenance::Given>,
}

/// Which blocks and worlds a run keeps in snapshots.bin.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SnapshotPlan {
    /// A snapshot at the first test block at or past every multiple of this many trials...
    pub every: u32,
    /// ...up to this many (`u32::MAX`: to the end).
    pub until: u32,
    /// The first this many seeds of every condition and sweep point.
    pub seeds: u32,
}

impl TrainOptions {
    pub fn new(out: PathBuf, backend: Option<BackendKind>) -> Self {
        TrainOptions {
            out,
            force: false,
            backend,
            gpu_kernel: None,
            progress: false,
            until: None,
            checkpoint_every: 60.0,
            command: None,
            snapshots: None,
            shard: Shard::WHOLE,
            curves: None,
            given: None,
        }
    }

    fn record_command(&self, run: &RunDir, append: bool) -> Result<()> {
        match &self.command {
            Some(line) => run.record_command(line, append),
            None => Ok(()),
        }
    }
}

/// How a run ended.
#[derive(Debug)]
pub enum Outcome {
    /// All `run.trials`: summary.json written.
    Finished(Summary),
    /// Stopped at `until` with this many trials; `resume` continues.
    Stopped { trials: u32 },
    /// Stopped by `signal` (crate::commands::signals) with a checkpoint at this many trials (0: none,
    /// the run stopped before its first block); `resume` continues.
    Interrupted { trials: u32, signal: i32 },
}

/// Runs the config's batch from the start into a new run directory (`Resolved::new`: the
/// config checked for `opts.shard`, a sampled sweep's points drawn, which the run records).
pub fn train(config: &Resolved, opts: &TrainOptions) -> Result<Outcome> {
    if let (Some(format), Some(until)) = (opts.curves, opts.until.filter(|&u| u < config.run.trials)) {
        eprintln!(
            "note: --curves {} applies when the run finishes, and this session stops at {until} trials: give it to the `resume` that finishes the run (a finished run's curves past 1 GiB become Parquet without it)",
            format!("{format:?}").to_lowercase()
        );
    }
    if config.sweep.halving().is_some() && opts.snapshots.is_some() {
        return Err(crate::error::OptionsError::Conflict {
            flag: "--snapshot-every",
            why: "snapshots keep every world's early stages, and a halving sweep ([sweep.halving]) stops worlds: run one without the other".into(),
        }
        .into());
    }
    let batch = Batch::shard(config, opts.shard)?;
    let run_dir = RunDir::create(&opts.out, opts.force)?;
    // The backend first: a run that cannot start leaves an earlier run's files alone.
    let mut backend =
        backend::create_with(opts.backend.unwrap_or(BackendKind::Auto), opts.gpu_kernel, batch.grids, batch.params())?;
    // Pretrained distractor predictors (`learning.distractor_predictor`), for every backend.
    backend::pretrain::start(backend.as_mut(), batch.grids, &batch.params())?;
    // Under --force, nothing of an earlier run may be taken for this one's: its checkpoint,
    // summary and figures go (other files in the directory stay).
    run_dir.clear()?;
    opts.record_command(&run_dir, false)?;
    run_dir.write_config(&config.to_toml())?;
    let session = provenance::session("train", 0, opts.given.clone(), Some(&config.to_toml()), backend.name());
    provenance::record(&run_dir, session, Vec::new())?;
    if !opts.shard.is_whole() {
        run_dir.write_shard(&opts.shard)?;
    }
    // Decided by the config, not the shard, so that every shard of a batch has its columns.
    let own = config.run.conditions.iter().any(|c| !c.is_preset());
    let curves = run_dir.create_curves(&batch.axes, Group::written(own))?;
    let start = Checkpoint {
        config: config.to_toml(),
        backend: backend.name(),
        backend_ids: vec![backend.id()],
        curves_bytes: 0,
        wall_seconds: 0.0,
        block_trials: Vec::new(),
        perf: vec![Vec::new(); batch.worlds.len()],
        diverged: vec![None; batch.worlds.len()],
        stopped: vec![None; batch.worlds.len()],
        states: Vec::new(),
        weights: Vec::new(),
    };
    let snapshots = opts
        .snapshots
        .map(|s| Snapshots::new(batch.first_seeds(s.seeds), batch.grids.weights_per_world() as u32, s.every, s.until));
    run(&batch, &run_dir, backend, curves, start, snapshots, opts)
}

/// The protocol from the blocks already in `at` to `run.trials` (or `opts.until`): a block
/// on every world still training, its rows and divergence, a rung of successive halving,
/// snapshots, a checkpoint when due, and the backend rebuilt over the worlds a rung kept.
fn run(
    batch: &Batch,
    run_dir: &RunDir,
    mut backend: Box<dyn Backend>,
    curves: CurvesWriter,
    at: Checkpoint,
    snapshots: Option<Snapshots>,
    opts: &TrainOptions,
) -> Result<Outcome> {
    let run = &batch.run;
    let stop = opts.until.map_or(run.trials, |u| u.min(run.trials));
    let mut progress = Progress::new(opts.progress, at.trials(), run.trials);
    let mut session = Session::new(batch, run_dir, curves, at, snapshots, opts);
    let mut done = session.at.trials();
    let mut interrupted = signals::requested();
    while done < stop && interrupted.is_none() {
        let before = done;
        done = (done + run.test_every).min(run.trials);
        let (rows, states) = session.block(backend.as_mut(), done)?;
        interrupted = signals::requested();
        session.flag_divergence(&states, done);
        let rung = batch.halving.as_ref().filter(|h| h.rungs.contains(&done) && done < run.trials);
        let decided = rung.map(|h| crate::experiment::halving::rung(h, batch, &session.at)).unwrap_or_default();
        for &i in &decided.stopping {
            session.at.stopped[i] = Some(done);
        }
        session.snapshot(backend.as_mut(), before, done, &states)?;
        let mean = rows.iter().map(|r| r.perf).sum::<f64>() / rows.len() as f64;
        progress.first_block(batch, session.block_cost.unwrap_or(0.0), done, stop);
        progress.update(done, mean);
        if session.checkpoint_due(!decided.stopping.is_empty()) || done >= stop || interrupted.is_some() {
            session.checkpoint(backend.as_mut(), states, done)?;
        }
        if !decided.stopping.is_empty() {
            session.active = running(&session.at);
            let mut rebuilt = String::new();
            if done < stop && interrupted.is_none() {
                let t = Instant::now();
                backend = session.rebuild(backend)?;
                rebuilt = format!("; the backend rebuilt over them in {:.2} s", t.elapsed().as_secs_f64());
                // A signal that came during the rebuild stops the run now, not a block later.
                interrupted = interrupted.or(signals::requested());
            }
            progress.say(format!(
                "halving at {} trials: {} of {} groups go on ({} worlds{rebuilt}); {} worlds stop",
                crate::text::with_commas(done as u64),
                decided.kept,
                decided.groups,
                session.active.len(),
                decided.stopping.len(),
            ));
        }
    }
    progress.finish();
    if let Some(signal) = interrupted.filter(|_| done < run.trials) {
        return Ok(Outcome::Interrupted { trials: session.at.trials(), signal });
    }
    if done < run.trials {
        return Ok(Outcome::Stopped { trials: done });
    }
    session.finish().map(Outcome::Finished)
}

/// A run in progress between its blocks: what its checkpoint holds (`at`, also the run's
/// record of every world's performance, divergence and stop), its curves and snapshots, the
/// worlds the backend runs, and the clocks that pace checkpoints and signals.
struct Session<'a> {
    batch: &'a Batch,
    /// The run's directory, locked: every file of the session is written through it.
    run_dir: &'a RunDir,
    opts: &'a TrainOptions,
    curves: CurvesWriter,
    at: Checkpoint,
    snapshots: Option<Snapshots>,
    /// The worlds the backend runs (indices into batch.worlds), in its order.
    active: Vec<usize>,
    /// Each world's last `FINAL_BLOCKS` rows of this session, for the summary's trap measures
    /// (which the checkpoint does not keep: a resumed run reads them from curves.csv).
    tails: Vec<VecDeque<BlockRow>>,
    start: Instant,
    wall_before: f64,
    last_checkpoint: Instant,
    checkpoint_cost: f64,
    block_cost: Option<f64>,
}

impl<'a> Session<'a> {
    fn new(
        batch: &'a Batch,
        run_dir: &'a RunDir,
        curves: CurvesWriter,
        at: Checkpoint,
        snapshots: Option<Snapshots>,
        opts: &'a TrainOptions,
    ) -> Self {
        Session {
            batch,
            run_dir,
            opts,
            curves,
            active: running(&at),
            tails: vec![VecDeque::new(); batch.worlds.len()],
            wall_before: at.wall_seconds,
            at,
            snapshots,
            start: Instant::now(),
            last_checkpoint: Instant::now(),
            checkpoint_cost: 0.0,
            block_cost: None,
        }
    }

    /// One test block up to `done` training trials on the worlds still training: its rows
    /// go to curves.csv and the record; returns them and the states after it.
    fn block(&mut self, backend: &mut dyn Backend, done: u32) -> Result<(Vec<BlockRow>, Vec<WorldState>)> {
        let t = Instant::now();
        let grace = self.block_cost.map(|b| std::time::Duration::from_secs_f64(b + self.checkpoint_cost));
        signals::block_started(grace);
        let metrics = backend.run_block(BlockSpec { train_target: done, test_trials: self.batch.run.test_trials });
        signals::block_ended();
        let metrics = metrics?;
        self.block_cost = Some(t.elapsed().as_secs_f64());
        let rows: Vec<BlockRow> = metrics.iter().map(BlockRow::from_metrics).collect();
        self.curves.write_rows(&self.batch.rows(&self.active, done, &rows))?;
        for (&i, r) in self.active.iter().zip(&rows) {
            self.at.perf[i].push(r.perf);
            if self.tails[i].len() == FINAL_BLOCKS {
                self.tails[i].pop_front();
            }
            self.tails[i].push_back(crate::run_dir::curves::as_written(r));
        }
        self.at.block_trials.push(done);
        Ok((rows, backend.states()?))
    }

    /// Marks the worlds whose state went non-finite in this block.
    fn flag_divergence(&mut self, states: &[WorldState], done: u32) {
        let mut finite = vec![true; self.batch.worlds.len()];
        for (&i, s) in self.active.iter().zip(states) {
            finite[i] = s.finite();
        }
        flag_divergence(self.batch, &mut self.at, done, &finite);
    }

    /// Keeps this block in snapshots.bin where the run keeps one and it is due.
    fn snapshot(&mut self, backend: &mut dyn Backend, before: u32, done: u32, states: &[WorldState]) -> Result<()> {
        if let Some(s) = self.snapshots.as_mut().filter(|s| s.due(before, done)) {
            s.push(done, states, &backend.weights()?);
            self.run_dir.write_snapshots(s)?;
        }
        Ok(())
    }

    /// Whether a checkpoint is due after this block: `--checkpoint-every` seconds since the
    /// last (never more often than ten times its cost, except at 0), the run's first block
    /// (a run killed early can still resume), or a rung that stopped worlds.
    fn checkpoint_due(&self, stopped_some: bool) -> bool {
        let e = self.opts.checkpoint_every;
        let every = if e == 0.0 { 0.0 } else { e.max(10.0 * self.checkpoint_cost) };
        self.last_checkpoint.elapsed().as_secs_f64() >= every || self.at.states.is_empty() || stopped_some
    }

    /// Writes checkpoint.bin with `states` (of the worlds still training; a stopped world
    /// keeps the state and weights of its rung).
    fn checkpoint(&mut self, backend: &mut dyn Backend, states: Vec<WorldState>, done: u32) -> Result<()> {
        let t = Instant::now();
        let per = self.batch.grids.weights_per_world();
        self.at.curves_bytes = self.curves.bytes()?;
        self.at.wall_seconds = self.wall_before + self.start.elapsed().as_secs_f64();
        let weights = backend.weights()?;
        if self.active.len() == self.batch.worlds.len() {
            self.at.states = states;
            self.at.weights = weights;
        } else {
            for (k, &i) in self.active.iter().enumerate() {
                self.at.states[i] = states[k];
                self.at.weights[i * per..(i + 1) * per].copy_from_slice(&weights[k * per..(k + 1) * per]);
            }
        }
        if done == self.batch.run.trials {
            // Weights the worlds never read again show only here, at the run's end (a world
            // stopped by halving was judged at its rung).
            let finite: Vec<bool> = self
                .at
                .weights
                .chunks(per)
                .zip(&self.at.stopped)
                .map(|(w, stopped)| stopped.is_some() || w.iter().all(Field::finite))
                .collect();
            flag_divergence(self.batch, &mut self.at, done, &finite);
        }
        self.run_dir.write_checkpoint(&self.at)?;
        self.checkpoint_cost = t.elapsed().as_secs_f64();
        self.last_checkpoint = Instant::now();
        Ok(())
    }

    /// The backend over the worlds still training only, so that stopped ones cost nothing
    /// after their rung (the GPU's buffers and dispatches shrink with them). The old
    /// backend's batch goes first, so memory never holds both; a GPU keeps its device and
    /// compiled pipelines.
    fn rebuild(&self, backend: Box<dyn Backend>) -> Result<Box<dyn Backend>> {
        let per = self.batch.grids.weights_per_world();
        let mut backend = backend.for_worlds(subset(&self.batch.params(), &self.active))?;
        let w: Vec<f32> =
            self.active.iter().flat_map(|&i| self.at.weights[i * per..(i + 1) * per].iter().copied()).collect();
        backend.load(&subset(&self.at.states, &self.active), &w)?;
        Ok(backend)
    }

    /// The finished run's summary.json, then its curves in their final form.
    fn finish(mut self) -> Result<Summary> {
        let mut summary = self.batch.summarize(&self.at, self.wall_before + self.start.elapsed().as_secs_f64());
        // The trap measures: from this session's last blocks where it ran each world's last
        // `FINAL_BLOCKS` (or all of them), else from curves.csv; a curves file that cannot be
        // read leaves them out, said on stderr, rather than the summary.
        let whole = self.tails.iter().zip(&self.at.perf).all(|(t, p)| t.len() == p.len().min(FINAL_BLOCKS));
        if whole {
            // The gaze measures whatever the file's groups (as before the terms' pay), and the
            // terms' pay where the file carries it.
            let kept = self.curves.kept.max(Group::Gaze);
            for (w, t) in summary.per_world.iter_mut().zip(&mut self.tails) {
                w.trap = crate::run_dir::summary::Trap::of(t.make_contiguous(), kept);
            }
            summary.conditions = crate::run_dir::summary::groups(&summary.per_world);
        } else if let Err(e) = self.run_dir.fill_summary(&mut summary, false) {
            eprintln!("note: no trap measures in summary.json: {e}");
        }
        self.run_dir.write_summary(&summary)?;
        drop(self.curves);
        let finished = self.run_dir.finish_curves(self.opts.curves)?;
        if let Some(f) = finished.filter(|f| f.format != CurvesFormat::Csv || f.note.is_some()) {
            // (Said anyway where the format is not the one asked for.)
            if self.opts.progress || f.note.is_some() {
                eprintln!("{f}");
            }
        }
        Ok(summary)
    }
}

/// The worlds still training (not stopped by successive halving), in batch order.
fn running(at: &Checkpoint) -> Vec<usize> {
    (0..at.stopped.len()).filter(|&i| at.stopped[i].is_none()).collect()
}

/// The items of `all` at `which`.
fn subset<T: Copy>(all: &[T], which: &[usize]) -> Vec<T> {
    which.iter().map(|&i| all[i]).collect()
}

/// Marks the worlds found non-finite (`finite[i]` false) for the first time: a learning rate
/// too high for the model, say. Checked on the state after every block, deterministically,
/// and on all weights at the run's end; says which on stderr: their performance is then
/// meaningless, not merely low.
fn flag_divergence(batch: &Batch, at: &mut Checkpoint, trials: u32, finite: &[bool]) {
    let mut new = Vec::new();
    for (i, &ok) in finite.iter().enumerate() {
        if at.diverged[i].is_none() && !ok {
            at.diverged[i] = Some(trials);
            new.push(i);
        }
    }
    if new.is_empty() {
        return;
    }
    let describe = |i: usize| {
        let w = &batch.worlds[i];
        let axes: String = batch.axes.iter().zip(batch.axis_values(i)).map(|(k, v)| format!(", {k} = {v}")).collect();
        format!("world {} ({}, seed {}{axes})", w.index, w.condition, w.seed)
    };
    let named: Vec<String> = new.iter().take(5).map(|&i| describe(i)).collect();
    let more = if new.len() > 5 { format!(" and {} more", new.len() - 5) } else { String::new() };
    eprintln!("warning: non-finite values by {trials} trials in {}{more}: learning diverged there, its performance means nothing (summary.json: diverged_by)", named.join(", "));
}
