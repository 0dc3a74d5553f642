"""Run examples/throughput over particle counts 1e4..1e6 in 2D and 3D; write a CSV and a table.

Usage: run.py THROUGHPUT_BINARY OUT.csv
"""
import csv
import re
import subprocess
import sys

# (dim, length, aperture, steps): 2D slits L x A, 3D slabs L x A x L, spacing 1; about
# 1e4, 1e5, 1e6 fluid particles; steps chosen for a few seconds each.
CASES = [
    (2, 100, 100, 2000), (2, 316, 316, 200), (2, 1000, 1000, 20),
    (3, 22, 20, 300), (3, 50, 40, 30), (3, 100, 100, 6),
]
# Slow flow (the lists are built at the start only, as in a steady Stokes run) at one pore
# Reynolds number for all sizes (g ~ 1/A^3), so every case runs the same step (one sweep:
# the sound speed stays at 2 nu / h, cell Reynolds number 2).
G_SMALLEST = 1e-6


def main():
    binary, out = sys.argv[1], sys.argv[2]
    rows = []
    for dim, length, aperture, steps in CASES:
        smallest = min(a for d, _, a, _ in CASES if d == dim)
        g = G_SMALLEST * (smallest / aperture) ** 3
        text = subprocess.run(
            [binary, str(dim), str(length), str(aperture), str(steps), f"{g:.6e}"],
            check=True, capture_output=True, text=True).stdout
        m = re.search(r"fluid (\d+) wall (\d+) steps (\d+) builds (\d+) seconds ([\d.]+)", text)
        fluid, wall, steps, builds, seconds = (int(m[1]), int(m[2]), int(m[3]), int(m[4]), float(m[5]))
        row = dict(dim=dim, fluid=fluid, wall=wall, steps=steps, neighbor_builds=builds,
                   seconds=seconds, ns_per_particle_step=1e9 * seconds / (fluid * steps),
                   fluid_particle_steps_per_s=fluid * steps / seconds)
        rows.append(row)
        print(f"{dim}D fluid {fluid:>8} wall {wall:>6} steps {steps:>5} builds {builds} "
              f"{seconds:7.2f} s  {row['ns_per_particle_step']:7.1f} ns/particle-step", flush=True)
    with open(out, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    for dim in (2, 3):
        r = [x for x in rows if x["dim"] == dim]
        print(f"{dim}D: cost per particle-step at the largest N / at the smallest N = "
              f"{r[-1]['ns_per_particle_step'] / r[0]['ns_per_particle_step']:.2f}")


main()
