#[path = "../tests/common/mod.rs"]
mod common;
use porekit::kernel::KernelKind;
use porekit::solvers::flow::{plan_run, FlowSolver, RunSpec};
fn main() {
    let g: f64 = std::env::args().nth(1).unwrap().parse().unwrap();
    let scene = common::slit_scene_2d(12.0, 0.5, 4.0, KernelKind::WendlandC2, 1.3);
    let c: Option<f64> = std::env::args().nth(2).map(|s| s.parse().unwrap()); let pbr: Option<f64> = std::env::args().nth(3).map(|s| s.parse().unwrap()); let spec = RunSpec { density: 1.0, viscosity: 0.25, acceleration: Some(g), sound_speed: c, background_pressure_ratio: pbr, tolerance: 1e-9, max_steps: 6000, ..RunSpec::default() };
    let (params, ctl) = plan_run(&scene, &spec, 0);
    println!("c = {} pb = {} window {}", params.sound_speed, params.background_pressure, ctl.window);
    let mut s = FlowSolver::new(&scene, params).unwrap();
    let out = s.run_to_steady(&ctl, |s, smp| if smp.step % 50 == 0 || true { println!("t={:.1} k={:.4} dens_err={:.2e} dt={:.3e}", smp.time, 0.25 * smp.darcy_velocity / g, smp.max_density_error, s.stable_dt()); }).unwrap();
    println!("converged {}", out.converged);
}
