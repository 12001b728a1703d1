"""Cell integrals of the two pseudo-thermal sources: collisional work and dissipation.

Both are taken beyond the midpoint rule. The collisional work μ_c γ̇² over a cell uses
Simpson's rule on its two faces and its centre; the dissipation per unit mass is the
fourth-order cell mean (centre value + Δm² e''/24; third order in the two wall cells,
where e'' is one-sided). Near the terminus of complete shearing
γ̇ falls linearly to zero at the lower plate, and the trapezoid split of each face's
μ_c γ̇² Δy gave the cell there 50 % too much heat (1/2 against the exact 1/3 of μ_c a² h³):
the 11-cell terminus was then 1.1 % slow, 0.19 % with these rules. The simpler rules stay
selectable (``source_rule = "second-order"``, P[SOURCES_2ND]) to measure exactly that.
"""

from __future__ import annotations

import math

from ..physics.closures import f2_g, f5_g, g0_s
from ..physics.compiled import jit
from .layout import ALPHA, DIAM, ETA, NU0, RHO, SOURCES_2ND, TFLOOR


@jit
def _cell_work_2nd(j, K, pf, nu, dm, P):
    """The trapezoid split of each face's μ_c γ̇² Δy half and half between its cells
    (P[SOURCES_2ND], kept for comparison; see :func:`cell_work`), W/m²."""
    rho = P[RHO]
    hw = 0.5 * dm / (rho * nu[j])  # the half cell next to a wall face
    w = pf[0] * hw if j == 0 else 0.25 * pf[j] * dm / rho * (1.0 / nu[j - 1] + 1.0 / nu[j])
    if j == K - 1:
        w += pf[K] * hw
    else:
        w += 0.25 * pf[j + 1] * dm / rho * (1.0 / nu[j] + 1.0 / nu[j + 1])
    return w


@jit
def cell_work(j, K, pf, gam, nu, T, dm, P):
    """Collisional work ∫ μ_c γ̇² dy over cell j (W/m²) from the face values pf = μ_c γ̇²
    (W/m³) and gam = γ̇ (1/s; faces j and j+1 bound the cell). Simpson's rule on the two
    faces and the centre, with μ_c at the centre from the cell's own T and ν and γ̇ there
    the mean of the face values. The trapezoid split of each face's μ_c γ̇² Δy half and
    half between its cells (P[SOURCES_2ND], kept for comparison) gave the cell at the
    lower plate 50 % too much heat where γ̇ falls linearly to zero there (1/2 against
    the exact 1/3 of μ_c a² h³), and the 11-cell terminus came out 1.1 % slow (0.19 %
    with this rule and :func:`cell_dissipation`)."""
    return cell_work_g(j, K, pf, gam, nu, T, dm, P, g0_s(nu[j], P[NU0]))


@jit
def cell_work_g(j, K, pf, gam, nu, T, dm, P, g):
    """:func:`cell_work` with g = g0(ν_j) computed by the caller (the operator's cell loop
    shares its cube root with the dissipation)."""
    if P[SOURCES_2ND] > 0.5:
        return _cell_work_2nd(j, K, pf, nu, dm, P)
    rho = P[RHO]
    hj = dm / (rho * nu[j])
    gc = 0.5 * (gam[j] + gam[j + 1])
    muc = rho * P[DIAM] * math.sqrt(T[j] + P[TFLOOR]) * f2_g(nu[j], P[ETA], P[ALPHA], g)
    return hj * (pf[j] + 4.0 * muc * gc * gc + pf[j + 1]) / 6.0


@jit
def dissipation_per_mass(nu, T, P):
    """Collisional dissipation per unit mass f5 T^{3/2}/(d ν) (W/kg) at (ν, T)."""
    return dissipation_per_mass_g(nu, T, P, g0_s(nu, P[NU0]))


@jit
def dissipation_per_mass_g(nu, T, P, g):
    """:func:`dissipation_per_mass` with g = g0(ν) computed by the caller."""
    return f5_g(nu, P[ETA], g) * T * math.sqrt(T + P[TFLOOR]) / (P[DIAM] * nu)


@jit
def cell_dissipation(j, K, e, ewall, P):
    """Mean dissipation per unit mass over cell j (W/kg), fourth order: the centre value
    e[j] (W/kg, from :func:`dissipation_per_mass`) plus Δm² e''/24, with e'' from the neighbouring
    centres, or from the wall value ewall[0] (top) / ewall[1] (bottom) half a cell away
    for the cells next to the walls. The midpoint value alone (second order;
    P[SOURCES_2ND]) left 0.2 % of the 11-cell terminus error."""
    ec = e[j]
    if K < 3 or P[SOURCES_2ND] > 0.5:
        return ec
    if j == 0:
        e2 = (4.0 / 3.0) * (e[1] - 3.0 * ec + 2.0 * ewall[0])
    elif j == K - 1:
        e2 = (4.0 / 3.0) * (e[K - 2] - 3.0 * ec + 2.0 * ewall[1])
    else:
        e2 = e[j - 1] - 2.0 * ec + e[j + 1]
    return ec + e2 / 24.0
