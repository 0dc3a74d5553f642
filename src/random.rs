//! The crate's random generator: one reproducible stream on every platform and for any
//! thread count (only IEEE-exact operations), used for generated packings, sample images,
//! benchmarks and test data.

use std::f64::consts::{LN_2, SQRT_2};

use rand_core::{Rng as _, SeedableRng};
use rand_xoshiro::Xoshiro256StarStar;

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

/// xoshiro256** seeded by SplitMix64 (from `rand_xoshiro`), with uniform and normal deviates
/// of its own so that every step is IEEE-exact.
pub struct Rng(Xoshiro256StarStar);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Self(Xoshiro256StarStar::seed_from_u64(seed))
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0.next_u64()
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
        // Golden values: a seed must give the same numbers on every platform and version
        // (they are those of the reference xoshiro256** seeded by SplitMix64).
        let mut b = Rng::new(7);
        assert_eq!(b.next_u64(), 0xb358faf74ef9765a);
        assert_eq!(b.next_u64(), 0x475c3d964f482cd2);
        assert_eq!(b.uniform().to_bits(), 0x3feade3a6932a58f);
        assert_eq!(b.uniform().to_bits(), 0x3fef65270e63d00e);
        assert_eq!(b.normal().to_bits(), 0xbfd3739755916c21);
        assert_eq!(b.normal().to_bits(), 0x3fd381c0324118c3);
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
