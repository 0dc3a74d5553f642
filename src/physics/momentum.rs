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
use crate::neighbors::{HalfList, Symmetry};
use crate::physics::pairforce::{FactorTable, Strengths};
use rayon::prelude::*;

/// Per-particle fields the momentum equation reads, over all particles (fluid then wall).
pub struct Fields<'a, const D: usize> {
    pub positions: &'a [Vector<D>],
    /// Velocity of fluid particles, then the wall velocities.
    pub velocity: &'a [Vector<D>],
    /// `p / n^2` (Pa m^(2D)).
    pub pressure_over_n2: &'a [Real],
    /// `1 / n` (m^D).
    pub inverse_number_density: &'a [Real],
}

/// `p / n^2` and `1 / n` of each particle, the per-particle factors of the pair terms
/// (computed once per particle, so the pair loop does one division, not three).
pub fn pair_factors(
    pressure: &[Real],
    number_density: &[Real],
    pressure_over_n2: &mut Vec<Real>,
    inverse_number_density: &mut Vec<Real>,
) {
    pressure_over_n2.resize(pressure.len(), 0.0);
    inverse_number_density.resize(pressure.len(), 0.0);
    let out = pressure_over_n2.par_iter_mut().zip(inverse_number_density);
    out.zip(pressure.par_iter().zip(number_density))
        .for_each(|((pn2, inv), (p, n))| {
            *inv = 1.0 / n;
            *pn2 = p * *inv * *inv;
        });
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

/// Acceleration of each fluid particle `0..accel.len()` (m/s^2). `kernel_gradients`, when
/// given, holds each pair's `(dW/dr)/r` at the current positions (from the continuity sweep),
/// so it is not evaluated again. `far` holds the pairs beyond the kernel support within the
/// pair-force cutoff (two-phase runs) and a buffer for their force sums.
#[allow(clippy::too_many_arguments)]
pub fn accelerations<const D: usize, M: Materials>(
    accel: &mut [Vector<D>],
    scratch: &mut Vec<Vector<D>>,
    kernel_gradients: Option<&[Real]>,
    far: Option<(&HalfList, &mut Vec<Vector<D>>)>,
    f: &Fields<'_, D>,
    materials: &M,
    neighbors: &HalfList,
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
    let visc_scale = 2.0 / laplacian_factor;
    // Force on i from j; every term is antisymmetric in the pair.
    let term = |i: usize, j: usize, known_dw_r: Option<Real>| {
        if !M::PAIR_FORCES && known_dw_r == Some(0.0) {
            return None;
        }
        let d = domain.min_image(f.positions[i] - f.positions[j]);
        let r2 = d.norm_squared();
        if r2 >= reach2 || r2 == 0.0 {
            return None;
        }
        let mut radial = 0.0;
        if M::PAIR_FORCES {
            radial += materials.pair_factor(i, j, r2);
            if r2 >= support2 {
                return Some(radial * d);
            }
        }
        let dw_r = known_dw_r.unwrap_or_else(|| kernel.dw_dr_over_r(r2.sqrt()));
        radial -= (f.pressure_over_n2[i] + f.pressure_over_n2[j]) * dw_r;
        let inv_nn = f.inverse_number_density[i] * f.inverse_number_density[j];
        let visc = visc_scale * materials.pair_viscosity(i, j) * r2 * dw_r * inv_nn / (r2 + eta2);
        Some(radial * d + visc * (f.velocity[i] - f.velocity[j]))
    };
    let anti = Symmetry::Antisymmetric;
    // Pair forces alone beyond the support.
    let far_sums: &[Vector<D>] = match far {
        Some((list, sums)) if M::PAIR_FORCES => {
            let cutoff2 = materials.pair_cutoff().powi(2);
            sums.resize(list.n_fluid(), Vector::<D>::zeros());
            let far_term = |i: usize, j: usize| {
                let d = domain.min_image(f.positions[i] - f.positions[j]);
                let r2 = d.norm_squared();
                (r2 < cutoff2).then(|| materials.pair_factor(i, j, r2) * d)
            };
            list.sum(scratch, sums, anti, far_term);
            sums
        }
        _ => &[],
    };
    let finish = |i: usize, a: &mut Vector<D>| {
        if let Some(far) = far_sums.get(i) {
            *a += far;
        }
        *a = *a / materials.mass(i) + body_acceleration;
    };
    match kernel_gradients {
        Some(g) => {
            let term = |i, j, &dw_r: &Real| term(i, j, Some(dw_r));
            neighbors.sum_replayed(scratch, accel, anti, g, term, finish)
        }
        None => neighbors.sum_then(scratch, accel, anti, |i, j| term(i, j, None), finish),
    }
}
