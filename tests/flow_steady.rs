//! The steady Stokes solver (`porekit flow --solver steady`): plane Poiseuille flow,
//! independence of the thread count and of the initial guess, a periodic rock-like image
//! through the command line, mass conservation on it and its independence of where the
//! period is cut, the permeability tensor of a square array, and agreement with
//! the Lagrangian solver (a slit, and a sphere array after a long run).

mod common;

use porekit::io::image::{write_png, write_tiff_stack, RawImage};
use porekit::kernel::KernelKind;
use porekit::math::{Real, Vector};
use porekit::random::Rng;
use porekit::scene::Scene;
use porekit::solvers::integrator::FlowSolver;
use porekit::solvers::krylov::{Method, Stop};
use porekit::solvers::plan::{plan_run, RunSpec};
use porekit::solvers::steady::StokesSystem;
use serde_json::Value;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

/// Stabilisation of the command line's default (`pipeline::flow::SteadySpec`).
const ALPHA: Real = 0.001;
/// Coarse pressure correction of the command line's default (`pipeline::flow::SteadySpec`).
const COARSE_BLOCK: usize = 8;

/// The command line's default method (`pipeline::flow::SteadySpec`).
fn gmres() -> Method {
    Method::Gmres {
        restart: 30,
        augment: 3,
    }
}

/// Steady permeability (m^2, or spacing^2 in reduced units) along x.
fn steady_k<const D: usize>(scene: &Scene<D>, rho: Real, mu: Real, g: Real, tol: Real) -> Real {
    let mut system = StokesSystem::new(scene, rho, mu, ALPHA, COARSE_BLOCK).unwrap();
    let mut drive = Vector::<D>::zeros();
    drive[0] = g;
    let stop = Stop::new(tol, 20_000);
    let sol = system.solve(drive, None, Vec::new(), gmres(), stop, 0, |_, _| {
        ControlFlow::Continue(())
    });
    assert!(sol.outcome.converged, "{:?}", sol.outcome);
    mu * sol.darcy_velocity[0] / (rho * g)
}

/// Plane Poiseuille flow in a slit of 24 spacings: k = b^2 / 12 within 1 % (the Lagrangian
/// solver's tolerance for the same case, docs/validation.md).
#[test]
fn slit_matches_plane_poiseuille() {
    let b = 12.0;
    let scene = common::slit_scene_2d(b, 0.5, 4.0, KernelKind::WendlandC2, 1.3);
    let k = steady_k(&scene, 1.0, 0.25, 0.0045, 1e-10);
    let err = k / (b * b / 12.0) - 1.0;
    eprintln!("slit: k = {k:.6}, analytic 12, error {:+.3} %", 100.0 * err);
    assert!(err.abs() < 0.01, "k {k}");
}

/// A periodic 2D image of random overlapping disks (`n` pixels square, solid value 255).
fn disk_image(n: usize, disks: usize, radius: Real, seed: u64) -> RawImage {
    let mut rng = Rng::new(seed);
    let mut next = || rng.uniform();
    let centres: Vec<(Real, Real)> = (0..disks)
        .map(|_| (n as Real * next(), n as Real * next()))
        .collect();
    let mut data = Vec::with_capacity(n * n);
    for y in 0..n {
        for x in 0..n {
            let (px, py) = (x as Real + 0.5, y as Real + 0.5);
            let solid = centres.iter().any(|&(cx, cy)| {
                // Periodic distance, so the image tiles.
                let dx = ((px - cx).abs()).min(n as Real - (px - cx).abs());
                let dy = ((py - cy).abs()).min(n as Real - (py - cy).abs());
                dx * dx + dy * dy < radius * radius
            });
            data.push(if solid { 255 } else { 0 });
        }
    }
    RawImage {
        dims: vec![n, n],
        data,
        bits: 8,
    }
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Mesh `image` (voxel 1e-5 m, periodic on every side) and return the scene's path.
fn mesh_periodic(dir: &Path, name: &str, image: &RawImage) -> PathBuf {
    let png = dir.join(format!("{name}.png"));
    write_png(&png, image).unwrap();
    let scene = dir.join(format!("{name}.h5"));
    common::mesh_periodic_image(&png, &scene);
    scene
}

/// The scene of `image` meshed periodic, with the solid beyond the kernel's reach dropped as
/// `porekit flow` does.
fn disk_scene(image: &RawImage) -> Scene<2> {
    let dir = tempfile::tempdir().unwrap();
    let path = mesh_periodic(dir.path(), "disks", image);
    let mut scene = porekit::io::scene_file::read_scene::<2>(&path).unwrap();
    let support = scene.kernel.support_factor() * scene.smoothing_length;
    porekit::seeding::drop_solid_beyond(&mut scene, support).unwrap();
    scene
}

fn flow_json(args: &[&str], out: &Path) -> Value {
    let o = common::porekit(args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&std::fs::read(out.join("flow.json")).unwrap()).unwrap()
}

/// The rock-like image converges through the command line, and the result names the solver,
/// the iterations and a residual below the tolerance.
#[test]
fn periodic_rock_like_image_converges_with_its_residual_reported() {
    let dir = tempfile::tempdir().unwrap();
    let scene = mesh_periodic(dir.path(), "disks", &disk_image(64, 14, 6.0, 7));
    let out = dir.path().join("flow");
    let j = flow_json(
        &["flow", s(&scene), "-o", s(&out), "--tolerance", "1e-6"],
        &out,
    );
    eprintln!(
        "disks 64^2: k = {} px^2, {} iterations, residual {}, {} s",
        j["permeability_reduced"], j["iterations"], j["residual"], j["wall_s"]
    );
    assert_eq!(j["solver"], "steady");
    assert_eq!(j["converged"], true);
    let residual = j["residual"].as_f64().unwrap();
    assert!(residual > 0.0 && residual < 1e-6, "{j:#}");
    assert!(j["iterations"].as_u64().unwrap() >= 10, "{j:#}");
    assert!(j["permeability_reduced"].as_f64().unwrap() > 0.0);
}

/// The coarse pressure correction keeps the iterations nearly flat as the domain grows:
/// periodic random-disk images of 100 and 200 pixels square with the same disks (radius 6,
/// porosity about 0.6). Without it the larger image takes far more (the pressure has to
/// cross twice as many pores), and with it k is the same within the tolerance.
#[test]
fn steady_iterations_barely_grow_with_the_domain() {
    let solve = |n: usize, disks: usize, block: usize| {
        let scene = disk_scene(&disk_image(n, disks, 6.0, 11));
        let (rho, mu, g) = (1.0, 0.25, 1e-3);
        let mut system = StokesSystem::new(&scene, rho, mu, ALPHA, block).unwrap();
        let drive = Vector::<2>::new(g, 0.0);
        let stop = Stop::new(1e-3, 20_000);
        let sol = system.solve(drive, None, Vec::new(), gmres(), stop, 0, |_, _| {
            ControlFlow::Continue(())
        });
        assert!(sol.outcome.converged, "{:?}", sol.outcome);
        (
            mu * sol.darcy_velocity[0] / (rho * g),
            sol.outcome.iterations,
        )
    };
    let (k_small, small) = solve(100, 45, COARSE_BLOCK);
    let (k_large, large) = solve(200, 181, COARSE_BLOCK);
    let (k_small_plain, small_plain) = solve(100, 45, 0);
    let (k_large_plain, large_plain) = solve(200, 181, 0);
    eprintln!(
        "iterations 100^2 -> 200^2: {small} -> {large} with the coarse correction, \
         {small_plain} -> {large_plain} without; k {k_small:.4e} {k_large:.4e} against \
         {k_small_plain:.4e} {k_large_plain:.4e} m^2"
    );
    assert!((large as Real) < 1.25 * small as Real, "{small} -> {large}");
    assert!(
        (large_plain as Real) > 1.5 * small_plain as Real,
        "{small_plain} -> {large_plain}"
    );
    for (k, plain) in [(k_small, k_small_plain), (k_large, k_large_plain)] {
        assert!((k / plain - 1.0).abs() < 2e-3, "{k} against {plain}");
    }
}

/// The steady k is the same to the bit on one thread as on two, and within 1e-8 from a
/// random initial guess.
#[test]
fn steady_k_is_independent_of_threads_and_initial_guess() {
    let scene = disk_scene(&disk_image(48, 8, 5.0, 11));
    let (rho, mu, g) = (1000.0, 1e-3, 1e-2);
    let stop = Stop::new(1e-11, 20_000);
    let mut system = StokesSystem::new(&scene, rho, mu, ALPHA, COARSE_BLOCK).unwrap();
    let drive = Vector::<2>::new(g, 0.0);
    let mut solve = |guess: Option<&[Real]>| {
        let sol = system.solve(drive, guess, Vec::new(), gmres(), stop, 0, |_, _| {
            ControlFlow::Continue(())
        });
        assert!(sol.outcome.converged, "{:?}", sol.outcome);
        sol.darcy_velocity[0]
    };
    let two = solve(None);
    let one_thread = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let one = one_thread.install(|| solve(None));
    assert_eq!(
        one.to_bits(),
        two.to_bits(),
        "1 thread {one:e}, 2 threads {two:e}"
    );
    let mut rng = Rng::new(3);
    let guess: Vec<Real> = (0..3 * scene.particles.n_fluid + 1)
        .map(|_| rng.uniform() - 0.5)
        .collect();
    let from_guess = solve(Some(&guess));
    let diff = (from_guess / two - 1.0).abs();
    eprintln!("random initial guess: relative change of k {diff:.2e}");
    assert!(diff < 1e-8, "k {from_guess:e} vs {two:e}");
}

/// No mass is created or lost on a periodic rock-like image: the pressure-level multiplier
/// vanishes (a solver whose continuity rows do not sum to zero needs it as a uniform source,
/// and the flux then drifts along the flow), and the Darcy velocity through each quarter of
/// the domain along the flow equals the whole domain's within 0.5 %.
#[test]
fn steady_flow_conserves_mass_on_a_rock_like_image() {
    let scene = disk_scene(&disk_image(64, 14, 6.0, 7));
    let (rho, mu, g) = (1000.0, 1e-3, 1e-2);
    let mut system = StokesSystem::new(&scene, rho, mu, ALPHA, COARSE_BLOCK).unwrap();
    let stop = Stop::new(1e-8, 20_000);
    let sol = system.solve(
        Vector::<2>::new(g, 0.0),
        None,
        Vec::new(),
        gmres(),
        stop,
        0,
        |_, _| ControlFlow::Continue(()),
    );
    assert!(sol.outcome.converged, "{:?}", sol.outcome);
    let (lo, hi) = (scene.domain.min[0], scene.domain.max[0]);
    let slabs = 4;
    let mut flux = vec![0.0; slabs];
    for (x, v) in scene.particles.positions.iter().zip(&sol.velocity) {
        let s = (((x[0] - lo) / (hi - lo)) * slabs as Real).floor() as usize;
        flux[s.min(slabs - 1)] += v[0];
    }
    let mean = flux.iter().sum::<Real>() / slabs as Real;
    let spread: Vec<Real> = flux.iter().map(|f| f / mean - 1.0).collect();
    eprintln!(
        "gauge share {:.1e}, slab flux / mean - 1: {spread:+.4?}",
        sol.gauge_share
    );
    assert!(sol.gauge_share < 1e-8, "gauge share {:e}", sol.gauge_share);
    assert!(spread.iter().all(|d| d.abs() < 0.005), "{spread:?}");
}

/// `image` shifted periodically by `shift` pixels along x.
fn rolled(image: &RawImage, shift: usize) -> RawImage {
    let (nx, ny) = (image.dims[0], image.dims[1]);
    let mut data = vec![0; nx * ny];
    for y in 0..ny {
        for x in 0..nx {
            data[y * nx + (x + shift) % nx] = image.data[y * nx + x];
        }
    }
    RawImage {
        dims: image.dims.clone(),
        data,
        bits: image.bits,
    }
}

/// A periodic image is the same medium wherever its period is cut: shifted along the flow,
/// it keeps every pore voxel as fluid and gives the same k (to 1e-8). Pore that reaches the
/// flow-axis faces and joins the rest only across them is part of the connected pore space.
#[test]
fn steady_k_does_not_depend_on_where_the_period_is_cut() {
    let image = disk_image(64, 14, 6.0, 7);
    let (rho, mu, g) = (1000.0, 1e-3, 1e-2);
    let k_of = |scene: &Scene<2>| steady_k(scene, rho, mu, g, 1e-10);
    let base = disk_scene(&image);
    let k = k_of(&base);
    for shift in [16, 32, 48] {
        let scene = disk_scene(&rolled(&image, shift));
        let k_shifted = k_of(&scene);
        eprintln!(
            "shift {shift}: {} against {} fluid particles, k {k_shifted:.8e} against {k:.8e}",
            scene.particles.n_fluid, base.particles.n_fluid
        );
        assert_eq!(
            scene.particles.n_fluid, base.particles.n_fluid,
            "shift {shift}"
        );
        assert!(
            (k_shifted / k - 1.0).abs() < 1e-8,
            "shift {shift}: {k_shifted} vs {k}"
        );
    }
}

/// `--axis all` on a square cylinder array: the tensor is diagonal (off-diagonal terms below
/// 1 % of the diagonal) and isotropic (k_xx = k_yy to 1e-4: the array is symmetric under
/// swapping x and y, up to its voxelisation).
#[test]
fn tensor_of_a_square_array_is_diagonal_and_isotropic() {
    let dir = tempfile::tempdir().unwrap();
    let n = 40;
    let r = n as Real * (0.2 / std::f64::consts::PI).sqrt();
    let mut data = Vec::with_capacity(n * n);
    for y in 0..n {
        for x in 0..n {
            let (dx, dy) = (x as Real + 0.5 - 20.0, y as Real + 0.5 - 20.0);
            data.push(if dx * dx + dy * dy < r * r { 255 } else { 0 });
        }
    }
    let image = RawImage {
        dims: vec![n, n],
        data,
        bits: 8,
    };
    let scene = mesh_periodic(dir.path(), "cell", &image);
    let out = dir.path().join("flow");
    let j = flow_json(&["flow", s(&scene), "-o", s(&out), "--axis", "all"], &out);
    let t: Vec<Vec<Real>> = serde_json::from_value(j["permeability_tensor_m2"].clone()).unwrap();
    let off = j["off_diagonal_ratio"].as_f64().unwrap();
    eprintln!("tensor {t:?}, off-diagonal ratio {off:.2e}");
    assert_eq!(j["converged"], true);
    assert!(off < 0.01, "off-diagonal ratio {off}");
    assert!((t[0][0] / t[1][1] - 1.0).abs() < 1e-4, "{t:?}");
}

/// The Lagrangian solver run to steady state and the steady solve give the same
/// permeability on plane Poiseuille flow within 0.5 % (the Lagrangian rows slide past each
/// other, the steady solve keeps the lattice frozen).
#[test]
#[ignore = "validation"]
fn steady_and_lagrangian_agree_on_a_slit() {
    let b = 12.0;
    let scene = common::slit_scene_2d(b, 0.5, 4.0, KernelKind::WendlandC2, 1.3);
    let (rho, mu, g) = (1.0, 0.25, 0.0045);
    let steady = steady_k(&scene, rho, mu, g, 1e-10);
    let spec = RunSpec {
        density: rho,
        viscosity: mu,
        acceleration: Some(g),
        tolerance: 1e-6,
        ..RunSpec::default()
    };
    let (params, ctl) = plan_run(&scene, &spec, 0);
    let mut solver = FlowSolver::new(&scene, params).unwrap();
    let out = solver
        .run_to_steady(&ctl, |_, _| std::ops::ControlFlow::Continue(()))
        .unwrap();
    assert!(out.converged);
    let lagrangian = mu * solver.darcy_velocity()[0] / (rho * g);
    let diff = steady / lagrangian - 1.0;
    eprintln!(
        "slit: steady {steady:.5}, Lagrangian {lagrangian:.5} ({} steps): {:+.3} %",
        solver.steps,
        100.0 * diff
    );
    assert!(
        diff.abs() < 0.005,
        "steady {steady} vs Lagrangian {lagrangian}"
    );
}

/// Steady permeability (m^2) along x of `scene` with the fluid particles at `positions`
/// (scene order), pressure stabilisation `alpha`.
fn steady_k_at<const D: usize>(
    scene: &Scene<D>,
    positions: Vec<Vector<D>>,
    (rho, mu, g): (Real, Real, Real),
    alpha: Real,
) -> Real {
    let mut moved = scene.clone();
    moved.particles.positions = positions;
    let mut system = StokesSystem::new(&moved, rho, mu, alpha, COARSE_BLOCK).unwrap();
    let mut drive = Vector::<D>::zeros();
    drive[0] = g;
    let stop = Stop::new(1e-9, 50_000);
    let sol = system.solve(drive, None, Vec::new(), gmres(), stop, 0, |_, _| {
        ControlFlow::Continue(())
    });
    assert!(sol.outcome.converged, "{:?}", sol.outcome);
    mu * sol.darcy_velocity[0] / (rho * g)
}

/// Lagrangian permeability of the sphere cell after `steps` steps with `spec`, and the steady
/// solve on the particles where the run left them (stabilisation 3e-4, a third of the
/// default, so that its bias stays well inside the differences compared).
fn after_long_run(scene: &Scene<3>, spec: &RunSpec, steps: usize) -> (Real, Real) {
    let (params, _) = plan_run(scene, spec, 0);
    let fluid = (
        params.density,
        params.viscosity,
        params.body_acceleration[0],
    );
    let mut solver = FlowSolver::new(scene, params).unwrap();
    for _ in 0..steps {
        let dt = solver.stable_dt();
        solver.step(dt).unwrap();
    }
    solver.check().unwrap();
    let (rho, mu, g) = fluid;
    let lagrangian = mu * solver.darcy_velocity()[0] / (rho * g);
    let positions = solver.in_scene_order(&solver.positions);
    (lagrangian, steady_k_at(scene, positions, fluid, 3e-4))
}

/// A long Lagrangian run on a small sphere array (24 000 steps) stays within 3 % of the
/// steady solve on the scene, where without the transport velocity and the held mean density
/// it drifts more than 5 % below it (docs/steady-stokes.md, *Long-run drift*: the drift left
/// in 3D is the particles' arrangement; the steady solve on the run's own particles is
/// printed beside it).
#[test]
#[ignore = "validation"]
fn a_long_lagrangian_run_stays_near_the_steady_solve_on_a_sphere_array() {
    let dir = tempfile::tempdir().unwrap();
    let tif = dir.path().join("cell.tif");
    write_tiff_stack(&tif, &common::arrays::array_image(3, 0.216, 12)).unwrap();
    let file = dir.path().join("cell.h5");
    common::mesh_periodic_image(&tif, &file);
    let mut scene = porekit::io::scene_file::read_scene::<3>(&file).unwrap();
    let support = scene.kernel.support_factor() * scene.smoothing_length;
    porekit::seeding::drop_solid_beyond(&mut scene, support).unwrap();
    let steps = 24_000;
    let old = RunSpec {
        transport_velocity: 0.0,
        ..RunSpec::default()
    };
    // The two runs are independent; side by side they keep both cores busy, which one run
    // on this small cell does not.
    let ((lagrangian, steady), (old_lagrangian, old_steady)) = std::thread::scope(|scope| {
        let new = scope.spawn(|| after_long_run(&scene, &RunSpec::default(), steps));
        let old = scope.spawn(|| after_long_run(&scene, &old, steps));
        (new.join().unwrap(), old.join().unwrap())
    });
    let (params, _) = plan_run(&scene, &RunSpec::default(), 0);
    let fluid = (
        params.density,
        params.viscosity,
        params.body_acceleration[0],
    );
    let on_scene = steady_k_at(&scene, scene.particles.positions.clone(), fluid, 3e-4);
    let pct = |a: Real, b: Real| 100.0 * (a / b - 1.0);
    eprintln!(
        "sphere cell after {steps} steps: steady on the scene {on_scene:.5e}; Lagrangian {lagrangian:.5e} ({:+.2} %), steady on its particles {steady:.5e} ({:+.2} %); without the transport velocity {old_lagrangian:.5e} ({:+.2} %), steady on its particles {old_steady:.5e} ({:+.2} %)",
        pct(lagrangian, on_scene), pct(steady, on_scene), pct(old_lagrangian, on_scene), pct(old_steady, on_scene)
    );
    let (drift, old_drift) = (lagrangian / on_scene - 1.0, old_lagrangian / on_scene - 1.0);
    assert!(
        drift.abs() < 0.03,
        "Lagrangian {lagrangian} vs steady {on_scene}"
    );
    assert!(
        old_drift < -0.05,
        "without the transport velocity the run should drift further: {old_drift}"
    );
}
