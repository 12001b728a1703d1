"""Convergence of the finite-rate interface law to its rate-independent limit (docs/numerics.md §11.2).

Three cases, each reduced to one settled number, the layer mass M_s (kg/m²), so that the
finite-rate law at t_i (``physics.yield_time``, s) can be compared with the limit
(t_i = 0), and the limit with its numerical constants changed (``options``: keyword
arguments of :class:`~transient.models.locked.LockedLayerPDE`, ``constraint_time`` τ_G in s,
``event_margin``):

* :func:`startup`: a fast start-up of ``protocols/scenes/partial_glass.toml`` (u_L from 0 to
  ``u_top`` in ``ramp`` s at 160 Pa), to steady state;
* :func:`staircase`: a slow staircase through redeposition (1000 Pa, u_L 2 → 0.25 → 0.1 m/s,
  10 s ramps; :func:`~transient.experiments.staircase.run_staircase`);
* :func:`load_drop`: a layer grown at constant u_L, then the load lowered (1000 → 500 Pa in
  0.01 s), to steady state.

Each returns a :class:`Case` with the settled M_s, steps and whole-run wall time.
:func:`sudden_startup` records the first milliseconds of a sudden start-up, to compare
the interface speed with the diffusion of momentum (docs/model.md §8.6).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..io.scene import load_scene
from ..physics.params import material
from ..physics.switches import Physics
from .run import setup
from .staircase import run_staircase

SCENE = "protocols/scenes/partial_glass.toml"


@dataclass
class Case:
    """One run: settled layer mass M_s (kg/m²), accepted steps, wall time (s), settled flag;
    ``levels``: the settled M_s (kg/m²) of every level of a staircase (else just M_s)."""

    M_s: float
    steps: int
    wall: float
    settled: bool
    levels: tuple = ()


def startup(ramp: float, *, u_top: float = 1.0, yield_time: float = 0.0, options: dict | None = None,
            scene: str = SCENE, sets=()) -> Case:
    """Start-up of ``scene`` with u_L from 0 to ``u_top`` (m/s) in ``ramp`` (s), run to steady
    state under the interface law ``yield_time`` (s; 0 the limit) with the model ``options``
    (None: the defaults)."""
    s = [f"history.u_L=[[0,0],[{ramp!r},{u_top!r}]]"] + ([f"physics.yield_time={yield_time!r}"] if yield_time else [])
    sc = load_scene(scene, sets=s + list(sets))
    run = setup(sc, None, progress=False, figure=False)
    for k, v in (options or {}).items():
        if k not in ("constraint_time", "event_margin"):
            raise ValueError(f"unknown option {k!r} (constraint_time, event_margin)")
        setattr(run.eq, k, v)  # validated by the model
    w0 = time.perf_counter()
    r = run.run()
    wall = time.perf_counter() - w0
    M = float(r.dataset.M_s[-1])
    return Case(M, int(r.summary["steps"]), wall, r.status == "steady", (M,))


def _stairs(uL, N, ramp, yield_time, options, points) -> Case:
    w0 = time.perf_counter()
    res = run_staircase(material("glass"), uL_levels=uL, N_levels=N, points=points, ramp=ramp,
                        physics=Physics(yield_time=yield_time), model_options=options)
    wall = time.perf_counter() - w0
    return Case(res.levels[-1].M_s, sum(lev.steps for lev in res.levels), wall,
                all(lev.settled for lev in res.levels), tuple(lev.M_s for lev in res.levels))


def staircase(*, uL=(2.0, 0.25, 0.1), N: float = 1000.0, ramp: float = 10.0, yield_time: float = 0.0,
              options: dict | None = None, points: int = 24) -> Case:
    """A u_L staircase (m/s) of glass at the load N (Pa), ``ramp`` s between levels, each run
    to steady state; M_s of the last level, steps and wall time summed over the levels."""
    return _stairs(list(uL), [N] * len(uL), ramp, yield_time, options, points)


def load_drop(*, u_L: float = 2.0, N=(1000.0, 500.0), grow: float = 10.0, drop: float = 0.01,
              yield_time: float = 0.0, options: dict | None = None, points: int = 24) -> Case:
    """Glass at u_L (m/s): a layer grown at the load N[0] (Pa; u_L reached in ``grow`` s, then
    steady), then the load lowered to N[1] in ``drop`` s at constant u_L, to steady state."""
    return _stairs([u_L, u_L], list(N), [grow, drop], yield_time, options, points)


@dataclass
class Growth:
    """Early growth of a shear layer: records at ``t`` (s, from the start of the ramp) of the
    layer mass ``M_s`` (kg/m², seed included), the interface speed ``M_s_dot`` (kg m⁻² s⁻¹),
    the momentum diffusivity ``mu_eff`` (kg² m⁻⁴ s⁻¹, docs/model.md §8.6), the stress at the
    upper plate ``S`` (Pa) and the set of the interface law (``interface``: 1 yielding)."""

    t: np.ndarray
    M_s: np.ndarray
    M_s_dot: np.ndarray
    mu_eff: np.ndarray
    S: np.ndarray
    interface: np.ndarray

    def ratio(self) -> np.ndarray:
        """M_s / √(μ_eff t), the layer mass in units of the diffusive estimate (NaN at t = 0)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(self.t > 0, self.M_s / np.sqrt(self.mu_eff * self.t), np.nan)

    def exponent(self) -> np.ndarray:
        """d ln M_s / d ln t = t Ṁ_s / M_s (1/2 for growth like √t at constant μ_eff)."""
        return self.t * self.M_s_dot / self.M_s


def sudden_startup(*, ramp: float = 1e-5, u_top: float = 1.0, until: float = 1e-3, interval: float = 1e-5,
                   scene: str = SCENE, sets=()) -> Growth:
    """The first ``until`` s of a start-up of ``scene`` with u_L from 0 to ``u_top`` (m/s) in
    ``ramp`` (s), recorded every ``interval`` s, under the default interface law."""
    sc = load_scene(scene, sets=[f"history.u_L=[[0,0],[{ramp!r},{u_top!r}]]", f"run.until={until!r}",
                                 f"output.interval={interval!r}"] + list(sets))
    ds = setup(sc, None, progress=False, figure=False).run().dataset
    t = ds.time.values - ds.time.values[0]
    return Growth(t, ds.M_layer.values, ds.M_s_dot.values, ds.mu_eff.values, ds.S.values, ds.interface.values)
