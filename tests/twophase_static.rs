//! Static two-phase validation (VALIDATION T1-T3): Young-Laplace droplets and sessile-drop
//! contact angles with the pairwise-force model, in reduced units (spacing 1).

mod common;

use porekit::math::{Real, Vector};
use porekit::solvers::flow::{DensityMethod, FlowParams, FlowSolver, Interface};

fn two_phase_params<const D: usize>(sigma: Real, theta: Real, c: Real) -> FlowParams<D> {
    FlowParams {
        density: 1.0,
        viscosity: 1.0,
        body_acceleration: Vector::<D>::zeros(),
        sound_speed: c,
        background_pressure: 0.0,
        skin: 0.39,
        density_error_limit: 0.2,
        density_method: if std::env::var("SUM").is_ok() { DensityMethod::Summation } else { DensityMethod::Continuity },
        shifting: 0.0,
        interface: Some(Interface {
            density: 1.0,
            viscosity: 1.0,
            sigma,
            contact_angle_deg: theta,
            pair_cutoff: std::env::var("RC").map(|r| r.parse().unwrap()).unwrap_or(porekit::solvers::flow::DEFAULT_PAIR_CUTOFF),
        }),
    }
}

/// Mean EOS pressure inside (r < R - 5) and outside (r > R + 5) a droplet of phase 0 of
/// radius `r_drop` at the centre of a periodic box, averaged over the second half of `t_end`.
fn droplet_pressure_jump<const D: usize>(r_drop: Real, t_end: Real) -> Real {
    let length = (2.0 * r_drop + 20.0).round();
    let scene = common::fluid_box::<D>(length, 1.0, std::env::var("RATIO").map(|r| r.parse().unwrap()).unwrap_or(1.3));
    let centre = Vector::<D>::repeat(0.5 * length);
    let phase: Vec<u8> = scene.particles.positions[..scene.particles.n_fluid]
        .iter()
        .map(|x| u8::from((x - centre).norm() >= r_drop))
        .collect();
    let mut s = FlowSolver::with_phases(&scene, two_phase_params::<D>(1.0, 90.0, 10.0), phase)
        .unwrap();
    let (mut sum, mut count) = (0.0, 0);
    let samples = 200;
    for k in 1..=samples {
        s.advance_to(t_end * k as Real / samples as Real).unwrap();
        s.check().unwrap();
        if k > samples / 2 {
            let (mut pin, mut nin, mut pout, mut nout) = (0.0, 0, 0.0, 0);
            for i in 0..s.n_fluid {
                let r = s.domain.min_image(s.positions[i] - centre).norm();
                if r < r_drop - 5.0 {
                    pin += s.pressure[i];
                    nin += 1;
                } else if r > r_drop + 5.0 {
                    pout += s.pressure[i];
                    nout += 1;
                }
            }
            let jump = pin / nin as Real - pout / nout as Real;
            if k % 10 == 0 { eprintln!("R {r_drop} t {:.1} dp {jump:.5} steps {} ke {:.3e}", s.time, s.steps, s.kinetic_energy()); }
            sum += jump;
            count += 1;
        }
    }
    sum / count as Real
}

#[test]
fn young_laplace_2d() {
    let radii = [8.0, 12.0, 16.0];
    let jumps: Vec<Real> = radii.iter().map(|&r| droplet_pressure_jump::<2>(r, 400.0)).collect();
    eprintln!("{jumps:?}");
    // least squares dp = a + sigma / R
    let x: Vec<Real> = radii.iter().map(|r| 1.0 / r).collect();
    let n = x.len() as Real;
    let (mx, my) = (x.iter().sum::<Real>() / n, jumps.iter().sum::<Real>() / n);
    let sxy: Real = x.iter().zip(&jumps).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: Real = x.iter().map(|a| (a - mx) * (a - mx)).sum();
    let slope = sxy / sxx;
    eprintln!("slope {slope} intercept {}", my - slope * mx);
    assert!((slope - 1.0).abs() < 0.05, "sigma measured {slope}, set 1");
}
