"""Compiled evaluation of a driving history (piecewise-linear tables of [t, value]) for
compiled right-hand sides; :mod:`transient.physics.history` has the Python twins."""

from __future__ import annotations

import numba as nb
import numpy as np


@nb.njit(cache=True)
def value_at(t, tt, vv):
    """Right-continuous piecewise-linear interpolation (a jump [t0, a], [t0, b] gives b at t0)."""
    i = np.searchsorted(tt, t, side="right")
    if i == 0:
        return vv[0]
    if i >= tt.size:
        return vv[-1]
    dt = tt[i] - tt[i - 1]
    if dt <= 0.0:
        return vv[i]
    return vv[i - 1] + (vv[i] - vv[i - 1]) * (t - tt[i - 1]) / dt


@nb.njit(cache=True)
def slope_at(t, tt, vv):
    """Right-continuous slope of the piecewise-linear function, unit per second."""
    i = np.searchsorted(tt, t, side="right")
    if i == 0 or i >= tt.size:
        return 0.0
    dt = tt[i] - tt[i - 1]
    if dt <= 0.0:
        return 0.0
    return (vv[i] - vv[i - 1]) / dt
