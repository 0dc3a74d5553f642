//! Level-set particle relaxation, after the SPHinXsys library (Zhu, Zhang & Hu 2021) and the
//! imbibition paper of Liu, Zhang & Sun (docs/references.md).
//!
//! Fluid and solid particles are relaxed together, so the union fills space and needs no
//! free-surface correction: each moving particle feels the zero-order consistency residue
//! `a_i = -2 sum_j V_j W'(r_ij) e_ij`, which pushes crowded particles apart, and is then
//! bounded by the level set: fluid stays at least half a spacing on the pore side of the
//! zero level, solid at least half a spacing on the solid side. Only a band around the
//! surface moves; the lattice interior is already uniform and is frozen.

use crate::geometry::LevelSet;
use crate::kernel::Kernel;
use crate::math::{Domain, Real, Vector};
use crate::neighbors::{CellList, NeighborError};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// How far (in spacings) a relaxed particle is kept from the zero level set, on its own side:
/// half a spacing, the surface lying midway between the fluid and solid lattices.
const SURFACE_MARGIN: Real = 0.5;

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RelaxParams {
    /// Iteration cap.
    pub max_iterations: usize,
    /// Stop when the RMS displacement per iteration falls below this (in spacings).
    pub tolerance: Real,
    /// Half-width of the relaxed band around the zero level set, in spacings.
    pub band: Real,
}

impl Default for RelaxParams {
    fn default() -> Self {
        Self {
            max_iterations: 200,
            tolerance: 2e-3,
            band: 2.0,
        }
    }
}

pub struct Relaxed {
    pub iterations: usize,
    /// Final RMS displacement per iteration (spacings).
    pub residual: Real,
}

/// Relax `positions` (fluid in `0..n_fluid`, then solid) in place.
pub fn relax<const D: usize>(
    positions: &mut [Vector<D>],
    n_fluid: usize,
    geometry: &dyn LevelSet<D>,
    domain: &Domain<D>,
    kernel: &Kernel,
    dx: Real,
    params: &RelaxParams,
) -> Result<Relaxed, NeighborError> {
    let band = params.band * dx;
    let movable: Vec<usize> = (0..positions.len())
        .into_par_iter()
        .filter(|&i| geometry.distance(&positions[i]).abs() < band)
        .collect();
    crate::debug!(
        "relaxation: {} of {} particles in the band",
        movable.len(),
        positions.len()
    );
    if movable.is_empty() || params.max_iterations == 0 {
        return Ok(Relaxed {
            iterations: 0,
            residual: 0.0,
        });
    }
    let volume = dx.powi(D as i32);
    let half = SURFACE_MARGIN * dx;
    // Below one neighbour's worth of imbalance (1/h) the step shrinks with the residue, so a
    // (nearly) perfect lattice stays put instead of amplifying round-off.
    let a_floor = 1.0 / kernel.h;
    let mut residual = 0.0;
    let mut iterations = 0;
    // Binning is cheap next to the search, so the cell list is rebuilt every iteration and
    // searched directly (materialising neighbour lists would cost more than it saves here).
    for it in 0..params.max_iterations {
        iterations = it + 1;
        let cells = CellList::new(positions, domain, kernel.support)?;
        let pos = &*positions;
        let residue: Vec<Vector<D>> = movable
            .par_iter()
            .map(|&i| {
                let mut a = Vector::<D>::zeros();
                cells.for_each_near(&pos[i], |j, d, r2| {
                    if j != i && r2 > 0.0 {
                        let r = r2.sqrt();
                        a -= (2.0 * volume * kernel.dw_dr(r) / r) * d;
                    }
                });
                a
            })
            .collect();
        let a_max = residue.iter().map(|a| a.norm()).fold(0.0, Real::max);
        let dt2 = 0.0625 * kernel.h / a_max.max(a_floor);
        let moved: Vec<(Vector<D>, Real)> = movable
            .par_iter()
            .zip(&residue)
            .map(|(&i, a)| {
                let old = pos[i];
                let mut x = old + 0.5 * dt2 * a;
                let phi = geometry.distance(&x);
                // Fluid keeps phi >= half, solid keeps phi <= -half.
                let push = if i < n_fluid {
                    (half - phi).max(0.0)
                } else {
                    -(phi + half).max(0.0)
                };
                if push != 0.0 {
                    // On ridges of the distance field (throats narrower than a spacing) the
                    // gradient is weak and the bound cannot be met: leave those particles be.
                    let grad = geometry.gradient(&x);
                    let g = grad.norm();
                    if g > 0.5 {
                        x += push.clamp(-0.25 * dx, 0.25 * dx) * (grad / g);
                    }
                    // A particle the bound cannot place (pits, sheets thinner than a
                    // spacing) keeps its position rather than oscillate.
                    let phi = geometry.distance(&x);
                    let violation = if i < n_fluid { half - phi } else { phi + half };
                    if violation > 0.1 * dx {
                        x = old;
                    }
                }
                let x = domain.wrap(x);
                (x, domain.min_image(x - old).norm_squared())
            })
            .collect();
        let mut sum = 0.0;
        let mut step_max: Real = 0.0;
        for (&i, (x, d2)) in movable.iter().zip(&moved) {
            positions[i] = *x;
            sum += d2;
            step_max = step_max.max(*d2);
        }
        residual = (sum / movable.len() as Real).sqrt() / dx;
        if it % 20 == 0 {
            crate::debug!(
                "relaxation iteration {it}: rms step {residual:.3e} spacings, max step {:.3e}",
                step_max.sqrt() / dx
            );
        }
        if residual < params.tolerance {
            break;
        }
    }
    Ok(Relaxed {
        iterations,
        residual,
    })
}
