//! Random sequential addition: non-overlapping grains with clipped normal radii, placed one
//! at a time at uniformly drawn positions until the target porosity is reached.

use std::path::Path;

use super::spec::{GeometryError, PackingSpec, RadiusLaw};
use super::{ball_volume, radius_for_volume, Grain, Packing};
use crate::math::{Domain, Vector};
use crate::random::Rng;

/// Positions tried for one grain before it counts as a failed insertion.
const ATTEMPTS_PER_GRAIN: usize = 5000;
/// Consecutive failed insertions (each with a freshly drawn radius) that count as jammed.
const MAX_CONSECUTIVE_FAILURES: usize = 50;
/// Largest allowed difference between achieved and target porosity.
const POROSITY_TOLERANCE: f64 = 0.01;

pub(super) fn random_packing<const D: usize>(
    spec: &PackingSpec,
    domain: Domain<D>,
    file: &Path,
) -> Result<Packing<D>, GeometryError> {
    let g = &spec.grains;
    let law = g.radius_law();
    let seed = g.seed.unwrap_or(1);
    let mut lowest = 1.0f64;
    for gap in [spec.spacing, 0.0] {
        match random_sequential_addition(&domain, &law, g.porosity, gap, seed) {
            Ok(grains) => {
                let solid: f64 = grains.iter().map(|g| ball_volume(D, g.radius)).sum();
                let porosity = 1.0 - solid / domain.volume();
                if grains.is_empty() || (porosity - g.porosity).abs() > POROSITY_TOLERANCE {
                    return Err(GeometryError::invalid(
                        file,
                        "grains.radius_min",
                        law.min.to_string(),
                        format!(
                            "one grain of this radius changes the porosity by more than {POROSITY_TOLERANCE} \
                             in this domain, so grains.porosity = {} cannot be matched; enlarge size",
                            g.porosity
                        ),
                    ));
                }
                return Ok(Packing::build(domain, grains, spec.spacing, porosity, gap));
            }
            Err(reached) => lowest = lowest.min(reached),
        }
    }
    Err(GeometryError::Jammed {
        file: file.to_path_buf(),
        target: g.porosity,
        reached: lowest,
    })
}

/// Random sequential addition until the solid volume reaches `(1 - porosity) * box volume`.
/// Returns the grains, or the porosity reached when insertion jammed.
fn random_sequential_addition<const D: usize>(
    domain: &Domain<D>,
    law: &RadiusLaw,
    porosity: f64,
    gap: f64,
    seed: u64,
) -> Result<Vec<Grain<D>>, f64> {
    let mut rng = Rng::new(seed);
    let box_volume = domain.volume();
    let target = (1.0 - porosity) * box_volume;
    let lengths = domain.lengths();
    // Two grains can only overlap (with the gap) if their centres are closer than this.
    let mut placed = Placed::new(
        domain,
        2.0 * law.max + gap,
        (target / ball_volume(D, law.min)) as usize,
    );
    let mut solid = 0.0;
    let mut failures = 0;
    loop {
        let remaining = target - solid;
        let mut radius = law.draw(&mut rng);
        let last = ball_volume(D, radius) >= remaining;
        if last {
            // The last grain: fit the remaining volume, or stop if that is closer.
            let fit = radius_for_volume(D, remaining);
            if fit < law.min {
                if remaining < ball_volume(D, law.min) - remaining {
                    return Ok(placed.grains);
                }
                radius = law.min;
            } else {
                radius = fit;
            }
        }
        match place(domain, &lengths, &placed, radius, gap, &mut rng) {
            Some(center) => {
                placed.push(Grain { center, radius });
                solid += ball_volume(D, radius);
                failures = 0;
                if last {
                    return Ok(placed.grains);
                }
            }
            None => {
                failures += 1;
                if failures >= MAX_CONSECUTIVE_FAILURES {
                    return Err(1.0 - solid / box_volume);
                }
            }
        }
    }
}

/// Try random positions for a grain of `radius`; the first that keeps `gap` to every grain
/// (min image) and to non-periodic walls.
fn place<const D: usize>(
    domain: &Domain<D>,
    lengths: &Vector<D>,
    placed: &Placed<D>,
    radius: f64,
    gap: f64,
    rng: &mut Rng,
) -> Option<Vector<D>> {
    // Allowed centre range per axis.
    let mut lo = [0.0; D];
    let mut width = [0.0; D];
    for a in 0..D {
        if domain.periodic[a] {
            if lengths[a] < 2.0 * radius + gap {
                return None; // would overlap its own image
            }
            lo[a] = domain.min[a];
            width[a] = lengths[a];
        } else {
            lo[a] = domain.min[a] + radius + gap;
            width[a] = lengths[a] - 2.0 * (radius + gap);
            if width[a] < 0.0 {
                return None;
            }
        }
    }
    for _ in 0..ATTEMPTS_PER_GRAIN {
        let center = domain.wrap(Vector::<D>::from_fn(|a, _| {
            lo[a] + rng.uniform() * width[a]
        }));
        if placed.is_free(domain, &center, radius, gap) {
            return Some(center);
        }
    }
    None
}

/// The grains placed so far, binned by centre for the overlap test. Buckets have edges of at
/// least the largest centre distance at which two grains can overlap, so a grain can only
/// overlap grains in its own and the adjacent buckets.
///
/// Not the shared [`crate::neighbors::CellList`]: that is built once over a fixed set of
/// points and visits every point in range, while here grains arrive one at a time between
/// tests and a test stops at the first overlap (rebuilding a cell list as grains arrive
/// made generation two to three times slower).
struct Placed<const D: usize> {
    grains: Vec<Grain<D>>,
    min: Vector<D>,
    edge: [f64; D],
    counts: [usize; D],
    periodic: [bool; D],
    buckets: Vec<Vec<u32>>,
}

impl<const D: usize> Placed<D> {
    /// Buckets with edges of at least `reach` (m), and at most about `8 * expected + 8`
    /// buckets in all (coarser when needed) so that memory follows the number of grains.
    fn new(domain: &Domain<D>, reach: f64, expected: usize) -> Self {
        let lengths = domain.lengths();
        let longest = lengths.iter().cloned().fold(0.0, f64::max);
        let mut h = if reach.is_finite() && reach > 0.0 {
            reach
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
        Self {
            grains: Vec::new(),
            min: domain.min,
            edge: std::array::from_fn(|a| lengths[a] / counts[a] as f64),
            counts,
            periodic: domain.periodic,
            buckets: vec![Vec::new(); counts.iter().product()],
        }
    }

    /// Bucket coordinates of a centre (inside the box; wrapped on periodic axes).
    fn bucket_of(&self, x: &Vector<D>) -> [usize; D] {
        std::array::from_fn(|a| {
            let n = self.counts[a] as i64;
            let i = ((x[a] - self.min[a]) / self.edge[a]).floor() as i64;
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

    fn push(&mut self, grain: Grain<D>) {
        let f = self.flat(&self.bucket_of(&grain.center));
        self.buckets[f].push(self.grains.len() as u32);
        self.grains.push(grain);
    }

    /// Whether a grain of `radius` at `center` keeps `gap` to every placed grain (min image).
    fn is_free(&self, domain: &Domain<D>, center: &Vector<D>, radius: f64, gap: f64) -> bool {
        let home = self.bucket_of(center);
        // Per axis: the first adjacent bucket (periodic: may be -1) and how many there are.
        let mut start = [0i64; D];
        let mut len = [0usize; D];
        for a in 0..D {
            let (n, b) = (self.counts[a] as i64, home[a] as i64);
            (start[a], len[a]) = if self.periodic[a] && n > 3 {
                (b - 1, 3)
            } else if self.periodic[a] {
                (0, n as usize)
            } else {
                let (lo, hi) = ((b - 1).max(0), (b + 1).min(n - 1));
                (lo, (hi - lo + 1) as usize)
            };
        }
        let mut off = [0usize; D];
        loop {
            let bucket: [usize; D] = std::array::from_fn(|a| {
                (start[a] + off[a] as i64).rem_euclid(self.counts[a] as i64) as usize
            });
            for &j in &self.buckets[self.flat(&bucket)] {
                let other = &self.grains[j as usize];
                let reach = radius + other.radius + gap;
                if domain.min_image(center - other.center).norm_squared() < reach * reach {
                    return false;
                }
            }
            // Next bucket (odometer, x fastest).
            let mut a = 0;
            loop {
                if a == D {
                    return true;
                }
                off[a] += 1;
                if off[a] < len[a] {
                    break;
                }
                off[a] = 0;
                a += 1;
            }
        }
    }
}

impl RadiusLaw {
    /// Normal(mean, std) clipped (clamped) to [min, max] (m).
    fn draw(&self, rng: &mut Rng) -> f64 {
        (self.mean + self.std * rng.normal()).clamp(self.min, self.max)
    }
}

#[cfg(test)]
mod tests {
    use std::f64::consts::PI;

    use super::super::test_support::{assert_no_overlap, brute, file, GRAIN_PACK_2D};
    use super::super::{generate, parse_packing};
    use super::*;
    use crate::geometry::LevelSet;

    #[test]
    fn grain_pack_2d_reaches_porosity_reproducibly_without_overlap() {
        let spec = parse_packing(GRAIN_PACK_2D, file()).unwrap();
        let p = generate::<2>(&spec, file()).unwrap();
        assert!((p.porosity - 0.62).abs() <= 0.01, "porosity {}", p.porosity);
        assert_no_overlap(&p, p.gap);
        assert_eq!(
            p.gap, 0.5,
            "the gap of one spacing should be reachable here"
        );
        // Exact porosity (non-overlapping grains inside a periodic box).
        let solid: f64 = p.grains.iter().map(|g| PI * g.radius * g.radius).sum();
        assert!((p.porosity - (1.0 - solid / (96.0 * 30.0))).abs() < 1e-12);
        for g in &p.grains {
            assert!(g.radius >= 1.18 - 1e-12 && g.radius <= 3.54 + 1e-12);
        }
        // Golden values (any change of generator or RSA rules shows up here).
        assert_eq!(p.grains.len(), 65);
        assert!(
            (p.porosity - 0.6195271940242115).abs() < 1e-14,
            "{}",
            p.porosity
        );
        // Same seed: identical grains; another seed: different grains.
        let q = generate::<2>(&spec, file()).unwrap();
        assert_eq!(p.grains.len(), q.grains.len());
        for (a, b) in p.grains.iter().zip(&q.grains) {
            assert_eq!(a.center, b.center);
            assert_eq!(a.radius.to_bits(), b.radius.to_bits());
        }
        let mut other = spec.clone();
        other.grains.seed = Some(2);
        let r = generate::<2>(&other, file()).unwrap();
        assert!((r.porosity - 0.62).abs() <= 0.01);
        assert!(p
            .grains
            .iter()
            .zip(&r.grains)
            .any(|(a, b)| a.center != b.center));
        // Level set against brute force on a grid of points (also outside the box).
        for j in -5..70 {
            for i in -5..200 {
                let x = Vector::<2>::new(i as f64 * 0.5 + 0.013, j as f64 * 0.5 - 0.007);
                let want = brute(&p, &x);
                assert!((p.distance(&x) - want).abs() < 1e-12, "at {x:?}");
            }
        }
        // Wrong dimension.
        assert!(generate::<3>(&spec, file())
            .unwrap_err()
            .to_string()
            .contains("dim"));
    }

    #[test]
    fn gap_is_dropped_when_it_makes_the_target_unreachable() {
        // With a gap of one spacing these radii jam near porosity 0.50; without, near 0.37.
        let spec = parse_packing(
            &GRAIN_PACK_2D.replace("porosity = 0.62", "porosity = 0.45"),
            file(),
        )
        .unwrap();
        let p = generate::<2>(&spec, file()).unwrap();
        assert_eq!(p.gap, 0.0);
        assert!((p.porosity - 0.45).abs() <= 0.01, "porosity {}", p.porosity);
        assert_no_overlap(&p, 0.0);
    }

    #[test]
    fn non_periodic_walls_keep_grains_inside() {
        let text = GRAIN_PACK_2D.replace("[true, true]", "[true, false]");
        let spec = parse_packing(&text, file()).unwrap();
        let p = generate::<2>(&spec, file()).unwrap();
        assert!((p.porosity - 0.62).abs() <= 0.01);
        assert_no_overlap(&p, p.gap);
        for g in &p.grains {
            assert!(
                g.center[1] - g.radius >= p.gap - 1e-12
                    && g.center[1] + g.radius <= 30.0 - p.gap + 1e-12
            );
        }
    }

    fn random_3d(porosity: f64, l: f64) -> String {
        format!(
            "dim = 3\nsize = [{l}, {l}, {l}]\nspacing = 0.5\n[grains]\narrangement = \"random\"\n\
             porosity = {porosity}\nradius_mean = 3.0\nradius_std = 0.5\nradius_min = 2.0\nradius_max = 4.0\nseed = 7\n"
        )
    }

    #[test]
    fn random_3d_at_porosity_0_7() {
        let spec = parse_packing(&random_3d(0.7, 40.0), file()).unwrap();
        let p = generate::<3>(&spec, file()).unwrap();
        assert!((p.porosity - 0.7).abs() <= 0.01, "porosity {}", p.porosity);
        assert_eq!(p.gap, 0.5);
        assert_no_overlap(&p, p.gap);
        for k in 0..200 {
            let t = k as f64;
            let x = Vector::<3>::new(
                (t * 7.31) % 41.0 - 0.5,
                (t * 3.17) % 40.0,
                (t * 11.9) % 40.0,
            );
            assert!((p.distance(&x) - brute(&p, &x)).abs() < 1e-12);
        }
    }

    #[test]
    fn random_3d_at_porosity_0_3_fails_cleanly() {
        let spec = parse_packing(&random_3d(0.3, 24.0), file()).unwrap();
        let e = generate::<3>(&spec, file()).unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.contains("grain_pack_2d.toml") && msg.contains("0.3") && msg.contains("jammed"),
            "{msg}"
        );
        let GeometryError::Jammed { reached, .. } = e else {
            panic!("{msg}")
        };
        assert!(reached > 0.5 && reached < 1.0, "{reached}");
    }
}
