//! Smoothing kernels `W(r, h) = sigma_d / h^d * f(r/h)`, normalised per dimension
//! (constants: docs/validation.md, *Kernel normalisation and lattice sums*).
//!
//! A [`Kernel`] is built once for a given `h` and dimension, with the normalisation folded
//! in, so the hot loops only evaluate a polynomial.

use crate::math::Real;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Which smoothing kernel.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum KernelKind {
    /// Wendland C2 (Wendland 1995), support 2h: the 3D default.
    WendlandC2,
    /// Quintic spline (Morris 1996), support 3h: the source papers' kernel.
    Quintic,
    /// Cubic spline (Monaghan & Lattanzio 1985), support 2h.
    Cubic,
}

impl KernelKind {
    /// Support radius in units of h.
    pub fn support_factor(self) -> Real {
        match self {
            KernelKind::WendlandC2 | KernelKind::Cubic => 2.0,
            KernelKind::Quintic => 3.0,
        }
    }

    /// The name used in files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            KernelKind::WendlandC2 => "wendland-c2",
            KernelKind::Quintic => "quintic",
            KernelKind::Cubic => "cubic",
        }
    }

    pub fn parse(text: &str) -> Option<Self> {
        [
            KernelKind::WendlandC2,
            KernelKind::Quintic,
            KernelKind::Cubic,
        ]
        .into_iter()
        .find(|k| k.name() == text.trim())
    }

    /// Normalisation `sigma_d` of `f(q)` in `dim` dimensions (2 or 3).
    fn sigma(self, dim: usize) -> Real {
        match (self, dim) {
            (KernelKind::WendlandC2, 2) => 7.0 / (4.0 * PI),
            (KernelKind::WendlandC2, 3) => 21.0 / (16.0 * PI),
            (KernelKind::Quintic, 2) => 7.0 / (478.0 * PI),
            (KernelKind::Quintic, 3) => 1.0 / (120.0 * PI),
            (KernelKind::Cubic, 2) => 10.0 / (7.0 * PI),
            (KernelKind::Cubic, 3) => 1.0 / PI,
            _ => panic!("kernels are defined for 2 and 3 dimensions, not {dim}"),
        }
    }

    /// `f(q)` and `df/dq`.
    #[inline(always)]
    fn shape(self, q: Real) -> (Real, Real) {
        match self {
            KernelKind::WendlandC2 => {
                if q >= 2.0 {
                    return (0.0, 0.0);
                }
                let t = 1.0 - 0.5 * q;
                let t3 = t * t * t;
                (t3 * t * (2.0 * q + 1.0), -5.0 * q * t3)
            }
            KernelKind::Cubic => {
                if q < 1.0 {
                    (
                        1.0 - 1.5 * q * q + 0.75 * q * q * q,
                        -3.0 * q + 2.25 * q * q,
                    )
                } else if q < 2.0 {
                    let t = 2.0 - q;
                    (0.25 * t * t * t, -0.75 * t * t)
                } else {
                    (0.0, 0.0)
                }
            }
            KernelKind::Quintic => {
                if q >= 3.0 {
                    return (0.0, 0.0);
                }
                let p = |t: Real| {
                    let t2 = t * t;
                    (t2 * t2 * t, 5.0 * t2 * t2)
                };
                let (mut f, mut df) = p(3.0 - q);
                df = -df;
                if q < 2.0 {
                    let (a, b) = p(2.0 - q);
                    f -= 6.0 * a;
                    df += 6.0 * b;
                }
                if q < 1.0 {
                    let (a, b) = p(1.0 - q);
                    f += 15.0 * a;
                    df -= 15.0 * b;
                }
                (f, df)
            }
        }
    }

    /// `(df/dq) / q` for `q > 0`: a polynomial for Wendland C2, so the gradient needs no
    /// division there.
    #[inline(always)]
    fn slope_over_q(self, q: Real) -> Real {
        match self {
            KernelKind::WendlandC2 => {
                if q >= 2.0 {
                    return 0.0;
                }
                let t = 1.0 - 0.5 * q;
                -5.0 * t * t * t
            }
            _ => self.shape(q).1 / q,
        }
    }
}

/// A kernel with a fixed smoothing length and dimension.
#[derive(Clone, Copy, Debug)]
pub struct Kernel {
    pub kind: KernelKind,
    /// Smoothing length h (m).
    pub h: Real,
    /// Support radius (m): W = 0 beyond it.
    pub support: Real,
    inv_h: Real,
    /// sigma_d / h^d
    norm: Real,
}

impl Kernel {
    pub fn new(kind: KernelKind, h: Real, dim: usize) -> Self {
        assert!(h > 0.0, "smoothing length must be positive");
        Self {
            kind,
            h,
            support: kind.support_factor() * h,
            inv_h: 1.0 / h,
            norm: kind.sigma(dim) / h.powi(dim as i32),
        }
    }

    /// W(r) (1/m^d).
    #[inline(always)]
    pub fn w(&self, r: Real) -> Real {
        self.norm * self.kind.shape(r * self.inv_h).0
    }

    /// dW/dr (1/m^(d+1)), negative inside the support.
    #[inline(always)]
    pub fn dw_dr(&self, r: Real) -> Real {
        self.norm * self.inv_h * self.kind.shape(r * self.inv_h).1
    }

    /// `(dW/dr) / r` (1/m^(d+2)) for `r > 0`: the factor of `x_ij` in `grad_i W_ij`.
    #[inline(always)]
    pub fn dw_dr_over_r(&self, r: Real) -> Real {
        self.norm * self.inv_h * self.inv_h * self.kind.slope_over_q(r * self.inv_h)
    }

    /// W(r) and dW/dr together.
    #[inline(always)]
    pub fn w_and_dw(&self, r: Real) -> (Real, Real) {
        let (f, df) = self.kind.shape(r * self.inv_h);
        (self.norm * f, self.norm * self.inv_h * df)
    }
}

/// `K` functions of the squared pair distance, tabulated for linear interpolation over
/// `[0, r2_max)` and zero beyond: a pair loop then reads a row instead of taking a square
/// root (and, for the viscous factor, a division) per pair, and pairs beyond the range
/// contribute an exact zero without a branch.
#[derive(Clone, Debug)]
pub struct R2Table<const K: usize> {
    inv_step: Real,
    /// Row `i`: each function's value at `r2 = i step` and its increment to row `i + 1`;
    /// the last row is zero (everything at or beyond `r2_max` reads it).
    rows: Vec<[[Real; 2]; K]>,
}

impl<const K: usize> R2Table<K> {
    /// `intervals` rows over `[0, r2_max)` of `f(r2)` (which must vanish at `r2_max` for
    /// the table to be continuous there).
    pub fn new(r2_max: Real, intervals: usize, f: impl Fn(Real) -> [Real; K]) -> Self {
        let step = r2_max / intervals as Real;
        let values: Vec<[Real; K]> = (0..=intervals).map(|i| f(i as Real * step)).collect();
        let mut rows: Vec<[[Real; 2]; K]> = values
            .windows(2)
            .map(|w| std::array::from_fn(|k| [w[0][k], w[1][k] - w[0][k]]))
            .collect();
        rows.push([[0.0; 2]; K]);
        Self {
            inv_step: 1.0 / step,
            rows,
        }
    }

    /// The functions at `r2 >= 0`.
    #[inline(always)]
    pub fn at(&self, r2: Real) -> [Real; K] {
        let x = r2 * self.inv_step;
        // `as` saturates, so huge or infinite `r2` lands on the zero row as well.
        let i = (x as usize).min(self.rows.len() - 1);
        let t = (x - i as Real).min(1.0);
        let row = &self.rows[i];
        std::array::from_fn(|k| row[k][0] + t * row[k][1])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const KINDS: [KernelKind; 3] = [
        KernelKind::WendlandC2,
        KernelKind::Quintic,
        KernelKind::Cubic,
    ];

    /// Radial quadrature of W over the plane / space: must be 1.
    fn integral(k: &Kernel, dim: usize) -> Real {
        let n = 200_000;
        let dr = k.support / n as Real;
        (0..n)
            .map(|i| {
                let r = (i as Real + 0.5) * dr;
                let shell = if dim == 2 {
                    2.0 * PI * r
                } else {
                    4.0 * PI * r * r
                };
                k.w(r) * shell * dr
            })
            .sum()
    }

    #[test]
    fn normalised_in_2d_and_3d() {
        for kind in KINDS {
            for dim in [2, 3] {
                let k = Kernel::new(kind, 0.7, dim);
                let s = integral(&k, dim);
                assert!((s - 1.0).abs() < 1e-6, "{kind:?} {dim}D integral {s}");
            }
        }
    }

    #[test]
    fn derivative_matches_finite_difference() {
        for kind in KINDS {
            let k = Kernel::new(kind, 1.3, 3);
            for i in 1..60 {
                let r = i as Real * k.support / 60.0;
                let e = 1e-6;
                let fd = (k.w(r + e) - k.w(r - e)) / (2.0 * e);
                assert!(
                    (fd - k.dw_dr(r)).abs() < 1e-6 * (1.0 + fd.abs()),
                    "{kind:?} r={r}"
                );
                let over_r = k.dw_dr(r) / r;
                assert!(
                    (k.dw_dr_over_r(r) - over_r).abs() < 1e-12 * (1.0 + over_r.abs()),
                    "{kind:?} r={r}: dW/dr / r"
                );
            }
            assert_eq!(k.w(k.support * 1.0001), 0.0);
        }
    }

    /// The tabulated gradient factor `(dW/dr)/r` against the closed form, relative to its
    /// value at `r = 0.3 h`: within 1.2e-5 from there (no pair comes closer; the error, from
    /// the curvature of `sqrt(r2)`, peaks at the low end) and 2.5e-6 from `0.5 h` to the
    /// support, with 2048 intervals; exactly 0 beyond.
    #[test]
    fn r2_table_interpolates_within_bound() {
        for kind in KINDS {
            let k = Kernel::new(kind, 1.3, 2);
            let r2max = k.support * k.support;
            let table = R2Table::new(r2max, 2048, |r2| [k.dw_dr_over_r(r2.sqrt())]);
            let peak = k.dw_dr_over_r(0.3 * k.h).abs();
            let (mut worst, mut worst_far): (Real, Real) = (0.0, 0.0);
            for i in 0..10_000 {
                let r = 0.3 * k.h + (k.support - 0.3 * k.h) * i as Real / 10_000.0;
                let err = (table.at(r * r)[0] - k.dw_dr_over_r(r)).abs() / peak;
                worst = worst.max(err);
                if r >= 0.5 * k.h {
                    worst_far = worst_far.max(err);
                }
            }
            assert!(worst < 1.2e-5, "{kind:?}: worst relative error {worst:e}");
            assert!(worst_far < 2.5e-6, "{kind:?}: beyond 0.5 h {worst_far:e}");
            assert!(table.at(r2max)[0].abs() < 1e-12 * peak);
            assert_eq!(table.at(1.5 * r2max)[0], 0.0);
            assert_eq!(table.at(Real::INFINITY)[0], 0.0);
        }
    }

    /// Lattice sums `sum_j V_j W_ij` on a perfect lattice (the table of docs/validation.md,
    /// *Kernel normalisation and lattice sums*), to 1e-4.
    #[test]
    fn lattice_sums_match_reference_table() {
        // Sums at h/dx = 1.0, 1.2, 1.3, 1.5 and 2.0.
        #[rustfmt::skip]
        let table: [(KernelKind, usize, [Real; 5]); 6] = [
            (KernelKind::WendlandC2, 2, [1.0376, 1.0180, 1.0105, 1.0051, 1.0012]),
            (KernelKind::WendlandC2, 3, [1.0338, 1.0175, 1.0095, 1.0031, 1.0005]),
            (KernelKind::Cubic, 2, [1.0009, 0.9998, 0.9999, 1.0034, 1.0000]),
            (KernelKind::Cubic, 3, [1.0000, 1.0008, 0.9973, 1.0018, 1.0001]),
            (KernelKind::Quintic, 2, [1.0001, 0.9999, 1.0000, 1.0002, 1.0000]),
            (KernelKind::Quintic, 3, [1.0000, 1.0000, 0.9999, 1.0001, 1.0000]),
        ];
        for (kind, dim, sums) in table {
            for (ratio, expect) in [1.0, 1.2, 1.3, 1.5, 2.0].into_iter().zip(sums) {
                let k = Kernel::new(kind, ratio, dim);
                let m = k.support.ceil() as i64 + 1;
                let mut s = 0.0;
                let mut grad = [0.0; 3];
                for i in -m..=m {
                    for j in -m..=m {
                        for l in if dim == 3 { -m..=m } else { 0..=0 } {
                            let v = [i as Real, j as Real, l as Real];
                            let r = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
                            s += k.w(r);
                            if r > 0.0 {
                                for a in 0..3 {
                                    grad[a] += k.dw_dr(r) * v[a] / r;
                                }
                            }
                        }
                    }
                }
                assert!(
                    (s - expect).abs() < 1.0e-4,
                    "{kind:?} {dim}D h/dx={ratio}: {s} vs {expect}"
                );
                assert!(
                    grad.iter().all(|g| g.abs() < 1e-12),
                    "gradient sum not zero"
                );
            }
        }
    }
}
