//! Generated grain packings (disks in 2D, spheres in 3D) described in TOML, and their exact
//! signed distance field.
//!
//! Two kinds of packing:
//! * `random`: non-overlapping grains with normally distributed radii (clipped to
//!   `[radius_min, radius_max]`), placed by random sequential addition (RSA) until the target
//!   porosity is reached. Grains keep a minimum surface-to-surface gap of `spacing` (so that
//!   every pore throat is at least one particle wide); when that makes the target unreachable
//!   the packing is regenerated with no gap. Reproducible from `seed` on every platform and
//!   for any thread count: the generator is sequential and uses only IEEE-exact operations.
//!   On non-periodic axes grains stay inside the box, with the same gap to the walls.
//! * regular arrays: `square`, `hexagonal` (2D), `sc`, `bcc`, `fcc` (3D), `cells` unit cells
//!   per axis; the radius follows from the porosity. On non-periodic axes the lattice runs on
//!   through the boundary (cut grains are kept), so the porosity of the box is the target.
//!
//! The domain is `[0, size]` with per-axis periodicity. Distances on periodic axes use the
//! minimum image. Distance queries search cell lists of the grain centres of growing radius
//! and are exact everywhere (the search widens until no unvisited grain can be nearer).
//!
//! Example (all lengths in one consistent unit, e.g. m):
//! ```toml
//! dim = 2
//! size = [96.0, 30.0]
//! spacing = 0.5
//! periodic = [true, true]
//! [grains]
//! arrangement = "random"
//! porosity = 0.62
//! radius_mean = 2.36
//! radius_std = 0.4
//! radius_min = 1.18
//! radius_max = 3.54
//! seed = 1
//! ```
//!
//! Files: `spec` (the TOML schema and its validation), `lattice` (regular arrays),
//! `random_addition` (random packings), `nearest` (the distance search); this file holds
//! the packing and its level set.

use std::f64::consts::PI;
use std::path::Path;

use super::LevelSet;
use crate::math::{Domain, Real, Vector};

mod lattice;
mod nearest;
mod random_addition;
mod spec;

use nearest::NearestSearch;
pub use spec::{parse_packing, Arrangement, GeometryError, GrainSpec, PackingSpec};

/// One grain: a disk (2D) or sphere (3D).
#[derive(Clone, Debug)]
pub struct Grain<const D: usize> {
    /// Centre (m). Inside the domain, except for the lattice images that regular arrays add
    /// beyond non-periodic boundaries.
    pub center: Vector<D>,
    /// Radius (m).
    pub radius: f64,
}

/// A grain packing: the grains, their domain, and cell lists for fast distance queries.
///
/// As a [`LevelSet`]: signed distance = min over grains of `|x - c|_min-image - r`, negative
/// inside a grain, exact everywhere (also far from every grain); the normal is the analytic
/// `(x - c) / |x - c|` of the nearest grain.
pub struct Packing<const D: usize> {
    /// The box `[0, size]` and its periodicity.
    pub domain: Domain<D>,
    /// The grains (do not edit: the cell lists index them; use [`Packing::from_grains`]).
    pub grains: Vec<Grain<D>>,
    /// Achieved porosity of the box: exact for non-overlapping grains.
    pub porosity: f64,
    /// Minimum surface-to-surface gap kept between random grains and to non-periodic walls
    /// (m): `spacing`, or 0 where that could not reach the target; 0 for regular arrays.
    pub gap: f64,
    /// Particle spacing (m), for `gradient_step`.
    spacing: f64,
    search: NearestSearch<D>,
}

impl<const D: usize> Packing<D> {
    /// A packing of given grains (e.g. read back from a file); the porosity is computed as
    /// `1 - sum(grain volumes) / box volume`, exact for non-overlapping grains inside the box.
    pub fn from_grains(domain: Domain<D>, grains: Vec<Grain<D>>, spacing: f64) -> Self {
        let solid: f64 = grains.iter().map(|g| ball_volume(D, g.radius)).sum();
        let porosity = 1.0 - solid / domain.volume();
        Self::build(domain, grains, spacing, porosity, 0.0)
    }

    fn build(
        domain: Domain<D>,
        grains: Vec<Grain<D>>,
        spacing: f64,
        porosity: f64,
        gap: f64,
    ) -> Self {
        let radius_max = grains.iter().map(|g| g.radius).fold(0.0, f64::max);
        let search = NearestSearch::new(&domain, &grains, radius_max);
        Self {
            domain,
            grains,
            porosity,
            gap,
            spacing,
            search,
        }
    }

    /// Nearest grain surface to `x`: `(index, signed distance (m))`; `None` without grains
    /// or for a non-finite `x`.
    pub fn nearest_grain(&self, x: &Vector<D>) -> Option<(usize, f64)> {
        if self.grains.is_empty() || !x.iter().all(|v| v.is_finite()) {
            return None;
        }
        Some(self.search.nearest(&self.domain, &self.grains, x))
    }
}

impl<const D: usize> std::fmt::Debug for Packing<D> {
    /// Everything but the search structure.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Packing")
            .field("domain", &self.domain)
            .field("grains", &self.grains)
            .field("porosity", &self.porosity)
            .field("gap", &self.gap)
            .field("spacing", &self.spacing)
            .finish_non_exhaustive()
    }
}

impl<const D: usize> LevelSet<D> for Packing<D> {
    /// Signed distance to the nearest grain surface (m), negative inside grains; +infinity
    /// without grains, NaN for a non-finite `x`.
    fn distance(&self, x: &Vector<D>) -> Real {
        match self.nearest_grain(x) {
            Some((_, d)) => d,
            None if self.grains.is_empty() => f64::INFINITY,
            None => f64::NAN,
        }
    }

    /// Analytic outward normal `(x - c) / |x - c|` of the nearest grain (min image); zero at a
    /// grain centre or without grains.
    fn normal(&self, x: &Vector<D>) -> Vector<D> {
        let Some((i, _)) = self.nearest_grain(x) else {
            return Vector::<D>::zeros();
        };
        let r = self.domain.min_image(x - self.grains[i].center);
        let n = r.norm();
        if n > 0.0 {
            r / n
        } else {
            Vector::<D>::zeros()
        }
    }

    /// A quarter of the particle spacing (m).
    fn gradient_step(&self) -> Real {
        0.25 * self.spacing
    }
}

/// Generate the packing described by `spec` (validated again here); `D` must equal
/// `spec.dim`. `file` is only used in messages.
pub fn generate<const D: usize>(
    spec: &PackingSpec,
    file: &Path,
) -> Result<Packing<D>, GeometryError> {
    spec.validate(file)?;
    if spec.dim != D {
        return Err(GeometryError::invalid(
            file,
            "dim",
            spec.dim.to_string(),
            format!("a {D}D packing was requested"),
        ));
    }
    let periodic_axes = spec.periodic_axes();
    let domain = Domain::new(
        Vector::<D>::zeros(),
        Vector::<D>::from_fn(|a, _| spec.size[a]),
        std::array::from_fn(|a| periodic_axes[a]),
    );
    if spec.grains.arrangement == Arrangement::Random {
        random_addition::random_packing(spec, domain, file)
    } else {
        Ok(lattice::regular_packing(spec, domain))
    }
}

/// Volume of a `dim`-ball of `radius` (m^dim): pi r^2 in 2D, 4/3 pi r^3 in 3D.
fn ball_volume(dim: usize, radius: f64) -> f64 {
    // V_0 = 1, V_1 = 2, V_d = V_{d-2} * 2 pi / d; powers by repeated multiplication.
    let mut v = if dim.is_multiple_of(2) { 1.0 } else { 2.0 };
    for d in ((2 + dim % 2)..=dim).step_by(2) {
        v *= 2.0 * PI / d as f64;
    }
    for _ in 0..dim {
        v *= radius;
    }
    v
}

/// Radius of a `dim`-ball of `volume` (m), by bisection (only IEEE-exact operations, so
/// the same bits on every platform). 0 for non-positive or non-finite volumes.
fn radius_for_volume(dim: usize, volume: f64) -> f64 {
    if !(volume.is_finite() && volume > 0.0) {
        return 0.0;
    }
    let mut hi = 1.0;
    for _ in 0..2100 {
        if ball_volume(dim, hi) >= volume {
            break;
        }
        hi *= 2.0;
    }
    let mut lo = 0.0;
    for _ in 0..2100 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if ball_volume(dim, mid) < volume {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    hi
}

#[cfg(test)]
pub(super) mod test_support {
    use super::*;

    pub(crate) const GRAIN_PACK_2D: &str = r#"
dim = 2                   # 2 or 3
size = [96.0, 30.0]       # domain extent
spacing = 0.5             # particle spacing
periodic = [true, true]   # per axis, default all true
[grains]
arrangement = "random"
porosity = 0.62
radius_mean = 2.36
radius_std = 0.4
radius_min = 1.18
radius_max = 3.54
seed = 1
"#;

    pub(crate) fn file() -> &'static Path {
        Path::new("samples/grain_pack_2d.toml")
    }

    pub(crate) fn parse_err(text: &str) -> String {
        match parse_packing(text, file()) {
            Ok(_) => panic!("expected an error for\n{text}"),
            Err(e) => e.to_string(),
        }
    }

    pub(crate) fn assert_no_overlap<const D: usize>(p: &Packing<D>, gap: f64) {
        for (i, a) in p.grains.iter().enumerate() {
            for b in &p.grains[i + 1..] {
                let d = p.domain.min_image(a.center - b.center).norm();
                assert!(
                    d >= a.radius + b.radius + gap - 1e-9,
                    "overlap: {a:?} {b:?} ({d})"
                );
            }
        }
    }

    /// Brute-force signed distance (min image over all grains).
    pub(crate) fn brute<const D: usize>(p: &Packing<D>, x: &Vector<D>) -> f64 {
        p.grains
            .iter()
            .map(|g| p.domain.min_image(x - g.center).norm() - g.radius)
            .fold(f64::INFINITY, f64::min)
    }
}

#[cfg(test)]
mod tests {
    use super::test_support::brute;
    use super::*;

    #[test]
    fn grain_across_periodic_boundary() {
        let domain = Domain::<2>::new(
            Vector::<2>::zeros(),
            Vector::<2>::new(10.0, 6.0),
            [true, true],
        );
        let grains = vec![Grain {
            center: Vector::<2>::new(0.5, 5.5),
            radius: 1.0,
        }];
        let p = Packing::from_grains(domain, grains, 0.2);
        let x = Vector::<2>::new(9.8, 5.5);
        assert!((p.distance(&x) - (0.7 - 1.0)).abs() < 1e-12);
        let x = Vector::<2>::new(9.0, 0.5); // image at (10.5, -0.5): d = (-1.5, 1)
        let want = (1.5f64 * 1.5 + 1.0).sqrt() - 1.0;
        assert!((p.distance(&x) - want).abs() < 1e-12);
        let n = p.normal(&x);
        assert!((n - Vector::<2>::new(-1.5, 1.0).normalize()).norm() < 1e-12);
        assert!((p.porosity - (1.0 - PI / 60.0)).abs() < 1e-12);
    }

    #[test]
    fn far_queries_widen_the_search() {
        // One small grain in a large box: most points are many buckets away from it.
        let domain = Domain::<3>::new(
            Vector::<3>::zeros(),
            Vector::<3>::new(100.0, 80.0, 60.0),
            [false, true, false],
        );
        let grains = vec![
            Grain {
                center: Vector::<3>::new(3.0, 4.0, 5.0),
                radius: 0.5,
            },
            Grain {
                center: Vector::<3>::new(50.0, 40.0, 30.0),
                radius: 1.0,
            },
        ];
        let p = Packing::from_grains(domain, grains, 0.1);
        for k in 0..500 {
            let t = k as f64;
            let x = Vector::<3>::new(
                (t * 17.31) % 120.0 - 10.0,
                (t * 7.7) % 80.0,
                (t * 5.3) % 60.0,
            );
            assert!((p.distance(&x) - brute(&p, &x)).abs() < 1e-12, "at {x:?}");
        }
        assert!(p.distance(&Vector::<3>::new(f64::NAN, 0.0, 0.0)).is_nan());
        assert_eq!(
            p.normal(&Vector::<3>::new(f64::INFINITY, 0.0, 0.0)),
            Vector::<3>::zeros()
        );
        let empty = Packing::from_grains(domain, Vec::new(), 0.1);
        assert_eq!(empty.distance(&Vector::<3>::zeros()), f64::INFINITY);
        assert_eq!(empty.porosity, 1.0);
    }

    #[test]
    fn equally_near_grains_resolve_to_the_smallest_index() {
        // The query point is mirror-symmetric to the grains at (5, 5) and (15, 15): both
        // distances have the same bits, so the normal depends on the tie rule.
        let domain = Domain::<2>::new(
            Vector::<2>::zeros(),
            Vector::<2>::new(30.0, 30.0),
            [true, true],
        );
        let grain = |x: f64, y: f64| Grain {
            center: Vector::<2>::new(x, y),
            radius: 2.0,
        };
        let x = Vector::<2>::new(10.25, 9.75);
        for grains in [
            vec![grain(5.0, 5.0), grain(25.0, 25.0), grain(15.0, 15.0)],
            vec![grain(15.0, 15.0), grain(25.0, 25.0), grain(5.0, 5.0)],
        ] {
            let p = Packing::from_grains(domain, grains, 0.5);
            let (i, d) = p.nearest_grain(&x).unwrap();
            assert_eq!(i, 0);
            assert_eq!(d, brute(&p, &x));
        }
    }

    #[test]
    fn ball_volume_and_its_inverse() {
        assert!((ball_volume(2, 2.0) - 4.0 * PI).abs() < 1e-12);
        assert!((ball_volume(3, 2.0) - 32.0 / 3.0 * PI).abs() < 1e-12);
        assert!((radius_for_volume(3, 4.0 / 3.0 * PI * 8.0) - 2.0).abs() < 1e-14);
        assert_eq!(radius_for_volume(2, -1.0), 0.0);
    }
}
