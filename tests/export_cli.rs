//! `porekit export` through the binary: a state file keeps every field in `.vtu`, and its
//! fields land on the image's voxel grid in `.vti`, `.npy` and `.tif` with the image's axis
//! order and corner; bad outputs exit 1 naming the value, with nothing written.

use porekit::io::image::{write_tiff_stack, RawImage};
use std::path::Path;
use std::process::Output;
use vtkio::model::{Attribute, DataSet, Extent, RangeExtent, Vtk};

mod common;
use common::porekit;

fn ok(o: &Output) {
    common::assert_ok(o);
}

/// Image 16 x 12 x 14 (x fastest): walls at y < 2 and y >= 10, a ball of radius 3.5 at
/// (8, 6, 6); true = solid.
fn image_solid(x: usize, y: usize, z: usize) -> bool {
    let r2 = (x as f64 - 8.0).powi(2) + (y as f64 - 6.0).powi(2) + (z as f64 - 6.0).powi(2);
    !(2..10).contains(&y) || r2 < 3.5 * 3.5
}

/// A flow state of the image cropped to z in 2..14, in `dir`.
fn state(dir: &Path) -> std::path::PathBuf {
    let (nx, ny, nz) = (16, 12, 14);
    let mut data = Vec::with_capacity(nx * ny * nz);
    for z in 0..nz {
        for y in 0..ny {
            for x in 0..nx {
                data.push(if image_solid(x, y, z) { 255 } else { 0 });
            }
        }
    }
    let tif = dir.join("rock.tif");
    write_tiff_stack(
        &tif,
        &RawImage {
            dims: vec![nx, ny, nz],
            data,
            bits: 8,
        },
    )
    .unwrap();
    let scene = dir.join("rock.h5");
    ok(&porekit(&[
        "-q",
        "mesh",
        "--image",
        tif.to_str().unwrap(),
        "--voxel-size",
        "1e-5",
        "--crop",
        "0:16,0:12,2:14",
        "--lateral",
        "periodic",
        "-o",
        scene.to_str().unwrap(),
    ]));
    let out = dir.join("flow");
    ok(&porekit(&[
        "-q",
        "flow",
        scene.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]));
    out.join("state.h5")
}

/// A `.npy` file's shape and its data as f64 (from `<f8` or `|u1`), C order.
fn read_npy(path: &Path) -> (Vec<usize>, Vec<f64>) {
    let bytes = std::fs::read(path).unwrap();
    assert_eq!(&bytes[..6], b"\x93NUMPY");
    let len = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
    let header = std::str::from_utf8(&bytes[10..10 + len]).unwrap();
    let shape_text = header.split("'shape': (").nth(1).unwrap();
    let shape: Vec<usize> = shape_text[..shape_text.find(')').unwrap()]
        .split(',')
        .filter_map(|t| t.trim().parse().ok())
        .collect();
    let body = &bytes[10 + len..];
    let data = if header.contains("'<f8'") {
        body.chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
            .collect()
    } else {
        assert!(header.contains("'|u1'"), "{header}");
        body.iter().map(|&b| b as f64).collect()
    };
    (shape, data)
}

#[test]
fn state_exports_keep_every_field_and_overlay_the_image() {
    let dir = tempfile::tempdir().unwrap();
    let st = state(dir.path());
    let s = st.to_str().unwrap();

    // Particles: every dataset of the state file.
    let vtu = dir.path().join("state.vtu");
    ok(&porekit(&["export", s, "-o", vtu.to_str().unwrap()]));
    let vtk = Vtk::import(&vtu).unwrap();
    let DataSet::UnstructuredGrid { pieces, .. } = vtk.data else {
        panic!("not an unstructured grid");
    };
    let piece = pieces[0].load_piece_data(None).unwrap();
    let mut names: Vec<&str> = piece.data.point.iter().map(|a| a.name()).collect();
    names.sort();
    assert_eq!(
        names,
        [
            "kind",
            "normal",
            "number_density",
            "phase",
            "pressure",
            "surface_distance",
            "velocity",
            "volume"
        ]
    );

    // The voxel grid, by default next to the state file: cells on the crop's voxels.
    ok(&porekit(&["export", s, "--grid"]));
    let vti = st.with_extension("vti");
    let DataSet::ImageData {
        extent,
        origin,
        spacing,
        pieces,
        ..
    } = Vtk::import(&vti).unwrap().data
    else {
        panic!("not image data");
    };
    assert_eq!(
        extent,
        Extent::Ranges(RangeExtent::from([0..=16, 0..=12, 0..=12]))
    );
    assert_eq!(origin, [0.0, 0.0, 2e-5]);
    assert_eq!(spacing, [1e-5; 3]);
    let piece = pieces[0].load_piece_data(None).unwrap();
    let names: Vec<&str> = piece.data.cell.iter().map(|a| a.name()).collect();
    assert_eq!(
        names,
        [
            "solid",
            "velocity",
            "speed",
            "pressure",
            "phase",
            "phase0_fraction"
        ]
    );
    let cell_array = |name: &str| match piece.data.cell.iter().find(|a| a.name() == name) {
        Some(Attribute::DataArray(d)) => d.data.clone().cast_into::<f64>().unwrap(),
        _ => panic!("no {name}"),
    };
    let solid_vti = cell_array("solid");

    // .npy: indexed [x, y, z]; the solid mask is the image's (crop z 2..14) but for the
    // voxels the particles' wall cuts differently from the voxel faces.
    ok(&porekit(&[
        "export",
        s,
        "-o",
        dir.path().join("g.npy").to_str().unwrap(),
    ]));
    let (shape, solid) = read_npy(&dir.path().join("g_solid.npy"));
    assert_eq!(shape, [16, 12, 12]);
    let at = |x: usize, y: usize, z: usize| (x * 12 + y) * 12 + z;
    let mut agree = 0;
    for x in 0..16 {
        for y in 0..12 {
            for z in 0..12 {
                agree += usize::from((solid[at(x, y, z)] == 1.0) == image_solid(x, y, z + 2));
                // The .vti holds the same voxel, x fastest.
                assert_eq!(solid_vti[(z * 12 + y) * 16 + x], solid[at(x, y, z)]);
            }
        }
    }
    assert!(
        agree as f64 >= 0.95 * solid.len() as f64,
        "{agree} of {} voxels agree with the image",
        solid.len()
    );
    let (shape, speed) = read_npy(&dir.path().join("g_speed.npy"));
    assert_eq!(shape, [16, 12, 12]);
    let (shape, velocity) = read_npy(&dir.path().join("g_velocity.npy"));
    assert_eq!(shape, [16, 12, 12, 3]);
    for (i, (&sp, &so)) in speed.iter().zip(&solid).enumerate() {
        if so == 1.0 {
            assert!(sp.is_nan());
        } else {
            let u = &velocity[3 * i..3 * i + 3];
            let norm = (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]).sqrt();
            assert!(sp.is_finite() && (sp - norm).abs() <= 1e-12 * norm.max(1e-30));
        }
    }
    // The flow goes along x: the mean pore velocity points along +x.
    let mean_ux: f64 = (0..speed.len())
        .filter(|&i| solid[i] == 0.0)
        .map(|i| velocity[3 * i])
        .sum();
    assert!(mean_ux > 0.0);

    // .tif: one stack per scalar and per vector component.
    ok(&porekit(&[
        "export",
        s,
        "-o",
        dir.path().join("t.tif").to_str().unwrap(),
    ]));
    for f in [
        "t_solid.tif",
        "t_speed.tif",
        "t_velocity_x.tif",
        "t_phase.tif",
    ] {
        assert!(dir.path().join(f).is_file(), "missing {f}");
    }

    check_with_python_vtk(&vti);
}

/// `--field` writes only the fields named; a name the file lacks is refused with the list of
/// those it has, and nothing is written.
#[test]
fn field_picks_the_fields_written() {
    let dir = tempfile::tempdir().unwrap();
    let st = state(dir.path());
    let s = st.to_str().unwrap();
    let vtu = dir.path().join("few.vtu");
    ok(&porekit(&[
        "export",
        s,
        "-o",
        vtu.to_str().unwrap(),
        "--field",
        "velocity,pressure",
    ]));
    let DataSet::UnstructuredGrid { pieces, .. } = Vtk::import(&vtu).unwrap().data else {
        panic!("not an unstructured grid");
    };
    let piece = pieces[0].load_piece_data(None).unwrap();
    let names: Vec<&str> = piece.data.point.iter().map(|a| a.name()).collect();
    // In the file's order, whatever the order asked.
    assert_eq!(names, ["pressure", "velocity"]);

    let npy = dir.path().join("g.npy");
    ok(&porekit(&[
        "export",
        s,
        "-o",
        npy.to_str().unwrap(),
        "--field",
        "speed",
        "--field",
        "solid",
    ]));
    let mut written: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with("g_"))
        .collect();
    written.sort();
    assert_eq!(written, ["g_solid.npy", "g_speed.npy"]);

    for (output, extra, available) in [
        (
            "bad.vtu",
            vec![],
            "kind, normal, surface_distance, volume, ",
        ),
        (
            "bad.vti",
            vec!["--grid"],
            "solid, velocity, speed, pressure, phase, phase0_fraction",
        ),
    ] {
        let out = dir.path().join(output);
        let mut args = vec!["export", s, "-o", out.to_str().unwrap()];
        args.extend(extra);
        args.extend(["--field", "velocity,temperature"]);
        let o = porekit(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{err}");
        for needle in ["--field", "\"temperature\"", "state.h5", available] {
            assert!(err.contains(needle), "{needle} not in {err}");
        }
        assert!(!out.exists(), "{} was written", out.display());
    }
}

/// Open the `.vti` with VTK's own reader where the venv of `pipelines/formats` exists.
fn check_with_python_vtk(vti: &Path) {
    let python = Path::new(env!("CARGO_MANIFEST_DIR")).join("pipelines/formats/.venv/bin/python");
    if !python.is_file() {
        eprintln!(
            "skipping the VTK reader check: no {} (make -C pipelines/formats venv)",
            python.display()
        );
        return;
    }
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("pipelines/formats/check_vti.py");
    let o = std::process::Command::new(python)
        .arg(script)
        .arg(vti)
        .args([
            "--dims",
            "16,12,12",
            "--spacing",
            "1e-5",
            "--origin",
            "0,0,2e-5",
        ])
        .args([
            "--fields",
            "solid,velocity,speed,pressure,phase,phase0_fraction",
        ])
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
}

#[test]
fn bad_outputs_exit_1_and_write_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("none.h5");
    for (args, needles) in [
        (vec!["-o", "x.vtu", "--grid"], vec!["x.vtu", "--grid"]),
        (vec!["-o", "x.xyz"], vec!["x.xyz", ".vti"]),
        (vec![], vec!["-o"]),
    ] {
        let mut all = vec!["export", missing.to_str().unwrap()];
        all.extend(args.iter());
        let o = porekit(&all);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{err}");
        for n in needles {
            assert!(err.contains(n), "{n} not in {err}");
        }
    }
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
}
