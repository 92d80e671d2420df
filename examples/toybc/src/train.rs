//! Training from scratch: a seed draws the features and a stream of minibatches (frames drawn
//! with replacement, their positions jittered), and the model is the ridge fit to that stream.
//! Two retrains on the same episodes therefore differ by their features and by which frames,
//! with which noise, they saw.

use serde_json::json;

use crate::Error;
use crate::model::{self, FEATURES, Gram, LAMBDA, LENGTHSCALES, Model};
use crate::rng::{Draws, stream};
use crate::task::{self, OBS_DIM, OUT};

/// Frames per minibatch.
pub const BATCH: usize = 8;
/// SD of the position jitter (arm and cup coordinates) of each drawn frame.
pub const JITTER: f64 = 0.5;

pub fn train(episodes: &[u64], seed: u64, steps: usize) -> Result<Model, Error> {
    if episodes.is_empty() {
        return Err(Error::Usage("the episode list is empty".into()));
    }
    let mut d = Draws::new(seed, stream::FEATURES, 0);
    let omega = (0..FEATURES)
        .map(|_| (0..OBS_DIM).map(|_| d.normal()).collect())
        .collect();
    let phase = (0..FEATURES)
        .map(|_| d.between(0.0, std::f64::consts::TAU))
        .collect();
    let mut m = Model {
        format: model::FORMAT.into(),
        version: model::VERSION,
        seed,
        episodes: episodes.to_vec(),
        lengthscales: LENGTHSCALES.to_vec(),
        omega,
        phase,
        lambda: LAMBDA,
        weights: Vec::new(),
        resid_sd: Vec::new(),
        history: vec![json!({"op": "train", "steps": steps, "batch": BATCH})],
        final_loss: 0.0,
    };
    let demos: Vec<task::Episode> = episodes.iter().map(|&e| task::episode(e)).collect();
    let mut order = Draws::new(seed, stream::ORDER, 0);
    let mut stream_rows = Vec::with_capacity(steps * BATCH);
    for _ in 0..steps * BATCH {
        let e = &demos[order.below(demos.len() as u64) as usize];
        let t = order.below(e.obs.len() as u64) as usize;
        let mut obs = e.obs[t];
        let (dx, dy) = (JITTER * order.normal(), JITTER * order.normal());
        obs[0] += dx;
        obs[1] += dy;
        // A held cup is where the hand is.
        if obs[4] == 1.0 {
            obs[2] += dx;
            obs[3] += dy;
        }
        stream_rows.push((obs, e.chunk(t)));
    }
    let gram = Gram::new(&m, &stream_rows);
    let w = gram.ridge(m.lambda)?;
    m.set_weights(&w);
    m.resid_sd = resid_sd(&m, &stream_rows);
    m.final_loss = model::mean_l1(&m, &stream_rows);
    Ok(m)
}

/// Per chunk coordinate, the RMS residual over some frames.
pub fn resid_sd(m: &Model, rows: &[([f64; OBS_DIM], [f64; OUT])]) -> Vec<f64> {
    let mut ss = [0.0; OUT];
    for (o, t) in rows {
        let p = m.predict(o);
        for k in 0..OUT {
            ss[k] += (p[k] - t[k]).powi(2);
        }
    }
    ss.iter()
        .map(|s| (s / rows.len().max(1) as f64).sqrt())
        .collect()
}
