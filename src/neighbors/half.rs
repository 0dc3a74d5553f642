//! Half neighbour lists and the pair sums over them.
//!
//! Every SPH pair term is symmetric or antisymmetric in the pair, so each fluid–fluid pair is
//! visited once (under its lower index) and its term added to both particles; wall
//! neighbours, frozen, only receive nothing. This halves the kernel evaluations of a full
//! list. To add to `j` without races or atomics, the fluid queries are cut into fixed blocks
//! (independent of the thread count, so sums are bitwise reproducible); each block writes into
//! its own buffer spanning its queries up to the highest fluid index it touches, and the
//! buffers are added in block order. With particles in cell order (the flow solver reorders
//! them at each rebuild) a block's buffer is its own queries plus a few cell rows.

use super::{CellList, NeighborList};
use crate::math::{Real, Vector};
use rayon::prelude::*;

/// A quantity summed over pairs: a scalar, a vector, or a pair of them summed in one sweep.
pub trait Summand: Copy + Send + Sync {
    fn zero() -> Self;
    fn add(&mut self, other: Self);
}

/// A [`Summand`] whose pair term for the second particle follows from the first's.
///
/// A pair term is a function of `x_i - x_j` and of differences of particle fields, so a
/// scalar term is symmetric in the pair (number density, continuity rate) and a vector term,
/// directed along `x_i - x_j` or a field difference, is antisymmetric (forces, concentration
/// gradients): [`PairSum::partner`] gives `t_ji` from `t_ij`.
pub trait PairSum: Summand {
    /// The second particle's term `t_ji`.
    fn partner(self) -> Self;
}

impl Summand for Real {
    #[inline(always)]
    fn zero() -> Self {
        0.0
    }
    #[inline(always)]
    fn add(&mut self, other: Self) {
        *self += other;
    }
}

impl PairSum for Real {
    #[inline(always)]
    fn partner(self) -> Self {
        self
    }
}

impl<const D: usize> Summand for Vector<D> {
    #[inline(always)]
    fn zero() -> Self {
        Vector::<D>::zeros()
    }
    #[inline(always)]
    fn add(&mut self, other: Self) {
        *self += other;
    }
}

impl<const D: usize> PairSum for Vector<D> {
    #[inline(always)]
    fn partner(self) -> Self {
        -self
    }
}

impl<A: Summand, B: Summand> Summand for (A, B) {
    #[inline(always)]
    fn zero() -> Self {
        (A::zero(), B::zero())
    }
    #[inline(always)]
    fn add(&mut self, other: Self) {
        self.0.add(other.0);
        self.1.add(other.1);
    }
}

impl<A: PairSum, B: PairSum> PairSum for (A, B) {
    #[inline(always)]
    fn partner(self) -> Self {
        (self.0.partner(), self.1.partner())
    }
}

/// Queries `start..end` write to buffer entries `start..reach`.
#[derive(Clone, Copy, Debug)]
struct Block {
    start: usize,
    end: usize,
    reach: usize,
}

/// Smallest block of queries; blocks grow until the buffers hold at most this many entries
/// per fluid particle.
const MIN_BLOCK: usize = 512;
const MAX_BUFFER_RATIO: usize = 3;

/// Each pair of the first `n_fluid` particles once (under the lower index), and every
/// neighbour `j >= n_fluid` (walls) of each of them.
#[derive(Clone, Debug, Default)]
pub struct HalfList {
    pub list: NeighborList,
    n_fluid: usize,
    blocks: Vec<Block>,
    buffer_len: usize,
    /// Whether each query's neighbours are in ascending order (fluid before walls).
    sorted: bool,
}

impl HalfList {
    /// Neighbours within the cells' radius of the fluid particles `0..n_fluid` of
    /// `positions` (binned in `cells`), each fluid pair once.
    pub fn from_cells<const D: usize>(
        cells: &CellList<D>,
        positions: &[Vector<D>],
        n_fluid: usize,
    ) -> Self {
        Self::shell(cells, positions, n_fluid, 0.0)
    }

    /// [`HalfList::from_cells`] without the pairs closer than `inner`.
    pub fn shell<const D: usize>(
        cells: &CellList<D>,
        positions: &[Vector<D>],
        n_fluid: usize,
        inner: Real,
    ) -> Self {
        let inner2 = inner * inner;
        let keep = |i, j, r2| j > i && r2 >= inner2;
        let list = NeighborList::cross_where(cells, &positions[..n_fluid], keep);
        Self::new(list, n_fluid)
    }

    /// Wrap a list in which query `i` holds only neighbours `j > i`.
    pub fn new(list: NeighborList, n_fluid: usize) -> Self {
        let n = list.len();
        let reach_of = |i: usize| {
            list.of(i)
                .iter()
                .map(|&j| j as usize)
                .filter(|&j| j < n_fluid)
                .max()
                .map_or(i + 1, |j| j + 1)
        };
        let reach: Vec<usize> = (0..n).into_par_iter().map(reach_of).collect();
        let plan = |size: usize| -> Vec<Block> {
            (0..n)
                .step_by(size.max(1))
                .map(|start| {
                    let end = (start + size).min(n);
                    let reach = reach[start..end].iter().copied().max().unwrap_or(end);
                    Block { start, end, reach }
                })
                .collect()
        };
        let mut size = MIN_BLOCK;
        let mut blocks = plan(size);
        let total = |b: &[Block]| b.iter().map(|b| b.reach - b.start).sum::<usize>();
        while size < n && total(&blocks) > MAX_BUFFER_RATIO * n {
            size *= 2;
            blocks = plan(size);
        }
        let buffer_len = total(&blocks);
        Self {
            list,
            n_fluid,
            blocks,
            buffer_len,
            sorted: false,
        }
    }

    /// Sort each query's neighbours ascending, so its fluid neighbours come before its walls
    /// (which [`HalfList::sum_split`] needs) and are read in memory order. Slots change:
    /// per-slot quantities are to be computed after.
    pub fn sort_rows(&mut self) {
        let offsets = &self.list.offsets;
        let mut rows: Vec<&mut [u32]> = Vec::with_capacity(self.list.len());
        let mut rest = self.list.indices.as_mut_slice();
        for i in 0..offsets.len() - 1 {
            let (head, tail) = rest.split_at_mut(offsets[i + 1] - offsets[i]);
            rows.push(head);
            rest = tail;
        }
        rows.into_par_iter().for_each(|r| r.sort_unstable());
        self.sorted = true;
    }

    pub fn n_fluid(&self) -> usize {
        self.n_fluid
    }

    /// Queries per block (the last may be shorter).
    pub fn block_size(&self) -> usize {
        self.blocks.first().map_or(0, |b| b.end - b.start)
    }

    /// `out[i] = sum_j t_ij` over all neighbours `j` of each fluid particle `i` (fluid and
    /// wall), where `term(i, j)` gives `t_ij` for `i < j` (or `None` for no interaction) and
    /// [`PairSum::partner`] gives `t_ji` from it. `scratch` is reused between calls.
    pub fn sum<T: PairSum>(
        &self,
        scratch: &mut Vec<T>,
        out: &mut [T],
        term: impl Fn(usize, usize) -> Option<T> + Sync,
    ) {
        self.sum_then(scratch, out, term, |_, _| {});
    }

    /// [`HalfList::sum`], then `finish(i, &mut out[i])` on each complete sum (in the same
    /// parallel pass).
    pub fn sum_then<T: PairSum>(
        &self,
        scratch: &mut Vec<T>,
        out: &mut [T],
        term: impl Fn(usize, usize) -> Option<T> + Sync,
        finish: impl Fn(usize, &mut T) + Sync,
    ) {
        self.sum_slots_then(scratch, out, |i, j, _| term(i, j), finish);
    }

    /// [`HalfList::sum`] with `term(i, j, k)` also given the pair's slot `k` in
    /// `self.list.indices`, so per-pair quantities computed once can be read back by slot.
    pub fn sum_slots<T: PairSum>(
        &self,
        scratch: &mut Vec<T>,
        out: &mut [T],
        term: impl Fn(usize, usize, usize) -> Option<T> + Sync,
    ) {
        self.sum_slots_then(scratch, out, term, |_, _| {});
    }

    fn sum_slots_then<T: PairSum>(
        &self,
        scratch: &mut Vec<T>,
        out: &mut [T],
        term: impl Fn(usize, usize, usize) -> Option<T> + Sync,
        finish: impl Fn(usize, &mut T) + Sync,
    ) {
        self.sum_blocks(scratch, out, |b, buf| self.sum_block(b, buf, &term), finish);
    }

    /// [`HalfList::sum_slots`] with the fluid and the wall neighbours given separate terms,
    /// so neither loop tests which kind its partner is: `fluid(i, j, k)` for `j` a fluid
    /// particle gives both terms `(t_ij, t_ji)`, `wall(i, j, k)` for a wall gives `t_ij`.
    /// Giving both terms lets a sum whose partner term is no function of `t_ij` alone (a
    /// symmetric and an antisymmetric part added into one scalar) be carried in one value.
    /// Needs [`HalfList::sort_rows`].
    pub fn sum_split<T: Summand>(
        &self,
        scratch: &mut Vec<T>,
        out: &mut [T],
        fluid: impl Fn(usize, usize, usize) -> (T, T) + Sync,
        wall: impl Fn(usize, usize, usize) -> T + Sync,
    ) {
        assert!(self.sorted, "sum_split needs rows sorted by sort_rows");
        let block = |b: &Block, buf: &mut [T]| {
            buf.fill(T::zero());
            for i in b.start..b.end {
                let mut own = T::zero();
                let (lo, hi) = (self.list.offsets[i], self.list.offsets[i + 1]);
                let row = &self.list.indices[lo..hi];
                let split = lo + row.partition_point(|&j| (j as usize) < self.n_fluid);
                for (k, &j) in (lo..split).zip(&row[..split - lo]) {
                    let (t_ij, t_ji) = fluid(i, j as usize, k);
                    own.add(t_ij);
                    buf[j as usize - b.start].add(t_ji);
                }
                for (k, &j) in (split..hi).zip(&row[split - lo..]) {
                    own.add(wall(i, j as usize, k));
                }
                buf[i - b.start].add(own);
            }
        };
        self.sum_blocks(scratch, out, block, |_, _| {});
    }

    /// Run `block` on every block's buffer (in parallel), then add the buffers into `out`
    /// in block order and `finish` each complete sum.
    fn sum_blocks<T: Summand>(
        &self,
        scratch: &mut Vec<T>,
        out: &mut [T],
        block: impl Fn(&Block, &mut [T]) + Sync,
        finish: impl Fn(usize, &mut T) + Sync,
    ) {
        assert_eq!(out.len(), self.n_fluid, "one sum per fluid particle");
        scratch.resize(self.buffer_len, T::zero());
        let mut buffers: Vec<&mut [T]> = Vec::with_capacity(self.blocks.len());
        let mut rest = scratch.as_mut_slice();
        for b in &self.blocks {
            let (head, tail) = rest.split_at_mut(b.reach - b.start);
            buffers.push(head);
            rest = tail;
        }
        // Each block clears and fills its own buffer, in parallel.
        buffers
            .par_iter_mut()
            .zip(&self.blocks)
            .for_each(|(buf, b)| block(b, buf));
        // Add the buffers into the output in block order, one output block per task.
        let buffers: Vec<&[T]> = buffers.into_iter().map(|b| &*b).collect();
        out.par_chunks_mut(self.block_size().max(1))
            .enumerate()
            .for_each(|(c, chunk)| {
                let lo = c * self.block_size();
                let hi = lo + chunk.len();
                chunk.fill(T::zero());
                for (buf, b) in buffers.iter().zip(&self.blocks).take(c + 1) {
                    if b.reach <= lo {
                        continue;
                    }
                    for i in lo..hi.min(b.reach) {
                        chunk[i - lo].add(buf[i - b.start]);
                    }
                }
                for (k, x) in chunk.iter_mut().enumerate() {
                    finish(lo + k, x);
                }
            });
    }

    /// The pair sums of one block's queries into its buffer (cleared first).
    fn sum_block<T: PairSum, F: Fn(usize, usize, usize) -> Option<T>>(
        &self,
        b: &Block,
        buf: &mut [T],
        term: &F,
    ) {
        buf.fill(T::zero());
        let n_fluid = self.n_fluid;
        for i in b.start..b.end {
            let mut own = T::zero();
            let (lo, hi) = (self.list.offsets[i], self.list.offsets[i + 1]);
            for (k, &j) in (lo..hi).zip(&self.list.indices[lo..hi]) {
                let j = j as usize;
                if let Some(t) = term(i, j, k) {
                    own.add(t);
                    if j < n_fluid {
                        buf[j - b.start].add(t.partner());
                    }
                }
            }
            buf[i - b.start].add(own);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Domain;

    fn jittered_lattice(nx: usize, ny: usize) -> Vec<Vector<2>> {
        let mut rng = crate::random::Rng::new(12345);
        let mut next = || rng.uniform() - 0.5;
        let mut pts = Vec::new();
        for y in 0..ny {
            for x in 0..nx {
                pts.push(Vector::<2>::new(
                    x as Real + 0.5 + 0.3 * next(),
                    y as Real + 0.5 + 0.3 * next(),
                ));
            }
        }
        pts
    }

    /// A 60 x 40 jittered lattice, periodic along x, whose top four rows are walls: the
    /// domain, the positions and the fluid count.
    fn walled_lattice() -> (Domain<2>, Vec<Vector<2>>, usize) {
        let domain = Domain::<2>::new(
            Vector::<2>::zeros(),
            Vector::<2>::new(60.0, 40.0),
            [true, false],
        );
        (domain, jittered_lattice(60, 40), 60 * 36)
    }

    /// Pair sums over the half list equal direct sums over the full list, for symmetric
    /// and antisymmetric terms, with walls (the last rows) receiving nothing.
    #[test]
    fn half_sums_match_full_sums() {
        let (domain, pts, n_fluid) = walled_lattice();
        let radius = 2.9;
        let cells = CellList::new(&pts, &domain, radius).unwrap();
        let full = NeighborList::from_cells(&cells, &pts, 0..n_fluid);
        let half = HalfList::from_cells(&cells, &pts, n_fluid);
        assert!(half.block_size() >= MIN_BLOCK);
        let sym = |i: usize, j: usize| {
            let r2 = domain.min_image(pts[i] - pts[j]).norm_squared();
            (r2 < 2.6 * 2.6).then(|| (1.0 / (1.0 + r2)) * (i as Real + j as Real))
        };
        let anti = |i: usize, j: usize| {
            let d = domain.min_image(pts[i] - pts[j]);
            (d.norm_squared() < 2.6 * 2.6).then(|| d * (i as Real + j as Real))
        };
        let mut s = vec![0.0; n_fluid];
        let mut v = vec![Vector::<2>::zeros(); n_fluid];
        half.sum(&mut Vec::new(), &mut s, sym);
        half.sum(&mut Vec::new(), &mut v, anti);
        for i in 0..n_fluid {
            let (mut es, mut ev) = (0.0, Vector::<2>::zeros());
            for &j in full.of(i) {
                if let Some(t) = sym(i, j as usize) {
                    es += t;
                }
                if let Some(t) = anti(i, j as usize) {
                    ev += t;
                }
            }
            assert!(
                (s[i] - es).abs() <= 1e-12 * es.abs().max(1.0),
                "scalar at {i}"
            );
            assert!(
                (v[i] - ev).norm() <= 1e-12 * ev.norm().max(1.0),
                "vector at {i}"
            );
        }
    }

    /// The split sum over sorted rows, with a different term for wall partners, equals the
    /// plain sum whose term tells the partners apart.
    #[test]
    fn split_sums_match_plain_sums() {
        let (domain, pts, n_fluid) = walled_lattice();
        let cells = CellList::new(&pts, &domain, 2.9).unwrap();
        let mut half = HalfList::from_cells(&cells, &pts, n_fluid);
        let term = |i: usize, j: usize, wall: bool| {
            let d = domain.min_image(pts[i] - pts[j]);
            d * if wall { 3.0 } else { 1.0 + i as Real }
        };
        let mut plain = vec![Vector::<2>::zeros(); n_fluid];
        half.sum(&mut Vec::new(), &mut plain, |i, j| {
            Some(term(i, j, j >= n_fluid))
        });
        half.sort_rows();
        assert!((0..n_fluid).all(|i| half.list.of(i).is_sorted()));
        let mut split = vec![Vector::<2>::zeros(); n_fluid];
        half.sum_split(
            &mut Vec::new(),
            &mut split,
            |i, j, _| {
                let t = term(i, j, false);
                (t, t.partner())
            },
            |i, j, _| term(i, j, true),
        );
        for i in 0..n_fluid {
            assert!(
                (plain[i] - split[i]).norm() <= 1e-12 * plain[i].norm().max(1.0),
                "at {i}"
            );
        }
        assert!(split.iter().any(|v| v.norm() > 0.0));
    }

    #[test]
    fn sums_do_not_depend_on_thread_count() {
        let domain = Domain::<2>::new(
            Vector::<2>::zeros(),
            Vector::<2>::new(80.0, 50.0),
            [true, true],
        );
        let pts = jittered_lattice(80, 50);
        let n = pts.len();
        let cells = CellList::new(&pts, &domain, 2.9).unwrap();
        let half = HalfList::from_cells(&cells, &pts, n);
        let term = |i: usize, j: usize| Some(domain.min_image(pts[i] - pts[j]) * (1.0 + i as Real));
        let run = || {
            let mut v = vec![Vector::<2>::zeros(); n];
            half.sum(&mut Vec::new(), &mut v, term);
            v
        };
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        assert_eq!(one.install(run), run());
    }
}
