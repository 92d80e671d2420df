//! Action-bank divergence, the retrain floor and gap closure.
//!
//! A bank holds sampled action chunks at matched observations, shape
//! `[obs, samples, horizon, dim]`, with common random numbers across models, so sample s of
//! one bank is paired with sample s of another. The divergence of one observation is the mean
//! over paired samples and the horizon slice of the L1 norm over action dimensions; a region's
//! divergence is the mean over its observations, averaged over references. The floor is that
//! quantity for every unordered pair of independent retrains, with mean and sample SD over
//! pairs. Closure is the share of a baseline's gap to the floor that a model closes.
//!
//! Bootstrap intervals resample observations within each region (regions in name order):
//! resample r draws from `PortableRng::with_stream(seed, r)`, region by region, as many
//! observation indices as the region has.

use std::collections::BTreeMap;

use serde::Serialize;

use super::{Array, rank::Bootstrap};
use super::{StatsError, open_unit, percentile_interval, sample_sd};
use crate::base::rng::PortableRng;

/// A bank: `[obs, samples, horizon, dim]` in C order.
#[derive(Debug, Clone, PartialEq)]
pub struct Bank {
    pub obs: usize,
    pub samples: usize,
    pub horizon: usize,
    pub dim: usize,
    data: Vec<f64>,
}

impl Bank {
    /// A bank from a `.npy` array; `name` names it in errors.
    pub fn from_array(name: &str, array: Array) -> Result<Bank, StatsError> {
        let [obs, samples, horizon, dim] = array.shape[..] else {
            return Err(StatsError::Shape(format!(
                "bank `{name}` has shape {:?}; expected [obs, samples, horizon, dim]",
                array.shape
            )));
        };
        if obs
            .checked_mul(samples)
            .and_then(|n| n.checked_mul(horizon))
            .and_then(|n| n.checked_mul(dim))
            != Some(array.data.len())
        {
            return Err(StatsError::Shape(format!(
                "bank `{name}` has shape {:?} but {} values",
                array.shape,
                array.data.len()
            )));
        }
        if array.data.is_empty() {
            return Err(StatsError::Shape(format!(
                "bank `{name}` has shape {:?}, with an empty axis",
                array.shape
            )));
        }
        Ok(Bank {
            obs,
            samples,
            horizon,
            dim,
            data: array.data,
        })
    }

    fn shape(&self) -> [usize; 4] {
        [self.obs, self.samples, self.horizon, self.dim]
    }

    /// The L1 norm over dims of sample `s` of observation `o` at step `t`, against `other`.
    fn l1(&self, other: &Bank, o: usize, s: usize, t: usize) -> f64 {
        let start = ((o * self.samples + s) * self.horizon + t) * self.dim;
        self.data[start..start + self.dim]
            .iter()
            .zip(&other.data[start..start + self.dim])
            .map(|(a, b)| (a - b).abs())
            .sum()
    }
}

/// Checks that banks agree in shape, labels cover every observation and the horizon slice
/// fits; returns the observation indices of each region.
fn layout(
    banks: &[(&str, &Bank)],
    regions: &[String],
    horizon: (usize, usize),
) -> Result<BTreeMap<String, Vec<usize>>, StatsError> {
    let (first_name, first) = banks[0];
    for (name, b) in &banks[1..] {
        if b.shape() != first.shape() {
            return Err(StatsError::Shape(format!(
                "bank `{name}` has shape {:?} but `{first_name}` has {:?}",
                b.shape(),
                first.shape()
            )));
        }
    }
    if regions.len() != first.obs {
        return Err(StatsError::Shape(format!(
            "{} region labels for {} observations",
            regions.len(),
            first.obs
        )));
    }
    let (start, end) = horizon;
    if start >= end || end > first.horizon {
        return Err(StatsError::Shape(format!(
            "horizon [{start}, {end}) is not a non-empty slice of the banks' {} steps",
            first.horizon
        )));
    }
    let mut by_region: BTreeMap<String, Vec<usize>> = BTreeMap::new();
    for (o, r) in regions.iter().enumerate() {
        by_region.entry(r.clone()).or_default().push(o);
    }
    Ok(by_region)
}

/// Per observation, and per region and step, the divergence of one pair of banks.
struct PairDivergence {
    per_obs: Vec<f64>,
    /// Region → per-step mean over the region's observations and the samples.
    profile: BTreeMap<String, Vec<f64>>,
}

fn pair(
    a: &Bank,
    b: &Bank,
    by_region: &BTreeMap<String, Vec<usize>>,
    (start, end): (usize, usize),
) -> PairDivergence {
    let steps = end - start;
    let mut per_obs = vec![0.0; a.obs];
    let mut profile = BTreeMap::new();
    for (region, obs) in by_region {
        let mut steps_sum = vec![0.0; steps];
        for &o in obs {
            let mut total = 0.0;
            for t in start..end {
                let at_t: f64 = (0..a.samples).map(|s| a.l1(b, o, s, t)).sum();
                steps_sum[t - start] += at_t / a.samples as f64;
                total += at_t;
            }
            per_obs[o] = total / (a.samples * steps) as f64;
        }
        let n = obs.len() as f64;
        profile.insert(region.clone(), steps_sum.iter().map(|x| x / n).collect());
    }
    PairDivergence { per_obs, profile }
}

/// One region's divergence with its bootstrap interval.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct RegionDivergence {
    pub mean: f64,
    pub lo: Option<f64>,
    pub hi: Option<f64>,
    pub obs: usize,
}

/// A model's divergence to the references, per region.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct Divergence {
    pub regions: BTreeMap<String, RegionDivergence>,
    pub profile: BTreeMap<String, Vec<f64>>,
    /// Region → per-observation divergence (averaged over references), in observation order.
    pub per_obs: BTreeMap<String, Vec<f64>>,
    pub horizon: [usize; 2],
    pub references: usize,
    pub bootstrap: Option<Bootstrap>,
}

fn check_bootstrap(b: Option<Bootstrap>) -> Result<(), StatsError> {
    if let Some(b) = b {
        open_unit("level", b.level)?;
        super::rank::check_count("resamples", b.resamples)?;
    }
    Ok(())
}

/// `per_obs` regrouped by region, in observation order.
fn grouped(
    per_obs: &[f64],
    by_region: &BTreeMap<String, Vec<usize>>,
) -> BTreeMap<String, Vec<f64>> {
    by_region
        .iter()
        .map(|(r, obs)| (r.clone(), obs.iter().map(|&o| per_obs[o]).collect()))
        .collect()
}

/// Resampled statistics per region: `stat` receives the resampled positions within the
/// region (0-based into its observation list) and returns the statistic, or `None` when it
/// is undefined for that resample (such resamples are left out of the interval).
fn region_bootstrap(
    sizes: &BTreeMap<String, usize>,
    b: Bootstrap,
    mut stat: impl FnMut(&str, &[usize]) -> Option<f64>,
) -> BTreeMap<String, (f64, f64)> {
    let mut values: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    let mut idx = Vec::new();
    for r in 0..b.resamples {
        let mut rng = PortableRng::with_stream(b.seed, r as u64);
        for (region, &n) in sizes {
            idx.clear();
            idx.extend((0..n).map(|_| rng.below(n as u64) as usize));
            if let Some(v) = stat(region, &idx) {
                values.entry(region.clone()).or_default().push(v);
            }
        }
    }
    values
        .into_iter()
        .map(|(r, mut v)| (r, percentile_interval(&mut v, b.level)))
        .collect()
}

fn mean_at(xs: &[f64], idx: &[usize]) -> f64 {
    idx.iter().map(|&i| xs[i]).sum::<f64>() / idx.len() as f64
}

/// The divergence of `bank` to each of `references`, per region of `regions` (one label per
/// observation), over the step slice `horizon = (start, end)`.
pub fn divergence(
    bank: &Bank,
    references: &[Bank],
    regions: &[String],
    horizon: (usize, usize),
    bootstrap: Option<Bootstrap>,
) -> Result<Divergence, StatsError> {
    check_bootstrap(bootstrap)?;
    if references.is_empty() {
        return Err(StatsError::Empty { what: "references" });
    }
    let names: Vec<String> = (0..references.len())
        .map(|i| format!("reference {i}"))
        .collect();
    let mut all = vec![("model", bank)];
    all.extend(names.iter().map(String::as_str).zip(references));
    let by_region = layout(&all, regions, horizon)?;
    let k = references.len() as f64;
    let mut per_obs = vec![0.0; bank.obs];
    let mut profile: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    for reference in references {
        let p = pair(bank, reference, &by_region, horizon);
        for (acc, x) in per_obs.iter_mut().zip(&p.per_obs) {
            *acc += x / k;
        }
        for (region, steps) in p.profile {
            let acc = profile
                .entry(region)
                .or_insert_with(|| vec![0.0; steps.len()]);
            for (a, x) in acc.iter_mut().zip(steps) {
                *a += x / k;
            }
        }
    }
    let per_region = grouped(&per_obs, &by_region);
    let sizes = per_region
        .iter()
        .map(|(r, v)| (r.clone(), v.len()))
        .collect();
    let intervals = match bootstrap {
        Some(b) => region_bootstrap(&sizes, b, |r, idx| Some(mean_at(&per_region[r], idx))),
        None => BTreeMap::new(),
    };
    let regions = per_region
        .iter()
        .map(|(r, v)| {
            let ci = intervals.get(r);
            (
                r.clone(),
                RegionDivergence {
                    mean: v.iter().sum::<f64>() / v.len() as f64,
                    lo: ci.map(|c| c.0),
                    hi: ci.map(|c| c.1),
                    obs: v.len(),
                },
            )
        })
        .collect();
    Ok(Divergence {
        regions,
        profile,
        per_obs: per_region,
        horizon: [horizon.0, horizon.1],
        references: references.len(),
        bootstrap,
    })
}

/// One region's floor: the divergence between independent retrains, over pairs.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct RegionFloor {
    pub mean: f64,
    /// Sample SD over pairs; null for a single pair.
    pub sd: Option<f64>,
    pub pairs: usize,
}

#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct Floor {
    pub regions: BTreeMap<String, RegionFloor>,
    /// Region → per-step mean over pairs.
    pub profile: BTreeMap<String, Vec<f64>>,
    /// Region → per-observation divergence averaged over pairs, in observation order.
    pub per_obs: BTreeMap<String, Vec<f64>>,
    pub horizon: [usize; 2],
    pub banks: usize,
}

/// The retrain floor of at least two `banks`: every unordered pair's divergence per region.
pub fn floor(
    banks: &[Bank],
    regions: &[String],
    horizon: (usize, usize),
) -> Result<Floor, StatsError> {
    if banks.len() < 2 {
        return Err(StatsError::TooFew {
            what: "banks",
            need: 2,
            got: banks.len(),
        });
    }
    let names: Vec<String> = (0..banks.len()).map(|i| format!("bank {i}")).collect();
    let all: Vec<(&str, &Bank)> = names.iter().map(String::as_str).zip(banks).collect();
    let by_region = layout(&all, regions, horizon)?;
    let mut pair_means: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    let mut profile: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    let mut per_obs = vec![0.0; banks[0].obs];
    let pairs = banks.len() * (banks.len() - 1) / 2;
    for i in 0..banks.len() {
        for j in i + 1..banks.len() {
            let p = pair(&banks[i], &banks[j], &by_region, horizon);
            for (acc, x) in per_obs.iter_mut().zip(&p.per_obs) {
                *acc += x / pairs as f64;
            }
            for (region, obs) in &by_region {
                let m = obs.iter().map(|&o| p.per_obs[o]).sum::<f64>() / obs.len() as f64;
                pair_means.entry(region.clone()).or_default().push(m);
            }
            for (region, steps) in p.profile {
                let acc = profile
                    .entry(region)
                    .or_insert_with(|| vec![0.0; steps.len()]);
                for (a, x) in acc.iter_mut().zip(steps) {
                    *a += x / pairs as f64;
                }
            }
        }
    }
    let regions = pair_means
        .into_iter()
        .map(|(r, v)| {
            let floor = RegionFloor {
                mean: v.iter().sum::<f64>() / v.len() as f64,
                sd: sample_sd(&v),
                pairs: v.len(),
            };
            (r, floor)
        })
        .collect();
    Ok(Floor {
        regions,
        profile,
        per_obs: grouped(&per_obs, &by_region),
        horizon: [horizon.0, horizon.1],
        banks: banks.len(),
    })
}

/// One region's gap closure.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RegionClosure {
    /// 100·(base − model)/(base − floor); null when undefined (see `reason`).
    pub closure_pct: Option<f64>,
    pub lo: Option<f64>,
    pub hi: Option<f64>,
    pub reason: Option<String>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Closure {
    pub regions: BTreeMap<String, RegionClosure>,
    pub bootstrap: Option<Bootstrap>,
}

/// The share of `base`'s gap to `floor` that `model` closes, per region, with a bootstrap
/// interval that resamples observations jointly for all three.
pub fn closure(
    model: &Divergence,
    base: &Divergence,
    floor: &Floor,
    bootstrap: Option<Bootstrap>,
) -> Result<Closure, StatsError> {
    check_bootstrap(bootstrap)?;
    for (name, horizon) in [("base", base.horizon), ("floor", floor.horizon)] {
        if horizon != model.horizon {
            return Err(StatsError::Shape(format!(
                "the {name} was measured over horizon {horizon:?} but the model over {:?}",
                model.horizon
            )));
        }
    }
    for (name, per_obs) in [("base", &base.per_obs), ("floor", &floor.per_obs)] {
        let sizes = |m: &BTreeMap<String, Vec<f64>>| -> Vec<(String, usize)> {
            m.iter().map(|(r, v)| (r.clone(), v.len())).collect()
        };
        if sizes(per_obs) != sizes(&model.per_obs) {
            return Err(StatsError::Shape(format!(
                "the {name} has regions and observation counts {:?} but the model has {:?}",
                sizes(per_obs),
                sizes(&model.per_obs)
            )));
        }
    }
    let gap = |m: f64, b: f64, f: f64| 100.0 * (b - m) / (b - f);
    let mut defined = BTreeMap::new();
    let mut regions = BTreeMap::new();
    for (region, f) in &floor.regions {
        let (m, b) = (model.regions[region].mean, base.regions[region].mean);
        let reason = match f.sd {
            None => Some(format!(
                "the floor has {} pair, so its spread is unknown",
                f.pairs
            )),
            Some(sd) if b - f.mean <= 2.0 * sd => Some(format!(
                "base − floor = {} is within twice the floor's SD over pairs ({})",
                b - f.mean,
                2.0 * sd
            )),
            Some(_) => None,
        };
        if reason.is_none() {
            defined.insert(region.clone(), model.per_obs[region].len());
        }
        regions.insert(
            region.clone(),
            RegionClosure {
                closure_pct: reason.is_none().then(|| gap(m, b, f.mean)),
                lo: None,
                hi: None,
                reason,
            },
        );
    }
    if let Some(b) = bootstrap {
        let intervals = region_bootstrap(&defined, b, |r, idx| {
            let (m, bs, f) = (
                mean_at(&model.per_obs[r], idx),
                mean_at(&base.per_obs[r], idx),
                mean_at(&floor.per_obs[r], idx),
            );
            (bs != f).then(|| gap(m, bs, f))
        });
        for (r, (lo, hi)) in intervals {
            if let Some(c) = regions.get_mut(&r) {
                c.lo = Some(lo);
                c.hi = Some(hi);
            }
        }
    }
    Ok(Closure { regions, bootstrap })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A bank whose every entry is `f(o, s, t, j)`.
    fn bank(shape: [usize; 4], f: impl Fn(usize, usize, usize, usize) -> f64) -> Bank {
        let [obs, samples, horizon, dim] = shape;
        let mut data = Vec::new();
        for o in 0..obs {
            for s in 0..samples {
                for t in 0..horizon {
                    for j in 0..dim {
                        data.push(f(o, s, t, j));
                    }
                }
            }
        }
        Bank::from_array(
            "b",
            Array {
                shape: shape.to_vec(),
                data,
            },
        )
        .unwrap()
    }

    fn labels(xs: &[&str]) -> Vec<String> {
        xs.iter().map(|s| s.to_string()).collect()
    }

    /// By hand: model − reference = (o + 1)·(t + 1) in each of 2 dims, so the L1 norm is
    /// 2(o + 1)(t + 1); over steps 1..3 (t = 1, 2) its mean is 2(o + 1)·2.5 = 5(o + 1).
    /// Observations 0 and 2 are region A (5 and 15 → 10), observation 1 is B (10).
    #[test]
    fn divergence_by_hand() {
        let shape = [3, 2, 4, 2];
        let model = bank(shape, |o, _, t, _| ((o + 1) * (t + 1)) as f64);
        let zero = bank(shape, |_, _, _, _| 0.0);
        let regions = labels(&["A", "B", "A"]);
        let d = divergence(&model, &[zero.clone(), zero], &regions, (1, 3), None).unwrap();
        assert_eq!(d.regions["A"].mean, 10.0);
        assert_eq!(d.regions["B"].mean, 10.0);
        assert_eq!(d.regions["A"].obs, 2);
        assert_eq!(d.per_obs["A"], vec![5.0, 15.0]);
        // Region A's profile: steps t = 1, 2 → 2·(1 + 3)·(t + 1)/2 = 8, 12.
        assert_eq!(d.profile["A"], vec![8.0, 12.0]);
        assert_eq!(d.regions["A"].lo, None);
    }

    #[test]
    fn divergence_interval_contains_its_mean_and_follows_the_seed() {
        let shape = [40, 2, 3, 2];
        let model = bank(shape, |o, s, t, j| ((o * 7 + s * 3 + t + j) % 11) as f64);
        let reference = bank(shape, |o, s, _, j| ((o * 5 + s + j) % 7) as f64);
        let regions: Vec<String> = (0..40)
            .map(|o| if o % 3 == 0 { "A" } else { "B" }.to_string())
            .collect();
        let b = |seed| {
            Some(Bootstrap {
                resamples: 300,
                seed,
                level: 0.95,
            })
        };
        let d = divergence(
            &model,
            std::slice::from_ref(&reference),
            &regions,
            (0, 3),
            b(1),
        )
        .unwrap();
        for r in d.regions.values() {
            assert!(r.lo.unwrap() <= r.mean && r.mean <= r.hi.unwrap(), "{r:?}");
        }
        let again = divergence(
            &model,
            std::slice::from_ref(&reference),
            &regions,
            (0, 3),
            b(1),
        )
        .unwrap();
        assert_eq!(d, again);
        let other = divergence(&model, &[reference], &regions, (0, 3), b(2)).unwrap();
        assert_ne!(d.regions["A"].lo, other.regions["A"].lo);
    }

    /// Three retrains at constant offsets 0, 1, 3 in one dim: pair divergences 1, 3, 2 →
    /// mean 2, sample SD 1.
    #[test]
    fn floor_over_pairs_by_hand() {
        let shape = [2, 1, 2, 1];
        let banks: Vec<Bank> = [0.0, 1.0, 3.0]
            .iter()
            .map(|&c| bank(shape, move |_, _, _, _| c))
            .collect();
        let f = floor(&banks, &labels(&["A", "A"]), (0, 2)).unwrap();
        let a = &f.regions["A"];
        assert_eq!((a.mean, a.sd, a.pairs), (2.0, Some(1.0), 3));
        assert_eq!(f.per_obs["A"], vec![2.0, 2.0]);
        assert!(floor(&banks[..1], &labels(&["A", "A"]), (0, 2)).is_err());
    }

    /// Floor 2 ± 1, base 10, model 6: closure = 100·(10 − 6)/(10 − 2) = 50%. With a base of
    /// 3.5 (within 2 SD of the floor) it is undefined, with a reason.
    #[test]
    fn closure_by_hand_and_undefined_near_the_floor() {
        let shape = [4, 1, 1, 1];
        let retrains: Vec<Bank> = [0.0, 1.0, 3.0]
            .iter()
            .map(|&c| bank(shape, move |_, _, _, _| c))
            .collect();
        let regions = labels(&["A", "A", "A", "A"]);
        let f = floor(&retrains, &regions, (0, 1)).unwrap();
        let zero = bank(shape, |_, _, _, _| 0.0);
        let at = |c: f64| {
            let b = bank(shape, move |_, _, _, _| c);
            divergence(&b, std::slice::from_ref(&zero), &regions, (0, 1), None).unwrap()
        };
        let boot = Some(Bootstrap {
            resamples: 50,
            seed: 1,
            level: 0.95,
        });
        let c = closure(&at(6.0), &at(10.0), &f, boot).unwrap();
        let a = &c.regions["A"];
        assert_eq!(a.closure_pct, Some(50.0));
        assert_eq!((a.lo, a.hi), (Some(50.0), Some(50.0)));
        let c = closure(&at(3.0), &at(3.5), &f, None).unwrap();
        assert_eq!(c.regions["A"].closure_pct, None);
        assert!(
            c.regions["A"]
                .reason
                .as_deref()
                .unwrap()
                .contains("within twice")
        );
    }

    #[test]
    fn mismatched_banks_regions_and_horizons_are_errors() {
        let a = bank([2, 1, 3, 1], |_, _, _, _| 0.0);
        let b = bank([2, 1, 4, 1], |_, _, _, _| 0.0);
        let two = labels(&["A", "B"]);
        assert!(divergence(&a, std::slice::from_ref(&b), &two, (0, 2), None).is_err());
        assert!(divergence(&a, std::slice::from_ref(&a), &labels(&["A"]), (0, 2), None).is_err());
        assert!(divergence(&a, std::slice::from_ref(&a), &two, (2, 2), None).is_err());
        assert!(divergence(&a, std::slice::from_ref(&a), &two, (0, 4), None).is_err());
        let d3 = divergence(&a, std::slice::from_ref(&a), &two, (0, 3), None).unwrap();
        let d2 = divergence(&a, std::slice::from_ref(&a), &two, (0, 2), None).unwrap();
        let f = floor(&[a.clone(), a.clone()], &two, (0, 3)).unwrap();
        assert!(closure(&d2, &d3, &f, None).is_err());
        assert!(
            Bank::from_array(
                "x",
                Array {
                    shape: vec![2, 3],
                    data: vec![0.0; 6]
                }
            )
            .is_err()
        );
    }
}
