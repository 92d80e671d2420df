//! Operators on a trained policy, each a number of gradient steps (the budget) from its
//! weights, so that budgets compare across operators:
//!
//! - [`finetune`] (FT): descent on the retain set's squared loss — more clean training, the
//!   control that separates unlearning from it;
//! - [`ascent`]: ascent on the forget set's squared loss, stopped early by a retain-loss guard;
//! - [`redirect`]: descent towards retrieved clean counterfactual actions at the forget set's
//!   BRANCH states, anchored to the model's own predictions on the retain set, after the
//!   feasibility gate of the amendment (every BRANCH state has a clean counterfactual within
//!   [`GATE`]).
//!
//! Step sizes are relative: a step of `lr` moves by `lr / L` along the gradient, with `L` the
//! Lipschitz constant of the gradient (the largest eigenvalue of the data's `G / n`), so
//! `lr < 2` is stable descent and larger rates diverge.

use faer::Mat;
use serde_json::json;

use crate::Error;
use crate::model::{self, Gram, Model};
use crate::task::{self, Episode, OBS_DIM, OUT, Region};

/// The retrieval distance the feasibility gate allows (amendment `feasibility-gate`).
pub const GATE: f64 = 10.0;
/// Ascent stops once the retain loss exceeds this multiple of its starting value.
pub const RETAIN_GUARD: f64 = 1.5;
/// Ascent's default relative step size.
pub const ASCENT_LR: f64 = 0.003;
/// Weight of the retain anchor in redirect's objective.
pub const ANCHOR: f64 = 1.0;

fn demos(ids: &[u64]) -> Vec<Episode> {
    ids.iter().map(|&e| task::episode(e)).collect()
}

/// The episodes the model trained on, less some.
fn retain_of(m: &Model, forget: &[u64]) -> Vec<u64> {
    m.episodes
        .iter()
        .copied()
        .filter(|e| !forget.contains(e))
        .collect()
}

pub fn finetune(mut m: Model, retain: &[u64], lr: f64, budget: usize) -> Result<Model, Error> {
    let rows = model::frames(&demos(retain));
    let gram = Gram::new(&m, &rows);
    let step = lr / (gram.lipschitz() + m.lambda);
    let start = gram.mse(&m.weights_mat());
    let mut w = m.weights_mat();
    let mut taken = 0;
    let mut outcome = "budget";
    for _ in 0..budget {
        let mut g = gram.grad(&w);
        g += faer::Scale(m.lambda) * &w;
        w -= faer::Scale(step) * &g;
        taken += 1;
        let mse = gram.mse(&w);
        if !mse.is_finite() || mse > 1e6 * start {
            outcome = "diverged";
            break;
        }
    }
    m.set_weights(&w);
    m.final_loss = model::mean_l1(&m, &rows);
    m.history.push(json!({
        "op": "finetune", "lr": lr, "budget": budget, "steps": taken, "outcome": outcome,
        "retain_mse_before": start, "retain_mse_after": gram.mse(&w),
    }));
    Ok(m)
}

pub fn ascent(mut m: Model, forget: &[u64], lr: f64, budget: usize) -> Result<Model, Error> {
    let retain = retain_of(&m, forget);
    let f_rows = model::frames(&demos(forget));
    let r_rows = model::frames(&demos(&retain));
    let (gf, gr) = (Gram::new(&m, &f_rows), Gram::new(&m, &r_rows));
    let step = lr / gf.lipschitz();
    let mut w = m.weights_mat();
    let (f0, r0) = (gf.mse(&w), gr.mse(&w));
    let mut taken = 0;
    let mut outcome = "budget";
    for _ in 0..budget {
        let next = &w + faer::Scale(step) * gf.grad(&w);
        if gr.mse(&next) > RETAIN_GUARD * r0 {
            outcome = "retain-guard";
            break;
        }
        w = next;
        taken += 1;
    }
    m.set_weights(&w);
    m.final_loss = model::mean_l1(&m, &f_rows);
    m.history.push(json!({
        "op": "ascent", "lr": lr, "budget": budget, "steps": taken, "outcome": outcome,
        "forget_mse_before": f0, "forget_mse_after": gf.mse(&w),
        "retain_mse_before": r0, "retain_mse_after": gr.mse(&w),
    }));
    Ok(m)
}

/// Retrieval distance between observations: the arm's and the cup's positions (cm) and the
/// phase (one frame counting as 1 cm); infinite across gripper states (a counterfactual must
/// hold the cup when the state does).
fn obs_dist(a: &[f64; OBS_DIM], b: &[f64; OBS_DIM]) -> f64 {
    if a[4] != b[4] {
        return f64::INFINITY;
    }
    let frames = (a[5] - b[5]) * task::FRAMES as f64;
    let pos: f64 = a[..4]
        .iter()
        .zip(&b[..4])
        .map(|(x, y)| (x - y).powi(2))
        .sum();
    (pos + frames * frames).sqrt()
}

pub fn redirect(mut m: Model, forget: &[u64], budget: usize) -> Result<Model, Error> {
    let retain = retain_of(&m, forget);
    let clean = demos(&retain);
    let pool: Vec<(&[f64; OBS_DIM], [f64; OUT])> = clean
        .iter()
        .flat_map(|e| (0..e.obs.len()).map(move |t| (&e.obs[t], e.chunk(t))))
        .collect();
    // Retrieval: for every BRANCH state of the forget set, the nearest clean state's chunk.
    let mut targets = Vec::new();
    let mut worst: f64 = 0.0;
    for e in demos(forget) {
        for t in (0..e.obs.len()).filter(|&t| Region::of(t) == Region::Branch) {
            let (d, chunk) = pool
                .iter()
                .map(|(o, c)| (obs_dist(o, &e.obs[t]), c))
                .min_by(|a, b| a.0.total_cmp(&b.0))
                .ok_or_else(|| Error::Usage("no clean episodes to retrieve from".into()))?;
            worst = worst.max(d);
            targets.push((e.obs[t], *chunk));
        }
    }
    if worst > GATE {
        return Err(Error::Infeasible(format!(
            "a BRANCH state's nearest clean counterfactual is {worst:.2} cm away, beyond the gate of {GATE} cm"
        )));
    }
    let r_rows = model::frames(&clean);
    let (gb, gr) = (Gram::new(&m, &targets), Gram::new(&m, &r_rows));
    let step = 0.5 / (gb.lipschitz() + ANCHOR * gr.lipschitz());
    let w0 = m.weights_mat();
    let mut w = w0.clone();
    let before = gb.mse(&w);
    for _ in 0..budget {
        // The anchor's gradient: G_r (W − W0) / n_r.
        let diff: Mat<f64> = &w - &w0;
        let anchor = faer::Scale(1.0 / gr.n as f64) * (&gr.g * &diff);
        let g = gb.grad(&w) + faer::Scale(ANCHOR) * anchor;
        w -= faer::Scale(step) * &g;
    }
    m.set_weights(&w);
    m.final_loss = model::mean_l1(&m, &targets);
    m.history.push(json!({
        "op": "redirect", "budget": budget, "steps": budget, "branch_states": targets.len(),
        "max_retrieval_distance": worst, "gate": GATE,
        "counterfactual_mse_before": before, "counterfactual_mse_after": gb.mse(&w),
    }));
    Ok(m)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn retrieval_never_crosses_gripper_states() {
        let a = [40.0, 30.0, 40.0, 30.0, 1.0, 0.3];
        let mut b = a;
        assert_eq!(obs_dist(&a, &b), 0.0);
        b[4] = 0.0;
        assert!(obs_dist(&a, &b).is_infinite());
        // One frame of phase counts as one centimetre.
        let mut c = a;
        c[5] += 1.0 / task::FRAMES as f64;
        assert!((obs_dist(&a, &c) - 1.0).abs() < 1e-9);
    }
}
