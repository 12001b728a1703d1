r"""Benchmark of the transient solver on the default start-up, against py-pde's explicit solver.

What it simulates
-----------------
The default start-up (docs/model.md §5, docs/numerics.md §8): glass (table 2), load N = 1000 Pa, the lower plate
ramped from rest to u_L = 1.2 m/s in 0.2 s, 64 cells in the mass coordinate, the whole
sample at rest with T = 1e-8 m²/s², integrated to t = 5 s, where it has settled onto the
steady solution. Then a smoother stretch: from the settled state at 1.2 m/s the plate is
ramped to 1.3 m/s in 0.05 s and the run continues for 0.5 s.

Methods
-------
* ``BDFSolver`` (transient.solver; scipy's variable-order BDF with the analytic
  block-tridiagonal sparsity, persistent across trackers, restarted at kinks), timed
  after a warm-up run (numba cache loading / compilation reported apart);
* ``RadauSolver`` (the same with Radau IIA);
* ``CVODESolver`` (SUNDIALS CVODE through scikit-sundae, BDF orders ≤ 2 as the scenes run
  it, and with all orders ≤ 5 at tight tolerances, "CVODE-o5"; banded Jacobian of the
  interleaved unknowns);
* py-pde's explicit adaptive Runge–Kutta–Fehlberg 4(5) (``RungeKuttaSolver(adaptive=True)``,
  numba backend, the PDE's compiled ``make_evolution_rate``), capped by wall time.

The explicit solver cannot get through the start-up from rest in practical time: the
smoothed Coulomb law makes the stuck bed a very viscous fluid (spectral radius of the
Jacobian ρ ≈ 9e8 1/s at rest, 2.6e6 at 1 ms, 2–3.5e5 once it flows). It is therefore run
under a wall-time cap (tolerances 1e-6 and 1e-9: the looser one is slower, its step
jitters at the stability limit), and compared with BDF run to the time it reached. Its cost
for the whole start-up is then bounded from below by the flowing part alone: after the
ramp its step is stability-limited at |λ| dt = c, with c and the cost per step measured on
the stretch (c ≈ 3, the RKF45 real-axis limit), so it needs at least ∫_{0.2 s}^{5 s} ρ/c dt
steps. On the stretch the explicit solver runs to the end and the ratio is measured.

Each implicit start-up runs ``--repeat`` times (3) at the start and once more after each
explicit run, and its fastest CPU time is kept (its steps are the same each time; the speed
of a shared machine drifts over the minutes of the explicit runs). Errors: S (shear
stress on the upper plate, Pa) at t = 5 s against the steady solver on
the same grid with the same regularisation (``steady.solve_complete(physics=...)``); for
the transient (0.1, 0.3, 1 s), the capped explicit runs and the stretch, against the
time-converged reference on the same grid (Radau at rtol = 1e-10, ``benchmarks.reference``:
within 8e-14 of Radau at 1e-11; the BDF reference used before was 8.5e-10 off at 0.3 s).
An explicit run that gets through (``--explicit-cap 3000``) is compared with every
implicit run at equal or smaller error, along the transient and settled. All S errors are relative to the settled S (S passes
through 0 at the start). Compilation (numba, py-pde's jitted steppers) is timed apart.

Then whole-process timings (median of 5 after a warm-up run) of ``python -m transient run``
on the default scene and of ``python -m transient steady ... --json``, and the import time
of the package and of what it may load.

Run time: ~5 min with the default cap of 60 s per explicit run (three explicit runs with
their compilation dominate), ~1.5 min with ``--quick``; with ``--explicit-tol 1e-4
--explicit-tol 1e-6 --explicit-tol 1e-9 --explicit-cap 3000`` (every explicit run to
completion, docs/performance.md §4) ~25 min.

Usage: ``python protocols/bench_transient.py [--quick] [--explicit-cap S] [--explicit-tol TOL ...]
[--repeat N] [--cells K] [--csv PATH] [--no-processes]``

The helpers (runs of every solver, observations, tables) are in
``transient.experiments.benchmarks``.
"""

from __future__ import annotations

import argparse
import csv
import math
import time
from pathlib import Path

import numpy as np

from transient.experiments.benchmarks import (BDFSolver, CVODESolver, RadauSolver, fmt, observe, print_table,
                                              reference, rest_state, row, run_bdf, run_explicit,
                                              spectral_radius, startup_pde, stiffness_profile,
                                              explicit_steps_between, whole_process, import_time,
                                              process_time, FLOORS)
from transient.experiments.benchmarks import (CELLS, EXPLICIT_CAP, EXPLICIT_TOL, LOAD, PRESET, RTOL, STRETCH_END,
                                              STRETCH_RAMP, STRETCH_U, T_END, T_RAMP, T_REST, U_FINAL,
                                              RK_STABILITY)
from transient.solve import steady

# ---------------------------------------------------------------------------------

def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    ap.add_argument("--quick", action="store_true",
                    help="explicit caps of 15 s, one explicit tolerance, no Radau (~1 min)")
    ap.add_argument("--explicit-cap", type=float, default=None,
                    help=f"wall cap per explicit run, s (default {EXPLICIT_CAP:g})")
    ap.add_argument("--cells", type=int, default=CELLS, help=f"cells (default {CELLS})")
    ap.add_argument("--csv", type=Path, default=None, help="also write the table as CSV here")
    ap.add_argument("--no-processes", action="store_true", help="skip the whole-process timings")
    ap.add_argument("--repeat", type=int, default=3,
                    help="runs of each implicit start-up, the fastest (CPU) kept (default 3)")
    ap.add_argument("--explicit-tol", type=float, action="append", default=None,
                    help=f"explicit tolerance(s) to run (repeatable; default {EXPLICIT_TOL:g} and 1e-9). With "
                         "--explicit-cap 3000 one tolerance runs the start-up to completion (~10-15 min)")
    a = ap.parse_args(argv)
    if a.repeat < 1:
        ap.error(f"--repeat = {a.repeat} is outside the allowed range >= 1")
    cap = a.explicit_cap if a.explicit_cap is not None else (15.0 if a.quick else EXPLICIT_CAP)
    K = a.cells

    eq = startup_pde()
    rows = []
    print(f"# start-up: {PRESET}, N = {LOAD:g} Pa, u_L 0 -> {U_FINAL} m/s in {T_RAMP} s, K = {K}, "
          f"T0 = {T_REST:g} m2/s2, t_end = {T_END} s; explicit cap {cap:g} s; "
          f"eps_shear = {eq.physics.eps_shear:g} 1/s, eps_slip = {eq.physics.eps_slip:g} m/s", flush=True)

    # warm-up: numba caches / compilation, first py-pde controller
    w0 = time.perf_counter()
    run_bdf(startup_pde(), rest_state(eq, 16), 0.3, rtol=1e-4)
    # the steady state of the same (regularised) operator, and of the unregularised one
    r_st = steady.solve_complete(eq.mat, U_FINAL, N=LOAD, points=K, physics=eq.physics)
    r_st0 = steady.solve_complete(eq.mat, U_FINAL, N=LOAD, points=K)
    warm = time.perf_counter() - w0
    print(f"warm-up (numba cache loading, first controller, two steady solves): {warm:.2f} s", flush=True)
    S_ss = r_st.S

    def s_err(data_a, data_b, t):
        """|ΔS| at time t relative to the settled S (S passes through 0 at the start)."""
        return abs(observe(eq, data_a, t)["S"] - observe(eq, data_b, t)["S"]) / S_ss

    def show(r):
        rows.append(r)
        print("  ".join(f"{k}={v}" for k, v in r.items()), flush=True)

    # --- BDF / Radau start-up ------------------------------------------------------
    obs_t = [0.1, 0.3, 1.0, 2.0, T_END]
    runs = {}
    # "BDF-SuperLU": the same BDF with scipy's own sparse LU of the Newton matrix (the
    # baseline of the banded LU, transient/solve/banded.py), side by side in this run
    # "CVODE-o5": CVODE with all its BDF orders (the scenes use orders <= 2, which lose at
    # tight tolerances: docs/performance.md §4)
    # BDF from 1e-4 (py-pde's default tolerance of its explicit solver) to 1e-8, so that
    # every explicit run below finds the BDF run at its error
    configs = [(RTOL, BDFSolver, None, None), (RTOL, BDFSolver, {"banded": False}, "BDF-SuperLU"),
               (1e-4, BDFSolver, None, None), (1e-5, BDFSolver, None, None), (5e-7, BDFSolver, None, None),
               (1e-7, BDFSolver, None, None), (1e-8, BDFSolver, None, None),
               (RTOL, RadauSolver, None, None), (1e-7, RadauSolver, None, None),
               (RTOL, CVODESolver, None, None), (1e-7, CVODESolver, None, None),
               (1e-7, CVODESolver, {"max_order": 5}, "CVODE-o5"), (1e-8, CVODESolver, {"max_order": 5}, "CVODE-o5")]
    if a.quick:
        configs = [c for c in configs if not (c[1] is RadauSolver or c[3] == "CVODE-o5"
                                              or (c[1] is BDFSolver and c[0] in (1e-4, 1e-5, 5e-7, 1e-7)))]
    where = {}  # (method, rtol) -> index of its "start-up" row

    def time_implicit(repeat):
        """Run every implicit start-up ``repeat`` times and keep its fastest run so far (the
        steps are the same each time; the machine's speed drifts, so the runs are timed
        again after each explicit run, which takes minutes)."""
        for rtol, cls, kw, name in configs:
            for _ in range(repeat):
                r = run_bdf(eq, rest_state(eq, K), T_END, obs_t, rtol=rtol, cls=cls, solver_kw=kw, name=name)
                key = (r.method, rtol)
                if key not in runs or r.cpu < runs[key].cpu:
                    runs[key] = r
                    new_row = row("start-up", r, abs(r.value(T_END) - S_ss) / S_ss, "S(5 s) vs steady/S_ss")
                    if key in where:
                        rows[where[key]] = new_row
                    else:
                        where[key] = len(rows)
                        show(new_row)

    time_implicit(a.repeat)
    # the time error along the transient, against the time-converged reference on this grid
    ref = reference(eq, rest_state(eq, K), T_END, obs_t)

    def errors(r):
        """(largest |ΔS| at 0.1, 0.3, 1 s against the reference, |ΔS(5 s)| against the
        steady solver), both relative to the settled S."""
        e_t = max(abs(r.value(t) - ref.value(t)) / S_ss for t in obs_t[:3])
        return e_t, abs(r.value(T_END) - S_ss) / S_ss

    print(f"reference: Radau rtol {ref.tol:g}, {ref.steps} steps, {ref.cpu:.2f} s CPU", flush=True)
    bdf = runs[("BDF", RTOL)]
    slu = runs[("BDF-SuperLU", RTOL)]
    cv = runs[("CVODE", RTOL)]
    print(f"stepping at rtol {RTOL:g}: BDF {bdf.wall:.3f} s wall / {bdf.cpu:.3f} s CPU ({bdf.steps} steps; "
          f"with SuperLU {slu.cpu:.3f} s CPU, {slu.steps} steps), "
          f"CVODE {cv.wall:.3f} s / {cv.cpu:.3f} s ({cv.steps} steps); target <= 0.3 s with S error <= 3e-8",
          flush=True)
    print(f"BDF rtol {RTOL:g}: S(5 s) = {bdf.value(T_END):.10g} Pa, steady {S_ss:.10g} Pa; "
          f"H(5 s) = {bdf.value(T_END, 'H'):.10g} m, steady {r_st.H:.10g} m; {bdf.steps} steps, "
          f"{bdf.njev} Jacobians, {bdf.extra['restarts']} (re)starts; wall {bdf.wall:.2f} s "
          f"(target < 2 s: {'met' if bdf.wall < 2 else 'NOT met'})", flush=True)
    print(f"  (steady solver with the same regularisation; the unregularised steady S = {r_st0.S:.10g} Pa "
          f"differs by {abs(r_st0.S - S_ss) / S_ss:.2e} relative)", flush=True)

    # --- explicit start-up (capped) -----------------------------------------------
    ex_runs = []
    ex_tols = a.explicit_tol or ([EXPLICIT_TOL] if a.quick else [EXPLICIT_TOL, 1e-9])
    for tol in ex_tols:
        ex = run_explicit(eq, rest_state(eq, K), T_END, obs_t, tol=tol, cap=cap)
        time_implicit(1)
        t_x = ex.t_reached
        if t_x <= 0:
            show(row("start-up", ex, math.nan, ex.message))
            continue
        ref_x = reference(eq, rest_state(eq, K), t_x)
        bdf_x = run_bdf(eq, rest_state(eq, K), t_x, [], rtol=RTOL)
        e_x, e_b = s_err(ex.final, ref_x.final, t_x), s_err(bdf_x.final, ref_x.final, t_x)
        show(row("start-up", ex, e_x, f"S(t={t_x:.3g}) vs Radau-ref/S_ss"))
        show(row(f"start-up to t={t_x:.3g}", bdf_x, e_b, f"S(t={t_x:.3g}) vs Radau-ref/S_ss"))
        ex_runs.append((ex, bdf_x, e_x, e_b))
        print(f"  explicit tol {tol:g}: {ex.status} after {ex.wall:.1f} s at t = {t_x:.4g} s, {ex.steps} steps, "
              f"{ex.nrhs} rhs, dt mean {fmt(ex.extra.get('dt_mean'))} s (min {fmt(ex.extra.get('dt_min'))}, "
              f"max {fmt(ex.extra.get('dt_max'))}), compile {ex.compile:.1f} s; S error {e_x:.2e} vs BDF rtol "
              f"{RTOL:g} {e_b:.2e}; measured speed ratio to t = {t_x:.3g} s: {ex.wall / bdf_x.wall:.3g}x", flush=True)

    b = runs[("BDF", RTOL)]
    print(f"implicit start-ups, fastest of {a.repeat} runs and one after each explicit run: BDF rtol {RTOL:g} "
          f"{b.cpu:.3f} s CPU", flush=True)
    for r in runs.values():
        show(row("start-up: S(0.1, 0.3, 1 s)", r, errors(r)[0], "max_t |dS| vs Radau-ref/S_ss"))

    # --- smoother stretch: settled at 1.2 m/s -> 1.3 m/s ---------------------------
    eq2 = startup_pde(u_table=[[0.0, U_FINAL], [STRETCH_RAMP, STRETCH_U]])
    st0 = eq2.state(eq2.grid(K), bdf.final[0], np.exp(bdf.final[1]))
    s_t = [0.05, 0.1, 0.2, STRETCH_END]
    ref2 = reference(eq2, st0, STRETCH_END, s_t)
    r_st2 = steady.solve_complete(eq2.mat, STRETCH_U, N=LOAD, points=K, physics=eq2.physics)
    S2 = r_st2.S

    def stretch_err(r):
        es = [abs(r.value(t) - ref2.value(t)) / S2 for t in s_t if t in r.obs]
        return max(es) if es else math.nan

    stretch = [run_bdf(eq2, st0, STRETCH_END, s_t, rtol=rt) for rt in (1e-6, 1e-8, 1e-9)]
    stretch.append(run_explicit(eq2, st0, STRETCH_END, s_t, tol=EXPLICIT_TOL, cap=cap, dt0=1e-6))
    for r in stretch:
        show(row(f"stretch {U_FINAL}->{STRETCH_U}", r, stretch_err(r), "max_t |dS| vs Radau-ref/S_ss"))
    ex2 = stretch[-1]
    e2 = stretch_err(ex2)
    match = next((r for r in stretch[:-1] if stretch_err(r) <= e2), stretch[-2])
    if ex2.status == "ok":
        ratio2, how = ex2.wall / match.wall, "measured"
    else:
        ratio2 = (ex2.wall * STRETCH_END / max(ex2.t_reached, 1e-12)) / match.wall
        how = f"extrapolated linearly from t = {ex2.t_reached:.3g} s"
    print(f"stretch: S({STRETCH_END} s) = {stretch[0].value(STRETCH_END):.10g} Pa (steady at {STRETCH_U} m/s: "
          f"{S2:.10g} Pa); explicit {ex2.status}, {ex2.steps} steps, dt mean {fmt(ex2.extra.get('dt_mean'))} s, "
          f"error {e2:.2e}; speed-up of BDF rtol {match.tol:g} (error {stretch_err(match):.2e}): {ratio2:.3g}x "
          f"({how})", flush=True)

    # --- extrapolation of the explicit cost of the start-up to t = 5 s ---------------
    # Once the bed flows (after the ramp) the explicit step is stability-limited at
    # |λ| dt = c, c calibrated on the stretch (the same regime). The flowing part alone then
    # costs ∫_{T_RAMP}^{T_END} ρ/c dt steps at the stretch's cost per step: a lower bound on
    # the explicit start-up (the stuck phase before, where the measured run crawls at
    # dt ≈ 5e-9 s, is left out).
    tt, rho = stiffness_profile(eq, K, T_END)
    rho_st = spectral_radius(eq2, st0.data, 0.0)
    c_cal = rho_st * ex2.extra.get("dt_mean", math.nan)
    if not math.isfinite(c_cal):
        c_cal = RK_STABILITY
    n_flow = explicit_steps_between(tt, rho, T_RAMP, T_END, c=c_cal)
    per_step = ex2.wall / max(ex2.steps, 1)
    wall_flow = n_flow * per_step
    print(f"stiffness rho(J) along the start-up: {rho[0]:.3g} 1/s at rest, {np.interp(1e-3, tt, rho):.3g} at 1 ms, "
          f"{np.interp(0.1, tt, rho):.3g} at 0.1 s, {rho[-1]:.3g} settled; on the stretch the explicit solver "
          f"ran at |lambda| dt = {c_cal:.3g} (RKF45 real-axis stability limit ~ {RK_STABILITY}), "
          f"{per_step * 1e3:.3g} ms/step", flush=True)
    for ex, bdf_x, e_x, e_b in ex_runs:
        use = bdf if e_b <= max(e_x, 1e-14) or ("BDF", 1e-8) not in runs else runs[("BDF", 1e-8)]
        if ex.t_reached >= T_END * (1 - 1e-12):
            # the explicit run got through (a long enough cap): nothing to extrapolate; compare
            # every implicit run at its own error, both on the settled S and along the transient
            ex_t, ex_s = errors(ex)
            show(row("start-up: S(0.1, 0.3, 1 s)", ex, ex_t, "max_t |dS| vs Radau-ref/S_ss"))
            print(f"explicit tol {ex.tol:g}, start-up to {T_END} s: complete, {ex.wall:.4g} s wall, "
                  f"{ex.cpu:.4g} s CPU, {ex.steps} steps; S error along the transient (0.1, 0.3, 1 s) "
                  f"{ex_t:.2e}, settled {ex_s:.2e}", flush=True)
            for (meth, rt), r in runs.items():
                r_t, r_s = errors(r)
                equal = "at equal or smaller error" if (r_t <= ex_t and r_s <= max(ex_s, 1e-14)) else \
                    "error larger than the explicit run's"
                print(f"  {meth} rtol {rt:g}: {r.cpu:.3f} s CPU, errors {r_t:.2e} / {r_s:.2e}: explicit / "
                      f"this = {ex.cpu / r.cpu:.4g}x CPU, {ex.wall / r.wall:.4g}x wall ({equal}; target "
                      f">= 1000x)", flush=True)
            at_equal = [r for r in runs.values()
                        if errors(r)[0] <= ex_t and errors(r)[1] <= max(ex_s, 1e-14)]
            if at_equal:
                best = min(at_equal, key=lambda r: r.cpu)
                print(f"  fastest at equal or smaller error: {best.method} rtol {best.tol:g}, "
                      f"{ex.cpu / best.cpu:.4g}x CPU (target >= 1000x: "
                      f"{'met' if ex.cpu / best.cpu >= 1000 else 'NOT met'})", flush=True)
            else:
                print("  no implicit run of this benchmark is at equal or smaller error", flush=True)
            continue
        wall_full = ex.wall + wall_flow
        ratio = wall_full / use.wall
        print(f"explicit tol {ex.tol:g}, start-up to {T_END} s: >= {ex.wall:.3g} s (measured, to t = "
              f"{ex.t_reached:.3g} s) + {wall_flow:.3g} s (>= {n_flow:.3g} stability-limited steps after the ramp) "
              f"= >= {wall_full:.4g} s; speed-up of BDF rtol {use.tol:g} ({use.wall:.2f} s): >= {ratio:.3g}x "
              f"(target >= 30x: {'met' if ratio >= 30 else 'NOT met'})", flush=True)

    # --- whole processes (warm caches) and import times ------------------------------
    if not a.no_processes:
        import tempfile

        root = Path(__file__).resolve().parents[1]
        tmp = Path(tempfile.mkdtemp())
        for label, argv in (("default scene: file and figure written", ["run", "-o", str(tmp / "default.nc"),
                                                                         "--no-progress"]),
                            ("steady --json", ["steady", "--uL", "1.2", "--N", "1000", "--json"])):
            p = whole_process(argv, repeat=5, cwd=root)
            print(f"whole process `python -m transient {' '.join(argv)}`: wall median {p['median']:.2f} s "
                  f"(min {p['min']:.2f}), CPU median {p['cpu_median']:.2f} s (min {p['cpu_min']:.2f}) over 5, "
                  f"exit {p['rc']} [{label}]", flush=True)
        for mod in ("transient", "transient.solve.steady", "numba", "scipy.sparse.linalg", "pde", "xarray",
                    "matplotlib.pyplot"):
            w, c = import_time(mod)
            print(f"import time of {mod}: wall {w:.2f} s, CPU {c:.2f} s", flush=True)
        # the floor of each command: a process that only imports what the command cannot do
        # without and calls one cached compiled kernel (goals below it cannot be met)
        for name, code in FLOORS.items():
            w, c = process_time(code)
            print(f"floor of `{name}` (whole process `python -c \"{code}\"`): wall median {w:.2f} s, "
                  f"CPU median {c:.2f} s", flush=True)

    print()
    print_table(rows)
    if a.csv:
        a.csv.parent.mkdir(parents=True, exist_ok=True)
        with open(a.csv, "w", newline="") as fh:
            wr = csv.DictWriter(fh, fieldnames=list(rows[0].keys()))
            wr.writeheader()
            wr.writerows(rows)
    return rows


if __name__ == "__main__":
    main()
