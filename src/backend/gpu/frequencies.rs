//! The step's branch frequencies and trip counts that naga's IR cannot say, measured from a
//! CPU run of the step (`model::step`, the device's copy), for `executed`'s count
//! (docs/gpu.md, "Executed operations per world-step").

use super::executed::Weights;

/// How often the step's data-dependent branches run, measured from the CPU's step
/// (`model::step`, the device's copy) over `blocks` blocks of one world of the paper's
/// intrinsic condition from its first trial: the frequencies of the flags the lead hands out
/// and of the branches of the lead's code that decide the most work, conditioned on reaching
/// them, by the source text of step.wgsl's conditions; `reset`'s draws a trial; the step
/// loop's trip count is `steps_per_dispatch`, `dim_dot`'s overlap its bound WIN, and so are
/// the arm's planes from their first start (docs/gpu.md).
pub fn measured(blocks: u32, steps_per_dispatch: u32) -> Weights {
    use crate::experiment::config::Config;
    use crate::model::step::{init_weights, init_world, step, Block, Nets, PrevWindows};
    use crate::records::{BlockMetrics, BlockSpec, CONDITION_INTRINSIC, EVENT_NONE, PHASE_TRAIN};
    let c = Config::paper();
    let (p, g) = (c.params(CONDITION_INTRINSIC, 1), c.grids);
    let mut s = init_world(&p);
    let mut w = vec![0.0f32; g.weights_per_world()];
    init_weights(&p, &mut w);
    let mut m = BlockMetrics::default();
    let (mut steps, mut trained, mut has_prev, mut ends, mut train_ends, mut updates, mut dones) =
        (0.0f64, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    for b in 0..blocks {
        let spec = BlockSpec { train_target: (b + 1) * c.run.test_every, test_trials: c.run.test_trials };
        s.block_done = 0;
        let mut nets = Nets::split(&g, &mut w);
        let mut prev = PrevWindows::of(&p, &g, &s);
        while s.block_done == 0 {
            steps += 1.0;
            let learning = s.phase == PHASE_TRAIN;
            let terminal = s.has_prev == 1 && s.event != EVENT_NONE;
            trained += f64::from(u8::from(learning));
            has_prev += f64::from(s.has_prev);
            if terminal {
                ends += 1.0;
                train_ends += f64::from(u8::from(learning));
            } else if s.has_prev == 1 && learning {
                updates += 1.0;
            }
            step(Block { p: &p, g: &g, spec: &spec }, &mut s, &mut nets, &mut prev, &mut m);
            dones += f64::from(s.block_done);
        }
    }
    // The draws of `reset` (its `loop`), over as many trials as the run ended.
    let draws: u32 = (0..ends as u32)
        .map(|t| {
            let mut x = s;
            x.trial = t;
            crate::model::world::reset(&p, &mut x)
        })
        .sum();
    let train = trained / steps;
    let branch = |t: &str, p: f64| (t.to_string(), p);
    Weights {
        branches: vec![
            branch("(go & GO_TERMINAL) != 0u", ends / steps),
            branch("(go & GO_LEARN) != 0u", train_ends / ends),
            branch("(everyone(f) & GO_DONE) != 0u", dones / ends),
            branch("s.block_done == 0u", 1.0 - dones / ends),
            branch("(go & GO_UPDATE) != 0u", updates / (steps - dones)),
            branch("(workgroupUniformLoad(&flags) & GO_DONE) != 0u", dones / steps),
            branch("s.has_prev == 1u", has_prev / steps),
            branch("learning", train),
            branch("!learning", 1.0 - train),
            branch("s.phase == PHASE_TRAIN", train_ends / ends),
            branch("s.train_trials >= spec.train_target", dones / train_ends),
            branch("s.phase == PHASE_TEST && s.test_done >= spec.test_trials", dones / ends),
        ],
        loops: vec![
            ("chunk.steps".into(), f64::from(steps_per_dispatch)),
            // check_loops' turns, which the host sets to 2.
            ("chunk.check".into(), 2.0),
            ("dim_dot".into(), crate::records::WIN as f64),
            // The arm's planes (workgroup.wgsl's rows4_sum, co_learn4), from the first start.
            ("w.d[0].start + WIN".into(), crate::records::WIN as f64),
            ("reset".into(), f64::from(draws) / ends),
        ],
    }
}
