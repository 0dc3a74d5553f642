#!/usr/bin/env python3
"""porekit vs LAMMPS SPH (sph/taitwater/morris) on the same body-force slit, side by side.

Standard library only.  Usage (see README.md / Makefile):

    python3 run.py compare  [--reps 3]   # everything, configurations interleaved, then the table
    python3 run.py lammps   [--reps 3]   # LAMMPS only
    python3 run.py porekit  [--reps 3]   # porekit only
    python3 run.py table                 # reprint the table from out/results.json

Cases (both codes, same physics: rho 1000, nu 1e-3 m^2/s, g 0.01 m/s^2, dx 1 mm, periodic in x):
  2d: 200 x 40 fluid particles between 3 solid rows (LAMMPS deck) / 3 solid image rows (porekit)
  3d: 40 x 20 x 20 fluid particles, walls in y, periodic x and z

Timing runs: a fixed step count in both codes (2d: 3000, 3d: 300), each configuration --reps
times, configurations run alternately.  Accuracy runs: one long run per code to steady state
(2d: 20000 steps = 4 s = 25 e-folds of W^2/(pi^2 nu); 3d: 3000 steps = 0.6 s = 15 e-folds),
plus porekit's own convergence criterion (default --tolerance).
"""
import argparse
import base64
import hashlib
import shutil
import json
import os
import re
import resource
import statistics
import struct
import subprocess
import sys
import time
import zlib

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.abspath(os.path.join(HERE, "..", ".."))
WORK = os.path.join(HERE, "out")
PEERS = os.environ.get("PEERS", "/work/shared/peers")
LMP_PREFIX = os.environ.get("LMP_PREFIX", "/tmp/lmp")
LMP = os.path.join(LMP_PREFIX, "bin", "lmp")
MPIRUN = os.path.join(LMP_PREFIX, "bin", "mpirun")
POREKIT = os.environ.get("POREKIT", os.path.join(ROOT, "target", "release", "porekit"))

G, NU, RHO, MU, DX = 0.01, 1.0e-3, 1000.0, 1.0, 1.0e-3
CASES = {
    # name: (fluid width W in m, fluid particles, timing steps, steady steps)
    "2d": dict(W=40 * DX, fluid=8000, steps=3000, steady=20000),
    "3d": dict(W=20 * DX, fluid=16000, steps=300, steady=3000),
}


def u_mean_an(W):
    return G * W * W / (12 * NU)


def u_max_an(W):
    return G * W * W / (8 * NU)


# ---------------------------------------------------------------- inputs

def write_png_gray(path, rows):
    """8-bit greyscale PNG, rows = list of lists of 0..255."""
    h, w = len(rows), len(rows[0])
    raw = b"".join(b"\x00" + bytes(r) for r in rows)

    def chunk(tag, data):
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    with open(path, "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n")
        f.write(chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 0, 0, 0, 0)))
        f.write(chunk(b"IDAT", zlib.compress(raw, 9)))
        f.write(chunk(b"IEND", b""))


def make_inputs():
    os.makedirs(WORK, exist_ok=True)
    # 2D: 200 x 46 pixels, rows 0-2 and 43-45 solid (255), 40 pore rows (0) between.
    png = os.path.join(WORK, "slit.png")
    write_png_gray(png, [[255] * 200 if (y < 3 or y >= 43) else [0] * 200 for y in range(46)])
    # 3D: raw u8, 40 x 26 x 20, x fastest; y = 0..2 and 23..25 solid.
    raw = os.path.join(WORK, "slab.raw")
    with open(raw, "wb") as f:
        for _z in range(20):
            for y in range(26):
                f.write(bytes([255 if (y < 3 or y >= 23) else 0]) * 40)
    # LAMMPS 3D deck prints only umax/analytic; derive a copy that also prints umean/analytic
    # (same physics; only a compute, a thermo column and the RESULT3D line are added).
    src = open(os.path.join(PEERS, "lammps_sph_poiseuille3d.in")).read()
    old_thermo = "thermo_style    custom step time c_vxmax v_rmax cpu"
    old_print = 'print           "RESULT3D natoms=$(atoms) umax/analytic=$(v_rmax:%.4f)"'
    assert old_thermo in src and old_print in src, "3D deck changed; update make_inputs()"
    src = src.replace(old_thermo,
                      "compute         vxavg fluid reduce ave vx\n"
                      "variable        umean_an equal ${g}*${W}*${W}/(12*${nukin})\n"
                      "variable        rmean equal c_vxavg/v_umean_an\n"
                      "thermo_style    custom step time c_vxmax c_vxavg v_rmax v_rmean cpu")
    src = src.replace(old_print,
                      'print           "RESULT3D natoms=$(atoms) umax/analytic=$(v_rmax:%.4f) umean/analytic=$(v_rmean:%.4f)"')
    with open(os.path.join(WORK, "lammps_sph_poiseuille3d_umean.in"), "w") as f:
        f.write(src)


def mesh_porekit():
    png, raw = os.path.join(WORK, "slit.png"), os.path.join(WORK, "slab.raw")
    cmds = {
        "2d": [POREKIT, "-q", "mesh", "--image", png, "--voxel-size", "1e-3", "--buffer", "0",
               "--lateral", "walls", "-o", os.path.join(WORK, "slit.h5"), "--force"],
        "3d": [POREKIT, "-q", "mesh", "--image", raw, "--dims", "40,26,20", "--dtype", "u8",
               "--voxel-size", "1e-3", "--buffer", "0", "--lateral", "periodic",
               "-o", os.path.join(WORK, "slab.h5"), "--force"],
    }
    info = {}
    for case, cmd in cmds.items():
        subprocess.run(cmd, check=True)
        out = subprocess.run([POREKIT, "info", cmd[-1], "--json"], check=True, capture_output=True, text=True).stdout
        d = json.loads(out)
        assert d["particles_fluid"] == CASES[case]["fluid"], (case, d["particles_fluid"])
        info[case] = d
    return info


# ---------------------------------------------------------------- runners

def timed(cmd, env=None):
    """Run cmd; return (stdout+stderr, elapsed s, child CPU s, 1-min load before)."""
    load = float(open("/proc/loadavg").read().split()[0])
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True, env=env)
    el = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    out = p.stdout + p.stderr
    if p.returncode != 0:
        sys.stderr.write(out[-3000:])
        raise SystemExit(f"failed ({p.returncode}): {' '.join(cmd)}")
    return out, el, cpu, load


def run_lammps(case, nproc, steps, tag):
    env = dict(os.environ, LD_LIBRARY_PATH=os.path.join(LMP_PREFIX, "lib"))
    deck = (os.path.join(PEERS, "lammps_sph_poiseuille2d.in") if case == "2d"
            else os.path.join(WORK, "lammps_sph_poiseuille3d_umean.in"))
    cmd = [LMP, "-log", "none", "-in", deck, "-var", "NSTEP", str(steps)]
    if nproc > 1:
        cmd = [MPIRUN, "-np", str(nproc)] + cmd
    out, el, cpu, load = timed(cmd, env)
    with open(os.path.join(WORK, f"lammps_{tag}.txt"), "w") as f:
        f.write(" ".join(cmd) + "\n" + out)
    m = re.search(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms", out)
    res = re.search(r"umean/analytic=([0-9.]+)", out)
    rmax = re.search(r"umax/analytic=([0-9.]+)", out)
    loop, atoms = float(m.group(1)), int(m.group(4))
    rec = dict(code="LAMMPS", case=case, par=f"{nproc} proc", fluid=CASES[case]["fluid"], total=atoms,
               steps=int(m.group(3)), wall=loop, elapsed=el, cpu=cpu, load=load,
               umean=float(res.group(1)), umax=float(rmax.group(1)), cmd=" ".join(cmd))
    # umean/analytic trace (thermo): column v_rmean is the second-last before cpu
    trace = []
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 7 and parts[0].isdigit():
            try:
                trace.append((int(parts[0]), float(parts[5])))
            except ValueError:
                pass
    rec["trace"] = trace
    late = [v for st, v in trace if st >= rec["steps"] // 2]
    rec["late"] = [min(late), max(late)] if late else None
    return rec


def decode_vtu_array(text, name):
    m = re.search(r'(<DataArray[^>]*Name="%s"[^>]*format="binary"[^>]*>)([^<]*)</DataArray>' % name, text)
    blob = base64.b64decode(m.group(2).strip())
    n = struct.unpack("<Q", blob[:8])[0]
    return blob[8:8 + n], m.group(1)


def porekit_umax(vtu, n_fluid):
    text = open(vtu).read()
    vel, head = decode_vtu_array(text, "velocity")
    kind, khead = decode_vtu_array(text, "kind")
    assert 'type="Float64"' in head and 'NumberOfComponents="3"' in head, head
    vals = struct.unpack("<%dd" % (len(vel) // 8), vel)
    vx = vals[0::3]
    fluid = [i for i, k in enumerate(kind) if k == 0]
    assert len(fluid) == n_fluid, (len(fluid), n_fluid)
    return max(vx[i] for i in fluid)


def run_porekit(case, threads, steps, tag, tolerance="1e-12", vtk=False):
    scene = os.path.join(WORK, "slit.h5" if case == "2d" else "slab.h5")
    outdir = os.path.join(WORK, f"porekit_{tag}")
    cmd = [POREKIT, "--threads", str(threads), "flow", scene, "-o", outdir, "--force", "--solver", "lagrangian",
           "--density", str(RHO), "--viscosity", str(MU), "--acceleration", str(G)]
    if steps:
        cmd += ["--max-steps", str(steps)]
    if tolerance:
        cmd += ["--tolerance", tolerance]
    if vtk:
        cmd += ["--vtk"]
    out, el, cpu, load = timed(cmd)
    with open(os.path.join(WORK, f"porekit_{tag}.txt"), "w") as f:
        f.write(" ".join(cmd) + "\n" + out)
    d = json.load(open(os.path.join(outdir, "flow.json")))
    W = CASES[case]["W"]
    # porekit's Darcy velocity is superficial over the whole image (incl. its solid rows);
    # the pore mean velocity is darcy/porosity (= flow.json mean_pore_velocity_m_per_s).
    upore = d["darcy_velocity_m_per_s"][0] / d["porosity"]
    rec = dict(code="porekit", case=case, par=f"{threads} thr", fluid=d["particles_fluid"],
               total=d["particles_fluid"] + d["particles_solid"], steps=d["steps"], wall=d["wall_s"],
               elapsed=el, cpu=cpu, load=load, umean=upore / u_mean_an(W),
               k_over_an=d["permeability_m2"] / d["porosity"] / (W * W / 12),
               converged=d["converged"], sim_time=d["simulated_time_s"], cmd=" ".join(cmd))
    if vtk:
        rec["umax"] = porekit_umax(os.path.join(outdir, "flow.vtu"), d["particles_fluid"]) / u_max_an(W)
    # history: mean pore velocity / analytic vs step
    hist = []
    with open(os.path.join(outdir, "history.csv")) as f:
        next(f)
        for line in f:
            s, _t, ud = line.split(",")[:3]
            hist.append((int(s), float(ud) / d["porosity"] / u_mean_an(W)))
    late = [v for st, v in hist if st >= d["steps"] // 2]
    rec["late"] = [min(late), max(late)] if late else None
    rec["trace"] = hist[::max(1, len(hist) // 40)] + hist[-1:]
    return rec


# ---------------------------------------------------------------- plan

def ensure_tools(want_lammps, want_porekit):
    if want_lammps and not os.path.exists(LMP):
        raise SystemExit(f"{LMP} missing: run `make lammps-install` (python3 -m venv {LMP_PREFIX} && "
                         f"{LMP_PREFIX}/bin/pip install lammps mpich numpy)")
    if want_porekit and not os.path.exists(POREKIT):
        raise SystemExit(f"{POREKIT} missing: cargo build --release in {ROOT}")


def mpi_works():
    env = dict(os.environ, LD_LIBRARY_PATH=os.path.join(LMP_PREFIX, "lib"))
    try:
        p = subprocess.run([MPIRUN, "-np", "2", LMP, "-h"], capture_output=True, text=True, env=env, timeout=60)
        return p.returncode == 0
    except Exception:
        return False


def plan(which, reps):
    configs = []
    if which in ("compare", "lammps"):
        configs.append(("lammps", 1))
        if mpi_works():
            configs.append(("lammps", 2))
        else:
            print("mpirun -np 2 does not work here; LAMMPS 1 process only", file=sys.stderr)
    if which in ("compare", "porekit"):
        configs += [("porekit", 1), ("porekit", 2)]
    if which == "compare":  # interleave: lammps 1, porekit 1, lammps 2, porekit 2
        configs.sort(key=lambda c: (c[1], c[0]))
    return configs


def log(rec):
    print(f"  {rec['code']:8s} {rec['case']} {rec['par']:7s} steps {rec['steps']:6d} wall {rec['wall']:8.2f} s "
          f"({rec['fluid'] * rec['steps'] / rec['wall'] / 1e6:.2f} M fluid-ps/s, cpu/elapsed {rec['cpu'] / rec['elapsed']:.2f}, "
          f"load {rec['load']:.2f}) umean/an {rec['umean']:.4f}", flush=True)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("what", choices=["compare", "lammps", "porekit", "table", "long"])
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--no-steady", action="store_true", help="skip the long accuracy runs")
    ap.add_argument("--results", help="results file name under out/ (default results.json / results-<what>.json)")
    ap.add_argument("--quick", action="store_true", help="smoke test: tiny step counts (numbers meaningless)")
    a = ap.parse_args()
    if a.quick:
        for c in CASES.values():
            c["steps"], c["steady"] = 100, 200
    resfile = os.path.join(WORK, a.results or ("results.json" if a.what in ("compare", "table") else f"results-{a.what}.json"))
    if a.what == "table":
        print_table(json.load(open(resfile)))
        long_file = os.path.join(WORK, "results-long.json")
        if os.path.exists(long_file):
            print_table(json.load(open(long_file)), title=LONG_TITLE)
        return
    ensure_tools(a.what != "porekit", a.what != "lammps")
    make_inputs()
    if a.what == "long":
        return run_long(a, resfile)
    results = dict(timing=[], steady=[], meta={})
    if a.what != "lammps":
        # Other people rebuild target/release concurrently: benchmark a frozen copy.
        global POREKIT
        frozen = os.path.join(WORK, "porekit-bin")
        shutil.copy2(POREKIT, frozen)
        results["meta"]["porekit_binary"] = dict(source=POREKIT, mtime=time.ctime(os.path.getmtime(POREKIT)),
                                                 sha256=hashlib.sha256(open(frozen, "rb").read()).hexdigest()[:16],
                                                 git=subprocess.run(["git", "-C", ROOT, "log", "-1", "--format=%h %s"],
                                                                    capture_output=True, text=True).stdout.strip()[:80])
        POREKIT = frozen
    if a.what != "lammps":
        info = mesh_porekit()
        results["meta"]["porekit_scenes"] = {c: {k: info[c][k] for k in ("particles_fluid", "particles_solid", "porosity",
                                                                         "periodic", "smoothing_length_m", "kernel")}
                                             for c in info}
    results["meta"]["nproc"] = os.cpu_count()
    configs = plan(a.what, a.reps)
    # Timing: fixed step counts; all configurations alternate within each repetition.
    for rep in range(a.reps):
        for case in ("2d", "3d"):
            for code, n in configs:
                tag = f"{case}_{code[0]}{n}_r{rep}"
                steps = CASES[case]["steps"]
                rec = run_lammps(case, n, steps, tag) if code == "lammps" else run_porekit(case, n, steps, tag)
                rec["rep"] = rep
                log(rec)
                results["timing"].append(rec)
                json.dump(results, open(resfile, "w"), indent=1)
    # Accuracy: one long run per code and case (deterministic; timing quoted as single runs).
    if not a.no_steady:
        for case in ("2d", "3d"):
            n_long = CASES[case]["steady"]
            if a.what != "porekit":
                rec = run_lammps(case, 1, n_long, f"{case}_steady")
                rec["kind"] = "fixed steps"
                log(rec)
                results["steady"].append(rec)
            if a.what != "lammps":
                rec = run_porekit(case, 2, n_long, f"{case}_steady", vtk=True)
                rec["kind"] = "fixed steps"
                log(rec)
                results["steady"].append(rec)
                rec = run_porekit(case, 2, None, f"{case}_conv", tolerance=None, vtk=True)
                rec["kind"] = "own convergence (default --tolerance 1e-4)"
                log(rec)
                results["steady"].append(rec)
            json.dump(results, open(resfile, "w"), indent=1)
    print_table(results)


LONG_TITLE = ("Long runs (2d: 60000 steps = 12 s, 3d: 15000 steps = 3 s), run concurrently with each other: "
              "accuracy only, wall times not comparable")


def run_long(a, resfile):
    """Long accuracy runs, all four at once (deterministic results; wall times meaningless)."""
    from concurrent.futures import ThreadPoolExecutor
    global POREKIT
    frozen = os.path.join(WORK, "porekit-bin-long")
    shutil.copy2(POREKIT, frozen)
    POREKIT = frozen
    mesh_porekit()
    n2, n3 = (60000, 15000) if not a.quick else (400, 200)
    jobs = [lambda: run_lammps("2d", 1, n2, "2d_long"), lambda: run_porekit("2d", 1, n2, "2d_long", vtk=True),
            lambda: run_lammps("3d", 1, n3, "3d_long"), lambda: run_porekit("3d", 1, n3, "3d_long", vtk=True)]
    with ThreadPoolExecutor(4) as ex:
        recs = [f.result() for f in [ex.submit(j) for j in jobs]]
    for r in recs:
        r["kind"] = "long, fixed steps"
        log(r)
    results = dict(timing=[], steady=recs, meta={})
    json.dump(results, open(resfile, "w"), indent=1)
    print_table(results, title=LONG_TITLE)


def print_table(results, title="Accuracy at steady state (single runs)"):
    groups = {}
    for r in results["timing"]:
        groups.setdefault((r["case"], r["code"], r["par"]), []).append(r)
    if groups:
        print()
        print(f"Timing (median of {max(len(v) for v in groups.values()) if groups else 0} runs, fixed step count; "
              "ps/s = particle-steps per second of wall time in the time loop)")
        hdr = ("| case | code | threads/procs | fluid / all particles | steps | wall s (median) | fluid-ps/s | all-ps/s "
               "| cpu/elapsed | fluid-ps per CPU-s | load | umean/analytic at end |")
        print(hdr)
        print("|---" * (hdr.count("|") - 1) + "|")
        for (case, code, par), rs in sorted(groups.items()):
            wall = statistics.median(r["wall"] for r in rs)
            r0 = rs[0]
            walls = ", ".join(f"{r['wall']:.2f}" for r in rs)
            ce = statistics.median(r["cpu"] / r["elapsed"] for r in rs)
            pcpu = statistics.median(r["fluid"] * r["steps"] / r["cpu"] for r in rs)
            ld = statistics.median(r["load"] for r in rs)
            print(f"| {case} | {code} | {par} | {r0['fluid']} / {r0['total']} | {r0['steps']} | {wall:.2f} ({walls}) "
                  f"| {r0['fluid'] * r0['steps'] / wall / 1e6:.2f} M | {r0['total'] * r0['steps'] / wall / 1e6:.2f} M "
                  f"| {ce:.2f} | {pcpu / 1e6:.2f} M | {ld:.1f} | {r0['umean']:.4f} |")
    if results.get("steady"):
        print()
        print(title)
        print("| case | code | run | steps | simulated s | wall s | umean/analytic | umax/analytic |")
        print("|---|---|---|---|---|---|---|---|")
        for r in results["steady"]:
            sim = r.get("sim_time", r["steps"] * 2.0e-4)
            um = f"{r['umax']:.4f}" if r.get("umax") is not None else "-"
            spread = f" (2nd half {r['late'][0]:.4f}..{r['late'][1]:.4f})" if r.get("late") else ""
            conv = "" if r["code"] == "LAMMPS" or "fixed" in r["kind"] else (" (converged)" if r.get("converged") else " (NOT converged)")
            print(f"| {r['case']} | {r['code']} {r['par']} | {r['kind']}{conv} | {r['steps']} | {sim:.3f} | {r['wall']:.1f} "
                  f"| {r['umean']:.4f}{spread} | {um} |")


if __name__ == "__main__":
    main()
