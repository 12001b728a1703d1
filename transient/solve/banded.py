"""Banded (and dense) LAPACK linear algebra for the Newton iterations of the implicit steppers.

The unknowns of a model are stored field by field (u of every cell, then ln T of every
cell, then the extra unknowns), which makes a nearest-neighbour Jacobian a matrix of
bandwidth K. Interleaved cell by cell (u_0, ln T_0, u_1, ln T_1, …) the same matrix is
banded with a bandwidth of a few entries, and LAPACK's banded LU (``dgbtrf``/``dgbtrs``,
through scipy.linalg.lapack) factors and solves it in O(n) at a fixed cost of microseconds.

Why: scipy's BDF with a sparse Jacobian factors ``I − cJ`` with SuperLU and builds that
matrix with scipy.sparse arithmetic on every refactorisation. On the default start-up
(128 unknowns) a SuperLU solve cost 39 µs and a factorisation with its sparse arithmetic
≈ 0.4 ms, about a third of the stepping. :func:`banded_bdf` swaps the BDF object's matrix
hooks (``J``, ``I``, ``lu``, ``solve_lu``: the attributes scipy's BDF uses for exactly
this) for the banded ones; the integration formulas, error control and step selection
stay scipy's.

:func:`dense_bdf` does the same for a dense Jacobian (a locked layer, constant volume):
it calls LAPACK's ``dgetrf``/``dgetrs`` directly, the routines scipy's ``lu_factor`` and
``lu_solve`` call, without their array checks and batching wrappers (a 49×49 solve, a
locked layer of 24 cells, costs 2.7 µs through LAPACK and 17 µs through ``lu_solve``,
``protocols/bench_lu.py``; the 160 Pa staircase makes 6,093). The factors and solutions are
the same to the last bit.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import lapack

__all__ = ["interleaving", "half_bandwidths", "BandPlan", "band_plan", "banded_bdf", "dense_bdf", "MAX_BAND"]

#: largest half-bandwidth (interleaved) for which the banded LU is used; wider patterns
#: (a locked layer's extra unknowns couple to every cell) stay with SuperLU
MAX_BAND = 12


def interleaving(nfields: int, ncells: int, n_extra: int) -> tuple[np.ndarray, np.ndarray]:
    """(perm, inv) of the interleaved order: ``y_interleaved = y[perm]``, ``y = y_interleaved[inv]``.

    nfields: fields stored field by field on ncells cells (including per-cell blocks of
    extra unknowns); n_extra: the remaining unknowns, kept last."""
    nf, nc = nfields, ncells
    perm = np.concatenate([np.arange(nf * nc).reshape(nf, nc).T.ravel(),
                           nf * nc + np.arange(n_extra)]).astype(np.intp)
    inv = np.empty_like(perm)
    inv[perm] = np.arange(perm.size)
    return perm, inv


class BandPlan:
    """Band storage of ``I − cJ`` in the interleaved order, for one sparsity pattern.

    ``matrix(J, c)`` returns the LAPACK band array (``(2·kl + ku + 1, n)``, A[i, j] at
    ``[kl + ku + i − j, j]``); the positions of J's stored entries are computed once per
    CSC structure and reused while the Jacobian keeps it."""

    def __init__(self, perm: np.ndarray, inv: np.ndarray, kl: int, ku: int):
        self.perm, self.inv, self.kl, self.ku = perm, inv, int(kl), int(ku)
        self.n = perm.size
        self.ldab = 2 * self.kl + self.ku + 1
        self._struct = None  # (indices, indptr, flat positions)
        self._diag = (self.kl + self.ku) * self.n + np.arange(self.n)

    def _positions(self, J) -> np.ndarray:
        s = self._struct
        if s is not None and (s[0] is J.indices or np.array_equal(s[0], J.indices)) and \
                (s[1] is J.indptr or np.array_equal(s[1], J.indptr)):
            return s[2]
        cols = np.repeat(np.arange(self.n), np.diff(J.indptr))
        i, j = self.inv[J.indices], self.inv[cols]
        d = self.kl + self.ku + i - j
        if np.any(d < self.ku) or np.any(d >= self.ldab):
            raise ValueError("the Jacobian has entries outside the band of its sparsity pattern")
        pos = d * self.n + j
        self._struct = (J.indices, J.indptr, pos)
        return pos

    def matrix(self, J, c: float) -> np.ndarray:
        """The band array of I − cJ (J: scipy.sparse CSC in field order)."""
        ab = np.zeros(self.ldab * self.n)
        ab[self._positions(J)] = -c * J.data
        ab[self._diag] += 1.0
        return ab.reshape(self.ldab, self.n)


def band_plan(sparsity, nfields: int, ncells: int, n_extra: int, max_band: int = MAX_BAND) -> BandPlan | None:
    """The :class:`BandPlan` of a structural pattern (field order), or None when the
    interleaved pattern is wider than ``max_band`` on either side or not known."""
    import scipy.sparse as sp

    if sparsity is None:
        return None
    perm, inv = interleaving(nfields, ncells, n_extra)
    if sp.coo_matrix(sparsity).shape != (perm.size, perm.size):
        return None
    kl, ku = half_bandwidths(sparsity, inv)
    if kl > max_band or ku > max_band:
        return None
    return BandPlan(perm, inv, kl, ku)


def half_bandwidths(sparsity, inv: np.ndarray) -> tuple[int, int]:
    """(kl, ku): how far below and above the diagonal the structural pattern ``sparsity``
    (field order) reaches once reordered by ``inv`` (entry (r, c) moves to (inv[r], inv[c]))."""
    import scipy.sparse as sp

    P = sp.coo_matrix(sparsity)
    i, j = inv[P.row], inv[P.col]
    return int(max(np.max(i - j, initial=0), 0)), int(max(np.max(j - i, initial=0), 0))


class _Scaled:
    __slots__ = ("J", "c")

    def __init__(self, J, c):
        self.J, self.c = J, c


class _Jacobian:
    """J as scipy's BDF holds it: ``c * J`` only records c (the matrix is built in ``I − cJ``)."""

    __slots__ = ("J",)

    def __init__(self, J):
        self.J = J

    def __rmul__(self, c):
        return _Scaled(self.J, c)


class _Identity:
    """I as scipy's BDF holds it: ``I − cJ`` hands the recorded c and J to ``lu``."""

    __slots__ = ()

    def __sub__(self, s: _Scaled):
        return s


def banded_bdf(ode, plan: BandPlan, jac) -> None:
    """Make the scipy BDF object ``ode`` factor and solve its Newton matrix I − cJ with
    LAPACK's banded LU in the order of ``plan``; ``jac(t, y)``: the sparse Jacobian (field
    order, within the plan's band). A matrix LAPACK finds singular is handed to SuperLU,
    so that such a step fails as it did before."""
    import scipy.sparse as sp
    from scipy.sparse.linalg import splu

    kl, ku, perm, inv = plan.kl, plan.ku, plan.perm, plan.inv

    def lu(s: _Scaled):
        ode.nlu += 1
        ab = plan.matrix(s.J, s.c)
        lu_, piv, info = lapack.dgbtrf(ab, kl, ku, overwrite_ab=1)
        if info != 0:
            return splu(sp.eye(plan.n, format="csc") - s.c * sp.csc_matrix(s.J))
        return lu_, piv

    def solve_lu(LU, b):
        if not isinstance(LU, tuple):
            return LU.solve(b)
        x, info = lapack.dgbtrs(LU[0], kl, ku, b[perm], LU[1])
        return x[inv]

    ode.J = _Jacobian(ode.J)
    ode.jac = lambda t, y: _Jacobian(jac(t, y))
    ode.I = _Identity()
    ode.lu, ode.solve_lu = lu, solve_lu
    ode.LU = None


def dense_bdf(ode) -> None:
    """Make the scipy BDF object ``ode``, whose Jacobian is a dense array, factor and solve
    its Newton matrix through LAPACK's ``dgetrf``/``dgetrs`` directly. Anything the direct
    calls do not cover the way scipy does (a non-finite matrix or right-hand side, a
    singular matrix) goes to scipy's ``lu_factor``/``lu_solve``, so that such a step raises,
    warns or fails exactly as before."""
    from scipy.linalg import lu_factor, lu_solve

    getrf, getrs = lapack.dgetrf, lapack.dgetrs
    isfinite = np.isfinite

    def lu(A):
        ode.nlu += 1
        if A.dtype == np.float64 and isfinite(A).all():
            lu_, piv, info = getrf(A, overwrite_a=0)
            if info == 0:
                return lu_, piv
        return lu_factor(A, overwrite_a=True)

    def solve_lu(LU, b):
        if b.dtype == np.float64 and isfinite(b).all():
            x, info = getrs(LU[0], LU[1], b, overwrite_b=1)
            if info == 0:
                return x
        return lu_solve(LU, b, overwrite_b=True)

    ode.lu, ode.solve_lu = lu, solve_lu
