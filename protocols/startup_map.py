"""Start-up map: how deep a locked glass sample shears after the lower plate is started from rest.

Simulates glass beads (table 2) at rest under a fixed load N (160 and 1000 Pa), packed
overconsolidated (ν1 = 0.58) or loose (0.49). The lower plate is ramped linearly from rest
to a final speed u_L (0.25, 1 and 2 m/s) in a ramp time t_r, log-spaced from 1 ms to 10 s,
and held until the steady criterion holds, under the default rate-independent interface
law. Each point is one scene (transient.experiments.startup.startup_scene) run by
run_scene; the settled M_s/M_T, Δ/d, H/d and S/N are tabulated against t_r, and M_s/M_T
is plotted with the quasi-static state reached from rest (transient.solve.partial, the
slow-ramp asymptote) drawn as a plateau.

Fast start-ups make the stress at the interface overshoot the yield line while the layer
grows, and what has yielded stays: the settled layer is thicker than the quasi-static one.
The exception (a faster ramp yielding less) is printed and discussed in docs/validation.md §6.6.

Runs in about 15 minutes on 2 cores (24 cells; ``--quick``: overconsolidated, 5 ramp times,
u_L = 1 m/s, about 2 minutes). Writes outputs/startup_map.csv and outputs/startup_map.png.
"""

import argparse
import csv
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from transient.experiments.startup import quasi_static, run_point, startup_scene
from transient.physics.params import material

# parameters -------------------------------------------------------------------------
RAMPS = [1e-3, 3e-3, 1e-2, 3e-2, 0.1, 0.3, 1.0, 3.0, 10.0]  # s, ramp time t_r
U_FINAL = [0.25, 1.0, 2.0]                                  # m/s
LOADS = [160.0, 1000.0]                                     # Pa
PACKINGS = ["overconsolidated", "loose"]
POINTS = 24                                                 # cells in the shear layer
QUICK = {"RAMPS": [1e-3, 1e-2, 0.1, 1.0, 10.0], "U_FINAL": [1.0], "PACKINGS": ["overconsolidated"]}
# the paper's quasi-static numbers (§3.3): (N, u_L) -> M_s/M_T
PAPER = {(160.0, 0.25): 0.12, (160.0, 1.0): 0.23, (1000.0, 2.0): 0.40}
FIELDS = ["packing", "N", "u_L", "ramp", "status", "M_s_over_M_T", "Delta_over_d", "H_over_d", "S_over_N",
          "t_settled", "steps", "wall_s"]


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--quick", action="store_true", help="overconsolidated, 5 ramp times, u_L = 1 m/s")
    p.add_argument("--out", default="outputs", help="output directory")
    a = p.parse_args()
    ramps, speeds, packings = (QUICK["RAMPS"], QUICK["U_FINAL"], QUICK["PACKINGS"]) if a.quick else \
        (RAMPS, U_FINAL, PACKINGS)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    mat = material("glass")

    # run: one scene per point ----------------------------------------------------------
    t0 = time.perf_counter()
    rows = []
    for packing in packings:
        for N in LOADS:
            for uL in speeds:
                for tr in ramps:
                    row = {"packing": packing, "N": N, "u_L": uL, "ramp": tr}
                    row.update(run_point(startup_scene(packing=packing, N=N, u_L=uL, ramp=tr, points=POINTS)))
                    rows.append(row)
                    print(f"{packing:16s} N = {N:6.0f} Pa  u_L = {uL:4.2f} m/s  t_r = {tr:7.3g} s: "
                          f"M_s/M_T = {row['M_s_over_M_T']:.4f}  S/N = {row['S_over_N']:.4f}  {row['status']}  "
                          f"({row['steps']} steps, {row['wall_s']:.1f} s)", flush=True)
    wall = time.perf_counter() - t0
    qs = {(pk, N, uL): quasi_static(mat, pk, N, uL, points=POINTS) for pk in packings for N in LOADS for uL in speeds}

    # output ----------------------------------------------------------------------------
    with open(out / "startup_map.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(FIELDS + ["M_s_over_M_T_quasi_static"])
        for r in rows:
            w.writerow([r[k] if isinstance(r[k], str) else f"{r[k]:.6g}" for k in FIELDS]
                       + [f"{qs[(r['packing'], r['N'], r['u_L'])]['M_s_over_M_T']:.6g}"])
    print(f"{len(rows)} runs in {wall:.0f} s; wrote {out / 'startup_map.csv'}")
    for (pk, N, uL), q in qs.items():
        sel = [r for r in rows if (r["packing"], r["N"], r["u_L"]) == (pk, N, uL)]
        slow = sel[-1]["M_s_over_M_T"]
        dev = (slow - q["M_s_over_M_T"]) / q["M_s_over_M_T"] if q["M_s_over_M_T"] > 0 else float("nan")
        ms = [r["M_s_over_M_T"] for r in sel]
        drops = [(sel[i]["ramp"], sel[i + 1]["ramp"]) for i in range(len(ms) - 1) if ms[i] < ms[i + 1] - 1e-4]
        print(f"{pk:16s} N = {N:6.0f} Pa u_L = {uL:4.2f} m/s: slowest ramp {slow:.4f}, quasi-static "
              f"{q['M_s_over_M_T']:.4f} ({dev:+.2%}); faster yields less between t_r = {drops or 'never'}")

    # plot ------------------------------------------------------------------------------
    fig, axes = plt.subplots(len(packings), len(LOADS), figsize=(4.6 * len(LOADS) + 2.2, 3.6 * len(packings)),
                             squeeze=False, sharex=True, constrained_layout=True)
    for i, pk in enumerate(packings):
        for j, N in enumerate(LOADS):
            ax = axes[i, j]
            for c, uL in enumerate(speeds):
                sel = [r for r in rows if (r["packing"], r["N"], r["u_L"]) == (pk, N, uL)]
                col = f"C{c}"
                ax.plot([r["ramp"] for r in sel], [r["M_s_over_M_T"] for r in sel], "o-", c=col,
                        label=f"transient, $u_L$ = {uL:g} m/s")
                ax.axhline(qs[(pk, N, uL)]["M_s_over_M_T"], c=col, ls="--", lw=1.2,
                           label=f"quasi-static, $u_L$ = {uL:g} m/s")
                if pk == "overconsolidated" and (N, uL) in PAPER:
                    ax.plot([1.6 * ramps[-1]], [PAPER[(N, uL)]], "s", mfc="none", mec=col, ms=8,
                            label=f"paper §3.3 (quasi-static), $u_L$ = {uL:g} m/s")
            ax.set_xscale("log")
            ax.set_title(f"{pk}, N = {N:g} Pa", fontsize=10)
            ax.grid(alpha=0.3)
            ax.set_ylim(bottom=0)
            if i == len(packings) - 1:
                ax.set_xlabel(r"ramp time $t_r$ (s)")
            if j == 0:
                ax.set_ylabel(r"settled $M_s/M_T$")
    handles, labels = [], []
    for ax in axes.ravel():
        for h, l in zip(*ax.get_legend_handles_labels()):
            if l not in labels:
                handles.append(h)
                labels.append(l)
    fig.legend(handles, labels, loc="outside right center", fontsize=8)
    fig.suptitle("glass from rest: settled shear layer against the start-up ramp time (rate-independent limit)",
                 fontsize=10)
    fig.savefig(out / "startup_map.png", dpi=110)
    print(f"wrote {out / 'startup_map.png'}")


if __name__ == "__main__":
    main()
