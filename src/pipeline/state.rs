//! Run state for `flow` and `relperm`: the last good snapshot and the state file
//! (scene datasets plus velocity, number density, pressure, phase; DESIGN.md).

use crate::io::scene_file::write_scene_with_fields;
use crate::io::{AttrValue, FieldRef};
use crate::math::{Real, Vector};
use crate::scene::Scene;
use crate::solvers::integrator::FlowSolver;
use crate::solvers::model::Model;
use std::path::Path;

/// Phase written for solid particles (fluid particles carry 0 or 1).
pub const SOLID_PHASE: u8 = 2;

/// Copy of the solver state at one step: the last state that passed the stability checks.
pub struct Snapshot<const D: usize> {
    pub step: usize,
    pub time: Real,
    pub positions: Vec<Vector<D>>,
    pub velocity: Vec<Vector<D>>,
    pub number_density: Vec<Real>,
    pub pressure: Vec<Real>,
    /// Phase of every particle: fluid phase (0 in single-phase runs), solid [`SOLID_PHASE`].
    pub phase: Vec<u8>,
}

impl<const D: usize> Snapshot<D> {
    pub fn of<M: Model<D>>(s: &FlowSolver<D, M>) -> Self {
        Self {
            step: s.steps,
            time: s.time,
            positions: s.in_scene_order(&s.positions),
            velocity: s.in_scene_order(&s.velocity),
            number_density: s.in_scene_order(&s.number_density),
            pressure: s.in_scene_order(&s.pressure),
            phase: all_phases(s),
        }
    }
}

/// Phase of every particle of a solver (see [`Snapshot::phase`]), in the scene's order.
pub fn all_phases<const D: usize, M: Model<D>>(s: &FlowSolver<D, M>) -> Vec<u8> {
    let mut phase = s.in_scene_order(s.model.phases());
    phase.resize(s.n_fluid, 0);
    phase.resize(s.positions.len(), SOLID_PHASE);
    phase
}

/// Vectors as one flat component array (x fastest), as the file writers take them.
pub fn flatten<const D: usize>(v: &[Vector<D>]) -> Vec<Real> {
    v.iter().flat_map(|x| x.iter().copied()).collect()
}

/// Write `snap` on top of `scene` as a state file with extra root attributes (atomic).
pub fn write_state<const D: usize>(
    path: &Path,
    scene: &Scene<D>,
    snap: &Snapshot<D>,
    attrs: &[(&str, AttrValue)],
) -> anyhow::Result<()> {
    let mut state = scene.clone();
    state.particles.positions = snap.positions.clone();
    let velocity = flatten(&snap.velocity);
    let mut all = vec![
        ("step", AttrValue::U64(snap.step as u64)),
        ("time", AttrValue::F64(snap.time)),
    ];
    all.extend(attrs.iter().cloned());
    let fields = [
        ("velocity", FieldRef::Vector(&velocity)),
        ("number_density", FieldRef::Scalar(&snap.number_density)),
        ("pressure", FieldRef::Scalar(&snap.pressure)),
        ("phase", FieldRef::U8(&snap.phase)),
    ];
    write_scene_with_fields(path, &state, &all, &fields)?;
    Ok(())
}
