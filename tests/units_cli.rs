//! Units through the binary: a packing's `length_unit` (reduced runs label and store no SI
//! unit, metric packings mesh in metres, an unknown unit is refused), and the one result line
//! each stage prints on stdout.

use serde_json::Value;
use std::path::Path;
use std::process::Output;

mod common;
use common::{assert_ok, porekit};

/// A 2D square array of disks at porosity 0.6, `size` wide with particle `spacing`, in
/// `unit` (no `length_unit` key when `None`).
fn square_packing(path: &Path, unit: Option<&str>, size: f64, spacing: f64) {
    let unit = unit.map_or(String::new(), |u| format!("length_unit = \"{u}\"\n"));
    let text = format!(
        "{unit}dim = 2\nsize = [{size:?}, {size:?}]\nspacing = {spacing:?}\n\
         [grains]\narrangement = \"square\"\nporosity = 0.6\n"
    );
    std::fs::write(path, text).unwrap();
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn json(path: &Path) -> Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

/// Mesh the packing `toml` into `scene`; the output of the run.
fn mesh(toml: &Path, scene: &Path) -> Output {
    let o = porekit(&["mesh", "--packing", s(toml), "-o", s(scene)]);
    assert_ok(&o);
    o
}

/// `porekit flow SCENE -o OUT`; the output and flow.json.
fn flow(scene: &Path, out: &Path, extra: &[&str]) -> (Output, Value) {
    let mut args = vec!["flow", s(scene), "-o", s(out)];
    args.extend_from_slice(extra);
    let o = porekit(&args);
    assert_ok(&o);
    let j = json(&out.join("flow.json"));
    (o, j)
}

/// Words of a unit label.
fn tokens(label: &str) -> Vec<&str> {
    label
        .split(|c: char| !c.is_ascii_alphabetic())
        .filter(|t| !t.is_empty())
        .collect()
}

/// SI unit words that a reduced output may not use (wall-clock seconds aside).
const SI_WORDS: &[&str] = &["m", "s", "kg", "Pa", "N", "J", "mD"];

/// Every key at any depth of `v`.
fn keys(v: &Value, out: &mut Vec<String>) {
    match v {
        Value::Object(map) => {
            for (k, v) in map {
                out.push(k.clone());
                keys(v, out);
            }
        }
        Value::Array(list) => list.iter().for_each(|v| keys(v, out)),
        _ => {}
    }
}

/// The `units` attribute of the dataset `/particles/NAME`.
fn dataset_units(file: &Path, name: &str) -> String {
    let f = hdf5::File::open(file).unwrap();
    let a = f
        .dataset(&format!("particles/{name}"))
        .unwrap()
        .attr("units")
        .unwrap();
    a.read_scalar::<hdf5::types::VarLenUnicode>()
        .map(|s| s.as_str().to_string())
        .unwrap()
}

#[test]
fn reduced_packing_outputs_carry_reduced_units_only() {
    let dir = tempfile::tempdir().unwrap();
    let toml = dir.path().join("pack.toml");
    square_packing(&toml, Some("reduced"), 8.0, 0.25);
    let scene = dir.path().join("pack.h5");
    let o = mesh(&toml, &scene);
    assert!(!stderr(&o).contains("warning"), "{}", stderr(&o));
    let out = dir.path().join("flow");
    let (o, j) = flow(&scene, &out, &[]);

    assert_eq!(j["length_unit"], "reduced");
    let mut all = Vec::new();
    keys(&j, &mut all);
    assert!(!all.iter().any(|k| k.contains("mD")), "{all:?}");
    let units = j["units"].as_object().unwrap();
    assert_eq!(units["permeability_m2"], "length^2");
    assert_eq!(units["permeability_reduced"], "spacing^2");
    assert_eq!(units["darcy_velocity_m_per_s"], "length/time");
    assert_eq!(units["viscosity_pa_s"], "mass/(length time)");
    let wall_clock = [
        "wall_s",
        "wall_seconds",
        "setup_s",
        "particle_iterations_per_s",
    ];
    for (key, unit) in units {
        let unit = unit.as_str().unwrap();
        if wall_clock.contains(&key.as_str()) {
            assert!(unit == "s" || unit == "1/s", "{key}: {unit}");
        } else {
            let si: Vec<_> = tokens(unit)
                .into_iter()
                .filter(|t| SI_WORDS.contains(t))
                .collect();
            assert!(si.is_empty(), "{key}: {unit}");
        }
    }
    // The reduced fluid, not water.
    assert_eq!(j["density_kg_per_m2"], 1.0);
    assert_eq!(j["viscosity_pa_s"], 1.0);
    assert!(j["reynolds"].as_f64().unwrap() < 1.0, "{j:#}");
    let k = j["permeability_m2"].as_f64().unwrap();
    let spacing2 = j["permeability_reduced"].as_f64().unwrap();
    assert!((k / spacing2 - 0.0625).abs() < 1e-12, "{k} vs {spacing2}");

    // Logs, state file and plot use the reduced labels.
    let log = stderr(&o);
    for si in [" m^2", " mD", " m/s", "m/s^2"] {
        assert!(!log.contains(si), "log says {si:?}: {log}");
    }
    assert!(log.contains("length^2"), "{log}");
    let state = out.join("state.h5");
    assert_eq!(dataset_units(&state, "velocity"), "length/time");
    assert_eq!(dataset_units(&state, "position"), "length");
    assert_eq!(
        porekit::io::scene_file::read_root_attr(&state, "length_unit").unwrap(),
        porekit::io::AttrValue::Str("reduced".into())
    );
    let svg = std::fs::read_to_string(out.join("convergence.svg")).unwrap();
    assert!(svg.contains("permeability k (length^2)"), "{svg}");
    assert!(!svg.contains("m^2"));

    // info speaks the scene's unit too.
    let o = porekit(&["info", s(&scene)]);
    assert_ok(&o);
    assert!(
        stdout(&o).contains("length unit       reduced"),
        "{}",
        stdout(&o)
    );
    assert!(!stdout(&o).contains(" m,"), "{}", stdout(&o));
}

#[test]
fn a_micrometre_packing_gives_the_metre_packings_permeability() {
    let dir = tempfile::tempdir().unwrap();
    // 8.1 x 8.1 um at 0.3 um spacing, and the same numbers written in metres; 8.1 x 1e-6
    // is one rounding step off 8.1e-6, so the two scenes differ in the last bit.
    let (um, m) = (dir.path().join("um.toml"), dir.path().join("m.toml"));
    square_packing(&um, Some("um"), 8.1, 0.3);
    square_packing(&m, Some("m"), 8.1e-6, 3e-7);
    let (um_scene, m_scene) = (dir.path().join("um.h5"), dir.path().join("m.h5"));
    mesh(&um, &um_scene);
    mesh(&m, &m_scene);
    for scene in [&um_scene, &m_scene] {
        assert_eq!(
            porekit::io::scene_file::read_root_attr(scene, "length_unit").unwrap(),
            porekit::io::AttrValue::Str("m".into())
        );
    }
    let (_, a) = flow(&um_scene, &dir.path().join("um-flow"), &[]);
    let (_, b) = flow(&m_scene, &dir.path().join("m-flow"), &[]);
    let (ka, kb) = (
        a["permeability_m2"].as_f64().unwrap(),
        b["permeability_m2"].as_f64().unwrap(),
    );
    assert!((ka / kb - 1.0).abs() < 1e-9, "{ka} vs {kb}");
    // Metres, water, millidarcy: an SI run.
    assert!(ka > 1e-14 && ka < 1e-11, "{ka}");
    assert_eq!(a["length_unit"], "m");
    assert_eq!(a["units"]["permeability_m2"], "m^2");
    assert_eq!(a["density_kg_per_m2"], 1000.0);
    assert!(
        (a["permeability_mD"].as_f64().unwrap() * 9.869233e-16 / ka - 1.0).abs() < 1e-9,
        "{a:#}"
    );
}

#[test]
fn a_packing_without_a_unit_warns_and_is_reduced() {
    let dir = tempfile::tempdir().unwrap();
    let toml = dir.path().join("bare.toml");
    square_packing(&toml, None, 8.0, 0.25);
    let scene = dir.path().join("bare.h5");
    let o = mesh(&toml, &scene);
    let err = stderr(&o);
    assert!(
        err.contains("warning") && err.contains("bare.toml") && err.contains("length_unit"),
        "{err}"
    );
    assert_eq!(
        porekit::io::scene_file::read_root_attr(&scene, "length_unit").unwrap(),
        porekit::io::AttrValue::Str("reduced".into())
    );
}

#[test]
fn an_unknown_length_unit_is_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let toml = dir.path().join("furlong.toml");
    square_packing(&toml, Some("furlong"), 8.0, 0.25);
    let scene = dir.path().join("furlong.h5");
    let o = porekit(&["mesh", "--packing", s(&toml), "-o", s(&scene)]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let err = stderr(&o);
    for needle in ["furlong.toml", "length_unit", "\"furlong\"", "\"reduced\""] {
        assert!(err.contains(needle), "no {needle}: {err}");
    }
    assert!(!err.contains("panicked"), "{err}");
    assert!(!scene.exists());
    assert!(stdout(&o).is_empty(), "{}", stdout(&o));
}

#[test]
fn each_stage_prints_one_result_line_on_stdout() {
    let dir = tempfile::tempdir().unwrap();
    let toml = dir.path().join("pack.toml");
    square_packing(&toml, Some("mm"), 8.0, 0.25);
    let scene = dir.path().join("pack.h5");
    let o = mesh(&toml, &scene);
    let info: Value =
        serde_json::from_slice(&porekit(&["info", s(&scene), "--json"]).stdout).unwrap();
    assert_eq!(
        stdout(&o),
        format!(
            "particles = {} fluid + {} solid, porosity = {:.4}, scene = {}\n",
            info["particles_fluid"],
            info["particles_solid"],
            info["porosity"].as_f64().unwrap(),
            scene.display()
        )
    );
    // The log stays on stderr.
    assert!(stderr(&o).contains("2D scene:"), "{}", stderr(&o));

    let out = dir.path().join("flow");
    let (o, j) = flow(&scene, &out, &[]);
    assert_eq!(
        stdout(&o),
        format!(
            "k = {:.4e} m^2 ({:.4e} mD), converged, {} iterations\n",
            j["permeability_m2"].as_f64().unwrap(),
            j["permeability_mD"].as_f64().unwrap(),
            j["iterations"]
        )
    );
    assert!(stderr(&o).contains("wrote"), "{}", stderr(&o));
    // Quiet runs still print the result.
    let o = porekit(&["-q", "flow", s(&scene), "-o", s(&out), "--force"]);
    assert_ok(&o);
    assert_eq!(stdout(&o).lines().count(), 1, "{}", stdout(&o));
    assert!(stdout(&o).starts_with("k = "), "{}", stdout(&o));

    let sc = common::channel_scene(dir.path(), 4);
    let out = dir.path().join("drain");
    let o = porekit(&[
        "relperm",
        &sc,
        "-o",
        s(&out),
        "--process",
        "drainage",
        "--permeability",
        "1e-11",
        "--max-steps",
        "100",
    ]);
    assert_ok(&o);
    let j = json(&out.join("relperm.json"));
    assert_eq!(
        stdout(&o),
        format!(
            "residual saturation = {:.4} ({}), recovery factor = {:.4}, not converged\n",
            j["residual_saturation"].as_f64().unwrap(),
            j["residual_phase"].as_str().unwrap(),
            j["recovery_factor"].as_f64().unwrap()
        )
    );
}
