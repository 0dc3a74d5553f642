//! `porekit relperm`: scene -> two-phase SPH -> relative permeability, residual saturation,
//! recovery factor (relperm.json, relperm.csv, kr and recovery plots, optional .pvd series).

use crate::io::plot::{write_plot, Plot, Series, Style};
use crate::io::scene_file::{read_scene, read_scene_dim};
use crate::io::vtk::{write_pvd, write_vtu};
use crate::io::{write_bytes_atomic, AttrValue, FieldRef};
use crate::math::{axis_name, Real};
use crate::pipeline::flow::MILLIDARCY;
use crate::pipeline::state::{self, flatten, Snapshot};
use crate::pipeline::NumericsFailure;
use crate::scene::Scene;
use crate::seeding::drop_solid_beyond;
use crate::solvers::flow::{plan_run, FlowSolver, RunSpec};
use crate::solvers::relperm::{
    displacement_phases, kr_crossings, plan_two_phase, run_displacement, run_steady_state,
    section_pore_length, wetting_first_phases, Fluid, Section, TwoPhaseSample, TwoPhaseSpec,
};
use crate::{info, warn};
use anyhow::{bail, Context};
use serde_json::json;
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
    /// Interfacial tension (N/m).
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
}

pub fn run(s: &RelpermSettings) -> anyhow::Result<()> {
    crate::with_dim!(read_scene_dim(&s.scene)?, run_dim(s))
}

fn run_dim<const D: usize>(s: &RelpermSettings) -> anyhow::Result<()> {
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
    std::fs::create_dir_all(&s.output)
        .with_context(|| format!("cannot create output directory {}", s.output.display()))?;
    let start = Instant::now();
    let section = Section::of(&scene);
    let k = match s.permeability {
        Some(k) => k,
        None => single_phase_permeability(&scene, &section, &s.wetting)?,
    };
    info!(
        "section permeability k = {:.4e} m^2 = {:.4e} mD (single phase)",
        k,
        k / MILLIDARCY
    );
    let result = match s.process {
        Process::SteadyState => steady_state(s, &scene, &section, k)?,
        _ => displacement(s, &scene, &section, k)?,
    };
    let mut result = result;
    if let (Some(w), Some(list)) = (kernel_warning, result["warnings"].as_array_mut()) {
        list.push(json!(w));
    }
    let wall = start.elapsed().as_secs_f64();
    result["wall_seconds"] = json!(wall);
    if let Some(steps) = result["steps"].as_u64() {
        result["particle_steps_per_second"] =
            json!(scene.particles.n_fluid as Real * steps as Real / wall);
    }
    let path = s.output.join("relperm.json");
    write_bytes_atomic(&path, serde_json::to_string_pretty(&result)?.as_bytes())?;
    info!("wrote {}", path.display());
    Ok(())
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

/// Single-phase permeability of the section at Stokes conditions (m^2).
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
    info!("measuring the single-phase permeability (give --permeability to skip)");
    let mut solver = FlowSolver::new(scene, params.clone())
        .map_err(|e| NumericsFailure(format!("setting up the single-phase flow: {e}")))?;
    let outcome = solver
        .run_to_steady(&ctl, |_, _| {})
        .map_err(|e| NumericsFailure(format!("single-phase flow went unstable: {e}")))?;
    if !outcome.converged {
        warn!("the single-phase reference run did not converge; kr are relative to its last flow rate");
    }
    let g = params.body_acceleration[section.axis];
    Ok(params.viscosity * section.flux(&solver, None) / (params.density * g))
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

/// Every 20th sample becomes a VTK frame (with --vtk).
const FRAME_EVERY: usize = 20;

fn displacement<const D: usize>(
    s: &RelpermSettings,
    scene: &Scene<D>,
    section: &Section,
    k: Real,
) -> anyhow::Result<serde_json::Value> {
    let (wet, fluids) = roles(s);
    let spec = spec_of(s, fluids);
    let porosity = scene.report.connected_porosity.max(1e-9);
    let params = plan_two_phase(scene, &spec, k, porosity);
    let g = params.body_acceleration[section.axis];
    let pore_velocity = k * fluids[0].density * g / (fluids[0].viscosity * porosity);
    let window = 0.25 * (section.hi - section.lo) / pore_velocity;
    info!(
        "{}: {} fluid + {} wall particles, g = {:.3e} m/s^2, c = {:.3e} m/s, window {:.3e} s",
        s.process.name(),
        scene.particles.n_fluid,
        scene.particles.n_solid(),
        g,
        params.sound_speed,
        window
    );
    let mut solver = FlowSolver::with_phases(scene, params, displacement_phases(scene))
        .map_err(|e| NumericsFailure(format!("setting up the two-phase flow: {e}")))?;
    let mut frames = Frames::new(s);
    let mut last_good = Snapshot::of(&solver);
    let mut last_print = Instant::now();
    let mut history: Vec<TwoPhaseSample> = Vec::new();
    let outcome = run_displacement(
        &mut solver,
        section,
        &fluids,
        k,
        window,
        s.tolerance,
        s.max_steps,
        |sv, smp| {
            last_good = Snapshot::of(sv);
            if history.len().is_multiple_of(FRAME_EVERY) {
                frames.add(sv);
            }
            history.push(smp.clone());
            if last_print.elapsed().as_secs_f64() > 5.0 {
                last_print = Instant::now();
                info!(
                    "  step {:>8}  t = {:.4e} s  S_invading = {:.4}  kr = {:.3} / {:.3}",
                    smp.step, smp.time, smp.saturation_0, smp.kr[0], smp.kr[1]
                );
            }
        },
    );
    let outcome = match outcome {
        Ok(o) => o,
        Err(e) => {
            let state = s.output.join("state.h5");
            write_state(&state, scene, &last_good, &solver)?;
            write_csv(&s.output.join("relperm.csv"), &history, wet, None)?;
            return Err(NumericsFailure(format!(
                "the two-phase flow went unstable at step {}: {e}; the last good state (step {}) is in {}",
                solver.steps,
                last_good.step,
                state.display()
            ))
            .into());
        }
    };
    frames.add(&solver);
    frames.finish()?;
    let samples = &outcome.samples;
    let last = samples.last().unwrap();
    // The resident (displaced) phase is 1; it filled the section at the start.
    let initial_resident = 1.0 - samples[0].saturation_0;
    let residual = 1.0 - last.saturation_0;
    let recovery = recovery_factor(initial_resident, last.saturation_0);
    write_csv(
        &s.output.join("relperm.csv"),
        samples,
        wet,
        Some(initial_resident),
    )?;
    write_state(
        &s.output.join("state.h5"),
        scene,
        &Snapshot::of(&solver),
        &solver,
    )?;
    plots(s, samples, wet, Some(initial_resident))?;
    let total_pore_velocity = (last.flux[0] + last.flux[1]) / porosity;
    let warnings = kr_warnings(samples, &fluids);
    for w in &warnings {
        warn!("{w}");
    }
    if !outcome.converged {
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
            .map_or("none".to_string(), |t| format!("t = {t:.4e} s"))
    );
    let crossing = kr_crossing_json(&kr_crossings(samples), wet, true);
    let wetting_initial = wetting_saturation(1.0 - initial_resident, wet);
    Ok(json!({
        "process": s.process.name(),
        "contact_angle_deg": s.contact_angle_deg,
        "contact_angle_through": "invading phase",
        "capillary_number": fluids[0].viscosity * total_pore_velocity.abs() / s.sigma,
        "capillary_number_target": if s.acceleration.is_none() { json!(s.capillary_number) } else { json!(null) },
        "viscosity_ratio": s.nonwetting.viscosity / s.wetting.viscosity,
        "density_ratio": s.nonwetting.density / s.wetting.density,
        "initial_saturation": wetting_initial,
        "residual_saturation": residual,
        "residual_phase": if wet == 1 { "wetting" } else { "nonwetting" },
        "final_saturation_wetting": wetting_saturation(last.saturation_0, wet),
        "recovery_factor": recovery,
        "breakthrough_time": outcome.breakthrough_time,
        "kr_crossing": crossing,
        "converged": outcome.converged,
        "steps": solver.steps,
        "step_seconds": solver.timings,
        "neighbor_builds": solver.neighbor_builds,
        "wall_field_fits": solver.wall_field_fits(),
        "simulated_time": solver.time,
        "permeability_m2": k,
        "permeability_mD": k / MILLIDARCY,
        "body_acceleration_m_s2": g,
        "sound_speed_m_s": solver.params.sound_speed,
        "interfacial_tension_n_m": s.sigma,
        "particles_fluid": scene.particles.n_fluid,
        "particles_solid": scene.particles.n_solid(),
        "warnings": warnings,
    }))
}

fn steady_state<const D: usize>(
    s: &RelpermSettings,
    scene: &Scene<D>,
    section: &Section,
    k: Real,
) -> anyhow::Result<serde_json::Value> {
    let (_, fluids) = roles(s);
    let spec = spec_of(s, fluids);
    let porosity = scene.report.connected_porosity.max(1e-9);
    let mut rows = Vec::new();
    let mut points: Vec<TwoPhaseSample> = Vec::new();
    let mut all_converged = true;
    let mut warnings = Vec::new();
    // One set of parameters for every saturation: only the phase arrangement changes.
    let params = plan_two_phase(scene, &spec, k, porosity);
    let g = params.body_acceleration[section.axis];
    let nu = (fluids[0].viscosity / fluids[0].density).min(fluids[1].viscosity / fluids[1].density);
    let l = section_pore_length(scene);
    let window = 0.1 * l * l / nu;
    for &sw in &s.saturations {
        info!("steady state at S_w = {sw}: g = {g:.3e} m/s^2, window {window:.3e} s");
        let phases = wetting_first_phases(scene, sw);
        let mut solver = FlowSolver::with_phases(scene, params.clone(), phases)
            .map_err(|e| NumericsFailure(format!("setting up the two-phase flow: {e}")))?;
        let out = run_steady_state(
            &mut solver,
            section,
            &fluids,
            k,
            window,
            s.tolerance,
            s.max_steps,
            |_, _| {},
        )
        .map_err(|e| {
            NumericsFailure(format!(
                "the two-phase flow at S_w = {sw} went unstable: {e}"
            ))
        })?;
        all_converged &= out.converged;
        let sat = out.samples.last().unwrap().saturation_0;
        for a in 0..2 {
            if kr_out_of_range(out.kr[a], a, &fluids) {
                warnings.push(format!(
                    "kr of phase {} = {:.3} at S_w = {sw} lies outside [0, 1]",
                    if a == 0 { "wetting" } else { "nonwetting" },
                    out.kr[a]
                ));
            }
        }
        info!(
            "  S_w = {sat:.4}: kr_w = {:.4}, kr_nw = {:.4} ({} steps{})",
            out.kr[0],
            out.kr[1],
            solver.steps,
            if out.converged { "" } else { ", NOT converged" }
        );
        rows.push(json!({
            "saturation_wetting": sat,
            "kr_wetting": out.kr[0],
            "kr_nonwetting": out.kr[1],
            "flux_wetting_m_s": out.flux[0],
            "flux_nonwetting_m_s": out.flux[1],
            "converged": out.converged,
            "steps": solver.steps,
            "step_seconds": solver.timings,
            "capillary_number": fluids[1].viscosity * ((out.flux[0] + out.flux[1]) / porosity).abs() / s.sigma,
        }));
        points.push(TwoPhaseSample {
            step: solver.steps,
            time: solver.time,
            saturation_0: sat,
            flux: out.flux,
            kr: out.kr,
            max_density_error: solver.max_density_error().1,
        });
    }
    let mut by_saturation = points.clone();
    by_saturation.sort_by(|a, b| a.saturation_0.total_cmp(&b.saturation_0));
    let crossing = kr_crossing_json(&kr_crossings(&by_saturation), 0, false);
    write_csv(&s.output.join("relperm.csv"), &points, 0, None)?;
    plots(s, &points, 0, None)?;
    for w in &warnings {
        warn!("{w}");
    }
    Ok(json!({
        "process": s.process.name(),
        "contact_angle_deg": s.contact_angle_deg,
        "contact_angle_through": "wetting phase",
        "viscosity_ratio": s.nonwetting.viscosity / s.wetting.viscosity,
        "density_ratio": s.nonwetting.density / s.wetting.density,
        "capillary_number": rows.iter().map(|r| r["capillary_number"].as_f64().unwrap()).fold(0.0, Real::max),
        "initial_saturation": json!(null),
        "residual_saturation": json!(null),
        "recovery_factor": json!(null),
        "breakthrough_time": json!(null),
        "kr_crossing": crossing,
        "converged": all_converged,
        "permeability_m2": k,
        "permeability_mD": k / MILLIDARCY,
        "points": rows,
        "warnings": warnings,
    }))
}

/// The wetting phase's saturation, given phase 0's and which phase (`wet`) wets.
fn wetting_saturation(s0: Real, wet: u8) -> Real {
    if wet == 0 {
        s0
    } else {
        1.0 - s0
    }
}

/// The kr crossing (`kr_w = kr_nw`) for relperm.json, given the phase-0 saturations of every
/// crossing and which phase wets: the last crossing, on the wetting phase's saturation and,
/// for a displacement, on the invading phase's (phase 0; the drainage/imbibition paper draws
/// its curves against the displacing fluid's saturation), with how many there were (a noisy history crosses
/// more than once). `null` when the curves do not cross.
fn kr_crossing_json(crossings: &[Real], wet: u8, displacement: bool) -> serde_json::Value {
    let Some(&s0) = crossings.last() else {
        info!("the kr curves do not cross");
        return json!(null);
    };
    let wetting = wetting_saturation(s0, wet);
    if displacement {
        info!("kr crossing at S_w = {wetting:.4} (invading-phase saturation {s0:.4})");
    } else {
        info!("kr crossing at S_w = {wetting:.4}");
    }
    json!({
        "saturation_wetting": wetting,
        "saturation_invading": if displacement { json!(s0) } else { json!(null) },
        "crossings": crossings.len(),
    })
}

/// Whether `kr` of phase `a` lies outside [0, 1] beyond what viscous coupling explains: a
/// phase more viscous than the other may exceed 1 (lubrication by the less viscous films,
/// docs/validation.md, *Stratified two-phase slit*). 2 % slack for sampling noise.
fn kr_out_of_range(kr: Real, a: usize, fluids: &[Fluid; 2]) -> bool {
    let lubricated = fluids[a].viscosity > fluids[1 - a].viscosity;
    kr < -0.02 || (kr > 1.02 && !lubricated)
}

/// Warnings for a displacement whose kr, averaged over the second half, is out of range.
fn kr_warnings(samples: &[TwoPhaseSample], fluids: &[Fluid; 2]) -> Vec<String> {
    let mut out = Vec::new();
    let tail = &samples[samples.len() / 2..];
    for a in 0..2 {
        let mean = tail.iter().map(|x| x.kr[a]).sum::<Real>() / tail.len().max(1) as Real;
        if kr_out_of_range(mean, a, fluids) {
            out.push(format!(
                "phase {a}: mean kr over the second half {mean:.3} lies outside [0, 1]"
            ));
        }
    }
    out
}

fn write_csv(
    path: &Path,
    samples: &[TwoPhaseSample],
    wet: u8,
    initial_resident: Option<Real>,
) -> anyhow::Result<()> {
    let mut text = String::from(
        "step,time,saturation_wetting,kr_wetting,kr_nonwetting,recovery,flux_wetting,flux_nonwetting,max_density_error\n",
    );
    for x in samples {
        let (w, nw) = (wet as usize, 1 - wet as usize);
        let sw = wetting_saturation(x.saturation_0, wet);
        let recovery = initial_resident.map_or(String::new(), |s0| {
            format!("{:.6}", recovery_factor(s0, x.saturation_0))
        });
        text.push_str(&format!(
            "{},{:.9e},{:.6},{:.6e},{:.6e},{},{:.6e},{:.6e},{:.3e}\n",
            x.step,
            x.time,
            sw,
            x.kr[w],
            x.kr[nw],
            recovery,
            x.flux[w],
            x.flux[nw],
            x.max_density_error
        ));
    }
    write_bytes_atomic(path, text.as_bytes())?;
    Ok(())
}

fn plots(
    s: &RelpermSettings,
    samples: &[TwoPhaseSample],
    wet: u8,
    initial_resident: Option<Real>,
) -> anyhow::Result<()> {
    let (w, nw) = (wet as usize, 1 - wet as usize);
    let sw = |x: &TwoPhaseSample| wetting_saturation(x.saturation_0, wet);
    let style = if s.process == Process::SteadyState {
        Style::LineMarkers
    } else {
        Style::Line
    };
    let kr = Plot {
        title: format!("relative permeability ({})", s.process.name()),
        x_label: "wetting saturation S_w".into(),
        y_label: "kr".into(),
        x_range: Some((0.0, 1.0)),
        y_range: None,
        series: vec![
            Series {
                label: "kr_w".into(),
                points: samples.iter().map(|x| (sw(x), x.kr[w])).collect(),
                style,
            },
            Series {
                label: "kr_nw".into(),
                points: samples.iter().map(|x| (sw(x), x.kr[nw])).collect(),
                style,
            },
        ],
    };
    write_plot(&kr, &s.output.join("kr"))?;
    if let Some(s0) = initial_resident {
        let rec = Plot {
            title: format!("recovery ({})", s.process.name()),
            x_label: "time (s)".into(),
            y_label: "recovery factor".into(),
            x_range: None,
            y_range: Some((0.0, 1.0)),
            series: vec![Series {
                label: "displaced fluid recovered".into(),
                points: samples
                    .iter()
                    .map(|x| (x.time, recovery_factor(s0, x.saturation_0)))
                    .collect(),
                style: Style::Line,
            }],
        };
        write_plot(&rec, &s.output.join("recovery"))?;
    }
    Ok(())
}

/// Recovery factor of the resident phase: `(S_r,0 - S_r) / S_r,0`, with the resident
/// saturation `S_r = 1 - saturation_0` (phase 0 invades).
fn recovery_factor(initial_resident: Real, saturation_0: Real) -> Real {
    (initial_resident - (1.0 - saturation_0)) / initial_resident.max(1e-12)
}

fn write_state<const D: usize>(
    path: &Path,
    scene: &Scene<D>,
    snap: &Snapshot<D>,
    s: &FlowSolver<D>,
) -> anyhow::Result<()> {
    let attrs = [("sound_speed_m_s", AttrValue::F64(s.params.sound_speed))];
    state::write_state(path, scene, snap, &attrs)
}

/// The `.pvd` time series of the phase field (with --vtk).
struct Frames {
    dir: Option<PathBuf>,
    entries: Vec<(f64, String)>,
    error: Option<anyhow::Error>,
}

impl Frames {
    fn new(s: &RelpermSettings) -> Self {
        Self {
            dir: s.vtk.then(|| s.output.clone()),
            entries: Vec::new(),
            error: None,
        }
    }

    fn add<const D: usize>(&mut self, s: &FlowSolver<D>) {
        let Some(dir) = &self.dir else { return };
        if self.error.is_some() {
            return;
        }
        let name = format!("series/frame_{:05}.vtu", self.entries.len());
        let snap = Snapshot::of(s);
        let positions = flatten(&snap.positions);
        let velocity = flatten(&snap.velocity);
        let fields = [
            ("phase", FieldRef::U8(&snap.phase)),
            ("velocity", FieldRef::Vector(&velocity)),
            ("pressure", FieldRef::Scalar(&snap.pressure)),
        ];
        let result = std::fs::create_dir_all(dir.join("series"))
            .map_err(anyhow::Error::from)
            .and_then(|_| write_vtu(&dir.join(&name), D, &positions, &fields).map_err(Into::into));
        match result {
            Ok(()) => self.entries.push((s.time, name)),
            Err(e) => self.error = Some(e),
        }
    }

    fn finish(self) -> anyhow::Result<()> {
        if let Some(e) = self.error {
            return Err(e);
        }
        if let Some(dir) = &self.dir {
            let path = dir.join("series.pvd");
            write_pvd(&path, &self.entries)?;
            info!("wrote {} ({} frames)", path.display(), self.entries.len());
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sat(j: &serde_json::Value, key: &str) -> Real {
        j[key].as_f64().unwrap()
    }

    /// The crossing is reported on the wetting phase's saturation and, for a displacement, on
    /// the invading phase's (phase 0): complements when the non-wetting phase invades
    /// (drainage, `wet = 1`), equal when the wetting phase does (imbibition).
    #[test]
    fn crossing_is_reported_on_both_saturations() {
        let drainage = kr_crossing_json(&[0.3, 0.42], 1, true);
        assert_eq!(drainage["crossings"], 2, "{drainage}");
        assert!((sat(&drainage, "saturation_invading") - 0.42).abs() < 1e-15);
        assert!((sat(&drainage, "saturation_wetting") - 0.58).abs() < 1e-15);
        let imbibition = kr_crossing_json(&[0.42], 0, true);
        assert_eq!(sat(&imbibition, "saturation_wetting"), 0.42);
        assert_eq!(sat(&imbibition, "saturation_invading"), 0.42);
        let steady = kr_crossing_json(&[0.42], 0, false);
        assert_eq!(sat(&steady, "saturation_wetting"), 0.42);
        assert!(steady["saturation_invading"].is_null(), "{steady}");
        assert!(kr_crossing_json(&[], 1, true).is_null());
    }
}
