"""When porekit can make one sweep per step instead of two: a one-mode linear stability check.

A Fourier mode of wavenumber k in weakly compressible flow at rest:
    dn/dt = -i k n0 u,     du/dt = -i k (c^2 / n0) n - nu k^2 u.
Two kick-drift-kick integrators, with the time step porekit uses,
dt = min(0.25 h / c, 0.125 h^2 / nu) = (h / c) min(0.25, 0.125 Re_h), Re_h = c h / nu:
  * porekit: the density is advanced with the half-kicked velocity before the pressure is
    evaluated (two sweeps per step: continuity, then momentum);
  * lagged (as LAMMPS' fix sph): density and velocity are both half-kicked with the rates of
    the last force evaluation, so one sweep computes both.
Prints the largest growth factor per step over k h in (0, 3] for each Re_h. The lagged scheme
holds up to Re_h of about 4 here; porekit takes it up to Re_h = 2.5 (solvers::flow::Sweeps;
measured on SPH itself in tests/flow_stability.rs: stable to 6, failing at 10).
Usage: python3 lag_stability.py
"""
import math


def growth(scheme, w, d, steps=4000):
    """Geometric-mean growth of sqrt(n^2 + u^2) per step over the second half of the run."""
    # nondimensional: w = c k dt, d = nu k^2 dt; n0 = c = 1, so n^2 + u^2 is the energy
    n, u = 1.0 + 0j, 0.0 + 0j
    a = -1j * w * n  # acceleration * dt
    r = 0.0 + 0j     # density rate * dt
    log_growth = 0.0
    for step in range(steps):
        uh = u + 0.5 * a
        if scheme == "porekit":
            n = n - 1j * w * uh
            a = -1j * w * n - d * uh
        else:
            nh = n + 0.5 * r
            a = -1j * w * nh - d * uh
            r = -1j * w * uh
            n = nh + 0.5 * r
        u = uh + 0.5 * a
        norm = (abs(n) ** 2 + abs(u) ** 2) ** 0.5
        if step >= steps // 2:
            log_growth += math.log(norm)
        n, u, a, r = n / norm, u / norm, a / norm, r / norm
    return math.exp(log_growth / (steps - steps // 2))


def main():
    print("Re_h = c h / nu | largest growth per step, porekit | lagged density")
    for re_h in [0.15, 0.5, 1, 2, 4, 6, 10, 30, 100]:
        f = min(0.25, 0.125 * re_h)
        worst = {"porekit": 0.0, "lagged": 0.0}
        for i in range(1, 61):
            kh = 3.0 * i / 60
            w, d = kh * f, kh * kh * f / re_h
            for s in worst:
                worst[s] = max(worst[s], growth(s, w, d))
        print(f"{re_h:6.2f} | {worst['porekit']:.4f} | {worst['lagged']:.4f}")


main()
