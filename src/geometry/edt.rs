//! Exact Euclidean distance transform of voxel masks, linear in the number of voxels.
//!
//! The squared distance is separable: a 1D transform along x, then along y on the result,
//! then along z gives the exact squared Euclidean distance (Felzenszwalb & Huttenlocher,
//! "Distance transforms of sampled functions", 2012). Each 1D pass builds the lower envelope
//! of the parabolas `(q - p)^2 + f(p)` in O(n), so the whole transform is O(N) per axis.
//! Lines are independent and processed in parallel; every value is computed by exactly one
//! task with the same arithmetic, so results do not depend on the number of threads.
//!
//! Periodic axes are handled exactly: a periodic line of length `n` is extended by
//! `ceil(n / 2)` wrapped samples on each side, which contains the nearest periodic image of
//! every sample, transformed, and cropped back.
//!
//! All arithmetic is on integers stored in `f64` (exact up to 2^53), so the squared distances
//! are exact integers.
//!
//! Layout: `dims = [nx, ny]` or `[nx, ny, nz]`, x fastest (flat index `i + nx * (j + ny * k)`).

use rayon::prelude::*;

/// Squared Euclidean distance (in voxel units^2) from each voxel centre to the nearest voxel
/// centre where `feature` is true; `f64::INFINITY` if there is none.
///
/// `dims = [nx, ny]` or `[nx, ny, nz]` (any number of axes works), x fastest. Separable
/// (Felzenszwalb–Huttenlocher lower envelope of parabolas per axis), O(N) total, parallel over
/// lines. No axis is periodic; see [`squared_distance_periodic`].
///
/// # Panics
/// If `feature.len()` is not the product of `dims` (a programming error, not a data error).
pub fn squared_distance(feature: &[bool], dims: &[usize]) -> Vec<f64> {
    squared_distance_periodic(feature, dims, &vec![false; dims.len()])
}

/// Like [`squared_distance`], with `periodic[a]` making axis `a` periodic: distances are
/// measured to the nearest periodic image of each feature voxel (exact, no margin needed).
///
/// # Panics
/// If `feature.len()` is not the product of `dims`, or `periodic.len() != dims.len()`.
pub fn squared_distance_periodic(feature: &[bool], dims: &[usize], periodic: &[bool]) -> Vec<f64> {
    let total: usize = dims.iter().product();
    assert_eq!(
        feature.len(),
        total,
        "distance transform: mask has {} voxels but dims {:?} need {}",
        feature.len(),
        dims,
        total
    );
    assert_eq!(
        periodic.len(),
        dims.len(),
        "distance transform: {} periodic flags for {} axes",
        periodic.len(),
        dims.len()
    );
    let mut d: Vec<f64> = feature
        .par_iter()
        .map(|&f| if f { 0.0 } else { f64::INFINITY })
        .collect();
    if total == 0 {
        return d;
    }
    for (axis, &wrap) in periodic.iter().enumerate() {
        transform_axis(&mut d, dims, axis, wrap);
    }
    d
}

/// Signed distance (voxel units) to the solid/pore interface, negative in solid.
///
/// For a pore voxel: `sqrt(d2 to nearest solid) - 0.5`; for a solid voxel:
/// `-(sqrt(d2 to nearest pore) - 0.5)`, so the zero level lies half a voxel from the centres of
/// the boundary voxels. `periodic[a]` makes axis `a` periodic; the wrap is handled exactly (no
/// padding). Values are clamped to `[-margin, +margin]` (voxels): exact wherever the interface
/// is within `margin`, and finite even where one phase is absent (pass `usize::MAX` to keep
/// the full range; then a mask without one of the phases gives +-infinity).
///
/// # Panics
/// If `solid.len()` is not the product of `dims`, or `periodic.len() != dims.len()`.
pub fn signed_distance(
    solid: &[bool],
    dims: &[usize],
    periodic: &[bool],
    margin: usize,
) -> Vec<f64> {
    let to_solid = squared_distance_periodic(solid, dims, periodic);
    let pore: Vec<bool> = solid.par_iter().map(|&s| !s).collect();
    let to_pore = squared_distance_periodic(&pore, dims, periodic);
    let m = margin as f64;
    solid
        .par_iter()
        .zip(to_solid.par_iter().zip(to_pore.par_iter()))
        .map(|(&s, (&ds, &dp))| {
            let v = if s {
                -(dp.sqrt() - 0.5)
            } else {
                ds.sqrt() - 0.5
            };
            v.clamp(-m, m)
        })
        .collect()
}

/// Work buffers of the 1D transform of one line (reused across lines of one task).
struct LineScratch {
    /// Input samples (padded with wrapped samples on periodic axes).
    f: Vec<f64>,
    /// Output samples (same length as `f`).
    out: Vec<f64>,
    /// Positions of the parabolas in the lower envelope.
    v: Vec<usize>,
    /// Boundaries between envelope parabolas (one more than `v`).
    z: Vec<f64>,
    /// Number of wrapped samples added on each side.
    pad: usize,
}

impl LineScratch {
    fn new(n: usize, periodic: bool) -> Self {
        let pad = if periodic { n.div_ceil(2) } else { 0 };
        let m = n + 2 * pad;
        Self {
            f: vec![0.0; m],
            out: vec![0.0; m],
            v: vec![0; m],
            z: vec![0.0; m + 1],
            pad,
        }
    }

    /// Fill the input from `sample(k)`, k in 0..n, wrapping into the padding.
    fn load(&mut self, n: usize, sample: impl Fn(usize) -> f64) {
        let pad = self.pad;
        for (j, f) in self.f.iter_mut().enumerate() {
            // j - pad wrapped into 0..n (pad <= n, so j + n - pad >= 0).
            *f = sample((j + n - pad) % n);
        }
    }

    /// Transform the loaded line; the result for sample k is `self.result()[k]`.
    fn run(&mut self) {
        lower_envelope(&self.f, &mut self.out, &mut self.v, &mut self.z);
    }

    fn result(&self, n: usize) -> &[f64] {
        &self.out[self.pad..self.pad + n]
    }
}

/// 1D squared distance transform `d(q) = min_p (q - p)^2 + f(p)` by the lower envelope of
/// parabolas; infinite samples are skipped; all-infinite input gives all-infinite output.
fn lower_envelope(f: &[f64], d: &mut [f64], v: &mut [usize], z: &mut [f64]) {
    let n = f.len();
    let mut k = 0usize; // index of the rightmost parabola in the envelope
    let mut any = false;
    for q in 0..n {
        if !f[q].is_finite() {
            continue;
        }
        if !any {
            any = true;
            v[0] = q;
            z[0] = f64::NEG_INFINITY;
            z[1] = f64::INFINITY;
            continue;
        }
        let fq = f[q] + (q * q) as f64;
        let s = loop {
            let p = v[k];
            let s = (fq - (f[p] + (p * p) as f64)) / (2 * (q - p)) as f64;
            // z[0] is -inf, so this never steps below k = 0.
            if s <= z[k] {
                k -= 1;
            } else {
                break s;
            }
        };
        k += 1;
        v[k] = q;
        z[k] = s;
        z[k + 1] = f64::INFINITY;
    }
    if !any {
        d.fill(f64::INFINITY);
        return;
    }
    let mut k = 0usize;
    for (q, dq) in d.iter_mut().enumerate() {
        while z[k + 1] < q as f64 {
            k += 1;
        }
        let p = v[k];
        let dx = q as f64 - p as f64;
        *dq = dx * dx + f[p];
    }
}

/// Apply the 1D transform along `axis` to every line of `d` (in place).
fn transform_axis(d: &mut [f64], dims: &[usize], axis: usize, periodic: bool) {
    let n = dims[axis];
    let stride: usize = dims[..axis].iter().product();
    if n <= 1 {
        return; // one sample per line (its own periodic images are farther): nothing changes
    }
    if stride == 1 {
        // Lines are contiguous.
        d.par_chunks_mut(n).for_each_init(
            || LineScratch::new(n, periodic),
            |s, line| {
                s.load(n, |k| line[k]);
                s.run();
                line.copy_from_slice(s.result(n));
            },
        );
        return;
    }
    // Strided lines: line l = o * stride + i holds elements o * stride * n + k * stride + i.
    // Transform into a line-major buffer, then scatter back.
    let mut t = vec![0.0; d.len()];
    {
        let src: &[f64] = d;
        t.par_chunks_mut(n).enumerate().for_each_init(
            || LineScratch::new(n, periodic),
            |s, (l, out)| {
                let base = (l / stride) * stride * n + l % stride;
                s.load(n, |k| src[base + k * stride]);
                s.run();
                out.copy_from_slice(s.result(n));
            },
        );
    }
    // Row c = o * n + k of `d` (length stride) gathers element k of lines o * stride + i.
    d.par_chunks_mut(stride).enumerate().for_each(|(c, row)| {
        let (o, k) = (c / n, c % n);
        for (i, x) in row.iter_mut().enumerate() {
            *x = t[(o * stride + i) * n + k];
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    fn random_mask(n: usize, density: f64, seed: u64) -> Vec<bool> {
        let mut rng = crate::random::Rng::new(seed);
        (0..n).map(|_| rng.uniform() < density).collect()
    }

    fn coords(mut idx: usize, dims: &[usize]) -> Vec<i64> {
        dims.iter()
            .map(|&n| {
                let c = idx % n;
                idx /= n;
                c as i64
            })
            .collect()
    }

    /// O(N^2) reference, with minimum-image offsets on periodic axes.
    fn brute_force(feature: &[bool], dims: &[usize], periodic: &[bool]) -> Vec<f64> {
        (0..feature.len())
            .map(|i| {
                let ci = coords(i, dims);
                let mut best = f64::INFINITY;
                for (j, &f) in feature.iter().enumerate() {
                    if !f {
                        continue;
                    }
                    let cj = coords(j, dims);
                    let mut d2 = 0i64;
                    for a in 0..dims.len() {
                        let mut dx = (ci[a] - cj[a]).abs();
                        if periodic[a] {
                            dx = dx.min(dims[a] as i64 - dx);
                        }
                        d2 += dx * dx;
                    }
                    best = best.min(d2 as f64);
                }
                best
            })
            .collect()
    }

    #[test]
    fn matches_brute_force_on_random_masks() {
        let cases: [(&[usize], f64); 7] = [
            (&[23, 17], 0.1),
            (&[31, 8], 0.01),
            (&[9, 7, 5], 0.08),
            (&[6, 11, 8], 0.01),
            (&[12, 12, 12], 0.3),
            (&[17, 1, 1], 0.1),
            (&[1, 13], 0.1),
        ];
        for (seed, (dims, density)) in cases.iter().enumerate() {
            let n: usize = dims.iter().product();
            let mask = random_mask(n, *density, seed as u64 + 7);
            let got = squared_distance(&mask, dims);
            let want = brute_force(&mask, dims, &vec![false; dims.len()]);
            assert_eq!(got, want, "dims {dims:?}");
            // Every periodicity combination.
            for bits in 0..(1usize << dims.len()) {
                let periodic: Vec<bool> = (0..dims.len()).map(|a| bits >> a & 1 == 1).collect();
                let got = squared_distance_periodic(&mask, dims, &periodic);
                let want = brute_force(&mask, dims, &periodic);
                assert_eq!(got, want, "dims {dims:?} periodic {periodic:?}");
            }
        }
    }

    #[test]
    fn degenerate_dims_and_empty_masks() {
        // 1D-like line with one feature.
        let mut mask = vec![false; 10];
        mask[3] = true;
        let d = squared_distance(&mask, &[10, 1, 1]);
        let want: Vec<f64> = (0..10).map(|i: i64| ((i - 3) * (i - 3)) as f64).collect();
        assert_eq!(d, want);
        assert_eq!(squared_distance(&mask, &[1, 10, 1]), want);
        assert_eq!(squared_distance(&mask, &[1, 1, 10]), want);
        // Single voxel.
        assert_eq!(squared_distance(&[true], &[1, 1, 1]), vec![0.0]);
        assert_eq!(squared_distance(&[false], &[1, 1]), vec![f64::INFINITY]);
        // No features at all, periodic or not.
        let none = vec![false; 4 * 5 * 3];
        assert!(squared_distance(&none, &[4, 5, 3])
            .iter()
            .all(|v| v.is_infinite()));
        let sd = squared_distance_periodic(&none, &[4, 5, 3], &[true, false, true]);
        assert!(sd.iter().all(|v| v.is_infinite()));
        // Zero voxels.
        assert!(squared_distance(&[], &[0, 4]).is_empty());
    }

    #[test]
    fn signed_distance_of_a_disk() {
        let (n, radius) = (64usize, 17.3);
        let c = 31.7;
        let mut solid = vec![false; n * n];
        for j in 0..n {
            for i in 0..n {
                let r = ((i as f64 - c).powi(2) + (j as f64 - c).powi(2)).sqrt();
                solid[i + n * j] = r <= radius;
            }
        }
        let sd = signed_distance(&solid, &[n, n], &[false, false], usize::MAX);
        for j in 0..n {
            for i in 0..n {
                let r = ((i as f64 - c).powi(2) + (j as f64 - c).powi(2)).sqrt();
                let v = sd[i + n * j];
                assert!(
                    (v - (r - radius)).abs() < 1.0,
                    "({i},{j}): {v} vs {}",
                    r - radius
                );
                assert_eq!(v < 0.0, solid[i + n * j]);
            }
        }
        // Clamping at the margin.
        let clamped = signed_distance(&solid, &[n, n], &[false, false], 3);
        assert!(clamped.iter().all(|v| v.abs() <= 3.0));
        let centre = 32 + n * 32;
        assert_eq!(clamped[centre], -3.0);
        assert_eq!(clamped[0], 3.0);
    }

    #[test]
    fn periodic_wrap_of_a_solid_column() {
        let (nx, ny) = (12usize, 5usize);
        let mut solid = vec![false; nx * ny];
        for j in 0..ny {
            solid[nx * j] = true;
        }
        let far = nx - 1; // voxel x = nx - 1, y = 0
        let d2 = squared_distance_periodic(&solid, &[nx, ny], &[true, false]);
        assert_eq!(d2[far], 1.0);
        let d2 = squared_distance_periodic(&solid, &[nx, ny], &[false, false]);
        assert_eq!(d2[far], ((nx - 1) * (nx - 1)) as f64);
        let sd = signed_distance(&solid, &[nx, ny], &[true, true], 100);
        assert_eq!(sd[far], 0.5);
        assert_eq!(sd[0], -0.5);
        let sd = signed_distance(&solid, &[nx, ny], &[false, true], 100);
        assert_eq!(sd[far], (nx - 1) as f64 - 0.5);
    }

    #[test]
    fn result_does_not_depend_on_thread_count() {
        let dims = [40usize, 30, 20];
        let mask = random_mask(dims.iter().product(), 0.02, 99);
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let a = one.install(|| squared_distance_periodic(&mask, &dims, &[true, false, true]));
        let b = squared_distance_periodic(&mask, &dims, &[true, false, true]);
        assert_eq!(a, b);
    }
}
