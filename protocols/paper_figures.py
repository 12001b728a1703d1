#!/usr/bin/env python3
"""Figures 3, 4, 5(a–c) and 6 of Johnson & Jackson (1987), §3.2: steady complete shearing
at constant mean solids fraction ν̄ (:mod:`transient.steady`).

Makes, in ``outputs/`` (created if needed):

* ``fig3_glass_stresses.png``: normal stress N and shear stress S (Pa) on the upper plate
  against u_L/√(gd) for the glass beads at ν̄ = 0.522, 0.507, 0.491, 0.477; each curve starts
  at its terminus of complete shearing (○). Solid: table 2 (Fr = 3.65e-32 Pa); dashed: the
  variant with Fr/100 (docs/model.md §11.2). The paper's terminus 5.65 √(gd) (ν̄ = 0.522) is marked.
* ``fig4_polystyrene_stresses.png``: the same for polystyrene, ν̄ = 0.524, 0.504, 0.483, 0.461.
* ``fig5a_velocity.png``, ``fig5b_temperature.png``, ``fig5c_pc_ratio.png``: profiles of
  u/√(gd), T/(gd) and p_c/σ_yy against y/d for the glass beads at ν̄ = 0.522, at the
  terminus and at u_L/√(gd) = 8 and 10.54; solid table 2, dashed Fr/100. Arrows on the
  abscissa of 5(a) mark u_L (as in the paper); the paper's terminus 5.65 is marked.
* ``fig6_temperature_ew09.png``: T/(gd) profiles for preset ``glass-fig6`` (e_w = 0.9,
  Fr = 2e-37 Pa) at ν̄ = 0.522, u_L/√(gd) = 6.5, 8, 10.54, with each wall labelled PT source
  or sink (D − W < 0 or > 0, docs/model.md §4.3). This preset's own terminus is 6.46, so the lowest
  curve is at 6.5.
* ``paper_figures.json``: the numbers behind the figures (termini, N, S, wall budgets).

With ``--grid-study`` also ``terminus_grid.png``: the terminus at ν̄ = 0.522 against the
number of grid points for the finite-volume operator and for the vertex-centred scheme of
:mod:`transient.paper_fd` with first- and second-order wall differences (adds ~40 s CPU).
With ``--with-partial`` it then runs ``protocols/partial_figures.py`` (figures 8, 9).

Run time: about 30 s wall with the defaults on a 2-core machine (≈ 16 termini of ~0.6 s,
≈ 300 continuation solves of ~30 ms on 21 cells, six 41-cell profiles); the script prints
the measured time. Usage::

    python3 protocols/paper_figures.py [--outdir DIR] [--points K] [--profile-points K]
                                       [--per-decade P] [--u-max X] [--grid-study] [--with-partial]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.ticker  # noqa: E402
import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]

from transient.physics import params  # noqa: E402
from transient.solve import steady  # noqa: E402
from transient.solve.steady import NoSolution  # noqa: E402
from scipy.optimize import brentq  # noqa: E402

# ---------------------------------------------------------------------------------- parameters
NU_GLASS = (0.522, 0.507, 0.491, 0.477)  # ν̄ of figure 3 (Savage & Sayed's glass runs)
NU_POLY = (0.524, 0.504, 0.483, 0.461)  # ν̄ of figure 4 (polystyrene)
VARIANTS = {"glass": ("glass", "glass-fr100"), "polystyrene": ("polystyrene", "polystyrene-fr100")}
U_MAX = 30.0  # upper end of the stress curves, u_L/√(gd)
PER_DECADE = 16  # solved points per decade of u_L along the stress curves, plus the terminus
POINTS = 21  # cells for the stress curves (terminus within 0.06 % of converged, S, N within 0.05 %)
PROFILE_POINTS = 41  # cells for the profiles of figures 5 and 6
NU_PROFILE = 0.522  # ν̄ of figures 5 and 6
FIG5_U = ("terminus", 8.0, 10.54)  # u_L/√(gd) of the three profiles of figure 5
FIG6_U = (6.5, 8.0, 10.54)  # u_L/√(gd) of figure 6 (preset glass-fig6; its terminus is 6.46)
OUTDIR = ROOT / "outputs"

# the paper's quoted numbers (§3.2)
PAPER_TERMINUS = 5.65  # u_L/√(gd), ν̄ = 0.522, read off figure 5(a)
PAPER_FIG6_SOURCE = 10.54  # u_L/√(gd) at which the lower plate is a PT source (figure 6)

STYLE = {0: "-", 1: "--"}  # table 2, Fr/100
VARIANT_LABEL = {0: "table 2 Fr", 1: "Fr/100"}


# ---------------------------------------------------------------------------------- computing
def solve(mat, x, nu_mean, points, guess=None):
    """Steady complete shearing at u_L = x √(gd), by continuation from `guess` if given."""
    u = x * mat.sqrt_gd
    try:
        return steady.solve_complete(mat, u, nu_mean=nu_mean, points=points, guess=guess)
    except NoSolution:
        if guess is None:
            raise
        return steady.solve_complete(mat, u, nu_mean=nu_mean, points=points)


def terminus_between(mat, nu_mean, points, r_hi, x_lo):
    """Terminus (∂u/∂y = 0 at the lower plate) between x_lo and r_hi.u_L/√(gd), where r_hi
    shears forward; the same root as :func:`transient.steady.terminus`, found by continuation
    from r_hi. Falls back to steady.terminus if x_lo does not bracket it."""
    sg = mat.sqrt_gd
    last = [r_hi]

    def G(x):
        r = solve(mat, x, nu_mean, points, guess=last[0])
        last[0] = r
        return r.wall["dudy_bottom"]

    x_hi = r_hi.u_L / sg
    try:
        if G(x_lo) < 0:
            raise NoSolution("not bracketed")
        x = brentq(G, x_lo, x_hi, xtol=1e-9 * x_hi, rtol=1e-12)
        return solve(mat, x, nu_mean, points, guess=last[0])
    except NoSolution:
        return steady.terminus(mat, nu_mean, points=points, uL_start=x_hi * sg)["result"]


def stress_curve(mat, nu_mean, points, u_max, per_decade):
    """(u_L, N, S) from u_max √(gd) down to the terminus of complete shearing (continuation
    downward on a geometric grid; the terminus is bracketed by the first reversed point)."""
    sg = mat.sqrt_gd
    ratio = 10.0 ** (-1.0 / per_decade)
    rows = []
    x = u_max
    r = None
    while True:
        rn = solve(mat, x, nu_mean, points, guess=r)
        if rn.wall["dudy_bottom"] >= 0:  # reversed shear at the lower plate: below the terminus
            break
        r = rn
        rows.append((x, r.N, r.S))
        x *= ratio
        if x < 1.0:
            raise NoSolution(f"no terminus above u_L/sqrt(gd) = 1 for {mat.name}, nu = {nu_mean}")
    if r is None:
        raise NoSolution(f"{mat.name} nu = {nu_mean}: reversed shear already at u_L/sqrt(gd) = {u_max}")
    rt = terminus_between(mat, nu_mean, points, r, x)
    rows.append((rt.u_L / sg, rt.N, rt.S))
    a = np.array(rows[::-1])
    return {"terminus": a[0, 0], "N_terminus": a[0, 1], "S_terminus": a[0, 2],
            "x": a[:, 0], "N": a[:, 1], "S": a[:, 2]}


def wall_summary(r):
    w = r.wall
    return {"u_L_over_sqrt_gd": r.u_L, "N": r.N, "S": r.S,
            "top_D_minus_W": w["D_top"] - w["W_top"], "bottom_D_minus_W": w["D_bottom"] - w["W_bottom"],
            "slip_top": w["slip_top"], "slip_bottom": w["slip_bottom"], "dudy_bottom": w["dudy_bottom"]}


def profiles(mat, nu_mean, xs, points, x_terminus=None):
    """Steady states at u_L/√(gd) in xs (descending order is fastest; "terminus" allowed,
    searched within ±3 % of x_terminus if given), on `points` cells, by continuation."""
    out = {}
    r = None
    numeric = sorted((x for x in xs if x != "terminus"), reverse=True)
    for x in numeric:
        r = solve(mat, x, nu_mean, points, guess=r)
        out[x] = r
    if "terminus" in xs:
        if x_terminus is not None:
            r_hi = solve(mat, 1.03 * x_terminus, nu_mean, points, guess=r)
            out["terminus"] = terminus_between(mat, nu_mean, points, r_hi, 0.97 * x_terminus)
        else:
            out["terminus"] = steady.terminus(mat, nu_mean, points=points)["result"]
    return [out[x] for x in xs]


def with_walls(r, field):
    """Profile from the lower plate (y = 0) to the upper plate (y = H), wall values included."""
    y = np.concatenate([[0.0], r.y[::-1], [r.H]])
    if field == "u":
        v = np.concatenate([[r.wall["u_bottom"]], r.u[::-1], [r.wall["u_top"]]])
    elif field == "T":
        v = np.concatenate([[r.wall["T_bottom"]], r.T[::-1], [r.wall["T_top"]]])
    else:  # p_c/σ at cell centres only
        return r.y[::-1], r.pc_ratio[::-1]
    return y, v


# ---------------------------------------------------------------------------------- plotting
def plot_stresses(curves, nus, title, fname, paper_terminus=None):
    fig, axes = plt.subplots(1, 2, figsize=(11, 5.2), layout="constrained")
    colors = plt.cm.viridis(np.linspace(0.0, 0.85, len(nus)))
    for k, nu in enumerate(nus):
        for iv in (0, 1):
            cv = curves.get((iv, nu))
            if cv is None:
                continue
            for ax, q in zip(axes, ("N", "S")):
                lab = f"ν̄ = {nu}, {VARIANT_LABEL[iv]}" if q == "N" else None
                ax.plot(cv["x"], cv[q], STYLE[iv], color=colors[k], label=lab)
                ax.plot(cv["x"][0], cv[q][0], "o", mfc="white", color=colors[k], ms=5)
    xmin = min(cv["x"].min() for cv in curves.values())
    xmax = max(cv["x"].max() for cv in curves.values())
    if paper_terminus is not None:
        xmin = min(xmin, paper_terminus)
    ticks = [t for t in (4, 5, 6, 8, 10, 15, 20, 30, 40) if 0.9 * xmin <= t <= 1.1 * xmax]
    for ax, q, name in zip(axes, ("N", "S"), ("normal stress N", "shear stress S")):
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xticks(ticks)
        ax.xaxis.set_major_formatter(matplotlib.ticker.ScalarFormatter())
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_xlabel(r"$u_L/\sqrt{gd}$")
        ax.set_ylabel(f"{name} on the upper plate (Pa)")
        ax.grid(True, which="both", alpha=0.25)
        if paper_terminus is not None:
            ax.axvline(paper_terminus, color="0.4", ls=":", lw=1)
            ax.text(paper_terminus * 1.01, 0.98, f"paper's terminus\n{paper_terminus} (ν̄ = {nus[0]})",
                    transform=ax.get_xaxis_transform(), fontsize=7, color="0.3", va="top")
    fig.legend(*axes[0].get_legend_handles_labels(), loc="outside lower center", ncol=4, fontsize=8)
    axes[1].set_title("○ terminus of complete shearing (∂u/∂y = 0 at the lower plate)", fontsize=9)
    fig.suptitle(title, fontsize=10)
    fig.savefig(fname, dpi=130)
    plt.close(fig)


def plot_fig5(runs, sg, d, fnames, paper_terminus):
    colors = plt.cm.plasma(np.linspace(0.0, 0.75, len(FIG5_U)))
    specs = [("u", r"$u/\sqrt{gd}$", "(a) velocity"), ("T", r"$T/(gd)$", "(b) granular temperature"),
             ("pc", r"$p_c/\sigma_{yy}$", "(c) collisional share of the normal stress")]
    for (field, xlabel, title), fname in zip(specs, fnames):
        fig, ax = plt.subplots(figsize=(5.6, 4.8), constrained_layout=True)
        for iv in (0, 1):
            for k, r in enumerate(runs[iv]):
                y, v = with_walls(r, field)
                scale = {"u": sg, "T": sg * sg, "pc": 1.0}[field]
                x = r.u_L / sg
                lab = f"$u_L/\\sqrt{{gd}}$ = {x:.2f}, {VARIANT_LABEL[iv]}"
                ax.plot(v / scale, y / d, STYLE[iv], color=colors[k], label=lab)
                if field == "u" and iv == 0:
                    ax.annotate("", xy=(x, 0), xytext=(x, -0.06), xycoords=("data", "axes fraction"),
                                textcoords=("data", "axes fraction"),
                                arrowprops=dict(arrowstyle="->", color=colors[k]))
        if field == "u":
            ax.axvline(paper_terminus, color="0.4", ls=":", lw=1)
            ax.text(paper_terminus, 0.97, f" paper's terminus {paper_terminus}", fontsize=8, color="0.3",
                    transform=ax.get_xaxis_transform(), va="top")
            ax.set_xlim(0, 1.05 * max(r.u_L for rs in runs.values() for r in rs) / sg)
        if field == "pc":
            ax.set_xlim(0, 1)
        ax.set_xlabel(xlabel)
        ax.set_ylabel("height above the lower plate $y/d$")
        ax.set_title(f"Fig. 5{title}, glass, ν̄ = {NU_PROFILE}", fontsize=9)
        ax.grid(True, alpha=0.25)
        ax.legend(fontsize=7)
        fig.savefig(fname, dpi=130)
        plt.close(fig)


def plot_fig6(runs, sg, d, fname):
    fig, ax = plt.subplots(figsize=(5.8, 4.8), constrained_layout=True)
    colors = plt.cm.plasma(np.linspace(0.0, 0.75, len(runs)))
    for r, c in zip(runs, colors):
        y, T = with_walls(r, "T")
        top = r.wall["D_top"] - r.wall["W_top"]
        bot = r.wall["D_bottom"] - r.wall["W_bottom"]
        word = lambda v: "source" if v < 0 else "sink"  # noqa: E731
        x = r.u_L / sg
        lw = 2.2 if abs(x - PAPER_FIG6_SOURCE) < 1e-6 else 1.2
        ax.plot(T / sg ** 2, y / d, color=c, lw=lw,
                label=f"$u_L/\\sqrt{{gd}}$ = {x:.2f}: top {word(top)}, bottom {word(bot)}")
    ax.set_xlabel(r"granular temperature $T/(gd)$")
    ax.set_ylabel("height above the lower plate $y/d$")
    ax.set_title(f"Fig. 6: glass, $e_w$ = 0.9, Fr = 2e-37 Pa, ν̄ = {NU_PROFILE}\n"
                 f"paper: upper plate a PT source in all cases, lower plate only at {PAPER_FIG6_SOURCE}",
                 fontsize=9)
    ax.grid(True, alpha=0.25)
    ax.legend(fontsize=7, loc="best")
    fig.savefig(fname, dpi=130)
    plt.close(fig)


def grid_study(outdir, report):
    """Terminus at ν̄ = 0.522 against the number of points: FV operator and paper_fd."""
    from transient.solve import paper_fd

    mat = params.material("glass")
    sg = mat.sqrt_gd
    fv = {}
    for K in (11, 21, 41, 81):
        fv[K] = steady.terminus(mat, 0.522, points=K, uL_start=6.2 * sg)
    start = fv[21]
    fd = {1: {}, 2: {}}
    for order in (1, 2):
        for n in (11, 21, 31, 41, 61):
            fd[order][n] = paper_fd.terminus(mat, 0.522, points=n, wall_order=order, start=start)["uL_min"] / sg
    x = [fv[K]["uL_min"] / sg for K in (11, 21, 41, 81)]
    conv = x[-1] + (x[-1] - x[-2]) / 3
    fig, ax = plt.subplots(figsize=(6, 4.5), constrained_layout=True)
    ax.plot((11, 21, 41, 81), x, "o-", label="finite-volume operator (cells), 2nd-order walls")
    for order, mk in ((2, "s--"), (1, "^-")):
        ns = sorted(fd[order])
        ax.plot(ns, [fd[order][n] for n in ns], mk, label=f"vertex FD (points), order-{order} wall differences")
    ax.axhline(conv, color="k", lw=0.8, label=f"Richardson 41/81: {conv:.3f}")
    ax.axhline(PAPER_TERMINUS, color="0.4", ls=":", label=f"paper: {PAPER_TERMINUS}")
    for n in (11, 31):
        ax.axvline(n, color="0.85", lw=6, zorder=0)
    ax.set_xscale("log")
    ax.set_xticks([11, 21, 31, 41, 61, 81])
    ax.xaxis.set_major_formatter(matplotlib.ticker.ScalarFormatter())
    ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    ax.set_xlabel("grid points / cells across the layer")
    ax.set_ylabel(r"terminus $u_L/\sqrt{gd}$ at ν̄ = 0.522")
    ax.set_title("Grey bands: the paper's 11- and 31-point grids", fontsize=9)
    ax.legend(fontsize=7)
    ax.grid(True, which="both", alpha=0.25)
    fig.savefig(outdir / "terminus_grid.png", dpi=130)
    plt.close(fig)
    report["grid_study"] = {"fv": dict(zip(("11", "21", "41", "81"), x)), "fv_richardson": conv,
                            "fd_order1": {str(k): v for k, v in fd[1].items()},
                            "fd_order2": {str(k): v for k, v in fd[2].items()}}


# ---------------------------------------------------------------------------------- main
def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--outdir", type=Path, default=OUTDIR, help=f"output directory (default {OUTDIR})")
    ap.add_argument("--points", type=int, default=POINTS, help=f"cells for the stress curves (default {POINTS})")
    ap.add_argument("--profile-points", type=int, default=PROFILE_POINTS,
                    help=f"cells for the profiles of figs. 5, 6 (default {PROFILE_POINTS})")
    ap.add_argument("--per-decade", type=int, default=PER_DECADE,
                    help=f"points per decade of u_L on the stress curves (default {PER_DECADE})")
    ap.add_argument("--u-max", type=float, default=U_MAX, help=f"end of the stress curves, u_L/sqrt(gd) (default {U_MAX})")
    ap.add_argument("--grid-study", action="store_true", help="also terminus_grid.png (adds ~40 s CPU)")
    ap.add_argument("--with-partial", action="store_true",
                    help="afterwards run protocols/partial_figures.py (figures 8, 9) into the same directory")
    a = ap.parse_args(argv)
    outdir = a.outdir
    outdir.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    report = {"paper": {"terminus_0522": PAPER_TERMINUS, "fig6_lower_source": PAPER_FIG6_SOURCE}}

    # figures 3 and 4
    for fig, mat_key, nus in (("fig3", "glass", NU_GLASS), ("fig4", "polystyrene", NU_POLY)):
        curves = {}
        report[fig] = {}
        for iv, preset in enumerate(VARIANTS[mat_key]):
            mat = params.material(preset)
            for nu in nus:
                t = time.perf_counter()
                cv = stress_curve(mat, nu, a.points, a.u_max, a.per_decade)
                curves[(iv, nu)] = cv
                report[fig][f"{preset} nu={nu}"] = {"terminus": cv["terminus"], "N_terminus": cv["N_terminus"],
                                                    "S_terminus": cv["S_terminus"]}
                print(f"{fig} {preset:18s} nu={nu}: terminus u_L/sqrt(gd) = {cv['terminus']:.3f}, "
                      f"N = {cv['N_terminus']:.4g} Pa, S/N = {cv['S_terminus'] / cv['N_terminus']:.3f} "
                      f"({time.perf_counter() - t:.1f} s)", flush=True)
        title = {"fig3": "Fig. 3: complete shearing, glass beads (d = 1.8 mm), constant ν̄",
                 "fig4": "Fig. 4: complete shearing, polystyrene beads (d = 1.0 mm), constant ν̄"}[fig]
        fname = outdir / ("fig3_glass_stresses.png" if fig == "fig3" else "fig4_polystyrene_stresses.png")
        plot_stresses(curves, nus, title, fname, paper_terminus=PAPER_TERMINUS if fig == "fig3" else None)

    # figure 5
    t = time.perf_counter()
    g = params.material("glass")
    runs5 = {iv: profiles(params.material(p), NU_PROFILE, FIG5_U, a.profile_points,
                          x_terminus=report["fig3"][f"{p} nu={NU_PROFILE}"]["terminus"])
             for iv, p in enumerate(VARIANTS["glass"])}
    plot_fig5(runs5, g.sqrt_gd, g.d, [outdir / f"fig5{c}_{n}.png" for c, n in
                                      (("a", "velocity"), ("b", "temperature"), ("c", "pc_ratio"))], PAPER_TERMINUS)
    report["fig5"] = {VARIANTS["glass"][iv]: [dict(wall_summary(r), u_L_over_sqrt_gd=r.u_L / g.sqrt_gd)
                                              for r in rs] for iv, rs in runs5.items()}
    print(f"fig5: terminus on {a.profile_points} cells "
          f"{runs5[0][0].u_L / g.sqrt_gd:.3f} (table 2), {runs5[1][0].u_L / g.sqrt_gd:.3f} (Fr/100) "
          f"({time.perf_counter() - t:.1f} s)", flush=True)

    # figure 6
    t = time.perf_counter()
    m6 = params.material("glass-fig6")
    runs6 = profiles(m6, NU_PROFILE, FIG6_U, a.profile_points)
    plot_fig6(runs6, m6.sqrt_gd, m6.d, outdir / "fig6_temperature_ew09.png")
    report["fig6"] = [dict(wall_summary(r), u_L_over_sqrt_gd=r.u_L / m6.sqrt_gd) for r in runs6]
    for s in report["fig6"]:
        print(f"fig6 u_L/sqrt(gd) = {s['u_L_over_sqrt_gd']:.2f}: upper plate "
              f"{'source' if s['top_D_minus_W'] < 0 else 'sink'} (D-W = {s['top_D_minus_W']:.3g} W/m2), lower plate "
              f"{'source' if s['bottom_D_minus_W'] < 0 else 'sink'} (D-W = {s['bottom_D_minus_W']:.3g} W/m2)")
    print(f"fig6 ({time.perf_counter() - t:.1f} s)", flush=True)

    if a.grid_study:
        t = time.perf_counter()
        grid_study(outdir, report)
        print(f"grid study: {json.dumps(report['grid_study'], indent=None)} ({time.perf_counter() - t:.1f} s)")

    elapsed = time.perf_counter() - t0
    report["elapsed_s"] = elapsed
    report["settings"] = {"points": a.points, "profile_points": a.profile_points, "per_decade": a.per_decade,
                          "u_max": a.u_max}
    with open(outdir / "paper_figures.json", "w") as f:
        json.dump(report, f, indent=1, default=float)
    print(f"wrote figures 3, 4, 5a-c, 6 to {outdir} in {elapsed:.1f} s")

    if a.with_partial:
        script = ROOT / "protocols" / "partial_figures.py"
        if script.exists():
            subprocess.run([sys.executable, str(script), "--outdir", str(outdir)], check=True)
        else:
            print(f"--with-partial: {script} not found; skipped")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
