//! The pretrained distractor predictor (beyond the paper; docs/model.md, "Causal tests of the
//! trap"): a fresh batch's worlds with `learning.distractor_predictor` = `pretrained` or
//! `frozen` start with that predictor's weights taken from a pretraining run of the same world
//! at flicker 0. One path for every backend: the host runs the pretraining on the CPU
//! reference and loads the whole batch's first states and weights (`Backend::load`), so a GPU
//! starts from the bits the CPU does. A resumed run reads its weights from the checkpoint and
//! pretrains nothing.

use super::cpu::CpuBackend;
use super::Backend;
use crate::model::agent::PRED_DISTR;
use crate::model::step::{init_weights, init_world};
use crate::records::{BlockSpec, DistractorPredictor, Grids, Params, WorldState};
use crate::Result;

/// The pretraining run of world `p`: the same world (condition, seed, parameters) with the
/// distractor never hidden, its predictor learned, and no pay clamped. Its trials are the
/// world's first `learning.distractor_pretrain_trials` training trials, with no test trial
/// between them.
pub fn pretraining(p: &Params) -> Params {
    let mut q = *p;
    q.world.distractor_flicker = 0.0;
    q.learning.distractor_predictor = DistractorPredictor::LEARNED;
    q.learning.distractor_pretrain_trials = 0;
    q.learning.arrival_pay_from = 0;
    q.learning.held_pay_from = 0;
    q
}

/// The first states and weights of a batch: every world as `Backend`s create them, with the
/// distractor predictor of each pretrained or frozen one replaced by its pretraining run's.
/// `None` where no world is pretrained (the backend's own start is then the same).
pub fn first_states(grids: Grids, params: &[Params]) -> Option<(Vec<WorldState>, Vec<f32>)> {
    let which: Vec<usize> =
        (0..params.len()).filter(|&i| !params[i].learning.distractor_predictor.is_learned()).collect();
    if which.is_empty() {
        return None;
    }
    let per = grids.weights_per_world();
    let mut weights = vec![0.0f32; per * params.len()];
    for (p, w) in params.iter().zip(weights.chunks_mut(per)) {
        init_weights(p, w);
    }
    // One block per pretraining length (a block has one length for all its worlds).
    let mut lengths: Vec<u32> = which.iter().map(|&i| params[i].learning.distractor_pretrain_trials).collect();
    lengths.sort_unstable();
    lengths.dedup();
    let (at, len) = (grids.pred_offset(PRED_DISTR), grids.pred_len());
    for trials in lengths {
        let these: Vec<usize> =
            which.iter().copied().filter(|&i| params[i].learning.distractor_pretrain_trials == trials).collect();
        eprintln!("pretraining the distractor predictor of {} worlds for {trials} trials at flicker 0", these.len());
        let mut run = CpuBackend::new(grids, these.iter().map(|&i| pretraining(&params[i])).collect());
        run.run_block(BlockSpec { train_target: trials, test_trials: 0 }).expect("the CPU reference runs any block");
        let learned = run.weights().expect("the CPU reference's weights");
        for (k, &i) in these.iter().enumerate() {
            weights[i * per + at..i * per + at + len].copy_from_slice(&learned[k * per + at..k * per + at + len]);
        }
    }
    // At a block boundary, as `load` takes them.
    let states = params
        .iter()
        .map(|p| {
            let mut s = init_world(p);
            s.block_done = 1;
            s
        })
        .collect();
    Some((states, weights))
}

/// Loads `first_states` into a freshly created backend, where any world is pretrained.
pub fn start(backend: &mut dyn Backend, grids: Grids, params: &[Params]) -> Result<()> {
    match first_states(grids, params) {
        Some((states, weights)) => backend.load(&states, &weights),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::config::Config;
    use crate::records::CONDITION_INTRINSIC;

    #[test]
    fn only_the_distractor_predictor_is_pretrained_and_a_learned_batch_is_left_alone() {
        let c = Config::paper();
        let g = c.grids;
        let mut p = c.params(CONDITION_INTRINSIC, 7);
        p.world.distractor_flicker = 0.5;
        assert!(first_states(g, &[p]).is_none());
        let mut q = p;
        q.learning.distractor_predictor = DistractorPredictor::PRETRAINED;
        q.learning.distractor_pretrain_trials = 30;
        let (states, w) = first_states(g, &[p, q]).expect("a pretrained world");
        assert_eq!(states.len(), 2);
        let per = g.weights_per_world();
        let fresh = vec![0.0f32; per];
        assert_eq!(&w[..per], &fresh[..], "the learned world starts fresh");
        // The pretrained world: the same 30 trials at flicker 0 on the CPU, the distractor
        // predictor's weights copied, every other weight fresh.
        let mut run = CpuBackend::new(g, vec![pretraining(&q)]);
        run.run_block(BlockSpec { train_target: 30, test_trials: 0 }).unwrap();
        let learned = run.weights().unwrap();
        let (at, len) = (g.pred_offset(PRED_DISTR), g.pred_len());
        assert_eq!(&w[per + at..per + at + len], &learned[at..at + len]);
        assert!(learned[at..at + len].iter().any(|&x| x != 0.0), "30 trials train the predictor");
        assert!(learned[..at].iter().any(|&x| x != 0.0), "and the controllers, which are not copied");
        assert!(w[per..per + at].iter().chain(&w[per + at + len..]).all(|&x| x == 0.0));
        assert_eq!(pretraining(&q).world.distractor_flicker, 0.0);
        assert_eq!(states[1], {
            let mut s = init_world(&q);
            s.block_done = 1;
            s
        });
    }
}
