"""The branch file (CF-1.8 netCDF, xarray/netCDF4) and the branch figure of a continuation.

One file holds every curve traced by one ``continue`` command. Dimensions: ``point`` (all
points of all curves, in order; int32 coordinate) and ``cell`` (cells of the grid, from the
upper plate down; coordinate ``m_frac`` = mass above the cell centre / layer mass). The
variable named after the continuation parameter (e.g. ``u_L`` or ``e_w``) holds its value
at each point; ``branch`` tells which curve a point belongs to. Figures: matplotlib (Agg),
stable parts solid, unstable parts dashed, folds marked ×, branch ends marked ○, legend
outside the axes, Okabe–Ito colours.
"""

from __future__ import annotations

import datetime as _dt
import math

import numpy as np

from .family import param_long_name, param_units

#: Okabe–Ito palette (colour-blind safe)
OKABE_ITO = ("#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#F0E442", "#000000")
KINDS = ("regular", "start", "fold", "end", "bound")


def dataset(curves, *, command: str = "", fixed: dict | None = None):
    """xarray Dataset of the curves (see module docstring). ``fixed``: the values held
    fixed (SI, written as global attributes); ``command``: the command line, for history."""
    import xarray as xr

    from .. import __version__

    if not curves:
        raise ValueError("no curve to write")
    fam = curves[0].family
    p = fam.param
    pts = [(i, q) for i, c in enumerate(curves) for q in c.points]
    n = len(pts)
    K = fam.K
    prof = {k: np.empty((n, K)) for k in ("u", "T", "nu", "y")}
    for a, (_, q) in enumerate(pts):
        r = fam.result(q.z, q.lam)
        prof["u"][a], prof["T"][a], prof["nu"][a], prof["y"][a] = r.u, r.T, r.nu, r.y

    def ser(key):
        return np.array([q.diag[key] for _, q in pts])

    pt = ("point",)
    data = {
        p: (pt, np.array([q.lam for _, q in pts]), {"units": param_units(p), "long_name": param_long_name(p)}),
        "branch": (pt, np.array([i for i, _ in pts], np.int32),
                   {"long_name": "index of the traced branch the point belongs to", "units": "1"}),
        "S": (pt, ser("S"), {"units": "Pa", "long_name": "shear stress on the upper plate"}),
        "N": (pt, ser("N"), {"units": "Pa", "long_name": "normal load on the upper plate"}),
        "H": (pt, ser("H"), {"units": "m", "long_name": "height of the shearing layer"}),
        "M_s": (pt, ser("M_s"), {"units": "kg m-2", "long_name": "mass of the shearing layer per unit area"}),
        "slip_top": (pt, ser("slip_top"), {"units": "m s-1", "long_name": "slip velocity at the upper plate"}),
        "slip_bottom": (pt, ser("slip_bottom"),
                        {"units": "m s-1", "long_name": "slip velocity at the lower wall (plate or locked surface)"}),
        "dudy_bottom": (pt, ser("dudy_bottom"), {"units": "s-1", "long_name": "shear rate du/dy at the lower wall"}),
        "growth_rate": (pt, np.array([q.growth_rate for _, q in pts]),
                        {"units": "s-1", "long_name": "growth rate of the least stable mode of the transient "
                                                      "(largest real part of the Jacobian's eigenvalues)"}),
        "stable": (pt, np.array([q.stable for _, q in pts], np.int8),
                   {"units": "1", "long_name": "linearly stable under the transient equations",
                    "flag_values": np.array([0, 1], np.int8), "flag_meanings": "unstable stable"}),
        "fold": (pt, np.array([q.kind == "fold" for _, q in pts], np.int8),
                 {"units": "1", "long_name": "fold (limit point) of the branch, located to round-off",
                  "flag_values": np.array([0, 1], np.int8), "flag_meanings": "regular fold"}),
        "point_kind": (pt, np.array([KINDS.index(q.kind) for _, q in pts], np.int8),
                       {"units": "1", "long_name": "kind of branch point",
                        "flag_values": np.arange(len(KINDS), dtype=np.int8),
                        "flag_meanings": "regular start fold branch_end window_end"}),
        "u": (("point", "cell"), prof["u"], {"units": "m s-1", "long_name": "velocity of the cell"}),
        "T": (("point", "cell"), prof["T"], {"units": "m2 s-2", "long_name": "granular temperature of the cell"}),
        "nu": (("point", "cell"), prof["nu"], {"units": "1", "long_name": "solids fraction of the cell"}),
        "y": (("point", "cell"), prof["y"],
              {"units": "m", "long_name": "height of the cell centre above the lower wall"}),
    }
    if p == "N":
        del data["N"]
    coords = {
        "point": ("point", np.arange(n, dtype=np.int32), {"long_name": "index of the point along the branches"}),
        "m_frac": ("cell", (np.arange(K) + 0.5) / K,
                   {"units": "1", "long_name": "mass above the cell centre divided by the layer mass"}),
    }
    now = _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
    attrs = {
        "Conventions": "CF-1.8",
        "title": f"Steady branches of plane granular shear continued in {p}",
        "history": f"{now}: {command or 'transient.solve.continuation'} (transient {__version__})",
        "source": f"transient {__version__}: pseudo-arclength continuation of the steady finite-volume equations",
        "continuation_parameter": p,
        "mode": "volume" if fam.volume else "load",
        "lower_wall": fam.bottom,
        "points": np.int32(K),
        "branch_end_reasons": ";".join(c.reason for c in curves),
    }
    for k, v in (fixed or {}).items():
        if v is not None:
            attrs[f"fixed_{k}"] = float(v)
    for k, v in fam.mat.as_dict().items():
        attrs[f"material_{k}"] = v
    return xr.Dataset({k: (d, v, a) for k, (d, v, a) in data.items()},
                      coords={k: (d, v, a) for k, (d, v, a) in coords.items()}, attrs=attrs)


def write(ds, path) -> str:
    """Write the Dataset as netCDF4 (CF attributes as built by :func:`dataset`)."""
    from pathlib import Path

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    ds.to_netcdf(path, engine="netcdf4")
    return str(path)


def _segments(x, y, stable):
    """Runs of equal stability, each overlapping its neighbour by one point."""
    out = []
    i = 0
    n = len(x)
    while i < n - 1:
        j = i
        while j + 1 < n and stable[j + 1] == stable[i]:
            j += 1
        out.append((x[i:min(j + 2, n)], y[i:min(j + 2, n)], bool(stable[i])))
        i = j + 1
    return out


def _value(diag: dict, key: str) -> float:
    if key == "slip_top_fraction":
        return diag["slip_top"] / (diag["slip_top"] + diag["slip_bottom"])
    return diag[key]


YLABEL = {"S": "$S$ (Pa)", "N": "$N$ (Pa)", "H": "$H$ (m)", "M_s": "$M_s$ (kg m$^{-2}$)",
          "slip_top": "slip at the upper plate (m s$^{-1}$)", "slip_bottom": "slip at the lower wall (m s$^{-1}$)",
          "slip_top_fraction": "slip$_{top}$ / (slip$_{top}$ + slip$_{bottom}$)"}
SYMBOL = {"u_L": "$u_L$", "N": "$N$", "nu_mean": r"$\bar\nu$", "M_s": "$M_s$", "e_w": "$e_w$", "e_p": "$e_p$",
          "phi_prime": r"$\phi'$", "phi": r"$\phi$"}


def plot(curves, path=None, *, axes=None, keys=("S", "slip_top_fraction"), legend: bool = True):
    """Branch figure, one panel per key of ``keys`` (diagnostics, or "slip_top_fraction")
    against the parameter: stable parts solid, unstable dashed, folds ×, branch ends ○,
    legend outside the axes. Draws into ``axes`` (one per key) if given, else into a new
    figure written to ``path``. Returns the axes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    fam = curves[0].family
    own = axes is None
    if own:
        fig, axes = plt.subplots(len(keys), 1, figsize=(7.5, 2.4 + 2.2 * len(keys)), sharex=True,
                                 constrained_layout=True, squeeze=False)
        axes = list(axes[:, 0])
    for ax, key in zip(axes, keys):
        for i, c in enumerate(curves):
            col = OKABE_ITO[i % len(OKABE_ITO)]
            x = c.lam
            y = np.array([_value(p.diag, key) for p in c.points])
            st = np.array([p.stable for p in c.points])
            for xs, ys, stab in _segments(x, y, st):
                ax.plot(xs, ys, "-" if stab else "--", color=col, lw=1.6)
            for p in c.points:
                if p.kind == "fold":
                    ax.plot(p.lam, _value(p.diag, key), "x", color="k", ms=8, mew=1.8)
                elif p.kind == "end":
                    ax.plot(p.lam, _value(p.diag, key), "o", mfc="none", color=col, ms=7)
        ax.set_ylabel(YLABEL.get(key, key))
        ax.grid(alpha=0.3)
    if legend:
        handles = [Line2D([], [], color=OKABE_ITO[i % len(OKABE_ITO)], lw=1.6, label=f"branch {i}: {_describe(c)}")
                   for i, c in enumerate(curves)]
        handles += [Line2D([], [], color="0.3", lw=1.6, label="stable"),
                    Line2D([], [], color="0.3", lw=1.6, ls="--", label="unstable"),
                    Line2D([], [], color="k", marker="x", ls="none", mew=1.8, label="fold"),
                    Line2D([], [], color="0.3", marker="o", mfc="none", ls="none", label="branch end")]
        axes[0].legend(handles=handles, loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8, frameon=False)
    p = fam.param
    pu = param_units(p).replace("m s-1", "m s$^{-1}$").replace("kg m-2", "kg m$^{-2}$")
    sym = SYMBOL.get(p, p)
    axes[-1].set_xlabel(f"{sym} ({pu})" if pu != "1" else sym)
    if own:
        if path is not None:
            fig.savefig(path, dpi=130)
        plt.close(fig)
    return axes


def _describe(c) -> str:
    """Where the slip is on the stable part of a curve (or anywhere on it if none is stable)."""
    pts = [p for p in c.points if p.stable] or c.points
    f = np.array([_value(p.diag, "slip_top_fraction") for p in pts])
    lo, hi = float(f.min()), float(f.max())
    where = "upper plate" if lo > 0.6 else ("lower wall" if hi < 0.4 else "both walls")
    return f"slip mostly at the {where}" if where != "both walls" else "slip at both walls"


def curve_summary(c) -> dict:
    """JSON-ready summary of a traced curve: points, why it stopped, folds and its end (SI)."""
    p = c.family.param

    def pt(q):
        d = q.diag
        return {p: q.lam, "S": d["S"], "N": d["N"], "H": d["H"], "M_s": d["M_s"], "slip_top": d["slip_top"],
                "slip_bottom": d["slip_bottom"], "growth_rate": q.growth_rate, "stable": q.stable}

    last = c.points[-1]
    return {"points": len(c.points), "reason": c.reason, "start": pt(c.points[0]),
            "folds": [pt(q) for q in c.folds], "last": pt(last),
            "growth_rate_finite": bool(all(math.isfinite(q.growth_rate) for q in c.points))}
