//! Periodic cylinder (2D) / sphere (3D) array permeability vs resolution.
#[path = "../tests/common/mod.rs"]
mod common;
use porekit::solvers::flow::{plan_run, FlowSolver, RunSpec};
use std::time::Instant;
fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let dim: usize = a[0].parse().unwrap();
    let c: f64 = a[1].parse().unwrap();
    let n: usize = a[2].parse().unwrap();
    let k_ref: f64 = a[3].parse().unwrap(); // k / L^2
    let tol: f64 = a.get(4).map(|s| s.parse().unwrap()).unwrap_or(1e-4);
    let pb: Option<f64> = std::env::var("PB").ok().map(|s| s.parse().unwrap()); let dm = if std::env::var("SUM").is_ok() { porekit::solvers::flow::DensityMethod::Summation } else { porekit::solvers::flow::DensityMethod::Continuity }; let spec = RunSpec { density: 1.0, viscosity: 0.1, tolerance: tol, background_pressure_ratio: pb, density_method: dm, ..RunSpec::default() };
    let t = Instant::now();
    let (k, steps, nf, conv) = if dim == 2 {
        let (scene, radius) = common::array_scene::<2>(c, 1.0, n);
        let (p, ctl) = plan_run(&scene, &spec, 0);
        eprintln!("c={} pb={} g={} window={} relax {:?}", p.sound_speed, p.background_pressure, p.body_acceleration[0], ctl.window, scene.report);
        let g = p.body_acceleration[0];
        let mut s = FlowSolver::new(&scene, p).unwrap();
        let verbose = std::env::var("VERBOSE").is_ok();
        let o = s.run_to_steady(&ctl, |s, m| if verbose && m.step % 10 == 0 { {
            let inside = (0..s.n_fluid).filter(|&i| (s.positions[i] - porekit::math::Vector::<2>::repeat(0.5)).norm() < radius).count();
            let near = (0..s.n_fluid).filter(|&i| (s.positions[i] - porekit::math::Vector::<2>::repeat(0.5)).norm() < radius + 0.5 / n as f64).count();
            eprintln!("t={:.4} k={:.4e} derr={:.2e} vmax={:.2e} inside {inside} within half spacing {near}", m.time, 0.1 * m.darcy_velocity / g, m.max_density_error, s.max_speed()) } }).unwrap();
        if verbose {
            let mut hist = vec![0usize; 12];
            let mut vhist = vec![0.0f64; 12];
            for i in 0..s.n_fluid {
                let r = (s.positions[i] - porekit::math::Vector::<2>::repeat(0.5)).norm();
                let b = (((r - radius) * n as f64) * 2.0).floor();
                if b >= 0.0 && (b as usize) < 12 { hist[b as usize] += 1; vhist[b as usize] += s.velocity[i].norm(); }
            }
            let mut h0 = vec![0usize; 12];
            for i in 0..scene.particles.n_fluid { let r = (scene.particles.positions[i] - porekit::math::Vector::<2>::repeat(0.5)).norm(); let b = (((r - radius) * n as f64) * 2.0).floor(); if b >= 0.0 && (b as usize) < 12 { h0[b as usize] += 1; } }
            eprintln!("radial histogram (half-spacing bins) start {h0:?}\n end {hist:?}");
            eprintln!("mean speed per bin {:?}", vhist.iter().zip(&hist).map(|(v, &c)| format!("{:.2e}", v / c.max(1) as f64)).collect::<Vec<_>>());
        }
        (0.1 * s.darcy_velocity()[0] / g, s.steps, s.n_fluid, o.converged)
    } else {
        let (scene, _) = common::array_scene::<3>(c, 1.0, n);
        let (p, ctl) = plan_run(&scene, &spec, 0);
        let g = p.body_acceleration[0];
        let mut s = FlowSolver::new(&scene, p).unwrap();
        let o = s.run_to_steady(&ctl, |_, _| {}).unwrap();
        (0.1 * s.darcy_velocity()[0] / g, s.steps, s.n_fluid, o.converged)
    };
    println!("dim {dim} c {c} n {n}: k/L^2 = {k:.5e} ref {k_ref:.5e} error {:+.2} %  fluid {nf} steps {steps} converged {conv} wall {:.1} s", 100.0 * (k / k_ref - 1.0), t.elapsed().as_secs_f64());
}
