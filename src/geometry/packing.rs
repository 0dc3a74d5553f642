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
//! minimum image. Distance queries use a bucket grid of grain centres and are exact everywhere
//! (the search widens until no unvisited grain can be nearer).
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

use std::f64::consts::{LN_2, PI, SQRT_2};
use std::fmt;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::LevelSet;
use crate::math::{Domain, Real, Vector};

/// Errors of packing description and generation; every message names the file.
#[derive(Debug, Error)]
pub enum GeometryError {
    /// Malformed TOML, an unknown key or a value of the wrong type (the message from the TOML
    /// parser names the key and shows the offending line).
    #[error("packing file {}: {message}", file.display())]
    Parse { file: PathBuf, message: String },
    /// A field whose value is out of range or inconsistent with other fields.
    #[error("packing file {}: `{field}` = {value}: {reason}", file.display())]
    InvalidField {
        file: PathBuf,
        field: String,
        value: String,
        reason: String,
    },
    /// Random sequential addition jammed before the target porosity was reached.
    #[error(
        "packing file {}: random sequential addition cannot reach grains.porosity = {target}: \
         it jammed at porosity {reached:.4} at best (even without a gap between grains); \
         raise the porosity or widen the radius distribution",
        file.display()
    )]
    Jammed {
        file: PathBuf,
        target: f64,
        reached: f64,
    },
}

impl GeometryError {
    fn invalid(file: &Path, field: &str, value: String, reason: String) -> Self {
        GeometryError::InvalidField {
            file: file.to_path_buf(),
            field: field.to_string(),
            value,
            reason,
        }
    }
}

/// Grain arrangement.
#[derive(Deserialize, Serialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum Arrangement {
    /// Random sequential addition of non-overlapping grains (2D and 3D).
    Random,
    /// One disk per square cell, at the cell centre (2D).
    Square,
    /// Triangular lattice: rectangular cell `a x a*sqrt(3)` with disks at the corner and the
    /// centre (2D).
    Hexagonal,
    /// Simple cubic: one sphere at the cube centre (3D).
    Sc,
    /// Body-centred cubic: spheres at the corner and the centre (3D).
    Bcc,
    /// Face-centred cubic: four spheres per cube, at the centre and the three edge midpoints
    /// `(a/2,0,0)`, `(0,a/2,0)`, `(0,0,a/2)` (the standard sites shifted by half a cell) (3D).
    Fcc,
}

impl Arrangement {
    fn name(self) -> &'static str {
        match self {
            Self::Random => "random",
            Self::Square => "square",
            Self::Hexagonal => "hexagonal",
            Self::Sc => "sc",
            Self::Bcc => "bcc",
            Self::Fcc => "fcc",
        }
    }

    fn dims(self) -> &'static [usize] {
        match self {
            Self::Random => &[2, 3],
            Self::Square | Self::Hexagonal => &[2],
            Self::Sc | Self::Bcc | Self::Fcc => &[3],
        }
    }

    /// Grain centres of one unit cell, as fractions of the cell edges.
    fn sites(self) -> &'static [[f64; 3]] {
        match self {
            Self::Random => &[],
            Self::Square | Self::Sc => &[[0.5, 0.5, 0.5]],
            Self::Hexagonal | Self::Bcc => &[[0.0, 0.0, 0.0], [0.5, 0.5, 0.5]],
            Self::Fcc => &[
                [0.5, 0.5, 0.5],
                [0.5, 0.0, 0.0],
                [0.0, 0.5, 0.0],
                [0.0, 0.0, 0.5],
            ],
        }
    }

    /// Cell edge ratios relative to the x edge (hexagonal: sqrt(3) along y).
    fn aspect(self, axis: usize) -> f64 {
        if self == Self::Hexagonal && axis == 1 {
            3f64.sqrt()
        } else {
            1.0
        }
    }
}

impl fmt::Display for Arrangement {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A packing description (the whole TOML file).
#[derive(Deserialize, Serialize, Clone, Debug)]
#[serde(deny_unknown_fields)]
pub struct PackingSpec {
    /// Unit of every length: `m`, `um`, `mm` or `reduced` (`crate::units`); default reduced.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub length_unit: Option<String>,
    /// Number of dimensions, 2 or 3.
    pub dim: usize,
    /// Domain extent per axis (m, or any consistent length unit); the domain is `[0, size]`.
    pub size: Vec<f64>,
    /// Particle spacing (m); also the minimum gap between random grains.
    pub spacing: f64,
    /// Periodicity per axis; default all true.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub periodic: Option<Vec<bool>>,
    /// The grains.
    pub grains: GrainSpec,
}

/// The `[grains]` table.
#[derive(Deserialize, Serialize, Clone, Debug)]
#[serde(deny_unknown_fields)]
pub struct GrainSpec {
    /// How grains are placed.
    pub arrangement: Arrangement,
    /// Target porosity (pore volume fraction), in (0, 1).
    pub porosity: f64,
    /// Random only: mean of the radius distribution (m). Required for `random`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius_mean: Option<f64>,
    /// Random only: standard deviation of the radius distribution (m); default 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius_std: Option<f64>,
    /// Random only: smallest radius (m); default `radius_mean` (required if `radius_std > 0`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius_min: Option<f64>,
    /// Random only: largest radius (m); default `radius_mean` (required if `radius_std > 0`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius_max: Option<f64>,
    /// Random only: seed of the random generator; default 1.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    /// Regular arrays only: number of unit cells per axis; default 1 per axis.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cells: Option<Vec<usize>>,
}

/// Resolved radius distribution of a random packing (m).
#[derive(Clone, Copy, Debug)]
struct RadiusLaw {
    mean: f64,
    std: f64,
    min: f64,
    max: f64,
}

impl GrainSpec {
    /// Radius distribution with defaults applied (call after validation).
    fn radius_law(&self) -> RadiusLaw {
        let mean = self.radius_mean.unwrap_or(0.0);
        RadiusLaw {
            mean,
            std: self.radius_std.unwrap_or(0.0),
            min: self.radius_min.unwrap_or(mean),
            max: self.radius_max.unwrap_or(mean),
        }
    }
}

impl PackingSpec {
    /// Per-axis periodicity with the default (all true) applied.
    pub fn periodic_axes(&self) -> Vec<bool> {
        self.periodic
            .clone()
            .unwrap_or_else(|| vec![true; self.dim])
    }

    /// Check every field; `file` is only used in messages.
    pub fn validate(&self, file: &Path) -> Result<(), GeometryError> {
        let bad = |field: &str, value, reason| GeometryError::invalid(file, field, value, reason);
        if self.dim != 2 && self.dim != 3 {
            return Err(bad("dim", self.dim.to_string(), "must be 2 or 3".into()));
        }
        if self.size.len() != self.dim {
            return Err(bad(
                "size",
                format!("{:?}", self.size),
                format!("needs {} entries (dim = {})", self.dim, self.dim),
            ));
        }
        if let Some(l) = self.size.iter().find(|l| !(l.is_finite() && **l > 0.0)) {
            return Err(bad(
                "size",
                format!("{:?}", self.size),
                format!("entry {l} must be finite and > 0"),
            ));
        }
        if !(self.spacing.is_finite() && self.spacing > 0.0) {
            return Err(bad(
                "spacing",
                self.spacing.to_string(),
                "must be finite and > 0".into(),
            ));
        }
        if let Some(l) = self.size.iter().find(|l| self.spacing >= **l) {
            return Err(bad(
                "spacing",
                self.spacing.to_string(),
                format!("must be smaller than every entry of size (size has {l})"),
            ));
        }
        if let Some(p) = &self.periodic {
            if p.len() != self.dim {
                return Err(bad(
                    "periodic",
                    format!("{p:?}"),
                    format!("needs {} entries (dim = {})", self.dim, self.dim),
                ));
            }
        }
        let g = &self.grains;
        let arr = g.arrangement;
        if !arr.dims().contains(&self.dim) {
            return Err(bad(
                "grains.arrangement",
                format!("\"{arr}\""),
                format!("is not available in {}D (2D: random, square, hexagonal; 3D: random, sc, bcc, fcc)", self.dim),
            ));
        }
        if !(g.porosity > 0.0 && g.porosity < 1.0) {
            return Err(bad(
                "grains.porosity",
                g.porosity.to_string(),
                "must be in (0, 1)".into(),
            ));
        }
        if arr == Arrangement::Random {
            self.validate_random(file)
        } else {
            self.validate_regular(file)
        }
    }

    fn validate_random(&self, file: &Path) -> Result<(), GeometryError> {
        let bad = |field: &str, value, reason| GeometryError::invalid(file, field, value, reason);
        let g = &self.grains;
        if let Some(c) = &g.cells {
            return Err(bad(
                "grains.cells",
                format!("{c:?}"),
                "only applies to regular arrangements, not random".into(),
            ));
        }
        let Some(mean) = g.radius_mean else {
            return Err(bad(
                "grains.radius_mean",
                "(missing)".into(),
                "is required for arrangement random".into(),
            ));
        };
        for (field, value) in [
            ("grains.radius_mean", Some(mean)),
            ("grains.radius_min", g.radius_min),
            ("grains.radius_max", g.radius_max),
        ] {
            if let Some(v) = value {
                if !(v.is_finite() && v > 0.0) {
                    return Err(bad(field, v.to_string(), "must be finite and > 0".into()));
                }
            }
        }
        let std = g.radius_std.unwrap_or(0.0);
        if !(std.is_finite() && std >= 0.0) {
            return Err(bad(
                "grains.radius_std",
                std.to_string(),
                "must be finite and >= 0".into(),
            ));
        }
        if std > 0.0 {
            for (field, value) in [
                ("grains.radius_min", g.radius_min),
                ("grains.radius_max", g.radius_max),
            ] {
                if value.is_none() {
                    return Err(bad(
                        field,
                        "(missing)".into(),
                        format!("is required when grains.radius_std = {std} > 0"),
                    ));
                }
            }
        }
        let law = g.radius_law();
        if law.min > law.mean {
            return Err(bad(
                "grains.radius_min",
                law.min.to_string(),
                format!("must not exceed grains.radius_mean = {}", law.mean),
            ));
        }
        if law.max < law.mean {
            return Err(bad(
                "grains.radius_max",
                law.max.to_string(),
                format!("must not be below grains.radius_mean = {}", law.mean),
            ));
        }
        Ok(())
    }

    fn validate_regular(&self, file: &Path) -> Result<(), GeometryError> {
        let bad = |field: &str, value, reason| GeometryError::invalid(file, field, value, reason);
        let g = &self.grains;
        let arr = g.arrangement;
        for (field, present) in [
            ("grains.radius_mean", g.radius_mean.map(|v| v.to_string())),
            ("grains.radius_std", g.radius_std.map(|v| v.to_string())),
            ("grains.radius_min", g.radius_min.map(|v| v.to_string())),
            ("grains.radius_max", g.radius_max.map(|v| v.to_string())),
            ("grains.seed", g.seed.map(|v| v.to_string())),
        ] {
            if let Some(v) = present {
                return Err(bad(
                    field,
                    v,
                    format!("only applies to arrangement random (for {arr} the radius follows from the porosity)"),
                ));
            }
        }
        let cells = self.cells();
        if cells.len() != self.dim || cells.contains(&0) {
            return Err(bad(
                "grains.cells",
                format!("{cells:?}"),
                format!("needs {} entries, each >= 1", self.dim),
            ));
        }
        // Cell edges must match the arrangement's cell shape within 1%.
        let edge: Vec<f64> = (0..self.dim)
            .map(|a| self.size[a] / cells[a] as f64)
            .collect();
        let a0 = edge[0];
        for (a, e) in edge.iter().enumerate() {
            let want = a0 * arr.aspect(a);
            if (e - want).abs() > 0.01 * want {
                let shape = if arr == Arrangement::Hexagonal {
                    "a x a*sqrt(3)"
                } else {
                    "equal edges"
                };
                return Err(bad(
                    "size",
                    format!("{:?}", self.size),
                    format!(
                        "with grains.cells = {cells:?} gives cell edges {edge:?}, but arrangement {arr} needs \
                         cells of {shape} (within 1%)"
                    ),
                ));
            }
        }
        let lattice = Lattice::new(arr, &edge, self.dim);
        let r = lattice.radius_for(g.porosity, self.dim);
        if r > 0.5 * lattice.nearest {
            let min_porosity = lattice.porosity_of(0.5 * lattice.nearest, self.dim);
            return Err(bad(
                "grains.porosity",
                g.porosity.to_string(),
                format!(
                    "is below {min_porosity:.4}, the porosity of touching grains in arrangement {arr}: \
                     grains would overlap"
                ),
            ));
        }
        Ok(())
    }

    /// Unit cells per axis (regular arrays), default 1 per axis.
    fn cells(&self) -> Vec<usize> {
        self.grains
            .cells
            .clone()
            .unwrap_or_else(|| vec![1; self.dim])
    }
}

/// Parse a packing description from TOML text and validate it. `file` is only used in
/// messages (numerics never open files).
pub fn parse_packing(text: &str, file: &Path) -> Result<PackingSpec, GeometryError> {
    let spec: PackingSpec = toml::from_str(text).map_err(|e| GeometryError::Parse {
        file: file.to_path_buf(),
        message: e.to_string().trim_end().to_string(),
    })?;
    spec.validate(file)?;
    Ok(spec)
}

/// One grain: a disk (2D) or sphere (3D).
#[derive(Clone, Debug)]
pub struct Grain<const D: usize> {
    /// Centre (m). Inside the domain, except for the lattice images that regular arrays add
    /// beyond non-periodic boundaries.
    pub center: Vector<D>,
    /// Radius (m).
    pub radius: f64,
}

/// A grain packing: the grains, their domain, and a bucket grid for fast distance queries.
///
/// As a [`LevelSet`]: signed distance = min over grains of `|x - c|_min-image - r`, negative
/// inside a grain, exact everywhere (also far from every grain); the normal is the analytic
/// `(x - c) / |x - c|` of the nearest grain.
#[derive(Clone, Debug)]
pub struct Packing<const D: usize> {
    /// The box `[0, size]` and its periodicity.
    pub domain: Domain<D>,
    /// The grains (do not edit: the bucket grid indexes them; use [`Packing::from_grains`]).
    pub grains: Vec<Grain<D>>,
    /// Achieved porosity of the box: exact for non-overlapping grains.
    pub porosity: f64,
    /// Minimum surface-to-surface gap kept between random grains and to non-periodic walls
    /// (m): `spacing`, or 0 where that could not reach the target; 0 for regular arrays.
    pub gap: f64,
    /// Particle spacing (m), for `gradient_step`.
    spacing: f64,
    /// Largest grain radius (m).
    radius_max: f64,
    grid: BucketGrid<D>,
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
        let mut grid = BucketGrid::new(&domain, 2.0 * radius_max, grains.len());
        for (i, g) in grains.iter().enumerate() {
            grid.insert(i, &g.center);
        }
        Self {
            domain,
            grains,
            porosity,
            gap,
            spacing,
            radius_max,
            grid,
        }
    }

    /// Nearest grain surface to `x`: `(index, signed distance (m))`; `None` without grains
    /// or for a non-finite `x`.
    pub fn nearest_grain(&self, x: &Vector<D>) -> Option<(usize, f64)> {
        if self.grains.is_empty() || !x.iter().all(|v| v.is_finite()) {
            return None;
        }
        let home = self.grid.bucket_of(x);
        let mut reach = 1usize;
        loop {
            let mut best = (usize::MAX, f64::INFINITY);
            let bound = self.grid.visit(&home, reach, |i| {
                let g = &self.grains[i];
                let d = self.domain.min_image(x - g.center).norm() - g.radius;
                if d < best.1 || (d == best.1 && i < best.0) {
                    best = (i, d);
                }
                true
            });
            // Unvisited centres are at least `bound` away, so their surfaces at least
            // `bound - radius_max`.
            match bound {
                None => return Some(best),
                Some(b) if best.1 <= b - self.radius_max => return Some(best),
                Some(_) => reach *= 2,
            }
        }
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
        random_packing(spec, domain, file)
    } else {
        Ok(regular_packing(spec, domain))
    }
}

// ---------------------------------------------------------------------------------------------
// Regular arrays

/// A regular lattice: sites of one cell (m, relative to the cell corner) and cell edges (m).
struct Lattice {
    sites: Vec<[f64; 3]>,
    edge: [f64; 3],
    /// Nearest centre-to-centre distance (m), including periodic neighbours.
    nearest: f64,
}

impl Lattice {
    fn new(arr: Arrangement, edge: &[f64], dim: usize) -> Self {
        let mut e = [1.0; 3];
        e[..dim].copy_from_slice(&edge[..dim]);
        let sites: Vec<[f64; 3]> = arr
            .sites()
            .iter()
            .map(|s| {
                let mut p = [0.0; 3];
                for a in 0..dim {
                    p[a] = s[a] * e[a];
                }
                p
            })
            .collect();
        // Nearest distance between a site and every other site of the 3^dim neighbour cells.
        let mut nearest = f64::INFINITY;
        let offsets = 3usize.pow(dim as u32);
        for si in &sites {
            for sj in &sites {
                for o in 0..offsets {
                    let mut d2 = 0.0;
                    let mut code = o;
                    for a in 0..dim {
                        let shift = (code % 3) as f64 - 1.0;
                        code /= 3;
                        let d = sj[a] + shift * e[a] - si[a];
                        d2 += d * d;
                    }
                    if d2 > 0.0 {
                        nearest = nearest.min(d2.sqrt());
                    }
                }
            }
        }
        Self {
            sites,
            edge: e,
            nearest,
        }
    }

    fn cell_volume(&self, dim: usize) -> f64 {
        self.edge[..dim].iter().product()
    }

    /// Grain radius giving `porosity` (m).
    fn radius_for(&self, porosity: f64, dim: usize) -> f64 {
        let per_grain = (1.0 - porosity) * self.cell_volume(dim) / self.sites.len() as f64;
        radius_for_volume(dim, per_grain)
    }

    fn porosity_of(&self, radius: f64, dim: usize) -> f64 {
        1.0 - self.sites.len() as f64 * ball_volume(dim, radius) / self.cell_volume(dim)
    }
}

/// Lattice grains over `cells` unit cells. On non-periodic axes the lattice continues beyond
/// the box: grains cut by the boundary are included (centres outside the box), so the solid
/// inside the box is exactly `cells` unit cells' worth and the porosity equals the target.
fn regular_packing<const D: usize>(spec: &PackingSpec, domain: Domain<D>) -> Packing<D> {
    let cells = spec.cells();
    let edge: Vec<f64> = (0..D).map(|a| spec.size[a] / cells[a] as f64).collect();
    let lattice = Lattice::new(spec.grains.arrangement, &edge, D);
    let radius = lattice.radius_for(spec.grains.porosity, D);
    // Cell index ranges per axis: one extra layer each side on non-periodic axes.
    let lo: [i64; D] = std::array::from_fn(|a| if domain.periodic[a] { 0 } else { -1 });
    let hi: [i64; D] =
        std::array::from_fn(|a| cells[a] as i64 + if domain.periodic[a] { 0 } else { 1 });
    let mut grains = Vec::new();
    let mut idx = lo;
    'cells: loop {
        for site in &lattice.sites {
            let center = Vector::<D>::from_fn(|a, _| idx[a] as f64 * edge[a] + site[a]);
            // Distance from the centre to the box (non-periodic axes only).
            let mut outside2 = 0.0;
            for a in 0..D {
                if !domain.periodic[a] {
                    let d = (domain.min[a] - center[a])
                        .max(center[a] - domain.max[a])
                        .max(0.0);
                    outside2 += d * d;
                }
            }
            if outside2 < radius * radius {
                grains.push(Grain {
                    center: domain.wrap(center),
                    radius,
                });
            }
        }
        // Next cell (odometer, x fastest).
        for a in 0..D {
            idx[a] += 1;
            if idx[a] < hi[a] {
                continue 'cells;
            }
            idx[a] = lo[a];
        }
        break;
    }
    let n_cells: f64 = cells.iter().map(|&c| c as f64).product();
    let solid = n_cells * lattice.sites.len() as f64 * ball_volume(D, radius);
    let porosity = 1.0 - solid / domain.volume();
    Packing::build(domain, grains, spec.spacing, porosity, 0.0)
}

// ---------------------------------------------------------------------------------------------
// Random sequential addition

/// Positions tried for one grain before it counts as a failed insertion.
const ATTEMPTS_PER_GRAIN: usize = 5000;
/// Consecutive failed insertions (each with a freshly drawn radius) that count as jammed.
const MAX_CONSECUTIVE_FAILURES: usize = 50;
/// Largest allowed difference between achieved and target porosity.
const POROSITY_TOLERANCE: f64 = 0.01;

fn random_packing<const D: usize>(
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

// ---------------------------------------------------------------------------------------------
// Bucket grid

/// Uniform grid of buckets over the box holding grain indices by centre. Centres outside the
/// box on non-periodic axes go to the nearest edge bucket, which keeps the neighbour property:
/// two points closer than the bucket edge are in the same or adjacent buckets.
#[derive(Clone, Debug)]
struct BucketGrid<const D: usize> {
    min: Vector<D>,
    edge: [f64; D],
    counts: [usize; D],
    periodic: [bool; D],
    buckets: Vec<Vec<usize>>,
}

impl<const D: usize> BucketGrid<D> {
    /// Buckets with edges at least `min_edge` (m), and at most about `8 * expected + 8`
    /// buckets in all (coarser when needed) so that memory follows the number of grains.
    fn new(domain: &Domain<D>, min_edge: f64, expected: usize) -> Self {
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

    fn bucket_of(&self, x: &Vector<D>) -> [usize; D] {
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

    fn insert(&mut self, i: usize, x: &Vector<D>) {
        let f = self.flat(&self.bucket_of(x));
        self.buckets[f].push(i);
    }

    /// Call `f` on every grain in the buckets within `reach` buckets of `home` along each
    /// axis (each bucket once), until `f` returns false. Returns `None` if that covered every
    /// bucket, else the smallest distance (m) from a point in `home` to an unvisited bucket.
    fn visit(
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

// ---------------------------------------------------------------------------------------------
// Platform-independent numerics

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

    fn next_u64(&mut self) -> u64 {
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
    fn normal(&mut self) -> f64 {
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

    const GRAIN_PACK_2D: &str = r#"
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

    fn file() -> &'static Path {
        Path::new("samples/grain_pack_2d.toml")
    }

    fn parse_err(text: &str) -> String {
        match parse_packing(text, file()) {
            Ok(_) => panic!("expected an error for\n{text}"),
            Err(e) => e.to_string(),
        }
    }

    fn assert_no_overlap<const D: usize>(p: &Packing<D>, gap: f64) {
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
    fn brute<const D: usize>(p: &Packing<D>, x: &Vector<D>) -> f64 {
        p.grains
            .iter()
            .map(|g| p.domain.min_image(x - g.center).norm() - g.radius)
            .fold(f64::INFINITY, f64::min)
    }

    #[test]
    fn parse_errors_name_field_and_value() {
        // (text of the sample packing, what replaces it, what the message must name)
        let cases: &[(&str, &str, &[&str])] = &[
            (
                "seed = 1",
                "seed = 1\nradius_mea = 2.0",
                &["radius_mea", "grain_pack_2d.toml"],
            ),
            (
                "radius_min = 1.18",
                "radius_min = -1.18",
                &["radius_min", "-1.18", "grain_pack_2d.toml"],
            ),
            ("porosity = 0.62", "porosity = 1.5", &["porosity", "1.5"]),
            ("dim = 2 ", "dim = 4 ", &["dim", "4"]),
            ("dim = 2 ", "dim = 3 ", &["size", "96"]),
            ("\"random\"", "\"fcc\"", &["arrangement", "fcc"]),
            (
                "\"random\"",
                "\"triangular\"",
                &["arrangement", "triangular"],
            ),
            (
                "radius_max = 3.54",
                "radius_max = 2.0",
                &["radius_max", "2"],
            ),
            ("spacing = 0.5 ", "spacing = 40.0 ", &["spacing", "40"]),
            ("[true, true]", "[true]", &["periodic"]),
            ("porosity = 0.62", "porosity = nan", &["porosity", "NaN"]),
        ];
        for (from, to, needles) in cases {
            assert!(GRAIN_PACK_2D.contains(from), "the sample lacks {from:?}");
            let e = parse_err(&GRAIN_PACK_2D.replace(from, to));
            assert!(needles.iter().all(|n| e.contains(n)), "{to:?}: {e}");
        }
        let e = parse_err("dim = 2\nsize = [1.0, 1.0]\nspacing = 0.1\nextra = 3\n[grains]\narrangement = \"square\"\nporosity = 0.5\n");
        assert!(e.contains("extra"), "{e}");
    }

    #[test]
    fn parse_defaults_and_integers() {
        let text = "dim = 2\nsize = [10, 10]\nspacing = 1\n[grains]\narrangement = \"square\"\nporosity = 0.5\n";
        let spec = parse_packing(text, file()).unwrap();
        assert_eq!(spec.periodic_axes(), vec![true, true]);
        assert_eq!(spec.size, vec![10.0, 10.0]);
        // Random-only keys are rejected for regular arrays.
        let e = parse_err(&text.replace("porosity = 0.5", "porosity = 0.5\nradius_mean = 1.0"));
        assert!(e.contains("radius_mean") && e.contains('1'), "{e}");
        // Spec round trip through TOML.
        let back = toml::to_string(&spec).unwrap();
        assert!(parse_packing(&back, file()).is_ok(), "{back}");
    }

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

    #[test]
    fn square_array_radius_and_exact_level_set() {
        let l = 10.0;
        let text = "dim = 2\nsize = [10.0, 10.0]\nspacing = 0.25\n[grains]\narrangement = \"square\"\nporosity = 0.8\n";
        let spec = parse_packing(text, file()).unwrap();
        let p = generate::<2>(&spec, file()).unwrap();
        let r = l * (0.2f64 / PI).sqrt();
        assert_eq!(p.grains.len(), 1);
        assert!((p.grains[0].radius - r).abs() < 1e-12 * l);
        assert!((p.porosity - 0.8).abs() < 1e-12);
        let c = Vector::<2>::new(5.0, 5.0);
        assert!((p.distance(&c) + r).abs() < 1e-12);
        let x = Vector::<2>::new(0.0, 0.0);
        assert!((p.distance(&x) - (50f64.sqrt() - r)).abs() < 1e-12);
        // Across the periodic boundary: x = -1 is x = 9, 4 from the centre.
        let x = Vector::<2>::new(-1.0, 5.0);
        assert!((p.distance(&x) - (4.0 - r)).abs() < 1e-12);
        let x = Vector::<2>::new(5.0, 13.0);
        assert!((p.distance(&x) - (2.0 - r)).abs() < 1e-12);
        assert!(
            (p.normal(&Vector::<2>::new(5.0, 13.0)) - Vector::<2>::new(0.0, -1.0)).norm() < 1e-12
        );
        assert_eq!(p.gradient_step(), 0.0625);
        // Too low a porosity makes the disks overlap.
        let e = parse_err(&text.replace("0.8", "0.2"));
        assert!(
            e.contains("porosity") && e.contains("0.2") && e.contains("overlap"),
            "{e}"
        );
        // Non-square cells are rejected.
        let e = parse_err(&text.replace("[10.0, 10.0]", "[10.0, 12.0]"));
        assert!(e.contains("size") && e.contains("12"), "{e}");
    }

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
    fn sc_bcc_fcc_radii() {
        let text = |arr: &str, porosity: f64| {
            format!(
                "dim = 3\nsize = [10.0, 10.0, 10.0]\nspacing = 0.5\n[grains]\narrangement = \"{arr}\"\nporosity = {porosity}\n"
            )
        };
        let spec = parse_packing(&text("sc", 0.875), file()).unwrap();
        let p = generate::<3>(&spec, file()).unwrap();
        let r = (0.125 * 1000.0 * 3.0 / (4.0 * PI)).cbrt();
        assert_eq!(p.grains.len(), 1);
        assert!((p.grains[0].radius - r).abs() < 1e-12 * r);
        assert!((p.porosity - 0.875).abs() < 1e-12);
        for (arr, n, min_porosity) in [
            ("bcc", 2, 1.0 - PI * 3f64.sqrt() / 8.0),
            ("fcc", 4, 1.0 - PI / (3.0 * 2f64.sqrt())),
        ] {
            let spec = parse_packing(&text(arr, 0.5), file()).unwrap();
            let p = generate::<3>(&spec, file()).unwrap();
            assert_eq!(p.grains.len(), n);
            assert!((p.porosity - 0.5).abs() < 1e-12);
            assert_no_overlap(&p, 0.0);
            let ok = parse_packing(&text(arr, min_porosity + 1e-6), file());
            assert!(ok.is_ok(), "{arr}");
            let e = parse_err(&text(arr, min_porosity - 1e-3));
            assert!(e.contains("overlap"), "{e}");
        }
    }

    /// Solid fraction by sampling the level set on a fine grid.
    fn sampled_porosity(p: &Packing<2>, n: usize) -> f64 {
        let l = p.domain.lengths();
        let mut pore = 0usize;
        for j in 0..n {
            for i in 0..n {
                let x = Vector::<2>::new(
                    (i as f64 + 0.5) / n as f64 * l[0],
                    (j as f64 + 0.5) / n as f64 * l[1],
                );
                if p.distance(&x) > 0.0 {
                    pore += 1;
                }
            }
        }
        pore as f64 / (n * n) as f64
    }

    #[test]
    fn hexagonal_array_with_and_without_walls() {
        let h = 3f64.sqrt() * 4.0;
        for periodic in ["[true, true]", "[true, false]", "[false, false]"] {
            let text = format!(
                "dim = 2\nsize = [12.0, {}]\nspacing = 0.25\nperiodic = {periodic}\n[grains]\narrangement = \"hexagonal\"\n\
                 porosity = 0.4\ncells = [3, 2]\n",
                2.0 * h
            );
            let spec = parse_packing(&text, file()).unwrap();
            let p = generate::<2>(&spec, file()).unwrap();
            assert!((p.porosity - 0.4).abs() < 1e-12);
            assert_no_overlap(&p, 0.0);
            // The lattice continues through walls, so the box porosity is still the target.
            let sampled = sampled_porosity(&p, 600);
            assert!((sampled - 0.4).abs() < 0.005, "{periodic}: {sampled}");
        }
        let e = parse_err(
            "dim = 2\nsize = [12.0, 12.0]\nspacing = 0.25\n[grains]\narrangement = \"hexagonal\"\nporosity = 0.4\ncells = [3, 2]\n",
        );
        assert!(e.contains("size") && e.contains("sqrt(3)"), "{e}");
        let e = parse_err(
            "dim = 2\nsize = [12.0, 13.8]\nspacing = 0.25\n[grains]\narrangement = \"hexagonal\"\nporosity = 0.05\ncells = [3, 2]\n",
        );
        assert!(e.contains("overlap"), "{e}");
    }

    #[test]
    fn portable_numerics() {
        for &x in &[
            1e-300, 1e-10, 0.001, 0.3, 0.5, 0.7, 0.99999, 1.0, 1.5, 2.0, 123.456, 1e200,
        ] {
            let (a, b) = (portable_ln(x), x.ln());
            assert!(
                (a - b).abs() <= 4.0 * f64::EPSILON * b.abs().max(1.0),
                "ln({x}): {a} vs {b}"
            );
        }
        assert!((ball_volume(2, 2.0) - 4.0 * PI).abs() < 1e-12);
        assert!((ball_volume(3, 2.0) - 32.0 / 3.0 * PI).abs() < 1e-12);
        assert!((radius_for_volume(3, 4.0 / 3.0 * PI * 8.0) - 2.0).abs() < 1e-14);
        assert_eq!(radius_for_volume(2, -1.0), 0.0);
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
