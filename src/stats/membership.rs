//! Membership audits (`mia`, `lira`): the loss-based membership
//! inference audit against a retrain null, and per-episode z-scores against reference
//! retrains.
//!
//! Losses arrive per episode (already loaded and keyed by episode id). Per-frame losses are
//! first reduced with [`draw_frames`] (a seeded draw of frames per episode, paired across
//! models) or, for the region-resolved level, used whole by [`by_region`]. Members have lower
//! loss, so every AUC here is oriented `lower_is_member`.

use std::collections::BTreeMap;

use serde::Serialize;

use super::Frame;
use super::rank::{Bootstrap, Ranked};
use super::{StatsError, mean, open_unit, percentile_interval, sample_sd};
use crate::base::rng::PortableRng;

/// The losses of `episodes` (a split) in split order; an episode without a loss is an error.
pub fn align(
    scores: &BTreeMap<u64, f64>,
    episodes: &[u64],
    split: &str,
    source: &str,
) -> Result<Vec<f64>, StatsError> {
    episodes
        .iter()
        .map(|e| {
            scores
                .get(e)
                .copied()
                .ok_or_else(|| StatsError::MissingEpisode {
                    episode: *e,
                    split: split.to_string(),
                    scores: source.to_string(),
                })
        })
        .collect()
}

/// Episode ids below this bound, and draws below 2^16, name a frame-draw stream.
const EPISODE_LIMIT: u64 = 1 << 48;

/// Draw `draw` of the per-episode losses: for each episode, `frames` of its frames (taken in
/// frame order, then `sample_indices` without replacement) from
/// `PortableRng::with_stream(frame_seed, draw · 2^48 + episode)`, averaged. The stream depends
/// only on (seed, draw, episode), so every model sees the same frames and draws are paired.
pub fn draw_frames(
    all: &[Frame],
    frames: usize,
    draw: u64,
    frame_seed: u64,
) -> Result<BTreeMap<u64, f64>, StatsError> {
    if frames == 0 {
        return Err(StatsError::Zero { what: "frames" });
    }
    if draw >= 1 << 16 {
        return Err(StatsError::Shape(format!(
            "draw {draw} is beyond the 65536 draws a frame seed names"
        )));
    }
    let mut by_episode: BTreeMap<u64, Vec<&Frame>> = BTreeMap::new();
    for f in all {
        by_episode.entry(f.episode).or_default().push(f);
    }
    let mut out = BTreeMap::new();
    for (episode, mut list) in by_episode {
        if episode >= EPISODE_LIMIT {
            return Err(StatsError::Shape(format!(
                "episode id {episode} is too large to name a frame-draw stream (limit 2^48)"
            )));
        }
        if list.len() < frames {
            return Err(StatsError::Shape(format!(
                "episode {episode} has {} frames, fewer than the {frames} to draw",
                list.len()
            )));
        }
        list.sort_by_key(|f| f.frame);
        let mut rng = PortableRng::with_stream(frame_seed, (draw << 48) | episode);
        let picked = rng.sample_indices(list.len(), frames);
        let sum: f64 = picked.iter().map(|&i| list[i].loss).sum();
        out.insert(episode, sum / frames as f64);
    }
    Ok(out)
}

/// One region's member loss level against the null's.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RegionLevel {
    pub mem_level: f64,
    pub null_mem_level: f64,
    pub mem_over_null: f64,
    /// The model's member frames in the region.
    pub frames: usize,
}

/// A model's mean member loss in one region: per member episode, the mean of its frames in
/// the region; then the mean over member episodes that have any.
fn region_levels(
    frames: &[Frame],
    members: &[u64],
) -> Result<BTreeMap<String, (f64, usize)>, StatsError> {
    let members: std::collections::BTreeSet<u64> = members.iter().copied().collect();
    let mut sums: BTreeMap<&str, BTreeMap<u64, (f64, usize)>> = BTreeMap::new();
    for f in frames.iter().filter(|f| members.contains(&f.episode)) {
        let region = f.region.as_deref().ok_or_else(|| {
            StatsError::Shape(format!(
                "frame {} of episode {} has no region label",
                f.frame, f.episode
            ))
        })?;
        let e = sums
            .entry(region)
            .or_default()
            .entry(f.episode)
            .or_insert((0.0, 0));
        e.0 += f.loss;
        e.1 += 1;
    }
    Ok(sums
        .into_iter()
        .map(|(region, episodes)| {
            let n_frames = episodes.values().map(|e| e.1).sum();
            let level =
                episodes.values().map(|(s, n)| s / *n as f64).sum::<f64>() / episodes.len() as f64;
            (region.to_string(), (level, n_frames))
        })
        .collect())
}

/// Region-resolved `mem_over_null` from every frame: the model's member level in each region
/// against the null models' levels there, averaged over null models.
pub fn by_region(
    model: &[Frame],
    null_models: &[Vec<Frame>],
    members: &[u64],
) -> Result<BTreeMap<String, RegionLevel>, StatsError> {
    if null_models.is_empty() {
        return Err(StatsError::Empty {
            what: "null_models",
        });
    }
    let levels = region_levels(model, members)?;
    let nulls = null_models
        .iter()
        .map(|n| region_levels(n, members))
        .collect::<Result<Vec<_>, _>>()?;
    let mut out = BTreeMap::new();
    for (region, (mem_level, frames)) in levels {
        let mut null_levels = Vec::with_capacity(nulls.len());
        for (k, n) in nulls.iter().enumerate() {
            let (level, _) = n.get(&region).ok_or_else(|| {
                StatsError::Shape(format!(
                    "null model {k} has no member frames in region `{region}`"
                ))
            })?;
            null_levels.push(*level);
        }
        let null_mem_level = mean(&null_levels);
        out.insert(
            region,
            RegionLevel {
                mem_level,
                null_mem_level,
                mem_over_null: mem_level / null_mem_level,
                frames,
            },
        );
    }
    Ok(out)
}

/// The membership inference audit's result (`mia`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Mia {
    /// Mean over the model's draws.
    pub auc: f64,
    pub auc_lo: Option<f64>,
    pub auc_hi: Option<f64>,
    pub null_auc_mean: f64,
    /// Sample SD over null readings; null with fewer than two.
    pub null_auc_sd: Option<f64>,
    /// Null models × draws.
    pub null_readings: usize,
    /// 2 · `null_auc_sd`.
    pub margin: Option<f64>,
    /// `auc − null_auc_mean`.
    pub vs_null: f64,
    pub mem_level: f64,
    pub null_mem_level: f64,
    pub mem_over_null: f64,
    pub mem_over_null_lo: Option<f64>,
    pub mem_over_null_hi: Option<f64>,
    pub n_members: usize,
    pub n_nonmembers: usize,
    pub draws: usize,
    pub bootstrap: Option<Bootstrap>,
    /// For per-frame losses with region labels.
    pub by_region: Option<BTreeMap<String, RegionLevel>>,
}

/// One reading's member and non-member losses, aligned to the splits.
struct Reading {
    members: Vec<f64>,
    nonmembers: Vec<f64>,
}

impl Reading {
    fn new(
        scores: &BTreeMap<u64, f64>,
        members: &[u64],
        nonmembers: &[u64],
        source: &str,
    ) -> Result<Reading, StatsError> {
        Ok(Reading {
            members: align(scores, members, "members", source)?,
            nonmembers: align(scores, nonmembers, "nonmembers", source)?,
        })
    }

    fn auc(&self) -> Result<f64, StatsError> {
        Ok(Ranked::new(&self.members, &self.nonmembers, true)?.auc())
    }
}

/// Per-position mean over readings.
fn average(rows: &[Vec<f64>]) -> Vec<f64> {
    let mut out = vec![0.0; rows[0].len()];
    for row in rows {
        for (o, x) in out.iter_mut().zip(row) {
            *o += x / rows.len() as f64;
        }
    }
    out
}

/// Per-frame losses of the model and of each null model, for the region-resolved levels.
pub type RegionFrames<'a> = (&'a [Frame], &'a [Vec<Frame>]);

/// The MIA of `model` (one per-episode loss map per draw) against `null_models` (for each,
/// one map per draw; every null model × draw is one null reading), on the `members` and
/// `nonmembers` splits; with `frames` (per-frame losses with region labels), `by_region` too. The bootstrap resamples episodes (members and non-members separately)
/// whose loss is averaged over draws; resample r's member indices, drawn first from stream r,
/// serve both the AUC and the `mem_over_null` interval, so the two are resampled jointly.
pub fn mia(
    model: &[BTreeMap<u64, f64>],
    null_models: &[Vec<BTreeMap<u64, f64>>],
    members: &[u64],
    nonmembers: &[u64],
    bootstrap: Option<Bootstrap>,
    frames: Option<RegionFrames>,
) -> Result<Mia, StatsError> {
    if let Some(b) = bootstrap {
        open_unit("level", b.level)?;
        super::rank::check_count("resamples", b.resamples)?;
    }
    if members.is_empty() {
        return Err(StatsError::Empty { what: "members" });
    }
    if nonmembers.is_empty() {
        return Err(StatsError::Empty { what: "nonmembers" });
    }
    if model.is_empty() {
        return Err(StatsError::Empty { what: "model" });
    }
    if null_models.is_empty() {
        return Err(StatsError::Empty {
            what: "null_models",
        });
    }
    let draws = model.len();
    if let Some(k) = null_models.iter().position(|n| n.len() != draws) {
        return Err(StatsError::Shape(format!(
            "null model {k} has {} draws but the model has {draws}",
            null_models[k].len()
        )));
    }
    let model_readings = model
        .iter()
        .enumerate()
        .map(|(d, s)| Reading::new(s, members, nonmembers, &format!("model (draw {d})")))
        .collect::<Result<Vec<_>, _>>()?;
    let mut null_readings = Vec::new();
    for (k, null) in null_models.iter().enumerate() {
        for (d, s) in null.iter().enumerate() {
            let source = format!("null model {k} (draw {d})");
            null_readings.push(Reading::new(s, members, nonmembers, &source)?);
        }
    }
    let model_aucs = model_readings
        .iter()
        .map(Reading::auc)
        .collect::<Result<Vec<_>, _>>()?;
    let null_aucs = null_readings
        .iter()
        .map(Reading::auc)
        .collect::<Result<Vec<_>, _>>()?;
    let auc = mean(&model_aucs);
    let null_auc_mean = mean(&null_aucs);
    let null_auc_sd = sample_sd(&null_aucs);
    let mem_level = mean(
        &model_readings
            .iter()
            .map(|r| mean(&r.members))
            .collect::<Vec<_>>(),
    );
    let null_mem_level = mean(
        &null_readings
            .iter()
            .map(|r| mean(&r.members))
            .collect::<Vec<_>>(),
    );
    if null_mem_level == 0.0 {
        return Err(StatsError::Shape(
            "the null models' member loss level is 0, so mem_over_null is undefined".into(),
        ));
    }
    let (mut auc_ci, mut ratio_ci) = ((None, None), (None, None));
    if let Some(b) = bootstrap {
        let rows = |rs: &[Reading], f: fn(&Reading) -> &Vec<f64>| {
            average(&rs.iter().map(|r| f(r).clone()).collect::<Vec<_>>())
        };
        let model_members = rows(&model_readings, |r| &r.members);
        let model_nonmembers = rows(&model_readings, |r| &r.nonmembers);
        let null_members = rows(&null_readings, |r| &r.members);
        let mut aucs =
            Ranked::new(&model_members, &model_nonmembers, true)?.bootstrap(b.resamples, b.seed);
        let (lo, hi) = percentile_interval(&mut aucs, b.level);
        auc_ci = (Some(lo), Some(hi));
        let nm = members.len() as u64;
        let mut ratios = Vec::with_capacity(b.resamples);
        for r in 0..b.resamples {
            let mut rng = PortableRng::with_stream(b.seed, r as u64);
            let (mut num, mut den) = (0.0, 0.0);
            for _ in 0..nm {
                let i = rng.below(nm) as usize;
                num += model_members[i];
                den += null_members[i];
            }
            if den != 0.0 {
                ratios.push(num / den);
            }
        }
        if !ratios.is_empty() {
            let (lo, hi) = percentile_interval(&mut ratios, b.level);
            ratio_ci = (Some(lo), Some(hi));
        }
    }
    Ok(Mia {
        auc,
        auc_lo: auc_ci.0,
        auc_hi: auc_ci.1,
        null_auc_mean,
        null_auc_sd,
        null_readings: null_readings.len(),
        margin: null_auc_sd.map(|sd| 2.0 * sd),
        vs_null: auc - null_auc_mean,
        mem_level,
        null_mem_level,
        mem_over_null: mem_level / null_mem_level,
        mem_over_null_lo: ratio_ci.0,
        mem_over_null_hi: ratio_ci.1,
        n_members: members.len(),
        n_nonmembers: nonmembers.len(),
        draws,
        bootstrap,
        by_region: frames
            .map(|(model, nulls)| by_region(model, nulls, members))
            .transpose()?,
    })
}

/// LiRA-style z-scores of a model's member losses against reference retrains.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Lira {
    /// Mean over member episodes of z = (loss − mean_ref) / sd_ref.
    pub mean_z: f64,
    /// Share of member episodes with z < −1.96 (lower loss than the references: member-like).
    pub share_member_side: f64,
    /// Share with z > 1.96.
    pub share_nonmember_side: f64,
    /// The range, over references, of each reference's own mean z against the others.
    pub null_mean_z_min: f64,
    pub null_mean_z_max: f64,
    pub n: usize,
    pub references: usize,
}

/// The z threshold of each side.
pub const LIRA_Z: f64 = 1.96;

fn z_scores(target: &[f64], refs: &[&[f64]]) -> Result<Vec<f64>, StatsError> {
    (0..target.len())
        .map(|i| {
            let column: Vec<f64> = refs.iter().map(|r| r[i]).collect();
            let sd = sample_sd(&column).unwrap_or(0.0);
            if sd == 0.0 {
                return Err(StatsError::Shape(format!(
                    "member episode at position {i} has zero SD across the references"
                )));
            }
            Ok((target[i] - mean(&column)) / sd)
        })
        .collect()
}

/// `model[i]` and `references[k][i]` are the losses of member episode i (aligned with
/// [`align`]). Needs at least 3 references, so that each left-out reference is scored against
/// two others.
pub fn lira(model: &[f64], references: &[Vec<f64>]) -> Result<Lira, StatsError> {
    super::finite("model", model)?;
    if references.len() < 3 {
        return Err(StatsError::Shape(format!(
            "lira needs at least 3 reference models, got {}",
            references.len()
        )));
    }
    for (k, r) in references.iter().enumerate() {
        if r.len() != model.len() {
            return Err(StatsError::Shape(format!(
                "reference {k} has {} member losses but the model has {}",
                r.len(),
                model.len()
            )));
        }
        super::finite("references", r)?;
    }
    let all: Vec<&[f64]> = references.iter().map(Vec::as_slice).collect();
    let z = z_scores(model, &all)?;
    let share = |f: fn(f64) -> bool| z.iter().filter(|&&x| f(x)).count() as f64 / z.len() as f64;
    let mut null_means = Vec::with_capacity(references.len());
    for k in 0..references.len() {
        let others: Vec<&[f64]> = (0..references.len())
            .filter(|&j| j != k)
            .map(|j| all[j])
            .collect();
        null_means.push(mean(&z_scores(all[k], &others)?));
    }
    Ok(Lira {
        mean_z: mean(&z),
        share_member_side: share(|x| x < -LIRA_Z),
        share_nonmember_side: share(|x| x > LIRA_Z),
        null_mean_z_min: null_means.iter().copied().fold(f64::INFINITY, f64::min),
        null_mean_z_max: null_means.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        n: z.len(),
        references: references.len(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scores(pairs: &[(u64, f64)]) -> BTreeMap<u64, f64> {
        pairs.iter().copied().collect()
    }

    #[test]
    fn a_missing_episode_is_an_error_never_dropped() {
        let s = scores(&[(1, 0.5), (2, 0.7)]);
        assert_eq!(
            align(&s, &[1, 3], "members", "model")
                .unwrap_err()
                .to_string(),
            "episode 3 of split `members` is absent from the scores of `model`"
        );
        assert_eq!(
            align(&s, &[2, 1], "members", "model").unwrap(),
            vec![0.7, 0.5]
        );
    }

    /// By hand: members 1, 2 and non-members 3, 4. The model's member losses (0.1, 0.2) are
    /// below both non-members (0.5, 0.6): AUC 1, member level 0.15. Two null models with
    /// member losses averaging 0.3 and 0.5 (level 0.4) and AUCs 0.75 and 0.5: null mean
    /// 0.625, SD √0.03125 = 0.1768, margin 0.3536; mem_over_null = 0.15 / 0.4 = 0.375.
    #[test]
    fn mia_by_hand() {
        let model = vec![scores(&[(1, 0.1), (2, 0.2), (3, 0.5), (4, 0.6)])];
        let null_a = vec![scores(&[(1, 0.2), (2, 0.4), (3, 0.3), (4, 0.5)])];
        let null_b = vec![scores(&[(1, 0.5), (2, 0.5), (3, 0.5), (4, 0.5)])];
        let m = mia(&model, &[null_a, null_b], &[1, 2], &[3, 4], None, None).unwrap();
        assert_eq!(m.auc, 1.0);
        assert!((m.mem_level - 0.15).abs() < 1e-15);
        assert!((m.null_mem_level - 0.4).abs() < 1e-15);
        assert!((m.mem_over_null - 0.375).abs() < 1e-15);
        assert_eq!(m.null_readings, 2);
        assert_eq!(m.null_auc_mean, 0.625);
        assert!((m.null_auc_sd.unwrap() - 0.03125f64.sqrt()).abs() < 1e-15);
        assert!((m.margin.unwrap() - 2.0 * 0.03125f64.sqrt()).abs() < 1e-15);
        assert_eq!(m.vs_null, 0.375);
        assert_eq!(m.auc_lo, None);
    }

    #[test]
    fn mia_intervals_contain_their_estimates() {
        let model = vec![scores(
            &(0..40)
                .map(|e| {
                    (
                        e,
                        0.1 + (e % 7) as f64 * 0.05 + if e < 20 { 0.0 } else { 0.1 },
                    )
                })
                .collect::<Vec<_>>(),
        )];
        let null = vec![scores(
            &(0..40)
                .map(|e| (e, 0.3 + (e % 5) as f64 * 0.04))
                .collect::<Vec<_>>(),
        )];
        let members: Vec<u64> = (0..20).collect();
        let nonmembers: Vec<u64> = (20..40).collect();
        let b = Some(Bootstrap {
            resamples: 400,
            seed: 3,
            level: 0.95,
        });
        let m = mia(
            &model,
            &[null.clone(), null],
            &members,
            &nonmembers,
            b,
            None,
        )
        .unwrap();
        assert!(m.auc_lo.unwrap() <= m.auc && m.auc <= m.auc_hi.unwrap());
        assert!(m.mem_over_null_lo.unwrap() <= m.mem_over_null);
        assert!(m.mem_over_null <= m.mem_over_null_hi.unwrap());
        assert_eq!(m.null_auc_sd, Some(0.0));
    }

    #[test]
    fn mia_rejects_mismatched_draws_and_missing_episodes() {
        let one = vec![scores(&[(1, 0.1), (2, 0.2)])];
        let two = vec![one[0].clone(), one[0].clone()];
        assert!(mia(&one, &[two], &[1], &[2], None, None).is_err());
        let e = mia(&one, std::slice::from_ref(&one), &[1], &[3], None, None).unwrap_err();
        assert_eq!(
            e.to_string(),
            "episode 3 of split `nonmembers` is absent from the scores of `model (draw 0)`"
        );
    }

    fn frame(episode: u64, frame: u64, region: &str, loss: f64) -> Frame {
        Frame {
            episode,
            frame,
            region: Some(region.to_string()),
            loss,
        }
    }

    /// Frame draws are paired: the same (seed, draw, episode) picks the same frames for any
    /// model, whatever order its frames come in; another draw picks others.
    #[test]
    fn frame_draws_are_paired_across_models() {
        let a: Vec<Frame> = (0..50).map(|f| frame(3, f, "PRE", f as f64)).collect();
        let mut b: Vec<Frame> = (0..50)
            .map(|f| frame(3, f, "PRE", 1000.0 + f as f64))
            .collect();
        b.reverse();
        let da = draw_frames(&a, 8, 0, 7).unwrap()[&3];
        let db = draw_frames(&b, 8, 0, 7).unwrap()[&3];
        assert_eq!(db - da, 1000.0);
        assert_ne!(draw_frames(&a, 8, 1, 7).unwrap()[&3], da);
        // Drawing every frame is the plain mean.
        assert_eq!(draw_frames(&a, 50, 0, 7).unwrap()[&3], 24.5);
        assert!(draw_frames(&a, 51, 0, 7).is_err());
    }

    /// By hand: member episode 1 has PRE frames 0.2, 0.4 (mean 0.3) and a BRANCH frame 1.0;
    /// the null model's PRE frames average 0.6 and its BRANCH frame is 0.5: PRE 0.3/0.6 = 0.5,
    /// BRANCH 1.0/0.5 = 2. Episode 9 is not a member and is ignored.
    #[test]
    fn region_resolved_mem_over_null() {
        let model = vec![
            frame(1, 0, "PRE", 0.2),
            frame(1, 1, "PRE", 0.4),
            frame(1, 2, "BRANCH", 1.0),
            frame(9, 0, "PRE", 100.0),
        ];
        let null = vec![
            frame(1, 0, "PRE", 0.6),
            frame(1, 1, "PRE", 0.6),
            frame(1, 2, "BRANCH", 0.5),
        ];
        let r = by_region(&model, &[null], &[1]).unwrap();
        assert!((r["PRE"].mem_over_null - 0.5).abs() < 1e-15);
        assert_eq!(r["PRE"].frames, 2);
        assert_eq!(r["BRANCH"].mem_over_null, 2.0);
    }

    /// By hand, one member episode, references 1, 2, 3 (mean 2, SD 1): a model loss of 0 has
    /// z = −2 (member side). Leave-one-out: reference 1 against {2, 3} (2.5, 0.7071) → −2.1213;
    /// reference 2 against {1, 3} (2, 1.4142) → 0; reference 3 against {1, 2} → +2.1213.
    #[test]
    fn lira_by_hand() {
        let refs = vec![vec![1.0], vec![2.0], vec![3.0]];
        let l = lira(&[0.0], &refs).unwrap();
        assert_eq!(l.mean_z, -2.0);
        assert_eq!((l.share_member_side, l.share_nonmember_side), (1.0, 0.0));
        assert!((l.null_mean_z_min + 1.5 / 0.5f64.sqrt()).abs() < 1e-12);
        assert!((l.null_mean_z_max - 1.5 / 0.5f64.sqrt()).abs() < 1e-12);
        assert!(lira(&[0.0], &refs[..2]).is_err());
        assert!(lira(&[0.0], &[vec![1.0], vec![1.0], vec![1.0]]).is_err());
    }
}
