//! The checks of `cumulearn check` on batches of fresh and trained worlds: one short block
//! (`short_block`), a block long enough to learn in (`learning_steps`), the progress
//! condition with a flickering distractor (`progress_and_flicker`), worlds trained on the CPU
//! (`trained`) and learning curves within the spread between seeds (`curves`). Each builds
//! its batch, runs it on both backends (`Make`) and judges the comparison.

use super::results::{CheckResult, Make, Scale};
use super::tolerance::compare;
use crate::backend::cpu::CpuBackend;
use crate::backend::Backend;
use crate::commands::bench::bench_batch;
use crate::experiment::batch::Batch;
use crate::experiment::config::{Condition, Config};
use crate::model::{geometry, step};
use crate::records::{BlockMetrics, BlockSpec, DistractorPredictor, TdPrevious, WorldState, TERMS};
use crate::run_dir::measures::{Measure, MEASURES};
use crate::Result;

/// `n` worlds cycling through the three conditions (seeds 1..=n), with random initial
/// weights in every other world, test noise off in every third and the TD errors' stored
/// read-outs in every fourth, so that the device's weight initialisation, noise scaling and
/// both TD readings are compared too.
pub fn varied_worlds(n: usize) -> Result<Batch> {
    let mut b = bench_batch(n)?;
    for (i, w) in b.worlds.iter_mut().enumerate() {
        w.params.agent.init_weights = if i % 2 == 1 { 0.05 } else { 0.0 };
        w.params.agent.test_noise = if i % 3 == 2 { 0.0 } else { 1.0 };
        w.params.learning.td_previous = if i % 4 == 3 { TdPrevious::STORED } else { TdPrevious::UPDATED };
    }
    Ok(b)
}

/// After one short block (4 trials) every world's events are identical and its weights within
/// tolerance: none may diverge.
pub fn short_block(reference: Make, other: Make, scale: Scale) -> Result<CheckResult> {
    let n = match scale {
        Scale::Full => 64,
        Scale::Quick => 32,
    };
    let batch = varied_worlds(n)?;
    let spec = BlockSpec { train_target: 3, test_trials: 1 };
    let (comparison, _, _) = compare(&batch, reference(&batch)?.as_mut(), other(&batch)?.as_mut(), &[spec])?;
    let what = format!("{n} worlds, 4 trials");
    Ok(CheckResult {
        name: "short_block",
        what,
        comparison,
        allowed_diverged: 0,
        worst_curve_vs_bound: None,
        failure: None,
    }
    .judge())
}

/// One block of 60 training and 5 test trials (at least 2,000 learning steps per world at the
/// full scale): a float difference can flip a threshold, so one world in 64 may diverge.
pub fn learning_steps(reference: Make, other: Make, scale: Scale) -> Result<CheckResult> {
    let (n, train, fewest_wanted) = match scale {
        Scale::Full => (64, 60, 2000),
        Scale::Quick => (16, 15, 400),
    };
    let batch = varied_worlds(n)?;
    let spec = BlockSpec { train_target: train, test_trials: 5 };
    let (comparison, m, _) = compare(&batch, reference(&batch)?.as_mut(), other(&batch)?.as_mut(), &[spec])?;
    let fewest = m[0].iter().map(|m| m.train_steps).min().unwrap_or(0);
    let failure = (fewest < fewest_wanted)
        .then(|| format!("learning_steps: a world learned for only {fewest} steps, under {fewest_wanted}"));
    Ok(CheckResult {
        name: "learning_steps",
        what: format!("{n} worlds, {train} training and 5 test trials, >= {fewest} learning steps"),
        comparison,
        allowed_diverged: 1,
        worst_curve_vs_bound: None,
        failure,
    }
    .judge())
}

/// The four presets and an own condition that pays every term (with a gain on the
/// distractor), the distractor unseen half the time, every sensor given a history so that
/// both kinds of progress are paid from the start, and under the flicker the causal tests'
/// options (a frozen distractor predictor, the arrival and the held clamp); one block. One
/// world may diverge.
pub fn progress_and_flicker(reference: Make, other: Make, scale: Scale) -> Result<CheckResult> {
    let (seeds, train) = match scale {
        Scale::Full => (3, 40),
        Scale::Quick => (1, 15),
    };
    let mut config = Config::paper();
    config.run.conditions = Condition::ALL.to_vec();
    let mix = "on = [0.1, 0, 0.1]\nunpredicted = 0.5\nerror = [0, 0.5, 0]\nprogress = [0.5, 1, 0.25]\nnovelty = 0.25\ngain = [1, 2, 1]";
    config.conditions.insert("mix".into(), mix.parse().expect("a condition's table"));
    config.run.conditions.push(Condition::named("mix"));
    config.run.seeds = seeds;
    config.sweep.axes.insert("world.distractor_flicker".into(), vec![0.0, 0.5].into());
    config.learning.progress_fast = 50.0;
    config.learning.progress_slow = 1000.0;
    config.learning.progress_rising = 0.5;
    let mut batch = Batch::from_config(&config)?;
    // The causal tests' options where the distractor flickers (docs/model.md): intrinsic's
    // distractor predictor frozen, sub-tasks' arrivals and the mix's held steps paid nothing
    // after the first training trial.
    for w in batch.worlds.iter_mut().filter(|w| w.params.world.distractor_flicker > 0.0) {
        let l = &mut w.params.learning;
        match w.condition {
            Condition::Intrinsic => l.distractor_predictor = DistractorPredictor::FROZEN,
            Condition::SubTasks => l.arrival_pay_from = 1,
            c if !c.is_preset() => l.held_pay_from = 1,
            _ => {}
        }
    }
    // Fresh worlds given a history: every sensor has fired 1,000 times, the food sensor's
    // error falling (0.8 on the slow average, 0.2 on the fast), the distractor's rising (a
    // rising error pays half its relative size here).
    let mut states: Vec<WorldState> = batch.params().iter().map(step::init_world).collect();
    for s in &mut states {
        s.block_done = 1;
        (s.fired, s.error_fast, s.error_slow) = ([1000; 3], [0.2, 0.9, 0.5], [0.8, 0.3, 0.5]);
    }
    let weights = vec![0.0; batch.worlds.len() * batch.grids.weights_per_world()];
    let (mut a, mut b) = (reference(&batch)?, other(&batch)?);
    a.load(&states, &weights)?;
    b.load(&states, &weights)?;
    let spec = BlockSpec { train_target: train, test_trials: 5 };
    let (comparison, m, _) = compare(&batch, a.as_mut(), b.as_mut(), &[spec])?;
    // The comparison saw progress paid in the tests.
    let progress = |i: usize| batch.worlds[i].condition == Condition::Progress;
    let paid = (0..batch.worlds.len()).any(|i| progress(i) && m[0][i].r_food + m[0][i].r_distr + m[0][i].r_touch > 0.0);
    // And the mix paid every term in the tests, so that each term's sum was compared.
    let mix = |i: usize| batch.worlds[i].condition == Condition::named("mix");
    let unpaid: Vec<&str> = (0..TERMS.len())
        .filter(|&t| !(0..batch.worlds.len()).any(|i| mix(i) && m[0][i].term_pay[t] != 0.0))
        .map(|t| TERMS[t])
        .collect();
    let failure = if !paid {
        Some("progress_and_flicker: no progress world was paid in the tests".to_string())
    } else {
        (!unpaid.is_empty()).then(|| format!("progress_and_flicker: the mix paid no {unpaid:?} in the tests"))
    };
    Ok(CheckResult {
        name: "progress_and_flicker",
        what: format!("{} worlds, {train} training and 5 test trials", batch.worlds.len()),
        comparison,
        allowed_diverged: 1,
        worst_curve_vs_bound: None,
        failure,
    }
    .judge())
}

/// Per block, the seeds' mean and standard error of the mean of `f`, for one condition.
fn curve(blocks: &[Vec<BlockMetrics>], worlds: &[usize], f: impl Fn(&BlockMetrics) -> f64) -> Vec<(f64, f64)> {
    blocks
        .iter()
        .map(|m| {
            let xs: Vec<f64> = worlds.iter().map(|&i| f(&m[i])).collect();
            let n = xs.len() as f64;
            let mean = xs.iter().sum::<f64>() / n;
            let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
            (mean, (var / n).sqrt())
        })
        .collect()
}

/// Trains `seeds` worlds per condition for `trials` trials with a test block of `test` trials
/// every `every` on both backends; each condition's curves of performance, L-Food and Touch
/// must agree within the spread between seeds: per block within four standard errors of the
/// difference, and the mean over the last 10 blocks within three. Worlds may diverge.
pub fn curves(reference: Make, other: Make, seeds: u32, trials: u32, every: u32, test: u32) -> Result<CheckResult> {
    let mut config = Config::paper();
    config.run.seeds = seeds;
    let batch = Batch::from_config(&config)?;
    let blocks: Vec<BlockSpec> =
        (1..=trials / every).map(|k| BlockSpec { train_target: k * every, test_trials: test }).collect();
    let (mut comparison, mc, mg) = compare(&batch, reference(&batch)?.as_mut(), other(&batch)?.as_mut(), &blocks)?;
    // Over this many trials a step-by-step replay would take minutes a world.
    comparison.replay = None;
    // The paper's performance, L-Food and Touch, as a block computes them for curves.csv.
    let measures: Vec<&Measure> = ["perf", "l_food", "touch"]
        .iter()
        .map(|name| MEASURES.iter().find(|m| m.name == *name).expect("a column of MEASURES"))
        .collect();
    let mut worst = 0f64;
    let mut failure = None;
    let mut note = |vs: f64, why: String| {
        worst = worst.max(vs);
        if vs > 1.0 && failure.is_none() {
            failure = Some(format!("curves: {why}"));
        }
    };
    for cond in &config.run.conditions {
        let members: Vec<usize> = (0..batch.worlds.len()).filter(|&i| batch.worlds[i].condition == *cond).collect();
        for m in &measures {
            let (name, f) = (m.name, |b: &BlockMetrics| (m.of)(b).unwrap_or(f64::NAN));
            let (a, b) = (curve(&mc, &members, f), curve(&mg, &members, f));
            for (k, (x, y)) in a.iter().zip(&b).enumerate() {
                let bound = 4.0 * (x.1 * x.1 + y.1 * y.1).sqrt() + 1e-9;
                let why = format!(
                    "{cond} {name}, block {k}: reference {:.1} ± {:.1}, other {:.1} ± {:.1}",
                    x.0, x.1, y.0, y.1
                );
                note((x.0 - y.0).abs() / bound, why);
            }
            let tail = a.len().saturating_sub(10);
            let fin = |c: &[(f64, f64)]| c[tail..].iter().map(|p| p.0).sum::<f64>() / (c.len() - tail) as f64;
            let se = |c: &[(f64, f64)]| c[tail..].iter().map(|p| p.1).sum::<f64>() / (c.len() - tail) as f64;
            let (fa, fb) = (fin(&a), fin(&b));
            let bound = 3.0 * (se(&a).powi(2) + se(&b).powi(2)).sqrt() + 1e-9;
            note((fa - fb).abs() / bound, format!("{cond} {name}: final reference {fa:.2} vs other {fb:.2}"));
        }
    }
    Ok(CheckResult {
        name: "curves",
        what: format!("{} worlds, {trials} trials, a test block of {test} every {every}", batch.worlds.len()),
        allowed_diverged: comparison.diverged.len(),
        comparison,
        worst_curve_vs_bound: Some(worst),
        failure,
    })
}

/// The curve check at `scale`; `slow`: the backend is slow here (the workgroup kernel on a CPU
/// adapter), so fewer trials.
pub fn curves_at(reference: Make, other: Make, scale: Scale, slow: bool) -> Result<CheckResult> {
    match (scale, slow) {
        (Scale::Full, false) => curves(reference, other, 5, 1000, 100, 20),
        (Scale::Full, true) => curves(reference, other, 5, 300, 100, 20),
        (Scale::Quick, _) => curves(reference, other, 3, 60, 30, 10),
    }
}

/// Trials the `trained` check trains for on the CPU before the two backends take over.
pub const TRAINED_TRIALS: u32 = 1000;

/// Where the `trained` check puts the hand with the food in it: 0.42 from the mouth (0, 0),
/// inside the eating radius (0.5), so a held food is eaten unless the arm carries it away.
const NEAR_MOUTH: [f32; 2] = [0.3, 0.3];

/// Worlds trained for 1,000 trials on the CPU, loaded into both backends, one block; their
/// events must be identical (none may diverge), their weights and state within tolerance.
/// After 1,000 trials the worlds touch the food but do not yet eat (that takes thousands
/// more), so every other world starts the block's first trial with the food in its hand near
/// the mouth: its trained grasp then holds it or not, and its arm carries it to be eaten,
/// away, or drops it. Fails too if no world ate in the block.
pub fn trained(reference: Make, other: Make, scale: Scale) -> Result<CheckResult> {
    let (n, train) = match scale {
        Scale::Full => (32, 10),
        Scale::Quick => (12, 5),
    };
    let batch = bench_batch(n)?;
    let mut cpu = CpuBackend::new(batch.grids, batch.params());
    cpu.run_block(BlockSpec { train_target: TRAINED_TRIALS, test_trials: 0 })?;
    let (mut states, weights) = (cpu.states()?, cpu.weights()?);
    for (s, w) in states.iter_mut().zip(&batch.worlds).step_by(2) {
        let w = &w.params.world;
        s.joints = geometry::inverse_kinematics(w, NEAR_MOUTH).expect("the arm reaches near its mouth");
        s.food = geometry::hand_position(w, s.joints);
    }
    let (mut a, mut b) = (reference(&batch)?, other(&batch)?);
    a.load(&states, &weights)?;
    b.load(&states, &weights)?;
    let spec = BlockSpec { train_target: TRAINED_TRIALS + train, test_trials: 5 };
    let (comparison, m, _) = compare(&batch, a.as_mut(), b.as_mut(), &[spec])?;
    let eaten: u32 = m[0].iter().map(|m| m.eaten + m.train_eaten).sum();
    let failure = (eaten == 0).then(|| "trained: no world ate in the block, so eating went unchecked".to_string());
    Ok(CheckResult {
        name: "trained",
        what: format!("{n} worlds trained {TRAINED_TRIALS} trials on the CPU, half with the food in hand, then {train} training and 5 test trials; {eaten} eaten"),
        comparison,
        allowed_diverged: 0,
        worst_curve_vs_bound: None,
        failure,
    }
    .judge())
}
