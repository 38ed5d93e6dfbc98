//! Two backends' runs of the same batch compared world by world, by the tolerances of
//! docs/gpu.md: discrete events exactly, weights, float state and reinforcement sums within
//! the bounds below (`compare`, `compare_world`), and one world's state and weights at a step
//! (`difference`, for the replay).

use super::results::{Comparison, Replay};
use super::state::{bits, counts, discrete, state_words};
use crate::backend::Backend;
use crate::experiment::batch::Batch;
use crate::model::agent::N_PRED;
use crate::records::{BlockMetrics, BlockSpec, Grids, WorldState};
use crate::Result;

/// Weights: |a - b| <= RTOL max(|a|, |b|) + ATOL S, S the largest |w| of the same network in
/// the same world (docs/gpu.md).
pub const RTOL: f32 = 1e-3;
pub const ATOL: f32 = 1e-4;
/// Float metrics and the state's error averages: |a - b| <= STATE_TOL max(1, |a|, |b|). The
/// rest of the float state: STATE_TOL per step of a trial, |a - b| <= STATE_TOL n max(1, |a|,
/// |b|), n the world's `max_steps`: positions add up the commands' differences step by step
/// and are drawn afresh, identically, at each trial's start, and the inputs, read-outs and
/// commands follow them (docs/gpu.md). A NaN is out of every tolerance.
pub const STATE_TOL: f32 = 1e-4;

fn close(a: f32, b: f32) -> bool {
    state_vs_tolerance(a, b, 1) <= 1.0
}

/// A difference over its tolerance `tol` (infinite for a NaN).
fn over(d: f32, tol: f32) -> f32 {
    let v = d / tol;
    if v.is_nan() {
        f32::INFINITY
    } else {
        v
    }
}

/// A float of the state's difference over its tolerance, after up to `steps` steps of a trial.
pub(crate) fn state_vs_tolerance(a: f32, b: f32, steps: u32) -> f32 {
    over((a - b).abs(), STATE_TOL * steps.max(1) as f32 * a.abs().max(b.abs()).max(1.0))
}

/// The networks' ranges in one world's weights.
fn networks(g: &Grids) -> Vec<std::ops::Range<usize>> {
    let mut r = vec![0..g.arm_offset(), g.arm_offset()..g.pred_offset(0)];
    r.extend((0..N_PRED).map(|k| g.pred_offset(k)..g.pred_offset(k + 1)));
    r
}

/// Every block's metrics of every world, per backend.
pub type Blocks = Vec<Vec<BlockMetrics>>;

/// Runs `blocks` on both backends and compares them after the last.
pub fn compare(
    batch: &Batch,
    reference: &mut dyn Backend,
    other: &mut dyn Backend,
    blocks: &[BlockSpec],
) -> Result<(Comparison, Blocks, Blocks)> {
    // The reference's start, to replay failing worlds from.
    let start = (reference.states()?, reference.weights()?);
    let (mut ra, mut rb) = (Vec::new(), Vec::new());
    for &spec in blocks {
        ra.push(reference.run_block(spec)?);
        rb.push(other.run_block(spec)?);
    }
    let (sa, sb) = (reference.states()?, other.states()?);
    let (wa, wb) = (reference.weights()?, other.weights()?);
    let per = batch.grids.weights_per_world();
    let mut c = Comparison::default();
    for i in 0..sa.len() {
        let (ma, mb): (Vec<_>, Vec<_>) = ra.iter().zip(&rb).map(|(a, b)| (a[i], b[i])).unzip();
        let steps = batch.worlds[i].params.world.max_steps;
        let w = (&wa[i * per..][..per], &wb[i * per..][..per]);
        compare_world(&mut c, i, &batch.grids, steps, (&ma, &mb), (&sa[i], &sb[i]), w);
    }
    c.replay = Replay::of(batch, &c, &(0..sa.len()).collect::<Vec<_>>(), &start, blocks);
    Ok((c, ra, rb))
}

/// Compares world `i` of two runs, its metrics of each block (`m`), final state and weights,
/// by the tolerances above; adds it to `c` as diverged or out of tolerance where it is, and to
/// the worst differences. `steps`: the world's `max_steps`.
pub(crate) fn compare_world(
    c: &mut Comparison,
    i: usize,
    grids: &Grids,
    steps: u32,
    m: (&[BlockMetrics], &[BlockMetrics]),
    s: (&WorldState, &WorldState),
    w: (&[f32], &[f32]),
) {
    let events_a: Vec<_> = m.0.iter().map(counts).collect();
    let events_b: Vec<_> = m.1.iter().map(counts).collect();
    if events_a != events_b || discrete(s.0) != discrete(s.1) {
        c.diverged.push(i);
        return;
    }
    let mut bad = Vec::new();
    let (fa, fb) = (bits(s.0), bits(s.1));
    for (k, word) in state_words().iter().enumerate().filter(|(_, w)| w.float) {
        let (x, y) = (f32::from_bits(fa[k]), f32::from_bits(fb[k]));
        let v = state_vs_tolerance(x, y, if word.average { 1 } else { steps });
        if v > c.worst_state_vs_tolerance {
            (c.worst_state_vs_tolerance, c.worst_state_world) = (v, i);
        }
        if v > 1.0 && !bad.iter().any(|b: &String| b.starts_with("state")) {
            bad.push(format!("state `{}`: {x} vs {y}", word.name));
        }
    }
    for (x, y) in m.0.iter().zip(m.1) {
        if !(close(x.r_food, y.r_food) && close(x.r_distr, y.r_distr) && close(x.r_touch, y.r_touch)) {
            bad.push(format!("reinforcement sums {x:?} vs {y:?}"));
        }
        if x.term_pay.iter().zip(&y.term_pay).any(|(&a, &b)| !close(a, b)) {
            bad.push(format!("terms' pay {:?} vs {:?}", x.term_pay, y.term_pay));
        }
        let predicted = |m: &BlockMetrics| [m.distr_predicted, m.arrival_predicted, m.held_predicted];
        if predicted(x).into_iter().zip(predicted(y)).any(|(a, b)| !close(a, b)) {
            bad.push(format!("distractor predictions {:?} vs {:?}", predicted(x), predicted(y)));
        }
    }
    for net in networks(grids) {
        let (a, b) = (&w.0[net.clone()], &w.1[net.clone()]);
        let scale = a.iter().fold(0f32, |m, x| m.max(x.abs()));
        for (k, (&x, &y)) in a.iter().zip(b).enumerate() {
            let d = (x - y).abs();
            let tol = RTOL * x.abs().max(y.abs()) + ATOL * scale;
            c.worst_weight = c.worst_weight.max(if scale > 0.0 { d / scale } else { d });
            let vs = if tol > 0.0 { over(d, tol) } else { over(d, 1.0) };
            if vs > c.worst_vs_tolerance {
                (c.worst_vs_tolerance, c.worst_world) = (vs, i);
            }
            if d > tol || d.is_nan() {
                bad.push(format!("weight {} of network {net:?}: {x} vs {y} (S = {scale})", net.start + k));
                break;
            }
        }
    }
    if !bad.is_empty() {
        c.out_of_tolerance.push((i, bad.join("; ")));
    }
}

/// The first weight of one world out of tolerance between `a` and `b`, by network; `None`
/// where every one is within.
pub(crate) fn weight_difference(g: &Grids, a: &[f32], b: &[f32]) -> Option<String> {
    networks(g).into_iter().find_map(|net| {
        let scale = a[net.clone()].iter().fold(0f32, |m, x| m.max(x.abs()));
        (net.clone()).find_map(|k| {
            let (x, y) = (a[k], b[k]);
            let d = (x - y).abs();
            (d > RTOL * x.abs().max(y.abs()) + ATOL * scale || d.is_nan())
                .then(|| format!("weight {k} (network {net:?}) {x} vs {y} (S = {scale})"))
        })
    })
}

/// How one world's state and weights differ between two backends, by check's rules: a
/// discrete word differs at all, a float or a weight is out of its tolerance; `None` where
/// neither. Names the first such word or weight.
pub fn difference(g: &Grids, max_steps: u32, a: (&WorldState, &[f32]), b: (&WorldState, &[f32])) -> Option<String> {
    let words = state_words();
    let (sa, sb) = (bits(a.0), bits(b.0));
    for (k, w) in words.iter().enumerate().filter(|(_, w)| !w.float) {
        if sa[k] != sb[k] {
            return Some(format!("`{}` {} vs {}", w.name, sa[k], sb[k]));
        }
    }
    for (k, w) in words.iter().enumerate().filter(|(_, w)| w.float) {
        let (x, y) = (f32::from_bits(sa[k]), f32::from_bits(sb[k]));
        let vs = state_vs_tolerance(x, y, if w.average { 1 } else { max_steps });
        if vs > 1.0 {
            return Some(format!("`{}` {x} vs {y} ({vs:.2} of its tolerance)", w.name));
        }
    }
    weight_difference(g, a.1, b.1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::cpu::CpuBackend;
    use crate::commands::bench::bench_batch;

    #[test]
    fn state_tolerance_grows_with_a_trials_steps_and_never_passes_a_nan() {
        // 1e-4 per step, relative above 1: 40 steps allow 4e-3 at 1, 8e-3 at 2.
        assert!(state_vs_tolerance(1.0, 1.0 + 3.9e-3, 40) < 1.0);
        assert!(state_vs_tolerance(1.0, 1.0 + 4.1e-3, 40) > 1.0);
        assert!(state_vs_tolerance(2.0, 2.0 + 7.9e-3, 40) < 1.0);
        assert!(state_vs_tolerance(0.5, 0.5 + 1.1e-4, 1) > 1.0);
        assert_eq!(state_vs_tolerance(f32::NAN, 0.0, 40), f32::INFINITY);
        assert_eq!(over(f32::NAN, 1.0), f32::INFINITY);
    }

    #[test]
    fn a_nan_weight_or_state_is_out_of_tolerance() {
        let batch = bench_batch(2).unwrap();
        let spec = BlockSpec { train_target: 1, test_trials: 1 };
        let plain = |b: &Batch| -> Result<Box<dyn Backend>> { Ok(Box::new(CpuBackend::new(b.grids, b.params()))) };
        for poison in ["weight", "state"] {
            let mut a = plain(&batch).unwrap();
            let mut b = plain(&batch).unwrap();
            b.run_block(spec).unwrap();
            let (mut s, mut w) = (b.states().unwrap(), b.weights().unwrap());
            let mut b = plain(&batch).unwrap();
            a.run_block(spec).unwrap();
            if poison == "weight" {
                w[7] = f32::NAN;
            } else {
                s[1].eye[0] = f32::NAN;
            }
            // `b` holds the same run with one float poisoned; the comparison runs no block.
            b.load(&s, &w).unwrap();
            let (c, _, _) = compare(&batch, a.as_mut(), b.as_mut(), &[]).unwrap();
            let world = if poison == "weight" { 0 } else { 1 };
            assert_eq!(c.out_of_tolerance.iter().map(|o| o.0).collect::<Vec<_>>(), vec![world], "{poison}: {c:?}");
        }
    }
}
