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
    fig, ax = plt.subplots(2, 4, figsize=(16, 7.5), constrained_layout=True)
    t = ds.time.values
    MT = float(ds.attrs.get("material_M_T", 1.0))
    a = ax[0, 3]
    a.plot(t, ds.M_s.values / MT, "k-", label=r"$M_s/M_T$")
    a.set_ylabel(r"$M_s/M_T$")
    a2 = a.twinx()
    a2.plot(t, ds.Delta.values / d, "C0--", label=r"$\Delta/d$")
    a2.set_ylabel(r"$\Delta/d$", color="C0")
    a.set_xlabel(r"$t$ (s)")
    a.grid(alpha=0.3)
    if "bin_nu" in ds:
        # locked-layer density: where the sample is locked, and at what solids fraction
        nu_b = ds.bin_nu.values
        nu_b = np.where(nu_b > 0, nu_b, np.nan)
        mb = ds.m_bin.values / MT
        for i in np.unique(np.linspace(0, t.size - 1, min(4, t.size)).round().astype(int)):
            ax[1, 3].plot(nu_b[i], mb, label=f"t = {t[i]:.3g} s")
        ax[1, 3].invert_yaxis()
        ax[1, 3].set_xlabel(r"locked $\nu$")
        ax[1, 3].set_ylabel(r"$m/M_T$ (from the upper plate)")
        ax[1, 3].legend(fontsize=8)
        ax[1, 3].grid(alpha=0.3)
    else:
        ax[1, 3].axis("off")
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
    for a in ax[1, :3]:
        a.set_ylabel(r"$y/d$")
        a.grid(alpha=0.3)
    ax[1, 0].legend(fontsize=8)
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
