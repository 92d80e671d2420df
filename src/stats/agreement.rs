//! Agreement of two label vectors: the share of equal pairs with its Wilson interval, and
//! Cohen's κ (unweighted) with its asymptotic standard error.
//!
//! Labels are text: two labels are equal when their text is (the integer 1 read from a file
//! is the label `1`). κ = (p_o − p_e) / (1 − p_e), where p_o is the observed agreement and
//! p_e = Σ_k a_k·b_k / n² the agreement expected from the two sides' label frequencies. Its
//! standard error is the Fleiss–Cohen–Everitt (1969) asymptotic one under the alternative,
//! exactly as statsmodels' `cohens_kappa(table).std_kappa` computes it:
//!
//! var = (Σ_k p_kk·(1 − (r_k + c_k)(1 − κ))² + (1 − κ)²·Σ_{i≠j} p_ij·(c_i + r_j)²
//!        − (κ − p_e(1 − κ))²) / ((1 − p_e)²·n),
//!
//! with r and c the row (`a`) and column (`b`) label frequencies. Where the true variance is 0
//! rounding can leave a negative residue (statsmodels then gives nan); it is clamped to 0.
//! When both sides use one and the same label, p_e = 1 and κ is 0/0: it is `null` with a
//! `kappa_reason` (statsmodels and scikit-learn give nan). The contingency table is held
//! sparsely (only the pairs that occur), so many distinct labels cost no k² table.

use std::collections::BTreeMap;

use serde::Serialize;

use super::StatsError;
use super::proportion::wilson;

/// The agreement of two label vectors.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Agreement {
    /// Pairs whose labels are equal.
    pub agree: u64,
    pub n: u64,
    /// agree / n.
    pub rate: f64,
    /// The Wilson score interval of `rate` at `level`.
    pub lo: f64,
    pub hi: f64,
    pub level: f64,
    /// Cohen's κ, unweighted; null when the expected agreement is 1.
    pub kappa: Option<f64>,
    /// The asymptotic standard error of κ (Fleiss–Cohen–Everitt, as statsmodels'
    /// `std_kappa`); null with κ.
    pub kappa_se: Option<f64>,
    /// Why κ is null; null when it is defined.
    pub kappa_reason: Option<String>,
    /// The number of distinct labels on either side.
    pub categories: usize,
}

/// The agreement of `a` and `b`, paired by position, with the Wilson interval at `level`.
pub fn agreement<S: AsRef<str>>(a: &[S], b: &[S], level: f64) -> Result<Agreement, StatsError> {
    if a.len() != b.len() {
        return Err(StatsError::LengthMismatch {
            a: "a",
            b: "b",
            len_a: a.len(),
            len_b: b.len(),
        });
    }
    if a.is_empty() {
        return Err(StatsError::Shape(
            "`a` has 0 labels and `b` has 0: agreement needs at least one pair".to_owned(),
        ));
    }
    super::open_unit("level", level)?;
    // Label → (count in a, count in b); (label of a, label of b) → count, for the pairs that
    // occur.
    let mut margins: BTreeMap<&str, (u64, u64)> = BTreeMap::new();
    let mut table: BTreeMap<(&str, &str), u64> = BTreeMap::new();
    let mut agree: u64 = 0;
    for (x, y) in a.iter().zip(b) {
        let (x, y) = (x.as_ref(), y.as_ref());
        margins.entry(x).or_default().0 += 1;
        margins.entry(y).or_default().1 += 1;
        *table.entry((x, y)).or_default() += 1;
        agree += u64::from(x == y);
    }
    let n = a.len() as u64;
    let w = wilson(agree, n, level)?;
    let nf = n as f64;
    let freq = |label: &str| -> (f64, f64) {
        let (r, c) = margins.get(label).copied().unwrap_or((0, 0));
        (r as f64 / nf, c as f64 / nf)
    };
    let expected: f64 = margins
        .values()
        .map(|&(r, c)| (r as f64 / nf) * (c as f64 / nf))
        .sum();
    let (kappa, kappa_se, kappa_reason) = if margins.len() == 1 {
        let label = margins.keys().next().copied().unwrap_or_default();
        (
            None,
            None,
            Some(format!(
                "every label on both sides is `{label}`, so the agreement expected by chance is 1 and κ is 0/0"
            )),
        )
    } else {
        let kappa = (agree as f64 / nf - expected) / (1.0 - expected);
        let mut term_a = 0.0;
        let mut term_b = 0.0;
        for (&(x, y), &count) in &table {
            let p = count as f64 / nf;
            if x == y {
                let (r, c) = freq(x);
                term_a += p * (1.0 - (r + c) * (1.0 - kappa)).powi(2);
            } else {
                // statsmodels: probs[i, j]·(freq_col[i] + freq_row[j])².
                let c_i = freq(x).1;
                let r_j = freq(y).0;
                term_b += p * (c_i + r_j).powi(2);
            }
        }
        let term_b = (1.0 - kappa).powi(2) * term_b;
        let term_c = (kappa - expected * (1.0 - kappa)).powi(2);
        let var = (term_a + term_b - term_c) / (1.0 - expected).powi(2) / nf;
        (Some(kappa), Some(var.max(0.0).sqrt()), None)
    };
    Ok(Agreement {
        agree,
        n,
        rate: w.estimate,
        lo: w.lo,
        hi: w.hi,
        level,
        kappa,
        kappa_se,
        kappa_reason,
        categories: margins.len(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::Value;

    /// tests/reference/agreement_cases.json, written by tests/reference/agreement_reference.py.
    pub(crate) fn cases() -> Value {
        serde_json::from_str(include_str!("../../tests/reference/agreement_cases.json")).unwrap()
    }

    fn labels(v: &Value) -> Vec<String> {
        v.as_array()
            .unwrap()
            .iter()
            .map(|x| match x {
                Value::String(s) => s.clone(),
                other => other.to_string(),
            })
            .collect()
    }

    fn close(got: f64, want: f64, rel: f64) -> bool {
        (got - want).abs() <= rel * want.abs() + 1e-15
    }

    /// Every case of the reference (65: ties of labels, n from 1 to 200, one to six labels,
    /// integer and string labels, the integer 1 against the string "1"): agree, n, rate
    /// exactly; lo, hi within 1e-12 of statsmodels' `proportion_confint(method="wilson")`;
    /// κ within 1e-12 relative (+1e-15) of both scikit-learn's `cohen_kappa_score` and
    /// statsmodels' `cohens_kappa`; the SE within 1e-12 relative of statsmodels' `std_kappa`,
    /// and where statsmodels has nan from a negative rounding residue of its variance, the SE
    /// is below 1e-7 (the square root of such a residue).
    #[test]
    fn agreement_matches_sklearn_and_statsmodels() {
        let all = cases();
        let cases = all["agreement"].as_array().unwrap();
        assert!(cases.len() >= 50);
        for (i, c) in cases.iter().enumerate() {
            let r = agreement(
                &labels(&c["a"]),
                &labels(&c["b"]),
                c["level"].as_f64().unwrap(),
            )
            .unwrap();
            assert_eq!(r.agree, c["agree"].as_u64().unwrap(), "case {i}");
            assert_eq!(r.n, c["n"].as_u64().unwrap(), "case {i}");
            assert_eq!(r.rate, c["rate"].as_f64().unwrap(), "case {i}");
            assert_eq!(r.categories as u64, c["categories"].as_u64().unwrap());
            assert!((r.lo - c["lo"].as_f64().unwrap()).abs() < 1e-12, "case {i}");
            assert!((r.hi - c["hi"].as_f64().unwrap()).abs() < 1e-12, "case {i}");
            match (r.kappa, c["kappa_sklearn"].as_f64()) {
                (Some(k), Some(want)) => {
                    assert!(close(k, want, 1e-12), "case {i}: κ {k} vs sklearn {want}");
                    let sm = c["kappa_statsmodels"].as_f64().unwrap();
                    assert!(close(k, sm, 1e-12), "case {i}: κ {k} vs statsmodels {sm}");
                }
                (None, None) => {
                    assert!(r.kappa_reason.is_some() && r.kappa_se.is_none(), "case {i}");
                    continue;
                }
                other => panic!("case {i}: κ {other:?}"),
            }
            let se = r.kappa_se.unwrap();
            match c["kappa_se"].as_f64() {
                Some(want) => assert!(close(se, want, 1e-12), "case {i}: SE {se} vs {want}"),
                None => {
                    assert!(c["kappa_var"].as_f64().unwrap().abs() < 1e-14, "case {i}");
                    assert!(se < 1e-7, "case {i}: SE {se}");
                }
            }
        }
    }

    /// The paper: "live keys agreed with the blind labels on 199 of 200 episodes";
    /// statsmodels `proportion_confint(199, 200, method="wilson")` = (0.9722262956021069,
    /// 0.9991168312843989) (agreement_reference.py, the first case).
    #[test]
    fn the_papers_199_of_200() {
        let a: Vec<String> = (0..200).map(|i| (i % 3).to_string()).collect();
        let mut b = a.clone();
        b[17] = "x".to_owned();
        let r = agreement(&a, &b, 0.95).unwrap();
        assert_eq!((r.agree, r.n, r.rate), (199, 200, 0.995));
        assert!((r.lo - 0.9722262956021069).abs() < 1e-12, "{}", r.lo);
        assert!((r.hi - 0.9991168312843989).abs() < 1e-12, "{}", r.hi);
    }

    #[test]
    fn one_label_on_both_sides_has_no_kappa() {
        let r = agreement(&["ok", "ok"], &["ok", "ok"], 0.95).unwrap();
        assert_eq!((r.kappa, r.kappa_se, r.categories), (None, None, 1));
        assert!(r.kappa_reason.unwrap().contains("`ok`"));
        assert_eq!(r.rate, 1.0);
    }

    #[test]
    fn bad_input_is_named() {
        assert_eq!(
            agreement(&["1", "2"], &["1"], 0.95)
                .unwrap_err()
                .to_string(),
            "`a` has 2 values but `b` has 1; they must be paired one to one"
        );
        let none: [&str; 0] = [];
        assert_eq!(
            agreement(&none, &none, 0.95).unwrap_err().to_string(),
            "`a` has 0 labels and `b` has 0: agreement needs at least one pair"
        );
        assert_eq!(
            agreement(&["1"], &["1"], 1.5).unwrap_err().to_string(),
            "`level` must lie strictly between 0 and 1, got 1.5"
        );
    }
}
