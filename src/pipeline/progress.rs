//! Progress of a solver run on stderr, one helper for every solver: on a terminal an
//! indicatif bar (how far the run has come, its stop test's measure against the tolerance,
//! an ETA); elsewhere a plain line every few seconds. Nothing goes to stdout, which carries
//! only the result line (`pipeline::summary`).
//!
//! Progress is logged under the target [`TARGET`] at level info: `-q` hides it with the
//! other info lines, and `RUST_LOG=porekit::progress=off` hides it alone. While a bar is on
//! screen, log lines are written with the bar suspended ([`suspend`], used by `crate::log`),
//! so neither tears the other.

use crate::math::Real;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::fmt;
use std::io::IsTerminal;
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// The log target of progress lines.
pub const TARGET: &str = "porekit::progress";

/// Environment variable: seconds between the progress lines when stderr is not a terminal.
pub const EVERY_VAR: &str = "POREKIT_PROGRESS_EVERY";

/// Seconds between progress lines when [`EVERY_VAR`] is not set.
pub const DEFAULT_EVERY_S: Real = 5.0;

/// Positions of a residual bar (the bar's length).
const RESIDUAL_STEPS: u64 = 1000;

/// The bar on screen, for [`suspend`]; one at a time.
static ACTIVE: Mutex<Option<ProgressBar>> = Mutex::new(None);

/// Run `f` (a write to stderr) with the bar on screen, if any, cleared and redrawn after.
pub fn suspend<R>(f: impl FnOnce() -> R) -> R {
    let bar = ACTIVE.lock().ok().and_then(|active| active.clone());
    match bar {
        Some(bar) => bar.suspend(f),
        None => f(),
    }
}

/// What a run's stop test compares with its tolerance: the run is done when `value` falls
/// below `tolerance`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Measure {
    /// Short name on the bar and the lines (`dk/k`, `dS`, `dq/q`, `residual`).
    pub name: &'static str,
    /// `None` until the run has the samples the test needs.
    pub value: Option<Real>,
    pub tolerance: Real,
}

impl fmt::Display for Measure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.value {
            Some(v) => write!(f, "{} {v:.2e} / {:.1e}", self.name, self.tolerance),
            None => write!(f, "{} -- / {:.1e}", self.name, self.tolerance),
        }
    }
}

/// A run's stop test as [`History`] shows it: the measure's name (`dk/k`, `dS`, `dq/q`) and
/// its value on the samples with the given number of samples a window (`None` before the
/// test has the samples it needs).
pub type StopMeasure<S> = (&'static str, fn(&[S], usize) -> Option<Real>);

/// The samples of a time-stepping run with the run's progress: [`History::record`] adds a
/// sample and shows the stop test on the samples so far.
pub struct History<S> {
    pub samples: Vec<S>,
    progress: RunProgress,
    measure: StopMeasure<S>,
    /// Samples per window, as the measure takes them.
    per_window: usize,
    tolerance: Real,
}

impl<S: Clone> History<S> {
    /// `samples` (those before a resume point, or none) shown on `progress`, with the stop
    /// test `measure` of `per_window` samples a window against `tolerance`.
    pub fn new(
        samples: Vec<S>,
        progress: RunProgress,
        measure: StopMeasure<S>,
        per_window: usize,
        tolerance: Real,
    ) -> Self {
        Self {
            samples,
            progress,
            measure,
            per_window,
            tolerance,
        }
    }

    /// Add `sample`, taken at step `step`, and show the stop test on the samples so far;
    /// `detail` as in [`RunProgress::update`].
    pub fn record(&mut self, step: usize, sample: &S, detail: impl FnOnce() -> String) {
        self.samples.push(sample.clone());
        let (name, change) = self.measure;
        let measure = Measure {
            name,
            value: change(&self.samples, self.per_window),
            tolerance: self.tolerance,
        };
        self.progress.update(step, measure, detail);
    }

    /// The samples, with the progress cleared.
    pub fn finish(self) -> Vec<S> {
        self.samples
    }
}

/// What the bar's position counts.
#[derive(Clone, Copy, Debug)]
enum Scale {
    /// Time steps against the step cap.
    Steps,
    /// The measure on its way down to the tolerance, on a log scale (a residual that starts
    /// near 1).
    Residual,
}

impl Scale {
    fn unit(self) -> &'static str {
        match self {
            Scale::Steps => "step",
            Scale::Residual => "iteration",
        }
    }
}

/// Plain lines every `every`, for a stderr that is not a terminal.
struct Lines {
    every: Duration,
    last: Instant,
}

/// The progress of one run (one solve, one axis, one saturation point); cleared when
/// dropped.
pub struct RunProgress {
    scale: Scale,
    /// Before each line and on the bar: which run this is (`S_w = 0.4: `), or empty.
    prefix: String,
    bar: Option<ProgressBar>,
    lines: Option<Lines>,
}

impl RunProgress {
    /// A time-stepping run at step `done` (a resumed run's first step) of at most `cap`.
    pub fn steps(prefix: impl Into<String>, done: usize, cap: usize) -> Self {
        Self::new(Scale::Steps, prefix.into(), done as u64, cap as u64)
    }

    /// An iterative solve whose measure (a relative residual) goes down to its tolerance.
    pub fn residual(prefix: impl Into<String>) -> Self {
        Self::new(Scale::Residual, prefix.into(), 0, RESIDUAL_STEPS)
    }

    fn new(scale: Scale, prefix: String, done: u64, len: u64) -> Self {
        let shown = log::log_enabled!(target: TARGET, log::Level::Info);
        let (mut bar, mut lines) = (None, None);
        if shown && std::io::stderr().is_terminal() {
            let template = match scale {
                Scale::Steps => {
                    "  {prefix}[{bar:24}] {pos}/{len} steps  {msg}  {elapsed_precise}, --max-steps in {eta}"
                }
                Scale::Residual => "  {prefix}[{bar:24}] {msg}  {elapsed_precise}, eta {eta}",
            };
            let b = ProgressBar::with_draw_target(Some(len), ProgressDrawTarget::stderr())
                .with_style(
                    ProgressStyle::with_template(template)
                        .expect("valid template")
                        .progress_chars("=> "),
                )
                .with_prefix(prefix.clone());
            b.set_position(done.min(len));
            b.reset_eta();
            if let Ok(mut active) = ACTIVE.lock() {
                *active = Some(b.clone());
            }
            bar = Some(b);
        } else if shown {
            lines = Some(Lines {
                every: Duration::try_from_secs_f64(line_interval()).unwrap_or(Duration::MAX),
                last: Instant::now(),
            });
        }
        Self {
            scale,
            prefix,
            bar,
            lines,
        }
    }

    /// The run at step or iteration `count` with its stop test at `measure`; `detail` (the
    /// run's current values) is formatted only when it is shown.
    pub fn update(&mut self, count: usize, measure: Measure, detail: impl FnOnce() -> String) {
        let detail = || {
            let text = detail();
            if text.is_empty() {
                text
            } else {
                format!("  {text}")
            }
        };
        if let Some(bar) = &self.bar {
            let position = match self.scale {
                Scale::Steps => count as u64,
                Scale::Residual => {
                    let done = measure.value.map_or(0.0, |r| {
                        r.max(Real::MIN_POSITIVE).ln() / measure.tolerance.ln()
                    });
                    (RESIDUAL_STEPS as Real * done.clamp(0.0, 1.0)) as u64
                }
            };
            bar.set_position(position);
            bar.set_message(match self.scale {
                Scale::Steps => format!("{measure}{}", detail()),
                Scale::Residual => format!("iteration {count:>6}  {measure}{}", detail()),
            });
        } else if let Some(lines) = &mut self.lines {
            if lines.last.elapsed() >= lines.every {
                lines.last = Instant::now();
                log::info!(
                    target: TARGET,
                    "  {}{} {count:>8}  {measure}{}",
                    self.prefix,
                    self.scale.unit(),
                    detail()
                );
            }
        }
    }
}

impl Drop for RunProgress {
    fn drop(&mut self) {
        if let Some(bar) = self.bar.take() {
            if let Ok(mut active) = ACTIVE.lock() {
                *active = None;
            }
            bar.finish_and_clear();
        }
    }
}

/// Seconds between progress lines: [`EVERY_VAR`] when it holds a number >= 0, else
/// [`DEFAULT_EVERY_S`] (with a warning for a value that is not such a number).
fn line_interval() -> Real {
    let Ok(text) = std::env::var(EVERY_VAR) else {
        return DEFAULT_EVERY_S;
    };
    match text.trim().parse::<Real>() {
        Ok(s) if s.is_finite() && s >= 0.0 => s,
        _ => {
            log::warn!(
                "{EVERY_VAR}={text:?} is not a number of seconds >= 0: a progress line every {DEFAULT_EVERY_S} s"
            );
            DEFAULT_EVERY_S
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Measure;

    #[test]
    fn measure_shows_value_and_tolerance() {
        let m = Measure {
            name: "dk/k",
            value: Some(3.25e-3),
            tolerance: 1e-4,
        };
        assert_eq!(m.to_string(), "dk/k 3.25e-3 / 1.0e-4");
        let none = Measure { value: None, ..m };
        assert_eq!(none.to_string(), "dk/k -- / 1.0e-4");
    }
}
