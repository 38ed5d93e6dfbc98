//! `learning.td_previous` (docs/model.md §3): with "updated" the critics' V(s_{t-1}) and the
//! predictions O_p(t-1) a step leaves behind are those of the current weights; with "stored"
//! they are the read-outs evaluated before that step's update.

use cumulearn::experiment::config::Config;
use cumulearn::model::agent::{ARM_OUT, EYE_OUT, N_PRED};
use cumulearn::model::rbf::eval;
use cumulearn::model::step::{self, Nets, PrevWindows};
use cumulearn::records::{BlockMetrics, BlockSpec, TdPrevious, CONDITION_INTRINSIC};

fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}

/// The largest difference, over 400 training steps, between what a step stores (critic values
/// and predictions) and the same read-outs evaluated afterwards with the current weights.
fn stored_vs_current(td_previous: TdPrevious) -> f32 {
    let c = Config::paper();
    let g = c.grids;
    let mut p = c.params(CONDITION_INTRINSIC, 7);
    p.agent.init_weights = 0.05;
    p.learning.td_previous = td_previous;
    let mut w = vec![0.0f32; g.weights_per_world()];
    step::init_weights(&p, &mut w);
    let mut s = step::init_world(&p);
    let spec = BlockSpec { train_target: 1000, test_trials: 0 };
    let mut m = BlockMetrics::default();
    let mut nets = Nets::split(&g, &mut w);
    let mut prev = PrevWindows::of(&p, &g, &s);
    let mut worst = 0.0f32;
    for _ in 0..400 {
        step::step(step::Block { p: &p, g: &g, spec: &spec }, &mut s, &mut nets, &mut prev, &mut m);
        let eo: [f32; EYE_OUT] = eval(nets.eye, g.eye_units(), &prev.eye);
        let ao: [f32; ARM_OUT] = eval(nets.arm, g.arm_units(), &prev.arm);
        worst = worst.max((s.value[0] - eo[2]).abs()).max((s.value[1] - ao[3]).abs());
        for k in 0..N_PRED {
            let [z]: [f32; 1] = eval(nets.pred[k], g.pred_units(), &prev.pred[k]);
            worst = worst.max((s.pred[k] - sigmoid(z)).abs());
        }
    }
    assert!(m.train_steps >= 400);
    worst
}

#[test]
fn updated_read_outs_are_the_current_weights_and_stored_ones_are_not() {
    let updated = stored_vs_current(TdPrevious::UPDATED);
    let stored = stored_vs_current(TdPrevious::STORED);
    eprintln!("largest difference to the current weights' read-outs: updated {updated:e}, stored {stored:e}");
    assert!(updated < 1e-5, "updated: {updated:e}");
    assert!(stored > 1e-4, "stored: {stored:e}");
}

#[test]
fn td_previous_reads_and_writes_as_a_word() {
    let c = Config::load(None, &["learning.td_previous=stored".into()]).unwrap();
    assert_eq!(c.learning.td_previous, TdPrevious::STORED);
    assert!(c.to_toml().contains("td_previous = \"stored\"\n"));
    assert_eq!(Config::paper().learning.td_previous, TdPrevious::UPDATED);
    let e = Config::load(None, &["learning.td_previous=sometimes".into()]).unwrap_err().to_string();
    assert!(e.contains("learning.td_previous") && e.contains("sometimes"), "{e}");
    let sweep = "[sweep.axes]\n\"learning.td_previous\" = [0.0, 1.0]\n";
    let b =
        cumulearn::experiment::batch::Batch::from_config(&Config::layered(Some((sweep, "t")), &[]).unwrap()).unwrap();
    assert_eq!(b.worlds.last().unwrap().params.learning.td_previous, TdPrevious::STORED);
    let bad = "[sweep.axes]\n\"learning.td_previous\" = [0.0, 2.0]\n";
    assert!(cumulearn::experiment::batch::Batch::from_config(&Config::layered(Some((bad, "t")), &[]).unwrap()).is_err());
}
