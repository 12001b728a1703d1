r"""Yield friction of locked (non-shearing) material as a function of its density and load.

The paper (§3.3) gives one number, tan φ_y, for its overconsolidated packing ν1. Loose and
layered samples need a law. We use the consolidation stress of critical-state soil
mechanics: the normal stress at which the packing ν would be at the critical state,
taken from the frictional stress law at rest (T = 0),

    σ_c(ν) = N_f(ν) = Fr/(ν0 − ν)^n        (Pa),

and the overconsolidation ratio R = σ_c(ν)/σ at the local normal stress σ. Then

    dense (R ≥ 1):   μ_y = sin φ + (tan φ_y − sin φ) · ln R / ln R1,   R1 = σ_c(ν1)/σ
    loose (R < 1):   μ_y = sin φ · R^β                                     (β = ``beta_y``, 2)

so that μ_y = tan φ_y for the paper's packing ν1 at every load (case (a)), μ_y = sin φ at
the critical state, and a loose packing is weaker the more it is underconsolidated. The
yield shear stress σ μ_y of a uniform loose packing, sin φ σ_c^β σ^(1−β), *decreases*
with depth for β > 1, so yield with compaction starts at the lower plate and climbs, as
the paper describes at the end of §3.3.

Locked material that yields on the loose branch compacts in place to the density whose
yield stress equals the shear stress it carries (it strengthens and stops); it can join
the shear layer only at or above the critical state, i.e. the interface yields at
σ max(μ_y, sin φ). Redeposited material was shearing at the critical state and is given
the critical-state friction sin φ (kind 1); using the density law for it would place it
on the loose branch (its density was set while the collisional pressure still carried part
of the load) and make it re-yield at once.
"""

from __future__ import annotations

import math


from .compiled import jit

KIND_DENSITY = 0.0  # yield friction from the density law
KIND_CRITICAL = 1.0  # redeposited: sin φ


@jit
def ln_sigma_c(nu, lnFr, n, nu0):
    """ln of the consolidation stress σ_c(ν) = Fr/(ν0 − ν)^n (σ_c in Pa)."""
    return lnFr - n * math.log(nu0 - nu)


@jit
def mu_yield(nu, sigma, kind, lnFr, n, nu0, nu1, sinphi, tanphiy, beta):
    """Yield friction μ_y (dimensionless) of locked material of density ν under normal stress σ (Pa)."""
    if kind > 0.5:
        return sinphi
    lR = ln_sigma_c(nu, lnFr, n, nu0) - math.log(sigma)
    if lR >= 0.0:
        lR1 = ln_sigma_c(nu1, lnFr, n, nu0) - math.log(sigma)
        if lR1 <= 0.0:
            return sinphi
        return sinphi + (tanphiy - sinphi) * lR / lR1
    return sinphi * math.exp(beta * lR)


@jit
def nu_for_strength(mu, sigma, lnFr, n, nu0, nu1, sinphi, tanphiy, beta):
    """Density ν at which the density law gives the yield friction μ under σ (inverse of mu_yield)."""
    ls = math.log(sigma)
    if mu < sinphi:
        lR = math.log(mu / sinphi) / beta
    else:
        lR1 = ln_sigma_c(nu1, lnFr, n, nu0) - ls
        lR = (mu - sinphi) / (tanphiy - sinphi) * lR1 if tanphiy > sinphi else 0.0
    lsc = ls + lR
    # σ_c = Fr/(ν0−ν)^n  ->  ν = ν0 − exp((ln Fr − ln σ_c)/n)
    return nu0 - math.exp((lnFr - lsc) / n)


def critical_density(mat, sigma: float) -> float:
    """Critical-state density ν_c(σ) at normal stress σ (Pa): N_f(ν_c) = σ."""
    return mat.nu0 - math.exp((math.log(mat.Fr) - math.log(sigma)) / mat.n)


def mu_y(mat, nu: float, sigma: float, kind: float = KIND_DENSITY) -> float:
    """Python front end of :func:`mu_yield` for a Material (SI)."""
    return mu_yield(nu, sigma, kind, math.log(mat.Fr), mat.n, mat.nu0, mat.nu1, mat.sin_phi,
                    mat.tan_phi_y, mat.beta_y)


# the yield law's parameters as one vector for compiled callers: :func:`law_vector`
L_LNFR, L_NEXP, L_NU0, L_NU1, L_SINPHI, L_TANPHIY, L_BETA = range(7)


def law_vector(mat):
    """Parameters of the yield law of a Material as a float vector (slots ``L_*``)."""
    import numpy as np

    return np.array([math.log(mat.Fr) if mat.Fr > 0 else -745.0, mat.n, mat.nu0, mat.nu1, mat.sin_phi,
                     mat.tan_phi_y, mat.beta_y])


@jit
def mu_yield_L(nu, sigma, kind, L):
    """:func:`mu_yield` with the parameters of :func:`law_vector`."""
    return mu_yield(nu, sigma, kind, L[L_LNFR], L[L_NEXP], L[L_NU0], L[L_NU1], L[L_SINPHI], L[L_TANPHIY], L[L_BETA])


@jit
def nu_for_strength_L(mu, sigma, L):
    """:func:`nu_for_strength` with the parameters of :func:`law_vector`."""
    return nu_for_strength(mu, sigma, L[L_LNFR], L[L_NEXP], L[L_NU0], L[L_NU1], L[L_SINPHI], L[L_TANPHIY],
                           L[L_BETA])
