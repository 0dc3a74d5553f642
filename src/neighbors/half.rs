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

/// A quantity summed over pairs: a scalar or a vector.
pub trait PairSum: Copy + Send + Sync {
    fn zero() -> Self;
    fn add(&mut self, other: Self);
    fn sub(&mut self, other: Self);
}

impl PairSum for Real {
    #[inline(always)]
    fn zero() -> Self {
        0.0
    }
    #[inline(always)]
    fn add(&mut self, other: Self) {
        *self += other;
    }
    #[inline(always)]
    fn sub(&mut self, other: Self) {
        *self -= other;
    }
}

impl<const D: usize> PairSum for Vector<D> {
    #[inline(always)]
    fn zero() -> Self {
        Vector::<D>::zeros()
    }
    #[inline(always)]
    fn add(&mut self, other: Self) {
        *self += other;
    }
    #[inline(always)]
    fn sub(&mut self, other: Self) {
        *self -= other;
    }
}

/// How a pair's term reaches its second particle.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Symmetry {
    /// `t_ji = t_ij` (number density, continuity rate).
    Symmetric,
    /// `t_ji = -t_ij` (forces, concentration gradients).
    Antisymmetric,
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
        }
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
    /// `symmetry` gives `t_ji` from it. `scratch` is reused between calls.
    pub fn sum<T: PairSum>(
        &self,
        scratch: &mut Vec<T>,
        out: &mut [T],
        symmetry: Symmetry,
        term: impl Fn(usize, usize) -> Option<T> + Sync,
    ) {
        self.sum_then(scratch, out, symmetry, term, |_, _| {});
    }

    /// [`HalfList::sum`], then `finish(i, &mut out[i])` on each complete sum (in the same
    /// parallel pass).
    pub fn sum_then<T: PairSum>(
        &self,
        scratch: &mut Vec<T>,
        out: &mut [T],
        symmetry: Symmetry,
        term: impl Fn(usize, usize) -> Option<T> + Sync,
        finish: impl Fn(usize, &mut T) + Sync,
    ) {
        let mut none = vec![(); self.list.indices.len()];
        self.sweep(
            scratch,
            out,
            symmetry,
            &mut none,
            |i, j, _, _| term(i, j),
            finish,
        );
    }

    /// [`HalfList::sum_then`] that also has `term` write one record per list entry
    /// (`records[e]` for the pair at `list.indices[e]`; `term` must write every record, as
    /// they keep old values otherwise), for a later sweep over the same pairs to reuse
    /// ([`HalfList::sum_replayed`]).
    pub fn sum_recorded<T: PairSum, E: Send + Default + Clone>(
        &self,
        scratch: &mut Vec<T>,
        out: &mut [T],
        symmetry: Symmetry,
        records: &mut Vec<E>,
        term: impl Fn(usize, usize, &mut E) -> Option<T> + Sync,
        finish: impl Fn(usize, &mut T) + Sync,
    ) {
        records.resize(self.list.indices.len(), E::default());
        let term = |i, j, _, record: &mut E| term(i, j, record);
        self.sweep(scratch, out, symmetry, records, term, finish);
    }

    /// [`HalfList::sum_then`] with `term` reading each pair's record from
    /// [`HalfList::sum_recorded`].
    pub fn sum_replayed<T: PairSum, E: Sync>(
        &self,
        scratch: &mut Vec<T>,
        out: &mut [T],
        symmetry: Symmetry,
        records: &[E],
        term: impl Fn(usize, usize, &E) -> Option<T> + Sync,
        finish: impl Fn(usize, &mut T) + Sync,
    ) {
        assert_eq!(
            records.len(),
            self.list.indices.len(),
            "one record per pair"
        );
        let mut none = vec![(); records.len()];
        let term = |i, j, e: usize, _: &mut ()| term(i, j, &records[e]);
        self.sweep(scratch, out, symmetry, &mut none, term, finish);
    }

    /// The sweep behind the sums: blocks of queries in parallel, each adding into its own
    /// buffer, `term(i, j, e, &mut entries[e])` seeing the pair's list entry `e`; then the
    /// buffers added in block order.
    fn sweep<T: PairSum, E: Send>(
        &self,
        scratch: &mut Vec<T>,
        out: &mut [T],
        symmetry: Symmetry,
        entries: &mut [E],
        term: impl Fn(usize, usize, usize, &mut E) -> Option<T> + Sync,
        finish: impl Fn(usize, &mut T) + Sync,
    ) {
        assert_eq!(out.len(), self.n_fluid, "one sum per fluid particle");
        // Each block clears its own buffer, in parallel.
        scratch.resize(self.buffer_len, T::zero());
        let mut buffers: Vec<(&mut [T], &mut [E])> = Vec::with_capacity(self.blocks.len());
        let (mut rest, mut rest_entries) = (scratch.as_mut_slice(), entries);
        for b in &self.blocks {
            let (head, tail) = rest.split_at_mut(b.reach - b.start);
            let count = self.list.offsets[b.end] - self.list.offsets[b.start];
            let (e_head, e_tail) = rest_entries.split_at_mut(count);
            buffers.push((head, e_head));
            rest = tail;
            rest_entries = e_tail;
        }
        let n_fluid = self.n_fluid;
        buffers
            .par_iter_mut()
            .zip(&self.blocks)
            .for_each(|((buf, entries), b)| {
                buf.fill(T::zero());
                let first = self.list.offsets[b.start];
                for i in b.start..b.end {
                    let mut own = T::zero();
                    let (lo, hi) = (self.list.offsets[i], self.list.offsets[i + 1]);
                    let pairs = self.list.indices[lo..hi].iter();
                    let records = &mut entries[lo - first..hi - first];
                    for (e, (&j, entry)) in (lo..hi).zip(pairs.zip(records)) {
                        let j = j as usize;
                        if let Some(t) = term(i, j, e, entry) {
                            own.add(t);
                            if j < n_fluid {
                                let to_j = &mut buf[j - b.start];
                                match symmetry {
                                    Symmetry::Symmetric => to_j.add(t),
                                    Symmetry::Antisymmetric => to_j.sub(t),
                                }
                            }
                        }
                    }
                    buf[i - b.start].add(own);
                }
            });
        // Add the buffers into the output in block order, one output block per task.
        let buffers: Vec<&[T]> = buffers.into_iter().map(|(b, _)| &*b).collect();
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
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Domain;

    fn jittered_lattice(nx: usize, ny: usize) -> Vec<Vector<2>> {
        let mut s = 12345u64;
        let mut next = || crate::math::test_uniform(&mut s) - 0.5;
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

    /// Pair sums over the half list equal direct sums over the full list, for symmetric
    /// and antisymmetric terms, with walls (the last rows) receiving nothing.
    #[test]
    fn half_sums_match_full_sums() {
        let domain = Domain::<2>::new(
            Vector::<2>::zeros(),
            Vector::<2>::new(60.0, 40.0),
            [true, false],
        );
        let pts = jittered_lattice(60, 40);
        let n_fluid = 60 * 36;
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
        half.sum(&mut Vec::new(), &mut s, Symmetry::Symmetric, sym);
        half.sum(&mut Vec::new(), &mut v, Symmetry::Antisymmetric, anti);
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
            half.sum(&mut Vec::new(), &mut v, Symmetry::Antisymmetric, term);
            v
        };
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        assert_eq!(one.install(run), run());
    }
}
