//! Weakly compressible SPH in time: the step, its time-step rule and its stability checks,
//! for any fluid model (`solvers::model`).
//!
//! One step (kick-drift-kick, one force evaluation): `v += dt/2 a`, `x += dt v`, then
//! number density, EOS pressure, wall extrapolation and accelerations at the new positions,
//! `v += dt/2 a`. With the continuity equation the density comes from a sweep over the pairs
//! before the momentum sweep, or, where the cell Reynolds number allows, from the same sweep
//! with the density lagged half a step (`solvers::params::Sweeps`). Wall particles are frozen; the only work
//! on them is the extrapolation. Neighbour lists (radius = support + skin, the skin sized for
//! the expected Mach number) are rebuilt only after the fastest particle could have moved half
//! the skin. Each fluid pair is listed once (`neighbors::HalfList`);
//! at each rebuild the fluid particles are renumbered in cell order, so neighbours sit close
//! in memory. [`FlowSolver::fluid_id`] maps the current numbering to the scene's.
//!
//! The model `M` adds its own terms: [`SinglePhase`] none, [`TwoPhase`] a phase per fluid
//! particle, per-phase mass and viscosity, the pairwise force and the wall adhesion.
//!
//! With the transport-velocity formulation (Adami, Hu & Adams 2013; on when
//! `FlowParams::transport_pressure` > 0) the particles drift with the transport velocity
//! `v~ = v + dt/2 a_b` after the first half kick, `a_b` the background-pressure acceleration of
//! the last force evaluation (`physics::momentum`), which pushes each particle towards an
//! arrangement on which a uniform pressure exerts no force, walls included; the momentum `v`
//! keeps the EOS pressure without the background and gains the extra stress
//! `A = rho v (v~ - v)`. Two choices differ from the paper, which sums the density
//! (docs/steady-stokes.md, *Long-run drift*): the continuity equation keeps the momentum
//! velocity (the kernel sum follows the irregular arrangement and scatters far more than the
//! flow's own density variation at the Mach numbers of Stokes runs), and the fluid's mean
//! number density is held at `n0` after each step's density update. The fluid volume of a
//! closed periodic pore space is fixed, so its mean density is too; the continuity equation's
//! truncation error lets it creep up, and the spurious mean pressure that follows acts on
//! every near-wall irregularity.

use crate::kernel::Kernel;
use crate::math::{Domain, Real, Vector};
use crate::neighbors::{CellList, HalfList, NeighborError, NeighborList};
use crate::physics::density::{continuity_rate, number_density, shifting};
use crate::physics::eos::LinearEos;
use crate::physics::momentum::{
    pair_factors, Fields, MomentumSweep, SweepOut, TransportFields, TransportRates,
};
use crate::physics::wall::{extrapolate, WallState};
use crate::physics::{lattice_laplacian_factor, lattice_number_density, PairKernels};
use crate::scene::Scene;
use crate::solvers::model::{ListRebuild, Model, ModelSetup, ModelState, SinglePhase, TwoPhase};
use crate::solvers::params::{DensityMethod, FlowParams, TwoPhaseParams};
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

/// Why a step could not be taken.
#[derive(Debug, thiserror::Error)]
pub enum Instability {
    #[error("non-finite velocity at fluid particle {particle}")]
    NonFinite { particle: usize },
    #[error("relative number-density error {error:.3} above the limit {limit} at fluid particle {particle}")]
    Density {
        particle: usize,
        error: Real,
        limit: Real,
    },
    #[error("fluid particle {particle} came within {distance:.3} spacings of wall particle {wall} (wall penetration)")]
    Penetration {
        particle: usize,
        wall: usize,
        distance: Real,
    },
    #[error(transparent)]
    Neighbor(#[from] NeighborError),
}

/// Wall-clock seconds spent in each part of the steps so far.
#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct StepTimings {
    /// Neighbour-list rebuilds (with the renumbering).
    pub neighbors: Real,
    /// Number density (continuity or summation sweep) and shifting.
    pub density: Real,
    /// Pressure and the wall extrapolation.
    pub walls: Real,
    /// The momentum sweep (pressure, viscous and pair forces).
    pub forces: Real,
    /// Kicks and drifts.
    pub integration: Real,
}

/// Adds the time since the last lap to a counter.
struct Lap(Instant);

impl Lap {
    fn lap(&mut self, counter: &mut Real) {
        let now = Instant::now();
        *counter += (now - self.0).as_secs_f64();
        self.0 = now;
    }
}

/// Everything the steps to come depend on, in the solver's current particle numbering (the
/// work arrays each step recomputes left out): a solver restored from it on the same scene
/// and parameters takes the same steps as the one it was saved from, bit for bit.
#[derive(Clone, Debug, PartialEq)]
pub struct SolverState<const D: usize> {
    pub time: Real,
    pub steps: usize,
    pub neighbor_builds: usize,
    /// Fluid then wall, as [`FlowSolver::positions`] and the fields after it.
    pub positions: Vec<Vector<D>>,
    pub velocity: Vec<Vector<D>>,
    pub number_density: Vec<Real>,
    pub pressure: Vec<Real>,
    /// Fluid accelerations of the last force evaluation: the next step's first half kick.
    pub accel: Vec<Vector<D>>,
    /// Fluid `dn/dt` of the last sweep (continuity runs; empty with summation).
    pub density_rate: Vec<Real>,
    /// Fluid background-pressure accelerations of the last force evaluation
    /// (transport-velocity runs; empty without).
    pub transport_accel: Vec<Vector<D>>,
    /// Scene index of each fluid particle.
    pub fluid_id: Vec<u32>,
    /// Fluid positions at the last neighbour build: the lists are built again from them.
    pub built_at: Vec<Vector<D>>,
    pub model: ModelState<D>,
}

/// Why a saved state does not fit a solver.
#[derive(Debug, thiserror::Error)]
#[error("the saved solver state does not fit this run: {0}")]
pub struct StateMismatch(pub String);

/// A two-phase run.
pub type TwoPhaseSolver<const D: usize> = FlowSolver<D, TwoPhase<D>>;

/// The state of a flow run with fluid model `M` and the work arrays of its steps.
pub struct FlowSolver<const D: usize, M = SinglePhase> {
    pub params: FlowParams<D>,
    /// The fluid model and its state.
    pub model: M,
    pub kernel: Kernel,
    pub domain: Domain<D>,
    pub spacing: Real,
    pub eos: LinearEos,
    laplacian_factor: Real,
    /// Fluid then wall positions (m).
    pub positions: Vec<Vector<D>>,
    pub n_fluid: usize,
    /// Fluid velocities, then extrapolated wall velocities (m/s).
    pub velocity: Vec<Vector<D>>,
    /// Number densities, fluid then wall (1/m^D).
    pub number_density: Vec<Real>,
    /// Pressures, fluid then wall (Pa).
    pub pressure: Vec<Real>,
    accel: Vec<Vector<D>>,
    density_rate: Vec<Real>,
    /// Transport-velocity runs (else empty): the background-pressure acceleration `a_b` of
    /// each fluid particle at the last force evaluation, the shift velocity `v~ - v =
    /// dt/2 a_b` of this step's drift, and `rho (v~ - v)` of each particle, fluid then wall
    /// (walls zero), for the extra stress.
    transport_accel: Vec<Vector<D>>,
    shift_velocity: Vec<Vector<D>>,
    stress: Vec<Vector<D>>,
    /// Transport-velocity runs: each fluid particle's `((dn/dt, a), a_b)` from the last sweep.
    transport_rates: Vec<TransportRates<D>>,
    transport_scratch: Vec<TransportRates<D>>,
    /// One-sweep runs: each fluid particle's `(dn/dt, a)` from the last sweep.
    rates: Vec<(Real, Vector<D>)>,
    shift: Vec<Vector<D>>,
    /// Scene index of each fluid particle (they are renumbered in cell order at rebuilds).
    fluid_id: Vec<u32>,
    /// Fluid pairs once each, with the wall neighbours of each fluid particle, within the
    /// kernel support (+ skin).
    pairs: HalfList,
    /// Fluid neighbours of each wall particle.
    wall_neighbors: NeighborList,
    scalar_scratch: Vec<Real>,
    vector_scratch: Vec<Vector<D>>,
    rate_scratch: Vec<(Real, Vector<D>)>,
    /// The pair terms' kernel factors, tabulated in `r^2`.
    pair_kernels: PairKernels,
    /// `p / n^2` and `1 / n` of every particle at the last force evaluation.
    pair_factors: (Vec<Real>, Vec<Real>),
    /// Fluid positions at the last neighbour build: the lists hold until some particle has
    /// moved half the skin from its place there.
    built_at: Vec<Vector<D>>,
    /// Set by the caller to end [`FlowSolver::advance_capped`] after the step under way (a
    /// stop request from outside the numerics).
    cancel: Option<Arc<AtomicBool>>,
    pub time: Real,
    pub steps: usize,
    pub neighbor_builds: usize,
    pub timings: StepTimings,
}

impl<const D: usize> FlowSolver<D, SinglePhase> {
    /// A single-phase run.
    pub fn new(scene: &Scene<D>, params: FlowParams<D>) -> Result<Self, Instability> {
        Self::build(scene, params, |setup| Ok(SinglePhase::new(setup)))
    }
}

impl<const D: usize> FlowSolver<D, TwoPhase<D>> {
    /// A two-phase run with `phases[i]` (0 or 1) for each fluid particle.
    pub fn with_phases(
        scene: &Scene<D>,
        params: TwoPhaseParams<D>,
        phases: Vec<u8>,
    ) -> Result<Self, Instability> {
        assert_eq!(
            phases.len(),
            scene.particles.n_fluid,
            "one phase per fluid particle"
        );
        let TwoPhaseParams { flow, interface } = params;
        Self::build(scene, flow, |setup| {
            Ok(TwoPhase::new(setup, interface, phases)?)
        })
    }

    /// Fits of the wall field so far, in fits of every fluid particle (`physics::adhesion`).
    pub fn wall_field_fits(&self) -> Real {
        self.model.wall_field_fits() as Real / self.n_fluid.max(1) as Real
    }
}

impl<const D: usize, M: Model<D>> FlowSolver<D, M> {
    /// The run on `scene` with the model `make` builds, at rest, with the accelerations of
    /// the first step.
    fn build(
        scene: &Scene<D>,
        params: FlowParams<D>,
        make: impl FnOnce(&ModelSetup<'_, D>) -> Result<M, Instability>,
    ) -> Result<Self, Instability> {
        let kernel = Kernel::new(scene.kernel, scene.smoothing_length, D);
        let n0 = lattice_number_density(scene.kernel, scene.smoothing_length, scene.spacing, D);
        let p = &scene.particles;
        let n = p.len();
        let positions: Vec<Vector<D>> = p.positions.iter().map(|x| scene.domain.wrap(*x)).collect();
        let model = make(&ModelSetup {
            params: &params,
            positions: &positions,
            n_fluid: p.n_fluid,
            domain: &scene.domain,
            spacing: scene.spacing,
            rest_number_density: n0,
        })?;
        let background = model.eos_background(params.background_pressure);
        let transport = |len: usize| {
            let on = params.transport_velocity();
            vec![Vector::<D>::zeros(); if on { len } else { 0 }]
        };
        let eos = LinearEos {
            sound_speed: params.sound_speed,
            mass: params.density / n0,
            rest_number_density: n0,
            background,
        };
        let mut solver = Self {
            cancel: None,
            model,
            kernel,
            domain: scene.domain,
            spacing: scene.spacing,
            eos,
            laplacian_factor: lattice_laplacian_factor(
                scene.kernel,
                scene.smoothing_length,
                scene.spacing,
                D,
            ),
            positions,
            n_fluid: p.n_fluid,
            velocity: vec![Vector::<D>::zeros(); n],
            number_density: vec![n0; n],
            pressure: vec![background; n],
            accel: vec![Vector::<D>::zeros(); p.n_fluid],
            shift: if params.shifting > 0.0 {
                vec![Vector::<D>::zeros(); p.n_fluid]
            } else {
                Vec::new()
            },
            density_rate: if params.density_method == DensityMethod::Continuity {
                vec![0.0; p.n_fluid]
            } else {
                Vec::new()
            },
            transport_accel: transport(p.n_fluid),
            shift_velocity: transport(p.n_fluid),
            stress: transport(n),
            transport_rates: Vec::new(),
            transport_scratch: Vec::new(),
            rates: Vec::new(),
            fluid_id: (0..p.n_fluid as u32).collect(),
            pairs: HalfList::default(),
            wall_neighbors: NeighborList::default(),
            scalar_scratch: Vec::new(),
            vector_scratch: Vec::new(),
            rate_scratch: Vec::new(),
            pair_kernels: PairKernels::new(&kernel),
            pair_factors: (Vec::new(), Vec::new()),
            built_at: Vec::new(),
            time: 0.0,
            steps: 0,
            neighbor_builds: 0,
            timings: StepTimings::default(),
            params,
        };
        solver.rebuild_neighbors()?;
        if solver.params.density_method == DensityMethod::Summation {
            solver.sum_number_density();
        }
        solver.compute_accelerations();
        Ok(solver)
    }

    fn rebuild_neighbors(&mut self) -> Result<(), NeighborError> {
        let nf = self.n_fluid;
        let fluid_cells = CellList::new(&self.positions[..nf], &self.domain, self.list_radius())?;
        self.renumber_fluid(fluid_cells.cell_order());
        self.build_lists(fluid_cells.into_cell_numbering())
    }

    /// Range of the neighbour lists: the kernel support plus the skin.
    fn list_radius(&self) -> Real {
        self.kernel.support + self.params.skin
    }

    /// Build every list from the current positions, the fluid already in the cell order of
    /// `fluid_cells`.
    fn build_lists(&mut self, fluid_cells: CellList<D>) -> Result<(), NeighborError> {
        // Both lists hold every pair that may come within their range before the next
        // rebuild; a pair farther apart than `radius` at the build stays beyond the support.
        let radius = self.list_radius();
        let nf = self.n_fluid;
        let all = CellList::new(&self.positions, &self.domain, radius)?;
        self.pairs = HalfList::from_cells(&all, &self.positions, nf);
        self.model.rebuild_lists(&ListRebuild {
            positions: &self.positions,
            n_fluid: nf,
            domain: &self.domain,
            radius,
            skin: self.params.skin,
        })?;
        self.wall_neighbors = NeighborList::cross(&fluid_cells, &self.positions[nf..], None);
        self.built_at.clear();
        self.built_at.extend_from_slice(&self.positions[..nf]);
        self.neighbor_builds += 1;
        Ok(())
    }

    /// The state the steps to come depend on.
    pub fn save(&self) -> SolverState<D> {
        SolverState {
            time: self.time,
            steps: self.steps,
            neighbor_builds: self.neighbor_builds,
            positions: self.positions.clone(),
            velocity: self.velocity.clone(),
            number_density: self.number_density.clone(),
            pressure: self.pressure.clone(),
            accel: self.accel.clone(),
            density_rate: self.density_rate.clone(),
            transport_accel: self.transport_accel.clone(),
            fluid_id: self.fluid_id.clone(),
            built_at: self.built_at.clone(),
            model: self.model.save(),
        }
    }

    /// Take up `state` from [`FlowSolver::save`] of a run on the same scene with the same
    /// parameters. The neighbour lists are built again from the positions of the last
    /// build; the fluid is in cell order there already, so the build renumbers nothing and
    /// the lists, and with them every sum, come out as they were.
    pub fn restore(&mut self, state: SolverState<D>) -> Result<(), StateMismatch> {
        let (n, nf) = (self.positions.len(), self.n_fluid);
        let lengths = [
            ("positions", state.positions.len(), n),
            ("velocity", state.velocity.len(), n),
            ("number_density", state.number_density.len(), n),
            ("pressure", state.pressure.len(), n),
            ("acceleration", state.accel.len(), nf),
            (
                "density_rate",
                state.density_rate.len(),
                self.density_rate.len(),
            ),
            (
                "transport_acceleration",
                state.transport_accel.len(),
                self.transport_accel.len(),
            ),
            ("fluid_id", state.fluid_id.len(), nf),
            ("built_at", state.built_at.len(), nf),
        ];
        for (name, got, want) in lengths {
            if got != want {
                return Err(StateMismatch(format!(
                    "{name} has {got} entries, this run {want}"
                )));
            }
        }
        let mut seen = vec![false; nf];
        for &id in &state.fluid_id {
            match seen.get_mut(id as usize) {
                Some(s) if !*s => *s = true,
                _ => {
                    return Err(StateMismatch(format!(
                        "fluid_id is not a permutation of 0..{nf} (at {id})"
                    )))
                }
            }
        }
        // The walls never move: the saved ones must be this scene's.
        if state.positions[nf..] != self.positions[nf..] {
            return Err(StateMismatch(
                "the wall particles are not this scene's".into(),
            ));
        }
        // From here on a failure leaves the solver unusable; the caller gives the run up.
        self.model.restore(&state.model).map_err(StateMismatch)?;
        self.positions = state.positions;
        self.velocity = state.velocity;
        self.number_density = state.number_density;
        self.pressure = state.pressure;
        self.accel = state.accel;
        self.density_rate = state.density_rate;
        self.transport_accel = state.transport_accel;
        self.fluid_id = state.fluid_id;
        // The lists as the last build made them: from the positions of then.
        let now: Vec<Vector<D>> = self.positions[..nf].to_vec();
        self.positions[..nf].copy_from_slice(&state.built_at);
        let built = CellList::new(&self.positions[..nf], &self.domain, self.list_radius())
            .map_err(|e| StateMismatch(e.to_string()))
            .and_then(|cells| {
                let in_order = cells
                    .cell_order()
                    .iter()
                    .enumerate()
                    .all(|(k, &i)| k == i as usize);
                if in_order {
                    Ok(cells.into_cell_numbering())
                } else {
                    Err(StateMismatch(
                        "the fluid is not in the cell order of its last neighbour build".into(),
                    ))
                }
            })
            .and_then(|cells| {
                self.build_lists(cells)
                    .map_err(|e| StateMismatch(e.to_string()))
            });
        self.positions[..nf].copy_from_slice(&now);
        built?;
        self.time = state.time;
        self.steps = state.steps;
        self.neighbor_builds = state.neighbor_builds;
        Ok(())
    }

    /// Renumber the fluid particles: new particle `k` is old particle `order[k]`.
    fn renumber_fluid(&mut self, order: &[u32]) {
        fn permute<T: Copy>(v: &mut [T], order: &[u32]) {
            if v.is_empty() {
                return;
            }
            let old = v[..order.len()].to_vec();
            for (x, &o) in v.iter_mut().zip(order) {
                *x = old[o as usize];
            }
        }
        permute(&mut self.positions, order);
        permute(&mut self.velocity, order);
        permute(&mut self.number_density, order);
        permute(&mut self.pressure, order);
        permute(&mut self.accel, order);
        permute(&mut self.density_rate, order);
        permute(&mut self.transport_accel, order);
        permute(&mut self.shift_velocity, order);
        permute(&mut self.shift, order);
        permute(&mut self.fluid_id, order);
        self.model.renumber(order);
    }

    /// Scene index of each fluid particle.
    pub fn fluid_id(&self) -> &[u32] {
        &self.fluid_id
    }

    /// A per-particle field (fluid then wall, or fluid only) in the scene's order.
    pub fn in_scene_order<T: Copy>(&self, field: &[T]) -> Vec<T> {
        let mut out = field.to_vec();
        if field.is_empty() {
            return out;
        }
        for (k, &id) in self.fluid_id.iter().enumerate() {
            out[id as usize] = field[k];
        }
        out
    }

    fn sum_number_density(&mut self) {
        let nf = self.n_fluid;
        number_density(
            &mut self.number_density[..nf],
            &mut self.scalar_scratch,
            &self.positions,
            &self.pairs,
            &self.kernel,
            &self.domain,
        );
    }

    /// Advance the number density over `dt` with the continuity equation.
    fn integrate_number_density(&mut self, dt: Real) {
        let nf = self.n_fluid;
        continuity_rate(
            &mut self.density_rate,
            &mut self.scalar_scratch,
            &self.positions,
            &self.velocity[..nf],
            dt,
            &self.pairs,
            &self.pair_kernels,
            &self.domain,
        );
        let n = self.number_density[..nf].par_iter_mut();
        n.zip(&self.density_rate).for_each(|(n, r)| *n += dt * r);
    }

    /// Shift the fluid's number densities by one amount so that their mean is `n0` (the sum
    /// in particle order, so the result does not depend on the thread count).
    fn hold_mean_density(&mut self) {
        let nf = self.n_fluid;
        let n0 = self.eos.rest_number_density;
        let excess = self.number_density[..nf].iter().sum::<Real>() / nf as Real - n0;
        self.number_density[..nf]
            .par_iter_mut()
            .for_each(|n| *n -= excess);
    }

    /// Pressure, wall extrapolation and fluid accelerations at the current state; one-sweep
    /// runs also get the continuity rate (`rates`, `density_rate`).
    fn compute_accelerations(&mut self) {
        let mut clock = Lap(Instant::now());
        let nf = self.n_fluid;
        let eos = self.eos;
        let p = self.pressure[..nf].par_iter_mut();
        p.zip(&self.number_density[..nf])
            .for_each(|(p, &n)| *p = eos.pressure(n));
        let (fv, wv) = self.velocity.split_at_mut(nf);
        let (fp, wp) = self.pressure.split_at_mut(nf);
        let (fnd, wnd) = self.number_density.split_at_mut(nf);
        let model = &self.model;
        extrapolate(
            WallState {
                pressure: wp,
                number_density: wnd,
                velocity: wv,
            },
            |f| model.mass(f),
            &self.positions,
            nf,
            fv,
            fp,
            fnd,
            &self.wall_neighbors,
            &self.kernel,
            &self.domain,
            &eos,
            &self.params.body_acceleration,
        );
        clock.lap(&mut self.timings.walls);
        let (p_n2, inv_n) = &mut self.pair_factors;
        pair_factors(&self.pressure, &self.number_density, p_n2, inv_n);
        let transport = self.params.transport_velocity();
        if transport {
            // rho (v~ - v) of the fluid; the walls' entries stay zero.
            let model = &self.model;
            let n = &self.number_density;
            let stress = self.stress[..nf].par_iter_mut().enumerate();
            stress
                .zip(&self.shift_velocity)
                .for_each(|((i, s), dv)| *s = (model.mass(i) * n[i]) * dv);
        }
        let fields = Fields {
            positions: &self.positions,
            velocity: &self.velocity,
            pressure_over_n2: p_n2,
            inverse_number_density: inv_n,
        };
        let sweep = MomentumSweep {
            neighbors: &self.pairs,
            kernels: &self.pair_kernels,
            domain: &self.domain,
            far_sums: &[],
            laplacian_factor: self.laplacian_factor,
            body_acceleration: &self.params.body_acceleration,
        };
        let one_sweep = self.params.one_sweep();
        let transport_fields = TransportFields {
            background_pressure: self.params.transport_pressure,
            stress: &self.stress,
        };
        let (rates, scratch) = (&mut self.transport_rates, &mut self.transport_scratch);
        let out = match (transport, one_sweep) {
            (false, true) => SweepOut::WithContinuity(&mut self.rates, &mut self.rate_scratch),
            (false, false) => SweepOut::Accelerations(&mut self.accel, &mut self.vector_scratch),
            (true, true) => SweepOut::TransportWithContinuity(rates, scratch, transport_fields),
            (true, false) => SweepOut::Transport(rates, scratch, transport_fields),
        };
        self.model.sweep(sweep, &fields, out);
        if transport {
            let out = self.accel.par_iter_mut().zip(&mut self.transport_accel);
            out.zip(&self.transport_rates)
                .for_each(|((a, b), ((_, ra), rb))| (*a, *b) = (*ra, *rb));
            if one_sweep {
                let r = self.density_rate.par_iter_mut().zip(&self.transport_rates);
                r.for_each(|(r, ((rr, _), _))| *r = *rr);
            }
        } else if one_sweep {
            let out = self.accel.par_iter_mut().zip(&mut self.density_rate);
            out.zip(&self.rates).for_each(|((a, r), ra)| (*r, *a) = *ra);
        }
        self.model
            .add_field_forces(&mut self.accel, &self.positions[..nf], &self.domain);
        clock.lap(&mut self.timings.forces);
    }

    /// Largest fluid speed (m/s).
    pub fn max_speed(&self) -> Real {
        self.velocity[..self.n_fluid]
            .iter()
            .map(|v| v.norm_squared())
            .fold(0.0, Real::max)
            .sqrt()
    }

    /// Stable time step: acoustic CFL, viscous and body-force limits (Morris et al.), and
    /// with an interface the capillary-wave limit, each for the most restrictive phase.
    pub fn stable_dt(&self) -> Real {
        let h = self.kernel.h;
        let (nu, c, rho_min) = self.model.limiting_phase(
            self.params.kinematic_viscosity(),
            self.eos.sound_speed,
            self.params.density,
        );
        let g = self.params.body_acceleration.norm();
        // The viscous limit uses the effective (lattice-corrected) viscosity.
        let nu_eff = nu / self.laplacian_factor;
        let mut dt = (0.25 * h / (c + self.max_speed())).min(0.125 * h * h / nu_eff);
        if g > 0.0 {
            dt = dt.min(0.25 * (h / g).sqrt());
        }
        if let Some(capillary) = self.model.capillary_dt(h, rho_min) {
            dt = dt.min(capillary);
        }
        dt
    }

    /// Mass of fluid particle `i` (kg).
    #[inline]
    pub fn mass_of(&self, i: usize) -> Real {
        self.model.mass(i)
    }

    /// Advance one step of length `dt`.
    pub fn step(&mut self, dt: Real) -> Result<(), Instability> {
        let mut clock = Lap(Instant::now());
        let nf = self.n_fluid;
        let half = 0.5 * dt;
        let domain = self.domain;
        let one_sweep = self.params.one_sweep();
        let kicked = self.velocity[..nf]
            .par_iter_mut()
            .zip(&mut self.positions[..nf])
            .zip(&self.accel)
            .zip(&self.built_at);
        let mut moved2 = if self.params.transport_velocity() {
            // Drift with the transport velocity `v~ = v + dt/2 a_b`.
            let shift = self
                .shift_velocity
                .par_iter_mut()
                .zip(&self.transport_accel);
            kicked
                .zip(shift)
                .map(|((((v, x), a), x0), (dv, ab))| {
                    *v += half * a;
                    *dv = half * ab;
                    *x = domain.wrap(*x + dt * (*v + *dv));
                    domain.min_image(*x - x0).norm_squared()
                })
                .reduce(|| 0.0, Real::max)
        } else {
            kicked
                .map(|(((v, x), a), x0)| {
                    *v += half * a;
                    *x = domain.wrap(*x + dt * *v);
                    domain.min_image(*x - x0).norm_squared()
                })
                .reduce(|| 0.0, Real::max)
        };
        if one_sweep {
            // The lagged half kick of the density, with the last sweep's rate.
            let n = self.number_density[..nf].par_iter_mut();
            n.zip(&self.density_rate).for_each(|(n, r)| *n += half * r);
        }
        clock.lap(&mut self.timings.integration);
        if self.params.shifting > 0.0 {
            let max_step = 0.01 * self.kernel.h;
            shifting(
                &mut self.shift,
                &mut self.vector_scratch,
                &self.positions,
                &self.pairs,
                &self.kernel,
                &self.domain,
                self.spacing.powi(D as i32),
                self.params.shifting,
                max_step,
            );
            moved2 = 0.0;
            let shifted = self.positions[..nf].iter_mut().zip(&self.shift);
            for ((x, s), x0) in shifted.zip(&self.built_at) {
                *x = self.domain.wrap(*x + s);
                moved2 = moved2.max(self.domain.min_image(*x - x0).norm_squared());
            }
        }
        clock.lap(&mut self.timings.density);
        // A pair beyond `support + skin` at the build comes within the support only once
        // some particle has moved half the skin.
        if 4.0 * moved2 > self.params.skin * self.params.skin {
            self.rebuild_neighbors()?;
        }
        clock.lap(&mut self.timings.neighbors);
        match self.params.density_method {
            DensityMethod::Summation => self.sum_number_density(),
            DensityMethod::Continuity if one_sweep => {}
            DensityMethod::Continuity => self.integrate_number_density(dt),
        }
        if self.params.holds_mean_density() {
            self.hold_mean_density();
        }
        clock.lap(&mut self.timings.density);
        self.compute_accelerations();
        clock = Lap(Instant::now());
        let v = self.velocity[..nf].par_iter_mut();
        if one_sweep {
            // `accel` and `density_rate` hold the sweep's rates (and the wall field) by now.
            let n = self.number_density[..nf].par_iter_mut();
            let rates = self.accel.par_iter().zip(&self.density_rate);
            v.zip(n).zip(rates).for_each(|((v, n), (a, r))| {
                *v += half * a;
                *n += half * r;
            });
        } else {
            v.zip(&self.accel).for_each(|(v, a)| *v += half * a);
        }
        clock.lap(&mut self.timings.integration);
        self.time += dt;
        self.steps += 1;
        Ok(())
    }

    /// Advance to time `t_end`, clipping the last step to land on it.
    pub fn advance_to(&mut self, t_end: Real) -> Result<(), Instability> {
        self.advance_capped(t_end, usize::MAX, |_| {})
    }

    /// Advance to `t_end` or until `max_steps` steps in all, calling `after_step` after each
    /// step (e.g. to apply a boundary condition on the phases).
    pub fn advance_capped(
        &mut self,
        t_end: Real,
        max_steps: usize,
        mut after_step: impl FnMut(&mut Self),
    ) -> Result<(), Instability> {
        while self.time < t_end * (1.0 - 1e-12) && self.steps < max_steps && !self.cancelled() {
            let dt = self.stable_dt().min(t_end - self.time);
            self.step(dt)?;
            after_step(self);
        }
        Ok(())
    }

    /// Let `flag` end [`FlowSolver::advance_capped`] early: once it is set, no further step
    /// is taken (the run's sampler then takes its sample and sees the stop).
    pub fn cancel_on(&mut self, flag: Arc<AtomicBool>) {
        self.cancel = Some(flag);
    }

    fn cancelled(&self) -> bool {
        self.cancel
            .as_ref()
            .is_some_and(|f| f.load(Ordering::Relaxed))
    }

    /// Superficial (Darcy) velocity: `sum_fluid V_i v_i` over the domain volume (m/s), with
    /// the particle volume `V_i = spacing^D` (so the fluid volume matches the porosity; `1/n_i`
    /// would undercount it by the kernel's lattice-sum excess, 1 % for Wendland C2).
    pub fn darcy_velocity(&self) -> Vector<D> {
        let sum: Vector<D> = self.velocity[..self.n_fluid].iter().sum();
        sum * self.spacing.powi(D as i32) / self.domain.volume()
    }

    /// Kinetic energy of the fluid (J; J/m in 2D).
    pub fn kinetic_energy(&self) -> Real {
        0.5 * self.velocity[..self.n_fluid]
            .iter()
            .enumerate()
            .map(|(i, v)| self.model.mass(i) * v.norm_squared())
            .sum::<Real>()
    }

    /// Max relative number-density error |n/n0 - 1| over the fluid.
    pub fn max_density_error(&self) -> (usize, Real) {
        let n0 = self.eos.rest_number_density;
        self.number_density[..self.n_fluid]
            .iter()
            .enumerate()
            .map(|(i, n)| (i, (n / n0 - 1.0).abs()))
            .fold((0, 0.0), |a, b| if b.1 > a.1 { b } else { a })
    }

    /// Check for non-finite values, density blow-up and wall penetration (particles named by
    /// their scene index).
    pub fn check(&self) -> Result<(), Instability> {
        if let Some(i) = self.velocity[..self.n_fluid]
            .iter()
            .position(|v| !v.iter().all(|c| c.is_finite()))
        {
            let particle = self.fluid_id[i] as usize;
            return Err(Instability::NonFinite { particle });
        }
        let (i, e) = self.max_density_error();
        if e.is_nan() || e > self.params.density_error_limit {
            return Err(Instability::Density {
                particle: self.fluid_id[i] as usize,
                error: e,
                limit: self.params.density_error_limit,
            });
        }
        let min_gap = 0.25 * self.spacing;
        for w in 0..self.positions.len() - self.n_fluid {
            let xw = self.positions[self.n_fluid + w];
            for &f in self.wall_neighbors.of(w) {
                let r = self
                    .domain
                    .min_image(xw - self.positions[f as usize])
                    .norm();
                if r < min_gap {
                    return Err(Instability::Penetration {
                        particle: self.fluid_id[f as usize] as usize,
                        wall: w,
                        distance: r / self.spacing,
                    });
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::neighbors::naive_neighbors;
    use crate::seeding::SlitScene;
    use crate::solvers::plan::{plan_run, RunSpec};

    /// The lists are rebuilt once some particle has moved half the skin from its place at the
    /// build: between rebuilds every pair within the kernel support is listed, also while
    /// neighbours rush at each other.
    #[test]
    fn lists_hold_every_pair_within_the_support_between_rebuilds() {
        let scene = SlitScene::new(8.0, 16.0, 1.0).build::<2>().unwrap();
        let spec = RunSpec {
            density: 1.0,
            viscosity: 0.02,
            acceleration: Some(0.01),
            ..RunSpec::default()
        };
        let (params, _) = plan_run(&scene, &spec, 0);
        let mut s = FlowSolver::new(&scene, params).unwrap();
        let nf = s.n_fluid;
        let support = s.kernel.support;
        // Random velocities of a tenth of the sound speed, so neighbours approach each other.
        let mut rng = crate::random::Rng::new(99);
        let c = s.eos.sound_speed;
        for v in &mut s.velocity[..nf] {
            for a in 0..2 {
                v[a] = 0.2 * c * (rng.uniform() - 0.5);
            }
        }
        for _ in 0..600 {
            let dt = s.stable_dt();
            s.step(dt).unwrap();
            for i in 0..nf {
                for j in naive_neighbors(&s.positions, i, &s.domain, support) {
                    let j = j as usize;
                    // Fluid pairs are listed under the lower index, walls under the fluid.
                    let (a, b) = if j < nf { (i.min(j), i.max(j)) } else { (i, j) };
                    let listed = s.pairs.list.of(a).contains(&(b as u32));
                    assert!(listed, "pair {a}-{b} missing");
                }
            }
        }
        assert!(
            s.neighbor_builds > 2,
            "{} builds: the test saw no rebuild",
            s.neighbor_builds
        );
    }
}
