//! The particle set: struct of arrays, fluid particles first, then solid.
//!
//! Kind is an index range, not a per-particle flag checked in hot loops:
//! `0..n_fluid` are fluid, `n_fluid..len()` are the solid particles within kernel reach
//! of the fluid (deeper solid is never stored).

use crate::math::{Real, Vector};

/// Particle kinds as stored in files (`/particles/kind`).
pub const KIND_FLUID: u8 = 0;
pub const KIND_SOLID: u8 = 1;

#[derive(Clone, Debug, Default, PartialEq)]
pub struct ParticleSet<const D: usize> {
    /// Positions (m).
    pub positions: Vec<Vector<D>>,
    /// Number of fluid particles; they occupy `0..n_fluid`.
    pub n_fluid: usize,
    /// Outward unit normal of the solid surface (from solid into pore) at solid particles;
    /// zero at fluid particles.
    pub normals: Vec<Vector<D>>,
    /// Signed distance to the grain surface (m), negative inside solid.
    pub surface_distance: Vec<Real>,
    /// Particle volume (m^D): spacing^D for a lattice start.
    pub volumes: Vec<Real>,
}

impl<const D: usize> ParticleSet<D> {
    pub fn len(&self) -> usize {
        self.positions.len()
    }

    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }

    pub fn n_solid(&self) -> usize {
        self.len() - self.n_fluid
    }

    pub fn fluid(&self) -> std::ops::Range<usize> {
        0..self.n_fluid
    }

    pub fn solid(&self) -> std::ops::Range<usize> {
        self.n_fluid..self.len()
    }

    /// Kind codes in storage order (0 fluid, 1 solid).
    pub fn kinds(&self) -> Vec<u8> {
        let mut k = vec![KIND_FLUID; self.n_fluid];
        k.resize(self.len(), KIND_SOLID);
        k
    }

    /// Build from fluid and solid parts (fluid first).
    pub fn from_parts(
        fluid: Vec<Vector<D>>,
        solid: Vec<Vector<D>>,
        solid_normals: Vec<Vector<D>>,
        surface_distance: Vec<Real>,
        volume: Real,
    ) -> Self {
        assert_eq!(solid.len(), solid_normals.len());
        let n_fluid = fluid.len();
        let mut positions = fluid;
        positions.extend(solid);
        let mut normals = vec![Vector::<D>::zeros(); n_fluid];
        normals.extend(solid_normals);
        assert_eq!(surface_distance.len(), positions.len());
        let n = positions.len();
        Self {
            positions,
            n_fluid,
            normals,
            surface_distance,
            volumes: vec![volume; n],
        }
    }

    /// Keep only the particles for which `keep[i]` is true, preserving order (and so the
    /// fluid-first layout).
    pub fn retain(&mut self, keep: &[bool]) {
        assert_eq!(keep.len(), self.len());
        let n_fluid = keep[..self.n_fluid].iter().filter(|&&k| k).count();
        let mut it = keep.iter();
        self.positions.retain(|_| *it.next().unwrap());
        let mut it = keep.iter();
        self.normals.retain(|_| *it.next().unwrap());
        let mut it = keep.iter();
        self.surface_distance.retain(|_| *it.next().unwrap());
        let mut it = keep.iter();
        self.volumes.retain(|_| *it.next().unwrap());
        self.n_fluid = n_fluid;
    }
}
