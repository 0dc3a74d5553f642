//! `porekit info` and `porekit export` (particles as `.vtu`; fields on the voxel grid as
//! `.vti`, `.npy` or `.tif`).

use crate::analysis::voxel::{voxelize, ParticleFields};
use crate::io::grid::{write_npy, write_tiff, write_vti};
use crate::io::scene_file::{read_extra_fields, read_scene, read_scene_dim};
use crate::io::vtk::write_vtu;
use crate::io::{FieldData, FieldRef};
use crate::math::{axis_name, Real, Vector};
use crate::pipeline::state::{flatten, SOLID_PHASE};
use crate::scene::Scene;
use crate::units::Units;
use anyhow::{bail, Context};
use std::path::{Path, PathBuf};

/// Summary of a scene as JSON (also what `info --json` prints).
pub fn summary<const D: usize>(scene: &Scene<D>) -> serde_json::Value {
    let p = &scene.particles;
    serde_json::json!({
        "dim": D,
        "particles_fluid": p.n_fluid,
        "particles_solid": p.n_solid(),
        "spacing_m": scene.spacing,
        "smoothing_length_m": scene.smoothing_length,
        "kernel": scene.kernel.name(),
        "domain_min_m": scene.domain.min.as_slice(),
        "domain_max_m": scene.domain.max.as_slice(),
        "periodic": scene.domain.periodic.to_vec(),
        "voxel_size_m": scene.voxel_size,
        "porosity": scene.porosity,
        "flow_axis": axis_name(scene.flow_axis).to_string(),
        "buffer_layers": scene.buffer_layers,
        "report": scene.report,
    })
}

pub fn run(file: &Path, json: bool) -> anyhow::Result<()> {
    let (value, units) = crate::with_dim!(read_scene_dim(file)?, summary_of_file(file))?;
    if json {
        let described = crate::pipeline::describe::describe(value, file, units)?;
        println!("{}", serde_json::to_string_pretty(&described)?);
        return Ok(());
    }
    let r = &value["report"];
    println!("{}", file.display());
    println!("  dim               {}", value["dim"]);
    println!(
        "  particles         {} fluid, {} solid ({} deep solid dropped)",
        value["particles_fluid"], value["particles_solid"], r["solid_dropped"]
    );
    let length = units.label("m");
    println!(
        "  length unit       {}",
        match units {
            Units::Si => "m",
            Units::Reduced => "reduced (the packing's own unit)",
        }
    );
    println!(
        "  spacing           {:.6e} {length} (h = {:.6e} {length}, kernel {})",
        value["spacing_m"].as_f64().unwrap_or(f64::NAN),
        value["smoothing_length_m"].as_f64().unwrap_or(f64::NAN),
        value["kernel"].as_str().unwrap_or("?")
    );
    println!(
        "  domain            {} .. {} {length}, periodic {}",
        value["domain_min_m"], value["domain_max_m"], value["periodic"]
    );
    println!(
        "  porosity          {:.4} (connected {:.4})",
        value["porosity"].as_f64().unwrap_or(f64::NAN),
        r["connected_porosity"].as_f64().unwrap_or(f64::NAN)
    );
    println!(
        "  flow axis         {} ({} buffer layers)",
        value["flow_axis"].as_str().unwrap_or("?"),
        value["buffer_layers"]
    );
    println!(
        "  relaxation        {} iterations, residual {:.3e} spacings, near-wall density spread {:.4}, first layer offset mean {:.3} max {:.3} spacings",
        r["relaxation_iterations"],
        r["relaxation_residual"].as_f64().unwrap_or(f64::NAN),
        r["wall_number_density_spread"].as_f64().unwrap_or(f64::NAN),
        r["first_layer_mean_offset"].as_f64().unwrap_or(f64::NAN),
        r["first_layer_max_offset"].as_f64().unwrap_or(f64::NAN)
    );
    println!(
        "  unconnected fluid {} particles removed",
        r["fluid_removed_unconnected"]
    );
    Ok(())
}

/// What `porekit export` writes, chosen by the output's extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum ExportFormat {
    /// `.vtu`: every particle with every field of the file.
    Particles,
    /// `.vti`, `.npy`, `.tif`: fields on the scene's voxel grid ([`crate::analysis::voxel`]).
    Grid(GridFormat),
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum GridFormat {
    Vti,
    Npy,
    Tiff,
}

/// The format for `output` (`grid`: `--grid` was given).
fn export_format(output: &Path, grid: bool) -> anyhow::Result<ExportFormat> {
    let ext = output
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    Ok(match ext.as_deref() {
        Some("vtu") if grid => bail!(
            "-o {}: --grid writes the voxel grid as .vti, .npy or .tif, not .vtu",
            output.display()
        ),
        Some("vtu") => ExportFormat::Particles,
        Some("vti") => ExportFormat::Grid(GridFormat::Vti),
        Some("npy") => ExportFormat::Grid(GridFormat::Npy),
        Some("tif" | "tiff") => ExportFormat::Grid(GridFormat::Tiff),
        _ => bail!(
            "-o {}: the output must end in .vtu (particles), .vti, .npy or .tif (voxel grid)",
            output.display()
        ),
    })
}

/// `porekit export FILE -o OUT`: the particles as `.vtu`, or the fields on the voxel grid;
/// `--grid` without `-o` writes `FILE` with the extension `.vti`. `only`: the fields to
/// write (`--field`), every field when empty.
pub fn export(
    file: &Path,
    output: Option<&Path>,
    grid: bool,
    only: &[String],
) -> anyhow::Result<()> {
    let output = match output {
        Some(o) => o.to_path_buf(),
        None if grid => file.with_extension("vti"),
        None => bail!("no output: give -o OUT.vtu|OUT.vti|OUT.npy|OUT.tif, or --grid"),
    };
    crate::io::refuse_overwriting_input(file, [output.clone()])?;
    let format = export_format(&output, grid)?;
    crate::io::require_output_directory(&output)?;
    crate::with_dim!(
        read_scene_dim(file)?,
        export_dim(file, &output, format, only)
    )
}

/// The fields named in `only` (`--field`), in the file's order; all of them when `only` is
/// empty. A name the file does not have is an error that lists the ones it has.
fn select_fields<T>(
    fields: Vec<(String, T)>,
    only: &[String],
    file: &Path,
    what: &str,
) -> anyhow::Result<Vec<(String, T)>> {
    if only.is_empty() {
        return Ok(fields);
    }
    if let Some(name) = only.iter().find(|n| !fields.iter().any(|(f, _)| f == *n)) {
        let available: Vec<&str> = fields.iter().map(|(f, _)| f.as_str()).collect();
        bail!(
            "--field {name:?}: {} has no {what} field {name:?}; available: {}",
            file.display(),
            available.join(", ")
        );
    }
    Ok(fields
        .into_iter()
        .filter(|(f, _)| only.contains(f))
        .collect())
}

fn summary_of_file<const D: usize>(file: &Path) -> anyhow::Result<(serde_json::Value, Units)> {
    let scene = read_scene::<D>(file)?;
    Ok((summary(&scene), scene.units))
}

fn export_dim<const D: usize>(
    file: &Path,
    output: &Path,
    format: ExportFormat,
    only: &[String],
) -> anyhow::Result<()> {
    let scene = read_scene::<D>(file)?;
    let extras = read_extra_fields(file)?;
    match format {
        ExportFormat::Particles => {
            crate::io::refuse_overwriting_input(file, [output.to_path_buf()])?;
            export_particles(output, &scene, &extras, only, file)
                .with_context(|| format!("exporting {}", file.display()))?;
            crate::info!("wrote {}", output.display());
        }
        ExportFormat::Grid(grid_format) => {
            let fields = grid_fields(&scene, &extras)
                .with_context(|| format!("{}: mapping onto the voxel grid", file.display()))?;
            let fields = select_fields(fields, only, file, "voxel-grid")?;
            let grid = scene.voxel_grid();
            let files = grid_files(output, grid_format, &fields, D);
            let written: Vec<PathBuf> = if grid_format == GridFormat::Vti {
                vec![output.to_path_buf()]
            } else {
                files.iter().map(|(p, _, _)| p.clone()).collect()
            };
            crate::io::refuse_overwriting_input(file, written.iter().cloned())?;
            let dims = grid.dims.as_slice();
            let refs: Vec<(&str, FieldRef)> = fields
                .iter()
                .map(|(n, f)| (n.as_str(), f.as_field_ref()))
                .collect();
            match grid_format {
                GridFormat::Vti => write_vti(
                    output,
                    dims,
                    grid.voxel_size,
                    grid.image_origin.as_slice(),
                    &refs,
                )?,
                GridFormat::Npy => {
                    for (path, name, field) in &files {
                        write_npy(path, dims, name, field.as_field_ref())?;
                    }
                }
                GridFormat::Tiff => {
                    for (path, name, field) in &files {
                        write_tiff(path, dims, name, field.as_field_ref())?;
                    }
                }
            }
            for path in &written {
                crate::info!("wrote {}", path.display());
            }
            crate::info!(
                "grid {:?} voxels of {:e} {length}, lower corner {:?} {length} in the image's coordinates",
                grid.dims,
                grid.voxel_size,
                grid.image_origin.as_slice(),
                length = scene.units.label("m")
            );
        }
    }
    Ok(())
}

/// Every particle with the scene's fields and every field the file adds (a state file's
/// velocity, pressure, number density, phase, ...), or those of them named in `only`.
fn export_particles<const D: usize>(
    output: &Path,
    scene: &Scene<D>,
    extras: &[(String, FieldData)],
    only: &[String],
    file: &Path,
) -> anyhow::Result<()> {
    let p = &scene.particles;
    let kinds = p.kinds();
    let normals = flatten(&p.normals);
    let mut fields = vec![
        ("kind".to_string(), FieldRef::U8(&kinds)),
        ("normal".to_string(), FieldRef::Vector(&normals)),
        (
            "surface_distance".to_string(),
            FieldRef::Scalar(&p.surface_distance),
        ),
        ("volume".to_string(), FieldRef::Scalar(&p.volumes)),
    ];
    fields.extend(extras.iter().map(|(n, f)| (n.clone(), f.as_field_ref())));
    let fields = select_fields(fields, only, file, "particle")?;
    let refs: Vec<(&str, FieldRef)> = fields.iter().map(|(n, f)| (n.as_str(), *f)).collect();
    write_vtu(output, D, &flatten(&p.positions), &refs)?;
    Ok(())
}

/// The grid fields of a scene or state file, in the order they are written: `solid`, then
/// `velocity`, `speed`, `pressure`, `phase`, `phase0_fraction` where the file has the
/// particle fields they come from.
fn grid_fields<const D: usize>(
    scene: &Scene<D>,
    extras: &[(String, FieldData)],
) -> anyhow::Result<Vec<(String, FieldData)>> {
    let find = |name: &str| extras.iter().find(|(n, _)| n == name).map(|(_, f)| f);
    let velocity: Option<Vec<Vector<D>>> = match find("velocity") {
        Some(FieldData::Vector(v)) => Some(
            v.chunks_exact(D)
                .map(Vector::<D>::from_column_slice)
                .collect(),
        ),
        Some(_) => bail!("dataset `/particles/velocity` is not a vector field"),
        None => None,
    };
    let pressure = match find("pressure") {
        Some(FieldData::Scalar(v)) => Some(v.as_slice()),
        Some(_) => bail!("dataset `/particles/pressure` is not a scalar field"),
        None => None,
    };
    let phase = match find("phase") {
        Some(FieldData::U8(v)) => Some(v.as_slice()),
        Some(_) => bail!("dataset `/particles/phase` is not a u8 field"),
        None => None,
    };
    let grid = scene.voxel_grid();
    let particles = ParticleFields {
        positions: &scene.particles.positions,
        n_fluid: scene.particles.n_fluid,
        velocity: velocity.as_deref(),
        pressure,
        phase,
    };
    let reach = GRID_REACH * grid.voxel_size.max(scene.spacing);
    let g = voxelize(&grid, &scene.domain, &particles, reach, SOLID_PHASE)?;
    let mut out = vec![("solid".to_string(), FieldData::U8(g.solid))];
    let named = [
        ("velocity", g.velocity.map(FieldData::Vector)),
        ("speed", g.speed.map(FieldData::Scalar)),
        ("pressure", g.pressure.map(FieldData::Scalar)),
        ("phase", g.phase.map(FieldData::U8)),
        ("phase0_fraction", g.phase0_fraction.map(FieldData::Scalar)),
    ];
    out.extend(
        named
            .into_iter()
            .filter_map(|(n, f)| f.map(|f| (n.to_string(), f))),
    );
    Ok(out)
}

/// Search radius for the particle nearest a voxel centre, in voxel sizes (or spacings, if
/// larger): beyond it a voxel is deep solid.
const GRID_REACH: Real = 1.5;

/// The files of a `.npy` or `.tif` grid export, with the field each holds: one `.npy` per
/// field, `<stem>_<field>.npy`; one `.tif` per scalar field or vector component,
/// `<stem>_<field>[_<axis>].tif`. None for `.vti` (one file holds every field).
fn grid_files(
    output: &Path,
    format: GridFormat,
    fields: &[(String, FieldData)],
    dim: usize,
) -> Vec<(PathBuf, String, FieldData)> {
    let stem = output
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let ext = output
        .extension()
        .map(|e| e.to_string_lossy().into_owned())
        .unwrap_or_default();
    let named = |name: &str| output.with_file_name(format!("{stem}_{name}.{ext}"));
    let mut files = Vec::new();
    for (name, field) in fields {
        match (format, field) {
            (GridFormat::Vti, _) => {}
            (GridFormat::Tiff, FieldData::Vector(v)) => {
                for a in 0..dim {
                    let component: Vec<Real> = v.iter().skip(a).step_by(dim).copied().collect();
                    let label = format!("{name}_{}", axis_name(a));
                    files.push((named(&label), label, FieldData::Scalar(component)));
                }
            }
            _ => files.push((named(name), name.clone(), field.clone())),
        }
    }
    files
}
