//! A uniform bucket grid of grain centres with incremental insertion and a widening search.

use crate::math::{Domain, Vector};

/// Uniform grid of buckets over the box holding grain indices by centre. Centres outside the
/// box on non-periodic axes go to the nearest edge bucket, which keeps the neighbour property:
/// two points closer than the bucket edge are in the same or adjacent buckets.
#[derive(Clone, Debug)]
pub(super) struct BucketGrid<const D: usize> {
    min: Vector<D>,
    edge: [f64; D],
    counts: [usize; D],
    periodic: [bool; D],
    buckets: Vec<Vec<usize>>,
}

impl<const D: usize> BucketGrid<D> {
    /// Buckets with edges at least `min_edge` (m), and at most about `8 * expected + 8`
    /// buckets in all (coarser when needed) so that memory follows the number of grains.
    pub(super) fn new(domain: &Domain<D>, min_edge: f64, expected: usize) -> Self {
        let lengths = domain.lengths();
        let longest = lengths.iter().cloned().fold(0.0, f64::max);
        let mut h = if min_edge.is_finite() && min_edge > 0.0 {
            min_edge
        } else {
            longest
        };
        let cap = expected.saturating_mul(8).saturating_add(8);
        let counts = loop {
            let counts: [usize; D] = std::array::from_fn(|a| {
                let n = (lengths[a] / h).floor();
                if n >= 1.0 {
                    n.min(1e6) as usize
                } else {
                    1
                }
            });
            let total = counts.iter().fold(1usize, |t, &n| t.saturating_mul(n));
            if total <= cap || counts.iter().all(|&n| n == 1) {
                break counts;
            }
            h *= 1.25;
        };
        let total: usize = counts.iter().product();
        Self {
            min: domain.min,
            edge: std::array::from_fn(|a| lengths[a] / counts[a] as f64),
            counts,
            periodic: domain.periodic,
            buckets: vec![Vec::new(); total],
        }
    }

    pub(super) fn bucket_of(&self, x: &Vector<D>) -> [usize; D] {
        std::array::from_fn(|a| {
            let n = self.counts[a] as i64;
            let t = ((x[a] - self.min[a]) / self.edge[a]).floor();
            // Saturating float -> int conversion; NaN gives 0.
            let i = t.clamp(-4e18, 4e18) as i64;
            if self.periodic[a] {
                i.rem_euclid(n) as usize
            } else {
                i.clamp(0, n - 1) as usize
            }
        })
    }

    fn flat(&self, b: &[usize; D]) -> usize {
        let mut f = 0;
        for a in (0..D).rev() {
            f = f * self.counts[a] + b[a];
        }
        f
    }

    pub(super) fn insert(&mut self, i: usize, x: &Vector<D>) {
        let f = self.flat(&self.bucket_of(x));
        self.buckets[f].push(i);
    }

    /// Call `f` on every grain in the buckets within `reach` buckets of `home` along each
    /// axis (each bucket once), until `f` returns false. Returns `None` if that covered every
    /// bucket, else the smallest distance (m) from a point in `home` to an unvisited bucket.
    pub(super) fn visit(
        &self,
        home: &[usize; D],
        reach: usize,
        mut f: impl FnMut(usize) -> bool,
    ) -> Option<f64> {
        // Per axis: first bucket (may be negative on periodic axes) and number of buckets.
        let mut start = [0i64; D];
        let mut len = [0usize; D];
        let mut bound = f64::INFINITY;
        for a in 0..D {
            let n = self.counts[a];
            let b = home[a] as i64;
            let k = reach as i64;
            if self.periodic[a] {
                if 2 * reach + 1 >= n {
                    (start[a], len[a]) = (0, n);
                } else {
                    (start[a], len[a]) = (b - k, 2 * reach + 1);
                    bound = bound.min(reach as f64 * self.edge[a]);
                }
            } else {
                let lo = (b - k).max(0);
                let hi = (b + k).min(n as i64 - 1);
                (start[a], len[a]) = (lo, (hi - lo + 1) as usize);
                if lo > 0 || hi < n as i64 - 1 {
                    bound = bound.min(reach as f64 * self.edge[a]);
                }
            }
        }
        let mut off = [0usize; D];
        'buckets: loop {
            let b: [usize; D] = std::array::from_fn(|a| {
                (start[a] + off[a] as i64).rem_euclid(self.counts[a] as i64) as usize
            });
            for &i in &self.buckets[self.flat(&b)] {
                if !f(i) {
                    return bound.is_finite().then_some(bound);
                }
            }
            for a in 0..D {
                off[a] += 1;
                if off[a] < len[a] {
                    continue 'buckets;
                }
                off[a] = 0;
            }
            break;
        }
        bound.is_finite().then_some(bound)
    }
}
