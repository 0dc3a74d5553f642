//! Linear weakly compressible equation of state with background pressure:
//! `p = c^2 (rho - rho0) + p_b = c^2 m (n - n0) + p_b`.

use crate::math::Real;

#[derive(Clone, Copy, Debug)]
pub struct LinearEos {
    /// Sound speed (m/s).
    pub sound_speed: Real,
    /// Particle mass (kg; kg/m in 2D): rho0 / n0.
    pub mass: Real,
    /// Rest number density n0 (1/m^D).
    pub rest_number_density: Real,
    /// Background pressure p_b (Pa).
    pub background: Real,
}

impl LinearEos {
    #[inline(always)]
    pub fn pressure(&self, n: Real) -> Real {
        self.sound_speed * self.sound_speed * self.mass * (n - self.rest_number_density)
            + self.background
    }

    /// Number density for a pressure (the inverse, used for wall particles).
    #[inline(always)]
    pub fn number_density(&self, p: Real) -> Real {
        self.rest_number_density
            + (p - self.background) / (self.sound_speed * self.sound_speed * self.mass)
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn inverse_round_trips() {
        let e = super::LinearEos {
            sound_speed: 3.0,
            mass: 0.25,
            rest_number_density: 4.0,
            background: 1.5,
        };
        assert_eq!(e.pressure(4.0), 1.5);
        assert!((e.number_density(e.pressure(4.3)) - 4.3).abs() < 1e-12);
    }
}
