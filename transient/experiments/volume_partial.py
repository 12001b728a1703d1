r"""Partial shearing at constant volume: N iterated until the height matches (paper §3.3–§4,
figures 10 and 11; docs/model.md §7.4).

Savage & Sayed's cell holds the depth of the sample and measures the load. For a target mean
solids fraction ν̄ the height is H_t = M_T/(ρ_p ν̄) (m). The paper's procedure (end of §3.3):
for each lower-plate speed u_L (m/s), iterate on the load N (Pa) until the quasi-static state
reached from rest — an overconsolidated sample at ν1, u_L raised slowly at fixed N
(:func:`transient.partial.from_rest`) — has H = H_t. This module does that with the steady
solver (:func:`solve`, :func:`curve`) and with the transient locked-layer model
(:func:`transient_volume`: every iterate is a genuine time integration from rest at constant
load, :func:`transient.staircase.run_staircase`).

Existence. The packing ν1 = 0.58 is denser than every ν̄ of figures 10 and 11, so
H_t > H0 = M_T/(ρ_p ν1): only a dilated shear layer can make up H − H0 =
∫_0^{M_s} (1/ν − 1/ν1) dm/ρ_p. At fixed u_L, H(N) is H0 at large N (no yield), rises as N
falls (the layer is more dilated) and has a maximum, at N of order 1 Pa for u_L/√(gd) ≲ 2 and
lower at higher speeds (the layer then thins out, M_s → 0). Measured for the glass beads at
24 cells, the largest H/d over N = 0.3–150 Pa is 5.40 at u_L/√(gd) = 0.5, 5.57 at 1, 5.85 at
1.6, 6.10 at 2 (H_t/d = 5.90 for ν̄ = 0.522, 6.46 for 0.477). Below the
speed where that maximum falls under H_t there is no solution (regime "none"): no load
makes a shear layer dilated enough, and at a load with no shear layer H = H0 ≠ H_t. The root
taken is the one on the branch where H falls with N (the load side of the maximum), the one
continuous with large u_L.

Complete shearing. If the layer at the root is the whole sample (M_s = M_T; from_rest caps
M_s there) its lower wall is the plate, not a locked surface, and the constant-volume state
is :func:`transient.steady.solve_complete` at ν̄ (regime "complete"; "none" if that does not
exist, below its terminus). For the presets of table 2 the shear layer stays below 0.6 M_T
over u_L/√(gd) ≤ 30, so this branch is a guard rather than part of figures 10 and 11.

Conventions: SI everywhere (Pa, m, m/s, kg/m²); ``points`` is the number of equal-mass cells
of the shear layer, the same in the steady solver and the transient (24 by default, as in
``protocols/uL_hysteresis.py``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq

from ..solve import partial, steady
from ..physics.params import Material
from ..solve.steady import NoSolution

__all__ = ["VolumeState", "TransientVolumePoint", "H_target", "from_rest", "solve", "curve",
           "transient_from_rest", "transient_volume"]

# Bracket of the load (Pa) searched for the root, as multiples of ρ_p g d (the load of one
# layer of particles; 52.6 Pa for the glass beads, 10.7 Pa for polystyrene): below 0.01 ρ_p g d
# the shear layer holds ≲ 1 % of M_T (a few hundredths of a particle diameter of material) at
# every speed of figures 10 and 11, and at the low speeds H falls again as N is lowered (the
# maximum in the module docstring), so solutions needing less load are not sought; at 1e4 ρ_p g d
# the layer is far too compact for any ν̄ of the figures at the speeds plotted.
N_MIN_RHOGD = 1e-2
N_MAX_RHOGD = 1e4
# Largest step in ln N while bracketing: a factor 3 keeps every iterate within reach of the
# warm starts of transient.partial (bins of 10 % in N) in a few continuation steps.
_MAX_STEP = math.log(3.0)
# |H/H_t − 1| accepted as a root of the steady problem (brentq in ln N to 1e-10 gives ~1e-11).
_HTOL_STEADY = 1e-7


def H_target(mat: Material, nu_mean: float) -> float:
    """Height (m) of the sample at the mean solids fraction ν̄: M_T/(ρ_p ν̄)."""
    if not 0.0 < nu_mean < mat.nu0:
        raise ValueError(f"parameter 'nu_mean' = {nu_mean!r} is outside the allowed range (0, nu0 = {mat.nu0})")
    return mat.M_T / (mat.rho_p * nu_mean)


# ----------------------------------------------------------------------------------
# the quasi-static state from rest

def from_rest(mat: Material, N: float, u_L: float, points: int = 24, per_decade: int = 10) -> partial.PartialState:
    """State at u_L (m/s) under N (Pa) after raising u_L quasi-statically from rest
    (:func:`transient.partial.from_rest`, SI)."""
    return partial.from_rest(mat, float(N), float(u_L), points=points, per_decade=per_decade)


# ----------------------------------------------------------------------------------
# steady constant-volume state (N found)

@dataclass
class VolumeState:
    """Constant-volume state at u_L (m/s) and ν̄ (SI). ``regime``: "partial" (shear layer over
    a locked layer, N iterated), "complete" (the whole sample shears: steady.solve_complete at
    ν̄) or "none" (no solution; ``reason`` says why; N, S, ... are NaN)."""

    u_L: float  # m/s
    nu_mean: float
    H_target: float  # m
    regime: str
    N: float = math.nan  # Pa
    S: float = math.nan  # Pa
    H: float = math.nan  # m
    M_s: float = math.nan  # kg/m²
    Delta: float = math.nan  # m
    M_T: float = math.nan  # kg/m²
    residual: float = math.nan  # H/H_t − 1 at the root
    dlnH_dlnN: float = math.nan  # local slope of H(N) at the root (for a Newton start elsewhere)
    evaluations: int = 0  # from_rest calls
    bracket: tuple = ()  # (N_lo, N_hi) in Pa around the root
    reason: str = ""
    converged: bool = False
    wall: float = 0.0  # s
    state: object = field(default=None, repr=False)  # PartialState or SteadyResult

    def as_dict(self) -> dict:
        keys = ("u_L", "nu_mean", "H_target", "regime", "N", "S", "H", "M_s", "Delta", "M_T", "residual",
                "dlnH_dlnN", "evaluations", "converged", "reason", "wall")
        return {k: getattr(self, k) for k in keys}


def solve(mat: Material, u_L: float, nu_mean: float, *, points: int = 24, N_guess: float | None = None,
          slope_guess: float | None = None, xtol: float = 1e-10) -> VolumeState:
    """Load N (Pa) for which the quasi-static state from rest at u_L (m/s) has H = M_T/(ρ_p ν̄).

    Root of f(ln N) = H(N)/H_t − 1 (H from :func:`from_rest`) on the branch where H falls
    with N (module docstring). Bracket: from ln N_guess (default ρ_p g d) steps in ln N
    towards the root — the first a Newton step with ``slope_guess`` (df/d ln N, default
    −0.05), later with the secant slope of the last two iterates, overshooting by 10 %, each
    at least 0.02 and at most ln 3 — until f changes sign, within the load range
    [N_MIN_RHOGD, N_MAX_RHOGD]·ρ_p g d (0.53 Pa – 526 kPa for glass); then brentq on ln N to
    ``xtol`` (residual |f| ≲ 1e-10). A start clamped to the lowest load with f < 0 first
    looks three steps upward (it may lie left of the maximum of H(N)). No sign change in the
    range: regime "none" with the reason (H < H_t at every load tried: the speed is too low
    for ν̄). Near the lower end of a curve, where H > H_t only within a narrow band of loads,
    a band narrower than one step can be stepped over (then "none" a little early). A root
    with M_s = M_T is replaced by steady.solve_complete (regime "complete"). Costs 5–10
    from_rest calls of 0.3–2 s each at 24 cells.
    """
    t0 = time.perf_counter()
    Ht = H_target(mat, nu_mean)
    rgd = mat.rho_p * mat.g * mat.d
    lo_b, hi_b = math.log(N_MIN_RHOGD * rgd), math.log(N_MAX_RHOGD * rgd)
    out = VolumeState(u_L=float(u_L), nu_mean=float(nu_mean), H_target=Ht, regime="none", M_T=mat.M_T)
    cache: dict[float, partial.PartialState] = {}

    def f(x):
        if x not in cache:
            cache[x] = from_rest(mat, math.exp(x), u_L, points=points)
        return cache[x].H / Ht - 1.0

    x = math.log(N_guess) if N_guess else math.log(rgd)
    x = min(max(x, lo_b), hi_b)
    fx = f(x)
    slope = slope_guess if (slope_guess is not None and slope_guess < 0) else -0.05
    if fx < 0 and x == lo_b:
        # a start clamped to the lowest load may lie on the low-load side of the maximum of
        # H(N): look a few steps upward for H > H_t before concluding there is none
        for _ in range(3):
            xn = min(x + _MAX_STEP, hi_b)
            fn = f(xn)
            if fn > 0 or xn == hi_b:
                x, fx = xn, fn
                break
            if fn < fx:  # H falls with N already: the high-load branch, nothing above
                break
            x, fx = xn, fn
    xb = None
    for _ in range(60):
        direction = 1.0 if fx > 0 else -1.0  # H too large: more load; too small: less
        step = direction * min(max(abs(fx / slope) * 1.1, 0.02), _MAX_STEP)
        xn = min(max(x + step, lo_b), hi_b)
        if xn == x:
            break  # at the end of the bracket without a sign change
        fn = f(xn)
        if (fn > 0) != (fx > 0):
            xb, fb = xn, fn
            break
        s = (fn - fx) / (xn - x)
        if s < 0 and math.isfinite(s):
            slope = s
        x, fx = xn, fn
    out.evaluations = len(cache)
    if xb is None:
        if fx < 0:
            out.reason = (f"H stays below H_t = {Ht:.5g} m at every load down to N = {math.exp(x):.4g} Pa "
                          f"(H/H_t - 1 = {fx:.3g} there): no shear layer is dilated enough at this speed")
        else:
            out.reason = f"H stays above H_t = {Ht:.5g} m at every load up to N = {math.exp(x):.4g} Pa"
        out.wall = time.perf_counter() - t0
        return out
    a, b = sorted((x, xb))
    root = brentq(f, a, b, xtol=xtol, rtol=1e-13)
    fr = f(root)
    st = cache[root]
    # local slope from the two iterates closest to the root
    near = sorted(cache, key=lambda q: abs(q - root))
    x2 = next((q for q in near[1:] if abs(q - root) > 1e-12), None)
    if x2 is not None:
        out.dlnH_dlnN = (math.log(cache[x2].H) - math.log(st.H)) / (x2 - root)
    out.evaluations = len(cache)
    out.bracket = (math.exp(a), math.exp(b))
    out.residual = fr
    if st.M_s >= mat.M_T * (1.0 - 1e-9):
        # the whole sample shears: its lower wall is the plate (module docstring)
        try:
            r = steady.solve_complete(mat, float(u_L), nu_mean=float(nu_mean), points=points)
        except NoSolution as e:
            out.reason = f"the shear layer reaches M_T, and complete shearing at nu_mean = {nu_mean} has no solution: {e}"
            out.wall = time.perf_counter() - t0
            return out
        out.regime, out.state = "complete", r
        out.N, out.S, out.H, out.M_s, out.Delta = r.N, r.S, r.H, r.M_s, r.Delta
        out.residual = r.H / Ht - 1.0
        out.converged = bool(r.converged and r.wall["dudy_bottom"] < 0)
        if r.wall["dudy_bottom"] >= 0:
            out.reason = "complete shearing below its terminus (reversed shear at the lower plate)"
        out.wall = time.perf_counter() - t0
        return out
    out.regime, out.state = "partial", st
    out.N, out.S, out.H, out.M_s, out.Delta = st.N, st.S, st.H, st.M_s, st.Delta
    out.converged = abs(fr) < _HTOL_STEADY
    if not out.converged:
        out.reason = f"H(N) jumps at the root (|H/H_t - 1| = {abs(fr):.2g}): a discontinuity of the quasi-static history"
    out.wall = time.perf_counter() - t0
    return out


def curve(mat: Material, nu_mean: float, u_L, *, points: int = 24, N_guess: float | None = None,
          stop_at_none: bool = True, log=None) -> list[VolumeState]:
    """Constant-volume states along the speeds ``u_L`` (m/s) at ν̄: figure 10/11's curve.

    Solved from the highest speed down, each continued from the previous ones (ln N
    extrapolated in ln u_L and the slope of H(N) as starts for :func:`solve`); ``N_guess`` (Pa)
    is the start at the highest speed (default ρ_p g d; a start within a factor ~3 of the root
    saves about half of the ~10 from_rest calls that point costs otherwise). With
    ``stop_at_none`` the speeds below the first one without a solution are not attempted
    (regime "none", reason says so): the largest H reachable at any load grows with u_L, so
    they have none either. Returned in the order of ``u_L``. ``log``: optional callable
    receiving each VolumeState as it is found.
    """
    u = np.asarray(u_L, float)
    order = np.argsort(-u)
    res: dict[int, VolumeState] = {}
    slope = None
    done: list[VolumeState] = []  # solved states, highest speed first
    stopped = None
    for i in order:
        if stopped is not None:
            res[i] = VolumeState(u_L=float(u[i]), nu_mean=float(nu_mean), H_target=H_target(mat, nu_mean),
                                 regime="none", M_T=mat.M_T,
                                 reason=f"not attempted: below u_L = {stopped:.4g} m/s, which has no solution")
            continue
        # start: ln N extrapolated linearly in ln u_L through the last two solutions (N grows
        # roughly as a power of u_L along a curve), else the last N
        guess = None
        if len(done) >= 2:
            a, b = done[-1], done[-2]
            k = math.log(a.N / b.N) / math.log(a.u_L / b.u_L)
            guess = a.N * (float(u[i]) / a.u_L) ** k
        elif done:
            guess = done[-1].N
        else:
            guess = N_guess
        v = solve(mat, float(u[i]), nu_mean, points=points, N_guess=guess, slope_guess=slope)
        res[i] = v
        if log:
            log(v)
        if v.regime == "none":
            if stop_at_none:
                stopped = float(u[i])
            continue
        if v.regime == "partial":
            done.append(v)
        if math.isfinite(v.dlnH_dlnN) and v.dlnH_dlnN < 0:
            slope = v.dlnH_dlnN
    return [res[i] for i in range(u.size)]


# ----------------------------------------------------------------------------------
# the same from the transient

def transient_from_rest(mat: Material, N: float, u_L: float, *, points: int = 24, ramp: float = 10.0,
                        t_level: float = 30.0, rtol: float = 1e-6, steady_tol: float = 1e-6):
    """Locked-layer transient (:class:`transient.locked.LockedLayerPDE`) at the constant load
    N (Pa): overconsolidated packing at ν1, at rest, u_L ramped linearly from 0 to u_L (m/s)
    over ``ramp`` (s) — slowly, as in protocols/uL_hysteresis.py: a fast ramp makes S
    overshoot, and material that has yielded stays in the layer — then held until the
    steady criterion holds or ``t_level`` (s) runs out. Returns the settled
    :class:`transient.staircase.Level` (S, H, M_s, Delta in SI; ``settled``; ``wall`` in s)."""
    from .staircase import run_staircase  # imported here: it pulls in py-pde and the PDE kernels

    res = run_staircase(mat, uL_levels=[float(u_L)], N_levels=[float(N)], points=points,
                        preparation="overconsolidated", nu1=mat.nu1, ramp=ramp, t_level=t_level,
                        rtol=rtol, steady_tol=steady_tol)
    return res.levels[0]


@dataclass
class TransientVolumePoint:
    """Constant-volume point from the transient (SI): the load N found by iterating
    constant-load runs from rest until the settled H matches H_t, and that run's state."""

    u_L: float  # m/s
    nu_mean: float
    H_target: float  # m
    N: float  # Pa
    S: float  # Pa
    H: float  # m
    M_s: float  # kg/m²
    Delta: float  # m
    settled: bool
    converged: bool  # |H/H_t − 1| < htol
    iterations: list = field(default_factory=list)  # (N, H, S, M_s, settled, wall) per run
    wall: float = 0.0  # s, all runs

    @property
    def residual(self) -> float:
        """H/H_t − 1 of the accepted run."""
        return self.H / self.H_target - 1.0


def transient_volume(mat: Material, u_L: float, nu_mean: float, N_start: float, *, slope: float | None = None,
                     htol: float = 1e-4, maxit: int = 8, points: int = 24, ramp: float = 10.0,
                     t_level: float = 30.0, log=None) -> TransientVolumePoint:
    """Iterate the load N (Pa) of :func:`transient_from_rest` until the settled height matches
    H_t = M_T/(ρ_p ν̄) to |H/H_t − 1| < ``htol``.

    Secant on ln N: the first run at ``N_start`` (the steady solver's N), the second a Newton
    step with ``slope`` = d ln H/d ln N (the steady solver's, default −0.05), then secant
    steps through the last two runs (falling back to the steady slope if they give a slope
    ≥ 0); steps are capped at a factor 2 in N. Each iterate is a fresh run from rest, since
    the settled state depends on the history. Returns the last run's state; ``converged`` is
    False if ``maxit`` runs did not reach htol. ``log``: optional callable receiving each
    iterate's tuple (N, H, S, M_s, settled, wall).
    """
    t0 = time.perf_counter()
    Ht = H_target(mat, nu_mean)
    s0 = slope if (slope is not None and slope < 0 and math.isfinite(slope)) else -0.05
    its = []
    x_prev = f_prev = None
    x = math.log(N_start)
    lev = None
    for _ in range(maxit):
        lev = transient_from_rest(mat, math.exp(x), u_L, points=points, ramp=ramp, t_level=t_level)
        rec = (lev.N, lev.H, lev.S, lev.M_s, lev.settled, lev.wall)
        its.append(rec)
        if log:
            log(rec)
        f = math.log(lev.H / Ht)
        if abs(lev.H / Ht - 1.0) < htol:
            break
        s = s0
        if x_prev is not None and x != x_prev:
            sc = (f - f_prev) / (x - x_prev)
            if sc < 0 and math.isfinite(sc):
                s = sc
        step = max(min(-f / s, math.log(2.0)), -math.log(2.0))
        x_prev, f_prev = x, f
        x = x + step
    return TransientVolumePoint(
        u_L=float(u_L), nu_mean=float(nu_mean), H_target=Ht, N=lev.N, S=lev.S, H=lev.H, M_s=lev.M_s,
        Delta=lev.Delta, settled=lev.settled, converged=abs(lev.H / Ht - 1.0) < htol, iterations=its,
        wall=time.perf_counter() - t0,
    )
