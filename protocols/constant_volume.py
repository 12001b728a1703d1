"""Constant-volume (Savage & Sayed) cell from the transient: depth held, N computed (figure 3).

Simulates glass beads (table 2, and the Fr/100 variant) in complete shearing at fixed mean
solids fraction ν̄ = 0.522 and 0.507: for several lower-plate speeds above each terminus the
sample is started from rest, the plate brought to speed in 0.2 s, and the run continued to
steady state; N(t) is whatever keeps the height fixed. The settled N and S are plotted on
the steady solver's curves (figure 3). Runs in 1–2 minutes.

Partial shearing at constant volume (figures 10 and 11, N iterated so that H matches) needs
the locked layer in volume mode, which is not implemented yet; the steady solver's figures
3 and 4 (protocols/paper_figures.py) cover complete shearing.
Writes outputs/constant_volume.nc and outputs/constant_volume.png.
"""

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import xarray as xr

from transient import steady
from transient.params import material
from transient.run import run_scene
from transient.scene import load_scene

# parameters -------------------------------------------------------------------------
NU_MEAN = [0.522, 0.507]
SPEEDS = [7.0, 10.0, 15.0, 20.0]       # u_L / sqrt(g d)
PRESETS = ["glass", "glass-fr100"]
POINTS = 16


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--out", default="outputs", help="output directory")
    a = p.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(1, 2, figsize=(12, 5), constrained_layout=True)
    rows = []
    for pi, preset in enumerate(PRESETS):
        mat = material(preset)
        for ci, nu in enumerate(NU_MEAN):
            c = f"C{ci}"
            ls = "-" if pi == 0 else "--"
            grid = np.linspace(SPEEDS[0], SPEEDS[-1], 14) * mat.sqrt_gd
            guess = None
            NN, SS = [], []
            for u in grid:
                r = steady.solve_complete(mat, float(u), nu_mean=nu, points=POINTS, guess=guess)
                guess = r
                NN.append(r.N)
                SS.append(r.S)
            ax[0].semilogy(grid / mat.sqrt_gd, NN, c=c, ls=ls, label=f"steady, {preset}, ν̄ = {nu}")
            ax[1].semilogy(grid / mat.sqrt_gd, SS, c=c, ls=ls)
            for s in SPEEDS:
                uL = s * mat.sqrt_gd
                sc = load_scene(text=f"""[material]
preset = "{preset}"
[cell]
mode = "volume"
nu_mean = {nu}
N = 1000.0
[history]
u_L = [[0.0, 0.0], [0.2, {uL}]]
[run]
points = {POINTS}
""")
                res = run_scene(sc, None, progress=False, figure=False)
                ds = res.dataset
                rows.append((preset, nu, s, float(ds.N[-1]), float(ds.S[-1]), res.status))
                print(f"{preset:12s} nu = {nu}  u_L/sqrt(gd) = {s:5.1f}: N = {float(ds.N[-1]):9.2f} Pa, "
                      f"S = {float(ds.S[-1]):9.2f} Pa  ({res.status})")
                mk = "o" if pi == 0 else "s"
                ax[0].plot([s], [float(ds.N[-1])], mk, mfc="none", mec=c)
                ax[1].plot([s], [float(ds.S[-1])], mk, mfc="none", mec=c)
    ax[0].set_ylabel(r"$N$ (Pa)")
    ax[1].set_ylabel(r"$S$ (Pa)")
    for x in ax:
        x.set_xlabel(r"$u_L/\sqrt{gd}$")
        x.grid(alpha=0.3, which="both")
    ax[0].legend(fontsize=8)
    ax[0].set_title("lines: steady solver; symbols: settled transient (volume mode)")
    fig.savefig(out / "constant_volume.png", dpi=110)
    arr = list(zip(*rows))
    xr.Dataset({
        "N": ("run", list(arr[3]), {"units": "Pa", "long_name": "settled normal load"}),
        "S": ("run", list(arr[4]), {"units": "Pa", "long_name": "settled shear stress"}),
    }, coords={"preset": ("run", list(arr[0])), "nu_mean": ("run", list(arr[1]), {"units": "1", "long_name": "mean solids fraction"}),
               "speed": ("run", list(arr[2]), {"units": "1", "long_name": "u_L/sqrt(g d)"})}).to_netcdf(out / "constant_volume.nc", engine="netcdf4")
    print(f"wrote {out / 'constant_volume.png'}")


if __name__ == "__main__":
    main()
