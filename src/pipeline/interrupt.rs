//! SIGINT and SIGTERM as a request to stop. Long runs poll [`requested`] at iteration or
//! sample boundaries, write their state and results marked `interrupted`, and end with
//! [`Interrupted`] (exit 130 or 143). A second signal of either kind ends the process at
//! once with the same code, for a run that does not reach a boundary soon.

use signal_hook::consts::{SIGINT, SIGTERM};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, OnceLock};

/// A stop signal.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Signal {
    Interrupt,
    Terminate,
}

impl Signal {
    /// The shell's exit code for death by this signal: 128 + its number.
    pub fn exit_code(self) -> u8 {
        match self {
            Signal::Interrupt => 130,
            Signal::Terminate => 143,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Signal::Interrupt => "SIGINT",
            Signal::Terminate => "SIGTERM",
        }
    }
}

/// The run stopped on a signal after writing its state; maps to exit code 130 or 143.
#[derive(Debug, thiserror::Error)]
#[error("interrupted by {}: {message}", .signal.name())]
pub struct Interrupted {
    pub signal: Signal,
    /// What was written and how to go on.
    pub message: String,
}

struct Flags {
    /// The signal number received first (0: none).
    received: Arc<AtomicUsize>,
    any: Arc<AtomicBool>,
}

static FLAGS: OnceLock<Option<Flags>> = OnceLock::new();

/// Register the handlers (once per process; later calls do nothing). Without them a signal
/// kills the process as usual.
pub fn install() {
    FLAGS.get_or_init(|| {
        let received = Arc::new(AtomicUsize::new(0));
        let any = Arc::new(AtomicBool::new(false));
        for (signal, code) in [(SIGINT, 130), (SIGTERM, 143)] {
            // The exit on a second signal is registered first, so it sees the flag as it
            // stood before this signal set it.
            signal_hook::flag::register_conditional_shutdown(signal, code, any.clone()).ok()?;
            signal_hook::flag::register(signal, any.clone()).ok()?;
            signal_hook::flag::register_usize(signal, received.clone(), signal as usize).ok()?;
        }
        Some(Flags { received, any })
    });
}

/// A flag that is set when a stop signal arrives (`None` before [`install`]), for loops
/// that poll more often than they report.
pub fn flag() -> Option<Arc<AtomicBool>> {
    Some(FLAGS.get()?.as_ref()?.any.clone())
}

/// The stop signal received so far, if any.
pub fn requested() -> Option<Signal> {
    let flags = FLAGS.get()?.as_ref()?;
    if !flags.any.load(Ordering::Relaxed) {
        return None;
    }
    match flags.received.load(Ordering::Relaxed) as i32 {
        SIGTERM => Some(Signal::Terminate),
        _ => Some(Signal::Interrupt),
    }
}
