//! Integration tests of `porekit mesh` (and `info` / `export` on its output) through the
//! binary: every input kind, the options, pore connectivity, and bad input (exit code 1, a
//! message naming the file / flag / field and the value, no panic, no output file left).

use porekit::io::image::{write_png, write_tiff_stack, RawImage};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Output;

mod common;
use common::porekit;
/// Voxel size used throughout (m), and as given on the command line.
const VOXEL: f64 = 1e-5;
const VOXEL_ARG: &str = "1e-5";
/// Default buffer for images: ceil(support factor 2 × smoothing ratio 1.3) = 3 layers.
const DEFAULT_BUFFER: usize = 3;
const SOLID: u16 = 255;
const PORE: u16 = 0;

// ------------------------------------------------------------------------------------------
// Helpers

fn s(p: &Path) -> &str {
    p.to_str().expect("temp paths are UTF-8")
}

/// `porekit mesh ARGS`.
fn mesh(args: &[&str]) -> Output {
    let mut all = vec!["mesh"];
    all.extend_from_slice(args);
    porekit(&all)
}

fn describe(o: &Output) -> String {
    format!(
        "exit code {:?}\n--- stdout ---\n{}\n--- stderr ---\n{}",
        o.status.code(),
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

fn assert_ok(o: &Output) {
    assert!(o.status.success(), "porekit failed: {}", describe(o));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!err.contains("panicked"), "{}", describe(o));
}

fn tmp_of(p: &Path) -> PathBuf {
    let mut name = p.as_os_str().to_owned();
    name.push(".tmp");
    PathBuf::from(name)
}

/// Bad input: exit code 1, a non-empty message without panic text that contains every
/// needle, and none of `outputs` (nor their `.tmp`) on disk.
fn assert_bad(o: &Output, needles: &[&str], outputs: &[&Path]) {
    assert_eq!(
        o.status.code(),
        Some(1),
        "expected exit code 1: {}",
        describe(o)
    );
    let err = String::from_utf8_lossy(&o.stderr);
    if std::env::var_os("MESH_CLI_SHOW_ERRORS").is_some() {
        eprintln!("porekit said: {}", err.trim_end());
    }
    assert!(!err.trim().is_empty(), "empty stderr: {}", describe(o));
    assert!(!err.contains("panicked"), "panic: {}", describe(o));
    for n in needles {
        assert!(
            err.contains(n),
            "stderr does not mention {n:?}: {}",
            describe(o)
        );
    }
    for p in outputs {
        assert!(!p.exists(), "{} was written: {}", p.display(), describe(o));
        let t = tmp_of(p);
        assert!(
            !t.exists(),
            "{} was left behind: {}",
            t.display(),
            describe(o)
        );
    }
}

/// `porekit info FILE --json`, parsed.
fn info_json(scene: &Path) -> Value {
    let o = porekit(&["info", s(scene), "--json"]);
    assert_ok(&o);
    serde_json::from_slice(&o.stdout)
        .unwrap_or_else(|e| panic!("info --json is not JSON ({e}): {}", describe(&o)))
}

/// Run `porekit mesh ARGS -o DIR/NAME.h5`, check success and the output, return info --json.
fn mesh_ok(dir: &Path, name: &str, args: &[&str]) -> Value {
    let out = dir.join(format!("{name}.h5"));
    let mut all = args.to_vec();
    all.extend_from_slice(&["-o", s(&out)]);
    let o = mesh(&all);
    assert_ok(&o);
    assert!(out.is_file(), "no {}: {}", out.display(), describe(&o));
    assert!(
        !tmp_of(&out).exists(),
        "temporary file left: {}",
        describe(&o)
    );
    info_json(&out)
}

fn u(v: &Value, key: &str) -> u64 {
    v[key]
        .as_u64()
        .unwrap_or_else(|| panic!("`{key}` is not an unsigned integer in {v:#}"))
}

fn f(v: &Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("`{key}` is not a number in {v:#}"))
}

fn report(v: &Value, key: &str) -> u64 {
    v["report"][key]
        .as_u64()
        .unwrap_or_else(|| panic!("`report.{key}` is not an unsigned integer in {v:#}"))
}

fn assert_close(got: f64, want: f64, tol: f64, what: &str) {
    assert!(
        (got - want).abs() <= tol,
        "{what}: got {got}, expected {want} (tolerance {tol})"
    );
}

fn image2d(nx: usize, ny: usize, value: impl Fn(usize, usize) -> u16) -> RawImage {
    let data = (0..ny)
        .flat_map(|y| (0..nx).map(move |x| (x, y)))
        .map(|(x, y)| value(x, y))
        .collect();
    RawImage {
        dims: vec![nx, ny],
        data,
        bits: 8,
    }
}

fn image3d(
    nx: usize,
    ny: usize,
    nz: usize,
    value: impl Fn(usize, usize, usize) -> u16,
) -> RawImage {
    let mut data = Vec::with_capacity(nx * ny * nz);
    for z in 0..nz {
        for y in 0..ny {
            for x in 0..nx {
                data.push(value(x, y, z));
            }
        }
    }
    RawImage {
        dims: vec![nx, ny, nz],
        data,
        bits: 8,
    }
}

fn pore_voxels(img: &RawImage, is_solid: impl Fn(u16) -> bool) -> usize {
    img.data.iter().filter(|&&v| !is_solid(v)).count()
}

/// Voxels of one layer normal to x.
fn cross_section(img: &RawImage) -> usize {
    img.dims[1..].iter().product()
}

/// Porosity of the scene domain: the image plus `buffer_voxels` (a length in voxels) of pure
/// pore at both x ends.
fn scene_porosity(img: &RawImage, pore: usize, buffer_voxels: f64) -> f64 {
    let nx = img.dims[0] as f64;
    let cross = cross_section(img) as f64;
    (pore as f64 + 2.0 * buffer_voxels * cross) / ((nx + 2.0 * buffer_voxels) * cross)
}

/// With one particle per voxel, every pore voxel connected to the faces and every buffer
/// lattice point is a fluid particle.
fn fluid_with_default_buffer(img: &RawImage, pore: usize) -> u64 {
    (pore + 2 * DEFAULT_BUFFER * cross_section(img)) as u64
}

/// Three disjoint disks (solid 255) that leave the pore space connected: 32 × 20.
fn disks_2d() -> RawImage {
    let disks = [(8.0, 10.0, 4.0), (20.0, 5.0, 3.0), (25.0, 15.0, 3.0)];
    image2d(32, 20, |x, y| {
        let inside = disks.iter().any(|&(cx, cy, r): &(f64, f64, f64)| {
            let (dx, dy) = (x as f64 + 0.5 - cx, y as f64 + 0.5 - cy);
            dx * dx + dy * dy < r * r
        });
        if inside {
            SOLID
        } else {
            PORE
        }
    })
}

/// A pore channel of rows `y0..y1` through a solid image, along x.
fn channel_2d(nx: usize, ny: usize, y0: usize, y1: usize) -> RawImage {
    image2d(
        nx,
        ny,
        |_, y| if (y0..y1).contains(&y) { PORE } else { SOLID },
    )
}

/// Two spheres in a 20 × 14 × 12 box (solid = `solid`), pore space connected.
fn spheres_3d(solid: u16) -> RawImage {
    let balls = [(6.0, 7.0, 6.0, 4.0), (15.0, 4.0, 7.0, 3.0)];
    let mut img = image3d(20, 14, 12, |x, y, z| {
        let inside = balls.iter().any(|&(cx, cy, cz, r): &(f64, f64, f64, f64)| {
            let d = [
                x as f64 + 0.5 - cx,
                y as f64 + 0.5 - cy,
                z as f64 + 0.5 - cz,
            ];
            d.iter().map(|c| c * c).sum::<f64>() < r * r
        });
        if inside {
            solid
        } else {
            PORE
        }
    });
    if solid > 255 {
        img.bits = 16;
    }
    img
}

/// Check the info of a 3D scene of `spheres_3d` (any input route).
fn check_spheres_3d(info: &Value) {
    let img = spheres_3d(SOLID);
    let pore = pore_voxels(&img, |v| v != 0);
    assert_eq!(u(info, "dim"), 3, "{info:#}");
    assert_eq!(
        u(info, "particles_fluid"),
        fluid_with_default_buffer(&img, pore),
        "{info:#}"
    );
    assert!(u(info, "particles_solid") > 0, "{info:#}");
    assert_eq!(report(info, "fluid_removed_unconnected"), 0, "{info:#}");
    let want = scene_porosity(&img, pore, DEFAULT_BUFFER as f64);
    assert_close(f(info, "porosity"), want, 1e-9, "porosity");
    assert_close(f(info, "voxel_size_m"), VOXEL, 1e-18, "voxel_size_m");
}

fn grain_pack_2d_text() -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("samples/grain_pack_2d.toml");
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

// ------------------------------------------------------------------------------------------
// 1. Happy paths

#[test]
fn png_2d_disks() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("disks.png");
    let img = disks_2d();
    write_png(&png, &img).unwrap();
    let info = mesh_ok(
        dir.path(),
        "scene",
        &["--image", s(&png), "--voxel-size", VOXEL_ARG],
    );
    let pore = pore_voxels(&img, |v| v != 0);
    assert!(pore > 0 && pore < img.data.len());
    assert_eq!(u(&info, "dim"), 2, "{info:#}");
    assert!(u(&info, "particles_fluid") > 0, "{info:#}");
    assert!(u(&info, "particles_solid") > 0, "{info:#}");
    assert_eq!(
        u(&info, "particles_fluid"),
        fluid_with_default_buffer(&img, pore),
        "{info:#}"
    );
    assert_eq!(report(&info, "fluid_removed_unconnected"), 0, "{info:#}");
    // (pore + 2·3·ny) / ((nx + 6)·ny)
    let (nx, ny) = (img.dims[0] as f64, img.dims[1] as f64);
    let want = (pore as f64 + 6.0 * ny) / ((nx + 6.0) * ny);
    assert_close(f(&info, "porosity"), want, 1e-9, "porosity");
    // The same porosity from what the scene itself holds: one fluid particle per pore voxel
    // (a voxel's area each) over the stored domain's area.
    let extent = |a: usize| {
        info["domain_max_m"][a].as_f64().unwrap() - info["domain_min_m"][a].as_f64().unwrap()
    };
    let from_scene = u(&info, "particles_fluid") as f64 * VOXEL * VOXEL / (extent(0) * extent(1));
    assert_close(from_scene, want, 1e-9, "fluid volume over the domain");
    assert_close(f(&info, "spacing_m"), VOXEL, 1e-18, "spacing_m");
    assert_eq!(u(&info, "buffer_layers"), DEFAULT_BUFFER as u64, "{info:#}");
    assert_eq!(info["flow_axis"], "x", "{info:#}");
    assert_eq!(
        info["periodic"],
        serde_json::json!([true, false]),
        "{info:#}"
    );
    let max = info["domain_max_m"].as_array().unwrap();
    assert_close(
        max[0].as_f64().unwrap(),
        (nx + 6.0) * VOXEL,
        1e-15,
        "domain x",
    );
    assert_close(max[1].as_f64().unwrap(), ny * VOXEL, 1e-15, "domain y");
}

#[test]
fn tiff_3d_stack() {
    let dir = tempfile::tempdir().unwrap();
    let tif = dir.path().join("spheres.tif");
    write_tiff_stack(&tif, &spheres_3d(SOLID)).unwrap();
    let info = mesh_ok(
        dir.path(),
        "scene",
        &["--image", s(&tif), "--voxel-size", VOXEL_ARG],
    );
    check_spheres_3d(&info);
}

/// Meshes the spheres volume of [`spheres_3d`] stored raw at `raw` as `dtype` samples.
fn mesh_raw_spheres(dir: &Path, name: &str, raw: &Path, dtype: &str, extra: &[&str]) -> Value {
    let mut args = vec![
        "--image",
        s(raw),
        "--voxel-size",
        VOXEL_ARG,
        "--dims",
        "20,14,12",
        "--dtype",
        dtype,
    ];
    args.extend_from_slice(extra);
    mesh_ok(dir, name, &args)
}

#[test]
fn raw_u8_volume() {
    let dir = tempfile::tempdir().unwrap();
    let raw = dir.path().join("spheres_u8.raw");
    let img = spheres_3d(SOLID);
    let bytes: Vec<u8> = img.data.iter().map(|&v| v as u8).collect();
    std::fs::write(&raw, bytes).unwrap();
    check_spheres_3d(&mesh_raw_spheres(dir.path(), "scene", &raw, "u8", &[]));
}

#[test]
fn raw_u16_volume() {
    let dir = tempfile::tempdir().unwrap();
    let raw = dir.path().join("spheres_u16.raw");
    // Solid = 1000: needs 16 bits, little endian.
    let img = spheres_3d(1000);
    let bytes: Vec<u8> = img.data.iter().flat_map(|v| v.to_le_bytes()).collect();
    std::fs::write(&raw, bytes).unwrap();
    check_spheres_3d(&mesh_raw_spheres(dir.path(), "scene", &raw, "u16", &[]));
    // The one solid value, given explicitly, is the same segmentation.
    let extra = ["--solid-value", "1000"];
    let info = mesh_raw_spheres(dir.path(), "scene_sv", &raw, "u16", &extra);
    check_spheres_3d(&info);
}

#[test]
fn hdf5_dataset() {
    let dir = tempfile::tempdir().unwrap();
    let h5 = dir.path().join("volume.h5");
    let img = spheres_3d(SOLID);
    let (nx, ny, nz) = (img.dims[0], img.dims[1], img.dims[2]);
    let arr = ndarray::Array3::<u8>::from_shape_fn((nz, ny, nx), |(z, y, x)| {
        img.data[img.index(x, y, z)] as u8
    });
    {
        let file = hdf5::File::create(&h5).unwrap();
        file.new_dataset::<u8>()
            .shape([nz, ny, nx])
            .create("vol")
            .unwrap()
            .write(&arr)
            .unwrap();
    }
    // Written as im[z, y, x]: --array-axes zyx says so.
    let spec = format!("{}:/vol", h5.display());
    let info = mesh_ok(
        dir.path(),
        "scene",
        &[
            "--image",
            &spec,
            "--voxel-size",
            VOXEL_ARG,
            "--array-axes",
            "zyx",
        ],
    );
    check_spheres_3d(&info);
    // The same volume as im[x, y, z], the default.
    let h5 = dir.path().join("volume_xyz.h5");
    {
        let file = hdf5::File::create(&h5).unwrap();
        file.new_dataset::<u8>()
            .shape([nx, ny, nz])
            .create("vol")
            .unwrap()
            .write(&arr.t().as_standard_layout())
            .unwrap();
    }
    let spec = format!("{}:/vol", h5.display());
    let info = mesh_ok(
        dir.path(),
        "scene_xyz",
        &["--image", &spec, "--voxel-size", VOXEL_ARG],
    );
    check_spheres_3d(&info);
}

/// A 3D volume whose result depends on the slice order: a through channel (y 0..2) and a
/// staircase (y 5..7) that climbs one x step per z slice. In z order the staircase runs from
/// the inlet face to the outlet face; shuffled, its middle pieces are isolated pockets.
fn staircase_3d() -> RawImage {
    image3d(24, 8, 12, |x, y, z| {
        let channel = y < 2;
        let stair = (5..7).contains(&y) && (2 * z..2 * z + 4).contains(&x);
        if channel || stair {
            PORE
        } else {
            SOLID
        }
    })
}

fn slice(img: &RawImage, z: usize) -> RawImage {
    let n = img.dims[0] * img.dims[1];
    RawImage {
        dims: vec![img.dims[0], img.dims[1]],
        data: img.data[z * n..(z + 1) * n].to_vec(),
        bits: img.bits,
    }
}

#[test]
fn slice_folder_in_natural_order_equals_tiff() {
    let dir = tempfile::tempdir().unwrap();
    let img = staircase_3d();
    let nz = img.dims[2];
    let slices = dir.path().join("slices");
    std::fs::create_dir(&slices).unwrap();
    for z in 0..nz {
        write_png(&slices.join(format!("s{}.png", z + 1)), &slice(&img, z)).unwrap();
    }
    let tif = dir.path().join("stack.tif");
    write_tiff_stack(&tif, &img).unwrap();
    // The same slices in lexical order of their names (s1, s10, s11, s12, s2, ..., s9).
    let mut names: Vec<String> = (1..=nz).map(|k| format!("s{k}.png")).collect();
    names.sort();
    let mut lexical = RawImage {
        dims: img.dims.clone(),
        data: Vec::new(),
        bits: 8,
    };
    for name in &names {
        let k: usize = name[1..name.len() - 4].parse().unwrap();
        lexical.data.extend(slice(&img, k - 1).data);
    }
    let lex_tif = dir.path().join("lexical.tif");
    write_tiff_stack(&lex_tif, &lexical).unwrap();

    let args = |p: &Path| {
        vec![
            "--image".to_string(),
            s(p).to_string(),
            "--voxel-size".into(),
            VOXEL_ARG.into(),
        ]
    };
    let run = |name: &str, p: &Path| {
        let a = args(p);
        let a: Vec<&str> = a.iter().map(String::as_str).collect();
        mesh_ok(dir.path(), name, &a)
    };
    let from_folder = run("folder", &slices);
    let from_tiff = run("tiff", &tif);
    let from_lexical = run("lexical", &lex_tif);

    let pore = pore_voxels(&img, |v| v != 0);
    for info in [&from_folder, &from_tiff] {
        assert_eq!(u(info, "dim"), 3, "{info:#}");
        assert_eq!(report(info, "fluid_removed_unconnected"), 0, "{info:#}");
        assert_eq!(
            u(info, "particles_fluid"),
            fluid_with_default_buffer(&img, pore),
            "{info:#}"
        );
    }
    assert_eq!(
        u(&from_folder, "particles_fluid"),
        u(&from_tiff, "particles_fluid")
    );
    assert_eq!(
        u(&from_folder, "particles_solid"),
        u(&from_tiff, "particles_solid")
    );
    assert_eq!(f(&from_folder, "porosity"), f(&from_tiff, "porosity"));
    // The geometry does tell the orders apart.
    assert!(
        report(&from_lexical, "fluid_removed_unconnected") > 0,
        "{from_lexical:#}"
    );
    assert_ne!(
        u(&from_lexical, "particles_fluid"),
        u(&from_folder, "particles_fluid")
    );
}

#[test]
fn packing_toml_grain_pack_2d() {
    let dir = tempfile::tempdir().unwrap();
    let toml = Path::new(env!("CARGO_MANIFEST_DIR")).join("samples/grain_pack_2d.toml");
    let info = mesh_ok(dir.path(), "scene", &["--packing", s(&toml)]);
    assert_eq!(u(&info, "dim"), 2, "{info:#}");
    assert_close(f(&info, "porosity"), 0.62, 0.01, "porosity");
    assert_close(f(&info, "spacing_m"), 0.5, 1e-12, "spacing_m");
    assert_eq!(u(&info, "buffer_layers"), 0, "{info:#}");
    assert!(info["voxel_size_m"].is_null(), "{info:#}");
    assert!(
        u(&info, "particles_fluid") > 0 && u(&info, "particles_solid") > 0,
        "{info:#}"
    );
    assert_eq!(
        info["periodic"],
        serde_json::json!([true, true]),
        "{info:#}"
    );
}

fn vtu_points(text: &str) -> Option<u64> {
    let i = text.find("NumberOfPoints=\"")? + "NumberOfPoints=\"".len();
    text[i..].split('"').next()?.parse().ok()
}

fn check_vtu(path: &Path, n_particles: u64) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(
        text.trim_start().starts_with('<'),
        "{}",
        &text[..text.len().min(200)]
    );
    assert!(text.contains("<VTKFile") && text.contains("UnstructuredGrid"));
    for name in ["kind", "normal", "surface_distance"] {
        assert!(
            text.contains(&format!("Name=\"{name}\"")),
            "no point data `{name}` in the VTU"
        );
    }
    assert_eq!(vtu_points(&text), Some(n_particles), "NumberOfPoints");
}

#[test]
fn vtk_output_and_export() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("disks.png");
    write_png(&png, &disks_2d()).unwrap();
    let vtu = dir.path().join("scene.vtu");
    let info = mesh_ok(
        dir.path(),
        "scene",
        &[
            "--image",
            s(&png),
            "--voxel-size",
            VOXEL_ARG,
            "--vtk",
            s(&vtu),
        ],
    );
    let n = u(&info, "particles_fluid") + u(&info, "particles_solid");
    check_vtu(&vtu, n);
    assert!(!tmp_of(&vtu).exists());

    let exported = dir.path().join("x.vtu");
    let o = porekit(&[
        "export",
        s(&dir.path().join("scene.h5")),
        "-o",
        s(&exported),
    ]);
    assert_ok(&o);
    check_vtu(&exported, n);
}

/// `--vtk` without a path writes the VTU beside the scene, under the scene's name.
#[test]
fn vtk_switch_writes_beside_the_scene() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("disks.png");
    write_png(&png, &disks_2d()).unwrap();
    let info = mesh_ok(
        dir.path(),
        "rock",
        &["--image", s(&png), "--voxel-size", VOXEL_ARG, "--vtk"],
    );
    let n = u(&info, "particles_fluid") + u(&info, "particles_solid");
    check_vtu(&dir.path().join("rock.vtu"), n);
}

/// The old spelling of a renamed flag or config key still works and says once, on stderr,
/// what to write instead; the new spelling says nothing.
#[test]
fn deprecated_flow_axis_warns_and_is_honoured() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("disks.png");
    write_png(&png, &disks_2d()).unwrap();
    let warning = "warning: --flow-axis is deprecated; use --axis";
    for (name, flag, warns) in [("old", "--flow-axis", true), ("new", "--axis", false)] {
        let out = dir.path().join(format!("{name}.h5"));
        let o = mesh(&[
            "--image",
            s(&png),
            "--voxel-size",
            VOXEL_ARG,
            flag,
            "y",
            "-o",
            s(&out),
        ]);
        assert_ok(&o);
        let err = String::from_utf8_lossy(&o.stderr);
        let count = if warns { 1 } else { 0 };
        assert_eq!(err.matches(warning).count(), count, "{}", describe(&o));
        assert!(warns || !err.contains("deprecated"), "{}", describe(&o));
        assert_eq!(info_json(&out)["flow_axis"], "y");
    }
    let cfg = dir.path().join("run.toml");
    let out = dir.path().join("config.h5");
    std::fs::write(
        &cfg,
        format!(
            "image = {:?}\nvoxel-size = 1e-5\nflow-axis = \"y\"\noutput = {:?}\n",
            s(&png),
            s(&out)
        ),
    )
    .unwrap();
    let o = mesh(&["--config", s(&cfg)]);
    assert_ok(&o);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("run.toml: key `flow-axis` is deprecated; use `axis`"),
        "{}",
        describe(&o)
    );
    assert_eq!(info_json(&out)["flow_axis"], "y");
}

/// Both VTU writers (`mesh --vtk` and `export`) should emit a complete XML document.
#[test]
fn vtu_starts_with_xml_declaration() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("disks.png");
    write_png(&png, &disks_2d()).unwrap();
    let vtu = dir.path().join("scene.vtu");
    mesh_ok(
        dir.path(),
        "scene",
        &[
            "--image",
            s(&png),
            "--voxel-size",
            VOXEL_ARG,
            "--vtk",
            s(&vtu),
        ],
    );
    let exported = dir.path().join("x.vtu");
    assert_ok(&porekit(&[
        "export",
        s(&dir.path().join("scene.h5")),
        "-o",
        s(&exported),
    ]));
    for p in [&vtu, &exported] {
        let text = std::fs::read_to_string(p).unwrap();
        assert!(
            text.starts_with("<?xml"),
            "{}: {}",
            p.display(),
            &text[..text.len().min(120)]
        );
    }
}

#[test]
fn crop_of_uniform_channel() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("channel.png");
    // 20 × 20, pore rows 8..12.
    let img = channel_2d(20, 20, 8, 12);
    write_png(&png, &img).unwrap();
    let full = mesh_ok(
        dir.path(),
        "full",
        &["--image", s(&png), "--voxel-size", VOXEL_ARG],
    );
    let cropped = mesh_ok(
        dir.path(),
        "cropped",
        &[
            "--image",
            s(&png),
            "--voxel-size",
            VOXEL_ARG,
            "--crop",
            "0:10,4:16",
        ],
    );
    // Fluid = channel voxels + 3 buffer layers at both ends of the (cropped) height.
    assert_eq!(u(&full, "particles_fluid"), 4 * 20 + 6 * 20, "{full:#}");
    assert_eq!(
        u(&cropped, "particles_fluid"),
        4 * 10 + 6 * 12,
        "{cropped:#}"
    );
    assert!(u(&cropped, "particles_solid") < u(&full, "particles_solid"));
    assert_close(
        f(&full, "porosity"),
        (80.0 + 120.0) / (26.0 * 20.0),
        1e-9,
        "full porosity",
    );
    assert_close(
        f(&cropped, "porosity"),
        (40.0 + 72.0) / (16.0 * 12.0),
        1e-9,
        "cropped porosity",
    );
    let max = cropped["domain_max_m"].as_array().unwrap();
    assert_close(
        max[0].as_f64().unwrap(),
        16.0 * VOXEL,
        1e-15,
        "cropped domain x",
    );
    assert_close(
        max[1].as_f64().unwrap(),
        12.0 * VOXEL,
        1e-15,
        "cropped domain y",
    );
}

#[test]
fn solid_value_selects_solid() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("grey.png");
    // Rows 0..4: 0 (a through channel in both segmentations), 4..12: 100, 12..20: 200.
    let img = image2d(20, 20, |_, y| match y {
        0..=3 => 0,
        4..=11 => 100,
        _ => 200,
    });
    write_png(&png, &img).unwrap();
    // Three grey values: no default segmentation.
    let refused = dir.path().join("default.h5");
    let o = mesh(&[
        "--image",
        s(&png),
        "--voxel-size",
        VOXEL_ARG,
        "-o",
        s(&refused),
    ]);
    assert_bad(
        &o,
        &["grey.png", "0, 100, 200", "--solid-value"],
        &[&refused],
    );
    let default = mesh_ok(
        dir.path(),
        "pore0",
        &[
            "--image",
            s(&png),
            "--voxel-size",
            VOXEL_ARG,
            "--pore-value",
            "0",
        ],
    );
    let only100 = mesh_ok(
        dir.path(),
        "only100",
        &[
            "--image",
            s(&png),
            "--voxel-size",
            VOXEL_ARG,
            "--solid-value",
            "100",
        ],
    );
    let both = mesh_ok(
        dir.path(),
        "both",
        &[
            "--image",
            s(&png),
            "--voxel-size",
            VOXEL_ARG,
            "--solid-value",
            "100",
            "--solid-value",
            "200",
        ],
    );
    let pore_default = pore_voxels(&img, |v| v != 0);
    let pore_100 = pore_voxels(&img, |v| v == 100);
    assert_eq!((pore_default, pore_100), (80, 240));
    let want_default = scene_porosity(&img, pore_default, 3.0);
    let want_100 = scene_porosity(&img, pore_100, 3.0);
    assert!((want_default - want_100).abs() > 0.1);
    assert_close(
        f(&default, "porosity"),
        want_default,
        1e-9,
        "--pore-value 0 porosity",
    );
    assert_close(
        f(&only100, "porosity"),
        want_100,
        1e-9,
        "--solid-value 100 porosity",
    );
    assert_close(
        f(&both, "porosity"),
        want_default,
        1e-9,
        "--solid-value 100 200 porosity",
    );
    assert_eq!(
        u(&default, "particles_fluid"),
        fluid_with_default_buffer(&img, pore_default)
    );
    assert_eq!(
        u(&only100, "particles_fluid"),
        fluid_with_default_buffer(&img, pore_100)
    );
    assert_eq!(u(&both, "particles_fluid"), u(&default, "particles_fluid"));
}

#[test]
fn particles_per_voxel_4_halves_the_spacing_in_2d() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("channel.png");
    let img = channel_2d(16, 12, 4, 8);
    write_png(&png, &img).unwrap();
    let info = mesh_ok(
        dir.path(),
        "scene",
        &[
            "--image",
            s(&png),
            "--voxel-size",
            VOXEL_ARG,
            "--particles-per-voxel",
            "4",
        ],
    );
    assert_close(f(&info, "spacing_m"), VOXEL / 2.0, 1e-18, "spacing_m");
    assert_eq!(u(&info, "buffer_layers"), DEFAULT_BUFFER as u64, "{info:#}");
    // 4 particles per pore voxel, and 3 buffer layers of 2·ny particles at both ends.
    let pore = pore_voxels(&img, |v| v != 0);
    assert_eq!(
        u(&info, "particles_fluid"),
        (4 * pore + 2 * 3 * 2 * 12) as u64,
        "{info:#}"
    );
    // The buffers are 3 half-voxel layers = 1.5 voxels long.
    assert_close(
        f(&info, "porosity"),
        scene_porosity(&img, pore, 1.5),
        1e-9,
        "porosity",
    );
}

#[test]
fn lateral_periodic() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("channel.png");
    write_png(&png, &channel_2d(16, 12, 4, 8)).unwrap();
    let walls = mesh_ok(
        dir.path(),
        "walls",
        &["--image", s(&png), "--voxel-size", VOXEL_ARG],
    );
    assert_eq!(
        walls["periodic"],
        serde_json::json!([true, false]),
        "{walls:#}"
    );
    let periodic = mesh_ok(
        dir.path(),
        "periodic",
        &[
            "--image",
            s(&png),
            "--voxel-size",
            VOXEL_ARG,
            "--lateral",
            "periodic",
        ],
    );
    assert_eq!(
        periodic["periodic"],
        serde_json::json!([true, true]),
        "{periodic:#}"
    );
}

#[test]
fn buffer_zero() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("disks.png");
    let img = disks_2d();
    write_png(&png, &img).unwrap();
    let info = mesh_ok(
        dir.path(),
        "scene",
        &[
            "--image",
            s(&png),
            "--voxel-size",
            VOXEL_ARG,
            "--buffer",
            "0",
        ],
    );
    assert_eq!(u(&info, "buffer_layers"), 0, "{info:#}");
    let pore = pore_voxels(&img, |v| v != 0);
    assert_close(
        f(&info, "porosity"),
        pore as f64 / img.data.len() as f64,
        1e-9,
        "porosity",
    );
    assert_eq!(u(&info, "particles_fluid"), pore as u64, "{info:#}");
    let max = info["domain_max_m"].as_array().unwrap();
    assert_close(max[0].as_f64().unwrap(), 32.0 * VOXEL, 1e-15, "domain x");
}

#[test]
fn config_file_and_flag_override() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("disks.png");
    let img = disks_2d();
    write_png(&png, &img).unwrap();
    let from_config = dir.path().join("from_config.h5");
    let cfg = dir.path().join("run.toml");
    std::fs::write(
        &cfg,
        format!(
            "image = {:?}\nvoxel-size = 1e-5\noutput = {:?}\n",
            s(&png),
            s(&from_config)
        ),
    )
    .unwrap();

    let o = mesh(&["--config", s(&cfg)]);
    assert_ok(&o);
    assert!(from_config.is_file(), "{}", describe(&o));
    let info = info_json(&from_config);
    let pore = pore_voxels(&img, |v| v != 0);
    assert_close(f(&info, "spacing_m"), VOXEL, 1e-18, "spacing_m");
    assert_close(
        f(&info, "porosity"),
        scene_porosity(&img, pore, 3.0),
        1e-9,
        "porosity",
    );

    // Flags override the file: another voxel size and another output.
    let overridden = dir.path().join("overridden.h5");
    std::fs::remove_file(&from_config).unwrap();
    let o = mesh(&[
        "--config",
        s(&cfg),
        "--voxel-size",
        "2e-5",
        "-o",
        s(&overridden),
    ]);
    assert_ok(&o);
    assert!(overridden.is_file(), "{}", describe(&o));
    assert!(
        !from_config.exists(),
        "the config's output was written despite -o"
    );
    let info = info_json(&overridden);
    assert_close(f(&info, "spacing_m"), 2e-5, 1e-18, "spacing_m");
    assert_close(f(&info, "voxel_size_m"), 2e-5, 1e-18, "voxel_size_m");
    assert_close(
        f(&info, "porosity"),
        scene_porosity(&img, pore, 3.0),
        1e-9,
        "porosity",
    );
}

// ------------------------------------------------------------------------------------------
// 2. Connectivity

#[test]
fn only_isolated_pockets_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("pockets.png");
    let img = image2d(20, 20, |x, y| {
        let a = (5..8).contains(&x) && (5..8).contains(&y);
        let b = (12..15).contains(&x) && (12..15).contains(&y);
        if a || b {
            PORE
        } else {
            SOLID
        }
    });
    write_png(&png, &img).unwrap();
    let out = dir.path().join("scene.h5");
    let o = mesh(&["--image", s(&png), "--voxel-size", VOXEL_ARG, "-o", s(&out)]);
    assert_bad(&o, &["connect"], &[&out]);
}

/// DESIGN.md: an exit-1 message names the file; the connectivity error should name the image.
#[test]
fn isolated_pockets_error_names_the_image() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("pockets.png");
    let img = image2d(20, 20, |x, y| {
        if (5..8).contains(&x) && (5..8).contains(&y) {
            PORE
        } else {
            SOLID
        }
    });
    write_png(&png, &img).unwrap();
    let out = dir.path().join("scene.h5");
    let o = mesh(&["--image", s(&png), "--voxel-size", VOXEL_ARG, "-o", s(&out)]);
    assert_bad(&o, &["connect", "pockets.png"], &[&out]);
}

#[test]
fn isolated_pocket_beside_a_channel_is_removed() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("channel_pocket.png");
    // Channel rows 2..6; a 3 × 3 pocket at x 8..11, y 12..15.
    let img = image2d(20, 20, |x, y| {
        let channel = (2..6).contains(&y);
        let pocket = (8..11).contains(&x) && (12..15).contains(&y);
        if channel || pocket {
            PORE
        } else {
            SOLID
        }
    });
    write_png(&png, &img).unwrap();
    let info = mesh_ok(
        dir.path(),
        "scene",
        &["--image", s(&png), "--voxel-size", VOXEL_ARG],
    );
    assert!(report(&info, "fluid_removed_unconnected") > 0, "{info:#}");
    assert_eq!(report(&info, "fluid_removed_unconnected"), 9, "{info:#}");
    assert_eq!(u(&info, "particles_fluid"), 4 * 20 + 6 * 20, "{info:#}");
}

// ------------------------------------------------------------------------------------------
// 3. Bad input

/// One bad `porekit mesh` input: the file the case writes, the arguments (`{input}` stands for
/// the file's path; `-o DIR/scene.h5` is added) and what the message must name.
struct BadCase {
    name: &'static str,
    file: &'static str,
    /// Writes the input file; `None` leaves it missing.
    write: Option<fn(&Path)>,
    args: &'static [&'static str],
    needles: &'static [&'static str],
}

/// Image input with the test voxel size.
const IMAGE: &[&str] = &["--image", "{input}", "--voxel-size", VOXEL_ARG];

fn write_disks(p: &Path) {
    write_png(p, &disks_2d()).unwrap();
}

fn write_packing_with(p: &Path, from: &str, to: &str) {
    let text = grain_pack_2d_text();
    assert!(text.contains(from), "the sample packing lacks {from:?}");
    std::fs::write(p, text.replacen(from, to, 1)).unwrap();
}

const BAD_CASES: &[BadCase] = &[
    BadCase {
        name: "missing image file",
        file: "missing.png",
        write: None,
        args: IMAGE,
        needles: &["missing.png"],
    },
    BadCase {
        name: "truncated PNG",
        file: "truncated.png",
        write: Some(|p| {
            // Noise, so that the compressed stream is long enough to cut in half.
            let img = image2d(40, 40, |x, y| ((x * 37 + y * 101 + x * y * 7) % 256) as u16);
            write_png(p, &img).unwrap();
            let bytes = std::fs::read(p).unwrap();
            std::fs::write(p, &bytes[..bytes.len() / 2]).unwrap();
        }),
        args: IMAGE,
        needles: &["truncated.png"],
    },
    BadCase {
        name: "text named .png",
        file: "garbage.png",
        write: Some(|p| {
            let text = b"this is not a PNG file at all, just some text\n".repeat(10);
            std::fs::write(p, text).unwrap();
        }),
        args: IMAGE,
        needles: &["garbage.png"],
    },
    BadCase {
        // 10 × 10 × 2 u16 needs 400 bytes.
        name: "raw file shorter than its dimensions",
        file: "short.raw",
        write: Some(|p| std::fs::write(p, vec![0u8; 300]).unwrap()),
        args: &[
            "--image",
            "{input}",
            "--voxel-size",
            VOXEL_ARG,
            "--dims",
            "10,10,2",
            "--dtype",
            "u16",
        ],
        needles: &["short.raw", "300 bytes", "400 bytes"],
    },
    BadCase {
        name: "image without a voxel size",
        file: "disks.png",
        write: Some(write_disks),
        args: &["--image", "{input}"],
        needles: &["--voxel-size"],
    },
    BadCase {
        name: "all solid",
        file: "all_solid.png",
        write: Some(|p| write_png(p, &image2d(20, 20, |_, _| SOLID)).unwrap()),
        args: IMAGE,
        needles: &["all_solid.png", "no pore"],
    },
    BadCase {
        name: "all pore",
        file: "all_pore.png",
        write: Some(|p| write_png(p, &image2d(20, 20, |_, _| PORE)).unwrap()),
        args: IMAGE,
        needles: &["all_pore.png", "no solid"],
    },
    BadCase {
        name: "solid value absent from the image",
        file: "disks.png",
        write: Some(write_disks),
        args: &[
            "--image",
            "{input}",
            "--voxel-size",
            VOXEL_ARG,
            "--solid-value",
            "7",
        ],
        needles: &["disks.png", "--solid-value 7"],
    },
    BadCase {
        name: "crop outside the image",
        file: "channel.png",
        write: Some(|p| write_png(p, &channel_2d(20, 20, 8, 12)).unwrap()),
        args: &[
            "--image",
            "{input}",
            "--voxel-size",
            VOXEL_ARG,
            "--crop",
            "0:100,0:5",
        ],
        needles: &["channel.png", "--crop 0:100"],
    },
    BadCase {
        name: "flow axis z of a 2D image",
        file: "disks.png",
        write: Some(write_disks),
        args: &[
            "--image",
            "{input}",
            "--voxel-size",
            VOXEL_ARG,
            "--axis",
            "z",
        ],
        needles: &["--axis", "\"z\""],
    },
    BadCase {
        name: "flow axis that is no axis",
        file: "disks.png",
        write: Some(write_disks),
        args: &[
            "--image",
            "{input}",
            "--voxel-size",
            VOXEL_ARG,
            "--axis",
            "w",
        ],
        needles: &["--axis", "'w'", "possible values: x, y, z"],
    },
    BadCase {
        name: "packing with an unknown key",
        file: "unknown_key.toml",
        write: Some(|p| {
            std::fs::write(p, format!("temperature = 300\n{}", grain_pack_2d_text())).unwrap()
        }),
        args: &["--packing", "{input}"],
        needles: &["unknown_key.toml", "temperature"],
    },
    BadCase {
        name: "packing with a negative radius",
        file: "negative.toml",
        write: Some(|p| write_packing_with(p, "radius_mean = 2.36", "radius_mean = -1")),
        args: &["--packing", "{input}"],
        needles: &["negative.toml", "grains.radius_mean", "= -1"],
    },
    BadCase {
        name: "packing denser than random addition reaches",
        file: "dense.toml",
        write: Some(|p| {
            std::fs::write(
                p,
                "dim = 3\nsize = [16.0, 16.0, 16.0]\nspacing = 0.5\n[grains]\n\
                 arrangement = \"random\"\nporosity = 0.2\nradius_mean = 3.0\nseed = 7\n",
            )
            .unwrap()
        }),
        args: &["--packing", "{input}"],
        needles: &["dense.toml", "grains.porosity = 0.2"],
    },
];

/// Every bad input exits 1 with a message naming the file, flag or field and the value, and
/// writes no scene.
#[test]
fn bad_mesh_inputs() {
    for case in BAD_CASES {
        let dir = tempfile::tempdir().unwrap();
        let input = dir.path().join(case.file);
        if let Some(write) = case.write {
            write(&input);
        }
        let out = dir.path().join("scene.h5");
        let mut args: Vec<&str> = case
            .args
            .iter()
            .map(|&a| if a == "{input}" { s(&input) } else { a })
            .collect();
        args.extend_from_slice(&["-o", s(&out)]);
        eprintln!("case: {}", case.name);
        assert_bad(&mesh(&args), case.needles, &[&out]);
    }
}

#[test]
fn bad_info_on_non_hdf5_file() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("not_a_scene.h5");
    std::fs::write(&file, b"plain text, not HDF5\n").unwrap();
    let o = porekit(&["info", s(&file)]);
    assert_bad(&o, &["not_a_scene.h5"], &[]);
    let o = porekit(&["info", s(&file), "--json"]);
    assert_bad(&o, &["not_a_scene.h5"], &[]);
}

#[test]
fn bad_info_on_missing_file() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("nothing_here.h5");
    let o = porekit(&["info", s(&file), "--json"]);
    assert_bad(&o, &["nothing_here.h5"], &[]);
}

// ------------------------------------------------------------------------------------------
// 4. Help

#[test]
fn help() {
    let o = porekit(&["--help"]);
    assert_ok(&o);
    let top = String::from_utf8_lossy(&o.stdout);
    for word in ["mesh", "info", "export"] {
        assert!(
            top.contains(word),
            "porekit --help does not list `{word}`:\n{top}"
        );
    }
    // `porekit --help` lists the subcommands; the mesh flags are in the subcommand's help.
    let o = porekit(&["mesh", "--help"]);
    assert_ok(&o);
    let text = String::from_utf8_lossy(&o.stdout);
    for flag in [
        "--voxel-size",
        "--image",
        "--packing",
        "--config",
        "--solid-value",
        "--crop",
    ] {
        assert!(
            text.contains(flag),
            "porekit mesh --help does not mention {flag}:\n{text}"
        );
    }
    // Choices and constant defaults are listed in each stage's help.
    for (sub, needles) in [
        ("mesh", &["[default: x]", "[possible values: x, y, z]"][..]),
        (
            "flow",
            &["[possible values: steady, lagrangian]", "[default: 1000]"][..],
        ),
        (
            "relperm",
            &[
                "[possible values: drainage, imbibition, steady-state]",
                "[default: 0.03]",
            ][..],
        ),
    ] {
        let o = porekit(&[sub, "-h"]);
        assert_ok(&o);
        let text = String::from_utf8_lossy(&o.stdout);
        for n in needles {
            assert!(text.contains(n), "porekit {sub} -h lacks {n:?}:\n{text}");
        }
    }
    for sub in ["info", "export"] {
        let o = porekit(&[sub, "--help"]);
        assert_ok(&o);
        let text = String::from_utf8_lossy(&o.stdout);
        assert!(text.contains("<FILE>") && text.contains("Scene"), "{text}");
    }
}
