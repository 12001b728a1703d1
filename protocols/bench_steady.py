#!/usr/bin/env python3
"""Timing of the steady solver (:mod:`transient.steady`) against the project's budget.

Budget: one steady point on 41 cells in under 10 ms after warm-up; the figure set
(``protocols/paper_figures.py``) in under 60 s.

Measures, after a warm-up that loads the numba caches:

* one steady point of complete shearing of the glass beads on ``--points`` cells (default 41),
  median and minimum over ``--repeat`` runs, in load mode (N = 1000 Pa) and volume mode
  (ν̄ = 0.522, the bordered banded Newton with N as an unknown), each (i) from the built-in
  guess, (ii) continued from a neighbouring solution at 1 % lower u_L (what a sweep along a
  curve costs), (iii) restarted from its own solution (the floor: one Jacobian and solve);
* a check of the volume-mode point: a load-mode solve at its N gives back its height and S;
* the cost of one operator evaluation, of the block-tridiagonal Jacobian (6 evaluations),
  of one bordered volume-mode Newton step (Jacobian, one more evaluation for ∂F/∂ln N,
  banded solve with two right-hand sides, height solve), and of the dense Jacobian
  (2K evaluations) that the volume mode used before and the transient BDF still uses in
  volume mode;
* with ``--figures`` the wall time of the figure set (runs paper_figures.main into a
  temporary directory);
* the branch search of ``steady`` (docs/branches.md: the steady solver's own result, the
  deflated search, the transient stability of every state found and the selection), on
  ``--points`` cells, for cases with one state (budget: well under 50 ms) and for the
  bistable polystyrene case (without its start-up transient, which only runs when several
  stable states are found, and with it);
* one continuation of 200 points on 41 cells with the stability of every point (budget
  2 s): glass, 1000 Pa, u_L from 1.2 m/s upward with steps capped so that 200 points are
  taken;
* with ``--partial`` the whole-process time of ``python -m transient steady --partial``
  (glass, 160 Pa, 0.25 m/s) on 41 … 161 cells (budget 15 s at 161 cells, cost roughly
  linear in the cells).

Prints a table. Run time: ~15 s (~20 s more after a source change recompiles numba), plus
~3 s with --figures and ~30 s with --partial. Usage::

    python3 protocols/bench_steady.py [--points K] [--repeat R] [--figures] [--partial]
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

from transient.physics import params  # noqa: E402
from transient.solve import steady  # noqa: E402
from transient.discrete.jacobian import block_jacobian, dense_jacobian  # noqa: E402
from transient.discrete.parameters import param_vector  # noqa: E402
from transient.discrete.operator import N_LAST  # noqa: E402

# ---------------------------------------------------------------------------------- parameters
POINTS = 41
REPEAT = 30
U_L = 1.2  # m/s (u_L/√(gd) = 9.0 for the glass beads)
N_LOAD = 1000.0  # Pa, load mode
NU_MEAN = 0.522  # volume mode
BUDGET_POINT_MS = 10.0
BUDGET_FIGURES_S = 60.0
BUDGET_SEARCH_MS = 50.0  # steady with the branch search, one state, 41 cells
BUDGET_CONTINUATION_S = 2.0  # 200 points with stability, 41 cells
BUDGET_PARTIAL_S = 15.0  # steady --partial at 161 cells, whole process
PARTIAL_POINTS = (41, 61, 81, 101, 121, 141, 161)


def timeit(fn, repeat):
    ts = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return statistics.median(ts), min(ts)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--points", type=int, default=POINTS, help=f"cells (default {POINTS})")
    ap.add_argument("--repeat", type=int, default=REPEAT, help=f"timed repetitions (default {REPEAT})")
    ap.add_argument("--figures", action="store_true", help="also time protocols/paper_figures.py")
    ap.add_argument("--partial", action="store_true", help="also time steady --partial on 41 ... 161 cells")
    a = ap.parse_args(argv)
    K, R = a.points, a.repeat
    mat = params.material("glass")

    t0 = time.perf_counter()
    kw = {"load": {"N": N_LOAD}, "volume": {"nu_mean": NU_MEAN}}
    ref = {m: steady.solve_complete(mat, U_L, points=K, **kw[m]) for m in kw}  # warm-up
    near = {m: steady.solve_complete(mat, 0.99 * U_L, points=K, **kw[m]) for m in kw}
    warm = time.perf_counter() - t0

    rows = []
    for m in ("load", "volume"):
        cases = {
            "built-in guess": lambda m=m: steady.solve_complete(mat, U_L, points=K, **kw[m]),
            "continued, u_L -1 %": lambda m=m: steady.solve_complete(mat, U_L, points=K, guess=near[m], **kw[m]),
            "own solution": lambda m=m: steady.solve_complete(mat, U_L, points=K, guess=ref[m], **kw[m]),
        }
        for name, fn in cases.items():
            its = fn().iterations
            med, mn = timeit(fn, R)
            rows.append((m, name, its, 1e3 * med, 1e3 * mn))

    # independent check of the volume-mode point: load mode at its N must give back its
    # height (imposed) and its S
    rv = ref["volume"]
    chk = steady.solve_complete(mat, U_L, N=rv.N, points=K)
    agree_H, agree_S = abs(chk.H / rv.H - 1), abs(chk.S / rv.S - 1)

    # operator, Jacobian and Newton-step costs
    r = ref["load"]
    prob = steady._Problem(mat, steady.STEADY_PHYSICS, K, mat.M_T, N_LOAD, U_L, "plate", False, None)
    probv = steady._Problem(mat, steady.STEADY_PHYSICS, K, mat.M_T, rv.N, U_L, "plate", True, rv.H)
    sv = math.log(rv.N)
    Pv = param_vector(mat, volume=True, H_target=rv.H)  # the operator's own volume mode
    Pv[N_LAST] = rv.N
    ev = timeit(lambda: prob.F(r.u, r.w), 200)[0]
    bj = timeit(lambda: block_jacobian(r.u, r.w, prob.dm, N_LOAD, 0.0, U_L, 0.0, prob.P, prob.D, prob.uscale), 50)[0]
    st_load = timeit(lambda: prob.step(r.u, r.w, 0.0), 50)[0]
    st_vol = timeit(lambda: probv.step(rv.u, rv.w, 0.0, sv), 50)[0]
    hs = timeit(lambda: probv.project(rv.w, sv), 200)[0]
    dj = timeit(lambda: dense_jacobian(rv.u, rv.w, probv.dm, rv.N, 0.0, U_L, 0.0, Pv, probv.D,
                                       probv.uscale), 10)[0]

    print(f"steady point, glass, u_L = {U_L} m/s, {K} cells; median/min of {R} after warm-up ({warm:.1f} s)")
    print(f"{'mode':7s} {'start':22s} {'Newton its':>10s} {'median ms':>10s} {'min ms':>8s}  budget {BUDGET_POINT_MS:g} ms")
    for m, name, its, med, mn in rows:
        flag = "ok" if med < BUDGET_POINT_MS else "OVER"
        print(f"{m:7s} {name:22s} {its:10d} {med:10.2f} {mn:8.2f}  {flag}")
    print(f"volume-mode check: load mode at its N = {rv.N:.6g} Pa gives H to {agree_H:.1e} and S to "
          f"{agree_S:.1e} (relative)")
    print(f"operator evaluation (load mode) {1e3 * ev:.3f} ms; block-tridiagonal Jacobian {1e3 * bj:.2f} ms")
    print(f"Newton step: load {1e3 * st_load:.2f} ms, volume (bordered) {1e3 * st_vol:.2f} ms "
          f"(height solve for ln N {1e3 * hs:.3f} ms)")
    print(f"dense Jacobian (former volume mode, {2 * K} evaluations): {1e3 * dj:.1f} ms")

    bench_branches(K, R)
    bench_continuation()
    if a.partial:
        bench_partial()
    if a.figures:
        import subprocess

        with tempfile.TemporaryDirectory() as d:  # a whole process, as a user runs it
            t = time.perf_counter()
            subprocess.run([sys.executable, str(ROOT / "protocols" / "paper_figures.py"), "--outdir", d], check=True,
                           capture_output=True)
            el = time.perf_counter() - t
        flag = "ok" if el < BUDGET_FIGURES_S else "OVER"
        print(f"figure set (paper_figures.py, figs 3, 4, 5a-c, 6): {el:.1f} s wall  budget {BUDGET_FIGURES_S:g} s  {flag}")
    return 0


def bench_branches(K, R):
    """steady with the branch search (transient.solve.branches.search), median/min of R."""
    from transient.solve import branches

    cases = [
        ("glass, 1000 Pa, 1.2 m/s", params.material("glass"), 1.2, {"N": 1000.0}),
        ("glass, nu_mean 0.522, 1.2 m/s", params.material("glass"), 1.2, {"nu_mean": 0.522}),
        ("polystyrene, 500 Pa, 2 m/s", params.material("polystyrene"), 2.0, {"N": 500.0}),
        ("glass-fr100, 1000 Pa, 0.8 m/s", params.material("glass-fr100"), 0.8, {"N": 1000.0}),
        ("bistable: polystyrene e_w 0.9, 3000 Pa, 3 m/s", params.material("polystyrene", e_w=0.9), 3.0,
         {"N": 3000.0}),
    ]
    print(f"\nsteady with the branch search, {K} cells; median/min of {R} (budget {BUDGET_SEARCH_MS:g} ms "
          f"with one state)")
    print(f"{'case':48s} {'states':>6s} {'stable':>6s} {'median ms':>10s} {'min ms':>8s}  selection")
    for name, mat, uL, kw in cases:
        branches.search(mat, uL, points=K, select_state=False, **kw)  # warm-up
        f = branches.search(mat, uL, points=K, select_state=False, **kw)
        med, mn = timeit(lambda: branches.search(mat, uL, points=K, select_state=False, **kw), R)
        n_st = sum(s.stable for s in f.admissible)
        t = time.perf_counter()
        sel = branches.search(mat, uL, points=K, **kw).selection
        t_sel = time.perf_counter() - t
        flag = ("ok" if 1e3 * med < BUDGET_SEARCH_MS else "OVER") if len(f.admissible) == 1 else ""
        print(f"{name:48s} {len(f.admissible):6d} {n_st:6d} {1e3 * med:10.2f} {1e3 * mn:8.2f}  {flag} "
              f"{sel.rule} ({1e3 * t_sel:.0f} ms with the selection)")


def bench_continuation(n_points=200, K=41):
    """One continuation of n_points on K cells with the stability of every point."""
    from transient.solve.continuation import Continuation
    from transient.solve.family import Family

    mat = params.material("glass")
    fam = Family(mat, "u_L", N=N_LOAD, points=K)
    r = steady.solve_complete(mat, U_L, N=N_LOAD, points=K)
    z = fam.pack(r.u, r.w)
    # steps capped at 0.0045 of the window: the 200th point is reached before u_L = 10 m/s
    Continuation(fam, ds=0.0045, ds_max=0.0045, max_points=20).run(z, U_L, 10.0)  # warm-up
    t = time.perf_counter()
    c = Continuation(fam, ds=0.0045, ds_max=0.0045, max_points=n_points).run(z, U_L, 10.0, stability=False)
    t_cont = time.perf_counter() - t
    t = time.perf_counter()
    c = Continuation(fam, ds=0.0045, ds_max=0.0045, max_points=n_points).run(z, U_L, 10.0, stability=True)
    t_all = time.perf_counter() - t
    flag = "ok" if t_all < BUDGET_CONTINUATION_S else "OVER"
    print(f"\ncontinuation, glass {N_LOAD:g} Pa, u_L from {U_L} to {c.points[-1].lam:.3f} m/s, {len(c.points)} points, "
          f"{K} cells: {t_cont:.2f} s without stability, {t_all:.2f} s with it "
          f"({1e3 * t_all / len(c.points):.1f} ms per point)  budget {BUDGET_CONTINUATION_S:g} s  {flag}")


def bench_partial():
    """Whole-process wall time of steady --partial (glass, 160 Pa, 0.25 m/s) against the cells."""
    import json
    import subprocess

    print("\nsteady --partial, glass, 160 Pa, 0.25 m/s (whole process, python -m transient)")
    print(f"{'cells':>5s} {'wall s':>7s} {'per cell ms':>11s} {'S Pa':>14s} {'M_s/M_T':>10s}")
    base = None
    for K in PARTIAL_POINTS:
        t = time.perf_counter()
        p = subprocess.run([sys.executable, "-m", "transient", "steady", "--material", "glass", "--N", "160",
                            "--uL", "0.25", "--partial", "--points", str(K), "--json"], cwd=ROOT,
                           capture_output=True, text=True)
        el = time.perf_counter() - t
        r = json.loads(p.stdout)
        base = base or (K, el)
        flag = "  budget 15 s " + ("ok" if el < BUDGET_PARTIAL_S else "OVER") if K == PARTIAL_POINTS[-1] else ""
        print(f"{K:5d} {el:7.2f} {1e3 * el / K:11.1f} {r['S']:14.8f} {r['M_s'] / r['M_T']:10.6f}{flag}")


if __name__ == "__main__":
    raise SystemExit(main())
