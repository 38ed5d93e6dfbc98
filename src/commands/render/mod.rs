//! `cumulearn render`: a world's test trials replayed from its checkpoint (or an earlier
//! snapshot) and drawn as an animation. The replay is a test block's own code path —
//! `model::step::step` in a loop, phase test, learning off — with the block's random keys
//! (seed, trial, step), so a rendered trial is the trial that block ran; what each step did is
//! recorded from outside the step (the state after it, the senses and the reinforcement the
//! next step computes from them).
//!
//! `scene` turns the trace into shapes; `svg` (animated SVG), `bitmap` (animated GIF and PNG
//! contact sheet) write them.

pub mod bitmap;
pub mod scene;
pub mod svg;

use crate::error::{Error, Result};
use crate::experiment::batch::Batch;
use crate::experiment::config::{Condition, Config};
use crate::model::geometry::hand_position;
use crate::model::reinforcement::{learning_progress, signal, Reinforcement};
use crate::model::step::{self, Nets, PrevWindows};
use crate::model::world;
use crate::records::{
    BlockMetrics, BlockSpec, Grids, Params, WorldState, EVENT_EATEN, EVENT_FELL, EVENT_NONE, EVENT_TIMEOUT, PHASE_TEST,
};
use crate::run_dir::dir;
use crate::run_dir::Checkpoint;
use std::path::{Path, PathBuf};

/// What one frame shows: the world after an action (or at the trial's start) and what the
/// robot sensed and was reinforced with there.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frame {
    pub eye: [f32; 2],
    pub food: [f32; 2],
    pub joints: [f32; 2],
    pub hand: [f32; 2],
    pub held: bool,
    /// The grasp command of the action that led here.
    pub grasp: bool,
    pub fovea_food: bool,
    pub fovea_distr: bool,
    pub touch: bool,
    /// R of the transition into this state (zero at the start: no action led there).
    pub reinforcement: Reinforcement,
    /// EVENT_* of the action that led here.
    pub event: u32,
}

/// How a trial ended (`train::Outcome` is how a run did).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TrialEnd {
    Eaten,
    Fell,
    TimedOut,
}

impl TrialEnd {
    /// The end of a trial whose last action had `event` (EVENT_*, not EVENT_NONE).
    pub fn of(event: u32) -> TrialEnd {
        match event {
            EVENT_EATEN => TrialEnd::Eaten,
            EVENT_FELL => TrialEnd::Fell,
            EVENT_TIMEOUT => TrialEnd::TimedOut,
            _ => unreachable!("a trial ends with an event"),
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            TrialEnd::Eaten => "eaten",
            TrialEnd::Fell => "fell",
            TrialEnd::TimedOut => "timed out",
        }
    }
}

/// One replayed trial: the start and one frame per step.
#[derive(Clone, Debug, PartialEq)]
pub struct Trace {
    /// The trial's random key (trials started by the world before it).
    pub trial: u32,
    pub frames: Vec<Frame>,
    pub outcome: TrialEnd,
}

impl Trace {
    /// Actions taken.
    pub fn steps(&self) -> usize {
        self.frames.len() - 1
    }
}

fn frame(p: &Params, s: &WorldState) -> Frame {
    let sen = world::observe(p, s);
    let active = [sen.fovea_food, sen.fovea_distr, sen.touch];
    // What the next step computes first (model::step): R of the transition into s.
    let reinforcement = if s.has_prev == 1 {
        signal(p, active, s.pred, learning_progress(&p.learning, s), s.event == EVENT_EATEN, s.grasp == 1)
    } else {
        Reinforcement::default()
    };
    Frame {
        eye: s.eye,
        food: s.food,
        joints: s.joints,
        hand: hand_position(&p.world, s.joints),
        held: s.held == 1,
        grasp: s.grasp == 1,
        fovea_food: sen.fovea_food,
        fovea_distr: sen.fovea_distr,
        touch: sen.touch,
        reinforcement,
        event: s.event,
    }
}

/// Replays test trial `trial` (its random key) of a world whose state and weights are those
/// of a test block (`state` as the block left it), adding what the block would count for it
/// to `m`: replaying a block's test trials in order into one `m` gives that block's test
/// metrics, bit for bit.
pub fn replay(p: &Params, g: &Grids, state: &WorldState, weights: &[f32], trial: u32, m: &mut BlockMetrics) -> Trace {
    let mut s = *state;
    // As `end_trial` starts a test trial: the phase, the key, then a reset from that key.
    s.phase = PHASE_TEST;
    s.test_done = 0;
    s.block_done = 0;
    s.trial = trial;
    world::reset(p, &mut s);
    let spec = BlockSpec { train_target: s.train_trials, test_trials: 1 };
    // Learning is off in a test trial: the copy is never written.
    let mut w = weights.to_vec();
    let mut nets = Nets::split(g, &mut w);
    let mut prev = PrevWindows::of(p, g, &s);
    let mut frames = vec![frame(p, &s)];
    loop {
        step::step(step::Block { p, g, spec: &spec }, &mut s, &mut nets, &mut prev, m);
        if s.block_done == 1 {
            break;
        }
        frames.push(frame(p, &s));
    }
    let last = frames.last().expect("a start frame").event;
    debug_assert_ne!(last, EVENT_NONE);
    Trace { trial, frames, outcome: TrialEnd::of(last) }
}

/// The random keys of the test trials of the block a world's state ended: the block's
/// `test_trials` trials before `state.trial`.
pub fn block_test_trials(state: &WorldState, test_trials: u32) -> std::ops::Range<u32> {
    state.trial - test_trials..state.trial
}

/// Which world to render.
#[derive(Clone, Debug, PartialEq)]
pub enum WorldChoice {
    Index(usize),
    Seed { condition: Condition, seed: u32 },
}

/// Action noise in the replay.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Noise {
    /// As in the test block (agent.test_noise): the trial the block ran.
    Test,
    /// None: the actors' own choice, not a trial the block ran.
    Off,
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
