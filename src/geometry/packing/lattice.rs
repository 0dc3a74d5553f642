//! Regular arrays: square and hexagonal (2D), simple, body-centred and face-centred cubic
//! (3D); the grain radius follows from the porosity.

use super::spec::{Arrangement, PackingSpec};
use super::{ball_volume, radius_for_volume, Grain, Packing};
use crate::math::{Domain, Vector};

impl Arrangement {
    /// Grain centres of one unit cell, as fractions of the cell edges.
    pub(super) fn sites(self) -> &'static [[f64; 3]] {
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
    pub(super) fn aspect(self, axis: usize) -> f64 {
        if self == Self::Hexagonal && axis == 1 {
            3f64.sqrt()
        } else {
            1.0
        }
    }
}

/// A regular lattice: sites of one cell (m, relative to the cell corner) and cell edges (m).
pub(super) struct Lattice {
    sites: Vec<[f64; 3]>,
    edge: [f64; 3],
    /// Nearest centre-to-centre distance (m), including periodic neighbours.
    pub(super) nearest: f64,
}

impl Lattice {
    pub(super) fn new(arr: Arrangement, edge: &[f64], dim: usize) -> Self {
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
    pub(super) fn radius_for(&self, porosity: f64, dim: usize) -> f64 {
        let per_grain = (1.0 - porosity) * self.cell_volume(dim) / self.sites.len() as f64;
        radius_for_volume(dim, per_grain)
    }

    pub(super) fn porosity_of(&self, radius: f64, dim: usize) -> f64 {
        1.0 - self.sites.len() as f64 * ball_volume(dim, radius) / self.cell_volume(dim)
    }
}

/// Lattice grains over `cells` unit cells. On non-periodic axes the lattice continues beyond
/// the box: grains cut by the boundary are included (centres outside the box), so the solid
/// inside the box is exactly `cells` unit cells' worth and the porosity equals the target.
pub(super) fn regular_packing<const D: usize>(spec: &PackingSpec, domain: Domain<D>) -> Packing<D> {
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

#[cfg(test)]
mod tests {
    use std::f64::consts::PI;

    use super::super::test_support::{assert_no_overlap, file, parse_err};
    use super::super::{generate, parse_packing};
    use super::*;
    use crate::geometry::LevelSet;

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
}
