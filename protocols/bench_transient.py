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

Errors: S (shear stress on the upper plate, Pa) at t = 5 s against the steady solver on
the same grid with the same regularisation (``steady.solve_complete(physics=...)``); for
the capped explicit runs and on the stretch, against a BDF reference (rtol = 1e-10 for
stretches up to 1 s, else 1e-9). All S errors are relative to the settled S (S passes
through 0 at the start). Compilation (numba, py-pde's jitted steppers) is timed apart.

Run time: ~5 min with the default cap of 60 s per explicit run (three explicit runs with
their compilation dominate), ~1.5 min with ``--quick``.

Usage: ``python protocols/bench_transient.py [--quick] [--explicit-cap S] [--cells K] [--csv PATH]``

The helpers (``run_bdf``, ``run_explicit``, ``run_pde_implicit``, ``run_scipy_dense``,
``startup_pde``, ``spectral_radius``) are reused by ``protocols/work_precision.py``.
"""

from __future__ import annotations

import argparse
import copy
import csv
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numba as nb
import numpy as np
import pde
from pde.backends.numba.utils import make_array_constructor
from pde.solvers import Controller, ImplicitSolver, RungeKuttaSolver
from pde.trackers.base import FinishedSimulation, TrackerBase
from pde.trackers.interrupts import ConstantInterrupts, FixedInterrupts

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from transient.discrete import operator as op  # noqa: E402
from transient.solve import steady  # noqa: E402
from transient.physics.history import History  # noqa: E402
from transient.discrete.jacobian import block_jacobian, block_to_sparse  # noqa: E402
from transient.physics.switches import Physics  # noqa: E402
from transient.physics.params import material  # noqa: E402
from transient.models.shear import GranularShearPDE  # noqa: E402
from transient.solve.steppers import BDFSolver, RadauSolver, SolverFailure  # noqa: E402

# ---------------------------------------------------------------------------------
# parameters of the benchmark (SI)
PRESET = "glass"
LOAD = 1000.0  # N, Pa
U_FINAL = 1.2  # u_L after the ramp, m/s
T_RAMP = 0.2  # duration of the ramp, s
CELLS = 64
T_REST = 1e-8  # initial granular temperature, m²/s²
T_END = 5.0  # end of the start-up, s
RTOL = 1e-6  # BDF/Radau relative tolerance (atol_u = 1e-2·rtol m/s, atol_lnT = rtol)
EXPLICIT_TOL = 1e-6  # py-pde adaptive tolerance (absolute, max-norm on [u, ln T])
EXPLICIT_CAP = 60.0  # wall-time cap per explicit run, s (compilation excluded)
EXPLICIT_DT0 = 1e-9  # first explicit step, s
STRETCH_U = 1.3  # u_L after the smoother stretch, m/s
STRETCH_RAMP = 0.05  # s
STRETCH_END = 0.5  # s
RK_STABILITY = 3.0  # |λ| dt on the negative real axis at which RKF45 becomes unstable (≈ 3)


# ---------------------------------------------------------------------------------
# problem set-up

def startup_pde(preset: str = PRESET, *, N: float = LOAD, u_table=None, physics: Physics | None = None,
                M: float | None = None, **mat_overrides) -> GranularShearPDE:
    """The load-mode PDE of the start-up: u_L ramped 0 → U_FINAL in T_RAMP (or ``u_table``)."""
    mat = material(preset, **mat_overrides)
    uL = History.from_table(u_table if u_table is not None else [[0.0, 0.0], [T_RAMP, U_FINAL]], "u_L", "m/s")
    Nh = History.from_table(N, "N", "Pa")
    return GranularShearPDE(mat, physics or Physics(), M=mat.M_T if M is None else M, u_L=uL, N=Nh)


def rest_state(eq: GranularShearPDE, K: int, T0: float = T_REST):
    """The sample at rest with a uniform granular temperature T0 (m²/s²)."""
    return eq.state(eq.grid(K), np.zeros(K), np.full(K, T0))


def observe(eq: GranularShearPDE, data: np.ndarray, t: float) -> dict:
    """S (Pa, on the upper plate), H (m), N (Pa), the wall slips (m/s) and ok at time t (s)."""
    _, D, ok = eq.evaluate(np.asarray(data), t)
    sc = D[op.R_SCAL]
    return {"S": float(-D[op.R_TAU, 0]), "H": float(sc[op.S_H]), "N": float(sc[op.S_N]),
            "slip_top": float(sc[op.S_UWT]), "slip_bottom": float(eq.u_L(t) - sc[op.S_UWB]),
            "ok": bool(ok)}


def spectral_radius(eq: GranularShearPDE, data: np.ndarray, t: float) -> float:
    """Largest |eigenvalue| (1/s) of the Jacobian of the semi-discrete operator at (data, t)."""
    K = data.shape[1]
    uscale = max(float(np.max(np.abs(eq.u_L.v))), 1e-3)
    J, _ = block_jacobian(np.ascontiguousarray(data[0]), np.ascontiguousarray(data[1]), eq.M / K, eq.N(t),
                          eq.N.slope(t), eq.u_L(t), 0.0, eq.P.copy(), op.new_diag(K), uscale)
    return float(np.max(np.abs(np.linalg.eigvals(block_to_sparse(J).toarray()))))


# ---------------------------------------------------------------------------------
# results

@dataclass
class Run:
    """One timed integration. Times in s; ``obs`` maps an observation time to observe()."""

    method: str
    tol: float
    K: int
    wall: float = math.nan
    cpu: float = math.nan
    compile: float = 0.0
    steps: int = 0
    nrhs: int = 0  # right-hand-side evaluations, including those for Jacobians
    njev: int = 0
    nlu: int = 0
    t_reached: float = 0.0
    status: str = "ok"  # ok | capped | failed
    message: str = ""
    obs: dict = field(default_factory=dict)
    final: np.ndarray | None = field(default=None, repr=False)
    extra: dict = field(default_factory=dict)

    def value(self, t: float, key: str = "S") -> float:
        o = self.obs.get(t)
        return o[key] if o else math.nan


class _Observer(TrackerBase):
    """Records observe() at fixed times."""

    def __init__(self, eq, times, run: Run):
        super().__init__(interrupts=FixedInterrupts(np.asarray(sorted(times), float)))
        self.eq, self.run = eq, run
        self.times = list(sorted(times))

    def finalize(self, info=None):
        pass

    def handle(self, field, t):
        # snap to the requested time the controller stopped at
        tt = min(self.times, key=lambda s: abs(s - t))
        if abs(tt - t) <= 1e-9 * max(1.0, abs(t)) + 1e-12:
            self.run.obs[tt] = observe(self.eq, field.data, t)
        self.run.t_reached = max(self.run.t_reached, t)


class _AdaptiveWallInterrupts(ConstantInterrupts):
    """Interrupts spaced about ``duration`` seconds apart in wall time (no floor on the
    simulated interval, unlike py-pde's RealtimeInterrupts, whose 1e-3 s floor is far too
    coarse for an explicit start-up at steps of 1e-9 s)."""

    def __init__(self, duration: float, dt_initial: float):
        super().__init__(dt=dt_initial)
        self.duration = duration
        self._last = None

    def initialize(self, t):
        self._last = None
        return super().initialize(t)

    def next(self, t):
        now = time.perf_counter()
        if self._last is not None:
            passed = now - self._last
            f = self.duration / passed if passed > 0 else 4.0
            self.dt *= min(max(f, 0.25), 4.0)
        self._last = now
        return super().next(t)


class WallCap(TrackerBase):
    """Stops a run after ``max_wall`` s of wall time counted from its first call, i.e. after
    compilation (the controller compiles the stepper before handling trackers)."""

    def __init__(self, max_wall: float, run: Run, check: float = 0.5, dt_initial: float = 1e-7):
        super().__init__(interrupts=_AdaptiveWallInterrupts(check, dt_initial))
        self.max_wall, self.run = max_wall, run
        self.t0 = self.c0 = self.t_last = self.c_last = None

    def handle(self, field, t):
        now = time.perf_counter()
        self.t_last, self.c_last = now, time.process_time()
        if self.t0 is None:
            self.t0, self.c0 = self.t_last, self.c_last
            return
        self.run.t_reached = max(self.run.t_reached, t)
        if now - self.t0 > self.max_wall:
            self.run.status = "capped"
            raise FinishedSimulation(f"wall-time cap of {self.max_wall:g} s reached at t = {t:.4g} s")

    def finalize(self, info=None):
        # called by the controller right after the last step (before its statistics)
        if self.t0 is not None:
            self.t_last, self.c_last = time.perf_counter(), time.process_time()


# ---------------------------------------------------------------------------------
# methods

def tolerances(rtol: float) -> dict:
    """atol_u = 1e-2·rtol m/s, atol_lnT = rtol (the defaults 1e-8 and 1e-6 at rtol = 1e-6)."""
    return {"rtol": rtol, "atol_u": 1e-2 * rtol, "atol_lnT": rtol}


def run_bdf(eq, state, t_end, times=(), *, rtol=RTOL, cls=BDFSolver, name=None, t_start=0.0,
            cap: float | None = None) -> Run:
    """Integrate with BDFSolver/RadauSolver; rhs evaluations include the 8 per block Jacobian.
    ``cap``: optional wall-time limit, s (the run then ends with status "capped")."""
    K = state.data.shape[1]
    run = Run(name or cls.__name__.replace("Solver", ""), rtol, K)
    solver = cls(eq, **tolerances(rtol))
    st = state.copy()
    obs_times = sorted(set(times) | {t_end})
    trackers = [_Observer(eq, obs_times, run)]
    if cap is not None:
        trackers.append(WallCap(cap, run, dt_initial=1e-4))
    w0, c0 = time.perf_counter(), time.process_time()
    ctl = Controller(solver, t_range=(t_start, t_end), tracker=trackers)
    try:
        st = ctl.run(st)
    except SolverFailure as e:
        run.status, run.message = "failed", f"SolverFailure: {e}"
        st = ctl.diagnostics.get("last_state", st)
    except Exception as e:  # noqa: BLE001 - anything else that stops the integration
        run.status, run.message = "failed", f"{type(e).__name__}: {e}"
        st = ctl.diagnostics.get("last_state", st)
    run.wall = time.perf_counter() - w0
    run.cpu = time.process_time() - c0
    i = solver.info
    run.steps, run.njev = int(i.get("steps", 0)), int(i.get("njev", 0))
    run.nlu = int(i.get("nlu", 0))
    jac_cost = (2 * K + 2) if eq.mode == "volume" else 8
    run.nrhs = int(i.get("nfev", 0)) + jac_cost * run.njev
    run.extra["failed_evaluations"] = int(i.get("failed_evaluations", 0))
    run.extra["restarts"] = int(i.get("restarts", 0))
    run.final = st.data.copy()
    run.extra["solver_info"] = dict(i)
    if run.status == "ok":
        run.t_reached = t_end
    elif run.status == "capped":
        run.message = ctl.info.get("stop_reason", run.message)
    return run


def reference(eq, state, t_end, times=(), *, t_start=0.0) -> Run:
    """BDF at rtol = 1e-10 (atol_u = 1e-12 m/s, atol_lnT = 1e-10) for t_end ≤ 1 s, else 1e-9.

    Tighter tolerances stall on a settled flow: the operator's rates carry round-off noise
    of ~3e-13 relative in τ (N_f ∝ (ν0 − ν)^-40 amplifies the round-off of ν), and BDF's
    Newton test cannot be met once the step grows, so the step collapses to ~1e-7 s.
    """
    rtol = 1e-10 if t_end - t_start <= 1.0 + 1e-12 else 1e-9
    return run_bdf(eq, state, t_end, times, rtol=rtol, name="BDF-ref", t_start=t_start)


def _counting_copy(eq, guard_nonfinite=False):
    """A shallow copy of ``eq`` whose compiled right-hand side counts its calls.

    guard_nonfinite: return NaN rates at once for a non-finite state. The operator returns
    NaN there too, but only after running its iterations to their limits (~1 s per call at
    64 cells); py-pde's implicit Euler keeps iterating on NaN states for 100 iterations
    before it raises, so without the guard a failing step costs minutes."""
    cp = copy.copy(eq)
    counter = np.zeros(1, np.int64)
    get = make_array_constructor(counter)
    inner = eq.rhs_function()

    @nb.njit
    def rhs(data, t):
        c = get()
        c[0] += 1
        if guard_nonfinite and not np.all(np.isfinite(data)):
            return np.full_like(data, np.nan)
        return inner(data, t)

    cp.make_evolution_rate = lambda state, backend=None: rhs
    cp._counter = counter  # keep the array alive while compiled code points at it
    return cp, counter


def run_explicit(eq, state, t_end, times=(), *, tol=EXPLICIT_TOL, cap=EXPLICIT_CAP, dt0=EXPLICIT_DT0,
                 t_start=0.0, name="pde-RK45") -> Run:
    """py-pde's adaptive Runge–Kutta–Fehlberg (numba), capped at ``cap`` s of wall time."""
    K = state.data.shape[1]
    run = Run(name, tol, K)
    ceq, counter = _counting_copy(eq)
    solver = RungeKuttaSolver(ceq, adaptive=True, tolerance=tol, backend="numba")
    st = state.copy()
    cap_tr = WallCap(cap, run, dt_initial=max(1e3 * dt0, 1e-7))
    obs = _Observer(eq, sorted(set(times) | {t_end}), run)
    ctl = Controller(solver, t_range=(t_start, t_end), tracker=[obs, cap_tr])
    w0, c0 = time.perf_counter(), time.process_time()
    try:
        st = ctl.run(st, dt=dt0)
    except Exception as e:  # noqa: BLE001 - a benchmark records whatever stops the run
        run.status, run.message = "failed", f"{type(e).__name__}: {e}"
        st = ctl.diagnostics.get("last_state", st)
    _split_times(run, cap_tr, w0, c0)
    run.steps = int(solver.info.get("steps", 0))
    run.nrhs = int(counter[0])
    stats = solver.info.get("dt_statistics") or {}
    if isinstance(stats, dict):
        run.extra["dt_mean"] = stats.get("mean", math.nan)
        run.extra["dt_min"] = stats.get("min", math.nan)
        run.extra["dt_max"] = stats.get("max", math.nan)
    if run.status == "ok" and ctl.info.get("successful") and run.message == "":
        run.t_reached = float(ctl.info.get("t_final", t_end))
        if run.t_reached < t_end - 1e-9:
            run.status = "capped"
    if run.status == "capped":
        run.message = ctl.info.get("stop_reason", "")
    run.final = st.data.copy()
    return run


def _split_times(run, cap_tr, w0, c0):
    """Wall/CPU time between the first and the last tracker call (the stepping); the rest
    (compiling the stepper before, compiling py-pde's statistics jitclass after) is compile."""
    w1, c1 = time.perf_counter(), time.process_time()
    if cap_tr.t0 is not None:
        run.wall = cap_tr.t_last - cap_tr.t0
        run.cpu = cap_tr.c_last - cap_tr.c0
        run.compile = (w1 - w0) - run.wall
    else:
        run.wall, run.cpu = w1 - w0, c1 - c0


def run_pde_implicit(eq, state, t_end, times=(), *, dt, cap=30.0, name="pde-implicit") -> Run:
    """py-pde's stock implicit Euler (fixed dt, fixed-point iteration), numba backend."""
    K = state.data.shape[1]
    run = Run(name, dt, K)
    ceq, counter = _counting_copy(eq, guard_nonfinite=True)
    solver = ImplicitSolver(ceq, backend="numba")
    st = state.copy()
    cap_tr = WallCap(cap, run, dt_initial=max(10 * dt, 1e-7))
    ctl = Controller(solver, t_range=t_end, tracker=[_Observer(eq, sorted(set(times) | {t_end}), run), cap_tr])
    w0, c0 = time.perf_counter(), time.process_time()
    try:
        st = ctl.run(st, dt=dt)
        if run.status == "ok":
            run.t_reached = t_end
    except Exception as e:  # noqa: BLE001
        run.status = "failed"
        t_last = ctl.diagnostics.get("last_tracker_time", run.t_reached)
        run.message = f"{type(e).__name__}: {e} (last completed interval ended at t = {t_last:.3g} s)"
        run.t_reached = float(t_last)
        st = ctl.diagnostics.get("last_state", st)
    _split_times(run, cap_tr, w0, c0)
    run.steps = int(solver.info.get("steps", 0))
    run.nrhs = int(counter[0])
    if run.status == "capped":
        run.message = ctl.info.get("stop_reason", "")
    run.final = st.data.copy()
    return run


def run_scipy_dense(eq, state, t_end, times=(), *, rtol=RTOL, name="scipy-BDF-dense") -> Run:
    """What a user would write first: solve_ivp(method="BDF") on a Python right-hand side
    calling eq.evaluate, with scipy's dense finite-difference Jacobian (no sparsity)."""
    from scipy.integrate import solve_ivp

    K = state.data.shape[1]
    run = Run(name, rtol, K)
    count = [0]

    def f(t, y):
        count[0] += 1
        out, _, ok = eq.evaluate(y.reshape(2, K), t)
        if not ok:
            out[:] = np.nan
        return out.ravel()

    tol = tolerances(rtol)
    atol = np.concatenate([np.full(K, tol["atol_u"]), np.full(K, tol["atol_lnT"])])
    t_eval = sorted(set(times) | {t_end})
    w0, c0 = time.perf_counter(), time.process_time()
    try:
        sol = solve_ivp(f, (0.0, t_end), state.data.ravel().copy(), method="BDF", rtol=rtol, atol=atol,
                        t_eval=t_eval)
        ok = sol.status == 0
        run.message = "" if ok else sol.message
        run.status = "ok" if ok else "failed"
    except Exception as e:  # noqa: BLE001
        sol, run.status, run.message = None, "failed", f"{type(e).__name__}: {e}"
    run.wall = time.perf_counter() - w0
    run.cpu = time.process_time() - c0
    run.nrhs = count[0]
    if sol is not None:
        run.njev, run.nlu = int(sol.njev), int(sol.nlu)
        for t, y in zip(sol.t, sol.y.T):
            run.obs[float(t)] = observe(eq, y.reshape(2, K), float(t))
        if sol.t.size:
            run.final = sol.y[:, -1].reshape(2, K).copy()
            run.t_reached = float(sol.t[-1])
    run.steps = -1  # solve_ivp does not report its number of steps
    return run


# ---------------------------------------------------------------------------------
# reporting

def fmt(x, spec=".3g"):
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    return format(x, spec)


def print_table(rows, file=sys.stdout):
    cols = ["case", "method", "tol", "K", "status", "t_reached", "wall_s", "cpu_s", "compile_s", "steps",
            "nrhs", "error", "error_ref"]
    w = {c: max(len(c), *(len(str(r.get(c, ""))) for r in rows)) for c in cols}
    print("  ".join(c.ljust(w[c]) for c in cols), file=file)
    for r in rows:
        print("  ".join(str(r.get(c, "")).ljust(w[c]) for c in cols), file=file)


def row(case, run: Run, error, error_ref):
    return {"case": case, "method": run.method, "tol": fmt(run.tol, ".0e"), "K": run.K, "status": run.status,
            "t_reached": fmt(run.t_reached, ".4g"), "wall_s": fmt(run.wall, ".3g"), "cpu_s": fmt(run.cpu, ".3g"),
            "compile_s": fmt(run.compile, ".3g"), "steps": run.steps, "nrhs": run.nrhs,
            "error": fmt(error, ".2e"), "error_ref": error_ref}


def stiffness_profile(eq, K, t_end, t_from=0.0, state=None, n=80):
    """(t, ρ(J)) along a BDF trajectory at rtol 1e-8, geometrically spaced from 1e-7 s."""
    times = np.unique(np.concatenate([[t_from], t_from + np.geomspace(1e-7, t_end - t_from, n)]))
    st = (state if state is not None else rest_state(eq, K)).copy()
    stor = pde.MemoryStorage()
    Controller(BDFSolver(eq, **tolerances(1e-8)), t_range=(t_from, t_end),
               tracker=[stor.tracker(FixedInterrupts(times))]).run(st)
    rho = np.array([spectral_radius(eq, d, t) for t, d in zip(stor.times, stor.data)])
    return np.asarray(stor.times), rho


def explicit_steps_between(t, rho, a, b, c=RK_STABILITY):
    """Predicted number of stability-limited explicit steps over [a, b]: ∫ ρ/c dt (trapezoid on the samples)."""
    m = (t >= a) & (t <= b)
    # include the end points by interpolation
    grid = np.unique(np.concatenate([[a, b], t[m]]))
    r = np.interp(grid, t, rho)
    return float(np.trapezoid(r, grid) / c) if hasattr(np, "trapezoid") else float(np.trapz(r, grid) / c)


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
    a = ap.parse_args(argv)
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
    for rtol, cls in [(RTOL, BDFSolver), (1e-8, BDFSolver), (RTOL, RadauSolver)]:
        if a.quick and cls is RadauSolver:
            continue
        r = run_bdf(eq, rest_state(eq, K), T_END, obs_t, rtol=rtol, cls=cls)
        runs[(r.method, rtol)] = r
        show(row("start-up", r, abs(r.value(T_END) - S_ss) / S_ss, "S(5 s) vs steady/S_ss"))
    bdf = runs[("BDF", RTOL)]
    print(f"BDF rtol {RTOL:g}: S(5 s) = {bdf.value(T_END):.10g} Pa, steady {S_ss:.10g} Pa; "
          f"H(5 s) = {bdf.value(T_END, 'H'):.10g} m, steady {r_st.H:.10g} m; {bdf.steps} steps, "
          f"{bdf.njev} Jacobians, {bdf.extra['restarts']} (re)starts; wall {bdf.wall:.2f} s "
          f"(target < 2 s: {'met' if bdf.wall < 2 else 'NOT met'})", flush=True)
    print(f"  (steady solver with the same regularisation; the unregularised steady S = {r_st0.S:.10g} Pa "
          f"differs by {abs(r_st0.S - S_ss) / S_ss:.2e} relative)", flush=True)

    # --- explicit start-up (capped) -----------------------------------------------
    ex_runs = []
    for tol in ([EXPLICIT_TOL] if a.quick else [EXPLICIT_TOL, 1e-9]):
        ex = run_explicit(eq, rest_state(eq, K), T_END, obs_t, tol=tol, cap=cap)
        t_x = ex.t_reached
        if t_x <= 0:
            show(row("start-up", ex, math.nan, ex.message))
            continue
        ref_x = reference(eq, rest_state(eq, K), t_x)
        bdf_x = run_bdf(eq, rest_state(eq, K), t_x, [], rtol=RTOL)
        e_x, e_b = s_err(ex.final, ref_x.final, t_x), s_err(bdf_x.final, ref_x.final, t_x)
        show(row("start-up", ex, e_x, f"S(t={t_x:.3g}) vs BDF-ref/S_ss"))
        show(row(f"start-up to t={t_x:.3g}", bdf_x, e_b, f"S(t={t_x:.3g}) vs BDF-ref/S_ss"))
        ex_runs.append((ex, bdf_x, e_x, e_b))
        print(f"  explicit tol {tol:g}: {ex.status} after {ex.wall:.1f} s at t = {t_x:.4g} s, {ex.steps} steps, "
              f"{ex.nrhs} rhs, dt mean {fmt(ex.extra.get('dt_mean'))} s (min {fmt(ex.extra.get('dt_min'))}, "
              f"max {fmt(ex.extra.get('dt_max'))}), compile {ex.compile:.1f} s; S error {e_x:.2e} vs BDF rtol "
              f"{RTOL:g} {e_b:.2e}; measured speed ratio to t = {t_x:.3g} s: {ex.wall / bdf_x.wall:.3g}x", flush=True)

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
        show(row(f"stretch {U_FINAL}->{STRETCH_U}", r, stretch_err(r), "max_t |dS| vs BDF-ref/S_ss"))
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
            # the explicit run got through (a long enough cap): nothing to extrapolate
            ratio = ex.wall / use.wall
            print(f"explicit tol {ex.tol:g}, start-up to {T_END} s: {ex.wall:.4g} s (measured, complete); "
                  f"speed-up of BDF rtol {use.tol:g} ({use.wall:.2f} s): {ratio:.3g}x "
                  f"(target >= 30x: {'met' if ratio >= 30 else 'NOT met'})", flush=True)
            continue
        wall_full = ex.wall + wall_flow
        ratio = wall_full / use.wall
        print(f"explicit tol {ex.tol:g}, start-up to {T_END} s: >= {ex.wall:.3g} s (measured, to t = "
              f"{ex.t_reached:.3g} s) + {wall_flow:.3g} s (>= {n_flow:.3g} stability-limited steps after the ramp) "
              f"= >= {wall_full:.4g} s; speed-up of BDF rtol {use.tol:g} ({use.wall:.2f} s): >= {ratio:.3g}x "
              f"(target >= 30x: {'met' if ratio >= 30 else 'NOT met'})", flush=True)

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
