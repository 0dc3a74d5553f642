//! The windowed run to steady state that single-phase flow and both relative-permeability
//! protocols share: advance by a fixed interval, check stability, take a sample, and stop
//! when the protocol finds the history steady over its window or at the step cap.

use crate::math::Real;
use crate::solvers::integrator::{FlowSolver, Instability};
use crate::solvers::model::Model;
use std::ops::ControlFlow;

/// The stretch of simulated time a steady-state test looks at, and how often it samples.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Window {
    /// Length (s).
    pub length: Real,
    /// Samples per window.
    pub samples: usize,
}

impl Window {
    /// Samples per window of every run.
    pub const SAMPLES: usize = 10;

    /// A window of `length` seconds.
    pub fn of_length(length: Real) -> Self {
        Self {
            length,
            samples: Self::SAMPLES,
        }
    }

    /// A tenth of the viscous time `l^2 / nu` of pores of size `l` (m) for kinematic
    /// viscosity `nu` (m^2/s).
    pub fn viscous(l: Real, nu: Real) -> Self {
        Self::of_length(0.1 * l * l / nu)
    }

    /// Simulated time between samples (s).
    pub fn interval(&self) -> Real {
        self.length / self.samples as Real
    }
}

/// What a windowed run measures and when its history counts as steady.
pub trait Protocol<const D: usize, M> {
    type Sample;
    /// Measure the current state.
    fn sample(&mut self, s: &FlowSolver<D, M>) -> Self::Sample;
    /// Whether `samples` (oldest first) are steady, with `per_window` samples per window.
    fn is_steady(&self, samples: &[Self::Sample], per_window: usize) -> bool;
    /// Applied after every step (a boundary condition on the phases, say).
    fn after_step(&mut self, _s: &mut FlowSolver<D, M>) {}
}

/// How a windowed run ended.
#[derive(Clone, Debug)]
pub struct Sampled<S> {
    /// Whether the protocol found the history steady (else the step cap came first, or
    /// `on_sample` stopped the run).
    pub converged: bool,
    /// `on_sample` stopped the run before it was steady.
    pub interrupted: bool,
    /// The samples, the initial state's first.
    pub samples: Vec<S>,
}

/// Run `s` under `protocol`, a sample every `window.interval()`, until the samples are steady
/// or `max_steps` steps in all; no steps after the stop. `on_sample` sees each sample after
/// the stability check (for progress and snapshots of the last good state) and may break to
/// end the run there.
pub fn run_windowed<const D: usize, M: Model<D>, P: Protocol<D, M>>(
    s: &mut FlowSolver<D, M>,
    protocol: &mut P,
    window: Window,
    max_steps: usize,
    mut on_sample: impl FnMut(&FlowSolver<D, M>, &P::Sample) -> ControlFlow<()>,
) -> Result<Sampled<P::Sample>, Instability> {
    let interval = window.interval();
    let first = protocol.sample(s);
    let mut stop = on_sample(s, &first);
    let mut samples = vec![first];
    loop {
        // A stop ends the run at its last sample, before any steady test on it (the sample
        // may close a shortened interval).
        if stop.is_break() {
            return Ok(Sampled {
                converged: false,
                interrupted: true,
                samples,
            });
        }
        s.advance_capped(s.time + interval, max_steps, |s| protocol.after_step(s))?;
        s.check()?;
        let sample = protocol.sample(s);
        stop = on_sample(s, &sample);
        samples.push(sample);
        if stop.is_continue() {
            let steady = protocol.is_steady(&samples, window.samples);
            if steady || s.steps >= max_steps {
                return Ok(Sampled {
                    converged: steady,
                    interrupted: false,
                    samples,
                });
            }
        }
    }
}

/// Mean of `value` over `samples`.
pub fn window_mean<S>(samples: &[S], value: impl Fn(&S) -> Real) -> Real {
    samples.iter().map(value).sum::<Real>() / samples.len() as Real
}
