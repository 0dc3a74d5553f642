//! Two-phase flow validation, in reduced units (spacing 1): the stratified two-phase slit
//! (co-current flow against the analytic relative permeabilities) and Lucas-Washburn cases of
//! docs/validation.md.

mod common;

use porekit::analysis::{darcy_permeability, Section};
use porekit::kernel::KernelKind;
use porekit::math::Real;
use porekit::physics::pairforce::DEFAULT_PAIR_CUTOFF;
use porekit::physics::Fluid;
use porekit::scene::Scene;
use porekit::solvers::integrator::{FlowSolver, TwoPhaseSolver};
use porekit::solvers::plan::{plan_run, plan_two_phase, RunSpec, TwoPhaseSpec};
use porekit::solvers::relperm::{run_steady_state, wetting_first_phases, TwoPhaseControl};
use porekit::solvers::sampler::Window;

/// Aperture of the stratified cases' slit.
const STRATIFIED_APERTURE: Real = 40.0;

/// Body acceleration of the stratified cases, single- and two-phase.
const STRATIFIED_DRIVE: Real = 1e-3;

/// The stratified cases' slit, periodic length 12.
fn stratified_scene() -> Scene<2> {
    common::two_phase_slit_2d(STRATIFIED_APERTURE, 1.0, 12.0, KernelKind::WendlandC2, 1.3)
}

/// Single-phase permeability of the stratified cases' slit at their drive, run to steady.
fn stratified_single_phase_k(scene: &Scene<2>) -> Real {
    let g = STRATIFIED_DRIVE;
    let single = RunSpec {
        density: 1.0,
        viscosity: 1.0,
        acceleration: Some(g),
        tolerance: 1e-5,
        ..RunSpec::default()
    };
    let (params, ctl) = plan_run(scene, &single, 0);
    let mut s = FlowSolver::new(scene, params).unwrap();
    assert!(
        s.run_to_steady(&ctl, |_, _| std::ops::ControlFlow::Continue(()))
            .unwrap()
            .converged
    );
    let nf = s.n_fluid;
    let flux = Section::of(scene).flux(&s.positions[..nf], &s.velocity[..nf], s.spacing.powi(2));
    darcy_permeability(1.0, 1.0, g, flux)
}

/// Stratified two-phase slit: wetting films of saturation `sw` on both walls of the slit
/// `scene` of single-phase permeability `k`, non-wetting core, viscosity ratio `m`; equal
/// densities and drive. Returns (kr_w, kr_nw).
fn stratified(scene: &Scene<2>, k: Real, sw: Real, m: Real) -> (Real, Real) {
    let (b, g) = (STRATIFIED_APERTURE, STRATIFIED_DRIVE);
    let section = Section::of(scene);
    let fluids = [
        Fluid {
            density: 1.0,
            viscosity: 1.0,
        },
        Fluid {
            density: 1.0,
            viscosity: m,
        },
    ];
    let spec = TwoPhaseSpec {
        fluids,
        sigma: 0.1,
        contact_angle_deg: 30.0,
        pair_cutoff: DEFAULT_PAIR_CUTOFF,
        acceleration: Some(g),
        capillary_number: 0.0,
        tolerance: 1e-5,
        max_steps: 200_000,
    };
    let params = plan_two_phase(scene, &spec, k, scene.porosity);
    let mut s = FlowSolver::with_phases(scene, params, wetting_first_phases(scene, sw)).unwrap();
    let window = Window::of_length(0.1 * b * b / (m.max(1.0)));
    let ctl = TwoPhaseControl {
        section,
        fluids,
        k,
        window,
        tolerance: 1e-3,
        max_steps: 100_000,
    };
    let out = run_steady_state(&mut s, &ctl, |_, _| std::ops::ControlFlow::Continue(())).unwrap();
    eprintln!(
        "sw {sw} m {m}: kr {:?} converged {} steps {}",
        out.kr, out.converged, s.steps
    );
    assert!(out.converged);
    (out.kr[0], out.kr[1])
}

#[test]
#[ignore = "validation"]
fn stratified_slit_relative_permeability() {
    // One single-phase reference for the six cases: they share the scene and the drive.
    let scene = stratified_scene();
    let k = stratified_single_phase_k(&scene);
    let mut worst: Real = 0.0;
    for m in [1.0, 2.0] {
        for sw in [0.3, 0.5, 0.7] {
            let (krw, krnw) = stratified(&scene, k, sw, m);
            let snw = 1.0 - sw;
            let want_w = sw * sw * (3.0 - sw) / 2.0;
            let want_nw = snw * snw * snw + 1.5 * m * snw * (1.0 - snw * snw);
            let (ew, enw) = (krw / want_w - 1.0, krnw / want_nw - 1.0);
            eprintln!(
                "  want {want_w:.4} {want_nw:.4}  errors {:+.2} % {:+.2} %",
                100.0 * ew,
                100.0 * enw
            );
            worst = worst.max(ew.abs()).max(enw.abs());
        }
    }
    // The case's tolerance: 3 % on each kr.
    assert!(worst < 0.03, "worst kr error {:.2} %", 100.0 * worst);
}

/// A periodic box with a solid block across `x0..x1` pierced by a slit of aperture `b`
/// centred at `yc` (the union of two solid slabs), for the imbibition test.
struct PiercedBlock {
    x0: Real,
    x1: Real,
    yc: Real,
    b: Real,
    height: Real,
}

impl porekit::geometry::LevelSet<2> for PiercedBlock {
    fn distance(&self, p: &porekit::math::Vector<2>) -> Real {
        // Signed distance to an axis-aligned box (negative inside), then the union (min).
        let sd_box = |lo: [Real; 2], hi: [Real; 2]| {
            let c = [0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1])];
            let half = [0.5 * (hi[0] - lo[0]), 0.5 * (hi[1] - lo[1])];
            let q = [(p[0] - c[0]).abs() - half[0], (p[1] - c[1]).abs() - half[1]];
            let outside = (q[0].max(0.0).powi(2) + q[1].max(0.0).powi(2)).sqrt();
            outside + q[0].max(q[1]).min(0.0)
        };
        // The slabs reach past the periodic y boundary so their outer faces do not exist.
        let below = sd_box([self.x0, -self.height], [self.x1, self.yc - 0.5 * self.b]);
        let above = sd_box(
            [self.x0, self.yc + 0.5 * self.b],
            [self.x1, 2.0 * self.height],
        );
        below.min(above)
    }
    fn gradient_step(&self) -> Real {
        1e-3
    }
}

/// Lucas-Washburn: a wetting liquid (phase 0) in a reservoir enters a slit filled with a less viscous
/// phase 1. With `mu` and `mu2` the liquid and displaced viscosities and `l_c` the slit length,
/// Poiseuille flow behind the meniscus gives `d/dt [mu L^2/2 + mu2 (l_c L - L^2/2)] =
/// sigma b cos(theta) / 6`: linear in time.
///
/// The slit is long (30 apertures) so that the meniscus' capillary number
/// `Ca = mu dL/dt / sigma = mu b cos(theta) / (6 [mu L + mu2 (l_c - L)])` stays below 0.01.
/// At the measured Ca of 0.0077-0.0078 the dynamic contact angle of hydrodynamic theory (Cox-Voinov,
/// `theta_d^3 = theta^3 + 9 Ca ln(x/l)`, `ln(x/l)` 3 to 5) is 40-45 deg, a slope 12-18 % below
/// the formula's; the tolerance is 15 %.
///
/// The scene is meshed with Wendland C2 at 1.6 spacings, the kernel two-phase scenes need
/// (docs/two-phase.md, *Kernel width*).
#[test]
#[ignore = "validation"]
fn capillary_imbibition_lucas_washburn() {
    use porekit::math::{Domain, Vector};
    use porekit::seeding::{build_scene, MeshParams, RelaxParams};
    let (length, height, b) = (320.0, 40.0, 8.0);
    let (x0, x1, yc) = (40.0, 280.0, 20.0);
    let domain = Domain::new(
        Vector::<2>::zeros(),
        Vector::<2>::new(length, height),
        [true, true],
    );
    let params = MeshParams {
        domain,
        spacing: 1.0,
        kernel: porekit::kernel::Kernel::new(KernelKind::WendlandC2, common::CONTACT_LINE_RATIO, 2),
        flow_axis: 0,
        relax: RelaxParams::default(),
        solid_reach: DEFAULT_PAIR_CUTOFF,
    };
    let block = PiercedBlock {
        x0,
        x1,
        yc,
        b,
        height,
    };
    let scene = build_scene(&block, &params, 1.0, None, 0, "pierced block".into())
        .unwrap()
        .0;
    let (sigma, theta, mu, mu2) = (1.0, 30.0, 0.2, 0.1);
    let n = scene.particles.n_fluid;
    let phase: Vec<u8> = scene.particles.positions[..n]
        .iter()
        .map(|x| u8::from(!(x[0] >= 5.0 && x[0] < x0)))
        .collect();
    let fluids = [
        Fluid {
            density: 1.0,
            viscosity: mu,
        },
        Fluid {
            density: 1.0,
            viscosity: mu2,
        },
    ];
    let spec = TwoPhaseSpec {
        fluids,
        sigma,
        contact_angle_deg: theta,
        pair_cutoff: DEFAULT_PAIR_CUTOFF,
        acceleration: Some(1e-12),
        capillary_number: 0.0,
        tolerance: 1e-3,
        max_steps: 1,
    };
    let params = plan_two_phase(&scene, &spec, 1.0, 0.5);
    let mut s = FlowSolver::with_phases(&scene, params, phase).unwrap();
    let l_c = x1 - x0;
    let inside = |s: &TwoPhaseSolver<2>| {
        let count = (0..n)
            .filter(|&i| {
                let x = s.positions[i];
                s.model.phases[i] == 0 && x[0] >= x0 && x[0] < x1 && (x[1] - yc).abs() < 0.5 * b
            })
            .count();
        count as Real / b
    };
    // Samples of (t, L, X).
    let mut pts = Vec::new();
    let t_end = 1000.0;
    for k in 1..=40 {
        s.advance_to(t_end * k as Real / 40.0).unwrap();
        s.check().unwrap();
        let l = inside(&s);
        pts.push((s.time, l, mu * l * l / 2.0 + mu2 * (l_c * l - l * l / 2.0)));
    }
    // Least-squares slope over the second half (t >= 500, long after the flow in the slit
    // develops: b^2 / (pi^2 mu / rho) = 32).
    let tail = &pts[pts.len() / 2..];
    let mean =
        |f: fn(&(Real, Real, Real)) -> Real| tail.iter().map(f).sum::<Real>() / tail.len() as Real;
    let (mt, ml, mx) = (mean(|p| p.0), mean(|p| p.1), mean(|p| p.2));
    let slope = tail.iter().map(|p| (p.0 - mt) * (p.2 - mx)).sum::<Real>()
        / tail.iter().map(|p| (p.0 - mt).powi(2)).sum::<Real>();
    let want = sigma * b * theta.to_radians().cos() / 6.0;
    let apparent = (6.0 * slope / (sigma * b))
        .clamp(-1.0, 1.0)
        .acos()
        .to_degrees();
    // The capillary number at the tail's mean length: dL/dt = (dX/dt) / (dX/dL).
    let ca = mu * slope / (mu * ml + mu2 * (l_c - ml)) / sigma;
    eprintln!(
        "slope {slope:.4} want {want:.4} ({:+.1} %), apparent angle {apparent:.1} deg, Ca {ca:.4}, {} steps",
        100.0 * (slope / want - 1.0),
        s.steps
    );
    assert!(
        (slope / want - 1.0).abs() < 0.15,
        "Lucas-Washburn slope {slope} vs {want}"
    );
}
