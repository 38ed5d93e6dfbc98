//! The agent's networks (paper §2.2–2.4, docs/model.md §1–3): where each controller's and
//! predictor's weights live, which input units a sensed state activates, and the TD rules.
//! Mirrored in `shaders/agent.wgsl`.

use super::kernel::{Kernel, Portable};
use super::rbf::{self, Window};
use crate::records::{Grids, Params};

/// Outputs per unit: eye (x, y, critic); arm (alpha, beta, grasp, critic); predictor (1).
pub const EYE_OUT: usize = 3;
pub const ARM_OUT: usize = 4;
pub const PRED_OUT: usize = 1;
pub const N_PRED: usize = 3;
/// Predictor indices: food fovea, distractor fovea, touch.
pub const PRED_FOOD: usize = 0;
pub const PRED_DISTR: usize = 1;
pub const PRED_TOUCH: usize = 2;

impl Grids {
    /// Two grids (food, distractor) of n × n × 2 (touch).
    pub fn eye_units(&self) -> usize {
        let n = self.eye_grid as usize;
        2 * n * n * 2
    }
    /// alpha × beta × hand x × hand y × touch.
    pub fn arm_units(&self) -> usize {
        (self.arm_grid as usize).pow(4) * 2
    }
    /// Two grids (x, y) of position × displacement.
    pub fn pred_units(&self) -> usize {
        let n = self.predictor_grid as usize;
        2 * n * n
    }
    /// Each block holds its units' weights then one bias per output.
    pub fn eye_len(&self) -> usize {
        (self.eye_units() + 1) * EYE_OUT
    }
    pub fn arm_len(&self) -> usize {
        (self.arm_units() + 1) * ARM_OUT
    }
    pub fn pred_len(&self) -> usize {
        (self.pred_units() + 1) * PRED_OUT
    }
    pub fn arm_offset(&self) -> usize {
        self.eye_len()
    }
    pub fn pred_offset(&self, p: usize) -> usize {
        self.eye_len() + self.arm_len() + p * self.pred_len()
    }
    /// f32 weights of one world.
    pub fn weights_per_world(&self) -> usize {
        self.pred_offset(N_PRED)
    }
}

/// The eye controller's active units: food and distractor grids, in the touch half.
pub fn eye_windows(p: &Params, g: &Grids, eye_in: [f32; 4], touch: u32) -> [Window<2>; 2] {
    controller_windows(p, g, eye_in, [p.world.joint_min, p.world.joint_min, 0.0, 0.0], touch).0
}

/// The arm controller's active units: alpha × beta × hand on the retina, in the touch half.
pub fn arm_window(p: &Params, g: &Grids, arm_in: [f32; 4], touch: u32) -> Window<4> {
    controller_windows(p, g, [0.0; 4], arm_in, touch).1
}

/// `eye_windows` and `arm_window` at once: their eight 1-D codes in one `rbf::dims`.
#[inline(always)]
pub fn controller_windows(
    p: &Params,
    g: &Grids,
    eye_in: [f32; 4],
    arm_in: [f32; 4],
    touch: u32,
) -> ([Window<2>; 2], Window<4>) {
    controller_windows_with(Portable, p, g, eye_in, arm_in, touch)
}

/// `controller_windows` with `kernel`'s division.
#[inline(always)]
pub fn controller_windows_with<K: Kernel>(
    kernel: K,
    p: &Params,
    g: &Grids,
    eye_in: [f32; 4],
    arm_in: [f32; 4],
    touch: u32,
) -> ([Window<2>; 2], Window<4>) {
    let (ne, na) = (g.eye_grid, g.arm_grid);
    let (jl, jh) = (p.world.joint_min, p.world.joint_max);
    let r = 0.5 * p.world.retina;
    let [e0, e1, e2, e3, a0, a1, a2, a3] = rbf::dims_with(
        kernel,
        [eye_in[0], eye_in[1], eye_in[2], eye_in[3], arm_in[0], arm_in[1], arm_in[2], arm_in[3]],
        [-r, -r, -r, -r, jl, jl, -r, -r],
        [r, r, r, r, jh, jh, r, r],
        [ne, ne, ne, ne, na, na, na, na],
    );
    let half = ne * ne;
    let eye = [Window::grid2(touch * half, ne, e0, e1), Window::grid2(2 * half + touch * half, ne, e2, e3)];
    (eye, Window::grid4(touch * na * na * na * na, na, [a0, a1, a2, a3]))
}

/// A predictor's active units: (position x × displacement x) and (position y × displacement y).
pub fn pred_windows(p: &Params, g: &Grids, x: [f32; 4]) -> [Window<2>; 2] {
    all_pred_windows(p, g, [x; N_PRED])[0]
}

/// `pred_windows` of every predictor at once: their twelve 1-D codes in one `rbf::dims`.
#[inline(always)]
pub fn all_pred_windows(p: &Params, g: &Grids, x: [[f32; 4]; N_PRED]) -> [[Window<2>; 2]; N_PRED] {
    all_pred_windows_with(Portable, p, g, x)
}

/// `all_pred_windows` with `kernel`'s division.
#[inline(always)]
pub fn all_pred_windows_with<K: Kernel>(
    kernel: K,
    p: &Params,
    g: &Grids,
    x: [[f32; 4]; N_PRED],
) -> [[Window<2>; 2]; N_PRED] {
    let n = g.predictor_grid;
    let r = 0.5 * p.world.retina;
    let m = p.agent.displacement_range;
    let d = rbf::dims_with(
        kernel,
        std::array::from_fn::<f32, { 4 * N_PRED }, _>(|i| x[i / 4][i % 4]),
        std::array::from_fn(|i| if i % 2 == 0 { -r } else { -m }),
        std::array::from_fn(|i| if i % 2 == 0 { r } else { m }),
        [n; 4 * N_PRED],
    );
    std::array::from_fn(|k| {
        [Window::grid2(0, n, d[4 * k], d[4 * k + 1]), Window::grid2(n * n, n, d[4 * k + 2], d[4 * k + 3])]
    })
}

/// The logistic function, `1 / (1 + e^-x)`, as the CPU reference computes it (`Kernel::sigmoid`).
#[inline(always)]
pub fn sigmoid(x: f32) -> f32 {
    Portable.sigmoid(x)
}

/// The actor's part of the TD update of one output: `(o^n - o) o (1 - o)` (paper §2.4).
#[inline(always)]
pub fn actor_gradient(o: f32, on: f32) -> f32 {
    (on - o) * o * (1.0 - o)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::paper;

    #[test]
    fn paper_unit_counts() {
        let g = paper::grids();
        assert_eq!(g.eye_units(), 196);
        assert_eq!(g.arm_units(), 4802);
        assert_eq!(g.pred_units(), 2450);
        // About 27,000 weights per world: 197*3 + 4803*4 + 3*2451.
        assert_eq!(g.weights_per_world(), 591 + 19212 + 7353);
    }

    #[test]
    fn windows_stay_in_their_blocks() {
        let p = paper::params(crate::records::CONDITION_INTRINSIC, 1);
        let g = paper::grids();
        for &touch in &[0u32, 1] {
            for w in eye_windows(&p, &g, [7.0, -7.0, 0.3, 6.9], touch) {
                w.for_each(|u, _| {
                    assert!(u < g.eye_units());
                    assert_eq!((u / 49) % 2, touch as usize, "touch half");
                });
            }
            arm_window(&p, &g, [180.0, 0.0, 7.0, -7.0], touch)
                .for_each(|u, _| assert!(u < g.arm_units() && u / 2401 == touch as usize));
        }
        for w in pred_windows(&p, &g, [7.0, 25.0, -7.0, -25.0]) {
            w.for_each(|u, _| assert!(u < g.pred_units()));
        }
    }
}
