//! `--max-memory`: mesh, flow and relperm estimate the memory a run needs from its input and
//! refuse one above the limit before allocating it, naming the input, the size and the flag,
//! with exit 1 and nothing written.

mod common;

use std::path::Path;
use std::process::Output;
use std::time::{Duration, Instant};

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn assert_refused(o: &Output, words: &[&str]) {
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    for w in words {
        assert!(err.contains(w), "no {w:?} in: {err}");
    }
}

#[test]
fn mesh_refuses_a_scene_above_the_limit_before_seeding_it() {
    let dir = tempfile::tempdir().unwrap();
    let (image, _) = common::disks_scene(dir.path(), 24, &[(12.0, 12.0, 6.0)]);
    let out = dir.path().join("big.h5");
    let mesh = |more: &[&str]| {
        let args = [
            &["-q", "mesh", "--image", s(&image), "--voxel-size", "1e-5"][..],
            &["-o", s(&out)],
            more,
        ]
        .concat();
        common::porekit(&args)
    };
    assert_refused(
        &mesh(&["--max-memory", "10K"]),
        &["disks.png", "particles", "KiB", "--max-memory 10.0 KiB"],
    );
    // Half a billion particles would take minutes and far more memory than the limit to seed:
    // the refusal comes at once.
    let start = Instant::now();
    assert_refused(
        &mesh(&["--particles-per-voxel", "1e6", "--max-memory", "1G"]),
        &[
            "5.762e8 particles",
            "--particles-per-voxel",
            "--max-memory 1.0 GiB",
        ],
    );
    assert!(start.elapsed() < Duration::from_secs(10));
    assert!(!out.exists(), "a refused mesh writes nothing");
    common::assert_ok(&mesh(&["--max-memory", "1G"]));
    let packing = common::porekit(&[
        "-q",
        "mesh",
        "--packing",
        concat!(env!("CARGO_MANIFEST_DIR"), "/samples/grain_pack_2d.toml"),
        "-o",
        s(&dir.path().join("pack.h5")),
        "--max-memory",
        "1M",
    ]);
    assert_refused(&packing, &["grain_pack_2d.toml", "--max-memory 1.0 MiB"]);
    assert_refused(&mesh(&["--max-memory", "lots"]), &["--max-memory", "lots"]);
}

#[test]
fn flow_and_relperm_refuse_a_run_above_the_limit_and_write_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let (_, scene) = common::disks_scene(dir.path(), 24, &[(12.0, 12.0, 6.0)]);
    let out = dir.path().join("run");
    for solver in ["steady", "lagrangian"] {
        let o = common::porekit(&[
            "-q",
            "flow",
            s(&scene),
            "-o",
            s(&out),
            "--solver",
            solver,
            "--max-memory",
            "100K",
        ]);
        assert_refused(
            &o,
            &["scene.h5", solver, "particles", "--max-memory 100.0 KiB"],
        );
    }
    let o = common::porekit(&[
        "-q",
        "relperm",
        s(&scene),
        "-o",
        s(&out),
        "--process",
        "steady-state",
        "--permeability",
        "1e-9",
        "--max-memory",
        "100K",
    ]);
    assert_refused(&o, &["scene.h5", "two-phase", "--max-memory 100.0 KiB"]);
    assert!(!out.exists(), "a refused run creates no output directory");
    let o = common::porekit(&["-q", "flow", s(&scene), "-o", s(&out), "--max-memory", "1G"]);
    common::assert_ok(&o);
}
