#!/usr/bin/env python3
"""porekit vs lattice-Boltzmann (lbm.py) permeability on the generated images, alternating.

For each image: porekit (mesh + flow, under `timeout`), then the LBM (lbm.py in a subprocess).
Writes OUT/compare.json, OUT/compare.md and OUT/time_vs_error.png.

    python compare.py --images blobs64,spheres64,disks2d [--porekit-flags "--solver steady"]
                      [--reuse-lbm] [--timeout 600] [--threads 2]

porekit reads the image's NAME.raw (u8, 0 = pore, nonzero = solid, x fastest) with
--dims/--dtype u8; this is the same voxel set as NAME.npy (True = pore) that the LBM reads.
porekit runs as a frozen copy of target/release/porekit (OUT/porekit-bin), because others
rebuild target/ while this runs.

k_LBM_refined comes from OUT/lbm/refine-NAME.json (written by `refine.py`), where the
refinement study was run on NAME itself.
"""
import argparse
import datetime
import json
import os
import shlex
import shutil
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.abspath(os.path.join(HERE, "..", ".."))


def sh(cmd, log, timeout=None):
    """Run cmd (list), append its output to log; returns (rc, elapsed, timed_out)."""
    t0 = time.perf_counter()
    with open(log, "a") as fh:
        fh.write("$ " + " ".join(shlex.quote(c) for c in cmd) + "\n")
        fh.flush()
        try:
            rc = subprocess.run(cmd, stdout=fh, stderr=subprocess.STDOUT, timeout=timeout).returncode
            to = False
        except subprocess.TimeoutExpired:
            rc, to = None, True
    el = time.perf_counter() - t0
    return rc, el, to


VOXEL = 1e-6  # --voxel-size given to porekit mesh (m)


def last_logged_k(log):
    """Last `k = X m^2` progress value in a porekit log, in voxel^2 (None if there is none)."""
    import re
    k = None
    for ln in open(log, errors="replace"):
        m = re.search(r"k = ([0-9.eE+-]+) m\^2", ln)
        if m:
            try:
                k = float(m.group(1)) / VOXEL ** 2
            except ValueError:
                pass
    return k


def mesh_command(pk, img_dir, meta, scene, threads, extra=()):
    """`porekit mesh` of an image of images.py (its NAME.raw, periodic, no buffers)."""
    return [pk, "mesh", "--image", os.path.join(img_dir, meta["raw"]), "--dims", meta["raw_dims"],
            "--dtype", "u8", "--voxel-size", str(VOXEL), "--lateral", "periodic", "--buffer", "0",
            "--threads", str(threads), "-o", scene, *extra]


def run_porekit(pk, name, img_dir, out, threads, flags, timeout):
    meta = json.load(open(os.path.join(img_dir, name + ".json")))
    d = os.path.join(out, "porekit", name)
    if os.path.isdir(d):
        shutil.rmtree(d)
    os.makedirs(d)
    log = os.path.join(d, "porekit.log")
    scene = os.path.join(d, "scene.h5")
    mesh = mesh_command(pk, img_dir, meta, scene, threads)
    rc, t_mesh, to = sh(["timeout", str(timeout)] + mesh, log)
    res = {"mesh_command": " ".join(mesh), "mesh_seconds": t_mesh, "mesh_rc": rc}
    if rc != 0:
        res["status"] = "mesh timeout" if rc == 124 else f"mesh failed (rc {rc})"
        return res
    # porekit's own default tolerance unless --porekit-flags sets one: what a user gets.
    flow = [pk, "flow", scene, "-o", os.path.join(d, "flow"), "--axis", "x",
            "--threads", str(threads)] + shlex.split(flags)
    rc, t_flow, _ = sh(["timeout", str(timeout)] + flow, log)
    res.update({"flow_command": " ".join(flow), "flow_elapsed_seconds": t_flow, "flow_rc": rc,
                "timeout_seconds": timeout})
    if rc == 124:
        res["status"] = f"timeout ({timeout} s)"
        res["k_last_logged_voxel2"] = last_logged_k(log)
        return res
    fj = os.path.join(d, "flow", "flow.json")
    if rc != 0 or not os.path.exists(fj):
        res["status"] = f"flow failed (rc {rc})"
        errs = [ln.strip() for ln in open(log) if ln.startswith("error")]
        if errs:
            res["error"] = errs[-1]
        res["k_last_logged_voxel2"] = last_logged_k(log)
        return res
    j = json.load(open(fj))
    r = j
    if "permeability_reduced" not in j and isinstance(j.get("runs"), list) and j["runs"]:
        r = j["runs"][0]
    res["status"] = "ok"
    for key in ("permeability_reduced", "wall_s", "converged", "solver", "iterations", "residual",
                "steps", "porosity", "permeability_m2"):
        if key in r:
            res[key] = r[key]
        elif key in j:
            res[key] = j[key]
    if "wall_s" in res:  # this script's rows name porekit's and LBM's wall time alike
        res["wall_seconds"] = res.pop("wall_s")
    res["k_voxel2"] = res.get("permeability_reduced")
    return res


def run_lbm(name, img_dir, out, threads, reuse):
    path = os.path.join(out, "lbm", f"{name}_r1.json")
    if reuse and os.path.exists(path):
        r = json.load(open(path))
        r["reused"] = True
        return r
    os.makedirs(os.path.dirname(path), exist_ok=True)
    log = os.path.join(out, "lbm", f"{name}_r1.log")
    if os.path.exists(log):
        os.remove(log)
    cmd = [sys.executable, os.path.join(HERE, "lbm.py"), os.path.join(img_dir, name + ".npy"), "--threads",
           str(threads), "--json", path, "--quiet"]
    rc, el, _ = sh(cmd, log)
    if rc != 0 or not os.path.exists(path):
        return {"status": f"failed (rc {rc})", "elapsed_seconds": el}
    r = json.load(open(path))
    r["elapsed_seconds"] = el
    r["reused"] = False
    return r


def fmt(x, spec=".4g"):
    if x is None:
        return "–"
    if isinstance(x, str):
        return x
    return format(x, spec)


def write_md(rows, path, header):
    lines = [header, "",
             "| image | size | porosity | k_LBM (R=1) | k_LBM refined | k_porekit | porekit vs LBM R=1 | "
             "porekit vs LBM refined | LBM wall s | porekit flow wall s | LBM / porekit time | porekit status |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lb, pk = r["lbm"], r["porekit"]
        lines.append("| " + " | ".join([
            r["image"], "x".join(str(s) for s in r["dims"]), fmt(r["porosity"], ".4f"),
            fmt(lb.get("k_voxel2")), fmt(r.get("k_lbm_refined")), fmt(pk.get("k_voxel2")),
            fmt(r.get("diff_vs_lbm"), "+.2%"), fmt(r.get("diff_vs_refined"), "+.2%"),
            fmt(lb.get("wall_seconds"), ".1f"), fmt(pk.get("wall_seconds"), ".1f"),
            fmt(r.get("speed_ratio"), ".2f"),
            pk.get("status", "–") + ("" if pk.get("converged", True) else " (not converged)")
            + (f"; last logged k {pk['k_last_logged_voxel2']:.4g}" if pk.get("k_last_logged_voxel2") else "")]) + " |")
    lines.append("")
    lines.append("k in voxel^2 (porekit: `permeability_reduced`, one particle per voxel). Differences are "
                 "(k_porekit - k_LBM) / k_LBM. LBM wall = kernel generation + set-up + time loop; porekit flow "
                 "wall = `flow.json` `wall_s` (solver set-up + loop; mesh not included).")
    with open(path, "w") as fh:
        fh.write("\n".join(lines) + "\n")


def plot(rows, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    markers = "osD^v<>ph"
    for i, r in enumerate(rows):
        m = markers[i % len(markers)]
        ref = r.get("k_lbm_refined")
        kp = r["porekit"].get("k_voxel2")
        tp = r["porekit"].get("wall_seconds")
        if ref is None:
            ref_label = "LBM R=1"
            ref = r["lbm"].get("k_voxel2")
            if kp is not None and ref:
                ax.scatter([tp], [abs(kp / ref - 1)], marker=m, facecolors="none", edgecolors="C0",
                           label=f"porekit {r['image']} (vs {ref_label})")
            continue
        if kp is not None:
            ax.scatter([tp], [abs(kp / ref - 1)], marker=m, color="C0", label=f"porekit {r['image']}")
        for lv in r.get("lbm_levels", []):
            ax.scatter([lv["wall_seconds"]], [abs(lv["k_voxel2"] / ref - 1)], marker=m, color="C1",
                       label=f"LBM {r['image']}" if lv["refine"] == 1 else None)
            ax.annotate(f"R={lv['refine']}", (lv["wall_seconds"], abs(lv["k_voxel2"] / ref - 1)),
                        textcoords="offset points", xytext=(4, 4), fontsize=7)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("wall time (s)")
    ax.set_ylabel("|k / k_ref - 1|  (k_ref: extrapolated LBM)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=130)


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--images", default="blobs64,spheres64,disks2d")
    p.add_argument("--images-dir", default=os.path.join(HERE, "out", "images"))
    p.add_argument("--out", default=os.path.join(HERE, "out"))
    p.add_argument("--porekit", default=os.path.join(ROOT, "target", "release", "porekit"))
    p.add_argument("--porekit-flags", default="", help="appended to `porekit flow` (e.g. --solver steady)")
    p.add_argument("--threads", type=int, default=2, help="porekit --threads")
    p.add_argument("--lbm-threads", type=int, default=1, help="lbm.py --threads (1 = OpenMP off)")
    p.add_argument("--timeout", type=int, default=600, help="cap (s) on each porekit command")
    p.add_argument("--reuse-lbm", action="store_true", help="use OUT/lbm/NAME_r1.json where present")
    p.add_argument("--skip-porekit", action="store_true")
    p.add_argument("--skip-lbm", action="store_true", help="implies --reuse-lbm")
    a = p.parse_args()
    os.makedirs(a.out, exist_ok=True)
    pk = os.path.join(a.out, "porekit-bin")
    if not a.skip_porekit:
        shutil.copy2(a.porekit, pk)
    rows = []
    for name in [s for s in a.images.split(",") if s]:
        meta = json.load(open(os.path.join(a.images_dir, name + ".json")))
        print(f"== {name} {meta['dims']} porosity {meta['porosity']:.4f}", flush=True)
        if a.skip_porekit:
            pres = {"status": "skipped"}
        else:
            pres = run_porekit(pk, name, a.images_dir, a.out, a.threads, a.porekit_flags, a.timeout)
        print(f"   porekit: {pres.get('status')} k = {pres.get('k_voxel2')} "
              f"wall {pres.get('wall_seconds')} s", flush=True)
        lres = run_lbm(name, a.images_dir, a.out, a.lbm_threads, a.reuse_lbm or a.skip_lbm)
        print(f"   LBM: k = {lres.get('k_voxel2')} steps {lres.get('steps')} wall {lres.get('wall_seconds')} s",
              flush=True)
        row = {"image": name, "dims": meta["dims"], "porosity": meta["porosity"], "porekit": pres, "lbm": lres}
        rf = os.path.join(a.out, "lbm", f"refine-{name}.json")
        if os.path.exists(rf):
            ref = json.load(open(rf))
            row["k_lbm_refined"] = ref.get("k_extrapolated")
            row["refine_method"] = ref.get("method")
            row["lbm_levels"] = ref.get("levels", [])
        kp, kl, kr = pres.get("k_voxel2"), lres.get("k_voxel2"), row.get("k_lbm_refined")
        if kp is not None and kl:
            row["diff_vs_lbm"] = kp / kl - 1
        if kp is not None and kr:
            row["diff_vs_refined"] = kp / kr - 1
        if pres.get("wall_seconds") and lres.get("wall_seconds"):
            row["speed_ratio"] = lres["wall_seconds"] / pres["wall_seconds"]
        rows.append(row)
    info = {"date": datetime.datetime.now().isoformat(timespec="seconds"), "command": " ".join(sys.argv),
            "porekit_flags": a.porekit_flags, "porekit_threads": a.threads, "lbm_threads": a.lbm_threads,
            "timeout_s": a.timeout, "load_average_end": os.getloadavg()}
    if not a.skip_porekit:
        import hashlib
        info["porekit_binary"] = a.porekit
        info["porekit_binary_mtime"] = datetime.datetime.fromtimestamp(os.path.getmtime(a.porekit)).isoformat(
            timespec="seconds")
        info["porekit_binary_sha256"] = hashlib.sha256(open(pk, "rb").read()).hexdigest()[:16]
    try:
        info["repo_head_commit"] = subprocess.run(["git", "-C", ROOT, "rev-parse", "--short", "HEAD"],
                                                capture_output=True, text=True).stdout.strip()
    except OSError:
        pass
    json.dump({"info": info, "rows": rows}, open(os.path.join(a.out, "compare.json"), "w"), indent=1)
    header = (f"# porekit vs LBM ({info['date']}, porekit flags `{a.porekit_flags}`, porekit threads {a.threads}, "
              f"LBM threads {a.lbm_threads})")
    write_md(rows, os.path.join(a.out, "compare.md"), header)
    plot(rows, os.path.join(a.out, "time_vs_error.png"))
    print(open(os.path.join(a.out, "compare.md")).read())


if __name__ == "__main__":
    main()
