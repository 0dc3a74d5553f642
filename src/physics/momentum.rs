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
use crate::physics::adhesion::Adhesion;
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
pub trait Materials<const D: usize>: Sync {
    /// Whether the pair-force term exists.
    const PAIR_FORCES: bool;
    /// Mass of fluid particle `i` (kg; kg/m in 2D).
    fn mass(&self, i: usize) -> Real;
    /// Dynamic viscosity between fluid particle `i` and particle `j` (fluid or wall; a wall
    /// takes `i`'s) (Pa s).
    fn pair_viscosity(&self, i: usize, j: usize) -> Real;
    /// Strength of the pair force between fluid particle `i` and particle `j` (fluid or
    /// wall) beyond the repulsive core; 0 for like pairs and walls (which act through
    /// [`Materials::wall_force`]).
    fn pair_strength(&self, i: usize, j: usize) -> Real;
    /// Square of the core radius and the strength every pair adds within it
    /// (`physics::pairforce::Strengths::core`).
    fn core(&self) -> (Real, Real);
    /// Pair force per unit strength divided by `x_i - x_j`, for `r2 = |x_i - x_j|^2`.
    fn pair_profile(&self, r2: Real) -> Real;
    /// Reach of the pair force (0 without one).
    fn pair_cutoff(&self) -> Real;
    /// Pair force of all the walls on fluid particle `i` at `x` (the walls are left out of
    /// [`Materials::pair_strength`]).
    fn wall_force(&self, i: usize, x: &Vector<D>, domain: &Domain<D>) -> Vector<D>;
}

/// One fluid.
pub struct SinglePhase {
    pub mass: Real,
    pub viscosity: Real,
}

impl<const D: usize> Materials<D> for SinglePhase {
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
    fn pair_strength(&self, _: usize, _: usize) -> Real {
        0.0
    }
    #[inline(always)]
    fn core(&self) -> (Real, Real) {
        (0.0, 0.0)
    }
    #[inline(always)]
    fn pair_profile(&self, _: Real) -> Real {
        0.0
    }
    #[inline(always)]
    fn pair_cutoff(&self) -> Real {
        0.0
    }
    #[inline(always)]
    fn wall_force(&self, _: usize, _: &Vector<D>, _: &Domain<D>) -> Vector<D> {
        Vector::<D>::zeros()
    }
}

/// Two immiscible fluids (phase 0 and 1 per fluid particle) and a solid (material 2).
pub struct TwoPhase<'a, const D: usize> {
    /// Material of each particle: its phase, 2 for walls.
    phase: &'a [u8],
    mass: [Real; 2],
    /// Viscosity between materials `a` and `b` (the harmonic mean across phases; a wall takes
    /// the fluid's), tabulated so the pair loop does no division for it.
    viscosity: [[Real; 3]; 2],
    /// Strengths between particles in the pair loops beyond the core: the fluid pairs';
    /// walls act through `adhesion`.
    strengths: [[Real; 3]; 2],
    /// Square of the core radius and the strength every pair adds within it.
    core: (Real, Real),
    /// Strength of the walls on each phase.
    wall_strength: [Real; 2],
    table: &'a FactorTable,
    cutoff: Real,
    /// The walls' pair force per unit strength (`None` when no wall attracts).
    adhesion: Option<&'a Adhesion<D>>,
}

impl<'a, const D: usize> TwoPhase<'a, D> {
    pub fn new(
        phase: &'a [u8],
        mass: [Real; 2],
        viscosity: [Real; 2],
        strengths: Strengths,
        table: &'a FactorTable,
        core_radius: Real,
        cutoff: Real,
        adhesion: Option<&'a Adhesion<D>>,
    ) -> Self {
        let [a, b] = viscosity;
        let cross = 2.0 * a * b / (a + b);
        let s = strengths.s;
        Self {
            phase,
            mass,
            viscosity: [[a, cross, a], [cross, b, b]],
            strengths: [[s[0][0], s[0][1], 0.0], [s[1][0], s[1][1], 0.0]],
            wall_strength: [s[0][2], s[1][2]],
            core: (core_radius * core_radius, strengths.core),
            table,
            cutoff,
            adhesion,
        }
    }
}

impl<const D: usize> Materials<D> for TwoPhase<'_, D> {
    const PAIR_FORCES: bool = true;
    #[inline(always)]
    fn mass(&self, i: usize) -> Real {
        self.mass[self.phase[i] as usize]
    }
    #[inline(always)]
    fn pair_viscosity(&self, i: usize, j: usize) -> Real {
        self.viscosity[self.phase[i] as usize][self.phase[j] as usize]
    }
    #[inline(always)]
    fn pair_strength(&self, i: usize, j: usize) -> Real {
        self.strengths[self.phase[i] as usize][self.phase[j] as usize]
    }
    #[inline(always)]
    fn pair_profile(&self, r2: Real) -> Real {
        self.table.factor(r2)
    }
    #[inline(always)]
    fn core(&self) -> (Real, Real) {
        self.core
    }
    #[inline(always)]
    fn pair_cutoff(&self) -> Real {
        self.cutoff
    }
    #[inline(always)]
    fn wall_force(&self, i: usize, x: &Vector<D>, domain: &Domain<D>) -> Vector<D> {
        self.adhesion.map_or(Vector::<D>::zeros(), |field| {
            self.wall_strength[self.phase[i] as usize] * field.at(i, x, domain)
        })
    }
}

/// Acceleration of each fluid particle `0..accel.len()` (m/s^2). `kernel_gradients`, when
/// given, holds each pair's `(dW/dr)/r` at the current positions (from the continuity sweep),
/// so it is not evaluated again. `far` holds the pairs beyond the kernel support within the
/// pair-force cutoff (two-phase runs) and a buffer for their force sums.
#[allow(clippy::too_many_arguments)]
pub fn accelerations<const D: usize, M: Materials<D>>(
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
    let (core2, core_strength) = materials.core();
    // Strength of a pair at `r2` beyond the core's: `s` (0 for like pairs and walls).
    let strength = |s: Real, r2: Real| if r2 < core2 { s + core_strength } else { s };
    let visc_scale = 2.0 / laplacian_factor;
    // Force on i from j; every term is antisymmetric in the pair.
    let term = |i: usize, j: usize, known_dw_r: Option<Real>| {
        // 0 in single-phase runs, for like pairs and walls; the core lies within the support.
        let s = materials.pair_strength(i, j);
        if known_dw_r == Some(0.0) && s == 0.0 && core2 <= support2 {
            return None;
        }
        let d = domain.min_image(f.positions[i] - f.positions[j]);
        let r2 = d.norm_squared();
        if r2 >= reach2 || r2 == 0.0 {
            return None;
        }
        let mut radial = 0.0;
        if M::PAIR_FORCES {
            let s = strength(s, r2);
            if s != 0.0 {
                radial = s * materials.pair_profile(r2);
            }
        }
        if r2 >= support2 {
            return (radial != 0.0).then(|| radial * d);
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
                let s = materials.pair_strength(i, j);
                if s == 0.0 && core2 <= support2 {
                    return None;
                }
                let d = domain.min_image(f.positions[i] - f.positions[j]);
                let r2 = d.norm_squared();
                let s = strength(s, r2);
                (r2 < cutoff2 && s != 0.0).then(|| s * materials.pair_profile(r2) * d)
            };
            list.sum(scratch, sums, anti, far_term);
            sums
        }
        _ => &[],
    };
    let finish = |i: usize, a: &mut Vector<D>| {
        if M::PAIR_FORCES {
            *a += materials.wall_force(i, &f.positions[i], domain);
        }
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
