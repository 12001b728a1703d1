"""The stress a layer exerts on its lower wall, from the two cells next to it alone.

The operator's lower-wall stress depends only on the lower wall's speed and normal stress
and on (u, T, ν) of the two cells next to the wall (:func:`transient.discrete.walls.wall_solve`
fits its one-sided quadratic through them). Evaluating it without the rest of the layer
makes the derivatives of an interface condition along a direction of the state cheap: a
locked-layer model differentiates it to keep its interface on the yield line
(:mod:`transient.models.locked`, docs/numerics.md §11).
"""

from __future__ import annotations

import math

import numpy as np

from ..physics.compiled import jit
from .layout import GRAV, RHO, SW_SLIP
from .normal_stress import solve_nu
from .walls import NWALL, W_NU, W_TAU, wall_residual, wall_solve


@jit
def bottom_wall(u1, u2, w1, w2, dm, K, N, Ub, P, res):
    """Stress −τ at the lower wall (Pa) and the solids fraction there; see
    :func:`bottom_wall_T`. Returns (S_b, ν_w, ok)."""
    Sb, nuw, Tw, ok = bottom_wall_T(u1, u2, w1, w2, dm, K, N, Ub, P, res)
    return Sb, nuw, ok


@jit
def _near_cells(u1, u2, w1, w2, dm, K, N, P, c1, c2):
    """(u, T, ν) of the lowest cell into c1 and of the one above into c2, as the operator
    has them (load mode); returns the distances of their centres from the wall (m)."""
    g = P[GRAV]
    rho = P[RHO]
    T1 = math.exp(w1)
    T2 = math.exp(w2)
    nu1 = solve_nu(N + g * (K - 0.5) * dm, T1, P)
    nu2 = solve_nu(N + g * (K - 1.5) * dm, T2, P)
    c1[0], c1[1], c1[2] = u1, T1, nu1
    c2[0], c2[1], c2[2] = u2, T2, nu2
    y1 = 0.5 * dm / (rho * nu1)
    y2 = y1 + 0.5 * dm / rho * (1.0 / nu1 + 1.0 / nu2)
    return y1, y2


@jit
def bottom_wall_solve(u1, u2, w1, w2, dm, K, N, Ub, P, res):
    """The lower wall's (u_w in m/s, T_w in m²/s², ok) from the two cells next to it, exactly
    as :func:`transient.discrete.operator.evaluate` solves them (load mode), from the lowest
    cell (u1 in m/s, w1 = ln T1) and the one above it (u2, w2), the cell mass dm (kg/m²) of
    a layer of K cells under the load N (Pa), and the lower wall's speed Ub (m/s); ``res``
    (length NWALL) receives the wall quantities at the solution (see ``walls``)."""
    c1 = np.empty(3)
    c2 = np.empty(3)
    y1, y2 = _near_cells(u1, u2, w1, w2, dm, K, N, P, c1, c2)
    # a cold start (T_w guess 0: Newton from the lowest cell): the root is unique, so this
    # differs from the operator's warm-started solve only at round-off
    guess = np.empty(3)
    guess[0], guess[1], guess[2] = u1, 0.0, c1[2]
    return wall_solve(False, Ub, N + P[GRAV] * K * dm, c1, c2, y1, y2, P, res, guess)


@jit
def bottom_wall_T(u1, u2, w1, w2, dm, K, N, Ub, P, res):
    """Stress −τ at the lower wall (Pa) and the solids fraction there, from the two cells
    next to it (arguments as :func:`bottom_wall_solve`). Returns (S_b, ν_w, T_w, ok), T_w in
    m²/s² (the temperature of a conducting interface, where the heated strength is
    evaluated)."""
    uw, Tw, ok = bottom_wall_solve(u1, u2, w1, w2, dm, K, N, Ub, P, res)
    return -res[W_TAU], res[W_NU], Tw, ok


#: length of the work array of :func:`bottom_cells`: (u, T, ν) of the lowest cell and of
#: the one above, their centres' distances from the wall, the normal stress at the wall
NCELLS = 9


@jit
def bottom_cells(u1, u2, w1, w2, dm, K, N, P, cw):
    """The two cells next to the lower wall as :func:`bottom_wall_solve` has them (arguments
    as there), into ``cw`` (length NCELLS), for :func:`bottom_wall_residual`: computed once
    per state, while iterations on the wall values evaluate the residuals many times."""
    cw[6], cw[7] = _near_cells(u1, u2, w1, w2, dm, K, N, P, cw[0:3], cw[3:6])
    cw[8] = N + P[GRAV] * K * dm


@jit
def bottom_wall_residual(uw, lw, Ub, P, cw, res):
    """The lower wall's two conditions at given wall values (u_w in m/s, lw = ln T_w), with
    the cells ``cw`` of :func:`bottom_cells` and the wall's speed Ub (m/s), without solving
    them: fills ``res`` (the two residuals, the stress, ν_w, ...; res[W_NU] on entry starts
    the ν_w solve). With the no-slip switch u_w is Ub whatever ``uw`` says. Chord iterations
    on these residuals follow the solved wall values along a direction of the state
    (:func:`transient.models.locked._gap_slope`)."""
    if P[SW_SLIP] < 0.5:
        uw = Ub
    wall_residual(uw, lw, False, Ub, cw[8], cw[0:3], cw[3:6], cw[6], cw[7], P, res, False)


def new_wall_work() -> np.ndarray:
    """Work array for :func:`bottom_wall`."""
    return np.empty(NWALL)
