//! Pressure gradient and Morris viscous term in the number-density form (N2, N5):
//!
//! `m dv_i/dt = -sum_j (p_i/n_i^2 + p_j/n_j^2) grad_i W_ij
//!              + sum_j 2 mu (x_ij . grad_i W_ij) / (n_i n_j (r_ij^2 + eta^2)) v_ij + m g`,
//! `eta^2 = 0.01 h^2`, divided by the operator's lattice consistency factor
//! (`physics::lattice_laplacian_factor`) so it is exact on the lattice. Wall neighbours carry their extrapolated pressure, number density
//! and velocity. The factor 2 mu (= mu_i + mu_j) is pinned by the slit test.

use crate::kernel::Kernel;
use crate::math::{Domain, Real, Vector};
use crate::neighbors::NeighborList;
use rayon::prelude::*;

/// Per-particle fields the momentum equation reads, over all particles (fluid then wall).
pub struct Fields<'a, const D: usize> {
    pub positions: &'a [Vector<D>],
    /// Velocity of fluid particles, then the wall velocities.
    pub velocity: &'a [Vector<D>],
    pub pressure: &'a [Real],
    pub number_density: &'a [Real],
}

/// Acceleration of each fluid particle `0..accel.len()` (m/s^2).
pub fn accelerations<const D: usize>(
    accel: &mut [Vector<D>],
    f: &Fields<'_, D>,
    neighbors: &NeighborList,
    kernel: &Kernel,
    domain: &Domain<D>,
    mass: Real,
    viscosity: Real,
    laplacian_factor: Real,
    body_acceleration: &Vector<D>,
) {
    let r2max = kernel.support * kernel.support;
    let eta2 = 0.01 * kernel.h * kernel.h;
    let inv_m = 1.0 / mass;
    let two_mu = 2.0 * viscosity / laplacian_factor;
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
            if r2 >= r2max || r2 == 0.0 {
                continue;
            }
            let r = r2.sqrt();
            let dw = kernel.dw_dr(r);
            let nj = f.number_density[j];
            let pressure = -(pi_n2 + f.pressure[j] / (nj * nj)) * dw / r;
            let visc = two_mu * r * dw / (ni * nj * (r2 + eta2));
            sum += pressure * d + visc * (vi - f.velocity[j]);
        }
        *a = sum * inv_m + body_acceleration;
    });
}
