//! SPH terms in the particle-number-density form (Tartakovsky & Meakin; the grain-scale SPH
//! and drainage/imbibition papers, docs/references.md):
//! `rho_i = m n_i`, `n_i = sum_j W_ij`. One file per term; each is a gather loop that
//! writes only its own particle's slot.

pub mod adhesion;
pub mod density;
pub mod eos;
pub mod fluid;
pub mod momentum;
pub mod pairforce;
pub mod wall;

pub use fluid::Fluid;

use crate::kernel::{Kernel, KernelKind, R2Table};
use crate::math::Real;

/// Regulariser of the Morris viscous term, `eta^2 = 0.01 h^2` (m^2).
pub fn viscous_eta2(h: Real) -> Real {
    0.01 * h * h
}

/// Intervals of the pair-kernel table: 64 KB, and within 1.2e-5 of the closed form
/// (`kernel::tests`).
const PAIR_KERNEL_INTERVALS: usize = 2048;

/// The kernel factors of the pair terms as functions of `r2 = |x_i - x_j|^2`, tabulated
/// once per run (`kernel::R2Table`): the gradient factor `(dW/dr)/r` and the Morris viscous
/// factor `(dW/dr)/r * r2 / (r2 + eta^2)`; both zero beyond the support.
#[derive(Clone, Debug)]
pub struct PairKernels {
    table: R2Table<2>,
    pub support2: Real,
}

impl PairKernels {
    pub fn new(kernel: &Kernel) -> Self {
        let support2 = kernel.support * kernel.support;
        let eta2 = viscous_eta2(kernel.h);
        let table = R2Table::new(support2, PAIR_KERNEL_INTERVALS, |r2| {
            let dw_r = if r2 > 0.0 {
                kernel.dw_dr_over_r(r2.sqrt())
            } else {
                kernel.dw_dr_over_r(Real::MIN_POSITIVE)
            };
            [dw_r, dw_r * r2 / (r2 + eta2)]
        });
        Self { table, support2 }
    }

    /// `[(dW/dr)/r, viscous factor]` at `r2`.
    #[inline(always)]
    pub fn at(&self, r2: Real) -> [Real; 2] {
        self.table.at(r2)
    }
}

/// Rest number density of a perfect square/cubic lattice of spacing `dx` (1/m^D): the
/// discrete kernel sum, self included (1 % above 1/dx^D for Wendland C2 at h = 1.3 dx,
/// docs/validation.md, *Kernel normalisation and lattice sums*). Used as the EOS reference so a lattice start is at rest.
pub fn lattice_number_density(kind: KernelKind, h: Real, dx: Real, dim: usize) -> Real {
    let k = Kernel::new(kind, h, dim);
    let mut sum = 0.0;
    for_each_lattice_offset(k.support, dx, dim, |r, _| sum += k.w(r));
    sum
}

/// Call `f(r, y)` for every site of a perfect square/cubic lattice of spacing `dx` within
/// `reach` of the origin (origin included), with `y` the site's second coordinate.
fn for_each_lattice_offset(reach: Real, dx: Real, dim: usize, mut f: impl FnMut(Real, Real)) {
    let m = (reach / dx).ceil() as i64;
    for i in -m..=m {
        for j in -m..=m {
            let zs = if dim == 3 { -m..=m } else { 0..=0 };
            for l in zs {
                f(
                    dx * ((i * i + j * j + l * l) as Real).sqrt(),
                    j as Real * dx,
                );
            }
        }
    }
}

/// Lattice consistency of the Morris viscous operator: the discrete Laplacian of `y^2/2` on a
/// perfect lattice with `V_j = 1/n0` (exactly 1 for an exact operator). For Wendland C2 at
/// h = 1.3 dx it is 0.953 (truncation of the kernel sum plus the `eta^2 = 0.01 h^2`
/// regulariser), which would make the fluid 4.7 % too mobile; the viscous term divides by it.
pub fn lattice_laplacian_factor(kind: KernelKind, h: Real, dx: Real, dim: usize) -> Real {
    let k = Kernel::new(kind, h, dim);
    let n0 = lattice_number_density(kind, h, dx, dim);
    let eta2 = viscous_eta2(h);
    let mut sum = 0.0;
    for_each_lattice_offset(k.support, dx, dim, |r, y| {
        if r > 0.0 {
            sum -= y * y * k.dw_dr(r) * r / (r * r + eta2);
        }
    });
    sum / n0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lattice_density_matches_table() {
        // Lattice-sum table: Wendland C2 2D at h/dx = 1.3 sums to 1.0105 / dx^2.
        let n = lattice_number_density(KernelKind::WendlandC2, 0.65, 0.5, 2);
        assert!((n * 0.25 - 1.0105).abs() < 1e-4, "{}", n * 0.25);
    }

    #[test]
    fn laplacian_factor_is_near_one_and_scale_free() {
        let a = lattice_laplacian_factor(KernelKind::WendlandC2, 1.3, 1.0, 2);
        let b = lattice_laplacian_factor(KernelKind::WendlandC2, 0.65, 0.5, 2);
        assert!(
            (a - 0.9527).abs() < 1e-3 && (a - b).abs() < 1e-12,
            "{a} {b}"
        );
        let q = lattice_laplacian_factor(KernelKind::Quintic, 1.0, 1.0, 3);
        assert!((q - 1.0).abs() < 0.02, "{q}");
    }
}
