//! The crate's random generator: one reproducible stream on every platform and for any
//! thread count (only IEEE-exact operations), used for generated packings, sample images,
//! benchmarks and test data.

use std::f64::consts::{LN_2, SQRT_2};

/// Natural logarithm of a positive normal number with only IEEE-exact operations (the
/// platform `ln` may differ in the last bit between systems): `x = m 2^e`, m in
/// [sqrt(1/2), sqrt(2)), `ln m = 2 atanh((m - 1)/(m + 1))` by its series.
fn portable_ln(x: f64) -> f64 {
    let bits = x.to_bits();
    let mut e = ((bits >> 52) & 0x7ff) as i64 - 1023;
    let mut m = f64::from_bits((bits & 0x000f_ffff_ffff_ffff) | 0x3ff0_0000_0000_0000);
    if m > SQRT_2 {
        m *= 0.5;
        e += 1;
    }
    let t = (m - 1.0) / (m + 1.0);
    let t2 = t * t;
    // |t| <= 0.1716: 14 terms of 1 + t2/3 + t2^2/5 + ... are far below one ulp.
    let mut sum = 0.0;
    for k in (0..14).rev() {
        sum = sum * t2 + 1.0 / (2 * k + 1) as f64;
    }
    2.0 * t * sum + e as f64 * LN_2
}

/// xoshiro256** seeded by splitmix64: a small, fast generator with the same stream on every
/// platform.
pub struct Rng {
    s: [u64; 4],
}

impl Rng {
    pub fn new(seed: u64) -> Self {
        let mut x = seed;
        let mut splitmix = || {
            x = x.wrapping_add(0x9e37_79b9_7f4a_7c15);
            let mut z = x;
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            z ^ (z >> 31)
        };
        Self {
            s: [splitmix(), splitmix(), splitmix(), splitmix()],
        }
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.s;
        let result = s[1].wrapping_mul(5).rotate_left(7).wrapping_mul(9);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Standard normal (Marsaglia's polar form of Box–Muller).
    pub fn normal(&mut self) -> f64 {
        loop {
            let u = 2.0 * self.uniform() - 1.0;
            let v = 2.0 * self.uniform() - 1.0;
            let s = u * u + v * v;
            if s > 0.0 && s < 1.0 {
                return u * (-2.0 * portable_ln(s) / s).sqrt();
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_rand_xoshiro_generator_gives_the_same_stream() {
        use rand_core::{Rng as _, SeedableRng};
        for seed in [0, 1, 2, 7, 12345, u64::MAX] {
            let mut ours = Rng::new(seed);
            let mut theirs = rand_xoshiro::Xoshiro256StarStar::seed_from_u64(seed);
            for _ in 0..10_000 {
                assert_eq!(ours.next_u64(), theirs.next_u64(), "seed {seed}");
            }
        }
    }

    #[test]
    fn portable_ln_matches_ln_and_the_stream_is_pinned() {
        for &x in &[
            1e-300, 1e-10, 0.001, 0.3, 0.5, 0.7, 0.99999, 1.0, 1.5, 2.0, 123.456, 1e200,
        ] {
            let (a, b) = (portable_ln(x), x.ln());
            assert!(
                (a - b).abs() <= 4.0 * f64::EPSILON * b.abs().max(1.0),
                "ln({x}): {a} vs {b}"
            );
        }
        // Golden values: the stream must stay the same on every platform and version.
        let mut a = Rng::new(1);
        assert_eq!(a.next_u64(), 0xb3f2af6d0fc710c5);
        assert_eq!(a.next_u64(), 0x853b559647364cea);
        let (mut sum, mut sum2) = (0.0, 0.0);
        let n = 100_000;
        for _ in 0..n {
            let z = a.normal();
            sum += z;
            sum2 += z * z;
        }
        let mean = sum / n as f64;
        assert!(mean.abs() < 0.02 && (sum2 / n as f64 - 1.0).abs() < 0.02);
    }
}
