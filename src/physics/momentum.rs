//! Pressure gradient, Morris viscous term and pair forces in the number-density form (N2, N5,
//! T2):
//!
//! `m_i dv_i/dt = -sum_j (p_i/n_i^2 + p_j/n_j^2) grad_i W_ij
//!                + sum_j 2 mu_ij (x_ij . grad_i W_ij) / (n_i n_j (r_ij^2 + eta^2)) v_ij
//!                + sum_j F_ij + m_i g`,
//! `eta^2 = 0.01 h^2`, the viscous term divided by the operator's lattice consistency factor
//! (`physics::lattice_laplacian_factor`) so it is exact on the lattice. Wall neighbours carry
//! their extrapolated pressure, number density and velocity. The factor 2 mu is pinned by the
//! slit test; between phases `mu_ij` is the harmonic mean, which keeps the shear stress
//! continuous across a flat interface. `F_ij` is the pairwise force
//! (`physics::pairforce`), present only in two-phase runs: [`Materials::PAIR_FORCES`] is a
//! constant, so single-phase runs ([`OneFluid`]) compile to a loop without it, and
//! [`TwoFluids`] takes each pair's strength from a table by material, with no test on it.
//!
//! With the transport-velocity formulation (Adami, Hu & Adams 2013; [`TransportFields`]) the
//! sweep also gives each fluid particle its background-pressure acceleration
//! `a_b,i = -(p_b / m_i) sum_j (V_i^2 + V_j^2) grad_i W_ij`, `V = 1/n`, which moves the
//! particles (`solvers::integrator`) but not the momentum, and adds to the momentum the
//! divergence of the extra stress `A = rho v (v~ - v)`,
//! `(1/m_i) sum_j (V_i^2 + V_j^2) (A_i + A_j)/2 . grad_i W_ij`. It is a separate sweep
//! ([`SweepOut::Transport`]), chosen once per sweep, so the plain sweeps compile without it.

use crate::math::{Domain, Real, Vector};
use crate::neighbors::{HalfList, PairSum, Summand};
use crate::physics::density::continuity_term;
use crate::physics::pairforce::{FactorTable, Strengths};
use crate::physics::PairKernels;
use rayon::prelude::*;

/// Per-particle fields the momentum equation reads, over all particles (fluid then wall).
pub struct Fields<'a, const D: usize> {
    pub positions: &'a [Vector<D>],
    /// Velocity of fluid particles, then the wall velocities.
    pub velocity: &'a [Vector<D>],
    /// `p / n^2` (Pa m^(2D)).
    pub pressure_over_n2: &'a [Real],
    /// `1 / n` (m^D).
    pub inverse_number_density: &'a [Real],
}

/// The transport-velocity formulation's per-particle fields (Adami, Hu & Adams 2013).
#[derive(Clone, Copy)]
pub struct TransportFields<'a, const D: usize> {
    /// Background pressure `p_b` of the transport velocity (Pa).
    pub background_pressure: Real,
    /// `rho (v~ - v)` of each particle, fluid then wall (zero: walls do not move), so that
    /// `A_i . g = v_i (stress_i . g)`.
    pub stress: &'a [Vector<D>],
}

/// `p / n^2` and `1 / n` of each particle, the per-particle factors of the pair terms
/// (computed once per particle, so the pair loop does one division, not three).
pub fn pair_factors(
    pressure: &[Real],
    number_density: &[Real],
    pressure_over_n2: &mut Vec<Real>,
    inverse_number_density: &mut Vec<Real>,
) {
    pressure_over_n2.resize(pressure.len(), 0.0);
    inverse_number_density.resize(pressure.len(), 0.0);
    let out = pressure_over_n2.par_iter_mut().zip(inverse_number_density);
    out.zip(pressure.par_iter().zip(number_density))
        .for_each(|((pn2, inv), (p, n))| {
            *inv = 1.0 / n;
            *pn2 = p * *inv * *inv;
        });
}

/// What the particles are made of: mass and viscosity of each fluid particle and, in
/// two-phase runs, the pair forces between materials.
pub trait Materials: Sync {
    /// Whether the pair-force term exists.
    const PAIR_FORCES: bool;
    /// Mass of fluid particle `i` (kg; kg/m in 2D).
    fn mass(&self, i: usize) -> Real;
    /// Dynamic viscosity between fluid particle `i` and particle `j` (fluid or wall; a wall
    /// takes `i`'s) (Pa s).
    fn pair_viscosity(&self, i: usize, j: usize) -> Real;
    /// Pair force on fluid particle `i` from particle `j` (fluid or wall) divided by
    /// `x_i - x_j`, for `r2 = |x_i - x_j|^2`: 0 beyond the cutoff and between materials
    /// that do not attract.
    fn pair_factor(&self, i: usize, j: usize, r2: Real) -> Real;
    /// Reach of the pair force (0 without one).
    fn pair_cutoff(&self) -> Real;
}

/// One fluid: no pair forces.
#[derive(Clone, Copy, Debug)]
pub struct OneFluid {
    /// Mass of a fluid particle (kg).
    pub mass: Real,
    /// Dynamic viscosity (Pa s).
    pub viscosity: Real,
}

impl Materials for OneFluid {
    const PAIR_FORCES: bool = false;
    #[inline(always)]
    fn mass(&self, _: usize) -> Real {
        self.mass
    }
    #[inline(always)]
    fn pair_viscosity(&self, _: usize, _: usize) -> Real {
        self.viscosity
    }
    #[inline(always)]
    fn pair_factor(&self, _: usize, _: usize, _: Real) -> Real {
        0.0
    }
    #[inline(always)]
    fn pair_cutoff(&self) -> Real {
        0.0
    }
}

/// Two immiscible fluids (phase 0 and 1 per fluid particle) and a solid (material 2). The
/// pair force acts between fluid particles of the same phase only: unlike fluids do not
/// attract (`Strengths::new`), and the walls act through `physics::adhesion`.
pub struct TwoFluids<'a> {
    /// Phase of each fluid particle.
    phase: &'a [u8],
    mass: [Real; 2],
    /// Viscosity between materials `a` and `b` (the harmonic mean across phases; a wall takes
    /// the fluid's), tabulated so the pair loop does no division for it.
    viscosity: [[Real; 3]; 2],
    /// Pair strength between a fluid particle of phase `a` and a particle of material `b`:
    /// 0 for unlike phases and for walls.
    strength: [[Real; 3]; 2],
    table: &'a FactorTable,
    cutoff: Real,
}

impl<'a> TwoFluids<'a> {
    /// `strengths` between the materials; their wall rows are left out.
    pub fn new(
        phase: &'a [u8],
        mass: [Real; 2],
        viscosity: [Real; 2],
        strengths: &Strengths,
        table: &'a FactorTable,
        cutoff: Real,
    ) -> Self {
        let [a, b] = viscosity;
        let cross = 2.0 * a * b / (a + b);
        let s = strengths.without_walls().s;
        Self {
            phase,
            mass,
            viscosity: [[a, cross, a], [cross, b, b]],
            strength: [s[0], s[1]],
            table,
            cutoff,
        }
    }

    #[inline(always)]
    fn material(&self, j: usize) -> usize {
        self.phase.get(j).map_or(2, |&p| p as usize)
    }

    /// Pair force on fluid particle `i` from fluid particle `j` (a far pair, beyond the kernel
    /// support) times `weight`; `None` for unlike phases, which do not attract, before the
    /// distance is computed.
    #[inline(always)]
    fn far_force<const D: usize>(
        &self,
        i: usize,
        j: usize,
        weight: Real,
        positions: &[Vector<D>],
        domain: &Domain<D>,
    ) -> Option<Vector<D>> {
        let (a, b) = (self.phase[i] as usize, self.phase[j] as usize);
        if a != b {
            return None;
        }
        let s = weight * self.strength[a][b];
        let d = domain.min_image(positions[i] - positions[j]);
        Some(s * self.table.factor(d.norm_squared()) * d)
    }
}

impl Materials for TwoFluids<'_> {
    const PAIR_FORCES: bool = true;
    #[inline(always)]
    fn mass(&self, i: usize) -> Real {
        self.mass[self.phase[i] as usize]
    }
    #[inline(always)]
    fn pair_viscosity(&self, i: usize, j: usize) -> Real {
        self.viscosity[self.phase[i] as usize][self.material(j)]
    }
    #[inline(always)]
    fn pair_factor(&self, i: usize, j: usize, r2: Real) -> Real {
        self.strength[self.phase[i] as usize][self.material(j)] * self.table.factor(r2)
    }
    #[inline(always)]
    fn pair_cutoff(&self) -> Real {
        self.cutoff
    }
}

/// The momentum equation's pair term, shared by the sweeps below.
struct PairTerm<'a, 'f, const D: usize, M> {
    f: &'a Fields<'f, D>,
    materials: &'a M,
    kernels: &'a PairKernels,
    /// Squared reach of any term: the kernel support or, beyond it, the pair force's cutoff
    /// (set by how finely the particles sample its repulsive core, not by the kernel).
    reach2: Real,
    visc_scale: Real,
}

impl<'a, 'f, const D: usize, M: Materials> PairTerm<'a, 'f, D, M> {
    fn new(
        f: &'a Fields<'f, D>,
        materials: &'a M,
        kernels: &'a PairKernels,
        laplacian_factor: Real,
    ) -> Self {
        Self {
            f,
            materials,
            kernels,
            reach2: kernels.support2.max(materials.pair_cutoff().powi(2)),
            visc_scale: 2.0 / laplacian_factor,
        }
    }

    /// Force on `i` from `j` at separation `d` (`r2 = |d|^2`), with the pair kernels at
    /// `r2` (zero beyond the support).
    #[inline(always)]
    fn force(&self, i: usize, j: usize, d: Vector<D>, r2: Real, k: [Real; 2]) -> Vector<D> {
        let f = self.f;
        let [dw_r, visc_w] = k;
        let mut radial = 0.0;
        if M::PAIR_FORCES && r2 < self.reach2 {
            radial += self.materials.pair_factor(i, j, r2);
            if r2 >= self.kernels.support2 {
                return radial * d;
            }
        }
        radial -= (f.pressure_over_n2[i] + f.pressure_over_n2[j]) * dw_r;
        let inv_nn = f.inverse_number_density[i] * f.inverse_number_density[j];
        let visc = self.visc_scale * self.materials.pair_viscosity(i, j) * visc_w * inv_nn;
        radial * d + visc * (f.velocity[i] - f.velocity[j])
    }

    /// The transport-velocity terms of the pair at separation `d`, kernel gradient factor
    /// `dw_r`: the extra stress's force on `i` and the background-pressure force on `i`.
    #[inline(always)]
    fn transport(
        &self,
        t: &TransportFields<'_, D>,
        i: usize,
        j: usize,
        d: Vector<D>,
        dw_r: Real,
    ) -> (Vector<D>, Vector<D>) {
        let f = self.f;
        let (vi, vj) = (f.inverse_number_density[i], f.inverse_number_density[j]);
        let s = (vi * vi + vj * vj) * dw_r;
        let stress =
            (0.5 * s) * (f.velocity[i] * t.stress[i].dot(&d) + f.velocity[j] * t.stress[j].dot(&d));
        (stress, (-t.background_pressure * s) * d)
    }

    /// Force sum on `i` (with its far part) to acceleration.
    #[inline(always)]
    fn acceleration(
        &self,
        i: usize,
        force: Vector<D>,
        far: &[Vector<D>],
        g: &Vector<D>,
    ) -> Vector<D> {
        let force = far.get(i).map_or(force, |far| force + far);
        force / self.materials.mass(i) + g
    }
}

/// Two-phase runs: the pairs beyond the kernel support within the pair-force cutoff, which
/// feel only the pair force, and the force sums over them.
///
/// These are most of a two-phase step's pairs, and their forces, smooth on the scale of the
/// profile's width, vary slowly; so they take a multiple time step (the impulse form of
/// r-RESPA, Tuckerman, Berne & Martyna 1992): summed at every [`FarPairs::EVERY`]-th force
/// evaluation with weight `EVERY`, left out at the others. The scheme stays time-reversible
/// and symplectic for the conservative part (a held force would lag and pump oscillations),
/// and each impulse is pairwise antisymmetric, so momentum is conserved.
pub struct FarPairs<const D: usize> {
    pub list: HalfList,
    sums: Vec<Vector<D>>,
    scratch: Vec<Vector<D>>,
    /// Force evaluations so far (one per step and one at the start).
    evaluations: usize,
}

impl<const D: usize> FarPairs<D> {
    /// Force evaluations per far-pair sum. Two keeps the Young–Laplace cases (2D and 3D)
    /// and the density-ratio-1000 drop of docs/validation.md within their noise; at three the
    /// outer step (3 dt) nears half the period of the fastest acoustic mode (about 6 dt at the
    /// acoustic limit), where impulse schemes resonate, and the 3D Young–Laplace drop moves
    /// (docs/two-phase.md).
    pub const EVERY: usize = 2;

    pub fn new(list: HalfList) -> Self {
        Self {
            list,
            sums: Vec::new(),
            scratch: Vec::new(),
            evaluations: 0,
        }
    }

    /// Force evaluations counted so far: which of the next ones sum the far pairs.
    pub fn evaluations(&self) -> usize {
        self.evaluations
    }

    /// Take up the count of a run saved with [`FarPairs::evaluations`].
    pub fn set_evaluations(&mut self, evaluations: usize) {
        self.evaluations = evaluations;
    }

    /// Count a force evaluation: whether the far pairs are summed at it.
    fn due(&mut self) -> bool {
        let k = self.evaluations;
        self.evaluations += 1;
        k.is_multiple_of(Self::EVERY)
    }

    /// Count a force evaluation and, when the far pairs are due at it, their pair forces per
    /// fluid particle with weight `EVERY`; empty at the others. The sweep adds them
    /// ([`MomentumSweep::far_sums`]).
    pub fn sums(
        &mut self,
        positions: &[Vector<D>],
        materials: &TwoFluids<'_>,
        domain: &Domain<D>,
    ) -> &[Vector<D>] {
        if !self.due() {
            return &[];
        }
        let weight = Self::EVERY as Real;
        self.sums.resize(self.list.n_fluid(), Vector::<D>::zeros());
        // No branch on the cutoff (the shape is 0 beyond it): a fifth of the listed pairs lie
        // beyond it, in no predictable order.
        let far_term = |i: usize, j: usize| materials.far_force(i, j, weight, positions, domain);
        self.list.sum(&mut self.scratch, &mut self.sums, far_term);
        &self.sums
    }
}

/// `((dn/dt, a), a_b)` of a fluid particle: continuity rate, acceleration and
/// background-pressure acceleration (transport-velocity sweeps).
pub type TransportRates<const D: usize> = ((Real, Vector<D>), Vector<D>);

/// What a momentum sweep fills, with its scratch buffer.
pub enum SweepOut<'a, const D: usize> {
    /// Accelerations.
    Accelerations(&'a mut Vec<Vector<D>>, &'a mut Vec<Vector<D>>),
    /// `(dn/dt, a)` per fluid particle (the one-sweep step).
    WithContinuity(
        &'a mut Vec<(Real, Vector<D>)>,
        &'a mut Vec<(Real, Vector<D>)>,
    ),
    /// `((0, a), a_b)` per fluid particle with the transport-velocity terms.
    Transport(
        &'a mut Vec<TransportRates<D>>,
        &'a mut Vec<TransportRates<D>>,
        TransportFields<'a, D>,
    ),
    /// `((dn/dt, a), a_b)` per fluid particle with the transport-velocity terms (the
    /// one-sweep step).
    TransportWithContinuity(
        &'a mut Vec<TransportRates<D>>,
        &'a mut Vec<TransportRates<D>>,
        TransportFields<'a, D>,
    ),
}

/// The lists and constants of a momentum sweep over the pairs.
pub struct MomentumSweep<'a, const D: usize> {
    pub neighbors: &'a HalfList,
    pub kernels: &'a PairKernels,
    pub domain: &'a Domain<D>,
    /// Pair forces on each fluid particle from the pairs beyond the kernel support
    /// ([`FarPairs::sums`]); empty when there are none.
    pub far_sums: &'a [Vector<D>],
    pub laplacian_factor: Real,
    pub body_acceleration: &'a Vector<D>,
}

impl<const D: usize> MomentumSweep<'_, D> {
    /// Fill `out` with the accelerations (and, for the one-sweep step, the continuity rates).
    pub fn fill<M: Materials>(self, out: SweepOut<'_, D>, f: &Fields<'_, D>, materials: &M) {
        match out {
            SweepOut::Accelerations(accel, scratch) => self.sweep(accel, scratch, f, materials),
            SweepOut::WithContinuity(rates, scratch) => {
                rates.resize(self.neighbors.n_fluid(), (0.0, Vector::<D>::zeros()));
                self.sweep(rates, scratch, f, materials)
            }
            SweepOut::Transport(rates, scratch, t) => {
                rates.resize(self.neighbors.n_fluid(), Summand::zero());
                self.with_transport::<false, M>(rates, scratch, f, &t, materials)
            }
            SweepOut::TransportWithContinuity(rates, scratch, t) => {
                rates.resize(self.neighbors.n_fluid(), Summand::zero());
                self.with_transport::<true, M>(rates, scratch, f, &t, materials)
            }
        }
    }

    /// What every sweep's pair term starts from: the separation `x_i - x_j`, its square, the
    /// kernel factors and, with `continuity`, the continuity-rate term (else 0).
    #[inline(always)]
    fn pair(
        &self,
        f: &Fields<'_, D>,
        i: usize,
        j: usize,
        continuity: bool,
    ) -> (Vector<D>, Real, [Real; 2], Real) {
        let d = self.domain.min_image(f.positions[i] - f.positions[j]);
        let r2 = d.norm_squared();
        let k = self.kernels.at(r2);
        let rate = if continuity {
            let fluid_velocity = &f.velocity[..self.neighbors.n_fluid()];
            continuity_term(i, j, fluid_velocity, d, k[0])
        } else {
            0.0
        };
        (d, r2, k, rate)
    }

    /// [`MomentumSweep::sweep`] with the transport-velocity terms: `out[i] =
    /// ((dn_i/dt, a_i), a_b,i)`, the continuity rate only with `CONTINUITY`, else 0.
    pub fn with_transport<const CONTINUITY: bool, M: Materials>(
        self,
        out: &mut [TransportRates<D>],
        scratch: &mut Vec<TransportRates<D>>,
        f: &Fields<'_, D>,
        t: &TransportFields<'_, D>,
        materials: &M,
    ) {
        let pt = PairTerm::new(f, materials, self.kernels, self.laplacian_factor);
        let term = |i: usize, j: usize| {
            let (d, r2, k, rate) = self.pair(f, i, j, CONTINUITY);
            let (stress, background) = pt.transport(t, i, j, d, k[0]);
            Some(((rate, pt.force(i, j, d, r2, k) + stress), background))
        };
        let (far, g) = (self.far_sums, self.body_acceleration);
        let finish = |i: usize, ((_, a), b): &mut TransportRates<D>| {
            *a = pt.acceleration(i, *a, far, g);
            *b /= materials.mass(i);
        };
        self.neighbors.sum_then(scratch, out, term, finish);
    }

    /// Acceleration of each fluid particle `0..out.len()` (m/s^2); with `R = (Real,
    /// Vector<D>)` also the continuity rate `dn_i/dt` (`physics::density::continuity_rate`)
    /// in the same sweep over the pairs, both from the same fields: `out[i] = (dn_i/dt, a_i)`.
    /// The one-sweep step uses that (`solvers::integrator`).
    fn sweep<R: SweepRates<D>, M: Materials>(
        self,
        out: &mut [R],
        scratch: &mut Vec<R>,
        f: &Fields<'_, D>,
        materials: &M,
    ) {
        let pt = PairTerm::new(f, materials, self.kernels, self.laplacian_factor);
        let term = |i: usize, j: usize| {
            let (d, r2, k, rate) = self.pair(f, i, j, R::CONTINUITY);
            Some(R::of(rate, pt.force(i, j, d, r2, k)))
        };
        let (far, g) = (self.far_sums, self.body_acceleration);
        let finish = |i: usize, r: &mut R| {
            let a = r.acceleration();
            *a = pt.acceleration(i, *a, far, g);
        };
        self.neighbors.sum_then(scratch, out, term, finish);
    }
}

/// What [`MomentumSweep::sweep`] sums for each fluid particle: its acceleration alone
/// (`Vector<D>`), or the continuity rate and the acceleration (`(Real, Vector<D>)`). The
/// choice is a type, so each compiled sweep does only its own work.
trait SweepRates<const D: usize>: PairSum {
    /// Whether the sum holds the continuity rate.
    const CONTINUITY: bool;
    /// A pair's term from its continuity rate (0 without [`SweepRates::CONTINUITY`]) and
    /// its force.
    fn of(rate: Real, force: Vector<D>) -> Self;
    /// The acceleration part of a sum.
    fn acceleration(&mut self) -> &mut Vector<D>;
}

impl<const D: usize> SweepRates<D> for Vector<D> {
    const CONTINUITY: bool = false;
    #[inline(always)]
    fn of(_: Real, force: Vector<D>) -> Self {
        force
    }
    #[inline(always)]
    fn acceleration(&mut self) -> &mut Vector<D> {
        self
    }
}

impl<const D: usize> SweepRates<D> for (Real, Vector<D>) {
    const CONTINUITY: bool = true;
    #[inline(always)]
    fn of(rate: Real, force: Vector<D>) -> Self {
        (rate, force)
    }
    #[inline(always)]
    fn acceleration(&mut self) -> &mut Vector<D> {
        &mut self.1
    }
}
