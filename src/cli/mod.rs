//! Command line: clap argument structs per subcommand, turned into pipeline calls.
//! Nothing numeric lives here.

mod flow;
mod mesh;
mod relperm;

pub use flow::FlowArgs;
pub use mesh::MeshArgs;
pub use relperm::RelpermArgs;

use clap::{Parser, Subcommand};
use std::path::PathBuf;

#[derive(Parser, Debug)]
#[command(
    name = "porekit",
    version,
    // `--flag -1` reads -1 as the value (range checks name it), not as an unknown flag.
    allow_negative_numbers = true,
    about = "Digital rock physics with SPH: particle scenes, permeability, relative permeability"
)]
pub struct Cli {
    /// More output (debug).
    #[arg(short, long, global = true)]
    pub verbose: bool,
    /// Only warnings and errors.
    #[arg(short, long, global = true, conflicts_with = "verbose")]
    pub quiet: bool,
    /// Worker threads (default: all cores).
    #[arg(long, global = true)]
    pub threads: Option<usize>,
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Image stack or generated packing -> particle scene (HDF5, optional VTU).
    #[command(allow_negative_numbers = true)]
    Mesh(Box<MeshArgs>),
    /// Single-phase flow to steady state -> absolute permeability (flow.json).
    #[command(allow_negative_numbers = true)]
    Flow(Box<FlowCommand>),
    /// Two-phase drainage, imbibition or steady-state flow -> relative permeability,
    /// residual saturation, recovery factor (relperm.json, relperm.csv, plots).
    #[command(allow_negative_numbers = true)]
    Relperm(Box<RelpermCommand>),
    /// Print a summary of a scene or state file.
    Info {
        file: PathBuf,
        /// Machine-readable JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Write a scene or state file for ParaView or numpy: OUT.vtu (every particle with every
    /// field), or the fields on the image's voxel grid: OUT.vti (cell data), OUT.npy (one
    /// OUT_<field>.npy per field, indexed [x, y, z]), OUT.tif (one OUT_<field>.tif stack
    /// per scalar).
    Export {
        file: PathBuf,
        /// Output file; its extension picks the format.
        #[arg(short, long)]
        output: Option<PathBuf>,
        /// Fields on the voxel grid (velocity, speed, pressure, phase, solid); without -o,
        /// FILE with the extension .vti.
        #[arg(long)]
        grid: bool,
    },
}

#[derive(clap::Args, Debug)]
pub struct FlowCommand {
    /// Scene file from `porekit mesh`.
    pub scene: PathBuf,
    #[command(flatten)]
    pub args: FlowArgs,
}

#[derive(clap::Args, Debug)]
pub struct RelpermCommand {
    /// Scene file from `porekit mesh`.
    pub scene: PathBuf,
    #[command(flatten)]
    pub args: RelpermArgs,
}

/// The flags with every one not given on the command line taken from the TOML config file
/// `cfg` (`--config`), if there is one; every config key is a flag name.
///
/// The merge goes key by key over the serialised settings, so it serves every subcommand's
/// arguments: a flag counts as given unless it holds what clap leaves for an absent flag
/// (`None`, `false`, an empty list). Fields the config cannot set (`#[serde(skip)]`, such as
/// `config` itself) come back at their default; the caller keeps its own.
fn flags_over_config<T>(flags: &T, cfg: Option<&std::path::Path>) -> anyhow::Result<T>
where
    T: Clone + serde::Serialize + serde::de::DeserializeOwned,
{
    use anyhow::Context;
    let Some(cfg) = cfg else {
        return Ok(flags.clone());
    };
    let text = std::fs::read_to_string(cfg)
        .with_context(|| format!("cannot read config file {}", cfg.display()))?;
    let file: T =
        toml::from_str(&text).with_context(|| format!("config file {}", cfg.display()))?;
    merge(flags, &file)
}

/// `flags` over `file`, key by key (see [`flags_over_config`]).
fn merge<T>(flags: &T, file: &T) -> anyhow::Result<T>
where
    T: serde::Serialize + serde::de::DeserializeOwned,
{
    // TOML rather than JSON values: they keep non-finite numbers (a flag's NaN must reach the
    // validation, not turn into an absent value), and they leave `None` out.
    use toml::Value;
    let (Value::Table(mut merged), Value::Table(file)) =
        (Value::try_from(flags)?, Value::try_from(file)?)
    else {
        anyhow::bail!("command-line arguments must serialise to a table of keys");
    };
    for (key, from_file) in file {
        let given = match merged.get(&key) {
            None | Some(Value::Boolean(false)) => false,
            Some(Value::Array(list)) => !list.is_empty(),
            Some(_) => true,
        };
        if !given {
            merged.insert(key, from_file);
        }
    }
    Ok(Value::Table(merged).try_into()?)
}

/// `value` when it is absent or a positive finite number; otherwise an error naming `--flag`.
fn positive(flag: &str, value: Option<f64>) -> anyhow::Result<Option<f64>> {
    match value {
        Some(x) if !(x.is_finite() && x > 0.0) => {
            anyhow::bail!("--{flag} must be a positive number, got {x}")
        }
        other => Ok(other),
    }
}

/// Parse the command line: help and version requests are printed and give `Ok(None)`; a usage
/// error is printed and gives `Err` (exit code 1, bad input, as every other input error).
pub fn parse() -> Result<Option<Cli>, clap::Error> {
    match Cli::try_parse() {
        Ok(cli) => Ok(Some(cli)),
        Err(e) => {
            // Printing to a closed stream is not worth an error of its own.
            let _ = e.print();
            if e.use_stderr() {
                Err(e)
            } else {
                Ok(None)
            }
        }
    }
}

/// Run a parsed command line.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    crate::log::set_level(if cli.quiet {
        0
    } else if cli.verbose {
        2
    } else {
        1
    });
    // The command runs on a worker of its own pool (0 threads: RAYON_NUM_THREADS, else one
    // per core), so the many short parallel loops of a time step start without waking a
    // sleeping main thread each time.
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(cli.threads.unwrap_or(0))
        .build()?;
    pool.install(|| dispatch(cli.command))
}

fn dispatch(command: Command) -> anyhow::Result<()> {
    match command {
        Command::Mesh(args) => crate::pipeline::mesh::run(&args.resolve()?),
        Command::Flow(cmd) => {
            let mut args = cmd.args.clone();
            args.scene = cmd.scene.clone();
            crate::pipeline::flow::run(&args.resolve()?)
        }
        Command::Relperm(cmd) => {
            let mut args = cmd.args.clone();
            args.scene = cmd.scene.clone();
            crate::pipeline::relperm::run(&args.resolve()?)
        }
        Command::Info { file, json } => crate::pipeline::info::run(&file, json),
        Command::Export { file, output, grid } => {
            crate::pipeline::info::export(&file, output.as_deref(), grid)
        }
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn clap_definition_is_consistent() {
        use clap::CommandFactory;
        super::Cli::command().debug_assert();
    }
}
