//! Location and spread: Welch's unequal-variance t test and the descriptive summary.

use serde::Serialize;
use statrs::distribution::{ContinuousCDF, StudentsT};

use super::{StatsError, finite, mean, quantile_sorted, sample_sd};

/// Welch's two-sided t test of equal means.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Welch {
    pub mean_a: f64,
    pub mean_b: f64,
    pub sd_a: f64,
    pub sd_b: f64,
    pub t: f64,
    /// Welch–Satterthwaite degrees of freedom.
    pub df: f64,
    /// Two-sided.
    pub p: f64,
    pub n_a: usize,
    pub n_b: usize,
}

/// Welch's t test of `a` against `b` (t > 0 when `a`'s mean is larger), as
/// `scipy.stats.ttest_ind(a, b, equal_var=False)` computes it.
pub fn welch(a: &[f64], b: &[f64]) -> Result<Welch, StatsError> {
    finite("a", a)?;
    finite("b", b)?;
    let sd = |what, xs: &[f64]| {
        sample_sd(xs).ok_or(StatsError::TooFew {
            what,
            need: 2,
            got: xs.len(),
        })
    };
    let (sd_a, sd_b) = (sd("a", a)?, sd("b", b)?);
    let (na, nb) = (a.len() as f64, b.len() as f64);
    let (va, vb) = (sd_a * sd_a / na, sd_b * sd_b / nb);
    if va + vb == 0.0 {
        return Err(StatsError::ZeroVariance);
    }
    let (mean_a, mean_b) = (mean(a), mean(b));
    let t = (mean_a - mean_b) / (va + vb).sqrt();
    let df = (va + vb).powi(2) / (va * va / (na - 1.0) + vb * vb / (nb - 1.0));
    let p = StudentsT::new(0.0, 1.0, df)
        .map(|dist| (2.0 * dist.sf(t.abs())).min(1.0))
        .map_err(|e| StatsError::Shape(format!("Student t with {df} degrees of freedom: {e}")))?;
    Ok(Welch {
        mean_a,
        mean_b,
        sd_a,
        sd_b,
        t,
        df,
        p,
        n_a: a.len(),
        n_b: b.len(),
    })
}

/// Descriptive statistics of one sample.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    pub n: usize,
    pub mean: f64,
    /// The sample SD (n − 1); null for a single value.
    pub sd: Option<f64>,
    pub min: f64,
    pub max: f64,
    /// numpy's median: the middle value, or the mean of the two middle values.
    pub median: f64,
}

pub fn summary(values: &[f64]) -> Result<Summary, StatsError> {
    finite("values", values)?;
    let mut sorted = values.to_vec();
    sorted.sort_unstable_by(f64::total_cmp);
    Ok(Summary {
        n: values.len(),
        mean: mean(values),
        sd: sample_sd(values),
        min: sorted[0],
        max: sorted[sorted.len() - 1],
        median: quantile_sorted(&sorted, 0.5),
    })
}

/// A quantile summary of one sample, by numpy's default (linear) interpolation: what a
/// box-and-whisker plot draws.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Quantiles {
    pub n: usize,
    pub q05: f64,
    pub q25: f64,
    pub q50: f64,
    pub q75: f64,
    pub q95: f64,
    /// The quantiles at other levels, when asked for (`dossier stats quantiles --levels`).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub at: Vec<Quantile>,
}

/// One quantile: its level and its value.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Quantile {
    pub level: f64,
    pub value: f64,
}

/// The 5th, 25th, 50th, 75th and 95th percentiles of `values` (and those at `levels`, each in
/// [0, 1]), as `numpy.quantile` computes them.
pub fn quantiles(values: &[f64], levels: &[f64]) -> Result<Quantiles, StatsError> {
    finite("values", values)?;
    if let Some(&value) = levels.iter().find(|l| !(0.0..=1.0).contains(*l)) {
        return Err(StatsError::Unit {
            what: "levels",
            value,
        });
    }
    let mut sorted = values.to_vec();
    sorted.sort_unstable_by(f64::total_cmp);
    let q = |level: f64| quantile_sorted(&sorted, level);
    Ok(Quantiles {
        n: values.len(),
        q05: q(0.05),
        q25: q(0.25),
        q50: q(0.5),
        q75: q(0.75),
        q95: q(0.95),
        at: levels
            .iter()
            .map(|&level| Quantile {
                level,
                value: q(level),
            })
            .collect(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const GATE_A: [f64; 5] = [75.6, 76.0, 70.4, 64.4, 76.8];
    const GATE_B: [f64; 3] = [52.4, 58.0, 63.2];

    /// The paper's PushT gate seeds. Reference: scipy.stats.ttest_ind(a, b, equal_var=False)
    /// (tests/reference/stats_reference.py, `welch`): t = 3.7845, df = 4.2308, p = 0.01747.
    /// The paper prints t = 3.78 and "p ≈ 0.018"; 0.01747 rounds to 0.017, so the paper's
    /// figure is matched to within its ± 0.001 (with df floored to 4, p would be 0.0194).
    #[test]
    fn welch_reproduces_the_pusht_gate() {
        let w = welch(&GATE_A, &GATE_B).unwrap();
        assert!((w.t - REF_WELCH_T).abs() < 1e-12, "t = {}", w.t);
        assert!((w.df - REF_WELCH_DF).abs() < 1e-10, "df = {}", w.df);
        assert!((w.p - REF_WELCH_P).abs() < 1e-9, "p = {}", w.p);
        assert_eq!(format!("{:.2}", w.t), "3.78");
        assert!((w.p - 0.018).abs() < 0.001);
        assert!((w.sd_a - REF_WELCH_SD_A).abs() < 1e-12);
        assert!((w.sd_b - REF_WELCH_SD_B).abs() < 1e-12);
    }
    const REF_WELCH_T: f64 = 3.7845467904776506;
    const REF_WELCH_DF: f64 = 4.230831453332457;
    const REF_WELCH_P: f64 = 0.017471415095697756;
    const REF_WELCH_SD_A: f64 = 5.250523783395325;
    const REF_WELCH_SD_B: f64 = 5.40123442680776;

    #[test]
    fn welch_is_antisymmetric() {
        let ab = welch(&GATE_A, &GATE_B).unwrap();
        let ba = welch(&GATE_B, &GATE_A).unwrap();
        assert_eq!(ab.t, -ba.t);
        assert_eq!(ab.p, ba.p);
    }

    #[test]
    fn welch_rejects_degenerate_samples() {
        assert_eq!(
            welch(&[1.0], &GATE_B).unwrap_err().to_string(),
            "`a` needs at least 2 values, got 1"
        );
        assert_eq!(
            welch(&[1.0, 1.0], &[2.0, 2.0]).unwrap_err(),
            StatsError::ZeroVariance
        );
        assert!(welch(&GATE_A, &[1.0, f64::INFINITY]).is_err());
    }

    /// numpy: mean, std(ddof=1), min, max, median of the gate seeds a (stats_reference.py,
    /// `summary`).
    #[test]
    fn quantiles_match_numpy() {
        // numpy.quantile(xs, [0.05, 0.25, 0.5, 0.75, 0.95]) and at [0.1, 0.9], which is
        // numpy.percentile(xs, [5, 25, 50, 75, 95]) and at [10, 90]
        // (tests/reference/stats_reference.py, `quantile_summary`).
        let xs = [3.1, 0.4, 2.2, 9.7, 5.5, 1.0, 7.3, 4.4];
        let q = quantiles(&xs, &[0.1, 0.9]).unwrap();
        assert_eq!(q.n, 8);
        assert_eq!(
            [q.q05, q.q25, q.q50, q.q75, q.q95],
            [
                0.6100000000000001,
                1.9000000000000001,
                3.75,
                5.95,
                8.859999999999998
            ]
        );
        assert_eq!(
            q.at,
            vec![
                Quantile {
                    level: 0.1,
                    value: 0.8200000000000001
                },
                Quantile {
                    level: 0.9,
                    value: 8.02
                },
            ]
        );
        let one = quantiles(&[2.5], &[]).unwrap();
        assert_eq!([one.q05, one.q50, one.q95], [2.5, 2.5, 2.5]);
        assert!(quantiles(&[], &[]).is_err());
        assert!(quantiles(&[1.0], &[1.5]).is_err());
    }

    #[test]
    fn summary_matches_numpy() {
        let s = summary(&GATE_A).unwrap();
        assert_eq!(s.n, 5);
        assert!((s.mean - REF_SUMMARY_MEAN).abs() < 1e-12);
        assert!((s.sd.unwrap() - REF_WELCH_SD_A).abs() < 1e-12);
        assert_eq!((s.min, s.max, s.median), (64.4, 76.8, 75.6));
        let even = summary(&[4.0, 1.0, 3.0, 2.0]).unwrap();
        assert_eq!(even.median, 2.5);
        assert_eq!(summary(&[7.0]).unwrap().sd, None);
        assert!(summary(&[]).is_err());
    }
    const REF_SUMMARY_MEAN: f64 = 72.64;
}
