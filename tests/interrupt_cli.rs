//! Stop signals: `porekit flow` stopped by SIGINT or SIGTERM writes its state, a checkpoint
//! and a flow.json marked interrupted and exits 130 or 143; a steady solve or a Lagrangian
//! run resumed from its checkpoint ends on the uninterrupted run's result, bit for bit, and a
//! checkpoint of another solver, scene, axis or setting is refused.

mod common;

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A 32 x 32 periodic image with two solid disks, meshed into `dir/scene.h5`.
fn scene(dir: &Path) -> PathBuf {
    common::disks_scene(dir, 32, &[(10.0, 12.0, 6.0), (24.0, 22.0, 5.0)]).1
}

fn spawn(args: &[&str]) -> Child {
    Command::new(env!("CARGO_BIN_EXE_porekit"))
        .args(["--threads", "2", "-q"])
        .args(args)
        .env("HDF5_USE_FILE_LOCKING", "FALSE")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("cannot start porekit")
}

fn signal(child: &Child, name: &str) {
    let ok = Command::new("kill")
        .args(["-s", name, &child.id().to_string()])
        .status()
        .expect("cannot run kill")
        .success();
    assert!(ok, "kill -s {name} failed");
}

/// Wait until `path` exists (the run is past that point), for at most a minute.
fn wait_for(path: &Path, child: &mut Child) {
    let start = Instant::now();
    while !path.exists() {
        assert!(
            child.try_wait().unwrap().is_none(),
            "porekit ended before writing {}",
            path.display()
        );
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "no {}",
            path.display()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Run porekit with `args`, send signal `name` half a second after it has created
/// `out_dir`, and return its exit code and stderr.
fn signal_once_running(args: &[&str], out_dir: &Path, name: &str) -> (Option<i32>, String) {
    let mut child = spawn(args);
    wait_for(out_dir, &mut child);
    std::thread::sleep(Duration::from_millis(500));
    signal(&child, name);
    let out = child.wait_with_output().unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn flow_json(dir: &Path) -> Value {
    serde_json::from_slice(&std::fs::read(dir.join("flow.json")).unwrap()).unwrap()
}

/// SIGINT stops a steady solve at once: exit 130, state and flow.json marked interrupted, a
/// checkpoint at a GMRES restart with the search directions carried past it. `--resume` continues from it, and the result equals an
/// uninterrupted solve of the same number of iterations to the bit. The tolerance is out of
/// reach, so the solve runs until it is stopped, wherever the machine's speed puts it.
#[test]
fn sigint_checkpoints_a_steady_solve_and_resume_repeats_it_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let scene = scene(dir.path());
    let cut = dir.path().join("cut");
    let common_flags = ["--restart", "20", "--tolerance", "1e-300"];
    let mut child = spawn(
        &[
            &["flow", s(&scene), "-o", s(&cut), "--checkpoint-every", "0"][..],
            &common_flags,
            &["--max-iterations", "100000000"],
        ]
        .concat(),
    );
    wait_for(&cut.join("checkpoint.h5"), &mut child);
    signal(&child, "INT");
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "{err}");
    assert!(err.contains("SIGINT") && err.contains("--resume"), "{err}");
    let j = flow_json(&cut);
    assert_eq!(j["interrupted"], true, "{j}");
    assert_eq!(j["converged"], false, "{j}");
    assert!(cut.join("state.h5").is_file() && cut.join("history.csv").is_file());
    let saved = porekit::io::checkpoint::read_checkpoint(&cut.join("checkpoint.h5")).unwrap();
    assert!(
        saved.iterations > 0 && saved.iterations.is_multiple_of(20),
        "{saved:?}"
    );
    // Loose GMRES (the default) carries the corrections of earlier cycles past a restart.
    assert_eq!(saved.method, "lgmres(20,3) coarse 8");
    assert_eq!(saved.directions.len(), (saved.iterations / 20).min(3));

    // Resume to a cap 60 iterations past the checkpoint, and solve the same cap in one go.
    let cap = (saved.iterations + 60).to_string();
    let resumed = common::porekit(
        &[
            &["-q", "flow", s(&scene), "-o", s(&cut), "--resume"][..],
            &common_flags,
            &["--max-iterations", &cap],
        ]
        .concat(),
    );
    assert!(
        resumed.status.success(),
        "{}",
        String::from_utf8_lossy(&resumed.stderr)
    );
    let whole = dir.path().join("whole");
    let once = common::porekit(
        &[
            &["-q", "flow", s(&scene), "-o", s(&whole)][..],
            &common_flags,
            &["--max-iterations", &cap],
        ]
        .concat(),
    );
    assert!(
        once.status.success(),
        "{}",
        String::from_utf8_lossy(&once.stderr)
    );
    let (a, b) = (flow_json(&cut), flow_json(&whole));
    assert_eq!(a["resumed_from_iteration"], saved.iterations, "{a}");
    assert_eq!(a["iterations"], b["iterations"]);
    let bits = |j: &Value| j["permeability_m2"].as_f64().unwrap().to_bits();
    assert_eq!(
        bits(&a),
        bits(&b),
        "{} vs {}",
        a["permeability_m2"],
        b["permeability_m2"]
    );
    assert_eq!(a["residual"], b["residual"]);
    // A finished solve removes its checkpoint, so a later --resume cannot pick up a stale one.
    assert!(!cut.join("checkpoint.h5").exists());
}

/// SIGTERM stops a Lagrangian run at its next sample: exit 143, flow.json marked
/// interrupted, the state written.
#[test]
fn sigterm_stops_a_lagrangian_run_with_its_state_written() {
    let dir = tempfile::tempdir().unwrap();
    let scene = scene(dir.path());
    let out_dir = dir.path().join("run");
    let (code, err) = signal_once_running(
        &[
            "flow",
            s(&scene),
            "-o",
            s(&out_dir),
            "--solver",
            "lagrangian",
            "--tolerance",
            "1e-15",
            "--max-steps",
            "100000000",
        ],
        &out_dir,
        "TERM",
    );
    assert_eq!(code, Some(143), "{err}");
    let j = flow_json(&out_dir);
    assert_eq!(j["interrupted"], true, "{j}");
    assert!(j["runs"][0]["steps"].as_u64().unwrap() > 0, "{j}");
    assert!(out_dir.join("state.h5").is_file());
    let kind = porekit::io::checkpoint::checkpoint_kind(&out_dir.join("checkpoint.h5")).unwrap();
    assert_eq!(kind, porekit::io::checkpoint::CheckpointKind::Lagrangian);
}

/// SIGINT stops a drainage between samples (the solver checks the stop after every step):
/// exit 130, relperm.json marked interrupted and not converged, the state and CSV written.
#[test]
fn sigint_stops_a_drainage_with_its_results_written() {
    let dir = tempfile::tempdir().unwrap();
    let scene = common::channel_scene(dir.path(), 6);
    let out_dir = dir.path().join("drain");
    let (code, err) = signal_once_running(
        &[
            "relperm",
            &scene,
            "-o",
            s(&out_dir),
            "--process",
            "drainage",
            "--permeability",
            "1e-10",
            "--max-steps",
            "100000000",
        ],
        &out_dir,
        "INT",
    );
    assert_eq!(code, Some(130), "{err}");
    assert!(
        !err.contains("--max-steps"),
        "no step-cap warning on a stop: {err}"
    );
    let j: Value =
        serde_json::from_slice(&std::fs::read(out_dir.join("relperm.json")).unwrap()).unwrap();
    assert_eq!(j["interrupted"], true, "{j}");
    assert_eq!(j["converged"], false, "{j}");
    assert!(out_dir.join("state.h5").is_file() && out_dir.join("relperm.csv").is_file());
}

fn assert_ok(o: &std::process::Output) {
    common::assert_ok(o)
}

/// Exit 1 with a message that contains every one of `words`.
fn assert_refused(o: &std::process::Output, words: &[&str]) {
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    for w in words {
        assert!(err.contains(w), "no {w:?} in: {err}");
    }
}

/// The words of a command line (the test paths hold no spaces).
fn words(line: &str) -> Vec<String> {
    line.split_whitespace().map(str::to_string).collect()
}

fn refs(v: &[String]) -> Vec<&str> {
    v.iter().map(String::as_str).collect()
}

fn velocity_bits(state: &Path) -> Vec<u64> {
    porekit::io::scene_file::read_particle_field(state, "velocity")
        .unwrap()
        .iter()
        .map(|v| v.to_bits())
        .collect()
}

/// A Lagrangian run to its step cap; the same run stopped by SIGINT after its first
/// checkpoint (one per sample with `--checkpoint-every 0`) and resumed: flow.json's k, the
/// step and neighbour-build counts and every velocity in state.h5 equal the uninterrupted
/// run's to the bit. The tolerance is out of reach, so both runs end at the cap.
#[test]
fn sigint_checkpoints_a_lagrangian_run_and_resume_repeats_it_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let scene = scene(dir.path());
    let run = |out: &Path, more: &[&str]| -> Vec<String> {
        let mut args: Vec<String> = ["flow", s(&scene), "-o", s(out), "--solver", "lagrangian"]
            .iter()
            .map(|a| a.to_string())
            .collect();
        args.extend(
            ["--tolerance", "1e-12", "--max-steps", "12000"]
                .iter()
                .chain(more)
                .map(|a| a.to_string()),
        );
        args
    };

    let whole = dir.path().join("whole");
    let mut args = vec!["-q".to_string()];
    args.extend(run(&whole, &[]));
    assert_ok(&common::porekit(&refs(&args)));

    let cut = dir.path().join("cut");
    let mut child = spawn(&refs(&run(&cut, &["--checkpoint-every", "0"])));
    wait_for(&cut.join("checkpoint.h5"), &mut child);
    signal(&child, "INT");
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "{err}");
    assert!(err.contains("--resume"), "{err}");
    assert_eq!(flow_json(&cut)["interrupted"], true);
    let saved = cut.join("checkpoint.h5");
    let kept = dir.path().join("kept.h5");
    std::fs::copy(&saved, &kept).unwrap();

    let mut args = vec!["-q".to_string()];
    args.extend(run(&cut, &["--resume"]));
    assert_ok(&common::porekit(&refs(&args)));
    let (a, b) = (flow_json(&cut), flow_json(&whole));
    assert!(a["resumed_from_step"].as_u64().unwrap() > 0, "{a}");
    assert_eq!(b["resumed_from_step"], Value::Null);
    for key in ["steps", "neighbor_builds", "converged", "simulated_time_s"] {
        assert_eq!(a[key], b[key], "{key}");
    }
    let bits = |j: &Value| j["permeability_m2"].as_f64().unwrap().to_bits();
    assert_eq!(
        bits(&a),
        bits(&b),
        "{} vs {}",
        a["permeability_m2"],
        b["permeability_m2"]
    );
    assert!(velocity_bits(&cut.join("state.h5")) == velocity_bits(&whole.join("state.h5")));
    assert!(!saved.exists(), "a finished run removes its checkpoint");

    // The kept checkpoint is refused by name for another axis, setting, scene or solver,
    // and a refused resume leaves it in place and writes nothing.
    let other = dir.path().join("other");
    std::fs::create_dir(&other).unwrap();
    std::fs::copy(&kept, other.join("checkpoint.h5")).unwrap();
    let resume = |more: &[&str]| {
        let mut args = vec!["-q".to_string()];
        args.extend(run(&other, &[&["--resume"][..], more].concat()));
        common::porekit(&refs(&args))
    };
    assert_refused(
        &resume(&["--axis", "y"]),
        &["checkpoint.h5", "along x", "--axis"],
    );
    assert_refused(
        &resume(&["--viscosity", "0.002"]),
        &["checkpoint.h5", "viscosity_pa_s", "1e-3", "2e-3"],
    );
    let edited = dir.path().join("edited.h5");
    std::fs::copy(&scene, &edited).unwrap();
    hdf5::File::append(&edited)
        .unwrap()
        .new_attr::<u64>()
        .create("note")
        .and_then(|a| a.write_scalar(&1))
        .unwrap();
    let mut args = vec!["-q".to_string()];
    args.extend(run(&other, &["--resume"]));
    args[2] = s(&edited).to_string();
    assert_refused(
        &common::porekit(&refs(&args)),
        &["checkpoint.h5", "another scene file", "SHA-256"],
    );
    let steady = porekit::io::checkpoint::Checkpoint {
        iterations: 20,
        method: "gmres(20)".into(),
        tolerance: 1e-4,
        axis: 0,
        unknowns: vec![0.0; 3],
        directions: Vec::new(),
        wall_s: 0.0,
    };
    let steady_dir = dir.path().join("steady");
    std::fs::create_dir(&steady_dir).unwrap();
    porekit::io::checkpoint::write_checkpoint(&steady_dir.join("checkpoint.h5"), &steady).unwrap();
    let mut args = vec!["-q".to_string()];
    args.extend(run(&steady_dir, &["--resume"]));
    assert_refused(
        &common::porekit(&refs(&args)),
        &["checkpoint.h5", "steady solver", "--solver steady"],
    );
    let left: Vec<_> = std::fs::read_dir(&other)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(left, ["checkpoint.h5"], "a refused resume writes nothing");
    assert_eq!(
        std::fs::read(other.join("checkpoint.h5")).unwrap(),
        std::fs::read(&kept).unwrap()
    );
}

fn read(path: &Path) -> Vec<u8> {
    std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn relperm_json(dir: &Path) -> Value {
    serde_json::from_slice(&read(&dir.join("relperm.json"))).unwrap()
}

/// Run `args` (relperm, output `cut`) with a checkpoint at every sample, SIGINT it once
/// `ready` accepts the checkpoint, and check the stop: exit 130, relperm.json marked
/// interrupted, the checkpoint kept.
fn interrupt_relperm(args: &[String], cut: &Path, ready: impl Fn(&Path) -> bool) {
    let mut all = args.to_vec();
    all.extend(["--checkpoint-every".to_string(), "0".to_string()]);
    let mut child = spawn(&refs(&all));
    let checkpoint = cut.join("checkpoint.h5");
    let start = Instant::now();
    loop {
        wait_for(&checkpoint, &mut child);
        if ready(&checkpoint) {
            break;
        }
        assert!(child.try_wait().unwrap().is_none(), "porekit ended first");
        assert!(start.elapsed() < Duration::from_secs(60), "never ready");
        std::thread::sleep(Duration::from_millis(20));
    }
    signal(&child, "INT");
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "{err}");
    assert!(err.contains("--resume"), "{err}");
    assert_eq!(relperm_json(cut)["interrupted"], true);
    assert!(checkpoint.is_file());
}

/// The files of a finished relperm run in `a` and `b` agree to the bit: the CSV history,
/// every velocity and phase of the state, and the keys of relperm.json that are not timings.
fn assert_same_relperm(a: &Path, b: &Path, keys: &[&str]) {
    assert_eq!(read(&a.join("relperm.csv")), read(&b.join("relperm.csv")));
    assert!(velocity_bits(&a.join("state.h5")) == velocity_bits(&b.join("state.h5")));
    let phase = |d: &Path| {
        porekit::io::scene_file::read_extra_fields(&d.join("state.h5"))
            .unwrap()
            .into_iter()
            .find(|(n, _)| n == "phase")
            .unwrap()
            .1
    };
    assert_eq!(phase(a), phase(b));
    // Step timings are wall-clock measurements: left out of the comparison.
    let without_timings = |mut j: Value| {
        for p in j["points"].as_array_mut().into_iter().flatten() {
            p.as_object_mut().unwrap().remove("step_wall_s");
        }
        j
    };
    let (ja, jb) = (
        without_timings(relperm_json(a)),
        without_timings(relperm_json(b)),
    );
    assert!(ja["resumed_from_step"].as_u64().unwrap() > 0, "{ja}");
    for key in keys {
        assert_eq!(ja[key], jb[key], "{key}");
    }
    assert!(
        !a.join("checkpoint.h5").exists(),
        "a finished run removes its checkpoint"
    );
}

/// A drainage with --vtk stopped by SIGINT after its first checkpoint and resumed ends on
/// the uninterrupted run's results to the bit, its frame series included.
#[test]
fn sigint_checkpoints_a_drainage_and_resume_repeats_it_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let scene = common::channel_scene(dir.path(), 6);
    let args = |out: &Path| {
        words(&format!(
            "relperm {scene} -o {} --process drainage --permeability 1e-10 --max-steps 1500 \
             --tolerance 1e-9 --vtk --frame-every 3",
            s(out)
        ))
    };
    let whole = dir.path().join("whole");
    let mut quiet = vec!["-q".to_string()];
    quiet.extend(args(&whole));
    assert_ok(&common::porekit(&refs(&quiet)));
    let cut = dir.path().join("cut");
    interrupt_relperm(&args(&cut), &cut, |_| true);
    assert_ok(&common::porekit(&refs(&resumed(args(&cut)))));
    let keys = [
        "steps",
        "recovery_factor",
        "residual_saturation",
        "breakthrough_time_s",
        "final_saturation_wetting",
        "capillary_number",
        "neighbor_builds",
        "wall_field_fits",
    ];
    assert_same_relperm(&cut, &whole, &keys);
    assert_eq!(
        read(&cut.join("series.pvd")),
        read(&whole.join("series.pvd"))
    );
}

/// A steady-state run of two saturations stopped inside the second and resumed ends on the
/// uninterrupted run's points to the bit. A weak interface and drive keep the sound speed
/// low, so each point takes several samples within its step cap.
#[test]
fn sigint_checkpoints_a_steady_state_run_and_resume_repeats_it_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let scene = scene(dir.path());
    let args = |out: &Path| {
        words(&format!(
            "relperm {} -o {} --process steady-state --permeability 1e-9 --saturations 0.3,0.6 \
             --max-steps 800 --tolerance 1e-9 --interfacial-tension 1e-4 --acceleration 1",
            s(&scene),
            s(out)
        ))
    };
    let whole = dir.path().join("whole");
    let mut quiet = vec!["-q".to_string()];
    quiet.extend(args(&whole));
    assert_ok(&common::porekit(&refs(&quiet)));
    let cut = dir.path().join("cut");
    // Stop once the first point is finished: the checkpoint is then inside the second.
    interrupt_relperm(&args(&cut), &cut, |path| {
        porekit::io::checkpoint::read_run_checkpoint(path)
            .is_ok_and(|c| c.u64("point_index").is_ok_and(|i| i == 1))
    });
    assert_ok(&common::porekit(&refs(&resumed(args(&cut)))));
    assert_same_relperm(&cut, &whole, &["points", "capillary_number", "kr_crossing"]);
}

/// Start `args` with a checkpoint at every point, let it run `secs` past its first
/// checkpoint, stop it with SIGINT (exit 130) and return the stopped run's checkpoint path.
fn run_then_stop(args: &[String], out: &Path, secs: f64) -> PathBuf {
    let mut all = args.to_vec();
    all.extend(["--checkpoint-every".to_string(), "0".to_string()]);
    let mut child = spawn(&refs(&all));
    let checkpoint = out.join("checkpoint.h5");
    wait_for(&checkpoint, &mut child);
    std::thread::sleep(Duration::from_secs_f64(secs));
    signal(&child, "INT");
    let o = child.wait_with_output().unwrap();
    assert_eq!(
        o.status.code(),
        Some(130),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    checkpoint
}

/// `args` quiet and with `--resume`.
fn resumed(args: Vec<String>) -> Vec<String> {
    let mut all = vec!["-q".to_string()];
    all.extend(args);
    all.push("--resume".into());
    all
}

/// A time-stepping run of `flags(step cap)` into `out`, stopped 1.2 s past its first
/// checkpoint and resumed for 100 more steps; returns the wall seconds its checkpoint held.
fn stop_and_resume_steps(flags: impl Fn(&str) -> Vec<String>, out: &Path) -> f64 {
    let checkpoint = run_then_stop(&flags("100000000"), out, 1.2);
    let file = porekit::io::checkpoint::read_run_checkpoint(&checkpoint).unwrap();
    let (before, step) = (file.f64("wall_s").unwrap(), file.u64("step").unwrap());
    assert!(before >= 1.0, "checkpoint wall_s {before}");
    assert_ok(&common::porekit(&refs(&resumed(flags(
        &(step + 100).to_string(),
    )))));
    before
}

/// `wall_s` after `--resume` counts the sessions before the stop: each checkpoint stores the
/// wall seconds so far, and the resumed run's JSON (and its per-second rates) go on from
/// them. Before, a run stopped after a minute and resumed for a second reported one second.
#[test]
fn wall_s_after_resume_counts_the_time_before_the_stop() {
    let dir = tempfile::tempdir().unwrap();
    let scene = scene(dir.path());
    let wall = |j: &Value| j["wall_s"].as_f64().unwrap();

    // Steady solve: the checkpoint written at the stop holds the time so far.
    let steady = dir.path().join("steady");
    let flags = |out: &Path, cap: &str| {
        words(&format!(
            "flow {} -o {} --restart 20 --tolerance 1e-300 --max-iterations {cap}",
            s(&scene),
            s(out)
        ))
    };
    let checkpoint = run_then_stop(&flags(&steady, "100000000"), &steady, 1.2);
    let saved = porekit::io::checkpoint::read_checkpoint(&checkpoint).unwrap();
    assert!(saved.wall_s >= 1.0, "{saved:?}");
    // An interrupted flow.json holds each axis's run under `runs`.
    let stopped = wall(&flow_json(&steady)["runs"][0]);
    assert_ok(&common::porekit(&refs(&resumed(flags(
        &steady,
        &(saved.iterations + 20).to_string(),
    )))));
    let j = flow_json(&steady);
    assert!(
        wall(&j) >= saved.wall_s && wall(&j) >= 0.9 * stopped,
        "resumed wall_s {} < {} before the stop",
        wall(&j),
        saved.wall_s
    );

    // Lagrangian run.
    let lagrangian = dir.path().join("lagrangian");
    let flags = |cap: &str| {
        words(&format!(
            "flow {} -o {} --solver lagrangian --tolerance 1e-12 --max-steps {cap}",
            s(&scene),
            s(&lagrangian)
        ))
    };
    let before = stop_and_resume_steps(flags, &lagrangian);
    let j = flow_json(&lagrangian);
    assert!(wall(&j) >= before, "resumed wall_s {} < {before}", wall(&j));
    let rate = j["particle_steps_per_s"].as_f64().unwrap();
    let fluid = j["particles_fluid"].as_f64().unwrap_or(0.0);
    if fluid > 0.0 {
        assert!(rate <= fluid * j["steps"].as_f64().unwrap() / before, "{j}");
    }

    // A drainage.
    let channel = common::channel_scene(dir.path(), 6);
    let drainage = dir.path().join("drainage");
    let flags = |cap: &str| {
        words(&format!(
            "relperm {channel} -o {} --process drainage --permeability 1e-10 --tolerance 1e-12 \
             --max-steps {cap}",
            s(&drainage)
        ))
    };
    let before = stop_and_resume_steps(flags, &drainage);
    let j = relperm_json(&drainage);
    assert!(wall(&j) >= before, "resumed wall_s {} < {before}", wall(&j));
}

/// SIGINT during relperm's single-phase reference solve (no `--permeability`): exit 130
/// saying there is nothing to resume, and no checkpoint or relperm.json of a partial k.
#[test]
fn sigint_during_the_relperm_reference_solve_leaves_no_checkpoint() {
    let dir = tempfile::tempdir().unwrap();
    // 300 x 300 pixels, a disk in every 30-pixel cell (about 55 000 fluid particles): the
    // reference solve takes seconds, the stop comes half a second into the run.
    let disks: Vec<(f64, f64, f64)> = (0..100)
        .map(|k| {
            let (i, j) = ((k % 10) as f64, (k / 10) as f64);
            (
                30.0 * i + 15.0 + 3.0 * (j * 1.7).sin(),
                30.0 * j + 15.0,
                9.0 + 3.0 * (i * 0.9).cos(),
            )
        })
        .collect();
    let (_, scene) = common::disks_scene(dir.path(), 300, &disks);
    let out_dir = dir.path().join("ss");
    let (code, err) = signal_once_running(
        &[
            "relperm",
            s(&scene),
            "-o",
            s(&out_dir),
            "--process",
            "steady-state",
            "--saturations",
            "0.5",
        ],
        &out_dir,
        "INT",
    );
    assert_eq!(code, Some(130), "{err}");
    assert!(
        err.contains("single-phase reference") && err.contains("nothing to resume"),
        "{err}"
    );
    for name in ["checkpoint.h5", "relperm.json", ".porekit.lock"] {
        assert!(!out_dir.join(name).exists(), "{name} written: {err}");
    }
}
