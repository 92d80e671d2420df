//! Precision at k: of the k items a score flags first, the share that are true positives,
//! with the ambiguity that ties at the cut leave.
//!
//! Items are ranked by score, most positive-like first (highest, or lowest with
//! `lower_is_positive`), ties in index order; the first k are `flagged`, and `precision` =
//! hits / k for that order. Scores compare as numbers, so −0.0 ties with 0.0, and infinities
//! rank as the extremes they are; NaN is refused.
//!
//! When the k-th item's score is shared by items on both sides of the cut, which of them are
//! flagged is an arbitrary tie-break: `tied` counts every item of that score (0 when the cut
//! falls between two different scores), and `precision_min`/`precision_max` are the least and
//! the most precision any tie-break could give: with `above` items strictly before the tie
//! group, `inside` = k − above of its `tied` items flagged, and `t` positives among them, the
//! flagged positives of the group range from max(0, inside − (tied − t)) to min(inside, t).

use serde::Serialize;

use super::StatsError;

/// Precision at k of a ranking of scores against known positives.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Precision {
    /// hits / k, with ties broken by index.
    pub precision: f64,
    /// Positives among the flagged.
    pub hits: usize,
    pub k: usize,
    /// The k flagged indices (0-based into the scores), in rank order.
    pub flagged: Vec<usize>,
    /// How many items share the k-th item's score when that score straddles the cut; 0 when
    /// the cut is clean.
    pub tied: usize,
    /// The least and the most precision over every tie-break at the cut (both `precision`
    /// when the cut is clean).
    pub precision_min: f64,
    pub precision_max: f64,
    /// How many scores, and how many of them are positives.
    pub n: usize,
    pub n_positives: usize,
    pub lower_is_positive: bool,
}

/// Reads 0-based indices given as numbers (a file or a command-line list): each must be a
/// non-negative integer; `what` names the list in errors.
pub fn indices(what: &'static str, xs: &[f64]) -> Result<Vec<usize>, StatsError> {
    xs.iter()
        .enumerate()
        .map(|(position, &x)| {
            if x.is_finite() && x >= 0.0 && x.fract() == 0.0 && x < usize::MAX as f64 {
                Ok(x as usize)
            } else {
                Err(StatsError::Shape(format!(
                    "`{what}` has {x} at position {position}, expected a 0-based index (a non-negative integer)"
                )))
            }
        })
        .collect()
}

/// Precision at `k` of `scores` against the true `positives` (0-based indices into
/// `scores`); see the module doc for the order, the tie-breaks and `tied`.
pub fn precision(
    scores: &[f64],
    positives: &[usize],
    k: usize,
    lower_is_positive: bool,
) -> Result<Precision, StatsError> {
    let n = scores.len();
    if n == 0 {
        return Err(StatsError::Empty { what: "scores" });
    }
    if let Some(index) = scores.iter().position(|x| x.is_nan()) {
        return Err(StatsError::NotFinite {
            what: "scores",
            index,
            value: scores[index],
        });
    }
    if k == 0 || k > n {
        return Err(StatsError::Shape(format!(
            "`k` is {k}, but it must lie between 1 and the number of scores ({n})"
        )));
    }
    let mut is_positive = vec![false; n];
    let mut first_at = vec![0usize; n];
    for (position, &i) in positives.iter().enumerate() {
        if i >= n {
            return Err(StatsError::Shape(format!(
                "`positives` has index {i} at position {position}, but there are {n} scores (indices 0 to {})",
                n - 1
            )));
        }
        if is_positive[i] {
            return Err(StatsError::Shape(format!(
                "`positives` repeats index {i} (at positions {} and {position})",
                first_at[i]
            )));
        }
        is_positive[i] = true;
        first_at[i] = position;
    }
    // Most positive-like first; `partial_cmp` never fails (no NaN) and ties −0.0 with 0.0;
    // the stable sort keeps tied items in index order.
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&i, &j| {
        let c = scores[j]
            .partial_cmp(&scores[i])
            .unwrap_or(std::cmp::Ordering::Equal);
        if lower_is_positive { c.reverse() } else { c }
    });
    let flagged: Vec<usize> = order[..k].to_vec();
    let hits = flagged.iter().filter(|&&i| is_positive[i]).count();
    let cut = scores[order[k - 1]];
    let straddles = k < n && scores[order[k]] == cut;
    let (tied, min_hits, max_hits) = if straddles {
        let group: Vec<usize> = order
            .iter()
            .copied()
            .filter(|&i| scores[i] == cut)
            .collect();
        let tied = group.len();
        let above = order[..k].iter().filter(|&&i| scores[i] != cut).count();
        let hits_above = order[..above].iter().filter(|&&i| is_positive[i]).count();
        let inside = k - above;
        let t = group.iter().filter(|&&i| is_positive[i]).count();
        let least = inside.saturating_sub(tied - t);
        (tied, hits_above + least, hits_above + inside.min(t))
    } else {
        (0, hits, hits)
    };
    let share = |h: usize| h as f64 / k as f64;
    Ok(Precision {
        precision: share(hits),
        hits,
        k,
        flagged,
        tied,
        precision_min: share(min_hits),
        precision_max: share(max_hits),
        n,
        n_positives: positives.len(),
        lower_is_positive,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// By hand: scores 0.9 0.8 0.8 0.8 0.1 (indices 0–4), positives {1, 4}, k = 2. Ranked
    /// 0, 1, 2, 3, 4; flagged [0, 1], hits 1 (index 1), precision 0.5. The k-th score 0.8 is
    /// shared by indices 1, 2, 3 across the cut: tied 3; above = 1 (index 0, not positive),
    /// inside = 1 of the 3, of which t = 1 is positive: the flagged one may be it (max 1/2)
    /// or not (min 0/2).
    #[test]
    fn ties_at_the_cut_give_a_range() {
        let r = precision(&[0.9, 0.8, 0.8, 0.8, 0.1], &[1, 4], 2, false).unwrap();
        assert_eq!(r.flagged, vec![0, 1]);
        assert_eq!((r.hits, r.tied), (1, 3));
        assert_eq!(
            (r.precision, r.precision_min, r.precision_max),
            (0.5, 0.0, 0.5)
        );
    }

    /// By hand: the same scores with k = 4 take the whole tie group: a clean cut between
    /// 0.8 and 0.1, tied 0, flagged [0, 1, 2, 3], hits 1, precision 0.25 = min = max.
    #[test]
    fn a_clean_cut_has_no_tie() {
        let r = precision(&[0.9, 0.8, 0.8, 0.8, 0.1], &[1, 4], 4, false).unwrap();
        assert_eq!(r.flagged, vec![0, 1, 2, 3]);
        assert_eq!((r.hits, r.tied), (1, 0));
        assert_eq!(
            (r.precision, r.precision_min, r.precision_max),
            (0.25, 0.25, 0.25)
        );
    }

    /// By hand, losses (lower is positive): scores 3 1 2 1 5, positives {2, 3}, k = 1. Ranked
    /// 1, 3 (both 1.0, index order), 2, 0, 4: flagged [1], hits 0; tied 2 (indices 1 and 3,
    /// one of which is positive): min 0, max 1. With −0.0 and 0.0 as the two lowest scores,
    /// they tie as well.
    #[test]
    fn lower_is_positive_and_signed_zeros() {
        let r = precision(&[3.0, 1.0, 2.0, 1.0, 5.0], &[2, 3], 1, true).unwrap();
        assert_eq!((r.flagged.clone(), r.hits, r.tied), (vec![1], 0, 2));
        assert_eq!((r.precision_min, r.precision_max), (0.0, 1.0));
        let z = precision(&[0.0, -0.0, 1.0], &[1], 1, true).unwrap();
        assert_eq!((z.flagged, z.tied, z.precision_max), (vec![0], 2, 1.0));
    }

    /// A positive-heavy tie group: scores 1 1 1 0, positives {0, 1, 2}, k = 2: tied 3, all
    /// three positive, so every tie-break gives 2/2 (min = max = 1).
    #[test]
    fn a_tie_of_positives_is_not_ambiguous() {
        let r = precision(&[1.0, 1.0, 1.0, 0.0], &[0, 1, 2], 2, false).unwrap();
        assert_eq!(r.tied, 3);
        assert_eq!(
            (r.precision_min, r.precision, r.precision_max),
            (1.0, 1.0, 1.0)
        );
    }

    /// The paper's "P@60 = 1.000 on constructed corr60": 60 corrupted items among 200 whose
    /// scores separate them from the clean ones.
    #[test]
    fn separated_corruptions_give_precision_one() {
        let scores: Vec<f64> = (0..200)
            .map(|i| {
                if i % 3 == 0 && i < 180 {
                    10.0 + i as f64
                } else {
                    i as f64 / 1000.0
                }
            })
            .collect();
        let positives: Vec<usize> = (0..180).step_by(3).collect();
        assert_eq!(positives.len(), 60);
        let r = precision(&scores, &positives, 60, false).unwrap();
        assert_eq!((r.precision, r.hits, r.k, r.tied), (1.0, 60, 60, 0));
    }

    #[test]
    fn bad_input_names_the_value() {
        let e = |s: &[f64], p: &[usize], k| precision(s, p, k, false).unwrap_err().to_string();
        assert_eq!(
            e(&[1.0, 2.0], &[0], 0),
            "`k` is 0, but it must lie between 1 and the number of scores (2)"
        );
        assert_eq!(
            e(&[1.0, 2.0], &[0], 3),
            "`k` is 3, but it must lie between 1 and the number of scores (2)"
        );
        assert_eq!(
            e(&[1.0, 2.0], &[0, 2], 1),
            "`positives` has index 2 at position 1, but there are 2 scores (indices 0 to 1)"
        );
        assert_eq!(
            e(&[1.0, 2.0, 3.0], &[1, 0, 1], 1),
            "`positives` repeats index 1 (at positions 0 and 2)"
        );
        assert_eq!(
            e(&[1.0, f64::NAN], &[0], 1),
            "`scores` has a non-finite value (NaN) at position 1"
        );
        assert_eq!(e(&[], &[], 1), "`scores` is empty");
        assert_eq!(
            indices("positives", &[1.0, 2.5]).unwrap_err().to_string(),
            "`positives` has 2.5 at position 1, expected a 0-based index (a non-negative integer)"
        );
        assert!(indices("positives", &[-1.0]).is_err());
        assert_eq!(indices("positives", &[0.0, 7.0]).unwrap(), vec![0, 7]);
    }

    /// tests/reference/precision_cases.json: 60 random cases (many with ties) computed by
    /// the numpy re-implementation in tests/reference/stats_reference.py (`precision_cases`):
    /// `numpy.argsort(-scores, kind="stable")` (or of the scores for losses), hits counted
    /// with `numpy.isin`, and the tie range by enumerating which tied items are flagged.
    /// Counts and indices must agree exactly, the ratios to 1e-15.
    #[test]
    fn agrees_with_the_numpy_reference() {
        let cases: serde_json::Value =
            serde_json::from_str(include_str!("../../tests/reference/precision_cases.json"))
                .unwrap();
        let cases = cases.as_array().unwrap();
        assert!(cases.len() >= 50);
        let mut with_ties = 0;
        for (c, case) in cases.iter().enumerate() {
            let scores: Vec<f64> = serde_json::from_value(case["scores"].clone()).unwrap();
            let positives: Vec<usize> = serde_json::from_value(case["positives"].clone()).unwrap();
            let k = case["k"].as_u64().unwrap() as usize;
            let lower = case["lower_is_positive"].as_bool().unwrap();
            let got =
                serde_json::to_value(precision(&scores, &positives, k, lower).unwrap()).unwrap();
            for field in ["hits", "flagged", "tied"] {
                assert_eq!(got[field], case["want"][field], "case {c}: `{field}`");
            }
            // Ratios of small integers: the same division on both sides, but the JSON
            // reading of the stored value is allowed the last bit.
            for field in ["precision", "precision_min", "precision_max"] {
                let (g, w) = (
                    got[field].as_f64().unwrap(),
                    case["want"][field].as_f64().unwrap(),
                );
                assert!((g - w).abs() <= 1e-15, "case {c}: `{field}` {g} vs {w}");
            }
            with_ties += usize::from(got["tied"] != 0);
        }
        assert!(with_ties >= 10, "only {with_ties} cases tie at the cut");
    }
}
