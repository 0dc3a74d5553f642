//! A particle scene: what `porekit mesh` produces and every later stage reads.
//!
//! Plain data, no file format: `io::scene` maps it to and from HDF5.

use crate::kernel::KernelKind;
use crate::math::{Domain, Real};
use crate::particles::ParticleSet;
use serde::{Deserialize, Serialize};

/// Scene file format version written by this build.
pub const SCENE_VERSION: u32 = 1;

#[derive(Clone, Debug)]
pub struct Scene<const D: usize> {
    pub particles: ParticleSet<D>,
    /// The simulation box (image extent plus buffers). Periodic along the flow axis always;
    /// lateral walls, if any, lie outside it.
    pub domain: Domain<D>,
    /// Particle spacing (m).
    pub spacing: Real,
    /// Smoothing length (m).
    pub smoothing_length: Real,
    pub kernel: KernelKind,
    /// Voxel size (m) for image input.
    pub voxel_size: Option<Real>,
    /// Porosity of the source geometry within the domain (buffers count as pore).
    pub porosity: Real,
    /// Flow axis the scene was built for (0 = x).
    pub flow_axis: usize,
    /// Pure-fluid layers at both flow-axis ends.
    pub buffer_layers: usize,
    /// What the scene was made from, with the parameters used, as TOML text.
    pub source: String,
    /// Quality and bookkeeping of the meshing run.
    pub report: MeshReport,
}

/// Measured quality of `porekit mesh` (stored as scene attributes).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MeshReport {
    pub relaxation_iterations: usize,
    /// Final relaxation residual: RMS particle step of the last iteration (spacings).
    pub relaxation_residual: Real,
    /// std/mean of the kernel number density of fluid particles near walls.
    pub wall_number_density_spread: Real,
    /// First solid layer (solid within one spacing of the zero level set): max and mean of
    /// |depth - spacing/2|, in spacings (0 when the layer sits exactly half a spacing deep).
    pub first_layer_max_offset: Real,
    pub first_layer_mean_offset: Real,
    pub solid_dropped: usize,
    pub fluid_removed_unconnected: usize,
    /// Pore volume removed as unconnected (m^D).
    pub volume_removed_unconnected: Real,
    /// Porosity of the connected pore space within the domain.
    pub connected_porosity: Real,
}
