"""``python -m transient``: the command line (:mod:`transient.cli`).

Signals that arrive while the interpreter is still importing the package are only
recorded here, so that they cannot surface as a traceback from inside an import; the
command line then honours them (a run stops at its first step and writes its file).
"""

import signal as _signal

_early: list[int] = []


def _record(signum, frame):
    _early.append(signum)


_old = {}
for _name in ("SIGINT", "SIGTERM", "SIGHUP"):
    _sig = getattr(_signal, _name, None)
    if _sig is not None:
        _old[_sig] = _signal.signal(_sig, _record)

from .cli import main  # noqa: E402

raise SystemExit(main(early_signals=_early, restore=_old))
