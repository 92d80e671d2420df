//! Seeded randomness: ChaCha20 keyed by (seed, stream), so every episode, trial and bank
//! observation draws from its own stream and nothing depends on the order of computation.

use rand_chacha::ChaCha20Rng;
use rand_core::{Rng, SeedableRng};

/// Streams of one seed, named so that two uses of the same seed never share draws.
pub mod stream {
    pub const DEMO: u64 = 1;
    pub const FEATURES: u64 = 2;
    pub const ORDER: u64 = 3;
    pub const TRIAL: u64 = 4;
    pub const BANK: u64 = 5;
    pub const BLIND: u64 = 6;
}

pub struct Draws {
    inner: ChaCha20Rng,
    spare: Option<f64>,
}

impl Draws {
    /// The generator of `(seed, stream, index)`: the key holds the seed and the stream, the
    /// ChaCha stream number the index (an episode, a trial, an observation).
    pub fn new(seed: u64, stream: u64, index: u64) -> Draws {
        let mut key = [0u8; 32];
        key[..8].copy_from_slice(&seed.to_le_bytes());
        key[8..16].copy_from_slice(&stream.to_le_bytes());
        let mut inner = ChaCha20Rng::from_seed(key);
        inner.set_stream(index);
        Draws { inner, spare: None }
    }

    pub fn next_u64(&mut self) -> u64 {
        self.inner.next_u64()
    }

    /// Uniform on [0, 1), 53 bits.
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform on [lo, hi).
    pub fn between(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }

    /// Standard normal (Box–Muller, both values used).
    pub fn normal(&mut self) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        let u1 = 1.0 - self.uniform(); // in (0, 1], so the log is finite
        let u2 = self.uniform();
        let r = (-2.0 * u1.ln()).sqrt();
        let t = std::f64::consts::TAU * u2;
        self.spare = Some(r * t.sin());
        r * t.cos()
    }

    /// An index in [0, n) by Lemire's multiply-and-reject method (unbiased).
    pub fn below(&mut self, n: u64) -> u64 {
        let mut m = u128::from(self.next_u64()) * u128::from(n);
        if (m as u64) < n {
            let threshold = n.wrapping_neg() % n;
            while (m as u64) < threshold {
                m = u128::from(self.next_u64()) * u128::from(n);
            }
        }
        (m >> 64) as u64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_are_independent_and_reproducible() {
        let a: Vec<u64> = (0..3).map(|_| Draws::new(7, 1, 0).next_u64()).collect();
        assert!(a.iter().all(|&x| x == a[0]));
        assert_ne!(
            Draws::new(7, 1, 0).next_u64(),
            Draws::new(7, 1, 1).next_u64()
        );
        assert_ne!(
            Draws::new(7, 1, 0).next_u64(),
            Draws::new(7, 2, 0).next_u64()
        );
    }

    #[test]
    fn below_stays_in_range() {
        let mut d = Draws::new(1, 1, 1);
        assert!((0..1000).all(|_| d.below(7) < 7));
    }
}
