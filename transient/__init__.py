"""transient: time-dependent simulation of sheared granular layers (Johnson & Jackson 1987).

SI units at every interface; angles in degrees.
"""

import hashlib as _hashlib
import os as _os
from pathlib import Path as _Path

__version__ = "0.1.0"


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
    try:
        import numba.core.config as _cfg

        _cfg.CACHE_DIR = str(path)
    except Exception:  # pragma: no cover - numba missing is reported at import of the solvers
        pass


_numba_cache_dir()
