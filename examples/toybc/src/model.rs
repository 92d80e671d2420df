//! The policy class: random Fourier features of the observation (plus a constant and the raw
//! observation) and a linear map to an action chunk, fit by ridge regression.
//!
//! A model file is JSON (format `toybc-model`, version 1): the feature draw (`omega`, `phase`,
//! `lengthscales`), the weights (one row per feature, one column per chunk coordinate), the
//! residual SD per coordinate (for sampled banks), the episodes it was trained on, the history
//! of operations applied to it, and `final_loss` (the mean L1 chunk loss on the data the last
//! operation saw). Numbers are written in their shortest round-trip form, so the same inputs
//! give the same bytes.

use faer::linalg::solvers::Solve;
use faer::{Mat, Side};
use serde::{Deserialize, Serialize};

use crate::Error;
use crate::task::{Episode, OBS_DIM, OUT};

pub const FORMAT: &str = "toybc-model";
pub const VERSION: u32 = 1;

/// Random Fourier features per model.
pub const FEATURES: usize = 1200;
/// Per observation coordinate: the kernel's lengthscale.
pub const LENGTHSCALES: [f64; OBS_DIM] = [10.0, 10.0, 10.0, 10.0, 0.5, 0.05];
/// Scale of the raw observation in the feature vector: positions in metres, so that every
/// feature is of order one and no coordinate dominates the step sizes of the operators.
pub const LINEAR_SCALE: [f64; OBS_DIM] = [0.01, 0.01, 0.01, 0.01, 1.0, 1.0];
/// The ridge penalty, per frame of data.
pub const LAMBDA: f64 = 1e-6;

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Model {
    pub format: String,
    pub version: u32,
    pub seed: u64,
    /// The episodes the initial fit saw.
    pub episodes: Vec<u64>,
    pub lengthscales: Vec<f64>,
    /// Frequencies, one row of [`OBS_DIM`] per feature.
    pub omega: Vec<Vec<f64>>,
    pub phase: Vec<f64>,
    pub lambda: f64,
    /// [`Model::width`] rows of [`OUT`] numbers.
    pub weights: Vec<Vec<f64>>,
    pub resid_sd: Vec<f64>,
    pub history: Vec<serde_json::Value>,
    pub final_loss: f64,
}

impl Model {
    /// Width of the feature vector: a constant, the raw observation, the Fourier features.
    pub fn width(&self) -> usize {
        1 + OBS_DIM + self.phase.len()
    }

    pub fn features(&self, obs: &[f64; OBS_DIM], out: &mut [f64]) {
        out[0] = 1.0;
        for k in 0..OBS_DIM {
            out[1 + k] = obs[k] * LINEAR_SCALE[k];
        }
        let scale = (2.0 / self.phase.len() as f64).sqrt();
        for (j, (w, b)) in self.omega.iter().zip(&self.phase).enumerate() {
            let arg: f64 = w
                .iter()
                .zip(obs)
                .zip(&self.lengthscales)
                .map(|((w, o), l)| w * o / l)
                .sum();
            out[1 + OBS_DIM + j] = scale * (arg + b).cos();
        }
    }

    /// The predicted chunk at an observation.
    pub fn predict(&self, obs: &[f64; OBS_DIM]) -> [f64; OUT] {
        let mut phi = vec![0.0; self.width()];
        self.features(obs, &mut phi);
        let mut out = [0.0; OUT];
        for (p, row) in phi.iter().zip(&self.weights) {
            for (o, w) in out.iter_mut().zip(row) {
                *o += p * w;
            }
        }
        out
    }

    pub fn weights_mat(&self) -> Mat<f64> {
        Mat::from_fn(self.width(), OUT, |i, j| self.weights[i][j])
    }

    pub fn set_weights(&mut self, w: &Mat<f64>) {
        self.weights = (0..w.nrows())
            .map(|i| (0..w.ncols()).map(|j| w[(i, j)]).collect())
            .collect();
    }

    pub fn read(path: &str) -> Result<Model, Error> {
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
        let m: Model = serde_json::from_slice(&bytes)
            .map_err(|e| Error::Format(format!("`{path}` is not a toybc model: {e}")))?;
        if m.format != FORMAT || m.version != VERSION {
            return Err(Error::Format(format!(
                "`{path}` is format `{}` version {}, expected `{FORMAT}` version {VERSION}",
                m.format, m.version
            )));
        }
        Ok(m)
    }

    pub fn write(&self, path: &str) -> Result<(), Error> {
        let bytes = serde_json::to_vec(self).map_err(|e| Error::Format(e.to_string()))?;
        crate::write_file(path, &bytes)
    }
}

/// The sufficient statistics of a squared loss over a set of frames: `G = ΦᵀΦ`, `C = ΦᵀA`,
/// `aa = Σ‖a‖²` and the count, so gradient steps cost O(width² · OUT) whatever the data size.
pub struct Gram {
    pub g: Mat<f64>,
    pub c: Mat<f64>,
    pub aa: f64,
    pub n: usize,
}

impl Gram {
    /// Over `(observation, target chunk)` pairs.
    pub fn new(model: &Model, rows: &[([f64; OBS_DIM], [f64; OUT])]) -> Gram {
        let p = model.width();
        let mut phi = Mat::<f64>::zeros(rows.len(), p);
        let mut a = Mat::<f64>::zeros(rows.len(), OUT);
        let mut buf = vec![0.0; p];
        let mut aa = 0.0;
        for (i, (obs, target)) in rows.iter().enumerate() {
            model.features(obs, &mut buf);
            for (j, v) in buf.iter().enumerate() {
                phi[(i, j)] = *v;
            }
            for (j, v) in target.iter().enumerate() {
                a[(i, j)] = *v;
                aa += v * v;
            }
        }
        let g = phi.transpose() * &phi;
        let c = phi.transpose() * &a;
        Gram {
            g,
            c,
            aa,
            n: rows.len(),
        }
    }

    /// Mean squared error per frame (summed over the chunk) at weights `w`.
    pub fn mse(&self, w: &Mat<f64>) -> f64 {
        let gw = &self.g * w;
        let mut quad = 0.0;
        let mut lin = 0.0;
        for j in 0..w.ncols() {
            for i in 0..w.nrows() {
                quad += gw[(i, j)] * w[(i, j)];
                lin += self.c[(i, j)] * w[(i, j)];
            }
        }
        (quad - 2.0 * lin + self.aa) / self.n as f64
    }

    /// The gradient of `mse / 2` at `w`.
    pub fn grad(&self, w: &Mat<f64>) -> Mat<f64> {
        let mut out = &self.g * w - &self.c;
        out *= faer::Scale(1.0 / self.n as f64);
        out
    }

    /// The largest eigenvalue of `G / n` (power iteration from a fixed start): the Lipschitz
    /// constant of [`Gram::grad`], which sets the step sizes.
    pub fn lipschitz(&self) -> f64 {
        let p = self.g.nrows();
        let mut v = Mat::<f64>::from_fn(p, 1, |_, _| 1.0 / (p as f64).sqrt());
        let mut lambda = 0.0;
        for _ in 0..100 {
            let w = &self.g * &v;
            let norm = (0..p).map(|i| w[(i, 0)] * w[(i, 0)]).sum::<f64>().sqrt();
            if norm == 0.0 {
                return 0.0;
            }
            lambda = norm / self.n as f64;
            v = Mat::from_fn(p, 1, |i, _| w[(i, 0)] / norm);
        }
        lambda
    }

    /// The ridge solution `(G/n + λI)⁻¹ C/n` (Cholesky).
    pub fn ridge(&self, lambda: f64) -> Result<Mat<f64>, Error> {
        let n = self.n as f64;
        let p = self.g.nrows();
        let a = Mat::<f64>::from_fn(p, p, |i, j| {
            self.g[(i, j)] / n + if i == j { lambda } else { 0.0 }
        });
        let llt = a.llt(Side::Lower).map_err(|e| {
            Error::Numeric(format!("the ridge system is not positive definite: {e:?}"))
        })?;
        let mut rhs = Mat::<f64>::from_fn(p, OUT, |i, j| self.c[(i, j)] / n);
        llt.solve_in_place(rhs.as_mut());
        Ok(rhs)
    }
}

/// Every frame of some episodes, as `(observation, target chunk)`.
pub fn frames(episodes: &[Episode]) -> Vec<([f64; OBS_DIM], [f64; OUT])> {
    episodes
        .iter()
        .flat_map(|e| (0..e.obs.len()).map(move |t| (e.obs[t], e.chunk(t))))
        .collect()
}

/// Mean L1 loss of a chunk prediction: the mean absolute error over steps and coordinates.
pub fn l1(pred: &[f64; OUT], target: &[f64; OUT]) -> f64 {
    pred.iter()
        .zip(target)
        .map(|(p, t)| (p - t).abs())
        .sum::<f64>()
        / OUT as f64
}

/// Mean L1 loss over frames.
pub fn mean_l1(model: &Model, rows: &[([f64; OBS_DIM], [f64; OUT])]) -> f64 {
    rows.iter()
        .map(|(o, t)| l1(&model.predict(o), t))
        .sum::<f64>()
        / rows.len().max(1) as f64
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Draws;

    /// A model with three Fourier features and fixed frequencies, for small exact checks.
    fn tiny() -> Model {
        let mut d = Draws::new(9, 1, 0);
        Model {
            format: FORMAT.into(),
            version: VERSION,
            seed: 9,
            episodes: vec![],
            lengthscales: LENGTHSCALES.to_vec(),
            omega: (0..3)
                .map(|_| (0..OBS_DIM).map(|_| d.normal()).collect())
                .collect(),
            phase: vec![0.1, 1.3, 2.9],
            lambda: 1e-3,
            weights: vec![vec![0.0; OUT]; 1 + OBS_DIM + 3],
            resid_sd: vec![0.0; OUT],
            history: vec![],
            final_loss: 0.0,
        }
    }

    fn rows(n: usize) -> Vec<([f64; OBS_DIM], [f64; OUT])> {
        let mut d = Draws::new(3, 1, 0);
        (0..n)
            .map(|_| {
                let mut o = [0.0; OBS_DIM];
                o.iter_mut().for_each(|x| *x = d.between(0.0, 100.0));
                let mut t = [0.0; OUT];
                t.iter_mut().for_each(|x| *x = d.normal());
                (o, t)
            })
            .collect()
    }

    /// The ridge solution is where the penalized gradient vanishes: G W / n − C / n + λ W = 0.
    #[test]
    fn ridge_zeroes_the_penalized_gradient() {
        let m = tiny();
        let g = Gram::new(&m, &rows(50));
        let w = g.ridge(m.lambda).unwrap();
        let mut grad = g.grad(&w);
        grad += faer::Scale(m.lambda) * &w;
        let worst = (0..grad.nrows())
            .flat_map(|i| (0..grad.ncols()).map(move |j| (i, j)))
            .map(|(i, j)| grad[(i, j)].abs())
            .fold(0.0, f64::max);
        assert!(worst < 1e-10, "largest gradient entry {worst}");
    }

    /// The squared loss from the sufficient statistics equals the one computed frame by frame.
    #[test]
    fn gram_mse_matches_the_direct_sum() {
        let mut m = tiny();
        let data = rows(20);
        let g = Gram::new(&m, &data);
        let w = Mat::<f64>::from_fn(m.width(), OUT, |i, j| ((i * 7 + j) % 5) as f64 * 0.1);
        m.set_weights(&w);
        let direct = data
            .iter()
            .map(|(o, t)| {
                let p = m.predict(o);
                p.iter().zip(t).map(|(a, b)| (a - b).powi(2)).sum::<f64>()
            })
            .sum::<f64>()
            / data.len() as f64;
        assert!(
            (g.mse(&w) - direct).abs() < 1e-9 * direct,
            "{} vs {direct}",
            g.mse(&w)
        );
    }

    #[test]
    fn model_files_round_trip_to_the_same_bytes() {
        let m = tiny();
        let bytes = serde_json::to_vec(&m).unwrap();
        let back: Model = serde_json::from_slice(&bytes).unwrap();
        assert_eq!(serde_json::to_vec(&back).unwrap(), bytes);
    }
}
