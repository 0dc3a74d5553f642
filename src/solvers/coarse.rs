//! Coarse (Darcy-scale) pressure correction for the steady Stokes solve.
//!
//! Beyond the pore scale the steady Stokes system acts as Darcy flow: its pressure Schur
//! complement `S = -D A^-1 G` takes a slowly varying pressure to `(k / (phi mu^2)) L p`,
//! where `L` is the pair Laplacian with the Morris factors `|c_v F_ij|` (`solvers::steady`),
//! `k` the permeability and `phi` the porosity. The system's diagonal scaling sees only the
//! pore scale, so without more a Krylov method needs iterations in proportion to the domain's
//! extent in pores to carry the pressure across it.
//!
//! This preconditioner adds the inverse of that Darcy operator on aggregates (cubes of
//! `block` lattice spacings) to the diagonal's: for the scaled pressure block,
//! `S^-1 ~ I + beta E (P^T L P)^-1 E^T`, the additive form of Cahouet & Chabard's
//! preconditioner for the generalised Stokes problem. `P` is the aggregates' indicator, `E`
//! the same in the system's scaled pressure units, and `beta = phi mu^2 / k` with `k` from a
//! Kozeny-type estimate (`phi r_h^2 / c`, hydraulic radius `r_h` = pore volume over wall
//! area, `c` calibrated). The coarse system is solved by conjugate gradients, preconditioned
//! by a V-cycle over further 2 x 2 (x 2) aggregation, to a tolerance far below any outer
//! one, so the correction is a fixed linear map to rounding. Every sum runs in a fixed
//! order: the result does not depend on the thread count.

use crate::math::{Domain, Real, Vector};
use crate::neighbors::NeighborList;
use rayon::prelude::*;

/// The constant `c` of the Kozeny estimate `k = phi r_h^2 / c` that sets the correction's
/// weight. Kozeny's own is about 5 for granular media; this one is calibrated for the
/// fewest iterations on rock images (docs/steady-stokes.md): a larger weight helps the
/// larger domains.
const KOZENY_CONSTANT: Real = 45.0;
/// Relative residual of the coarse solve.
const COARSE_TOLERANCE: Real = 1e-8;
/// Coarse rows from which a Laplacian application runs in parallel.
const PARALLEL_ROWS: usize = 2048;
/// Fine rows per chunk of the coarse assembly (fixed, so sums do not depend on threads).
const ASSEMBLY_CHUNK: usize = 2048;

/// The coarse correction of one system.
pub struct CoarsePressure {
    /// Aggregate of each fluid particle, in the system's order.
    aggregate: Vec<u32>,
    /// Fluid particles of each aggregate.
    members: NeighborList,
    /// Each fluid particle's entry of `E`: the inverse of its pressure scale.
    weight: Vec<Real>,
    /// The coarse Laplacian `P^T L P` and its multigrid hierarchy.
    multigrid: Multigrid,
    /// Connected component of each aggregate (the Laplacian's null space is the constants
    /// on each), and their count.
    component: Vec<u32>,
    n_components: usize,
    /// `beta = phi mu^2 / k`.
    gain: Real,
}

/// What the coarse correction is built from besides the fluid pairs: the fluid particles in
/// the system's order, the aggregate size and the weights.
pub struct CoarseInput<'a, const D: usize> {
    pub positions: &'a [Vector<D>],
    pub domain: &'a Domain<D>,
    pub spacing: Real,
    /// Aggregate edge in lattice spacings.
    pub block: usize,
    /// Inverse pressure scale of each fluid particle.
    pub weight: Vec<Real>,
    /// `beta = phi mu^2 / k`.
    pub gain: Real,
}

/// Kozeny estimate of `beta = phi mu^2 / k`: `n_fluid` fluid particles, `n_wall_layer` of
/// them next to a wall, `porosity`, viscosity `mu`, lattice `spacing`. `None` without walls
/// (no Darcy regime).
pub fn darcy_gain(
    n_fluid: usize,
    n_wall_layer: usize,
    porosity: Real,
    viscosity: Real,
    spacing: Real,
) -> Option<Real> {
    if n_wall_layer == 0 || n_fluid == 0 {
        return None;
    }
    let hydraulic_radius = spacing * n_fluid as Real / n_wall_layer as Real;
    let k = porosity * hydraulic_radius * hydraulic_radius / KOZENY_CONSTANT;
    Some(porosity * viscosity * viscosity / k)
}

impl CoarsePressure {
    /// Aggregates and the coarse Laplacian. `pairs(i)` lists fluid particle `i`'s fluid
    /// neighbours `j > i` with the pair's weight `|c_v F_ij|`. `None` when there are fewer
    /// than two aggregates (nothing to correct).
    pub fn new<const D: usize, I>(
        input: CoarseInput<'_, D>,
        pairs: impl Fn(usize) -> I + Sync,
    ) -> Option<Self>
    where
        I: Iterator<Item = (usize, Real)>,
    {
        let CoarseInput {
            positions,
            domain,
            spacing,
            block,
            weight,
            gain,
        } = input;
        let nf = positions.len();
        let edge = block as Real * spacing;
        let lengths = domain.lengths();
        let counts: [usize; D] =
            std::array::from_fn(|a| ((lengths[a] / edge).floor() as usize).max(1));
        let n_cells: usize = counts.iter().product();
        // Cell of each fluid particle (the last cell on an axis takes the remainder).
        let cell_of = |x: &Vector<D>| {
            let x = domain.wrap(*x);
            let mut index = 0;
            for a in (0..D).rev() {
                let c =
                    (((x[a] - domain.min[a]) / edge).floor().max(0.0) as usize).min(counts[a] - 1);
                index = index * counts[a] + c;
            }
            index
        };
        let cells: Vec<usize> = positions.par_iter().map(cell_of).collect();
        // Number the cells that hold fluid.
        let mut number = vec![u32::MAX; n_cells];
        let mut n = 0u32;
        for &c in &cells {
            if number[c] == u32::MAX {
                number[c] = n;
                n += 1;
            }
        }
        let n = n as usize;
        if n < 2 {
            return None;
        }
        let aggregate: Vec<u32> = cells.iter().map(|&c| number[c]).collect();
        // Each particle lists its one aggregate; the transpose lists each aggregate's particles.
        let membership = NeighborList {
            offsets: (0..=nf).collect(),
            indices: aggregate.clone(),
        };
        let (members, _) = membership.transpose(n);
        // Couplings between aggregates, summed in fixed chunks of fine rows, then merged in
        // chunk order.
        let chunks: Vec<Vec<(u32, u32, Real)>> = (0..nf.div_ceil(ASSEMBLY_CHUNK))
            .into_par_iter()
            .map(|c| {
                let mut entries = Vec::new();
                for i in c * ASSEMBLY_CHUNK..((c + 1) * ASSEMBLY_CHUNK).min(nf) {
                    for (j, w) in pairs(i) {
                        let (a, b) = (aggregate[i], aggregate[j]);
                        if a != b {
                            entries.push((a.min(b), a.max(b), w));
                        }
                    }
                }
                merge_sorted(entries)
            })
            .collect();
        let entries = merge_sorted(chunks.into_iter().flatten().collect());
        let laplacian = Laplacian::from_entries(n, &entries);
        let (component, n_components) = laplacian.components();
        // Grid cell of each aggregate, for the next levels' aggregation.
        let mut grid_cell = vec![0usize; n];
        for (c, &a) in number.iter().enumerate() {
            if a != u32::MAX {
                grid_cell[a as usize] = c;
            }
        }
        let multigrid = Multigrid::new(laplacian, grid_cell, counts.to_vec());
        Some(Self {
            aggregate,
            members,
            weight,
            multigrid,
            component,
            n_components,
            gain,
        })
    }

    /// Number of aggregates.
    pub fn len(&self) -> usize {
        self.component.len()
    }

    pub fn is_empty(&self) -> bool {
        self.component.is_empty()
    }

    /// `x = y + beta E L_c^-1 E^T y` for the scaled pressures `y`.
    pub fn apply(&self, y: &[Real], x: &mut [Real]) {
        let (members, weight) = (&self.members, &self.weight);
        let mut rhs: Vec<Real> = (0..self.len())
            .into_par_iter()
            .map(|a| {
                members
                    .of(a)
                    .iter()
                    .map(|&i| weight[i as usize] * y[i as usize])
                    .sum()
            })
            .collect();
        self.remove_constants(&mut rhs);
        let mut c = self.multigrid.solve(&rhs);
        self.remove_constants(&mut c);
        let gain = self.gain;
        let aggregate = &self.aggregate;
        x.par_iter_mut().zip(y).enumerate().for_each(|(i, (x, y))| {
            *x = y + gain * weight[i] * c[aggregate[i] as usize];
        });
    }

    /// Subtract each connected component's mean (the Laplacian's null space).
    fn remove_constants(&self, x: &mut [Real]) {
        let mut sum = vec![0.0; self.n_components];
        let mut count = vec![0usize; self.n_components];
        for (v, &c) in x.iter().zip(&self.component) {
            sum[c as usize] += v;
            count[c as usize] += 1;
        }
        for (v, &c) in x.iter_mut().zip(&self.component) {
            *v -= sum[c as usize] / count[c as usize] as Real;
        }
    }
}

/// A graph Laplacian `(L x)_a = d_a x_a - sum_b w_ab x_b`, with positive couplings `w_ab` and
/// `d_a = sum_b w_ab`.
struct Laplacian {
    row_offsets: Vec<usize>,
    columns: Vec<u32>,
    couplings: Vec<Real>,
    diagonal: Vec<Real>,
}

impl Laplacian {
    /// From each coupling `(a, b, w)` with `a < b` once.
    fn from_entries(n: usize, entries: &[(u32, u32, Real)]) -> Self {
        let mut row_offsets = vec![0usize; n + 1];
        let mut diagonal = vec![0.0; n];
        for &(a, b, w) in entries {
            row_offsets[a as usize + 1] += 1;
            row_offsets[b as usize + 1] += 1;
            diagonal[a as usize] += w;
            diagonal[b as usize] += w;
        }
        for a in 0..n {
            row_offsets[a + 1] += row_offsets[a];
        }
        let mut fill = row_offsets.clone();
        let mut columns = vec![0u32; 2 * entries.len()];
        let mut couplings = vec![0.0; 2 * entries.len()];
        for &(a, b, w) in entries {
            for (r, c) in [(a, b), (b, a)] {
                let k = fill[r as usize];
                columns[k] = c;
                couplings[k] = w;
                fill[r as usize] += 1;
            }
        }
        Self {
            row_offsets,
            columns,
            couplings,
            diagonal,
        }
    }

    fn len(&self) -> usize {
        self.diagonal.len()
    }

    /// `out = L x`.
    fn apply(&self, x: &[Real], out: &mut [Real]) {
        let row = |a: usize| {
            let range = self.row_offsets[a]..self.row_offsets[a + 1];
            let off: Real = self.couplings[range.clone()]
                .iter()
                .zip(&self.columns[range])
                .map(|(w, &b)| w * x[b as usize])
                .sum();
            self.diagonal[a] * x[a] - off
        };
        // Rows are independent: in parallel where there are enough to pay for it.
        if self.len() >= PARALLEL_ROWS {
            out.par_iter_mut()
                .enumerate()
                .for_each(|(a, o)| *o = row(a));
        } else {
            out.iter_mut().enumerate().for_each(|(a, o)| *o = row(a));
        }
    }

    /// `out = r - L x`.
    fn residual(&self, r: &[Real], x: &[Real], out: &mut [Real]) {
        self.apply(x, out);
        out.iter_mut().zip(r).for_each(|(o, r)| *o = r - *o);
    }

    /// Galerkin coarsening `P^T L P` onto the groups `parent` (`n` of them).
    fn coarsen(&self, parent: &[u32], n: usize) -> Self {
        let mut entries = Vec::new();
        for a in 0..self.len() {
            for k in self.row_offsets[a]..self.row_offsets[a + 1] {
                let b = self.columns[k] as usize;
                let (pa, pb) = (parent[a], parent[b]);
                if a < b && pa != pb {
                    entries.push((pa.min(pb), pa.max(pb), self.couplings[k]));
                }
            }
        }
        Self::from_entries(n, &merge_sorted(entries))
    }

    /// Connected components: the component of each node, and their count.
    fn components(&self) -> (Vec<u32>, usize) {
        let n = self.len();
        let mut component = vec![u32::MAX; n];
        let mut count = 0u32;
        let mut stack = Vec::new();
        for start in 0..n {
            if component[start] != u32::MAX {
                continue;
            }
            component[start] = count;
            stack.push(start);
            while let Some(a) = stack.pop() {
                let range = self.row_offsets[a]..self.row_offsets[a + 1];
                for &b in &self.columns[range] {
                    if component[b as usize] == u32::MAX {
                        component[b as usize] = count;
                        stack.push(b as usize);
                    }
                }
            }
            count += 1;
        }
        (component, count as usize)
    }
}

/// Aggregates at most this many are solved directly.
const DIRECT_SIZE: usize = 256;
/// Damping of the Jacobi smoother (the Laplacian's `D^-1 L` has eigenvalues in `[0, 2]`).
const JACOBI_DAMPING: Real = 0.6;

/// Conjugate gradients on a coarse Laplacian, preconditioned by a V-cycle over grid
/// aggregation (2 x 2 (x 2) cells a level, Jacobi smoothing, a direct solve at the bottom).
struct Multigrid {
    /// Each level's Laplacian and each node's group on the next level.
    levels: Vec<(Laplacian, Vec<u32>)>,
    /// The last level: its Laplacian, and the Cholesky factor of it plus the rank-one
    /// constant of each component, which makes it definite and leaves the solution of a
    /// consistent right-hand side unchanged but for its mean.
    bottom: Laplacian,
    factor: nalgebra::Cholesky<Real, nalgebra::Dyn>,
}

impl Multigrid {
    /// Levels from `laplacian` on the nodes at `grid_cell` of a grid of `counts` cells.
    fn new(laplacian: Laplacian, mut grid_cell: Vec<usize>, mut counts: Vec<usize>) -> Self {
        let mut levels = Vec::new();
        let mut current = laplacian;
        while current.len() > DIRECT_SIZE && counts.iter().any(|&c| c > 1) {
            let next_counts: Vec<usize> = counts.iter().map(|c| c.div_ceil(2)).collect();
            let coarse_cell = |cell: usize| {
                let (mut rest, mut index, mut stride) = (cell, 0, 1);
                for (c, nc) in counts.iter().zip(&next_counts) {
                    index += (rest % c) / 2 * stride;
                    rest /= c;
                    stride *= nc;
                }
                index
            };
            let mut number = vec![u32::MAX; next_counts.iter().product()];
            let mut n = 0u32;
            let mut parent = Vec::with_capacity(current.len());
            let mut next_cell = Vec::new();
            for &cell in &grid_cell {
                let c = coarse_cell(cell);
                if number[c] == u32::MAX {
                    number[c] = n;
                    next_cell.push(c);
                    n += 1;
                }
                parent.push(number[c]);
            }
            let next = current.coarsen(&parent, n as usize);
            levels.push((current, parent));
            current = next;
            grid_cell = next_cell;
            counts = next_counts;
        }
        let n = current.len();
        let (component, n_components) = current.components();
        let mean = current.diagonal.iter().sum::<Real>() / n as Real;
        let shift = if mean > 0.0 { mean } else { 1.0 };
        let mut size = vec![0usize; n_components];
        for &c in &component {
            size[c as usize] += 1;
        }
        let mut dense = nalgebra::DMatrix::<Real>::zeros(n, n);
        for a in 0..n {
            dense[(a, a)] = current.diagonal[a];
            for k in current.row_offsets[a]..current.row_offsets[a + 1] {
                dense[(a, current.columns[k] as usize)] -= current.couplings[k];
            }
            for b in 0..n {
                if component[a] == component[b] {
                    dense[(a, b)] += shift / size[component[a] as usize] as Real;
                }
            }
        }
        let factor = dense
            .cholesky()
            .expect("a graph Laplacian plus its components' constants is definite");
        Self {
            levels,
            bottom: current,
            factor,
        }
    }

    /// One V-cycle on level `l` for the residual `r`.
    fn cycle(&self, l: usize, r: &[Real]) -> Vec<Real> {
        let Some((laplacian, parent)) = self.levels.get(l) else {
            let b = nalgebra::DVector::from_column_slice(r);
            return self.factor.solve(&b).as_slice().to_vec();
        };
        let n = laplacian.len();
        let smooth = |x: &mut [Real], res: &[Real]| {
            for ((x, r), d) in x.iter_mut().zip(res).zip(&laplacian.diagonal) {
                if *d > 0.0 {
                    *x += JACOBI_DAMPING * r / d;
                }
            }
        };
        let mut x = vec![0.0; n];
        smooth(&mut x, r);
        let mut res = vec![0.0; n];
        laplacian.residual(r, &x, &mut res);
        let n_next = self
            .levels
            .get(l + 1)
            .map_or(self.bottom.len(), |(lap, _)| lap.len());
        let mut coarse = vec![0.0; n_next];
        for (v, &p) in res.iter().zip(parent) {
            coarse[p as usize] += v;
        }
        let correction = self.cycle(l + 1, &coarse);
        for (x, &p) in x.iter_mut().zip(parent) {
            *x += correction[p as usize];
        }
        laplacian.residual(r, &x, &mut res);
        smooth(&mut x, &res);
        x
    }

    /// `L x = b` for `b` free of the null space, by conjugate gradients preconditioned with
    /// one V-cycle, to the relative residual `COARSE_TOLERANCE`.
    fn solve(&self, b: &[Real]) -> Vec<Real> {
        let Some((laplacian, _)) = self.levels.first() else {
            return self.cycle(0, b);
        };
        let dot = |x: &[Real], y: &[Real]| -> Real { x.iter().zip(y).map(|(a, b)| a * b).sum() };
        let n = b.len();
        let mut x = vec![0.0; n];
        let target = COARSE_TOLERANCE * dot(b, b).sqrt();
        if target == 0.0 {
            return x;
        }
        let mut r = b.to_vec();
        let mut z = self.cycle(0, &r);
        let mut p = z.clone();
        let mut q = vec![0.0; n];
        let mut rz = dot(&r, &z);
        for _ in 0..n {
            laplacian.apply(&p, &mut q);
            let pq = dot(&p, &q);
            if pq <= 0.0 {
                break;
            }
            let alpha = rz / pq;
            x.iter_mut().zip(&p).for_each(|(x, p)| *x += alpha * p);
            r.iter_mut().zip(&q).for_each(|(r, q)| *r -= alpha * q);
            if dot(&r, &r).sqrt() <= target {
                break;
            }
            z = self.cycle(0, &r);
            let rz_next = dot(&r, &z);
            let beta = rz_next / rz;
            rz = rz_next;
            p.iter_mut().zip(&z).for_each(|(p, z)| *p = z + beta * *p);
        }
        x
    }
}

/// Sort `(a, b, w)` by `(a, b)` keeping the order of equal keys, and sum their `w` in that
/// order.
fn merge_sorted(mut entries: Vec<(u32, u32, Real)>) -> Vec<(u32, u32, Real)> {
    entries.sort_by_key(|&(a, b, _)| (a, b));
    let mut out: Vec<(u32, u32, Real)> = Vec::with_capacity(entries.len());
    for (a, b, w) in entries {
        match out.last_mut() {
            Some(last) if last.0 == a && last.1 == b => last.2 += w,
            _ => out.push((a, b, w)),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::random::Rng;

    /// A periodic `n x n` grid Laplacian with random couplings in [0.01, 1] (a rough
    /// conductance field, as a rock's aggregates have).
    fn grid_laplacian(n: usize, seed: u64) -> Laplacian {
        let mut rng = Rng::new(seed);
        let mut entries = Vec::new();
        for y in 0..n {
            for x in 0..n {
                let a = (y * n + x) as u32;
                for b in [y * n + (x + 1) % n, ((y + 1) % n) * n + x] {
                    let w = 0.01 + 0.99 * rng.uniform();
                    entries.push((a.min(b as u32), a.max(b as u32), w));
                }
            }
        }
        Laplacian::from_entries(n * n, &merge_sorted(entries))
    }

    #[test]
    fn multigrid_solves_a_rough_grid_laplacian() {
        let n = 48;
        let multigrid = Multigrid::new(grid_laplacian(n, 3), (0..n * n).collect(), vec![n, n]);
        assert!(
            multigrid.levels.len() >= 2,
            "{} levels",
            multigrid.levels.len()
        );
        let mut rng = Rng::new(5);
        let mut b: Vec<Real> = (0..n * n).map(|_| rng.uniform() - 0.5).collect();
        let mean = b.iter().sum::<Real>() / b.len() as Real;
        b.iter_mut().for_each(|v| *v -= mean);
        let x = multigrid.solve(&b);
        let mut r = vec![0.0; b.len()];
        multigrid.levels[0].0.residual(&b, &x, &mut r);
        let norm = |v: &[Real]| v.iter().map(|a| a * a).sum::<Real>().sqrt();
        let relative = norm(&r) / norm(&b);
        assert!(
            relative < 1.1 * COARSE_TOLERANCE,
            "relative residual {relative:.2e}"
        );
    }

    #[test]
    fn coarsening_keeps_a_laplacian() {
        let n = 6;
        let fine = grid_laplacian(n, 7);
        let parent: Vec<u32> = (0..n * n)
            .map(|c| ((c / n / 2) * (n / 2) + (c % n) / 2) as u32)
            .collect();
        let coarse = fine.coarsen(&parent, n * n / 4);
        // Rows sum to zero, and the total coupling across groups is conserved.
        let ones = vec![1.0; coarse.len()];
        let mut out = vec![0.0; coarse.len()];
        coarse.apply(&ones, &mut out);
        assert!(out.iter().all(|v| v.abs() < 1e-12), "{out:?}");
        let across: Real = (0..fine.len())
            .flat_map(|a| {
                let fine = &fine;
                let parent = &parent;
                (fine.row_offsets[a]..fine.row_offsets[a + 1])
                    .filter(move |&k| parent[a] != parent[fine.columns[k] as usize])
                    .map(move |k| fine.couplings[k])
            })
            .sum();
        let total: Real = coarse.diagonal.iter().sum();
        assert!((total - across).abs() < 1e-12 * total, "{total} {across}");
    }
}
