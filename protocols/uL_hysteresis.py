"""Hysteresis of an overconsolidated glass sample when the lower-plate speed is raised and lowered.

Simulates glass beads (table 2, ν1 = 0.58, H0/d = 5.31) at rest under a fixed load N; the
lower-plate speed u_L is raised level by level from rest to 5 m/s and lowered back, each
level reached by a slow ramp and run to steady state (transient.staircase). The settled
M_s/M_T, S/N, Δ/d and H/d are plotted against u_L, up and down, with the steady solver's
quasi-static sequence of §3.3 (transient.partial.history) on the same axes: figure 9(a) at
160 Pa and 9(b) at 1000 Pa. The hysteresis comes out of the interface law in time.

Runs in about 1–2 minutes per load on 2 cores (``--quick``: 4 levels each way, ~30 s).
Writes outputs/uL_hysteresis_N<N>.nc (levels and time series) and .png.
"""

import argparse
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import xarray as xr

from transient.solve import partial
from transient.physics.params import material
from transient.experiments.staircase import run_staircase

# parameters -------------------------------------------------------------------------
LOADS = [160.0, 1000.0]                                   # Pa
UP = [0.05, 0.1, 0.25, 0.5, 1.0, 2.0, 3.0, 5.0]           # m/s
DOWN = [3.0, 2.0, 1.0, 0.5, 0.25, 0.1, 0.05]              # m/s
QUICK_UP, QUICK_DOWN = [0.05, 0.25, 1.0, 2.0], [1.0, 0.25, 0.1, 0.05]
POINTS = 24                                               # cells in the shear layer
RAMP = 10.0                                               # s per level change (slow = quasi-static)
PAPER = {160.0: {"M_s_max": 0.23, "Delta_max": 2.3}, 1000.0: {"M_s_max": 0.40, "Delta_max": 3.0}}


def run_load(mat, N, up, down, out_dir: Path):
    levels = up + down
    t0 = time.perf_counter()
    res = run_staircase(mat, uL_levels=levels, N_levels=[N] * len(levels), points=POINTS, ramp=RAMP,
                        branches=["up"] * len(up) + ["down"] * len(down),
                        progress=lambda l: print(f"  N = {N:g} Pa  {l.branch:4s} u_L = {l.u_L:5.2f} m/s  "
                                                 f"M_s/M_T = {l.M_s / mat.M_T:.4f}  S/N = {l.S / l.N:.4f}  "
                                                 f"settled = {l.settled}", flush=True))
    wall = time.perf_counter() - t0
    qs = partial.history(mat, N, up, down, points=POINTS)
    lv = res.levels
    ds = xr.Dataset(
        {
            "M_s": ("level", [l.M_s for l in lv], {"units": "kg m-2", "long_name": "settled shearing mass"}),
            "S": ("level", [l.S for l in lv], {"units": "Pa", "long_name": "settled shear stress"}),
            "Delta": ("level", [l.Delta for l in lv], {"units": "m", "long_name": "settled shear-layer thickness"}),
            "H": ("level", [l.H for l in lv], {"units": "m", "long_name": "settled sample height"}),
            "settled": ("level", [int(l.settled) for l in lv], {"units": "1", "long_name": "1 if the steady criterion was met"}),
            "M_s_qs": ("level", [r["M_s"] for r in qs], {"units": "kg m-2", "long_name": "quasi-static M_s (steady solver)"}),
            "S_qs": ("level", [r["S"] for r in qs], {"units": "Pa", "long_name": "quasi-static S (steady solver)"}),
            "Delta_qs": ("level", [r["Delta"] for r in qs], {"units": "m", "long_name": "quasi-static shear-layer thickness"}),
            "H_qs": ("level", [r["H"] for r in qs], {"units": "m", "long_name": "quasi-static height"}),
            "t_series": ("sample", res.series["t"], {"units": "s", "long_name": "time"}),
            "M_s_series": ("sample", res.series["M_s"], {"units": "kg m-2", "long_name": "layer mass (seed included)"}),
            "S_series": ("sample", res.series["S"], {"units": "Pa", "long_name": "shear stress"}),
            "H_series": ("sample", res.series["H"], {"units": "m", "long_name": "sample height"}),
            "u_L_series": ("sample", res.series["u_L"], {"units": "m s-1", "long_name": "lower-plate speed"}),
        },
        coords={"u_L": ("level", levels, {"units": "m s-1", "long_name": "lower-plate speed of the level"}),
                "branch": ("level", ["up"] * len(up) + ["down"] * len(down), {"long_name": "up or down"})},
        attrs={"N": N, "material": "glass", "points": POINTS, "ramp_s": RAMP, "wall_time_s": wall},
    )
    path = out_dir / f"uL_hysteresis_N{N:g}.nc"
    ds.to_netcdf(path, engine="netcdf4")
    # figure
    d, MT = mat.d, mat.M_T
    fig, ax = plt.subplots(4, 1, figsize=(7, 11), sharex=True, constrained_layout=True)
    n_up = len(up)
    rows = ((ds.M_s / MT, ds.M_s_qs / MT, r"$M_s/M_T$"), (ds.S / N, ds.S_qs / N, r"$S/N$"),
            (ds.Delta / d, ds.Delta_qs / d, r"$\Delta/d$"), (ds.H / d, ds.H_qs / d, r"$H/d$"))
    for a, (tr, qs_, lab) in zip(ax, rows):
        a.plot(levels[:n_up], tr[:n_up], "o-", c="C0", label="transient, raising $u_L$")
        a.plot(levels[n_up:], tr[n_up:], "v-", c="C1", label="transient, lowering $u_L$")
        a.plot(levels[:n_up], qs_[:n_up], "k:", marker="+", label="steady solver, quasi-static up")
        a.plot(levels[n_up:], qs_[n_up:], "k--", marker="x", label="steady solver, quasi-static down")
        a.set_ylabel(lab)
        a.set_xscale("log")
        a.grid(alpha=0.3)
    ax[0].axhline(PAPER[N]["M_s_max"], c="C3", ls="-.", label=f"paper: largest $M_s/M_T$ ≈ {PAPER[N]['M_s_max']}")
    ax[2].axhline(PAPER[N]["Delta_max"], c="C3", ls="-.", label=f"paper: limiting Δ ≈ {PAPER[N]['Delta_max']} d")
    if N == 160.0:
        for a, v in zip(ax, (0.12, None, 0.75, 5.42)):
            if v is not None:
                a.plot([0.25], [v], "s", mfc="none", mec="C3", ms=10, label="paper at 0.25 m/s")
    ax[0].legend(fontsize=7)
    ax[2].legend(fontsize=7)
    ax[-1].set_xlabel(r"$u_L$ (m/s)")
    ax[0].set_title(f"glass, N = {N:g} Pa: transient staircase vs quasi-static (fig. 9{'a' if N == 160 else 'b'})")
    fig.savefig(path.with_suffix(".png"), dpi=110)
    plt.close(fig)
    dev = np.abs(ds.M_s - ds.M_s_qs) / np.maximum(ds.M_s_qs, 1e-9)
    print(f"N = {N:g} Pa: {wall:.0f} s; largest |M_s - M_s,qs|/M_s,qs over yielded levels = "
          f"{float(dev.where(ds.M_s_qs > 0).max()):.3%}; wrote {path}")
    return ds


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--quick", action="store_true", help="4 levels each way")
    p.add_argument("--loads", type=float, nargs="+", default=LOADS, help="loads N in Pa")
    p.add_argument("--out", default="outputs", help="output directory")
    a = p.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    mat = material("glass")
    up, down = (QUICK_UP, QUICK_DOWN) if a.quick else (UP, DOWN)
    for N in a.loads:
        run_load(mat, N, up, down, out)


if __name__ == "__main__":
    main()
