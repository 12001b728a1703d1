"""Figures: one shared style, the summary figure of a run, and plots the protocols share.

Style (:func:`style`, used by every figure of the package and the protocols): the Okabe–Ito
colour-blind-safe palette (:data:`PALETTE`) for categories, a sequential colour-blind-safe
map (viridis, :func:`time_colors`) for profiles ordered in time, line styles and markers
that tell curves apart where they coincide (:data:`LINESTYLES`, :data:`MARKERS`), fonts sized
for a figure shown about 900 px wide (the README's width), legends outside the axes
(:func:`legend_outside`). Axis labels are a symbol with its unit: ``$u_L$ (m/s)``, ``$H/d$``.

:func:`summary_figure` is the picture ``transient run`` writes next to its data file (and the
README's first figure): the driving u_L(t) (and N(t) where it varies), S(t), H(t), for a
locked layer M_s/M_T and Δ/d, and the u, T, ν profiles at records picked where the run
changes most (:func:`changing_records`), so the start-up is shown rather than the settled
state six times.
"""

from __future__ import annotations

import contextlib
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.ticker  # noqa: E402
import numpy as np  # noqa: E402
from cycler import cycler  # noqa: E402

# Okabe & Ito (2008), in the order used for categories: blue, vermillion, bluish green,
# orange, reddish purple, sky blue, black (yellow left out: unreadable on white)
PALETTE = ["#0072B2", "#D55E00", "#009E73", "#E69F00", "#CC79A7", "#56B4E9", "#000000"]
LINESTYLES = ["-", "--", "-.", ":"]
MARKERS = ["o", "s", "^", "D", "v", "P"]

RC = {
    "axes.prop_cycle": cycler(color=PALETTE),
    "font.size": 12, "axes.titlesize": 12, "axes.labelsize": 13, "xtick.labelsize": 11, "ytick.labelsize": 11,
    "legend.fontsize": 11, "figure.titlesize": 14,
    "axes.grid": True, "grid.alpha": 0.3, "lines.linewidth": 1.8, "lines.markersize": 6,
    "legend.frameon": False, "figure.constrained_layout.use": True,
    "savefig.dpi": 110, "figure.dpi": 110, "axes.spines.top": False, "axes.spines.right": False,
}


def style():
    """Context manager applying the package's figure style (``with style(): ...``)."""
    return plt.rc_context(RC)


def time_colors(n: int) -> list:
    """``n`` colours of the viridis map (colour-blind safe, monotone in lightness) from early
    (dark blue) to late (green-yellow), for profiles at increasing times."""
    cmap = plt.get_cmap("viridis")
    return [cmap(x) for x in np.linspace(0.0, 0.85, max(n, 1))]


def legend_outside(where, handles=None, labels=None, *, side: str = "right", ncol: int = 1, title: str | None = None):
    """A legend outside the data: for an Axes, to its right (``side="right"``) or below it
    (``"bottom"``); for a Figure, beside or below all its axes (constrained layout makes room)."""
    kw = {"title": title, "ncol": ncol}
    if handles is not None:
        kw["handles"] = handles
        if labels is not None:
            kw["labels"] = labels
    if isinstance(where, plt.Figure):
        loc = "outside right upper" if side == "right" else "outside lower center"
        return where.legend(loc=loc, **kw)
    if side == "right":
        return where.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0, **kw)
    return where.legend(loc="upper center", bbox_to_anchor=(0.5, -0.18), borderaxespad=0.0, **kw)


def save(fig, path: str | Path) -> Path:
    """Write ``fig`` as PNG and close it."""
    path = Path(path)
    fig.savefig(path)
    plt.close(fig)
    return path


# ----------------------------------------------------------------------------------------
# the summary figure of a run

def changing_records(ds, n: int = 7) -> np.ndarray:
    """Indices of ``n`` records (fewer if they coincide) spaced evenly in arc length along the
    run's path through (u_L, N, S, H, M_s, mean ln T), each normalised by its range: records
    are taken where the run changes (start-up, ramps, yield), not evenly in time. The first
    and the last record are always included."""
    nt = ds.sizes["time"]
    if nt <= n:
        return np.arange(nt)
    cols = []
    for k in ("u_L", "N", "S", "H", "M_s"):
        if k in ds:
            cols.append(np.asarray(ds[k].values, float))
    if "lnT" in ds:
        cols.append(np.asarray(ds["lnT"].values, float).mean(axis=1))
    steps = np.zeros(nt - 1)
    for c in cols:
        span = np.nanmax(c) - np.nanmin(c)
        if span > 1e-9 * max(1.0, np.nanmax(np.abs(c))):
            steps += (np.diff(c) / span) ** 2
    s = np.concatenate([[0.0], np.cumsum(np.sqrt(steps))])
    if s[-1] <= 0:
        return np.unique(np.linspace(0, nt - 1, n).round().astype(int))
    for m in range(n, 20 * n):  # denser targets until n distinct records: more where the run changes
        idx = np.unique(np.concatenate([[0], np.searchsorted(s, np.linspace(0.0, s[-1], m)).clip(0, nt - 1),
                                        [nt - 1]]))
        if idx.size >= n:
            break
    return idx


def _varies(v: np.ndarray) -> bool:
    v = np.asarray(v, float)
    return bool(np.nanmax(v) - np.nanmin(v) > 1e-6 * max(np.nanmax(np.abs(v)), 1e-30))


def _scene(ds):
    """The scene of a run file (None if it cannot be rebuilt)."""
    try:
        from .scene import load_scene

        return load_scene(text=ds.attrs["scene_base"], sets=json.loads(ds.attrs.get("scene_sets", "[]")))
    except Exception:  # noqa: BLE001 - a figure of a file from another version still draws
        return None


def _history_text(table, sym: str, unit: str, t_fmt: str = "{:g}") -> str:
    """'u_L: 0 → 1.2 m/s in 0.2 s' for a ramp, 'u_L = 1.2 m/s' for a constant, else the values."""
    if table is None:
        return ""
    tab = [list(map(float, r)) for r in table]
    if len(tab) == 1 or all(r[1] == tab[0][1] for r in tab):
        return f"{sym} = {tab[0][1]:g} {unit}"
    if len(tab) == 2:
        (t0, v0), (t1, v1) = tab
        return f"{sym}: {v0:g} → {v1:g} {unit} in {t1 - t0:g} s"
    return f"{sym}: " + " → ".join(f"{r[1]:g}" for r in tab) + f" {unit}"


def summary_title(ds) -> str:
    """Title of a run's figure: material, preparation, load (or volume), speed, cells, status."""
    name = str(ds.attrs.get("material_name", "material"))
    d = float(ds.attrs.get("material_d", np.nan))
    sc = _scene(ds)
    parts = [f"{name} beads, d = {d * 1e3:.3g} mm" if name in ("glass", "polystyrene") else f"{name}, d = {d * 1e3:.3g} mm"]
    uL = N = None
    if sc is not None:
        hist = sc.data.get("history", {})
        uL, N = hist.get("u_L"), hist.get("N")
        prep = sc.data["initial"].get("preparation", "none")
        if prep != "none":
            nu1 = sc.data["initial"].get("nu1", ds.attrs.get("material_nu1"))
            parts.append(f"{prep} (ν₁ = {float(nu1):g})" if prep != "profile" else "layered preparation")
        if sc.data["cell"].get("mode") == "volume":
            c = sc.data["cell"]
            parts.append(f"constant volume (ν̄ = {c['nu_mean']:g})" if "nu_mean" in c else f"constant volume (H = {c['H']:g} m)")
            N = None
    if N is None and not _varies(ds.N.values) and ds.attrs.get("mode", "load") == "load":
        N = [[0.0, float(ds.N.values[0])]]
    if isinstance(N, (int, float)):
        N = [[0.0, float(N)]]
    if isinstance(uL, (int, float)):
        uL = [[0.0, float(uL)]]
    if uL is None:
        uL = [[0.0, float(ds.u_L.values[-1])]]
    line1 = ", ".join(parts + [x for x in (_history_text(N, "N", "Pa"), _history_text(uL, "$u_L$", "m/s")) if x])
    status = str(ds.attrs.get("status", "?"))
    t_end = float(ds.time.values[-1])
    line2 = f"{int(ds.attrs.get('points', ds.sizes.get('cell', 0)))} cells, {status} at t = {t_end:.4g} s"
    return line1 + "\n" + line2


def draw_summary(ds, steady_values: dict | None = None):
    """The summary figure of a run dataset (see :func:`summary_figure`); returns the Figure."""
    d = float(ds.attrs.get("material_d", 1.0))
    MT = float(ds.attrs.get("material_M_T", 1.0))
    t = np.asarray(ds.time.values, float)
    locked = "bin_nu" in ds
    series = [("u_L", r"$u_L$ (m/s)", 1.0)]
    if _varies(ds.N.values):
        series.append(("N", r"$N$ (Pa)", 1.0))
    series.append(("S", r"$S$ (Pa)", 1.0))
    if _varies(ds.H.values):
        series.append(("H", r"$H/d$", d))
    if locked:
        series.append(("M_s", r"$M_s/M_T$", MT))
    profiles = [("u", r"$u$ (m/s)"), ("T", r"$T$ (m$^2$/s$^2$)")]
    if "nu" in ds:
        profiles.append(("nu", r"$\nu$"))
    if locked:
        profiles.append(("bin_nu", r"locked $\nu$"))
    ncol = max(len(series), len(profiles))
    with style():
        fig, ax = plt.subplots(2, ncol, figsize=(3.4 * ncol + 0.6, 7.6), squeeze=False)
        idx = changing_records(ds)
        colors = time_colors(len(idx))
        # time series, the sampled records marked in their profile colours
        for j, (k, lab, scale) in enumerate(series):
            a = ax[0, j]
            v = np.asarray(ds[k].values, float) / scale
            a.plot(t, v, "-", c="0.25", lw=1.5)
            a.scatter(t[idx], v[idx], c=colors, s=36, zorder=3, edgecolors="k", linewidths=0.4)
            if steady_values and k in steady_values:
                a.axhline(steady_values[k] / scale, ls="--", c=PALETTE[1], lw=1.3, label="steady solver")
            a.set_xlabel(r"$t$ (s)")
            a.set_ylabel(lab)
            if k == "M_s" and "Delta" in ds:
                a2 = a.twinx()
                a2.plot(t, ds.Delta.values / d, "--", c=PALETTE[0], lw=1.3)
                a2.set_ylabel(r"$\Delta/d$ (dashed)", color=PALETTE[0])
                a2.tick_params(axis="y", colors=PALETTE[0])
                a2.grid(False)
                a2.spines["right"].set_visible(True)
        for j in range(len(series), ncol):
            ax[0, j].axis("off")
        # profiles against height
        # with output.profiles = false only u and ln T are stored, and no heights: against the cell index
        T = np.asarray(ds["T"].values if "T" in ds else np.exp(ds["lnT"].values), float)
        has_y = "y" in ds
        Tmax = float(np.nanmax(T))
        hot = [i for i in idx if np.nanmax(T[i]) >= 1e-3 * Tmax]  # the T axis is not stretched by the cold start
        handles = []
        for c, i in zip(colors, idx):
            y = ds.y.values[i] / d if has_y else np.arange(ds.sizes["cell"], dtype=float)
            lab = f"t = {t[i]:.3g} s" + (" (last)" if i == idx[-1] else "")
            lw = 2.8 if i == idx[-1] else 1.8
            if i not in hot:
                lab += f" (T ≤ {np.nanmax(T[i]):.0e} m$^2$/s$^2$: off the T axis)"
            for j, (k, xlab) in enumerate(profiles):
                a = ax[1, j]
                if k == "T":
                    if i in hot:
                        a.plot(T[i], y, c=c, lw=lw)
                elif k == "bin_nu":
                    nb = np.asarray(ds.bin_nu.values[i], float)
                    a.plot(np.where(nb > 0, nb, np.nan), ds.m_bin.values / MT, c=c, lw=lw)
                else:
                    (h,) = a.plot(ds[k].values[i], y, c=c, lw=lw, label=lab)
                    if k == "u":
                        handles.append(h)
        if hot:
            hi = max(np.nanmax(T[i]) for i in hot)
            # three decades (the "hot" criterion): a profile whose cold part (still at rest) lies below runs off the axis
            lo = max(min(np.nanmin(T[i]) for i in hot), 1e-3 * hi)
            if hi > 10 * lo:  # a log axis only where T spans decades
                ax[1, 1].set_xscale("log")
                ax[1, 1].set_xlim(lo / 1.5, hi * 1.5)
                ax[1, 1].xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        # heights: the whole sample, or for a locked layer the shear layer and a little below
        H_top = float(np.nanmax(ds.H.values)) / d
        y_lo = 0.0
        if locked and has_y:
            ys = np.concatenate([ds.y.values[i] for i in idx]) / d
            y_lo = max(0.0, float(np.nanmin(ys)) - 0.3 * (H_top - float(np.nanmin(ys))))
        for j, (k, xlab) in enumerate(profiles):
            a = ax[1, j]
            a.set_xlabel(xlab)
            if k == "bin_nu":
                a.set_ylabel(r"$m/M_T$ (from the upper plate)")
                a.set_ylim(1.0, 0.0)
            elif not has_y:
                a.set_ylabel("cell (from the upper plate)")
                a.set_ylim(ds.sizes["cell"] - 0.5, -0.5)
            else:
                a.set_ylabel(r"$y/d$")
                a.set_ylim(y_lo, H_top + 0.02 * (H_top - y_lo))
                if y_lo > 0:
                    a.axhspan(y_lo, float(np.nanmin(ds.y_face.values[idx[-1]])) / d, color="0.85", lw=0, zorder=0)
        for j in range(len(profiles), ncol):
            ax[1, j].axis("off")
        if y_lo > 0:
            from matplotlib.patches import Patch

            handles.append(Patch(color="0.85", label=f"locked layer at t = {t[idx[-1]]:.3g} s"))
        if steady_values:
            from matplotlib.lines import Line2D

            handles.append(Line2D([], [], ls="--", c=PALETTE[1], label="steady solver"))
        legend_outside(fig, handles=handles, side="bottom", ncol=min(len(handles), 4))
        fig.suptitle(summary_title(ds))
    return fig


def summary_figure(ds, path: str | Path, steady_values: dict | None = None) -> Path:
    """Write the PNG summary of a run dataset (read with :func:`transient.io.netcdf.open_dataset`):
    top row u_L(t), N(t) where it varies, S(t), H/d(t) where it varies and, for a locked layer,
    M_s/M_T with Δ/d; bottom row u, T, ν against y/d (and the locked ν against the mass
    coordinate) at the records of :func:`changing_records`, whose times are marked on the top
    row in the same colours. T is on a log axis limited to the profiles that have heated
    (T ≥ 1e-3 of the largest T); colder ones (the start from rest, T = 1e-8 m²/s²) are named
    in the legend. The title gives the material, preparation, load, speed history, cells and
    status. ``steady_values`` (SI, keys S, N, H) are drawn as dashed lines when given."""
    return save(draw_summary(ds, steady_values), path)


# ----------------------------------------------------------------------------------------
# plots the protocols share

def compare_runs_figure(runs, path: str | Path, *, title: str = "", panels=None) -> Path:
    """Write :func:`draw_compare_runs` as PNG (used for the sample preparations,
    outputs/preparation.png)."""
    return save(draw_compare_runs(runs, title=title, panels=panels), path)


def draw_compare_runs(runs, *, title: str = "", panels=None):
    """Time series of several runs on shared axes, drawn so that coinciding curves stay
    visible: each run its own colour, line style and a sparse marker, drawn widest first.

    ``runs``: list of (label, dataset) (run datasets, SI); ``panels``: list of
    (label, function ds → values) to plot against ``ds.time``; by default H/d, M_s/M_T and S/N.
    The legend is below the axes. Returns the Figure."""
    if panels is None:
        panels = [(r"$H/d$", lambda ds: ds.H / float(ds.attrs["material_d"])),
                  (r"$M_s/M_T$", lambda ds: ds.M_s / float(ds.attrs["material_M_T"])),
                  (r"$S/N$", lambda ds: ds.S / ds.N)]
    with style():
        fig, ax = plt.subplots(len(panels), 1, figsize=(7.5, 2.6 * len(panels) + 1.0), sharex=True, squeeze=False)
        ax = ax[:, 0]
        n = len(runs)
        for r, (label, ds) in enumerate(runs):
            t = np.asarray(ds.time.values, float)
            every = max(1, t.size // 12)
            for j, (a, (_, f)) in enumerate(zip(ax, panels)):
                a.plot(t, np.asarray(f(ds), float), ls=LINESTYLES[r % len(LINESTYLES)], c=PALETTE[r % len(PALETTE)],
                       lw=1.5 + 1.5 * (n - 1 - r) / max(n - 1, 1), marker=MARKERS[r % len(MARKERS)],
                       markevery=(r * every // max(n, 1), every), ms=6, mfc="none" if r % 2 else None,
                       label=label if j == 0 else None, zorder=2 + r)
        for a, (lab, _) in zip(ax, panels):
            a.set_ylabel(lab)
        ax[-1].set_xlabel(r"$t$ (s)")
        legend_outside(fig, side="bottom", ncol=1)
        if title:
            fig.suptitle(title)
    return fig


@contextlib.contextmanager
def figure(path: str | Path, *args, **kwargs):
    """``with figure(path, nrows, ncols, figsize=...) as (fig, ax):`` a figure in the package
    style, saved to ``path`` when the block ends."""
    with style():
        fig, ax = plt.subplots(*args, **kwargs)
        yield fig, ax
        save(fig, path)
