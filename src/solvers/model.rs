//! The fluid model of a Lagrangian run, as a type: [`SinglePhase`] holds nothing beyond one
//! fluid's mass and viscosity; [`TwoPhase`] holds the phases, the pair-force calibration, the
//! far pairs and the wall adhesion field. `FlowSolver<D, M>` (`solvers::integrator`) is
//! generic over it, so a single-phase run carries no two-phase state and its momentum sweep
//! compiles without the pair-force term.

use crate::math::{Domain, Real, Vector};
use crate::neighbors::{CellList, HalfList, NeighborError};
use crate::physics::adhesion::Adhesion;
use crate::physics::momentum::{FarPairs, Fields, MomentumSweep, OneFluid, SweepOut, TwoFluids};
use crate::physics::pairforce::Calibration;
use crate::solvers::params::{FlowParams, Interface};

/// What a model is built from: the run's parameters and the particles at the start.
pub struct ModelSetup<'a, const D: usize> {
    pub params: &'a FlowParams<D>,
    /// Fluid then wall positions, wrapped into the domain (m).
    pub positions: &'a [Vector<D>],
    pub n_fluid: usize,
    pub domain: &'a Domain<D>,
    pub spacing: Real,
    /// Number density of the particle lattice at rest (1/m^D).
    pub rest_number_density: Real,
}

impl<const D: usize> ModelSetup<'_, D> {
    /// Mass of a particle of density `rho` (kg).
    fn mass(&self, rho: Real) -> Real {
        rho / self.rest_number_density
    }
}

/// Where the particles are when the integrator has rebuilt its pair lists: what a model
/// rebuilds its own from.
pub struct ListRebuild<'a, const D: usize> {
    /// All particles, the fluid ones `0..n_fluid` first (renumbered).
    pub positions: &'a [Vector<D>],
    pub n_fluid: usize,
    pub domain: &'a Domain<D>,
    /// The integrator's pair radius (m).
    pub radius: Real,
    /// The integrator's list skin (m).
    pub skin: Real,
}

/// The terms and state a fluid model adds to the integrator's step.
pub trait Model<const D: usize>: Send + Sync + Sized {
    /// Mass of fluid particle `i` (kg).
    fn mass(&self, i: usize) -> Real;
    /// Phase (0 or 1) of each fluid particle; empty with one phase.
    fn phases(&self) -> &[u8];
    /// The EOS background pressure (Pa) that gives fluid at rest the total pressure
    /// `background_pressure`.
    fn eos_background(&self, background_pressure: Real) -> Real;
    /// Rebuild the model's own pair lists, after the integrator rebuilt its own and the
    /// fluid particles were renumbered.
    fn rebuild_lists(&mut self, at: &ListRebuild<'_, D>) -> Result<(), NeighborError>;
    /// Renumber the per-fluid-particle state: new particle `k` is old particle `order[k]`.
    fn renumber(&mut self, order: &[u32]);
    /// The momentum sweep with this model's materials.
    fn sweep(&mut self, sweep: MomentumSweep<'_, D>, fields: &Fields<'_, D>, out: SweepOut<'_, D>);
    /// Add the forces that do not come from listed pairs to the fluid accelerations.
    fn add_field_forces(
        &mut self,
        accel: &mut [Vector<D>],
        fluid_positions: &[Vector<D>],
        domain: &Domain<D>,
    );
    /// The largest kinematic viscosity and sound speed and the smallest density over the
    /// phases, given phase 0's.
    fn limiting_phase(&self, nu: Real, c: Real, rho: Real) -> (Real, Real, Real);
    /// The capillary-wave limit of the time step (s) at smoothing length `h` for the lightest
    /// phase's density `rho_min`; none without an interface.
    fn capillary_dt(&self, h: Real, rho_min: Real) -> Option<Real>;
    /// The model's state that the steps to come depend on (for checkpoints).
    fn save(&self) -> ModelState<D>;
    /// Take up a state from [`Model::save`] of the same model on the same particles.
    fn restore(&mut self, state: &ModelState<D>) -> Result<(), String>;
}

/// What a model carries from step to step beyond the integrator's fields, per fluid
/// particle in the solver's current numbering; empty for one phase.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ModelState<const D: usize> {
    /// Phase (0 or 1) of each fluid particle.
    pub phases: Vec<u8>,
    /// Where each fluid particle's wall-field fit was made (`physics::adhesion`); the fit
    /// itself is a function of that position, so it is recomputed, not stored.
    pub fit_origins: Vec<Vector<D>>,
    /// Particle fits so far (diagnostics).
    pub fits: usize,
    /// Force evaluations so far: the far pairs are summed at every second one.
    pub far_evaluations: usize,
}

/// One fluid.
#[derive(Clone, Copy, Debug)]
pub struct SinglePhase {
    fluid: OneFluid,
}

impl SinglePhase {
    pub fn new<const D: usize>(setup: &ModelSetup<'_, D>) -> Self {
        Self {
            fluid: OneFluid {
                mass: setup.mass(setup.params.density),
                viscosity: setup.params.viscosity,
            },
        }
    }
}

impl<const D: usize> Model<D> for SinglePhase {
    #[inline]
    fn mass(&self, _: usize) -> Real {
        self.fluid.mass
    }

    fn phases(&self) -> &[u8] {
        &[]
    }

    fn eos_background(&self, background_pressure: Real) -> Real {
        background_pressure
    }

    fn rebuild_lists(&mut self, _: &ListRebuild<'_, D>) -> Result<(), NeighborError> {
        Ok(())
    }

    fn renumber(&mut self, _: &[u32]) {}

    fn sweep(&mut self, sweep: MomentumSweep<'_, D>, fields: &Fields<'_, D>, out: SweepOut<'_, D>) {
        sweep.fill(out, fields, &self.fluid);
    }

    fn add_field_forces(&mut self, _: &mut [Vector<D>], _: &[Vector<D>], _: &Domain<D>) {}

    fn limiting_phase(&self, nu: Real, c: Real, rho: Real) -> (Real, Real, Real) {
        (nu, c, rho)
    }

    fn capillary_dt(&self, _: Real, _: Real) -> Option<Real> {
        None
    }

    fn save(&self) -> ModelState<D> {
        ModelState::default()
    }

    fn restore(&mut self, state: &ModelState<D>) -> Result<(), String> {
        if state.phases.is_empty() && state.fit_origins.is_empty() {
            Ok(())
        } else {
            Err("a two-phase state cannot be restored into a single-phase run".into())
        }
    }
}

/// Two immiscible fluids with the pairwise force (`physics::pairforce`) for surface tension
/// and wetting. Both phases share one bulk modulus `rho_0 c_0^2`, so one equation of state
/// `p(n)` holds for both and the lighter phase has the faster sound.
pub struct TwoPhase<const D: usize> {
    /// Phase (0 or 1) of each fluid particle.
    pub phases: Vec<u8>,
    /// Phase 1 and the interface.
    pub interface: Interface,
    /// Mass of a phase-0 and a phase-1 particle (kg).
    pub mass: [Real; 2],
    /// Dynamic viscosity of phase 0 and 1 (Pa s).
    viscosity: [Real; 2],
    /// Sound speed of phase 1 under the shared bulk modulus (m/s).
    sound_speed_1: Real,
    /// Pair-force profile, strengths and bulk virial.
    pub calibration: Calibration,
    /// The fluid pairs beyond the kernel support and within the pair-force cutoff (+ skin).
    far_pairs: FarPairs<D>,
    /// The walls' pair force on the fluid as a linearised static field, so no pair list
    /// holds a wall for it.
    adhesion: Adhesion<D>,
}

impl<const D: usize> TwoPhase<D> {
    /// `phases[i]` (0 or 1) for each fluid particle of `setup`.
    pub fn new(
        setup: &ModelSetup<'_, D>,
        interface: Interface,
        phases: Vec<u8>,
    ) -> Result<Self, NeighborError> {
        let params = setup.params;
        let calibration = interface.calibration(setup.spacing, D);
        let nf = setup.n_fluid;
        let adhesion = Adhesion::new(
            &setup.positions[nf..],
            &setup.positions[..nf],
            setup.domain,
            &calibration.table,
            calibration.profile.e0,
        )?;
        Ok(Self {
            phases,
            interface,
            mass: [setup.mass(params.density), setup.mass(interface.density)],
            viscosity: [params.viscosity, interface.viscosity],
            sound_speed_1: params.sound_speed * (params.density / interface.density).sqrt(),
            calibration,
            far_pairs: FarPairs::new(HalfList::default()),
            adhesion,
        })
    }

    /// Fits of the wall field so far (`physics::adhesion`).
    pub fn wall_field_fits(&self) -> usize {
        self.adhesion.particle_fits
    }
}

impl<const D: usize> Model<D> for TwoPhase<D> {
    #[inline]
    fn mass(&self, i: usize) -> Real {
        self.mass[self.phases[i] as usize]
    }

    fn phases(&self) -> &[u8] {
        &self.phases
    }

    /// The EOS background also carries the cohesive pair virial of the bulk, so the total
    /// pressure of fluid at rest stays `background_pressure` and the EOS pressure never goes
    /// negative (tensile instability).
    fn eos_background(&self, background_pressure: Real) -> Real {
        background_pressure - self.calibration.bulk_virial
    }

    fn rebuild_lists(&mut self, at: &ListRebuild<'_, D>) -> Result<(), NeighborError> {
        // Fluid pairs only: the walls act through `adhesion`.
        let reach = self.calibration.profile.cutoff + at.skin;
        let far = CellList::new(&at.positions[..at.n_fluid], at.domain, reach)?;
        self.far_pairs.list = HalfList::shell(&far, at.positions, at.n_fluid, at.radius);
        Ok(())
    }

    fn renumber(&mut self, order: &[u32]) {
        let old = self.phases.clone();
        for (p, &o) in self.phases.iter_mut().zip(order) {
            *p = old[o as usize];
        }
        self.adhesion.renumber(order);
    }

    fn sweep(&mut self, sweep: MomentumSweep<'_, D>, fields: &Fields<'_, D>, out: SweepOut<'_, D>) {
        let cal = &self.calibration;
        let materials = TwoFluids::new(
            &self.phases,
            self.mass,
            self.viscosity,
            &cal.strengths,
            &cal.table,
            cal.profile.cutoff,
        );
        let far_sums = self
            .far_pairs
            .sums(fields.positions, &materials, sweep.domain);
        MomentumSweep { far_sums, ..sweep }.fill(out, fields, &materials);
    }

    fn add_field_forces(
        &mut self,
        accel: &mut [Vector<D>],
        fluid_positions: &[Vector<D>],
        domain: &Domain<D>,
    ) {
        let (phases, mass) = (&self.phases, self.mass);
        let wall_strength = self.calibration.strengths.s.map(|row| row[2]);
        let per_mass = |i: usize| wall_strength[phases[i] as usize] / mass[phases[i] as usize];
        self.adhesion
            .add_to(accel, fluid_positions, per_mass, domain);
    }

    fn limiting_phase(&self, nu: Real, c: Real, rho: Real) -> (Real, Real, Real) {
        let ifc = &self.interface;
        (
            nu.max(ifc.viscosity / ifc.density),
            c.max(self.sound_speed_1),
            rho.min(ifc.density),
        )
    }

    /// `0.25 sqrt(rho h^3 / (2 pi sigma))` (Brackbill et al.).
    fn capillary_dt(&self, h: Real, rho_min: Real) -> Option<Real> {
        let sigma = self.interface.sigma;
        (sigma > 0.0).then(|| {
            let tau = rho_min * h * h * h / (2.0 * std::f64::consts::PI * sigma);
            0.25 * tau.sqrt()
        })
    }

    fn save(&self) -> ModelState<D> {
        ModelState {
            phases: self.phases.clone(),
            fit_origins: self.adhesion.fit_origins(),
            fits: self.adhesion.particle_fits,
            far_evaluations: self.far_pairs.evaluations(),
        }
    }

    fn restore(&mut self, state: &ModelState<D>) -> Result<(), String> {
        let n = self.phases.len();
        if state.phases.len() != n || state.fit_origins.len() != n {
            return Err(format!(
                "{} phases and {} wall-field fits for {n} fluid particles",
                state.phases.len(),
                state.fit_origins.len()
            ));
        }
        if let Some(p) = state.phases.iter().find(|&&p| p > 1) {
            return Err(format!("phase {p} (fluid phases are 0 and 1)"));
        }
        self.phases.clone_from(&state.phases);
        self.adhesion.refit_at(&state.fit_origins);
        self.adhesion.particle_fits = state.fits;
        self.far_pairs.set_evaluations(state.far_evaluations);
        Ok(())
    }
}
