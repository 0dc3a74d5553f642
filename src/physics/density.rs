//! Summation number density `n_i = W(0) + sum_j W(r_ij)` over fluid and wall neighbours.

use crate::kernel::Kernel;
use crate::math::{Domain, Real, Vector};
use crate::neighbors::NeighborList;
use rayon::prelude::*;

/// Number density of the query particles `0..out.len()` (1/m^D).
pub fn number_density<const D: usize>(
    out: &mut [Real],
    positions: &[Vector<D>],
    neighbors: &NeighborList,
    kernel: &Kernel,
    domain: &Domain<D>,
) {
    let w0 = kernel.w(0.0);
    let r2max = kernel.support * kernel.support;
    out.par_iter_mut().enumerate().for_each(|(i, n)| {
        let xi = positions[i];
        let mut sum = w0;
        for &j in neighbors.of(i) {
            let r2 = domain.min_image(xi - positions[j as usize]).norm_squared();
            if r2 < r2max {
                sum += kernel.w(r2.sqrt());
            }
        }
        *n = sum;
    });
}

/// Continuity equation in number-density form: `dn_i/dt = sum_j (v_i - v_j) . grad_i W_ij`,
/// with wall neighbours at their prescribed (zero) velocity. Unlike summation, it is blind to
/// how the particles happen to be arranged, so a relaxed, slightly irregular wall layer does
/// not create spurious pressure. `velocity` covers fluid particles only.
pub fn continuity_rate<const D: usize>(
    out: &mut [Real],
    positions: &[Vector<D>],
    velocity: &[Vector<D>],
    neighbors: &NeighborList,
    kernel: &Kernel,
    domain: &Domain<D>,
) {
    let r2max = kernel.support * kernel.support;
    let n_fluid = velocity.len();
    out.par_iter_mut().enumerate().for_each(|(i, rate)| {
        let xi = positions[i];
        let vi = velocity[i];
        let mut sum = 0.0;
        for &j in neighbors.of(i) {
            let j = j as usize;
            let d = domain.min_image(xi - positions[j]);
            let r2 = d.norm_squared();
            if r2 < r2max && r2 > 0.0 {
                let r = r2.sqrt();
                let vj = if j < n_fluid {
                    velocity[j]
                } else {
                    Vector::<D>::zeros()
                };
                sum += (vi - vj).dot(&d) * kernel.dw_dr(r) / r;
            }
        }
        *rate = sum;
    });
}

/// Particle shifting (Lind et al. 2012, in the Fickian form): `dx_i = -beta h^2 grad C_i`,
/// `grad C_i = sum_j V_j grad_i W_ij`, pushing each fluid particle down the gradient of the
/// kernel particle concentration (wall particles included, so walls repel). It keeps the
/// distribution uniform as particles stream past obstacles; on a perfect lattice it is zero.
/// Each shift is capped at `max_step` (m).
pub fn shifting<const D: usize>(
    out: &mut [Vector<D>],
    positions: &[Vector<D>],
    neighbors: &NeighborList,
    kernel: &Kernel,
    domain: &Domain<D>,
    volume: Real,
    beta: Real,
    max_step: Real,
) {
    let r2max = kernel.support * kernel.support;
    let scale = beta * kernel.h * kernel.h * volume;
    out.par_iter_mut().enumerate().for_each(|(i, dx)| {
        let xi = positions[i];
        let mut grad = Vector::<D>::zeros();
        for &j in neighbors.of(i) {
            let d = domain.min_image(xi - positions[j as usize]);
            let r2 = d.norm_squared();
            if r2 < r2max && r2 > 0.0 {
                let r = r2.sqrt();
                grad += (kernel.dw_dr(r) / r) * d;
            }
        }
        let mut step = -scale * grad;
        let len = step.norm();
        if len > max_step {
            step *= max_step / len;
        }
        *dx = step;
    });
}
