#!/usr/bin/env python3
"""Lattice-Boltzmann permeability of a voxel image with lbmpy-generated CPU kernels.

D3Q19 (D2Q9 in 2D), two-relaxation-time collision with magic parameter 3/16, Guo body force
along x, half-way bounce-back (lbmpy NoSlip) on every link from a pore voxel into a solid voxel,
fully periodic box. The run stops when the whole-volume mean velocity <u_x> changes by less than
--tol (relative) over --check steps.

    k [lattice voxel^2] = nu * <u_x> / g     (<u_x> over the whole box, solid included)
    k [original voxel^2] = k_lattice / R^2   (--refine R splits every voxel into R^D)

Image convention (same as `porekit mesh --image X.npy`): bool True = pore; integer 0 = pore,
nonzero = solid.

    python lbm.py IMG.npy [--refine R] [--tau 1.0] [--threads 1] [--json out.json]
    python lbm.py --slit W [--dim 2|3]      # plane Poiseuille check, k = W^2/12 * porosity
"""
import argparse
import json
import os
import sys
import time

import warnings

import numpy as np

warnings.filterwarnings("ignore", message=".*cpu_openmp.*")


def load_pore(path):
    """Pore mask from a .npy image (bool True = pore; integer 0 = pore)."""
    a = np.load(path)
    if a.dtype == bool:
        return a.copy()
    return a == 0


def refine(pore, r, surface="staircase"):
    """Refine the image r-fold along each axis. `staircase` splits every voxel into r^D
    voxels (the voxel geometry); `smooth` types every fine cell by the sign of the multilinear
    interpolant of the periodic signed distance at the fine cell's centre, the surface that
    `porekit mesh` places its particles against."""
    if r == 1:
        return pore
    if surface == "smooth":
        from scipy import ndimage
        sd = signed_distance(pore)
        axes = [(np.arange(n * r) + 0.5) / r - 0.5 for n in pore.shape]
        coords = np.meshgrid(*axes, indexing="ij")
        return ndimage.map_coordinates(sd, coords, order=1, mode="grid-wrap") > 0.0
    for ax in range(pore.ndim):
        pore = np.repeat(pore, r, axis=ax)
    return pore


def signed_distance(pore):
    """Periodic signed distance in voxels, positive in the pore, with the zero level half a
    voxel from the centres of the boundary voxels (the convention of `porekit mesh`)."""
    from scipy import ndimage
    tiled = np.tile(pore, (3,) * pore.ndim)
    centre = tuple(slice(n, 2 * n) for n in pore.shape)
    to_solid = ndimage.distance_transform_edt(tiled)[centre]
    to_pore = ndimage.distance_transform_edt(~tiled)[centre]
    return np.where(pore, to_solid - 0.5, -(to_pore - 0.5))


def slit(width, dim, length=4, solid_rows=2):
    """Plane channel of `width` pore rows between `solid_rows` solid rows (per period), walls
    normal to y, periodic in x (and z). Half-way bounce-back puts the walls half a voxel from
    the outermost pore voxel centres, so the hydraulic width is exactly `width`."""
    ny = width + solid_rows
    shape = (length, ny) if dim == 2 else (length, ny, length)
    pore = np.zeros(shape, bool)
    if dim == 2:
        pore[:, solid_rows // 2: solid_rows // 2 + width] = True
    else:
        pore[:, solid_rows // 2: solid_rows // 2 + width, :] = True
    return pore


def _fast_index_list(flag_field, stencil, boundary_mask, fluid_mask, nr_of_ghost_layers=1,
                     inner_or_boundary=True, single_link=False):
    """Vectorised replacement for pystencils' pure-Python link list (its Cython version is not
    built in the wheel): every (pore cell, direction) whose neighbour cell + c is a boundary cell,
    cell coordinates as array indices (ghost layers included), ordered like pystencils' list (cells
    by z, y, x; directions in stencil order)."""
    from pystencils.boundaries import createindexlist as cil
    if not inner_or_boundary or single_link:
        return _ORIG_INDEX_LIST(flag_field, stencil, boundary_mask, fluid_mask, nr_of_ghost_layers,
                                inner_or_boundary, single_link)
    dim = flag_field.ndim
    gl = nr_of_ghost_layers
    shape = flag_field.shape
    names = cil.boundary_index_array_coordinate_names[:dim]
    itype = cil.default_index_array_dtype.numpy_dtype
    dtype = np.dtype([(n, itype) for n in names] + [(cil.direction_member_name, itype)])
    fluid = (flag_field & fluid_mask) != 0
    bnd = (flag_field & boundary_mask) != 0
    inner = tuple(slice(gl, s - gl) for s in shape)
    fl = fluid[inner]
    parts = []
    for d, c in enumerate(stencil):
        c = tuple(int(ci) for ci in c)
        if not any(c):
            continue
        nb = tuple(slice(gl + ci, s - gl + ci) for ci, s in zip(c, shape))
        idx = np.nonzero(fl & bnd[nb])
        if idx[0].size == 0:
            continue
        rec = np.empty(idx[0].size, dtype)
        for n, i in zip(names, idx):
            rec[n] = i + gl
        rec[cil.direction_member_name] = d
        parts.append(rec)
    if not parts:
        return np.empty(0, dtype)
    out = np.concatenate(parts)
    keys = [out[cil.direction_member_name]] + [out[n] for n in names]  # lexsort: last key primary
    order = np.lexsort(keys)
    return out[order]


def _install_fast_index_list():
    global _ORIG_INDEX_LIST
    from pystencils.boundaries import createindexlist as cil
    if getattr(cil.create_boundary_index_list, "_porekit_fast", False):
        return
    _ORIG_INDEX_LIST = cil.create_boundary_index_list
    _fast_index_list._porekit_fast = True
    cil.create_boundary_index_list = _fast_index_list


_ORIG_INDEX_LIST = None


class LBM:
    def __init__(self, pore, tau=1.0, magic=3.0 / 16.0, g=1e-6, threads=1, vectorize=False):
        import pystencils as ps
        from lbmpy import (LBMConfig, LBMOptimisation, LBStencil, Method, ForceModel, Stencil,
                           create_lb_function, relaxation_rate_from_magic_number)
        from lbmpy.boundaries import NoSlip
        from lbmpy.boundaries.boundaryhandling import LatticeBoltzmannBoundaryHandling
        from lbmpy.macroscopic_value_kernels import pdf_initialization_assignments

        self.pore = np.ascontiguousarray(pore, dtype=bool)
        self.dim = pore.ndim
        self.shape = pore.shape
        self.tau = tau
        self.nu = (tau - 0.5) / 3.0
        self.g = g
        self.magic = magic
        self.threads = threads
        omega_e = 1.0 / tau
        omega_o = float(relaxation_rate_from_magic_number(omega_e, magic))
        self.omega = (omega_e, omega_o)

        stencil = LBStencil(Stencil.D3Q19 if self.dim == 3 else Stencil.D2Q9)
        self.q = stencil.Q
        self.c = np.array(stencil, dtype=float)  # (Q, D)
        force = (g,) + (0.0,) * (self.dim - 1)

        dh = ps.create_data_handling(self.shape, periodicity=True, default_target=ps.Target.CPU,
                                     default_ghost_layers=1)
        self.dh = dh
        src = dh.add_array("src", values_per_cell=self.q, layout="fzyx")
        dst = dh.add_array_like("dst", "src")

        kcfg = ps.CreateKernelConfig(target=ps.Target.X86_AVX if vectorize else ps.Target.CPU)
        if threads > 1:
            kcfg.cpu.openmp.enable = True
            kcfg.cpu.openmp.num_threads = threads
        if vectorize:
            kcfg.cpu.vectorize.enable = True
            kcfg.cpu.vectorize.assume_inner_stride_one = True
        lbm_config = LBMConfig(stencil=stencil, method=Method.TRT, relaxation_rates=[omega_e, omega_o],
                               force_model=ForceModel.GUO, force=force, compressible=False)
        lbm_opt = LBMOptimisation(symbolic_field=src, symbolic_temporary_field=dst)
        t0 = time.perf_counter()
        self.kernel = create_lb_function(lbm_config=lbm_config, lbm_optimisation=lbm_opt, config=kcfg)
        self.method = self.kernel.method
        # same kernel that also writes the velocity it used for the equilibrium (streamed pdfs plus
        # half the force, Guo); run on the last step before each convergence check
        vel = dh.add_array("vel", values_per_cell=self.dim, layout="fzyx")
        from dataclasses import replace
        self.kernel_out = create_lb_function(lbm_config=replace(lbm_config, output={"velocity": vel}),
                                             lbm_optimisation=lbm_opt, config=kcfg)

        init = pdf_initialization_assignments(self.method, 1.0, (0.0,) * self.dim, src.center_vector)
        init_kernel = ps.create_kernel(init, config=ps.CreateKernelConfig(target=ps.Target.CPU,
                                                                         ghost_layers=0)).compile()
        dh.run_kernel(init_kernel)
        dh.fill("dst", 0.0, ghost_layers=True)
        self.src = dh.cpu_arrays["src"]  # with ghost layers, shape (X+2, Y+2[, Z+2], Q)
        self.dst = dh.cpu_arrays["dst"]
        inner = (slice(1, -1),) * self.dim
        self.rest = self.src[(1,) * self.dim].copy()  # f at rho = 1, u = 0 (storage convention)
        self.sync = dh.synchronization_function(["src"], stencil_restricted=True)

        t_compile = time.perf_counter() - t0
        _install_fast_index_list()
        bh = LatticeBoltzmannBoundaryHandling(self.method, dh, "src", name="bh", target=ps.Target.CPU,
                                              openmp=threads > 1)
        solid = ~self.pore
        n = np.array(self.shape)

        def mask(*mid):
            idx = tuple(np.floor(m).astype(np.int64) % n[a] for a, m in enumerate(mid))
            return solid[idx]

        bh.set_boundary(NoSlip("solid"), mask_callback=mask)
        bh.prepare()
        self.bh = bh
        self.inner = inner
        self.solid_inner = solid
        self.setup_seconds = time.perf_counter() - t0
        self.compile_seconds = t_compile
        self.steps = 0

    def step(self, n):
        src, dst = self.src, self.dst
        for i in range(n):
            self.sync()
            self.bh()
            if i == n - 1:
                self.kernel_out(src=src, dst=dst, vel=self.dh.cpu_arrays["vel"])
            else:
                self.kernel(src=src, dst=dst)
            self.dh.swap("src", "dst")
            src, dst = dst, src
            self.src, self.dst = src, dst
        self.steps += n
        # solid voxels carry no physics but the kernel still runs there; reset them to rest so the
        # body force cannot accelerate them without bound (fluid never reads their values: every
        # pore-to-solid link is overwritten by the bounce-back before streaming)
        self.src[self.inner][self.solid_inner] = self.rest

    def velocity_field(self):
        """Velocity of the last step (streamed pdfs + F/2), zero in solid voxels; (..., D)."""
        u = np.array(self.dh.cpu_arrays["vel"][self.inner])
        u[~self.pore] = 0.0
        return u

    def mean_velocity(self):
        """Whole-volume mean of u_x of the last step (solid voxels count as zero)."""
        ux = self.dh.cpu_arrays["vel"][self.inner][..., 0]
        return float(ux[self.pore].sum() / self.pore.size)


def run(pore, tau=1.0, g=None, tol=1e-7, check=500, max_steps=2_000_000, threads=1, refine_r=1,
        magic=3.0 / 16.0, verbose=True, min_checks=3, surface="staircase"):
    pore = refine(pore, refine_r, surface)
    if g is None:
        g = 1e-6 / refine_r ** 3  # same Reynolds number at every refinement
    t0 = time.perf_counter()
    sim = LBM(pore, tau=tau, magic=magic, g=g, threads=threads)
    t_setup = time.perf_counter() - t0
    u_prev = None
    converged = False
    rel = float("nan")
    history = []
    t1 = time.perf_counter()
    while sim.steps < max_steps:
        sim.step(check)
        u = sim.mean_velocity()
        if not np.isfinite(u):
            raise RuntimeError(f"non-finite velocity at step {sim.steps}")
        if u_prev is not None and u != 0.0:
            rel = abs(u - u_prev) / abs(u)
        history.append((sim.steps, u, rel))
        if verbose:
            el = time.perf_counter() - t1
            print(f"  step {sim.steps:8d}  <u_x> = {u:.9e}  rel change/{check} = {rel:.3e}  "
                  f"k = {sim.nu * u / g / refine_r ** 2:.6e}  ({el:.1f} s)", flush=True)
        if u_prev is not None and rel < tol and len(history) >= min_checks:
            converged = True
            break
        u_prev = u
    t_loop = time.perf_counter() - t1
    u = sim.mean_velocity()
    k_lat = sim.nu * u / g
    cells = pore.size
    return {
        "shape": list(pore.shape),
        "refine": refine_r,
        "surface": surface,
        "porosity": float(pore.mean()),
        "stencil": f"D{pore.ndim}Q{sim.q}",
        "collision": "TRT",
        "magic": magic,
        "tau": tau,
        "omega_even": sim.omega[0],
        "omega_odd": sim.omega[1],
        "nu": sim.nu,
        "g": g,
        "force_model": "Guo",
        "boundary": "half-way bounce-back (lbmpy NoSlip), fully periodic",
        "threads": threads,
        "openmp": threads > 1,
        "tol": tol,
        "check_interval": check,
        "mean_ux": u,
        "k_lattice": k_lat,
        "k_voxel2": k_lat / refine_r ** 2,
        "steps": sim.steps,
        "converged": converged,
        "last_rel_change": rel,
        "setup_seconds": t_setup,
        "loop_seconds": t_loop,
        "wall_seconds": t_setup + t_loop,
        "mlups": cells * sim.steps / t_loop / 1e6,
        "mlups_fluid": int(pore.sum()) * sim.steps / t_loop / 1e6,
        "u_max_lattice": None,
    }


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("image", nargs="?", help=".npy image (bool True = pore; int 0 = pore)")
    p.add_argument("--slit", type=int, help="plane Poiseuille check with this channel width (voxels)")
    p.add_argument("--dim", type=int, default=3, help="dimension of the slit check")
    p.add_argument("--refine", type=int, default=1, help="split every voxel into R^D (reports k in original voxel^2)")
    p.add_argument("--surface", choices=["staircase", "smooth"], default="staircase",
                   help="how --refine resolves the voxel boundary: split voxels (staircase) or the "
                        "zero of the interpolated signed distance (smooth, porekit's surface)")
    p.add_argument("--tau", type=float, default=1.0, help="relaxation time of the even moments (nu = (tau-1/2)/3)")
    p.add_argument("--magic", type=float, default=3.0 / 16.0, help="TRT magic parameter")
    p.add_argument("--g", type=float, default=None, help="body force (lattice units); default 1e-6/R^3")
    p.add_argument("--tol", type=float, default=1e-7, help="relative change of <u_x> over --check steps")
    p.add_argument("--check", type=int, default=500)
    p.add_argument("--max-steps", type=int, default=2_000_000)
    p.add_argument("--threads", type=int, default=1, help="1 = OpenMP off; >1 = OpenMP with that many threads")
    p.add_argument("--crop", type=int, default=None, help="use the leading N^D corner of the image")
    p.add_argument("--json", help="write the result here")
    p.add_argument("--quiet", action="store_true")
    a = p.parse_args(argv)

    if a.slit:
        pore = slit(a.slit, a.dim)
        name = f"slit{a.dim}d_W{a.slit}"
    elif a.image:
        pore = load_pore(a.image)
        name = os.path.basename(a.image)
    else:
        p.error("give an image or --slit W")
    if a.crop:
        pore = pore[(slice(0, a.crop),) * pore.ndim]
        name += f"[crop {a.crop}]"
    print(f"{name}: shape {pore.shape}, porosity {pore.mean():.4f}, refine {a.refine}, tau {a.tau}, "
          f"threads {a.threads}", flush=True)
    res = run(pore, tau=a.tau, g=a.g, tol=a.tol, check=a.check, max_steps=a.max_steps, threads=a.threads,
              refine_r=a.refine, magic=a.magic, verbose=not a.quiet, surface=a.surface)
    res["image"] = name
    if a.crop:
        res["crop"] = a.crop
    if a.slit:
        w = a.slit * a.refine
        k_exact = (a.slit ** 2) / 12.0 * float(pore.mean())
        res["k_exact_voxel2"] = k_exact
        res["rel_error"] = res["k_voxel2"] / k_exact - 1.0
    print(json.dumps(res, indent=1), flush=True)
    if a.json:
        os.makedirs(os.path.dirname(os.path.abspath(a.json)), exist_ok=True)
        with open(a.json, "w") as fh:
            json.dump(res, fh, indent=1)
    if a.slit:
        print(f"slit check: k = {res['k_voxel2']:.8e}, exact {res['k_exact_voxel2']:.8e}, "
              f"relative error {res['rel_error']:+.3e}")
    return res


if __name__ == "__main__":
    main()
