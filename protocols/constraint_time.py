"""Convergence in the constraint time τ_G of a layer that yields after a sudden load drop.

Simulates the extremes suite's case "locked: N /10": overconsolidated glass (ν1 = 0.58,
24 cells in the shear layer) brought from rest to u_L = 1 m/s in 2 s under N = 1000 Pa,
the load dropped at once to 100 Pa at t = 4 s, then run to steady state, under the default
rate-independent interface law at several constraint times τ_G
(``LockedLayerPDE(constraint_time=...)``, docs/numerics.md §11.1). A jump that leaves the
stress beyond the strength is restored within τ_G, and the mass that yields meanwhile
depends on how fast: unlike the ramps of protocols/yield_convergence.py, whose settled
states do not depend on τ_G, here M_s converges at first order in τ_G. The script prints
the settled M_s/M_T, steps and run time per τ_G, the first-order extrapolation from the two
smallest τ_G that settle, and the relative error of each against it; at τ_G = 1e-6 s, and
at 3e-4 and 1e-3 s, a first step after a restart at the jump fails (reported, not used).

Runs in about 8 s (7.5 s whole process on the quiet 2-core machine; the two failing τ_G
take 1.4 s and 0.6 s). Writes outputs/constraint_time.csv and
outputs/constraint_time.png.
"""

import csv
import math
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from transient.experiments import extremes as X  # noqa: E402
from transient.experiments.run import setup  # noqa: E402
from transient.io.scene import load_scene  # noqa: E402
from transient.models.locked import TAU_G as DEFAULT_TAU_G  # noqa: E402

# parameters ---------------------------------------------------------------------------
CASE = "locked: N /10 (1000 -> 100 Pa)"         # the extremes suite's case
TAU_G = [1e-3, 3e-4, 1e-4, 3e-5, 1e-5, 3e-6, 1e-6]  # constraint times (s)
CELLS = 24
OUT = Path("outputs")

# set-up -------------------------------------------------------------------------------
case = next(c for c in X.CASES if c.name == CASE)
scene = X.case_scene(case, CELLS, ())

# run ----------------------------------------------------------------------------------
rows = []
for tg in TAU_G:
    run = setup(load_scene(text=scene.text, sets=list(scene.overrides)), None, progress=False, figure=False)
    run.eq.constraint_time = tg
    w0 = time.perf_counter()
    r = run.run()
    wall = time.perf_counter() - w0
    settled = r.status == "steady"
    M = float(r.dataset.M_s[-1]) / run.eq.mat.M_T if settled else math.nan
    rows.append(dict(tau_G=tg, M_s_over_M_T=M, steps=int(r.summary.get("steps", 0)), wall_s=wall,
                     status=r.status.split(":")[0], message=r.summary.get("message", "")))
    print(f"tau_G = {tg:.0e} s: {r.status.split(':')[0]:7s} M_s/M_T = {M:.6f}  steps = {rows[-1]['steps']}  "
          f"{wall:.1f} s" + ("" if settled else f"  ({rows[-1]['message']})"), flush=True)

ok = [r for r in rows if r["status"] == "steady"]
a, b = sorted(ok, key=lambda r: r["tau_G"])[:2]  # the two smallest that settle
M0 = a["M_s_over_M_T"] + (a["M_s_over_M_T"] - b["M_s_over_M_T"]) * a["tau_G"] / (b["tau_G"] - a["tau_G"])
for r in rows:
    r["rel_error"] = (r["M_s_over_M_T"] - M0) / M0
print(f"first-order extrapolation to tau_G -> 0 (from {a['tau_G']:.0e} and {b['tau_G']:.0e} s): M_s/M_T = {M0:.6f}")
for r in rows:
    print(f"  tau_G = {r['tau_G']:.0e} s: error {r['rel_error']:+.2e}" + ("  (default)" if r["tau_G"] == DEFAULT_TAU_G else ""))

# output -------------------------------------------------------------------------------
OUT.mkdir(exist_ok=True)
with open(OUT / "constraint_time.csv", "w", newline="") as f:
    w = csv.writer(f)
    w.writerow(["tau_G_s", "status", "M_s_over_M_T", "rel_error_vs_extrapolation", "steps", "wall_s"])
    for r in rows:
        w.writerow([f"{r['tau_G']:.0e}", r["status"], f"{r['M_s_over_M_T']:.6f}", f"{r['rel_error']:.3e}",
                    r["steps"], f"{r['wall_s']:.1f}"])

# plot ---------------------------------------------------------------------------------
fig, ax = plt.subplots(figsize=(5.6, 4.2), constrained_layout=True)
fit = ok
ax.loglog([r["tau_G"] for r in fit], [abs(r["rel_error"]) for r in fit], "o-", color="#0072B2",
          label="settled $M_s$ against the extrapolation")
g = [min(TAU_G), max(TAU_G)]
c0 = abs(b["rel_error"]) / b["tau_G"]
ax.loglog(g, [c0 * x for x in g], "k:", lw=1, label="slope 1")
ax.axvline(DEFAULT_TAU_G, color="0.5", lw=0.8, ls="--", label=f"default $\\tau_G$ = {DEFAULT_TAU_G:.0e} s")
for r in rows:
    if r["status"] != "steady":
        ax.axvline(r["tau_G"], color="#D55E00", lw=0.8, label=f"$\\tau_G$ = {r['tau_G']:.0e} s: {r['status']}")
ax.set_xlabel(r"$\tau_G$ (s)")
ax.set_ylabel(r"$|M_s(\tau_G) - M_s(0)|\,/\,M_s(0)$")
ax.set_title(f"glass, $N$ 1000 → 100 Pa at once, $u_L$ = 1 m/s ({CELLS} cells):\n"
             f"the mass that yields, against $\\tau_G \\to 0$ ($M_s(0)$ = {M0:.5f} $M_T$)", fontsize=9)
ax.legend(fontsize=8)
fig.savefig(OUT / "constraint_time.png", dpi=130)
print(f"wrote {OUT / 'constraint_time.csv'} {OUT / 'constraint_time.png'}")
