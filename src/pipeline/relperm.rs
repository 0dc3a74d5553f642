//! `porekit relperm`: scene -> two-phase SPH -> relative permeability, residual saturation,
//! recovery factor (relperm.json, relperm.csv, kr and recovery plots, optional .pvd series).

use crate::analysis::relperm::{
    convergence_shortfalls, displacement_kr_warnings, kr_crossings, pore_volumes_injected,
    recovery_factor, steady_state_kr_warnings, wetting_saturation, KrCrossing,
};
use crate::analysis::{darcy_permeability, millidarcy, Section};
use crate::io::checkpoint::{Array, LoadedCheckpoint};
use crate::io::plot::write_figure;
use crate::io::scene_file::{read_scene, read_scene_dim};
use crate::io::table::{write_relperm_csv, RelpermRow};
use crate::io::vtk::VtuSeries;
use crate::io::{write_bytes_atomic, AttrValue, FieldRef};
use crate::math::{axis_name, Real};
use crate::physics::pairforce::DEFAULT_PAIR_CUTOFF;
use crate::physics::Fluid;
use crate::pipeline::describe::describe;
use crate::pipeline::figures::{kr_figure, recovery_figure, EndPoint, KrCurves, RunStatus};
use crate::pipeline::flow::SteadySpec;
use crate::pipeline::interrupt::{self, Interrupted};
use crate::pipeline::memory;
use crate::pipeline::outdir::{self, Claim, OutputDir};
use crate::pipeline::progress::{History, Measure, RunProgress};
use crate::pipeline::resume::{self, Resumed, RunIdentity, Schedule};
use crate::pipeline::state::{self, flatten, Snapshot};
use crate::pipeline::NumericsFailure;
use crate::scene::Scene;
use crate::seeding::drop_solid_beyond;
use crate::solvers::flow::darcy_velocity_change;
use crate::solvers::integrator::{FlowSolver, StepTimings, TwoPhaseSolver};
use crate::solvers::params::FlowParams;
use crate::solvers::params::{Interface, TwoPhaseParams};
use crate::solvers::plan::{
    displacement_window, expected_pore_reynolds, plan_run, plan_two_phase, steady_state_window,
    RunSpec, TwoPhaseSpec,
};
use crate::solvers::relperm::{
    displacement_phases, flux_change, run_displacement_from, run_steady_state_from,
    saturation_change, wetting_first_phases, TwoPhaseControl, TwoPhaseSample,
};
use crate::solvers::sampler::{PointRef, Row};
use crate::solvers::steady::StokesSystem;
use crate::solvers::FlowSolverKind;
use crate::units::Units;
use crate::{info, warn};
use anyhow::bail;
use serde::Serialize;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Which experiment.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Process {
    /// The non-wetting fluid invades from the inlet buffer.
    Drainage,
    /// The wetting fluid invades from the inlet buffer.
    Imbibition,
    /// Periodic co-current flow at fixed saturations.
    SteadyState,
}

impl Process {
    pub fn name(self) -> &'static str {
        match self {
            Process::Drainage => "drainage",
            Process::Imbibition => "imbibition",
            Process::SteadyState => "steady-state",
        }
    }
}

#[derive(Clone, Debug)]
pub struct RelpermSettings {
    pub scene: PathBuf,
    pub output: PathBuf,
    pub process: Process,
    pub wetting: Fluid,
    pub nonwetting: Fluid,
    /// Interfacial tension (N/m, or reduced units).
    pub sigma: Real,
    /// Through the invading phase (displacements) or the wetting phase (steady state), deg.
    pub contact_angle_deg: Real,
    pub saturations: Vec<Real>,
    pub acceleration: Option<Real>,
    pub capillary_number: Real,
    /// Single-phase permeability of the section (m^2); `None`: measured first.
    pub permeability: Option<Real>,
    pub tolerance: Real,
    pub max_steps: usize,
    pub pair_cutoff: Real,
    pub vtk: bool,
    /// Displacements with --vtk: every this many samples a frame (at least 1).
    pub frame_every: usize,
    /// kr on a log axis in kr.svg/kr.png.
    pub kr_log: bool,
    /// Continue from the output directory's checkpoint.
    pub resume: bool,
    /// Wall seconds between checkpoints (0: at every sample).
    pub checkpoint_every: Real,
    /// Replace the files of an earlier run in the output directory.
    pub force: bool,
    /// `--max-memory` (bytes); `None`: the default share of the RAM.
    pub max_memory: Option<u64>,
}

pub fn run(s: &RelpermSettings) -> anyhow::Result<()> {
    crate::with_dim!(read_scene_dim(&s.scene)?, run_dim(s))
}

fn run_dim<const D: usize>(s: &RelpermSettings) -> anyhow::Result<()> {
    interrupt::install();
    let scene = read_scene::<D>(&s.scene)?;
    if scene.particles.n_fluid == 0 {
        bail!("{}: the scene has no fluid particles", s.scene.display());
    }
    let axis = scene.flow_axis;
    if !scene.domain.periodic[axis] {
        bail!(
            "{}: the scene is not periodic along its flow axis {}",
            s.scene.display(),
            axis_name(axis)
        );
    }
    if s.process != Process::SteadyState && scene.buffer_layers == 0 {
        bail!(
            "{}: buffer_layers = 0: a {} needs an inlet buffer to hold the invading fluid; mesh with --buffer N (N >= 2), or use --process steady-state",
            s.scene.display(),
            s.process.name()
        );
    }
    let kernel_warning = narrow_kernel_warning(&scene);
    if let Some(w) = &kernel_warning {
        warn!("{w}");
    }
    // The far pair lists grow with the cutoff to the power of the dimension.
    let pairs = (s.pair_cutoff / DEFAULT_PAIR_CUTOFF)
        .powi(D as i32)
        .max(1.0);
    memory::check(
        memory::limit(s.max_memory).as_ref(),
        scene.particles.len() as Real * memory::per_particle(D).relperm as Real * pairs,
        &format!(
            "{}: the two-phase run on {} particles",
            s.scene.display(),
            scene.particles.len()
        ),
        "mesh a smaller or coarser scene (porekit mesh --crop, --particles-per-voxel), or a smaller --pair-cutoff",
    )?;
    let written = [
        "relperm.json",
        "relperm.csv",
        "state.h5",
        "kr.svg",
        "kr.png",
        "recovery.svg",
        "recovery.png",
        "series.pvd",
    ];
    crate::io::refuse_overwriting_input(&s.scene, written.map(|name| s.output.join(name)))?;
    let _output_dir = OutputDir::claim(
        &s.output,
        outdir::Command::Relperm,
        Claim {
            force: s.force,
            resume: s.resume,
        },
    )?;
    let start = Instant::now();
    let section = Section::of(&scene);
    let mut checkpoints = Checkpoints {
        path: s.output.join("checkpoint.h5"),
        identity: RunIdentity::new(
            s.process.name(),
            &s.scene,
            (D, axis),
            (scene.particles.len(), scene.particles.n_fluid),
            Vec::new(),
        ),
        resumed: None,
        started: start,
        before: 0.0,
    };
    if s.resume {
        checkpoints.resumed = resume::open(&checkpoints.path, &checkpoints.identity)?;
        checkpoints.before = checkpoints
            .resumed
            .as_ref()
            .map_or(0.0, resume::wall_before);
        if checkpoints.resumed.is_none() {
            info!(
                "--resume: no checkpoint {} (the run finished or never started): starting from the beginning",
                checkpoints.path.display()
            );
        }
    }
    // A resumed run goes on with the permeability it was started with (a different
    // --permeability is refused with the other parameters).
    let k = match (s.permeability, &checkpoints.resumed) {
        (Some(k), _) => k,
        (None, Some(file)) => match resume::parameter(file, "permeability_m2")? {
            AttrValue::F64(k) => *k,
            other => bail!(
                "{}: parameter permeability_m2 is {other:?}, expected a real number",
                file.path.display()
            ),
        },
        (None, None) => single_phase_permeability(&scene, &section, &s.wetting)?,
    };
    match scene.units {
        Units::Si => info!(
            "section permeability k = {:.4e} m^2 = {:.4e} mD (single phase)",
            k,
            millidarcy(k)
        ),
        Units::Reduced => info!("section permeability k = {k:.4e} length^2 (single phase)"),
    }
    let mut result = match s.process {
        Process::SteadyState => steady_state(s, &scene, &section, k, &mut checkpoints)?,
        _ => displacement(s, &scene, &section, k, &mut checkpoints)?,
    };
    result.warnings.extend(kernel_warning);
    let path = s.output.join("relperm.json");
    // Through a `Value`, whose map writes the keys in sorted order.
    let json = describe(serde_json::to_value(&result)?, &s.scene, scene.units)?;
    write_bytes_atomic(&path, serde_json::to_string_pretty(&json)?.as_bytes())?;
    info!("wrote {}", path.display());
    println!("{}", crate::pipeline::summary::relperm_line(&json));
    match interrupt::requested().filter(|_| result.interrupted) {
        Some(signal) => Err(Interrupted {
            signal,
            message: format!(
                "the results so far, marked interrupted, are in {}{}",
                s.output.display(),
                if checkpoints.path.exists() {
                    "; run again with --resume to continue from the checkpoint"
                } else {
                    ""
                }
            ),
        }
        .into()),
        None => resume::remove(&checkpoints.path),
    }
}

/// Where a relperm run keeps its checkpoint, what it must match, and the checkpoint a
/// `--resume` found (checked but for the parameters, which need the permeability first).
struct Checkpoints {
    path: PathBuf,
    identity: RunIdentity,
    resumed: Option<LoadedCheckpoint>,
    /// When this session started, and the wall seconds of the sessions before it (from the
    /// checkpoint a `--resume` found): the run's wall time counts both.
    started: Instant,
    before: Real,
}

impl Checkpoints {
    /// Wall seconds of the run so far, the sessions before a resume included.
    fn wall_s(&self) -> Real {
        self.before + self.started.elapsed().as_secs_f64()
    }

    /// The state and resume point of the checkpoint found, checked against `parameters`
    /// (which become those of the checkpoints this run writes).
    fn take_up<const D: usize>(
        &mut self,
        parameters: Vec<(&'static str, AttrValue)>,
    ) -> anyhow::Result<Option<Resumed<D, TwoPhaseSample>>> {
        self.identity.parameters = parameters;
        match self.resumed.take() {
            Some(file) => {
                let r = resume::take_up::<D, TwoPhaseSample>(file, &self.identity)?;
                info!(
                    "--resume: continuing from {} at step {}",
                    self.path.display(),
                    r.state.steps
                );
                Ok(Some(r))
            }
            None => Ok(None),
        }
    }

    /// The resume-point hook of a run: a checkpoint when one is due or a stop signal came,
    /// with `extra`; a write error is kept in `error` and ends the run.
    fn writer<'a, const D: usize>(
        &'a self,
        schedule: &'a mut Schedule,
        extra: &'a resume::Extra<'a>,
        error: &'a mut Option<anyhow::Error>,
    ) -> impl FnMut(&TwoPhaseSolver<D>, PointRef<'_, TwoPhaseSample>) -> ControlFlow<()> + 'a {
        move |sv, point| {
            if !schedule.due_or_stopping() {
                return ControlFlow::Continue(());
            }
            let wall_s = self.wall_s();
            match resume::write(&self.path, &self.identity, &sv.save(), point, extra, wall_s) {
                Ok(()) => {
                    schedule.written();
                    ControlFlow::Continue(())
                }
                Err(e) => {
                    *error = Some(e);
                    ControlFlow::Break(())
                }
            }
        }
    }
}

/// What a relperm checkpoint must match: the shared flow parameters, the second phase and
/// the interface, the permeability the drive was planned with, the sampling window and, for
/// steady state, the saturations.
fn two_phase_identity<const D: usize>(
    s: &RelpermSettings,
    params: &TwoPhaseParams<D>,
    ctl: &TwoPhaseControl,
) -> Vec<(&'static str, AttrValue)> {
    let mut p = state::flow_parameters(&params.flow, ctl.section.axis);
    p.extend(interface_parameters::<D>(&params.interface));
    p.extend([
        ("permeability_m2", AttrValue::F64(ctl.k)),
        ("window_s", AttrValue::F64(ctl.window.length)),
        ("window_samples", AttrValue::U64(ctl.window.samples as u64)),
    ]);
    if s.process == Process::SteadyState {
        p.push(("saturations", AttrValue::Str(saturation_list(s))));
    }
    p
}

/// The interface parameters as state files and checkpoints record them.
fn interface_parameters<const D: usize>(interface: &Interface) -> Vec<(&'static str, AttrValue)> {
    // Destructured without `..` so that a new interface parameter fails to compile here.
    let Interface {
        density,
        viscosity,
        sigma,
        contact_angle_deg,
        pair_cutoff,
    } = *interface;
    let phase1_density = if D == 3 {
        "phase1_density_kg_per_m3"
    } else {
        "phase1_density_kg_per_m2"
    };
    vec![
        (phase1_density, AttrValue::F64(density)),
        ("phase1_viscosity_pa_s", AttrValue::F64(viscosity)),
        ("interfacial_tension_n_per_m", AttrValue::F64(sigma)),
        (
            "contact_angle_phase0_deg",
            AttrValue::F64(contact_angle_deg),
        ),
        ("pair_cutoff_spacings", AttrValue::F64(pair_cutoff)),
    ]
}

/// `--saturations` as state files and checkpoints record it.
fn saturation_list(s: &RelpermSettings) -> String {
    let list: Vec<String> = s.saturations.iter().map(|x| x.to_string()).collect();
    list.join(",")
}

/// Go on unless a stop signal has come.
fn keep_going() -> ControlFlow<()> {
    match interrupt::requested() {
        Some(_) => ControlFlow::Break(()),
        None => ControlFlow::Continue(()),
    }
}

/// What relperm.json reports: the keys of every process, then the process's own.
#[derive(Serialize)]
struct RelpermResult {
    process: &'static str,
    contact_angle_deg: Real,
    /// The phase the contact angle is measured through.
    contact_angle_through: &'static str,
    /// `mu U / sigma` of the final flow (the largest over a steady-state run's points).
    capillary_number: Real,
    viscosity_ratio: Real,
    density_ratio: Real,
    kr_crossing: Option<KrCrossing>,
    converged: bool,
    /// A stop signal ended the run early (the results are those reached by then).
    interrupted: bool,
    /// The step a `--resume` took the run up at (of the saturation point under way, for
    /// steady state); none for a run from the start.
    resumed_from_step: Option<usize>,
    /// Single-phase permeability of the section.
    permeability_m2: Real,
    #[serde(rename = "permeability_mD")]
    permeability_md: Real,
    warnings: Vec<String>,
    wall_s: Real,
    #[serde(flatten)]
    by_process: ProcessResult,
}

#[derive(Serialize)]
#[serde(untagged)]
enum ProcessResult {
    Displacement(DisplacementResult),
    SteadyState(SteadyStateResult),
}

/// The keys of a drainage or imbibition.
#[derive(Serialize)]
struct DisplacementResult {
    /// The capillary number the drive was chosen for (none with a given acceleration).
    capillary_number_target: Option<Real>,
    /// Wetting saturation of the section at the start.
    initial_saturation: Real,
    /// Saturation of the displaced phase at the end.
    residual_saturation: Real,
    residual_phase: &'static str,
    final_saturation_wetting: Real,
    recovery_factor: Real,
    breakthrough_time_s: Option<Real>,
    steps: usize,
    step_wall_s: StepTimings,
    neighbor_builds: usize,
    wall_field_fits: Real,
    simulated_time_s: Real,
    body_acceleration_m_per_s2: Real,
    sound_speed_m_per_s: Real,
    interfacial_tension_n_per_m: Real,
    particles_fluid: usize,
    particles_solid: usize,
    particle_steps_per_s: Real,
}

/// A key of every relperm.json that a steady-state run has no value for (written as null).
#[derive(Serialize)]
struct NotMeasured;

/// The keys of a steady-state run.
#[derive(Serialize)]
struct SteadyStateResult {
    initial_saturation: NotMeasured,
    residual_saturation: NotMeasured,
    recovery_factor: NotMeasured,
    breakthrough_time_s: NotMeasured,
    points: Vec<SteadyStatePoint>,
}

/// One saturation of a steady-state run.
#[derive(Serialize)]
struct SteadyStatePoint {
    saturation_wetting: Real,
    kr_wetting: Real,
    kr_nonwetting: Real,
    flux_wetting_m_per_s: Real,
    flux_nonwetting_m_per_s: Real,
    converged: bool,
    steps: usize,
    step_wall_s: StepTimings,
    capillary_number: Real,
}

impl SteadyStatePoint {
    /// The point whose summary sample is `x` (phase 0 wetting).
    fn of(
        x: &TwoPhaseSample,
        converged: bool,
        step_wall_s: StepTimings,
        capillary_number: Real,
    ) -> Self {
        Self {
            saturation_wetting: x.saturation_0,
            kr_wetting: x.kr[0],
            kr_nonwetting: x.kr[1],
            flux_wetting_m_per_s: x.flux[0],
            flux_nonwetting_m_per_s: x.flux[1],
            converged,
            steps: x.step,
            step_wall_s,
            capillary_number,
        }
    }
}

/// The parts every process reports.
struct Outcome {
    capillary_number: Real,
    kr_crossing: Option<KrCrossing>,
    converged: bool,
    interrupted: bool,
    resumed_from_step: Option<usize>,
    warnings: Vec<String>,
}

impl RelpermResult {
    fn new(
        s: &RelpermSettings,
        k: Real,
        outcome: Outcome,
        by_process: ProcessResult,
        wall_s: Real,
    ) -> Self {
        Self {
            process: s.process.name(),
            contact_angle_deg: s.contact_angle_deg,
            contact_angle_through: match by_process {
                ProcessResult::Displacement(_) => "invading phase",
                ProcessResult::SteadyState(_) => "wetting phase",
            },
            capillary_number: outcome.capillary_number,
            viscosity_ratio: s.nonwetting.viscosity / s.wetting.viscosity,
            density_ratio: s.nonwetting.density / s.wetting.density,
            kr_crossing: outcome.kr_crossing,
            converged: outcome.converged,
            interrupted: outcome.interrupted,
            resumed_from_step: outcome.resumed_from_step,
            permeability_m2: k,
            permeability_md: millidarcy(k),
            warnings: outcome.warnings,
            wall_s,
            by_process,
        }
    }
}

/// The values a two-phase progress line shows: time, phase 0's saturation under `name`, kr.
fn progress_values(smp: &TwoPhaseSample, name: &str, u: Units) -> String {
    format!(
        "t = {:.4e} {}  {name} = {:.4}  kr = {:.3} / {:.3}",
        smp.time,
        u.label("s"),
        smp.saturation_0,
        smp.kr[0],
        smp.kr[1]
    )
}

/// Kernel support (spacings) below which contact lines pin: the Lucas-Washburn and sessile
/// contact-angle cases pass with Wendland C2 at 1.6 spacings, support 3.2
/// (docs/two-phase.md, *Kernel width*).
const CONTACT_LINE_SUPPORT: Real = 3.2;

/// A warning when the scene's kernel is too narrow for moving contact lines.
fn narrow_kernel_warning<const D: usize>(scene: &Scene<D>) -> Option<String> {
    let per_h = scene.kernel.support_factor();
    let support = per_h * scene.smoothing_length / scene.spacing;
    (support < CONTACT_LINE_SUPPORT - 1e-9).then(|| {
        format!(
            "the scene's kernel reaches {support:.2} spacings; contact lines pin below {CONTACT_LINE_SUPPORT} (mesh two-phase scenes with --smoothing-ratio {:.1})",
            CONTACT_LINE_SUPPORT / per_h
        )
    })
}

/// Single-phase permeability of the section at `porekit flow`'s default drive (m^2), by
/// the solver `porekit flow` picks for it: the steady Stokes solve at creeping flow, else
/// the Lagrangian run.
fn single_phase_permeability<const D: usize>(
    scene: &Scene<D>,
    section: &Section,
    fluid: &Fluid,
) -> anyhow::Result<Real> {
    let spec = RunSpec {
        density: fluid.density,
        viscosity: fluid.viscosity,
        ..RunSpec::default()
    };
    // As `porekit flow`: the single-phase run needs the solid only to the kernel reach.
    let mut scene = scene.clone();
    let support = scene.kernel.support_factor() * scene.smoothing_length;
    drop_solid_beyond(&mut scene, support)?;
    let scene = &scene;
    let (params, ctl) = plan_run(scene, &spec, section.axis);
    let re = expected_pore_reynolds(scene, &params);
    info!("measuring the single-phase permeability (give --permeability to skip)");
    if FlowSolverKind::for_reynolds(re) == FlowSolverKind::Steady {
        return steady_permeability(scene, section, &params);
    }
    let mut solver = FlowSolver::new(scene, params.clone())
        .map_err(|e| NumericsFailure(format!("setting up the single-phase flow: {e}")))?;
    if let Some(flag) = interrupt::flag() {
        solver.cancel_on(flag);
    }
    let mut history = History::new(
        Vec::new(),
        RunProgress::steps("single phase: ", 0, ctl.max_steps),
        ("dk/k", darcy_velocity_change),
        ctl.window.samples,
        ctl.tolerance,
    );
    let u = scene.units;
    let g = params.body_acceleration[section.axis];
    let outcome = solver
        .run_to_steady(&ctl, |_, smp| {
            history.record(smp.step, smp, || {
                let k = darcy_permeability(params.viscosity, params.density, g, smp.darcy_velocity);
                format!(
                    "t = {:.4e} {}  k = {k:.4e} {}",
                    smp.time,
                    u.label("s"),
                    u.label("m^2")
                )
            });
            keep_going()
        })
        .map_err(|e| NumericsFailure(format!("single-phase flow went unstable: {e}")))?;
    drop(history);
    if !outcome.converged {
        warn!("the single-phase reference run did not converge; kr are relative to its last flow rate");
    }
    let nf = solver.n_fluid;
    let flux = section.flux(
        &solver.positions[..nf],
        &solver.velocity[..nf],
        solver.spacing.powi(D as i32),
    );
    Ok(darcy_permeability(
        params.viscosity,
        params.density,
        g,
        flux,
    ))
}

/// The section's permeability from the steady Stokes solve (`solvers::steady`) under
/// `params`' drive, with `porekit flow`'s default tolerance and method. A stop signal
/// during it ends the run: there is no two-phase state to checkpoint yet.
fn steady_permeability<const D: usize>(
    scene: &Scene<D>,
    section: &Section,
    params: &FlowParams<D>,
) -> anyhow::Result<Real> {
    let steady = SteadySpec::default();
    let mut system = StokesSystem::new(
        scene,
        params.density,
        params.viscosity,
        steady.stabilisation,
        steady.coarse_block,
    )
    .map_err(|e| NumericsFailure(format!("setting up the single-phase flow: {e}")))?;
    let method = steady.method(system.unknowns());
    let stop = steady.stop(0);
    let mut progress = RunProgress::residual("single phase: ");
    let sol = system.solve(
        params.body_acceleration,
        None,
        Vec::new(),
        method,
        stop,
        section.axis,
        |p, _| {
            let measure = Measure {
                name: "residual",
                value: Some(p.residual),
                tolerance: stop.tolerance,
            };
            progress.update(p.iteration, measure, String::new);
            if interrupt::requested().is_some() {
                ControlFlow::Break(())
            } else {
                ControlFlow::Continue(())
            }
        },
    );
    drop(progress);
    if let Some(signal) = interrupt::requested().filter(|_| sol.outcome.interrupted) {
        return Err(Interrupted {
            signal,
            message: "stopped during the single-phase reference solve, before the two-phase run: \
                      nothing to resume (run again, or give --permeability)"
                .to_string(),
        }
        .into());
    }
    let out = sol.outcome;
    if !out.converged {
        warn!(
            "the single-phase reference solve did not converge (relative residual {:.2e} after {} iterations); kr are relative to its last flow rate",
            out.residual, out.iterations
        );
    }
    let nf = scene.particles.n_fluid;
    let flux = section.flux(
        &scene.particles.positions[..nf],
        &sol.velocity,
        scene.spacing.powi(D as i32),
    );
    let g = params.body_acceleration[section.axis];
    Ok(darcy_permeability(
        params.viscosity,
        params.density,
        g,
        flux,
    ))
}

/// What the phase codes of a run mean (the `legend` of `phase` in its files); the roles are
/// those of [`roles`].
pub fn phase_legend(process: Process) -> &'static str {
    match process {
        Process::Drainage => "0 invading non-wetting fluid, 1 resident wetting fluid, 2 solid",
        Process::Imbibition => "0 invading wetting fluid, 1 resident non-wetting fluid, 2 solid",
        Process::SteadyState => "0 wetting fluid, 1 non-wetting fluid, 2 solid",
    }
}

/// Roles of the two solver phases for a process: (wetting phase index, fluids[0], fluids[1]).
fn roles(s: &RelpermSettings) -> (u8, [Fluid; 2]) {
    match s.process {
        // Phase 0 invades.
        Process::Drainage => (1, [s.nonwetting, s.wetting]),
        Process::Imbibition => (0, [s.wetting, s.nonwetting]),
        // Phase 0 is the wetting phase.
        Process::SteadyState => (0, [s.wetting, s.nonwetting]),
    }
}

fn spec_of(s: &RelpermSettings, fluids: [Fluid; 2]) -> TwoPhaseSpec {
    TwoPhaseSpec {
        fluids,
        sigma: s.sigma,
        contact_angle_deg: s.contact_angle_deg,
        pair_cutoff: s.pair_cutoff,
        acceleration: s.acceleration,
        capillary_number: s.capillary_number,
        tolerance: s.tolerance,
        max_steps: s.max_steps,
    }
}

/// What both two-phase processes set up before they run: the fluids in their solver roles,
/// the solver parameters, and the control the protocols measure against and stop by.
struct TwoPhasePlan<const D: usize> {
    /// Index of the wetting phase.
    wet: u8,
    fluids: [Fluid; 2],
    porosity: Real,
    params: TwoPhaseParams<D>,
    /// Body acceleration along the flow axis.
    g: Real,
    ctl: TwoPhaseControl,
}

impl<const D: usize> TwoPhasePlan<D> {
    /// The plan of `s` on `scene`, whose section has the single-phase permeability `k`.
    fn new(s: &RelpermSettings, scene: &Scene<D>, section: &Section, k: Real) -> Self {
        let (wet, fluids) = roles(s);
        let spec = spec_of(s, fluids);
        let porosity = scene.report.connected_porosity.max(1e-9);
        let params = plan_two_phase(scene, &spec, k, porosity);
        let g = params.flow.body_acceleration[section.axis];
        let window = match s.process {
            Process::SteadyState => steady_state_window(scene, &fluids),
            Process::Drainage | Process::Imbibition => {
                displacement_window(section, &fluids[0], k, porosity, g)
            }
        };
        let ctl = TwoPhaseControl {
            section: *section,
            fluids,
            k,
            window,
            tolerance: s.tolerance,
            max_steps: s.max_steps,
        };
        Self {
            wet,
            fluids,
            porosity,
            params,
            g,
            ctl,
        }
    }
}

fn displacement<const D: usize>(
    s: &RelpermSettings,
    scene: &Scene<D>,
    section: &Section,
    k: Real,
    checkpoints: &mut Checkpoints,
) -> anyhow::Result<RelpermResult> {
    let TwoPhasePlan {
        wet,
        fluids,
        porosity,
        params,
        g,
        ctl,
    } = TwoPhasePlan::new(s, scene, section, k);
    let u = scene.units;
    info!(
        "{}: {} fluid + {} wall particles, g = {:.3e} {}, c = {:.3e} {}, window {:.3e} {}",
        s.process.name(),
        scene.particles.n_fluid,
        scene.particles.n_solid(),
        g,
        u.label("m/s^2"),
        params.flow.sound_speed,
        u.label("m/s"),
        ctl.window.length,
        u.label("s")
    );
    let resumed = checkpoints.take_up::<D>(two_phase_identity(s, &params, &ctl))?;
    let mut solver = FlowSolver::with_phases(scene, params, displacement_phases(scene))
        .map_err(|e| NumericsFailure(format!("setting up the two-phase flow: {e}")))?;
    let resumed_from_step = resumed.as_ref().map(|r| r.state.steps);
    let resumed = resumed.map(|r| (r.state, r.point));
    let resume_point = resume::start_from(&mut solver, resumed, &checkpoints.path)?;
    let history: Vec<TwoPhaseSample> = resume_point
        .as_ref()
        .map_or_else(Vec::new, |p| p.samples.clone());
    // The frames of the samples before the resume point, which the run before wrote.
    let mut frames = s.vtk.then(|| {
        let entries: Vec<(Real, String)> = history
            .iter()
            .step_by(s.frame_every)
            .enumerate()
            .map(|(i, x)| (x.time, VtuSeries::frame_name(i)))
            .collect();
        if let Some((_, missing)) = entries
            .iter()
            .find(|(_, name)| !s.output.join(name).is_file())
        {
            warn!(
                "--resume: the frame {} of the run before is missing from {}; series.pvd lists it all the same",
                missing,
                s.output.display()
            );
        }
        VtuSeries::continuing(&s.output, entries)
    });
    let mut last_good = Snapshot::of(&solver);
    let mut history = History::new(
        history,
        RunProgress::steps("", solver.steps, ctl.max_steps),
        ("dS", saturation_change),
        ctl.window.samples,
        ctl.tolerance,
    );
    let mut schedule = Schedule::new(s.checkpoint_every);
    let extra = resume::Extra::default();
    let mut checkpoint_error = None;
    let mut on_point = checkpoints.writer::<D>(&mut schedule, &extra, &mut checkpoint_error);
    let outcome = run_displacement_from(
        &mut solver,
        &ctl,
        resume_point,
        |sv, smp| {
            last_good = Snapshot::of(sv);
            if history.samples.len().is_multiple_of(s.frame_every) {
                add_frame(&mut frames, sv);
            }
            history.record(smp.step, smp, || progress_values(smp, "S_invading", u));
            keep_going()
        },
        &mut on_point,
    );
    drop(on_point);
    let history = history.finish();
    if let Some(e) = checkpoint_error {
        return Err(e);
    }
    let outcome = match outcome {
        Ok(o) => o,
        Err(e) => {
            let state = s.output.join("state.h5");
            write_state(&state, scene, &last_good, s, &solver, &ctl)?;
            write_relperm_csv(
                &s.output.join("relperm.csv"),
                &csv_rows(&history, wet, None),
            )?;
            return Err(NumericsFailure(format!(
                "the two-phase flow went unstable at step {}: {e}; the last good state (step {}) is in {}",
                solver.steps,
                last_good.step,
                state.display()
            ))
            .into());
        }
    };
    add_frame(&mut frames, &solver);
    if let Some(frames) = frames {
        let (path, count) = frames.finish()?;
        info!("wrote {} ({count} frames)", path.display());
    }
    let samples = &outcome.samples;
    let last = samples.last().expect("a run has its initial sample");
    // The resident (displaced) phase is 1; it filled the section at the start.
    let initial_resident = 1.0 - samples[0].saturation_0;
    let residual = 1.0 - last.saturation_0;
    let recovery = recovery_factor(initial_resident, last.saturation_0);
    write_relperm_csv(
        &s.output.join("relperm.csv"),
        &csv_rows(samples, wet, Some(initial_resident)),
    )?;
    write_state(
        &s.output.join("state.h5"),
        scene,
        &Snapshot::of(&solver),
        s,
        &solver,
        &ctl,
    )?;
    let total_pore_velocity = (last.flux[0] + last.flux[1]) / porosity;
    let capillary_number = fluids[0].viscosity * total_pore_velocity.abs() / s.sigma;
    let capillary_number_target = s.acceleration.is_none().then_some(s.capillary_number);
    let kr: Vec<[Real; 2]> = samples.iter().map(|x| x.kr).collect();
    let mut warnings = displacement_kr_warnings(&kr, &fluids);
    // Only a run whose saturation settled can fall short of convergence this way; a stopped
    // or step-capped one is not converged anyway and says so below.
    let shortfalls = if outcome.converged {
        convergence_shortfalls(
            Some(last.saturation_0 - samples[0].saturation_0),
            capillary_number_target,
            capillary_number,
        )
    } else {
        Vec::new()
    };
    let converged = outcome.converged && shortfalls.is_empty();
    warnings.extend(shortfalls);
    for w in &warnings {
        warn!("{w}");
    }
    if !outcome.converged && !outcome.interrupted {
        warn!(
            "the saturation was still changing at --max-steps {}",
            s.max_steps
        );
    }
    info!(
        "{}: residual saturation of the displaced fluid {:.4}, recovery factor {:.4}, breakthrough {}",
        s.process.name(),
        residual,
        recovery,
        outcome
            .breakthrough_time
            .map_or("none".to_string(), |t| format!("t = {t:.4e} {}", u.label("s")))
    );
    let crossings = kr_crossings(samples.iter().map(|x| (x.saturation_0, x.kr)));
    let kr_crossing = KrCrossing::last(&crossings, wet, true);
    log_crossing(&kr_crossing);
    let n_fluid = scene.particles.n_fluid;
    let by_process = ProcessResult::Displacement(DisplacementResult {
        capillary_number_target,
        initial_saturation: wetting_saturation(1.0 - initial_resident, wet),
        residual_saturation: residual,
        residual_phase: if wet == 1 { "wetting" } else { "nonwetting" },
        final_saturation_wetting: wetting_saturation(last.saturation_0, wet),
        recovery_factor: recovery,
        breakthrough_time_s: outcome.breakthrough_time,
        steps: solver.steps,
        step_wall_s: solver.timings,
        neighbor_builds: solver.neighbor_builds,
        wall_field_fits: solver.wall_field_fits(),
        simulated_time_s: solver.time,
        body_acceleration_m_per_s2: g,
        sound_speed_m_per_s: solver.params.sound_speed,
        interfacial_tension_n_per_m: s.sigma,
        particles_fluid: n_fluid,
        particles_solid: scene.particles.n_solid(),
        particle_steps_per_s: n_fluid as Real * solver.steps as Real / checkpoints.wall_s(),
    });
    let outcome = Outcome {
        capillary_number,
        kr_crossing,
        converged,
        interrupted: outcome.interrupted,
        resumed_from_step,
        warnings,
    };
    let pore_volume = section.pore_volume(
        &scene.particles.positions[..n_fluid],
        scene.spacing.powi(D as i32),
    );
    let pvi = pore_volumes_injected(
        samples
            .iter()
            .map(|x| (x.time, (x.flux[0] + x.flux[1]) * g.signum())),
        section.hi - section.lo,
        section.volume,
        pore_volume,
    );
    let displaced = Displaced {
        initial_resident,
        pore_volumes_injected: pvi,
    };
    plots(s, samples, wet, Some(displaced), &outcome)?;
    Ok(RelpermResult::new(
        s,
        k,
        outcome,
        by_process,
        checkpoints.wall_s(),
    ))
}

/// Columns of a steady-state checkpoint's `finished_points`: the point's summary sample,
/// whether it converged, and its step timings.
const FINISHED_COLUMNS: usize = TwoPhaseSample::COLUMNS.len() + 1 + 5;

/// The finished points of a steady-state run as `finished_points` rows.
fn finished_rows(samples: &[TwoPhaseSample], points: &[SteadyStatePoint]) -> Array {
    let values = samples
        .iter()
        .zip(points)
        .flat_map(|(x, p)| {
            let t = p.step_wall_s;
            let mut row = x.to_row();
            row.push(Real::from(u8::from(p.converged)));
            row.extend([t.neighbors, t.density, t.walls, t.forces, t.integration]);
            row
        })
        .collect();
    Array::F64 {
        values,
        columns: FINISHED_COLUMNS,
    }
}

fn steady_state<const D: usize>(
    s: &RelpermSettings,
    scene: &Scene<D>,
    section: &Section,
    k: Real,
    checkpoints: &mut Checkpoints,
) -> anyhow::Result<RelpermResult> {
    // One set of parameters for every saturation: only the phase arrangement changes.
    let TwoPhasePlan {
        fluids,
        porosity,
        params,
        g,
        ctl,
        ..
    } = TwoPhasePlan::new(s, scene, section, k);
    // The total mobility, so the capillary number, varies with the saturation by design:
    // steady-state points are not held to the asked one.
    let capillary_number =
        |flux: [Real; 2]| fluids[1].viscosity * ((flux[0] + flux[1]) / porosity).abs() / s.sigma;
    let mut points = Vec::new();
    let mut samples: Vec<TwoPhaseSample> = Vec::new();
    let mut all_converged = true;
    let mut interrupted = false;
    let mut warnings = Vec::new();
    let state_path = s.output.join("state.h5");
    let mut last_solver = None;
    // With --vtk, one frame per saturation point, its "time" the target saturation.
    let mut frames = s.vtk.then(|| VtuSeries::new(&s.output));
    let resumed = checkpoints.take_up::<D>(two_phase_identity(s, &params, &ctl))?;
    // A resumed run takes up the points it had finished and goes on inside the next.
    let (first, mut resume_at) = match resumed {
        Some(r) => {
            let index = r.file.u64("point_index")? as usize;
            let rows = r.file.f64s("finished_points", FINISHED_COLUMNS)?;
            if index >= s.saturations.len() || rows.len() != index * FINISHED_COLUMNS {
                bail!(
                    "{}: point {index} with {} finished points does not fit --saturations {}",
                    checkpoints.path.display(),
                    rows.len() / FINISHED_COLUMNS,
                    saturation_list(s)
                );
            }
            for (row, &sw) in rows.chunks_exact(FINISHED_COLUMNS).zip(&s.saturations) {
                let (row, more) = row.split_at(TwoPhaseSample::COLUMNS.len());
                let x = TwoPhaseSample::from_row(row);
                let converged = more[0] != 0.0;
                all_converged &= converged;
                warnings.extend(steady_state_kr_warnings(x.kr, sw, &fluids));
                let timings = StepTimings {
                    neighbors: more[1],
                    density: more[2],
                    walls: more[3],
                    forces: more[4],
                    integration: more[5],
                };
                points.push(SteadyStatePoint::of(
                    &x,
                    converged,
                    timings,
                    capillary_number(x.flux),
                ));
                samples.push(x);
            }
            if let Some(frames) = &mut frames {
                let entries = (0..index)
                    .map(|i| (s.saturations[i], VtuSeries::frame_name(i)))
                    .collect();
                *frames = VtuSeries::continuing(&s.output, entries);
            }
            (index, Some((r.state, r.point)))
        }
        None => (0, None),
    };
    let resumed_from_step = resume_at.as_ref().map(|(state, _)| state.steps);
    let mut schedule = Schedule::new(s.checkpoint_every);
    for (index, &sw) in s.saturations.iter().enumerate().skip(first) {
        info!(
            "steady state at S_w = {sw}: g = {g:.3e} {}, window {:.3e} {}",
            scene.units.label("m/s^2"),
            ctl.window.length,
            scene.units.label("s")
        );
        let phases = wetting_first_phases(scene, sw);
        let mut solver = FlowSolver::with_phases(scene, params.clone(), phases)
            .map_err(|e| NumericsFailure(format!("setting up the two-phase flow: {e}")))?;
        let resume_point = resume::start_from(&mut solver, resume_at.take(), &checkpoints.path)?;
        let mut last_good = Snapshot::of(&solver);
        let extra = resume::Extra {
            attrs: vec![("point_index", AttrValue::U64(index as u64))],
            arrays: vec![("finished_points", finished_rows(&samples, &points))],
        };
        let mut checkpoint_error = None;
        let mut on_point = checkpoints.writer::<D>(&mut schedule, &extra, &mut checkpoint_error);
        let mut point_history = History::new(
            resume_point
                .as_ref()
                .map_or_else(Vec::new, |p| p.samples.clone()),
            RunProgress::steps(
                format!("S_w = {sw} ({}/{}): ", index + 1, s.saturations.len()),
                solver.steps,
                ctl.max_steps,
            ),
            ("dq/q", flux_change),
            ctl.window.samples,
            ctl.tolerance,
        );
        let run = run_steady_state_from(
            &mut solver,
            &ctl,
            resume_point,
            |sv, smp| {
                last_good = Snapshot::of(sv);
                point_history.record(smp.step, smp, || progress_values(smp, "S_w", scene.units));
                keep_going()
            },
            &mut on_point,
        );
        drop(on_point);
        drop(point_history);
        if let Some(e) = checkpoint_error {
            return Err(e);
        }
        let out = match run {
            Ok(out) => out,
            Err(e) => {
                write_state(&state_path, scene, &last_good, s, &solver, &ctl)?;
                return Err(NumericsFailure(format!(
                    "the two-phase flow at S_w = {sw} went unstable: {e}; the last good state (step {}) is in {}",
                    last_good.step,
                    state_path.display()
                ))
                .into());
            }
        };
        let converged = out.converged;
        all_converged &= converged;
        if let Some(frames) = &mut frames {
            add_frame_at(frames, sw, &solver);
        }
        let sat = out
            .samples
            .last()
            .expect("a run has its initial sample")
            .saturation_0;
        warnings.extend(steady_state_kr_warnings(out.kr, sw, &fluids));
        info!(
            "  S_w = {sat:.4}: kr_w = {:.4}, kr_nw = {:.4} ({} steps{})",
            out.kr[0],
            out.kr[1],
            solver.steps,
            if converged { "" } else { ", NOT converged" }
        );
        let summary = TwoPhaseSample {
            step: solver.steps,
            time: solver.time,
            saturation_0: sat,
            flux: out.flux,
            kr: out.kr,
            max_density_error: solver.max_density_error().1,
        };
        points.push(SteadyStatePoint::of(
            &summary,
            converged,
            solver.timings,
            capillary_number(out.flux),
        ));
        samples.push(summary);
        last_solver = Some(solver);
        if out.interrupted {
            interrupted = true;
            break;
        }
    }
    // The state of the last saturation.
    if let Some(solver) = &last_solver {
        write_state(&state_path, scene, &Snapshot::of(solver), s, solver, &ctl)?;
    }
    if let Some(frames) = frames {
        let (path, count) = frames.finish()?;
        info!("wrote {} ({count} saturation points)", path.display());
    }
    let mut by_saturation: Vec<(Real, [Real; 2])> =
        samples.iter().map(|x| (x.saturation_0, x.kr)).collect();
    by_saturation.sort_by(|a, b| a.0.total_cmp(&b.0));
    let kr_crossing = KrCrossing::last(&kr_crossings(by_saturation), 0, false);
    log_crossing(&kr_crossing);
    write_relperm_csv(&s.output.join("relperm.csv"), &csv_rows(&samples, 0, None))?;
    for w in &warnings {
        warn!("{w}");
    }
    let outcome = Outcome {
        capillary_number: points
            .iter()
            .map(|p| p.capillary_number)
            .fold(0.0, Real::max),
        kr_crossing,
        converged: all_converged && !interrupted,
        interrupted,
        resumed_from_step,
        warnings,
    };
    plots(s, &samples, 0, None, &outcome)?;
    let by_process = ProcessResult::SteadyState(SteadyStateResult {
        initial_saturation: NotMeasured,
        residual_saturation: NotMeasured,
        recovery_factor: NotMeasured,
        breakthrough_time_s: NotMeasured,
        points,
    });
    Ok(RelpermResult::new(
        s,
        k,
        outcome,
        by_process,
        checkpoints.wall_s(),
    ))
}

/// The log line of the kr crossing.
fn log_crossing(crossing: &Option<KrCrossing>) {
    match crossing {
        None => info!("the kr curves do not cross"),
        Some(c) => match c.saturation_invading {
            Some(s0) => info!(
                "kr crossing at S_w = {:.4} (invading-phase saturation {s0:.4})",
                c.saturation_wetting
            ),
            None => info!("kr crossing at S_w = {:.4}", c.saturation_wetting),
        },
    }
}

/// The rows of relperm.csv, by wetting (`wet`) and non-wetting phase; with the recovery of
/// the displaced phase when its initial saturation `initial_resident` is given.
fn csv_rows(
    samples: &[TwoPhaseSample],
    wet: u8,
    initial_resident: Option<Real>,
) -> Vec<RelpermRow> {
    let (w, nw) = (wet as usize, 1 - wet as usize);
    samples
        .iter()
        .map(|x| RelpermRow {
            step: x.step,
            time: x.time,
            saturation_wetting: wetting_saturation(x.saturation_0, wet),
            kr_wetting: x.kr[w],
            kr_nonwetting: x.kr[nw],
            recovery: initial_resident.map(|s0| recovery_factor(s0, x.saturation_0)),
            flux_wetting: x.flux[w],
            flux_nonwetting: x.flux[nw],
            max_density_error: x.max_density_error,
        })
        .collect()
}

/// What a displacement's recovery plot needs beside the samples.
struct Displaced {
    /// Saturation of the displaced phase before the flow.
    initial_resident: Real,
    /// At each sample.
    pore_volumes_injected: Vec<Real>,
}

/// kr.svg/png and, for a displacement, recovery.svg/png. A displacement's first sample is the
/// state before any flow (kr = 0): it is left out of the kr curves.
fn plots(
    s: &RelpermSettings,
    samples: &[TwoPhaseSample],
    wet: u8,
    displaced: Option<Displaced>,
    outcome: &Outcome,
) -> anyhow::Result<()> {
    let (w, nw) = (wet as usize, 1 - wet as usize);
    let sw = |x: &TwoPhaseSample| wetting_saturation(x.saturation_0, wet);
    let measured = if displaced.is_some() {
        &samples[1.min(samples.len())..]
    } else {
        samples
    };
    let mut points: Vec<_> = measured
        .iter()
        .map(|x| (sw(x), x.kr[w], x.kr[nw]))
        .collect();
    if displaced.is_none() {
        points.sort_by(|a, b| a.0.total_cmp(&b.0));
    }
    let status = RunStatus {
        converged: outcome.converged,
        interrupted: outcome.interrupted,
    };
    let end_point = displaced.as_ref().and(samples.last()).map(|last| EndPoint {
        saturation_wetting: sw(last),
        wetting_displaced: wet == 1,
        kr_invading: last.kr[0],
    });
    let kr = KrCurves {
        process: s.process.name().into(),
        points,
        end_point,
        crossing: outcome.kr_crossing,
        log: s.kr_log,
        status,
    };
    write_figure(&kr_figure(&kr), &s.output.join("kr"))?;
    if let Some(d) = displaced {
        let points = samples
            .iter()
            .zip(&d.pore_volumes_injected)
            .map(|(x, &pvi)| (pvi, recovery_factor(d.initial_resident, x.saturation_0)))
            .collect();
        let figure = recovery_figure(s.process.name(), points, status);
        write_figure(&figure, &s.output.join("recovery"))?;
    }
    Ok(())
}

/// State file of a two-phase run: the snapshot, what its phase codes mean and every
/// parameter of the run.
fn write_state<const D: usize>(
    path: &Path,
    scene: &Scene<D>,
    snap: &Snapshot<D>,
    s: &RelpermSettings,
    sv: &TwoPhaseSolver<D>,
    ctl: &TwoPhaseControl,
) -> anyhow::Result<()> {
    let mut parameters = state::flow_parameters(&sv.params, ctl.section.axis);
    parameters.push(("process", AttrValue::Str(s.process.name().into())));
    parameters.extend(interface_parameters::<D>(&sv.model.interface));
    parameters.extend([
        ("permeability_m2", AttrValue::F64(ctl.k)),
        ("tolerance", AttrValue::F64(ctl.tolerance)),
        ("window_s", AttrValue::F64(ctl.window.length)),
        ("max_steps", AttrValue::U64(ctl.max_steps as u64)),
    ]);
    if s.process == Process::SteadyState {
        parameters.push(("saturations", AttrValue::Str(saturation_list(s))));
    }
    let record = state::RunRecord {
        run: s.process.name(),
        phase_legend: phase_legend(s.process),
        parameters: &parameters,
    };
    state::write_state(path, scene, snap, &record)
}

/// Add the solver's fields to the series at its time (with --vtk).
fn add_frame<const D: usize>(series: &mut Option<VtuSeries>, s: &TwoPhaseSolver<D>) {
    if let Some(series) = series {
        add_frame_at(series, s.time, s);
    }
}

/// Add the fields of `s` to `series` as the frame at `time` (s; the target saturation for
/// steady state).
fn add_frame_at<const D: usize>(series: &mut VtuSeries, time: Real, s: &TwoPhaseSolver<D>) {
    let snap = Snapshot::of(s);
    let positions = flatten(&snap.positions);
    let velocity = flatten(&snap.velocity);
    let fields = [
        ("phase", FieldRef::U8(&snap.phase)),
        ("velocity", FieldRef::Vector(&velocity)),
        ("pressure", FieldRef::Scalar(&snap.pressure)),
        ("number_density", FieldRef::Scalar(&snap.number_density)),
    ];
    series.add(time, D, &positions, &fields);
}
