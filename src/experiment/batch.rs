//! A batch: the worlds of one run, each with its own condition, seed and parameters.
//! A sweep is a batch whose worlds differ in more than condition and seed.

use crate::error::{Error, Result};
use crate::experiment::conditions::WeightAxis;
use crate::experiment::config::{check_onsets, validate_params, Condition, Config, RunConfig};
use crate::experiment::shard::Shard;
use crate::records::{Grids, Params};
use crate::run_dir::metrics::{final_value, mean, peak, trials_to, BlockRow};
use crate::run_dir::summary::{common_reach, groups, Summary, WorldSummary};
use crate::run_dir::{Checkpoint, Row};

#[derive(Clone, Debug, PartialEq)]
pub struct World {
    /// The world's number in the whole batch (its row in curves.csv), also in a shard.
    pub index: usize,
    pub condition: Condition,
    pub seed: u32,
    pub params: Params,
    /// The values of its sweep point, in `Batch::axes`' order: what curves and summaries record.
    pub axes: Vec<f64>,
}

#[derive(Clone, Debug)]
pub struct Batch {
    pub grids: Grids,
    pub run: RunConfig,
    pub worlds: Vec<World>,
    /// Sweep keys, in column order.
    pub axes: Vec<String>,
    /// The sweep's successive halving (`[sweep.halving]`), if any.
    pub halving: Option<crate::experiment::sweep::Halving>,
}

impl Batch {
    /// conditions × sweep points (crate::experiment::sweep) × seeds, in that nesting order.
    pub fn from_config(c: &Config) -> Result<Batch> {
        Batch::shard(c, Shard::WHOLE)
    }

    /// The worlds of one shard of the config's batch (crate::experiment::shard), numbered as in the whole.
    pub fn shard(c: &Config, shard: Shard) -> Result<Batch> {
        let halving = c.sweep.halving().cloned();
        if halving.is_some() && !shard.is_whole() {
            return Err(crate::error::OptionsError::Conflict { flag: "--shard", why: "halving ranks every point of the sweep at each rung, so it runs as one batch: it cannot be split into shards (--shard, slurm submit --shards); run it whole, or drop [sweep.halving] to shard the full sweep".into() }.into());
        }
        let axes = c.sweep.keys();
        // The axes over a condition's weights (crate::experiment::conditions::WeightAxis), by
        // their column; config validation checked them.
        let weights: Vec<(usize, WeightAxis)> = axes
            .iter()
            .enumerate()
            .filter_map(|(j, k)| Some((j, WeightAxis::parse(k)?.expect("the config's sweep axes were validated"))))
            .collect();
        let base = c.params(0, 0);
        let mut points = Vec::new();
        for values in c.sweep.points(&base)? {
            let mut q = base;
            for (key, &v) in axes.iter().zip(&values) {
                q.set(key, v).expect("crate::experiment::sweep checked the value");
            }
            validate_params(&q)?;
            check_onsets(&q, c.run.trials)?;
            points.push((q, values));
        }
        // A point's weights are its condition's table, then the point's values of the axes
        // over that condition: the swept value wins, in that condition's worlds only.
        let terms = |condition: Condition, p: &Params, values: &[f64]| {
            let mut t = c.terms(condition);
            for (j, axis) in weights.iter().filter(|(_, a)| a.condition == condition.name()) {
                axis.apply(&mut t, values[*j] as f32);
            }
            t.with_distractor_gain(p.learning.distractor_gain)
        };
        if !weights.is_empty() {
            distinct_worlds(c, &axes, &points, &terms)?;
        }
        let mut worlds = Vec::new();
        let mut index = 0;
        for &condition in &c.run.conditions {
            for (p, values) in &points {
                for k in 0..c.run.seeds {
                    if shard.holds(index) {
                        let seed = c.run.first_seed.wrapping_add(k);
                        let terms = terms(condition, p, values);
                        let params = Params { condition: condition.id(), seed, terms, ..*p };
                        worlds.push(World { index, condition, seed, params, axes: values.clone() });
                    }
                    index += 1;
                }
            }
        }
        if worlds.is_empty() {
            return Err(Error::EmptyShard { shard: shard.to_string(), worlds: index });
        }
        Ok(Batch { grids: c.grids, run: c.run.clone(), worlds, axes, halving })
    }

    pub fn params(&self) -> Vec<Params> {
        self.worlds.iter().map(|w| w.params).collect()
    }

    /// How many worlds the config's whole batch has, counted without building it (a batch too
    /// large for memory is refused by this count, crate::experiment::memory).
    pub fn count(c: &Config) -> u64 {
        c.run.conditions.len() as u64 * c.sweep.count() * c.run.seeds as u64
    }

    /// The values of the sweep axes for one world: its point's.
    pub fn axis_values(&self, world: usize) -> Vec<f64> {
        self.worlds[world].axes.clone()
    }

    /// The curves' rows of the worlds `which` (indices into `worlds`) for the block that
    /// ended after `trial` training trials, `rows` theirs.
    pub fn rows(&self, which: &[usize], trial: u32, rows: &[BlockRow]) -> Vec<Row> {
        which
            .iter()
            .zip(rows)
            .map(|(&i, r)| {
                let w = &self.worlds[i];
                Row {
                    world: w.index,
                    condition: w.condition,
                    seed: w.seed,
                    trial,
                    block: *r,
                    axes: self.axis_values(i),
                }
            })
            .collect()
    }

    /// The worlds (indices into `worlds`) of the first `seeds` seeds of every condition and
    /// sweep point: those `train --snapshot-seeds` keeps.
    pub fn first_seeds(&self, seeds: u32) -> Vec<u32> {
        let first = self.run.first_seed;
        (0..self.worlds.len() as u32).filter(|&i| self.worlds[i as usize].seed.wrapping_sub(first) < seeds).collect()
    }

    /// The summary of a finished run from its last checkpoint.
    pub fn summarize(&self, at: &Checkpoint, wall: f64) -> Summary {
        let batch = self;
        let (perf, trials) = (&at.perf, &at.block_trials);
        // Once per geometry, not per world: 40,000 inverse kinematics each, which a sweep of
        // 65,536 points at one geometry would otherwise repeat at every rung.
        let mut reach: std::collections::HashMap<Vec<u8>, f64> = std::collections::HashMap::new();
        let mut reach_of = |w: &crate::records::WorldParams| {
            *reach
                .entry(bytemuck::bytes_of(w).to_vec())
                .or_insert_with(|| crate::model::geometry::reachable_fraction(w))
        };
        let per_world: Vec<WorldSummary> = batch
            .worlds
            .iter()
            .enumerate()
            .map(|(i, w)| WorldSummary {
                world: w.index,
                condition: w.condition,
                seed: w.seed,
                axes: batch.axes.iter().cloned().zip(batch.axis_values(i)).collect(),
                final_perf: final_value(&perf[i]),
                trials_to_50: trials_to(&perf[i], trials, 50.0),
                diverged_by: at.diverged[i],
                reachable_fraction: reach_of(&w.params.world),
                peak_perf: peak(&perf[i], trials).map(|p| p.0),
                peak_at: peak(&perf[i], trials).map(|p| p.1),
                auc: (!perf[i].is_empty()).then(|| mean(&perf[i])),
                trap: None,
                stopped_at: at.stopped.get(i).copied().flatten(),
            })
            .collect();
        Summary {
            backend: at.backend.clone(),
            backend_ids: at.backend_ids.clone(),
            trials: batch.run.trials,
            worlds: batch.worlds.len(),
            wall_seconds: wall,
            reachable_fraction: common_reach(&per_world),
            conditions: groups(&per_world),
            per_world,
        }
    }
}

/// Refuses a sweep in which two points give one condition the same worlds: an axis over
/// another condition's weights leaves this one's alone, and identical worlds are not more
/// seeds.
fn distinct_worlds(
    c: &Config,
    axes: &[String],
    points: &[(Params, Vec<f64>)],
    terms: &dyn Fn(Condition, &Params, &[f64]) -> crate::records::Terms,
) -> Result<()> {
    for &condition in &c.run.conditions {
        let mut seen = std::collections::HashMap::new();
        for (i, (p, values)) in points.iter().enumerate() {
            let world = Params { condition: condition.id(), terms: terms(condition, p, values), ..*p };
            if let Some(first) = seen.insert(bytemuck::bytes_of(&world).to_vec(), i) {
                let at = |i: usize| -> String {
                    axes.iter().zip(&points[i].1).map(|(k, v)| format!("{k} = {v}")).collect::<Vec<_>>().join(", ")
                };
                return Err(crate::error::ConfigError::Sweep(format!(
                    "points {first} ({}) and {i} ({}) give condition `{condition}` the same worlds, since no axis that differs there varies it (an axis over conditions.NAME varies only NAME's worlds); identical worlds are not more seeds: run `{condition}` apart, or sweep its own weights too",
                    at(first),
                    at(i)
                ))
                .into());
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sweeps_onset_past_the_run_is_refused_naming_the_key() {
        let sets = ["run.trials=1000".into(), "sweep.axes={ \"learning.arrival_pay_from\" = [0.0, 1001.0] }".into()];
        let c = Config::load(None, &sets).unwrap();
        let m = Batch::from_config(&c).unwrap_err().to_string();
        assert!(m.contains("learning.arrival_pay_from") && m.contains("at most run.trials, 1000"), "{m}");
    }

    #[test]
    fn paper_batch_is_conditions_times_seeds() {
        let b = Batch::from_config(&Config::paper()).unwrap();
        assert_eq!(b.worlds.len(), 30);
        assert_eq!(b.worlds[0].condition, Condition::Extrinsic);
        assert_eq!(b.worlds[29].condition, Condition::Intrinsic);
        assert_eq!(b.worlds[29].seed, 10);
        assert!(b.axes.is_empty());
        assert_eq!(Batch::count(&Config::paper()), 30);
    }

    #[test]
    fn a_shard_keeps_the_whole_batchs_numbers() {
        let c = Config::paper();
        let whole = Batch::from_config(&c).unwrap();
        let part = Batch::shard(&c, Shard { index: 1, count: 4 }).unwrap();
        let indices: Vec<usize> = part.worlds.iter().map(|w| w.index).collect();
        assert_eq!(indices, vec![1, 5, 9, 13, 17, 21, 25, 29]);
        for w in &part.worlds {
            assert_eq!(*w, whole.worlds[w.index]);
        }
        let e = Batch::shard(&c, Shard { index: 30, count: 31 }).unwrap_err().to_string();
        assert!(e.contains("shard 30/31 holds no worlds: the batch has only 30"), "{e}");
    }

    #[test]
    fn sweep_axes_multiply_and_are_checked() {
        let mut c = Config::paper();
        c.run.seeds = 2;
        c.sweep.axes.insert("learning.Re".into(), vec![5.0, 30.0].into());
        c.sweep.axes.insert("world.eat_radius".into(), vec![0.5, 1.0].into());
        c.sweep.axes.insert("learning.eta_p".into(), vec![0.00008].into());
        let b = Batch::from_config(&c).unwrap();
        assert_eq!(b.worlds.len(), 3 * 2 * 2 * 2);
        assert_eq!(b.axes, vec!["learning.Re", "learning.eta_p", "world.eat_radius"]);
        // Values read back as written, not as the f32 widened (8.000000525498762e-5).
        assert_eq!(b.axis_values(0), vec![5.0, 0.00008, 0.5]);
        assert_eq!(b.axis_values(2), vec![5.0, 0.00008, 1.0]);
        assert_eq!(b.axis_values(4), vec![30.0, 0.00008, 0.5]);
        c.sweep.axes.insert("learning.eta_p".into(), vec![-1.0].into());
        assert!(Batch::from_config(&c).unwrap_err().to_string().contains("learning.eta_p"));
        c.sweep.axes.remove("learning.eta_p");
        c.sweep.axes.insert("learning.nope".into(), vec![1.0].into());
        assert!(Batch::from_config(&c).unwrap_err().to_string().contains("learning.nope"));
    }

    #[test]
    fn a_config_defines_sets_and_runs_its_own_condition() {
        use crate::experiment::conditions::terms;
        use crate::records::Condition;
        let sets = [
            "conditions.mix = { unpredicted = 0.5 }",
            "conditions.mix.progress=0.5",
            "conditions.touchy.on=[0, 0, 1]",
            "run.conditions=[\"intrinsic\", \"mix\"]",
            "learning.distractor_gain=2",
            "run.seeds=1",
        ];
        let c = Config::load(None, &sets.map(String::from)).unwrap();
        assert_eq!(terms(&c.conditions, Condition::named("mix")).unpredicted, [0.5; 3]);
        let b = Batch::from_config(&c).unwrap();
        let (intrinsic, mix) = (b.worlds[0].params.terms, b.worlds[1].params.terms);
        assert_eq!(
            (b.worlds[1].condition.name(), b.worlds[1].params.condition),
            ("mix", crate::records::CONDITION_OWN)
        );
        assert_eq!((mix.unpredicted, mix.progress, mix.gain), ([0.5; 3], [0.5; 3], [1.0, 2.0, 1.0]));
        assert_eq!((intrinsic.unpredicted, intrinsic.gain), ([1.0; 3], [1.0, 2.0, 1.0]));
        // What a run records reads back as the same config.
        assert_eq!(Config::layered(Some((&c.to_toml(), "config.toml")), &[]).unwrap(), c);
        let e = Config::load(None, &["conditions.mix.progres=1".into(), "run.conditions=[\"mix\"]".into()]);
        assert!(e.unwrap_err().to_string().contains("conditions.mix.progres: unknown term"));
    }

    #[test]
    fn a_swept_weight_wins_over_its_conditions_own_in_that_conditions_worlds() {
        let text = "[run]\nconditions = [\"mix\", \"other\"]\nseeds = 2\n[learning]\ndistractor_gain = 2.0\n\
            [conditions.mix]\nunpredicted = [1, 0.5, 1]\nprogress = 0.25\ngain = [1, 1, 2]\n\
            [conditions.other]\non = 1\n\
            [sweep]\nmethod = \"list\"\n[sweep.axes]\n\"conditions.mix.progress\" = [0.5, 0.75]\n\
            \"conditions.mix.unpredicted.touch\" = [0.0, 0.1]\n\"conditions.other.gain.distractor\" = [3.0, 0.0]\n";
        let c = Config::layered(Some((text, "test.toml")), &[]).unwrap();
        let b = Batch::from_config(&c).unwrap();
        assert_eq!(
            b.axes,
            ["conditions.mix.progress", "conditions.mix.unpredicted.touch", "conditions.other.gain.distractor"]
        );
        // conditions × points × seeds: mix at point 0 (2 seeds), at point 1, then other.
        assert_eq!(b.worlds.len(), 8);
        let (mix0, mix1, other0, other1) = (&b.worlds[0], &b.worlds[2], &b.worlds[4], &b.worlds[6]);
        // The swept value wins on its sensors; the table's value stays on the others.
        assert_eq!((mix0.params.terms.progress, mix0.params.terms.unpredicted), ([0.5; 3], [1.0, 0.5, 0.0]));
        assert_eq!((mix1.params.terms.progress, mix1.params.terms.unpredicted), ([0.75; 3], [1.0, 0.5, 0.1]));
        // An axis over `other` leaves mix's gain alone, and a swept gain is still times
        // learning.distractor_gain, as the table's is.
        assert_eq!(mix0.params.terms.gain, [1.0, 2.0, 2.0]);
        assert_eq!((other0.params.terms.gain, other1.params.terms.gain), ([1.0, 6.0, 1.0], [1.0, 0.0, 1.0]));
        assert_eq!(other0.params.terms.on, [1.0; 3]);
        assert_eq!(other0.params.terms.progress, [0.0; 3], "mix's axes leave other's worlds alone");
        // Each world carries its condition's name, and records its point's values, those of
        // the axes over the other condition too (as curves.csv's and summary.json's columns).
        assert_eq!((mix1.condition.name(), mix1.params.condition), ("mix", crate::records::CONDITION_OWN));
        assert_eq!(other0.condition.name(), "other");
        assert_eq!(b.axis_values(2), vec![0.75, 0.1, 0.0]);
        assert_eq!(b.axis_values(4), vec![0.5, 0.0, 3.0]);
        // The run's config.toml reads back as the same sweep.
        assert_eq!(Config::layered(Some((&c.to_toml(), "config.toml")), &[]).unwrap(), c);
    }

    #[test]
    fn a_sweep_that_leaves_a_conditions_worlds_alone_is_refused() {
        let text = "[run]\nconditions = [\"intrinsic\", \"mix\"]\n[conditions.mix]\nprogress = 0.5\n\
            [sweep.axes]\n\"conditions.mix.unpredicted\" = [0.5, 1.0]\n";
        let c = Config::layered(Some((text, "test.toml")), &[]).unwrap();
        let e = Batch::from_config(&c).unwrap_err().to_string();
        assert!(
            e.contains("points 0 (conditions.mix.unpredicted = 0.5) and 1 (conditions.mix.unpredicted = 1) give condition `intrinsic` the same worlds"),
            "{e}"
        );
        // A grid crossing it with learning.Re repeats intrinsic's worlds at each Re; a list
        // that moves learning.Re with it gives every point other worlds of both conditions.
        let grid = format!("{text}\"learning.Re\" = [5.0, 10.0]\n");
        let e = Batch::from_config(&Config::layered(Some((&grid, "test.toml")), &[]).unwrap()).unwrap_err();
        assert!(e.to_string().contains("points 0 (conditions.mix.unpredicted = 0.5, learning.Re = 5) and 2"), "{e}");
        let list = grid.replace("[sweep.axes]", "[sweep]\nmethod = \"list\"\n[sweep.axes]");
        let b = Batch::from_config(&Config::layered(Some((&list, "test.toml")), &[]).unwrap()).unwrap();
        assert_eq!(b.worlds.len(), 2 * 2 * 10);
        // A preset's weights are not axes.
        let text = "[sweep.axes]\n\"conditions.intrinsic.progress\" = [0.5]\n";
        let e = Config::layered(Some((text, "test.toml")), &[]).unwrap_err();
        assert!(e.to_string().contains("`intrinsic` is a preset, whose weights are fixed"), "{e}");
    }
}
