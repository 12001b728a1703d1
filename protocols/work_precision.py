r"""Work–precision study of the transient solver against stock alternatives.

What it simulates
-----------------
(1) The start-up transient of docs/numerics.md §8: glass, N = 1000 Pa, u_L ramped from rest to
    1.2 m/s in 0.2 s, T = 1e-8 m²/s² at rest; observed: the shear stress on the upper plate
    S(t) and the height H(t) at t = 0.1, 0.3 and 1.0 s.
    Reference: Radau at rtol = 1e-10 (atol_u = 1e-12 m/s, atol_lnT = 1e-10; within 8e-14 of
    rtol 1e-11 on 64 cells, ``benchmarks.reference``) on 128 and 256 cells (64 and 128 with
    --quick), Richardson-extrapolated in space with the order measured from the 64/128/256
    series. "Total" errors are against this reference; "time" errors are against the
    reference run on the method's own grid (they isolate the time integration). (BDF at
    rtol 1e-10, the reference before, was itself 1.2e-10 off at 0.3 s.)
(2) The settled state (t = 5 s of the same start-up): S, H (load mode) and N (volume mode,
    H held at the converged steady height) against the steady solver
    (``steady.solve_complete``, same regularisation) on a converged grid: Richardson from
    512/1024 cells of the steady grid series, which also gives the order in space.

Methods, side by side
---------------------
* BDFSolver (transient.solver) at rtol 1e-3 … 1e-8 on 16, 32, 64, 128 cells;
* RadauSolver at rtol 1e-3 … 1e-8 (64 cells);
* CVODESolver (SUNDIALS CVODE, BDF orders ≤ 2 as the scenes run it and, "CVODE-o5", all
  orders ≤ 5; banded; optional scikit-sundae) at rtol
  1e-3 … 1e-8 (64 cells);
* py-pde's explicit adaptive Runge–Kutta–Fehlberg (numba), capped by wall time;
* py-pde's stock implicit Euler (fixed dt, fixed-point iteration) at several dt: it fails
  for every dt above the explicit limit; the exception is recorded;
* scipy ``solve_ivp(method="BDF")`` on a Python right-hand side with scipy's dense
  finite-difference Jacobian (no sparsity) — what a user would write first.
All tolerances: atol_u = 1e-2·rtol m/s, atol_lnT = rtol.

Outputs
-------
``outputs/work_precision.csv`` (one row per run), ``outputs/work_precision.png`` (log–log
error against CPU time, per method; panels: total error and time error of (1), error of the
settled state (2); the CSV also has the wall times), and on stdout the measured orders in space (grid series)
and in time (error ∝ rtol^p, least squares over rtol 1e-3 … 1e-8).

Run time (2 cores, numba caches warm): ~4 min for the full set (measured 229 s; ~1.5 min of
it the capped explicit and implicit py-pde runs with their compilation), ~1.5 min with
``--quick`` (measured 85 s). Timings are wall and CPU (process) time; on a shared machine
trust the CPU column. Each start-up of our implicit solvers is capped at 60 s of wall time (``STARTUP_CAP``):
a run whose step collapses is recorded as capped (open markers), not waited for.

Usage: ``python protocols/work_precision.py [--quick] [--explicit-cap S] [--out DIR]``
"""

from __future__ import annotations

import argparse
import csv
import math
import time
from pathlib import Path

import numpy as np

from transient.experiments import benchmarks as bt
from transient.models.shear import GranularShearPDE
from transient.physics.history import History
from transient.solve import steady
from transient.solve.steppers import CVODESolver, RadauSolver

# ---------------------------------------------------------------------------------
# parameters (SI)
OBS_TIMES = [0.1, 0.3, 1.0]  # s
T_SETTLED = 5.0  # s
GRIDS = [16, 32, 64, 128]
RTOLS = [1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8]
REF_GRIDS = [64, 128, 256]  # reference series; Richardson from the last two
STEADY_GRIDS = [16, 32, 64, 128, 256, 512, 1024]
RADAU_K = 64
EXPLICIT = [(16, 1e-6), (16, 1e-9), (32, 1e-9)]  # (cells, tolerance)
EXPLICIT_CAP = 30.0  # s of wall time per explicit run (compilation excluded)
# s of wall time per implicit start-up: a run whose step collapses (BDF at rtol 1e-3 on 128
# cells did on one machine, docs/performance.md §5) is recorded as capped, not waited for
STARTUP_CAP = 60.0
IMPLICIT_DT = [1e-3, 1e-5, 1e-7, 1e-9]  # s
IMPLICIT_K = 16
IMPLICIT_CAP = 20.0  # s
SCIPY = [(16, 1e-6), (32, 1e-4), (32, 1e-6), (32, 1e-8), (64, 1e-6)]  # (cells, rtol)
VOLUME_GRIDS = [16, 32, 64]

QUICK = dict(GRIDS=[16, 32, 64], RTOLS=[1e-3, 1e-5, 1e-7], REF_GRIDS=[32, 64, 128],
             STEADY_GRIDS=[16, 32, 64, 128, 256, 512], RADAU_K=32, EXPLICIT=[(16, 1e-9)],
             EXPLICIT_CAP=15.0, IMPLICIT_DT=[1e-3, 1e-7], SCIPY=[(16, 1e-6), (32, 1e-6)],
             VOLUME_GRIDS=[16, 32])

# Okabe–Ito colours; BDF's four grids differ in colour shade, marker and line style
METHOD_STYLE = {"BDF": ("#0072B2", "o"), "Radau": ("#E69F00", "s"), "CVODE": ("#D55E00", "P"), "CVODE-o5": ("#7a1f00", "X"),
                "pde-RK45": ("#009E73", "^"), "pde-implicit": ("#CC79A7", "x"), "scipy-BDF-dense": ("#888888", "D")}
BDF_GRID_STYLE = {16: ("#56B4E9", "v", ":"), 32: ("#0072B2", "o", "-."), 64: ("#003f63", "s", "--"),
                  128: ("#1b2a6b", "h", "-")}


def richardson(fine, coarse, p, ratio=2.0):
    return fine + (fine - coarse) / (ratio ** p - 1.0)


def order(e_coarse, e_fine, ratio=2.0):
    return math.log(abs(e_coarse) / abs(e_fine)) / math.log(ratio) if e_fine and e_coarse else math.nan


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    ap.add_argument("--quick", action="store_true", help="reduced set (~1.5 min)")
    ap.add_argument("--explicit-cap", type=float, default=None, help="wall cap per explicit run, s")
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "outputs",
                    help="output directory (default: outputs/)")
    a = ap.parse_args(argv)
    P = dict(GRIDS=GRIDS, RTOLS=RTOLS, REF_GRIDS=REF_GRIDS, STEADY_GRIDS=STEADY_GRIDS, RADAU_K=RADAU_K,
             EXPLICIT=EXPLICIT, EXPLICIT_CAP=EXPLICIT_CAP, STARTUP_CAP=STARTUP_CAP, IMPLICIT_DT=IMPLICIT_DT, SCIPY=SCIPY,
             VOLUME_GRIDS=VOLUME_GRIDS)
    if a.quick:
        P.update(QUICK)
    if a.explicit_cap is not None:
        P["EXPLICIT_CAP"] = a.explicit_cap
    a.out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    eq = bt.startup_pde()
    mat = eq.mat
    print(f"# work-precision: {bt.PRESET}, N = {bt.LOAD:g} Pa, ramp to {bt.U_FINAL} m/s in {bt.T_RAMP} s; "
          f"eps_shear = {eq.physics.eps_shear:g} 1/s, eps_slip = {eq.physics.eps_slip:g} m/s", flush=True)
    bt.run_bdf(eq, bt.rest_state(eq, 16), 0.3, rtol=1e-4)  # warm-up

    # ---- steady grid series: converged settled state and order in space -----------
    st = {K: steady.solve_complete(mat, bt.U_FINAL, N=bt.LOAD, points=K, physics=eq.physics)
          for K in P["STEADY_GRIDS"]}
    Ks = P["STEADY_GRIDS"]
    conv = {}
    order_space = {}
    print("steady grid series (same regularisation as the transient runs):")
    for key in ("S", "H"):
        v = np.array([getattr(st[K], key) for K in Ks])
        d = np.abs(np.diff(v))
        p_obs = [order(d[i], d[i + 1]) for i in range(len(d) - 1)]
        p = p_obs[-1]
        conv[key] = richardson(v[-1], v[-2], p)
        order_space[f"steady {key}"] = p_obs
        print(f"  {key}: " + ", ".join(f"K={K}: {x:.12g}" for K, x in zip(Ks, v)))
        print(f"     observed orders (successive differences): " + ", ".join(f"{x:.3f}" for x in p_obs)
              + f"; Richardson ({Ks[-2]}/{Ks[-1]}, p = {p:.3f}): {conv[key]:.12g}")
    conv["N"] = bt.LOAD

    # ---- problem 1 reference -------------------------------------------------------
    ref = {}
    for K in sorted(set(P["REF_GRIDS"]) | set(P["GRIDS"])):
        r = bt.reference(eq, bt.rest_state(eq, K), max(OBS_TIMES), OBS_TIMES)
        ref[K] = r
        print(f"reference K = {K}: rtol {r.tol:g}, {r.wall:.1f} s, {r.steps} steps, "
              + ", ".join(f"S({t}) = {r.value(t):.12g}" for t in OBS_TIMES), flush=True)
    RG = P["REF_GRIDS"]
    ref_inf = {}
    p_tr = {}
    for key in ("S", "H"):
        for t in OBS_TIMES:
            v = [ref[K].value(t, key) for K in RG]
            p = order(v[1] - v[0], v[2] - v[1])
            p_tr[(key, t)] = p
            ref_inf[(key, t)] = richardson(v[2], v[1], p if 1.0 < p < 3.0 else 2.0)
    print("transient reference grid orders (from " + "/".join(map(str, RG)) + "): "
          + ", ".join(f"{k}({t}): {p:.2f}" for (k, t), p in p_tr.items()), flush=True)
    S_scale = conv["S"]

    def errs1(run):
        """max over the observation times of |ΔS|/S_ss and |ΔH|/H: total and time errors."""
        out = {}
        for key, scale in (("S", S_scale), ("H", conv["H"])):
            tot, tim = [], []
            for t in OBS_TIMES:
                if t not in run.obs:
                    continue
                x = run.value(t, key)
                tot.append(abs(x - ref_inf[(key, t)]) / scale)
                if run.K in ref:
                    tim.append(abs(x - ref[run.K].value(t, key)) / scale)
            out[f"err_{key}_total"] = max(tot) if tot else math.nan
            out[f"err_{key}_time"] = max(tim) if tim else math.nan
        out["n_obs"] = sum(t in run.obs for t in OBS_TIMES)
        return out

    rows = []

    def record(problem, run, errs):
        r = {"problem": problem, "method": run.method, "K": run.K, "tol": run.tol, "status": run.status,
             "t_reached": run.t_reached, "wall_s": run.wall, "cpu_s": run.cpu, "compile_s": run.compile,
             "steps": run.steps, "nrhs": run.nrhs, "njev": run.njev,
             "failed_evaluations": run.extra.get("failed_evaluations", ""), **errs,
             "message": run.message.replace("\n", " ")[:300]}
        rows.append(r)
        print(f"  [{problem}] {run.method:15s} K={run.K:4d} tol={run.tol:.0e} {run.status:6s} "
              f"t={run.t_reached:.3g} wall={run.wall:.3g}s cpu={run.cpu:.3g}s steps={run.steps} nrhs={run.nrhs} "
              + " ".join(f"{k}={v:.2e}" for k, v in errs.items() if k.startswith("err") and isinstance(v, float))
              + (f" | {run.message[:160]}" if run.message else ""), flush=True)

    # ---- problem 1: methods -------------------------------------------------------
    print("problem 1: start-up transient, S and H at t = " + ", ".join(map(str, OBS_TIMES)) + " s")
    T1 = max(OBS_TIMES)
    for K in P["GRIDS"]:
        for rtol in P["RTOLS"]:
            r = bt.run_bdf(eq, bt.rest_state(eq, K), T1, OBS_TIMES, rtol=rtol, cap=P["STARTUP_CAP"])
            record("startup", r, errs1(r))
    for rtol in P["RTOLS"]:
        r = bt.run_bdf(eq, bt.rest_state(eq, P["RADAU_K"]), T1, OBS_TIMES, rtol=rtol, cls=RadauSolver,
                       cap=P["STARTUP_CAP"])
        record("startup", r, errs1(r))
    for rtol in P["RTOLS"]:
        r = bt.run_bdf(eq, bt.rest_state(eq, P["RADAU_K"]), T1, OBS_TIMES, rtol=rtol, cls=CVODESolver,
                       cap=P["STARTUP_CAP"])
        record("startup", r, errs1(r))
    # CVODE with all its BDF orders: loses at loose tolerances (the higher orders are not
    # A-stable), wins at tight ones (docs/performance.md §4)
    for rtol in P["RTOLS"]:
        r = bt.run_bdf(eq, bt.rest_state(eq, P["RADAU_K"]), T1, OBS_TIMES, rtol=rtol, cls=CVODESolver,
                       cap=P["STARTUP_CAP"], solver_kw={"max_order": 5}, name="CVODE-o5")
        record("startup", r, errs1(r))
    for K, rtol in P["SCIPY"]:
        r = bt.run_scipy_dense(eq, bt.rest_state(eq, K), T1, OBS_TIMES, rtol=rtol)
        record("startup", r, errs1(r))
    for K, tol in P["EXPLICIT"]:
        r = bt.run_explicit(eq, bt.rest_state(eq, K), T1, OBS_TIMES, tol=tol, cap=P["EXPLICIT_CAP"])
        e = errs1(r)
        if r.t_reached > 0 and e["n_obs"] == 0:
            # nothing observed yet: the error at the time it reached, against the same-grid reference
            rr = bt.reference(eq, bt.rest_state(eq, K), r.t_reached)
            e["err_S_time_at_t_reached"] = abs(bt.observe(eq, r.final, r.t_reached)["S"]
                                               - bt.observe(eq, rr.final, r.t_reached)["S"]) / S_scale
        record("startup", r, e)
    for dt in P["IMPLICIT_DT"]:
        r = bt.run_pde_implicit(eq, bt.rest_state(eq, IMPLICIT_K), T1, OBS_TIMES, dt=dt, cap=IMPLICIT_CAP)
        record("startup", r, errs1(r))

    # ---- problem 2: settled state ----------------------------------------------------
    print(f"problem 2: settled state at t = {T_SETTLED} s vs the converged steady solution "
          f"(S = {conv['S']:.12g} Pa, H = {conv['H']:.12g} m)")

    def errs2(run, K):
        o = run.obs.get(T_SETTLED)
        if not o:
            return {"err_S_total": math.nan, "err_H_total": math.nan, "err_S_time": math.nan, "err_H_time": math.nan}
        s = st.get(K) or steady.solve_complete(mat, bt.U_FINAL, N=bt.LOAD, points=K, physics=eq.physics)
        return {"err_S_total": abs(o["S"] - conv["S"]) / conv["S"], "err_H_total": abs(o["H"] - conv["H"]) / conv["H"],
                "err_S_time": abs(o["S"] - s.S) / s.S, "err_H_time": abs(o["H"] - s.H) / s.H}

    settled = {}
    for K in P["GRIDS"]:
        for rtol in (1e-4, 1e-6, 1e-8):
            r = bt.run_bdf(eq, bt.rest_state(eq, K), T_SETTLED, [T_SETTLED], rtol=rtol)
            settled[(K, rtol)] = r
            record("settled", r, errs2(r, K))
    r = bt.run_bdf(eq, bt.rest_state(eq, P["RADAU_K"]), T_SETTLED, [T_SETTLED], rtol=1e-6, cls=RadauSolver)
    record("settled", r, errs2(r, P["RADAU_K"]))
    for rtol in (1e-4, 1e-6, 1e-8):
        r = bt.run_bdf(eq, bt.rest_state(eq, P["RADAU_K"]), T_SETTLED, [T_SETTLED], rtol=rtol, cls=CVODESolver)
        record("settled", r, errs2(r, P["RADAU_K"]))
        r = bt.run_bdf(eq, bt.rest_state(eq, P["RADAU_K"]), T_SETTLED, [T_SETTLED], rtol=rtol, cls=CVODESolver,
                       solver_kw={"max_order": 5}, name="CVODE-o5")
        record("settled", r, errs2(r, P["RADAU_K"]))
    for K, rtol in P["SCIPY"][:2]:
        r = bt.run_scipy_dense(eq, bt.rest_state(eq, K), T_SETTLED, [T_SETTLED], rtol=rtol)
        record("settled", r, errs2(r, K))
    # volume mode: H held at the converged steady height, N computed; N -> LOAD as K grows
    vol_N = {}
    for K in P["VOLUME_GRIDS"]:
        eqv = GranularShearPDE(mat, eq.physics, M=mat.M_T, u_L=eq.u_L, N=History.from_table(bt.LOAD, "N", "Pa"),
                               mode="volume", H_target=conv["H"])
        r = bt.run_bdf(eqv, bt.rest_state(eqv, K), T_SETTLED, [T_SETTLED], rtol=1e-6)
        r.method = "BDF"
        o = r.obs.get(T_SETTLED)
        sv = steady.solve_complete(mat, bt.U_FINAL, H=conv["H"], points=K, physics=eq.physics)
        e = {"err_N_total": abs(o["N"] - bt.LOAD) / bt.LOAD if o else math.nan,
             "err_N_time": abs(o["N"] - sv.N) / sv.N if o else math.nan,
             "err_S_total": abs(o["S"] - conv["S"]) / conv["S"] if o else math.nan}
        vol_N[K] = (o["N"] if o else math.nan, sv.N)
        record("settled-volume", r, e)

    # ---- orders ----------------------------------------------------------------------
    print("\nmeasured orders")
    for key in ("S", "H"):
        print(f"  space, steady {key} (successive grid halvings " + "/".join(map(str, Ks)) + "): "
              + ", ".join(f"{x:.3f}" for x in order_space[f"steady {key}"]))
    for rtol in (1e-6, 1e-8):
        e = [abs(settled[(K, rtol)].value(T_SETTLED) - conv["S"]) for K in P["GRIDS"]]
        print(f"  space, settled transient S (rtol {rtol:g}, K = {P['GRIDS']}): "
              + ", ".join(f"{order(e[i], e[i + 1]):.3f}" for i in range(len(e) - 1)))
    nk = [abs(vol_N[K][0] - bt.LOAD) for K in P["VOLUME_GRIDS"]]
    print(f"  space, settled N in volume mode (K = {P['VOLUME_GRIDS']}): "
          + ", ".join(f"{order(nk[i], nk[i + 1]):.3f}" for i in range(len(nk) - 1))
          + "  (N: " + ", ".join(f"{vol_N[K][0]:.9g}" for K in P["VOLUME_GRIDS"]) + " Pa)")
    for t in OBS_TIMES:
        e = [abs(ref[K].value(t) - ref_inf[("S", t)]) for K in sorted(ref)]
        print(f"  space, transient S({t}) (rtol 1e-10, K = {sorted(ref)}): "
              + ", ".join(f"{order(e[i], e[i + 1]):.3f}" for i in range(len(e) - 1)))
    for method, K in (("BDF", 64 if 64 in P["GRIDS"] else P["GRIDS"][-1]), ("Radau", P["RADAU_K"]),
                      ("CVODE", P["RADAU_K"]), ("CVODE-o5", P["RADAU_K"])):
        sel = [r for r in rows if r["problem"] == "startup" and r["method"] == method and r["K"] == K
               and r["status"] == "ok" and r["err_S_time"] > 0]
        if len(sel) >= 2:
            x = np.log10([r["tol"] for r in sel])
            y = np.log10([r["err_S_time"] for r in sel])
            p = np.polyfit(x, y, 1)[0]
            per = [order(sel[i]["err_S_time"], sel[i + 1]["err_S_time"], sel[i]["tol"] / sel[i + 1]["tol"])
                   for i in range(len(sel) - 1)]
            print(f"  time, {method} K = {K}: error of S ∝ rtol^{p:.2f} (least squares, rtol "
                  f"{sel[0]['tol']:g}..{sel[-1]['tol']:g}); per step of rtol: " + ", ".join(f"{q:.2f}" for q in per))
            print(f"        halving rtol shrinks the error by ~{2 ** p:.2f}x")

    # ---- outputs ---------------------------------------------------------------------
    keys = []
    for r in rows:
        for k in r:
            if k not in keys:
                keys.append(k)
    with open(a.out / "work_precision.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
    plot(rows, a.out / "work_precision.png")
    print(f"\nwrote {a.out / 'work_precision.csv'} and {a.out / 'work_precision.png'}; "
          f"total run time {time.perf_counter() - t_start:.0f} s")
    return rows


def plot(rows, path):
    """Error against CPU time (process time: on a shared machine the wall column also counts
    the other users), one panel per problem; legend in its own column, outside the data."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker  # noqa: F401

    panels = [("startup", "err_S_total", "start-up: total error of S(t)\n(vs Richardson reference)"),
              ("startup", "err_S_time", "start-up: time-integration error\nof S(t) (same grid)"),
              ("settled", "err_S_total", "settled: error of S\nvs converged steady")]
    fig, axes = plt.subplots(1, len(panels), figsize=(14, 5.0), squeeze=False)
    handles = {}
    for i, (prob, col, title) in enumerate(panels):
        ax = axes[0, i]
        groups = {}
        for r in rows:
            if r["problem"] != prob:
                continue
            e = r.get(col, math.nan)
            if not (isinstance(e, float) and e > 0 and math.isfinite(e)) or not r["cpu_s"] > 0:
                continue
            groups.setdefault((r["method"], r["K"]), []).append(r)
        for (m, K), rs in sorted(groups.items()):
            c, mk = METHOD_STYLE.get(m, ("k", "."))
            ls = "-"
            if m == "BDF":
                c, mk, ls = BDF_GRID_STYLE.get(K, (c, mk, "-"))
            rs = sorted(rs, key=lambda r: -r["tol"])
            x = [r["cpu_s"] for r in rs]
            y = [r[col] for r in rs]
            capped = any(r["status"] != "ok" for r in rs)
            (h,) = ax.loglog(x, y, marker=mk, color=c, ls=ls if len(rs) > 1 else "none", ms=5,
                             mfc="none" if capped else c, lw=1.2)
            handles.setdefault(f"{m}, K = {K}" + (" (capped)" if capped else ""), h)
        ax.set_xlabel("CPU time (s)")
        if i == 0:
            ax.set_ylabel("relative error of S")
        ax.set_title(title, fontsize=9)
        ax.grid(True, which="major", alpha=0.3)
        ax.tick_params(labelsize=8)
        ax.xaxis.set_major_locator(matplotlib.ticker.LogLocator(numticks=6))
        ax.yaxis.set_major_locator(matplotlib.ticker.LogLocator(numticks=7))
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    fails = [f"K={r['K']}, dt={r['tol']:g} s: {r['status']}\n    at t = {r['t_reached']:.2g} s"
             for r in rows if r["problem"] == "startup" and r["method"] == "pde-implicit"]
    labels = sorted(handles, key=lambda k: (k.split(",")[0], int(k.split("K = ")[1].split()[0])))
    leg = fig.legend([handles[k] for k in labels], labels, loc="upper left", bbox_to_anchor=(0.83, 0.93),
                     fontsize=8, frameon=False)
    if fails:
        fig.text(0.835, 0.06, "py-pde implicit Euler\n(no error: did not\nreach t = 0.1 s):\n" + "\n".join(fails),
                 fontsize=7, va="bottom")
    fig.suptitle("work–precision, glass start-up (N = 1000 Pa, u_L 0 → 1.2 m/s in 0.2 s); open markers: capped "
                 "runs (error over the observation times they reached)", fontsize=10)
    fig.tight_layout(rect=(0, 0, 0.82, 0.95))
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return leg


if __name__ == "__main__":
    main()
