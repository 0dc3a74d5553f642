//! Time integration and run control: single-phase flow to steady state.

pub mod flow;
