//! The reinforcement signal as weighted terms (paper §2.2, docs/model.md §3): the paper's
//! conditions and `progress` are presets of the weights (`records::Terms::preset`), and the
//! learning progress the `progress` term pays (beyond the paper; docs/model.md). Mirrored in
//! `shaders/reinforcement.wgsl`.

use super::geometry::disc_overlaps_square;
use crate::records::{LearningParams, Params, WorldState};

/// The parts of R_t: the sensor sources are kept apart for the metrics (R-Food, R-Distr,
/// R-Touch).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Reinforcement {
    /// Re on eating plus the grasp cost.
    pub extrinsic: f32,
    /// Food fovea, distractor fovea, touch.
    pub sensors: [f32; 3],
}

impl Reinforcement {
    pub fn total(&self) -> f32 {
        self.extrinsic + self.sensors[0] + self.sensors[1] + self.sensors[2]
    }
}

/// Term `t` (`records::TERMS`' order) of a sensor: `a` its activation A_S, `o` its prediction
/// O_S(t-1), `lp` its learning progress, `n` its training firings before this step.
#[inline(always)]
pub fn term(t: usize, a: f32, o: f32, lp: f32, n: u32) -> f32 {
    match t {
        0 => a,                           // on
        1 => (a - o).max(0.0),            // unpredicted
        2 => (a - o).abs(),               // error
        3 => a * lp,                      // progress
        _ => a / (n as f32 + 1.0).sqrt(), // novelty
    }
}

/// `active`: the sensors A_S at t; `predicted`: the predictions O_S(t-1) made before the
/// movement; `progress`: each sensor's `learning_progress`; `fired`: each sensor's training
/// firings so far; `eaten`: the last action ate the food; `grasp`: it had grasp on.
///
/// Each sensor's sum starts from its first term of nonzero weight and the gain comes after
/// it: with the presets' weights of 1 every product is exact, so they give the bits of the
/// conditions as they were once written (one term per condition, the distractor's gain
/// after it). A weight of 0 is skipped, not multiplied: 0 · NaN would be NaN, and a sensor
/// with no term pays +0.
#[inline(always)]
pub fn signal(
    p: &Params,
    active: [bool; 3],
    predicted: [f32; 3],
    progress: [f32; 3],
    fired: [u32; 3],
    eaten: bool,
    grasp: bool,
) -> Reinforcement {
    let mut r = Reinforcement {
        extrinsic: if eaten { p.learning.Re } else { 0.0 } - if grasp { p.agent.grasp_cost } else { 0.0 },
        sensors: [0.0; 3],
    };
    let weights = p.terms.weights();
    for s in 0..3 {
        let a = active[s] as u32 as f32;
        let mut sum: Option<f32> = None;
        for (t, w) in weights.iter().enumerate() {
            if w[s] != 0.0 {
                let x = w[s] * term(t, a, predicted[s], progress[s], fired[s]);
                sum = Some(sum.map_or(x, |acc| acc + x));
            }
        }
        r.sensors[s] = sum.map_or(0.0, |x| x * p.terms.gain[s]);
    }
    r
}

/// What each term paid at one step (`records::TERMS`' order), over the sensors with their
/// gains, added to `sums`: (w_{T,S} · term_T(S)) · gain_S for each sensor in turn, from the
/// same products `signal` adds, a weight of 0 skipped as there (the `r_<term>` measures of a
/// test block, `BlockMetrics::term_pay`; `signal`'s arguments).
pub fn add_term_pay(
    p: &Params,
    active: [bool; 3],
    predicted: [f32; 3],
    progress: [f32; 3],
    fired: [u32; 3],
    sums: &mut [f32; 5],
) {
    let weights = p.terms.weights();
    for (t, sum) in sums.iter_mut().enumerate() {
        for s in 0..3 {
            if weights[t][s] != 0.0 {
                let a = active[s] as u32 as f32;
                *sum += weights[t][s] * term(t, a, predicted[s], progress[s], fired[s]) * p.terms.gain[s];
            }
        }
    }
}

/// The relative learning progress of one predictor: how far the fast running average of its
/// error lies below the slow one, `(slow - fast) / (slow + floor)`, in [0, 1). A rising error
/// pays `rising` times `(fast - slow) / (fast + floor)` (0: only a falling error pays; 1: the
/// absolute progress). Equal averages (a stationary error, or no event yet) pay 0. The floor
/// makes a sensor whose error has reached 0 stop paying: both averages then decay towards 0,
/// the fast one sooner, and without it the ratio would tend to 1, a permanent reward for the
/// sensor predicted best (docs/model.md). The difference of two close averages is exact in
/// floating point, where `1 - fast / slow` would round the ratio first.
pub fn relative_progress(fast: f32, slow: f32, rising: f32, floor: f32) -> f32 {
    if slow > fast {
        (slow - fast) / (slow + floor)
    } else if fast > slow {
        rising * ((fast - slow) / (fast + floor))
    } else {
        0.0
    }
}

/// Each sensor's learning progress from the running averages in the state.
#[inline(always)]
pub fn learning_progress(lp: &LearningParams, s: &WorldState) -> [f32; 3] {
    std::array::from_fn(|k| relative_progress(s.error_fast[k], s.error_slow[k], lp.progress_rising, lp.progress_floor))
}

/// After a training transition into a state where sensor k fired (A_k = 1): its prediction
/// error |A_k - O_k(t-1)| enters the fast and the slow running average. Each is the plain
/// mean of the first events until their count reaches its time constant, then an
/// exponential average with that time constant: both start at the first error, with no
/// initial value to choose, and are equal (no progress) for the first `progress_fast` events.
#[inline(always)]
pub fn track_errors(lp: &LearningParams, s: &mut WorldState, active: [bool; 3]) {
    for k in 0..3 {
        if active[k] {
            s.fired[k] = s.fired[k].wrapping_add(1);
            let n = s.fired[k] as f32;
            let e = (1.0 - s.pred[k]).abs();
            s.error_fast[k] += (e - s.error_fast[k]) / n.min(lp.progress_fast);
            s.error_slow[k] += (e - s.error_slow[k]) / n.min(lp.progress_slow);
        }
    }
}

/// The causal tests' clamp (beyond the paper; docs/model.md, "Causal tests of the trap"), at
/// a training step into a state with the eye's `gaze` on the distractor or not: once
/// `learning.arrival_pay_from` training trials are done, the distractor sensor pays 0 where
/// the eye has just arrived on it (off it at the step before), and once
/// `learning.held_pay_from` are, where it was held there. Both 0 (off) test nothing and leave
/// `r` as it was. The gaze at the step before comes from the distractor's place on the retina
/// then (`eye_in`): `sense` tests the same difference of positions, which the retina's clamp
/// cannot move across the fovea's edge (the retina is wider than the fovea).
#[inline(always)]
pub fn clamp_distractor_pay(p: &Params, s: &WorldState, gaze: bool, r: &mut Reinforcement) {
    let lp = &p.learning;
    if (lp.arrival_pay_from == 0 && lp.held_pay_from == 0) || !gaze {
        return;
    }
    let w = &p.world;
    let before = disc_overlaps_square([s.eye_in[2], s.eye_in[3]], w.distractor_diameter, [0.0, 0.0], w.fovea);
    let from = if before { lp.held_pay_from } else { lp.arrival_pay_from };
    if from != 0 && s.train_trials >= from {
        r.sensors[1] = 0.0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::rng::{draw, unit};
    use crate::paper;
    use crate::records::{
        CONDITION_EXTRINSIC as EX, CONDITION_INTRINSIC as IN, CONDITION_PROGRESS as PR, CONDITION_SUB_TASKS as SUB,
    };
    use bytemuck::Zeroable;

    fn p(condition: u32) -> Params {
        paper::params(condition, 1)
    }

    /// `signal` without learning progress, as the paper's conditions see it.
    fn signal(p: &Params, active: [bool; 3], predicted: [f32; 3], eaten: bool, grasp: bool) -> Reinforcement {
        super::signal(p, active, predicted, [0.0; 3], [0; 3], eaten, grasp)
    }

    #[test]
    fn extrinsic_pays_only_eating_and_grasp_cost() {
        let r = signal(&p(EX), [true, true, true], [0.0; 3], false, false);
        assert_eq!(r.total(), 0.0);
        let r = signal(&p(EX), [true, false, true], [0.2; 3], true, true);
        assert!((r.total() - (15.0 - 0.0001)).abs() < 1e-6);
        assert_eq!(r.sensors, [0.0; 3]);
    }

    #[test]
    fn sub_tasks_pays_every_activation_whatever_is_predicted() {
        let r = signal(&p(SUB), [true, false, true], [1.0, 1.0, 1.0], false, false);
        assert_eq!(r.sensors, [1.0, 0.0, 1.0]);
        let r = signal(&p(SUB), [false, true, false], [0.0; 3], true, false);
        assert_eq!(r.total(), 16.0);
    }

    #[test]
    fn the_distractor_gain_scales_the_distractors_part_only_and_one_changes_nothing() {
        for c in [SUB, IN] {
            let mut q = p(c);
            let base = signal(&q, [true, true, true], [0.25, 0.5, 0.75], true, true);
            q.terms.gain[1] = 13.0;
            let r = signal(&q, [true, true, true], [0.25, 0.5, 0.75], true, true);
            assert_eq!((r.extrinsic, r.sensors[0], r.sensors[2]), (base.extrinsic, base.sensors[0], base.sensors[2]));
            assert_eq!(r.sensors[1], 13.0 * base.sensors[1]);
            assert!(r.sensors[1] > 0.0, "condition {c}");
            q.terms.gain[1] = 1.0;
            assert_eq!(signal(&q, [true, true, true], [0.25, 0.5, 0.75], true, true), base);
        }
        let mut q = p(EX);
        q.terms.gain[1] = 13.0;
        assert_eq!(
            signal(&q, [true, true, true], [0.0; 3], false, false).sensors,
            [0.0; 3],
            "extrinsic pays no sensor"
        );
    }

    #[test]
    fn intrinsic_pays_only_the_unpredicted_part() {
        let r = signal(&p(IN), [true, true, false], [0.25, 1.2, 0.7], false, true);
        assert_eq!(r.sensors, [0.75, 0.0, 0.0]);
        assert!((r.extrinsic + 0.0001).abs() < 1e-9);
        // Never negative, whatever the prediction.
        for k in 0..100 {
            let pred = k as f32 / 50.0 - 0.5;
            let r = signal(&p(IN), [k % 2 == 0, k % 3 == 0, k % 5 == 0], [pred; 3], false, false);
            assert!(r.sensors.iter().all(|&x| x >= 0.0));
        }
    }

    #[test]
    fn the_paper_conditions_ignore_the_progress() {
        for c in [EX, SUB, IN] {
            for k in 0..50 {
                let active = [k % 2 == 0, k % 3 == 0, k % 5 == 0];
                let pred = [k as f32 / 50.0, 0.3, 0.9];
                let with = super::signal(&p(c), active, pred, [0.7, 0.2, 1.0], [0; 3], k % 7 == 0, k % 4 == 0);
                assert_eq!(with, signal(&p(c), active, pred, k % 7 == 0, k % 4 == 0), "condition {c}");
            }
        }
    }

    #[test]
    fn progress_pays_the_progress_of_the_active_sensors() {
        let r = super::signal(&p(PR), [true, false, true], [0.9, 0.1, 0.2], [0.25, 0.5, 0.0], [0; 3], true, true);
        assert_eq!(r.sensors, [0.25, 0.0, 0.0]);
        assert!((r.extrinsic - (15.0 - 0.0001)).abs() < 1e-6);
        let fl = 0.05;
        assert_eq!(relative_progress(0.3, 0.4, 0.0, fl), (0.4 - 0.3) / (0.4 + fl));
        assert_eq!(relative_progress(0.5, 0.4, 0.0, fl), 0.0, "a rising error is no progress");
        assert_eq!(relative_progress(0.0, 0.0, 1.0, fl), 0.0, "no event yet, or an error of 0");
        assert_eq!(relative_progress(0.0, 0.5, 0.0, fl), 0.5 / 0.55);
        // Absolute progress: a rising error pays too, relative to the larger average.
        assert_eq!(relative_progress(0.5, 0.4, 1.0, fl), (0.5 - 0.4) / (0.5 + fl));
        assert_eq!(relative_progress(0.5, 0.4, 0.5, fl), 0.5 * ((0.5 - 0.4) / (0.5 + fl)));
        assert_eq!(relative_progress(0.3, 0.4, 1.0, fl), relative_progress(0.3, 0.4, 0.0, fl));
        assert_eq!(relative_progress(0.4, 0.4, 1.0, fl), 0.0);
        // Far above the floor it is the ratio 1 - fast / slow; far below it, it vanishes.
        assert!((relative_progress(30.0, 40.0, 0.0, fl) - 0.25).abs() < 1e-3);
        assert!(relative_progress(1e-6, 1e-5, 0.0, fl) < 2e-4);
    }

    /// The conditions as they were written before the terms, one branch each, the distractor's
    /// gain after it: the presets must give these bits.
    fn branch_signal(
        p: &Params,
        active: [bool; 3],
        pred: [f32; 3],
        lp: [f32; 3],
        eaten: bool,
        grasp: bool,
    ) -> [u32; 4] {
        let mut sensors = [0.0f32; 3];
        if p.condition != EX {
            for s in 0..3 {
                let a = active[s] as u32 as f32;
                sensors[s] = match p.condition {
                    IN => (a - pred[s]).max(0.0),
                    PR => a * lp[s],
                    _ => a,
                };
            }
            sensors[1] *= p.learning.distractor_gain;
        }
        let extrinsic = if eaten { p.learning.Re } else { 0.0 } - if grasp { p.agent.grasp_cost } else { 0.0 };
        [extrinsic, sensors[0], sensors[1], sensors[2]].map(f32::to_bits)
    }

    #[test]
    fn each_preset_gives_the_bits_of_its_old_branch() {
        for c in [EX, SUB, IN, PR] {
            for gain in [1.0, 0.3, 2.0, 0.0] {
                let mut q = p(c);
                q.learning.distractor_gain = gain;
                q.terms = crate::records::Terms::preset(c).with_distractor_gain(gain);
                for k in 0..2000u32 {
                    let u = |i| unit(draw(k, c, i, 0)[0]) * 1.4 - 0.2;
                    let active = [k % 2 == 0, k % 3 == 0, k % 5 != 0];
                    let (pred, lp) = ([u(0), u(1), u(2)], [u(3).abs(), u(4).abs(), 0.0]);
                    let r = super::signal(&q, active, pred, lp, [k, 3, 0], k % 7 == 0, k % 4 == 0);
                    let bits = [r.extrinsic, r.sensors[0], r.sensors[1], r.sensors[2]].map(f32::to_bits);
                    assert_eq!(
                        bits,
                        branch_signal(&q, active, pred, lp, k % 7 == 0, k % 4 == 0),
                        "condition {c}, gain {gain}, {k}"
                    );
                }
            }
        }
    }

    /// The paper's parameters with these terms.
    fn with(terms: crate::records::Terms) -> Params {
        Params { terms, ..p(EX) }
    }

    #[test]
    fn each_term_pays_its_formula_weighted_and_summed_per_sensor() {
        let mut t = crate::records::Terms::NONE;
        // Food: half unpredicted, half progress; distractor: the two-sided error; touch: novelty.
        (t.unpredicted, t.progress, t.error, t.novelty) =
            ([0.5, 0.0, 0.0], [0.5, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 2.0]);
        t.gain = [1.0, 3.0, 1.0];
        let r =
            super::signal(&with(t), [true, false, true], [0.25, 0.75, 0.5], [0.5, 0.9, 0.9], [0, 0, 3], false, false);
        assert_eq!(r.sensors[0], 0.5 * 0.75 + 0.5 * 0.5);
        // A predicted sensor that does not fire: its error pays, `unpredicted` would not.
        assert_eq!(r.sensors[1], 3.0 * 0.75);
        // Novelty: the fourth firing pays 1 / sqrt(4).
        assert_eq!(r.sensors[2], 2.0 * 0.5);
        assert_eq!(r.total(), r.sensors.iter().sum::<f32>());
        // `on` is the activation, whatever the prediction.
        let mut on = crate::records::Terms::NONE;
        on.on = [1.0, 0.0, 0.25];
        let r = super::signal(&with(on), [true, true, true], [1.0; 3], [0.0; 3], [0; 3], false, false);
        assert_eq!(r.sensors, [1.0, 0.0, 0.25]);
    }

    /// One step's pay by term, added to sums of +0.
    fn term_pay(p: &Params, active: [bool; 3], predicted: [f32; 3], progress: [f32; 3], fired: [u32; 3]) -> [f32; 5] {
        let mut sums = [0.0; 5];
        add_term_pay(p, active, predicted, progress, fired, &mut sums);
        sums
    }

    #[test]
    fn each_terms_pay_is_its_part_of_the_sensors_summed_over_them() {
        let mut t = crate::records::Terms::NONE;
        // Food: half unpredicted, half progress; distractor: the error and a bit of `on`;
        // touch: novelty. Gains 1, 3, 2.
        (t.on, t.unpredicted, t.progress, t.error, t.novelty) =
            ([0.0, 0.5, 0.0], [0.5, 0.0, 0.0], [0.5, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 2.0]);
        t.gain = [1.0, 3.0, 2.0];
        let (active, pred, lp, fired) = ([true, true, true], [0.25, 0.5, 0.5], [0.5, 0.9, 0.9], [0, 0, 3]);
        let pay = term_pay(&with(t), active, pred, lp, fired);
        // on: 0.5 · 1 on the distractor, times 3; unpredicted: 0.5 · 0.75 on the food;
        // error: |1 - 0.5| on the distractor, times 3; progress: 0.5 · 0.5 on the food;
        // novelty: 2 / sqrt(4) on the touch, times 2.
        assert_eq!(pay, [1.5, 0.375, 1.5, 0.25, 2.0]);
        let r = super::signal(&with(t), active, pred, lp, fired, true, false);
        assert_eq!(pay.iter().sum::<f32>(), r.sensors.iter().sum::<f32>(), "{pay:?} against {:?}", r.sensors);
        // A weight of 0 leaves a NaN out here too, and an unpaid term pays +0.
        // Nothing fires, the distractor was predicted: its error alone pays.
        let pay = term_pay(&with(t), [false; 3], [0.0, 1.0, 0.0], [0.0, f32::NAN, f32::NAN], fired);
        assert_eq!(pay.map(f32::to_bits), [0, 0, 3.0f32.to_bits(), 0, 0], "{pay:?}");
        // A preset's one term pays what its sensors do, to the bit, the others +0.
        for (c, only) in [(SUB, 0), (IN, 1), (PR, 3)] {
            for k in 0..200u32 {
                let [u0, u1, u2, u3] = draw(k, 7, 0, 0).map(unit);
                let active = [u0 < 0.5, u1 < 0.3, u2 < 0.7];
                let (pred, lp) = ([u3, u1, u2], [u2, u3, u0]);
                let mut q = p(c);
                q.terms = q.terms.with_distractor_gain(0.5 + u0);
                let r = super::signal(&q, active, pred, lp, [k; 3], false, false);
                let pay = term_pay(&q, active, pred, lp, [k; 3]);
                let want: [f32; 5] = std::array::from_fn(|t| if t == only { r.sensors.iter().sum() } else { 0.0 });
                assert_eq!(pay.map(f32::to_bits), want.map(f32::to_bits), "condition {c}, draw {k}");
            }
        }
    }

    #[test]
    fn a_zero_weight_leaves_a_nan_term_out_and_no_term_pays_positive_zero() {
        let mut t = crate::records::Terms::NONE;
        t.unpredicted = [1.0; 3];
        let r = super::signal(&with(t), [true, false, false], [0.5; 3], [f32::NAN; 3], [0; 3], false, false);
        assert_eq!(r.sensors, [0.5, 0.0, 0.0]);
        // No term at all pays +0 (not 0 times the gain, nor -0).
        let r = super::signal(&with(crate::records::Terms::NONE), [true; 3], [0.0; 3], [1.0; 3], [0; 3], false, false);
        assert!(r.sensors.iter().all(|x| x.to_bits() == 0), "{:?}", r.sensors);
    }

    /// Feeds `events` firings of the food sensor with errors `error(i)` to fresh averages
    /// with time constants `taus`; returns the food sensor's progress after each.
    fn progress_over(taus: (f32, f32), events: u32, error: impl Fn(u32) -> f32) -> Vec<f32> {
        let mut lp = paper::params(0, 0).learning;
        (lp.progress_fast, lp.progress_slow) = taus;
        let mut s = WorldState::zeroed();
        (0..events)
            .map(|i| {
                s.pred = [1.0 - error(i), 0.5, 0.5];
                track_errors(&lp, &mut s, [true, false, false]);
                learning_progress(&lp, &s)[0]
            })
            .collect()
    }

    #[test]
    fn averages_start_as_means_and_only_fired_sensors_count() {
        let mut lp = paper::params(0, 0).learning;
        (lp.progress_fast, lp.progress_slow) = (2.0, 4.0);
        let mut s = WorldState::zeroed();
        for (i, e) in [0.5f32, 0.25, 0.75, 0.5, 0.5].into_iter().enumerate() {
            s.pred = [1.0 - e, 0.2, 0.6];
            track_errors(&lp, &mut s, [true, i == 0, false]);
        }
        assert_eq!(s.fired, [5, 1, 0]);
        // Fast: 0.5, then the mean 0.375, then halfway each time: 0.5625, 0.53125, 0.515625.
        assert_eq!(s.error_fast[0], 0.515625);
        // Slow: the mean of the first four (0.5), then a quarter of the way to 0.5.
        assert_eq!(s.error_slow[0], 0.5);
        assert_eq!((s.error_fast[1], s.error_slow[1]), (0.8, 0.8));
        assert_eq!((s.error_fast[2], s.error_slow[2]), (0.0, 0.0));
        assert_eq!(learning_progress(&lp, &s), [0.0; 3]);
    }

    /// The paper's time constants; `progress_over` with them.
    fn paper_progress(events: u32, error: impl Fn(u32) -> f32) -> Vec<f32> {
        let lp = paper::params(0, 0).learning;
        progress_over((lp.progress_fast, lp.progress_slow), events, error)
    }

    #[test]
    fn a_sensor_predicted_perfectly_stops_paying() {
        // The error falls to exactly 0 in 5,000 firings and stays there, as a sensor that is
        // always on drives its prediction to 1.0 in f32. The old form, 1 - fast / slow, paid
        // 0.995 after 10,000 firings and 1.0 from 20,000 on, for ever; this one fades.
        let lp = paper_progress(300_000, |i| (1.0 - i as f32 / 5000.0).max(0.0));
        let at = |k: usize| lp[k - 1];
        assert!(at(10_000) > 0.5, "while the error has just fallen: {}", at(10_000));
        assert!(at(50_000) < 0.15, "{}", at(50_000));
        assert!(at(100_000) < 2e-3, "{}", at(100_000));
        assert!(lp[200_000..].iter().all(|&x| x < 1e-5), "{}", at(200_000));
    }

    #[test]
    fn a_sensor_being_learned_pays_and_rare_surprises_pay_little() {
        // Being learned: the error falls as 1 / (1 + n / 1000).
        let learned = paper_progress(50_000, |i| 1.0 / (1.0 + i as f32 / 1000.0));
        assert!(learned[10_000] > 0.3, "{}", learned[10_000]);
        // Predicted at 0 but for a surprise (error 1) at 1% of the firings: a stationary
        // error whose fluctuations pay a little, on average, once the averages have settled.
        let rare = paper_progress(300_000, |i| if unit(draw(7, 0, i, 0)[0]) < 0.01 { 1.0 } else { 0.0 });
        let tail = &rare[50_000..];
        let mean = tail.iter().sum::<f32>() / tail.len() as f32;
        assert!(mean < 0.03, "rare surprises pay {mean} on average");
        assert!(mean < 0.1 * learned[10_000]);
    }

    #[test]
    fn progress_is_positive_while_the_error_falls_and_vanishes_when_it_is_stationary() {
        let taus = (10.0, 100.0);
        // A constant error: no progress, exactly, from the first event on.
        assert!(progress_over(taus, 1000, |_| 0.4).iter().all(|&x| x == 0.0));
        // Equal averages for the first 10 events (the fast time constant), whatever the errors.
        assert!(progress_over(taus, 10, |i| 1.0 / (1 + i) as f32).iter().all(|&x| x == 0.0));
        // An error falling from 0.8 to 0.2 over 1,000 events, then stationary at 0.2.
        let falling = |i: u32| if i < 1000 { 0.8 - 0.6 * i as f32 / 1000.0 } else { 0.2 };
        let lp = progress_over(taus, 3000, falling);
        // While it falls, once the averages' lags have settled (99 and 9 events of 6e-4):
        // progress = (99 - 9) 6e-4 / (error + 99 * 6e-4 + floor).
        for i in [400, 600, 900] {
            let want = 0.054 / (falling(i) + 0.0594 + 0.05);
            assert!(
                lp[i as usize] > 0.0 && (lp[i as usize] - want).abs() < 0.2 * want,
                "event {i}: {}",
                lp[i as usize]
            );
        }
        // Once stationary the slow average comes down to it: progress decays to 0 within a few
        // slow time constants (and never goes negative).
        assert!(lp[1100] < lp[900]);
        assert!(lp[2000..].iter().all(|&x| (0.0..1e-3).contains(&x)), "{}", lp[2000]);
        // A stationary but noisy error (uniform in [0.1, 0.9]): what is left is the rectified
        // noise of the averages, about 0.4 sd(fast) / mean = 0.4 * 0.23 / sqrt(199) / 0.5 =
        // 0.013 with time constants 100 and 1,000; it shrinks as 1 / sqrt(progress_fast).
        let noisy = progress_over((100.0, 1000.0), 30_000, |i| 0.1 + 0.8 * unit(draw(3, 0, i, 0)[0]));
        let tail = &noisy[10_000..];
        let mean = tail.iter().sum::<f32>() / tail.len() as f32;
        assert!(mean < 0.025, "residual progress under noise {mean}");
    }
}
