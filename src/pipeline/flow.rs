//! `porekit flow`: scene -> single-phase SPH to steady state -> permeability.

use crate::io::checkpoint::{read_checkpoint, write_checkpoint, Checkpoint};
use crate::io::plot::write_figure;
use crate::io::scene_file::{read_scene, read_scene_dim};
use crate::io::table::{write_flow_history, write_steady_history};
use crate::io::{write_bytes_atomic, AttrValue, FieldRef};
use crate::math::{axis_name, Axis, Real, Vector};
use crate::pipeline::describe::{describe, mass_density_key};
use crate::pipeline::figures::{
    lagrangian_convergence_figure, steady_convergence_figure, RunStatus,
};
use crate::pipeline::interrupt::{self, Interrupted, Signal};
use crate::pipeline::memory;
use crate::pipeline::outdir::{self, Claim, OutputDir};
use crate::pipeline::progress::{History, Measure, RunProgress};
use crate::pipeline::resume::{self, RunIdentity, Schedule};
use crate::pipeline::state::{self, flatten, Snapshot};
use crate::pipeline::NumericsFailure;
use crate::scene::Scene;
use crate::seeding::drop_solid_beyond;
use crate::solvers::flow::{darcy_velocity_change, Sample};
use crate::solvers::integrator::FlowSolver;
use crate::solvers::krylov::{Method, Stop};
use crate::solvers::params::FlowParams;
use crate::solvers::plan::{expected_pore_reynolds, plan_run, pore_length, RunSpec};
use crate::solvers::sampler::PointRef;
use crate::solvers::steady::{Progress, StokesSolution, StokesSystem};
use crate::solvers::FlowSolverKind;
use crate::units::Units;
use crate::{info, warn};
use anyhow::{bail, Context};
use serde_json::json;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::time::Instant;

use crate::analysis::{darcy_permeability, millidarcy};

#[derive(Clone, Debug)]
pub struct FlowSettings {
    pub scene: PathBuf,
    pub output: PathBuf,
    /// `None`: the scene's flow axis; `all`: every periodic axis.
    pub axis: Option<String>,
    pub spec: RunSpec,
    /// `None`: steady below pore Reynolds number 1, else Lagrangian.
    pub solver: Option<FlowSolverKind>,
    pub steady: SteadySpec,
    pub vtk: bool,
    /// Continue the steady solves from the output directory's checkpoints.
    pub resume: bool,
    /// Wall seconds between checkpoints (0: at every restart or sample).
    pub checkpoint_every: Real,
    /// Replace the files of an earlier run in the output directory.
    pub force: bool,
    /// `--max-memory` (bytes); `None`: the default share of the RAM.
    pub max_memory: Option<u64>,
}

/// Stopping rule and method of the steady solve.
#[derive(Clone, Copy, Debug)]
pub struct SteadySpec {
    /// Relative residual `|b - A x| / |b|` of the scaled system that counts as converged.
    pub tolerance: Real,
    pub max_iterations: usize,
    /// GMRES restart length (basis vectors kept: restart + 1, each (dim + 1) values per fluid
    /// particle).
    pub restart: usize,
    /// Earlier cycles' corrections each GMRES cycle searches too (loose GMRES; 0: plain).
    pub augment: usize,
    /// Pressure stabilisation `alpha` (`solvers::steady`).
    pub stabilisation: Real,
    /// Edge of the coarse pressure correction's aggregates, in lattice spacings
    /// (`solvers::coarse`; 0: none).
    pub coarse_block: usize,
}

/// Largest GMRES working set (bytes); beyond it the steady solve uses BiCGSTAB, whose eight
/// vectors do not grow with the iterations (about 2x the operator applications of GMRES on
/// a 64^3 rock).
pub const GMRES_BASIS_BYTES: usize = 2 << 30;

impl SteadySpec {
    /// (Loose) GMRES with the restart length when its vectors fit [`GMRES_BASIS_BYTES`],
    /// else BiCGSTAB.
    pub fn method(&self, unknowns: usize) -> Method {
        let gmres = Method::Gmres {
            restart: self.restart,
            augment: self.augment,
        };
        if gmres.working_bytes(unknowns) <= GMRES_BASIS_BYTES {
            gmres
        } else {
            Method::Bicgstab
        }
    }
}

impl SteadySpec {
    /// The stopping rule of a solve that has made `done` iterations already (a resume).
    pub fn stop(&self, done: usize) -> Stop {
        Stop {
            tolerance: self.tolerance,
            max_iterations: self.max_iterations,
            done,
        }
    }
}

impl Default for SteadySpec {
    fn default() -> Self {
        Self {
            tolerance: 1e-3,
            max_iterations: 20_000,
            restart: 30,
            augment: 3,
            stabilisation: 0.001,
            coarse_block: 8,
        }
    }
}

/// What every single-phase run reports along one drive axis (`flow.json`); each solver adds
/// its own keys.
#[derive(serde::Serialize)]
struct PermeabilityResult {
    axis: String,
    solver: &'static str,
    /// Operator applications (steady) or time steps (Lagrangian).
    iterations: usize,
    /// Final relative residual (steady); none for time stepping.
    residual: Option<Real>,
    permeability_m2: Real,
    #[serde(rename = "permeability_mD")]
    permeability_md: Real,
    permeability_reduced: Real,
    permeability_tensor_row_m2: Vec<Real>,
    porosity: Real,
    darcy_velocity_m_per_s: Vec<Real>,
    mean_pore_velocity_m_per_s: Real,
    reynolds: Real,
    reynolds_length_m: Real,
    converged: bool,
    wall_s: Real,
    particles_fluid: usize,
    particles_solid: usize,
    particles_solid_dropped: usize,
    #[serde(skip)]
    units: Units,
}

impl PermeabilityResult {
    /// A permeability that is not finite and positive is a numerical failure (a drive the
    /// scheme cannot carry, or a solve that went wrong), never a result.
    fn require_physical(&self, solver: &str) -> Result<(), NumericsFailure> {
        let k = self.permeability_m2;
        if k.is_finite() && k > 0.0 {
            Ok(())
        } else {
            Err(NumericsFailure(format!(
                "the {solver} run along {} gave a permeability of {k:e} {}, which is not physical",
                self.axis,
                self.units.label("m^2")
            )))
        }
    }

    /// From the Darcy velocity `ud` under the drive `g` along `axis`.
    #[allow(clippy::too_many_arguments)]
    fn new<const D: usize>(
        scene: &Scene<D>,
        axis: usize,
        solver: FlowSolverKind,
        (viscosity, density, g): (Real, Real, Real),
        ud: Vector<D>,
        iterations: usize,
        residual: Option<Real>,
        converged: bool,
        wall_seconds: Real,
    ) -> Self {
        let k = darcy_permeability(viscosity, density, g, ud[axis]);
        let mean_pore_velocity = ud[axis] / scene.porosity;
        let l = pore_length(scene);
        Self {
            axis: axis_name(axis).to_string(),
            solver: solver.name(),
            iterations,
            residual,
            permeability_m2: k,
            permeability_md: millidarcy(k),
            permeability_reduced: k / (scene.spacing * scene.spacing),
            permeability_tensor_row_m2: (0..D)
                .map(|j| darcy_permeability(viscosity, density, g, ud[j]))
                .collect(),
            porosity: scene.porosity,
            darcy_velocity_m_per_s: ud.as_slice().to_vec(),
            mean_pore_velocity_m_per_s: mean_pore_velocity,
            reynolds: mean_pore_velocity.abs() * l * density / viscosity,
            reynolds_length_m: l,
            converged,
            wall_s: wall_seconds,
            particles_fluid: scene.particles.n_fluid,
            particles_solid: scene.particles.n_solid(),
            particles_solid_dropped: scene.report.solid_dropped,
            units: scene.units,
        }
    }

    /// The result's log line: k in m^2 and mD (reduced units: length^2) and spacing^2, and
    /// how it was reached.
    fn log(&self, how: &str) {
        let k = match self.units {
            Units::Si => format!(
                "{:.6e} m^2 = {:.6e} mD",
                self.permeability_m2, self.permeability_md
            ),
            Units::Reduced => format!("{:.6e} length^2", self.permeability_m2),
        };
        info!(
            "k_{} = {k} = {:.6e} spacing^2 ({how}, {:.2} s, {})",
            self.axis,
            self.permeability_reduced,
            self.wall_s,
            if self.converged {
                "converged"
            } else {
                "NOT converged"
            }
        );
    }

    /// This result's keys and the solver's `extra` ones as one JSON object.
    fn with(self, extra: serde_json::Value) -> AxisResult {
        let (row, converged) = (self.permeability_tensor_row_m2.clone(), self.converged);
        let mut json = serde_json::to_value(self).expect("plain data serialises");
        if let (Some(map), serde_json::Value::Object(more)) = (json.as_object_mut(), extra) {
            map.extend(more);
        }
        AxisResult {
            json,
            row,
            converged,
            interrupted: None,
            finished_checkpoint: None,
        }
    }
}

/// One axis's result: its JSON object and its permeability tensor row (m^2).
struct AxisResult {
    json: serde_json::Value,
    row: Vec<Real>,
    converged: bool,
    /// The signal that stopped this axis's run early.
    interrupted: Option<Signal>,
    /// The checkpoint of this axis's finished run: removed once flow.json is written (a run
    /// that cannot write its results, on a full disk, keeps it for `--resume`).
    finished_checkpoint: Option<PathBuf>,
}

pub fn run(s: &FlowSettings) -> anyhow::Result<()> {
    crate::with_dim!(read_scene_dim(&s.scene)?, run_dim(s))
}

fn run_dim<const D: usize>(s: &FlowSettings) -> anyhow::Result<()> {
    interrupt::install();
    let mut scene = read_scene::<D>(&s.scene)?;
    // Single-phase flow sees the wall only to the kernel reach; the rest of the solid (kept
    // for two-phase runs) would only cost time.
    let support = scene.kernel.support_factor() * scene.smoothing_length;
    let dropped = drop_solid_beyond(&mut scene, support)
        .with_context(|| format!("{}: trimming the solid", s.scene.display()))?;
    crate::debug!("{dropped} solid particles beyond the kernel reach are not simulated");
    if scene.particles.n_fluid == 0 {
        bail!("{}: the scene has no fluid particles", s.scene.display());
    }
    if scene.particles.n_solid() == 0 {
        bail!(
            "{}: the scene has no solid particles, so nothing resists the flow and the permeability is unbounded",
            s.scene.display()
        );
    }
    let axes: Vec<usize> = match s.axis.as_deref() {
        None => vec![scene.flow_axis],
        Some("all") => (0..D).collect(),
        Some(a) => vec![Axis::parse_in(a, D)
            .with_context(|| {
                format!(
                    "--axis must be {} or all for a {D}D scene, got {a:?}",
                    Axis::names_in(D)
                )
            })?
            .index()],
    };
    for &a in &axes {
        if !scene.domain.periodic[a] {
            bail!(
                "{}: the scene is not periodic along {} (walls there), so no body-force flow can be driven along it; mesh with --lateral periodic or --axis {}",
                s.scene.display(),
                axis_name(a),
                axis_name(a)
            );
        }
    }
    // The solver: the user's, or by the pore Reynolds number the drive is expected to give.
    let (params, _) = plan_run(&scene, &s.spec, axes[0]);
    let re = expected_pore_reynolds(&scene, &params);
    let solver = s.solver.unwrap_or_else(|| FlowSolverKind::for_reynolds(re));
    if solver == FlowSolverKind::Steady && re >= FlowSolverKind::STEADY_MAX_REYNOLDS {
        warn!("expected pore Reynolds number {re:.3} >= 1: the steady solver leaves inertia out; --solver lagrangian includes it");
    }
    check_memory(s, &scene, solver)?;
    let written = ["", "-x", "-y", "-z"].into_iter().flat_map(|sfx| {
        [
            "flow.json".to_string(),
            format!("history{sfx}.csv"),
            format!("convergence{sfx}.svg"),
            format!("convergence{sfx}.png"),
            format!("state{sfx}.h5"),
            format!("flow{sfx}.vtu"),
            format!("checkpoint{sfx}.h5"),
        ]
    });
    crate::io::refuse_overwriting_input(&s.scene, written.map(|name| s.output.join(name)))?;
    let _output_dir = OutputDir::claim(
        &s.output,
        outdir::Command::Flow,
        Claim {
            force: s.force,
            resume: s.resume,
        },
    )?;
    let many = axes.len() > 1;
    let suffix = |a: usize| {
        if many {
            format!("-{}", axis_name(a))
        } else {
            String::new()
        }
    };
    let mut runs = Vec::new();
    match solver {
        FlowSolverKind::Lagrangian => {
            for &a in &axes {
                runs.push(run_axis(s, &scene, a, &suffix(a))?);
                if runs.last().is_some_and(|r| r.interrupted.is_some()) {
                    break;
                }
            }
        }
        FlowSolverKind::Steady => {
            let start = Instant::now();
            let mut system = StokesSystem::new(
                &scene,
                s.spec.density,
                s.spec.viscosity,
                s.steady.stabilisation,
                s.steady.coarse_block,
            )
            .map_err(|e| NumericsFailure(format!("setting up the steady system: {e}")))?;
            let setup = start.elapsed().as_secs_f64();
            info!(
                "steady Stokes system: {} fluid + {} wall particles, {} unknowns, set up in {setup:.2} s",
                scene.particles.n_fluid,
                scene.particles.n_solid(),
                system.unknowns()
            );
            match system.coarse_aggregates() {
                0 => info!("coarse pressure correction: none"),
                n => info!(
                    "coarse pressure correction: {n} aggregates of {} spacings",
                    s.steady.coarse_block
                ),
            }
            for &a in &axes {
                runs.push(run_axis_steady(
                    s,
                    &scene,
                    &mut system,
                    a,
                    &suffix(a),
                    setup,
                )?);
                if runs.last().is_some_and(|r| r.interrupted.is_some()) {
                    break;
                }
            }
        }
    }
    let interrupted = runs.iter().find_map(|r| r.interrupted);
    let finished: Vec<PathBuf> = runs
        .iter()
        .filter_map(|r| r.finished_checkpoint.clone())
        .collect();
    let result = if interrupted.is_some() {
        json!({
            "axis": if many { "all".to_string() } else { axis_name(axes[0]).to_string() },
            "solver": solver.name(),
            "converged": false,
            "interrupted": true,
            "runs": runs.into_iter().map(|r| r.json).collect::<Vec<_>>(),
        })
    } else if many {
        // k_ij: drive along i, superficial velocity component j.
        let tensor: Vec<Vec<Real>> = runs.iter().map(|r| r.row.clone()).collect();
        let mut asym: Real = 0.0;
        let scale = (0..D).map(|i| tensor[i][i].abs()).fold(0.0, Real::max);
        for i in 0..D {
            for j in 0..D {
                asym = asym.max((tensor[i][j] - tensor[j][i]).abs() / scale);
            }
        }
        let off_diagonal = (0..D)
            .flat_map(|i| (0..D).filter(move |&j| j != i).map(move |j| (i, j)))
            .map(|(i, j)| tensor[i][j].abs() / scale)
            .fold(0.0, Real::max);
        json!({
            "axis": "all",
            "solver": solver.name(),
            "permeability_tensor_m2": tensor,
            "permeability_tensor_mD": tensor.iter().map(|r| r.iter().map(|&k| millidarcy(k)).collect::<Vec<_>>()).collect::<Vec<_>>(),
            "symmetry_error": asym,
            "off_diagonal_ratio": off_diagonal,
            "converged": runs.iter().all(|r| r.converged),
            "runs": runs.into_iter().map(|r| r.json).collect::<Vec<_>>(),
        })
    } else {
        runs.pop().unwrap().json
    };
    let result = describe(result, &s.scene, scene.units)?;
    let path = s.output.join("flow.json");
    write_bytes_atomic(&path, serde_json::to_string_pretty(&result)?.as_bytes())?;
    info!("wrote {}", path.display());
    // Every result is written: the finished runs' checkpoints go.
    for checkpoint in &finished {
        resume::remove(checkpoint)?;
    }
    println!("{}", crate::pipeline::summary::flow_line(&result));
    match interrupted {
        Some(signal) => Err(Interrupted {
            signal,
            message: format!(
                "flow.json (marked interrupted), the history and the last state are in {}{}",
                s.output.display(),
                if axes.iter().any(|&a| s
                    .output
                    .join(format!("checkpoint{}.h5", suffix(a)))
                    .exists())
                {
                    "; run again with --resume to continue from the checkpoint"
                } else {
                    ""
                }
            ),
        }
        .into()),
        None => Ok(()),
    }
}

/// Refuse a run whose estimated memory exceeds `--max-memory` (`pipeline::memory`), before
/// the solver allocates it.
fn check_memory<const D: usize>(
    s: &FlowSettings,
    scene: &Scene<D>,
    solver: FlowSolverKind,
) -> anyhow::Result<()> {
    let n = scene.particles.len() as Real;
    let need = match solver {
        FlowSolverKind::Lagrangian => n * memory::per_particle(D).flow as Real,
        FlowSolverKind::Steady => {
            // Velocity and pressure per fluid particle, and the gauge multiplier.
            let unknowns = scene.particles.n_fluid * (D + 1) + 1;
            n * memory::per_particle(D).steady as Real
                + s.steady.method(unknowns).working_bytes(unknowns) as Real
        }
    };
    memory::check(
        memory::limit(s.max_memory).as_ref(),
        need,
        &format!(
            "{}: the {} run on {} particles",
            s.scene.display(),
            solver.name(),
            scene.particles.len()
        ),
        "mesh a smaller or coarser scene (porekit mesh --crop, --particles-per-voxel)",
    )
}

fn run_axis<const D: usize>(
    s: &FlowSettings,
    scene: &Scene<D>,
    axis: usize,
    suffix: &str,
) -> anyhow::Result<AxisResult> {
    let (params, ctl) = plan_run(scene, &s.spec, axis);
    let g = params.body_acceleration[axis];
    let u = scene.units;
    info!(
        "flow along {}: {} fluid + {} wall particles, g = {:.3e} {}, c = {:.3e} {}, window {:.3e} {}, tolerance {:.1e}",
        axis_name(axis),
        scene.particles.n_fluid,
        scene.particles.n_solid(),
        g,
        u.label("m/s^2"),
        params.sound_speed,
        u.label("m/s"),
        ctl.window.length,
        u.label("s"),
        ctl.tolerance
    );
    let start = Instant::now();
    let checkpoint_path = s.output.join(format!("checkpoint{suffix}.h5"));
    let identity = RunIdentity::new(
        "flow",
        &s.scene,
        (D, axis),
        (scene.particles.len(), scene.particles.n_fluid),
        lagrangian_identity(&params, &ctl, axis),
    );
    let resumed = if s.resume {
        let r = resume::load::<D, Sample>(&checkpoint_path, &identity)?;
        match &r {
            Some(r) => info!(
                "--resume: continuing from {} at step {}",
                checkpoint_path.display(),
                r.state.steps
            ),
            None => info!(
                "--resume: no checkpoint {} (the run along {} finished or never started): starting from rest",
                checkpoint_path.display(),
                axis_name(axis)
            ),
        }
        r
    } else {
        None
    };
    let mut solver = FlowSolver::new(scene, params.clone())
        .map_err(|e| NumericsFailure(format!("setting up the flow: {e}")))?;
    let resumed_from = resumed.as_ref().map(|r| r.state.steps);
    // Wall seconds of the sessions before a resume: the run's wall time counts them.
    let before = resumed
        .as_ref()
        .map_or(0.0, |r| resume::wall_before(&r.file));
    let wall_so_far = || before + start.elapsed().as_secs_f64();
    let resumed = resumed.map(|r| (r.state, r.point));
    let resume_point = resume::start_from(&mut solver, resumed, &checkpoint_path)?;
    let mut last_good = Snapshot::of(&solver);
    let mut history = History::new(
        resume_point
            .as_ref()
            .map_or_else(Vec::new, |p| p.samples.clone()),
        RunProgress::steps("", solver.steps, ctl.max_steps),
        ("dk/k", darcy_velocity_change),
        ctl.window.samples,
        ctl.tolerance,
    );
    let mut schedule = Schedule::new(s.checkpoint_every);
    let mut checkpoint_error = None;
    let mut on_point = |sv: &FlowSolver<D>, point: PointRef<'_, Sample>| {
        if !schedule.due_or_stopping() {
            return ControlFlow::Continue(());
        }
        match resume::write(
            &checkpoint_path,
            &identity,
            &sv.save(),
            point,
            &Default::default(),
            wall_so_far(),
        ) {
            Ok(()) => {
                schedule.written();
                ControlFlow::Continue(())
            }
            Err(e) => {
                checkpoint_error = Some(e);
                ControlFlow::Break(())
            }
        }
    };
    let outcome = solver.run_to_steady_from(
        &ctl,
        resume_point,
        |sv, smp| {
            last_good = Snapshot::of(sv);
            history.record(smp.step, smp, || {
                format!(
                    "t = {:.4e} {}  U_D = {:.4e} {}  k = {:.4e} {}",
                    smp.time,
                    u.label("s"),
                    smp.darcy_velocity,
                    u.label("m/s"),
                    darcy_permeability(params.viscosity, params.density, g, smp.darcy_velocity),
                    u.label("m^2")
                )
            });
            match interrupt::requested() {
                Some(_) => ControlFlow::Break(()),
                None => ControlFlow::Continue(()),
            }
        },
        &mut on_point,
    );
    let history = history.finish();
    if let Some(e) = checkpoint_error {
        return Err(e);
    }
    let state_path = s.output.join(format!("state{suffix}.h5"));
    let outcome = match outcome {
        Ok(o) => o,
        Err(e) => {
            let failed_at = solver.steps;
            write_state(
                &state_path,
                scene,
                &last_good,
                &params,
                axis,
                &lagrangian_parameters(&ctl),
            )?;
            write_flow_history(&s.output.join(format!("history{suffix}.csv")), &history)?;
            return Err(NumericsFailure(format!("the flow went unstable at step {failed_at}: {e}; the last good state (step {}) is in {}", last_good.step, state_path.display())).into());
        }
    };
    let wall = wall_so_far();
    let ud = solver.darcy_velocity();
    let mu = params.viscosity;
    let steps = solver.steps;
    let core = PermeabilityResult::new(
        scene,
        axis,
        FlowSolverKind::Lagrangian,
        (mu, params.density, g),
        ud,
        steps,
        None,
        outcome.converged,
        wall,
    );
    let re = core.reynolds;
    if re > 0.1 {
        warn!("pore Reynolds number {re:.3} > 0.1: inertia may bias the permeability; lower --acceleration");
    }
    if !outcome.converged && !outcome.interrupted {
        warn!(
            "not converged within --max-steps {}: the permeability is not at steady state",
            ctl.max_steps
        );
    }
    let n_fluid = scene.particles.n_fluid;
    core.log(&format!("{steps} steps"));
    write_flow_history(
        &s.output.join(format!("history{suffix}.csv")),
        &outcome.samples,
    )?;
    let k_history: Vec<(usize, Real)> = outcome
        .samples
        .iter()
        .map(|x| {
            (
                x.step,
                darcy_permeability(mu, params.density, g, x.darcy_velocity),
            )
        })
        .collect();
    let status = RunStatus {
        converged: outcome.converged,
        interrupted: outcome.interrupted,
    };
    let title = format!("Lagrangian flow along {}", axis_name(axis));
    write_figure(
        &lagrangian_convergence_figure(&title, &k_history, ctl.tolerance, status, u),
        &s.output.join(format!("convergence{suffix}")),
    )?;
    let snap = Snapshot::of(&solver);
    write_state(
        &state_path,
        scene,
        &snap,
        &params,
        axis,
        &lagrangian_parameters(&ctl),
    )?;
    let interrupted = interrupt::requested().filter(|_| outcome.interrupted);
    let mut finished_checkpoint = None;
    if interrupted.is_none() {
        core.require_physical("Lagrangian").map_err(|e| {
            NumericsFailure(format!(
                "{e} (Mach number {:.2}: lower --acceleration); the last state is in {}",
                core.mean_pore_velocity_m_per_s / params.sound_speed,
                state_path.display()
            ))
        })?;
        finished_checkpoint = Some(checkpoint_path.clone());
    } else if checkpoint_path.exists() {
        info!(
            "wrote {} (step {}): --resume continues from it",
            checkpoint_path.display(),
            solver.steps
        );
    }
    if s.vtk {
        write_flow_vtu(&s.output.join(format!("flow{suffix}.vtu")), scene, &snap)?;
    }
    let mut result = core.with(json!({
        "interrupted": interrupted.is_some(),
        "resumed_from_step": resumed_from,
        "steps": steps,
        "simulated_time_s": solver.time,
        "particle_steps_per_s": n_fluid as Real * steps as Real / wall,
        "neighbor_builds": solver.neighbor_builds,
        "neighbor_skin_m": params.skin,
        "sweeps_per_step": if params.one_sweep() { 1 } else { 2 },
        "cell_reynolds": params.sound_speed * scene.smoothing_length / params.kinematic_viscosity(),
        "step_wall_s": solver.timings,
        (mass_density_key("density", D)): params.density,
        "viscosity_pa_s": mu,
        "body_acceleration_m_per_s2": g,
        "sound_speed_m_per_s": params.sound_speed,
        "mach": solver.max_speed() / params.sound_speed,
        "background_pressure_pa": params.background_pressure,
        "transport_background_pressure_pa": params.transport_pressure,
        "max_density_error": solver.max_density_error().1,
        "tolerance": ctl.tolerance,
        "window_s": ctl.window.length,
    }));
    result.interrupted = interrupted;
    result.finished_checkpoint = finished_checkpoint;
    Ok(result)
}

/// A steady solve along `axis` on the shared system.
fn run_axis_steady<const D: usize>(
    s: &FlowSettings,
    scene: &Scene<D>,
    system: &mut StokesSystem<D>,
    axis: usize,
    suffix: &str,
    setup_seconds: Real,
) -> anyhow::Result<AxisResult> {
    let (params, _) = plan_run(scene, &s.spec, axis);
    let g = params.body_acceleration[axis];
    let (mu, rho) = (params.viscosity, params.density);
    let method = s.steady.method(system.unknowns());
    let checkpoint_path = s.output.join(format!("checkpoint{suffix}.h5"));
    let resumed = if s.resume {
        resume_point(
            &checkpoint_path,
            system.unknowns(),
            method,
            s.steady.coarse_block,
            axis,
        )?
    } else {
        None
    };
    let stop = s.steady.stop(resumed.as_ref().map_or(0, |c| c.iterations));
    let u = scene.units;
    info!(
        "steady flow along {}: g = {g:.3e} {}, relative residual tolerance {:.1e}",
        axis_name(axis),
        u.label("m/s^2"),
        stop.tolerance
    );
    let start = Instant::now();
    // Wall seconds of the sessions before a resume: the solve's wall time counts them.
    let before = resumed.as_ref().map_or(0.0, |c| c.wall_s);
    let wall_so_far = || before + start.elapsed().as_secs_f64();
    let mut progress = RunProgress::residual("");
    let mut history: Vec<Progress> = Vec::new();
    // The last point to resume from, kept for the checkpoint written on a stop signal.
    let mut restart_point: Option<Checkpoint> = resumed.clone();
    let mut schedule = Schedule::new(s.checkpoint_every);
    let mut checkpoint_error = None;
    let guess = resumed.as_ref().map(|c| c.unknowns.as_slice());
    let directions = resumed
        .as_ref()
        .map_or_else(Vec::new, |c| c.directions.clone());
    let sol = system.solve(
        params.body_acceleration,
        guess,
        directions,
        method,
        stop,
        axis,
        |p, point| {
            history.push(*p);
            let measure = Measure {
                name: "residual",
                value: Some(p.residual),
                tolerance: stop.tolerance,
            };
            progress.update(p.iteration, measure, || {
                p.darcy_velocity.map_or(String::new(), |ud| {
                    let k = darcy_permeability(mu, rho, g, ud);
                    format!("k = {k:.5e} {}", u.label("m^2"))
                })
            });
            let stopping = interrupt::requested().is_some();
            if let Some(point) = point {
                let due = schedule.due();
                // Copy the iterate only when it is written or kept: every GMRES restart (the
                // exact point a stop mid-cycle goes back to), or a BiCGSTAB iteration that is
                // due or stopping.
                if point.exact || due || stopping {
                    let c = Checkpoint {
                        iterations: p.iteration,
                        method: checkpoint_name(method, s.steady.coarse_block),
                        tolerance: stop.tolerance,
                        axis,
                        unknowns: point.x.to_vec(),
                        directions: point.directions.to_vec(),
                        wall_s: wall_so_far(),
                    };
                    if due {
                        if let Err(e) = write_checkpoint(&checkpoint_path, &c) {
                            checkpoint_error = Some(e);
                            return ControlFlow::Break(());
                        }
                        schedule.written();
                    }
                    restart_point = Some(c);
                }
            }
            if stopping {
                ControlFlow::Break(())
            } else {
                ControlFlow::Continue(())
            }
        },
    );
    drop(progress);
    if let Some(e) = checkpoint_error {
        return Err(e.into());
    }
    let interrupted = interrupt::requested().filter(|_| sol.outcome.interrupted);
    if interrupted.is_some() {
        match &restart_point {
            Some(c) => {
                let c = Checkpoint {
                    wall_s: wall_so_far(),
                    ..c.clone()
                };
                write_checkpoint(&checkpoint_path, &c)?;
                info!(
                    "wrote {} (iteration {}): --resume continues from it",
                    checkpoint_path.display(),
                    c.iterations
                );
            }
            None => info!("stopped before the first restart point: no checkpoint to resume from"),
        }
    }
    let wall = wall_so_far();
    let ud = sol.darcy_velocity;
    let out = sol.outcome;
    let core = PermeabilityResult::new(
        scene,
        axis,
        FlowSolverKind::Steady,
        (mu, rho, g),
        ud,
        out.iterations,
        Some(out.residual),
        out.converged,
        wall,
    );
    // Relative change of k over the last iterations: how settled k is beside the residual.
    let k_change = permeability_change(&history, K_CHANGE_ITERATIONS);
    if !out.converged && !out.interrupted {
        warn!(
            "steady solve not converged within --max-iterations {}: relative residual {:.2e} > {:.1e}",
            stop.max_iterations, out.residual, stop.tolerance
        );
    }
    let mut finished_checkpoint = None;
    if interrupted.is_none() {
        core.require_physical("steady").map_err(|e| {
            NumericsFailure(format!(
                "{e} (relative residual {:.2e} after {} iterations)",
                out.residual, out.iterations
            ))
        })?;
        // A finished solve needs no checkpoint (a stale one would be resumed by mistake): it
        // is removed once the results are written.
        finished_checkpoint = Some(checkpoint_path.clone());
    }
    let n_fluid = scene.particles.n_fluid;
    core.log(&format!(
        "{} iterations, residual {:.2e}",
        out.iterations, out.residual
    ));
    write_steady_history(
        &s.output.join(format!("history{suffix}.csv")),
        &history,
        |u| darcy_permeability(mu, rho, g, u),
    )?;
    let rows: Vec<(usize, Real, Option<Real>)> = history
        .iter()
        .map(|p| {
            let k = p.darcy_velocity.map(|u| darcy_permeability(mu, rho, g, u));
            (p.iteration, p.residual, k)
        })
        .collect();
    let status = RunStatus {
        converged: out.converged,
        interrupted: out.interrupted,
    };
    let title = format!("steady Stokes solve along {}", axis_name(axis));
    write_figure(
        &steady_convergence_figure(&title, &rows, stop.tolerance, status, u),
        &s.output.join(format!("convergence{suffix}")),
    )?;
    let snap = steady_snapshot(scene, &sol, system.rest_number_density());
    write_state(
        &s.output.join(format!("state{suffix}.h5")),
        scene,
        &snap,
        &params,
        axis,
        &steady_parameters(&s.steady, method),
    )?;
    if s.vtk {
        write_flow_vtu(&s.output.join(format!("flow{suffix}.vtu")), scene, &snap)?;
    }
    let mut result = core.with(json!({
        "interrupted": interrupted.is_some(),
        "resumed_from_iteration": resumed.as_ref().map(|c| c.iterations),
        "permeability_change_last_10_iterations": k_change,
        "steps": 0,
        "simulated_time_s": 0.0,
        "setup_s": setup_seconds,
        "particle_iterations_per_s": n_fluid as Real * out.iterations as Real / wall,
        "unknowns": system.unknowns(),
        "krylov": krylov_name(method),
        "coarse_block": s.steady.coarse_block,
        "coarse_aggregates": system.coarse_aggregates(),
        "pressure_stabilisation": s.steady.stabilisation,
        "pressure_gauge_share": sol.gauge_share,
        (mass_density_key("density", D)): rho,
        "viscosity_pa_s": mu,
        "body_acceleration_m_per_s2": g,
        "tolerance": stop.tolerance,
    }));
    result.interrupted = interrupted;
    result.finished_checkpoint = finished_checkpoint;
    Ok(result)
}

/// The checkpoint at `path` to resume from, checked against this solve; `None` (a fresh
/// start, said in the log) when there is none.
fn resume_point(
    path: &Path,
    unknowns: usize,
    method: Method,
    coarse_block: usize,
    axis: usize,
) -> anyhow::Result<Option<Checkpoint>> {
    if !path.exists() {
        info!(
            "--resume: no checkpoint {} (the solve along {} finished or never started): solving from zero",
            path.display(),
            axis_name(axis)
        );
        return Ok(None);
    }
    let c = read_checkpoint(path)?;
    let name = checkpoint_name(method, coarse_block);
    if c.unknowns.len() != unknowns || c.method != name || c.axis != axis {
        bail!(
            "{}: the checkpoint is of another solve ({} unknowns, {}, axis {}; this one has {unknowns}, {name}, axis {}): resume with the scene and flags it was written with, or delete it",
            path.display(),
            c.unknowns.len(),
            c.method,
            axis_name(c.axis.min(2)),
            axis_name(axis)
        );
    }
    info!(
        "--resume: continuing from {} at iteration {}{}",
        path.display(),
        c.iterations,
        if method == Method::Bicgstab {
            " (BiCGSTAB restarts its recurrence there: the result agrees within the tolerance, not bit for bit)"
        } else {
            ""
        }
    );
    Ok(Some(c))
}

/// The steady solution as a state snapshot (scene order; number density at rest).
fn steady_snapshot<const D: usize>(
    scene: &Scene<D>,
    sol: &StokesSolution<D>,
    rest_number_density: Real,
) -> Snapshot<D> {
    let n = scene.particles.len();
    let mut velocity = sol.velocity.clone();
    velocity.extend_from_slice(&sol.wall_velocity);
    let mut pressure = sol.pressure.clone();
    pressure.extend_from_slice(&sol.wall_pressure);
    let mut phase = vec![0; scene.particles.n_fluid];
    phase.resize(n, state::SOLID_PHASE);
    Snapshot {
        step: 0,
        time: 0.0,
        positions: scene.particles.positions.clone(),
        velocity,
        number_density: vec![rest_number_density; n],
        pressure,
        phase,
    }
}

/// Iterations over which flow.json reports the steady solve's change of k.
const K_CHANGE_ITERATIONS: usize = 10;

/// `|U_last - U_earlier| / |U_last|` between the last iterate with a Darcy velocity and the
/// one `iterations` before it (NaN when the history is shorter): the relative change of k.
fn permeability_change(history: &[Progress], iterations: usize) -> Real {
    let with_u: Vec<(usize, Real)> = history
        .iter()
        .filter_map(|p| p.darcy_velocity.map(|u| (p.iteration, u)))
        .collect();
    let Some(&(last_it, last)) = with_u.last() else {
        return Real::NAN;
    };
    let earlier = with_u
        .iter()
        .rev()
        .find(|(it, _)| it + iterations <= last_it)
        .map(|&(_, u)| u);
    match earlier {
        Some(u) if last != 0.0 => ((last - u) / last).abs(),
        _ => Real::NAN,
    }
}

/// Phase legend of a single-phase state file.
const FLOW_PHASE_LEGEND: &str = "0 fluid, 2 solid";

/// State file of a flow run: the snapshot plus the run parameters (`solver_parameters`: the
/// solver's own, after the shared [`state::flow_parameters`]).
fn write_state<const D: usize>(
    path: &Path,
    scene: &Scene<D>,
    snap: &Snapshot<D>,
    params: &FlowParams<D>,
    axis: usize,
    solver_parameters: &[(&'static str, AttrValue)],
) -> anyhow::Result<()> {
    let mut parameters = state::flow_parameters(params, axis);
    parameters.extend_from_slice(solver_parameters);
    let record = state::RunRecord {
        run: "flow",
        phase_legend: FLOW_PHASE_LEGEND,
        parameters: &parameters,
    };
    state::write_state(path, scene, snap, &record)
}

/// What a Lagrangian checkpoint must match: the shared parameters and the sampling window
/// (the stopping rule may change between a run and its resume).
fn lagrangian_identity<const D: usize>(
    params: &FlowParams<D>,
    ctl: &crate::solvers::plan::SteadyControl,
    axis: usize,
) -> Vec<(&'static str, AttrValue)> {
    let mut p = state::flow_parameters(params, axis);
    p.extend([
        ("window_s", AttrValue::F64(ctl.window.length)),
        ("window_samples", AttrValue::U64(ctl.window.samples as u64)),
    ]);
    p
}

/// The `/parameters` of a Lagrangian run beyond the shared ones.
fn lagrangian_parameters(
    ctl: &crate::solvers::plan::SteadyControl,
) -> Vec<(&'static str, AttrValue)> {
    vec![
        (
            "solver",
            AttrValue::Str(FlowSolverKind::Lagrangian.name().into()),
        ),
        ("tolerance", AttrValue::F64(ctl.tolerance)),
        ("window_s", AttrValue::F64(ctl.window.length)),
        ("max_steps", AttrValue::U64(ctl.max_steps as u64)),
    ]
}

/// The `/parameters` of a steady solve beyond the shared ones.
fn steady_parameters(spec: &SteadySpec, method: Method) -> Vec<(&'static str, AttrValue)> {
    vec![
        (
            "solver",
            AttrValue::Str(FlowSolverKind::Steady.name().into()),
        ),
        ("tolerance", AttrValue::F64(spec.tolerance)),
        ("max_iterations", AttrValue::U64(spec.max_iterations as u64)),
        ("krylov", AttrValue::Str(krylov_name(method))),
        ("pressure_stabilisation", AttrValue::F64(spec.stabilisation)),
        ("coarse_block", AttrValue::U64(spec.coarse_block as u64)),
    ]
}

/// The solve a checkpoint belongs to: its Krylov method and coarse correction, which
/// together define the iterate it stores (`A M^-1 u = b` is solved for `u`).
fn checkpoint_name(method: Method, coarse_block: usize) -> String {
    format!("{} coarse {coarse_block}", krylov_name(method))
}

/// The Krylov method as flow.json, state files and checkpoints name it: `gmres(RESTART)`,
/// `lgmres(RESTART,AUGMENT)` or `bicgstab`.
fn krylov_name(method: Method) -> String {
    match method {
        Method::Gmres {
            restart,
            augment: 0,
        } => format!("gmres({restart})"),
        Method::Gmres { restart, augment } => format!("lgmres({restart},{augment})"),
        Method::Bicgstab => "bicgstab".to_string(),
    }
}

fn write_flow_vtu<const D: usize>(
    path: &Path,
    scene: &Scene<D>,
    snap: &Snapshot<D>,
) -> anyhow::Result<()> {
    let positions = flatten(&snap.positions);
    let velocity = flatten(&snap.velocity);
    let kind = scene.particles.kinds();
    let fields = [
        ("kind", FieldRef::U8(&kind)),
        ("velocity", FieldRef::Vector(&velocity)),
        ("pressure", FieldRef::Scalar(&snap.pressure)),
        ("number_density", FieldRef::Scalar(&snap.number_density)),
    ];
    crate::io::vtk::write_vtu(path, D, &positions, &fields)?;
    info!("wrote {}", path.display());
    Ok(())
}
