//! Two-phase flow validation (VALIDATION T4, T5): stratified co-current slit flow against
//! the analytic relative permeabilities, in reduced units (spacing 1).

mod common;

use porekit::kernel::KernelKind;
use porekit::math::Real;
use porekit::solvers::flow::{plan_run, FlowSolver, RunSpec};
use porekit::solvers::relperm::{
    plan_two_phase, run_steady_state, wetting_first_phases, Fluid, Section, TwoPhaseSpec,
};

/// T5: wetting films of saturation `sw` on both walls of a slit, non-wetting core, viscosity
/// ratio `m`; equal densities and drive. Returns (kr_w, kr_nw).
fn stratified(sw: Real, m: Real) -> (Real, Real) {
    let b = 40.0;
    let scene = common::slit_scene_2d(b, 1.0, 12.0, KernelKind::WendlandC2, 1.3);
    let g = 1e-3;
    // Single-phase permeability of the same scene at the same drive.
    let single = RunSpec {
        density: 1.0,
        viscosity: 1.0,
        acceleration: Some(g),
        tolerance: 1e-5,
        ..RunSpec::default()
    };
    let (params, ctl) = plan_run(&scene, &single, 0);
    let mut s = FlowSolver::new(&scene, params).unwrap();
    assert!(s.run_to_steady(&ctl, |_, _| {}).unwrap().converged);
    let section = Section::of(&scene);
    let k = 1.0 * section.flux(&s, None) / (1.0 * g);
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
        pair_cutoff: porekit::solvers::flow::DEFAULT_PAIR_CUTOFF,
        acceleration: Some(g),
        capillary_number: 0.0,
        tolerance: 1e-5,
        max_steps: 200_000,
    };
    let params = plan_two_phase(&scene, &spec, k, scene.porosity);
    let mut s = FlowSolver::with_phases(&scene, params, wetting_first_phases(&scene, sw)).unwrap();
    let window = 0.1 * b * b / (m.max(1.0));
    let out = run_steady_state(&mut s, &section, &fluids, k, window, 1e-3, 100_000, |_, _| {})
        .unwrap();
    eprintln!(
        "sw {sw} m {m}: kr {:?} converged {} steps {}",
        out.kr, out.converged, s.steps
    );
    assert!(out.converged);
    (out.kr[0], out.kr[1])
}

#[test]
fn stratified_slit_relative_permeability() {
    let mut worst: Real = 0.0;
    for m in [1.0, 2.0] {
        for sw in [0.3, 0.5, 0.7] {
            let (krw, krnw) = stratified(sw, m);
            let snw = 1.0 - sw;
            let want_w = sw * sw * (3.0 - sw) / 2.0;
            let want_nw = snw * snw * snw + 1.5 * m * snw * (1.0 - snw * snw);
            let (ew, enw) = (krw / want_w - 1.0, krnw / want_nw - 1.0);
            eprintln!("  want {want_w:.4} {want_nw:.4}  errors {:+.2} % {:+.2} %", 100.0 * ew, 100.0 * enw);
            worst = worst.max(ew.abs()).max(enw.abs());
        }
    }
    // Issue 4 asks for 5 %; VALIDATION T5 suggests 3 %.
    assert!(worst < 0.03, "worst kr error {:.2} %", 100.0 * worst);
}
