//! Checkpoints of runs: when they are written ([`Schedule`], for the steady and the
//! time-stepping solvers alike), what a time-stepping run (`flow --solver lagrangian`,
//! `relperm`) puts into one, and the checks `--resume` makes before it takes one up.
//!
//! A time-stepping checkpoint holds a resume point of the windowed sampler
//! (`solvers::sampler::ResumePoint`) with the solver's whole state there
//! (`solvers::integrator::SolverState`), so the resumed run takes the same steps and samples
//! as the uninterrupted one, bit for bit. It also names the run, the scene (particle counts
//! and the file's SHA-256) and the settings the course of the run depends on; a resume that
//! differs in any of them is refused by name. The stopping rule (`--tolerance`,
//! `--max-steps`) is not among them: it may change between a run and its resume.

use crate::io::checkpoint::{
    checkpoint_kind, read_run_checkpoint, write_run_checkpoint, Array, CheckpointKind,
    LoadedCheckpoint, RunCheckpoint,
};
use crate::io::AttrValue;
use crate::math::{axis_name, Real, Vector};
use crate::pipeline::describe::sha256_file;
use crate::pipeline::interrupt;
use crate::solvers::integrator::{FlowSolver, SolverState};
use crate::solvers::model::{Model, ModelState};
use crate::solvers::sampler::{PointRef, ResumePoint, Row};
use anyhow::{bail, Context};
use std::cell::OnceCell;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// When checkpoints are written: every `every` wall seconds (0: at every point the solver
/// offers), and at once on a stop signal.
#[derive(Clone, Debug)]
pub struct Schedule {
    every: Real,
    last: Instant,
}

impl Schedule {
    /// The first checkpoint falls due `every` seconds from now.
    pub fn new(every: Real) -> Self {
        Self {
            every,
            last: Instant::now(),
        }
    }

    /// `every` seconds have passed since the last checkpoint (or the start).
    pub fn due(&self) -> bool {
        self.last.elapsed().as_secs_f64() >= self.every
    }

    /// Due, or a stop signal has come: the run ends after this point, so it is written now.
    pub fn due_or_stopping(&self) -> bool {
        self.due() || interrupt::requested().is_some()
    }

    /// A checkpoint was written: the next falls due `every` seconds from now.
    pub fn written(&mut self) {
        self.last = Instant::now();
    }
}

/// What a time-stepping checkpoint must match to be taken up.
pub struct RunIdentity {
    /// `flow`, `drainage`, `imbibition` or `steady-state`.
    pub run: &'static str,
    pub scene: PathBuf,
    pub dim: usize,
    /// Drive axis.
    pub axis: usize,
    /// Particles simulated, all and fluid.
    pub particles: usize,
    pub n_fluid: usize,
    /// Every setting the course of the run depends on (the stopping rule left out), each
    /// name ending in its unit.
    pub parameters: Vec<(&'static str, AttrValue)>,
    /// SHA-256 of the scene file, computed once when first needed.
    scene_sha256: OnceCell<String>,
}

impl RunIdentity {
    pub fn new(
        run: &'static str,
        scene: &Path,
        (dim, axis): (usize, usize),
        (particles, n_fluid): (usize, usize),
        parameters: Vec<(&'static str, AttrValue)>,
    ) -> Self {
        Self {
            run,
            scene: scene.to_path_buf(),
            dim,
            axis,
            particles,
            n_fluid,
            parameters,
            scene_sha256: OnceCell::new(),
        }
    }

    fn scene_sha256(&self) -> anyhow::Result<&str> {
        if let Some(h) = self.scene_sha256.get() {
            return Ok(h);
        }
        let h = sha256_file(&self.scene)?;
        Ok(self.scene_sha256.get_or_init(|| h))
    }
}

/// A parameter value as the messages show it.
fn shown(v: &AttrValue) -> String {
    match v {
        AttrValue::F64(x) => format!("{x:e}"),
        AttrValue::U64(x) => x.to_string(),
        AttrValue::Str(s) => s.clone(),
    }
}

fn flat<const D: usize>(v: &[Vector<D>]) -> Array {
    Array::F64 {
        values: v.iter().flat_map(|x| x.iter().copied()).collect(),
        columns: D,
    }
}

fn scalars(v: &[Real]) -> Array {
    Array::F64 {
        values: v.to_vec(),
        columns: 1,
    }
}

/// What a run adds to its checkpoints beyond the solver and the sampler: root attributes
/// and `/state` arrays of its own (a steady-state relperm run's finished points, say).
#[derive(Clone, Debug, Default)]
pub struct Extra<'a> {
    pub attrs: Vec<(&'a str, AttrValue)>,
    pub arrays: Vec<(&'a str, Array)>,
}

/// The root attribute of a checkpoint with the wall seconds the run had taken when it was
/// written (all of its sessions).
pub const WALL_KEY: &str = "wall_s";

/// The wall seconds a run had taken when `file` was written, for a resumed run to go on
/// counting from (0 for a checkpoint of a porekit that did not store them).
pub fn wall_before(file: &LoadedCheckpoint) -> Real {
    file.f64(WALL_KEY).unwrap_or(0.0)
}

/// Write the checkpoint of `state` at `point` to `path`, with the run's `extra` entries and
/// the wall seconds `wall_s` the run has taken so far (before a resume included).
pub fn write<const D: usize, S: Row>(
    path: &Path,
    id: &RunIdentity,
    state: &SolverState<D>,
    point: PointRef<'_, S>,
    extra: &Extra<'_>,
    wall_s: Real,
) -> anyhow::Result<()> {
    let mut attrs = vec![
        ("run", AttrValue::Str(id.run.into())),
        (WALL_KEY, AttrValue::F64(wall_s)),
        ("dim", AttrValue::U64(D as u64)),
        ("axis", AttrValue::U64(id.axis as u64)),
        ("particles", AttrValue::U64(id.particles as u64)),
        ("particles_fluid", AttrValue::U64(id.n_fluid as u64)),
        ("scene_sha256", AttrValue::Str(id.scene_sha256()?.into())),
        ("step", AttrValue::U64(state.steps as u64)),
        ("time_s", AttrValue::F64(state.time)),
        ("target_time_s", AttrValue::F64(point.target_time)),
        (
            "neighbor_builds",
            AttrValue::U64(state.neighbor_builds as u64),
        ),
        ("wall_field_fits", AttrValue::U64(state.model.fits as u64)),
        (
            "far_pair_evaluations",
            AttrValue::U64(state.model.far_evaluations as u64),
        ),
        ("sample_columns", AttrValue::Str(S::COLUMNS.join(","))),
    ];
    attrs.extend(extra.attrs.iter().cloned());
    let samples = Array::F64 {
        values: point.samples.iter().flat_map(|s| s.to_row()).collect(),
        columns: S::COLUMNS.len(),
    };
    let mut arrays = vec![
        ("positions", flat(&state.positions)),
        ("velocity", flat(&state.velocity)),
        ("number_density", scalars(&state.number_density)),
        ("pressure", scalars(&state.pressure)),
        ("acceleration", flat(&state.accel)),
        ("density_rate", scalars(&state.density_rate)),
        ("transport_acceleration", flat(&state.transport_accel)),
        ("fluid_id", Array::U32(state.fluid_id.clone())),
        ("built_at", flat(&state.built_at)),
        ("phase", Array::U8(state.model.phases.clone())),
        ("fit_origins", flat(&state.model.fit_origins)),
        ("samples", samples),
        ("protocol", scalars(point.protocol)),
    ];
    arrays.extend(extra.arrays.iter().cloned());
    let owned = |list: Vec<(&str, AttrValue)>| -> Vec<(String, AttrValue)> {
        list.into_iter().map(|(n, v)| (n.to_string(), v)).collect()
    };
    let checkpoint = RunCheckpoint {
        attrs: owned(attrs),
        parameters: owned(id.parameters.clone()),
        arrays: arrays
            .into_iter()
            .map(|(n, a)| (n.to_string(), a))
            .collect(),
    };
    write_run_checkpoint(path, &checkpoint)?;
    Ok(())
}

/// The parameter `name` a checkpoint was written with.
pub fn parameter<'a>(file: &'a LoadedCheckpoint, name: &str) -> anyhow::Result<&'a AttrValue> {
    file.checkpoint
        .parameters
        .iter()
        .find(|(n, _)| n == name)
        .map(|(_, v)| v)
        .with_context(|| {
            format!(
                "{}: the checkpoint does not record the parameter {name}",
                file.path.display()
            )
        })
}

/// A checkpoint taken up: the solver state to restore, where the sampler goes on, and the
/// file for the run's own attributes.
pub struct Resumed<const D: usize, S> {
    pub state: SolverState<D>,
    pub point: ResumePoint<S>,
    pub file: LoadedCheckpoint,
}

/// `solver` set up for its run: restored to the state of `resumed` when there is one (a
/// mismatch names the `checkpoint` file), and stopped by a stop signal. The point the
/// sampler goes on from, `None` for a fresh start.
pub fn start_from<const D: usize, M: Model<D>, S>(
    solver: &mut FlowSolver<D, M>,
    resumed: Option<(SolverState<D>, ResumePoint<S>)>,
    checkpoint: &Path,
) -> anyhow::Result<Option<ResumePoint<S>>> {
    let point = match resumed {
        Some((state, point)) => {
            solver
                .restore(state)
                .with_context(|| checkpoint.display().to_string())?;
            Some(point)
        }
        None => None,
    };
    if let Some(flag) = interrupt::flag() {
        solver.cancel_on(flag);
    }
    Ok(point)
}

/// The checkpoint at `path` for the run `id`, checked against it and taken up; `Ok(None)`
/// when there is no file (a fresh start). Every mismatch is an error that names the file
/// and what differs.
pub fn load<const D: usize, S: Row>(
    path: &Path,
    id: &RunIdentity,
) -> anyhow::Result<Option<Resumed<D, S>>> {
    match open(path, id)? {
        Some(file) => take_up(file, id).map(Some),
        None => Ok(None),
    }
}

/// The checkpoint at `path` checked for the run, the dimension, the axis and the scene of
/// `id` (not its parameters: a run whose parameters depend on values in the checkpoint
/// reads them first); `Ok(None)` when there is no file.
pub fn open(path: &Path, id: &RunIdentity) -> anyhow::Result<Option<LoadedCheckpoint>> {
    if !path.exists() {
        return Ok(None);
    }
    let shown_path = path.display();
    if checkpoint_kind(path)? == CheckpointKind::Steady {
        bail!(
            "{shown_path}: a checkpoint of the steady solver; this run uses the Lagrangian solver: resume with --solver steady, or run without --resume"
        );
    }
    let file = read_run_checkpoint(path)?;
    let run = file.str("run")?;
    if run != id.run {
        bail!(
            "{shown_path}: a checkpoint of a {run} run, not of this {} run: resume with the command that wrote it, or run without --resume",
            id.run
        );
    }
    let dim = file.u64("dim")? as usize;
    if dim != id.dim {
        bail!(
            "{shown_path}: a checkpoint of a {dim}D run; the scene is {}D",
            id.dim
        );
    }
    let axis = file.u64("axis")? as usize;
    if axis != id.axis {
        bail!(
            "{shown_path}: a checkpoint of the run along {}; this run drives along {} (--axis)",
            axis_name(axis.min(2)),
            axis_name(id.axis)
        );
    }
    let (particles, n_fluid) = (
        file.u64("particles")? as usize,
        file.u64("particles_fluid")? as usize,
    );
    if (particles, n_fluid) != (id.particles, id.n_fluid) {
        bail!(
            "{shown_path}: a checkpoint of a scene of {particles} particles ({n_fluid} fluid); {} has {} ({} fluid): resume on the scene it was written for",
            id.scene.display(),
            id.particles,
            id.n_fluid
        );
    }
    let sha = file.str("scene_sha256")?;
    if sha != id.scene_sha256()? {
        bail!(
            "{shown_path}: a checkpoint of another scene file (SHA-256 {sha}; {} has {}): resume on the scene it was written for",
            id.scene.display(),
            id.scene_sha256()?
        );
    }
    Ok(Some(file))
}

/// The state and resume point of a checkpoint from [`open`], once its parameters are
/// checked against those of `id`.
pub fn take_up<const D: usize, S: Row>(
    file: LoadedCheckpoint,
    id: &RunIdentity,
) -> anyhow::Result<Resumed<D, S>> {
    let shown_path = file.path.display().to_string();
    for (name, value) in &id.parameters {
        let stored = parameter(&file, name)?;
        if stored != value {
            bail!(
                "{shown_path}: written with {name} = {}; this run has {}: resume with the flags it was written with, or run without --resume",
                shown(stored),
                shown(value)
            );
        }
    }
    let columns = file.str("sample_columns")?;
    if columns != S::COLUMNS.join(",") {
        bail!(
            "{shown_path}: samples of columns {columns:?}, expected {:?}",
            S::COLUMNS.join(",")
        );
    }
    let vectors = |name: &str| -> anyhow::Result<Vec<Vector<D>>> {
        let v = file.f64s(name, D)?;
        if let Some(x) = v.iter().find(|x| !x.is_finite()) {
            bail!("{shown_path}: dataset /state/{name} holds the non-finite value {x}");
        }
        Ok(v.chunks_exact(D)
            .map(Vector::<D>::from_column_slice)
            .collect())
    };
    let reals = |name: &str| -> anyhow::Result<Vec<Real>> {
        let v = file.f64s(name, 1)?;
        if let Some(x) = v.iter().find(|x| !x.is_finite()) {
            bail!("{shown_path}: dataset /state/{name} holds the non-finite value {x}");
        }
        Ok(v.to_vec())
    };
    let state = SolverState {
        time: file.f64("time_s")?,
        steps: file.u64("step")? as usize,
        neighbor_builds: file.u64("neighbor_builds")? as usize,
        positions: vectors("positions")?,
        velocity: vectors("velocity")?,
        number_density: reals("number_density")?,
        pressure: reals("pressure")?,
        accel: vectors("acceleration")?,
        density_rate: reals("density_rate")?,
        transport_accel: vectors("transport_acceleration")?,
        fluid_id: file.u32s("fluid_id")?.to_vec(),
        built_at: vectors("built_at")?,
        model: ModelState {
            phases: file.u8s("phase")?.to_vec(),
            fit_origins: vectors("fit_origins")?,
            fits: file.u64("wall_field_fits")? as usize,
            far_evaluations: file.u64("far_pair_evaluations")? as usize,
        },
    };
    let samples = file
        .f64s("samples", S::COLUMNS.len())?
        .chunks_exact(S::COLUMNS.len())
        .map(S::from_row)
        .collect::<Vec<S>>();
    if samples.is_empty() {
        bail!("{shown_path}: a checkpoint without samples (the initial one is always kept)");
    }
    let point = ResumePoint {
        samples,
        target_time: file.f64("target_time_s")?,
        protocol: file.f64s("protocol", 1)?.to_vec(),
    };
    Ok(Resumed { state, point, file })
}

/// Remove the checkpoint of a finished run, so a later `--resume` cannot take up a stale one.
pub fn remove(path: &Path) -> anyhow::Result<()> {
    if path.exists() {
        std::fs::remove_file(path).with_context(|| format!("cannot remove {}", path.display()))?;
    }
    Ok(())
}
