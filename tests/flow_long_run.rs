//! Long Lagrangian runs stay on their plateau: the square cylinder array of
//! docs/steady-stokes.md, *Long-run drift* (c = 0.4, 40 voxels per cell, through the image
//! path), stepped 60 000 times past its steady state at step 4 000. With the transport
//! velocity (the default) the flow rate stays within 1 % of the plateau; without it the
//! run drifts by more than 5 %, which shows the test can fail.

mod common;

use common::arrays::array_image;
use porekit::io::image::write_png;
use porekit::io::scene_file::read_scene;
use porekit::scene::Scene;
use porekit::seeding::drop_solid_beyond;
use porekit::solvers::integrator::FlowSolver;
use porekit::solvers::plan::{plan_run, RunSpec};

/// Sangani & Acrivos (1982), k / L^2 of the square array at c = 0.4 (docs/validation.md).
const K_REF: f64 = 4.5895e-3;
/// Cell edge in voxels, voxel size (m).
const N: usize = 40;
const VOXEL: f64 = 1e-5;
const STEPS: usize = 60_000;
const PLATEAU: usize = 4_000;
/// Steps averaged at each end (the flow rate wobbles from step to step as the particles
/// stream past the cylinder).
const WINDOW: usize = 1_000;

/// The c = 0.4 cell as `porekit flow` sees it: meshed from its image, the solid trimmed to
/// the kernel reach.
fn cylinder_cell(dir: &std::path::Path) -> Scene<2> {
    let png = dir.join("cell.png");
    write_png(&png, &array_image(2, 0.4, N)).unwrap();
    let file = dir.join("cell.h5");
    common::mesh_periodic_image(&png, &file);
    let mut scene = read_scene::<2>(&file).unwrap();
    let support = scene.kernel.support_factor() * scene.smoothing_length;
    drop_solid_beyond(&mut scene, support).unwrap();
    scene
}

/// k / L^2 averaged over the `WINDOW` steps up to the plateau and up to the last step.
fn plateau_and_end(scene: &Scene<2>, spec: &RunSpec) -> (f64, f64) {
    let (params, _) = plan_run(scene, spec, 0);
    let scale = params.viscosity
        / (params.density * params.body_acceleration[0])
        / (N as f64 * VOXEL).powi(2);
    let mut s = FlowSolver::new(scene, params).unwrap();
    let (mut plateau, mut end) = (0.0, 0.0);
    for step in 1..=STEPS {
        let dt = s.stable_dt();
        s.step(dt).unwrap();
        let u = s.darcy_velocity()[0];
        if step > PLATEAU - WINDOW && step <= PLATEAU {
            plateau += u;
        }
        if step > STEPS - WINDOW {
            end += u;
        }
    }
    s.check().unwrap();
    let mean = |sum: f64| scale * sum / WINDOW as f64;
    (mean(plateau), mean(end))
}

#[test]
#[ignore = "validation"]
fn cylinder_array_stays_on_its_plateau_over_60000_steps() {
    let dir = tempfile::tempdir().unwrap();
    let scene = cylinder_cell(dir.path());
    let old = RunSpec {
        transport_velocity: 0.0,
        ..RunSpec::default()
    };
    // The two runs are independent; side by side they keep both cores busy, which one run
    // of a thousand particles does not.
    let ((plateau, end), (old_plateau, old_end)) = std::thread::scope(|scope| {
        let new = scope.spawn(|| plateau_and_end(&scene, &RunSpec::default()));
        let old = scope.spawn(|| plateau_and_end(&scene, &old));
        (new.join().unwrap(), old.join().unwrap())
    });
    let drift = end / plateau - 1.0;
    let error = end / K_REF - 1.0;
    eprintln!(
        "transport velocity: k/L^2 {plateau:.5e} at step {PLATEAU}, {end:.5e} at step {STEPS}: drift {:+.2} %, {:+.2} % against Sangani & Acrivos",
        100.0 * drift,
        100.0 * error
    );
    let old_drift = old_end / old_plateau - 1.0;
    eprintln!(
        "without it: k/L^2 {old_plateau:.5e} at step {PLATEAU}, {old_end:.5e} at step {STEPS}: drift {:+.2} %",
        100.0 * old_drift
    );
    assert!(drift.abs() < 0.01, "drift {drift}");
    assert!(error.abs() < 0.03, "k {end} vs {K_REF}");
    assert!(
        old_drift < -0.05,
        "without the transport velocity the run should drift; it moved {old_drift}"
    );
}
