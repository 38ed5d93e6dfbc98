//! The distractor predictor's approach to its fixed point under a held gaze, as the model
//! computes it: the windows of a distractor on the fovea with the eye still, the step the TD
//! rule takes on the net input there (`eta_p` times the windows' overlap with themselves plus
//! the bias), and the expected target (1 - f) + gamma_p O. It gives the update counts that
//! docs/model.md ("The approach to the fixed point") and results/README.md cite: to
//! 1 - O <= 0.1 from a fresh predictor's O = 0.5, 2.8 times as many at f = 0.5 as at f = 0
//! (gamma_p 0.7), 3.6 times as many at gamma_p = 0 (f = 0); at gamma_p 0 and f = 0.5 never
//! (its fixed point is 0.5). Run with `--nocapture` for the counts.

use cumulearn::experiment::config::Config;
use cumulearn::model::{agent, rbf};
use cumulearn::records::CONDITION_INTRINSIC;

/// The change of the net input per unit of TD error with the distractor at `(x, y)` on the
/// retina and no eye displacement: eta_p (|phi_x|^2 + |phi_y|^2 + 1).
fn step_size(x: f32, y: f32) -> f64 {
    let c = Config::paper();
    let p = c.params(CONDITION_INTRINSIC, 1);
    let w = agent::pred_windows(&p, &c.grids, [x, 0.0, y, 0.0]);
    p.learning.eta_p as f64 * (rbf::overlap(&w[0], &w[0]) as f64 + rbf::overlap(&w[1], &w[1]) as f64 + 1.0)
}

/// The net input at 1 - O = 0.1.
fn target() -> f64 {
    9f64.ln()
}

/// Updates until 1 - O <= 0.1 from a net input of 0 (O = 0.5) with the expected target
/// (1 - f) + gamma O, O the sigmoid of the net input; `None` within 10 million.
fn updates(step: f64, f: f64, gamma: f64) -> Option<u32> {
    let mut z = 0.0f64;
    for n in 0..10_000_000 {
        if z >= target() {
            return Some(n);
        }
        let o = 1.0 / (1.0 + (-z).exp());
        z += step * ((1.0 - f) + gamma * o - o);
    }
    None
}

/// The same count as an integral: the updates to move the net input by du are
/// du / (step * drift(u)), drift = (1 - f) - (1 - gamma) sigmoid(u), from 0 to ln 9.
fn integral(step: f64, f: f64, gamma: f64) -> f64 {
    let n = 100_000;
    let h = target() / n as f64;
    (0..n)
        .map(|i| {
            let o = 1.0 / (1.0 + (-(i as f64 + 0.5) * h).exp());
            h / (step * ((1.0 - f) - (1.0 - gamma) * o))
        })
        .sum()
}

#[test]
fn the_flicker_slows_the_approach_without_moving_the_fixed_point_and_a_short_horizon_slows_it_more() {
    let fovea = Config::paper().params(CONDITION_INTRINSIC, 1).world.fovea;
    // The distractor's centre anywhere on the fovea: a grid over its square.
    let positions: Vec<(f32, f32)> = (0..=8)
        .flat_map(|i| (0..=8).map(move |j| ((i as f32 / 8.0 - 0.5) * fovea, (j as f32 / 8.0 - 0.5) * fovea)))
        .collect();
    let steps: Vec<f64> = positions.iter().map(|&(x, y)| step_size(x, y)).collect();
    let (lo, hi) = steps.iter().fold((f64::MAX, 0f64), |(l, h), &s| (l.min(s), h.max(s)));
    let mean = steps.iter().sum::<f64>() / steps.len() as f64;
    for (what, k) in
        [("the centre", step_size(0.0, 0.0)), ("the fovea's mean", mean), ("its least", lo), ("its most", hi)]
    {
        let at = |f, gamma| updates(k, f, gamma).unwrap() as f64;
        let (steady, flicker, short) = (at(0.0, 0.7), at(0.5, 0.7), at(0.0, 0.0));
        eprintln!("{what}: step {k:.3e}: {steady} updates at f 0, {flicker} at f 0.5, {short} at gamma_p 0 (f 0)");
        // The iteration is the integral, and the ratios do not depend on the step: 2.82 and
        // 3.61, from the drifts (1 - f) - (1 - gamma) O between O = 0.5 and 0.9.
        for (n, f, gamma) in [(steady, 0.0, 0.7), (flicker, 0.5, 0.7), (short, 0.0, 0.0)] {
            let i = integral(k, f, gamma);
            assert!((n / i - 1.0).abs() < 0.005, "f {f}, gamma {gamma}: {n} updates against {i:.0}");
        }
        assert!((flicker / steady - 2.82).abs() < 0.01 && (short / steady - 3.61).abs() < 0.01, "{what}");
    }
    assert!(lo > 0.0 && hi / lo < 3.0, "the step varies over the fovea within a factor 3: {lo} to {hi}");
    // At gamma_p 0 the flicker's fixed point O = 1 - f = 0.5 is never left.
    assert_eq!(updates(mean, 0.5, 0.0), None);
}
