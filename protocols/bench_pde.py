r"""Work–precision of the package's implicit solvers on a py-pde problem that is not ours.

What it simulates
-----------------
The Brusselator, a stiff two-field reaction–diffusion system, with py-pde's own expression
PDE on a 1-D grid of 256 cells over [0, 32] (Neumann boundaries):

    ∂u/∂t = D_u ∂²u/∂x² + a − (b + 1) u + u² v,    ∂v/∂t = D_v ∂²v/∂x² + b u − u² v

with a = 1, b = 3, D_u = 1, D_v = 100 (diffusion of v sets the stiffness: |λ| ≈ 4 D_v/Δx²
≈ 2.6e4), from u = a, v = b/a plus 10 % noise, to t = 10.

Methods, side by side (compilation excluded by a warm-up run of each)
---------------------------------------------------------------------
* ``transient-bdf``, ``transient-radau``, ``transient-cvode``: py-pde's compiled rate, coloured
  finite-difference Jacobian on the grid's stencil (6 colours), persistent stepper;
* py-pde's ``scipy`` solver with ``method="BDF"`` (scipy's dense finite-difference Jacobian);
* py-pde's explicit adaptive Runge–Kutta (``runge-kutta``, ``adaptive=True``), numba.

Error: max |Δ| of (u, v) at t = 10 against py-pde's ``scipy`` solver with Radau at
rtol = atol = 1e-12, relative to max |(u, v)|. Times: process (CPU) time of the stepping
from t = 0.1 to 10 (py-pde compiles the rate and its steppers anew for every solver, lazily
on the first steps, 2–7 s here: left out).

Run time: about 1–2 minutes on 2 cores. Writes outputs/bench_pde.csv and prints the table.

Usage: ``python protocols/bench_pde.py [--out DIR]``
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import numpy as np
import pde

import transient  # noqa: F401  (registers the solvers "transient-bdf", "-radau", "-cvode")
from transient.experiments.benchmarks import StepClock

# parameters -----------------------------------------------------------------------
CELLS = 256
LENGTH = 32.0
A, B, D_U, D_V = 1.0, 3.0, 1.0, 100.0
T_END = 10.0
T_CLOCK = 0.1  # the stepping is timed from here to T_END: numba compiles on the first steps
RTOLS = [1e-4, 1e-6, 1e-8]
EXPLICIT_TOLS = [1e-4, 1e-6]


def brusselator():
    eq = pde.PDE({"u": f"{D_U} * laplace(u) + {A} - ({B} + 1) * u + u**2 * v",
                  "v": f"{D_V} * laplace(v) + {B} * u - u**2 * v"})
    grid = pde.CartesianGrid([[0.0, LENGTH]], [CELLS])
    rng = np.random.default_rng(0)
    state = pde.FieldCollection([
        pde.ScalarField(grid, A * (1 + 0.1 * rng.standard_normal(CELLS)), label="u"),
        pde.ScalarField(grid, B / A * (1 + 0.1 * rng.standard_normal(CELLS)), label="v")])
    return eq, state


def timed(eq, state, solver, **kw):
    """(final state, CPU s of the stepping from T_CLOCK to T_END, steps) of one run to T_END.
    py-pde compiles the rate (and its own steppers) anew for every solver, lazily on the
    first steps; the clock starts after them."""
    s = pde.solvers.base.SolverBase.from_name(solver, eq, **kw)
    clock = StepClock(T_CLOCK)
    final = pde.Controller(s, t_range=T_END, tracker=[clock]).run(state.copy())
    return final, clock.cpu, s.info.get("steps", -1)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "outputs")
    a = ap.parse_args(argv)
    eq, state = brusselator()
    ref, cref, _ = timed(eq, state, "scipy", method="Radau", rtol=1e-12, atol=1e-12)
    scale = float(np.max(np.abs(ref.data)))
    print(f"# Brusselator, {CELLS} cells, t = {T_END}: reference scipy Radau rtol 1e-12 ({cref:.1f} s CPU)")
    rows = []

    def add(method, tol, final, cpu, steps):
        err = float(np.max(np.abs(final.data - ref.data))) / scale
        rows.append({"method": method, "tol": tol, "cpu_s": round(cpu, 4), "steps": steps, "error": f"{err:.2e}"})
        print(f"{method:22s} tol {tol:7.0e}  CPU {cpu:8.3f} s  steps {steps:7d}  error {err:.2e}", flush=True)

    for rtol in RTOLS:
        for name in ("transient-bdf", "transient-cvode"):
            add(name, rtol, *timed(eq, state, name, rtol=rtol, atol=1e-2 * rtol))
    add("transient-radau", 1e-6, *timed(eq, state, "transient-radau", rtol=1e-6, atol=1e-8))
    for rtol in RTOLS:
        add("py-pde scipy BDF", rtol, *timed(eq, state, "scipy", method="BDF", rtol=rtol, atol=1e-2 * rtol))
    for tol in EXPLICIT_TOLS:
        add("py-pde runge-kutta", tol, *timed(eq, state, "runge-kutta", adaptive=True, tolerance=tol))
    a.out.mkdir(parents=True, exist_ok=True)
    with open(a.out / "bench_pde.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    print(f"wrote {a.out / 'bench_pde.csv'}")


if __name__ == "__main__":
    main()
