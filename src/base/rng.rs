//! The project's portable random numbers.
//!
//! ChaCha20 keyed by the seed, with index sampling written here (Lemire's nearly divisionless
//! method) so that no dependency upgrade can change a sample: the ChaCha20 stream is fixed by
//! its specification, and everything built on it lives in this file, pinned by golden tests.
//!
//! The 32-byte key is the seed as 8 little-endian bytes followed by zeros, and the stream number
//! selects independent sub-streams (e.g. one per frame draw), so `(seed, stream)` names a
//! sequence on every platform.

use rand_chacha::ChaCha20Rng;
use rand_core::{Rng, SeedableRng};

/// A seeded, portable generator.
pub struct PortableRng {
    inner: ChaCha20Rng,
}

impl PortableRng {
    pub fn new(seed: u64) -> Self {
        Self::with_stream(seed, 0)
    }

    #[allow(clippy::disallowed_methods, reason = "the one seeded generator")]
    pub fn with_stream(seed: u64, stream: u64) -> Self {
        let mut key = [0u8; 32];
        key[..8].copy_from_slice(&seed.to_le_bytes());
        let mut inner = ChaCha20Rng::from_seed(key);
        inner.set_stream(stream);
        PortableRng { inner }
    }

    pub fn next_u64(&mut self) -> u64 {
        self.inner.next_u64()
    }

    /// A uniform integer in `0..n` (`n > 0`), unbiased (Lemire 2019, "Fast random integer
    /// generation in an interval").
    pub fn below(&mut self, n: u64) -> u64 {
        assert!(n > 0, "below(0) has no value");
        let mut m = u128::from(self.next_u64()) * u128::from(n);
        let mut low = m as u64;
        if low < n {
            let threshold = n.wrapping_neg() % n;
            while low < threshold {
                m = u128::from(self.next_u64()) * u128::from(n);
                low = m as u64;
            }
        }
        (m >> 64) as u64
    }

    /// `k` distinct positions of `0..n`, in draw order (a partial Fisher–Yates shuffle).
    pub fn sample_indices(&mut self, n: usize, k: usize) -> Vec<usize> {
        assert!(k <= n, "cannot draw {k} of {n} without replacement");
        let mut pool: Vec<usize> = (0..n).collect();
        for i in 0..k {
            let j = i + self.below((n - i) as u64) as usize;
            pool.swap(i, j);
        }
        pool.truncate(k);
        pool
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Golden values: these pin the generator. If this test fails, every seeded result a
    /// project ever published would change; fix the code, never the numbers. The values were
    /// computed by `tests/reference/rng_reference.py`, an independent pure-Python ChaCha20
    /// (RFC 8439 block function) with Lemire's method and a partial Fisher–Yates shuffle.
    #[test]
    fn golden_stream() {
        let mut rng = PortableRng::new(7);
        let got: Vec<u64> = (0..3).map(|_| rng.next_u64()).collect();
        assert_eq!(got, GOLDEN_SEED7);
        let mut rng = PortableRng::new(7);
        let got: Vec<u64> = (0..8).map(|_| rng.below(10)).collect();
        assert_eq!(got, GOLDEN_BELOW10);
        let mut rng = PortableRng::new(42);
        assert_eq!(rng.sample_indices(130, 5), GOLDEN_SAMPLE);
    }

    const GOLDEN_SEED7: [u64; 3] = [4942773595716951793, 994123499200026340, 3181199479192097247];
    const GOLDEN_BELOW10: [u64; 8] = [2, 0, 1, 1, 9, 4, 2, 9];
    const GOLDEN_SAMPLE: [usize; 5] = [54, 92, 91, 22, 110];

    /// The all-zero key's first output against the published keystream (RFC 8439
    /// appendix A.1, test vector #1: the keystream starts 76 b8 e0 ad a0 f1 3d 90).
    #[test]
    fn zero_key_matches_rfc_keystream() {
        let mut rng = PortableRng::new(0);
        let first = rng.next_u64().to_le_bytes();
        assert_eq!(first, [0x76, 0xb8, 0xe0, 0xad, 0xa0, 0xf1, 0x3d, 0x90]);
    }

    #[test]
    fn below_is_roughly_uniform() {
        let mut rng = PortableRng::new(1);
        let mut counts = [0u32; 6];
        for _ in 0..60_000 {
            counts[rng.below(6) as usize] += 1;
        }
        for c in counts {
            assert!((9_500..10_500).contains(&c), "{counts:?}");
        }
    }

    #[test]
    fn streams_differ() {
        let a = PortableRng::with_stream(5, 0).next_u64();
        let b = PortableRng::with_stream(5, 1).next_u64();
        assert_ne!(a, b);
        // From tests/reference/rng_reference.py.
        assert_eq!(b, 7458202868947570983);
    }
}
