"""Hysteresis of an overconsolidated glass sample when the lower-plate speed is raised and lowered.

Simulates glass beads (table 2, ν1 = 0.58, H0/d = 5.31) at rest under a fixed load N; the
lower-plate speed u_L is raised level by level from rest to 5 m/s and lowered back, each
level reached by a slow ramp and run to steady state (transient.staircase). The settled
M_s/M_T, S/N, Δ/d and H/d are plotted against u_L, up and down, with the steady solver's
quasi-static sequence of §3.3 (transient.partial.history) on the same axes (transient filled,
steady solver open and larger, so agreement shows as a dot in a ring): figure 9(a) at
160 Pa and 9(b) at 1000 Pa. The hysteresis comes out of the interface law in time.

Runs in about 9 s for both loads on 2 cores (8.5 s whole process; the staircases 2.4 s at
160 Pa and 2.1 s at 1000 Pa; 5.8 s whole process for ``--loads 160``; about a minute for
both when numba's cache is cold; ``--quick``: 4 levels each way, 1.7–2.7 s at 160 Pa).
Writes outputs/uL_hysteresis_N<N>.nc (levels and time series) and .png.
"""

import argparse
import time
from pathlib import Path

import numpy as np
import xarray as xr

from transient.experiments.staircase import run_staircase
from transient.io.figures import PALETTE, figure, legend_outside
from transient.io.netcdf import write_cf
from transient.models.locked import TAU_G
from transient.physics.params import material
from transient.solve import partial

# parameters -------------------------------------------------------------------------
LOADS = [160.0, 1000.0]                                   # Pa
UP = [0.05, 0.1, 0.25, 0.5, 1.0, 2.0, 3.0, 5.0]           # m/s
DOWN = [3.0, 2.0, 1.0, 0.5, 0.25, 0.1, 0.05]              # m/s
QUICK_UP, QUICK_DOWN = [0.05, 0.25, 1.0, 2.0], [1.0, 0.25, 0.1, 0.05]
POINTS = 24                                               # cells in the shear layer
RAMP = 10.0                                               # s per level change (slow = quasi-static)
PAPER = {160.0: {"M_s_max": 0.23, "Delta_max": 2.3}, 1000.0: {"M_s_max": 0.40, "Delta_max": 3.0}}


def run_load(mat, N, up, down, out_dir: Path, constraint_time=None):
    levels = up + down
    t0 = time.perf_counter()
    options = None if constraint_time is None else {"constraint_time": constraint_time}
    res = run_staircase(mat, uL_levels=levels, N_levels=[N] * len(levels), points=POINTS, ramp=RAMP,
                        branches=["up"] * len(up) + ["down"] * len(down), model_options=options,
                        progress=lambda l: print(f"  N = {N:g} Pa  {l.branch:4s} u_L = {l.u_L:5.2f} m/s  "
                                                 f"M_s/M_T = {l.M_s / mat.M_T:.4f}  S/N = {l.S / l.N:.4f}  "
                                                 f"settled = {l.settled}  steps = {l.steps}  ({l.wall:.2f} s)",
                                                 flush=True))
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
            "steps": ("level", [l.steps for l in lv], {"units": "1", "long_name": "accepted time steps of the level"}),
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
        attrs={"N": N, "material": "glass", "points": POINTS, "ramp_s": RAMP, "wall_time_s": wall,
               "constraint_time_s": TAU_G if constraint_time is None else constraint_time},
    )
    path = out_dir / f"uL_hysteresis_N{N:g}.nc"
    write_cf(ds, path, title="transient: u_L staircase of a locked glass layer")
    # figure: transient filled, steady solver open and larger, so agreement shows as a dot in a ring
    d, MT = mat.d, mat.M_T
    n_up = len(up)
    rows = ((ds.M_s / MT, ds.M_s_qs / MT, r"$M_s/M_T$"), (ds.S / N, ds.S_qs / N, r"$S/N$"),
            (ds.Delta / d, ds.Delta_qs / d, r"$\Delta/d$"), (ds.H / d, ds.H_qs / d, r"$H/d$"))
    up_c, down_c, paper_c = PALETTE[0], PALETTE[1], PALETTE[2]
    with figure(path.with_suffix(".png"), 2, 2, figsize=(9, 7.6), sharex=True) as (fig, ax):
        for a, (tr, qs_, lab) in zip(ax.flat, rows):
            a.plot(levels[:n_up], qs_[:n_up], ls="--", lw=1.2, c=up_c, marker="o", ms=11, mfc="none", mew=1.5,
                   label="steady solver (§3.3), raising $u_L$")
            a.plot(levels[n_up:], qs_[n_up:], ls="--", lw=1.2, c=down_c, marker="s", ms=11, mfc="none", mew=1.5,
                   label="steady solver (§3.3), lowering $u_L$")
            a.plot(levels[:n_up], tr[:n_up], ls="-", lw=1.6, c=up_c, marker="o", ms=5, label="transient, raising $u_L$")
            a.plot(levels[n_up:], tr[n_up:], ls="-", lw=1.6, c=down_c, marker="s", ms=5,
                   label="transient, lowering $u_L$")
            a.set_ylabel(lab)
            a.set_xscale("log")
        ax[0, 0].axhline(PAPER[N]["M_s_max"], c=paper_c, ls="-.", lw=1.4,
                         label=f"paper: largest $M_s/M_T$ ≈ {PAPER[N]['M_s_max']}, limiting Δ ≈ {PAPER[N]['Delta_max']} d")
        ax[1, 0].axhline(PAPER[N]["Delta_max"], c=paper_c, ls="-.", lw=1.4)
        if N == 160.0:
            for a, v in zip(ax.flat, (0.12, None, 0.75, 5.42)):
                if v is not None:
                    a.plot([0.25], [v], marker="+", ls="none", c=paper_c, ms=20, mew=2.2, zorder=5,
                           label="paper at $u_L$ = 0.25 m/s")
        for a in ax[-1]:
            a.set_xlabel(r"$u_L$ (m/s)")
        handles, labels = ax[0, 0].get_legend_handles_labels()
        legend_outside(fig, handles, labels, side="bottom", ncol=2)
        fig.suptitle(f"glass, ν₁ = {mat.nu1:g}, N = {N:g} Pa, {POINTS} cells (paper fig. 9{'a' if N == 160 else 'b'}):\n"
                     f"$u_L$ staircase in time (filled) on the quasi-static steady solver (open)")
    dev = np.abs(ds.M_s - ds.M_s_qs) / np.maximum(ds.M_s_qs, 1e-9)
    print(f"N = {N:g} Pa: {wall:.0f} s; largest |M_s - M_s,qs|/M_s,qs over yielded levels = "
          f"{float(dev.where(ds.M_s_qs > 0).max()):.3%}; wrote {path}")
    return ds


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--quick", action="store_true", help="4 levels each way")
    p.add_argument("--loads", type=float, nargs="+", default=LOADS, help="loads N in Pa")
    p.add_argument("--out", default="outputs", help="output directory")
    p.add_argument("--constraint-time", type=float, default=None,
                   help="the limit's constraint time tau_G in s (default: the model's, 1e-5; numerics §11.1)")
    a = p.parse_args()
    if a.constraint_time is not None and not (0.0 < a.constraint_time < float("inf")):
        p.error(f"--constraint-time = {a.constraint_time!r} s is outside the allowed range > 0 (finite)")
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    mat = material("glass")
    up, down = (QUICK_UP, QUICK_DOWN) if a.quick else (UP, DOWN)
    for N in a.loads:
        run_load(mat, N, up, down, out, a.constraint_time)


if __name__ == "__main__":
    main()
