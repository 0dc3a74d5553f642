//! A fluid's material constants.

use crate::math::Real;

/// One fluid.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fluid {
    /// kg/m^3
    pub density: Real,
    /// Pa s
    pub viscosity: Real,
}
