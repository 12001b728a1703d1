"""Staircase protocols: a driving quantity moved level by level, each level run to steady state.

Used by ``protocols/uL_hysteresis.py`` and ``protocols/load_history.py`` and by the tests.
Every level is a genuine time integration of :class:`~transient.locked.LockedLayerPDE`
(or of the complete-shearing PDE): the driving is ramped linearly from the previous level
over ``ramp`` seconds, then held until the steady criterion of :mod:`transient.scene`
holds (or ``t_level`` runs out, which is reported). Nothing of the quasi-static rules of
the paper is used: hysteresis comes out of the interface law in time.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from pde.solvers import Controller

from ..physics.history import History
from ..models.bins import LockedLayer
from ..models.locked import LockedLayerPDE
from ..physics.switches import Physics
from ..physics.params import Material
from ..solve.trackers import RecordTracker, SteadyStateTracker
from ..solve.steppers import BDFSolver


@dataclass
class Level:
    """Settled state of one level (SI)."""

    u_L: float
    N: float
    t: float
    settled: bool
    M_s: float
    S: float
    Delta: float
    H: float
    steps: int
    wall: float
    branch: str = ""


@dataclass
class Staircase:
    """Result of a staircase: the levels and the full time series (t, M_s, S, H, u_L, N)."""

    levels: list[Level] = field(default_factory=list)
    series: dict = field(default_factory=lambda: {k: [] for k in ("t", "M_s", "S", "H", "u_L", "N", "Delta")})


def run_staircase(mat: Material, *, uL_levels, N_levels, physics: Physics | None = None, points: int = 24,
                  preparation: str = "overconsolidated", nu1: float | None = None, profile=None,
                  ramp: float = 0.5, t_level: float = 20.0, rtol: float = 1e-6, steady_tol: float = 1e-6,
                  steady_window: float = 0.3, branches=None, progress=None,
                  model_options: dict | None = None) -> Staircase:
    """Drive u_L (m/s) and N (Pa) through the given levels (equal-length sequences).

    Returns the settled state of each level and the sampled time series. ``branches``:
    optional labels per level ("up"/"down"). ``ramp`` (s): one ramp time for every level,
    or one per level. ``model_options``: keyword arguments of
    :class:`~transient.models.locked.LockedLayerPDE` (``constraint_time``, ``event_margin``:
    the numerical constants of the rate-independent limit; None: the defaults).
    """
    physics = physics or Physics()
    uL_levels = [float(x) for x in uL_levels]
    N_levels = [float(x) for x in N_levels]
    ramps = [float(r) for r in np.broadcast_to(np.asarray(ramp, float), (len(uL_levels),))]
    locked = LockedLayer.preparation(mat, preparation, nu1=nu1, profile=profile)
    u_prev, N_prev = 0.0, N_levels[0]
    t = 0.0
    eq = LockedLayerPDE(mat, physics, u_L=History.from_table(0.0, "u_L", "m/s"),
                        N=History.from_table(N_prev, "N", "Pa"), locked=locked,
                        **(model_options or {}))
    K = points
    grid = eq.grid(K)
    state = eq.state(grid, np.zeros(K), np.full(K, 1e-8))
    out = Staircase()
    for i, (uL, N, ramp) in enumerate(zip(uL_levels, N_levels, ramps)):
        eq.u_L = History.from_table([[t, u_prev], [t + ramp, uL]], "u_L", "m/s", minimum=0.0)
        eq.N = History.from_table([[t, N_prev], [t + ramp, N]], "N", "Pa", minimum=0.0, strict=True)
        solver = BDFSolver(eq, rtol=rtol)
        rec = RecordTracker(eq, interval=0.05)
        st = SteadyStateTracker(eq, 0.02, window=steady_window, tol=steady_tol)
        wall0 = time.perf_counter()
        state = Controller(solver, t_range=(t, t + ramp + t_level), tracker=[rec, st]).run(state)
        wall = time.perf_counter() - wall0
        t_end = st.settled_at if st.settled_at is not None else t + ramp + t_level
        for tt, s, x in zip(rec.times, rec.states, rec.extras):
            m = float(x[0])
            d = eq.evaluate(s, tt, [m]).diag  # one evaluation gives S and Δ (height() would be a second)
            De, S = d.H, d.S
            H = eq.locked.height_below(m) + De
            for k, v in (("t", tt), ("M_s", m), ("S", S), ("H", H), ("u_L", eq.u_L(tt)),
                         ("N", eq.N(tt)), ("Delta", De)):
                out.series[k].append(v)
        H, De = eq.height(state.data, t_end, eq.M_s)
        S_end = eq.evaluate(state.data, t_end).diag.S
        no_layer = eq.M_s <= 2 * eq.M_seed
        lev = Level(u_L=uL, N=N, t=t_end, settled=st.settled_at is not None,
                    M_s=0.0 if no_layer else eq.M_s, S=S_end, Delta=0.0 if no_layer else De, H=H,
                    steps=int(solver.info.get("steps", 0)), wall=wall,
                    branch=branches[i] if branches is not None else "")
        out.levels.append(lev)
        if progress:
            progress(lev)
        t, u_prev, N_prev = t_end, uL, N
    return out
