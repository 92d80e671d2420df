//! Proportions: the Wilson score interval and the exact McNemar test.

use serde::Serialize;
use statrs::distribution::{Binomial, ContinuousCDF, DiscreteCDF, Normal};

use super::{StatsError, open_unit};

/// A success rate with its Wilson score interval.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Wilson {
    pub estimate: f64,
    pub lo: f64,
    pub hi: f64,
    pub level: f64,
    pub successes: u64,
    pub trials: u64,
}

/// The Wilson score interval for `successes` of `trials` at `level` (e.g. 0.95): the
/// interval statsmodels' `proportion_confint(method="wilson")` gives, clamped to [0, 1]
/// against rounding at k = 0 and k = n.
pub fn wilson(successes: u64, trials: u64, level: f64) -> Result<Wilson, StatsError> {
    open_unit("level", level)?;
    if trials == 0 {
        return Err(StatsError::Zero { what: "trials" });
    }
    if successes > trials {
        return Err(StatsError::SuccessesExceedTrials { successes, trials });
    }
    let z = Normal::standard().inverse_cdf(1.0 - (1.0 - level) / 2.0);
    let n = trials as f64;
    let p = successes as f64 / n;
    let z2 = z * z;
    let denom = 1.0 + z2 / n;
    let center = (p + z2 / (2.0 * n)) / denom;
    let half = z / denom * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    Ok(Wilson {
        estimate: p,
        lo: (center - half).clamp(0.0, 1.0),
        hi: (center + half).clamp(0.0, 1.0),
        level,
        successes,
        trials,
    })
}

/// The exact McNemar test on paired binary outcomes.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct McNemar {
    /// Pairs where the reference succeeded and the condition failed.
    pub b: u64,
    /// Pairs where the condition succeeded and the reference failed.
    pub c: u64,
    /// Exact two-sided p = min(1, 2·P[Bin(b + c, ½) ≤ min(b, c)]); 1 when b + c = 0.
    pub p: f64,
}

/// McNemar from the two discordant counts.
pub fn mcnemar_counts(b: u64, c: u64) -> Result<McNemar, StatsError> {
    let n = b
        .checked_add(c)
        .ok_or_else(|| StatsError::Shape(format!("b + c overflows ({b} + {c})")))?;
    let k = b.min(c);
    let p = if n == 0 {
        1.0
    } else if n <= EXACT_MAX_N {
        // 2·P[Bin(n, ½) ≤ k] = Σ_{i ≤ k} C(n, i) / 2^(n−1), summed in integers: statrs' route
        // through the regularized incomplete beta leaves errors of a few ulps (it gives
        // 0.5000000000000019 for b = 2, c = 0), and these p-values are printed in tables.
        let mut term: u128 = 1;
        let mut sum: u128 = 1;
        for i in 0..k {
            // C(n, i + 1) = C(n, i)·(n − i)/(i + 1), exact in integers at every step.
            term = term * u128::from(n - i) / u128::from(i + 1);
            sum += term;
        }
        (sum as f64 / 2f64.powi((n - 1) as i32)).min(1.0)
    } else {
        // p = ½ is a valid probability, so the constructor cannot fail; the fallback keeps
        // this total without an unwrap.
        Binomial::new(0.5, n).map_or(1.0, |bin| (2.0 * bin.cdf(k)).min(1.0))
    };
    Ok(McNemar { b, c, p })
}

/// Up to this many discordant pairs the binomial sum is exact in u128 (Σ C(n, i) ≤ 2^n).
const EXACT_MAX_N: u64 = 126;

/// McNemar from paired 0/1 outcome vectors, matched by position (trial).
pub fn mcnemar(condition: &[f64], reference: &[f64]) -> Result<McNemar, StatsError> {
    if condition.len() != reference.len() {
        return Err(StatsError::LengthMismatch {
            a: "condition",
            b: "reference",
            len_a: condition.len(),
            len_b: reference.len(),
        });
    }
    if condition.is_empty() {
        return Err(StatsError::Empty { what: "condition" });
    }
    let (mut b, mut c) = (0, 0);
    for (index, (&x, &r)) in condition.iter().zip(reference).enumerate() {
        let cond = binary("condition", index, x)?;
        let refr = binary("reference", index, r)?;
        match (refr, cond) {
            (true, false) => b += 1,
            (false, true) => c += 1,
            _ => {}
        }
    }
    mcnemar_counts(b, c)
}

fn binary(what: &'static str, index: usize, value: f64) -> Result<bool, StatsError> {
    if value == 0.0 {
        Ok(false)
    } else if value == 1.0 {
        Ok(true)
    } else {
        Err(StatsError::NotBinary { what, index, value })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn round2(x: f64) -> f64 {
        (x * 100.0).round() / 100.0
    }

    /// The paper's hardware trial table (appendix "Hardware"): success k/20 with its Wilson
    /// 95% CI as printed to two decimals.
    #[test]
    fn wilson_reproduces_the_papers_hardware_table() {
        for (k, lo, hi) in [
            (20, 0.84, 1.00),
            (18, 0.70, 0.97),
            (9, 0.26, 0.66),
            (7, 0.18, 0.57),
            (5, 0.11, 0.47),
            (19, 0.76, 0.99),
            (17, 0.64, 0.95),
            (8, 0.22, 0.61),
            (2, 0.03, 0.30),
        ] {
            let w = wilson(k, 20, 0.95).unwrap();
            assert_eq!((round2(w.lo), round2(w.hi)), (lo, hi), "{k}/20");
            assert!(
                w.lo <= w.estimate && w.estimate <= w.hi,
                "CI contains its estimate"
            );
        }
    }

    /// statsmodels.stats.proportion.proportion_confint(k, n, 1 - level, method="wilson")
    /// (tests/reference/stats_reference.py, `wilson`); statsmodels does not clamp, so its
    /// lower bound at k = 0 is a rounding residue, within the tolerance of our 0.
    #[test]
    fn wilson_matches_statsmodels() {
        for (k, n, level, lo, hi) in REF_WILSON {
            let w = wilson(k, n, level).unwrap();
            assert!((w.lo - lo).abs() < 1e-12, "{k}/{n}: lo {} vs {lo}", w.lo);
            assert!((w.hi - hi).abs() < 1e-12, "{k}/{n}: hi {} vs {hi}", w.hi);
        }
    }
    const REF_WILSON: [(u64, u64, f64, f64, f64); 4] = [
        (18, 20, 0.95, 0.6989663547715127, 0.9721335187862318),
        (5, 20, 0.95, 0.11186170140766563, 0.4687008776187441),
        (0, 7, 0.95, 2.7755575615628914e-17, 0.3543304350666875),
        (3, 11, 0.9, 0.11469412885053898, 0.5204899835674237),
    ];

    #[test]
    fn wilson_rejects_bad_input() {
        assert_eq!(
            wilson(21, 20, 0.95).unwrap_err().to_string(),
            "successes (21) exceed trials (20)"
        );
        assert!(wilson(1, 0, 0.95).is_err());
        assert_eq!(
            wilson(1, 2, 1.0).unwrap_err().to_string(),
            "`level` must lie strictly between 0 and 1, got 1"
        );
        assert!(wilson(1, 2, f64::NAN).is_err());
    }

    /// The paper's table: (2, 0) → 0.500, (3, 1) → 0.625, (12, 1) → 0.003 (exactly
    /// 2·14/8192 = 0.00341796875, by hand: P[Bin(13, ½) ≤ 1] = (1 + 13)/2^13), (2, 1) → 1.
    #[test]
    fn exact_mcnemar_reproduces_the_paper() {
        assert_eq!(mcnemar_counts(2, 0).unwrap().p, 0.5);
        assert_eq!(mcnemar_counts(3, 1).unwrap().p, 0.625);
        assert!((mcnemar_counts(12, 1).unwrap().p - 0.00341796875).abs() < 1e-15);
        assert_eq!(mcnemar_counts(2, 1).unwrap().p, 1.0);
        assert_eq!(mcnemar_counts(0, 0).unwrap().p, 1.0);
        assert!(mcnemar_counts(u64::MAX, 1).is_err());
        // scipy.stats.binomtest(15, 15, 0.5).pvalue = 2^-14 = 6.103515625e-05
        assert_eq!(mcnemar_counts(15, 0).unwrap().p, 6.103515625e-05);
    }

    /// Either side of the exact range the two routes agree: scipy.stats.binomtest(k, n, 0.5)
    /// (tests/reference/stats_reference.py, `mcnemar`).
    #[test]
    fn mcnemar_matches_scipy_in_and_beyond_the_exact_range() {
        for (b, c, p) in REF_MCNEMAR {
            let got = mcnemar_counts(b, c).unwrap().p;
            assert!((got - p).abs() <= 1e-12 * p, "({b}, {c}): {got} vs {p}");
        }
    }
    const REF_MCNEMAR: [(u64, u64, f64); 4] = [
        (40, 86, 5.103265178960251e-05),
        (50, 77, 0.020680784018917507),
        (60, 90, 0.017597691928785828),
        (100, 130, 0.05561357778139238),
    ];

    #[test]
    fn mcnemar_counts_discordant_pairs_by_orientation() {
        // reference succeeded, condition failed → b; the reverse → c.
        let condition = [0.0, 0.0, 1.0, 1.0, 0.0];
        let reference = [1.0, 1.0, 1.0, 0.0, 0.0];
        let m = mcnemar(&condition, &reference).unwrap();
        assert_eq!((m.b, m.c), (2, 1));
    }

    #[test]
    fn mcnemar_rejects_unpaired_or_non_binary_input() {
        assert_eq!(
            mcnemar(&[1.0], &[1.0, 0.0]).unwrap_err().to_string(),
            "`condition` has 1 values but `reference` has 2; they must be paired one to one"
        );
        assert_eq!(
            mcnemar(&[1.0, 2.0], &[1.0, 0.0]).unwrap_err().to_string(),
            "`condition` must be 0 or 1, got 2 at position 1"
        );
    }
}
