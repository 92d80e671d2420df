//! Rank statistics of member against non-member scores: the AUC, its stratified bootstrap
//! interval, and the label-permutation test.
//!
//! AUC = P(member more member-like) + ½·P(tie), over all member–non-member pairs. It is
//! computed from ranks, never from the pairs: the pooled scores are sorted once into tie
//! groups ordered from least to most member-like, and twice the Mann–Whitney U is then the
//! exact integer Σ_g m_g·(2·N_{<g} + n_g), where m_g and n_g count the members and non-members
//! in group g and N_{<g} the non-members below it. A bootstrap resample only changes the
//! counts, so each resample costs O(n) (draw indices, count, one pass over the groups) with no
//! sorting, and integer arithmetic makes every AUC exact up to its final division.
//!
//! Determinism: resample (or permutation) r draws from `PortableRng::with_stream(seed, r)`,
//! members' indices first, then non-members'. The result is therefore fixed by the seed and
//! could be computed in any order or in parallel without changing a bit.

use rayon::prelude::*;
use serde::Serialize;

use super::{StatsError, finite, open_unit, percentile_interval};
use crate::base::rng::PortableRng;

/// The stratified percentile bootstrap's parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
pub struct Bootstrap {
    pub resamples: usize,
    pub seed: u64,
    pub level: f64,
}

/// An AUC, with its bootstrap interval when one was asked for.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Auc {
    pub auc: f64,
    /// Null without a bootstrap.
    pub lo: Option<f64>,
    pub hi: Option<f64>,
    pub n_members: usize,
    pub n_nonmembers: usize,
    pub lower_is_member: bool,
    pub level: Option<f64>,
    pub resamples: Option<usize>,
    pub seed: Option<u64>,
}

/// The permutation test of the AUC against relabelled pools.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Permutation {
    pub auc: f64,
    /// (1 + #{permutations with AUC ≥ observed}) / (N + 1).
    pub p: f64,
    /// The central `band_level` percentile band of the permutation AUCs.
    pub band_lo: f64,
    pub band_hi: f64,
    pub band_level: f64,
    pub permutations: usize,
    pub seed: u64,
    pub n_members: usize,
    pub n_nonmembers: usize,
    pub lower_is_member: bool,
}

/// The level of the permutation band.
pub const BAND_LEVEL: f64 = 0.95;

/// The most resamples or permutations one call takes: their AUCs are held in memory (8 bytes
/// each) to take percentiles, so an absurd count is refused rather than left to exhaust it.
pub const MAX_RESAMPLES: usize = 10_000_000;

pub(crate) fn check_count(what: &'static str, n: usize) -> Result<(), StatsError> {
    if n == 0 {
        Err(StatsError::Zero { what })
    } else if n > MAX_RESAMPLES {
        Err(StatsError::Shape(format!(
            "{n} {what} are more than the {MAX_RESAMPLES} one call takes"
        )))
    } else {
        Ok(())
    }
}

/// Member and non-member scores reduced to tie groups (0 = least member-like).
#[derive(Debug, Clone)]
pub struct Ranked {
    member_group: Vec<u32>,
    nonmember_group: Vec<u32>,
    /// How many scores (of both kinds) each group holds.
    group_size: Vec<u32>,
}

impl Ranked {
    /// Sorts the pooled scores once. `lower_is_member`: a lower score is more member-like
    /// (losses); otherwise a higher one is.
    pub fn new(
        members: &[f64],
        nonmembers: &[f64],
        lower_is_member: bool,
    ) -> Result<Ranked, StatsError> {
        finite("members", members)?;
        finite("nonmembers", nonmembers)?;
        let total = members.len() + nonmembers.len();
        if u32::try_from(total).is_err() {
            return Err(StatsError::Shape(format!(
                "{total} scores are more than a rank audit takes ({})",
                u32::MAX
            )));
        }
        let mut pooled: Vec<(f64, u32)> = members
            .iter()
            .chain(nonmembers)
            .enumerate()
            .map(|(i, &x)| (x, i as u32))
            .collect();
        pooled.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
        let mut group_of = vec![0u32; total];
        let mut group_size: Vec<u32> = Vec::new();
        let mut previous = None;
        for &(x, i) in &pooled {
            // `!=`, not the total order: -0.0 and 0.0 are a tie.
            if previous != Some(x) {
                group_size.push(0);
                previous = Some(x);
            }
            let g = group_size.len() - 1;
            group_size[g] += 1;
            group_of[i as usize] = g as u32;
        }
        if lower_is_member {
            let last = group_size.len() as u32 - 1;
            for g in &mut group_of {
                *g = last - *g;
            }
            group_size.reverse();
        }
        let nonmember_group = group_of.split_off(members.len());
        Ok(Ranked {
            member_group: group_of,
            nonmember_group,
            group_size,
        })
    }

    pub fn n_members(&self) -> usize {
        self.member_group.len()
    }

    pub fn n_nonmembers(&self) -> usize {
        self.nonmember_group.len()
    }

    fn pairs2(&self) -> f64 {
        2.0 * self.n_members() as f64 * self.n_nonmembers() as f64
    }

    /// Twice the Mann–Whitney U from per-group `[member, non-member]` counts. It never
    /// exceeds 2·m·n, and `new` caps m + n at 2^32, so 2·m·n ≤ 2^63 fits a u64.
    fn u2(counts: &[[u32; 2]]) -> u64 {
        let mut below: u64 = 0;
        let mut u2: u64 = 0;
        for &[m, n] in counts {
            u2 += u64::from(m) * (2 * below + u64::from(n));
            below += u64::from(n);
        }
        u2
    }

    /// The observed AUC.
    pub fn auc(&self) -> f64 {
        let mut counts = vec![[0u32; 2]; self.group_size.len()];
        for &g in &self.member_group {
            counts[g as usize][0] += 1;
        }
        for &g in &self.nonmember_group {
            counts[g as usize][1] += 1;
        }
        Ranked::u2(&counts) as f64 / self.pairs2()
    }

    /// The AUC of each stratified bootstrap resample, in resample order: members and
    /// non-members are each resampled with replacement to their own size.
    pub fn bootstrap(&self, resamples: usize, seed: u64) -> Vec<f64> {
        let (nm, nn) = (self.n_members() as u64, self.n_nonmembers() as u64);
        let pairs2 = self.pairs2();
        // Resamples run in parallel, each from its own stream, and are collected in resample
        // order, so the result is the same on any number of threads. Member and non-member
        // counts sit side by side: the increments and the pass over the groups touch one
        // array, allocated once per worker.
        (0..resamples)
            .into_par_iter()
            .map_init(
                || vec![[0u32; 2]; self.group_size.len()],
                |counts, r| {
                    let mut rng = PortableRng::with_stream(seed, r as u64);
                    counts.fill([0, 0]);
                    for _ in 0..nm {
                        counts[self.member_group[rng.below(nm) as usize] as usize][0] += 1;
                    }
                    for _ in 0..nn {
                        counts[self.nonmember_group[rng.below(nn) as usize] as usize][1] += 1;
                    }
                    Ranked::u2(counts) as f64 / pairs2
                },
            )
            .collect()
    }

    /// The observed AUC and the AUC of each label permutation, in permutation order:
    /// permutation r takes `rng.sample_indices(n, n_members)` of the pooled scores (members
    /// first, then non-members, in input order) as its members.
    ///
    /// With pooled midranks R, 2U = Σ_{members} 2R − m(m + 1), and 2R of a score is the
    /// integer 2·(scores below it) + (scores tied with it, itself included) + 1.
    pub fn permutations(&self, permutations: usize, seed: u64) -> (u128, Vec<u128>) {
        let mut below: u64 = 0;
        let mut weight_of_group = Vec::with_capacity(self.group_size.len());
        for &size in &self.group_size {
            weight_of_group.push(2 * below + u64::from(size) + 1);
            below += u64::from(size);
        }
        let weight: Vec<u64> = self
            .member_group
            .iter()
            .chain(&self.nonmember_group)
            .map(|&g| weight_of_group[g as usize])
            .collect();
        let m = self.n_members() as u128;
        let offset = m * (m + 1);
        let sum = |idx: &mut dyn Iterator<Item = usize>| -> u128 {
            idx.map(|i| u128::from(weight[i])).sum::<u128>() - offset
        };
        let observed = sum(&mut (0..self.n_members()));
        // In parallel, each permutation from its own stream, collected in order.
        let perms = (0..permutations)
            .into_par_iter()
            .map(|r| {
                let mut rng = PortableRng::with_stream(seed, r as u64);
                sum(&mut rng
                    .sample_indices(weight.len(), self.n_members())
                    .into_iter())
            })
            .collect();
        (observed, perms)
    }
}

/// The AUC of members against non-members, with a stratified percentile bootstrap interval
/// when `bootstrap` is given.
pub fn auc(
    members: &[f64],
    nonmembers: &[f64],
    lower_is_member: bool,
    bootstrap: Option<Bootstrap>,
) -> Result<Auc, StatsError> {
    if let Some(b) = bootstrap {
        open_unit("level", b.level)?;
        check_count("resamples", b.resamples)?;
    }
    let ranked = Ranked::new(members, nonmembers, lower_is_member)?;
    let (lo, hi) = match bootstrap {
        Some(b) => {
            let mut aucs = ranked.bootstrap(b.resamples, b.seed);
            let (lo, hi) = percentile_interval(&mut aucs, b.level);
            (Some(lo), Some(hi))
        }
        None => (None, None),
    };
    Ok(Auc {
        auc: ranked.auc(),
        lo,
        hi,
        n_members: members.len(),
        n_nonmembers: nonmembers.len(),
        lower_is_member,
        level: bootstrap.map(|b| b.level),
        resamples: bootstrap.map(|b| b.resamples),
        seed: bootstrap.map(|b| b.seed),
    })
}

/// The label-permutation test of the AUC, with p = (1 + #{perm ≥ obs}) / (N + 1).
pub fn permutation(
    members: &[f64],
    nonmembers: &[f64],
    lower_is_member: bool,
    permutations: usize,
    seed: u64,
) -> Result<Permutation, StatsError> {
    check_count("permutations", permutations)?;
    let ranked = Ranked::new(members, nonmembers, lower_is_member)?;
    let (observed, perms) = ranked.permutations(permutations, seed);
    let at_least = perms.iter().filter(|&&u2| u2 >= observed).count();
    let pairs2 = ranked.pairs2();
    let mut aucs: Vec<f64> = perms.iter().map(|&u2| u2 as f64 / pairs2).collect();
    let (band_lo, band_hi) = percentile_interval(&mut aucs, BAND_LEVEL);
    Ok(Permutation {
        auc: observed as f64 / pairs2,
        p: (1 + at_least) as f64 / (permutations + 1) as f64,
        band_lo,
        band_hi,
        band_level: BAND_LEVEL,
        permutations,
        seed,
        n_members: members.len(),
        n_nonmembers: nonmembers.len(),
        lower_is_member,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The pairwise definition, O(n²): the property tests' independent oracle.
    fn auc_by_pairs(members: &[f64], nonmembers: &[f64], lower_is_member: bool) -> f64 {
        let mut wins = 0.0;
        for &m in members {
            for &n in nonmembers {
                let (m, n) = if lower_is_member { (-m, -n) } else { (m, n) };
                wins += if m > n {
                    1.0
                } else if m == n {
                    0.5
                } else {
                    0.0
                };
            }
        }
        wins / (members.len() * nonmembers.len()) as f64
    }

    /// Small deterministic test scores with many ties (a cheap LCG, not the project RNG:
    /// these are inputs, not resamples).
    fn scores(n: usize, mut state: u64, levels: u64) -> Vec<f64> {
        (0..n)
            .map(|_| {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                ((state >> 33) % levels) as f64 / 4.0
            })
            .collect()
    }

    #[test]
    fn rank_auc_equals_the_pairwise_definition() {
        for (nm, nn, levels) in [(1, 1, 3), (7, 5, 3), (40, 33, 9), (50, 80, 1000)] {
            let m = scores(nm, 1, levels);
            let n = scores(nn, 2, levels);
            for lower in [false, true] {
                let got = auc(&m, &n, lower, None).unwrap().auc;
                let want = auc_by_pairs(&m, &n, lower);
                assert!(
                    (got - want).abs() < 1e-15,
                    "{nm}/{nn}/{lower}: {got} {want}"
                );
            }
        }
    }

    #[test]
    fn negative_zero_ties_with_zero() {
        assert_eq!(auc(&[-0.0], &[0.0], false, None).unwrap().auc, 0.5);
    }

    /// The paper's Proposition 1: a strictly increasing transform of every score leaves the
    /// AUC, its bootstrap interval and the permutation p unchanged, bit for bit.
    #[test]
    fn auc_is_invariant_under_strictly_increasing_transforms() {
        let m = scores(30, 3, 12);
        let n = scores(25, 4, 12);
        let g = |xs: &[f64]| xs.iter().map(|x| (3.0 * x).exp() - 7.0).collect::<Vec<_>>();
        let b = Some(Bootstrap {
            resamples: 300,
            seed: 9,
            level: 0.9,
        });
        for lower in [false, true] {
            assert_eq!(
                auc(&m, &n, lower, b).unwrap(),
                auc(&g(&m), &g(&n), lower, b).unwrap()
            );
            assert_eq!(
                permutation(&m, &n, lower, 200, 3).unwrap(),
                permutation(&g(&m), &g(&n), lower, 200, 3).unwrap()
            );
        }
    }

    #[test]
    fn orientation_flips_the_auc() {
        let m = scores(20, 5, 7);
        let n = scores(20, 6, 7);
        let hi = auc(&m, &n, false, None).unwrap().auc;
        let lo = auc(&m, &n, true, None).unwrap().auc;
        assert!((hi + lo - 1.0).abs() < 1e-15);
    }

    #[test]
    fn bootstrap_interval_contains_its_estimate_and_follows_the_seed() {
        let m = scores(60, 7, 50);
        let n: Vec<f64> = scores(60, 8, 50).iter().map(|x| x - 2.0).collect();
        let b = |seed| {
            Some(Bootstrap {
                resamples: 500,
                seed,
                level: 0.95,
            })
        };
        let r = auc(&m, &n, false, b(1)).unwrap();
        let (lo, hi) = (r.lo.unwrap(), r.hi.unwrap());
        assert!(lo <= r.auc && r.auc <= hi, "{lo} {} {hi}", r.auc);
        assert!(lo < hi);
        assert_eq!(r, auc(&m, &n, false, b(1)).unwrap());
        assert_ne!(r.lo, auc(&m, &n, false, b(2)).unwrap().lo);
    }

    /// Parallel resampling: the bytes are the same on one thread and on several.
    #[test]
    fn results_do_not_depend_on_the_number_of_threads() {
        let m = scores(300, 11, 40);
        let n = scores(280, 12, 40);
        let b = Some(Bootstrap {
            resamples: 400,
            seed: 5,
            level: 0.95,
        });
        let on = |threads| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                let a = auc(&m, &n, false, b).unwrap();
                let p = permutation(&m, &n, false, 300, 5).unwrap();
                format!("{}{}", serde_json::json!(a), serde_json::json!(p))
            })
        };
        assert_eq!(on(1), on(4));
    }

    #[test]
    fn permutation_p_is_small_for_separated_scores_and_large_for_exchangeable_ones() {
        let m: Vec<f64> = (0..20).map(|i| 100.0 + f64::from(i)).collect();
        let n: Vec<f64> = (0..20).map(f64::from).collect();
        let r = permutation(&m, &n, false, 999, 1).unwrap();
        assert_eq!(r.auc, 1.0);
        // No relabelling of 40 scores reaches AUC 1 in 999 draws (C(40, 20) ≈ 1.4e11).
        assert_eq!(r.p, 1.0 / 1000.0);
        assert!(r.band_lo < 0.5 && 0.5 < r.band_hi);
        let same = permutation(&n, &n, false, 999, 1).unwrap();
        assert_eq!(same.auc, 0.5);
        assert!(same.p > 0.3, "{}", same.p);
    }

    /// The fixed example with ties of tests/reference/stats_reference.py (`auc`): losses, so
    /// lower is member-like.
    const MEMBERS: [f64; 12] = [
        0.12, 0.30, 0.30, 0.05, 0.41, 0.22, 0.30, 0.18, 0.09, 0.27, 0.33, 0.15,
    ];
    const NONMEMBERS: [f64; 10] = [0.30, 0.44, 0.52, 0.27, 0.61, 0.38, 0.30, 0.47, 0.22, 0.58];

    /// sklearn.metrics.roc_auc_score([1]*12 + [0]*10, -scores) = 0.8333333333333334, and
    /// 0.16666666666666666 for the other orientation.
    #[test]
    fn auc_matches_sklearn_with_ties() {
        assert_eq!(
            auc(&MEMBERS, &NONMEMBERS, true, None).unwrap().auc,
            0.8333333333333334
        );
        assert_eq!(
            auc(&MEMBERS, &NONMEMBERS, false, None).unwrap().auc,
            0.16666666666666666
        );
    }

    /// stats_reference.py `auc` replays the draw order documented above with its own
    /// ChaCha20, scores each resample with sklearn's roc_auc_score and takes numpy.quantile:
    /// 200 resamples, seed 7, level 0.95 → [0.6623958333333333, 0.9544791666666668]; 150,
    /// seed 11, level 0.9 → [0.6745833333333333, 0.9416666666666667].
    #[test]
    fn bootstrap_interval_matches_the_python_replay() {
        let b = |resamples, seed, level| {
            Some(Bootstrap {
                resamples,
                seed,
                level,
            })
        };
        let r = auc(&MEMBERS, &NONMEMBERS, true, b(200, 7, 0.95)).unwrap();
        assert_eq!(
            (r.lo.unwrap(), r.hi.unwrap()),
            (0.6623958333333333, 0.9544791666666668)
        );
        let r = auc(&MEMBERS, &NONMEMBERS, true, b(150, 11, 0.9)).unwrap();
        assert_eq!(
            (r.lo.unwrap(), r.hi.unwrap()),
            (0.6745833333333333, 0.9416666666666667)
        );
    }

    /// stats_reference.py `auc`: 199 permutations, seed 3 → p = 0.01, band [0.24145833333333333,
    /// 0.7545833333333333].
    #[test]
    fn permutation_matches_the_python_replay() {
        let r = permutation(&MEMBERS, &NONMEMBERS, true, 199, 3).unwrap();
        assert_eq!(r.auc, 0.8333333333333334);
        assert_eq!(r.p, 0.01);
        // sklearn's trapezoidal AUC can differ from the exact rational in the last bit, and
        // the interpolated band inherits that.
        assert!(
            (r.band_lo - 0.24145833333333333).abs() < 1e-15,
            "{}",
            r.band_lo
        );
        assert!(
            (r.band_hi - 0.7545833333333333).abs() < 1e-15,
            "{}",
            r.band_hi
        );
    }

    #[test]
    fn rank_functions_reject_bad_input() {
        assert_eq!(
            auc(&[], &[1.0], false, None).unwrap_err().to_string(),
            "`members` is empty"
        );
        assert!(auc(&[1.0], &[f64::NAN], false, None).is_err());
        let zero = Some(Bootstrap {
            resamples: 0,
            seed: 1,
            level: 0.95,
        });
        assert!(auc(&[1.0], &[2.0], false, zero).is_err());
        assert!(permutation(&[1.0], &[2.0], false, 0, 1).is_err());
    }
}
