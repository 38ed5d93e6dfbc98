//! Exact permutation tests for the designs the runs use, each by its full null distribution
//! (no sampling, no normal approximation):
//!
//! - [`stratified_exact`]: 2 × 2 tables in strata (seed sets), the exact conditional test of
//!   a common odds ratio (R's `mantelhaen.test(exact = TRUE)`); a stratum of paired seeds
//!   enters as one 1-vs-1 table per seed, so that with one paired stratum it is the sign test
//!   and with one independent stratum Fisher's exact test;
//! - [`sign_flip`]: whether the mean of paired differences is positive, by flipping the sign
//!   of each difference (Fisher's randomisation test of paired data);
//! - [`logrank_scores`] and [`logrank_permutation`] / [`logrank_paired`]: the log-rank
//!   statistic (observed minus expected events of the first group) for times with
//!   censoring, and its exact distribution over relabellings of the pooled sample, or over
//!   swaps within pairs where the two groups share seeds.

use std::collections::HashMap;

/// R's relative tolerance for "as probable as the observed or less".
const REL_TOL: f64 = 1.0 + 1e-7;

/// One stratum's 2 × 2 table: of the first group, `a` learned and `b` did not; of the
/// second, `c` and `d`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Table {
    pub a: u64,
    pub b: u64,
    pub c: u64,
    pub d: u64,
}

/// The hypergeometric distribution of a table's top-left cell given its margins: (lowest
/// value, probabilities from it).
fn hypergeometric(t: Table) -> (u64, Vec<f64>) {
    let (r1, c1, n) = (t.a + t.b, t.a + t.c, t.a + t.b + t.c + t.d);
    let ln_choose = |n: u64, k: u64| -> f64 { (1..=k).map(|i| ((n - k + i) as f64 / i as f64).ln()).sum() };
    let lo = (r1 + c1).saturating_sub(n);
    let hi = r1.min(c1);
    let denom = ln_choose(n, c1);
    let p = (lo..=hi).map(|x| (ln_choose(r1, x) + ln_choose(n - r1, c1 - x) - denom).exp()).collect();
    (lo, p)
}

/// The exact conditional test of no association in strata (a common odds ratio of 1): the
/// distribution of the sum of the top-left cells with every stratum's margins fixed, the
/// convolution of their hypergeometric distributions. Returns (two-sided p: the probability
/// of a sum as probable as the observed one or less; one-sided p that the first group
/// learns more often, P(S >= observed)).
pub fn stratified_exact(strata: &[Table]) -> (f64, f64) {
    let mut lo_total = 0u64;
    let mut dist = vec![1.0f64];
    let mut observed = 0u64;
    for &t in strata {
        let (lo, p) = hypergeometric(t);
        lo_total += lo;
        observed += t.a;
        let mut next = vec![0.0; dist.len() + p.len() - 1];
        for (i, x) in dist.iter().enumerate() {
            for (j, y) in p.iter().enumerate() {
                next[i + j] += x * y;
            }
        }
        dist = next;
    }
    let at = (observed - lo_total) as usize;
    let p_obs = dist[at];
    let two = dist.iter().filter(|&&p| p <= p_obs * REL_TOL).sum::<f64>().min(1.0);
    let upper = dist[at..].iter().sum::<f64>().min(1.0);
    (two, upper)
}

/// Paired outcomes as strata of one seed each: (first learned, second learned) per seed.
pub fn paired_strata(pairs: impl IntoIterator<Item = (bool, bool)>) -> Vec<Table> {
    pairs.into_iter().map(|(x, y)| Table { a: x as u64, b: !x as u64, c: y as u64, d: !y as u64 }).collect()
}

/// The exact one-sided sign-flip test that the mean of the paired differences `d` is
/// positive: the fraction of the 2^n assignments of signs to |d_i| whose sum is at least the
/// observed sum (each equally likely where the differences are symmetric about 0). Integer
/// differences, so that the distribution is counted exactly (a sum of n values of |d| <= m
/// takes at most 2 n m + 1 values).
pub fn sign_flip(d: &[i64]) -> f64 {
    let total: i64 = d.iter().map(|x| x.abs()).sum();
    // ways[s + total]: the number of sign assignments with sum s, as f64 (exact to 2^53).
    let width = 2 * total as usize + 1;
    let mut ways = vec![0.0f64; width];
    ways[total as usize] = 1.0;
    for &x in d {
        let x = x.unsigned_abs() as usize;
        let mut next = vec![0.0; width];
        for (s, &w) in ways.iter().enumerate().filter(|(_, &w)| w > 0.0) {
            next[s + x] += w;
            next[s - x] += w;
        }
        ways = next;
    }
    let observed = (d.iter().sum::<i64>() + total) as usize;
    let all: f64 = ways.iter().sum();
    ways[observed..].iter().sum::<f64>() / all
}

/// A time to an event, or to censoring (the event had not happened by then).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Time {
    pub t: f64,
    pub event: bool,
}

/// The log-rank scores of a pooled sample (Peto & Peto): an event at t scores 1 minus the
/// sum over event times s <= t of d_s / n_s (deaths over the number at risk), a censoring
/// at t minus that sum (censored at an event's time: still at risk then). A group's scores
/// sum to its observed minus expected events, the log-rank statistic.
pub fn logrank_scores(all: &[Time]) -> Vec<f64> {
    let mut times: Vec<f64> = all.iter().filter(|x| x.event).map(|x| x.t).collect();
    times.sort_by(f64::total_cmp);
    times.dedup();
    // The cumulative hazard increment at each event time.
    let mut cum = Vec::with_capacity(times.len());
    let mut acc = 0.0;
    for &s in &times {
        let deaths = all.iter().filter(|x| x.event && x.t == s).count() as f64;
        let at_risk = all.iter().filter(|x| x.t >= s).count() as f64;
        acc += deaths / at_risk;
        cum.push(acc);
    }
    let hazard = |t: f64| match times.iter().rposition(|&s| s <= t) {
        Some(i) => cum[i],
        None => 0.0,
    };
    all.iter().map(|x| if x.event { 1.0 - hazard(x.t) } else { -hazard(x.t) }).collect()
}

/// The exact permutation log-rank test of two independent samples: the log-rank statistic
/// U of `first` (observed minus expected events), and the probabilities over all
/// C(n, n_first) relabellings of the pooled sample that U is at most the observed (the
/// first group has its events later, one-sided) and that |U - E U| is at least the
/// observed's (two-sided). The distribution is counted by subset sums over the distinct
/// scores; `Err` names the count of distinct sums if it passes `limit`.
pub fn logrank_permutation(first: &[Time], second: &[Time], limit: usize) -> Result<(f64, f64, f64), usize> {
    let all: Vec<Time> = first.iter().chain(second).copied().collect();
    let scores = logrank_scores(&all);
    let u: f64 = scores[..first.len()].iter().sum();
    // Scores as integers of 1e-9: equal scores (tied times) collapse, and sums are exact.
    let q = |x: f64| (x * 1e9).round() as i64;
    let mut classes: HashMap<i64, u64> = HashMap::new();
    for &s in &scores {
        *classes.entry(q(s)).or_default() += 1;
    }
    let k = first.len();
    // by_count[j]: sum -> the number of subsets of size j with that sum.
    let mut by_count: Vec<HashMap<i64, f64>> = vec![HashMap::new(); k + 1];
    by_count[0].insert(0, 1.0);
    let mut classes: Vec<(i64, u64)> = classes.into_iter().collect();
    classes.sort();
    for (value, count) in classes {
        let mut next: Vec<HashMap<i64, f64>> = vec![HashMap::new(); k + 1];
        for (j, sums) in by_count.iter().enumerate() {
            let mut choose = 1.0f64;
            for take in 0..=(count as usize).min(k - j) {
                if take > 0 {
                    choose = choose * (count as usize - take + 1) as f64 / take as f64;
                }
                for (&s, &w) in sums {
                    *next[j + take].entry(s + take as i64 * value).or_default() += w * choose;
                }
            }
        }
        by_count = next;
        let states: usize = by_count.iter().map(|m| m.len()).sum();
        if states > limit {
            return Err(states);
        }
    }
    let dist = &by_count[k];
    let total: f64 = dist.values().sum();
    let mean: f64 = dist.iter().map(|(&s, &w)| s as f64 * w).sum::<f64>() / total;
    let (uq, tol) = (q(u), 2 * first.len() as i64 + 2);
    let lower = dist.iter().filter(|(&s, _)| s <= uq + tol).map(|(_, &w)| w).sum::<f64>() / total;
    let dev = (uq as f64 - mean).abs();
    let two =
        dist.iter().filter(|(&s, _)| (s as f64 - mean).abs() >= dev - tol as f64).map(|(_, &w)| w).sum::<f64>() / total;
    Ok((u, lower.min(1.0), two.min(1.0)))
}

/// The exact permutation log-rank test of paired samples (the same seeds in both groups):
/// U as in [`logrank_permutation`], its distribution over the 2^n swaps of the labels within
/// pairs, each pair contributing one of its two scores to the first group. Returns (U, the
/// one-sided p that U is at most the observed, the first group's events later; the two-sided
/// p that U lies at least as far from its mean under the swaps, the sum of the pairs' mean
/// scores, as the observed: the distribution is symmetric about it).
pub fn logrank_paired(first: &[Time], second: &[Time]) -> (f64, f64, f64) {
    assert_eq!(first.len(), second.len(), "paired samples of equal size");
    let all: Vec<Time> = first.iter().chain(second).copied().collect();
    let scores = logrank_scores(&all);
    let n = first.len();
    let u: f64 = scores[..n].iter().sum();
    // U = sum of the pairs' means + sum of ±half-differences: a sign-flip distribution.
    let q = |x: f64| (x * 1e9).round() as i64;
    let mut dist: HashMap<i64, f64> = HashMap::from([(0, 1.0)]);
    for i in 0..n {
        let half = q((scores[i] - scores[n + i]) / 2.0);
        let mut next = HashMap::with_capacity(dist.len() * 2);
        for (&s, &w) in &dist {
            *next.entry(s + half).or_default() += w / 2.0;
            *next.entry(s - half).or_default() += w / 2.0;
        }
        dist = next;
    }
    let observed = q(u - (0..n).map(|i| (scores[i] + scores[n + i]) / 2.0).sum::<f64>());
    let tol = 2 * n as i64 + 2;
    let lower = dist.iter().filter(|(&s, _)| s <= observed + tol).map(|(_, &w)| w).sum::<f64>();
    let two = dist.iter().filter(|(&s, _)| s.abs() >= observed.abs() - tol).map(|(_, &w)| w).sum::<f64>();
    (u, lower.min(1.0), two.min(1.0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stats::{fisher_exact, sign_test};

    fn ev(t: f64) -> Time {
        Time { t, event: true }
    }
    fn cens(t: f64) -> Time {
        Time { t, event: false }
    }

    #[test]
    fn stratified_reduces_to_fisher_and_the_sign_test() {
        for t in
            [Table { a: 10, b: 0, c: 8, d: 2 }, Table { a: 3, b: 1, c: 1, d: 3 }, Table { a: 0, b: 10, c: 7, d: 3 }]
        {
            let (two, _) = stratified_exact(&[t]);
            assert!((two - fisher_exact(t.a, t.b, t.c, t.d)).abs() < 1e-12, "{t:?}");
        }
        // 20 seeds, 12 learn only in the first group, none only in the second, 7 in both.
        let pairs = (0..20).map(|i| (i < 19, (12..19).contains(&i)));
        let (two, upper) = stratified_exact(&paired_strata(pairs));
        assert!((two - sign_test(12, 0)).abs() < 1e-12, "{two}");
        assert!((upper - 0.5f64.powi(12)).abs() < 1e-15);
    }

    #[test]
    fn stratified_matches_rs_rabbits_example() {
        // R's ?mantelhaen.test, the penicillin and rabbits data (Rabbits), exact = TRUE:
        // S = 16, p-value = 0.03994.
        let strata = [
            Table { a: 0, b: 6, c: 0, d: 5 },
            Table { a: 3, b: 3, c: 0, d: 6 },
            Table { a: 6, b: 0, c: 2, d: 4 },
            Table { a: 5, b: 1, c: 6, d: 0 },
            Table { a: 2, b: 0, c: 5, d: 0 },
        ];
        assert_eq!(strata.iter().map(|t| t.a).sum::<u64>(), 16);
        let (two, _) = stratified_exact(&strata);
        assert!((two - 0.03994).abs() < 5e-6, "{two}");
    }

    #[test]
    fn sign_flip_known_answers() {
        // Five positive differences: only all signs positive reach the sum, 1/32.
        assert!((sign_flip(&[1, 1, 1, 1, 1]) - 1.0 / 32.0).abs() < 1e-15);
        // 2 and 1: sums 3, 1, -1, -3; at least 3 in 1 of 4; 2 and -1: at least 1 in 2 of 4.
        assert_eq!(sign_flip(&[2, 1]), 0.25);
        assert_eq!(sign_flip(&[2, -1]), 0.5);
        // Zeros change nothing; no difference at all is p = 1.
        assert_eq!(sign_flip(&[2, 1, 0, 0]), 0.25);
        assert_eq!(sign_flip(&[0, 0, 0]), 1.0);
        // Fisher (1935), The Design of Experiments §21: Darwin's 15 paired Zea mays, height
        // differences in eighths of an inch; 863 of the 32,768 sign patterns give a sum at
        // least the observed 314, one-sided p = 0.0263.
        let darwin = [49, -67, 8, 16, 6, 23, 28, 41, 14, 29, 56, 24, 75, 60, -48];
        assert_eq!(darwin.iter().sum::<i64>(), 314);
        assert_eq!(sign_flip(&darwin), 863.0 / 32768.0);
        // Against enumeration of every sign pattern.
        let d = [2, -1, 0, 1, 1, -2, 2, 1, -1, 2, 0, 1];
        let s: i64 = d.iter().sum();
        let hits = (0..1u32 << d.len())
            .filter(|m| {
                d.iter().enumerate().map(|(i, x)| if m >> i & 1 == 1 { -x.abs() } else { x.abs() }).sum::<i64>() >= s
            })
            .count();
        assert_eq!(sign_flip(&d), hits as f64 / (1u64 << d.len()) as f64);
    }

    #[test]
    fn logrank_statistic_matches_the_leukaemia_example() {
        // Freireich et al. (1963), 6-MP against placebo, weeks of remission (Kleinbaum & Klein,
        // Survival Analysis, ch. 2): 6-MP has 9 relapses against 19.25 expected, O - E = -10.25.
        let mp: Vec<Time> = [6., 6., 6., 7., 10., 13., 16., 22., 23.]
            .map(ev)
            .into_iter()
            .chain([6., 9., 10., 11., 17., 19., 20., 25., 32., 32., 34., 35.].map(cens))
            .collect();
        let placebo: Vec<Time> =
            [1., 1., 2., 2., 3., 4., 4., 5., 5., 8., 8., 8., 8., 11., 11., 12., 12., 15., 17., 22., 23.]
                .map(ev)
                .to_vec();
        let all: Vec<Time> = mp.iter().chain(&placebo).copied().collect();
        let u: f64 = logrank_scores(&all)[..mp.len()].iter().sum();
        assert!((u - (-10.25)).abs() < 0.005, "{u}");
        // The scores of a pooled sample sum to 0.
        assert!(logrank_scores(&all).iter().sum::<f64>().abs() < 1e-12);
    }

    #[test]
    fn logrank_permutation_by_hand_and_by_enumeration() {
        // Events at 1, 2 (first) and 3, 4 (second): scores 3/4, 5/12, -1/12, -13/12; the
        // first group's sum, 7/6, is the largest of the C(4, 2) = 6 relabellings: P(U <= 7/6)
        // is 1, and the two-sided p 2/6 (its mirror, {3, 4}, is as far below the mean).
        let (u, lower, two) = logrank_permutation(&[ev(1.), ev(2.)], &[ev(3.), ev(4.)], 1000).unwrap();
        assert!((u - 7.0 / 6.0).abs() < 1e-12);
        assert_eq!((lower, (two * 6.0).round()), (1.0, 2.0));
        let (_, lower, _) = logrank_permutation(&[ev(3.), ev(4.)], &[ev(1.), ev(2.)], 1000).unwrap();
        assert!((lower - 1.0 / 6.0).abs() < 1e-12, "{lower}");
        // With ties and censoring, against enumeration of all subsets.
        let a = [ev(2.), cens(9.), ev(5.), ev(5.), cens(9.)];
        let b = [ev(1.), ev(2.), cens(9.), ev(3.), cens(4.), ev(5.)];
        let all: Vec<Time> = a.iter().chain(&b).copied().collect();
        let scores = logrank_scores(&all);
        let u: f64 = scores[..a.len()].iter().sum();
        let (mut hits, mut count) = (0, 0);
        for m in 0..1u32 << all.len() {
            if m.count_ones() as usize == a.len() {
                count += 1;
                let s: f64 = (0..all.len()).filter(|i| m >> i & 1 == 1).map(|i| scores[i]).sum();
                hits += (s <= u + 1e-9) as usize;
            }
        }
        let (got, lower, _) = logrank_permutation(&a, &b, 1000).unwrap();
        assert!(
            (got - u).abs() < 1e-12 && (lower - hits as f64 / count as f64).abs() < 1e-12,
            "{lower} {hits}/{count}"
        );
        assert!(logrank_permutation(&a, &b, 3).is_err(), "a limit on the distribution's size");
    }

    #[test]
    fn paired_logrank_against_enumeration() {
        let a = [ev(2.), cens(9.), ev(5.), ev(1.), cens(9.), ev(7.)];
        let b = [ev(1.), ev(3.), cens(9.), ev(4.), cens(9.), ev(2.)];
        let all: Vec<Time> = a.iter().chain(&b).copied().collect();
        let scores = logrank_scores(&all);
        let u: f64 = scores[..6].iter().sum();
        let hits = (0..1u32 << 6)
            .filter(|m| {
                (0..6).map(|i| if m >> i & 1 == 1 { scores[6 + i] } else { scores[i] }).sum::<f64>() <= u + 1e-9
            })
            .count();
        let (got, lower, two) = logrank_paired(&a, &b);
        assert!((got - u).abs() < 1e-12);
        assert!((lower - hits as f64 / 64.0).abs() < 1e-12, "{lower} {hits}");
        // Two-sided: the swaps whose U is as far from the pairs' mean score as the observed.
        let centre: f64 = (0..6).map(|i| (scores[i] + scores[6 + i]) / 2.0).sum();
        let far = (0..1u32 << 6)
            .filter(|m| {
                let s: f64 = (0..6).map(|i| if m >> i & 1 == 1 { scores[6 + i] } else { scores[i] }).sum();
                (s - centre).abs() >= (u - centre).abs() - 1e-9
            })
            .count();
        assert!((two - far as f64 / 64.0).abs() < 1e-12, "{two} {far}");
        // By hand: one pair, an event at 1 against a censoring at 2 (scores 1/2 and -1/2):
        // U = 1/2 is the larger of the two swaps, so P(U <= 1/2) = 1, and two-sided 1.
        let (u, lower, two) = logrank_paired(&[ev(1.)], &[cens(2.)]);
        assert!((u - 0.5).abs() < 1e-12 && lower == 1.0 && two == 1.0, "{u} {lower} {two}");
        // Five pairs, each first reaching at 1 and second never (censored at 9): U is the
        // largest of the 32 swaps, so the lower tail is 1, the two-sided p 2/32.
        let (_, lower, two) = logrank_paired(&[ev(1.); 5], &[cens(9.); 5]);
        assert!(lower == 1.0 && (two - 2.0 / 32.0).abs() < 1e-12, "{lower} {two}");
    }
}
