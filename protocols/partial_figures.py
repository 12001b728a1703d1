#!/usr/bin/env python3
"""Figures 8(a,b) and 9(a,b) of Johnson & Jackson (1987), §3.3: quasi-static partial shearing
of the glass beads of table 2 (:mod:`transient.partial`).

Makes, in ``outputs/`` (created if needed):

* ``fig8a_partial_S_vs_Ms.png``   S/N against M_s/M_T at N = 160 Pa for several u_L, with the
  yield line (N + g M_s) tan φ_y / N, the intersections (start from rest) and the curve ends
  (∂u/∂y = 0 at the bottom of the shear layer);
* ``fig8b_partial_S_vs_Delta.png`` the same against Δ/d;
* ``fig9a_partial_history_N160.png``, ``fig9b_partial_history_N1000.png``: M_s/M_T, S/N,
  Δ/d and H/d against u_L (log axis), raising u_L from rest and lowering it again, with the
  paper's quoted values marked (0.12, 0.75, 5.42 at 0.25 m/s; plateau 0.23 / 0.40;
  limiting Δ ≈ 2.3 d / 3.0 d; H0/d = 5.31);
* ``partial_SN_fixed_Ms.png``: S/N of a shear layer of fixed mass against u_L from
  0.5 to 60 m/s at 160 Pa, beside each mass's yield line: why the paper's plateau
  (0.23 M_T) ends near 3.5 m/s. S/N dips only 0.8 % below the yield line, then rises to
  the dilute collisional limit, which does not depend on u_L (docs/validation.md §5).

Run time: about 8 s of CPU with the default parameters (~330 steady solves of ~10 ms
for figure 8, two histories of ~2 s for figure 9, plus the numba start-up); measured
16 s wall on a shared, loaded 2-core machine. The script prints the measured time. Usage::

    python3 protocols/partial_figures.py [--outdir DIR] [--points K] [--per-decade P]
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.ticker  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]

from transient.physics import params  # noqa: E402
from transient.solve import partial  # noqa: E402

# ---------------------------------------------------------------------------------- parameters
MATERIAL = "glass"  # table 2 preset (δ = atan(sin φ))
N_FIG8 = 160.0  # Pa, load of figure 8
UL_FIG8 = (0.05, 0.25, 0.5, 1.0, 2.0, 5.0)  # m/s, curves of figure 8
N_FIG9 = {"a": 160.0, "b": 1000.0}  # Pa, loads of figure 9(a) and 9(b)
UL_RANGE = (0.05, 5.0)  # m/s, speeds of the history, up and back down
PER_DECADE = 10  # speeds per decade along the history
POINTS = 41  # cells across the shear layer (21 and 81 give the same numbers to 3 digits)
N_CURVE = 24  # solved points per curve of figure 8
MS_FIXED = (0.235, 0.3, 0.5)  # M_s/M_T of the layers of fixed mass
UL_FIXED = (0.5, 60.0, 25)  # m/s, their log-spaced speeds: from, to, number
OUTDIR = ROOT / "outputs"

# the paper's quoted values (§3.3 text)
PAPER = {
    160.0: {"point": (0.25, 0.12, 0.75, 5.42), "plateau": 0.23, "Delta_lim": 2.3},
    1000.0: {"point": None, "plateau": 0.40, "Delta_lim": 3.0},
}
H0_OVER_D = 5.31


def _finish_fig8(fig, ax, panel: str, N: float, path: Path) -> Path:
    """Title, legend and file of a panel of figure 8 (N in Pa); returns the path written."""
    ax.set_title(f"Fig. 8({panel}): glass, N = {N:g} Pa (o: yield, x: curve end)", fontsize=10)
    ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def figure8(mat, outdir: Path, points: int, n: int) -> list[Path]:
    N = N_FIG8
    MT, d = mat.M_T, mat.d
    curves = [partial.curve(mat, N, u, points=points, n=n) for u in UL_FIG8]
    cmap = plt.get_cmap("viridis")
    colours = [cmap(i / max(len(curves) - 1, 1)) for i in range(len(curves))]
    inters = {c.u_L: c.M_yield for c in curves}  # crossing with the yield line (start from rest)
    paths = []

    # (a) S/N against M_s/M_T ------------------------------------------------------
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    for c, col in zip(curves, colours):
        ax.plot(c.M_s / MT, c.S / N, "-", color=col, label=f"$u_L$ = {c.u_L:g} m/s")
        if c.M_end is not None:
            ax.plot(c.M_end / MT, c.S[-1] / N, "x", color=col, ms=7)
        Mi = inters[c.u_L]
        if Mi is not None:
            Si = float(partial.S_yield(mat, N, Mi))
            ax.plot(Mi / MT, Si / N, "o", color=col, ms=5)
    m = np.linspace(0.0, 1.0, 50)
    ax.plot(m, partial.S_yield(mat, N, m * MT) / N, "k--", lw=1.2,
            label=r"yield: $(N + g M_s)\tan\phi_y / N$")
    ax.axhline(mat.sin_phi, color="0.6", lw=0.8, ls=":")
    ax.text(0.99, mat.sin_phi, r"$\sin\phi$", ha="right", va="bottom", color="0.4", fontsize=8)
    ax.plot([0.12], [float(partial.S_yield(mat, N, 0.12 * MT)) / N], "s", mfc="none", mec="r", ms=9,
            label="paper: $M_s/M_T$ = 0.12 at 0.25 m/s")
    ax.axvline(0.23, color="r", lw=0.8, ls="-.", label="paper: largest $M_s/M_T$ ≈ 0.23")
    ax.set_xlabel(r"$M_s/M_T$ (mass fraction of the sample in shear)")
    ax.set_ylabel(r"$S/N$")
    ax.set_xlim(0.0, 1.0)
    paths.append(_finish_fig8(fig, ax, "a", N, outdir / "fig8a_partial_S_vs_Ms.png"))

    # (b) S/N against Δ/d -------------------------------------------------------------
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    for c, col in zip(curves, colours):
        ax.plot(c.Delta / d, c.S / N, "-", color=col, label=f"$u_L$ = {c.u_L:g} m/s")
        if c.M_end is not None:
            ax.plot(c.Delta[-1] / d, c.S[-1] / N, "x", color=col, ms=7)
        Mi = inters[c.u_L]
        if Mi is not None:
            Di = np.interp(Mi, c.M_s, c.Delta)
            ax.plot(Di / d, float(partial.S_yield(mat, N, Mi)) / N, "o", color=col, ms=5)
    ax.plot([0.75], [float(partial.S_yield(mat, N, 0.12 * MT)) / N], "s", mfc="none", mec="r", ms=9,
            label=r"paper: $\Delta/d$ = 0.75 at 0.25 m/s")
    ax.set_xlabel(r"$\Delta/d$ (shear-layer thickness / particle diameter)")
    ax.set_ylabel(r"$S/N$")
    ax.set_xlim(left=0.0)
    paths.append(_finish_fig8(fig, ax, "b", N, outdir / "fig8b_partial_S_vs_Delta.png"))
    return paths


def figure9(mat, tag: str, N: float, outdir: Path, points: int, per_decade: int) -> tuple[Path, list]:
    up = partial.ladder(*UL_RANGE, per_decade)
    rows = partial.history(mat, N, up, up[::-1][1:], points=points)
    qty = [("M_s_over_M_T", r"$M_s/M_T$"), ("S_over_N", r"$S/N$"),
           ("Delta_over_d", r"$\Delta/d$"), ("H_over_d", r"$H/d$")]
    fig, axes = plt.subplots(4, 1, figsize=(6.0, 9.0), sharex=True)
    for ax, (k, lab) in zip(axes, qty):
        for b, style, name in (("up", "o-", r"raising $u_L$"), ("down", "v--", r"lowering $u_L$")):
            rr = [r for r in rows if r["branch"] == b]
            ax.plot([r["u_L"] for r in rr], [r[k] for r in rr], style, ms=3, lw=1.2, label=name)
        ax.set_ylabel(lab)
        ax.set_xscale("log")
        ax.xaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(lambda x, _: f"{x:g}"))
        ax.xaxis.set_minor_formatter(matplotlib.ticker.FuncFormatter(
            lambda x, _: f"{x:g}" if round(x / 10 ** np.floor(np.log10(x)), 6) in (2.0, 5.0) else ""))
        ax.grid(True, which="both", lw=0.3, alpha=0.5)
    pp = PAPER[N]
    axes[0].axhline(pp["plateau"], color="r", ls="-.", lw=0.9,
                    label=f"paper: largest $M_s/M_T$ ≈ {pp['plateau']:g}")
    axes[2].axhline(pp["Delta_lim"], color="r", ls="-.", lw=0.9,
                    label=rf"paper: limiting $\Delta$ ≈ {pp['Delta_lim']:g} $d$")
    axes[3].axhline(H0_OVER_D, color="0.5", ls=":", lw=0.9, label=r"$H_0/d$ = 5.31 (at rest)")
    if pp["point"] is not None:
        u0, m0, D0, H0 = pp["point"]
        for ax, v in zip((axes[0], axes[2], axes[3]), (m0, D0, H0)):
            ax.plot([u0], [v], "s", mfc="none", mec="r", ms=9, label=f"paper at {u0:g} m/s: {v:g}")
    for ax in axes:
        ax.legend(fontsize=7, loc="best")
    axes[-1].set_xlabel(r"$u_L$ (m/s), lower-plate speed")
    axes[0].set_title(f"Fig. 9({tag}): glass, N = {N:g} Pa, quasi-static from rest", fontsize=10)
    fig.tight_layout()
    p = outdir / f"fig9{tag}_partial_history_N{N:g}.png"
    fig.savefig(p, dpi=130)
    plt.close(fig)
    return p, rows


def figure_fixed_mass(mat, outdir: Path, points: int) -> Path:
    """S/N at fixed M_s against u_L (160 Pa) with the yield lines; returns the path."""
    from transient.solve import steady

    N = N_FIG8
    speeds = np.geomspace(*UL_FIXED[:2], UL_FIXED[2])
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for k, f in enumerate(MS_FIXED):
        col = f"C{k}"
        M = f * mat.M_T
        guess, SN = None, []
        for u in speeds:
            guess = steady.solve_layer(mat, u, M=M, N=N, points=points, bottom="interface", guess=guess)
            SN.append(guess.S / N)
        ax.plot(speeds, SN, "o-", ms=3, color=col, label=f"$M_s/M_T$ = {f:g}")
        ax.axhline(partial.S_yield(mat, N, M) / N, color=col, ls="--", lw=1,
                   label=f"yield line at {f:g}")
    ax.axvspan(1.0, 3.5, color="0.9", zorder=0, label="plateau 0.235 here (paper: 0.23 for any $u_L$)")
    ax.set_xscale("log")
    ax.set_xlabel(r"$u_L$ (m/s), lower-plate speed")
    ax.set_ylabel(r"$S/N$ at fixed $M_s$")
    ax.set_title(f"Glass, N = {N:g} Pa: shear layer of fixed mass on the locked layer (not in the paper)",
                 fontsize=9)
    ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    path = outdir / "partial_SN_fixed_Ms.png"
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--outdir", type=Path, default=OUTDIR, help=f"output directory (default {OUTDIR})")
    ap.add_argument("--points", type=int, default=POINTS, help=f"cells across the shear layer (default {POINTS})")
    ap.add_argument("--per-decade", type=int, default=PER_DECADE,
                    help=f"speeds per decade along the histories (default {PER_DECADE})")
    ap.add_argument("--n-curve", type=int, default=N_CURVE, help=f"points per curve of fig. 8 (default {N_CURVE})")
    a = ap.parse_args(argv)
    t0 = time.perf_counter()
    os.makedirs(a.outdir, exist_ok=True)
    mat = params.material(MATERIAL)
    paths = figure8(mat, a.outdir, a.points, a.n_curve)
    paths.append(figure_fixed_mass(mat, a.outdir, a.points))
    t8 = time.perf_counter() - t0
    summary = []
    for tag, N in N_FIG9.items():
        p, rows = figure9(mat, tag, N, a.outdir, a.points, a.per_decade)
        paths.append(p)
        upr = [r for r in rows if r["branch"] == "up"]
        r25 = min(upr, key=lambda r: abs(r["u_L"] - 0.25))
        top = max(upr, key=lambda r: r["M_s_over_M_T"])
        summary.append(f"N = {N:g} Pa: at u_L = {r25['u_L']:.3f} m/s M_s/M_T = {r25['M_s_over_M_T']:.4f}, "
                       f"Delta/d = {r25['Delta_over_d']:.3f}, H/d = {r25['H_over_d']:.3f}; "
                       f"largest M_s/M_T = {top['M_s_over_M_T']:.4f} (u_L = {top['u_L']:.3f} m/s)")
    dt = time.perf_counter() - t0
    print(f"H0/d = {partial.H0(mat) / mat.d:.4f}")
    for s in summary:
        print(s)
    for p in paths:
        print(f"wrote {p}")
    print(f"run time {dt:.1f} s (figure 8: {t8:.1f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
