//! `cumulearn compare RUN[:GROUP][+RUN[:GROUP]...] RUN[:GROUP][+...]`: whether two groups of
//! seeds learn the task equally often, by the exact test that fits how they were sampled. A
//! side may pool groups of several runs (`A+B`): samples of one configuration on disjoint
//! seeds, counted together.
//!
//! A seed learns (final performance >= 50%) or it does not, so each group is k of n. Two
//! groups with the same seeds share their random placements (the generator's key is the
//! seed, docs/model.md §5): two conditions or readings of one run, or two runs on the same
//! seeds. Their outcomes are paired by seed and compared by the exact sign test (McNemar) on
//! the seeds where they differ. Groups of different seeds are independent samples: Fisher's
//! exact test on the 2 × 2 table. Sides that pool as many groups each, the i-th of one
//! against the i-th of the other, on seed sets that differ, are strata: the exact conditional
//! test of a common odds ratio with each seed set a stratum (`stats::stratified_exact`).
//!
//! Every comparison gives the difference of the fractions that learn, first minus second,
//! with Newcombe's 95% interval (paired where the seeds are shared; on the pooled counts
//! otherwise) beside its p.

pub use crate::error::CompareError;
use crate::experiment::config::Condition;
use crate::run_dir::{Summary, WorldSummary};
use crate::stats::{
    clopper_pearson, fisher_exact, newcombe_independent, newcombe_paired, sign_test, stratified_exact, Difference,
    Table, Z_95,
};
use std::collections::BTreeMap;
use std::path::PathBuf;

mod family;
mod kinds;
pub use family::{family, two_stage, Family, FamilyResult, Kind, Outcome};
pub use kinds::{Interaction, LogRank, Seeds};

/// A group of a run's worlds: its condition and sweep values where named, every world's
/// otherwise.
#[derive(Clone, Debug, PartialEq)]
pub struct GroupRef {
    pub dir: PathBuf,
    pub condition: Option<Condition>,
    pub axes: Vec<(String, f64)>,
    /// As the user wrote it, for messages.
    pub spec: String,
}

impl std::str::FromStr for GroupRef {
    type Err = CompareError;

    /// `RUN_DIR[:CONDITION[,AXIS=VALUE...]]`.
    fn from_str(spec: &str) -> Result<GroupRef, CompareError> {
        let bad = |why: String| CompareError::BadGroup { spec: spec.to_string(), why };
        let (dir, group) = match spec.rsplit_once(':') {
            Some((d, g)) => (d, Some(g)),
            None => (spec, None),
        };
        if dir.is_empty() {
            return Err(bad("no run directory".into()));
        }
        let (mut condition, mut axes) = (None, Vec::new());
        for part in group.unwrap_or("").split(',').filter(|p| !p.is_empty()) {
            match part.split_once('=') {
                Some((k, v)) => {
                    let v: f64 = v.parse().map_err(|_| bad(format!("{v:?} is not a number")))?;
                    axes.push((k.to_string(), v));
                }
                None => {
                    let c: Condition = part.parse().map_err(bad)?;
                    condition = Some(c);
                }
            }
        }
        Ok(GroupRef { dir: PathBuf::from(dir), condition, axes, spec: spec.to_string() })
    }
}

/// One side as written: one group, or several joined by `+` and pooled.
#[derive(Clone, Debug, PartialEq)]
pub struct Pooled(pub Vec<GroupRef>);

impl std::str::FromStr for Pooled {
    type Err = CompareError;

    fn from_str(spec: &str) -> Result<Pooled, CompareError> {
        spec.split('+').map(str::parse).collect::<Result<Vec<GroupRef>, _>>().map(Pooled)
    }
}

/// One side of a comparison.
#[derive(Clone, Debug, PartialEq)]
pub struct Side {
    pub spec: String,
    /// Learned or not, per seed.
    pub outcomes: BTreeMap<u32, bool>,
    pub learned: u64,
    pub seeds: u64,
    /// Exact 95% interval of the fraction that learns, in %.
    pub interval: (f64, f64),
}

/// The test that fits the two groups, and its two-sided p-value.
#[derive(Clone, Debug, PartialEq)]
pub enum Test {
    /// Same seeds: the seeds where exactly one group learned.
    Sign { only_first: u64, only_second: u64 },
    /// Different seeds.
    Fisher,
    /// Strata of seed sets (the i-th group of each side), some on different seeds: the exact
    /// conditional test of a common odds ratio.
    Stratified { strata: usize },
}

#[derive(Clone, Debug, PartialEq)]
pub struct Comparison {
    pub a: Side,
    pub b: Side,
    pub test: Test,
    pub p: f64,
    /// The fraction that learned, first minus second, with its 95% interval (Newcombe's).
    pub difference: Difference,
}

/// The worlds of `summary` in `g`.
fn members<'a>(summary: &'a Summary, g: &GroupRef) -> Vec<&'a WorldSummary> {
    summary
        .per_world
        .iter()
        .filter(|w| g.condition.is_none_or(|c| w.condition == c))
        .filter(|w| g.axes.iter().all(|(k, v)| w.axes.get(k) == Some(v)))
        .collect()
}

/// One side, from its runs' summaries: the seeds of every group, counted together (paired
/// only where no seed repeats).
pub fn pooled_side(groups: &Pooled) -> crate::Result<Side> {
    let mut outcomes: Vec<(u32, bool)> = Vec::new();
    for g in &groups.0 {
        let s = side(g)?;
        if s.outcomes.is_empty() {
            // A group that repeats a seed: only its count is known.
            outcomes.extend((0..s.seeds).map(|i| (u32::MAX, i < s.learned)));
        } else {
            outcomes.extend(s.outcomes);
        }
    }
    let learned = outcomes.iter().filter(|o| o.1).count() as u64;
    let seeds = outcomes.len() as u64;
    let (lo, hi) = clopper_pearson(learned, seeds, 0.05);
    let by_seed: BTreeMap<u32, bool> = outcomes.iter().copied().collect();
    Ok(Side {
        spec: groups.0.iter().map(|g| g.spec.as_str()).collect::<Vec<_>>().join(" + "),
        outcomes: if by_seed.len() as u64 == seeds { by_seed } else { BTreeMap::new() },
        learned,
        seeds,
        interval: (100.0 * lo, 100.0 * hi),
    })
}

/// One side, from its run's summary.
pub fn side(g: &GroupRef) -> crate::Result<Side> {
    let summary = crate::run_dir::RunDir::read(&g.dir).summary()?;
    let worlds = members(&summary, g);
    if worlds.is_empty() {
        let have: Vec<String> = summary
            .conditions
            .iter()
            .map(|c| {
                let axes: Vec<String> = c.axes.iter().map(|(k, v)| format!("{k}={v}")).collect();
                std::iter::once(c.condition.to_string()).chain(axes).collect::<Vec<_>>().join(",")
            })
            .collect();
        return Err(CompareError::NoWorlds { spec: g.spec.clone(), dir: g.dir.clone(), have: have.join("; ") }.into());
    }
    let mut outcomes = BTreeMap::new();
    for w in &worlds {
        outcomes.insert(w.seed, w.learned());
    }
    let learned = worlds.iter().filter(|w| w.learned()).count() as u64;
    let seeds = worlds.len() as u64;
    let (lo, hi) = clopper_pearson(learned, seeds, 0.05);
    // A seed repeated within the group (a group that spans sweep points) cannot be paired.
    let unique = outcomes.len() as u64 == seeds;
    Ok(Side {
        spec: g.spec.clone(),
        outcomes: if unique { outcomes } else { BTreeMap::new() },
        learned,
        seeds,
        interval: (100.0 * lo, 100.0 * hi),
    })
}

/// Compares two sides: paired by seed where both have exactly the same seeds (each once),
/// independent otherwise.
pub fn compare_sides(a: Side, b: Side) -> Comparison {
    let paired = !a.outcomes.is_empty() && a.outcomes.keys().eq(b.outcomes.keys());
    let (test, p, difference) = if paired {
        let only_first = a.outcomes.iter().filter(|(s, &l)| l && !b.outcomes[s]).count() as u64;
        let only_second = a.outcomes.iter().filter(|(s, &l)| !l && b.outcomes[s]).count() as u64;
        let both = a.outcomes.iter().filter(|(s, &l)| l && b.outcomes[s]).count() as u64;
        let neither = a.seeds - both - only_first - only_second;
        let d = newcombe_paired(both, only_first, only_second, neither, Z_95);
        (Test::Sign { only_first, only_second }, sign_test(only_first, only_second), d)
    } else {
        let d = newcombe_independent(a.learned, a.seeds, b.learned, b.seeds, Z_95);
        (Test::Fisher, fisher_exact(a.learned, a.seeds - a.learned, b.learned, b.seeds - b.learned), d)
    };
    Comparison { a, b, test, p, difference }
}

/// The strata of two sides that pool as many groups each: the i-th group of one against
/// the i-th of the other, one table per seed where the two share their seeds (a paired
/// stratum), one table otherwise. `None` where the sides cannot be stratified so.
fn strata(a: &[Side], b: &[Side]) -> Option<Vec<Table>> {
    if a.len() != b.len() || a.len() < 2 {
        return None;
    }
    let mut tables = Vec::new();
    for (x, y) in a.iter().zip(b) {
        if !x.outcomes.is_empty() && x.outcomes.keys().eq(y.outcomes.keys()) {
            tables
                .extend(crate::stats::permutation::paired_strata(x.outcomes.iter().map(|(s, &l)| (l, y.outcomes[s]))));
        } else {
            tables.push(Table { a: x.learned, b: x.seeds - x.learned, c: y.learned, d: y.seeds - y.learned });
        }
    }
    Some(tables)
}

/// Compares the groups (or pooled groups) `a` and `b`: paired where the two sides have the
/// same seeds, stratified by seed set where each pools as many groups on other seeds,
/// Fisher's test on the pooled counts otherwise.
pub fn compare(a: &Pooled, b: &Pooled) -> crate::Result<Comparison> {
    let c = compare_sides(pooled_side(a)?, pooled_side(b)?);
    if matches!(c.test, Test::Sign { .. }) {
        return Ok(c);
    }
    let (parts_a, parts_b): (Vec<Side>, Vec<Side>) =
        (a.0.iter().map(side).collect::<crate::Result<_>>()?, b.0.iter().map(side).collect::<crate::Result<_>>()?);
    Ok(match strata(&parts_a, &parts_b) {
        Some(tables) => {
            Comparison { test: Test::Stratified { strata: a.0.len() }, p: stratified_exact(&tables).0, ..c }
        }
        None => c,
    })
}

impl std::fmt::Display for Comparison {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        for s in [&self.a, &self.b] {
            writeln!(
                f,
                "{}: {} of {} seeds learned (final >= 50%), exact 95% CI [{:.1}, {:.1}]%",
                s.spec, s.learned, s.seeds, s.interval.0, s.interval.1
            )?;
        }
        let d = self.difference.points();
        match &self.test {
            Test::Sign { only_first, only_second } => writeln!(
                f,
                "the same seeds, paired: exact sign test (McNemar) on the {} seeds where they differ \
                 ({only_first} learned only in the first, {only_second} only in the second): p = {:.4}; \
                 first minus second {d} points (Newcombe's paired 95% interval)",
                only_first + only_second,
                self.p
            ),
            Test::Fisher => writeln!(
                f,
                "different seeds, independent: Fisher's exact test, two-sided: p = {:.4}; first minus second {d} points (Newcombe's hybrid score 95% interval)",
                self.p
            ),
            Test::Stratified { strata } => writeln!(
                f,
                "{strata} seed sets, each a stratum: exact conditional test of a common odds ratio, two-sided: p = {:.4}; \
                 first minus second on the pooled counts {d} points (Newcombe's hybrid score 95% interval)",
                self.p
            ),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn side(spec: &str, outcomes: &[(u32, bool)]) -> Side {
        let learned = outcomes.iter().filter(|o| o.1).count() as u64;
        let n = outcomes.len() as u64;
        let (lo, hi) = clopper_pearson(learned, n, 0.05);
        Side {
            spec: spec.into(),
            outcomes: outcomes.iter().cloned().collect(),
            learned,
            seeds: n,
            interval: (100.0 * lo, 100.0 * hi),
        }
    }

    #[test]
    fn groups_parse_with_conditions_and_axes() {
        let g: GroupRef = "results/fig6:sub-tasks,learning.Re=45".parse().unwrap();
        assert_eq!(g.dir, PathBuf::from("results/fig6"));
        assert_eq!(g.condition, Some(Condition::SubTasks));
        assert_eq!(g.axes, vec![("learning.Re".to_string(), 45.0)]);
        let g: GroupRef = "runs/a".parse().unwrap();
        assert_eq!((g.condition, g.axes.len()), (None, 0));
        // An own condition's name parses (`side` says which groups a run has); a name that no
        // config could give does not.
        assert_eq!("r:mix".parse::<GroupRef>().unwrap().condition, Some(Condition::named("mix")));
        let e = "r:sub tasks".parse::<GroupRef>().unwrap_err().to_string();
        assert!(e.contains("`sub tasks` is not a condition name"), "{e}");
        assert!("r:x=y".parse::<GroupRef>().unwrap_err().to_string().contains("not a number"));
    }

    #[test]
    fn the_same_seeds_are_paired_and_others_are_not() {
        let seeds = |l: &[bool]| l.iter().enumerate().map(|(i, &b)| (i as u32 + 1, b)).collect::<Vec<_>>();
        // Ten seeds: the first group learns in all, the second in 8: paired, 2 discordant.
        let a = side("a", &seeds(&[true; 10]));
        let b = side("b", &seeds(&[true, true, false, true, true, true, true, false, true, true]));
        let c = compare_sides(a.clone(), b.clone());
        assert_eq!(c.test, Test::Sign { only_first: 2, only_second: 0 });
        assert!((c.p - 0.5).abs() < 1e-12, "2 of 2 one way: p = 2 / 4");
        // The same counts on other seeds: Fisher, p = 90/190.
        let mut b2 = b;
        b2.outcomes = b2.outcomes.into_iter().map(|(s, l)| (s + 100, l)).collect();
        let c = compare_sides(a, b2);
        assert_eq!(c.test, Test::Fisher);
        assert!((c.p - 90.0 / 190.0).abs() < 1e-12);
        assert!(c.to_string().contains("Fisher's exact test"), "{c}");
    }

    #[test]
    fn sides_pooling_seed_sets_are_stratified_and_every_comparison_gives_its_difference() {
        let root = env!("CARGO_MANIFEST_DIR");
        let g = |s: &str| -> Pooled { s.replace("R/", &format!("{root}/results/")).parse().unwrap() };
        // Sub-tasks at Re 15 on seeds 1-10 and 201-210 (1 and 1 of 10) against Re 20 and 30
        // on seeds 901-910 (5 and 8 of 10): two strata, each of independent seeds.
        let c = compare(
            &g("R/fig3:sub-tasks+R/fig6:sub-tasks,learning.Re=15"),
            &g("R/sub-tasks-re:sub-tasks,learning.Re=20+R/sub-tasks-re:sub-tasks,learning.Re=30"),
        )
        .unwrap();
        assert_eq!(c.test, Test::Stratified { strata: 2 });
        let tables = [Table { a: 1, b: 9, c: 5, d: 5 }, Table { a: 1, b: 9, c: 8, d: 2 }];
        assert_eq!(c.p, stratified_exact(&tables).0);
        assert_ne!(c.p, fisher_exact(2, 18, 13, 7), "not the pooled counts' test");
        assert_eq!(c.difference, newcombe_independent(2, 20, 13, 20, Z_95));
        assert!(c.to_string().contains("2 seed sets, each a stratum") && c.to_string().contains("-55 ["), "{c}");
        // One pooled side against one group: Fisher on the pooled counts, as before.
        let c = compare(
            &g("R/fig3:sub-tasks+R/fig6:sub-tasks,learning.Re=15"),
            &g("R/sub-tasks-re:sub-tasks,learning.Re=20"),
        )
        .unwrap();
        assert_eq!(c.test, Test::Fisher);
        // Paired: absolute progress against intrinsic at f 0.5, 17 and 7 of seeds 1001-1020,
        // 6 learning in both, 2 in neither: +50 points, Newcombe's paired interval.
        let c = compare(
            &g("R/trap-progress-rising:progress,world.distractor_flicker=0.5"),
            &g("R/trap-progress:intrinsic,world.distractor_flicker=0.5"),
        )
        .unwrap();
        assert_eq!(c.test, Test::Sign { only_first: 11, only_second: 1 });
        assert_eq!(c.difference, newcombe_paired(6, 11, 1, 2, Z_95));
        assert!((c.difference.estimate - 0.5).abs() < 1e-15 && c.to_string().contains("+50 [+20, +70] points"), "{c}");
    }

    #[test]
    fn pooled_groups_count_together_and_pair_only_without_repeated_seeds() {
        let root = env!("CARGO_MANIFEST_DIR");
        let spec = format!("{root}/results/fig3:sub-tasks+{root}/results/fig6:sub-tasks,learning.Re=15");
        let pooled: Pooled = spec.parse().unwrap();
        assert_eq!(pooled.0.len(), 2);
        // Seeds 1-10 and 201-210, each one learner: 2 of 20, every seed once.
        let s = pooled_side(&pooled).unwrap();
        assert_eq!((s.learned, s.seeds, s.outcomes.len()), (2, 20, 20));
        assert!(s.spec.contains(" + "), "{}", s.spec);
        // The same group twice repeats its seeds: counted, not paired.
        let twice: Pooled = format!("{root}/results/fig3:sub-tasks+{root}/results/fig3:sub-tasks").parse().unwrap();
        let t = pooled_side(&twice).unwrap();
        assert_eq!((t.learned, t.seeds, t.outcomes.len()), (2, 20, 0));
        assert_eq!(compare_sides(t, s).test, Test::Fisher);
    }
}
