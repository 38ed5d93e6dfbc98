//! A batch: the worlds of one run, each with its own condition, seed and parameters.
//! A sweep is a batch whose worlds differ in more than condition and seed.

use crate::error::{Error, Result};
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
        let base = c.params(0, 0);
        let mut points = Vec::new();
        for values in c.sweep.points(&base)? {
            let mut q = base;
            for (key, &v) in axes.iter().zip(&values) {
                q.set(key, v).expect("crate::experiment::sweep checked the value");
            }
            validate_params(&q)?;
            check_onsets(&q, c.run.trials)?;
            points.push(q);
        }
        let mut worlds = Vec::new();
        let mut index = 0;
        for &condition in &c.run.conditions {
            for p in &points {
                for k in 0..c.run.seeds {
                    if shard.holds(index) {
                        let seed = c.run.first_seed.wrapping_add(k);
                        let terms = c.terms(condition).with_distractor_gain(p.learning.distractor_gain);
                        let params = Params { condition: condition.id(), seed, terms, ..*p };
                        worlds.push(World { index, condition, seed, params });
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

    /// The values of the sweep axes for one world.
    pub fn axis_values(&self, world: usize) -> Vec<f64> {
        self.axes.iter().map(|k| self.worlds[world].params.get(k).expect("axis key")).collect()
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

#[cfg(test)]
mod tests {
    use super::*;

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
}
