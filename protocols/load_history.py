"""Response of an overconsolidated glass sample to a cycled normal load at fixed lower-plate speed.

Simulates glass beads (table 2, nu1 = 0.58) from rest with u_L brought in slow steps to a
fixed speed, then the load N stepped 160 -> 500 -> 1000 -> 500 -> 160 Pa (each step a 10 s
ramp, then held to steady state). Shows the layer response M_s(t), Δ(t), S(t) and H(t): more load
compacts the sample, lets the shear layer grow into stronger material or redeposit.
Runs in about a minute. Writes outputs/load_history.nc and outputs/load_history.png.
"""

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import xarray as xr

from transient.physics.params import material
from transient.experiments.staircase import run_staircase

# parameters -------------------------------------------------------------------------
U_L = 1.0                                  # m/s, held
LOADS = [160.0, 500.0, 1000.0, 500.0, 160.0]  # Pa
POINTS = 24
RAMP = 10.0                                # s per change: slow, so each level is near quasi-static
SPIN_UP = [0.05, 0.25]                     # m/s: levels at LOADS[0] before U_L is reached


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--uL", type=float, default=U_L, help="lower-plate speed, m/s")
    p.add_argument("--out", default="outputs", help="output directory")
    a = p.parse_args()
    mat = material("glass")
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    uL = SPIN_UP + [a.uL] * len(LOADS)
    loads = [LOADS[0]] * len(SPIN_UP) + LOADS
    res = run_staircase(mat, uL_levels=uL, N_levels=loads, points=POINTS, ramp=RAMP,
                        progress=lambda l: print(f"N = {l.N:6.0f} Pa: M_s/M_T = {l.M_s / mat.M_T:.4f}, "
                                                 f"S/N = {l.S / l.N:.4f}, H/d = {l.H / mat.d:.4f}, settled = {l.settled}"))
    s = {k: np.asarray(v) for k, v in res.series.items()}
    ds = xr.Dataset({
        "M_s": ("time", s["M_s"], {"units": "kg m-2", "long_name": "shear-layer mass (seed included)"}),
        "S": ("time", s["S"], {"units": "Pa", "long_name": "shear stress"}),
        "N": ("time", s["N"], {"units": "Pa", "long_name": "normal load"}),
        "H": ("time", s["H"], {"units": "m", "long_name": "sample height"}),
        "Delta": ("time", s["Delta"], {"units": "m", "long_name": "shear-layer thickness"}),
    }, coords={"time": ("time", s["t"], {"units": "s", "long_name": "time"})},
        attrs={"u_L": a.uL, "material": "glass", "points": POINTS})
    ds.to_netcdf(out / "load_history.nc", engine="netcdf4")
    fig, ax = plt.subplots(4, 1, figsize=(8, 10), sharex=True, constrained_layout=True)
    ax[0].plot(s["t"], s["N"], "k"); ax[0].set_ylabel(r"$N$ (Pa)")
    ax[1].plot(s["t"], s["M_s"] / mat.M_T, "C0"); ax[1].set_ylabel(r"$M_s/M_T$")
    ax[2].plot(s["t"], s["S"] / s["N"], "C1"); ax[2].set_ylabel(r"$S/N$")
    ax[3].plot(s["t"], s["H"] / mat.d, "C2"); ax[3].set_ylabel(r"$H/d$")
    ax[3].set_xlabel(r"$t$ (s)")
    for x in ax:
        x.grid(alpha=0.3)
    ax[0].set_title(f"glass, u_L = {a.uL} m/s, load cycled")
    fig.savefig(out / "load_history.png", dpi=110)
    print(f"wrote {out / 'load_history.nc'} and .png")


if __name__ == "__main__":
    main()
