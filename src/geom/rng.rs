//! A tiny deterministic RNG (SplitMix64): seeds come from the work item (vertex, light), never
//! from the thread, so results do not depend on the thread count.

#[derive(Debug, Clone)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    pub fn new(seed: u64) -> Self {
        SplitMix64(seed)
    }

    /// A seed from several integers (e.g. instance, vertex, light).
    pub fn seed_from(parts: &[u64]) -> u64 {
        let mut h = 0x9E37_79B9_7F4A_7C15_u64;
        for &p in parts {
            h = SplitMix64(h ^ p.wrapping_mul(0xD6E8_FEB8_6659_FD93)).next_u64();
        }
        h
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uniform_range_and_repeatable() {
        let mut a = SplitMix64::new(SplitMix64::seed_from(&[1, 2, 3]));
        let mut b = SplitMix64::new(SplitMix64::seed_from(&[1, 2, 3]));
        let mut sum = 0.0;
        for _ in 0..10_000 {
            let x = a.next_f64();
            assert_eq!(x, b.next_f64());
            assert!((0.0..1.0).contains(&x));
            sum += x;
        }
        assert!((sum / 10_000.0 - 0.5).abs() < 0.02);
        assert_ne!(
            SplitMix64::seed_from(&[1, 2]),
            SplitMix64::seed_from(&[2, 1])
        );
    }
}
