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
    /// The protocol's own state that later samples depend on (for checkpoints).
    fn save(&self) -> Vec<Real> {
        Vec::new()
    }
    /// Take up a state from [`Protocol::save`].
    fn restore(&mut self, _state: &[Real]) {}
}

/// A sample as a row of numbers, for checkpoints: exact, every value an `f64` (step counts
/// below 2^53 are exact too).
pub trait Row: Sized {
    /// Column names, one per value of [`Row::to_row`].
    const COLUMNS: &'static [&'static str];
    fn to_row(&self) -> Vec<Real>;
    /// The sample of a row of [`Row::COLUMNS`] values.
    fn from_row(row: &[Real]) -> Self;
}

/// A point a windowed run can be resumed from, bit for bit: the solver's state (saved
/// separately), the samples so far and the end of the interval under way. Points come after
/// the steps of an interval (all of them, or those taken before a stop) and the stability
/// check, before the interval's sample.
#[derive(Clone, Debug, PartialEq)]
pub struct ResumePoint<S> {
    /// The samples before the interval under way, the initial state's first.
    pub samples: Vec<S>,
    /// End of the interval under way (s): a resumed run steps on to it, then samples.
    pub target_time: Real,
    /// [`Protocol::save`] before the interval's sample.
    pub protocol: Vec<Real>,
}

/// A [`ResumePoint`] as the run holds it, borrowed: nothing is copied unless a checkpoint
/// is written.
#[derive(Clone, Copy, Debug)]
pub struct PointRef<'a, S> {
    pub samples: &'a [S],
    pub target_time: Real,
    pub protocol: &'a [Real],
}

impl<S: Clone> PointRef<'_, S> {
    pub fn to_owned(&self) -> ResumePoint<S> {
        ResumePoint {
            samples: self.samples.to_vec(),
            target_time: self.target_time,
            protocol: self.protocol.to_vec(),
        }
    }
}

/// What sees a windowed run's resume points; it may break to end the run at once (a
/// checkpoint that could not be written, say).
pub type OnResumePoint<'a, const D: usize, M, S> =
    dyn FnMut(&FlowSolver<D, M>, PointRef<'_, S>) -> ControlFlow<()> + 'a;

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
/// end the run there. The run starts from `resume` when given (the solver restored to the
/// state of that point; no initial sample then) and shows every resume point to `on_point`.
pub fn run_windowed_from<const D: usize, M: Model<D>, P: Protocol<D, M>>(
    s: &mut FlowSolver<D, M>,
    protocol: &mut P,
    window: Window,
    max_steps: usize,
    resume: Option<ResumePoint<P::Sample>>,
    mut on_sample: impl FnMut(&FlowSolver<D, M>, &P::Sample) -> ControlFlow<()>,
    on_point: &mut OnResumePoint<'_, D, M, P::Sample>,
) -> Result<Sampled<P::Sample>, Instability> {
    let interval = window.interval();
    let (mut samples, mut target, mut stop) = match resume {
        Some(point) => {
            protocol.restore(&point.protocol);
            (point.samples, point.target_time, ControlFlow::Continue(()))
        }
        None => {
            let first = protocol.sample(s);
            let stop = on_sample(s, &first);
            (vec![first], s.time + interval, stop)
        }
    };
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
        s.advance_capped(target, max_steps, |s| protocol.after_step(s))?;
        s.check()?;
        let point = PointRef {
            samples: &samples,
            target_time: target,
            protocol: &protocol.save(),
        };
        if on_point(s, point).is_break() {
            return Ok(Sampled {
                converged: false,
                interrupted: true,
                samples,
            });
        }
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
        target = s.time + interval;
    }
}

/// Mean of `value` over `samples`.
pub fn window_mean<S>(samples: &[S], value: impl Fn(&S) -> Real) -> Real {
    samples.iter().map(value).sum::<Real>() / samples.len() as Real
}
