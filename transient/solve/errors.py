"""Errors of the solvers that callers catch (kept apart so that catching them is cheap)."""


class NoSolution(RuntimeError):
    """The requested steady state does not exist or could not be found; the message says why."""
