//! What a world's block works on, as shaders/block.wgsl binds it: the world's weights split into its
//! networks (`Nets::split`, step.wgsl's `eye_net`, `arm_net`, `pred_net`), the windows kept
//! from its last step, the parameters and protocol every step reads, a fresh world, and the
//! test block's measures a step adds to (`count_trap`, `count_terms`).
//! `model::step` runs the steps.

use super::agent::{self, N_PRED, PRED_DISTR};
use super::rbf::Window;
use super::reinforcement::{add_term_pay, learning_progress};
use super::rng::{draw, uniform, STREAM_INIT};
use super::world;
use crate::records::{BlockMetrics, BlockSpec, Grids, Params, WorldState};

/// A world's weights, split into its networks.
pub struct Nets<'a> {
    pub eye_units: usize,
    pub arm_units: usize,
    pub pred_units: usize,
    pub eye: &'a mut [f32],
    pub arm: &'a mut [f32],
    pub pred: [&'a mut [f32]; N_PRED],
}

impl<'a> Nets<'a> {
    pub fn split(g: &Grids, w: &'a mut [f32]) -> Self {
        let (eye, rest) = w.split_at_mut(g.eye_len());
        let (arm, rest) = rest.split_at_mut(g.arm_len());
        let (p0, rest) = rest.split_at_mut(g.pred_len());
        let (p1, p2) = rest.split_at_mut(g.pred_len());
        Nets {
            eye_units: g.eye_units(),
            arm_units: g.arm_units(),
            pred_units: g.pred_units(),
            eye,
            arm,
            pred: [p0, p1, p2],
        }
    }
}

/// Initial weights (docs/model.md §2): zero, or uniform in ±`init_weights` from the world's seed.
pub fn init_weights(p: &Params, w: &mut [f32]) {
    let s = p.agent.init_weights;
    for (i, x) in w.iter_mut().enumerate() {
        *x = if s > 0.0 { uniform(draw(p.seed, u32::MAX, (i / 4) as u32, STREAM_INIT)[i % 4], -s, s) } else { 0.0 };
    }
}

/// A fresh world at its first trial.
pub fn init_world(p: &Params) -> WorldState {
    let mut s: WorldState = bytemuck::Zeroable::zeroed();
    world::reset(p, &mut s);
    s
}

/// The input windows of s_{t-1}. `WorldState` keeps the inputs they come from (the GPU
/// recomputes them); the CPU keeps the windows of the last step instead, which gives the same
/// values without evaluating the codes twice. With them, the hand's position the last step
/// planned (`HandAt`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PrevWindows {
    pub eye: [Window<2>; 2],
    pub arm: [Window<4>; 1],
    pub pred: [[Window<2>; 2]; N_PRED],
    pub hand: HandAt,
    /// The last step's predictors, when it left them for the next to run (`step::advance`).
    pub pending: Option<Pending>,
}

/// What a step's predictors read of it, kept for the next step to run them: their windows
/// at its s_t and a_t, what it sensed, whether it learned.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pending {
    pub(super) pws: [[Window<2>; 2]; N_PRED],
    pub(super) active: [bool; N_PRED],
    pub(super) learns: bool,
}

/// The hand's position at the joint angles of the last planned motion, which `world::apply`
/// gives the state: the next step senses the hand at the same angles, and a pure function of
/// them gives the same bits, so it is looked up instead of computed again (two `sin_cos` a
/// step, at the head of the step's chain of dependent operations). Keyed by the angles' bits:
/// any other angles (a reset, a state moved between steps) compute it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct HandAt {
    joints: Option<[u32; 2]>,
    hand: [f32; 2],
}

impl HandAt {
    /// Remembers `hand` as the hand's position at `joints`.
    #[inline(always)]
    pub fn keep(&mut self, joints: [f32; 2], hand: [f32; 2]) {
        *self = HandAt { joints: Some(joints.map(f32::to_bits)), hand };
    }

    /// The hand's position at `joints`: the one kept for those angles, else `compute`'s.
    #[inline(always)]
    pub fn at(&self, joints: [f32; 2], compute: impl FnOnce() -> [f32; 2]) -> [f32; 2] {
        if self.joints == Some(joints.map(f32::to_bits)) {
            self.hand
        } else {
            compute()
        }
    }
}

impl PrevWindows {
    /// Recomputed from the inputs stored in the state.
    pub fn of(p: &Params, g: &Grids, s: &WorldState) -> Self {
        PrevWindows {
            eye: agent::eye_windows(p, g, s.eye_in, s.touch_in),
            arm: [agent::arm_window(p, g, s.arm_in, s.touch_in)],
            pred: agent::all_pred_windows(p, g, std::array::from_fn(|k| pin_of(s, k))),
            hand: HandAt::default(),
            pending: None,
        }
    }
}

/// What every step of a world's block reads: the world's parameters, the batch's grids and
/// the block's protocol.
#[derive(Clone, Copy, Debug)]
pub struct Block<'a> {
    pub p: &'a Params,
    pub g: &'a Grids,
    pub spec: &'a BlockSpec,
}

/// One world through a block: what it reads, and its state, weights and metrics, which the
/// block changes.
pub struct WorldBlock<'a> {
    pub at: Block<'a>,
    pub s: &'a mut WorldState,
    pub w: &'a mut [f32],
    pub m: &'a mut BlockMetrics,
}

/// The trap measures of a test step that senses the distractor `on` the fovea or not, with
/// the eye's `gaze` on it or not (seen or hidden): a fixation where the sensor comes on, an
/// arrival where the gaze does, and the prediction it had been given where it is seen, as a
/// whole and split into steps the eye had just arrived at and steps it was held there.
#[inline(always)]
pub(super) fn count_trap(s: &WorldState, m: &mut BlockMetrics, on: bool, gaze: bool) {
    let (on, gaze) = (on as u32, gaze as u32);
    m.distr_fixations += on & (1 - m.distr_last);
    m.distr_last = on;
    m.gaze_arrivals += gaze & (1 - m.gaze_last);
    if s.has_prev == 1 {
        m.gaze_steps += gaze;
        if on == 1 {
            let o = s.pred[PRED_DISTR];
            m.distr_steps += 1;
            m.distr_predicted += o;
            if m.gaze_last == 0 {
                m.arrival_steps += 1;
                m.arrival_predicted += o;
            } else {
                m.held_steps += 1;
                m.held_predicted += o;
            }
        }
    }
    m.gaze_last = gaze;
}

/// Each term's pay at a test step, added to the block's sums (`reinforcement::add_term_pay`).
/// It reads the state `signal` read: `track_errors` runs only in training.
#[inline(always)]
pub(super) fn count_terms(p: &Params, s: &WorldState, m: &mut BlockMetrics, active: [bool; N_PRED]) {
    add_term_pay(p, active, s.pred, learning_progress(&p.learning, s), s.fired, &mut m.term_pay);
}

pub(super) fn pin_of(s: &WorldState, k: usize) -> [f32; 4] {
    [s.pred_in[4 * k], s.pred_in[4 * k + 1], s.pred_in[4 * k + 2], s.pred_in[4 * k + 3]]
}
