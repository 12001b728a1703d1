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
(:mod:`transient.discrete.walls`). This keeps the wall conditions second order.

Regularisations (docs/numerics.md):
* thermal-speed floor: every √T (in μ_c, κ, the f4 flux, I, the wall terms) is √(T + T_floor);
  p_c uses T itself. The settled state changes by O(T_floor/T).
* Coulomb sign: s(x) = tanh(x/ε) in the bulk (x/√(x²+ε²) at the walls, see sgn_wall) with ε = ``eps_shear`` (1/s) in the bulk and
  ``eps_slip`` (m/s) at the walls; ε = 0 selects the physical branch of steady forward
  shear (∂u/∂y < 0, material slower than the lower wall and faster than the upper one).
"""

from __future__ import annotations

import math

import numpy as np

from ..physics.closures import f1_g, f1_s, g0_s, transport_s
from ..physics.compiled import jit
from .coulomb import sgn
from .faces import interior_face
from .layout import *  # noqa: F401,F403  (the index names are part of this module's interface)
from .layout import (R_SIGKEY, R_TKEY, R_WALL_BOTTOM, R_WALL_TOP, WK_RES, WK_STATE, WK_TW, WK_UW)
from .layout import (ALPHA, DIAM, EPS_G, ETA, GRAV, H_TARGET, MODE_VOLUME, N_LAST, NDIAG, NSCAL, NU0, R_COMP,
                     R_DISS, R_GAMMA, R_HEAT, R_NF, R_NU, R_PC, R_Q, R_SCAL, R_T, R_TAU, R_TAUF, R_Y, RHO,
                     S_DB, S_DT, S_FAIL, S_H, S_N, S_NDOT, S_NUWB, S_NUWT, S_TWB, S_TWT, S_UWB, S_UWT, S_WB,
                     S_WT, SINPHI, SW_COMPRESSION, SW_GRADNU, TFLOOR)
from .normal_stress import balance_xf, dsigma_dnu, frictional_stress, load_for_height, solve_nu_warm
from .sources import cell_dissipation, cell_work, cell_work_g, dissipation_per_mass, dissipation_per_mass_g
from .walls import (NWALL, W_DISS, W_DUDY, W_NU, W_Q, W_SLIPWORK, W_TAU, W_TAUF, W_WORK,
                    wall_solve)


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
def face_fluxes(u, T, nu, dm, Ub, Ut, sig_top, sig_bottom, P, D):
    """Shear stress, PT flux and shear rate at every face, and the collisional work and
    dissipation of every cell, of cells with velocities u (m/s), temperatures T (m²/s²),
    solids fractions nu and mass dm (kg/m²); Ub, Ut: lower- and upper-wall velocities (m/s);
    sig_top, sig_bottom: the normal stress (Pa) at which the wall values ν_w are solved.
    Writes the rows R_TAU, R_TAUF, R_Q, R_GAMMA (faces), R_HEAT, R_DISS (cells, W/m²) and
    the wall scalars of D; returns False if a wall solve did not converge. Shared by the
    quasi-static operator (:func:`evaluate`) and the one with vertical inertia
    (:mod:`transient.discrete.inertial`), which differ only in where ν comes from."""
    K = u.size
    rho = P[RHO]
    d = P[DIAM]
    eta = P[ETA]
    nu0 = P[NU0]
    alpha = P[ALPHA]
    Tf = P[TFLOOR]
    sinphi = P[SINPHI]
    tau = D[R_TAU]
    q = D[R_Q]
    heat = D[R_HEAT]
    gam = D[R_GAMMA]
    pf = np.empty(K + 1)  # collisional power density μ_c (∂u/∂y)² at the faces (W/m³)
    # interior faces
    for f in range(1, K):
        a = f - 1
        b = f
        dy, Tfc, nfc, sT = interior_face(a, b, dm, rho, nu, T, Tf)
        gm = (u[a] - u[b]) / dy
        gam[f] = gm
        f2, f3, f4 = transport_s(nfc, eta, alpha, nu0)
        mu = rho * d * sT * f2
        D[R_TAUF, f] = frictional_stress(nfc, P) * sinphi * sgn(gm, P[EPS_G], -1.0)
        tau[f] = mu * gm + D[R_TAUF, f]
        qq = -rho * d * sT * f3 * (T[a] - T[b]) / dy
        if P[SW_GRADNU] > 0.5:
            qq -= rho * d * Tfc * sT * f4 * (nu[a] - nu[b]) / dy
        q[f] = qq
        pf[f] = mu * gm * gm
    # walls
    res = np.empty(NWALL)
    ediss = np.empty(2)
    c1 = np.empty(3)
    c2 = np.empty(3)
    guess = np.empty(3)
    S = D[R_SCAL]
    ok = True
    for top in (True, False):
        if top:
            i1, i2, U, sig = 0, 1, Ut, sig_top
        else:
            i1, i2, U, sig = K - 1, K - 2, Ub, sig_bottom
        c1[0] = u[i1]
        c1[1] = T[i1]
        c1[2] = nu[i1]
        c2[0] = u[i2]
        c2[1] = T[i2]
        c2[2] = nu[i2]
        y1 = 0.5 * dm / (rho * nu[i1])
        y2 = y1 + 0.5 * dm / rho * (1.0 / nu[i1] + 1.0 / nu[i2])
        # the wall solve: its last result where its inputs are bitwise unchanged, otherwise
        # Newton from this work array's previous wall values
        WK = D[R_WALL_TOP] if top else D[R_WALL_BOTTOM]
        same = (WK[WK_STATE] > 0.5 and WK[0] == U and WK[1] == sig and WK[2] == c1[0] and WK[3] == c1[1]
                and WK[4] == c1[2] and WK[5] == c2[0] and WK[6] == c2[1] and WK[7] == c2[2] and WK[8] == y1
                and WK[9] == y2)
        if same:
            uw, Tw, wok = WK[WK_UW], WK[WK_TW], WK[WK_STATE] > 1.5
            for k in range(NWALL):
                res[k] = WK[WK_RES + k]
        else:
            if top:
                guess[0], guess[1], guess[2] = S[S_UWT], S[S_TWT], S[S_NUWT]
            else:
                guess[0], guess[1], guess[2] = S[S_UWB], S[S_TWB], S[S_NUWB]
            uw, Tw, wok = wall_solve(top, U, sig, c1, c2, y1, y2, P, res, guess)
            WK[0], WK[1], WK[2], WK[3], WK[4] = U, sig, c1[0], c1[1], c1[2]
            WK[5], WK[6], WK[7], WK[8], WK[9] = c2[0], c2[1], c2[2], y1, y2
            WK[WK_UW], WK[WK_TW], WK[WK_STATE] = uw, Tw, 2.0 if wok else 1.0
            for k in range(NWALL):
                WK[WK_RES + k] = res[k]
        ok = ok and wok
        fidx = 0 if top else K
        tau[fidx] = res[W_TAU]
        D[R_TAUF, fidx] = res[W_TAUF]
        q[fidx] = res[W_Q]
        pf[fidx] = res[W_WORK] / y1
        # dissipation per unit mass at the wall (W/kg), for the cell integral below
        ediss[0 if top else 1] = dissipation_per_mass(res[W_NU], Tw, P)
        gam[fidx] = res[W_DUDY]
        if top:
            S[S_UWT], S[S_TWT], S[S_NUWT], S[S_DT], S[S_WT] = uw, Tw, res[W_NU], res[W_DISS], res[W_SLIPWORK]
        else:
            S[S_UWB], S[S_TWB], S[S_NUWB], S[S_DB], S[S_WB] = uw, Tw, res[W_NU], res[W_DISS], res[W_SLIPWORK]
    ecell = np.empty(K)
    for j in range(K):
        g = g0_s(nu[j], nu0)  # one cube root for both sources (powers were a tenth of the stepping)
        heat[j] = cell_work_g(j, K, pf, gam, nu, T, dm, P, g)
        ecell[j] = dissipation_per_mass_g(nu[j], T[j], P, g)
    for j in range(K):
        D[R_DISS, j] = dm * cell_dissipation(j, K, ecell, ediss, P)
    return ok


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
    eta = P[ETA]
    nu0 = P[NU0]
    g = P[GRAV]
    nu = D[R_NU]
    T = D[R_T]
    for j in range(K):
        T[j] = math.exp(w[j])
    ok = True
    M = dm * K
    if P[MODE_VOLUME] > 0.5:
        # N such that the cells fill H_target; started from the last evaluation's N
        s0 = math.log(P[N_LAST]) if P[N_LAST] > 0.0 else math.log(max(N, 1e-3))
        lN, conv = load_for_height(T[:K], dm, s0, P, P[H_TARGET], nu)
        N = math.exp(lN)
        P[N_LAST] = N
        if not conv:
            ok = False
        for j in range(K):
            D[R_SIGKEY, j] = -1.0  # ν now belongs to the iteration's last N, not to a key
    # ν from the balance: kept exactly where (σ, T) is bitwise that of its last solve (so a
    # difference Jacobian sees no noise from the ν solves of the cells it does not perturb),
    # otherwise solved from this work array's previous ν (the last evaluation's, which most
    # evaluations are near; the same root to a few ulps)
    sigk = D[R_SIGKEY]
    tk = D[R_TKEY]
    for j in range(K):
        sig_j = N + g * (j + 0.5) * dm
        if not (sigk[j] == sig_j and tk[j] == T[j] and 0.0 < nu[j] < nu0):
            nu[j] = solve_nu_warm(sig_j, T[j], P, nu[j])
            sigk[j] = sig_j
            tk[j] = T[j]
    ok = face_fluxes(u, T, nu, dm, Ub, Ut, N, N + g * M, P, D) and ok
    tau = D[R_TAU]
    q = D[R_Q]
    heat = D[R_HEAT]
    S = D[R_SCAL]
    # cell balances
    dsig = np.empty(K)  # ∂σ/∂ν per cell (Pa)
    fr1c = np.empty(K)  # ρ_p f1 per cell (kg/m³): p_c = ρ_p f1 T
    H = 0.0
    wsum = 0.0
    asum = 0.0
    for j in range(K):
        nj = nu[j]
        Tj = T[j]
        du[j] = (tau[j] - tau[j + 1]) / dm
        diss = D[R_DISS, j]
        E = q[j + 1] - q[j] + heat[j] - diss
        x = (nj / nu0) ** (1.0 / 3.0)  # one cube root for f1 and ∂σ/∂ν
        fr1 = rho * f1_g(nj, eta, 1.0 / (1.0 - x))
        pc = fr1 * Tj
        D[R_PC, j] = pc
        # ∂σ/∂ν and N_f from one balance (its N_f is frictional_stress's, but for a NaN ν)
        _tot, signu, nf = balance_xf(nj, math.log(nu0 - nj), Tj, P, x)
        D[R_NF, j] = nf if nj == nj else frictional_stress(nj, P)
        dsig[j] = signu
        fr1c[j] = fr1
        c = pc / (rho * nj * nj * signu) if P[SW_COMPRESSION] > 0.5 else 0.0
        den = 1.5 + c * fr1
        # Tdot = a + b Ndot; in volume mode Ndot follows from dH/dt = 0
        a_j = E / dm / den
        b_j = c / den
        dw[j] = a_j  # provisional, completed below
        D[R_COMP, j] = b_j  # provisional storage of b_j
        H += dm / (rho * nj)
        wj = 1.0 / (nj * nj * signu)
        wsum += wj * (1.0 - fr1 * b_j)
        asum += wj * fr1 * a_j
    if P[MODE_VOLUME] > 0.5:
        Ndot = asum / wsum if P[SW_COMPRESSION] > 0.5 else 0.0
    for j in range(K):
        b_j = D[R_COMP, j]
        Tdot = dw[j] + b_j * Ndot
        nj = nu[j]
        nudot = (Ndot - fr1c[j] * Tdot) / dsig[j]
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
