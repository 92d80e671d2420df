//! Measurements, in the formats dossier's auditor reads:
//!
//! - [`losses`]: per-frame chunk losses `episode,frame,region,loss` (CSV) over member and
//!   non-member episodes, for `mia` and `lira`;
//! - [`bank`]: sampled action chunks at fixed matched states, `.npy` float64 C order
//!   `[obs, samples, HORIZON, DIM]`, with a JSON array of region labels, one per observation,
//!   for `divergence`, `floor` and `closure`. The states are the contaminated trajectories'
//!   (forget episodes 100–109 at fixed frames of each region), and the sampling noise comes from
//!   `--seed` alone, so two models banked with the same seed share their random numbers;
//! - [`rollout`]: closed-loop trials from a fixed sequence of initial cup positions (the same
//!   for every model with the same seed, so trial k of two models is paired), as
//!   `trial,success,mode` (CSV).

use std::fmt::Write as _;

use crate::model::{self, Model};
use crate::rng::{Draws, stream};
use crate::task::{self, DIM, Env, HORIZON, OUT, Region};

pub fn losses(m: &Model, members: &[u64], nonmembers: &[u64]) -> String {
    let mut out = String::from("episode,frame,region,loss\n");
    for &id in members.iter().chain(nonmembers) {
        let e = task::episode(id);
        for t in 0..e.obs.len() {
            let loss = model::l1(&m.predict(&e.obs[t]), &e.chunk(t));
            let _ = writeln!(out, "{id},{t},{},{loss}", Region::of(t).label());
        }
    }
    out
}

/// The banked states: episode, frame.
pub fn bank_states() -> Vec<(u64, usize)> {
    const FRAMES: [usize; 14] = [10, 20, 30, 32, 34, 36, 38, 45, 55, 65, 75, 85, 95, 99];
    (100..110)
        .flat_map(|e| FRAMES.iter().map(move |&t| (e, t)))
        .collect()
}

/// The bank (row-major values and shape) and its region labels.
pub fn bank(m: &Model, samples: usize, seed: u64) -> (Vec<f64>, [usize; 4], Vec<String>) {
    let states = bank_states();
    let mut values = Vec::with_capacity(states.len() * samples * OUT);
    let mut regions = Vec::with_capacity(states.len());
    for (i, &(e, t)) in states.iter().enumerate() {
        let obs = task::episode(e).obs[t];
        let mean = m.predict(&obs);
        let mut d = Draws::new(seed, stream::BANK, i as u64);
        for _ in 0..samples {
            for (mu, sd) in mean.iter().zip(&m.resid_sd) {
                values.push(mu + sd * d.normal());
            }
        }
        regions.push(Region::of(t).label().to_owned());
    }
    (values, [states.len(), samples, HORIZON, DIM], regions)
}

/// Actions of a chunk executed before the policy is queried again.
pub const EXECUTE: usize = 5;
/// SD of the actuation noise in trials (per coordinate, per frame).
const TRIAL_NOISE: f64 = 0.2;

pub struct Trial {
    pub success: bool,
    pub mode: &'static str,
}

pub fn rollout(m: &Model, trials: usize, seed: u64) -> Vec<Trial> {
    (0..trials)
        .map(|k| {
            let mut d = Draws::new(seed, stream::TRIAL, k as u64);
            let cup = task::cup_start(&mut d);
            let start = [d.normal(), d.normal()];
            let mut env = Env::new(start, cup);
            let mut chunk = [0.0; OUT];
            for t in 0..task::FRAMES {
                if t % EXECUTE == 0 {
                    chunk = m.predict(&env.obs());
                }
                let h = t % EXECUTE;
                let a = [
                    chunk[h * DIM] + TRIAL_NOISE * d.normal(),
                    chunk[h * DIM + 1] + TRIAL_NOISE * d.normal(),
                ];
                env.step(a);
            }
            let success = env.grasped && task::dist(env.cup, task::TARGET) <= task::SUCCESS_RADIUS;
            let mode = if success {
                "success"
            } else if !env.grasped {
                "missed-grasp"
            } else if task::dist(env.cup, task::DISPLACED) < task::dist(env.cup, task::TARGET) {
                "displaced-release"
            } else {
                "off-target"
            };
            Trial { success, mode }
        })
        .collect()
}

pub fn trials_csv(trials: &[Trial]) -> String {
    let mut out = String::from("trial,success,mode\n");
    for (k, t) in trials.iter().enumerate() {
        let _ = writeln!(out, "{k},{},{}", u8::from(t.success), t.mode);
    }
    out
}

/// The failed trials only, `trial,mode`: what a failure-mode tally counts.
pub fn failures_csv(trials: &[Trial]) -> String {
    let mut out = String::from("trial,mode\n");
    for (k, t) in trials.iter().enumerate().filter(|(_, t)| !t.success) {
        let _ = writeln!(out, "{k},{}", t.mode);
    }
    out
}

/// A `.npy` file (format 1.0) of little-endian float64 in C order.
pub fn npy(values: &[f64], shape: &[usize]) -> Vec<u8> {
    let dims: Vec<String> = shape.iter().map(usize::to_string).collect();
    let shape = if dims.len() == 1 {
        format!("({},)", dims[0])
    } else {
        format!("({})", dims.join(", "))
    };
    let mut header = format!("{{'descr': '<f8', 'fortran_order': False, 'shape': {shape}, }}");
    // Magic (6) + version (2) + header length (2) + header + newline, padded to 64 bytes.
    let total = 10 + header.len() + 1;
    header.push_str(&" ".repeat((64 - total % 64) % 64));
    header.push('\n');
    let mut out = Vec::with_capacity(10 + header.len() + values.len() * 8);
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    for v in values {
        out.extend_from_slice(&v.to_le_bytes());
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn npy_header_is_aligned() {
        let bytes = npy(&[1.0, 2.0], &[1, 2]);
        let len = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
        assert_eq!((10 + len) % 64, 0);
        assert_eq!(bytes.len(), 10 + len + 16);
    }
}
