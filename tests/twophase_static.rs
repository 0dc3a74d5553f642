//! Static two-phase validation (VALIDATION T1-T3): Young-Laplace droplets and sessile-drop
//! contact angles with the pairwise-force model, in reduced units (spacing 1).

mod common;

use porekit::kernel::KernelKind;
use porekit::math::{Real, Vector};
use porekit::solvers::flow::{
    DensityMethod, FlowParams, FlowSolver, Interface, Sweeps, DEFAULT_PAIR_CUTOFF,
};

fn two_phase_params<const D: usize>(sigma: Real, theta: Real, c: Real) -> FlowParams<D> {
    FlowParams {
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
        interface: Some(Interface {
            density: 1.0,
            viscosity: 1.0,
            sigma,
            contact_angle_deg: theta,
            pair_cutoff: DEFAULT_PAIR_CUTOFF,
        }),
    }
}

/// Mean EOS pressure inside (r < R - 5) and outside (r > R + 5) a droplet of phase 0 of
/// radius `r_drop` at the centre of a periodic box `2 R + margin` wide, averaged over the
/// second half of `t_end`.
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

/// sigma from droplets of `radii`: the slope of `dp` against `1/R` is `(D - 1) sigma`.
fn laplace_sigma<const D: usize>(radii: &[Real], margin: Real, t_end: Real, ratio: Real) -> Real {
    let jumps: Vec<Real> = radii
        .iter()
        .map(|&r| droplet_pressure_jump::<D>(r, margin, t_end, ratio))
        .collect();
    eprintln!("pressure jumps {jumps:?} at R {radii:?}");
    laplace_slope(radii, &jumps) / (D - 1) as Real
}

/// 2D discs at R = 10, 14, 18 spacings (VALIDATION T1 asks for R >= 10) with the two-phase
/// kernel (Wendland C2 at 1.6 spacings). Measured 2026-12-15 with the tapered pair force:
/// sigma = 1.018 (+1.8 %); 1.017 (+1.7 %) since the continuity density's kernel gradient is
/// taken at the drift's midpoint (session 10). The fit is sensitive to both choices: at 1.3 spacings the same radii
/// give 1.097 (+9.7 %); at 1.6 spacings R = 8, 12, 16 give 0.809 (-19 %, the R = 8 disc's inner
/// average lies within the pair reach of its interface).
#[test]
fn young_laplace_2d() {
    let sigma = laplace_sigma::<2>(&[10.0, 14.0, 18.0], 20.0, 400.0, common::CONTACT_LINE_RATIO);
    assert!((sigma - 1.0).abs() < 0.05, "sigma measured {sigma}, set 1");
}

/// 3D spheres, `dp = 2 sigma / R`, with a shorter relaxation than in 2D (the pressure jump
/// settles on the acoustic time; the shapes start spherical) and a box margin of 12 (2.4 pair
/// cutoffs between a drop and its periodic image).
///
/// Measured 2026-12-15 (2 cores) with the tapered pair force and the 1.3-spacing kernel: at
/// R = 8, 10, 12, margin 12, t = 30, sigma = 1.034 (+3.4 %, 180 s); 1.031 (+3.1 %) with the
/// midpoint continuity (session 10). With the sharply cut force:
/// 1.035; with margin 14 and t = 40, 0.970 (-3.0 %); at R = 6, 8, 10, 0.826 (-17 %), R = 6
/// leaving the inner average within the pair reach of the interface. The two-phase kernel
/// (1.6 spacings) at R = 8, 10, 12 gives 0.837 (-16 %), the R = 8 sphere low as in 2D; larger
/// spheres cost more than CI's budget.
#[test]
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

/// T3: a circular cap of phase 0 (area 1 136, so the cap at `theta` is at least 15
/// spacings high and 30 across: R = 112, 55, 27, 20, 19 for 30, 50, 90, 130, 150 deg) started
/// at `start` deg on the bottom wall of a wide slit relaxes; the angle from a circle fitted to
/// its interface particles (those above a band of 2 spacings over the wall),
/// `cos theta = -y_c / R`.
fn sessile_angle(theta: Real, start: Real) -> Real {
    let (length, height, area) = (200.0, 48.0, 1136.0);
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
    params.viscosity = 0.1;
    if let Some(ifc) = params.interface.as_mut() {
        ifc.viscosity = 0.1;
    }
    let mut s = FlowSolver::with_phases(&scene, params, phase).unwrap();
    s.advance_to(600.0).unwrap();
    s.check().unwrap();
    let cells =
        porekit::neighbors::NeighborList::build(&s.positions[..n], 0..n, &s.domain, 1.5).unwrap();
    let mut pts = Vec::new();
    for i in 0..n {
        if s.phase[i] == 0
            && s.positions[i][1] > 2.0
            && cells.of(i).iter().any(|&j| s.phase[j as usize] == 1)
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
    eprintln!("theta {theta} from {start}: measured {got:.1} deg (R {r:.1}, {} interface particles, ke {:.2e}, {} steps)", pts.len(), s.kinetic_energy(), s.steps);
    got
}

/// VALIDATION T3: caps started as half-discs (90 deg) relax to 30, 50, 130 and 150 deg; the
/// 90 deg cap starts at 80 and at 100 deg, so every contact line in the test has to move.
/// From a half-disc the line moves the way that takes the less adhering fluid off the wall.
/// The other way, the more adhering fluid's receding line still pins (README, *Two-phase*):
/// a 30 deg cap started at 20 deg stays near 20.
#[test]
fn sessile_contact_angles_2d() {
    let mut worst: Real = 0.0;
    for (theta, starts) in [
        (30.0, &[90.0][..]),
        (50.0, &[90.0]),
        (90.0, &[80.0, 100.0]),
        (130.0, &[90.0]),
        (150.0, &[90.0]),
    ] {
        for &start in starts {
            worst = worst.max((sessile_angle(theta, start) - theta).abs());
        }
    }
    assert!(worst <= 5.0, "worst contact-angle error {worst:.1} deg");
}

/// Issue 4 test 5: a heavy droplet (density ratio 1000, viscosity ratio 100) in a light fluid
/// stays bounded and finite; the spurious velocity is reported as the capillary number
/// `mu u_max / sigma`.
#[test]
fn high_density_ratio_droplet_is_stable() {
    use porekit::solvers::relperm::{plan_two_phase, Fluid, TwoPhaseSpec};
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
    let mut worst: Real = 0.0;
    for k in 1..=10 {
        s.advance_to(2.0 * k as Real).unwrap();
        s.check().unwrap();
        worst = worst.max(s.max_speed());
    }
    let spurious = fluids[0].viscosity * s.max_speed() / spec.sigma;
    eprintln!(
        "density ratio 1000: {} steps, t = {:.1}, max speed {worst:.3e} (final mu u / sigma = {spurious:.3e}), max density error {:.2e}",
        s.steps,
        s.time,
        s.max_density_error().1
    );
    assert!(s.velocity.iter().all(|v| v.iter().all(|c| c.is_finite())));
    // Bounded: no faster than the capillary velocity sigma / mu_heavy.
    assert!(
        worst < spec.sigma / fluids[0].viscosity,
        "max speed {worst}"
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
    if let Some(ifc) = params.interface.as_mut() {
        ifc.density = 0.5;
    }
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

/// The tapered pair force (`physics::pairforce::TAPER_FRACTION`) lets lattice rows slide: cut
/// sharply, the same lattice held 3.5e-3 sigma per spacing at a tenth of a spacing's shift
/// (4.2e-3 at a twentieth; measured), and a cohesive fluid under less stress than that did not
/// flow. What remains comes from the SPH kernel's lattice sums: 7.7e-4 with Wendland C2 at 1.3
/// spacings, 5.1e-5 at 2.0 (measured 2026-12-15).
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
