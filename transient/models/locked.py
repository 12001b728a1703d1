r"""Partial shearing in time: a shear layer at the upper plate over a locked layer (docs/model.md §8).

The sample of mass M_T is split at the interface m = M_s(t): above it the shear layer
(the finite-volume operator on K cells of mass M_s/K each, lower wall = the surface of
the locked layer moving with the lower plate, e_w = e_i, tan δ = tan δ_i, φ' = φ'_i);
below it the locked layer, rigid, moving with the lower plate and keeping the density
it has, stored on a fine fixed grid of the mass coordinate (``bins``).

Interface rules (docs/model.md §8.3). The default (``yield_time`` = 0) is their
rate-independent limit: the interface is held, or it yields (redeposits) exactly as fast as
keeps S_b = S_y (S_b = S_c), switching between these sets at state events
(``event_functions``, ``handle_event``; ``_limit_rate``; docs/numerics.md §11.1). With
``yield_time`` t_i > 0 the rules are applied at a finite rate, as stated here; that law
converges to the limit at first order in t_i (docs/numerics.md §11.2):

* yield: the locked material at the interface joins the shear layer while the shear
  stress it carries, S_b = −τ(interface), exceeds its strength σ_b max(μ_y, sin φ)
  (σ_b = N + g M_s; μ_y from :mod:`transient.yield_law`):
  dM_s/dt = (M_T/t_i) (S_b − S_y)/S_y.
* redeposition: material at the bottom of the layer that can no longer shear relative to
  the locked layer locks. With the exact Coulomb law a steady layer needs ∂u/∂y ≤ 0 at its
  bottom; beyond a curve's end it would need ∂u/∂y > 0, i.e. the stress there, S_b, has
  fallen below the sliding friction of the material at the base, S_c = N_f(ν_b) sin φ
  (ν_b the density at the interface). The rule is this stress test, applied in time like
  yield: dM_s/dt = −(M_T/t_i) (S_c − S_b)/S_c · (M_s − M_seed)/M_s while S_b < S_c.
  Yield (S_b > S_y ≥ σ_b sin φ ≥ S_c) and redeposition exclude each other; between them
  (S_c ≤ S_b ≤ S_y) the layer keeps its mass. At a settled redeposition point S_b = S_c,
  which in the exact law is ∂u/∂y = 0 at the bottom: the curve's end of §3.3. (A test on the
  shear rate instead, ∂u/∂y > −3ε, settled anywhere in the creep band of the smoothed law,
  8–17 % in M_s off the curve's end at 1000 Pa.) Redeposited material keeps its density and
  gets the critical-state yield friction sin φ. At a curve's end the slip over the interface
  vanishes with ∂u/∂y, so the interface friction is mobilised only as far as the wall
  smoothing ``eps_slip`` allows: the settled M_s converges as it shrinks (1000 Pa, 0.05 m/s:
  −2.6 % at 5e-5 m/s, −0.60 % at the default 5e-6, −0.16 % at 5e-7).
* loose material (on the loose branch of the yield law) that carries more than its
  strength compacts in place to the density whose strength equals the stress (after each
  accepted step); it joins the shear layer only once at the critical state.

Both rates vanish in a steady state, which therefore lies on the yield line or at the end
of the steady curve (or holds its mass below the line), whatever t_i. Which point it
settles at depends on the path: the finite rate lags behind the limit, and the settled M_s
differs from the limit's by O(t_i) (docs/numerics.md §11.2).

Budgets: the mass that crosses the interface carries momentum and PT energy into (yield)
or out of (redeposition) the shear layer; with it the momentum and energy budgets of the
layer and of the whole sample are exact identities of the discrete operator
(:meth:`LockedLayerPDE.budgets`, recorded by :meth:`LockedLayerPDE.records`). The
output evaluates stored states with the locked bins as they were then
(:meth:`LockedLayer.as_of`: every change of the bins is journalled for it).

Birth of a shear layer: the layer never vanishes; a seed of mass M_seed = seed·M_T
(default 2e-3 M_T, about a hundredth of a particle diameter; a thinner seed makes the start of block sliding needlessly stiff, because its two Coulomb contacts are then nearly equal) always sits at the upper
plate. A sample in which nothing has yielded therefore slides as a block against the upper
plate through the seed, and a shear layer grows out of it as soon as the seed's stress
exceeds the strength below it. M_s ≤ 2 M_seed is reported as "no shear layer" (M_s = 0,
Δ = 0).
"""

from __future__ import annotations

import math

import numpy as np
from pde import CartesianGrid

from ..discrete import operator as op
from ..discrete.interface import NCELLS, bottom_cells, bottom_wall_residual, bottom_wall_solve
from ..discrete.jacobian import du_step
from ..discrete.layout import (R_SCAL, R_WALL_BOTTOM, S_TWB, WK_STATE, Diagnostics, cell_nu, nu_at_bottom_wall,
                              set_mass_rate, stress_at_bottom)
from ..discrete.locked_conduction import (L_E, L_Q, L_T, add_locked_remap, locked_cell_nu, locked_rates,
                                          new_locked_diag, set_interface_face)
from ..discrete.normal_stress import frictional_stress
from ..discrete.parameters import param_vector
from ..discrete.walls import NWALL, W_NU, W_R_ENERGY, W_R_SHEAR, W_SCALE_ENERGY, W_SCALE_SHEAR, W_TAU
from ..physics.closures import f1_s, f2
from ..physics.compiled import jit
from ..physics.history import History
from ..physics.params import Material, ParameterError
from ..physics.switches import Physics
from ..physics.yield_law import KIND_CRITICAL, L_SINPHI, law_vector, mu_yield_L, nu_for_strength_L
from .base import Evaluation, ShearModel, layer_record, stack
from .bins import STATE_COMPACTED, STATE_REDEPOSITED, LockedLayer

# interface laws (``LockedLayerPDE.law``): the finite-rate law, and the three sets of the
# rate-independent limit (the interface held, on the yield line, at the redeposition point)
LAW_RATE, LAW_HELD, LAW_YIELD, LAW_REDEPOSIT, LAW_HELD_OVER = 0, 1, 2, 3, 4
LAW_NAMES = {LAW_RATE: "rate", LAW_HELD: "held", LAW_YIELD: "yield", LAW_REDEPOSIT: "redeposit",
             LAW_HELD_OVER: "held over the yield line"}
# the value recorded as ``interface`` per law: +1 yielding, −1 redepositing, 0 held (and the rate law)
LAW_SIGN = {LAW_RATE: 0.0, LAW_HELD: 0.0, LAW_YIELD: 1.0, LAW_REDEPOSIT: -1.0, LAW_HELD_OVER: 0.0}
# relative perturbation of the directional differences of the interface condition
_FD_REL = 1e-5
# the most chord iterations of the lower wall's conditions at a perturbed state
# (``_gap_slope``; 5-7 where the slip is within the wall's Coulomb smoothing)
CHORD = 20
#: relaxation time (s) of the residual of the limit's constraint (``_limit_rate``; the
#: argument ``constraint_time`` of LockedLayerPDE). Converged, not tuned: the settled states
#: do not depend on it (1e-6 … 1e-4 s; 0.02 s and 1 ms start-ups of partial_glass, the 1000 Pa
#: staircase 2 → 0.25 → 0.1 m/s through redeposition, a load drop 1000 → 500 Pa;
#: protocols/yield_convergence.py, docs/numerics.md §11.2); at 1e-2 s, longer than a fast
#: ramp, the transient lag of the constraint, τ_G dG/dt, shows, and steps grow with τ_G.
#: After a sudden jump of N or u_L that violates the constraint the yielded mass does depend
#: on it, at first order (−8.1e-4 at 1e-5 s on a load drop ÷10 at once; protocols/
#: constraint_time.py, docs/numerics.md §11.1): give such a jump a ramp, or set it smaller.
#: 1e-5 s rather than the earlier 1e-4 s for the cost: at 1e-4 s the 160 Pa staircase's
#: slow redeposition (protocols/uL_hysteresis.py, last level) took 213 or 2,749 steps
#: depending only on the last bits of the arithmetic (the constraint's relaxation, rate
#: 1/τ_G, then sat where the steps are a few τ_G, and BDF kept failing Newton and rejecting
#: steps); at 1e-5 and 3e-5 s 123 and 72 steps. A trade, not free:
#: fast start-ups that shear through the sample and redeposit take more steps at 1e-5 s
#: (537 → 7,957 for 160 Pa, 2 m/s in 10 ms; docs/numerics.md §11.1).
TAU_G = 1e-5
#: a held interface yields (or redeposits) again only once the stress has moved beyond where
#: it stopped by this fraction of the strength (of the sliding friction): on a settled layer
#: the integrator's noise would otherwise switch it on and off at every step with nothing
#: moving (the argument ``event_margin`` of LockedLayerPDE). Its effect on settled states
#: (docs/numerics.md §11.2, protocols/yield_convergence.py): 1e-8 instead of 1e-6 moves the
#: 0.02 s start-up and the load drop by ≤ 2e-6, but the end of the redeposition of the 1000 Pa
#: staircase 2 → 0.25 → 0.1 m/s by −2.0e-5 (a curve end: the stress there is nearly
#: stationary in M_s, so a 1e-6 offset of it moves M_s 20 times as much).
EVENT_MARGIN = 1e-6
#: a held interface that finds its constraint violated by more than this fraction of the
#: strength (a jump of N or u_L: S_b beyond S_y, or below S_c, at once) enters the moving set
#: with G0 = 0, so that the constraint is restored within τ_G, whichever way the natural
#: speed points; within it the constraint is kept where it was entered (G0 = G)
VIOLATION = 10.0 * EVENT_MARGIN
#: at a wall-like interface the whole sample counts as shearing (the interface is held) once
#: the locked mass is below this fraction of M_T; a conducting one uses ``physics.min_locked``
#: (0.01: its K_l conduction cells would become ever thinner and stiffer, docs/numerics.md §15)
MIN_LOCKED_WALL = 1e-9


@jit
def _strength(Ms, sig, bnu, bkind, dmb, lawp):
    """Yield stress S_y (Pa) of the locked material at the interface m = Ms under σ_b = sig:
    σ_b max(μ_y, sin φ), interpolated linearly between bin centres (a layered sample then has
    a continuous, kinked yield stress, which an implicit stepper can cross); loose material
    compacts instead of joining the layer, hence the floor sin φ."""
    nb = bnu.size
    x = Ms / dmb - 0.5
    i0 = min(max(int(math.floor(x)), 0), nb - 1)
    i1 = min(i0 + 1, nb - 1)
    fr = min(max(x - i0, 0.0), 1.0)
    mu0 = mu_yield_L(bnu[i0], sig, bkind[i0], lawp)
    mu1 = mu_yield_L(bnu[i1], sig, bkind[i1], lawp)
    return sig * ((1.0 - fr) * max(mu0, lawp[L_SINPHI]) + fr * max(mu1, lawp[L_SINPHI]))


@jit
def _bin_strength_heated(nu, sig, T, kind, lawp, P):
    """Yield stress (Pa) of one locked bin at ν under σ = sig (Pa) carrying the granular
    temperature T (m²/s²): its frictional contacts carry σ_f = σ − p_c(ν, T), and the
    strength law applies to them, σ_f max(μ_y(ν, σ_f), sin φ); 0 once σ_f ≤ 0 (docs/model.md
    §13.4; :func:`transient.physics.locked_heat.heated_yield_stress`)."""
    sf = sig - P[op.RHO] * f1_s(nu, P[op.ETA], P[op.NU0]) * T
    if not sf > 0.0:
        return 0.0
    return sf * max(mu_yield_L(nu, sf, kind, lawp), lawp[L_SINPHI])


@jit
def _strength_heated(Ms, sig, T, bnu, bkind, dmb, lawp, P):
    """S_y (Pa) of a conducting interface at m = Ms under σ_b = sig at the interface
    temperature T (m²/s²): the heated strength of the two nearest bins, interpolated linearly
    as in ``_strength`` (to which it reduces at T = 0)."""
    nb = bnu.size
    x = Ms / dmb - 0.5
    i0 = min(max(int(math.floor(x)), 0), nb - 1)
    i1 = min(i0 + 1, nb - 1)
    fr = min(max(x - i0, 0.0), 1.0)
    s0 = _bin_strength_heated(bnu[i0], sig, T, bkind[i0], lawp, P)
    s1 = _bin_strength_heated(bnu[i1], sig, T, bkind[i1], lawp, P)
    return (1.0 - fr) * s0 + fr * s1


@jit
def _strength_scale(Sy, sig, Kl, lawp):
    """The strength by which the yield events and the finite-rate law are normalised (Pa):
    S_y itself at a wall-like interface; at a conducting one, whose heated strength may
    vanish, not below 1e-3 σ_b sin φ."""
    if Kl == 0:
        return Sy
    return max(Sy, 1e-3 * sig * lawp[L_SINPHI])


@jit
def _gap_value(law, Sb, nuw, Tw, Ms, N, P, bnu, bkind, dmb, lawp, lk):
    """G (Pa) from the stress S_b (Pa), ν_w and T_w (m²/s²) at the lower wall: S_b − S_y
    yielding (the heated strength at T_w at a conducting interface), S_b − S_c redepositing."""
    if law == LAW_YIELD:
        if lk[0] > 0.5:
            return Sb - _strength_heated(Ms, N + P[op.GRAV] * Ms, Tw, bnu, bkind, dmb, lawp, P)
        return Sb - _strength(Ms, N + P[op.GRAV] * Ms, bnu, bkind, dmb, lawp)
    return Sb - frictional_stress(nuw, P) * P[op.SINPHI]


@jit
def _gap_solve(law, u1, u2, w1, w2, Ms, K, N, Ub, P, bnu, bkind, dmb, lawp, res, lk, wl0, wl1, s):
    """The active interface condition, zero on it (Pa): S_b − S_y on the yield line,
    S_b − S_c at a redeposition point; from the two cells next to the interface, with the
    lower wall solved cold (``bottom_wall_solve``). A conducting interface (lk = [K_l, M_T,
    ν_0, ν_1] of the locked grid, K_l > 0; wl0, wl1 = ln T of its two top cells): the lower
    wall solve draws the locked grid's flux, and S_y is the heated strength at the interface
    temperature T_w. s (3) receives the wall's (u_w, ln T_w, ν_w) and ``ok`` of its solve in
    s[3] (1 or 0)."""
    if lk[0] > 0.5:
        set_interface_face(P, (lk[1] - Ms) / lk[0], lk[2], lk[3], math.exp(wl0), math.exp(wl1))
    uw, Tw, ok = bottom_wall_solve(u1, u2, w1, w2, Ms / K, K, N, Ub, P, res)
    s[0], s[1], s[2], s[3] = uw, math.log(max(Tw, 1e-300)), res[W_NU], 1.0 if ok else 0.0
    return _gap_value(law, -res[W_TAU], res[W_NU], Tw, Ms, N, P, bnu, bkind, dmb, lawp, lk)


@jit
def _gap(law, u1, u2, w1, w2, Ms, K, N, Ub, P, bnu, bkind, dmb, lawp, res, lk, wl0, wl1):
    """The active interface condition G (Pa), see :func:`_gap_solve`."""
    s = np.empty(4)
    return _gap_solve(law, u1, u2, w1, w2, Ms, K, N, Ub, P, bnu, bkind, dmb, lawp, res, lk, wl0, wl1, s)


@jit
def _gap_cells(x, K, P, lk, cw):
    """Prepare :func:`_gap_at` at the state x = [u_1, u_2, ln T_1, ln T_2, M_s, N, U_b,
    ln T_l0, ln T_l1] (SI): the locked grid's face into P (a conducting interface) and the two
    cells next to the interface into ``cw`` (``bottom_cells``)."""
    Ms = x[4]
    if lk[0] > 0.5:
        set_interface_face(P, (lk[1] - Ms) / lk[0], lk[2], lk[3], math.exp(x[7]), math.exp(x[8]))
    bottom_cells(x[0], x[1], x[2], x[3], Ms / K, K, x[5], P, cw)


@jit
def _gap_at(law, uw, lw, x, P, bnu, bkind, dmb, lawp, res, lk, cw):
    """G (Pa) as :func:`_gap_solve` has it, but at given lower-wall values (u_w in m/s,
    lw = ln T_w) instead of the solved ones, at the state x prepared by :func:`_gap_cells`
    into ``cw``. ``res`` receives the wall residuals there (res[W_NU] on entry starts the
    ν_w solve)."""
    bottom_wall_residual(uw, lw, x[6], P, cw, res)
    return _gap_value(law, -res[W_TAU], res[W_NU], math.exp(lw), x[4], x[5], P, bnu, bkind, dmb, lawp, lk)


@jit
def _gap_slope(law, x, v, h, s, ds, K, P, bnu, bkind, dmb, lawp, res, lk, cw):
    """dG/dε (Pa per unit ε) along x + ε v, the lower wall's values following the state: the
    central difference of G at x ± h v, the wall there solved by chord iterations from its
    solution at x, s = (u_w, ln T_w, ν_w), with the inverse of the wall conditions' Jacobian
    there (ds[2:6], row-major, ``_wall_partials``), to the round-off test of the wall's own
    Newton iteration (steps below 1e-13). A cold solve at each perturbed state (the former
    method: five per interface speed) costs ~3x as much where Newton converges and far more
    where it falls back to the bracketed solves (a layer redepositing at a curve's end,
    whose slip is within the wall's Coulomb smoothing). Returns NaN where the iterations do
    not converge in ``CHORD`` steps (the caller then solves cold). (At fixed wall values the
    difference would need a 1000x smaller step: moving the lowest cell alone swings the wall
    gradient through the smoothed Coulomb law, and at that step the round-off set the
    Newton floor of a redepositing layer.)"""
    G = np.empty(2)
    uscale = max(abs(x[6]), abs(x[0]), abs(x[1]), 1e-9)
    for k in range(2):
        xp = x + (h if k == 0 else -h) * v
        _gap_cells(xp, K, P, lk, cw)
        uw = s[0]
        lw = s[1]
        done = False
        for it in range(CHORD):
            res[W_NU] = s[2]
            _gap_at(law, uw, lw, xp, P, bnu, bkind, dmb, lawp, res, lk, cw)
            r1 = res[W_R_SHEAR]
            r2 = res[W_R_ENERGY]
            du = ds[2] * r1 + ds[3] * r2
            dl = ds[4] * r1 + ds[5] * r2
            uw -= du
            lw -= dl
            if done:
                break
            # converged: one more iteration, since a chord's error after a step is a fixed
            # fraction of the step (not its square, as after a Newton step)
            done = abs(dl) < 1e-13 and abs(du) < 1e-13 * uscale
        if not done:
            return math.nan
        res[W_NU] = s[2]
        G[k] = _gap_at(law, uw, lw, xp, P, bnu, bkind, dmb, lawp, res, lk, cw)
    return (G[0] - G[1]) / (2.0 * h)


@jit
def _wall_partials(law, x, s, K, P, bnu, bkind, dmb, lawp, res, lk, ds, cw):
    """The inverse Jacobian of the lower wall's conditions in (u_w, ln T_w) at the solved
    values s (see :func:`_gap_slope`) into ds[2:6] (row-major), by forward differences with
    the steps of the wall's own Newton iteration (1e-7 of the speed scale, 1e-7 in ln T_w).
    Returns False where the chord iterations cannot start from it: the solve had failed, or
    answered with the first-order wall gradient (its residual here is then not zero), or J
    is singular; the caller then solves the wall at every perturbed state."""
    if s[3] < 0.5:
        return False
    _gap_cells(x, K, P, lk, cw)
    res[W_NU] = s[2]
    _gap_at(law, s[0], s[1], x, P, bnu, bkind, dmb, lawp, res, lk, cw)
    r1 = res[W_R_SHEAR]
    r2 = res[W_R_ENERGY]
    if not (abs(r1) <= 1e-9 * res[W_SCALE_SHEAR] and abs(r2) <= 1e-9 * res[W_SCALE_ENERGY]):
        return False
    hl = 1e-7
    res[W_NU] = s[2]
    _gap_at(law, s[0], s[1] + hl, x, P, bnu, bkind, dmb, lawp, res, lk, cw)
    j12 = (res[W_R_SHEAR] - r1) / hl
    j22 = (res[W_R_ENERGY] - r2) / hl
    if P[op.SW_SLIP] > 0.5:
        hu = 1e-7 * max(abs(x[6]), abs(x[0]), abs(x[1]), 1e-9)
        res[W_NU] = s[2]
        _gap_at(law, s[0] + hu, s[1], x, P, bnu, bkind, dmb, lawp, res, lk, cw)
        j11 = (res[W_R_SHEAR] - r1) / hu
        j21 = (res[W_R_ENERGY] - r2) / hu
        det = j11 * j22 - j12 * j21
        if det == 0.0 or not math.isfinite(det):
            return False
        ds[2], ds[3], ds[4], ds[5] = j22 / det, -j12 / det, -j21 / det, j11 / det
    else:
        # u_w is the wall's speed: only ln T_w follows the energy condition
        if j22 == 0.0 or not math.isfinite(j22):
            return False
        ds[2], ds[3], ds[4], ds[5] = 0.0, 0.0, 0.0, 1.0 / j22
    for q in range(2, 6):
        if not math.isfinite(ds[q]):
            return False
    return True


@jit
def _limit_rate(law, u, w, du, dw, Ms, N, Ndot, Ub, Ubdot, Tin, tau_G, G0, P, bnu, bkind, dmb, lawp, lk, wl, dwl):
    r"""dM_s/dt (kg m⁻² s⁻¹) that keeps the active interface condition G = 0 (``_gap``).
    Along the evolution dG/dt = a + b Ṁ_s, with

        a = ∂G/∂x · f + ∂G/∂t      (how fast the frozen interface would leave the condition:
                                    f the operator's rates, ∂/∂t through u_L(t) and N(t)),
        b = ∂G/∂M_s + ∂G/∂x · R    (how much moving the interface relieves it: the stretching
                                    of the cells and R, the remap per unit Ṁ_s, which brings
                                    in material at u_L, T_in, or takes out the bottom cell's),

    and Ṁ_s = −(a + (G − G0)/τ_G)/b, so that d(G − G0)/dt = −(G − G0)/τ_G: G = G0 is kept,
    and whatever the discretisation leaves of it decays in τ_G. G0 (Pa) is G where the set
    was entered (the event margin, ~1e-6 of the strength, see ``EVENT_MARGIN``): relaxing
    that to zero at once would kick the two lowest cells, and the kick made redeposition
    stop and restart every few hundred µs (docs/numerics.md §11) (``tau_G``, s; docs/numerics.md §11: the
    settled state does not depend on it). G depends on the state only through the two
    lowest cells, so a and b are central differences of G along (f, 1) and (R, 1), each
    perturbation a relative 1e-5 of the scale of the quantity it moves, the lower wall at
    the perturbed states from chord iterations started at its solution here
    (``_gap_slope``; where they are not usable, solved cold at each). Returns (Ṁ_s, −a/b, G − G0, b): the second is the speed that keeps G
    where it is, free of the G/τ_G correction (whose 1/τ_G amplifies any error of the state:
    the events use it). Both are NaN if b ≥ 0: moving the interface would then raise the
    excess it should remove.

    A conducting interface (lk[0] = K_l > 0, ``_gap``): G depends also on ln T of the locked
    grid's two top cells (``wl``, rates ``dwl``), which the directions of a and b move too
    (b: with the locked cells' remap, ``add_locked_remap``)."""
    K = u.size
    dm = Ms / K
    res = np.empty(NWALL)
    sw_ = np.empty(4)
    ds = np.empty(6)
    cw = np.empty(NCELLS)
    u1, u2, w1, w2 = u[K - 1], u[K - 2], w[K - 1], w[K - 2]
    cond = lk[0] > 0.5
    wl0 = wl[0] if cond else 0.0
    wl1 = wl[1] if cond else 0.0
    dl0 = dwl[0] if cond else 0.0
    dl1 = dwl[1] if cond else 0.0
    su = _FD_REL * max(abs(Ub), abs(u1), abs(u2), 1e-6)
    sw = _FD_REL
    sN = _FD_REL * N
    sM = _FD_REL * Ms
    G = _gap_solve(law, u1, u2, w1, w2, Ms, K, N, Ub, P, bnu, bkind, dmb, lawp, res, lk, wl0, wl1, sw_) - G0
    x = np.empty(9)
    x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7], x[8] = u1, u2, w1, w2, Ms, N, Ub, wl0, wl1
    implicit = _wall_partials(law, x, sw_, K, P, bnu, bkind, dmb, lawp, res, lk, ds, cw)
    v = np.empty(9)
    # a: along the frozen-interface evolution
    r = max(abs(du[K - 1]) / su, abs(du[K - 2]) / su, abs(dw[K - 1]) / sw, abs(dw[K - 2]) / sw,
            abs(Ndot) / sN, abs(Ubdot) / su)
    if cond:
        r = max(r, abs(dl0) / sw, abs(dl1) / sw)
    a = 0.0
    if r > 0.0:
        h = 1.0 / r
        v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], v[8] = (du[K - 1], du[K - 2], dw[K - 1], dw[K - 2], 0.0,
                                                                Ndot, Ubdot, dl0, dl1)
        a = _slope(law, x, v, h, implicit, sw_, ds, K, P, bnu, bkind, dmb, lawp, res, lk, cw)
    # b: along the interface motion (the remap of the law's sign, per unit Ṁ_s)
    T = np.exp(w)
    Ru = np.zeros(K)
    Rw = np.zeros(K)
    sgn = 1.0 if law == LAW_YIELD else -1.0
    op.add_remap(u, T, dm, sgn, Ub, Tin, Ru, Rw)
    r = max(1.0 / sM, abs(Ru[K - 1]) / su, abs(Ru[K - 2]) / su, abs(Rw[K - 1]) / sw, abs(Rw[K - 2]) / sw)
    rl0 = 0.0
    rl1 = 0.0
    if cond:
        Kl = wl.size
        Rl = np.zeros(Kl)
        add_locked_remap(np.exp(wl), (lk[1] - Ms) / Kl, sgn, T[K - 1], Rl)
        rl0, rl1 = Rl[0], Rl[1]
        r = max(r, abs(rl0) / sw, abs(rl1) / sw)
    h = 1.0 / r
    v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], v[8] = (Ru[K - 1], Ru[K - 2], Rw[K - 1], Rw[K - 2], sgn, 0.0,
                                                            0.0, rl0, rl1)
    b = sgn * _slope(law, x, v, h, implicit, sw_, ds, K, P, bnu, bkind, dmb, lawp, res, lk, cw)
    if cond:
        # leave the interface face of the state itself (the operator's cached wall solve
        # belongs to it)
        set_interface_face(P, (lk[1] - Ms) / lk[0], lk[2], lk[3], math.exp(wl0), math.exp(wl1))
    if not b < 0.0:
        return math.nan, math.nan, G, b
    return -(a + G / tau_G) / b, -a / b, G, b


@jit
def _slope(law, x, v, h, implicit, s, ds, K, P, bnu, bkind, dmb, lawp, res, lk, cw):
    """dG/dε along x + ε v (Pa per unit ε): :func:`_gap_slope` where the wall partials are
    usable, else central differences of the cold-solved G at x ± h v."""
    if not (h > 0.0 and math.isfinite(h) and np.all(np.isfinite(v))):
        # a trial state far off (rates or remap overflowed): the wall solves at its NaN
        # perturbed states would run every iteration to its limit (~0.4 s each) before the
        # evaluation fails anyway
        return math.nan
    if implicit:
        g = _gap_slope(law, x, v, h, s, ds, K, P, bnu, bkind, dmb, lawp, res, lk, cw)
        if math.isfinite(g):
            return g
    xp = x + h * v
    gp = _gap(law, xp[0], xp[1], xp[2], xp[3], xp[4], K, xp[5], xp[6], P, bnu, bkind, dmb, lawp, res, lk, xp[7], xp[8])
    xp = x - h * v
    gm = _gap(law, xp[0], xp[1], xp[2], xp[3], xp[4], K, xp[5], xp[6], P, bnu, bkind, dmb, lawp, res, lk, xp[7], xp[8])
    return (gp - gm) / (2.0 * h)


@jit
def _layer_rates(y, K, N, Ndot, Ub, Ubdot, P, MT, Mseed, law, ti, G0, Tin, bnu, bkind, dmb, lawp, Kl, Pl, lk, lnu,
                 Dl, Mfix, out, D, evs):
    """Rates of [u, ln T, M_s, ln T_locked] of the shear layer (and of a conducting locked
    layer) under the interface law ``law`` (LAW_*); ``ti`` (s): the rate constant t_i of the
    finite-rate law, or τ_G of the limit's constraint (``_limit_rate``); ``evs`` (2) receives
    the law's event values (see ``LockedLayerPDE.event_functions``). Returns False where the
    operator failed.

    Kl: cells of the locked layer's conduction grid (0: a wall-like interface, y has 2K + 1
    entries and none of the locked part runs); Pl its parameter vector (the lower plate's
    e_w); lk (5), lnu (K_l), Dl: work arrays (the interface face, the cells' ν, the grid's
    diagnostics; lk[4] the fraction of M_T below which the locked layer counts as gone). Mfix: NaN, or an interface speed (kg m⁻² s⁻¹) to impose instead of the law
    (the Jacobian of a moving set at fixed Ṁ_s)."""
    Ms = y[2 * K]
    dm = Ms / K
    u = y[:K]
    w = y[K:2 * K]
    dml = 0.0
    if Kl > 0:
        # the conducting interface: the locked grid stretches with M_l = M_T − M_s; its top face
        # is the shear layer's lower energy condition, and yielding material enters the layer
        # with the locked top cell's T
        wl = y[2 * K + 1:2 * K + 1 + Kl]
        dml = (MT - Ms) / Kl
        locked_cell_nu(Ms, MT, bnu, dmb, lnu)
        lk[0], lk[1], lk[2], lk[3] = Kl, MT, lnu[0], lnu[1]
        if set_interface_face(P, dml, lnu[0], lnu[1], math.exp(wl[0]), math.exp(wl[1])):
            D[R_WALL_BOTTOM, WK_STATE] = 0.0  # the cached lower-wall solve had another locked face
        Tin = math.exp(wl[0])
    ok = op.evaluate(u, w, dm, N, Ndot, Ub, 0.0, P, out[:K], out[K:2 * K], D)
    Sb = stress_at_bottom(D, K)
    sig = N + P[op.GRAV] * Ms
    if Kl > 0:
        Tw = D[R_SCAL, S_TWB]
        Sy = _strength_heated(Ms, sig, Tw, bnu, bkind, dmb, lawp, P)
        # conduction in the locked cells under the interface at T_w (the remap is added below)
        locked_rates(wl, dml, lnu, Tw, Pl, out[2 * K + 1:2 * K + 1 + Kl], Dl)
        wl_rates = out[2 * K + 1:2 * K + 1 + Kl]
    else:
        Sy = _strength(Ms, sig, bnu, bkind, dmb, lawp)
        wl = y[2 * K + 1:2 * K + 1]
        wl_rates = wl
    Sn = _strength_scale(Sy, sig, Kl, lawp)
    # the bottom of the layer can no longer shear once the stress it carries is below the
    # sliding friction of its own material, N_f(ν_b) sin φ: the exact Coulomb law would then
    # need a reversed shear rate there. A stress test, not a shear-rate test: the smoothed
    # law creeps at |∂u/∂y| ~ ε over a wide range of M_s near a curve's end, so a threshold
    # on the rate fixed the settled M_s only to within that range (8–17 % at 1000 Pa).
    Sc = frictional_stress(nu_at_bottom_wall(D), P) * P[op.SINPHI]
    full = Ms >= MT * (1.0 - lk[4])
    rate = 0.0
    evs[0] = -1.0
    evs[1] = -1.0
    if Mfix == Mfix:
        rate = Mfix
    elif law == LAW_RATE:
        if Sb > Sy and not full:
            rate += MT / ti * (Sb - Sy) / Sn
        if Sb < Sc and Sc > 0.0:
            rate -= MT / ti * (Sc - Sb) / Sc * (Ms - Mseed) / Ms
    elif law == LAW_HELD_OVER:
        # held while the stress, above the yield line after a jump, falls back by itself:
        # events: it stops falling (the yield set's natural speed turns positive: yield
        # again and restore the constraint); it is back within VIOLATION of the line
        r_y, nat_y, dG_y, b_y = _limit_rate(LAW_YIELD, u, w, out[:K], out[K:2 * K], Ms, N, Ndot, Ub, Ubdot, Tin, ti,
                                            0.0, P, bnu, bkind, dmb, lawp, lk, wl, wl_rates)
        evs[0] = nat_y / MT if math.isfinite(nat_y) else -1.0
        evs[1] = VIOLATION - (Sb - Sy) / Sn
    elif law == LAW_HELD:
        # events: the stress reaches the yield line; it falls below the sliding friction
        if not full:
            evs[0] = (Sb - Sy) / Sn
        if Ms > Mseed * (1.0 + 1e-9) and Sc > 0.0:
            evs[1] = (Sc - Sb) / Sc
    else:
        rate, natural, dG, _b = _limit_rate(law, u, w, out[:K], out[K:2 * K], Ms, N, Ndot, Ub, Ubdot, Tin, ti, G0, P,
                                            bnu, bkind, dmb, lawp, lk, wl, wl_rates)
        if not math.isfinite(rate):
            ok = False
        # the speed the events watch: the natural one while the constraint holds. While a
        # violated constraint (entered with G0 = 0 after a jump) is being restored the
        # interface moves only the way of its set and is not held until the constraint is
        # met: the stress may fall back by itself (then it waits), but a stress beyond the
        # strength is never left standing
        scale = Sn if law == LAW_YIELD else Sc
        v = natural
        if abs(dG) > VIOLATION * scale and math.isfinite(rate):
            if law == LAW_YIELD:
                v = rate  # its zero: the stress falls faster than τ_G restores it (LAW_HELD_OVER)
            else:
                rate = min(rate, 0.0)
                v = -1.0
        if law == LAW_YIELD:
            # events: the interface would have to move back up; the whole sample shears
            evs[0] = -v / MT
            evs[1] = Ms / MT - (1.0 - lk[4])
        else:
            # events: the interface would have to move down; only the seed is left
            evs[0] = v / MT
            evs[1] = (Mseed - Ms) / MT
    out[2 * K] = rate
    set_mass_rate(D, rate)
    if rate != 0.0 and math.isfinite(rate):
        T = np.exp(w)
        op.add_remap(u, T, dm, rate, Ub, Tin, out[:K], out[K:2 * K])
        if Kl > 0:
            add_locked_remap(np.exp(wl), dml, rate, T[K - 1], out[2 * K + 1:2 * K + 1 + Kl])
    return ok


@jit
def _column_groups(K, Kl, colour):
    """Columns of the layer's Jacobian perturbed together: (cols (groups, ≤ n) padded with
    −1, sizes, single). A single column (single[g]) is differenced on every row; a column
    of a coloured group only on the rows of its stencil (:func:`_stencil_rows`).

    Coloured (``colour`` and K ≥ 6): u and ln T of the cells above the two lowest, in three
    groups each (a cell's rates depend on its neighbours only: the operator's stencil,
    the upper wall on the two top cells); alone: u and ln T of the two lowest cells (the
    interface law, the interface speed and through it the remap of every cell depend on
    them), M_s (every cell's mass) and, at a conducting interface, ln T of the two top
    locked cells (the interface face); the other locked cells in three groups (their
    conduction grid's stencil). Not coloured: every column alone."""
    n = 2 * K + 1 + Kl
    cols = np.full((n, n), -1, np.int64)
    sizes = np.zeros(n, np.int64)
    single = np.ones(n, np.bool_)
    g = 0
    if colour and K >= 6:
        for v in range(2):
            for r in range(3):
                for jc in range(r, K - 2, 3):
                    cols[g, sizes[g]] = v * K + jc
                    sizes[g] += 1
                single[g] = False
                g += 1
        for j in (K - 2, K - 1, 2 * K - 2, 2 * K - 1, 2 * K):
            cols[g, 0] = j
            sizes[g] = 1
            g += 1
        for jl in range(min(Kl, 2)):
            cols[g, 0] = 2 * K + 1 + jl
            sizes[g] = 1
            g += 1
        for r in range(3):
            for jl in range(2 + r, Kl, 3):
                cols[g, sizes[g]] = 2 * K + 1 + jl
                sizes[g] += 1
            if sizes[g] > 0:
                single[g] = False
                g += 1
    else:
        for j in range(n):
            cols[g, 0] = j
            sizes[g] = 1
            g += 1
    return cols[:g], sizes[:g], single[:g]


@jit
def _stencil_rows(j, K, Kl, rows):
    """The rows a coloured column j can reach (the u and ln T rows of the neighbouring cells,
    or the neighbouring locked cells) into ``rows``; returns how many."""
    m = 0
    if j < 2 * K:
        jc = j % K
        for i in range(max(jc - 1, 0), min(jc + 2, K)):
            rows[m] = i
            rows[m + 1] = K + i
            m += 2
    else:
        jl = j - 2 * K - 1
        for i in range(max(jl - 1, 0), min(jl + 2, Kl)):
            rows[m] = 2 * K + 1 + i
            m += 1
    return m


@jit
def _layer_jacobian(y, K, N, Ndot, Ub, Ubdot, P, MT, Mseed, law, ti, G0, Tin, bnu, bkind, dmb, lawp, Kl, Pl, lk, lnu, Dl,
                    D, uscale, colour=True):
    """Jacobian of ``_layer_rates`` by forward differences (steps as in
    :func:`transient.discrete.jacobian.du_step`), dense storage; with ``colour`` the columns
    whose reach is a stencil are perturbed together (:func:`_column_groups`: 17 evaluations
    instead of 2K + 1 + K_l at K = 24 and a wall-like interface). Under a moving set of the limit the rates
    are F = F_op(y) + r(y) Ṁ_s(y), with r the remap per unit Ṁ_s (and 1 in the M_s row), and
    Ṁ_s itself a difference quotient (``_limit_rate``): differencing it again at the tiny
    steps the Coulomb smoothing needs would only see its round-off. So there
    J = ∂F/∂y at fixed Ṁ_s (the same tiny steps) + r ⊗ ∇Ṁ_s, with ∇Ṁ_s by central
    differences at a relative 1e-4 over the seven unknowns it depends on (u and ln T of
    the three lowest cells, M_s), the u steps capped at ε_slip/5. A conducting interface
    (K_l > 0) adds the K_l columns ln T_locked (steps 1e-8), evaluated at fixed Ṁ_s through
    ``_layer_rates(..., Mfix)``, and ln T of the three top locked cells to ∇Ṁ_s (Ṁ_s
    depends on the two top ones and on their rates, which reach the third)."""
    n = 2 * K + 1 + Kl
    f0 = np.empty(n)
    f1 = np.empty(n)
    evs = np.empty(2)
    nan = math.nan
    _layer_rates(y, K, N, Ndot, Ub, Ubdot, P, MT, Mseed, law, ti, G0, Tin, bnu, bkind, dmb, lawp, Kl, Pl, lk, lnu, Dl,
                 nan, f0, D, evs)
    moving = law == LAW_YIELD or law == LAW_REDEPOSIT
    Md0 = f0[2 * K]
    J = np.zeros((n, n))
    yp = y.copy()
    nub = cell_nu(D, K).copy()
    cols, sizes, single = _column_groups(K, Kl, colour)
    hs = np.zeros(n)
    rows = np.empty(6, np.int64)
    for g in range(sizes.size):
        for q in range(sizes[g]):
            j = cols[g, q]
            if j < K:
                h = du_step(y[:K], j, uscale, y[2 * K] / K, nub[j], P)
            elif j < 2 * K:
                h = 1e-8 * max(abs(y[j]), 1.0)
            elif j == 2 * K:
                h = 1e-7 * y[j]
            else:
                h = 1e-8 * max(abs(y[j]), 1.0)
            yp[j] = y[j] + h
            hs[j] = yp[j] - y[j]
        if moving and Kl > 0:
            _layer_rates(yp, K, N, Ndot, Ub, Ubdot, P, MT, Mseed, law, ti, G0, Tin, bnu, bkind, dmb, lawp, Kl, Pl, lk,
                         lnu, Dl, Md0 if math.isfinite(Md0) else 0.0, f1, D, evs)
            f1[2 * K] = Md0
        elif moving:
            # the operator and the remap at the fixed interface speed Ṁ_s(y)
            Ms = yp[2 * K]
            op.evaluate(yp[:K], yp[K:2 * K], Ms / K, N, Ndot, Ub, 0.0, P, f1[:K], f1[K:2 * K], D)
            if Md0 != 0.0 and math.isfinite(Md0):
                op.add_remap(yp[:K], np.exp(yp[K:2 * K]), Ms / K, Md0, Ub, Tin, f1[:K], f1[K:2 * K])
            f1[2 * K] = Md0
        else:
            _layer_rates(yp, K, N, Ndot, Ub, Ubdot, P, MT, Mseed, law, ti, G0, Tin, bnu, bkind, dmb, lawp, Kl, Pl, lk,
                         lnu, Dl, nan, f1, D, evs)
        for q in range(sizes[g]):
            j = cols[g, q]
            if single[g]:
                for i in range(n):
                    J[i, j] = (f1[i] - f0[i]) / hs[j]
            else:
                for k in range(_stencil_rows(j, K, Kl, rows)):
                    i = rows[k]
                    J[i, j] = (f1[i] - f0[i]) / hs[j]
            yp[j] = y[j]
    if moving and math.isfinite(Md0):
        # r: the rates per unit Ṁ_s (the remap of the law's sign) and 1 in the M_s row
        sgn = 1.0 if law == LAW_YIELD else -1.0
        r = np.zeros(n)
        if Kl > 0:
            wl = y[2 * K + 1:]
            op.add_remap(y[:K], np.exp(y[K:2 * K]), y[2 * K] / K, sgn, Ub, math.exp(wl[0]), r[:K], r[K:2 * K])
            add_locked_remap(np.exp(wl), (MT - y[2 * K]) / Kl, sgn, math.exp(y[2 * K - 1]), r[2 * K + 1:])
            for i in range(2 * K + 1, n):
                r[i] *= sgn
        else:
            op.add_remap(y[:K], np.exp(y[K:2 * K]), y[2 * K] / K, sgn, Ub, Tin, r[:K], r[K:2 * K])
        for i in range(2 * K):
            r[i] *= sgn
        r[2 * K] = 1.0
        us = max(abs(Ub), abs(y[K - 1]), 1e-3)
        for c in range(7 + min(Kl, 3)):
            if c < 3:
                j = K - 1 - c
                h = 1e-4 * max(abs(y[j]), us)
                if P[op.EPS_U] > 0.0:
                    # within the smoothed interface friction, which turns over a slip of
                    # ε_slip: a wider secant (1e-4 m/s at u_L = 1 m/s) had the wrong sign in a
                    # redepositing loose layer, and Newton failed at every step above 1e-4 s
                    h = min(h, 0.2 * P[op.EPS_U])
            elif c < 6:
                j = 2 * K - 1 - (c - 3)
                h = 1e-4
            elif c == 6:
                j = 2 * K
                h = 1e-4 * y[j]
            else:
                # the three top locked cells (conducting interface): the speed depends on ln T
                # of the two top ones and on their rates, which reach the third
                j = 2 * K + 1 + (c - 7)
                h = 1e-4
            yp[j] = y[j] + h
            _layer_rates(yp, K, N, Ndot, Ub, Ubdot, P, MT, Mseed, law, ti, G0, Tin, bnu, bkind, dmb, lawp, Kl, Pl, lk,
                         lnu, Dl, nan, f1, D, evs)
            Mp = f1[2 * K]
            yp[j] = y[j] - h
            _layer_rates(yp, K, N, Ndot, Ub, Ubdot, P, MT, Mseed, law, ti, G0, Tin, bnu, bkind, dmb, lawp, Kl, Pl, lk,
                         lnu, Dl, nan, f1, D, evs)
            yp[j] = y[j]
            dM = (Mp - f1[2 * K]) / (2.0 * h)
            if math.isfinite(dM):
                for i in range(n):
                    J[i, j] += r[i] * dM
    # leave D (the warm starts of the next evaluations) at the base state, as block_jacobian
    # does: left at the last perturbed state, the next Newton iterations of a redepositing
    # layer started their wall solves elsewhere and failed 7x as often
    _layer_rates(y, K, N, Ndot, Ub, Ubdot, P, MT, Mseed, law, ti, G0, Tin, bnu, bkind, dmb, lawp, Kl, Pl, lk, lnu, Dl,
                 nan, f1, D, evs)
    # a state where the interface speed does not exist (NaN rates: the stepper rejects the
    # step) still needs a finite matrix for the Newton iteration that will shrink the step
    for i in range(n):
        for j in range(n):
            if not math.isfinite(J[i, j]):
                J[i, j] = 0.0
    return J


@jit
def _compact(nu, kind, state, dmb, Ms, N, g, S, lawp):
    """Compact, in place, every locked bin on the loose branch whose yield stress is below S
    (Pa) to the density whose strength equals S (capped at the critical state); returns
    how many bins changed."""
    nb = nu.size
    b0 = int(math.ceil(Ms / dmb))
    n = 0
    for b in range(max(b0, 0), nb):
        if kind[b] > 0.5:
            continue
        s = N + g * (b + 0.5) * dmb
        mu = mu_yield_L(nu[b], s, kind[b], lawp)
        if mu < lawp[L_SINPHI] and s * mu < S:
            target = min(S / s, lawp[L_SINPHI])
            nu[b] = nu_for_strength_L(target, s, lawp)
            state[b] = STATE_COMPACTED
            n += 1
    return n


@jit
def _loose_mask(nu, kind, dmb, N, g, lawp):
    nb = nu.size
    out = np.zeros(nb, dtype=np.bool_)
    for b in range(nb):
        if kind[b] > 0.5:
            continue
        s = N + g * (b + 0.5) * dmb
        out[b] = mu_yield_L(nu[b], s, kind[b], lawp) < lawp[L_SINPHI] * (1 - 1e-9)
    return out


class LockedLayerPDE(ShearModel):
    r"""A shear layer at the upper plate over a locked layer that moves with the lower plate
    (docs/model.md §5): the equations of :class:`~transient.models.shear.GranularShearPDE`
    on the layer :math:`m \in [0, M_s(t)]`, in its own coordinate
    :math:`\xi = m/M_s \in [0, 1]`, plus the interface law for its mass:

    .. math::
        \partial_t u|_\xi = -\partial_m \tau + R_u , \qquad
        \tfrac32 \partial_t T|_\xi = (\text{as GranularShearPDE}) + R_T ,

        \frac{dM_s}{dt} = \frac{M_T}{t_i}\left[\frac{(S_b - S_y)_+}{S_y}
            - \frac{(S_c - S_b)_+}{S_c}\,\frac{M_s - M_\mathrm{seed}}{M_s}\right]

    where :math:`S_b` is the shear stress at the interface, :math:`S_y = \sigma_b
    \max(\mu_y, \sin\phi)` the strength of the locked material below it
    (:math:`\sigma_b = N + g M_s`, :math:`\mu_y` from :mod:`transient.physics.yield_law`),
    :math:`S_c = N_f(\nu_b) \sin\phi` the sliding friction of the layer's own material at
    its base, :math:`t_i` the interface rate constant ``yield_time`` (s; this finite-rate
    law is the option, the default ``yield_time`` = 0 is its limit t_i → 0: held, or
    :math:`dM_s/dt` such that :math:`S_b = S_y` while yielding, :math:`S_b = S_c` while
    redepositing, docs/model.md §8.3), and
    :math:`R_u, R_T` the remap of u and T through the cell faces that move with the
    stretching layer (upwind; material that yields enters at u_L and T_in).

    Fields ``u`` and ``lnT`` on a py-pde grid over ξ; the extra unknown is M_s (kg/m²).
    The locked material is a :class:`~transient.models.bins.LockedLayer`; between steps
    the post-step hook locks redeposited bins and compacts loose ones.
    """

    extra_names = ("M_s",)

    def __init__(self, mat: Material, physics: Physics, *, u_L: History, N: History, locked: LockedLayer,
                 M_s0: float | None = None, T_in: float = 1e-8, constraint_time: float = TAU_G,
                 event_margin: float = EVENT_MARGIN, T_locked0: float | None = None):
        """
        Args:
            mat: material parameters (SI)
            physics: switches, regularisations and the interface law (``yield_time`` t_i in s,
                ``seed``: the seed layer's mass as a fraction of M_T)
            u_L, N: driving histories (m/s, Pa)
            locked: the locked material (its densities and states per bin)
            M_s0: initial mass of the shear layer, kg/m² (default the seed)
            T_in: granular temperature of material entering the layer on yield, m²/s² (a wall-like
                interface; a conducting one brings in the locked top cell's T)
            T_locked0: initial granular temperature of the locked layer (m²/s², > 0; default
                T_in), with ``physics.interface_energy = "conducting"``
            constraint_time: τ_G (s, > 0; default ``TAU_G`` = 1e-5 s), the relaxation time of
                what the discretisation leaves of the rate-independent limit's constraint
                (``_limit_rate``); unused by the finite-rate law. Exposed to show that a
                settled state after ramps does not depend on it (protocols/
                yield_convergence.py, docs/numerics.md §11.2) and that one after a sudden
                jump converges at first order in it (protocols/constraint_time.py), not as
                a physical parameter.
            event_margin: (0, 1e-2], default ``EVENT_MARGIN`` = 1e-6: how far, as a fraction
                of the bound, the stress on a held interface must move beyond where it
                stopped before the interface yields or redeposits again (numerical, exposed
                to show its effect, docs/numerics.md §11.1–11.2).
        """
        super().__init__(mat, physics, u_L, N, "load")
        #: cells K_l of the locked layer's conduction grid (docs/numerics.md §15): 0 with a
        #: wall-like interface (no extra unknowns), ``physics.conduction_cells`` with a
        #: conducting one (the unknowns ln T of the locked cells follow M_s in y)
        self.Kl = int(physics.conduction_cells) if physics.interface_energy == "conducting" else 0
        if self.Kl:
            self.extra_names = ("M_s",) + tuple(f"lnT_locked_{i}" for i in range(self.Kl))
        self.P_plate = param_vector(mat, physics, bottom="plate")  # the locked grid's lower plate
        # the interface face [K_l, M_T, ν_0, ν_1] (written per evaluation) and the fraction of
        # M_T below which the locked layer counts as gone: the whole sample shears
        self._lk = np.zeros(5)
        self._lk[4] = float(physics.min_locked) if self.Kl else MIN_LOCKED_WALL
        self._lnu = np.zeros(self.Kl)
        self._Dl = new_locked_diag(max(self.Kl, 2))
        T_l0 = float(T_in) if T_locked0 is None else float(T_locked0)
        if not (math.isfinite(T_l0) and T_l0 > 0):
            raise ParameterError(f"parameter 'T_locked0' = {T_locked0!r} m2 s-2 is outside the allowed range > 0")
        #: ln T (m²/s²) of the locked cells, from the interface down (empty at a wall)
        self.lnT_locked = np.full(self.Kl, math.log(T_l0))
        self.locked = locked
        self.M = mat.M_T  # the whole sample; the layer is M_s
        self.M_seed = physics.seed * mat.M_T
        self.M_s = max(M_s0 if M_s0 is not None else self.M_seed, self.M_seed)
        self.yield_time = float(physics.yield_time)  # 0: the rate-independent limit
        #: the interface law in force (LAW_*): the finite-rate law, or the set of the limit
        self.law = LAW_RATE if self.yield_time > 0 else LAW_HELD
        self.constraint_time = constraint_time
        self.event_margin = event_margin
        #: difference the Jacobian in coloured groups of columns (``_column_groups``); False:
        #: column by column, as before (kept to compare the two)
        self.coloured_jacobian = True
        #: (t, law) at every switch of the limit's set, for the records of the past
        self.law_journal: list[tuple[float, int, float]] = []
        #: G where the moving set in force was entered (Pa; see ``_limit_rate``)
        self.G0 = 0.0
        self._t_end = math.inf  # see begin_interval
        self._drive_memo = None  # see _drive
        self._held_offset = np.zeros(2)  # see event_functions
        self.T_in = float(T_in)
        self.P = param_vector(mat, physics, bottom="interface")
        self.lawp = law_vector(mat)
        self.locked.M_mark = self.M_s
        self.locked.has_loose = bool(np.any(_loose_mask(locked.nu, locked.kind, locked.dmb, N(0.0),
                                                        self.P[op.GRAV], self.lawp)))
        self.events: list[tuple[float, str, float]] = []

    @property
    def constraint_time(self) -> float:
        """τ_G (s): relaxation time of what the discretisation leaves of the limit's
        constraint (docs/numerics.md §11.2: the settled state does not depend on it)."""
        return self.tau_G

    @constraint_time.setter
    def constraint_time(self, value: float) -> None:
        v = value
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v > 0):
            raise ParameterError(f"parameter 'constraint_time' = {value!r} s is outside the allowed range > 0 "
                                 "(finite)")
        self.tau_G = float(v)

    @property
    def event_margin(self) -> float:
        """Fraction of the bound by which the stress on a held interface must move beyond
        where it stopped before the interface moves again (``EVENT_MARGIN``)."""
        return self._event_margin

    @event_margin.setter
    def event_margin(self, value: float) -> None:
        v = value
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (0 < v <= 1e-2):
            raise ParameterError(f"parameter 'event_margin' = {value!r} is outside the allowed range (0, 1e-2]")
        self._event_margin = float(v)

    # unknowns -----------------------------------------------------------------------
    def grid(self, points: int) -> CartesianGrid:
        """Uniform grid over the layer's normalised mass coordinate ξ ∈ [0, 1]."""
        return CartesianGrid([[0.0, 1.0]], [points], periodic=False)

    def get_extra(self) -> np.ndarray:
        """[M_s] (kg/m²), then ln T of the locked cells with a conducting interface."""
        if self.Kl:
            return np.concatenate([[self.M_s], self.lnT_locked])
        return np.array([self.M_s])

    def set_extra(self, values) -> None:
        self.M_s = float(values[0])
        if self.Kl:
            self.lnT_locked = np.array(values[1:1 + self.Kl], float)

    def extra_atol(self) -> np.ndarray:
        """1e-8 M_T for M_s; 1e-6 for ln T of the locked cells (the default ``run.atol_lnT``)."""
        if self.Kl:
            return np.concatenate([[1e-8 * self.mat.M_T], np.full(self.Kl, 1e-6)])
        return np.array([1e-8 * self.mat.M_T])

    def _split(self, y: np.ndarray) -> int:
        """K, the shear layer's cells, of a flattened state y = [u, ln T, M_s, ln T_locked]."""
        return (y.size - 1 - self.Kl) // 2

    def begin_interval(self, t0: float, t1: float) -> None:
        """The stepper's stretch without kinks ends at t1 (s): there the driving is taken
        left-continuous, so that the step that lands on a kink sees the segment it integrated
        (the limit's interface speed and its events depend on dN/dt and du_L/dt)."""
        self._t_end = float(t1)

    def _drive(self, t, left):
        # N, dN/dt, u_L, du_L/dt at t: the Newton iterations, the event functions and the
        # Jacobian of one step all ask for the same t, and the histories are immutable
        m = self._drive_memo
        if m is not None and m[0] == t and m[1] == left and m[2] is self.N and m[3] is self.u_L:
            return m[4]
        v = (self.N(t, left), self.N.slope(t, left), self.u_L(t, left), self.u_L.slope(t, left))
        self._drive_memo = (t, left, self.N, self.u_L, v)
        return v

    def _args(self, t, bins=None, law=None, G0=None):
        nu, kind = (self.locked.nu, self.locked.kind) if bins is None else bins
        return (*self._drive(t, t >= self._t_end), self.P,
                self.mat.M_T, self.M_seed,
                self.law if law is None else law, self.yield_time if self.law == LAW_RATE else self.tau_G,
                self.G0 if G0 is None else G0, self.T_in, nu, kind, self.locked.dmb, self.lawp,
                self.Kl, self.P_plate, self._lk, self._lnu, self._Dl)

    # rates --------------------------------------------------------------------------
    def evaluate(self, data: np.ndarray, t: float, extra=None, context=None) -> Evaluation:
        """Rates and diagnostics; ``extra`` = [M_s] (kg/m², default the current one; with a
        conducting interface followed by ln T of the locked cells), ``context`` = (ν, kind,
        law, G0) of the bins, the interface law and its constraint offset as the right-hand
        side saw them at t (for stored states of the past, see :meth:`LockedLayer.as_of` and
        :meth:`law_as_of`). The rate of M_s is ``diag.M_s_dot``."""
        return self._evaluate_full(data, t, extra, context)[0]

    def _evaluate_full(self, data: np.ndarray, t: float, extra=None, context=None):
        """(Evaluation, rates of the extra unknowns, locked-grid diagnostics Dl (rows L_*),
        the locked cells' ν) of :meth:`evaluate`."""
        K = data.shape[1]
        if extra is None:
            ex = self.get_extra()
        else:
            ex = np.atleast_1d(np.asarray(extra, float))
            if ex.size < 1 + self.Kl:  # only M_s given: the current locked temperatures
                ex = np.concatenate([ex[:1], self.lnT_locked])
        y = np.concatenate([np.ravel(data), ex[:1 + self.Kl]])
        out = np.empty(2 * K + 1 + self.Kl)
        D = op.new_diag(K)
        bins, law, G0 = (None, None, None) if context is None else \
            (context[:2], context[2] if len(context) > 2 else None, context[3] if len(context) > 3 else None)
        ok = _layer_rates(y, K, *self._args(t, bins, law, G0), math.nan, out, D, np.empty(2))
        return (Evaluation(out[:2 * K].reshape(2, K), Diagnostics(D, K), bool(ok)), out[2 * K:].copy(),
                self._Dl.copy(), self._lnu.copy())

    def ode_functions(self, K: int):
        """(fun, jac) of y = [u, ln T, M_s] for the implicit steppers (dense Jacobian), under
        the interface law in force when they are called; fun returns NaN where the operator
        failed or M_s left (0, M_T]."""
        D = op.new_diag(K)
        evs = np.empty(2)
        uscale = max(float(np.max(np.abs(self.u_L.v))), 1e-3)

        def fun(t, y):
            out = np.empty(2 * K + 1 + self.Kl)
            if not (y[2 * K] > 0 and (self.Kl == 0 or y[2 * K] < self.mat.M_T)):
                out[:] = np.nan
                return out
            if not _layer_rates(np.ascontiguousarray(y), K, *self._args(t), math.nan, out, D, evs):
                out[:] = np.nan
            return out

        def jac(t, y):
            return _layer_jacobian(np.ascontiguousarray(y), K, *self._args(t), D, uscale, self.coloured_jacobian)

        return fun, jac

    # the rate-independent limit: events between its sets ----------------------------
    def _raw_events(self, K: int, law: int | None = None):
        D = op.new_diag(K)
        out = np.empty(2 * K + 1 + self.Kl)

        def ev(t, y):
            evs = np.empty(2)
            if not (y[2 * K] > 0 and _layer_rates(np.ascontiguousarray(y), K, *self._args(t, law=law), math.nan, out,
                                                  D, evs)):
                return np.full(2, -1.0)  # an unevaluable trial state is no event
            return evs

        return ev

    def event_functions(self, K: int):
        """Event values of the interface law in force, as a function ``ev(t, y)`` → array (2):
        an event is an upward zero crossing. Held: (S_b − S_y)/S_y (the stress reaches the
        yield line) and (S_c − S_b)/S_c (it falls below the sliding friction; only above the
        seed), each less what it was when the interface was last held, if that was ≥ 0, and
        less ``event_margin`` (default ``EVENT_MARGIN``; a layer held where it stopped, on the line or at a
        redeposition point, yields or redeposits again only once the stress moves beyond
        where it stopped). Yielding: −Ṁ*/M_T (the interface would have to move back up; Ṁ*
        the speed that holds the constraint's residual where it is, see ``_limit_rate``:
        the full speed's correction G/τ_G would turn every error of a dense-output state into
        a spurious crossing) and M_s/M_T − 1 (all of the sample shears). Redepositing:
        Ṁ*/M_T and (M_seed − M_s)/M_T. None under the
        finite-rate law (it has no events)."""
        if self.law == LAW_RATE:
            return None
        raw = self._raw_events(K)

        def ev(t, y):
            e = raw(t, y)
            return e - self._held_offset if self.law == LAW_HELD else e

        return ev

    def handle_event(self, t: float, y: np.ndarray, k: int | None) -> np.ndarray:
        """Switch the set of the rate-independent limit at the event ``k`` of
        :meth:`event_functions`, located at t (s) in the state y; k = None at the start of an
        integration: switch if an event of the set in force already holds there. From the
        held set the interface starts to yield (k = 0) or to redeposit (k = 1), unless it
        would then move the wrong way (the stress only touched the line); a constraint found
        violated by more than ``VIOLATION`` (after a jump of the driving) is restored within
        τ_G whatever the natural speed; from either moving set it is held again. The state is continuous across a switch (only dM_s/dt
        jumps), so y is returned unchanged."""
        if self.law == LAW_RATE:
            return y
        K = self._split(y)
        law0 = self.law
        if k is None:
            e = self.event_functions(K)(t, y)
            k = 0 if e[0] >= 0.0 else (1 if e[1] >= 0.0 else None)
        if k is not None:
            if self.law == LAW_HELD_OVER:
                if k == 0:
                    self.law, self.G0 = LAW_YIELD, 0.0  # the stress stopped falling: restore the line
                else:
                    self.law = LAW_HELD
            elif self.law == LAW_HELD:
                violation = float(self._raw_events(K, LAW_HELD)(t, y)[k])
                self.law = LAW_YIELD if k == 0 else LAW_REDEPOSIT
                if violation > VIOLATION:
                    self.G0 = 0.0  # restore the violated constraint within τ_G
                else:
                    self.G0 = self.constraint(t, y)
                    if self._raw_events(K)(t, y)[0] >= 0.0:
                        self.law = LAW_HELD  # it would move the wrong way: the stress only touched the line
            elif k == 1:
                # the whole sample shears (yield) or only the seed is left (redeposition):
                # held exactly there, so that no event of the held set can fire again at once
                self.law = LAW_HELD
                y = y.copy()
                y[2 * K] = self.mat.M_T * (1.0 - self._lk[4]) if law0 == LAW_YIELD else self.M_seed
                self.M_s = float(y[2 * K])
            elif self.law == LAW_YIELD and self._raw_events(K, LAW_HELD)(t, y)[0] > VIOLATION:
                self.law = LAW_HELD_OVER  # restoring the line, the stress fell faster by itself
            else:
                self.law = LAW_HELD
            if self.law == LAW_HELD:
                # held from here: its events count from where the stress is now (the
                # constraint it left holds to ~1e-9 of its scale), plus EVENT_MARGIN
                self._held_offset = np.maximum(self._raw_events(K, LAW_HELD)(t, y), 0.0) + self.event_margin
        if self.law != law0:
            self.law_journal.append((float(t), self.law, self.G0))
            self.events.append((float(t), "interface " + LAW_NAMES[self.law], float(y[2 * K])))
        return y

    def law_as_of(self, times) -> list[tuple[int, float]]:
        """(law, G0 in Pa) of the interface in force at each of ``times`` (s); a switch at t_e
        counts from t_e on."""
        times = np.asarray(times, float)
        law0 = LAW_RATE if self.yield_time > 0 else LAW_HELD
        if not self.law_journal:
            return [(self.law, self.G0)] * times.size if self.law == LAW_RATE else [(law0, 0.0)] * times.size
        te = np.array([j[0] for j in self.law_journal])
        laws = [(law0, 0.0)] + [(j[1], j[2]) for j in self.law_journal]
        idx = np.searchsorted(te, times, side="right")
        return [laws[i] for i in idx]

    def constraint(self, t: float, y: np.ndarray, law: int | None = None) -> float:
        """G (Pa) of the moving set ``law`` (default: the one in force) at t (s) in the
        flattened state y: S_b − S_y yielding, S_b − S_c redepositing."""
        K = self._split(y)
        law = self.law if law is None else law
        L = self.locked
        lk = self._lk.copy()
        wl0 = wl1 = 0.0
        if self.Kl:
            nu_l = np.empty(self.Kl)
            locked_cell_nu(float(y[2 * K]), self.mat.M_T, L.nu, L.dmb, nu_l)
            lk[:4] = self.Kl, self.mat.M_T, nu_l[0], nu_l[1]
            wl0, wl1 = float(y[2 * K + 1]), float(y[2 * K + 2])
        return float(_gap(law, y[K - 1], y[K - 2], y[2 * K - 1], y[2 * K - 2], float(y[2 * K]), K, self.N(t),
                          self.u_L(t), self.P, L.nu, L.kind, L.dmb, self.lawp, np.empty(NWALL), lk, wl0, wl1))

    def make_evolution_rate(self, state, backend):
        raise NotImplementedError("a shear layer over a locked layer has an extra unknown (its mass) that "
                                  "py-pde's field solvers cannot carry; use the solver 'bdf' or 'radau'")

    # between steps ------------------------------------------------------------------
    def make_post_step_hook(self, state, backend="numpy"):
        """After each accepted step (M_s already set by the solver): lock the bins the
        interface has moved up past (redeposition) and compact loose locked material that
        carries more than its strength. ``post_step_data["restart"]`` becomes True when this
        changed the rates of the current state (under the limit: the strength at the
        interface of a yielding layer, by more than 1e-6 of it: a redeposited bin reached),
        so that the stepper restarts instead of carrying a history across the discontinuity."""

        def hook(state_data, t, post_step_data):
            L = self.locked
            if self.law == LAW_HELD and np.any(self._held_offset > EVENT_MARGIN):
                # the held interface yields again once the stress passes the line by the
                # margin: an offset left by a stop above it (a violated constraint that
                # the stress relieved itself) follows the stress down, never up
                K = state_data.shape[1]
                raw = self._raw_events(K, LAW_HELD)(t, np.concatenate([state_data.ravel(), self.get_extra()]))
                self._held_offset = np.maximum(np.minimum(self._held_offset, np.maximum(raw, 0.0) + EVENT_MARGIN),
                                               EVENT_MARGIN)
            if not (L.has_loose or self._redepositing()):
                L.M_mark = self.M_s
                return state_data, post_step_data
            before = self.evaluate(state_data, t)
            Ti = before.diag.T_wall_bottom if self.Kl else None
            Sy0 = self.interface_strength(t, T_i=Ti)
            if self._lock_and_compact(state_data, t, before):
                after = self.evaluate(state_data, t)
                Sy1 = self.interface_strength(t, T_i=Ti)
                if self.law == LAW_RATE:
                    # any change of the rates (through the strength at the interface)
                    r0 = np.concatenate([before.rates.ravel(), [before.diag.M_s_dot]])
                    r1 = np.concatenate([after.rates.ravel(), [after.diag.M_s_dot]])
                    jump = not np.all(np.abs(r1 - r0) <= 1e-12 * np.maximum(np.abs(r0), 1e-300) + 1e-300)
                else:
                    # the limit's rates depend on the bins only while the interface yields, and
                    # only through the strength at the interface (held or redepositing, only
                    # the events see it, and they are located afresh in every step).
                    # Compaction just below the interface while the stress rises moves that
                    # strength by ~1e-9 per step, continuously, and the interface takes it up
                    # at once: no reason to restart; a redeposited bin changes it by far more.
                    jump = self.law == LAW_YIELD and abs(Sy1 - Sy0) > 1e-6 * abs(Sy0)
                if jump:
                    post_step_data["restart"] = True
                    post_step_data["restarts"] = post_step_data.get("restarts", 0) + 1
            return state_data, post_step_data

        return hook, {"restart": False, "restarts": 0}

    def interface_strength(self, t: float, M_s: float | None = None, T_i: float | None = None) -> float:
        """Yield stress S_y (Pa) of the locked material at the interface at t (s), with the
        current bins: (N + g M_s) max(μ_y, sin φ), interpolated between bin centres; with a
        conducting interface at the temperature T_i (m²/s²) the heated strength of
        docs/model.md §13.4 (T_i = None: the cold one)."""
        M = self.M_s if M_s is None else float(M_s)
        L = self.locked
        sig = self.N(t) + self.P[op.GRAV] * M
        if T_i is not None:
            return float(_strength_heated(M, sig, float(T_i), L.nu, L.kind, L.dmb, self.lawp, self.P))
        return float(_strength(M, sig, L.nu, L.kind, L.dmb, self.lawp))

    def _redepositing(self) -> bool:
        """The interface has moved up since the last step, outside the seed region."""
        L = self.locked
        return self.M_s < L.M_mark - 1e-12 * self.mat.M_T and L.M_mark > 2.0 * self.M_seed

    def _lock_and_compact(self, data, t: float, ev: Evaluation) -> bool:
        """Redeposition and compaction bookkeeping; True if any bin changed."""
        M_s = self.M_s
        L = self.locked
        changed = False
        # redeposition: bins the interface has moved up past lock again (the seed region
        # m < 2 M_seed always shears and is never marked)
        if self._redepositing():
            nu_b = float(ev.diag.nu[-1])
            b0 = max(int(math.floor(M_s / L.dmb)), 0)
            b1 = min(int(math.ceil(L.M_mark / L.dmb)), L.nb)
            span = np.arange(b0, b1)
            nu_old, kind_old = L.nu[span].copy(), L.kind[span].copy()
            mc = (span + 0.5) * L.dmb
            mark = span[(M_s <= mc) & (mc < L.M_mark) & (mc >= 2.0 * self.M_seed)]
            if mark.size:
                L.nu[mark] = nu_b
                L.kind[mark] = KIND_CRITICAL
                L.state[mark] = STATE_REDEPOSITED
                L.log_change(t, span, nu_old, kind_old)
                changed = True
                if not self.events or self.events[-1][1] != "redeposit":
                    self.events.append((t, "redeposit", M_s))
        L.M_mark = M_s
        if L.has_loose:
            S = ev.diag.S_bottom
            if S > 0:
                nu_old = L.nu.copy()
                n_c = _compact(L.nu, L.kind, L.state, L.dmb, M_s, self.N(t), self.P[op.GRAV], S, self.lawp)
                if n_c > 0:
                    ch = np.nonzero(L.nu != nu_old)[0]
                    L.log_change(t, ch, nu_old[ch], L.kind[ch])  # compaction keeps the kind
                    changed = True
                else:
                    L.has_loose = bool(np.any(_loose_mask(L.nu, L.kind, L.dmb, self.N(t), self.P[op.GRAV],
                                                          self.lawp)))
        return changed

    # steady criterion ---------------------------------------------------------------
    def steady_quantities(self, ev: Evaluation, t: float):
        vals, scales = super().steady_quantities(ev, t)
        # the interface must have stopped moving too
        vals, scales = np.append(vals, self.M_s), np.append(scales, self.mat.M_T)
        if self.Kl:
            # and a conducting locked layer must have stopped warming: its conduction time over
            # a few d (~0.3 s at 160 Pa, 0.25 m/s) is longer than the shear layer's
            E_l = float(np.sum(np.exp(self.lnT_locked)))
            vals, scales = np.append(vals, E_l), np.append(scales, max(E_l, 1e-300))
        return vals, scales

    # budgets and records ------------------------------------------------------------
    def budgets(self, data: np.ndarray, t: float, M_s: float, bins=None, lnT_locked=None):
        r"""Momentum and pseudo-thermal energy budgets of the shear layer and of the sample at
        one state; returns (terms, evaluation).

        ``terms`` (SI): ``M_s_dot`` (kg m⁻² s⁻¹), ``P_x``, ``P_sample`` (kg m⁻¹ s⁻¹),
        ``dPdt``, ``F_lower``, ``F_upper``, ``P_remap``, ``F_plate``, ``dP_sample_dt`` (Pa),
        ``E_PT`` (J m⁻²), ``dEdt``, ``Q_heat``, ``Q_diss``, ``Q_comp``, ``q_lower``,
        ``q_upper``, ``E_remap`` (W m⁻²). Exact identities of the discrete operator (derived
        below; round-off only, whatever the state):

            dP_x/dt       = F_lower + F_upper + P_remap
            dE_PT/dt      = Q_heat − Q_diss + Q_comp + q_lower + q_upper + E_remap
            dP_sample/dt  = F_plate + F_upper

        Derivation. The state is (u_j, T_j, M_s), j = 0 … K−1 from the upper plate; the cells
        have the mass Δm = M_s/K, so a cell's mass changes with Ṁ_s = dM_s/dt, and
        P_x = Δm Σ u_j, E_PT = (3/2) Δm Σ T_j. The rates are the operator's plus the remap of
        :func:`~transient.discrete.operator.add_remap`: with ṁ_f = (f/K) Ṁ_s the upward mass
        flux through face f (f = 0 the upper plate, f = K the interface) and û_f, T̂_f the
        upwind values there (û_f = u_f, the cell below, if ṁ_f > 0, else u_{f−1}, the cell
        above; at the interface û_K = U_b = u_L, T̂_K = T_in if Ṁ_s > 0 (yield), else
        u_{K−1}, T_{K−1}):

            Δm du_j/dt         = τ_j − τ_{j+1} + ṁ_{j+1}(û_{j+1} − u_j) − ṁ_j(û_j − u_j)
            (3/2) Δm dT_j/dt   = q_{j+1} − q_j + Π_j − Φ_j + C_j
                                 + (3/2)[ṁ_{j+1}(T̂_{j+1} − T_j) − ṁ_j(T̂_j − T_j)]

        (Φ_j the dissipation, C_j the compression work, both per cell). Then

            dP_x/dt = (Ṁ_s/K) Σ u_j + Σ Δm du_j/dt.

        The stresses telescope, Σ (τ_j − τ_{j+1}) = τ_0 − τ_K = F_upper + F_lower. In the
        remap, Σ_j (ṁ_{j+1} − ṁ_j) u_j = (Ṁ_s/K) Σ u_j cancels the stretching term exactly
        (ṁ_{j+1} − ṁ_j = Ṁ_s/K for every cell), and the face fluxes telescope because both
        cells at a face use the same upwind value: Σ_j (ṁ_{j+1} û_{j+1} − ṁ_j û_j) =
        ṁ_K û_K − ṁ_0 û_0 = Ṁ_s û_K (ṁ_0 = 0: the upper plate does not move in m). Hence

            P_remap = Ṁ_s û_K,      and likewise      E_remap = (3/2) Ṁ_s T̂_K:

        yield brings in material at the lower-wall speed (P_remap = Ṁ_s u_L, E_remap =
        (3/2) Ṁ_s T_in ≈ 0); redeposition takes away material with the bottom cell's
        velocity and PT energy (the upwind cell value, not the wall value u_w). The PT energy
        of redeposited material is lost to the sample: the locked layer carries none.

        Whole sample: the locked layer, mass M_T − M_s, moves rigidly with the lower plate,
        P_sample = P_x + (M_T − M_s) u_L. Its balance, dP_locked/dt = F_plate − F_lower −
        P_remap (the force of the plate, the reaction of the shear layer on its surface, and
        the momentum that leaves with the mass), gives the plate's force on the sample

            F_plate = F_lower + Ṁ_s(û_K − u_L) + (M_T − M_s) du_L/dt,

        with dP_sample/dt = F_plate + F_upper. Yield (û_K = u_L) adds nothing: the entering
        material already moves with the plate; redeposition adds the force that brings the
        redeposited material from u_{K−1} to the plate speed. du_L/dt is right-continuous at
        kinks of the driving, so F_plate jumps there. M_s here is the integrated layer mass
        (the seed included) and M_T − M_s the locked mass (= ``LockedLayer.mass_locked``).

        Conducting interface (``physics.interface_energy = "conducting"``, ``lnT_locked`` the
        K_l unknowns ln T_i, default the current ones). Yield brings in the locked top cell's
        T_0 (T̂_K = T_0), and the locked grid (cells of mass δ = (M_T − M_s)/K_l, upward mass
        flux ṁ_i = Ṁ_s(1 − i/K_l) through its face i, ``add_locked_remap``) loses exactly
        what the layer gains, since both use the same upwind value at the interface. The same
        telescoping as above gives, with E_l = (3/2) δ Σ T_i,

            dE_l/dt = q_top,l − Q_diss,l − D_plate + E_remap,l,   E_remap,l = −(3/2) Ṁ_s T̂_K,

        (q_top,l = −q_l,0 the flux the locked grid draws from the interface, D_plate = −q_l,K_l
        the flux into the lower plate), and for the whole sample E_sample = E_PT + E_l

            dE_sample/dt = Q_heat − Q_diss + Q_comp + q_upper − Q_diss,l − D_plate
                           + (q_lower + q_top,l) + (E_remap + E_remap,l),

        where q_lower + q_top,l (the two sides of the interface flux) vanishes to the lower
        wall solve's tolerance and E_remap + E_remap,l to round-off: no PT energy is lost at
        the interface any more. Further ``terms``: ``T_interface`` (m²/s²), ``E_PT_locked``,
        ``E_PT_sample`` (J m⁻²), ``dE_locked_dt``, ``dE_sample_dt``, ``q_locked_top``,
        ``Q_diss_locked``, ``D_plate``, ``E_remap_locked`` (W m⁻²).
        """
        K = data.shape[1]
        extra = [M_s] if lnT_locked is None else np.concatenate([[M_s], lnT_locked])
        ev, rates_x, Dl, nu_l = self._evaluate_full(data, t, extra, bins)
        d = ev.diag
        rates = ev.rates
        Mdot = d.M_s_dot
        u = np.asarray(data[0], float)
        T = d.T
        dm = M_s / K
        uL = self.u_L(t)
        # the upwind values at the interface, chosen exactly as in operator.add_remap
        # (its flux through face K is computed as K·Ṁ_s/K, whose sign is Ṁ_s's)
        mb = K * Mdot / K
        u_up = uL if mb > 0.0 else u[K - 1]
        Kl = self.Kl
        if Kl:
            wl = self.lnT_locked if lnT_locked is None else np.asarray(lnT_locked, float)
            Tl = np.exp(wl)
            T_up = Tl[0] if mb > 0.0 else T[K - 1]
        else:
            T_up = self.T_in if mb > 0.0 else T[K - 1]
        F_lower, F_upper = d.S_bottom, float(d.tau[0])
        dPdt = dm * np.sum(rates[0]) + Mdot / K * np.sum(u)
        terms = {
            "M_s_dot": Mdot,
            "P_x": dm * np.sum(u), "dPdt": dPdt,
            "F_lower": F_lower, "F_upper": F_upper, "P_remap": Mdot * u_up,
            "P_sample": dm * np.sum(u) + (self.mat.M_T - M_s) * uL,
            "F_plate": F_lower + Mdot * (u_up - uL) + (self.mat.M_T - M_s) * self.u_L.slope(t),
            # differentiated, not summed from the forces: the identity is then a check
            "dP_sample_dt": dPdt - Mdot * uL + (self.mat.M_T - M_s) * self.u_L.slope(t),
            "E_PT": 1.5 * dm * np.sum(T),
            "dEdt": 1.5 * dm * np.sum(rates[1] * T) + 1.5 * Mdot / K * np.sum(T),
            "Q_heat": np.sum(d.heat), "Q_diss": np.sum(d.diss), "Q_comp": np.sum(d.comp),
            "q_lower": d.q[K], "q_upper": -d.q[0], "E_remap": 1.5 * Mdot * T_up,
        }
        if Kl:
            dml = (self.mat.M_T - M_s) / Kl
            E_l = 1.5 * dml * np.sum(Tl)
            dEl = 1.5 * dml * np.sum(rates_x[1:] * Tl) - 1.5 * Mdot / Kl * np.sum(Tl)
            terms.update({
                "T_interface": d.T_wall_bottom,
                "E_PT_locked": E_l, "dE_locked_dt": dEl,
                "q_locked_top": -Dl[L_Q, 0], "Q_diss_locked": np.sum(Dl[L_E, :Kl]), "D_plate": -Dl[L_Q, Kl],
                "E_remap_locked": -1.5 * (Mdot * Kl / Kl) * T_up,
                "E_PT_sample": terms["E_PT"] + E_l, "dE_sample_dt": terms["dEdt"] + dEl,
            })
        return {k: float(v) for k, v in terms.items()}, ev

    def snapshot(self):
        """The bins' (state, ν) at this instant: shearing bins carry state 0 and ν = 0."""
        return self.locked.snapshot(self.M_s)

    def output_variables(self) -> list[str]:
        extra = (["T_interface", "E_PT_locked", "dE_locked_dt", "q_locked_top", "Q_diss_locked", "D_plate",
                  "E_remap_locked", "E_PT_sample", "dE_sample_dt", "lnT_locked", "T_locked", "nu_locked"]
                 if self.Kl else [])
        return extra + ["S", "N", "H", "u_L", "M_s", "Delta", "slip_upper", "slip_lower", "P_x", "dPdt", "F_lower",
                "F_upper", "E_PT", "dEdt", "Q_heat", "Q_diss", "Q_comp", "q_lower", "q_upper", "M_s_dot", "P_remap",
                "E_remap", "P_sample", "dP_sample_dt", "F_plate", "M_locked", "mass_defect", "M_layer", "interface",
                "S_yield", "S_slide", "mu_eff", "u", "lnT", "T", "nu", "p_c", "N_f", "sigma_yy", "tau", "tau_c", "tau_f", "q", "dudy", "state_locked",
                "y", "y_face", "bin_state", "bin_nu"]

    def coordinates(self, K: int) -> dict:
        nb = self.locked.nb
        return {"m": (("cell",), (np.arange(K) + 0.5) / K,
                      {"units": "1", "long_name": "normalised mass coordinate of the shear layer, m/M_layer"}),
                "m_bin": (("bin",), (np.arange(nb) + 0.5) * self.mat.M_T / nb,
                          {"units": "kg m-2", "long_name": "mass coordinate of the locked-layer bins"})}

    def records(self, times, states, extras, snapshots):
        """Records evaluated with the locked bins as the rates saw them at each time (a
        redeposition or compaction later in the run changes the strength below the
        interface); heights include the locked layer; M_s ≤ 2 M_seed counts as no shear
        layer (M_s = Δ = 0), ``M_layer`` is the raw layer mass (seed included)."""
        seen = self.locked.as_of(times)
        laws = self.law_as_of(times)
        g = self.P[op.GRAV]
        rows = []
        for i, (t, s) in enumerate(zip(times, states)):
            K = s.shape[1]
            M_lay = float(extras[i][0])
            nu_t, kind_t = seen[i]
            law_t, G0_t = laws[i]
            wl_t = np.asarray(extras[i][1:1 + self.Kl], float) if self.Kl else None
            bud, ev = self.budgets(s, t, M_lay, (nu_t, kind_t, law_t, G0_t), wl_t)
            state_b, nu_b = snapshots[i]
            r = layer_record(self, ev, s, t, M_lay / K, self.locked.height_below(M_lay, nu_b))
            r.update(bud)
            no_layer = M_lay <= 2.0 * self.M_seed
            M_lock = self.locked.mass_locked(M_lay, nu_b)
            d = ev.diag
            moving = LAW_SIGN[law_t] if law_t != LAW_RATE else float(np.sign(d.M_s_dot))
            r.update({"M_s": 0.0 if no_layer else M_lay, "Delta": 0.0 if no_layer else d.H,
                      "M_layer": M_lay, "M_locked": M_lock, "mass_defect": (M_lay + M_lock) - self.mat.M_T,
                      "state_locked": np.zeros(K), "bin_state": state_b, "bin_nu": nu_b,
                      "interface": moving,
                      "S_yield": (_strength_heated(M_lay, d.N + g * M_lay, d.T_wall_bottom, nu_t, kind_t,
                                                   self.locked.dmb, self.lawp, self.P) if self.Kl else
                                  _strength(M_lay, d.N + g * M_lay, nu_t, kind_t, self.locked.dmb, self.lawp)),
                      "S_slide": frictional_stress(d.nu_wall_bottom, self.P) * self.P[op.SINPHI],
                      "mu_eff": self.momentum_diffusivity(ev, M_lay)})
            if self.Kl:
                nu_l = np.empty(self.Kl)
                locked_cell_nu(M_lay, self.mat.M_T, nu_t, self.locked.dmb, nu_l)
                r.update({"lnT_locked": wl_t, "T_locked": np.exp(wl_t), "nu_locked": nu_l})
            rows.append(r)
        return stack(rows, self.output_variables())

    def restore(self, last: dict) -> None:
        """Locked layer and layer mass of the last record of a file."""
        self.locked = LockedLayer.from_record(self.mat, np.asarray(last["bin_state"]), np.asarray(last["bin_nu"]),
                                              self.mat.nu1)
        self.M_s = max(float(last["M_layer"]), self.M_seed)
        self.locked.M_mark = self.M_s
        self.locked.has_loose = bool(np.any(_loose_mask(self.locked.nu, self.locked.kind, self.locked.dmb,
                                                        self.N(0.0), self.P[op.GRAV], self.lawp)))
        if self.Kl:
            if "lnT_locked" not in last or np.size(last["lnT_locked"]) != self.Kl:
                raise ParameterError(f"parameter 'physics.conduction_cells' = {self.Kl}: the file to restart from "
                                     "has no locked temperatures on that many cells")
            self.lnT_locked = np.array(last["lnT_locked"], float)
        if self.law != LAW_RATE:
            # the set of the limit in force at the record (files without it: held, and the
            # stepper's start makes it consistent with the state)
            m = float(last.get("interface", 0.0))
            self.law = LAW_YIELD if m > 0.5 else (LAW_REDEPOSIT if m < -0.5 else LAW_HELD)

    def momentum_diffusivity(self, ev: Evaluation, M_s: float) -> float:
        r"""μ_eff (kg² m⁻⁴ s⁻¹): the diffusivity of momentum of the shear layer in the mass
        coordinate. In it the momentum balance is ∂u/∂t = −∂τ/∂m with the collisional stress
        μ_c ∂u/∂y = ρ_p ν μ_c ∂u/∂m, a diffusion with D_m = ρ_p ν μ_c (μ_c = ρ_p d √T f₂(ν),
        the frictional stress is rate-independent and does not diffuse); a disturbance crosses
        the layer in ∫ dm/√D_m squared, hence μ_eff = (M_s / Σ Δm/√D_m)² (docs/model.md §8.6)."""
        d = ev.diag
        P = self.P
        K = d.K
        dm = M_s / K
        mu_c = P[op.RHO] * P[op.DIAM] * np.sqrt(d.T + P[op.TFLOOR]) * f2(d.nu, P[op.ETA], P[op.ALPHA], P[op.NU0])
        Dm = P[op.RHO] * d.nu * mu_c
        return float((M_s / np.sum(dm / np.sqrt(Dm))) ** 2)

    def height(self, data: np.ndarray, t: float, M_s: float) -> tuple[float, float]:
        """(H, Δ) in m: locked height below M_s plus the layer thickness."""
        Delta = self.evaluate(data, t, [M_s]).diag.H
        return self.locked.height_below(M_s) + Delta, Delta
