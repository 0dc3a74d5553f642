//! The solvers of a flow run and their control.
//!
//! - Lagrangian WCSPH: [`params`] (what a run is given), [`plan`] (from the user's spec and the
//!   scene to the parameters, one sound-speed rule), [`model`] (single- or two-phase, as a
//!   type), [`integrator`] (the step), [`sampler`] (the windowed run to steady state), and
//!   the protocols on it: [`flow`] (single phase) and [`relperm`] (displacement, steady-state
//!   relative permeability).
//! - Steady Stokes: [`steady`] (particles frozen, the linear system solved by [`krylov`]).

pub mod coarse;
pub mod flow;
pub mod integrator;
pub mod krylov;
pub mod model;
pub mod params;
pub mod plan;
pub mod relperm;
pub mod sampler;
pub mod steady;

/// Which solver computes a single-phase permeability.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FlowSolverKind {
    /// Particles frozen, the steady Stokes system of the SPH discretisation solved directly
    /// (`steady`): creeping flow.
    Steady,
    /// Weakly compressible SPH advanced in time to steady state (`flow`): any Reynolds
    /// number.
    Lagrangian,
}

impl FlowSolverKind {
    /// Pore Reynolds number below which the steady solver is the default: inertia, which
    /// it leaves out, changes k by O(Re^2) there.
    pub const STEADY_MAX_REYNOLDS: f64 = 1.0;

    /// The default for an expected pore Reynolds number.
    pub fn for_reynolds(re: f64) -> Self {
        if re < Self::STEADY_MAX_REYNOLDS {
            Self::Steady
        } else {
            Self::Lagrangian
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Self::Steady => "steady",
            Self::Lagrangian => "lagrangian",
        }
    }
}
