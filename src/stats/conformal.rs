//! The joint retrain-consistency test (`conformal`; the paper's appendix "The joint
//! test"): is a candidate's audit vector as typical of the retrain fleet as the fleet's own
//! members are?
//!
//! Each of the K replicas is scored leave-one-out: its coordinates standardized by the mean
//! and sample SD of the other K − 1 replicas, reduced by the sup-norm. A candidate is
//! standardized by all K replicas. Its p-value is (1 + #{replicas scoring ≥ it}) / (K + 1), so
//! the smallest attainable p is 1/(K + 1); it is rejected iff p ≤ α.

use serde::Serialize;

use super::{StatsError, mean, sample_sd};

/// The default significance level.
pub const DEFAULT_ALPHA: f64 = 0.05;

/// The fewest replicas: leave-one-out needs two others to have a sample SD.
pub const MIN_REPLICAS: usize = 3;

/// One candidate's test, with the calibration it was tested against.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Conformal {
    /// The candidate's nonconformity; null when undefined (see `reason`).
    pub score: Option<f64>,
    pub p: Option<f64>,
    pub reject: Option<bool>,
    /// Each replica's leave-one-out nonconformity, in input order; null when undefined.
    pub replica_scores: Option<Vec<f64>>,
    #[serde(rename = "K")]
    pub k: usize,
    pub alpha: f64,
    /// Why the test is undefined, when it is.
    pub reason: Option<String>,
}

/// The replicas' standardization and leave-one-out scores, computed once for any number of
/// candidates.
#[derive(Debug, Clone)]
pub struct Calibration {
    dim: usize,
    k: usize,
    /// Per coordinate, over all K replicas.
    mean: Vec<f64>,
    sd: Vec<f64>,
    /// `Err(reason)` when a standardization has a zero SD.
    replica_scores: Result<Vec<f64>, String>,
}

impl Calibration {
    pub fn new(replicas: &[Vec<f64>]) -> Result<Calibration, StatsError> {
        let k = replicas.len();
        if k < MIN_REPLICAS {
            return Err(StatsError::Shape(format!(
                "the conformal test needs at least {MIN_REPLICAS} replicas, got {k}"
            )));
        }
        let dim = replicas[0].len();
        if dim == 0 {
            return Err(StatsError::Shape(
                "replica 0 has no coordinates; each replica is a coordinate vector".into(),
            ));
        }
        for (i, r) in replicas.iter().enumerate() {
            if r.len() != dim {
                return Err(StatsError::Shape(format!(
                    "replica {i} has {} coordinates but replica 0 has {dim}",
                    r.len()
                )));
            }
            if let Some(j) = r.iter().position(|x| !x.is_finite()) {
                return Err(StatsError::Shape(format!(
                    "replica {i} has a non-finite value ({}) at coordinate {j}",
                    r[j]
                )));
            }
        }
        let column = |j: usize, skip: Option<usize>| -> Vec<f64> {
            replicas
                .iter()
                .enumerate()
                .filter(|&(i, _)| Some(i) != skip)
                .map(|(_, r)| r[j])
                .collect()
        };
        let mut means = Vec::with_capacity(dim);
        let mut sds = Vec::with_capacity(dim);
        for j in 0..dim {
            let col = column(j, None);
            means.push(mean(&col));
            sds.push(sample_sd(&col).unwrap_or(0.0));
        }
        let replica_scores = (|| {
            if let Some(j) = sds.iter().position(|&sd| sd == 0.0) {
                return Err(format!(
                    "coordinate {j} has zero SD across the {k} replicas"
                ));
            }
            let mut scores = Vec::with_capacity(k);
            for (i, r) in replicas.iter().enumerate() {
                let mut score: f64 = 0.0;
                for (j, &x) in r.iter().enumerate() {
                    let others = column(j, Some(i));
                    let sd = sample_sd(&others).unwrap_or(0.0);
                    if sd == 0.0 {
                        return Err(format!(
                            "coordinate {j} has zero SD across the replicas other than replica {i}"
                        ));
                    }
                    score = score.max(((x - mean(&others)) / sd).abs());
                }
                scores.push(score);
            }
            Ok(scores)
        })();
        Ok(Calibration {
            dim,
            k,
            mean: means,
            sd: sds,
            replica_scores,
        })
    }

    /// Tests one candidate at level `alpha`.
    pub fn test(&self, candidate: &[f64], alpha: f64) -> Result<Conformal, StatsError> {
        super::open_unit("alpha", alpha)?;
        if candidate.len() != self.dim {
            return Err(StatsError::Shape(format!(
                "the candidate has {} coordinates but the replicas have {}",
                candidate.len(),
                self.dim
            )));
        }
        super::finite("candidate", candidate)?;
        let scores = match &self.replica_scores {
            Ok(s) => s,
            Err(reason) => {
                return Ok(Conformal {
                    score: None,
                    p: None,
                    reject: None,
                    replica_scores: None,
                    k: self.k,
                    alpha,
                    reason: Some(reason.clone()),
                });
            }
        };
        let score = candidate
            .iter()
            .zip(self.mean.iter().zip(&self.sd))
            .map(|(&x, (&m, &sd))| ((x - m) / sd).abs())
            .fold(0.0, f64::max);
        let at_least = scores.iter().filter(|&&s| s >= score).count();
        let p = (1 + at_least) as f64 / (self.k + 1) as f64;
        Ok(Conformal {
            score: Some(score),
            p: Some(p),
            reject: Some(p <= alpha),
            replica_scores: Some(scores.clone()),
            k: self.k,
            alpha,
            reason: None,
        })
    }
}

/// Tests `candidate` against K `replicas` (each a coordinate vector) at level `alpha`.
pub fn conformal(
    replicas: &[Vec<f64>],
    candidate: &[f64],
    alpha: f64,
) -> Result<Conformal, StatsError> {
    Calibration::new(replicas)?.test(candidate, alpha)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 19 replicas spread over a small box, deterministic (a fixed Weyl sequence).
    fn fleet(k: usize) -> Vec<Vec<f64>> {
        (0..k)
            .map(|i| {
                let t = i as f64;
                vec![
                    1.8 + 0.1 * ((t * 0.618_034) % 1.0),
                    0.2 * ((t * 0.414_214) % 1.0),
                    0.05 * ((t * 0.732_051) % 1.0),
                ]
            })
            .collect()
    }

    /// The paper's K = 19 fleet: a candidate more atypical than every replica gets the
    /// attainable minimum p = 1/20 = 0.05 and is rejected at α = 0.05.
    #[test]
    fn a_candidate_beyond_every_replica_gets_p_one_over_k_plus_one() {
        let replicas = fleet(19);
        let r = conformal(&replicas, &[4.0, 1.5, 0.34], DEFAULT_ALPHA).unwrap();
        assert_eq!(r.p, Some(0.05));
        assert_eq!(r.reject, Some(true));
        let scores = r.replica_scores.unwrap();
        assert_eq!(scores.len(), 19);
        assert!(scores.iter().all(|&s| s < r.score.unwrap()));
    }

    /// A replica's own vector is as typical as the fleet: not rejected.
    #[test]
    fn a_typical_candidate_is_not_rejected() {
        let replicas = fleet(19);
        let r = conformal(&replicas, &replicas[4], DEFAULT_ALPHA).unwrap();
        assert!(r.p.unwrap() > 0.05);
        assert_eq!(r.reject, Some(false));
    }

    /// By hand, K = 3 replicas of one coordinate: 0, 1, 5. Leave-one-out: replica 0 against
    /// {1, 5} (mean 3, SD √8): |0 − 3|/√8 = 1.0607; replica 1 against {0, 5} (2.5, √12.5):
    /// 0.4243; replica 2 against {0, 1} (0.5, √0.5): 6.3640. Candidate 4 against all (mean 2,
    /// SD √7): 0.7559, so replicas 0 and 2 score at least as high: p = (1 + 2)/4 = 0.75.
    #[test]
    fn leave_one_out_scores_by_hand() {
        let replicas = vec![vec![0.0], vec![1.0], vec![5.0]];
        let r = conformal(&replicas, &[4.0], 0.05).unwrap();
        let s = r.replica_scores.unwrap();
        let want = [3.0 / 8f64.sqrt(), 1.5 / 12.5f64.sqrt(), 4.5 / 0.5f64.sqrt()];
        for (got, want) in s.iter().zip(want) {
            assert!((got - want).abs() < 1e-15, "{got} vs {want}");
        }
        assert!((r.score.unwrap() - 2.0 / 7f64.sqrt()).abs() < 1e-15);
        assert_eq!(r.p, Some(0.75));
        assert_eq!(r.reject, Some(false));
    }

    #[test]
    fn zero_sd_gives_null_with_a_reason() {
        let replicas = vec![vec![1.0, 2.0], vec![1.0, 3.0], vec![1.0, 4.0]];
        let r = conformal(&replicas, &[1.0, 9.0], 0.05).unwrap();
        assert_eq!((r.p, r.score, r.reject), (None, None, None));
        assert_eq!(
            r.reason.as_deref(),
            Some("coordinate 0 has zero SD across the 3 replicas")
        );
        let loo = vec![vec![1.0], vec![1.0], vec![2.0]];
        let r = conformal(&loo, &[1.0], 0.05).unwrap();
        assert_eq!(
            r.reason.as_deref(),
            Some("coordinate 0 has zero SD across the replicas other than replica 2")
        );
    }

    #[test]
    fn conformal_rejects_bad_shapes() {
        let two = vec![vec![1.0], vec![2.0]];
        assert_eq!(
            conformal(&two, &[1.0], 0.05).unwrap_err().to_string(),
            "the conformal test needs at least 3 replicas, got 2"
        );
        let ragged = vec![vec![1.0], vec![2.0, 1.0], vec![3.0]];
        assert!(conformal(&ragged, &[1.0], 0.05).is_err());
        let ok = vec![vec![1.0], vec![2.0], vec![4.0]];
        assert!(conformal(&ok, &[1.0, 2.0], 0.05).is_err());
        assert!(conformal(&ok, &[1.0], 1.5).is_err());
    }
}
