r"""The interface every model of a sheared layer implements (solvers, trackers, output and
drivers use only this, and never ask which model they hold).

A model is a py-pde PDE whose state is the pair of fields ``u`` (m/s) and ``lnT`` (ln of
T in m²/s²) on K cells, plus ``n_extra`` further unknowns (``extra_names``; the mass of
the shear layer for a layer over a locked layer). The flattened unknown of the implicit
steppers is y = [u_0 … u_{K−1}, lnT_0 … lnT_{K−1}, extra…].

What a model provides:

* ``evaluate(data, t, extra)`` → :class:`Evaluation` (rates, named diagnostics, ok);
* ``ode_functions(K)`` → ``(fun, jac)`` of the flattened ODE for scipy's steppers (NaN
  rates where the operator failed, so that a stepper shortens its step), and
  ``jacobian_sparsity(K)``, the pattern of jac (None: dense);
* ``make_post_step_hook`` where a model needs bookkeeping between steps (py-pde's hook,
  called by every solver after an accepted step; a model without it has none): it sets
  ``post_step_data["restart"]`` when the right-hand side changed discontinuously, so that
  a multistep method starts afresh;
* ``begin_interval(t0, t1)``: the stepper starts a stretch without kinks of the driving;
* ``event_functions(K)`` → ``ev(t, y)`` (an array) or None, and ``handle_event(t, y, k)``:
  switches of the model's law at state events. After each accepted step an implicit
  stepper looks for upward zero crossings of ``ev`` inside the step (on its dense output),
  cuts the step at the first one, calls ``handle_event`` there and restarts from the state
  it returns; at the start of an integration it calls ``handle_event(t0, y0, None)``.
  Events are recomputed after every switch (their meaning may depend on the law in force);
* ``steady_quantities(ev, t)``: the values and scales of the steady criterion;
* ``snapshot()`` / ``records(...)``: what is stored per output record and the output
  variables computed from it (budgets included), with ``output_variables()`` naming them;
* ``restore(last)``: the extra state of a restart from the last record of a file;
* ``describe(t, y)``: a one-line diagnostic of a state, for failure messages.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from pde import FieldCollection, ScalarField
from pde.pdes.base import PDEBase

from ..discrete.layout import Diagnostics
from ..physics.history import History
from ..physics.params import Material
from ..physics.switches import Physics


class Evaluation(NamedTuple):
    """One evaluation of a model: ``rates`` (2, K) = (du/dt in m/s², d ln T/dt in 1/s),
    ``diag`` the named diagnostics, ``ok`` False where a wall or constraint solve failed."""

    rates: np.ndarray
    diag: Diagnostics
    ok: bool


class ShearModel(PDEBase):
    """Base class of the models of a sheared layer; see the module docstring for the interface.

    Attributes every model sets: ``mat`` (Material), ``physics`` (Physics), ``u_L`` and
    ``N`` (the driving histories, m/s and Pa), ``mode`` ("load" or "volume"), ``M`` (the
    mass of the whole sample per area, kg/m²).
    """

    explicit_time_dependence = True
    check_implementation = False
    extra_names: tuple[str, ...] = ()
    #: how many of the extra unknowns are blocks of one value per cell, stored first (the
    #: CVODE stepper interleaves them with the fields to keep the Jacobian banded)
    cell_blocks: int = 0

    def __init__(self, mat: Material, physics: Physics, u_L: History, N: History, mode: str = "load"):
        super().__init__()
        if mode not in ("load", "volume"):
            raise ValueError(f"mode must be 'load' or 'volume', not {mode!r}")
        self.mat = mat
        self.physics = physics
        self.u_L = u_L
        self.N = N
        self.mode = mode

    # unknowns ---------------------------------------------------------------------
    @property
    def n_extra(self) -> int:
        """Number of unknowns besides the two fields."""
        return len(self.extra_names)

    def get_extra(self) -> np.ndarray:
        """Current values of the extra unknowns (SI)."""
        return np.empty(0)

    def set_extra(self, values) -> None:
        """Set the extra unknowns (SI), e.g. after a step of the solver."""

    def extra_atol(self) -> np.ndarray:
        """Absolute tolerances of the extra unknowns for adaptive steppers (their units)."""
        return np.empty(0)

    def state(self, grid, u, T) -> FieldCollection:
        """State on ``grid`` from the velocity u (m/s) and granular temperature T (m²/s²) per cell."""
        return FieldCollection([ScalarField(grid, np.asarray(u, float), label="u"),
                                ScalarField(grid, np.log(np.asarray(T, float)), label="lnT")])

    def breakpoints(self) -> np.ndarray:
        """Kinks of the driving histories (s); an implicit stepper restarts there."""
        return np.unique(np.concatenate([self.u_L.kinks(), self.N.kinks()]))

    @property
    def driving_ends(self) -> float:
        """Time (s) after which u_L and N no longer change: before it no state is steady."""
        # the trackers ask at every step: the last table time of either history (tables are
        # sorted) is the last breakpoint, without building the sorted union
        return float(max(self.u_L.t[-1], self.N.t[-1]))

    # rates ------------------------------------------------------------------------
    def evaluate(self, data: np.ndarray, t: float, extra=None, context=None) -> Evaluation:
        """Rates and diagnostics of the state ``data`` (2, K) at time t (s); ``extra``: the
        extra unknowns (default the current ones), ``context``: what ``snapshot`` stored
        for a past record (default the present)."""
        raise NotImplementedError

    def evolution_rate(self, state: FieldCollection, t: float = 0) -> FieldCollection:  # type: ignore[override]
        ev = self.evaluate(state.data, t)
        res = state.copy()
        res.data[:] = ev.rates if ev.ok else np.nan
        return res

    def ode_functions(self, K: int):
        """(fun, jac) of the flattened ODE for scipy's implicit steppers (see module docstring)."""
        raise NotImplementedError

    def jacobian_sparsity(self, K: int):
        """Structural pattern of the Jacobian of ``ode_functions(K)`` (scipy.sparse, in the
        order of y), or None where it is dense: block-tridiagonal in load mode without extra
        unknowns (each cell couples to its two neighbours), dense otherwise."""
        if self.n_extra == 0 and self.mode == "load":
            from ..discrete.jacobian import sparsity_pattern

            return sparsity_pattern(K)
        return None

    def begin_interval(self, t0: float, t1: float) -> None:
        """The stepper integrates from t0 to at most t1 (s, the next kink of the driving, or
        inf) without a restart. A model whose rates use the slope of the driving sees at t1
        the segment that ends there (left-continuous), as the step that lands on the kink
        does; the default ignores it."""

    def event_functions(self, K: int):
        """``ev(t, y)`` → array of event values of the law in force (an event is an upward
        zero crossing), or None: the default has no events."""
        return None

    def handle_event(self, t: float, y: np.ndarray, k: int | None) -> np.ndarray:
        """Act on event ``k`` of :meth:`event_functions` located at t (s) in the flattened
        state y (k = None: the start of an integration, make the law consistent with y);
        returns the state to continue from. The default does nothing."""
        return y

    # steady criterion ---------------------------------------------------------------
    def steady_quantities(self, ev: Evaluation, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(values, scales) of the steady criterion: S (or N in volume mode), N, H, both
        slips and the PT energy Σ T_j (a slow flow holds S and H while T still relaxes);
        each must change by less than ``steady_tol`` × its scale over the window."""
        d = ev.diag
        uL = self.u_L(t)
        E = float(np.sum(d.T))
        vals = np.array([d.S, d.N, d.H, d.u_wall_top, uL - d.u_wall_bottom, E])
        scales = np.array([abs(d.S), abs(d.N), d.H, max(uL, 1e-12), max(uL, 1e-12), max(E, 1e-300)])
        return vals, scales

    # records ------------------------------------------------------------------------
    def snapshot(self):
        """What must be stored with each record to evaluate it later (None: nothing)."""
        return None

    def output_variables(self) -> list[str]:
        """Names (in :data:`transient.models.variables.VARIABLES`) of what ``records`` returns."""
        raise NotImplementedError

    def records(self, times, states, extras, snapshots) -> dict[str, np.ndarray]:
        """The output variables at stored records: ``times`` (s), ``states`` (2, K) each,
        ``extras`` (n_extra each) and ``snapshots``; returns name → array (n_records, …)."""
        raise NotImplementedError

    def coordinates(self, K: int) -> dict:
        """Coordinates that do not change in time: name → (dims, values, attrs)."""
        return {}

    def restore(self, last: dict) -> None:
        """Restore the extra state from the last record of a file (name → value of
        :meth:`records`' variables at that record)."""

    def final_attrs(self, rec: dict) -> dict:
        """Attributes of the end state written to the file (``rec``: the last record's variables)."""
        return {}

    def final_warnings(self, rec: dict, settled: bool) -> list[str]:
        """Warnings about the end state of a run (``rec``: the last record's variables)."""
        return []

    def describe(self, t: float, y: np.ndarray) -> str:
        """One-line diagnostic of the flattened state y at t (s), for failure messages."""
        K = (y.size - self.n_extra) // 2
        w = y[K:2 * K]
        j = int(np.argmin(w))
        ev = self.evaluate(y[:2 * K].reshape(2, K), t, y[2 * K:] if self.n_extra else None)
        detail = "" if ev.ok else " (the wall conditions or the volume constraint could not be solved there)"
        return f"min T = {np.exp(w[j]):.3g} m2/s2 in cell {j}, S = {ev.diag.S:.6g} Pa{detail}"


def layer_record(model: ShearModel, ev: Evaluation, data: np.ndarray, t: float, dm: float,
                 H_below: float = 0.0) -> dict:
    """Series and profiles of a shear layer of cells of mass dm (kg/m²) whose lower wall is
    H_below (m) above the lower plate: S, N, H, u_L, slips, heights and every profile."""
    d = ev.diag
    K = d.K
    rho = model.mat.rho_p
    y_face = np.empty(K + 1)
    y_face[K] = H_below
    y_face[K - 1::-1] = H_below + np.cumsum(dm / (rho * d.nu[::-1]))
    uL = model.u_L(t)
    g = model.mat.g if model.physics.gravity else 0.0
    return {
        "S": d.S, "N": d.N, "H": d.H + H_below, "u_L": uL,
        "slip_upper": d.u_wall_top, "slip_lower": uL - d.u_wall_bottom,
        "u": np.array(data[0], float), "lnT": np.array(data[1], float),
        "T": d.T.copy(), "nu": d.nu.copy(), "y": d.y + H_below, "y_face": y_face,
        "p_c": d.p_c.copy(), "N_f": d.N_f.copy(),
        "sigma_yy": d.N + g * (np.arange(K) + 0.5) * dm,
        "tau": d.tau.copy(), "tau_c": d.tau - d.tau_f, "tau_f": d.tau_f.copy(), "q": d.q.copy(),
        "dudy": d.dudy.copy(),
    }


def fixed_mass_budgets(ev: Evaluation, data: np.ndarray, dm: float) -> dict:
    """Momentum and PT-energy budgets of a layer whose cells keep the mass dm (kg/m²):
    dP_x/dt = F_lower + F_upper and dE_PT/dt = Q_heat − Q_diss + Q_comp + q_lower + q_upper,
    identities of the discrete operator (the stresses and fluxes telescope)."""
    d = ev.diag
    K = d.K
    Tdot = ev.rates[1] * d.T
    return {"P_x": dm * float(np.sum(data[0])), "dPdt": dm * float(np.sum(ev.rates[0])),
            "F_lower": d.S_bottom, "F_upper": float(d.tau[0]),
            "E_PT": 1.5 * dm * float(np.sum(d.T)), "dEdt": 1.5 * dm * float(np.sum(Tdot)),
            "Q_heat": float(np.sum(d.heat)), "Q_diss": float(np.sum(d.diss)), "Q_comp": float(np.sum(d.comp)),
            "q_lower": float(d.q[K]), "q_upper": -float(d.q[0])}


def stack(rows: list[dict], names) -> dict[str, np.ndarray]:
    """name → array (n_records, …) from one dict per record."""
    return {k: np.asarray([r[k] for r in rows], float) for k in names}
