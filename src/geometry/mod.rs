//! Geometry: signed distance fields (level sets) of the solid, from voxel images or from
//! generated grain packings. Negative inside solid, positive in the pore.

pub mod edt;
pub mod packing;
pub mod primitives;

use crate::math::{Real, Vector};

/// A signed distance function of the solid: negative inside solid, positive in pore (m).
pub trait LevelSet<const D: usize>: Sync {
    /// Signed distance to the solid surface at `x` (m).
    fn distance(&self, x: &Vector<D>) -> Real;

    /// Gradient of the distance (|grad| = 1 away from ridges of the distance field, less on
    /// them). The default uses central differences with step `self.gradient_step()`.
    fn gradient(&self, x: &Vector<D>) -> Vector<D> {
        let e = self.gradient_step();
        let mut g = Vector::<D>::zeros();
        for a in 0..D {
            let mut p = *x;
            let mut m = *x;
            p[a] += e;
            m[a] -= e;
            g[a] = (self.distance(&p) - self.distance(&m)) / (2.0 * e);
        }
        g
    }

    /// Unit normal pointing from solid into pore (zero where the gradient vanishes).
    fn normal(&self, x: &Vector<D>) -> Vector<D> {
        let g = self.gradient(x);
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
/// Periodic axes wrap; along the others the nearest boundary value is used outside the grid.
#[derive(Clone, Debug)]
pub struct GridLevelSet<const D: usize> {
    pub origin: Vector<D>,
    pub cell: Real,
    pub dims: [usize; D],
    pub periodic: [bool; D],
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
            let n = self.dims[a];
            let t = (x[a] - self.origin[a]) / self.cell - 0.5;
            if self.periodic[a] {
                let f = t.floor();
                base[a] = (f as i64).rem_euclid(n as i64) as usize;
                frac[a] = t - f;
            } else {
                let t = t.clamp(0.0, (n - 1) as Real);
                let i = (t.floor() as usize).min(n.saturating_sub(2));
                base[a] = i;
                frac[a] = if n > 1 { t - i as Real } else { 0.0 };
            }
        }
        let mut sum = 0.0;
        for corner in 0..(1usize << D) {
            let mut weight = 1.0;
            let mut idx = base;
            for a in 0..D {
                if corner >> a & 1 == 1 {
                    weight *= frac[a];
                    idx[a] = if self.periodic[a] {
                        (idx[a] + 1) % self.dims[a]
                    } else {
                        (idx[a] + 1).min(self.dims[a] - 1)
                    };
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

/// The level set the particles see: the sample's geometry placed in the scene domain.
///
/// Solid is the sample's solid cut to the sample slab along the flow axis (the buffers
/// beyond it are pure pore), joined with walls outside the domain along its non-periodic
/// axes. Built from the standard SDF operations (intersection = max, union = min).
pub struct SceneGeometry<'a, const D: usize> {
    pub sample: &'a dyn LevelSet<D>,
    pub domain: crate::math::Domain<D>,
    pub flow_axis: usize,
    /// Extent of the sample along the flow axis (m); equals the domain without buffers.
    pub sample_range: (Real, Real),
}

impl<const D: usize> LevelSet<D> for SceneGeometry<'_, D> {
    fn distance(&self, x: &Vector<D>) -> Real {
        let x = self.domain.wrap(*x);
        let a = self.flow_axis;
        let (s0, s1) = self.sample_range;
        // Positive in the buffers, negative inside the sample slab. A sample that fills the
        // periodic flow axis has no slab ends: its faces join its own periodic image.
        let fills_axis = s0 <= self.domain.min[a] && s1 >= self.domain.max[a];
        let outside_slab = if fills_axis {
            Real::NEG_INFINITY
        } else {
            (s0 - x[a]).max(x[a] - s1)
        };
        let mut phi = if outside_slab > 0.0 {
            outside_slab.max(self.sample.distance(&x))
        } else {
            self.sample.distance(&x).max(outside_slab)
        };
        for b in 0..D {
            if !self.domain.periodic[b] {
                phi = phi.min((x[b] - self.domain.min[b]).min(self.domain.max[b] - x[b]));
            }
        }
        phi
    }

    fn gradient_step(&self) -> Real {
        self.sample.gradient_step()
    }
}

/// Smooth a gridded signed distance with `passes` of the separable binomial filter
/// [1 2 1]/4 (variance passes/2 cells^2 per axis). Linear fields are preserved, so flat
/// walls stay where they are; staircase corners of voxel images are rounded.
pub fn smooth_grid(values: &mut [Real], dims: &[usize], periodic: &[bool], passes: usize) {
    use rayon::prelude::*;
    let n: usize = dims.iter().product();
    assert_eq!(values.len(), n);
    let mut tmp = vec![0.0; n];
    for _ in 0..passes {
        for a in 0..dims.len() {
            let stride: usize = dims[..a].iter().product();
            let len = dims[a];
            if len < 3 {
                continue;
            }
            let src = &*values;
            tmp.par_iter_mut().enumerate().for_each(|(i, out)| {
                let k = (i / stride) % len;
                let at = |kk: usize| src[i - k * stride + kk * stride];
                let (lo, hi) = if periodic[a] {
                    ((k + len - 1) % len, (k + 1) % len)
                } else if k == 0 || k == len - 1 {
                    // Ends of a non-periodic axis: filtering a linear continuation changes nothing.
                    *out = at(k);
                    return;
                } else {
                    (k - 1, k + 1)
                };
                *out = 0.25 * at(lo) + 0.5 * at(k) + 0.25 * at(hi);
            });
            values.copy_from_slice(&tmp);
        }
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
        let ls = GridLevelSet::<2> {
            origin: Vector::<2>::zeros(),
            cell,
            dims,
            periodic: [false; 2],
            values,
        };
        let x = Vector::<2>::new(1.87, 1.1);
        assert!((ls.distance(&x) - (1.87 - 2.3)).abs() < 1e-12);
        let n = ls.normal(&x);
        assert!((n[0] - 1.0).abs() < 1e-12 && n[1].abs() < 1e-12);
    }

    /// A slit sample (pore for y < 2, solid above) that fills a periodic box along x: the
    /// box's x faces are no surfaces, so a solid point beside them keeps the distance and
    /// normal of the slit wall.
    #[test]
    fn sample_filling_the_periodic_flow_axis_has_no_faces() {
        let dims = [8, 6];
        let values = (0..dims[1])
            .flat_map(|j| (0..dims[0]).map(move |_| 2.0 - (j as Real + 0.5)))
            .collect();
        let sample = GridLevelSet::<2> {
            origin: Vector::<2>::zeros(),
            cell: 1.0,
            dims,
            periodic: [true; 2],
            values,
        };
        let domain =
            crate::math::Domain::new(Vector::<2>::zeros(), Vector::<2>::new(8.0, 6.0), [true; 2]);
        let geometry = SceneGeometry {
            sample: &sample,
            domain,
            flow_axis: 0,
            sample_range: (0.0, 8.0),
        };
        for x in [0.1, 0.5, 4.0, 7.5, 7.9] {
            let p = Vector::<2>::new(x, 2.5);
            assert!((geometry.distance(&p) + 0.5).abs() < 1e-12, "x = {x}");
            let n = geometry.normal(&p);
            assert!(
                n[0].abs() < 1e-9 && (n[1] + 1.0).abs() < 1e-9,
                "x = {x}: {n:?}"
            );
        }
    }
}
