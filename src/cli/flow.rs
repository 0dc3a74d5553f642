//! `porekit flow` arguments. Every flag has a config-file key of the same name.

use super::{flags_over_config, positive};
use crate::pipeline::flow::{FlowSettings, SteadySpec};
use crate::solvers::params::{DensityMethod, Sweeps};
use crate::solvers::plan::RunSpec;
use crate::solvers::FlowSolverKind;
use anyhow::{bail, Context};
use clap::Args;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

#[derive(Args, Debug, Default, Clone, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct FlowArgs {
    #[arg(skip)]
    #[serde(skip)]
    pub scene: PathBuf,
    /// Output directory (flow.json, history.csv, state.h5, flow.vtu).
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Drive axis x|y|z, or `all` for the permeability tensor; default: the scene's flow axis.
    #[arg(long)]
    pub axis: Option<String>,
    /// TOML file whose keys are these flags' names.
    #[arg(long)]
    #[serde(skip)]
    pub config: Option<PathBuf>,
    /// `steady` (particles frozen, the steady Stokes system solved directly) or `lagrangian`
    /// (weakly compressible SPH in time); default steady when the expected pore Reynolds
    /// number is below 1.
    #[arg(long)]
    pub solver: Option<String>,
    /// Convergence: for the steady solver the relative residual of the scaled system
    /// (default 1e-4); for the Lagrangian one the relative change of the flow rate over one
    /// window (default 1e-4).
    #[arg(long)]
    pub tolerance: Option<f64>,
    /// Lagrangian step cap; default 2e6.
    #[arg(long)]
    pub max_steps: Option<usize>,
    /// Steady solver: cap on operator applications; default 20000.
    #[arg(long)]
    pub max_iterations: Option<usize>,
    /// Steady solver: GMRES restart length (memory: restart + 1 vectors of (dim + 1)
    /// values per fluid particle; BiCGSTAB instead beyond 1 GiB); default 150.
    #[arg(long)]
    pub restart: Option<usize>,
    /// Fluid density (kg/m^3); default 1000 (water).
    #[arg(long)]
    pub density: Option<f64>,
    /// Dynamic viscosity (Pa s); default 1e-3 (water).
    #[arg(long)]
    pub viscosity: Option<f64>,
    /// Body acceleration along the axis (m/s^2); default: chosen for a pore Reynolds number of 0.01.
    #[arg(long)]
    pub acceleration: Option<f64>,
    /// Target pore Reynolds number for the automatic drive; default 0.01.
    #[arg(long)]
    pub reynolds: Option<f64>,
    /// Sound speed (m/s); default from Morris et al.'s rules.
    #[arg(long)]
    pub sound_speed: Option<f64>,
    /// Background pressure as a fraction of rho c^2; default 0.05 above Re 1, else 0.
    #[arg(long)]
    pub background_pressure: Option<f64>,
    /// Number density by `continuity` (default) or `summation`.
    #[arg(long)]
    pub density_method: Option<String>,
    /// Sweeps over the pairs per step: 1 (density lagged half a step) or 2; default 1 where
    /// stable (cell Reynolds number c h / nu <= 2.5), else 2.
    #[arg(long)]
    pub sweeps: Option<u32>,
    /// Particle-shifting coefficient (0 disables; 0.5 slows the long-run drift on curved walls); default 0.
    #[arg(long)]
    pub shifting: Option<f64>,
    /// Write the final velocity field as flow.vtu (flow-<axis>.vtu with --axis all).
    #[arg(long)]
    #[serde(default)]
    pub vtk: bool,
    /// Steady solver: continue from the checkpoint in the output directory
    /// (`checkpoint.h5`, written every --checkpoint-every seconds and on SIGINT/SIGTERM);
    /// with GMRES the result is the uninterrupted run's, bit for bit.
    #[arg(long)]
    #[serde(default)]
    pub resume: bool,
    /// Steady solver: wall seconds between checkpoints (0: at every GMRES restart); default 300.
    #[arg(long)]
    pub checkpoint_every: Option<f64>,
}

impl FlowArgs {
    pub fn resolve(&self) -> anyhow::Result<FlowSettings> {
        let a = flags_over_config(self, self.config.as_deref())?;
        let output = a
            .output
            .clone()
            .context("no output directory: give -o DIR")?;
        let mut spec = RunSpec::default();
        if let Some(v) = positive("density", a.density)? {
            spec.density = v;
        }
        if let Some(v) = positive("viscosity", a.viscosity)? {
            spec.viscosity = v;
        }
        spec.acceleration = positive("acceleration", a.acceleration)?;
        if let Some(v) = positive("reynolds", a.reynolds)? {
            spec.target_reynolds = v;
        }
        spec.sound_speed = positive("sound-speed", a.sound_speed)?;
        if let Some(v) = a.background_pressure {
            if !(0.0..=1.0).contains(&v) {
                bail!("--background-pressure must lie in [0, 1] (a fraction of rho c^2), got {v}");
            }
            spec.background_pressure_ratio = Some(v);
        }
        let mut steady = SteadySpec::default();
        if let Some(t) = a.tolerance {
            if !(t > 0.0 && t < 1.0) {
                bail!("--tolerance must lie in (0, 1), got {t}");
            }
            spec.tolerance = t;
            steady.tolerance = t;
        }
        if let Some(m) = a.max_iterations {
            if m == 0 {
                bail!("--max-iterations must be at least 1, got {m}");
            }
            steady.max_iterations = m;
        }
        if let Some(r) = a.restart {
            if !(1..=10_000).contains(&r) {
                bail!("--restart must lie in 1..=10000, got {r}");
            }
            steady.restart = r;
        }
        let solver = match a.solver.as_deref() {
            None => None,
            Some("steady") => Some(FlowSolverKind::Steady),
            Some("lagrangian") => Some(FlowSolverKind::Lagrangian),
            Some(other) => bail!("--solver must be steady or lagrangian, got {other:?}"),
        };
        if let Some(m) = a.max_steps {
            if m == 0 {
                bail!("--max-steps must be at least 1, got {m}");
            }
            spec.max_steps = m;
        }
        spec.density_method = match a.density_method.as_deref() {
            None | Some("continuity") => DensityMethod::Continuity,
            Some("summation") => DensityMethod::Summation,
            Some(other) => bail!("--density-method must be continuity or summation, got {other:?}"),
        };
        spec.sweeps = match a.sweeps {
            None => None,
            Some(1) => Some(Sweeps::One),
            Some(2) => Some(Sweeps::Two),
            Some(other) => bail!("--sweeps must be 1 or 2, got {other}"),
        };
        if let Some(b) = a.shifting {
            if !(0.0..=1.0).contains(&b) {
                bail!("--shifting must lie in [0, 1], got {b}");
            }
            spec.shifting = b;
        }
        let checkpoint_every = a.checkpoint_every.unwrap_or(300.0);
        if !(checkpoint_every.is_finite() && checkpoint_every >= 0.0) {
            bail!("--checkpoint-every must be a number of seconds >= 0, got {checkpoint_every}");
        }
        Ok(FlowSettings {
            scene: self.scene.clone(),
            output,
            axis: a.axis.clone(),
            spec,
            solver,
            steady,
            vtk: a.vtk,
            resume: a.resume,
            checkpoint_every,
        })
    }
}
