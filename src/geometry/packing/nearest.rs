//! Exact nearest-surface search over the grains on the shared cell list: fixed-radius
//! searches over cell lists of growing radius, and every grain where none of them decides.

use super::Grain;
use crate::math::{Domain, Real, Vector};
use crate::neighbors::CellList;

/// Relative margin on a search radius, far above the rounding by which the cell list's
/// displacements (from the wrapped point) may differ from the ones measured here.
const MARGIN: Real = 1e-6;
/// Each search radius is this many times the one before.
const GROWTH: Real = 4.0;
/// The first cell list has at most about this many cells per grain (a wider first radius
/// where small grains sit far apart), so that memory follows the number of grains.
const CELLS_PER_GRAIN: usize = 8;

/// Cell lists of the grain centres, by increasing search radius.
pub(super) struct NearestSearch<const D: usize> {
    levels: Vec<(Real, CellList<D>)>,
    radius_max: Real,
}

impl<const D: usize> NearestSearch<D> {
    /// Radii from twice the largest grain radius up to the box diagonal (beyond it a cell
    /// list visits about every grain) or half the shortest periodic edge (the most a cell
    /// list allows).
    pub(super) fn new(domain: &Domain<D>, grains: &[Grain<D>], radius_max: Real) -> Self {
        let centres: Vec<Vector<D>> = grains.iter().map(|g| g.center).collect();
        let mut extent = domain.lengths();
        let mut limit = Real::INFINITY;
        for a in 0..D {
            if domain.periodic[a] {
                limit = limit.min(0.5 * extent[a]);
            } else {
                // Lattice grains may lie outside the box on non-periodic axes.
                let (lo, hi) = centres
                    .iter()
                    .fold((domain.min[a], domain.max[a]), |(l, h), c| {
                        (l.min(c[a]), h.max(c[a]))
                    });
                extent[a] = hi - lo;
            }
        }
        let diagonal = extent.norm();
        let cells_at = |r: Real| {
            extent
                .iter()
                .map(|&e| (2.0 * e / r).floor().max(1.0))
                .product::<Real>()
        };
        let max_cells = (CELLS_PER_GRAIN * centres.len() + 8 * CELLS_PER_GRAIN) as Real;
        let mut radius = 2.0 * radius_max;
        while radius > 0.0 && radius < diagonal && cells_at(radius) > max_cells {
            radius *= 1.25;
        }
        let mut levels = Vec::new();
        while !centres.is_empty() && radius > 0.0 && radius <= limit {
            match CellList::new(&centres, domain, radius) {
                Ok(cells) => levels.push((radius, cells)),
                Err(_) => break,
            }
            if radius >= diagonal {
                break;
            }
            let next = GROWTH * radius;
            radius = if next > limit && radius < limit {
                limit
            } else {
                next
            };
        }
        Self { levels, radius_max }
    }

    /// Nearest grain surface to a finite `x`: `(index, signed distance (m))`, the smallest
    /// index among equally near grains; `(usize::MAX, inf)` without grains.
    pub(super) fn nearest(
        &self,
        domain: &Domain<D>,
        grains: &[Grain<D>],
        x: &Vector<D>,
    ) -> (usize, Real) {
        let consider = |best: &mut (usize, Real), i: usize| {
            let d = domain.min_image(x - grains[i].center).norm() - grains[i].radius;
            if d < best.1 || (d == best.1 && i < best.0) {
                *best = (i, d);
            }
        };
        for (radius, cells) in &self.levels {
            let mut best = (usize::MAX, Real::INFINITY);
            cells.for_each_near(x, |i, _, _| consider(&mut best, i));
            // A grain whose surface is as near as `best` has its centre within
            // `best + radius_max`: all of them were visited if that is inside the radius.
            if best.1 + self.radius_max <= radius * (1.0 - MARGIN) {
                return best;
            }
        }
        let mut best = (usize::MAX, Real::INFINITY);
        for i in 0..grains.len() {
            consider(&mut best, i);
        }
        best
    }
}
