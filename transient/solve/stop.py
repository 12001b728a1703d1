"""Stopping a run cleanly: a stop request that signal handlers set and the steppers read.

A signal handler must not raise: a KeyboardInterrupt raised wherever SIGINT happens to
land (inside numba's loading of a cached function, inside scipy, inside the netCDF
writer) can surface as a different exception or leave half-written state. The handlers
installed by :func:`handling_signals` therefore only *request* a stop; the steppers check
the request after every accepted step, the trackers at every record, and the run then ends
with the state it has reached, writes its file and reports how it stopped.

A wall-time limit is the same kind of request: :func:`set_deadline`.
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
import time

_SIGNALS = {"SIGINT": 130, "SIGTERM": 143, "SIGHUP": 129}


_STOP_TYPE = []


def _stop_type():
    # defined on first use, so that importing this module does not import py-pde (a command
    # that fails on bad input must answer at once)
    if not _STOP_TYPE:
        from pde.trackers.base import FinishedSimulation

        class StopRequested(FinishedSimulation):
            """Raised by a stepper or tracker to end a run early on request (a signal or a
            wall-time limit); py-pde's controller ends the run as finished by a tracker."""

        _STOP_TYPE.append(StopRequested)
    return _STOP_TYPE[0]


def __getattr__(name):
    if name == "StopRequested":
        return _stop_type()
    raise AttributeError(name)


class _Request:
    def __init__(self):
        self.reason: str | None = None
        self.deadline = float("inf")
        self.count = 0
        self.depth = 0  # nesting of handling_signals blocks

    def clear(self) -> None:
        self.reason = None
        self.deadline = float("inf")
        self.count = 0


_REQ = _Request()


def signal_name(signum: int) -> str:
    """SIGINT, SIGTERM, … for a signal number."""
    return signal.Signals(signum).name


def request(reason: str) -> None:
    """Ask the running integration to stop at its next accepted step (``reason`` is reported)."""
    _REQ.count += 1
    if _REQ.reason is None:
        _REQ.reason = reason


def requested() -> str | None:
    """The reason of a pending stop request (a signal name or "wall-time limit"), or None."""
    if _REQ.reason is None and time.monotonic() > _REQ.deadline:
        _REQ.reason = "wall-time limit"
    return _REQ.reason


def set_deadline(seconds: float) -> None:
    """Request a stop once ``seconds`` of wall time have passed from now (inf: none)."""
    _REQ.deadline = time.monotonic() + seconds if seconds != float("inf") else float("inf")


def clear() -> None:
    """Forget any stop request and deadline (at the start of a run)."""
    _REQ.clear()


def check(t: float | None = None) -> None:
    """Raise :class:`StopRequested` if a stop has been requested."""
    reason = requested()
    if reason is not None:
        where = f" at t = {t:.6g} s" if t is not None else ""
        raise _stop_type()(f"stopped by {reason}{where}")


def exit_code(reason: str | None) -> int:
    """Process exit status for a run stopped for ``reason``: 128 + the signal number for a
    signal (130 SIGINT, 143 SIGTERM, 129 SIGHUP), 124 for the wall-time limit, else 0."""
    if reason is None:
        return 0
    if reason in _SIGNALS:
        return _SIGNALS[reason]
    return 124 if reason == "wall-time limit" else 1


@contextlib.contextmanager
def handling_signals(announce=None):
    """Within the block, SIGINT, SIGTERM and SIGHUP request a stop instead of raising.

    ``announce(message)`` is called on the first signal (e.g. to print that the run is
    stopping and writing what it computed) and again on later ones. Leaving the outermost
    block forgets the request and any deadline. Outside the main thread signals cannot be
    handled; the block then changes nothing.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    if _REQ.depth == 0:
        clear()  # the outermost block starts a fresh run; nested blocks keep a pending request
    _REQ.depth += 1
    old = {}

    def handler(signum, frame):
        name = signal.Signals(signum).name
        first = _REQ.reason is None
        request(name)
        if announce is not None:
            if first:
                announce(f"{name}: stopping at the next step and writing what was computed")
            else:
                announce(f"{name}: already stopping; the file is being written, nothing is lost")

    for name in _SIGNALS:
        sig = getattr(signal, name, None)
        if sig is None:  # pragma: no cover - SIGHUP does not exist on Windows
            continue
        old[sig] = signal.signal(sig, handler)
    try:
        yield
    finally:
        _REQ.depth -= 1
        for sig, h in old.items():
            signal.signal(sig, h)
        if _REQ.depth == 0:
            # the run has read its stop reason inside the block; a request or deadline left
            # standing would stop the next integration of this process at its first step
            clear()


def is_interrupt(err: BaseException) -> bool:
    """True for a KeyboardInterrupt, also one that numba or another C extension re-raised as
    a SystemError ("returned a result with an exception set") with the interrupt as its cause."""
    seen = 0
    while err is not None and seen < 10:
        if isinstance(err, KeyboardInterrupt):
            return True
        err = err.__cause__ or err.__context__
        seen += 1
    return False


def announce_stderr(message: str) -> None:
    """Print a stop message on its own line of stderr (safe inside a signal handler)."""
    try:
        sys.stderr.write("\n" + message + "\n")
        sys.stderr.flush()
    except Exception:  # pragma: no cover - a closed stderr must not break the stop
        pass
