//! `porekit flow` through the binary: the bad-input and failure contract (exit 1
//! naming the file or flag and value, nothing written; exit 2 on instability with the step,
//! the cause and the last good state) and what a good run writes.

use porekit::io::image::{write_png, RawImage};
use serde_json::Value;
use std::path::Path;
use std::process::Output;

mod common;
use common::porekit;

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A 2D slit 40 x 16 px (12 px open between 2 px walls), meshed periodic along x.
fn slit_scene(dir: &Path) -> std::path::PathBuf {
    let (w, h) = (40usize, 16usize);
    let data = (0..w * h)
        .map(|k| if k / w < 2 || k / w >= h - 2 { 255 } else { 0 })
        .collect();
    let png = dir.join("slit.png");
    write_png(
        &png,
        &RawImage {
            dims: vec![w, h],
            data,
            bits: 8,
        },
    )
    .unwrap();
    let scene = dir.join("slit.h5");
    let o = porekit(&[
        "mesh",
        "--image",
        s(&png),
        "--voxel-size",
        "1e-5",
        "--buffer",
        "0",
        "-o",
        s(&scene),
    ]);
    assert!(o.status.success(), "mesh failed: {}", stderr(&o));
    scene
}

/// Exit 1, stderr naming every needle, no panic, no flow.json.
fn assert_bad(o: &Output, needles: &[&str], out: &Path) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(1), "expected exit 1: {err}");
    assert!(!err.contains("panicked"), "{err}");
    for n in needles {
        assert!(err.contains(n), "stderr does not mention {n:?}: {err}");
    }
    assert!(
        !out.join("flow.json").exists(),
        "flow.json written on bad input"
    );
}

#[test]
fn bad_input_exits_1_naming_file_flag_and_value() {
    let dir = tempfile::tempdir().unwrap();
    let scene = slit_scene(dir.path());
    let out = dir.path().join("out");
    let not_scene = dir.path().join("notes.h5");
    std::fs::write(&not_scene, b"not an HDF5 file\n").unwrap();
    assert_bad(
        &porekit(&["flow", s(&not_scene), "-o", s(&out)]),
        &["notes.h5"],
        &out,
    );
    let missing = dir.path().join("missing.h5");
    assert_bad(
        &porekit(&["flow", s(&missing), "-o", s(&out)]),
        &["missing.h5"],
        &out,
    );
    for (flag, value) in [
        ("--sweeps", "3"),
        ("--tolerance", "2"),
        ("--density-method", "guess"),
        ("--shifting", "1.5"),
        ("--transport-velocity", "-0.5"),
        ("--transport-velocity", "11"),
        ("--transport-velocity", "NaN"),
        ("--transport-velocity", "on"),
        ("--max-steps", "0"),
        ("--solver", "implicit"),
        ("--max-iterations", "0"),
        ("--restart", "0"),
        ("--augment", "101"),
        ("--stabilisation", "-0.5"),
    ] {
        let o = porekit(&["flow", s(&scene), "-o", s(&out), flag, value]);
        assert_bad(&o, &[flag, value], &out);
    }
    // The slit has walls across y: no flow can be driven along it.
    let o = porekit(&["flow", s(&scene), "-o", s(&out), "--axis", "y"]);
    assert_bad(&o, &["slit.h5", "not periodic along y"], &out);
}

/// One sweep far beyond its stable cell Reynolds number (`--sweeps 1` with a sound speed 40x
/// the stable one): exit 2 naming the step and the cause, the last good state in state.h5,
/// no flow.json.
#[test]
fn instability_exits_2_with_the_last_good_state() {
    let dir = tempfile::tempdir().unwrap();
    let scene = slit_scene(dir.path());
    let out = dir.path().join("unstable");
    // Reduced water: h = 1.3e-5 m, nu = 1e-6 m^2/s; Re_h = c h / nu = 40 at c = 3.08 m/s.
    let o = porekit(&[
        "flow",
        s(&scene),
        "-o",
        s(&out),
        "--solver",
        "lagrangian",
        "--sweeps",
        "1",
        "--sound-speed",
        "3.08",
        "--max-steps",
        "20000",
        "--tolerance",
        "1e-12",
    ]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "expected exit 2: {err}");
    assert!(err.contains("unstable at step"), "{err}");
    assert!(err.contains("state.h5"), "{err}");
    assert!(out.join("state.h5").exists());
    assert!(!out.join("flow.json").exists());
}

/// The default run at creeping flow is the steady solve: flow.json names the solver, the
/// iterations and a residual below the tolerance, with the slit's permeability.
#[test]
fn default_run_is_steady_and_reports_its_residual() {
    let dir = tempfile::tempdir().unwrap();
    let scene = slit_scene(dir.path());
    let out = dir.path().join("ok");
    let o = porekit(&["flow", s(&scene), "-o", s(&out), "--tolerance", "1e-8"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let j: Value = serde_json::from_slice(&std::fs::read(out.join("flow.json")).unwrap()).unwrap();
    assert_eq!(j["solver"], "steady", "{j:#}");
    assert_eq!(j["converged"], true, "{j:#}");
    let residual = j["residual"].as_f64().unwrap();
    assert!(residual > 0.0 && residual < 1e-8, "{j:#}");
    assert!(j["iterations"].as_u64().unwrap() > 0, "{j:#}");
    // Slit of aperture b = 12 px of 1e-5 m in a 16 px image: k = phi b^2 / 12 within 2 %.
    let k = j["permeability_m2"].as_f64().unwrap();
    let b = 12e-5;
    let k_ref = (12.0 / 16.0) * b * b / 12.0;
    assert!((k / k_ref - 1.0).abs() < 0.02, "k {k:e} vs {k_ref:e}");
    let history = std::fs::read_to_string(out.join("history.csv")).unwrap();
    assert!(
        history.starts_with("iteration,relative_residual,"),
        "{history}"
    );
    assert!(out.join("state.h5").exists());
    let plot = std::fs::read_to_string(out.join("convergence.svg")).unwrap();
    for text in ["relative residual", "tolerance 1e-8"] {
        assert!(plot.contains(text), "convergence.svg lacks {text}");
    }
    // The k panel is there when the history has a permeability column filled.
    let has_k = history.lines().skip(1).any(|l| !l.ends_with(','));
    assert_eq!(plot.contains("permeability k (m^2)"), has_k);
    assert!(!plot.contains("not converged"));
    assert!(out.join("convergence.png").is_file());
}

/// A Lagrangian run: flow.json with the permeability in m^2 and mD, the step scheme it chose
/// (one sweep: the default drive keeps the cell Reynolds number at 2), and history.csv.
#[test]
fn lagrangian_run_reports_permeability_and_its_step_scheme() {
    let dir = tempfile::tempdir().unwrap();
    let scene = slit_scene(dir.path());
    let out = dir.path().join("ok");
    let o = porekit(&["flow", s(&scene), "-o", s(&out), "--solver", "lagrangian"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let j: Value = serde_json::from_slice(&std::fs::read(out.join("flow.json")).unwrap()).unwrap();
    assert_eq!(j["converged"], true, "{j:#}");
    assert_eq!(j["sweeps_per_step"], 1, "{j:#}");
    assert!(
        (j["cell_reynolds"].as_f64().unwrap() - 2.0).abs() < 1e-9,
        "{j:#}"
    );
    // Slit of aperture b = 12 px of 1e-5 m in a 16 px image: k = phi b^2 / 12 within 2 %.
    let k = j["permeability_m2"].as_f64().unwrap();
    let b = 12e-5;
    let k_ref = (12.0 / 16.0) * b * b / 12.0;
    assert!((k / k_ref - 1.0).abs() < 0.02, "k {k:e} vs {k_ref:e}");
    let md = j["permeability_mD"].as_f64().unwrap();
    assert!((md * 9.869233e-16 / k - 1.0).abs() < 1e-6, "mD {md} vs {k}");
    assert_eq!(j["solver"], "lagrangian", "{j:#}");
    assert!(out.join("history.csv").exists());
    let plot = std::fs::read_to_string(out.join("convergence.svg")).unwrap();
    assert!(plot.contains("Lagrangian flow along") && plot.contains("step"));
    assert!(out.join("convergence.png").is_file());
}

/// `porekit --threads 2 ARGS` with progress lines every `every` seconds off a terminal
/// (`POREKIT_PROGRESS_EVERY`), `RUST_LOG` as given (unset when `None`).
fn porekit_logged(every: &str, rust_log: Option<&str>, args: &[&str]) -> Output {
    let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_porekit"));
    cmd.args(["--threads", "2"])
        .args(args)
        .env("HDF5_USE_FILE_LOCKING", "FALSE")
        .env("POREKIT_PROGRESS_EVERY", every)
        .env_remove("RUST_LOG");
    if let Some(filters) = rust_log {
        cmd.env("RUST_LOG", filters);
    }
    cmd.output().expect("cannot start porekit")
}

/// The counts of the progress lines `  [PREFIX]UNIT N  NAME VALUE / TOL  ...` on stderr
/// (`prefix` may be empty), checking that each names the stop test's measure and tolerance.
fn progress_counts(err: &str, prefix: &str, unit: &str, measure: &str, tol: &str) -> Vec<u64> {
    let start = format!("  {prefix}{unit} ");
    err.lines()
        .filter_map(|l| l.strip_prefix(&start))
        .map(|rest| {
            let (count, rest) = rest.trim_start().split_once("  ").unwrap();
            assert!(
                rest.starts_with(&format!("{measure} ")) && rest.contains(&format!(" / {tol}")),
                "{rest}"
            );
            count.parse().unwrap()
        })
        .collect()
}

/// Off a terminal, progress is plain lines on stderr (here one per sample or iteration): for
/// the steady and the Lagrangian flow solvers and for relperm's drainage and steady state,
/// each with its stop test's measure against the tolerance. Stdout carries only the result
/// line; `-q` and `RUST_LOG=porekit::progress=off` hide the lines, and `RUST_LOG` overrides
/// the default level.
#[test]
fn progress_lines_go_to_stderr_and_stdout_keeps_the_result_line() {
    let dir = tempfile::tempdir().unwrap();
    let scene = slit_scene(dir.path());
    let out = dir.path().join("out");
    let one_result_line = |o: &Output, start: &str| {
        assert!(o.status.success(), "{}", stderr(o));
        let text = String::from_utf8_lossy(&o.stdout);
        assert_eq!(text.lines().count(), 1, "stdout: {text}");
        assert!(text.starts_with(start), "stdout: {text}");
    };
    let increasing = |counts: &[u64], at_least: usize| {
        assert!(counts.len() >= at_least, "{counts:?}");
        assert!(counts.windows(2).all(|w| w[0] < w[1]), "{counts:?}");
    };

    let steady = ["flow", s(&scene), "-o", s(&out), "--force"];
    let o = porekit_logged("0", None, &steady);
    one_result_line(&o, "k = ");
    let err = stderr(&o);
    increasing(
        &progress_counts(&err, "", "iteration", "residual", "1.0e-3"),
        2,
    );
    // Without the variable, a line every 5 s: none in a run this short.
    let o = porekit(&steady);
    one_result_line(&o, "k = ");
    assert!(!stderr(&o).contains("  iteration "), "{}", stderr(&o));

    let lagrangian = [
        "flow",
        s(&scene),
        "-o",
        s(&out),
        "--force",
        "--solver",
        "lagrangian",
        "--max-steps",
        "300",
    ];
    let o = porekit_logged("0", None, &lagrangian);
    one_result_line(&o, "k = ");
    let steps = progress_counts(&stderr(&o), "", "step", "dk/k", "1.0e-4");
    increasing(&steps, 3);
    assert_eq!(steps[0], 0);

    let mut quiet = vec!["-q"];
    quiet.extend(lagrangian);
    let o = porekit_logged("0", None, &quiet);
    one_result_line(&o, "k = ");
    // Only the warning that the capped run did not converge.
    assert!(
        stderr(&o).lines().all(|l| l.starts_with("warning: ")),
        "{}",
        stderr(&o)
    );
    let o = porekit_logged("0", Some("porekit::progress=off,info"), &lagrangian);
    one_result_line(&o, "k = ");
    assert!(!stderr(&o).contains("  step "), "{}", stderr(&o));
    assert!(stderr(&o).contains("wrote"), "{}", stderr(&o));
    // RUST_LOG over the default level: debug lines, and over -q.
    let debug_line = "beyond the kernel reach are not simulated";
    assert!(!stderr(&o).contains(debug_line), "{}", stderr(&o));
    let o = porekit_logged("0", Some("porekit=debug"), &quiet);
    one_result_line(&o, "k = ");
    assert!(stderr(&o).contains(debug_line), "{}", stderr(&o));

    let channel = common::channel_scene(dir.path(), 4);
    let relperm = |process: &str| {
        let mut args = vec![
            "relperm",
            channel.as_str(),
            "-o",
            s(&out),
            "--force",
            "--process",
            process,
            "--permeability",
            "1e-11",
            "--max-steps",
            "100",
        ];
        if process == "steady-state" {
            args.extend(["--saturations", "0.5"]);
        }
        porekit_logged("0", None, &args)
    };
    let o = relperm("drainage");
    one_result_line(&o, "residual saturation = ");
    // The initial sample and the one at the step cap at least.
    increasing(&progress_counts(&stderr(&o), "", "step", "dS", "1.0e-3"), 2);
    let o = relperm("steady-state");
    one_result_line(&o, "kr curves do not cross, 1 saturation points");
    increasing(
        &progress_counts(&stderr(&o), "S_w = 0.5 (1/1): ", "step", "dq/q", "1.0e-3"),
        2,
    );
}
