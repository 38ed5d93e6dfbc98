//! Exact tests for outcomes that are counts of seeds: a seed learns or it does not, so a
//! group of n seeds is k successes of n, and two groups are compared as counts, not means.
//!
//! - [`clopper_pearson`]: the exact (Clopper–Pearson) interval of a binomial proportion;
//! - [`fisher_exact`]: Fisher's exact test of a 2 × 2 table, for independent seed sets;
//! - [`sign_test`]: the exact McNemar (sign) test of paired outcomes, for groups that share
//!   seeds and placements (two conditions of one run, two readings run on the same seeds).
//!
//! - [`difference`]: the difference of the fractions that learn, with Newcombe's hybrid
//!   score interval (independent or paired), and a difference of two such differences (an
//!   interaction) with its MOVER interval;
//! - [`permutation`]: exact tests by their full permutation distribution: strata of seed sets
//!   pooled (the conditional test of a common odds ratio), the sign-flip test of a mean paired
//!   difference, the log-rank test of times to learn with censoring.
//!
//! All in f64 from log-probabilities, exact up to rounding for the seed counts used here
//! (thousands at most).

pub mod difference;
pub mod permutation;

pub use difference::{difference_of_differences, newcombe_independent, newcombe_paired, pearson, Difference, Z_95};
pub use permutation::{logrank_paired, logrank_permutation, sign_flip, stratified_exact, Table, Time};

/// ln n! for n = 0..=len-1, summed once.
fn ln_factorials(len: usize) -> Vec<f64> {
    let mut v = Vec::with_capacity(len);
    let mut acc = 0.0f64;
    v.push(0.0);
    for i in 1..len {
        acc += (i as f64).ln();
        v.push(acc);
    }
    v
}

/// P(X <= k) for X ~ Binomial(n, p).
pub fn binomial_cdf(k: u64, n: u64, p: f64) -> f64 {
    if k >= n || p <= 0.0 {
        return 1.0;
    }
    if p >= 1.0 {
        return 0.0;
    }
    let lf = ln_factorials(n as usize + 1);
    let (lp, lq) = (p.ln(), (1.0 - p).ln());
    let terms: Vec<f64> = (0..=k)
        .map(|i| lf[n as usize] - lf[i as usize] - lf[(n - i) as usize] + i as f64 * lp + (n - i) as f64 * lq)
        .collect();
    let max = terms.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    (max.exp() * terms.iter().map(|t| (t - max).exp()).sum::<f64>()).min(1.0)
}

/// The p at which `f`, decreasing in p, crosses `target`, by bisection on [0, 1].
fn solve_decreasing(f: impl Fn(f64) -> f64, target: f64) -> f64 {
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if f(mid) > target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// The exact two-sided `1 - alpha` interval of a proportion seen as `k` of `n`: the p whose
/// binomial tails at k are alpha / 2 each (0 and 1 at the ends). `n = 0` gives [0, 1].
pub fn clopper_pearson(k: u64, n: u64, alpha: f64) -> (f64, f64) {
    assert!(k <= n, "{k} successes of {n}");
    if n == 0 {
        return (0.0, 1.0);
    }
    // Lower: P(X >= k | p) = alpha/2, i.e. P(X <= k-1 | p) = 1 - alpha/2 (decreasing in p).
    let lo = if k == 0 { 0.0 } else { solve_decreasing(|p| binomial_cdf(k - 1, n, p), 1.0 - alpha / 2.0) };
    // Upper: P(X <= k | p) = alpha/2.
    let hi = if k == n { 1.0 } else { solve_decreasing(|p| binomial_cdf(k, n, p), alpha / 2.0) };
    (lo, hi)
}

/// Fisher's exact test, two-sided, of the table [[a, b], [c, d]] (rows: the two groups;
/// columns: learned, did not): the probability, with the margins fixed, of a table as
/// probable as the observed one or less (R's `fisher.test`, with its relative tolerance).
pub fn fisher_exact(a: u64, b: u64, c: u64, d: u64) -> f64 {
    let (r1, c1, n) = (a + b, a + c, a + b + c + d);
    let lf = ln_factorials(n as usize + 1);
    let ln_p = |x: u64| {
        // Hypergeometric: x in the top-left cell.
        let (bx, cx) = (r1 - x, c1 - x);
        let dx = n - r1 - cx;
        lf[r1 as usize] + lf[(n - r1) as usize] + lf[c1 as usize] + lf[(n - c1) as usize]
            - lf[n as usize]
            - lf[x as usize]
            - lf[bx as usize]
            - lf[cx as usize]
            - lf[dx as usize]
    };
    let lo = (r1 + c1).saturating_sub(n);
    let hi = r1.min(c1);
    let observed = ln_p(a);
    let p: f64 = (lo..=hi).map(ln_p).filter(|&l| l <= observed + 1e-7_f64.ln_1p()).map(f64::exp).sum();
    p.min(1.0)
}

/// The exact sign test (McNemar's test on paired outcomes): of the pairs that disagree,
/// `only_first` went the first group's way and `only_second` the second's; two-sided p of
/// so uneven a split under Binomial(n, 1/2). No disagreement gives 1.
pub fn sign_test(only_first: u64, only_second: u64) -> f64 {
    let n = only_first + only_second;
    if n == 0 {
        return 1.0;
    }
    (2.0 * binomial_cdf(only_first.min(only_second), n, 0.5)).min(1.0)
}

/// Holm's step-down adjustment of a family's p-values, in their order: the i-th smallest
/// becomes max over j <= i of min(1, (m - j + 1) p_(j)). A test survives the family at alpha
/// where its adjusted p is at most alpha.
pub fn holm(p: &[f64]) -> Vec<f64> {
    let m = p.len();
    let mut order: Vec<usize> = (0..m).collect();
    order.sort_by(|&a, &b| p[a].total_cmp(&p[b]));
    let mut adjusted = vec![0.0; m];
    let mut running = 0.0f64;
    for (j, &i) in order.iter().enumerate() {
        running = running.max(((m - j) as f64 * p[i]).min(1.0));
        adjusted[i] = running;
    }
    adjusted
}

/// Ranks from 1, ties given the mean of the ranks they span.
fn ranks(x: &[f64]) -> Vec<f64> {
    let mut order: Vec<usize> = (0..x.len()).collect();
    order.sort_by(|&a, &b| x[a].total_cmp(&x[b]));
    let mut r = vec![0.0; x.len()];
    let mut i = 0;
    while i < order.len() {
        let mut j = i;
        while j + 1 < order.len() && x[order[j + 1]] == x[order[i]] {
            j += 1;
        }
        for &k in &order[i..=j] {
            r[k] = (i + j) as f64 / 2.0 + 1.0;
        }
        i = j + 1;
    }
    r
}

/// Spearman's rank correlation of `x` and `y` (the Pearson correlation of their ranks, ties
/// at mean ranks); `None` for fewer than 2 pairs or a constant side.
pub fn spearman(x: &[f64], y: &[f64]) -> Option<f64> {
    assert_eq!(x.len(), y.len());
    if x.len() < 2 {
        return None;
    }
    let (rx, ry) = (ranks(x), ranks(y));
    let m = (x.len() as f64 + 1.0) / 2.0;
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (a, b) in rx.iter().zip(&ry) {
        sxy += (a - m) * (b - m);
        sxx += (a - m) * (a - m);
        syy += (b - m) * (b - m);
    }
    (sxx > 0.0 && syy > 0.0).then(|| sxy / (sxx * syy).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn near(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    #[test]
    fn binomial_cdf_by_hand() {
        // Bin(3, 1/2): 1/8, 3/8, 3/8, 1/8.
        assert!(near(binomial_cdf(0, 3, 0.5), 0.125, 1e-15));
        assert!(near(binomial_cdf(1, 3, 0.5), 0.5, 1e-15));
        assert!(near(binomial_cdf(2, 3, 0.5), 0.875, 1e-15));
        assert_eq!(binomial_cdf(3, 3, 0.5), 1.0);
        // Bin(10, 0.3) at 2: 0.38278278 (tables).
        assert!(near(binomial_cdf(2, 10, 0.3), 0.382_782_78, 1e-8));
    }

    #[test]
    fn clopper_pearson_known_intervals() {
        // 0 of 10: [0, 1 - 0.025^(1/10)]; 10 of 10: the mirror image.
        let (lo, hi) = clopper_pearson(0, 10, 0.05);
        assert_eq!(lo, 0.0);
        assert!(near(hi, 1.0 - 0.025f64.powf(0.1), 1e-9), "{hi}");
        let (lo, hi) = clopper_pearson(10, 10, 0.05);
        assert!(near(lo, 0.025f64.powf(0.1), 1e-9) && hi == 1.0, "{lo}");
        // 5 of 10: [0.187086, 0.812914]; 1 of 10: [0.002529, 0.445016] (R's binom.test).
        let (lo, hi) = clopper_pearson(5, 10, 0.05);
        assert!(near(lo, 0.187_086, 1e-6) && near(hi, 0.812_914, 1e-6), "{lo} {hi}");
        let (lo, hi) = clopper_pearson(1, 10, 0.05);
        assert!(near(lo, 0.002_529, 1e-6) && near(hi, 0.445_016, 1e-6), "{lo} {hi}");
        // 60 of 60: lower bound 0.025^(1/60).
        let (lo, _) = clopper_pearson(60, 60, 0.05);
        assert!(near(lo, 0.025f64.powf(1.0 / 60.0), 1e-9));
        assert_eq!(clopper_pearson(0, 0, 0.05), (0.0, 1.0));
    }

    #[test]
    fn fisher_known_answers() {
        // 10 of 10 against 8 of 10: p = 0.4737 (= 1 - P(table as likely or more) by hand:
        // the tables [10,0;8,2] and [8,2;10,0] each have probability C(10,8)/C(20,18) = 45/190).
        assert!(near(fisher_exact(10, 0, 8, 2), 90.0 / 190.0, 1e-12));
        assert!(near(fisher_exact(2, 8, 0, 10), 90.0 / 190.0, 1e-12));
        // Fisher's tea-tasting table: 3 and 1 of 4 each way, p = 34/70.
        assert!(near(fisher_exact(3, 1, 1, 3), 34.0 / 70.0, 1e-12));
        // Identical groups: 1.
        assert!(near(fisher_exact(5, 5, 5, 5), 1.0, 1e-12));
        // 10 of 10 against 0 of 10: 2 / C(20, 10).
        assert!(near(fisher_exact(10, 0, 0, 10), 2.0 / 184_756.0, 1e-15));
    }

    #[test]
    fn holm_known_answers() {
        // m = 4: 0.01 * 4, then max(0.04, 0.02 * 3), 0.03 * 2 = 0.06, 0.5 * 1.
        let a = holm(&[0.03, 0.01, 0.5, 0.02]);
        let want = [0.06, 0.04, 0.5, 0.06];
        assert!(a.iter().zip(want).all(|(x, y)| (x - y).abs() < 1e-12), "{a:?}");
        // Monotone in the order of the raw values, capped at 1, one test unchanged.
        assert!(holm(&[0.4, 0.3, 0.9]).iter().all(|x| (x - 0.9).abs() < 1e-12));
        assert_eq!(holm(&[0.2]), vec![0.2]);
        assert!(holm(&[]).is_empty());
    }

    #[test]
    fn sign_test_known_answers() {
        assert_eq!(sign_test(0, 0), 1.0);
        assert!(near(sign_test(5, 0), 2.0 / 32.0, 1e-15));
        assert!(near(sign_test(0, 10), 2.0 / 1024.0, 1e-15));
        assert!(near(sign_test(3, 3), 1.0, 1e-15));
        // 9 against 1: 2 * (1 + 10) / 1024.
        assert!(near(sign_test(9, 1), 22.0 / 1024.0, 1e-15));
    }

    #[test]
    fn spearman_known_answers() {
        let x = [1.0, 2.0, 3.0, 4.0, 5.0];
        assert_eq!(spearman(&x, &[10.0, 20.0, 30.0, 40.0, 1000.0]), Some(1.0), "monotone, not linear");
        assert_eq!(spearman(&x, &[5.0, 4.0, 3.0, 2.0, 1.0]), Some(-1.0));
        // Ranks 1..5 against 2, 1, 4, 3, 5: sum d^2 = 4, rho = 1 - 6 * 4 / (5 * 24) = 0.8.
        assert!((spearman(&x, &[2.0, 1.0, 4.0, 3.0, 5.0]).unwrap() - 0.8).abs() < 1e-12);
        // Ties at mean ranks: y = 0, 0, 1, 1 ranks 1.5, 1.5, 3.5, 3.5; rho = 4 / sqrt(5 * 4).
        let r = spearman(&[1.0, 2.0, 3.0, 4.0], &[0.0, 0.0, 1.0, 1.0]).unwrap();
        assert!((r - 4.0 / 20f64.sqrt()).abs() < 1e-12, "{r}");
        assert_eq!(spearman(&x, &[7.0; 5]), None, "a constant side");
        assert_eq!(spearman(&[1.0], &[2.0]), None);
    }
}
