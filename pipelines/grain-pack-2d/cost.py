"""Two-phase step cost against single phase on the 2D grain pack
(docs/performance.md, *Two-phase step cost*).

Runs `porekit relperm` (drainage) and `porekit flow` on the same scene for the same number of
steps, interleaved REPS times, and prints the medians of the summed `step_wall_s` and
their ratio. Usage: cost.py PK PACK OUT THREADS STEPS REPS K G FLUIDS...
"""
import json, os, statistics, subprocess, sys

pk, pack, out, threads, steps, reps, k, g = sys.argv[1:9]
fluids = sys.argv[9:]
two, one, parts2, parts1 = [], [], [], []
quiet = dict(stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True)
for r in range(int(reps)):
    rp = os.path.join(out, f"cost-relperm-{r}")
    fl = os.path.join(out, f"cost-flow-{r}")
    subprocess.run([pk, "--threads", threads, "relperm", pack, *fluids, "--permeability", k,
                    "--acceleration", g, "--process", "drainage", "--max-steps", steps,
                    "-o", rp, "--force"], **quiet)
    # The single-phase run: the wetting fluid alone at the same drive.
    subprocess.run([pk, "--threads", threads, "flow", pack, "--solver", "lagrangian", "--density", "1", "--viscosity", "1",
                    "--acceleration", g, "--max-steps", steps, "-o", fl, "--force"], **quiet)
    s2 = json.load(open(os.path.join(rp, "relperm.json")))["step_wall_s"]
    s1 = json.load(open(os.path.join(fl, "flow.json")))["step_wall_s"]
    two.append(sum(s2.values()))
    one.append(sum(s1.values()))
    parts2.append(s2)
    parts1.append(s1)
m2, m1 = statistics.median(two), statistics.median(one)
print(f"{steps} steps, {threads} thread(s), {reps} interleaved runs each (seconds in steps)")
print(f"two-phase {m2:.3f} s  single-phase {m1:.3f} s  ratio of medians {m2 / m1:.3f}")
print("run ratios", " ".join(f"{a / b:.3f}" for a, b in zip(two, one)))
for part in parts2[0]:
    a = statistics.median(p[part] for p in parts2)
    b = statistics.median(p.get(part, 0.0) for p in parts1)
    print(f"  {part:12s} two-phase {a:.3f} s  single-phase {b:.3f} s")
