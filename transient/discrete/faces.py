"""The state at an interior face between two cells of the mass grid, shared by the operators
of the shear layer (:mod:`transient.discrete.operator`) and of a locked layer's conduction
(:mod:`transient.discrete.locked_conduction`)."""

from __future__ import annotations

import math

from ..physics.compiled import jit


@jit
def interior_face(a, b, dm, rho, nu, T, Tf):
    """(Δy in m, T in m²/s², ν, √(T + T_floor) in m/s) at the face between cells a and b
    (mass dm each, kg/m²; particle density rho, kg/m³; T_floor Tf, m²/s²): the distance of
    the two centres and the arithmetic means of T and ν there."""
    dy = 0.5 * dm / rho * (1.0 / nu[a] + 1.0 / nu[b])
    Tfc = 0.5 * (T[a] + T[b])
    nfc = 0.5 * (nu[a] + nu[b])
    return dy, Tfc, nfc, math.sqrt(Tfc + Tf)
