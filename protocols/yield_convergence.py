"""The finite-rate interface law converges to its rate-independent limit at first order in t_i.

Simulates four cases of glass (docs/model.md §8.3, docs/numerics.md §11.2), each run to
steady state and reduced to its settled layer mass M_s:

* ``startup 20 ms``: protocols/scenes/partial_glass.toml (160 Pa, 32 cells), u_L 0 → 1 m/s
  in 0.02 s (the issue's bar);
* ``startup 1 ms``: the same with a 1 ms ramp;
* ``staircase``: 1000 Pa, u_L 2 → 0.25 → 0.1 m/s with 10 s ramps (24 cells): the layer
  grown at 2 m/s is held at 0.25 m/s and redeposits at 0.1 m/s;
* ``load drop``: 1000 Pa, a layer grown at u_L = 2 m/s (10 s ramp), then the load lowered
  to 500 Pa in 0.01 s at constant u_L (24 cells): the strength σ_b tan φ_y falls with the
  load at once, the stress at the interface lags behind it, and the layer yields by 5 %.

For each: the limit (``physics.yield_time`` = 0, the default), the finite-rate law at
t_i = 1e-2 … 1e-6 s, the limit at τ_G (``LockedLayerPDE(constraint_time=...)``) = 1e-2,
1e-4, 1e-5 (the default), 1e-6 s, and the limit with the event margin (``event_margin``) 1e-8
instead of 1e-6. Writes the relative error of each against the default limit, the observed
order log10(e(10 t_i)/e(t_i)), the same against the limit at the margin 1e-8, accepted
steps and wall time (the first run only warms up the compiled kernels and is not timed) to
outputs/yield_convergence.csv, and the figure outputs/yield_convergence.png. Runs in about
25 s on 2 cores (22 s measured; 2 minutes before the locked layer's Jacobian was coloured;
t_i = 1e-6 only for the start-ups: with 10 s ramps it took more than 5 minutes per run).

Run from the repository root: ``python3 protocols/yield_convergence.py``.
"""

import csv
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from transient.experiments import yield_convergence as yc  # noqa: E402
from transient.models.locked import TAU_G as DEFAULT_TAU_G  # noqa: E402

# parameters ---------------------------------------------------------------------------
T_I = [1e-2, 1e-3, 1e-4, 1e-5, 1e-6]     # finite-rate interface times t_i (s)
TAU_G = [1e-2, 1e-4, 1e-6]               # constraint times of the limit besides the default (1e-5 s)
MARGIN = 1e-8                            # event margin of the limit besides the default 1e-6
# case: (run, the t_i it is run at). The cases with 10 s ramps stop at t_i = 1e-5: at 1e-6
# the finite-rate law takes more than 5 minutes per run (its steps grow like 1/t_i).
CASES = {
    "startup 20 ms": (lambda **kw: yc.startup(0.02, **kw), T_I),
    "startup 1 ms": (lambda **kw: yc.startup(0.001, **kw), T_I),
    "staircase": (lambda **kw: yc.staircase(uL=(2.0, 0.25, 0.1), N=1000.0, ramp=10.0, **kw), T_I[:-1]),
    "load drop": (lambda **kw: yc.load_drop(u_L=2.0, N=(1000.0, 500.0), grow=10.0, drop=0.01, **kw), T_I[:-1]),
}
OUT = Path("outputs")
COLOURS = ["#0072B2", "#D55E00", "#009E73", "#CC79A7"]  # Okabe–Ito

# run ----------------------------------------------------------------------------------
yc.startup(0.02, u_top=0.25)  # compile the kernels (not timed)
rows = []
for name, (run, t_is) in CASES.items():
    lim = run()
    fine = run(options={"event_margin": MARGIN})

    def row(law, t_i, tau_G, margin, c, order=math.nan, order_m=math.nan):
        return dict(case=name, law=law, t_i=t_i, tau_G=tau_G, margin=margin, M_s=c.M_s,
                    error=(c.M_s - lim.M_s) / lim.M_s, order=order, error_m=(c.M_s - fine.M_s) / fine.M_s,
                    order_m=order_m, steps=c.steps, wall_s=c.wall, settled=c.settled)

    rows.append(row("limit", 0.0, DEFAULT_TAU_G, 1e-6, lim))
    rows.append(row("limit", 0.0, DEFAULT_TAU_G, MARGIN, fine))
    for tg in TAU_G:
        rows.append(row("limit", 0.0, tg, 1e-6, run(options={"constraint_time": tg})))
    prev = None
    for ti in t_is:
        r = row("rate", ti, math.nan, math.nan, run(yield_time=ti))
        if prev:
            r["order"] = math.log10(abs(prev["error"] / r["error"]))
            r["order_m"] = math.log10(abs(prev["error_m"] / r["error_m"]))
        rows.append(r)
        prev = r
    for r in rows:
        if r["case"] == name:
            print(f"{name:14s} {r['law']:5s} t_i={r['t_i']:7.0e} tau_G={r['tau_G']:7.0e} margin={r['margin']:7.0e} "
                  f"M_s={r['M_s']:.6f} err={r['error']:+.3e} order={r['order']:.2f} err_m={r['error_m']:+.3e} "
                  f"order_m={r['order_m']:.2f} steps={r['steps']} wall={r['wall_s']:.1f} s", flush=True)

# output -------------------------------------------------------------------------------
OUT.mkdir(exist_ok=True)
with open(OUT / "yield_convergence.csv", "w", newline="") as f:
    w = csv.writer(f)
    w.writerow(["case", "law", "t_i_s", "tau_G_s", "event_margin", "M_s_kg_m2", "rel_error", "observed_order",
                "rel_error_margin_1e-8", "observed_order_margin_1e-8", "steps", "wall_s", "settled"])

    def fmt(x, f):
        return "" if math.isnan(x) else format(x, f)

    for r in rows:
        w.writerow([r["case"], r["law"], f"{r['t_i']:.0e}", fmt(r["tau_G"], ".0e"), fmt(r["margin"], ".0e"),
                    f"{r['M_s']:.6f}", f"{r['error']:.3e}", fmt(r["order"], ".2f"), f"{r['error_m']:.3e}",
                    fmt(r["order_m"], ".2f"), r["steps"], f"{r['wall_s']:.1f}", r["settled"]])

# plot ---------------------------------------------------------------------------------
fig, (ax, bx) = plt.subplots(1, 2, figsize=(10.5, 4.2), constrained_layout=True)
for colour, name in zip(COLOURS, CASES):  # errors against the default limit
    rate = [r for r in rows if r["case"] == name and r["law"] == "rate"]
    ti = [r["t_i"] for r in rate]
    ax.loglog(ti, [abs(r["error"]) for r in rate], "-", color=colour, label=name)
    ax.loglog(ti, [abs(r["error_m"]) for r in rate], "--", color=colour, lw=0.9)
    for r in rate:  # filled: the finite rate settles below the limit, open: above it
        ax.plot(r["t_i"], abs(r["error"]), "o", color=colour, mfc=colour if r["error"] < 0 else "white")
    bx.loglog(ti, [r["steps"] for r in rate], "o-", color=colour, label=name + ", finite rate")
    base = rows[[r["case"] for r in rows].index(name)]  # the default limit
    bx.axhline(base["steps"], color=colour, ls="--", lw=1, label=name + ", limit")
guide = [1e-6, 1e-2]
ax.loglog(guide, [0.3 * g for g in guide], "k:", lw=1, label="slope 1")
ax.plot([], [], "k--", lw=0.9, label=f"against the limit at\nevent margin {MARGIN:.0e}")
ax.axhline(5e-3, color="0.5", lw=0.8)
ax.text(1.2e-6, 5.6e-3, "0.5 %", color="0.4", fontsize=8)
ax.set_xlabel(r"$t_i$ (s)")
ax.set_ylabel(r"$|M_s(t_i) - M_s(0)|\,/\,M_s(0)$")
ax.set_title("settled $M_s$: finite rate against the limit\n(filled: below the limit, open: above)", fontsize=10)
ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(0.0, -0.16), ncol=3, frameon=False)
bx.set_xlabel(r"$t_i$ (s)")
bx.set_ylabel("accepted steps")
bx.set_title("steps: finite rate (o), limit (dashed)")
bx.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0), frameon=False)
fig.savefig(OUT / "yield_convergence.png", dpi=120)
print("wrote", OUT / "yield_convergence.csv", OUT / "yield_convergence.png")
