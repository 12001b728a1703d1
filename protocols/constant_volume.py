"""Constant-volume (Savage & Sayed) cell: depth held, N computed — complete shearing from the
transient (figures 3, 4) and partial shearing with N iterated until H matches (figures 10 and 11).

Part "complete" (figures 3 and 4). Glass beads (figure 3; ν̄ = 0.522, 0.507) and
polystyrene beads (figure 4; ν̄ = 0.524, 0.504), table 2 and the Fr/100 variant, in complete
shearing at fixed mean solids fraction: for four lower-plate speeds above each terminus the
sample is started from rest, the plate brought to speed in 0.2 s, and the run continued to
steady state; N(t) is whatever keeps the height fixed (volume mode). The settled N and S are
plotted on the steady solver's curves; a run that does not settle (glass-fr100 at ν̄ = 0.507,
7 √(gd): the cold sample never lifts the upper plate, README "Known limitations") is marked ×.
The 16 start-ups of each figure run as one sweep on the sweep engine (docs/sweeps.md; its
summaries are outputs/constant_volume_fig3.nc and _fig4.nc, the members' files in
outputs/constant_volume_fig3.d/ and _fig4.d/; re-running resumes). Writes
outputs/constant_volume.nc, outputs/constant_volume.png (figure 3) and
outputs/constant_volume_fig4.png. About 1 minute (half of it the 32 start-ups on 2 workers).

Part "partial" (figures 10 and 11). Overconsolidated samples (ν1 = 0.58, at rest) of the
glass (figure 10; ν̄ = 0.522, 0.507, 0.491, 0.477) and polystyrene beads (figure 11; ν̄ =
0.524, 0.504, 0.483, 0.461) of table 2. Savage & Sayed held the depth H_t = M_T/(ρ_p ν̄) and
adjusted the load; as in the paper (end of §3.3), for each u_L the load N is iterated
until the state reached from rest by raising u_L at that load has H = H_t:

* steady solver (transient.volume_partial.curve): quasi-static start from rest
  (transient.partial.from_rest), root in ln N; 11 speeds u_L/√(gd) = 30 … 1.6 per ν̄. Below
  the lowest speed of each curve no load gives a shear layer dilated enough (reported);
* transient: at six (u_L, ν̄) per figure, the locked-layer model at constant load N_k from
  rest, u_L ramped over 10 s and held until steady (transient.staircase), the settled H_k
  read, and N iterated by secant on ln N from the steady solver's N until
  |H − H_t|/H_t < 1e-4 (each iterate a fresh run from rest; 1–2 runs of about 1 s each);
* for comparison the complete-shearing curves of figures 3 and 4 (steady, constant ν̄):
  dashed with table 2's Fr, dotted with Fr/100 (docs/model.md §11.2).

The paper quotes no numbers for figures 10 and 11 (only Savage & Sayed's data points, which
are not reproduced here), so none are marked. Writes outputs/constant_volume_partial.nc
(curves and transient points, SI), outputs/fig10_transient.png, outputs/fig11_transient.png.
About 5 minutes (≈ 4.4 min of steady curves, ≈ 20 s of transient runs).

Whole script (--part all, the default): about 5–6 minutes on a 2-core machine (measured
6.4 min on a machine loaded by other sessions: 57 s complete part, 262 s steady curves, 52 s
transient points, 30 s of which the first use of the locked layer compiling into a cold numba
cache; the script prints the measured times; the complete part alone 26 s on the quiet machine). ``--quick``: 4 speeds per curve, 2 transient points per figure (~2 min).

Usage::

    python3 protocols/constant_volume.py [--part complete|partial|all] [--quick] [--out DIR]
"""

import argparse
import math
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import matplotlib.ticker
from matplotlib.lines import Line2D
import numpy as np
import xarray as xr

from transient.solve import steady
from transient.experiments import volume_partial as vp
from transient.physics.params import material
from transient.experiments.sweep import load_sweep, run_sweep

# parameters: complete shearing (figure 3) ---------------------------------------------
COMPLETE_FIGURES = {  # figure -> (presets: table 2 and Fr/100, ν̄ values, u_L/√(gd) above each terminus)
    "fig3": (("glass", "glass-fr100"), (0.522, 0.507), (7.0, 10.0, 15.0, 20.0)),       # termini 5.9, 6.6
    "fig4": (("polystyrene", "polystyrene-fr100"), (0.524, 0.504), (10.0, 13.0, 16.0, 20.0)),  # 7.9, 9.2
}
POINTS = 16

# parameters: partial shearing (figures 10, 11) -------------------------------------------
FIGURES = {  # figure -> (preset, its Fr/100 variant, ν̄ of Savage & Sayed's runs)
    "fig10": ("glass", "glass-fr100", (0.522, 0.507, 0.491, 0.477)),
    "fig11": ("polystyrene", "polystyrene-fr100", (0.524, 0.504, 0.483, 0.461)),
}
PARTIAL_SPEEDS = (30.0, 20.0, 12.0, 8.0, 5.0, 3.5, 3.0, 2.5, 2.0, 1.8, 1.6)  # u_L/sqrt(gd), steady curves
COMPLETE_SPEEDS = np.geomspace(30.0, 4.0, 15)                       # u_L/sqrt(gd), figs 3/4 curves
TRANSIENT_POINTS = {  # figure -> (ν̄, u_L/sqrt(gd)); speeds taken from PARTIAL_SPEEDS
    "fig10": [(0.522, 2.5), (0.522, 5.0), (0.522, 12.0), (0.507, 8.0), (0.491, 5.0), (0.477, 20.0)],
    "fig11": [(0.524, 2.5), (0.524, 5.0), (0.524, 12.0), (0.504, 8.0), (0.483, 5.0), (0.461, 20.0)],
}
QUICK_SPEEDS = (20.0, 8.0, 3.5, 2.0)
QUICK_POINTS = {"fig10": [(0.522, 8.0), (0.491, 3.5)], "fig11": [(0.524, 8.0), (0.483, 3.5)]}
PARTIAL_CELLS = 24     # cells of the shear layer, steady and transient alike
RAMP = 10.0            # s, u_L from 0 to its value (slow: a fast ramp overshoots S, uL_hysteresis.py)
T_LEVEL = 30.0         # s, longest hold after the ramp
HTOL = 1e-4            # |H/H_t - 1| accepted for a transient point
TITLES = {"fig10": "Fig. 10: partial shearing at constant ν̄, glass beads (d = 1.8 mm), ν1 = 0.58",
          "fig11": "Fig. 11: partial shearing at constant ν̄, polystyrene beads (d = 1.0 mm), ν1 = 0.58"}


# ---------------------------------------------------------------------------------------
# part 1: complete shearing, transient in volume mode (figure 3)

def complete_sweep(presets, nus, speeds) -> str:
    """The sweep of one figure: preset (table 2, Fr/100) x nu_mean x u_L/sqrt(gd) (zipped with its u_L history)."""
    sqrt_gd = material(presets[0]).sqrt_gd  # the two presets of a figure share d and g
    tables = [[[0.0, 0.0], [0.2, sp * sqrt_gd]] for sp in speeds]
    return f"""set = ["run.points={POINTS}"]
final = ["gap"]
[scene.cell]
mode = "volume"
nu_mean = {nus[0]}
N = 1000.0
[scene.history]
u_L = {tables[0]}
[zip]
speed = ["history.u_L", "label.speed"]
[sweep]
"material.preset" = {list(presets)}
"cell.nu_mean" = {list(nus)}
"history.u_L" = {tables}
"label.speed" = {list(speeds)}
""".replace("'", '"')


def run_complete(out: Path, workers=None):
    """Figures 3 (glass) and 4 (polystyrene): settled volume-mode transients on the steady curves.

    The 16 start-ups of each figure run as one sweep (transient.experiments.sweep) and the
    figure is drawn from its summary, outputs/constant_volume_<fig>.nc."""
    rows = []
    for fig_name, (presets, nus, speeds) in COMPLETE_FIGURES.items():
        res = run_sweep(load_sweep(text=complete_sweep(presets, nus, speeds)), out / f"constant_volume_{fig_name}.nc",
                        workers=workers, progress=False)
        sm = res.dataset
        fig, ax = plt.subplots(1, 2, figsize=(12, 5), constrained_layout=True)
        for pi, preset in enumerate(presets):
            mat = material(preset)
            for ci, nu in enumerate(nus):
                c = f"C{ci}"
                ls = "-" if pi == 0 else "--"
                grid = np.linspace(speeds[0], speeds[-1], 14) * mat.sqrt_gd
                guess = None
                NN, SS = [], []
                for u in grid:
                    r = steady.solve_complete(mat, float(u), nu_mean=nu, points=POINTS, guess=guess)
                    guess = r
                    NN.append(r.N)
                    SS.append(r.S)
                ax[0].semilogy(grid / mat.sqrt_gd, NN, c=c, ls=ls, label=f"steady, {preset}, ν̄ = {nu}")
                ax[1].semilogy(grid / mat.sqrt_gd, SS, c=c, ls=ls)
                for si, sp in enumerate(speeds):
                    m = sm.isel(material_preset=pi, cell_nu_mean=ci, speed=si)
                    N_end, S_end, status = float(m.N), float(m.S), str(m.status.values)
                    gap = float(m.gap) / mat.d
                    try:
                        N_ref = steady.solve_complete(mat, sp * mat.sqrt_gd, nu_mean=nu, points=POINTS).N
                    except steady.NoSolution:
                        N_ref = math.nan
                    dN = abs(N_end / N_ref - 1.0)
                    rows.append((fig_name, preset, nu, sp, N_end, S_end, status, gap, N_ref, dN))
                    print(f"{fig_name} {preset:18s} nu = {nu}  u_L/sqrt(gd) = {sp:5.1f}: N = {N_end:10.4g} Pa, "
                          f"S = {S_end:10.4g} Pa, |N/N_steady - 1| = {dN:.1e}  ({status}"
                          + (f"; the sample does not fill the cell: gap {gap:.3f} d" if gap > 1e-6 else "") + ")",
                          flush=True)
                    mk = "o" if pi == 0 else "s"
                    if status == "steady":
                        ax[0].plot([sp], [N_end], mk, mfc="none", mec=c)
                        ax[1].plot([sp], [S_end], mk, mfc="none", mec=c)
                    else:  # not settled (a cold sample that never lifts the plate): marked at the axis
                        for a in ax:
                            a.plot([sp], [0.0], "x", c=c, clip_on=False, transform=a.get_xaxis_transform())
        ax[0].set_ylabel(r"normal stress $N$ on the upper plate (Pa)")
        ax[1].set_ylabel(r"shear stress $S$ on the upper plate (Pa)")
        for x in ax:
            x.set_xlabel(r"$u_L/\sqrt{gd}$")
            x.grid(alpha=0.3, which="both")
        ax[0].legend(fontsize=8)
        ax[0].set_title("lines: steady solver (— table 2 Fr, -- Fr/100); ○ □ settled transient (volume mode); "
                        "× not settled", fontsize=8)
        what = "glass (d = 1.8 mm)" if fig_name == "fig3" else "polystyrene (d = 1.0 mm)"
        fig.suptitle(f"Fig. {fig_name[3:]}: complete shearing at constant ν̄, {what}, from the transient")
        name = "constant_volume.png" if fig_name == "fig3" else "constant_volume_fig4.png"
        fig.savefig(out / name, dpi=110)
        plt.close(fig)
        print(f"wrote {out / name} ({len(res.dataset.S.values.ravel())} start-ups, {res.skipped} from an earlier "
              f"run: {res.wall_time_s:.0f} s)")
    arr = list(zip(*rows))
    xr.Dataset({
        "N": ("run", list(arr[4]), {"units": "Pa", "long_name": "settled normal load"}),
        "S": ("run", list(arr[5]), {"units": "Pa", "long_name": "settled shear stress"}),
        "gap": ("run", [g * 1.0 for g in arr[7]], {"units": "1", "long_name": "(H_target - H)/d at the end"}),
        "N_steady": ("run", list(arr[8]), {"units": "Pa", "long_name": "steady solver's N at the same speed"}),
        "rel_N": ("run", list(arr[9]), {"units": "1", "long_name": "|N/N_steady - 1| (smoothing O(eps^2) + settling)"}),
    }, coords={"figure": ("run", list(arr[0])), "preset": ("run", list(arr[1])),
               "nu_mean": ("run", list(arr[2]), {"units": "1", "long_name": "mean solids fraction"}),
               "speed": ("run", list(arr[3]), {"units": "1", "long_name": "u_L/sqrt(g d)"}),
               "status": ("run", list(arr[6]))}).to_netcdf(out / "constant_volume.nc", engine="netcdf4")


# ---------------------------------------------------------------------------------------
# part 2: partial shearing, N iterated (figures 10 and 11)

def steady_curves(fig_key, speeds):
    """Partial-shearing curves (volume_partial.curve) and complete-shearing curves (both Fr)."""
    preset, preset_fr, nus = FIGURES[fig_key]
    mat, mat_fr = material(preset), material(preset_fr)
    sg = mat.sqrt_gd
    partial_c, complete_c, complete_fr = {}, {}, {}
    top = None
    for nu in nus:
        t = time.perf_counter()
        vs = vp.curve(mat, nu, np.asarray(speeds) * sg, points=PARTIAL_CELLS, N_guess=top)
        partial_c[nu] = vs
        top = vs[0].N if vs[0].regime != "none" else top  # a start for the next ν̄'s top speed
        ok = [v for v in vs if v.regime != "none"]
        end = min(v.u_L for v in ok) / sg if ok else math.nan
        none = [v for v in vs if v.regime == "none" and not v.reason.startswith("not attempted")]
        print(f"{fig_key} {preset} nu = {nu}: {len(ok)} speeds solved, lowest u_L/sqrt(gd) = {end:.3g}"
              + (f"; none at {none[0].u_L / sg:.3g}: {none[0].reason}" if none else "")
              + f" ({time.perf_counter() - t:.1f} s)", flush=True)
        for v in ok:
            print(f"    u_L/sqrt(gd) = {v.u_L / sg:5.2f}: {v.regime:8s} N = {v.N:10.4g} Pa, S = {v.S:10.4g} Pa, "
                  f"M_s/M_T = {v.M_s / mat.M_T:.4f}, |H/H_t - 1| = {abs(v.residual):.1e}", flush=True)
        complete_c[nu] = steady.complete_curve(mat, nu, COMPLETE_SPEEDS * sg, points=PARTIAL_CELLS)
        complete_fr[nu] = steady.complete_curve(mat_fr, nu, COMPLETE_SPEEDS * sg, points=PARTIAL_CELLS)
    return mat, partial_c, complete_c, complete_fr


def transient_points(fig_key, mat, partial_c, pts):
    """Transient points: N iterated on constant-load locked-layer runs from rest (volume_partial)."""
    sg = mat.sqrt_gd
    res = []
    for nu, x in pts:
        st = next(v for v in partial_c[nu] if abs(v.u_L / sg - x) < 1e-9)
        if st.regime == "none":
            print(f"{fig_key} nu = {nu}, u_L/sqrt(gd) = {x}: no steady state to start from ({st.reason})")
            continue
        t = time.perf_counter()
        p = vp.transient_volume(mat, st.u_L, nu, st.N, slope=st.dlnH_dlnN, htol=HTOL, points=PARTIAL_CELLS,
                                ramp=RAMP, t_level=T_LEVEL)
        res.append((st, p))
        print(f"{fig_key} transient nu = {nu}, u_L/sqrt(gd) = {x:5.2f}: N = {p.N:.5g} Pa (steady {st.N:.5g}, "
              f"{p.N / st.N - 1:+.2%}), S = {p.S:.5g} Pa ({p.S / st.S - 1:+.2%}), M_s/M_T = {p.M_s / mat.M_T:.4f} "
              f"(steady {st.M_s / mat.M_T:.4f}), H/H_t - 1 = {p.residual:+.1e}, {len(p.iterations)} runs, "
              f"settled = {p.settled} ({time.perf_counter() - t:.1f} s)", flush=True)
    return res


def plot_partial(fig_key, mat, speeds, partial_c, complete_c, complete_fr, points, path):
    """Figure 10/11: N and S (Pa) against u_L/sqrt(gd), log-log as figures 3/4, plus M_s/M_T."""
    _, _, nus = FIGURES[fig_key]
    sg = mat.sqrt_gd
    fig, axes = plt.subplots(1, 3, figsize=(15, 5.4), layout="constrained")
    colors = plt.cm.viridis(np.linspace(0.0, 0.85, len(nus)))
    col = dict(zip(nus, colors))
    for nu in nus:
        c = col[nu]
        ok = [v for v in partial_c[nu] if v.regime != "none"]
        x = np.array([v.u_L / sg for v in ok])
        o = np.argsort(x)
        for ax, q in zip(axes, ("N", "S", "M_s")):
            y = np.array([getattr(v, q) for v in ok]) / (mat.M_T if q == "M_s" else 1.0)
            ax.plot(x[o], y[o], "-", color=c, marker=".", ms=5)
        for cc, ls, lab in ((complete_c[nu], "--", "complete, table 2 Fr"), (complete_fr[nu], ":", "complete, Fr/100")):
            xc = np.concatenate([[cc["uL_min"] / sg], cc["u_L"] / sg])
            for ax, q in zip(axes[:2], ("N", "S")):
                yc = np.concatenate([[cc[q + "_min"]], cc[q]])
                m = np.isfinite(yc)
                o = np.argsort(xc[m])
                ax.plot(xc[m][o], yc[m][o], ls, color=c, lw=1.1)
                if math.isfinite(cc["uL_min"]):
                    ax.plot(cc["uL_min"] / sg, cc[q + "_min"], "o", mfc="white", color=c, ms=4)
    for st, p in points:
        c = col[p.nu_mean]
        for ax, q in zip(axes, ("N", "S", "M_s")):
            y = getattr(p, q) / (mat.M_T if q == "M_s" else 1.0)
            ax.plot(p.u_L / sg, y, "D", mfc="none", mec="k", ms=9, mew=1.2)
            ax.plot(p.u_L / sg, y, "D", color=c, ms=4)
    # legend: colour = ν̄, line style / marker = what was computed
    handles = [Line2D([], [], color=col[nu], lw=3, label=f"ν̄ = {nu}") for nu in nus]
    handles += [Line2D([], [], color="k", marker=".", label="partial shearing from rest, steady solver"),
                Line2D([], [], color="k", ls="--", lw=1.1, label="complete shearing (figs. 3/4), table 2 Fr"),
                Line2D([], [], color="k", ls=":", lw=1.1, label="complete shearing, Fr/100"),
                Line2D([], [], ls="none", marker="D", mfc="none", mec="k", ms=9,
                       label=r"transient, $N$ iterated until $H = H_t$")]
    for ax, name in zip(axes, ("normal stress $N$ on the upper plate (Pa)", "shear stress $S$ on the upper plate (Pa)",
                               "shearing mass $M_s/M_T$ (not in the paper)")):
        ax.set_xscale("log")
        if ax is not axes[2]:
            ax.set_yscale("log")
        ax.set_xticks([t for t in (1.5, 2, 3, 5, 8, 10, 15, 20, 30) if min(speeds) * 0.9 <= t <= 31])
        ax.xaxis.set_major_formatter(matplotlib.ticker.FormatStrFormatter("%g"))
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_xlabel(r"$u_L/\sqrt{gd}$")
        ax.set_ylabel(name)
        ax.grid(True, which="both", alpha=0.25)
    axes[2].set_ylim(0, None)
    axes[1].set_title("○ terminus of complete shearing; no partial solution left of each solid curve", fontsize=9)
    fig.legend(handles=handles, loc="outside lower center", ncol=4, fontsize=8)
    fig.suptitle(TITLES[fig_key], fontsize=10)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def run_partial(out: Path, quick: bool):
    """Figures 10 and 11: steady curves, transient points, netCDF and PNGs."""
    speeds = QUICK_SPEEDS if quick else PARTIAL_SPEEDS
    pts_all = QUICK_POINTS if quick else TRANSIENT_POINTS
    t0 = time.perf_counter()
    curves, points, walls = {}, {}, {}
    for key in FIGURES:
        t = time.perf_counter()
        mat, pc, cc, cf = steady_curves(key, speeds)
        walls[key + "_steady"] = time.perf_counter() - t
        t = time.perf_counter()
        pts = transient_points(key, mat, pc, [(nu, x) for nu, x in pts_all[key] if x in speeds])
        walls[key + "_transient"] = time.perf_counter() - t
        curves[key], points[key] = (mat, pc, cc, cf), pts
        path = out / f"{key}_transient.png"
        plot_partial(key, mat, speeds, pc, cc, cf, pts, path)
        print(f"wrote {path} (steady {walls[key + '_steady']:.0f} s, transient {walls[key + '_transient']:.0f} s)",
              flush=True)
    write_partial(out / "constant_volume_partial.nc", speeds, curves, points, time.perf_counter() - t0)


def write_partial(path: Path, speeds, curves, points, wall):
    """netCDF (SI) of the steady curves (curve × speed), complete-shearing curves and transient points."""
    cur_mat, cur_nu, cur_Ht = [], [], []
    fields = {k: [] for k in ("u_L", "N", "S", "H", "M_s", "Delta", "residual", "regime")}
    comp = {k: [] for k in ("N_c", "S_c", "N_c_fr100", "S_c_fr100", "term", "term_fr100")}
    reasons, lowest = [], []
    for key, (mat, pc, cc, cf) in curves.items():
        for nu, vs in pc.items():
            cur_mat.append(mat.name)
            cur_nu.append(nu)
            cur_Ht.append(vp.H_target(mat, nu))
            for k in fields:
                if k == "regime":
                    fields[k].append([{"none": 0, "partial": 1, "complete": 2}[v.regime] for v in vs])
                else:
                    fields[k].append([getattr(v, k) for v in vs])
            first_none = next((v for v in vs if v.regime == "none" and not v.reason.startswith("not")), None)
            reasons.append(first_none.reason if first_none else "")
            lowest.append(min([v.u_L / mat.sqrt_gd for v in vs if v.regime != "none"], default=math.nan))
            comp["N_c"].append(cc[nu]["N"])
            comp["S_c"].append(cc[nu]["S"])
            comp["N_c_fr100"].append(cf[nu]["N"])
            comp["S_c_fr100"].append(cf[nu]["S"])
            comp["term"].append(cc[nu]["uL_min"] / mat.sqrt_gd)
            comp["term_fr100"].append(cf[nu]["uL_min"] / mat.sqrt_gd)
    P = [(curves[key][0], st, p) for key in points for st, p in points[key]]
    nit = max([len(p.iterations) for _, _, p in P] + [1])
    it_N = np.full((len(P), nit), np.nan)
    it_H = np.full((len(P), nit), np.nan)
    for i, (_, _, p) in enumerate(P):
        for j, rec in enumerate(p.iterations):
            it_N[i, j], it_H[i, j] = rec[0], rec[1]
    cs = ("curve", "speed")
    ds = xr.Dataset(
        {
            "u_L": (cs, fields["u_L"], {"units": "m s-1", "long_name": "lower-plate speed"}),
            "N": (cs, fields["N"], {"units": "Pa", "long_name": "normal load for H = H_target (steady, partial shearing from rest)"}),
            "S": (cs, fields["S"], {"units": "Pa", "long_name": "shear stress on the upper plate (steady)"}),
            "H": (cs, fields["H"], {"units": "m", "long_name": "sample height at the root (steady)"}),
            "M_s": (cs, fields["M_s"], {"units": "kg m-2", "long_name": "shearing mass (steady)"}),
            "Delta": (cs, fields["Delta"], {"units": "m", "long_name": "shear-layer thickness (steady)"}),
            "residual": (cs, fields["residual"], {"units": "1", "long_name": "H/H_target - 1 at the root"}),
            "regime": (cs, np.array(fields["regime"], dtype=np.int8),
                       {"units": "1", "long_name": "0: no solution, 1: partial shearing, 2: complete shearing"}),
            "no_solution_reason": ("curve", reasons, {"long_name": "why the highest speed without a solution has none"}),
            "lowest_speed": ("curve", lowest, {"units": "1", "long_name": "lowest u_L/sqrt(g d) of the grid with a solution"}),
            "N_complete": (("curve", "cspeed"), comp["N_c"], {"units": "Pa", "long_name": "complete shearing at nu_mean, table 2 Fr (NaN below the terminus)"}),
            "S_complete": (("curve", "cspeed"), comp["S_c"], {"units": "Pa", "long_name": "complete shearing at nu_mean, table 2 Fr"}),
            "N_complete_fr100": (("curve", "cspeed"), comp["N_c_fr100"], {"units": "Pa", "long_name": "complete shearing at nu_mean, Fr/100"}),
            "S_complete_fr100": (("curve", "cspeed"), comp["S_c_fr100"], {"units": "Pa", "long_name": "complete shearing at nu_mean, Fr/100"}),
            "terminus_complete": ("curve", comp["term"], {"units": "1", "long_name": "terminus of complete shearing u_L/sqrt(g d), table 2 Fr"}),
            "terminus_complete_fr100": ("curve", comp["term_fr100"], {"units": "1", "long_name": "terminus of complete shearing u_L/sqrt(g d), Fr/100"}),
            "N_transient": ("point", [p.N for _, _, p in P], {"units": "Pa", "long_name": "load found by iterating constant-load transient runs from rest"}),
            "S_transient": ("point", [p.S for _, _, p in P], {"units": "Pa", "long_name": "settled shear stress of the accepted run"}),
            "H_transient": ("point", [p.H for _, _, p in P], {"units": "m", "long_name": "settled height of the accepted run"}),
            "M_s_transient": ("point", [p.M_s for _, _, p in P], {"units": "kg m-2", "long_name": "settled shearing mass"}),
            "Delta_transient": ("point", [p.Delta for _, _, p in P], {"units": "m", "long_name": "settled shear-layer thickness"}),
            "settled": ("point", np.array([int(p.settled) for _, _, p in P], dtype=np.int8), {"units": "1", "long_name": "1 if the accepted run met the steady criterion"}),
            "converged": ("point", np.array([int(p.converged) for _, _, p in P], dtype=np.int8), {"units": "1", "long_name": "1 if |H/H_target - 1| < htol"}),
            "runs": ("point", [len(p.iterations) for _, _, p in P], {"units": "1", "long_name": "transient runs of the iteration"}),
            "wall_transient": ("point", [p.wall for _, _, p in P], {"units": "s", "long_name": "wall time of the iteration"}),
            "N_iterate": (("point", "iteration"), it_N, {"units": "Pa", "long_name": "load of each run"}),
            "H_iterate": (("point", "iteration"), it_H, {"units": "m", "long_name": "settled height of each run"}),
            "N_steady": ("point", [st.N for _, st, _ in P], {"units": "Pa", "long_name": "steady solver's N at the same point"}),
            "S_steady": ("point", [st.S for _, st, _ in P], {"units": "Pa", "long_name": "steady solver's S at the same point"}),
            "M_s_steady": ("point", [st.M_s for _, st, _ in P], {"units": "kg m-2", "long_name": "steady solver's M_s at the same point"}),
        },
        coords={
            "curve_material": ("curve", cur_mat, {"long_name": "material preset"}),
            "curve_nu_mean": ("curve", cur_nu, {"units": "1", "long_name": "mean solids fraction"}),
            "H_target": ("curve", cur_Ht, {"units": "m", "long_name": "M_T/(rho_p nu_mean)"}),
            "speed": ("speed", list(speeds), {"units": "1", "long_name": "u_L/sqrt(g d)"}),
            "cspeed": ("cspeed", list(COMPLETE_SPEEDS), {"units": "1", "long_name": "u_L/sqrt(g d) of the complete-shearing curves"}),
            "point_material": ("point", [m.name for m, _, _ in P], {"long_name": "material preset"}),
            "point_nu_mean": ("point", [p.nu_mean for _, _, p in P], {"units": "1", "long_name": "mean solids fraction"}),
            "point_u_L": ("point", [p.u_L for _, _, p in P], {"units": "m s-1", "long_name": "lower-plate speed"}),
            "point_H_target": ("point", [p.H_target for _, _, p in P], {"units": "m", "long_name": "M_T/(rho_p nu_mean)"}),
        },
        attrs={"description": "Johnson & Jackson (1987) figures 10 and 11: partial shearing at constant volume, "
                              "N iterated so that H = H_target; steady solver and locked-layer transient",
               "preparation": "overconsolidated, nu1 = 0.58, from rest", "points": PARTIAL_CELLS,
               "ramp_s": RAMP, "t_level_s": T_LEVEL, "htol": HTOL, "wall_time_s": wall},
    )
    ds.to_netcdf(path, engine="netcdf4")
    print(f"wrote {path} ({wall:.0f} s)")


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                epilog="See the module docstring for what is simulated and the run times.")
    p.add_argument("--part", choices=("complete", "partial", "all"), default="all",
                   help="complete shearing (figures 3, 4), partial shearing (figures 10, 11) or both (default)")
    p.add_argument("--quick", action="store_true",
                   help="partial part only: 4 speeds per curve, 2 transient points per figure")
    p.add_argument("--out", default="outputs", help="output directory")
    a = p.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    if a.part in ("complete", "all"):
        run_complete(out)
        print(f"complete shearing part: {time.perf_counter() - t0:.0f} s", flush=True)
    if a.part in ("partial", "all"):
        t1 = time.perf_counter()
        run_partial(out, a.quick)
        print(f"partial shearing part: {time.perf_counter() - t1:.0f} s", flush=True)
    print(f"total {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
