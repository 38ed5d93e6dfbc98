//! `cumulearn compare --family FILE`: a family of tests fixed before looking (a
//! pre-registration's, or a run's reported contrasts), each with its statistic, its effect
//! with a 95% interval, its raw p and its p adjusted by Holm within the family.
//!
//! A test is one of three kinds (`kind`, default `difference`):
//! - `difference`: two groups, `a` against `b`, by the test that fits how they were sampled
//!   (`compare`: the sign test where paired, Fisher's otherwise, strata where pooled); the
//!   effect is the difference of the fractions that learn with Newcombe's interval;
//! - `interaction`: four groups on the same seeds, per seed d = (a − b) − (c − d) of the
//!   outcomes learned (1) or not (0); the exact one-sided sign-flip test that the mean d is
//!   positive, over all 2^n sign patterns (`stats::sign_flip`); the effect is the mean d with
//!   the MOVER interval of the two paired differences' Newcombe intervals
//!   (`stats::difference_of_differences`);
//! - `logrank`: two groups' trials to 50% (summary.json's `trials_to_50`: the first test block
//!   at which the running mean of the last 10 blocks reaches 50%), a seed that never reached
//!   it censored at the trials it ran; the exact two-sided permutation log-rank test, over
//!   the 2^n swaps within seeds where the groups share them (`stats::logrank_paired`), over
//!   the relabellings of the pooled sample otherwise (`stats::logrank_permutation`); the
//!   effect is the difference of the fractions that reached 50% within the run, Newcombe's.

use super::kinds::{Interaction, LogRank, Seeds};
use super::{compare, CompareError, Comparison, Pooled, Test};
use std::path::Path;

/// A family file: its `name` and one `[[test]]` per test.
#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct FamilyFile {
    name: String,
    #[serde(rename = "test")]
    tests: Vec<FamilyTest>,
}

/// The kinds of test a family holds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Kind {
    #[default]
    Difference,
    Interaction,
    Logrank,
}

#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct FamilyTest {
    name: String,
    #[serde(default)]
    kind: Kind,
    a: String,
    b: String,
    /// An interaction's second difference, `c - d`.
    #[serde(default)]
    c: Option<String>,
    #[serde(default)]
    d: Option<String>,
    /// A second sample's first stage: the same comparison on the earlier seeds. Its p and
    /// the two stages' combination (`two_stage`) are given beside this sample's, which alone
    /// enters the family.
    #[serde(default)]
    first_a: Option<String>,
    #[serde(default)]
    first_b: Option<String>,
}

/// Fisher's combination of two independent stages' p-values: -2 (ln p1 + ln p2) is
/// chi-squared with 4 degrees of freedom under the null, whose survival is e^(-x/2) (1 + x/2).
pub fn two_stage(p1: f64, p2: f64) -> f64 {
    let x = -2.0 * (p1.ln() + p2.ln());
    ((-x / 2.0).exp() * (1.0 + x / 2.0)).min(1.0)
}

/// What one test of a family found.
#[derive(Debug)]
pub enum Outcome {
    Difference(Comparison),
    Interaction(Interaction),
    LogRank(LogRank),
}

impl Outcome {
    /// Its raw p (one-sided for an interaction, as the test is).
    pub fn p(&self) -> f64 {
        match self {
            Outcome::Difference(c) => c.p,
            Outcome::Interaction(i) => i.p,
            Outcome::LogRank(l) => l.p,
        }
    }

    /// Its effect, in fractions (points once printed).
    pub fn effect(&self) -> crate::stats::Difference {
        match self {
            Outcome::Difference(c) => c.difference,
            Outcome::Interaction(i) => i.effect,
            Outcome::LogRank(l) => l.effect,
        }
    }

    /// The comparison of a `difference` test.
    pub fn comparison(&self) -> Option<&Comparison> {
        match self {
            Outcome::Difference(c) => Some(c),
            _ => None,
        }
    }
}

/// One test of a family.
#[derive(Debug)]
pub struct FamilyResult {
    pub name: String,
    pub outcome: Outcome,
    /// Its p adjusted by Holm within the family.
    pub holm: f64,
    /// For a second sample: its first stage's p and the two stages combined (`two_stage`).
    pub stages: Option<(f64, f64)>,
}

/// A family's tests.
#[derive(Debug)]
pub struct Family {
    pub name: String,
    pub tests: Vec<FamilyResult>,
}

/// Reads the family at `path` and runs its tests (groups' run directories relative to where
/// the command runs, as on the command line).
pub fn family(path: &Path) -> crate::Result<Family> {
    let bad = |why: String| CompareError::Family { path: path.to_path_buf(), why };
    let text = std::fs::read_to_string(path).map_err(|e| bad(e.to_string()))?;
    let file: FamilyFile = toml::from_str(&text).map_err(|e| bad(e.to_string()))?;
    if file.tests.is_empty() {
        return Err(bad("no [[test]]".into()).into());
    }
    let mut tests = Vec::new();
    for t in &file.tests {
        let in_test = |why: String| bad(format!("test `{}`: {why}", t.name));
        let four = t.c.is_some() || t.d.is_some();
        let staged = t.first_a.is_some() || t.first_b.is_some();
        if four && t.kind != Kind::Interaction {
            return Err(in_test("`c` and `d` belong to `kind = \"interaction\"`".into()).into());
        }
        if staged && t.kind != Kind::Difference {
            return Err(in_test("a first stage (first_a, first_b) belongs to a `difference` test".into()).into());
        }
        let (outcome, stages) = match t.kind {
            Kind::Difference => {
                let (a, b): (Pooled, Pooled) = (t.a.parse()?, t.b.parse()?);
                let comparison = compare(&a, &b)?;
                let stages = match (&t.first_a, &t.first_b) {
                    (Some(fa), Some(fb)) => {
                        let first = compare(&fa.parse()?, &fb.parse()?)?.p;
                        Some((first, two_stage(first, comparison.p)))
                    }
                    (None, None) => None,
                    _ => return Err(in_test("a first stage needs both first_a and first_b".into()).into()),
                };
                (Outcome::Difference(comparison), stages)
            }
            Kind::Interaction => {
                let (Some(c), Some(d)) = (&t.c, &t.d) else {
                    return Err(in_test("an interaction needs `c` and `d` too: (a - b) - (c - d)".into()).into());
                };
                let groups = [Seeds::read(&t.a)?, Seeds::read(&t.b)?, Seeds::read(c)?, Seeds::read(d)?];
                (Outcome::Interaction(Interaction::new(groups).map_err(in_test)?), None)
            }
            Kind::Logrank => {
                (Outcome::LogRank(LogRank::new(Seeds::read(&t.a)?, Seeds::read(&t.b)?).map_err(in_test)?), None)
            }
        };
        tests.push(FamilyResult { name: t.name.clone(), outcome, holm: f64::NAN, stages });
    }
    let adjusted = crate::stats::holm(&tests.iter().map(|t| t.outcome.p()).collect::<Vec<_>>());
    for (t, h) in tests.iter_mut().zip(adjusted) {
        t.holm = h;
    }
    Ok(Family { name: file.name, tests })
}

/// `k/n` of a group.
fn count((k, n): (u64, u64)) -> String {
    format!("{k}/{n}")
}

impl FamilyResult {
    /// The table's cells after the name: a, its count, b, its count, the effect, the test
    /// used, its statistic.
    fn cells(&self) -> [String; 7] {
        let effect = self.outcome.effect().points();
        match &self.outcome {
            Outcome::Difference(c) => {
                let (test, statistic) = match c.test {
                    Test::Sign { only_first, only_second } => {
                        ("sign, paired".to_string(), format!("{only_first} vs {only_second} discordant"))
                    }
                    Test::Fisher => ("Fisher".to_string(), format!("{} vs {} learned", c.a.learned, c.b.learned)),
                    Test::Stratified { strata } => (
                        format!("exact, {strata} seed sets as strata"),
                        format!("{} vs {} learned", c.a.learned, c.b.learned),
                    ),
                };
                [
                    c.a.spec.clone(),
                    format!("{}/{}", c.a.learned, c.a.seeds),
                    c.b.spec.clone(),
                    format!("{}/{}", c.b.learned, c.b.seeds),
                    effect,
                    test,
                    statistic,
                ]
            }
            Outcome::Interaction(i) => {
                let [a, b, c, d] = &i.groups;
                let sum: i64 = i.d.iter().sum();
                [
                    format!("{} − {}", a.spec, b.spec),
                    format!("{} − {}", count(a.learned()), count(b.learned())),
                    format!("{} − {}", c.spec, d.spec),
                    format!("{} − {}", count(c.learned()), count(d.learned())),
                    effect,
                    format!("sign-flip, one-sided, all 2^{} patterns", i.d.len()),
                    format!("sum d = {sum:+}, mean d = {:+.2}", sum as f64 / i.d.len() as f64),
                ]
            }
            Outcome::LogRank(l) => [
                l.a.spec.clone(),
                format!("{} reached", count(l.a.reached())),
                l.b.spec.clone(),
                format!("{} reached", count(l.b.reached())),
                effect,
                format!("log-rank, {}, two-sided", if l.paired { "paired" } else { "independent" }),
                format!("U = O − E = {:+.2}", l.u),
            ],
        }
    }
}

impl std::fmt::Display for Family {
    /// A table: each test's groups with their counts, the effect with its interval, the test
    /// used and its statistic, its raw p and its p adjusted by Holm within the family; then
    /// what each kind's effect is, for the kinds present.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(f, "family {}: {} tests, Holm-adjusted within it", self.name, self.tests.len())?;
        writeln!(
            f,
            "| test | a | learned | b | learned | effect, points [95% CI] | test used | statistic | p | Holm p |"
        )?;
        writeln!(f, "|---|---|---|---|---|---|---|---|---|---|")?;
        for t in &self.tests {
            let cells = t.cells();
            writeln!(f, "| {} | {} | {:.4} | {:.4} |", t.name, cells.join(" | "), t.outcome.p(), t.holm)?;
        }
        let has = |k: fn(&Outcome) -> bool| self.tests.iter().any(|t| k(&t.outcome));
        if has(|o| matches!(o, Outcome::Difference(_))) {
            writeln!(
                f,
                "difference: the fractions that learned (final >= 50%), a - b, Newcombe's 95% interval (paired where the seeds are shared)"
            )?;
        }
        if has(|o| matches!(o, Outcome::Interaction(_))) {
            writeln!(
                f,
                "interaction: per seed d = (a - b) - (c - d) of learned (1) or not (0); the mean d with the MOVER 95% interval of the two paired differences' Newcombe intervals; p one-sided, that the mean d is positive"
            )?;
        }
        if has(|o| matches!(o, Outcome::LogRank(_))) {
            writeln!(
                f,
                "logrank: trials to 50% (the 10-block running mean), never reached censored at the run's trials; U > 0 where a reaches sooner; the effect is the fractions that reached 50% within the run, a - b, Newcombe's 95% interval"
            )?;
        }
        for t in &self.tests {
            if let Some((first, combined)) = t.stages {
                writeln!(
                    f,
                    "{}: a second sample; its first stage p = {first:.4}, this one's p = {:.4}, the two stages combined (Fisher's method) p = {combined:.4}",
                    t.name,
                    t.outcome.p()
                )?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stats::{difference_of_differences, logrank_paired, newcombe_paired, Z_95};

    #[test]
    fn a_family_gives_each_tests_raw_and_holm_adjusted_p_and_names_a_bad_file() {
        let root = env!("CARGO_MANIFEST_DIR");
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("family.toml");
        // fig3's three conditions on seeds 1-10: sub-tasks learns in 1, intrinsic in 10,
        // extrinsic in 0 (results/README.md).
        let text = format!(
            "name = \"fig3\"\n[[test]]\nname = \"I-S\"\na = \"{root}/results/fig3:intrinsic\"\nb = \"{root}/results/fig3:sub-tasks\"\n\
             [[test]]\nname = \"S-E\"\na = \"{root}/results/fig3:sub-tasks\"\nb = \"{root}/results/fig3:extrinsic\"\n"
        );
        std::fs::write(&path, text).unwrap();
        let f = family(&path).unwrap();
        let one = |a: &str, b: &str| compare(&a.parse().unwrap(), &b.parse().unwrap()).unwrap().p;
        let p = [
            one(&format!("{root}/results/fig3:intrinsic"), &format!("{root}/results/fig3:sub-tasks")),
            one(&format!("{root}/results/fig3:sub-tasks"), &format!("{root}/results/fig3:extrinsic")),
        ];
        let holm = crate::stats::holm(&p);
        assert_eq!(
            f.tests.iter().map(|t| (t.outcome.p(), t.holm)).collect::<Vec<_>>(),
            vec![(p[0], holm[0]), (p[1], holm[1])]
        );
        assert!(holm[0] == (2.0 * p[0]).min(1.0) && p[1] == 1.0, "{p:?} {holm:?}");
        let table = f.to_string();
        assert!(table.contains("| I-S |") && table.contains("Holm p"), "{table}");
        std::fs::write(&path, "name = \"x\"\n[[test]]\nname = \"t\"\na = \"r\"\n").unwrap();
        let e = family(&path).unwrap_err().to_string();
        assert!(e.contains("family.toml") && e.contains("missing field `b`"), "{e}");
    }

    #[test]
    fn two_stages_combine_by_fishers_method() {
        // p = 0.0625 (5 of 5 discordant) then 0.015625 (7 of 7): their product is 1/1024, so
        // x = 2 ln 1024 and p = (1 + ln 1024) / 1024 = 0.007746.
        let p = two_stage(0.0625, 0.015625);
        assert!((p - (1.0 + 1024f64.ln()) / 1024.0).abs() < 1e-12 && (p - 0.007746).abs() < 1e-6, "{p}");
        assert!((two_stage(1.0, 1.0) - 1.0).abs() < 1e-12);
        // Against one stage alone: weaker than the smaller p twice over.
        assert!(two_stage(0.01, 0.5) > 0.01);
    }

    /// A run directory of summary.json alone: one world per (condition, flicker, seed) with
    /// `final` its final performance and `t50` its trials to 50%, over `trials` trials.
    fn synthetic(worlds: &[(&str, f64, u32, f64, Option<u32>)], trials: u32) -> tempfile::TempDir {
        let dir = tempfile::tempdir().unwrap();
        let per_world: Vec<serde_json::Value> = worlds
            .iter()
            .enumerate()
            .map(|(i, &(condition, f, seed, fin, t50))| {
                serde_json::json!({
                    "world": i, "condition": condition, "seed": seed,
                    "axes": {"world.distractor_flicker": f}, "final_perf": fin, "trials_to_50": t50,
                    "reachable_fraction": 1.0, "peak_perf": fin, "peak_at": trials,
                })
            })
            .collect();
        let summary = serde_json::json!({
            "backend": "cpu", "trials": trials, "worlds": worlds.len(), "wall_seconds": 1.0,
            "conditions": [], "per_world": per_world,
        });
        std::fs::write(dir.path().join("summary.json"), summary.to_string()).unwrap();
        dir
    }

    #[test]
    fn an_interaction_and_a_logrank_test_on_a_synthetic_run_by_hand() {
        // Five seeds. Intrinsic learns at f 0 in all, at f 0.5 in seed 1; progress at f 0 in
        // seeds 1-4, at f 0.5 in all. d = (I0 - I5) - (P0 - P5) = 0, 1, 1, 1, 2: sum 5, and
        // of the 2^4 sign patterns of the four non-zero d only all positive reach 5: p = 1/16.
        let (learn, fail) = (90.0, 10.0);
        let mut worlds = Vec::new();
        for seed in 1..=5u32 {
            worlds.push(("intrinsic", 0.0, seed, learn, Some(2000)));
            worlds.push(("intrinsic", 0.5, seed, if seed == 1 { learn } else { fail }, (seed == 1).then_some(1000)));
            worlds.push(("progress", 0.0, seed, if seed < 5 { learn } else { fail }, None));
            worlds.push(("progress", 0.5, seed, learn, Some(1000)));
        }
        let run = synthetic(&worlds, 10_000);
        let g = |c: &str, f: &str| format!("{}:{c},world.distractor_flicker={f}", run.path().display());
        let path = run.path().join("family.toml");
        let text = format!(
            "name = \"synthetic\"\n\
             [[test]]\nname = \"interaction\"\nkind = \"interaction\"\na = \"{}\"\nb = \"{}\"\nc = \"{}\"\nd = \"{}\"\n\
             [[test]]\nname = \"times\"\nkind = \"logrank\"\na = \"{}\"\nb = \"{}\"\n\
             [[test]]\nname = \"levels\"\na = \"{}\"\nb = \"{}\"\n",
            g("intrinsic", "0"),
            g("intrinsic", "0.5"),
            g("progress", "0"),
            g("progress", "0.5"),
            g("progress", "0.5"),
            g("intrinsic", "0.5"),
            g("progress", "0.5"),
            g("intrinsic", "0.5"),
        );
        std::fs::write(&path, text).unwrap();
        let f = family(&path).unwrap();
        let Outcome::Interaction(i) = &f.tests[0].outcome else { panic!("an interaction") };
        assert_eq!(i.d, vec![0, 1, 1, 1, 2]);
        assert_eq!(i.p, 1.0 / 16.0);
        // The seeds' two differences, 0 1 1 1 1 and 0 0 0 0 -1: sxy = -0.2, sxx = syy = 0.8.
        assert!((i.r + 0.25).abs() < 1e-12, "{}", i.r);
        assert!((i.effect.estimate - 1.0).abs() < 1e-15, "mean d = 5 / 5");
        let want =
            difference_of_differences(newcombe_paired(1, 4, 0, 0, Z_95), newcombe_paired(4, 0, 1, 0, Z_95), -0.25);
        assert_eq!(i.effect, want);
        assert!(i.effect.lo > 0.0 && i.effect.hi <= 2.0, "{:?}", i.effect);
        // Times: progress at f 0.5 reaches 50% at 1,000 in every seed, intrinsic only in seed
        // 1 (at 1,000 too), the rest censored at 10,000. Six events at 1,000 among 10 at risk:
        // an event scores 1 - 0.6, a censoring -0.6, so progress's U = 5 x 0.4 = 2. Seed 1's
        // pair is the same either way; each other's swap moves U by +-1/2 about the pairs'
        // mean scores (0 in all): of the 16 swaps, 2 are as far from it as the observed +2.
        let Outcome::LogRank(l) = &f.tests[1].outcome else { panic!("a log-rank test") };
        assert!(l.paired && (l.u - 2.0).abs() < 1e-12, "{}", l.u);
        assert!((l.p - 2.0 / 16.0).abs() < 1e-12, "{}", l.p);
        assert_eq!(l.effect, newcombe_paired(1, 4, 0, 0, Z_95));
        // The third, a difference as before: the sign test on 4 vs 0 discordant seeds.
        assert_eq!(f.tests[2].outcome.p(), crate::stats::sign_test(4, 0));
        let holm = crate::stats::holm(&[1.0 / 16.0, 2.0 / 16.0, crate::stats::sign_test(4, 0)]);
        assert!(f.tests.iter().zip(&holm).all(|(t, h)| (t.holm - h).abs() < 1e-15));
        let table = f.to_string();
        assert!(table.contains("sum d = +5, mean d = +1.00") && table.contains("all 2^5 patterns"), "{table}");
        assert!(table.contains("U = O − E = +2.00") && table.contains("5/5 reached"), "{table}");
        assert!(table.contains("| 0.0625 |") && table.contains("| 0.1250 |"), "{table}");
    }

    #[test]
    fn a_family_refuses_what_does_not_pair_and_names_the_test() {
        let mut worlds = Vec::new();
        for seed in 1..=3u32 {
            worlds.push(("intrinsic", 0.0, seed, 90.0, Some(500)));
            worlds.push(("progress", 0.0, seed + 10, 90.0, Some(500)));
        }
        let run = synthetic(&worlds, 1000);
        let g = |c: &str| format!("{}:{c}", run.path().display());
        let path = run.path().join("family.toml");
        let write =
            |body: String| std::fs::write(&path, format!("name = \"x\"\n[[test]]\nname = \"t\"\n{body}")).unwrap();
        write(format!(
            "kind = \"interaction\"\na = \"{}\"\nb = \"{}\"\nc = \"{}\"\nd = \"{}\"\n",
            g("intrinsic"),
            g("intrinsic"),
            g("progress"),
            g("progress")
        ));
        let e = family(&path).unwrap_err().to_string();
        assert!(e.contains("test `t`") && e.contains("pairs by seed") && e.contains(":progress"), "{e}");
        write(format!("kind = \"interaction\"\na = \"{}\"\nb = \"{}\"\n", g("intrinsic"), g("intrinsic")));
        assert!(family(&path).unwrap_err().to_string().contains("needs `c` and `d`"));
        write(format!("a = \"{}\"\nb = \"{}\"\nc = \"{}\"\n", g("intrinsic"), g("progress"), g("progress")));
        assert!(family(&path).unwrap_err().to_string().contains("belong to `kind = \"interaction\"`"));
        write(format!(
            "kind = \"logrank\"\na = \"{}+{}\"\nb = \"{}\"\n",
            g("intrinsic"),
            g("intrinsic"),
            g("progress")
        ));
        assert!(family(&path).unwrap_err().to_string().contains("not a pool"));
        write("kind = \"survival\"\na = \"r\"\nb = \"s\"\n".into());
        let e = family(&path).unwrap_err().to_string();
        assert!(e.contains("unknown variant `survival`") && e.contains("logrank"), "{e}");
        // Other seeds: the independent log-rank test, every relabelling of the 6 times equal.
        write(format!("kind = \"logrank\"\na = \"{}\"\nb = \"{}\"\n", g("intrinsic"), g("progress")));
        let f = family(&path).unwrap();
        let Outcome::LogRank(l) = &f.tests[0].outcome else { panic!() };
        assert!(!l.paired && l.u.abs() < 1e-12 && l.p == 1.0, "{l:?}");
    }

    #[test]
    fn the_exploratory_interaction_of_the_trap_progress_runs_recomputes() {
        // Seeds 1001-1020 at Re 5: intrinsic 19/20 and 7/20 at f 0 and 0.5 (trap-progress),
        // absolute progress 15/20 and 17/20 (trap-progress-rising): mean d = 0.60 + 0.10 =
        // +0.70, sign-flip p = 0.0016 (results/README.md, configs/confirm-progress.toml).
        let root = env!("CARGO_MANIFEST_DIR");
        let g = |run: &str, c: &str, f: &str| format!("{root}/results/{run}:{c},world.distractor_flicker={f}");
        let groups = [
            Seeds::read(&g("trap-progress", "intrinsic", "0")).unwrap(),
            Seeds::read(&g("trap-progress", "intrinsic", "0.5")).unwrap(),
            Seeds::read(&g("trap-progress-rising", "progress", "0")).unwrap(),
            Seeds::read(&g("trap-progress-rising", "progress", "0.5")).unwrap(),
        ];
        assert_eq!(groups.iter().map(Seeds::learned).collect::<Vec<_>>(), [(19, 20), (7, 20), (15, 20), (17, 20)]);
        let i = Interaction::new(groups).unwrap();
        assert_eq!(i.d.iter().sum::<i64>(), 14);
        assert!((i.effect.estimate - 0.70).abs() < 1e-12 && (i.p - 0.0016).abs() < 5e-5, "{i:?}");
        // The times to 50% at f 0.5, progress against intrinsic, paired: every seed's time is
        // summary.json's trials_to_50 or a censoring at 200,000.
        let (a, b) = (
            Seeds::read(&g("trap-progress-rising", "progress", "0.5")).unwrap(),
            Seeds::read(&g("trap-progress", "intrinsic", "0.5")).unwrap(),
        );
        assert!(a.times().iter().all(|t| t.event || t.t == 200_000.0));
        let l = LogRank::new(a.clone(), b.clone()).unwrap();
        let (u, _, two) = logrank_paired(&a.times(), &b.times());
        assert!(l.paired && l.u == u && l.p == two);
    }

    #[test]
    fn the_confirm_progress_family_is_its_headers_primary_and_secondaries() {
        // The file only, not the run: configs/confirm-progress.toml's header fixes the tests.
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/results/families/confirm-progress.toml");
        let file: FamilyFile = toml::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
        let cell = |c: &str, re: &str, f: &str| {
            format!("results/confirm-progress:{c},learning.Re={re},world.distractor_flicker={f}")
        };
        let kinds: Vec<Kind> = file.tests.iter().map(|t| t.kind).collect();
        use Kind::*;
        assert_eq!(
            kinds,
            [
                Interaction,
                Interaction,
                Difference,
                Difference,
                Difference,
                Difference,
                Difference,
                Difference,
                Logrank,
                Logrank
            ]
        );
        for (t, re) in file.tests[..2].iter().zip(["5", "15"]) {
            let groups = [&t.a, &t.b, t.c.as_ref().unwrap(), t.d.as_ref().unwrap()];
            let want = [
                cell("intrinsic", re, "0"),
                cell("intrinsic", re, "0.5"),
                cell("progress", re, "0"),
                cell("progress", re, "0.5"),
            ];
            assert_eq!(groups.map(String::as_str), want.each_ref().map(String::as_str), "{}", t.name);
        }
        let pairs: Vec<(&str, &str)> = file.tests[2..].iter().map(|t| (t.a.as_str(), t.b.as_str())).collect();
        let (i5, p5) = (cell("intrinsic", "5", "0.5"), cell("progress", "5", "0.5"));
        let (i15, p15) = (cell("intrinsic", "15", "0.5"), cell("progress", "15", "0.5"));
        let costs = [
            (cell("intrinsic", "5", "0"), i5.clone()),
            (cell("progress", "5", "0"), p5.clone()),
            (cell("intrinsic", "15", "0"), i15.clone()),
            (cell("progress", "15", "0"), p15.clone()),
        ];
        let levels = [(p5.clone(), i5.clone()), (p15.clone(), i15.clone()), (p5, i5), (p15, i15)];
        let want: Vec<(&str, &str)> = costs.iter().chain(&levels).map(|(a, b)| (a.as_str(), b.as_str())).collect();
        assert_eq!(pairs, want);
        assert!(file.tests.iter().all(|t| t.first_a.is_none() && t.first_b.is_none()));
    }
}
