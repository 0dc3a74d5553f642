//! Pairwise-force surface tension and wetting (Tartakovsky & Panchenko 2016, seed 002
//! eq. 11-12; VALIDATION T2): between particles `i` and `j` of materials `a` and `b`
//!
//! `F_ij = s_ab [A psi(r, e0) - psi(r, e)] (x_i - x_j)`, `psi(r, e) = exp(-r^2 / (2 e^2))`,
//!
//! with `e = r_c / 3.5`, `e0 = e / 2`, `A = (e/e0)^(d+1)` (so the force integrates to zero):
//! repulsive at short range, attractive at long range, cut at `r_c`.
//!
//! Calibration: the interfacial tension is `sigma = lambda s n^2`. The paper's `lambda` is
//! unverified (VALIDATION T2), so `lambda` is measured here as data, independently of the
//! droplet tests that check it: the cleave energy of the same lattice the scenes start from
//! (half the work to separate two half-lattices), [`lattice_lambda`]. Strengths against the
//! solid follow from Young's law in the same mean field ([`Strengths::new`]).
//!
//! Only differences of strengths matter in the mean field: a radial force added to *every*
//! pair alike, fluid or wall, sums to zero on a particle with a uniform neighbourhood, so it
//! changes neither the interfacial tension nor Young's law (on the lattice as in the mean
//! field). porekit uses this to skip most pairs. Within the repulsive core (`r < r0`, where
//! the profile changes sign) every pair keeps the strength of the cohesive form above
//! (`s_00 = s_11 = s`, `s_01 = 0`, walls `s (1 +- cos(theta) / 2)`), so particles keep the
//! short-range structure of that form; beyond the core, where the profile is attractive,
//! `s` is taken off every pair: like pairs do not interact, unlike fluid pairs attract with
//! `-s`, walls with `+-s cos(theta) / 2` (none at 90 deg). The force stays continuous
//! (the profile is 0 at `r0`), the pair loops skip like pairs beyond the core (most pairs),
//! and the bulk carries no cohesive virial pressure. Measured against the full cohesive
//! form on the 2D Young-Laplace test (R = 8, 12, 16): pressure jumps within 1.7 % of
//! `sigma / R` each (the cohesive form: 4-12 %); taking `s` off within the core too gave
//! 1-6 %, rising at small R.

use crate::math::Real;

/// The force profile for one cutoff.
#[derive(Clone, Copy, Debug)]
pub struct PairProfile {
    /// Interaction cutoff r_c (m).
    pub cutoff: Real,
    /// Long-range width e = r_c / 3.5 (m).
    pub e: Real,
    /// Short-range width e0 = e / 2 (m).
    pub e0: Real,
    /// Amplitude of the repulsive part.
    pub amplitude: Real,
    inv_2e2: Real,
    inv_2e02: Real,
}

impl PairProfile {
    pub fn new(cutoff: Real, dim: usize) -> Self {
        let e = cutoff / 3.5;
        let e0 = 0.5 * e;
        Self {
            cutoff,
            e,
            e0,
            amplitude: 2.0_f64.powi(dim as i32 + 1),
            inv_2e2: 1.0 / (2.0 * e * e),
            inv_2e02: 1.0 / (2.0 * e0 * e0),
        }
    }

    /// Radius `r0` where the force changes sign (repulsive within): `A psi(r0, e0) =
    /// psi(r0, e)`, so `r0^2 = 2 e^2 ln(A) / 3` with `e0 = e / 2`.
    pub fn core_radius(&self) -> Real {
        self.e * (2.0 * self.amplitude.ln() / 3.0).sqrt()
    }

    /// The same force cut at `cutoff` instead (tests comparing against the uncut force).
    #[cfg(test)]
    pub(crate) fn cut_at(&self, cutoff: Real) -> Self {
        Self { cutoff, ..*self }
    }

    /// `A psi(r, e0) - psi(r, e)` for `r^2 < r_c^2`, else 0: the force per unit strength and
    /// unit separation vector (positive: repulsive).
    #[inline(always)]
    pub fn factor(&self, r2: Real) -> Real {
        if r2 >= self.cutoff * self.cutoff {
            return 0.0;
        }
        self.amplitude * (-r2 * self.inv_2e02).exp() - (-r2 * self.inv_2e2).exp()
    }

    /// Pair potential per unit strength, shifted to zero at the cutoff (`F = -dphi/dr`).
    pub fn potential(&self, r: Real) -> Real {
        let phi = |r: Real| {
            self.amplitude * self.e0 * self.e0 * (-r * r * self.inv_2e02).exp()
                - self.e * self.e * (-r * r * self.inv_2e2).exp()
        };
        if r >= self.cutoff {
            0.0
        } else {
            phi(r) - phi(self.cutoff)
        }
    }
}

/// [`PairProfile::factor`] tabulated uniformly in `r^2` with linear interpolation, so the pair
/// loop evaluates no exponential (two per pair otherwise).
#[derive(Clone, Debug)]
pub struct FactorTable {
    r2max: Real,
    per_r2: Real,
    values: Vec<Real>,
}

impl FactorTable {
    /// Intervals of the table (32 KiB): interpolation error about 4e-6 of the force peak.
    const INTERVALS: usize = 4096;

    pub fn new(profile: &PairProfile) -> Self {
        let r2max = profile.cutoff * profile.cutoff;
        let step = r2max / Self::INTERVALS as Real;
        // The last entry is the value just inside the cutoff (the force is cut, not shifted).
        let values = (0..=Self::INTERVALS)
            .map(|k| profile.factor((k as Real * step).min(r2max * (1.0 - 1e-12))))
            .collect();
        Self {
            r2max,
            per_r2: 1.0 / step,
            values,
        }
    }

    #[inline(always)]
    pub fn factor(&self, r2: Real) -> Real {
        if r2 >= self.r2max {
            return 0.0;
        }
        let x = r2 * self.per_r2;
        let k = x as usize;
        let t = x - k as Real;
        self.values[k] + t * (self.values[k + 1] - self.values[k])
    }

    /// Derivative of [`FactorTable::factor`] with respect to `r2` (of the interpolant).
    #[inline(always)]
    pub fn slope(&self, r2: Real) -> Real {
        if r2 >= self.r2max {
            return 0.0;
        }
        let k = (r2 * self.per_r2) as usize;
        (self.values[k + 1] - self.values[k]) * self.per_r2
    }

    /// Square of the cutoff beyond which the factor is 0.
    pub fn cutoff2(&self) -> Real {
        self.r2max
    }
}

/// `lambda` in `sigma = lambda s n^2` for a free surface of a square/cubic lattice of spacing
/// `dx` (`n = 1/dx^D`) with this profile: the cleave energy per unit area, sites half a
/// spacing off the cleave plane. A pair at vertical offset `m dx` is cut by `m` planes per
/// column, so `sigma = -(1 / (2 dx^(D-1))) sum_{offsets, m > 0} m phi(r)`.
pub fn lattice_lambda(profile: &PairProfile, dx: Real, dim: usize) -> Real {
    let reach = (profile.cutoff / dx).ceil() as i64;
    let mut energy = 0.0;
    for m in 1..=reach {
        for i in -reach..=reach {
            let zs = if dim == 3 { -reach..=reach } else { 0..=0 };
            for k in zs {
                let r = dx * ((m * m + i * i + k * k) as Real).sqrt();
                energy += m as Real * profile.potential(r);
            }
        }
    }
    let sigma_per_s = -energy / (2.0 * dx.powi(dim as i32 - 1));
    // sigma = lambda s n^2 with n = dx^-D.
    sigma_per_s * dx.powi(2 * dim as i32)
}

/// Pair strengths between the two fluid phases (0, 1) and the solid (2).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Strengths {
    /// Between materials beyond the core (module note).
    pub s: [[Real; 3]; 3],
    /// Added to every pair within the core radius.
    pub core: Real,
}

impl Strengths {
    /// Strengths for interfacial tension `sigma` and contact angle `theta` (measured through
    /// phase 0) at equilibrium number density `n` (solid at the same density), `lambda` from
    /// [`lattice_lambda`].
    ///
    /// In the cohesive form both fluids are equally cohesive (`s_00 = s_11 = s`), do not
    /// attract each other (`s_01 = 0`), and Young's law in the mean field (VALIDATION T2)
    /// fixes `s_0s - s_1s = s cos(theta)` with `s_0s + s_1s = 2 s`; so `sigma = 2 lambda s n^2`.
    /// Beyond the core, less `s` (module note).
    pub fn new(sigma: Real, theta_deg: Real, n: Real, lambda: Real) -> Self {
        let s = sigma / (2.0 * lambda * n * n);
        let cos = theta_deg.to_radians().cos();
        // cos(90 deg) rounds to 6e-17: make it 0, so the pair loops skip the walls.
        let wall = if cos.abs() < 1e-12 {
            0.0
        } else {
            0.5 * s * cos
        };
        Self {
            s: [[0.0, -s, wall], [-s, 0.0, -wall], [wall, -wall, 0.0]],
            core: s,
        }
    }

    /// Whether the walls attract one phase more than the other (contact angle not 90 deg).
    pub fn wetting_walls(&self) -> bool {
        self.s[0][2] != 0.0 || self.s[1][2] != 0.0
    }

    /// Interfacial tension these strengths give in the mean field.
    pub fn sigma(&self, n: Real, lambda: Real) -> Real {
        lambda * n * n * (self.s[0][0] + self.s[1][1] - 2.0 * self.s[0][1])
    }

    /// Contact angle (deg, through phase 0) these strengths give in the mean field.
    pub fn contact_angle_deg(&self) -> Real {
        let s = &self.s;
        let c =
            (s[1][1] - s[0][0] + 2.0 * (s[0][2] - s[1][2])) / (s[0][0] + s[1][1] - 2.0 * s[0][1]);
        c.clamp(-1.0, 1.0).acos().to_degrees()
    }
}

/// Everything a two-phase run derives from `sigma`, the contact angle and the cutoff on a
/// lattice of spacing `dx`: the profile and the strengths.
#[derive(Clone, Debug)]
pub struct Calibration {
    pub profile: PairProfile,
    pub table: FactorTable,
    pub strengths: Strengths,
}

impl Calibration {
    pub fn new(sigma: Real, theta_deg: Real, cutoff: Real, dx: Real, dim: usize) -> Self {
        let profile = PairProfile::new(cutoff, dim);
        let n = dx.powi(-(dim as i32));
        let strengths = Strengths::new(sigma, theta_deg, n, lattice_lambda(&profile, dx, dim));
        Self {
            profile,
            table: FactorTable::new(&profile),
            strengths,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn force_integrates_to_zero_and_changes_sign() {
        for dim in [2usize, 3] {
            let p = PairProfile::new(3.5, dim);
            // integral of F(r) r^(D-1) dr with F = factor * r, to infinity (cut far out).
            let wide = PairProfile { cutoff: 50.0, ..p };
            let (mut sum, dr) = (0.0, 1e-4);
            let mut r = 0.5 * dr;
            while r < 20.0 {
                sum += wide.factor(r * r) * r * r.powi(dim as i32 - 1) * dr;
                r += dr;
            }
            assert!(sum.abs() < 1e-6, "dim {dim}: {sum}");
            assert!(p.factor(0.01) > 0.0 && p.factor(1.5 * 1.5) < 0.0);
            assert_eq!(p.factor(3.5 * 3.5), 0.0);
        }
    }

    #[test]
    fn core_radius_is_where_the_force_changes_sign() {
        for dim in [2usize, 3] {
            let p = PairProfile::new(5.0, dim);
            let r0 = p.core_radius();
            assert!(p.factor(r0 * r0).abs() < 1e-12, "dim {dim}");
            assert!(p.factor(0.99 * r0 * r0) > 0.0 && p.factor(1.01 * r0 * r0) < 0.0);
        }
    }

    #[test]
    fn table_matches_the_profile() {
        let p = PairProfile::new(5.0, 2);
        let t = FactorTable::new(&p);
        let peak = p.amplitude;
        let mut worst: Real = 0.0;
        for k in 0..10_000 {
            let r2 = 25.0 * (k as Real + 0.37) / 10_000.0;
            worst = worst.max((t.factor(r2) - p.factor(r2)).abs());
        }
        assert!(worst < 1e-5 * peak, "{worst}");
        assert_eq!(t.factor(25.0), 0.0);
    }

    #[test]
    fn potential_is_the_force_antiderivative() {
        let p = PairProfile::new(2.6, 2);
        for r in [0.2, 0.7, 1.3, 2.2] {
            let h = 1e-6;
            let f = -(p.potential(r + h) - p.potential(r - h)) / (2.0 * h);
            assert!((f - p.factor(r * r) * r).abs() < 1e-7, "{r}: {f}");
        }
    }

    /// VALIDATION T2: the lattice cleave sum converges to the "force cut at r_c" column,
    /// sigma / (n^2 s e^(D+3)) = 0.90170, 0.90057, 0.90050 (2D) and 2.1824, 2.1787, 2.1784
    /// (3D) at dx/e = 0.5, 0.25, 0.125.
    #[test]
    fn lattice_lambda_matches_the_table() {
        let cases = [
            (2, 0.5, 0.90170),
            (2, 0.25, 0.90057),
            (2, 0.125, 0.90050),
            (3, 0.5, 2.1824),
            (3, 0.25, 2.1787),
        ];
        for (dim, dx_over_e, want) in cases {
            let p = PairProfile::new(3.5, dim); // e = 1
            let got = lattice_lambda(&p, dx_over_e, dim) / p.e.powi(dim as i32 + 3);
            assert!(
                (got - want).abs() < 2e-4,
                "dim {dim} dx/e {dx_over_e}: {got}"
            );
        }
    }

    #[test]
    fn strengths_reproduce_sigma_and_angle() {
        let lambda = 0.9 * 0.5_f64.powi(5);
        for theta in [0.0, 30.0, 90.0, 130.0, 180.0] {
            let s = Strengths::new(2.5, theta, 4.0, lambda);
            assert!((s.sigma(4.0, lambda) - 2.5).abs() < 1e-12);
            assert!((s.contact_angle_deg() - theta).abs() < 1e-6, "{theta}");
        }
    }
}
