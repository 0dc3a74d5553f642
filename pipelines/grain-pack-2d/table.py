"""Summary of the grain-pack relperm runs: residual saturation, recovery, kr crossing.

The crossing (kr_w = kr_nw) is relperm.json's `kr_crossing`, on the wetting phase's
saturation and on the invading (displacing) phase's, which is the axis the
drainage/imbibition paper draws."""
import json, os, sys

out = sys.argv[1]
print("| run | g | steps | t | S_w end | residual (displaced) | recovery | breakthrough t "
      "| kr crossing S_w | kr crossing S_invading | converged |")
print("|---|---|---|---|---|---|---|---|---|---|---|")
for name in ["drain", "imb", "drain2g"]:
    path = os.path.join(out, name, "relperm.json")
    if not os.path.exists(path):
        print(f"| {name} | (no relperm.json: not run, or stopped; see its relperm.csv) |")
        continue
    d = json.load(open(path))
    bt, c = d["breakthrough_time_s"], d.get("kr_crossing")
    fmt = lambda x: "-" if x is None else f"{x:.3f}"
    print(f"| {name} | {d['body_acceleration_m_per_s2']:.4f} | {d['steps']} | {d['simulated_time_s']:.1f} | "
          f"{d['final_saturation_wetting']:.4f} | {d['residual_saturation']:.4f} | {d['recovery_factor']:.4f} | "
          f"{fmt(bt)} | {fmt(c and c['saturation_wetting'])} | {fmt(c and c['saturation_invading'])} | "
          f"{d['converged']} |")
