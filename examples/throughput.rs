//! Flow-step throughput on a body-force slit (fluid particle-steps per second), for the cost
//! per step against particle count, for what the skipped work saves, and for profiling.
//!
//! `cargo run --release --example throughput -- DIM LENGTH APERTURE STEPS [ACCELERATION] [MODE]`
//! (spacing 1, rho 1, nu 0.25, g 1e-4 by default; 2D: LENGTH x APERTURE spacings, 3D:
//! LENGTH x APERTURE x LENGTH, walls across the aperture). MODE:
//! - `single` (default): the single-phase step (one or two sweeps, as `porekit flow` picks);
//! - `two-sweeps`: the single-phase step with two sweeps;
//! - `rebuild`: `single` with the neighbour lists rebuilt every step (no skin reuse);
//! - `two-phase`: the lower half of the slit phase 0, the upper half phase 1 (equal
//!   densities and viscosities, sigma 0.01, 90 degrees), pair forces on, two sweeps (as
//!   `porekit relperm`).

use porekit::math::Real;
use porekit::physics::pairforce::DEFAULT_PAIR_CUTOFF;
use porekit::seeding::SlitScene;
use porekit::solvers::integrator::FlowSolver;
use porekit::solvers::model::Model;
use porekit::solvers::params::{Interface, Sweeps, TwoPhaseParams};
use porekit::solvers::plan::{plan_run, RunSpec};
use std::time::Instant;

fn run<const D: usize>(length: Real, aperture: Real, steps: usize, g: Real, mode: &str) {
    let two_phase = mode == "two-phase";
    let scene = SlitScene {
        // Two-phase walls carry the adhesion to the pair-force reach.
        solid_reach: if two_phase { DEFAULT_PAIR_CUTOFF } else { 0.0 },
        ..SlitScene::new(aperture, length, 1.0)
    }
    .build::<D>()
    .unwrap();
    let spec = RunSpec {
        density: 1.0,
        viscosity: 0.25,
        acceleration: Some(g),
        ..RunSpec::default()
    };
    let (mut params, _) = plan_run(&scene, &spec, 0);
    if mode == "rebuild" {
        params.skin = 0.0;
    }
    if mode == "two-sweeps" || two_phase {
        params.sweeps = Sweeps::Two;
    }
    let nf = scene.particles.n_fluid;
    let (walls, line) = (scene.particles.len() - nf, format!("dim {D} mode {mode}"));
    if two_phase {
        let interface = Interface {
            density: 1.0,
            viscosity: 0.25,
            sigma: 0.01,
            contact_angle_deg: 90.0,
            pair_cutoff: DEFAULT_PAIR_CUTOFF,
        };
        let phase = scene.particles.positions[..nf]
            .iter()
            .map(|x| u8::from(x[1] > 0.5 * aperture))
            .collect();
        let params = TwoPhaseParams {
            flow: params,
            interface,
        };
        let solver = FlowSolver::with_phases(&scene, params, phase).unwrap();
        time_steps(solver, steps, walls, &line);
    } else {
        time_steps(
            FlowSolver::new(&scene, params).unwrap(),
            steps,
            walls,
            &line,
        );
    }
}

/// Time `steps` steps of `solver` (after one warm-up step) and print the throughput.
fn time_steps<const D: usize, M: Model<D>>(
    mut solver: FlowSolver<D, M>,
    steps: usize,
    walls: usize,
    line: &str,
) {
    let nf = solver.n_fluid;
    let dt = solver.stable_dt();
    // One step first, so the timing leaves out the first touch of the work arrays.
    solver.step(dt).unwrap();
    let start = Instant::now();
    for _ in 0..steps {
        solver.step(dt).unwrap();
    }
    let seconds = start.elapsed().as_secs_f64();
    println!(
        "{line} fluid {nf} wall {walls} steps {steps} builds {} seconds {seconds:.3} \
         us/step {:.1} fluid-ps/s {:.3e}",
        solver.neighbor_builds,
        1e6 * seconds / steps as Real,
        (nf * steps) as Real / seconds
    );
    println!(
        "  seconds by part (with the warm-up step): {:?}",
        solver.timings
    );
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() < 4 {
        eprintln!(
            "usage: throughput DIM LENGTH APERTURE STEPS [ACCELERATION] [single|two-sweeps|rebuild|two-phase]"
        );
        std::process::exit(1);
    }
    let length: Real = args[1].parse().expect("LENGTH");
    let aperture: Real = args[2].parse().expect("APERTURE");
    let steps: usize = args[3].parse().expect("STEPS");
    let g: Real = args
        .get(4)
        .map_or(1e-4, |a| a.parse().expect("ACCELERATION"));
    let mode = args.get(5).map_or("single", |m| m.as_str());
    assert!(
        ["single", "two-sweeps", "rebuild", "two-phase"].contains(&mode),
        "unknown mode {mode}"
    );
    // On a pool worker, as `porekit` runs its commands.
    let pool = rayon::ThreadPoolBuilder::new().build().unwrap();
    pool.install(|| match args[0].as_str() {
        "2" => run::<2>(length, aperture, steps, g, mode),
        "3" => run::<3>(length, aperture, steps, g, mode),
        d => panic!("DIM must be 2 or 3, not {d}"),
    })
}
