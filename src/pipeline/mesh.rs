//! `porekit mesh`: image or packing -> level set -> particles -> scene file.

use crate::geometry::{edt, packing, smooth_grid, GridLevelSet, LevelSet, SceneGeometry};
use crate::io::image::{read_image, ImageSource, RawDtype, RawImage};
use crate::kernel::{Kernel, KernelKind};
use crate::math::{axis_name, Axis, Domain, Real, Vector};
use crate::physics::pairforce::DEFAULT_PAIR_CUTOFF;
use crate::scene::VoxelGrid;
use crate::seeding::{build_scene, MeshParams, RelaxParams};
use crate::{info, io};
use anyhow::{bail, Context};
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Clone, Debug)]
pub enum Input {
    Image {
        path: PathBuf,
        /// Raw file: dims and sample type.
        raw: Option<(Vec<usize>, RawDtype)>,
        voxel_size: Real,
        solid_values: Vec<u16>,
        crop: Option<Vec<(usize, usize)>>,
        particles_per_voxel: Real,
    },
    Packing(PathBuf),
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Lateral {
    Walls,
    Periodic,
}

/// Validated `porekit mesh` settings.
#[derive(Clone, Debug)]
pub struct MeshSettings {
    pub input: Input,
    pub output: PathBuf,
    pub vtk: Option<PathBuf>,
    pub lateral: Lateral,
    pub flow_axis: Axis,
    pub buffer: Option<usize>,
    pub kernel: KernelKind,
    pub smoothing_ratio: Real,
    pub smooth_passes: usize,
    pub relax_iterations: usize,
    pub relax_tolerance: Real,
    /// The settings as TOML, stored in the scene.
    pub source: String,
}

/// Segmented image ready for meshing: solid mask, x fastest.
struct Segmented {
    dims: Vec<usize>,
    solid: Vec<bool>,
}

/// Run the stage and write the outputs.
pub fn run(s: &MeshSettings) -> anyhow::Result<()> {
    let input = match &s.input {
        Input::Image { path, .. } | Input::Packing(path) => path,
    };
    let outputs: Vec<PathBuf> = std::iter::once(s.output.clone())
        .chain(s.vtk.clone())
        .collect();
    io::refuse_overwriting_input(input, outputs.iter().cloned())?;
    for output in &outputs {
        io::require_output_directory(output)?;
    }
    let start = Instant::now();
    match &s.input {
        Input::Image { .. } => {
            let (seg, read_s) = read_segmented(s)?;
            crate::with_dim!(seg.dims.len(), mesh_image(s, &seg, read_s, start))
        }
        Input::Packing(file) => {
            let text = std::fs::read_to_string(file)
                .with_context(|| format!("cannot read packing file {}", file.display()))?;
            let spec = packing::parse_packing(&text, file)?;
            crate::with_dim!(spec.dim, mesh_packing(s, &spec, file, &text, start))
        }
    }
}

fn read_segmented(s: &MeshSettings) -> anyhow::Result<(Segmented, f64)> {
    let Input::Image {
        path,
        raw,
        solid_values,
        crop,
        ..
    } = &s.input
    else {
        unreachable!()
    };
    let t = Instant::now();
    let source = match raw {
        Some((dims, dtype)) => ImageSource::Raw {
            path: path.clone(),
            dims: dims.clone(),
            dtype: *dtype,
        },
        None => ImageSource::File(path.clone()),
    };
    let mut img = read_image(&source)?;
    // A 3D stack of one slice is a 2D image.
    if img.dims.len() == 3 && img.dims[2] == 1 {
        img.dims.pop();
    }
    if let Some(crop) = crop {
        img = crop_image(&img, crop, path)?;
    }
    let solid: Vec<bool> = if solid_values.is_empty() {
        img.data.iter().map(|&v| v != 0).collect()
    } else {
        for &v in solid_values {
            if !img.data.contains(&v) {
                bail!(
                    "image {}: --solid-value {v} does not occur in the image",
                    path.display()
                );
            }
        }
        img.data.iter().map(|v| solid_values.contains(v)).collect()
    };
    let n_solid = solid.iter().filter(|&&b| b).count();
    if n_solid == 0 {
        bail!(
            "image {}: no solid voxels (with {}); nothing to mesh",
            path.display(),
            solid_rule(solid_values)
        );
    }
    if n_solid == solid.len() {
        bail!(
            "image {}: no pore voxels (with {}); nothing can flow",
            path.display(),
            solid_rule(solid_values)
        );
    }
    Ok((
        Segmented {
            dims: img.dims,
            solid,
        },
        t.elapsed().as_secs_f64(),
    ))
}

fn solid_rule(values: &[u16]) -> String {
    if values.is_empty() {
        "nonzero = solid".into()
    } else {
        format!("solid values {values:?}")
    }
}

fn crop_image(img: &RawImage, crop: &[(usize, usize)], path: &Path) -> anyhow::Result<RawImage> {
    if crop.len() != img.dims.len() {
        bail!(
            "image {}: --crop has {} ranges but the image is {}D",
            path.display(),
            crop.len(),
            img.dims.len()
        );
    }
    for (a, (&(lo, hi), &n)) in crop.iter().zip(&img.dims).enumerate() {
        if hi > n {
            bail!(
                "image {}: --crop {lo}:{hi} along {} lies outside the image (size {n})",
                path.display(),
                axis_name(a)
            );
        }
    }
    let dims: Vec<usize> = crop.iter().map(|(lo, hi)| hi - lo).collect();
    let (nx, ny) = (img.dims[0], img.dims[1]);
    let mut data = Vec::with_capacity(dims.iter().product());
    let (z0, z1) = if dims.len() == 3 { crop[2] } else { (0, 1) };
    for z in z0..z1 {
        for y in crop[1].0..crop[1].1 {
            let row = (z * ny + y) * nx;
            data.extend_from_slice(&img.data[row + crop[0].0..row + crop[0].1]);
        }
    }
    Ok(RawImage {
        dims,
        data,
        bits: img.bits,
    })
}

/// Common scene parameters once the dimension, spacing and domain are known.
struct Layout<const D: usize> {
    domain: Domain<D>,
    flow_axis: usize,
    buffer: usize,
    kernel: Kernel,
    spacing: Real,
}

fn layout<const D: usize>(
    s: &MeshSettings,
    sample_size: Vector<D>,
    spacing: Real,
    periodic_lateral: [bool; D],
    default_buffer: usize,
) -> anyhow::Result<Layout<D>> {
    if s.flow_axis.index() >= D {
        bail!(
            "--flow-axis must be one of {} for a {D}D input, got \"{}\"",
            Axis::names_in(D),
            s.flow_axis
        );
    }
    let flow_axis = s.flow_axis.index();
    let kernel = Kernel::new(s.kernel, s.smoothing_ratio * spacing, D);
    let buffer = s.buffer.unwrap_or(default_buffer);
    let mut periodic = periodic_lateral;
    periodic[flow_axis] = true; // body-force drive wraps along the flow axis
    let mut max = sample_size;
    max[flow_axis] += 2.0 * buffer as Real * spacing;
    Ok(Layout {
        domain: Domain::new(Vector::<D>::zeros(), max, periodic),
        flow_axis,
        buffer,
        kernel,
        spacing,
    })
}

fn mesh_image<const D: usize>(
    s: &MeshSettings,
    seg: &Segmented,
    read_s: f64,
    start: Instant,
) -> anyhow::Result<()> {
    let Input::Image {
        voxel_size,
        particles_per_voxel,
        crop,
        ..
    } = &s.input
    else {
        unreachable!()
    };
    let spacing = voxel_size / particles_per_voxel.powf(1.0 / D as Real);
    let mut size = Vector::<D>::zeros();
    for a in 0..D {
        size[a] = seg.dims[a] as Real * voxel_size;
    }
    let lateral = [s.lateral == Lateral::Periodic; D];
    let default_buffer = (s.kernel.support_factor() * s.smoothing_ratio).ceil() as usize;
    let lay = layout::<D>(s, size, spacing, lateral, default_buffer)?;

    // Signed distance on the voxel grid; the sample wraps along the flow axis only without buffers.
    let t = Instant::now();
    let mut periodic = lay.domain.periodic;
    periodic[lay.flow_axis] = lay.buffer == 0;
    let margin = ((lay.kernel.support + 6.0 * spacing) / voxel_size).ceil() as usize + 2;
    let mut values = edt::signed_distance(&seg.solid, &seg.dims, &periodic, margin);
    smooth_grid(&mut values, &seg.dims, &periodic, s.smooth_passes);
    values.iter_mut().for_each(|v| *v *= voxel_size);
    let mut origin = Vector::<D>::zeros();
    origin[lay.flow_axis] = lay.buffer as Real * spacing;
    let image_grid = VoxelGrid::<D> {
        dims: std::array::from_fn(|a| seg.dims[a]),
        voxel_size: *voxel_size,
        origin,
        image_origin: Vector::<D>::from_fn(|a, _| {
            crop.as_ref().map_or(0.0, |c| c[a].0 as Real * voxel_size)
        }),
    };
    let grid = GridLevelSet::<D> {
        origin,
        cell: *voxel_size,
        dims: image_grid.dims,
        periodic,
        values,
    };
    let edt_s = t.elapsed().as_secs_f64();
    let porosity_image =
        seg.solid.iter().filter(|&&b| !b).count() as Real / seg.solid.len() as Real;
    // Buffers are pure pore: porosity of the geometry within the domain.
    let sample_fraction = size[lay.flow_axis] / lay.domain.lengths()[lay.flow_axis];
    let porosity = porosity_image * sample_fraction + (1.0 - sample_fraction);
    finish(
        s,
        &lay,
        &grid,
        porosity,
        Some(image_grid),
        [("read", read_s), ("distance transform", edt_s)],
        start,
    )
}

fn mesh_packing<const D: usize>(
    s: &MeshSettings,
    spec: &packing::PackingSpec,
    file: &Path,
    text: &str,
    start: Instant,
) -> anyhow::Result<()> {
    let t = Instant::now();
    let pack = packing::generate::<D>(spec, file)?;
    let gen_s = t.elapsed().as_secs_f64();
    let size = pack.domain.lengths();
    let lay = layout::<D>(s, size, spec.spacing, pack.domain.periodic, 0)?;
    if !pack.domain.periodic[lay.flow_axis] && lay.buffer == 0 {
        bail!("packing file {}: the flow axis {} is not periodic; set periodic along it or add --buffer N", file.display(), axis_name(lay.flow_axis));
    }
    let shifted = Shifted {
        inner: &pack,
        offset: lay.buffer as Real * spec.spacing,
        axis: lay.flow_axis,
    };
    let sample_fraction = size[lay.flow_axis] / lay.domain.lengths()[lay.flow_axis];
    let porosity = pack.porosity * sample_fraction + (1.0 - sample_fraction);
    info!(
        "packing {}: {} grains, porosity {:.4} (target {:.4})",
        file.display(),
        pack.grains.len(),
        pack.porosity,
        spec.grains.porosity
    );
    let mut s = s.clone();
    s.source = format!("{}\n[packing]\n{}", s.source, text);
    finish(
        &s,
        &lay,
        &shifted,
        porosity,
        None,
        [("read", 0.0), ("packing generation", gen_s)],
        start,
    )
}

/// A level set translated along one axis (sample coordinates -> scene coordinates).
struct Shifted<'a, const D: usize> {
    inner: &'a dyn LevelSet<D>,
    offset: Real,
    axis: usize,
}

impl<const D: usize> LevelSet<D> for Shifted<'_, D> {
    fn distance(&self, x: &Vector<D>) -> Real {
        let mut y = *x;
        y[self.axis] -= self.offset;
        self.inner.distance(&y)
    }
    fn normal(&self, x: &Vector<D>) -> Vector<D> {
        let mut y = *x;
        y[self.axis] -= self.offset;
        self.inner.normal(&y)
    }
    fn gradient_step(&self) -> Real {
        self.inner.gradient_step()
    }
}

#[allow(clippy::too_many_arguments)]
fn finish<const D: usize>(
    s: &MeshSettings,
    lay: &Layout<D>,
    sample: &dyn LevelSet<D>,
    porosity: Real,
    image_grid: Option<VoxelGrid<D>>,
    first_timings: [(&str, f64); 2],
    start: Instant,
) -> anyhow::Result<()> {
    let a = lay.flow_axis;
    let b0 = lay.buffer as Real * lay.spacing;
    let geometry = SceneGeometry {
        sample,
        domain: lay.domain,
        flow_axis: a,
        sample_range: (b0, lay.domain.max[a] - b0),
    };
    let params = MeshParams {
        domain: lay.domain,
        spacing: lay.spacing,
        kernel: lay.kernel,
        flow_axis: a,
        relax: RelaxParams {
            max_iterations: s.relax_iterations,
            tolerance: s.relax_tolerance,
            ..RelaxParams::default()
        },
        solid_reach: DEFAULT_PAIR_CUTOFF * lay.spacing,
    };
    let input = match &s.input {
        Input::Image { path, .. } | Input::Packing(path) => path.display().to_string(),
    };
    let (mut scene, timings) = build_scene(
        &geometry,
        &params,
        porosity,
        image_grid.map(|g| g.voxel_size),
        lay.buffer,
        s.source.clone(),
    )
    .with_context(|| format!("meshing {input}"))?;
    scene.grid = image_grid;
    let t = Instant::now();
    io::scene_file::write_scene(&s.output, &scene)?;
    if let Some(vtk) = &s.vtk {
        io::vtk::write_scene_vtu(vtk, &scene)?;
    }
    let write_s = t.elapsed().as_secs_f64();
    let r = &scene.report;
    info!(
        "{}D scene: {} fluid + {} solid particles (spacing {:.4e} m, {} dropped deep solid), porosity {:.4} (connected {:.4})",
        D,
        scene.particles.n_fluid,
        scene.particles.n_solid(),
        lay.spacing,
        r.solid_dropped,
        porosity,
        r.connected_porosity
    );
    if r.fluid_removed_unconnected > 0 {
        info!(
            "removed {} fluid particles ({:.4e} m^{D}) in pores not connected along {}",
            r.fluid_removed_unconnected,
            r.volume_removed_unconnected,
            axis_name(a)
        );
    }
    info!(
        "relaxation: {} iterations, residual {:.3e} spacings, near-wall number density spread {:.4}, first solid layer offset mean {:.3} max {:.3} spacings",
        r.relaxation_iterations, r.relaxation_residual, r.wall_number_density_spread, r.first_layer_mean_offset, r.first_layer_max_offset
    );
    let tm = &timings;
    info!(
        "time: {} {:.2} s, {} {:.2} s, seeding {:.2} s, connectivity {:.2} s, relaxation {:.2} s, trimming {:.2} s, write {:.2} s; total {:.2} s",
        first_timings[0].0,
        first_timings[0].1,
        first_timings[1].0,
        first_timings[1].1,
        tm.seeding,
        tm.connectivity,
        tm.relaxation,
        tm.trimming,
        write_s,
        start.elapsed().as_secs_f64()
    );
    Ok(())
}
