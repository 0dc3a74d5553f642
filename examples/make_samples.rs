//! Writes the bundled sample images in `samples/` (and any size for benchmarks):
//! voxelised random sphere/disk packings.
//!
//! `cargo run --release --example make_samples -- OUT.tif N [POROSITY] [SEED] [overlap]` (3D,
//! N^3) or `... OUT.png N` (2D, N^2). Random packings of non-overlapping grains cannot be
//! denser than about 0.38 solid (3D); `overlap` stamps overlapping spheres instead (a Boolean
//! model, periodic) until the solid fraction reaches `1 - POROSITY`: rock-like porosities of
//! 0.3-0.5 with a connected pore space.
use porekit::geometry::packing::{generate, parse_packing};
use porekit::geometry::LevelSet;
use porekit::io::image::{write_png, write_tiff_stack, RawImage};
use porekit::math::Vector;
use porekit::random::Rng;
use std::path::Path;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let out = Path::new(&args[0]);
    let n: usize = args[1].parse().unwrap();
    let porosity: f64 = args.get(2).map(|s| s.parse().unwrap()).unwrap_or(0.7);
    let seed: u64 = args.get(3).map(|s| s.parse().unwrap()).unwrap_or(1);
    let three_d = out.extension().is_some_and(|e| e == "tif" || e == "tiff");
    let r = n as f64 / 12.0;
    let toml = format!(
        "dim = {}\nsize = [{n}.0, {n}.0{}]\nspacing = 1.0\n[grains]\narrangement = \"random\"\nporosity = {porosity}\nradius_mean = {r}\nradius_std = {}\nradius_min = {}\nradius_max = {}\nseed = {seed}\n",
        if three_d { 3 } else { 2 },
        if three_d { format!(", {n}.0") } else { String::new() },
        0.2 * r,
        0.6 * r,
        1.4 * r
    );
    let spec = parse_packing(&toml, out).unwrap();
    if args.get(4).is_some_and(|a| a == "overlap") {
        assert!(three_d, "overlap makes 3D images: give OUT.tif");
        let img = RawImage {
            dims: vec![n, n, n],
            data: overlapping_spheres(n, porosity, r, seed),
            bits: 8,
        };
        write_tiff_stack(out, &img).unwrap();
        println!("wrote {} ({} voxels)", out.display(), img.data.len());
        return;
    }
    let (dims, data) = if three_d {
        let p = generate::<3>(&spec, out).unwrap();
        let mut data = Vec::with_capacity(n * n * n);
        for z in 0..n {
            for y in 0..n {
                for x in 0..n {
                    let c = Vector::<3>::new(x as f64 + 0.5, y as f64 + 0.5, z as f64 + 0.5);
                    data.push(if p.distance(&c) < 0.0 { 255 } else { 0 });
                }
            }
        }
        (vec![n, n, n], data)
    } else {
        let p = generate::<2>(&spec, out).unwrap();
        let mut data = Vec::with_capacity(n * n);
        for y in 0..n {
            for x in 0..n {
                data.push(
                    if p.distance(&Vector::<2>::new(x as f64 + 0.5, y as f64 + 0.5)) < 0.0 {
                        255
                    } else {
                        0
                    },
                );
            }
        }
        (vec![n, n], data)
    };
    let img = RawImage {
        dims,
        data,
        bits: 8,
    };
    if three_d {
        write_tiff_stack(out, &img).unwrap()
    } else {
        write_png(out, &img).unwrap()
    }
    println!("wrote {} ({} voxels)", out.display(), img.data.len());
}

/// Voxels of overlapping spheres (radii 0.6-1.4 `r`, periodic) until the solid fraction is
/// `1 - porosity`; 255 solid, 0 pore.
fn overlapping_spheres(n: usize, porosity: f64, r: f64, seed: u64) -> Vec<u16> {
    let mut rng = Rng::new(seed);
    let mut uniform = || rng.uniform();
    let mut data = vec![0u16; n * n * n];
    let target = ((1.0 - porosity) * data.len() as f64) as usize;
    let mut solid = 0;
    while solid < target {
        let c = [
            uniform() * n as f64,
            uniform() * n as f64,
            uniform() * n as f64,
        ];
        let radius = r * (0.6 + 0.8 * uniform());
        let reach = radius.ceil() as i64 + 1;
        for dz in -reach..=reach {
            for dy in -reach..=reach {
                for dx in -reach..=reach {
                    let v = [c[0] as i64 + dx, c[1] as i64 + dy, c[2] as i64 + dz];
                    let d2: f64 = (0..3).map(|a| (v[a] as f64 + 0.5 - c[a]).powi(2)).sum();
                    if d2 < radius * radius {
                        let w = |a: usize| v[a].rem_euclid(n as i64) as usize;
                        let k = (w(2) * n + w(1)) * n + w(0);
                        if data[k] == 0 {
                            data[k] = 255;
                            solid += 1;
                        }
                    }
                }
            }
        }
    }
    data
}
