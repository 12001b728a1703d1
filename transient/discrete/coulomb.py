"""Smoothed Coulomb signs of the frictional shear stress (bulk and walls).

The exact Coulomb law τ_f = N_f sin φ sgn(∂u/∂y) is set-valued at zero shear rate; the
transient solvers use a smooth sign of width ε, and ε = 0 selects the sign of the physical
branch of steady forward shear (material slower than the lower plate and faster than the
upper one), which is what the steady solver uses.
"""

from __future__ import annotations

import math

from ..physics.compiled import jit


@jit
def sgn(x, eps, fixed):
    """Smoothed sign tanh(x/ε); for ε = 0 the fixed sign of the physical steady branch.

    tanh rather than x/√(x²+ε²): its error 2 exp(−2|x|/ε) vanishes exponentially away from
    the creep band |x| ≲ ε, so where the shear rate is small but real (the bottom of a
    layer near the end of its steady curve) the smoothed law already is the exact one."""
    if eps > 0.0:
        return math.tanh(x / eps)
    return fixed


@jit
def sgn_wall(x, eps, fixed):
    """Smoothed sign x/√(x²+ε²) of a wall slip; ε = 0: the fixed sign of forward shear.

    The slow algebraic tail is kept at the walls on purpose: a thin layer sliding between
    two Coulomb contacts of nearly equal strength (the seed of a shear layer, a block
    sliding against the upper plate) has an undetermined velocity with an exactly
    saturating law; the tail makes the friction grow a little with slip and fixes it."""
    if eps > 0.0:
        return x / math.sqrt(x * x + eps * eps)
    return fixed
