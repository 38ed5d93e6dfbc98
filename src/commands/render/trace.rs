//! One replayed test trial: the replay (`replay`, a test block's own code path) and what it
//! records, a `Frame` a step (`Trace`). A leaf of `render`: the scene draws traces, and this
//! reads only the model.

use crate::model::geometry::hand_position;
use crate::model::reinforcement::{learning_progress, signal, Reinforcement};
use crate::model::step::{self, Nets, PrevWindows};
use crate::model::world;
use crate::records::{
    BlockMetrics, BlockSpec, Grids, Params, WorldState, EVENT_EATEN, EVENT_FELL, EVENT_NONE, EVENT_TIMEOUT, PHASE_TEST,
};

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
        signal(p, active, s.pred, learning_progress(&p.learning, s), s.fired, s.event == EVENT_EATEN, s.grasp == 1)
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

/// Action noise in the replay.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Noise {
    /// As in the test block (agent.test_noise): the trial the block ran.
    Test,
    /// None: the actors' own choice, not a trial the block ran.
    Off,
}

impl std::str::FromStr for Noise {
    type Err = crate::error::UnknownName;
    fn from_str(s: &str) -> std::result::Result<Self, Self::Err> {
        crate::error::UnknownName::pick("a noise", s, &[("test", Noise::Test), ("off", Noise::Off)])
    }
}
