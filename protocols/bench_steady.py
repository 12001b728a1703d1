#!/usr/bin/env python3
"""Timing of the steady solver (:mod:`transient.steady`) against the project's budget.

Budget: one steady point on 41 cells in under 10 ms after warm-up; the figure set
(``protocols/paper_figures.py``) in under 60 s.

Measures, after a warm-up that loads the numba caches:

* one steady point of complete shearing of the glass beads on ``--points`` cells (default 41),
  median and minimum over ``--repeat`` runs, in load mode (N = 1000 Pa) and volume mode
  (ν̄ = 0.522), each (i) from the built-in guess, (ii) continued from a neighbouring
  solution at 1 % lower u_L (what a sweep along a curve costs), (iii) restarted from its own
  solution (the floor: one Jacobian and solve);
* the cost of one operator evaluation and of the two Jacobians (block-tridiagonal: 6
  evaluations; dense, volume mode: 2K evaluations);
* a prototype of a faster constant-volume solve (:func:`bordered_volume_solve`: the
  load-mode banded Jacobian bordered by ln N and the height constraint), checked against
  steady.solve_complete;
* with ``--figures`` the wall time of the figure set (runs paper_figures.main into a
  temporary directory).

Prints a table. Run time: ~10 s, plus ~35 s with --figures. Usage::

    python3 protocols/bench_steady.py [--points K] [--repeat R] [--figures]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from transient import operator as op  # noqa: E402
from transient import params, steady  # noqa: E402
from transient.jacobian import block_jacobian, dense_jacobian  # noqa: E402

# ---------------------------------------------------------------------------------- parameters
POINTS = 41
REPEAT = 30
U_L = 1.2  # m/s (u_L/√(gd) = 9.0 for the glass beads)
N_LOAD = 1000.0  # Pa, load mode
NU_MEAN = 0.522  # volume mode
BUDGET_POINT_MS = 10.0
BUDGET_FIGURES_S = 60.0


def bordered_volume_solve(mat, u_L, nu_mean, K, guess=None, tol=1e-11, maxit=60):
    """PROTOTYPE (not used by the package): constant-volume steady state by Newton on
    (u, ln T, ln N) with the load-mode block-tridiagonal Jacobian bordered by one column
    ∂F/∂ln N and one row ∂H/∂(ln T, ln N) (H = Σ Δm/(ρ_p ν_j), ν_j from the normal-stress
    balance), solved by two banded solves. Same discrete equations as
    steady.solve_complete(nu_mean=...); returns (S, N, iterations)."""
    from scipy.linalg import solve_banded

    from transient.closures import dNf, df1, f1
    from transient.jacobian import block_to_banded

    H_t = mat.M_T / (mat.rho_p * nu_mean)
    if guess is None:
        al = steady.analytic_limit(mat, u_L, H=H_t)
        N = max(al["N"], 1.0)
        u, w = steady._guess(mat, steady.STEADY_PHYSICS, K, mat.M_T, N, u_L, H_t)
    else:
        N, u, w = guess.N, guess.u * (u_L / guess.u_L), guess.w.copy()
    prob = steady._Problem(mat, steady.STEADY_PHYSICS, K, mat.M_T, N, u_L, "plate", False, None)
    P, D, dm, rho = prob.P, prob.D, prob.dm, mat.rho_p
    s = np.log(N)
    for it in range(1, maxit + 1):
        N = float(np.exp(s))
        J, F = block_jacobian(u, w, dm, N, 0.0, u_L, 0.0, P, D, prob.uscale)
        nu, T, H = D[op.R_NU, :K].copy(), D[op.R_T, :K].copy(), D[op.R_SCAL, op.S_H]
        dsig = rho * df1(nu, mat.eta, mat.nu0) * T + dNf(nu, mat.Fr, mat.n, mat.nu0, mat.nu_min, mat.m_onset)
        dHdnu = -dm / (rho * nu * nu)
        c = np.zeros(2 * K)
        c[1::2] = dHdnu * (-rho * f1(nu, mat.eta, mat.nu0) * T / dsig)
        dHs = float(np.sum(dHdnu * N / dsig))
        h = 1e-7
        dup, dwp = np.empty(K), np.empty(K)
        op.evaluate(u, w, dm, N * np.exp(h), 0.0, u_L, 0.0, P, dup, dwp, D)
        b = np.empty(2 * K)
        b[0::2] = (dup - F[0]) / h
        b[1::2] = (dwp - F[1]) / h
        rhs = np.empty(2 * K)
        rhs[0::2], rhs[1::2] = F[0], F[1]
        ab = -block_to_banded(J)
        y1 = solve_banded((3, 3), ab, rhs, check_finite=False)
        y2 = solve_banded((3, 3), ab, -b, check_finite=False)
        ds = (-(H - H_t) - c @ y1) / (dHs - c @ y2)
        dx = y1 - ds * y2
        du, dw = dx[0::2], dx[1::2]
        big = max(np.max(np.abs(dw)), abs(ds))
        lam = min(1.0, 3.0 / max(big, 1e-300))
        u, w, s = u + lam * du, w + lam * dw, s + lam * ds
        if lam == 1.0 and max(np.max(np.abs(du)) / prob.uscale, big) < tol:
            break
    N = float(np.exp(s))
    op.evaluate(u, w, dm, N, 0.0, u_L, 0.0, P, np.empty(K), np.empty(K), D)
    return -D[op.R_TAU, 0], N, it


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

    # prototype: bordered banded Newton for constant volume (a possible fix for steady.py)
    rv0 = ref["volume"]
    S_b, N_b, its_b = bordered_volume_solve(mat, U_L, NU_MEAN, K)
    agree = max(abs(S_b / rv0.S - 1), abs(N_b / rv0.N - 1))
    proto = []
    for name, g in (("built-in guess", None), ("continued, u_L -1 %", near["volume"])):
        its = bordered_volume_solve(mat, U_L, NU_MEAN, K, guess=g)[2]
        med, mn = timeit(lambda g=g: bordered_volume_solve(mat, U_L, NU_MEAN, K, guess=g), R)
        proto.append(("volume*", name, its, 1e3 * med, 1e3 * mn))

    # operator and Jacobian costs
    r = ref["load"]
    prob = steady._Problem(mat, steady.STEADY_PHYSICS, K, mat.M_T, N_LOAD, U_L, "plate", False, None)
    probv = steady._Problem(mat, steady.STEADY_PHYSICS, K, mat.M_T, ref["volume"].N, U_L, "plate", True,
                            ref["volume"].H)
    rv = ref["volume"]
    ev = timeit(lambda: prob.F(r.u, r.w), 200)[0]
    evv = timeit(lambda: probv.F(rv.u, rv.w), 200)[0]
    bj = timeit(lambda: block_jacobian(r.u, r.w, prob.dm, N_LOAD, 0.0, U_L, 0.0, prob.P, prob.D, prob.uscale), 50)[0]
    dj = timeit(lambda: dense_jacobian(rv.u, rv.w, probv.dm, rv.N, 0.0, U_L, 0.0, probv.P, probv.D,
                                       probv.uscale), 10)[0]

    print(f"steady point, glass, u_L = {U_L} m/s, {K} cells; median/min of {R} after warm-up ({warm:.1f} s)")
    print(f"{'mode':7s} {'start':22s} {'Newton its':>10s} {'median ms':>10s} {'min ms':>8s}  budget {BUDGET_POINT_MS:g} ms")
    for m, name, its, med, mn in rows:
        flag = "ok" if med < BUDGET_POINT_MS else "OVER"
        print(f"{m:7s} {name:22s} {its:10d} {med:10.2f} {mn:8.2f}  {flag}")
    for m, name, its, med, mn in proto:
        flag = "ok" if med < BUDGET_POINT_MS else "OVER"
        print(f"{m:7s} {name:22s} {its:10d} {med:10.2f} {mn:8.2f}  {flag}")
    print(f"  * prototype bordered banded Newton (bench_steady.bordered_volume_solve), same equations: "
          f"S, N agree with steady.solve_complete to {agree:.1e}")
    print(f"operator evaluation: load {1e3 * ev:.3f} ms, volume {1e3 * evv:.3f} ms (inner Newton on N)")
    print(f"Jacobian: block-tridiagonal (load) {1e3 * bj:.2f} ms; dense (volume, {2 * K} evaluations) {1e3 * dj:.1f} ms")

    if a.figures:
        sys.path.insert(0, str(ROOT / "protocols"))
        import paper_figures

        with tempfile.TemporaryDirectory() as d:
            t = time.perf_counter()
            paper_figures.main(["--outdir", d])
            el = time.perf_counter() - t
        flag = "ok" if el < BUDGET_FIGURES_S else "OVER"
        print(f"figure set (paper_figures.py, figs 3, 4, 5a-c, 6): {el:.1f} s wall  budget {BUDGET_FIGURES_S:g} s  {flag}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
