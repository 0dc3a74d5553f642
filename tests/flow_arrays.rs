//! Periodic arrays through the user's path (voxelised image -> `porekit mesh` ->
//! `porekit flow`), against Sangani & Acrivos (square cylinder arrays, 2D) and Zick & Homsy
//! (simple-cubic sphere arrays, 3D). Tolerance 3 % (docs/validation.md).

mod common;

use common::arrays::array_image;

use porekit::io::image::{write_png, write_tiff_stack};
use std::path::Path;
use std::process::Command;

/// Permeability over the cell edge squared, k / L^2, through mesh + flow.
fn k_over_l2(dir: &Path, dim: usize, c: f64, n: usize) -> f64 {
    let img = array_image(dim, c, n);
    let file = dir.join(if dim == 3 { "cell.tif" } else { "cell.png" });
    if dim == 3 {
        write_tiff_stack(&file, &img).unwrap()
    } else {
        write_png(&file, &img).unwrap()
    }
    let voxel = 1e-5;
    let bin = env!("CARGO_BIN_EXE_porekit");
    let scene = dir.join("cell.h5");
    common::mesh_periodic_image(&file, &scene);
    let out = dir.join("flow");
    let st = Command::new(bin)
        .args(["-q", "flow"])
        .arg(&scene)
        .arg("-o")
        .arg(&out)
        .status()
        .unwrap();
    assert!(st.success());
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("flow.json")).unwrap()).unwrap();
    assert_eq!(json["converged"], true);
    let l = n as f64 * voxel;
    json["permeability_m2"].as_f64().unwrap() / (l * l)
}

fn check(dim: usize, c: f64, n: usize, k_ref: f64) {
    let dir = tempfile::tempdir().unwrap();
    let k = k_over_l2(dir.path(), dim, c, n);
    let err = k / k_ref - 1.0;
    eprintln!("{dim}D c = {c}, {n} voxels per cell: k/L^2 = {k:.5e}, reference {k_ref:.5e}, error {:+.2} %", 100.0 * err);
    assert!(err.abs() < 0.03, "error {err}");
}

#[test]
fn square_cylinder_array_c020() {
    check(2, 0.2, 40, 1.9406e-2);
}

#[test]
fn square_cylinder_array_c040() {
    check(2, 0.4, 40, 4.5895e-3);
}

#[test]
fn simple_cubic_sphere_array_c0125() {
    check(3, 0.125, 24, 3.9850e-2);
}

#[test]
fn simple_cubic_sphere_array_c0216() {
    check(3, 0.216, 24, 1.9152e-2);
}
