//! From a level set to a particle scene: lattice seeding, pore connectivity, level-set
//! relaxation of the near-surface band, and dropping solid beyond kernel reach.

mod connectivity;
mod relax;

pub use relax::RelaxParams;

use crate::geometry::LevelSet;
use crate::kernel::Kernel;
use crate::math::{axis_name, Domain, Real, Vector};
use crate::neighbors::{CellList, NeighborError};
use crate::particles::ParticleSet;
use crate::scene::{MeshReport, Scene};
use rayon::prelude::*;
use std::time::Instant;

/// What `build_particles` needs besides the geometry.
#[derive(Clone, Debug)]
pub struct MeshParams<const D: usize> {
    pub domain: Domain<D>,
    /// Particle spacing (m).
    pub spacing: Real,
    pub kernel: Kernel,
    pub flow_axis: usize,
    pub relax: RelaxParams,
    /// Solid is kept within this distance of the fluid (m; at least the kernel support). The
    /// stage default is the pair-force reach, so one scene serves single-phase flow (which
    /// drops the rest, [`drop_solid_beyond`]) and two-phase runs, whose wall adhesion needs
    /// solid through the whole pair-force range (docs/two-phase.md, *Walls through a field*).
    pub solid_reach: Real,
}

#[derive(Debug, thiserror::Error)]
pub enum MeshError {
    #[error(
        "domain edge {axis} = {length} m is not a whole number of particle spacings ({spacing} m)"
    )]
    NotMultipleOfSpacing {
        axis: char,
        length: Real,
        spacing: Real,
    },
    #[error("the geometry has no pore space inside the domain")]
    NoPore,
    #[error("no pore space connects the two faces normal to the flow axis {axis} (every pore is isolated); nothing can flow")]
    NoConnectedPore { axis: char },
    #[error(transparent)]
    Neighbor(#[from] NeighborError),
}

/// Seconds spent in each part of meshing.
#[derive(Clone, Debug, Default)]
pub struct MeshTimings {
    pub seeding: f64,
    pub connectivity: f64,
    pub relaxation: f64,
    pub trimming: f64,
}

/// The particle scene's content: particles, report, lattice porosity, timings.
pub struct MeshOutput<const D: usize> {
    pub particles: ParticleSet<D>,
    pub report: MeshReport,
    /// Pore fraction of the lattice points inside the domain.
    pub lattice_porosity: Real,
    pub timings: MeshTimings,
}

/// A regular lattice at the particle spacing, cell centred in the domain, extended by
/// `pad` layers beyond the domain along non-periodic axes (where walls go).
struct Lattice<const D: usize> {
    first: [i64; D],
    dims: [usize; D],
    inner: [usize; D],
    origin: Vector<D>,
    spacing: Real,
}

impl<const D: usize> Lattice<D> {
    fn new(domain: &Domain<D>, spacing: Real, pad: usize) -> Result<Self, MeshError> {
        let mut first = [0i64; D];
        let mut dims = [0usize; D];
        let mut inner = [0usize; D];
        for a in 0..D {
            let length = domain.max[a] - domain.min[a];
            let n = (length / spacing).round();
            if (n * spacing - length).abs() > 1e-6 * spacing || n < 1.0 {
                return Err(MeshError::NotMultipleOfSpacing {
                    axis: axis_name(a),
                    length,
                    spacing,
                });
            }
            let p = if domain.periodic[a] { 0 } else { pad };
            first[a] = -(p as i64);
            dims[a] = n as usize + 2 * p;
            inner[a] = n as usize;
        }
        Ok(Self {
            first,
            dims,
            inner,
            origin: domain.min,
            spacing,
        })
    }

    fn len(&self) -> usize {
        self.dims.iter().product()
    }

    /// Lattice coordinates (relative to the domain, may be negative) of flat index `i`.
    fn coords(&self, mut i: usize) -> [i64; D] {
        let mut c = [0i64; D];
        for a in 0..D {
            c[a] = (i % self.dims[a]) as i64 + self.first[a];
            i /= self.dims[a];
        }
        c
    }

    fn position(&self, c: [i64; D]) -> Vector<D> {
        let mut x = self.origin;
        for a in 0..D {
            x[a] += (c[a] as Real + 0.5) * self.spacing;
        }
        x
    }

    fn inside_domain(&self, c: [i64; D]) -> bool {
        (0..D).all(|a| c[a] >= 0 && (c[a] as usize) < self.inner[a])
    }
}

/// Which particles to keep: every fluid particle (the first `n_fluid`) and the solid within
/// `reach` of some fluid particle.
fn near_fluid<const D: usize>(
    positions: &[Vector<D>],
    n_fluid: usize,
    domain: &Domain<D>,
    reach: Real,
) -> Result<Vec<bool>, NeighborError> {
    let fluid_cells = CellList::new(&positions[..n_fluid], domain, reach)?;
    Ok((0..positions.len())
        .into_par_iter()
        .map(|i| {
            let mut near = i < n_fluid;
            if !near {
                fluid_cells.for_each_near(&positions[i], |_, _, _| near = true);
            }
            near
        })
        .collect())
}

/// Drop the solid particles farther than `reach` from every fluid particle (counted in the
/// report): single-phase flow needs only the kernel reach of a scene meshed for two-phase runs.
pub fn drop_solid_beyond<const D: usize>(
    scene: &mut Scene<D>,
    reach: Real,
) -> Result<usize, NeighborError> {
    let p = &scene.particles;
    let keep = near_fluid(&p.positions, p.n_fluid, &scene.domain, reach)?;
    let before = p.len();
    scene.particles.retain(&keep);
    let dropped = before - scene.particles.len();
    scene.report.solid_dropped += dropped;
    Ok(dropped)
}

/// Seed, connect, relax and trim the particles of a scene.
pub fn build_particles<const D: usize>(
    geometry: &dyn LevelSet<D>,
    params: &MeshParams<D>,
) -> Result<MeshOutput<D>, MeshError> {
    let dx = params.spacing;
    let reach = params.kernel.support.max(params.solid_reach);
    let band = params.relax.band * dx;
    // Solid is seeded to the kept reach below the relaxed band, plus one layer.
    let solid_depth = reach + band + dx;
    let pad = (solid_depth / dx).ceil() as usize + 1;
    let mut timings = MeshTimings::default();

    let t = Instant::now();
    let lattice = Lattice::new(&params.domain, dx, pad)?;
    let phi: Vec<Real> = (0..lattice.len())
        .into_par_iter()
        .map(|i| geometry.distance(&lattice.position(lattice.coords(i))))
        .collect();
    let (mut n_inside, mut n_pore) = (0usize, 0usize);
    for (i, &p) in phi.iter().enumerate() {
        if lattice.inside_domain(lattice.coords(i)) {
            n_inside += 1;
            n_pore += (p > 0.0) as usize;
        }
    }
    if n_pore == 0 {
        return Err(MeshError::NoPore);
    }
    timings.seeding += t.elapsed().as_secs_f64();

    let t = Instant::now();
    let pore: Vec<bool> = phi.iter().map(|&p| p > 0.0).collect();
    let connected = connectivity::percolating(
        &pore,
        &lattice.dims,
        &params.domain.periodic,
        params.flow_axis,
    );
    let n_connected = connected.iter().filter(|&&c| c).count();
    if n_connected == 0 {
        return Err(MeshError::NoConnectedPore {
            axis: axis_name(params.flow_axis),
        });
    }
    timings.connectivity = t.elapsed().as_secs_f64();

    let t = Instant::now();
    let mut fluid = Vec::with_capacity(n_connected);
    let mut solid = Vec::new();
    for (i, &p) in phi.iter().enumerate() {
        if connected[i] {
            fluid.push(lattice.position(lattice.coords(i)));
        } else if p <= 0.0 && p > -solid_depth {
            solid.push(lattice.position(lattice.coords(i)));
        }
    }
    let n_fluid = fluid.len();
    let mut positions = fluid;
    positions.extend(solid);
    timings.seeding += t.elapsed().as_secs_f64();
    drop(phi);

    let t = Instant::now();
    let relaxed = relax::relax(
        &mut positions,
        n_fluid,
        geometry,
        &params.domain,
        &params.kernel,
        dx,
        &params.relax,
    )?;
    timings.relaxation = t.elapsed().as_secs_f64();

    let t = Instant::now();
    let keep = near_fluid(&positions, n_fluid, &params.domain, reach)?;
    let surface_distance: Vec<Real> = positions.par_iter().map(|x| geometry.distance(x)).collect();
    let normals: Vec<Vector<D>> = positions[n_fluid..]
        .par_iter()
        .map(|x| geometry.normal(x))
        .collect();
    let solid_all = positions.split_off(n_fluid);
    let mut particles = ParticleSet::from_parts(
        positions,
        solid_all,
        normals,
        surface_distance,
        dx.powi(D as i32),
    );
    let n_before = particles.len();
    particles.retain(&keep);
    let solid_dropped = n_before - particles.len();

    let (wall_spread, first_layer_max, first_layer_mean) =
        wall_quality(&particles, &params.domain, &params.kernel, dx)?;
    timings.trimming = t.elapsed().as_secs_f64();

    let cell_volume = dx.powi(D as i32);
    let report = MeshReport {
        relaxation_iterations: relaxed.iterations,
        relaxation_residual: relaxed.residual,
        wall_number_density_spread: wall_spread,
        first_layer_max_offset: first_layer_max,
        first_layer_mean_offset: first_layer_mean,
        solid_dropped,
        fluid_removed_unconnected: n_pore.saturating_sub(n_connected),
        volume_removed_unconnected: n_pore.saturating_sub(n_connected) as Real * cell_volume,
        connected_porosity: n_connected as Real / n_inside as Real,
    };
    Ok(MeshOutput {
        particles,
        report,
        lattice_porosity: n_pore as Real / n_inside as Real,
        timings,
    })
}

/// A plane slit without files: pore between `y = 0` and `y = aperture` (solid outside), periodic
/// with edge `length` along every other axis, flow along x. The plane Poiseuille geometry of the
/// validation cases, the benchmarks and the examples.
#[derive(Clone, Copy, Debug)]
pub struct SlitScene {
    /// Pore width (m).
    pub aperture: Real,
    /// Periodic edge along the other axes (m).
    pub length: Real,
    /// Particle spacing (m).
    pub spacing: Real,
    pub kernel: crate::kernel::KernelKind,
    /// Smoothing length over the spacing.
    pub smoothing_ratio: Real,
    /// Depth to which solid is kept beyond the kernel reach (m); 0 for single phase.
    pub solid_reach: Real,
}

impl SlitScene {
    /// Single phase, Wendland C2 at h = 1.3 spacings.
    pub fn new(aperture: Real, length: Real, spacing: Real) -> Self {
        Self {
            aperture,
            length,
            spacing,
            kernel: crate::kernel::KernelKind::WendlandC2,
            smoothing_ratio: 1.3,
            solid_reach: 0.0,
        }
    }

    pub fn build<const D: usize>(&self) -> Result<Scene<D>, MeshError> {
        let mut max = Vector::<D>::repeat(self.length);
        max[1] = self.aperture;
        let mut periodic = [true; D];
        periodic[1] = false;
        let params = MeshParams {
            domain: Domain::new(Vector::<D>::zeros(), max, periodic),
            spacing: self.spacing,
            kernel: Kernel::new(self.kernel, self.smoothing_ratio * self.spacing, D),
            flow_axis: 0,
            relax: RelaxParams::default(),
            solid_reach: self.solid_reach,
        };
        let slit = crate::geometry::primitives::Slit {
            axis: 1,
            lo: 0.0,
            hi: self.aperture,
        };
        Ok(build_scene(&slit, &params, 1.0, None, 0, "slit".into())?.0)
    }
}

/// Build a complete scene (no file involved) from a level set: used by `porekit mesh` and
/// by validation cases with analytic geometry.
pub fn build_scene<const D: usize>(
    geometry: &dyn LevelSet<D>,
    params: &MeshParams<D>,
    porosity: Real,
    voxel_size: Option<Real>,
    buffer_layers: usize,
    source: String,
) -> Result<(crate::scene::Scene<D>, MeshTimings), MeshError> {
    let out = build_particles(geometry, params)?;
    let scene = crate::scene::Scene {
        particles: out.particles,
        domain: params.domain,
        spacing: params.spacing,
        smoothing_length: params.kernel.h,
        kernel: params.kernel.kind,
        voxel_size,
        porosity,
        flow_axis: params.flow_axis,
        buffer_layers,
        source,
        units: crate::units::Units::Si,
        report: out.report,
        grid: None,
    };
    Ok((scene, out.timings))
}

/// Relaxation quality: (std/mean of the kernel number density of fluid particles within
/// kernel reach of a wall; max and mean offset of the first solid layer from half a spacing
/// below the zero level set, in spacings).
pub fn wall_quality<const D: usize>(
    particles: &ParticleSet<D>,
    domain: &Domain<D>,
    kernel: &Kernel,
    dx: Real,
) -> Result<(Real, Real, Real), MeshError> {
    let pos = &particles.positions;
    let cells = CellList::new(pos, domain, kernel.support)?;
    let near_wall: Vec<Real> = particles
        .fluid()
        .into_par_iter()
        .filter(|&i| particles.surface_distance[i] < kernel.support)
        .map(|i| {
            let mut n = 0.0;
            cells.for_each_near(&pos[i], |_, _, r2| n += kernel.w(r2.sqrt()));
            n
        })
        .collect();
    let spread = if near_wall.is_empty() {
        0.0
    } else {
        let mean = near_wall.iter().sum::<Real>() / near_wall.len() as Real;
        let var =
            near_wall.iter().map(|n| (n - mean).powi(2)).sum::<Real>() / near_wall.len() as Real;
        var.sqrt() / mean
    };
    let offsets: Vec<Real> = particles
        .solid()
        .filter(|&i| particles.surface_distance[i] > -dx)
        .map(|i| ((-particles.surface_distance[i]) - 0.5 * dx).abs() / dx)
        .collect();
    let max = offsets.iter().copied().fold(0.0, Real::max);
    let mean = if offsets.is_empty() {
        0.0
    } else {
        offsets.iter().sum::<Real>() / offsets.len() as Real
    };
    Ok((spread, max, mean))
}
