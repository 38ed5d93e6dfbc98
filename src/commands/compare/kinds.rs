//! The tests of a family (`family`) beyond a difference of two groups, on the seeds of run
//! groups: an interaction of four groups (the exact sign-flip test, a MOVER interval) and a
//! log-rank test of two groups' times to 50% (exact, paired or independent).

use super::{members, CompareError, GroupRef};
use crate::run_dir::WorldSummary;
use crate::stats::{
    difference_of_differences, logrank_paired, logrank_permutation, newcombe_independent, newcombe_paired, pearson,
    sign_flip, Difference, Time, Z_95,
};
use std::collections::BTreeMap;

/// One group of seeds as a test of a family reads it: each seed's world.
#[derive(Clone, Debug)]
pub struct Seeds {
    pub spec: String,
    pub worlds: BTreeMap<u32, WorldSummary>,
    /// The trials the run trained, where a world that never reached 50% is censored (a
    /// world stopped by successive halving: at its rung).
    pub trials: u32,
}

impl Seeds {
    /// The worlds of group `spec` (one group: a side that pools runs has no single seed each).
    pub fn read(spec: &str) -> crate::Result<Seeds> {
        if spec.contains('+') {
            return Err(CompareError::BadGroup {
                spec: spec.to_string(),
                why: "an interaction or a log-rank test pairs seeds of one group per side, not a pool (`+`)".into(),
            }
            .into());
        }
        let g: GroupRef = spec.parse()?;
        let summary = crate::run_dir::RunDir::read(&g.dir).summary()?;
        let found = members(&summary, &g);
        if found.is_empty() {
            // The error `compare` gives, with the run's groups listed.
            super::side(&g)?;
        }
        let mut worlds = BTreeMap::new();
        for w in found {
            if worlds.insert(w.seed, w.clone()).is_some() {
                return Err(CompareError::BadGroup {
                    spec: spec.to_string(),
                    why: format!("seed {} appears twice: name the sweep point, so that each seed is once", w.seed),
                }
                .into());
            }
        }
        Ok(Seeds { spec: spec.to_string(), worlds, trials: summary.trials })
    }

    /// Its seeds that learned (final >= 50%), of its seeds.
    pub fn learned(&self) -> (u64, u64) {
        (self.worlds.values().filter(|w| w.learned()).count() as u64, self.worlds.len() as u64)
    }

    /// Each seed's time to 50%, or its censoring at the trials it ran.
    pub(super) fn times(&self) -> Vec<Time> {
        self.worlds
            .values()
            .map(|w| match w.trials_to_50 {
                Some(t) => Time { t: t as f64, event: true },
                None => Time { t: w.stopped_at.unwrap_or(self.trials) as f64, event: false },
            })
            .collect()
    }

    /// Its seeds that reached 50% within the run, of its seeds.
    pub(super) fn reached(&self) -> (u64, u64) {
        (self.worlds.values().filter(|w| w.trials_to_50.is_some()).count() as u64, self.worlds.len() as u64)
    }

    fn same_seeds(&self, other: &Seeds) -> bool {
        self.worlds.keys().eq(other.worlds.keys())
    }
}

/// The paired difference of `a` and `b` (the same seeds), by `outcome`: Newcombe's interval.
fn paired_difference(a: &Seeds, b: &Seeds, outcome: impl Fn(&WorldSummary) -> bool) -> Difference {
    let (mut both, mut only_a, mut only_b, mut neither) = (0, 0, 0, 0);
    for (seed, w) in &a.worlds {
        match (outcome(w), outcome(&b.worlds[seed])) {
            (true, true) => both += 1,
            (true, false) => only_a += 1,
            (false, true) => only_b += 1,
            (false, false) => neither += 1,
        }
    }
    newcombe_paired(both, only_a, only_b, neither, Z_95)
}

/// An interaction: per seed d = (a − b) − (c − d) of learned (1) or not (0).
#[derive(Clone, Debug)]
pub struct Interaction {
    /// The groups a, b, c, d.
    pub groups: [Seeds; 4],
    /// Each seed's d, in seed order.
    pub d: Vec<i64>,
    /// The one-sided p of the exact sign-flip test that the mean d is positive.
    pub p: f64,
    /// The mean d with its MOVER 95% interval.
    pub effect: Difference,
    /// The correlation of the seeds' two differences, which the interval recovers.
    pub r: f64,
}

impl Interaction {
    pub fn new(groups: [Seeds; 4]) -> Result<Interaction, String> {
        if let Some(g) = groups[1..].iter().find(|g| !g.same_seeds(&groups[0])) {
            return Err(format!("an interaction pairs by seed: {} has other seeds than {}", g.spec, groups[0].spec));
        }
        if groups[0].worlds.is_empty() {
            return Err("an interaction of no seeds".into());
        }
        let one = |g: &Seeds, seed: &u32| g.worlds[seed].learned() as i64;
        let (mut first, mut second) = (Vec::new(), Vec::new());
        for seed in groups[0].worlds.keys() {
            first.push(one(&groups[0], seed) - one(&groups[1], seed));
            second.push(one(&groups[2], seed) - one(&groups[3], seed));
        }
        let d: Vec<i64> = first.iter().zip(&second).map(|(x, y)| x - y).collect();
        let as_f64 = |v: &[i64]| v.iter().map(|&x| x as f64).collect::<Vec<f64>>();
        let r = pearson(&as_f64(&first), &as_f64(&second));
        let learned = |w: &WorldSummary| w.learned();
        let effect = difference_of_differences(
            paired_difference(&groups[0], &groups[1], learned),
            paired_difference(&groups[2], &groups[3], learned),
            r,
        );
        Ok(Interaction { p: sign_flip(&d), groups, d, effect, r })
    }
}

/// A log-rank test of two groups' times to 50%.
#[derive(Clone, Debug)]
pub struct LogRank {
    pub a: Seeds,
    pub b: Seeds,
    /// Whether the two share their seeds (the swaps within seeds) or not (relabellings).
    pub paired: bool,
    /// U: a's observed minus expected events (reachings of 50%); positive where a reaches
    /// sooner.
    pub u: f64,
    /// The exact two-sided p.
    pub p: f64,
    /// The fractions that reached 50% within the run, a minus b, with Newcombe's interval.
    pub effect: Difference,
}

/// The most sums the independent log-rank distribution may hold (about 100 bytes each).
const LOGRANK_STATES: usize = 20_000_000;

impl LogRank {
    pub fn new(a: Seeds, b: Seeds) -> Result<LogRank, String> {
        let (ta, tb) = (a.times(), b.times());
        let paired = a.same_seeds(&b);
        let (u, p, effect) = if paired {
            let (u, _, two) = logrank_paired(&ta, &tb);
            (u, two, paired_difference(&a, &b, |w| w.trials_to_50.is_some()))
        } else {
            let (u, _, two) = logrank_permutation(&ta, &tb, LOGRANK_STATES).map_err(|states| {
                format!(
                    "the permutation distribution of {} and {} passed {LOGRANK_STATES} sums ({states})",
                    a.spec, b.spec
                )
            })?;
            let ((ka, na), (kb, nb)) = (a.reached(), b.reached());
            (u, two, newcombe_independent(ka, na, kb, nb, Z_95))
        };
        Ok(LogRank { a, b, paired, u, p, effect })
    }
}
