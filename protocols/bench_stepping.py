"""Side-by-side timing of the default start-up's BDF stepping, for comparing codes.

What it measures
----------------
The default start-up of ``bench_transient.py`` (glass, N = 1000 Pa, u_L ramped from rest to
1.2 m/s in 0.2 s, 64 cells, t = 0 → 5 s, BDF at rtol 1e-6), ``--repeat`` times in one
process after a warm-up, printing the steps, the S error against the steady solver and the
fastest and median CPU time of the stepping. On a shared machine whose speed drifts, run it
for two checkouts in turn, several times each, and compare the fastest runs:

    for i in 1 2 3 4 5 6; do
        for c in ../old-checkout .; do PYTHONPATH=$c python protocols/bench_stepping.py; done
    done

(the script uses only helpers that exist since 45fc2be, so an older
checkout on PYTHONPATH runs it unchanged). About 5 s per process.

Usage: ``python protocols/bench_stepping.py [--repeat N] [--rtol R]``
"""

import argparse
import statistics
import sys

import transient
from transient.experiments.benchmarks import U_FINAL, LOAD, rest_state, run_bdf, startup_pde
from transient.solve import steady

# parameters -------------------------------------------------------------------------
REPEAT = 3
CELLS = 64
T_END = 5.0  # s


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=REPEAT, help=f"timed runs (default {REPEAT})")
    ap.add_argument("--rtol", type=float, default=1e-6, help="relative tolerance (default 1e-6)")
    a = ap.parse_args(argv)
    if a.repeat < 1:
        sys.exit("parameter 'repeat' must be >= 1")
    eq = startup_pde()
    state = rest_state(eq, CELLS)
    run_bdf(eq, state, T_END, rtol=a.rtol)  # warm-up: numba's cache, the first controller
    S_ss = steady.solve_complete(eq.mat, U_FINAL, N=LOAD, points=CELLS, physics=eq.physics).S
    cpu = []
    for _ in range(a.repeat):
        r = run_bdf(eq, state, T_END, [T_END], rtol=a.rtol)
        cpu.append(r.cpu)
    print(f"{transient.__file__}: BDF rtol {a.rtol:g}, {r.steps} steps, S error {abs(r.value(T_END) - S_ss) / S_ss:.3g}; "
          f"stepping CPU fastest {min(cpu):.3f} s, median {statistics.median(cpu):.3f} s of {a.repeat}")


if __name__ == "__main__":
    main()
