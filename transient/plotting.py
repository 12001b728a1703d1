"""Summary figure of a run: S, N, H against t, and u, T, ν profiles at several times."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def summary_figure(ds, path: str | Path, steady_values: dict | None = None) -> Path:
    """Write a 2×3 PNG summary of a run dataset; ``steady_values`` (S, N, H in SI) are drawn as
    dashed lines when given."""
    d = float(ds.attrs.get("material_d", 1.0))
    fig, ax = plt.subplots(2, 3, figsize=(13, 7.5), constrained_layout=True)
    t = ds.time.values
    for a, key, lab in ((ax[0, 0], "S", r"$S$ (Pa)"), (ax[0, 1], "N", r"$N$ (Pa)"), (ax[0, 2], "H", r"$H/d$")):
        val = ds[key].values / (d if key == "H" else 1.0)
        a.plot(t, val, "k-")
        if steady_values and key in steady_values:
            a.axhline(steady_values[key] / (d if key == "H" else 1.0), ls="--", c="C3", label="steady solver")
            a.legend()
        a.set_xlabel(r"$t$ (s)")
        a.set_ylabel(lab)
        a.grid(alpha=0.3)
    ax[0, 0].set_title(f"status: {ds.attrs.get('status', '?')}", fontsize=9, loc="left")
    idx = np.unique(np.linspace(0, t.size - 1, min(6, t.size)).round().astype(int))
    for i in idx:
        y = ds.y.values[i] / d if "y" in ds else np.arange(ds.sizes["cell"])[::-1]
        lab = f"t = {t[i]:.3g} s"
        ax[1, 0].plot(ds.u.values[i], y, label=lab)
        ax[1, 1].semilogx(ds["T"].values[i], y, label=lab)
        if "nu" in ds:
            ax[1, 2].plot(ds.nu.values[i], y, label=lab)
    ax[1, 0].set_xlabel(r"$u$ (m/s)")
    ax[1, 1].set_xlabel(r"$T$ (m$^2$/s$^2$)")
    ax[1, 2].set_xlabel(r"$\nu$")
    for a in ax[1]:
        a.set_ylabel(r"$y/d$")
        a.grid(alpha=0.3)
    ax[1, 0].legend(fontsize=8)
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
