//! Pair force of the frozen wall particles on the fluid (adhesion), linearised in time.
//!
//! Per unit strength the walls exert `G(x) = sum_w f(|x - x_w|^2) (x - x_w)` on a fluid
//! particle at `x` (`f` the pair profile, `physics::pairforce`): a static field, since the
//! walls never move. [`Adhesion::refit`] evaluates it with its Jacobian
//! `J = sum_w [f I + 2 f' (x - x_w)(x - x_w)^T]` at every fluid particle's position `x0`, and
//! until the next fit `G(x) = G(x0) + J (x - x0)`. The neglected second-order term is about
//! `0.7 (|x - x0| / e0)^2` of the peak force (`e0` the profile's short width; measured in the
//! test), so the solver refits once the fastest particle may have moved
//! [`Adhesion::REFIT_DISTANCE`] `e0`: at most 0.7 % of the peak force. The wall pairs, most of
//! the pair-force work in a pore, are then summed every few steps instead of every step.

use crate::math::{Domain, Real, Vector};
use crate::neighbors::{CellList, NeighborError};
use crate::physics::pairforce::FactorTable;
use nalgebra::SMatrix;
use rayon::prelude::*;

/// The walls, binned once, and `G` with its Jacobian about each fluid particle's position at
/// the last fit.
pub struct Adhesion<const D: usize> {
    walls: CellList<D>,
    table: FactorTable,
    /// Travel after which the field is refitted (m): [`Adhesion::REFIT_DISTANCE`] `e0`.
    refit_distance: Real,
    /// Distance the fastest fluid particle may have moved since the fit (m).
    travelled: Real,
    origin: Vec<Vector<D>>,
    force: Vec<Vector<D>>,
    jacobian: Vec<SMatrix<Real, D, D>>,
}

impl<const D: usize> Adhesion<D> {
    /// Largest distance, in units of the profile's short width `e0`, that a particle may move
    /// between fits.
    pub const REFIT_DISTANCE: Real = 0.1;

    /// The field of the wall particles `walls` with the profile `table` of short width `e0`;
    /// fit it with [`Adhesion::refit`] before use.
    pub fn new(
        walls: &[Vector<D>],
        domain: &Domain<D>,
        table: &FactorTable,
        e0: Real,
    ) -> Result<Self, NeighborError> {
        Ok(Self {
            walls: CellList::new(walls, domain, table.cutoff2().sqrt())?,
            table: table.clone(),
            refit_distance: Self::REFIT_DISTANCE * e0,
            travelled: 0.0,
            origin: Vec::new(),
            force: Vec::new(),
            jacobian: Vec::new(),
        })
    }

    /// Fit about the positions `fluid` (the particle numbering [`Adhesion::at`] then uses).
    pub fn refit(&mut self, fluid: &[Vector<D>]) {
        let (cutoff2, table) = (self.table.cutoff2(), &self.table);
        let walls = &self.walls;
        (self.force, self.jacobian) = fluid
            .par_iter()
            .map(|x| {
                let mut g = Vector::<D>::zeros();
                let mut jac = SMatrix::<Real, D, D>::zeros();
                walls.for_each_near(x, |_, d, r2| {
                    if r2 < cutoff2 {
                        let f = table.factor(r2);
                        g += f * d;
                        jac += 2.0 * table.slope(r2) * d * d.transpose();
                        for a in 0..D {
                            jac[(a, a)] += f;
                        }
                    }
                });
                (g, jac)
            })
            .unzip();
        self.origin.clear();
        self.origin.extend_from_slice(fluid);
        self.travelled = 0.0;
    }

    /// The fluid particles may each have moved up to `distance` more (m): refit about
    /// `fluid` once the travel since the fit passes the refit distance.
    pub fn moved(&mut self, distance: Real, fluid: &[Vector<D>]) {
        self.travelled += distance;
        if self.travelled > self.refit_distance {
            self.refit(fluid);
        }
    }

    /// `G` at `x` for fluid particle `i`.
    #[inline(always)]
    pub fn at(&self, i: usize, x: &Vector<D>, domain: &Domain<D>) -> Vector<D> {
        self.force[i] + self.jacobian[i] * domain.min_image(x - self.origin[i])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::pairforce::PairProfile;

    /// Fluid particles above a jittered wall lattice, displaced by up to `step` after the
    /// fit: the linearised field against the exact sum, relative to the largest force.
    fn worst_error(step: Real) -> Real {
        let dx = 1.0;
        let profile = PairProfile::new(5.0 * dx, 2);
        let table = FactorTable::new(&profile);
        let domain = Domain::<2>::new(
            Vector::<2>::zeros(),
            Vector::<2>::new(24.0, 40.0),
            [true, false],
        );
        let mut seed = 7u64;
        let mut jitter = || 0.2 * (crate::math::test_uniform(&mut seed) - 0.5);
        let (mut fluid, mut walls) = (Vec::new(), Vec::new());
        for y in 0..16 {
            for x in 0..24 {
                let p = Vector::<2>::new(x as Real + 0.5 + jitter(), y as Real + 0.5 + jitter());
                if y < 8 {
                    walls.push(p);
                } else {
                    fluid.push(p);
                }
            }
        }
        let mut fit = Adhesion::new(&walls, &domain, &table, profile.e0).unwrap();
        fit.refit(&fluid);
        // The walls within the cutoff at the fit, with the profile continued past the cutoff:
        // a wall crossing it is left out until the next fit (the cut force there is 0.3 % of
        // the profile's peak).
        let uncut = profile.cut_at(50.0);
        let exact = |x0: &Vector<2>, x: &Vector<2>| {
            let mut g = Vector::<2>::zeros();
            for w in &walls {
                if domain.min_image(x0 - w).norm_squared() < table.cutoff2() {
                    let d = domain.min_image(x - w);
                    g += uncut.factor(d.norm_squared()) * d;
                }
            }
            g
        };
        let (mut worst, mut peak): (Real, Real) = (0.0, 0.0);
        for (i, x0) in fluid.iter().enumerate() {
            let angle = i as Real * 2.399;
            let x = x0 + step * Vector::<2>::new(angle.cos(), angle.sin());
            let want = exact(x0, &x);
            worst = worst.max((fit.at(i, &x, &domain) - want).norm());
            peak = peak.max(want.norm());
        }
        worst / peak
    }

    #[test]
    fn linearised_wall_field_is_exact_at_the_fit_and_second_order_away() {
        let e0 = PairProfile::new(5.0, 2).e0;
        // Exact at the fit but for the table's interpolation.
        assert!(worst_error(0.0) < 1e-5);
        let (e1, e2) = (worst_error(0.2 * e0), worst_error(0.1 * e0));
        assert!(e1 / e2 > 3.5 && e1 / e2 < 4.5, "second order: {e1} vs {e2}");
        // The bound the module documents, at the refit distance.
        let at_refit = worst_error(Adhesion::<2>::REFIT_DISTANCE * e0);
        assert!(at_refit < 0.007, "{at_refit}");
    }
}
