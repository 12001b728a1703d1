r"""Start-up from rest of a locked sample: one scene per (packing, N, final u_L, ramp time).

The lower plate is ramped linearly from rest to u_L in the ramp time t_r and held; the run
goes on until the steady criterion holds. The settled shear layer records the start-up:
raising u_L fast makes the stress at the interface overshoot the yield line while the layer
grows, and material that yields stays in the layer, so the settled M_s depends on t_r
(docs/model.md §8.6). As t_r → ∞ it tends to the quasi-static state reached from rest
(:func:`quasi_static`, :mod:`transient.solve.partial`).

Each point is one scene (:func:`startup_scene`): a base scene with the overrides
``cell.N``, ``initial.preparation``, ``initial.nu1``, ``history.u_L`` and ``run.points``, run
by :func:`transient.experiments.run.run_scene` and summarised by :func:`settled`; a map is
the product of those axes (``protocols/startup_map.py``).
"""

from __future__ import annotations

import math
import time

from ..io.scene import Scene, load_scene
from ..physics.params import Material
from ..solve import partial

#: uniform solids fraction of the two packings of the map (the paper's ν1; a loose one)
PACKINGS = {"overconsolidated": 0.58, "loose": 0.49}

_BASE = """\
[material]
preset = "{preset}"

[cell]
mode = "load"
N = {N!r}

[initial]
state = "rest"
preparation = "{preparation}"
nu1 = {nu1!r}

[history]
u_L = [[0.0, 0.0], [{ramp!r}, {u_L!r}]]

[run]
until = "steady"
points = {points}

[output]
profiles = false
budgets = false
"""


def startup_scene(*, packing: str = "overconsolidated", N: float = 160.0, u_L: float = 1.0, ramp: float = 0.2,
                  points: int = 24, preset: str = "glass", nu1: float | None = None, sets=()) -> Scene:
    """The scene of one start-up: ``packing`` ("overconsolidated" or "loose", uniform ν1 of
    :data:`PACKINGS` unless ``nu1`` is given), load N (Pa), u_L (m/s) reached from rest in
    ``ramp`` (s), ``points`` cells in the shear layer; ``sets``: further scene overrides
    ("physics.yield_time=1e-4", …)."""
    if packing not in PACKINGS:
        raise ValueError(f"parameter 'packing' = {packing!r} is not one of {', '.join(PACKINGS)}")
    if not (ramp > 0 and math.isfinite(ramp)):
        raise ValueError(f"parameter 'ramp' = {ramp!r} s is outside the allowed range > 0")
    text = _BASE.format(preset=preset, N=float(N), preparation=packing,
                        nu1=float(PACKINGS[packing] if nu1 is None else nu1), ramp=float(ramp), u_L=float(u_L),
                        points=int(points))
    return load_scene(text=text, sets=list(sets))


def settled(res, mat: Material) -> dict:
    """Summary of a finished start-up run (``RunResult``): the settled M_s/M_T, Δ/d, H/d,
    S/N, the status, the time it settled (s), the steps and the run's wall time (s)."""
    last = res.dataset.isel(time=-1)
    return {"status": res.status, "M_s_over_M_T": float(last.M_s) / mat.M_T, "Delta_over_d": float(last.Delta) / mat.d,
            "H_over_d": float(last.H) / mat.d, "S_over_N": float(last.S) / float(last.N),
            "t_settled": float(last.time), "steps": int(res.summary.get("steps") or 0),
            "wall_s": float(res.summary.get("wall_time_s", math.nan))}


def run_point(scene: Scene) -> dict:
    """Run one start-up scene in memory and return :func:`settled` of it."""
    from .run import run_scene  # imported here: it pulls in py-pde and the PDE kernels

    t0 = time.perf_counter()
    res = run_scene(scene, None, progress=False, figure=False)
    row = settled(res, scene.material)
    row["wall_s"] = time.perf_counter() - t0
    return row


def quasi_static(mat: Material, packing: str, N: float, u_L: float, points: int = 24) -> dict:
    """The slow-ramp limit: the state reached from rest by raising u_L quasi-statically
    (:func:`transient.solve.partial.from_rest`). Overconsolidated: yield line (N + g M_s)
    tan φ_y. Loose: the loose material compacts until it reaches the critical state and
    only then joins the layer (docs/model.md §8.4), so its yield line is (N + g M_s) sin φ;
    the steady solver gets it as a packing with tan φ_y = sin φ (its H counts the locked
    material at ν1, not at the compacted density, and is not returned)."""
    if packing == "overconsolidated":
        m = mat
    else:
        m = mat.replace(phi_y=math.degrees(math.atan(mat.sin_phi)) * (1.0 + 1e-9))
    s = partial.from_rest(m, float(N), float(u_L), points=points)
    out = {"M_s_over_M_T": s.M_s / mat.M_T, "Delta_over_d": s.Delta / mat.d, "S_over_N": s.S / float(N)}
    if packing == "overconsolidated":
        out["H_over_d"] = s.H / mat.d
    return out
