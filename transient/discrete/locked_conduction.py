r"""Pseudo-thermal energy of a locked layer on its own conduction grid (docs/model.md §13,
docs/numerics.md §15).

The locked layer of mass M_l = M_T − M_s is cut into K_l cells of equal mass δ = M_l/K_l,
numbered from the interface (cell 0, face 0) down to the lower plate (face K_l); cell i has
the locked solids fraction ν_i (fixed: the packing is rigid, so there is no shear work and
no compression work). Its unknowns are w_i = ln T_i. The balance of a cell is the shear
operator's (:mod:`transient.discrete.operator`) without shear work and compression work::

    (3/2) δ dT_i/dt = q_{i+1} − q_i − δ ē_i

with q = −κ ∂T/∂y − ρ_p d T^{3/2} f4 ∂ν/∂y upward (κ = ρ_p d √(T+T_floor) f3(ν)) and ē_i the
fourth-order cell mean of the dissipation per mass f5 T √(T+T_floor)/(d ν)
(:func:`transient.discrete.sources.cell_dissipation`; the midpoint value with
``source_rule = "second-order"``).

Interior faces: two-point gradients over the centre distance Δy = δ(1/ν_a + 1/ν_b)/(2ρ_p),
coefficients at the face means, exactly as the shear operator. Boundary faces: the
temperature gradient from the one-sided quadratic through the face value and the two nearest
centres (second order, as :mod:`transient.discrete.walls`); the density gradient from the two
nearest centres (zero in a uniform packing).

* face 0 (the interface): the face temperature T_top is given (by the shear layer's wall
  value in the coupled model, or prescribed);
* face K_l (the lower plate, no slip: the locked layer moves with it, so no slip work): the
  Johnson–Jackson energy condition, downward flux = D_w = (√3π/4)(1 − e_w²)(ν/ν0) g0 ρ_p T_w
  √(T_w+T_floor) with ν the bottom cell's. Both the flux and D_w are √(T_w+T_floor) times a
  function linear in T_w, so T_w is explicit,
  T_w = k (c1 T_1 + c2 T_2)/(c_w − k c0 − ρ_p d f4 ∂ν/∂y)  (k = ρ_p d f3); where the quadratic
  leaves no positive root (T strongly curved at the plate) the two-point gradient does.
"""

from __future__ import annotations

import math

import numpy as np

from ..physics.closures import f3_s, f4_s, g0_s, transport_s
from ..physics.compiled import jit
from .faces import interior_face
from .layout import (ALPHA, DIAM, ETA, EW_B, LK_A4, LK_C0, LK_K, LK_ON, LK_S, NU0, RHO, SW_GRADNU, SW_WALLENERGY,
                     TFLOOR)
from .sources import cell_dissipation, dissipation_per_mass

SQ3PI = math.sqrt(3.0) * math.pi

# diagnostics written by :func:`locked_rates` (rows of the work array ``Dl``, one column per face)
L_Q, L_T, L_E = 0, 1, 2  # face flux q (W/m², upward); face T (only 0 and K_l used); cell dissipation (W/m²)
NLDIAG = 3


@jit
def _one_sided(y1, y2):
    c0 = -(y1 + y2) / (y1 * y2)
    c1 = y2 / (y1 * (y2 - y1))
    c2 = -y1 / (y2 * (y2 - y1))
    return c0, c1, c2


@jit
def locked_rates(w, dm, nu, T_top, P, dw, Dl):
    """d(ln T)/dt (1/s) of the K_l locked cells (ln T in ``w``, mass dm kg/m² each, solids
    fractions ``nu``) below an interface at the temperature T_top (m²/s²) and over the lower
    plate (P: :func:`transient.discrete.parameters.param_vector` with bottom="plate", whose
    e_w is the plate's). Fills ``Dl`` (rows L_*); returns the plate's face temperature T_w."""
    K = w.size
    rho = P[RHO]
    d = P[DIAM]
    eta = P[ETA]
    nu0 = P[NU0]
    Tf = P[TFLOOR]
    T = np.empty(K)
    for i in range(K):
        T[i] = math.exp(w[i])
    q = Dl[L_Q]
    # interior faces
    for f in range(1, K):
        a = f - 1
        b = f
        dy, Tfc, nfc, sT = interior_face(a, b, dm, rho, nu, T, Tf)
        f2, f3, f4 = transport_s(nfc, eta, P[ALPHA], nu0)
        qq = -rho * d * sT * f3 * (T[a] - T[b]) / dy
        if P[SW_GRADNU] > 0.5:
            qq -= rho * d * Tfc * sT * f4 * (nu[a] - nu[b]) / dy
        q[f] = qq
    # boundary faces: distances from the face into the material
    y1t = 0.5 * dm / (rho * nu[0])
    y2t = y1t + 0.5 * dm / rho * (1.0 / nu[0] + 1.0 / nu[1])
    y1b = 0.5 * dm / (rho * nu[K - 1])
    y2b = y1b + 0.5 * dm / rho * (1.0 / nu[K - 1] + 1.0 / nu[K - 2])
    # interface face (T given): dT/dy = −dT/ds with s downward
    c0, c1, c2 = _one_sided(y1t, y2t)
    GT = -(c0 * T_top + c1 * T[0] + c2 * T[1])
    Gn = (nu[0] - nu[1]) / (y2t - y1t)  # dν/dy from the two centres (y upward)
    nut = nu[0]
    sT = math.sqrt(T_top + Tf)
    qt = -rho * d * sT * f3_s(nut, eta, nu0) * GT
    if P[SW_GRADNU] > 0.5:
        qt -= rho * d * T_top * sT * f4_s(nut, eta, nu0) * Gn
    q[0] = qt
    # lower plate: the energy condition at zero slip, explicit in T_w (module docstring)
    nub = nu[K - 1]
    k = rho * d * f3_s(nub, eta, nu0)
    cw = SQ3PI / 4.0 * (1.0 - P[EW_B] ** 2) * (nub / nu0) * g0_s(nub, nu0) * rho if P[SW_WALLENERGY] > 0.5 else 0.0
    Gnb = (nu[K - 2] - nu[K - 1]) / (y2b - y1b) if P[SW_GRADNU] > 0.5 else 0.0
    a4 = rho * d * f4_s(nub, eta, nu0) * Gnb
    c0, c1, c2 = _one_sided(y1b, y2b)
    num = k * (c1 * T[K - 1] + c2 * T[K - 2])
    den = cw - k * c0 + a4
    if not (num > 0.0 and den > 0.0):
        # the two-point gradient: always a positive root
        c0, c1 = -1.0 / y1b, 1.0 / y1b
        c2 = 0.0
        num = k * c1 * T[K - 1]
        den = cw - k * c0 + a4
    Tw = num / den
    sTw = math.sqrt(Tw + Tf)
    q[K] = -sTw * (k * (c0 * Tw + c1 * T[K - 1] + c2 * T[K - 2]) + a4 * Tw)
    Dl[L_T, 0] = T_top
    Dl[L_T, K] = Tw
    # cells
    e = np.empty(K)
    for i in range(K):
        e[i] = dissipation_per_mass(nu[i], T[i], P)
    ew = np.empty(2)
    ew[0] = dissipation_per_mass(nu[0], T_top, P)
    ew[1] = dissipation_per_mass(nub, Tw, P)
    for i in range(K):
        E = dm * cell_dissipation(i, K, e, ew, P)
        Dl[L_E, i] = E
        dw[i] = (q[i + 1] - q[i] - E) / (1.5 * dm * T[i])
    return Tw


def new_locked_diag(K: int) -> np.ndarray:
    """Work array of :func:`locked_rates` (rows L_*, K_l + 1 columns)."""
    return np.zeros((NLDIAG, K + 1))


def steady_locked_profile(M_l: float, K: int, nu, T_top: float, P, w0=None):
    """Steady ln T (K cells) of a locked layer of mass M_l (kg/m²) at fixed solids fractions
    ``nu`` (K values) under an interface held at T_top (m²/s²), by Newton's method on the
    cell balances (dense difference Jacobian; K is small). Returns (w, T_w at the plate,
    Dl diagnostics). Raises RuntimeError if Newton does not converge."""
    nu = np.ascontiguousarray(np.broadcast_to(np.asarray(nu, float), (K,)))
    dm = M_l / K
    w = np.full(K, math.log(T_top)) if w0 is None else np.array(w0, float)
    Dl = new_locked_diag(K)
    f = np.empty(K)
    fp = np.empty(K)

    def resid(wv, out):
        # the balance (3/2) δ dT/dt in W/m², scaled by the interface flux scale
        locked_rates(wv, dm, nu, T_top, P, out, Dl)
        out *= 1.5 * dm * np.exp(wv)
        return out

    for it in range(100):
        resid(w, f)
        J = np.empty((K, K))
        for j in range(K):
            h = 1e-7
            w[j] += h
            resid(w, fp)
            w[j] -= h
            J[:, j] = (fp - f) / h
        step = np.linalg.solve(J, -f)
        step = np.clip(step, -2.0, 2.0)
        w += step
        if np.max(np.abs(step)) < 1e-11:
            break
    else:
        raise RuntimeError("the steady locked-layer profile did not converge")
    Tw = locked_rates(w, dm, nu, T_top, P, fp, Dl)
    return w, Tw, Dl


@jit
def set_interface_face(P, dm, nu_a, nu_b, T_a, T_b):
    """Write the top face of a locked conduction grid (cells of mass dm kg/m², the two top
    cells at ν_a, ν_b and T_a, T_b m²/s²) into the LK_* slots of the shear layer's parameter
    vector P, so that its lower wall solve draws the flux :func:`locked_rates` computes at
    face 0 for T_top = T_w: T and the PT flux continuous (docs/numerics.md §15). Returns True
    if any slot changed (the operator's cached lower-wall solve is then stale)."""
    rho = P[RHO]
    d = P[DIAM]
    eta = P[ETA]
    nu0 = P[NU0]
    y1 = 0.5 * dm / (rho * nu_a)
    y2 = y1 + 0.5 * dm / rho * (1.0 / nu_a + 1.0 / nu_b)
    c0, c1, c2 = _one_sided(y1, y2)
    k = rho * d * f3_s(nu_a, eta, nu0)
    S = c1 * T_a + c2 * T_b
    a4 = rho * d * f4_s(nu_a, eta, nu0) * (nu_a - nu_b) / (y2 - y1) if P[SW_GRADNU] > 0.5 else 0.0
    changed = not (P[LK_ON] == 1.0 and P[LK_K] == k and P[LK_C0] == c0 and P[LK_S] == S and P[LK_A4] == a4)
    P[LK_ON] = 1.0
    P[LK_K] = k
    P[LK_C0] = c0
    P[LK_S] = S
    P[LK_A4] = a4
    return changed


@jit
def add_locked_remap(T, dm, Mdot, T_above, dw):
    """Add to dw = d(ln T)/dt (1/s) of the K_l locked cells (T in m²/s², mass dm kg/m² each) the
    remap of cells that stretch with the locked mass M_l = M_T − M_s while the interface moves
    at Mdot = dM_s/dt (kg m⁻² s⁻¹). Face i (i = 0 the interface) sits at m = M_s + i M_l/K_l,
    so the material crosses it upward at ṁ_i = Mdot (1 − i/K_l) (0 at the plate); the crossing
    mass carries its upwind T (T_above, the shear layer's bottom cell, where material is
    redeposited through face 0). With δ dT_i/dt = ṁ_{i+1}(T̂_{i+1} − T_i) − ṁ_i(T̂_i − T_i),
    the form of :func:`transient.discrete.operator.add_remap`, the energy (3/2) ṁ_0 T̂_0 that
    leaves through face 0 is exactly what the shear layer gains (docs/numerics.md §13, §15)."""
    K = T.size
    for i in range(K):
        mt = Mdot * (K - i) / K
        mb = Mdot * (K - i - 1) / K
        if mt > 0.0:
            Tt = T[i]
        else:
            Tt = T[i - 1] if i > 0 else T_above
        Tb = T[i + 1] if (mb > 0.0 and i < K - 1) else T[i]
        dw[i] += (mb * (Tb - T[i]) - mt * (Tt - T[i])) / dm / T[i]


@jit
def locked_cell_nu(Ms, MT, bnu, dmb, out):
    """Solids fraction of each of the K_l = out.size locked cells between the interface
    m = Ms and the plate m = MT (kg/m²): the volume mean over the locked bins (ν of bin b in
    ``bnu``, each of mass dmb), ν_i = δ / Σ_b (overlap_b / ν_b), so the cells hold the locked
    layer's height exactly."""
    K = out.size
    nb = bnu.size
    dm = (MT - Ms) / K
    for i in range(K):
        m0 = Ms + i * dm
        m1 = m0 + dm
        b0 = min(max(int(math.floor(m0 / dmb)), 0), nb - 1)
        b1 = min(max(int(math.ceil(m1 / dmb)), b0 + 1), nb)
        vol = 0.0
        for b in range(b0, b1):
            lo = max(m0, b * dmb)
            hi = min(m1, (b + 1) * dmb)
            if hi > lo:
                vol += (hi - lo) / bnu[b]
        out[i] = dm / vol if vol > 0.0 else bnu[b0]
