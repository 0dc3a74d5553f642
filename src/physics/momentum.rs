//! Pressure gradient, Morris viscous term and pair forces in the number-density form (N2, N5,
//! T2):
//!
//! `m_i dv_i/dt = -sum_j (p_i/n_i^2 + p_j/n_j^2) grad_i W_ij
//!                + sum_j 2 mu_ij (x_ij . grad_i W_ij) / (n_i n_j (r_ij^2 + eta^2)) v_ij
//!                + sum_j F_ij + m_i g`,
//! `eta^2 = 0.01 h^2`, the viscous term divided by the operator's lattice consistency factor
//! (`physics::lattice_laplacian_factor`) so it is exact on the lattice. Wall neighbours carry
//! their extrapolated pressure, number density and velocity. The factor 2 mu is pinned by the
//! slit test; between phases `mu_ij` is the harmonic mean, which keeps the shear stress
//! continuous across a flat interface. `F_ij` is the pairwise force
//! (`physics::pairforce`), present only in two-phase runs: [`Materials::PAIR_FORCES`] is a
//! constant, so single-phase runs compile to a loop without it.

use crate::kernel::Kernel;
use crate::math::{Domain, Real, Vector};
use crate::neighbors::NeighborList;
use crate::physics::pairforce::{FactorTable, Strengths};
use rayon::prelude::*;

/// Per-particle fields the momentum equation reads, over all particles (fluid then wall).
pub struct Fields<'a, const D: usize> {
    pub positions: &'a [Vector<D>],
    /// Velocity of fluid particles, then the wall velocities.
    pub velocity: &'a [Vector<D>],
    pub pressure: &'a [Real],
    pub number_density: &'a [Real],
}

/// What the particles are made of: mass and viscosity of each fluid particle and, in
/// two-phase runs, the pair forces between materials.
pub trait Materials: Sync {
    /// Whether the pair-force term exists.
    const PAIR_FORCES: bool;
    /// Mass of fluid particle `i` (kg; kg/m in 2D).
    fn mass(&self, i: usize) -> Real;
    /// Dynamic viscosity between fluid particle `i` and particle `j` (fluid or wall; a wall
    /// takes `i`'s) (Pa s).
    fn pair_viscosity(&self, i: usize, j: usize) -> Real;
    /// Pair force on `i` from `j` divided by `x_i - x_j`, for `r2 = |x_i - x_j|^2` (any
    /// particle `j`: fluid or wall).
    fn pair_factor(&self, i: usize, j: usize, r2: Real) -> Real;
    /// Reach of the pair force (0 without one).
    fn pair_cutoff(&self) -> Real;
}

/// One fluid.
pub struct SinglePhase {
    pub mass: Real,
    pub viscosity: Real,
}

impl Materials for SinglePhase {
    const PAIR_FORCES: bool = false;
    #[inline(always)]
    fn mass(&self, _: usize) -> Real {
        self.mass
    }
    #[inline(always)]
    fn pair_viscosity(&self, _: usize, _: usize) -> Real {
        self.viscosity
    }
    #[inline(always)]
    fn pair_factor(&self, _: usize, _: usize, _: Real) -> Real {
        0.0
    }
    #[inline(always)]
    fn pair_cutoff(&self) -> Real {
        0.0
    }
}

/// Two immiscible fluids (phase 0 and 1 per fluid particle) and a solid (material 2).
pub struct TwoPhase<'a> {
    /// Phase of each fluid particle.
    phase: &'a [u8],
    mass: [Real; 2],
    /// Viscosity between materials `a` and `b` (the harmonic mean across phases; a wall takes
    /// the fluid's), tabulated so the pair loop does no division for it.
    viscosity: [[Real; 3]; 2],
    strengths: Strengths,
    table: &'a FactorTable,
    cutoff: Real,
}

impl<'a> TwoPhase<'a> {
    pub fn new(
        phase: &'a [u8],
        mass: [Real; 2],
        viscosity: [Real; 2],
        strengths: Strengths,
        table: &'a FactorTable,
        cutoff: Real,
    ) -> Self {
        let [a, b] = viscosity;
        let cross = 2.0 * a * b / (a + b);
        Self {
            phase,
            mass,
            viscosity: [[a, cross, a], [cross, b, b]],
            strengths,
            table,
            cutoff,
        }
    }

    #[inline(always)]
    fn material(&self, j: usize) -> usize {
        self.phase.get(j).map_or(2, |&p| p as usize)
    }
}

impl Materials for TwoPhase<'_> {
    const PAIR_FORCES: bool = true;
    #[inline(always)]
    fn mass(&self, i: usize) -> Real {
        self.mass[self.phase[i] as usize]
    }
    #[inline(always)]
    fn pair_viscosity(&self, i: usize, j: usize) -> Real {
        self.viscosity[self.phase[i] as usize][self.material(j)]
    }
    #[inline(always)]
    fn pair_factor(&self, i: usize, j: usize, r2: Real) -> Real {
        let s = self.strengths.s[self.material(i)][self.material(j)];
        if s == 0.0 {
            0.0
        } else {
            s * self.table.factor(r2)
        }
    }
    #[inline(always)]
    fn pair_cutoff(&self) -> Real {
        self.cutoff
    }
}

/// Acceleration of each fluid particle `0..accel.len()` (m/s^2).
pub fn accelerations<const D: usize, M: Materials>(
    accel: &mut [Vector<D>],
    f: &Fields<'_, D>,
    materials: &M,
    neighbors: &NeighborList,
    kernel: &Kernel,
    domain: &Domain<D>,
    laplacian_factor: Real,
    body_acceleration: &Vector<D>,
) {
    let support2 = kernel.support * kernel.support;
    // The pair force may reach beyond the kernel (its cutoff is set by how finely the
    // particles sample its repulsive core, not by the kernel).
    let reach2 = support2.max(materials.pair_cutoff().powi(2));
    let eta2 = 0.01 * kernel.h * kernel.h;
    accel.par_iter_mut().enumerate().for_each(|(i, a)| {
        let xi = f.positions[i];
        let vi = f.velocity[i];
        let ni = f.number_density[i];
        let pi_n2 = f.pressure[i] / (ni * ni);
        let mut sum = Vector::<D>::zeros();
        for &j in neighbors.of(i) {
            let j = j as usize;
            let d = domain.min_image(xi - f.positions[j]);
            let r2 = d.norm_squared();
            if r2 >= reach2 || r2 == 0.0 {
                continue;
            }
            let mut radial = 0.0;
            if M::PAIR_FORCES {
                radial += materials.pair_factor(i, j, r2);
                if r2 >= support2 {
                    sum += radial * d;
                    continue;
                }
            }
            let r = r2.sqrt();
            let dw = kernel.dw_dr(r);
            let nj = f.number_density[j];
            let mu_ij = materials.pair_viscosity(i, j);
            radial -= (pi_n2 + f.pressure[j] / (nj * nj)) * dw / r;
            let visc = 2.0 * mu_ij / laplacian_factor * r * dw / (ni * nj * (r2 + eta2));
            sum += radial * d + visc * (vi - f.velocity[j]);
        }
        *a = sum / materials.mass(i) + body_acceleration;
    });
}
