"""The quasi-static normal-stress balance: solids fraction ν from the normal stress σ_yy.

In every cell p_c(ν, T) + N_f(ν) = σ_yy = N + g m (Pa). The left side rises strictly with ν
at fixed T, so ν is unique; it is found by safeguarded Newton on z = ln(ν0 − ν), which
stays well conditioned when ν is within 1e-3 of close packing and n = 40…80.
At constant volume the load N is what makes the cells fill the height H: Σ Δm/(ρ_p ν_j) = H
(:func:`load_for_height`).
"""

from __future__ import annotations

import math

from ..physics.closures import Nf_s, dNf_s, df1_s, f1_s
from ..physics.compiled import jit
from .layout import (FR, MONSET, NEXP, NU0, NUMIN, RHO, ETA, GRAV, SW_FRICTION)


@jit
def solve_nu(sigma, T, P):
    """Solids fraction ν from p_c(ν,T) + N_f(ν) = σ (Pa), by safeguarded Newton on z = ln(ν0 − ν)."""
    nu0 = P[NU0]
    rho = P[RHO]
    eta = P[ETA]
    fr = P[FR] if P[SW_FRICTION] > 0.5 else 0.0
    lsig = math.log(sigma)
    zhi = math.log(nu0)  # ν = 0
    zlo = -745.0
    # initial guess: whichever of the two mechanisms alone gives the denser packing
    z = zhi - 1e-3
    if fr > 0.0:
        zf = (math.log(fr) - lsig) / P[NEXP]  # friction alone
        if P[NUMIN] > 0.0:
            zf = min(zf, math.log(nu0 - P[NUMIN]) - 1e-6)
        z = min(max(zf, zlo + 1.0), zhi - 1e-12)
    for it in range(200):
        nu = nu0 - math.exp(z)
        if nu <= 0.0:
            nu = 1e-300
        pc = rho * f1_s(nu, eta, nu0) * T
        nf = Nf_s(nu, fr, P[NEXP], nu0, P[NUMIN], P[MONSET])
        tot = pc + nf
        F = math.log(tot) - lsig if tot > 0.0 else -1e300
        if F > 0.0:
            zlo = z  # too dense: true z is larger
        else:
            zhi = z
        dtot = (rho * df1_s(nu, eta, nu0) * T + dNf_s(nu, fr, P[NEXP], nu0, P[NUMIN], P[MONSET]))
        dF = -dtot * math.exp(z) / tot if tot > 0.0 else 0.0
        znew = z - F / dF if dF < 0.0 else 0.5 * (zlo + zhi)
        if not (zlo < znew < zhi):
            znew = 0.5 * (zlo + zhi)
        if abs(znew - z) < 1e-14 * (1.0 + abs(z)):
            z = znew
            break
        z = znew
    return nu0 - math.exp(z)


@jit
def dsigma_dnu(nu, T, P):
    """∂(p_c + N_f)/∂ν at fixed T, Pa."""
    fr = P[FR] if P[SW_FRICTION] > 0.5 else 0.0
    return P[RHO] * df1_s(nu, P[ETA], P[NU0]) * T + dNf_s(nu, fr, P[NEXP], P[NU0], P[NUMIN], P[MONSET])


@jit
def frictional_stress(nu, P):
    """Frictional normal stress N_f(ν) (Pa); zero with friction switched off."""
    if P[SW_FRICTION] < 0.5:
        return 0.0
    return Nf_s(nu, P[FR], P[NEXP], P[NU0], P[NUMIN], P[MONSET])


@jit
def load_for_height(T, dm, s, P, H_target, nu):
    """(ln N, ok): the load N (Pa) at which cells of mass dm (kg/m²) and temperatures T
    (m²/s²) fill the height H_target (m), H = Σ Δm/(ρ_p ν_j), ν_j from the balance at
    σ_j = N + g (j + ½) Δm; ν_j are left in ``nu``. Newton on ln N from s inside a
    bisection bracket ln N ∈ (−50, 50) (H falls strictly with N); ok is False if it did
    not converge in 100 steps.

    ln N is bounded below by −50: a sample shorter than H_target even at N → 0 (cold,
    settled under its own weight) keeps N = e^-50 Pa and H < H_target; the constraint is
    then not met, by design rather than by failure (the run reports the gap)."""
    K = T.size
    rho = P[RHO]
    g = P[GRAV]
    lo = -50.0
    hi = 50.0
    for it in range(100):
        N = math.exp(s)
        H = 0.0
        dH = 0.0
        for j in range(K):
            nj = solve_nu(N + g * (j + 0.5) * dm, T[j], P)
            nu[j] = nj
            H += dm / (rho * nj)
            dH -= dm / (rho * nj * nj) * N / dsigma_dnu(nj, T[j], P)
        F = H - H_target
        if abs(F) <= 4e-16 * H_target:
            return s, True
        if F > 0.0:
            lo = s  # too high: more load needed
        else:
            hi = s
        snew = s - F / dH if dH < 0.0 else 0.5 * (lo + hi)
        if not (lo < snew < hi):
            snew = 0.5 * (lo + hi)
        if abs(snew - s) < 1e-14 * max(1.0, abs(s)):
            return snew, True
        s = snew
    return s, False
