//! `porekit relperm` arguments. Every flag has a config-file key of the same name.

use super::choices::ProcessArg;
use super::{
    checkpoint_every, flags_over_config, fluid_help, positive, rename, ConfigArgs, Origin,
    RunControl,
};
use crate::physics::pairforce::DEFAULT_PAIR_CUTOFF;
use crate::physics::Fluid;
use crate::pipeline::relperm::{Process, RelpermSettings};
use crate::units::Units;
use anyhow::{bail, Context};
use clap::Args;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

#[derive(Args, Debug, Default, Clone, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct RelpermArgs {
    #[arg(skip)]
    #[serde(skip)]
    pub scene: PathBuf,
    /// Output directory (relperm.json, relperm.csv, kr.png/svg, recovery.png/svg, state.h5).
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// The experiment (required, on the command line or in the config file).
    #[arg(long, value_enum, ignore_case = true)]
    pub process: Option<ProcessArg>,
    /// Static contact angle (deg), through the invading fluid (through the wetting fluid for
    /// steady-state). Default: 130 for drainage, 50 for imbibition and steady-state.
    #[arg(long, value_name = "DEG")]
    pub contact_angle: Option<f64>,
    /// Steady-state: wetting saturations, comma-separated, each in (0, 1)
    /// [default: 0.2,0.4,0.6,0.8]
    #[arg(long, value_name = "S1,S2,...")]
    pub saturations: Option<String>,
    /// TOML file whose keys are these flags' names.
    #[arg(long)]
    #[serde(skip)]
    pub config: Option<PathBuf>,
    #[arg(long, value_name = "N_PER_M", help = fluid_help::interfacial_tension())]
    pub interfacial_tension: Option<f64>,
    /// Old name of --interfacial-tension.
    #[arg(long, value_name = "N_PER_M", hide = true)]
    pub sigma: Option<f64>,
    #[arg(long, value_name = "KG_M3", help = fluid_help::wetting_density())]
    pub wetting_density: Option<f64>,
    #[arg(long, value_name = "PA_S", help = fluid_help::wetting_viscosity())]
    pub wetting_viscosity: Option<f64>,
    #[arg(long, value_name = "KG_M3", help = fluid_help::nonwetting_density())]
    pub nonwetting_density: Option<f64>,
    #[arg(long, value_name = "PA_S", help = fluid_help::nonwetting_viscosity())]
    pub nonwetting_viscosity: Option<f64>,
    /// Body acceleration along the flow axis (m/s^2). Default: from --capillary-number.
    #[arg(long, value_name = "M_S2")]
    pub acceleration: Option<f64>,
    /// Capillary number mu U / sigma of the invading fluid for the automatic drive
    /// [default: 0.01]
    #[arg(long, value_name = "CA")]
    pub capillary_number: Option<f64>,
    /// Single-phase permeability of the scene (m^2; length^2 in a reduced-unit scene), e.g.
    /// from `porekit flow`. Default: measured first.
    #[arg(long, value_name = "M2")]
    pub permeability: Option<f64>,
    /// Displacement: saturation change per window that counts as steady; steady-state:
    /// relative change of the phase fluxes [default: 0.001]
    #[arg(long, value_name = "T")]
    pub tolerance: Option<f64>,
    /// Step cap (per saturation for steady-state) [default: 2000000]
    #[arg(long, value_name = "N")]
    pub max_steps: Option<usize>,
    /// Pair-force cutoff in particle spacings, at least 2 [default: 5]
    #[arg(long, value_name = "SPACINGS")]
    pub pair_cutoff: Option<f64>,
    /// Write the fields (phase, velocity, pressure, number density) as a .pvd series
    /// (series.pvd, series/*.vtu): displacements over time, steady-state one frame per
    /// saturation.
    #[arg(long)]
    #[serde(default)]
    pub vtk: bool,
    /// Displacements with --vtk: a frame every N samples (N >= 1) [default: 20]
    #[arg(long, value_name = "N")]
    pub frame_every: Option<usize>,
    /// Draw kr on a log axis (whole decades) in kr.svg/kr.png instead of linear 0-1.
    #[arg(long)]
    #[serde(default)]
    pub kr_log: bool,
    /// Continue from the checkpoint in the output directory (`checkpoint.h5`, written every
    /// --checkpoint-every seconds and on SIGINT/SIGTERM); the result is the uninterrupted
    /// run's, bit for bit. A checkpoint of another process, scene or setting is refused.
    #[arg(long)]
    #[serde(default)]
    pub resume: bool,
    /// Wall seconds between checkpoints (0: at every sample) [default: 300]
    #[arg(long, value_name = "SECONDS")]
    pub checkpoint_every: Option<f64>,
    #[command(flatten)]
    #[serde(skip)]
    pub run: RunControl,
}

impl ConfigArgs for RelpermArgs {
    fn move_renamed(&mut self, origin: &Origin) -> anyhow::Result<()> {
        rename(
            origin,
            ("--sigma", &mut self.sigma),
            ("--interfacial-tension", &mut self.interfacial_tension),
        )
    }

    fn run_control(&mut self) -> Option<&mut RunControl> {
        Some(&mut self.run)
    }
}

impl RelpermArgs {
    pub fn resolve(&self) -> anyhow::Result<RelpermSettings> {
        let a = flags_over_config(self, self.config.as_deref())?;
        let output = a
            .output
            .clone()
            .context("no output directory: give -o DIR")?;
        let process = match a.process {
            Some(p) => Process::from(p),
            None => bail!("no process: give --process drainage|imbibition|steady-state"),
        };
        let or_default = |flag: &str, v: Option<f64>, default: f64| -> anyhow::Result<f64> {
            Ok(positive(flag, v)?.unwrap_or(default))
        };
        let theta = match a.contact_angle {
            Some(t) if !(0.0..=180.0).contains(&t) => {
                bail!("--contact-angle must lie in [0, 180] degrees, got {t}")
            }
            Some(t) => t,
            None if process == Process::Drainage => 130.0,
            None => 50.0,
        };
        match process {
            Process::Drainage if theta < 90.0 => bail!(
                "--contact-angle {theta} with --process drainage: the contact angle is measured through the invading fluid, which in drainage is non-wetting (90-180 degrees); use imbibition for a wetting invader"
            ),
            Process::Imbibition if theta > 90.0 => bail!(
                "--contact-angle {theta} with --process imbibition: the contact angle is measured through the invading fluid, which in imbibition is wetting (0-90 degrees); use drainage for a non-wetting invader"
            ),
            Process::SteadyState if theta > 90.0 => bail!(
                "--contact-angle {theta} with --process steady-state: the angle is measured through the wetting fluid (0-90 degrees)"
            ),
            _ => {}
        }
        let saturations: Vec<f64> = match a.saturations.as_deref() {
            None => vec![0.2, 0.4, 0.6, 0.8],
            Some(text) => text
                .split(',')
                .map(|t| {
                    let v: f64 = t.trim().parse().with_context(|| {
                        format!(
                            "--saturations: {:?} is not a number (in {text:?})",
                            t.trim()
                        )
                    })?;
                    if !(v > 0.0 && v < 1.0) {
                        bail!("--saturations: each saturation must lie in (0, 1), got {v}");
                    }
                    Ok(v)
                })
                .collect::<anyhow::Result<_>>()?,
        };
        let tolerance = match a.tolerance {
            Some(t) if !(t > 0.0 && t < 1.0) => bail!("--tolerance must lie in (0, 1), got {t}"),
            Some(t) => t,
            None => 1e-3,
        };
        let max_steps = match a.max_steps {
            Some(0) => bail!("--max-steps must be at least 1, got 0"),
            Some(m) => m,
            None => 2_000_000,
        };
        let frame_every = match a.frame_every {
            Some(0) => bail!("--frame-every must be at least 1 (a frame every N samples), got 0"),
            Some(n) => n,
            None => 20,
        };
        let pair_cutoff = or_default("pair-cutoff", a.pair_cutoff, DEFAULT_PAIR_CUTOFF)?;
        // Water and oil in SI scenes, the reduced fluids in reduced-unit ones.
        let fluids = Units::of_scene_file(&self.scene).default_fluids();
        if pair_cutoff < 2.0 {
            bail!("--pair-cutoff must be at least 2 spacings, got {pair_cutoff}");
        }
        Ok(RelpermSettings {
            scene: self.scene.clone(),
            output,
            process,
            wetting: Fluid {
                density: or_default("wetting-density", a.wetting_density, fluids.wetting.density)?,
                viscosity: or_default(
                    "wetting-viscosity",
                    a.wetting_viscosity,
                    fluids.wetting.viscosity,
                )?,
            },
            nonwetting: Fluid {
                density: or_default(
                    "nonwetting-density",
                    a.nonwetting_density,
                    fluids.nonwetting.density,
                )?,
                viscosity: or_default(
                    "nonwetting-viscosity",
                    a.nonwetting_viscosity,
                    fluids.nonwetting.viscosity,
                )?,
            },
            sigma: or_default(
                "interfacial-tension",
                a.interfacial_tension,
                fluids.interfacial_tension,
            )?,
            contact_angle_deg: theta,
            saturations,
            acceleration: positive("acceleration", a.acceleration)?,
            capillary_number: or_default("capillary-number", a.capillary_number, 0.01)?,
            permeability: positive("permeability", a.permeability)?,
            tolerance,
            max_steps,
            pair_cutoff,
            vtk: a.vtk,
            frame_every,
            kr_log: a.kr_log,
            resume: a.resume,
            force: a.run.force,
            max_memory: a.run.max_memory_bytes()?,
            checkpoint_every: checkpoint_every(a.checkpoint_every)?,
        })
    }
}
