//! Pairwise-force surface tension and wetting (Tartakovsky & Panchenko 2016; the
//! drainage/imbibition paper's eq. 11-12; docs/validation.md, *Pair-force calibration*): between particles `i` and `j` of materials `a` and `b`
//!
//! `F_ij = s_ab [A psi(r, e0) - psi(r, e)] (x_i - x_j)`, `psi(r, e) = exp(-r^2 / (2 e^2))`,
//!
//! with `e = r_c / 3.5`, `e0 = e / 2`, `A = (e/e0)^(d+1)` (so the uncut force integrates to
//! zero): repulsive at short range, attractive at long range, and tapered smoothly to zero over
//! the outer [`TAPER_FRACTION`] of the cutoff `r_c` ([`PairProfile::factor`]).
//!
//! Why the taper: cut sharply at `r_c` (where it is still 0.5 % of its peak), the force gives
//! the fluid a yield stress, because pairs cross the cutoff in steps as lattice rows slide past
//! each other; contact lines then pin. Tapered, what is left of the sliding stress comes from
//! the kernel's lattice sums (`cohesive_lattice_rows_slide_freely`; docs/two-phase.md, *Pair
//! force*).
//!
//! Calibration: the interfacial tension is `sigma = lambda s n^2`. The paper's `lambda` is
//! unverified, so `lambda` is measured here as data, independently of the
//! droplet tests that check it: the cleave energy of the same lattice the scenes start from
//! (half the work to separate two half-lattices), [`lattice_lambda`]. Strengths against the
//! solid follow from Young's law in the same mean field ([`Strengths::new`]).

use crate::math::Real;

/// Default pair-force cutoff in particle spacings. The force's repulsive core has width
/// `e0 = r_c / 7`; sampled by a lattice of spacing `dx` it varies along a sliding row by about
/// `8 exp(-2 pi^2 (e0/dx)^2)` of its strength, which pins rows to each other (a yield stress)
/// when `e0` is much below `dx`. At `r_c = 5 dx` that ripple is 4e-4 (at the kernel support,
/// 2.6 dx, it is 0.5: films do not flow). Scenes for two-phase runs keep the solid to this
/// reach.
pub const DEFAULT_PAIR_CUTOFF: Real = 5.0;

/// Fraction of the cutoff over which the force is tapered to zero: 2 of 5 spacings at the
/// default cutoff. A shorter taper leaves a larger row-sliding stress (docs/two-phase.md).
pub const TAPER_FRACTION: Real = 0.4;

/// The force profile for one cutoff.
#[derive(Clone, Copy, Debug)]
pub struct PairProfile {
    /// Interaction cutoff r_c (m).
    pub cutoff: Real,
    /// Where the taper to zero at the cutoff begins (m).
    pub taper_start: Real,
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
        Self {
            taper_start: (1.0 - TAPER_FRACTION) * cutoff,
            ..Self::cut_sharply(cutoff, dim)
        }
    }

    /// The profile of public code: cut sharply at `cutoff`, no taper (the profile of the
    /// mean-field tables in docs/validation.md, *Pair-force calibration*).
    pub fn cut_sharply(cutoff: Real, dim: usize) -> Self {
        let e = cutoff / 3.5;
        let e0 = 0.5 * e;
        Self {
            cutoff,
            taper_start: cutoff,
            e,
            e0,
            amplitude: 2.0_f64.powi(dim as i32 + 1),
            inv_2e2: 1.0 / (2.0 * e * e),
            inv_2e02: 1.0 / (2.0 * e0 * e0),
        }
    }

    /// The same force continued to `cutoff`, untapered (tests against the closed forms).
    #[cfg(test)]
    pub(crate) fn untapered_to(&self, cutoff: Real) -> Self {
        Self {
            cutoff,
            taper_start: cutoff,
            ..*self
        }
    }

    /// `T(r) [A psi(r, e0) - psi(r, e)]` for `r^2 < r_c^2`, else 0: the force per unit strength
    /// and unit separation vector (positive: repulsive). The taper `T` falls from 1 at
    /// `taper_start` to 0 at the cutoff as `1 - (10 x^3 - 15 x^4 + 6 x^5)`, so the force and
    /// its first two derivatives are continuous there. Evaluated through [`FactorTable`] in the
    /// pair loop, so its square root costs nothing per pair.
    pub fn factor(&self, r2: Real) -> Real {
        if r2 >= self.cutoff * self.cutoff {
            return 0.0;
        }
        self.untapered(r2) * self.taper(r2.sqrt())
    }

    fn untapered(&self, r2: Real) -> Real {
        self.amplitude * (-r2 * self.inv_2e02).exp() - (-r2 * self.inv_2e2).exp()
    }

    fn taper(&self, r: Real) -> Real {
        if r <= self.taper_start {
            return 1.0;
        }
        let x = ((r - self.taper_start) / (self.cutoff - self.taper_start)).min(1.0);
        1.0 - x * x * x * (10.0 - 15.0 * x + 6.0 * x * x)
    }

    /// Pair potential per unit strength, zero at the cutoff (`F = -dphi/dr`): in closed form
    /// inside the taper, by Simpson's rule across it.
    pub fn potential(&self, r: Real) -> Real {
        if r >= self.cutoff {
            return 0.0;
        }
        let closed = |r: Real| {
            self.amplitude * self.e0 * self.e0 * (-r * r * self.inv_2e02).exp()
                - self.e * self.e * (-r * r * self.inv_2e2).exp()
        };
        let a = r.max(self.taper_start);
        let inner = if r < self.taper_start {
            closed(r) - closed(self.taper_start)
        } else {
            0.0
        };
        // phi(a) = integral_a^rc factor(s) s ds; the integrand is smooth (the taper is C2).
        let intervals = 512;
        let step = (self.cutoff - a) / intervals as Real;
        let f = |s: Real| self.factor(s * s) * s;
        let mut sum = f(a) + f(self.cutoff * (1.0 - 1e-15));
        for k in 1..intervals {
            sum += if k % 2 == 1 { 4.0 } else { 2.0 } * f(a + k as Real * step);
        }
        inner + sum * step / 3.0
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
        // The last entry is the value just inside the cutoff (zero for the tapered profile,
        // not for a sharply cut one); two zeros follow it, the interval that every `r2` at or
        // beyond the cutoff reads.
        let values = (0..=Self::INTERVALS)
            .map(|k| profile.factor((k as Real * step).min(r2max * (1.0 - 1e-12))))
            .chain([0.0, 0.0])
            .collect();
        Self {
            r2max,
            per_r2: 1.0 / step,
            values,
        }
    }

    /// The interval of `r2` and the position in it; at or beyond the cutoff, the zero
    /// interval. No branch: a fifth of the far pairs listed lie beyond the cutoff, in no
    /// predictable order (`physics::momentum::FarPairs`).
    #[inline(always)]
    fn interval(&self, r2: Real) -> (usize, Real) {
        let x = r2 * self.per_r2;
        let k = if r2 < self.r2max {
            x as usize
        } else {
            Self::INTERVALS + 1
        };
        // `min` keeps `t` finite (and the factor 0) for an infinite or NaN `r2`.
        (k, (x - k as Real).min(1.0))
    }

    #[inline(always)]
    pub fn factor(&self, r2: Real) -> Real {
        let (k, t) = self.interval(r2);
        let (a, b) = (self.values[k], self.values[k + 1]);
        a + t * (b - a)
    }

    /// Derivative of [`FactorTable::factor`] with respect to `r2` (of the interpolant).
    #[inline(always)]
    pub fn slope(&self, r2: Real) -> Real {
        let (k, _) = self.interval(r2);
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

/// Bulk virial pressure of the pair forces per unit strength on the same lattice (Pa per unit
/// `s`): `P = (n / (2 D)) sum_j r_ij . F_ij`, `n = dx^-D`. Negative (cohesive); converges to
/// [`bulk_virial_pressure`] as `dx / e -> 0`.
pub fn lattice_virial(profile: &PairProfile, dx: Real, dim: usize) -> Real {
    let reach = (profile.cutoff / dx).ceil() as i64;
    let mut sum = 0.0;
    for i in -reach..=reach {
        for j in -reach..=reach {
            let zs = if dim == 3 { -reach..=reach } else { 0..=0 };
            for k in zs {
                let r2 = dx * dx * (i * i + j * j + k * k) as Real;
                if r2 > 0.0 {
                    sum += profile.factor(r2) * r2;
                }
            }
        }
    }
    sum / (2.0 * dim as Real * dx.powi(dim as i32))
}

/// Pair strengths between the two fluid phases (0, 1) and the solid (2).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Strengths {
    pub s: [[Real; 3]; 3],
}

impl Strengths {
    /// Strengths for interfacial tension `sigma` and contact angle `theta` (measured through
    /// phase 0) at equilibrium number density `n` (solid at the same density), `lambda` from
    /// [`lattice_lambda`].
    ///
    /// Both fluids are equally cohesive (`s_00 = s_11 = s`) and do not attract each other
    /// (`s_01 = 0`), so `sigma = 2 lambda s n^2`. Young's law in the mean field
    /// fixes `s_0s - s_1s = s cos(theta)`; choosing `s_0s + s_1s = 2 s` makes the wall at 90 deg
    /// look to either fluid like more of itself, so it adds no force on particles near a wall.
    pub fn new(sigma: Real, theta_deg: Real, n: Real, lambda: Real) -> Self {
        let s = sigma / (2.0 * lambda * n * n);
        let c = theta_deg.to_radians().cos();
        let (s0s, s1s) = (s * (1.0 + 0.5 * c), s * (1.0 - 0.5 * c));
        Self {
            s: [[s, 0.0, s0s], [0.0, s, s1s], [s0s, s1s, 0.0]],
        }
    }

    /// The same with no pair force between the fluids and the walls (when the walls act
    /// through `physics::adhesion` instead).
    pub fn without_walls(&self) -> Self {
        let mut s = self.s;
        for a in 0..3 {
            s[a][2] = 0.0;
            s[2][a] = 0.0;
        }
        Self { s }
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
/// lattice of spacing `dx`: the profile, the strengths and the bulk pair virial (Pa, negative).
#[derive(Clone, Debug)]
pub struct Calibration {
    pub profile: PairProfile,
    pub table: FactorTable,
    pub strengths: Strengths,
    pub bulk_virial: Real,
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
            bulk_virial: strengths.s[0][0] * lattice_virial(&profile, dx, dim),
        }
    }
}

/// Mean-field bulk virial pressure of the pair forces (Pa; force to infinity):
/// `P = (n^2 / (2 D)) integral r f(r) d^D r`, negative (cohesive). The EOS background
/// pressure must exceed its magnitude or the bulk goes into tension.
pub fn bulk_virial_pressure(profile: &PairProfile, s: Real, n: Real, dim: usize) -> Real {
    let e = profile.e;
    match dim {
        2 => -(std::f64::consts::PI / 2.0) * n * n * s * e.powi(4),
        _ => -(2.0_f64.sqrt() * std::f64::consts::PI.powf(1.5) / 2.0) * n * n * s * e.powi(5),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn force_integrates_to_zero_and_changes_sign() {
        for dim in [2usize, 3] {
            let p = PairProfile::cut_sharply(3.5, dim);
            // integral of F(r) r^(D-1) dr with F = factor * r, to infinity (cut far out).
            let wide = p.untapered_to(50.0);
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
        // At and beyond the cutoff the table reads its zero interval (no branch).
        for r2 in [25.0, 25.0 + 1e-12, 30.0, 1e6, Real::INFINITY] {
            assert_eq!((t.factor(r2), t.slope(r2)), (0.0, 0.0), "r2 {r2}");
        }
        let inside = 25.0 * (1.0 - 1e-15);
        assert!((t.factor(inside) - p.factor(inside)).abs() < 1e-5 * peak);
    }

    #[test]
    fn taper_leaves_the_inner_force_and_ends_smoothly() {
        let (p, sharp) = (PairProfile::new(5.0, 2), PairProfile::cut_sharply(5.0, 2));
        assert_eq!(p.taper_start, 3.0);
        for r in [0.3, 1.0, 2.0, 2.99] {
            assert_eq!(p.factor(r * r), sharp.factor(r * r), "r {r}");
        }
        // Inside the taper the force falls below the sharp one; it and its slope reach 0.
        let r = 4.0;
        assert!(p.factor(r * r).abs() < sharp.factor(r * r).abs());
        let f = |r: Real| p.factor(r * r) * r;
        let h = 1e-3;
        assert!(f(5.0 - h).abs() < 1e-9 && ((f(5.0 - h) - f(5.0 - 2.0 * h)) / h).abs() < 1e-6);
        assert!(sharp.factor(4.999 * 4.999).abs() > 1e-3);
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

    /// Pair-force calibration: the lattice cleave sum converges to the "force cut at r_c" column,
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
            let p = PairProfile::cut_sharply(3.5, dim); // e = 1
            let got = lattice_lambda(&p, dx_over_e, dim) / p.e.powi(dim as i32 + 3);
            assert!(
                (got - want).abs() < 2e-4,
                "dim {dim} dx/e {dx_over_e}: {got}"
            );
        }
    }

    /// The lattice virial converges to the integral of the cut force, and the integral to
    /// infinity to the closed form of docs/validation.md (`bulk_virial_pressure`).
    #[test]
    fn lattice_virial_converges_to_the_mean_field() {
        for dim in [2usize, 3] {
            let p = PairProfile::cut_sharply(3.5, dim);
            let n: Real = 1.0;
            // P = (n^2 / (2 D)) integral r f(r) d^D r, f = factor * r, shell area S_D r^(D-1).
            let shell = if dim == 2 {
                2.0 * std::f64::consts::PI
            } else {
                4.0 * std::f64::consts::PI
            };
            let integral = |prof: &PairProfile, r_max: Real| {
                let dr = 1e-4;
                let mut sum = 0.0;
                let mut r = 0.5 * dr;
                while r < r_max {
                    sum += prof.factor(r * r) * r * r * shell * r.powi(dim as i32 - 1) * dr;
                    r += dr;
                }
                n * n * sum / (2.0 * dim as Real)
            };
            let wide = p.untapered_to(50.0);
            let closed = bulk_virial_pressure(&p, 1.0, n, dim);
            let uncut = integral(&wide, 20.0);
            assert!(
                (uncut / closed - 1.0).abs() < 1e-4,
                "dim {dim}: {uncut} vs {closed}"
            );
            let cut = integral(&p, 3.5);
            let dx: Real = 0.1;
            let lattice = lattice_virial(&p, dx, dim) * dx.powi(dim as i32);
            // lattice_virial is per unit s at n = dx^-D; rescale to n = 1 (P ~ n^2).
            let lattice = lattice * dx.powi(dim as i32);
            assert!(
                (lattice / cut - 1.0).abs() < 0.01,
                "dim {dim}: {lattice} vs {cut}"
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
