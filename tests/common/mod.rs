//! Helpers shared by the validation tests: analytic scenes built without files.
#![allow(dead_code)]

use porekit::geometry::primitives::Slit;
use porekit::kernel::{Kernel, KernelKind};
use porekit::math::{Domain, Real, Vector};
use porekit::mesh::{build_scene, MeshParams, RelaxParams};
use porekit::scene::Scene;

/// 2D slit of aperture `b` along y (walls outside), periodic length `length` along x.
pub fn slit_scene_2d(b: Real, dx: Real, length: Real, kernel: KernelKind, ratio: Real) -> Scene<2> {
    let domain = Domain::new(Vector::<2>::zeros(), Vector::<2>::new(length, b), [true, false]);
    let params = MeshParams { domain, spacing: dx, kernel: Kernel::new(kernel, ratio * dx, 2), flow_axis: 0, relax: RelaxParams::default() };
    build_scene(&Slit { axis: 1, lo: 0.0, hi: b }, &params, 1.0, None, 0, "slit".into()).unwrap().0
}

/// 3D slab of aperture `b` along y (walls outside), periodic along x and z with edge `length`.
pub fn slit_scene_3d(b: Real, dx: Real, length: Real) -> Scene<3> {
    let domain = Domain::new(Vector::<3>::zeros(), Vector::<3>::new(length, b, length), [true, false, true]);
    let params = MeshParams { domain, spacing: dx, kernel: Kernel::new(KernelKind::WendlandC2, 1.3 * dx, 3), flow_axis: 0, relax: RelaxParams::default() };
    build_scene(&Slit { axis: 1, lo: 0.0, hi: b }, &params, 1.0, None, 0, "slab".into()).unwrap().0
}

/// Square (2D) or simple-cubic (3D) periodic array, one grain of solid fraction `c` per cell of
/// edge `cell` sampled by `n` particles per edge; analytic level set, relaxed.
pub fn array_scene<const D: usize>(c: Real, cell: Real, n: usize) -> (Scene<D>, Real) {
    use porekit::geometry::primitives::SphereArray;
    let dx = cell / n as Real;
    let domain = Domain::new(Vector::<D>::zeros(), Vector::<D>::repeat(cell), [true; D]);
    let radius = if D == 2 { cell * (c / std::f64::consts::PI).sqrt() } else { cell * (3.0 * c / (4.0 * std::f64::consts::PI)).cbrt() };
    let geometry = SphereArray { domain, centres: vec![Vector::<D>::repeat(0.5 * cell)], radius };
    let relax = RelaxParams { max_iterations: std::env::var("RELAX_IT").ok().map(|s| s.parse().unwrap()).unwrap_or(200), ..RelaxParams::default() };
    let params = MeshParams { domain, spacing: dx, kernel: Kernel::new(KernelKind::WendlandC2, 1.3 * dx, D), flow_axis: 0, relax };
    (build_scene(&geometry, &params, 1.0 - c, None, 0, "array".into()).unwrap().0, radius)
}
