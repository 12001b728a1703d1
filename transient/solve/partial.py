r"""Quasi-static partial shearing (Johnson & Jackson 1987, §3.3; docs/model.md §7).

A sample of total mass M_T per unit area (kg/m²) is packed overconsolidated at the uniform
solids fraction ν1 between a lower plate driven at u_L (m/s) and an upper plate loaded by N
(Pa). Shear starts in a layer of mass M_s (kg/m²) and thickness Δ (m) at the upper plate;
the material below it is *locked*: rigid, moving with the lower plate, at ν1. The shear
layer is the steady fully developed layer of :func:`transient.steady.solve_layer` with
``bottom="interface"``: its lower wall is the surface of the locked layer
(e_w = e_p, tan δ = sin φ, φ' = 0.6 by default).

For given N and u_L the layer gives the shear stress S(M_s) (Pa) and the thickness Δ(M_s)
(m) — the paper's figure 8 — up to the *curve end* M_end, where the shear rate ∂u/∂y at the
bottom of the layer reaches 0 (beyond it the layer would have to shear backwards against
the locked material, which is unphysical). The locked material at the interface carries
the normal stress N + g M_s and yields when S reaches the Coulomb line

    S_yield(M_s) = (N + g M_s) tan φ_y.

Quasi-static history (:func:`history`): raising u_L, M_s follows the crossing of S(M_s)
with the yield line (S above the line for thinner layers, below it for thicker ones),
never decreasing; lowering u_L, M_s is kept while S(M_s) stays below the line, and the
shearing material redeposits on the locked layer when the curve end falls below M_s.
The height of the sample is H = (M_T − M_s)/(ρ_p ν1) + Δ; at rest H0 = M_T/(ρ_p ν1)
(5.31 d for the glass beads of table 2).

Conventions: SI everywhere (kg/m², Pa, m, m/s); ``points`` is the number of equal-mass
cells of the shear layer (as in :mod:`transient.steady`). Every steady solve is continued
from the nearest solution already found (the Newton solver then needs ~5 iterations,
≈10 ms at 41 cells, against ~100 pseudo-transient steps from a cold guess).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from types import SimpleNamespace

import numpy as np
from scipy.optimize import brentq

from . import steady
from ..physics.params import Material
from .steady import NoSolution, SteadyResult

__all__ = [
    "Curve", "PartialState", "H0", "S_yield", "thin_limit", "curve", "curve_end",
    "yield_intersection", "history", "from_rest", "ladder",
]

# Thin-layer limit: S(M_s) is close to linear for M_s ≲ 1 % of M_T (at 0.25 m/s, 160 Pa the
# slope changes by 3 % between 3e-4 and 3e-3 M_T), so a linear extrapolation from these two
# masses gives S(0) to ~1e-4 relative. Thinner layers (Δ ≪ 0.01 d) start to defeat Newton
# at low u_L (1e-3·M_T worked at 0.05 m/s, 3e-4·M_T did not).
_THIN_A = 4e-3  # × M_T
_THIN_B = 2e-3  # × M_T
# Scan step in M_s: 2.5 % of M_T resolves the curves of figure 8 (their curvature scale is
# ≳ 0.1 M_T) and keeps continuation steps small enough for plain Newton; near M_s = 0 the
# step is capped at ×3 in M_s because the layer's structure changes fastest there.
_H_SCAN = 0.025
_GROW = 3.0
# Root tolerance in M_s relative to M_T (brief: ~1e-6; the paper quotes two digits).
_XTOL = 1e-6
# S − S_yield above which a held layer yields again, relative to N (see _Ctx.above).
_FTOL = 1e-5


def H0(mat: Material) -> float:
    """Height (m) of the sample at rest, packed uniformly at ν1: M_T/(ρ_p ν1)."""
    return mat.M_T / (mat.rho_p * mat.nu1)


def S_yield(mat: Material, N: float, M_s):
    """Yield shear stress (Pa) of the locked layer under a shear layer of mass M_s (kg/m²):
    (N + g M_s) tan φ_y, with N the load on the upper plate (Pa)."""
    return (N + mat.g * np.asarray(M_s, dtype=float)) * mat.tan_phi_y


# ----------------------------------------------------------------------------------
# warm starts shared between calls (per material and grid), and a cheap cold start

_WARM: dict = {}  # (Material, points) -> {bin: SteadyResult}
_WARM_MAX = 4000  # bins per key; a result holds a few arrays of `points` floats


def _bin(N, u_L, M, MT):
    # bins of 10 % in N and u_L and 2 % of M_T in M_s: neighbours are within easy reach
    return (round(math.log(N) * 10), round(math.log(u_L) * 10), round(50 * M / MT))


def _remember(mat: Material, K: int, r: SteadyResult) -> None:
    store = _WARM.setdefault((mat, K), {})
    if len(store) < _WARM_MAX:
        store[_bin(r.N, r.u_L, r.M_s, mat.M_T)] = r


def _nearest(mat: Material, K: int, N: float, u_L: float, M: float):
    """The stored solution closest to (N, u_L, M) in |Δ ln N| + |Δ ln u_L| + 3 |ΔM|/M_T."""
    store = _WARM.get((mat, K))
    if not store:
        return None
    return min(store.values(), key=lambda q: abs(math.log(q.N / N)) + abs(math.log(q.u_L / u_L))
               + 3.0 * abs(q.M_s - M) / mat.M_T)


def _newton_probe(mat: Material, N: float, u_L: float, M: float, K: int, maxit: int = 25):
    """Plain damped Newton from the steady solver's uniform guess, without its slow
    pseudo-transient fallback; returns a guess object for ``solve_layer`` or None.
    Uses steady's private _Problem/_guess (same equations as solve_layer)."""
    N, u_L, M = float(N), float(u_L), float(M)
    try:
        from ..physics.switches import STEADY_PHYSICS
        prob = steady._Problem(mat, STEADY_PHYSICS, K, M, N, u_L, "interface", False, None)
        u, w = steady._guess(mat, STEADY_PHYSICS, K, M, N, u_L, None)
    except (AttributeError, TypeError):  # solver internals changed: let the caller go cold
        return None
    for it in range(maxit):
        st, _ = prob.step(u, w, 0.0)
        if st is None:
            return None
        du, dw = st
        nrm = prob.norm(du, dw)
        if not math.isfinite(nrm) or (it >= 12 and nrm > 1e-3):
            return None  # not converging: give up early (failing iterates are expensive)
        lam = min(1.0, 3.0 / max(float(np.max(np.abs(dw))), 1e-300))
        u = u + lam * du
        w = w + lam * dw
        if nrm * lam < 1e-8 and lam == 1.0:
            _, _, ok = prob.F(u, w)
            if not ok:
                return None
            return SimpleNamespace(points=K, u=u, w=w, u_L=u_L)
    return None


# ----------------------------------------------------------------------------------
# solve context: continuation bookkeeping for one (material, load, grid)

class _Ctx:
    """Steady interface-layer solves for one (mat, N, points), with continuation guesses."""

    def __init__(self, mat: Material, N: float, points: int):
        if not (N > 0 and math.isfinite(N)):
            raise ValueError(f"parameter 'N' = {N!r} Pa is outside the allowed range > 0")
        if int(points) < 3:
            raise ValueError(f"parameter 'points' = {points} is outside the allowed range >= 3")
        self.mat, self.N, self.K = mat, float(N), int(points)
        self.last: SteadyResult | None = None  # most recent converged solution
        self.nsolves = 0

    def _layer(self, u_L, M, guess, N=None):
        self.nsolves += 1
        # plain floats: an int or numpy scalar reaching the numba kernels would compile a
        # new specialisation (seconds)
        return steady.solve_layer(self.mat, float(u_L), M=float(M), N=float(self.N if N is None else N),
                                  points=self.K, bottom="interface", guess=guess)

    def solve(self, u_L: float, M: float, *guesses: SteadyResult | None) -> SteadyResult:
        """Steady layer of mass M (kg/m²) at u_L (m/s); continued from the given guesses or
        the most recent solution, else started afresh (:meth:`_start`). Raises NoSolution."""
        tried = []
        for g in (*guesses, self.last):
            if g is None or any(g is t for t in tried):
                continue
            tried.append(g)
            try:
                r = self._layer(u_L, M, g)
            except NoSolution:
                continue
            break
        else:
            r = self._start(u_L, M)
        self.last = r
        _remember(self.mat, self.K, r)
        return r

    def _start(self, u_L: float, M: float) -> SteadyResult:
        """A solution without a guess at hand: continue from the nearest solution of an
        earlier call (same material and grid) if there is one, else bootstrap by plain
        Newton from the solver's uniform guess at a layer of 0.1–0.4 M_T (it converges there
        in ~6 iterations for most loads and speeds; thin layers from that guess fail), then
        continue in M_s. A failed Newton inside ``solve_layer`` falls back to
        pseudo-transient continuation, which costs ~1–5 s, hence this care."""
        MT = self.mat.M_T
        near = _nearest(self.mat, self.K, self.N, u_L, M)
        if near is not None:
            r = self._path(near, u_L, M)
            if r is not None:
                return r
        cands = [M] if 0.1 * MT <= M <= 0.4 * MT else []
        cands += [f * MT for f in (0.3, 0.2, 0.25, 0.15, 0.35, 0.1, 0.4)]
        for Mb in cands:
            g = _newton_probe(self.mat, self.N, u_L, Mb, self.K)
            if g is None:
                continue
            try:
                r = self._layer(u_L, Mb, g)
            except NoSolution:
                continue
            r = self._path(r, u_L, M)
            if r is not None:
                return r
        return self._layer(u_L, M, None)  # last resort: the solver's own cold start

    def _path(self, r: SteadyResult, u_L: float, M: float) -> SteadyResult | None:
        """Continue the solution r to (self.N, u_L, M) in small steps: N and u_L by factors
        ≤ 1.5, then M_s by ≤ 0.05 M_T (≤ ×3 near 0). None if a step fails."""
        MT = self.mat.M_T
        try:
            N0, u0, M0 = r.N, r.u_L, r.M_s
            for lo, hi, which in ((N0, self.N, "N"), (u0, u_L, "u")):
                k = int(math.ceil(abs(math.log(hi / lo)) / math.log(1.5) - 1e-9))
                for x in np.geomspace(lo, hi, k + 1)[1:]:
                    if which == "N":
                        r = self._layer(r.u_L, r.M_s, r, N=x)
                    else:
                        r = self._layer(x, r.M_s, r)
            while abs(r.M_s - M) > 1e-12 * MT:
                Mc = r.M_s
                if M > Mc:
                    Mn = min(M, Mc + 0.05 * MT, _GROW * Mc)
                else:
                    Mn = max(M, Mc - 0.05 * MT, Mc / _GROW)
                r = self._layer(u_L, Mn, r)
            return r
        except NoSolution:
            return None

    def fy(self, r: SteadyResult) -> float:
        """S − S_yield (Pa): > 0 when the layer's stress exceeds the yield stress below it."""
        return float(r.S) - float(S_yield(self.mat, self.N, r.M_s))

    def above(self, r: SteadyResult) -> bool:
        """S above the yield line by more than the root tolerance: a layer found by brentq
        sits on the line to |S − S_yield| ~ (dS/dM_s) · 1e-6 M_T ≈ 1e-4 Pa, and must not
        count as yielding again when the next speed is computed."""
        return self.fy(r) > _FTOL * self.N

    def root(self, fun, u_L, M_lo, M_hi, r_lo, r_hi) -> tuple[float, SteadyResult]:
        """Root in (M_lo, M_hi) of fun(result) (sign change given), by brentq with each
        evaluation continued from the closest solution found so far."""
        known = {M_lo: r_lo, M_hi: r_hi}

        def F(M):
            near = min(known, key=lambda m: abs(m - M))
            r = self.solve(u_L, M, known[near])
            known[M] = r
            return fun(r)

        M = brentq(F, M_lo, M_hi, xtol=_XTOL * self.mat.M_T, rtol=1e-12)
        r = known.get(M)
        if r is None:
            near = min(known, key=lambda m: abs(m - M))
            r = self.solve(u_L, M, known[near])
        return M, r

    def thin(self, u_L: float, guess: SteadyResult | None = None):
        """Thin-layer limit at u_L: (S(M_s → 0) in Pa, solution at _THIN_A·M_T)."""
        MT = self.mat.M_T
        ra = self.solve(u_L, _THIN_A * MT, guess)
        try:
            rb = self.solve(u_L, _THIN_B * MT, ra)
        except NoSolution:
            return ra.S, ra  # fall back to the thinner-but-solvable layer
        self.last = ra
        # linear extrapolation to M_s = 0 from M_a = 2 M_b: S0 = 2 S_b − S_a
        return 2.0 * rb.S - ra.S, ra

    def scan_up(self, u_L, M0, r0, M_max):
        """Walk M_s upward from M0 (solution r0) and stop at the first event:
        ('cross', M, r): S falls through the yield line (from above to below);
        ('end', M, r):   the curve ends (∂u/∂y = 0 at the bottom of the layer);
        ('max', M, r):   M_max reached.
        Also returns whether S was above the yield line at the last point passed."""
        MT = self.mat.M_T
        M, r = M0, r0
        f = self.fy(r0)
        if r.wall["dudy_bottom"] >= 0.0:
            return "end", M, r, f > 0
        while M < M_max:
            step = min(_H_SCAN * MT, (_GROW - 1.0) * M, M_max - M)
            M1, r1 = None, None
            for _ in range(6):  # halve the step if continuation fails
                try:
                    r1 = self.solve(u_L, M + step, r)
                    M1 = M + step
                    break
                except NoSolution:
                    step *= 0.5
            if r1 is None:
                raise NoSolution(f"continuation in M_s failed beyond {M:.6g} kg/m2 at u_L = {u_L:.6g} m/s")
            f1 = self.fy(r1)
            if r1.wall["dudy_bottom"] >= 0.0:
                Me, re = self.root(lambda q: q.wall["dudy_bottom"], u_L, M, M1, r, r1)
                fe = self.fy(re)
                if f > 0.0 and fe <= 0.0:  # the yield crossing comes before the end
                    Mc, rc = self.root(self.fy, u_L, M, Me, r, re)
                    return "cross", Mc, rc, True
                return "end", Me, re, fe > 0.0
            if f > 0.0 and f1 <= 0.0:
                Mc, rc = self.root(self.fy, u_L, M, M1, r, r1)
                return "cross", Mc, rc, True
            M, r, f = M1, r1, f1
        return "max", M, r, f > 0.0

    def end_below(self, u_L, M0, r0):
        """Curve end below M0 where ∂u/∂y ≥ 0 (redeposition): step down, then brentq."""
        MT = self.mat.M_T
        M, r = M0, r0
        while True:
            M1 = max(M - _H_SCAN * MT, M / _GROW)
            if M1 < _THIN_B * MT:
                return _THIN_B * MT, self.solve(u_L, _THIN_B * MT, r)
            r1 = self.solve(u_L, M1, r)
            if r1.wall["dudy_bottom"] < 0.0:
                return self.root(lambda q: q.wall["dudy_bottom"], u_L, M1, M, r1, r)
            M, r = M1, r1


# ----------------------------------------------------------------------------------
# curves S(M_s), Δ(M_s) at fixed u_L (figure 8)

@dataclass
class Curve:
    """S(M_s) and Δ(M_s) at fixed u_L (m/s) and N (Pa), SI.

    Element 0 is the thin-layer limit M_s = 0, Δ = 0 with S extrapolated linearly from
    layers of 0.2 % and 0.4 % of M_T; the last element is the curve end when it lies
    below M_max.
    """

    u_L: float
    N: float
    M_s: np.ndarray  # kg/m²
    S: np.ndarray  # Pa
    Delta: np.ndarray  # m
    dudy_bottom: np.ndarray  # 1/s, ∂u/∂y at the bottom of the layer (≤ 0)
    S_yield: np.ndarray  # Pa, (N + g M_s) tan φ_y
    M_end: float | None  # kg/m², where ∂u/∂y = 0 at the bottom; None if not below M_max
    M_max: float  # kg/m²
    M_yield: float | None = None  # kg/m², as yield_intersection (None: below the line)
    points: int = 0
    results: list = field(default_factory=list, repr=False)  # SteadyResult per element ≥ 1


def curve(mat: Material, N: float, u_L: float, points: int = 41, M_max: float | None = None,
          n: int = 24) -> Curve:
    """Figure 8: the shear layer's S (Pa) and Δ (m) against its mass M_s (kg/m²) at fixed
    u_L (m/s) and N (Pa), from M_s = 0 (thin-layer limit) to the curve end or M_max
    (default M_T), with n solved points beyond M_s = 0, denser near 0 (spacing ∝ s^1.5)
    where S changes fastest."""
    ctx = _Ctx(mat, N, points)
    MT = mat.M_T
    M_max = MT if M_max is None else float(M_max)
    S0, ra = ctx.thin(u_L)
    kind, Me, re = _scan_end(ctx, u_L, ra, M_max)
    M_lo = _THIN_A * MT
    res = []
    if Me > M_lo:
        s = np.linspace(0.0, 1.0, max(int(n), 2))
        r = ra
        for M in (M_lo + (Me - M_lo) * s ** 1.5)[:-1]:
            r = ctx.solve(u_L, M, r)
            res.append(r)
    res.append(re)
    M_arr = np.concatenate([[0.0], [q.M_s for q in res]])
    S_arr = np.concatenate([[S0], [q.S for q in res]])
    D_arr = np.concatenate([[0.0], [q.H for q in res]])
    g_arr = np.concatenate([[np.nan], [q.wall["dudy_bottom"] for q in res]])
    Sy = S_yield(mat, N, M_arr)
    # first crossing of the yield line from above, refined between the bracketing solves
    f = S_arr - Sy
    M_y = M_arr[-1] if f[-1] > 0 else None  # above the line at the end: capped there
    for i in range(len(f) - 1):
        if f[i] > 0.0 and f[i + 1] <= 0.0:
            if i == 0:  # inside the thin layer: linear in M_s (see _THIN_A)
                M_y = M_arr[1] * f[0] / (f[0] - f[1])
            else:
                M_y, _ = ctx.root(ctx.fy, u_L, M_arr[i], M_arr[i + 1], res[i - 1], res[i])
            break
    return Curve(u_L=float(u_L), N=float(N), M_s=M_arr, S=S_arr, Delta=D_arr, dudy_bottom=g_arr,
                 S_yield=Sy, M_end=Me if kind == "end" else None, M_max=M_max, M_yield=M_y,
                 points=points, results=res)


def _scan_end(ctx: _Ctx, u_L, r0, M_max):
    """Curve end above r0.M_s (ignoring the yield line): ('end', M_end, r) or ('max', M_max, r)."""
    MT = ctx.mat.M_T
    M, r = r0.M_s, r0
    if r.wall["dudy_bottom"] >= 0.0:
        return "end", M, r
    while M < M_max:
        # coarser steps than the yield scan: only the sign of ∂u/∂y is tracked here
        step = min(2.0 * _H_SCAN * MT, (_GROW - 1.0) * M, M_max - M)
        r1 = None
        for _ in range(6):
            try:
                r1 = ctx.solve(u_L, M + step, r)
                break
            except NoSolution:
                step *= 0.5
        if r1 is None:
            raise NoSolution(f"continuation in M_s failed beyond {M:.6g} kg/m2 at u_L = {u_L:.6g} m/s")
        if r1.wall["dudy_bottom"] >= 0.0:
            Me, re = ctx.root(lambda q: q.wall["dudy_bottom"], u_L, M, M + step, r, r1)
            return "end", Me, re
        M, r = M + step, r1
    return "max", M, r


def curve_end(mat: Material, N: float, u_L: float, points: int = 41, M_max: float | None = None):
    """Mass (kg/m²) of the thickest shear layer that can be sustained at u_L (m/s) under N (Pa):
    where ∂u/∂y at its bottom reaches 0. None if the curve does not end below M_max (default M_T)."""
    ctx = _Ctx(mat, N, points)
    _, ra = ctx.thin(u_L)
    kind, Me, _ = _scan_end(ctx, u_L, ra, mat.M_T if M_max is None else M_max)
    return Me if kind == "end" else None


def thin_limit(mat: Material, N: float, u_L: float, points: int = 41) -> float:
    """Shear stress S (Pa) of a vanishingly thin shear layer (M_s → 0) at u_L (m/s) under N
    (Pa): the stress reported while no material has yielded. Extrapolated linearly from
    layers of 0.2 % and 0.4 % of M_T; tends to N sin φ (Coulomb friction on the locked
    surface, tan δ_i = sin φ) as u_L → 0."""
    return float(_Ctx(mat, N, points).thin(u_L)[0])


def yield_intersection(mat: Material, N: float, u_L: float, points: int = 41):
    """Mass M_s (kg/m²) where S(M_s) falls through the yield line (N + g M_s) tan φ_y at u_L
    (m/s) under N (Pa): the shear layer that a start from rest produces at this speed.
    None if S stays below the line (no yield). Capped by the curve end (and M_T) if S is
    still above the line there."""
    ctx = _Ctx(mat, N, points)
    S0, ra = ctx.thin(u_L)
    f0 = S0 - float(S_yield(mat, N, 0.0))
    kind, M, _, above = _scan_from_zero(ctx, u_L, ra, f0)
    if kind == "cross" or above:
        return M
    return None


def _scan_from_zero(ctx: _Ctx, u_L, ra, f0):
    """Scan from the thin-layer limit (S − S_yield = f0 at M_s = 0, solution ra at _THIN_A·M_T)."""
    fa = ctx.fy(ra)
    if f0 > 0.0 and fa <= 0.0:  # crossing inside the thin layer: interpolate linearly
        Ma = ra.M_s
        return "cross", Ma * f0 / (f0 - fa), ra, True
    return ctx.scan_up(u_L, ra.M_s, ra, ctx.mat.M_T)


# ----------------------------------------------------------------------------------
# quasi-static history (figure 9)

def history(mat: Material, N: float, uL_up, uL_down, points: int = 41) -> list[dict]:
    """Quasi-static response to raising u_L through ``uL_up`` and then lowering it through
    ``uL_down`` (m/s), starting from rest (overconsolidated, M_s = 0, H = H0), under the
    load N (Pa). docs/model.md §7.3 / paper §3.3:

    * at each speed the state is updated from the previous M_s: if the layer of mass M_s
      has S above the yield line, the locked material yields and M_s grows to the next
      crossing of S(M_s) with the line (``yielded``; capped by the curve end); if the curve
      ends below M_s, material redeposits and M_s drops to the curve end
      (``redeposited``); otherwise M_s is kept. Raising u_L this gives
      M_s = max(previous, intersection); lowering it, M_s is kept until the curve end
      falls below it.
    * M_s = 0 (no material yielded: the locked block slides under the upper plate) is
      reported with Delta = 0, H = H0 and S the limit of the layer's S as M_s → 0 (a very
      thin shear layer, extrapolated from layers of 0.2 % and 0.4 % of M_T); this limit
      tends to N sin φ at low u_L.

    * M_s is capped at M_T; a layer reaching it is the whole sample, whose lower wall is
      then really the plate (use :func:`transient.steady.solve_complete`). For the glass
      beads at 160–1000 Pa and u_L ≤ 5 m/s M_s stays below 0.41 M_T.

    Returns one dict per speed with u_L (m/s), M_s (kg/m²), M_s_over_M_T, S (Pa),
    S_over_N, Delta (m), Delta_over_d, H (m), H_over_d, branch ("up"/"down"),
    yielded, redeposited (bool).
    """
    ctx = _Ctx(mat, N, points)
    out: list[dict] = []
    state = {"M": 0.0, "r": None, "thin": None}
    for branch, speeds in (("up", uL_up), ("down", uL_down)):
        for u in speeds:
            out.append(_advance(ctx, float(u), state, branch))
    return out


def _advance(ctx: _Ctx, u_L: float, state: dict, branch: str) -> dict:
    mat, N = ctx.mat, ctx.N
    MT = mat.M_T
    yielded = redeposited = False
    if u_L <= 0:
        raise ValueError(f"u_L = {u_L} m/s: the quasi-static history needs u_L > 0")
    if branch == "up" and 0.0 < state["M"] < _THIN_A * MT:
        # a layer that has only just yielded (thinner than _THIN_A M_T, e.g. glass at 150 Pa
        # yields at 0.108 m/s with 6e-5 M_T) is below the range where the steady Newton
        # iteration converges from a continuation start; it is re-found at the next speed
        # from the thin-layer limit, which is the same rule (the crossing, never decreasing)
        # because near the onset the crossing grows with u_L
        state["M"], state["r"] = 0.0, None
    if state["M"] <= 0.0:
        S0, ra = ctx.thin(u_L, state["thin"])
        state["thin"] = ra
        kind, M, r, above = _scan_from_zero(ctx, u_L, ra, S0 - float(S_yield(mat, N, 0.0)))
        if kind == "cross" or above:
            yielded = True
            state["M"], state["r"] = M, r
        else:
            return _row(mat, N, u_L, 0.0, S0, 0.0, branch, False, False)
    else:
        M = state["M"]
        r = ctx.solve(u_L, M, state["r"])
        if r.wall["dudy_bottom"] > 0.0:
            # the curve now ends below M_s: the excess redeposits on the locked layer
            M, r = ctx.end_below(u_L, M, r)
            redeposited = True
        elif ctx.above(r):
            # S above the yield line: more material yields, up to the next crossing
            _, M, r, _ = ctx.scan_up(u_L, M, r, MT)
            yielded = True
        state["M"], state["r"] = M, r
    return _row(mat, N, u_L, M, r.S, r.H, branch, yielded, redeposited)


def _row(mat, N, u_L, M, S, Delta, branch, yielded, redeposited) -> dict:
    M, S, Delta = float(M), float(S), float(Delta)
    H = (mat.M_T - M) / (mat.rho_p * mat.nu1) + Delta  # locked height + shear layer
    return {
        "u_L": float(u_L), "M_s": M, "M_s_over_M_T": M / mat.M_T, "S": S, "S_over_N": S / N,
        "Delta": Delta, "Delta_over_d": Delta / mat.d, "H": H, "H_over_d": H / mat.d,
        "branch": branch, "yielded": bool(yielded), "redeposited": bool(redeposited),
    }


def ladder(u_lo: float, u_hi: float, per_decade: int = 10) -> np.ndarray:
    """Geometric ladder of speeds (m/s) from u_lo to u_hi inclusive, ~per_decade per decade."""
    if not (0 < u_lo <= u_hi):
        raise ValueError(f"need 0 < u_lo <= u_hi (got {u_lo}, {u_hi})")
    k = max(1, int(math.ceil(per_decade * math.log10(u_hi / u_lo))))
    return np.geomspace(u_lo, u_hi, k + 1)


# ----------------------------------------------------------------------------------
# state reached from rest (CLI)

@dataclass
class PartialState:
    """State reached by raising u_L quasi-statically from rest (SI).

    H = (M_T − M_s)/(ρ_p ν1) + Δ; ν_mean = M_T/(ρ_p H); S is the shear stress on the upper
    plate (for M_s = 0 the thin-layer limit, see :func:`history`)."""

    S: float  # Pa
    N: float  # Pa
    H: float  # m
    M_T: float  # kg/m²
    M_s: float  # kg/m²
    Delta: float  # m
    nu_mean: float
    u_L: float  # m/s
    converged: bool
    yielded: bool = False  # some material sheared (M_s > 0)
    points: int = 0
    history: list = field(default_factory=list, repr=False)

    def as_json(self) -> dict:
        keys = ("S", "N", "H", "M_T", "M_s", "Delta", "nu_mean", "u_L", "converged")
        return {k: (bool(getattr(self, k)) if k == "converged" else float(getattr(self, k)))
                for k in keys}


def from_rest(mat: Material, N: float, u_L: float, points: int = 41, per_decade: int = 10) -> PartialState:
    """State at u_L (m/s) under N (Pa) after raising u_L quasi-statically from rest.

    The ladder runs geometrically (``per_decade`` speeds per decade; 10 resolves the
    maximum of the intersection curve, which is flat to 1 % over a factor 2 in u_L for the
    glass beads) from a speed without yield up to u_L. That speed starts at u_L/30 and is
    divided by 4 until the shear layer no longer yields there (as u_L → 0, S → N sin φ <
    N tan φ_y, so one exists when tan φ_y > sin φ)."""
    if not (u_L > 0 and math.isfinite(u_L)):
        raise ValueError(f"parameter 'u_L' = {u_L!r} m/s is outside the allowed range > 0")
    u_lo = u_L / 30.0
    for _ in range(8):
        row = history(mat, N, [u_lo], [], points)[0]
        if row["M_s"] == 0.0 or u_lo < 1e-4:
            break
        u_lo /= 4.0
    rows = history(mat, N, ladder(u_lo, u_L, per_decade), [], points)
    last = rows[-1]
    H = last["H"]
    return PartialState(
        S=last["S"], N=float(N), H=H, M_T=mat.M_T, M_s=last["M_s"], Delta=last["Delta"],
        nu_mean=mat.M_T / (mat.rho_p * H), u_L=float(u_L), converged=True,
        yielded=last["M_s"] > 0.0, points=points, history=rows,
    )
