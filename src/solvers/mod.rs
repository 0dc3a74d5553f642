//! Time integration and run control: single-phase flow to steady state, two-phase
//! displacement and steady-state relative permeability.

pub mod flow;
pub mod relperm;
