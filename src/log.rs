//! Minimal leveled logging to stderr (`-q` quiet, default info, `-v` debug).

use std::sync::atomic::{AtomicU8, Ordering};

static LEVEL: AtomicU8 = AtomicU8::new(1);

/// 0 quiet (warnings only), 1 info (default), 2 debug.
pub fn set_level(level: u8) {
    LEVEL.store(level, Ordering::Relaxed);
}

pub fn level() -> u8 {
    LEVEL.load(Ordering::Relaxed)
}

#[macro_export]
macro_rules! info {
    ($($t:tt)*) => { if $crate::log::level() >= 1 { eprintln!($($t)*); } };
}

#[macro_export]
macro_rules! debug {
    ($($t:tt)*) => { if $crate::log::level() >= 2 { eprintln!($($t)*); } };
}

#[macro_export]
macro_rules! warn {
    ($($t:tt)*) => { eprintln!("warning: {}", format!($($t)*)); };
}
