//! Krylov solvers for `A x = b` with a matrix-free operator: restarted GMRES, optionally
//! augmented with the corrections of earlier cycles (loose GMRES), and BiCGSTAB.
//!
//! Every reduction sums fixed chunks in a fixed order, so iterates and iteration counts do
//! not depend on the thread count.

use crate::math::Real;
use rayon::prelude::*;
use std::ops::ControlFlow;

/// A linear operator on flat vectors of length [`LinearOperator::dimension`].
pub trait LinearOperator {
    /// Length of the vectors it maps.
    fn dimension(&self) -> usize;
    /// `y = A x`.
    fn apply(&mut self, x: &[Real], y: &mut [Real]);
}

/// Which Krylov method.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// GMRES restarted every `restart` iterations. `augment` > 0 searches, beside each
    /// cycle's Krylov space, the corrections of the last `augment` cycles (loose GMRES,
    /// Baker, Jessup & Manteuffel 2005): it recovers much of what a restart forgets without
    /// extra operator applications. Keeps `restart + 1` single-precision vectors (the basis)
    /// and `4 + 2 augment` double-precision ones.
    Gmres { restart: usize, augment: usize },
    /// BiCGSTAB (two operator applications per iteration, eight vectors).
    Bicgstab,
}

impl Method {
    /// Bytes of the vectors of `unknowns` values the method keeps at once.
    pub fn working_bytes(&self, unknowns: usize) -> usize {
        let (single, double) = match *self {
            // The basis in single precision; the residual, the new direction and its double
            // precision copy, each carried direction with its image, and the correction and
            // previous residual that form the next one.
            Method::Gmres { restart, augment } => (
                restart + 1,
                3 + 2 * augment + if augment > 0 { 2 } else { 1 },
            ),
            Method::Bicgstab => (0, 8),
        };
        unknowns * (single * std::mem::size_of::<f32>() + double * std::mem::size_of::<Real>())
    }
}

/// Stopping rule: relative residual `|b - A x| / |b|` below `tolerance`, or `max_iterations`
/// operator applications in all. `done` counts the applications a resumed solve had made
/// before its initial guess was saved (0 for a fresh solve): counts start there.
#[derive(Clone, Copy, Debug)]
pub struct Stop {
    pub tolerance: Real,
    pub max_iterations: usize,
    pub done: usize,
}

impl Stop {
    /// A fresh solve.
    pub fn new(tolerance: Real, max_iterations: usize) -> Self {
        Self {
            tolerance,
            max_iterations,
            done: 0,
        }
    }
}

/// What the monitor sees after each iteration.
#[derive(Clone, Copy, Debug)]
pub struct Iteration<'a> {
    /// Operator applications so far.
    pub iterations: usize,
    /// Relative residual (the method's estimate within a GMRES cycle).
    pub residual: Real,
    /// The observable `l . x` of the iterate, where one was asked for.
    pub observed: Option<Real>,
    /// The iterate, where a fresh solve from it with [`Stop::done`] = `iterations` can
    /// take over: at each GMRES restart, and every BiCGSTAB iteration.
    pub restart_point: Option<RestartPoint<'a>>,
}

/// An iterate a solve can be resumed from.
#[derive(Clone, Copy, Debug)]
pub struct RestartPoint<'a> {
    pub x: &'a [Real],
    /// The search directions the next cycle carries over (loose GMRES; empty otherwise):
    /// a solve resumed from `x` with them repeats the uninterrupted one.
    pub directions: &'a [Direction],
    /// Whether resuming repeats the uninterrupted solve bit for bit (GMRES, which restarts
    /// there anyway) or only restarts the method's recurrence (BiCGSTAB: the same answer
    /// within the tolerance, by other iterates).
    pub exact: bool,
}

/// How a solve ended.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Outcome {
    /// Operator applications.
    pub iterations: usize,
    /// Final relative residual `|b - A x| / |b|`, recomputed from `x`.
    pub residual: Real,
    pub converged: bool,
    /// The monitor asked to stop (never together with `converged`).
    pub interrupted: bool,
}

/// A search direction loose GMRES carries across restarts: a unit vector, its image under
/// the operator, and its observable where one is tracked.
#[derive(Clone, Debug, PartialEq)]
pub struct Direction {
    pub vector: Vec<Real>,
    pub image: Vec<Real>,
    pub observed: Option<Real>,
}

const CHUNK: usize = 4096;

/// `x . y` of two short slices with eight interleaved partial sums, so the additions do not
/// wait on each other and vectorise; the order is fixed by the length alone. `y` may be
/// single precision (a GMRES basis vector), read as double.
#[inline]
fn dot_serial<T: Copy + Into<Real>>(x: &[Real], y: &[T]) -> Real {
    const LANES: usize = 8;
    let mut acc = [0.0; LANES];
    let (xc, yc) = (x.chunks_exact(LANES), y.chunks_exact(LANES));
    let tail: Real = xc
        .remainder()
        .iter()
        .zip(yc.remainder())
        .map(|(&p, &q)| p * q.into())
        .sum();
    for (a, b) in xc.zip(yc) {
        for l in 0..LANES {
            acc[l] += a[l] * b[l].into();
        }
    }
    acc.iter().sum::<Real>() + tail
}

/// `x . y`, summed in fixed chunks.
pub fn dot<T: Copy + Into<Real> + Sync>(x: &[Real], y: &[T]) -> Real {
    let parts: Vec<Real> = x
        .par_chunks(CHUNK)
        .zip(y.par_chunks(CHUNK))
        .map(|(a, b)| dot_serial(a, b))
        .collect();
    parts.iter().sum()
}

/// `sum_i x_i`, summed in fixed chunks.
pub fn sum(x: &[Real]) -> Real {
    let parts: Vec<Real> = x
        .par_chunks(CHUNK)
        .map(|a| a.iter().sum::<Real>())
        .collect();
    parts.iter().sum()
}

pub fn norm(x: &[Real]) -> Real {
    dot(x, x).sqrt()
}

/// `y += a x`.
fn axpy<T: Copy + Into<Real> + Sync>(a: Real, x: &[T], y: &mut [Real]) {
    y.par_iter_mut()
        .zip(x)
        .for_each(|(y, &x)| *y += a * x.into());
}

/// `x / scale` rounded to single precision: a GMRES basis vector.
fn single(x: &[Real], scale: Real) -> Vec<f32> {
    let inv = 1.0 / scale;
    x.par_iter().map(|v| (v * inv) as f32).collect()
}

/// `r = b - A x`; returns `|r|`.
fn residual(op: &mut impl LinearOperator, b: &[Real], x: &[Real], r: &mut [Real]) -> Real {
    op.apply(x, r);
    r.par_iter_mut().zip(b).for_each(|(r, b)| *r = b - *r);
    norm(r)
}

/// Solve `A x = b` from the initial guess in `x` (and, resuming loose GMRES, the search
/// directions of its restart point). `monitor` sees each iteration and may break to stop
/// the solve early; `x` is then the current iterate (`Outcome::interrupted`).
#[allow(clippy::too_many_arguments)]
pub fn solve(
    op: &mut impl LinearOperator,
    b: &[Real],
    x: &mut [Real],
    method: Method,
    stop: Stop,
    observable: Option<&[Real]>,
    directions: Vec<Direction>,
    mut monitor: impl FnMut(&Iteration) -> ControlFlow<()>,
) -> Outcome {
    assert_eq!(b.len(), op.dimension());
    assert_eq!(x.len(), op.dimension());
    let b_norm = norm(b);
    if b_norm == 0.0 {
        x.fill(0.0);
        return Outcome {
            iterations: stop.done,
            residual: 0.0,
            converged: true,
            interrupted: false,
        };
    }
    match method {
        Method::Gmres { restart, augment } => gmres(
            op,
            b,
            x,
            restart.max(1),
            augment,
            directions,
            stop,
            b_norm,
            observable,
            &mut monitor,
        ),
        Method::Bicgstab => bicgstab(op, b, x, stop, b_norm, observable, &mut monitor),
    }
}

fn gmres(
    op: &mut impl LinearOperator,
    b: &[Real],
    x: &mut [Real],
    m: usize,
    augment: usize,
    mut augmentation: Vec<Direction>,
    stop: Stop,
    b_norm: Real,
    observable: Option<&[Real]>,
    monitor: &mut impl FnMut(&Iteration) -> ControlFlow<()>,
) -> Outcome {
    let n = op.dimension();
    let mut r = vec![0.0; n];
    let mut beta = residual(op, b, x, &mut r);
    let mut iterations = stop.done;
    // The corrections of the last `augment` cycles, newest first.
    augmentation.truncate(augment);
    let total = m + augment;
    // The Krylov basis in single precision: it halves the method's largest memory and the
    // bandwidth of the orthogonalisation. Each direction is applied and projected exactly as
    // rounded, and the iterate and residual are formed in double precision at every restart,
    // so the rounding limits only how far one cycle reduces the residual (about 1e-7).
    let mut basis: Vec<Vec<f32>> = Vec::with_capacity(total + 1);
    let mut direction = vec![0.0; n];
    // Hessenberg columns, Givens rotations (c, s) and the rotated right-hand side.
    let mut h = vec![vec![0.0; total + 1]; total];
    let mut rot = vec![(0.0, 0.0); total];
    let mut g = vec![0.0; total + 1];
    let mut observed_x = observable.map(|l| dot(l, x));
    loop {
        if beta / b_norm < stop.tolerance || iterations >= stop.max_iterations {
            return Outcome {
                iterations,
                residual: beta / b_norm,
                converged: beta / b_norm < stop.tolerance,
                interrupted: false,
            };
        }
        basis.clear();
        basis.push(single(&r, beta));
        // The observable of the cycle's start and of each direction, so the iterate's
        // observable is known at every step without forming the iterate.
        let observed_start = observed_x;
        let mut observed_directions: Vec<Real> = Vec::with_capacity(total);
        g.fill(0.0);
        g[0] = beta;
        let mut k = 0;
        let mut interrupted = false;
        let directions = m + augmentation.len();
        while k < directions {
            let augmented = k >= m;
            let mut w;
            if !augmented {
                if iterations >= stop.max_iterations {
                    break;
                }
                w = vec![0.0; n];
                direction
                    .par_iter_mut()
                    .zip(&basis[k])
                    .for_each(|(d, &v)| *d = v.into());
                op.apply(&direction, &mut w);
                if let Some(l) = observable {
                    observed_directions.push(dot(l, &direction));
                }
                iterations += 1;
            } else {
                let d = &augmentation[k - m];
                w = d.image.clone();
                observed_directions.push(d.observed.unwrap_or(0.0));
            }
            // Modified Gram-Schmidt.
            for i in 0..=k {
                h[k][i] = dot(&w, &basis[i]);
                axpy(-h[k][i], &basis[i], &mut w);
            }
            let w_norm = norm(&w);
            h[k][k + 1] = w_norm;
            for i in 0..k {
                let (c, s) = rot[i];
                let (a, bb) = (h[k][i], h[k][i + 1]);
                h[k][i] = c * a + s * bb;
                h[k][i + 1] = -s * a + c * bb;
            }
            let (a, bb) = (h[k][k], h[k][k + 1]);
            let rho = a.hypot(bb);
            let (c, s) = if rho == 0.0 {
                (1.0, 0.0)
            } else {
                (a / rho, bb / rho)
            };
            rot[k] = (c, s);
            h[k][k] = rho;
            h[k][k + 1] = 0.0;
            g[k + 1] = -s * g[k];
            g[k] *= c;
            k += 1;
            let estimate = g[k].abs() / b_norm;
            if estimate < stop.tolerance || w_norm == 0.0 || k == directions {
                break;
            }
            basis.push(single(&w, w_norm));
            if !augmented {
                let observed = observed_start.map(|start| {
                    let y = back_substitute(&h, &g, k);
                    start
                        + y.iter()
                            .zip(&observed_directions)
                            .map(|(a, b)| a * b)
                            .sum::<Real>()
                });
                let step = Iteration {
                    iterations,
                    residual: estimate,
                    observed,
                    restart_point: None,
                };
                if monitor(&step).is_break() {
                    interrupted = true;
                    break;
                }
            }
        }
        // The correction's coefficients, then x += U y over the cycle's directions.
        let y = back_substitute(&h, &g, k);
        let mut correction = vec![0.0; n];
        for (i, yi) in y.iter().enumerate() {
            if i < m.min(k) {
                axpy(*yi, &basis[i], &mut correction);
            } else {
                axpy(*yi, &augmentation[i - m].vector, &mut correction);
            }
        }
        axpy(1.0, &correction, x);
        let r_before = if augment > 0 { Some(r.clone()) } else { None };
        beta = residual(op, b, x, &mut r);
        let observed_before = observed_x;
        observed_x = observable.map(|l| dot(l, x));
        if let Some(r_before) = r_before {
            // A c = r_before - r (the operator is linear): the new direction's image.
            let c_norm = norm(&correction);
            if c_norm > 0.0 {
                let inv = 1.0 / c_norm;
                correction.par_iter_mut().for_each(|v| *v *= inv);
                let image: Vec<Real> = r_before
                    .iter()
                    .zip(&r)
                    .map(|(a, b)| (a - b) * inv)
                    .collect();
                let observed = observed_x
                    .zip(observed_before)
                    .map(|(now, before)| (now - before) * inv);
                augmentation.truncate(augment - 1);
                augmentation.insert(
                    0,
                    Direction {
                        vector: correction,
                        image,
                        observed,
                    },
                );
            }
        }
        if interrupted {
            return Outcome {
                iterations,
                residual: beta / b_norm,
                converged: false,
                interrupted,
            };
        }
        let step = Iteration {
            iterations,
            residual: beta / b_norm,
            observed: observed_x,
            restart_point: Some(RestartPoint {
                x,
                directions: &augmentation,
                exact: true,
            }),
        };
        if monitor(&step).is_break() && beta / b_norm >= stop.tolerance {
            return Outcome {
                iterations,
                residual: beta / b_norm,
                converged: false,
                interrupted: true,
            };
        }
    }
}

/// Coefficients `y` of the first `k` directions minimising the GMRES residual: the upper
/// triangular solve `H y = g` on the rotated Hessenberg columns `h`.
fn back_substitute(h: &[Vec<Real>], g: &[Real], k: usize) -> Vec<Real> {
    let mut y = vec![0.0; k];
    for i in (0..k).rev() {
        let mut s = g[i];
        for j in i + 1..k {
            s -= h[j][i] * y[j];
        }
        y[i] = s / h[i][i];
    }
    y
}

fn bicgstab(
    op: &mut impl LinearOperator,
    b: &[Real],
    x: &mut [Real],
    stop: Stop,
    b_norm: Real,
    observable: Option<&[Real]>,
    monitor: &mut impl FnMut(&Iteration) -> ControlFlow<()>,
) -> Outcome {
    let n = op.dimension();
    let mut r = vec![0.0; n];
    let mut res = residual(op, b, x, &mut r);
    let r0 = r.clone();
    let (mut p, mut v, mut s, mut t) = (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let (mut rho, mut alpha, mut omega) = (1.0, 1.0, 1.0);
    let mut iterations = stop.done;
    let mut interrupted = false;
    while res / b_norm >= stop.tolerance && iterations < stop.max_iterations {
        let rho_new = dot(&r0, &r);
        if rho_new == 0.0 || omega == 0.0 {
            break;
        }
        let beta = (rho_new / rho) * (alpha / omega);
        rho = rho_new;
        p.par_iter_mut()
            .zip(&r)
            .zip(&v)
            .for_each(|((p, r), v)| *p = r + beta * (*p - omega * v));
        op.apply(&p, &mut v);
        alpha = rho / dot(&r0, &v);
        s.par_iter_mut()
            .zip(&r)
            .zip(&v)
            .for_each(|((s, r), v)| *s = r - alpha * v);
        op.apply(&s, &mut t);
        iterations += 2;
        let tt = dot(&t, &t);
        omega = if tt > 0.0 { dot(&t, &s) / tt } else { 0.0 };
        x.par_iter_mut()
            .zip(&p)
            .zip(&s)
            .for_each(|((x, p), s)| *x += alpha * p + omega * s);
        r.par_iter_mut()
            .zip(&s)
            .zip(&t)
            .for_each(|((r, s), t)| *r = s - omega * t);
        res = norm(&r);
        let step = Iteration {
            iterations,
            residual: res / b_norm,
            observed: observable.map(|l| dot(l, x)),
            restart_point: Some(RestartPoint {
                x,
                directions: &[],
                exact: false,
            }),
        };
        if monitor(&step).is_break() {
            interrupted = res / b_norm >= stop.tolerance;
            break;
        }
    }
    // The recursive residual drifts from the true one in long runs: report the true one.
    let res = residual(op, b, x, &mut r) / b_norm;
    Outcome {
        iterations,
        residual: res,
        converged: !interrupted && res < stop.tolerance,
        interrupted,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gmres(restart: usize, augment: usize) -> Method {
        Method::Gmres { restart, augment }
    }

    /// `1 + f(step i)` for i in 0..n: a smooth right-hand side.
    fn wave(n: usize, step: Real, f: fn(Real) -> Real) -> Vec<Real> {
        (0..n).map(|i| 1.0 + f(i as Real * step)).collect()
    }

    /// The last restart point a cut solve showed: its iteration, iterate and search directions.
    type Kept = (usize, Vec<Real>, Vec<Direction>);

    /// [`solve`] to the end, with no monitor, from the restart point `from` (counting on from
    /// its iteration): the outcome and the final iterate.
    fn solve_from(
        op: &mut impl LinearOperator,
        b: &[Real],
        method: Method,
        stop: Stop,
        observable: Option<&[Real]>,
        from: Kept,
    ) -> (Outcome, Vec<Real>) {
        let (done, mut x, directions) = from;
        let stop = Stop { done, ..stop };
        let out = solve(op, b, &mut x, method, stop, observable, directions, |_| {
            ControlFlow::Continue(())
        });
        (out, x)
    }

    /// [`solve_from`] the start: iteration 0, the zero iterate, no search directions.
    fn solve_from_zero(
        op: &mut impl LinearOperator,
        b: &[Real],
        method: Method,
        stop: Stop,
        observable: Option<&[Real]>,
    ) -> (Outcome, Vec<Real>) {
        let start = (0, vec![0.0; b.len()], Vec::new());
        solve_from(op, b, method, stop, observable, start)
    }

    /// A solve of `b` from zero stopped once it has made `cut_at` iterations: its outcome, the
    /// iterate it stopped on, and the last restart point it showed. `check` sees the restart
    /// point of every iteration (`None` where there is none) with the iteration count.
    fn solve_cut_at(
        op: &mut impl LinearOperator,
        b: &[Real],
        method: Method,
        stop: Stop,
        observable: Option<&[Real]>,
        cut_at: usize,
        mut check: impl FnMut(Option<&RestartPoint<'_>>, usize),
    ) -> (Outcome, Vec<Real>, Option<Kept>) {
        let mut x = vec![0.0; b.len()];
        let mut kept = None;
        let cut = solve(op, b, &mut x, method, stop, observable, Vec::new(), |it| {
            check(it.restart_point.as_ref(), it.iterations);
            if let Some(point) = it.restart_point {
                kept = Some((it.iterations, point.x.to_vec(), point.directions.to_vec()));
            }
            if it.iterations >= cut_at {
                ControlFlow::Break(())
            } else {
                ControlFlow::Continue(())
            }
        });
        (cut, x, kept)
    }

    /// Largest `|a_i - b_i|`.
    fn max_difference(a: &[Real], b: &[Real]) -> Real {
        a.iter()
            .zip(b)
            .map(|(p, q)| (p - q).abs())
            .fold(0.0, Real::max)
    }

    /// A tridiagonal operator: `diag(i/n)` on the diagonal, `-lower` and `-upper` beside it.
    struct Tridiagonal {
        n: usize,
        diag: fn(Real) -> Real,
        lower: Real,
        upper: Real,
    }

    impl Tridiagonal {
        /// Nonsymmetric (convection-diffusion-like), which CG cannot solve; both methods must.
        fn nonsymmetric(n: usize) -> Self {
            Self {
                n,
                diag: |s| 2.0 + 0.5 * s,
                lower: 1.2,
                upper: 0.8,
            }
        }

        /// The 1D Laplacian, shifted: symmetric, with condition number ~ (n / pi)^2, on which
        /// short restarts lose most of what each cycle learnt.
        fn laplacian(n: usize) -> Self {
            Self {
                n,
                diag: |_| 2.001,
                lower: 1.0,
                upper: 1.0,
            }
        }
    }

    impl LinearOperator for Tridiagonal {
        fn dimension(&self) -> usize {
            self.n
        }
        fn apply(&mut self, x: &[Real], y: &mut [Real]) {
            let n = self.n;
            for i in 0..n {
                let left = if i > 0 { x[i - 1] } else { 0.0 };
                let right = if i + 1 < n { x[i + 1] } else { 0.0 };
                y[i] = (self.diag)(i as Real / n as Real) * x[i]
                    - self.lower * left
                    - self.upper * right;
            }
        }
    }

    #[test]
    fn both_methods_reach_the_tolerance_on_a_nonsymmetric_system() {
        let n = 300;
        let exact: Vec<Real> = (0..n).map(|i| (i as Real * 0.1).sin()).collect();
        let mut op = Tridiagonal::nonsymmetric(n);
        let mut b = vec![0.0; n];
        op.apply(&exact, &mut b);
        for method in [gmres(30, 0), gmres(10, 3), Method::Bicgstab] {
            let stop = Stop::new(1e-10, 5000);
            let (out, x) = solve_from_zero(&mut op, &b, method, stop, None);
            assert!(out.converged, "{method:?}: {out:?}");
            let err = max_difference(&x, &exact);
            assert!(err < 1e-8, "{method:?}: max error {err}");
        }
    }

    /// The observable GMRES reports inside a cycle is `l . x` of the iterate it would form
    /// if it stopped there.
    #[test]
    fn gmres_tracks_the_observable_of_each_iterate() {
        let n = 200;
        let mut op = Tridiagonal::nonsymmetric(n);
        let b = wave(n, 0.3, Real::cos);
        let l: Vec<Real> = (0..n).map(|i| (i % 7) as Real).collect();
        for augment in [0, 2] {
            let method = gmres(12, augment);
            let run = |op: &mut Tridiagonal, max_iterations: usize| {
                let stop = Stop::new(1e-12, max_iterations);
                let mut seen = Vec::new();
                let mut x = vec![0.0; n];
                solve(op, &b, &mut x, method, stop, Some(&l), Vec::new(), |it| {
                    seen.push((it.iterations, it.observed.unwrap()));
                    ControlFlow::Continue(())
                });
                (x, seen)
            };
            let (_, seen) = run(&mut op, 80);
            // Inside the first cycle, inside a later (augmented) one, and at a restart.
            for stop_at in [7, 29, 36, 45] {
                let (x, _) = run(&mut op, stop_at);
                let tracked = seen.iter().rev().find(|(it, _)| *it == stop_at).unwrap().1;
                let formed = dot(&l, &x);
                assert!(
                    (tracked - formed).abs() <= 1e-10 * formed.abs(),
                    "augment {augment}, iteration {stop_at}: tracked {tracked}, formed {formed}"
                );
            }
        }
    }

    /// A GMRES solve stopped mid-cycle and resumed from its last restart point (with the
    /// search directions loose GMRES carries) ends on the uninterrupted solve's iterate, bit
    /// for bit, and counts the same iterations.
    #[test]
    fn gmres_resumed_from_a_restart_point_repeats_the_uninterrupted_solve() {
        let n = 250;
        let mut op = Tridiagonal::nonsymmetric(n);
        let b = wave(n, 0.2, Real::sin);
        let l: Vec<Real> = (0..n).map(|i| (i % 5) as Real).collect();
        for augment in [0, 3] {
            let method = gmres(10, augment);
            let stop = Stop::new(1e-11, 10_000);
            let (full, whole) = solve_from_zero(&mut op, &b, method, stop, Some(&l));
            assert!(full.converged && full.iterations > 45, "{full:?}");
            // Interrupt at iteration 45, keeping the last restart point (iteration 40).
            let check = |point: Option<&RestartPoint<'_>>, iterations: usize| {
                if let Some(point) = point {
                    assert!(point.exact);
                    assert_eq!(point.directions.len(), augment.min(iterations / 10));
                }
            };
            let (cut, _, kept) = solve_cut_at(&mut op, &b, method, stop, Some(&l), 45, check);
            assert!(
                cut.interrupted && !cut.converged && cut.iterations == 45,
                "{cut:?}"
            );
            let kept = kept.expect("a restart point before the interrupt");
            assert_eq!(kept.0, 40);
            let (rest, resumed) = solve_from(&mut op, &b, method, stop, Some(&l), kept);
            assert_eq!(rest.iterations, full.iterations, "augment {augment}");
            assert!(
                resumed
                    .iter()
                    .zip(&whole)
                    .all(|(a, b)| a.to_bits() == b.to_bits()),
                "augment {augment}"
            );
        }
    }

    /// Where restarts lose ground, the augmented cycles need far fewer operator applications
    /// than plain GMRES of the same restart length.
    #[test]
    fn augmented_gmres_needs_fewer_applications_than_plain_restarts() {
        let n = 200;
        let mut op = Tridiagonal::laplacian(n);
        let b = wave(n, 0.05, Real::sin);
        let mut count = |augment| {
            let method = gmres(8, augment);
            let stop = Stop::new(1e-8, 100_000);
            let (out, _) = solve_from_zero(&mut op, &b, method, stop, None);
            assert!(out.converged, "augment {augment}: {out:?}");
            out.iterations
        };
        let (plain, loose) = (count(0), count(3));
        assert!(loose * 2 < plain, "plain {plain}, augmented {loose}");
    }

    /// BiCGSTAB stopped and resumed from the iterate it stopped on reaches the tolerance and
    /// the uninterrupted solution within it.
    #[test]
    fn bicgstab_resumed_from_its_iterate_reaches_the_same_solution() {
        let n = 250;
        let mut op = Tridiagonal::nonsymmetric(n);
        let b = wave(n, 0.2, Real::sin);
        let stop = Stop::new(1e-10, 10_000);
        let (full, whole) = solve_from_zero(&mut op, &b, Method::Bicgstab, stop, None);
        let check = |point: Option<&RestartPoint<'_>>, _| {
            let point = point.expect("every BiCGSTAB iterate is resumable");
            assert!(!point.exact);
        };
        let (cut, x, kept) = solve_cut_at(&mut op, &b, Method::Bicgstab, stop, None, 6, check);
        assert!(cut.interrupted && cut.iterations == 6, "{cut:?}");
        let kept = kept.unwrap();
        assert_eq!(kept.1, x, "the saved point is the iterate returned");
        let done = kept.0;
        let (rest, resumed) = solve_from(&mut op, &b, Method::Bicgstab, stop, None, kept);
        assert!(
            full.converged && rest.converged && rest.iterations > done,
            "{rest:?}"
        );
        let err = max_difference(&resumed, &whole);
        assert!(err < 1e-8, "max difference {err}");
    }

    #[test]
    fn dot_does_not_depend_on_thread_count() {
        let x: Vec<Real> = (0..100_000).map(|i| (i as Real).sin()).collect();
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        assert_eq!(one.install(|| dot(&x, &x)).to_bits(), dot(&x, &x).to_bits());
    }
}
