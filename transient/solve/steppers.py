"""Adaptive implicit time stepping as py-pde solvers, for any py-pde PDE.

Three solvers, registered with py-pde when ``transient`` is imported (names prefixed so
that they cannot collide with py-pde's own):

* ``"transient-bdf"`` (:class:`BDFSolver`): scipy's variable-order BDF (orders 1–5);
* ``"transient-radau"`` (:class:`RadauSolver`): scipy's Radau IIA (order 5);
* ``"transient-cvode"`` (:class:`CVODESolver`): SUNDIALS CVODE (BDF orders 1–5, compiled
  Newton iteration and banded/dense/sparse direct linear solves) through scikit-sundae,
  an optional dependency (``pip install transient[cvode]``).

What they accept: a model of this package (a PDE with ``ode_functions``, its analytic
block Jacobian, its extra unknowns and its post-step hook; :mod:`transient.models.base`),
or any other deterministic, real-valued :class:`pde.PDEBase` that py-pde can compile: its
rate then comes from py-pde (``make_pde_rhs``) and its Jacobian from coloured finite
differences on the grid's stencil (:mod:`transient.solve.problem`). A stochastic or complex
PDE is refused at set-up with the reason.

The stepper is created once and kept alive across tracker intervals: a tracker time is served
by the stepper's dense output, so trackers never shorten or reset the steps. At kinks of the
driving (``pde.breakpoints()``) and when the post-step hook asks for it
(``post_step_data["restart"]``) the stepper is restarted, so a kink costs no order of
accuracy. State events of a model (``event_functions``, ``handle_event``;
:mod:`transient.models.base`): after each accepted step the stepper looks for an upward zero
crossing of the model's event values inside the step, locates the first one on the step's
dense output (:func:`first_event`, Brent's method), cuts the step there, lets the model
switch its law and restarts from that state. A stop request (:mod:`transient.solve.stop`) is honoured after the accepted step
during which it arrived: the state of that step is written and ``info["t_stopped"]`` set.

Statistics in ``info``: steps, rejected_steps, newton_failures, njev (Jacobians), nlu (LU
factorisations), nfev (right-hand sides, without those of difference Jacobians),
failed_evaluations (rates that came back NaN), restarts, events (state events handled),
wall_time_steps (s).
"""

from __future__ import annotations

import math
import time

import numpy as np
from pde.solvers.base import SolverBase
from scipy.integrate import BDF, Radau
from scipy.optimize import brentq

from . import stop
from .banded import band_plan, banded_bdf, dense_bdf, half_bandwidths, interleaving
from .problem import Problem, UnsupportedPDE, generic_problem, model_problem

__all__ = ["BDFSolver", "RadauSolver", "CVODESolver", "SolverFailure", "UnsupportedPDE"]

# Rejected steps and Newton failures: scipy's BDF and Radau retry a step inside step()
# without reporting it, so the inner Newton solve of each module is wrapped by a counter.
# Each call is one Newton solve; a non-converged one either refreshes the Jacobian (one
# jac call follows) or rejects the step, and a converged one whose step is not accepted
# failed the error test. Hence, per step() call: Newton failures = non-converged solves,
# rejected steps = (converged − 1 if accepted else converged) + (non-converged − jac calls).
# If scipy renames the function, the counts are reported as −1 (unknown). The same wrapper
# of the BDF solve applies CVODE's convergence test to a solve scipy gave up on
# (``_bdf_noise_floor``); a solve it accepts counts as converged.
_NEWTON = {"converged": 0, "failed": 0}
# the last right-hand side the BDF solver evaluated: (t, y, finite), so that a Newton solve
# that stopped on non-finite rates is not evaluated again (and not counted twice)
_LAST_RATES = {"t": None, "y": None, "finite": True}


def _bdf_noise_floor(res, fun, t_new, y_predict, c, psi, LU, solve_lu, scale, tol):
    """A BDF Newton solve that scipy gave up on because the correction stopped shrinking
    (rate ≥ 1), taken as converged when that correction is already below the Newton
    tolerance ``tol`` (in the error-weighted norm, 1e-3 at rtol 1e-6): the iterate is then
    as good as the rates' round-off allows. This is CVODE's test, which scales the
    correction by min(1, rate) and so accepts a small correction whatever the rate; scipy's
    ``rate/(1 − rate)·‖dy‖ < tol`` never does for rate ≥ 1. Without it a layer whose rates carry
    a round-off of ~1e-5 of the tolerance per step (a seed layer yielding into a loose
    packing under 1e4 Pa, whose Jacobian reaches 4e10 s⁻¹) failed every other Newton solve
    at any step size, and the step collapsed to 1e-9 s."""
    converged, n_iter, y, d = res
    last = _LAST_RATES
    if converged or (not last["finite"] and last["t"] == t_new and np.array_equal(last["y"], y)):
        return res  # the iteration stopped on rates that were not finite: nothing to accept
    f = fun(t_new, y)
    if not np.all(np.isfinite(f)):
        return res
    dy = solve_lu(LU, c * f - psi - d)
    if np.sqrt(np.mean((dy / scale) ** 2)) <= tol:  # scipy's error-weighted RMS norm
        return True, n_iter + 1, y + dy, d + dy
    return res


def _wrap_newton(module, name):
    inner = getattr(module, name, None)
    if inner is None or getattr(inner, "_transient_counting", False):
        return inner is not None

    def counting(*args, **kwargs):
        res = inner(*args, **kwargs)
        if name == "solve_bdf_system":
            res = _bdf_noise_floor(res, *args, **kwargs)
        _NEWTON["converged" if res[0] else "failed"] += 1
        return res

    counting._transient_counting = True
    setattr(module, name, counting)
    return True


def _install_counters() -> bool:
    try:
        from scipy.integrate._ivp import bdf as _bdf, radau as _radau
    except ImportError:  # pragma: no cover - scipy reorganised
        return False
    return _wrap_newton(_bdf, "solve_bdf_system") and _wrap_newton(_radau, "solve_collocation_system")


_COUNTING = _install_counters()


def first_event(ev, e0: np.ndarray, t0: float, ode):
    """The first upward zero crossing of the event values ``ev(t, y)`` inside the step that
    the integrator ``ode`` just took from t0 (values ``e0`` there): ``((t_event, k), e1)``
    with e1 the values at the step's end, or ``(None, e1)``. Each crossing is located by
    Brent's method on the step's dense output, to round-off in t."""
    e1 = np.asarray(ev(ode.t, ode.y), float)
    cross = np.nonzero((e0 < 0.0) & (e1 >= 0.0))[0]
    best = None
    for k in cross:
        def f(t, k=k):
            return float(ev(t, ode.at(t))[k])

        if f(t0) >= 0.0:
            tk = t0
        else:
            tk = brentq(f, t0, ode.t, xtol=1e-15 * max(abs(ode.t), 1e-300), rtol=4 * np.finfo(float).eps)
        if best is None or tk < best[0]:
            best = (tk, int(k))
    return best, e1


class SolverFailure(RuntimeError):
    """Time integration could not continue; the message names the failing quantity and time."""


class _Integrator:
    """One running integration of a :class:`Problem` (interface of the two back ends)."""

    t: float
    y: np.ndarray
    step_size: float

    def step(self, toward: float) -> str | None:
        """One accepted step in the direction of ``toward`` (s), which it may pass (or a
        failure: ``failed`` True); returns a message."""
        raise NotImplementedError

    def at(self, t: float) -> np.ndarray:
        """The solution at t within the last step (dense output)."""
        raise NotImplementedError

    failed = False
    reached_bound = False


class _ScipyIntegrator(_Integrator):
    """scipy's BDF/Radau, with the Newton counters above."""

    def __init__(self, cls, fun, jac, t, y, t_bound, rtol, atol, max_step, first_step, info, method,
                 band=None, direct=True):
        self.jac_times = []
        self.info = info
        self.method = method

        def jac_counted(t, y):
            self.jac_times.append(t)
            info["njev"] += 1
            return jac(t, y)

        kw = {"first_step": first_step} if first_step else {}
        self.ode = cls(fun, t, y, t_bound, rtol=rtol, atol=atol, jac=jac_counted, max_step=max_step,
                       vectorized=False, **kw)
        if band is not None and method == "BDF":
            banded_bdf(self.ode, band, jac_counted)
            info["linear_solver"] = "band"
        elif direct and method == "BDF" and isinstance(self.ode.J, np.ndarray):
            dense_bdf(self.ode)
            info["linear_solver"] = "lapack-dense"
        else:
            info["linear_solver"] = "lu_factor" if isinstance(self.ode.J, np.ndarray) else "superlu"
        self._nlu = 0
        self._dense = None

    t = property(lambda s: s.ode.t)
    y = property(lambda s: s.ode.y)
    step_size = property(lambda s: s.ode.step_size)
    failed = property(lambda s: s.ode.status == "failed")
    reached_bound = property(lambda s: s.ode.status == "finished")

    def step(self, toward):
        ode, info = self.ode, self.info
        n_conv, n_fail = _NEWTON["converged"], _NEWTON["failed"]
        t_before = ode.t
        self.jac_times.clear()
        msg = ode.step()
        if _COUNTING:
            conv = _NEWTON["converged"] - n_conv
            fail = _NEWTON["failed"] - n_fail
            accepted = 1 if ode.t != t_before else 0
            # Radau also re-evaluates J at the new point after accepting a step;
            # only the evaluations after a Newton failure are refreshes
            refresh = sum(1 for tj in self.jac_times if tj != ode.t or self.method == "BDF")
            info["newton_failures"] += fail
            info["rejected_steps"] += max(conv - accepted, 0) + max(fail - refresh, 0)
        info["nlu"] += getattr(ode, "nlu", 0) - self._nlu
        self._nlu = getattr(ode, "nlu", 0)
        return msg

    def at(self, t):
        # trackers sample many times inside one long step: build scipy's interpolant once
        # per step (a new one is identical until the next attempt changes t or nfev)
        ode = self.ode
        key = (ode.t, ode.nfev)
        if self._dense is None or self._dense[0] != key:
            self._dense = (key, ode.dense_output())
        return self._dense[1](t)


class _CVODEIntegrator(_Integrator):
    """SUNDIALS CVODE (BDF, modified Newton) through scikit-sundae, one internal step per
    call (``onestep``) and CVODE's own interpolation for dense output.

    Unknowns are interleaved cell by cell (all fields of cell 0, and the extra unknowns that
    are per-cell blocks, ``Problem.cell_blocks``, then of cell 1, …, then the other extra
    unknowns), which makes a nearest-neighbour Jacobian banded; the linear solver is
    banded when the bandwidth is small, else sparse (SuperLU_MT) when a pattern is known,
    else dense.

    scikit-sundae exposes only CVODE's counts of right-hand sides and Jacobians, so steps,
    rejections and Newton failures are read from the calls CVODE makes: within one internal
    step, every trial time that is abandoned for a smaller step is a rejected step (an error
    test or a Newton convergence failure that shrank the step), and a Jacobian evaluated
    after the Newton iteration of a trial has begun is a Newton failure recovered by a fresh
    Jacobian at the same step. nlu (CVODE's matrix set-ups) is not exposed: −1."""

    def __init__(self, problem: Problem, fun, jac, t, y, t_bound, rtol, atol, max_step, first_step, info, plan,
                 max_order=5):
        from sksundae.cvode import CVODE

        self.info = info
        self.perm, self.inv, linsolver, band, self.jac_kind, self.jmap, pattern = plan
        perm, inv = self.perm, self.inv
        self.events = []  # ("f" | "j", t) of the current internal step
        events = self.events

        def rhsfn(t, yc, ypc):
            events.append(("f", t))
            ypc[:] = fun(t, yc[inv])[perm]

        def jacfn(t, yc, ypc, JJ):
            events.append(("j", t))
            J = jac(t, yc[inv])
            if self.jac_kind == "sparse":
                JJ[:] = J.data[self.jmap]
            elif hasattr(J, "toarray"):
                JJ[:, :] = J[perm][:, perm].toarray()
            else:
                JJ[:, :] = np.asarray(J)[np.ix_(perm, perm)]

        opts = dict(method="BDF", rtol=rtol, atol=np.asarray(atol)[perm], linsolver=linsolver, jacfn=jacfn,
                    max_num_steps=100000, max_step=0.0 if not math.isfinite(max_step) else max_step,
                    first_step=float(first_step or 0.0), max_order=max_order, **CVODE_OPTIONS)
        if linsolver == "band":
            opts.update(lband=band, uband=band)
        elif linsolver == "sparse":
            opts["sparsity"] = pattern
        self.solver = CVODE(rhsfn, **opts)
        self.solver.init_step(t, np.asarray(y, float)[perm])
        self.t = float(t)
        self.y = np.asarray(y, float).copy()
        self.t_bound = t_bound
        self.step_size = 0.0
        self._first = True
        self._status = 0

    @property
    def failed(self):
        return self._status < 0

    @property
    def reached_bound(self):
        return math.isfinite(self.t_bound) and self.t >= self.t_bound

    def step(self, toward):
        self.events.clear()
        t_old = self.t
        tstop = self.t_bound if math.isfinite(self.t_bound) else None
        target = min(toward, tstop) if tstop is not None else toward
        if self._first:
            # CVODE estimates its first step with a round-off bound that scales with the
            # first tout: aim at the next kink, or 1 s ahead, never at the next output time,
            # so that the solution does not depend on when it is observed
            target = tstop if tstop is not None else self.t + 1.0
        res = self.solver.step(target, method="onestep", tstop=tstop)
        if res.success and float(res.t) == t_old and not self._first:
            # after an interpolation (``at``) CVODE's one-step mode first hands back the
            # current time once more without stepping (its last returned time is not t_n),
            # which was counted as a step of zero length
            res = self.solver.step(target, method="onestep", tstop=tstop)
        self._status = int(res.status)
        if not res.success:
            return res.message
        self.t = float(res.t)
        self.y = res.y[self.inv]
        self.step_size = self.t - t_old
        info = self.info
        info["njev"] += sum(1 for k, _ in self.events if k == "j")
        if not self._first:
            # trial times in order of first appearance; the last is the accepted one
            trials, seen_f = [], {}
            for kind, tt in self.events:
                if not trials or trials[-1] != tt:
                    trials.append(tt)
                if kind == "f":
                    seen_f[tt] = seen_f.get(tt, 0) + 1
                elif seen_f.get(tt, 0) >= 2:
                    info["newton_failures"] += 1
            info["rejected_steps"] += max(len(trials) - 1, 0)
        self._first = False
        return res.message

    def at(self, t):
        res = self.solver.step(t, method="normal")
        if not res.success:  # pragma: no cover - t is inside the last step
            raise SolverFailure(f"CVODE could not interpolate to t = {t:.6g} s: {res.message}")
        return res.y[self.inv]


#: further options of scikit-sundae's CVODE (see its documentation)
CVODE_OPTIONS: dict = {"max_conv_fails": 20}


def _cvode_plan(problem: Problem):
    """(perm, inv, linear solver, bandwidth, Jacobian kind, data map) for CVODE: the
    interleaving permutation and the cheapest direct solver for the pattern."""
    import scipy.sparse as sp

    # the extra unknowns that are per-cell blocks (problem.cell_blocks) are interleaved too
    nf, nc = problem.nfields + problem.cell_blocks, problem.ncells
    ne = problem.n_extra - problem.cell_blocks * nc
    n = nf * nc + ne
    perm, inv = interleaving(nf, nc, ne)
    if problem.sparsity is None:
        return perm, inv, "dense", 0, "dense", None, None
    band = max(half_bandwidths(problem.sparsity, inv))
    if band <= 12 or n <= 200:
        return perm, inv, "band", band, "band", None, None
    # sparse: map the data of the field-ordered pattern onto the permuted pattern
    Q = sp.csc_matrix(problem.sparsity)
    Q.sort_indices()
    tag = sp.csc_matrix((np.arange(1, Q.nnz + 1, dtype=float), Q.indices, Q.indptr), shape=Q.shape)
    Tp = tag[perm][:, perm].tocsc()
    Tp.sort_indices()
    jmap = Tp.data.astype(int) - 1
    pattern = sp.csc_matrix((np.ones(Tp.nnz), Tp.indices, Tp.indptr), shape=Tp.shape)
    return perm, inv, "sparse", 0, "sparse", jmap, pattern


class BDFSolver(SolverBase):
    """Adaptive implicit solver (scipy's BDF, sparse Jacobian, persistent across trackers).

    Accepts this package's models (analytic block Jacobian) and any deterministic,
    real-valued py-pde PDE that py-pde can compile (its compiled rate, a coloured
    finite-difference Jacobian on the stencil of its grid). Needs nothing beyond scipy.
    """

    name = "transient-bdf"
    method = "BDF"

    def __init__(self, pde, *, rtol: float = 1e-6, atol_u: float = 1e-8, atol_lnT: float = 1e-6,
                 atol: float = 1e-8, max_step: float = math.inf, first_step: float | None = None,
                 backend: str = "auto", banded: bool = True):
        """
        Args:
            pde: a model of this package, or any py-pde PDE (see class docstring)
            rtol: relative tolerance of the local error
            atol_u: absolute tolerance on u, m/s (models of this package)
            atol_lnT: absolute tolerance on ln T (a relative tolerance on T; models)
            atol: absolute tolerance of every unknown of any other PDE (its units)
            max_step: largest step, s
            first_step: first step, s (default: the stepper's own estimate)
            backend: py-pde backend compiling the rate of a PDE that is not a model
                ("auto": numba where possible)
            banded: factor BDF's Newton matrix through LAPACK directly: the banded LU in the
                interleaved order where the pattern allows, the dense LU (``dgetrf``) where
                the Jacobian is dense (:mod:`transient.solve.banded`); False: scipy's own
                SuperLU or ``lu_factor``. The info key ``linear_solver`` says which ran:
                "band", "lapack-dense", "superlu" or "lu_factor"
        """
        super().__init__(pde, backend=backend)
        self.rtol = rtol
        self.atol_u = atol_u
        self.atol_lnT = atol_lnT
        self.atol = atol
        self.max_step = max_step
        self.first_step = first_step
        self.banded = bool(banded)
        self._ode = None

    # ------------------------------------------------------------------------------
    def _problem(self, state) -> Problem:
        if hasattr(self.pde, "ode_functions"):
            if isinstance(self._backend, str) and self._backend == "auto":
                self._backend = "numpy"  # the model's post-step hook is plain Python
            return model_problem(self.pde, state, (self.atol_u, self.atol_lnT))
        self._select_backend(state)
        return generic_problem(self.pde, state, self.backend, self.atol)

    def _integrator(self, problem, fun, jac, t, y, t_bound, first):
        cls = BDF if self.method == "BDF" else Radau
        band = None
        if self.method == "BDF" and self.banded:
            cached = getattr(self, "_band", None)
            if cached is None or cached[0] is not problem.sparsity or cached[1] != y.size:
                self._band = (problem.sparsity, y.size, band_plan(problem.sparsity, problem.nfields + problem.cell_blocks,
                                             problem.ncells,
                                             problem.n_extra - problem.cell_blocks * problem.ncells))
            band = self._band[2]
        return _ScipyIntegrator(cls, fun, jac, t, y, t_bound, self.rtol, problem.atol, self.max_step, first,
                                self.info, self.method, band, self.banded)

    def make_stepper(self, state, dt=None):
        """Stepping function advancing ``state`` from t_start to t_end (s); see module docstring."""
        problem = self._problem(state)
        shape = state.data.shape
        self.info.update(dt=None, steps=0, nfev=0, njev=0, nlu=0, restarts=0, failed_evaluations=0,
                         rejected_steps=0 if (_COUNTING or self.method == "CVODE") else -1,
                         newton_failures=0 if (_COUNTING or self.method == "CVODE") else -1,
                         stochastic=False, method=self.method, rtol=self.rtol, atol_u=self.atol_u,
                         atol_lnT=self.atol_lnT, wall_time_steps=0.0, hook_restarts=0, events=0, **problem.info)
        if self.method == "CVODE":
            self.info["nlu"] = -1
        post_step_hook = self._make_post_step_hook(state)
        info = self.info
        fun_p, jac_p = problem.fun, problem.jac

        def fun(t, y):
            info["nfev"] += 1
            out = fun_p(t, y)
            finite = math.isfinite(out[0])
            if not finite:  # the PDE marks a failed evaluation with NaN rates
                info["failed_evaluations"] += 1
                _LAST_RATES["y"] = y.copy()
            _LAST_RATES["t"], _LAST_RATES["finite"] = t, finite
            return out

        n_extra = problem.n_extra
        nstate = problem.nstate
        kinks = problem.kinks
        first = [self.first_step if self.first_step else (dt if dt else None)]
        self._ode = None
        events = problem.events
        # event values at the current step's start; (t, k) of an event inside the last step
        # and the state to restart from at ode.t that the post-step hook asked for
        ev = {"e": None, "stuck": 0, "pending": None, "restart": None, "times": []}

        def start(t, y):
            later = kinks[kinks > t + 1e-12 * max(1.0, abs(t))]
            t_bound = float(later[0]) if later.size else math.inf
            f = first[0]
            if f and math.isfinite(t_bound):
                f = min(f, t_bound - t)
            problem.begin_interval(t, t_bound)
            self._ode = self._integrator(problem, fun, jac_p, t, y, t_bound, f)
            self.info["restarts"] += 1
            if events is not None:
                ev["e"] = np.asarray(events(t, y), float)

        def restart_here(ode, y=None):
            first[0] = ode.step_size or first[0]
            start(ode.t, (ode.y if y is None else y).copy())
            return self._ode

        def stepper(state, t_start, t_end):
            t0 = time.perf_counter()
            if self._ode is None:
                y0 = np.concatenate([state.data.ravel(), np.atleast_1d(problem.get_extra())])
                ev["pending"] = ev["restart"] = None
                if events is not None:
                    problem.begin_interval(t_start, math.inf)
                    y0 = problem.handle_event(t_start, y0, None)  # an event already past at the start
                start(t_start, y0)
            ode = self._ode
            try:
                while True:
                    if ev["pending"] is not None:
                        # an event located in the last step: the step serves the times before
                        # it; past it, the law switches there and the stepper restarts
                        t_ev, k = ev["pending"]
                        if t_end <= t_ev:
                            break
                        y_ev = problem.handle_event(t_ev, ode.at(t_ev), k)
                        if n_extra:
                            problem.set_extra(y_ev[nstate:])
                        ev["pending"] = None
                        self.info["events"] += 1
                        times = ev["times"]
                        times.append(t_ev)
                        if len(times) > 200:
                            del times[0]
                            if times[-1] - times[0] < 1e-9 * max(1.0, abs(t_ev)):
                                raise SolverFailure(f"state events keep firing at t = {t_ev:.6g} s without "
                                                    "progress (200 within 1e-9 s): " + problem.describe(t_ev, y_ev))
                        first[0] = ode.step_size or first[0]
                        start(t_ev, y_ev)
                        ode = self._ode
                        stop.check(ode.t) if ode.t < t_end else None
                    if ode.t >= t_end:
                        break
                    if ev["restart"] is not None:
                        # a restart the hook asked for after a step that passed the last t_end
                        ode = restart_here(ode, ev["restart"])
                        ev["restart"] = None
                        self.info["hook_restarts"] += 1
                    t_before = ode.t
                    if ode.reached_bound:
                        # a kink of the driving: restart so the order is not lost across it,
                        # with the model's law made consistent with the driving after the kink
                        y_k = None
                        if events is not None:
                            problem.begin_interval(ode.t, math.inf)  # the driving after the kink
                            y_k = problem.handle_event(ode.t, ode.y.copy(), None)
                        ode = restart_here(ode, y_k)
                    msg = ode.step(t_end)
                    if ode.failed or not np.all(np.isfinite(ode.y)):
                        self._diagnose(problem, ode, msg)
                    self.info["steps"] += 1
                    if events is not None:
                        hit, e1 = first_event(events, ev["e"], t_before, ode)
                        if hit is not None:
                            ev["stuck"] = ev["stuck"] + 1 if hit[0] == t_before else 0
                            if ev["stuck"] > 20:
                                raise SolverFailure(f"state events keep firing at t = {hit[0]:.6g} s without "
                                                    "progress: " + problem.describe(hit[0], ode.y))
                            ev["pending"] = hit
                            continue
                        ev["e"] = e1
                    # py-pde's post-step hook of the PDE, on the accepted state
                    if n_extra:
                        problem.set_extra(ode.y[nstate:])
                    y = ode.y
                    data = y[:nstate].reshape(shape).copy()
                    pdata = self.info["post_step_data"]
                    if isinstance(pdata, dict):
                        pdata["restart"] = False
                    new, self.info["post_step_data"] = post_step_hook(data, ode.t, pdata)
                    changed = not np.array_equal(new, y[:nstate].reshape(shape))
                    wants = isinstance(self.info["post_step_data"], dict) and self.info["post_step_data"].get("restart")
                    if changed or wants:
                        # the hook changed the state or the right-hand side: a multistep
                        # history across that is wrong, so the stepper starts afresh (once
                        # the times up to ode.t have been served by this step, if it passed t_end)
                        y = y.copy()
                        y[:nstate] = np.ravel(new)
                        if ode.t < t_end:
                            ode = restart_here(ode, y)
                            self.info["hook_restarts"] += 1
                        else:
                            ev["restart"] = y
                    stop.check(ode.t) if ode.t < t_end else None
            except stop.StopRequested:
                state.data[:] = ode.y[:nstate].reshape(shape)
                if n_extra:
                    problem.set_extra(ode.y[nstate:])
                self.info["t_stopped"] = float(ode.t)
                self.info["wall_time_steps"] += time.perf_counter() - t0
                raise
            if ode.t == t_end and ev["pending"] is None:
                y = ode.y if ev["restart"] is None else ev["restart"]  # as the hook left it
            else:
                y = ode.at(t_end)
            state.data[:] = y[:nstate].reshape(shape)
            if n_extra:
                problem.set_extra(y[nstate:])
            self.info["wall_time_steps"] += time.perf_counter() - t0
            self.info["last_step"] = float(ode.step_size or 0.0)
            return t_end

        return stepper

    def _diagnose(self, problem, ode, msg):
        y = ode.y
        t = ode.t
        bad = np.where(~np.isfinite(y))[0]
        if bad.size:
            raise SolverFailure(f"non-finite {problem.name_of(int(bad[0]))} at t = {t:.6g} s")
        detail = problem.describe(t, y)
        # scipy has no step size when the first step after a (re)start fails
        h = "none (the first step after a restart)" if ode.step_size is None else f"{ode.step_size:.3g} s"
        raise SolverFailure(f"time integration failed at t = {t:.6g} s: {msg}; step size {h}"
                            + (", " + detail if detail else ""))


class RadauSolver(BDFSolver):
    """Radau IIA (order 5) variant of :class:`BDFSolver` (scipy); accepts the same PDEs."""

    name = "transient-radau"
    method = "Radau"


class CVODESolver(BDFSolver):
    """SUNDIALS CVODE (variable-order BDF) variant of :class:`BDFSolver`; accepts the same
    PDEs and arguments. Needs scikit-sundae (``pip install transient[cvode]``); the
    unknowns are interleaved per cell so that the Jacobian of a nearest-neighbour stencil
    is banded (see :class:`_CVODEIntegrator`). nlu is reported as −1 (not exposed)."""

    name = "transient-cvode"
    method = "CVODE"

    def __init__(self, pde, *, max_order: int = 5, **kwargs):
        """
        Args:
            pde, rtol, atol_u, atol_lnT, atol, max_step, first_step, backend: as :class:`BDFSolver`
            max_order: highest BDF order CVODE may select (1…5). The scenes of this package
                use 2 (``transient.experiments.run.SOLVERS``): BDF3–5 are not A-stable, and on
                the start-up from rest CVODE's order selection then took 1.5× the steps and
                2× the time of order ≤ 2 at an error of the same size (docs/performance.md).
        """
        try:
            import sksundae.cvode  # noqa: F401
        except ImportError:
            raise UnsupportedPDE("the solver 'cvode' needs scikit-sundae: pip install scikit-sundae "
                                 "(or transient[cvode])") from None
        if not 1 <= int(max_order) <= 5:
            raise ValueError(f"max_order = {max_order} is not in 1…5")
        self.max_order = int(max_order)
        super().__init__(pde, **kwargs)

    def _integrator(self, problem, fun, jac, t, y, t_bound, first):
        plan = getattr(self, "_plan", None)
        if plan is None or plan[0].size != y.size:
            plan = self._plan = _cvode_plan(problem)
        return _CVODEIntegrator(problem, fun, jac, t, y, t_bound, self.rtol, problem.atol, self.max_step, first,
                                self.info, plan, self.max_order)
