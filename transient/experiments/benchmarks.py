"""Helpers of the benchmark scripts (``protocols/bench_transient.py``, ``protocols/work_precision.py``,
``protocols/bench_pde.py``): the default start-up problem, timed runs of every solver
(this package's BDF, Radau and CVODE, py-pde's explicit adaptive Runge–Kutta and implicit
Euler, scipy's ``solve_ivp`` with a dense Jacobian), wall-time caps, observations and tables.

The start-up (docs/model.md §5, docs/numerics.md §8): glass (table 2), load N = 1000 Pa,
the lower plate ramped from rest to u_L = 1.2 m/s in 0.2 s, 64 cells in the mass
coordinate, the sample at rest with T = 1e-8 m²/s². Times in s, stresses in Pa.

Importing this module imports py-pde; it is meant for benchmark scripts, not for the
commands of the package.
"""

from __future__ import annotations

import copy
import math
import sys
import time
from dataclasses import dataclass, field

import numba as nb
import numpy as np
import pde
from pde.backends.numba.utils import make_array_constructor
from pde.solvers import Controller, ImplicitSolver, RungeKuttaSolver
from pde.trackers.base import FinishedSimulation, TrackerBase
from pde.trackers.interrupts import ConstantInterrupts, FixedInterrupts

from ..discrete.jacobian import block_jacobian, block_to_sparse
from ..discrete import operator as op
from ..models.shear import GranularShearPDE
from ..physics.history import History
from ..physics.params import material
from ..physics.switches import Physics
from ..solve.steppers import BDFSolver, CVODESolver, RadauSolver, SolverFailure

__all__ = ["startup_pde", "rest_state", "observe", "spectral_radius", "Run", "run_bdf", "reference",
           "run_explicit", "run_pde_implicit", "run_scipy_dense", "tolerances", "row", "print_table", "fmt",
           "stiffness_profile", "explicit_steps_between", "BDFSolver", "RadauSolver", "CVODESolver",
           "SOLVER_CLASSES", "whole_process", "import_time", "StepClock"]

#: method name in the tables → solver class
SOLVER_CLASSES = {"BDF": BDFSolver, "Radau": RadauSolver, "CVODE": CVODESolver}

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
CVODE_MAX_ORDER = 2  # as the scenes use it (transient.experiments.run.SOLVERS)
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
    ev = eq.evaluate(np.asarray(data), t)
    d = ev.diag
    return {"S": d.S, "H": d.H, "N": d.N, "slip_top": d.u_wall_top, "slip_bottom": float(eq.u_L(t) - d.u_wall_bottom),
            "ok": bool(ev.ok)}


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


class StepClock(TrackerBase):
    """CPU and wall time (s) of the stepping alone: from the tracker's one call at t_start,
    which the controller makes after it has built (and compiled) the stepper, to finalize.
    Serves no tracker time in between, so no solver is cut or restarted by it."""

    def __init__(self, t_start: float = 0.0):
        super().__init__(interrupts=FixedInterrupts(np.array([float(t_start)])))
        self.c0 = self.w0 = None
        self.cpu = self.wall = math.nan

    def handle(self, field, t):
        if self.c0 is None:
            self.c0, self.w0 = time.process_time(), time.perf_counter()

    def finalize(self, info=None):
        if self.c0 is not None:
            self.cpu = time.process_time() - self.c0
            self.wall = time.perf_counter() - self.w0


# ---------------------------------------------------------------------------------
# methods

def tolerances(rtol: float) -> dict:
    """atol_u = 1e-2·rtol m/s, atol_lnT = rtol (the defaults 1e-8 and 1e-6 at rtol = 1e-6)."""
    return {"rtol": rtol, "atol_u": 1e-2 * rtol, "atol_lnT": rtol}


def run_bdf(eq, state, t_end, times=(), *, rtol=RTOL, cls=BDFSolver, name=None, t_start=0.0,
            cap: float | None = None, solver_kw: dict | None = None) -> Run:
    """Integrate with BDFSolver/RadauSolver; rhs evaluations include the 8 per block Jacobian.
    ``cap``: optional wall-time limit, s (the run then ends with status "capped");
    ``solver_kw``: further arguments of the solver (e.g. ``banded=False``)."""
    K = state.data.shape[1]
    run = Run(name or cls.__name__.replace("Solver", ""), rtol, K)
    if cls is CVODESolver and name is None:
        run.method = "CVODE"
    kw = {"max_order": CVODE_MAX_ORDER} if cls is CVODESolver else {}
    kw.update(solver_kw or {})
    solver = cls(eq, **tolerances(rtol), **kw)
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
    """Radau at rtol = 1e-10 (atol_u = 1e-12 m/s, atol_lnT = 1e-10): the time-converged
    reference of S(t) on the state's grid.

    On the default start-up (64 cells, to 5 s) it agrees with Radau at rtol 1e-11 to
    ≤ 8e-14 of S at 0.1, 0.3, 1 and 5 s; on 16 cells to 2.7e-12 (tests/test_solvers.py).
    BDF, the reference before, cannot get there: at rtol 1e-10 (to 1 s) it was 1.2e-10 off
    at 0.3 s, and at 1e-9 (to 5 s; tighter, its step collapses on the settled flow, whose
    rates carry ~3e-13 of round-off noise) 8.5e-10 off, which had been quoted as the
    explicit solver's error (docs/performance.md §4).
    """
    return run_bdf(eq, state, t_end, times, rtol=1e-10, cls=RadauSolver, name="Radau-ref", t_start=t_start)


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
        ev = eq.evaluate(y.reshape(2, K), t)
        out = np.array(ev.rates, float)
        if not ev.ok:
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


def whole_process(argv: list[str], repeat: int = 5, cwd=None) -> dict:
    """Wall time and CPU time (user + system, s) of ``python -m transient <argv>`` as a whole
    process, ``repeat`` times after one untimed warm-up run that fills the numba and bytecode
    caches: medians, minima, all values, and the exit code of the last run. On a shared
    machine the CPU time is the one to trust (the wall time also counts the other users)."""
    import resource
    import statistics
    import subprocess

    cmd = [sys.executable, "-m", "transient", *argv]
    subprocess.run(cmd, cwd=cwd, capture_output=True)
    walls, cpus = [], []
    rc = 0
    for _ in range(repeat):
        r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        p = subprocess.run(cmd, cwd=cwd, capture_output=True)
        walls.append(time.perf_counter() - t0)
        r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpus.append((r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime))
        rc = p.returncode
    return {"median": statistics.median(walls), "min": min(walls), "all": walls, "cpu_median": statistics.median(cpus),
            "cpu_min": min(cpus), "rc": rc}


def process_time(code: str, repeat: int = 5) -> tuple[float, float]:
    """(wall, CPU) median time (s) of the whole process ``python -c "<code>"``, interpreter
    start included."""
    import resource
    import statistics
    import subprocess

    walls, cpus = [], []
    for _ in range(repeat):
        r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", code], capture_output=True)
        walls.append(time.perf_counter() - t0)
        r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpus.append((r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime))
    return statistics.median(walls), statistics.median(cpus)


def import_time(module: str, repeat: int = 5) -> tuple[float, float]:
    """(wall, CPU) median time (s) of ``python -c "import <module>"`` minus that of a bare
    ``python -c pass``: the import cost of the module alone."""
    w, c = process_time(f"import {module}", repeat)
    w0, c0 = process_time("pass", repeat)
    return w - w0, c - c0


#: What a command cannot do without, as a whole process: the libraries it needs imported and
#: one compiled kernel of the package loaded from numba's cache and called (numba's first
#: dispatch in a process builds its typing and target contexts, ~0.2 s, whatever the kernel).
FLOORS = {
    "steady": "import scipy.linalg, scipy.optimize; from transient.physics.closures import g0_s; g0_s(0.5, 0.65)",
    "run": "import pde, xarray, netCDF4, matplotlib.pyplot, scipy.linalg, scipy.optimize; "
           "from transient.physics.closures import g0_s; g0_s(0.5, 0.65)",
}
