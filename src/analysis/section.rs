//! The part of the domain between the flow-axis buffers, over which relative permeabilities
//! are measured, and the superficial velocities and saturations over it.

use crate::math::{Real, Vector};
use crate::scene::Scene;

/// The part of the domain between the flow-axis buffers (the whole domain without buffers).
#[derive(Clone, Copy, Debug)]
pub struct Section {
    pub axis: usize,
    pub lo: Real,
    pub hi: Real,
    /// Section volume (m^D).
    pub volume: Real,
}

impl Section {
    pub fn of<const D: usize>(scene: &Scene<D>) -> Self {
        let axis = scene.flow_axis;
        let b = scene.buffer_layers as Real * scene.spacing;
        let d = &scene.domain;
        let (lo, hi) = (d.min[axis] + b, d.max[axis] - b);
        Self {
            axis,
            lo,
            hi,
            volume: d.volume() * (hi - lo) / (d.max[axis] - d.min[axis]),
        }
    }

    #[inline]
    pub fn contains<const D: usize>(&self, x: &Vector<D>) -> bool {
        x[self.axis] >= self.lo && x[self.axis] < self.hi
    }

    /// Superficial velocity along the axis over the section (m/s) of the fluid particles at
    /// `positions` with `velocity`, each of volume `particle_volume` (m^D).
    pub fn flux<const D: usize>(
        &self,
        positions: &[Vector<D>],
        velocity: &[Vector<D>],
        particle_volume: Real,
    ) -> Real {
        self.flux_of(positions, velocity, particle_volume, |_| true)
    }

    /// [`Section::flux`] of the particles of `phase` (`phases[i]` for particle `i`).
    pub fn phase_flux<const D: usize>(
        &self,
        positions: &[Vector<D>],
        velocity: &[Vector<D>],
        particle_volume: Real,
        phases: &[u8],
        phase: u8,
    ) -> Real {
        self.flux_of(positions, velocity, particle_volume, |i| phases[i] == phase)
    }

    fn flux_of<const D: usize>(
        &self,
        positions: &[Vector<D>],
        velocity: &[Vector<D>],
        particle_volume: Real,
        counted: impl Fn(usize) -> bool,
    ) -> Real {
        let sum: Real = (0..positions.len())
            .filter(|&i| self.contains(&positions[i]) && counted(i))
            .map(|i| velocity[i][self.axis])
            .sum();
        sum * particle_volume / self.volume
    }

    /// Pore volume of the section (m^D): the fluid particles at `positions` inside it, each
    /// of volume `particle_volume` (m^D).
    pub fn pore_volume<const D: usize>(
        &self,
        positions: &[Vector<D>],
        particle_volume: Real,
    ) -> Real {
        positions.iter().filter(|x| self.contains(x)).count() as Real * particle_volume
    }

    /// Fraction of the fluid particles at `positions` in the section that are of `phase`.
    pub fn saturation<const D: usize>(
        &self,
        positions: &[Vector<D>],
        phases: &[u8],
        phase: u8,
    ) -> Real {
        let (mut n, mut total) = (0usize, 0usize);
        for (x, &p) in positions.iter().zip(phases) {
            if self.contains(x) {
                total += 1;
                n += usize::from(p == phase);
            }
        }
        n as Real / total.max(1) as Real
    }
}
