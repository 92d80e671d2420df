//! Spearman's rank correlation of two paired numeric vectors, with a two-sided p-value from
//! the t approximation or from a permutation test.
//!
//! ρ is Pearson's correlation of the average ranks (ties share the mean of their ranks), as
//! `scipy.stats.spearmanr` computes it. It is computed in integers up to one division: twice
//! an average rank is the integer u = 2·(values below) + (size of the tie group) + 1, the
//! doubled ranks of n values sum to n(n + 1), so with S = Σ u_i·v_i the centred cross product
//! is C = S − n(n + 1)² and likewise for the two sums of squares; ρ = C / √(Sxx·Syy). A
//! constant vector (Sxx or Syy = 0, detected exactly) has no ρ: `rho` and `p` are null with a
//! `reason` (scipy warns and gives nan).
//!
//! The t approximation is scipy's: t = ρ·√((n − 2) / ((1 + ρ)(1 − ρ))), two-sided p =
//! 2·P[T_{n−2} > |t|] (Student t from `statrs`); it needs n ≥ 3.
//!
//! The permutation test permutes the pairing. When n! is at most the permutations asked for,
//! every permutation of y is enumerated (Heap's algorithm: each step swaps two values, so S
//! is updated in O(1)) and the test is exact — as `scipy.stats.permutation_test(...,
//! permutation_type="pairings")` is when n! ≤ `n_resamples`; no seed is needed. Otherwise N
//! permutations are drawn: permutation r is `PortableRng::with_stream(seed, r)
//! .sample_indices(n, n)`, read as y'[i] = y[perm[i]]. The two-sided p-value is the one
//! scipy's `permutation_test` computes (scipy/stats/_resampling.py): with γ = |100·ε·ρ| (ε the
//! f64 machine epsilon) and a = 0 for an exact test, 1 for a random one,
//! p = min(1, 2·min(#{ρ' ≤ ρ + γ} + a, #{ρ' ≥ ρ − γ} + a) / (N + a)), so that permuted
//! statistics equal to the observed one up to rounding count on both sides. Each ρ' is
//! C' / √(Sxx·Syy) from its exact integer C', so equal statistics are equal floats here.

use rayon::prelude::*;
use serde::Serialize;
use statrs::distribution::{ContinuousCDF, StudentsT};

use super::rank::check_count;
use super::{StatsError, finite};
use crate::base::rng::PortableRng;

/// Spearman's ρ and its two-sided p-value.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Spearman {
    /// Null when either vector is constant.
    pub rho: Option<f64>,
    /// Two-sided; null with `rho`.
    pub p: Option<f64>,
    pub n: usize,
    /// `"t"` (the t approximation) or `"permutation"`.
    pub method: &'static str,
    /// The permutations the p-value is computed from (n! when exact); null for `"t"`.
    pub permutations: Option<usize>,
    /// Whether every permutation was enumerated; null for `"t"`.
    pub exact: Option<bool>,
    /// The seed of the random permutations; null for `"t"` and for an exact test.
    pub seed: Option<u64>,
    /// Why `rho` is null; null when it is defined.
    pub reason: Option<String>,
}

/// Twice the average rank of each value (ties share the mean of their ranks).
fn doubled_ranks(xs: &[f64]) -> Vec<i128> {
    let mut order: Vec<usize> = (0..xs.len()).collect();
    order.sort_unstable_by(|&a, &b| xs[a].total_cmp(&xs[b]));
    let mut ranks = vec![0i128; xs.len()];
    let mut start = 0;
    while start < order.len() {
        // `==`, not the total order: -0.0 and 0.0 are a tie.
        let mut end = start + 1;
        while end < order.len() && xs[order[end]] == xs[order[start]] {
            end += 1;
        }
        // Ranks start + 1 ..= end, whose mean doubled is start + 1 + end.
        for &i in &order[start..end] {
            ranks[i] = (start + 1 + end) as i128;
        }
        start = end;
    }
    ranks
}

/// n(n + 1)², the part of Σ u·v (and Σ u²) that centring removes.
fn centring(n: usize) -> i128 {
    let n = n as i128;
    n * (n + 1) * (n + 1)
}

/// Spearman's ρ of `x` and `y`, paired by position. `permutations`: the two-sided p-value
/// from a permutation test of that many permutations (exact when n! is at most that, else
/// drawn with `seed`, which is then required); without it, from the t approximation.
pub fn spearman(
    x: &[f64],
    y: &[f64],
    permutations: Option<usize>,
    seed: Option<u64>,
) -> Result<Spearman, StatsError> {
    if x.len() != y.len() {
        return Err(StatsError::LengthMismatch {
            a: "x",
            b: "y",
            len_a: x.len(),
            len_b: y.len(),
        });
    }
    finite("x", x)?;
    finite("y", y)?;
    let n = x.len();
    if u32::try_from(n).is_err() {
        return Err(StatsError::Shape(format!(
            "{n} pairs are more than a rank correlation takes ({})",
            u32::MAX
        )));
    }
    // The permutations used, and whether they are all of them.
    let plan = match permutations {
        None => {
            if n < 3 {
                return Err(StatsError::Shape(format!(
                    "the t approximation needs at least 3 pairs, got {n} (give permutations for a permutation test)"
                )));
            }
            None
        }
        Some(count) => {
            check_count("permutations", count)?;
            if n < 2 {
                return Err(StatsError::Shape(format!(
                    "a permutation test needs at least 2 pairs, got {n}"
                )));
            }
            match factorial_at_most(n, count) {
                Some(all) => Some((all, true, None)),
                None => {
                    let seed = seed.ok_or_else(|| {
                        StatsError::Shape(format!(
                            "a seed is needed (`seed` in an audit, `--seed` on the command line): {n}! permutations are more than the {count} asked for, so they are drawn at random"
                        ))
                    })?;
                    Some((count, false, Some(seed)))
                }
            }
        }
    };
    let mut result = Spearman {
        rho: None,
        p: None,
        n,
        method: if plan.is_some() { "permutation" } else { "t" },
        permutations: plan.map(|p| p.0),
        exact: plan.map(|p| p.1),
        seed: plan.and_then(|p| p.2),
        reason: None,
    };
    let u = doubled_ranks(x);
    let v = doubled_ranks(y);
    let offset = centring(n);
    let sxx = u.iter().map(|a| a * a).sum::<i128>() - offset;
    let syy = v.iter().map(|b| b * b).sum::<i128>() - offset;
    for (name, xs, ss) in [("x", x, sxx), ("y", y, syy)] {
        if ss == 0 {
            result.reason = Some(format!(
                "`{name}` is constant (every value is {}), so ρ is undefined",
                xs[0]
            ));
            return Ok(result);
        }
    }
    let denom = (sxx as f64 * syy as f64).sqrt();
    let rho_of = |s: i128| ((s - offset) as f64 / denom).clamp(-1.0, 1.0);
    let s: i128 = u.iter().zip(&v).map(|(a, b)| a * b).sum();
    let rho = rho_of(s);
    result.rho = Some(rho);
    result.p = Some(match plan {
        None => t_p(rho, n),
        Some((count, exact, seed)) => {
            let gamma = (f64::EPSILON * 100.0 * rho).abs();
            let tally = |s: i128| -> (u64, u64) {
                let r = rho_of(s);
                (u64::from(r <= rho + gamma), u64::from(r >= rho - gamma))
            };
            let (less, greater) = if exact {
                enumerate(&u, &v, tally)
            } else {
                let seed = seed.unwrap_or_default();
                (0..count)
                    .into_par_iter()
                    .map(|r| {
                        let perm = PortableRng::with_stream(seed, r as u64).sample_indices(n, n);
                        tally(u.iter().zip(&perm).map(|(a, &j)| a * v[j]).sum())
                    })
                    .reduce(|| (0, 0), |a, b| (a.0 + b.0, a.1 + b.1))
            };
            let adjustment = u64::from(!exact);
            let total = (count as u64 + adjustment) as f64;
            let p_less = (less + adjustment) as f64 / total;
            let p_greater = (greater + adjustment) as f64 / total;
            (2.0 * p_less.min(p_greater)).clamp(0.0, 1.0)
        }
    });
    Ok(result)
}

/// n! if it is at most `limit`, else `None`.
fn factorial_at_most(n: usize, limit: usize) -> Option<usize> {
    let mut f: usize = 1;
    for k in 2..=n {
        f = f.checked_mul(k).filter(|&f| f <= limit)?;
    }
    Some(f)
}

/// Sums `tally` over S = Σ u_i·v_π(i) for every permutation π of `v` (Heap's algorithm).
fn enumerate(u: &[i128], v: &[i128], tally: impl Fn(i128) -> (u64, u64)) -> (u64, u64) {
    let n = v.len();
    let mut v = v.to_vec();
    let mut s: i128 = u.iter().zip(&v).map(|(a, b)| a * b).sum();
    let mut counts = tally(s);
    let mut c = vec![0usize; n];
    let mut i = 1;
    while i < n {
        if c[i] < i {
            let j = if i % 2 == 0 { 0 } else { c[i] };
            // Swapping v_i and v_j changes S by (u_i − u_j)(v_j − v_i).
            s += (u[i] - u[j]) * (v[j] - v[i]);
            v.swap(i, j);
            let (l, g) = tally(s);
            counts = (counts.0 + l, counts.1 + g);
            c[i] += 1;
            i = 1;
        } else {
            c[i] = 0;
            i += 1;
        }
    }
    counts
}

/// The two-sided p of the t approximation, as scipy computes it.
fn t_p(rho: f64, n: usize) -> f64 {
    let dof = (n - 2) as f64;
    let t = rho * (dof / ((rho + 1.0) * (1.0 - rho))).max(0.0).sqrt();
    if t.is_infinite() {
        return 0.0;
    }
    StudentsT::new(0.0, 1.0, dof).map_or(f64::NAN, |d| (2.0 * d.sf(t.abs())).min(1.0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::Value;

    fn cases(section: &str) -> Vec<Value> {
        let all: Value =
            serde_json::from_str(include_str!("../../tests/reference/agreement_cases.json"))
                .unwrap();
        all[section].as_array().unwrap().clone()
    }

    fn floats(v: &Value) -> Vec<f64> {
        v.as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect()
    }

    fn close(got: f64, want: f64, rel: f64) -> bool {
        (got - want).abs() <= rel * want.abs() + 1e-15
    }

    /// tests/reference/agreement_cases.json (agreement_reference.py), `spearman_t`: 60 cases
    /// of `scipy.stats.spearmanr`, n from 3 to 120, a third with ties in x, a quarter in y:
    /// ρ within 1e-12 relative (+1e-15), p within 1e-10 relative (+1e-15).
    #[test]
    fn t_approximation_matches_scipy_spearmanr() {
        let cases = cases("spearman_t");
        assert!(cases.len() >= 50);
        for (i, c) in cases.iter().enumerate() {
            let r = spearman(&floats(&c["x"]), &floats(&c["y"]), None, None).unwrap();
            let (rho, p) = (r.rho.unwrap(), r.p.unwrap());
            let want = c["rho"].as_f64().unwrap();
            assert!(close(rho, want, 1e-12), "case {i}: ρ {rho} vs {want}");
            let want = c["p"].as_f64().unwrap();
            assert!(close(p, want, 1e-10), "case {i}: p {p} vs {want}");
            assert_eq!((r.method, r.permutations, r.exact), ("t", None, None));
        }
    }

    /// `spearman_exact`: `scipy.stats.permutation_test((x,), ..., permutation_type="pairings")`
    /// with n_resamples ≥ n!, n from 2 to 7, with ties: the same p within 1e-12, and n!
    /// permutations used.
    #[test]
    fn exact_permutation_matches_scipy_permutation_test() {
        for (i, c) in cases("spearman_exact").iter().enumerate() {
            let n = c["permutations"].as_u64().unwrap() as usize;
            let r = spearman(&floats(&c["x"]), &floats(&c["y"]), Some(n), None).unwrap();
            assert_eq!(r.exact, Some(true), "case {i}");
            assert_eq!(r.permutations, Some(c["used"].as_u64().unwrap() as usize));
            let want = c["rho"].as_f64().unwrap();
            assert!(close(r.rho.unwrap(), want, 1e-12), "case {i}");
            let want = c["p"].as_f64().unwrap();
            assert!(
                close(r.p.unwrap(), want, 1e-12),
                "case {i}: {:?} vs {want}",
                r.p
            );
        }
    }

    /// `spearman_random`: the documented draw order replayed with the pure-Python ChaCha20,
    /// ρ' by `spearmanr`, p by scipy's `permutation_test` formula: p within 1e-12.
    #[test]
    fn random_permutations_match_the_python_replay() {
        for (i, c) in cases("spearman_random").iter().enumerate() {
            let n = c["permutations"].as_u64().unwrap() as usize;
            let seed = c["seed"].as_u64().unwrap();
            let r = spearman(&floats(&c["x"]), &floats(&c["y"]), Some(n), Some(seed)).unwrap();
            assert_eq!((r.exact, r.seed), (Some(false), Some(seed)), "case {i}");
            let want = c["rho"].as_f64().unwrap();
            assert!(close(r.rho.unwrap(), want, 1e-12), "case {i}");
            let want = c["p"].as_f64().unwrap();
            assert!(
                close(r.p.unwrap(), want, 1e-12),
                "case {i}: {:?} vs {want}",
                r.p
            );
        }
    }

    #[test]
    fn heaps_algorithm_visits_every_permutation_once() {
        // With u = (1, 10, 100, 1000) and v a permutation of (1, 2, 3, 4), S tells π apart.
        let u = [1, 10, 100, 1000];
        let seen = std::cell::RefCell::new(std::collections::BTreeSet::new());
        let (l, _) = enumerate(&u, &[1, 2, 3, 4], |s| {
            assert!(seen.borrow_mut().insert(s), "{s} twice");
            (1, 0)
        });
        assert_eq!((l, seen.borrow().len()), (24, 24));
    }

    #[test]
    fn constant_input_has_no_rho() {
        let r = spearman(&[1.0, 2.0, 3.0], &[5.0, 5.0, 5.0], None, None).unwrap();
        assert_eq!((r.rho, r.p), (None, None));
        assert_eq!(
            r.reason.as_deref(),
            Some("`y` is constant (every value is 5), so ρ is undefined")
        );
    }

    #[test]
    fn perfect_rank_agreement_has_p_zero_under_t() {
        let r = spearman(&[1.0, 2.0, 3.0, 4.0], &[1.0, 4.0, 9.0, 16.0], None, None).unwrap();
        assert_eq!((r.rho, r.p), (Some(1.0), Some(0.0)));
    }

    #[test]
    fn bad_input_is_named() {
        let e = |x: &[f64], y: &[f64], p, s| spearman(x, y, p, s).unwrap_err().to_string();
        assert_eq!(
            e(&[1.0, 2.0], &[1.0], None, None),
            "`x` has 2 values but `y` has 1; they must be paired one to one"
        );
        assert_eq!(e(&[], &[], None, None), "`x` is empty");
        assert!(e(&[1.0, 2.0], &[1.0, 2.0], None, None).contains("at least 3 pairs, got 2"));
        assert!(e(&[1.0; 20], &[1.0; 20], Some(10), None).starts_with("a seed is needed"));
        assert_eq!(
            e(&[1.0, 2.0], &[1.0, 2.0], Some(0), None),
            "`permutations` must be at least 1"
        );
    }
}
