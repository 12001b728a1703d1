r"""Finite-volume operator of the layer with vertical inertia (docs/model.md §12, docs/numerics.md §14).

The cells are those of :mod:`transient.discrete.operator` (K cells of equal mass Δm in the
mass coordinate, cell 0 at the upper plate), but ν is no longer solved from the
quasi-static normal-stress balance: it is a state variable, and the vertical velocity v
is an unknown on the faces (a staggered grid). Unknowns per cell j: u_j (m/s),
w_j = ln T_j, z_j = ln(ν0 − ν_j) and v_j, the vertical velocity of face j (the upper face
of cell j; face 0 is the upper plate, v_0 = V = dH/dt; face K, the lower plate, has v = 0).

Discrete equations (σ compressive positive; h_j = Δm/(ρ_p ν_j) the cell thickness,
ḣ_j = v_j − v_{j+1} its rate, i.e. ∂v/∂y = ḣ_j/h_j in the cell)::

    Δm du_j/dt            = τ_j − τ_{j+1}
    (3/2) Δm dT_j/dt      = q_{j+1} − q_j + Π_j − Δm I_j/(ρ_p ν_j) − p_c,j ḣ_j + ζ_j ḣ_j²/h_j
    dz_j/dt               = ν_j ḣ_j / ((ν0 − ν_j) h_j)                 (mass: dh_j/dt = ḣ_j)
    (M_p + Δm/2) dv_0/dt  = σ_0 − N(t) − (M_p + Δm/2) g                (upper plate, half cell)
    Δm dv_f/dt            = σ_f − σ_{f−1} − Δm g,   f = 1 … K−1
    σ_j = p_c(ν_j, T_j) + N_f(ν_j) − ζ_j ḣ_j/h_j,   ζ = η μ_b + (4/3) μ_c = ρ_p d √(T+T_floor) fζ(ν)

τ, q, Π and the dissipation are those of the quasi-static operator, computed by the same
code (:func:`transient.discrete.operator.face_fluxes`) from the state's ν. The wall values
ν_w of the Johnson–Jackson conditions are solved at the rate-independent normal stress
p_c + N_f extrapolated linearly from the two cells next to the wall (in a state at rest
this is exactly N + M_p g at the top and N + M_p g + g M at the bottom, the quasi-static
values; where the linear extrapolation is not positive, in a violent transient, the
log-linear one, which always is). The normal stress on the lower plate follows from its
half cell, which does not move: N_lower = σ_{K−1} + g Δm/2.

Every cell keeps its mass, so mass is exact; the momentum node sums telescope, so the
vertical momentum budget dP_y/dt = N_lower − N − (M + M_p) g is an identity of the
operator, and the compression and bulk-viscous terms of the PT balance are exactly the
work that the vertical motion loses (dK_y/dt = Σ (p_c + N_f) ḣ − Σ ζ ḣ²/h − N V − g P_y).
In a state at rest (v = 0) the equations reduce to the quasi-static balance: its settled
states are those of :func:`transient.discrete.operator.evaluate`.
"""

from __future__ import annotations

import math

import numpy as np

from ..physics.closures import f1_s, fzeta_s
from ..physics.compiled import jit
from .jacobian import block_to_sparse, du_step
from .layout import (DIAM, ETA, ALPHA, GRAV, NDIAG, NSCAL, NU0, R_COMP, R_DISS, R_HEAT, R_NF, R_NU, R_PC, R_Q,
                     R_SCAL, R_T, R_TAU, R_Y, RHO, S_FAIL, S_H, S_N, S_NDOT, SW_COMPRESSION, TFLOOR, Diagnostics)
from .normal_stress import balance, frictional_stress, solve_nu
from .operator import face_fluxes

# rows of the diagnostics array beyond those of the quasi-static layout
R_SIG, R_V, R_DV, R_DZ, R_BULK, R_ZETA, R_HC, R_HDOT, R_SEL = range(NDIAG, NDIAG + 9)
NDIAG_INERTIAL = NDIAG + 9
#: velocity scale of the difference steps of v in the Jacobian (m/s; the step is 1e-7 of it
#: or of |v|): the rates are linear in v except for the bulk-viscous heating ζ ḣ²/h, whose
#: curvature makes a relative error ζ h_v/(h p_c) ~ 1e-6 at this step, while a step 100 times
#: smaller lost 1e-4 of ∂(d ln T/dt)/∂v to the cancellation in the PT balance
V_REF = 0.1


@jit
def wall_stress(s1, s2):
    """Rate-independent normal stress (Pa) at a wall from its values s1, s2 in the first
    and second cell from it (centres at ½ and 3/2 of a cell's mass): linear extrapolation,
    exact for the linear overburden of a state at rest, or log-linear where the linear
    value is not positive (s1^{3/2}/s2^{1/2}, also second order, always positive)."""
    s = 1.5 * s1 - 0.5 * s2
    if s > 0.0:
        return s
    return math.exp(1.5 * math.log(s1) - 0.5 * math.log(s2))


@jit
def evaluate(u, w, z, v, dm, N, Ub, Ut, Mp, P, du, dw, dz, dv, D):
    """Rates du/dt (m/s²), d ln T/dt (1/s), dz/dt (1/s) and dv/dt (m/s²) of all cells and
    faces; diagnostics into D (rows of :func:`new_diag`). u, w, z: per cell (m/s, ln T,
    ln(ν0 − ν)); v: vertical velocity of faces 0 … K−1 (m/s; face K, the lower plate, is
    at rest); dm: cell mass (kg/m²); N: external load on the upper plate (Pa); Ub, Ut:
    lower- and upper-wall x-velocities (m/s); Mp: mass of the upper plate (kg/m²).
    Returns False where a wall could not be solved or the state is not finite or has
    ν ≤ 0 (then the rates are NaN)."""
    K = u.size
    nu0 = P[NU0]
    lnu0 = math.log(nu0)
    for j in range(K):
        if not (math.isfinite(u[j]) and math.isfinite(w[j]) and math.isfinite(z[j]) and math.isfinite(v[j])
                and z[j] < lnu0):
            du[:] = math.nan
            dw[:] = math.nan
            dz[:] = math.nan
            dv[:] = math.nan
            D[R_SCAL, S_FAIL] = 1.0
            return False
    rho = P[RHO]
    d = P[DIAM]
    eta = P[ETA]
    alpha = P[ALPHA]
    g = P[GRAV]
    Tf = P[TFLOOR]
    comp_on = P[SW_COMPRESSION] > 0.5
    nu = D[R_NU]
    T = D[R_T]
    sel = D[R_SEL]
    hc = D[R_HC]
    hdot = D[R_HDOT]
    sig = D[R_SIG]
    zeta = D[R_ZETA]
    H = 0.0
    for j in range(K):
        T[j] = math.exp(w[j])
        ez = math.exp(z[j])
        nu[j] = nu0 - ez
        hc[j] = dm / (rho * nu[j])
        H += hc[j]
        hdot[j] = v[j] - (v[j + 1] if j + 1 < K else 0.0)
        sel[j] = balance(nu[j], z[j], T[j], P)[0]
        zeta[j] = rho * d * math.sqrt(T[j] + Tf) * fzeta_s(nu[j], eta, alpha, nu0)
        sig[j] = sel[j] - zeta[j] * hdot[j] / hc[j]
        dz[j] = nu[j] * hdot[j] / (ez * hc[j])
    ok = face_fluxes(u, T, nu, dm, Ub, Ut, wall_stress(sel[0], sel[1]), wall_stress(sel[K - 1], sel[K - 2]), P, D)
    tau = D[R_TAU]
    q = D[R_Q]
    for j in range(K):
        du[j] = (tau[j] - tau[j + 1]) / dm
        pc = rho * f1_s(nu[j], eta, nu0) * T[j]
        D[R_PC, j] = pc
        D[R_NF, j] = frictional_stress(nu[j], P)
        comp = -pc * hdot[j] if comp_on else 0.0
        bulk = zeta[j] * hdot[j] * hdot[j] / hc[j]
        D[R_COMP, j] = comp
        D[R_BULK, j] = bulk
        E = q[j + 1] - q[j] + D[R_HEAT, j] - D[R_DISS, j] + comp + bulk
        dw[j] = E / (1.5 * dm) / T[j]
    m0 = Mp + 0.5 * dm
    dv[0] = (sig[0] - N) / m0 - g
    for f in range(1, K):
        dv[f] = (sig[f] - sig[f - 1]) / dm - g
    for f in range(K):
        D[R_V, f] = v[f]
        D[R_DV, f] = dv[f]
        D[R_DZ, f] = dz[f]
    D[R_V, K] = 0.0
    D[R_DV, K] = 0.0
    yacc = 0.0
    for j in range(K - 1, -1, -1):
        D[R_Y, j] = yacc + 0.5 * hc[j]
        yacc += hc[j]
    S = D[R_SCAL]
    S[S_N] = N
    S[S_NDOT] = 0.0
    S[S_H] = H
    S[S_FAIL] = 0.0 if ok else 1.0
    return ok


@jit
def equilibrium(T, dm, sigma_top, P, z):
    """z = ln(ν0 − ν) of cells at rest (kg/m² each, temperatures T in m²/s²) under the
    normal stress sigma_top (Pa) at the upper plate: the quasi-static balance
    p_c + N_f = sigma_top + g (j + ½) Δm, solved by :func:`normal_stress.solve_nu`."""
    for j in range(T.size):
        nu = solve_nu(sigma_top + P[GRAV] * (j + 0.5) * dm, T[j], P)
        z[j] = math.log(P[NU0] - nu)


@jit
def block_jacobian(y, dm, N, Ub, Ut, Mp, P, D, uscale):
    """Rates F (4K) of y = [u, ln T, z, v] (each of length K) and the blocks
    J[a, b, i, k] = ∂F_a[i]/∂y_b[i + k − 1] of the block-tridiagonal Jacobian (variables
    a, b: 0 = u, 1 = ln T, 2 = z, 3 = v; the rates of a cell and of its upper face depend
    only on the cell, its two neighbours and their faces): three colour groups of cells
    per variable, 12 evaluations besides the base one. Steps: u as the quasi-static
    Jacobian (:func:`transient.discrete.jacobian.du_step`), 1e-7 max(|x|, 1) in ln T and z,
    1e-7 max(|v|, V_REF) in v."""
    K = y.size // 4
    F = np.empty(4 * K)
    Fp = np.empty(4 * K)
    yp = y.copy()
    evaluate(y[:K], y[K:2 * K], y[2 * K:3 * K], y[3 * K:], dm, N, Ub, Ut, Mp, P, F[:K], F[K:2 * K],
             F[2 * K:3 * K], F[3 * K:], D)
    nub = D[R_NU, :K].copy()
    J = np.zeros((4, 4, K, 3))
    hs = np.zeros(K)
    # v first: it does not enter the wall conditions, so while the wall solves still hold the
    # base state's inputs they are reused bitwise, and a v column sees no wall-solve noise
    for b in (3, 0, 1, 2):
        for r in range(3):
            for j in range(r, K, 3):
                x = y[b * K + j]
                if b == 0:
                    h = du_step(y[:K], j, uscale, dm, nub[j], P)
                elif b == 3:
                    h = 1e-7 * max(abs(x), V_REF)
                else:
                    h = 1e-7 * max(abs(x), 1.0)
                yp[b * K + j] = x + h
                hs[j] = yp[b * K + j] - x
            evaluate(yp[:K], yp[K:2 * K], yp[2 * K:3 * K], yp[3 * K:], dm, N, Ub, Ut, Mp, P, Fp[:K],
                     Fp[K:2 * K], Fp[2 * K:3 * K], Fp[3 * K:], D)
            for j in range(r, K, 3):
                for i in range(max(j - 1, 0), min(j + 2, K)):
                    for a in range(4):
                        J[a, b, i, j - i + 1] = (Fp[a * K + i] - F[a * K + i]) / hs[j]
                yp[b * K + j] = y[b * K + j]
    evaluate(y[:K], y[K:2 * K], y[2 * K:3 * K], y[3 * K:], dm, N, Ub, Ut, Mp, P, F[:K], F[K:2 * K],
             F[2 * K:3 * K], F[3 * K:], D)  # leave D for the base state
    return J, F


def sparsity(K: int):
    """Structural pattern of the Jacobian of :func:`block_jacobian` (CSC, block order)."""
    return block_to_sparse(np.ones((4, 4, K, 3)))


def new_diag(K: int) -> np.ndarray:
    """Work array for :func:`evaluate` (the rows of the quasi-static layout and R_SIG … R_SEL)."""
    return np.zeros((NDIAG_INERTIAL, max(K + 1, NSCAL)))


class InertialDiagnostics(Diagnostics):
    """:class:`~transient.discrete.layout.Diagnostics` of :func:`evaluate`, with the vertical
    quantities: per cell ``sigma`` (total normal stress σ_yy, Pa), ``sigma_el`` (p_c + N_f,
    Pa), ``zeta`` (longitudinal viscosity, Pa s), ``h`` (thickness, m), ``hdot`` (its rate,
    m/s), ``bulk`` (bulk-viscous heating, W/m²), ``dz`` (d ln(ν0 − ν)/dt, 1/s); per face
    ``v`` and ``dvdt`` (m/s, m/s²; face K the lower plate, at rest)."""

    __slots__ = ()

    sigma = property(lambda s: s.D[R_SIG, :s.K])
    sigma_el = property(lambda s: s.D[R_SEL, :s.K])
    zeta = property(lambda s: s.D[R_ZETA, :s.K])
    h = property(lambda s: s.D[R_HC, :s.K])
    hdot = property(lambda s: s.D[R_HDOT, :s.K])
    bulk = property(lambda s: s.D[R_BULK, :s.K])
    dz = property(lambda s: s.D[R_DZ, :s.K])
    v = property(lambda s: s.D[R_V, :s.K + 1])
    dvdt = property(lambda s: s.D[R_DV, :s.K + 1])
