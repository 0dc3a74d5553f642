#!/usr/bin/env python3
"""Grid refinement of the LBM permeability of one image: every voxel split into R^D lattice
cells (R = 1, 2, 3), k reported in original voxel^2 (k_lattice / R^2), then extrapolated to
R -> infinity (the converged permeability of the voxel geometry).

Method: with h = 1/R, assume k(h) = k0 + C h^p. Three levels (1, 2, 3) fix p from
    (k1 - k2) / (k2 - k3) = (1 - 2^-p) / (2^-p - 3^-p)
(solved by bisection for p in (0.05, 8); the ratio is monotone in p), then
    k0 = k3 - (k2 - k3) * 3^-p / (2^-p - 3^-p).
Also given: two-level (R = 2, 3) Richardson values for p = 1 and p = 2.
If the differences change sign (no monotone convergence) no order is fitted and k0 is the
finest level.

    python refine.py --image out/images/blobs64c32.npy --levels 1,2,3 [--threads 1] [--out out/lbm]
Writes OUT/refine-NAME.json and OUT/NAME_rR.json for each level. With --surface smooth the
fine cells are typed by the interpolated signed distance (the surface `porekit mesh` relaxes
its particles onto) instead of split voxels; the files are then named NAME_smooth*.
"""
import argparse
import datetime
import json
import os

import lbm


def ratio(p):
    a, b = 2.0 ** -p, 3.0 ** -p
    return (1 - a) / (a - b)


def fit_order(k1, k2, k3):
    d12, d23 = k1 - k2, k2 - k3
    if d23 == 0 or d12 / d23 <= 0:
        return None
    target = d12 / d23
    lo, hi = 0.05, 8.0
    rlo, rhi = ratio(lo), ratio(hi)
    if not (min(rlo, rhi) <= target <= max(rlo, rhi)):
        return None
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if (ratio(mid) - target) * (rlo - target) > 0:
            lo, rlo = mid, ratio(mid)
        else:
            hi = mid
    return 0.5 * (lo + hi)


def extrapolate(levels, order=None):
    """levels: list of (R, k). Returns dict with the fitted order and k0. With only R = 1, 2 and
    `order` (e.g. the order observed on a crop of the same image), two-level Richardson."""
    d = {R: k for R, k in levels}
    out = {}
    if order is not None and 1 in d and 2 in d and 3 not in d:
        a = 2.0 ** -order
        out["order_assumed"] = order
        out["k_extrapolated"] = d[2] - (d[1] - d[2]) * a / (1 - a)
        out["method"] = f"two-level Richardson (R = 1, 2) with order p = {order:.3g} taken from --order"
        for p in (1, 2):
            a = 2.0 ** -p
            out[f"k_richardson_R12_p{p}"] = d[2] - (d[1] - d[2]) * a / (1 - a)
        return out
    if 2 in d and 3 in d:
        for p in (1, 2):
            a, b = 2.0 ** -p, 3.0 ** -p
            out[f"k_richardson_R23_p{p}"] = d[3] - (d[2] - d[3]) * b / (a - b)
    if all(R in d for R in (1, 2, 3)):
        p = fit_order(d[1], d[2], d[3])
        out["observed_order"] = p
        if p is not None:
            a, b = 2.0 ** -p, 3.0 ** -p
            out["k_extrapolated"] = d[3] - (d[2] - d[3]) * b / (a - b)
            out["method"] = "three-level fit k = k0 + C R^-p (R = 1, 2, 3)"
        else:
            out["k_extrapolated"] = d[max(d)]
            out["method"] = "no monotone convergence: finest level"
    elif len(d) >= 2 and 2 in d:
        out["k_extrapolated"] = 2 * d[2] - d[1] if 1 in d else d[2]
        out["method"] = "two-level, p = 1 assumed"
    return out


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--image", required=True)
    p.add_argument("--levels", default="1,2,3")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--tau", type=float, default=1.0)
    p.add_argument("--surface", choices=["staircase", "smooth"], default="staircase",
                   help="how the refined grid resolves the voxel boundary (see lbm.py --surface)")
    p.add_argument("--out", default="out/lbm")
    p.add_argument("--reuse", action="store_true", help="reuse OUT/NAME_rR.json where present")
    p.add_argument("--order", type=float, default=None,
                   help="with levels 1,2 only: extrapolate with this order (e.g. one observed on a crop)")
    p.add_argument("--order-from", default=None, help="take --order from this refine-*.json (observed_order)")
    a = p.parse_args()
    name = os.path.splitext(os.path.basename(a.image))[0]
    if a.surface == "smooth":
        name += "_smooth"
    os.makedirs(a.out, exist_ok=True)
    pore = lbm.load_pore(a.image)
    levels = []
    for R in [int(s) for s in a.levels.split(",")]:
        js = os.path.join(a.out, f"{name}_r{R}.json")
        if a.reuse and os.path.exists(js):
            r = json.load(open(js))
        else:
            print(f"{name} R={R}: lattice {tuple(s * R for s in pore.shape)}", flush=True)
            r = lbm.run(pore, tau=a.tau, threads=a.threads, refine_r=R, verbose=True, surface=a.surface)
            r["image"] = name
            json.dump(r, open(js, "w"), indent=1)
        print(f"{name} R={R}: k = {r['k_voxel2']:.6g} voxel^2, steps {r['steps']}, wall {r['wall_seconds']:.1f} s, "
              f"MLUPS {r['mlups']:.2f}", flush=True)
        levels.append(r)
    order = a.order
    if a.order_from:
        order = json.load(open(a.order_from))["observed_order"]
    ex = extrapolate([(r["refine"], r["k_voxel2"]) for r in levels], order)
    if a.order_from:
        ex["order_from"] = os.path.basename(a.order_from)
    res = {"image": name, "surface": a.surface, "date": datetime.datetime.now().isoformat(timespec="seconds"),
           "levels": [{k: r[k] for k in ("refine", "shape", "k_voxel2", "steps", "wall_seconds", "loop_seconds",
                                          "setup_seconds", "mlups", "converged", "g", "tau", "threads")}
                      for r in levels]}
    res.update(ex)
    json.dump(res, open(os.path.join(a.out, f"refine-{name}.json"), "w"), indent=1)
    print(json.dumps({k: v for k, v in res.items() if k != "levels"}, indent=1))


if __name__ == "__main__":
    main()
