//! S1: plane Poiseuille flow in a slit (VALIDATION S1; seed 002 Table 1).

mod common;

use porekit::kernel::KernelKind;
use porekit::math::Vector;
use porekit::solvers::flow::{FlowParams, FlowSolver, SteadyControl};

#[test]
fn slit_table1_mean_velocity_and_permeability() {
    let (b, dx, nu) = (12.0, 0.5, 0.25);
    let scene = common::slit_scene_2d(b, dx, 4.0, KernelKind::WendlandC2, 1.3);
    for (g, u_ref) in [(0.0045, 0.216), (0.0063, 0.3024), (0.0089, 0.4272)] {
        let u_max = g * b * b / (8.0 * nu);
        let params = FlowParams::<2> {
            density: 1.0,
            viscosity: nu,
            body_acceleration: Vector::<2>::new(g, 0.0),
            sound_speed: 10.0 * u_max,
            background_pressure: 0.05 * (10.0 * u_max).powi(2),
            skin: 0.3 * 0.65,
            density_error_limit: 0.1,
        };
        let mut solver = FlowSolver::new(&scene, params).unwrap();
        let ctl = SteadyControl { tolerance: 1e-5, window: 0.1 * b * b / nu, max_steps: 200_000, axis: 0, samples_per_window: 10 };
        let out = solver.run_to_steady(&ctl, |_, _| {}).unwrap();
        let u = solver.darcy_velocity()[0]; // porosity 1: the domain is the open slit
        let k = nu * u / g;
        eprintln!("g={g}: u={u:.5} (ref {u_ref}), k={k:.4}, steps {}, converged {}", solver.steps, out.converged);
        assert!(out.converged);
        assert!((u / u_ref - 1.0).abs() < 0.01, "mean velocity {u} vs {u_ref}");
        assert!((k / 12.0 - 1.0).abs() < 0.01, "k {k} vs 12");
    }
}
