"""The locked material below a shear layer, stored on a fine fixed grid of the mass coordinate.

Each bin keeps the solids fraction it is locked at, the kind of its yield friction (the
density law, or the critical state for redeposited material) and its history state. Every
change of the bins is journalled, so that stored records of the past can be evaluated
with the bins as they were then (:meth:`LockedLayer.as_of`).
"""

from __future__ import annotations

import numpy as np

from ..physics.params import Material, ParameterError
from ..physics.yield_law import KIND_CRITICAL, KIND_DENSITY

# bin states, as written to the output
STATE_SHEARING, STATE_PACKED, STATE_REDEPOSITED, STATE_COMPACTED = 0.0, 1.0, 2.0, 3.0

#: default number of bins of a locked layer (the one source of this default)
DEFAULT_BINS = 1000


class LockedLayer:
    """Density and state of the locked material on a fixed grid of the mass coordinate.

    Bin b covers m in [b, b+1)·M_T/nb. Only bins at or below the interface are locked;
    the values of bins above it are kept but unused.
    """

    def __init__(self, mat: Material, nu_bins: np.ndarray):
        self.mat = mat
        self.nu = np.asarray(nu_bins, float).copy()
        self.nb = self.nu.size
        self.dmb = mat.M_T / self.nb
        self.kind = np.full(self.nb, KIND_DENSITY)
        self.state = np.full(self.nb, STATE_PACKED)
        self.M_mark = 0.0  # interface position after the last accepted step
        # every change of the bins (redeposition, compaction) as (t, bins, old ν, old kind),
        # in the order made: the output re-evaluates the rates of stored states after the run
        # and needs the bins as the right-hand side saw them then (see ``as_of``)
        self.journal: list[tuple[float, np.ndarray, np.ndarray, np.ndarray]] = []

    @classmethod
    def preparation(cls, mat: Material, kind: str, *, nu1: float | None = None, profile=None,
                    bins: int = DEFAULT_BINS) -> "LockedLayer":
        """Uniform packing ν1 ("overconsolidated" or "loose") or a profile [[m/M_T, ν], …] ("profile")."""
        if kind in ("overconsolidated", "loose"):
            v = mat.nu1 if nu1 is None else float(nu1)
            if not 0 < v < mat.nu0:
                raise ParameterError(f"parameter 'initial.nu1' = {v!r} is outside the allowed range (0, nu0 = {mat.nu0})")
            nu = np.full(bins, v)
        elif kind == "profile":
            arr = np.asarray(profile, float)
            if arr.ndim != 2 or arr.shape[1] != 2 or arr.shape[0] < 1:
                raise ParameterError("parameter 'initial.profile' must be a list of [m/M_T, nu] pairs")
            if np.any(np.diff(arr[:, 0]) < 0) or np.any((arr[:, 0] < 0) | (arr[:, 0] > 1)):
                raise ParameterError("parameter 'initial.profile': m/M_T must increase within [0, 1]")
            if np.any((arr[:, 1] <= 0) | (arr[:, 1] >= mat.nu0)):
                raise ParameterError(f"parameter 'initial.profile': nu outside the allowed range (0, nu0 = {mat.nu0})")
            xb = (np.arange(bins) + 0.5) / bins
            nu = np.interp(xb, arr[:, 0], arr[:, 1])
        else:
            raise ParameterError(f"parameter 'initial.preparation' = {kind!r} is not one of "
                                 "'none', 'overconsolidated', 'loose', 'profile'")
        return cls(mat, nu)

    def height_below(self, M_s: float, nu: np.ndarray | None = None) -> float:
        """Height (m) of the locked material below the interface m = M_s (kg/m²); ``nu``: the
        bin densities of a snapshot instead of the current ones (bins with ν = 0 shear)."""
        nu = self.nu if nu is None else nu
        x = M_s / self.dmb
        b = min(int(x), self.nb - 1)
        frac = min(max(b + 1 - x, 0.0), 1.0)
        h = frac * self.dmb / (self.mat.rho_p * nu[b]) if nu[b] > 0 else 0.0
        if b + 1 < self.nb:
            h += float(np.sum(self.dmb / (self.mat.rho_p * nu[b + 1:])))
        return h

    def log_change(self, t: float, idx, nu_old: np.ndarray, kind_old: np.ndarray) -> None:
        """Journal a change of bins ``idx`` made after the step that ended at t (s); ``nu_old``,
        ``kind_old``: their values before it. Diagnostics only: the dynamics never read it."""
        idx = np.asarray(idx, dtype=np.int64)
        if idx.size:
            self.journal.append((float(t), idx, np.asarray(nu_old, float).copy(), np.asarray(kind_old, float).copy()))

    def as_of(self, times) -> list[tuple[np.ndarray, np.ndarray]]:
        """(ν, kind) of every bin as the right-hand side saw them at each of ``times`` (s).

        A change made after the step ending at t_c is seen by the rates only at t > t_c, so
        it is undone for every time t < t_c (and kept at t = t_c, where the next step starts).
        Stored states come from the steppers' dense output inside a step, before the bins
        were changed at its end; evaluating them with the bins of the end of the run would
        give them a yield strength they did not have (redeposited material is weaker)."""
        times = np.asarray(times, float)
        out: list = [None] * times.size
        nu = self.nu.copy()
        kind = self.kind.copy()
        j = len(self.journal) - 1
        for i in np.argsort(times, kind="stable")[::-1]:
            while j >= 0 and self.journal[j][0] > times[i]:
                _, idx, nu_o, kind_o = self.journal[j]
                nu[idx] = nu_o
                kind[idx] = kind_o
                j -= 1
            out[i] = (nu.copy(), kind.copy())
        return out

    def mass_locked(self, M_s: float, nu: np.ndarray | None = None) -> float:
        """Mass per unit area (kg/m²) of the locked material below the interface m = M_s,
        summed over the bins: a bin counts with its part below M_s, and only if it is
        locked in ``nu`` (a snapshot, ν = 0 where the material shears; default the current
        densities). Equals M_T − M_s unless the bins disagree with the interface."""
        nu = self.nu if nu is None else nu
        b = np.arange(self.nb)
        part = np.clip(b + 1.0 - M_s / self.dmb, 0.0, 1.0)
        return float(self.dmb * np.sum(part[nu > 0]))

    def snapshot(self, M_s: float):
        """(state, ν) per bin at this instant: shearing bins carry state 0 and ν = 0."""
        st = self.state.copy()
        nu = self.nu.copy()
        above = (np.arange(self.nb) + 1) * self.dmb <= M_s
        st[above] = STATE_SHEARING
        nu[above] = 0.0
        return st, nu

    @classmethod
    def from_record(cls, mat: Material, state: np.ndarray, nu: np.ndarray, nu_default: float) -> "LockedLayer":
        """The locked layer of a stored record (``bin_state``, ``bin_nu`` of a file): shearing
        bins (ν = 0 there) get ``nu_default`` until they lock again."""
        layer = cls(mat, np.where(nu > 0, nu, nu_default))
        layer.state = np.where(state > 0, state, layer.state)
        layer.kind = np.where(state == STATE_REDEPOSITED, KIND_CRITICAL, layer.kind)
        return layer
