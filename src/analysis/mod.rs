//! Quantities derived from flow fields, as plain numerics: Darcy permeability and its units,
//! the section's fluxes and saturations ([`Section`]), relative permeabilities, their
//! crossing, recovery and range checks ([`relperm`]), particle fields on a voxel grid
//! ([`voxel`]).

pub mod relperm;
mod section;
pub mod voxel;

pub use section::Section;

use crate::math::Real;

/// One millidarcy in m^2.
pub const MILLIDARCY: Real = 9.869_233e-16;

/// Darcy permeability (m^2) of a body-force-driven flow: `k = mu U_D / (rho g)`, with `U_D`
/// the superficial velocity along (or, for a tensor row, across) the drive `g`.
pub fn darcy_permeability(
    viscosity: Real,
    density: Real,
    acceleration: Real,
    darcy_velocity: Real,
) -> Real {
    viscosity * darcy_velocity / (density * acceleration)
}

/// A permeability in m^2 in millidarcy.
pub fn millidarcy(k: Real) -> Real {
    k / MILLIDARCY
}

#[cfg(test)]
mod tests {
    #[test]
    fn permeability_of_a_slit() {
        // Plane Poiseuille flow in an aperture b: U = g b^2 / (12 nu), so k = b^2 / 12.
        let (b, nu, g, rho) = (2.0e-5, 1.0e-6, 3.0, 1000.0);
        let u = g * b * b / (12.0 * nu);
        let k = super::darcy_permeability(nu * rho, rho, g, u);
        assert!((k / (b * b / 12.0) - 1.0).abs() < 1e-12);
    }
}
