//! Single-phase flow to steady state: the sample of the run history and the stopping rule on
//! the Darcy velocity.

use crate::math::Real;
use crate::solvers::integrator::{FlowSolver, Instability};
use crate::solvers::model::SinglePhase;
use crate::solvers::plan::SteadyControl;
use crate::solvers::sampler::{
    run_windowed_from, window_mean, OnResumePoint, Protocol, ResumePoint, Row, Sampled,
};
use std::ops::ControlFlow;

/// One row of the run history.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Sample {
    pub step: usize,
    pub time: Real,
    /// Darcy velocity along the flow axis (m/s).
    pub darcy_velocity: Real,
    pub kinetic_energy: Real,
    pub max_density_error: Real,
}

impl Row for Sample {
    const COLUMNS: &'static [&'static str] = &[
        "step",
        "time",
        "darcy_velocity",
        "kinetic_energy",
        "max_density_error",
    ];

    fn to_row(&self) -> Vec<Real> {
        vec![
            self.step as Real,
            self.time,
            self.darcy_velocity,
            self.kinetic_energy,
            self.max_density_error,
        ]
    }

    fn from_row(row: &[Real]) -> Self {
        Self {
            step: row[0] as usize,
            time: row[1],
            darcy_velocity: row[2],
            kinetic_energy: row[3],
            max_density_error: row[4],
        }
    }
}

/// Steady when the mean Darcy velocity of the last window differs from that of the window
/// before by less than the tolerance (relative): averaging ignores sample noise, and
/// comparing whole windows does not stop at a turning point the way an end-to-end difference
/// of two samples can.
struct DarcyVelocity {
    axis: usize,
    tolerance: Real,
}

impl<const D: usize> Protocol<D, SinglePhase> for DarcyVelocity {
    type Sample = Sample;

    fn sample(&mut self, s: &FlowSolver<D>) -> Sample {
        Sample {
            step: s.steps,
            time: s.time,
            darcy_velocity: s.darcy_velocity()[self.axis],
            kinetic_energy: s.kinetic_energy(),
            max_density_error: s.max_density_error().1,
        }
    }

    fn is_steady(&self, samples: &[Sample], w: usize) -> bool {
        darcy_velocity_change(samples, w).is_some_and(|change| change < self.tolerance)
    }
}

/// What the steady-state test of single-phase flow compares with its tolerance:
/// `|now - before| / |now|` of the mean Darcy velocity (so of k) over the last window of
/// `per_window` samples and the window before; `None` before two whole windows, or while the
/// flow rate is zero.
pub fn darcy_velocity_change(samples: &[Sample], per_window: usize) -> Option<Real> {
    let (n, w) = (samples.len(), per_window);
    if n <= 2 * w {
        return None;
    }
    let mean = |s: &[Sample]| window_mean(s, |x| x.darcy_velocity);
    let now = mean(&samples[n - w..]);
    let before = mean(&samples[n - 2 * w..n - w]);
    (now != 0.0).then(|| ((now - before) / now).abs())
}

impl<const D: usize> FlowSolver<D> {
    /// Run until the Darcy velocity changes less than `ctl.tolerance` (relative) over a
    /// window, or `ctl.max_steps`. `on_sample` sees each checked sample (for progress and
    /// snapshots of the last good state) and may break to end the run. Stops at steady
    /// state: no steps after it.
    pub fn run_to_steady(
        &mut self,
        ctl: &SteadyControl,
        on_sample: impl FnMut(&Self, &Sample) -> ControlFlow<()>,
    ) -> Result<Sampled<Sample>, Instability> {
        self.run_to_steady_from(ctl, None, on_sample, &mut |_, _| ControlFlow::Continue(()))
    }

    /// [`FlowSolver::run_to_steady`] from `resume` (the solver restored to its state), with
    /// every point it could be resumed from shown to `on_point`.
    pub fn run_to_steady_from(
        &mut self,
        ctl: &SteadyControl,
        resume: Option<ResumePoint<Sample>>,
        on_sample: impl FnMut(&Self, &Sample) -> ControlFlow<()>,
        on_point: &mut OnResumePoint<'_, D, SinglePhase, Sample>,
    ) -> Result<Sampled<Sample>, Instability> {
        let mut protocol = DarcyVelocity {
            axis: ctl.axis,
            tolerance: ctl.tolerance,
        };
        run_windowed_from(
            self,
            &mut protocol,
            ctl.window,
            ctl.max_steps,
            resume,
            on_sample,
            on_point,
        )
    }
}
