//! `porekit info` and `porekit export`.

use crate::io::scene_file::{read_scene, read_scene_dim};
use crate::math::axis_name;
use crate::scene::Scene;
use anyhow::Context;
use std::path::Path;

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
    let value = crate::with_dim!(read_scene_dim(file)?, summary_of_file(file))?;
    if json {
        println!("{}", serde_json::to_string_pretty(&value)?);
        return Ok(());
    }
    let r = &value["report"];
    println!("{}", file.display());
    println!("  dim               {}", value["dim"]);
    println!(
        "  particles         {} fluid, {} solid ({} deep solid dropped)",
        value["particles_fluid"], value["particles_solid"], r["solid_dropped"]
    );
    println!(
        "  spacing           {:.6e} m (h = {:.6e} m, kernel {})",
        value["spacing_m"].as_f64().unwrap_or(f64::NAN),
        value["smoothing_length_m"].as_f64().unwrap_or(f64::NAN),
        value["kernel"].as_str().unwrap_or("?")
    );
    println!(
        "  domain            {} .. {} m, periodic {}",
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

pub fn export(file: &Path, output: &Path) -> anyhow::Result<()> {
    crate::io::refuse_overwriting_input(file, [output.to_path_buf()])?;
    crate::io::require_output_directory(output)?;
    crate::with_dim!(read_scene_dim(file)?, export_dim(file, output))?;
    crate::info!("wrote {}", output.display());
    Ok(())
}

fn summary_of_file<const D: usize>(file: &Path) -> anyhow::Result<serde_json::Value> {
    Ok(summary(&read_scene::<D>(file)?))
}

fn export_dim<const D: usize>(file: &Path, output: &Path) -> anyhow::Result<()> {
    let scene = read_scene::<D>(file)?;
    crate::io::vtk::write_scene_vtu(output, &scene)
        .with_context(|| format!("exporting {}", file.display()))
}
