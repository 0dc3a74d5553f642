//! A particle scene: what `porekit mesh` produces and every later stage reads.
//!
//! Plain data, no file format: `io::scene` maps it to and from HDF5.

use crate::kernel::KernelKind;
use crate::math::{Domain, Real, Vector};
use crate::particles::ParticleSet;
use crate::units::Units;
use serde::{Deserialize, Serialize};

/// Scene file format version written by this build.
pub const SCENE_VERSION: u32 = 1;

#[derive(Clone, Debug, PartialEq)]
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
    /// The unit system of every length here and of every result computed from the scene
    /// (the doc comments' "m" is the packing's own length unit in a reduced scene).
    pub units: Units,
    /// Quality and bookkeeping of the meshing run.
    pub report: MeshReport,
    /// The voxel grid of the source image; `None`: the scene box at the particle spacing
    /// ([`Scene::voxel_grid`]).
    pub grid: Option<VoxelGrid<D>>,
}

/// A voxel grid in a scene: where results are written one value per voxel so that they
/// overlay the source image (`porekit export --grid`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VoxelGrid<const D: usize> {
    /// Voxels per axis.
    pub dims: [usize; D],
    /// Voxel edge (m).
    pub voxel_size: Real,
    /// Lower corner of voxel 0 in scene coordinates (m); an image starts after the inlet
    /// buffer.
    pub origin: Vector<D>,
    /// Lower corner of voxel 0 in the coordinates of the source image (m): the crop offset
    /// times the voxel size, zero without a crop.
    pub image_origin: Vector<D>,
}

impl<const D: usize> VoxelGrid<D> {
    /// Number of voxels.
    pub fn len(&self) -> usize {
        self.dims.iter().product()
    }

    /// True when the grid has no voxels.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The box `domain` in cubes of edge `spacing` (a partial last voxel rounds to the
    /// nearer count), starting at its lower corner.
    pub fn covering(domain: &Domain<D>, spacing: Real) -> Self {
        let lengths = domain.lengths();
        Self {
            dims: std::array::from_fn(|a| ((lengths[a] / spacing).round() as usize).max(1)),
            voxel_size: spacing,
            origin: domain.min,
            image_origin: domain.min,
        }
    }

    /// Positive dims and voxel size, finite corners; the error names the attribute.
    pub fn check(&self) -> Result<(), String> {
        if self.dims.contains(&0) {
            return Err(format!(
                "attribute `grid_dims` = {:?} must be positive",
                self.dims
            ));
        }
        if !(self.voxel_size.is_finite() && self.voxel_size > 0.0) {
            return Err(format!(
                "attribute `grid_voxel_size` = {:e} must be finite and positive",
                self.voxel_size
            ));
        }
        if !(self.origin.iter().chain(self.image_origin.iter())).all(|v| v.is_finite()) {
            return Err("attributes `grid_origin`/`grid_image_origin` must be finite".into());
        }
        Ok(())
    }
}

impl<const D: usize> Scene<D> {
    /// The grid results are written on: the source image's, else the scene box at the
    /// particle spacing.
    pub fn voxel_grid(&self) -> VoxelGrid<D> {
        self.grid
            .unwrap_or_else(|| VoxelGrid::covering(&self.domain, self.spacing))
    }

    /// Every value a run relies on, checked before any work: a finite box with positive
    /// edges, a positive spacing, a smoothing length in `(0.5, 3]` spacings (the range
    /// `porekit mesh` writes) whose kernel fits twice into every periodic edge, a porosity in
    /// `[0, 1]`, finite positions with the fluid inside the box, positive volumes. The error
    /// names the attribute or dataset and the value.
    pub fn check(&self) -> Result<(), String> {
        let (min, max) = (self.domain.min, self.domain.max);
        for a in 0..D {
            if !(min[a].is_finite() && max[a].is_finite() && max[a] > min[a]) {
                return Err(format!(
                    "attributes `domain_min`/`domain_max` on axis {a} are {:e}/{:e}: a finite box with max > min is needed",
                    min[a], max[a]
                ));
            }
        }
        let dx = self.spacing;
        if !(dx.is_finite() && dx > 0.0) {
            return Err(format!(
                "attribute `spacing` = {dx:e} must be finite and positive"
            ));
        }
        let ratio = self.smoothing_length / dx;
        if !(ratio > 0.5 && ratio <= 3.0) {
            return Err(format!(
                "attribute `smoothing_length` = {:e} m is {ratio} spacings; (0.5, 3] spacings expected",
                self.smoothing_length
            ));
        }
        let support = crate::kernel::Kernel::new(self.kernel, self.smoothing_length, D).support;
        for a in (0..D).filter(|&a| self.domain.periodic[a]) {
            let edge = max[a] - min[a];
            if edge < 2.0 * support {
                return Err(format!(
                    "periodic edge {edge:e} m on axis {a} is shorter than twice the kernel support {support:e} m"
                ));
            }
        }
        if !(0.0..=1.0).contains(&self.porosity) {
            return Err(format!(
                "attribute `porosity` = {} must lie in [0, 1]",
                self.porosity
            ));
        }
        let p = &self.particles;
        let slack = dx;
        for (i, x) in p.positions.iter().enumerate() {
            let inside = (0..D).all(|a| x[a] >= min[a] - slack && x[a] <= max[a] + slack);
            if !x.iter().all(|v| v.is_finite()) || (i < p.n_fluid && !inside) {
                return Err(format!(
                    "dataset `/particles/position` of {} particle {i} is {:?}: positions must be finite, fluid inside the box",
                    if i < p.n_fluid { "fluid" } else { "solid" },
                    x.as_slice()
                ));
            }
        }
        if let Some(i) = p.volumes.iter().position(|v| !(v.is_finite() && *v > 0.0)) {
            return Err(format!(
                "dataset `/particles/volume` of particle {i} is {:e}: volumes must be finite and positive",
                p.volumes[i]
            ));
        }
        if let Some(grid) = &self.grid {
            grid.check()?;
        }
        Ok(())
    }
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
