//! Pair force of the frozen wall particles on the fluid (adhesion), linearised per particle.
//!
//! Per unit strength the walls exert `G(x) = sum_w f(|x - x_w|^2) (x - x_w)` on a fluid
//! particle at `x` (`f` the pair profile, `physics::pairforce`): a static field, since the
//! walls never move. Each fluid particle carries a fit of it, `G` and its Jacobian
//! `J = sum_w [f I + 2 f' (x - x_w)(x - x_w)^T]` at a position `x0`, and uses
//! `G(x) = G(x0) + J (x - x0)`. The neglected second-order term is about
//! `0.7 (|x - x0| / e0)^2` of the peak force (`e0` the profile's short width; measured in the
//! test), so a particle is fitted again once it is [`Adhesion::REFIT_DISTANCE`] `e0` from its
//! fit: at most 0.7 % of the peak force. The wall pairs, most of the pair-force work in a
//! pore, are then summed only for the particles that moved, not every step for all.

use crate::math::{Domain, Real, Vector};
use crate::neighbors::{CellList, NeighborError};
use crate::physics::pairforce::FactorTable;
use nalgebra::SMatrix;
use rayon::prelude::*;

/// `G` and its Jacobian about one position.
#[derive(Clone, Copy, Debug)]
struct Fit<const D: usize> {
    origin: Vector<D>,
    force: Vector<D>,
    jacobian: SMatrix<Real, D, D>,
}

impl<const D: usize> Fit<D> {
    /// `G` and `J` at `x` from the walls binned in `walls`.
    /// (`walls` is binned at the cutoff, so it reports only the walls within it.)
    fn at(walls: &CellList<D>, table: &FactorTable, x: &Vector<D>) -> Self {
        let mut force = Vector::<D>::zeros();
        let mut jacobian = SMatrix::<Real, D, D>::zeros();
        walls.for_each_near(x, |_, d, r2| {
            let f = table.factor(r2);
            force += f * d;
            jacobian += 2.0 * table.slope(r2) * d * d.transpose();
            for a in 0..D {
                jacobian[(a, a)] += f;
            }
        });
        Self {
            origin: *x,
            force,
            jacobian,
        }
    }

    /// `G` at displacement `d` from the fit's origin.
    #[inline(always)]
    fn field(&self, d: Vector<D>) -> Vector<D> {
        self.force + self.jacobian * d
    }
}

/// The walls, binned once, and each fluid particle's fit of `G`.
pub struct Adhesion<const D: usize> {
    walls: CellList<D>,
    table: FactorTable,
    /// Squared distance from its fit at which a particle is fitted again (m^2).
    refit_distance2: Real,
    fits: Vec<Fit<D>>,
    /// Particle fits so far (diagnostics).
    pub particle_fits: usize,
}

impl<const D: usize> Adhesion<D> {
    /// Largest distance, in units of the profile's short width `e0`, that a particle may be
    /// from its fit.
    pub const REFIT_DISTANCE: Real = 0.1;

    /// The field of the wall particles `walls` with the profile `table` of short width `e0`,
    /// fitted about the positions `fluid` (the particle numbering [`Adhesion::add_to`] then
    /// uses).
    pub fn new(
        walls: &[Vector<D>],
        fluid: &[Vector<D>],
        domain: &Domain<D>,
        table: &FactorTable,
        e0: Real,
    ) -> Result<Self, NeighborError> {
        let mut adhesion = Self {
            walls: CellList::new(walls, domain, table.cutoff2().sqrt())?,
            table: table.clone(),
            refit_distance2: (Self::REFIT_DISTANCE * e0).powi(2),
            fits: Vec::new(),
            particle_fits: 0,
        };
        adhesion.fits = fluid
            .par_iter()
            .map(|x| Fit::at(&adhesion.walls, &adhesion.table, x))
            .collect();
        adhesion.particle_fits = fluid.len();
        Ok(adhesion)
    }

    /// The fluid particles were renumbered: new particle `k` is old particle `order[k]`.
    pub fn renumber(&mut self, order: &[u32]) {
        let old = std::mem::take(&mut self.fits);
        self.fits = order.iter().map(|&o| old[o as usize]).collect();
    }

    /// Where each particle's fit was made.
    pub fn fit_origins(&self) -> Vec<Vector<D>> {
        self.fits.iter().map(|f| f.origin).collect()
    }

    /// Fit every particle `i` again about `origins[i]` (a fit is a function of its origin, so
    /// this repeats fits made there before exactly).
    pub fn refit_at(&mut self, origins: &[Vector<D>]) {
        let (walls, table) = (&self.walls, &self.table);
        self.fits = origins
            .par_iter()
            .map(|x| Fit::at(walls, table, x))
            .collect();
    }

    /// `accel[i] += scale(i) G(x_i)` for every fluid particle `i` at `fluid[i]`, fitting
    /// again those that moved the refit distance from their fit.
    pub fn add_to(
        &mut self,
        accel: &mut [Vector<D>],
        fluid: &[Vector<D>],
        scale: impl Fn(usize) -> Real + Sync,
        domain: &Domain<D>,
    ) {
        let (walls, table, limit2) = (&self.walls, &self.table, self.refit_distance2);
        let refits: usize = (accel, fluid, &mut self.fits)
            .into_par_iter()
            .enumerate()
            .map(|(i, (a, x, fit))| {
                let mut d = domain.min_image(x - fit.origin);
                let refit = d.norm_squared() > limit2;
                if refit {
                    *fit = Fit::at(walls, table, x);
                    d = Vector::<D>::zeros();
                }
                *a += scale(i) * fit.field(d);
                usize::from(refit)
            })
            .sum();
        self.particle_fits += refits;
    }

    /// `G` at `x` for fluid particle `i` from its fit.
    #[cfg(test)]
    fn at(&self, i: usize, x: &Vector<D>, domain: &Domain<D>) -> Vector<D> {
        let fit = &self.fits[i];
        fit.field(domain.min_image(x - fit.origin))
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
        let mut rng = crate::random::Rng::new(7);
        let mut jitter = || 0.2 * (rng.uniform() - 0.5);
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
        let fit = Adhesion::new(&walls, &fluid, &domain, &table, profile.e0).unwrap();
        // The walls within the cutoff at the fit: a wall crossing it is left out until the
        // next fit, where the tapered force is all but zero.
        let exact = |x0: &Vector<2>, x: &Vector<2>| {
            let mut g = Vector::<2>::zeros();
            for w in &walls {
                if domain.min_image(x0 - w).norm_squared() < table.cutoff2() {
                    let d = domain.min_image(x - w);
                    g += profile.factor(d.norm_squared()) * d;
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

    /// `add_to` refits exactly the particles that left their fit by more than the refit
    /// distance, and those then get the field at their new position.
    #[test]
    fn add_to_refits_only_the_particles_that_moved() {
        let profile = PairProfile::new(5.0, 2);
        let table = FactorTable::new(&profile);
        let domain = Domain::<2>::new(
            Vector::<2>::zeros(),
            Vector::<2>::new(24.0, 40.0),
            [true, false],
        );
        let walls: Vec<Vector<2>> = (0..8 * 24)
            .map(|k| Vector::<2>::new((k % 24) as Real + 0.5, (k / 24) as Real + 0.5))
            .collect();
        let fluid: Vec<Vector<2>> = (0..4 * 24)
            .map(|k| Vector::<2>::new((k % 24) as Real + 0.5, (k / 24) as Real + 8.5))
            .collect();
        let mut adhesion = Adhesion::new(&walls, &fluid, &domain, &table, profile.e0).unwrap();
        assert_eq!(adhesion.particle_fits, fluid.len());
        // Even particles move past the refit distance, odd ones stay within it.
        let limit = Adhesion::<2>::REFIT_DISTANCE * profile.e0;
        let moved: Vec<Vector<2>> = fluid
            .iter()
            .enumerate()
            .map(|(i, x)| x + Vector::<2>::new(if i % 2 == 0 { 1.5 } else { 0.5 } * limit, 0.0))
            .collect();
        let mut accel = vec![Vector::<2>::zeros(); fluid.len()];
        adhesion.add_to(&mut accel, &moved, |_| 1.0, &domain);
        assert_eq!(adhesion.particle_fits, fluid.len() + fluid.len() / 2);
        let fresh = Adhesion::new(&walls, &moved, &domain, &table, profile.e0).unwrap();
        let want: Vec<Vector<2>> = (0..moved.len())
            .map(|i| fresh.at(i, &moved[i], &domain))
            .collect();
        let peak = want.iter().map(|g| g.norm()).fold(0.0, Real::max);
        for i in 0..moved.len() {
            if i % 2 == 0 {
                assert_eq!(accel[i], want[i], "refitted particle {i}");
            } else {
                // Within the module's bound: 0.7 % of the peak force at the refit distance.
                let err = (accel[i] - want[i]).norm();
                assert!(err <= 0.007 * peak, "particle {i}: {err} of peak {peak}");
            }
        }
    }
}
