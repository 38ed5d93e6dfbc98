//! `cumulearn render`: a world's test trials replayed from its checkpoint (or an earlier
//! snapshot) and drawn as an animation. The replay is a test block's own code path —
//! `model::step::step` in a loop, phase test, learning off — with the block's random keys
//! (seed, trial, step), so a rendered trial is the trial that block ran; what each step did is
//! recorded from outside the step (the state after it, the senses and the reinforcement the
//! next step computes from them).
//!
//! `trace` replays a trial and records it (`Trace`, a `Frame` a step); `scene` turns the
//! traces into shapes; `svg` (animated SVG), `bitmap` (animated GIF and PNG
//! contact sheet) write them.

pub mod bitmap;
pub mod scene;
pub mod svg;
pub mod trace;

pub use trace::{block_test_trials, replay, Frame, Noise, Trace, TrialEnd};

use crate::error::{Error, Result};
use crate::experiment::batch::Batch;
use crate::experiment::config::{Condition, Config};
use crate::records::{BlockMetrics, Params};
use crate::run_dir::dir;
use crate::run_dir::Checkpoint;
use std::path::{Path, PathBuf};

/// Which world to render.
#[derive(Clone, Debug, PartialEq)]
pub enum WorldChoice {
    Index(usize),
    Seed { condition: Condition, seed: u32 },
}

/// The output format, from the --out file's extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    Svg,
    Gif,
    Png,
}

impl Format {
    pub fn of(path: &Path) -> Result<Format> {
        match path.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase()).as_deref() {
            Some("svg") => Ok(Format::Svg),
            Some("gif") => Ok(Format::Gif),
            Some("png") => Ok(Format::Png),
            _ => Err(Error::Render(format!(
                "--out {}: the extension picks the format: .svg (animation), .gif (animation) or .png (contact sheet)",
                path.display()
            ))),
        }
    }
}

#[derive(Clone, Debug)]
pub struct RenderOptions {
    pub world: WorldChoice,
    /// Test trials to replay, from `first_trial` on.
    pub trials: u32,
    /// Index of the first among the block's test trials (0-based).
    pub first_trial: u32,
    pub noise: Noise,
    /// Training trials of the earliest block to draw (from the run's snapshots); `None`: the
    /// checkpoint's block only.
    pub from_block: Option<u32>,
    /// A PNG of this one step (0: the start) instead of a contact sheet.
    pub step: Option<usize>,
    /// `None`: `CONDITION-seedS.svg` in the current directory.
    pub out: Option<PathBuf>,
    /// Overwrite an existing file.
    pub force: bool,
}

/// What `render` drew, for the command's report and the tests.
#[derive(Clone, Debug)]
pub struct Rendering {
    pub world: usize,
    pub condition: Condition,
    pub seed: u32,
    /// Per stage (earliest first), its training trials and its replayed trials.
    pub stages: Vec<(u32, Vec<Trace>)>,
    pub out: PathBuf,
}

/// A run directory's checkpoint, refused with the path named when there is none.
pub fn load_checkpoint(run_dir: &Path) -> Result<Checkpoint> {
    let run = crate::run_dir::RunDir::read(run_dir);
    let path = run.checkpoint_path();
    if !run.has_checkpoint() {
        return Err(Error::Render(format!(
            "{} has no checkpoint.bin: render replays a world from the weights a run saves there (a merged run has none: render the runs it came from; a run whose checkpoint was not kept: rerun its COMMAND)",
            run_dir.display(),
        )));
    }
    // The checkpoint is read whole, then parsed: about twice its size, judged first.
    let size = std::fs::metadata(&path).map_err(|source| Error::Read { path: path.clone(), source })?.len();
    crate::experiment::memory::refuse_bytes_with(
        &format!("reading {} ({} bytes) to replay a world", path.display(), crate::text::with_commas(size)),
        size.saturating_mul(2),
        "render a shard of the run (its checkpoint holds only its worlds)",
    )?;
    let ckpt = run.checkpoint()?;
    if ckpt.states.is_empty() {
        return Err(Error::Render(format!("{} holds no block yet", path.display())));
    }
    Ok(ckpt)
}

/// The batch index of the chosen world, checked against the batch.
pub fn pick_world(batch: &Batch, choice: &WorldChoice) -> Result<usize> {
    let n = batch.worlds.len();
    match *choice {
        WorldChoice::Index(i) if i < n => Ok(i),
        WorldChoice::Index(i) => {
            Err(Error::Render(format!("--world {i}: the run has {n} worlds, numbered 0 to {}", n - 1)))
        }
        WorldChoice::Seed { condition, seed } => {
            let matching: Vec<usize> =
                (0..n).filter(|&i| batch.worlds[i].condition == condition && batch.worlds[i].seed == seed).collect();
            match matching[..] {
                [i] => Ok(i),
                [] => Err(Error::Render(format!(
                    "--condition {condition} --seed {seed}: no such world in the run (its conditions: {}; seeds {} to {})",
                    batch.run.conditions.iter().map(|c| c.name()).collect::<Vec<_>>().join(", "),
                    batch.run.first_seed,
                    batch.run.first_seed + batch.run.seeds - 1
                ))),
                _ => Err(Error::Render(format!(
                    "--condition {condition} --seed {seed} names {} worlds (one per sweep point: {:?}); pick one with --world",
                    matching.len(),
                    matching
                ))),
            }
        }
    }
}

/// A run's checkpoint and the batch its config makes, read once for every world drawn.
pub struct Source {
    pub dir: PathBuf,
    pub checkpoint: Checkpoint,
    pub batch: Batch,
}

impl Source {
    /// The run directory's checkpoint (`load_checkpoint`) and its batch.
    pub fn load(run_dir: &Path) -> Result<Source> {
        Source::of(run_dir, load_checkpoint(run_dir)?)
    }

    /// `checkpoint`, read from `run_dir`, with the batch of its config.
    pub fn of(run_dir: &Path, checkpoint: Checkpoint) -> Result<Source> {
        let origin = format!("the config in {}", crate::run_dir::RunDir::read(run_dir).checkpoint_path().display());
        let config = Config::layered(Some((&checkpoint.config, &origin)), &[])?;
        let batch = Batch::from_config(&config)?;
        Ok(Source { dir: run_dir.to_path_buf(), checkpoint, batch })
    }
}

/// Which of a world's test trials a replay runs, and from which stages.
#[derive(Clone, Copy, Debug)]
pub struct TrialChoice {
    /// Test trials to replay, from `first_trial` on.
    pub trials: u32,
    /// Index of the first among the block's test trials (0-based).
    pub first_trial: u32,
    pub noise: Noise,
    /// Training trials of the earliest stage (from the run's snapshots); `None`: the
    /// checkpoint's block only.
    pub from_block: Option<u32>,
}

/// One stage replayed: its training trials and its traces.
pub type StageTraces = (u32, Vec<Trace>);

/// World `world`'s stages (earliest first: the snapshots from `choice.from_block` on, then the
/// checkpoint's block), each replayed on the chosen test trials of the earliest stage's block;
/// with the parameters they ran with.
pub fn replay_stages(src: &Source, world: usize, choice: TrialChoice) -> Result<(Params, Vec<StageTraces>)> {
    let batch = &src.batch;
    let latest = src.checkpoint.world(world, batch.grids.weights_per_world());
    let mut stages = match choice.from_block {
        None => Vec::new(),
        Some(k) => crate::run_dir::RunDir::read(&src.dir).snapshots()?.stages_from(world, k, latest.trials)?,
    };
    stages.push(latest);
    let test_trials = batch.run.test_trials;
    if choice.trials == 0 || choice.first_trial + choice.trials > test_trials {
        return Err(Error::Render(format!(
            "--first-trial {} --trials {}: a test block has {test_trials} test trials (run.test_trials), numbered 0 to {}",
            choice.first_trial,
            choice.trials,
            test_trials.saturating_sub(1)
        )));
    }
    let mut p = batch.worlds[world].params;
    if choice.noise == Noise::Off {
        p.agent.test_noise = 0.0;
    }
    // Every stage replays the earliest stage's trials: the same start positions and noise, so
    // what differs between the panels is what the world had learned.
    let keys = block_test_trials(&stages[0].state, test_trials);
    let first = keys.start + choice.first_trial;
    let mut drawn = Vec::new();
    for stage in &stages {
        let mut m = BlockMetrics::default();
        let traces: Vec<Trace> = (first..first + choice.trials)
            .map(|t| replay(&p, &batch.grids, &stage.state, &stage.weights, t, &mut m))
            .collect();
        drawn.push((stage.trials, traces));
    }
    Ok((p, drawn))
}

/// The film of world `world`'s replayed stages (`replay_stages`).
pub fn film<'a>(src: &Source, world: usize, p: &Params, noise: Noise, drawn: &'a [StageTraces]) -> scene::Film<'a> {
    let w = &src.batch.worlds[world];
    let title = scene::Title { condition: w.condition, seed: w.seed, world, noise };
    scene::Film::new(&p.world, title, drawn)
}

/// Replays and draws the chosen world's test trials into `opts.out`.
pub fn render(run_dir: &Path, opts: &RenderOptions) -> Result<Rendering> {
    if let Some(out) = &opts.out {
        check_out(out, opts)?;
    }
    let src = Source::load(run_dir)?;
    let world = pick_world(&src.batch, &opts.world)?;
    let w = &src.batch.worlds[world];
    let out = match &opts.out {
        Some(out) => out.clone(),
        None => {
            let out = PathBuf::from(format!("{}-seed{}.svg", w.condition, w.seed));
            check_out(&out, opts)?;
            out
        }
    };
    let choice = TrialChoice {
        trials: opts.trials,
        first_trial: opts.first_trial,
        noise: opts.noise,
        from_block: opts.from_block,
    };
    let (p, drawn) = replay_stages(&src, world, choice)?;
    let film = film(&src, world, &p, opts.noise, &drawn);
    match Format::of(&out)? {
        Format::Svg => svg::write(&film, &out)?,
        Format::Gif => bitmap::write_gif(&film, &out)?,
        Format::Png => match opts.step {
            Some(k) => bitmap::write_frame(&film, k, &out)?,
            None => bitmap::write_sheet(&film, &out)?,
        },
    }
    Ok(Rendering { world, condition: w.condition, seed: w.seed, stages: drawn, out })
}

/// Refuses an output that exists (unless --force), of an unknown format, or --step without
/// a PNG, before any work.
fn check_out(out: &Path, opts: &RenderOptions) -> Result<()> {
    let format = Format::of(out)?;
    if opts.step.is_some() && format != Format::Png {
        return Err(Error::Render(format!("--step draws one PNG; --out {} is not a .png", out.display())));
    }
    dir::check_new_file(out, opts.force)
}
