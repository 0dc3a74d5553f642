//! Command line: clap argument structs per subcommand, turned into pipeline calls.
//! Nothing numeric lives here.

mod choices;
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
    /// More output (debug). RUST_LOG, when set, overrides -v and -q (RUST_LOG=porekit=debug).
    #[arg(short, long, global = true)]
    pub verbose: bool,
    /// Only warnings and errors (no progress).
    #[arg(short, long, global = true, conflicts_with = "verbose")]
    pub quiet: bool,
    /// Worker threads; default: one per core (or RAYON_NUM_THREADS).
    #[arg(long, global = true, value_name = "N")]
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
    /// Print a summary of a scene or state file: dimension, particle counts, spacing,
    /// smoothing length, kernel, domain, periodic axes, voxel size, porosity, flow axis and
    /// buffer layers.
    Info {
        /// Scene (`porekit mesh`) or state file (`state.h5`), HDF5.
        file: PathBuf,
        /// Machine-readable JSON on stdout instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Write a scene or state file for ParaView or numpy: OUT.vtu (every particle with every
    /// field), or the fields on the image's voxel grid: OUT.vti (cell data), OUT.npy (one
    /// OUT_<field>.npy per field, indexed [x, y, z]), OUT.tif (one OUT_<field>.tif stack
    /// per scalar).
    Export {
        /// Scene (`porekit mesh`) or state file (`state.h5`), HDF5.
        file: PathBuf,
        /// Output file; its extension picks the format: .vtu, .vti, .npy or .tif. Needed
        /// unless --grid is given.
        #[arg(short, long, value_name = "OUT")]
        output: Option<PathBuf>,
        /// Fields on the voxel grid (velocity, speed, pressure, phase, solid); without -o,
        /// FILE with the extension .vti.
        #[arg(long)]
        grid: bool,
        /// Write only these fields (repeat the flag or separate by commas). .vtu: the file's
        /// datasets (kind, normal, surface_distance, volume; a state's velocity, pressure,
        /// number_density, phase); voxel grid: solid, velocity, speed, pressure, phase,
        /// phase0_fraction. Default: every field.
        #[arg(long, value_name = "NAME", value_delimiter = ',')]
        field: Vec<String>,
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
/// (`None`, `false`, an empty list). That is why the flags keep `Option`s and their help
/// states the default: a clap default would count as given and hide the config's value.
/// Fields the config cannot set (`#[serde(skip)]`, such as `config` itself) come back at
/// their default; the caller keeps its own. Old spellings of renamed flags and keys are moved
/// onto the new names first, on each side, with a warning. The keys of the [`RunControl`]
/// flags go to the arguments' run control, merged the same way.
fn flags_over_config<T>(flags: &T, cfg: Option<&std::path::Path>) -> anyhow::Result<T>
where
    T: Clone + serde::Serialize + serde::de::DeserializeOwned + ConfigArgs,
{
    use anyhow::Context;
    let mut flags = flags.clone();
    flags.move_renamed(&Origin::Flags)?;
    let Some(cfg) = cfg else {
        return Ok(flags);
    };
    let in_file = || format!("config file {}", cfg.display());
    let text = std::fs::read_to_string(cfg)
        .with_context(|| format!("cannot read config file {}", cfg.display()))?;
    let mut table = toml::de::DeTable::parse(&text).with_context(in_file)?;
    let run_table = flags
        .run_control()
        .is_some()
        .then(|| RunControl::take_keys(&mut table));
    let mut file: T = from_table(table, &text).with_context(in_file)?;
    file.move_renamed(&Origin::Config(cfg))?;
    let mut merged = merge(&flags, &file)?;
    if let (Some(run), Some(run_table)) = (flags.run_control(), run_table) {
        let file_run: RunControl = from_table(run_table, &text).with_context(in_file)?;
        let merged_run = merge(run, &file_run)?;
        if let Some(slot) = merged.run_control() {
            *slot = merged_run;
        }
    }
    Ok(merged)
}

/// `T` from `table`, a part of the config file `text` (whose lines its errors quote).
fn from_table<T: serde::de::DeserializeOwned>(
    table: toml::Spanned<toml::de::DeTable<'_>>,
    text: &str,
) -> Result<T, toml::de::Error> {
    T::deserialize(toml::de::Deserializer::from(table)).map_err(|mut e| {
        e.set_input(Some(text));
        e
    })
}

/// Where a setting came from, for the deprecation warnings.
enum Origin<'a> {
    Flags,
    Config(&'a std::path::Path),
}

/// A subcommand's arguments as [`flags_over_config`] merges them with a config file.
trait ConfigArgs {
    /// Move every old-name value of a renamed flag (a hidden field that parses the old flag
    /// and config key) onto its new name, warning on stderr for each.
    fn move_renamed(&mut self, origin: &Origin) -> anyhow::Result<()>;

    /// The run-control flags among the arguments, if they have them.
    fn run_control(&mut self) -> Option<&mut RunControl> {
        None
    }
}

/// The flags of a solver run that `flow` and `relperm` share, help text included: one
/// definition flattened into both commands' arguments. Their config keys sit beside the
/// command's own in the same file; [`flags_over_config`] hands them to this struct (a serde
/// `flatten` would not work with `deny_unknown_fields`).
#[derive(clap::Args, Debug, Default, Clone, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct RunControl {
    /// Replace the results of an earlier run in the output directory (porekit's own files
    /// there only); without it such a directory is refused.
    #[arg(long, conflicts_with = "resume")]
    #[serde(default)]
    pub force: bool,
    /// Refuse a run estimated to need more memory than SIZE (bytes, or with K, M, G, T:
    /// powers of 1024) before allocating it. Default: 80 % of the RAM.
    #[arg(long, value_name = "SIZE")]
    pub max_memory: Option<String>,
}

impl RunControl {
    /// `--max-memory` in bytes; `None` when not given.
    fn max_memory_bytes(&self) -> anyhow::Result<Option<u64>> {
        self.max_memory
            .as_deref()
            .map(crate::pipeline::memory::parse_size)
            .transpose()
    }

    /// Move the entries of these flags' config keys out of `table` into a table of their own.
    fn take_keys<'i>(
        table: &mut toml::Spanned<toml::de::DeTable<'i>>,
    ) -> toml::Spanned<toml::de::DeTable<'i>> {
        use clap::Args;
        let flags = Self::augment_args(clap::Command::new("run-control"));
        let mut own = toml::de::DeTable::new();
        for key in flags.get_arguments().filter_map(|a| a.get_long()) {
            if let Some((k, v)) = table.get_mut().remove_entry(key) {
                own.insert(k, v);
            }
        }
        toml::Spanned::new(table.span(), own)
    }
}

/// Move the value of the renamed flag `old` (config key without the dashes) onto `new`,
/// warning that the old name is deprecated. Both given at once is an error: they are the
/// same setting.
fn rename<V>(
    origin: &Origin,
    (old, old_value): (&str, &mut Option<V>),
    (new, new_value): (&str, &mut Option<V>),
) -> anyhow::Result<()> {
    let Some(value) = old_value.take() else {
        return Ok(());
    };
    let (old_key, new_key) = (old.trim_start_matches('-'), new.trim_start_matches('-'));
    match origin {
        Origin::Flags => {
            crate::warn!("{old} is deprecated; use {new}");
        }
        Origin::Config(path) => {
            crate::warn!(
                "config file {}: key `{old_key}` is deprecated; use `{new_key}`",
                path.display()
            );
        }
    }
    if new_value.is_some() {
        match origin {
            Origin::Flags => anyhow::bail!("{old} is the old name of {new}: give only {new}"),
            Origin::Config(path) => anyhow::bail!(
                "config file {}: `{old_key}` is the old name of `{new_key}`: give only `{new_key}`",
                path.display()
            ),
        }
    }
    *new_value = Some(value);
    Ok(())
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

/// The help texts of the fluid flags, whose defaults they read from `units::SI_FLUIDS` and
/// `units::REDUCED_FLUIDS` (so the `[default: V]` shown is the one applied).
mod fluid_help {
    use crate::physics::Fluid;
    use crate::units::{DefaultFluids, REDUCED_FLUIDS, SI_FLUIDS};

    /// `what`, the reduced-unit default and the SI default of the property `pick` reads.
    fn help(what: &str, pick: impl Fn(&DefaultFluids) -> f64) -> String {
        format!(
            "{what}; {} in a reduced-unit scene [default: {}]",
            pick(&REDUCED_FLUIDS),
            pick(&SI_FLUIDS)
        )
    }

    /// The SI default wetting/non-wetting ratio of a fluid property.
    fn ratio(pick: impl Fn(&Fluid) -> f64) -> f64 {
        pick(&SI_FLUIDS.wetting) / pick(&SI_FLUIDS.nonwetting)
    }

    pub fn density() -> String {
        help("Fluid density (kg/m^3), water's", |f| f.single.density)
    }

    pub fn viscosity() -> String {
        help("Fluid dynamic viscosity (Pa s), water's", |f| {
            f.single.viscosity
        })
    }

    pub fn interfacial_tension() -> String {
        help("Interfacial tension (N/m), water-oil's", |f| {
            f.interfacial_tension
        })
    }

    pub fn wetting_density() -> String {
        help("Wetting fluid density (kg/m^3), water's", |f| {
            f.wetting.density
        })
    }

    pub fn wetting_viscosity() -> String {
        help("Wetting fluid dynamic viscosity (Pa s), water's", |f| {
            f.wetting.viscosity
        })
    }

    pub fn nonwetting_density() -> String {
        let what = format!(
            "Non-wetting fluid density (kg/m^3); density ratio {}, as the drainage/imbibition paper",
            ratio(|f| f.density)
        );
        help(&what, |f| f.nonwetting.density)
    }

    pub fn nonwetting_viscosity() -> String {
        let what = format!(
            "Non-wetting fluid dynamic viscosity (Pa s); viscosity ratio {}, as the drainage/imbibition paper",
            ratio(|f| f.viscosity)
        );
        help(&what, |f| f.nonwetting.viscosity)
    }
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

/// `--checkpoint-every`: seconds >= 0, 300 when absent.
fn checkpoint_every(value: Option<f64>) -> anyhow::Result<f64> {
    let v = value.unwrap_or(300.0);
    if !(v.is_finite() && v >= 0.0) {
        anyhow::bail!("--checkpoint-every must be a number of seconds >= 0, got {v}");
    }
    Ok(v)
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
    use crate::log::Verbosity;
    crate::log::init(if cli.quiet {
        Verbosity::Quiet
    } else if cli.verbose {
        Verbosity::Verbose
    } else {
        Verbosity::Normal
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
        Command::Export {
            file,
            output,
            grid,
            field,
        } => crate::pipeline::info::export(&file, output.as_deref(), grid, &field),
    }
}

#[cfg(test)]
mod tests {
    use super::{Cli, Command};
    use clap::{CommandFactory, Parser};

    #[test]
    fn clap_definition_is_consistent() {
        Cli::command().debug_assert();
    }

    fn parse(args: &[&str]) -> Cli {
        Cli::try_parse_from(std::iter::once("porekit").chain(args.iter().copied()))
            .unwrap_or_else(|e| panic!("{args:?}: {e}"))
    }

    /// `porekit SUBCOMMAND -h` as the user sees it.
    fn short_help(sub: &str) -> String {
        let e = Cli::try_parse_from(["porekit", sub, "-h"]).unwrap_err();
        assert_eq!(e.kind(), clap::error::ErrorKind::DisplayHelp);
        e.to_string()
    }

    /// The help entry of `--flag` in `help`, on one line: the flag's line and its text, which
    /// clap puts on the next lines when the names are long.
    fn entry(help: &str, flag: &str) -> String {
        let start = format!("{flag} ");
        let mut lines = help
            .lines()
            .skip_while(|l| !l.trim_start().starts_with(&start));
        let first = lines
            .next()
            .unwrap_or_else(|| panic!("no {flag} in\n{help}"));
        let rest = lines.take_while(|l| !l.trim_start().starts_with('-'));
        std::iter::once(first)
            .chain(rest)
            .map(str::trim)
            .collect::<Vec<_>>()
            .join(" ")
    }

    #[test]
    fn help_lists_choices_and_defaults() {
        let mesh = short_help("mesh");
        for (flag, shown) in [
            (
                "--axis",
                "Flow axis [default: x] [possible values: x, y, z]",
            ),
            (
                "--kernel",
                "[default: wendland-c2] [possible values: wendland-c2, quintic, cubic]",
            ),
            (
                "--lateral",
                "[default: walls] [possible values: walls, periodic]",
            ),
            (
                "--endian",
                "[default: little] [possible values: little, big]",
            ),
            ("--array-axes", "[default: xyz] [possible values: xyz, zyx]"),
            ("--dtype", "[default: u8] [possible values: bool, u8, u16"),
            ("--relax-iterations", "[default: 200]"),
        ] {
            assert!(entry(&mesh, flag).contains(shown), "{flag}:\n{mesh}");
        }
        let flow = short_help("flow");
        for (flag, shown) in [
            ("--axis", "[possible values: x, y, z, all]"),
            ("--solver", "[possible values: steady, lagrangian]"),
            (
                "--density-method",
                "[default: continuity] [possible values: continuity, summation]",
            ),
            ("--tolerance", "Default: 0.001 steady"),
            ("--checkpoint-every", "[default: 300]"),
        ] {
            assert!(entry(&flow, flag).contains(shown), "{flag}:\n{flow}");
        }
        let relperm = short_help("relperm");
        for (flag, shown) in [
            (
                "--process",
                "[possible values: drainage, imbibition, steady-state]",
            ),
            ("--interfacial-tension", "[default: 0.03]"),
            ("--wetting-density", "[default: 1000]"),
            ("--frame-every", "[default: 20]"),
        ] {
            assert!(entry(&relperm, flag).contains(shown), "{flag}:\n{relperm}");
        }
        // The old spellings still parse but are not offered.
        assert!(!mesh.contains("--flow-axis"), "{mesh}");
        assert!(!relperm.contains("--sigma"), "{relperm}");
    }

    /// Every argument of every subcommand, positionals included, says what it is.
    #[test]
    fn every_argument_is_documented() {
        let cli = Cli::command();
        for sub in cli.get_subcommands() {
            assert!(sub.get_about().is_some(), "{} has no about", sub.get_name());
            for arg in sub.get_arguments().filter(|a| !a.is_hide_set()) {
                assert!(
                    arg.get_help().is_some(),
                    "{} {} has no help",
                    sub.get_name(),
                    arg.get_id()
                );
            }
        }
    }

    /// The settings `porekit ARGS` resolves to, as text (the mesh's TOML copy of the flags
    /// left out: it records how they were spelled).
    fn resolved(args: &[&str]) -> String {
        match parse(args).command {
            Command::Mesh(a) => {
                let mut s = a.resolve().unwrap();
                s.source.clear();
                format!("{s:?}")
            }
            Command::Flow(c) => format!("{:?}", c.args.resolve().unwrap()),
            Command::Relperm(c) => format!("{:?}", c.args.resolve().unwrap()),
            other => panic!("{other:?} has no settings"),
        }
    }

    /// The `[default: V]` of each flag's help is what leaving the flag out gives: giving
    /// `--flag V` resolves to the same settings.
    #[test]
    fn defaults_in_help_are_the_defaults() {
        let bases: [&[&str]; 3] = [
            &[
                "mesh",
                "--image",
                "a.raw",
                "--dims",
                "4,4",
                "--voxel-size",
                "1e-6",
                "-o",
                "a.h5",
            ],
            &["flow", "a.h5", "-o", "out"],
            &["relperm", "a.h5", "-o", "out", "--process", "drainage"],
        ];
        let mut checked = 0;
        for base in bases {
            let without = resolved(base);
            let cli = Cli::command();
            let sub = cli.find_subcommand(base[0]).unwrap();
            for arg in sub.get_arguments() {
                let help = arg.get_help().map(|h| h.to_string()).unwrap_or_default();
                let Some((_, rest)) = help.split_once("[default: ") else {
                    continue;
                };
                let value = rest.split_once(']').unwrap().0;
                let flag = format!("--{}", arg.get_long().unwrap());
                let mut args = base.to_vec();
                args.extend([flag.as_str(), value]);
                assert_eq!(resolved(&args), without, "{flag} {value}");
                checked += 1;
            }
        }
        assert!(checked >= 25, "only {checked} defaults found in the help");
    }

    /// `--tolerance` states one default per solver in its help; those are the defaults.
    #[test]
    fn flow_tolerance_help_gives_each_solvers_default() {
        let help = short_help("flow");
        let Command::Flow(c) = parse(&["flow", "a.h5", "-o", "out"]).command else {
            unreachable!()
        };
        let s = c.args.resolve().unwrap();
        for (solver, value) in [
            ("steady", s.steady.tolerance),
            ("Lagrangian", s.spec.tolerance),
        ] {
            let shown = format!("{value} {solver}");
            assert!(
                entry(&help, "--tolerance").contains(&shown),
                "{shown}:\n{help}"
            );
        }
    }

    /// A config file in a temporary directory, and the directory (kept alive by the caller).
    fn config(text: &str) -> (tempfile::TempDir, String) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run.toml");
        std::fs::write(&path, text).unwrap();
        let path = path.to_str().unwrap().to_string();
        (dir, path)
    }

    fn mesh(args: &[&str]) -> anyhow::Result<crate::pipeline::mesh::MeshSettings> {
        let mut all = vec!["mesh", "--packing", "p.toml", "-o", "scene.h5"];
        all.extend_from_slice(args);
        match parse(&all).command {
            Command::Mesh(a) => a.resolve(),
            _ => unreachable!(),
        }
    }

    fn relperm(args: &[&str]) -> anyhow::Result<crate::pipeline::relperm::RelpermSettings> {
        let mut all = vec!["relperm", "a.h5", "-o", "out", "--process", "drainage"];
        all.extend_from_slice(args);
        match parse(&all).command {
            Command::Relperm(c) => c.args.resolve(),
            _ => unreachable!(),
        }
    }

    fn flow(args: &[&str]) -> anyhow::Result<crate::pipeline::flow::FlowSettings> {
        let mut all = vec!["flow", "a.h5", "-o", "out"];
        all.extend_from_slice(args);
        match parse(&all).command {
            Command::Flow(c) => c.args.resolve(),
            _ => unreachable!(),
        }
    }

    /// `--transport-velocity` and its config key: the fraction lands in the run spec, 0
    /// turns it off, and a value outside [0, 10] is an error naming the flag and the value.
    #[test]
    fn transport_velocity_flag_and_key() {
        use crate::solvers::plan::DEFAULT_TRANSPORT_VELOCITY;
        let tv = |args: &[&str]| flow(args).unwrap().spec.transport_velocity;
        assert_eq!(tv(&[]), DEFAULT_TRANSPORT_VELOCITY);
        assert_eq!(tv(&["--transport-velocity", "0"]), 0.0);
        assert_eq!(tv(&["--transport-velocity", "0.5"]), 0.5);
        let (_dir, cfg) = config("transport-velocity = 2.0\n");
        assert_eq!(tv(&["--config", &cfg]), 2.0);
        assert_eq!(tv(&["--config", &cfg, "--transport-velocity", "0"]), 0.0);
        for bad in ["-1", "10.5", "inf", "NaN"] {
            let e = flow(&["--transport-velocity", bad])
                .unwrap_err()
                .to_string();
            assert!(e.contains("--transport-velocity") && e.contains(bad), "{e}");
        }
        let (_dir, bad) = config("transport-velocity = 20.0\n");
        let e = format!("{:#}", flow(&["--config", &bad]).unwrap_err());
        assert!(
            e.contains("--transport-velocity") && e.contains("20"),
            "{e}"
        );
    }

    /// The run-control keys (`force`, `max-memory`) in a flow or relperm config file set their
    /// flags, a flag overrides its key, and an unknown key beside them is still refused.
    #[test]
    fn run_control_keys_in_the_config_file() {
        let (_dir, cfg) = config("force = true\nmax-memory = \"2K\"\ntolerance = 0.5\n");
        let f = flow(&["--config", &cfg]).unwrap();
        assert_eq!(
            (f.force, f.max_memory, f.spec.tolerance),
            (true, Some(2048), 0.5)
        );
        let r = relperm(&["--config", &cfg]).unwrap();
        assert_eq!(
            (r.force, r.max_memory, r.tolerance),
            (true, Some(2048), 0.5)
        );
        let f = flow(&["--config", &cfg, "--max-memory", "1K"]).unwrap();
        assert_eq!((f.force, f.max_memory), (true, Some(1024)));
        let f = flow(&[]).unwrap();
        assert_eq!((f.force, f.max_memory), (false, None));
        let (_dir, bad) = config("max-memory = \"1K\"\nbogus = 1\n");
        let e = format!("{:#}", flow(&["--config", &bad]).unwrap_err());
        assert!(e.contains("run.toml") && e.contains("bogus"), "{e}");
        let (_dir, bad) = config("force = 3\n");
        let e = format!("{:#}", relperm(&["--config", &bad]).unwrap_err());
        assert!(e.contains("run.toml") && e.contains("line 1"), "{e}");
    }

    #[test]
    fn config_overrides_defaults_and_flags_override_config() {
        use crate::kernel::KernelKind;
        use crate::math::Axis;
        let (_dir, cfg) = config("kernel = \"quintic\"\naxis = \"y\"\n");
        let s = mesh(&["--config", &cfg]).unwrap();
        assert_eq!((s.kernel, s.flow_axis), (KernelKind::Quintic, Axis::Y));
        // The kernel-dependent default follows the config's kernel.
        assert_eq!(s.smoothing_ratio, 1.0);
        let s = mesh(&["--config", &cfg, "--kernel", "cubic", "--axis", "z"]).unwrap();
        assert_eq!((s.kernel, s.flow_axis), (KernelKind::Cubic, Axis::Z));
        assert_eq!(s.smoothing_ratio, 1.3);
        let s = mesh(&[]).unwrap();
        assert_eq!((s.kernel, s.flow_axis), (KernelKind::WendlandC2, Axis::X));

        let (_dir, bad) = config("kernel = \"gauss\"\n");
        let e = format!("{:#}", mesh(&["--config", &bad]).unwrap_err());
        assert!(e.contains("run.toml") && e.contains("gauss"), "{e}");
    }

    #[test]
    fn old_flag_names_still_set_the_value() {
        use crate::math::Axis;
        assert_eq!(mesh(&["--flow-axis", "y"]).unwrap().flow_axis, Axis::Y);
        let e = mesh(&["--flow-axis", "y", "--axis", "z"]).unwrap_err();
        assert!(e.to_string().contains("give only --axis"), "{e}");
        // An old key in the config file, and the flag over it.
        let (_dir, cfg) = config("flow-axis = \"z\"\n");
        assert_eq!(mesh(&["--config", &cfg]).unwrap().flow_axis, Axis::Z);
        let s = mesh(&["--config", &cfg, "--axis", "y"]).unwrap();
        assert_eq!(s.flow_axis, Axis::Y);
        // The scene records the new name only.
        assert!(s.source.contains("axis = \"y\"") && !s.source.contains("flow-axis"));

        assert_eq!(relperm(&["--sigma", "2.5"]).unwrap().sigma, 2.5);
        assert_eq!(
            relperm(&["--interfacial-tension", "2.5"]).unwrap().sigma,
            2.5
        );
        assert_eq!(relperm(&[]).unwrap().sigma, 0.03);
        let (_dir, cfg) = config("sigma = 4.0\n");
        assert_eq!(relperm(&["--config", &cfg]).unwrap().sigma, 4.0);
        let (_dir, both) = config("sigma = 4.0\ninterfacial-tension = 5.0\n");
        let e = format!("{:#}", relperm(&["--config", &both]).unwrap_err());
        assert!(
            e.contains("run.toml") && e.contains("interfacial-tension"),
            "{e}"
        );
    }

    #[test]
    fn choices_accept_other_case_and_old_spellings() {
        use crate::math::Axis;
        assert_eq!(mesh(&["--axis", "Y"]).unwrap().flow_axis, Axis::Y);
        assert_eq!(mesh(&["--axis", "2"]).unwrap().flow_axis, Axis::Z);
        let e = Cli::try_parse_from(["porekit", "mesh", "--packing", "p", "--axis", "w"])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("'w'") && e.contains("possible values: x, y, z"),
            "{e}"
        );
    }

    #[test]
    fn vtk_beside_the_scene_or_at_a_path() {
        use std::path::PathBuf;
        assert_eq!(mesh(&[]).unwrap().vtk, None);
        let beside = Some(PathBuf::from("scene.vtu"));
        assert_eq!(mesh(&["--vtk"]).unwrap().vtk, beside);
        let at = Some(PathBuf::from("view/a.vtu"));
        assert_eq!(mesh(&["--vtk", "view/a.vtu"]).unwrap().vtk, at);
        // A switch before another flag takes no value from it.
        assert_eq!(mesh(&["--vtk", "--axis", "y"]).unwrap().vtk, beside);
        for (text, want) in [
            ("vtk = true", beside),
            ("vtk = false", None),
            ("vtk = \"view/a.vtu\"", at),
        ] {
            let (_dir, cfg) = config(text);
            assert_eq!(mesh(&["--config", &cfg]).unwrap().vtk, want, "{text}");
        }
        let e = parse(&["mesh", "--packing", "p.toml", "-o", "scene.vtu", "--vtk"]);
        let Command::Mesh(a) = e.command else {
            unreachable!()
        };
        assert!(a
            .resolve()
            .unwrap_err()
            .to_string()
            .contains("over the scene"));
    }
}
