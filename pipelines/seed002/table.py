"""Summary of the seed-002 relperm runs: residual saturation, recovery, kr crossing."""
import csv, json, os, sys

out = sys.argv[1]
print("| run | g | steps | t | S_w end | residual (displaced) | recovery | breakthrough t | kr crossing S_w | converged |")
print("|---|---|---|---|---|---|---|---|---|---|")
for name in ["drain", "imb", "drain2g"]:
    path = os.path.join(out, name, "relperm.json")
    if not os.path.exists(path):
        continue
    d = json.load(open(path))
    rows = list(csv.DictReader(open(os.path.join(out, name, "relperm.csv"))))
    cross = None
    for a, b in zip(rows, rows[1:]):
        da = float(a["kr_wetting"]) - float(a["kr_nonwetting"])
        db = float(b["kr_wetting"]) - float(b["kr_nonwetting"])
        if da * db < 0:
            cross = float(b["saturation_wetting"])
    bt = d["breakthrough_time"]
    print(f"| {name} | {d['body_acceleration_m_s2']:.4f} | {d['steps']} | {d['simulated_time']:.1f} | "
          f"{d['final_saturation_wetting']:.4f} | {d['residual_saturation']:.4f} | {d['recovery_factor']:.4f} | "
          f"{'-' if bt is None else f'{bt:.1f}'} | {'-' if cross is None else f'{cross:.3f}'} | {d['converged']} |")
