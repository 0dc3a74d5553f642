//! Analytic geometry primitives for validation scenes: a slit between two plates and a
//! periodic array of cylinders/spheres given by their centres.

use super::LevelSet;
use crate::math::{Domain, Real, Vector};

/// Pore between the planes `axis = lo` and `axis = hi`; solid outside.
pub struct Slit {
    pub axis: usize,
    pub lo: Real,
    pub hi: Real,
}

impl<const D: usize> LevelSet<D> for Slit {
    fn distance(&self, x: &Vector<D>) -> Real {
        (x[self.axis] - self.lo).min(self.hi - x[self.axis])
    }
    fn gradient_step(&self) -> Real {
        1e-3 * (self.hi - self.lo)
    }
}

/// Periodic array of equal disks/spheres (solid inside) at the given centres.
pub struct SphereArray<const D: usize> {
    pub domain: Domain<D>,
    pub centres: Vec<Vector<D>>,
    pub radius: Real,
}

impl<const D: usize> LevelSet<D> for SphereArray<D> {
    fn distance(&self, x: &Vector<D>) -> Real {
        self.centres
            .iter()
            .map(|c| self.domain.min_image(x - c).norm() - self.radius)
            .fold(Real::INFINITY, Real::min)
    }
    fn gradient_step(&self) -> Real {
        1e-3 * self.radius
    }
}
