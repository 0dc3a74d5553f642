//! Debug: velocity profile across the slit.
#[path = "../tests/common/mod.rs"]
mod common;
use porekit::kernel::KernelKind;
use porekit::math::Vector;
use porekit::solvers::flow::{FlowParams, FlowSolver};

fn main() {
    let args: Vec<f64> = std::env::args().skip(1).map(|a| a.parse().unwrap()).collect();
    let (b, dx, nu, g) = (12.0, 0.5, 0.25, 0.0045);
    let kind = if args.first() == Some(&1.0) { KernelKind::Quintic } else { KernelKind::WendlandC2 };
    let ratio = *args.get(1).unwrap_or(&1.3);
    let scene = common::slit_scene_2d(b, dx, 4.0, kind, ratio);
    let p = FlowParams::<2> { density: 1.0, viscosity: nu, body_acceleration: Vector::<2>::new(g, 0.0), sound_speed: *args.get(2).unwrap_or(&3.24), background_pressure: *args.get(3).unwrap_or(&0.0), skin: 0.2, density_error_limit: 0.1 };
    let mut s = FlowSolver::new(&scene, p).unwrap();
    let tend = *args.get(4).unwrap_or(&3000.0);
    let mut t = 0.0;
    while t < tend { t += tend / 10.0; s.advance_to(t).unwrap();
        let vy: f64 = (0..s.n_fluid).map(|i| s.velocity[i][1].powi(2)).sum::<f64>() / s.n_fluid as f64;
        let (_, de) = s.max_density_error();
        println!("t={t:.0} U_D/ss={:.4} vy_rms={:.2e} dens_err={de:.2e} builds={}", s.darcy_velocity()[0] / 0.216, vy.sqrt(), s.neighbor_builds); }
    let ud = s.darcy_velocity()[0]; println!("U_D={ud:.5} ratio={:.4} steps {}", ud/0.216, s.steps);
    let mut layers = std::collections::BTreeMap::new();
    for i in 0..s.n_fluid {
        let y = (s.positions[i][1] / dx).floor() as i64;
        let e = layers.entry(y).or_insert((0.0, 0));
        e.0 += s.velocity[i][0];
        e.1 += 1;
    }
    for (y, (v, n)) in layers {
        let yc = (y as f64 + 0.5) * dx;
        let exact = g * yc * (b - yc) / (2.0 * nu);
        println!("y={yc:6.2} u={:.5} exact={exact:.5} ratio={:.4}", v / n as f64, v / n as f64 / exact);
    }
    for w in 0..6 { let j = s.n_fluid + w; println!("wall {:?} p={:.3e} v={:?} n={:.4}", s.positions[j].as_slice(), s.pressure[j], s.velocity[j].as_slice(), s.number_density[j]*dx*dx); }
    println!("fluid0 n={:.4} p={:.3e}", s.number_density[0]*dx*dx, s.pressure[0]);
}
