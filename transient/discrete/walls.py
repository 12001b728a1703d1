"""Johnson–Jackson wall conditions, solved for the wall values at every evaluation.

At each wall the unknowns are the wall velocity u_w and ln T_w (ν_w follows from the
normal-stress balance at the wall). The two conditions are

* shear: the stress the material carries at the wall, μ_c ∂u/∂y + N_f sin φ s(∂u/∂y),
  equals the wall stress τ_wc + N_f tan δ in the sense of the slip,
  τ_wc = φ' (√3 π/6)(ν/ν0) g0 ρ_p √T |u_slip|;
* energy: the PT flux from the material into the wall equals D − W, with the collisional
  dissipation D = (√3 π/4)(1 − e_w²)(ν/ν0) g0 ρ_p T^{3/2} and the slip work W = τ_wc |u_slip|,

with the gradients at the face from a one-sided quadratic through the wall and the two
nearest cell centres (second order). :func:`wall_solve` tries a 2×2 Newton iteration,
then nested bracketed one-dimensional solves (both residuals are monotone), and finally the
two-point gradient, which always has a root (docs/numerics.md §12: cold beds heated from inside).

The result array (length ``NWALL``) holds, by the named slots below, the two residuals,
the stress, flux, ν_w, the collisional work in the half cell next to the wall, D, W, the
wall gradient ∂u/∂y, the residual scales used by the convergence tests, and the frictional
part of the stress.
"""

from __future__ import annotations

import math

import numpy as np

from ..physics.closures import f2_s, f3_s, f4_s, g0_s
from ..physics.compiled import jit
from .coulomb import sgn, sgn_wall
from .layout import (ALPHA, COND_B, DIAM, EPS_G, EPS_U, ETA, EW_B, EW_T, LK_A4, LK_C0, LK_K, LK_ON, LK_S, NU0,
                     PHIP_B, PHIP_T, RHO, SINPHI,
                     SW_GRADNU, SW_SLIP, SW_WALLENERGY, TAND_B, TAND_T, TFLOOR)
from .normal_stress import frictional_stress, solve_nu_warm

# slots of the wall result array
(W_R_SHEAR, W_R_ENERGY, W_TAU, W_Q, W_NU, W_WORK, W_DISS, W_SLIPWORK, W_DUDY, W_SCALE_SHEAR,
 W_SCALE_ENERGY, W_TAUF) = range(12)
NWALL = 12

SQ3PI = math.sqrt(3.0) * math.pi


@jit
def wall_residual(uw, lw, top, U, sig, f1v, f2v, y1, y2, P, out, lin):
    """Residuals of the two wall conditions and the wall quantities; see module docstring.

    lin: use the first-order two-point wall gradient instead of the quadratic one (the
    fallback of ``wall_solve`` when the quadratic leaves the conditions without a root).
    out[W_NU] on entry starts the solve of ν_w (a previous ν_w; any value outside (0, ν0)
    starts it cold), so that the iterations below re-solve ν_w from its last value."""
    rho = P[RHO]
    d = P[DIAM]
    eta = P[ETA]
    nu0 = P[NU0]
    Tw = math.exp(lw)
    sT = math.sqrt(Tw + P[TFLOOR])
    nuw = solve_nu_warm(sig, Tw, P, out[W_NU])
    if lin:
        c0 = -1.0 / y1
        c1 = 1.0 / y1
        c2 = 0.0
    else:
        c0 = -(y1 + y2) / (y1 * y2)
        c1 = y2 / (y1 * (y2 - y1))
        c2 = -y1 / (y2 * (y2 - y1))
    sg = -1.0 if top else 1.0  # distances are measured into the material
    # f1v, f2v: (u, T, nu) at the first and second centre
    Gu = sg * (c0 * uw + c1 * f1v[0] + c2 * f2v[0])
    GT = sg * (c0 * Tw + c1 * f1v[1] + c2 * f2v[1])
    Gn = sg * (c0 * nuw + c1 * f1v[2] + c2 * f2v[2])
    if top:
        ew, tand, php = P[EW_T], P[TAND_T], P[PHIP_T]
    else:
        ew, tand, php = P[EW_B], P[TAND_B], P[PHIP_B]
    g0w = g0_s(nuw, nu0)
    mu = rho * d * sT * f2_s(nuw, eta, P[ALPHA], nu0)
    nfw = frictional_stress(nuw, P)
    tau = mu * Gu + nfw * P[SINPHI] * sgn(Gu, P[EPS_G], -1.0)
    Cw = php * SQ3PI / 6.0 * (nuw / nu0) * g0w * rho * sT
    slip = U - uw  # wall velocity relative to the material
    if P[SW_SLIP] > 0.5:
        fixed = -1.0 if top else 1.0
        fw = Cw * slip + nfw * tand * sgn_wall(slip, P[EPS_U], fixed)
        r1 = tau - fw if top else tau + fw
    else:
        r1 = 0.0
    q = -rho * d * sT * f3_s(nuw, eta, nu0) * GT
    if P[SW_GRADNU] > 0.5:
        q -= rho * d * Tw * sT * f4_s(nuw, eta, nu0) * Gn
    if not top and P[LK_ON] > 0.5:
        # the top face of a locked layer's conduction grid (docs/numerics.md §15): T and the
        # PT flux continuous, the flux that grid's face draws at T_w in the place of D − W
        Dw = -sT * (P[LK_K] * (P[LK_C0] * Tw + P[LK_S]) - P[LK_A4] * Tw)
        Ww = 0.0
    elif P[SW_WALLENERGY] > 0.5 and not top and P[COND_B] > 0.0:
        # a conducting locked layer below (docs/model.md §13): T and the PT flux continuous,
        # the flux the layer draws, H_l T_w^{3/2}, in the place of the wall's net sink D − W
        Dw = P[COND_B] * Tw * sT
        Ww = 0.0
    elif P[SW_WALLENERGY] > 0.5:
        Dw = SQ3PI / 4.0 * (1.0 - ew * ew) * (nuw / nu0) * g0w * rho * Tw * sT
        Ww = Cw * slip * slip if P[SW_SLIP] > 0.5 else 0.0
    else:
        Dw = 0.0
        Ww = 0.0
    r2 = q - (Dw - Ww) if top else q - (Ww - Dw)
    out[W_R_SHEAR] = r1
    out[W_R_ENERGY] = r2
    out[W_TAU] = tau
    out[W_Q] = q
    out[W_NU] = nuw
    out[W_WORK] = mu * Gu * Gu * y1  # collisional work in the half cell next to the wall
    out[W_DISS] = Dw
    out[W_SLIPWORK] = Ww
    out[W_DUDY] = Gu
    out[W_TAUF] = nfw * P[SINPHI] * sgn(Gu, P[EPS_G], -1.0)  # frictional part of tau at the wall
    # magnitudes of the terms, for a convergence test at the level of round-off: the
    # individual gradient terms count, not only the net flux (near-adiabatic walls, e_w = 1)
    gu_abs = abs(c0 * uw) + abs(c1 * f1v[0]) + abs(c2 * f2v[0])
    gT_abs = abs(c0 * Tw) + abs(c1 * f1v[1]) + abs(c2 * f2v[1])
    gn_abs = abs(c0 * nuw) + abs(c1 * f1v[2]) + abs(c2 * f2v[2])
    out[W_SCALE_SHEAR] = abs(mu * Gu) + mu * gu_abs + nfw * (P[SINPHI] + tand) + abs(Cw * slip) + 1e-300
    out[W_SCALE_ENERGY] = (abs(q) + Dw + Ww + rho * d * sT * f3_s(nuw, eta, nu0) * gT_abs
               + rho * d * Tw * sT * abs(f4_s(nuw, eta, nu0)) * gn_abs + 1e-300)


@jit
def _illinois(a, fa, b, fb, c, fc, side, root_above_c):
    """One bracket update of the Illinois (modified regula falsi) method: keep [a, b] around
    the root, and halve the stale end's value when the same end moves twice in a row."""
    if root_above_c:
        a, fa = c, fc
        if side == 1:
            fb *= 0.5
        side = 1
    else:
        b, fb = c, fc
        if side == -1:
            fa *= 0.5
        side = -1
    return a, fa, b, fb, side


@jit
def _r1_at(uw, lw, top, U, sig, f1v, f2v, y1, y2, P, r, lin):
    # oriented so that it decreases with u_w at either wall
    wall_residual(uw, lw, top, U, sig, f1v, f2v, y1, y2, P, r, lin)
    return -r[W_R_SHEAR] if top else r[W_R_SHEAR]


@jit
def _solve_u(lw, top, U, sig, f1v, f2v, y1, y2, P, r, uscale, lin):
    """u_w solving the shear condition at fixed ln T_w: the residual is strictly decreasing
    in u_w, so a bracket is expanded and closed by the Illinois method."""
    if P[SW_SLIP] < 0.5:
        return U
    a = min(U, f1v[0])
    b = max(U, f1v[0])
    span = max(b - a, 1e-6 * uscale)
    a -= span
    b += span
    fa = _r1_at(a, lw, top, U, sig, f1v, f2v, y1, y2, P, r, lin)
    fb = _r1_at(b, lw, top, U, sig, f1v, f2v, y1, y2, P, r, lin)
    for k in range(60):
        if fa >= 0.0:
            break
        a -= span
        span *= 2.0
        fa = _r1_at(a, lw, top, U, sig, f1v, f2v, y1, y2, P, r, lin)
    for k in range(60):
        if fb <= 0.0:
            break
        b += span
        span *= 2.0
        fb = _r1_at(b, lw, top, U, sig, f1v, f2v, y1, y2, P, r, lin)
    side = 0
    c = 0.5 * (a + b)
    for k in range(200):
        c = (a * fb - b * fa) / (fb - fa) if fb != fa else 0.5 * (a + b)
        if not (a < c < b):
            c = 0.5 * (a + b)
        fc = _r1_at(c, lw, top, U, sig, f1v, f2v, y1, y2, P, r, lin)
        if fc == 0.0 or (b - a) < 1e-15 * uscale:
            break
        a, fa, b, fb, side = _illinois(a, fa, b, fb, c, fc, side, fc > 0.0)
        if abs(fc) <= 1e-13 * r[W_SCALE_SHEAR]:
            break
    return c


@jit
def _wall_bracketed(top, U, sig, f1v, f2v, y1, y2, P, res, uscale, lin):
    """Robust fallback: nested one-dimensional bracketed solves, u_w inside ln T_w."""
    r = np.empty(NWALL)
    r[W_NU] = res[W_NU]
    l0 = math.log(max(f1v[1], 1e-300))
    a = l0 - 1.0
    b = l0 + 1.0
    o = -1.0 if top else 1.0  # orient the energy residual to increase with T_w
    ua = _solve_u(a, top, U, sig, f1v, f2v, y1, y2, P, r, uscale, lin)
    fa = o * r[W_R_ENERGY]
    ub = _solve_u(b, top, U, sig, f1v, f2v, y1, y2, P, r, uscale, lin)
    fb = o * r[W_R_ENERGY]
    for k in range(100):
        if fa <= 0.0 or a < -690.0:
            break
        a -= 4.0
        ua = _solve_u(a, top, U, sig, f1v, f2v, y1, y2, P, r, uscale, lin)
        fa = o * r[W_R_ENERGY]
    for k in range(100):
        if fb >= 0.0 or b > 50.0:
            break
        b += 4.0
        ub = _solve_u(b, top, U, sig, f1v, f2v, y1, y2, P, r, uscale, lin)
        fb = o * r[W_R_ENERGY]
    if not (fa <= 0.0 <= fb):
        return ua, math.exp(a), False
    side = 0
    c = 0.5 * (a + b)
    uc = ua
    for k in range(200):
        c = (a * fb - b * fa) / (fb - fa) if fb != fa else 0.5 * (a + b)
        if not (a < c < b):
            c = 0.5 * (a + b)
        uc = _solve_u(c, top, U, sig, f1v, f2v, y1, y2, P, r, uscale, lin)
        fc = o * r[W_R_ENERGY]
        if fc == 0.0 or (b - a) < 1e-14:
            break
        a, fa, b, fb, side = _illinois(a, fa, b, fb, c, fc, side, fc < 0.0)
        if abs(fc) <= 1e-12 * r[W_SCALE_ENERGY]:
            break
    wall_residual(uc, c, top, U, sig, f1v, f2v, y1, y2, P, res, lin)
    ok = abs(res[W_R_SHEAR]) <= 1e-9 * res[W_SCALE_SHEAR] and abs(res[W_R_ENERGY]) <= 1e-9 * res[W_SCALE_ENERGY]
    return uc, math.exp(c), ok


@jit
def _wall_newton(uw, lw, top, U, sig, f1v, f2v, y1, y2, P, res, uscale, nuw):
    """2×2 Newton iteration from (u_w, ln T_w) with a difference Jacobian; (u_w, ln T_w, ok,
    iterations). ``res`` is filled at the result; nuw starts the ν_w solves."""
    r = np.empty(NWALL)
    rp = np.empty(NWALL)
    r[W_NU] = nuw
    ok = False
    its = 0
    for it in range(30):
        its = it + 1
        wall_residual(uw, lw, top, U, sig, f1v, f2v, y1, y2, P, r, False)
        # Jacobian by differences: the residuals are smooth in (u_w, ln T_w)
        hl = 1e-7
        rp[W_NU] = r[W_NU]
        wall_residual(uw, lw + hl, top, U, sig, f1v, f2v, y1, y2, P, rp, False)
        j12 = (rp[W_R_SHEAR] - r[W_R_SHEAR]) / hl
        j22 = (rp[W_R_ENERGY] - r[W_R_ENERGY]) / hl
        if P[SW_SLIP] > 0.5:
            hu = 1e-7 * uscale
            rp[W_NU] = r[W_NU]
            wall_residual(uw + hu, lw, top, U, sig, f1v, f2v, y1, y2, P, rp, False)
            j11 = (rp[W_R_SHEAR] - r[W_R_SHEAR]) / hu
            j21 = (rp[W_R_ENERGY] - r[W_R_ENERGY]) / hu
            det = j11 * j22 - j12 * j21
            if det == 0.0 or not math.isfinite(det):
                break
            du = -(j22 * r[W_R_SHEAR] - j12 * r[W_R_ENERGY]) / det
            dl = -(-j21 * r[W_R_SHEAR] + j11 * r[W_R_ENERGY]) / det
        else:
            du = 0.0
            if j22 == 0.0 or not math.isfinite(j22):
                break
            dl = -r[W_R_ENERGY] / j22
        if not (math.isfinite(du) and math.isfinite(dl)):
            break
        if abs(dl) > 2.0:
            s = 2.0 / abs(dl)
            du *= s
            dl *= s
        uw += du
        lw += dl
        if abs(dl) < 1e-13 and abs(du) < 1e-13 * uscale:
            ok = True
            break
    res[W_NU] = r[W_NU]
    wall_residual(uw, lw, top, U, sig, f1v, f2v, y1, y2, P, res, False)
    if not ok:
        # converged to round-off even if the step test could not resolve it
        ok = abs(res[W_R_SHEAR]) <= 1e-10 * res[W_SCALE_SHEAR] and abs(res[W_R_ENERGY]) <= 1e-10 * res[W_SCALE_ENERGY]
    ok = ok and math.isfinite(uw) and math.isfinite(lw)
    return uw, lw, ok, its


@jit
def wall_solve(top, U, sig, f1v, f2v, y1, y2, P, res, guess):
    """Solve the wall conditions for (u_w, ln T_w); fills ``res`` (see wall_residual) and
    returns (u_w, T_w, ok). A 2×2 Newton iteration first; where it fails (a nearly
    discontinuous smoothed Coulomb law, a sudden jump of the wall speed) nested bracketed
    one-dimensional solves, which always converge because both residuals are monotone.

    guess: (u_w, T_w, ν_w) of a previous solve (m/s, m²/s², −): Newton starts there when
    T_w > 0 (most evaluations are near the previous one), otherwise from the nearest cell.
    The conditions have one root and Newton stops on a step below 1e-13, so a warm start
    changes the answer only at round-off; if the warm Newton fails, the cold one is tried
    before the bracketed solves, so which fallback answers does not depend on the guess.
    Non-finite inputs (a trial state whose rates overflowed) fail at once, with NaN in
    ``res``: every iteration below would run to its limit on them."""
    if not (math.isfinite(U) and math.isfinite(sig) and math.isfinite(y1) and math.isfinite(y2)
            and math.isfinite(f1v[0]) and math.isfinite(f1v[1]) and math.isfinite(f1v[2])
            and math.isfinite(f2v[0]) and math.isfinite(f2v[1]) and math.isfinite(f2v[2])):
        for k in range(res.size):
            res[k] = math.nan
        return math.nan, math.nan, False
    uw = f1v[0]
    lw = math.log(max(f1v[1], 1e-300))
    if P[SW_SLIP] < 0.5:
        uw = U
    uscale = max(abs(U), abs(f1v[0]), abs(f2v[0]), 1e-9)
    ok = False
    if guess[1] > 0.0 and math.isfinite(guess[0]) and math.isfinite(guess[1]):
        u0 = guess[0] if P[SW_SLIP] > 0.5 else U
        uw1, lw1, ok, its = _wall_newton(u0, math.log(guess[1]), top, U, sig, f1v, f2v, y1, y2, P, res, uscale,
                                         guess[2])
        if ok:
            return uw1, math.exp(lw1), True
    uw, lw, ok, its = _wall_newton(uw, lw, top, U, sig, f1v, f2v, y1, y2, P, res, uscale, guess[2])
    if ok:
        return uw, math.exp(lw), True
    uw, Tw, ok = _wall_bracketed(top, U, sig, f1v, f2v, y1, y2, P, res, uscale, False)
    if ok:
        return uw, Tw, ok
    # The quadratic through the wall and two centres can leave the energy condition
    # without a root when T is strongly curved next to the wall (a cold bed heated from
    # inside, a sudden plate jump): the extrapolated gradient then has the wrong sign for
    # every T_w. The two-point gradient is monotone in T_w, so a root always exists; it is
    # first order, but only used in such transients, never in a smooth settled state.
    return _wall_bracketed(top, U, sig, f1v, f2v, y1, y2, P, res, uscale, True)
