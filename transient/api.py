"""The short Python API (``transient.run``, ``transient.steady``): the top layer, for notebooks."""

from __future__ import annotations

from .experiments.run import RunResult, setup
from .io.scene import Scene, load_scene
from .physics.params import Material
from .solve import steady as _steady


def run(scene: Scene | str | None = None, out=None, *, sets=(), progress: bool = False, figure: bool = False,
        restart=None) -> RunResult:
    """Run a scene (a :class:`Scene`, a path to a scene file, or None for the default scene)
    and return its :class:`RunResult`; ``res.dataset`` is an xarray Dataset (time in s).
    ``out``: a ``.nc`` path to write (None: keep the result in memory)."""
    if restart is not None:
        return setup(None, out, restart=restart, sets=list(sets), progress=progress, figure=figure).run()
    if not isinstance(scene, Scene):
        scene = load_scene(scene, sets=list(sets))
    elif sets:
        scene = load_scene(text=scene.text, sets=list(scene.overrides) + list(sets))
    return setup(scene, out, progress=progress, figure=figure).run()


def steady(mat: Material, u_L: float, *, N: float | None = None, H: float | None = None,
           nu_mean: float | None = None, points: int = 41):
    """Steady complete shearing (m/s, Pa, m): one of N (constant load), H or ν̄ (constant
    volume); returns a :class:`~transient.solve.steady.SteadyResult`."""
    return _steady.solve_complete(mat, u_L, N=N, H=H, nu_mean=nu_mean, points=points)
