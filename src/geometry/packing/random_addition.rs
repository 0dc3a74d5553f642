//! Random sequential addition: non-overlapping grains with clipped normal radii, placed one
//! at a time at uniformly drawn positions until the target porosity is reached.

use std::path::Path;

use super::bucket_grid::BucketGrid;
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
    let mut grid = BucketGrid::new(
        domain,
        2.0 * law.max + gap,
        (target / ball_volume(D, law.min)) as usize,
    );
    let mut grains: Vec<Grain<D>> = Vec::new();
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
                    return Ok(grains);
                }
                radius = law.min;
            } else {
                radius = fit;
            }
        }
        match place(domain, &lengths, &grid, &grains, radius, gap, &mut rng) {
            Some(center) => {
                grid.insert(grains.len(), &center);
                grains.push(Grain { center, radius });
                solid += ball_volume(D, radius);
                failures = 0;
                if last {
                    return Ok(grains);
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
    grid: &BucketGrid<D>,
    grains: &[Grain<D>],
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
        let mut free = true;
        grid.visit(&grid.bucket_of(&center), 1, |j| {
            let other = &grains[j];
            let reach = radius + other.radius + gap;
            free = domain.min_image(center - other.center).norm_squared() >= reach * reach;
            free
        });
        if free {
            return Some(center);
        }
    }
    None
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
