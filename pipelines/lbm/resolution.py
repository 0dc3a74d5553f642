#!/usr/bin/env python3
"""porekit's permeability of one image against its resolution, beside the LBM refined over
the same voxels (split voxels: the staircase; and onto the smoothed surface porekit's
particles see, `lbm.py --surface smooth`).

porekit is meshed with `--particles-per-voxel K` for each K of --ppv (linear refinement
R = K^(1/D)) and solved with its defaults; the LBM columns are read from the refinement runs
of `make refine` and `make refine-smooth` (OUT/lbm/NAME_rR.json, NAME_smooth_rR.json), '-'
where a level was not run.

    python resolution.py --image out/images/disks2d.npy --ppv 1,4,9,16 --porekit PK [--threads 2]
        [--ratios 1.0,1.3]
--ratios adds runs at one particle per voxel with each `--smoothing-ratio` (h / spacing).
Writes OUT/resolution-NAME.json and OUT/resolution-NAME.md.
"""
import argparse
import json
import os

from compare import VOXEL, mesh_command, sh


def lbm_k(out, name, r):
    path = os.path.join(out, "lbm", f"{name}_r{r}.json")
    return json.load(open(path))["k_voxel2"] if os.path.exists(path) else None


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--image", required=True, help=".npy image with its .json beside it (images.py)")
    p.add_argument("--ppv", default="1,4,9", help="particles per voxel, comma separated")
    p.add_argument("--porekit", required=True)
    p.add_argument("--ratios", default="", help="smoothing ratios h/dx to run at one particle per voxel")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--out", default="out")
    a = p.parse_args()
    name = os.path.splitext(os.path.basename(a.image))[0]
    meta = json.load(open(os.path.splitext(a.image)[0] + ".json"))
    dim = len(meta["dims"])
    work = os.path.join(a.out, "resolution", name)
    os.makedirs(work, exist_ok=True)
    runs = [(int(s), None) for s in a.ppv.split(",") if s]
    runs += [(1, float(s)) for s in a.ratios.split(",") if s]
    rows = []
    for k, ratio_h in runs:
        r = round(k ** (1.0 / dim))
        if r ** dim != k:
            raise SystemExit(f"--ppv {k} is not a {dim}-th power")
        tag = f"ppv{k}" if ratio_h is None else f"h{ratio_h:g}"
        d = os.path.join(work, tag)
        log = os.path.join(work, f"{tag}.log")
        if os.path.exists(log):
            os.remove(log)
        scene = os.path.join(work, f"{tag}.h5")
        extra = ["--particles-per-voxel", str(k), "--force"]
        if ratio_h is not None:
            extra += ["--smoothing-ratio", str(ratio_h)]
        mesh = mesh_command(a.porekit, os.path.dirname(a.image), meta, scene, a.threads, extra)
        flow = [a.porekit, "flow", scene, "-o", d, "--axis", "x", "--threads", str(a.threads), "--force"]
        for cmd in (mesh, flow):
            rc, _, _ = sh(cmd, log)
            if rc != 0:
                raise SystemExit(f"{' '.join(cmd)} failed (rc {rc}); see {log}")
        j = json.load(open(os.path.join(d, "flow.json")))
        row = {"particles_per_voxel": k, "refine": r, "smoothing_ratio": ratio_h,
               "fluid_particles": j["particles_fluid"],
               "k_porekit": j["permeability_m2"] / VOXEL ** 2, "iterations": j["iterations"],
               "wall_seconds": j["wall_s"], "k_lbm_staircase": lbm_k(a.out, name, r),
               "k_lbm_smooth": lbm_k(a.out, f"{name}_smooth", r)}
        rows.append(row)
        print(json.dumps(row), flush=True)
    json.dump({"image": name, "rows": rows}, open(os.path.join(a.out, f"resolution-{name}.json"), "w"), indent=1)

    def f(x, spec=".4f"):
        return "–" if x is None else format(x, spec)

    def ratio(a_, b_):
        return "–" if a_ is None or b_ is None else f"{a_ / b_:.3f}"

    lines = [f"# porekit against resolution: {name} (porekit defaults, {a.threads} threads)", "",
             "| particles per voxel | R | h / dx | fluid particles | k porekit | iterations | porekit s "
             "| k LBM staircase | k LBM smooth | porekit / LBM smooth |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        h = "default" if r["smoothing_ratio"] is None else f"{r['smoothing_ratio']:g}"
        lines.append(f"| {r['particles_per_voxel']} | {r['refine']} | {h} | {r['fluid_particles']} | "
                     f"{f(r['k_porekit'])} | {r['iterations']} | {r['wall_seconds']:.1f} | "
                     f"{f(r['k_lbm_staircase'])} | {f(r['k_lbm_smooth'])} | "
                     f"{ratio(r['k_porekit'], r['k_lbm_smooth'])} |")
    lines += ["", "k in voxel^2. LBM levels from `make refine` (staircase) and `make refine-smooth` "
              "(smoothed surface); '–' where not run."]
    open(os.path.join(a.out, f"resolution-{name}.md"), "w").write("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
