"""py-pde trackers of a run: recording, the steady-state test, progress.

All three fire on the same grid of record times t_k = k Δt (Δt the output interval; the
times are the doubles nearest to the decimal products, so ``ds.sel(time=0.5)`` finds the
record of t = 0.5 s). Recording only stores the state: the output variables are computed
later, all at once (see :meth:`ShearModel.records`), so that a long run does not spend its
time in the trackers. The steady test evaluates the model only once the driving has
stopped changing, and only when the run is to stop at steady state.
"""

from __future__ import annotations

import math
import sys
import time
from decimal import Decimal

import numpy as np
from pde.trackers.base import FinishedSimulation, TrackerBase
from pde.trackers.interrupts import InterruptsBase

from . import stop


class RecordTimes(InterruptsBase):
    """Interrupts at t_k = k Δt (s): exact decimal multiples of the output interval Δt."""

    def __init__(self, dt: float):
        if not dt > 0:
            raise ValueError(f"record interval {dt!r} s must be > 0")
        self.dt = float(dt)
        self._d = Decimal(repr(self.dt))
        self._k = 0

    def copy(self):
        return RecordTimes(self.dt)

    def time(self, k: int) -> float:
        """The k-th record time (s)."""
        return float(Decimal(k) * self._d)

    def initialize(self, t: float) -> float:
        self._k = math.ceil(t / self.dt - 1e-9)
        return self.time(self._k)

    def next(self, t: float) -> float:
        self._k = max(self._k + 1, math.floor(t / self.dt + 1e-9) + 1)
        return self.time(self._k)


class RecordTracker(TrackerBase):
    """Stores (t, fields, extra unknowns, the model's snapshot) at every record time and
    hands the records to ``on_records`` (a checkpoint writer) every ``checkpoint`` seconds
    of wall time. Also ends the run when a stop was requested (a signal, the wall-time
    limit) under a solver whose stepper does not check for it (py-pde's explicit ones)."""

    def __init__(self, eq, interval: float, *, on_records=None, checkpoint: float = 30.0):
        super().__init__(interrupts=RecordTimes(interval))
        self.eq = eq
        self.times: list[float] = []
        self.states: list[np.ndarray] = []
        self.extras: list[np.ndarray] = []
        self.snapshots: list = []
        self.on_records = on_records
        self.checkpoint = float(checkpoint)
        self._last_flush = time.monotonic()
        self.flushed = 0  # records already handed to on_records
        self.wall = 0.0  # s spent in this tracker

    def add(self, t: float, data: np.ndarray) -> None:
        """Store a record of the state ``data`` (2, K) at t (s), with the model's extras."""
        self.times.append(float(t))
        self.states.append(np.array(data, copy=True))
        self.extras.append(np.array(self.eq.get_extra(), copy=True))
        self.snapshots.append(self.eq.snapshot())

    def handle(self, field, t: float) -> None:
        w0 = time.perf_counter()
        if not self.times or t > self.times[-1]:
            self.add(t, field.data)
        self.wall += time.perf_counter() - w0
        if self.on_records is not None and time.monotonic() - self._last_flush >= self.checkpoint:
            self.flush()  # output, timed by on_records itself
        stop.check(t)

    def flush(self) -> None:
        """Hand the records not yet handed on to ``on_records(start, stop)``."""
        if self.on_records is not None and self.flushed < len(self.times):
            self.on_records(self.flushed, len(self.times))
            self.flushed = len(self.times)
        self._last_flush = time.monotonic()


class SteadyStateTracker(TrackerBase):
    """Ends the run when the model's steady quantities (:meth:`ShearModel.steady_quantities`:
    S or N, H, both slips, the PT energy, and M_s with a locked layer) have each changed by
    less than ``tol`` relative over the last ``window`` seconds. Checked at the record
    times, and only after the last kink of the driving: a driving that still changes
    cannot be steady, and no evaluation is spent before then."""

    def __init__(self, eq, interval: float, *, window: float, tol: float, active: bool = True):
        super().__init__(interrupts=RecordTimes(interval))
        self.eq = eq
        self.window = window
        self.tol = tol
        self.active = active
        self.hist: list[tuple[float, np.ndarray]] = []
        self.settled_at: float | None = None
        self.distance = math.inf  # largest relative change over the window / tol
        self.evaluations = 0
        self.wall = 0.0

    def handle(self, field, t: float) -> None:
        if not self.active or t < self.eq.driving_ends:
            return
        w0 = time.perf_counter()
        ev = self.eq.evaluate(field.data, t)
        self.evaluations += 1
        q, scale = self.eq.steady_quantities(ev, t)
        self.hist.append((t, q))
        old = [h for h in self.hist if h[0] <= t - self.window]
        if old:
            t_old = old[-1][0]
            self.hist = [h for h in self.hist if h[0] >= t_old]
            recent = np.array([h[1] for h in self.hist])
            change = np.max(np.abs(recent - q), axis=0) / scale
            self.distance = float(np.max(change) / self.tol)
            if np.all(change < self.tol):
                self.settled_at = t
                self.wall += time.perf_counter() - w0
                raise FinishedSimulation(f"steady state at t = {t:.6g} s")
        self.wall += time.perf_counter() - w0


class ProgressTracker(TrackerBase):
    """A progress line on stderr that means something for a run to steady state: simulated
    time against the end of the driving (or against ``until``), then the distance of the
    steady criterion ("settling: change 3.2e+02 × tol"), and at the end how the run ended."""

    def __init__(self, eq, interval: float, *, t_end: float, steady: SteadyStateTracker | None,
                 stream=None, min_wall: float = 0.2):
        super().__init__(interrupts=RecordTimes(interval))
        self.eq = eq
        self.t_end = t_end
        self.steady = steady
        self.stream = stream or sys.stderr
        self.min_wall = min_wall
        self._last = -math.inf
        self._t0 = time.monotonic()
        self._width = 0
        self._shown_phase = ""
        self.wall = 0.0

    def _line(self, t: float) -> str:
        el = time.monotonic() - self._t0
        if self._phase(t) == "settling":
            return f"t = {t:.4g} s  settling: largest change over the window {self.steady.distance:.2g} × tol  [{el:.0f} s]"
        goal = self.eq.driving_ends if (self.steady is not None and self.steady.active) else self.t_end
        goal = goal if goal > 0 else self.t_end
        frac = min(t / goal, 1.0) if goal > 0 and math.isfinite(goal) else 0.0
        bar = "#" * int(20 * frac)
        what = "driving" if self.steady is not None and self.steady.active else "until"
        return f"t = {t:.4g} s [{bar:<20s}] {100 * frac:3.0f} % of the {what} ({goal:.4g} s)  [{el:.0f} s]"

    def _show(self, text: str) -> None:
        pad = max(self._width - len(text), 0)
        self.stream.write("\r" + text + " " * pad)
        self.stream.flush()
        self._width = len(text)

    def _phase(self, t: float) -> str:
        if self.steady is None or not self.steady.active:
            return "until"
        if t >= self.eq.driving_ends and math.isfinite(self.steady.distance):
            return "settling"
        return "driving"

    def handle(self, field, t: float) -> None:
        w0 = time.perf_counter()
        now = time.monotonic()
        phase = self._phase(t)
        # at most one line per min_wall, but every change of phase is shown at once
        if now - self._last >= self.min_wall or phase != self._shown_phase:
            self._last = now
            self._shown_phase = phase
            self._show(self._line(t))
        self.wall += time.perf_counter() - w0

    def close(self, message: str) -> None:
        """Replace the progress line by the final message."""
        self._show(message)
        self.stream.write("\n")
        self.stream.flush()
