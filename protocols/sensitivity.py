"""Sensitivity checks behind numbers quoted in the README: regularisation widths at a
redeposition point, the 160 Pa regrowth under parameter variants, and discrete forms of the
terminus criterion.

What it computes
----------------
1. Glass at N = 1000 Pa, the u_L staircase 0.05, 0.25, 1, 2 m/s up and 1, 0.25, 0.1, 0.05 m/s
   down (10 s ramps, transient.staircase, 24 cells): M_s on the redeposition levels (0.1 and
   0.05 m/s) against the steady solver's quasi-static sequence, for the wall smoothing width
   eps_slip = 5e-5, 5e-6 (default), 5e-7 m/s and the bulk width eps_shear = 0.05 (default),
   0.02, 0.01 1/s.
2. Glass at 160 Pa, quasi-static history from rest up to 5 m/s (transient.partial, 24
   cells): M_s/M_T at 1–5 m/s for the paper's parameters and for variants of the interface
   specularity phi_prime_i and of the upper plate's e_w and phi_prime.
3. Terminus of complete shearing at nu_mean = 0.522 (glass) on 11 … 161 cells, for three
   discrete criteria of du/dy = 0 at the lower plate: the wall gradient the solver uses, the
   two-point gradient of the last interior face, and that face gradient extrapolated linearly
   to the wall.

Run time about 2 minutes on 2 cores. Prints tables; writes outputs/sensitivity.txt.

Usage: ``python3 protocols/sensitivity.py [--part redeposition|regrowth|terminus|all]``
"""

import argparse
import math
from pathlib import Path

import numpy as np
from scipy.optimize import brentq

from transient import partial, steady
from transient.model import Physics
from transient.params import material
from transient.staircase import run_staircase

# parameters -------------------------------------------------------------------------
UP, DOWN = [0.05, 0.25, 1.0, 2.0], [1.0, 0.25, 0.1, 0.05]      # m/s, staircase at 1000 Pa
WIDTHS = [("eps_slip", 5e-5), ("eps_slip", 5e-6), ("eps_slip", 5e-7),
          ("eps_shear", 0.05), ("eps_shear", 0.02), ("eps_shear", 0.01)]
REGROWTH = {"paper's parameters": {}, "phi_prime_i = 0.2": {"phi_prime_i": 0.2},
            "phi_prime_i = 1": {"phi_prime_i": 1.0}, "upper e_w = 0.8": {"e_w": 0.8},
            "upper phi_prime = 0.3": {"phi_prime": 0.3}}
REGROWTH_SPEEDS = (1.0, 2.0, 3.0, 4.0, 5.0)                    # m/s
TERMINUS_CELLS = (11, 21, 41, 81, 161)
CELLS = 24


def redeposition(log):
    mat = material("glass")
    qs = partial.history(mat, 1000.0, UP, DOWN, points=CELLS)
    log("1. 1000 Pa redeposition branch: (M_s - M_s,qs)/M_s,qs at 0.1 and 0.05 m/s")
    for name, value in WIDTHS:
        ph = Physics(**{name: value})
        res = run_staircase(mat, uL_levels=UP + DOWN, N_levels=[1000.0] * 8, points=CELLS, ramp=10.0, physics=ph)
        dev = [(lev.M_s - q["M_s"]) / q["M_s"] for lev, q in zip(res.levels[-2:], qs[-2:])]
        log(f"   {name} = {value:g}: {dev[0]:+.3%} (0.1 m/s), {dev[1]:+.3%} (0.05 m/s), "
            f"all settled: {all(l.settled for l in res.levels)}")


def regrowth(log):
    log("2. 160 Pa, M_s/M_T from rest at u_L = " + ", ".join(f"{u:g}" for u in REGROWTH_SPEEDS) + " m/s")
    for name, kw in REGROWTH.items():
        rows = partial.history(material("glass", **kw), 160.0, partial.ladder(0.05, 5.0, 8), [], points=CELLS)
        u = np.array([r["u_L"] for r in rows])
        got = [rows[int(np.argmin(abs(u - v)))]["M_s_over_M_T"] for v in REGROWTH_SPEEDS]
        log(f"   {name:22s} " + "  ".join(f"{g:.4f}" for g in got))


def _criterion(r, kind):
    if kind == "wall gradient":
        return r.wall["dudy_bottom"]
    u, y = r.u, r.y
    g1 = (u[-2] - u[-1]) / (y[-2] - y[-1])
    if kind == "last face":
        return g1
    g2 = (u[-3] - u[-2]) / (y[-3] - y[-2])
    y1, y2 = 0.5 * (y[-2] + y[-1]), 0.5 * (y[-3] + y[-2])
    return g1 - (g1 - g2) / (y1 - y2) * y1  # extrapolated to the wall, y = 0


def terminus(log):
    mat = material("glass")
    H = mat.M_T / (mat.rho_p * 0.522)
    log("3. terminus u_L/sqrt(gd) at nu_mean = 0.522 (glass) by criterion")
    for K in TERMINUS_CELLS:
        vals = []
        for kind in ("wall gradient", "last face", "extrapolated face"):
            last = [None]

            def F(uL):
                r = steady.solve_layer(mat, uL, M=mat.M_T, H=H, points=K, guess=last[0])
                last[0] = r
                return _criterion(r, kind)
            try:
                vals.append(brentq(F, 5.0 * mat.sqrt_gd, 6.6 * mat.sqrt_gd, xtol=1e-9) / mat.sqrt_gd)
            except (ValueError, steady.NoSolution):
                vals.append(math.nan)  # no sign change in the bracket
        log(f"   K = {K:3d}: wall gradient {vals[0]:.4f}, last face {vals[1]:.4f}, extrapolated {vals[2]:.4f}")


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--part", choices=("redeposition", "regrowth", "terminus", "all"), default="all")
    p.add_argument("--out", default="outputs", help="output directory")
    a = p.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    lines = []

    def log(s):
        print(s, flush=True)
        lines.append(s)

    for name, fn in (("redeposition", redeposition), ("regrowth", regrowth), ("terminus", terminus)):
        if a.part in (name, "all"):
            fn(log)
    (out / "sensitivity.txt").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
