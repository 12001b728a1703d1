"""transient: time-dependent simulation of sheared granular layers (Johnson & Jackson 1987).

SI units at every interface; angles in degrees. The Python API for notebooks::

    import transient
    scene = transient.load_scene("protocols/scenes/partial_glass.toml", sets=["run.points=24"])
    res = transient.run(scene)               # in memory; transient.run(scene, "out.nc") writes a file
    ds = res.dataset                         # xarray Dataset: series against time, profiles against (time, cell)
    ds.S.plot(); ds.u.isel(time=-1).plot(y="y")
    st = transient.steady(transient.material("glass"), u_L=1.2, N=1000.0)   # the steady state

``transient.open_dataset(path)`` reads a run file with time in seconds. The py-pde solvers
of the package (``"transient-bdf"``, ``"transient-radau"``, ``"transient-cvode"``) are
registered with py-pde as soon as both packages are imported, in either order; they
integrate any deterministic real py-pde PDE, not only this package's models
(:mod:`transient.solve.steppers`).

Layers of the package (a module imports only from its own folder or a lower one):
``physics`` < ``discrete`` < ``models`` < ``solve`` < ``io`` < ``experiments`` < ``cli``.
"""

import hashlib as _hashlib
import importlib.abc as _abc
import os as _os
import sys as _sys
from pathlib import Path as _Path

__version__ = "0.2.0"


def _numba_cache_dir() -> None:
    # numba invalidates a cached function only when its own file changes, not when a
    # function it calls (in another module) does; keying the cache directory on the source
    # of all compiled modules keeps stale machine code from ever being loaded.
    if "NUMBA_CACHE_DIR" in _os.environ:
        return
    here = _Path(__file__).resolve().parent
    h = _hashlib.sha1()
    for path in sorted(here.rglob("*.py")):
        h.update(str(path.relative_to(here)).encode())
        h.update(path.read_bytes())
    base = _Path(_os.environ.get("XDG_CACHE_HOME", _Path.home() / ".cache")) / "transient-numba"
    path = base / h.hexdigest()[:16]
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError:
        return
    _os.environ["NUMBA_CACHE_DIR"] = str(path)
    if "numba" in _sys.modules:
        try:
            import numba.core.config as _cfg

            _cfg.CACHE_DIR = str(path)
        except Exception:  # pragma: no cover
            pass


_numba_cache_dir()


# --- registration of the solvers with py-pde, without importing py-pde for commands that
# do not need it (``steady --json`` then starts in a fraction of a second)
def _register_solvers() -> None:
    from .solve import steppers  # noqa: F401  (defining the classes registers them)


class _AfterPde(_abc.MetaPathFinder):
    """Registers the solvers right after ``pde`` has been imported by anyone."""

    def find_spec(self, name, path=None, target=None):
        if name != "pde":
            return None
        _sys.meta_path.remove(self)
        import importlib.util

        spec = importlib.util.find_spec("pde")
        if spec is None or spec.loader is None:  # pragma: no cover
            return spec
        loader = spec.loader
        exec_module = loader.exec_module

        def exec_and_register(module):
            exec_module(module)
            _register_solvers()

        loader.exec_module = exec_and_register
        return spec


if "pde" in _sys.modules:
    _register_solvers()
else:
    _sys.meta_path.insert(0, _AfterPde())


# --- the public API, imported on first use
_API = {
    "load_scene": ("io.scene", "load_scene"),
    "Scene": ("io.scene", "Scene"),
    "setup": ("experiments.run", "setup"),
    "run_scene": ("experiments.run", "run_scene"),
    "open_dataset": ("io.netcdf", "open_dataset"),
    "material": ("physics.params", "material"),
    "Material": ("physics.params", "Material"),
    "Physics": ("physics.switches", "Physics"),
    "ParameterError": ("physics.params", "ParameterError"),
    "steady": ("api", "steady"),
    "run": ("api", "run"),
}


def __getattr__(name):
    if name in _API:
        import importlib

        mod, attr = _API[name]
        value = getattr(importlib.import_module(f".{mod}", __name__), attr)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'transient' has no attribute {name!r}")


def __dir__():
    return sorted(list(globals()) + list(_API))
