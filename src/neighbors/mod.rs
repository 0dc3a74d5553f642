//! Neighbour search: a cell-linked list with per-axis periodic wrap, and flat CSR
//! neighbour lists built from it in parallel.
//!
//! Lists are built in a fixed order (cells visited in a fixed stencil order, particles in a
//! cell in index order), so results do not depend on the thread count. Minimum-image
//! displacements are valid while each periodic edge is at least twice the search radius.

use crate::math::{Domain, Real, Vector};
use rayon::prelude::*;

mod half;
pub use half::{HalfList, PairSum, Summand};

/// Cells per search radius along each axis: cells of half the radius with a 5^D stencil
/// visit 42 % fewer candidates (in 3D) than radius-sized cells with a 3^D stencil.
const REACH: usize = 2;
const STENCIL: usize = 2 * REACH + 1;

/// Particles binned into cells of edge >= radius / REACH.
pub struct CellList<const D: usize> {
    domain: Domain<D>,
    origin: Vector<D>,
    cell_edge: Vector<D>,
    dims: [usize; D],
    /// `cell_start[c]..cell_start[c + 1]` indexes `sorted` for the particles in cell c.
    cell_start: Vec<u32>,
    sorted: Vec<u32>,
    /// Positions in cell order, so a cell's particles are read from contiguous memory.
    sorted_positions: Vec<Vector<D>>,
    radius: Real,
}

/// Why a neighbour search cannot be set up.
#[derive(Debug, thiserror::Error)]
pub enum NeighborError {
    #[error("periodic edge {axis} of length {length:.4e} is shorter than twice the interaction range {radius:.4e}; enlarge the domain")]
    PeriodTooShort {
        axis: char,
        length: Real,
        radius: Real,
    },
}

impl<const D: usize> CellList<D> {
    /// Bin `positions` for searches up to `radius`. Periodic axes span the domain; other
    /// axes span the particles' bounding box (walls may lie outside the domain).
    pub fn new(
        positions: &[Vector<D>],
        domain: &Domain<D>,
        radius: Real,
    ) -> Result<Self, NeighborError> {
        let mut lo = domain.min;
        let mut hi = domain.max;
        for a in 0..D {
            if domain.periodic[a] {
                let length = domain.max[a] - domain.min[a];
                if length < 2.0 * radius {
                    return Err(NeighborError::PeriodTooShort {
                        axis: crate::math::axis_name(a),
                        length,
                        radius,
                    });
                }
            } else {
                for p in positions {
                    lo[a] = lo[a].min(p[a]);
                    hi[a] = hi[a].max(p[a]);
                }
            }
        }
        let mut dims = [1usize; D];
        let mut cell_edge = Vector::<D>::zeros();
        for a in 0..D {
            let length = (hi[a] - lo[a]).max(radius);
            dims[a] = ((length * REACH as Real / radius).floor() as usize).max(1);
            cell_edge[a] = length / dims[a] as Real;
        }
        let mut list = Self {
            domain: *domain,
            origin: lo,
            cell_edge,
            dims,
            cell_start: Vec::new(),
            sorted: Vec::new(),
            sorted_positions: Vec::new(),
            radius,
        };
        list.bin(positions);
        Ok(list)
    }

    /// Binned particles in cell order (cells x fastest, index order within a cell).
    pub fn cell_order(&self) -> &[u32] {
        &self.sorted
    }

    /// The same list after the particles were renumbered by [`CellList::cell_order`]
    /// (new particle `k` is old `cell_order()[k]`): the binning is unchanged, only the
    /// indices become `0..n` in cell order.
    pub fn into_cell_numbering(mut self) -> Self {
        for (k, i) in self.sorted.iter_mut().enumerate() {
            *i = k as u32;
        }
        self
    }

    /// Cell coordinates of a position (clamped into the grid).
    #[inline]
    fn cell_of(&self, x: &Vector<D>) -> [usize; D] {
        let x = self.domain.wrap(*x);
        let mut c = [0usize; D];
        for a in 0..D {
            let t = ((x[a] - self.origin[a]) / self.cell_edge[a]).floor();
            c[a] = (t.max(0.0) as usize).min(self.dims[a] - 1);
        }
        c
    }

    #[inline]
    fn flat(&self, c: [usize; D]) -> usize {
        let mut f = 0;
        for a in (0..D).rev() {
            f = f * self.dims[a] + c[a];
        }
        f
    }

    /// Counting sort of particle indices by cell (stable: index order within a cell).
    fn bin(&mut self, positions: &[Vector<D>]) {
        let n_cells: usize = self.dims.iter().product();
        let cells: Vec<u32> = positions
            .par_iter()
            .map(|x| self.flat(self.cell_of(x)) as u32)
            .collect();
        let mut start = vec![0u32; n_cells + 1];
        for &c in &cells {
            start[c as usize + 1] += 1;
        }
        for c in 0..n_cells {
            start[c + 1] += start[c];
        }
        let mut fill = start.clone();
        let mut sorted = vec![0u32; positions.len()];
        for (i, &c) in cells.iter().enumerate() {
            sorted[fill[c as usize] as usize] = i as u32;
            fill[c as usize] += 1;
        }
        self.sorted_positions = sorted.iter().map(|&i| positions[i as usize]).collect();
        self.cell_start = start;
        self.sorted = sorted;
    }

    /// Neighbouring cell coordinates along one axis (unique after periodic wrap).
    fn axis_stencil(&self, a: usize, c: usize) -> ([usize; STENCIL], usize) {
        let n = self.dims[a];
        let mut out = [0usize; STENCIL];
        let mut len = 0;
        for d in -(REACH as i64)..=REACH as i64 {
            let mut k = c as i64 + d;
            if self.domain.periodic[a] {
                k = k.rem_euclid(n as i64);
            } else if k < 0 || k >= n as i64 {
                continue;
            }
            let k = k as usize;
            if !out[..len].contains(&k) {
                out[len] = k;
                len += 1;
            }
        }
        (out, len)
    }

    /// Call `f(j, x - x_j (minimum image), r^2)` for every binned particle j with r < radius
    /// of the point `x`, in a fixed order (positions as they were when binned). The point
    /// itself is reported if it is a particle.
    #[inline]
    pub fn for_each_near(&self, x: &Vector<D>, mut f: impl FnMut(usize, Vector<D>, Real)) {
        let x = &self.domain.wrap(*x);
        let c = self.cell_of(x);
        // Minimum images are needed only where the stencil crosses a periodic edge.
        let wraps = (0..D)
            .any(|a| self.domain.periodic[a] && (c[a] < REACH || c[a] + REACH >= self.dims[a]));
        // Along x (the fastest axis) neighbouring cells are contiguous in the sorted arrays:
        // scan each row of the stencil as at most two contiguous runs (two when it wraps).
        let nx = self.dims[0];
        let r = REACH as i64;
        let mut runs = [(0usize, 0usize); 2];
        let n_runs = if !self.domain.periodic[0] {
            runs[0] = (
                (c[0] as i64 - r).max(0) as usize,
                (c[0] + REACH).min(nx - 1),
            );
            1
        } else if nx < STENCIL {
            runs[0] = (0, nx - 1);
            1
        } else {
            let (lo, hi) = (c[0] as i64 - r, c[0] as i64 + r);
            if lo < 0 {
                runs = [(0, hi as usize), ((lo + nx as i64) as usize, nx - 1)];
                2
            } else if hi >= nx as i64 {
                runs = [(lo as usize, nx - 1), (0, (hi - nx as i64) as usize)];
                2
            } else {
                runs[0] = (lo as usize, hi as usize);
                1
            }
        };
        let stencils: [([usize; STENCIL], usize); D] = std::array::from_fn(|a| {
            if a == 0 {
                ([0; STENCIL], 1)
            } else {
                self.axis_stencil(a, c[a])
            }
        });
        let r2max = self.radius * self.radius;
        let rows: usize = stencils.iter().map(|s| s.1).product();
        for row in 0..rows {
            let mut rest = row;
            let mut cell = [0usize; D];
            for a in 1..D {
                let (ks, len) = stencils[a];
                cell[a] = ks[rest % len];
                rest /= len;
            }
            for &(k0, k1) in &runs[..n_runs] {
                cell[0] = k0;
                let first = self.cell_start[self.flat(cell)] as usize;
                cell[0] = k1;
                let last = self.cell_start[self.flat(cell) + 1] as usize;
                let cands = self.sorted[first..last]
                    .iter()
                    .zip(&self.sorted_positions[first..last]);
                if wraps {
                    for (&j, xj) in cands {
                        let d = self.domain.min_image(x - xj);
                        let r2 = d.norm_squared();
                        if r2 < r2max {
                            f(j as usize, d, r2);
                        }
                    }
                } else {
                    for (&j, xj) in cands {
                        let d = x - xj;
                        let r2 = d.norm_squared();
                        if r2 < r2max {
                            f(j as usize, d, r2);
                        }
                    }
                }
            }
        }
    }
}

/// Flat (CSR) neighbour lists: the neighbours of query `i` are
/// `indices[offsets[i]..offsets[i + 1]]`, self excluded, in a fixed order.
#[derive(Clone, Debug, Default)]
pub struct NeighborList {
    pub offsets: Vec<usize>,
    pub indices: Vec<u32>,
}

impl NeighborList {
    /// Neighbours within `radius` of each of the particles `queries` (a range of indices),
    /// among all `positions`.
    pub fn build<const D: usize>(
        positions: &[Vector<D>],
        queries: std::ops::Range<usize>,
        domain: &Domain<D>,
        radius: Real,
    ) -> Result<Self, NeighborError> {
        let cells = CellList::new(positions, domain, radius)?;
        Ok(Self::from_cells(&cells, positions, queries))
    }

    /// Same, reusing a cell list built over `positions` for at least this radius.
    pub fn from_cells<const D: usize>(
        cells: &CellList<D>,
        positions: &[Vector<D>],
        queries: std::ops::Range<usize>,
    ) -> Self {
        let offset = queries.start;
        Self::cross(cells, &positions[queries], Some(offset))
    }

    /// Neighbours among the particles binned in `cells` of each point in `queries`. With
    /// `self_offset = Some(k)`, query q is binned particle q + k and is left out of its list.
    pub fn cross<const D: usize>(
        cells: &CellList<D>,
        queries: &[Vector<D>],
        self_offset: Option<usize>,
    ) -> Self {
        Self::cross_where(cells, queries, |q, j, _| {
            self_offset.is_none_or(|o| j != q + o)
        })
    }

    /// Neighbours `j` of each query `q` for which `keep(q, j, r^2)`.
    pub fn cross_where<const D: usize>(
        cells: &CellList<D>,
        queries: &[Vector<D>],
        keep: impl Fn(usize, usize, Real) -> bool + Sync,
    ) -> Self {
        const CHUNK: usize = 2048;
        let chunks: Vec<(Vec<u32>, Vec<u32>)> = queries
            .par_chunks(CHUNK)
            .enumerate()
            .map(|(c, chunk)| {
                let mut counts = Vec::with_capacity(chunk.len());
                let mut idx = Vec::with_capacity(chunk.len() * 32);
                for (k, x) in chunk.iter().enumerate() {
                    let q = c * CHUNK + k;
                    let before = idx.len();
                    cells.for_each_near(x, |j, _, r2| {
                        if keep(q, j, r2) {
                            idx.push(j as u32);
                        }
                    });
                    counts.push((idx.len() - before) as u32);
                }
                (counts, idx)
            })
            .collect();
        let mut offsets = Vec::with_capacity(queries.len() + 1);
        offsets.push(0);
        let mut indices = Vec::with_capacity(chunks.iter().map(|c| c.1.len()).sum());
        for (counts, idx) in chunks {
            for c in counts {
                offsets.push(offsets.last().unwrap() + c as usize);
            }
            indices.extend_from_slice(&idx);
        }
        Self { offsets, indices }
    }

    pub fn len(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Neighbours of query `i` (relative to the query range start).
    #[inline]
    pub fn of(&self, i: usize) -> &[u32] {
        &self.indices[self.offsets[i]..self.offsets[i + 1]]
    }

    /// The transposed lists over `n` neighbours: for each neighbour `j < n`, the queries that
    /// list it, in increasing order, and for each transposed entry the position of the entry
    /// of `self` it came from (so that per-entry data can follow).
    ///
    /// # Panics
    /// If an index is `n` or more.
    pub fn transpose(&self, n: usize) -> (Self, Vec<usize>) {
        let mut offsets = vec![0usize; n + 1];
        for &j in &self.indices {
            offsets[j as usize + 1] += 1;
        }
        for j in 0..n {
            offsets[j + 1] += offsets[j];
        }
        let mut next = offsets[..n].to_vec();
        let mut indices = vec![0u32; self.indices.len()];
        let mut source = vec![0usize; self.indices.len()];
        for q in 0..self.len() {
            for e in self.offsets[q]..self.offsets[q + 1] {
                let j = self.indices[e] as usize;
                indices[next[j]] = q as u32;
                source[next[j]] = e;
                next[j] += 1;
            }
        }
        (Self { offsets, indices }, source)
    }
}

/// O(N^2) reference: neighbours within `radius` (self excluded), sorted by index.
pub fn naive_neighbors<const D: usize>(
    positions: &[Vector<D>],
    i: usize,
    domain: &Domain<D>,
    radius: Real,
) -> Vec<u32> {
    (0..positions.len())
        .filter(|&j| {
            j != i && domain.min_image(positions[i] - positions[j]).norm_squared() < radius * radius
        })
        .map(|j| j as u32)
        .collect()
}

#[cfg(test)]
mod tests {
    #[test]
    fn transpose_lists_each_query_under_its_neighbours() {
        let list = NeighborList {
            offsets: vec![0, 2, 2, 5],
            indices: vec![1, 3, 0, 1, 3],
        };
        let (t, source) = list.transpose(4);
        assert_eq!(t.offsets, vec![0, 1, 3, 3, 5]);
        assert_eq!(t.indices, vec![2, 0, 2, 0, 2]);
        for (k, &e) in source.iter().enumerate() {
            let j = (0..4)
                .find(|&j| t.offsets[j] <= k && k < t.offsets[j + 1])
                .unwrap();
            assert_eq!(list.indices[e] as usize, j);
        }
        assert_eq!(source, vec![2, 0, 3, 1, 4]);
    }

    use super::*;

    fn random_points<const D: usize>(n: usize, domain: &Domain<D>, seed: u64) -> Vec<Vector<D>> {
        let mut rng = crate::random::Rng::new(seed);
        let mut next = || rng.uniform();
        (0..n)
            .map(|_| {
                let mut x = Vector::<D>::zeros();
                for a in 0..D {
                    // Non-periodic axes may have particles outside the box (walls).
                    let l = domain.max[a] - domain.min[a];
                    let pad = if domain.periodic[a] { 0.0 } else { 0.2 * l };
                    x[a] = domain.min[a] - pad + next() * (l + 2.0 * pad);
                }
                x
            })
            .collect()
    }

    fn check<const D: usize>(domain: Domain<D>, radius: Real, n: usize) {
        let pts = random_points(n, &domain, 7);
        let list = NeighborList::build(&pts, 0..n, &domain, radius).unwrap();
        for i in 0..n {
            let mut got = list.of(i).to_vec();
            got.sort_unstable();
            assert_eq!(
                got,
                naive_neighbors(&pts, i, &domain, radius),
                "particle {i}"
            );
        }
    }

    #[test]
    fn matches_naive_search_2d_and_3d_with_mixed_periodicity() {
        let d2 = Domain::<2>::new(
            Vector::<2>::zeros(),
            Vector::<2>::new(10.0, 6.0),
            [true, false],
        );
        check(d2, 1.3, 800);
        let d3 = Domain::<3>::new(
            Vector::<3>::zeros(),
            Vector::<3>::new(5.0, 4.0, 6.0),
            [true, true, false],
        );
        check(d3, 1.1, 1500);
    }

    #[test]
    fn periodic_axis_with_two_cells_does_not_double_count() {
        // Edge 2.5 r: floor gives 2 cells; the stencil must visit each once.
        let d = Domain::<2>::new(
            Vector::<2>::zeros(),
            Vector::<2>::new(2.5, 8.0),
            [true, true],
        );
        check(d, 1.0, 300);
    }

    #[test]
    fn cell_numbering_matches_a_fresh_list_of_the_renumbered_particles() {
        let d = Domain::<2>::new(
            Vector::<2>::zeros(),
            Vector::<2>::new(10.0, 6.0),
            [true, false],
        );
        let pts = random_points(600, &d, 11);
        let cells = CellList::new(&pts, &d, 1.3).unwrap();
        let renumbered: Vec<Vector<2>> = cells
            .cell_order()
            .iter()
            .map(|&i| pts[i as usize])
            .collect();
        let reused = NeighborList::from_cells(&cells.into_cell_numbering(), &renumbered, 0..600);
        let fresh = NeighborList::build(&renumbered, 0..600, &d, 1.3).unwrap();
        assert_eq!(reused.offsets, fresh.offsets);
        assert_eq!(reused.indices, fresh.indices);
    }

    #[test]
    fn too_short_period_is_an_error() {
        let d = Domain::<2>::new(
            Vector::<2>::zeros(),
            Vector::<2>::new(1.5, 8.0),
            [true, true],
        );
        assert!(NeighborList::build(&random_points(10, &d, 1), 0..10, &d, 1.0).is_err());
    }

    #[test]
    fn independent_of_thread_count() {
        let d = Domain::<3>::new(
            Vector::<3>::zeros(),
            Vector::<3>::new(6.0, 6.0, 6.0),
            [true, true, true],
        );
        let pts = random_points(5000, &d, 3);
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let a = one.install(|| NeighborList::build(&pts, 0..5000, &d, 1.0).unwrap());
        let b = NeighborList::build(&pts, 0..5000, &d, 1.0).unwrap();
        assert_eq!(a.offsets, b.offsets);
        assert_eq!(a.indices, b.indices);
    }
}
