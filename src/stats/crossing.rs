//! Where a mean paired difference curve crosses a threshold, with a paired bootstrap interval
//! of the crossing step.
//!
//! `a` and `b` are matrices [observations × steps] of the same observations in the same order
//! (an edited model's and a retrain's per-episode statistic at each budget rung, say). The
//! curve is D_j = mean_i(a_ij − b_ij) − threshold at each step x_j (`steps`, increasing;
//! 0, 1, 2, … by default). Its crossing is the first step j ≥ 1 at which D_j no longer has the
//! sign of D_0 (it reaches 0 or passes it), linearly interpolated between the two steps around
//! it: x_{j−1} + (x_j − x_{j−1})·D_{j−1} / (D_{j−1} − D_j), which is x_j when D_j = 0.
//!
//! There is no crossing (`step` null, with `reason`) when D_0 = 0 ("starts at the threshold":
//! the curve has no side to leave) or when every D_j has the sign of D_0 ("never crosses"). A
//! D_j within the rounding error of its computation counts as 0 (see `curve`); values so large
//! that a sum of n differences overflows are an error.
//!
//! The bootstrap resamples observations, paired: resample r draws n indices from
//! `PortableRng::with_stream(seed, r)` (`below(n)`, one per observation, in order) and uses
//! the same rows of `a` and `b`. `lo` and `hi` are the percentile interval at `level` of the
//! crossing steps of the resamples that cross, and null when no resample crosses or when the
//! observed curve does not cross; `crossed` counts them, and `never` is the share of
//! resamples that do not (never crossing, or starting at the threshold). The means
//! are sums in observation (or draw) order divided by n.

use rayon::prelude::*;
use serde::Serialize;

use super::rank::{Bootstrap, check_count};
use super::{StatsError, open_unit, percentile_interval};
use crate::base::rng::PortableRng;

/// Why a curve has no crossing step.
pub const STARTS_AT_THRESHOLD: &str = "starts at the threshold";
pub const NEVER_CROSSES: &str = "never crosses";

/// The crossing of a mean paired difference curve, with its bootstrap interval.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Crossing {
    /// The interpolated crossing step; null when there is none.
    pub step: Option<f64>,
    /// Why there is none ([`STARTS_AT_THRESHOLD`], [`NEVER_CROSSES`]); null when it crosses.
    pub reason: Option<String>,
    /// The two steps the crossing lies between (null when there is none).
    pub between: Option<[f64; 2]>,
    /// The percentile interval of the resamples' crossing steps (null without a bootstrap or
    /// when no resample crosses).
    pub lo: Option<f64>,
    pub hi: Option<f64>,
    pub level: Option<f64>,
    /// The bootstrap's resamples and seed (null without one).
    pub bootstrap: Option<usize>,
    pub seed: Option<u64>,
    /// How many resamples cross, and the share that never do (null without a bootstrap).
    pub crossed: Option<usize>,
    pub never: Option<f64>,
    /// Observations.
    pub n: usize,
    pub threshold: f64,
    /// The x-coordinate of each step.
    pub steps: Vec<f64>,
    /// The mean of a − b at each step (before the threshold is subtracted).
    pub diff: Vec<f64>,
}

/// Checks a matrix: at least one row, rows of equal length, finite values.
fn matrix(what: &'static str, m: &[Vec<f64>]) -> Result<usize, StatsError> {
    let Some(first) = m.first() else {
        return Err(StatsError::Empty { what });
    };
    let cols = first.len();
    for (r, row) in m.iter().enumerate() {
        if row.len() != cols {
            return Err(StatsError::Shape(format!(
                "`{what}` row {r} has {} values, but row 0 has {cols} (rows and columns count from 0)",
                row.len()
            )));
        }
        if let Some(c) = row.iter().position(|x| !x.is_finite()) {
            return Err(StatsError::Shape(format!(
                "`{what}` has a non-finite value ({}) at row {r}, column {c} (counting from 0)",
                row[c]
            )));
        }
    }
    Ok(cols)
}

/// The first crossing of `curve` (D_j, threshold subtracted): Ok(the interpolated step and the
/// steps around it), or Err(the reason there is none).
fn first_crossing(curve: &[f64], steps: &[f64]) -> Result<(f64, [f64; 2]), &'static str> {
    let d0 = curve[0];
    if d0 == 0.0 {
        return Err(STARTS_AT_THRESHOLD);
    }
    for j in 1..curve.len() {
        let (prev, here) = (curve[j - 1], curve[j]);
        if here == 0.0 || (here > 0.0) != (d0 > 0.0) {
            let (x0, x1) = (steps[j - 1], steps[j]);
            return Ok((x0 + (x1 - x0) * prev / (prev - here), [x0, x1]));
        }
    }
    Err(NEVER_CROSSES)
}

/// D_j over the observations `rows` (in that order). A D_j within the rounding error of its
/// computation, (n + 4)·ε·(mean |a_j| + mean |b_j| + |threshold|) with `mag` = |a| + |b|, is
/// exactly 0: on the threshold (0.3 − 0.1 − 0.2 is 2.8e-17 in binary, and must not decide on
/// which side a curve starts).
fn curve(
    d: &[f64],
    mag: &[f64],
    cols: usize,
    rows: impl Iterator<Item = usize>,
    threshold: f64,
) -> Vec<f64> {
    let mut sum = vec![0.0; cols];
    let mut size = vec![0.0; cols];
    let mut n = 0usize;
    for i in rows {
        let row = i * cols..(i + 1) * cols;
        for ((s, m), (x, y)) in sum
            .iter_mut()
            .zip(size.iter_mut())
            .zip(d[row.clone()].iter().zip(&mag[row]))
        {
            *s += x;
            *m += y;
        }
        n += 1;
    }
    let n = n as f64;
    sum.iter()
        .zip(&size)
        .map(|(s, m)| {
            let v = s / n - threshold;
            let tolerance = (n + 4.0) * f64::EPSILON * (m / n + threshold.abs());
            if v.abs() <= tolerance { 0.0 } else { v }
        })
        .collect()
}

/// The crossing of mean(a − b) − `threshold` over `steps` (default 0, 1, 2, …), with a paired
/// percentile bootstrap over observations when `bootstrap` is given (see the module doc).
pub fn crossing(
    a: &[Vec<f64>],
    b: &[Vec<f64>],
    steps: Option<&[f64]>,
    threshold: f64,
    bootstrap: Option<Bootstrap>,
) -> Result<Crossing, StatsError> {
    let cols = matrix("a", a)?;
    let cols_b = matrix("b", b)?;
    if a.len() != b.len() || cols != cols_b {
        return Err(StatsError::Shape(format!(
            "`a` is {} × {cols} but `b` is {} × {cols_b}; they must hold the same observations (rows) at the same steps (columns)",
            a.len(),
            b.len()
        )));
    }
    if cols < 2 {
        return Err(StatsError::Shape(format!(
            "`a` and `b` have {cols} step(s) (columns); a crossing needs at least 2"
        )));
    }
    if !threshold.is_finite() {
        return Err(StatsError::Shape(format!(
            "`threshold` must be a finite number, got {threshold}"
        )));
    }
    let steps: Vec<f64> = match steps {
        Some(s) => {
            if s.len() != cols {
                return Err(StatsError::Shape(format!(
                    "`steps` has {} values, but `a` and `b` have {cols} columns",
                    s.len()
                )));
            }
            if let Some(j) = s.iter().position(|x| !x.is_finite()) {
                return Err(StatsError::NotFinite {
                    what: "steps",
                    index: j,
                    value: s[j],
                });
            }
            if let Some(j) = (1..s.len()).find(|&j| s[j] <= s[j - 1]) {
                return Err(StatsError::Shape(format!(
                    "`steps` must increase, but position {j} ({}) is not above position {} ({})",
                    s[j],
                    j - 1,
                    s[j - 1]
                )));
            }
            s.to_vec()
        }
        None => (0..cols).map(|j| j as f64).collect(),
    };
    if let Some(b) = bootstrap {
        open_unit("level", b.level)?;
        check_count("bootstrap", b.resamples)?;
    }
    let n = a.len();
    let d: Vec<f64> = a
        .iter()
        .zip(b)
        .flat_map(|(ra, rb)| ra.iter().zip(rb).map(|(x, y)| x - y))
        .collect();
    let mag: Vec<f64> = a
        .iter()
        .zip(b)
        .flat_map(|(ra, rb)| ra.iter().zip(rb).map(|(x, y)| x.abs() + y.abs()))
        .collect();
    // A sum of n differences (a resample repeats rows) must stay finite: beyond, the curve is
    // NaN or infinite and says nothing.
    for j in 0..cols {
        let worst = (0..n).map(|i| mag[i * cols + j]).fold(0.0, f64::max);
        if !(worst * n as f64).is_finite() {
            return Err(StatsError::Shape(format!(
                "the values at step (column) {j} are too large: a sum of {n} differences of them overflows"
            )));
        }
    }
    let observed = curve(&d, &mag, cols, 0..n, threshold);
    let found = first_crossing(&observed, &steps);
    let mut result = Crossing {
        step: found.ok().map(|(x, _)| x),
        reason: found.err().map(str::to_owned),
        between: found.ok().map(|(_, around)| around),
        lo: None,
        hi: None,
        level: None,
        bootstrap: None,
        seed: None,
        crossed: None,
        never: None,
        n,
        threshold,
        // Recomputed rather than the threshold added back, so that it is exactly the mean.
        diff: curve(&d, &mag, cols, 0..n, 0.0),
        steps,
    };
    if let Some(boot) = bootstrap {
        // In parallel, each resample from its own stream, collected in resample order.
        let found: Vec<Option<f64>> = (0..boot.resamples)
            .into_par_iter()
            .map(|r| {
                let mut rng = PortableRng::with_stream(boot.seed, r as u64);
                let rows: Vec<usize> = (0..n).map(|_| rng.below(n as u64) as usize).collect();
                let c = curve(&d, &mag, cols, rows.into_iter(), threshold);
                first_crossing(&c, &result.steps).ok().map(|(x, _)| x)
            })
            .collect();
        let mut crossings: Vec<f64> = found.into_iter().flatten().collect();
        let crossed = crossings.len();
        // An interval of where the curve crosses is for a curve that crosses: of one that does
        // not, the share of resamples that never cross is what there is to say.
        if crossed > 0 && result.step.is_some() {
            let (lo, hi) = percentile_interval(&mut crossings, boot.level);
            result.lo = Some(lo);
            result.hi = Some(hi);
        }
        result.level = Some(boot.level);
        result.bootstrap = Some(boot.resamples);
        result.seed = Some(boot.seed);
        result.crossed = Some(crossed);
        result.never = Some((boot.resamples - crossed) as f64 / boot.resamples as f64);
    }
    Ok(result)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn boot(resamples: usize, seed: u64, level: f64) -> Option<Bootstrap> {
        Some(Bootstrap {
            resamples,
            seed,
            level,
        })
    }

    /// By hand: two observations over steps 100, 200, 300. d = a − b is [−2, −1, 1] and
    /// [−4, −1, 3]: the mean curve −3, −1, 2 first leaves the negative side at 300, between
    /// 200 and 300: 200 + 100·(−1)/(−1 − 2) = 233.33…; with threshold 1 the curve −4, −2, 1
    /// crosses at 200 + 100·(−2)/(−2 − 1) = 266.67.
    #[test]
    fn the_crossing_is_interpolated() {
        let a = vec![vec![0.0, 1.0, 3.0], vec![0.0, 2.0, 5.0]];
        let b = vec![vec![2.0, 2.0, 2.0], vec![4.0, 3.0, 2.0]];
        let steps = [100.0, 200.0, 300.0];
        let r = crossing(&a, &b, Some(&steps), 0.0, None).unwrap();
        assert_eq!(r.diff, vec![-3.0, -1.0, 2.0]);
        assert_eq!(r.step, Some(200.0 + 100.0 / 3.0));
        assert_eq!(r.between, Some([200.0, 300.0]));
        assert_eq!(r.reason, None);
        let t = crossing(&a, &b, Some(&steps), 1.0, None).unwrap();
        assert_eq!(t.step, Some(200.0 + 200.0 / 3.0));
        assert_eq!(
            (t.lo, t.bootstrap, t.crossed, t.never),
            (None, None, None, None)
        );
    }

    /// By hand: reaching the threshold exactly is a crossing at that step; a curve that
    /// starts on it, or stays on one side, has none, with its reason. Default steps 0, 1, 2.
    #[test]
    fn touching_starting_at_and_never_crossing() {
        let zero = vec![vec![0.0, 0.0, 0.0]];
        let r = crossing(&[vec![3.0, 1.0, 0.0]], &zero, None, 0.0, None).unwrap();
        assert_eq!((r.step, r.between), (Some(2.0), Some([1.0, 2.0])));
        let r = crossing(&[vec![0.0, 1.0, -1.0]], &zero, None, 0.0, None).unwrap();
        assert_eq!(
            (r.step, r.reason.as_deref()),
            (None, Some(STARTS_AT_THRESHOLD))
        );
        let r = crossing(&[vec![3.0, 2.0, 1.0]], &zero, None, 0.0, None).unwrap();
        assert_eq!((r.step, r.reason.as_deref()), (None, Some(NEVER_CROSSES)));
        // Passing 0 downwards between the first two steps: 3 → −1 crosses at 0.75.
        let r = crossing(&[vec![3.0, -1.0, 5.0]], &zero, None, 0.0, None).unwrap();
        assert_eq!(r.step, Some(0.75));
    }

    /// One observation: every resample is that observation, so all cross where it does and
    /// the interval is that point; a curve that never crosses gives never = 1, null bounds.
    /// Rounding does not decide on which side a curve starts or whether it touches: 0.3 − 0.1
    /// − 0.2 is 2.8e-17 in binary, and 0.8 − 0.6 − 0.2 is −5.6e-17; both are on the threshold.
    /// Differences too large to sum are an error, not a NaN curve; and a curve that does not
    /// cross has no interval, only the share of resamples that never cross.
    #[test]
    fn rounding_overflow_and_a_curve_that_does_not_cross() {
        let r = crossing(&[vec![0.3, 1.0]], &[vec![0.1, 0.0]], None, 0.2, None).unwrap();
        assert_eq!(
            (r.step, r.reason.as_deref()),
            (None, Some(STARTS_AT_THRESHOLD))
        );
        let r = crossing(
            &[vec![1.0, 0.8, 1.0]],
            &[vec![0.0, 0.6, 0.0]],
            None,
            0.2,
            None,
        )
        .unwrap();
        assert_eq!(r.step, Some(1.0), "touches the threshold at step 1");
        let r = crossing(
            &[vec![1.0, 0.3, 1.0]],
            &[vec![0.0, 0.1, 0.0]],
            None,
            0.2,
            None,
        )
        .unwrap();
        assert_eq!(r.step, Some(1.0));
        let err = crossing(
            &[vec![1e308, -1e308]],
            &[vec![-1e308, 1e308]],
            None,
            0.0,
            None,
        )
        .unwrap_err()
        .to_string();
        assert!(err.contains("too large"), "{err}");
        // Half the observations cross early, half never: the mean curve does not cross.
        let a = vec![vec![-1.0, 5.0], vec![-1.0, -9.0]];
        let b = vec![vec![0.0, 0.0], vec![0.0, 0.0]];
        let r = crossing(&a, &b, None, 0.0, boot(200, 3, 0.95)).unwrap();
        assert_eq!(r.reason.as_deref(), Some(NEVER_CROSSES));
        assert!(r.crossed.unwrap() > 0, "{r:?}");
        assert_eq!((r.lo, r.hi), (None, None));
    }

    #[test]
    fn a_single_observation_bootstraps_to_itself() {
        let zero = vec![vec![0.0, 0.0]];
        let r = crossing(&[vec![-1.0, 1.0]], &zero, None, 0.0, boot(50, 3, 0.9)).unwrap();
        assert_eq!(
            (r.lo, r.hi, r.crossed, r.never),
            (Some(0.5), Some(0.5), Some(50), Some(0.0))
        );
        let r = crossing(&[vec![1.0, 2.0]], &zero, None, 0.0, boot(50, 3, 0.9)).unwrap();
        assert_eq!(
            (r.lo, r.hi, r.crossed, r.never),
            (None, None, Some(0), Some(1.0))
        );
        assert_eq!(
            (r.bootstrap, r.seed, r.level),
            (Some(50), Some(3), Some(0.9))
        );
    }

    #[test]
    fn results_do_not_depend_on_the_number_of_threads() {
        let a: Vec<Vec<f64>> = (0..40)
            .map(|i| {
                (0..5)
                    .map(|j| ((i * 7 + j * 3) % 11) as f64 * 0.1 + j as f64 * 0.2)
                    .collect()
            })
            .collect();
        let b: Vec<Vec<f64>> = (0..40)
            .map(|i| vec![0.5 + (i % 3) as f64 * 0.1; 5])
            .collect();
        let on = |threads| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| crossing(&a, &b, None, 0.0, boot(300, 8, 0.95)).unwrap())
        };
        assert_eq!(on(1), on(3));
    }

    #[test]
    fn bad_input_names_the_row_and_column() {
        let e = |a: &[Vec<f64>], b: &[Vec<f64>], steps: Option<&[f64]>| {
            crossing(a, b, steps, 0.0, None).unwrap_err().to_string()
        };
        let ok = vec![vec![1.0, 2.0], vec![3.0, 4.0]];
        assert_eq!(
            e(&[vec![1.0, 2.0], vec![3.0]], &ok, None),
            "`a` row 1 has 1 values, but row 0 has 2 (rows and columns count from 0)"
        );
        assert_eq!(
            e(&ok, &[vec![1.0, 2.0], vec![f64::NAN, 1.0]], None),
            "`b` has a non-finite value (NaN) at row 1, column 0 (counting from 0)"
        );
        assert_eq!(
            e(&ok, &[vec![1.0, 2.0]], None),
            "`a` is 2 × 2 but `b` is 1 × 2; they must hold the same observations (rows) at the same steps (columns)"
        );
        assert_eq!(
            e(&ok, &ok, Some(&[1.0])),
            "`steps` has 1 values, but `a` and `b` have 2 columns"
        );
        assert_eq!(
            e(&ok, &ok, Some(&[2.0, 2.0])),
            "`steps` must increase, but position 1 (2) is not above position 0 (2)"
        );
        assert_eq!(
            e(&[vec![1.0]], &[vec![1.0]], None),
            "`a` and `b` have 1 step(s) (columns); a crossing needs at least 2"
        );
        assert_eq!(e(&[], &[], None), "`a` is empty");
        assert_eq!(
            crossing(&ok, &ok, None, 0.0, boot(0, 1, 0.95))
                .unwrap_err()
                .to_string(),
            "`bootstrap` must be at least 1"
        );
        assert!(crossing(&ok, &ok, None, 0.0, boot(10, 1, 1.0)).is_err());
    }

    /// tests/reference/crossing_cases.json: 60 random cases computed by the numpy
    /// re-implementation in tests/reference/stats_reference.py (`crossing_cases`), which
    /// replays the draw order above with the independent ChaCha20 of rng_reference.py and
    /// takes `numpy.quantile` of the crossing steps. Some never cross, some start at the
    /// threshold, some cross between the first two steps. Counts must agree
    /// exactly; steps and bounds to 1e-9 relative (the sums are taken in the same order, so
    /// in practice they agree to the last bit).
    #[test]
    fn agrees_with_the_numpy_reference() {
        let cases: serde_json::Value =
            serde_json::from_str(include_str!("../../tests/reference/crossing_cases.json"))
                .unwrap();
        let cases = cases.as_array().unwrap();
        assert!(cases.len() >= 50);
        let close =
            |got: Option<f64>, want: &serde_json::Value, what: &str| match (got, want.as_f64()) {
                (None, None) => {}
                (Some(g), Some(w)) => assert!(
                    (g - w).abs() <= 1e-9 * w.abs().max(1.0),
                    "{what}: {g} vs {w}"
                ),
                (g, _) => panic!("{what}: {g:?} vs {want}"),
            };
        let (mut never, mut starts, mut first_gap) = (0, 0, 0);
        for (c, case) in cases.iter().enumerate() {
            let m = |k: &str| -> Vec<Vec<f64>> { serde_json::from_value(case[k].clone()).unwrap() };
            let steps: Vec<f64> = serde_json::from_value(case["steps"].clone()).unwrap();
            let b = boot(
                case["bootstrap"].as_u64().unwrap() as usize,
                case["seed"].as_u64().unwrap(),
                case["level"].as_f64().unwrap(),
            );
            let threshold = case["threshold"].as_f64().unwrap();
            let r = crossing(&m("a"), &m("b"), Some(&steps), threshold, b).unwrap();
            let want = &case["want"];
            close(r.step, &want["step"], &format!("case {c} step"));
            close(r.lo, &want["lo"], &format!("case {c} lo"));
            close(r.hi, &want["hi"], &format!("case {c} hi"));
            assert_eq!(
                r.reason.as_deref(),
                want["reason"].as_str(),
                "case {c} reason"
            );
            assert_eq!(
                Some(want["crossed"].as_u64().unwrap() as usize),
                r.crossed,
                "case {c}"
            );
            assert_eq!(want["never"].as_f64(), r.never, "case {c} never");
            never += usize::from(r.reason.as_deref() == Some(NEVER_CROSSES));
            starts += usize::from(r.reason.as_deref() == Some(STARTS_AT_THRESHOLD));
            first_gap += usize::from(r.between.is_some_and(|[x0, _]| x0 == steps[0]));
        }
        assert!(
            never >= 5 && starts >= 3 && first_gap >= 5,
            "never {never}, starts {starts}, first gap {first_gap}"
        );
    }
}
