"""Driving histories u_L(t) and N(t): piecewise-linear tables of [t, value] pairs, held after the last point."""

from __future__ import annotations

import bisect
from dataclasses import dataclass, field

import numpy as np

from .params import ParameterError


def _interval(t: float, tt, left: bool = False) -> int:
    # tt is a list of floats for History (bisect on a list is ~10× faster than searchsorted,
    # and the rates evaluate u_L and N at every call); an array works too
    return (bisect.bisect_left if left else bisect.bisect_right)(tt, t)


def value_py(t: float, tt: np.ndarray, vv: np.ndarray, left: bool = False) -> float:
    """Right-continuous piecewise-linear interpolation (a jump [t0, a], [t0, b] gives b at t0);
    the same arithmetic as the compiled ``history_jit.value_at``, so both give the same bits.
    ``left``: the left-continuous value instead (a at t0: the end of the interval before)."""
    i = _interval(t, tt, left)
    if i == 0:
        return float(vv[0])
    if i >= len(tt):
        return float(vv[-1])
    dt = tt[i] - tt[i - 1]
    if dt <= 0.0:
        return float(vv[i])
    return float(vv[i - 1] + (vv[i] - vv[i - 1]) * (t - tt[i - 1]) / dt)


def slope_py(t: float, tt: np.ndarray, vv: np.ndarray, left: bool = False) -> float:
    """Right-continuous slope of the piecewise-linear function, unit per second (``left``:
    left-continuous, the slope of the segment that ends at a kink t)."""
    i = _interval(t, tt, left)
    if i == 0 or i >= len(tt):
        return 0.0
    dt = tt[i] - tt[i - 1]
    if dt <= 0.0:
        return 0.0
    return float((vv[i] - vv[i - 1]) / dt)


@dataclass(frozen=True)
class History:
    """A piecewise-linear function of time (t in s), constant before the first and after the last point.

    ``name`` and ``unit`` only serve error messages and output metadata.
    """

    t: np.ndarray
    v: np.ndarray
    name: str = "value"
    unit: str = ""
    # the same tables as Python floats, for the interpolation (the same bits, less overhead)
    _tl: list = field(init=False, repr=False, compare=False)
    _vl: list = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "_tl", np.asarray(self.t, float).tolist())
        object.__setattr__(self, "_vl", np.asarray(self.v, float).tolist())

    @classmethod
    def from_table(cls, table, name: str, unit: str, *, minimum: float | None = None,
                   strict: bool = False) -> "History":
        """Build from a number (constant) or a list of [t, value] pairs; validate order and range."""
        if isinstance(table, (int, float)):
            table = [[0.0, float(table)]]
        try:
            arr = np.asarray(table, dtype=float)
        except (TypeError, ValueError):
            raise ParameterError(f"history '{name}' must be a number or a list of [t, value] pairs") from None
        if arr.ndim != 2 or arr.shape[1] != 2 or arr.shape[0] < 1:
            raise ParameterError(f"history '{name}' must be a list of [t, value] pairs, got shape {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise ParameterError(f"history '{name}' contains a non-finite number")
        if np.any(np.diff(arr[:, 0]) < 0):
            raise ParameterError(f"history '{name}': times must not decrease")
        if minimum is not None:
            bad = arr[:, 1] <= minimum if strict else arr[:, 1] < minimum
            if np.any(bad):
                op = ">" if strict else ">="
                raise ParameterError(
                    f"history '{name}' value {arr[bad, 1][0]!r} {unit} is outside the allowed range {op} {minimum}"
                )
        return cls(arr[:, 0].copy(), arr[:, 1].copy(), name, unit)

    def __call__(self, t: float, left: bool = False) -> float:
        """The value at t (s); right-continuous, or left-continuous with ``left`` (at a kink
        or jump: the end of the segment before it, as an integrator bounded there sees it)."""
        return value_py(float(t), self._tl, self._vl, left)

    def slope(self, t: float, left: bool = False) -> float:
        """dv/dt on the segment containing t (right-continuous; ``left``: the segment that
        ends at t), unit per second."""
        return slope_py(float(t), self._tl, self._vl, left)

    def kinks(self) -> np.ndarray:
        """Times at which the slope changes (where an integrator must restart to keep its order)."""
        return np.unique(self.t)

    def table(self) -> list[list[float]]:
        return [[float(a), float(b)] for a, b in zip(self.t, self.v)]
