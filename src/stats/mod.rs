//! The audit statistics: pure functions from numbers to serializable results.
//!
//! Every function here takes values and returns a result struct whose field names are part of
//! the interface (`dossier stats KIND --json` prints them; templates and reviewers read them),
//! or a [`StatsError`] saying what was wrong with the input; nothing panics on user input.
//! The audit conventions hold throughout: seeded resampling uses
//! [`crate::base::rng::PortableRng`] only, with one stream per resample so that a result never
//! depends on how the work is scheduled; percentile intervals interpolate linearly between
//! order statistics exactly as numpy's default `percentile` does; SDs are sample SDs (n − 1);
//! the normal, Student t and binomial distributions come from `statrs`.
//!
//! One file per statistic family: [`proportion`] (Wilson, McNemar), [`location`] (Welch,
//! summary), [`combine`] (Stouffer), [`rank`] (AUC, its bootstrap, the permutation test),
//! [`conformal`] (the joint retrain-consistency test), [`membership`] (MIA, LiRA), [`bank`]
//! (action-bank divergence, the retrain floor, gap closure), [`agreement`] (label agreement
//! and Cohen's κ), [`correlation`] (Spearman's ρ), [`precision`] (precision at k, with the
//! ambiguity of ties at the cut), [`crossing`] (where a mean paired difference curve crosses a
//! threshold, with a paired bootstrap). The files they are computed from
//! are read by `audit::inputs`; nothing here touches a file.

pub mod agreement;
pub mod bank;
pub mod combine;
pub mod conformal;
pub mod correlation;
pub mod crossing;
pub mod location;
pub mod membership;
pub mod precision;
pub mod proportion;
pub mod rank;

/// One frame's loss (read by `audit::inputs`).
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Frame {
    pub episode: u64,
    pub frame: u64,
    #[serde(default)]
    pub region: Option<String>,
    pub loss: f64,
}

/// A numeric array (read from `.npy` by `audit::inputs`), as f64 in C order.
#[derive(Debug, Clone, PartialEq)]
pub struct Array {
    pub shape: Vec<usize>,
    pub data: Vec<f64>,
}

pub use agreement::{Agreement, agreement};
pub use bank::{Bank, Closure, Divergence, Floor, closure, divergence, floor};
pub use combine::{Stouffer, stouffer};
pub use conformal::{Calibration, Conformal, conformal};
pub use correlation::{Spearman, spearman};
pub use crossing::{Crossing, crossing};
pub use location::{Quantile, Quantiles, Summary, Welch, quantiles, summary, welch};
pub use membership::{Lira, Mia, lira, mia};
pub use precision::{Precision, precision};
pub use proportion::{McNemar, Wilson, mcnemar, mcnemar_counts, wilson};
pub use rank::{Auc, Bootstrap, Permutation, auc, permutation};

/// What was wrong with the numbers a statistic was given.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StatsError {
    #[error("`{what}` is empty")]
    Empty { what: &'static str },
    #[error("`{what}` needs at least {need} values, got {got}")]
    TooFew {
        what: &'static str,
        need: usize,
        got: usize,
    },
    #[error("`{what}` has a non-finite value ({value}) at position {index}")]
    NotFinite {
        what: &'static str,
        index: usize,
        value: f64,
    },
    #[error("`{what}` must lie strictly between 0 and 1, got {value}")]
    OpenUnit { what: &'static str, value: f64 },
    #[error("`{what}` must lie between 0 and 1, got {value}")]
    Unit { what: &'static str, value: f64 },
    #[error("`{what}` must lie strictly between 0 and 1, got {value} at position {index}")]
    NotInOpenUnit {
        what: &'static str,
        index: usize,
        value: f64,
    },
    #[error("`{what}` must be 0 or 1, got {value} at position {index}")]
    NotBinary {
        what: &'static str,
        index: usize,
        value: f64,
    },
    #[error("`{a}` has {len_a} values but `{b}` has {len_b}; they must be paired one to one")]
    LengthMismatch {
        a: &'static str,
        b: &'static str,
        len_a: usize,
        len_b: usize,
    },
    #[error("successes ({successes}) exceed trials ({trials})")]
    SuccessesExceedTrials { successes: u64, trials: u64 },
    #[error("`{what}` must be at least 1")]
    Zero { what: &'static str },
    #[error("both samples have zero variance, so the t statistic is undefined")]
    ZeroVariance,
    #[error("episode {episode} of split `{split}` is absent from the scores of `{scores}`")]
    MissingEpisode {
        episode: u64,
        split: String,
        scores: String,
    },
    #[error("{0}")]
    Shape(String),
}

/// Checks that `xs` is non-empty and finite; `what` names it in errors.
pub(crate) fn finite(what: &'static str, xs: &[f64]) -> Result<(), StatsError> {
    if xs.is_empty() {
        return Err(StatsError::Empty { what });
    }
    match xs.iter().position(|x| !x.is_finite()) {
        Some(index) => Err(StatsError::NotFinite {
            what,
            index,
            value: xs[index],
        }),
        None => Ok(()),
    }
}

/// Checks that a level lies in (0, 1).
pub(crate) fn open_unit(what: &'static str, value: f64) -> Result<(), StatsError> {
    if value > 0.0 && value < 1.0 {
        Ok(())
    } else {
        Err(StatsError::OpenUnit { what, value })
    }
}

pub(crate) fn mean(xs: &[f64]) -> f64 {
    xs.iter().sum::<f64>() / xs.len() as f64
}

/// The sample SD (n − 1), two-pass; `None` below two values.
pub(crate) fn sample_sd(xs: &[f64]) -> Option<f64> {
    if xs.len() < 2 {
        return None;
    }
    let m = mean(xs);
    let ss: f64 = xs.iter().map(|x| (x - m) * (x - m)).sum();
    Some((ss / (xs.len() - 1) as f64).sqrt())
}

/// The `q`-quantile (`q` in [0, 1]) of an ascending, non-empty slice, by numpy's default
/// `linear` method: virtual index (n − 1)·q between the two neighbouring order statistics,
/// with numpy's `_lerp` (which interpolates from the upper neighbour when the fraction is at
/// least ½), so results agree with `numpy.quantile` to the last bit.
pub(crate) fn quantile_sorted(sorted: &[f64], q: f64) -> f64 {
    let n = sorted.len();
    let index = (n - 1) as f64 * q;
    let below = index.floor();
    let gamma = index - below;
    let i = (below as usize).min(n - 1);
    let j = (i + 1).min(n - 1);
    let (a, b) = (sorted[i], sorted[j]);
    let diff = b - a;
    if gamma >= 0.5 {
        b - diff * (1.0 - gamma)
    } else {
        a + diff * gamma
    }
}

/// The central `level` percentile interval of `values` (sorted in place).
pub(crate) fn percentile_interval(values: &mut [f64], level: f64) -> (f64, f64) {
    values.sort_unstable_by(f64::total_cmp);
    let tail = (1.0 - level) / 2.0;
    (
        quantile_sorted(values, tail),
        quantile_sorted(values, 1.0 - tail),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// numpy.quantile([1, 2, 4, 8, 16, 32, 64], q) for q in (0.025, 0.5, 0.975, 0.3, 1, 0):
    /// 1.15, 8.0, 59.2, 3.6, 64.0, 1.0 (tests/reference/stats_reference.py, `quantiles`).
    #[test]
    fn quantile_matches_numpy_linear() {
        let xs = [1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0];
        let got: Vec<f64> = [0.025, 0.5, 0.975, 0.3, 1.0, 0.0]
            .iter()
            .map(|&q| quantile_sorted(&xs, q))
            .collect();
        assert_eq!(got, REF_QUANTILES);
    }
    const REF_QUANTILES: [f64; 6] = [1.15, 8.0, 59.19999999999999, 3.5999999999999996, 64.0, 1.0];

    #[test]
    fn quantile_of_one_value_is_that_value() {
        assert_eq!(quantile_sorted(&[3.5], 0.025), 3.5);
        assert_eq!(quantile_sorted(&[3.5], 0.975), 3.5);
    }

    #[test]
    fn sd_needs_two_values() {
        assert_eq!(sample_sd(&[1.0]), None);
        // numpy.std([2, 4, 4, 4, 5, 5, 7, 9], ddof=1) = 2.138089935299395
        let sd = sample_sd(&[2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0]).unwrap();
        assert!((sd - 2.138089935299395).abs() < 1e-15, "{sd}");
    }

    #[test]
    fn non_finite_input_names_its_position() {
        let e = finite("values", &[1.0, f64::NAN]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "`values` has a non-finite value (NaN) at position 1"
        );
        assert_eq!(
            finite("values", &[]).unwrap_err().to_string(),
            "`values` is empty"
        );
    }
}
