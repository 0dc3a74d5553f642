//! `porekit flow`: scene -> single-phase SPH to steady state -> permeability.

use crate::io::scene_file::{read_scene, read_scene_dim};
use crate::io::{write_bytes_atomic, AttrValue, FieldRef};
use crate::math::{axis_name, parse_axis, Real};
use crate::mesh::drop_solid_beyond;
use crate::pipeline::state::{self, flatten, Snapshot};
use crate::pipeline::NumericsFailure;
use crate::scene::Scene;
use crate::solvers::flow::{plan_run, pore_length, FlowSolver, RunSpec, Sample};
use crate::{info, warn};
use anyhow::{bail, Context};
use serde_json::json;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// One millidarcy in m^2.
pub const MILLIDARCY: Real = 9.869_233e-16;

#[derive(Clone, Debug)]
pub struct FlowSettings {
    pub scene: PathBuf,
    pub output: PathBuf,
    /// `None`: the scene's flow axis; `all`: every periodic axis.
    pub axis: Option<String>,
    pub spec: RunSpec,
    pub vtk: bool,
}

pub fn run(s: &FlowSettings) -> anyhow::Result<()> {
    let dim = read_scene_dim(&s.scene)?;
    match dim {
        2 => run_dim::<2>(s),
        3 => run_dim::<3>(s),
        d => bail!("{}: dim = {d}, expected 2 or 3", s.scene.display()),
    }
}

fn run_dim<const D: usize>(s: &FlowSettings) -> anyhow::Result<()> {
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
    let axes: Vec<usize> = match s.axis.as_deref() {
        None => vec![scene.flow_axis],
        Some("all") => (0..D).collect(),
        Some(a) => vec![parse_axis(a, D).with_context(|| {
            format!(
                "--axis must be x, y{} or all for a {D}D scene, got {a:?}",
                if D == 3 { ", z" } else { "" }
            )
        })?],
    };
    for &a in &axes {
        if !scene.domain.periodic[a] {
            bail!(
                "{}: the scene is not periodic along {} (walls there), so no body-force flow can be driven along it; mesh with --lateral periodic or --flow-axis {}",
                s.scene.display(),
                axis_name(a),
                axis_name(a)
            );
        }
    }
    std::fs::create_dir_all(&s.output)
        .with_context(|| format!("cannot create output directory {}", s.output.display()))?;
    let many = axes.len() > 1;
    let mut runs = Vec::new();
    for &a in &axes {
        let suffix = if many {
            format!("-{}", axis_name(a))
        } else {
            String::new()
        };
        runs.push(run_axis(s, &scene, a, &suffix)?);
    }
    let result = if many {
        // k_ij: drive along i, superficial velocity component j.
        let tensor: Vec<Vec<Real>> = runs
            .iter()
            .map(|r| {
                r["permeability_tensor_row_m2"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|v| v.as_f64().unwrap())
                    .collect()
            })
            .collect();
        let mut asym: Real = 0.0;
        let scale = (0..D).map(|i| tensor[i][i].abs()).fold(0.0, Real::max);
        for i in 0..D {
            for j in 0..D {
                asym = asym.max((tensor[i][j] - tensor[j][i]).abs() / scale);
            }
        }
        json!({
            "axis": "all",
            "permeability_tensor_m2": tensor,
            "permeability_tensor_mD": tensor.iter().map(|r| r.iter().map(|k| k / MILLIDARCY).collect::<Vec<_>>()).collect::<Vec<_>>(),
            "symmetry_error": asym,
            "converged": runs.iter().all(|r| r["converged"].as_bool() == Some(true)),
            "runs": runs,
        })
    } else {
        runs.pop().unwrap()
    };
    let path = s.output.join("flow.json");
    write_bytes_atomic(&path, serde_json::to_string_pretty(&result)?.as_bytes())?;
    info!("wrote {}", path.display());
    Ok(())
}

fn run_axis<const D: usize>(
    s: &FlowSettings,
    scene: &Scene<D>,
    axis: usize,
    suffix: &str,
) -> anyhow::Result<serde_json::Value> {
    let (params, ctl) = plan_run(scene, &s.spec, axis);
    let g = params.body_acceleration[axis];
    let nu = params.kinematic_viscosity();
    info!(
        "flow along {}: {} fluid + {} wall particles, g = {:.3e} m/s^2, c = {:.3e} m/s, window {:.3e} s, tolerance {:.1e}",
        axis_name(axis),
        scene.particles.n_fluid,
        scene.particles.n_solid(),
        g,
        params.sound_speed,
        ctl.window,
        ctl.tolerance
    );
    let start = Instant::now();
    let mut solver = FlowSolver::new(scene, params.clone())
        .map_err(|e| NumericsFailure(format!("setting up the flow: {e}")))?;
    let mut last_good = Snapshot::of(&solver);
    let mut last_print = Instant::now();
    let mut history: Vec<Sample> = Vec::new();
    let outcome = solver.run_to_steady(&ctl, |sv, smp| {
        last_good = Snapshot::of(sv);
        history.push(smp.clone());
        if last_print.elapsed().as_secs_f64() > 5.0 {
            last_print = Instant::now();
            info!(
                "  step {:>8}  t = {:.4e} s  U_D = {:.4e} m/s  k = {:.4e} m^2",
                smp.step,
                smp.time,
                smp.darcy_velocity,
                nu * params.density * smp.darcy_velocity / (params.density * g)
            );
        }
    });
    let state_path = s.output.join(format!("state{suffix}.h5"));
    let outcome = match outcome {
        Ok(o) => o,
        Err(e) => {
            let failed_at = solver.steps;
            write_state(&state_path, scene, &last_good, &params, axis)?;
            write_history(&s.output.join(format!("history{suffix}.csv")), &history)?;
            return Err(NumericsFailure(format!("the flow went unstable at step {failed_at}: {e}; the last good state (step {}) is in {}", last_good.step, state_path.display())).into());
        }
    };
    let wall = start.elapsed().as_secs_f64();
    let ud = solver.darcy_velocity();
    let mu = params.viscosity;
    let k = mu * ud[axis] / (params.density * g);
    let row: Vec<Real> = (0..D).map(|j| mu * ud[j] / (params.density * g)).collect();
    let porosity = scene.porosity;
    let pore_velocity = ud[axis] / porosity;
    let l = pore_length(scene);
    let re = pore_velocity.abs() * l / nu;
    if re > 0.1 {
        warn!("pore Reynolds number {re:.3} > 0.1: inertia may bias the permeability; lower --acceleration");
    }
    if !outcome.converged {
        warn!(
            "not converged within --max-steps {}: the permeability is not at steady state",
            ctl.max_steps
        );
    }
    let steps = solver.steps;
    let n_fluid = scene.particles.n_fluid;
    info!(
        "k_{} = {:.6e} m^2 = {:.6e} mD = {:.6e} spacing^2 ({} steps, {:.1} s, {})",
        axis_name(axis),
        k,
        k / MILLIDARCY,
        k / (scene.spacing * scene.spacing),
        steps,
        wall,
        if outcome.converged {
            "converged"
        } else {
            "NOT converged"
        }
    );
    write_history(
        &s.output.join(format!("history{suffix}.csv")),
        &outcome.samples,
    )?;
    write_state(&state_path, scene, &Snapshot::of(&solver), &params, axis)?;
    if s.vtk {
        write_flow_vtu(&s.output.join(format!("flow{suffix}.vtu")), scene, &solver)?;
    }
    Ok(json!({
        "axis": axis_name(axis).to_string(),
        "permeability_m2": k,
        "permeability_mD": k / MILLIDARCY,
        "permeability_reduced": k / (scene.spacing * scene.spacing),
        "permeability_tensor_row_m2": row,
        "porosity": porosity,
        "darcy_velocity": ud.as_slice(),
        "mean_pore_velocity": pore_velocity,
        "reynolds": re,
        "reynolds_length_m": l,
        "converged": outcome.converged,
        "steps": steps,
        "simulated_time": solver.time,
        "wall_seconds": wall,
        "particle_steps_per_second": n_fluid as Real * steps as Real / wall,
        "particles_fluid": n_fluid,
        "particles_solid": scene.particles.n_solid(),
        "particles_solid_dropped": scene.report.solid_dropped,
        "neighbor_builds": solver.neighbor_builds,
        "neighbor_skin_m": params.skin,
        "sweeps_per_step": if params.one_sweep() { 1 } else { 2 },
        "cell_reynolds": params.sound_speed * scene.smoothing_length / params.kinematic_viscosity(),
        "step_seconds": solver.timings,
        "density_kg_m3": params.density,
        "viscosity_pa_s": mu,
        "body_acceleration_m_s2": g,
        "sound_speed_m_s": params.sound_speed,
        "mach": solver.max_speed() / params.sound_speed,
        "background_pressure_pa": params.background_pressure,
        "max_density_error": solver.max_density_error().1,
        "tolerance": ctl.tolerance,
        "window_s": ctl.window,
    }))
}

fn write_history(path: &Path, samples: &[Sample]) -> anyhow::Result<()> {
    let mut text = String::from("step,time,darcy_velocity,kinetic_energy,max_density_error\n");
    for s in samples {
        text.push_str(&format!(
            "{},{:.9e},{:.9e},{:.9e},{:.6e}\n",
            s.step, s.time, s.darcy_velocity, s.kinetic_energy, s.max_density_error
        ));
    }
    write_bytes_atomic(path, text.as_bytes())?;
    Ok(())
}

/// State file of a flow run: the snapshot plus the run parameters.
fn write_state<const D: usize>(
    path: &Path,
    scene: &Scene<D>,
    snap: &Snapshot<D>,
    params: &crate::solvers::flow::FlowParams<D>,
    axis: usize,
) -> anyhow::Result<()> {
    let attrs = [
        ("axis", AttrValue::U64(axis as u64)),
        ("density_kg_m3", AttrValue::F64(params.density)),
        ("viscosity_pa_s", AttrValue::F64(params.viscosity)),
        (
            "body_acceleration_m_s2",
            AttrValue::F64(params.body_acceleration[axis]),
        ),
        ("sound_speed_m_s", AttrValue::F64(params.sound_speed)),
        (
            "background_pressure_pa",
            AttrValue::F64(params.background_pressure),
        ),
    ];
    state::write_state(path, scene, snap, &attrs)
}

fn write_flow_vtu<const D: usize>(
    path: &Path,
    scene: &Scene<D>,
    solver: &FlowSolver<D>,
) -> anyhow::Result<()> {
    let snap = state::Snapshot::of(solver);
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
