//! Relative permeability, its crossing, recovery and the range checks of the kr curves.
//!
//! Relative permeability (Mohammadi et al., eq. 14): `k_r,a = mu_a U_a / (rho_a g k)`, with
//! `U_a` the superficial velocity of phase `a` over the section and `k` the single-phase
//! permeability of the same section. Phase 0 is the invading phase of a displacement and the
//! wetting phase of a steady-state run; `wet` names the phase that wets.

use crate::math::Real;
use crate::physics::Fluid;

/// Relative permeabilities from phase fluxes: `k_r,a = mu_a U_a / (rho_a g k)`.
pub fn relative_permeability(flux: [Real; 2], fluids: &[Fluid; 2], g: Real, k: Real) -> [Real; 2] {
    [0, 1].map(|a| fluids[a].viscosity * flux[a] / (fluids[a].density * g * k))
}

/// Where the two relative permeabilities are equal along `points` (`(saturation_0, kr)`, in
/// time order for a displacement, in saturation order for steady state): `(saturation_0, kr)`
/// at each sign change of `kr_0 - kr_1`, interpolated linearly between the two points around it.
pub fn kr_crossings(points: impl IntoIterator<Item = (Real, [Real; 2])>) -> Vec<(Real, Real)> {
    let points: Vec<_> = points.into_iter().collect();
    points
        .windows(2)
        .filter_map(|w| {
            let ((s_a, kr_a), (s_b, kr_b)) = (w[0], w[1]);
            let (a, b) = (kr_a[0] - kr_a[1], kr_b[0] - kr_b[1]);
            (a * b < 0.0).then(|| {
                let f = a / (a - b);
                (s_a + f * (s_b - s_a), kr_a[0] + f * (kr_b[0] - kr_a[0]))
            })
        })
        .collect()
}

/// The wetting phase's saturation, given phase 0's and which phase (`wet`) wets.
pub fn wetting_saturation(s0: Real, wet: u8) -> Real {
    if wet == 0 {
        s0
    } else {
        1.0 - s0
    }
}

/// The kr crossing (`kr_w = kr_nw`) as relperm.json reports it.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct KrCrossing {
    /// The wetting phase's saturation at the last crossing.
    pub saturation_wetting: Real,
    /// The invading phase's saturation there (displacements; the drainage/imbibition paper
    /// draws its curves against the displacing fluid's saturation).
    pub saturation_invading: Option<Real>,
    /// The relative permeability of both phases there.
    pub kr: Real,
    /// How many crossings there were (a noisy history crosses more than once).
    pub crossings: usize,
}

impl KrCrossing {
    /// From the phase-0 saturations of every crossing ([`kr_crossings`]), which phase wets,
    /// and whether phase 0 invaded; `None` when the curves do not cross.
    pub fn last(crossings: &[(Real, Real)], wet: u8, displacement: bool) -> Option<Self> {
        let &(s0, kr) = crossings.last()?;
        Some(Self {
            saturation_wetting: wetting_saturation(s0, wet),
            saturation_invading: displacement.then_some(s0),
            kr,
            crossings: crossings.len(),
        })
    }
}

/// Recovery factor of the resident phase: `(S_r,0 - S_r) / S_r,0`, with the resident
/// saturation `S_r = 1 - saturation_0` (phase 0 invades).
pub fn recovery_factor(initial_resident: Real, saturation_0: Real) -> Real {
    (initial_resident - (1.0 - saturation_0)) / initial_resident.max(1e-12)
}

/// Pore volumes injected at each sample of a displacement: `PVI(t) = A / V_p * ∫_0^t U dt`,
/// with `U` the total superficial velocity over the section (m/s; in incompressible flow the
/// injection rate per area), `A = volume / length` its cross-section and `V_p` its pore volume
/// (m^D), integrated by the trapezoidal rule over `samples` (`(time s, U m/s)`, time order).
/// The first sample is at `PVI = 0`.
pub fn pore_volumes_injected(
    samples: impl IntoIterator<Item = (Real, Real)>,
    section_length: Real,
    section_volume: Real,
    pore_volume: Real,
) -> Vec<Real> {
    let per_flux_time = section_volume / section_length / pore_volume.max(Real::MIN_POSITIVE);
    let mut injected = 0.0;
    let mut last: Option<(Real, Real)> = None;
    samples
        .into_iter()
        .map(|(t, u)| {
            if let Some((t0, u0)) = last {
                injected += 0.5 * (u0 + u) * (t - t0) * per_flux_time;
            }
            last = Some((t, u));
            injected
        })
        .collect()
}

/// Whether `kr` of phase `a` lies outside [0, 1] beyond what viscous coupling explains: a
/// phase more viscous than the other may exceed 1 (lubrication by the less viscous films,
/// docs/validation.md, *Stratified two-phase slit*). 2 % slack for sampling noise.
pub fn kr_out_of_range(kr: Real, a: usize, fluids: &[Fluid; 2]) -> bool {
    let lubricated = fluids[a].viscosity > fluids[1 - a].viscosity;
    kr < -0.02 || (kr > 1.02 && !lubricated)
}

/// Warnings for a displacement whose kr history (`kr` per sample, in time order), averaged
/// over the second half, is out of range.
pub fn displacement_kr_warnings(kr: &[[Real; 2]], fluids: &[Fluid; 2]) -> Vec<String> {
    let tail = &kr[kr.len() / 2..];
    (0..2)
        .filter_map(|a| {
            let mean = tail.iter().map(|x| x[a]).sum::<Real>() / tail.len().max(1) as Real;
            kr_out_of_range(mean, a, fluids).then(|| {
                format!("phase {a}: mean kr over the second half {mean:.3} lies outside [0, 1]")
            })
        })
        .collect()
}

/// Warnings for a steady-state point at wetting saturation `sw` (phase 0 wets) whose kr is
/// out of range.
pub fn steady_state_kr_warnings(kr: [Real; 2], sw: Real, fluids: &[Fluid; 2]) -> Vec<String> {
    (0..2)
        .filter(|&a| kr_out_of_range(kr[a], a, fluids))
        .map(|a| {
            format!(
                "kr of phase {} = {:.3} at S_w = {sw} lies outside [0, 1]",
                if a == 0 { "wetting" } else { "nonwetting" },
                kr[a]
            )
        })
        .collect()
}

/// Least rise of the invading phase's saturation (a fraction of the pore volume) for a
/// displacement to count as having displaced anything.
pub const MIN_INVASION: Real = 0.01;

/// Largest factor between the capillary number a run reached and the one asked for that
/// still counts as the asked one.
pub const CAPILLARY_NUMBER_FACTOR: Real = 2.0;

/// Why a run whose saturation settled must still not claim convergence: the invading phase
/// rose by only `invasion` of the pore volume (displacements; `None` for steady state), or the
/// capillary number reached is more than [`CAPILLARY_NUMBER_FACTOR`] away from `target`
/// (`None` when the drive was given as an acceleration). Empty when neither holds.
pub fn convergence_shortfalls(
    invasion: Option<Real>,
    target: Option<Real>,
    reached: Real,
) -> Vec<String> {
    let mut out = Vec::new();
    if let Some(rise) = invasion {
        if rise.is_nan() || rise < MIN_INVASION {
            out.push(format!(
                "the invading fluid took up only {rise:.4} of the pore volume (less than \
                 {MIN_INVASION}): nothing was displaced; raise --capillary-number or --max-steps"
            ));
        }
    }
    if let Some(target) = target {
        let factor = reached / target;
        if !(1.0 / CAPILLARY_NUMBER_FACTOR..=CAPILLARY_NUMBER_FACTOR).contains(&factor) {
            out.push(format!(
                "the capillary number reached, {reached:.3e}, is {factor:.3} times the one asked \
                 (--capillary-number {target:.3e})"
            ));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn convergence_shortfalls_name_no_invasion_and_a_missed_capillary_number() {
        assert!(convergence_shortfalls(Some(0.3), Some(1e-3), 1.5e-3).is_empty());
        assert!(convergence_shortfalls(None, None, 0.0).is_empty());
        let none_in = convergence_shortfalls(Some(0.002), None, 1.0);
        assert_eq!(none_in.len(), 1, "{none_in:?}");
        assert!(none_in[0].contains("0.0020"), "{none_in:?}");
        // 2.9e-2 reached of 10 asked; 7e-6 of 1e-3; both factors beyond 2.
        for (reached, target) in [(2.9e-2, 10.0), (7e-6, 1e-3), (2.01, 1.0), (0.49, 1.0)] {
            let w = convergence_shortfalls(None, Some(target), reached);
            assert_eq!(w.len(), 1, "{reached} of {target}: {w:?}");
            assert!(w[0].contains("capillary number"), "{w:?}");
        }
        // A NaN anywhere is a shortfall, never a pass.
        assert_eq!(
            convergence_shortfalls(Some(Real::NAN), Some(1.0), Real::NAN).len(),
            2
        );
    }

    #[test]
    fn crossing_interpolates_between_the_points_around_it() {
        // kr_0 - kr_1 goes -0.3 -> +0.1 between S_0 = 0.2 and 0.4: equal at 0.35, where
        // kr_0 = 0.1 + 0.75 * 0.2.
        let s = [
            (0.0, [0.0, 0.0]),
            (0.2, [0.1, 0.4]),
            (0.4, [0.3, 0.2]),
            (0.6, [0.5, 0.1]),
        ];
        let c = kr_crossings(s);
        assert_eq!(c.len(), 1, "{c:?}");
        assert!((c[0].0 - 0.35).abs() < 1e-12, "{c:?}");
        assert!((c[0].1 - 0.25).abs() < 1e-12, "{c:?}");
        // Touching zero (the empty first point) is not a crossing; no change of sign, none.
        assert!(kr_crossings(s[..2].iter().copied()).is_empty());
    }

    /// A constant total flux `U` over a 2 x 1 section of porosity 0.25 injects
    /// `U t A / V_p = U t / (0.25 * 2)` pore volumes; a linear ramp integrates exactly.
    #[test]
    fn pore_volumes_injected_integrates_the_total_flux() {
        let (length, volume, pore) = (2.0, 2.0, 0.5);
        let steady =
            pore_volumes_injected([(0.0, 0.1), (1.0, 0.1), (3.0, 0.1)], length, volume, pore);
        let want = [0.0, 0.1 / 0.5, 0.3 / 0.5];
        for (g, w) in steady.iter().zip(want) {
            assert!((g - w).abs() < 1e-12, "{steady:?}");
        }
        let ramp =
            pore_volumes_injected([(0.0, 0.0), (1.0, 1.0), (2.0, 2.0)], length, volume, pore);
        assert!((ramp[2] - 2.0 / 0.5).abs() < 1e-12, "{ramp:?}");
        assert!(pore_volumes_injected([], length, volume, pore).is_empty());
    }

    #[test]
    fn noisy_history_reports_every_crossing() {
        let s = [
            (0.1, [0.0, 0.5]),
            (0.3, [0.4, 0.2]),
            (0.35, [0.2, 0.3]),
            (0.5, [0.6, 0.1]),
        ];
        assert_eq!(kr_crossings(s).len(), 3);
    }

    /// The crossing is reported on the wetting phase's saturation and, for a displacement, on
    /// the invading phase's (phase 0): complements when the non-wetting phase invades
    /// (drainage, `wet = 1`), equal when the wetting phase does (imbibition).
    #[test]
    fn crossing_is_reported_on_both_saturations() {
        let drainage = KrCrossing::last(&[(0.3, 0.2), (0.42, 0.3)], 1, true).unwrap();
        assert_eq!(drainage.crossings, 2, "{drainage:?}");
        assert!((drainage.saturation_invading.unwrap() - 0.42).abs() < 1e-15);
        assert_eq!(drainage.kr, 0.3);
        assert!((drainage.saturation_wetting - 0.58).abs() < 1e-15);
        let imbibition = KrCrossing::last(&[(0.42, 0.3)], 0, true).unwrap();
        assert_eq!(imbibition.saturation_wetting, 0.42);
        assert_eq!(imbibition.saturation_invading, Some(0.42));
        let steady = KrCrossing::last(&[(0.42, 0.3)], 0, false).unwrap();
        assert_eq!(steady.saturation_wetting, 0.42);
        assert_eq!(steady.saturation_invading, None);
        assert_eq!(KrCrossing::last(&[], 1, true), None);
    }
}
