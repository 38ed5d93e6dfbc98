//! The simulated world (paper §2.1 and §3, docs/model.md §1, §4, §5): what the robot senses,
//! where a trial starts, and what an action does. Mirrored in `shaders/world.wgsl`.

use super::geometry::{disc_overlaps_square, discs_overlap, hand_position, hand_position_with, on_table};
use super::kernel::{Kernel, Portable};
use super::rng::{draw, uniform, unit, STREAM_FLICKER, STREAM_RESET, STREAM_RESET_ARM};
use crate::records::{Params, WorldParams, WorldState, EVENT_EATEN, EVENT_FELL, EVENT_NONE, EVENT_TIMEOUT};

/// A redraw loop must end on the GPU too; a valid placement is found within a few draws
/// (the objects and the fovea cover under 10% of the table).
pub const MAX_RESET_ATTEMPTS: u32 = 64;

/// What the robot senses in a state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Senses {
    /// Food, distractor and hand relative to the eye, clamped to the retina.
    pub food: [f32; 2],
    pub distr: [f32; 2],
    pub hand_rel: [f32; 2],
    /// The hand in world coordinates.
    pub hand: [f32; 2],
    pub fovea_food: bool,
    pub fovea_distr: bool,
    pub touch: bool,
    /// The distractor on the fovea whether or not it is seen: the eye's gaze, which the
    /// flicker does not hide (`fovea_distr` is this while the distractor is seen).
    pub gaze_distr: bool,
}

fn on_retina(w: &WorldParams, obj: [f32; 2], eye: [f32; 2]) -> [f32; 2] {
    let r = 0.5 * w.retina;
    [(obj[0] - eye[0]).clamp(-r, r), (obj[1] - eye[1]).clamp(-r, r)]
}

pub fn sense(w: &WorldParams, s: &WorldState) -> Senses {
    sense_with(Portable, w, s)
}

/// `sense` with the hand position of `k` (`Kernel::sin_cos`).
#[inline(always)]
pub fn sense_with<K: Kernel>(k: K, w: &WorldParams, s: &WorldState) -> Senses {
    sense_at(w, s, hand_position_with(k, w, s.joints))
}

/// `sense` with the hand at `hand`, which must be `hand_position` of `s.joints`.
#[inline(always)]
fn sense_at(w: &WorldParams, s: &WorldState, hand: [f32; 2]) -> Senses {
    let distr = [w.distractor_x, w.distractor_y];
    let gaze_distr = disc_overlaps_square(distr, w.distractor_diameter, s.eye, w.fovea);
    Senses {
        food: on_retina(w, s.food, s.eye),
        distr: on_retina(w, distr, s.eye),
        hand_rel: on_retina(w, hand, s.eye),
        hand,
        fovea_food: disc_overlaps_square(s.food, w.food_diameter, s.eye, w.fovea),
        fovea_distr: gaze_distr,
        touch: discs_overlap(hand, w.hand_diameter, s.food, w.food_diameter),
        gaze_distr,
    }
}

/// Whether the distractor is hidden at this step of this trial (`world.distractor_flicker`,
/// beyond the paper): a draw of its own stream, keyed like every other, so that it is
/// independent of everything the predictors see. Off (0) draws nothing.
pub fn distractor_hidden(p: &Params, s: &WorldState) -> bool {
    let f = p.world.distractor_flicker;
    f > 0.0 && unit(draw(p.seed, s.trial, s.step, STREAM_FLICKER)[0]) < f
}

/// What the robot senses at this step: `sense`, with the distractor's fovea sensor off while
/// it flickers out. The distractor stays where it is: its retina position, the resets and
/// the food task do not change.
pub fn observe(p: &Params, s: &WorldState) -> Senses {
    observe_with(Portable, p, s)
}

/// `observe` with the hand position of `k`.
#[inline(always)]
pub fn observe_with<K: Kernel>(k: K, p: &Params, s: &WorldState) -> Senses {
    observe_at(p, s, hand_position_with(k, &p.world, s.joints))
}

/// `observe` with the hand at `hand`, which must be the kernel's `hand_position` of
/// `s.joints` (the step keeps it from the motion that set them: `block::HandAt`).
#[inline(always)]
pub fn observe_at(p: &Params, s: &WorldState, hand: [f32; 2]) -> Senses {
    let mut sen = sense_at(&p.world, s, hand);
    sen.fovea_distr &= !distractor_hidden(p, s);
    sen
}

/// Places food, eye and hand for the trial `s.trial` (docs/model.md §4): food and eye uniform on
/// the table, joints uniform in their range, redrawn until the food is clear of the
/// distractor, the fovea sees neither object and the hand does not touch the food.
/// Returns the number of draws it took.
pub fn reset(p: &Params, s: &mut WorldState) -> u32 {
    let w = &p.world;
    let distr = [w.distractor_x, w.distractor_y];
    let mut attempt = 0;
    loop {
        let r = draw(p.seed, s.trial, attempt, STREAM_RESET);
        let q = draw(p.seed, s.trial, attempt, STREAM_RESET_ARM);
        s.food = [uniform(r[0], w.table_x_min, w.table_x_max), uniform(r[1], w.table_y_min, w.table_y_max)];
        s.eye = [uniform(r[2], w.table_x_min, w.table_x_max), uniform(r[3], w.table_y_min, w.table_y_max)];
        s.joints = [uniform(q[0], w.joint_min, w.joint_max), uniform(q[1], w.joint_min, w.joint_max)];
        let hand = hand_position(w, s.joints);
        let clear = !discs_overlap(s.food, w.food_diameter, distr, w.distractor_diameter)
            && !disc_overlaps_square(s.food, w.food_diameter, s.eye, w.fovea)
            && !disc_overlaps_square(distr, w.distractor_diameter, s.eye, w.fovea)
            && !discs_overlap(hand, w.hand_diameter, s.food, w.food_diameter);
        attempt += 1;
        if clear || attempt == MAX_RESET_ATTEMPTS {
            break;
        }
    }
    s.held = 0;
    s.step = 0;
    s.has_prev = 0;
    s.event = EVENT_NONE;
    s.grasp = 0;
    s.saw_food = 0;
    s.saw_distr = 0;
    s.touched = 0;
    attempt
}

/// The programmed effect of an action (docs/model.md §1): what the predictors are told.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Motion {
    /// Commanded eye displacement.
    pub eye: [f32; 2],
    /// Joint angles after the change, clamped to their range.
    pub joints: [f32; 2],
    /// Change of the hand's position caused by the clamped joint changes.
    pub hand: [f32; 2],
    /// The hand's position at `joints`.
    pub hand_at: [f32; 2],
}

/// What an eye displacement and joint changes (degrees) will do from the sensed state.
pub fn plan(w: &WorldParams, s: &WorldState, sen: &Senses, eye_move: [f32; 2], joint_move: [f32; 2]) -> Motion {
    plan_with(Portable, w, s, sen, eye_move, joint_move)
}

/// `plan` with the hand position of `k`.
#[inline(always)]
pub fn plan_with<K: Kernel>(
    k: K,
    w: &WorldParams,
    s: &WorldState,
    sen: &Senses,
    eye_move: [f32; 2],
    joint_move: [f32; 2],
) -> Motion {
    let joints = [
        (s.joints[0] + joint_move[0]).clamp(w.joint_min, w.joint_max),
        (s.joints[1] + joint_move[1]).clamp(w.joint_min, w.joint_max),
    ];
    let hand = hand_position_with(k, w, joints);
    Motion { eye: eye_move, joints, hand: [hand[0] - sen.hand[0], hand[1] - sen.hand[1]], hand_at: hand }
}

/// Applies a planned motion and the grasp command, then checks eating, falling and the
/// time-out, in that order of precedence. Sets `s.event`.
#[inline(always)]
pub fn apply(w: &WorldParams, s: &mut WorldState, sen: &Senses, m: &Motion, grasp: bool) {
    s.eye = [
        (s.eye[0] + m.eye[0]).clamp(w.table_x_min, w.table_x_max),
        (s.eye[1] + m.eye[1]).clamp(w.table_y_min, w.table_y_max),
    ];
    s.joints = m.joints;
    // Grasping while touching holds the food, which then moves with the hand; grasp off
    // releases it where it is.
    s.held = (grasp && sen.touch) as u32;
    if s.held == 1 {
        s.food = [s.food[0] + m.hand[0], s.food[1] + m.hand[1]];
    }
    s.grasp = grasp as u32;
    s.step += 1;
    let (mx, my) = (s.food[0] - w.mouth_x, s.food[1] - w.mouth_y);
    s.event = if s.held == 1 && mx * mx + my * my < w.eat_radius * w.eat_radius {
        EVENT_EATEN
    } else if s.held == 0 && !on_table(w, s.food) {
        EVENT_FELL
    } else if s.step >= w.max_steps {
        EVENT_TIMEOUT
    } else {
        EVENT_NONE
    };
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::paper;
    use crate::records::{WorldState, CONDITION_INTRINSIC};
    use bytemuck::Zeroable;

    fn act(w: &WorldParams, s: &mut WorldState, eye: [f32; 2], joints: [f32; 2], grasp: bool) -> Motion {
        let sen = sense(w, s);
        let m = plan(w, s, &sen, eye, joints);
        apply(w, s, &sen, &m, grasp);
        m
    }

    fn params() -> Params {
        paper::params(CONDITION_INTRINSIC, 3)
    }

    /// A state with the food on the hand at joint angles (90, 90): hand at (-2.5, 4), food 0.25 above it.
    fn touching() -> (Params, WorldState) {
        let p = params();
        let mut s = WorldState::zeroed();
        s.joints = [90.0, 90.0];
        s.food = [-2.5, 4.25];
        s.eye = [2.0, 3.0];
        (p, s)
    }

    #[test]
    fn reset_places_without_overlaps() {
        let p = params();
        let w = &p.world;
        let mut s = WorldState::zeroed();
        for trial in 0..5000 {
            s.trial = trial;
            let attempts = reset(&p, &mut s);
            assert!(attempts < MAX_RESET_ATTEMPTS, "trial {trial} found no placement");
            assert!(on_table(w, s.food) && on_table(w, s.eye));
            let sen = sense(w, &s);
            assert!(!sen.fovea_food && !sen.fovea_distr && !sen.touch, "trial {trial}: {sen:?}");
            assert!(!discs_overlap(s.food, w.food_diameter, [w.distractor_x, w.distractor_y], w.distractor_diameter));
            assert!(s.joints.iter().all(|j| (w.joint_min..=w.joint_max).contains(j)));
        }
    }

    #[test]
    fn senses_fovea_and_touch() {
        let (p, mut s) = touching();
        let sen = sense(&p.world, &s);
        assert!(sen.touch && !sen.fovea_food);
        s.eye = [-2.5 + 0.6, 4.25]; // food disc (r 0.15) reaches the fovea edge at 0.5
        assert!(sense(&p.world, &s).fovea_food);
        s.eye = [0.0, 4.0 + 0.69]; // distractor r 0.2: overlap below 0.7
        assert!(sense(&p.world, &s).fovea_distr);
        s.eye = [0.0, 4.0 + 0.71];
        assert!(!sense(&p.world, &s).fovea_distr);
        // Retina positions are relative to the eye and clamped to half the retina.
        s.eye = [3.5, 6.0];
        let sen = sense(&p.world, &s);
        assert_eq!(sen.distr, [-3.5, -2.0]);
        assert_eq!(sen.food, [-6.0, -1.75]);
        let near = |a: [f32; 2], b: [f32; 2]| (a[0] - b[0]).abs() < 1e-5 && (a[1] - b[1]).abs() < 1e-5;
        assert!(near(sen.hand_rel, [-6.0, -2.0]), "{:?}", sen.hand_rel);
        s.eye = [3.5, 2.0];
        s.joints = [0.0, 0.0]; // hand at (9.5, 0)
        assert!(near(sense(&p.world, &s).hand_rel, [6.0, -2.0]));
    }

    #[test]
    fn flicker_off_senses_as_the_paper_and_on_hides_the_distractor_at_its_rate() {
        let (mut p, mut s) = touching();
        s.eye = [0.0, 4.0]; // on the distractor
        let seen = sense(&p.world, &s);
        assert!(seen.fovea_distr);
        // Off: the same senses at every step and trial.
        for trial in 0..200 {
            for step in 0..40 {
                (s.trial, s.step) = (trial, step);
                assert_eq!(observe(&p, &s), seen);
            }
        }
        for f in [0.25f32, 0.5, 1.0] {
            p.world.distractor_flicker = f;
            let (mut hidden, mut n) = (0u32, 0u32);
            for trial in 0..500 {
                for step in 0..40 {
                    (s.trial, s.step) = (trial, step);
                    let o = observe(&p, &s);
                    // Only the distractor's fovea sensor changes.
                    assert_eq!(Senses { fovea_distr: true, ..o }, seen);
                    assert_eq!(o.fovea_distr, !distractor_hidden(&p, &s));
                    hidden += !o.fovea_distr as u32;
                    n += 1;
                }
            }
            // 20,000 draws: the rate within 4 standard deviations (at most 0.014).
            let rate = hidden as f64 / n as f64;
            let sd = (f as f64 * (1.0 - f as f64) / n as f64).sqrt();
            assert!((rate - f as f64).abs() <= 4.0 * sd, "flicker {f}: hidden at {rate}");
        }
        // A hidden distractor off the fovea stays unseen; the draw is the key's, not the state's.
        s.eye = [2.0, 3.0];
        assert!(!observe(&p, &s).fovea_distr);
        p.world.distractor_flicker = 0.5;
        s.eye = [0.0, 4.0];
        let at = |s: &WorldState| distractor_hidden(&p, s);
        let mut moved = s;
        moved.eye = [0.1, 4.1];
        moved.food = [1.0, 3.0];
        assert!((0..100).all(|t| {
            s.trial = t;
            moved.trial = t;
            at(&s) == at(&moved)
        }));
    }

    #[test]
    fn grasp_holds_and_carries_then_release_drops() {
        let (p, mut s) = touching();
        let w = &p.world;
        act(w, &mut s, [0.0, 0.0], [0.0, -10.0], true);
        assert_eq!(s.held, 1);
        let hand = hand_position(w, s.joints);
        assert!(
            (s.food[0] - hand[0]).abs() < 1e-5 && (s.food[1] - (hand[1] + 0.25)).abs() < 1e-5,
            "food moves with the hand"
        );
        assert_eq!(s.event, EVENT_NONE);
        let before = s.food;
        act(w, &mut s, [0.0, 0.0], [5.0, 5.0], false);
        assert_eq!(s.held, 0);
        assert_eq!(s.food, before, "released where it is");
        // Grasping without touch holds nothing.
        s.food = [3.0, 5.0];
        act(w, &mut s, [0.0, 0.0], [0.0, 0.0], true);
        assert_eq!(s.held, 0);
    }

    #[test]
    fn eating_falling_and_timeout() {
        let p = params();
        let w = &p.world;
        // Fold the arm so the hand comes near the mouth (0, 0) while holding the food.
        let mut s = WorldState::zeroed();
        s.joints = [150.0, 150.0];
        let hand = hand_position(w, s.joints);
        s.food = hand;
        s.eye = [0.0, 3.0];
        let target = crate::model::geometry::inverse_kinematics(w, [0.2, 0.2]).unwrap();
        act(w, &mut s, [0.0, 0.0], [target[0] - 150.0, target[1] - 150.0], true);
        assert_eq!(s.event, EVENT_EATEN, "food at {:?}", s.food);

        // Releasing the food off the table: it falls.
        let mut s = WorldState::zeroed();
        s.joints = [150.0, 150.0];
        s.food = hand_position(w, s.joints);
        act(w, &mut s, [0.0, 0.0], [0.0, 0.0], false);
        assert_eq!(s.event, EVENT_FELL);

        // Nothing happens for max_steps steps: time-out on the last one.
        let mut s = WorldState::zeroed();
        s.joints = [90.0, 0.0];
        s.food = [2.0, 3.0];
        s.eye = [0.0, 3.0];
        for k in 1..=w.max_steps {
            act(w, &mut s, [0.0, 0.0], [0.0, 0.0], false);
            let want = if k == w.max_steps { EVENT_TIMEOUT } else { EVENT_NONE };
            assert_eq!(s.event, want, "step {k}");
        }
    }

    #[test]
    fn eye_and_joints_are_clamped() {
        let p = params();
        let w = &p.world;
        let mut s = WorldState::zeroed();
        s.eye = [0.0, 4.0];
        s.joints = [170.0, 10.0];
        s.food = [1.0, 3.0];
        let sen = sense(w, &s);
        let m = act(w, &mut s, [8.0, -8.0], [25.0, -25.0], false);
        assert_eq!(s.eye, [3.5, 2.0]);
        assert_eq!(s.joints, [180.0, 0.0]);
        assert_eq!(m.eye, [8.0, -8.0], "the predictors get the commanded eye move");
        let moved = hand_position(w, [180.0, 0.0]);
        assert!((m.hand[0] - (moved[0] - sen.hand[0])).abs() < 1e-5, "hand move after clamping");
    }
}
