"""Genuinely implicit, adaptive time stepping for :class:`~transient.pde.GranularShearPDE` as a py-pde solver.

:class:`BDFSolver` wraps scipy's variable-order BDF (or Radau IIA) stepper, with a
Newton iteration on the block-tridiagonal Jacobian of the operator (sparse LU). The
stepper is created once and kept alive across tracker intervals: a tracker time is served
by the stepper's dense output, so trackers never shorten or reset the steps. At kinks of
u_L(t) or N(t) the stepper is restarted, so a kink costs no order of accuracy.

State events (``pde.event_functions``, ``pde.handle_event``; see
:mod:`transient.models.base`): after each accepted step the stepper looks for an upward
zero crossing of the model's event values inside the step, locates the first one on the
step's dense output (:func:`first_event`), cuts the step there, lets the model switch its
law and restarts from that state; tracker times inside the cut step are served by the cut
step's dense output.

Names registered with py-pde: ``"bdf"`` (default) and ``"radau"``.
"""

from __future__ import annotations

import math
import time

import numpy as np
from pde.solvers.base import SolverBase
from scipy.integrate import BDF, Radau
from scipy.optimize import brentq

from . import stop

# Rejected steps and Newton failures: scipy's BDF and Radau retry a step inside step()
# without reporting it, so the inner Newton solve of each module is wrapped by a counter.
# Each call is one Newton solve; a non-converged one either refreshes the Jacobian (one
# jac call follows) or rejects the step, and a converged one whose step is not accepted
# failed the error test. Hence, per step() call: Newton failures = non-converged solves,
# rejected steps = (converged − 1 if accepted else converged) + (non-converged − jac calls).
# If scipy renames the function, the counts are reported as −1 (unknown).
_NEWTON = {"converged": 0, "failed": 0}


def _wrap_newton(module, name):
    inner = getattr(module, name, None)
    if inner is None or getattr(inner, "_transient_counting", False):
        return inner is not None

    def counting(*args, **kwargs):
        res = inner(*args, **kwargs)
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
    ``ode`` just took from t0 (values ``e0`` there): ``((t_event, k), e1)`` with e1 the
    values at the step's end, or ``(None, e1)``. Each crossing is located by Brent's method
    on the step's dense output, to round-off in t."""
    e1 = np.asarray(ev(ode.t, ode.y), float)
    cross = np.nonzero((e0 < 0.0) & (e1 >= 0.0))[0]
    if cross.size == 0:
        return None, e1
    dense = ode.dense_output()
    best = None
    for k in cross:
        def f(t, k=k):
            return float(ev(t, dense(t))[k])
        fa = f(t0)
        if fa >= 0.0:
            tk = t0
        else:
            tk = brentq(f, t0, ode.t, xtol=1e-15 * max(abs(ode.t), 1e-300), rtol=4 * np.finfo(float).eps)
        if best is None or tk < best[0]:
            best = (tk, int(k))
    return best, e1


class SolverFailure(RuntimeError):
    """Time integration could not continue; the message names the failing quantity and time."""


class BDFSolver(SolverBase):
    """Adaptive implicit solver (scipy BDF/Radau, analytic sparsity, persistent across trackers)."""

    name = "transient-bdf"
    method = "BDF"

    def __init__(self, pde, *, rtol: float = 1e-6, atol_u: float = 1e-8, atol_lnT: float = 1e-6,
                 max_step: float = math.inf, first_step: float | None = None, backend: str = "numpy"):
        """
        Args:
            pde: the :class:`~transient.pde.GranularShearPDE`
            rtol: relative tolerance of the local error
            atol_u: absolute tolerance on u, m/s
            atol_lnT: absolute tolerance on ln T (a relative tolerance on T)
            max_step: largest step, s
            first_step: first step, s (default: scipy's estimate)
        """
        super().__init__(pde, backend=backend)
        self.rtol = rtol
        self.atol_u = atol_u
        self.atol_lnT = atol_lnT
        self.max_step = max_step
        self.first_step = first_step
        self._ode = None

    # ------------------------------------------------------------------------------
    def make_stepper(self, state, dt=None):
        """Stepping function advancing ``state`` from t_start to t_end (s); see class docstring."""
        shape = state.data.shape
        K = shape[1]
        self.info.update(dt=None, steps=0, nfev=0, njev=0, nlu=0, restarts=0, failed_evaluations=0,
                         rejected_steps=0 if _COUNTING else -1, newton_failures=0 if _COUNTING else -1,
                         stochastic=False, method=self.method, rtol=self.rtol, atol_u=self.atol_u,
                         atol_lnT=self.atol_lnT, wall_time_steps=0.0, hook_restarts=0, events=0)
        fun_pde, jac_pde = self.pde.ode_functions(K)
        post_step_hook = self._make_post_step_hook(state)
        jac_times = []  # times of the Jacobian evaluations within the current step() call
        info = self.info

        def fun(t, y):
            info["nfev"] += 1
            out = fun_pde(t, y)
            if not np.isfinite(out[0]):  # the PDE marks a failed evaluation with NaN rates
                info["failed_evaluations"] += 1
            return out

        def jac(t, y):
            info["njev"] += 1
            jac_times.append(t)
            return jac_pde(t, y)

        n_extra = self.pde.n_extra
        atol = np.concatenate([np.full(K, self.atol_u), np.full(K, self.atol_lnT),
                               np.atleast_1d(self.pde.extra_atol())])
        nstate = 2 * K
        kinks = np.asarray(self.pde.breakpoints(), float)
        cls = BDF if self.method == "BDF" else Radau
        first = [self.first_step if self.first_step else (dt if dt else None)]
        self._ode = None
        events = self.pde.event_functions(K) if hasattr(self.pde, "event_functions") else None
        ev = {"e": None, "cut": None}  # event values at the step's start; the last cut step

        def start(t, y):
            later = kinks[kinks > t + 1e-12 * max(1.0, abs(t))]
            t_bound = float(later[0]) if later.size else math.inf
            kw = {}
            if first[0]:
                kw["first_step"] = min(first[0], t_bound - t) if math.isfinite(t_bound) else first[0]
            self._ode = cls(fun, t, y, t_bound, rtol=self.rtol, atol=atol, jac=jac,
                            max_step=self.max_step, vectorized=False, **kw)
            self.info["restarts"] += 1
            self.info["_nlu_last"] = 0  # the new stepper counts its LU factorisations from 0
            if events is not None:
                ev["e"] = np.asarray(events(t, y), float)

        def restart_here(ode):
            first[0] = ode.step_size or first[0]
            start(ode.t, ode.y.copy())
            return self._ode

        def stepper(state, t_start, t_end):
            t0 = time.perf_counter()
            if self._ode is None:
                y0 = np.concatenate([state.data.ravel(), np.atleast_1d(self.pde.get_extra())])
                if events is not None:
                    y0 = self.pde.handle_event(t_start, y0, None)  # an event already past at the start
                start(t_start, y0)
            ode = self._ode
            try:
                while ode.t < t_end:
                    if ode.status == "finished":
                        # a kink of the driving: restart so the order is not lost across it
                        ode = restart_here(ode)
                    n_conv, n_fail = _NEWTON["converged"], _NEWTON["failed"]
                    t_before = ode.t
                    jac_times.clear()
                    msg = ode.step()
                    if _COUNTING:
                        conv = _NEWTON["converged"] - n_conv
                        fail = _NEWTON["failed"] - n_fail
                        accepted = 1 if ode.t != t_before else 0
                        # Radau also re-evaluates J at the new point after accepting a step;
                        # only the evaluations after a Newton failure are refreshes
                        refresh = sum(1 for tj in jac_times if tj != ode.t or self.method == "BDF")
                        self.info["newton_failures"] += fail
                        self.info["rejected_steps"] += max(conv - accepted, 0) + max(fail - refresh, 0)
                    if ode.status == "failed" or not np.all(np.isfinite(ode.y)):
                        self._diagnose(ode, K, msg)
                    self.info["steps"] += 1
                    self.info["nlu"] += getattr(ode, "nlu", 0) - self.info.get("_nlu_last", 0)
                    self.info["_nlu_last"] = getattr(ode, "nlu", 0)
                    ev["cut"] = None
                    if events is not None and ode.t != t_before:
                        hit, e1 = first_event(events, ev["e"], t_before, ode)
                        if hit is not None:
                            # cut the step at the event, switch the law there, restart
                            t_ev, k = hit
                            ev["stuck"] = ev.get("stuck", 0) + 1 if t_ev == t_before else 0
                            if ev["stuck"] > 20:
                                raise SolverFailure(f"state events keep firing at t = {t_ev:.6g} s without "
                                                    "progress: " + self.pde.describe(t_ev, ode.y))
                            dense = ode.dense_output()
                            y_ev = self.pde.handle_event(t_ev, dense(t_ev), k)
                            if n_extra:
                                self.pde.set_extra(y_ev[nstate:])
                            ev["cut"] = (t_before, t_ev, dense)
                            self.info["events"] += 1
                            first[0] = ode.step_size or first[0]
                            start(t_ev, y_ev)
                            ode = self._ode
                            stop.check(ode.t) if ode.t < t_end else None
                            continue
                        ev["e"] = e1
                    # py-pde's post-step hook of the PDE, on the accepted state
                    if n_extra:
                        self.pde.set_extra(ode.y[nstate:])
                    data = ode.y[:nstate].reshape(shape).copy()
                    pdata = self.info["post_step_data"]
                    if isinstance(pdata, dict):
                        pdata["restart"] = False
                    new, self.info["post_step_data"] = post_step_hook(data, ode.t, pdata)
                    changed = not np.array_equal(new, ode.y[:nstate].reshape(shape))
                    wants = isinstance(self.info["post_step_data"], dict) and self.info["post_step_data"].get("restart")
                    if (changed or wants) and ode.t < t_end:
                        # the hook changed the state or the right-hand side: a multistep
                        # history across that is wrong, so the stepper starts afresh
                        ode.y[:nstate] = np.ravel(new)
                        ode = restart_here(ode)
                        self.info["hook_restarts"] += 1
                    stop.check(ode.t) if ode.t < t_end else None
            except stop.StopRequested:
                state.data[:] = ode.y[:nstate].reshape(shape)
                if n_extra:
                    self.pde.set_extra(ode.y[nstate:])
                self.info["t_stopped"] = float(ode.t)
                self.info["wall_time_steps"] += time.perf_counter() - t0
                raise
            if ode.t == t_end:
                y = ode.y
            elif ev["cut"] is not None and ev["cut"][0] <= t_end <= ev["cut"][1]:
                y = ev["cut"][2](t_end)  # restarted at an event past t_end: no step taken yet
            else:
                y = ode.dense_output()(t_end)
            state.data[:] = y[:nstate].reshape(shape)
            if n_extra:
                self.pde.set_extra(y[nstate:])
            self.info["wall_time_steps"] += time.perf_counter() - t0
            self.info["last_step"] = float(ode.step_size or 0.0)
            return t_end

        return stepper

    def _diagnose(self, ode, K, msg):
        y = ode.y
        t = ode.t
        bad = np.where(~np.isfinite(y))[0]
        if bad.size:
            i = int(bad[0])
            what = f"u in cell {i}" if i < K else (f"ln T in cell {i - K}" if i < 2 * K else
                                                   self.pde.extra_names[i - 2 * K])
            raise SolverFailure(f"non-finite {what} at t = {t:.6g} s")
        raise SolverFailure(f"time integration failed at t = {t:.6g} s: {msg}; step size {ode.step_size:.3g} s, "
                            + self.pde.describe(t, y))


class RadauSolver(BDFSolver):
    """Radau IIA (order 5) variant of :class:`BDFSolver`."""

    name = "transient-radau"
    method = "Radau"
