"""Cost of one dense LU solve and factorisation of BDF's Newton matrix: scipy's wrappers against LAPACK directly.

What it measures
----------------
A locked layer of 24 cells has 2·24 + 1 = 49 unknowns and a dense Jacobian; BDF factors
its Newton matrix I − cJ and solves with it thousands of times per staircase (the 160 Pa
staircase of ``uL_hysteresis.py``: 6,093 solves, 1,171 factorisations). This script times
scipy's ``lu_solve``/``lu_factor`` (what scipy's BDF calls) against LAPACK's
``dgetrs``/``dgetrf`` called directly (what ``transient.solve.banded.dense_bdf`` calls) on
a random well-conditioned matrix of that size, checks that both give the same bits, and
prints µs per call (fastest of ``--repeat`` batches). About 10 s.

Usage: ``python protocols/bench_lu.py [--n N] [--calls C] [--repeat R]``
"""

import argparse
import time

import numpy as np
from scipy.linalg import lapack, lu_factor, lu_solve

# parameters -------------------------------------------------------------------------
N = 49          # unknowns: a locked layer of 24 cells (u, ln T per cell, M_s)
CALLS = 20000   # calls per timed batch
REPEAT = 5      # batches; the fastest is reported


def per_call(f, calls, repeat):
    """Fastest wall time per call of f() over ``repeat`` batches of ``calls``, in µs."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(calls):
            f()
        best = min(best, (time.perf_counter() - t0) / calls)
    return best * 1e6


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=N, help=f"matrix size (default {N})")
    ap.add_argument("--calls", type=int, default=CALLS, help=f"calls per batch (default {CALLS})")
    ap.add_argument("--repeat", type=int, default=REPEAT, help=f"batches (default {REPEAT})")
    a = ap.parse_args(argv)
    for name, v in (("n", a.n), ("calls", a.calls), ("repeat", a.repeat)):
        if v < 1:
            ap.error(f"--{name} = {v} is outside the allowed range >= 1")

    # set-up: a random matrix like I − cJ (diagonally dominant) and a right-hand side
    rng = np.random.default_rng(1)
    A = rng.normal(size=(a.n, a.n)) + a.n * np.eye(a.n)
    b = rng.normal(size=a.n)
    LU = lu_factor(A)
    lu_d, piv_d, _ = lapack.dgetrf(A)
    same = (np.array_equal(LU[0], lu_d) and np.array_equal(LU[1], piv_d)
            and np.array_equal(lu_solve(LU, b), lapack.dgetrs(lu_d, piv_d, b)[0]))

    # run
    t_solve = per_call(lambda: lu_solve(LU, b.copy(), overwrite_b=True), a.calls, a.repeat)
    t_getrs = per_call(lambda: lapack.dgetrs(lu_d, piv_d, b.copy(), overwrite_b=1), a.calls, a.repeat)
    t_fact = per_call(lambda: lu_factor(A.copy(), overwrite_a=True), a.calls // 4, a.repeat)
    t_getrf = per_call(lambda: lapack.dgetrf(A.copy(), overwrite_a=0), a.calls // 4, a.repeat)

    # output
    print(f"{a.n}x{a.n}: solve lu_solve {t_solve:.1f} us, dgetrs {t_getrs:.1f} us; "
          f"factorisation lu_factor {t_fact:.1f} us, dgetrf {t_getrf:.1f} us; same bits: {same}")


if __name__ == "__main__":
    main()
