"""Start-up map: how deep a locked glass sample shears after the lower plate is started from rest.

Simulates glass beads (table 2) at rest under a fixed load N (160 and 1000 Pa), packed
overconsolidated (ν1 = 0.58) or loose (0.49). The lower plate is ramped linearly from rest
to a final speed u_L (0.25, 1 and 2 m/s) in a ramp time t_r, log-spaced from 1 ms to 10 s,
and held until the steady criterion holds (at most 60 s), under the default rate-independent
interface law (physics.yield_time = 0). The settled M_s/M_T, Δ/d, H/d and S/N are tabulated
against t_r and u_L, and M_s/M_T is plotted per (packing, N) with the quasi-static state
reached from rest (transient.experiments.startup.quasi_static → transient.solve.partial.from_rest,
the slow-ramp asymptote) as a dashed plateau and the paper's §3.3 values as open markers.

Every point is a member of one sweep (transient.experiments.sweep, docs/sweeps.md; its text is
transient.experiments.startup.map_sweep_text): 2 packings × 2 N × 3 u_L × 9 t_r = 108 members
of 24 cells, all of which settle. Measured as a whole process on the quiet 2-core machine
with two workers (the default): 10 min (618 s) for the 108 members, compilation included
(0.15–42 s for an overconsolidated member or a slow ramp, 1–84 s for a loose packing with a
fast ramp; docs/startup.md); 22 min with one worker while other jobs ran. ``--quick`` (overconsolidated, 160 Pa, 1 m/s, 3 ramp times) takes 12 s once
compiled. Re-running the same command resumes an interrupted map and, once the
package sources have changed, runs every member again.

Writes outputs/startup_map.nc (the summary: one value per member, SI, with the quasi-static
asymptote), the members' run files in outputs/startup_map.d/, outputs/startup_map.csv and
outputs/startup_map.png (``--plot outputs/startup_map.nc`` redraws both from the summary
alone). The map and the one exception to "a faster ramp yields more" are in docs/startup.md.
"""

import argparse
import csv
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from transient.experiments.startup import PACKINGS, ROW_FIELDS, add_quasi_static, map_rows, map_sweep_text
from transient.experiments.sweep import load_sweep, run_sweep
from transient.io.summary import open_summary

# parameters -------------------------------------------------------------------------
RAMPS = [float(f"{t:.3g}") for t in np.logspace(-3, 1, 9)]  # s, ramp time t_r (half decades)
U_FINAL = [0.25, 1.0, 2.0]                                  # m/s, final lower-plate speed
LOADS = [160.0, 1000.0]                                     # Pa
PACKING = ["overconsolidated", "loose"]                     # ν1 = 0.58, 0.49
SKIP = []                   # (N, u_L) pairs to leave out (none: every pair settles)
POINTS = 24                                                 # cells in the shear layer
QUICK = dict(packings=["overconsolidated"], loads=[160.0], u_finals=[1.0], ramps=[1e-3, 10 ** -1.5, 10.0])
# the paper's quasi-static numbers (§3.3, overconsolidated): (N, u_L) -> M_s/M_T
PAPER = {(160.0, 0.25): 0.12, (160.0, 1.0): 0.23, (1000.0, 2.0): 0.40}
OKABE_ITO = ["#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9"]


def plot(rows, path: Path):
    """M_s/M_T against t_r per (packing, N) panel, one colour per u_L (rows of map_rows)."""
    packings = [p for p in PACKINGS if any(r["packing"] == p for r in rows)]
    loads = sorted({r["N"] for r in rows})
    speeds = sorted({r["u_L"] for r in rows})
    fig, axes = plt.subplots(len(packings), len(loads), figsize=(3.9 * len(loads) + 2.6, 3.3 * len(packings)),
                             squeeze=False, sharex=True, constrained_layout=True)
    handles = {}
    for i, pk in enumerate(packings):
        for j, N in enumerate(loads):
            ax = axes[i, j]
            for c, uL in enumerate(speeds):
                sel = [r for r in rows if (r["packing"], r["N"], r["u_L"]) == (pk, N, uL)]
                if not sel:  # a skipped (N, u_L) pair
                    continue
                col = OKABE_ITO[c]
                t = np.array([r["t_r"] for r in sel])
                y = np.array([r["M_s_over_M_T"] for r in sel])
                ok = np.array([r["status"] == "steady" for r in sel], bool)
                ax.plot(t, np.where(ok, y, np.nan), "o-", c=col, ms=4)
                ax.plot(t[~ok], y[~ok], "x", c=col, ms=7)
                ax.axhline(sel[0]["M_s_over_M_T_quasi_static"], c=col, ls="--", lw=1.2)
                handles[f"$u_L$ = {uL:g} m/s"] = plt.Line2D([], [], c=col, lw=6)
                if pk == "overconsolidated" and (N, uL) in PAPER:
                    # drawn right of the slowest ramp: the paper's value is the t_r → ∞ limit
                    ax.plot([2.2 * t.max()], [PAPER[(N, uL)]], "s", mfc="none", mec=col, ms=8, mew=1.5)
            if not any(r["status"] == "steady" for r in rows if (r["packing"], r["N"]) == (pk, N)):
                ax.text(0.5, 0.6, "members not run\n(see docs/startup.md)", transform=ax.transAxes, ha="center",
                        fontsize=9, color="0.3")
            ax.set_xscale("log")
            ax.set_title(f"{pk} ($\\nu_1$ = {PACKINGS[pk]:g}), $N$ = {N:g} Pa", fontsize=10)
            ax.grid(alpha=0.3)
            ax.set_ylim(bottom=0)
            if i == len(packings) - 1:
                ax.set_xlabel(r"ramp time $t_r$ (s)")
            if j == 0:
                ax.set_ylabel(r"settled $M_s/M_T$")
    order = sorted(handles)
    styles = {"transient, settled": plt.Line2D([], [], c="k", marker="o", ms=4),
              "quasi-static from rest": plt.Line2D([], [], c="k", ls="--"),
              "paper §3.3 (quasi-static)": plt.Line2D([], [], ls="none", marker="s", mfc="none", mec="k", ms=8),
              "not settled (last record)": plt.Line2D([], [], ls="none", marker="x", c="k")}
    fig.legend([handles[k] for k in order] + list(styles.values()), order + list(styles), loc="outside right center",
               fontsize=8)
    fig.suptitle("Glass beads from rest, $u_L$ ramped linearly from 0 in $t_r$: settled shearing mass\n"
                 "(rate-independent interface law; dashed: quasi-static limit $t_r \\to \\infty$)", fontsize=10)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def table(rows, path: Path):
    """The map as CSV: one row per member (ratios; N in Pa, u_L in m/s, times in s)."""
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(ROW_FIELDS)
        for r in rows:
            w.writerow([r[k] if isinstance(r[k], (str, int)) else f"{r[k]:.6g}" for k in ROW_FIELDS])


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--quick", action="store_true", help="overconsolidated, 160 Pa, 1 m/s, 3 ramp times")
    p.add_argument("--out", default="outputs", help="output directory")
    p.add_argument("--workers", type=int, help="local dask workers (default: one per core)")
    p.add_argument("--scheduler", help="dask scheduler address of an existing cluster")
    p.add_argument("--plot", metavar="SUMMARY.nc", help="only redraw the figure and the table from this summary")
    a = p.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    name = "startup_map_quick" if a.quick else "startup_map"

    # set-up and run: one sweep member per point -----------------------------------------
    if a.plot:
        ds = open_summary(a.plot)
    else:
        t0 = time.perf_counter()
        axes = QUICK if a.quick else dict(packings=PACKING, loads=LOADS, u_finals=U_FINAL, ramps=RAMPS, skip=SKIP)
        sw = load_sweep(text=map_sweep_text(points=POINTS, **axes))
        res = run_sweep(sw, out / f"{name}.nc", workers=a.workers, scheduler=a.scheduler)
        ds = add_quasi_static(res.path)
        print(f"{len(sw.members)} members ({res.skipped} from an earlier run), {res.failed} failed: "
              f"{time.perf_counter() - t0:.0f} s")

    # output ----------------------------------------------------------------------------
    rows = map_rows(ds)
    for r in rows:
        print(f"{r['packing']:16s} N = {r['N']:6g} Pa  u_L = {r['u_L']:4g} m/s  t_r = {r['t_r']:6g} s: "
              f"M_s/M_T = {r['M_s_over_M_T']:.4f} (quasi-static {r['M_s_over_M_T_quasi_static']:.4f})  "
              f"Δ/d = {r['Delta_over_d']:.3f}  H/d = {r['H_over_d']:.3f}  S/N = {r['S_over_N']:.4f}  {r['status']}")
    stem = Path(a.plot).stem if a.plot else name
    table(rows, out / f"{stem}.csv")
    plot(rows, out / f"{stem}.png")
    print(f"wrote {out / (stem + '.csv')}, {out / (stem + '.png')}")


if __name__ == "__main__":
    main()
