"""Branch switching under a u_L staircase: hysteresis of complete shearing with no locked layer.

Case (found with the continuation, docs/branches.md): polystyrene beads (table 2) with
nearly elastic particles and plates, e_p = 0.95, e_w = 0.95, specularity φ' = 0.3, under
N = 3000 Pa (78 times the sample's weight M_T g = 38.7 Pa). Followed in u_L, complete
shearing has an S-shaped branch with two folds (≈ 2.905 and ≈ 3.035 m/s): between them
two stable states coexist, one with S ≈ 690 Pa and one with S ≈ 665 Pa, joined by an
unstable one; a second, separate branch with most slip at the lower plate folds at ≈ 2.966.

1. the branches are continued over u_L ∈ [2.6, 3.4] m/s (every state found at 2.6, 3.0 and
   3.4 m/s, each continued to both ends), with the transient stability of every point; the
   branch file is written;
2. a transient (``run_scene``, the default BDF) starts from rest, is brought to the first
   level in 0.2 s and then driven through a staircase up and down through the window
   (ramps of ``RAMP`` s between levels, each level held ``HOLD`` s);
3. each settled level (the last record of the hold) is compared with the steady state on
   the branches at that u_L: the closest one must agree within 1e-4 in S and H, and be
   stable; the levels inside the window differ between the up and the down pass;
4. figure: the branches (stable solid, unstable dashed, folds ×), the transient's path
   S(t) against u_L(t) on top, the settled levels marked.

Run time ~1–3 min on 2 cores (24 cells). Writes outputs/branch_hysteresis.nc (branch file),
outputs/branch_hysteresis_levels.csv and outputs/branch_hysteresis.png. Exit code 1 if a
level is off its branch by more than 1e-4.
"""

from __future__ import annotations

import argparse
import csv
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

from transient.experiments.run import run_scene  # noqa: E402
from transient.io.scene import load_scene  # noqa: E402
from transient.physics.params import material  # noqa: E402
from transient.solve import branchfile  # noqa: E402
from transient.solve.continuation import crossings, trace_window  # noqa: E402
from transient.solve.family import Family  # noqa: E402

# ---------------------------------------------------------------------------------- parameters
PRESET = "polystyrene"
OVER = {"e_p": 0.95, "e_w": 0.95, "phi_prime": 0.3}
N_LOAD = 3000.0  # Pa
WINDOW = (2.6, 3.4)  # m/s, continuation window
UP = [2.75, 2.85, 2.93, 3.00, 3.08, 3.15]  # m/s
DOWN = [3.08, 3.00, 2.93, 2.85, 2.75]
POINTS = 24
RAMP = 0.5  # s between levels (relaxation times are 5–30 ms away from the folds)
HOLD = 2.0  # s at each level
TOL = 1e-4


def staircase_table(levels, ramp, hold, t0=0.2):
    """[[t, u_L], ...] of a staircase: 0 → first level in t0, then ramps and holds (s, m/s)."""
    tab = [[0.0, 0.0], [t0, levels[0]]]
    t = t0 + hold
    tab.append([t, levels[0]])
    ends = [t]
    for v in levels[1:]:
        t += ramp
        tab.append([t, v])
        t += hold
        tab.append([t, v])
        ends.append(t)
    return tab, ends


def steady_on_branches(fam, curves, uL):
    """Steady states (S, H, stable, branch index, slips) on the curves at u_L: every crossing,
    with its own transient stability."""
    from transient.solve.stability import stability

    out = []
    for i, c in enumerate(curves):
        for z in crossings(fam, c, uL):
            d = fam.diagnostics(z, uL)
            out.append((d["S"], d["H"], stability(fam, z, uL).stable, i, d["slip_top"], d["slip_bottom"]))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--points", type=int, default=POINTS)
    ap.add_argument("--outdir", default=str(ROOT / "outputs"))
    a = ap.parse_args(argv)
    out = Path(a.outdir)
    out.mkdir(parents=True, exist_ok=True)
    mat = material(PRESET, **OVER)
    K = a.points

    t = time.perf_counter()
    fam = Family(mat, "u_L", N=N_LOAD, points=K)
    curves = trace_window(fam, WINDOW[0], WINDOW[1])
    t_cont = time.perf_counter() - t
    folds = sorted(p.lam for c in curves for p in c.folds)
    print(f"continuation: {len(curves)} branches, {sum(len(c.points) for c in curves)} points, "
          f"folds at u_L = {', '.join(f'{f:.6f}' for f in folds)} m/s ({t_cont:.1f} s)")
    branchfile.write(branchfile.dataset(curves, command="protocols/branch_hysteresis.py", fixed={"N": N_LOAD}),
                     out / "branch_hysteresis.nc")

    levels = UP + DOWN
    tab, ends = staircase_table(levels, RAMP, HOLD)
    over = "\n".join(f"{k} = {v!r}" for k, v in OVER.items())
    scene = f"""
[material]
preset = "{PRESET}"
{over}
[cell]
mode = "load"
N = {N_LOAD}
[history]
u_L = {tab}
[run]
until = {ends[-1] + 1e-9}
points = {K}
[output]
interval = 0.02
budgets = false
"""
    t = time.perf_counter()
    res = run_scene(load_scene(text=scene), None, progress=False, figure=False)
    t_run = time.perf_counter() - t
    ds = res.dataset
    after = ds.time.values > ends[0] - HOLD / 2  # after the start-up from rest
    print(f"transient: {res.status}, t = {float(ds.time[-1]):.2f} s, {t_run:.1f} s wall, locked cells in any "
          f"record after the start-up: {int(ds.state_locked.values[after].sum())}")
    rows = []
    ok = True
    for k, (uL, te) in enumerate(zip(levels, ends)):
        rec = ds.sel(time=te, method="nearest")
        prev = ds.sel(time=te - 0.5, method="nearest")
        S, H = float(rec.S), float(rec.H)
        drift = abs(S / float(prev.S) - 1)
        cand = steady_on_branches(fam, curves, uL)
        best = min(cand, key=lambda c: abs(c[0] / S - 1))
        eS, eH = abs(best[0] / S - 1), abs(best[1] / H - 1)
        good = eS < TOL and eH < TOL and best[2]
        ok &= good
        pas = "up" if k < len(UP) else "down"
        rows.append({"pass": pas, "u_L": uL, "t": float(rec.time), "S": S, "H": H, "drift_0.5s": drift,
                     "branch": best[3], "S_branch": best[0], "H_branch": best[1], "rel_err_S": eS, "rel_err_H": eH,
                     "stable": best[2], "slip_top_fraction": best[4] / (best[4] + best[5]), "ok": good})
        print(f"  {pas:4s} u_L = {uL:.2f} m/s: S = {S:.4f} Pa, branch {best[3]} (S = {best[0]:.4f}, "
              f"slip at the top {rows[-1]['slip_top_fraction']:.2f}), |dS|/S = {eS:.1e}, |dH|/H = {eH:.1e}, "
              f"{'stable' if best[2] else 'UNSTABLE'} {'ok' if good else 'OFF'}")
    with open(out / "branch_hysteresis_levels.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    inside = [u for u in UP if folds and folds[0] < u < folds[-1]]
    for u in inside:
        up = next(r for r in rows if r["pass"] == "up" and r["u_L"] == u)
        dn = next(r for r in rows if r["pass"] == "down" and r["u_L"] == u)
        print(f"  hysteresis at u_L = {u:.2f} m/s: S up {up['S']:.3f} Pa, down {dn['S']:.3f} Pa")

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 1, figsize=(8.5, 6.6), sharex=True, constrained_layout=True)
    branchfile.plot(curves, axes=list(axes))
    path = ds.time.values > ends[0] - HOLD  # the staircase, without the start-up from rest
    frac = ds.slip_upper.values / (ds.slip_upper.values + ds.slip_lower.values)
    for ax, y, key in ((axes[0], ds.S.values, "S"), (axes[1], frac, "slip_top_fraction")):
        ax.plot(ds.u_L.values[path], y[path], color="0.5", lw=0.8, zorder=0)
        for r in rows:
            v = r["S"] if key == "S" else r["slip_top_fraction"]
            ax.plot(r["u_L"], v, "^" if r["pass"] == "up" else "v", color="k", ms=6, mfc="none")
    from matplotlib.lines import Line2D

    hs = axes[0].get_legend().legend_handles + [
        Line2D([], [], color="0.5", lw=0.8, label="transient path"),
        Line2D([], [], color="k", marker="^", mfc="none", ls="none", label="settled, $u_L$ raised"),
        Line2D([], [], color="k", marker="v", mfc="none", ls="none", label="settled, $u_L$ lowered")]
    axes[0].legend(handles=hs, loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8, frameon=False)
    axes[1].set_xlim(2.65, 3.25)
    allS = np.concatenate([c.series("S") for c in curves])
    axes[0].set_ylim(allS.min() - 10, allS.max() + 10)
    axes[0].set_title(f"polystyrene, $e_p$ = $e_w$ = 0.95, $\\phi'$ = 0.3, N = {N_LOAD:g} Pa, {K} cells",
                      fontsize=9)
    fig.savefig(out / "branch_hysteresis.png", dpi=130)
    plt.close(fig)
    print(f"wrote {out / 'branch_hysteresis.png'}, {out / 'branch_hysteresis.nc'}, "
          f"{out / 'branch_hysteresis_levels.csv'}; all levels on a stable branch within {TOL:g}: {ok}")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
