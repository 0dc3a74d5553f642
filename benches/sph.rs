//! Criterion benchmarks on synthetic inputs made in code: neighbour search, one flow step at
//! several particle counts (cost per step against N), the kernel itself, and the distance
//! transform of a 128^3 mask.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use porekit::geometry::edt::{signed_distance, squared_distance_periodic};
use porekit::kernel::{Kernel, KernelKind};
use porekit::math::{Domain, Vector};
use porekit::neighbors::NeighborList;
use porekit::random::Rng;
use porekit::seeding::SlitScene;
use porekit::solvers::integrator::FlowSolver;
use porekit::solvers::plan::{plan_run, RunSpec};

fn lattice(n: usize) -> (Vec<Vector<3>>, Domain<3>) {
    let mut pts = Vec::with_capacity(n * n * n);
    for z in 0..n {
        for y in 0..n {
            for x in 0..n {
                pts.push(Vector::<3>::new(
                    x as f64 + 0.5,
                    y as f64 + 0.5,
                    z as f64 + 0.5,
                ));
            }
        }
    }
    let l = n as f64;
    (
        pts,
        Domain::new(
            Vector::<3>::zeros(),
            Vector::<3>::new(l, l, l),
            [true, false, false],
        ),
    )
}

fn neighbor_search(c: &mut Criterion) {
    let mut g = c.benchmark_group("neighbor_list_3d");
    g.sample_size(10);
    for n in [32, 64] {
        let (pts, domain) = lattice(n);
        g.throughput(Throughput::Elements(pts.len() as u64));
        g.bench_with_input(BenchmarkId::from_parameter(pts.len()), &pts, |b, pts| {
            b.iter(|| NeighborList::build(pts, 0..pts.len(), &domain, 3.1).unwrap())
        });
    }
    g.finish();
}

/// A 3D slab of the given lateral size, spacing 1, aperture 12.
fn slab(length: f64) -> porekit::scene::Scene<3> {
    SlitScene::new(12.0, length, 1.0).build().unwrap()
}

fn flow_step(c: &mut Criterion) {
    let mut g = c.benchmark_group("flow_step_3d");
    g.sample_size(10);
    for length in [16.0, 48.0, 96.0] {
        let scene = slab(length);
        let spec = RunSpec {
            density: 1.0,
            viscosity: 0.25,
            acceleration: Some(1e-4),
            ..RunSpec::default()
        };
        let (params, _) = plan_run(&scene, &spec, 0);
        let mut solver = FlowSolver::new(&scene, params).unwrap();
        let dt = solver.stable_dt();
        g.throughput(Throughput::Elements(scene.particles.n_fluid as u64));
        g.bench_function(BenchmarkId::from_parameter(scene.particles.n_fluid), |b| {
            b.iter(|| solver.step(dt).unwrap())
        });
    }
    g.finish();
}

fn kernel_eval(c: &mut Criterion) {
    let k = Kernel::new(KernelKind::WendlandC2, 1.3, 3);
    c.bench_function("wendland_c2_w_and_dw_1e4", |b| {
        b.iter(|| {
            (0..10_000)
                .map(|i| k.w_and_dw(i as f64 * 2.6e-4).1)
                .sum::<f64>()
        })
    });
}

/// Distance transforms of a random 128^3 mask (30 % solid), open and periodic.
fn distance_transform(c: &mut Criterion) {
    let n = 128usize;
    let mut rng = Rng::new(5);
    let mask: Vec<bool> = (0..n * n * n).map(|_| rng.uniform() < 0.3).collect();
    let mut g = c.benchmark_group("distance_transform_128_cubed");
    g.sample_size(10);
    for periodic in [[false; 3], [true; 3]] {
        let name = if periodic[0] { "periodic" } else { "open" };
        g.bench_function(BenchmarkId::new("squared_distance", name), |b| {
            b.iter(|| squared_distance_periodic(&mask, &[n, n, n], &periodic))
        });
        g.bench_function(BenchmarkId::new("signed_distance", name), |b| {
            b.iter(|| signed_distance(&mask, &[n, n, n], &periodic, 16))
        });
    }
    g.finish();
}

criterion_group!(
    benches,
    neighbor_search,
    flow_step,
    kernel_eval,
    distance_transform
);
criterion_main!(benches);
