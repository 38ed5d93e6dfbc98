//! The difference of two proportions (a risk difference, here: the fraction of seeds that
//! learn in one group minus the other's) with its 95% interval, by R. G. Newcombe's hybrid
//! score method, which combines the Wilson score intervals of the two proportions:
//!
//! - [`newcombe_independent`]: two independent samples, Newcombe (1998a), "Interval
//!   estimation for the difference between independent proportions: comparison of eleven
//!   methods", Statistics in Medicine 17, 873–890, method 10;
//! - [`newcombe_paired`]: paired outcomes (the same seeds in both groups), Newcombe (1998b),
//!   "Improved confidence intervals for the difference between binomial proportions based on
//!   paired data", Statistics in Medicine 17, 2635–2650, method 10, whose correlation term
//!   is the phi coefficient of the paired table, corrected for continuity where positive;
//! - [`difference_of_differences`]: an interaction, one paired difference minus another on
//!   the same seeds, by the method of variance estimates recovery (MOVER: G. Y. Zou &
//!   A. Donner (2008), "Construction of confidence limits about effect measures: a general
//!   approach", Statistics in Medicine 27, 1693–1702), the construction Newcombe's paired
//!   interval is itself an instance of, from the two differences' intervals and the
//!   correlation of the seeds' two differences ([`pearson`]).

/// The standard normal's 97.5% quantile: a 95% two-sided interval.
pub const Z_95: f64 = 1.959_963_984_540_054;

/// Wilson's score interval of a proportion seen as `k` of `n` (without continuity
/// correction), at the normal quantile `z`; `n = 0` gives [0, 1].
pub fn wilson(k: u64, n: u64, z: f64) -> (f64, f64) {
    assert!(k <= n, "{k} successes of {n}");
    if n == 0 {
        return (0.0, 1.0);
    }
    let (p, n) = (k as f64 / n as f64, n as f64);
    let d = 1.0 + z * z / n;
    let centre = (p + z * z / (2.0 * n)) / d;
    let half = z * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt() / d;
    // At k = 0 or n the bound is exactly 0 or 1; the formula gives it up to rounding.
    let lo = if k == 0 { 0.0 } else { centre - half };
    let hi = if k as f64 == n { 1.0 } else { centre + half };
    (lo, hi)
}

/// A difference of two proportions and its interval, all as fractions in [-1, 1].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Difference {
    pub estimate: f64,
    pub lo: f64,
    pub hi: f64,
}

impl Difference {
    /// In percentage points, as `+50 [+20, +69]`.
    pub fn points(&self) -> String {
        format!("{:+.0} [{:+.0}, {:+.0}]", 100.0 * self.estimate, 100.0 * self.lo, 100.0 * self.hi)
    }
}

/// `k1 / n1 - k2 / n2` for two independent samples, with Newcombe's hybrid score interval
/// (method 10): each side's distance is the square root of the sum of the two proportions'
/// Wilson half-widths on the side that widens it.
pub fn newcombe_independent(k1: u64, n1: u64, k2: u64, n2: u64, z: f64) -> Difference {
    assert!(n1 > 0 && n2 > 0, "a proportion of no trials");
    let (p1, p2) = (k1 as f64 / n1 as f64, k2 as f64 / n2 as f64);
    let ((l1, u1), (l2, u2)) = (wilson(k1, n1, z), wilson(k2, n2, z));
    let d = p1 - p2;
    Difference {
        estimate: d,
        lo: (d - ((p1 - l1).powi(2) + (u2 - p2).powi(2)).sqrt()).max(-1.0),
        hi: (d + ((u1 - p1).powi(2) + (p2 - l2).powi(2)).sqrt()).min(1.0),
    }
}

/// The paired difference of the table of `n = both + only_first + only_second + neither`
/// pairs, (only_first - only_second) / n, with Newcombe's paired interval (1998b, method 10):
/// the Wilson intervals of the two marginal proportions combined with the phi coefficient
/// of the table, `max(0, AD - BC - n/2) / sqrt(...)` where AD > BC, unchanged where it is
/// negative, 0 where a margin is empty.
pub fn newcombe_paired(both: u64, only_first: u64, only_second: u64, neither: u64, z: f64) -> Difference {
    let (a, b, c, d) = (both as f64, only_first as f64, only_second as f64, neither as f64);
    let n = a + b + c + d;
    assert!(n > 0.0, "no pairs");
    let (k1, k2, total) = (both + only_first, both + only_second, both + only_first + only_second + neither);
    let (p1, p2) = (k1 as f64 / n, k2 as f64 / n);
    let ((l1, u1), (l2, u2)) = (wilson(k1, total, z), wilson(k2, total, z));
    let margins = (a + b) * (c + d) * (a + c) * (b + d);
    let cross = a * d - b * c;
    let corrected = if cross > n / 2.0 {
        cross - n / 2.0
    } else if cross < 0.0 {
        cross
    } else {
        0.0
    };
    let phi = if margins > 0.0 { corrected / margins.sqrt() } else { 0.0 };
    let diff = p1 - p2;
    let lo = diff - ((p1 - l1).powi(2) - 2.0 * phi * (p1 - l1) * (u2 - p2) + (u2 - p2).powi(2)).max(0.0).sqrt();
    let hi = diff + ((p2 - l2).powi(2) - 2.0 * phi * (p2 - l2) * (u1 - p1) + (u1 - p1).powi(2)).max(0.0).sqrt();
    Difference { estimate: diff, lo: lo.max(-1.0), hi: hi.min(1.0) }
}

/// `x - y` for two differences estimated on the same seeds, with the MOVER interval
/// (Zou & Donner 2008, eq. 5): each side's distance combines the two intervals' half-widths on
/// the side that widens it, less `2 r` times their product, `r` the correlation of the two
/// estimates (of the seeds' two differences). Bounded by [-2, 2], a difference of two
/// differences of fractions.
pub fn difference_of_differences(x: Difference, y: Difference, r: f64) -> Difference {
    let estimate = x.estimate - y.estimate;
    let side = |a: f64, b: f64| (a * a + b * b - 2.0 * r * a * b).max(0.0).sqrt();
    Difference {
        estimate,
        lo: (estimate - side(x.estimate - x.lo, y.hi - y.estimate)).max(-2.0),
        hi: (estimate + side(x.hi - x.estimate, y.estimate - y.lo)).min(2.0),
    }
}

/// Pearson's correlation of `x` and `y`; 0 where a side is constant (no correlation to
/// recover) or there are fewer than 2 pairs.
pub fn pearson(x: &[f64], y: &[f64]) -> f64 {
    assert_eq!(x.len(), y.len(), "pairs");
    let n = x.len() as f64;
    if x.len() < 2 {
        return 0.0;
    }
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (a, b) in x.iter().zip(y) {
        sxy += (a - mx) * (b - my);
        sxx += (a - mx) * (a - mx);
        syy += (b - my) * (b - my);
    }
    if sxx > 0.0 && syy > 0.0 {
        sxy / (sxx * syy).sqrt()
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rounded to 4 decimals, as the papers print them.
    fn four(d: Difference) -> (f64, f64) {
        ((d.lo * 1e4).round() / 1e4, (d.hi * 1e4).round() / 1e4)
    }

    #[test]
    fn wilson_known_answers() {
        // Newcombe (1998c)'s examples, method 3: 81/263 [0.2553, 0.3662]; 15/148 [0.0624, 0.1605];
        // 0/20 [0, 0.1611]; 1/29 [0.0061, 0.1718].
        let r = |(lo, hi): (f64, f64)| ((lo * 1e4).round() / 1e4, (hi * 1e4).round() / 1e4);
        assert_eq!(r(wilson(81, 263, Z_95)), (0.2553, 0.3662));
        assert_eq!(r(wilson(15, 148, Z_95)), (0.0624, 0.1605));
        assert_eq!(r(wilson(0, 20, Z_95)), (0.0, 0.1611));
        assert_eq!(r(wilson(1, 29, Z_95)), (0.0061, 0.1718));
        assert_eq!(wilson(0, 0, Z_95), (0.0, 1.0));
    }

    #[test]
    fn independent_intervals_match_newcombes_table() {
        // Newcombe (1998a), table II, method 10: examples (a), (b), (c), (d), (e), (f), (g), (h).
        let cases = [
            ((56, 70, 48, 80), (0.0524, 0.3339)),
            ((9, 10, 3, 10), (0.1705, 0.8090)),
            ((6, 7, 2, 7), (0.0582, 0.8062)),
            ((5, 56, 0, 29), (-0.0381, 0.1926)),
            ((0, 10, 0, 20), (-0.1611, 0.2775)),
            ((0, 10, 0, 10), (-0.2775, 0.2775)),
            ((10, 10, 0, 20), (0.6791, 1.0)),
            ((10, 10, 0, 10), (0.6075, 1.0)),
        ];
        for ((k1, n1, k2, n2), want) in cases {
            let d = newcombe_independent(k1, n1, k2, n2, Z_95);
            assert_eq!(four(d), want, "{k1}/{n1} - {k2}/{n2}");
            assert_eq!(d.estimate, k1 as f64 / n1 as f64 - k2 as f64 / n2 as f64);
        }
        // The mirror image: swapping the groups negates the interval.
        let (d, m) = (newcombe_independent(9, 10, 3, 10, Z_95), newcombe_independent(3, 10, 9, 10, Z_95));
        assert!((d.lo + m.hi).abs() < 1e-12 && (d.hi + m.lo).abs() < 1e-12);
    }

    #[test]
    fn paired_intervals_match_published_values() {
        // Newcombe (1998b), table II, method 10: example (a), 36 both, 12 and 2 discordant,
        // 0 neither: 0.2000 [0.0569, 0.3404].
        let d = newcombe_paired(36, 12, 2, 0, Z_95);
        assert!((d.estimate - 0.2).abs() < 1e-15);
        assert_eq!(four(d), (0.0569, 0.3404));
        // Fagerland, Lydersen & Laake (2017), "Statistical Analysis of Contingency Tables",
        // ch. 8 (Cavo et al. 2012), 59, 6, 16, 80: -0.0621 [-0.1186, -0.0046].
        assert_eq!(four(newcombe_paired(59, 6, 16, 80, Z_95)), (-0.1186, -0.0046));
        // All concordant: a difference of 0, symmetric about it.
        let d = newcombe_paired(7, 0, 0, 3, Z_95);
        assert!(d.estimate == 0.0 && (d.lo + d.hi).abs() < 1e-12 && d.lo < 0.0);
        assert_eq!(Difference { estimate: 0.5, lo: 0.2, hi: 0.69 }.points(), "+50 [+20, +69]");
    }

    #[test]
    fn a_difference_of_differences_combines_the_two_intervals() {
        // Uncorrelated: each side is the root of the sum of the two half-widths squared,
        // 0.4 - sqrt(0.3^2 + 0.2^2) and 0.4 + sqrt(0.2^2 + 0.3^2).
        let x = Difference { estimate: 0.5, lo: 0.2, hi: 0.7 };
        let y = Difference { estimate: 0.1, lo: -0.2, hi: 0.3 };
        let d = difference_of_differences(x, y, 0.0);
        assert!((d.estimate - 0.4).abs() < 1e-15);
        assert!((d.lo - (0.4 - 0.13f64.sqrt())).abs() < 1e-15 && (d.hi - (0.4 + 0.13f64.sqrt())).abs() < 1e-15);
        // Perfectly correlated: the half-widths' difference, |0.3 - 0.2| on both sides.
        let d = difference_of_differences(x, y, 1.0);
        assert!((d.lo - 0.3).abs() < 1e-12 && (d.hi - 0.5).abs() < 1e-12, "{d:?}");
        // Anti-correlated: their sum, 0.5 each side, bounded at -2 and 2.
        let d = difference_of_differences(x, y, -1.0);
        assert!((d.lo + 0.1).abs() < 1e-12 && (d.hi - 0.9).abs() < 1e-12, "{d:?}");
        let wide = Difference { estimate: 1.0, lo: -1.0, hi: 1.0 };
        let d = difference_of_differences(wide, Difference { estimate: -1.0, lo: -1.0, hi: 1.0 }, -1.0);
        assert_eq!((d.lo, d.hi), (-2.0, 2.0));
        // y = 0 with no width: x's own interval.
        let zero = Difference { estimate: 0.0, lo: 0.0, hi: 0.0 };
        assert_eq!(difference_of_differences(x, zero, 0.3), Difference { estimate: 0.5, lo: 0.2, hi: 0.7 });
    }

    #[test]
    fn pearson_known_answers() {
        assert!((pearson(&[1.0, 2.0, 3.0], &[2.0, 4.0, 6.0]) - 1.0).abs() < 1e-15);
        assert!((pearson(&[1.0, 2.0, 3.0], &[3.0, 2.0, 1.0]) + 1.0).abs() < 1e-15);
        // x = 1, 2, 3, 4 against 1, 3, 2, 4: sxy = 4, sxx = syy = 5, r = 0.8.
        assert!((pearson(&[1.0, 2.0, 3.0, 4.0], &[1.0, 3.0, 2.0, 4.0]) - 0.8).abs() < 1e-15);
        assert_eq!(pearson(&[1.0, 1.0], &[0.0, 5.0]), 0.0, "a constant side");
        assert_eq!(pearson(&[1.0], &[2.0]), 0.0);
    }
}
