"""The quasi-static normal-stress balance: solids fraction ν from the normal stress σ_yy.

In every cell p_c(ν, T) + N_f(ν) = σ_yy = N + g m (Pa). The left side rises strictly with ν
at fixed T, so ν is unique; it is found by safeguarded Newton on z = ln(ν0 − ν), which
stays well conditioned when ν is within 1e-3 of close packing and n = 40…80.
At constant volume the load N is what makes the cells fill the height H: Σ Δm/(ρ_p ν_j) = H
(:func:`load_for_height`).
"""

from __future__ import annotations

import math

from ..physics.closures import Nf_s
from ..physics.compiled import jit
from .layout import (FR, MONSET, NEXP, NU0, NUMIN, RHO, ETA, GRAV, SW_FRICTION)


@jit
def balance(nu, z, T, P):
    """(p_c + N_f, ∂(p_c + N_f)/∂ν) in Pa at ν and z = ln(ν0 − ν), T in m²/s².

    One fused evaluation: the cube root of g0 once, and N_f = exp(ln Fr − n z) (× the onset
    factor) from z = ln(ν0 − ν) directly; the derivative reuses both.
    The same formulas as closures.f1_s/df1_s/Nf_s/dNf_s (equal to round-off)."""
    tot, dtot, _nf = balance_xf(nu, z, T, P, (nu / P[NU0]) ** (1.0 / 3.0))
    return tot, dtot


@jit
def balance_xf(nu, z, T, P, x):
    """(p_c + N_f, ∂(p_c + N_f)/∂ν, N_f) in Pa as :func:`balance`, from the cube root
    x = (ν/ν0)^{1/3} computed by the caller (the operator's cell balance shares it with f1,
    and takes N_f from here: :func:`frictional_stress` at a finite ν, the same operations)."""
    nu0 = P[NU0]
    rho = P[RHO]
    eta = P[ETA]
    g = 1.0 / (1.0 - x)
    gp = g * g * x / (3.0 * nu)
    tot = rho * nu * (1.0 + 4.0 * eta * nu * g) * T
    dtot = rho * (1.0 + 4.0 * eta * (2.0 * nu * g + nu * nu * gp)) * T
    fr = P[FR] if P[SW_FRICTION] > 0.5 else 0.0
    nf = 0.0
    if fr > 0.0:
        numin = P[NUMIN]
        n = P[NEXP]
        if numin > 0.0:
            if nu > numin:
                m = P[MONSET]
                nf = math.exp(math.log(fr) + m * math.log(nu - numin) - n * z)
                tot += nf
                dtot += nf * (n / (nu0 - nu) + m / (nu - numin))
        else:
            # in logs: Fr e^{−n z} overflows for a small Fr and n = 80 (e^{−n z} > 1e308)
            nf = math.exp(math.log(fr) - n * z)
            tot += nf
            dtot += nf * n / (nu0 - nu)
    return tot, dtot, nf


#: below this ν a solve is never warm-started: z = ln(ν0 − ν) resolves ν only to ~1e-16
#: absolutely, so a nearly empty cell (ν ~ 1e-14 at σ ~ 1e-22 Pa, a plate that has lost
#: contact) would come out of a warm start at a different multiple of that resolution,
#: while the cold start ends on the same one every time
NU_WARM_MIN = 1e-4


@jit
def _newton_nu(lsig, T, P, z, maxit):
    """Safeguarded Newton on F(z) = ln(p_c + N_f) − ln σ from z; (z, iterations, converged)."""
    nu0 = P[NU0]
    zhi = math.log(nu0)  # ν = 0
    zlo = -745.0
    for it in range(maxit):
        ez = math.exp(z)
        nu = nu0 - ez
        if nu <= 0.0:
            nu = 1e-300
        tot, dtot = balance(nu, z, T, P)
        F = math.log(tot) - lsig if tot > 0.0 else -1e300
        if F > 0.0:
            zlo = z  # too dense: true z is larger
        else:
            zhi = z
        if F == 0.0:
            return z, it + 1, True
        dF = -dtot * ez / tot if tot > 0.0 else 0.0
        if dF < 0.0:
            znew = z - F / dF
            # converged: tested on the Newton step itself, before the bracket safeguard,
            # which would otherwise replace a vanishing step next to a bracket end by the
            # bracket's midpoint and return a value that depends on the path (up to 3e-14
            # in z, i.e. 1e-12 in N_f at n = 40), not only on σ and T
            if abs(znew - z) < 1e-14 * (1.0 + abs(z)):
                return znew, it + 1, True
            if not (zlo < znew < zhi):
                znew = 0.5 * (zlo + zhi)
        else:
            znew = 0.5 * (zlo + zhi)
        if abs(znew - z) < 1e-14 * (1.0 + abs(z)):  # the bracket has closed
            return znew, it + 1, True
        z = znew
    return z, maxit, False


@jit
def _cold_start(lsig, P):
    """Start of the cold solve: whichever of the two mechanisms alone gives the denser packing."""
    nu0 = P[NU0]
    fr = P[FR] if P[SW_FRICTION] > 0.5 else 0.0
    zhi = math.log(nu0)
    z = zhi - 1e-3
    if fr > 0.0:
        zf = (math.log(fr) - lsig) / P[NEXP]  # friction alone
        if P[NUMIN] > 0.0:
            zf = min(zf, math.log(nu0 - P[NUMIN]) - 1e-6)
        z = min(max(zf, -744.0), zhi - 1e-12)
    return z


@jit
def solve_nu_count(sigma, T, P, nu_guess):
    """(ν, Newton iterations) of the balance p_c(ν,T) + N_f(ν) = σ (Pa); see :func:`solve_nu_warm`."""
    lsig = math.log(sigma)
    nu0 = P[NU0]
    if NU_WARM_MIN < nu_guess < nu0:
        z, its, conv = _newton_nu(lsig, T, P, math.log(nu0 - nu_guess), 8)
        if conv:
            return nu0 - math.exp(z), its
    else:
        its = 0
    z, its2, conv = _newton_nu(lsig, T, P, _cold_start(lsig, P), 200)
    return nu0 - math.exp(z), its + its2


@jit
def solve_nu(sigma, T, P):
    """Solids fraction ν from p_c(ν,T) + N_f(ν) = σ (Pa), by safeguarded Newton on z = ln(ν0 − ν)."""
    return solve_nu_count(sigma, T, P, -1.0)[0]


@jit
def solve_nu_warm(sigma, T, P, nu_guess):
    """ν as :func:`solve_nu`, with Newton started from ``nu_guess`` (a previous solution;
    ignored outside (NU_WARM_MIN, ν0)). The balance has one root and the iteration stops only when the
    Newton step is below 1e-14 in ln(ν0 − ν), where it converges quadratically, so the
    answer is the cold one to round-off; a warm start that has not converged in 8 steps
    is abandoned for the cold start, and none is tried below ν = NU_WARM_MIN."""
    return solve_nu_count(sigma, T, P, nu_guess)[0]


@jit
def dsigma_dnu(nu, T, P):
    """∂(p_c + N_f)/∂ν at fixed T, Pa."""
    return balance(nu, math.log(P[NU0] - nu), T, P)[1]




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
    σ_j = N + g (j + ½) Δm; ν_j are left in ``nu`` (whose values on entry start the ν
    solves, :func:`solve_nu_warm`). Newton on ln N from s inside a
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
            nj = solve_nu_warm(N + g * (j + 0.5) * dm, T[j], P, nu[j])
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
        if dH < 0.0:
            snew = s - F / dH
            if abs(snew - s) < 1e-14 * max(1.0, abs(s)):  # before the safeguard, as in _newton_nu
                return snew, True
            if not (lo < snew < hi):
                snew = 0.5 * (lo + hi)
        else:
            snew = 0.5 * (lo + hi)
        if abs(snew - s) < 1e-14 * max(1.0, abs(s)):  # the bracket has closed (e.g. at ln N = −50)
            return snew, True
        s = snew
    return s, False
