//! Geometry: signed distance fields (level sets) of the solid, from voxel images or from
//! generated grain packings. Negative inside solid, positive in the pore.

pub mod edt;
pub mod packing;

use crate::math::{Real, Vector};

/// A signed distance function of the solid: negative inside solid, positive in pore (m).
pub trait LevelSet<const D: usize>: Sync {
    /// Signed distance to the solid surface at `x` (m).
    fn distance(&self, x: &Vector<D>) -> Real;

    /// Unit normal pointing from solid into pore (gradient direction of the distance).
    /// The default differentiates `distance` numerically with step `self.gradient_step()`.
    fn normal(&self, x: &Vector<D>) -> Vector<D> {
        let e = self.gradient_step();
        let mut g = Vector::<D>::zeros();
        for a in 0..D {
            let mut p = *x;
            let mut m = *x;
            p[a] += e;
            m[a] -= e;
            g[a] = self.distance(&p) - self.distance(&m);
        }
        let n = g.norm();
        if n > 0.0 {
            g / n
        } else {
            g
        }
    }

    /// Step for numerical gradients (m).
    fn gradient_step(&self) -> Real;
}

/// Signed distance sampled on a regular grid (cell centres), interpolated multilinearly.
///
/// Grid point `i` (x fastest) sits at `origin + (i + 0.5) * cell` along each axis.
/// Outside the grid the nearest boundary value is used.
#[derive(Clone, Debug)]
pub struct GridLevelSet<const D: usize> {
    pub origin: Vector<D>,
    pub cell: Real,
    pub dims: [usize; D],
    /// Signed distance at grid points (m).
    pub values: Vec<Real>,
}

impl<const D: usize> GridLevelSet<D> {
    #[inline]
    fn at(&self, idx: [usize; D]) -> Real {
        let mut flat = 0;
        for a in (0..D).rev() {
            flat = flat * self.dims[a] + idx[a];
        }
        self.values[flat]
    }
}

impl<const D: usize> LevelSet<D> for GridLevelSet<D> {
    fn distance(&self, x: &Vector<D>) -> Real {
        // Lower corner index and fractional offset per axis.
        let mut base = [0usize; D];
        let mut frac = [0.0; D];
        for a in 0..D {
            let t = ((x[a] - self.origin[a]) / self.cell - 0.5).clamp(0.0, (self.dims[a] - 1) as Real);
            let i = (t.floor() as usize).min(self.dims[a].saturating_sub(2));
            base[a] = i;
            frac[a] = if self.dims[a] > 1 { t - i as Real } else { 0.0 };
        }
        let mut sum = 0.0;
        for corner in 0..(1usize << D) {
            let mut weight = 1.0;
            let mut idx = base;
            for a in 0..D {
                if corner >> a & 1 == 1 {
                    weight *= frac[a];
                    idx[a] = (idx[a] + 1).min(self.dims[a] - 1);
                } else {
                    weight *= 1.0 - frac[a];
                }
            }
            if weight != 0.0 {
                sum += weight * self.at(idx);
            }
        }
        sum
    }

    fn gradient_step(&self) -> Real {
        0.5 * self.cell
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_level_set_reproduces_a_linear_field() {
        // phi = x - 2.3 on a 2D grid of cell 0.5
        let dims = [10, 6];
        let cell = 0.5;
        let mut values = Vec::new();
        for _j in 0..dims[1] {
            for i in 0..dims[0] {
                values.push((i as Real + 0.5) * cell - 2.3);
            }
        }
        let ls = GridLevelSet::<2> { origin: Vector::<2>::zeros(), cell, dims, values };
        let x = Vector::<2>::new(1.87, 1.1);
        assert!((ls.distance(&x) - (1.87 - 2.3)).abs() < 1e-12);
        let n = ls.normal(&x);
        assert!((n[0] - 1.0).abs() < 1e-12 && n[1].abs() < 1e-12);
    }
}
