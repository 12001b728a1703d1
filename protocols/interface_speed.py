"""How fast the interface moves in the rate-independent limit: M_s(t) against √(μ_eff t).

Simulates the first millisecond of a sudden start-up of protocols/scenes/partial_glass.toml
(glass, 160 Pa, 32 cells): u_L from 0 to 1 m/s in 10 µs under the default interface law.
The layer grows from the seed as fast as the stress at the interface stays on the yield
line, and that stress is carried down from the upper plate by the diffusion of momentum
(docs/model.md §8.6). Plots the layer mass M_s, the diffusive estimate √(μ_eff t) with μ_eff
(``mu_eff`` of the run file) at the time, their ratio, the local exponent d ln M_s/d ln t
and the interface speed dM_s/dt (``M_s_dot``). Writes outputs/interface_speed.png and prints
the ratio over the window where tests/test_yield_limit.py checks it. Runs in about 10 s.

Run from the repository root: ``python3 protocols/interface_speed.py``.
"""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from transient.experiments.yield_convergence import sudden_startup  # noqa: E402

# parameters ---------------------------------------------------------------------------
RAMP = 1e-5        # s, u_L from 0 to U_TOP
U_TOP = 1.0        # m/s
UNTIL = 1e-3       # s
INTERVAL = 2e-6    # s, records
WINDOW = (2e-5, 1e-3)  # s, after the ramp: where the ratio is reported
OUT = Path("outputs")
BLUE, ORANGE, GREEN, GREY = "#0072B2", "#D55E00", "#009E73", "0.4"  # Okabe–Ito

# run ----------------------------------------------------------------------------------
g = sudden_startup(ramp=RAMP, u_top=U_TOP, until=UNTIL, interval=INTERVAL)
ratio, expo = g.ratio(), g.exponent()
w = (g.t >= WINDOW[0] * (1 - 1e-9)) & (g.t <= WINDOW[1] * (1 + 1e-9))
print(f"M_s/sqrt(mu_eff t) over {WINDOW[0] * 1e6:.0f} us - {WINDOW[1] * 1e3:.0f} ms: "
      f"{ratio[w].min():.2f} - {ratio[w].max():.2f}; d ln M_s/d ln t: {expo[w].min():.3f} - {expo[w].max():.3f}")
for tt in (2e-5, 5e-5, 1e-4, 3e-4, 1e-3):
    i = int(np.argmin(np.abs(g.t - tt)))
    print(f"t = {g.t[i] * 1e6:6.0f} us  M_s = {g.M_s[i]:.4f} kg/m2  dM_s/dt = {g.M_s_dot[i]:9.1f} kg/m2/s  "
          f"mu_eff = {g.mu_eff[i]:7.1f} kg2/m4/s  ratio = {ratio[i]:.3f}  exponent = {expo[i]:.3f}")

# plot ---------------------------------------------------------------------------------
t_us = g.t * 1e6
fig, (ax, bx, cx) = plt.subplots(1, 3, figsize=(13, 4.0), constrained_layout=True)
p = g.t > 0
ax.loglog(t_us[p], g.M_s[p], color=BLUE, lw=2, label=r"$M_s$ (limit)")
ax.loglog(t_us[p], np.sqrt(g.mu_eff[p] * g.t[p]), color=ORANGE, ls="--", label=r"$\sqrt{\mu_\mathrm{eff}\,t}$")
ax.loglog(t_us[p], 4.5 * np.sqrt(g.mu_eff[p] * g.t[p]), color=ORANGE, ls=":", label=r"$4.5\sqrt{\mu_\mathrm{eff}\,t}$")
ax.axvline(RAMP * 1e6, color=GREY, lw=0.8)
ax.text(RAMP * 1e6 * 1.1, 0.04, "end of ramp", color=GREY, fontsize=8)
ax.set_xlabel(r"$t$ (µs)")
ax.set_ylabel(r"$M_s$ (kg m$^{-2}$)")
ax.set_title("layer mass after a sudden start-up")
ax.legend(fontsize=8, loc="lower right", frameon=False)
bx.semilogx(t_us[p], ratio[p], color=BLUE, label=r"$M_s/\sqrt{\mu_\mathrm{eff} t}$")
bx.semilogx(t_us[p], expo[p], color=GREEN, label=r"$d\ln M_s/d\ln t$")
bx.axhline(0.5, color=GREY, ls=":", lw=1)
bx.text(t_us[p][1], 0.55, r"$\sqrt{t}$: exponent 1/2", color=GREY, fontsize=8)
bx.axvspan(WINDOW[0] * 1e6, WINDOW[1] * 1e6, color="0.92", zorder=0)
bx.set_xlabel(r"$t$ (µs)")
bx.set_title("ratio to the diffusive estimate; exponent")
bx.legend(fontsize=8, loc="upper right", frameon=False)
cx.loglog(t_us[p & (g.M_s_dot > 0)], g.M_s_dot[p & (g.M_s_dot > 0)], color=BLUE, label=r"$dM_s/dt$")
cx.loglog(t_us[p], g.mu_eff[p] / g.M_s[p], color=ORANGE, ls="--", label=r"$\mu_\mathrm{eff}/M_s$")
cx.set_xlabel(r"$t$ (µs)")
cx.set_ylabel(r"kg m$^{-2}$ s$^{-1}$")
cx.set_title("interface speed")
cx.legend(fontsize=8, loc="lower left", frameon=False)
OUT.mkdir(exist_ok=True)
fig.savefig(OUT / "interface_speed.png", dpi=120)
print("wrote", OUT / "interface_speed.png")
