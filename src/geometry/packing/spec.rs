//! The packing description (the TOML schema) and its validation.

use std::fmt;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::lattice::Lattice;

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
    pub(super) fn invalid(file: &Path, field: &str, value: String, reason: String) -> Self {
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
pub(super) struct RadiusLaw {
    pub(super) mean: f64,
    pub(super) std: f64,
    pub(super) min: f64,
    pub(super) max: f64,
}

impl GrainSpec {
    /// Radius distribution with defaults applied (call after validation).
    pub(super) fn radius_law(&self) -> RadiusLaw {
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
    pub(super) fn cells(&self) -> Vec<usize> {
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

#[cfg(test)]
mod tests {
    use super::super::test_support::{file, parse_err, GRAIN_PACK_2D};
    use super::*;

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
}
