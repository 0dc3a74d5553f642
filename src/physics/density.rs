//! Summation number density `n_i = W(0) + sum_j W(r_ij)` over fluid and wall neighbours.

use crate::kernel::Kernel;
use crate::math::{Domain, Real, Vector};
use crate::neighbors::NeighborList;
use rayon::prelude::*;

/// Number density of the query particles `0..out.len()` (1/m^D).
pub fn number_density<const D: usize>(out: &mut [Real], positions: &[Vector<D>], neighbors: &NeighborList, kernel: &Kernel, domain: &Domain<D>) {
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
