//! The one reinforcement signal of each condition (paper §2.2, docs/model.md §3).
//! Mirrored in `shaders/agent.wgsl`.

use crate::records::{Params, CONDITION_EXTRINSIC, CONDITION_INTRINSIC};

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

/// `active`: the sensors A_S at t; `predicted`: the predictions O_S(t-1) made before the
/// movement; `eaten`: the last action ate the food; `grasp`: it had grasp on.
pub fn signal(p: &Params, active: [bool; 3], predicted: [f32; 3], eaten: bool, grasp: bool) -> Reinforcement {
    let mut r = Reinforcement {
        extrinsic: if eaten { p.learning.Re } else { 0.0 } - if grasp { p.agent.grasp_cost } else { 0.0 },
        sensors: [0.0; 3],
    };
    if p.condition != CONDITION_EXTRINSIC {
        for s in 0..3 {
            let a = active[s] as u32 as f32;
            r.sensors[s] = if p.condition == CONDITION_INTRINSIC { (a - predicted[s]).max(0.0) } else { a };
        }
    }
    r
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use crate::records::{CONDITION_EXTRINSIC as EX, CONDITION_INTRINSIC as IN, CONDITION_SUB_TASKS as SUB};

    fn p(condition: u32) -> Params {
        Config::paper().params(condition, 1)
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
}
