//! Static two-phase validation with the pairwise-force model, in reduced units (spacing 1):
//! the Young-Laplace and sessile contact angle cases of docs/validation.md, and the stability
//! and conservation checks beside them.

mod common;

use porekit::kernel::KernelKind;
use porekit::math::{Real, Vector};
use porekit::physics::pairforce::DEFAULT_PAIR_CUTOFF;
use porekit::solvers::integrator::FlowSolver;
use porekit::solvers::params::{DensityMethod, FlowParams, Interface, Sweeps, TwoPhaseParams};

fn two_phase_params<const D: usize>(sigma: Real, theta: Real, c: Real) -> TwoPhaseParams<D> {
    let flow = FlowParams {
        density: 1.0,
        viscosity: 1.0,
        body_acceleration: Vector::<D>::zeros(),
        sound_speed: c,
        background_pressure: 0.0,
        skin: 0.39,
        density_error_limit: 0.2,
        density_method: DensityMethod::Continuity,
        sweeps: Sweeps::Two,
        shifting: 0.0,
        transport_pressure: 0.0,
    };
    let interface = Interface {
        density: 1.0,
        viscosity: 1.0,
        sigma,
        contact_angle_deg: theta,
        pair_cutoff: DEFAULT_PAIR_CUTOFF,
    };
    TwoPhaseParams { flow, interface }
}

/// Mean EOS pressure inside (r < R - 5) and outside (r > R + 5) a droplet of phase 0 of
/// radius `r_drop` at the centre of a periodic box `2 R + margin` wide, averaged over the
/// second half of `t_end`: 50 samples, each at the first step past its time (steps of the
/// stable length; clipping one to land on each sample time would add a step in ten in 3D).
fn droplet_pressure_jump<const D: usize>(
    r_drop: Real,
    margin: Real,
    t_end: Real,
    ratio: Real,
) -> Real {
    let length = (2.0 * r_drop + margin).round();
    let scene = common::fluid_box::<D>(length, 1.0, KernelKind::WendlandC2, ratio);
    let centre = Vector::<D>::repeat(0.5 * length);
    let phase: Vec<u8> = scene.particles.positions[..scene.particles.n_fluid]
        .iter()
        .map(|x| u8::from((x - centre).norm() >= r_drop))
        .collect();
    let mut s =
        FlowSolver::with_phases(&scene, two_phase_params::<D>(1.0, 90.0, 10.0), phase).unwrap();
    let (mut sum, mut count) = (0.0, 0);
    let samples = 100;
    for k in 1..=samples {
        while s.time < t_end * k as Real / samples as Real {
            let dt = s.stable_dt();
            s.step(dt).unwrap();
        }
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
            sum += jump;
            count += 1;
        }
    }
    sum / count as Real
}

/// Least-squares slope of `dp = a + b / R`.
fn laplace_slope(radii: &[Real], jumps: &[Real]) -> Real {
    let x: Vec<Real> = radii.iter().map(|r| 1.0 / r).collect();
    let n = x.len() as Real;
    let (mx, my) = (x.iter().sum::<Real>() / n, jumps.iter().sum::<Real>() / n);
    let sxy: Real = x.iter().zip(jumps).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: Real = x.iter().map(|a| (a - mx) * (a - mx)).sum();
    let slope = sxy / sxx;
    eprintln!("slope {slope} intercept {}", my - slope * mx);
    slope
}

/// sigma from droplets of `radii`: the slope of `dp` against `1/R` is `(D - 1) sigma`. The
/// droplets are independent runs, side by side.
fn laplace_sigma<const D: usize>(radii: &[Real], margin: Real, t_end: Real, ratio: Real) -> Real {
    let jumps: Vec<Real> = std::thread::scope(|scope| {
        let runs: Vec<_> = radii
            .iter()
            .map(|&r| scope.spawn(move || droplet_pressure_jump::<D>(r, margin, t_end, ratio)))
            .collect();
        runs.into_iter().map(|run| run.join().unwrap()).collect()
    });
    eprintln!("pressure jumps {jumps:?} at R {radii:?}");
    laplace_slope(radii, &jumps) / (D - 1) as Real
}

/// Young-Laplace in 2D: discs at R = 10, 14, 18 spacings (the case asks for R >= 10) with the
/// two-phase kernel (Wendland C2 at 1.6 spacings); sigma from the slope within 5 %. Smaller
/// discs read low: their inner average lies within the pair reach of the interface.
#[test]
#[ignore = "validation"]
fn young_laplace_2d() {
    let sigma = laplace_sigma::<2>(&[10.0, 14.0, 18.0], 20.0, 400.0, common::CONTACT_LINE_RATIO);
    assert!((sigma - 1.0).abs() < 0.05, "sigma measured {sigma}, set 1");
}

/// Young-Laplace in 3D: spheres at R = 8, 10, 12, `dp = 2 sigma / R`, with a shorter
/// relaxation than in 2D (the pressure jump settles on the acoustic time; the shapes start
/// spherical) and a box margin of 12 (2.4 pair cutoffs between a drop and its periodic image).
/// The 1.3-spacing kernel: at 1.6 spacings these radii lie within the pair reach of the
/// interface, as the small discs in 2D, and larger spheres cost too much for a test.
#[test]
#[ignore = "validation"]
fn young_laplace_3d() {
    let sigma = laplace_sigma::<3>(&[8.0, 10.0, 12.0], 12.0, 30.0, 1.3);
    assert!((sigma - 1.0).abs() < 0.05, "sigma measured {sigma}, set 1");
}

/// Least-squares circle through points (Kasa fit): centre and radius.
fn fit_circle(pts: &[(Real, Real)]) -> (Real, Real, Real) {
    // x^2 + y^2 = 2 a x + 2 b y + c, linear in (a, b, c).
    let mut m = [[0.0; 3]; 3];
    let mut v = [0.0; 3];
    for &(x, y) in pts {
        let row = [2.0 * x, 2.0 * y, 1.0];
        let rhs = x * x + y * y;
        for i in 0..3 {
            for j in 0..3 {
                m[i][j] += row[i] * row[j];
            }
            v[i] += row[i] * rhs;
        }
    }
    let m = nalgebra::Matrix3::from_fn(|i, j| m[i][j]);
    let sol = m
        .lu()
        .solve(&nalgebra::Vector3::new(v[0], v[1], v[2]))
        .unwrap();
    let (a, b, c) = (sol[0], sol[1], sol[2]);
    (a, b, (c + a * a + b * b).sqrt())
}

/// A circular cap of phase 0 (area 1 136, so the cap at `theta` is at least 15
/// spacings high and 30 across: R = 112, 55, 27, 20, 19 for 30, 50, 90, 130, 150 deg) started
/// at `start` deg on the bottom wall of a slit `length` wide and `height` high relaxes; the
/// angle from a circle fitted to its interface particles (those above a band of 2 spacings
/// over the wall), `cos theta = -y_c / R`.
fn sessile_angle(theta: Real, start: Real, length: Real, height: Real) -> Real {
    let area = 1136.0;
    let scene = common::two_phase_slit_2d(
        height,
        1.0,
        length,
        KernelKind::WendlandC2,
        common::CONTACT_LINE_RATIO,
    );
    let x0 = 0.5 * length;
    let n = scene.particles.n_fluid;
    let t0 = start.to_radians();
    let r0 = (area / (t0 - t0.sin() * t0.cos())).sqrt();
    let y0 = -r0 * t0.cos();
    let phase: Vec<u8> = scene.particles.positions[..n]
        .iter()
        .map(|x| u8::from(((x[0] - x0).powi(2) + (x[1] - y0).powi(2)).sqrt() >= r0))
        .collect();
    let mut params = two_phase_params::<2>(1.0, theta, 8.0);
    params.flow.viscosity = 0.1;
    params.interface.viscosity = 0.1;
    let mut s = FlowSolver::with_phases(&scene, params, phase).unwrap();
    s.advance_to(600.0).unwrap();
    s.check().unwrap();
    let cells =
        porekit::neighbors::NeighborList::build(&s.positions[..n], 0..n, &s.domain, 1.5).unwrap();
    let mut pts = Vec::new();
    for i in 0..n {
        if s.model.phases[i] == 0
            && s.positions[i][1] > 2.0
            && cells.of(i).iter().any(|&j| s.model.phases[j as usize] == 1)
        {
            let x = s.positions[i];
            pts.push((
                s.domain
                    .min_image(x - porekit::math::Vector::<2>::new(x0, 0.0))[0],
                x[1],
            ));
        }
    }
    let (_, yc, r) = fit_circle(&pts);
    let got = (-yc / r).clamp(-1.0, 1.0).acos().to_degrees();
    eprintln!("theta {theta} from {start} in {length} x {height}: measured {got:.1} deg (R {r:.1}, {} interface particles, ke {:.2e}, {} steps)", pts.len(), s.kinetic_energy(), s.steps);
    got
}

/// Sessile contact angle: caps started as half-discs (90 deg) relax to 30, 50, 130 and 150 deg
/// within 5 deg; the 90 deg cap starts at 80 and at 100 deg, so every contact line in the test
/// has to move. From a half-disc the line moves the way that takes the less adhering fluid off
/// the wall; the other way the more adhering fluid's receding line pins (docs/two-phase.md,
/// *Known limits*). Each slit is at least 40 spacings wider than its cap at the widest (112,
/// 84, 54 and 40 across at 30, 50, 90 and 130 to 150 deg) and 40 or 48 high (the half-disc
/// start is 27 high, the 150 deg cap overshoots to 38): the angles they give are within 1.1
/// deg of those in a 200 x 48 slit (docs/validation.md, *Sessile contact angle*).
#[test]
#[ignore = "validation"]
fn sessile_contact_angles_2d() {
    let cases = [
        (30.0, 90.0, 200.0, 48.0),
        (50.0, 90.0, 140.0, 40.0),
        (90.0, 80.0, 80.0, 48.0),
        (90.0, 100.0, 80.0, 48.0),
        (130.0, 90.0, 80.0, 48.0),
        (150.0, 90.0, 80.0, 48.0),
    ];
    // The runs are independent: side by side they keep every core busy to the end of the
    // test, where one run after another would leave the last, longest one alone.
    let errors: Vec<Real> = std::thread::scope(|scope| {
        let runs: Vec<_> = cases
            .map(|(theta, start, length, height)| {
                scope.spawn(move || (sessile_angle(theta, start, length, height) - theta).abs())
            })
            .into_iter()
            .collect();
        runs.into_iter().map(|run| run.join().unwrap()).collect()
    });
    let worst = errors.into_iter().fold(0.0, Real::max);
    assert!(worst <= 5.0, "worst contact-angle error {worst:.1} deg");
}

/// A heavy droplet (density ratio 1000, viscosity ratio 100, R = 10 spacings, sigma = 1) in a
/// light fluid stays finite, and its spurious velocity is bounded. The drop starts as a disc
/// cut from the particle lattice, its interface rough on the scale of one spacing `dx`; driven
/// by that roughness against the heavy fluid's viscosity it moves at about the capillary
/// velocity `sigma / mu` times the relative size of the defect, `dx / R = 0.1`. During the
/// run the light fluid's particles, a thousand times lighter, reach several times that, so the
/// bound applies at the end, `t = 20`, two capillary times `mu R / sigma` after the start:
/// `mu u_max / sigma < 0.1` (measured 0.071; 0.229 with the pair force cut sharply;
/// docs/validation.md, *Two-phase stability and conservation*).
#[test]
#[ignore = "validation"]
fn high_density_ratio_droplet_is_stable() {
    use porekit::physics::Fluid;
    use porekit::solvers::plan::{plan_two_phase, TwoPhaseSpec};
    let (length, r_drop) = (40.0, 10.0);
    let scene = common::fluid_box::<2>(length, 1.0, KernelKind::WendlandC2, 1.3);
    let centre = Vector::<2>::repeat(0.5 * length);
    let n = scene.particles.n_fluid;
    let phase: Vec<u8> = scene.particles.positions[..n]
        .iter()
        .map(|x| u8::from((x - centre).norm() >= r_drop))
        .collect();
    let fluids = [
        Fluid {
            density: 1.0,
            viscosity: 1.0,
        },
        Fluid {
            density: 1e-3,
            viscosity: 1e-2,
        },
    ];
    let spec = TwoPhaseSpec {
        fluids,
        sigma: 1.0,
        contact_angle_deg: 90.0,
        pair_cutoff: DEFAULT_PAIR_CUTOFF,
        acceleration: Some(1e-12),
        capillary_number: 0.0,
        tolerance: 1e-3,
        max_steps: 1,
    };
    let params = plan_two_phase(&scene, &spec, 1.0, 1.0);
    let mut s = FlowSolver::with_phases(&scene, params, phase).unwrap();
    // mu u_max / sigma of the heavy phase's capillary velocity scale, every 2 time units.
    let capillary_velocity = spec.sigma / fluids[0].viscosity;
    let mut spurious = Vec::new();
    for k in 1..=10 {
        s.advance_to(2.0 * k as Real).unwrap();
        s.check().unwrap();
        spurious.push(s.max_speed() / capillary_velocity);
    }
    let last = *spurious.last().unwrap();
    eprintln!(
        "density ratio 1000: {} steps, t = {:.1}, mu u_max / sigma every 2 time units {spurious:.3?}, max density error {:.2e}",
        s.steps,
        s.time,
        s.max_density_error().1
    );
    assert!(s.velocity.iter().all(|v| v.iter().all(|c| c.is_finite())));
    let defect = 1.0 / r_drop;
    assert!(
        last < defect,
        "spurious velocity mu u / sigma = {last:.3} at t = 20, above dx / R = {defect}"
    );
}

/// In a periodic box without walls every pair term is antisymmetric, the far pair forces'
/// impulses (`physics::momentum::FarPairs`, summed every `EVERY`-th evaluation with weight
/// `EVERY`) included: a relaxing droplet's total momentum stays at round-off while its
/// particles move.
#[test]
fn two_phase_momentum_is_conserved() {
    let length = 32.0;
    let scene = common::fluid_box::<2>(length, 1.0, KernelKind::WendlandC2, 1.3);
    let centre = Vector::<2>::repeat(0.5 * length);
    let phase: Vec<u8> = scene.particles.positions[..scene.particles.n_fluid]
        .iter()
        .map(|x| u8::from((x - centre).norm() >= 8.0))
        .collect();
    let mut params = two_phase_params::<2>(1.0, 90.0, 10.0);
    params.interface.density = 0.5;
    let mut s = FlowSolver::with_phases(&scene, params, phase).unwrap();
    let (mut p, mut motion) = (Vector::<2>::zeros(), 0.0);
    for _ in 0..300 {
        let dt = s.stable_dt();
        s.step(dt).unwrap();
        p = Vector::<2>::zeros();
        motion = 0.0;
        for i in 0..s.n_fluid {
            p += s.mass_of(i) * s.velocity[i];
            motion += s.mass_of(i) * s.velocity[i].norm();
        }
    }
    eprintln!("momentum {:.2e}, sum of |m v| {motion:.2e}", p.norm());
    assert!(motion > 1e-3, "the drop relaxes: sum |m v| = {motion}");
    assert!(p.norm() < 1e-10 * motion, "momentum {p} against {motion}");
}

/// Static shear stress of a cohesive fluid lattice (one phase, sigma = 1): the top half of a
/// periodic box shifted by `delta` spacings along x, the force on it per unit length of its two
/// shear planes, read from the first steps' accelerations. A fluid at rest has none; a stress
/// of this size is a yield stress, and the capillary stresses of a slow meniscus are
/// 1e-3-1e-2 sigma per spacing.
fn row_sliding_stress(kernel: KernelKind, ratio: Real, delta: Real) -> Real {
    let length = 24.0;
    let mut scene = common::fluid_box::<2>(length, 1.0, kernel, ratio);
    let n = scene.particles.n_fluid;
    let top = |x: &Vector<2>| x[1] > 0.5 * length;
    for x in scene.particles.positions[..n].iter_mut() {
        if top(x) {
            x[0] = (x[0] + delta).rem_euclid(length);
        }
    }
    let params = two_phase_params::<2>(1.0, 90.0, 8.0);
    let mut s = FlowSolver::with_phases(&scene, params, vec![0; n]).unwrap();
    // Two kicks of dt from rest: v = 2 a dt to round-off over so short a drift.
    let dt = 1e-7;
    s.step(dt).unwrap();
    s.step(dt).unwrap();
    let force: Real = (0..n)
        .filter(|&i| top(&s.positions[i]))
        .map(|i| s.mass_of(i) * s.velocity[i][0] / (2.0 * dt))
        .sum();
    force / (2.0 * length)
}

/// The tapered pair force (`physics::pairforce::TAPER_FRACTION`) lets lattice rows slide: a
/// sharply cut force gives the lattice a yield stress several times the bounds below, and a
/// cohesive fluid under less stress than that does not flow. What remains comes from the SPH
/// kernel's lattice sums, and falls with the kernel width (docs/two-phase.md, *Pair force*).
#[test]
fn cohesive_lattice_rows_slide_freely() {
    let stress = |kernel, ratio| {
        [0.1, 0.2, 0.3, 0.4]
            .map(|d| row_sliding_stress(kernel, ratio, d).abs())
            .into_iter()
            .fold(0.0, Real::max)
    };
    let (narrow, wide) = (
        stress(KernelKind::WendlandC2, 1.3),
        stress(KernelKind::WendlandC2, 2.0),
    );
    eprintln!("largest row-sliding stress / sigma: h 1.3 dx {narrow:.2e}, h 2.0 dx {wide:.2e}");
    assert!(narrow < 1e-3, "h = 1.3 dx: {narrow}");
    assert!(wide < 1e-4, "h = 2.0 dx: {wide}");
}
