//! Single-phase, body-force-driven weakly compressible SPH to steady state.
//!
//! One step (kick-drift-kick, one force evaluation): `v += dt/2 a`, `x += dt v`, then
//! number density, EOS pressure, wall extrapolation and accelerations at the new positions,
//! `v += dt/2 a`. With the continuity equation the density comes from a sweep over the pairs
//! before the momentum sweep, or, where the cell Reynolds number allows, from the same sweep
//! with the density lagged half a step ([`Sweeps`]). Wall particles are frozen; the only work
//! on them is the extrapolation. Neighbour lists (radius = support + skin, the skin sized for
//! the expected Mach number) are rebuilt only after the fastest particle could have moved half
//! the skin. Each fluid pair is listed once (`neighbors::HalfList`);
//! at each rebuild the fluid particles are renumbered in cell order, so neighbours sit close
//! in memory. [`FlowSolver::fluid_id`] maps the current numbering to the scene's.
//!
//! Two-phase runs (`FlowParams::interface`) use the same step with a phase per fluid particle,
//! per-phase mass and viscosity and the pairwise force (`physics::pairforce`); single-phase
//! runs compile to a momentum loop without any of it.

use crate::kernel::Kernel;
use crate::math::{Domain, Real, Vector};
use crate::neighbors::{CellList, HalfList, NeighborError, NeighborList};
use crate::physics::adhesion::Adhesion;
use crate::physics::density::{continuity_rate, number_density, shifting};
use crate::physics::eos::LinearEos;
use crate::physics::momentum::{
    pair_factors, FarPairs, Fields, Materials, MomentumSweep, SinglePhase, TwoPhase,
};
use crate::physics::pairforce::Calibration;
use crate::physics::wall::{extrapolate, WallState};
use crate::physics::{lattice_laplacian_factor, lattice_number_density, PairKernels};
use crate::scene::Scene;
use rayon::prelude::*;
use std::time::Instant;

/// Physical and numerical parameters of a flow run (SI).
#[derive(Clone, Debug)]
pub struct FlowParams<const D: usize> {
    /// Rest density rho0 (kg/m^3; kg/m^2 in 2D).
    pub density: Real,
    /// Dynamic viscosity mu (Pa s).
    pub viscosity: Real,
    /// Body acceleration g driving the flow (m/s^2).
    pub body_acceleration: Vector<D>,
    /// Sound speed (m/s).
    pub sound_speed: Real,
    /// Background pressure (Pa).
    pub background_pressure: Real,
    /// Neighbour-list skin (m).
    pub skin: Real,
    /// Largest tolerated relative number-density error before the run is declared unstable.
    pub density_error_limit: Real,
    /// How the fluid number density is obtained.
    pub density_method: DensityMethod,
    /// Sweeps over the pairs per step (continuity runs).
    pub sweeps: Sweeps,
    /// Particle-shifting coefficient beta (0 disables shifting).
    pub shifting: Real,
    /// The second fluid and the interface (two-phase runs); `density` and `viscosity` above
    /// are then phase 0's.
    pub interface: Option<Interface>,
}

/// The second fluid (phase 1) and the interface between the two.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Interface {
    /// Density of phase 1 (kg/m^3).
    pub density: Real,
    /// Dynamic viscosity of phase 1 (Pa s).
    pub viscosity: Real,
    /// Interfacial tension (N/m).
    pub sigma: Real,
    /// Static contact angle on the solid, measured through phase 0 (deg).
    pub contact_angle_deg: Real,
    /// Reach of the pair force in particle spacings ([`DEFAULT_PAIR_CUTOFF`]).
    pub pair_cutoff: Real,
}

/// Default pair-force cutoff in spacings. The force's repulsive core has width
/// `e0 = r_c / 7`; sampled by a lattice of spacing `dx` it varies along a sliding row by about
/// `8 exp(-2 pi^2 (e0/dx)^2)` of its strength, which pins rows to each other (a yield stress)
/// when `e0` is much below `dx`. At `r_c = 5 dx` that ripple is 4e-4 (at the kernel support,
/// 2.6 dx, it is 0.5: films did not flow at all).
pub const DEFAULT_PAIR_CUTOFF: Real = 5.0;

impl Interface {
    /// Pair-force profile, strengths and bulk virial on a lattice of spacing `dx`.
    pub fn calibration(&self, dx: Real, dim: usize) -> Calibration {
        Calibration::new(
            self.sigma,
            self.contact_angle_deg,
            self.pair_cutoff * dx,
            dx,
            dim,
        )
    }
}

/// Mass of fluid particle `i`: by its phase, or phase 0's when there are no phases.
#[inline(always)]
fn mass_by_phase(phase: &[u8], phase_mass: [Real; 2], i: usize) -> Real {
    phase
        .get(i)
        .map_or(phase_mass[0], |&p| phase_mass[p as usize])
}

/// Number density by kernel summation (the seeds' form) or by the continuity equation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DensityMethod {
    Summation,
    Continuity,
}

/// Sweeps over the pairs per step with the continuity equation.
///
/// `Two`: the density is advanced with the half-kicked velocities (continuity sweep) before
/// the pressure they imply drives the momentum sweep; stable at every cell Reynolds number
/// `Re_h = c h / nu` under the time-step rule. `One`: one sweep gives both rates from the
/// same state, and the density is half-kicked with the last sweep's rate before it (as
/// LAMMPS' `fix sph`); 1.4x faster per step, but with the pressure lagging the density the
/// acoustic modes grow unless viscosity damps them. On the grain-pack slit it held for 20 000
/// steps up to `Re_h = 6` and failed after 5 319 steps at 10 (`tests/flow_stability.rs`;
/// `pipelines/peers/lag_stability.py` gives about 4 for one linear mode), so it is chosen
/// up to [`ONE_SWEEP_MAX_RE_H`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Sweeps {
    One,
    Two,
}

/// Largest cell Reynolds number `c h / nu` at which the one-sweep step is chosen.
pub const ONE_SWEEP_MAX_RE_H: Real = 2.5;

impl Sweeps {
    /// The cheaper scheme that is stable at cell Reynolds number `re_h`.
    pub fn for_cell_reynolds(re_h: Real) -> Self {
        if re_h <= ONE_SWEEP_MAX_RE_H {
            Sweeps::One
        } else {
            Sweeps::Two
        }
    }
}

impl<const D: usize> FlowParams<D> {
    pub fn kinematic_viscosity(&self) -> Real {
        self.viscosity / self.density
    }

    /// Whether each step makes one sweep over the pairs ([`Sweeps`]; summation always
    /// makes two, the density sum and the momentum).
    pub fn one_sweep(&self) -> bool {
        self.density_method == DensityMethod::Continuity && self.sweeps == Sweeps::One
    }
}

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

/// What a momentum sweep fills, with its scratch buffer.
enum SweepOut<'a, const D: usize> {
    /// Accelerations.
    Accelerations(&'a mut Vec<Vector<D>>, &'a mut Vec<Vector<D>>),
    /// `(dn/dt, a)` per fluid particle (the one-sweep step).
    WithContinuity(
        &'a mut Vec<(Real, Vector<D>)>,
        &'a mut Vec<(Real, Vector<D>)>,
    ),
}

impl<const D: usize> SweepOut<'_, D> {
    fn fill<M: Materials>(self, sweep: MomentumSweep<'_, D>, f: &Fields<'_, D>, materials: &M) {
        match self {
            SweepOut::Accelerations(accel, scratch) => {
                sweep.accelerations(accel, scratch, f, materials)
            }
            SweepOut::WithContinuity(rates, scratch) => {
                rates.resize(sweep.neighbors.n_fluid(), (0.0, Vector::<D>::zeros()));
                sweep.continuity_and_accelerations(rates, scratch, f, materials)
            }
        }
    }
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

/// The state of a flow run and the work arrays of its steps.
pub struct FlowSolver<const D: usize> {
    pub params: FlowParams<D>,
    pub kernel: Kernel,
    pub domain: Domain<D>,
    pub spacing: Real,
    pub eos: LinearEos,
    laplacian_factor: Real,
    /// Phase (0 or 1) of each fluid particle; empty in single-phase runs.
    pub phase: Vec<u8>,
    /// Mass of a phase-0 and a phase-1 particle (kg).
    pub phase_mass: [Real; 2],
    /// Pair-force calibration (two-phase runs).
    pair: Option<Calibration>,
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
    /// One-sweep runs: each fluid particle's `(dn/dt, a)` from the last sweep.
    rates: Vec<(Real, Vector<D>)>,
    shift: Vec<Vector<D>>,
    /// Scene index of each fluid particle (they are renumbered in cell order at rebuilds).
    fluid_id: Vec<u32>,
    /// Fluid pairs once each, with the wall neighbours of each fluid particle, within the
    /// kernel support (+ skin).
    pairs: HalfList,
    /// Two-phase runs: the fluid pairs beyond `pairs` and within the pair-force cutoff
    /// (+ skin).
    far_pairs: Option<FarPairs<D>>,
    /// Two-phase runs: the walls' pair force on the fluid as a linearised static field, so
    /// no pair list holds a wall for it.
    adhesion: Option<Adhesion<D>>,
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
    pub time: Real,
    pub steps: usize,
    pub neighbor_builds: usize,
    pub timings: StepTimings,
}

impl<const D: usize> FlowSolver<D> {
    /// A single-phase run (`params.interface` must be `None`).
    pub fn new(scene: &Scene<D>, params: FlowParams<D>) -> Result<Self, Instability> {
        assert!(params.interface.is_none(), "two-phase runs need phases");
        Self::with_phases(scene, params, Vec::new())
    }

    /// A run with `phase[i]` (0 or 1) for each fluid particle; two-phase when
    /// `params.interface` is set. Both phases share one bulk modulus `rho_0 c_0^2`, so one
    /// equation of state `p(n)` holds for both and the lighter phase has the faster sound.
    pub fn with_phases(
        scene: &Scene<D>,
        params: FlowParams<D>,
        phase: Vec<u8>,
    ) -> Result<Self, Instability> {
        let kernel = Kernel::new(scene.kernel, scene.smoothing_length, D);
        let n0 = lattice_number_density(scene.kernel, scene.smoothing_length, scene.spacing, D);
        let mass0 = params.density / n0;
        // In two-phase runs the EOS background also carries the cohesive pair virial of the
        // bulk, so `background_pressure` stays the total pressure of fluid at rest and the EOS
        // pressure never goes negative (tensile instability).
        let mut background = params.background_pressure;
        let (phase_mass, pair) = match &params.interface {
            None => ([mass0; 2], None),
            Some(ifc) => {
                assert_eq!(
                    phase.len(),
                    scene.particles.n_fluid,
                    "one phase per fluid particle"
                );
                let cal = ifc.calibration(scene.spacing, D);
                background -= cal.bulk_virial;
                ([mass0, ifc.density / n0], Some(cal))
            }
        };
        let eos = LinearEos {
            sound_speed: params.sound_speed,
            mass: mass0,
            rest_number_density: n0,
            background,
        };
        let p = &scene.particles;
        let n = p.len();
        let mut solver = Self {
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
            phase,
            phase_mass,
            pair,
            positions: p.positions.iter().map(|x| scene.domain.wrap(*x)).collect(),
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
            rates: Vec::new(),
            fluid_id: (0..p.n_fluid as u32).collect(),
            pairs: HalfList::default(),
            far_pairs: None,
            adhesion: None,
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
        if let Some(cal) = &solver.pair {
            let walls = &solver.positions[p.n_fluid..];
            let fluid = &solver.positions[..solver.n_fluid];
            let adhesion = Adhesion::new(walls, fluid, &solver.domain, &cal.table, cal.profile.e0)?;
            solver.adhesion = Some(adhesion);
        }
        solver.rebuild_neighbors()?;
        if solver.params.density_method == DensityMethod::Summation {
            solver.sum_number_density();
        }
        solver.compute_accelerations();
        Ok(solver)
    }

    fn rebuild_neighbors(&mut self) -> Result<(), NeighborError> {
        // Both lists hold every pair that may come within their range before the next
        // rebuild; a pair farther apart than `radius` at the build stays beyond the support.
        let radius = self.kernel.support + self.params.skin;
        let nf = self.n_fluid;
        let fluid_cells = CellList::new(&self.positions[..nf], &self.domain, radius)?;
        self.renumber_fluid(fluid_cells.cell_order());
        let fluid_cells = fluid_cells.into_cell_numbering();
        let all = CellList::new(&self.positions, &self.domain, radius)?;
        self.pairs = HalfList::from_cells(&all, &self.positions, nf);
        if let Some(cal) = &self.pair {
            // Fluid pairs only: the walls act through `adhesion`.
            let reach = cal.profile.cutoff + self.params.skin;
            let far = CellList::new(&self.positions[..nf], &self.domain, reach)?;
            let list = HalfList::shell(&far, &self.positions, nf, radius);
            match &mut self.far_pairs {
                Some(far) => far.list = list,
                None => self.far_pairs = Some(FarPairs::new(list)),
            }
        }
        self.wall_neighbors = NeighborList::cross(&fluid_cells, &self.positions[nf..], None);
        self.built_at.clear();
        self.built_at.extend_from_slice(&self.positions[..nf]);
        self.neighbor_builds += 1;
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
        permute(&mut self.shift, order);
        permute(&mut self.phase, order);
        permute(&mut self.fluid_id, order);
        if let Some(adhesion) = &mut self.adhesion {
            adhesion.renumber(order);
        }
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
        let (phase, phase_mass) = (&self.phase, self.phase_mass);
        let fluid_mass = |f: usize| mass_by_phase(phase, phase_mass, f);
        extrapolate(
            WallState {
                pressure: wp,
                number_density: wnd,
                velocity: wv,
            },
            fluid_mass,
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
            far: self.far_pairs.as_mut(),
            laplacian_factor: self.laplacian_factor,
            body_acceleration: &self.params.body_acceleration,
        };
        let out = if self.params.one_sweep() {
            SweepOut::WithContinuity(&mut self.rates, &mut self.rate_scratch)
        } else {
            SweepOut::Accelerations(&mut self.accel, &mut self.vector_scratch)
        };
        match (&self.pair, &self.params.interface) {
            (Some(cal), Some(ifc)) => {
                let materials = TwoPhase::new(
                    &self.phase,
                    self.phase_mass,
                    [self.params.viscosity, ifc.viscosity],
                    cal.strengths.without_walls(),
                    &cal.table,
                    cal.profile.cutoff,
                );
                out.fill(sweep, &fields, &materials);
            }
            _ => {
                let materials = SinglePhase {
                    mass: eos.mass,
                    viscosity: self.params.viscosity,
                };
                out.fill(sweep, &fields, &materials);
            }
        }
        if self.params.one_sweep() {
            let out = self.accel.par_iter_mut().zip(&mut self.density_rate);
            out.zip(&self.rates).for_each(|((a, r), ra)| (*r, *a) = *ra);
        }
        if let (Some(adhesion), Some(cal)) = (&mut self.adhesion, &self.pair) {
            let (phase, phase_mass) = (&self.phase, self.phase_mass);
            let wall_strength = cal.strengths.s.map(|row| row[2]);
            let per_mass =
                |i: usize| wall_strength[phase[i] as usize] / phase_mass[phase[i] as usize];
            adhesion.add_to(
                &mut self.accel,
                &self.positions[..nf],
                per_mass,
                &self.domain,
            );
        }
        clock.lap(&mut self.timings.forces);
    }

    /// Fits of the wall field so far, in fits of every fluid particle (two-phase runs,
    /// `physics::adhesion`).
    pub fn wall_field_fits(&self) -> Real {
        self.adhesion.as_ref().map_or(0.0, |a| {
            a.particle_fits as Real / self.n_fluid.max(1) as Real
        })
    }

    /// Largest fluid speed (m/s).
    pub fn max_speed(&self) -> Real {
        self.velocity[..self.n_fluid]
            .iter()
            .map(|v| v.norm_squared())
            .fold(0.0, Real::max)
            .sqrt()
    }

    /// Stable time step: acoustic CFL, viscous and body-force limits (N2), and in two-phase
    /// runs the capillary-wave limit `0.25 sqrt(rho h^3 / (2 pi sigma))` (Brackbill et al.),
    /// each for the most restrictive phase.
    pub fn stable_dt(&self) -> Real {
        let h = self.kernel.h;
        let (mut nu, mut c, mut rho_min) = (
            self.params.kinematic_viscosity(),
            self.eos.sound_speed,
            self.params.density,
        );
        if let Some(ifc) = &self.params.interface {
            nu = nu.max(ifc.viscosity / ifc.density);
            c = c.max(self.sound_speed_of(ifc.density));
            rho_min = rho_min.min(ifc.density);
        }
        let g = self.params.body_acceleration.norm();
        // The viscous limit uses the effective (lattice-corrected) viscosity.
        let nu_eff = nu / self.laplacian_factor;
        let mut dt = (0.25 * h / (c + self.max_speed())).min(0.125 * h * h / nu_eff);
        if g > 0.0 {
            dt = dt.min(0.25 * (h / g).sqrt());
        }
        if let Some(ifc) = &self.params.interface {
            if ifc.sigma > 0.0 {
                let tau = rho_min * h * h * h / (2.0 * std::f64::consts::PI * ifc.sigma);
                dt = dt.min(0.25 * tau.sqrt());
            }
        }
        dt
    }

    /// Sound speed of a phase of density `rho` under the shared bulk modulus (m/s).
    pub fn sound_speed_of(&self, rho: Real) -> Real {
        self.eos.sound_speed * (self.params.density / rho).sqrt()
    }

    /// Mass of fluid particle `i` (kg).
    #[inline]
    pub fn mass_of(&self, i: usize) -> Real {
        mass_by_phase(&self.phase, self.phase_mass, i)
    }

    /// Advance one step of length `dt`.
    pub fn step(&mut self, dt: Real) -> Result<(), Instability> {
        let mut clock = Lap(Instant::now());
        let nf = self.n_fluid;
        let half = 0.5 * dt;
        let domain = self.domain;
        let one_sweep = self.params.one_sweep();
        let mut moved2 = self.velocity[..nf]
            .par_iter_mut()
            .zip(&mut self.positions[..nf])
            .zip(&self.accel)
            .zip(&self.built_at)
            .map(|(((v, x), a), x0)| {
                *v += half * a;
                *x = domain.wrap(*x + dt * *v);
                domain.min_image(*x - x0).norm_squared()
            })
            .reduce(|| 0.0, Real::max);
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
        while self.time < t_end * (1.0 - 1e-12) && self.steps < max_steps {
            let dt = self.stable_dt().min(t_end - self.time);
            self.step(dt)?;
            after_step(self);
        }
        Ok(())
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
            .map(|(i, v)| self.mass_of(i) * v.norm_squared())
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

/// When to stop a run.
#[derive(Clone, Debug)]
pub struct SteadyControl {
    /// Relative change of the flow rate over one window below which the flow is steady.
    pub tolerance: Real,
    /// Window length (s): a fraction of the viscous pore time.
    pub window: Real,
    /// Step cap.
    pub max_steps: usize,
    /// Flow axis.
    pub axis: usize,
    /// Samples per window.
    pub samples_per_window: usize,
}

/// One row of the run history.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Sample {
    pub step: usize,
    pub time: Real,
    /// Darcy velocity along the flow axis (m/s).
    pub darcy_velocity: Real,
    pub kinetic_energy: Real,
    pub max_density_error: Real,
}

pub struct SteadyOutcome {
    pub converged: bool,
    pub samples: Vec<Sample>,
}

impl<const D: usize> FlowSolver<D> {
    fn sample(&self, axis: usize) -> Sample {
        Sample {
            step: self.steps,
            time: self.time,
            darcy_velocity: self.darcy_velocity()[axis],
            kinetic_energy: self.kinetic_energy(),
            max_density_error: self.max_density_error().1,
        }
    }

    /// Run until the Darcy velocity changes less than `tolerance` (relative) over a window,
    /// or `max_steps`. `on_sample` sees each checked sample (for progress and snapshots of
    /// the last good state). Stops at steady state: no steps after it.
    pub fn run_to_steady(
        &mut self,
        ctl: &SteadyControl,
        mut on_sample: impl FnMut(&Self, &Sample),
    ) -> Result<SteadyOutcome, Instability> {
        let interval = ctl.window / ctl.samples_per_window as Real;
        let mut samples = vec![self.sample(ctl.axis)];
        on_sample(self, &samples[0]);
        loop {
            self.advance_capped(self.time + interval, ctl.max_steps, |_| {})?;
            self.check()?;
            let s = self.sample(ctl.axis);
            on_sample(self, &s);
            samples.push(s);
            // Steady when the mean flow rate of the last window differs from that of the window
            // before by less than the tolerance: averaging ignores sample noise, and comparing
            // whole windows does not stop at a turning point the way an end-to-end difference
            // of two samples can.
            let (n, w) = (samples.len(), ctl.samples_per_window);
            if n > 2 * w {
                let mean = |s: &[Sample]| {
                    s.iter().map(|x| x.darcy_velocity).sum::<Real>() / s.len() as Real
                };
                let now = mean(&samples[n - w..]);
                let before = mean(&samples[n - 2 * w..n - w]);
                if now != 0.0 && ((now - before) / now).abs() < ctl.tolerance {
                    return Ok(SteadyOutcome {
                        converged: true,
                        samples,
                    });
                }
            }
            if self.steps >= ctl.max_steps {
                return Ok(SteadyOutcome {
                    converged: false,
                    samples,
                });
            }
        }
    }
}

/// What the user fixes about a run; everything else follows from the scene.
#[derive(Clone, Debug)]
pub struct RunSpec {
    /// Rest density (kg/m^3); water by default.
    pub density: Real,
    /// Dynamic viscosity (Pa s); water by default.
    pub viscosity: Real,
    /// Body acceleration along the flow axis (m/s^2); `None` picks one for `target_reynolds`.
    pub acceleration: Option<Real>,
    /// Pore Reynolds number aimed at when the drive is chosen automatically.
    pub target_reynolds: Real,
    /// Sound speed (m/s); `None` applies the rules of Morris et al. (N2).
    pub sound_speed: Option<Real>,
    /// Sweeps per step; by default the cheapest stable at the run's cell Reynolds number.
    pub sweeps: Option<Sweeps>,
    /// Background pressure as a fraction of rho c^2; `None`: 0.05 when the expected pore
    /// Reynolds number exceeds 1 (it keeps a sheared lattice from going unstable there), else
    /// 0 (in Stokes flow it only drives a slow drift of the near-wall layers).
    pub background_pressure_ratio: Option<Real>,
    /// Steady-state tolerance on the relative change of the flow rate over one window.
    pub tolerance: Real,
    pub max_steps: usize,
    pub density_method: DensityMethod,
    /// Particle-shifting coefficient (0 disables).
    pub shifting: Real,
}

impl Default for RunSpec {
    fn default() -> Self {
        Self {
            density: 1000.0,
            viscosity: 1.0e-3,
            acceleration: None,
            target_reynolds: 0.01,
            sound_speed: None,
            sweeps: None,
            background_pressure_ratio: None,
            tolerance: 1e-4,
            max_steps: 2_000_000,
            density_method: DensityMethod::Continuity,
            shifting: 0.0,
        }
    }
}

/// Pore Reynolds number expected for a drive `g` in pores of size `l`: mean Poiseuille
/// velocity `g l^2 / (12 nu)` times `l / nu`.
pub fn expected_reynolds(g: Real, l: Real, nu: Real) -> Real {
    g * l * l * l / (12.0 * nu * nu)
}

/// Characteristic pore length (m): twice the largest distance of a fluid particle from the
/// grain surface (the diameter of the largest inscribed sphere; the aperture of a slit).
pub fn pore_length<const D: usize>(scene: &Scene<D>) -> Real {
    let p = &scene.particles;
    let max = p
        .fluid()
        .map(|i| p.surface_distance[i])
        .fold(0.0, Real::max);
    (2.0 * max).max(2.0 * scene.spacing)
}

/// Neighbour-list skin for flow at Mach number `mach` with smoothing length `h` (m): wide
/// enough that the lists last about 50 steps (at `dt = 0.25 h / c` the fastest particle
/// needs `2 skin / (h mach)` steps to cross half of it), within `[0.1 h, 0.3 h]`. A thinner
/// skin lists fewer pairs beyond the support: at `0.1 h` the 2D lists hold 17 % (3D 24 %)
/// fewer pairs than at `0.3 h`, and Stokes flow, barely moving, rarely rebuilds.
pub fn neighbor_skin(h: Real, mach: Real) -> Real {
    h * (25.0 * mach).clamp(0.1, 0.3)
}

/// Parameters and stopping rule for a run along `axis`.
///
/// The drive, when not given, follows from `Re = U L / nu` with the estimate
/// `k ~ phi L^2 / 32`, i.e. `g = 32 Re nu^2 / L^3` (Stokes flow is linear, so the estimate only
/// sets the scale). The sound speed is the largest of Morris et al.'s rules with a tolerated
/// density variation of 1 % and of `2 nu / h`, the speed at which the acoustic time step
/// equals the viscous one (higher costs nothing and lowers compressibility error).
pub fn plan_run<const D: usize>(
    scene: &Scene<D>,
    spec: &RunSpec,
    axis: usize,
) -> (FlowParams<D>, SteadyControl) {
    let nu = spec.viscosity / spec.density;
    let l = pore_length(scene);
    let h = scene.smoothing_length;
    let g = spec
        .acceleration
        .unwrap_or(32.0 * spec.target_reynolds * nu * nu / (l * l * l));
    // Expected peak velocity: Poiseuille-like maximum in the largest pore, g L^2 / (8 nu).
    let u_max = g * l * l / (8.0 * nu);
    let delta = 0.01;
    let c = spec.sound_speed.unwrap_or_else(|| {
        let rules = [
            10.0 * u_max,
            (nu * u_max / (l * delta)).sqrt(),
            (g * l / delta).sqrt(),
            2.0 * nu / h,
        ];
        rules.into_iter().fold(0.0, Real::max)
    });
    let mut acc = Vector::<D>::zeros();
    acc[axis] = g;
    let params = FlowParams {
        density: spec.density,
        viscosity: spec.viscosity,
        body_acceleration: acc,
        sound_speed: c,
        background_pressure: spec.background_pressure_ratio.unwrap_or(
            if expected_reynolds(g, l, nu) > 1.0 {
                0.05
            } else {
                0.0
            },
        ) * spec.density
            * c
            * c,
        skin: neighbor_skin(h, u_max / c),
        density_error_limit: 0.1,
        density_method: spec.density_method,
        sweeps: spec
            .sweeps
            .unwrap_or_else(|| Sweeps::for_cell_reynolds(c * h / nu)),
        shifting: spec.shifting,
        interface: None,
    };
    let ctl = SteadyControl {
        tolerance: spec.tolerance,
        window: 0.1 * l * l / nu,
        max_steps: spec.max_steps,
        axis,
        samples_per_window: 10,
    };
    (params, ctl)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::primitives::Slit;
    use crate::kernel::KernelKind;
    use crate::neighbors::naive_neighbors;
    use crate::seeding::{build_scene, MeshParams, RelaxParams};

    /// The lists are rebuilt once some particle has moved half the skin from its place at the
    /// build: between rebuilds every pair within the kernel support is listed, also while
    /// neighbours rush at each other.
    #[test]
    fn lists_hold_every_pair_within_the_support_between_rebuilds() {
        let domain = Domain::new(
            Vector::<2>::zeros(),
            Vector::<2>::new(16.0, 8.0),
            [true, false],
        );
        let params = MeshParams {
            domain,
            spacing: 1.0,
            kernel: Kernel::new(KernelKind::WendlandC2, 1.3, 2),
            flow_axis: 0,
            relax: RelaxParams::default(),
            solid_reach: 0.0,
        };
        let slit = Slit {
            axis: 1,
            lo: 0.0,
            hi: 8.0,
        };
        let (scene, _) = build_scene(&slit, &params, 1.0, None, 0, String::new()).unwrap();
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
        let mut seed = 99u64;
        let c = s.eos.sound_speed;
        for v in &mut s.velocity[..nf] {
            for a in 0..2 {
                v[a] = 0.2 * c * (crate::math::test_uniform(&mut seed) - 0.5);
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
