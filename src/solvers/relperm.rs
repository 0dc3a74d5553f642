//! Two-phase displacement and steady-state relative permeability (the displacement protocol
//! of Mohammadi et al.'s drainage/imbibition paper, and the core-lab steady-state method), on
//! a [`TwoPhaseSolver`] through the windowed sampler (`solvers::sampler`).
//!
//! Phase 0 is the invading phase of a displacement (drainage: the non-wetting fluid,
//! imbibition: the wetting fluid) and the wetting phase of a steady-state run; the contact
//! angle is measured through phase 0. Everything is measured over the *section*
//! (`analysis::Section`): the scene between its flow-axis buffers (the whole domain when it
//! has none).

use crate::analysis::relperm::relative_permeability;
use crate::analysis::Section;
use crate::math::Real;
use crate::physics::Fluid;
use crate::scene::Scene;
use crate::solvers::integrator::{Instability, TwoPhaseSolver};
use crate::solvers::model::TwoPhase;
use crate::solvers::sampler::{
    run_windowed_from, window_mean, OnResumePoint, Protocol, ResumePoint, Row, Sampled, Window,
};
use std::ops::ControlFlow;

/// One row of a two-phase history.
#[derive(Clone, Debug, serde::Serialize)]
pub struct TwoPhaseSample {
    pub step: usize,
    pub time: Real,
    /// Saturation of phase 0 in the section.
    pub saturation_0: Real,
    /// Superficial velocities of phase 0 and 1 over the section (m/s).
    pub flux: [Real; 2],
    /// Relative permeabilities of phase 0 and 1.
    pub kr: [Real; 2],
    pub max_density_error: Real,
}

impl Row for TwoPhaseSample {
    const COLUMNS: &'static [&'static str] = &[
        "step",
        "time",
        "saturation_0",
        "flux_0",
        "flux_1",
        "kr_0",
        "kr_1",
        "max_density_error",
    ];

    fn to_row(&self) -> Vec<Real> {
        vec![
            self.step as Real,
            self.time,
            self.saturation_0,
            self.flux[0],
            self.flux[1],
            self.kr[0],
            self.kr[1],
            self.max_density_error,
        ]
    }

    fn from_row(row: &[Real]) -> Self {
        Self {
            step: row[0] as usize,
            time: row[1],
            saturation_0: row[2],
            flux: [row[3], row[4]],
            kr: [row[5], row[6]],
            max_density_error: row[7],
        }
    }
}

/// What both two-phase protocols measure against and when they stop.
#[derive(Clone, Copy, Debug)]
pub struct TwoPhaseControl {
    /// Where the fluxes, saturations and kr are measured.
    pub section: Section,
    /// Phase 0 and phase 1.
    pub fluids: [Fluid; 2],
    /// Single-phase permeability of the section (m^2).
    pub k: Real,
    /// The sampling window.
    pub window: Window,
    /// Displacement: absolute change of saturation over one window that counts as steady.
    /// Steady state: relative change of each phase flux.
    pub tolerance: Real,
    /// Step cap.
    pub max_steps: usize,
}

impl TwoPhaseControl {
    /// Section fluxes, saturation and kr of the solver's state.
    fn sample<const D: usize>(&self, s: &TwoPhaseSolver<D>) -> TwoPhaseSample {
        let section = &self.section;
        let g = s.params.body_acceleration[section.axis];
        let nf = s.n_fluid;
        let (positions, velocity) = (&s.positions[..nf], &s.velocity[..nf]);
        let (volume, phases) = (s.spacing.powi(D as i32), &s.model.phases);
        let flux = [0, 1].map(|p| section.phase_flux(positions, velocity, volume, phases, p));
        TwoPhaseSample {
            step: s.steps,
            time: s.time,
            saturation_0: section.saturation(positions, phases, 0),
            flux,
            kr: relative_permeability(flux, &self.fluids, g, self.k),
            max_density_error: s.max_density_error().1,
        }
    }
}

/// Phases for a displacement: phase 0 (invading) in the inlet buffer (the low end of the flow
/// axis), phase 1 everywhere else.
pub fn displacement_phases<const D: usize>(scene: &Scene<D>) -> Vec<u8> {
    let section = Section::of(scene);
    scene.particles.positions[..scene.particles.n_fluid]
        .iter()
        .map(|x| u8::from(x[section.axis] >= section.lo))
        .collect()
}

/// Phases for a steady-state run at saturation `s0` of phase 0 (the wetting phase): the
/// fraction `s0` of the fluid particles nearest the grain surface (capillary equilibrium of a
/// strongly wetting phase: films and small pores first; in a slit, films on both walls).
pub fn wetting_first_phases<const D: usize>(scene: &Scene<D>, s0: Real) -> Vec<u8> {
    let p = &scene.particles;
    let mut order: Vec<usize> = (0..p.n_fluid).collect();
    order.sort_by(|&a, &b| p.surface_distance[a].total_cmp(&p.surface_distance[b]));
    let n0 = (s0 * p.n_fluid as Real).round() as usize;
    let mut phase = vec![1u8; p.n_fluid];
    for &i in &order[..n0] {
        phase[i] = 0;
    }
    phase
}

/// How a displacement ended.
#[derive(Clone, Debug)]
pub struct DisplacementOutcome {
    pub converged: bool,
    /// `on_sample` stopped the run.
    pub interrupted: bool,
    /// First time the invading phase reached the outlet end of the section (s).
    pub breakthrough_time: Option<Real>,
    pub samples: Vec<TwoPhaseSample>,
}

/// Unsteady displacement from the inlet buffer: steady when the section saturation changed
/// less than `tolerance` (absolute) over the last window.
struct Displacement<'a> {
    ctl: &'a TwoPhaseControl,
    /// Where the outlet end of the section begins along the axis (m).
    outlet: Real,
    breakthrough: Option<Real>,
}

impl<const D: usize> Protocol<D, TwoPhase<D>> for Displacement<'_> {
    type Sample = TwoPhaseSample;

    fn sample(&mut self, s: &TwoPhaseSolver<D>) -> TwoPhaseSample {
        let section = &self.ctl.section;
        if self.breakthrough.is_none()
            && (0..s.n_fluid).any(|i| {
                s.model.phases[i] == 0 && {
                    let x = s.positions[i][section.axis];
                    x >= self.outlet && x < section.hi
                }
            })
        {
            self.breakthrough = Some(s.time);
        }
        self.ctl.sample(s)
    }

    fn is_steady(&self, samples: &[TwoPhaseSample], per_window: usize) -> bool {
        saturation_change(samples, per_window).is_some_and(|change| change < self.ctl.tolerance)
    }

    /// The breakthrough time, if the invading phase has broken through.
    fn save(&self) -> Vec<Real> {
        self.breakthrough.into_iter().collect()
    }

    fn restore(&mut self, state: &[Real]) {
        self.breakthrough = state.first().copied();
    }

    /// Inlet reservoir: every fluid particle in the inlet buffer (those the periodic wrap
    /// brings back from the outlet included) becomes invading fluid, so the resident fluid
    /// that leaves through the outlet is produced, not recycled.
    fn after_step(&mut self, s: &mut TwoPhaseSolver<D>) {
        // Positions are wrapped into the domain, so below the section means in the inlet
        // buffer.
        let (axis, lo) = (self.ctl.section.axis, self.ctl.section.lo);
        for (p, x) in s.model.phases.iter_mut().zip(&s.positions) {
            if x[axis] < lo {
                *p = 0;
            }
        }
    }
}

/// What the steady test of a displacement compares with its tolerance: the absolute change
/// of the section saturation over the last window of `per_window` samples; `None` before one
/// whole window.
pub fn saturation_change(samples: &[TwoPhaseSample], per_window: usize) -> Option<Real> {
    let n = samples.len();
    (n > per_window)
        .then(|| (samples[n - 1].saturation_0 - samples[n - 1 - per_window].saturation_0).abs())
}

/// Unsteady displacement from the inlet buffer until the section saturation changes less than
/// `ctl.tolerance` over a window (after at least one window), or `ctl.max_steps`.
/// `on_sample` sees every sample (progress, snapshots, VTK frames). The run starts from
/// `resume` when given (the solver restored to its state) and shows every point it could be
/// resumed from to `on_point`.
pub fn run_displacement_from<const D: usize>(
    s: &mut TwoPhaseSolver<D>,
    ctl: &TwoPhaseControl,
    resume: Option<ResumePoint<TwoPhaseSample>>,
    on_sample: impl FnMut(&TwoPhaseSolver<D>, &TwoPhaseSample) -> ControlFlow<()>,
    on_point: &mut OnResumePoint<'_, D, TwoPhase<D>, TwoPhaseSample>,
) -> Result<DisplacementOutcome, Instability> {
    let mut protocol = Displacement {
        ctl,
        outlet: ctl.section.hi - s.spacing * 2.0,
        breakthrough: None,
    };
    let run: Sampled<TwoPhaseSample> = run_windowed_from(
        s,
        &mut protocol,
        ctl.window,
        ctl.max_steps,
        resume,
        on_sample,
        on_point,
    )?;
    Ok(DisplacementOutcome {
        converged: run.converged,
        interrupted: run.interrupted,
        breakthrough_time: protocol.breakthrough,
        samples: run.samples,
    })
}

/// How a steady-state run ended: the phase fluxes and relative permeabilities averaged over
/// the last window (the flow is steady in the mean; single samples carry particle noise).
#[derive(Clone, Debug)]
pub struct SteadyStateOutcome {
    pub converged: bool,
    /// `on_sample` stopped the run.
    pub interrupted: bool,
    pub flux: [Real; 2],
    pub kr: [Real; 2],
    pub samples: Vec<TwoPhaseSample>,
}

/// Co-current flow at fixed saturation: steady when the window mean of each phase flux
/// changed less than `tolerance` (relative to the total flux) from the window before.
struct SteadyState<'a> {
    ctl: &'a TwoPhaseControl,
}

impl SteadyState<'_> {
    /// Mean phase fluxes over the last window, or what there is of it when the step cap
    /// comes first.
    fn window_flux(samples: &[TwoPhaseSample], per_window: usize) -> [Real; 2] {
        let n = samples.len();
        let w = per_window.min(n - 1);
        [0, 1].map(|a| window_mean(&samples[n - w..n], |x| x.flux[a]))
    }
}

impl<const D: usize> Protocol<D, TwoPhase<D>> for SteadyState<'_> {
    type Sample = TwoPhaseSample;

    fn sample(&mut self, s: &TwoPhaseSolver<D>) -> TwoPhaseSample {
        self.ctl.sample(s)
    }

    fn is_steady(&self, samples: &[TwoPhaseSample], w: usize) -> bool {
        flux_change(samples, w).is_some_and(|change| change < self.ctl.tolerance)
    }
}

/// What the steady test of a steady-state run compares with its tolerance: the larger change
/// of a phase's mean flux between the last window of `per_window` samples and the window
/// before, relative to the total flux; `None` before two whole windows, or while nothing
/// flows. NaN when a flux is not finite (never steady).
pub fn flux_change(samples: &[TwoPhaseSample], per_window: usize) -> Option<Real> {
    let (n, w) = (samples.len(), per_window);
    if n <= 2 * w {
        return None;
    }
    let now = SteadyState::window_flux(samples, w);
    let before = [0, 1].map(|a| window_mean(&samples[n - 2 * w..n - w], |x| x.flux[a]));
    let scale = now[0].abs() + now[1].abs();
    // `max` would drop a NaN; a NaN change must stay one.
    let change = |a: usize| (now[a] - before[a]).abs() / scale;
    (scale > 0.0).then(|| {
        let (c0, c1) = (change(0), change(1));
        if c0.is_nan() || c1.is_nan() {
            Real::NAN
        } else {
            c0.max(c1)
        }
    })
}

/// Co-current flow at fixed saturation until the window mean of each phase flux changes less
/// than `ctl.tolerance` (relative to the total flux) from the window before, or
/// `ctl.max_steps`.
pub fn run_steady_state<const D: usize>(
    s: &mut TwoPhaseSolver<D>,
    ctl: &TwoPhaseControl,
    on_sample: impl FnMut(&TwoPhaseSolver<D>, &TwoPhaseSample) -> ControlFlow<()>,
) -> Result<SteadyStateOutcome, Instability> {
    run_steady_state_from(s, ctl, None, on_sample, &mut |_, _| {
        ControlFlow::Continue(())
    })
}

/// [`run_steady_state`] from `resume` (the solver restored to its state), with every point
/// it could be resumed from shown to `on_point`.
pub fn run_steady_state_from<const D: usize>(
    s: &mut TwoPhaseSolver<D>,
    ctl: &TwoPhaseControl,
    resume: Option<ResumePoint<TwoPhaseSample>>,
    on_sample: impl FnMut(&TwoPhaseSolver<D>, &TwoPhaseSample) -> ControlFlow<()>,
    on_point: &mut OnResumePoint<'_, D, TwoPhase<D>, TwoPhaseSample>,
) -> Result<SteadyStateOutcome, Instability> {
    let mut protocol = SteadyState { ctl };
    let run = run_windowed_from(
        s,
        &mut protocol,
        ctl.window,
        ctl.max_steps,
        resume,
        on_sample,
        on_point,
    )?;
    let flux = SteadyState::window_flux(&run.samples, ctl.window.samples);
    let g = s.params.body_acceleration[ctl.section.axis];
    Ok(SteadyStateOutcome {
        converged: run.converged,
        interrupted: run.interrupted,
        flux,
        kr: relative_permeability(flux, &ctl.fluids, g, ctl.k),
        samples: run.samples,
    })
}
