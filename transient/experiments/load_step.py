"""A sudden load step on a steadily sheared layer, with and without vertical inertia
(used by ``protocols/load_step.py``; docs/model.md §12).

:func:`run_load_step` runs one such scene from the steady state at (u_L, N0): the load jumps
to N1 at t_step and is held. :func:`acoustic_time` is the one-way travel time
∫dy/c of compression waves through a recorded state, c = √((∂σ/∂ν)/ρ_p) at fixed T, and
:func:`ringing_period` the period of the plate's oscillation from the zero crossings of its
velocity, and :func:`steady_acoustic_time` the travel time of the steady state at a load.
"""

from __future__ import annotations

import json
import math
import time

import numpy as np

from ..discrete.normal_stress import dsigma_dnu
from ..discrete.parameters import param_vector
from ..io.scene import load_scene
from ..solve import steady
from .run import run_scene


def load_step_sets(*, inertia: bool, plate_mass: float = 0.0, preset: str = "glass", u_L: float = 1.2,
                   N0: float = 1000.0, N1: float = 1e4, t_step: float = 2e-3, t_end: float = 0.3,
                   points: int = 32, interval: float = 5e-5, solver: str = "bdf", rtol: float = 1e-6) -> list[str]:
    """The scene overrides (``SECTION.NAME=VALUE``) of a load step: the steady state at u_L
    (m/s) and N0 (Pa) at t = 0, N jumps to N1 (Pa) at t_step (s), run to t_end (s) with
    records every ``interval`` s (profiles off, budgets on); plate_mass in kg/m² (its
    weight adds to N0 and N1 on the sample)."""
    N = [[0.0, N0], [t_step, N0], [t_step, N1]]
    return [f'material.preset="{preset}"', f"cell.N={N0!r}", 'initial.state="steady"', f"history.u_L={u_L!r}",
            f"history.N={N}", f"run.until={t_end!r}", f"run.points={points}", f'run.solver="{solver}"',
            f"run.rtol={rtol!r}", f"output.interval={interval!r}", "output.profiles=false",
            f"physics.vertical_inertia={'true' if inertia else 'false'}"] + (
        [f"cell.plate_mass={plate_mass!r}"] if plate_mass else [])


def run_load_step(**kw) -> dict:
    """Run :func:`load_step_sets` (same keywords) in memory; returns the scene, the dataset
    (time in s), the status, the stepper's statistics and the wall time of the whole run (s)."""
    sc = load_scene(sets=load_step_sets(**kw))
    w0 = time.perf_counter()
    res = run_scene(sc, None, progress=False, figure=False)
    wall = time.perf_counter() - w0
    return {"scene": sc, "dataset": res.dataset, "status": res.status, "wall_s": wall,
            "stats": json.loads(res.dataset.attrs.get("solver_stats", "{}"))}


def acoustic_time(scene, nu, T, h) -> float:
    """One-way travel time (s) of a small compression wave across cells of solids fraction
    nu, temperature T (m²/s²) and thickness h (m): Σ h_j/c_j, c = √((∂(p_c + N_f)/∂ν)|_T/ρ_p)."""
    P = param_vector(scene.material, scene.physics)
    c = np.sqrt(np.array([dsigma_dnu(float(n), float(t), P) for n, t in zip(nu, T)]) / scene.material.rho_p)
    return float(np.sum(np.asarray(h) / c))


def steady_acoustic_time(scene, u_L: float, N: float) -> tuple[float, float]:
    """(∫dy/c in s, H in m) of the steady state at u_L (m/s) under the normal stress N (Pa)
    on the sample, on the scene's grid and with its physics (:func:`acoustic_time`)."""
    K = int(scene.data["run"]["points"])
    mat = scene.material
    st = steady.solve_layer(mat, u_L, M=mat.M_T, N=N, points=K, physics=scene.physics)
    return acoustic_time(scene, st.nu, st.T, mat.M_T / K / (mat.rho_p * np.asarray(st.nu))), st.H


def ringing_period(t, V, t_from: float) -> tuple[float, int]:
    """(period in s, number of zero crossings) of an oscillating plate velocity V(t) after
    t_from: twice the mean spacing of its zero crossings (linear interpolation); (nan, n)
    with fewer than three crossings."""
    t = np.asarray(t, float)
    V = np.asarray(V, float)
    m = t > t_from
    t, V = t[m], V[m]
    i = np.nonzero(np.sign(V[1:]) != np.sign(V[:-1]))[0]
    zc = t[i] - V[i] * (t[i + 1] - t[i]) / (V[i + 1] - V[i])
    if zc.size < 3:
        return math.nan, int(zc.size)
    return 2.0 * float(np.mean(np.diff(zc))), int(zc.size)
