//! Particle fields onto a voxel grid, so that results overlay the source image.
//!
//! A voxel is solid when the particle nearest its centre is solid, or when no particle lies
//! within the search reach (deep solid is not stored): the Voronoi view of the particle set,
//! whose pore/solid boundary is the midpoint between the fluid and the first solid layer.
//! A pore voxel takes the mean velocity and pressure of the fluid particles whose positions
//! fall in it, or, when none does, the values of the fluid particle nearest its centre.
//! Solid voxels carry NaN in every real field.

use crate::math::{Domain, Real, Vector};
use crate::neighbors::{CellList, NeighborError};
use crate::scene::VoxelGrid;
use rayon::prelude::*;

/// The per-particle values to map, in particle storage order (fluid first).
pub struct ParticleFields<'a, const D: usize> {
    pub positions: &'a [Vector<D>],
    pub n_fluid: usize,
    pub velocity: Option<&'a [Vector<D>]>,
    pub pressure: Option<&'a [Real]>,
    /// Fluid phase (0 or 1) of every particle; entries past `n_fluid` are ignored.
    pub phase: Option<&'a [u8]>,
}

/// Fields on the grid, one value (or one `D`-vector) per voxel, x fastest.
#[derive(Clone, Debug, PartialEq)]
pub struct GridFields {
    /// 1 solid, 0 pore.
    pub solid: Vec<u8>,
    /// m/s, `D` components per voxel; NaN in solid.
    pub velocity: Option<Vec<Real>>,
    /// |velocity| (m/s); NaN in solid.
    pub speed: Option<Vec<Real>>,
    /// Pa; NaN in solid.
    pub pressure: Option<Vec<Real>>,
    /// Share of the voxel's fluid particles in phase 0; NaN in solid.
    pub phase0_fraction: Option<Vec<Real>>,
    /// The majority phase (0 on a tie), `solid_phase` in solid.
    pub phase: Option<Vec<u8>>,
}

/// Per-voxel sums of the fluid particles binned into it.
#[derive(Clone, Copy)]
struct Bin<const D: usize> {
    count: u32,
    phase0: u32,
    velocity: Vector<D>,
    pressure: Real,
}

/// Map `fields` onto `grid` (see the module doc); `reach` (m) is the search radius for the
/// nearest particle, `solid_phase` the phase code of solid voxels.
pub fn voxelize<const D: usize>(
    grid: &VoxelGrid<D>,
    domain: &Domain<D>,
    fields: &ParticleFields<D>,
    reach: Real,
    solid_phase: u8,
) -> Result<GridFields, NeighborError> {
    let n_voxels = grid.len();
    let dx = grid.voxel_size;
    let voxel_of = |x: &Vector<D>| -> Option<usize> {
        let mut index = 0;
        for a in (0..D).rev() {
            let t = ((x[a] - grid.origin[a]) / dx).floor();
            if !(t >= 0.0 && t < grid.dims[a] as Real) {
                return None;
            }
            index = index * grid.dims[a] + t as usize;
        }
        Some(index)
    };
    let empty = Bin::<D> {
        count: 0,
        phase0: 0,
        velocity: Vector::<D>::zeros(),
        pressure: 0.0,
    };
    let mut bins = vec![empty; n_voxels];
    for i in 0..fields.n_fluid {
        if let Some(v) = voxel_of(&domain.wrap(fields.positions[i])) {
            let b = &mut bins[v];
            b.count += 1;
            b.phase0 += u32::from(fields.phase.is_none_or(|p| p[i] == 0));
            if let Some(u) = fields.velocity {
                b.velocity += u[i];
            }
            if let Some(p) = fields.pressure {
                b.pressure += p[i];
            }
        }
    }
    let cells = CellList::new(fields.positions, domain, reach)?;
    // Per voxel: None (solid) or the fluid values (mean velocity, mean pressure, phase-0 share).
    let values: Vec<Option<(Vector<D>, Real, Real)>> = (0..n_voxels)
        .into_par_iter()
        .map(|v| {
            let mut rest = v;
            let centre = Vector::<D>::from_fn(|a, _| {
                let i = rest % grid.dims[a];
                rest /= grid.dims[a];
                grid.origin[a] + (i as Real + 0.5) * dx
            });
            let mut nearest = (Real::INFINITY, usize::MAX);
            let mut nearest_fluid = (Real::INFINITY, usize::MAX);
            cells.for_each_near(&centre, |j, _, r2| {
                if (r2, j) < nearest {
                    nearest = (r2, j);
                }
                if j < fields.n_fluid && (r2, j) < nearest_fluid {
                    nearest_fluid = (r2, j);
                }
            });
            if nearest.1 >= fields.n_fluid {
                return None;
            }
            let b = &bins[v];
            Some(if b.count > 0 {
                let n = b.count as Real;
                (b.velocity / n, b.pressure / n, b.phase0 as Real / n)
            } else {
                let j = nearest_fluid.1;
                (
                    fields.velocity.map_or(Vector::<D>::zeros(), |u| u[j]),
                    fields.pressure.map_or(0.0, |p| p[j]),
                    if fields.phase.is_none_or(|p| p[j] == 0) {
                        1.0
                    } else {
                        0.0
                    },
                )
            })
        })
        .collect();
    let solid = values.iter().map(|x| u8::from(x.is_none())).collect();
    let nan = Real::NAN;
    let velocity = fields.velocity.map(|_| {
        values
            .iter()
            .flat_map(|x| {
                let u = x.map_or(Vector::<D>::repeat(nan), |x| x.0);
                u.iter().copied().collect::<Vec<_>>()
            })
            .collect()
    });
    let speed = fields.velocity.map(|_| {
        values
            .iter()
            .map(|x| x.map_or(nan, |x| x.0.norm()))
            .collect()
    });
    let pressure = fields
        .pressure
        .map(|_| values.iter().map(|x| x.map_or(nan, |x| x.1)).collect());
    let phase0_fraction = fields
        .phase
        .map(|_| values.iter().map(|x| x.map_or(nan, |x| x.2)).collect());
    let phase = fields.phase.map(|_| {
        values
            .iter()
            .map(|x| x.map_or(solid_phase, |x| u8::from(x.2 < 0.5)))
            .collect()
    });
    Ok(GridFields {
        solid,
        velocity,
        speed,
        pressure,
        phase0_fraction,
        phase,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 4 x 3 grid of unit voxels: x = 0 solid (one solid particle at its centre), the rest
    /// pore; voxel (1, 0) holds two fluid particles, (2, 0) none, the others one each.
    #[test]
    fn voxels_take_means_nearest_values_and_solid_markers() {
        let grid = VoxelGrid::<2> {
            dims: [4, 3],
            voxel_size: 1.0,
            origin: Vector::<2>::zeros(),
            image_origin: Vector::<2>::zeros(),
        };
        let domain = Domain::new(Vector::<2>::zeros(), Vector::<2>::new(4.0, 3.0), [false; 2]);
        let mut positions = vec![Vector::<2>::new(1.3, 0.5), Vector::<2>::new(1.7, 0.5)];
        let mut phase = vec![0u8, 1];
        for (x, y) in [(3, 0), (1, 1), (2, 1), (3, 1), (1, 2), (2, 2), (3, 2)] {
            positions.push(Vector::<2>::new(x as Real + 0.5, y as Real + 0.5));
            phase.push(1);
        }
        let n_fluid = positions.len();
        for y in 0..3 {
            positions.push(Vector::<2>::new(0.5, y as Real + 0.5));
            phase.push(2);
        }
        // Velocity (i, 0) and pressure 10 i for particle i; solid zero.
        let velocity: Vec<Vector<2>> = (0..positions.len())
            .map(|i| Vector::<2>::new(if i < n_fluid { i as Real } else { 0.0 }, 0.0))
            .collect();
        let pressure: Vec<Real> = (0..positions.len()).map(|i| 10.0 * i as Real).collect();
        let fields = ParticleFields {
            positions: &positions,
            n_fluid,
            velocity: Some(&velocity),
            pressure: Some(&pressure),
            phase: Some(&phase),
        };
        let g = voxelize(&grid, &domain, &fields, 1.5, 2).unwrap();
        let at = |x: usize, y: usize| y * 4 + x;
        assert_eq!(g.solid, [1, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0]);
        let u = g.velocity.as_ref().unwrap();
        let p = g.pressure.as_ref().unwrap();
        // Two particles: the mean.
        assert_eq!((u[2 * at(1, 0)], p[at(1, 0)]), (0.5, 5.0));
        assert_eq!(g.phase0_fraction.as_ref().unwrap()[at(1, 0)], 0.5);
        assert_eq!(g.phase.as_ref().unwrap()[at(1, 0)], 0);
        // No particle inside: the values of the nearest fluid particle, (1.7, 0.5).
        assert_eq!(p[at(2, 0)], 10.0);
        assert_eq!(g.phase.as_ref().unwrap()[at(2, 0)], 1);
        // Solid voxels: NaN values, the solid phase code.
        assert!(p[at(0, 1)].is_nan() && u[2 * at(0, 1)].is_nan());
        assert!(g.speed.as_ref().unwrap()[at(0, 2)].is_nan());
        assert_eq!(g.phase.as_ref().unwrap()[at(0, 2)], 2);
        assert_eq!(g.speed.as_ref().unwrap()[at(3, 2)], 8.0);

        // A voxel far from every particle is solid.
        let far = VoxelGrid::<2> {
            dims: [8, 3],
            ..grid
        };
        let wide = Domain::new(Vector::<2>::zeros(), Vector::<2>::new(8.0, 3.0), [false; 2]);
        let g = voxelize(&far, &wide, &fields, 1.5, 2).unwrap();
        assert_eq!(g.solid[7], 1);
        assert_eq!(g.solid[3], 0);
    }
}
