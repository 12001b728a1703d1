"""Finite-difference Jacobians of the operator, compiled with numba.

The operator couples each cell only to its two neighbours (the wall values depend on the
two cells next to the wall), so in load mode the Jacobian is block-tridiagonal with 2×2
blocks and three colour groups of cells give it in 6 evaluations. In volume mode the
load N couples all cells, and the Jacobian is computed dense.
"""

from __future__ import annotations

import functools

import numpy as np

from .layout import EPS_G, EPS_U, R_NU, RHO
from .operator import evaluate

from ..physics.compiled import jit


@jit
def du_step(u, j, uscale, dm, nuj, P):
    """Difference step for u_j (m/s): 1e-8 of the velocity scale, but at most 1e-3 of the
    velocity difference over which the smoothed Coulomb laws turn: ε_shear Δy_j in the
    bulk, and ε_slip for the two cells next to the walls. Near rest or in block sliding the
    cells of a seed layer differ by only ~ε_shear Δy (4e-8 m/s), and a step of 1e-8 u_L
    crossed the whole tanh: the Jacobian was then 20 % wrong and a locked-layer start-up
    made no progress. The ε_slip cap is kept to the wall cells: on every cell it made the
    Jacobian of a settled flow so noisy that BDF at rtol 1e-10 stalled. u: cell
    velocities (m/s), j: the cell, dm: cell mass (kg/m²), nuj: its solids fraction."""
    K = u.size
    h = 1e-8 * max(abs(u[j]), uscale)
    if P[EPS_G] > 0.0:
        h = min(h, 1e-3 * P[EPS_G] * dm / (P[RHO] * nuj))
    if P[EPS_U] > 0.0 and (j == 0 or j == K - 1):
        h = min(h, 1e-3 * P[EPS_U])
    return h


@jit
def block_jacobian(u, w, dm, N, Ndot, Ub, Ut, P, D, uscale):
    """J[vi, vj, i, k] = ∂F_vi[i]/∂x_vj[i+k−1] (vars: 0 = u, 1 = ln T); also returns F (2, K)."""
    K = u.size
    F = np.empty((2, K))
    Fp = np.empty((2, K))
    evaluate(u, w, dm, N, Ndot, Ub, Ut, P, F[0], F[1], D)
    J = np.zeros((2, 2, K, 3))
    up = u.copy()
    wp = w.copy()
    nub = D[R_NU, :K].copy()
    for v in range(2):
        for r in range(3):
            hs = np.zeros(K)
            for j in range(r, K, 3):
                if v == 0:
                    h = du_step(u, j, uscale, dm, nub[j], P)
                    up[j] = u[j] + h
                    hs[j] = up[j] - u[j]
                else:
                    h = 1e-7 * max(abs(w[j]), 1.0)
                    wp[j] = w[j] + h
                    hs[j] = wp[j] - w[j]
            evaluate(up, wp, dm, N, Ndot, Ub, Ut, P, Fp[0], Fp[1], D)
            for j in range(r, K, 3):
                for i in range(max(j - 1, 0), min(j + 2, K)):
                    for vi in range(2):
                        J[vi, v, i, j - i + 1] = (Fp[vi, i] - F[vi, i]) / hs[j]
                if v == 0:
                    up[j] = u[j]
                else:
                    wp[j] = w[j]
    evaluate(u, w, dm, N, Ndot, Ub, Ut, P, F[0], F[1], D)  # leave D for the base state
    return J, F


@jit
def dense_jacobian(u, w, dm, N, Ndot, Ub, Ut, P, D, uscale):
    """Dense J (2K × 2K, block order [u, ln T]) and F (2, K)."""
    K = u.size
    F = np.empty((2, K))
    Fp = np.empty((2, K))
    evaluate(u, w, dm, N, Ndot, Ub, Ut, P, F[0], F[1], D)
    J = np.zeros((2 * K, 2 * K))
    up = u.copy()
    wp = w.copy()
    nub = D[R_NU, :K].copy()
    for v in range(2):
        for j in range(K):
            if v == 0:
                h = du_step(u, j, uscale, dm, nub[j], P)
                up[j] = u[j] + h
                hh = up[j] - u[j]
            else:
                h = 1e-7 * max(abs(w[j]), 1.0)
                wp[j] = w[j] + h
                hh = wp[j] - w[j]
            evaluate(up, wp, dm, N, Ndot, Ub, Ut, P, Fp[0], Fp[1], D)
            for i in range(K):
                J[i, v * K + j] = (Fp[0, i] - F[0, i]) / hh
                J[K + i, v * K + j] = (Fp[1, i] - F[1, i]) / hh
            up[j] = u[j]
            wp[j] = w[j]
    evaluate(u, w, dm, N, Ndot, Ub, Ut, P, F[0], F[1], D)
    return J, F


def block_to_sparse(J: np.ndarray):
    """scipy.sparse CSC matrix of the block order x = [u0 … u_{K−1}, w0 … w_{K−1}, …] from the
    blocks J[vi, vj, i, k] = ∂F_vi[i]/∂x_vj[i+k−1] of any number of variables per cell."""
    import scipy.sparse as sp

    nv, K = J.shape[0], J.shape[2]
    take, indices, indptr = _csc_layout(nv, K)
    # the stepper calls this at every Jacobian: gathering the blocks into a CSC layout built
    # once is ~10× cheaper than scipy's COO → CSC conversion, and gives the same matrix
    return sp.csc_matrix((J.ravel()[take], indices, indptr), shape=(nv * K, nv * K))


@functools.lru_cache(maxsize=16)
def _csc_layout(nv: int, K: int):
    """Where each stored entry of the canonical CSC matrix of block_to_sparse sits in J.ravel(),
    with its row indices and column pointers (cached per nv, K; read-only arrays)."""
    import scipy.sparse as sp

    rows, cols, flat = [], [], []
    i = np.arange(K)
    for vi in range(nv):
        for vj in range(nv):
            for k in range(3):
                j = i + k - 1
                m = (j >= 0) & (j < K)
                rows.append(vi * K + i[m])
                cols.append(vj * K + j[m])
                flat.append(np.ravel_multi_index((vi, vj, i[m], k), (nv, nv, K, 3)))
    # 1-based positions as values so that none is dropped as an explicit zero
    pos = sp.csc_matrix((np.concatenate(flat) + 1.0, (np.concatenate(rows), np.concatenate(cols))),
                        shape=(nv * K, nv * K))
    pos.sort_indices()
    take = pos.data.astype(np.intp) - 1
    for a in (take, pos.indices, pos.indptr):
        a.setflags(write=False)
    return take, pos.indices, pos.indptr


def sparsity_pattern(K: int):
    """Sparsity of the load-mode Jacobian in block order (for scipy's jac_sparsity)."""
    return block_to_sparse(np.ones((2, 2, K, 3)))
