//! Steady Stokes flow of the SPH discretisation with the particles frozen.
//!
//! At creeping flow a permeability needs the steady velocity field, not the particles'
//! motion: advecting them costs work and lets the near-wall arrangement degrade. Here the
//! particles stay at the scene's positions and the steady state of the Lagrangian scheme's
//! equations is solved directly, as a linear system in the fluid velocities `v` and pressures
//! `p` (`physics::momentum` without inertia, and the continuity equation `dn_i/dt = 0`):
//!
//! `0 = (1/m) [-sum_j (p_j - p_i)/n0^2 grad_i W_ij + (2/L) sum_j mu F_ij/n0^2 (v_i - v_j)] + g`
//! `0 = G^T v`, the transpose of that pressure gradient `G`
//!
//! with `F_ij` the Morris viscous factor, `L` its lattice consistency factor, and the walls'
//! velocity and pressure extrapolated from the fluid as in `physics::wall` (the body force's
//! hydrostatic wall pressure is a source). Number densities take the rest value `n0`: the
//! incompressible limit of the weakly compressible scheme, whose steady densities differ from
//! `n0` by the tolerated 1 %.
//!
//! Away from walls on a lattice (`sum_j grad_i W_ij = 0`) both rows are those of the
//! Lagrangian scheme. Elsewhere they are chosen so the system is compatible. The
//! difference-form gradient exerts no force for a constant pressure, including the
//! extrapolated wall pressure. Its transpose gives a fluid pair the mass flux
//! `(v_i + v_j) . grad_i W_ij`, antisymmetric in the pair. A wall pair gives the fluid
//! particle `v_i . grad_i W_iw`, and the fluid the wall's pressure comes from gives it back in
//! the proportions of the extrapolation. So the continuity rows sum to zero: no mass is
//! created or lost, whatever the arrangement, and the constant pressure is an exact null mode
//! on both sides. The pressure stabilisation takes the same form (a diffusive pair flux, the
//! wall's share handed back). A Lagrange multiplier `lambda` on the continuity rows, with the
//! constraint `sum_i p_i / sqrt(S_i) = 0`, fixes the pressure level; `lambda` vanishes at the
//! solution, and the solver reports its share of the continuity rows. The system is
//! scaled symmetrically by the inverse square roots of the viscous diagonal and of a diagonal
//! estimate `S` of the pressure Schur complement, then solved by a Krylov method
//! (`solvers::krylov`) over the half pair list, with each pair's kernel gradient and viscous
//! factor computed once and stored. The Krylov method is right-preconditioned by the
//! Darcy-scale pressure correction of `solvers::coarse`, which keeps its iterations from
//! growing with the domain: it solves `A M^-1 u = b` and the unknowns are `M^-1 u`.

use crate::kernel::Kernel;
use crate::math::{Domain, Real, Vector};
use crate::neighbors::{CellList, HalfList, NeighborError, NeighborList, Summand};
use crate::physics::{lattice_laplacian_factor, lattice_number_density, PairKernels};
use crate::scene::Scene;
use crate::solvers::coarse::{darcy_gain, CoarseInput, CoarsePressure};
use crate::solvers::krylov::{
    self, Direction, LinearOperator, Method, Outcome, RestartPoint, Stop,
};
use rayon::prelude::*;
use std::ops::ControlFlow;

/// The fluid's properties and the drive.
#[derive(Clone, Copy, Debug)]
pub struct StokesParams<const D: usize> {
    /// Density (kg/m^3; kg/m^2 in 2D).
    pub density: Real,
    /// Dynamic viscosity (Pa s).
    pub viscosity: Real,
    /// Body acceleration (m/s^2).
    pub body_acceleration: Vector<D>,
}

/// The steady Stokes system of a scene: pair lists, wall weights and scaling, computed once
/// and reused for every drive (the tensor's axes share them).
pub struct StokesSystem<const D: usize> {
    n_fluid: usize,
    domain: Domain<D>,
    spacing: Real,
    /// Scene index of each fluid particle.
    fluid_id: Vec<u32>,
    pairs: HalfList,
    /// Per pair slot of `pairs`: `c_p grad_i W_ij` and `c_v F_ij` (Morris factor), computed
    /// once (the particles do not move) so an application reads them instead of the kernel.
    pair_geometry: Vec<PairGeometry<D>>,
    /// Fluid neighbours of each wall particle and their normalised kernel weights
    /// `W_wf / sum_f W_wf` (the wall extrapolation).
    wall_neighbors: NeighborList,
    wall_weights: Vec<Real>,
    /// `sum_f a_wf (x_w - x_f)` per wall: times `rho g` it is the hydrostatic wall pressure.
    wall_lever: Vec<Vector<D>>,
    /// Per entry of `wall_neighbors`: the geometry of the same fluid–wall pair, copied from
    /// `pair_geometry` so that the walls' sweep reads it in order.
    wall_geometry: Vec<PairGeometry<D>>,
    /// The transpose of `wall_neighbors`: per fluid particle, the walls that extrapolate from
    /// it, and its weight `a_wf` in each (copied in this order, which the continuity rows
    /// read).
    fluid_walls: NeighborList,
    fluid_wall_weights: Vec<Real>,
    /// Scratch: per wall, the sum of its pairs' continuity terms (mass flux and pressure
    /// stabilisation), handed back to the fluid it extrapolates from.
    wall_flux: Vec<Real>,
    density: Real,
    /// Rest number density (1/m^D).
    rest_number_density: Real,
    /// Pressure coefficient `c_p = 1/(m n0^2)`.
    pressure_coefficient: Real,
    /// Pressure stabilisation `c_p tau (2/L)` with `tau = alpha dx^2 / mu`, over `c_v`.
    stabilisation_ratio: Real,
    /// Symmetric scaling of each fluid particle's velocity and pressure unknowns.
    velocity_scale: Vec<Real>,
    pressure_scale: Vec<Real>,
    /// Scratch: velocity and pressure of the fluid then the walls (extrapolated), the pair
    /// sums.
    fields: Vec<(Vector<D>, Real)>,
    sums: Vec<Rows<D>>,
    scratch: Vec<Rows<D>>,
    /// Body acceleration applied by [`StokesSystem::residual`] when it includes the source.
    body_acceleration: Vector<D>,
    /// Darcy-scale pressure preconditioner (`solvers::coarse`); the Krylov method solves for
    /// `u` with the unknowns `y = M^-1 u`.
    coarse: Option<CoarsePressure>,
    /// Scratch: `M^-1 u`.
    preconditioned: Vec<Real>,
}

/// A steady solution.
pub struct StokesSolution<const D: usize> {
    /// Fluid velocity (m/s) and pressure (Pa), in the scene's order.
    pub velocity: Vec<Vector<D>>,
    pub pressure: Vec<Real>,
    /// Wall velocity and pressure as extrapolated (m/s, Pa), in the scene's order.
    pub wall_velocity: Vec<Vector<D>>,
    pub wall_pressure: Vec<Real>,
    /// Superficial (Darcy) velocity (m/s).
    pub darcy_velocity: Vector<D>,
    pub outcome: Outcome,
    /// Largest share of `lambda` in a continuity row, relative to the flow's continuity scale
    /// `n0 max|v| / spacing` (0 when the pressure mode is exactly null).
    pub gauge_share: Real,
}

/// One line of the solve's history.
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct Progress {
    pub iteration: usize,
    pub residual: Real,
    /// Darcy velocity along the drive at this iterate (m/s), where the method forms one.
    pub darcy_velocity: Option<Real>,
}

impl<const D: usize> StokesSystem<D> {
    /// Pair lists, wall weights and scaling for `scene`'s particles as they stand.
    /// `coarse_block`: edge of the coarse pressure correction's aggregates in lattice
    /// spacings (0: none).
    pub fn new(
        scene: &Scene<D>,
        density: Real,
        viscosity: Real,
        stabilisation: Real,
        coarse_block: usize,
    ) -> Result<Self, NeighborError> {
        let kernel = Kernel::new(scene.kernel, scene.smoothing_length, D);
        let domain = scene.domain;
        let p = &scene.particles;
        let nf = p.n_fluid;
        // Fluid (in cell order) then wall positions (m).
        let mut positions: Vec<Vector<D>> = p.positions.iter().map(|x| domain.wrap(*x)).collect();
        let radius = kernel.support;
        // Fluid in cell order, so a pair's partners sit close in memory.
        let fluid_cells = CellList::new(&positions[..nf], &domain, radius)?;
        let order = fluid_cells.cell_order().to_vec();
        let fluid_cells = fluid_cells.into_cell_numbering();
        let old = positions[..nf].to_vec();
        for (x, &o) in positions.iter_mut().zip(&order) {
            *x = old[o as usize];
        }
        let all = CellList::new(&positions, &domain, radius)?;
        let mut pairs = HalfList::from_cells(&all, &positions, nf);
        pairs.sort_rows();
        let n0 = lattice_number_density(scene.kernel, scene.smoothing_length, scene.spacing, D);
        let mass = density / n0;
        let laplacian =
            lattice_laplacian_factor(scene.kernel, scene.smoothing_length, scene.spacing, D);
        let pressure_coefficient = 1.0 / (mass * n0 * n0);
        let viscous_coefficient = 2.0 * viscosity / (laplacian * mass * n0 * n0);
        let kernels = PairKernels::new(&kernel);
        let coefficients = [pressure_coefficient, viscous_coefficient];
        let pair_geometry = pair_geometry(&pairs, &positions, &domain, &kernels, coefficients);
        let wall_neighbors = NeighborList::cross(&fluid_cells, &positions[nf..], None);
        let mut wall_weights = vec![0.0; wall_neighbors.indices.len()];
        let mut wall_lever = vec![Vector::<D>::zeros(); p.n_solid()];
        // Normalised weights and lever per wall.
        let offsets = &wall_neighbors.offsets;
        let mut chunks: Vec<&mut [Real]> = Vec::with_capacity(p.n_solid());
        let mut rest = wall_weights.as_mut_slice();
        for w in 0..p.n_solid() {
            let (head, tail) = rest.split_at_mut(offsets[w + 1] - offsets[w]);
            chunks.push(head);
            rest = tail;
        }
        chunks
            .into_par_iter()
            .zip(wall_lever.par_iter_mut())
            .enumerate()
            .for_each(|(w, (weights, lever))| {
                let xw = positions[nf + w];
                let mut sum = 0.0;
                for (a, &f) in weights.iter_mut().zip(wall_neighbors.of(w)) {
                    let r = domain.min_image(xw - positions[f as usize]).norm();
                    *a = if r < radius { kernel.w(r) } else { 0.0 };
                    sum += *a;
                }
                let mut l = Vector::<D>::zeros();
                for (a, &f) in weights.iter_mut().zip(wall_neighbors.of(w)) {
                    *a = if sum > 0.0 { *a / sum } else { 0.0 };
                    l += *a * domain.min_image(xw - positions[f as usize]);
                }
                *lever = l;
            });
        let wall_geometry = wall_slots(&pairs, &wall_neighbors, nf)
            .into_iter()
            .map(|k| pair_geometry[k])
            .collect();
        let (fluid_walls, entries) = wall_neighbors.transpose(nf);
        let fluid_wall_weights = entries.iter().map(|&e| wall_weights[e]).collect();
        let mut system = Self {
            n_fluid: nf,
            domain,
            spacing: scene.spacing,
            fluid_id: order,
            pairs,
            pair_geometry,
            wall_neighbors,
            wall_weights,
            wall_lever,
            wall_geometry,
            fluid_walls,
            fluid_wall_weights,
            wall_flux: vec![0.0; p.n_solid()],
            density,
            rest_number_density: n0,
            pressure_coefficient,
            // `c_p tau (2/L)` over `c_v = c_p 2 mu / L`, with `tau = alpha dx^2 / mu`.
            stabilisation_ratio: stabilisation * scene.spacing * scene.spacing
                / (viscosity * viscosity),
            velocity_scale: Vec::new(),
            pressure_scale: Vec::new(),
            fields: vec![(Vector::<D>::zeros(), 0.0); nf + p.n_solid()],
            sums: vec![Rows::zero(); nf],
            scratch: Vec::new(),
            body_acceleration: Vector::<D>::zeros(),
            coarse: None,
            preconditioned: Vec::new(),
        };
        system.set_scaling();
        if coarse_block > 0 {
            system.coarse = system.coarse_pressure(&positions, viscosity, coarse_block);
        }
        Ok(system)
    }

    /// The Darcy-scale pressure correction on aggregates of `block` spacings, with `k` from
    /// the Kozeny estimate over the fluid particles next to a wall (`None` without walls).
    fn coarse_pressure(
        &self,
        positions: &[Vector<D>],
        viscosity: Real,
        block: usize,
    ) -> Option<CoarsePressure> {
        let nf = self.n_fluid;
        // Fluid particles within 1.5 spacings of a wall: the first layer, one per wall area
        // `spacing^(D-1)`.
        let mut next_to_wall = vec![false; nf];
        let near = 1.5 * self.spacing;
        for w in 0..self.wall_neighbors.len() {
            let xw = positions[nf + w];
            for &f in self.wall_neighbors.of(w) {
                let f = f as usize;
                if self.domain.min_image(xw - positions[f]).norm() < near {
                    next_to_wall[f] = true;
                }
            }
        }
        let n_wall_layer = next_to_wall.iter().filter(|&&b| b).count();
        let porosity = nf as Real * self.spacing.powi(D as i32) / self.domain.volume();
        let gain = darcy_gain(nf, n_wall_layer, porosity, viscosity, self.spacing)?;
        let list = &self.pairs.list;
        let geometry = &self.pair_geometry;
        let input = CoarseInput {
            positions: &positions[..nf],
            domain: &self.domain,
            spacing: self.spacing,
            block,
            weight: self.pressure_scale.iter().map(|s| 1.0 / s).collect(),
            gain,
        };
        CoarsePressure::new(input, |i| {
            let offset = list.offsets[i];
            list.of(i)
                .iter()
                .enumerate()
                .take_while(move |(_, &j)| (j as usize) < nf)
                .map(move |(s, &j)| (j as usize, geometry[offset + s].viscous.abs() as Real))
        })
    }

    /// Number of coarse aggregates of the pressure correction (0: none).
    pub fn coarse_aggregates(&self) -> usize {
        self.coarse.as_ref().map_or(0, CoarsePressure::len)
    }

    /// `y = M^-1 u`: the coarse correction on the pressures, the rest unchanged.
    fn precondition(&self, u: &[Real], y: &mut [Real]) {
        y.copy_from_slice(u);
        if let Some(coarse) = &self.coarse {
            let nf = self.n_fluid;
            let range = D * nf..(D + 1) * nf;
            coarse.apply(&u[range.clone()], &mut y[range]);
        }
    }

    pub fn n_fluid(&self) -> usize {
        self.n_fluid
    }

    /// Rest number density n0 (1/m^D), the density every particle is taken at.
    pub fn rest_number_density(&self) -> Real {
        self.rest_number_density
    }

    /// Unknowns: `D` velocity components and a pressure per fluid particle, and `lambda`.
    pub fn unknowns(&self) -> usize {
        (D + 1) * self.n_fluid + 1
    }

    /// Scaling from the diagonal of the viscous operator, `d_i = c_v sum_j F_ij`, and the
    /// diagonal of the pressure Schur complement with `d` for the viscous block,
    /// `S_i ~ c_p^2 (|sum_j g_ij|^2 + sum_j |g_ij|^2) / |d_i|` (`g_ij = grad_i W_ij`; the
    /// continuity rows carry the factor `c_p` too).
    fn set_scaling(&mut self) {
        let geometry = &self.pair_geometry;
        let term = |_, _, k: usize| {
            let (g, visc) = geometry[k].get();
            Some(((visc, g), g.norm_squared()))
        };
        let mut out = vec![((0.0, Vector::<D>::zeros()), 0.0); self.n_fluid];
        self.pairs.sum_slots(&mut Vec::new(), &mut out, term);
        // An isolated particle (no neighbour) keeps a unit scale.
        let tiny = Real::MIN_POSITIVE.sqrt();
        self.velocity_scale = out
            .iter()
            .map(|((visc, _), _)| 1.0 / visc.abs().max(tiny).sqrt())
            .collect();
        self.pressure_scale = out
            .iter()
            .map(|((visc, g), g2)| {
                let s = (g.norm_squared() + g2) / visc.abs().max(tiny);
                1.0 / s.max(tiny).sqrt()
            })
            .collect();
    }

    /// Scaled residual `C (R(C y))` of the equations at the scaled unknowns `y`, with
    /// `R` the momentum rows (m/s^2) and the continuity rows times `-c_p` (m/s^2 per Pa) and
    /// `C` the scaling;
    /// `with_source` adds the body force and the hydrostatic wall pressure.
    fn residual(&mut self, y: &[Real], out: &mut [Real], with_source: bool) {
        let nf = self.n_fluid;
        let (vs, ps) = (&self.velocity_scale, &self.pressure_scale);
        let lambda_scale = 1.0 / (nf as Real).sqrt();
        let lambda = y[(D + 1) * nf];
        // Unscaled velocity and pressure side by side, fluid then walls, so a pair reads
        // each partner from one place.
        let (fluid_fields, wall_fields) = self.fields.split_at_mut(nf);
        let (yv, yp) = y.split_at(D * nf);
        fluid_fields
            .par_iter_mut()
            .enumerate()
            .for_each(|(i, (v, p))| {
                *v = Vector::<D>::from_fn(|a, _| yv[D * i + a] * vs[i]);
                *p = yp[i] * ps[i];
            });
        // Wall extrapolation: p_w = sum_f a_wf p_f (+ rho g . lever), v_w = -sum_f a_wf v_f.
        let hydro = if with_source {
            self.density * self.body_acceleration
        } else {
            Vector::<D>::zeros()
        };
        let (wn, ww, lever) = (&self.wall_neighbors, &self.wall_weights, &self.wall_lever);
        let fluid_fields = &*fluid_fields;
        wall_fields
            .par_iter_mut()
            .enumerate()
            .for_each(|(w, (vw, pw))| {
                let (lo, hi) = (wn.offsets[w], wn.offsets[w + 1]);
                let (mut p, mut v) = (hydro.dot(&lever[w]), Vector::<D>::zeros());
                for (&a, &f) in ww[lo..hi].iter().zip(&wn.indices[lo..hi]) {
                    let (vf, pf) = &fluid_fields[f as usize];
                    p += a * pf;
                    v -= a * vf;
                }
                *pw = p;
                *vw = v;
            });
        let fields = &self.fields;
        let ratio = self.stabilisation_ratio;
        // Each wall's pair terms in the continuity rows (below), summed, to be handed back to
        // the fluid it extrapolates from: the transpose of the extrapolation.
        let wall_geometry = &self.wall_geometry;
        self.wall_flux
            .par_iter_mut()
            .enumerate()
            .for_each(|(w, flux)| {
                let (lo, hi) = (wn.offsets[w], wn.offsets[w + 1]);
                let pw = fields[nf + w].1;
                *flux = (lo..hi)
                    .map(|e| {
                        let (g, visc) = wall_geometry[e].get();
                        let (vf, pf) = fields[wn.indices[e] as usize];
                        vf.dot(&g) - ratio * visc * (pf - pw)
                    })
                    .sum();
            });
        let geometry = &self.pair_geometry;
        // One fluid pair's share of both particles' rows, with `g = c_p grad_i W_ij` and
        // `visc = c_v F_ij`. The pressure force is the difference form, on which a constant
        // pressure exerts none; the continuity rows hold the transpose of the pressure
        // gradient, `(v_i + v_j) . g` for a fluid pair, antisymmetric in the pair, and the
        // pressure stabilisation as a diffusive flux.
        let fluid_pair = |i: usize, j: usize, k: usize| {
            let (g, visc) = geometry[k].get();
            let ((vi, pi), (vj, pj)) = (fields[i], fields[j]);
            let pressure = (pi - pj) * g;
            let viscous = visc * (vi - vj);
            let flux = (vi + vj).dot(&g) - ratio * visc * (pi - pj);
            (
                Rows {
                    momentum: pressure + viscous,
                    continuity: flux,
                },
                Rows {
                    momentum: pressure - viscous,
                    continuity: -flux,
                },
            )
        };
        // A wall pair's continuity term goes to the fluid particle, and is taken back from
        // the fluid the wall's pressure is extrapolated from (`wall_flux`), so no mass is
        // created or lost at walls and the rows sum to zero over any arrangement.
        let wall_pair = |i: usize, j: usize, k: usize| {
            let (g, visc) = geometry[k].get();
            let ((vi, pi), (vj, pj)) = (fields[i], fields[j]);
            Rows {
                momentum: (pi - pj) * g + visc * (vi - vj),
                continuity: vi.dot(&g) - ratio * visc * (pi - pj),
            }
        };
        let g_body = if with_source {
            self.body_acceleration
        } else {
            Vector::<D>::zeros()
        };
        self.pairs
            .sum_split(&mut self.scratch, &mut self.sums, fluid_pair, wall_pair);
        let (momentum_rows, rest) = out.split_at_mut(D * nf);
        let (continuity_rows, gauge_row) = rest.split_at_mut(nf);
        momentum_rows
            .par_chunks_mut(D)
            .zip(&self.sums)
            .zip(vs)
            .for_each(|((row, t), s)| {
                for a in 0..D {
                    row[a] = s * (t.momentum[a] + g_body[a]);
                }
            });
        let (walls, weights, wall_flux) =
            (&self.fluid_walls, &self.fluid_wall_weights, &self.wall_flux);
        continuity_rows
            .par_iter_mut()
            .zip(&self.sums)
            .zip(ps)
            .enumerate()
            .for_each(|(f, ((row, t), s))| {
                let range = walls.offsets[f]..walls.offsets[f + 1];
                let returned: Real = walls.indices[range.clone()]
                    .iter()
                    .zip(&weights[range])
                    .map(|(&w, a)| a * wall_flux[w as usize])
                    .sum();
                *row = s * (t.continuity - returned) + lambda * lambda_scale;
            });
        let pressures = &y[D * nf..(D + 1) * nf];
        gauge_row[0] = lambda_scale * krylov::sum(pressures);
    }

    /// Weights `l` with `l . y` the Darcy velocity along `axis` of the scaled unknowns `y`.
    fn darcy_weights(&self, axis: usize) -> Vec<Real> {
        let volume_share = self.spacing.powi(D as i32) / self.domain.volume();
        let mut l = vec![0.0; self.unknowns()];
        for (i, s) in self.velocity_scale.iter().enumerate() {
            l[D * i + axis] = s * volume_share;
        }
        l
    }

    /// Superficial (Darcy) velocity of the scaled unknowns `y` (m/s): `sum_fluid V_i v_i`
    /// over the domain volume with `V_i = spacing^D`, as the Lagrangian solver reports it
    /// ([`StokesSystem::darcy_weights`] is the same sum, one axis at a time).
    fn darcy_velocity(&self, y: &[Real]) -> Vector<D> {
        let mut sum = Vector::<D>::zeros();
        for (i, s) in self.velocity_scale.iter().enumerate() {
            for a in 0..D {
                sum[a] += y[D * i + a] * s;
            }
        }
        sum * self.spacing.powi(D as i32) / self.domain.volume()
    }

    /// Solve for the steady flow under `body_acceleration` from the scaled initial guess
    /// `guess` (zeros when `None`) and, resuming loose GMRES, the search directions saved
    /// with it. `on_progress` sees the residual after each iteration and,
    /// where the solve can be resumed from it, the scaled iterate (a checkpoint); it may
    /// break to stop the solve early.
    pub fn solve(
        &mut self,
        body_acceleration: Vector<D>,
        guess: Option<&[Real]>,
        directions: Vec<Direction>,
        method: Method,
        stop: Stop,
        axis: usize,
        mut on_progress: impl FnMut(&Progress, Option<RestartPoint>) -> ControlFlow<()>,
    ) -> StokesSolution<D> {
        let n = self.unknowns();
        let zeros = vec![0.0; n];
        self.body_acceleration = body_acceleration;
        let mut b = vec![0.0; n];
        self.residual(&zeros, &mut b, true);
        b.par_iter_mut().for_each(|v| *v = -*v);
        let mut y = guess.map_or_else(|| zeros.clone(), <[Real]>::to_vec);
        let observable = self.darcy_weights(axis);
        let outcome = krylov::solve(
            &mut Linear(self),
            &b,
            &mut y,
            method,
            stop,
            Some(&observable),
            directions,
            |it| {
                let progress = Progress {
                    iteration: it.iterations,
                    residual: it.residual,
                    darcy_velocity: it.observed,
                };
                on_progress(&progress, it.restart_point)
            },
        );
        let mut x = vec![0.0; n];
        self.precondition(&y, &mut x);
        self.solution(&x, outcome)
    }

    /// Fields of the scaled unknowns `y` in the scene's order.
    fn solution(&mut self, y: &[Real], outcome: Outcome) -> StokesSolution<D> {
        let nf = self.n_fluid;
        let mut out = vec![0.0; self.unknowns()];
        // With the source, so the wall fields hold the full extrapolation.
        self.residual(y, &mut out, true);
        let lambda_scale = 1.0 / (nf as Real).sqrt();
        let lambda = y[(D + 1) * nf];
        let mut velocity = vec![Vector::<D>::zeros(); nf];
        let mut pressure = vec![0.0; nf];
        let mut speed: Real = 0.0;
        for k in 0..nf {
            let id = self.fluid_id[k] as usize;
            velocity[id] = Vector::<D>::from_fn(|a, _| y[D * k + a] * self.velocity_scale[k]);
            pressure[id] = y[D * nf + k] * self.pressure_scale[k];
            speed = speed.max(velocity[id].norm());
        }
        // The flow's own continuity scale: c_p n0 times the largest speed over a spacing.
        let continuity_scale = (self.pressure_coefficient * self.rest_number_density * speed
            / self.spacing)
            .max(Real::MIN_POSITIVE);
        let gauge_max = self
            .pressure_scale
            .iter()
            .map(|s| (lambda * lambda_scale / s).abs())
            .fold(0.0, Real::max);
        StokesSolution {
            velocity,
            pressure,
            wall_velocity: self.fields[nf..].iter().map(|(v, _)| *v).collect(),
            wall_pressure: self.fields[nf..].iter().map(|(_, p)| *p).collect(),
            darcy_velocity: self.darcy_velocity(y),
            outcome,
            gauge_share: gauge_max / continuity_scale,
        }
    }
}

/// The pair sums of one fluid particle's rows: momentum, and continuity with the pressure
/// stabilisation.
#[derive(Clone, Copy, Debug)]
struct Rows<const D: usize> {
    momentum: Vector<D>,
    continuity: Real,
}

impl<const D: usize> Summand for Rows<D> {
    #[inline(always)]
    fn zero() -> Self {
        Self {
            momentum: Vector::<D>::zeros(),
            continuity: 0.0,
        }
    }
    #[inline(always)]
    fn add(&mut self, o: Self) {
        self.momentum += o.momentum;
        self.continuity += o.continuity;
    }
}

/// A pair's kernel gradient and Morris factor times the pressure and viscous coefficients,
/// stored in single precision: it halves the largest array of the system, and rounding the
/// geometry to 6e-8 relative perturbs the operator far below any solver tolerance (k moves
/// by ~1e-8 relative). The products are accelerations per unit field, well inside the
/// single-precision range where the raw Morris factor (1/m^(D+2)) may not be.
#[derive(Clone, Copy, Debug)]
struct PairGeometry<const D: usize> {
    gradient: [f32; D],
    viscous: f32,
}

impl<const D: usize> PairGeometry<D> {
    fn new(gradient: Vector<D>, viscous: Real) -> Self {
        Self {
            gradient: std::array::from_fn(|a| gradient[a] as f32),
            viscous: viscous as f32,
        }
    }

    #[inline(always)]
    fn get(&self) -> (Vector<D>, Real) {
        (
            Vector::<D>::from_fn(|a, _| self.gradient[a] as Real),
            self.viscous as Real,
        )
    }
}

/// `(c_p grad_i W_ij, c_v F_ij)` for every pair slot of `pairs`, with
/// `[c_p, c_v] = coefficients`.
fn pair_geometry<const D: usize>(
    pairs: &HalfList,
    positions: &[Vector<D>],
    domain: &Domain<D>,
    kernels: &PairKernels,
    [pressure, viscous]: [Real; 2],
) -> Vec<PairGeometry<D>> {
    let list = &pairs.list;
    (0..list.len())
        .into_par_iter()
        .flat_map_iter(|i| {
            list.of(i).iter().map(move |&j| {
                let d = domain.min_image(positions[i] - positions[j as usize]);
                let [dw_r, visc] = kernels.at(d.norm_squared());
                PairGeometry::new(pressure * dw_r * d, viscous * visc)
            })
        })
        .collect()
}

/// For each entry `(w, f)` of `walls` (fluid neighbours per wall), the slot of the pair
/// `(f, nf + w)` in `pairs`, whose rows are sorted. Both lists hold the pairs closer than the
/// same radius, with the same squared distance, so every entry has its slot.
fn wall_slots(pairs: &HalfList, walls: &NeighborList, nf: usize) -> Vec<usize> {
    let list = &pairs.list;
    (0..walls.len())
        .into_par_iter()
        .flat_map_iter(|w| {
            let partner = (nf + w) as u32;
            walls.of(w).iter().map(move |&f| {
                let row = list.of(f as usize);
                let at = row
                    .binary_search(&partner)
                    .expect("each wall neighbour is a pair of the half list");
                list.offsets[f as usize] + at
            })
        })
        .collect()
}

/// The system's linear part, right-preconditioned (`A M^-1`), as an operator for the Krylov
/// methods.
struct Linear<'a, const D: usize>(&'a mut StokesSystem<D>);

impl<const D: usize> LinearOperator for Linear<'_, D> {
    fn dimension(&self) -> usize {
        self.0.unknowns()
    }
    fn apply(&mut self, u: &[Real], out: &mut [Real]) {
        let system = &mut *self.0;
        if system.coarse.is_none() {
            system.residual(u, out, false);
            return;
        }
        let mut y = std::mem::take(&mut system.preconditioned);
        y.resize(u.len(), 0.0);
        system.precondition(u, &mut y);
        system.residual(&y, out, false);
        system.preconditioned = y;
    }
}
