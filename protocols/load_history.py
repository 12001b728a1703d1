"""Response of an overconsolidated glass sample to a cycled normal load at fixed lower-plate speed.

Simulates glass beads (table 2, nu1 = 0.58) from rest with u_L brought in slow steps to a
fixed speed, then the load N stepped 160 -> 500 -> 1000 -> 500 -> 160 Pa (each step a 10 s
ramp, then held to steady state). Shows the driving u_L(t) and N(t) and the layer response
M_s(t), Δ(t), S(t)/N(t) and H(t): the shear layer grows during the spin-up of u_L and again
when more load lets it grow into stronger material, and the figure shows whether it
redeposits when the load is taken off. Runs in about 30 s (30 s whole process measured). Writes outputs/load_history.nc and outputs/load_history.png.
"""

import argparse
from pathlib import Path

import numpy as np
import xarray as xr

from transient.experiments.staircase import run_staircase
from transient.io.figures import PALETTE, figure, legend_outside
from transient.io.netcdf import write_cf
from transient.physics.params import material

# parameters -------------------------------------------------------------------------
U_L = 1.0                                  # m/s, held
LOADS = [160.0, 500.0, 1000.0, 500.0, 160.0]  # Pa
POINTS = 24
RAMP = 10.0                                # s per change: slow, so each level is near quasi-static
SPIN_UP = [0.05, 0.25]                     # m/s: levels at LOADS[0] before U_L is reached


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--uL", type=float, default=U_L, help="lower-plate speed, m/s")
    p.add_argument("--out", default="outputs", help="output directory")
    a = p.parse_args()
    mat = material("glass")
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    uL = SPIN_UP + [a.uL] * len(LOADS)
    loads = [LOADS[0]] * len(SPIN_UP) + LOADS
    res = run_staircase(mat, uL_levels=uL, N_levels=loads, points=POINTS, ramp=RAMP,
                        progress=lambda l: print(f"N = {l.N:6.0f} Pa: M_s/M_T = {l.M_s / mat.M_T:.4f}, "
                                                 f"S/N = {l.S / l.N:.4f}, H/d = {l.H / mat.d:.4f}, settled = {l.settled}"))
    s = {k: np.asarray(v) for k, v in res.series.items()}
    new = np.concatenate([[True], np.diff(s["t"]) > 0])  # a level's first record repeats the previous one's last
    s = {k: v[new] for k, v in s.items()}
    ds = xr.Dataset({
        "M_s": ("time", s["M_s"], {"units": "kg m-2", "long_name": "shear-layer mass (seed included)"}),
        "S": ("time", s["S"], {"units": "Pa", "long_name": "shear stress"}),
        "N": ("time", s["N"], {"units": "Pa", "long_name": "normal load"}),
        "H": ("time", s["H"], {"units": "m", "long_name": "sample height"}),
        "Delta": ("time", s["Delta"], {"units": "m", "long_name": "shear-layer thickness"}),
        "u_L": ("time", s["u_L"], {"units": "m s-1", "long_name": "lower-plate speed"}),
    }, coords={"time": ("time", s["t"], {"long_name": "time since the start of the run"})},
        attrs={"u_L": a.uL, "material": "glass", "points": POINTS})
    write_cf(ds, out / "load_history.nc")
    # figure: the driving on top, the response below; the spin-up of u_L shaded
    t = s["t"]
    t_spin = res.levels[len(SPIN_UP)].t  # u_L has reached its final value and settled
    t_levels = [lv.t for lv in res.levels]
    rows = [(s["u_L"], r"$u_L$ (m/s)"), (s["N"], r"$N$ (Pa)"),
            (s["M_s"] / mat.M_T, r"$M_s/M_T$"), (s["Delta"] / mat.d, r"$\Delta/d$"),
            (s["S"] / s["N"], r"$S/N$"), (s["H"] / mat.d, r"$H/d$")]
    with figure(out / "load_history.png", 3, 2, figsize=(10, 8.2), sharex=True) as (fig, ax):
        for j, (x, (v, lab)) in enumerate(zip(ax.flat, rows)):
            x.plot(t, v, c=PALETTE[0] if j < 2 else "k")  # the driving in blue, the response in black
            x.set_ylabel(lab)
            spin = x.axvspan(0.0, t_spin, color="0.9", lw=0, zorder=0)
            for tl in t_levels[:-1]:
                lvl = x.axvline(tl, c="0.6", ls=":", lw=1.0, zorder=1)
        for x in ax[-1]:
            x.set_xlabel(r"$t$ (s)")
        spin.set_label(f"spin-up: $u_L$ raised {' → '.join(f'{u:g}' for u in [0.0] + SPIN_UP + [a.uL])} m/s "
                       f"at N = {LOADS[0]:g} Pa")
        lvl.set_label(f"a level settled (each reached by a {RAMP:g} s ramp)")
        legend_outside(fig, handles=[spin, lvl], side="bottom", ncol=2)
        fig.suptitle(f"glass, overconsolidated (ν₁ = {mat.nu1:g}), {POINTS} cells: after the spin-up,\n"
                     f"load cycled {' → '.join(f'{n:g}' for n in LOADS)} Pa at $u_L$ = {a.uL:g} m/s")
    print(f"wrote {out / 'load_history.nc'} and .png")


if __name__ == "__main__":
    main()
