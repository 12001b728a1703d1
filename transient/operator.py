r"""Finite-volume operator of the fully developed layer in the mass coordinate (shared by all solvers).

The layer is cut into K cells of equal mass Δm = M/K per unit area, numbered from the
upper plate (m = 0, cell 0) to the lower wall (m = M, cell K−1). Each cell keeps its mass,
so mass is conserved exactly. Unknowns per cell: u (m/s) and w = ln T (T in m²/s²);
ν follows cell by cell from the quasi-static normal-stress balance

    p_c(ν, T) + N_f(ν) = σ_yy(m, t) = N(t) + g m.

Discrete equations (y upward, faces f = 0 … K, face 0 the upper wall, face K the lower wall)::

    Δm du_j/dt        = τ_j − τ_{j+1}
    (3/2) Δm dT_j/dt  = q_{j+1} − q_j + Π_j − Δm I_j/(ρ_p ν_j) + Δm p_c ν̇_j/(ρ_p ν_j²)

with τ = μ_c ∂u/∂y + N_f sin φ s(∂u/∂y), q = −κ ∂T/∂y − ρ_p d T^{3/2} f4 ∂ν/∂y (upward),
Π_j the collisional work μ_c (∂u/∂y)² integrated over the cell, and ν̇ from the time
derivative of the normal-stress balance (compression work).
Both source integrals over a cell are taken beyond the midpoint rule: Π_j by Simpson's
rule on the two faces and the centre, the dissipation as the fourth-order cell mean
(centre value + Δm² I''/24). Near the terminus of complete shearing γ̇ falls linearly
to zero at the lower plate, and the trapezoid split of each face's μ_c γ̇² Δy gave the
cell there 50 % too much heat; the 11-cell terminus was then 1.1 % slow, now 0.19 %.
The PT balance's collisional work then equals the momentum equation's discrete viscous
work (the trapezoid sum) to O(Δm²), not to round-off (1.6e-5 relative at 64 cells).

Interior faces: two-point gradients over the exact centre distance Δy = Δm(1/ν_j + 1/ν_{j+1})/(2ρ_p)
and face coefficients at the mean of the two cells. Walls: the wall values (u_w, T_w, ν_w)
are unknowns solved at every evaluation by a 2×2 Newton iteration so that the
material's stress and PT flux at the face, from a one-sided quadratic through the wall
and the two nearest centres, equal the Johnson–Jackson wall stress and wall energy flux
(MODEL.md §4). This keeps the wall conditions second order (MODEL.md §8).

Regularisations (documented in the README):
* thermal-speed floor: every √T (in μ_c, κ, the f4 flux, I, the wall terms) is √(T + T_floor);
  p_c uses T itself. The settled state changes by O(T_floor/T).
* Coulomb sign: s(x) = tanh(x/ε) in the bulk (x/√(x²+ε²) at the walls, see sgn_wall) with ε = ``eps_shear`` (1/s) in the bulk and
  ``eps_slip`` (m/s) at the walls; ε = 0 selects the physical branch of steady forward
  shear (∂u/∂y < 0, material slower than the lower wall and faster than the upper one).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from .closures import Nf_s, dNf_s, df1_s, f1_s, f2_s, f3_s, f4_s, f5_s, g0_s

# indices into the parameter vector P ---------------------------------------------
RHO, DIAM, ETA, ALPHA, NU0, FR, NEXP, SINPHI, GRAV, NUMIN, MONSET = range(11)
EW_B, TAND_B, PHIP_B, EW_T, TAND_T, PHIP_T = range(11, 17)
EPS_G, EPS_U, TFLOOR = 17, 18, 19
SW_FRICTION, SW_SLIP, SW_WALLENERGY, SW_GRADNU, SW_COMPRESSION = 20, 21, 22, 23, 24
MODE_VOLUME, H_TARGET, N_LAST = 25, 26, 27
SOURCES_2ND = 28
NPARAM = 29

# rows of the diagnostics array D (shape (NDIAG, max(K+1, NSCAL)))
R_NU, R_T, R_TAU, R_Q, R_HEAT, R_DISS, R_COMP, R_PC, R_NF, R_Y, R_GAMMA, R_SCAL, R_TAUF = range(13)
NDIAG = 13
# columns of the scalar row
S_N, S_NDOT, S_UWT, S_TWT, S_NUWT, S_UWB, S_TWB, S_NUWB, S_H, S_DT, S_WT, S_DB, S_WB, S_FAIL = range(14)
NSCAL = 16

jit = nb.njit(cache=True, error_model="numpy")

SQ3PI = math.sqrt(3.0) * math.pi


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
def _nf(nu, P):
    if P[SW_FRICTION] < 0.5:
        return 0.0
    return Nf_s(nu, P[FR], P[NEXP], P[NU0], P[NUMIN], P[MONSET])


@jit
def _wall_residual(uw, lw, top, U, sig, f1v, f2v, y1, y2, P, out, lin):
    """Residuals of the two wall conditions and the wall quantities; see module docstring.

    lin: use the first-order two-point wall gradient instead of the quadratic one (the
    fallback of ``wall_solve`` when the quadratic leaves the conditions without a root)."""
    rho = P[RHO]
    d = P[DIAM]
    eta = P[ETA]
    nu0 = P[NU0]
    Tw = math.exp(lw)
    sT = math.sqrt(Tw + P[TFLOOR])
    nuw = solve_nu(sig, Tw, P)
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
    nfw = _nf(nuw, P)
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
    if P[SW_WALLENERGY] > 0.5:
        Dw = SQ3PI / 4.0 * (1.0 - ew * ew) * (nuw / nu0) * g0w * rho * Tw * sT
        Ww = Cw * slip * slip if P[SW_SLIP] > 0.5 else 0.0
    else:
        Dw = 0.0
        Ww = 0.0
    r2 = q - (Dw - Ww) if top else q - (Ww - Dw)
    out[0] = r1
    out[1] = r2
    out[2] = tau
    out[3] = q
    out[4] = nuw
    out[5] = mu * Gu * Gu * y1  # collisional work in the half cell next to the wall
    out[6] = Dw
    out[7] = Ww
    out[8] = Gu
    out[11] = nfw * P[SINPHI] * sgn(Gu, P[EPS_G], -1.0)  # frictional part of tau at the wall
    # magnitudes of the terms, for a convergence test at the level of round-off: the
    # individual gradient terms count, not only the net flux (near-adiabatic walls, e_w = 1)
    gu_abs = abs(c0 * uw) + abs(c1 * f1v[0]) + abs(c2 * f2v[0])
    gT_abs = abs(c0 * Tw) + abs(c1 * f1v[1]) + abs(c2 * f2v[1])
    gn_abs = abs(c0 * nuw) + abs(c1 * f1v[2]) + abs(c2 * f2v[2])
    out[9] = abs(mu * Gu) + mu * gu_abs + nfw * (P[SINPHI] + tand) + abs(Cw * slip) + 1e-300
    out[10] = (abs(q) + Dw + Ww + rho * d * sT * f3_s(nuw, eta, nu0) * gT_abs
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
    _wall_residual(uw, lw, top, U, sig, f1v, f2v, y1, y2, P, r, lin)
    return -r[0] if top else r[0]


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
        if abs(fc) <= 1e-13 * r[9]:
            break
    return c


@jit
def _wall_bracketed(top, U, sig, f1v, f2v, y1, y2, P, res, uscale, lin):
    """Robust fallback: nested one-dimensional bracketed solves, u_w inside ln T_w."""
    r = np.empty(12)
    l0 = math.log(max(f1v[1], 1e-300))
    a = l0 - 1.0
    b = l0 + 1.0
    o = -1.0 if top else 1.0  # orient the energy residual to increase with T_w
    ua = _solve_u(a, top, U, sig, f1v, f2v, y1, y2, P, r, uscale, lin)
    fa = o * r[1]
    ub = _solve_u(b, top, U, sig, f1v, f2v, y1, y2, P, r, uscale, lin)
    fb = o * r[1]
    for k in range(100):
        if fa <= 0.0 or a < -690.0:
            break
        a -= 4.0
        ua = _solve_u(a, top, U, sig, f1v, f2v, y1, y2, P, r, uscale, lin)
        fa = o * r[1]
    for k in range(100):
        if fb >= 0.0 or b > 50.0:
            break
        b += 4.0
        ub = _solve_u(b, top, U, sig, f1v, f2v, y1, y2, P, r, uscale, lin)
        fb = o * r[1]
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
        fc = o * r[1]
        if fc == 0.0 or (b - a) < 1e-14:
            break
        a, fa, b, fb, side = _illinois(a, fa, b, fb, c, fc, side, fc < 0.0)
        if abs(fc) <= 1e-12 * r[10]:
            break
    _wall_residual(uc, c, top, U, sig, f1v, f2v, y1, y2, P, res, lin)
    ok = abs(res[0]) <= 1e-9 * res[9] and abs(res[1]) <= 1e-9 * res[10]
    return uc, math.exp(c), ok


@jit
def wall_solve(top, U, sig, f1v, f2v, y1, y2, P, res):
    """Solve the wall conditions for (u_w, ln T_w); fills ``res`` (see _wall_residual) and
    returns (u_w, T_w, ok). A 2×2 Newton iteration first; where it fails (a nearly
    discontinuous smoothed Coulomb law, a sudden jump of the wall speed) nested bracketed
    one-dimensional solves, which always converge because both residuals are monotone."""
    uw = f1v[0]
    lw = math.log(max(f1v[1], 1e-300))
    if P[SW_SLIP] < 0.5:
        uw = U
    r = np.empty(12)
    rp = np.empty(12)
    ok = False
    uscale = max(abs(U), abs(f1v[0]), abs(f2v[0]), 1e-9)
    for it in range(30):
        _wall_residual(uw, lw, top, U, sig, f1v, f2v, y1, y2, P, r, False)
        # Jacobian by differences: the residuals are smooth in (u_w, ln T_w)
        hl = 1e-7
        _wall_residual(uw, lw + hl, top, U, sig, f1v, f2v, y1, y2, P, rp, False)
        j12 = (rp[0] - r[0]) / hl
        j22 = (rp[1] - r[1]) / hl
        if P[SW_SLIP] > 0.5:
            hu = 1e-7 * uscale
            _wall_residual(uw + hu, lw, top, U, sig, f1v, f2v, y1, y2, P, rp, False)
            j11 = (rp[0] - r[0]) / hu
            j21 = (rp[1] - r[1]) / hu
            det = j11 * j22 - j12 * j21
            if det == 0.0 or not math.isfinite(det):
                break
            du = -(j22 * r[0] - j12 * r[1]) / det
            dl = -(-j21 * r[0] + j11 * r[1]) / det
        else:
            du = 0.0
            if j22 == 0.0 or not math.isfinite(j22):
                break
            dl = -r[1] / j22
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
    _wall_residual(uw, lw, top, U, sig, f1v, f2v, y1, y2, P, res, False)
    if not ok:
        # converged to round-off even if the step test could not resolve it
        ok = abs(res[0]) <= 1e-10 * res[9] and abs(res[1]) <= 1e-10 * res[10]
    if ok and math.isfinite(uw) and math.isfinite(lw):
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


@jit
def _cell_work(j, K, pf, gam, nu, T, dm, P):
    """Collisional work ∫ μ_c γ̇² dy over cell j (W/m²) from the face values pf = μ_c γ̇²
    (W/m³) and gam = γ̇ (1/s; faces j and j+1 bound the cell). Simpson's rule on the two
    faces and the centre, with μ_c at the centre from the cell's own T and ν and γ̇ there
    the mean of the face values. The trapezoid split of each face's μ_c γ̇² Δy half and
    half between its cells (P[SOURCES_2ND], kept for comparison) gave the cell at the
    lower plate 50 % too much heat where γ̇ falls linearly to zero there (1/2 against
    the exact 1/3 of μ_c a² h³), and the 11-cell terminus came out 1.1 % slow (0.19 %
    with this rule and :func:`_cell_dissipation`)."""
    rho = P[RHO]
    if P[SOURCES_2ND] > 0.5:
        hw = 0.5 * dm / (rho * nu[j])  # the half cell next to a wall face
        w = pf[0] * hw if j == 0 else 0.25 * pf[j] * dm / rho * (1.0 / nu[j - 1] + 1.0 / nu[j])
        if j == K - 1:
            w += pf[K] * hw
        else:
            w += 0.25 * pf[j + 1] * dm / rho * (1.0 / nu[j] + 1.0 / nu[j + 1])
        return w
    hj = dm / (rho * nu[j])
    gc = 0.5 * (gam[j] + gam[j + 1])
    muc = rho * P[DIAM] * math.sqrt(T[j] + P[TFLOOR]) * f2_s(nu[j], P[ETA], P[ALPHA], P[NU0])
    return hj * (pf[j] + 4.0 * muc * gc * gc + pf[j + 1]) / 6.0


@jit
def _e_diss(nu, T, P):
    """Collisional dissipation per unit mass f5 T^{3/2}/(d ν) (W/kg) at (ν, T)."""
    return f5_s(nu, P[ETA], P[NU0]) * T * math.sqrt(T + P[TFLOOR]) / (P[DIAM] * nu)


@jit
def _cell_dissipation(j, K, e, ewall, P):
    """Mean dissipation per unit mass over cell j (W/kg), fourth order: the centre value
    e[j] (W/kg, from :func:`_e_diss`) plus Δm² e''/24, with e'' from the neighbouring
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


@jit
def add_remap(u, T, dm, Mdot, Ub, Tin, du, dw):
    """Add the remap through the moving faces of a layer whose mass changes at Mdot
    (kg m⁻² s⁻¹) to the rates du (m/s²) and dw = d(ln T)/dt (1/s); see :func:`evaluate`.

    For cell j, A_j = ṁ_{j+1}(φ_up − φ_j) − ṁ_j(φ_up − φ_j) with ṁ_f = (f/K) Mdot the upward
    mass flux through face f and φ_up the upwind value (the locked material below the
    layer enters at u = Ub, T = Tin)."""
    K = u.size
    for j in range(K):
        mb = (j + 1) * Mdot / K
        mt = j * Mdot / K
        if j == K - 1:
            ub_up = Ub if mb > 0.0 else u[j]
            Tb_up = Tin if mb > 0.0 else T[j]
        else:
            ub_up = u[j + 1] if mb > 0.0 else u[j]
            Tb_up = T[j + 1] if mb > 0.0 else T[j]
        ut_up = u[j] if mt > 0.0 else (u[j - 1] if j > 0 else u[j])
        Tt_up = T[j] if mt > 0.0 else (T[j - 1] if j > 0 else T[j])
        du[j] += (mb * (ub_up - u[j]) - mt * (ut_up - u[j])) / dm
        dw[j] += (mb * (Tb_up - T[j]) - mt * (Tt_up - T[j])) / dm / T[j]


@jit
def evaluate(u, w, dm, N, Ndot, Ub, Ut, P, du, dw, D, Mdot=0.0, Tin=0.0):
    """Rates du/dt (m/s²) and d(ln T)/dt (1/s) of all cells; diagnostics into D.

    u, w: cell velocities (m/s) and ln T; dm: cell mass (kg/m²); N: load on the upper
    plate (Pa; in volume mode only the start of the iteration for N); Ndot: dN/dt (Pa/s,
    load mode); Ub, Ut: lower- and upper-wall velocities (m/s). Returns False if a wall or
    the volume constraint could not be solved (then the rates are not to be trusted).

    Mdot (kg m⁻² s⁻¹): rate of change of the layer's mass when its lower wall is the
    surface of a locked layer (yield > 0, redeposition < 0). The cells then stretch with
    the layer (cell f's lower face moves with ξ_f = f/K of the mass), and the mass that
    crosses the moving faces carries its u and T with it (first-order upwind; material
    that yields enters at the lower-wall speed Ub with temperature Tin, m²/s²). This remap
    term vanishes in every steady state.
    """
    K = u.size
    for j in range(K):
        if not (math.isfinite(u[j]) and math.isfinite(w[j])):
            # a trial state of the stepper left the finite numbers: fail at once instead of
            # letting every iteration below run to its limit
            for i in range(K):
                du[i] = math.nan
                dw[i] = math.nan
            return False
    rho = P[RHO]
    d = P[DIAM]
    eta = P[ETA]
    nu0 = P[NU0]
    alpha = P[ALPHA]
    g = P[GRAV]
    Tf = P[TFLOOR]
    sinphi = P[SINPHI]
    nu = D[R_NU]
    T = D[R_T]
    for j in range(K):
        T[j] = math.exp(w[j])
    ok = True
    M = dm * K
    if P[MODE_VOLUME] > 0.5:
        # N such that Σ Δm/(ρ_p ν_j) = H_target; Newton on ln N with bisection safeguard.
        # ln N is bounded below by −50: a sample shorter than H_target even at N → 0 (cold,
        # settled under its own weight) keeps N = e^-50 Pa and H < H_target (run.py reports
        # the gap); the constraint is then not met, by design rather than by failure
        lN = math.log(P[N_LAST]) if P[N_LAST] > 0.0 else math.log(max(N, 1e-3))
        lo = -50.0
        hi = 50.0
        conv = False
        for it in range(100):
            Nn = math.exp(lN)
            H = 0.0
            dH = 0.0
            for j in range(K):
                s = Nn + g * (j + 0.5) * dm
                nj = solve_nu(s, T[j], P)
                nu[j] = nj
                H += dm / (rho * nj)
                dH -= dm / (rho * nj * nj) / dsigma_dnu(nj, T[j], P) * Nn
            F = H - P[H_TARGET]
            if F > 0.0:
                lo = lN  # too high: more load needed
            else:
                hi = lN
            step = -F / dH if dH < 0.0 else 0.0
            lnew = lN + step
            if not (lo < lnew < hi) or step == 0.0:
                lnew = 0.5 * (lo + hi)
            if abs(lnew - lN) < 1e-14:
                lN = lnew
                conv = True
                break
            lN = lnew
        N = math.exp(lN)
        P[N_LAST] = N
        if not conv:
            ok = False
    for j in range(K):
        nu[j] = solve_nu(N + g * (j + 0.5) * dm, T[j], P)
    tau = D[R_TAU]
    q = D[R_Q]
    heat = D[R_HEAT]
    gam = D[R_GAMMA]
    pf = np.empty(K + 1)  # collisional power density μ_c (∂u/∂y)² at the faces (W/m³)
    # interior faces
    for f in range(1, K):
        a = f - 1
        b = f
        dy = 0.5 * dm / rho * (1.0 / nu[a] + 1.0 / nu[b])
        Tfc = 0.5 * (T[a] + T[b])
        nfc = 0.5 * (nu[a] + nu[b])
        sT = math.sqrt(Tfc + Tf)
        gm = (u[a] - u[b]) / dy
        gam[f] = gm
        mu = rho * d * sT * f2_s(nfc, eta, alpha, nu0)
        D[R_TAUF, f] = _nf(nfc, P) * sinphi * sgn(gm, P[EPS_G], -1.0)
        tau[f] = mu * gm + D[R_TAUF, f]
        qq = -rho * d * sT * f3_s(nfc, eta, nu0) * (T[a] - T[b]) / dy
        if P[SW_GRADNU] > 0.5:
            qq -= rho * d * Tfc * sT * f4_s(nfc, eta, nu0) * (nu[a] - nu[b]) / dy
        q[f] = qq
        pf[f] = mu * gm * gm
    # walls
    res = np.empty(12)
    ediss = np.empty(2)
    c1 = np.empty(3)
    c2 = np.empty(3)
    S = D[R_SCAL]
    for top in (True, False):
        if top:
            i1, i2, U, sig = 0, 1, Ut, N
        else:
            i1, i2, U, sig = K - 1, K - 2, Ub, N + g * M
        c1[0] = u[i1]
        c1[1] = T[i1]
        c1[2] = nu[i1]
        c2[0] = u[i2]
        c2[1] = T[i2]
        c2[2] = nu[i2]
        y1 = 0.5 * dm / (rho * nu[i1])
        y2 = y1 + 0.5 * dm / rho * (1.0 / nu[i1] + 1.0 / nu[i2])
        uw, Tw, wok = wall_solve(top, U, sig, c1, c2, y1, y2, P, res)
        ok = ok and wok
        fidx = 0 if top else K
        tau[fidx] = res[2]
        D[R_TAUF, fidx] = res[11]
        q[fidx] = res[3]
        pf[fidx] = res[5] / y1
        # dissipation per unit mass at the wall (W/kg), for the cell integral below
        ediss[0 if top else 1] = _e_diss(res[4], Tw, P)
        gam[fidx] = res[8]
        if top:
            S[S_UWT], S[S_TWT], S[S_NUWT], S[S_DT], S[S_WT] = uw, Tw, res[4], res[6], res[7]
        else:
            S[S_UWB], S[S_TWB], S[S_NUWB], S[S_DB], S[S_WB] = uw, Tw, res[4], res[6], res[7]
    ecell = np.empty(K)
    for j in range(K):
        heat[j] = _cell_work(j, K, pf, gam, nu, T, dm, P)
        ecell[j] = _e_diss(nu[j], T[j], P)
    # cell balances
    H = 0.0
    wsum = 0.0
    asum = 0.0
    for j in range(K):
        nj = nu[j]
        Tj = T[j]
        sT = math.sqrt(Tj + Tf)
        du[j] = (tau[j] - tau[j + 1]) / dm
        diss = dm * _cell_dissipation(j, K, ecell, ediss, P)
        D[R_DISS, j] = diss
        E = q[j + 1] - q[j] + heat[j] - diss
        pc = rho * f1_s(nj, eta, nu0) * Tj
        D[R_PC, j] = pc
        D[R_NF, j] = _nf(nj, P)
        signu = dsigma_dnu(nj, Tj, P)
        c = pc / (rho * nj * nj * signu) if P[SW_COMPRESSION] > 0.5 else 0.0
        den = 1.5 + c * rho * f1_s(nj, eta, nu0)
        # Tdot = a + b Ndot; in volume mode Ndot follows from dH/dt = 0
        a_j = E / dm / den
        b_j = c / den
        dw[j] = a_j  # provisional, completed below
        D[R_COMP, j] = b_j  # provisional storage of b_j
        H += dm / (rho * nj)
        wj = 1.0 / (nj * nj * signu)
        fr1 = rho * f1_s(nj, eta, nu0)
        wsum += wj * (1.0 - fr1 * b_j)
        asum += wj * fr1 * a_j
    if P[MODE_VOLUME] > 0.5:
        Ndot = asum / wsum if P[SW_COMPRESSION] > 0.5 else 0.0
    for j in range(K):
        b_j = D[R_COMP, j]
        Tdot = dw[j] + b_j * Ndot
        nj = nu[j]
        signu = dsigma_dnu(nj, T[j], P)
        nudot = (Ndot - rho * f1_s(nj, eta, nu0) * Tdot) / signu
        D[R_COMP, j] = dm * D[R_PC, j] * nudot / (rho * nj * nj) if P[SW_COMPRESSION] > 0.5 else 0.0
        dw[j] = Tdot / T[j]
    if Mdot != 0.0:
        add_remap(u, T, dm, Mdot, Ub, Tin, du, dw)
    # heights of the cell centres above the lower wall
    yacc = 0.0
    for j in range(K - 1, -1, -1):
        D[R_Y, j] = yacc + 0.5 * dm / (rho * nu[j])
        yacc += dm / (rho * nu[j])
    S[S_N] = N
    S[S_NDOT] = Ndot
    S[S_H] = H
    S[S_FAIL] = 0.0 if ok else 1.0
    return ok


def new_diag(K: int) -> np.ndarray:
    """Work array for :func:`evaluate` (rows R_*, one column per face)."""
    return np.zeros((NDIAG, max(K + 1, NSCAL)))
