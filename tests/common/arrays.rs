//! Voxel images of the periodic array validation cells, shared by the tests and the
//! convergence example (which includes this file by path).

use porekit::io::image::RawImage;

/// Voxelise one disk/sphere of solid fraction `c` centred in a periodic cell of `n` voxels.
pub fn array_image(dim: usize, c: f64, n: usize) -> RawImage {
    let pi = std::f64::consts::PI;
    let r = if dim == 2 {
        n as f64 * (c / pi).sqrt()
    } else {
        n as f64 * (3.0 * c / (4.0 * pi)).cbrt()
    };
    let half = 0.5 * n as f64;
    let nz = if dim == 3 { n } else { 1 };
    let mut data = Vec::with_capacity(n * n * nz);
    for z in 0..nz {
        for y in 0..n {
            for x in 0..n {
                let mut d2 = (x as f64 + 0.5 - half).powi(2) + (y as f64 + 0.5 - half).powi(2);
                if dim == 3 {
                    d2 += (z as f64 + 0.5 - half).powi(2);
                }
                data.push(if d2 < r * r { 255 } else { 0 });
            }
        }
    }
    let dims = if dim == 3 { vec![n, n, n] } else { vec![n, n] };
    RawImage {
        dims,
        data,
        bits: 8,
    }
}
