//! Deterministic randomness: a SplitMix64 generator and a stateless hash, shared by the simulator and the
//! oracle detector.
//!
//! The simulator owns its generator so that a seed gives byte-identical runs on every platform and every
//! future version of its dependencies, and so that frames rendered in parallel draw the same numbers as
//! frames rendered in order (each frame and each pixel derive their numbers from the seed, never from a
//! shared stream).

/// SplitMix64 (Steele, Lea & Flood 2014): tiny, fast, and passes BigCrush.
#[derive(Debug, Clone)]
pub struct Rng {
    state: u64,
}

/// The SplitMix64 increment (the golden ratio in 64-bit fixed point).
const GOLDEN_GAMMA: u64 = 0x9E37_79B9_7F4A_7C15;

/// SplitMix64's output mix: a bijection on u64 with good avalanche.
#[must_use]
pub fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A well-mixed key from a seed and up to two indices (e.g. frame and pixel).
#[must_use]
pub fn hash3(seed: u64, a: u64, b: u64) -> u64 {
    mix64(seed ^ mix64(a.wrapping_add(GOLDEN_GAMMA) ^ mix64(b.wrapping_mul(GOLDEN_GAMMA))))
}

/// Four uniform numbers in `[0, 1)` from one hash, summed and centred: an Irwin–Hall approximation of a
/// standard normal, bounded by ±√12 ≈ 3.46 (so noise models built on it have a hard bound).
#[must_use]
pub fn bounded_normal(h: u64) -> f32 {
    /// Scale of the Irwin–Hall(4) sum to unit variance: its variance is 4/12.
    const UNIT_VARIANCE: f32 = 1.732_050_8; // sqrt(3)
    let sum: u32 = (0..4).map(|i| ((h >> (16 * i)) & 0xFFFF) as u32).sum();
    let s = sum as f32 / 65_536.0;
    (s - 2.0) * UNIT_VARIANCE
}

/// The bound of [`bounded_normal`]: `sqrt(12)`.
pub const BOUNDED_NORMAL_MAX: f32 = 3.464_101_6;

impl Rng {
    /// A generator for a seed and a stream (different streams of one seed are independent).
    #[must_use]
    pub fn new(seed: u64, stream: u64) -> Self {
        Self {
            state: hash3(seed, stream, 0),
        }
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(GOLDEN_GAMMA);
        mix64(self.state)
    }

    /// Uniform in `[0, 1)`.
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in `[lo, hi)`.
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }

    /// A standard normal number (Box–Muller).
    pub fn normal(&mut self) -> f64 {
        let u1 = 1.0 - self.unit(); // (0, 1]
        let u2 = self.unit();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    /// `true` with probability `p`.
    pub fn chance(&mut self, p: f64) -> bool {
        self.unit() < p
    }

    /// Uniform integer in `lo..=hi`.
    pub fn int(&mut self, lo: u32, hi: u32) -> u32 {
        let span = u64::from(hi - lo) + 1;
        lo + (self.next_u64() % span) as u32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_are_reproducible_and_distinct() {
        let a: Vec<u64> = (0..4)
            .map({
                let mut r = Rng::new(7, 1);
                move |_| r.next_u64()
            })
            .collect();
        let b: Vec<u64> = (0..4)
            .map({
                let mut r = Rng::new(7, 1);
                move |_| r.next_u64()
            })
            .collect();
        let c: Vec<u64> = (0..4)
            .map({
                let mut r = Rng::new(7, 2);
                move |_| r.next_u64()
            })
            .collect();
        assert_eq!(a, b);
        assert_ne!(a, c);
    }

    #[test]
    fn moments_are_right() {
        let mut r = Rng::new(1, 0);
        let n = 100_000;
        let (mut s, mut s2, mut b, mut b2) = (0.0, 0.0, 0.0_f64, 0.0_f64);
        for i in 0..n {
            let x = r.normal();
            s += x;
            s2 += x * x;
            let y = f64::from(bounded_normal(hash3(3, i, 0)));
            assert!(y.abs() <= f64::from(BOUNDED_NORMAL_MAX));
            b += y;
            b2 += y * y;
        }
        let n = f64::from(n as u32);
        assert!((s / n).abs() < 0.02 && (s2 / n - 1.0).abs() < 0.02);
        assert!((b / n).abs() < 0.02 && (b2 / n - 1.0).abs() < 0.02);
        let u = (0..10_000).map(|_| r.uniform(2.0, 3.0)).fold(0.0, |a, x| {
            assert!((2.0..3.0).contains(&x));
            a + x
        });
        assert!((u / 10_000.0 - 2.5).abs() < 0.02);
    }
}
