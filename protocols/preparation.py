"""One lower-plate history applied to three sample preparations: dense, loose and layered.

Simulates glass beads (table 2) under 160 Pa: (a) uniform overconsolidated packing
nu1 = 0.58, (b) uniform loose packing nu1 = 0.49, (c) a layered sample, loose (0.49) in the
lower half and dense (0.58) in the upper half. The same u_L history (0 -> 0.5 m/s in 2 s,
then held) drives each to steady state. H(t) shows dilation (dense) against compaction
(loose); M_s(t) and S(t) show where and when the shear layer grows. Runs in about a minute.
Writes outputs/preparation_<a|b|c>.nc and outputs/preparation.png.
"""

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from transient.experiments.run import run_scene
from transient.io.scene import load_scene

# parameters -------------------------------------------------------------------------
N = 160.0            # Pa
U_HISTORY = "[[0.0, 0.0], [2.0, 0.5]]"
POINTS = 24
PREPARATIONS = {
    "a": ("overconsolidated, nu1 = 0.58", 'preparation = "overconsolidated"\nnu1 = 0.58'),
    "b": ("loose, nu1 = 0.49", 'preparation = "loose"\nnu1 = 0.49'),
    "c": ("layered: 0.58 above, 0.49 below", 'preparation = "profile"\nprofile = [[0.0, 0.58], [0.49, 0.58], [0.51, 0.49], [1.0, 0.49]]'),
}


def scene_text(prep: str) -> str:
    return f"""[material]
preset = "glass"
[cell]
mode = "load"
N = {N}
[initial]
state = "rest"
{prep}
[history]
u_L = {U_HISTORY}
[run]
until = "steady"
points = {POINTS}
[output]
interval = 0.02
"""


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--out", default="outputs", help="output directory")
    a = p.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(3, 1, figsize=(8, 9), sharex=True, constrained_layout=True)
    for key, (label, prep) in PREPARATIONS.items():
        sc = load_scene(text=scene_text(prep))
        r = run_scene(sc, out / f"preparation_{key}.nc", progress=False, figure=False)
        ds = r.dataset
        d, MT = sc.material.d, sc.material.M_T
        print(f"({key}) {label}: {r.status}, H/d {float(ds.H[0]) / d:.4f} -> {float(ds.H[-1]) / d:.4f}, "
              f"M_s/M_T = {float(ds.M_s[-1]) / MT:.4f}, S/N = {float(ds.S[-1] / ds.N[-1]):.4f}")
        ax[0].plot(ds.time, ds.H / d, label=f"({key}) {label}")
        ax[1].plot(ds.time, ds.M_s / MT)
        ax[2].plot(ds.time, ds.S / ds.N)
    ax[0].set_ylabel(r"$H/d$"); ax[1].set_ylabel(r"$M_s/M_T$"); ax[2].set_ylabel(r"$S/N$")
    ax[2].set_xlabel(r"$t$ (s)")
    ax[0].legend(fontsize=8)
    for x in ax:
        x.grid(alpha=0.3)
    ax[0].set_title(f"glass, N = {N:g} Pa, u_L: 0 -> 0.5 m/s in 2 s")
    fig.savefig(out / "preparation.png", dpi=110)
    print(f"wrote {out / 'preparation.png'}")


if __name__ == "__main__":
    main()
