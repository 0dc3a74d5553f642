//! Smoothing kernels `W(r, h) = sigma_d / h^d * f(r/h)`, normalised per dimension
//! (constants: VALIDATION.md N1).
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

    /// Lattice sums `sum_j V_j W_ij` on a perfect lattice (VALIDATION N1 table), to 1e-4.
    #[test]
    fn lattice_sums_match_reference_table() {
        let table: [(KernelKind, usize, [Real; 5]); 6] = [
            (
                KernelKind::WendlandC2,
                2,
                [1.0376, 1.0180, 1.0105, 1.0051, 1.0012],
            ),
            (
                KernelKind::WendlandC2,
                3,
                [1.0338, 1.0175, 1.0095, 1.0031, 1.0005],
            ),
            (
                KernelKind::Cubic,
                2,
                [1.0009, 0.9998, 0.9999, 1.0034, 1.0000],
            ),
            (
                KernelKind::Cubic,
                3,
                [1.0000, 1.0008, 0.9973, 1.0018, 1.0001],
            ),
            (
                KernelKind::Quintic,
                2,
                [1.0001, 0.9999, 1.0000, 1.0002, 1.0000],
            ),
            (
                KernelKind::Quintic,
                3,
                [1.0000, 1.0000, 0.9999, 1.0001, 1.0000],
            ),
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
