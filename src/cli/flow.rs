//! `porekit flow` arguments. Every flag has a config-file key of the same name.

use super::choices::{DensityMethodArg, DriveAxis, SolverArg};
use super::{
    checkpoint_every, flags_over_config, fluid_help, positive, ConfigArgs, Origin, RunControl,
};
use crate::pipeline::flow::{FlowSettings, SteadySpec};
use crate::solvers::params::{DensityMethod, Sweeps};
use crate::solvers::plan::{RunSpec, MAX_TRANSPORT_VELOCITY};
use crate::solvers::FlowSolverKind;
use crate::units::Units;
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
    /// Drive axis, or every periodic axis for the permeability tensor. Default: the scene's
    /// flow axis.
    #[arg(long, value_enum, ignore_case = true)]
    pub axis: Option<DriveAxis>,
    /// TOML file whose keys are these flags' names.
    #[arg(long)]
    #[serde(skip)]
    pub config: Option<PathBuf>,
    /// Flow solver. Default: steady when the expected pore Reynolds number is below 1, else
    /// lagrangian.
    #[arg(long, value_enum, ignore_case = true)]
    pub solver: Option<SolverArg>,
    /// Convergence: for the steady solver the relative residual of the scaled system, for
    /// the Lagrangian one the relative change of the flow rate over one window. Default:
    /// 0.001 steady (k within about 0.1 % of its converged value), 0.0001 Lagrangian.
    #[arg(long, value_name = "T")]
    pub tolerance: Option<f64>,
    /// Lagrangian solver: step cap [default: 2000000]
    #[arg(long, value_name = "N")]
    pub max_steps: Option<usize>,
    /// Steady solver: cap on operator applications [default: 20000]
    #[arg(long, value_name = "N")]
    pub max_iterations: Option<usize>,
    /// Steady solver: GMRES restart length (memory: restart + 1 single-precision vectors of
    /// (dim + 1) values per fluid particle; BiCGSTAB instead when all vectors pass 2 GiB)
    /// [default: 30]
    #[arg(long, value_name = "N")]
    pub restart: Option<usize>,
    /// Steady solver: pressure stabilisation alpha (div v = alpha dx^2/mu lap p; 0: none).
    /// It damps the pressure checkerboards the SPH gradient does not see, and raises k as
    /// sqrt(alpha) on rock images (+1 to +3 % at the default) [default: 0.001]
    #[arg(long, value_name = "ALPHA")]
    pub stabilisation: Option<f64>,
    /// Steady solver: corrections of earlier GMRES cycles searched again in each cycle
    /// (loose GMRES; 0: plain restarted GMRES; 3 vectors each) [default: 3]
    #[arg(long, value_name = "K")]
    pub augment: Option<usize>,
    /// Steady solver: edge, in lattice spacings, of the aggregates of the Darcy-scale
    /// pressure correction, which carries pressure across the domain so that the
    /// iterations do not grow with its size (0: none) [default: 8]
    #[arg(long, value_name = "N")]
    pub coarse_block: Option<usize>,
    #[arg(long, value_name = "KG_M3", help = fluid_help::density())]
    pub density: Option<f64>,
    #[arg(long, value_name = "PA_S", help = fluid_help::viscosity())]
    pub viscosity: Option<f64>,
    /// Body acceleration along the axis (m/s^2). Default: chosen for the pore Reynolds
    /// number --reynolds.
    #[arg(long, value_name = "M_S2")]
    pub acceleration: Option<f64>,
    /// Target pore Reynolds number for the automatic drive [default: 0.01]
    #[arg(long, value_name = "RE")]
    pub reynolds: Option<f64>,
    /// Sound speed (m/s). Default: from Morris et al.'s rules.
    #[arg(long, value_name = "M_S")]
    pub sound_speed: Option<f64>,
    /// Background pressure of the equation of state as a fraction of rho c^2, in [0, 1].
    /// Default: 0 with the transport velocity; without it 0.05 above pore Reynolds number 1,
    /// else 0.
    #[arg(long, value_name = "FRACTION")]
    pub background_pressure: Option<f64>,
    /// Lagrangian solver: how the number density is computed [default: continuity]
    #[arg(long, value_enum, ignore_case = true)]
    pub density_method: Option<DensityMethodArg>,
    /// Lagrangian solver: sweeps over the pairs per step, 1 (density lagged half a step) or
    /// 2. Default: 1 where stable (cell Reynolds number c h / nu <= 2.5), else 2.
    #[arg(long, value_name = "1|2")]
    pub sweeps: Option<u32>,
    /// Lagrangian solver: particle-shifting coefficient in [0, 1] (0 disables)
    /// [default: 0]
    #[arg(long, value_name = "C")]
    pub shifting: Option<f64>,
    /// Lagrangian solver: background pressure of the transport velocity (Adami, Hu & Adams
    /// 2013) as a fraction of rho c^2, in [0, 10]. The particles drift with the flow velocity
    /// plus a shift towards a uniform arrangement, and the mean density is held at its rest
    /// value, so long runs stay on their plateau (docs/steady-stokes.md); 0: off, the particles
    /// drift with the flow velocity [default: 0.1]
    #[arg(long, value_name = "FRACTION")]
    pub transport_velocity: Option<f64>,
    /// Write the final velocity field as flow.vtu (flow-<axis>.vtu with --axis all).
    #[arg(long)]
    #[serde(default)]
    pub vtk: bool,
    /// Continue from the checkpoint in the output directory (`checkpoint.h5`, written every
    /// --checkpoint-every seconds and on SIGINT/SIGTERM); the result is the uninterrupted
    /// run's, bit for bit (steady solver: with GMRES). A checkpoint of another solver, scene,
    /// axis or setting is refused.
    #[arg(long)]
    #[serde(default)]
    pub resume: bool,
    /// Wall seconds between checkpoints (0: at every GMRES restart, or every sample of the
    /// Lagrangian solver) [default: 300]
    #[arg(long, value_name = "SECONDS")]
    pub checkpoint_every: Option<f64>,
    #[command(flatten)]
    #[serde(skip)]
    pub run: RunControl,
}

impl ConfigArgs for FlowArgs {
    fn move_renamed(&mut self, _: &Origin) -> anyhow::Result<()> {
        Ok(())
    }

    fn run_control(&mut self) -> Option<&mut RunControl> {
        Some(&mut self.run)
    }
}

impl FlowArgs {
    pub fn resolve(&self) -> anyhow::Result<FlowSettings> {
        let a = flags_over_config(self, self.config.as_deref())?;
        let output = a
            .output
            .clone()
            .context("no output directory: give -o DIR")?;
        let mut spec = RunSpec::default();
        // Water in SI scenes, the reduced fluid in reduced-unit ones.
        let fluid = || Units::of_scene_file(&self.scene).default_fluids().single;
        spec.density = positive("density", a.density)?.unwrap_or_else(|| fluid().density);
        spec.viscosity = positive("viscosity", a.viscosity)?.unwrap_or_else(|| fluid().viscosity);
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
        if let Some(alpha) = a.stabilisation {
            if !(0.0..=1.0).contains(&alpha) {
                bail!("--stabilisation must lie in [0, 1], got {alpha}");
            }
            steady.stabilisation = alpha;
        }
        if let Some(b) = a.coarse_block {
            if b == 1 || b > 1000 {
                bail!("--coarse-block must be 0 (none) or lie in 2..=1000, got {b}");
            }
            steady.coarse_block = b;
        }
        if let Some(k) = a.augment {
            if k > 100 {
                bail!("--augment must lie in 0..=100, got {k}");
            }
            steady.augment = k;
        }
        let solver = a.solver.map(FlowSolverKind::from);
        if let Some(m) = a.max_steps {
            if m == 0 {
                bail!("--max-steps must be at least 1, got {m}");
            }
            spec.max_steps = m;
        }
        spec.density_method = a
            .density_method
            .map_or(DensityMethod::Continuity, DensityMethod::from);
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
        if let Some(t) = a.transport_velocity {
            if !(0.0..=MAX_TRANSPORT_VELOCITY).contains(&t) {
                bail!("--transport-velocity must lie in [0, {MAX_TRANSPORT_VELOCITY}] (the background pressure of the transport velocity as a fraction of rho c^2; 0: off), got {t}");
            }
            spec.transport_velocity = t;
        }
        let checkpoint_every = checkpoint_every(a.checkpoint_every)?;
        Ok(FlowSettings {
            scene: self.scene.clone(),
            output,
            axis: a.axis.map(String::from),
            spec,
            solver,
            steady,
            vtk: a.vtk,
            resume: a.resume,
            force: a.run.force,
            max_memory: a.run.max_memory_bytes()?,
            checkpoint_every,
        })
    }
}
