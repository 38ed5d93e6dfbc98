//! One step of one world: the docs/model.md §5 step order and the trial protocol of §4.
//! Mirrored by `shaders/step.wgsl`; the CPU backend calls it in a loop per world.
//!
//! Each step t: sense s_t → R_t → TD updates for t-1 → actors choose a_t → predictors
//! predict for a_t → apply a_t → eat / fall / time-out. A trial's end is terminal: its last
//! transition is learned with value and prediction 0 after it, then the world is reset.
//!
//! Read-outs at s_t are computed once, before the update for t-1, and then corrected by the
//! change that update makes at s_t (`rbf::overlap`): the actors act, and the critics and
//! predictors remember, with the updated weights, as if evaluated after the update.
//!
//! The step is one chain of dependent operations, and the CPU places what is not on it where
//! the core can overlap it (docs/cpu.md), with step.wgsl's values: the controllers' rows are
//! written at the step's end, after every read-out (none between reads them); within a block
//! a step's predictors, which nothing reads before R_{t+1}, run in the next step after its
//! arm's read-out (`advance`, `predict`; `step` runs them at once).
//!
//! Each stage is marked `stage!(name, ..)` for the per-stage profile (`model::profile`); without
//! the `profile` feature a mark is its expression alone. What a block works on (`Nets`,
//! `PrevWindows`, `Block`) is `model::block`.
//!
//! Over 450 lines with its unit tests: the hand-computed updates of every condition.

use super::agent::{self, actor_gradient, ARM_OUT, EYE_OUT, N_PRED, PRED_DISTR, PRED_FOOD, PRED_TOUCH};
use super::fpu::Flush;
use super::geometry;
use super::kernel::{Kernel, Portable};
use super::profile::{self, stage};
use super::rbf::{correction_factor, eval_with, learn_with};
use super::reinforcement::{clamp_distractor_pay, learning_progress, signal, track_errors};
use super::rng::{draw, uniform, STREAM_ACTION, STREAM_GRASP};
use super::world::{self, Senses};
use crate::records::{
    BlockMetrics, BlockSpec, DistractorPredictor, Params, TdPrevious, WorldState, EVENT_EATEN, EVENT_FELL, EVENT_NONE,
    PHASE_TEST, PHASE_TRAIN,
};

use super::block::{count_terms, count_trap, Pending};
pub use super::block::{init_weights, init_world, Block, Nets, PrevWindows, WorldBlock};

/// Runs one world until it has done `spec`'s block (training up to `spec.train_target`
/// trials, then `spec.test_trials` test trials), adding what it measured to `m`.
pub fn run_block(world: WorldBlock) {
    run_block_with(Portable, world)
}

/// `run_block` with the row loops of `kernel` (`simd::Isa::run_block` picks it).
#[inline(always)]
pub fn run_block_with<K: Kernel>(kernel: K, world: WorldBlock) {
    // Subnormals flushed for the block, in this thread only (`model::fpu`).
    let _flush = Flush::subnormals();
    let WorldBlock { at, s, w, m } = world;
    s.block_done = 0;
    let mut nets = Nets::split(at.g, w);
    let mut prev = PrevWindows::of(at.p, at.g, s);
    while s.block_done == 0 {
        stage!(step, advance(kernel, at, s, &mut nets, &mut prev, m));
    }
    debug_assert!(prev.pending.is_none(), "a block ends at a trial's end, which runs them");
    profile::flush();
}

/// One step: learns from the transition into the sensed state, then acts.
pub fn step(at: Block, s: &mut WorldState, nets: &mut Nets, prev: &mut PrevWindows, m: &mut BlockMetrics) {
    let _flush = Flush::subnormals();
    step_with(Portable, at, s, nets, prev, m)
}

/// `step` with the row loops of `kernel`.
#[inline(always)]
pub fn step_with<K: Kernel>(
    kernel: K,
    at: Block,
    s: &mut WorldState,
    nets: &mut Nets,
    prev: &mut PrevWindows,
    m: &mut BlockMetrics,
) {
    advance(kernel, at, s, nets, prev, m);
    predict(kernel, at, s, nets, prev);
}

/// A step but for its predictors, whose inputs it keeps in `prev.pending`: the next `advance`
/// runs them after its arm's read-out (nothing reads their predictions before R_{t+1}).
#[inline(always)]
fn advance<K: Kernel>(
    kernel: K,
    at: Block,
    s: &mut WorldState,
    nets: &mut Nets,
    prev: &mut PrevWindows,
    m: &mut BlockMetrics,
) {
    let Block { p, g, spec } = at;
    let lp = &p.learning;
    let mut learning = s.phase == PHASE_TRAIN;
    let mut sen = stage!(sense, observe(kernel, p, s, prev));
    let active = [sen.fovea_food, sen.fovea_distr, sen.touch];
    s.saw_food |= sen.fovea_food as u32;
    s.saw_distr |= sen.fovea_distr as u32;
    s.touched |= sen.touch as u32;
    let terminal = s.has_prev == 1 && s.event != EVENT_NONE;
    let mut r = 0.0;
    if terminal {
        predict(kernel, at, s, nets, prev);
        r = reinforce(p, s, m, &sen, active, learning);
        if learning {
            // Terminal: V and O after the trial's end are 0.
            let (ce, ca) = controller_coefficients(p, s, [r - s.value[0], r - s.value[1]]);
            let c = std::array::from_fn(|k| predictor_coefficient(p, k, active[k] as u32 as f32 - s.pred[k]));
            stage!(learn, learn_controllers(kernel, nets, prev, ce, ca));
            stage!(learn, learn_predictors(kernel, p, nets, prev, c));
        }
        end_trial(p, spec, s, m);
        if s.block_done == 1 {
            return;
        }
        sen = stage!(sense, observe(kernel, p, s, prev));
        // The new trial may be of the other phase (the first test trial of a block).
        learning = s.phase == PHASE_TRAIN;
    }

    // Controllers at s_t: critics' values, actors' outputs.
    let touch = sen.touch as u32;
    let eye_in = [sen.food[0], sen.food[1], sen.distr[0], sen.distr[1]];
    let arm_in = [s.joints[0], s.joints[1], sen.hand_rel[0], sen.hand_rel[1]];
    let (ew, aw) = stage!(codes, agent::controller_windows_with(kernel, p, g, eye_in, arm_in, touch));
    let aw = [aw];
    let learns = s.has_prev == 1 && learning;
    let corrects = learns && lp.td_previous == TdPrevious::UPDATED;
    // The corrections' overlaps depend on the windows alone: computed before the read-outs.
    let k_ctl = match corrects {
        true => stage!(eval, [correction_factor(kernel, &prev.eye, &ew), correction_factor(kernel, &prev.arm, &aw)]),
        false => [0.0; 2],
    };
    let mut eo: [f32; EYE_OUT] = stage!(eval, eval_with(kernel, nets.eye, g.eye_units(), &ew));
    let mut ao: [f32; ARM_OUT] = stage!(eval, eval_with(kernel, nets.arm, g.arm_units(), &aw));
    if !terminal {
        // The last step's predictions, then R_t, which reads them.
        predict(kernel, at, s, nets, prev);
        r = reinforce(p, s, m, &sen, active, learning);
    }
    // The controllers' updates at s_{t-1}: coefficients here, rows at the step's end.
    let mut updates = None;
    if learns {
        let delta = [r + lp.gamma_eye * eo[2] - s.value[0], r + lp.gamma_arm * ao[3] - s.value[1]];
        let (ce, ca) = stage!(learn, controller_coefficients(p, s, delta));
        if corrects {
            stage!(eval, correct((ce, ca), k_ctl, (&mut eo, &mut ao)));
        }
        updates = Some((ce, ca));
    }
    s.value = [eo[2], ao[3]];

    // Actors choose a_t.
    let a = stage!(act, choose(kernel, p, s, &sen, eo, ao, learning));
    prev.hand.keep(a.motion.joints, a.motion.hand_at);

    // Predictors predict the sensors after a_t: their codes now, the rest in `predict`.
    let pin = predictor_inputs(p, &sen, s.food, &a.motion);
    let pws = stage!(codes, agent::all_pred_windows_with(kernel, p, g, pin));
    prev.pending = Some(Pending { pws, active, learns });
    // Every read-out of the controllers is done: their rows of s_{t-1} are written now.
    if let Some((ce, ca)) = updates {
        stage!(learn, learn_controllers(kernel, nets, prev, ce, ca));
    }
    stage!(codes, (prev.eye, prev.arm) = (ew, aw));
    let inputs = Inputs { eye: eye_in, arm: arm_in, touch, pred: pin };
    stage!(act, finish(p, s, m, &sen, &a, inputs, learning));
}

/// The predictors of the step that left `prev.pending`: read-outs, TD updates at its
/// s_{t-1}'s windows, predictions O_t. Nothing when none is pending.
#[inline(always)]
fn predict<K: Kernel>(kernel: K, at: Block, s: &mut WorldState, nets: &mut Nets, prev: &mut PrevWindows) {
    let Some(Pending { pws, active, learns }) = prev.pending.take() else {
        return;
    };
    let (p, lp) = (at.p, &at.p.learning);
    let corrects = learns && lp.td_previous == TdPrevious::UPDATED;
    // A loop, not `array::from_fn`: its closure would not inline into the vector copies.
    let mut k_pred = [0.0f32; N_PRED];
    if corrects {
        for k in 0..N_PRED {
            k_pred[k] = stage!(eval, correction_factor(kernel, &prev.pred[k], &pws[k]));
        }
    }
    let mut z = [0.0f32; N_PRED];
    for k in 0..N_PRED {
        [z[k]] = stage!(eval, eval_with(kernel, nets.pred[k], at.g.pred_units(), &pws[k]));
    }
    if learns {
        let mut c = [0.0f32; N_PRED];
        for k in 0..N_PRED {
            let delta = active[k] as u32 as f32 + lp.gamma_p * stage!(eval, kernel.sigmoid(z[k])) - s.pred[k];
            c[k] = stage!(learn, predictor_coefficient(p, k, delta));
            if corrects {
                z[k] += stage!(eval, c[k] * k_pred[k]);
            }
        }
        stage!(learn, learn_predictors(kernel, p, nets, prev, c));
    }
    for k in 0..N_PRED {
        s.pred[k] = stage!(eval, kernel.sigmoid(z[k]));
    }
    stage!(codes, prev.pred = pws);
}

/// R_t (adding the test block's sums) of the transition into the sensed state `sen`, 0 at a
/// trial's first step, and the test block's trap measures.
#[inline(always)]
fn reinforce(
    p: &Params,
    s: &mut WorldState,
    m: &mut BlockMetrics,
    sen: &Senses,
    active: [bool; N_PRED],
    learning: bool,
) -> f32 {
    let lp = &p.learning;
    let mut r = 0.0;
    if s.has_prev == 1 {
        let parts = stage!(reinforce, {
            let mut parts =
                signal(p, active, s.pred, learning_progress(lp, s), s.fired, s.event == EVENT_EATEN, s.grasp == 1);
            if learning {
                clamp_distractor_pay(p, s, sen.gaze_distr, &mut parts);
                track_errors(lp, s, active);
            }
            parts
        });
        r = parts.total();
        if !learning {
            m.r_food += parts.sensors[PRED_FOOD];
            m.r_distr += parts.sensors[PRED_DISTR];
            m.r_touch += parts.sensors[PRED_TOUCH];
            stage!(test, count_terms(p, s, m, active));
        }
    }
    if !learning {
        stage!(test, count_trap(s, m, sen.fovea_distr, sen.gaze_distr));
    }
    r
}

/// `world::observe_with`, the hand's position at the state's joints kept from the motion
/// that set them where it was (`block::HandAt`).
#[inline(always)]
fn observe<K: Kernel>(kernel: K, p: &Params, s: &WorldState, prev: &PrevWindows) -> Senses {
    let hand = prev.hand.at(s.joints, || geometry::hand_position_with(kernel, &p.world, s.joints));
    world::observe_at(p, s, hand)
}

/// The read-outs at s_t corrected by the change the update at s_{t-1} (its coefficients
/// `learned`) made there (`rbf::correction_factor` of the windows, `[ke, ka]`); only where
/// `learning.td_previous` is `updated` (`stored`, docs/model.md §3, keeps them as evaluated).
#[inline(always)]
fn correct(
    learned: ([f32; EYE_OUT], [f32; ARM_OUT]),
    [ke, ka]: [f32; 2],
    (eo, ao): (&mut [f32; EYE_OUT], &mut [f32; ARM_OUT]),
) {
    let (ce, ca) = learned;
    for j in 0..EYE_OUT {
        eo[j] += ce[j] * ke;
    }
    for j in 0..ARM_OUT {
        ao[j] += ca[j] * ka;
    }
}

/// The actors' outputs, their noisy versions and the planned motion for a_t.
struct Action {
    eye_o: [f32; 2],
    eye_on: [f32; 2],
    arm_o: [f32; 3],
    arm_on: [f32; 3],
    grasp: bool,
    motion: world::Motion,
}

/// The actors choose a_t from their read-outs at s_t.
#[inline(always)]
fn choose<K: Kernel>(
    kernel: K,
    p: &Params,
    s: &WorldState,
    sen: &Senses,
    eo: [f32; EYE_OUT],
    ao: [f32; ARM_OUT],
    learning: bool,
) -> Action {
    let wp = &p.world;
    let ap = &p.agent;
    let scale = if learning { 1.0 } else { ap.test_noise };
    let (noise, grasp_noise) = stage!(draws, {
        (draw(p.seed, s.trial, s.step, STREAM_ACTION), draw(p.seed, s.trial, s.step, STREAM_GRASP)[0])
    });
    let eye_o = [kernel.sigmoid(eo[0]), kernel.sigmoid(eo[1])];
    let arm_o = [kernel.sigmoid(ao[0]), kernel.sigmoid(ao[1]), kernel.sigmoid(ao[2])];
    let eye_on = [
        (eye_o[0] + scale * uniform(noise[0], -ap.eye_noise, ap.eye_noise)).clamp(0.0, 1.0),
        (eye_o[1] + scale * uniform(noise[1], -ap.eye_noise, ap.eye_noise)).clamp(0.0, 1.0),
    ];
    let arm_on = [
        (arm_o[0] + scale * uniform(noise[2], -ap.arm_noise, ap.arm_noise)).clamp(0.0, 1.0),
        (arm_o[1] + scale * uniform(noise[3], -ap.arm_noise, ap.arm_noise)).clamp(0.0, 1.0),
        arm_o[2] + scale * uniform(grasp_noise, -ap.grasp_noise, ap.grasp_noise),
    ];
    let grasp = arm_on[2] > ap.grasp_threshold;
    let eye_move = [(2.0 * eye_on[0] - 1.0) * wp.eye_max_step, (2.0 * eye_on[1] - 1.0) * wp.eye_max_step];
    let joint_move = [(2.0 * arm_on[0] - 1.0) * wp.joint_max_step, (2.0 * arm_on[1] - 1.0) * wp.joint_max_step];
    let motion = world::plan_with(kernel, wp, s, sen, eye_move, joint_move);
    Action { eye_o, eye_on, arm_o, arm_on, grasp, motion }
}

/// The inputs at s_t that the updates at t+1 read back from the state.
struct Inputs {
    eye: [f32; 4],
    arm: [f32; 4],
    touch: u32,
    pred: [[f32; 4]; N_PRED],
}

/// Remembers what the updates at t+1 need, then acts.
#[inline(always)]
fn finish(p: &Params, s: &mut WorldState, m: &mut BlockMetrics, sen: &Senses, a: &Action, at: Inputs, learning: bool) {
    s.eye_in = at.eye;
    s.arm_in = at.arm;
    s.touch_in = at.touch;
    for k in 0..N_PRED {
        s.pred_in[4 * k..4 * k + 4].copy_from_slice(&at.pred[k]);
    }
    s.eye_o = a.eye_o;
    s.eye_on = a.eye_on;
    s.arm_o = a.arm_o;
    s.arm_on = a.arm_on;
    world::apply(&p.world, s, sen, &a.motion, a.grasp);
    s.has_prev = 1;
    if learning {
        m.train_steps += 1;
    } else {
        m.test_steps += 1;
    }
}

/// Inputs of the three predictors for a planned motion: (position x, displacement x,
/// position y, displacement y); the touch predictor sees the hand relative to the food.
#[inline(always)]
pub fn predictor_inputs(p: &Params, sen: &Senses, food: [f32; 2], m: &world::Motion) -> [[f32; 4]; N_PRED] {
    let r = 0.5 * p.world.retina;
    let d = p.agent.displacement_range;
    let hx = (sen.hand[0] - food[0]).clamp(-r, r);
    let hy = (sen.hand[1] - food[1]).clamp(-r, r);
    [
        [sen.food[0], m.eye[0], sen.food[1], m.eye[1]],
        [sen.distr[0], m.eye[0], sen.distr[1], m.eye[1]],
        [hx, m.hand[0].clamp(-d, d), hy, m.hand[1].clamp(-d, d)],
    ]
}

/// Actor-critic coefficients for the action taken at t-1 (paper §2.4), the eye's and the arm's.
#[inline(always)]
fn controller_coefficients(p: &Params, s: &WorldState, delta: [f32; 2]) -> ([f32; EYE_OUT], [f32; ARM_OUT]) {
    let lp = &p.learning;
    let ae = lp.eta_a_eye * delta[0];
    let ce = [
        ae * actor_gradient(s.eye_o[0], s.eye_on[0]),
        ae * actor_gradient(s.eye_o[1], s.eye_on[1]),
        lp.eta_c_eye * delta[0],
    ];
    let aa = lp.eta_a_arm * delta[1];
    let ca = [
        aa * actor_gradient(s.arm_o[0], s.arm_on[0]),
        aa * actor_gradient(s.arm_o[1], s.arm_on[1]),
        aa * actor_gradient(s.arm_o[2], s.arm_on[2]),
        lp.eta_c_arm * delta[1],
    ];
    (ce, ca)
}

/// Predictor k's TD coefficient (0 for a frozen distractor predictor, which is not updated:
/// `learning.distractor_predictor`).
#[inline(always)]
fn predictor_coefficient(p: &Params, k: usize, delta: f32) -> f32 {
    if frozen(p, k) {
        0.0
    } else {
        p.learning.eta_p * delta
    }
}

#[inline(always)]
fn frozen(p: &Params, k: usize) -> bool {
    k == PRED_DISTR && p.learning.distractor_predictor == DistractorPredictor::FROZEN
}

/// The eye's and the arm's updates at their windows of s_{t-1} in `prev`.
#[inline(always)]
fn learn_controllers<K: Kernel>(
    kernel: K,
    nets: &mut Nets,
    prev: &PrevWindows,
    ce: [f32; EYE_OUT],
    ca: [f32; ARM_OUT],
) {
    learn_with(kernel, nets.eye, nets.eye_units, &prev.eye, ce);
    learn_with(kernel, nets.arm, nets.arm_units, &prev.arm, ca);
}

/// The predictors' updates by `c` at their windows of s_{t-1} in `prev` (none for a frozen one).
#[inline(always)]
fn learn_predictors<K: Kernel>(kernel: K, p: &Params, nets: &mut Nets, prev: &PrevWindows, c: [f32; N_PRED]) {
    for k in 0..N_PRED {
        if !frozen(p, k) {
            learn_with(kernel, nets.pred[k], nets.pred_units, &prev.pred[k], [c[k]]);
        }
    }
}

/// Counts the finished trial, advances the protocol and resets the world.
fn end_trial(p: &Params, spec: &BlockSpec, s: &mut WorldState, m: &mut BlockMetrics) {
    if s.phase == PHASE_TRAIN {
        m.train_trials += 1;
        m.train_eaten += (s.event == EVENT_EATEN) as u32;
        m.train_fell += (s.event == EVENT_FELL) as u32;
        s.train_trials += 1;
        if s.train_trials >= spec.train_target {
            s.phase = PHASE_TEST;
            s.test_done = 0;
        }
    } else {
        m.test_trials += 1;
        m.eaten += (s.event == EVENT_EATEN) as u32;
        m.l_food += s.saw_food;
        m.l_distr += s.saw_distr;
        m.touch += s.touched;
        s.test_done += 1;
    }
    m.distr_last = 0;
    m.gaze_last = 0;
    if s.phase == PHASE_TEST && s.test_done >= spec.test_trials {
        s.phase = PHASE_TRAIN;
        s.block_done = 1;
    }
    s.trial += 1;
    world::reset(p, s);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::config::Config;
    use crate::records::{Grids, CONDITION_EXTRINSIC, CONDITION_INTRINSIC, CONDITION_PROGRESS, CONDITION_SUB_TASKS};

    #[test]
    fn the_first_test_trial_is_a_test_from_its_first_action() {
        // With test noise off, the first action of the block's first test trial is noise-free
        // and counted as a test step, although the step began in the training phase.
        let c = Config::paper();
        let mut p = c.params(CONDITION_INTRINSIC, 2);
        p.agent.test_noise = 0.0;
        let spec = BlockSpec { train_target: 1, test_trials: 1 };
        let mut s = init_world(&p);
        let mut w = vec![0.0f32; c.grids.weights_per_world()];
        let mut nets = Nets::split(&c.grids, &mut w);
        let mut prev = PrevWindows::of(&p, &c.grids, &s);
        let mut m = BlockMetrics::default();
        while s.phase == PHASE_TRAIN {
            step(Block { p: &p, g: &c.grids, spec: &spec }, &mut s, &mut nets, &mut prev, &mut m);
        }
        assert_eq!((m.train_trials, m.test_steps, s.step), (1, 1, 1));
        assert!(m.train_steps <= p.world.max_steps, "{m:?}");
        assert_eq!((s.eye_on, [s.arm_on[0], s.arm_on[1]]), (s.eye_o, [s.arm_o[0], s.arm_o[1]]), "noise-free");
    }

    /// A world one step into a trial whose last action left the eye on the distractor, with
    /// every previous input on a preferred value (activation exactly 1 at one unit per grid).
    fn setup(condition: u32) -> (Params, Grids, WorldState, Vec<f32>) {
        let c = Config::paper();
        let p = c.params(condition, 5);
        let mut s = init_world(&p);
        s.eye = [0.0, 4.0];
        s.food = [3.0, 5.5];
        s.joints = [90.0, 90.0];
        s.has_prev = 1;
        s.event = EVENT_NONE;
        s.grasp = 0;
        s.eye_in = [0.0, 0.0, 0.0, 0.0];
        s.arm_in = [90.0, 90.0, 0.0, 0.0];
        s.touch_in = 0;
        s.pred_in = [0.0; 12];
        s.eye_o = [0.5, 0.5];
        s.eye_on = [0.6, 0.45];
        s.arm_o = [0.5, 0.5, 0.5];
        s.arm_on = [0.7, 0.3, 0.55];
        s.value = [0.0, 0.0];
        s.pred = [0.0, 0.3, 0.0];
        let w = vec![0.0f32; c.grids.weights_per_world()];
        (p, c.grids, s, w)
    }

    fn one_step(p: &Params, g: &Grids, s: &mut WorldState, w: &mut [f32]) {
        let spec = BlockSpec { train_target: 1000, test_trials: 0 };
        let mut nets = Nets::split(g, w);
        let mut prev = PrevWindows::of(p, g, s);
        let mut m = BlockMetrics::default();
        step(Block { p, g, spec: &spec }, s, &mut nets, &mut prev, &mut m);
        assert_eq!(m.train_steps, 1);
    }

    fn near(a: f32, b: f32) -> bool {
        (a - b).abs() <= 1e-6 * b.abs().max(1e-3)
    }

    /// The units at the preferred value nearest 0 (or 90 degrees): index 3 of 7, 17 of 35.
    const EYE_UNIT: usize = 3 * 7 + 3;
    const ARM_UNIT: usize = ((3 * 7 + 3) * 7 + 3) * 7 + 3;
    const PRED_UNIT: usize = 17 * 35 + 17;

    #[test]
    fn hand_computed_td_updates_sub_tasks() {
        let (p, g, mut s, mut w) = setup(CONDITION_SUB_TASKS);
        one_step(&p, &g, &mut s, &mut w);
        // R = A_fd = 1 (sub-tasks); V = 0 everywhere, so delta = 1 for both critics.
        let eye = &w[..g.eye_len()];
        assert!(near(eye[EYE_UNIT * 3 + 2], 0.02), "critic: eta_c * delta * a = 0.02, got {}", eye[EYE_UNIT * 3 + 2]);
        assert!(near(eye[EYE_UNIT * 3], 0.2 * 0.1 * 0.25), "eye actor x: eta_a delta (on - o) o (1 - o)");
        assert!(near(eye[EYE_UNIT * 3 + 1], 0.2 * -0.05 * 0.25), "eye actor y");
        assert!(near(eye[g.eye_units() * 3 + 2], 0.02), "critic bias");
        // The distractor grid (second eye grid) saw the same input: same change there.
        assert!(near(eye[(98 + EYE_UNIT) * 3 + 2], 0.02));
        let arm = &w[g.arm_offset()..g.arm_offset() + g.arm_len()];
        assert!(near(arm[ARM_UNIT * 4], 0.2 * 0.2 * 0.25), "joint alpha");
        assert!(near(arm[ARM_UNIT * 4 + 1], 0.2 * -0.2 * 0.25), "joint beta");
        assert!(near(arm[ARM_UNIT * 4 + 2], 0.2 * 0.05 * 0.25), "grasp uses its noisy activation");
        assert!(near(arm[ARM_UNIT * 4 + 3], 0.02), "arm critic");
        // Distractor predictor: delta_p = A + gamma_p O(t) - O(t-1) = 1 + 0.7 * 0.5 - 0.3.
        let pd = &w[g.pred_offset(PRED_DISTR)..g.pred_offset(PRED_DISTR) + g.pred_len()];
        let want = 0.00008 * (1.0 + 0.7 * 0.5 - 0.3);
        assert!(near(pd[PRED_UNIT], want) && near(pd[1225 + PRED_UNIT], want), "{} vs {want}", pd[PRED_UNIT]);
        // Food predictor: nothing foveated, delta_p = 0 + 0.7 * 0.5 - 0.
        let pf = &w[g.pred_offset(PRED_FOOD)..g.pred_offset(PRED_FOOD) + g.pred_len()];
        assert!(near(pf[PRED_UNIT], 0.00008 * 0.35));
        // Units far from every input were not touched.
        assert_eq!(arm[0], 0.0);
        assert_eq!(eye[0], 0.0);
    }

    #[test]
    fn hand_computed_critic_update_intrinsic_and_extrinsic() {
        // Intrinsic: R = max(0, 1 - 0.3) = 0.7 for the predicted-at-0.3 distractor.
        let (p, g, mut s, mut w) = setup(CONDITION_INTRINSIC);
        one_step(&p, &g, &mut s, &mut w);
        assert!(near(w[EYE_UNIT * 3 + 2], 0.02 * 0.7), "{}", w[EYE_UNIT * 3 + 2]);
        // Extrinsic: nothing was eaten, R = 0 and V = 0: the controllers do not change.
        let (p, g, mut s, mut w) = setup(CONDITION_EXTRINSIC);
        one_step(&p, &g, &mut s, &mut w);
        assert!(w[..g.pred_offset(0)].iter().all(|&x| x == 0.0));
        // The predictors learn in every condition.
        assert!(w[g.pred_offset(PRED_DISTR) + PRED_UNIT] > 0.0);
    }

    #[test]
    fn a_test_step_on_the_distractor_counts_a_fixation_and_its_prediction() {
        // One test step of `setup`'s world (the distractor on the fovea, predicted at 0.3),
        // the last sensed test step having been off it (`last` 0) or on it (1).
        let run = |last: u32, flicker: f32| {
            let (mut p, g, mut s, mut w) = setup(CONDITION_INTRINSIC);
            p.world.distractor_flicker = flicker;
            s.phase = PHASE_TEST;
            let spec = BlockSpec { train_target: 0, test_trials: 10 };
            let mut nets = Nets::split(&g, &mut w);
            let mut prev = PrevWindows::of(&p, &g, &s);
            let mut m = BlockMetrics { distr_last: last, gaze_last: last, ..Default::default() };
            step(Block { p: &p, g: &g, spec: &spec }, &mut s, &mut nets, &mut prev, &mut m);
            assert_eq!(m.test_steps, 1);
            let gaze =
                (m.gaze_arrivals, m.gaze_steps, m.arrival_steps, m.arrival_predicted, m.held_steps, m.held_predicted);
            ((m.distr_fixations, m.distr_steps, m.distr_predicted, m.distr_last), gaze, m.gaze_last)
        };
        assert_eq!(run(0, 0.0), ((1, 1, 0.3, 1), (1, 1, 1, 0.3, 0, 0.0), 1), "comes onto the fovea");
        assert_eq!(run(1, 0.0), ((0, 1, 0.3, 1), (0, 1, 0, 0.0, 1, 0.3), 1), "stays on it: no new fixation");
        // Hidden: off the sensor, but the eye is there (a held gaze, or an arrival unseen).
        assert_eq!(run(1, 1.0), ((0, 0, 0.0, 0), (0, 1, 0, 0.0, 0, 0.0), 1), "hidden, held");
        assert_eq!(run(0, 1.0), ((0, 0, 0.0, 0), (1, 1, 0, 0.0, 0, 0.0), 1), "hidden, arrived");
    }

    #[test]
    fn every_test_trial_that_saw_the_distractor_counts_a_fixation_of_it() {
        // L-Distr and the fixations are counted at the same sensed states: a trial in L-Distr
        // has at least one arrival, and an arrival is a step with the distractor on.
        let c = Config::paper();
        for (seed, flicker) in [(1, 0.0), (2, 0.5), (3, 0.9)] {
            let mut p = c.params(CONDITION_INTRINSIC, seed);
            p.world.distractor_flicker = flicker;
            let spec = BlockSpec { train_target: 200, test_trials: 50 };
            let mut s = init_world(&p);
            let mut w = vec![0.0f32; c.grids.weights_per_world()];
            init_weights(&p, &mut w);
            let mut m = BlockMetrics::default();
            run_block(WorldBlock { at: Block { p: &p, g: &c.grids, spec: &spec }, s: &mut s, w: &mut w, m: &mut m });
            assert_eq!(m.test_trials, 50);
            assert!(m.distr_fixations >= m.l_distr && m.l_distr > 0, "seed {seed}: {m:?}");
            assert!(m.distr_steps + m.test_trials >= m.distr_fixations, "{m:?}");
            assert_eq!((m.distr_last, m.gaze_last), (0, 0), "reset at the trial's end");
            // Seen steps are gaze steps, each an arrival or a held one; without flicker the
            // sensor is the gaze, so arrivals are fixations.
            assert_eq!(m.arrival_steps + m.held_steps, m.distr_steps, "{m:?}");
            assert!(m.gaze_steps >= m.distr_steps && m.gaze_arrivals > 0, "{m:?}");
            assert!(m.arrival_steps <= m.gaze_arrivals && m.gaze_steps + m.test_trials >= m.gaze_arrivals, "{m:?}");
            if flicker == 0.0 {
                assert_eq!((m.gaze_arrivals, m.gaze_steps), (m.distr_fixations, m.distr_steps), "{m:?}");
            } else {
                assert!(m.gaze_steps > m.distr_steps, "flicker {flicker} hid some gaze steps: {m:?}");
            }
            let close = (m.arrival_predicted + m.held_predicted - m.distr_predicted).abs() <= 1e-3 * m.distr_predicted;
            assert!(close, "{m:?}");
            let mean = m.distr_predicted / m.distr_steps as f32;
            assert!(mean > 0.0 && mean < 1.0, "a sigmoid's mean: {mean}");
        }
    }

    #[test]
    fn the_distractor_gain_scales_what_the_distractor_pays() {
        // Intrinsic: R = 4 * max(0, 1 - 0.3) = 2.8; the gain 1 is the paper's signal exactly.
        for (gain, r) in [(4.0, 2.8f32), (1.0, 0.7)] {
            let (mut p, g, mut s, mut w) = setup(CONDITION_INTRINSIC);
            // `learning.distractor_gain` reaches the step as the distractor's gain in the terms.
            p.terms = p.terms.with_distractor_gain(gain);
            one_step(&p, &g, &mut s, &mut w);
            assert!(near(w[EYE_UNIT * 3 + 2], 0.02 * r), "gain {gain}: {}", w[EYE_UNIT * 3 + 2]);
        }
    }

    #[test]
    fn hand_computed_progress_update_and_a_hidden_distractor() {
        // Progress: the foveated distractor pays its learning progress,
        // (0.4 - 0.3) / (0.4 + progress_floor 0.05) = 0.2222, and its error 1 - O(t-1) = 0.7
        // enters the averages.
        let (p, g, mut s, mut w) = setup(CONDITION_PROGRESS);
        (s.fired, s.error_fast, s.error_slow) = ([0, 100, 0], [0.0, 0.3, 0.0], [0.0, 0.4, 0.0]);
        one_step(&p, &g, &mut s, &mut w);
        assert!(near(w[EYE_UNIT * 3 + 2], 0.02 * (0.1 / 0.45)), "{}", w[EYE_UNIT * 3 + 2]);
        assert_eq!(s.fired, [0, 101, 0]);
        assert_eq!(s.error_fast[1], 0.3 + (0.7 - 0.3) / 101.0);
        assert_eq!(s.error_slow[1], 0.4 + (0.7 - 0.4) / 101.0);
        // The distractor unseen (flicker 1): no sensor fires, nothing is paid or averaged.
        let (mut p, g, mut s, mut w) = setup(CONDITION_PROGRESS);
        p.world.distractor_flicker = 1.0;
        (s.fired, s.error_fast, s.error_slow) = ([0, 100, 0], [0.0, 0.3, 0.0], [0.0, 0.4, 0.0]);
        one_step(&p, &g, &mut s, &mut w);
        assert_eq!(w[EYE_UNIT * 3 + 2], 0.0);
        assert_eq!((s.fired, s.error_fast[1]), ([0, 100, 0], 0.3));
        // Intrinsic, unseen: nothing to pay either; the distractor predictor learns A = 0.
        let (mut p, g, mut s, mut w) = setup(CONDITION_INTRINSIC);
        p.world.distractor_flicker = 1.0;
        one_step(&p, &g, &mut s, &mut w);
        assert_eq!(w[EYE_UNIT * 3 + 2], 0.0);
        let pd = w[g.pred_offset(PRED_DISTR) + PRED_UNIT];
        assert!(near(pd, 0.00008 * (0.7 * 0.5 - 0.3)), "{pd}");
    }

    #[test]
    fn a_block_that_leaves_each_steps_predictors_to_the_next_gives_the_bits_of_whole_steps() {
        // `run_block` runs a step's predictors inside the next step (`advance`); `step` runs
        // them at once. The same world through the same block both ways: every bit the same.
        let c = Config::paper();
        let g = c.grids;
        let bits = |s: &WorldState, w: &[f32], m: &BlockMetrics| {
            let w: Vec<u32> = w.iter().map(|x| x.to_bits()).collect();
            (bytemuck::bytes_of(s).to_vec(), w, bytemuck::bytes_of(m).to_vec())
        };
        for (condition, seed) in [(CONDITION_INTRINSIC, 3), (CONDITION_SUB_TASKS, 4), (CONDITION_PROGRESS, 5)] {
            let mut p = c.params(condition, seed);
            p.agent.init_weights = 0.01;
            let spec = BlockSpec { train_target: 40, test_trials: 5 };
            let at = Block { p: &p, g: &g, spec: &spec };
            let fresh = || {
                let mut w = vec![0.0f32; g.weights_per_world()];
                init_weights(&p, &mut w);
                (init_world(&p), w, BlockMetrics::default())
            };
            let (mut s, mut w, mut m) = fresh();
            run_block(WorldBlock { at, s: &mut s, w: &mut w, m: &mut m });
            let (mut s2, mut w2, mut m2) = fresh();
            {
                let mut nets = Nets::split(&g, &mut w2);
                let mut prev = PrevWindows::of(&p, &g, &s2);
                while s2.block_done == 0 {
                    step(at, &mut s2, &mut nets, &mut prev, &mut m2);
                    assert_eq!(prev.pending, None);
                }
            }
            assert!(m.train_steps > 200 && m.test_steps > 10, "{m:?}");
            assert!(bits(&s, &w, &m) == bits(&s2, &w2, &m2), "condition {condition}");
        }
    }

    #[test]
    fn cached_windows_equal_recomputed_ones() {
        let c = Config::paper();
        let p = c.params(CONDITION_INTRINSIC, 9);
        let g = c.grids;
        let mut s = init_world(&p);
        let mut w = vec![0.0f32; g.weights_per_world()];
        let mut nets = Nets::split(&g, &mut w);
        let mut prev = PrevWindows::of(&p, &g, &s);
        let mut m = BlockMetrics::default();
        let spec = BlockSpec { train_target: 50, test_trials: 5 };
        for _ in 0..3000 {
            step(Block { p: &p, g: &g, spec: &spec }, &mut s, &mut nets, &mut prev, &mut m);
            if s.has_prev == 1 {
                let again = PrevWindows::of(&p, &g, &s);
                assert_eq!((prev.eye, prev.arm, prev.pred), (again.eye, again.arm, again.pred));
            }
            if s.block_done == 1 {
                break;
            }
            // The hand kept from the last motion is the one the state's joints give, and the
            // next step finds it kept (the block's last step ends in a reset, which moves
            // the joints, and keeps none).
            let kept = prev.hand.at(s.joints, || [f32::NAN; 2]);
            let hand = crate::model::geometry::hand_position(&p.world, s.joints);
            assert_eq!(kept.map(f32::to_bits), hand.map(f32::to_bits), "step {}", s.step);
        }
        assert_eq!((m.train_trials, m.test_trials), (50, 5));
        assert!(m.train_steps > 50 && m.test_steps > 5);
    }

    /// `setup`'s intrinsic world (the distractor seen, predicted at 0.3, so it pays 0.7) after
    /// `done` training trials, the eye arrived on the distractor (off it at the step before:
    /// the distractor 3 units to the side on the retina) or held there; returns R_t, read from
    /// the eye critic's update (0.02 R at the unit of the food grid's input, which the two
    /// cases share), and the weights.
    fn clamped(arrived: bool, done: u32, arrival_from: u32, held_from: u32) -> (f32, Vec<f32>) {
        let (mut p, g, mut s, mut w) = setup(CONDITION_INTRINSIC);
        (p.learning.arrival_pay_from, p.learning.held_pay_from) = (arrival_from, held_from);
        s.train_trials = done;
        if arrived {
            s.eye_in[2] = 3.0;
        }
        one_step(&p, &g, &mut s, &mut w);
        (w[EYE_UNIT * 3 + 2] / 0.02, w)
    }

    #[test]
    fn the_arrival_clamp_pays_nothing_at_arrivals_from_its_onset_and_leaves_held_steps() {
        let r = |arrived, done, a, h| clamped(arrived, done, a, h).0;
        // Off: both pay 0.7.
        let paid = r(true, 500, 0, 0);
        assert!(near(paid, 0.7) && r(false, 500, 0, 0) == paid, "{paid}");
        // From trial 20: an arrival at 20 done trials or more pays 0, before it 0.7; held
        // steps pay 0.7 throughout.
        assert_eq!((r(true, 20, 20, 0), r(true, 500, 20, 0), r(true, 19, 20, 0)), (0.0, 0.0, paid));
        assert_eq!((r(false, 20, 20, 0), r(false, 500, 20, 0)), (paid, paid));
        // The control: held steps pay 0 from its onset, arrivals 0.7.
        assert_eq!((r(false, 20, 0, 20), r(false, 19, 0, 20), r(true, 20, 0, 20)), (0.0, paid, paid));
        // What is clamped is the pay, not the prediction: the distractor predictor learns as
        // unclamped (delta_p = 1 + 0.7 * 0.5 - 0.3 at the held step's windows).
        let (g, pd) = (Config::paper().grids, |w: &[f32], g: &Grids| w[g.pred_offset(PRED_DISTR) + PRED_UNIT]);
        let (clamped_w, open_w) = (clamped(false, 20, 0, 20).1, clamped(false, 20, 0, 0).1);
        assert_eq!(pd(&clamped_w, &g), pd(&open_w, &g));
        assert!(near(pd(&open_w, &g), 0.00008 * (1.0 + 0.7 * 0.5 - 0.3)));
    }

    /// A world of intrinsic at flicker 0.5 through one block of `trials` training trials and
    /// 10 test trials, from weights drawn at random (so that the frozen ones are not zero).
    fn block_of(p: &Params, trials: u32) -> (WorldState, Vec<f32>, Vec<f32>, BlockMetrics) {
        let g = Config::paper().grids;
        let spec = BlockSpec { train_target: trials, test_trials: 10 };
        let mut s = init_world(p);
        let mut w = vec![0.0f32; g.weights_per_world()];
        init_weights(p, &mut w);
        let first = w.clone();
        let mut m = BlockMetrics::default();
        run_block(WorldBlock { at: Block { p, g: &g, spec: &spec }, s: &mut s, w: &mut w, m: &mut m });
        (s, first, w, m)
    }

    fn causal_world() -> Params {
        let mut p = Config::paper().params(CONDITION_INTRINSIC, 60001);
        p.world.distractor_flicker = 0.5;
        p.learning.Re = 5.0;
        p.agent.init_weights = 0.01;
        p
    }

    #[test]
    fn a_frozen_distractor_predictor_keeps_its_weights_and_the_others_learn() {
        let g = Config::paper().grids;
        let (at, len) = (g.pred_offset(PRED_DISTR), g.pred_len());
        let mut p = causal_world();
        p.learning.distractor_predictor = DistractorPredictor::FROZEN;
        let (_, first, w, m) = block_of(&p, 150);
        assert!(m.train_steps > 1000 && m.l_distr + m.distr_steps > 0, "{m:?}");
        assert_eq!(&w[at..at + len], &first[at..at + len], "after {} training steps", m.train_steps);
        let changed = |a: &[f32], b: &[f32]| a.iter().zip(b).filter(|(x, y)| x != y).count();
        assert!(changed(&w[..at], &first[..at]) > 100 && changed(&w[at + len..], &first[at + len..]) > 100);
        // Pretrained learns as learned does: only where its weights come from differs.
        p.learning.distractor_predictor = DistractorPredictor::PRETRAINED;
        let (_, first, w, _) = block_of(&p, 150);
        assert!(changed(&w[at..at + len], &first[at..at + len]) > 100);
        assert_eq!(block_of(&p, 150).2, block_of(&causal_world(), 150).2);
    }

    #[test]
    fn the_causal_options_off_or_not_yet_on_change_no_bit() {
        // Onsets the block does not reach, and the predictor `learned`, step as the options
        // off; every field of the state, every weight and every measure the same bits.
        let base = block_of(&causal_world(), 150);
        let mut p = causal_world();
        (p.learning.arrival_pay_from, p.learning.held_pay_from) = (151, 151);
        let late = block_of(&p, 150);
        let bits = |(s, _, w, m): &(WorldState, Vec<f32>, Vec<f32>, BlockMetrics)| {
            (
                bytemuck::bytes_of(s).to_vec(),
                w.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
                bytemuck::bytes_of(m).to_vec(),
            )
        };
        assert_eq!(bits(&late), bits(&base));
        // Reached, they change it: the clamps act in this block.
        for (a, h) in [(1, 0), (0, 1)] {
            (p.learning.arrival_pay_from, p.learning.held_pay_from) = (a, h);
            assert_ne!(bits(&block_of(&p, 150)).1, bits(&base).1, "arrival {a}, held {h}");
        }
    }
}
